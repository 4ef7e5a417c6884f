//! # `merl`: a MERL BRDF database file (`.binary`)
//!
//! Isotropic BRDFs measured by Matusik, Pfister, Brand & McMillan 2003
//! ("A Data-Driven Reflectance Model", ACM TOG 22(3)), tabulated over
//! Rusinkiewicz's half/difference angles: 90 θh bins with square-root
//! spacing (bin i starts at θh = (i/90)² · π/2, so the specular peak is
//! resolved finely), 90 θd bins linear over [0, π/2) and 180 φd bins
//! linear over [0, π), φd < 0 folded to φd + π by reciprocity.
//!
//! File: three little-endian int32 dimensions (90, 90, 180), then
//! 3 × 1,458,000 float64 in planar R, G, B blocks, scaled by
//! (1/1500, 1.15/1500, 1.66/1500); a negative value marks a bin below the
//! horizon (no data). Index = iφd + 180 (iθd + 90 iθh).
//!
//! Unlike the reference reader (nearest bin), evaluation interpolates
//! trilinearly between the bin nodes (node i at the start of bin i; φd
//! periodic with period π), skipping below-horizon nodes and renormalizing
//! the weights of the others. Sampling is cosine-weighted (the table is
//! not importance sampled). One-sided, glossy reflection.
//!
//! Parameters: `filename` (file, required).
//!
//! Reference: W. Matusik et al. 2003; S. Rusinkiewicz 1998.

use crate::bsdf::{Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::{from_half_diff_angles, Vec3};
use crate::params::{ParamDecl, Params};
use crate::sampling::cosine_hemisphere;
use crate::simd::{math, Dirs, Mask, Rgbs, SampleLanes, LANES};
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};
use std::io::Read;
use std::path::Path;
use std::sync::Arc;

pub const RES_THETA_H: usize = 90;
pub const RES_THETA_D: usize = 90;
pub const RES_PHI_D: usize = 180;
pub const N: usize = RES_THETA_H * RES_THETA_D * RES_PHI_D;
/// Size of a MERL file: 12 header bytes and 3 planes of float64.
pub const FILE_BYTES: u64 = 12 + 3 * 8 * N as u64;
pub const SCALE: [f64; 3] = [1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0];

pub static PARAMS: &[ParamDecl] = &[ParamDecl::file("filename", "MERL BRDF file (.binary, 90 x 90 x 180 half/difference bins)")];

pub static MODEL: Model = Model {
    name: "merl",
    summary: "measured isotropic BRDF of the MERL database (Matusik et al. 2003), interpolated",
    paper: "Matusik, Pfister, Brand, McMillan 2003, A Data-Driven Reflectance Model",
    params: PARAMS,
    anisotropic: false,
    plausible: false,
    mitsuba: false,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    Ok(Arc::new(Merl::open(&p.path("filename")?)?))
}

/// A MERL table: BRDF values (already scaled) per bin, R, G, B side by side
/// (a lookup's eight nodes then touch about four cache lines, not twelve);
/// negative = no data.
#[derive(Debug, Clone)]
pub struct Merl {
    rgb: Vec<[f32; 3]>,
    pub path: String,
}

/// Flat index of a bin.
#[inline]
pub fn index(i_th: usize, i_td: usize, i_pd: usize) -> usize {
    i_pd + RES_PHI_D * (i_td + RES_THETA_D * i_th)
}

/// The half/difference angles of node (i_th, i_td, i_pd).
#[inline]
pub fn node_angles(i_th: usize, i_td: usize, i_pd: usize) -> (f64, f64, f64) {
    let t = i_th as f64 / RES_THETA_H as f64;
    (t * t * FRAC_PI_2, i_td as f64 / RES_THETA_D as f64 * FRAC_PI_2, i_pd as f64 / RES_PHI_D as f64 * PI)
}

