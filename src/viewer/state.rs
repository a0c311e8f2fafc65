//! The viewer's state as plain structs, apart from any UI: the data and the scene picked from
//! it, the current parameters with their bounds and locks, the fit settings, the results of the
//! last fit (or of a loaded report), what the plots show, and the error panel. The actions that
//! change it are methods here; the panels call them and read the rest.

use crate::cli::BackendChoice;
use crate::data::{Dataset, Scene, SceneSelector, SceneSummary, same_angle, same_wavelength};
use crate::fit::{FitMode, FitOptions, SceneFits};
use crate::model::params::ParamError;
use crate::model::{Channel, ModelSpec, PARAM_NAMES, ParamSpace, Params};

use super::hemi_view::PlotChoice;
use super::views::Views;

/// Where the parameters start: a glossy dielectric, inside every default bound.
pub const START_PARAMS: Params = Params {
    rho_d: 0.05,
    rho_s: 1.0,
    s: 0.2,
    q: 2.0,
    n: 1.5,
    kappa: 0.01,
};

/// The channel picked first when a file holds several (the CLI's default for `fit`).
pub const PREFERRED_CHANNEL: Channel = Channel::Pp;

/// How the Fit button fits: the model, which fits, and the search and refinement sizes.
#[derive(Clone, Debug, PartialEq)]
pub struct FitSettings {
    /// The model and the channel convention.
    pub spec: ModelSpec,
    /// Per-angle fits, the 'all' fit, or both.
    pub mode: FitMode,
    /// The search evaluates 2^candidates_log2 candidates per fit.
    pub candidates_log2: u32,
    /// How many of the best basins to keep and refine.
    pub top_k: usize,
    /// Seed of the scrambled Sobol sequence.
    pub seed: u64,
    /// Which evaluator runs the search.
    pub backend: BackendChoice,
}

/// The candidate counts the settings offer: 2^10 to 2^24.
pub const CANDIDATES_LOG2_RANGE: std::ops::RangeInclusive<u32> = 10..=24;

impl Default for FitSettings {
    /// The CLI's defaults (`rrfit fit`).
    fn default() -> Self {
        let opts = FitOptions::default();
        Self {
            spec: ModelSpec::default(),
            mode: FitMode::Both,
            candidates_log2: opts.candidates.max(1).ilog2(),
            top_k: opts.top_k,
            seed: opts.seed,
            backend: BackendChoice::Auto,
        }
    }
}

impl FitSettings {
    /// The fit options of these settings: 2^candidates_log2 candidates (at most 2^24), top_k >= 1.
    pub fn options(&self) -> FitOptions {
        FitOptions {
            candidates: 1u64 << self.candidates_log2.min(*CANDIDATES_LOG2_RANGE.end()),
            top_k: self.top_k.max(1),
            seed: self.seed,
            ..Default::default()
        }
    }
}

/// A loaded data file and its summary (one entry per material, wavelength and channel).
#[derive(Clone, Debug)]
pub struct LoadedData {
    /// The file's rows.
    pub dataset: Dataset,
    /// One entry per material, wavelength and channel (`Dataset::summary`).
    pub summary: Vec<SceneSummary>,
}

impl LoadedData {
    /// The data with its summary, formed once.
    pub fn new(dataset: Dataset) -> Self {
        let summary = dataset.summary();
        Self { dataset, summary }
    }
}

/// The scene picker: one material, wavelength and channel, some incidence groups.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Selection {
    /// The material (None: none picked, e.g. nothing loaded).
    pub material: Option<String>,
    /// The wavelength in micrometres (None: none picked).
    pub wavelength_um: Option<f64>,
    /// The channel (None: none picked).
    pub channel: Option<Channel>,
    /// The incidence groups chosen, by the angle that selects each (`GroupChoice::angle_deg`),
    /// ascending.
    pub theta_i_deg: Vec<f64>,
    /// Drop the backscatter side (theta_s <= 0) from the scene.
    pub truncate_backscatter: bool,
}

/// What the picker offers for the current selection.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Choices {
    /// Every material of the data, in order of first appearance.
    pub materials: Vec<String>,
    /// The wavelengths of the selected material, ascending.
    pub wavelengths: Vec<f64>,
    /// The channels at the selected material and wavelength.
    pub channels: Vec<Channel>,
}

