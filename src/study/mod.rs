//! Whole-study mode (`rrfit study`): the protocol of the thesis' Chapter IV over every material,
//! wavelength and channel of one or more data files.
//!
//! A *scene* here is one material at one wavelength (NIST PTFE at 0.351 um is one scene, at
//! 0.532 um another; the thesis' "PNT 65 LWIR" and "PNT 65 MWIR" are two). For each scene the
//! study runs, on one shared GPU context:
//!
//! - per-angle and 'all' fits of each channel asked for, each alone (`fit::fit_scene`, the same
//!   call as `rrfit fit`, so a study's fit equals a single `rrfit fit` of that scene);
//! - when several channels are asked for, one joint fit over them (per-angle and 'all'), in the
//!   Mueller-consistent convention (MODEL.md);
//! - the cross terms: the parameters fitted on channel X applied to the data of channel Y, for
//!   Y = X, the other fitted channels and unpolarized data where the file has it (thesis
//!   Tables 5-44), per incident angle, for the 'all' parameters at each angle, and over all
//!   angles.
//!
//! Then `tables` compares the scenes (thesis Tables 45-48) and `report` writes report.md,
//! report.json and the figures. A failure (a file the loader rejects, a fit that cannot start,
//! a figure that cannot be drawn) is recorded as a [`Failure`] and the study goes on.

pub mod compare;
pub mod report;
pub mod resume;
pub mod tables;

use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;
use std::time::Instant;

use crate::data::IncidenceRange;
use crate::data::{self, Dataset, Scene, SceneSelector, SceneSummary, same_wavelength};
use crate::fit::{FitMode, FitOptions, FitResult, SceneFits, planned_fits};
use crate::model::{Channel, Convention, ModelSpec, ParamSpace, log_error};
use crate::report::cross::{
    GroupFit, SourceFits, cross_delta, cross_groups, targets, usable_target,
};
use crate::search::Backend;

use resume::{Checkpoint, Control, Missing, Unit, UnitKey, searched_on};

/// Why a study cannot start (bad options); failures during a study are [`Failure`]s instead.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A `--truncate-backscatter` entry names no material, or one that no file holds.
    #[error("--truncate-backscatter: {0}")]
    Truncation(String),
    /// No channel to fit was given.
    #[error("--channels: no channel given")]
    NoChannels,
}

/// One `--truncate-backscatter` entry: drop theta_s <= 0 for a material, in one channel or (no
/// channel) in every channel, at every wavelength.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Truncation {
    /// The material label, matched exactly.
    pub material: String,
    /// The channel whose backscatter is dropped; None = every channel.
    pub channel: Option<Channel>,
}

impl Truncation {
    /// Parses `MATERIAL:CHANNEL,MATERIAL,...`. The text after the last ':' is a channel when it
    /// names one (ss, sp, ps, pp, unpolarized, unp); otherwise the whole entry is a material.
    pub fn parse_list(text: &str) -> Result<Vec<Truncation>, StudyError> {
        let mut out = Vec::new();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let t = match part.rsplit_once(':') {
                Some((m, c)) if c.trim().parse::<Channel>().is_ok() => Truncation {
                    material: m.trim().to_string(),
                    channel: c.trim().parse().ok(),
                },
                _ => Truncation {
                    material: part.to_string(),
                    channel: None,
                },
            };
            if t.material.is_empty() {
                return Err(StudyError::Truncation(format!(
                    "'{part}' names no material (expected MATERIAL:CHANNEL or MATERIAL)"
                )));
            }
            if !out.contains(&t) {
                out.push(t);
            }
        }
        Ok(out)
    }

    /// Whether this entry drops the backscatter side of `material`'s `channel` data.
    pub fn applies(&self, material: &str, channel: Channel) -> bool {
        self.material == material && self.channel.is_none_or(|c| c == channel)
    }
}

impl fmt::Display for Truncation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.channel {
            Some(c) => write!(f, "{}:{c}", self.material),
            None => f.write_str(&self.material),
        }
    }
}

