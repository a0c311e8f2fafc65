//! PNG plots of fits, residuals and optimiser traces (plotters, bitmap backend).
//!
//! All plots are 1000x700 PNGs with a plot panel on the left and a legend panel on the right, so
//! the legend never covers the data. Colours come from the Okabe-Ito palette (colour-blind
//! friendly); in the angle plots every incident angle also gets its own marker shape, so groups stay
//! distinguishable when the palette repeats (more than eight angles) or in grey-scale print.
//!
//! Files are written atomically: the image is rendered to a temporary `.png` in the target folder
//! and renamed onto `path` only once it is complete, so a failure never leaves a partial PNG.
//!
//! Points that cannot be plotted (non-finite coordinates, or y <= 0 on a log axis) are skipped;
//! a line is broken at such a point rather than joined across it. Lines are clipped to the axes.

use std::fmt::Display;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};

mod hemisphere;
pub use hemisphere::{
    ColourBar, HEMI_HEIGHT, HEMI_WIDTH, HemiPanel, HemisphereFigure, PolarSample, brdf_log_range,
    brdf_ticks, colour_bar_box, diverging, hemisphere_pixel, hemisphere_plot, residual_half_range,
    residual_ticks, viridis,
};

/// One curve or marker set: x = signed theta_s in degrees, y = BRDF in 1/sr (> 0; plotted on a
/// log axis). In [`residual_plot`] y is a residual instead (any sign, linear axis).
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Incident angle in degrees: series with the same theta_i share a colour (and marker shape).
    pub theta_i_deg: f64,
    /// (theta_s in degrees, value) pairs. Lines are drawn in the given order.
    pub points: Vec<(f64, f64)>,
}

/// Failure to write a plot. Nothing is left at the target path when this is returned.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The bundled font could not be registered with plotters.
    #[error("cannot register the bundled font assets/DejaVuSans.ttf: {0}")]
    Font(String),
    /// The temporary file in the target folder could not be created.
    #[error("cannot create a temporary file in {}: {message}", dir.display())]
    TempFile {
        /// The target's folder, where the temporary file goes.
        dir: PathBuf,
        /// The system's error message.
        message: String,
    },
    /// Rendering or PNG encoding failed.
    #[error("cannot draw {}: {message}", path.display())]
    Draw {
        /// The plot's target path.
        path: PathBuf,
        /// The renderer's or encoder's error message.
        message: String,
    },
    /// The finished image could not be moved onto the target path.
    #[error("cannot write {}: {message}", path.display())]
    Persist {
        /// The plot's target path.
        path: PathBuf,
        /// The system's error message from the rename.
        message: String,
    },
}

/// Image size in pixels.
pub const WIDTH: u32 = 1000;
/// Image size in pixels.
pub const HEIGHT: u32 = 700;

/// Width of the legend panel on the right.
const LEGEND_WIDTH: u32 = 240;
/// theta_s axis range in degrees.
const THETA_RANGE: Range<f64> = -90.0..90.0;
/// At most this many decades on a log axis (counted down from the top).
const MAX_DECADES: f64 = 14.0;
/// At least this many decades on a log axis (so that it has labelled ticks).
const MIN_DECADES: f64 = 2.0;
/// Curves may extend a BRDF axis at most this many decades below the lowest data point.
const CURVE_DECADES_BELOW_DATA: f64 = 2.0;

const FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
const FONT: &str = "sans-serif";

/// Okabe-Ito palette, ordered for contrast on white (yellow last).
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
    RGBColor(240, 228, 66),  // yellow
];

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type DrawResult = Result<(), String>;

fn msg<E: Display>(e: E) -> String {
    e.to_string()
}

fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            register_font(FONT, FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "not a valid TrueType font".to_string())
        })
        .clone()
        .map_err(PlotError::Font)
}

