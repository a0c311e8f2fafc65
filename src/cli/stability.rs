//! `rrfit stability`: the f32 GPU model against the f64 reference on a grid of extreme
//! parameters and geometries (`crate::stability`).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use crate::gpu::GpuContext;
use crate::io::write_atomic;
use crate::model::brdf::ModelKind;
use crate::model::gpu::evaluate::Evaluator;
use crate::model::{Convention, ModelSpec};
use crate::stability::{self, Grid};

/// Said with every GPU failure: the advice of `GpuError` (`--backend cpu`) is for the other
/// commands; this one compares the GPU with the CPU and has no CPU-only mode.
const NEEDS_GPU: &str =
    "rrfit stability compares the GPU with the f64 reference and needs a working GPU";

#[derive(Args, Debug)]
pub struct StabilityArgs {
    /// Write the report as JSON (atomically)
    #[arg(long, value_name = "OUT")]
    pub json: Option<PathBuf>,
    /// Write stability.json and stability.md (the summary table) into this folder
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Model: rr (thesis Eq. 27), classic or priest-germer
    #[arg(long, default_value = "rr")]
    pub model: ModelKind,
    /// Channel scale convention: thesis or mueller
    #[arg(long, default_value = "thesis")]
    pub convention: Convention,
}

pub fn run(a: StabilityArgs) -> anyhow::Result<()> {
    super::check_outputs(&[a.json.as_deref()], &[a.out.as_deref()])?;
    let spec = ModelSpec {
        kind: a.model,
        convention: a.convention,
    };
    // The report compares the GPU with the CPU: without a GPU there is nothing to compare.
    let ctx = GpuContext::new().context(NEEDS_GPU)?;
    let ev = Evaluator::new(&ctx).context(NEEDS_GPU)?;
    let grid = Grid::standard();
    eprintln!(
        "evaluating {} parameter sets x {} geometries x 5 channels on {} and the f64 reference",
        grid.params.len(),
        grid.geometries.len(),
        ctx.adapter_name()
    );
    let report = stability::run(&ev, spec, &grid).context(NEEDS_GPU)?;
    print!("{}", report.terminal());
    let json = serde_json::to_string_pretty(&report.json())?;
    if let Some(path) = &a.json {
        write_atomic(path, json.as_bytes())?;
    }
    if let Some(dir) = &a.out {
        crate::io::create_folder(dir)?;
        write_atomic(&dir.join("stability.json"), json.as_bytes())?;
        write_atomic(&dir.join("stability.md"), report.markdown().as_bytes())?;
        eprintln!("wrote stability.json and stability.md to {}", dir.display());
    }
    if !report.meets_targets() {
        anyhow::bail!(
            "the GPU model misses its targets: max |ln f_gpu - ln f_cpu| = {:e} (target {:e}), {} values not finite where the f64 reference is, {} mismatched -inf",
            report.max_abs_err_ln_f,
            stability::TARGET_LN_F,
            report.nonfinite_unexpected,
            report.nonfinite_mismatch
        );
    }
    Ok(())
}
