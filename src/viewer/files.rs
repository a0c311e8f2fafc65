//! The files the viewer reads and writes: data files (the bundled examples are built into the
//! binary, so `rrfit view` works from any folder), parameter sets, fit reports (the JSON of
//! `rrfit fit --json`, read back with every field the tables show) and the plot as a PNG
//! (`report::plot::fit_plot`, the figure of `rrfit fit --out`).

use std::path::Path;

use serde::Deserialize;
use serde_json::{Value, json};

use crate::data::{DataError, Layout, LoadOptions, Loaded, load_file_with, parse_bytes};
use crate::fit::{FitResult, SceneFits};
use crate::io::{WriteError, write_atomic};
use crate::model::{Channel, Convention, ModelKind, ModelSpec, PARAM_NAMES, ParamSpace, Params};
use crate::report::json::{Report, report_json};
use crate::report::plot::{PlotError, Series, fit_plot};

use super::state::{FitRun, ViewerState};

/// A bundled data set: its path in the repository and its bytes.
#[derive(Clone, Copy, Debug)]
pub struct Example {
    pub name: &'static str,
    pub path: &'static str,
    bytes: &'static [u8],
}

/// The data set `rrfit view` opens without FILE (the one `rrfit fit` fits).
pub const DEFAULT_EXAMPLE: &str = "examples/data/glossy_paint_rr_abc.csv";

/// The bundled data sets of `examples/data` (see the README).
pub const EXAMPLES: [Example; 4] = [
    Example {
        name: "glossy paint (SCATMECH, Rayleigh-Rice ABC)",
        path: DEFAULT_EXAMPLE,
        bytes: include_bytes!("../../examples/data/glossy_paint_rr_abc.csv"),
    },
    Example {
        name: "NIST PTFE (measured)",
        path: "examples/data/nist_ptfe_inplane.csv",
        bytes: include_bytes!("../../examples/data/nist_ptfe_inplane.csv"),
    },
    Example {
        name: "polished metal (SCATMECH, Gaussian PSD)",
        path: "examples/data/polished_metal_rr_gauss.csv",
        bytes: include_bytes!("../../examples/data/polished_metal_rr_gauss.csv"),
    },
    Example {
        name: "rough dielectric (SCATMECH facets, Hyper-Cauchy)",
        path: "examples/data/rough_dielectric_facet_cauchy.csv",
        bytes: include_bytes!("../../examples/data/rough_dielectric_facet_cauchy.csv"),
    },
];

