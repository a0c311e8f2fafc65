//! `rrfit eval`: Q_ab, D and f at the geometries of a CSV file, at full f64 precision.

use std::io::Write;
use std::path::PathBuf;

use clap::Args;

use crate::data;
use crate::model::brdf::ModelKind;
use crate::model::distribution::ln_d;
use crate::model::q::{eps_minus_one, q_all};
use crate::model::{Channel, Convention, Geometry, ModelSpec, Params, PointTerms, ln_f};

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Parameters: rho_d=..,rho_s=..,s=..,q=..,n=..,kappa=..
    #[arg(long)]
    pub params: Params,
    /// Channel of f: ss, sp, ps, pp or unpolarized
    #[arg(long)]
    pub polarization: Channel,
    /// Channel scale convention: thesis or mueller
    #[arg(long, default_value = "thesis")]
    pub convention: Convention,
    /// Model: rr (thesis Eq. 27), classic (Blinn G, Fresnel F) or priest-germer (facet Jones matrix)
    #[arg(long, default_value = "rr")]
    pub model: ModelKind,
    /// CSV with columns theta_i_deg, theta_s_deg, phi_s_deg (others ignored; a data file works)
    pub geometry: PathBuf,
}

pub fn run(a: EvalArgs) -> anyhow::Result<()> {
    let rows = data::load_geometry_file(&a.geometry)?;
    let spec = ModelSpec {
        kind: a.model,
        convention: a.convention,
    };
    let em1 = eps_minus_one(a.params.n - 1.0, a.params.kappa);
    let mut out = String::from("theta_i_deg,theta_s_deg,phi_s_deg,q_ss,q_sp,q_ps,q_pp,d,f\n");
    for r in &rows {
        let terms = PointTerms::new(Geometry::from_degrees(
            r.theta_i_deg,
            r.theta_s_deg,
            r.phi_s_deg,
        ));
        let q = q_all(em1, &terms);
        let d = ln_d(a.params.s, a.params.q, terms.tan2_th).exp();
        let f = ln_f(spec, &a.params, a.polarization, &terms).exp();
        let cols = [
            r.theta_i_deg,
            r.theta_s_deg,
            r.phi_s_deg,
            q[0],
            q[1],
            q[2],
            q[3],
            d,
            f,
        ];
        let line: Vec<String> = cols.iter().map(|v| format!("{v:.16e}")).collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    std::io::stdout().lock().write_all(out.as_bytes())?;
    Ok(())
}
