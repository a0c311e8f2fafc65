//! Out-of-plane data on the scattering hemisphere: which rows lie in the plane of incidence,
//! each row's polar direction, the incidence spans a hemisphere figure or view shows one at a
//! time, and the samples (data and model) of one span and channel.

use crate::data::{Point, same_angle};
use crate::fit::angle_label;

use super::plot::PolarSample;

/// Up to this many distinct incident angles get a span each; more are binned.
pub const MAX_SINGLE_SPANS: usize = 12;
/// Width of the bins of scattered incidence (degrees).
pub const BIN_WIDTH_DEG: f64 = 10.0;

/// The signed in-plane theta_s of a row, or None out of plane (phi_s = 0 in the data
/// convention; phi_s = +-180 with theta_s >= 0 is read as the backscatter side).
pub fn in_plane_theta_s(theta_s_deg: f64, phi_s_deg: f64) -> Option<f64> {
    if phi_s_deg.abs() <= 1e-9 {
        Some(theta_s_deg)
    } else if (phi_s_deg.abs() - 180.0).abs() <= 1e-9 {
        Some(-theta_s_deg)
    } else {
        None
    }
}

/// (theta_s >= 0, phi_s in (-180, 180]) of a row: a signed in-plane theta_s < 0 is the
/// direction (|theta_s|, 180).
pub fn polar_direction(theta_s_deg: f64, phi_s_deg: f64) -> (f64, f64) {
    let (ts, phi) = if theta_s_deg < 0.0 {
        (-theta_s_deg, phi_s_deg + 180.0)
    } else {
        (theta_s_deg, phi_s_deg)
    };
    let phi = phi.rem_euclid(360.0);
    (ts, if phi > 180.0 { phi - 360.0 } else { phi })
}

/// Whether any of the points lies out of the plane of incidence.
pub fn has_out_of_plane<'a>(points: impl IntoIterator<Item = &'a Point>) -> bool {
    points
        .into_iter()
        .any(|p| in_plane_theta_s(p.theta_s_deg, p.phi_s_deg).is_none())
}

/// Incident angles shown together: one angle (lo = hi) or the bin [lo, hi).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IncidenceSpan {
    pub lo: f64,
    pub hi: f64,
}

impl IncidenceSpan {
    pub fn single(theta_i_deg: f64) -> Self {
        Self {
            lo: theta_i_deg,
            hi: theta_i_deg,
        }
    }

    pub fn is_single(&self) -> bool {
        self.lo == self.hi
    }

    pub fn contains(&self, theta_i_deg: f64) -> bool {
        if self.is_single() {
            same_angle(self.lo, theta_i_deg)
        } else {
            (self.lo..self.hi).contains(&theta_i_deg)
        }
    }

    /// "30", "0.001" (as fits are labelled) or "10-20".
    pub fn label(&self) -> String {
        if self.is_single() {
            angle_label(self.lo)
        } else {
            format!("{}-{}", angle_label(self.lo), angle_label(self.hi))
        }
    }
}

/// The spans of some incident angles: each angle where there are at most
/// [`MAX_SINGLE_SPANS`], else the [`BIN_WIDTH_DEG`] bins that hold any (ascending).
pub fn incidence_spans(theta_i_deg: &[f64]) -> Vec<IncidenceSpan> {
    let mut angles: Vec<f64> = theta_i_deg
        .iter()
        .copied()
        .filter(|t| t.is_finite())
        .collect();
    angles.sort_by(f64::total_cmp);
    angles.dedup_by(|a, b| same_angle(*a, *b));
    if angles.len() <= MAX_SINGLE_SPANS {
        return angles.into_iter().map(IncidenceSpan::single).collect();
    }
    let mut bins: Vec<i64> = angles
        .iter()
        .map(|t| (t / BIN_WIDTH_DEG).floor() as i64)
        .collect();
    bins.dedup();
    bins.into_iter()
        .map(|k| IncidenceSpan {
            lo: k as f64 * BIN_WIDTH_DEG,
            hi: (k + 1) as f64 * BIN_WIDTH_DEG,
        })
        .collect()
}

/// The samples of one channel and span: each point's polar direction, its BRDF and `model`'s.
pub fn hemisphere_samples<'a>(
    points: impl IntoIterator<Item = &'a Point>,
    channel: crate::model::Channel,
    span: IncidenceSpan,
    model: impl Fn(&Point) -> f64,
) -> Vec<PolarSample> {
    points
        .into_iter()
        .filter(|p| p.channel == channel && span.contains(p.theta_i_deg))
        .map(|p| {
            let (theta_s_deg, phi_s_deg) = polar_direction(p.theta_s_deg, p.phi_s_deg);
            PolarSample {
                theta_s_deg,
                phi_s_deg,
                data: p.brdf,
                model: model(p),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_in_and_out_of_plane() {
        assert_eq!(in_plane_theta_s(-20.0, 0.0), Some(-20.0));
        assert_eq!(in_plane_theta_s(20.0, 180.0), Some(-20.0));
        assert_eq!(in_plane_theta_s(20.0, 30.0), None);
        assert_eq!(polar_direction(-20.0, 0.0), (20.0, 180.0));
        assert_eq!(polar_direction(20.0, -90.0), (20.0, -90.0));
        assert_eq!(polar_direction(20.0, -180.0), (20.0, 180.0));
    }

    #[test]
    fn few_angles_get_a_span_each_many_are_binned() {
        let spans = incidence_spans(&[30.0, 0.001, 30.0 + 1e-9]);
        assert_eq!(
            spans,
            vec![IncidenceSpan::single(0.001), IncidenceSpan::single(30.0)]
        );
        assert_eq!(spans[0].label(), "0.001");
        let many: Vec<f64> = (0..40).map(|k| 12.5 + 0.7 * f64::from(k)).collect();
        let spans = incidence_spans(&many);
        let labels: Vec<String> = spans.iter().map(IncidenceSpan::label).collect();
        assert_eq!(labels, vec!["10-20", "20-30", "30-40"]);
        assert!(spans[0].contains(10.0) && !spans[0].contains(20.0));
    }
}
