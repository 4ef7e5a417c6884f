//! # `roughplastic`: a rough dielectric coating over a diffuse base
//!
//! The rough sibling of `plastic`: a microfacet dielectric interface
//! (Beckmann or GGX, isotropic) over an ideal diffuse base of albedo ρ. The
//! specular part is microfacet reflection at the coating,
//!
//! f_s = R(wo·h) D(h) G(wi, wo, h) / (4 cos θi cos θo),
//!
//! and the diffuse part is the base seen through the rough interface,
//!
//! f_d = ρ T(θi) T(θo) / (π η² (1 − F_int))   (or 1 − ρ F_int with `nonlinear`),
//!
//! where T(θ) is the rough interface's directional transmittance from
//! outside and F_int its hemispherical reflectance from inside, both
//! integrated numerically over visible microfacets when the BSDF is built
//! (Gauss-Legendre quadrature, a 64-entry table in cos θ, as Mitsuba 3's
//! `eval_transmittance` / `eval_reflectance`). This is the energy-aware
//! layering of Weidlich & Wilkie 2007 and Kelemen & Szirmay-Kalos 2001 in
//! Mitsuba's form.
//!
//! Sampling (Mitsuba 3's): the specular lobe with probability ∝
//! (1 − T(θo))·w_s, the diffuse one ∝ T(θo)·(1 − w_s), w_s being the
//! specular_sampling_weight mean(ks)/(mean(kd) + mean(ks)); the specular lobe
//! by microfacet normals (visible by default), the diffuse one
//! cosine-weighted; `pdf` is the mixture of both.
//!
//! Parameters (Mitsuba 3's `roughplastic`, same defaults):
//! `diffuse_reflectance` (0.5), `specular_reflectance` (1.0), `int_ior`
//! ("polypropylene" = 1.49), `ext_ior` ("air"), or `eta` (extension),
//! `nonlinear` (false), `distribution` (beckmann), `alpha` (0.1; isotropic
//! only, as in Mitsuba), `sample_visible` (true); `height_correlated`
//! (false, extension, for the specular lobe).
//!
//! References: Weidlich & Wilkie 2007, "Arbitrarily Layered Micro-Facet
//! Surfaces"; Kelemen & Szirmay-Kalos 2001, "A Microfacet Based Coupled
//! Specular-Matte BRDF Model with Importance Sampling"; Walter et al. 2007;
//! Mitsuba 3 `roughplastic.cpp`.

use super::plastic::tex_mean;
use super::rough::{Roughness, ALPHA, ALPHA_U, ALPHA_V, DISTRIBUTION, HEIGHT_CORRELATED, SAMPLE_VISIBLE};
use super::{weighted, Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel;
use crate::geometry::{reflect_about, Vec2, Vec3};
use crate::microfacet::{quadrature_etas, Distribution, Microfacet};
use crate::params::{ParamDecl, Params};
use crate::real::{Real, V3};
use crate::sampling::{square_to_cosine_hemisphere, square_to_cosine_hemisphere_pdf};
use crate::texture::Tex;
use std::f32::consts::FRAC_1_PI;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("diffuse_reflectance", 0.5, 0.0, 1.0, "albedo ρ of the diffuse base under the coating"),
    ParamDecl::rgb("specular_reflectance", 1.0, 0.0, 1.0, "tint of the specular reflection (not physical)"),
    ParamDecl::ior("int_ior", "polypropylene", "index of refraction of the coating (number or name)"),
    ParamDecl::ior("ext_ior", "air", "exterior index of refraction (number or name)"),
    ParamDecl::float("eta", 1.49, 1e-3, 100.0, "relative IOR int_ior/ext_ior (instead of int_ior and ext_ior)").optional().ui(1.0, 3.0),
    ParamDecl::boolean("nonlinear", false, "account for the base's absorption on internal bounces (1 − ρ·F instead of 1 − F)"),
    DISTRIBUTION,
    ParamDecl { texture: false, ..ALPHA },
    ParamDecl { texture: false, doc: "as alpha_v; roughplastic is isotropic, so alpha_u must equal alpha_v", ..ALPHA_U },
    ParamDecl { texture: false, doc: "as alpha_u; roughplastic is isotropic, so alpha_u must equal alpha_v", ..ALPHA_V },
    SAMPLE_VISIBLE,
    HEIGHT_CORRELATED,
    ParamDecl::choice("tables", &["quadrature", "interpolated"], "quadrature",
        "T(θ) and F_int by Mitsuba's quadrature at build (0.2-0.9 s per α, η; cached) or interpolated in a precomputed grid (0.1-0.2 ms; smooth in α and η, for fitting; within 4e-3 for α ≥ 0.01, see GRID_ALPHA)"),
];

