//! `rrfit cross`: cross terms from fit reports (thesis Table 5 layout).

use std::path::PathBuf;

use clap::Args;

use super::InputError;
use super::args::load_data;
use crate::model::{Convention, ModelKind, ModelSpec};
use crate::report::cross::cross_table_grouped;
use crate::report::json::ReportIn;

#[derive(Args, Debug)]
pub struct CrossArgs {
    /// One or more JSON reports of `rrfit fit` (e.g. one of ss, one of pp), then the data file
    #[arg(required = true, num_args = 2.., value_name = "REPORT.json... FILE")]
    pub paths: Vec<PathBuf>,
    /// Channel scale convention (default: the reports')
    #[arg(long)]
    pub convention: Option<Convention>,
    /// Skip (and count) rows of a Mueller file whose matrix is not physical, instead of failing
    #[arg(long)]
    pub skip_bad: bool,
}

pub fn run(a: CrossArgs) -> anyhow::Result<()> {
    let Some((file, reports)) = a.paths.split_last() else {
        return Err(InputError("give the reports, then the data file".into()).into());
    };
    let mut sources = Vec::new();
    let mut scene = None;
    let mut model = ModelKind::Rr;
    for r in reports {
        let bytes = std::fs::read(r)
            .map_err(|e| InputError(format!("cannot read report {}: {e}", r.display())))?;
        let text = String::from_utf8(bytes).map_err(|e| {
            let good = &e.as_bytes()[..e.utf8_error().valid_up_to()];
            let line = good.iter().filter(|&&b| b == b'\n').count() + 1;
            InputError(format!(
                "{}: line {line}: bytes that are not UTF-8 (a report is UTF-8 JSON)",
                r.display()
            ))
        })?;
        let rep: ReportIn = serde_json::from_str(&text).map_err(|e| {
            InputError(format!(
                "{}: line {}: not an rrfit fit report ({e})",
                r.display(),
                e.line()
            ))
        })?;
        let value: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
        if let Some(m) = value["scene"]["model"]
            .as_str()
            .and_then(|m| m.parse().ok())
        {
            model = m;
        }
        let src = rep.source().ok_or_else(|| {
            InputError(format!(
                "{}: a joint fit over several channels has no single source channel",
                r.display()
            ))
        })?;
        sources.push(src);
        scene.get_or_insert(rep.scene);
    }
    let Some(scene) = scene else {
        return Err(InputError("no report given".into()).into());
    };
    // A Mueller file has no material column: its rows are the reports' material.
    let ds = load_data(file, Some(scene.material.clone()), a.skip_bad)?.dataset;
    let spec = ModelSpec {
        kind: model,
        convention: a.convention.unwrap_or(scene.convention),
    };
    let table = cross_table_grouped(
        &ds,
        &scene.material,
        scene.wavelength_um,
        scene.truncate_backscatter,
        &scene.grouping,
        spec,
        &sources,
    )?;
    println!("{} {} um: cross terms", scene.material, scene.wavelength_um);
    print!("{}", table.terminal());
    Ok(())
}
