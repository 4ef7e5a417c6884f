//! Integrators, as Mitsuba 3's: `direct` (emitter and BSDF samples at the
//! first hit, combined by multiple importance sampling with the power
//! heuristic, Veach & Guibas 1995) and `path` (unidirectional path tracing
//! with next-event estimation and MIS, Russian roulette from `rr_depth`
//! with q = min(max(throughput)·η², 0.95), `max_depth` = −1 unbounded (up to
//! [`MAX_PATH_DEPTH`], a hard bound); delta
//! lobes and refraction chains are followed by BSDF sampling; its loop over
//! a tile's paths is [`super::wavefront`], its vertex [`PathState::arrive`]
//! then [`scatter`] or the wavefront's chunked shading). Both carry
//! light through `subsurface` media (see [`super::subsurface`]): light that
//! enters at a point leaves at a probe-sampled exit point through Jensen's
//! exit lobe F_t(θ)/π. `direct` counts light that reaches the camera after
//! that one subsurface step (emitter samples at the exit point and exit-lobe
//! samples that hit an emitter, combined by MIS), as `path` with
//! `max_depth` = 2 does.

use super::emitter::{Emitter, Radiance};
use super::ray::{offset, Ray};
use super::scene::Scene;
use super::shape::Interaction;
use crate::bsdf::{Context, Lobe};
use crate::color::Rgb;
use crate::geometry::{Vec2, Vec3};
use crate::sampling::Pcg32;

#[inline]
fn mis(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    let w = a2 / (a2 + b2);
    if w.is_finite() { w } else { 0.0 }
}

/// Emitted radiance at a hit toward `wo` (area lights are one-sided).
fn emitted(scene: &Scene, it: &Interaction, wo: Vec3) -> Rgb {
    match scene.shapes[it.shape].emitter.map(|e| &scene.emitters[e]) {
        Some(Emitter::Area { radiance, .. }) if it.ng.dot(wo) > 0.0 => radiance.eval(it.uv),
        _ => Rgb::ZERO,
    }
}

/// Solid-angle density with which light sampling from `p` picks the hit `it` (area light only).
fn pdf_area(scene: &Scene, p: Vec3, it: &Interaction) -> f32 {
    let s = &scene.shapes[it.shape];
    s.pdf_direction(p, it.p, it.ng) / scene.emitters.len() as f32
}

/// Light sampling: an emitter chosen uniformly by `u1`, a direction toward it by `u2`.
/// Returns the light sample (its radiance deferred, see [`LightSample::value`])
/// and its pdf including the emitter choice; visibility is the caller's test.
pub(super) fn sample_light<'s>(scene: &'s Scene, it: &Interaction, u1: f32, u2: Vec2) -> Option<LightSample<'s>> {
    let n = scene.emitters.len();
    if n == 0 {
        return None;
    }
    let k = ((u1 * n as f32) as usize).min(n - 1);
    let emitter = &scene.emitters[k];
    let (ls, radiance) = emitter.sample_deferred(&scene.shapes, it.p, u2)?;
    if !(ls.pdf > 0.0) || matches!(radiance, Radiance::Known(v) if v == Rgb::ZERO) {
        return None;
    }
    Some(LightSample { wi: ls.wi, pdf: ls.pdf / n as f32, delta: ls.delta, dist: ls.dist, emitter, radiance })
}

/// A light sample as the integrators use it.
pub(super) struct LightSample<'s> {
    pub(super) wi: Vec3,
    /// Solid-angle density, the emitter's choice included.
    pdf: f32,
    delta: bool,
    dist: f32,
    emitter: &'s Emitter,
    radiance: Radiance,
}

impl LightSample<'_> {
    /// Start loading the radiance (an environment map's texels) while the shadow ray is traced.
    #[inline]
    fn prefetch(&self) {
        self.emitter.prefetch_radiance(self.radiance);
    }

    /// Radiance over pdf.
    #[inline]
    fn value(&self) -> Rgb {
        self.emitter.radiance(self.radiance) / self.pdf
    }

    /// Next-event estimation's light from this sample at `it`, its local
    /// direction `wi` evaluated to `f` with density `bpdf` by the BSDF:
    /// MIS-weighted, times `throughput`; zero if the BSDF or the scene blocks it.
    #[inline]
    pub(super) fn contribution(&self, scene: &Scene, it: &Interaction, wi: Vec3, f: Rgb, bpdf: f32, throughput: Rgb) -> Rgb {
        if f == Rgb::ZERO || wi.z == 0.0 {
            return Rgb::ZERO;
        }
        self.prefetch();
        if occluded(scene, it, self.wi, self.dist) {
            return Rgb::ZERO;
        }
        let w = if self.delta { 1.0 } else { mis(self.pdf, bpdf) };
        throughput * f * wi.z.abs() * self.value() * w
    }
}

