//! `rrfit synth --geometry`: the hemisphere grid and seeded random directions (row counts,
//! angle ranges, determinism by seed), their round trip through the loader, the file's values
//! against the model at each row, and the default in-plane output against a file written by
//! the code before `--geometry` existed.

use std::path::Path;
use std::process::Command;

use rrfit::data::parse_bytes;
use rrfit::model::{Channel, Geometry, ModelSpec, Params, PointTerms, ln_f};
use rrfit::synth::{IncidenceRange, SynthGeometry, SynthSpec, generate_with, to_csv};

/// The file's BRDF is written with `{:e}` (shortest round trip): the loader gets the same f64.
/// Evaluating an in-plane backscatter row at (|theta_s|, phi_s = 180) instead of the signed
/// theta_s differs from it by the rounding of sin and cos of pi.
const MODEL_REL_TOL: f64 = 1e-12;
/// Tolerance of a sample mean: this many standard errors.
const MEAN_SIGMAS: f64 = 5.0;

fn params() -> Params {
    Params {
        rho_d: 0.05,
        rho_s: 1.3,
        s: 0.2,
        q: 2.0,
        n: 1.5,
        kappa: 0.01,
    }
}

fn spec(theta_i_deg: Vec<f64>, noise: f64, seed: u64) -> SynthSpec {
    SynthSpec {
        material: "synthetic".into(),
        wavelength_um: 1.0,
        params: params(),
        model: ModelSpec::default(),
        theta_i_deg,
        theta_s_deg: Vec::new(),
        channels: vec![Channel::Ss, Channel::Sp, Channel::Ps, Channel::Pp],
        noise,
        floor: 0.0,
        seed,
    }
}

fn random(count: usize, lo: f64, hi: f64) -> SynthGeometry {
    SynthGeometry::Random {
        count,
        theta_i: IncidenceRange { lo, hi },
    }
}

fn is_in_plane(phi: f64) -> bool {
    phi == 0.0
}

#[test]
fn hemisphere_rows_and_angles() {
    let s = spec(vec![0.0, 45.0], 0.0, 1);
    let rows = generate_with(&s, &SynthGeometry::Hemisphere { step_deg: 30.0 }).unwrap();
    // Rings 0, 30, 60: 1 direction, 2 round(180 sin 30 / 30) = 6, 2 round(180 sin 60 / 30) = 10.
    assert_eq!(rows.len(), 2 * 17 * 4);
    for r in &rows {
        assert!(r.phi_s_deg > -180.0 && r.phi_s_deg <= 180.0, "{r:?}");
        if is_in_plane(r.phi_s_deg) {
            assert!(r.theta_s_deg.abs() < 90.0, "{r:?}");
        } else {
            assert!(r.theta_s_deg >= 0.0 && r.theta_s_deg < 90.0, "{r:?}");
            assert_ne!(r.phi_s_deg, 180.0, "phi_s = 180 is written in plane: {r:?}");
        }
    }
    // In plane per incident angle and channel: 0, +-30, +-60 (phi_s = 0 and 180 on each ring).
    let mut in_plane: Vec<f64> = rows
        .iter()
        .filter(|r| r.theta_i_deg == 45.0 && r.channel == Channel::Ss)
        .filter(|r| is_in_plane(r.phi_s_deg))
        .map(|r| r.theta_s_deg)
        .collect();
    in_plane.sort_by(f64::total_cmp);
    assert_eq!(in_plane, vec![-60.0, -30.0, 0.0, 30.0, 60.0]);
    // The ring at 60 degrees: azimuths 36 degrees apart.
    let mut ring: Vec<f64> = rows
        .iter()
        .filter(|r| r.theta_i_deg == 0.0 && r.channel == Channel::Pp)
        .filter(|r| r.theta_s_deg == 60.0 && !is_in_plane(r.phi_s_deg))
        .map(|r| r.phi_s_deg)
        .collect();
    ring.sort_by(f64::total_cmp);
    assert_eq!(
        ring,
        vec![-144.0, -108.0, -72.0, -36.0, 36.0, 72.0, 108.0, 144.0]
    );
}

#[test]
fn random_rows_cover_the_hemisphere_and_the_incidence_range() {
    let n = 20_000;
    let s = spec(vec![], 0.02, 7);
    let rows = generate_with(&s, &random(n, 10.0, 70.0)).unwrap();
    assert_eq!(rows.len(), n * 4);
    for r in &rows {
        assert!((10.0..=70.0).contains(&r.theta_i_deg), "{r:?}");
        assert!((0.0..=85.0).contains(&r.theta_s_deg), "{r:?}");
        assert!(r.phi_s_deg > -180.0 && r.phi_s_deg <= 180.0, "{r:?}");
    }
    // The four channels of a direction share its geometry.
    for chunk in rows.chunks(4) {
        assert!(chunk.iter().all(|r| r.theta_s_deg == chunk[0].theta_s_deg
            && r.phi_s_deg == chunk[0].phi_s_deg
            && r.theta_i_deg == chunk[0].theta_i_deg));
    }
    // Uniform in solid angle: cos theta_s uniform on [cos 85, 1]; phi_s and theta_i uniform.
    let dirs: Vec<_> = rows.iter().step_by(4).collect();
    let mean =
        |f: &dyn Fn(&&rrfit::synth::SynthRow) -> f64| dirs.iter().map(f).sum::<f64>() / n as f64;
    let c85 = 85f64.to_radians().cos();
    let check = |got: f64, lo: f64, hi: f64, what: &str| {
        let (m, sd) = ((lo + hi) / 2.0, (hi - lo) / 12f64.sqrt());
        let tol = MEAN_SIGMAS * sd / (n as f64).sqrt();
        assert!(
            (got - m).abs() < tol,
            "{what}: mean {got}, expected {m} +- {tol}"
        );
    };
    check(
        mean(&|r| r.theta_s_deg.to_radians().cos()),
        c85,
        1.0,
        "cos theta_s",
    );
    check(mean(&|r| r.phi_s_deg), -180.0, 180.0, "phi_s");
    check(mean(&|r| r.theta_i_deg), 10.0, 70.0, "theta_i");
}

