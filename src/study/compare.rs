//! `rrfit study --models rr,classic,...`: every single-channel fit of the study made again with
//! each other model (the same convention, bounds, seed and options, `fit::fit_scene` as the
//! study's own fits), and per channel a table across materials of each model's 'all' error with
//! a summary line per pair of models ("classic has lower 'all' error than rr for 3 of 7
//! materials on pp"). The study's own model is the first of the list; its fits are not repeated.

use crate::fit::{FitMode, FitResult, SceneFits};
use crate::model::{Channel, ModelKind, ModelSpec};
use crate::report::compare::{best_cell, bounds_cell, delta_cell, least};
use crate::report::tables::Table;
use crate::search::Backend;

use super::resume::{Checkpoint, Control, Unit, UnitKey};
use super::tables::Comparison;
use super::{Progress, Study, StudyPlan};

/// The models of a study's comparison and the other models' fits.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModelComparison {
    /// The models compared, the study's own first; empty when no comparison was asked for.
    pub models: Vec<ModelKind>,
    /// Per scene of the study (in its order): the other models' single-channel fits.
    pub fits: Vec<Vec<(ModelKind, SceneFits)>>,
}

impl ModelComparison {
    /// The other models' fits of scene `i` of the study.
    pub fn scene(&self, i: usize) -> &[(ModelKind, SceneFits)] {
        self.fits.get(i).map_or(&[], Vec::as_slice)
    }
}

/// The models of `models` other than the study's own, in order.
fn others(study_model: ModelKind, models: &[ModelKind]) -> Vec<ModelKind> {
    models
        .iter()
        .copied()
        .filter(|&m| m != study_model)
        .collect()
}

/// How many fits `fit_other_models` will run for the plan (for the progress bar).
pub fn planned_fits(plan: &StudyPlan, study_model: ModelKind, models: &[ModelKind]) -> usize {
    let per_model: usize = plan
        .scenes
        .iter()
        .flat_map(|p| {
            p.fitted
                .iter()
                .filter_map(|c| p.data.get(c))
                .map(|s| crate::fit::planned_fits(s, &p.space, FitMode::Both))
        })
        .sum();
    per_model * others(study_model, models).len()
}