/// Start loading what `sample_light(.., u1, u2)` will read (overlaps a table miss with the next intersection).
#[inline]
pub(super) fn prefetch_light(scene: &Scene, u1: f32, u2: Vec2) {
    let n = scene.emitters.len();
    if n > 0 {
        scene.emitters[((u1 * n as f32) as usize).min(n - 1)].prefetch_sample(u2);
    }
}

/// Whether the segment from `it` toward a light sample is blocked. Traced
/// only for samples the BSDF does not zero out (half of a sky's samples lie
/// below a diffuse surface).
fn occluded(scene: &Scene, it: &Interaction, wi: Vec3, dist: f32) -> bool {
    let o = offset(it.p, it.ng, wi);
    let tmax = if dist.is_finite() { (dist - (o - it.p).length()) * (1.0 - 1e-4) } else { f32::INFINITY };
    scene.occluded(&Ray { o, d: wi, tmax })
}

/// The first hit of a camera ray; with hidden emitters the ray passes through
/// area lights (as Mitsuba's `hide_emitters` does).
pub(super) fn first_hit(scene: &Scene, ray: &Ray, hide: bool) -> Option<Interaction> {
    let mut r = *ray;
    for _ in 0..64 {
        let it = scene.intersect(&r)?;
        if !(hide && scene.shapes[it.shape].emitter.is_some()) {
            return Some(it);
        }
        r = Ray { o: offset(it.p, it.ng, r.d), d: r.d, tmax: r.tmax - it.t };
    }
    None
}

fn env_radiance(scene: &Scene, d: Vec3) -> Rgb {
    scene.env.iter().map(|&e| scene.emitters[e].eval_env(d)).sum()
}

/// Radiance along a camera ray by the `direct` integrator: `es` emitter and
/// `bs` BSDF samples at the first hit, combined by the power heuristic.
pub fn direct(scene: &Scene, ray: Ray, rng: &mut Pcg32, es: u32, bs: u32, hide: bool) -> Rgb {
    let Some(it) = first_hit(scene, &ray, hide) else {
        return if hide { Rgb::ZERO } else { env_radiance(scene, ray.d) };
    };
    let wo_w = -ray.d;
    let mut result = if hide { Rgb::ZERO } else { emitted(scene, &it, wo_w) };
    let bsdf = &scene.shapes[it.shape].bsdf;
    let ctx = Context { uv: it.uv, ..Default::default() };
    let wo = it.frame.to_local(wo_w);
    if let Some((dipole, scale)) = bsdf.bssrdf() {
        return result + direct_subsurface(scene, &it, wo, dipole, scale, rng, es, bs);
    }
    let total = (es + bs) as f32;
    let (frac_lum, frac_bsdf) = (es as f32 / total, bs as f32 / total);
    let n_em = scene.emitters.len() as f32;
    let smooth = is_smooth(bsdf.flags());
    for _ in 0..es {
        let u_pick = (rng.next_f32(), rng.next_vec2());
        if !smooth {
            continue;
        }
        let Some(ls) = sample_light(scene, &it, u_pick.0, u_pick.1) else { continue };
        let wi = it.frame.to_local(ls.wi);
        let (f, bpdf) = bsdf.eval_pdf(&ctx, wi, wo);
        if f == Rgb::ZERO || wi.z == 0.0 {
            continue;
        }
        ls.prefetch();
        if occluded(scene, &it, ls.wi, ls.dist) {
            continue;
        }
        let w = if ls.delta { 1.0 } else { mis(ls.pdf * frac_lum, bpdf * frac_bsdf) };
        result += f * wi.z.abs() * ls.value() * (w / es as f32);
    }
    for _ in 0..bs {
        let Some(s) = bsdf.sample(&ctx, wo, rng.next_vec3()) else { continue };
        let d = it.frame.to_world(s.wi);
        let r = Ray::new(offset(it.p, it.ng, d), d);
        let delta = s.lobe.is_delta();
        match scene.intersect(&r) {
            Some(h) => {
                let le = emitted(scene, &h, -d);
                if le != Rgb::ZERO {
                    let epdf = if delta { 0.0 } else { pdf_area(scene, it.p, &h) };
                    result += s.weight * le * (mis(s.pdf * frac_bsdf, epdf * frac_lum) / bs as f32);
                }
            }
            None => {
                for &e in &scene.env {
                    let (le, pdf) = scene.emitters[e].eval_pdf_env(d);
                    let epdf = if delta { 0.0 } else { pdf / n_em };
                    result += s.weight * le * (mis(s.pdf * frac_bsdf, epdf * frac_lum) / bs as f32);
                }
            }
        }
    }
    result
}

