//! The fit settings, the Fit and Cancel buttons and the progress of a run.

use crate::fit::FitMode;
use crate::viewer::app::{Action, FitStatus};
use crate::viewer::panels::fmt_delta;
use crate::viewer::state::{BackendPref, CANDIDATES_LOG2_RANGE, ViewerState};

pub fn show(
    ui: &mut egui::Ui,
    st: &mut ViewerState,
    status: Option<&FitStatus>,
    gpu_note: &str,
) -> Option<Action> {
    ui.heading("Fit");
    let running = status.is_some();
    let mut action = None;
    ui.add_enabled_ui(!running, |ui| {
        let s = &mut st.settings;
        ui.horizontal(|ui| {
            ui.radio_value(&mut s.mode, FitMode::PerAngle, "per angle");
            ui.radio_value(&mut s.mode, FitMode::All, "'all'");
            ui.radio_value(&mut s.mode, FitMode::Both, "both");
        });
        ui.add(
            egui::Slider::new(&mut s.candidates_log2, CANDIDATES_LOG2_RANGE)
                .text("candidates (log2)"),
        )
        .on_hover_text("The search scores 2^k candidate parameter sets per fit");
        ui.horizontal(|ui| {
            let l = ui.label("top K");
            ui.add(egui::DragValue::new(&mut s.top_k).range(1..=256))
                .labelled_by(l.id)
                .on_hover_text("Levenberg-Marquardt refinements per fit, one per basin");
            let l = ui.label("seed");
            ui.add(egui::DragValue::new(&mut s.seed)).labelled_by(l.id);
        });
        ui.horizontal(|ui| {
            let l = ui.label("Search on");
            egui::ComboBox::from_id_salt("backend")
                .selected_text(s.backend.name())
                .show_ui(ui, |ui| {
                    for b in BackendPref::ALL {
                        ui.selectable_value(&mut s.backend, b, b.name());
                    }
                })
                .response
                .labelled_by(l.id);
        });
    });
    if !gpu_note.is_empty() {
        ui.weak(gpu_note);
    }
    let locked: Vec<&str> = crate::model::PARAM_NAMES
        .iter()
        .zip(st.locked)
        .filter(|(_, l)| *l)
        .map(|(n, _)| *n)
        .collect();
    if !locked.is_empty() {
        ui.weak(format!("fixed in the fit: {}", locked.join(", ")));
    }
    ui.horizontal(|ui| {
        match status {
            None => {
                let can = st.scene.is_some();
                let r = ui
                    .add_enabled(can, egui::Button::new("Fit"))
                    .on_hover_text("Search and refine the selected scene (the full pipeline)");
                if r.clicked() {
                    action = Some(Action::StartFit);
                }
            }
            Some(s) => {
                let r = ui.add_enabled(!s.cancelling, egui::Button::new("Cancel"));
                if r.clicked() {
                    action = Some(Action::CancelFit);
                }
            }
        }
        if st.results.is_some() && !running && ui.button("Clear results").clicked() {
            st.clear_results();
        }
    });
    if let Some(s) = status {
        let p = &s.progress;
        let frac = if p.total > 0 {
            p.done as f32 / p.total as f32
        } else {
            0.0
        };
        ui.add(
            egui::ProgressBar::new(frac)
                .text(format!("{}/{} fits, {:.1} s", p.done, p.total, s.elapsed))
                .animate(true),
        );
        let what = if s.cancelling {
            "cancelling after this fit".to_string()
        } else if p.current.is_empty() {
            "starting".to_string()
        } else {
            format!("fitting {} on {}", p.current, p.backend)
        };
        ui.weak(what);
        for (label, d) in &p.finished {
            ui.weak(format!("fit {label}: delta {}", fmt_delta(*d)));
        }
    }
    action
}
