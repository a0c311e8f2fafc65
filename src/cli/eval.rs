//! `rrfit eval`: Q_ab, D and f at the geometries of a CSV file, at full f64 precision.

use std::io::Write;
use std::path::PathBuf;

use clap::Args;

use crate::data;
use crate::model::brdf::ModelKind;
use crate::model::complex::C64;
use crate::model::distribution::ln_d;
use crate::model::facet::ln_t2_channel;
use crate::model::q::{eps_minus_one, ln_fresnel_channel, q_all};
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
    let factors = factor_names(a.model).join(",");
    let mut out = format!("theta_i_deg,theta_s_deg,phi_s_deg,{factors},d,f\n");
    for r in &rows {
        let terms = PointTerms::new(Geometry::from_degrees(
            r.theta_i_deg,
            r.theta_s_deg,
            r.phi_s_deg,
        ));
        let q = polarization_factors(a.model, em1, &terms);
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

/// The polarized channels in the order of the factor columns.
const POLARIZED: [Channel; 4] = [Channel::Ss, Channel::Sp, Channel::Ps, Channel::Pp];

/// The names of the polarization-factor columns: Rayleigh-Rice `q_ab`, the classic model's
/// Fresnel `fresnel_ab` or the facet model's `t2_ab` = |T_ab|^2.
fn factor_names(kind: ModelKind) -> [String; 4] {
    let prefix = match kind {
        ModelKind::Rr => "q",
        ModelKind::Classic => "fresnel",
        ModelKind::PriestGermer => "t2",
    };
    POLARIZED.map(|c| format!("{prefix}_{}", c.name()))
}

/// The model's polarization factor of each polarized channel at one point (they depend on n
/// and kappa only): Q_ab, F_ab at the local incidence angle, or |T_ab|^2.
fn polarization_factors(kind: ModelKind, em1: C64, t: &PointTerms) -> [f64; 4] {
    match kind {
        ModelKind::Rr => q_all(em1, t),
        ModelKind::Classic => {
            POLARIZED.map(|c| ln_fresnel_channel(c, em1, t.cos_td, t.cos_2td).exp())
        }
        ModelKind::PriestGermer => POLARIZED.map(|c| {
            let (k, x) = (t.facet_coefficients(c), t.facet_limits(c));
            ln_t2_channel(c, em1, k[0], x, t.cos_td, t.cos_2td).exp()
        }),
    }
}
