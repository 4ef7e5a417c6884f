//! Thin PyO3 layer over the `gonio` crate: numpy in, numpy out, the GIL
//! released during batch work, every error a Python exception that names its
//! parameter or file, and no Rust panic crossing into Python.

use gonio::batch::{self, SampleOut};
use gonio::bsdf::{Context, TransportMode};
use gonio::catalogue::Loaded;
use gonio::params::{Default as PDefault, Dict, Kind, Value};
use gonio::{fresnel, materials, Error};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::panic::{catch_unwind, AssertUnwindSafe};

mod fit;
mod measured;
mod bssrdf_microsurface;
mod render;
mod pool;

pub fn to_py_err(e: Error) -> PyErr {
    match e {
        Error::ParameterType { .. } => PyTypeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Run `f`, turning a Rust panic into a RuntimeError (a bug report, never a crash).
pub fn guard<T>(what: &str, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default();
            Err(PyRuntimeError::new_err(format!("internal error in {what} (please report): {msg}")))
        }
    }
}

/// Convert a Python object (dict, list, tuple, numpy array, number, string) to a dictionary value.
pub fn to_value(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return Ok(Value::Int(obj.extract()?));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::Str(obj.extract()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return Ok(Value::Dict(to_dict(d, path)?));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = vec![];
        for (i, item) in obj.try_iter()?.enumerate() {
            out.push(to_value(&item?, &format!("{path}[{i}]"))?);
        }
        return Ok(Value::List(out));
    }
    // numpy scalars and arrays: go through tolist().
    if obj.hasattr("tolist")? {
        let l = obj.call_method0("tolist")?;
        if !l.is(obj) {
            return to_value(&l, path);
        }
    }
    if let Ok(x) = obj.extract::<f64>() {
        return Ok(Value::Float(x));
    }
    Err(PyTypeError::new_err(format!("'{path}': cannot use a value of type {} in a BSDF dictionary", obj.get_type().name()?)))
}

pub fn to_dict(d: &Bound<'_, PyDict>, path: &str) -> PyResult<Dict> {
    let mut out = Dict::new();
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| PyTypeError::new_err(format!("'{path}': dictionary keys must be strings")))?;
        let sub = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
        out.set(key, to_value(&v, &sub)?);
    }
    Ok(out)
}

pub fn value_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Int(i) => i.into_pyobject(py)?.into_any(),
        Value::Float(x) => x.into_pyobject(py)?.into_any(),
        Value::Str(s) => s.into_pyobject(py)?.into_any(),
        Value::List(l) => {
            let items: PyResult<Vec<_>> = l.iter().map(|x| value_to_py(py, x)).collect();
            PyList::new(py, items?)?.into_any()
        }
        Value::Dict(d) => dict_to_py(py, d)?.into_any(),
    })
}

pub fn dict_to_py<'py>(py: Python<'py>, d: &Dict) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for (k, v) in &d.0 {
        out.set_item(k, value_to_py(py, v)?)?;
    }
    Ok(out)
}

fn as_vec3s(a: &[f32]) -> &[[f32; 3]] {
    // SAFETY: [f32; 3] has the layout of three consecutive f32, alignment 4.
    unsafe { std::slice::from_raw_parts(a.as_ptr() as *const [f32; 3], a.len() / 3) }
}
fn as_vec3s_mut(a: &mut [f32]) -> &mut [[f32; 3]] {
    // SAFETY: as above.
    unsafe { std::slice::from_raw_parts_mut(a.as_mut_ptr() as *mut [f32; 3], a.len() / 3) }
}

/// Whether a batch's outputs take the columns layout: when both (N, 3) inputs
/// are columns (Fortran order, as Dr.Jit's arrays transposed), so that such a
/// caller pays no transpose on either side.
fn columns_out(a: &batch::Vecs<'_>, b: &batch::Vecs<'_>) -> bool {
    matches!((a, b), (batch::Vecs::Cols(_), batch::Vecs::Cols(_)))
}

/// The data of a new (N, 3) output array made by `pool::rows3(.., fortran)`, as the batch writes it.
fn out3(a: &mut [f32], fortran: bool) -> batch::VecsMut<'_> {
    if fortran {
        let n = a.len() / 3;
        let (x, yz) = a.split_at_mut(n);
        let (y, z) = yz.split_at_mut(n);
        batch::VecsMut::cols(x, y, z)
    } else {
        batch::VecsMut::Rows(as_vec3s_mut(a))
    }
}

