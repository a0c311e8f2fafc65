//! PNG output of `rrfit::report::plot`: decoded, with the pixels of each series checked in
//! the plot panel and the legend.

use std::path::Path;

use rrfit::report::plot::{HEIGHT, PlotError, Series, WIDTH, fit_plot, residual_plot, trace_plot};

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// The angle and trace plots' plot panel is the left WIDTH - 240 columns, the legend the rest.
const PLOT_PANEL_WIDTH: u32 = WIDTH - 240;
/// The colours of the first three groups (incident angles in order, or traces): the
/// Okabe-Ito blue, vermillion and bluish green that src/report/plot.rs lists first.
const GROUP_COLOURS: [RGBColor; 3] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
];
/// Data markers are drawn at 85 % opacity: on white their colour is 0.85 c + 0.15 * 255.
const MARKER_OPACITY: f64 = 0.85;
/// Rounding of that blend (plotters works in u8).
const BLEND_TOL: i32 = 2;
/// A drawn series covers at least this many pixels of its colour in the plot panel: a lone
/// marker (radius 3) ~30, a line across the panel or dozens of markers thousands.
const MIN_MARKER_PIXELS: usize = 12;
const MIN_SERIES_PIXELS: usize = 300;
/// A marker is at most this many pixels across (radius 3 and 4 px, 6-8 px wide).
const MARKER_MAX_PX: u32 = 10;
/// Marker centroids sit within this of where the axis puts them: a pixel of rasterisation
/// each, and the triangle's centroid a pixel or two off its anchor.
const MARKER_POSITION_PX: f64 = 3.0;

/// A decoded plot: the whole PNG stream is valid, 1000x700, RGB.
fn assert_png(path: &Path) -> Image {
    let bytes = std::fs::read(path).expect("plot written");
    assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
    let img = Image::read(path);
    assert_eq!((img.w, img.h), (WIDTH, HEIGHT), "{}", path.display());
    img
}

/// The RGB pixels of a PNG.
struct Image {
    w: u32,
    h: u32,
    rgb: Vec<u8>,
}

impl Image {
    fn read(path: &Path) -> Image {
        let (w, h, rgb) = read_rgb(path);
        Image { w, h, rgb }
    }

