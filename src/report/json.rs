//! The fit report as JSON (field names are part of the interface: others read them), and
//! reading a report back.

use serde::{Deserialize, Serialize};

use crate::data::GroupRule;
use crate::fit::{FitResult, SceneFits, SkippedFit};
use crate::model::{Channel, Convention, ModelKind, ModelSpec};

use super::cross::{GroupFit, SourceFits};

/// A fit report: what `rrfit fit --json` and the viewer write, and what the viewer and
/// `rrfit cross` read back. Fields absent from reports of earlier versions take their defaults.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Report {
    /// The version of rrfit that wrote the report (empty when absent).
    #[serde(default)]
    pub rrfit_version: String,
    /// The path of the data file the fits were made on, as given.
    pub data_file: String,
    /// What was fitted: material, wavelength, channels, convention, model, grouping.
    pub scene: ReportScene,
    /// Seconds of set-up before the first fit.
    #[serde(default)]
    pub setup_s: f64,
    /// The per-group and 'all' fits; a comparison report holds the other models' fits too.
    pub fits: Vec<ReportFit>,
    /// Fits not run (groups, or the whole scene, with too few points), with why.
    #[serde(default)]
    pub skipped: Vec<SkippedFit>,
    /// How the scene's incidences were grouped, where that needs saying (one line each).
    #[serde(default)]
    pub notes: Vec<String>,
}

/// The report's scene. `grouping` is the scene's rule (`Scene::grouping`), so that
/// `rrfit cross` groups the data as the fits did.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReportScene {
    /// The material label.
    pub material: String,
    /// Wavelength in micrometres.
    pub wavelength_um: f64,
    /// The channels fitted: one, or several for a joint fit.
    pub channels: Vec<Channel>,
    /// The channel scale convention of the fits.
    pub convention: Convention,
    /// Whether rows with theta_s <= 0 (the backscatter side) were dropped (false when absent).
    #[serde(default)]
    pub truncate_backscatter: bool,
    /// Absent in reports written before it was recorded (the model was rr then).
    #[serde(default)]
    pub model: ModelKind,
    /// Absent in reports of rrfit before incidence groups: discrete angles.
    #[serde(default)]
    pub grouping: GroupRule,
}

/// One fit of a report: the fit's record and its model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReportFit {
    /// The fit's record, its fields written at the top level of the fit's JSON object.
    #[serde(flatten)]
    pub fit: FitResult,
    /// Absent in reports written before it was recorded: the scene's model.
    #[serde(default)]
    pub model: Option<ModelKind>,
}

impl Report {
    /// The report of the fits of one scene.
    pub fn new(data_file: &str, spec: ModelSpec, grouping: &GroupRule, sf: &SceneFits) -> Self {
        Self {
            rrfit_version: env!("CARGO_PKG_VERSION").to_string(),
            data_file: data_file.to_string(),
            scene: ReportScene {
                material: sf.material.clone(),
                wavelength_um: sf.wavelength_um,
                channels: sf.channels.clone(),
                convention: sf.convention,
                truncate_backscatter: sf.truncate_backscatter,
                model: spec.kind,
                grouping: grouping.clone(),
            },
            setup_s: sf.setup_s,
            fits: sf
                .fits
                .iter()
                .map(|f| ReportFit {
                    fit: f.clone(),
                    model: Some(spec.kind),
                })
                .collect(),
            skipped: sf.skipped.clone(),
            notes: sf.notes.clone(),
        }
    }
}

/// The report of the fits of one scene, as JSON (`Report::new`).
pub fn report_json(
    data_file: &str,
    spec: ModelSpec,
    grouping: &GroupRule,
    sf: &SceneFits,
) -> serde_json::Value {
    // A report of plain data always serializes; null would only hide a bug.
    serde_json::to_value(Report::new(data_file, spec, grouping, sf))
        .expect("a report serializes to JSON")
}

impl ReportFit {
    /// The 'all' fit (its label is [`crate::fit::FitScope::ALL_LABEL`]).
    pub fn is_all(&self) -> bool {
        self.fit.is_all()
    }
}

impl Report {
    /// The fits of the scene's model (a comparison report holds other models' fits too).
    pub fn own_fits(&self) -> impl Iterator<Item = &ReportFit> {
        self.fits
            .iter()
            .filter(|f| f.model.is_none_or(|m| m == self.scene.model))
    }