/// The direction pair (wi, wo) of every node, in file order, and whether both are above the horizon.
pub fn grid() -> Vec<(Vec3, Vec3, bool)> {
    (0..N)
        .into_par_iter()
        .map(|idx| {
            let i_pd = idx % RES_PHI_D;
            let i_td = (idx / RES_PHI_D) % RES_THETA_D;
            let i_th = idx / (RES_PHI_D * RES_THETA_D);
            let (th, td, pd) = node_angles(i_th, i_td, i_pd);
            let (wi, wo) = from_half_diff_angles(th, 0.0, td, pd);
            (wi, wo, wi.z > 0.0 && wo.z > 0.0)
        })
        .collect()
}

impl Merl {
    /// Read a `.binary` file; its size is checked against the header before anything large is allocated.
    pub fn open(path: &Path) -> Result<Merl> {
        let ferr = |r: String| Error::file(path, r);
        let (mut f, len) = crate::files::open(path).map_err(|e| ferr(format!("cannot read: {e}")))?;
        let mut head = [0u8; 12];
        if len < 12 {
            return Err(ferr(format!("not a MERL file: it ends at byte {len}, inside the 12-byte header (truncated?)")));
        }
        f.read_exact(&mut head).map_err(|e| ferr(format!("cannot read the header: {e}")))?;
        let dims: [i32; 3] = std::array::from_fn(|i| i32::from_le_bytes(head[4 * i..4 * i + 4].try_into().unwrap()));
        if let Some(k) = dims.iter().position(|&d| d <= 0) {
            return Err(ferr(format!("not a MERL file: the dimensions {dims:?} at bytes 0..12: dimension {k} at byte {} is {}, not positive (expected [90, 90, 180])", 4 * k, dims[k])));
        }
        // Positive int32s: their product fits in 128 bits.
        let prod: u128 = dims.iter().map(|&d| d as u128).product();
        let claimed = 12 + 24 * prod;
        if dims != [RES_THETA_H as i32, RES_THETA_D as i32, RES_PHI_D as i32] {
            return Err(ferr(format!(
                "not a MERL file: the dimensions at bytes 0..12 are {dims:?} (product {prod}, {claimed} bytes); expected [90, 90, 180] (product {N})"
            )));
        }
        if len != FILE_BYTES {
            return Err(ferr(format!(
                "the file ends at byte {len}, but dimensions {dims:?} need {FILE_BYTES} bytes ({})",
                if len < FILE_BYTES { "truncated" } else { "trailing data after the table" }
            )));
        }
        let mut raw = vec![0u8; 24 * N];
        f.read_exact(&mut raw).map_err(|e| ferr(format!("cannot read the data: {e}")))?;
        let mut rgb = vec![[0f32; 3]; N];
        for c in 0..3 {
            let plane = &raw[c * 8 * N..(c + 1) * 8 * N];
            for (i, b) in plane.chunks_exact(8).enumerate() {
                let x = f64::from_le_bytes(b.try_into().unwrap());
                if !x.is_finite() {
                    let (ip, it, ih) = (i % RES_PHI_D, (i / RES_PHI_D) % RES_THETA_D, i / (RES_PHI_D * RES_THETA_D));
                    return Err(ferr(format!(
                        "byte {}: non-finite value {x} in channel {} at bin (θh {ih}, θd {it}, φd {ip}); expected a finite number (negative: no data)",
                        12 + 8 * (c * N + i),
                        ["R", "G", "B"][c]
                    )));
                }
                let v = x * SCALE[c];
                if v > super::MAX_MEASURED_VALUE {
                    let (ip, it, ih) = (i % RES_PHI_D, (i / RES_PHI_D) % RES_THETA_D, i / (RES_PHI_D * RES_THETA_D));
                    return Err(ferr(format!(
                        "byte {}: value {x:e} in channel {} at bin (θh {ih}, θd {it}, φd {ip}) gives a BRDF value of {v:e}, above the limit of {:e} (corrupted data)",
                        12 + 8 * (c * N + i),
                        ["R", "G", "B"][c],
                        super::MAX_MEASURED_VALUE
                    )));
                }
                rgb[i][c] = if x < 0.0 { -1.0 } else { v as f32 };
            }
        }
        Ok(Merl { rgb, path: path.display().to_string() })
    }

