//! Synthetic data sets from the model with seeded log-normal noise (`rrfit synth`): today's
//! in-plane grid, a regular hemisphere of scattering directions, or seeded random directions
//! with scattered incidence.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::{Channel, EvalPoint, Geometry, ModelSpec, Params, PointTerms, ln_f};

/// What to generate.
#[derive(Clone, Debug)]
pub struct SynthSpec {
    /// The material label written on every row.
    pub material: String,
    /// Wavelength in micrometres, written on every row.
    pub wavelength_um: f64,
    /// The parameters the data are generated from.
    pub params: Params,
    /// The model (kind and convention) that generates the data.
    pub model: ModelSpec,
    /// Incident angles, degrees, of the in-plane and hemisphere geometries.
    pub theta_i_deg: Vec<f64>,
    /// Signed scatter angles of the in-plane grid ([`SynthGeometry::InPlane`]).
    pub theta_s_deg: Vec<f64>,
    /// The channels generated: one row per channel at every direction.
    pub channels: Vec<Channel>,
    /// Standard deviation of ln x around ln f (0.02 = 2 % log-normal noise).
    pub noise: f64,
    /// Values below the floor are set to the floor (a detector's noise floor); 0 for none.
    pub floor: f64,
    /// Seed of the noise draws (and, on a stream of their own, of the random directions).
    pub seed: u64,
}

/// Random directions reach at most this polar angle (degrees), as the default in-plane grid.
pub const RANDOM_THETA_S_MAX_DEG: f64 = 85.0;

/// Incident angles drawn uniformly between `lo` and `hi` (degrees, 0 <= lo <= hi < 90).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IncidenceRange {
    /// Lowest incident angle, degrees.
    pub lo: f64,
    /// Highest incident angle, degrees.
    pub hi: f64,
}

/// Where the scattering directions of a synthetic data set lie.
#[derive(Clone, Debug, PartialEq)]
pub enum SynthGeometry {
    /// At each theta_i, every signed theta_s of [`SynthSpec::theta_s_deg`] in the plane of
    /// incidence (phi_s = 0).
    InPlane,
    /// At each theta_i, rings theta_s = 0, STEP, 2 STEP, ... below 90 degrees; a ring holds
    /// [`ring_azimuths`] directions, about STEP degrees apart on the sphere, phi_s = 0 and 180
    /// among them.
    Hemisphere {
        /// STEP in degrees: the rings' spacing, and about the directions' spacing on each ring.
        step_deg: f64,
    },
    /// `count` directions uniform in solid angle up to [`RANDOM_THETA_S_MAX_DEG`], phi_s uniform,
    /// each with its own theta_i uniform in `theta_i` (drawn from the seed).
    Random {
        /// How many directions.
        count: usize,
        /// The range each direction's incident angle is drawn from.
        theta_i: IncidenceRange,
    },
}

/// One generated row. In-plane rows carry a signed theta_s and phi_s = 0, out-of-plane rows
/// theta_s >= 0 and phi_s in (-180, 180] (the data convention).
#[derive(Clone, Debug, PartialEq)]
pub struct SynthRow {
    /// The row's channel.
    pub channel: Channel,
    /// Incident angle, degrees.
    pub theta_i_deg: f64,
    /// Scatter angle, degrees (signed in plane).
    pub theta_s_deg: f64,
    /// Scatter azimuth, degrees.
    pub phi_s_deg: f64,
    /// The noisy BRDF, 1/sr, at least `SynthSpec::floor`.
    pub brdf: f64,
}

/// Why a data set could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The model is not finite and positive at one row's direction and channel.
    #[error(
        "the model is not finite and positive at theta_i = {theta_i_deg}, theta_s = {theta_s_deg}, phi_s = {phi_s_deg} ({channel}): ln f = {ln_f}; use rho_d > 0 or other parameters"
    )]
    NotPositive {
        /// The row's channel.
        channel: Channel,
        /// Incident angle, degrees.
        theta_i_deg: f64,
        /// Scatter angle, degrees.
        theta_s_deg: f64,
        /// Scatter azimuth, degrees.
        phi_s_deg: f64,
        /// The model's ln f there (not finite).
        ln_f: f64,
    },
}

/// One direction pair in the data convention, degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Direction {
    theta_i_deg: f64,
    theta_s_deg: f64,
    phi_s_deg: f64,
}

/// (theta_s, phi_s) in the data convention: phi_s = 0 and 180 become a signed in-plane theta_s.
fn data_convention(theta_s_deg: f64, phi_s_deg: f64) -> (f64, f64) {
    if phi_s_deg == 0.0 {
        (theta_s_deg, 0.0)
    } else if phi_s_deg == 180.0 {
        (-theta_s_deg, 0.0)
    } else {
        (theta_s_deg, phi_s_deg)
    }
}

/// The number of azimuths on the ring theta_s of a hemisphere grid of `step_deg`: even (so
/// that phi_s = 0 and 180 are on it) and about 360 sin(theta_s) / step; 1 at the pole.
pub fn ring_azimuths(theta_s_deg: f64, step_deg: f64) -> usize {
    if theta_s_deg == 0.0 {
        return 1;
    }
    let half = (180.0 * theta_s_deg.to_radians().sin() / step_deg).round() as usize;
    2 * half.max(1)
}

/// The polar angles of the rings of a hemisphere grid: 0, step, 2 step, ... below 90 degrees.
pub fn ring_angles(step_deg: f64) -> Vec<f64> {
    (0..)
        .map(|k| k as f64 * step_deg)
        .take_while(|&t| t < 90.0)
        .collect()
}

