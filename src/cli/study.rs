//! `rrfit study`: every material, wavelength, channel and cross term of the files in one run,
//! on one GPU context, with report.md, report.json and figures (`crate::study`).

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::InputError;
use super::args::{ModelArgs, SearchSettings, parse_channels};
use super::fit::progress_bar;
use crate::data::{LoadOptions, distinct_sorted, plural, same_wavelength};
use crate::fit::FitOptions;
use crate::report::compare::ModelList;
use crate::study::compare::{fit_other_models_with, planned_fits};
use crate::study::report::{Timing, Written, write_study};
use crate::study::resume::{self, Checkpoint, Control};
use crate::study::tables::comparisons;
use crate::study::{
    Inputs, Progress, Study, StudyOptions, Truncation, load_inputs_with, plan_study, run_study_with,
};

#[derive(Args, Debug)]
pub struct StudyArgs {
    /// Data files; every material and wavelength in them is fitted
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// Channels to fit, each alone; several also give one joint fit over them (Mueller-consistent).
    /// Default: ss,pp, and sp and ps each alone where a file has out-of-plane rows of them
    #[arg(long, value_name = "CH,CH,...")]
    pub channels: Option<String>,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Compare models: fit every single-channel scene with each, e.g. rr,classic (the first is
    /// the study's model, as --model; adds a comparison table per channel)
    #[arg(long, value_name = "MODEL,...", conflicts_with = "model")]
    pub models: Option<ModelList>,
    /// Drop rows with theta_s <= 0 for these: MATERIAL:CHANNEL or MATERIAL (every channel),
    /// comma-separated, e.g. "PNT 65 NIR:ss,PNT 65 VIS" (may be repeated)
    #[arg(long, value_name = "MATERIAL:CHANNEL,...")]
    pub truncate_backscatter: Vec<String>,
    // The search and refinement of every fit (the same seed for every fit).
    #[command(flatten)]
    pub search: SearchSettings,
    /// Output folder for report.md, report.json, figures/ and resume.json (created if missing)
    #[arg(long, value_name = "DIR", default_value = "rrfit-study")]
    pub out: PathBuf,
    /// The material label of the rows of files in NIST's Mueller layout (default: each file's
    /// name)
    #[arg(long)]
    pub material: Option<String>,
    /// Skip (and count) rows of a Mueller file whose matrix is not physical, instead of
    /// rejecting the file
    #[arg(long)]
    pub skip_bad: bool,
    /// Go on from an interrupted study in DIR (its resume.json), writing there: the same files
    /// and options as the interrupted run; its finished fits are kept, the rest are made
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// No progress bar
    #[arg(long)]
    pub quiet: bool,
}

/// A line on stderr above the progress bar (a hidden bar, `--quiet`, prints nothing itself).
fn say(bar: &indicatif::ProgressBar, line: impl AsRef<str>) {
    if bar.is_hidden() {
        eprintln!("{}", line.as_ref());
    } else {
        bar.println(line);
    }
}

pub fn run(mut a: StudyArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    if let Some(dir) = &a.resume {
        a.out = dir.clone();
    }
    super::check_outputs(&[], &[Some(&a.out)])?;
    let opts = study_options(&a)?;
    let inputs = load_study_inputs(&a)?;
    let plan = plan_study(&inputs, &opts).map_err(|e| InputError(e.to_string()))?;
    let load_s = started.elapsed().as_secs_f64();
    let t_open = Instant::now();
    let opened = a.search.backend.open()?;
    let open_s = t_open.elapsed().as_secs_f64();

    let models = a.models.as_ref().map(|m| m.0.clone()).unwrap_or_default();
    let fingerprint = resume::fingerprint(&a.files, &load_options(&a), &opts, &models);
    let checkpoint = match &a.resume {
        Some(dir) => Checkpoint::load(dir, &fingerprint).map_err(|e| InputError(e.to_string()))?,
        None => Checkpoint::new(fingerprint),
    };
    crate::io::create_folder(&a.out)?;
    let stop = super::interrupt::install()?;

    let extra = planned_fits(&plan, opts.spec.kind, &models);
    let bar = progress_bar(plan.n_fits() + extra, a.quiet);
    let mut announced = false;
    let mut on_progress = |p: Progress<'_>| {
        match p {
            Progress::Fit { scene, fit } => {
                bar.set_message(format!("{scene} {} delta {:.4}", fit.label, fit.log_error));
                bar.inc(1);
            }
            Progress::Skipped { scene, fits } => {
                say(&bar, format!("rrfit: warning: a fit of {scene} failed"));
                bar.inc(fits as u64);
            }
        }
        if !announced && stop.load(std::sync::atomic::Ordering::SeqCst) {
            announced = true;
            say(
                &bar,
                "rrfit: interrupted: finishing the fits in progress, then writing the report \
                 (interrupt again to stop at once)",
            );
        }
    };
    let out = a.out.clone();
    let mut on_unit = |cp: &Checkpoint| {
        if let Err(e) = cp.save(&out) {
            say(
                &bar,
                format!("rrfit: warning: {e}; --resume will redo these fits"),
            );
        }
    };
    let mut on_warning = |w: &str| say(&bar, format!("rrfit: warning: {w}"));
    let mut control = Control::new(&mut on_unit, &mut on_warning);
    control.stop = Some(stop.as_ref());
    control.checkpoint = checkpoint;
    control.lose_device_after = resume::lose_device_after_from_env();
    let backend = opened.backend();
    let mut study = run_study_with(&backend, plan, &opts, &mut on_progress, &mut control);
    let t_models = Instant::now();
    if models.len() > 1 {
        fit_other_models_with(
            &backend,
            &mut study,
            &models,
            &mut on_progress,
            &mut control,
        );
    }
    let models_s = t_models.elapsed().as_secs_f64();
    let lost = control.lost.clone();
    drop(control);
    bar.finish_and_clear();
    note_backend(&mut study, &opened.why, lost);
    let mut timing = Timing {
        started,
        steps: vec![
            ("loading".into(), load_s),
            (
                if opened.gpu.is_some() {
                    "opening the GPU"
                } else {
                    "CPU search"
                }
                .into(),
                open_s,
            ),
        ],
    };
    if models.len() > 1 {
        timing.steps.push(("other models' fits".into(), models_s));
    }
    let written = write_study(&a.out, &study, &timing)?;
    if !study.complete() {
        let fits: usize = study.missing.iter().map(|m| m.fits).sum();
        return Err(super::Interrupted(format!(
            "interrupted: {} fits done, {fits} not made; {} is marked incomplete and \
             `--resume {}` (with the same files and options) goes on from it",
            study.n_fits,
            written.report_md.display(),
            a.out.display()
        ))
        .into());
    }
    print_summary(&study, &written);
    report_failures(&study, &written)
}

