//! `rrfit scenes FILE`

use std::path::PathBuf;

use clap::Args;

use super::args::load_data;
use crate::data;

#[derive(Args, Debug)]
pub struct ScenesArgs {
    /// Data file: our layout (material,wavelength_um,polarization,theta_i_deg,theta_s_deg,
    /// phi_s_deg,brdf) or NIST's Mueller layout (lambda,thetai,phi,thetar,phir,f_r11,...)
    pub file: PathBuf,
    /// Material label of a Mueller file's rows (default: the file's name)
    #[arg(long)]
    pub material: Option<String>,
    /// Skip (and count) rows of a Mueller file whose matrix is not physical, instead of failing
    #[arg(long)]
    pub skip_bad: bool,
}

pub fn run(a: ScenesArgs) -> anyhow::Result<()> {
    let loaded = load_data(&a.file, a.material.clone(), a.skip_bad)?;
    print!("{}", data::render_loaded(&loaded));
    Ok(())
}