fn hemisphere_directions(theta_i_deg: &[f64], step_deg: f64) -> Vec<Direction> {
    let mut out = Vec::new();
    for &ti in theta_i_deg {
        for ts in ring_angles(step_deg) {
            let n = ring_azimuths(ts, step_deg);
            for k in 0..n {
                let phi = 360.0 * k as f64 / n as f64;
                let phi = if phi > 180.0 { phi - 360.0 } else { phi };
                let (theta_s_deg, phi_s_deg) = data_convention(ts, phi);
                out.push(Direction {
                    theta_i_deg: ti,
                    theta_s_deg,
                    phi_s_deg,
                });
            }
        }
    }
    out
}

/// Rounded to 1e-6 degree, so that the file is readable and holds the angles evaluated.
fn round_micro(deg: f64) -> f64 {
    (deg * 1e6).round() / 1e6
}

fn random_directions(count: usize, range: IncidenceRange, seed: u64) -> Vec<Direction> {
    // A stream of its own: the noise draws stay those of the same rows on any geometry.
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(1);
    let cos_max = RANDOM_THETA_S_MAX_DEG.to_radians().cos();
    (0..count)
        .map(|_| {
            let ti = range.lo + (range.hi - range.lo) * rng.random::<f64>();
            // cos theta_s uniform: uniform in solid angle.
            let c = 1.0 - (1.0 - cos_max) * rng.random::<f64>();
            let ts = c.acos().to_degrees().min(RANDOM_THETA_S_MAX_DEG);
            let phi = 180.0 - 360.0 * rng.random::<f64>();
            let (theta_s_deg, phi_s_deg) = data_convention(round_micro(ts), round_micro(phi));
            Direction {
                theta_i_deg: round_micro(ti),
                theta_s_deg,
                phi_s_deg,
            }
        })
        .collect()
}

fn directions(spec: &SynthSpec, geometry: &SynthGeometry) -> Vec<Direction> {
    match geometry {
        SynthGeometry::InPlane => spec
            .theta_i_deg
            .iter()
            .flat_map(|&ti| {
                spec.theta_s_deg.iter().map(move |&ts| Direction {
                    theta_i_deg: ti,
                    theta_s_deg: ts,
                    phi_s_deg: 0.0,
                })
            })
            .collect(),
        SynthGeometry::Hemisphere { step_deg } => {
            hemisphere_directions(&spec.theta_i_deg, *step_deg)
        }
        SynthGeometry::Random { count, theta_i } => random_directions(*count, *theta_i, spec.seed),
    }
}

/// Generates in-plane rows: for each incident angle, each scatter angle, each channel.
pub fn generate(spec: &SynthSpec) -> Result<Vec<SynthRow>, SynthError> {
    generate_with(spec, &SynthGeometry::InPlane)
}

/// Generates the rows of `geometry`: for each direction pair, each channel (in-plane: the rows
/// of [`generate`], bit for bit).
pub fn generate_with(
    spec: &SynthSpec,
    geometry: &SynthGeometry,
) -> Result<Vec<SynthRow>, SynthError> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut rows = Vec::new();
    for d in directions(spec, geometry) {
        let terms = PointTerms::new(Geometry::from_degrees(
            d.theta_i_deg,
            d.theta_s_deg,
            d.phi_s_deg,
        ));
        for &channel in &spec.channels {
            let lf = ln_f(spec.model, &spec.params, channel, &terms);
            if !lf.is_finite() {
                return Err(SynthError::NotPositive {
                    channel,
                    theta_i_deg: d.theta_i_deg,
                    theta_s_deg: d.theta_s_deg,
                    phi_s_deg: d.phi_s_deg,
                    ln_f: lf,
                });
            }
            let z: f64 = StandardNormal.sample(&mut rng);
            let brdf = (lf + spec.noise * z).exp().max(spec.floor);
            rows.push(SynthRow {
                channel,
                theta_i_deg: d.theta_i_deg,
                theta_s_deg: d.theta_s_deg,
                phi_s_deg: d.phi_s_deg,
                brdf,
            });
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
            "{material},{},{},{},{},{},{:e}\n",
            spec.wavelength_um, r.channel, r.theta_i_deg, r.theta_s_deg, r.phi_s_deg, r.brdf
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
            terms: PointTerms::new(Geometry::from_degrees(
                r.theta_i_deg,
                r.theta_s_deg,
                r.phi_s_deg,
            )),
            channel: r.channel,
            ln_x: r.brdf.ln(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rings_hold_an_even_number_of_azimuths() {
        assert_eq!(ring_angles(30.0), vec![0.0, 30.0, 60.0]);
        assert_eq!(ring_azimuths(0.0, 5.0), 1);
        // 180 sin 30 / 30 = 3 -> 6 azimuths 60 deg apart; 180 sin 5 / 30 = 0.52 -> 1 -> 2.
        assert_eq!(ring_azimuths(30.0, 30.0), 6);
        assert_eq!(ring_azimuths(5.0, 30.0), 2);
    }

    #[test]
    fn in_plane_azimuths_become_signed_theta_s() {
        assert_eq!(data_convention(20.0, 0.0), (20.0, 0.0));
        assert_eq!(data_convention(20.0, 180.0), (-20.0, 0.0));
        assert_eq!(data_convention(20.0, -60.0), (20.0, -60.0));
    }
}