/// Longest path `path` follows, whatever `max_depth` and `rr_depth` say: a
/// hard bound so that a render always ends (a camera inside a mirror sphere
/// with `max_depth` −1 and no Russian roulette would bounce for ever). Light
/// after 1024 bounces is below any image's noise except in such closed mirrors.
pub const MAX_PATH_DEPTH: i64 = 1024;

/// What a path carries from one vertex to the next.
#[derive(Clone, Copy, Debug)]
pub(super) struct PathState {
    pub(super) ray: Ray,
    pub(super) throughput: Rgb,
    /// Product of the relative IORs crossed (Russian roulette uses throughput·η²).
    pub(super) eta: f32,
    pub(super) depth: i64,
    /// The last direction's sampling density and kind, and where it started (for MIS).
    prev_pdf: f32,
    prev_delta: bool,
    prev_p: Vec3,
}

impl PathState {
    /// A path leaving the camera along `ray`.
    pub(super) fn new(ray: Ray) -> PathState {
        PathState { ray, throughput: Rgb::ONE, eta: 1.0, depth: 0, prev_pdf: 1.0, prev_delta: true, prev_p: ray.o }
    }

    /// The ray found `hit` (the first hit, emitters passed through if
    /// `hide`, at depth 0): the light it sees there goes to `result`. Returns
    /// the interaction where the path scatters next, or None where it ends
    /// (escaped, or at `max_depth`, bounded as [`depth_bound`]).
    pub(super) fn arrive(&self, scene: &Scene, hit: Option<Interaction>, hide: bool, max_depth: i64, result: &mut Rgb) -> Option<Interaction> {
        let visible = !(hide && self.depth == 0);
        let Some(it) = hit else {
            if visible {
                *result += self.env_seen(scene);
            }
            return None;
        };
        if visible {
            *result += self.emission_seen(scene, &it);
        }
        (self.depth + 1 < max_depth).then_some(it)
    }

    /// Light the ray finds in the environment, MIS-weighted against the emitter samples.
    fn env_seen(&self, scene: &Scene) -> Rgb {
        let n_em = scene.emitters.len() as f32;
        let mut l = Rgb::ZERO;
        for &e in &scene.env {
            let (le, pdf) = scene.emitters[e].eval_pdf_env(self.ray.d);
            let w = if self.prev_delta { 1.0 } else { mis(self.prev_pdf, pdf / n_em) };
            l += self.throughput * le * w;
        }
        l
    }

    /// Light emitted at the hit toward the ray's origin, MIS-weighted against the emitter samples.
    fn emission_seen(&self, scene: &Scene, it: &Interaction) -> Rgb {
        let le = emitted(scene, it, -self.ray.d);
        if le == Rgb::ZERO {
            return Rgb::ZERO;
        }
        let w = if self.prev_delta { 1.0 } else { mis(self.prev_pdf, pdf_area(scene, self.prev_p, it)) };
        self.throughput * le * w
    }

    /// Continue from `p` (surface normal `ng`) along `d`, sampled with density
    /// `pdf` (`delta`: from a delta lobe), then Russian roulette from `rr_depth`
    /// on with q = min(max(throughput)·η², 0.95). False: the path ends.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn advance(&mut self, p: Vec3, ng: Vec3, d: Vec3, pdf: f32, delta: bool, rr_depth: i64, rng: &mut Pcg32) -> bool {
        self.prev_pdf = pdf;
        self.prev_delta = delta;
        self.prev_p = p;
        self.ray = Ray::new(offset(p, ng, d), d);
        self.depth += 1;
        if self.depth >= rr_depth {
            let q = (self.throughput.max_element() * self.eta * self.eta).min(0.95);
            if !(rng.next_f32() < q) {
                return false;
            }
            self.throughput /= q;
        }
        self.throughput.max_element() > 0.0 && self.throughput.is_finite()
    }
}

