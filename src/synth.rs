//! Synthetic data sets from the model with seeded log-normal noise (`rrfit synth`).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::{Channel, EvalPoint, Geometry, ModelSpec, Params, PointTerms, ln_f};

/// What to generate.
#[derive(Clone, Debug)]
pub struct SynthSpec {
    pub material: String,
    pub wavelength_um: f64,
    pub params: Params,
    pub model: ModelSpec,
    pub theta_i_deg: Vec<f64>,
    pub theta_s_deg: Vec<f64>,
    pub channels: Vec<Channel>,
    /// Standard deviation of ln x around ln f (0.02 = 2 % log-normal noise).
    pub noise: f64,
    /// Values below the floor are set to the floor (a detector's noise floor); 0 for none.
    pub floor: f64,
    pub seed: u64,
}

/// One generated row.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthRow {
    pub channel: Channel,
    pub theta_i_deg: f64,
    pub theta_s_deg: f64,
    pub brdf: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error(
        "the model is not finite and positive at theta_i = {theta_i_deg}, theta_s = {theta_s_deg} ({channel}): ln f = {ln_f}; use rho_d > 0 or other parameters"
    )]
    NotPositive {
        channel: Channel,
        theta_i_deg: f64,
        theta_s_deg: f64,
        ln_f: f64,
    },
}

/// Generates in-plane rows: for each incident angle, each scatter angle, each channel.
pub fn generate(spec: &SynthSpec) -> Result<Vec<SynthRow>, SynthError> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut rows = Vec::new();
    for &ti in &spec.theta_i_deg {
        for &ts in &spec.theta_s_deg {
            let terms = PointTerms::new(Geometry::from_degrees(ti, ts, 0.0));
            for &channel in &spec.channels {
                let lf = ln_f(spec.model, &spec.params, channel, &terms);
                if !lf.is_finite() {
                    return Err(SynthError::NotPositive {
                        channel,
                        theta_i_deg: ti,
                        theta_s_deg: ts,
                        ln_f: lf,
                    });
                }
                let z: f64 = StandardNormal.sample(&mut rng);
                let brdf = (lf + spec.noise * z).exp().max(spec.floor);
                rows.push(SynthRow {
                    channel,
                    theta_i_deg: ti,
                    theta_s_deg: ts,
                    brdf,
                });
            }
        }
    }
    Ok(rows)
}

/// The rows as a data file (the CSV layout of the data README).
pub fn to_csv(spec: &SynthSpec, rows: &[SynthRow]) -> String {
    let mut out = String::from(
        "material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf\n",
    );
    let material = csv_field(&spec.material);
    for r in rows {
        out.push_str(&format!(
            "{material},{},{},{},{},0,{:e}\n",
            spec.wavelength_um, r.channel, r.theta_i_deg, r.theta_s_deg, r.brdf
        ));
    }
    out
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Evaluation points of the generated rows, for tests that fit them back.
pub fn eval_points(rows: &[SynthRow]) -> Vec<EvalPoint> {
    rows.iter()
        .map(|r| EvalPoint {
            terms: PointTerms::new(Geometry::from_degrees(r.theta_i_deg, r.theta_s_deg, 0.0)),
            channel: r.channel,
            ln_x: r.brdf.ln(),
        })
        .collect()
}
