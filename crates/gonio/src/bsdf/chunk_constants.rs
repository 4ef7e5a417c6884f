//! What a model's chunk kernels share across a chunk (microfacet and Fresnel
//! constants, lobe weights), made once at load where nothing is textured.
//! Remade for every 64-pair chunk they cost scalar divisions and copies that
//! go through memcpy or stall on store forwarding (how much: BENCHMARKS.md,
//! "Notes from the code"), so kernels get them by reference.

use super::{Context, TransportMode};
use crate::geometry::Vec2;

/// The constants for radiance and importance transport, when they do not depend on (u, v).
#[derive(Debug, Clone)]
pub struct ChunkConstants<T>(Option<[T; 2]>);

impl<T> ChunkConstants<T> {
    /// `make` for both transport modes where `uniform` (no textured parameter), else nothing.
    pub fn new(uniform: bool, make: impl Fn(&Context) -> T) -> ChunkConstants<T> {
        let at = |mode| make(&Context { mode, uv: Vec2::ZERO });
        ChunkConstants(uniform.then(|| [at(TransportMode::Radiance), at(TransportMode::Importance)]))
    }

    /// Not made yet (while the model is being built).
    pub fn none() -> ChunkConstants<T> {
        ChunkConstants(None)
    }

    /// The constants for `ctx`: the ones made at load, or `make(ctx)` kept in `made`.
    #[inline(always)]
    pub fn get<'a>(&'a self, ctx: &Context, made: &'a mut Option<T>, make: impl FnOnce(&Context) -> T) -> &'a T {
        match &self.0 {
            Some(k) => &k[(ctx.mode != TransportMode::Radiance) as usize],
            None => made.insert(make(ctx)),
        }
    }
}