pub static MODEL: Model = Model {
    name: "roughplastic",
    summary: "rough dielectric coating (microfacet) over a diffuse base, with internal scattering",
    paper: "Weidlich & Wilkie 2007, Arbitrarily Layered Micro-Facet Surfaces; Walter et al. 2007; Mitsuba 3 roughplastic",
    params: PARAMS,
    anisotropic: false,
    plausible: true,
    mitsuba: true,
    nested: 0,
    build: Build::Leaf(build),
};

/// Size of the rough-transmittance table in cos θ (Mitsuba's MI_ROUGH_TRANSMITTANCE_RES).
pub const TABLE_RES: usize = 64;

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let eta = super::dielectric::relative_ior(p)?;
    if eta == 1.0 {
        let name = if p.has("eta") { "eta" } else { "int_ior" };
        return Err(p.error(name, "the interior and exterior indices of refraction must differ"));
    }
    let rough = Roughness::from_params(p)?;
    let (au, av) = (rough.alpha_u.eval_f(Vec2::ZERO), rough.alpha_v.eval_f(Vec2::ZERO));
    if au != av {
        return Err(p.error("alpha_u", "roughplastic does not support anisotropic roughness (alpha_u must equal alpha_v), as in Mitsuba 3"));
    }
    let mf = Microfacet::isotropic(rough.distribution, au, rough.sample_visible).with_height_correlated(rough.height_correlated);
    let diffuse_reflectance = p.tex("diffuse_reflectance")?;
    let specular_reflectance = p.tex("specular_reflectance")?;
    let (d_mean, s_mean) = (tex_mean(&diffuse_reflectance), tex_mean(&specular_reflectance));
    let interpolated = p.string("tables")? == "interpolated";
    let (external_transmittance, internal_reflectance) =
        interpolated.then(|| interpolated_tables(mf.distribution, mf.alpha_u, eta)).flatten().unwrap_or_else(|| cached_tables(&mf, eta));
    Ok(Arc::new(RoughPlastic {
        eta,
        inv_eta_2: 1.0 / (eta * eta),
        mf,
        external_transmittance,
        internal_reflectance,
        specular_sampling_weight: s_mean / (d_mean + s_mean),
        nonlinear: p.boolean("nonlinear")?,
        diffuse_reflectance,
        specular_reflectance,
    }))
}

/// [`rough_tables`] with a small memo: loading the same roughplastic again
/// (re-loads, tests, a UI toggling other parameters) skips the quadrature.
fn cached_tables(mf: &Microfacet, eta: f32) -> (Vec<f32>, f32) {
    use std::sync::Mutex;
    type Key = (crate::microfacet::Distribution, u32, u32);
    static CACHE: Mutex<Vec<(Key, (Vec<f32>, f32))>> = Mutex::new(Vec::new());
    let key = (mf.distribution, mf.alpha_u.to_bits(), eta.to_bits());
    if let Some((_, v)) = CACHE.lock().unwrap_or_else(|e| e.into_inner()).iter().find(|(k, _)| *k == key) {
        return v.clone();
    }
    let v = rough_tables(mf, eta);
    let mut c = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if c.len() >= 32 {
        c.remove(0);
    }
    c.push((key, v.clone()));
    v
}

/// T(cos θ) on a uniform grid of cos θ in [0, 1] (from outside) and the
/// cosine-weighted hemispherical reflectance of the interface from inside.
pub fn rough_tables(mf: &Microfacet, eta: f32) -> (Vec<f32>, f32) {
    let mut v = exact_tables(mf.distribution, &[mf.alpha_u], &[eta]);
    let internal = v.pop().unwrap_or(0.0);
    (v, internal)
}

