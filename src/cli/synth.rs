//! `rrfit synth`: a synthetic data set from the model.

use std::path::PathBuf;

use clap::Args;

use super::InputError;
use super::args::{parse_angle_list, parse_channels};
use crate::io::write_atomic;
use crate::model::brdf::ModelKind;
use crate::model::{Convention, ModelSpec, ParamSpace, Params};
use crate::synth::{IncidenceRange, SynthGeometry, SynthSpec, generate_with, to_csv};

/// Default signed scatter angles of the in-plane grid.
const DEFAULT_THETA_S: &str = "-85:85:1";
/// Finest hemisphere step (degrees): 0.5 gives about 10^5 directions per incident angle.
const MIN_STEP_DEG: f64 = 0.5;
/// At most this many random directions.
const MAX_RANDOM: usize = 1_000_000;

#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Parameters: rho_d=..,rho_s=..,s=..,q=..,n=..,kappa=..
    #[arg(long)]
    pub params: Params,
    /// Incident angles in degrees: 20,60,75 or start:stop:step
    #[arg(long = "theta-i", default_value = "20,40,60,80")]
    pub theta_i: String,
    /// Signed scatter angles in degrees of the in-plane grid: start:stop:step (stop included)
    /// or a list [default: -85:85:1]
    #[arg(long = "theta-s", allow_hyphen_values = true)]
    pub theta_s: Option<String>,
    /// Scattering directions: inplane (the --theta-s grid), hemisphere:STEP (rings every STEP
    /// degrees of theta_s, azimuths about STEP degrees apart) or random:N (N seeded directions,
    /// each with its own theta_i)
    #[arg(
        long,
        default_value = "inplane",
        value_name = "inplane|hemisphere:STEP|random:N"
    )]
    pub geometry: String,
    /// random:N only: theta_i uniform in LO:HI degrees [default: the span of --theta-i]
    #[arg(long = "theta-i-range", value_name = "LO:HI")]
    pub theta_i_range: Option<String>,
    /// Channels to write: ss,sp,ps,pp,unpolarized
    #[arg(long, default_value = "ss,pp,unpolarized")]
    pub channels: String,
    /// Standard deviation of the log-normal noise on ln x (0.02 = 2 %)
    #[arg(long, default_value_t = 0.02)]
    pub noise: f64,
    /// Noise floor: values below it are written as the floor (0 for none)
    #[arg(long, default_value_t = 1e-6)]
    pub floor: f64,
    /// Seed of the noise
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Material label written in the file
    #[arg(long, default_value = "synthetic")]
    pub material: String,
    /// Wavelength written in the file, micrometres
    #[arg(long, default_value_t = 1.0)]
    pub wavelength: f64,
    /// Channel scale convention: thesis or mueller
    #[arg(long, default_value = "thesis")]
    pub convention: Convention,
    /// Model: rr, classic or priest-germer
    #[arg(long, default_value = "rr")]
    pub model: ModelKind,
    /// Output CSV (written atomically)
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(a: SynthArgs) -> anyhow::Result<()> {
    super::check_outputs(&[Some(&a.out)], &[])?;
    let space = ParamSpace::default();
    for (i, v) in a.params.to_array().into_iter().enumerate() {
        space.check(i, v)?;
    }
    let theta_i_deg = parse_angle_list(&a.theta_i, "--theta-i")?;
    if let Some(t) = theta_i_deg.iter().find(|t| !(0.0..90.0).contains(*t)) {
        return Err(InputError(format!("--theta-i: {t} is outside [0, 90)")).into());
    }
    if theta_i_deg.is_empty() {
        return Err(InputError("--theta-i: no incident angle given".into()).into());
    }
    let geometry = parse_geometry(&a.geometry, a.theta_i_range.as_deref(), &theta_i_deg)?;
    if a.theta_s.is_some() && geometry != SynthGeometry::InPlane {
        return Err(InputError(format!(
            "--theta-s sets the in-plane grid; --geometry {} makes its own directions: leave one out",
            a.geometry
        ))
        .into());
    }
    let theta_s_text = a.theta_s.as_deref().unwrap_or(DEFAULT_THETA_S);
    let theta_s_deg = parse_angle_list(theta_s_text, "--theta-s")?;
    if let Some(t) = theta_s_deg.iter().find(|t| t.abs() >= 90.0) {
        return Err(InputError(format!("--theta-s: |{t}| must be below 90")).into());
    }
    if !(a.noise >= 0.0 && a.noise.is_finite()) {
        return Err(InputError(format!("--noise {} must be >= 0", a.noise)).into());
    }
    if !(a.floor >= 0.0 && a.floor.is_finite()) {
        return Err(InputError(format!("--floor {} must be >= 0", a.floor)).into());
    }
    if !(a.wavelength > 0.0 && a.wavelength.is_finite()) {
        return Err(InputError(format!("--wavelength {} must be > 0", a.wavelength)).into());
    }
    if a.material.trim().is_empty() {
        return Err(InputError("--material must not be empty".into()).into());
    }
    let spec = SynthSpec {
        material: a.material,
        wavelength_um: a.wavelength,
        params: a.params,
        model: ModelSpec {
            kind: a.model,
            convention: a.convention,
        },
        theta_i_deg,
        theta_s_deg,
        channels: parse_channels(&a.channels)?,
        noise: a.noise,
        floor: a.floor,
        seed: a.seed,
    };
    let rows = generate_with(&spec, &geometry).map_err(|e| InputError(e.to_string()))?;
    write_atomic(&a.out, to_csv(&spec, &rows).as_bytes())?;
    eprintln!("wrote {} rows to {}", rows.len(), a.out.display());
    Ok(())
}