/// Renders `draw` into a temporary `WIDTH` x `HEIGHT` PNG next to `path`, then renames it onto
/// `path`.
fn write_png<F>(path: &Path, draw: F) -> Result<(), PlotError>
where
    F: FnOnce(&Area<'_>) -> DrawResult,
{
    write_png_sized(path, (WIDTH, HEIGHT), draw)
}

/// As [`write_png`], at any size.
fn write_png_sized<F>(path: &Path, size: (u32, u32), draw: F) -> Result<(), PlotError>
where
    F: FnOnce(&Area<'_>) -> DrawResult,
{
    ensure_font()?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".rrfit-plot-").suffix(".png");
    #[cfg(unix)]
    {
        // Like a plain File::create (0o666 less the umask), not tempfile's private 0o600.
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let tmp = builder.tempfile_in(dir).map_err(|e| PlotError::TempFile {
        dir: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let drawn = (|| -> DrawResult {
        let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            root.fill(&WHITE).map_err(msg)?;
            draw(&root)?;
            root.present().map_err(msg)?;
        }
        encode_png(tmp.as_file(), size, &rgb).map_err(msg)
    })();
    // On error `tmp` is dropped here, which deletes the temporary file.
    drawn.map_err(|message| PlotError::Draw {
        path: path.to_path_buf(),
        message,
    })?;
    tmp.persist(path).map_err(|e| PlotError::Persist {
        path: path.to_path_buf(),
        message: e.error.to_string(),
    })?;
    Ok(())
}

/// Writes an 8-bit RGB image as PNG (the png crate; plotters' own encoder would pull in the
/// whole image crate).
fn encode_png(
    file: &std::fs::File,
    size: (u32, u32),
    rgb: &[u8],
) -> Result<(), png::EncodingError> {
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), size.0, size.1);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()
}

/// Title strip on top, then (plot panel, legend panel).
fn layout<'a>(root: &Area<'a>, title: &str) -> Result<(Area<'a>, Area<'a>), String> {
    let body = if title.trim().is_empty() {
        root.clone()
    } else {
        root.titled(title, (FONT, 24).into_font()).map_err(msg)?
    };
    Ok(body.split_horizontally(WIDTH - LEGEND_WIDTH))
}

// ---------------------------------------------------------------------------------------------
// Styles and legend

#[derive(Debug, Clone, Copy, PartialEq)]
enum Marker {
    Circle,
    Triangle,
    Square,
    Diamond,
}

const MARKERS: [Marker; 4] = [
    Marker::Circle,
    Marker::Triangle,
    Marker::Square,
    Marker::Diamond,
];

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Points(Marker),
    Solid,
    Dashed,
}

struct LegendEntry {
    label: String,
    color: RGBColor,
    kind: Kind,
}

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Marker shape of group `i`; shifted once per palette cycle so that (colour, shape) pairs stay
/// unique for the first 32 groups.
fn marker(i: usize) -> Marker {
    MARKERS[(i + i / PALETTE.len()) % MARKERS.len()]
}

/// Distinct incident angles (sorted; non-finite ones last), which index colours and markers.
struct AngleGroups(Vec<f64>);

impl AngleGroups {
    fn new<'a>(series: impl IntoIterator<Item = &'a Series>) -> Self {
        let mut keys: Vec<f64> = Vec::new();
        for s in series {
            let t = s.theta_i_deg;
            if !keys.iter().any(|&k| same_angle(k, t)) {
                keys.push(t);
            }
        }
        keys.sort_by(|a, b| match (a.is_finite(), b.is_finite()) {
            (true, true) => a.total_cmp(b),
            (true, false) => std::cmp::Ordering::Less,
            (false, true) => std::cmp::Ordering::Greater,
            (false, false) => std::cmp::Ordering::Equal,
        });
        AngleGroups(keys)
    }

    fn index(&self, t: f64) -> usize {
        self.0.iter().position(|&k| same_angle(k, t)).unwrap_or(0)
    }
}

fn same_angle(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= 1e-9
}