/// What a study fits, and how.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// Channels fitted each alone, in this order (the thesis: ss, pp); several also give a
    /// joint fit over them.
    pub channels: Vec<Channel>,
    /// Model and convention of the single-channel fits and the cross terms.
    pub spec: ModelSpec,
    /// Bounds and fixed values of every fit.
    pub space: ParamSpace,
    /// How every fit searches and refines (the same options as `rrfit fit`).
    pub fit: FitOptions,
    /// Where to drop the backscatter side (`--truncate-backscatter`); empty = nowhere.
    pub truncate: Vec<Truncation>,
    /// Also fit sp and ps each alone wherever a scene has out-of-plane rows of them (in plane
    /// Q_sp = Q_ps = 0 leaves nothing to fit); they stay out of the joint fit.
    pub cross_out_of_plane: bool,
}

impl StudyOptions {
    /// The joint fit's model: the study's, in the Mueller-consistent convention (MODEL.md:
    /// channels that share rho_s and rho_d need it).
    pub fn joint_spec(&self) -> ModelSpec {
        ModelSpec {
            kind: self.spec.kind,
            convention: Convention::Mueller,
        }
    }

    fn truncated(&self, material: &str, channel: Channel) -> bool {
        self.truncate.iter().any(|t| t.applies(material, channel))
    }
}

/// Something of the study that failed; the rest went on.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Failure {
    /// The data file as given.
    pub data_file: String,
    /// None when the whole file failed.
    pub material: Option<String>,
    /// Wavelength in micrometres; None when the whole file failed.
    pub wavelength_um: Option<f64>,
    /// The fit ("ss", "ss+pp" for a joint fit) or step ("figures") that failed; None for a file.
    pub what: Option<String>,
    /// The error's text.
    pub message: String,
    /// Whether the input is at fault (bad rows, a fit that cannot start) rather than the
    /// machine (GPU, disk).
    pub input: bool,
}

/// The data files of a study, loaded; a file the loader rejects is a failure.
#[derive(Clone, Debug, Default)]
pub struct Inputs {
    /// Every file as given, loaded or not.
    pub files: Vec<String>,
    /// The files that loaded, in the order given.
    pub datasets: Vec<Dataset>,
    /// One per file the loader rejected.
    pub failures: Vec<Failure>,
    /// One line per file whose non-physical Mueller rows were skipped.
    pub notes: Vec<String>,
}

/// Loads every file; a file with a bad row is rejected whole (the loader's rule) and recorded.
pub fn load_inputs(paths: &[PathBuf]) -> Inputs {
    load_inputs_with(paths, &data::LoadOptions::default())
}

/// [`load_inputs`] with the options for Mueller files (their material label, `skip_bad`); the
/// note of each file with skipped rows goes to `notes`.
pub fn load_inputs_with(paths: &[PathBuf], opts: &data::LoadOptions) -> Inputs {
    let mut inputs = Inputs::default();
    for p in paths {
        let name = p.display().to_string();
        match data::load_file_with(p, opts) {
            Ok(loaded) => {
                inputs.notes.extend(loaded.skipped_note());
                inputs.datasets.push(loaded.dataset);
            }
            Err(e) => inputs.failures.push(Failure {
                data_file: name.clone(),
                material: None,
                wavelength_um: None,
                what: None,
                message: e.to_string(),
                input: true,
            }),
        }
        inputs.files.push(name);
    }
    inputs
}

/// One scene and the fits it will run.
#[derive(Clone, Debug)]
pub struct ScenePlan {
    /// The data file (its data set's source).
    pub data_file: String,
    /// The scene's material label.
    pub material: String,
    /// The scene's wavelength in micrometres.
    pub wavelength_um: f64,
    /// The data of every channel the fits or cross terms use, truncated where asked.
    pub data: BTreeMap<Channel, Scene>,
    /// The channels fitted alone, in the order asked.
    pub fitted: Vec<Channel>,
    /// The scene of the joint fit (several channels), when there is one.
    pub joint: Option<Scene>,
    /// The space of the fits (which groups have enough points to be fitted).
    pub space: ParamSpace,
    /// Channels left out of the fits or cross terms and a joint fit left out or narrowed, one
    /// line each.
    pub notes: Vec<String>,
}