    /// Table from BRDF values (planar R, G, B; negative = below the horizon).
    pub fn from_values(data: [Vec<f32>; 3]) -> Result<Merl> {
        if data.iter().any(|p| p.len() != N) {
            return Err(Error::Invalid(format!("a MERL table needs 3 planes of {N} values")));
        }
        Ok(Merl { rgb: (0..N).map(|i| [data[0][i], data[1][i], data[2][i]]).collect(), path: String::new() })
    }

    /// The values of every bin in file order (R, G, B; negative = no data).
    pub fn values(&self) -> &[[f32; 3]] {
        &self.rgb
    }

    /// The values as planar R, G, B (the file's layout).
    pub fn planes(&self) -> [Vec<f32>; 3] {
        std::array::from_fn(|c| self.rgb.iter().map(|v| v[c]).collect())
    }

    /// The BRDF at (wi, wo): trilinear interpolation between the nodes,
    /// 0 unless both directions are above the horizon. The scalar path is
    /// the one-lane instance of the chunk kernels' formulas.
    pub fn lookup(&self, wi: Vec3, wo: Vec3) -> Rgb {
        let (x, ok) = coords(wi, wo, 1.0);
        lookup(self.table(), x, ok)
    }

    /// The values as one flat array, R, G, B side by side per bin.
    #[inline(always)]
    fn table(&self) -> &[f32; 3 * N] {
        self.rgb.as_flattened().try_into().expect("a MERL table holds N bins")
    }

    /// Write this table as a `.binary` file (temporary file, then rename).
    pub fn write(&self, path: &Path) -> Result<()> {
        write_values(path, &self.planes())
    }
}

/// Write BRDF values (planar R, G, B, length N each; negative = no data) as a MERL file.
pub fn write_values(path: &Path, data: &[Vec<f32>; 3]) -> Result<()> {
    if data.iter().any(|p| p.len() != N) {
        return Err(Error::file(path, format!("a MERL table needs 3 planes of {N} values")));
    }
    for (c, p) in data.iter().enumerate() {
        if let Some(i) = p.iter().position(|x| !x.is_finite()) {
            return Err(Error::file(path, format!("cannot write a non-finite value ({}) in channel {c} at index {i}", p[i])));
        }
        if let Some(i) = p.iter().position(|&x| x as f64 > super::MAX_MEASURED_VALUE) {
            return Err(Error::file(path, format!("cannot write {:e} in channel {c} at index {i}: above the limit of {:e} a reader accepts", p[i], super::MAX_MEASURED_VALUE)));
        }
    }
    let mut buf = Vec::with_capacity(FILE_BYTES as usize);
    for d in [RES_THETA_H, RES_THETA_D, RES_PHI_D] {
        buf.extend_from_slice(&(d as i32).to_le_bytes());
    }
    for c in 0..3 {
        for &x in &data[c] {
            let v = if x < 0.0 { -1.0 } else { x as f64 / SCALE[c] };
            buf.extend_from_slice(&v.to_le_bytes());
        }
    }
    atomic_write(path, &buf)
}

/// Write `bytes` to a temporary file beside `path`, then rename it into place.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::files::write_bytes(path, bytes).map_err(|e| Error::file(path, format!("cannot write: {e}")))
}

/// Evaluate any BSDF on the MERL grid (the table a MERL file of it holds).
pub fn tabulate(bsdf: &dyn Bsdf) -> Merl {
    let ctx = Context::default();
    let vals: Vec<[f32; 3]> = grid()
        .into_par_iter()
        .map(|(wi, wo, ok)| {
            if !ok {
                return [-1.0; 3];
            }
            let f = bsdf.eval(&ctx, wi, wo);
            if f.is_finite() {
                f.max(Rgb::ZERO).to_array()
            } else {
                [0.0; 3]
            }
        })
        .collect();
    Merl { rgb: vals, path: String::new() }
}

