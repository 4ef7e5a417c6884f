//! The fitter's derivative entry points: f and ∂f/∂θ of a model's formula
//! over a batch of pairs (gonio::fit), the GIL released during the work.

use crate::{c_rows, guard, to_py_err};
use gonio::fit::{self, Form};
use gonio::Vec3;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyList;

fn dirs(a: &PyReadonlyArray2<'_, f32>, name: &str) -> PyResult<Vec<Vec3>> {
    if a.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("'{name}' must have shape (N, 3), got {:?}", a.shape())));
    }
    Ok(c_rows(a, name)?.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect())
}

/// (f, jacobian) of `model`/`variant` at `theta` on the pairs: f flat (N·3),
/// the Jacobian flat (N·3·len(theta)), laid out (pair, channel, parameter).
#[pyfunction]
fn fit_eval_grad<'py>(
    py: Python<'py>,
    model: &str,
    variant: &str,
    theta: PyReadonlyArray1<'py, f32>,
    wi: PyReadonlyArray2<'py, f32>,
    wo: PyReadonlyArray2<'py, f32>,
) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>)> {
    let form = Form::get(model, variant).map_err(to_py_err)?;
    let (a, b) = (dirs(&wi, "wi")?, dirs(&wo, "wo")?);
    let t = theta.as_slice()?.to_vec();
    let (n, p) = (a.len(), t.len());
    let (f, jac) = py.detach(|| {
        guard("fit_eval_grad", || {
            let mut f = vec![0.0f32; 3 * n];
            let mut jac = vec![0.0f32; 3 * n * p];
            fit::eval_grad(form, &t, &a, &b, &mut f, &mut jac).map_err(to_py_err)?;
            Ok((f, jac))
        })
    })?;
    Ok((PyArray1::from_vec(py, f), PyArray1::from_vec(py, jac)))
}

/// [(model, variant, [(parameter, size), ...]), ...]: the forms with analytic derivatives.
#[pyfunction]
fn fit_forms(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let out = PyList::empty(py);
    for (m, v, form) in fit::FORMS {
        out.append((*m, *v, form.params().to_vec()))?;
    }
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fit_eval_grad, m)?)?;
    m.add_function(wrap_pyfunction!(fit_forms, m)?)?;
    Ok(())
}
