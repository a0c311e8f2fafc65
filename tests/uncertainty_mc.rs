//! Monte Carlo check of the reported standard errors (issue 18, item 5): over many noise seeds
//! of one synthetic scene, the spread of the fitted values must match the standard error the
//! fit reports for them. The fit minimizes delta, a mean absolute deviation, so its errors are
//! those of a least-absolute-deviation estimate: under Gaussian noise sqrt(pi / 2) = 1.25 times
//! those that least squares' s^2 (J^T J)^-1 gives, which this test tells apart.

use rrfit::fit::{FitOptions, FitResult, fit_points};
use rrfit::model::{Channel, ModelSpec, PARAM_NAMES, ParamSpace, Params, log_error};
use rrfit::search::Backend;
use rrfit::synth::{SynthSpec, eval_points, generate};

/// Noise seeds. The spread is a sample standard deviation over SEEDS fits, itself uncertain by
/// about 1 / sqrt(2 (SEEDS - 1)) relative: 0.13 at 30 seeds and 0.09 at 60, where RATIO_RANGE
/// would be a 1.2- to 1.7-sigma band; at 100 it is 0.07 and the band 2.1 sigma (and least
/// squares' 1.25 lies 3.5 sigma above 1).
const SEEDS: u64 = 100;
/// The spread over the median reported standard error must lie in this range for every
/// well-determined parameter (least squares' errors give 1.25 under this noise).
const RATIO_RANGE: (f64, f64) = (0.85, 1.15);
/// A parameter counts as well determined when its median standard error is below this
/// fraction of its true value (there the linearization behind any standard error holds: ln f
/// is smooth on the scale of the parameter itself, the solver's log coordinates) and no fit
/// puts it at a bound (a bound truncates its distribution).
const WELL_DETERMINED_REL_SE: f64 = 0.1;
/// Log-normal noise of the scene (the issue's `--noise 0.05`).
const NOISE: f64 = 0.05;

/// The scene: `rrfit synth --params rho_d=0.05,rho_s=2,s=0.15,q=2.5,n=1.6,kappa=0.05
/// --theta-i 20,40,60 --theta-s=-80:85:1 --noise 0.05`, channel pp.
fn truth() -> Params {
    Params {
        rho_d: 0.05,
        rho_s: 2.0,
        s: 0.15,
        q: 2.5,
        n: 1.6,
        kappa: 0.05,
    }
}

fn scene(seed: u64) -> SynthSpec {
    SynthSpec {
        material: "synthetic".into(),
        wavelength_um: 1.0,
        params: truth(),
        model: ModelSpec::default(),
        theta_i_deg: vec![20.0, 40.0, 60.0],
        theta_s_deg: (-80..=85).map(f64::from).collect(),
        channels: vec![Channel::Pp],
        noise: NOISE,
        floor: 1e-6,
        seed,
    }
}

/// The 'all' fit of one seed on the CPU backend, and delta at the truth on its points.
fn fit(seed: u64) -> (FitResult, f64) {
    let spec = scene(seed);
    let points = eval_points(&generate(&spec).expect("synthetic rows"));
    let at_truth = log_error(spec.model, &truth(), &points);
    // A small search still reaches the optimum here: every fit is checked against the truth.
    let opts = FitOptions {
        candidates: 256,
        top_k: 8,
        ..FitOptions::default()
    };
    let f = fit_points(
        &Backend::Cpu,
        "all",
        spec.theta_i_deg.clone(),
        spec.model,
        points,
        &ParamSpace::default(),
        &opts,
    )
    .expect("the fit runs");
    (f, at_truth)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn std_dev(v: &[f64]) -> f64 {
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

#[test]
fn standard_errors_match_the_spread_over_noise_seeds() {
    let fits: Vec<(FitResult, f64)> = (1..=SEEDS).map(fit).collect();
    for (seed, (f, at_truth)) in (1..).zip(&fits) {
        // The estimator is the global minimum of delta: a fit above the truth's delta missed it
        // and would widen the spread for a reason that is no standard error's business.
        assert!(
            f.log_error <= *at_truth,
            "seed {seed}: delta {} above the truth's {at_truth}: the fit missed the optimum",
            f.log_error
        );
    }
    let truth = truth().to_array();
    let mut checked = Vec::new();
    for (i, name) in PARAM_NAMES.iter().enumerate() {
        let values: Vec<f64> = fits.iter().map(|(f, _)| f.params.to_array()[i]).collect();
        let se: Vec<f64> = fits.iter().filter_map(|(f, _)| f.stderr[*name]).collect();
        let at_bound = fits.iter().any(|(f, _)| {
            f.at_bounds
                .iter()
                .any(|b| b.starts_with(&format!("{name}=")))
        });
        if se.len() < fits.len() || at_bound {
            eprintln!("{name}: not estimated in every fit, or at a bound in one: not checked");
            continue;
        }
        let (spread, se_med) = (std_dev(&values), median(se));
        let ratio = spread / se_med;
        let well = se_med < WELL_DETERMINED_REL_SE * truth[i].abs();
        eprintln!(
            "{name}: spread {spread:.3e}, median stderr {se_med:.3e} ({:.1} % of the truth), ratio {ratio:.3}{}",
            100.0 * se_med / truth[i].abs(),
            if well { "" } else { " (not well determined)" }
        );
        if well {
            checked.push((*name, ratio));
        }
    }
    assert!(
        checked.len() >= 4,
        "only {checked:?} are well determined: the scene no longer tests the standard errors"
    );
    for (name, ratio) in checked {
        assert!(
            (RATIO_RANGE.0..=RATIO_RANGE.1).contains(&ratio),
            "{name}: spread / median stderr = {ratio:.3}, outside {RATIO_RANGE:?}"
        );
    }
}
