//! Colour: linear Rec.709 RGB in three f32 channels (docs/conventions.md).

pub type Rgb = glam::Vec3;

/// Rec.709 luminance of a linear RGB triple.
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.212671 * c.x + 0.715160 * c.y + 0.072169 * c.z
}