impl ScenePlan {
    /// "NIST PTFE 0.351 um"
    pub fn label(&self) -> String {
        format!("{} {} um", self.material, self.wavelength_um)
    }

    /// Fits this scene will run (per-group and 'all' of each fitted channel and the joint fit;
    /// groups with too few points are not fitted).
    pub fn n_fits(&self) -> usize {
        let per = |s: &Scene| planned_fits(s, &self.space, FitMode::Both);
        self.fitted
            .iter()
            .filter_map(|c| self.data.get(c))
            .map(per)
            .sum::<usize>()
            + self.joint.as_ref().map_or(0, per)
    }
}

/// Every scene of the study, before fitting.
#[derive(Clone, Debug)]
pub struct StudyPlan {
    /// Every data file as given, loaded or not.
    pub files: Vec<String>,
    /// The scenes of every loaded file: files in the order given, materials in file order,
    /// wavelengths ascending.
    pub scenes: Vec<ScenePlan>,
    /// Files the loader rejected and channels or joint fits whose scene could not be selected.
    pub failures: Vec<Failure>,
    /// Notes on the whole study (a truncation naming a material no loaded file holds).
    pub notes: Vec<String>,
}

impl StudyPlan {
    /// Fits the plan runs over all scenes (the other models' fits of `--models` not counted).
    pub fn n_fits(&self) -> usize {
        self.scenes.iter().map(ScenePlan::n_fits).sum()
    }
}

/// Channels named in order, without repeats.
fn channel_names(chs: &[Channel]) -> String {
    chs.iter().map(|c| c.name()).collect::<Vec<_>>().join("+")
}

/// Finds the scenes of every loaded file: materials in file order, wavelengths ascending.
/// A truncation naming a material that no file holds is an error when every file loaded (a
/// typo), and a note when some file failed (its material may be the one meant).
pub fn plan_study(inputs: &Inputs, opts: &StudyOptions) -> Result<StudyPlan, StudyError> {
    if opts.channels.is_empty() {
        return Err(StudyError::NoChannels);
    }
    let notes = truncation_notes(inputs, opts)?;
    let mut failures = inputs.failures.clone();
    let wanted = wanted_channels(&opts.channels);
    let mut scenes = Vec::new();
    for ds in &inputs.datasets {
        let summary = ds.summary();
        for material in ds.materials() {
            for wl in material_wavelengths(&summary, &material) {
                let key = SceneKey {
                    ds,
                    summary: &summary,
                    material: &material,
                    wavelength_um: wl,
                };
                scenes.push(plan_scene(key, &wanted, opts, &mut failures));
            }
        }
    }
    Ok(StudyPlan {
        files: inputs.files.clone(),
        scenes,
        failures,
        notes,
    })
}

/// A truncation naming a material that no file holds: an error when every file loaded, a note
/// otherwise.
fn truncation_notes(inputs: &Inputs, opts: &StudyOptions) -> Result<Vec<String>, StudyError> {
    let all_materials: Vec<String> = inputs
        .datasets
        .iter()
        .flat_map(Dataset::materials)
        .collect();
    let mut notes = Vec::new();
    for t in &opts.truncate {
        if all_materials.contains(&t.material) {
            continue;
        }
        let listed: Vec<String> = all_materials.iter().map(|m| format!("'{m}'")).collect();
        let msg = format!(
            "no file holds material '{}' (materials: {})",
            t.material,
            listed.join(", ")
        );
        if inputs.failures.is_empty() {
            return Err(StudyError::Truncation(msg));
        }
        notes.push(format!("--truncate-backscatter {t}: {msg}; ignored"));
    }
    Ok(notes)
}

