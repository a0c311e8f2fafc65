//! The scattering hemisphere as three polar plots side by side (radius theta_s, angle phi_s
//! from the forward direction, forward to the right, phi_s = 90 up): the data and the model on
//! one log colour scale (viridis) with its colour bar, and the residual ln x - ln f on a
//! diverging scale centred on 0 with its own. Each direction is a filled marker.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{Area, DrawResult, FONT, PlotError, linear_label, log_label, msg, write_png_sized};

/// Image size in pixels.
pub const HEMI_WIDTH: u32 = 1600;
/// Image size in pixels.
pub const HEMI_HEIGHT: u32 = 580;

/// Radius of a polar plot (theta_s = 90 degrees) in pixels.
const RADIUS: f64 = 190.0;
/// Vertical centre of the polar plots.
const CENTRE_Y: f64 = 300.0;
/// Horizontal centres of the data, model and residual plots.
const CENTRE_X: [f64; 3] = [230.0, 680.0, 1230.0];
/// Left edges of the BRDF and the residual colour bars.
const BAR_X: [i32; 2] = [925, 1475];
const BAR_WIDTH: i32 = 22;
/// Marker radii (pixels): from the density of the directions, within these.
const MARKER_MIN: f64 = 2.0;
const MARKER_MAX: f64 = 8.0;

/// Viridis at ten evenly spaced stops (matplotlib).
const VIRIDIS: [(u8, u8, u8); 10] = [
    (0x44, 0x01, 0x54),
    (0x48, 0x28, 0x78),
    (0x3e, 0x49, 0x89),
    (0x31, 0x68, 0x8e),
    (0x26, 0x82, 0x8e),
    (0x1f, 0x9e, 0x89),
    (0x35, 0xb7, 0x79),
    (0x6e, 0xce, 0x58),
    (0xb5, 0xde, 0x2b),
    (0xfd, 0xe7, 0x25),
];

/// ColorBrewer RdBu (11 classes), blue for negative, red for positive.
const DIVERGING: [(u8, u8, u8); 11] = [
    (0x05, 0x30, 0x61),
    (0x21, 0x66, 0xac),
    (0x43, 0x93, 0xc3),
    (0x92, 0xc5, 0xde),
    (0xd1, 0xe5, 0xf0),
    (0xf7, 0xf7, 0xf7),
    (0xfd, 0xdb, 0xc7),
    (0xf4, 0xa5, 0x82),
    (0xd6, 0x60, 0x4d),
    (0xb2, 0x18, 0x2b),
    (0x67, 0x00, 0x1f),
];

/// One direction of a hemisphere plot: theta_s >= 0 (degrees, the radius), phi_s from the
/// forward direction (degrees), the measured BRDF and the model's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolarSample {
    /// Polar scatter angle in degrees, >= 0: the radius (0 at the centre, 90 on the rim).
    pub theta_s_deg: f64,
    /// Scatter azimuth in degrees from the forward direction: the angle (0 right, 90 up).
    pub phi_s_deg: f64,
    /// The measured BRDF x in 1/sr.
    pub data: f64,
    /// The model's BRDF f in 1/sr.
    pub model: f64,
}

impl PolarSample {
    /// ln x - ln f (NaN where either is not positive).
    pub fn residual(&self) -> f64 {
        if self.data > 0.0 && self.model > 0.0 {
            self.data.ln() - self.model.ln()
        } else {
            f64::NAN
        }
    }
}

/// What a hemisphere figure shows.
#[derive(Clone, Debug)]
pub struct HemisphereFigure<'a> {
    /// The figure's title, centred above the three panels.
    pub title: &'a str,
    /// Caption of the model panel, e.g. "model: 'all' fit".
    pub model_label: &'a str,
    /// The directions drawn, each in all three panels.
    pub samples: &'a [PolarSample],
    /// The incident angles shown (lo, hi): the specular direction(s) are marked at phi_s = 0.
    pub theta_i_deg: (f64, f64),
}

/// The three polar plots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HemiPanel {
    /// The measured BRDF, on the log colour scale (left).
    Data,
    /// The model's BRDF, on the data's log colour scale (middle).
    Model,
    /// The residual ln x - ln f, on the diverging scale (right).
    Residual,
}

