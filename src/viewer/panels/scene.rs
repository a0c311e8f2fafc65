//! The scene picker: material, wavelength, channel, incidence groups, backscatter truncation.

use crate::data::same_angle;
use crate::viewer::state::ViewerState;

pub fn show(ui: &mut egui::Ui, st: &mut ViewerState) {
    ui.heading("Scene");
    if st.data.is_none() {
        ui.weak("No data loaded: open a file or pick an example above.");
        return;
    }
    let choices = st.choices();
    let mut sel = st.selection.clone();
    egui::Grid::new("scene_grid")
        .num_columns(2)
        .spacing([8.0, 4.0])
        .show(ui, |ui| {
            let l = ui.label("Material");
            egui::ComboBox::from_id_salt("material")
                .selected_text(sel.material.clone().unwrap_or_default())
                .width(190.0)
                .show_ui(ui, |ui| {
                    for m in &choices.materials {
                        ui.selectable_value(&mut sel.material, Some(m.clone()), m);
                    }
                })
                .response
                .labelled_by(l.id);
            ui.end_row();

            let l = ui.label("Wavelength");
            egui::ComboBox::from_id_salt("wavelength")
                .selected_text(
                    sel.wavelength_um
                        .map(|w| format!("{w} um"))
                        .unwrap_or_default(),
                )
                .show_ui(ui, |ui| {
                    for &w in &choices.wavelengths {
                        ui.selectable_value(&mut sel.wavelength_um, Some(w), format!("{w} um"));
                    }
                })
                .response
                .labelled_by(l.id);
            ui.end_row();

            let l = ui.label("Channel");
            egui::ComboBox::from_id_salt("channel")
                .selected_text(sel.channel.map(|c| c.name()).unwrap_or_default())
                .show_ui(ui, |ui| {
                    for &c in &choices.channels {
                        ui.selectable_value(&mut sel.channel, Some(c), c.name());
                    }
                })
                .response
                .labelled_by(l.id);
            ui.end_row();
        });
    ui.label("Incident angles");
    ui.horizontal_wrapped(|ui| {
        for g in &st.groups {
            let t = g.angle_deg;
            let mut on = sel.theta_i_deg.iter().any(|&x| same_angle(x, t));
            let r = ui
                .checkbox(&mut on, format!("{}°", g.label))
                .on_hover_text(format!("theta_i = {} deg: {} points", g.label, g.n_points));
            if r.changed() {
                if on {
                    sel.theta_i_deg.push(t);
                    sel.theta_i_deg.sort_by(f64::total_cmp);
                } else {
                    sel.theta_i_deg.retain(|&x| !same_angle(x, t));
                }
            }
        }
    });
    ui.checkbox(
        &mut sel.truncate_backscatter,
        "Drop the backscatter side (theta_s <= 0)",
    );
    if let Some(note) = st.scene.as_ref().and_then(|s| s.grouping_note.clone()) {
        ui.weak(note);
    }
    if sel != st.selection {
        st.set_selection(sel);
    }
    match (&st.scene, &st.scene_error) {
        (Some(s), _) => {
            ui.weak(format!("{} points", s.points.len()));
        }
        (None, Some(e)) => {
            ui.colored_label(ui.visuals().error_fg_color, e);
        }
        _ => {}
    }
}
