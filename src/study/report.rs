//! The files of a study: `report.md` (every table, the comparisons with their summaries, the
//! run time), `report.json` (every fit as in `rrfit fit --json`, grouped by material and
//! channel) and the PNG figures in `figures/`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde_json::{Value, json};

use crate::data::Scene;
use crate::fit::{FitResult, SceneFits};
use crate::io::{WriteError, write_atomic};
use crate::model::{Channel, ModelSpec};
use crate::report::figures::{model_curve, scene_figures, scene_stem};
use crate::report::json::report_json;
use crate::report::plot::{PlotError, Series, fit_plot};
use crate::report::tables::{diagnostics_table, parameter_table};

use super::tables::{comparisons, cross_terms_table};
use super::{CrossColumn, Failure, JointFits, SceneStudy, Study, StudyOptions, short};

/// The figures' folder inside the output folder.
pub const FIGURES_DIR: &str = "figures";

/// The steps around [`super::run_study`] that the report's run time names, measured by the
/// caller (loading the files, opening the GPU), and when the whole run started.
#[derive(Clone, Debug)]
pub struct Timing {
    /// When the whole run started; the report's total run time counts from here.
    pub started: Instant,
    /// (name, seconds) of each step, in the order the run-time paragraph lists them.
    pub steps: Vec<(String, f64)>,
}

/// What [`write_study`] wrote.
#[derive(Clone, Debug)]
pub struct Written {
    /// The path of report.md in the output folder.
    pub report_md: PathBuf,
    /// The path of report.json in the output folder.
    pub report_json: PathBuf,
    /// Every PNG figure written, as paths under the output folder's `figures/`.
    pub figures: Vec<PathBuf>,
    /// Figures that could not be drawn (the rest were written).
    pub failures: Vec<Failure>,
    /// The run time from `Timing::started` to the report (figures included).
    pub total_s: f64,
}

/// The figures of one scene, as paths relative to the output folder.
#[derive(Clone, Debug, Default)]
struct SceneFigures {
    /// Per single-channel fit: `scene_figures`' fit, residual and trace plots.
    channels: Vec<(Channel, Vec<PathBuf>)>,
    joint: Vec<PathBuf>,
    /// (caption, path) of each cross-term plot.
    cross: Vec<(String, PathBuf)>,
}

/// Writes the figures, report.md and report.json into `dir` (created if missing).
pub fn write_study(dir: &Path, study: &Study, timing: &Timing) -> Result<Written, WriteError> {
    let write_err = |p: &Path, e: std::io::Error| WriteError {
        path: p.display().to_string(),
        message: e.to_string(),
    };
    let fig_dir = dir.join(FIGURES_DIR);
    std::fs::create_dir_all(&fig_dir).map_err(|e| write_err(&fig_dir, e))?;

    let t_fig = Instant::now();
    let drawn: Vec<(SceneFigures, Vec<Failure>)> = study
        .scenes
        .par_iter()
        .map(|s| draw_scene(&fig_dir, s, study))
        .collect();
    let figures_s = t_fig.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    let mut failures = Vec::new();
    let mut scene_figs = Vec::new();
    for (f, fails) in drawn {
        for (_, ps) in &f.channels {
            figures.extend(ps.iter().cloned());
        }
        figures.extend(f.joint.iter().cloned());
        figures.extend(f.cross.iter().map(|(_, p)| p.clone()));
        failures.extend(fails);
        scene_figs.push(f);
    }
    let mut steps = timing.steps.clone();
    steps.push(("fits and cross terms".into(), study.run_time_s));
    steps.push(("figures".into(), figures_s));
    let total_s = timing.started.elapsed().as_secs_f64();

    let times = RunTimes {
        steps: &steps,
        total_s,
    };
    let md = markdown(study, &scene_figs, &failures, times);
    let report_md = dir.join("report.md");
    write_atomic(&report_md, md.as_bytes())?;
    let js = json_report(study, &scene_figs, &failures, times);
    let text = serde_json::to_string_pretty(&js).map_err(|e| WriteError {
        path: dir.join("report.json").display().to_string(),
        message: e.to_string(),
    })?;
    let report_json = dir.join("report.json");
    write_atomic(&report_json, text.as_bytes())?;
    Ok(Written {
        report_md,
        report_json,
        figures: figures.iter().map(|p| dir.join(p)).collect(),
        failures,
        total_s,
    })
}