/// One incidence group the picker offers (`data::IncidenceGroup`), with its point count.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupChoice {
    /// "20", "10-20": as the tables print it.
    pub label: String,
    /// The angle that selects the group (`IncidenceGroup::angle_deg`).
    pub angle_deg: f64,
    /// The group's rows in the selected channel (before `truncate_backscatter`).
    pub n_points: usize,
}

/// The results on show: the fits of the last run, or those of a loaded report.
#[derive(Clone, Debug)]
pub struct FitRun {
    /// The scene's fits (per group and 'all').
    pub fits: SceneFits,
    /// The model and the channel convention the fits used.
    pub spec: ModelSpec,
    /// The data file the fits were made on, as written into reports.
    pub data_file: String,
    /// Where they come from, in words ("fitted on ... in 3.1 s", "report r.json").
    pub origin: String,
    /// Set when the run was cancelled or stopped early.
    pub note: Option<String>,
}

impl FitRun {
    /// The fit of the incidence group holding an incident angle, if the run has it.
    pub fn per_angle(&self, theta_i_deg: f64) -> Option<&crate::fit::FitResult> {
        self.fits.fits.iter().find(|f| {
            !f.is_all()
                && match f.theta_i_range {
                    Some(r) => r.contains(theta_i_deg),
                    None => f
                        .theta_i_deg
                        .first()
                        .is_some_and(|t| same_angle(*t, theta_i_deg)),
                }
        })
    }

    /// The 'all' fit, if the run has one.
    pub fn all(&self) -> Option<&crate::fit::FitResult> {
        self.fits.all_fit()
    }

    /// The parameters a finished run hands to the controls: those of the 'all' fit, else of
    /// the first fit.
    pub fn lead_params(&self) -> Option<Params> {
        self.all().or(self.fits.fits.first()).map(|f| f.params)
    }
}

/// What the error panel shows.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorReport {
    /// What failed, in a few words (the panel's heading).
    pub title: String,
    /// The error itself.
    pub message: String,
}

/// The tabs of the lower panel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Tab {
    /// The parameter table and the diagnostics of the fits on show.
    #[default]
    Results,
    /// The residuals ln x - ln f against theta_s.
    Residuals,
    /// The best delta against run time of each fit on show.
    Trace,
    /// Cross terms: parameters applied to the data of another channel.
    Cross,
}

impl Tab {
    /// Every tab, in the order the panel shows them.
    pub const ALL: [Tab; 4] = [Tab::Results, Tab::Residuals, Tab::Trace, Tab::Cross];

    /// The tab's heading.
    pub fn title(self) -> &'static str {
        match self {
            Tab::Results => "Results",
            Tab::Residuals => "Residuals",
            Tab::Trace => "Error vs time",
            Tab::Cross => "Cross terms",
        }
    }
}

/// Whose residuals the residual plot shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ResidualSource {
    /// The current parameters (live).
    #[default]
    Current,
    /// Each angle's own fit.
    PerAngle,
    /// The 'all' fit.
    All,
}

impl ResidualSource {
    /// Every source, in the order the menu lists them.
    pub const ALL: [ResidualSource; 3] = [
        ResidualSource::Current,
        ResidualSource::PerAngle,
        ResidualSource::All,
    ];

    /// The menu's text for the source.
    pub fn name(self) -> &'static str {
        match self {
            ResidualSource::Current => "current parameters",
            ResidualSource::PerAngle => "per-angle fits",
            ResidualSource::All => "'all' fit",
        }
    }
}

/// Which curves the main plot (and the PNG export) shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Show {
    /// The model curve of the current parameters.
    pub current: bool,
    /// The per-angle fits (solid).
    pub per_angle: bool,
    /// The 'all' fit (dashed).
    pub all: bool,
}

impl Default for Show {
    fn default() -> Self {
        Self {
            current: true,
            per_angle: true,
            all: true,
        }
    }
}

/// The text of the file fields.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Paths {
    /// The data file to open (set to the loaded file's path).
    pub data: String,
    /// The parameter-set file to load or save ("params.json" at start).
    pub params: String,
    /// The report to load or save ("report.json" at start).
    pub report: String,
    /// The PNG export's file ("rrfit_view.png" at start).
    pub png: String,
}

