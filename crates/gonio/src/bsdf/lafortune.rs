//! # `lafortune`: a sum of generalized cosine lobes (Lafortune et al. 1997)
//!
//!   f(wi, wo) = ρd/π + ρs · Σⱼ max(0, Cx,j wi.x wo.x + Cy,j wi.y wo.y + Cz,j wi.z wo.z)^nⱼ
//!
//! Each lobe generalizes the Phong lobe cosⁿα: with −Cx = −Cy = Cz it is a
//! Phong lobe about the mirror direction, Cx = Cy > 0 gives a retro-reflective
//! lobe, |Cz| > |Cx| moves the lobe toward the normal (off-specular peaks),
//! Cx ≠ Cy makes it anisotropic; the Cs carry the lobe's strength as in the
//! paper. Reciprocal by construction. Energy conservation depends on the
//! coefficients: the glossy albedo is at most Σⱼ Cmax,j^nⱼ·2π/(nⱼ+1)
//! (Cmax = max |C|, by Cauchy-Schwarz), so ρd + ρs·Σⱼ Cmax,j^nⱼ·2π/(nⱼ+1) ≤ 1
//! is a sufficient condition (checked by the tests over a sweep). One-sided.
//!
//! Up to three lobes: `cx`, `cy`, `cz`, `exponent` (lobe 1) and `cx2` …
//! `exponent2`, `cx3` … `exponent3`; a lobe whose Cs are all 0 (the default
//! for lobes 2 and 3) contributes nothing.
//!
//! Sampling: lobe j is (|C∘wo| · a·wi)^n with the axis a = C∘wo/|C∘wo|
//! (C∘wo = (Cx wo.x, Cy wo.y, Cz wo.z)), so it is drawn exactly as a cosⁿ
//! lobe about a; the first uniform picks lobe j with a probability
//! proportional to lum(ρs)·|C∘wo|^n·2π/(n+1) (its integral) and the diffuse
//! lobe with one proportional to lum(ρd). Directions below the horizon are
//! rejected.
//!
//! Parameters: `diffuse_reflectance` ρd (rgb or texture, 0.5),
//! `specular_reflectance` ρs (rgb or texture, 1: the paper's form; a colour
//! for all lobes), lobe 1 defaults Cx = Cy = −1, Cz = 1, n = 30 (a Phong lobe
//! of albedo 2π/32 ≈ 0.196 at normal incidence).
//!
//! Reference: E. P. F. Lafortune, S.-C. Foo, K. E. Torrance and
//! D. P. Greenberg, "Non-linear approximation of reflectance functions",
//! SIGGRAPH 1997.

use super::lobes::{cosine_power_about_pdf, sample_cosine_power_about};
use super::{weighted, Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::{luminance, Rgb};
use crate::error::Result;
use crate::geometry::{Vec2, Vec3};
use crate::params::{ParamDecl, Params};
use crate::sampling::{square_to_cosine_hemisphere, square_to_cosine_hemisphere_pdf};
use crate::texture::Tex;
use std::f32::consts::{FRAC_1_PI, TAU};
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("diffuse_reflectance", 0.5, 0.0, 1.0, "diffuse albedo ρd"),
    ParamDecl::rgb("specular_reflectance", 1.0, 0.0, 10.0, "colour ρs multiplying every lobe (1 = the paper's form)").ui(0.0, 1.0),
    ParamDecl::float("cx", -1.0, -100.0, 100.0, "lobe 1: Cx (tangent U); −Cx = Cz is a Phong lobe").ui(-1.5, 1.5),
    ParamDecl::float("cy", -1.0, -100.0, 100.0, "lobe 1: Cy (bitangent V)").ui(-1.5, 1.5),
    ParamDecl::float("cz", 1.0, -100.0, 100.0, "lobe 1: Cz (normal)").ui(-1.5, 1.5),
    ParamDecl::float("exponent", 30.0, 0.0, 100000.0, "lobe 1: exponent n").ui(1.0, 500.0),
    ParamDecl::float("cx2", 0.0, -100.0, 100.0, "lobe 2: Cx (0 with cy2 = cz2 = 0: no lobe)").ui(-1.5, 1.5),
    ParamDecl::float("cy2", 0.0, -100.0, 100.0, "lobe 2: Cy").ui(-1.5, 1.5),
    ParamDecl::float("cz2", 0.0, -100.0, 100.0, "lobe 2: Cz").ui(-1.5, 1.5),
    ParamDecl::float("exponent2", 10.0, 0.0, 100000.0, "lobe 2: exponent n").ui(1.0, 500.0),
    ParamDecl::float("cx3", 0.0, -100.0, 100.0, "lobe 3: Cx (0 with cy3 = cz3 = 0: no lobe)").ui(-1.5, 1.5),
    ParamDecl::float("cy3", 0.0, -100.0, 100.0, "lobe 3: Cy").ui(-1.5, 1.5),
    ParamDecl::float("cz3", 0.0, -100.0, 100.0, "lobe 3: Cz").ui(-1.5, 1.5),
    ParamDecl::float("exponent3", 10.0, 0.0, 100000.0, "lobe 3: exponent n").ui(1.0, 500.0),
];

