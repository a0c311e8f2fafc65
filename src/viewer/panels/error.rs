//! The error panel (what failed, in the words of the library's error) and the status line.

use crate::viewer::state::ViewerState;

/// The error panel above the plot, with a button that dismisses it; else the last notice.
pub fn show(ui: &mut egui::Ui, st: &mut ViewerState) {
    if let Some(err) = &st.error {
        let mut dismiss = false;
        egui::Frame::new()
            .fill(ui.visuals().extreme_bg_color)
            .stroke(egui::Stroke::new(1.5, ui.visuals().error_fg_color))
            .corner_radius(4.0)
            .inner_margin(8.0)
            .show(ui, |ui| {
                ui.set_width(ui.available_width());
                ui.horizontal(|ui| {
                    ui.colored_label(
                        ui.visuals().error_fg_color,
                        egui::RichText::new(&err.title).strong(),
                    );
                    ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                        dismiss = ui.button("Dismiss").clicked();
                    });
                });
                ui.label(&err.message);
            });
        if dismiss {
            st.error = None;
        }
        ui.add_space(4.0);
    } else if let Some(n) = &st.notice {
        ui.weak(n);
    }
}