/// The whole state of the viewer, apart from the window and the worker thread.
#[derive(Debug)]
pub struct ViewerState {
    /// The loaded data file and its summary (None until one loads).
    pub data: Option<LoadedData>,
    /// The picker's material, wavelength, channel and incidence groups.
    pub selection: Selection,
    /// The incidence groups of the selected material, wavelength and channel (formed once per
    /// selection, not per frame).
    pub groups: Vec<GroupChoice>,
    /// The scene of the selection (None when nothing is loaded or the selection holds no points).
    pub scene: Option<Scene>,
    /// Why the selection holds no scene.
    pub scene_error: Option<String>,
    /// Bumped whenever `scene` changes.
    pub scene_rev: u64,
    /// The current parameters: the controls' values, drawn live (results set the unlocked ones).
    pub params: Params,
    /// Bounds of the controls and the fits (`fixed` is not used: see `locked`).
    pub bounds: ParamSpace,
    /// Locked parameters are fixed at their current value in the next fit.
    pub locked: [bool; 6],
    /// How the Fit button fits.
    pub settings: FitSettings,
    /// The fits on show (None before any run or report).
    pub results: Option<FitRun>,
    /// Bumped whenever `results` changes.
    pub results_rev: u64,
    /// The channel the cross-term view applies the current parameters to.
    pub cross_channel: Option<Channel>,
    /// Whose residuals the residual plot and the hemisphere's model panel show.
    pub residual_source: ResidualSource,
    /// Which curves the main plot shows.
    pub show: Show,
    /// The main plot: curves or hemisphere, and the hemisphere's incidence span.
    pub plot: PlotChoice,
    /// The lower panel's tab on show.
    pub tab: Tab,
    /// The text of the file fields.
    pub paths: Paths,
    /// What the error panel shows (None: no error to show).
    pub error: Option<ErrorReport>,
    /// The last thing that went well, for the status line.
    pub notice: Option<String>,
    /// What the plots and tables show, computed from the fields above.
    pub views: Views,
    /// A second model's fits and curves over the first's.
    pub overlay: super::overlay::Overlay,
    /// How data files in NIST's Mueller layout are read (their material label, `skip_bad`).
    pub load: crate::data::LoadOptions,
}

impl Default for ViewerState {
    fn default() -> Self {
        Self::new()
    }
}

impl ViewerState {
    /// Nothing loaded, the start parameters and the thesis bounds.
    pub fn new() -> Self {
        Self {
            data: None,
            selection: Selection::default(),
            groups: Vec::new(),
            scene: None,
            scene_error: None,
            scene_rev: 0,
            params: START_PARAMS,
            bounds: ParamSpace::default(),
            locked: [false; 6],
            settings: FitSettings::default(),
            results: None,
            results_rev: 0,
            cross_channel: None,
            residual_source: ResidualSource::default(),
            show: Show::default(),
            plot: PlotChoice::default(),
            tab: Tab::default(),
            paths: Paths {
                png: "rrfit_view.png".into(),
                params: "params.json".into(),
                report: "report.json".into(),
                ..Default::default()
            },
            error: None,
            notice: None,
            views: Views::default(),
            overlay: Default::default(),
            load: Default::default(),
        }
    }

    /// A state showing `dataset` with the default selection.
    pub fn with_dataset(dataset: Dataset) -> Self {
        let mut s = Self::new();
        s.set_dataset(dataset);
        s
    }

    /// Shows a new data set: the first material and wavelength, channel pp where there is one,
    /// every incident angle. Results of another file stay on show until the next fit.
    pub fn set_dataset(&mut self, dataset: Dataset) {
        self.paths.data = dataset.source.clone();
        self.data = Some(LoadedData::new(dataset));
        self.selection = Selection::default();
        self.set_selection(Selection::default());
    }

    /// The choices the picker offers for `sel` (after `normalize`).
    pub fn choices_for(&self, sel: &Selection) -> Choices {
        let Some(data) = &self.data else {
            return Choices::default();
        };
        let mut c = Choices {
            materials: data.dataset.materials(),
            ..Default::default()
        };
        for e in &data.summary {
            if Some(&e.material) != sel.material.as_ref() {
                continue;
            }
            if !c
                .wavelengths
                .iter()
                .any(|&w| same_wavelength(w, e.wavelength_um))
            {
                c.wavelengths.push(e.wavelength_um);
            }
            if !sel
                .wavelength_um
                .is_some_and(|w| same_wavelength(w, e.wavelength_um))
            {
                continue;
            }
            c.channels.push(e.channel);
        }
        c.wavelengths.sort_by(f64::total_cmp);
        c
    }