    /// The fits as a cross-term source (a report of a single channel).
    pub fn source(&self) -> Option<SourceFits> {
        let [channel] = self.scene.channels.as_slice() else {
            return None;
        };
        Some(SourceFits {
            channel: *channel,
            per_group: self
                .own_fits()
                .filter(|f| !f.is_all())
                .filter_map(|f| {
                    let r = &f.fit;
                    GroupFit::from_fit(&r.label, r.theta_i_range, &r.theta_i_deg, r.params)
                })
                .collect(),
            all: self.own_fits().find(|f| f.is_all()).map(|f| f.fit.params),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::{Correlation, TracePoint};
    use crate::refine::{StderrMethod, StopReason};

    fn scene_fits(fit: FitResult) -> SceneFits {
        SceneFits {
            material: "paint".into(),
            wavelength_um: 0.633,
            channels: vec![Channel::Pp],
            convention: Convention::Mueller,
            truncate_backscatter: false,
            setup_s: 0.25,
            fits: vec![fit],
            skipped: Vec::new(),
            notes: vec!["a note".into()],
        }
    }

    /// A fit whose record uses every field, non-finite numbers included.
    fn full_fit() -> FitResult {
        let old: Report = serde_json::from_value(minimal_report()).expect("reads");
        FitResult {
            n_points: 20,
            weighted_log_error: Some(0.11),
            at_bounds: vec!["q=lo".into()],
            stderr: [("rho_s".to_string(), Some(0.5)), ("q".to_string(), None)].into(),
            stderr_method: StderrMethod::LadSandwich,
            correlations: vec![Correlation {
                a: "s".into(),
                b: "q".into(),
                r: -0.97,
            }],
            warnings: vec!["q and s are correlated".into()],
            condition_jtj: f64::INFINITY,
            basin_count: 3,
            refinements: 4,
            candidates: 4096,
            top_k: 32,
            stop_reason: StopReason::MaxIterations,
            iterations: 200,
            search_log_error: f64::INFINITY,
            time_s: 0.75,
            trace: vec![TracePoint {
                t_s: 0.5,
                delta: 0.2,
            }],
            log_error_by_angle: vec![(30.0, 0.1)],
            ..old.fits[0].fit.clone()
        }
    }

    /// A report as an early rrfit wrote it: no version, grouping, model or counts.
    fn minimal_report() -> serde_json::Value {
        serde_json::json!({
            "data_file": "paint.csv",
            "scene": {"material": "paint", "wavelength_um": 0.633, "channels": ["pp"],
                      "convention": "mueller"},
            "fits": [{"label": "30", "theta_i_deg": [30.0], "log_error": 0.1,
                      "params": {"rho_d": 0.01, "rho_s": 1.0, "s": 0.2, "q": 2.0,
                                 "n": 1.5, "kappa": 0.0}}]
        })
    }

    #[test]
    fn a_written_report_reads_back_to_the_same_fits() {
        let sf = scene_fits(full_fit());
        let spec = ModelSpec::default();
        let text =
            serde_json::to_string(&report_json("paint.csv", spec, &GroupRule::default(), &sf))
                .expect("writes");
        let back: Report = serde_json::from_str(&text).expect("reads");
        assert_eq!(back.fits.len(), 1);
        assert_eq!(back.fits[0].fit, sf.fits[0]);
        assert_eq!(back.fits[0].model, Some(spec.kind));
        assert_eq!(back.scene.channels, sf.channels);
        assert_eq!(back.notes, sf.notes);
        assert_eq!(back.setup_s, sf.setup_s);
    }

    #[test]
    fn a_report_of_an_earlier_version_reads_with_the_defaults() {
        let rep: Report = serde_json::from_value(minimal_report()).expect("reads");
        let f = &rep.fits[0].fit;
        assert_eq!(f.params.q, 2.0);
        assert_eq!(f.log_error, 0.1);
        assert_eq!(f.stop_reason, StopReason::Converged);
        assert_eq!(f.stderr_method, StderrMethod::LeastSquares);
        assert!(f.condition_jtj.is_infinite() && f.search_log_error.is_infinite());
        assert!(f.time_s.is_nan());
        assert!(f.channels.is_empty() && f.trace.is_empty() && f.n_points == 0);
        assert_eq!(rep.scene.model, ModelKind::Rr);
        assert_eq!(rep.fits[0].model, None);
        assert!(rep.rrfit_version.is_empty() && rep.skipped.is_empty());
    }

    #[test]
    fn a_report_without_fits_params_is_refused_with_the_field() {
        let mut v = minimal_report();
        v["fits"][0]
            .as_object_mut()
            .expect("object")
            .remove("params");
        let e = serde_json::from_value::<Report>(v).expect_err("params are required");
        assert!(e.to_string().contains("params"), "{e}");
    }
}