    fn at(&self, x: u32, y: u32) -> [u8; 3] {
        let i = 3 * (y as usize * self.w as usize + x as usize);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Pixels in columns `cols` that show `c` drawn opaque or as a data marker.
    fn pixels_of(&self, c: RGBColor, cols: std::ops::Range<u32>) -> Vec<(u32, u32)> {
        let blend =
            |v: u8| (MARKER_OPACITY * f64::from(v) + (1.0 - MARKER_OPACITY) * 255.0).round();
        let opaque = [c.0, c.1, c.2].map(i32::from);
        let marker = [c.0, c.1, c.2].map(|v| blend(v) as i32);
        let near = |p: [u8; 3], want: [i32; 3], tol: i32| {
            p.iter()
                .zip(want)
                .all(|(g, w)| (i32::from(*g) - w).abs() <= tol)
        };
        let mut out = Vec::new();
        for y in 0..self.h {
            for x in cols.clone() {
                let p = self.at(x, y);
                if near(p, opaque, 0) || near(p, marker, BLEND_TOL) {
                    out.push((x, y));
                }
            }
        }
        out
    }

    fn in_plot(&self, c: RGBColor) -> Vec<(u32, u32)> {
        self.pixels_of(c, 0..PLOT_PANEL_WIDTH)
    }

    fn in_legend(&self, c: RGBColor) -> Vec<(u32, u32)> {
        self.pixels_of(c, PLOT_PANEL_WIDTH..self.w)
    }
}

/// The mean position of a set of pixels.
fn centroid(px: &[(u32, u32)]) -> (f64, f64) {
    let n = px.len() as f64;
    let sx: f64 = px.iter().map(|p| f64::from(p.0)).sum();
    let sy: f64 = px.iter().map(|p| f64::from(p.1)).sum();
    (sx / n, sy / n)
}

/// Each of the first `groups` group colours is drawn in the plot panel (at least `min`
/// pixels) and in the legend.
fn assert_groups_drawn(img: &Image, groups: usize, min: usize, what: &str) {
    for (g, &c) in GROUP_COLOURS.iter().enumerate().take(groups) {
        let n = img.in_plot(c).len();
        assert!(
            n >= min,
            "{what}: group {g} {c:?}: {n} pixels in the plot panel, want >= {min}"
        );
        assert!(
            !img.in_legend(c).is_empty(),
            "{what}: group {g} {c:?} missing in the legend"
        );
    }
}

/// None of the group colours anywhere in the plot panel (nothing plotted there).
fn assert_no_series(img: &Image, what: &str) {
    for c in GROUP_COLOURS {
        let n = img.in_plot(c).len();
        assert_eq!(n, 0, "{what}: {n} pixels of {c:?} in an empty plot panel");
    }
}

fn lobe(ti: f64, x: f64) -> f64 {
    (-((x - ti) / 5.0).powi(2)).exp() + 0.01
}

/// Synthetic data (markers), per-angle fits (solid) and an 'all' fit (dashed) for 20/40/60 deg.
fn example() -> (Vec<Series>, Vec<Series>, Vec<Series>) {
    let angles = [20.0, 40.0, 60.0];
    let data = angles
        .iter()
        .map(|&ti| Series {
            label: format!("data theta_i = {ti:.0}°"),
            theta_i_deg: ti,
            points: (-85..=85)
                .step_by(3)
                .map(|k| {
                    let x = f64::from(k);
                    // A little deterministic "noise".
                    (x, lobe(ti, x) * (1.0 + 0.15 * (x * 1.7).sin()))
                })
                .collect(),
        })
        .collect();
    let curve = |ti: f64, width: f64, scale: f64| -> Vec<(f64, f64)> {
        (-900..=900)
            .map(|k| {
                let x = f64::from(k) / 10.0;
                (x, scale * ((-((x - ti) / width).powi(2)).exp() + 0.01))
            })
            .collect()
    };
    let solid = angles
        .iter()
        .map(|&ti| Series {
            label: format!("fit {ti:.0}°"),
            theta_i_deg: ti,
            points: curve(ti, 5.0, 1.0),
        })
        .collect();
    let dashed = angles
        .iter()
        .map(|&ti| Series {
            label: format!("'all' fit {ti:.0}°"),
            theta_i_deg: ti,
            points: curve(ti, 6.0, 0.8),
        })
        .collect();
    (data, solid, dashed)
}

#[test]
fn fit_plot_writes_png() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fit.png");
    let (data, solid, dashed) = example();
    fit_plot(&path, "synthetic lobes", &data, &solid, &dashed).unwrap();
    let img = assert_png(&path);
    assert_groups_drawn(&img, 3, MIN_SERIES_PIXELS, "fit plot");
    // Overwriting an existing plot works too.
    fit_plot(&path, "synthetic lobes again", &data, &solid, &dashed).unwrap();
    assert_png(&path);
    // Only the plot is left in the folder (no temporary files).
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    // The plot gets the permissions of an ordinarily created file, not a private temp file's.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let reference = dir.path().join("reference");
        std::fs::File::create(&reference).unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&path), mode(&reference));
    }
}

