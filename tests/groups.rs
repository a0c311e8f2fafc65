//! Incidence groups (tolerance groups, WIDTH and EDGES bins, labels, the many-incidences rule,
//! the never-tiny-fits rule), cross-polarized fits out of plane (recovery of known parameters
//! in ss, sp, ps and pp, the in-plane sp error), and `--weights groups`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rrfit::data::{
    Dataset, GroupRule, IncidenceRange, SceneSelector, ThetaBins, groups::RangeKind, parse_bytes,
};
use rrfit::fit::{
    FitError, FitMode, FitOptions, MIN_POINTS_PER_FREE_PARAM, SceneFits, Weights, fit_scene,
    group_weights, planned_fits,
};
use rrfit::model::{
    Channel, Geometry, ModelKind, ModelSpec, ParamSpace, Params, PointTerms, ln_f, log_error,
};
use rrfit::report::json::report_json;
use rrfit::report::tables::parameter_table;
use rrfit::search::Backend;

const HEADER: &str = "material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf";

/// One row: (channel, theta_i, theta_s, phi_s, brdf).
type RowSpec = (Channel, f64, f64, f64, f64);

fn dataset(rows: &[RowSpec]) -> Dataset {
    let mut csv = format!("{HEADER}\n");
    for (c, ti, ts, ps, x) in rows {
        csv.push_str(&format!("m,0.5,{},{ti},{ts},{ps},{x}\n", c.name()));
    }
    parse_bytes(csv.as_bytes(), "groups.csv").expect("test data parses")
}

/// The model's BRDF at one geometry (thesis convention).
fn model(p: &Params, c: Channel, ti: f64, ts: f64, ps: f64) -> f64 {
    ln_f(
        ModelSpec::default(),
        p,
        c,
        &PointTerms::new(Geometry::from_degrees(ti, ts, ps)),
    )
    .exp()
}

fn truth() -> Params {
    Params {
        rho_d: 0.05,
        rho_s: 2.0,
        s: 0.2,
        q: 2.5,
        n: 1.5,
        kappa: 0.05,
    }
}

/// Rows of one channel at these incident angles, in-plane theta_s from -80 to 80 by `step`.
fn in_plane(p: &Params, c: Channel, theta_i: &[f64], step: f64) -> Vec<RowSpec> {
    let mut out = Vec::new();
    for &ti in theta_i {
        let n = (160.0 / step).round() as usize;
        for k in 0..=n {
            let ts = -80.0 + k as f64 * step;
            out.push((c, ti, ts, 0.0, model(p, c, ti, ts, 0.0)));
        }
    }
    out
}

fn select(ds: &Dataset, grouping: GroupRule) -> rrfit::data::Scene {
    ds.select(&SceneSelector {
        grouping,
        ..Default::default()
    })
    .expect("the scene selects")
}

fn labels(scene: &rrfit::data::Scene) -> Vec<String> {
    scene.groups().into_iter().map(|g| g.label).collect()
}

#[test]
fn angles_within_the_tolerance_form_one_group_labelled_by_its_range() {
    let p = truth();
    let mut rows = Vec::new();
    for ti in [30.0, 30.004, 30.02, 45.0] {
        rows.extend(in_plane(&p, Channel::Pp, &[ti], 20.0));
    }
    let scene = select(&dataset(&rows), GroupRule::Discrete);
    // 30 and 30.004 agree within GROUP_TOL_DEG (0.01); 30.02 does not.
    assert_eq!(labels(&scene), ["30-30.004", "30.02", "45"]);
    let g = &scene.groups()[0];
    assert_eq!(g.theta_i_deg, vec![30.0, 30.004]);
    assert_eq!(g.points.len(), 2 * 9);
    assert_eq!(g.range.kind, RangeKind::Angles);
    // Discrete files keep their angle labels and scene label.
    assert!(scene.label().ends_with("theta_i 30,30.004,30.02,45"));
    assert!(scene.grouping_note.is_none());
    // An angle selects the group holding it; one in no group is an error naming the angles.
    let sel = |t: Vec<f64>| {
        dataset(&rows).select(&SceneSelector {
            theta_i_deg: Some(t),
            ..Default::default()
        })
    };
    assert_eq!(sel(vec![30.002]).expect("in the group").points.len(), 18);
    let e = sel(vec![31.0]).expect_err("no group holds 31").to_string();
    assert!(
        e.contains("theta_i = 31 deg") && e.contains("30, 30.004, 30.02, 45"),
        "{e}"
    );
}

