//! The complete fit: search, refinement and reports, on synthetic scenes with known answers
//! and on the bundled data through the binary.

mod common;

use std::process::Command;

use rrfit::data::{Scene, SceneSelector, parse_bytes};
use rrfit::fit::{FitError, FitMode, FitOptions, FitResult, SceneFits, fit_scene};
use rrfit::model::{
    Channel, Convention, EvalPoint, ModelKind, ModelSpec, PARAM_NAMES, ParamSpace, Params,
};
use rrfit::search::Backend;
use rrfit::synth::{SynthSpec, generate, to_csv};

/// A noise-free synthetic scene is fitted to rounding: anything above this means the fit
/// missed the global basin.
const NOISE_FREE_DELTA: f64 = 1e-4;

fn truth() -> Params {
    Params {
        rho_d: 0.03,
        rho_s: 2.0,
        s: 0.2,
        q: 2.0,
        n: 1.6,
        kappa: 0.05,
    }
}

fn synthetic(channels: Vec<Channel>, convention: Convention, noise: f64) -> rrfit::data::Dataset {
    let spec = SynthSpec {
        material: "synthetic".into(),
        wavelength_um: 1.0,
        params: truth(),
        model: ModelSpec {
            kind: ModelKind::Rr,
            convention,
        },
        theta_i_deg: vec![20.0, 40.0, 60.0, 80.0],
        theta_s_deg: (0..=170).map(|k| -85.0 + k as f64).collect(),
        channels,
        noise,
        floor: 1e-6,
        seed: 3,
    };
    let rows = generate(&spec).expect("synthetic rows");
    parse_bytes(to_csv(&spec, &rows).as_bytes(), "synthetic.csv").expect("synthetic data parses")
}

/// The defaults: the noise-free 60 degree pp fit (next to Brewster's angle, where the lobe
/// all but vanishes) is the hardest of these scenes and needs them (at 2^14 candidates 2 seeds
/// in 8 miss its basin).
fn quick() -> FitOptions {
    FitOptions::default()
}

/// The fits of `scene` on the CPU twin with the default model and bounds.
fn fit_cpu(
    scene: &Scene,
    mode: FitMode,
    opts: &FitOptions,
    progress: &mut dyn FnMut(&FitResult),
) -> Result<SceneFits, FitError> {
    let (spec, space) = (ModelSpec::default(), ParamSpace::default());
    fit_scene(&Backend::Cpu, scene, spec, &space, mode, opts, progress)
}

#[test]
fn a_scenes_fits_side_by_side_are_those_run_one_at_a_time() {
    let ds = synthetic(vec![Channel::Ss], Convention::Thesis, 0.05);
    let scene = ds.select(&SceneSelector::default()).expect("one scene");
    let run = |side_by_side: bool| {
        let mut order = Vec::new();
        let opts = FitOptions {
            candidates: 1 << 10,
            top_k: 8,
            side_by_side,
            ..quick()
        };
        let sf = fit_cpu(&scene, FitMode::Both, &opts, &mut |f| {
            order.push(f.label.clone())
        })
        .expect("fit");
        (sf, order)
    };
    let (alone, alone_order) = run(false);
    let (side, side_order) = run(true);
    assert_eq!(alone_order, ["20", "40", "60", "80", "all"]);
    assert_eq!(side_order, alone_order, "progress sees the fits in order");
    assert_eq!(side.fits.len(), alone.fits.len());
    for (a, b) in alone.fits.iter().zip(&side.fits) {
        assert_eq!(a.label, b.label);
        assert_eq!(a.log_error.to_bits(), b.log_error.to_bits(), "{}", a.label);
        assert_eq!(a.params, b.params, "{}", a.label);
    }
}