fn relative(fig_dir: &Path, p: &Path) -> PathBuf {
    let name = p.file_name().map(PathBuf::from).unwrap_or_default();
    debug_assert!(p.starts_with(fig_dir));
    Path::new(FIGURES_DIR).join(name)
}

fn figure_failure(s: &SceneStudy, what: &str, e: &PlotError) -> Failure {
    Failure {
        data_file: s.data_file.clone(),
        material: Some(s.material.clone()),
        wavelength_um: Some(s.wavelength_um),
        what: Some(format!("figures ({what})")),
        message: e.to_string(),
        input: false,
    }
}

/// Every figure of a scene; one that cannot be drawn is a failure, the others are still drawn.
fn draw_scene(fig_dir: &Path, s: &SceneStudy, study: &Study) -> (SceneFigures, Vec<Failure>) {
    let spec = study.options.spec;
    let mut out = SceneFigures::default();
    let mut failures = Vec::new();
    for sf in &s.fits {
        let Some(&c) = sf.channels.first() else {
            continue;
        };
        let Some(scene) = s.data.get(&c) else {
            continue;
        };
        match scene_figures(fig_dir, scene, sf, spec) {
            Ok(ps) => out
                .channels
                .push((c, ps.iter().map(|p| relative(fig_dir, p)).collect())),
            Err(e) => failures.push(figure_failure(s, c.name(), &e)),
        }
    }
    if let Some(j) = &s.joint {
        match scene_figures(fig_dir, &j.scene, &j.fits, study.options.joint_spec()) {
            Ok(ps) => out.joint = ps.iter().map(|p| relative(fig_dir, p)).collect(),
            Err(e) => failures.push(figure_failure(s, "joint", &e)),
        }
    }
    for col in s.cross.columns.iter().filter(|c| c.source != c.target) {
        let Some(sf) = s.channel_fits(col.source) else {
            continue;
        };
        let caption = format!("{} on {} data", col.source, col.target);
        match cross_plot(fig_dir, s, sf, col, spec) {
            Ok(Some(p)) => out.cross.push((caption, relative(fig_dir, &p))),
            Ok(None) => {}
            Err(e) => failures.push(figure_failure(s, &caption, &e)),
        }
    }
    (out, failures)
}

/// The data of the target channel with the model curves of the source's parameters: per-angle
/// fits solid, the 'all' fit dashed (the thesis' Figures 4-30).
fn cross_plot(
    fig_dir: &Path,
    s: &SceneStudy,
    sf: &SceneFits,
    col: &CrossColumn,
    spec: ModelSpec,
) -> Result<Option<PathBuf>, PlotError> {
    let Some(scene) = s.data.get(&col.target) else {
        return Ok(None);
    };
    let all = sf.all_fit();
    let (mut data, mut solid, mut dashed) = (Vec::new(), Vec::new(), Vec::new());
    // One series per incidence group (a bin's curves at its centre).
    for g in scene.groups() {
        let (ti, a) = (g.angle_deg(), &g.label);
        data.push(Series {
            label: format!("{} data θi = {a}°", col.target),
            theta_i_deg: ti,
            points: g
                .points
                .iter()
                .map(|&k| (scene.points[k].theta_s_deg, scene.points[k].brdf))
                .collect(),
        });
        let per_angle = sf.fits.iter().find(|f| f.label == g.label);
        if let Some(f) = per_angle {
            solid.push(model_curve(
                spec,
                &f.params,
                col.target,
                ti,
                format!("{} fit {a}°", col.source),
            ));
        }
        if let Some(f) = all {
            dashed.push(model_curve(
                spec,
                &f.params,
                col.target,
                ti,
                format!("{} 'all' fit {a}°", col.source),
            ));
        }
    }
    let title = format!(
        "{} {} um: {} parameters on {} data",
        s.material, s.wavelength_um, col.source, col.target
    );
    let path = fig_dir.join(format!("{}_on_{}.png", scene_stem(sf), short(col.target)));
    fit_plot(&path, &title, &data, &solid, &dashed)?;
    Ok(Some(path))
}