/// The two colour bars.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColourBar {
    /// log10 BRDF of the data and model panels.
    Brdf,
    /// The residual ln x - ln f of the residual panel, centred on 0.
    Residual,
}

/// The pixel of direction (theta_s, phi_s) in a panel (theta_s in degrees, 0 at the centre,
/// 90 on the rim; phi_s = 0 to the right, 90 up).
pub fn hemisphere_pixel(panel: HemiPanel, theta_s_deg: f64, phi_s_deg: f64) -> (i32, i32) {
    let cx = CENTRE_X[panel as usize];
    let r = RADIUS * theta_s_deg / 90.0;
    let (s, c) = phi_s_deg.to_radians().sin_cos();
    (
        (cx + r * c).round() as i32,
        (CENTRE_Y - r * s).round() as i32,
    )
}

/// A colour bar's pixel box: (x0, y_top), (x1, y_bottom), inclusive; the top is the high end.
pub fn colour_bar_box(bar: ColourBar) -> ((i32, i32), (i32, i32)) {
    let x0 = BAR_X[bar as usize];
    let top = (CENTRE_Y - RADIUS) as i32;
    let bottom = (CENTRE_Y + RADIUS) as i32;
    ((x0, top), (x0 + BAR_WIDTH - 1, bottom))
}

