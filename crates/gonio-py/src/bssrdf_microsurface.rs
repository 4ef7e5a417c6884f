//! Python binding of the models beyond the BRDF: the dipole BSSRDF, the virtual
//! gonio-reflectometer (height fields, simulation, analytic microfacet
//! BRDF) and `.gbtf` tables. Python wrappers: gonio.bssrdf,
//! gonio.microsurface, gonio.btf.

use crate::{guard, to_dict, to_py_err};
use gonio::bssrdf::{Dipole, PRESETS};
use gonio::microsurface::analytic::{self, Distribution};
use gonio::microsurface::btf_file::{self, BtfTable};
use gonio::microsurface::grid::Grid;
use gonio::microsurface::simulate::{simulate as sim, Facet, Settings};
use gonio::microsurface::HeightField;
use gonio::{materials, Rgb, Vec3};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn rgb(v: [f32; 3]) -> Rgb {
    Rgb::from_array(v)
}

/// The dipole diffusion BSSRDF of Jensen et al. 2001 (lengths in mm).
#[pyclass(module = "gonio._core", name = "CoreDipole", frozen)]
pub struct CoreDipole {
    inner: Dipole,
}

#[pymethods]
impl CoreDipole {
    #[new]
    fn new(sigma_a: [f32; 3], sigma_s: [f32; 3], eta: f32) -> PyResult<CoreDipole> {
        Ok(CoreDipole { inner: Dipole::new(rgb(sigma_a), rgb(sigma_s), eta).map_err(to_py_err)? })
    }
    #[staticmethod]
    fn preset(name: &str) -> PyResult<CoreDipole> {
        Ok(CoreDipole { inner: Dipole::preset(name).map_err(to_py_err)? })
    }
    #[staticmethod]
    fn from_reflectance(reflectance: [f32; 3], mfp: [f32; 3], eta: f32) -> PyResult<CoreDipole> {
        Ok(CoreDipole { inner: Dipole::from_reflectance(rgb(reflectance), rgb(mfp), eta).map_err(to_py_err)? })
    }
    #[getter]
    fn sigma_a(&self) -> [f32; 3] {
        self.inner.sigma_a().to_array()
    }
    #[getter]
    fn sigma_s(&self) -> [f32; 3] {
        self.inner.sigma_s_prime().to_array()
    }
    #[getter]
    fn eta(&self) -> f64 {
        self.inner.eta
    }
    #[getter]
    fn mfp(&self) -> [f32; 3] {
        self.inner.mfp().to_array()
    }
    #[getter]
    fn total_rd(&self) -> [f64; 3] {
        self.inner.ch.map(|c| c.rd_total)
    }
    #[getter]
    fn r_max(&self) -> [f64; 3] {
        self.inner.ch.map(|c| c.r_max)
    }
    #[getter]
    fn alpha_p(&self) -> [f64; 3] {
        self.inner.ch.map(|c| c.alpha_p)
    }
    /// R_d(r) per channel (mm⁻²) for radii r (mm): (N, 3) float64.
    fn rd<'py>(&self, py: Python<'py>, r: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let r = r.as_slice()?;
        let v: Vec<Vec<f64>> = r.iter().map(|&x| self.inner.ch.iter().map(|c| c.rd(x)).collect()).collect();
        PyArray2::from_vec2(py, &v).map_err(|e| PyValueError::new_err(e.to_string()))
    }
    /// Directional albedo F_t(θi) R_d (1 − F̄) per channel: (N, 3).
    fn albedo<'py>(&self, py: Python<'py>, cos_theta: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v: Vec<Vec<f64>> = cos_theta.as_slice()?.iter().map(|&c| self.inner.albedo(c as f32).to_array().iter().map(|&x| x as f64).collect()).collect();
        PyArray2::from_vec2(py, &v).map_err(|e| PyValueError::new_err(e.to_string()))
    }
    /// Fresnel transmittance into the medium at cos θ.
    fn ft<'py>(&self, py: Python<'py>, cos_theta: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_vec(py, cos_theta.as_slice()?.iter().map(|&c| self.inner.ft(c as f32) as f64).collect()))
    }
    /// Radii drawn from channel `channel`'s profile for uniforms u.
    fn sample_radius<'py>(&self, py: Python<'py>, channel: usize, u: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let c = self.channel(channel)?;
        let u = u.as_slice()?.to_vec();
        let v = py.detach(|| guard("sample_radius", || Ok(u.iter().map(|&x| c.sample_radius(x)).collect::<Vec<_>>())))?;
        Ok(PyArray1::from_vec(py, v))
    }
    /// Untruncated CDF of the radius, ∫₀ʳ R_d(x) 2πx dx / R_d, per mm radius.
    fn radius_cdf<'py>(&self, py: Python<'py>, channel: usize, r: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let c = self.channel(channel)?;
        Ok(PyArray1::from_vec(py, r.as_slice()?.iter().map(|&x| if x > 0.0 { c.radius_cdf_full(x) } else { 0.0 }).collect()))
    }
    /// Density of `sample_radius` per mm.
    fn radius_pdf<'py>(&self, py: Python<'py>, channel: usize, r: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let c = self.channel(channel)?;
        Ok(PyArray1::from_vec(py, r.as_slice()?.iter().map(|&x| c.radius_pdf(x)).collect()))
    }
}