/// Every channel a fit or a cross term needs: the fitted ones and their targets.
fn wanted_channels(channels: &[Channel]) -> Vec<Channel> {
    let mut wanted: Vec<Channel> = channels.to_vec();
    for &c in channels {
        for t in targets(c) {
            if !wanted.contains(&t) {
                wanted.push(t);
            }
        }
    }
    wanted
}

/// The wavelengths of one material, in the summary's (ascending) order.
fn material_wavelengths(summary: &[SceneSummary], material: &str) -> Vec<f64> {
    let mut wavelengths: Vec<f64> = Vec::new();
    for s in summary.iter().filter(|s| s.material == material) {
        if !wavelengths
            .iter()
            .any(|&w| same_wavelength(w, s.wavelength_um))
        {
            wavelengths.push(s.wavelength_um);
        }
    }
    wavelengths
}

/// One material at one wavelength of one file.
#[derive(Clone, Copy)]
struct SceneKey<'a> {
    ds: &'a Dataset,
    summary: &'a [SceneSummary],
    material: &'a str,
    wavelength_um: f64,
}

impl SceneKey<'_> {
    /// The channels the file holds for this material and wavelength.
    fn available(&self) -> Vec<Channel> {
        self.summary
            .iter()
            .filter(|s| {
                s.material == self.material && same_wavelength(s.wavelength_um, self.wavelength_um)
            })
            .map(|s| s.channel)
            .collect()
    }

    fn failure(&self, c: Channel, message: String) -> Failure {
        Failure {
            data_file: self.ds.source.clone(),
            material: Some(self.material.to_string()),
            wavelength_um: Some(self.wavelength_um),
            what: Some(c.name().to_string()),
            message,
            input: true,
        }
    }
}

/// The scene plan of one material and wavelength: its channels' data, the fitted channels and
/// the joint fit.
fn plan_scene(
    key: SceneKey,
    wanted: &[Channel],
    opts: &StudyOptions,
    failures: &mut Vec<Failure>,
) -> ScenePlan {
    let mut plan = ScenePlan {
        data_file: key.ds.source.clone(),
        material: key.material.to_string(),
        wavelength_um: key.wavelength_um,
        data: BTreeMap::new(),
        fitted: Vec::new(),
        joint: None,
        space: opts.space.clone(),
        notes: Vec::new(),
    };
    let available = key.available();
    for &c in wanted {
        let asked = opts.channels.contains(&c);
        if !available.contains(&c) {
            if asked {
                plan.notes.push(format!("no {c} rows: {c} is not fitted"));
            }
            continue;
        }
        add_channel(key, c, asked, opts, &mut plan, failures);
    }
    plan.fitted = opts
        .channels
        .iter()
        .copied()
        .filter(|c| plan.data.contains_key(c))
        .collect();
    if opts.cross_out_of_plane {
        for c in [Channel::Sp, Channel::Ps] {
            if plan.data.contains_key(&c) && !plan.fitted.contains(&c) {
                plan.fitted.push(c);
            }
        }
    }
    if opts.channels.len() > 1 {
        plan.joint = plan_joint(key.ds, &mut plan, opts, failures);
    }
    plan
}

/// Selects one channel's scene into the plan: a failure where it was asked for, a note where it
/// was only a cross-term target.
fn add_channel(
    key: SceneKey,
    c: Channel,
    asked: bool,
    opts: &StudyOptions,
    plan: &mut ScenePlan,
    failures: &mut Vec<Failure>,
) {
    let sel = SceneSelector {
        material: Some(key.material.to_string()),
        wavelength_um: Some(key.wavelength_um),
        channels: vec![c],
        theta_i_deg: None,
        truncate_backscatter: opts.truncated(key.material, c),
        ..Default::default()
    };
    match key.ds.select(&sel) {
        // A cross-term target only where it can take cross terms (sp and ps out of plane).
        Ok(scene) if !asked && !usable_target(c, &scene) => {}
        Ok(scene) => {
            plan.data.insert(c, scene);
        }
        Err(e) if asked => failures.push(key.failure(c, e.to_string())),
        Err(e) => plan
            .notes
            .push(format!("{c} data left out of the cross terms: {e}")),
    }
}

