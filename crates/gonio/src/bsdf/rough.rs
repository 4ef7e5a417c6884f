//! Shared parameters of the microfacet models (`roughconductor`,
//! `roughdielectric`, `roughplastic`): the distribution, its roughness
//! (`alpha`, or `alpha_u` and `alpha_v`), the sampling strategy and gonio's
//! `height_correlated` extension. Same names, defaults and rules as Mitsuba
//! 3's `MicrofacetDistribution(props)`: Beckmann, α = 0.1, visible normals.

use crate::error::Result;
use crate::geometry::Vec2;
use crate::microfacet::{Distribution, Microfacet, DISTRIBUTION_NAMES};
use crate::params::{ParamDecl, Params};
use crate::texture::Tex;

pub const DISTRIBUTION: ParamDecl =
    ParamDecl::choice("distribution", DISTRIBUTION_NAMES, "beckmann", "microfacet normal distribution: 'beckmann' or 'ggx' (Trowbridge-Reitz)");
pub const ALPHA: ParamDecl = ParamDecl::float("alpha", 0.1, 0.0, 10.0, "isotropic roughness α (Beckmann: √2 × the RMS slope); clamped to ≥ 1e-4")
    .ui(0.01, 1.0)
    .textured();
pub const ALPHA_U: ParamDecl = ParamDecl::float("alpha_u", 0.1, 0.0, 10.0, "roughness along the tangent U (x); give with alpha_v instead of alpha")
    .optional()
    .ui(0.01, 1.0)
    .textured();
pub const ALPHA_V: ParamDecl = ParamDecl::float("alpha_v", 0.1, 0.0, 10.0, "roughness along the bitangent V (y); give with alpha_u instead of alpha")
    .optional()
    .ui(0.01, 1.0)
    .textured();
pub const SAMPLE_VISIBLE: ParamDecl =
    ParamDecl::boolean("sample_visible", true, "sample only the visible normals (Heitz & d'Eon 2014) instead of D·cos θm");
pub const HEIGHT_CORRELATED: ParamDecl = ParamDecl::boolean(
    "height_correlated",
    false,
    "gonio extension: height-correlated Smith masking-shadowing (Heitz 2014) instead of Mitsuba's separable G1·G1",
);

/// The roughness of a microfacet model, possibly textured.
#[derive(Clone, Debug)]
pub struct Roughness {
    pub distribution: Distribution,
    pub alpha_u: Tex,
    pub alpha_v: Tex,
    pub sample_visible: bool,
    pub height_correlated: bool,
    /// Whether alpha_u and alpha_v were given (Mitsuba's anisotropic flag).
    pub anisotropic: bool,
}

impl Roughness {
    pub fn from_params(p: &Params) -> Result<Roughness> {
        let distribution = Distribution::from_name(&p.string("distribution")?).expect("declared names");
        let (alpha_u, alpha_v, anisotropic) = if p.has("alpha_u") || p.has("alpha_v") {
            if !(p.has("alpha_u") && p.has("alpha_v")) {
                let missing = if p.has("alpha_u") { "alpha_v" } else { "alpha_u" };
                return Err(p.error(missing, "both 'alpha_u' and 'alpha_v' must be given for an anisotropic roughness"));
            }
            if p.has("alpha") {
                return Err(p.error("alpha", "give either 'alpha' or 'alpha_u'/'alpha_v', not both"));
            }
            (p.tex("alpha_u")?, p.tex("alpha_v")?, true)
        } else {
            let a = p.tex("alpha")?;
            (a.clone(), a, false)
        };
        let height_correlated = if p.decls.iter().any(|d| d.name == "height_correlated") { p.boolean("height_correlated")? } else { false };
        Ok(Roughness { distribution, alpha_u, alpha_v, sample_visible: p.boolean("sample_visible")?, height_correlated, anisotropic })
    }

    /// The distribution at surface position `uv`.
    #[inline]
    pub fn at(&self, uv: Vec2) -> Microfacet {
        Microfacet::new(self.distribution, self.alpha_u.eval_f(uv), self.alpha_v.eval_f(uv), self.sample_visible)
            .with_height_correlated(self.height_correlated)
    }

    pub fn is_spatially_varying(&self) -> bool {
        !(self.alpha_u.is_const() && self.alpha_v.is_const())
    }
}

/// The `batch::Lanes` glue of a rough microfacet model's lane kernels, for the
/// instance chosen by the distribution switches (GGX, visible normals,
/// height-correlated G): expanded in the model's module, it calls that module's
/// `LaneConstants`, `eval_lanes`, `pdf_lanes` and `sample_lanes`.
macro_rules! microfacet_task_lanes {
    () => {
        /// The lane kernels of one instance, as a `batch::Task` runs them (a struct
        /// with `#[inline(always)]` methods, not a closure: see `batch::Lanes`).
        struct Kernels<'k, R, const GGX: bool, const VIS: bool, const HC: bool>(&'k LaneConstants, ::std::marker::PhantomData<R>);

        impl<R: $crate::real::Real, const GGX: bool, const VIS: bool, const HC: bool> $crate::batch::Lanes<$crate::simd::Rgbs> for Kernels<'_, R, GGX, VIS, HC> {
            #[inline(always)]
            fn lanes(&self, wi: &$crate::simd::Dirs, wo: &$crate::simd::Dirs, valid: &$crate::simd::Mask, _s: usize, _n: usize, out: &mut $crate::simd::Rgbs) {
                eval_lanes::<R, GGX, VIS, HC>(self.0, wi, wo, valid, out)
            }
        }

        impl<R: $crate::real::Real, const GGX: bool, const VIS: bool, const HC: bool> $crate::batch::Lanes<[f32; $crate::simd::LANES]> for Kernels<'_, R, GGX, VIS, HC> {
            #[inline(always)]
            fn lanes(&self, wi: &$crate::simd::Dirs, wo: &$crate::simd::Dirs, valid: &$crate::simd::Mask, _s: usize, _n: usize, out: &mut [f32; $crate::simd::LANES]) {
                pdf_lanes::<R, GGX, VIS, HC>(self.0, wi, wo, valid, out)
            }
        }

        impl<R: $crate::real::Real, const GGX: bool, const VIS: bool, const HC: bool> $crate::batch::Lanes<$crate::simd::SampleLanes> for Kernels<'_, R, GGX, VIS, HC> {
            #[inline(always)]
            fn lanes(&self, wo: &$crate::simd::Dirs, u: &$crate::simd::Dirs, valid: &$crate::simd::Mask, _s: usize, _n: usize, out: &mut $crate::simd::SampleLanes) {
                sample_lanes::<R, GGX, VIS, HC>(self.0, wo, u, valid, out)
            }
        }

        /// A batch task's runs through the lane kernels, in one dispatch arm (see `batch::Task`).
        #[inline(always)]
        fn eval_task_lanes<R: $crate::real::Real, const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, t: &$crate::batch::EvalTask<'_>) {
            t.run(&Kernels::<R, GGX, VIS, HC>(k, ::std::marker::PhantomData))
        }

        #[inline(always)]
        fn pdf_task_lanes<R: $crate::real::Real, const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, t: &$crate::batch::PdfTask<'_>) {
            t.run(&Kernels::<R, GGX, VIS, HC>(k, ::std::marker::PhantomData))
        }

        #[inline(always)]
        fn sample_task_lanes<R: $crate::real::Real, const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, t: &$crate::batch::SampleTask<'_>) {
            t.run(&Kernels::<R, GGX, VIS, HC>(k, ::std::marker::PhantomData))
        }
    };
}
pub(crate) use microfacet_task_lanes;