fn draw_marker(area: &Area<'_>, (x, y): (i32, i32), m: Marker, c: RGBColor) -> DrawResult {
    let style = c.filled();
    let s = 4;
    match m {
        Marker::Circle => area.draw(&Circle::new((x, y), s, style)),
        Marker::Triangle => area.draw(&TriangleMarker::new((x, y), s + 1, style)),
        Marker::Square => area.draw(&Rectangle::new(
            [(x - s + 1, y - s + 1), (x + s - 1, y + s - 1)],
            style,
        )),
        Marker::Diamond => area.draw(&Polygon::new(
            vec![
                (x, y - s - 1),
                (x + s + 1, y),
                (x, y + s + 1),
                (x - s - 1, y),
            ],
            style,
        )),
    }
    .map_err(msg)
}

/// Shortens `text` (with an ellipsis) until it is at most `max_px` wide.
fn fit_text(area: &Area<'_>, text: &str, font: &TextStyle<'_>, max_px: u32) -> String {
    let fits = |s: &str| {
        area.estimate_text_size(s, font)
            .map(|(w, _)| w <= max_px)
            .unwrap_or(true)
    };
    if fits(text) {
        return text.to_string();
    }
    let mut chars: Vec<char> = text.chars().collect();
    while !chars.is_empty() {
        chars.pop();
        let s: String = chars.iter().collect::<String>() + "…";
        if fits(&s) {
            return s;
        }
    }
    "…".to_string()
}