/// "2^18": the candidates of a search, rounded up to a power of two as the search does.
fn candidates_text(n: u64) -> String {
    let n = n.next_power_of_two();
    format!("2^{}", n.trailing_zeros())
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// The run-time paragraph: total, steps, time per fit.
fn run_time_text(study: &Study, run: RunTimes) -> String {
    let fits: Vec<&FitResult> = study.fit_results().collect();
    let times: Vec<f64> = fits.iter().map(|f| f.time_s).collect();
    let per_angle: Vec<f64> = fits
        .iter()
        .filter(|f| !f.is_all())
        .map(|f| f.time_s)
        .collect();
    let all: Vec<f64> = fits
        .iter()
        .filter(|f| f.is_all())
        .map(|f| f.time_s)
        .collect();
    let steps = run
        .steps
        .iter()
        .map(|(n, t)| format!("{n} {t:.2} s"))
        .collect::<Vec<_>>()
        .join(", ");
    let mut s = format!("Run time: {:.1} s in total ({steps}).", run.total_s);
    if let Some(m) = mean(&times) {
        let lo = times.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = times.iter().copied().fold(0.0, f64::max);
        s.push_str(&format!(
            " {} fits took {:.1} s: {m:.3} s per fit on average (min {lo:.3} s, max {hi:.3} s",
            fits.len(),
            study.fit_time_s
        ));
        if let (Some(a), Some(b)) = (mean(&per_angle), mean(&all)) {
            s.push_str(&format!("; per-angle fits {a:.3} s, 'all' fits {b:.3} s"));
        }
        s.push_str(").");
    }
    if let Some(r) = study.fits_per_s() {
        s.push_str(&format!(" {r:.1} fits per second of wall time"));
        if study.options.fit.side_by_side {
            s.push_str(
                " (a scene's fits run side by side, each fit's time with its share of the machine)",
            );
        }
        s.push('.');
    }
    s
}

fn md_escape(s: &str) -> String {
    s.replace('|', "\\|")
}

fn image(md: &mut String, caption: &str, p: &Path) {
    md.push_str(&format!("![{caption}]({})\n\n", p.display()));
}

fn links(md: &mut String, ps: &[PathBuf]) {
    let l: Vec<String> = ps
        .iter()
        .filter(|p| !p.to_string_lossy().ends_with("_fit.png"))
        .map(|p| {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy())
                .unwrap_or_default();
            let kind = if name.ends_with("_trace.png") {
                "error against run time"
            } else {
                "residuals"
            };
            format!("[{kind}]({})", p.display())
        })
        .collect();
    if !l.is_empty() {
        md.push_str(&format!("Also: {}.\n\n", l.join(", ")));
    }
}

fn fits_section(md: &mut String, sf: &SceneFits, figs: &[PathBuf], what: &str) {
    md.push_str(&parameter_table(sf).markdown());
    md.push_str("\nStandard errors and diagnostics:\n\n");
    md.push_str(&diagnostics_table(sf).markdown());
    md.push('\n');
    for p in figs
        .iter()
        .filter(|p| p.to_string_lossy().ends_with("_fit.png"))
    {
        image(md, what, p);
    }
    links(md, figs);
}

/// The step times and total that the run-time paragraph and report.json's "time" give.
#[derive(Clone, Copy, Debug)]
struct RunTimes<'a> {
    /// (name, seconds) of each step, in the order they are listed.
    steps: &'a [(String, f64)],
    /// Seconds from the start of the run to the report.
    total_s: f64,
}

/// One scene with its index in the study (for `--models`) and its figures.
#[derive(Clone, Copy, Debug)]
struct SceneReport<'a> {
    /// The scene's index in `study.scenes` (and in `study.models`).
    index: usize,
    scene: &'a SceneStudy,
    figs: &'a SceneFigures,
}

/// Each scene of the study paired with its figures, in the study's order.
fn scene_reports<'a>(
    study: &'a Study,
    figs: &'a [SceneFigures],
) -> impl Iterator<Item = SceneReport<'a>> {
    study
        .scenes
        .iter()
        .zip(figs)
        .enumerate()
        .map(|(index, (scene, figs))| SceneReport { index, scene, figs })
}