/// `--geometry` with `--theta-i-range` (random:N only; default the span of `theta_i_deg`).
fn parse_geometry(
    text: &str,
    range: Option<&str>,
    theta_i_deg: &[f64],
) -> Result<SynthGeometry, InputError> {
    let bad = |why: &str| {
        InputError(format!(
            "--geometry {text}: {why} (expected inplane, hemisphere:STEP or random:N)"
        ))
    };
    let (kind, arg) = match text.trim().split_once(':') {
        Some((k, v)) => (k.trim(), Some(v.trim())),
        None => (text.trim(), None),
    };
    let geometry = match (kind, arg) {
        ("inplane", None) => SynthGeometry::InPlane,
        ("hemisphere", Some(v)) => {
            let step_deg: f64 = v.parse().map_err(|_| bad("STEP is not a number"))?;
            if !(MIN_STEP_DEG..=45.0).contains(&step_deg) {
                return Err(bad(&format!(
                    "STEP must be within [{MIN_STEP_DEG}, 45] degrees"
                )));
            }
            SynthGeometry::Hemisphere { step_deg }
        }
        ("random", Some(v)) => {
            let count: usize = v.parse().map_err(|_| bad("N is not a whole number"))?;
            if !(1..=MAX_RANDOM).contains(&count) {
                return Err(bad(&format!("N must be within 1..={MAX_RANDOM}")));
            }
            let theta_i = match range {
                Some(r) => parse_range(r)?,
                None => span(theta_i_deg),
            };
            SynthGeometry::Random { count, theta_i }
        }
        _ => return Err(bad("unknown geometry")),
    };
    if range.is_some() && !matches!(geometry, SynthGeometry::Random { .. }) {
        return Err(InputError(
            "--theta-i-range scatters the incidence of --geometry random:N only".into(),
        ));
    }
    Ok(geometry)
}

/// `LO:HI` in degrees, 0 <= LO <= HI < 90.
fn parse_range(text: &str) -> Result<IncidenceRange, InputError> {
    let bad = || {
        InputError(format!(
            "--theta-i-range {text}: expected LO:HI in degrees with 0 <= LO <= HI < 90"
        ))
    };
    let (lo, hi) = text.split_once(':').ok_or_else(bad)?;
    let (lo, hi): (f64, f64) = (
        lo.trim().parse().map_err(|_| bad())?,
        hi.trim().parse().map_err(|_| bad())?,
    );
    if !(0.0 <= lo && lo <= hi && hi < 90.0) {
        return Err(bad());
    }
    Ok(IncidenceRange { lo, hi })
}

/// The range from the smallest to the largest of the (validated, non-empty) angles.
fn span(theta_i_deg: &[f64]) -> IncidenceRange {
    let lo = theta_i_deg.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = theta_i_deg
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    IncidenceRange { lo, hi }
}