#[test]
fn noise_free_scene_is_fitted_to_the_truth() {
    let ds = synthetic(vec![Channel::Pp], Convention::Thesis, 0.0);
    let scene = ds.select(&SceneSelector::default()).expect("one scene");
    let spec = ModelSpec::default();
    let mut seen = 0;
    let sf = fit_scene(
        &Backend::Cpu,
        &scene,
        spec,
        &ParamSpace::default(),
        FitMode::Both,
        &quick(),
        &mut |_| seen += 1,
    )
    .expect("fit");
    assert_eq!(seen, 5);
    assert_eq!(sf.fits.len(), 5);
    let all = sf
        .fits
        .iter()
        .find(|f| f.label == "all")
        .expect("'all' fit");
    assert!(
        all.log_error < NOISE_FREE_DELTA,
        "'all' delta {}",
        all.log_error
    );
    let (p, t) = (all.params.to_array(), truth().to_array());
    for (i, (a, b)) in p.iter().zip(t).enumerate() {
        assert!(((a - b) / b).abs() < 1e-3, "parameter {i}: {a} vs {b}");
    }
    for f in &sf.fits {
        assert!(
            f.log_error <= f.search_log_error + 1e-12,
            "{}: refinement made it worse",
            f.label
        );
        assert!(
            f.log_error < NOISE_FREE_DELTA,
            "{}: delta {}",
            f.label,
            f.log_error
        );
        assert!(f.basin_count >= 1 && f.basin_count <= f.refinements);
        // The trace is a running minimum on a clock that only moves forward.
        assert!(
            f.trace
                .windows(2)
                .all(|w| w[1].t_s >= w[0].t_s && w[1].delta <= w[0].delta)
        );
        assert_eq!(f.log_error_by_angle.len(), f.theta_i_deg.len());
    }
}

#[test]
fn joint_fit_recovers_one_parameter_set_for_two_channels() {
    let ds = synthetic(vec![Channel::Ss, Channel::Pp], Convention::Mueller, 0.0);
    let scene = ds
        .select(&SceneSelector {
            channels: vec![Channel::Ss, Channel::Pp],
            ..Default::default()
        })
        .expect("joint scene");
    let spec = ModelSpec {
        kind: ModelKind::Rr,
        convention: Convention::Mueller,
    };
    let sf = fit_scene(
        &Backend::Cpu,
        &scene,
        spec,
        &ParamSpace::default(),
        FitMode::All,
        &quick(),
        &mut |_| {},
    )
    .expect("joint fit");
    let f = &sf.fits[0];
    assert_eq!(f.channels, vec![Channel::Ss, Channel::Pp]);
    assert_eq!(f.n_points, 2 * 4 * 171);
    assert!(
        f.log_error < NOISE_FREE_DELTA,
        "joint delta {}",
        f.log_error
    );
    assert!(
        ((f.params.n - 1.6) / 1.6).abs() < 1e-3,
        "n = {}",
        f.params.n
    );
}

#[test]
fn fixed_parameters_stay_fixed_and_bounds_are_flagged() {
    let ds = synthetic(vec![Channel::Ss], Convention::Thesis, 0.02);
    let scene = ds.select(&SceneSelector::default()).expect("scene");
    let space = ParamSpace::default()
        .with_fixed("kappa=0.05")
        .expect("fix")
        .with_bounds("n=1:1.5")
        .expect("bounds");
    let sf = fit_scene(
        &Backend::Cpu,
        &scene,
        ModelSpec::default(),
        &space,
        FitMode::All,
        &quick(),
        &mut |_| {},
    )
    .expect("fit");
    let f = &sf.fits[0];
    assert_eq!(f.params.kappa, 0.05);
    assert!(f.params.n <= 1.5);
    // The truth (n = 1.6) is outside the bounds: the fit must end at n = 1.5 and say so.
    assert!(
        f.at_bounds.contains(&"n=hi".to_string()),
        "{:?}",
        f.at_bounds
    );
    assert_eq!(f.stderr["kappa"], None);
}

#[test]
fn gpu_fit_matches_the_cpu_fit() {
    let Some(gpu) = common::gpu() else { return };
    let ds = synthetic(vec![Channel::Pp], Convention::Thesis, 0.02);
    let scene = ds.select(&SceneSelector::default()).expect("scene");
    let run = |b: &Backend<'_>| {
        fit_scene(
            b,
            &scene,
            ModelSpec::default(),
            &ParamSpace::default(),
            FitMode::All,
            &quick(),
            &mut |_| {},
        )
        .expect("fit")
    };
    let g = run(&Backend::Gpu(&gpu));
    let c = run(&Backend::Cpu);
    let (gd, cd) = (g.fits[0].log_error, c.fits[0].log_error);
    assert!((gd - cd).abs() <= 1e-3 * cd, "GPU {gd} vs CPU {cd}");
}