/// [`rough_tables`] at every (α, η) of `alphas` × `etas` (all η on the same
/// side of 1), as rows of `TABLE_RES + 1` values (T, then F_int), α-major.
/// The visible normals of each (α, cos θ) are sampled once for all η.
pub fn exact_tables(distribution: Distribution, alphas: &[f32], etas: &[f32]) -> Vec<f32> {
    use rayon::prelude::*;
    let inv: Vec<f32> = etas.iter().map(|e| 1.0 / e).collect();
    // The quadratures assume the separable Smith G1 of the distribution.
    let cells: Vec<(Vec<f32>, Vec<f32>)> = (0..alphas.len() * TABLE_RES)
        .into_par_iter()
        .map(|k| {
            let mf = Microfacet::isotropic(distribution, alphas[k / TABLE_RES], true);
            let mu = ((k % TABLE_RES) as f32 / (TABLE_RES - 1) as f32).max(1e-6);
            let w = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let r = quadrature_etas(&mf, w, &inv, false).into_iter().map(|r| r * w.z).collect();
            (quadrature_etas(&mf, w, etas, true), r)
        })
        .collect();
    let mut out = Vec::with_capacity(alphas.len() * etas.len() * (TABLE_RES + 1));
    for rows in cells.chunks(TABLE_RES) {
        for j in 0..etas.len() {
            out.extend(rows.iter().map(|(t, _)| t[j]));
            let internal: f32 = rows.iter().map(|(_, r)| r[j]).sum();
            out.push(internal / TABLE_RES as f32 * 2.0);
        }
    }
    out
}

/// The grid of [`exact_tables`] behind `tables = "interpolated"`: `GRID_ALPHA.2`
/// nodes uniform in ln α over [`GRID_ALPHA.0`, `GRID_ALPHA.1`], `GRID_ETA.2` uniform
/// in 1/η² over [`GRID_ETA.0`, `GRID_ETA.1`] (1 − F_int ≈ (1 − F̄_ext)/η² is then
/// nearly linear), per distribution (Beckmann, then GGX). Each node stores the 64
/// T values and (1 − F_int)·η², f32 little-endian, 0.8 MB; written by
/// `cargo run --release -p gonio --example roughplastic_tables -- write`.
/// Outside the grid (or η < 1) the quadrature is used.
///
/// Accuracy (that example's `error 60` mode: 60 random (α, η) per distribution,
/// log-uniform α, uniform 1/η², against the quadrature): T within 7.2e-4 relative
/// (4.3e-4 GGX; floor 1e-2, worst at η ≈ 1.02–1.05 and grazing rows); the diffuse
/// factor 1/(1 − F_int) within 1.6e-4 (Beckmann, 0.01 ≤ α < 0.5), 5.7e-4 (α ≥ 0.5),
/// and for GGX 3.9e-3 (0.01 ≤ α < 0.1), 9.7e-4 (0.1–0.5), 3.6e-4 (≥ 0.5); below
/// α = 0.01 up to 3.4e-2. That is above the 2e-4 of the Mitsuba cross-checks,
/// which is why "quadrature" stays the default: the quadrature itself is not smooth
/// in α and η (Gauss-Legendre nodes crossing the horizon and the critical angle
/// make F_int jitter by ~4e-5, a step at each crossing for small α), which bounds
/// any smooth interpolant; the grid is for fitting and interaction.
pub const GRID_ALPHA: (f32, f32, usize) = (1e-3, 2.0, 49);
pub const GRID_ETA: (f32, f32, usize) = (1.01, 3.0, 33);
static GRID: &[u8] = include_bytes!("roughplastic_tables.bin");

/// The grid's (α, η) nodes.
pub fn grid_nodes() -> (Vec<f32>, Vec<f32>) {
    let (a0, a1, na) = GRID_ALPHA;
    let (e0, e1, ne) = GRID_ETA;
    let (l0, l1) = ((a0 as f64).ln(), (a1 as f64).ln());
    let (y0, y1) = (1.0 / (e0 as f64).powi(2), 1.0 / (e1 as f64).powi(2));
    let alphas = (0..na).map(|i| (l0 + (l1 - l0) * i as f64 / (na - 1) as f64).exp() as f32).collect();
    let etas = (0..ne).map(|j| (1.0 / (y0 + (y1 - y0) * j as f64 / (ne - 1) as f64).sqrt()) as f32).collect();
    (alphas, etas)
}

/// The grid's data for one distribution, as stored: [`exact_tables`] at its
/// nodes with F_int replaced by (1 − F_int)·η².
pub fn grid_data(distribution: Distribution) -> Vec<f32> {
    let (alphas, etas) = grid_nodes();
    let mut v = exact_tables(distribution, &alphas, &etas);
    for (k, row) in v.chunks_mut(TABLE_RES + 1).enumerate() {
        let e = etas[k % etas.len()];
        row[TABLE_RES] = (1.0 - row[TABLE_RES]) * e * e;
    }
    v
}