/// The data of a contiguous array in place, or a TypeError that names the
/// argument (numpy's own "not contiguous or is misaligned" names none): a view
/// at an odd byte offset (`numpy.frombuffer(buf, offset=1)`) cannot be read as
/// floats in place.
pub(crate) fn data_of<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(a: &'a numpy::PyReadonlyArray<'_, T, D>, name: &str) -> PyResult<&'a [T]> {
    a.as_slice().map_err(|_| {
        let why = if a.is_aligned() { "is not contiguous" } else { "is misaligned (its data does not start at a multiple of the element size)" };
        PyTypeError::new_err(format!("'{name}' {why}: pass an aligned, contiguous copy (numpy.array(x, copy=True))"))
    })
}

/// The data of an (N, k) array in C order. `as_slice` alone also accepts a
/// Fortran-ordered array and would hand its columns over as if they were rows.
pub(crate) fn c_rows<'a, T: numpy::Element>(a: &'a PyReadonlyArray2<'_, T>, name: &str) -> PyResult<&'a [T]> {
    if !a.is_c_contiguous() {
        return Err(PyValueError::new_err(format!("'{name}' must be a C-contiguous array (numpy.ascontiguousarray)")));
    }
    data_of(a, name)
}

/// An (N, 3) float32 array as the batch reads it, in place: rows if it is
/// C-ordered, columns if it is Fortran-ordered (a transposed (3, N) array).
fn vecs<'a>(a: &'a PyReadonlyArray2<'_, f32>, name: &str) -> PyResult<batch::Vecs<'a>> {
    let n = a.shape()[0];
    if a.is_c_contiguous() {
        return Ok(batch::Vecs::Rows(as_vec3s(data_of(a, name)?)));
    }
    if a.is_fortran_contiguous() {
        let d = data_of(a, name)?;
        return Ok(batch::Vecs::cols(&d[..n], &d[n..2 * n], &d[2 * n..3 * n]));
    }
    Err(PyValueError::new_err(format!("'{name}' must be contiguous (C or Fortran order)")))
}

/// Per-pair surface coordinates: an (n, 2) float32 array read in place (rows if
/// C-ordered, columns if Fortran-ordered, such as the transpose of Mitsuba's
/// (2, N) `si.uv`); every value finite.
fn uvs<'a>(a: &'a PyReadonlyArray2<'_, f32>, n: usize) -> PyResult<batch::Uvs<'a>> {
    let s = a.shape();
    if s[1] != 2 || s[0] != n {
        return Err(PyValueError::new_err(format!("'uv' must have shape (N, 2), one (u, v) per direction (N = {n}), got shape ({}, {})", s[0], s[1])));
    }
    let fortran = !a.is_c_contiguous() && a.is_fortran_contiguous();
    if !fortran && !a.is_c_contiguous() {
        return Err(PyValueError::new_err("'uv' must be contiguous (C or Fortran order)"));
    }
    let d = data_of(a, "uv")?;
    if let Some(k) = d.iter().position(|x| !x.is_finite()) {
        let row = if fortran { k % n } else { k / 2 };
        let (u, v) = if fortran { (d[row], d[n + row]) } else { (d[2 * row], d[2 * row + 1]) };
        return Err(PyValueError::new_err(format!("'uv' must be finite: row {row} is ({u}, {v})")));
    }
    Ok(if fortran {
        batch::Uvs::cols(&d[..n], &d[n..])
    } else {
        // SAFETY: [f32; 2] has the layout of two consecutive f32, alignment 4.
        batch::Uvs::Rows(unsafe { std::slice::from_raw_parts(d.as_ptr() as *const [f32; 2], n) })
    })
}

fn check_n3(a: &PyReadonlyArray2<'_, f32>, name: &str) -> PyResult<usize> {
    let s = a.shape();
    if s[1] != 3 {
        return Err(PyValueError::new_err(format!("'{name}' must have shape (..., 3), got last dimension {}", s[1])));
    }
    Ok(s[0])
}

/// A BSDF loaded from a dictionary. Use `gonio.load`; this is the raw core object.
#[pyclass(module = "gonio._core", name = "CoreBsdf", frozen)]
pub struct CoreBsdf {
    pub inner: Loaded,
}

