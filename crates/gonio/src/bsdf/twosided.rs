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

use super::{Bsdf, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::Vec3;
use crate::params::{Dict, ParamDecl, Params, Value};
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
    build,
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let mut nested = super::registry::load_nested(p)?;
    if nested.is_empty() {
        nested.push(super::load(&Dict::new().with("type", Value::Str("diffuse".into())))?.bsdf);
    }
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
}
