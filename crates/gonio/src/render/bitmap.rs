//! Mitsuba's `bitmap` texture: an image file looked up at (u, v) after
//! `to_uv`, bilinear (or nearest) with repeat / mirror / clamp wrapping;
//! v = 0 is the top row, as in Mitsuba 3. 8-bit PNGs are sRGB-decoded to
//! linear unless `raw`. Listed in the catalogue, so every texturable BSDF
//! parameter accepts it.

use super::image::{read, Image};
use crate::color::Rgb;
use crate::error::Result;
use crate::geometry::Vec2;
use crate::params::{ParamDecl, Params};
use crate::texture::{Texture, UvTransform};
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

const TEXEL_LIMIT: f32 = (1u64 << 40) as f32;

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
        // Beyond 2^40 texels an f32 has no fraction left; the clamp keeps `+ 1` below i64's limit.
        let x = (uv.x * w as f32 - 0.5).clamp(-TEXEL_LIMIT, TEXEL_LIMIT);
        let y = (uv.y * h as f32 - 0.5).clamp(-TEXEL_LIMIT, TEXEL_LIMIT);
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

/// The parameters of texture type `bitmap` (Mitsuba 3's).
pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::file("filename", "image file: OpenEXR, Radiance .hdr or PNG"),
    ParamDecl::choice("filter_type", &["bilinear", "nearest"], "bilinear", "texel interpolation"),
    ParamDecl::choice("wrap_mode", &["repeat", "mirror", "clamp"], "repeat", "lookups outside [0, 1]²"),
    ParamDecl::boolean("raw", false, "keep an 8-bit PNG's values as stored (no sRGB decoding)"),
    ParamDecl::uv_transform("to_uv", "affine map of (u, v) before the lookup"),
];

/// Build a `bitmap` from its validated parameters (the catalogue's entry).
pub fn build(p: &Params) -> Result<Arc<dyn Texture>> {
    let nearest = p.string("filter_type")? == "nearest";
    let wrap = match p.string("wrap_mode")?.as_str() {
        "mirror" => Wrap::Mirror,
        "clamp" => Wrap::Clamp,
        _ => Wrap::Repeat,
    };
    let image = read(&p.path("filename")?, p.boolean("raw")?)?;
    let mean = image.data.iter().copied().sum::<Rgb>() / image.data.len() as f32;
    Ok(Arc::new(Bitmap { image, to_uv: p.uv_transform("to_uv"), nearest, wrap, mean }))
}