#[test]
fn width_and_edge_bins_group_scattered_incidences() {
    let p = truth();
    let rows: Vec<RowSpec> = [3.0, 9.5, 10.0, 12.0, 19.9, 33.0, 89.0]
        .iter()
        .flat_map(|&ti| in_plane(&p, Channel::Ss, &[ti], 40.0))
        .collect();
    let ds = dataset(&rows);
    let width = ThetaBins::parse("10").expect("a width");
    assert_eq!(
        width.edges(),
        [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0]
    );
    let scene = select(&ds, GroupRule::Bins(width));
    // [lo, hi): 10 belongs to 10-20; empty bins are not groups.
    assert_eq!(labels(&scene), ["0-10", "10-20", "30-40", "80-90"]);
    let counts: Vec<usize> = scene.groups().iter().map(|g| g.points.len()).collect();
    assert_eq!(counts, [10, 15, 5, 5]);
    assert_eq!(scene.groups()[1].theta_i_deg, vec![10.0, 12.0, 19.9]);
    assert_eq!(scene.groups()[1].angle_deg(), 15.0);
    assert!(scene.label().ends_with("theta_i 0-10,10-20,30-40,80-90"));

    // Edges: the last bin is closed; angles outside every bin are noted.
    let edges = ThetaBins::parse("0,15,30,33").expect("edges");
    let scene = select(&ds, GroupRule::Bins(edges));
    assert_eq!(labels(&scene), ["0-15", "15-30", "30-33"]);
    assert_eq!(
        scene.groups()[2].points.len(),
        5,
        "33 is in the closed last bin"
    );
    let note = scene.grouping_note.expect("89 lies outside the bins");
    assert!(
        note.contains("1 incident angles lie outside the bins"),
        "{note}"
    );
    // --theta-i selects the bin holding an angle.
    let one = ds
        .select(&SceneSelector {
            theta_i_deg: Some(vec![11.0]),
            grouping: GroupRule::Bins(ThetaBins::parse("10").unwrap()),
            ..Default::default()
        })
        .expect("the 10-20 bin");
    assert_eq!(one.theta_i_deg, vec![10.0, 12.0, 19.9]);

    let bad = [
        ("0", "width in (0, 90]"),
        ("30,10", "not strictly ascending"),
        ("0,100", "outside [0, 90]"),
        ("ten", "not a number"),
    ];
    for (text, why) in bad {
        let e = ThetaBins::parse(text).expect_err(text).to_string();
        assert!(
            e.contains(why) && e.contains("--theta-i-bins"),
            "{text}: {e}"
        );
    }
}

#[test]
fn many_distinct_incidences_are_binned_automatically_with_a_note() {
    let p = truth();
    // 200 distinct incident angles, two rows each.
    let rows: Vec<RowSpec> = (0..200)
        .flat_map(|k| {
            let ti = (4 * k) as f64 / 10.0;
            [10.0, 30.0].map(|ts| {
                (
                    Channel::Pp,
                    ti,
                    ts,
                    60.0,
                    model(&p, Channel::Pp, ti, ts, 60.0),
                )
            })
        })
        .collect();
    let scene = select(&dataset(&rows), GroupRule::Discrete);
    assert_eq!(scene.theta_i_deg.len(), 200);
    assert_eq!(
        scene.grouping,
        GroupRule::Bins(ThetaBins::width(10.0).unwrap())
    );
    let note = scene.grouping_note.clone().expect("a note");
    assert!(note.contains("200 distinct incident angles") && note.contains("10-degree bins"));
    assert_eq!(labels(&scene).len(), 8, "0-10 .. 70-80");
    assert!(scene.groups().iter().all(|g| g.points.len() == 50));
    // A subset keeps the resolved bins.
    let g = &scene.groups()[3];
    assert_eq!(labels(&scene.group_scene(g)), ["30-40"]);
}

fn quick() -> FitOptions {
    FitOptions {
        candidates: 1 << 10,
        top_k: 4,
        ..Default::default()
    }
}

