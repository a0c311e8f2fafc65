//! The model comparison of `rrfit fit --model rr,classic,...`: one scene fitted with each model
//! (the same seed, options, bounds and convention), one row per fit label with every model's
//! delta, the model of the least delta, and each model's parameters at a bound.

use std::fmt;
use std::str::FromStr;

use serde_json::{Value, json};

use crate::data::GroupRule;
use crate::fit::SceneFits;
use crate::model::{ModelKind, ModelSpec};

use super::json::report_json;
use super::tables::Table;

/// Every model rrfit fits, in the order the CLI and the viewer list them (`ModelKind::ALL`).
pub fn all_models() -> Vec<ModelKind> {
    ModelKind::ALL.to_vec()
}

/// Why a model list does not parse.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ModelListError {
    /// An item that names no model, with `ModelKind::from_str`'s message.
    #[error("{0}")]
    Unknown(String),
    /// A model named twice (its name).
    #[error("model '{0}' is listed twice")]
    Repeated(String),
    /// A list with no item.
    #[error("no model given (expected e.g. rr or rr,classic)")]
    Empty,
}

/// One model or several to compare, as given ("rr" or "rr,classic"), in that order, each once.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelList(pub Vec<ModelKind>);

impl ModelList {
    /// The first model (the one a single-model run fits).
    pub fn first(&self) -> ModelKind {
        self.0.first().copied().unwrap_or_default()
    }

    /// Whether several models are to be compared.
    pub fn is_comparison(&self) -> bool {
        self.0.len() > 1
    }
}

impl Default for ModelList {
    fn default() -> Self {
        Self(vec![ModelKind::default()])
    }
}

impl FromStr for ModelList {
    type Err = ModelListError;
    /// Each comma-separated item through `ModelKind::from_str`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut out: Vec<ModelKind> = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let k: ModelKind = part.parse().map_err(ModelListError::Unknown)?;
            if out.contains(&k) {
                return Err(ModelListError::Repeated(k.name().to_string()));
            }
            out.push(k);
        }
        if out.is_empty() {
            return Err(ModelListError::Empty);
        }
        Ok(Self(out))
    }
}

impl fmt::Display for ModelList {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = self.0.iter().map(|k| k.name()).collect();
        f.write_str(&names.join(","))
    }
}

/// One model's fits of a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelRun {
    /// The model and the channel convention the fits used.
    pub spec: ModelSpec,
    /// The scene's fits (per group and 'all') with this model.
    pub fits: SceneFits,
}

/// One fit label ("20", a group label, "all") across the models.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ComparisonRow {
    /// The fit label the row matches in every run.
    pub label: String,
    /// delta per model, in the order of [`Comparison::models`] (None: no fit of this label).
    pub log_error: Vec<Option<f64>>,
    /// The models of the least finite delta (several only on an exact tie; none when no
    /// model has a finite delta).
    pub best: Vec<ModelKind>,
    /// Per model, its free parameters at a bound ("q=lo").
    pub at_bounds: Vec<Vec<String>>,
}

/// The comparison of several models' fits of one scene.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// The models compared, in the order of the runs (and of every row's per-model lists).
    pub models: Vec<ModelKind>,
    /// One row per fit label, in the order the runs hold them (the first run's first).
    pub rows: Vec<ComparisonRow>,
}

/// The models whose delta is the least finite one (several only on an exact tie; none when no
/// delta is finite).
pub fn least(models: &[ModelKind], deltas: &[Option<f64>]) -> Vec<ModelKind> {
    let min = deltas
        .iter()
        .flatten()
        .copied()
        .filter(|d| d.is_finite())
        .fold(f64::INFINITY, f64::min);
    if !min.is_finite() {
        return Vec::new();
    }
    models
        .iter()
        .zip(deltas)
        .filter(|(_, d)| **d == Some(min))
        .map(|(m, _)| *m)
        .collect()
}

