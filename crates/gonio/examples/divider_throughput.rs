//! Throughput of the vector square root and division on this processor, the
//! instructions the microfacet kernels wait on:
//! `cargo run --release --example divider_throughput`.
//! Eight independent chains per loop, so the figure is throughput, not latency.

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx512f")]
    pub unsafe fn zmm(op: u32, iters: u64) -> f32 {
        let mut a = [_mm512_set1_ps(1.1); 8];
        let b = _mm512_set1_ps(1.000_000_1);
        for _ in 0..iters {
            for v in a.iter_mut() {
                *v = match op {
                    0 => _mm512_div_ps(b, *v),
                    1 => _mm512_sqrt_ps(*v),
                    _ => _mm512_mul_ps(*v, b),
                };
            }
        }
        a.iter().map(|v| _mm512_reduce_add_ps(*v)).sum()
    }

    #[target_feature(enable = "avx2")]
    pub unsafe fn ymm(op: u32, iters: u64) -> f32 {
        let mut a = [_mm256_set1_ps(1.1); 8];
        let b = _mm256_set1_ps(1.000_000_1);
        for _ in 0..iters {
            for v in a.iter_mut() {
                *v = match op {
                    0 => _mm256_div_ps(b, *v),
                    1 => _mm256_sqrt_ps(*v),
                    _ => _mm256_mul_ps(*v, b),
                };
            }
        }
        let mut out = [0f32; 8];
        a.iter().map(|v| {
            _mm256_storeu_ps(out.as_mut_ptr(), *v);
            out[0]
        }).sum()
    }
}

fn main() {
    #[cfg(target_arch = "x86_64")]
    {
        let iters = 10_000_000u64;
        let hw = gonio::simd::hardware_level();
        for (width, lanes) in [("ymm", 8usize), ("zmm", 16)] {
            if (width == "zmm" && hw < gonio::simd::Level::Avx512) || hw < gonio::simd::Level::Avx2 {
                continue;
            }
            for (name, op) in [("div", 0u32), ("sqrt", 1), ("mul", 2)] {
                let t = std::time::Instant::now();
                // SAFETY: the level check above guarantees the instruction set.
                let s = unsafe { if width == "zmm" { x86::zmm(op, iters) } else { x86::ymm(op, iters) } };
                let ns = t.elapsed().as_secs_f64() * 1e9 / (iters * 8) as f64;
                println!("{name:>4} {width}: {ns:6.3} ns per instruction, {:6.3} ns per lane   (checksum {s:.1})", ns / lanes as f64);
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    println!("x86-64 only");
}