/// theta_s is linear on the plot's x axis: one marker per incident angle, each in its group's
/// colour, at columns spaced in proportion to the angles, on one row (same BRDF value).
#[test]
fn fit_plot_draws_each_marker_in_its_colour_where_its_angle_is() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("markers.png");
    let angles = [-60.0, 0.0, 30.0];
    let data: Vec<Series> = angles
        .iter()
        .map(|&ti| Series {
            label: format!("{ti}"),
            theta_i_deg: ti,
            points: vec![(ti, 1.0)],
        })
        .collect();
    fit_plot(&path, "markers", &data, &[], &[]).unwrap();
    let img = assert_png(&path);
    let centres: Vec<(f64, f64)> = GROUP_COLOURS
        .iter()
        .map(|&c| {
            let px = img.in_plot(c);
            assert!(px.len() >= MIN_MARKER_PIXELS, "{c:?}: {} pixels", px.len());
            // One marker: all its pixels within its size.
            let (x0, x1) = (px.iter().map(|p| p.0).min(), px.iter().map(|p| p.0).max());
            assert!(
                x1.unwrap() - x0.unwrap() <= MARKER_MAX_PX,
                "{c:?} spans {x0:?}..{x1:?}"
            );
            centroid(&px)
        })
        .collect();
    // Pixels per degree from the two gaps (60 and 30 degrees) agree.
    let k1 = (centres[1].0 - centres[0].0) / (angles[1] - angles[0]);
    let k2 = (centres[2].0 - centres[1].0) / (angles[2] - angles[1]);
    assert!(k1 > 0.0 && k2 > 0.0, "x runs left to right: {centres:?}");
    assert!(
        (k1 - k2).abs() * 30.0 <= MARKER_POSITION_PX,
        "{k1} vs {k2} px/deg: {centres:?}"
    );
    // -90..90 degrees lies within the plot panel.
    let x_at = |t: f64| centres[1].0 + k1 * t;
    assert!(
        x_at(-90.0) > 0.0 && x_at(90.0) < f64::from(PLOT_PANEL_WIDTH),
        "{centres:?}"
    );
    for c in &centres {
        assert!(
            (c.1 - centres[0].1).abs() <= MARKER_POSITION_PX,
            "rows: {centres:?}"
        );
    }
}

#[test]
fn example_fit_plot() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("example.png");
    let (data, solid, dashed) = example();
    fit_plot(
        &path,
        "Synthetic lobes exp(-((x - ti)/5)^2) + 0.01",
        &data,
        &solid,
        &dashed,
    )
    .unwrap();
    assert_png(&path);
}

#[test]
fn trace_plot_writes_png() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trace.png");
    let traces: Vec<(String, Vec<(f64, f64)>)> = (0..3)
        .map(|k| {
            let rate = 0.5 + f64::from(k);
            (
                format!("run {k}"),
                (0..50)
                    .map(|i| {
                        let t = f64::from(i) * 0.2;
                        (t, 10.0 * (-rate * t).exp() + 1e-6)
                    })
                    .collect(),
            )
        })
        .collect();
    trace_plot(&path, "error against run time", &traces).unwrap();
    let img = assert_png(&path);
    assert_groups_drawn(&img, 3, MIN_SERIES_PIXELS, "trace plot");
    // A quarter into the time axis (t ~ 1.6 s) the slowest decay is highest (10 e^-0.5t = 4.5,
    // then 0.11 and 0.003): smaller pixel rows.
    let band = PLOT_PANEL_WIDTH / 4 - 5..PLOT_PANEL_WIDTH / 4 + 5;
    let rows: Vec<f64> = GROUP_COLOURS
        .iter()
        .map(|&c| {
            let px = img.pixels_of(c, band.clone());
            assert!(!px.is_empty(), "{c:?} not drawn in columns {band:?}");
            centroid(&px).1
        })
        .collect();
    assert!(rows[0] < rows[1] && rows[1] < rows[2], "rows {rows:?}");
}

