//! Batch entry points over slices: the form the Python layer, the analysis
//! code and benchmarks call. Inputs are sanitized (non-finite or zero-length
//! directions give 0, never NaN; others are normalized) and work is split
//! across threads with rayon above a size threshold.

use crate::bsdf::{Bsdf, Context, Lobe};
use crate::simd::{Dirs, Mask, Rgbs, LANES};
use crate::geometry::{is_finite3, Vec3};
use rayon::prelude::*;

/// Below this many items a batch runs on the calling thread.
pub const PARALLEL_THRESHOLD: usize = 8192;
const CHUNK: usize = 4096;

/// A direction as given, normalized; `None` if it is not a usable direction.
#[inline]
pub fn sanitize(v: [f32; 3]) -> Option<Vec3> {
    let v = Vec3::from_array(v);
    if !is_finite3(v) {
        return None;
    }
    let l2 = v.length_squared();
    if !(l2 > 1e-20) || !l2.is_finite() {
        return None;
    }
    Some(if (l2 - 1.0).abs() < 1e-6 { v } else { v / l2.sqrt() })
}

fn for_chunks<O: Send>(n: usize, out: &mut [O], f: impl Fn(usize, &mut [O]) + Sync + Send) {
    if n < PARALLEL_THRESHOLD {
        f(0, out);
    } else {
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(ci, chunk)| f(ci * CHUNK, chunk));
    }
}

/// Load up to LANES directions into SoA form, normalizing them; `valid` marks usable lanes.
#[inline(always)]
fn load_dirs(src: &[[f32; 3]], d: &mut Dirs, valid: &mut Mask) {
    let n = src.len();
    for i in 0..n {
        d.x[i] = src[i][0];
        d.y[i] = src[i][1];
        d.z[i] = src[i][2];
    }
    for i in 0..LANES {
        let (x, y, z) = (d.x[i], d.y[i], d.z[i]);
        let l2 = x * x + y * y + z * z;
        let ok = l2 > 1e-20 && l2 < f32::INFINITY && i < n;
        let inv = if (l2 - 1.0).abs() < 1e-6 { 1.0 } else { 1.0 / l2.sqrt() };
        let s = if ok { inv } else { 0.0 };
        d.x[i] = x * s;
        d.y[i] = y * s;
        d.z[i] = z * s;
        valid[i] = if ok { valid[i] } else { 0.0 };
    }
}

/// Drive a per-pair batch in SoA chunks: load and sanitize both directions,
/// then let `kernel(wi, wo, valid, n, out)` fill one chunk of outputs.
fn pair_chunks<O: Send>(wi: &[[f32; 3]], wo: &[[f32; 3]], out: &mut [O], kernel: impl Fn(&Dirs, &Dirs, &Mask, usize, &mut [O]) + Sync + Send) {
    assert!(wi.len() == wo.len() && out.len() == wi.len());
    for_chunks(wi.len(), out, |start, chunk| {
        let (mut a, mut c) = (Dirs::default(), Dirs::default());
        let mut valid: Mask = [1.0; LANES];
        for (k, o) in chunk.chunks_mut(LANES).enumerate() {
            let s = start + k * LANES;
            let n = o.len();
            valid.fill(1.0);
            load_dirs(&wi[s..s + n], &mut a, &mut valid);
            load_dirs(&wo[s..s + n], &mut c, &mut valid);
            kernel(&a, &c, &valid, n, o);
        }
    });
}

/// f(wi, wo) for each pair.
pub fn eval(b: &dyn Bsdf, ctx: &Context, wi: &[[f32; 3]], wo: &[[f32; 3]], out: &mut [[f32; 3]]) {
    pair_chunks(wi, wo, out, |a, c, valid, n, o| {
        let mut f = Rgbs::default();
        b.eval_chunk(ctx, a, c, valid, n, &mut f);
        for i in 0..n {
            let v = [f.x[i], f.y[i], f.z[i]];
            let ok = valid[i] != 0.0 && v.iter().all(|x| x.is_finite());
            o[i] = if ok { v } else { [0.0; 3] };
        }
    });
}

/// pdf(wi, wo) for each pair.
pub fn pdf(b: &dyn Bsdf, ctx: &Context, wi: &[[f32; 3]], wo: &[[f32; 3]], out: &mut [f32]) {
    pair_chunks(wi, wo, out, |a, c, valid, n, o| {
        let mut p = [0.0f32; LANES];
        b.pdf_chunk(ctx, a, c, valid, n, &mut p);
        for i in 0..n {
            o[i] = if valid[i] != 0.0 && p[i].is_finite() && p[i] > 0.0 { p[i] } else { 0.0 };
        }
    });
}

/// Outputs of a batch `sample`, one entry per input (structure of arrays).
pub struct SampleOut<'a> {
    pub wi: &'a mut [[f32; 3]],
    pub weight: &'a mut [[f32; 3]],
    pub pdf: &'a mut [f32],
    pub lobe: &'a mut [u32],
    pub eta: &'a mut [f32],
}

fn sample_range(b: &dyn Bsdf, ctx: &Context, wo: &[[f32; 3]], u: &[[f32; 3]], o: SampleOut<'_>) {
    let one = Vec3::splat(1.0 - f32::EPSILON / 2.0);
    for i in 0..wo.len() {
        let uu = Vec3::from_array(u[i]).clamp(Vec3::ZERO, one);
        let mut rec = None;
        if let (Some(w), true) = (sanitize(wo[i]), is_finite3(uu)) {
            if let Some(s) = b.sample(ctx, w, uu) {
                if is_finite3(s.wi) && s.weight.is_finite() && s.pdf.is_finite() && s.pdf > 0.0 && s.lobe != Lobe::NONE {
                    rec = Some(s);
                }
            }
        }
        match rec {
            Some(s) => {
                o.wi[i] = s.wi.to_array();
                o.weight[i] = s.weight.to_array();
                o.pdf[i] = s.pdf;
                o.lobe[i] = s.lobe.0;
                o.eta[i] = s.eta;
            }
            None => {
                o.wi[i] = [0.0; 3];
                o.weight[i] = [0.0; 3];
                o.pdf[i] = 0.0;
                o.lobe[i] = 0;
                o.eta[i] = 1.0;
            }
        }
    }
}

/// Sample `wi` for each `wo`; failed samples have zero wi, weight, pdf and lobe.
pub fn sample(b: &dyn Bsdf, ctx: &Context, wo: &[[f32; 3]], u: &[[f32; 3]], out: SampleOut<'_>) {
    let n = wo.len();
    assert!(u.len() == n && out.wi.len() == n && out.weight.len() == n && out.pdf.len() == n && out.lobe.len() == n && out.eta.len() == n);
    if n < PARALLEL_THRESHOLD {
        return sample_range(b, ctx, wo, u, out);
    }
    out.wi
        .par_chunks_mut(CHUNK)
        .zip(out.weight.par_chunks_mut(CHUNK))
        .zip(out.pdf.par_chunks_mut(CHUNK))
        .zip(out.lobe.par_chunks_mut(CHUNK))
        .zip(out.eta.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(ci, ((((wi, weight), pdf), lobe), eta))| {
            let s = ci * CHUNK;
            let e = s + wi.len();
            sample_range(b, ctx, &wo[s..e], &u[s..e], SampleOut { wi, weight, pdf, lobe, eta });
        });
}
