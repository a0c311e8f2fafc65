//! The plots (egui_plot): log BRDF against signed theta_s with the data as markers and the
//! model curves (current parameters solid and wider, per-angle fits solid, 'all' fit dashed,
//! one colour per incident angle, as in the CLI's figures); the residuals ln x - ln f; the
//! error against time of the last fit; for out-of-plane scenes the hemisphere (data, model
//! and residual as polar plots of colour-coded markers with their colour bars, as in the
//! CLI's hemisphere figures). The BRDF axis shows log10 values labelled as powers of ten.

use egui_plot::{
    GridInput, GridMark, HoverPosition, Legend, Line, LineStyle, Plot, PlotPoints, Points,
    uniform_grid_spacer,
};

use crate::report::plot::{Series, brdf_ticks, diverging, residual_ticks, viridis};
use crate::viewer::hemi_view::{ColourLayer, LEVELS, PlotKind, level_centre, polar_xy};
use crate::viewer::panels::{angle_color, angle_marker, fmt_delta};
use crate::viewer::state::{ResidualSource, Show, ViewerState};
use crate::viewer::views::AngleView;

/// "1e-3" at whole decades, else three significant digits.
fn power_label(log10: f64) -> String {
    if (log10 - log10.round()).abs() < 1e-9 {
        format!("1e{}", log10.round() as i64)
    } else {
        format!("{:.2e}", 10f64.powf(log10))
    }
}

/// Grid marks of a log10 axis: whole decades (every second one beyond 12 decades), and the
/// 2..9 multiples as thin lines when at most 8 decades are on show.
fn decade_marks(input: GridInput) -> Vec<GridMark> {
    let (lo, hi) = input.bounds;
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 || span > 400.0 {
        return Vec::new();
    }
    let step = if span <= 12.0 {
        1.0
    } else {
        (span / 12.0).ceil()
    };
    let mut out = Vec::new();
    let (k0, k1) = ((lo / step).floor() as i64, (hi / step).ceil() as i64);
    for k in k0..=k1 {
        let v = k as f64 * step;
        out.push(GridMark {
            value: v,
            step_size: step,
        });
        if step == 1.0 && span <= 8.0 {
            for m in 2..=9 {
                let x = v + f64::from(m).log10();
                if x > lo && x < hi {
                    out.push(GridMark {
                        value: x,
                        step_size: 0.1,
                    });
                }
            }
        }
    }
    out
}

/// The label of a log10 axis mark: decades as powers of ten; the thin marks only when less
/// than two decades are on show.
fn decade_label(mark: GridMark, range: &std::ops::RangeInclusive<f64>) -> String {
    let span = range.end() - range.start();
    if mark.step_size >= 1.0 || span < 2.0 {
        power_label(mark.value)
    } else {
        String::new()
    }
}

/// Grid marks of the theta_s axis: 30 degrees labelled, 10 and 5 degrees as lines.
fn angle_marks(input: GridInput) -> [f64; 3] {
    let span = input.bounds.1 - input.bounds.0;
    if span > 60.0 {
        [5.0, 10.0, 30.0]
    } else if span > 12.0 {
        [1.0, 5.0, 10.0]
    } else {
        [0.1, 0.5, 1.0]
    }
}

/// (theta_s, log10 y) of the points that can be drawn on a log axis.
fn log_points(s: &Series) -> PlotPoints<'static> {
    s.points
        .iter()
        .filter(|&&(x, y)| x.is_finite() && y > 0.0 && y.is_finite())
        .map(|&(x, y)| [x, y.log10()])
        .collect()
}

/// Below this height a plot has no legend (it would cover the data).
const LEGEND_MIN_HEIGHT: f32 = 280.0;

fn brdf_plot<'a>(
    ui: &egui::Ui,
    id: impl egui::AsIdSalt,
    log_range: Option<(f64, f64)>,
) -> Plot<'a> {
    let (lo, hi) = log_range.unwrap_or((-3.0, 1.0));
    let lo = (lo - 0.5).floor().max(hi - 14.0);
    let hi = (hi + 0.5).ceil();
    let mut plot = Plot::new(id);
    if ui.available_height() >= LEGEND_MIN_HEIGHT {
        plot = plot.legend(
            Legend::default()
                .position(egui_plot::Corner::LeftTop)
                .follow_insertion_order(true),
        );
    }
    plot.x_axis_label("theta_s (deg)")
        .y_axis_label("BRDF (1/sr)")
        .default_x_bounds(-90.0, 90.0)
        .default_y_bounds(lo, hi)
        .x_grid_spacer(uniform_grid_spacer(angle_marks))
        .y_grid_spacer(decade_marks)
        .y_axis_formatter(decade_label)
        .label_formatter(|h| {
            let (name, p) = hover_name_and_position(h);
            Some(format!(
                "{name}theta_s = {:.1} deg\nBRDF = {:.3e}",
                p.x,
                10f64.powf(p.y)
            ))
        })
}