/// report.md: the run's summary, failures and notes, the comparisons across materials, then
/// one section per scene.
fn markdown(
    study: &Study,
    figs: &[SceneFigures],
    figure_failures: &[Failure],
    times: RunTimes,
) -> String {
    let mut md = String::from("# rrfit study\n\n");
    incomplete_section(&mut md, study);
    summary_section(&mut md, study, times);
    let failures: Vec<&Failure> = study.failures.iter().chain(figure_failures).collect();
    failures_section(&mut md, &failures);
    notes_section(&mut md, &study.notes);
    comparisons_section(&mut md, study);
    for r in scene_reports(study, figs) {
        scene_section(&mut md, study, r);
    }
    md
}

/// The paragraphs under the title: data files, options, backscatter, materials, run time.
fn summary_section(md: &mut String, study: &Study, times: RunTimes) {
    let files = study
        .files
        .iter()
        .map(|f| format!("`{f}`"))
        .collect::<Vec<_>>()
        .join(", ");
    md.push_str(&format!("Data: {files}.\n\n"));
    md.push_str(&options_text(study));
    md.push_str(&backscatter_text(&study.options));
    md.push_str(&format!(
        "{} {}; a material at one wavelength counts as one material, as in the thesis \
         (PNT 65 LWIR and PNT 65 MWIR are two).\n\n",
        study.scenes.len(),
        if study.scenes.len() == 1 {
            "material"
        } else {
            "materials"
        }
    ));
    md.push_str(&run_time_text(study, times));
    md.push_str("\n\n");
}

/// The options paragraph: model, conventions, channels, the search and where it ran.
fn options_text(study: &Study) -> String {
    let o = &study.options;
    let chs = o.channels.iter().map(|c| c.name()).collect::<Vec<_>>();
    format!(
        "Model {}; single-channel fits and cross terms in the {} convention{}. Channels \
         fitted: {}, each alone{}; per-angle and 'all' fits. Each fit: {} candidates \
         (seed {}), Levenberg-Marquardt from the top {}; search on {}.\n\n",
        o.spec.kind,
        o.spec.convention,
        if o.channels.len() > 1 {
            ", joint fits in the Mueller-consistent convention"
        } else {
            ""
        },
        fitted_channels_text(o),
        if o.channels.len() > 1 {
            format!(" and jointly ({})", chs.join("+"))
        } else {
            String::new()
        },
        candidates_text(o.fit.candidates),
        o.fit.seed,
        o.fit.top_k,
        study.search_on
    )
}

