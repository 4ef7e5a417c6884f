//! The BSDF interface, the sample record, lobe flags, and a model's declaration
//! ([`Model`]; the catalogue, `crate::catalogue`, lists and loads them).
//!
//! Conventions (docs/conventions.md): local frame with z = N; `wi` points toward the
//! light, `wo` toward the viewer, both away from the surface; `eval` returns
//! f(wi, wo) in sr⁻¹ without the cosine; `sample(wo, u)` draws `wi` and
//! returns `weight = f·|cos θi| / pdf`. Delta lobes evaluate to 0 and are
//! only reached through `sample`, whose `pdf` is then the discrete
//! probability of the chosen lobe.

use crate::batch::{EvalTask, PdfTask, SampleTask};
use crate::color::Rgb;
use crate::error::Result;
use crate::geometry::{Vec2, Vec3};
use crate::params::{ParamDecl, Params};
use crate::simd::{Dirs, Mask, Rgbs, SampleLanes, LANES};
use std::fmt::Debug;
use std::sync::Arc;

pub mod conductor;
pub mod dielectric;
pub mod diffuse;
pub mod rough;
mod chunk_constants;
pub mod roughconductor;
pub mod roughdielectric;
pub mod plastic;
pub mod roughplastic;
pub mod blendbsdf;
pub mod twosided;

// The lecture's empirical models and Disney's principled BRDF.
pub mod ashikhmin_shirley;
pub mod blinn_phong;
pub mod cook_torrance;
pub mod lafortune;
pub mod lobes;
pub mod oren_nayar;
pub mod phong;
pub mod phong_original;
pub mod principled;
pub(crate) mod principled_lanes;
pub mod ward;
pub mod tabulated;
pub mod btf;
pub mod subsurface;

/// A model's declaration: what it is, where it comes from, its parameters,
/// how it is built. Each model file declares one `MODEL`; the catalogue lists it.
#[derive(Debug)]
pub struct Model {
    /// The `type` name (Mitsuba 3's where the model is Mitsuba's).
    pub name: &'static str,
    /// One line: what the model is.
    pub summary: &'static str,
    /// The paper (or book section) its formulas come from.
    pub paper: &'static str,
    pub params: &'static [ParamDecl],
    /// Whether it can be anisotropic (with the right parameters).
    pub anisotropic: bool,
    /// Physically plausible: reciprocal and energy conserving for valid parameters.
    pub plausible: bool,
    /// Same dictionary, same BSDF as Mitsuba 3.
    pub mitsuba: bool,
    /// How many nested BSDF dictionaries it takes (blendbsdf: 2, twosided: 1 or 2).
    pub nested: usize,
    pub build: Build,
}

impl Model {
    pub fn param(&self, name: &str) -> Option<&'static ParamDecl> {
        self.params.iter().find(|p| p.name == name)
    }
}

/// How a model is built from its validated parameters.
#[derive(Debug)]
pub enum Build {
    /// From the parameters alone.
    Leaf(fn(&Params) -> Result<Arc<dyn Bsdf>>),
    /// From the parameters and the nested BSDFs, which the loader builds first,
    /// in the order given; `defaults` (type names, loaded with their defaults)
    /// stand in when the dictionary nests none.
    Nested { build: fn(&Params, Vec<Arc<dyn Bsdf>>) -> Result<Arc<dyn Bsdf>>, defaults: &'static [&'static str] },
}

/// Lobe flags (pbrt-v4's BxDFFlags): a lobe is reflection or transmission,
/// and diffuse, glossy or delta (specular).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Lobe(pub u32);

impl Lobe {
    pub const NONE: Lobe = Lobe(0);
    pub const REFLECTION: Lobe = Lobe(1);
    pub const TRANSMISSION: Lobe = Lobe(2);
    pub const DIFFUSE: Lobe = Lobe(4);
    pub const GLOSSY: Lobe = Lobe(8);
    pub const DELTA: Lobe = Lobe(16);

