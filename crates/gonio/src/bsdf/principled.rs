//! # `principled`: the Disney principled BSDF as Mitsuba 3 implements it
//!
//! Burley's artist-friendly model: one `base_color` and a handful of [0, 1]
//! sliders blend a diffuse lobe with Schlick retro-reflection (and an
//! optional Hanrahan-Krueger-like "flatness"), a sheen lobe for cloth, a GGX
//! specular lobe whose Fresnel blends a true dielectric (η from `specular`
//! or `eta`), a tint toward the base colour and a metallic Schlick term, a
//! rough dielectric transmission lobe (`spec_trans`), and a clearcoat lobe
//! with the GTR1 distribution (α from 0.1 to 0.001 as `clearcoat_gloss` goes
//! from 0 to 1), Schlick F0 = 0.04 and separable Smith-GGX masking with
//! α = 0.25. The formulas, defaults, lobe weights, sampling probabilities and
//! edge cases are Mitsuba 3.9's (`src/bsdfs/principled.cpp`,
//! `principledhelpers.h`), so values agree with its `scalar_rgb` variant:
//!
//! - weights brdf = (1 − metallic)(1 − spec_trans), bsdf = (1 − metallic)·spec_trans;
//! - main lobe: GGX with αu = max(0.001, r²/√(1 − 0.9 a)), αv = max(0.001, r²·√(1 − 0.9 a))
//!   (r = `roughness`, a = `anisotropic`), separable Smith G, visible-normal
//!   sampling; reflection F·D·G/(4|cos θi cos θo|), transmission with the
//!   rough-dielectric form of Walter et al. 2007 times √base_color·bsdf;
//! - diffuse: brdf·base_color/π·[(1 − Fi/2)(1 − Fo/2) + Rr(Fo + Fi + Fo Fi (Rr − 1))],
//!   Rr = 2·roughness·cos²θd, F = (1 − cos θ)⁵;
//! - sheen: sheen·(1 − metallic)·(1 − cos θd)⁵·lerp(1, tint, sheen_tint);
//! - clearcoat: 0.25·clearcoat·F·D·G, which is Mitsuba's expression
//!   (it lacks the 1/(4 cos θi cos θo) of a microfacet lobe; kept for agreement);
//! - from below the surface only the dielectric reflection and transmission
//!   of the main lobe remain (weighted by bsdf).
//!
//! The lobe flags follow Mitsuba: a parameter that is given and not 0 turns
//! its lobe on; `spec_trans` given also replaces η = 1 by 1.001 and
//! specular = 0 by 0.001 (η = 1 cannot transmit).
//!
//! Not physically plausible (`plausible: false`): clearcoat and sheen are
//! added on top of the base without taking their energy from it, the
//! retro-reflection term of a rough diffuse base makes its albedo exceed 1
//! (measured by the tests), and transmission is not reciprocal (by design,
//! radiance scaling). Anisotropic when `anisotropic` > 0.
//!
//! One deviation from Mitsuba, for consistency of `pdf` with `sample`: when
//! `wo` is below the surface and the transmission weight
//! (1 − metallic)·spec_trans is 0, Mitsuba's `pdf` reports a density
//! although its `sample` draws nothing there; gonio's `pdf` returns 0 (`eval`
//! is 0 in both).
//!
//! Parameters (Mitsuba's names and defaults): `base_color` (0.5),
//! `roughness` (0.5), `anisotropic` (0), `metallic` (0), `spec_trans` (0),
//! `specular` (0.5, η = 2/(1 − √(0.08·specular)) − 1) or `eta`, `spec_tint`
//! (0), `sheen` (0), `sheen_tint` (0), `flatness` (0), `clearcoat` (0),
//! `clearcoat_gloss` (0), `main_specular_sampling_rate` (1),
//! `clearcoat_sampling_rate` (1), `diffuse_reflectance_sampling_rate` (1).
//!
//! Reference: B. Burley, "Physically based shading at Disney", SIGGRAPH 2012
//! course notes; B. Burley, "Extending the Disney BRDF to a BSDF with
//! integrated subsurface scattering", SIGGRAPH 2015 course notes;
//! Mitsuba 3 `principled` plugin.

