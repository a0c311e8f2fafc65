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
/// Candidates compared per scene (the issue asks for 65,536).
const CANDIDATES: u64 = 1 << 16;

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
        for (i, (gd, cd)) in ga.iter().zip(ca).enumerate() {
            if cd.is_finite() {
                let rel = ((gd - cd) / cd).abs();
                worst = worst.max(rel);
                assert!(
                    rel <= DELTA_REL_TOL,
                    "{}: candidate {i} ({}) GPU {gd} CPU {cd} rel {rel:e}",
                    scene.label(),
                    g.plan.candidate(i as u64).params
                );
            } else {
                assert!(
                    !gd.is_finite(),
                    "{}: candidate {i}: GPU {gd}, CPU {cd}",
                    scene.label()
                );
            }
        }
        assert_eq!(
            g.top[0].index,
            c.top[0].index,
            "{}: best candidate differs: GPU {:?} CPU {:?}",
            scene.label(),
            g.top[0],
            c.top[0]
        );
    }
    eprintln!("largest relative delta difference GPU vs CPU: {worst:e}");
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
    for kind in [ModelKind::Rr, ModelKind::Classic] {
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
                let gd = out.all.as_ref().unwrap()[0];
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
    assert_eq!(checked, 2 * 5 * params.len());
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
