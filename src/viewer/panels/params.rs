//! The model and the six parameter controls: a slider within the bounds (logarithmic where the
//! bounds span two decades or more, or start at 0), a lock (fixed in the next fit), the bounds,
//! and the log error delta of the current parameters, updated as a control moves.

use crate::model::{Convention, ModelKind, PARAM_NAMES, ParamSpace};
use crate::viewer::panels::fmt_delta;
use crate::viewer::state::{START_PARAMS, ViewerState};

/// Whether a slider over [lo, hi] is logarithmic.
pub fn log_scale(lo: f64, hi: f64) -> bool {
    if lo > 0.0 { hi / lo >= 100.0 } else { hi > 0.0 }
}

/// The smallest positive value of a logarithmic slider that starts at 0.
fn smallest_positive(lo: f64, hi: f64) -> f64 {
    if lo > 0.0 { lo } else { hi * 1e-6 }
}

fn model_row(ui: &mut egui::Ui, st: &mut ViewerState) {
    let spec = &mut st.settings.spec;
    ui.horizontal(|ui| {
        let l = ui.label("Model");
        egui::ComboBox::from_id_salt("model_kind")
            .selected_text(spec.kind.label())
            .show_ui(ui, |ui| {
                for kind in ModelKind::ALL {
                    ui.selectable_value(&mut spec.kind, kind, kind.label());
                }
            })
            .response
            .labelled_by(l.id);
    });
    ui.horizontal(|ui| {
        let l = ui.label("Convention");
        egui::ComboBox::from_id_salt("convention")
            .selected_text(spec.convention.name())
            .show_ui(ui, |ui| {
                for c in [Convention::Thesis, Convention::Mueller] {
                    ui.selectable_value(&mut spec.convention, c, c.name());
                }
            })
            .response
            .labelled_by(l.id)
            .on_hover_text(
                "thesis: Q_ab/2 and rho_d/pi for every channel; mueller: polarized channels \
                 Q_ab and rho_d/(2 pi)",
            );
    });
}

pub fn show(ui: &mut egui::Ui, st: &mut ViewerState) {
    ui.heading("Parameters");
    model_row(ui, st);
    ui.spacing_mut().slider_width = 150.0;
    let values = st.params.to_array();
    for (i, name) in PARAM_NAMES.iter().enumerate() {
        let (lo, hi) = (st.bounds.lo[i], st.bounds.hi[i]);
        let mut v = values[i];
        ui.horizontal(|ui| {
            let slider = egui::Slider::new(&mut v, lo..=hi)
                .text(*name)
                .logarithmic(log_scale(lo, hi))
                .smallest_positive(smallest_positive(lo, hi));
            let r = ui.add(slider);
            if r.changed() {
                st.set_param(i, v);
            }
            ui.checkbox(&mut st.locked[i], "lock")
                .accessible_name(format!("lock {name}"))
                .on_hover_text(format!("Keep {name} fixed at this value in the next fit"));
        });
    }
    ui.horizontal(|ui| {
        ui.label("delta =");
        ui.strong(fmt_delta(st.delta())).on_hover_text(
            "log error (1/N) sum |ln x - ln f| of the current parameters (thesis Eq. 29)",
        );
        ui.weak(format!("over {} points", st.views.n_points));
    });
    let per_angle: Vec<String> = st
        .views
        .angles
        .iter()
        .map(|a| format!("{}°: {}", a.label, fmt_delta(a.delta)))
        .collect();
    if per_angle.len() > 1 {
        ui.weak(per_angle.join("  "));
    }
    ui.horizontal(|ui| {
        if ui.button("Reset parameters").clicked() {
            st.set_params(START_PARAMS);
        }
        if ui.button("Unlock all").clicked() {
            st.locked = [false; 6];
        }
    });
    egui::CollapsingHeader::new("Bounds")
        .id_salt("bounds")
        .show(ui, |ui| bounds_grid(ui, st));
}

fn bounds_grid(ui: &mut egui::Ui, st: &mut ViewerState) {
    let mut failed = None;
    egui::Grid::new("bounds_grid")
        .num_columns(3)
        .show(ui, |ui| {
            ui.strong("parameter");
            ui.strong("lower");
            ui.strong("upper");
            ui.end_row();
            for (i, name) in PARAM_NAMES.iter().enumerate() {
                ui.label(*name);
                let (mut lo, mut hi) = (st.bounds.lo[i], st.bounds.hi[i]);
                let speed = (hi - lo).abs() * 1e-3;
                let a = ui.add(egui::DragValue::new(&mut lo).speed(speed));
                let b = ui.add(egui::DragValue::new(&mut hi).speed(speed));
                a.accessible_name(format!("lower bound of {name}"));
                b.accessible_name(format!("upper bound of {name}"));
                if (lo != st.bounds.lo[i] || hi != st.bounds.hi[i])
                    && let Err(e) = st.set_bounds(i, lo, hi)
                {
                    failed = Some(e);
                }
                ui.end_row();
            }
        });
    if let Some(e) = failed {
        st.fail("Bounds not changed", e);
    }
    if ui.button("Thesis bounds").clicked() {
        st.bounds = ParamSpace::default();
        st.set_params(st.params);
    }
}