fn plan_joint(
    ds: &Dataset,
    plan: &mut ScenePlan,
    opts: &StudyOptions,
    failures: &mut Vec<Failure>,
) -> Option<Scene> {
    let chs: Vec<Channel> = plan
        .fitted
        .iter()
        .copied()
        .filter(|c| opts.channels.contains(c))
        .collect();
    if chs.len() < 2 {
        plan.notes.push(format!(
            "no joint fit: {} of the channels {} have data",
            chs.len(),
            channel_names(&opts.channels)
        ));
        return None;
    }
    if chs.len() < opts.channels.len() {
        plan.notes
            .push(format!("the joint fit covers {} only", channel_names(&chs)));
    }
    let truncated: Vec<Channel> = chs
        .iter()
        .copied()
        .filter(|&c| opts.truncated(&plan.material, c))
        .collect();
    // A scene has one truncation flag: the joint fit drops the backscatter of every channel
    // when any of its channels is truncated.
    if !truncated.is_empty() && truncated.len() < chs.len() {
        plan.notes.push(format!(
            "the joint fit drops theta_s <= 0 in every channel, as {} asks for {}",
            "--truncate-backscatter",
            channel_names(&truncated)
        ));
    }
    let sel = SceneSelector {
        material: Some(plan.material.clone()),
        wavelength_um: Some(plan.wavelength_um),
        channels: chs.clone(),
        theta_i_deg: None,
        truncate_backscatter: !truncated.is_empty(),
        ..Default::default()
    };
    match ds.select(&sel) {
        Ok(s) => Some(s),
        Err(e) => {
            failures.push(Failure {
                data_file: plan.data_file.clone(),
                material: Some(plan.material.clone()),
                wavelength_um: Some(plan.wavelength_um),
                what: Some(channel_names(&chs)),
                message: e.to_string(),
                input: true,
            });
            None
        }
    }
}

/// One column of a cross-term table: parameters fitted on `source` applied to `target` data.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CrossColumn {
    /// The channel whose fits give the parameters.
    pub source: Channel,
    /// The channel whose data they are applied to.
    pub target: Channel,
    /// delta of the source's per-group fit on each group of [`CrossTerms::groups`] (None: no
    /// fit or no target data in that group).
    pub per_angle: Vec<Option<f64>>,
    /// delta of the source's 'all' parameters on each group (the thesis' "30 (All)" rows).
    pub all_at_angle: Vec<Option<f64>>,
    /// delta of the 'all' parameters over every angle of the target data.
    pub all: Option<f64>,
}

impl CrossColumn {
    /// "ss-unp"
    pub fn label(&self) -> String {
        cross_label(self.source, self.target)
    }
}

/// "unp" for unpolarized, else the channel's name (the thesis' column names).
pub fn short(c: Channel) -> &'static str {
    match c {
        Channel::Unpolarized => "unp",
        other => other.name(),
    }
}

/// "ss-pp": parameters fitted on ss applied to pp data.
pub fn cross_label(source: Channel, target: Channel) -> String {
    format!("{}-{}", short(source), short(target))
}

/// The cross terms of a scene (thesis Tables 5-44).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CrossTerms {
    /// The channel scale the deltas are computed in (that of the single-channel fits).
    pub convention: Convention,
    /// The incidence groups of the per-group fits (label, range), ascending.
    pub groups: Vec<(String, IncidenceRange)>,
    /// The angle that stands for each group (`IncidenceGroup::angle_deg`).
    pub theta_i_deg: Vec<f64>,
    /// In the thesis' order: per source, itself, the other of ss/pp, then unpolarized.
    pub columns: Vec<CrossColumn>,
}

impl CrossTerms {
    /// The column of `source`'s parameters on `target`'s data, if the table has it.
    pub fn column(&self, source: Channel, target: Channel) -> Option<&CrossColumn> {
        self.columns
            .iter()
            .find(|c| c.source == source && c.target == target)
    }

    /// The row label of group i ("30", "10-20").
    pub fn group_label(&self, i: usize) -> &str {
        &self.groups[i].0
    }

