//! The renderer: "evaluating the reflection equation renders images".
//!
//! Reads Mitsuba 3 scenes (XML or the `load_dict` structure) made of the
//! parts this module implements, and renders them with any gonio BSDF:
//! shapes ([`shape`], [`mesh`], [`obj`], [`ply`], [`serialized`]) in an
//! 8-wide [`bvh`] (triangles tested four at a time, [`tri4`]), a [`camera`], a [`film`] with reconstruction filters, the
//! [`emitter`]s (including an importance-sampled [`envmap`], its texels held
//! as half floats where that is lossless, [`texels`]), textures
//! ([`bitmap`], and gonio's checkerboard) and the [`integrator`]s `direct`
//! and `path` (`path` as a [`wavefront`] over each tile's paths, shaded many
//! at a time by the BSDFs' chunk kernels). Multi-threaded over 16×16 tiles with rayon; an image depends
//! only on the scene and the seed (not on the thread count).

pub mod bitmap;
pub mod bvh;
pub mod camera;
pub mod desc;
pub mod dict;
pub mod distribution;
pub mod emitter;
pub mod envmap;
pub mod film;
pub mod image;
pub mod integrator;
pub mod mesh;
pub mod obj;
pub mod ply;
pub mod progress;
pub mod ray;
pub mod scene;
pub mod serialized;
pub mod shape;
pub mod subsurface;
pub mod texels;
pub mod transform;
pub mod tri4;
pub mod wavefront;
pub mod xml;

use crate::error::{Error, Result};
use crate::geometry::Vec2;
use crate::sampling::Pcg32;
use film::Block;
use image::Image;
use rayon::prelude::*;
pub use scene::{Overrides, Scene};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

const TILE: usize = 16;

/// `x.floor()` without a library call (x86-64's baseline has no rounding
/// instruction, and the renderer floors texel and filter coordinates per sample).
#[inline(always)]
pub(crate) fn floor(x: f32) -> f32 {
    if x.abs() < 8_388_608.0 {
        let t = x as i32 as f32;
        if t > x { t - 1.0 } else { t }
    } else {
        x.floor()
    }
}

/// Ask for the cache line holding `r` ahead of its use (a hint: never faults).
#[inline(always)]
pub(crate) fn prefetch<T>(r: &T) {
    #[cfg(target_arch = "x86_64")]
    #[allow(unused_unsafe)]
    // SAFETY: a prefetch reads nothing architecturally and `r` is a valid reference.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(r as *const T as *const i8)
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = r;
}

/// `x.ceil()`, as [`floor`].
#[inline(always)]
pub(crate) fn ceil(x: f32) -> f32 {
    -floor(-x)
}

/// Options of one render call.
#[derive(Clone, Debug, Default)]
pub struct Options {
    pub overrides: Overrides,
    /// Show a progress bar (only on a terminal).
    pub progress: bool,
    /// Set by another thread to stop the render: it then returns
    /// [`Error::Cancelled`] within one pixel's samples per thread (`direct`)
    /// or one block of [`wavefront::BLOCK`] paths per thread (`path`).
    pub cancel: Option<Arc<AtomicBool>>,
}

/// Render a scene into a linear RGB image. Errors: the film's memory cannot
/// be had (named with its size), or `opts.cancel` was set ([`Error::Cancelled`]).
pub fn render(scene: &Scene, opts: &Options) -> Result<Image> {
    let (w, h) = (scene.film.width, scene.film.height);
    let margin = scene.film.filter.radius().ceil() as usize;
    let (tx, ty) = (w.div_ceil(TILE), h.div_ceil(TILE));
    // The output's memory first: a film too large fails here, not after the render.
    let mut full = Block::try_new(0, 0, w, h)?;
    let mut img = Image::try_new(w, h).map_err(|e| Error::Invalid(format!("the film: {e}")))?;
    let cancelled = || opts.cancel.as_ref().is_some_and(|c| c.load(Ordering::Relaxed));
    let progress = progress::Progress::start(tx * ty, opts.progress);
    let done = progress.done.clone();
    let tiles: Result<Vec<Block>> = (0..tx * ty)
        .into_par_iter()
        .map(|t| {
            let (x0, y0) = ((t % tx) * TILE, (t / tx) * TILE);
            let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
            let mut block = Block::try_new(x0 as i64 - margin as i64, y0 as i64 - margin as i64, x1 - x0 + 2 * margin, y1 - y0 + 2 * margin)?;
            match scene.integrator {
                scene::Integrator::Path { max_depth, rr_depth, hide_emitters } => {
                    wavefront::tile(scene, x0, y0, x1, y1, max_depth, rr_depth, hide_emitters, &mut block, &cancelled)?
                }
                scene::Integrator::Direct { emitter_samples, bsdf_samples, hide_emitters } => {
                    direct_tile(scene, x0, y0, x1, y1, emitter_samples, bsdf_samples, hide_emitters, &mut block, &cancelled)?
                }
            }
            done.fetch_add(1, Ordering::Relaxed);
            Ok(block)
        })
        .collect();
    progress.finish();
    for b in &tiles? {
        b.merge_into(&mut full);
    }
    for k in 0..w * h {
        img.data[k] = full.pixel(k);
    }
    Ok(img)
}

/// The `direct` integrator over pixels [x0, x1) × [y0, y1), one pixel's samples at a time.
#[allow(clippy::too_many_arguments)]
fn direct_tile(scene: &Scene, x0: usize, y0: usize, x1: usize, y1: usize, es: u32, bs: u32, hide: bool, block: &mut Block, cancelled: &dyn Fn() -> bool) -> Result<()> {
    let (w, h) = (scene.film.width, scene.film.height);
    for y in y0..y1 {
        for x in x0..x1 {
            if cancelled() {
                return Err(Error::Cancelled);
            }
            // One random stream per pixel: deterministic for a seed.
            let mut rng = Pcg32::new(scene.seed.wrapping_mul(0x9E3779B97F4A7C15) ^ (y * w + x) as u64, (y * w + x) as u64);
            for _ in 0..scene.spp {
                let (px, py) = (x as f32 + rng.next_f32(), y as f32 + rng.next_f32());
                let ray = scene.camera.ray(Vec2::new(px / w as f32, py / h as f32));
                let l = integrator::direct(scene, ray, &mut rng, es, bs, hide);
                block.put(&scene.film.filter, px, py, l, &scene.film);
            }
        }
    }
    Ok(())
}