#[test]
fn the_same_seed_gives_the_same_file() {
    let g = random(500, 0.0, 80.0);
    let csv = |seed| {
        let s = spec(vec![], 0.02, seed);
        to_csv(&s, &generate_with(&s, &g).unwrap())
    };
    assert_eq!(csv(3), csv(3));
    assert_ne!(csv(3), csv(4));
}

#[test]
fn files_round_trip_through_the_loader_and_equal_the_model() {
    let s = spec(vec![0.0, 30.0, 60.0], 0.0, 2);
    for g in [
        SynthGeometry::Hemisphere { step_deg: 10.0 },
        random(300, 5.0, 75.0),
    ] {
        let rows = generate_with(&s, &g).unwrap();
        let ds = parse_bytes(to_csv(&s, &rows).as_bytes(), "synth.csv").expect("loads");
        assert_eq!(ds.rows.len(), rows.len());
        let mut cross_signal = 0;
        for (r, d) in rows.iter().zip(&ds.rows) {
            assert_eq!(
                (d.channel, d.theta_i_deg, d.theta_s_deg, d.phi_s_deg, d.brdf),
                (r.channel, r.theta_i_deg, r.theta_s_deg, r.phi_s_deg, r.brdf)
            );
            // The model at the row, with backscatter rows as (|theta_s|, phi_s = 180).
            let (ts, phi) = if d.theta_s_deg < 0.0 {
                (-d.theta_s_deg, 180.0)
            } else {
                (d.theta_s_deg, d.phi_s_deg)
            };
            let t = PointTerms::new(Geometry::from_degrees(d.theta_i_deg, ts, phi));
            let f = ln_f(ModelSpec::default(), &params(), d.channel, &t).exp();
            assert!(
                ((d.brdf - f) / f).abs() < MODEL_REL_TOL,
                "line {}: {} against the model's {f}",
                d.line,
                d.brdf
            );
            let diffuse = params().rho_d / std::f64::consts::PI;
            if matches!(d.channel, Channel::Sp | Channel::Ps) && d.brdf > diffuse * 1.01 {
                cross_signal += 1;
            }
        }
        assert!(
            cross_signal > 0,
            "sp and ps hold no specular part out of plane"
        );
    }
}

fn rrfit(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("rrfit runs")
}

const PARAMS: &str = "rho_d=0.05,rho_s=1.3,s=0.2,q=2,n=1.5,kappa=0.01";

#[test]
fn the_default_output_is_that_of_the_in_plane_grid_before_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let out = rrfit(
        dir.path(),
        &[
            "synth",
            "--params",
            PARAMS,
            "--theta-i",
            "20,60",
            "--theta-s",
            "-80:80:20",
            "--channels",
            "ss,pp",
            "--seed",
            "5",
            "--out",
            "a.csv",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = std::fs::read(dir.path().join("a.csv")).unwrap();
    let want = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/synth_inplane_before_geometry.csv"
    ))
    .unwrap();
    assert!(got == want, "the in-plane output changed");
}

#[test]
fn geometry_options_write_files_and_bad_ones_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let ok = rrfit(
        dir.path(),
        &[
            "synth",
            "--params",
            PARAMS,
            "--geometry",
            "random:50",
            "--theta-i-range",
            "10:20",
            "--channels",
            "sp,ps",
            "--out",
            "r.csv",
        ],
    );
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let ds = rrfit::data::load_file(&dir.path().join("r.csv")).unwrap();
    assert_eq!(ds.rows.len(), 100);
    assert!(
        ds.rows
            .iter()
            .all(|r| (10.0..=20.0).contains(&r.theta_i_deg))
    );
    for (args, needle) in [
        (vec!["--geometry", "hemisphere:0.1"], "STEP must be within"),
        (vec!["--geometry", "random:0"], "N must be within"),
        (vec!["--geometry", "sphere:3"], "unknown geometry"),
        (vec!["--theta-i-range", "10:20"], "random:N only"),
        (
            vec!["--geometry", "random:5", "--theta-i-range", "30:10"],
            "LO <= HI",
        ),
        (
            vec!["--geometry", "hemisphere:5", "--theta-s", "0:80:5"],
            "--theta-s",
        ),
    ] {
        let mut a = vec!["synth", "--params", PARAMS, "--out", "x.csv"];
        a.extend(args.iter().copied());
        let out = rrfit(dir.path(), &a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!dir.path().join("x.csv").exists());
    }
}
