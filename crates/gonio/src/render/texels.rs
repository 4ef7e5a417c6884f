//! An RGB image held as compactly as it can be without changing a value:
//! IEEE half floats (6 bytes a texel) when every channel converts to half
//! and back bit for bit (an EXR stored as half, such as most environment
//! maps), 32-bit floats otherwise. Half the bytes keep more of an
//! environment map in cache: its lookups from escaping rays land anywhere.

use super::image::Image;
use crate::color::Rgb;

#[derive(Clone, Debug)]
enum Store {
    Half(Vec<[u16; 3]>),
    Full(Vec<Rgb>),
}

#[derive(Clone, Debug)]
pub struct Texels {
    pub width: usize,
    pub height: usize,
    store: Store,
}

/// A half float's value (normal, subnormal or zero; the caller stores only finite values).
#[inline(always)]
pub fn half_to_f32(h: u16) -> f32 {
    // The magnitude's bits moved into an f32's place are its value × 2⁻¹¹²; the product is exact.
    let mag = f32::from_bits(((h & 0x7fff) as u32) << 13) * f32::from_bits(0x7780_0000);
    f32::from_bits(mag.to_bits() | ((h & 0x8000) as u32) << 16)
}

/// The half float equal to `x`, if there is one.
pub fn f32_to_half_exact(x: f32) -> Option<u16> {
    if !x.is_finite() {
        return None;
    }
    let sign = ((x.to_bits() >> 16) & 0x8000) as u16;
    let a = x.abs();
    let mag = if a >= f32::from_bits(0x3880_0000) {
        // At least 2⁻¹⁴ (the smallest normal half): rebias the exponent, keep the top 10 mantissa bits.
        let b = a.to_bits();
        let e = (b >> 23) as i32 - 127 + 15;
        if e >= 31 {
            return None;
        }
        ((e as u32) << 10 | (b >> 13) & 0x3ff) as u16
    } else {
        // Subnormal half: a multiple of 2⁻²⁴ (the product is exact for every f32 below 2⁻¹⁴).
        let m = a * 16_777_216.0;
        if m != (m as u32) as f32 {
            return None;
        }
        m as u16
    };
    let h = sign | mag;
    (half_to_f32(h).to_bits() == x.to_bits()).then_some(h)
}

impl Texels {
    pub fn new(img: &Image) -> Texels {
        let half: Option<Vec<[u16; 3]>> =
            img.data.iter().map(|c| Some([f32_to_half_exact(c.x)?, f32_to_half_exact(c.y)?, f32_to_half_exact(c.z)?])).collect();
        let store = match half {
            Some(h) => Store::Half(h),
            None => Store::Full(img.data.clone()),
        };
        Texels { width: img.width, height: img.height, store }
    }

    /// Whether the texels are held as half floats.
    pub fn is_half(&self) -> bool {
        matches!(self.store, Store::Half(_))
    }

    #[inline(always)]
    pub fn get(&self, x: usize, y: usize) -> Rgb {
        let k = y * self.width + x;
        match &self.store {
            Store::Half(v) => {
                let t = v[k];
                Rgb::new(half_to_f32(t[0]), half_to_f32(t[1]), half_to_f32(t[2]))
            }
            Store::Full(v) => v[k],
        }
    }

    /// Start loading texel (x, y).
    #[inline(always)]
    pub fn prefetch(&self, x: usize, y: usize) {
        let k = y * self.width + x;
        match &self.store {
            Store::Half(v) => super::prefetch(&v[k]),
            Store::Full(v) => super::prefetch(&v[k]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_half_round_trips_and_other_floats_are_refused() {
        let mut n = 0;
        for h in 0..=u16::MAX {
            let e = (h >> 10) & 0x1f;
            if e == 0x1f {
                continue; // inf and NaN are never stored
            }
            let x = half_to_f32(h);
            // Independent value: (−1)^s · 2^(e−15) · (1 + m/1024), or 2^−14 · m/1024 for e = 0.
            let m = (h & 0x3ff) as f64;
            let v = if e == 0 { m / 1024.0 * 2f64.powi(-14) } else { (1.0 + m / 1024.0) * 2f64.powi(e as i32 - 15) };
            let v = if h & 0x8000 != 0 { -v } else { v };
            assert_eq!(x as f64, v, "half {h:#06x}");
            assert_eq!(f32_to_half_exact(x), Some(h), "half {h:#06x} = {x}");
            n += 1;
        }
        assert_eq!(n, 2 * 31 * 1024);
        for x in [0.1f32, 1.0 + f32::EPSILON, 65520.0, 1e-8, 3e-5 + 1e-9, f32::INFINITY, f32::NAN] {
            assert_eq!(f32_to_half_exact(x), None, "{x}");
        }
    }

    #[test]
    fn half_storage_only_when_lossless() {
        let mut img = Image::new(3, 2);
        for (k, c) in img.data.iter_mut().enumerate() {
            *c = Rgb::new(k as f32 * 0.25, 1.5, -(k as f32));
        }
        let t = Texels::new(&img);
        assert!(t.is_half());
        for y in 0..2 {
            for x in 0..3 {
                assert_eq!(t.get(x, y), img.get(x, y));
            }
        }
        img.data[4].y = 0.1;
        let t = Texels::new(&img);
        assert!(!t.is_half());
        assert_eq!(t.get(1, 1), img.get(1, 1));
    }
}