use super::chunk_constants::ChunkConstants;
use super::principled_lanes::{self as lanes, eta_from_specular, eval_lanes, pdf_lanes, sample_lanes, PointValues, PrincipledLanes, Switches};
use super::{Bsdf, Build, Context, Lobe, Model, Sample, TransportMode};
use crate::batch::{EvalTask, Lanes, PdfTask, SampleTask};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::Vec3;
use crate::params::{ParamDecl, Params, Parsed};
use crate::real::Real;
use crate::simd::{Dirs, Mask, Rgbs, SampleLanes, LANES};
use crate::texture::Tex;
use std::marker::PhantomData;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("base_color", 0.5, 0.0, 1.0, "colour of the diffuse, metallic and tinted lobes"),
    ParamDecl::float("roughness", 0.5, 0.0, 1.0, "roughness of the main specular lobes (α = roughness²) and of the retro-reflection").textured(),
    ParamDecl::float("anisotropic", 0.0, 0.0, 1.0, "degree of anisotropy of the main lobe (0 = isotropic; αu along U is the larger)").textured(),
    ParamDecl::float("metallic", 0.0, 0.0, 1.0, "blend from dielectric (0) to metal (1)").textured(),
    ParamDecl::float("spec_trans", 0.0, 0.0, 1.0, "blend of the opaque base (0) and rough dielectric transmission (1)").textured(),
    ParamDecl::float("specular", 0.5, 0.0, 1.0, "Fresnel strength: η = 2/(1 − √(0.08·specular)) − 1 (instead of eta)"),
    ParamDecl::float("eta", 1.5, 1e-3, 100.0, "relative IOR of the dielectric (instead of specular)").optional().ui(1.0, 3.0),
    ParamDecl::float("spec_tint", 0.0, 0.0, 1.0, "fraction of the dielectric reflection tinted toward base_color").textured(),
    ParamDecl::float("sheen", 0.0, 0.0, 1.0, "strength of the grazing sheen lobe (cloth)").textured(),
    ParamDecl::float("sheen_tint", 0.0, 0.0, 1.0, "fraction of the sheen tinted toward base_color").textured(),
    ParamDecl::float("flatness", 0.0, 0.0, 1.0, "blend of the diffuse lobe toward the fake subsurface lobe").textured(),
    ParamDecl::float("clearcoat", 0.0, 0.0, 1.0, "strength of the clearcoat lobe").textured(),
    ParamDecl::float("clearcoat_gloss", 0.0, 0.0, 1.0, "gloss of the clearcoat (GTR1 α from 0.1 to 0.001)").textured(),
    ParamDecl::float("main_specular_sampling_rate", 1.0, 0.0, 1000.0, "relative rate of sampling the main specular lobes").ui(0.0, 4.0),
    ParamDecl::float("clearcoat_sampling_rate", 1.0, 0.0, 1000.0, "relative rate of sampling the clearcoat").ui(0.0, 4.0),
    ParamDecl::float("diffuse_reflectance_sampling_rate", 1.0, 0.0, 1000.0, "relative rate of sampling the diffuse lobe").ui(0.0, 4.0),
];

pub static MODEL: Model = Model {
    name: "principled",
    summary: "Disney principled BSDF (diffuse, retro, sheen, GGX specular, metal, transmission, clearcoat), Mitsuba 3's",
    paper: "Burley 2012 and 2015, SIGGRAPH course notes; Mitsuba 3 principled",
    params: PARAMS,
    anisotropic: true,
    plausible: false,
    mitsuba: true,
    nested: 0,
    build: Build::Leaf(build),
};

/// Mitsuba's `get_flag`: given, and not the number 0.
fn flag(p: &Params, name: &str) -> bool {
    match p.get(name) {
        None => false,
        Some(Parsed::Float(x)) => *x != 0.0,
        Some(Parsed::Int(i)) => *i != 0,
        Some(_) => true,
    }
}

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let has_spec_trans = flag(p, "spec_trans");
    let eta = if let Some(eta) = p.opt_float("eta")? {
        if p.has("specular") {
            return Err(Error::value(p.model, "eta", "give either 'eta' or 'specular', not both (they determine each other)"));
        }
        if has_spec_trans && eta == 1.0 {
            1.001
        } else {
            eta
        }
    } else {
        let mut s = p.float("specular")?;
        if has_spec_trans && s == 0.0 {
            s = 1e-3;
        }
        eta_from_specular(s)
    };
    let mut b = Principled {
        base_color: p.tex("base_color")?,
        roughness: p.tex("roughness")?,
        anisotropic: p.tex("anisotropic")?,
        metallic: p.tex("metallic")?,
        spec_trans: p.tex("spec_trans")?,
        spec_tint: p.tex("spec_tint")?,
        sheen: p.tex("sheen")?,
        sheen_tint: p.tex("sheen_tint")?,
        flatness: p.tex("flatness")?,
        clearcoat: p.tex("clearcoat")?,
        clearcoat_gloss: p.tex("clearcoat_gloss")?,
        eta,
        switches: Switches {
            has_anisotropic: flag(p, "anisotropic"),
            has_spec_trans,
            has_sheen: flag(p, "sheen"),
            has_sheen_tint: flag(p, "sheen_tint"),
            has_flatness: flag(p, "flatness"),
            has_spec_tint: flag(p, "spec_tint"),
            has_metallic: flag(p, "metallic"),
            has_clearcoat: flag(p, "clearcoat"),
            spec_srate: p.float("main_specular_sampling_rate")?,
            clearcoat_srate: p.float("clearcoat_sampling_rate")?,
            diff_refl_srate: p.float("diffuse_reflectance_sampling_rate")?,
        },
        uniform_lanes: ChunkConstants::none(),
    };
    b.uniform_lanes = ChunkConstants::new(!b.is_spatially_varying(), |ctx| b.lane_constants(ctx));
    Ok(Arc::new(b))
}