#[test]
fn residual_plot_writes_png() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("residual.png");
    let residuals: Vec<Series> = [20.0, 40.0, 60.0]
        .iter()
        .map(|&ti| Series {
            label: format!("theta_i = {ti:.0}°"),
            theta_i_deg: ti,
            points: (-80..=80)
                .step_by(2)
                .map(|k| {
                    let x = f64::from(k);
                    (x, 0.3 * ((x + ti) / 7.0).sin())
                })
                .collect(),
        })
        .collect();
    residual_plot(&path, "residuals", &residuals).unwrap();
    let img = assert_png(&path);
    assert_groups_drawn(&img, 3, MIN_SERIES_PIXELS, "residual plot");
    // Amplitude 0.3 on an axis of +-0.33: the markers span most of the panel's height.
    let rows: Vec<u32> = img.in_plot(GROUP_COLOURS[0]).iter().map(|p| p.1).collect();
    let span = rows.iter().max().unwrap() - rows.iter().min().unwrap();
    assert!(span > HEIGHT / 2, "markers span {span} rows of {HEIGHT}");
}

#[test]
fn missing_directory_is_an_error_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no").join("such");
    let (data, solid, dashed) = example();
    let s = &data[..1];

    let p = missing.join("fit.png");
    let e = fit_plot(&p, "t", &data, &solid, &dashed).unwrap_err();
    // The temporary file is the first thing made in the folder: that is what fails, naming it.
    assert!(
        matches!(&e, PlotError::TempFile { dir, .. } if dir == &missing),
        "{e:?}"
    );
    assert!(
        e.to_string().contains(&missing.display().to_string()),
        "{e}"
    );
    assert!(!p.exists());

    let p = missing.join("trace.png");
    assert!(trace_plot(&p, "t", &[("a".into(), vec![(0.0, 1.0), (1.0, 0.1)])]).is_err());
    assert!(!p.exists());

    let p = missing.join("res.png");
    assert!(residual_plot(&p, "t", s).is_err());
    assert!(!p.exists());

    assert!(!missing.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn target_is_a_directory_is_an_error_and_leaves_no_temp_file() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("taken.png");
    std::fs::create_dir(&target).unwrap();
    let (data, solid, dashed) = example();
    assert!(fit_plot(&target, "t", &data, &solid, &dashed).is_err());
    // Only the directory we made is there; the temporary PNG was removed.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    assert!(target.is_dir());
}

#[test]
fn invalid_values_are_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let bad = vec![
        (f64::NAN, 1.0),
        (0.0, f64::NAN),
        (10.0, 0.0),
        (20.0, -1.0),
        (30.0, f64::INFINITY),
        (f64::NEG_INFINITY, 1.0),
        (40.0, 0.5),
        (45.0, 0.05),
        (50.0, 1e-300),
        (200.0, 1.0),
    ];
    let s = |label: &str, ti: f64| Series {
        label: label.into(),
        theta_i_deg: ti,
        points: bad.clone(),
    };
    let path = dir.path().join("fit.png");
    fit_plot(
        &path,
        "bad values",
        &[s("data", 30.0)],
        &[s("solid", 30.0)],
        &[s("dashed", f64::NAN)],
    )
    .unwrap();
    // The valid points (40, 0.5), (45, 0.05) are drawn: markers and the line between them.
    let img = assert_png(&path);
    assert_groups_drawn(&img, 1, 2 * MIN_MARKER_PIXELS, "fit plot of bad values");

    let path = dir.path().join("trace.png");
    trace_plot(&path, "bad values", &[("bad".into(), bad.clone())]).unwrap();
    assert_png(&path);

    let path = dir.path().join("res.png");
    residual_plot(&path, "bad values", &[s("r", 30.0)]).unwrap();
    assert_png(&path);
}

