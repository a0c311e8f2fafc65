//! `rrfit scenes FILE`

use std::path::PathBuf;

use clap::Args;

use crate::data;

#[derive(Args, Debug)]
pub struct ScenesArgs {
    /// Data file (CSV: material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf)
    pub file: PathBuf,
}

pub fn run(a: ScenesArgs) -> anyhow::Result<()> {
    let ds = data::load_file(&a.file)?;
    print!("{}", data::render_summary(&ds));
    Ok(())
}