pub static MODEL: Model = Model {
    name: "lafortune",
    summary: "sum of generalized cosine lobes (Cx, Cy, Cz, n) plus Lambert",
    paper: "Lafortune, Foo, Torrance & Greenberg 1997, SIGGRAPH",
    params: PARAMS,
    anisotropic: true,
    plausible: true,
    mitsuba: false,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let mut lobes = vec![];
    for sfx in ["", "2", "3"] {
        let c = Vec3::new(p.float(&format!("cx{sfx}"))?, p.float(&format!("cy{sfx}"))?, p.float(&format!("cz{sfx}"))?);
        let n = p.float(&format!("exponent{sfx}"))?;
        if c != Vec3::ZERO {
            // The lobe's peak is max|C|ⁿ: refuse what would overflow instead of returning ∞.
            let peak = (c.abs().max_element() as f64).powf(n as f64);
            if !(peak < 1e12) {
                let a = c.abs();
                let axis = if a.x >= a.y && a.x >= a.z { "cx" } else if a.y >= a.z { "cy" } else { "cz" };
                return Err(p.error(&format!("{axis}{sfx}"), format!("lobe peak max(|Cx|, |Cy|, |Cz|)^exponent{sfx} = {peak:.3e} overflows; use coefficients near 1 or a smaller exponent")));
            }
            lobes.push(CosineLobe { c, n });
        }
    }
    Ok(Arc::new(Lafortune {
        diffuse_reflectance: p.tex("diffuse_reflectance")?,
        specular_reflectance: p.tex("specular_reflectance")?,
        lobes,
    }))
}

/// One generalized cosine lobe max(0, C∘wo · wi)^n.
#[derive(Debug, Clone, Copy)]
pub struct CosineLobe {
    pub c: Vec3,
    pub n: f32,
}

impl CosineLobe {
    #[inline]
    fn eval(&self, wi: Vec3, wo: Vec3) -> f32 {
        let x = (self.c * wo).dot(wi);
        if x > 0.0 {
            x.powf(self.n)
        } else {
            0.0
        }
    }
    /// Integral of the lobe over the sphere of wi: |C∘wo|^n·2π/(n+1).
    fn weight(&self, wo: Vec3) -> f32 {
        (self.c * wo).length().powf(self.n) * TAU / (self.n + 1.0)
    }
}

#[derive(Debug, Clone)]
pub struct Lafortune {
    pub diffuse_reflectance: Tex,
    pub specular_reflectance: Tex,
    pub lobes: Vec<CosineLobe>,
}

impl Lafortune {
    fn f(&self, kd: Rgb, ks: Rgb, wi: Vec3, wo: Vec3) -> Rgb {
        let s: f32 = self.lobes.iter().map(|l| l.eval(wi, wo)).sum();
        kd * FRAC_1_PI + ks * s
    }
    /// Selection probabilities: diffuse first, then each lobe (at most 3).
    fn probabilities(&self, kd: Rgb, ks: Rgb, wo: Vec3) -> (f32, [f32; 3]) {
        let ls = luminance(ks).max(0.0);
        let mut w = [0.0f32; 3];
        for (i, l) in self.lobes.iter().enumerate() {
            w[i] = ls * l.weight(wo);
            if !w[i].is_finite() {
                w[i] = f32::MAX / 8.0;
            }
        }
        let d = luminance(kd).max(0.0);
        let total = d + w.iter().sum::<f32>();
        if total <= 0.0 {
            return (1.0, [0.0; 3]);
        }
        (d / total, w.map(|x| x / total))
    }
    fn pdf_with(&self, kd: Rgb, ks: Rgb, wi: Vec3, wo: Vec3) -> f32 {
        let (pd, pl) = self.probabilities(kd, ks, wo);
        let mut p = pd * square_to_cosine_hemisphere_pdf(wi);
        for (i, l) in self.lobes.iter().enumerate() {
            if pl[i] > 0.0 {
                p += pl[i] * cosine_power_about_pdf((l.c * wo).normalize(), l.n, wi);
            }
        }
        p
    }
}