#[pymethods]
impl CoreBsdf {
    /// The model's `type` name.
    #[getter]
    fn r#type(&self) -> &'static str {
        self.inner.model.name
    }

    /// The lobe flags of the BSDF (bitwise OR of gonio.Lobe values).
    #[getter]
    fn flags(&self) -> u32 {
        self.inner.bsdf.flags().0
    }

    /// The dictionary the BSDF was loaded from.
    fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        dict_to_py(py, &self.inner.dict)
    }

    /// Whether the BSDF depends on the surface (u, v) (textured parameters, a btf).
    #[getter]
    fn spatially_varying(&self) -> bool {
        self.inner.bsdf.is_spatially_varying()
    }

    /// f(wi, wo) for (N, 3) float32 arrays, at per-pair surface coordinates
    /// `uv` (N, 2) if given; returns (N, 3) float32, in Fortran order (columns)
    /// when both inputs are.
    #[pyo3(signature = (wi, wo, importance=false, uv=None))]
    fn eval<'py>(&self, py: Python<'py>, wi: PyReadonlyArray2<'py, f32>, wo: PyReadonlyArray2<'py, f32>, importance: bool, uv: Option<PyReadonlyArray2<'py, f32>>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        Ok(self.eval_impl(py, wi, wo, importance, uv.as_ref())?.0)
    }

    /// pdf(wi, wo) for (N, 3) float32 arrays (at per-pair `uv` (N, 2) if given); returns (N,) float32.
    #[pyo3(signature = (wi, wo, importance=false, uv=None))]
    fn pdf<'py>(&self, py: Python<'py>, wi: PyReadonlyArray2<'py, f32>, wo: PyReadonlyArray2<'py, f32>, importance: bool, uv: Option<PyReadonlyArray2<'py, f32>>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let n = check_pair(&wi, &wo, "wi", "wo")?;
        let uv = uv.as_ref().map(|t| uvs(t, n)).transpose()?;
        // SAFETY: batch::pdf writes every element before Python sees the array.
        let out = unsafe { pool::column::<f32>(py, n)? };
        let (a, b) = (vecs(&wi, "wi")?, vecs(&wo, "wo")?);
        let o = unsafe { out.as_slice_mut()? };
        let bsdf = &*self.inner.bsdf;
        let ctx = context(importance);
        py.detach(|| guard("pdf", || {
            match uv {
                None => batch::pdf_vecs(bsdf, &ctx, a, b, o),
                Some(t) => batch::pdf_uv(bsdf, &ctx, a, b, t, o),
            }
            Ok(())
        }))?;
        Ok(out)
    }

    /// Sample wi for (N, 3) `wo` and (N, 3) uniforms `u` (at per-pair `uv`
    /// (N, 2) if given). Returns (wi (N,3), weight (N,3), pdf (N,), lobe (N,) uint32, eta (N,));
    /// wi and weight in Fortran order (columns) when both inputs are.
    #[pyo3(signature = (wo, u, importance=false, uv=None))]
    fn sample<'py>(&self, py: Python<'py>, wo: PyReadonlyArray2<'py, f32>, u: PyReadonlyArray2<'py, f32>, importance: bool, uv: Option<PyReadonlyArray2<'py, f32>>) -> PyResult<SampleArrays<'py>> {
        Ok(self.sample_impl(py, wo, u, importance, uv.as_ref())?.0)
    }

    /// Benchmarks only: `eval` and the seconds spent inside the batch kernel
    /// (the rest of a call is the binding's and Python's overhead).
    fn _eval_timed<'py>(&self, py: Python<'py>, wi: PyReadonlyArray2<'py, f32>, wo: PyReadonlyArray2<'py, f32>) -> PyResult<(Bound<'py, PyArray2<f32>>, f64)> {
        self.eval_impl(py, wi, wo, false, None)
    }

    /// Benchmarks only: `sample` and the seconds spent inside the batch kernel.
    fn _sample_timed<'py>(&self, py: Python<'py>, wo: PyReadonlyArray2<'py, f32>, u: PyReadonlyArray2<'py, f32>) -> PyResult<(SampleArrays<'py>, f64)> {
        self.sample_impl(py, wo, u, false, None)
    }

    /// Benchmarks only: f(wi, wo) pair by pair through the model's scalar
    /// `eval` on the calling thread (the reference the batch path is timed
    /// against, without Python overhead). Returns (f (N, 3), kernel seconds).
    fn _eval_scalar_loop<'py>(&self, py: Python<'py>, wi: PyReadonlyArray2<'py, f32>, wo: PyReadonlyArray2<'py, f32>) -> PyResult<(Bound<'py, PyArray2<f32>>, f64)> {
        let n = check_pair(&wi, &wo, "wi", "wo")?;
        let out = PyArray2::<f32>::zeros(py, [n, 3], false);
        let (a, b) = (as_vec3s(c_rows(&wi, "wi")?), as_vec3s(c_rows(&wo, "wo")?));
        let o = as_vec3s_mut(unsafe { out.as_slice_mut()? });
        let bsdf = &*self.inner.bsdf;
        let ctx = Context::default();
        let secs = py.detach(|| guard("_eval_scalar_loop", || {
            let t = std::time::Instant::now();
            for i in 0..n {
                o[i] = match (batch::sanitize(a[i]), batch::sanitize(b[i])) {
                    (Some(x), Some(y)) => bsdf.eval(&ctx, x, y).to_array(),
                    _ => [0.0; 3],
                };
            }
            Ok(t.elapsed().as_secs_f64())
        }))?;
        Ok((out, secs))
    }

    /// Benchmarks only: `sample` pair by pair through the scalar `sample` on
    /// the calling thread. Returns (wi (N, 3), weight (N, 3), pdf (N,), kernel seconds).
    #[allow(clippy::type_complexity)]
    fn _sample_scalar_loop<'py>(&self, py: Python<'py>, wo: PyReadonlyArray2<'py, f32>, u: PyReadonlyArray2<'py, f32>) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<f32>>, f64)> {
        let n = check_pair(&wo, &u, "wo", "u")?;
        let wi = PyArray2::<f32>::zeros(py, [n, 3], false);
        let weight = PyArray2::<f32>::zeros(py, [n, 3], false);
        let pdf = PyArray1::<f32>::zeros(py, [n], false);
        let (a, b) = (as_vec3s(c_rows(&wo, "wo")?), as_vec3s(c_rows(&u, "u")?));
        let (o_wi, o_w, o_p) = unsafe { (as_vec3s_mut(wi.as_slice_mut()?), as_vec3s_mut(weight.as_slice_mut()?), pdf.as_slice_mut()?) };
        let bsdf = &*self.inner.bsdf;
        let ctx = Context::default();
        let one = 1.0 - f32::EPSILON / 2.0;
        let secs = py.detach(|| guard("_sample_scalar_loop", || {
            let t = std::time::Instant::now();
            for i in 0..n {
                let uu = glam::Vec3::from_array(b[i]).clamp(glam::Vec3::ZERO, glam::Vec3::splat(one));
                if let Some(s) = batch::sanitize(a[i]).and_then(|w| bsdf.sample(&ctx, w, uu)) {
                    o_wi[i] = s.wi.to_array();
                    o_w[i] = s.weight.to_array();
                    o_p[i] = s.pdf;
                }
            }
            Ok(t.elapsed().as_secs_f64())
        }))?;
        Ok((wi, weight, pdf, secs))
    }
}

