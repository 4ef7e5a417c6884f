//! # `measured`: an RGL measured material (`.bsdf` tensor file)
//!
//! The data-driven BRDF of Dupuy & Jakob 2018 ("An Adaptive
//! Parameterization for Efficient Material Acquisition and Rendering",
//! ACM TOG 37(6)). Each material is stored in the coordinates of its own
//! importance-sampling scheme: for an incident elevation θ (and azimuth φ
//! for anisotropic materials), the unit square is warped first by the
//! luminance table, then by the visible-normal distribution (VNDF) to a
//! microfacet normal m; the outgoing direction is the reflection about m.
//! The tables: `ndf` D(m) and `sigma` (projected microfacet area) over
//! (θ, φ); `vndf` and `luminance` conditional 2D warps over (φi, θi);
//! `rgb` (or `spectra` + `wavelengths`) the reflectance in the warped
//! coordinates. Angles map to the unit interval by θ → √(2θ/π) and
//! φ → φ/2π + ½.
//!
//! f(ωi, ωo) · cos θ = rgb(vndf⁻¹(u_m)) · D(u_m) / (4 σ(u_ωo)),
//! where ωo is the direction the tables are conditioned on (Mitsuba's
//! `si.wi`, our `wo`) and cos θ that of the other direction (our `wi`).
//! Sampling draws `wi` through the two warps exactly as the format is
//! designed, with the density pdf = p_vndf · p_lum / (2π² u_θ sin θm · 4 (ωo·m)).
//! One-sided (zero below the surface), glossy reflection.
//!
//! Parameters (Mitsuba 3's `measured`): `filename` (file, required).
//! Spectral files are converted to linear Rec.709 RGB at load time
//! ([`super::spectrum`]); Mitsuba refuses them in its RGB variants.
//!
//! Reference: J. Dupuy, W. Jakob, 2018; Mitsuba 3 `measured` plugin;
//! pbrt-v4 `MeasuredBxDF`.