    pub const DIFFUSE_REFLECTION: Lobe = Lobe(1 | 4);
    pub const DIFFUSE_TRANSMISSION: Lobe = Lobe(2 | 4);
    pub const GLOSSY_REFLECTION: Lobe = Lobe(1 | 8);
    pub const GLOSSY_TRANSMISSION: Lobe = Lobe(2 | 8);
    pub const DELTA_REFLECTION: Lobe = Lobe(1 | 16);
    pub const DELTA_TRANSMISSION: Lobe = Lobe(2 | 16);

    #[inline]
    pub fn contains(self, other: Lobe) -> bool {
        self.0 & other.0 == other.0 && other.0 != 0
    }
    #[inline]
    pub fn intersects(self, other: Lobe) -> bool {
        self.0 & other.0 != 0
    }
    pub fn is_delta(self) -> bool {
        self.intersects(Lobe::DELTA)
    }
    /// Every lobe of this set is delta (nothing to evaluate).
    pub fn is_pure_delta(self) -> bool {
        self.is_delta() && !self.intersects(Lobe(Lobe::DIFFUSE.0 | Lobe::GLOSSY.0))
    }
    pub fn has_transmission(self) -> bool {
        self.intersects(Lobe::TRANSMISSION)
    }
    pub fn name(self) -> String {
        let mut parts = vec![];
        for (f, n) in [(Lobe::DIFFUSE, "diffuse"), (Lobe::GLOSSY, "glossy"), (Lobe::DELTA, "delta")] {
            if self.intersects(f) {
                parts.push(n);
            }
        }
        for (f, n) in [(Lobe::REFLECTION, "reflection"), (Lobe::TRANSMISSION, "transmission")] {
            if self.intersects(f) {
                parts.push(n);
            }
        }
        if parts.is_empty() {
            "none".into()
        } else {
            parts.join(" ")
        }
    }
}

impl std::ops::BitOr for Lobe {
    type Output = Lobe;
    fn bitor(self, o: Lobe) -> Lobe {
        Lobe(self.0 | o.0)
    }
}

/// Radiance (camera paths; the default) or importance (light paths): only
/// refraction's η² scaling depends on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TransportMode {
    #[default]
    Radiance,
    Importance,
}

/// What a BSDF query knows about the surface point.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Context {
    pub mode: TransportMode,
    /// Surface (u, v), for textured parameters.
    pub uv: Vec2,
}

/// The result of `sample` (pbrt-v4's BSDFSample).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Sampled direction toward the light, unit length, local frame.
    pub wi: Vec3,
    /// f·|cos θi| / pdf (for delta lobes: Fresnel and tint over the lobe probability).
    pub weight: Rgb,
    /// Solid-angle density of `wi`, or the discrete probability for a delta lobe.
    pub pdf: f32,
    /// The lobe that was sampled.
    pub lobe: Lobe,
    /// Relative IOR η_t/η_i along the sampled path (1 for reflection).
    pub eta: f32,
}

/// A bidirectional scattering distribution function in its local frame.
pub trait Bsdf: Send + Sync + Debug {
    /// The lobes this BSDF may sample.
    fn flags(&self) -> Lobe;

    /// f(wi, wo) in sr⁻¹, without the cosine; 0 for delta lobes.
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb;

    /// Solid-angle density with which `sample(wo, ·)` returns `wi`; 0 for delta lobes.
    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32;

    /// Draw `wi` for the given `wo`. `u.x` chooses a lobe and `(u.y, u.z)`
    /// places the direction, as Mitsuba 3's `sample1` and `sample2`.
    /// `None` where no direction can be drawn (e.g. `wo` below a one-sided surface).
    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample>;

