//! Batch entry points over slices: the form the Python layer, the analysis
//! code and benchmarks call. Inputs are sanitized (non-finite or zero-length
//! directions give 0, never NaN; others are normalized) and work is split
//! across threads with rayon above a size threshold.

use crate::bsdf::{Bsdf, Context, Lobe};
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

fn for_chunks<I: Sync, O: Send>(n: usize, out: &mut [O], f: impl Fn(usize, &mut [O]) + Sync + Send) {
    if n < PARALLEL_THRESHOLD {
        f(0, out);
    } else {
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(ci, chunk)| f(ci * CHUNK, chunk));
    }
    let _ = std::marker::PhantomData::<I>;
}

/// f(wi, wo) for each pair.
pub fn eval(b: &dyn Bsdf, ctx: &Context, wi: &[[f32; 3]], wo: &[[f32; 3]], out: &mut [[f32; 3]]) {
    assert!(wi.len() == wo.len() && out.len() == wi.len());
    for_chunks::<(), _>(wi.len(), out, |start, chunk| {
        for (j, o) in chunk.iter_mut().enumerate() {
            let i = start + j;
            *o = match (sanitize(wi[i]), sanitize(wo[i])) {
                (Some(a), Some(b2)) => {
                    let f = b.eval(ctx, a, b2);
                    if f.is_finite() { f.to_array() } else { [0.0; 3] }
                }
                _ => [0.0; 3],
            };
        }
    });
}

/// pdf(wi, wo) for each pair.
pub fn pdf(b: &dyn Bsdf, ctx: &Context, wi: &[[f32; 3]], wo: &[[f32; 3]], out: &mut [f32]) {
    assert!(wi.len() == wo.len() && out.len() == wi.len());
    for_chunks::<(), _>(wi.len(), out, |start, chunk| {
        for (j, o) in chunk.iter_mut().enumerate() {
            let i = start + j;
            *o = match (sanitize(wi[i]), sanitize(wo[i])) {
                (Some(a), Some(b2)) => {
                    let p = b.pdf(ctx, a, b2);
                    if p.is_finite() && p > 0.0 { p } else { 0.0 }
                }
                _ => 0.0,
            };
        }
    });
}

/// Output record of a batch `sample`, one entry per input (structure of arrays).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleOut {
    pub wi: [f32; 3],
    pub weight: [f32; 3],
    pub pdf: f32,
    pub lobe: u32,
    pub eta: f32,
}

/// Sample `wi` for each `wo`; failed samples have zero weight, pdf and lobe.
pub fn sample(b: &dyn Bsdf, ctx: &Context, wo: &[[f32; 3]], u: &[[f32; 3]], out: &mut [SampleOut]) {
    assert!(wo.len() == u.len() && out.len() == wo.len());
    for_chunks::<(), _>(wo.len(), out, |start, chunk| {
        for (j, o) in chunk.iter_mut().enumerate() {
            let i = start + j;
            let uu = Vec3::from_array(u[i]).clamp(Vec3::ZERO, Vec3::splat(1.0 - f32::EPSILON / 2.0));
            *o = SampleOut::default();
            let (Some(w), true) = (sanitize(wo[i]), is_finite3(uu)) else { continue };
            if let Some(s) = b.sample(ctx, w, uu) {
                if is_finite3(s.wi) && s.weight.is_finite() && s.pdf.is_finite() && s.pdf > 0.0 && s.lobe != Lobe::NONE {
                    *o = SampleOut { wi: s.wi.to_array(), weight: s.weight.to_array(), pdf: s.pdf, lobe: s.lobe.0, eta: s.eta };
                }
            }
        }
    });
}
