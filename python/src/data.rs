//! Data files and scenes: `load`, a data set from columns (validated as a file's rows are),
//! and scene selection.

use std::sync::Arc;

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rrfit::data::{Dataset, GroupRule, LoadOptions, Scene, SceneSelector, ThetaBins};
use rrfit::model::Channel;

use crate::errors::{data_error, input_error, parse};

/// The source name of a data set made from arrays: its rows are numbered from 0 in errors.
pub const ARRAYS: &str = "<arrays>";

/// A validated data set: every row of a file in either layout, or of columns.
#[pyclass(name = "Data", module = "rrfit._rrfit", frozen)]
pub struct PyData {
    pub dataset: Arc<Dataset>,
    /// One line on rows of a Mueller file skipped with `skip_bad`, if any.
    #[pyo3(get)]
    pub skipped_note: Option<String>,
}

/// Loads a data file in either layout (ours or NIST's Mueller layout, found from its header).
#[pyfunction]
#[pyo3(signature = (path, *, material=None, skip_bad=false))]
pub fn load(
    py: Python<'_>,
    path: std::path::PathBuf,
    material: Option<String>,
    skip_bad: bool,
) -> PyResult<PyData> {
    let opts = LoadOptions { material, skip_bad };
    let loaded = py
        .detach(|| rrfit::data::load_file_with(&path, &opts))
        .map_err(|e| data_error(py, &e))?;
    Ok(PyData {
        skipped_note: loaded.skipped_note(),
        dataset: Arc::new(loaded.dataset),
    })
}

/// A number as a data file would hold it: plain where that is short, else with an exponent;
/// either way it parses back to the same f64.
fn number_text(v: f64) -> String {
    if v == 0.0 || (1e-5..1e16).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The columns as the CSV text of a data file, so that they pass the file's own validation.
fn columns_csv(cols: &Columns<'_>) -> Result<Vec<u8>, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(rrfit::data::COLUMNS)?;
    for i in 0..cols.brdf.len() {
        let numbers = [
            cols.wavelength_um[i],
            cols.theta_i[i],
            cols.theta_s[i],
            cols.phi_s[i],
            cols.brdf[i],
        ]
        .map(number_text);
        let [wl, ti, ts, ps, b] = numbers;
        w.write_record([
            &cols.material[i],
            &wl,
            &cols.polarization[i],
            &ti,
            &ts,
            &ps,
            &b,
        ])?;
    }
    w.into_inner().map_err(|e| e.into_error().into())
}

/// The seven columns of a data set, each of one length.
struct Columns<'a> {
    material: &'a [String],
    wavelength_um: &'a [f64],
    polarization: &'a [String],
    theta_i: &'a [f64],
    theta_s: &'a [f64],
    phi_s: &'a [f64],
    brdf: &'a [f64],
}

#[pymethods]
impl PyData {
    /// A data set from columns of equal length, validated as the rows of a file are (errors
    /// name the row, counted from 0, and the column).
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    fn from_columns(
        py: Python<'_>,
        material: Vec<String>,
        wavelength_um: PyReadonlyArray1<'_, f64>,
        polarization: Vec<String>,
        theta_i: PyReadonlyArray1<'_, f64>,
        theta_s: PyReadonlyArray1<'_, f64>,
        phi_s: PyReadonlyArray1<'_, f64>,
        brdf: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<PyData> {
        let cols = Columns {
            material: &material,
            wavelength_um: wavelength_um.as_slice()?,
            polarization: &polarization,
            theta_i: theta_i.as_slice()?,
            theta_s: theta_s.as_slice()?,
            phi_s: phi_s.as_slice()?,
            brdf: brdf.as_slice()?,
        };
        let n = cols.brdf.len();
        let lengths = [
            cols.material.len(),
            cols.wavelength_um.len(),
            cols.polarization.len(),
            cols.theta_i.len(),
            cols.theta_s.len(),
            cols.phi_s.len(),
        ];
        if lengths.iter().any(|&l| l != n) {
            return Err(input_error(
                py,
                format!("columns of different lengths: {lengths:?} and brdf {n}"),
            ));
        }
        let text = columns_csv(&cols).map_err(|e| input_error(py, e.to_string()))?;
        let dataset = rrfit::data::parse_bytes(&text, ARRAYS).map_err(|e| data_error(py, &e))?;
        Ok(PyData {
            dataset: Arc::new(dataset),
            skipped_note: None,
        })
    }

    fn __len__(&self) -> usize {
        self.dataset.rows.len()
    }

    /// The path as given to `load`, or "<arrays>".
    #[getter]
    fn source(&self) -> &str {
        &self.dataset.source
    }

    /// Distinct materials, in order of first appearance.
    fn materials(&self) -> Vec<String> {
        self.dataset.materials()
    }

    /// Distinct wavelengths in micrometres, ascending.
    fn wavelengths(&self) -> Vec<f64> {
        self.dataset.wavelengths()
    }

    /// Distinct channels.
    fn channels(&self) -> Vec<String> {
        self.dataset
            .channels()
            .iter()
            .map(|c| c.name().to_string())
            .collect()
    }

    /// The rows as columns: numbers as float64 arrays, labels as lists of str, `line` the
    /// 1-based line of each row in its file.
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rows = &self.dataset.rows;
        let d = PyDict::new(py);
        let material: Vec<&str> = rows.iter().map(|r| &*r.material).collect();
        d.set_item("material", material)?;
        set_numbers(&d, "wavelength_um", rows.iter().map(|r| r.wavelength_um))?;
        let channel: Vec<&str> = rows.iter().map(|r| r.channel.name()).collect();
        d.set_item("polarization", channel)?;
        set_numbers(&d, "theta_i_deg", rows.iter().map(|r| r.theta_i_deg))?;
        set_numbers(&d, "theta_s_deg", rows.iter().map(|r| r.theta_s_deg))?;
        set_numbers(&d, "phi_s_deg", rows.iter().map(|r| r.phi_s_deg))?;
        set_numbers(&d, "brdf", rows.iter().map(|r| r.brdf))?;
        let line: Vec<u64> = rows.iter().map(|r| r.line).collect();
        d.set_item("line", PyArray1::from_vec(py, line))?;
        Ok(d)
    }

