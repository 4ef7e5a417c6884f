//! # `twosided`: a one-sided BRDF made two-sided
//!
//! Most reflectance models are defined for directions above the surface
//! only (the back of a mesh looks black). `twosided` mirrors a nested BRDF to
//! the back: with one nested BSDF both sides use it (a query from below is
//! flipped to the top, `wi.z → wi.z·sign(wo.z)`); with two, the first is
//! the front (wo.z > 0) and the second the back (both directions' z
//! flipped). The side is decided by `wo`, the direction toward the viewer
//! (Mitsuba's si.wi).
//!
//! Parameters (Mitsuba 3's `twosided`): one or two nested BSDF dictionaries
//! (any key names, in order; gonio defaults to one `diffuse` when none is
//! given), `allow_transmission` (false: nested BSDFs with transmission are
//! refused, as in Mitsuba).
//!
//! Reference: Mitsuba 3 `twosided.cpp`.

use super::{Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::Vec3;
use crate::params::{ParamDecl, Params};
use crate::simd::{Dirs, Mask, Rgbs, SampleLanes, LANES};
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] =
    &[ParamDecl::boolean("allow_transmission", false, "allow nested BSDFs with a transmission lobe (Mitsuba refuses them by default)")];

pub static MODEL: Model = Model {
    name: "twosided",
    summary: "two-sided wrapper: one nested BRDF on both sides, or a front and a back BRDF",
    paper: "Mitsuba 3 twosided",
    params: PARAMS,
    anisotropic: true,
    plausible: true,
    mitsuba: true,
    nested: 2,
    build: Build::Nested { build, defaults: &["diffuse"] },
};

fn build(p: &Params, nested: Vec<Arc<dyn Bsdf>>) -> Result<Arc<dyn Bsdf>> {
    if nested.len() > 2 {
        return Err(Error::Invalid(format!("twosided: takes one or two nested BSDFs, got {}", nested.len())));
    }
    if !p.boolean("allow_transmission")? && nested.iter().any(|b| b.flags().has_transmission()) {
        return Err(p.error("allow_transmission", "a nested BSDF has a transmission lobe; only BRDFs can be nested (or set allow_transmission)"));
    }
    let front = nested[0].clone();
    let back = nested.get(1).cloned();
    Ok(Arc::new(TwoSided { front, back }))
}

#[derive(Debug, Clone)]
pub struct TwoSided {
    pub front: Arc<dyn Bsdf>,
    /// The back side's BSDF; `None`: the front one mirrored.
    pub back: Option<Arc<dyn Bsdf>>,
}

#[inline]
fn flip(w: Vec3) -> Vec3 {
    Vec3::new(w.x, w.y, -w.z)
}

impl TwoSided {
    /// The BSDF for this `wo` and the directions in its frame (or None at wo.z = 0
    /// with two BSDFs, as Mitsuba).
    fn side(&self, wi: Vec3, wo: Vec3) -> Option<(&Arc<dyn Bsdf>, Vec3, Vec3, bool)> {
        match &self.back {
            None => {
                let flipped = wo.z.is_sign_negative();
                if flipped {
                    Some((&self.front, flip(wi), flip(wo), true))
                } else {
                    Some((&self.front, wi, wo, false))
                }
            }
            Some(back) => {
                if wo.z > 0.0 {
                    Some((&self.front, wi, wo, false))
                } else if wo.z < 0.0 {
                    Some((back, flip(wi), flip(wo), true))
                } else {
                    None
                }
            }
        }
    }
}

impl Bsdf for TwoSided {
    fn flags(&self) -> Lobe {
        self.front.flags() | self.back.as_ref().map_or(Lobe::NONE, |b| b.flags())
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        self.side(wi, wo).map_or(Rgb::ZERO, |(b, wi, wo, _)| b.eval(ctx, wi, wo))
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        self.side(wi, wo).map_or(0.0, |(b, wi, wo, _)| b.pdf(ctx, wi, wo))
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        self.side(wi, wo).map_or((Rgb::ZERO, 0.0), |(b, wi, wo, _)| b.eval_pdf(ctx, wi, wo))
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        let (b, _, wo2, flipped) = self.side(Vec3::Z, wo)?;
        let s = b.sample(ctx, wo2, u)?;
        Some(if flipped { Sample { wi: flip(s.wi), ..s } } else { s })
    }

    fn is_spatially_varying(&self) -> bool {
        self.front.is_spatially_varying() || self.back.as_ref().is_some_and(|b| b.is_spatially_varying())
    }

