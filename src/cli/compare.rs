//! `rrfit fit --model rr,classic,...`: the scene fitted with each model in turn (the same seed,
//! options, bounds and convention, one GPU context), each model's tables as a single-model run
//! prints them, then one comparison table (`report::compare`).

use std::path::Path;

use clap::Args;

use super::args::{ModelArgs, OpenedBackend};
use super::fit::{FitArgs, progress_bar};
use crate::data::Scene;
use crate::fit::{FitOptions, fit_scene};
use crate::io::write_atomic;
use crate::model::{Convention, ModelSpec, ParamSpace};
use crate::report::compare::{Comparison, ModelList, ModelRun, comparison_json};
use crate::report::figures::scene_figures;
use crate::report::tables::{diagnostics_table, parameter_table};

/// `ModelArgs` with a comma list of models: each is fitted with the same convention, bounds
/// and fixed parameters.
#[derive(Args, Debug, Clone, Default)]
pub struct ModelListArgs {
    /// Model, or a comma list of models to fit and compare on the same scene, e.g. rr,classic
    /// (rr: thesis Eq. 27; classic: Blinn G, Fresnel F, sigma)
    #[arg(long, default_value = "rr", value_name = "MODEL,...")]
    pub model: ModelList,
    /// Channel scale convention: thesis or mueller (see README)
    #[arg(long, default_value = "thesis")]
    pub convention: Convention,
    /// Bounds to change, e.g. n=1:3,kappa=0:1 (defaults: thesis Table 2, s >= 1e-6)
    #[arg(long, value_name = "NAME=LO:HI,...")]
    pub bounds: Option<String>,
    /// Parameters to fix, e.g. kappa=0,rho_d=0.05
    #[arg(long, value_name = "NAME=VALUE,...")]
    pub fix: Option<String>,
}

impl ModelListArgs {
    /// The arguments of the first model (the one a single-model run fits).
    pub fn first(&self) -> ModelArgs {
        ModelArgs {
            model: self.model.first(),
            convention: self.convention,
            bounds: self.bounds.clone(),
            fix: self.fix.clone(),
        }
    }

    pub fn spec(&self) -> ModelSpec {
        self.first().spec()
    }

    pub fn space(&self) -> Result<ParamSpace, crate::model::params::ParamError> {
        self.first().space()
    }
}

/// Where the fits of a comparison run are made and what they fit.
pub struct Job<'a> {
    pub file: &'a Path,
    pub scene: &'a Scene,
    /// The convention of every model's fits (Mueller for joint fits).
    pub convention: Convention,
    pub space: &'a ParamSpace,
    pub opened: &'a OpenedBackend,
    pub opts: &'a FitOptions,
    /// The fits of one model (the progress bar counts all models').
    pub fits_per_model: usize,
}

/// Fits every model of `a.model` and prints (and writes, where asked) the comparison.
pub fn fit_models(a: &FitArgs, job: &Job<'_>) -> anyhow::Result<()> {
    let models = &a.model.model.0;
    let bar = progress_bar(job.fits_per_model * models.len(), a.quiet);
    let mut runs = Vec::new();
    for &kind in models {
        let spec = ModelSpec {
            kind,
            convention: job.convention,
        };
        let mut on_fit = |f: &crate::fit::FitResult| {
            bar.set_message(format!("{kind} fit {} delta {:.4}", f.label, f.log_error));
            bar.inc(1);
        };
        let fits = fit_scene(
            &job.opened.backend(),
            job.scene,
            spec,
            job.space,
            a.mode,
            job.opts,
            &mut on_fit,
        )?;
        runs.push(ModelRun { spec, fits });
    }
    bar.finish_and_clear();
    let on = format!("{}: {}", job.opened.device(), job.opened.why);
    for r in &runs {
        println!(
            "{} ({} model, {} convention; search on {on})",
            job.scene.label(),
            r.spec.kind,
            r.spec.convention
        );
        print!("{}", parameter_table(&r.fits).terminal());
        println!();
        print!("{}", diagnostics_table(&r.fits).terminal());
        println!();
    }
    let table = Comparison::new(&runs).table();
    println!(
        "Model comparison: {} ({})",
        job.scene.label(),
        a.model.model
    );
    print!("{}", table.terminal());
    let data_file = job.file.display().to_string();
    let mut doc = comparison_json(&data_file, &job.scene.grouping, &runs);
    doc["backend"] = job.opened.json();
    let report = serde_json::to_string_pretty(&doc)?;
    if let Some(path) = &a.json {
        write_atomic(path, report.as_bytes())?;
    }
    if let Some(dir) = &a.out {
        write_out(dir, &report, job.scene, &runs, &data_file)?;
        eprintln!("wrote the report and figures to {}", dir.display());
    }
    Ok(())
}

/// report.json, report.md (each model's tables, then the comparison) and each model's figures
/// in a folder named after it.
fn write_out(
    dir: &Path,
    report: &str,
    scene: &Scene,
    runs: &[ModelRun],
    data_file: &str,
) -> anyhow::Result<()> {
    crate::io::create_folder(dir)?;
    write_atomic(&dir.join("report.json"), report.as_bytes())?;
    let names: Vec<&str> = runs.iter().map(|r| r.spec.kind.name()).collect();
    let mut md = format!(
        "# rrfit model comparison: {}\n\nData: `{data_file}`. Models {}, convention {}.\n\n\
         ## Comparison\n\n",
        scene.label(),
        names.join(", "),
        runs.first()
            .map_or(Convention::default(), |r| r.spec.convention),
    );
    md.push_str(&Comparison::new(runs).table().markdown());
    for r in runs {
        let sub = dir.join(r.spec.kind.name());
        crate::io::create_folder(&sub)?;
        let figures = scene_figures(&sub, scene, &r.fits, r.spec)?;
        md.push_str(&format!("\n## Model {}\n\n### Parameters\n\n", r.spec.kind));
        md.push_str(&parameter_table(&r.fits).markdown());
        md.push_str("\n### Diagnostics\n\n");
        md.push_str(&diagnostics_table(&r.fits).markdown());
        md.push('\n');
        for f in &figures {
            if let Some(name) = f.file_name().and_then(|n| n.to_str()) {
                let rel = format!("{}/{name}", r.spec.kind.name());
                md.push_str(&format!("![{} {name}]({rel})\n\n", r.spec.kind));
            }
        }
    }
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    Ok(())
}