    /// The data in rrfit's CSV layout.
    fn to_csv(&self) -> String {
        self.dataset.to_csv()
    }

    /// The scene of one material, wavelength and channel (several channels: a joint scene),
    /// as `rrfit fit`'s `--material`, `--wavelength`, `--polarization`/`--channels`,
    /// `--theta-i`, `--theta-i-bins` and `--truncate-backscatter` select it.
    #[pyo3(signature = (*, material=None, wavelength=None, channels=Vec::new(), theta_i=None,
        theta_i_bins=None, truncate_backscatter=false))]
    #[allow(clippy::too_many_arguments)]
    fn select(
        &self,
        py: Python<'_>,
        material: Option<String>,
        wavelength: Option<f64>,
        channels: Vec<String>,
        theta_i: Option<Vec<f64>>,
        theta_i_bins: Option<String>,
        truncate_backscatter: bool,
    ) -> PyResult<PyScene> {
        let channels = channels
            .iter()
            .map(|c| parse::<Channel>(py, "polarization", c))
            .collect::<PyResult<Vec<_>>>()?;
        let grouping = match theta_i_bins {
            Some(t) => GroupRule::Bins(
                ThetaBins::parse(&t)
                    .map_err(|e| input_error(py, format!("theta_i_bins={t:?}: {e}")))?,
            ),
            None => GroupRule::Discrete,
        };
        let selector = SceneSelector {
            material,
            wavelength_um: wavelength,
            channels,
            theta_i_deg: theta_i,
            truncate_backscatter,
            grouping,
        };
        let scene = self
            .dataset
            .select(&selector)
            .map_err(|e| data_error(py, &e))?;
        Ok(PyScene {
            scene: Arc::new(scene),
        })
    }
}

/// Sets `d[name]` to a float64 array of `values`.
fn set_numbers(
    d: &Bound<'_, PyDict>,
    name: &str,
    values: impl Iterator<Item = f64>,
) -> PyResult<()> {
    d.set_item(name, PyArray1::from_vec(d.py(), values.collect()))
}

/// The points of one material, wavelength and channel (or channels, for a joint fit), grouped
/// by incident angle.
#[pyclass(name = "Scene", module = "rrfit._rrfit", frozen)]
pub struct PyScene {
    pub scene: Arc<Scene>,
}

#[pymethods]
impl PyScene {
    fn __len__(&self) -> usize {
        self.scene.points.len()
    }

    /// E.g. "glossy paint, 0.6328 um, pp".
    #[getter]
    fn label(&self) -> String {
        self.scene.label()
    }

    #[getter]
    fn source(&self) -> &str {
        &self.scene.source
    }

    #[getter]
    fn material(&self) -> &str {
        &self.scene.material
    }

    #[getter]
    fn wavelength_um(&self) -> f64 {
        self.scene.wavelength_um
    }

    #[getter]
    fn channels(&self) -> Vec<String> {
        self.scene
            .channels
            .iter()
            .map(|c| c.name().to_string())
            .collect()
    }

    /// The distinct incident angles, degrees.
    #[getter]
    fn theta_i_deg(&self) -> Vec<f64> {
        self.scene.theta_i_deg.clone()
    }

    /// The incidence groups' labels, as the per-group fits are labelled.
    #[getter]
    fn groups(&self) -> Vec<String> {
        self.scene.groups().into_iter().map(|g| g.label).collect()
    }

    /// A note on how the incidences were grouped, where that needs saying.
    #[getter]
    fn grouping_note(&self) -> Option<String> {
        self.scene.grouping_note.clone()
    }

    /// The points as columns (float64 arrays; `polarization` a list of str).
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.scene.points;
        let d = PyDict::new(py);
        set_numbers(&d, "theta_i_deg", p.iter().map(|p| p.theta_i_deg))?;
        set_numbers(&d, "theta_s_deg", p.iter().map(|p| p.theta_s_deg))?;
        set_numbers(&d, "phi_s_deg", p.iter().map(|p| p.phi_s_deg))?;
        set_numbers(&d, "brdf", p.iter().map(|p| p.brdf))?;
        let channel: Vec<&str> = p.iter().map(|p| p.channel.name()).collect();
        d.set_item("polarization", channel)?;
        Ok(d)
    }
}