    /// The index of the group whose angle is closest to `deg` (the lower one on a tie).
    pub fn angle_near(&self, deg: f64) -> Option<usize> {
        self.theta_i_deg
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - deg).abs().total_cmp(&(b.1 - deg).abs()))
            .map(|(i, _)| i)
    }
}

/// A single-channel fit as a cross-term source (the per-group and 'all' parameters).
pub fn source_fits(sf: &SceneFits) -> Option<SourceFits> {
    let [channel] = sf.channels.as_slice() else {
        return None;
    };
    Some(SourceFits {
        channel: *channel,
        per_group: sf
            .fits
            .iter()
            .filter(|f| !f.is_all())
            .filter_map(|f| GroupFit::from_fit(&f.label, f.theta_i_range, &f.theta_i_deg, f.params))
            .collect(),
        all: sf.all_fit().map(|f| f.params),
    })
}

/// The cross terms of `sources` on the data in `data` (targets without usable data are left
/// out): the same numbers as `report::cross::cross_table`, as values.
pub fn cross_terms(
    spec: ModelSpec,
    sources: &[SourceFits],
    data: &BTreeMap<Channel, Scene>,
) -> CrossTerms {
    let groups = cross_groups(sources, data.values().next());
    let theta_i_deg = groups.iter().map(|(_, r)| r.angle_deg()).collect();
    let mut columns = Vec::new();
    for s in sources {
        for t in targets(s.channel) {
            let Some(scene) = data.get(&t).filter(|sc| usable_target(t, sc)) else {
                continue;
            };
            let per_angle = groups
                .iter()
                .map(|(label, range)| {
                    s.per_group
                        .iter()
                        .find(|g| &g.label == label)
                        .and_then(|g| cross_delta(spec, &g.params, scene, Some(range)))
                })
                .collect();
            let all_at_angle = groups
                .iter()
                .map(|(_, range)| {
                    s.all
                        .as_ref()
                        .and_then(|p| cross_delta(spec, p, scene, Some(range)))
                })
                .collect();
            let all = s
                .all
                .as_ref()
                .and_then(|p| cross_delta(spec, p, scene, None));
            columns.push(CrossColumn {
                source: s.channel,
                target: t,
                per_angle,
                all_at_angle,
                all,
            });
        }
    }
    CrossTerms {
        convention: spec.convention,
        groups,
        theta_i_deg,
        columns,
    }
}

/// The joint fit of a scene, with the error of its 'all' parameters on each channel alone.
#[derive(Clone, Debug)]
pub struct JointFits {
    /// The scene of the joint fit: the data of all its channels together.
    pub scene: Scene,
    /// Its per-group and 'all' fits, in the Mueller-consistent convention.
    pub fits: SceneFits,
    /// (channel, delta of the joint 'all' parameters on that channel's data).
    pub all_by_channel: Vec<(Channel, f64)>,
}

/// The results of one scene.
#[derive(Clone, Debug)]
pub struct SceneStudy {
    /// The data file (its data set's source).
    pub data_file: String,
    /// The scene's material label.
    pub material: String,
    /// The scene's wavelength in micrometres.
    pub wavelength_um: f64,
    /// The data of every channel used (fits and cross-term targets).
    pub data: BTreeMap<Channel, Scene>,
    /// The channels planned to be fitted alone (`ScenePlan::fitted`).
    pub fitted: Vec<Channel>,
    /// The single-channel fits that succeeded, in the order asked.
    pub fits: Vec<SceneFits>,
    /// The joint fit over the channels asked for; None when not planned, failed or not made.
    pub joint: Option<JointFits>,
    /// The cross terms of the single-channel fits that succeeded.
    pub cross: CrossTerms,
    /// The plan's notes on this scene ([`ScenePlan::notes`]).
    pub notes: Vec<String>,
    /// Where each unit's searches ran, by its name ("ss", "ss+pp", "ss (classic)"): the GPU
    /// adapter, or "CPU" (after a device loss, or with `--backend cpu`).
    pub search_on: BTreeMap<String, String>,
}

