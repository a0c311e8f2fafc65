//! Evaluate the model on an in-plane grid (theta_i 30 and 60 degrees, theta_s -85..85) for
//! one parameter set in every channel, and print the BRDF as CSV.
//!
//! cargo run --release --example eval_grid -- [MODEL]   (rr, classic or priest-germer)

use rrfit::model::{Geometry, PointTerms, ln_f};
use rrfit::{Channel, ModelKind, ModelSpec, Params};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let kind: ModelKind = std::env::args().nth(1).as_deref().unwrap_or("rr").parse()?;
    let spec = ModelSpec {
        kind,
        ..Default::default()
    };
    // Table 1 of the thesis, a glossy paint.
    let params = Params {
        rho_d: 0.03,
        rho_s: 1.2,
        s: 0.15,
        q: 1.8,
        n: 1.55,
        kappa: 0.02,
    };
    let channels = [Channel::Ss, Channel::Pp, Channel::Unpolarized];
    println!("theta_i_deg,theta_s_deg,f_ss,f_pp,f_unpolarized");
    for theta_i in [30.0, 60.0] {
        for k in 0..=34 {
            let theta_s = -85.0 + 5.0 * f64::from(k);
            let terms = PointTerms::new(Geometry::from_degrees(theta_i, theta_s, 0.0));
            let f: Vec<String> = channels
                .iter()
                .map(|&c| format!("{:.6e}", ln_f(spec, &params, c, &terms).exp()))
                .collect();
            println!("{theta_i},{theta_s},{}", f.join(","));
        }
    }
    Ok(())
}
