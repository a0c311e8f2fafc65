//! The egui panels. Each reads the state and changes it only through plain field edits and
//! the state's actions; none computes a model curve or a fit (that is `views` and `worker`).

pub mod cross;
pub mod error;
pub mod fit;
pub mod params;
pub mod plots;
pub mod results;
pub mod scene;
pub mod toolbar;

use egui::Color32;
use egui_plot::MarkerShape;

use crate::report::tables::Table;

/// The Okabe-Ito palette in the order of `report::plot` (keep the two in sync), so that an
/// incident angle has the same colour in the window and in the exported PNG. On a dark
/// background its black becomes light grey.
pub fn angle_color(i: usize, dark: bool) -> Color32 {
    const PALETTE: [Color32; 8] = [
        Color32::from_rgb(0, 114, 178),
        Color32::from_rgb(213, 94, 0),
        Color32::from_rgb(0, 158, 115),
        Color32::from_rgb(204, 121, 167),
        Color32::from_rgb(230, 159, 0),
        Color32::from_rgb(86, 180, 233),
        Color32::from_rgb(0, 0, 0),
        Color32::from_rgb(240, 228, 66),
    ];
    let c = PALETTE[i % PALETTE.len()];
    if dark && c == Color32::from_rgb(0, 0, 0) {
        Color32::from_gray(220)
    } else {
        c
    }
}

/// The marker of an incident angle, in the order of `report::plot` (circle, triangle, square,
/// diamond), shifted once per palette cycle.
pub fn angle_marker(i: usize) -> MarkerShape {
    const MARKERS: [MarkerShape; 4] = [
        MarkerShape::Circle,
        MarkerShape::Up,
        MarkerShape::Square,
        MarkerShape::Diamond,
    ];
    MARKERS[(i + i / 8) % MARKERS.len()]
}

/// A log error for display: four decimals, or "-" where the model is not finite.
pub fn fmt_delta(d: f64) -> String {
    if d.is_finite() {
        format!("{d:.4}")
    } else {
        "-".into()
    }
}

/// A report table (`report::tables`) as an egui grid: header strong, first column left, the
/// rest right-aligned, notes below. `extra` adds cells after each row (e.g. buttons).
pub fn table_grid(
    ui: &mut egui::Ui,
    id: &str,
    table: &Table,
    mut extra: impl FnMut(&mut egui::Ui, &[String]),
) {
    egui::Grid::new(id)
        .striped(true)
        .spacing([14.0, 3.0])
        .show(ui, |ui| {
            for h in &table.header {
                ui.strong(h);
            }
            ui.end_row();
            for row in &table.rows {
                for (i, cell) in row.iter().enumerate() {
                    if i == 0 {
                        ui.label(cell);
                    } else {
                        ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                            ui.monospace(cell);
                        });
                    }
                }
                extra(ui, row);
                ui.end_row();
            }
        });
    for n in &table.notes {
        ui.small(n);
    }
}
