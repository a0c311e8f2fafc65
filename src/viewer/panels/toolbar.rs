//! The top bar: the data file (a path, or one of the bundled examples), parameter sets,
//! and reports (the PNG export sits above the plot). There is no system file dialog: paths are typed (relative to
//! the folder the viewer was started in).

use crate::viewer::files::EXAMPLES;
use crate::viewer::state::ViewerState;

/// A labelled path field; returns whether Enter was pressed in it.
fn path_field(ui: &mut egui::Ui, label: &str, text: &mut String, width: f32) -> bool {
    let l = ui.label(label);
    let r = ui
        .add(egui::TextEdit::singleline(text).desired_width(width))
        .labelled_by(l.id);
    r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter))
}

pub fn show(ui: &mut egui::Ui, st: &mut ViewerState) {
    ui.horizontal_wrapped(|ui| {
        let enter = path_field(ui, "Data file", &mut st.paths.data, 240.0);
        if ui.button("Open").clicked() || enter {
            let p = st.paths.data.clone();
            st.open_data(&p);
        }
        ui.menu_button("Examples", |ui| {
            for ex in EXAMPLES {
                if ui.button(ex.name).on_hover_text(ex.path).clicked() {
                    st.open_data(ex.path);
                    ui.close();
                }
            }
        });
        ui.separator();
        path_field(ui, "Parameters", &mut st.paths.params, 90.0);
        if ui
            .button("Load")
            .on_hover_text("Load a parameter set (or a report's 'all' fit)")
            .clicked()
        {
            let p = st.paths.params.clone();
            st.load_params_file(&p);
        }
        if ui
            .button("Save")
            .on_hover_text("Save the parameters, locks, bounds and model")
            .clicked()
        {
            let p = st.paths.params.clone();
            st.save_params_file(&p);
        }
        ui.separator();
        path_field(ui, "Report", &mut st.paths.report, 90.0);
        if ui.button("Load report").clicked() {
            let p = st.paths.report.clone();
            st.open_report(&p);
        }
        if ui
            .add_enabled(st.results.is_some(), egui::Button::new("Save report"))
            .clicked()
        {
            let p = st.paths.report.clone();
            st.save_report_file(&p);
        }
    });
}
