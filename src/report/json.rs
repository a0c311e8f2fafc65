//! The fit report as JSON (field names are part of the interface: others read them), and
//! reading a report back.

use serde::Deserialize;
use serde_json::json;

use crate::data::{GroupRule, IncidenceRange};
use crate::fit::{FitScope, SceneFits};
use crate::model::{Channel, Convention, ModelKind, ModelSpec, Params};

use super::cross::{GroupFit, SourceFits};

/// The report of the fits of one scene.
/// `grouping` is the scene's rule (`Scene::grouping`), so that `rrfit cross` groups the data
/// as the fits did.
pub fn report_json(
    data_file: &str,
    spec: ModelSpec,
    grouping: &GroupRule,
    sf: &SceneFits,
) -> serde_json::Value {
    json!({
        "rrfit_version": env!("CARGO_PKG_VERSION"),
        "data_file": data_file,
        "scene": {
            "material": sf.material,
            "wavelength_um": sf.wavelength_um,
            "channels": sf.channels,
            "convention": sf.convention,
            "truncate_backscatter": sf.truncate_backscatter,
            "model": spec.kind,
            "grouping": grouping,
        },
        "setup_s": sf.setup_s,
        "fits": fit_records(spec.kind, sf),
        "skipped": sf.skipped,
        "notes": sf.notes,
    })
}

/// Every fit as serialized, with its model (`model`) added to the record.
fn fit_records(kind: ModelKind, sf: &SceneFits) -> Vec<serde_json::Value> {
    sf.fits
        .iter()
        .map(|f| {
            let mut v = json!(f);
            if let Some(m) = v.as_object_mut() {
                m.insert("model".into(), json!(kind));
            }
            v
        })
        .collect()
}

/// What `rrfit cross` needs of a report.
#[derive(Clone, Debug, Deserialize)]
pub struct ReportIn {
    pub data_file: String,
    pub scene: SceneIn,
    pub fits: Vec<FitIn>,
}

#[derive(Clone, Debug, Deserialize)]
pub struct SceneIn {
    pub material: String,
    pub wavelength_um: f64,
    pub channels: Vec<Channel>,
    pub convention: Convention,
    pub truncate_backscatter: bool,
    /// Absent in reports of rrfit before incidence groups: discrete angles.
    #[serde(default)]
    pub grouping: GroupRule,
    /// Absent in reports written before it was recorded (the model was rr then).
    #[serde(default)]
    pub model: ModelKind,
}

#[derive(Clone, Debug, Deserialize)]
pub struct FitIn {
    pub label: String,
    pub theta_i_deg: Vec<f64>,
    /// Absent in reports of rrfit before incidence groups: the fit's (first) angle.
    #[serde(default)]
    pub theta_i_range: Option<IncidenceRange>,
    pub params: Params,
    /// Absent in reports written before it was recorded: the scene's model.
    #[serde(default)]
    pub model: Option<ModelKind>,
}

impl FitIn {
    /// The 'all' fit (its label is [`FitScope::ALL_LABEL`]).
    pub fn is_all(&self) -> bool {
        FitScope::of_label(&self.label) == FitScope::All
    }
}

impl ReportIn {
    /// The fits of the scene's model (a comparison report holds other models' fits too).
    pub fn own_fits(&self) -> impl Iterator<Item = &FitIn> {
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
                    GroupFit::from_fit(&f.label, f.theta_i_range, &f.theta_i_deg, f.params)
                })
                .collect(),
            all: self.own_fits().find(|f| f.is_all()).map(|f| f.params),
        })
    }
}
