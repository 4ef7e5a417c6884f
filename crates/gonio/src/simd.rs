//! Structure-of-arrays chunks and runtime dispatch for batch kernels.
//!
//! Batch work runs in chunks of [`LANES`] pairs held as separate x, y, z (and
//! r, g, b) arrays. A model's chunk kernel is plain straight-line code over
//! those arrays (selects, no early returns) that LLVM auto-vectorizes; the
//! kernel is compiled twice, for the portable baseline and for AVX2 + FMA,
//! and [`dispatch`] picks one at run time.

/// Pairs per chunk: a multiple of every vector width, small enough for L1.
pub const LANES: usize = 64;

#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct Dirs {
    pub x: [f32; LANES],
    pub y: [f32; LANES],
    pub z: [f32; LANES],
}

impl Default for Dirs {
    fn default() -> Dirs {
        Dirs { x: [0.0; LANES], y: [0.0; LANES], z: [0.0; LANES] }
    }
}

impl Dirs {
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
pub type Rgbs = Dirs;

/// Lanes whose inputs were usable (finite, non-zero directions): 1.0 or 0.0.
pub type Mask = [f32; LANES];

#[cfg(target_arch = "x86_64")]
fn has_avx2_fma() -> bool {
    use std::sync::OnceLock;
    static HAS: OnceLock<bool> = OnceLock::new();
    *HAS.get_or_init(|| is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") && std::env::var_os("GONIO_NO_SIMD").is_none())
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn with_avx2_fma<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// Run `f` compiled for AVX2 + FMA where the processor has them, else the
/// portable build. `f` and the kernels it calls must be `#[inline(always)]`
/// so that they are compiled into the chosen variant.
#[inline(always)]
pub fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx2_fma() {
            // SAFETY: the features were detected at run time.
            return unsafe { with_avx2_fma(f) };
        }
    }
    f()
}

/// Which kernel variant `dispatch` runs (for benchmarks and reports).
pub fn variant() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx2_fma() {
            return "avx2+fma";
        }
    }
    "portable"
}