/// Export any BSDF to a MERL file.
pub fn export(bsdf: &dyn Bsdf, path: &Path) -> Result<()> {
    tabulate(bsdf).write(path)
}

impl Bsdf for Merl {
    fn flags(&self) -> Lobe {
        Lobe::GLOSSY_REFLECTION
    }

    fn eval(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        self.lookup(wi, wo)
    }

    fn pdf(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        cosine_pdf(wi, wo, 1.0)
    }

    fn sample(&self, _ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        let (wi, pdf, ok) = cosine_sample(wo, u.y, u.z, 1.0);
        let (x, above) = coords(wi, wo, 1.0);
        let weight = weight(lookup(self.table(), x, above), wi, pdf);
        ok.then_some(Sample { wi, weight, pdf, lobe: Lobe::GLOSSY_REFLECTION, eta: 1.0 })
    }

    fn eval_chunk(&self, _ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut Rgbs) {
        let mut c = Coords::default();
        crate::simd_dispatch!(coords_lanes(wi, wo, valid, &mut c));
        crate::simd_dispatch!(lookup_lanes(self.table(), &c, out));
    }

    fn pdf_chunk(&self, _ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut [f32; LANES]) {
        crate::simd_dispatch!(cosine_pdf_lanes(wi, wo, valid, out))
    }

    fn sample_chunk(&self, _ctx: &Context, wo: &Dirs, u: &Dirs, valid: &Mask, _n: usize, out: &mut SampleLanes) {
        crate::simd_dispatch!(cosine_sample_lanes(wo, u, valid, out));
        let mut c = Coords::default();
        let mut f = Rgbs::default();
        crate::simd_dispatch!(coords_lanes(&out.wi, wo, valid, &mut c));
        crate::simd_dispatch!(lookup_lanes(self.table(), &c, &mut f));
        crate::simd_dispatch!(weight_lanes(&f, out));
    }
}

// The model's formulas per pair (half/difference angles without rotations
// by angle: the frame of h is built from its components; the eight nodes'
// values gathered), branch-free, for the scalar path and, called per lane,
// for the chunk kernels. A chunk runs them as stages (coordinates, lookup,
// weights), each dispatched on its own.

/// Rusinkiewicz's half/difference angles of (wi, wo) as table coordinates
/// (xh, xd, xp) in node units, and whether both directions are above the horizon.
#[inline(always)]
fn coords(wi: Vec3, wo: Vec3, valid: f32) -> ([f32; 3], bool) {
    use std::f32::consts::{FRAC_PI_2, PI};
    let h = wi + wo;
    let l = h.length();
    let inv_l = if l > 0.0 { 1.0 / l } else { 0.0 };
    let (hx, hy, hz) = (h.x * inv_l, h.y * inv_l, h.z * inv_l);
    // sin θh and cos θh; θh by atan2, which keeps its precision near the pole (acos does not).
    let st = (hx * hx + hy * hy).sqrt();
    let theta_h = math::atan2(st, hz);
    let inv_st = if st > 0.0 { 1.0 / st } else { 0.0 };
    let (cp, sp) = if st > 0.0 { (hx * inv_st, hy * inv_st) } else { (1.0, 0.0) };
    // wi rotated by −φh about z, then by −θh about y.
    let x1 = cp * wi.x + sp * wi.y;
    let y1 = cp * wi.y - sp * wi.x;
    let x2 = hz * x1 - st * wi.z;
    let z2 = st * x1 + hz * wi.z;
    let theta_d = math::atan2((x2 * x2 + y1 * y1).sqrt(), z2);
    let phi_d = math::atan2(y1, x2);
    // φd < 0 folds to φd + π (reciprocity).
    let phi_d = if phi_d < 0.0 { phi_d + PI } else { phi_d };
    let x = [
        ((theta_h / FRAC_PI_2).max(0.0).sqrt() * RES_THETA_H as f32).clamp(0.0, (RES_THETA_H - 1) as f32),
        (theta_d / FRAC_PI_2 * RES_THETA_D as f32).clamp(0.0, (RES_THETA_D - 1) as f32),
        (phi_d / PI * RES_PHI_D as f32).clamp(0.0, RES_PHI_D as f32),
    ];
    (x, valid != 0.0 && wi.z > 0.0 && wo.z > 0.0)
}