impl SceneStudy {
    /// "NIST PTFE 0.351 um"
    pub fn label(&self) -> String {
        format!("{} {} um", self.material, self.wavelength_um)
    }

    /// The single-channel fits of one channel.
    pub fn channel_fits(&self, c: Channel) -> Option<&SceneFits> {
        self.fits.iter().find(|f| f.channels == [c])
    }
}

/// A whole study.
#[derive(Clone, Debug)]
pub struct Study {
    /// Every data file as given, loaded or not.
    pub files: Vec<String>,
    /// The options the study ran with.
    pub options: StudyOptions,
    /// The results of each scene, in the plan's order.
    pub scenes: Vec<SceneStudy>,
    /// The files, selections and units that failed; the rest went on.
    pub failures: Vec<Failure>,
    /// Notes on the whole study: the plan's ([`StudyPlan::notes`]) and any the caller adds.
    pub notes: Vec<String>,
    /// Where the searches ran: the GPU adapter's name, or "CPU".
    pub search_on: String,
    /// Fits made (successful).
    pub n_fits: usize,
    /// Of those, the fits made in this run (not taken from a resumed study's checkpoint).
    pub fits_made: usize,
    /// The sum of the fits' own times (search + refinement); fits that ran side by side
    /// (`FitOptions::side_by_side`) overlap in it.
    pub fit_time_s: f64,
    /// The wall time of [`run_study`] (fits and cross terms) and of the other models' fits.
    pub run_time_s: f64,
    /// The other models' fits (`rrfit study --models`, `compare::fit_other_models`).
    pub models: compare::ModelComparison,
    /// The units not fitted because the study was interrupted: empty for a complete study.
    pub missing: Vec<Missing>,
}

impl Study {
    /// The channels fitted alone in any scene: those asked for, then the cross-polarized ones
    /// a scene added ([`StudyOptions::cross_out_of_plane`]).
    pub fn fitted_channels(&self) -> Vec<Channel> {
        let mut out = self.options.channels.clone();
        for c in self.scenes.iter().flat_map(|s| &s.fitted) {
            if !out.contains(c) {
                out.push(*c);
            }
        }
        out
    }

    /// Whether every planned unit was fitted or failed (not interrupted).
    pub fn complete(&self) -> bool {
        self.missing.is_empty()
    }

    /// Fits made in this run per second of its wall time ([`Study::run_time_s`]); None when
    /// it made none.
    pub fn fits_per_s(&self) -> Option<f64> {
        (self.fits_made > 0 && self.run_time_s > 0.0)
            .then(|| self.fits_made as f64 / self.run_time_s)
    }

    /// Whether the searches of some units ran on another backend than others' (a device loss).
    pub fn mixed_backends(&self) -> bool {
        let mut on = self.scenes.iter().flat_map(|s| s.search_on.values());
        let first = on.next();
        on.any(|b| Some(b) != first)
    }

    /// Every fit made: per scene its single-channel fits, then its joint fit's.
    pub fn fit_results(&self) -> impl Iterator<Item = &FitResult> {
        self.scenes.iter().flat_map(|s| {
            s.fits
                .iter()
                .chain(s.joint.as_ref().map(|j| &j.fits))
                .flat_map(|sf| sf.fits.iter())
        })
    }
}

/// What [`run_study`] reports as it goes.
pub enum Progress<'a> {
    /// A fit finished.
    Fit {
        /// The unit's label ("NIST PTFE 0.351 um ss").
        scene: &'a str,
        /// The finished fit (or one taken from a resumed study's checkpoint).
        fit: &'a FitResult,
    },
    /// A fit of `scene` failed: `fits` planned fits will not run.
    Skipped {
        /// The failed unit's label ("NIST PTFE 0.351 um ss+pp").
        scene: &'a str,
        /// The unit's planned fits that will not run.
        fits: usize,
    },
}