#[test]
fn empty_and_single_point_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let one = Series {
        label: "one".into(),
        theta_i_deg: 10.0,
        points: vec![(5.0, 0.3)],
    };
    let none = Series {
        label: "none".into(),
        theta_i_deg: 10.0,
        points: vec![],
    };

    let p = dir.path().join("fit_empty.png");
    fit_plot(&p, "", &[], &[], &[]).unwrap();
    assert_no_series(&assert_png(&p), "empty fit plot");
    let p = dir.path().join("fit_one.png");
    fit_plot(
        &p,
        "one point",
        std::slice::from_ref(&one),
        std::slice::from_ref(&one),
        std::slice::from_ref(&none),
    )
    .unwrap();
    assert_groups_drawn(&assert_png(&p), 1, MIN_MARKER_PIXELS, "one-point fit plot");

    let p = dir.path().join("trace_empty.png");
    trace_plot(&p, "empty", &[]).unwrap();
    assert_no_series(&assert_png(&p), "empty trace plot");
    let p = dir.path().join("trace_one.png");
    trace_plot(
        &p,
        "one",
        &[("one".into(), vec![(0.0, 2.0)]), ("none".into(), vec![])],
    )
    .unwrap();
    assert_groups_drawn(
        &assert_png(&p),
        1,
        MIN_MARKER_PIXELS,
        "one-point trace plot",
    );

    let p = dir.path().join("res_empty.png");
    residual_plot(&p, "empty", &[]).unwrap();
    assert_no_series(&assert_png(&p), "empty residual plot");
    let p = dir.path().join("res_one.png");
    residual_plot(&p, "one", &[one.clone(), none]).unwrap();
    assert_groups_drawn(
        &assert_png(&p),
        1,
        MIN_MARKER_PIXELS,
        "one-point residual plot",
    );
    let zero = Series {
        label: "zero".into(),
        theta_i_deg: 0.0,
        points: vec![(0.0, 0.0)],
    };
    let p = dir.path().join("res_zero.png");
    residual_plot(&p, "zero", &[zero]).unwrap();
    assert_png(&p);
}

#[test]
fn many_series_and_long_labels() {
    let dir = tempfile::tempdir().unwrap();
    let data: Vec<Series> = (0..30)
        .map(|k| Series {
            label: format!("a rather long legend label for incident angle number {k}"),
            theta_i_deg: f64::from(k) * 3.0,
            points: vec![(f64::from(k) * 3.0, 1.0 + f64::from(k))],
        })
        .collect();
    let p = dir.path().join("many.png");
    fit_plot(&p, "many", &data, &data, &data).unwrap();
    assert_png(&p);
}

// ---------------------------------------------------------------------------------------------
// Hemisphere figures: pixels where they belong.

/// Marker centres are drawn unblended: exactly the scale's colour.
const COLOUR_TOL: i32 = 0;
/// The colour bars are filled row by row; their end rows hold the end colours exactly.
const BAR_TOL: i32 = 0;

/// The decoded RGB pixels of a PNG: (width, height, rows of RGB).
fn read_rgb(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::io::BufReader::new(std::fs::File::open(path).expect("PNG written"));
    let mut reader = png::Decoder::new(file).read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("a buffer size")];
    let info = reader.next_frame(&mut buf).expect("one frame");
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => panic!("unexpected colour type {other:?}"),
    };
    let rgb = buf[..info.buffer_size()]
        .chunks(channels)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, rgb)
}

fn pixel(img: &(u32, u32, Vec<u8>), (x, y): (i32, i32)) -> [u8; 3] {
    let i = 3 * (y as usize * img.0 as usize + x as usize);
    [img.2[i], img.2[i + 1], img.2[i + 2]]
}

fn assert_colour(got: [u8; 3], want: RGBColor, tol: i32, what: &str) {
    let want = [want.0, want.1, want.2];
    let close = got
        .iter()
        .zip(want)
        .all(|(g, w)| (i32::from(*g) - i32::from(w)).abs() <= tol);
    assert!(close, "{what}: pixel {got:?}, expected {want:?}");
}

use plotters::style::RGBColor;
use rrfit::report::plot::{
    ColourBar, HEMI_HEIGHT, HEMI_WIDTH, HemiPanel, HemisphereFigure, PolarSample, colour_bar_box,
    diverging, hemisphere_pixel, hemisphere_plot, residual_half_range, viridis,
};