/// Draws data markers and curves of some incident angles into a BRDF plot.
fn draw_angles(plot_ui: &mut egui_plot::PlotUi<'_>, angles: &[AngleView], show: Show, dark: bool) {
    for (i, a) in angles.iter().enumerate() {
        let c = angle_color(i, dark);
        if show.per_angle
            && let Some(s) = &a.per_angle
        {
            plot_ui.line(
                Line::new(s.label.clone(), log_points(s))
                    .color(c)
                    .width(1.5),
            );
        }
        if show.all
            && let Some(s) = &a.all
        {
            plot_ui.line(
                Line::new(s.label.clone(), log_points(s))
                    .color(c)
                    .width(1.5)
                    .style(LineStyle::dashed_loose()),
            );
        }
        if show.current {
            plot_ui.line(
                Line::new(a.current.label.clone(), log_points(&a.current))
                    .color(c.gamma_multiply(0.8))
                    .width(2.5),
            );
        }
        plot_ui.points(
            Points::new(a.data.label.clone(), log_points(&a.data))
                .color(c)
                .shape(angle_marker(i))
                .radius(2.2)
                .filled(true),
        );
    }
}

/// The curve toggles and the PNG export above the main plot.
fn plot_header(ui: &mut egui::Ui, st: &mut ViewerState) {
    ui.horizontal_wrapped(|ui| {
        ui.checkbox(&mut st.show.current, "model (current parameters)");
        let has_fits = st.results_match_scene();
        ui.add_enabled_ui(has_fits, |ui| {
            ui.checkbox(&mut st.show.per_angle, "per-angle fits");
            ui.checkbox(&mut st.show.all, "'all' fit (dashed)");
        });
        ui.separator();
        ui.add(egui::TextEdit::singleline(&mut st.paths.png).desired_width(120.0))
            .accessible_name("PNG file");
        if ui
            .button("Export PNG")
            .on_hover_text("Write the plot as a 1000x700 PNG (the figure of rrfit fit --out)")
            .clicked()
        {
            let p = st.paths.png.clone();
            st.export_png_file(&p);
        }
    });
    let title = match &st.scene {
        Some(s) => s.label(),
        None => st
            .scene_error
            .clone()
            .unwrap_or_else(|| "no scene selected".into()),
    };
    ui.horizontal_wrapped(|ui| {
        ui.label(egui::RichText::new(title).strong());
        if st.results.is_some() && !st.results_match_scene() {
            ui.weak("(the results on show were fitted on another scene)");
        }
        ui.weak("drag to pan, scroll to zoom, double-click to reset");
    });
}

/// The main plot: data, current model, fits; or the hemisphere of an out-of-plane scene.
pub fn main_plot(ui: &mut egui::Ui, st: &mut ViewerState) {
    plot_kind_choice(ui, st);
    if st.views.plot_kind(st.plot) == PlotKind::Hemisphere {
        hemisphere_view(ui, st);
        return;
    }
    plot_header(ui, st);
    let dark = ui.visuals().dark_mode;
    let show = st.show;
    brdf_plot(ui, ("brdf", st.scene_rev), st.views.log_range).show(ui, |plot_ui| {
        draw_angles(plot_ui, &st.views.angles, show, dark);
        crate::viewer::overlay::draw(plot_ui, &st.overlay, show, dark);
    });
}

