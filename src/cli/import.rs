//! `rrfit import mueller IN --out OUT`: a file in NIST's Mueller layout rewritten in ours.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};

use super::InputError;
use super::args::load_data;
use crate::data::{Layout, mueller};
use crate::io::write_atomic;

#[derive(Args, Debug)]
pub struct ImportArgs {
    #[command(subcommand)]
    pub format: ImportFormat,
}

#[derive(Subcommand, Debug)]
pub enum ImportFormat {
    /// NIST's Mueller-matrix BRDF layout (lambda,thetai,phi,thetar,phir,f_r11,...): five rows
    /// (ss, sp, ps, pp, unpolarized) per row
    Mueller(MuellerArgs),
}

#[derive(Args, Debug)]
pub struct MuellerArgs {
    /// The Mueller file (read only, never modified)
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// Where to write the file in our layout (atomically)
    #[arg(long, value_name = "OUT")]
    pub out: PathBuf,
    /// Material label of the rows (default: the input's name, e.g. PTFE for PTFE.data.csv)
    #[arg(long)]
    pub material: Option<String>,
    /// Skip (and count) rows whose Mueller matrix is not physical, instead of failing
    #[arg(long)]
    pub skip_bad: bool,
}

pub fn run(a: ImportArgs) -> anyhow::Result<()> {
    match a.format {
        ImportFormat::Mueller(m) => run_mueller(m),
    }
}

fn run_mueller(a: MuellerArgs) -> anyhow::Result<()> {
    if same_file(&a.input, &a.out) {
        return Err(InputError(format!(
            "--out {} is the input file; the input is never overwritten: choose another path",
            a.out.display()
        ))
        .into());
    }
    super::check_outputs(&[Some(&a.out)], &[])?;
    let loaded = load_data(&a.input, a.material.clone(), a.skip_bad)?;
    if loaded.layout != Layout::Mueller {
        return Err(InputError(format!(
            "{}: not in NIST's Mueller layout (its header is rrfit's own layout, which every \
             command reads as it is); a Mueller file starts with '{}'",
            a.input.display(),
            mueller::mueller_header()
        ))
        .into());
    }
    let ds = &loaded.dataset;
    write_atomic(&a.out, ds.to_csv().as_bytes())?;
    println!(
        "{}: {} Mueller rows -> {} rows ({}) in {}",
        a.input.display(),
        ds.rows.len() / 5,
        ds.rows.len(),
        ds.materials().join(", "),
        a.out.display()
    );
    Ok(())
}

/// Whether two paths name the same existing file.
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}
