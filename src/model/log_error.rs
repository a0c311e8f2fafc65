//! The log error delta (thesis Eq. 29) over the points of a scene.

use super::brdf::{ModelAt, ModelSpec, abs_log_error};
use super::channel::Channel;
use super::geometry::PointTerms;
use super::params::Params;

/// One data point ready for evaluation: its geometry terms, channel and ln of the measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalPoint {
    /// The parameter-free terms of the point's geometry.
    pub terms: PointTerms,
    /// The polarization channel the point was measured in.
    pub channel: Channel,
    /// ln x, the log of the measured BRDF value.
    pub ln_x: f64,
}

/// The distinct channels of the points, in channel order.
pub fn distinct_channels(points: &[EvalPoint]) -> Vec<Channel> {
    let mut channels: Vec<Channel> = points.iter().map(|p| p.channel).collect();
    channels.sort();
    channels.dedup();
    channels
}

/// delta = (1/N) sum |ln x_k - ln f_k|; +inf when the model is not finite and positive at
/// some point, or when there are no points.
pub fn log_error(spec: ModelSpec, p: &Params, points: &[EvalPoint]) -> f64 {
    if points.is_empty() {
        return f64::INFINITY;
    }
    let mut sum = 0.0;
    let mut model = ModelAt::new(spec, p);
    for pt in points {
        sum += abs_log_error(model.ln_f(pt.channel, &pt.terms), pt.ln_x);
        if sum == f64::INFINITY {
            return sum;
        }
    }
    sum / points.len() as f64
}