/// The residuals ln x - ln f of the chosen source against theta_s, one colour per angle.
pub fn residual_plot(ui: &mut egui::Ui, st: &mut ViewerState) {
    ui.horizontal(|ui| {
        let l = ui.label("Residuals ln x - ln f of");
        egui::ComboBox::from_id_salt("residual_source")
            .selected_text(st.residual_source.name())
            .show_ui(ui, |ui| {
                for r in crate::viewer::state::ResidualSource::ALL {
                    ui.selectable_value(&mut st.residual_source, r, r.name());
                }
            })
            .response
            .labelled_by(l.id);
    });
    let dark = ui.visuals().dark_mode;
    let empty = st.views.angles.iter().all(|a| a.residuals.is_empty());
    if empty {
        ui.weak("no fit of this kind on show for the selected scene");
    }
    Plot::new(("residuals", st.scene_rev))
        .legend(Legend::default())
        .x_axis_label("theta_s (deg)")
        .y_axis_label("ln x - ln f")
        .default_x_bounds(-90.0, 90.0)
        .x_grid_spacer(uniform_grid_spacer(angle_marks))
        .show(ui, |plot_ui| {
            plot_ui.hline(
                egui_plot::HLine::new("", 0.0)
                    .color(ui_gray(dark))
                    .width(1.0),
            );
            for (i, a) in st.views.angles.iter().enumerate() {
                if a.residuals.is_empty() {
                    continue;
                }
                let pts: PlotPoints<'_> = a
                    .residuals
                    .iter()
                    .copied()
                    .filter(|p| p[1].is_finite())
                    .collect();
                plot_ui.points(
                    Points::new(format!("{}°", a.label), pts)
                        .color(angle_color(i, dark))
                        .shape(angle_marker(i))
                        .radius(2.0)
                        .filled(true),
                );
            }
        });
}

fn ui_gray(dark: bool) -> egui::Color32 {
    if dark {
        egui::Color32::from_gray(160)
    } else {
        egui::Color32::from_gray(90)
    }
}

/// The best log error against run time of each fit on show (log10 axis).
pub fn trace_plot(ui: &mut egui::Ui, st: &ViewerState) {
    if st.views.traces.is_empty() {
        ui.weak("Run a fit (or load a report) to see its error against time.");
        return;
    }
    ui.label("Best log error so far against time since the start of each fit (search, then each Levenberg-Marquardt iteration)");
    let dark = ui.visuals().dark_mode;
    Plot::new(("trace", st.results_rev))
        .legend(Legend::default())
        .x_axis_label("time (s)")
        .y_axis_label("log error delta")
        .y_grid_spacer(decade_marks)
        .y_axis_formatter(decade_label)
        .show(ui, |plot_ui| {
            for (i, (label, pts)) in st.views.traces.iter().enumerate() {
                let pts: PlotPoints<'_> = pts
                    .iter()
                    .filter(|p| p[0].is_finite() && p[1] > 0.0 && p[1].is_finite())
                    .map(|p| [p[0], p[1].log10()])
                    .collect();
                plot_ui.line(
                    Line::new(label.clone(), pts)
                        .color(angle_color(i, dark))
                        .width(1.5),
                );
            }
        });
}

/// The cross-term channel: its data and the current model in that channel.
pub fn cross_plot(ui: &mut egui::Ui, st: &ViewerState) {
    let Some(cross) = &st.views.cross else {
        return;
    };
    let dark = ui.visuals().dark_mode;
    let show = Show {
        current: true,
        per_angle: false,
        all: false,
    };
    brdf_plot(
        ui,
        ("cross", st.scene_rev, cross.channel),
        st.views.log_range,
    )
    .show(ui, |plot_ui| {
        draw_angles(plot_ui, &cross.angles, show, dark);
    });
}

/// Curves or hemisphere, offered where the scene has out-of-plane rows.
fn plot_kind_choice(ui: &mut egui::Ui, st: &mut ViewerState) {
    if !st.views.out_of_plane {
        return;
    }
    let before = st.views.plot_kind(st.plot);
    let mut kind = before;
    ui.horizontal(|ui| {
        ui.label("Plot:");
        ui.selectable_value(&mut kind, PlotKind::Hemisphere, "hemisphere")
            .on_hover_text("Data, model and residual over the scattering hemisphere");
        ui.selectable_value(&mut kind, PlotKind::Curves, "in-plane curves")
            .on_hover_text("The rows in the plane of incidence against signed theta_s");
    });
    if kind != before {
        st.plot.kind = Some(kind);
        st.refresh_views();
    }
}