/// Why a file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error(transparent)]
    Data(#[from] DataError),
    #[error("cannot read {path}: {message}")]
    Read { path: String, message: String },
    #[error("{path}:{line}: {message}")]
    Json {
        path: String,
        line: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    Content { path: String, message: String },
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// Loads a data file (either layout, Mueller files read with `opts`); the bundled examples
/// load from the binary where the file is not on disk.
pub fn load_data(path: &str, opts: &LoadOptions) -> Result<Loaded, FileError> {
    let path = path.trim();
    let p = Path::new(path);
    if !p.exists()
        && let Some(ex) = EXAMPLES.iter().find(|e| e.path == path)
    {
        return Ok(Loaded {
            dataset: parse_bytes(ex.bytes, ex.path)?,
            layout: Layout::Rows,
            skipped: Vec::new(),
        });
    }
    Ok(load_file_with(p, opts)?)
}

fn read_text(path: &str) -> Result<String, FileError> {
    std::fs::read_to_string(path.trim()).map_err(|e| FileError::Read {
        path: path.to_string(),
        message: e.to_string(),
    })
}

fn json_error(path: &str, e: &serde_json::Error) -> FileError {
    FileError::Json {
        path: path.to_string(),
        line: e.line(),
        message: e.to_string(),
    }
}

fn to_json(path: &str, value: &Value) -> Result<String, FileError> {
    serde_json::to_string_pretty(value).map_err(|e| FileError::Content {
        path: path.to_string(),
        message: format!("cannot write JSON: {e}"),
    })
}

/// A parameter set as the viewer saves it: the six parameters, which are locked, the bounds
/// and the model.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSet {
    pub params: Params,
    /// Names of the locked parameters.
    pub locked: Vec<String>,
    pub bounds: Option<ParamSpace>,
    pub spec: Option<ModelSpec>,
}

#[derive(Deserialize)]
struct ParamSetIn {
    params: Params,
    #[serde(default)]
    locked: Vec<String>,
    #[serde(default)]
    bounds: Option<BoundsIn>,
    #[serde(default)]
    model: Option<ModelKind>,
    #[serde(default)]
    convention: Option<Convention>,
}

#[derive(Deserialize)]
struct BoundsIn {
    lo: [f64; 6],
    hi: [f64; 6],
}

/// The JSON of a parameter set.
pub fn param_set_json(st: &ViewerState) -> Value {
    let locked: Vec<&str> = PARAM_NAMES
        .iter()
        .zip(st.locked)
        .filter(|(_, l)| *l)
        .map(|(n, _)| *n)
        .collect();
    json!({
        "rrfit_version": env!("CARGO_PKG_VERSION"),
        "params": st.params,
        "locked": locked,
        "bounds": { "lo": st.bounds.lo, "hi": st.bounds.hi },
        "model": st.settings.spec.kind,
        "convention": st.settings.spec.convention,
    })
}

/// Writes the current parameters, locks, bounds and model (atomically).
pub fn save_params(path: &str, st: &ViewerState) -> Result<(), FileError> {
    let text = to_json(path, &param_set_json(st))?;
    write_atomic(Path::new(path.trim()), text.as_bytes())?;
    Ok(())
}

/// Reads a parameter set: the viewer's own JSON, a fit report (its 'all' fit, else its first),
/// a JSON object of the six parameters, or the CLI's `rho_d=..,rho_s=..,...` text.
pub fn load_params(path: &str) -> Result<ParamSet, FileError> {
    let text = read_text(path)?;
    let content = |message: String| FileError::Content {
        path: path.to_string(),
        message,
    };
    let value: Value = match serde_json::from_str(&text) {
        Ok(v) => v,
        Err(json_err) => {
            if text.trim_start().starts_with(['{', '[']) {
                return Err(json_error(path, &json_err));
            }
            let params: Params = text
                .trim()
                .parse()
                .map_err(|e| content(format!("neither JSON nor name=value pairs: {e}")))?;
            return Ok(ParamSet {
                params,
                locked: Vec::new(),
                bounds: None,
                spec: None,
            });
        }
    };
    if value.get("fits").is_some() {
        let report = parse_report(path, &value)?;
        let params = report
            .fits
            .fits
            .iter()
            .find(|f| f.is_all())
            .or(report.fits.fits.first())
            .map(|f| f.params)
            .ok_or_else(|| content("the report holds no fit".into()))?;
        return Ok(ParamSet {
            params,
            locked: Vec::new(),
            bounds: None,
            spec: Some(report.spec),
        });
    }
    if value.get("params").is_some() {
        let p: ParamSetIn = serde_json::from_value(value)
            .map_err(|e| content(format!("not an rrfit parameter set: {e}")))?;
        for name in &p.locked {
            if !PARAM_NAMES.contains(&name.as_str()) {
                return Err(content(format!("unknown locked parameter '{name}'")));
            }
        }
        let bounds = match p.bounds {
            Some(b) => Some(checked_bounds(b).map_err(content)?),
            None => None,
        };
        let spec = match (p.model, p.convention) {
            (None, None) => None,
            (k, c) => Some(ModelSpec {
                kind: k.unwrap_or_default(),
                convention: c.unwrap_or_default(),
            }),
        };
        return Ok(ParamSet {
            params: checked_params(p.params).map_err(content)?,
            locked: p.locked,
            bounds,
            spec,
        });
    }
    let params: Params = serde_json::from_value(value).map_err(|e| {
        content(format!(
            "not a parameter set, a fit report or the six parameters ({e})"
        ))
    })?;
    Ok(ParamSet {
        params: checked_params(params).map_err(content)?,
        locked: Vec::new(),
        bounds: None,
        spec: None,
    })
}

fn checked_params(p: Params) -> Result<Params, String> {
    match PARAM_NAMES
        .iter()
        .zip(p.to_array())
        .find(|(_, v)| !v.is_finite())
    {
        Some((name, v)) => Err(format!("parameter {name} = {v} is not a finite number")),
        None => Ok(p),
    }
}

fn checked_bounds(b: BoundsIn) -> Result<ParamSpace, String> {
    let text = PARAM_NAMES
        .iter()
        .zip(b.lo.iter().zip(&b.hi))
        .map(|(n, (lo, hi))| format!("{n}={lo:e}:{hi:e}"))
        .collect::<Vec<_>>()
        .join(",");
    ParamSpace::default()
        .with_bounds(&text)
        .map_err(|e| e.to_string())
}

/// A fit report read back: the scene it was made on and its fits.
#[derive(Clone, Debug)]
pub struct LoadedReport {
    pub data_file: String,
    pub spec: ModelSpec,
    pub fits: SceneFits,
}

fn parse_report(path: &str, value: &Value) -> Result<LoadedReport, FileError> {
    let content = |message: String| FileError::Content {
        path: path.to_string(),
        message,
    };
    let rep = Report::deserialize(value)
        .map_err(|e| content(format!("not an rrfit fit report ({e})")))?;
    if rep.fits.is_empty() {
        return Err(content("the report holds no fit".into()));
    }
    let scene = rep.scene;
    // A comparison report (`rrfit fit --model a,b`) holds every model's fits: the scene's
    // model's are shown.
    let fits = rep
        .fits
        .into_iter()
        .filter(|f| f.model.is_none_or(|m| m == scene.model))
        .map(|f| checked_fit(f.fit, &scene.channels))
        .collect::<Result<Vec<_>, _>>()
        .map_err(content)?;
    Ok(LoadedReport {
        data_file: rep.data_file,
        spec: ModelSpec {
            kind: scene.model,
            convention: scene.convention,
        },
        fits: SceneFits {
            material: scene.material,
            wavelength_um: scene.wavelength_um,
            channels: scene.channels,
            convention: scene.convention,
            truncate_backscatter: scene.truncate_backscatter,
            setup_s: rep.setup_s,
            fits,
            skipped: Vec::new(),
            notes: Vec::new(),
        },
    })
}

/// A fit of a report with checked parameters; a fit of a report that predates the fits'
/// own channels gets the scene's.
fn checked_fit(mut fit: FitResult, scene_channels: &[Channel]) -> Result<FitResult, String> {
    fit.params = checked_params(fit.params).map_err(|e| format!("fit {}: {e}", fit.label))?;
    if fit.channels.is_empty() {
        fit.channels = scene_channels.to_vec();
    }
    Ok(fit)
}

/// Reads a fit report (`rrfit fit --json`, or one the viewer saved).
pub fn load_report(path: &str) -> Result<LoadedReport, FileError> {
    let text = read_text(path)?;
    let value: Value = serde_json::from_str(&text).map_err(|e| json_error(path, &e))?;
    parse_report(path, &value)
}

/// Writes the report of a run, in the layout of `rrfit fit --json` (atomically).
pub fn save_report(path: &str, run: &FitRun) -> Result<(), FileError> {
    // The viewer groups by the default rule (discrete angles, automatic bins for many), which
    // `rrfit cross` resolves alike from the same data.
    let value = report_json(
        &run.data_file,
        run.spec,
        &crate::data::GroupRule::default(),
        &run.fits,
    );
    let text = to_json(path, &value)?;
    write_atomic(Path::new(path.trim()), text.as_bytes())?;
    Ok(())
}

/// The series of the PNG export, as the main plot shows them: the data; solid curves, the
/// per-angle fits where they are on show, else the current parameters; dashed, the 'all' fit.
pub fn export_series(st: &ViewerState) -> (Vec<Series>, Vec<Series>, Vec<Series>) {
    let angles = &st.views.angles;
    let data: Vec<Series> = angles.iter().map(|a| a.data.clone()).collect();
    let fits: Vec<Series> = if st.show.per_angle {
        angles.iter().filter_map(|a| a.per_angle.clone()).collect()
    } else {
        Vec::new()
    };
    let solid = if fits.is_empty() && st.show.current {
        angles.iter().map(|a| a.current.clone()).collect()
    } else {
        fits
    };
    let dashed = if st.show.all {
        angles.iter().filter_map(|a| a.all.clone()).collect()
    } else {
        Vec::new()
    };
    (data, solid, dashed)
}

/// Writes the main plot as a PNG (1000x700, the layout of `rrfit fit --out`).
pub fn export_png(path: &str, st: &ViewerState) -> Result<(), FileError> {
    let (data, solid, dashed) = export_series(st);
    let title = st
        .scene
        .as_ref()
        .map(|s| {
            format!(
                "{} ({} model, {})",
                s.label(),
                st.settings.spec.kind,
                st.settings.spec.convention
            )
        })
        .unwrap_or_default();
    fit_plot(Path::new(path.trim()), &title, &data, &solid, &dashed)?;
    Ok(())
}

/// The file actions of the window: each reports its failure in the error panel and keeps
/// what was on show.
impl ViewerState {
    /// Opens a data file; returns whether it loaded.
    pub fn open_data(&mut self, path: &str) -> bool {
        match load_data(path, &self.load) {
            Ok(loaded) => {
                let n = loaded.dataset.rows.len();
                let skipped = loaded.skipped_note();
                self.set_dataset(loaded.dataset);
                self.error = None;
                self.note(match skipped {
                    Some(s) => format!("loaded {} ({n} rows); {s}", path.trim()),
                    None => format!("loaded {} ({n} rows)", path.trim()),
                });
                true
            }
            Err(e) => {
                // Keep the path in the field, to be corrected.
                self.paths.data = path.trim().to_string();
                self.fail("Cannot open the data file", e);
                false
            }
        }
    }

    /// Opens a fit report: its fits on show, its model, and its scene selected. Its data file
    /// is opened unless the data on show hold that scene (looked up as written, then next to
    /// the report).
    pub fn open_report(&mut self, path: &str) {
        let rep = match load_report(path) {
            Ok(r) => r,
            Err(e) => {
                self.fail("Cannot load the report", e);
                return;
            }
        };
        let mut data_error = None;
        if !self.holds_scene(&rep.fits) {
            let next_to = Path::new(path.trim())
                .parent()
                .map(|d| d.join(&rep.data_file).display().to_string());
            let load = |p: &str| load_data(p, &self.load).map(|l| l.dataset);
            match load(&rep.data_file) {
                Ok(ds) => self.set_dataset(ds),
                Err(e) => match next_to.as_deref().map(load) {
                    Some(Ok(ds)) => self.set_dataset(ds),
                    _ => data_error = Some(e),
                },
            }
        }
        self.settings.spec = rep.spec;
        let mut sel = self.selection.clone();
        sel.material = Some(rep.fits.material.clone());
        sel.wavelength_um = Some(rep.fits.wavelength_um);
        sel.channel = rep.fits.channels.first().copied();
        sel.truncate_backscatter = rep.fits.truncate_backscatter;
        self.set_selection(sel);
        let n = rep.fits.fits.len();
        self.set_results(FitRun {
            fits: rep.fits,
            spec: rep.spec,
            data_file: rep.data_file.clone(),
            origin: format!("report {}", path.trim()),
            note: None,
        });
        self.paths.report = path.trim().to_string();
        match data_error {
            Some(e) => self.fail(
                "The report loaded, but not its data file",
                format!("{e} (open the data file with Open)"),
            ),
            None => {
                self.error = None;
                self.note(format!("loaded {} fits from {}", n, path.trim()));
            }
        }
    }

    /// Whether the loaded data hold the material, wavelength and channel of `fits`.
    fn holds_scene(&self, fits: &SceneFits) -> bool {
        let Some(data) = &self.data else {
            return false;
        };
        data.summary.iter().any(|e| {
            e.material == fits.material
                && crate::data::same_wavelength(e.wavelength_um, fits.wavelength_um)
                && fits.channels.contains(&e.channel)
        })
    }

    /// Saves the report of the results on show.
    pub fn save_report_file(&mut self, path: &str) {
        let Some(run) = &self.results else {
            self.fail("No report to save", "run a fit (or load a report) first");
            return;
        };
        match save_report(path, run) {
            Ok(()) => self.note(format!("saved the report to {}", path.trim())),
            Err(e) => self.fail("Cannot save the report", e),
        }
    }

    /// Loads a parameter set into the controls (its locks, bounds and model where it has them).
    pub fn load_params_file(&mut self, path: &str) {
        match load_params(path) {
            Ok(set) => {
                // The viewer's own files carry bounds: then their locks apply, none included.
                if !set.locked.is_empty() || set.bounds.is_some() {
                    self.locked = PARAM_NAMES.map(|n| set.locked.iter().any(|l| l == n));
                }
                if let Some(b) = set.bounds {
                    self.bounds = b;
                }
                if let Some(spec) = set.spec {
                    self.settings.spec = spec;
                }
                self.set_params(set.params);
                self.error = None;
                self.note(format!("loaded the parameters from {}", path.trim()));
            }
            Err(e) => self.fail("Cannot load the parameters", e),
        }
    }

    /// Saves the current parameters, locks, bounds and model.
    pub fn save_params_file(&mut self, path: &str) {
        match save_params(path, self) {
            Ok(()) => self.note(format!("saved the parameters to {}", path.trim())),
            Err(e) => self.fail("Cannot save the parameters", e),
        }
    }

    /// Exports the main plot as a PNG.
    pub fn export_png_file(&mut self, path: &str) {
        if self.scene.is_none() {
            self.fail("Nothing to export", "select a scene with data first");
            return;
        }
        match export_png(path, self) {
            Ok(()) => self.note(format!("wrote {}", path.trim())),
            Err(e) => self.fail("Cannot export the plot", e),
        }
    }
}