use super::marginal::Marginal2D;
use super::rgb_grid::RgbGrid;
use super::spectrum::rgb_weights;
use super::tensor::TensorFile;
use crate::bsdf::{Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::Vec3;
use crate::params::{ParamDecl, Params};
use crate::simd::{Dirs, Mask, Rgbs, SampleLanes, LANES};
use std::f32::consts::TAU;
use std::path::Path;
use std::sync::Arc;

mod lanes;

pub static PARAMS: &[ParamDecl] = &[ParamDecl::file("filename", "RGL material file (.bsdf, RGB or spectral) from rgl.epfl.ch/materials")];

pub static MODEL: Model = Model {
    name: "measured",
    summary: "measured material of the RGL database (Dupuy & Jakob 2018 tensor file)",
    paper: "Dupuy & Jakob 2018, An Adaptive Parameterization for Efficient Material Acquisition and Rendering",
    params: PARAMS,
    anisotropic: true,
    plausible: false,
    mitsuba: true,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let path = p.path("filename")?;
    Ok(Arc::new(Rgl::open(&path)?))
}

#[derive(Debug)]
pub struct Rgl {
    pub description: String,
    pub path: String,
    /// Incident azimuth and elevation grids of the tables.
    pub phi_i: Vec<f32>,
    pub theta_i: Vec<f32>,
    /// Resolution (h, w) of the reflectance tables.
    pub resolution: [usize; 2],
    pub spectral: bool,
    ndf: Marginal2D,
    sigma: Marginal2D,
    vndf: Marginal2D,
    luminance: Marginal2D,
    rgb: RgbGrid,
    isotropic: bool,
    jacobian: bool,
    reduction: i32,
}

fn shape_err(path: &Path, what: impl Into<String>) -> Error {
    Error::file(path, format!("invalid RGL material file: {}", what.into()))
}

/// Largest |value| of the reflectance table (`rgb`, `spectra`): measured
/// reflectances are of order 1 (the RGL materials reach ~5).
pub const MAX_RGB: f32 = 1e4;
/// Largest value of the microfacet distribution `ndf` (the RGL materials reach ~600).
pub const MAX_NDF: f32 = 1e8;
/// Largest share of negative values in the reflectance table, by magnitude:
/// small negative values from out-of-gamut spectra are legitimate (as in
/// Mitsuba; the RGL materials have up to 2 %), a table mostly negative is not.
pub const MAX_NEGATIVE_SHARE: f64 = 0.25;

/// `data` (field `name`) holds only values `ok` accepts; otherwise the first
/// one, its byte and how many there are, against `expected`.
fn check_values(tf: &TensorFile, name: &str, data: &[f32], ok: impl Fn(f32) -> bool, expected: &str) -> Result<()> {
    let Some(i) = data.iter().position(|&x| !ok(x)) else { return Ok(()) };
    let count = data.iter().filter(|&&x| !ok(x)).count();
    let f = tf.field(name)?;
    Err(shape_err(&tf.path, format!("'{name}' holds {:e} at byte {} (element {i}), and {count} of its {} values are out of range; expected {expected}", data[i], f.offset + 4 * i, data.len())))
}

/// Each of the `slices` conditional densities of `data` (field `name`) has a positive integral.
fn check_slices(tf: &TensorFile, name: &str, data: &[f32], slice: usize) -> Result<()> {
    match data.chunks_exact(slice).position(|s| !(s.iter().map(|&x| x as f64).sum::<f64>() > 0.0)) {
        None => Ok(()),
        Some(k) => Err(shape_err(&tf.path, format!("'{name}' slice {k} (from byte {}) is zero everywhere; expected a density with a positive integral", tf.field(name)?.offset + 4 * k * slice))),
    }
}

/// Small negative values are legitimate; a table whose negative values weigh
/// more than [`MAX_NEGATIVE_SHARE`] of all is not.
fn check_negative_share(tf: &TensorFile, name: &str, data: &[f32]) -> Result<()> {
    let (neg, all) = data.iter().fold((0f64, 0f64), |(n, a), &x| (n + (x as f64).min(0.0).abs(), a + (x as f64).abs()));
    if all > 0.0 && neg / all <= MAX_NEGATIVE_SHARE {
        return Ok(());
    }
    Err(shape_err(&tf.path, format!("'{name}' is {:.0} % negative by magnitude (the limit is {:.0} %; out-of-gamut spectra give a few %): corrupted data", 100.0 * neg / all.max(f64::MIN_POSITIVE), 100.0 * MAX_NEGATIVE_SHARE)))
}

impl Rgl {
    pub fn open(path: &Path) -> Result<Rgl> {
        let tf = TensorFile::open(path)?;
        Rgl::from_tensor(&tf)
    }

    pub fn from_tensor(tf: &TensorFile) -> Result<Rgl> {
        let path = tf.path.as_path();
        let shape = |n: &str| -> Result<Vec<usize>> { Ok(tf.field(n)?.shape.clone()) };
        // Where a field's data starts, for errors that are about the field as a whole.
        let at = |n: &str| tf.field(n).map(|f| format!(" (field data at byte {})", f.offset)).unwrap_or_default();
        let need = |ok: bool, what: String| if ok { Ok(()) } else { Err(shape_err(path, what)) };
        let phi_i = tf.f32s("phi_i")?;
        let theta_i = tf.f32s("theta_i")?;
        let (np, nt) = (phi_i.len(), theta_i.len());
        need(shape("phi_i")?.len() == 1 && np >= 1 && shape("theta_i")?.len() == 1 && nt >= 1, format!("phi_i{} and theta_i{} must be non-empty 1D arrays", at("phi_i"), at("theta_i")))?;
        need(phi_i.windows(2).all(|w| w[0] < w[1]) && theta_i.windows(2).all(|w| w[0] < w[1]), format!("phi_i{} and theta_i{} must be increasing", at("phi_i"), at("theta_i")))?;
        let spectral = tf.has("wavelengths");
        let spec_name = if spectral { "spectra" } else { "rgb" };
        let (ndf_s, sigma_s, vndf_s, lum_s, spec_s) = (shape("ndf")?, shape("sigma")?, shape("vndf")?, shape("luminance")?, shape(spec_name)?);
        need(ndf_s.len() == 2 && ndf_s[0] >= 2 && ndf_s[1] >= 2, format!("'ndf'{} must be 2D (at least 2 x 2), has shape {ndf_s:?}", at("ndf")))?;
        need(sigma_s.len() == 2 && sigma_s[0] >= 2 && sigma_s[1] >= 2, format!("'sigma'{} must be 2D (at least 2 x 2), has shape {sigma_s:?}", at("sigma")))?;
        need(vndf_s.len() == 4 && vndf_s[0] == np && vndf_s[1] == nt && vndf_s[2] >= 2 && vndf_s[3] >= 2, format!("'vndf'{} must have shape ({np}, {nt}, h, w), has {vndf_s:?}", at("vndf")))?;
        need(lum_s.len() == 4 && lum_s[0] == np && lum_s[1] == nt && lum_s[2] == lum_s[3] && lum_s[2] >= 2, format!("'luminance'{} must have shape ({np}, {nt}, n, n), has {lum_s:?}", at("luminance")))?;
        let nwl = if spectral {
            let wl = shape("wavelengths")?;
            need(wl.len() == 1 && wl[0] >= 1, format!("'wavelengths'{} must be a non-empty 1D array, has shape {wl:?}", at("wavelengths")))?;
            wl[0]
        } else {
            3
        };
        need(
            spec_s.len() == 5 && spec_s[0] == np && spec_s[1] == nt && spec_s[2] == nwl && spec_s[3] == lum_s[2] && spec_s[4] == lum_s[3],
            format!("'{spec_name}'{} must have shape ({np}, {nt}, {nwl}, {}, {}), has {spec_s:?}", at(spec_name), lum_s[2], lum_s[3]),
        )?;
        let jac = tf.u8s("jacobian")?;
        need(jac.len() == 1, format!("'jacobian'{} must hold one byte", at("jacobian")))?;
        let description = tf.field("description").ok().and_then(|_| tf.u8s("description").ok()).map(|b| String::from_utf8_lossy(b).into_owned()).unwrap_or_default();

        let isotropic = np <= 2;
        let reduction = if isotropic { 0 } else { (TAU / (phi_i[np - 1] - phi_i[0])).round() as i32 };
        // The values, before any table is built from them: a negative density
        // makes a non-monotone CDF, a zero σ an infinite f, a huge value an absurd one.
        let (ndf_v, sigma_v, vndf_v, lum_v) = (tf.f32s("ndf")?, tf.f32s("sigma")?, tf.f32s("vndf")?, tf.f32s("luminance")?);
        check_values(tf, "ndf", &ndf_v, |x| (0.0..=MAX_NDF).contains(&x), &format!("0 ≤ D ≤ {MAX_NDF:e}"))?;
        check_values(tf, "sigma", &sigma_v, |x| x > 0.0, "a projected area > 0")?;
        check_values(tf, "vndf", &vndf_v, |x| x >= 0.0, "a density ≥ 0")?;
        check_values(tf, "luminance", &lum_v, |x| x >= 0.0, "a density ≥ 0")?;
        check_slices(tf, "vndf", &vndf_v, vndf_s[2] * vndf_s[3])?;
        check_slices(tf, "luminance", &lum_v, lum_s[2] * lum_s[3])?;
        let ndf = Marginal2D::new(&ndf_v, ndf_s[1], ndf_s[0], vec![], false, false);
        let sigma = Marginal2D::new(&sigma_v, sigma_s[1], sigma_s[0], vec![], false, false);
        let params = vec![phi_i.clone(), theta_i.clone()];
        let vndf = Marginal2D::new(&vndf_v, vndf_s[3], vndf_s[2], params.clone(), true, true);
        let luminance = Marginal2D::new(&lum_v, lum_s[3], lum_s[2], params.clone(), true, true);
        let (h, w) = (spec_s[3], spec_s[4]);
        let mut spec = tf.f32s(spec_name)?;
        check_values(tf, spec_name, &spec, |x| x.abs() <= MAX_RGB, &format!("|value| ≤ {MAX_RGB:e}"))?;
        check_negative_share(tf, spec_name, &spec)?;
        if spectral {
            let wl = tf.f32s("wavelengths")?;
            need(wl.windows(2).all(|p| p[0] < p[1]), format!("'wavelengths'{} must be increasing", at("wavelengths")))?;
            spec = spectra_to_rgb(&spec, np * nt, nwl, h * w, &wl);
        }
        let rgb = RgbGrid::new(&spec, w, h);
        Ok(Rgl {
            description,
            path: path.display().to_string(),
            phi_i,
            theta_i,
            resolution: [h, w],
            spectral,
            ndf,
            sigma,
            vndf,
            luminance,
            rgb,
            isotropic,
            jacobian: jac[0] != 0,
            reduction,
        })
    }
}

impl Bsdf for Rgl {
    fn flags(&self) -> Lobe {
        Lobe::GLOSSY_REFLECTION
    }

    // The scalar path is the one-lane instance of the chunk kernels (rgl/lanes.rs).
    fn eval(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        self.eval_pdf_one::<true, false>(wi, wo).0
    }

    fn pdf(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        self.eval_pdf_one::<false, true>(wi, wo).1
    }

    fn eval_pdf(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        self.eval_pdf_one::<true, true>(wi, wo)
    }

    fn sample(&self, _ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        self.sample_one(wo, u)
    }

    fn eval_chunk(&self, _ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, n: usize, out: &mut Rgbs) {
        self.eval_lanes(wi, wo, valid, n, out)
    }

    fn pdf_chunk(&self, _ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, n: usize, out: &mut [f32; LANES]) {
        self.pdf_lanes(wi, wo, valid, n, out)
    }

    fn sample_chunk(&self, _ctx: &Context, wo: &Dirs, u: &Dirs, valid: &Mask, n: usize, out: &mut SampleLanes) {
        self.sample_lanes(wo, u, valid, n, out)
    }
}

/// Convert `n_slices × n_wl × n_px` spectra to `n_slices × 3 × n_px` RGB.
fn spectra_to_rgb(spec: &[f32], n_slices: usize, n_wl: usize, n_px: usize, wl: &[f32]) -> Vec<f32> {
    let w = rgb_weights(wl);
    let mut out = vec![0f32; n_slices * 3 * n_px];
    for s in 0..n_slices {
        for k in 0..n_wl {
            let src = &spec[(s * n_wl + k) * n_px..(s * n_wl + k + 1) * n_px];
            for c in 0..3 {
                let dst = &mut out[(s * 3 + c) * n_px..(s * 3 + c + 1) * n_px];
                for (d, v) in dst.iter_mut().zip(src) {
                    *d += v * w[k][c];
                }
            }
        }
    }
    out
}