type SampleArrays<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<u32>>, Bound<'py, PyArray1<f32>>);

impl CoreBsdf {
    /// `eval` and the seconds spent in `batch::eval`. The inputs are read in
    /// place (contiguous float32, no copy); the output is allocated
    /// uninitialized so that its pages are first touched by the parallel
    /// kernel, not by a serial memset.
    fn eval_impl<'py>(&self, py: Python<'py>, wi: PyReadonlyArray2<'py, f32>, wo: PyReadonlyArray2<'py, f32>, importance: bool, uv: Option<&PyReadonlyArray2<'py, f32>>) -> PyResult<(Bound<'py, PyArray2<f32>>, f64)> {
        let n = check_pair(&wi, &wo, "wi", "wo")?;
        let uv = uv.map(|t| uvs(t, n)).transpose()?;
        // SAFETY: batch::eval writes every element (each lane run stores all
        // of its items) before Python sees the array; on error it is dropped.
        let (a, b) = (vecs(&wi, "wi")?, vecs(&wo, "wo")?);
        let fortran = columns_out(&a, &b);
        let out = unsafe { pool::rows3(py, n, fortran)? };
        // SAFETY: `out` is new, contiguous and not shared yet.
        let o = out3(unsafe { out.as_slice_mut()? }, fortran);
        let bsdf = &*self.inner.bsdf;
        let ctx = context(importance);
        let secs = py.detach(|| guard("eval", || {
            let t = std::time::Instant::now();
            match uv {
                None => batch::eval_vecs(bsdf, &ctx, a, b, o),
                Some(t) => batch::eval_uv(bsdf, &ctx, a, b, t, o),
            }
            Ok(t.elapsed().as_secs_f64())
        }))?;
        Ok((out, secs))
    }

    fn sample_impl<'py>(&self, py: Python<'py>, wo: PyReadonlyArray2<'py, f32>, u: PyReadonlyArray2<'py, f32>, importance: bool, uv: Option<&PyReadonlyArray2<'py, f32>>) -> PyResult<(SampleArrays<'py>, f64)> {
        let n = check_pair(&wo, &u, "wo", "u")?;
        let uv = uv.map(|t| uvs(t, n)).transpose()?;
        let (a, b) = (vecs(&wo, "wo")?, vecs(&u, "u")?);
        let bsdf = &*self.inner.bsdf;
        let ctx = context(importance);
        // SAFETY: batch::sample writes every element of the five arrays
        // (failed samples as the zero record) before Python sees them.
        let f = columns_out(&a, &b);
        let (wi, weight, pdf, lobe, eta) = unsafe {
            (pool::rows3(py, n, f)?, pool::rows3(py, n, f)?, pool::column::<f32>(py, n)?, pool::column::<u32>(py, n)?, pool::column::<f32>(py, n)?)
        };
        // SAFETY: the five arrays are new, contiguous and not shared yet.
        let out = unsafe {
            SampleOut { wi: out3(wi.as_slice_mut()?, f), weight: out3(weight.as_slice_mut()?, f), pdf: pdf.as_slice_mut()?, lobe: lobe.as_slice_mut()?, eta: eta.as_slice_mut()? }
        };
        let secs = py.detach(|| guard("sample", || {
            let t = std::time::Instant::now();
            match uv {
                None => batch::sample_vecs(bsdf, &ctx, a, b, out),
                Some(t) => batch::sample_uv(bsdf, &ctx, a, b, t, out),
            }
            Ok(t.elapsed().as_secs_f64())
        }))?;
        Ok(((wi, weight, pdf, lobe, eta), secs))
    }
}

