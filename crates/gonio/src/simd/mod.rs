//! Structure-of-arrays chunks and runtime dispatch for batch kernels.
//!
//! Batch work runs in chunks of [`LANES`] pairs held as separate x, y, z (and
//! r, g, b) arrays. A model's chunk kernel is plain straight-line code over
//! those arrays (selects, no early returns) that LLVM auto-vectorizes; the
//! kernel is compiled once per [`Level`] (the portable baseline, AVX2 + FMA
//! and AVX-512 on x86-64; the baseline alone elsewhere, e.g. aarch64 NEON)
//! and [`simd_dispatch!`] picks one at run time. Nothing here knows of BSDFs.

/// Pairs per chunk: a multiple of every vector width, small enough for L1.
pub const LANES: usize = 64;

/// `W` lanes of three-vectors; `W` is [`LANES`] in the chunk kernels and 1
/// where a kernel written over lane arrays serves the scalar path.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct Dirs<const W: usize = LANES> {
    pub x: [f32; W],
    pub y: [f32; W],
    pub z: [f32; W],
}

impl<const W: usize> Default for Dirs<W> {
    fn default() -> Dirs<W> {
        Dirs { x: [0.0; W], y: [0.0; W], z: [0.0; W] }
    }
}

impl Dirs<1> {
    /// One vector as one lane.
    #[inline(always)]
    pub fn one(v: glam::Vec3) -> Dirs<1> {
        Dirs { x: [v.x], y: [v.y], z: [v.z] }
    }
}

impl<const W: usize> Dirs<W> {
    #[inline(always)]
    pub fn get(&self, i: usize) -> glam::Vec3 {
        glam::Vec3::new(self.x[i], self.y[i], self.z[i])
    }
    #[inline(always)]
    pub fn set(&mut self, i: usize, v: glam::Vec3) {
        self.x[i] = v.x;
        self.y[i] = v.y;
        self.z[i] = v.z;
    }
}

/// RGB per lane (also used for any three-channel output).
pub type Rgbs<const W: usize = LANES> = Dirs<W>;

/// Lanes whose inputs were usable (finite, non-zero directions): 1.0 or 0.0.
pub type Mask<const W: usize = LANES> = [f32; W];

/// Kernel variants, best last: the portable baseline, AVX2 + FMA (8 lanes of
/// f32), and AVX-512 (16 lanes; F, VL, BW, DQ).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum Level {
    Portable = 0,
    Avx2 = 1,
    Avx512 = 2,
}

impl Level {
    pub fn name(self) -> &'static str {
        match self {
            Level::Portable => "portable",
            Level::Avx2 => "avx2+fma",
            Level::Avx512 => "avx512",
        }
    }

    /// Whether this variant's kernels fuse multiply-adds (`simd_dispatch!`
    /// names `Fused` in its arm): every level on aarch64, above Portable on x86-64.
    pub fn fuses(self) -> bool {
        cfg!(target_arch = "aarch64") || (cfg!(target_arch = "x86_64") && self > Level::Portable)
    }
}

const UNSET: u8 = u8::MAX;
static LEVEL: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(UNSET);

/// The best variant this processor runs. `GONIO_SIMD=portable|avx2|avx512`
/// caps it (for comparisons); `GONIO_NO_SIMD` means portable.
pub fn best_level() -> Level {
    let hw = hardware_level();
    let cap = if std::env::var_os("GONIO_NO_SIMD").is_some() {
        Level::Portable
    } else {
        match std::env::var("GONIO_SIMD").as_deref() {
            Ok("portable") => Level::Portable,
            Ok("avx2") => Level::Avx2,
            Ok("avx512") | Ok("") | Err(std::env::VarError::NotPresent) => Level::Avx512,
            Ok(other) => {
                // Read once, lazily, deep inside a batch: say so rather than fail the batch.
                eprintln!("gonio: GONIO_SIMD={other:?} is not one of portable, avx2, avx512; using the best this processor has");
                Level::Avx512
            }
            Err(_) => {
                eprintln!("gonio: GONIO_SIMD is not valid text; using the best this processor has");
                Level::Avx512
            }
        }
    };
    hw.min(cap)
}

/// The variant `simd_dispatch!` runs now.
#[inline(always)]
pub fn level() -> Level {
    match LEVEL.load(std::sync::atomic::Ordering::Relaxed) {
        0 => Level::Portable,
        1 => Level::Avx2,
        2 => Level::Avx512,
        _ => {
            let l = best_level();
            LEVEL.store(l as u8, std::sync::atomic::Ordering::Relaxed);
            l
        }
    }
}

