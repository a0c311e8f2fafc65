//! The cross-term view: the current parameters applied to another channel of the same
//! material and wavelength, with delta per incident angle, and the thesis' cross-term table of
//! the fits on show (as `rrfit cross` prints it).

use crate::viewer::panels::{fmt_delta, plots, table_grid};
use crate::viewer::state::ViewerState;

pub fn show(ui: &mut egui::Ui, st: &mut ViewerState) {
    let channels: Vec<_> = st
        .choices()
        .channels
        .into_iter()
        .filter(|c| Some(*c) != st.selection.channel)
        .collect();
    if channels.is_empty() {
        ui.weak("The file holds no other channel of this material and wavelength.");
        return;
    }
    ui.columns(2, |cols| {
        let [left, right] = cols else {
            return;
        };
        left.horizontal(|ui| {
            let l = ui.label(format!(
                "Current parameters ({}) on channel",
                st.selection.channel.map(|c| c.name()).unwrap_or("-")
            ));
            egui::ComboBox::from_id_salt("cross_channel")
                .selected_text(st.cross_channel.map(|c| c.name()).unwrap_or("-"))
                .show_ui(ui, |ui| {
                    for &c in &channels {
                        ui.selectable_value(&mut st.cross_channel, Some(c), c.name());
                    }
                })
                .response
                .labelled_by(l.id);
        });
        if let Some(e) = &st.views.cross_error {
            left.colored_label(left.visuals().error_fg_color, e);
        }
        if let Some(cross) = &st.views.cross {
            left.horizontal(|ui| {
                ui.label("delta =");
                ui.strong(fmt_delta(cross.delta));
                ui.weak(format!("over {} points", cross.n_points));
            });
            left.weak(
                cross
                    .angles
                    .iter()
                    .map(|a| format!("{}°: {}", a.label, fmt_delta(a.delta)))
                    .collect::<Vec<_>>()
                    .join("  "),
            );
        }
        if let Some(t) = &st.views.cross_table {
            left.add_space(6.0);
            left.label("Cross terms of the fits on show (parameters fitted on X applied to Y):");
            egui::ScrollArea::both()
                .id_salt("cross_table_scroll")
                .show(left, |ui| table_grid(ui, "cross_table", t, |_, _| {}));
        }
        plots::cross_plot(right, st);
    });
}
