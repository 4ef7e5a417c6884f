//! Python binding of the measured-data readers and writers (`gonio._core.measured_*`).

use crate::{guard, to_py_err, CoreBsdf};
use gonio::measured::{merl, Merl, Rgl, TensorFile};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

/// The direction pairs (wi (N,3), wo (N,3), valid (N,)) of the MERL grid nodes, in file order.
#[pyfunction]
fn merl_grid(py: Python<'_>) -> PyResult<(Bound<'_, PyArray2<f32>>, Bound<'_, PyArray2<f32>>, Bound<'_, PyArray1<bool>>)> {
    let g = py.detach(|| guard("merl_grid", || Ok(merl::grid())))?;
    let n = g.len();
    let wi = PyArray2::<f32>::zeros(py, [n, 3], false);
    let wo = PyArray2::<f32>::zeros(py, [n, 3], false);
    let ok = PyArray1::<bool>::zeros(py, [n], false);
    // SAFETY: the arrays are new, contiguous and not shared yet.
    unsafe {
        let (a, b, c) = (wi.as_slice_mut()?, wo.as_slice_mut()?, ok.as_slice_mut()?);
        for (i, (x, y, v)) in g.iter().enumerate() {
            a[3 * i..3 * i + 3].copy_from_slice(&x.to_array());
            b[3 * i..3 * i + 3].copy_from_slice(&y.to_array());
            c[i] = *v;
        }
    }
    Ok((wi, wo, ok))
}

/// Write BRDF values (N, 3) float32 on the MERL grid (negative = no data) as a `.binary` file.
#[pyfunction]
fn merl_write(py: Python<'_>, path: PathBuf, values: PyReadonlyArray2<'_, f32>) -> PyResult<()> {
    let s = values.shape();
    if s[0] != merl::N || s[1] != 3 {
        return Err(PyValueError::new_err(format!("{}: MERL values must have shape ({}, 3), got ({}, {})", path.display(), merl::N, s[0], s[1])));
    }
    let v = crate::c_rows(&values, "values")?;
    let data: [Vec<f32>; 3] = std::array::from_fn(|c| (0..merl::N).map(|i| v[3 * i + c]).collect());
    py.detach(|| guard("merl_write", || merl::write_values(&path, &data).map_err(to_py_err)))
}

/// Tabulate a gonio BSDF on the MERL grid and write it as a `.binary` file.
#[pyfunction]
fn merl_export(py: Python<'_>, bsdf: &CoreBsdf, path: PathBuf) -> PyResult<()> {
    let b = bsdf.inner.bsdf.clone();
    py.detach(|| guard("merl_export", || merl::export(&*b, &path).map_err(to_py_err)))
}

/// The table of a MERL file: (N, 3) float32 BRDF values in file order (negative = no data).
#[pyfunction]
fn merl_read(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyArray2<f32>>> {
    let m = py.detach(|| guard("merl_read", || Merl::open(&path).map_err(to_py_err)))?;
    let out = PyArray2::<f32>::zeros(py, [merl::N, 3], false);
    let o = unsafe { out.as_slice_mut()? };
    o.copy_from_slice(m.values().as_flattened());
    Ok(out)
}

/// The header of a tensor file: version and fields (name, dtype, shape, offset).
#[pyfunction]
fn tensor_info(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let tf = py.detach(|| guard("tensor_info", || TensorFile::open(&path).map_err(to_py_err)))?;
    let d = PyDict::new(py);
    d.set_item("path", path.display().to_string())?;
    d.set_item("bytes", tf.size())?;
    d.set_item("version", (tf.version.0, tf.version.1))?;
    let fields = PyList::empty(py);
    for f in &tf.fields {
        let fd = PyDict::new(py);
        fd.set_item("name", &f.name)?;
        fd.set_item("dtype", f.dtype.name())?;
        fd.set_item("shape", f.shape.clone())?;
        fd.set_item("offset", f.offset)?;
        fields.append(fd)?;
    }
    d.set_item("fields", fields)?;
    if let Ok(rgl) = Rgl::from_tensor(&tf) {
        d.set_item("description", rgl.description)?;
        d.set_item("theta_i", rgl.theta_i)?;
        d.set_item("phi_i", rgl.phi_i)?;
        d.set_item("resolution", rgl.resolution.to_vec())?;
        d.set_item("spectral", rgl.spectral)?;
    }
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(merl_grid, m)?)?;
    m.add_function(wrap_pyfunction!(merl_write, m)?)?;
    m.add_function(wrap_pyfunction!(merl_export, m)?)?;
    m.add_function(wrap_pyfunction!(merl_read, m)?)?;
    m.add_function(wrap_pyfunction!(tensor_info, m)?)?;
    Ok(())
}