/// Run later batches with variant `l`, capped at what the processor has
/// (tests compare the variants with each other); returns the level set.
pub fn set_level(l: Level) -> Level {
    let l = l.min(hardware_level());
    LEVEL.store(l as u8, std::sync::atomic::Ordering::Relaxed);
    l
}

/// The best variant the processor supports, whatever the environment says.
pub fn hardware_level() -> Level {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512vl") && is_x86_feature_detected!("avx512bw") && is_x86_feature_detected!("avx512dq") && is_x86_feature_detected!("fma") {
            return Level::Avx512;
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            return Level::Avx2;
        }
    }
    Level::Portable
}

#[cfg(target_arch = "x86_64")]
#[doc(hidden)]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub unsafe fn with_avx2_fma<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[doc(hidden)]
#[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
#[inline]
pub unsafe fn with_avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// Evaluate an expression compiled for the best variant the processor has
/// (see [`Level`]): `simd_dispatch!(kernel(&a, &b, &mut out))`.
///
/// The expression is expanded once per variant, each in a closure with a
/// single call site, so LLVM inlines it into the variant and compiles it
/// with that variant's features. Write the kernel as an `#[inline(always)] fn`
/// whose arrays are reference parameters: inlined, their no-alias facts
/// survive and the lane loops vectorize; the same loop written inline in the
/// closure reads its arrays through captured pointers that may alias and
/// stays scalar (both measured with `-Cremark=loop-vectorize`). Keep each
/// dispatched kernel moderate in size: a very large one may not be inlined
/// into its variant and then silently runs as baseline code (seen in the
/// measured model: about 3× slower, no warning); split it into stages, each
/// dispatched on its own.
///
/// `simd_dispatch!(R => kernel::<R>(…))` also names the lane kernel's number
/// type in each arm: [`crate::real::Fused`] (multiply-adds fused) where the
/// variant has FMA, `f32` in the portable one (and on targets other than
/// x86-64 and aarch64), so that one formula written with `mul_add` is fused
/// where that is one instruction and stays `a * b + c` where it would be a
/// libm call.
#[macro_export]
macro_rules! simd_dispatch {
    ($r:ident => $e:expr) => {{
        #[cfg(target_arch = "x86_64")]
        {
            match $crate::simd::level() {
                // SAFETY: a level above Portable is only set when its features were detected.
                $crate::simd::Level::Avx512 => unsafe {
                    $crate::simd::with_avx512(|| {
                        type $r = $crate::real::Fused;
                        $e
                    })
                },
                $crate::simd::Level::Avx2 => unsafe {
                    $crate::simd::with_avx2_fma(|| {
                        type $r = $crate::real::Fused;
                        $e
                    })
                },
                $crate::simd::Level::Portable => {
                    type $r = f32;
                    $e
                }
            }
        }
        // aarch64 always has FMA (NEON `fmla`).
        #[cfg(target_arch = "aarch64")]
        {
            type $r = $crate::real::Fused;
            $e
        }
        #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
        {
            type $r = f32;
            $e
        }
    }};
    ($e:expr) => {{
        #[cfg(target_arch = "x86_64")]
        {
            match $crate::simd::level() {
                // SAFETY: a level above Portable is only set when its features were detected.
                $crate::simd::Level::Avx512 => unsafe { $crate::simd::with_avx512(|| $e) },
                $crate::simd::Level::Avx2 => unsafe { $crate::simd::with_avx2_fma(|| $e) },
                $crate::simd::Level::Portable => $e,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            $e
        }
    }};
}

/// Which kernel variant `simd_dispatch!` runs (for benchmarks and reports).
pub fn variant() -> &'static str {
    level().name()
}

pub mod math;
pub mod transpose;

/// Outputs of `sample` for one chunk (structure of arrays). Lanes that drew
/// nothing have `pdf == 0` and `lobe == 0` (the lobe is a `bsdf::Lobe`'s bits).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct SampleLanes<const W: usize = LANES> {
    pub wi: Dirs<W>,
    pub weight: Rgbs<W>,
    pub pdf: [f32; W],
    pub lobe: [u32; W],
    pub eta: [f32; W],
}

impl<const W: usize> Default for SampleLanes<W> {
    fn default() -> SampleLanes<W> {
        SampleLanes { wi: Dirs::default(), weight: Rgbs::default(), pdf: [0.0; W], lobe: [0; W], eta: [1.0; W] }
    }
}