impl CoreDipole {
    fn channel(&self, ch: usize) -> PyResult<gonio::bssrdf::Channel> {
        self.inner.ch.get(ch).copied().ok_or_else(|| PyValueError::new_err(format!("'channel' must be 0, 1 or 2, got {ch}")))
    }
}

/// {name: (sigma_s', sigma_a)} of Jensen et al. 2001 (mm⁻¹).
#[pyfunction]
fn dipole_presets(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (n, ss, sa) in PRESETS {
        d.set_item(*n, (ss.to_vec(), sa.to_vec()))?;
    }
    Ok(d)
}

fn hf_from(h: &PyReadonlyArray2<'_, f32>) -> PyResult<HeightField> {
    let s = h.shape();
    if s[0] != s[1] {
        return Err(PyValueError::new_err(format!("'heights' must be a square (n, n) array, got shape ({}, {})", s[0], s[1])));
    }
    HeightField::from_heights(s[0], h.as_array().iter().copied().collect()).map_err(to_py_err)
}

/// A height field as an (n, n) float32 array (rows = y). kind: gaussian
/// (Beckmann slopes; alpha, corr, seed), ggx (GGX slopes; alpha, corr, seed), woven (threads, amplitude), bumps (count, radius, amplitude), flat.
#[pyfunction]
#[pyo3(signature = (kind, n, alpha=0.5, corr=1.5, seed=1, threads=4, count=4, radius=0.4, amplitude=0.05))]
#[allow(clippy::too_many_arguments)]
fn heightfield<'py>(py: Python<'py>, kind: &str, n: usize, alpha: f64, corr: f64, seed: u64, threads: usize, count: usize, radius: f64, amplitude: f64) -> PyResult<Bound<'py, PyArray2<f32>>> {
    if n < 2 || !n.is_multiple_of(2) || n > 8192 {
        return Err(PyValueError::new_err(format!("'n' must be even and in [2, 8192], got {n}")));
    }
    let hf = py.detach(|| guard("heightfield", || {
        match kind {
            "gaussian" => HeightField::gaussian(n, alpha, corr, seed),
            "ggx" => HeightField::ggx(n, alpha, corr, seed),
            "woven" => HeightField::woven(n, threads, amplitude),
            "bumps" => HeightField::bumps(n, count, radius, amplitude),
            "flat" => Ok(HeightField::flat(n)),
            _ => return Err(PyValueError::new_err(format!("'kind' must be gaussian, ggx, woven, bumps or flat, got '{kind}'"))),
        }
        .map_err(to_py_err)
    }))?;
    let rows: Vec<Vec<f32>> = hf.h.chunks(n).map(|r| r.to_vec()).collect();
    PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Facet slope statistics of a height field.