#[derive(Debug, Clone)]
pub struct Principled {
    pub base_color: Tex,
    pub roughness: Tex,
    pub anisotropic: Tex,
    pub metallic: Tex,
    pub spec_trans: Tex,
    pub spec_tint: Tex,
    pub sheen: Tex,
    pub sheen_tint: Tex,
    pub flatness: Tex,
    pub clearcoat: Tex,
    pub clearcoat_gloss: Tex,
    /// Relative IOR int/ext.
    pub eta: f32,
    /// The lobes present (Mitsuba's flags) and the sampling rates.
    switches: Switches,
    /// The lane constants, made at load where no parameter is textured.
    uniform_lanes: ChunkConstants<PrincipledLanes>,
}

impl Principled {
    #[inline(always)]
    fn chunk_constants<'a>(&'a self, ctx: &Context, made: &'a mut Option<PrincipledLanes>) -> &'a PrincipledLanes {
        self.uniform_lanes.get(ctx, made, |c| self.lane_constants(c))
    }

    /// The parameters at `ctx.uv` (a lobe the material lacks reads 0), made into the lanes' constants.
    fn lane_constants(&self, ctx: &Context) -> PrincipledLanes {
        let (uv, sw) = (ctx.uv, &self.switches);
        let on = |has: bool, t: &Tex| if has { t.eval_f(uv) } else { 0.0 };
        let p = PointValues {
            base: self.base_color.eval(uv).into(),
            roughness: self.roughness.eval_f(uv),
            anisotropic: on(sw.has_anisotropic, &self.anisotropic),
            metallic: on(sw.has_metallic, &self.metallic),
            spec_trans: on(sw.has_spec_trans, &self.spec_trans),
            eta: self.eta,
            spec_tint: on(sw.has_spec_tint, &self.spec_tint),
            sheen: on(sw.has_sheen, &self.sheen),
            sheen_tint: on(sw.has_sheen_tint, &self.sheen_tint),
            flatness: on(sw.has_flatness, &self.flatness),
            clearcoat: on(sw.has_clearcoat, &self.clearcoat),
            clearcoat_gloss: on(sw.has_clearcoat, &self.clearcoat_gloss),
        };
        PrincipledLanes::new(&p, sw, ctx.mode == TransportMode::Radiance)
    }
}

impl Bsdf for Principled {
    fn flags(&self) -> Lobe {
        let mut f = Lobe::DIFFUSE_REFLECTION | Lobe::GLOSSY_REFLECTION;
        if self.switches.has_spec_trans {
            f = f | Lobe::GLOSSY_TRANSMISSION;
        }
        f
    }

    // The scalar path is the one-lane instance of the chunk kernels' formulas.
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        self.lane_constants(ctx).eval_mi(wo.into(), wi.into()).into()
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        self.lane_constants(ctx).pdf_mi(wo.into(), wi.into())
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        let s = self.lane_constants(ctx).sample_mi(wo.into(), u.into(), 1.0);
        s.ok.then_some(Sample { wi: s.wi.into(), weight: s.weight.into(), pdf: s.pdf, lobe: Lobe(s.lobe), eta: s.eta })
    }

    fn eval_task(&self, ctx: &Context, t: &EvalTask<'_>) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        lanes::with_switches!(k, eval_task_lanes(k, t))
    }

    fn pdf_task(&self, ctx: &Context, t: &PdfTask<'_>) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        lanes::with_switches!(k, pdf_task_lanes(k, t))
    }

    fn sample_task(&self, ctx: &Context, t: &SampleTask<'_>) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        lanes::with_switches!(k, sample_task_lanes(k, t))
    }

    fn eval_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut Rgbs) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        lanes::with_switches!(k, eval_lanes(k, wi, wo, valid, out))
    }

    fn pdf_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut [f32; LANES]) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        lanes::with_switches!(k, pdf_lanes(k, wi, wo, valid, out))
    }

    fn sample_chunk(&self, ctx: &Context, wo: &Dirs, u: &Dirs, valid: &Mask, _n: usize, out: &mut SampleLanes) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        lanes::with_switches!(k, sample_lanes(k, wo, u, valid, out))
    }

    fn is_spatially_varying(&self) -> bool {
        [
            &self.base_color,
            &self.roughness,
            &self.anisotropic,
            &self.metallic,
            &self.spec_trans,
            &self.spec_tint,
            &self.sheen,
            &self.sheen_tint,
            &self.flatness,
            &self.clearcoat,
            &self.clearcoat_gloss,
        ]
        .iter()
        .any(|t| !t.is_const())
    }
}