/// The tables at (α, η) interpolated in the grid (None outside it), over any
/// [`Real`]: f32 for the model, dual numbers for the fitter (the cubic Lagrange
/// weights are polynomials in the grid coordinates, so T and F_int are
/// differentiable in α and η).
pub fn interpolated_tables<R: Real>(distribution: Distribution, alpha: R, eta: R) -> Option<(Vec<R>, R)> {
    let (a0, a1, na) = GRID_ALPHA;
    let (e0, e1, ne) = GRID_ETA;
    let (a, e) = (alpha.value(), eta.value());
    if !(a >= a0 && a <= a1 && e >= e0 && e <= e1) {
        return None;
    }
    let block = na * ne * (TABLE_RES + 1);
    let at = if distribution == Distribution::Ggx { block } else { 0 };
    let get = |k: usize| {
        let b = &GRID[(at + k) * 4..(at + k) * 4 + 4];
        f32::from_le_bytes([b[0], b[1], b[2], b[3]])
    };
    let sa = (alpha * (1.0 / a0)).ln() * ((na - 1) as f32 / (a1 / a0).ln());
    let (y0, y1) = (1.0 / (e0 * e0), 1.0 / (e1 * e1));
    let inv_eta_2 = (eta * eta).recip();
    let se = (inv_eta_2 - y0) * ((ne - 1) as f32 / (y1 - y0));
    let mut v = interp_rows(get, na, ne, TABLE_RES + 1, sa, se);
    let internal = R::c(1.0) - v[TABLE_RES] * inv_eta_2;
    v.truncate(TABLE_RES);
    Some((v, internal))
}

/// Tensor-product cubic Lagrange interpolation (4 × 4 nodes, error O(h⁴);
/// Catmull-Rom is only O(h³)) of rows of `row` values on a uniform `n_a` × `n_e`
/// grid (`get(k)`: the k-th value, rows α-major), at fractional node indices.
pub fn interp_rows<R: Real>(get: impl Fn(usize) -> f32, n_a: usize, n_e: usize, row: usize, sa: R, se: R) -> Vec<R> {
    fn stencil<R: Real>(s: R, n: usize) -> (usize, [R; 4]) {
        let i0 = (s.value().floor() as isize - 1).clamp(0, n as isize - 4) as usize;
        let t = s - i0 as f32;
        let (a, b, c, d) = (t, t - 1.0, t - 2.0, t - 3.0);
        (i0, [-(b * c * d) * (1.0 / 6.0), a * c * d * 0.5, -(a * b * d) * 0.5, a * b * c * (1.0 / 6.0)])
    }
    let (ia, wa) = stencil(sa, n_a);
    let (ie, we) = stencil(se, n_e);
    let mut out = vec![R::c(0.0); row];
    for (p, &wp) in wa.iter().enumerate() {
        for (q, &wq) in we.iter().enumerate() {
            let w = wp * wq;
            let base = ((ia + p) * n_e + ie + q) * row;
            for (k, o) in out.iter_mut().enumerate() {
                *o += w * get(base + k);
            }
        }
    }
    out
}

/// roughplastic's f apart from its textures, over any [`Real`]: f32 for the
/// model's eval, dual numbers for the fitter's derivatives of the same formula.
#[derive(Debug, Clone, Copy)]
pub struct Coating<'a, R: Real = f32> {
    pub mf: Microfacet<R>,
    pub eta: R,
    pub inv_eta_2: R,
    /// T(cos θ) on [`TABLE_RES`] uniform steps of cos θ in [0, 1].
    pub transmittance: &'a [R],
    pub internal_reflectance: R,
    pub nonlinear: bool,
}

/// f and the terms the pdf reuses: D(h), G1(wo), T(θo).
pub struct CoatingEval<R> {
    pub f: [R; 3],
    pub d: R,
    pub g1_wo: R,
    pub t_o: R,
}

