//! Interleaved (N, 3) rows to and from a chunk's separate x, y, z arrays.
//!
//! LLVM compiles the plain stride-3 loops to one scalar move per element
//! (about a third of a roughconductor batch went there). With AVX-512 a full
//! chunk of 16 rows is three loads and two two-source permutes per output
//! array (`vpermt2ps`); with AVX2, 8 rows are three loads, three lane
//! permutes and two blends per output array. Partial chunks (the tail of a
//! batch) take the scalar loop.
//!
//! Stores can be streaming (non-temporal: `vmovntps`, no read for ownership,
//! the lines bypass the caches) where a batch is too large for the caches
//! anyway: see `batch`'s choice. They need a 64-byte (AVX-512) or 32-byte
//! (AVX2) aligned destination and fall back to ordinary stores otherwise;
//! the caller issues [`store_fence`] before the data is handed on.

use super::{Dirs, Level, LANES};

/// `d.x[i], d.y[i], d.z[i] = src[i]` for i < src.len() (≤ LANES); lanes beyond are left as they are.
#[inline]
pub fn load3(src: &[[f32; 3]], d: &mut Dirs) {
    debug_assert!(src.len() <= LANES);
    #[cfg(target_arch = "x86_64")]
    if src.len() == LANES {
        match super::level() {
            // SAFETY: the level is only set where the processor has its features.
            Level::Avx512 => return unsafe { x86::load3_avx512(src, d) },
            Level::Avx2 => return unsafe { x86::load3_avx2(src, d) },
            Level::Portable => {}
        }
    }
    for (i, v) in src.iter().enumerate() {
        d.x[i] = v[0];
        d.y[i] = v[1];
        d.z[i] = v[2];
    }
}

/// `o[i] = (d.x[i], d.y[i], d.z[i])` for i < o.len() (≤ LANES); `stream`
/// asks for non-temporal stores (see the module doc).
#[inline]
pub fn store3(d: &Dirs, o: &mut [[f32; 3]], stream: bool) {
    debug_assert!(o.len() <= LANES);
    #[cfg(target_arch = "x86_64")]
    if o.len() == LANES {
        let p = o.as_ptr() as usize;
        match super::level() {
            // SAFETY: as in `load3`; streaming stores only where the alignment allows them.
            Level::Avx512 if stream && p.is_multiple_of(64) => return unsafe { x86::store3_avx512::<true>(d, o) },
            Level::Avx512 => return unsafe { x86::store3_avx512::<false>(d, o) },
            Level::Avx2 if stream && p.is_multiple_of(32) => return unsafe { x86::store3_avx2::<true>(d, o) },
            Level::Avx2 => return unsafe { x86::store3_avx2::<false>(d, o) },
            Level::Portable => {}
        }
    }
    for (i, v) in o.iter_mut().enumerate() {
        *v = [d.x[i], d.y[i], d.z[i]];
    }
}

/// `o[i] = v[i]` for i < o.len() (≤ LANES), for any 4-byte plain value
/// (f32, u32); `stream` as in [`store3`].
#[inline]
pub fn store1<T: Copy>(v: &[T; LANES], o: &mut [T], stream: bool) {
    const { assert!(std::mem::size_of::<T>() == 4) };
    debug_assert!(o.len() <= LANES);
    #[cfg(target_arch = "x86_64")]
    if o.len() == LANES {
        let (src, dst, p) = (v.as_ptr() as *const f32, o.as_mut_ptr() as *mut f32, o.as_ptr() as usize);
        // SAFETY: as in `store3`; T is 4 bytes, so LANES of them are LANES floats' bytes.
        // (An ordinary copy of 256 bytes compiles to a memmove call, which showed in profiles.)
        match super::level() {
            Level::Avx512 if stream && p % 64 == 0 => return unsafe { x86::store1_avx512::<true>(src, dst) },
            Level::Avx512 => return unsafe { x86::store1_avx512::<false>(src, dst) },
            Level::Avx2 if stream && p % 32 == 0 => return unsafe { x86::store1_avx2::<true>(src, dst) },
            Level::Avx2 => return unsafe { x86::store1_avx2::<false>(src, dst) },
            Level::Portable => {}
        }
    }
    let n = o.len();
    o.copy_from_slice(&v[..n]);
}

/// `d[i] = src[i]` for i < src.len() (≤ LANES), the rest 0: one column of a
/// structure-of-arrays input.
#[inline]
pub fn load1(src: &[f32], d: &mut [f32; LANES]) {
    debug_assert!(src.len() <= LANES);
    match <&[f32; LANES]>::try_from(src) {
        Ok(full) => store1(full, d, false),
        Err(_) => {
            d[..src.len()].copy_from_slice(src);
            d[src.len()..].fill(0.0);
        }
    }
}