/// Next-event estimation at `it`: one emitter sample (numbers `u1`, `u2`),
/// MIS-weighted against the BSDF's density, times `throughput`.
#[allow(clippy::too_many_arguments)]
fn next_event(scene: &Scene, it: &Interaction, bsdf: &dyn crate::bsdf::Bsdf, ctx: &Context, wo: Vec3, u1: f32, u2: Vec2, throughput: Rgb) -> Rgb {
    let Some(ls) = sample_light(scene, it, u1, u2) else { return Rgb::ZERO };
    let wi = it.frame.to_local(ls.wi);
    let (f, bpdf) = bsdf.eval_pdf(ctx, wi, wo);
    ls.contribution(scene, it, wi, f, bpdf, throughput)
}

/// Where a path goes on from a subsurface exit: point, normal, direction, density.
type Exit = (Vec3, Vec3, Vec3, f32);

/// Light entered a `subsurface` medium at `it`: it leaves at a probe-sampled
/// exit point through Jensen's exit lobe F_t(θ)/π. Returns the light sample
/// taken at the exit point and where the path goes on (None: it ends);
/// `st.throughput` takes the exit's weights.
fn subsurface_step(scene: &Scene, it: &Interaction, dipole: &crate::bssrdf::Dipole, scale: f32, rng: &mut Pcg32, st: &mut PathState) -> (Rgb, Option<Exit>) {
    let Some(ex) = super::subsurface::exit(scene, it, dipole, scale, rng) else { return (Rgb::ZERO, None) };
    st.throughput *= ex.weight;
    let xo = ex.it;
    let (u1, u2) = (rng.next_f32(), rng.next_vec2());
    let light = st.throughput * exit_light_sample(scene, &xo, dipole, u1, u2, true);
    let wl = crate::sampling::square_to_cosine_hemisphere(rng.next_vec2());
    if wl.z <= 0.0 {
        return (light, None);
    }
    st.throughput *= dipole.ft(wl.z);
    (light, Some((xo.p, xo.ng, xo.frame.to_world(wl), wl.z * std::f32::consts::FRAC_1_PI)))
}

/// `max_depth` as `path` follows it: −1 (unbounded) and larger values capped at [`MAX_PATH_DEPTH`].
pub(super) fn depth_bound(max_depth: i64) -> i64 {
    if max_depth < 0 { MAX_PATH_DEPTH } else { max_depth.min(MAX_PATH_DEPTH) }
}

/// Whether the BSDF has lobes that emitter sampling serves (Mitsuba samples emitters only at smooth lobes).
#[inline]
pub(super) fn is_smooth(flags: Lobe) -> bool {
    flags.intersects(Lobe(Lobe::DIFFUSE.0 | Lobe::GLOSSY.0))
}

/// The vertex `it` of a path: next-event estimation with the light numbers
/// `u1`, `u2`, a BSDF sample (or a subsurface step), then
/// [`PathState::advance`]. Light found goes to `result`; false: the path ends.
#[allow(clippy::too_many_arguments)]
pub(super) fn scatter(scene: &Scene, st: &mut PathState, it: &Interaction, u1: f32, u2: Vec2, rng: &mut Pcg32, rr_depth: i64, result: &mut Rgb) -> bool {
    let bsdf = &scene.shapes[it.shape].bsdf;
    let ctx = Context { uv: it.uv, ..Default::default() };
    let wo = it.frame.to_local(-st.ray.d);
    if is_smooth(bsdf.flags()) {
        *result += next_event(scene, it, bsdf.as_ref(), &ctx, wo, u1, u2, st.throughput);
    }
    let Some(s) = bsdf.sample(&ctx, wo, rng.next_vec3()) else { return false };
    st.throughput *= s.weight;
    st.eta *= s.eta;
    let (p, ng, d, pdf, delta) = match (s.lobe.has_transmission(), bsdf.bssrdf()) {
        (true, Some((dipole, scale))) => {
            let (light, exit) = subsurface_step(scene, it, dipole, scale, rng, st);
            *result += light;
            let Some((p, ng, d, pdf)) = exit else { return false };
            (p, ng, d, pdf, false)
        }
        _ => (it.p, it.ng, it.frame.to_world(s.wi), s.pdf, s.lobe.is_delta()),
    };
    st.advance(p, ng, d, pdf, delta, rr_depth, rng)
}