impl Comparison {
    /// Rows matched by fit label (labels are opaque strings).
    pub fn new(runs: &[ModelRun]) -> Self {
        let models: Vec<ModelKind> = runs.iter().map(|r| r.spec.kind).collect();
        let mut labels: Vec<&str> = Vec::new();
        for f in runs.iter().flat_map(|r| &r.fits.fits) {
            if !labels.contains(&f.label.as_str()) {
                labels.push(&f.label);
            }
        }
        let rows = labels
            .into_iter()
            .map(|label| {
                let fits: Vec<_> = runs
                    .iter()
                    .map(|r| r.fits.fits.iter().find(|f| f.label == label))
                    .collect();
                let log_error: Vec<Option<f64>> =
                    fits.iter().map(|f| f.map(|f| f.log_error)).collect();
                ComparisonRow {
                    label: label.to_string(),
                    best: least(&models, &log_error),
                    log_error,
                    at_bounds: fits
                        .iter()
                        .map(|f| f.map(|f| f.at_bounds.clone()).unwrap_or_default())
                        .collect(),
                }
            })
            .collect();
        Self { models, rows }
    }

    /// How many rows `model` wins (alone or on a tie).
    pub fn wins(&self, model: ModelKind) -> usize {
        self.rows.iter().filter(|r| r.best.contains(&model)).count()
    }

    /// The table: delta per model, the best model, the parameters at bounds per model.
    pub fn table(&self) -> Table {
        let mut header = vec!["fit".to_string()];
        header.extend(self.models.iter().map(|m| format!("delta {m}")));
        header.push("best".into());
        header.extend(self.models.iter().map(|m| format!("at bounds {m}")));
        let rows = self
            .rows
            .iter()
            .map(|r| {
                let mut row = vec![r.label.clone()];
                row.extend(r.log_error.iter().map(|d| delta_cell(*d)));
                row.push(best_cell(&r.best));
                row.extend(r.at_bounds.iter().map(|b| bounds_cell(b)));
                row
            })
            .collect();
        let wins: Vec<String> = self
            .models
            .iter()
            .map(|&m| format!("{m} {} of {}", self.wins(m), self.rows.len()))
            .collect();
        Table {
            header,
            rows,
            notes: vec![
                format!(
                    "delta: log error (thesis Eq. 29) of each model's fit; best: the least \
                     (rows won: {})",
                    wins.join(", ")
                ),
                "every model fitted on the same points with the same seed, candidates, top K, \
                 bounds and convention"
                    .into(),
            ],
        }
    }
}

/// A delta with four decimals as the parameter tables print it; "-" for no fit.
pub fn delta_cell(d: Option<f64>) -> String {
    d.map_or("-".to_string(), |d| format!("{d:.4}"))
}

/// The winning model(s), "=" between tied ones; "-" when none has a finite delta.
pub fn best_cell(best: &[ModelKind]) -> String {
    if best.is_empty() {
        return "-".into();
    }
    best.iter().map(|m| m.name()).collect::<Vec<_>>().join("=")
}

/// Parameters at a bound, space-separated; "-" for none.
pub fn bounds_cell(b: &[String]) -> String {
    if b.is_empty() {
        "-".into()
    } else {
        b.join(" ")
    }
}

/// The JSON report of a comparison: the layout of `report_json` for the first model (so that
/// readers of single reports read it), every model's fits in `fits` (each with its `model`),
/// the models in `models` and the table's rows in `comparison`.
pub fn comparison_json(data_file: &str, grouping: &GroupRule, runs: &[ModelRun]) -> Value {
    let Some(first) = runs.first() else {
        return Value::Null;
    };
    let mut report = report_json(data_file, first.spec, grouping, &first.fits);
    let fits: Vec<Value> = runs
        .iter()
        .flat_map(
            |r| match report_json(data_file, r.spec, grouping, &r.fits)["fits"].take() {
                Value::Array(v) => v,
                _ => Vec::new(),
            },
        )
        .collect();
    report["fits"] = Value::Array(fits);
    report["models"] = json!(runs.iter().map(|r| r.spec.kind).collect::<Vec<_>>());
    report["setup_s_by_model"] = runs
        .iter()
        .map(|r| (r.spec.kind.name().to_string(), json!(r.fits.setup_s)))
        .collect::<serde_json::Map<_, _>>()
        .into();
    report["comparison"] = json!(Comparison::new(runs));
    report
}
