//! `rrfit synth`: a synthetic data set from the model.

use std::path::PathBuf;

use clap::Args;

use super::InputError;
use super::args::{parse_angle_list, parse_channels};
use crate::io::write_atomic;
use crate::model::brdf::ModelKind;
use crate::model::{Convention, ModelSpec, ParamSpace, Params};
use crate::synth::{SynthSpec, generate, to_csv};

#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Parameters: rho_d=..,rho_s=..,s=..,q=..,n=..,kappa=..
    #[arg(long)]
    pub params: Params,
    /// Incident angles in degrees: 20,60,75 or start:stop:step
    #[arg(long = "theta-i", default_value = "20,40,60,80")]
    pub theta_i: String,
    /// Signed scatter angles in degrees: start:stop:step (stop included) or a list
    #[arg(
        long = "theta-s",
        default_value = "-85:85:1",
        allow_hyphen_values = true
    )]
    pub theta_s: String,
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
    let space = ParamSpace::default();
    for (i, v) in a.params.to_array().into_iter().enumerate() {
        space.check(i, v)?;
    }
    let theta_i_deg = parse_angle_list(&a.theta_i, "--theta-i")?;
    if let Some(t) = theta_i_deg.iter().find(|t| !(0.0..90.0).contains(*t)) {
        return Err(InputError(format!("--theta-i: {t} is outside [0, 90)")).into());
    }
    let theta_s_deg = parse_angle_list(&a.theta_s, "--theta-s")?;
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
    let rows = generate(&spec).map_err(|e| InputError(e.to_string()))?;
    write_atomic(&a.out, to_csv(&spec, &rows).as_bytes())?;
    eprintln!("wrote {} rows to {}", rows.len(), a.out.display());
    Ok(())
}