    /// The incidence groups of the selected material, wavelength and channel (every row, the
    /// default grouping: discrete angles, or 10-degree bins for many incidences).
    pub fn group_choices_for(&self, sel: &Selection) -> Vec<GroupChoice> {
        let Some(data) = &self.data else {
            return Vec::new();
        };
        let full = SceneSelector {
            material: sel.material.clone(),
            wavelength_um: sel.wavelength_um,
            channels: sel.channel.into_iter().collect(),
            ..Default::default()
        };
        let Ok(scene) = data.dataset.select(&full) else {
            return Vec::new();
        };
        scene
            .groups()
            .into_iter()
            .map(|g| GroupChoice {
                angle_deg: g.angle_deg(),
                n_points: g.points.len(),
                label: g.label,
            })
            .collect()
    }

    /// The choices for the current selection.
    pub fn choices(&self) -> Choices {
        self.choices_for(&self.selection)
    }

    /// Makes a selection valid for the loaded data: an unknown material, wavelength or channel
    /// becomes the first available one (pp preferred); when any of them changed from the current
    /// selection, every incident angle is chosen, else those chosen that exist.
    pub fn normalize(&self, mut sel: Selection) -> Selection {
        let all = self.choices_for(&Selection::default());
        if !sel
            .material
            .as_ref()
            .is_some_and(|m| all.materials.contains(m))
        {
            sel.material = all.materials.first().cloned();
        }
        let c = self.choices_for(&sel);
        sel.wavelength_um = match sel.wavelength_um {
            Some(w) if c.wavelengths.iter().any(|&x| same_wavelength(x, w)) => c
                .wavelengths
                .iter()
                .copied()
                .find(|&x| same_wavelength(x, w)),
            _ => c.wavelengths.first().copied(),
        };
        let c = self.choices_for(&sel);
        if !sel.channel.is_some_and(|ch| c.channels.contains(&ch)) {
            sel.channel = if c.channels.contains(&PREFERRED_CHANNEL) {
                Some(PREFERRED_CHANNEL)
            } else {
                c.channels.first().copied()
            };
        }
        let same_scene = sel.material == self.selection.material
            && sel.wavelength_um == self.selection.wavelength_um
            && sel.channel == self.selection.channel
            && self.scene_rev > 0;
        let available: Vec<f64> = self
            .group_choices_for(&sel)
            .iter()
            .map(|g| g.angle_deg)
            .collect();
        sel.theta_i_deg = if same_scene {
            available
                .iter()
                .copied()
                .filter(|&t| sel.theta_i_deg.iter().any(|&x| same_angle(x, t)))
                .collect()
        } else {
            available
        };
        sel
    }

    /// Takes a new selection (normalized) and selects its scene.
    pub fn set_selection(&mut self, sel: Selection) {
        let sel = self.normalize(sel);
        self.groups = self.group_choices_for(&sel);
        self.selection = sel;
        self.reselect();
        let channels = self.choices().channels;
        if !self
            .cross_channel
            .is_some_and(|c| channels.contains(&c) && Some(c) != self.selection.channel)
        {
            self.cross_channel = default_cross_channel(&channels, self.selection.channel);
        }
    }

    /// The selector of the current selection, for `Dataset::select`.
    pub fn selector(&self) -> SceneSelector {
        SceneSelector {
            material: self.selection.material.clone(),
            wavelength_um: self.selection.wavelength_um,
            channels: self.selection.channel.into_iter().collect(),
            theta_i_deg: Some(self.selection.theta_i_deg.clone()),
            truncate_backscatter: self.selection.truncate_backscatter,
            ..Default::default()
        }
    }

    fn reselect(&mut self) {
        self.scene_rev += 1;
        self.scene = None;
        self.scene_error = None;
        let Some(data) = &self.data else {
            return;
        };
        if self.selection.theta_i_deg.is_empty() {
            self.scene_error = Some("no incidence group chosen".into());
            return;
        }
        match data.dataset.select(&self.selector()) {
            Ok(scene) => self.scene = Some(scene),
            Err(e) => self.scene_error = Some(e.to_string()),
        }
    }