/// Which fits drop backscatter (`--truncate-backscatter`), or that every fit keeps it.
fn backscatter_text(o: &StudyOptions) -> String {
    if o.truncate.is_empty() {
        return "Backscatter kept in every fit (no `--truncate-backscatter`).\n\n".into();
    }
    format!(
        "Backscatter (theta_s <= 0) dropped for: {}.\n\n",
        o.truncate
            .iter()
            .map(|t| format!("`{t}`"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// The table of what failed (files, fits, figures); nothing when all went well.
fn failures_section(md: &mut String, failures: &[&Failure]) {
    if failures.is_empty() {
        return;
    }
    md.push_str(&format!("## Failures ({})\n\n", failures.len()));
    md.push_str("The rest of the study went on without these.\n\n");
    md.push_str("| file | material | λ (um) | fit | error |\n| --- | --- | --- | --- | --- |\n");
    for f in failures {
        md.push_str(&format!(
            "| `{}` | {} | {} | {} | {} |\n",
            f.data_file,
            f.material.as_deref().map_or("-".into(), md_escape),
            f.wavelength_um.map_or("-".into(), |w| w.to_string()),
            f.what.as_deref().unwrap_or("whole file"),
            md_escape(&f.message)
        ));
    }
    md.push('\n');
}

/// The study's notes as a list; nothing when it has none.
fn notes_section(md: &mut String, notes: &[String]) {
    if notes.is_empty() {
        return;
    }
    md.push_str("## Notes\n\n");
    for n in notes {
        md.push_str(&format!("- {n}\n"));
    }
    md.push('\n');
}

/// The comparison tables across materials, each under its title and summary.
fn comparisons_section(md: &mut String, study: &Study) {
    md.push_str("## Comparison across materials\n\n");
    let comps = comparisons(study);
    if comps.is_empty() {
        md.push_str("No fit succeeded: nothing to compare.\n\n");
    }
    for c in &comps {
        md.push_str(&format!("### {}\n\n**{}.**\n\n", c.title, c.summary));
        md.push_str(&c.table.markdown());
        md.push('\n');
    }
}

/// One scene: its data and notes, each channel's fits, the cross terms, the joint fit and
/// the other models' fits.
fn scene_section(md: &mut String, study: &Study, r: SceneReport) {
    scene_intro(md, study, r.scene);
    channel_fits_sections(md, r);
    cross_terms_section(md, r);
    if let Some(j) = &r.scene.joint {
        joint_section(md, r, j);
    }
    other_models_section(md, study, r.index);
}

/// The scene's heading, its channels with data, its notes and, where the study's searches
/// ran on more than one backend, where this scene's ran.
fn scene_intro(md: &mut String, study: &Study, s: &SceneStudy) {
    md.push_str(&format!(
        "## {}, {} um\n\nData: `{}`; channels with data: {}.\n\n",
        md_escape(&s.material),
        s.wavelength_um,
        s.data_file,
        channels_with_data_text(s)
    ));
    for n in &s.notes {
        md.push_str(&format!("- {n}\n"));
    }
    if !s.notes.is_empty() {
        md.push('\n');
    }
    if study.mixed_backends() {
        let on: Vec<String> = s
            .search_on
            .iter()
            .map(|(w, b)| format!("{w} on {b}"))
            .collect();
        md.push_str(&format!("Searches: {}.\n\n", on.join(", ")));
    }
}

/// "ss (theta_i 20, 40), theta_s > 0 only, pp (theta_i 20, 40)": each channel with data, its
/// incidence groups and whether its backscatter is dropped.
fn channels_with_data_text(s: &SceneStudy) -> String {
    s.data
        .iter()
        .map(|(c, sc)| {
            let mut t = format!("{c} (theta_i {})", group_list(sc));
            if sc.truncate_backscatter {
                t.push_str(", theta_s > 0 only");
            }
            t
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Per single-channel fit of the scene: its tables and its figures.
fn channel_fits_sections(md: &mut String, r: SceneReport) {
    for sf in &r.scene.fits {
        let Some(&c) = sf.channels.first() else {
            continue;
        };
        md.push_str(&format!("### {c} parameters\n\n"));
        let ps = r
            .figs
            .channels
            .iter()
            .find(|(x, _)| *x == c)
            .map(|(_, p)| p.as_slice())
            .unwrap_or_default();
        fits_section(md, sf, ps, &format!("{} {c} fits", r.scene.label()));
    }
}

/// The scene's cross-terms table and plots; nothing when it has no cross terms.
fn cross_terms_section(md: &mut String, r: SceneReport) {
    if r.scene.cross.columns.is_empty() {
        return;
    }
    md.push_str("### Cross terms\n\n");
    md.push_str(&cross_terms_table(&r.scene.cross).markdown());
    md.push('\n');
    for (caption, p) in &r.figs.cross {
        image(md, &format!("{}: {caption}", r.scene.label()), p);
    }
}

/// The scene's joint fit: the 'all' error on each channel alone, its tables and figures.
fn joint_section(md: &mut String, r: SceneReport, j: &JointFits) {
    let names = j
        .fits
        .channels
        .iter()
        .map(|c| c.name())
        .collect::<Vec<_>>()
        .join("+");
    md.push_str(&format!(
        "### Joint fit {names} (Mueller-consistent convention)\n\n"
    ));
    let per: Vec<String> = j
        .all_by_channel
        .iter()
        .map(|(c, d)| format!("{c} {d:.4}"))
        .collect();
    if !per.is_empty() {
        md.push_str(&format!(
            "The 'all' parameters on each channel alone: {}.\n\n",
            per.join(", ")
        ));
    }
    let what = format!("{} joint fit", r.scene.label());
    fits_section(md, &j.fits, &r.figs.joint, &what);
}

/// An interrupted study's warning and the list of what it did not fit.
fn incomplete_section(md: &mut String, study: &Study) {
    if study.complete() {
        return;
    }
    let fits: usize = study.missing.iter().map(|m| m.fits).sum();
    md.push_str(&format!(
        "**Incomplete: the study was interrupted.** {} fits are reported; {} fits in {} \
         units were not made (listed below). `rrfit study` with the same files and options \
         and `--resume DIR` goes on from here.\n\n## Missing fits\n\n\
         | file | material | λ (um) | fit | fits |\n| --- | --- | --- | --- | --- |\n",
        study.n_fits,
        fits,
        study.missing.len()
    ));
    for m in &study.missing {
        md.push_str(&format!(
            "| `{}` | {} | {} | {} | {} |\n",
            m.data_file,
            md_escape(&m.material),
            m.wavelength_um,
            m.what,
            m.fits
        ));
    }
    md.push('\n');
}

/// Marks a unit's report (`report_json`) and each of its fits with where the searches ran.
fn with_search_on(mut doc: Value, on: Option<&String>) -> Value {
    let Some(on) = on else {
        return doc;
    };
    if let Some(fits) = doc.get_mut("fits").and_then(Value::as_array_mut) {
        for f in fits.iter_mut().filter_map(Value::as_object_mut) {
            f.insert("search_on".into(), json!(on));
        }
    }
    if let Some(d) = doc.as_object_mut() {
        d.insert("search_on".into(), json!(on));
    }
    doc
}

/// The labels of a scene's incidence groups, "0.001, 15, 30" or "0-10, 10-20".
fn group_list(scene: &Scene) -> String {
    scene
        .groups()
        .iter()
        .map(|g| g.label.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The other models' fits of scene `i` (`--models`): their tables, without figures.
fn other_models_section(md: &mut String, study: &Study, i: usize) {
    for (m, sf) in study.models.scene(i) {
        let Some(&c) = sf.channels.first() else {
            continue;
        };
        md.push_str(&format!("### {c} parameters, model {m}\n\n"));
        fits_section(md, sf, &[], "");
    }
}

/// report.json: the study's options and run time, the comparisons, each scene's reports and
/// the failures.
fn json_report(
    study: &Study,
    figs: &[SceneFigures],
    figure_failures: &[Failure],
    times: RunTimes,
) -> Value {
    let o = &study.options;
    let scenes: Vec<Value> = scene_reports(study, figs)
        .map(|r| scene_json(study, r))
        .collect();
    let failures: Vec<&Failure> = study.failures.iter().chain(figure_failures).collect();
    let comparisons: Vec<Value> = comparisons(study)
        .iter()
        .map(|c| json!({"title": c.title, "summary": c.summary}))
        .collect();
    json!({
        "rrfit_version": env!("CARGO_PKG_VERSION"),
        "command": "study",
        "files": study.files,
        "model": o.spec.kind,
        "models": study.models.models,
        "convention": o.spec.convention,
        "joint_convention": o.joint_spec().convention,
        "channels": o.channels,
        "candidates": o.fit.candidates,
        "top_k": o.fit.top_k,
        "seed": o.fit.seed,
        "search_on": study.search_on,
        "complete": study.complete(),
        "missing": study.missing,
        "truncate_backscatter": o.truncate.iter().map(|t| t.to_string()).collect::<Vec<_>>(),
        "time": time_json(study, times),
        "comparisons": comparisons,
        "scenes": scenes,
        "failures": failures,
        "notes": study.notes,
    })
}

/// report.json's "time": the total and the steps, the number of fits and their times.
fn time_json(study: &Study, times: RunTimes) -> Value {
    let fits: Vec<&FitResult> = study.fit_results().collect();
    let fit_times: Vec<f64> = fits.iter().map(|f| f.time_s).collect();
    json!({
        "total_s": times.total_s,
        "steps_s": times.steps.iter().map(|(n, t)| (n.clone(), json!(t))).collect::<serde_json::Map<_, _>>(),
        "n_fits": fits.len(),
        "fit_time_s": study.fit_time_s,
        "mean_fit_s": mean(&fit_times),
        "fits_made": study.fits_made,
        "fits_per_s": study.fits_per_s(),
        "side_by_side": study.options.fit.side_by_side,
    })
}

/// One scene in report.json: its single-channel, joint and other models' reports, the cross
/// terms, its notes and its figures.
fn scene_json(study: &Study, r: SceneReport) -> Value {
    let o = &study.options;
    let s = r.scene;
    json!({
        "models": other_models_json(study, r),
        "data_file": s.data_file,
        "material": s.material,
        "wavelength_um": s.wavelength_um,
        "channels": channels_json(s, o.spec),
        "joint": joint_json(s, o.joint_spec()),
        "joint_all_log_error_by_channel": joint_by_channel_json(s),
        "cross_terms": s.cross,
        "notes": s.notes,
        "figures": figure_paths(r.figs),
    })
}

/// Each single-channel fit's report (as `rrfit fit --json`), by channel name.
fn channels_json(s: &SceneStudy, spec: ModelSpec) -> serde_json::Map<String, Value> {
    s.fits
        .iter()
        .filter_map(|sf| {
            let c = sf.channels.first()?;
            let grouping = &s.data.get(c)?.grouping;
            let doc = report_json(&s.data_file, spec, grouping, sf);
            let on = s.search_on.get(c.name());
            Some((c.name().to_string(), with_search_on(doc, on)))
        })
        .collect()
}

/// The joint fit's report, in the joint (Mueller-consistent) spec; None without a joint fit.
fn joint_json(s: &SceneStudy, joint_spec: ModelSpec) -> Option<Value> {
    s.joint.as_ref().map(|j| {
        let doc = report_json(&s.data_file, joint_spec, &j.scene.grouping, &j.fits);
        let names: Vec<&str> = j.scene.channels.iter().map(|c| c.name()).collect();
        with_search_on(doc, s.search_on.get(&names.join("+")))
    })
}

/// The joint 'all' parameters' error on each channel alone, by channel name.
fn joint_by_channel_json(s: &SceneStudy) -> serde_json::Map<String, Value> {
    s.joint
        .iter()
        .flat_map(|j| j.all_by_channel.iter())
        .map(|(c, d)| (c.name().to_string(), json!(d)))
        .collect()
}

/// Every figure of the scene as a path under the output folder, sorted.
fn figure_paths(f: &SceneFigures) -> Vec<String> {
    let mut paths: Vec<String> = f
        .channels
        .iter()
        .flat_map(|(_, p)| p.iter())
        .chain(&f.joint)
        .chain(f.cross.iter().map(|(_, p)| p))
        .map(|p| p.display().to_string())
        .collect();
    paths.sort();
    paths
}

/// With `--models`: the other models' single-channel reports, by model and channel. A model
/// gets its (possibly empty) object even when a fit has no channel.
fn other_models_json(study: &Study, r: SceneReport) -> serde_json::Map<String, Value> {
    let s = r.scene;
    let mut models = serde_json::Map::new();
    for (m, sf) in study.models.scene(r.index) {
        let spec = ModelSpec {
            kind: *m,
            convention: study.options.spec.convention,
        };
        if let (Some(c), Value::Object(by)) = (
            sf.channels.first(),
            models.entry(m.name()).or_insert_with(|| json!({})),
        ) {
            let grouping = s
                .data
                .get(c)
                .map(|d| d.grouping.clone())
                .unwrap_or_default();
            let doc = report_json(&s.data_file, spec, &grouping, sf);
            let on = s.search_on.get(&format!("{c} ({m})"));
            by.insert(c.name().into(), with_search_on(doc, on));
        }
    }
    models
}

/// "ss, pp" and, where the study adds them, "(and sp, ps where the data hold them out of
/// plane)".
fn fitted_channels_text(o: &StudyOptions) -> String {
    let mut t = o
        .channels
        .iter()
        .map(|c| c.name())
        .collect::<Vec<_>>()
        .join(", ");
    if o.cross_out_of_plane {
        t.push_str(" (and sp, ps where the data hold them out of plane)");
    }
    t
}
