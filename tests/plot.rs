//! PNG output of `rrfit::report::plot`.

use std::path::Path;

use rrfit::report::plot::{Series, fit_plot, residual_plot, trace_plot};

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).expect("plot written");
    assert!(
        bytes.len() > 5_000,
        "{} is only {} bytes",
        path.display(),
        bytes.len()
    );
    assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
    // IHDR: width and height, big-endian, right after the signature and chunk header.
    let w = u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]);
    let h = u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]);
    assert_eq!((w, h), (1000, 700));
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
    assert_png(&path);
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

#[test]
fn example_fit_plot() {
    let path = std::env::temp_dir().join("rrfit_plot_example.png");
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
    assert_png(&path);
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
    assert_png(&path);
}

#[test]
fn missing_directory_is_an_error_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no").join("such");
    let (data, solid, dashed) = example();
    let s = &data[..1];

    let p = missing.join("fit.png");
    let e = fit_plot(&p, "t", &data, &solid, &dashed).unwrap_err();
    assert!(e.to_string().contains("no"), "{e}");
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
    assert_png(&path);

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
    assert_png(&p);
    let p = dir.path().join("fit_one.png");
    fit_plot(
        &p,
        "one point",
        std::slice::from_ref(&one),
        std::slice::from_ref(&one),
        std::slice::from_ref(&none),
    )
    .unwrap();
    assert_png(&p);

    let p = dir.path().join("trace_empty.png");
    trace_plot(&p, "empty", &[]).unwrap();
    assert_png(&p);
    let p = dir.path().join("trace_one.png");
    trace_plot(
        &p,
        "one",
        &[("one".into(), vec![(0.0, 2.0)]), ("none".into(), vec![])],
    )
    .unwrap();
    assert_png(&p);

    let p = dir.path().join("res_empty.png");
    residual_plot(&p, "empty", &[]).unwrap();
    assert_png(&p);
    let p = dir.path().join("res_one.png");
    residual_plot(&p, "one", &[one.clone(), none]).unwrap();
    assert_png(&p);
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
