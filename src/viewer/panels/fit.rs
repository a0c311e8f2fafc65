//! The fit settings, the Fit and Cancel buttons and the progress of a run.

use crate::cli::BackendChoice;
use crate::fit::FitMode;
use crate::report::compare::all_models;
use crate::viewer::app::{Action, FitStatus};
use crate::viewer::panels::fmt_delta;
use crate::viewer::state::{CANDIDATES_LOG2_RANGE, ViewerState};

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
                    for b in BackendChoice::ALL {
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
                    action = Some(Action::Start);
                }
            }
            Some(s) => {
                let r = ui.add_enabled(!s.cancelling, egui::Button::new("Cancel"));
                if r.clicked() {
                    action = Some(Action::Cancel);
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
    ui.separator();
    overlay_rows(ui, st, running).or(action)
}

/// The second model: its pick, the button that fits it, and its deltas beside the first
/// model's.
fn overlay_rows(ui: &mut egui::Ui, st: &mut ViewerState, running: bool) -> Option<Action> {
    let mut action = None;
    ui.label("Second model (dotted curves over the first's)");
    ui.add_enabled_ui(!running, |ui| {
        ui.horizontal_wrapped(|ui| {
            let mut pick = st.overlay.model;
            ui.selectable_value(&mut pick, None, "none");
            for m in all_models() {
                ui.selectable_value(&mut pick, Some(m), m.name());
            }
            st.overlay.pick(pick);
        });
        let can = st.scene.is_some() && st.overlay.model.is_some();
        let r = ui
            .add_enabled(can, egui::Button::new("Fit second model"))
            .on_hover_text("Fit the selected scene with the second model, same settings");
        if r.clicked() {
            action = Some(Action::StartOverlay);
        }
    });
    let Some(run) = st.overlay.run_on(st.scene.as_ref()) else {
        if st.overlay.run.is_some() {
            ui.weak("(the second model's fits were made on another scene)");
        }
        return action;
    };
    let first = st
        .results
        .as_ref()
        .filter(|_| st.results_match_scene())
        .map(|r| (r.spec.kind, &r.fits.fits));
    for f in &run.fits.fits {
        let mut text = format!(
            "{} fit {}: delta {}",
            run.spec.kind,
            f.label,
            fmt_delta(f.log_error)
        );
        if let Some((k, fits)) = first
            && let Some(g) = fits.iter().find(|g| g.label == f.label)
        {
            text.push_str(&format!(" ({k} {})", fmt_delta(g.log_error)));
        }
        ui.weak(text);
    }
    action
}