fn lerp_stops(stops: &[(u8, u8, u8)], t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (stops.len() - 1) as f64;
    let k = (x.floor() as usize).min(stops.len() - 2);
    let f = x - k as f64;
    let mix = |a: u8, b: u8| (f64::from(a) + f * (f64::from(b) - f64::from(a))).round() as u8;
    let (a, b) = (stops[k], stops[k + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Viridis at t in [0, 1] (clamped): dark purple at 0, yellow at 1.
pub fn viridis(t: f64) -> RGBColor {
    lerp_stops(&VIRIDIS, t)
}

/// The diverging scale at t in [0, 1] (clamped): blue at 0, near white at 0.5, red at 1.
pub fn diverging(t: f64) -> RGBColor {
    lerp_stops(&DIVERGING, t)
}

/// The log10 range of the positive finite values (data and model); half a decade around a
/// single value.
pub fn brdf_log_range(samples: &[PolarSample]) -> Option<(f64, f64)> {
    let (lo, hi) = samples
        .iter()
        .flat_map(|s| [s.data, s.model])
        .filter(|v| v.is_finite() && *v > 0.0)
        .map(f64::log10)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    match (lo <= hi, hi - lo) {
        (false, _) => None,
        (true, d) if d < 1e-9 => Some((lo - 0.5, hi + 0.5)),
        _ => Some((lo, hi)),
    }
}

/// Half the span of the residual scale: the largest |ln x - ln f| rounded up to a round number
/// (1, 1.5, 2, 2.5, 3, 4, 5, 6 or 8 x 10^k); 0.01 when all are 0.
pub fn residual_half_range(samples: &[PolarSample]) -> Option<f64> {
    let m = samples
        .iter()
        .map(PolarSample::residual)
        .filter(|r| r.is_finite())
        .fold(None, |acc: Option<f64>, r| {
            Some(acc.map_or(r.abs(), |a| a.max(r.abs())))
        })?;
    Some(if m > 0.0 { round_up(m) } else { 0.01 })
}

/// The smallest round number (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k) >= m > 0.
fn round_up(m: f64) -> f64 {
    let e = m.log10().floor();
    let base = 10f64.powf(e);
    [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
        .into_iter()
        .map(|k| k * base)
        .find(|&v| v >= m * (1.0 - 1e-12))
        .unwrap_or(10.0 * base)
}

/// Marker radius from the density: half the spacing of `n` directions spread over the disc.
fn marker_radius(n: usize) -> i32 {
    let spacing = (std::f64::consts::PI * RADIUS * RADIUS / n.max(1) as f64).sqrt();
    (0.5 * spacing).clamp(MARKER_MIN, MARKER_MAX).round() as i32
}

/// Writes the figure: a `HEMI_WIDTH` x `HEMI_HEIGHT` PNG, atomically. Directions whose value is
/// not finite and positive (residual: not finite) are left out of that panel; values beyond a
/// colour bar's range take its end colour.
pub fn hemisphere_plot(path: &Path, fig: &HemisphereFigure<'_>) -> Result<(), PlotError> {
    let range = brdf_log_range(fig.samples);
    let half = residual_half_range(fig.samples);
    write_png_sized(path, (HEMI_WIDTH, HEMI_HEIGHT), |root| {
        draw_text(
            root,
            fig.title,
            24,
            (HEMI_WIDTH as i32 / 2, 22),
            HPos::Center,
        )?;
        let captions = ["data", fig.model_label, "residual ln x - ln f"];
        for (panel, caption) in [HemiPanel::Data, HemiPanel::Model, HemiPanel::Residual]
            .into_iter()
            .zip(captions)
        {
            let cx = CENTRE_X[panel as usize] as i32;
            draw_text(root, caption, 18, (cx, 62), HPos::Center)?;
            draw_disc(root, panel)?;
            draw_grid(root, panel)?;
        }
        let r = marker_radius(fig.samples.len());
        let log_t = |v: f64| match range {
            Some((lo, hi)) if v > 0.0 && v.is_finite() => Some((v.log10() - lo) / (hi - lo)),
            _ => None,
        };
        for s in fig.samples {
            if let Some(t) = log_t(s.data) {
                marker(root, HemiPanel::Data, s, r, viridis(t))?;
            }
            if let Some(t) = log_t(s.model) {
                marker(root, HemiPanel::Model, s, r, viridis(t))?;
            }
            let res = s.residual();
            if let (Some(h), true) = (half, res.is_finite()) {
                marker(
                    root,
                    HemiPanel::Residual,
                    s,
                    r,
                    diverging(0.5 + res / (2.0 * h)),
                )?;
            }
        }
        for panel in [HemiPanel::Data, HemiPanel::Model, HemiPanel::Residual] {
            ring_labels(root, panel)?;
            draw_specular(root, panel, fig.theta_i_deg)?;
        }
        match range {
            Some((lo, hi)) => brdf_bar(root, lo, hi)?,
            None => note(root, HemiPanel::Data, "no positive data")?,
        }
        match half {
            Some(h) => residual_bar(root, h)?,
            None => note(root, HemiPanel::Residual, "no residuals")?,
        }
        let footer = format!(
            "{} directions. Radius theta_s (0-90°), angle phi_s from the forward direction \
             (specular side 0°, source side 180°); + marks the specular direction.",
            fig.samples.len()
        );
        draw_text(root, &footer, 15, (20, HEMI_HEIGHT as i32 - 22), HPos::Left)
    })
}

fn draw_text(area: &Area<'_>, text: &str, px: u32, at: (i32, i32), h: HPos) -> DrawResult {
    let style = (FONT, px)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(h, VPos::Center));
    area.draw_text(text, &style, at).map_err(msg)
}

fn note(area: &Area<'_>, panel: HemiPanel, text: &str) -> DrawResult {
    let (x, y) = hemisphere_pixel(panel, 0.0, 0.0);
    draw_text(area, text, 18, (x, y), HPos::Center)
}

fn marker(area: &Area<'_>, panel: HemiPanel, s: &PolarSample, r: i32, c: RGBColor) -> DrawResult {
    if !(s.theta_s_deg.is_finite() && s.phi_s_deg.is_finite()) {
        return Ok(());
    }
    let at = hemisphere_pixel(panel, s.theta_s_deg.clamp(0.0, 90.0), s.phi_s_deg);
    area.draw(&Circle::new(at, r, c.filled())).map_err(msg)
}

fn ring(panel: HemiPanel, theta_s_deg: f64) -> Vec<(i32, i32)> {
    (0..=360)
        .map(|k| hemisphere_pixel(panel, theta_s_deg, f64::from(k)))
        .collect()
}

/// The disc's background and its phi_s labels.
fn draw_disc(area: &Area<'_>, panel: HemiPanel) -> DrawResult {
    let centre = hemisphere_pixel(panel, 0.0, 0.0);
    area.draw(&Circle::new(
        centre,
        RADIUS as i32,
        RGBColor(246, 246, 246).filled(),
    ))
    .map_err(msg)?;
    for (phi, h, dx, dy) in [
        (0.0, HPos::Left, 8, 0),
        (90.0, HPos::Center, 0, -14),
        (180.0, HPos::Right, -8, 0),
        (-90.0, HPos::Center, 0, 14),
    ] {
        let (x, y) = hemisphere_pixel(panel, 90.0, phi);
        let label = format!("{phi:.0}°");
        draw_text(area, &label, 14, (x + dx, y + dy), h)?;
    }
    Ok(())
}

/// Rings at theta_s = 30, 60 and the rim, spokes every 45 degrees (under the markers).
fn draw_grid(area: &Area<'_>, panel: HemiPanel) -> DrawResult {
    let light = RGBColor(90, 90, 90).mix(0.35).stroke_width(1);
    for ts in [30.0, 60.0] {
        area.draw(&PathElement::new(ring(panel, ts), light))
            .map_err(msg)?;
    }
    for k in 0..8 {
        let phi = 45.0 * f64::from(k);
        let pts = vec![
            hemisphere_pixel(panel, 0.0, phi),
            hemisphere_pixel(panel, 90.0, phi),
        ];
        area.draw(&PathElement::new(pts, light)).map_err(msg)?;
    }
    area.draw(&PathElement::new(
        ring(panel, 90.0),
        RGBColor(60, 60, 60).stroke_width(1),
    ))
    .map_err(msg)
}

/// The ring labels, over the markers, on a white box.
fn ring_labels(area: &Area<'_>, panel: HemiPanel) -> DrawResult {
    for ts in [30.0, 60.0] {
        let (x, y) = hemisphere_pixel(panel, ts, 112.5);
        area.draw(&Rectangle::new(
            [(x - 14, y - 8), (x + 14, y + 8)],
            WHITE.mix(0.85).filled(),
        ))
        .map_err(msg)?;
        let style = (FONT, 13)
            .into_font()
            .color(&RGBColor(40, 40, 40))
            .pos(Pos::new(HPos::Center, VPos::Center));
        area.draw_text(&format!("{ts:.0}°"), &style, (x, y))
            .map_err(msg)?;
    }
    Ok(())
}

/// A "+" at the specular direction (theta_s = theta_i, phi_s = 0), or a bar over a range.
fn draw_specular(area: &Area<'_>, panel: HemiPanel, (lo, hi): (f64, f64)) -> DrawResult {
    if !(lo.is_finite() && hi.is_finite()) {
        return Ok(());
    }
    let style = BLACK.stroke_width(2);
    let (x0, y) = hemisphere_pixel(panel, lo, 0.0);
    let (x1, _) = hemisphere_pixel(panel, hi, 0.0);
    let (x0, x1) = (x0 - 6, x1 + 6);
    area.draw(&PathElement::new(vec![(x0, y), (x1, y)], style))
        .map_err(msg)?;
    let xm = (x0 + x1) / 2;
    area.draw(&PathElement::new(vec![(xm, y - 6), (xm, y + 6)], style))
        .map_err(msg)
}

/// Fills a bar's box row by row with `colour(t)`, t = 0 at the bottom and 1 at the top.
fn gradient(area: &Area<'_>, bar: ColourBar, colour: impl Fn(f64) -> RGBColor) -> DrawResult {
    let ((x0, top), (x1, bottom)) = colour_bar_box(bar);
    for y in top..=bottom {
        let t = f64::from(bottom - y) / f64::from(bottom - top);
        area.draw(&PathElement::new(vec![(x0, y), (x1, y)], colour(t)))
            .map_err(msg)?;
    }
    area.draw(&Rectangle::new(
        [(x0 - 1, top - 1), (x1 + 1, bottom + 1)],
        RGBColor(60, 60, 60).stroke_width(1),
    ))
    .map_err(msg)
}

/// A tick with its label at t (0 bottom, 1 top) right of a bar.
fn tick(area: &Area<'_>, bar: ColourBar, t: f64, label: &str) -> DrawResult {
    let ((_, top), (x1, bottom)) = colour_bar_box(bar);
    let y = bottom - (t * f64::from(bottom - top)).round() as i32;
    area.draw(&PathElement::new(
        vec![(x1 + 1, y), (x1 + 6, y)],
        BLACK.stroke_width(1),
    ))
    .map_err(msg)?;
    draw_text(area, label, 14, (x1 + 9, y), HPos::Left)
}

fn bar_caption(area: &Area<'_>, bar: ColourBar, text: &str) -> DrawResult {
    let ((x0, top), (x1, _)) = colour_bar_box(bar);
    draw_text(area, text, 15, ((x0 + x1) / 2 + 12, top - 22), HPos::Center)
}

/// Ticks of the BRDF scale over log10 values lo..hi as (t in [0, 1], label): whole decades
/// from three decades on, 1, 2, 5 x 10^k from 1.2, else 1 to 9 x 10^k; a range too narrow to
/// hold two of those (a near-Lambertian sample spans less than a factor 2) gets its ends and
/// middle, to three significant digits.
pub fn brdf_ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    let ticks = round_brdf_ticks(lo, hi);
    if ticks.len() >= 2 || !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return ticks;
    }
    [0.0, 0.5, 1.0]
        .into_iter()
        .map(|t: f64| (t, significant3(10f64.powf(lo + t * (hi - lo)))))
        .collect()
}

/// `v` to three significant digits ("0.116", "1.73", "2.50e-5").
fn significant3(v: f64) -> String {
    let e = v.log10().floor() as i32;
    if (-3..=3).contains(&e) {
        format!("{v:.*}", (2 - e).max(0) as usize)
    } else {
        format!("{v:.2e}")
    }
}

fn round_brdf_ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    let mantissas: &[f64] = match hi - lo {
        d if d >= 3.0 => &[1.0],
        d if d >= 1.2 => &[1.0, 2.0, 5.0],
        _ => &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
    };
    let mut out = Vec::new();
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return out;
    }
    for k in lo.floor() as i32..=hi.ceil() as i32 {
        for &m in mantissas {
            let v = m * 10f64.powi(k);
            let t = (v.log10() - lo) / (hi - lo);
            if (-1e-9..=1.0 + 1e-9).contains(&t) {
                out.push((t.clamp(0.0, 1.0), mantissa_label(m, k)));
            }
        }
    }
    out
}

