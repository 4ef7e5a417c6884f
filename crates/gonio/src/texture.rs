//! Textures: a constant, or a function of the surface's (u, v) coordinates.
//! Any BSDF parameter declared `texture` accepts one, which makes every model
//! a spatially varying BRDF. The texture plugins (`checkerboard`, `bitmap`)
//! are declared in the catalogue, which builds them before the BSDF.

use crate::color::Rgb;
use crate::geometry::Vec2;
use std::fmt::Debug;
use std::sync::Arc;

/// A texture evaluated at (u, v).
pub trait Texture: Send + Sync + Debug {
    fn eval(&self, uv: Vec2) -> Rgb;
    /// The average over the unit square (for albedo hints and repr).
    fn mean(&self) -> Rgb;
}

#[derive(Clone, Debug)]
pub enum Tex {
    Const(Rgb),
    Map(Arc<dyn Texture>),
}

impl Tex {
    #[inline]
    pub fn eval(&self, uv: Vec2) -> Rgb {
        match self {
            Tex::Const(c) => *c,
            Tex::Map(t) => t.eval(uv),
        }
    }
    /// Scalar value: the first channel (float textures are grey).
    #[inline]
    pub fn eval_f(&self, uv: Vec2) -> f32 {
        self.eval(uv).x
    }
    pub fn mean(&self) -> Rgb {
        match self {
            Tex::Const(c) => *c,
            Tex::Map(t) => t.mean(),
        }
    }
    pub fn is_const(&self) -> bool {
        matches!(self, Tex::Const(_))
    }
}

/// A 3×3 affine transform of (u, v) (Mitsuba's `to_uv`).
#[derive(Clone, Copy, Debug)]
pub struct UvTransform(pub [[f32; 3]; 2]);

impl UvTransform {
    pub const IDENTITY: UvTransform = UvTransform([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let m = &self.0;
        Vec2::new(m[0][0] * uv.x + m[0][1] * uv.y + m[0][2], m[1][0] * uv.x + m[1][1] * uv.y + m[1][2])
    }
}

/// Mitsuba's `checkerboard`: `color0` where ⌊u⌋ + ⌊v⌋ … alternates, else `color1`.
#[derive(Debug)]
pub struct Checkerboard {
    pub color0: Rgb,
    pub color1: Rgb,
    pub to_uv: UvTransform,
}

impl Texture for Checkerboard {
    fn eval(&self, uv: Vec2) -> Rgb {
        let p = self.to_uv.apply(uv);
        let fx = p.x - p.x.floor();
        let fy = p.y - p.y.floor();
        if (fx > 0.5) == (fy > 0.5) {
            self.color0
        } else {
            self.color1
        }
    }
    fn mean(&self) -> Rgb {
        (self.color0 + self.color1) * 0.5
    }
}