/// Both arrays (N, 3) with the same N.
fn check_pair(a: &PyReadonlyArray2<'_, f32>, b: &PyReadonlyArray2<'_, f32>, na: &str, nb: &str) -> PyResult<usize> {
    let n = check_n3(a, na)?;
    if check_n3(b, nb)? != n {
        return Err(PyValueError::new_err(format!("'{na}' and '{nb}' must have the same number of rows")));
    }
    Ok(n)
}

/// The batch kernels' instruction set on this processor: "avx512", "avx2+fma" or
/// "portable" (`GONIO_SIMD=avx2|portable` caps it).
#[pyfunction]
fn simd_variant() -> &'static str {
    gonio::simd::variant()
}

/// Benchmarks only: the machine's copy bandwidth in GB/s (bytes read plus
/// bytes written per second) for a `mib` MiB buffer copied by `threads`
/// threads, best of `reps`; the roofline of memory-bound batch kernels.
#[pyfunction]
fn _copy_bandwidth(py: Python<'_>, mib: usize, threads: usize, reps: usize) -> PyResult<f64> {
    if mib == 0 || threads == 0 || reps == 0 {
        return Err(PyValueError::new_err("_copy_bandwidth: 'mib', 'threads' and 'reps' must be positive"));
    }
    py.detach(|| guard("_copy_bandwidth", || {
        let n = mib << 18; // f32s
        let src: Vec<f32> = (0..n).map(|i| i as f32).collect();
        let mut dst = vec![1f32; n];
        let part = n.div_ceil(threads);
        let mut best = f64::INFINITY;
        for _ in 0..reps {
            let t = std::time::Instant::now();
            std::thread::scope(|s| {
                for (d, c) in dst.chunks_mut(part).zip(src.chunks(part)) {
                    s.spawn(move || d.copy_from_slice(c));
                }
            });
            best = best.min(t.elapsed().as_secs_f64());
        }
        std::hint::black_box(&dst);
        Ok(2.0 * (n * 4) as f64 / best / 1e9)
    }))
}

fn context(importance: bool) -> Context {
    Context { mode: if importance { TransportMode::Importance } else { TransportMode::Radiance }, ..Default::default() }
}