    /// `eval` and `pdf` together (models override this where they share work).
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        (self.eval(ctx, wi, wo), self.pdf(ctx, wi, wo))
    }

    /// Whether evaluation depends on (u, v).
    fn is_spatially_varying(&self) -> bool {
        false
    }

    /// The medium under the surface and its scale (mm per scene unit), for
    /// a renderer's subsurface step (the `subsurface` model).
    fn bssrdf(&self) -> Option<(&crate::bssrdf::Dipole, f32)> {
        None
    }

    /// `eval` over one task of a batch call (a few thousand pairs, in runs of
    /// LANES): `t.run(kernel)` inside one `simd_dispatch!` arm, so that the
    /// loads, the input checks, the model's lane formula, the masking and the
    /// stores are one function per feature level. Hot models override this
    /// with their lane kernel; the default runs `eval_chunk` per run.
    fn eval_task(&self, ctx: &Context, t: &EvalTask<'_>) {
        crate::simd_dispatch!(t.run(&|wi: &Dirs, wo: &Dirs, valid: &Mask, _s: usize, n: usize, out: &mut Rgbs| self.eval_chunk(ctx, wi, wo, valid, n, out)))
    }

    /// `pdf` over one task of a batch call, as `eval_task`.
    fn pdf_task(&self, ctx: &Context, t: &PdfTask<'_>) {
        crate::simd_dispatch!(t.run(&|wi: &Dirs, wo: &Dirs, valid: &Mask, _s: usize, n: usize, out: &mut [f32; LANES]| self.pdf_chunk(ctx, wi, wo, valid, n, out)))
    }

    /// `sample` over one task of a batch call, as `eval_task`.
    fn sample_task(&self, ctx: &Context, t: &SampleTask<'_>) {
        crate::simd_dispatch!(t.run(&|wo: &Dirs, u: &Dirs, valid: &Mask, _s: usize, n: usize, out: &mut SampleLanes| self.sample_chunk(ctx, wo, u, valid, n, out)))
    }

    /// `eval` for `n ≤ LANES` pairs in structure-of-arrays form; lanes with
    /// `valid[i] == 0` hold no usable directions and must give 0. Hot models
    /// override this with a straight-line kernel run under `simd_dispatch!`;
    /// the default calls `eval` per lane.
    fn eval_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, n: usize, out: &mut Rgbs) {
        for i in 0..n {
            let f = if valid[i] != 0.0 { self.eval(ctx, wi.get(i), wo.get(i)) } else { Rgb::ZERO };
            out.set(i, f);
        }
    }

    /// `pdf` for a chunk, as `eval_chunk`.
    fn pdf_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, n: usize, out: &mut [f32; LANES]) {
        for i in 0..n {
            out[i] = if valid[i] != 0.0 { self.pdf(ctx, wi.get(i), wo.get(i)) } else { 0.0 };
        }
    }

    /// `sample` for a chunk: `u` holds (u.x, u.y, u.z) per lane, already in
    /// [0, 1). Lanes with `valid[i] == 0` and lanes that draw nothing get
    /// `pdf = 0`, `lobe = 0`. The default calls `sample` per lane.
    fn sample_chunk(&self, ctx: &Context, wo: &Dirs, u: &Dirs, valid: &Mask, n: usize, out: &mut SampleLanes) {
        for i in 0..n {
            let s = if valid[i] != 0.0 { self.sample(ctx, wo.get(i), u.get(i)) } else { None };
            store_sample(out, i, s);
        }
    }
}

/// Store one scalar record (or "no sample": pdf 0, lobe 0, η 1) in lane `i` of a chunk.
#[inline(always)]
pub fn store_sample(out: &mut SampleLanes, i: usize, s: Option<Sample>) {
    let s = s.unwrap_or(Sample { wi: Vec3::ZERO, weight: Rgb::ZERO, pdf: 0.0, lobe: Lobe::NONE, eta: 1.0 });
    out.wi.set(i, s.wi);
    out.weight.set(i, s.weight);
    out.pdf[i] = s.pdf;
    out.lobe[i] = s.lobe.0;
    out.eta[i] = s.eta;
}

/// Shared sample-record constructor for non-delta lobes: weight = f·|cos θi|/pdf.
#[inline]
pub fn weighted(wi: Vec3, f: Rgb, pdf: f32, lobe: Lobe, eta: f32) -> Option<Sample> {
    if !(pdf > 0.0) || !pdf.is_finite() {
        return None;
    }
    let weight = f * (wi.z.abs() / pdf);
    if !weight.is_finite() {
        return None;
    }
    Some(Sample { wi, weight, pdf, lobe, eta })
}
