//! The GPU search against its CPU f64 twin on every bundled data set and channel, and on the
//! extreme grid. Runs on lavapipe in CI (RRFIT_REQUIRE_GPU=1 makes a missing adapter fail).

mod common;

use rrfit::model::brdf::ModelKind;
use rrfit::model::{Channel, Convention, EvalPoint, ModelSpec, ParamSpace, PointTerms, log_error};
use rrfit::search::{self, Backend, SearchOptions, SearchProblem};

/// f32 evaluation of ln f carries ~1e-6 absolute error per point (values up to ~30 in
/// magnitude, f32 epsilon 6e-8); delta is a mean of such terms, so 1e-4 relative holds for
/// every delta above ~0.01 with a wide margin.
const DELTA_REL_TOL: f64 = 1e-4;
/// ... and near delta = 0 (cross-polarized in-plane scenes are the diffuse term alone, fitted
/// exactly) the same ~1e-6 per point is an absolute error.
const DELTA_ABS_TOL: f64 = 1e-5;
/// Candidates compared per scene (the issue asks for 65,536).
const CANDIDATES: u64 = 1 << 16;
/// Each candidate's scale is solved iteratively, and each step is accepted when it lowers
/// delta: where a trial's delta equals the current one to within f32 rounding, f32 and f64 can
/// branch differently and then follow different (equally valid) paths. Measured on the 35
/// bundled scenes: at most 7 of 65,536 candidates per scene, 19 of 2.3 million in all. Those
/// may differ by more than DELTA_REL_TOL from the CPU, but the GPU's own result must be exact
/// (its delta is what f64 says of its parameters).
const PATH_DIVERGENCE_MAX_FRACTION: f64 = 1e-3;
/// Every this many candidates, the GPU's reported delta is checked against the f64 model at the
/// GPU's own parameters (index, shape and the solved scale).
const EXACT_CHECK_STRIDE: usize = 256;

fn spec(kind: ModelKind, convention: Convention) -> ModelSpec {
    ModelSpec { kind, convention }
}

#[test]
fn gpu_matches_cpu_on_every_data_set_and_channel() {
    let Some(gpu) = common::gpu() else { return };
    let opts = SearchOptions {
        candidates: CANDIDATES,
        top_k: 8,
        seed: 7,
        all: true,
    };
    let scenes = common::all_scenes();
    assert!(scenes.len() >= 35, "{} scenes", scenes.len());
    let mut worst = 0.0f64;
    for scene in &scenes {
        let problem = SearchProblem::new(
            spec(ModelKind::Rr, Convention::Thesis),
            scene.eval_points(),
            ParamSpace::default(),
        );
        let g = search::run(&Backend::Gpu(&gpu), &problem, &opts).expect("GPU search");
        let c = search::run(&Backend::Cpu, &problem, &opts).expect("CPU search");
        let (ga, ca) = (g.all.as_ref().unwrap(), c.all.as_ref().unwrap());
        assert_eq!(ga.len() as u64, CANDIDATES);
        assert_eq!(ca.len() as u64, CANDIDATES);
        let mut off = 0usize;
        let mut scene_worst = 0.0f64;
        for (i, (gs, cs)) in ga.iter().zip(ca).enumerate() {
            let (gd, cd) = (gs.delta, cs.delta);
            assert_eq!(gs.index, i as u64);
            if cd.is_finite() {
                assert!(
                    gd.is_finite(),
                    "{}: candidate {i}: GPU delta {gd} where the CPU's is {cd}",
                    scene.label()
                );
                // Equal deltas (0 on both in the in-plane cross-polarized scenes) agree; a CPU
                // 0 against a GPU value is an infinite ratio, a divergence: the exact check.
                let rel = if gd == cd {
                    0.0
                } else {
                    ((gd - cd) / cd).abs()
                };
                let diverged = rel > DELTA_REL_TOL;
                if diverged {
                    off += 1;
                } else {
                    scene_worst = scene_worst.max(rel);
                }
                if diverged || i % EXACT_CHECK_STRIDE == 0 {
                    let (params, exact) = common::f64_delta_at(&problem, &g.plan, gs);
                    assert!(
                        (gd - exact).abs() <= DELTA_REL_TOL * exact + DELTA_ABS_TOL,
                        "{}: candidate {i} ({params}): GPU delta {gd}, f64 at the same parameters {exact}",
                        scene.label()
                    );
                }
            } else {
                assert!(
                    !gd.is_finite(),
                    "{}: candidate {i}: GPU {gd}, CPU {cd}",
                    scene.label()
                );
            }
        }
        assert!(
            off as f64 <= PATH_DIVERGENCE_MAX_FRACTION * CANDIDATES as f64,
            "{}: {off} candidates differ from the CPU by more than {DELTA_REL_TOL}",
            scene.label()
        );
        worst = worst.max(scene_worst);
        assert_eq!(
            g.top[0].index,
            c.top[0].index,
            "{}: best candidate differs: GPU {:?} CPU {:?}",
            scene.label(),
            g.top[0],
            c.top[0]
        );
    }
    eprintln!("largest relative delta difference GPU vs CPU (same path): {worst:e}");
}

