//! gonio: a physically based reflectance toolkit.
//!
//! BSDF models with evaluation, importance sampling and densities in one
//! local-frame convention (see [`bsdf`]), Fresnel's equations, warps, and
//! named materials. Pure Rust, usable from any renderer; the Python package
//! `gonio` is a thin layer over it.

pub mod batch;
pub mod bsdf;
pub mod bssrdf;
pub mod catalogue;
pub mod color;
pub mod error;
pub mod files;
pub mod fit;
pub mod fresnel;
pub mod fuzzing;
pub mod geometry;
pub mod materials;
pub mod measured;
pub mod microfacet;
pub mod microsurface;
pub mod params;
pub mod real;
pub mod render;
pub mod sampling;
pub mod simd;
pub mod special;
pub mod texture;
#[cfg(test)]
mod test_support;

pub use bsdf::{Bsdf, Context, Lobe, Model, Sample, TransportMode};
pub use catalogue::{load, models, Loaded};
pub use color::Rgb;
pub use error::{Error, Result};
pub use geometry::{Frame, Vec2, Vec3};
pub use params::{Dict, ParamDecl, Params, Value};
