//! The Priest-Germer facet model on the GPU: the search (index table ln|T_ab|^2 + ln sigma)
//! against its CPU f64 twin on out-of-plane and bundled scenes, and the f32 evaluator against
//! the f64 model on the grid of `rrfit stability`. Runs on lavapipe (RRFIT_REQUIRE_GPU=1 makes
//! a missing adapter fail).

mod common;

use rrfit::model::gpu::evaluate::Evaluator;
use rrfit::model::{
    Channel, Convention, EvalPoint, Geometry, ModelKind, ModelSpec, ParamSpace, Params, PointTerms,
    ln_f,
};
use rrfit::search::GpuSearcher;
use rrfit::search::{self, Backend, SearchOptions, SearchProblem};
use rrfit::stability::{self, Grid};

/// As in tests/gpu_search.rs: f32 ln f carries ~1e-6 absolute error per point, so deltas
/// agree to 1e-4 relative, and to 1e-5 absolute near delta = 0.
const DELTA_REL_TOL: f64 = 1e-4;
const DELTA_ABS_TOL: f64 = 1e-5;
/// Candidates whose f32 and f64 scale solves take different (equally valid) accept/reject
/// paths, at most (tests/gpu_search.rs measured 7 in 65,536 on the rr model).
const PATH_DIVERGENCE_MAX_FRACTION: f64 = 1e-3;
const CANDIDATES: u64 = 1 << 14;
/// The report's target for the facet model's f32 twin on the grid of `rrfit stability` (README,
/// "Numerical stability"; lavapipe: 3.2e-4, sp 0.1 deg from the plane at grazing angles near a
/// zero of T_sp). Without the limits x_vac and x_cond from f64 it was 0.33 (T_ss at
/// n~ = 1 + 1e-6) and 2.7e-3 (ps at kappa = 100, grazing, 0.1 deg from the plane).
const FACET_MAX_LN_F: f64 = 1e-3;
/// ... and outside the regions of the report (lavapipe: 3.1e-5), as for the rr model.
const FACET_ELSEWHERE_LN_F: f64 = 1e-4;

fn pg(convention: Convention) -> ModelSpec {
    ModelSpec {
        kind: ModelKind::PriestGermer,
        convention,
    }
}

/// Out-of-plane scenes made with the facet model (2 % deterministic ripple on ln x, so that no
/// candidate fits exactly), in every channel.
fn synthetic_scene(spec: ModelSpec, channel: Channel) -> Vec<EvalPoint> {
    let truth = Params {
        rho_d: 0.03,
        rho_s: 2.0,
        s: 0.2,
        q: 2.5,
        n: 1.5,
        kappa: 0.02,
    };
    let mut out = Vec::new();
    for ti in [15.0, 50.0, 75.0] {
        for ps in [0.0, 35.0, 90.0, 150.0] {
            for k in 0..12 {
                let ts = 3.0 + 7.0 * k as f64;
                let terms = PointTerms::new(Geometry::from_degrees(ti, ts, ps));
                let ripple = 0.02 * ((out.len() as f64) * 1.7).sin();
                out.push(EvalPoint {
                    terms,
                    channel,
                    ln_x: ln_f(spec, &truth, channel, &terms) + ripple,
                });
            }
        }
    }
    out
}

/// Every candidate's delta on the GPU against the CPU twin; returns the largest relative
/// difference where both took the same path.
fn compare(gpu: &GpuSearcher, problem: &SearchProblem, label: &str) -> f64 {
    let opts = SearchOptions {
        candidates: CANDIDATES,
        top_k: 8,
        seed: 5,
        all: true,
    };
    let g = search::run(&Backend::Gpu(gpu), problem, &opts).expect("GPU search");
    let c = search::run(&Backend::Cpu, problem, &opts).expect("CPU search");
    let (ga, ca) = (g.all.as_ref().unwrap(), c.all.as_ref().unwrap());
    assert_eq!(ga.len(), ca.len());
    let (mut off, mut worst, mut finite) = (0usize, 0.0f64, 0usize);
    for (i, (gs, cs)) in ga.iter().zip(ca).enumerate() {
        let (gd, cd) = (gs.delta, cs.delta);
        if !cd.is_finite() {
            assert!(
                !gd.is_finite(),
                "{label}: candidate {i}: GPU {gd}, CPU {cd}"
            );
            continue;
        }
        finite += 1;
        let rel = ((gd - cd) / cd).abs();
        if rel > DELTA_REL_TOL && (gd - cd).abs() > DELTA_ABS_TOL {
            off += 1;
            // A diverged path must still report what f64 says of its own parameters.
            let (params, exact) = common::f64_delta_at(problem, &g.plan, gs);
            assert!(
                (gd - exact).abs() <= DELTA_REL_TOL * exact + DELTA_ABS_TOL,
                "{label}: candidate {i} ({params}): GPU {gd}, f64 at its parameters {exact}"
            );
        } else {
            worst = worst.max(rel);
        }
    }
    assert!(finite > 0, "{label}: no finite candidate");
    assert!(
        off as f64 <= PATH_DIVERGENCE_MAX_FRACTION * CANDIDATES as f64,
        "{label}: {off} candidates differ from the CPU"
    );
    assert_eq!(g.top[0].index, c.top[0].index, "{label}: best candidate");
    worst
}

#[test]
fn gpu_search_matches_cpu_twin_for_the_facet_model() {
    let Some(gpu) = common::gpu() else { return };
    let mut worst = 0.0f64;
    for conv in [Convention::Thesis, Convention::Mueller] {
        for channel in Channel::ALL {
            let spec = pg(conv);
            let problem =
                SearchProblem::new(spec, synthetic_scene(spec, channel), ParamSpace::default());
            worst = worst.max(compare(
                &gpu,
                &problem,
                &format!("synthetic {channel} {conv}"),
            ));
        }
    }
    // Measured data (in plane: sp and ps are the diffuse term alone there).
    for scene in common::all_scenes().iter().step_by(5) {
        let problem = SearchProblem::new(
            pg(Convention::Thesis),
            scene.eval_points(),
            ParamSpace::default(),
        );
        worst = worst.max(compare(&gpu, &problem, &scene.label()));
    }
    eprintln!("largest relative delta difference GPU vs CPU (same path): {worst:e}");
}

#[test]
fn stability_report_of_the_facet_model_stays_within_its_measured_bounds() {
    let Some(gpu) = common::gpu() else { return };
    let ev = Evaluator::new(gpu.context()).expect("evaluator");
    let report = stability::run(&ev, pg(Convention::Thesis), &Grid::standard()).expect("report");
    eprintln!("{}", report.terminal());
    assert!(report.values >= 4_000_000, "{}", report.values);
    assert_eq!(report.nonfinite_unexpected, 0);
    assert_eq!(report.nonfinite_mismatch, 0);
    assert!(
        report.max_abs_err_ln_f <= FACET_MAX_LN_F,
        "max |ln f_gpu - ln f_cpu| = {:e}",
        report.max_abs_err_ln_f
    );
    assert!(
        report.elsewhere.max_abs_err_ln_f <= FACET_ELSEWHERE_LN_F,
        "outside the regions: {:e}",
        report.elsewhere.max_abs_err_ln_f
    );
    // The exact zeros (cross-polarized in plane, n~ = 1) are -inf on both sides.
    assert!(report.nonfinite_expected > 0);
}