#[test]
fn groups_with_too_few_points_are_skipped_and_listed_with_the_reason() {
    let p = truth();
    let mut rows = in_plane(&p, Channel::Pp, &[20.0], 4.0); // 41 points
    rows.extend(in_plane(&p, Channel::Pp, &[60.0], 20.0)); // 9 points
    let scene = select(&dataset(&rows), GroupRule::Discrete);
    let space = ParamSpace::default();
    assert_eq!(MIN_POINTS_PER_FREE_PARAM * 6, 24);
    assert_eq!(planned_fits(&scene, &space, FitMode::Both), 2);
    let sf = fit_scene(
        &Backend::Cpu,
        &scene,
        ModelSpec::default(),
        &space,
        FitMode::Both,
        &quick(),
        &mut |f| assert!(f.n_points >= 24, "a fit of {} points ran", f.n_points),
    )
    .expect("fits");
    let fitted: Vec<&str> = sf.fits.iter().map(|f| f.label.as_str()).collect();
    assert_eq!(fitted, ["20", "all"]);
    assert_eq!(sf.skipped.len(), 1);
    let s = &sf.skipped[0];
    assert_eq!((s.label.as_str(), s.n_points, s.min_points), ("60", 9, 24));
    assert!(
        s.reason.contains("fewer than 4 per free parameter"),
        "{}",
        s.reason
    );
    // The 'all' fit's per-group errors still cover the skipped group.
    let all = &sf.fits[1];
    assert_eq!(all.log_error_by_angle.len(), 2);
    // Listed in the table's notes and in the JSON report.
    let table = parameter_table(&sf).terminal();
    assert!(
        table.contains(
            "not fitted (too few points: fewer than 4 per free parameter, 24 here): 60 (9 points)"
        ),
        "{table}"
    );
    let json = report_json("groups.csv", ModelSpec::default(), &scene.grouping, &sf);
    assert_eq!(json["skipped"][0]["label"], "60");
    assert_eq!(json["skipped"][0]["min_points"], 24);
    // Fixing parameters lowers the minimum: 5 free parameters need 20 points.
    let fixed = ParamSpace::default().with_fixed("kappa=0.05").unwrap();
    assert_eq!(planned_fits(&scene, &fixed, FitMode::PerAngle), 1);
    // A scene too small for any fit runs none.
    let tiny = select(&dataset(&rows[41..]), GroupRule::Discrete);
    let sf = fit_scene(
        &Backend::Cpu,
        &tiny,
        ModelSpec::default(),
        &space,
        FitMode::Both,
        &quick(),
        &mut |_| panic!("no fit may run"),
    )
    .expect("nothing to fit is no error");
    assert!(sf.fits.is_empty());
    assert_eq!(sf.skipped.len(), 2);
}

/// Rows of one channel over a hemisphere grid: theta_s 5..75 by 10, phi_s 0..330 by 30, at a
/// few incident angles (in-plane directions included), with log-normal noise of this sd.
fn hemisphere(p: &Params, c: Channel, noise: f64, seed: u64) -> Vec<RowSpec> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for ti in [15.0, 35.0, 55.0] {
        for k in 0..8 {
            let ts = 5.0 + 10.0 * k as f64;
            for j in 0..12 {
                let ps = 30.0 * j as f64;
                let e: f64 = StandardNormal.sample(&mut rng);
                out.push((c, ti, ts, ps, model(p, c, ti, ts, ps) * (noise * e).exp()));
            }
        }
    }
    out
}

/// Noise-free fits reach delta below this.
const NOISE_FREE_DELTA: f64 = 1e-6;
/// ... and every parameter within this relative error of the truth.
const NOISE_FREE_PARAM_REL: f64 = 1e-6;
/// With 2 % noise the fit is at least as good as the truth, to this factor.
const NOISY_DELTA_FACTOR: f64 = 1.0 + 1e-6;
/// ... its lobe shape (s, q) and rho_d within this relative error (n, kappa and rho_s trade
/// off against each other: the Fresnel level of Q is nearly one number at these angles) ...
const NOISY_PARAM_REL: f64 = 0.05;
/// ... and its model within this mean |ln f_fit - ln f_true| of the truth's over the points
/// (a quarter of the noise's standard deviation).
const NOISY_MODEL_ERROR: f64 = 0.005;