#[pyfunction]
fn slope_stats<'py>(py: Python<'py>, heights: PyReadonlyArray2<'py, f32>) -> PyResult<Bound<'py, PyDict>> {
    let s = hf_from(&heights)?.slope_stats();
    let d = PyDict::new(py);
    for (k, v) in [("var_x", s.var_x), ("var_y", s.var_y), ("corr_xy", s.corr_xy), ("kurtosis_x", s.kurtosis_x), ("kurtosis_y", s.kurtosis_y), ("mean_tan2", s.mean_tan2), ("alpha", s.alpha), ("median_tan", s.median_tan)] {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// Facet slopes of a sparse subset (one triangle every `stride` cells,
/// all four triangle kinds equally): (N, 2) float32.
#[pyfunction]
#[pyo3(signature = (heights, stride=12))]
fn slope_sample<'py>(py: Python<'py>, heights: PyReadonlyArray2<'py, f32>, stride: usize) -> PyResult<Bound<'py, PyArray2<f32>>> {
    if !(2..=4096).contains(&stride) {
        return Err(PyValueError::new_err(format!("'stride' must lie in [2, 4096], got {stride}")));
    }
    let v = hf_from(&heights)?.slope_sample(stride);
    PyArray2::from_vec2(py, &v.iter().map(|&(a, b)| vec![a, b]).collect::<Vec<_>>()).map_err(|e| PyValueError::new_err(e.to_string()))
}

fn facet_from(f: &Bound<'_, PyAny>) -> PyResult<Facet> {
    let d = f.cast::<PyDict>().map_err(|_| PyTypeError::new_err("'facet' must be a dictionary: {'type': 'mirror'} (optionally 'eta' or 'material') or a BSDF dictionary"))?;
    let dict = to_dict(d, "facet")?;
    if dict.type_name() == Some("mirror") {
        for (k, _) in &dict.0 {
            if !["type", "eta", "material"].contains(&k.as_str()) {
                return Err(PyValueError::new_err(format!("facet 'mirror': unknown parameter '{k}' (eta or material)")));
            }
        }
        if let Some(v) = dict.get("eta") {
            let eta = v.as_f64().filter(|x| *x > 0.0 && x.is_finite()).ok_or_else(|| PyValueError::new_err("facet 'mirror': 'eta' must be a number > 0"))?;
            return Ok(Facet::DielectricMirror(eta as f32));
        }
        if let Some(gonio::Value::Str(m)) = dict.get("material") {
            let metal = materials::metal(m).ok_or_else(|| PyValueError::new_err(format!("facet 'mirror': unknown metal '{m}'")))?;
            return Ok(Facet::ConductorMirror(metal.eta_rgb(), metal.k_rgb()));
        }
        return Ok(Facet::WhiteMirror);
    }
    // A roughplastic facet builds its tables here (~0.6 s): without the GIL, as `gonio.load`.
    let loaded = f.py().detach(|| guard("facet", || gonio::catalogue::load(&dict).map_err(to_py_err)))?;
    Ok(Facet::Bsdf(loaded.bsdf))
}

fn unit(w: [f32; 3], name: &str) -> PyResult<Vec3> {
    let v = Vec3::from_array(w);
    if !(v.is_finite() && v.z > 0.0) {
        return Err(PyValueError::new_err(format!("'{name}' must be a finite direction of the upper hemisphere (z > 0), got {w:?}")));
    }
    Ok(v.normalize())
}

fn check_sim(grid: usize, rays: u64, max_bounces: u32) -> PyResult<()> {
    if grid == 0 || grid > 256 {
        return Err(PyValueError::new_err(format!("'grid' must lie in [1, 256], got {grid}")));
    }
    if rays == 0 {
        return Err(PyValueError::new_err("'rays' must be ≥ 1"));
    }
    if max_bounces == 0 {
        return Err(PyValueError::new_err("'max_bounces' must be ≥ 1"));
    }
    Ok(())
}

/// Shoot `rays` rays from `wi` onto the height field; histogram the exits
/// into grid × grid bins. Returns a dict of BRDF estimates and counts.
#[pyfunction]
#[pyo3(signature = (heights, facet, wi, grid=16, rays=1_000_000, max_bounces=100, seed=1))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(py: Python<'py>, heights: PyReadonlyArray2<'py, f32>, facet: &Bound<'py, PyAny>, wi: [f32; 3], grid: usize, rays: u64, max_bounces: u32, seed: u64) -> PyResult<Bound<'py, PyDict>> {
    check_sim(grid, rays, max_bounces)?;
    let hf = hf_from(&heights)?;
    let facet = facet_from(facet)?;
    let wi = unit(wi, "wi")?;
    let h = py.detach(|| guard("simulate", || Ok(sim(&hf, &facet, wi, Grid::new(grid), Settings { rays, max_bounces, seed }))))?;
    let (fs, fm) = h.brdf();
    let (es, em) = h.energy();
    let d = PyDict::new(py);
    let to2 = |v: &Vec<[f32; 3]>| -> PyResult<Bound<'py, PyArray2<f32>>> {
        PyArray2::from_vec2(py, &v.iter().map(|x| x.to_vec()).collect::<Vec<_>>()).map_err(|e| PyValueError::new_err(e.to_string()))
    };
    d.set_item("single", to2(&fs)?)?;
    d.set_item("multi", to2(&fm)?)?;
    d.set_item("count_single", PyArray1::from_vec(py, h.count_single.clone()))?;
    d.set_item("count_multi", PyArray1::from_vec(py, h.count_multi.clone()))?;
    d.set_item("energy_single", es.to_vec())?;
    d.set_item("energy_multi", em.to_vec())?;
    d.set_item("rays", h.rays)?;
    d.set_item("lost", h.lost)?;
    d.set_item("max_bounces_seen", h.max_bounces_seen)?;
    d.set_item("grid", grid)?;
    Ok(d)
}