/// Emitter sampling at a subsurface exit point `xo`: light leaving through
/// the exit lobe F_t(θ)/π (cosine included, divided by the light pdf),
/// MIS-weighted against cosine sampling of that lobe if `mis_with_lobe`.
fn exit_light_sample(scene: &Scene, xo: &Interaction, dipole: &crate::bssrdf::Dipole, u1: f32, u2: Vec2, mis_with_lobe: bool) -> Rgb {
    let Some(ls) = sample_light(scene, xo, u1, u2) else { return Rgb::ZERO };
    let c = xo.frame.n.dot(ls.wi);
    if !(c > 0.0) {
        return Rgb::ZERO;
    }
    ls.prefetch();
    if occluded(scene, xo, ls.wi, ls.dist) {
        return Rgb::ZERO;
    }
    let f = dipole.ft(c) * std::f32::consts::FRAC_1_PI;
    let w = if ls.delta || !mis_with_lobe { 1.0 } else { mis(ls.pdf, c * std::f32::consts::FRAC_1_PI) };
    ls.value() * (f * c * w)
}

/// Cosine sampling of the exit lobe at `xo`: the emitted light the sampled
/// ray finds (an area light or the environment), times F_t, MIS-weighted
/// against emitter sampling if `mis_with_light`.
fn exit_lobe_sample(scene: &Scene, xo: &Interaction, dipole: &crate::bssrdf::Dipole, u: Vec2, mis_with_light: bool) -> Rgb {
    let wl = crate::sampling::square_to_cosine_hemisphere(u);
    if wl.z <= 0.0 {
        return Rgb::ZERO;
    }
    let weight = dipole.ft(wl.z);
    let pdf = wl.z * std::f32::consts::FRAC_1_PI;
    let d = xo.frame.to_world(wl);
    let ray = Ray::new(offset(xo.p, xo.ng, d), d);
    match scene.intersect(&ray) {
        Some(h) => {
            let le = emitted(scene, &h, -d);
            if le == Rgb::ZERO {
                return Rgb::ZERO;
            }
            let w = if mis_with_light { mis(pdf, pdf_area(scene, xo.p, &h)) } else { 1.0 };
            le * (weight * w)
        }
        None => {
            let n_em = scene.emitters.len() as f32;
            scene
                .env
                .iter()
                .map(|&e| {
                    let em = &scene.emitters[e];
                    let w = if mis_with_light { mis(pdf, em.pdf_env(d) / n_em) } else { 1.0 };
                    em.eval_env(d) * (weight * w)
                })
                .sum()
        }
    }
}

/// The `direct` integrator at a `subsurface` boundary: the specular
/// reflection R(θ) of what the mirror ray sees (emitters only), plus
/// max(es, bs, 1) subsurface estimates, each an entry with F_t(θ), a probe-
/// sampled exit, one emitter sample (if es > 0) and one exit-lobe sample
/// (if bs > 0) there, combined by the power heuristic.
#[allow(clippy::too_many_arguments)]
fn direct_subsurface(scene: &Scene, it: &Interaction, wo: Vec3, dipole: &crate::bssrdf::Dipole, scale: f32, rng: &mut Pcg32, es: u32, bs: u32) -> Rgb {
    if wo.z <= 0.0 {
        return Rgb::ZERO;
    }
    let ft = dipole.ft(wo.z);
    let mut result = Rgb::ZERO;
    // Specular reflection: a delta lobe, no MIS.
    let d = it.frame.to_world(Vec3::new(-wo.x, -wo.y, wo.z));
    let ray = Ray::new(offset(it.p, it.ng, d), d);
    let seen = match scene.intersect(&ray) {
        Some(h) => emitted(scene, &h, -d),
        None => env_radiance(scene, d),
    };
    result += seen * (1.0 - ft);
    let entries = es.max(bs).max(1);
    for _ in 0..entries {
        let Some(ex) = super::subsurface::exit(scene, it, dipole, scale, rng) else { continue };
        let xo = ex.it;
        let mut l = Rgb::ZERO;
        let (u1, u2, u3) = (rng.next_f32(), rng.next_vec2(), rng.next_vec2());
        if es > 0 {
            l += exit_light_sample(scene, &xo, dipole, u1, u2, bs > 0);
        }
        if bs > 0 {
            l += exit_lobe_sample(scene, &xo, dipole, u3, es > 0);
        }
        result += l * ex.weight * (ft / entries as f32);
    }
    result
}