/// Three directions far apart: the brightest up (phi_s = 90), the dimmest at the backscatter
/// side, one forward; the model below, equal to, and above the data.
fn three_samples() -> Vec<PolarSample> {
    vec![
        PolarSample {
            theta_s_deg: 45.0,
            phi_s_deg: 90.0,
            data: 1.0,
            model: 0.5,
        },
        PolarSample {
            theta_s_deg: 60.0,
            phi_s_deg: 180.0,
            data: 0.01,
            model: 0.01,
        },
        PolarSample {
            theta_s_deg: 20.0,
            phi_s_deg: -30.0,
            data: 0.1,
            model: 0.2,
        },
    ]
}

fn write_three(path: &Path) {
    let samples = three_samples();
    hemisphere_plot(
        path,
        &HemisphereFigure {
            title: "three directions",
            model_label: "model",
            samples: &samples,
            theta_i_deg: (30.0, 30.0),
        },
    )
    .unwrap();
}

#[test]
fn hemisphere_markers_sit_at_their_polar_position_in_their_colour() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hemi.png");
    write_three(&path);
    let img = read_rgb(&path);
    assert_eq!((img.0, img.1), (HEMI_WIDTH, HEMI_HEIGHT));
    // The colour scale spans the data and model values: 10^-2 .. 10^0.
    let at = |panel, ts, phi| pixel(&img, hemisphere_pixel(panel, ts, phi));
    assert_colour(
        at(HemiPanel::Data, 45.0, 90.0),
        viridis(1.0),
        COLOUR_TOL,
        "data max",
    );
    assert_colour(
        at(HemiPanel::Data, 60.0, 180.0),
        viridis(0.0),
        COLOUR_TOL,
        "data min",
    );
    assert_colour(
        at(HemiPanel::Data, 20.0, -30.0),
        viridis(0.5),
        COLOUR_TOL,
        "data 0.1",
    );
    // log10 0.5 = -0.301: t = 0.8495.
    let t = (0.5f64.log10() + 2.0) / 2.0;
    assert_colour(
        at(HemiPanel::Model, 45.0, 90.0),
        viridis(t),
        COLOUR_TOL,
        "model 0.5",
    );
    // Forward (phi_s = 0) is to the right of the centre, phi_s = 90 above it.
    let centre = hemisphere_pixel(HemiPanel::Data, 0.0, 0.0);
    assert!(hemisphere_pixel(HemiPanel::Data, 45.0, 0.0).0 > centre.0);
    assert!(hemisphere_pixel(HemiPanel::Data, 45.0, 90.0).1 < centre.1);
    // Mirrored positions hold no marker.
    assert_ne!(
        at(HemiPanel::Data, 45.0, -90.0),
        at(HemiPanel::Data, 45.0, 90.0)
    );
    // Residuals ln 2, 0, -ln 2 on a scale of +-0.8 (ln 2 rounded up): red, white, blue.
    let half = residual_half_range(&three_samples()).unwrap();
    assert_eq!(half, 0.8);
    let t = 0.5 + 2f64.ln() / (2.0 * half);
    assert_colour(
        at(HemiPanel::Residual, 45.0, 90.0),
        diverging(t),
        COLOUR_TOL,
        "residual +",
    );
    assert_colour(
        at(HemiPanel::Residual, 60.0, 180.0),
        diverging(0.5),
        COLOUR_TOL,
        "residual 0",
    );
    let t = 0.5 - 2f64.ln() / (2.0 * half);
    assert_colour(
        at(HemiPanel::Residual, 20.0, -30.0),
        diverging(t),
        COLOUR_TOL,
        "residual -",
    );
}