/// "10⁻²" for m = 1, else "2×10⁻²".
fn mantissa_label(m: f64, k: i32) -> String {
    let power = log_label(10f64.powi(k));
    if m == 1.0 {
        power
    } else {
        format!("{m:.0}×{power}")
    }
}

/// Ticks of the residual scale over -half..half as (t, label): the ends, the halves and 0.
pub fn residual_ticks(half: f64) -> Vec<(f64, String)> {
    (0..=4)
        .map(|k| {
            let t = f64::from(k) / 4.0;
            (t, linear_label(-half + 2.0 * half * t, half))
        })
        .collect()
}

fn brdf_bar(area: &Area<'_>, lo: f64, hi: f64) -> DrawResult {
    gradient(area, ColourBar::Brdf, viridis)?;
    bar_caption(area, ColourBar::Brdf, "BRDF (1/sr)")?;
    for (t, label) in brdf_ticks(lo, hi) {
        tick(area, ColourBar::Brdf, t, &label)?;
    }
    Ok(())
}

fn residual_bar(area: &Area<'_>, half: f64) -> DrawResult {
    gradient(area, ColourBar::Residual, diverging)?;
    bar_caption(area, ColourBar::Residual, "ln x - ln f")?;
    for (t, label) in residual_ticks(half) {
        tick(area, ColourBar::Residual, t, &label)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::brdf_ticks;

    #[test]
    fn a_narrow_brdf_range_gets_its_ends_and_middle() {
        // NIST PTFE pp at 15 degrees: 0.116 to 0.173 holds no 1-9 x 10^k.
        let (lo, hi) = (0.116_f64.log10(), 0.173_f64.log10());
        let ticks = brdf_ticks(lo, hi);
        let labels: Vec<&str> = ticks.iter().map(|(_, l)| l.as_str()).collect();
        assert_eq!(labels, ["0.116", "0.142", "0.173"]);
        assert_eq!(ticks[0].0, 0.0);
        assert_eq!(ticks[2].0, 1.0);
        // A range that holds round values keeps them.
        assert!(
            brdf_ticks(-2.0, 0.0)
                .iter()
                .all(|(_, l)| !l.starts_with("0."))
        );
    }
}