/// Load a BSDF from a Mitsuba-style dictionary.
#[pyfunction]
fn load(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<CoreBsdf> {
    let d = d.cast::<PyDict>().map_err(|_| PyTypeError::new_err("gonio.load takes a dictionary such as {'type': 'diffuse'}"))?;
    let dict = to_dict(d, "")?;
    let loaded = py.detach(|| guard("load", || gonio::catalogue::load(&dict).map_err(to_py_err)))?;
    Ok(CoreBsdf { inner: loaded })
}

fn default_to_py<'py>(py: Python<'py>, d: &PDefault) -> PyResult<Bound<'py, PyAny>> {
    Ok(match d {
        PDefault::None => py.None().into_bound(py),
        PDefault::Float(x) => x.into_pyobject(py)?.into_any(),
        PDefault::Int(i) => i.into_pyobject(py)?.into_any(),
        PDefault::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        PDefault::Rgb(c) => PyList::new(py, c.iter())?.into_any(),
        PDefault::Str(s) => s.into_pyobject(py)?.into_any(),
    })
}

/// The core's "did you mean" hint for `name` among `candidates` ("" when none is
/// close), so that Python's errors suggest what the core's would.
#[pyfunction]
fn did_you_mean(name: &str, candidates: Vec<String>) -> String {
    gonio::error::did_you_mean(name, candidates.iter().map(String::as_str))
}

/// Every registered model and its parameter declarations, as plain data.
#[pyfunction]
fn models(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let out = PyList::empty(py);
    for m in gonio::catalogue::models() {
        let d = PyDict::new(py);
        d.set_item("name", m.name)?;
        d.set_item("summary", m.summary)?;
        d.set_item("paper", m.paper)?;
        d.set_item("anisotropic", m.anisotropic)?;
        d.set_item("plausible", m.plausible)?;
        d.set_item("mitsuba", m.mitsuba)?;
        d.set_item("nested", m.nested)?;
        d.set_item("params", decls_to_py(py, m.params)?)?;
        out.append(d)?;
    }
    Ok(out)
}

/// Every plugin of the catalogue, of every kind: name, kind (the XML tag) and
/// parameter declarations, as plain data.
#[pyfunction]
fn plugins(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let out = PyList::empty(py);
    for p in gonio::catalogue::PLUGINS {
        let d = PyDict::new(py);
        d.set_item("name", p.name)?;
        d.set_item("kind", p.kind.tag())?;
        d.set_item("params", decls_to_py(py, p.params)?)?;
        out.append(d)?;
    }
    Ok(out)
}

fn decls_to_py<'py>(py: Python<'py>, decls: &[gonio::ParamDecl]) -> PyResult<Bound<'py, PyList>> {
    let params = PyList::empty(py);
    for p in decls {
        let pd = PyDict::new(py);
        pd.set_item("name", p.name)?;
        pd.set_item("kind", p.kind.name())?;
        if let Kind::Enum(opts) = p.kind {
            pd.set_item("options", PyList::new(py, opts.iter())?)?;
        }
        pd.set_item("default", default_to_py(py, &p.default)?)?;
        pd.set_item("min", p.min)?;
        pd.set_item("max", p.max)?;
        pd.set_item("ui_min", p.ui_min)?;
        pd.set_item("ui_max", p.ui_max)?;
        pd.set_item("texture", p.texture)?;
        pd.set_item("doc", p.doc)?;
        params.append(pd)?;
    }
    Ok(params)
}

fn map1(a: &[f64], f: impl Fn(f64) -> f64) -> Vec<f64> {
    a.iter().map(|&x| f(x)).collect()
}

/// Unpolarized dielectric reflectance R(cos θi, η) (η = η_int/η_ext; cos θi < 0: from inside).
#[pyfunction]
fn fresnel_dielectric<'py>(py: Python<'py>, cos_theta_i: PyReadonlyArray1<'py, f64>, eta: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let v = map1(data_of(&cos_theta_i, "cos_theta_i")?, |c| fresnel::dielectric(c as f32, eta as f32).0 as f64);
    Ok(PyArray1::from_vec(py, v))
}