/// Measure a BTF table and write it to `filename` (.gbtf).
#[pyfunction]
#[pyo3(signature = (heights, facet, filename, ni=8, no=8, nu=1, nv=1, rays=100_000, max_bounces=100, seed=1, description=String::new()))]
#[allow(clippy::too_many_arguments)]
fn measure_btf(py: Python<'_>, heights: PyReadonlyArray2<'_, f32>, facet: &Bound<'_, PyAny>, filename: std::path::PathBuf, ni: usize, no: usize, nu: usize, nv: usize, rays: u64, max_bounces: u32, seed: u64, description: String) -> PyResult<()> {
    check_sim(ni, rays, max_bounces)?;
    check_sim(no, rays, max_bounces)?;
    if nu == 0 || nv == 0 || nu > 4096 || nv > 4096 {
        return Err(PyValueError::new_err(format!("'nu' and 'nv' must lie in [1, 4096], got {nu} × {nv}")));
    }
    let hf = hf_from(&heights)?;
    let facet = facet_from(facet)?;
    py.detach(|| guard("measure_btf", || {
        let mut t = btf_file::measure(&hf, &facet, ni, no, nu, nv, Settings { rays, max_bounces, seed });
        t.description = description;
        t.write(&filename).map_err(to_py_err)
    }))
}

/// Read a .gbtf file: (header dict, values (nu·nv, ni², no², 3) as a flat float32 array).
#[pyfunction]
fn read_btf(py: Python<'_>, filename: std::path::PathBuf) -> PyResult<(Bound<'_, PyDict>, Bound<'_, PyArray1<f32>>)> {
    let t = py.detach(|| guard("read_btf", || BtfTable::read(&filename).map_err(to_py_err)))?;
    let d = PyDict::new(py);
    d.set_item("nu", t.nu)?;
    d.set_item("nv", t.nv)?;
    d.set_item("ni", t.ni)?;
    d.set_item("no", t.no)?;
    d.set_item("description", &t.description)?;
    Ok((d, PyArray1::from_vec(py, t.data)))
}

/// Write a .gbtf file from values (nu·nv·ni²·no²·3 float32, the file's order).
#[pyfunction]
#[pyo3(signature = (filename, nu, nv, ni, no, data, description=String::new()))]
#[allow(clippy::too_many_arguments)]
fn write_btf(filename: std::path::PathBuf, nu: usize, nv: usize, ni: usize, no: usize, data: PyReadonlyArray1<'_, f32>, description: String) -> PyResult<()> {
    let data = data.as_slice()?.to_vec();
    let t = BtfTable { nu, nv, ni, no, data, description };
    if nu * nv * ni * ni * no * no * 3 != t.data.len() || [nu, nv, ni, no].contains(&0) {
        return Err(PyValueError::new_err(format!("'data' has {} values; nu·nv·ni²·no²·3 = {}", t.data.len(), nu * nv * ni * ni * no * no * 3)));
    }
    BtfTable::from_bytes(&t.to_bytes()).map_err(|r| PyValueError::new_err(format!("'data': {r}")))?;
    t.write(&filename).map_err(to_py_err)
}