/// The incidence group, the model on show and the delta above the hemisphere plots.
fn hemisphere_header(ui: &mut egui::Ui, st: &mut ViewerState) {
    let before = (st.plot.span, st.residual_source);
    ui.horizontal_wrapped(|ui| {
        let hemi = &st.views.hemi;
        let current = hemi
            .groups
            .get(hemi.span)
            .map(|g| format!("{}°", g.label))
            .unwrap_or_else(|| "-".into());
        let l = ui.label("theta_i");
        egui::ComboBox::from_id_salt("hemi_span")
            .selected_text(current)
            .show_ui(ui, |ui| {
                for (i, g) in hemi.groups.iter().enumerate() {
                    ui.selectable_value(&mut st.plot.span, i, format!("{}°", g.label));
                }
            })
            .response
            .labelled_by(l.id);
        let l = ui.label("model");
        egui::ComboBox::from_id_salt("hemi_model")
            .selected_text(st.residual_source.name())
            .show_ui(ui, |ui| {
                for r in ResidualSource::ALL {
                    ui.selectable_value(&mut st.residual_source, r, r.name());
                }
            })
            .response
            .labelled_by(l.id);
        let hemi = &st.views.hemi;
        ui.label(format!(
            "{} directions, delta {}",
            hemi.samples.len(),
            fmt_delta(hemi.delta)
        ));
    });
    if (st.plot.span, st.residual_source) != before {
        st.refresh_views();
    }
}

/// Width of a colour bar with its labels.
const BAR_SPACE: f32 = 78.0;

/// Data, model and residual over the hemisphere, with the BRDF and residual colour bars.
fn hemisphere_view(ui: &mut egui::Ui, st: &mut ViewerState) {
    hemisphere_header(ui, st);
    let title = st.scene.as_ref().map(|s| s.label()).unwrap_or_default();
    ui.label(egui::RichText::new(title).strong());
    let hemi = &st.views.hemi;
    if hemi.samples.is_empty() {
        ui.weak("no rows of this channel at the chosen incidence");
        return;
    }
    let spacing = ui.spacing().item_spacing.x;
    let width = ui.available_width() - 2.0 * BAR_SPACE - 5.0 * spacing;
    let size = (width / 3.0).min(ui.available_height() - 30.0).max(120.0);
    let radius = marker_radius(hemi.samples.len(), size);
    let dark = ui.visuals().dark_mode;
    let specular = hemi
        .groups
        .get(hemi.span)
        .map(|g| (g.range.lo_deg, g.range.hi_deg.min(90.0)))
        .unwrap_or((f64::NAN, f64::NAN));
    let model_caption = format!("model: {}", hemi.model_label);
    let panels = [
        ("hemi_data", "data"),
        ("hemi_model", model_caption.as_str()),
        ("hemi_residual", "residual ln x - ln f"),
    ];
    let plot = |ui: &mut egui::Ui, k: usize| {
        let (id, caption) = panels[k];
        let look = PolarLook {
            size,
            radius,
            specular,
            dark,
        };
        polar_plot(ui, id, caption, &hemi.layers[k], look);
    };
    ui.horizontal_top(|ui| {
        plot(ui, 0);
        plot(ui, 1);
        let brdf = hemi.log_range.map(viewer_brdf_ticks).unwrap_or_default();
        colour_bar(ui, "BRDF (1/sr)", size, &brdf, viridis);
        plot(ui, 2);
        let res = hemi.residual_half.map(residual_ticks).unwrap_or_default();
        colour_bar(ui, "ln x - ln f", size, &res, diverging);
    });
    ui.weak(
        "radius theta_s (0-90°), angle phi_s from the forward direction (0° right, source at \
         180°); + the specular direction",
    );
}

/// The ticks of the PNG's BRDF colour bar, labelled "2e-2" (the window's font has no
/// superscripts).
fn viewer_brdf_ticks((lo, hi): (f64, f64)) -> Vec<(f64, String)> {
    brdf_ticks(lo, hi)
        .into_iter()
        .map(|(t, _)| (t, format!("{:.0e}", 10f64.powf(lo + t * (hi - lo)))))
        .collect()
}

/// Half the spacing of n directions over a disc of `size` pixels, within 1.5 and 6 points.
fn marker_radius(n: usize, size: f32) -> f32 {
    let r = 0.5 * size / 2.0 * (std::f32::consts::PI / n.max(1) as f32).sqrt();
    r.clamp(1.5, 6.0)
}

fn color_of(rgb: [u8; 3]) -> egui::Color32 {
    egui::Color32::from_rgb(rgb[0], rgb[1], rgb[2])
}

/// How a polar plot is drawn: its size, the marker radius (points), the specular
/// direction's theta_s range and the theme.
#[derive(Clone, Copy)]
struct PolarLook {
    size: f32,
    radius: f32,
    specular: (f64, f64),
    dark: bool,
}

