//! `rrfit fit`: search, refine and report per-angle and 'all' fits of a scene.

use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use super::InputError;
use super::args::{SceneArgs, SearchSettings, parse_channels};
use super::compare::ModelListArgs;
use crate::data::Scene;
use crate::fit::{FitMode, SceneFits, fit_scene, planned_fits};
use crate::io::write_atomic;
use crate::model::{Convention, ModelSpec};
use crate::report::figures::{scene_figures, scene_stem};
use crate::report::json::report_json;
use crate::report::tables::{diagnostics_table, parameter_table};

/// The bundled example that `rrfit fit` with no FILE fits (channel pp).
pub const EXAMPLE_FILE: &str = "examples/data/glossy_paint_rr_abc.csv";

#[derive(Args, Debug)]
pub struct FitArgs {
    /// Data file (default: the bundled glossy paint example, channel pp)
    pub file: Option<PathBuf>,
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub model: ModelListArgs,
    /// Joint fit: one parameter set for several channels, e.g. ss,pp (Mueller-consistent)
    #[arg(long, value_name = "CH,CH,...")]
    pub channels: Option<String>,
    /// Weights of 'all' and joint fits: points (delta as defined) or groups (every incidence
    /// group and channel the same total weight)
    #[arg(long, value_enum, default_value_t = crate::fit::Weights::Points)]
    pub weights: crate::fit::Weights,
    /// per-angle (one fit per incidence group), all, or both
    #[arg(long, value_enum, default_value_t = FitMode::Both)]
    pub mode: FitMode,
    #[command(flatten)]
    pub search: SearchSettings,
    /// Write the JSON report here (atomically)
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write report.json, report.md and PNG figures into this folder
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(mut a: FitArgs) -> anyhow::Result<()> {
    super::check_outputs(&[a.json.as_deref()], &[a.out.as_deref()])?;
    let file = match &a.file {
        Some(f) => f.clone(),
        None => {
            if a.scene.polarization.is_none() && a.channels.is_none() {
                a.scene.polarization = Some(crate::model::Channel::Pp);
            }
            PathBuf::from(EXAMPLE_FILE)
        }
    };
    let opts = crate::fit::FitOptions {
        weights: a.weights,
        ..a.search.fit_options()?
    };
    let ds = a.scene.load(&file)?;
    let mut selector = a.scene.selector()?;
    let mut spec = a.model.spec();
    if let Some(ch) = &a.channels {
        if a.scene.polarization.is_some() {
            return Err(InputError(
                "--channels (a joint fit) and --polarization exclude each other".into(),
            )
            .into());
        }
        selector.channels = parse_channels(ch)?;
        if selector.channels.len() > 1 && spec.convention != Convention::Mueller {
            // Joint fits share rho_s and rho_d across channels: only the Mueller-consistent
            // scale makes that meaningful (MODEL.md).
            eprintln!("rrfit: note: a joint fit uses the Mueller-consistent convention");
            spec.convention = Convention::Mueller;
        }
    }
    let scene = ds.select(&selector)?;
    if let Some(note) = &scene.grouping_note {
        eprintln!("rrfit: note: {note}");
    }
    let space = a.model.space()?;
    let opened = a.search.backend.open()?;
    let n_fits = planned_fits(&scene, &space, a.mode);
    if a.model.model.is_comparison() {
        let job = super::compare::Job {
            file: &file,
            scene: &scene,
            convention: spec.convention,
            space: &space,
            opened: &opened,
            opts: &opts,
            fits_per_model: n_fits,
        };
        return super::compare::fit_models(&a, &job);
    }
    let bar = progress_bar(n_fits, a.quiet);
    let mut on_fit = |f: &crate::fit::FitResult| {
        bar.set_message(format!("fit {} delta {:.4}", f.label, f.log_error));
        bar.inc(1);
    };
    let sf = fit_scene(
        &opened.backend(),
        &scene,
        spec,
        &space,
        a.mode,
        &opts,
        &mut on_fit,
    )?;
    bar.finish_and_clear();
    println!(
        "{} ({} model, {} convention; search on {}: {})",
        scene.label(),
        spec.kind,
        spec.convention,
        opened.device(),
        opened.why
    );
    print!("{}", parameter_table(&sf).terminal());
    println!();
    print!("{}", diagnostics_table(&sf).terminal());
    let data_file = file.display().to_string();
    let mut doc = report_json(&data_file, spec, &scene.grouping, &sf);
    doc["backend"] = opened.json();
    let report = serde_json::to_string_pretty(&doc)?;
    if let Some(path) = &a.json {
        write_atomic(path, report.as_bytes())?;
    }
    if let Some(dir) = &a.out {
        write_out(dir, &report, &scene, &sf, spec, &data_file)?;
        eprintln!("wrote the report and figures to {}", dir.display());
    }
    Ok(())
}

/// A progress bar on stderr for runs of several fits; hidden when quiet or for one fit.
pub fn progress_bar(n: usize, quiet: bool) -> ProgressBar {
    if quiet || n < 2 {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(n as u64);
    if let Ok(style) = ProgressStyle::with_template("{bar:30} {pos}/{len} fits {elapsed} {msg}") {
        bar.set_style(style);
    }
    bar
}

/// report.json, report.md and the figures of one scene.
fn write_out(
    dir: &Path,
    report: &str,
    scene: &Scene,
    sf: &SceneFits,
    spec: ModelSpec,
    data_file: &str,
) -> anyhow::Result<()> {
    crate::io::create_folder(dir)?;
    write_atomic(&dir.join("report.json"), report.as_bytes())?;
    let figures = scene_figures(dir, scene, sf, spec)?;
    let mut md = format!(
        "# rrfit report: {}\n\nData: `{data_file}`. Model {}, convention {}.\n\n## Parameters\n\n",
        scene.label(),
        spec.kind,
        spec.convention
    );
    md.push_str(&parameter_table(sf).markdown());
    md.push_str("\n## Diagnostics\n\n");
    md.push_str(&diagnostics_table(sf).markdown());
    md.push_str("\n## Figures\n\n");
    for f in &figures {
        if let Some(name) = f.file_name().and_then(|n| n.to_str()) {
            md.push_str(&format!("![{name}]({name})\n\n"));
        }
    }
    let total: f64 = sf.fits.iter().map(|f| f.time_s).sum();
    md.push_str(&format!(
        "Total fit time {total:.2} s ({} fits), scene {}.\n",
        sf.fits.len(),
        scene_stem(sf)
    ));
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    Ok(())
}