impl Bsdf for Lafortune {
    fn flags(&self) -> Lobe {
        Lobe::DIFFUSE_REFLECTION | Lobe::GLOSSY_REFLECTION
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Rgb::ZERO;
        }
        self.f(self.diffuse_reflectance.eval(ctx.uv), self.specular_reflectance.eval(ctx.uv), wi, wo)
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        self.pdf_with(self.diffuse_reflectance.eval(ctx.uv), self.specular_reflectance.eval(ctx.uv), wi, wo)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        if wo.z <= 0.0 {
            return None;
        }
        let kd = self.diffuse_reflectance.eval(ctx.uv);
        let ks = self.specular_reflectance.eval(ctx.uv);
        let (pd, pl) = self.probabilities(kd, ks, wo);
        let u2 = Vec2::new(u.y, u.z);
        let mut acc = pd;
        let mut chosen = None;
        if u.x >= pd {
            for (i, l) in self.lobes.iter().enumerate() {
                acc += pl[i];
                if u.x < acc || i + 1 == self.lobes.len() {
                    chosen = Some(*l);
                    break;
                }
            }
        }
        let (wi, lobe) = match chosen {
            Some(l) if pl.iter().any(|&x| x > 0.0) => (sample_cosine_power_about((l.c * wo).normalize(), l.n, u2), Lobe::GLOSSY_REFLECTION),
            _ => (square_to_cosine_hemisphere(u2), Lobe::DIFFUSE_REFLECTION),
        };
        if wi.z <= 0.0 || !wi.is_finite() {
            return None;
        }
        weighted(wi, self.f(kd, ks, wi, wo), self.pdf_with(kd, ks, wi, wo), lobe, 1.0)
    }

    fn is_spatially_varying(&self) -> bool {
        !self.diffuse_reflectance.is_const() || !self.specular_reflectance.is_const()
    }
}

#[cfg(test)]
mod tests {
    use crate::test_support::*;
    use super::*;
    use crate::geometry::spherical_direction;

    fn laf(kd: f32, lobes: Vec<CosineLobe>) -> Lafortune {
        Lafortune { diffuse_reflectance: Tex::Const(Rgb::splat(kd)), specular_reflectance: Tex::Const(Rgb::ONE), lobes }
    }

    #[test]
    fn phong_lobe_special_case() {
        // −Cx = −Cy = Cz = c: the lobe is cⁿ cosⁿα, a Phong lobe of albedo cⁿ·2π/(n+2) at normal incidence.
        let b = laf(0.0, vec![CosineLobe { c: Vec3::new(-1.0, -1.0, 1.0), n: 20.0 }]);
        let a = albedo(&b, Vec3::Z, 32, 256).x;
        assert!((a - TAU / 22.0).abs() < 1e-3, "{a}");
    }

    #[test]
    fn three_lobes_reciprocal_consistent_bounded() {
        let b = laf(
            0.3,
            vec![
                CosineLobe { c: Vec3::new(-0.9, -0.7, 0.8), n: 12.0 },
                CosineLobe { c: Vec3::new(0.8, 0.8, 0.6), n: 6.0 },
                CosineLobe { c: Vec3::new(-0.2, -0.2, 0.5), n: 3.0 },
            ],
        );
        // The sufficient condition of the doc block holds: ρd + Σ Cmax^n 2π/(n+1) ≤ 1.
        let bound: f32 = 0.3 + b.lobes.iter().map(|l| l.c.abs().max_element().powf(l.n) * TAU / (l.n + 1.0)).sum::<f32>();
        assert!(bound <= 1.0, "{bound}");
        assert_reciprocal(&b, 1e-4);
        assert_sample_consistent(&b);
        assert_pdf_normalized(&b);
        for t in [0.0f32, 0.8, 1.4] {
            let a = albedo(&b, spherical_direction(t, 0.2), 32, 256).x;
            assert!(a <= bound + 1e-3, "{t}: {a} > {bound}");
        }
    }
}