/// Bin-centre directions of an n × n hemisphere grid: (n², 3).
#[pyfunction]
fn grid_centers(py: Python<'_>, n: usize) -> PyResult<Bound<'_, PyArray2<f32>>> {
    if n == 0 || n > 1024 {
        return Err(PyValueError::new_err(format!("'n' must lie in [1, 1024], got {n}")));
    }
    let g = Grid::new(n);
    PyArray2::from_vec2(py, &(0..g.cells()).map(|c| g.center(c).to_array().to_vec()).collect::<Vec<_>>()).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Bin index of each direction (N, 3) in an n × n grid.
#[pyfunction]
fn grid_cells<'py>(py: Python<'py>, n: usize, w: PyReadonlyArray2<'py, f32>) -> PyResult<Bound<'py, PyArray1<u64>>> {
    if n == 0 || n > 1024 || w.shape()[1] != 3 {
        return Err(PyValueError::new_err("grid_cells(n, w): n in [1, 1024], w of shape (N, 3)"));
    }
    let g = Grid::new(n);
    let v: Vec<u64> = crate::c_rows(&w, "w")?.chunks(3).map(|c| g.cell(Vec3::new(c[0], c[1], c[2].max(0.0))) as u64).collect();
    Ok(PyArray1::from_vec(py, v))
}

/// Analytic single-scattering microfacet BRDF F D G2/(4 cos cos) with F = 1
/// (or dielectric Fresnel of `eta`), for (N, 3) wi, wo: (N,) float64.
#[pyfunction]
#[pyo3(signature = (distribution, alpha, wi, wo, height_correlated=true, eta=None))]
fn microfacet_brdf<'py>(py: Python<'py>, distribution: &str, alpha: f64, wi: PyReadonlyArray2<'py, f64>, wo: PyReadonlyArray2<'py, f64>, height_correlated: bool, eta: Option<f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let dist = Distribution::from_name(distribution).ok_or_else(|| PyValueError::new_err(format!("'distribution' must be beckmann or ggx, got '{distribution}'")))?;
    if !(alpha > 0.0 && alpha.is_finite()) {
        return Err(PyValueError::new_err(format!("'alpha' must be > 0, got {alpha}")));
    }
    if wi.shape() != wo.shape() || wi.shape()[1] != 3 {
        return Err(PyValueError::new_err("'wi' and 'wo' must both have shape (N, 3)"));
    }
    let (a, b) = (crate::c_rows(&wi, "wi")?, crate::c_rows(&wo, "wo")?);
    let v = a
        .chunks(3)
        .zip(b.chunks(3))
        .map(|(x, y)| {
            analytic::brdf(dist, alpha, [x[0], x[1], x[2]], [y[0], y[1], y[2]], height_correlated, |c| match eta {
                Some(e) => gonio::fresnel::dielectric(c as f32, e as f32).0 as f64,
                None => 1.0,
            })
        })
        .collect();
    Ok(PyArray1::from_vec(py, v))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CoreDipole>()?;
    m.add_function(wrap_pyfunction!(dipole_presets, m)?)?;
    m.add_function(wrap_pyfunction!(heightfield, m)?)?;
    m.add_function(wrap_pyfunction!(slope_stats, m)?)?;
    m.add_function(wrap_pyfunction!(slope_sample, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(measure_btf, m)?)?;
    m.add_function(wrap_pyfunction!(read_btf, m)?)?;
    m.add_function(wrap_pyfunction!(write_btf, m)?)?;
    m.add_function(wrap_pyfunction!(grid_centers, m)?)?;
    m.add_function(wrap_pyfunction!(grid_cells, m)?)?;
    m.add_function(wrap_pyfunction!(microfacet_brdf, m)?)?;
    Ok(())
}