/// One polar plot: rings at 30, 60, 90 degrees, spokes every 45, the layers' markers.
fn polar_plot(ui: &mut egui::Ui, id: &str, caption: &str, layers: &[ColourLayer], look: PolarLook) {
    let PolarLook {
        size,
        radius,
        specular,
        dark,
    } = look;
    ui.vertical(|ui| {
        ui.label(caption);
        let grid = ui_gray(dark).gamma_multiply(0.6);
        Plot::new(id)
            .width(size)
            .height(size)
            .data_aspect(1.0)
            .show_axes(false)
            .show_grid(false)
            .default_x_bounds(-100.0, 100.0)
            .default_y_bounds(-100.0, 100.0)
            .label_formatter(|h| {
                let (name, p) = hover_name_and_position(h);
                let ts = p.x.hypot(p.y);
                let phi = p.y.atan2(p.x).to_degrees();
                Some(format!("{name}theta_s = {ts:.1} deg\nphi_s = {phi:.1} deg"))
            })
            .show(ui, |plot_ui| {
                for ts in [30.0, 60.0, 90.0] {
                    let ring: PlotPoints<'_> = (0..=120)
                        .map(|k| polar_xy(ts, 3.0 * f64::from(k)))
                        .collect();
                    plot_ui.line(Line::new("", ring).color(grid).width(1.0));
                    plot_ui.text(egui_plot::Text::new(
                        "",
                        polar_xy(ts + 4.0, 112.5).into(),
                        format!("{ts:.0}°"),
                    ));
                }
                for k in 0..8 {
                    let phi = 45.0 * f64::from(k);
                    let spoke: PlotPoints<'_> = vec![[0.0, 0.0], polar_xy(90.0, phi)].into();
                    plot_ui.line(Line::new("", spoke).color(grid).width(0.5));
                }
                let specular: PlotPoints<'_> =
                    vec![polar_xy(specular.0, 0.0), polar_xy(specular.1, 0.0)].into();
                plot_ui.points(
                    Points::new("specular direction", specular)
                        .shape(egui_plot::MarkerShape::Plus)
                        .color(ui_gray(dark))
                        .radius(6.0),
                );
                for l in layers {
                    plot_ui.points(
                        Points::new(layer_name(l), l.points.clone())
                            .color(color_of(l.rgb))
                            .radius(radius)
                            .filled(true),
                    );
                }
            });
    });
}

fn layer_name(l: &ColourLayer) -> String {
    format!("level {} of {LEVELS}", l.level + 1)
}

/// A vertical colour bar of `colour(t)`, t = 0 at the bottom, with its ticks.
fn colour_bar(
    ui: &mut egui::Ui,
    caption: &str,
    height: f32,
    ticks: &[(f64, String)],
    colour: fn(f64) -> plotters::style::RGBColor,
) {
    ui.vertical(|ui| {
        ui.label(caption);
        let (rect, _) = ui.allocate_exact_size(egui::vec2(BAR_SPACE, height), egui::Sense::hover());
        let bar = egui::Rect::from_min_size(
            rect.min + egui::vec2(4.0, 8.0),
            egui::vec2(16.0, height - 16.0),
        );
        let painter = ui.painter_at(rect);
        let steps = 2 * LEVELS;
        for k in 0..steps {
            let t0 = k as f32 / steps as f32;
            let t1 = (k + 1) as f32 / steps as f32;
            let c = colour(level_centre(k * LEVELS / steps));
            let r = egui::Rect::from_x_y_ranges(
                bar.x_range(),
                (bar.bottom() - t1 * bar.height())..=(bar.bottom() - t0 * bar.height()),
            );
            painter.rect_filled(r, 0.0, egui::Color32::from_rgb(c.0, c.1, c.2));
        }
        let text = ui.visuals().text_color();
        painter.rect_stroke(
            bar,
            0.0,
            egui::Stroke::new(1.0, text),
            egui::StrokeKind::Outside,
        );
        for (t, label) in ticks {
            let y = bar.bottom() - *t as f32 * bar.height();
            painter.line_segment(
                [egui::pos2(bar.right(), y), egui::pos2(bar.right() + 4.0, y)],
                egui::Stroke::new(1.0, text),
            );
            painter.text(
                egui::pos2(bar.right() + 6.0, y),
                egui::Align2::LEFT_CENTER,
                label,
                egui::FontId::proportional(11.0),
                text,
            );
        }
    });
}

/// The hovered series' name (with a line break; empty away from data) and the plot position.
fn hover_name_and_position(h: &HoverPosition<'_>) -> (String, egui_plot::PlotPoint) {
    match h {
        HoverPosition::NearDataPoint {
            plot_name,
            position,
            ..
        } => (format!("{plot_name}\n"), *position),
        HoverPosition::Elsewhere { position } => (String::new(), *position),
    }
}
