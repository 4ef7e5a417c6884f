//! The renderer's binding: `render(scene, spp, seed, defines, progress)`
//! (scene: an XML path or a scene dictionary) → (H, W, 3) float32, GIL
//! released, Ctrl-C honoured within about 0.1 s (KeyboardInterrupt); `write_image(array, path)` writes EXR (linear) or PNG (sRGB)
//! through a temporary file.

use crate::{guard, to_dict, to_py_err};
use gonio::render::{image::Image, Options, Overrides};
use gonio::render as core;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

#[pyfunction]
#[pyo3(signature = (scene, spp=None, seed=None, defines=None, progress=false))]
fn render<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    spp: Option<i64>,
    seed: Option<i64>,
    defines: Option<Vec<(String, String)>>,
    progress: bool,
) -> PyResult<Bound<'py, PyAny>> {
    if let Some(s) = spp {
        if !(1..=1 << 24).contains(&s) {
            return Err(PyValueError::new_err(format!("spp must be in [1, 16777216], got {s}")));
        }
    }
    if let Some(s) = seed {
        if s < 0 {
            return Err(PyValueError::new_err(format!("seed must be non-negative, got {s}")));
        }
    }
    let ov = Overrides { spp: spp.map(|s| s as u32), seed: seed.map(|s| s as u64) };
    let defines = defines.unwrap_or_default();
    enum Src {
        Path(std::path::PathBuf),
        Dict(gonio::Dict),
    }
    let src = if let Ok(d) = scene.cast::<PyDict>() {
        Src::Dict(to_dict(d, "scene")?)
    } else if let Ok(p) = scene.extract::<std::path::PathBuf>() {
        Src::Path(p)
    } else {
        return Err(PyTypeError::new_err("scene must be an XML file's path or a scene dictionary"));
    };
    let cancel = Arc::new(AtomicBool::new(false));
    let opts = Options { overrides: ov.clone(), progress, cancel: Some(cancel.clone()) };
    let img = py.detach(|| {
        let caller = std::thread::current();
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let r = guard("render", || {
                    let scene = match &src {
                        Src::Path(p) => gonio::catalogue::scene::load_xml(p, &defines, &ov),
                        Src::Dict(d) => {
                            if !defines.is_empty() {
                                return Err(PyValueError::new_err("defines apply to XML scenes only"));
                            }
                            gonio::catalogue::scene::load_dict(d, std::env::current_dir().ok(), &ov)
                        }
                    }
                    .map_err(to_py_err)?;
                    core::render(&scene, &opts).map_err(to_py_err)
                });
                caller.unpark();
                r
            });
            // Python's signal handlers (Ctrl-C) run while the render does: a
            // KeyboardInterrupt sets the cancel flag, and is raised once the
            // workers have stopped (within a pixel's samples).
            let mut interrupt = None;
            while !worker.is_finished() {
                std::thread::park_timeout(Duration::from_millis(100));
                if interrupt.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        cancel.store(true, Ordering::Relaxed);
                        interrupt = Some(e);
                    }
                }
            }
            let r = worker.join().unwrap_or_else(|_| Err(PyRuntimeError::new_err("internal error in render (please report): the render thread panicked")));
            match interrupt {
                Some(e) => Err(e),
                None => r,
            }
        })
    })?;
    let flat: Vec<f32> = img.data.iter().flat_map(|c| [c.x, c.y, c.z]).collect();
    Ok(PyArray1::from_vec(py, flat).reshape([img.height, img.width, 3])?.into_any())
}

#[pyfunction]
fn write_image(py: Python<'_>, image: PyReadonlyArray3<'_, f32>, path: std::path::PathBuf) -> PyResult<()> {
    let s = image.shape();
    if s[2] != 3 || s[0] == 0 || s[1] == 0 {
        return Err(PyValueError::new_err(format!("image must have shape (H, W, 3), got {s:?}")));
    }
    let (h, w) = (s[0], s[1]);
    let data: Vec<f32> = image.as_array().iter().copied().collect();
    py.detach(|| {
        guard("write_image", || {
            let img = Image { width: w, height: h, data: data.chunks(3).map(|c| gonio::Rgb::new(c[0], c[1], c[2])).collect() };
            core::image::write(&img, &path).map_err(to_py_err)
        })
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(write_image, m)?)?;
    Ok(())
}