/// The options of the study's fits from its arguments.
fn study_options(a: &StudyArgs) -> anyhow::Result<StudyOptions> {
    let mut truncate = Vec::new();
    for t in &a.truncate_backscatter {
        for x in Truncation::parse_list(t).map_err(|e| InputError(e.to_string()))? {
            if !truncate.contains(&x) {
                truncate.push(x);
            }
        }
    }
    let mut spec = a.model.spec();
    if let Some(m) = &a.models {
        spec.kind = m.first();
    }
    Ok(StudyOptions {
        channels: parse_channels(a.channels.as_deref().unwrap_or("ss,pp"))?,
        spec,
        space: a.model.space()?,
        // A study's fits are many: its throughput, not each fit's own time, is what counts.
        fit: FitOptions {
            side_by_side: true,
            ..a.search.fit_options()?
        },
        truncate,
        cross_out_of_plane: a.channels.is_none(),
    })
}

/// Loads the files, saying on stderr which rows were skipped and which files failed; an error
/// when none loads.
/// How the study's files are loaded (`--material`, `--skip-bad`).
fn load_options(a: &StudyArgs) -> LoadOptions {
    LoadOptions {
        material: a.material.clone(),
        skip_bad: a.skip_bad,
    }
}

fn load_study_inputs(a: &StudyArgs) -> anyhow::Result<Inputs> {
    let inputs = load_inputs_with(&a.files, &load_options(a));
    for note in &inputs.notes {
        eprintln!("rrfit: note: {note}");
    }
    for f in &inputs.failures {
        eprintln!("rrfit: warning: {}; going on without this file", f.message);
    }
    if inputs.datasets.is_empty() {
        return Err(InputError("no data file could be loaded".into()).into());
    }
    Ok(inputs)
}

/// Adds why the backend was chosen to `search_on`, and a note where the GPU device was lost.
fn note_backend(study: &mut Study, why: &str, lost: Option<String>) {
    study.search_on = format!("{} ({why})", study.search_on);
    if let Some(e) = lost {
        study
            .search_on
            .push_str("; the CPU twin after the device was lost");
        study.notes.push(format!(
            "The GPU device was lost during the study ({e}); the fits after it ran on the CPU \
             twin (`search_on` of each fit says where it ran)."
        ));
    }
}

/// "7 scenes (4 materials, 7 wavelengths)": a scene is a material at one wavelength.
fn scene_count(study: &Study) -> String {
    let mut materials: Vec<&str> = study.scenes.iter().map(|s| s.material.as_str()).collect();
    materials.sort_unstable();
    materials.dedup();
    let wavelengths = distinct_sorted(
        study.scenes.iter().map(|s| s.wavelength_um),
        same_wavelength,
    );
    format!(
        "{} ({}, {})",
        plural(study.scenes.len(), "scene", "scenes"),
        plural(materials.len(), "material", "materials"),
        plural(wavelengths.len(), "wavelength", "wavelengths")
    )
}

/// The terminal summary: the fit count and time, and the comparisons across materials.
fn print_summary(study: &Study, written: &Written) {
    println!(
        "rrfit study: {}, {} fits in {:.1} s ({:.1} fits/s; search on {})",
        scene_count(study),
        study.n_fits,
        written.total_s,
        study.fits_per_s().unwrap_or(0.0),
        study.search_on
    );
    for c in comparisons(study) {
        println!("\n{}\n  {}.", c.title, c.summary);
        print!("{}", c.table.terminal());
    }
    eprintln!(
        "wrote {}, {} and {} figures",
        written.report_md.display(),
        written.report_json.display(),
        written.figures.len()
    );
}

/// Lists the failures on stderr; an error (of the input where every failure is) when any.
fn report_failures(study: &Study, written: &Written) -> anyhow::Result<()> {
    let failures: Vec<_> = study.failures.iter().chain(&written.failures).collect();
    if failures.is_empty() {
        return Ok(());
    }
    for f in &failures {
        let what = match (&f.material, &f.what) {
            (Some(m), Some(w)) => format!(
                "{m} {} um {w}: ",
                f.wavelength_um.map_or("-".into(), |x| x.to_string())
            ),
            _ => String::new(),
        };
        eprintln!("rrfit: failed: {what}{}", f.message);
    }
    let msg = format!(
        "the study finished with {} failure{} (listed in {}); the rest is reported",
        failures.len(),
        if failures.len() == 1 { "" } else { "s" },
        written.report_md.display()
    );
    if failures.iter().all(|f| f.input) {
        Err(InputError(msg).into())
    } else {
        Err(anyhow::anyhow!(msg))
    }
}
