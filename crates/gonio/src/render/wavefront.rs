//! Wavefront (stream) path tracing of one tile: the `path` integrator's
//! estimator, shaded many paths at a time (Laine, Karras & Aila 2013,
//! "Megakernels Considered Harmful: Wavefront Path Tracing on GPUs"; pbrt-v4's
//! `wavefront/` integrator is the CPU/GPU form of the same loop).
//!
//! A tile's paths (pixels × samples, in blocks of [`BLOCK`]) advance one
//! bounce at a time. Each bounce traces every live ray (one at a time, the
//! BVH walk of [`super::bvh`]), takes the light it finds ([`PathState::arrive`]),
//! and queues the hit by shape. Each shape's queue is then shaded in chunks
//! of [`LANES`]: one light sample per lane, the BSDF's `eval_chunk` and
//! `pdf_chunk` at the light directions and its `sample_chunk` (the models'
//! lane kernels, several paths per vector instruction), then the shadow rays
//! and Russian roulette per lane. BSDFs whose parameters vary over the surface
//! (the chunk kernels take one (u, v) per chunk) and subsurface media shade
//! per path through [`integrator::scatter`], as `path` does.
//!
//! Each path draws its own random stream in `path`'s order (pixel jitter,
//! then per vertex the light numbers, the BSDF sample, Russian roulette), so
//! an image depends on the scene and the seed only; it is not bit-identical to
//! the per-pixel stream of the one-path-at-a-time loop, which shares one stream
//! between a pixel's samples.

use super::film::Block;
use super::integrator::{self, depth_bound, first_hit, is_smooth, prefetch_light, sample_light, LightSample, PathState};
use super::scene::Scene;
use super::shape::Interaction;
use crate::bsdf::{Bsdf, Context, Lobe};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::Vec2;
use crate::sampling::Pcg32;
use crate::simd::{Dirs, Mask, Rgbs, SampleLanes, LANES};

/// Paths in flight per thread: enough to fill a shape's chunks on most
/// bounces, few enough that their state stays in L2.
pub const BLOCK: usize = 1024;

/// A hit waiting for its shape's chunk: the path, where it hit, its light numbers.
#[derive(Clone, Copy)]
struct Staged {
    path: u32,
    it: Interaction,
    u1: f32,
    u2: Vec2,
}

/// The live paths of a block, structure of arrays.
struct Paths {
    state: Vec<PathState>,
    rng: Vec<Pcg32>,
    result: Vec<Rgb>,
    /// Film position of each path's sample.
    pos: Vec<Vec2>,
}

/// Render pixels [x0, x1) × [y0, y1) with the `path` integrator into `block`.
/// `cancelled` is asked between blocks of paths ([`Error::Cancelled`] once it says true).
#[allow(clippy::too_many_arguments)]
pub(super) fn tile(scene: &Scene, x0: usize, y0: usize, x1: usize, y1: usize, max_depth: i64, rr_depth: i64, hide: bool, block: &mut Block, cancelled: &dyn Fn() -> bool) -> Result<()> {
    let (w, h) = (scene.film.width, scene.film.height);
    let spp = scene.spp as usize;
    let max_depth = depth_bound(max_depth);
    let total = (x1 - x0) * (y1 - y0) * spp;
    let mut paths = Paths { state: Vec::with_capacity(BLOCK), rng: Vec::with_capacity(BLOCK), result: Vec::with_capacity(BLOCK), pos: Vec::with_capacity(BLOCK) };
    let mut queues: Vec<Vec<Staged>> = (0..scene.shapes.len()).map(|_| Vec::new()).collect();
    // Which shapes' BSDFs the chunk kernels serve (one (u, v) per chunk: uniform ones, and no subsurface step).
    let chunked: Vec<bool> = scene.shapes.iter().map(|s| !s.bsdf.is_spatially_varying() && s.bsdf.bssrdf().is_none()).collect();
    let (mut live, mut next) = (Vec::with_capacity(BLOCK), Vec::with_capacity(BLOCK));
    for start in (0..total).step_by(BLOCK) {
        if cancelled() {
            return Err(Error::Cancelled);
        }
        paths.state.clear();
        paths.rng.clear();
        paths.result.clear();
        paths.pos.clear();
        for k in start..(start + BLOCK).min(total) {
            let (pix, s) = (k / spp, k % spp);
            let (x, y) = (x0 + pix % (x1 - x0), y0 + pix / (x1 - x0));
            // One random stream per path: deterministic for a seed.
            let id = ((y * w + x) * spp + s) as u64;
            let mut rng = Pcg32::new(scene.seed.wrapping_mul(0x9E3779B97F4A7C15) ^ id, id);
            let (px, py) = (x as f32 + rng.next_f32(), y as f32 + rng.next_f32());
            let ray = scene.camera.ray(Vec2::new(px / w as f32, py / h as f32));
            paths.state.push(PathState::new(ray));
            paths.rng.push(rng);
            paths.result.push(Rgb::ZERO);
            paths.pos.push(Vec2::new(px, py));
        }
        live.clear();
        live.extend(0..paths.state.len() as u32);
        while !live.is_empty() {
            next.clear();
            for &i in &live {
                let k = i as usize;
                let st = &paths.state[k];
                let rng = &mut paths.rng[k];
                let (u1, u2) = (rng.next_f32(), rng.next_vec2());
                prefetch_light(scene, u1, u2);
                let hit = if st.depth == 0 { first_hit(scene, &st.ray, hide) } else { scene.intersect(&st.ray) };
                let Some(it) = st.arrive(scene, hit, hide, max_depth, &mut paths.result[k]) else { continue };
                if chunked[it.shape] {
                    queues[it.shape].push(Staged { path: i, it, u1, u2 });
                } else if integrator::scatter(scene, &mut paths.state[k], &it, u1, u2, rng, rr_depth, &mut paths.result[k]) {
                    next.push(i);
                }
            }
            for q in queues.iter_mut() {
                for chunk in q.chunks(LANES) {
                    shade(scene, chunk, &mut paths, rr_depth, &mut next);
                }
                q.clear();
            }
            std::mem::swap(&mut live, &mut next);
        }
        for k in 0..paths.state.len() {
            block.put(&scene.film.filter, paths.pos[k].x, paths.pos[k].y, paths.result[k], &scene.film);
        }
    }
    Ok(())
}

