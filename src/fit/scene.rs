//! The fits of a scene: one per incidence group and/or one over all its points ('all').

use std::collections::BTreeMap;

use rayon::iter::Either;
use rayon::prelude::*;

use super::{
    FitError, FitOptions, FitResult, FitScope, Weights, check_cross_in_plane, fit_points_weighted,
};
use crate::data::{IncidenceGroup, Scene};
use crate::model::{Channel, Convention, ModelSpec, ParamSpace, log_error};
use crate::refine::PARALLEL_POINTS;
use crate::search::{self, Backend, SearchProblem};

/// Which fits to run on a scene.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FitMode {
    /// One fit per incident angle
    PerAngle,
    /// One parameter set for every incident angle
    All,
    /// Both (the thesis' protocol)
    #[default]
    Both,
}

/// The fits of one scene.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneFits {
    /// The material label of the scene's points.
    pub material: String,
    /// Wavelength in micrometres.
    pub wavelength_um: f64,
    /// The scene's channels, in the order asked for; several make a joint scene.
    pub channels: Vec<Channel>,
    /// The channel-scale convention of the model fitted.
    pub convention: Convention,
    /// Whether the backscatter side (theta_s_deg <= 0) was dropped.
    pub truncate_backscatter: bool,
    /// Seconds of set-up before the first fit (GPU pipeline builds), not in any fit's time_s.
    pub setup_s: f64,
    /// The fits made: the incidence groups' in group order, then 'all'.
    pub fits: Vec<FitResult>,
    /// Fits not run: groups (or the whole scene) with too few points.
    pub skipped: Vec<SkippedFit>,
    /// How the scene's incidences were grouped, where that needs saying (one line each).
    pub notes: Vec<String>,
}

impl SceneFits {
    /// The 'all' fit, if it was made.
    pub fn all_fit(&self) -> Option<&FitResult> {
        self.fits.iter().find(|f| f.is_all())
    }

    /// The fits of the incidence groups, in group order.
    pub fn group_fits(&self) -> impl Iterator<Item = &FitResult> {
        self.fits.iter().filter(|f| !f.is_all())
    }
}

/// No fit runs on fewer points than this many per free parameter.
pub const MIN_POINTS_PER_FREE_PARAM: usize = 4;

/// A fit that was not run, and why.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SkippedFit {
    /// The group's label, or "all".
    pub label: String,
    /// How many points the fit would have covered.
    pub n_points: usize,
    /// The fewest points a fit of this space runs on.
    pub min_points: usize,
    /// Why, in words: the point count against the minimum.
    pub reason: String,
}

/// The fewest points a fit in `space` runs on: MIN_POINTS_PER_FREE_PARAM per free parameter.
pub fn min_points(space: &ParamSpace) -> usize {
    MIN_POINTS_PER_FREE_PARAM * space.free().len()
}

/// The skip record of a fit of `n_points` in `space`, or None when it may run.
pub fn too_few_points(label: &str, n_points: usize, space: &ParamSpace) -> Option<SkippedFit> {
    let min = min_points(space);
    (n_points < min).then(|| SkippedFit {
        label: label.to_string(),
        n_points,
        min_points: min,
        reason: format!(
            "{n_points} points, fewer than {MIN_POINTS_PER_FREE_PARAM} per free parameter \
             ({min} for {} free)",
            space.free().len()
        ),
    })
}

/// Formats an incident angle as the thesis' tables do ("30", "0.001", "22.5").
pub fn angle_label(theta_i_deg: f64) -> String {
    crate::data::groups::angle_label(theta_i_deg)
}

/// Point weights (in point order, mean 1) that give every cell of the scene, an incidence
/// group in one channel, the same total weight: w_k = N / (cells x points of k's cell).
/// Points in no group (outside every bin) form one more cell per channel. None when the scene
/// has a single cell (every weight would be 1).
pub fn group_weights(scene: &Scene) -> Option<Vec<f64>> {
    let mut cell_of = vec![usize::MAX; scene.points.len()];
    for (gi, g) in scene.groups().iter().enumerate() {
        for &k in &g.points {
            cell_of[k] = gi;
        }
    }
    let keys: Vec<(usize, u32)> = scene
        .points
        .iter()
        .zip(&cell_of)
        .map(|(p, &g)| (g, p.channel.code()))
        .collect();
    let mut counts: BTreeMap<(usize, u32), usize> = BTreeMap::new();
    for k in &keys {
        *counts.entry(*k).or_default() += 1;
    }
    if counts.len() < 2 {
        return None;
    }
    let n = scene.points.len() as f64;
    let cells = counts.len() as f64;
    Some(
        keys.iter()
            .map(|k| n / (cells * counts[k] as f64))
            .collect(),
    )
}

/// The weights of a fit of `scene` under `weights`.
fn fit_weights(scene: &Scene, weights: Weights) -> Option<Vec<f64>> {
    match weights {
        Weights::Points => None,
        Weights::Groups => group_weights(scene),
    }
}

/// How many fits `fit_scene` runs on a scene in a mode (groups with too few points left out).
pub fn planned_fits(scene: &Scene, space: &ParamSpace, mode: FitMode) -> usize {
    let groups = scene
        .groups()
        .iter()
        .filter(|g| too_few_points(&g.label, g.points.len(), space).is_none())
        .count();
    let all = usize::from(too_few_points(FitScope::ALL_LABEL, scene.points.len(), space).is_none());
    match mode {
        FitMode::PerAngle => groups,
        FitMode::All => all,
        FitMode::Both => groups + all,
    }
}