/// Fits every fitted channel of every scene with each model of `models` other than the
/// study's own, on `backend`; the results go into `study.models`, failures into
/// `study.failures` (the rest goes on).
pub fn fit_other_models(
    backend: &Backend<'_>,
    study: &mut Study,
    models: &[ModelKind],
    progress: &mut dyn FnMut(Progress<'_>),
) {
    let (mut on_unit, mut on_warning) = (|_: &Checkpoint| {}, |_: &str| {});
    let mut control = Control::new(&mut on_unit, &mut on_warning);
    fit_other_models_with(backend, study, models, progress, &mut control);
}

/// [`fit_other_models`] under `control` (resume, stop, device loss: `super::resume`); the
/// units not started are added to `study.missing`.
pub fn fit_other_models_with(
    backend: &Backend<'_>,
    study: &mut Study,
    models: &[ModelKind],
    progress: &mut dyn FnMut(Progress<'_>),
    control: &mut Control<'_>,
) {
    let t0 = std::time::Instant::now();
    let opts = study.options.clone();
    let missing_before = control.missing.len();
    let mut all = Vec::new();
    for s in &mut study.scenes {
        let mut fits = Vec::new();
        for m in others(opts.spec.kind, models) {
            let spec = ModelSpec {
                kind: m,
                convention: opts.spec.convention,
            };
            for &c in &s.fitted {
                let Some(scene) = s.data.get(&c) else {
                    continue;
                };
                let what = format!("{c} ({m})");
                let unit = Unit {
                    key: UnitKey {
                        data_file: s.data_file.clone(),
                        material: s.material.clone(),
                        wavelength_um: s.wavelength_um,
                        channels: scene.channels.clone(),
                        model: m,
                    },
                    scene,
                    spec,
                    label: format!("{} {what}", s.label()),
                    what: what.clone(),
                };
                if let Some(done) =
                    control.run_unit(backend, &unit, &opts, &mut study.failures, progress)
                {
                    s.search_on.insert(what, done.search_on);
                    fits.push((m, done.fits));
                }
            }
        }
        all.push(fits);
    }
    study
        .missing
        .extend(control.missing[missing_before..].iter().cloned());
    study.models = ModelComparison {
        models: models.to_vec(),
        fits: all,
    };
    study.n_fits = study.fit_results().count() + other_fits(study).count();
    study.fit_time_s = study.fit_results().map(|f| f.time_s).sum::<f64>()
        + other_fits(study).map(|f| f.time_s).sum::<f64>();
    study.fits_made = study.n_fits - control.fits_resumed;
    study.run_time_s += t0.elapsed().as_secs_f64();
}

/// Every fit of the other models.
pub fn other_fits(study: &Study) -> impl Iterator<Item = &FitResult> {
    study
        .models
        .fits
        .iter()
        .flatten()
        .flat_map(|(_, sf)| sf.fits.iter())
}

/// The single-channel fits of scene `i` (of the study) with `model` on `channel`.
pub fn model_fits(
    study: &Study,
    i: usize,
    model: ModelKind,
    channel: Channel,
) -> Option<&SceneFits> {
    if model == study.options.spec.kind {
        return study.scenes.get(i)?.channel_fits(channel);
    }
    study
        .models
        .fits
        .get(i)?
        .iter()
        .find(|(m, sf)| *m == model && sf.channels == [channel])
        .map(|(_, sf)| sf)
}

fn all_fit(sf: &SceneFits) -> Option<&FitResult> {
    sf.all_fit()
}

/// "classic has lower 'all' error than rr for 3 of 7 materials on pp", for every pair of models
/// (the later one against the earlier), counted over the materials where both have an 'all'
/// fit with a finite delta.
pub fn summary_lines(study: &Study, channel: Channel) -> Vec<String> {
    let models = &study.models.models;
    let mut out = Vec::new();
    for (i, &a) in models.iter().enumerate() {
        for &b in &models[i + 1..] {
            let pairs: Vec<(f64, f64)> = (0..study.scenes.len())
                .filter_map(|k| {
                    let da = all_fit(model_fits(study, k, a, channel)?)?.log_error;
                    let db = all_fit(model_fits(study, k, b, channel)?)?.log_error;
                    (da.is_finite() && db.is_finite()).then_some((da, db))
                })
                .collect();
            if pairs.is_empty() {
                continue;
            }
            let k = pairs.iter().filter(|(da, db)| db < da).count();
            out.push(format!(
                "{b} has lower 'all' error than {a} for {k} of {} {} on {channel}",
                pairs.len(),
                if pairs.len() == 1 {
                    "material"
                } else {
                    "materials"
                }
            ));
        }
    }
    out
}

/// The comparison of the models on one channel across materials: each model's 'all' delta,
/// the best, the parameters at bounds; None without a comparison or without fits.
pub fn model_comparison(study: &Study, channel: Channel) -> Option<Comparison> {
    let models = &study.models.models;
    if models.len() < 2 {
        return None;
    }
    let mut rows = Vec::new();
    for (k, s) in study.scenes.iter().enumerate() {
        let fits: Vec<Option<&FitResult>> = models
            .iter()
            .map(|&m| model_fits(study, k, m, channel).and_then(all_fit))
            .collect();
        if fits.iter().all(Option::is_none) {
            continue;
        }
        let deltas: Vec<Option<f64>> = fits.iter().map(|f| f.map(|f| f.log_error)).collect();
        let mut row = vec![s.material.replace('|', "\\|"), s.wavelength_um.to_string()];
        row.extend(deltas.iter().map(|d| delta_cell(*d)));
        row.push(best_cell(&least(models, &deltas)));
        row.extend(
            fits.iter()
                .map(|f| f.map_or("-".into(), |f| bounds_cell(&f.at_bounds))),
        );
        rows.push(row);
    }
    if rows.is_empty() {
        return None;
    }
    let mut header = vec!["Material".to_string(), "λ (um)".to_string()];
    header.extend(models.iter().map(|m| format!("'all' {m}")));
    header.push("best".into());
    header.extend(models.iter().map(|m| format!("at bounds {m}")));
    let lines = summary_lines(study, channel);
    Some(Comparison {
        title: format!("Models on {channel}: 'all' error per material"),
        summary: if lines.is_empty() {
            format!("no material has finite 'all' errors of two models on {channel}")
        } else {
            lines.join("; ")
        },
        table: Table {
            header,
            rows,
            notes: vec![format!(
                "'all' m: log error delta of model m's 'all' fit over every incident angle; \
                 every model with the same seed, options, bounds and {} convention",
                study.options.spec.convention
            )],
        },
    })
}