#[test]
fn hemisphere_colour_bars_run_from_low_to_high() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hemi.png");
    write_three(&path);
    let img = read_rgb(&path);
    for (bar, low, high) in [
        (ColourBar::Brdf, viridis(0.0), viridis(1.0)),
        (ColourBar::Residual, diverging(0.0), diverging(1.0)),
    ] {
        let ((x0, top), (x1, bottom)) = colour_bar_box(bar);
        let x = (x0 + x1) / 2;
        assert_colour(pixel(&img, (x, top)), high, BAR_TOL, "bar top");
        assert_colour(pixel(&img, (x, bottom)), low, BAR_TOL, "bar bottom");
    }
    // The residual bar's middle is the near-white centre of the diverging scale.
    let ((x0, top), (_, bottom)) = colour_bar_box(ColourBar::Residual);
    let mid = pixel(&img, (x0 + 5, (top + bottom) / 2));
    assert!(mid.iter().all(|&c| c > 230), "residual bar middle {mid:?}");
}

#[test]
fn hemisphere_with_nothing_to_plot_still_writes_a_figure() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.png");
    let bad = [PolarSample {
        theta_s_deg: f64::NAN,
        phi_s_deg: 0.0,
        data: -1.0,
        model: f64::INFINITY,
    }];
    for samples in [&bad[..], &[]] {
        hemisphere_plot(
            &path,
            &HemisphereFigure {
                title: "",
                model_label: "model",
                samples,
                theta_i_deg: (f64::NAN, f64::NAN),
            },
        )
        .unwrap();
        let img = read_rgb(&path);
        assert_eq!((img.0, img.1), (HEMI_WIDTH, HEMI_HEIGHT));
    }
}

/// Runs the binary in `dir`; panics with its stderr when it fails.
fn rrfit_ok(dir: &Path, args: &[&str]) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("rrfit runs");
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn pngs(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".png"))
        .collect();
    names.sort();
    names
}

const SYNTH_PARAMS: &str = "rho_d=0.05,rho_s=1.3,s=0.2,q=2,n=1.5,kappa=0.01";
const QUICK_FIT: [&str; 8] = [
    "--candidates",
    "1024",
    "--top-k",
    "2",
    "--backend",
    "cpu",
    "--quiet",
    "--mode",
];

#[test]
fn fit_out_writes_a_hemisphere_per_incidence_and_the_in_plane_slice() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    rrfit_ok(
        d,
        &[
            "synth",
            "--params",
            SYNTH_PARAMS,
            "--theta-i",
            "0,45",
            "--geometry",
            "hemisphere:15",
            "--channels",
            "sp",
            "--out",
            "h.csv",
        ],
    );
    let mut args = vec!["fit", "h.csv", "--out", "out"];
    args.extend(QUICK_FIT);
    args.push("all");
    rrfit_ok(d, &args);
    assert_eq!(
        pngs(&d.join("out")),
        vec![
            "synthetic_1um_sp_sp_fit.png",
            "synthetic_1um_sp_sp_hemisphere_0.png",
            "synthetic_1um_sp_sp_hemisphere_45.png",
            "synthetic_1um_sp_sp_residuals.png",
            "synthetic_1um_sp_trace.png",
        ]
    );
    let img = read_rgb(&d.join("out/synthetic_1um_sp_sp_hemisphere_45.png"));
    assert_eq!((img.0, img.1), (HEMI_WIDTH, HEMI_HEIGHT));

    // Scattered incidence without in-plane rows: 10-degree spans, no curve figure.
    rrfit_ok(
        d,
        &[
            "synth",
            "--params",
            SYNTH_PARAMS,
            "--geometry",
            "random:400",
            "--theta-i-range",
            "20:40",
            "--channels",
            "pp",
            "--out",
            "r.csv",
        ],
    );
    let mut args = vec!["fit", "r.csv", "--out", "rand"];
    args.extend(QUICK_FIT);
    args.push("all");
    rrfit_ok(d, &args);
    assert_eq!(
        pngs(&d.join("rand")),
        vec![
            "synthetic_1um_pp_pp_hemisphere_20-30.png",
            "synthetic_1um_pp_pp_hemisphere_30-40.png",
            "synthetic_1um_pp_trace.png",
        ]
    );
}