/// Trilinear interpolation between the eight nodes around `x` (φd periodic),
/// skipping nodes without data and renormalizing the others' weights; 0
/// unless `ok` and some node has data.
#[inline(always)]
fn lookup(table: &[f32; 3 * N], x: [f32; 3], ok: bool) -> Rgb {
    let h0 = math::cell_index(x[0], RES_THETA_H as i32 - 1);
    let d0 = math::cell_index(x[1], RES_THETA_D as i32 - 1);
    let p0 = math::cell_index(x[2], RES_PHI_D as i32 - 1);
    let (th, td, tp) = (x[0] - h0 as f32, x[1] - d0 as f32, x[2] - p0 as f32);
    let h1 = (h0 + 1).min(RES_THETA_H as i32 - 1);
    let d1 = (d0 + 1).min(RES_THETA_D as i32 - 1);
    let p1 = if p0 + 1 == RES_PHI_D as i32 { 0 } else { p0 + 1 };
    let (mut r, mut g, mut b, mut wsum) = (0f32, 0f32, 0f32, 0f32);
    for (ih, wh) in [(h0, 1.0 - th), (h1, th)] {
        for (id, wd) in [(d0, 1.0 - td), (d1, td)] {
            let row = RES_PHI_D as i32 * (id + RES_THETA_D as i32 * ih);
            for (ip, wp) in [(p0, 1.0 - tp), (p1, tp)] {
                let k = 3 * (row + ip) as usize;
                // SAFETY: h, d, p are clamped into the grid, so k + 2 < 3 N.
                let v = unsafe { [*table.get_unchecked(k), *table.get_unchecked(k + 1), *table.get_unchecked(k + 2)] };
                let w = if v[0] < 0.0 || v[1] < 0.0 || v[2] < 0.0 { 0.0 } else { wh * wd * wp };
                r += w * v[0].max(0.0);
                g += w * v[1].max(0.0);
                b += w * v[2].max(0.0);
                wsum += w;
            }
        }
    }
    let inv = if ok && wsum > 1e-12 { 1.0 / wsum } else { 0.0 };
    Rgb::new(r * inv, g * inv, b * inv)
}

/// Cosine-weighted density where both directions are above the horizon.
#[inline(always)]
fn cosine_pdf(wi: Vec3, wo: Vec3, valid: f32) -> f32 {
    let ok = valid != 0.0 && wi.z > 0.0 && wo.z > 0.0;
    if ok {
        wi.z * std::f32::consts::FRAC_1_PI
    } else {
        0.0
    }
}

/// A cosine-weighted direction for the uniforms (u1, u2), its density, and
/// whether it was drawn (wo above the horizon); the weight follows from the lookup.
#[inline(always)]
fn cosine_sample(wo: Vec3, u1: f32, u2: f32, valid: f32) -> (Vec3, f32, bool) {
    let (x, y, z) = cosine_hemisphere(u1, u2);
    let pdf = std::f32::consts::FRAC_1_PI * z;
    let ok = valid != 0.0 && wo.z > 0.0 && pdf > 0.0;
    (if ok { Vec3::new(x, y, z) } else { Vec3::ZERO }, if ok { pdf } else { 0.0 }, ok)
}

/// weight = f · cos θi / pdf (0 where nothing was drawn).
#[inline(always)]
fn weight(f: Rgb, wi: Vec3, pdf: f32) -> Rgb {
    let k = if pdf > 0.0 { wi.z / pdf } else { 0.0 };
    f * k
}