/// (Rs, Rp) of a dielectric interface.
#[pyfunction]
fn fresnel_dielectric_polarized<'py>(py: Python<'py>, cos_theta_i: PyReadonlyArray1<'py, f64>, eta: f64) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
    let c = data_of(&cos_theta_i, "cos_theta_i")?;
    let (rs, rp): (Vec<f64>, Vec<f64>) = c.iter().map(|&x| {
        let (a, b) = fresnel::dielectric_polarized(x as f32, eta as f32);
        (a as f64, b as f64)
    }).unzip();
    Ok((PyArray1::from_vec(py, rs), PyArray1::from_vec(py, rp)))
}

/// Signed cosine of the refracted direction (0 under total internal reflection).
#[pyfunction]
fn fresnel_cos_theta_t<'py>(py: Python<'py>, cos_theta_i: PyReadonlyArray1<'py, f64>, eta: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let v = map1(data_of(&cos_theta_i, "cos_theta_i")?, |c| fresnel::dielectric(c as f32, eta as f32).1 as f64);
    Ok(PyArray1::from_vec(py, v))
}

/// (Rs, Rp) of a conductor with complex IOR η + i k.
#[pyfunction]
fn fresnel_conductor_polarized<'py>(py: Python<'py>, cos_theta_i: PyReadonlyArray1<'py, f64>, eta: f64, k: f64) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
    let c = data_of(&cos_theta_i, "cos_theta_i")?;
    let (rs, rp): (Vec<f64>, Vec<f64>) = c.iter().map(|&x| {
        let (a, b) = fresnel::conductor_polarized(x as f32, eta as f32, k as f32);
        (a as f64, b as f64)
    }).unzip();
    Ok((PyArray1::from_vec(py, rs), PyArray1::from_vec(py, rp)))
}

/// Schlick's approximation.
#[pyfunction]
fn fresnel_schlick<'py>(py: Python<'py>, cos_theta_i: PyReadonlyArray1<'py, f64>, f0: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let v = map1(data_of(&cos_theta_i, "cos_theta_i")?, |c| fresnel::schlick(c as f32, f0 as f32) as f64);
    Ok(PyArray1::from_vec(py, v))
}

/// Named tables: IORs, metals, albedo presets.
#[pyfunction]
fn material_tables(py: Python<'_>) -> PyResult<(Bound<'_, PyDict>, Bound<'_, PyDict>, Bound<'_, PyDict>)> {
    let iors = PyDict::new(py);
    for (n, v) in materials::IORS {
        iors.set_item(*n, *v as f64)?;
    }
    let metals = PyDict::new(py);
    for m in materials::METALS {
        let d = PyDict::new(py);
        d.set_item("description", m.description)?;
        d.set_item("eta", m.eta.iter().map(|&x| x as f64).collect::<Vec<_>>())?;
        d.set_item("k", m.k.iter().map(|&x| x as f64).collect::<Vec<_>>())?;
        metals.set_item(m.name, d)?;
    }
    let albedo = PyDict::new(py);
    for p in materials::ALBEDO_PRESETS {
        let d = PyDict::new(py);
        d.set_item("lo", p.lo.iter().map(|&x| x as f64).collect::<Vec<_>>())?;
        d.set_item("hi", p.hi.iter().map(|&x| x as f64).collect::<Vec<_>>())?;
        albedo.set_item(p.name, d)?;
    }
    Ok((iors, metals, albedo))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CoreBsdf>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(simd_variant, m)?)?;
    m.add_function(wrap_pyfunction!(pool::free_cached_memory, m)?)?;
    m.add_function(wrap_pyfunction!(pool::_cached_bytes, m)?)?;
    m.add_class::<pool::PooledBuffer>()?;
    m.add_function(wrap_pyfunction!(models, m)?)?;
    m.add_function(wrap_pyfunction!(plugins, m)?)?;
    m.add_function(wrap_pyfunction!(did_you_mean, m)?)?;
    m.add_function(wrap_pyfunction!(fresnel_dielectric, m)?)?;
    m.add_function(wrap_pyfunction!(fresnel_dielectric_polarized, m)?)?;
    m.add_function(wrap_pyfunction!(fresnel_cos_theta_t, m)?)?;
    m.add_function(wrap_pyfunction!(fresnel_conductor_polarized, m)?)?;
    m.add_function(wrap_pyfunction!(fresnel_schlick, m)?)?;
    m.add_function(wrap_pyfunction!(material_tables, m)?)?;
    m.add_function(wrap_pyfunction!(_copy_bandwidth, m)?)?;
    fit::register(m)?;
    measured::register(m)?;
    bssrdf_microsurface::register(m)?;
    render::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
