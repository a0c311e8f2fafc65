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
use crate::model::{Channel, Convention, ModelSpec, Params, PointTerms, ln_f};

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
    let table = evaluate(spec, &a.params, a.polarization, &rows);
    let mut out = format!("{}\n", table.names.join(","));
    for cols in &table.rows {
        let line: Vec<String> = cols.iter().map(|v| format!("{v:.16e}")).collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    std::io::stdout().lock().write_all(out.as_bytes())?;
    Ok(())
}

/// The columns of `rrfit eval` at each geometry: the three angles, the model's four
/// polarization factors, D and f.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalTable {
    /// theta_i_deg, theta_s_deg, phi_s_deg, the factor names ([`factor_names`]), d, f.
    pub names: Vec<String>,
    /// One row per geometry row of the input, in its order, values in the order of `names`.
    pub rows: Vec<[f64; 9]>,
}

/// Evaluates the model's factors, D and f of `channel` at every geometry row.
pub fn evaluate(
    spec: ModelSpec,
    params: &Params,
    channel: Channel,
    rows: &[data::GeometryRow],
) -> EvalTable {
    let em1 = eps_minus_one(params.n - 1.0, params.kappa);
    let mut names: Vec<String> = ["theta_i_deg", "theta_s_deg", "phi_s_deg"]
        .map(String::from)
        .into();
    names.extend(factor_names(spec.kind));
    names.extend(["d", "f"].map(String::from));
    let rows = rows
        .iter()
        .map(|r| {
            let terms = PointTerms::new(r.geometry());
            let q = polarization_factors(spec.kind, em1, &terms);
            let d = ln_d(params.s, params.q, terms.tan2_th).exp();
            let f = ln_f(spec, params, channel, &terms).exp();
            [
                r.theta_i_deg,
                r.theta_s_deg,
                r.phi_s_deg,
                q[0],
                q[1],
                q[2],
                q[3],
                d,
                f,
            ]
        })
        .collect();
    EvalTable { names, rows }
}

/// The polarized channels in the order of the factor columns.
const POLARIZED: [Channel; 4] = [Channel::Ss, Channel::Sp, Channel::Ps, Channel::Pp];

/// The names of the polarization-factor columns: Rayleigh-Rice `q_ab`, the classic model's
/// Fresnel `fresnel_ab` or the facet model's `t2_ab` = |T_ab|^2.
pub fn factor_names(kind: ModelKind) -> [String; 4] {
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