/// The lane kernels of one instance, as a `batch::Task` runs them (a struct
/// with `#[inline(always)]` methods, not a closure: see `batch::Lanes`).
struct Kernels<'k, R, const CC: bool, const ST: bool>(&'k PrincipledLanes, PhantomData<R>);

impl<R: Real, const CC: bool, const ST: bool> Lanes<Rgbs> for Kernels<'_, R, CC, ST> {
    #[inline(always)]
    fn lanes(&self, wi: &Dirs, wo: &Dirs, valid: &Mask, _s: usize, _n: usize, out: &mut Rgbs) {
        eval_lanes::<R, CC, ST>(self.0, wi, wo, valid, out)
    }
}

impl<R: Real, const CC: bool, const ST: bool> Lanes<[f32; LANES]> for Kernels<'_, R, CC, ST> {
    #[inline(always)]
    fn lanes(&self, wi: &Dirs, wo: &Dirs, valid: &Mask, _s: usize, _n: usize, out: &mut [f32; LANES]) {
        pdf_lanes::<R, CC, ST>(self.0, wi, wo, valid, out)
    }
}

impl<R: Real, const CC: bool, const ST: bool> Lanes<SampleLanes> for Kernels<'_, R, CC, ST> {
    #[inline(always)]
    fn lanes(&self, wo: &Dirs, u: &Dirs, valid: &Mask, _s: usize, _n: usize, out: &mut SampleLanes) {
        sample_lanes::<R, CC, ST>(self.0, wo, u, valid, out)
    }
}

/// A batch task's runs through the lane kernels, in one dispatch arm (see `batch::Task`).
#[inline(always)]
fn eval_task_lanes<R: Real, const CC: bool, const ST: bool>(k: &PrincipledLanes, t: &EvalTask<'_>) {
    t.run(&Kernels::<R, CC, ST>(k, PhantomData))
}

#[inline(always)]
fn pdf_task_lanes<R: Real, const CC: bool, const ST: bool>(k: &PrincipledLanes, t: &PdfTask<'_>) {
    t.run(&Kernels::<R, CC, ST>(k, PhantomData))
}

#[inline(always)]
fn sample_task_lanes<R: Real, const CC: bool, const ST: bool>(k: &PrincipledLanes, t: &SampleTask<'_>) {
    t.run(&Kernels::<R, CC, ST>(k, PhantomData))
}

#[cfg(test)]
mod tests {
    use crate::test_support::*;
    use super::*;
    use crate::params::{Dict, Value};

    fn load(pairs: &[(&str, f64)]) -> Arc<dyn Bsdf> {
        let mut d = Dict::new().with("type", Value::Str("principled".into()));
        for (k, v) in pairs {
            d.set(*k, Value::Float(*v));
        }
        crate::catalogue::load(&d).unwrap().bsdf
    }

    #[test]
    fn sample_matches_pdf_and_eval() {
        let b = load(&[("roughness", 0.4), ("metallic", 0.3), ("clearcoat", 0.5), ("clearcoat_gloss", 0.6), ("sheen", 0.4), ("anisotropic", 0.5), ("spec_tint", 0.3)]);
        assert_sample_consistent(&*b);
        assert_pdf_normalized(&*b);
    }

    #[test]
    fn rough_diffuse_base_reflects_more_than_it_receives() {
        // The retro-reflection term: a white, rough, non-metallic base has albedo > 1 at grazing view.
        let b = load(&[("base_color", 1.0), ("roughness", 1.0), ("specular", 0.0)]);
        let a = albedo(&*b, crate::geometry::spherical_direction(1.4, 0.0), 64, 256).x;
        assert!(a > 1.0, "{a}");
    }

    #[test]
    fn eta_and_specular_are_exclusive() {
        let d = Dict::new().with("type", Value::Str("principled".into())).with("eta", Value::Float(1.5)).with("specular", Value::Float(0.5));
        let e = crate::catalogue::load(&d).unwrap_err().to_string();
        assert!(e.contains("eta") && e.contains("specular"), "{e}");
    }
}