    // Chunks: the lanes of each side go to their BSDF in one chunk call, in its frame.
    fn eval_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, n: usize, out: &mut Rgbs) {
        let mut s = Sides::default();
        crate::simd_dispatch!(split_sides(self.back.is_some(), wi, wo, valid, &mut s));
        self.front.eval_chunk(ctx, &s.wi, &s.wo, &s.valid_front, n, out);
        if let Some(back) = &self.back {
            let mut f = Rgbs::default();
            back.eval_chunk(ctx, &s.wi, &s.wo, &s.valid_back, n, &mut f);
            crate::simd_dispatch!(merge_rgb(&s.valid_back, &f, out));
        }
    }

    fn pdf_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, n: usize, out: &mut [f32; LANES]) {
        let mut s = Sides::default();
        crate::simd_dispatch!(split_sides(self.back.is_some(), wi, wo, valid, &mut s));
        self.front.pdf_chunk(ctx, &s.wi, &s.wo, &s.valid_front, n, out);
        if let Some(back) = &self.back {
            let mut p = [0.0; LANES];
            back.pdf_chunk(ctx, &s.wi, &s.wo, &s.valid_back, n, &mut p);
            crate::simd_dispatch!(merge_f32(&s.valid_back, &p, out));
        }
    }

    fn sample_chunk(&self, ctx: &Context, wo: &Dirs, u: &Dirs, valid: &Mask, n: usize, out: &mut SampleLanes) {
        let mut s = Sides::default();
        crate::simd_dispatch!(split_sides(self.back.is_some(), wo, wo, valid, &mut s));
        self.front.sample_chunk(ctx, &s.wo, u, &s.valid_front, n, out);
        if let Some(back) = &self.back {
            let mut b = SampleLanes::default();
            back.sample_chunk(ctx, &s.wo, u, &s.valid_back, n, &mut b);
            crate::simd_dispatch!(merge_samples(&s.valid_back, &b, out));
        }
        crate::simd_dispatch!(unflip_samples(&s.flipped, out));
    }
}

/// A chunk's directions in the frame of their side, and which lanes belong to which side.
struct Sides {
    wi: Dirs,
    wo: Dirs,
    valid_front: Mask,
    valid_back: Mask,
    flipped: Mask,
}

impl Default for Sides {
    fn default() -> Sides {
        Sides { wi: Dirs::default(), wo: Dirs::default(), valid_front: [0.0; LANES], valid_back: [0.0; LANES], flipped: [0.0; LANES] }
    }
}

/// `side` per lane: one BSDF mirrors lanes with wo.z ≤ −0; two BSDFs send
/// wo.z > 0 to the front, wo.z < 0 (mirrored) to the back, and drop wo.z = 0.
#[inline(always)]
fn split_sides(two: bool, wi: &Dirs, wo: &Dirs, valid: &Mask, s: &mut Sides) {
    for i in 0..LANES {
        let z = wo.z[i];
        let flip = if two { z < 0.0 } else { z.is_sign_negative() };
        let front = if two { z > 0.0 } else { !flip };
        s.wi.x[i] = wi.x[i];
        s.wi.y[i] = wi.y[i];
        s.wi.z[i] = if flip { -wi.z[i] } else { wi.z[i] };
        s.wo.x[i] = wo.x[i];
        s.wo.y[i] = wo.y[i];
        s.wo.z[i] = if flip { -z } else { z };
        let v = valid[i] != 0.0;
        s.valid_front[i] = if v && (front || (flip && !two)) { 1.0 } else { 0.0 };
        s.valid_back[i] = if v && flip && two { 1.0 } else { 0.0 };
        s.flipped[i] = if flip { 1.0 } else { 0.0 };
    }
}

#[inline(always)]
fn merge_rgb(take: &Mask, src: &Rgbs, out: &mut Rgbs) {
    for i in 0..LANES {
        let t = take[i] != 0.0;
        out.x[i] = if t { src.x[i] } else { out.x[i] };
        out.y[i] = if t { src.y[i] } else { out.y[i] };
        out.z[i] = if t { src.z[i] } else { out.z[i] };
    }
}

#[inline(always)]
fn merge_f32(take: &Mask, src: &[f32; LANES], out: &mut [f32; LANES]) {
    for i in 0..LANES {
        out[i] = if take[i] != 0.0 { src[i] } else { out[i] };
    }
}

#[inline(always)]
fn merge_samples(take: &Mask, src: &SampleLanes, out: &mut SampleLanes) {
    merge_rgb(take, &src.wi, &mut out.wi);
    merge_rgb(take, &src.weight, &mut out.weight);
    merge_f32(take, &src.pdf, &mut out.pdf);
    merge_f32(take, &src.eta, &mut out.eta);
    for i in 0..LANES {
        out.lobe[i] = if take[i] != 0.0 { src.lobe[i] } else { out.lobe[i] };
    }
}

#[inline(always)]
fn unflip_samples(flipped: &Mask, out: &mut SampleLanes) {
    for i in 0..LANES {
        out.wi.z[i] = if flipped[i] != 0.0 { -out.wi.z[i] } else { out.wi.z[i] };
    }
}