impl<R: Real> Coating<'_, R> {
    /// Linear interpolation in the transmittance table (Mitsuba's lerp_gather).
    pub fn transmittance(&self, cos_theta: f32) -> R {
        let x = cos_theta * (TABLE_RES - 1) as f32;
        let i = (x as usize).min(TABLE_RES - 2);
        let (v0, v1) = (self.transmittance[i], self.transmittance[i + 1]);
        v0 + (v1 - v0) * (x - i as f32)
    }

    /// f(wi, wo) for both directions above the surface, with diffuse albedo
    /// `kd` and specular tint `ks`: the module doc's f_s + f_d.
    #[inline(always)]
    pub fn eval(&self, kd: [R; 3], ks: [R; 3], wi: Vec3, wo: Vec3) -> CoatingEval<R> {
        let mf = &self.mf;
        let hf = (wi + wo).normalize();
        let (h, vi, vo) = (V3::from_vec3(hf), V3::from_vec3(wi), V3::from_vec3(wo));
        let d = mf.d(h);
        let g1_wo = mf.smith_g1(vo, h);
        let g = if mf.height_correlated { mf.g(vo, vi, h) } else { g1_wo * mf.smith_g1(vi, h) };
        let f_r = fresnel::dielectric(R::c(wo.dot(hf)), self.eta).0;
        let spec = f_r * d * g / (4.0 * wo.z * wi.z);
        let (t_o, t_i) = (self.transmittance(wo.z), self.transmittance(wi.z));
        let diff = self.inv_eta_2 * FRAC_1_PI * t_o * t_i;
        let f = [0, 1, 2].map(|j| {
            let base = if self.nonlinear { kd[j] / (R::c(1.0) - kd[j] * self.internal_reflectance) } else { kd[j] / (R::c(1.0) - self.internal_reflectance) };
            ks[j] * spec + base * diff
        });
        CoatingEval { f, d, g1_wo, t_o }
    }
}

#[derive(Debug, Clone)]
pub struct RoughPlastic {
    pub eta: f32,
    pub inv_eta_2: f32,
    pub mf: Microfacet,
    pub external_transmittance: Vec<f32>,
    pub internal_reflectance: f32,
    pub specular_sampling_weight: f32,
    pub nonlinear: bool,
    pub diffuse_reflectance: Tex,
    pub specular_reflectance: Tex,
}

impl RoughPlastic {
    fn coating(&self) -> Coating<'_> {
        Coating {
            mf: self.mf,
            eta: self.eta,
            inv_eta_2: self.inv_eta_2,
            transmittance: &self.external_transmittance,
            internal_reflectance: self.internal_reflectance,
            nonlinear: self.nonlinear,
        }
    }

    fn prob_specular(&self, t_o: f32) -> f32 {
        // The tabulated transmittance overshoots 1 slightly for η near 1.
        let t_o = t_o.clamp(0.0, 1.0);
        let ps = (1.0 - t_o) * self.specular_sampling_weight;
        let pd = t_o * (1.0 - self.specular_sampling_weight);
        // Both lobes empty (a black coating at grazing angles): choose diffuse.
        if ps + pd > 0.0 {
            ps / (ps + pd)
        } else {
            0.0
        }
    }
}

impl Bsdf for RoughPlastic {
    fn flags(&self) -> Lobe {
        Lobe::GLOSSY_REFLECTION | Lobe::DIFFUSE_REFLECTION
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        self.eval_pdf(ctx, wi, wo).0
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        self.eval_pdf(ctx, wi, wo).1
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        if !(wo.z > 0.0 && wi.z > 0.0) {
            return (Rgb::ZERO, 0.0);
        }
        let mf = &self.mf;
        let c = self.coating().eval(self.diffuse_reflectance.eval(ctx.uv).to_array(), self.specular_reflectance.eval(ctx.uv).to_array(), wi, wo);
        let (d, g1_wo, t_o) = (c.d, c.g1_wo, c.t_o);
        let ps = self.prob_specular(t_o);
        let spec_pdf = if mf.sample_visible { d * g1_wo / (4.0 * wo.z) } else {
            let h = (wi + wo).normalize();
            mf.pdf(wo, h) / (4.0 * wi.dot(h))
        };
        let pdf = spec_pdf * ps + (1.0 - ps) * square_to_cosine_hemisphere_pdf(wi);
        (Rgb::from_array(c.f), pdf)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        if !(wo.z > 0.0) {
            return None;
        }
        let ps = self.prob_specular(self.coating().transmittance(wo.z));
        let u2 = Vec2::new(u.y, u.z);
        let (wi, lobe) = if u.x < ps {
            let (m, _) = self.mf.sample(wo, u2.x, u2.y);
            let m = Vec3::from(m);
            (reflect_about(wo, m), Lobe::GLOSSY_REFLECTION)
        } else {
            (square_to_cosine_hemisphere(u2), Lobe::DIFFUSE_REFLECTION)
        };
        let (f, pdf) = self.eval_pdf(ctx, wi, wo);
        weighted(wi, f, pdf, lobe, 1.0)
    }

    fn is_spatially_varying(&self) -> bool {
        !(self.diffuse_reflectance.is_const() && self.specular_reflectance.is_const())
    }
}