/// Runs every fit of the plan on one backend (one GPU context for the whole study), then the
/// cross terms. A fit that fails is recorded and the study goes on.
pub fn run_study(
    backend: &Backend<'_>,
    plan: StudyPlan,
    opts: &StudyOptions,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Study {
    let (mut on_unit, mut on_warning) = (|_: &Checkpoint| {}, |_: &str| {});
    let mut control = Control::new(&mut on_unit, &mut on_warning);
    run_study_with(backend, plan, opts, progress, &mut control)
}

/// [`run_study`] under `control`: units of a resumed study are taken from its checkpoint, a
/// stop starts no new unit (the study returned lists them as missing), and a lost GPU device
/// hands the rest to the CPU twin.
pub fn run_study_with(
    backend: &Backend<'_>,
    plan: StudyPlan,
    opts: &StudyOptions,
    progress: &mut dyn FnMut(Progress<'_>),
    control: &mut Control<'_>,
) -> Study {
    let t0 = Instant::now();
    let mut failures = plan.failures;
    let mut scenes = Vec::new();
    for p in plan.scenes {
        let mut search_on = BTreeMap::new();
        let mut run = |scene: &Scene, spec: ModelSpec, failures: &mut Vec<Failure>| {
            let what = channel_names(&scene.channels);
            let unit = Unit {
                key: unit_key(&p, scene, spec),
                scene,
                spec,
                label: format!("{} {what}", p.label()),
                what: what.clone(),
            };
            let done = control.run_unit(backend, &unit, opts, failures, progress)?;
            search_on.insert(what, done.search_on);
            Some(done.fits)
        };
        let mut fits = Vec::new();
        for &c in &p.fitted {
            if let Some(sf) = p
                .data
                .get(&c)
                .and_then(|s| run(s, opts.spec, &mut failures))
            {
                fits.push(sf);
            }
        }
        let joint = p.joint.as_ref().and_then(|scene| {
            let spec = opts.joint_spec();
            joint_fits(scene, spec, run(scene, spec, &mut failures)?)
        });
        let sources: Vec<SourceFits> = fits.iter().filter_map(source_fits).collect();
        let cross = cross_terms(opts.spec, &sources, &p.data);
        scenes.push(SceneStudy {
            data_file: p.data_file,
            material: p.material,
            wavelength_um: p.wavelength_um,
            data: p.data,
            fitted: p.fitted,
            fits,
            joint,
            cross,
            notes: p.notes,
            search_on,
        });
    }
    let mut study = Study {
        files: plan.files,
        options: opts.clone(),
        scenes,
        failures,
        notes: plan.notes,
        search_on: searched_on(backend),
        n_fits: 0,
        fits_made: 0,
        fit_time_s: 0.0,
        run_time_s: 0.0,
        models: Default::default(),
        missing: control.missing.clone(),
    };
    study.n_fits = study.fit_results().count();
    study.fits_made = study.n_fits - control.fits_resumed;
    study.fit_time_s = study.fit_results().map(|f| f.time_s).sum();
    study.run_time_s = t0.elapsed().as_secs_f64();
    study
}

/// The key of a unit of scene plan `p`: its file, material, wavelength, channels and model.
fn unit_key(p: &ScenePlan, scene: &Scene, spec: ModelSpec) -> UnitKey {
    UnitKey {
        data_file: p.data_file.clone(),
        material: p.material.clone(),
        wavelength_um: p.wavelength_um,
        channels: scene.channels.clone(),
        model: spec.kind,
    }
}

/// A joint fit with the error of its 'all' parameters on each channel alone; None without an
/// 'all' fit.
fn joint_fits(scene: &Scene, spec: ModelSpec, fits: SceneFits) -> Option<JointFits> {
    let all = fits.all_fit()?;
    let all_by_channel = scene
        .channels
        .iter()
        .filter_map(|&c| {
            let sub = scene.channel_subset(c)?;
            Some((c, log_error(spec, &all.params, &sub.eval_points())))
        })
        .collect();
    Some(JointFits {
        scene: scene.clone(),
        fits,
        all_by_channel,
    })
}