    /// Sets one parameter (index in `PARAM_NAMES` order), kept within its bounds.
    pub fn set_param(&mut self, i: usize, value: f64) {
        let mut a = self.params.to_array();
        if let Some(v) = a.get_mut(i)
            && value.is_finite()
        {
            *v = value.clamp(self.bounds.lo[i], self.bounds.hi[i]);
        }
        self.params = Params::from_array(a);
        self.show.current = true;
    }

    /// Sets all six parameters, each kept within its bounds.
    pub fn set_params(&mut self, p: Params) {
        for (i, v) in p.to_array().into_iter().enumerate() {
            self.set_param(i, v);
        }
    }

    /// Changes the bounds of one parameter, with the CLI's checks (`--bounds`); the parameter
    /// is moved inside them.
    pub fn set_bounds(&mut self, i: usize, lo: f64, hi: f64) -> Result<(), ParamError> {
        let name = PARAM_NAMES.get(i).copied().unwrap_or("?");
        self.bounds = self
            .bounds
            .clone()
            .with_bounds(&format!("{name}={lo:e}:{hi:e}"))?;
        let v = self.params.to_array()[i];
        self.set_param(i, v);
        Ok(())
    }

    /// The parameter space of the next fit: the bounds, with the locked parameters fixed at
    /// their current values.
    pub fn fit_space(&self) -> ParamSpace {
        let mut space = self.bounds.clone();
        let p = self.params.to_array();
        for ((fixed, locked), v) in space.fixed.iter_mut().zip(self.locked).zip(p) {
            *fixed = locked.then_some(v);
        }
        space
    }

    /// Shows the results of a finished (or cancelled) fit run; the controls take its 'all'
    /// parameters (locked ones stay), and the current curve is hidden behind the fits until a
    /// control moves.
    pub fn set_results(&mut self, run: FitRun) {
        if let Some(p) = run.lead_params() {
            let mut a = self.params.to_array();
            for (i, v) in p.to_array().into_iter().enumerate() {
                if !self.locked[i] {
                    a[i] = v;
                }
            }
            self.set_params(Params::from_array(a));
            self.show.current = false;
        }
        self.results = Some(run);
        self.results_rev += 1;
        self.residual_source = ResidualSource::Current;
        self.tab = Tab::Results;
    }

    /// Drops the results on show.
    pub fn clear_results(&mut self) {
        self.results = None;
        self.results_rev += 1;
    }

    /// Whether the results on show were made on the selected material, wavelength, channel and
    /// truncation (only then are their curves drawn over the data, with the results' model).
    pub fn results_match_scene(&self) -> bool {
        let (Some(run), Some(scene)) = (&self.results, &self.scene) else {
            return false;
        };
        run.fits.material == scene.material
            && same_wavelength(run.fits.wavelength_um, scene.wavelength_um)
            && run.fits.channels == scene.channels
            && run.fits.truncate_backscatter == scene.truncate_backscatter
    }

    /// Shows an error in the error panel (the window keeps working).
    pub fn fail(&mut self, title: impl Into<String>, message: impl std::fmt::Display) {
        self.error = Some(ErrorReport {
            title: title.into(),
            message: message.to_string(),
        });
        self.notice = None;
    }

    /// Notes something that went well in the status line.
    pub fn note(&mut self, message: impl Into<String>) {
        self.notice = Some(message.into());
    }

    /// Recomputes what the plots and tables show, where anything it depends on changed.
    pub fn refresh_views(&mut self) {
        let mut views = std::mem::take(&mut self.views);
        views.refresh(self);
        self.views = views;
        self.overlay.refresh(self.scene.as_ref(), self.scene_rev);
    }

    /// The log error delta of the current parameters over the scene (inf without a scene).
    pub fn delta(&self) -> f64 {
        self.views.delta
    }
}

/// The channel the cross-term view starts on: the other of ss/pp, then unpolarized, then any.
fn default_cross_channel(channels: &[Channel], current: Option<Channel>) -> Option<Channel> {
    let order = match current {
        Some(Channel::Ss) => [Channel::Pp, Channel::Unpolarized, Channel::Ss],
        Some(Channel::Pp) => [Channel::Ss, Channel::Unpolarized, Channel::Pp],
        _ => [Channel::Ss, Channel::Pp, Channel::Unpolarized],
    };
    order
        .into_iter()
        .chain(channels.iter().copied())
        .find(|c| channels.contains(c) && Some(*c) != current)
}