/// Shade up to [`LANES`] hits on one shape (one uniform BSDF): next-event
/// estimation and the BSDF sample through the chunk kernels, then each path's
/// shadow ray and [`PathState::advance`]. Paths that go on are pushed to `next`.
fn shade(scene: &Scene, chunk: &[Staged], paths: &mut Paths, rr_depth: i64, next: &mut Vec<u32>) {
    let n = chunk.len();
    let bsdf: &dyn Bsdf = scene.shapes[chunk[0].it.shape].bsdf.as_ref();
    let ctx = Context::default();
    let smooth = is_smooth(bsdf.flags());
    let (mut wo, mut wi, mut u) = (Dirs::default(), Dirs::default(), Dirs::default());
    let (mut valid, mut lit): (Mask, Mask) = ([0.0; LANES], [0.0; LANES]);
    let mut lights: [Option<LightSample>; LANES] = std::array::from_fn(|_| None);
    if smooth {
        // The emitters' tables for the whole chunk first (the prefetch before each path's
        // intersection is a block of traces away by now).
        for s in chunk {
            prefetch_light(scene, s.u1, s.u2);
        }
    }
    for (j, s) in chunk.iter().enumerate() {
        let k = s.path as usize;
        wo.set(j, s.it.frame.to_local(-paths.state[k].ray.d));
        valid[j] = 1.0;
        if smooth {
            if let Some(ls) = sample_light(scene, &s.it, s.u1, s.u2) {
                wi.set(j, s.it.frame.to_local(ls.wi));
                lit[j] = 1.0;
                lights[j] = Some(ls);
            }
        }
        u.set(j, paths.rng[k].next_vec3());
    }
    let (mut f, mut pdf) = (Rgbs::default(), [0.0; LANES]);
    if lit[..n].contains(&1.0) {
        bsdf.eval_chunk(&ctx, &wi, &wo, &lit, n, &mut f);
        bsdf.pdf_chunk(&ctx, &wi, &wo, &lit, n, &mut pdf);
    }
    let mut smp = SampleLanes::default();
    bsdf.sample_chunk(&ctx, &wo, &u, &valid, n, &mut smp);
    for (j, s) in chunk.iter().enumerate() {
        let k = s.path as usize;
        let st = &mut paths.state[k];
        if let Some(ls) = &lights[j] {
            paths.result[k] += ls.contribution(scene, &s.it, wi.get(j), f.get(j), pdf[j], st.throughput);
        }
        let lobe = Lobe(smp.lobe[j]);
        if lobe == Lobe::NONE {
            continue;
        }
        st.throughput *= smp.weight.get(j);
        st.eta *= smp.eta[j];
        let d = s.it.frame.to_world(smp.wi.get(j));
        if st.advance(s.it.p, s.it.ng, d, smp.pdf[j], lobe.is_delta(), rr_depth, &mut paths.rng[k]) {
            next.push(s.path);
        }
    }
}
