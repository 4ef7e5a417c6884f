//! Textures: a constant, or a function of the surface's (u, v) coordinates.
//! Any BSDF parameter declared `texture` accepts one, which makes every model
//! a spatially varying BRDF.

use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::Vec2;
use crate::params::{Dict, ParamDecl, Value};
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

/// A texture builder for types beyond the built-in ones (the renderer
/// registers `bitmap`, which needs image readers).
pub type TextureBuilder = fn(&Dict) -> Result<Arc<dyn Texture>>;

static EXTRA_BUILDERS: std::sync::RwLock<Vec<(&'static str, TextureBuilder)>> = std::sync::RwLock::new(Vec::new());

pub fn register_texture(name: &'static str, build: TextureBuilder) {
    let mut b = EXTRA_BUILDERS.write().unwrap();
    if !b.iter().any(|(n, _)| *n == name) {
        b.push((name, build));
    }
}

fn color_of(model: &str, param: &str, d: &Dict, key: &str, default: f32) -> Result<Rgb> {
    match d.get(key) {
        None => Ok(Rgb::splat(default)),
        Some(v) => {
            let decl = ParamDecl::rgb("", 0.0, f64::NEG_INFINITY, f64::INFINITY, "");
            let decl = ParamDecl { name: "", ..decl };
            crate::params::parse_rgb(model, &decl, v)
                .map_err(|_| Error::value(model, param, format!("texture entry '{key}' must be a colour")))?
                .ok_or_else(|| Error::value(model, param, format!("texture entry '{key}' must be a colour")))
        }
    }
}

/// Parse a `to_uv` entry: a list of 6 or 9 numbers (row-major 2×3 or 3×3).
pub fn parse_uv_transform(model: &str, param: &str, v: Option<&Value>) -> Result<UvTransform> {
    let Some(v) = v else { return Ok(UvTransform::IDENTITY) };
    let nums: Vec<f32> = match v {
        Value::List(l) => l.iter().filter_map(|x| x.as_f64()).map(|x| x as f32).collect(),
        _ => vec![],
    };
    if nums.len() != 6 && nums.len() != 9 {
        return Err(Error::value(model, param, "'to_uv' must be 6 or 9 numbers (a row-major affine matrix)"));
    }
    Ok(UvTransform([[nums[0], nums[1], nums[2]], [nums[3], nums[4], nums[5]]]))
}

/// Build a texture from its dictionary (`{"type": "checkerboard", ...}`).
pub fn build(model: &str, decl: &ParamDecl, d: &Dict) -> Result<Tex> {
    let ty = d.type_name().unwrap_or("");
    match ty {
        "checkerboard" => {
            for (k, _) in &d.0 {
                if !matches!(k.as_str(), "type" | "id" | "color0" | "color1" | "to_uv") {
                    return Err(Error::value(model, decl.name, format!("checkerboard has no parameter '{k}' (it takes color0, color1, to_uv)")));
                }
            }
            Ok(Tex::Map(Arc::new(Checkerboard {
                color0: color_of(model, decl.name, d, "color0", 0.4)?,
                color1: color_of(model, decl.name, d, "color1", 0.2)?,
                to_uv: parse_uv_transform(model, decl.name, d.get("to_uv"))?,
            })))
        }
        _ => {
            let b = EXTRA_BUILDERS.read().unwrap();
            if let Some((_, f)) = b.iter().find(|(n, _)| *n == ty) {
                return Ok(Tex::Map(f(d).map_err(|e| Error::value(model, decl.name, e.to_string()))?));
            }
            let mut known: Vec<&str> = vec!["checkerboard"];
            known.extend(b.iter().map(|(n, _)| *n));
            Err(Error::value(model, decl.name, format!("unknown texture type '{ty}' (known: {})", known.join(", "))))
        }
    }
}
