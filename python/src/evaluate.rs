//! `evaluate`: the columns of `rrfit eval` at arrays of geometries.

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rrfit::model::{Channel, ModelSpec, Params};

use crate::data::ARRAYS;
use crate::errors::{data_error, input_error, parse};

/// The model's polarization factors, D and f of `polarization` at each geometry (degrees),
/// as the columns of `rrfit eval`; the angles are validated as a geometry file's are.
#[pyfunction]
#[pyo3(signature = (params, theta_i, theta_s, phi_s, *, polarization, model="rr",
    convention="thesis"))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate<'py>(
    py: Python<'py>,
    params: &str,
    theta_i: PyReadonlyArray1<'py, f64>,
    theta_s: PyReadonlyArray1<'py, f64>,
    phi_s: PyReadonlyArray1<'py, f64>,
    polarization: &str,
    model: &str,
    convention: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let params: Params = parse(py, "params", params)?;
    let channel: Channel = parse(py, "polarization", polarization)?;
    let spec = ModelSpec {
        kind: parse(py, "model", model)?,
        convention: parse(py, "convention", convention)?,
    };
    let (ti, ts, ps) = (theta_i.as_slice()?, theta_s.as_slice()?, phi_s.as_slice()?);
    if ti.len() != ts.len() || ti.len() != ps.len() {
        return Err(input_error(
            py,
            "theta_i, theta_s and phi_s differ in length",
        ));
    }
    let text = geometry_csv(ti, ts, ps);
    let table = py.detach(|| {
        rrfit::data::parse_geometry_bytes(text.as_bytes(), ARRAYS)
            .map(|rows| rrfit::cli::evaluate(spec, &params, channel, &rows))
    });
    let table = table.map_err(|e| data_error(py, &e))?;
    let d = PyDict::new(py);
    for (k, name) in table.names.iter().enumerate() {
        let column: Vec<f64> = table.rows.iter().map(|r| r[k]).collect();
        d.set_item(name, PyArray1::from_vec(py, column))?;
    }
    Ok(d)
}

/// The angles as a geometry file's text (`{:e}` parses back to the same f64).
fn geometry_csv(ti: &[f64], ts: &[f64], ps: &[f64]) -> String {
    let mut s = String::from("theta_i_deg,theta_s_deg,phi_s_deg\n");
    for ((a, b), c) in ti.iter().zip(ts).zip(ps) {
        s.push_str(&format!("{a:e},{b:e},{c:e}\n"));
    }
    s
}