/// Draws the legend entries top-down in the legend panel, shrinking rows (and, if needed,
/// dropping the tail with a "... more" note) so that everything fits.
fn draw_legend(area: &Area<'_>, entries: &[LegendEntry]) -> DrawResult {
    if entries.is_empty() {
        return Ok(());
    }
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    let top = 20;
    let avail = (h - top - 20).max(12);
    let n = entries.len() as i32;
    let row = (avail / n).clamp(13, 24);
    let font_px = (row - 6).clamp(10, 15);
    let max_rows = (avail / row).max(1) as usize;
    let (shown, more) = if entries.len() > max_rows {
        (max_rows - 1, entries.len() - (max_rows - 1))
    } else {
        (entries.len(), 0)
    };
    let rows = shown as i32 + i32::from(more > 0);
    let x0 = 8;
    let x1 = w - 10;
    area.draw(&Rectangle::new(
        [(x0, top - 8), (x1, top + rows * row + 4)],
        ShapeStyle::from(&RGBColor(150, 150, 150)).stroke_width(1),
    ))
    .map_err(msg)?;
    let font = (FONT, font_px).into_font();
    let text_x = x0 + 48;
    let text_w = (x1 - text_x - 4).max(10) as u32;
    for (i, e) in entries.iter().take(shown).enumerate() {
        let yc = top + i as i32 * row + row / 2 - 2;
        let (sx0, sx1) = (x0 + 8, x0 + 40);
        match e.kind {
            Kind::Points(m) => draw_marker(area, ((sx0 + sx1) / 2, yc), m, e.color)?,
            Kind::Solid => area
                .draw(&PathElement::new(
                    vec![(sx0, yc), (sx1, yc)],
                    e.color.stroke_width(2),
                ))
                .map_err(msg)?,
            Kind::Dashed => {
                for k in 0..3 {
                    let a = sx0 + k * 12;
                    area.draw(&PathElement::new(
                        vec![(a, yc), ((a + 8).min(sx1), yc)],
                        e.color.stroke_width(2),
                    ))
                    .map_err(msg)?;
                }
            }
        }
        let label = fit_text(area, &e.label, &TextStyle::from(font.clone()), text_w);
        let style = font.color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
        area.draw_text(&label, &style, (text_x, yc)).map_err(msg)?;
    }
    if more > 0 {
        let yc = top + shown as i32 * row + row / 2 - 2;
        let style = font
            .color(&RGBColor(80, 80, 80))
            .pos(Pos::new(HPos::Left, VPos::Center));
        area.draw_text(&format!("... {more} more"), &style, (text_x, yc))
            .map_err(msg)?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Data preparation

/// Splits a polyline into runs of plottable points (a point failing `ok` breaks the line).
fn runs(points: &[(f64, f64)], ok: impl Fn(f64, f64) -> bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for &(x, y) in points {
        if ok(x, y) {
            cur.push((x, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Liang-Barsky clipping of the segment a-b to the box [x0,x1] x [y0,y1].
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    Some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

/// Clips a polyline (in a space where the axes are linear, e.g. (x, log10 y)) to a box and
/// returns the visible pieces, each with at least two points.
fn clip_polyline(pts: &[(f64, f64)], xr: (f64, f64), yr: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for w in pts.windows(2) {
        match clip_segment(w[0], w[1], xr, yr) {
            Some((p, q)) => {
                if cur.last() != Some(&p) {
                    if cur.len() >= 2 {
                        out.push(std::mem::take(&mut cur));
                    }
                    cur.clear();
                    cur.push(p);
                }
                cur.push(q);
            }
            None => {
                if cur.len() >= 2 {
                    out.push(std::mem::take(&mut cur));
                }
                cur.clear();
            }
        }
    }
    if cur.len() >= 2 {
        out.push(cur);
    }
    out
}

fn positive(x: f64, y: f64) -> bool {
    x.is_finite() && y.is_finite() && y > 0.0
}

fn finite(x: f64, y: f64) -> bool {
    x.is_finite() && y.is_finite()
}

/// Log axis range [10^lo, 10^hi] (returned as (lo, hi)) covering the finite positive values in
/// `primary` and `secondary`, padded a little and snapped outwards to half decades, at least
/// `MIN_DECADES` and at most `MAX_DECADES` (counted down from the top) wide. `secondary` (fitted
/// curves) may extend the range at most `CURVE_DECADES_BELOW_DATA` decades below the lowest
/// primary value. `None` if nothing is plottable.
fn log_range(
    primary: impl Iterator<Item = f64>,
    secondary: impl Iterator<Item = f64>,
) -> Option<(f64, f64)> {
    let minmax =
        |it: &mut dyn Iterator<Item = f64>| {
            it.filter(|y| y.is_finite() && *y > 0.0)
                .fold(None, |acc: Option<(f64, f64)>, y| match acc {
                    None => Some((y, y)),
                    Some((lo, hi)) => Some((lo.min(y), hi.max(y))),
                })
        };
    let mut primary = primary;
    let mut secondary = secondary;
    let p = minmax(&mut primary);
    let s = minmax(&mut secondary);
    let (lo, hi) = match (p, s) {
        (None, None) => return None,
        (Some(p), None) => p,
        (None, Some(s)) => s,
        (Some((plo, phi)), Some((slo, shi))) => {
            let floor = plo / 10f64.powf(CURVE_DECADES_BELOW_DATA);
            (plo.min(slo.max(floor)), phi.max(shi))
        }
    };
    let (lo, hi) = (lo.log10() - 0.05, hi.log10() + 0.05);
    let mut lo = (lo * 2.0).floor() / 2.0;
    let mut hi = (hi * 2.0).ceil() / 2.0;
    if hi - lo < MIN_DECADES {
        lo = ((lo + hi - MIN_DECADES) / 2.0 * 2.0).floor() / 2.0;
        hi = lo + MIN_DECADES;
    }
    lo = lo.max(hi - MAX_DECADES);
    Some((lo, hi))
}

/// Tick label for a log axis: powers of ten as 10ⁿ, anything else in scientific notation.
fn log_label(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    let e = v.log10().round();
    if (v / 10f64.powf(e) - 1.0).abs() < 1e-6 {
        let e = e as i32;
        let sup: String = e
            .to_string()
            .chars()
            .map(|c| match c {
                '-' => '⁻',
                '0' => '⁰',
                '1' => '¹',
                '2' => '²',
                '3' => '³',
                '4' => '⁴',
                '5' => '⁵',
                '6' => '⁶',
                '7' => '⁷',
                '8' => '⁸',
                '9' => '⁹',
                other => other,
            })
            .collect();
        format!("10{sup}")
    } else {
        format!("{v:.0e}")
    }
}

/// Tick label for a linear axis spanning about +-`half`: short decimals without trailing zeros
/// (and no "-0"), scientific notation for very small spans.
fn linear_label(v: f64, half: f64) -> String {
    if !v.is_finite() {
        return String::new();
    }
    if v.abs() <= half.abs() * 1e-9 {
        return "0".to_string();
    }
    if half.abs() < 1e-3 {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

fn note_style() -> TextStyle<'static> {
    (FONT, 20)
        .into_font()
        .color(&RGBColor(90, 90, 90))
        .pos(Pos::new(HPos::Center, VPos::Center))
}

/// Draws a centred note in the middle of a plot panel (used for empty plots).
fn draw_note(area: &Area<'_>, text: &str) -> DrawResult {
    let (w, h) = area.dim_in_pixel();
    area.draw_text(text, &note_style(), (w as i32 / 2, h as i32 / 2))
        .map_err(msg)
}

// ---------------------------------------------------------------------------------------------
// Public plots

/// Fits against data: `data` as markers, `solid` curves (per-angle fits) as solid lines,
/// `dashed` (the 'all' fit) as dashed lines. One colour (and marker shape) per incident angle,
/// shared by the data, solid and dashed series of the same theta_i (Okabe-Ito palette). Log10
/// BRDF axis with a range from the data and curves, snapped outwards to half decades (2 to 14
/// decades; curves may extend it at most two decades below the lowest data point, and are clipped
/// where they go further), theta_s from -90 to 90
/// degrees, legend panel on the right. Points with non-finite or non-positive values are skipped.
/// 1000x700 PNG, written atomically.
pub fn fit_plot(
    path: &Path,
    title: &str,
    data: &[Series],
    solid: &[Series],
    dashed: &[Series],
) -> Result<(), PlotError> {
    let groups = AngleGroups::new(data.iter().chain(solid).chain(dashed));
    let ys = |s: &[Series]| {
        s.iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite())
            .map(|p| p.1)
            .collect::<Vec<_>>()
    };
    let data_y = ys(data);
    let curve_y: Vec<f64> = ys(solid).into_iter().chain(ys(dashed)).collect();
    let range = log_range(data_y.into_iter(), curve_y.into_iter());

    // Legend: grouped by incident angle, data then solid then dashed.
    let mut entries: Vec<(usize, usize, LegendEntry)> = Vec::new();
    for (order, (set, kind_of)) in [
        (data, None),
        (solid, Some(Kind::Solid)),
        (dashed, Some(Kind::Dashed)),
    ]
    .into_iter()
    .enumerate()
    {
        for s in set {
            let g = groups.index(s.theta_i_deg);
            entries.push((
                g,
                order,
                LegendEntry {
                    label: s.label.clone(),
                    color: color(g),
                    kind: kind_of.unwrap_or(Kind::Points(marker(g))),
                },
            ));
        }
    }
    entries.sort_by_key(|(g, order, _)| (*g, *order));
    let entries: Vec<LegendEntry> = entries.into_iter().map(|(_, _, e)| e).collect();

    write_png(path, |root| {
        let (plot_area, legend_area) = layout(root, title)?;
        let (lo_dec, hi_dec) = range.unwrap_or((-3.0, 1.0));
        let (ylo, yhi) = (10f64.powf(lo_dec), 10f64.powf(hi_dec));
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(75)
            .build_cartesian_2d(THETA_RANGE, (ylo..yhi).log_scale())
            .map_err(msg)?;
        chart
            .configure_mesh()
            .x_desc("theta_s (deg)")
            .y_desc("BRDF (1/sr)")
            .x_labels(19)
            .x_max_light_lines(2)
            .y_labels(12)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| log_label(*v))
            .axis_desc_style((FONT, 18))
            .label_style((FONT, 16))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(200, 200, 200))
            .draw()
            .map_err(msg)?;

        if range.is_none() {
            draw_note(&plot_area, "no data to plot")?;
        }

        let xr = (THETA_RANGE.start, THETA_RANGE.end);
        let yr = (lo_dec, hi_dec);
        let to_log = |p: &(f64, f64)| (p.0, p.1.log10());
        let from_log = |p: (f64, f64)| (p.0, 10f64.powf(p.1));

        for (set, dashed_style) in [(solid, false), (dashed, true)] {
            for s in set {
                let c = color(groups.index(s.theta_i_deg));
                for run in runs(&s.points, positive) {
                    let logged: Vec<(f64, f64)> = run.iter().map(to_log).collect();
                    for piece in clip_polyline(&logged, xr, yr) {
                        let piece: Vec<(f64, f64)> = piece.into_iter().map(from_log).collect();
                        if dashed_style {
                            chart
                                .draw_series(DashedLineSeries::new(piece, 9, 6, c.stroke_width(2)))
                                .map_err(msg)?;
                        } else {
                            chart
                                .draw_series(LineSeries::new(piece, c.stroke_width(2)))
                                .map_err(msg)?;
                        }
                    }
                }
            }
        }

        // Data last, so markers sit on top of the curves.
        let (ylo_v, yhi_v) = (ylo, yhi);
        for s in data {
            let g = groups.index(s.theta_i_deg);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|&(x, y)| {
                    positive(x, y) && THETA_RANGE.contains(&x) && (ylo_v..=yhi_v).contains(&y)
                })
                .collect();
            draw_points(&mut chart, pts, marker(g), color(g))?;
        }

        draw_legend(&legend_area, &entries)
    })
}

fn draw_points<X, Y>(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<X, Y>>,
    pts: Vec<(f64, f64)>,
    m: Marker,
    c: RGBColor,
) -> DrawResult
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let style = c.mix(0.85).filled();
    let s = 3;
    let r = match m {
        Marker::Circle => chart.draw_series(
            pts.into_iter()
                .map(|p| EmptyElement::at(p) + Circle::new((0, 0), s, style)),
        ),
        Marker::Triangle => chart.draw_series(
            pts.into_iter()
                .map(|p| EmptyElement::at(p) + TriangleMarker::new((0, 0), s + 1, style)),
        ),
        Marker::Square => chart.draw_series(
            pts.into_iter()
                .map(|p| EmptyElement::at(p) + Rectangle::new([(-s, -s), (s, s)], style)),
        ),
        Marker::Diamond => chart.draw_series(pts.into_iter().map(|p| {
            EmptyElement::at(p)
                + Polygon::new(
                    vec![(0, -s - 1), (s + 1, 0), (0, s + 1), (-s - 1, 0)],
                    style,
                )
        })),
    };
    r.map(|_| ()).map_err(msg)
}

/// Error against run time: one line per trace (x = seconds, y = error delta on a log10 axis,
/// range from the positive finite values snapped to half decades), x linear from 0 to the longest run
/// time, legend panel on the right. Non-finite / non-positive values are skipped (the line is
/// broken there). 1000x700 PNG, written atomically.
pub fn trace_plot(
    path: &Path,
    title: &str,
    traces: &[(String, Vec<(f64, f64)>)],
) -> Result<(), PlotError> {
    let valid = |&&(t, y): &&(f64, f64)| positive(t, y) && t >= 0.0;
    let range = log_range(
        traces
            .iter()
            .flat_map(|(_, p)| p.iter().filter(valid).map(|p| p.1)),
        std::iter::empty(),
    );
    let t_max = traces
        .iter()
        .flat_map(|(_, p)| p.iter().filter(valid).map(|p| p.0))
        .fold(0.0f64, f64::max);
    let t_max = if t_max > 0.0 { t_max * 1.02 } else { 1.0 };
    let entries: Vec<LegendEntry> = traces
        .iter()
        .enumerate()
        .map(|(i, (label, _))| LegendEntry {
            label: label.clone(),
            color: color(i),
            kind: Kind::Solid,
        })
        .collect();

    write_png(path, |root| {
        let (plot_area, legend_area) = layout(root, title)?;
        let (lo_dec, hi_dec) = range.unwrap_or((-3.0, 1.0));
        let (ylo, yhi) = (10f64.powf(lo_dec), 10f64.powf(hi_dec));
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(75)
            .build_cartesian_2d(0.0..t_max, (ylo..yhi).log_scale())
            .map_err(msg)?;
        chart
            .configure_mesh()
            .x_desc("run time (s)")
            .y_desc("error delta")
            .x_labels(10)
            .y_labels(12)
            .y_label_formatter(&|v| log_label(*v))
            .axis_desc_style((FONT, 18))
            .label_style((FONT, 16))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(200, 200, 200))
            .draw()
            .map_err(msg)?;
        if range.is_none() {
            draw_note(&plot_area, "no data to plot")?;
        }
        let xr = (0.0, t_max);
        let yr = (lo_dec, hi_dec);
        for (i, (_, pts)) in traces.iter().enumerate() {
            let c = color(i);
            for run in runs(pts, |t, y| positive(t, y) && t >= 0.0) {
                if run.len() == 1 {
                    let p = run[0];
                    if (ylo..=yhi).contains(&p.1) {
                        chart
                            .draw_series(std::iter::once(Circle::new(p, 3, c.filled())))
                            .map_err(msg)?;
                    }
                    continue;
                }
                let logged: Vec<(f64, f64)> = run.iter().map(|p| (p.0, p.1.log10())).collect();
                for piece in clip_polyline(&logged, xr, yr) {
                    let piece: Vec<(f64, f64)> =
                        piece.into_iter().map(|p| (p.0, 10f64.powf(p.1))).collect();
                    chart
                        .draw_series(LineSeries::new(piece, c.stroke_width(2)))
                        .map_err(msg)?;
                }
            }
        }
        draw_legend(&legend_area, &entries)
    })
}

/// Residuals ln x - ln f against theta_s: markers per incident angle (colour and shape as in
/// [`fit_plot`]), a zero line, linear y axis symmetric about zero, theta_s from -90 to 90 degrees,
/// legend panel on the right. Non-finite values are skipped. 1000x700 PNG, written atomically.
pub fn residual_plot(path: &Path, title: &str, residuals: &[Series]) -> Result<(), PlotError> {
    let groups = AngleGroups::new(residuals);
    let in_x = |x: f64| THETA_RANGE.contains(&x);
    let max_abs = residuals
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|&&(x, y)| finite(x, y) && in_x(x))
        .map(|p| p.1.abs())
        .fold(None, |acc: Option<f64>, v| {
            Some(acc.map_or(v, |a| a.max(v)))
        });
    let half = match max_abs {
        Some(m) if m > 0.0 => m * 1.1,
        _ => 1.0,
    };
    let mut entries: Vec<(usize, LegendEntry)> = residuals
        .iter()
        .map(|s| {
            let g = groups.index(s.theta_i_deg);
            (
                g,
                LegendEntry {
                    label: s.label.clone(),
                    color: color(g),
                    kind: Kind::Points(marker(g)),
                },
            )
        })
        .collect();
    entries.sort_by_key(|(g, _)| *g);
    let entries: Vec<LegendEntry> = entries.into_iter().map(|(_, e)| e).collect();

    write_png(path, |root| {
        let (plot_area, legend_area) = layout(root, title)?;
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(75)
            .build_cartesian_2d(THETA_RANGE, -half..half)
            .map_err(msg)?;
        chart
            .configure_mesh()
            .x_desc("theta_s (deg)")
            .y_desc("residual ln x - ln f")
            .x_labels(19)
            .x_max_light_lines(2)
            .y_labels(11)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| linear_label(*v, half))
            .axis_desc_style((FONT, 18))
            .label_style((FONT, 16))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(200, 200, 200))
            .draw()
            .map_err(msg)?;
        chart
            .draw_series(LineSeries::new(
                [(THETA_RANGE.start, 0.0), (THETA_RANGE.end, 0.0)],
                BLACK.stroke_width(1),
            ))
            .map_err(msg)?;
        if max_abs.is_none() {
            draw_note(&plot_area, "no data to plot")?;
        }
        for s in residuals {
            let g = groups.index(s.theta_i_deg);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|&(x, y)| finite(x, y) && in_x(x))
                .collect();
            draw_points(&mut chart, pts, marker(g), color(g))?;
        }
        draw_legend(&legend_area, &entries)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_keeps_inside_and_cuts_outside() {
        let r = clip_segment((0.0, 0.0), (2.0, 0.0), (-1.0, 1.0), (-1.0, 1.0));
        assert_eq!(r, Some(((0.0, 0.0), (1.0, 0.0))));
        assert_eq!(
            clip_segment((2.0, 2.0), (3.0, 3.0), (-1.0, 1.0), (-1.0, 1.0)),
            None
        );
        let pieces = clip_polyline(
            &[(-2.0, 0.0), (0.0, 0.0), (0.0, 5.0), (0.5, 0.5), (0.9, 0.5)],
            (-1.0, 1.0),
            (-1.0, 1.0),
        );
        assert_eq!(pieces.len(), 2);
        assert_eq!(pieces[0], vec![(-1.0, 0.0), (0.0, 0.0), (0.0, 1.0)]);
    }

    #[test]
    fn runs_break_at_invalid_points() {
        let r = runs(
            &[
                (0.0, 1.0),
                (1.0, f64::NAN),
                (2.0, 1.0),
                (3.0, 2.0),
                (4.0, -1.0),
            ],
            positive,
        );
        assert_eq!(r, vec![vec![(0.0, 1.0)], vec![(2.0, 1.0), (3.0, 2.0)]]);
    }

    #[test]
    fn log_range_is_snapped_and_capped() {
        assert_eq!(
            log_range([0.02, 2.0].into_iter(), std::iter::empty()),
            Some((-2.0, 0.5))
        );
        // A single value gets the minimum span around it.
        assert_eq!(
            log_range([5.0].into_iter(), std::iter::empty()),
            Some((-0.5, 1.5))
        );
        // Curves reach at most two decades below the data.
        assert_eq!(
            log_range([0.01, 1.0].into_iter(), [1e-30, 2.0].into_iter()),
            Some((-4.5, 0.5))
        );
        assert_eq!(
            log_range([f64::NAN, -1.0, 0.0].into_iter(), std::iter::empty()),
            None
        );
        assert_eq!(
            log_range(std::iter::empty(), [1e-40, 1.0].into_iter()),
            Some((0.5 - MAX_DECADES, 0.5))
        );
    }

    #[test]
    fn linear_labels() {
        assert_eq!(linear_label(-1e-17, 0.3), "0");
        assert_eq!(linear_label(0.30000000000000004, 0.3), "0.3");
        assert_eq!(linear_label(-0.25, 0.3), "-0.25");
        assert_eq!(linear_label(2.0, 3.0), "2");
        assert_eq!(linear_label(2e-5, 1e-4), "2.0e-5");
    }

    #[test]
    fn markers_differ_across_palette_cycles() {
        let pairs: Vec<(RGBColor, Marker)> = (0..32).map(|i| (color(i), marker(i))).collect();
        for (i, a) in pairs.iter().enumerate() {
            for b in &pairs[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }

    #[test]
    fn log_labels() {
        assert_eq!(log_label(0.1), "10⁻¹");
        assert_eq!(log_label(1.0), "10⁰");
        assert_eq!(log_label(10.0), "10¹");
        assert_eq!(log_label(1e-3), "10⁻³");
        assert_eq!(log_label(1e5), "10⁵");
    }

    #[test]
    fn angle_groups_sorted() {
        let s = |t: f64| Series {
            label: String::new(),
            theta_i_deg: t,
            points: vec![],
        };
        let g = AngleGroups::new(&[s(60.0), s(20.0), s(f64::NAN), s(40.0), s(20.0)]);
        assert_eq!(g.index(20.0), 0);
        assert_eq!(g.index(40.0), 1);
        assert_eq!(g.index(60.0), 2);
        assert_eq!(g.index(f64::NAN), 3);
    }
}
