//! Helpers shared by the integration tests.
#![allow(dead_code)]

use rrfit::data::{self, Scene, SceneSelector};
use rrfit::gpu::GpuError;
use rrfit::model::{Channel, Geometry, Params};
use rrfit::search::{GpuSearcher, Scored, SearchPlan, SearchProblem};
use serde::Deserialize;

pub const DATA_FILES: [&str; 4] = [
    "glossy_paint_rr_abc.csv",
    "nist_ptfe_inplane.csv",
    "polished_metal_rr_gauss.csv",
    "rough_dielectric_facet_cauchy.csv",
];

pub fn data_path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/data")
        .join(name)
}

/// Every (material, wavelength, channel) scene of every bundled data set, all incident angles.
pub fn all_scenes() -> Vec<Scene> {
    let mut out = Vec::new();
    for f in DATA_FILES {
        let ds = data::load_file(&data_path(f)).expect("bundled data loads");
        for s in ds.summary() {
            let sel = SceneSelector {
                material: Some(s.material.clone()),
                wavelength_um: Some(s.wavelength_um),
                channels: vec![s.channel],
                ..Default::default()
            };
            out.push(ds.select(&sel).expect("scene of the summary selects"));
        }
    }
    out
}

/// The GPU searcher on the default adapter. Without an adapter the test is skipped (returns
/// None), unless RRFIT_REQUIRE_GPU=1 (CI), where it fails.
pub fn gpu() -> Option<GpuSearcher> {
    match GpuSearcher::new() {
        Ok(g) => {
            eprintln!("GPU adapter: {}", g.context().adapter_name());
            Some(g)
        }
        Err(e @ GpuError::NoAdapter(_)) => {
            if std::env::var("RRFIT_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("RRFIT_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            record_gpu_skip(&e.to_string());
            None
        }
        Err(e) => panic!("GPU initialisation failed: {e}"),
    }
}

/// The variable naming the file where skipped GPU tests are recorded (scripts/test.sh sets it
/// and counts the lines at the end of its run).
pub const GPU_SKIP_LOG_VAR: &str = "RRFIT_GPU_SKIP_LOG";

/// Says that the running test skips for want of a GPU adapter: on stderr, and as one line
/// `<test name>\t<reason>` appended to the file `RRFIT_GPU_SKIP_LOG` names, where it is set.
pub fn record_gpu_skip(reason: &str) {
    let test = std::thread::current()
        .name()
        .unwrap_or("unnamed test")
        .to_string();
    eprintln!("skipping GPU test {test}: {reason}");
    let Some(path) = std::env::var_os(GPU_SKIP_LOG_VAR) else {
        return;
    };
    // One write of one line in append mode: lines of tests running in parallel do not mix.
    let line = format!("{test}\t{}\n", reason.replace(['\n', '\t'], " "));
    let written = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut f| std::io::Write::write_all(&mut f, line.as_bytes()));
    if let Err(e) = written {
        panic!("cannot record the skip in {}: {e}", path.display());
    }
}

fn log_space(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| (lo.ln() + (hi / lo).ln() * k as f64 / (n - 1) as f64).exp())
        .collect()
}

/// The extreme grid of the foundation issue: s 1e-6..10, q 1.5..10, n 1..100 (and 1 + 1e-6),
/// kappa 0..100, rho_d = 0 and > 0, angles to 89.9 degrees, in and out of plane.
pub fn extreme_grid() -> (Vec<Params>, Vec<Geometry>) {
    let mut params = Vec::new();
    for &s in &log_space(1e-6, 10.0, 5) {
        for &q in &[1.5, 3.0, 10.0] {
            for &n in &[1.0, 1.0 + 1e-6, 1.5, 10.0, 100.0] {
                for &kappa in &[0.0, 1e-6, 1.0, 100.0] {
                    for &rho_d in &[0.0, 0.1] {
                        params.push(Params {
                            rho_d,
                            rho_s: 1.0,
                            s,
                            q,
                            n,
                            kappa,
                        });
                    }
                }
            }
        }
    }
    let mut geoms = Vec::new();
    for &ti in &[0.0, 30.0, 60.0, 85.0, 89.9] {
        for &ts in &[-89.9, -60.0, -ti, 0.0, ti, 45.0, 89.9] {
            geoms.push(Geometry::from_degrees(ti, ts, 0.0));
        }
        geoms.push(Geometry::from_degrees(ti, 45.0, 90.0));
        geoms.push(Geometry::from_degrees(ti, 89.9, 179.0));
    }
    (params, geoms)
}

pub const POLARIZED: [Channel; 4] = [Channel::Ss, Channel::Sp, Channel::Ps, Channel::Pp];