/// Table coordinates of a chunk's queries, and whether each lane is above the horizon on both sides.
#[repr(C, align(64))]
struct Coords {
    xh: [f32; LANES],
    xd: [f32; LANES],
    xp: [f32; LANES],
    ok: Mask,
}

impl Default for Coords {
    fn default() -> Coords {
        Coords { xh: [0.0; LANES], xd: [0.0; LANES], xp: [0.0; LANES], ok: [0.0; LANES] }
    }
}

#[inline(always)]
fn coords_lanes(wi: &Dirs, wo: &Dirs, valid: &Mask, c: &mut Coords) {
    for i in 0..LANES {
        let (x, ok) = coords(wi.get(i), wo.get(i), valid[i]);
        (c.xh[i], c.xd[i], c.xp[i]) = (x[0], x[1], x[2]);
        c.ok[i] = if ok { 1.0 } else { 0.0 };
    }
}

#[inline(always)]
fn lookup_lanes(table: &[f32; 3 * N], c: &Coords, out: &mut Rgbs) {
    for i in 0..LANES {
        out.set(i, lookup(table, [c.xh[i], c.xd[i], c.xp[i]], c.ok[i] != 0.0));
    }
}

#[inline(always)]
fn cosine_pdf_lanes(wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut [f32; LANES]) {
    for i in 0..LANES {
        out[i] = cosine_pdf(wi.get(i), wo.get(i), valid[i]);
    }
}

#[inline(always)]
fn cosine_sample_lanes(wo: &Dirs, u: &Dirs, valid: &Mask, out: &mut SampleLanes) {
    for i in 0..LANES {
        let (wi, pdf, ok) = cosine_sample(wo.get(i), u.y[i], u.z[i], valid[i]);
        out.wi.set(i, wi);
        out.pdf[i] = pdf;
        out.lobe[i] = if ok { Lobe::GLOSSY_REFLECTION.0 } else { 0 };
        out.eta[i] = 1.0;
    }
}

#[inline(always)]
fn weight_lanes(f: &Rgbs, out: &mut SampleLanes) {
    for i in 0..LANES {
        out.weight.set(i, weight(f.get(i), out.wi.get(i), out.pdf[i]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::diffuse::Diffuse;

    #[test]
    fn round_trip_and_interpolation() {
        let dir = std::env::temp_dir().join(format!("gonio_merl_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // A table that is linear in the node coordinates: interpolation reproduces it between nodes.
        let mut planes = tabulate(&Diffuse::new(Rgb::new(0.2, 0.4, 0.6))).planes();
        for i in 0..N {
            if planes[0][i] >= 0.0 {
                let i_th = i / (RES_PHI_D * RES_THETA_D);
                planes[0][i] = 0.01 * i_th as f32 + 0.1;
            }
        }
        let m = Merl::from_values(planes).unwrap();
        let p = dir.join("t.binary");
        m.write(&p).unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().len(), FILE_BYTES);
        let r = Merl::open(&p).unwrap();
        for c in 0..3 {
            for i in (0..N).step_by(997) {
                let (a, b) = (r.values()[i][c], m.values()[i][c]);
                assert!((a - b).abs() <= 1e-6 * b.abs().max(1.0));
            }
        }
        // Between θh nodes 10 and 11, at θd = 20 nodes, φd = 30 nodes: linear in the θh node coordinate.
        let xh = 10.25f64;
        let th = (xh / 90.0).powi(2) * FRAC_PI_2;
        let (wi, wo) = from_half_diff_angles(th, 0.3, 20.0 / 90.0 * FRAC_PI_2, 30.0 / 180.0 * PI);
        let f = r.lookup(wi, wo);
        assert!((f.x - (0.01 * 10.25 + 0.1) as f32).abs() < 1e-4, "{f}");
        assert!((f.y - 0.4 / std::f32::consts::PI).abs() < 1e-5);
        std::fs::remove_dir_all(&dir).ok();
    }
}