/// Order earlier streaming stores before later stores (and before another
/// thread reads them): `sfence` after a run of [`store3`]/[`store1`] with `stream`.
#[inline]
pub fn store_fence() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: sfence is part of SSE, which x86-64 always has.
    unsafe {
        std::arch::x86_64::_mm_sfence()
    };
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Dirs, LANES};
    use std::arch::x86_64::*;

    /// Component `c` of rows 0..15 held in a (floats 0..15), b (16..31), c (32..47):
    /// row k's element is 3k + c. The first permute takes a ∪ b (3k + c < 32), the
    /// second keeps those (index k) and takes the rest from the third vector.
    const fn gather(c: i32, second: bool) -> [i32; 16] {
        let mut f = [0i32; 16];
        let mut k = 0;
        while k < 16 {
            let e = 3 * k as i32 + c;
            f[k] = match (second, e < 32) {
                (false, true) => e,
                (false, false) => 0,
                (true, true) => k as i32,
                (true, false) => 16 + e - 32,
            };
            k += 1;
        }
        f
    }

    /// Output vector `o` (floats 16·o .. 16·o + 15 of the interleaved rows): element m is
    /// row p = (16o + m) / 3, component (16o + m) % 3. The first permute takes x and y,
    /// the second keeps those (index m) and takes z.
    const fn scatter(o: i32, second: bool) -> [i32; 16] {
        let mut f = [0i32; 16];
        let mut m = 0;
        while m < 16 {
            let e = 16 * o + m as i32;
            let (p, c) = (e / 3, e % 3);
            f[m] = match (second, c) {
                (false, 0) => p,
                (false, 1) => 16 + p,
                (false, _) => 0,
                (true, 2) => 16 + p,
                (true, _) => m as i32,
            };
            m += 1;
        }
        f
    }

    const G1: [[i32; 16]; 3] = [gather(0, false), gather(1, false), gather(2, false)];
    const G2: [[i32; 16]; 3] = [gather(0, true), gather(1, true), gather(2, true)];
    const S1: [[i32; 16]; 3] = [scatter(0, false), scatter(1, false), scatter(2, false)];
    const S2: [[i32; 16]; 3] = [scatter(0, true), scatter(1, true), scatter(2, true)];

    #[inline(always)]
    unsafe fn idx(a: &[i32; 16]) -> __m512i {
        _mm512_loadu_si512(a.as_ptr() as *const __m512i)
    }

    #[target_feature(enable = "avx512f")]
    pub unsafe fn load3_avx512(src: &[[f32; 3]], d: &mut Dirs) {
        debug_assert!(src.len() == LANES);
        let p = src.as_ptr() as *const f32;
        let (g1, g2) = ([idx(&G1[0]), idx(&G1[1]), idx(&G1[2])], [idx(&G2[0]), idx(&G2[1]), idx(&G2[2])]);
        for blk in 0..LANES / 16 {
            let q = p.add(48 * blk);
            let (a, b, c) = (_mm512_loadu_ps(q), _mm512_loadu_ps(q.add(16)), _mm512_loadu_ps(q.add(32)));
            let x = _mm512_permutex2var_ps(_mm512_permutex2var_ps(a, g1[0], b), g2[0], c);
            let y = _mm512_permutex2var_ps(_mm512_permutex2var_ps(a, g1[1], b), g2[1], c);
            let z = _mm512_permutex2var_ps(_mm512_permutex2var_ps(a, g1[2], b), g2[2], c);
            _mm512_storeu_ps(d.x.as_mut_ptr().add(16 * blk), x);
            _mm512_storeu_ps(d.y.as_mut_ptr().add(16 * blk), y);
            _mm512_storeu_ps(d.z.as_mut_ptr().add(16 * blk), z);
        }
    }

    /// LANES floats from `v` to `o`; with `STREAM`, `o` must be 64-byte aligned.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn store1_avx512<const STREAM: bool>(v: *const f32, o: *mut f32) {
        for k in 0..LANES / 16 {
            let x = _mm512_loadu_ps(v.add(16 * k));
            if STREAM {
                _mm512_stream_ps(o.add(16 * k), x);
            } else {
                _mm512_storeu_ps(o.add(16 * k), x);
            }
        }
    }

    /// As `store1_avx512`, 32-byte alignment for `STREAM`.
    #[target_feature(enable = "avx")]
    pub unsafe fn store1_avx2<const STREAM: bool>(v: *const f32, o: *mut f32) {
        for k in 0..LANES / 8 {
            let x = _mm256_loadu_ps(v.add(8 * k));
            if STREAM {
                _mm256_stream_ps(o.add(8 * k), x);
            } else {
                _mm256_storeu_ps(o.add(8 * k), x);
            }
        }
    }

    /// With `STREAM`, `o` must be 64-byte aligned.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn store3_avx512<const STREAM: bool>(d: &Dirs, o: &mut [[f32; 3]]) {
        debug_assert!(o.len() == LANES);
        let p = o.as_mut_ptr() as *mut f32;
        let (s1, s2) = ([idx(&S1[0]), idx(&S1[1]), idx(&S1[2])], [idx(&S2[0]), idx(&S2[1]), idx(&S2[2])]);
        for blk in 0..LANES / 16 {
            let x = _mm512_loadu_ps(d.x.as_ptr().add(16 * blk));
            let y = _mm512_loadu_ps(d.y.as_ptr().add(16 * blk));
            let z = _mm512_loadu_ps(d.z.as_ptr().add(16 * blk));
            let q = p.add(48 * blk);
            for v in 0..3 {
                // Rows 16·blk + (16v + m) / 3 lie in this block's x, y, z at (16v + m) / 3.
                let r = _mm512_permutex2var_ps(_mm512_permutex2var_ps(x, s1[v], y), s2[v], z);
                if STREAM {
                    _mm512_stream_ps(q.add(16 * v), r);
                } else {
                    _mm512_storeu_ps(q.add(16 * v), r);
                }
            }
        }
    }

    /// AVX2: component c of rows 0..7 from a (floats 0..7), b (8..15), c (16..23).
    /// Row k's element 3k + c lies in vector (3k + c) / 8 at (3k + c) % 8: permute each vector so
    /// that its elements land at their row, then blend by which vector holds each row.
    const fn perm8(c: usize, v: usize) -> [i32; 8] {
        let mut f = [0i32; 8];
        let mut k = 0;
        while k < 8 {
            let e = 3 * k + c;
            f[k] = if e / 8 == v { (e % 8) as i32 } else { 0 };
            k += 1;
        }
        f
    }
    /// Blend mask bits: lanes whose element comes from vector v.
    const fn from8(c: usize, v: usize) -> i32 {
        let mut m = 0;
        let mut k = 0;
        while k < 8 {
            if (3 * k + c) / 8 == v {
                m |= 1 << k;
            }
            k += 1;
        }
        m
    }
    const P8: [[[i32; 8]; 3]; 3] = [
        [perm8(0, 0), perm8(0, 1), perm8(0, 2)],
        [perm8(1, 0), perm8(1, 1), perm8(1, 2)],
        [perm8(2, 0), perm8(2, 1), perm8(2, 2)],
    ];
    /// Interleaving: output vector v, element m is row (8v + m) / 3 component (8v + m) % 3.
    const fn iperm8(v: usize, c: usize) -> [i32; 8] {
        let mut f = [0i32; 8];
        let mut m = 0;
        while m < 8 {
            let e = 8 * v + m;
            f[m] = if e % 3 == c { (e / 3) as i32 } else { 0 };
            m += 1;
        }
        f
    }
    const fn ifrom8(v: usize, c: usize) -> i32 {
        let mut mask = 0;
        let mut m = 0;
        while m < 8 {
            if (8 * v + m) % 3 == c {
                mask |= 1 << m;
            }
            m += 1;
        }
        mask
    }
    const IP8: [[[i32; 8]; 3]; 3] = [
        [iperm8(0, 0), iperm8(0, 1), iperm8(0, 2)],
        [iperm8(1, 0), iperm8(1, 1), iperm8(1, 2)],
        [iperm8(2, 0), iperm8(2, 1), iperm8(2, 2)],
    ];

    #[inline(always)]
    unsafe fn idx8(a: &[i32; 8]) -> __m256i {
        _mm256_loadu_si256(a.as_ptr() as *const __m256i)
    }

    /// Blend masks (all bits set where the lane is taken from the second operand).
    const fn mask8(bits: i32) -> [i32; 8] {
        let mut f = [0i32; 8];
        let mut k = 0;
        while k < 8 {
            f[k] = if bits & (1 << k) != 0 { -1 } else { 0 };
            k += 1;
        }
        f
    }
    const M8: [[[i32; 8]; 2]; 3] = [
        [mask8(from8(0, 1)), mask8(from8(0, 2))],
        [mask8(from8(1, 1)), mask8(from8(1, 2))],
        [mask8(from8(2, 1)), mask8(from8(2, 2))],
    ];
    const IM8: [[[i32; 8]; 2]; 3] = [
        [mask8(ifrom8(0, 1)), mask8(ifrom8(0, 2))],
        [mask8(ifrom8(1, 1)), mask8(ifrom8(1, 2))],
        [mask8(ifrom8(2, 1)), mask8(ifrom8(2, 2))],
    ];

    #[inline(always)]
    unsafe fn blend(a: __m256, b: __m256, mask: &[i32; 8]) -> __m256 {
        _mm256_blendv_ps(a, b, _mm256_castsi256_ps(idx8(mask)))
    }

    #[target_feature(enable = "avx2")]
    pub unsafe fn load3_avx2(src: &[[f32; 3]], d: &mut Dirs) {
        debug_assert!(src.len() == LANES);
        let p = src.as_ptr() as *const f32;
        let outs = [d.x.as_mut_ptr(), d.y.as_mut_ptr(), d.z.as_mut_ptr()];
        for blk in 0..LANES / 8 {
            let q = p.add(24 * blk);
            let v = [_mm256_loadu_ps(q), _mm256_loadu_ps(q.add(8)), _mm256_loadu_ps(q.add(16))];
            for c in 0..3 {
                let t0 = _mm256_permutevar8x32_ps(v[0], idx8(&P8[c][0]));
                let t1 = _mm256_permutevar8x32_ps(v[1], idx8(&P8[c][1]));
                let t2 = _mm256_permutevar8x32_ps(v[2], idx8(&P8[c][2]));
                let r = blend(blend(t0, t1, &M8[c][0]), t2, &M8[c][1]);
                _mm256_storeu_ps(outs[c].add(8 * blk), r);
            }
        }
    }

    /// With `STREAM`, `o` must be 32-byte aligned.
    #[target_feature(enable = "avx2")]
    pub unsafe fn store3_avx2<const STREAM: bool>(d: &Dirs, o: &mut [[f32; 3]]) {
        debug_assert!(o.len() == LANES);
        let p = o.as_mut_ptr() as *mut f32;
        for blk in 0..LANES / 8 {
            let s = [_mm256_loadu_ps(d.x.as_ptr().add(8 * blk)), _mm256_loadu_ps(d.y.as_ptr().add(8 * blk)), _mm256_loadu_ps(d.z.as_ptr().add(8 * blk))];
            let q = p.add(24 * blk);
            for v in 0..3 {
                // Output vector v holds rows (8v .. 8v + 7) / 3 of this block: all within its 8 rows.
                let t0 = _mm256_permutevar8x32_ps(s[0], idx8(&IP8[v][0]));
                let t1 = _mm256_permutevar8x32_ps(s[1], idx8(&IP8[v][1]));
                let t2 = _mm256_permutevar8x32_ps(s[2], idx8(&IP8[v][2]));
                let r = blend(blend(t0, t1, &IM8[v][0]), t2, &IM8[v][1]);
                if STREAM {
                    _mm256_stream_ps(q.add(8 * v), r);
                } else {
                    _mm256_storeu_ps(q.add(8 * v), r);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn load_and_store_match_the_scalar_loops_at_every_level() {
        assert_eq!(std::mem::align_of::<Dirs>() % 64, 0);
        let rows: Vec<[f32; 3]> = (0..LANES).map(|i| [i as f32, 1000.0 + i as f32, -(i as f32) - 0.5]).collect();
        for level in [Level::Portable, Level::Avx2, Level::Avx512] {
            if level > super::super::hardware_level() {
                continue;
            }
            let prev = super::super::level();
            super::super::set_level(level);
            for n in [LANES, LANES - 1, 1] {
                let mut d = Dirs::default();
                load3(&rows[..n], &mut d);
                for i in 0..n {
                    assert_eq!([d.x[i], d.y[i], d.z[i]], rows[i], "{level:?} n {n} row {i}");
                }
                for stream in [false, true] {
                    // A 64-byte aligned destination (the streaming path) and a misaligned one (its fallback).
                    #[derive(Clone, Copy)]
                    #[repr(C, align(64))]
                    struct Line([u32; 16]);
                    let mut buf = vec![Line([0; 16]); LANES + 1];
                    for shift in [0usize, 1] {
                        let floats: &mut [f32] = unsafe { std::slice::from_raw_parts_mut((buf.as_mut_ptr() as *mut f32).add(shift), 3 * n) };
                        let back: &mut [[f32; 3]] = unsafe { std::slice::from_raw_parts_mut(floats.as_mut_ptr() as *mut [f32; 3], n) };
                        back.fill([7.0; 3]);
                        store3(&d, back, stream);
                        store_fence();
                        assert_eq!(&back[..], &rows[..n], "{level:?} n {n} stream {stream} shift {shift}");
                        let mut one = vec![Line([0; 16]); LANES / 16 + 1];
                        let ones: &mut [u32] = unsafe { std::slice::from_raw_parts_mut((one.as_mut_ptr() as *mut u32).add(shift), n) };
                        let src: [u32; LANES] = std::array::from_fn(|i| 3 * i as u32 + 1);
                        store1(&src, ones, stream);
                        store_fence();
                        assert_eq!(ones, &src[..n], "{level:?} n {n} stream {stream} shift {shift}");
                    }
                }
            }
            super::super::set_level(prev);
        }
    }
}