fn rrfit(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("rrfit runs")
}

/// The report's numbers as read back: serde_json's default float parser may miss the last
/// bit of the 17 digits written, so values read from JSON agree to a few ulps, not bit for bit.
const JSON_READ_REL_TOL: f64 = 4.0 * f64::EPSILON;
/// The relative agreement of a fit's reported delta with delta recomputed in f64 from its
/// reported parameters: the same sum in f64, separated by the JSON round trip above
/// (amplified by the model's sensitivity, at most ~1e3 here) and the order of summation.
const REPORTED_DELTA_REL_TOL: f64 = 1e-12;

fn close_read(read: f64, want: f64) -> bool {
    (read - want).abs() <= JSON_READ_REL_TOL * want.abs()
}

/// The values of `rrfit fit` report of glossy_paint_rr_abc.csv in `ch` at 20 and 60 degrees
/// (16,384 candidates, top 4, CPU): the scene as selected, the per-angle and 'all' fits with
/// their point counts, each fit's delta what its parameters give on the data, and the fits
/// bit for bit those of the library's `fit_scene` with the same options.
fn check_report_values(v: &serde_json::Value, data: &str, ch: &str) {
    let channel: Channel = ch.parse().expect("channel name");
    assert_eq!(v["rrfit_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(v["data_file"], data);
    let scene_json = &v["scene"];
    assert_eq!(scene_json["material"], "glossy_paint_rr_abc");
    assert_eq!(scene_json["wavelength_um"], 0.6328);
    assert_eq!(scene_json["channels"], serde_json::json!([ch]));
    assert_eq!(scene_json["truncate_backscatter"], false);
    let ds = rrfit::data::load_file(std::path::Path::new(data)).expect("data");
    let scene = ds
        .select(&SceneSelector {
            channels: vec![channel],
            theta_i_deg: Some(vec![20.0, 60.0]),
            ..Default::default()
        })
        .expect("scene");
    let opts = FitOptions {
        candidates: 16384,
        top_k: 4,
        ..FitOptions::default()
    };
    let library = fit_cpu(&scene, FitMode::Both, &opts, &mut |_| {}).expect("library fit");
    let fits = v["fits"].as_array().expect("fits");
    assert_eq!(fits.len(), library.fits.len());
    let angles: [&[f64]; 3] = [&[20.0], &[60.0], &[20.0, 60.0]];
    for ((f, lib), theta_i) in fits.iter().zip(&library.fits).zip(angles) {
        let label = f["label"].as_str().expect("label");
        assert_eq!(label, lib.label);
        assert_eq!(f["theta_i_deg"], serde_json::json!(theta_i), "{label}");
        assert_eq!(f["n_points"], 171 * theta_i.len(), "{label}");
        assert_eq!(f["candidates"], 16384, "{label}");
        assert_eq!(f["top_k"], 4, "{label}");
        let params: Params = serde_json::from_value(f["params"].clone()).expect("params");
        let same = params
            .to_array()
            .iter()
            .zip(lib.params.to_array())
            .all(|(&a, b)| close_read(a, b));
        assert!(same, "{label}: CLI {params} vs library {}", lib.params);
        let delta = f["log_error"].as_f64().expect("log_error");
        assert!(
            close_read(delta, lib.log_error),
            "{label}: CLI delta {delta} vs library {}",
            lib.log_error
        );
        let points = ds
            .select(&SceneSelector {
                channels: vec![channel],
                theta_i_deg: Some(theta_i.to_vec()),
                ..Default::default()
            })
            .expect("scene of the fit")
            .eval_points();
        assert_eq!(points.len(), 171 * theta_i.len(), "{label}");
        let recomputed = rrfit::model::log_error(ModelSpec::default(), &params, &points);
        assert!(
            ((delta - recomputed) / recomputed).abs() <= REPORTED_DELTA_REL_TOL,
            "{label}: reported delta {delta}, its parameters give {recomputed}"
        );
        for p in rrfit::model::PARAM_NAMES {
            let se = &f["stderr"][p];
            assert!(
                se.is_null() || se.as_f64().is_some_and(|x| x >= 0.0),
                "{label}: stderr {p} {se}"
            );
        }
    }
}

#[test]
fn fit_writes_report_tables_and_figures_and_cross_reads_them() {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = common::data_path("glossy_paint_rr_abc.csv");
    let data = data.to_str().expect("utf-8 path");
    let mut reports = Vec::new();
    for ch in ["ss", "pp"] {
        let json = dir.path().join(format!("{ch}.json"));
        let out = dir.path().join(format!("out_{ch}"));
        let o = rrfit(&[
            "fit",
            data,
            "--polarization",
            ch,
            "--theta-i",
            "20,60",
            "--candidates",
            "16384",
            "--top-k",
            "4",
            "--backend",
            "cpu",
            "--quiet",
            "--json",
            json.to_str().expect("path"),
            "--out",
            out.to_str().expect("path"),
        ]);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for needle in [
            "theta (deg)",
            "Log. Error",
            "20 (All)",
            "60 (All)",
            "basin",
            "stop",
        ] {
            assert!(stdout.contains(needle), "missing {needle}:\n{stdout}");
        }
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).expect("report")).expect("json");
        for key in ["rrfit_version", "data_file", "scene", "fits"] {
            assert!(v.get(key).is_some(), "report lacks {key}");
        }
        for key in [
            "material",
            "wavelength_um",
            "channels",
            "convention",
            "truncate_backscatter",
        ] {
            assert!(v["scene"].get(key).is_some(), "scene lacks {key}");
        }
        let fits = v["fits"].as_array().expect("fits");
        assert_eq!(fits.len(), 3);
        for f in fits {
            for key in [
                "label",
                "theta_i_deg",
                "n_points",
                "params",
                "log_error",
                "at_bounds",
                "stderr",
                "correlations",
                "basin_count",
                "candidates",
                "top_k",
                "stop_reason",
                "time_s",
                "trace",
            ] {
                assert!(f.get(key).is_some(), "fit lacks {key}");
            }
            for p in rrfit::model::PARAM_NAMES {
                assert!(f["params"][p].is_f64(), "params lacks {p}");
            }
        }
        assert_eq!(fits[2]["label"], "all");
        check_report_values(&v, data, ch);
        let names: Vec<String> = std::fs::read_dir(&out)
            .expect("out dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.contains(&"report.json".to_string()), "{names:?}");
        assert!(names.contains(&"report.md".to_string()), "{names:?}");
        assert!(
            names.iter().filter(|n| n.ends_with(".png")).count() >= 3,
            "{names:?}"
        );
        assert!(!names.iter().any(|n| n.ends_with(".tmp")), "{names:?}");
        reports.push(json);
    }
    let o = rrfit(&[
        "cross",
        reports[0].to_str().expect("path"),
        reports[1].to_str().expect("path"),
        data,
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for col in [
        "ss-ss", "ss-pp", "ss-unp", "pp-pp", "pp-ss", "pp-unp", "20 (All)", "60",
    ] {
        assert!(stdout.contains(col), "cross table lacks {col}:\n{stdout}");
    }
}

#[test]
fn fit_rejects_bad_options_with_exit_code_2() {
    // The library's own messages for the bad --fix and --bounds.
    let space = ParamSpace::default();
    let fix = space
        .clone()
        .with_fixed("n=200")
        .expect_err("n = 200")
        .to_string();
    let bounds = space.with_bounds("q=3:2").expect_err("3 > 2").to_string();
    for (args, why) in [
        (
            vec!["fit", "--candidates", "0"],
            "--candidates 0 must be between 1 and 2^30",
        ),
        (vec!["fit", "--top-k", "0"], "--top-k must be at least 1"),
        (vec!["fit", "--fix", "n=200"], fix.as_str()),
        (vec!["fit", "--bounds", "q=3:2"], bounds.as_str()),
        (
            vec!["fit", "examples/data/nist_ptfe_inplane.csv"],
            "the file holds 4 wavelengths (0.351, 0.532, 0.633, 1.064 um): choose one with --wavelength",
        ),
        (
            vec!["fit", "--channels", "ss,pp", "--polarization", "ss"],
            "--channels (a joint fit) and --polarization exclude each other",
        ),
    ] {
        let o = rrfit(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        // One error, and the one for this option.
        assert_eq!(
            stderr.matches("rrfit: error:").count(),
            1,
            "{args:?}: {stderr}"
        );
        assert!(stderr.contains(why), "{args:?}: want '{why}' in: {stderr}");
    }
}

/// STD 00696 MWIR (thesis Table 46) in ss at 60 degrees, 2 % noise as bench/compare_scipy.py
/// makes it: a valley running to n = 1 (delta 0.0151) holds the best probes, while the optimum
/// (0.0141) lies at other s and q. Before two of the continuations were chosen for distance
/// in parameter space (`DIVERSE_STARTS` = 0), seed 2 ended in the valley, on the CPU backend as
/// on the GPU. Every seed must reach at least the truth's own delta (0.0147: the optimum fits
/// the noise a little, so it lies below; the valley does not).
#[test]
fn a_valley_towards_a_bound_does_not_take_every_continuation() {
    let truth = Params {
        rho_d: 0.108,
        rho_s: 32.243,
        s: 0.421,
        q: 3.302,
        n: 1.679,
        kappa: 0.0,
    };
    let spec = SynthSpec {
        material: "synthetic".into(),
        wavelength_um: 1.0,
        params: truth,
        model: ModelSpec::default(),
        theta_i_deg: vec![0.0, 20.0, 40.0, 60.0, 80.0],
        theta_s_deg: (0..=170).map(|k| -85.0 + k as f64).collect(),
        channels: vec![Channel::Ss, Channel::Pp],
        noise: 0.02,
        floor: 1e-6,
        seed: 1,
    };
    let rows = generate(&spec).expect("synthetic rows");
    let ds = parse_bytes(to_csv(&spec, &rows).as_bytes(), "std00696.csv").expect("parses");
    let scene = ds
        .select(&SceneSelector {
            channels: vec![Channel::Ss],
            ..Default::default()
        })
        .expect("the ss scene")
        .at_incidence(60.0);
    let points = scene.eval_points();
    let truth_delta = rrfit::model::log_error(ModelSpec::default(), &truth, &points);
    for seed in 1..=10 {
        let sf = fit_cpu(
            &scene,
            FitMode::PerAngle,
            &FitOptions {
                seed,
                ..FitOptions::default()
            },
            &mut |_| {},
        )
        .expect("fit");
        let d = sf.fits[0].log_error;
        println!("seed {seed}: delta {d} (truth {truth_delta})");
        assert!(
            d <= truth_delta,
            "seed {seed}: delta {d}, the truth's {truth_delta}"
        );
    }
}

/// A fit over the whole box is never worse than one restricted to a face of it (beyond the
/// pass factor of bench/compare_scipy.py).
const SUBSET_FACTOR: f64 = 1.001;

#[test]
fn the_full_fit_is_never_worse_than_the_specular_only_fit() {
    // NIST PTFE at normal incidence, ss, 18 points: the optimum has rho_d ~ 2e-4 (the Fresnel
    // factor's rise with angle makes the lobe); fits that start diffuse-dominated used to stop
    // 1-1.4 % above the fit with rho_d fixed at 0 on several seeds.
    let ds = rrfit::data::load_file(&common::data_path("nist_ptfe_inplane.csv")).expect("loads");
    let scene = ds
        .select(&SceneSelector {
            wavelength_um: Some(0.633),
            channels: vec![Channel::Ss],
            ..Default::default()
        })
        .expect("the ss scene")
        .at_incidence(0.001);
    let face = ParamSpace::default()
        .with_fixed("rho_d=0")
        .expect("rho_d=0");
    // 18 points: fewer than fit_scene's 4 per free parameter, so the optimizer is called
    // directly (the same call fit_scene made for such a group).
    let fit = |space: &ParamSpace, seed: u64| {
        rrfit::fit::fit_points(
            &Backend::Cpu,
            "0.001",
            vec![0.001],
            ModelSpec::default(),
            scene.eval_points(),
            space,
            &FitOptions {
                seed,
                ..FitOptions::default()
            },
        )
        .expect("fit")
        .log_error
    };
    for seed in 1..=10 {
        let (full, specular) = (fit(&ParamSpace::default(), seed), fit(&face, seed));
        println!("seed {seed}: full {full}, rho_d = 0: {specular}");
        assert!(
            full <= SUBSET_FACTOR * specular,
            "seed {seed}: the full fit's delta {full} is above the rho_d = 0 fit's {specular}"
        );
    }
}

/// The 'all' fit of the synthetic pp scene with `strategy` changed by `set`.
fn fit_synthetic_all(set: impl Fn(&mut rrfit::fit::Strategy)) -> (FitResult, Vec<EvalPoint>) {
    let ds = synthetic(vec![Channel::Pp], Convention::Thesis, 0.05);
    let scene = ds.select(&SceneSelector::default()).expect("one scene");
    let mut opts = FitOptions::default();
    set(&mut opts.strategy);
    let sf = fit_cpu(&scene, FitMode::All, &opts, &mut |_| {}).expect("fit");
    (
        sf.all_fit().expect("'all' fit").clone(),
        scene.eval_points(),
    )
}

/// The reported delta of `fit` is that of all the `points`, and within `SUBSET_FACTOR` of
/// `reference`'s.
fn assert_as_good_on_all_points(fit: &FitResult, points: &[EvalPoint], reference: &FitResult) {
    let recomputed = rrfit::model::log_error(ModelSpec::default(), &fit.params, points);
    assert!(
        (fit.log_error - recomputed).abs() <= 1e-12 * recomputed,
        "reported {} but all the points give {recomputed}",
        fit.log_error
    );
    assert!(
        fit.log_error <= SUBSET_FACTOR * reference.log_error,
        "{} against {}",
        fit.log_error,
        reference.log_error
    );
}

/// A large scene's continuations run on its coarse subset (`Strategy::large_scene_points`):
/// the answer is as good as with continuations on all the points, and its delta is that of
/// all the points.
#[test]
fn a_large_scene_continued_on_its_subset_reaches_the_same_delta() {
    let (full, points) = fit_synthetic_all(|s| s.large_scene_points = usize::MAX);
    let n = points.len();
    let (on_subset, _) = fit_synthetic_all(|s| s.large_scene_points = n - 1);
    assert_as_good_on_all_points(&on_subset, &points, &full);
}

/// Two polishes that reach the optimum of the same points agree to this fraction of a
/// standard error.
const POLISH_AGREEMENT: f64 = 0.05;

/// A large scene's polish runs first on an even thinning of the points
/// (`Strategy::polish_subset_points`), then on all of them: as good an answer as the polish on
/// all the points, with the delta of all the points.
#[test]
fn a_large_scene_polished_on_a_thinning_reaches_the_same_delta() {
    let (full, points) = fit_synthetic_all(|s| s.polish_subset_points = usize::MAX);
    let n = points.len();
    let (thinned, _) = fit_synthetic_all(|s| s.polish_subset_points = n / 4);
    assert_as_good_on_all_points(&thinned, &points, &full);
    // The optimum of all the points, not of the thinning: those differ by about a standard
    // error (the thinning has a quarter of the points), the two polishes' ends by far less.
    let (a, b) = (thinned.params.to_array(), full.params.to_array());
    let mut compared = 0;
    for (i, name) in PARAM_NAMES.iter().enumerate() {
        let Some(se) = full.stderr[*name] else {
            continue;
        };
        compared += 1;
        println!(
            "{name}: {:.3e} standard errors apart",
            (a[i] - b[i]).abs() / se
        );
        assert!(
            (a[i] - b[i]).abs() <= POLISH_AGREEMENT * se,
            "{name}: {} against {} (standard error {se})",
            a[i],
            b[i]
        );
    }
    assert!(
        compared >= 4,
        "only {compared} parameters have standard errors"
    );
}
