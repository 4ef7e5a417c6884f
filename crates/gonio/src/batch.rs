//! Batch entry points over slices: the form the Python layer, the analysis
//! code and benchmarks call. Inputs are sanitized (non-finite or zero-length
//! directions give 0, never NaN; others are normalized) and work is split
//! across threads with rayon above a size threshold.

use crate::bsdf::{Bsdf, Context};
use crate::color::Rgb;
use crate::simd::{transpose, Dirs, Mask, Rgbs, SampleLanes, LANES};
use crate::geometry::{is_finite3, Vec2, Vec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::OnceLock;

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

/// What a batch reads, one 3-vector per item: the rows of an (N, 3) array,
/// or the three columns of a structure-of-arrays one (an (N, 3) array in
/// Fortran order, such as the transpose of the (3, N) arrays Dr.Jit and
/// Mitsuba hand out). Both are read in place; the results are the same bits.
#[derive(Clone, Copy, Debug)]
pub enum Vecs<'a> {
    Rows(&'a [[f32; 3]]),
    Cols([&'a [f32]; 3]),
}

impl<'a> From<&'a [[f32; 3]]> for Vecs<'a> {
    fn from(rows: &'a [[f32; 3]]) -> Vecs<'a> {
        Vecs::Rows(rows)
    }
}

impl<'a> Vecs<'a> {
    /// Three columns of equal length.
    pub fn cols(x: &'a [f32], y: &'a [f32], z: &'a [f32]) -> Vecs<'a> {
        assert!(x.len() == y.len() && y.len() == z.len(), "columns of different lengths");
        Vecs::Cols([x, y, z])
    }

    pub fn len(&self) -> usize {
        match self {
            Vecs::Rows(r) => r.len(),
            Vecs::Cols(c) => c[0].len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Items s..s+n (n ≤ LANES) into lanes.
    #[inline(always)]
    fn load(&self, s: usize, n: usize, d: &mut Dirs) {
        match self {
            Vecs::Rows(r) => transpose::load3(&r[s..s + n], d),
            Vecs::Cols([x, y, z]) => {
                transpose::load1(&x[s..s + n], &mut d.x);
                transpose::load1(&y[s..s + n], &mut d.y);
                transpose::load1(&z[s..s + n], &mut d.z);
            }
        }
    }

    #[inline(always)]
    fn prefetch(&self, s: usize) {
        match self {
            Vecs::Rows(r) => prefetch_ahead(r, s),
            Vecs::Cols(c) => c.iter().for_each(|col| prefetch_ahead(col, s)),
        }
    }
}

/// Where a batch writes one 3-vector per item: the rows of an (N, 3) array,
/// or the three columns of a structure-of-arrays one (an (N, 3) array in
/// Fortran order). Columns take the lanes as they are, with no transpose.
#[derive(Debug)]
pub enum VecsMut<'a> {
    Rows(&'a mut [[f32; 3]]),
    Cols([&'a mut [f32]; 3]),
}

impl<'a> From<&'a mut [[f32; 3]]> for VecsMut<'a> {
    fn from(rows: &'a mut [[f32; 3]]) -> VecsMut<'a> {
        VecsMut::Rows(rows)
    }
}

impl<'a> From<&'a mut Vec<[f32; 3]>> for VecsMut<'a> {
    fn from(rows: &'a mut Vec<[f32; 3]>) -> VecsMut<'a> {
        VecsMut::Rows(rows)
    }
}

impl<'a> VecsMut<'a> {
    /// Three columns of equal length.
    pub fn cols(x: &'a mut [f32], y: &'a mut [f32], z: &'a mut [f32]) -> VecsMut<'a> {
        assert!(x.len() == y.len() && y.len() == z.len(), "columns of different lengths");
        VecsMut::Cols([x, y, z])
    }

    pub fn len(&self) -> usize {
        match self {
            VecsMut::Rows(r) => r.len(),
            VecsMut::Cols(c) => c[0].len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The raw form that rayon tasks write disjoint ranges of.
    fn raw(&mut self) -> OutVecs {
        match self {
            VecsMut::Rows(r) => OutVecs::Rows(Out::new(r)),
            VecsMut::Cols([x, y, z]) => OutVecs::Cols([Out::new(x), Out::new(y), Out::new(z)]),
        }
    }
}

/// [`VecsMut`] as raw output pointers (opaque: what a [`Task`] writes to).
#[derive(Clone, Copy)]
pub enum OutVecs {
    Rows(Out<[f32; 3]>),
    Cols([Out<f32>; 3]),
}

impl OutVecs {
    #[inline(always)]
    fn prefetch_ahead(self, s: usize, stream: bool) {
        match self {
            OutVecs::Rows(r) => r.prefetch_ahead(s, stream),
            OutVecs::Cols(c) => c.iter().for_each(|col| col.prefetch_ahead(s, stream)),
        }
    }

    /// Write lanes 0..n as items s..s+n.
    /// SAFETY: as [`Out::range`].
    #[inline(always)]
    unsafe fn store(self, d: &Dirs, s: usize, n: usize, stream: bool) {
        match self {
            OutVecs::Rows(r) => transpose::store3(d, r.range(s, n), stream),
            OutVecs::Cols([x, y, z]) => {
                transpose::store1(&d.x, x.range(s, n), stream);
                transpose::store1(&d.y, y.range(s, n), stream);
                transpose::store1(&d.z, z.range(s, n), stream);
            }
        }
    }
}

/// Where a [`Task`]'s lanes go: masked (a lane with an unusable input or a
/// non-finite result gives the zero record, never NaN) and stored.
trait Dst: Copy {
    /// One run's results, in lanes.
    type Lanes;
    fn lanes() -> Self::Lanes;
    /// Mask lanes 0..n of `l` by `valid` and write them as items s..s+n.
    /// SAFETY: as [`Out::range`].
    unsafe fn finish(self, l: &mut Self::Lanes, valid: &Mask, s: usize, n: usize, stream: bool);
}

impl Dst for OutVecs {
    type Lanes = Rgbs;
    fn lanes() -> Rgbs {
        Rgbs::default()
    }
    #[inline(always)]
    unsafe fn finish(self, f: &mut Rgbs, valid: &Mask, s: usize, n: usize, stream: bool) {
        self.prefetch_ahead(s, stream);
        mask_rgb(f, valid);
        self.store(f, s, n, stream);
    }
}

impl Dst for Out<f32> {
    type Lanes = [f32; LANES];
    fn lanes() -> [f32; LANES] {
        [0.0; LANES]
    }
    #[inline(always)]
    unsafe fn finish(self, p: &mut [f32; LANES], valid: &Mask, s: usize, n: usize, stream: bool) {
        self.prefetch_ahead(s, stream);
        mask_pdf(p, valid);
        transpose::store1(p, self.range(s, n), stream);
    }
}

impl Dst for SampleDst {
    type Lanes = SampleLanes;
    fn lanes() -> SampleLanes {
        SampleLanes::default()
    }
    #[inline(always)]
    unsafe fn finish(self, r: &mut SampleLanes, valid: &Mask, s: usize, n: usize, stream: bool) {
        self.prefetch_ahead(s, stream);
        mask_samples(r, valid);
        self.wi.store(&r.wi, s, n, stream);
        self.weight.store(&r.weight, s, n, stream);
        transpose::store1(&r.pdf, self.pdf.range(s, n), stream);
        transpose::store1(&r.lobe, self.lobe.range(s, n), stream);
        transpose::store1(&r.eta, self.eta.range(s, n), stream);
    }
}

/// Items `c0..c1` of one batch call (a rayon task's share, at most [`CHUNK`]
/// items): its two inputs (`wi, wo` for eval and pdf, `wo, u` for sample)
/// and where the results go. A model runs it with [`EvalTask::run`] (and
/// the others') inside ONE `simd_dispatch!` arm: loads (columns as they are,
/// rows through the in-register transpose), the unit check and normalize,
/// the model's lane formula, the output masking and the stores are then
/// one function per (model, operation, feature level), with no dispatch or
/// dynamic call between them (they were six separate passes per 64 lanes,
/// a third of a call: BENCHMARKS.md).
pub struct Task<'a, D> {
    a: Vecs<'a>,
    b: Vecs<'a>,
    dst: D,
    c0: usize,
    c1: usize,
    stream: bool,
}

/// One task of an `eval` batch.
pub type EvalTask<'a> = Task<'a, OutVecs>;
/// One task of a `pdf` batch.
pub type PdfTask<'a> = Task<'a, Out<f32>>;
/// One task of a `sample` batch (`wo`, then the uniforms `u`).
pub type SampleTask<'a> = Task<'a, SampleDst>;

/// A lane formula for one run of a [`Task`]: `lanes(a, b, valid, start, n,
/// out)` for items start..start+n (lanes with `valid[i] == 0` must give the
/// zero record; every lane below n is written). A model implements it for a
/// small struct with an `#[inline(always)]` method: a closure is not always
/// inlined into the dispatch arm, and then runs as baseline code (seen with
/// roughdielectric: 10× slower).
pub trait Lanes<O> {
    fn lanes(&self, a: &Dirs, b: &Dirs, valid: &Mask, start: usize, n: usize, out: &mut O);
}

/// Closures, for lane formulas that call out anyway (the scalar per-pair paths).
impl<O, F: Fn(&Dirs, &Dirs, &Mask, usize, usize, &mut O)> Lanes<O> for F {
    #[inline(always)]
    fn lanes(&self, a: &Dirs, b: &Dirs, valid: &Mask, start: usize, n: usize, out: &mut O) {
        self(a, b, valid, start, n, out)
    }
}

/// The runs of LANES items: load and sanitize both inputs (the second as
/// uniforms with `UNIFORMS`), the lane formula, mask
/// and store. Lane arrays are reused from run to run: a kernel writes
/// every lane below n.
#[inline(always)]
fn drive<D: Dst, const UNIFORMS: bool>(t: &Task<'_, D>, kernel: &impl Lanes<D::Lanes>) {
    let (mut a, mut b, mut out) = (Dirs::default(), Dirs::default(), D::lanes());
    let (mut valid_a, mut valid) = ([0.0; LANES], [0.0; LANES]);
    let mut s = t.c0;
    while s < t.c1 {
        let n = LANES.min(t.c1 - s);
        t.a.prefetch(s);
        t.b.prefetch(s);
        t.a.load(s, n, &mut a);
        normalize_lanes(&mut a, &[1.0; LANES], &mut valid_a, n);
        t.b.load(s, n, &mut b);
        if UNIFORMS {
            clamp_uniforms(&mut b, &valid_a, &mut valid);
        } else {
            normalize_lanes(&mut b, &valid_a, &mut valid, n);
        }
        kernel.lanes(&a, &b, &valid, s, n, &mut out);
        // SAFETY: tasks cover disjoint ranges of the outputs, each run its own items s..s+n.
        unsafe { t.dst.finish(&mut out, &valid, s, n, t.stream) };
        s += n;
    }
}

impl EvalTask<'_> {
    /// Run `kernel` (on wi, wo) over each run of LANES pairs, loading,
    /// sanitizing, masking and storing around it. Call it inside one
    /// `simd_dispatch!` arm.
    #[inline(always)]
    pub fn run(&self, kernel: &impl Lanes<Rgbs>) {
        drive::<_, false>(self, kernel)
    }
}

impl PdfTask<'_> {
    /// As [`EvalTask::run`], one density per lane.
    #[inline(always)]
    pub fn run(&self, kernel: &impl Lanes<[f32; LANES]>) {
        drive::<_, false>(self, kernel)
    }
}

impl SampleTask<'_> {
    /// As [`EvalTask::run`], the kernel on (wo, u); `u` is clamped into [0, 1).
    #[inline(always)]
    pub fn run(&self, kernel: &impl Lanes<SampleLanes>) {
        drive::<_, true>(self, kernel)
    }
}

/// Split `n` items into tasks of CHUNK (in parallel above the threshold) and
/// run `task(c0, c1)` on each.
fn for_tasks(n: usize, stream: bool, task: impl Fn(usize, usize) + Sync + Send) {
    let run = |c0: usize, c1: usize| {
        task(c0, c1);
        // Streaming stores land before the task reports done. Only after them:
        // an sfence also waits for the task's ordinary stores to drain (what
        // that cost: BENCHMARKS.md, "Notes from the code").
        if stream {
            transpose::store_fence();
        }
    };
    if n < PARALLEL_THRESHOLD {
        run(0, n);
    } else {
        (0..n.div_ceil(CHUNK)).into_par_iter().for_each(|c| run(c * CHUNK, ((c + 1) * CHUNK).min(n)));
    }
}

/// Normalize the directions of `d` (zero where unusable); `valid` becomes
/// `prior` with the unusable lanes and those at or past `n` cleared. `valid`
/// is written whole, never in place: LLVM turns a conditional update in place
/// into a masked store (`vmaskmovps`, microcode on AMD Zen), even through
/// [`keep`] where it knows the old value (a run's validity starts as 1.0).
#[inline(always)]
fn normalize_lanes(d: &mut Dirs, prior: &Mask, valid: &mut Mask, n: usize) {
    // Most callers pass unit vectors: then the chunk needs no square root or
    // division at all (both are slow in every vector width).
    let mut off_unit = 0u32;
    for i in 0..LANES {
        let l2 = d.x[i] * d.x[i] + d.y[i] * d.y[i] + d.z[i] * d.z[i];
        off_unit |= (!((l2 - 1.0).abs() < 1e-6)) as u32; // NaN counts as off
    }
    if off_unit == 0 && n == LANES {
        *valid = *prior;
        return;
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
        valid[i] = keep(prior[i], ok);
    }
}

/// A raw output pointer (and the slice's length) that rayon tasks write disjoint ranges of.
#[derive(Clone, Copy)]
pub struct Out<T>(*mut T, usize);
unsafe impl<T> Send for Out<T> {}
unsafe impl<T> Sync for Out<T> {}
impl<T> Out<T> {
    fn new(s: &mut [T]) -> Out<T> {
        Out(s.as_mut_ptr(), s.len())
    }
    /// Start owning the lines a few chunks past item `s` (unless the stores stream:
    /// those need no line in cache).
    #[inline(always)]
    fn prefetch_ahead(self, s: usize, stream: bool) {
        if !stream {
            prefetch_rows::<T, true>(self.0, self.1, s);
        }
    }
    /// SAFETY: ranges handed to different tasks must not overlap and must lie in the slice.
    #[inline(always)]
    unsafe fn range(self, s: usize, n: usize) -> &'static mut [T] {
        std::slice::from_raw_parts_mut(self.0.add(s), n)
    }
}

/// Ask for the rows a few chunks ahead of `s`: streaming from L3 or memory
/// otherwise stalls the loads of each chunk (measured: most of the
/// transpose's samples sat on its loads).
#[inline(always)]
fn prefetch_ahead<T>(rows: &[T], s: usize) {
    prefetch_rows::<T, false>(rows.as_ptr(), rows.len(), s);
}

/// Lines `LANES` items long, four chunks ahead of item `s` of the `len`
/// items at `p`: for reading, or (`WRITE`) for ownership, so that the
/// chunk's stores do not each wait for their line's read (the gains:
/// BENCHMARKS.md, "Notes from the code").
#[inline(always)]
fn prefetch_rows<T, const WRITE: bool>(p: *const T, len: usize, s: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_ET0, _MM_HINT_T0};
        const AHEAD: usize = 4 * LANES;
        let (start, end) = (s + AHEAD, (s + AHEAD + LANES).min(len));
        if start < end {
            let bytes = (end - start) * std::mem::size_of::<T>();
            // SAFETY: start < len, so the offset stays inside the allocation.
            let p = unsafe { p.add(start) } as *const i8;
            for off in (0..bytes).step_by(64) {
                // SAFETY: prefetch never faults; the address lies in the buffer anyway.
                unsafe {
                    if WRITE {
                        _mm_prefetch::<_MM_HINT_ET0>(p.add(off))
                    } else {
                        _mm_prefetch::<_MM_HINT_T0>(p.add(off))
                    }
                }
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (p, len, s);
}

#[inline(always)]
fn finite_or_zero(x: f32) -> f32 {
    if x.abs() < f32::INFINITY { x } else { 0.0 }
}

#[inline(always)]
fn mask_rgb(f: &mut Rgbs, valid: &Mask) {
    for i in 0..LANES {
        let ok = valid[i] != 0.0 && (f.x[i] + f.y[i] + f.z[i]).abs() < f32::INFINITY;
        let m = if ok { 1.0 } else { 0.0 };
        f.x[i] = finite_or_zero(f.x[i]) * m;
        f.y[i] = finite_or_zero(f.y[i]) * m;
        f.z[i] = finite_or_zero(f.z[i]) * m;
    }
}

#[inline(always)]
fn mask_pdf(p: &mut [f32; LANES], valid: &Mask) {
    for i in 0..LANES {
        p[i] = keep(p[i], valid[i] != 0.0 && p[i] > 0.0 && p[i] < f32::INFINITY);
    }
}

/// Clamp the uniforms into [0, 1); `valid` becomes `prior` with the
/// non-finite lanes cleared (written whole, as in [`normalize_lanes`]).
#[inline(always)]
fn clamp_uniforms(uu: &mut Dirs, prior: &Mask, valid: &mut Mask) {
    let one = 1.0 - f32::EPSILON / 2.0;
    for i in 0..LANES {
        let ok = (uu.x[i] + uu.y[i] + uu.z[i]).abs() < f32::INFINITY;
        valid[i] = keep(prior[i], ok);
        uu.x[i] = keep(uu.x[i].clamp(0.0, one), ok);
        uu.y[i] = keep(uu.y[i].clamp(0.0, one), ok);
        uu.z[i] = keep(uu.z[i].clamp(0.0, one), ok);
    }
}

/// `x` where `ok`, else +0.0, as a bit mask: written `if ok { x } else { 0.0 }` in place, LLVM
/// drops the no-op store of `x` and vectorizes the rest as a masked store (`vmaskmovps`), which
/// AMD's Zen cores run as microcode: it was most of a diffuse sample call there.
#[inline(always)]
fn keep(x: f32, ok: bool) -> f32 {
    f32::from_bits(x.to_bits() & (ok as u32).wrapping_neg())
}

/// [`SampleOut`] as raw output pointers (opaque: what a [`SampleTask`] writes to).
#[derive(Clone, Copy)]
pub struct SampleDst {
    wi: OutVecs,
    weight: OutVecs,
    pdf: Out<f32>,
    lobe: Out<u32>,
    eta: Out<f32>,
}

impl SampleDst {
    fn new(mut o: SampleOut<'_>) -> SampleDst {
        SampleDst { wi: o.wi.raw(), weight: o.weight.raw(), pdf: Out::new(o.pdf), lobe: Out::new(o.lobe), eta: Out::new(o.eta) }
    }

    #[inline(always)]
    fn prefetch_ahead(&self, s: usize, stream: bool) {
        self.wi.prefetch_ahead(s, stream);
        self.weight.prefetch_ahead(s, stream);
        self.pdf.prefetch_ahead(s, stream);
        self.lobe.prefetch_ahead(s, stream);
        self.eta.prefetch_ahead(s, stream);
    }
}

#[inline(always)]
fn mask_samples(r: &mut SampleLanes, valid: &Mask) {
    for i in 0..LANES {
        let fin = (r.wi.x[i] + r.wi.y[i] + r.wi.z[i] + r.weight.x[i] + r.weight.y[i] + r.weight.z[i] + r.pdf[i]).abs() < f32::INFINITY;
        let ok = valid[i] != 0.0 && fin && r.pdf[i] > 0.0 && r.lobe[i] != 0;
        let k = |x: f32| keep(x, ok);
        r.wi.x[i] = k(r.wi.x[i]);
        r.wi.y[i] = k(r.wi.y[i]);
        r.wi.z[i] = k(r.wi.z[i]);
        r.weight.x[i] = k(r.weight.x[i]);
        r.weight.y[i] = k(r.weight.y[i]);
        r.weight.z[i] = k(r.weight.z[i]);
        r.pdf[i] = k(r.pdf[i]);
        r.lobe[i] &= (ok as u32).wrapping_neg();
        r.eta[i] = f32::from_bits(keep(r.eta[i], ok).to_bits() | (1.0f32.to_bits() & !(ok as u32).wrapping_neg()));
    }
}

/// When batch outputs are written with streaming (non-temporal) stores.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Streaming {
    /// When a call's inputs and outputs together exceed 3/4 of the last-level
    /// cache: its outputs could only stay cached by evicting its own inputs,
    /// and skipping the read for ownership saves a third of the traffic.
    Auto,
    Always,
    Never,
}

static STREAMING: AtomicU8 = AtomicU8::new(u8::MAX);

fn streaming_from(v: u8) -> Streaming {
    match v {
        1 => Streaming::Always,
        2 => Streaming::Never,
        _ => Streaming::Auto,
    }
}

/// The streaming policy: `GONIO_STREAMING=auto|always|never` at first use, or [`set_streaming`].
pub fn streaming() -> Streaming {
    let v = STREAMING.load(Ordering::Relaxed);
    if v != u8::MAX {
        return streaming_from(v);
    }
    let s = match std::env::var("GONIO_STREAMING").ok().as_deref() {
        None | Some("auto") => Streaming::Auto,
        Some("always") => Streaming::Always,
        Some("never") => Streaming::Never,
        Some(other) => {
            eprintln!("gonio: GONIO_STREAMING={other:?} is not one of auto, always, never; using auto");
            Streaming::Auto
        }
    };
    set_streaming(s);
    s
}

/// Set the streaming policy; returns the previous one.
pub fn set_streaming(s: Streaming) -> Streaming {
    let v = match s {
        Streaming::Auto => 0,
        Streaming::Always => 1,
        Streaming::Never => 2,
    };
    let prev = STREAMING.swap(v, Ordering::Relaxed);
    if prev == u8::MAX { Streaming::Auto } else { streaming_from(prev) }
}

/// The last-level cache's size (Linux sysfs; 32 MiB where it cannot be read).
fn last_level_cache_bytes() -> usize {
    static BYTES: OnceLock<usize> = OnceLock::new();
    *BYTES.get_or_init(|| {
        let parse = |s: &str| {
            let s = s.trim();
            let (num, mul) = match s.strip_suffix('K') {
                Some(k) => (k, 1 << 10),
                None => match s.strip_suffix('M') {
                    Some(m) => (m, 1 << 20),
                    None => (s, 1),
                },
            };
            num.parse::<usize>().ok().map(|n| n * mul)
        };
        (0..8)
            .filter_map(|i| {
                let dir = format!("/sys/devices/system/cpu/cpu0/cache/index{i}");
                let level = std::fs::read_to_string(format!("{dir}/level")).ok()?;
                if level.trim() != "3" {
                    return None;
                }
                parse(&std::fs::read_to_string(format!("{dir}/size")).ok()?)
            })
            .max()
            .unwrap_or(32 << 20)
    })
}

/// Whether a call that reads and writes `bytes` in all streams its outputs.
fn streams(bytes: usize) -> bool {
    match streaming() {
        Streaming::Always => true,
        Streaming::Never => false,
        Streaming::Auto => bytes > last_level_cache_bytes() / 4 * 3,
    }
}


/// f(wi, wo) for each pair.
pub fn eval(b: &dyn Bsdf, ctx: &Context, wi: &[[f32; 3]], wo: &[[f32; 3]], out: &mut [[f32; 3]]) {
    eval_vecs(b, ctx, wi.into(), wo.into(), out)
}

/// [`eval`] for inputs and output in either layout (columns in and out: no transpose at all).
pub fn eval_vecs<'a>(b: &dyn Bsdf, ctx: &Context, wi: Vecs<'_>, wo: Vecs<'_>, out: impl Into<VecsMut<'a>>) {
    let mut out = out.into();
    assert!(out.len() == wi.len() && wo.len() == wi.len());
    let stream = streams(36 * out.len());
    let dst = out.raw();
    for_tasks(wi.len(), stream, |c0, c1| b.eval_task(ctx, &Task { a: wi, b: wo, dst, c0, c1, stream }));
}

/// pdf(wi, wo) for each pair.
pub fn pdf(b: &dyn Bsdf, ctx: &Context, wi: &[[f32; 3]], wo: &[[f32; 3]], out: &mut [f32]) {
    pdf_vecs(b, ctx, wi.into(), wo.into(), out)
}

/// [`pdf`] for inputs in either layout.
pub fn pdf_vecs(b: &dyn Bsdf, ctx: &Context, wi: Vecs<'_>, wo: Vecs<'_>, out: &mut [f32]) {
    assert!(out.len() == wi.len() && wo.len() == wi.len());
    let stream = streams(28 * out.len());
    let dst = Out::new(out);
    for_tasks(wi.len(), stream, |c0, c1| b.pdf_task(ctx, &Task { a: wi, b: wo, dst, c0, c1, stream }));
}

/// Outputs of a batch `sample`, one entry per input (structure of arrays;
/// `wi` and `weight` as rows or columns).
pub struct SampleOut<'a> {
    pub wi: VecsMut<'a>,
    pub weight: VecsMut<'a>,
    pub pdf: &'a mut [f32],
    pub lobe: &'a mut [u32],
    pub eta: &'a mut [f32],
}

/// Sample `wi` for each `wo`; failed samples have zero wi, weight, pdf and lobe.
pub fn sample(b: &dyn Bsdf, ctx: &Context, wo: &[[f32; 3]], u: &[[f32; 3]], out: SampleOut<'_>) {
    sample_vecs(b, ctx, wo.into(), u.into(), out)
}

/// [`sample`] for inputs in either layout.
pub fn sample_vecs(b: &dyn Bsdf, ctx: &Context, wo: Vecs<'_>, u: Vecs<'_>, out: SampleOut<'_>) {
    let n = wo.len();
    assert!(u.len() == n && out.wi.len() == n && out.weight.len() == n && out.pdf.len() == n && out.lobe.len() == n && out.eta.len() == n);
    let stream = streams(60 * n);
    let dst = SampleDst::new(out);
    for_tasks(n, stream, |c0, c1| b.sample_task(ctx, &Task { a: wo, b: u, dst, c0, c1, stream }));
}

/// Per-pair surface coordinates (u, v): the rows of an (N, 2) array or its two
/// columns (an (N, 2) array in Fortran order, such as the transpose of
/// Mitsuba's (2, N) `si.uv`), read in place.
#[derive(Clone, Copy, Debug)]
pub enum Uvs<'a> {
    Rows(&'a [[f32; 2]]),
    Cols([&'a [f32]; 2]),
}

impl<'a> From<&'a [[f32; 2]]> for Uvs<'a> {
    fn from(rows: &'a [[f32; 2]]) -> Uvs<'a> {
        Uvs::Rows(rows)
    }
}

impl<'a> Uvs<'a> {
    /// Two columns of equal length.
    pub fn cols(u: &'a [f32], v: &'a [f32]) -> Uvs<'a> {
        assert!(u.len() == v.len(), "columns of different lengths");
        Uvs::Cols([u, v])
    }

    pub fn len(&self) -> usize {
        match self {
            Uvs::Rows(r) => r.len(),
            Uvs::Cols(c) => c[0].len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `ctx` at item i's (u, v); `None` where that is not finite (the pair then gives 0).
    #[inline]
    fn context(&self, ctx: &Context, i: usize) -> Option<Context> {
        let uv = match self {
            Uvs::Rows(r) => Vec2::from_array(r[i]),
            Uvs::Cols([u, v]) => Vec2::new(u[i], v[i]),
        };
        uv.is_finite().then_some(Context { uv, ..*ctx })
    }
}

// The per-pair (u, v) entry points. A uniform BSDF ignores uv and takes the
// chunk kernels above; a spatially varying one runs its scalar eval, pdf and
// sample per pair at that pair's uv (the chunk kernels take one Context per
// chunk), chunked, parallel and sanitized as the rest.

/// f(wi, wo) for each pair at its own (u, v) (`Context.uv` of each scalar call).
pub fn eval_uv<'a>(b: &dyn Bsdf, ctx: &Context, wi: Vecs<'_>, wo: Vecs<'_>, uv: Uvs<'_>, out: impl Into<VecsMut<'a>>) {
    let mut out = out.into();
    assert!(uv.len() == wi.len() && out.len() == wi.len() && wo.len() == wi.len());
    if !b.is_spatially_varying() {
        return eval_vecs(b, ctx, wi, wo, out);
    }
    let stream = streams(44 * out.len());
    let dst = out.raw();
    for_tasks(wi.len(), stream, |c0, c1| {
        let t = Task { a: wi, b: wo, dst, c0, c1, stream };
        crate::simd_dispatch!(t.run(&|a: &Dirs, c: &Dirs, valid: &Mask, s: usize, n: usize, f: &mut Rgbs| {
            for i in 0..n {
                let at = if valid[i] != 0.0 { uv.context(ctx, s + i) } else { None };
                f.set(i, at.map_or(Rgb::ZERO, |at| b.eval(&at, a.get(i), c.get(i))));
            }
        }))
    });
}

/// pdf(wi, wo) for each pair at its own (u, v).
pub fn pdf_uv(b: &dyn Bsdf, ctx: &Context, wi: Vecs<'_>, wo: Vecs<'_>, uv: Uvs<'_>, out: &mut [f32]) {
    assert!(uv.len() == wi.len() && out.len() == wi.len() && wo.len() == wi.len());
    if !b.is_spatially_varying() {
        return pdf_vecs(b, ctx, wi, wo, out);
    }
    let stream = streams(36 * out.len());
    let dst = Out::new(out);
    for_tasks(wi.len(), stream, |c0, c1| {
        let t = Task { a: wi, b: wo, dst, c0, c1, stream };
        crate::simd_dispatch!(t.run(&|a: &Dirs, c: &Dirs, valid: &Mask, s: usize, n: usize, p: &mut [f32; LANES]| {
            for i in 0..n {
                let at = if valid[i] != 0.0 { uv.context(ctx, s + i) } else { None };
                p[i] = at.map_or(0.0, |at| b.pdf(&at, a.get(i), c.get(i)));
            }
        }))
    });
}

/// Sample `wi` for each `wo` at its own (u, v); failed samples are the zero record.
pub fn sample_uv(b: &dyn Bsdf, ctx: &Context, wo: Vecs<'_>, u: Vecs<'_>, uv: Uvs<'_>, out: SampleOut<'_>) {
    let n = wo.len();
    assert!(uv.len() == n);
    if !b.is_spatially_varying() {
        return sample_vecs(b, ctx, wo, u, out);
    }
    assert!(u.len() == n && out.wi.len() == n && out.weight.len() == n && out.pdf.len() == n && out.lobe.len() == n && out.eta.len() == n);
    let stream = streams(68 * n);
    let dst = SampleDst::new(out);
    for_tasks(n, stream, |c0, c1| {
        let t = Task { a: wo, b: u, dst, c0, c1, stream };
        crate::simd_dispatch!(t.run(&|w: &Dirs, uu: &Dirs, valid: &Mask, s: usize, len: usize, r: &mut SampleLanes| {
            for i in 0..len {
                let at = if valid[i] != 0.0 { uv.context(ctx, s + i) } else { None };
                crate::bsdf::store_sample(r, i, at.and_then(|at| b.sample(&at, w.get(i), uu.get(i))));
            }
        }))
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    /// A 64-byte aligned buffer of `n` 4-byte values, as gonio's Python outputs are.
    #[derive(Clone, Copy)]
    #[repr(C, align(64))]
    struct Line([u32; 16]);
    fn aligned<T>(n: usize, per: usize) -> (Vec<Line>, *mut T) {
        let mut v = vec![Line([0; 16]); (n * per).div_ceil(16) + 1];
        let p = v.as_mut_ptr() as *mut T;
        (v, p)
    }

    /// A model from its string and number parameters.
    fn model(strings: &[(&str, &str)], numbers: &[(&str, f64)]) -> std::sync::Arc<dyn Bsdf> {
        use crate::params::{Dict, Value};
        let mut d = Dict::new();
        for &(k, v) in strings {
            d.set(k, Value::Str(v.into()));
        }
        for &(k, v) in numbers {
            d.set(k, Value::Float(v));
        }
        crate::load(&d).unwrap().bsdf
    }

    #[test]
    fn streaming_stores_give_the_same_bits_as_ordinary_ones() {
        let b = model(&[("type", "roughconductor"), ("distribution", "ggx"), ("material", "Au")], &[("alpha_u", 0.1), ("alpha_v", 0.3)]);
        let ctx = Context::default();
        // Above the parallel threshold and with a partial last chunk.
        let n = 3 * CHUNK + 37;
        let mut rng = Pcg32::new(7, 3);
        let dirs = |rng: &mut Pcg32| (0..n).map(|_| crate::sampling::square_to_cosine_hemisphere(rng.next_vec2()).to_array()).collect::<Vec<_>>();
        let (wi, wo) = (dirs(&mut rng), dirs(&mut rng));
        let u: Vec<[f32; 3]> = (0..n).map(|_| rng.next_vec3().to_array()).collect();
        let run = |policy: Streaming| {
            let prev = set_streaming(policy);
            let (_f, fp) = aligned::<[f32; 3]>(n, 3);
            let (_p, pp) = aligned::<f32>(n, 1);
            let (_a, ap) = aligned::<[f32; 3]>(n, 3);
            let (_w, wp) = aligned::<[f32; 3]>(n, 3);
            let (_q, qp) = aligned::<f32>(n, 1);
            let (_l, lp) = aligned::<u32>(n, 1);
            let (_e, ep) = aligned::<f32>(n, 1);
            // SAFETY: each buffer holds n values of its type and lives to the end of this closure.
            let (f, p, a, w, q, l, e) = unsafe {
                use std::slice::from_raw_parts_mut as s;
                (s(fp, n), s(pp, n), s(ap, n), s(wp, n), s(qp, n), s(lp, n), s(ep, n))
            };
            eval(&*b, &ctx, &wi, &wo, f);
            pdf(&*b, &ctx, &wi, &wo, p);
            sample(&*b, &ctx, &wo, &u, SampleOut { wi: (&mut *a).into(), weight: (&mut *w).into(), pdf: q, lobe: l, eta: e });
            set_streaming(prev);
            let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            (bits(f.as_flattened()), bits(p), bits(a.as_flattened()), bits(w.as_flattened()), bits(q), l.to_vec(), bits(e))
        };
        let plain = run(Streaming::Never);
        assert!(plain.0.iter().any(|&x| x != 0), "the test pairs should give some nonzero f");
        assert!(plain == run(Streaming::Always), "streaming changed a result");
    }

    #[test]
    fn columns_give_the_same_bits_as_rows() {
        let b = model(&[("type", "roughdielectric"), ("distribution", "ggx"), ("int_ior", "bk7")], &[("alpha", 0.2)]);
        let ctx = Context::default();
        let mut rng = Pcg32::new(5, 9);
        // One partial chunk; and above the parallel threshold with a partial last chunk.
        for n in [37, 3 * CHUNK + 37] {
            // Unnormalized and unusable inputs too: the columns go through the same sanitizing.
            let dirs = |rng: &mut Pcg32| {
                (0..n)
                    .map(|i| match i % 11 {
                        0 => [0.0, 0.0, 0.0],
                        1 => [f32::NAN, 0.1, 0.9],
                        2 => [3.0, -1.0, 2.0],
                        _ => crate::sampling::square_to_uniform_sphere(rng.next_vec2()).to_array(),
                    })
                    .collect::<Vec<_>>()
            };
            let (wi, wo) = (dirs(&mut rng), dirs(&mut rng));
            let u: Vec<[f32; 3]> = (0..n).map(|_| rng.next_vec3().to_array()).collect();
            let cols = |v: &[[f32; 3]]| -> [Vec<f32>; 3] { std::array::from_fn(|k| v.iter().map(|r| r[k]).collect()) };
            let (ci, co, cu) = (cols(&wi), cols(&wo), cols(&u));
            fn as_cols(c: &[Vec<f32>; 3]) -> Vecs<'_> {
                Vecs::cols(&c[0], &c[1], &c[2])
            }
            // Outputs as rows, or as columns (then read back as rows).
            let run_out = |a: Vecs<'_>, c: Vecs<'_>, uu: Vecs<'_>, cols_out: bool| {
                let mut f = vec![[0f32; 3]; n];
                let mut p = vec![0f32; n];
                let (mut sw, mut sg, mut sp, mut sl, mut se) = (vec![[0f32; 3]; n], vec![[0f32; 3]; n], vec![0f32; n], vec![0u32; n], vec![0f32; n]);
                if cols_out {
                    let c3 = || [vec![f32::NAN; n], vec![f32::NAN; n], vec![f32::NAN; n]];
                    let (mut fc, mut wc, mut gc) = (c3(), c3(), c3());
                    fn out(v: &mut [Vec<f32>; 3]) -> VecsMut<'_> {
                        let [x, y, z] = v;
                        VecsMut::cols(x, y, z)
                    }
                    eval_vecs(&*b, &ctx, a, c, out(&mut fc));
                    sample_vecs(&*b, &ctx, c, uu, SampleOut { wi: out(&mut wc), weight: out(&mut gc), pdf: &mut sp, lobe: &mut sl, eta: &mut se });
                    let rows = |v: &[Vec<f32>; 3]| -> Vec<[f32; 3]> { (0..n).map(|i| [v[0][i], v[1][i], v[2][i]]).collect() };
                    (f, sw, sg) = (rows(&fc), rows(&wc), rows(&gc));
                } else {
                    eval_vecs(&*b, &ctx, a, c, &mut f);
                    sample_vecs(&*b, &ctx, c, uu, SampleOut { wi: (&mut sw).into(), weight: (&mut sg).into(), pdf: &mut sp, lobe: &mut sl, eta: &mut se });
                }
                pdf_vecs(&*b, &ctx, a, c, &mut p);
                let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                (bits(f.as_flattened()), bits(&p), bits(sw.as_flattened()), bits(sg.as_flattened()), bits(&sp), sl, bits(&se))
            };
            let run = |a: Vecs<'_>, c: Vecs<'_>, uu: Vecs<'_>| run_out(a, c, uu, false);
            let rows = run(wi.as_slice().into(), wo.as_slice().into(), u.as_slice().into());
            assert!(rows.0.iter().any(|&x| x != 0) && rows.5.iter().any(|&l| l != 0), "the test pairs should give nonzero f and samples");
            assert!(rows == run(as_cols(&ci), as_cols(&co), as_cols(&cu)), "n = {n}: columns changed a result");
            assert!(rows == run(as_cols(&ci), wo.as_slice().into(), as_cols(&cu)), "n = {n}: mixed layouts changed a result");
            assert!(rows == run_out(as_cols(&ci), as_cols(&co), as_cols(&cu), true), "n = {n}: column outputs changed a result");
            assert!(rows == run_out(wi.as_slice().into(), wo.as_slice().into(), u.as_slice().into(), true), "n = {n}: column outputs of rows changed a result");
        }
    }

    #[test]
    fn auto_streams_only_what_the_last_level_cache_cannot_hold() {
        let prev = set_streaming(Streaming::Auto);
        let llc = last_level_cache_bytes();
        assert!(llc >= 1 << 20, "{llc}");
        assert!(!streams(llc / 2));
        assert!(streams(llc));
        set_streaming(prev);
    }
}