#[test]
fn extreme_grid_is_finite_on_the_gpu_where_it_is_on_the_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let (params, geoms) = common::extreme_grid();
    let opts = SearchOptions {
        candidates: 1,
        top_k: 1,
        seed: 1,
        all: true,
    };
    let mut checked = 0;
    for kind in ModelKind::ALL {
        for channel in Channel::ALL {
            let points: Vec<EvalPoint> = geoms
                .iter()
                .map(|g| EvalPoint {
                    terms: PointTerms::new(*g),
                    channel,
                    ln_x: 0.0,
                })
                .collect();
            for p in &params {
                let mut space = ParamSpace::default();
                space.lo[2] = 1e-6;
                for (i, v) in p.to_array().into_iter().enumerate() {
                    space.fixed[i] = Some(v);
                }
                let s = spec(kind, Convention::Thesis);
                let problem = SearchProblem::new(s, points.clone(), space);
                let out = search::run(&Backend::Gpu(&gpu), &problem, &opts).expect("GPU search");
                let gd = out.all.as_ref().unwrap()[0].delta;
                let cd = log_error(s, p, &points);
                if cd.is_finite() {
                    assert!(gd.is_finite(), "{kind:?} {channel} {p}: GPU {gd}, CPU {cd}");
                    assert!(
                        ((gd - cd) / cd).abs() < 1e-3,
                        "{kind:?} {channel} {p}: GPU {gd}, CPU {cd}"
                    );
                } else {
                    assert!(
                        !gd.is_finite(),
                        "{kind:?} {channel} {p}: GPU {gd}, CPU {cd}"
                    );
                }
                checked += 1;
            }
        }
    }
    assert_eq!(checked, ModelKind::ALL.len() * 5 * params.len());
}

#[test]
fn two_to_the_24_candidates_work_and_a_too_big_search_is_a_clear_error() {
    let Some(gpu) = common::gpu() else { return };
    let ds = rrfit::data::load_file(&common::data_path("glossy_paint_rr_abc.csv")).expect("data");
    let scene = ds
        .select(&rrfit::data::SceneSelector {
            channels: vec![Channel::Pp],
            theta_i_deg: Some(vec![60.0]),
            ..Default::default()
        })
        .expect("scene");
    // Every 20th point: a small scene, so that 2^24 candidates stay quick on lavapipe.
    let points: Vec<EvalPoint> = scene.eval_points().into_iter().step_by(20).collect();
    let problem = SearchProblem::new(
        spec(ModelKind::Rr, Convention::Thesis),
        points.clone(),
        ParamSpace::default(),
    );
    let opts = SearchOptions {
        candidates: 1 << 24,
        top_k: 4,
        seed: 3,
        all: false,
    };
    let out = search::run(&Backend::Gpu(&gpu), &problem, &opts).expect("2^24 candidates");
    assert_eq!(out.plan.candidates(), 1 << 24);
    assert_eq!(out.bests.len(), 1 << 18);
    assert!(
        out.trace.len() >= 4,
        "chunked dispatches: {}",
        out.trace.len()
    );
    // The reported best is what the f64 model says of that candidate.
    let best = out.top[0];
    let f64_delta = log_error(problem.spec, &best.params, &points);
    assert!(((best.log_error - f64_delta) / f64_delta).abs() < 1e-3);
    // Every candidate's delta for 2^30 candidates needs 4 GiB in one buffer: refused up front.
    let huge = SearchOptions {
        candidates: 1 << 30,
        all: true,
        ..opts
    };
    match search::run(&Backend::Gpu(&gpu), &problem, &huge) {
        Err(rrfit::gpu::GpuError::TooBig(msg)) => assert!(msg.contains("bytes"), "{msg}"),
        Err(e) => panic!("expected TooBig, got {e}"),
        Ok(_) => panic!("a 4 GiB buffer was accepted"),
    }
}

/// The GPU's scale solve in each convention: at every candidate the GPU's delta is what f64
/// says of its own parameters (index, shape and its solved rho_d, rho_s). A convention the
/// GPU got wrong would still give the CPU's delta (the factor of 2 between the conventions
/// goes into rho_s), but not at those parameters.
#[test]
fn the_gpu_scale_solve_follows_the_convention() {
    let Some(gpu) = common::gpu() else { return };
    let ds = rrfit::data::load_file(&common::data_path("glossy_paint_rr_abc.csv")).expect("data");
    let opts = SearchOptions {
        candidates: 1 << 12,
        top_k: 4,
        seed: 11,
        all: true,
    };
    for convention in [Convention::Thesis, Convention::Mueller] {
        for channel in [Channel::Pp, Channel::Unpolarized] {
            let scene = ds
                .select(&rrfit::data::SceneSelector {
                    channels: vec![channel],
                    theta_i_deg: Some(vec![40.0]),
                    ..Default::default()
                })
                .expect("scene");
            let problem = SearchProblem::new(
                spec(ModelKind::Rr, convention),
                scene.eval_points(),
                ParamSpace::default(),
            );
            let g = search::run(&Backend::Gpu(&gpu), &problem, &opts).expect("GPU search");
            let mut checked = 0;
            for (i, gs) in g.all.as_ref().expect("all").iter().enumerate() {
                if !gs.delta.is_finite() {
                    continue;
                }
                let (params, exact) = common::f64_delta_at(&problem, &g.plan, gs);
                assert!(
                    (gs.delta - exact).abs() <= DELTA_REL_TOL * exact + DELTA_ABS_TOL,
                    "{convention} {channel}: candidate {i} ({params}): GPU delta {}, f64 at \
                     the same parameters {exact}",
                    gs.delta
                );
                checked += 1;
            }
            assert!(
                checked > 1000,
                "{convention} {channel}: {checked} finite candidates"
            );
        }
    }
}