fn all_fit(rows: &[RowSpec]) -> (rrfit::data::Scene, SceneFits) {
    let scene = select(&dataset(rows), GroupRule::Discrete);
    let sf = fit_scene(
        &Backend::Cpu,
        &scene,
        ModelSpec::default(),
        &ParamSpace::default(),
        FitMode::All,
        &FitOptions::default(),
        &mut |_| {},
    )
    .expect("the 'all' fit runs");
    (scene, sf)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn out_of_plane_fits_recover_the_parameters_in_every_polarized_channel() {
    let t = truth();
    for c in [Channel::Ss, Channel::Sp, Channel::Ps, Channel::Pp] {
        let (scene, sf) = all_fit(&hemisphere(&t, c, 0.0, 1));
        assert!(scene.has_out_of_plane());
        let f = &sf.fits[0];
        println!("{c} noise-free: delta {:e}, {:?}", f.log_error, f.params);
        assert!(f.log_error < NOISE_FREE_DELTA, "{c}: delta {}", f.log_error);
        for (name, got, want) in [
            ("rho_d", f.params.rho_d, t.rho_d),
            ("rho_s", f.params.rho_s, t.rho_s),
            ("s", f.params.s, t.s),
            ("q", f.params.q, t.q),
            ("n", f.params.n, t.n),
            ("kappa", f.params.kappa, t.kappa),
        ] {
            assert!(
                rel(got, want) < NOISE_FREE_PARAM_REL,
                "{c} {name}: {got} against {want}"
            );
        }

        let rows = hemisphere(&t, c, 0.02, 7);
        let (scene, sf) = all_fit(&rows);
        let f = &sf.fits[0];
        let at_truth = log_error(ModelSpec::default(), &t, &scene.eval_points());
        println!(
            "{c} 2 % noise: delta {} (truth {at_truth}), {:?}",
            f.log_error, f.params
        );
        assert!(f.log_error <= NOISY_DELTA_FACTOR * at_truth, "{c}");
        for (name, got, want) in [
            ("rho_d", f.params.rho_d, t.rho_d),
            ("s", f.params.s, t.s),
            ("q", f.params.q, t.q),
        ] {
            assert!(
                rel(got, want) < NOISY_PARAM_REL,
                "{c} {name} with noise: {got} against {want}"
            );
        }
        let truth_model: Vec<rrfit::model::EvalPoint> = scene
            .eval_points()
            .into_iter()
            .map(|mut p| {
                p.ln_x = ln_f(ModelSpec::default(), &t, p.channel, &p.terms);
                p
            })
            .collect();
        let model_error = log_error(ModelSpec::default(), &f.params, &truth_model);
        println!("{c}: model error {model_error}");
        assert!(
            model_error < NOISY_MODEL_ERROR,
            "{c}: model error {model_error}"
        );
    }
}

#[test]
fn in_plane_cross_polarized_data_is_an_error_that_says_why() {
    let ds = rrfit::data::load_file(std::path::Path::new(
        "examples/data/glossy_paint_rr_abc.csv",
    ))
    .expect("the bundled example");
    let scene = ds
        .select(&SceneSelector {
            channels: vec![Channel::Sp],
            ..Default::default()
        })
        .expect("in-plane sp rows");
    assert!(!scene.has_out_of_plane());
    let e = fit_scene(
        &Backend::Cpu,
        &scene,
        ModelSpec::default(),
        &ParamSpace::default(),
        FitMode::All,
        &quick(),
        &mut |_| {},
    )
    .expect_err("in-plane sp");
    assert!(matches!(
        e,
        FitError::CrossInPlane {
            channel: Channel::Sp,
            model: ModelKind::Rr,
        }
    ));
    let msg = e.to_string();
    assert!(
        msg.contains("Q_sp = Q_ps = 0") && msg.contains("out-of-plane rows"),
        "{msg}"
    );
}

#[test]
fn group_weights_give_every_group_the_same_total_weight() {
    let p = truth();
    let mut rows = in_plane(&p, Channel::Pp, &[20.0], 1.0); // 161 points
    rows.extend(in_plane(&p, Channel::Pp, &[50.0], 10.0)); // 17 points
    rows.extend(in_plane(&p, Channel::Ss, &[50.0], 10.0)); // 17 points
    let ds = dataset(&rows);
    let scene = ds
        .select(&SceneSelector {
            channels: vec![Channel::Pp, Channel::Ss],
            ..Default::default()
        })
        .unwrap();
    let w = group_weights(&scene).expect("three cells");
    let n = w.len() as f64;
    let sum = |lo: usize, hi: usize| w[lo..hi].iter().sum::<f64>();
    for (lo, hi) in [(0, 161), (161, 178), (178, 195)] {
        assert!((sum(lo, hi) - n / 3.0).abs() < 1e-9, "cell {lo}..{hi}");
    }
    // One cell: no weights.
    let one = ds
        .select(&SceneSelector {
            channels: vec![Channel::Pp],
            theta_i_deg: Some(vec![20.0]),
            ..Default::default()
        })
        .unwrap();
    assert!(group_weights(&one).is_none());
}

#[test]
fn groups_weights_move_the_all_fit_towards_the_coarse_group() {
    // A finely sampled group (161 points) and a coarse one (17) of different surfaces: the
    // 'all' compromise follows the fine group unless every group weighs the same.
    let fine = truth();
    let coarse = Params {
        rho_s: 6.0,
        s: 0.35,
        ..truth()
    };
    let mut rows = in_plane(&fine, Channel::Pp, &[20.0], 1.0);
    rows.extend(in_plane(&coarse, Channel::Pp, &[50.0], 10.0));
    let scene = select(&dataset(&rows), GroupRule::Discrete);
    let fit = |weights: Weights| {
        fit_scene(
            &Backend::Cpu,
            &scene,
            ModelSpec::default(),
            &ParamSpace::default(),
            FitMode::All,
            &FitOptions {
                weights,
                ..FitOptions::default()
            },
            &mut |_| {},
        )
        .expect("fits")
    };
    let by_points = fit(Weights::Points);
    let by_groups = fit(Weights::Groups);
    // The default is today's fit, bit for bit.
    let default = fit(FitOptions::default().weights);
    assert_eq!(by_points.fits[0].params, default.fits[0].params);
    assert_eq!(by_points.fits[0].weighted_log_error, None);
    let (p, g) = (&by_points.fits[0], &by_groups.fits[0]);
    // log_error_by_angle: (20, fine group), (50, coarse group).
    let coarse_delta = |f: &rrfit::fit::FitResult| f.log_error_by_angle[1].1;
    let fine_delta = |f: &rrfit::fit::FitResult| f.log_error_by_angle[0].1;
    println!(
        "points: fine {} coarse {}; groups: fine {} coarse {}",
        fine_delta(p),
        coarse_delta(p),
        fine_delta(g),
        coarse_delta(g)
    );
    assert!(coarse_delta(g) < 0.8 * coarse_delta(p));
    assert!(fine_delta(g) > fine_delta(p));
    // delta as defined (mean over points) and the weighted one: the mean of the group means.
    let w = g.weighted_log_error.expect("weighted");
    assert!((w - 0.5 * (fine_delta(g) + coarse_delta(g))).abs() < 1e-9 * w);
    let all_points = log_error(ModelSpec::default(), &g.params, &scene.eval_points());
    assert_eq!(g.log_error, all_points);
    // Weighted fits minimize the weighted delta: not above the unweighted fit's.
    assert!(w <= 0.5 * (fine_delta(p) + coarse_delta(p)));
    let table = parameter_table(&by_groups).terminal();
    assert!(table.contains("Weighted"), "{table}");
    assert!(!parameter_table(&by_points).terminal().contains("Weighted"));
}

#[test]
fn incidence_ranges_contain_their_angles() {
    let a = IncidenceRange::angle(30.0);
    assert!(a.contains(30.0) && a.contains(30.0 + 5e-7) && !a.contains(30.01));
    assert_eq!(a.label(), "30");
    let bins = ThetaBins::parse("0,10,20").unwrap();
    assert_eq!(bins.bin_of(10.0), Some(1));
    assert_eq!(bins.bin_of(20.0), Some(1));
    assert_eq!(bins.bin_of(20.5), None);
    assert!(bins.range(0).contains(9.99) && !bins.range(0).contains(10.0));
    assert!(bins.range(1).contains(20.0));
}
