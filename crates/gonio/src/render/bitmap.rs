//! Mitsuba's `bitmap` texture: an image file looked up at (u, v) after
//! `to_uv`, bilinear (or nearest) with repeat / mirror / clamp wrapping;
//! v = 0 is the top row, as in Mitsuba 3. 8-bit PNGs are sRGB-decoded to
//! linear unless `raw`. Registered with the texture module so every
//! texturable BSDF parameter accepts it.

use super::image::{read, Image};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::Vec2;
use crate::params::{Dict, Value};
use crate::texture::{parse_uv_transform, Texture, UvTransform};
use std::sync::Arc;

#[derive(Debug)]
pub struct Bitmap {
    pub image: Image,
    pub to_uv: UvTransform,
    pub nearest: bool,
    pub wrap: Wrap,
    mean: Rgb,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Wrap {
    Repeat,
    Mirror,
    Clamp,
}

fn wrap(i: i64, n: usize, mode: Wrap) -> usize {
    let n = n as i64;
    (match mode {
        Wrap::Clamp => i.clamp(0, n - 1),
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::Mirror => {
            let m = i.rem_euclid(2 * n);
            if m < n { m } else { 2 * n - 1 - m }
        }
    }) as usize
}

impl Texture for Bitmap {
    fn eval(&self, uv: Vec2) -> Rgb {
        let uv = self.to_uv.apply(uv);
        let (w, h) = (self.image.width, self.image.height);
        let x = uv.x * w as f32 - 0.5;
        let y = uv.y * h as f32 - 0.5;
        if self.nearest {
            let xi = wrap((x + 0.5).floor() as i64, w, self.wrap);
            let yi = wrap((y + 0.5).floor() as i64, h, self.wrap);
            return self.image.get(xi, yi);
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let g = |dx: i64, dy: i64| self.image.get(wrap(x0 + dx, w, self.wrap), wrap(y0 + dy, h, self.wrap));
        (g(0, 0) * (1.0 - fx) + g(1, 0) * fx) * (1.0 - fy) + (g(0, 1) * (1.0 - fx) + g(1, 1) * fx) * fy
    }
    fn mean(&self) -> Rgb {
        self.mean
    }
}

/// The builder registered as texture type `bitmap`.
pub fn build(d: &Dict) -> Result<Arc<dyn Texture>> {
    for (k, _) in &d.0 {
        if !matches!(k.as_str(), "type" | "id" | "filename" | "filter_type" | "wrap_mode" | "raw" | "to_uv") {
            return Err(Error::Invalid(format!("bitmap has no parameter '{k}' (it takes filename, filter_type, wrap_mode, raw, to_uv)")));
        }
    }
    let Some(Value::Str(file)) = d.get("filename") else { return Err(Error::Invalid("bitmap needs a 'filename'".into())) };
    let raw = matches!(d.get("raw"), Some(Value::Bool(true)));
    let nearest = match d.get("filter_type") {
        None => false,
        Some(Value::Str(s)) if s == "bilinear" => false,
        Some(Value::Str(s)) if s == "nearest" => true,
        Some(v) => return Err(Error::Invalid(format!("bitmap: filter_type must be 'bilinear' or 'nearest', got {}", v.describe()))),
    };
    let wrap = match d.get("wrap_mode") {
        None => Wrap::Repeat,
        Some(Value::Str(s)) if s == "repeat" => Wrap::Repeat,
        Some(Value::Str(s)) if s == "mirror" => Wrap::Mirror,
        Some(Value::Str(s)) if s == "clamp" => Wrap::Clamp,
        Some(v) => return Err(Error::Invalid(format!("bitmap: wrap_mode must be repeat, mirror or clamp, got {}", v.describe()))),
    };
    let image = read(std::path::Path::new(file), raw)?;
    let mean = image.data.iter().copied().sum::<Rgb>() / image.data.len() as f32;
    Ok(Arc::new(Bitmap { image, to_uv: parse_uv_transform("bitmap", "to_uv", d.get("to_uv"))?, nearest, wrap, mean }))
}

/// Make `bitmap` available to every BSDF's texturable parameters.
pub fn register() {
    crate::texture::register_texture("bitmap", build);
}
