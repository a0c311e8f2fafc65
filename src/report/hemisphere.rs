//! Out-of-plane data on the scattering hemisphere: which rows lie in the plane of incidence,
//! each row's polar direction, and the samples (data and model) of one incidence group and
//! channel, which a hemisphere figure or view shows one at a time.

use crate::data::{IncidenceGroup, Point, Scene};

use super::plot::PolarSample;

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

/// The samples of one channel in an incidence group: each point's polar direction, its BRDF
/// and `model`'s.
pub fn hemisphere_samples(
    scene: &Scene,
    group: &IncidenceGroup,
    channel: crate::model::Channel,
    model: impl Fn(&Point) -> f64,
) -> Vec<PolarSample> {
    group
        .points
        .iter()
        .map(|&k| &scene.points[k])
        .filter(|p| p.channel == channel)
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
}
