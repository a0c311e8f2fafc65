//! The results on show: the parameter table of the thesis' layout (per angle, its "(All)" row,
//! 'all'; '*' marks a parameter at a bound) and the diagnostics (standard errors, basins, stop
//! reasons), as `rrfit fit` prints them, with a button per fit that takes its parameters.

use crate::model::Params;
use crate::report::tables::{diagnostics_table, parameter_table};
use crate::viewer::panels::table_grid;
use crate::viewer::state::ViewerState;

pub fn show(ui: &mut egui::Ui, st: &mut ViewerState) {
    let Some(run) = &st.results else {
        ui.weak("No results yet: press Fit, or load a report.");
        return;
    };
    ui.horizontal_wrapped(|ui| {
        ui.strong(format!(
            "{} {} um {}",
            run.fits.material,
            run.fits.wavelength_um,
            run.fits
                .channels
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join("+")
        ));
        ui.label(format!(
            "({} model, {} convention{}): {}",
            run.spec.kind,
            run.spec.convention,
            if run.fits.truncate_backscatter {
                ", theta_s > 0"
            } else {
                ""
            },
            run.origin
        ));
    });
    if let Some(n) = &run.note {
        ui.colored_label(ui.visuals().warn_fg_color, n);
    }
    let mut take: Option<Params> = None;
    egui::ScrollArea::both()
        .id_salt("results_scroll")
        .auto_shrink([false, true])
        .show(ui, |ui| {
            let fits = &run.fits.fits;
            table_grid(ui, "param_table", &parameter_table(&run.fits), |ui, row| {
                let label = row.first().map(String::as_str).unwrap_or("");
                match fits.iter().find(|f| f.label == label) {
                    Some(f) => {
                        if ui
                            .small_button("use")
                            .accessible_name(format!("use fit {label}"))
                            .on_hover_text("Set the controls to these parameters")
                            .clicked()
                        {
                            take = Some(f.params);
                        }
                    }
                    None => {
                        ui.label("");
                    }
                }
            });
            ui.add_space(6.0);
            egui::CollapsingHeader::new("Standard errors and diagnostics")
                .id_salt("diagnostics")
                .default_open(true)
                .show(ui, |ui| {
                    table_grid(ui, "diag_table", &diagnostics_table(&run.fits), |_, _| {});
                });
        });
    if let Some(p) = take {
        st.set_params(p);
    }
}