/// The SCATMECH reference vectors of tests/data/q_vectors.json.
#[derive(Deserialize)]
pub struct Vectors {
    pub vectors: Vec<Vector>,
}

/// One SCATMECH reference vector (fields as in the file).
#[derive(Deserialize)]
#[allow(non_snake_case)]
pub struct Vector {
    pub n: f64,
    pub kappa: f64,
    pub theta_i_deg: f64,
    pub theta_s_deg: f64,
    pub phi_s_deg: f64,
    pub in_plane: bool,
    pub Q_ss: f64,
    pub Q_pp: f64,
    pub Q_sp: f64,
    pub Q_ps: f64,
    /// The generator's (Q_ss + Q_sp + Q_ps + Q_pp) / 2.
    pub Q_M00: f64,
    /// SCATMECH's own Mueller-matrix M00, normalized like the Q (tests/data/m00_mueller.py).
    pub M00_mueller: f64,
}

pub fn load_vectors() -> Vec<Vector> {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/q_vectors.json"
    ))
    .expect("tests/data/q_vectors.json");
    serde_json::from_str::<Vectors>(&text)
        .expect("q_vectors.json parses")
        .vectors
}

/// How much the printed numerator of Q_pp, x = A_i A_s cos ps - eps sin ti sin ts, cancels at a
/// vector: (|A_i A_s cos ps| + |eps sin ti sin ts|) / |x|. SCATMECH evaluates that form, so near
/// a zero of Q_pp (Brewster's angle) its relative rounding error in Q_pp is ~2 f64::EPSILON
/// times this; rrfit's form (`model::q::x_pp`) does not cancel there.
pub fn printed_pp_cancellation(v: &Vector) -> f64 {
    use rrfit::model::complex::{c_abs2, c_add, c_mul, c_scale};
    use rrfit::model::q::{eps_minus_one, root_a};
    let pt = rrfit::model::PointTerms::new(Geometry::from_degrees(
        v.theta_i_deg,
        v.theta_s_deg,
        v.phi_s_deg,
    ));
    let em1 = eps_minus_one(v.n - 1.0, v.kappa);
    let eps = rrfit::model::complex::C64::new(em1.re + 1.0, em1.im);
    let prod = c_scale(
        c_mul(root_a(em1, pt.cos_ti), root_a(em1, pt.cos_ts)),
        pt.cos_ps,
    );
    let cross = c_scale(eps, -pt.sin_ti * pt.sin_ts);
    (c_abs2(prod).sqrt() + c_abs2(cross).sqrt()) / c_abs2(c_add(prod, cross)).sqrt()
}

/// SCATMECH and rrfit compute the same closed forms in f64: only rounding separates them.
pub const SCATMECH_REL_TOL: f64 = 1e-12;
/// A reference value below this fraction of its channel scale is SCATMECH's rounding noise next
/// to zero (e.g. Q_sp at an azimuth of 180 deg); it is compared absolutely against the scale.
pub const NEAR_ZERO_REL: f64 = 1e-14;

/// Checks one Q value against a SCATMECH vector: relative error within `SCATMECH_REL_TOL`
/// (near-zero references absolutely against the channel scale; near a zero of Q_pp the
/// printed form that SCATMECH evaluates cancels, so its tolerance grows with that
/// cancellation, see `printed_pp_cancellation`). Returns the error, or a message.
pub fn check_scatmech(v: &Vector, channel: &str, got: f64, want: f64) -> Result<f64, String> {
    let scale = v.Q_ss.abs().max(v.Q_pp.abs());
    let err = if want.abs() < NEAR_ZERO_REL * scale {
        (got - want).abs() / scale
    } else if want == 0.0 {
        got.abs()
    } else {
        ((got - want) / want).abs()
    };
    let tol = if channel == "pp" {
        SCATMECH_REL_TOL.max(4.0 * f64::EPSILON * printed_pp_cancellation(v))
    } else {
        SCATMECH_REL_TOL
    };
    if err <= tol {
        Ok(err)
    } else {
        Err(format!(
            "Q_{channel} n={} k={} ti={} ts={} ps={}: got {got:e}, want {want:e}, err {err:e}",
            v.n, v.kappa, v.theta_i_deg, v.theta_s_deg, v.phi_s_deg
        ))
    }
}

/// A GPU search result's own parameters (its candidate's index and shape with the solved
/// rho_d and rho_s) and the f64 delta there, which the GPU's delta must match.
pub fn f64_delta_at(problem: &SearchProblem, plan: &SearchPlan, scored: &Scored) -> (Params, f64) {
    let params = Params {
        rho_d: scored.rho_d,
        rho_s: scored.rho_s,
        ..plan.candidate(scored.index).params
    };
    let exact = rrfit::model::log_error(problem.spec, &params, &problem.points);
    (params, exact)
}