/// Runs the per-group and/or 'all' fits of a scene (`Scene::groups`); a group (or the scene)
/// with fewer than `min_points` points is not fitted but listed in `SceneFits::skipped`.
/// `progress` is called after each fit.
pub fn fit_scene(
    backend: &Backend<'_>,
    scene: &Scene,
    spec: ModelSpec,
    space: &ParamSpace,
    mode: FitMode,
    opts: &FitOptions,
    progress: &mut dyn FnMut(&FitResult),
) -> Result<SceneFits, FitError> {
    check_cross_in_plane(scene, spec, space)?;
    // Every fit of the scene searches with the same model, channels and space: their GPU
    // pipelines are built once, before the first fit's clock starts.
    let setup_s = search::prepare(
        backend,
        &SearchProblem::new(spec, scene.eval_points(), space.clone()),
        &opts.search_for(scene.channels.len()),
    )?;
    let job = SceneJob {
        backend,
        scene,
        spec,
        space,
        opts,
    };
    let groups = scene.groups();
    let mut jobs = Vec::new();
    let mut skipped = Vec::new();
    if matches!(mode, FitMode::PerAngle | FitMode::Both) {
        for g in &groups {
            match too_few_points(&g.label, g.points.len(), space) {
                Some(s) => skipped.push(s),
                None => jobs.push(FitJob::Group(g)),
            }
        }
    }
    if matches!(mode, FitMode::All | FitMode::Both) {
        match too_few_points(FitScope::ALL_LABEL, scene.points.len(), space) {
            Some(s) => skipped.push(s),
            None => jobs.push(FitJob::All),
        }
    }
    let fits = job.run_all(&jobs, progress)?;
    Ok(SceneFits {
        material: scene.material.clone(),
        wavelength_um: scene.wavelength_um,
        channels: scene.channels.clone(),
        convention: spec.convention,
        truncate_backscatter: scene.truncate_backscatter,
        setup_s,
        fits,
        skipped,
        notes: scene.grouping_note.iter().cloned().collect(),
    })
}

/// One fit of a scene.
#[derive(Clone, Copy)]
enum FitJob<'g> {
    /// The fit of one incidence group.
    Group(&'g IncidenceGroup),
    /// The fit over every point.
    All,
}

/// What every fit of one scene shares.
struct SceneJob<'a, 'b> {
    backend: &'a Backend<'b>,
    scene: &'a Scene,
    spec: ModelSpec,
    space: &'a ParamSpace,
    opts: &'a FitOptions,
}

impl SceneJob<'_, '_> {
    /// Every job's fit, in order; `progress` sees them in order. With
    /// `FitOptions::side_by_side` on a scene of fewer than `PARALLEL_POINTS` points they run
    /// side by side on rayon's pool (each is independent and deterministic, and a GPU search
    /// has its own buffers, so each is the same as when run alone); otherwise one at a time.
    /// The first error in job order ends the scene.
    fn run_all(
        &self,
        jobs: &[FitJob<'_>],
        progress: &mut dyn FnMut(&FitResult),
    ) -> Result<Vec<FitResult>, FitError> {
        // A scene of PARALLEL_POINTS or more keeps both threads busy within each fit, and its
        // fits side by side would hold several large problems in memory at once.
        let side_by_side = self.opts.side_by_side && self.scene.points.len() < PARALLEL_POINTS;
        let results = if side_by_side {
            let done: Vec<_> = jobs.par_iter().map(|&j| self.fit_one(j)).collect();
            Either::Left(done.into_iter())
        } else {
            // One at a time, lazily: a fit that fails stops the rest.
            Either::Right(jobs.iter().map(|&j| self.fit_one(j)))
        };
        let mut fits = Vec::with_capacity(jobs.len());
        for r in results {
            let fit = r?;
            progress(&fit);
            fits.push(fit);
        }
        Ok(fits)
    }

    fn fit_one(&self, job: FitJob<'_>) -> Result<FitResult, FitError> {
        match job {
            FitJob::Group(g) => self.fit_group(g),
            FitJob::All => self.fit_all(),
        }
    }

    /// The fit of one incidence group.
    fn fit_group(&self, g: &IncidenceGroup) -> Result<FitResult, FitError> {
        let sub = self.scene.group_scene(g);
        let mut r = fit_points_weighted(
            self.backend,
            &g.label,
            g.theta_i_deg.clone(),
            self.spec,
            sub.eval_points(),
            fit_weights(&sub, self.opts.weights),
            self.space,
            self.opts,
        )?;
        r.theta_i_range = Some(g.range);
        r.log_error_by_angle = vec![(g.angle_deg(), r.log_error)];
        Ok(r)
    }

    /// The 'all' fit, with its delta on each incidence group alone.
    fn fit_all(&self) -> Result<FitResult, FitError> {
        let scene = self.scene;
        let mut r = fit_points_weighted(
            self.backend,
            FitScope::ALL_LABEL,
            scene.theta_i_deg.clone(),
            self.spec,
            scene.eval_points(),
            fit_weights(scene, self.opts.weights),
            self.space,
            self.opts,
        )?;
        r.log_error_by_angle = scene
            .groups()
            .iter()
            .map(|g| {
                (
                    g.angle_deg(),
                    log_error(self.spec, &r.params, &scene.group_scene(g).eval_points()),
                )
            })
            .collect();
        Ok(r)
    }
}
