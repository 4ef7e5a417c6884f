//! Tabulated BTFs (and BRDFs, a BTF of one texel) and gonio's `.gbtf` file.
//!
//! A table holds f(texel, wi, wo) in sr⁻¹ (RGB, without the cosine) for
//! `nu × nv` texels, `ni × ni` incident bins and `no × no` outgoing bins of
//! [`Grid`] (equal projected solid angle). Incident values are measured at
//! the bin centres, outgoing values are bin averages; evaluation is
//! bilinear over bin centres in both, nearest texel.
//!
//! File format, version 1, all little-endian:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `GONIOBTF` |
//! | 8 | 4 | u32 version = 1 |
//! | 12 | 4 × 4 | u32 nu, nv, ni, no (each ≥ 1; ni, no ≤ 256; nu, nv ≤ 4096) |
//! | 28 | 4 | u32 channels = 3 |
//! | 32 | 4 | u32 length L of the description |
//! | 36 | L | description, UTF-8 (JSON: how the table was made) |
//! | 36 + L | 4 · nu·nv·ni²·no²·3 | f32 values, index ((t · ni² + i) · no² + o) · 3 + c, t = tv · nu + tu, bins iv · n + iu |
//!
//! The reader checks every size against the file's length before it
//! allocates, and rejects negative or non-finite values; the writer writes
//! a temporary file next to the target and renames it.

use super::grid::Grid;
use super::heightfield::HeightField;
use super::simulate::{simulate_texels, Facet, Settings};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::Vec3;
use std::path::Path;

pub const MAGIC: &[u8; 8] = b"GONIOBTF";
pub const VERSION: u32 = 1;
const HEADER: usize = 36;

#[derive(Clone, Debug, PartialEq)]
pub struct BtfTable {
    pub nu: usize,
    pub nv: usize,
    pub ni: usize,
    pub no: usize,
    pub data: Vec<f32>,
    pub description: String,
}

impl BtfTable {
    pub fn zeros(nu: usize, nv: usize, ni: usize, no: usize) -> BtfTable {
        BtfTable { nu, nv, ni, no, data: vec![0.0; nu * nv * ni * ni * no * no * 3], description: String::new() }
    }
    pub fn texels(&self) -> usize {
        self.nu * self.nv
    }
    pub fn grid_in(&self) -> Grid {
        Grid::new(self.ni)
    }
    pub fn grid_out(&self) -> Grid {
        Grid::new(self.no)
    }
    #[inline]
    pub fn index(&self, t: usize, i: usize, o: usize) -> usize {
        ((t * self.ni * self.ni + i) * self.no * self.no + o) * 3
    }
    #[inline]
    pub fn get(&self, t: usize, i: usize, o: usize) -> Rgb {
        let k = self.index(t, i, o);
        Rgb::new(self.data[k], self.data[k + 1], self.data[k + 2])
    }

    /// Texel of surface coordinates (u, v), wrapping (nearest texel).
    pub fn texel(&self, u: f32, v: f32) -> usize {
        let fu = u - u.floor();
        let fv = v - v.floor();
        let tu = ((fu * self.nu as f32) as usize).min(self.nu - 1);
        let tv = ((fv * self.nv as f32) as usize).min(self.nv - 1);
        tv * self.nu + tu
    }

    /// f(wi, wo) of texel `t`, bilinear in both directions; 0 below the horizon.
    pub fn eval(&self, t: usize, wi: Vec3, wo: Vec3) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Rgb::ZERO;
        }
        let (bi, bo) = (self.grid_in().bilinear(wi), self.grid_out().bilinear(wo));
        let mut f = Rgb::ZERO;
        for (i, wa) in bi {
            if wa == 0.0 {
                continue;
            }
            for (o, wb) in bo {
                if wb != 0.0 {
                    f += self.get(t, i, o) * (wa * wb);
                }
            }
        }
        f
    }

    /// The texel average: a BRDF table of one texel.
    pub fn average(&self) -> BtfTable {
        let per = self.ni * self.ni * self.no * self.no * 3;
        let mut out = BtfTable::zeros(1, 1, self.ni, self.no);
        let inv = 1.0 / self.texels() as f64;
        for k in 0..per {
            let s: f64 = (0..self.texels()).map(|t| self.data[t * per + k] as f64).sum();
            out.data[k] = (s * inv) as f32;
        }
        out.description = self.description.clone();
        out
    }

    /// Reciprocity by projection: f(i, o) ← ½ (f(i, o) + f(o, i)) per texel
    /// (needs ni = no; a measured BRDF is reciprocal, its histogram only up to noise).
    pub fn symmetrized(&self) -> Option<BtfTable> {
        if self.ni != self.no {
            return None;
        }
        let mut out = self.clone();
        let m = self.ni * self.ni;
        for t in 0..self.texels() {
            for i in 0..m {
                for o in 0..m {
                    let avg = (self.get(t, i, o) + self.get(t, o, i)) * 0.5;
                    let k = out.index(t, i, o);
                    out.data[k..k + 3].copy_from_slice(&avg.to_array());
                }
            }
        }
        Some(out)
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(HEADER + self.description.len() + self.data.len() * 4);
        b.extend_from_slice(MAGIC);
        for x in [VERSION, self.nu as u32, self.nv as u32, self.ni as u32, self.no as u32, 3, self.description.len() as u32] {
            b.extend_from_slice(&x.to_le_bytes());
        }
        b.extend_from_slice(self.description.as_bytes());
        for x in &self.data {
            b.extend_from_slice(&x.to_le_bytes());
        }
        b
    }

    /// Write to `path` (temporary file, then rename).
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::files::write_bytes(path, &self.to_bytes()).map_err(|e| Error::file(path, format!("cannot write: {e}")))
    }

    pub fn read(path: &Path) -> Result<BtfTable> {
        let bytes = crate::files::read(path, crate::files::MAX_FILE_BYTES).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
        Self::from_bytes(&bytes).map_err(|r| Error::file(path, r))
    }

    /// Parse a `.gbtf` image; the error is the reason (without the file name).
    pub fn from_bytes(b: &[u8]) -> std::result::Result<BtfTable, String> {
        if b.len() < HEADER {
            return Err(format!("not a gonio BTF file: it ends at byte {}, inside the {HEADER}-byte header (truncated?)", b.len()));
        }
        if &b[0..8] != MAGIC {
            return Err("not a gonio BTF file: bytes 0..8 are not the magic 'GONIOBTF'".into());
        }
        let u = |k: usize| u32::from_le_bytes(b[8 + 4 * k..12 + 4 * k].try_into().unwrap()) as usize;
        let (version, nu, nv, ni, no, ch, dl) = (u(0), u(1), u(2), u(3), u(4), u(5), u(6));
        if version != VERSION as usize {
            return Err(format!("byte 8: unsupported gonio BTF version {version} (expected {VERSION})"));
        }
        for (k, (name, v, max)) in [("nu", nu, 4096), ("nv", nv, 4096), ("ni", ni, 256), ("no", no, 256)].into_iter().enumerate() {
            if v == 0 || v > max {
                return Err(format!("byte {}: header field {name} = {v}; expected 1 to {max}", 12 + 4 * k));
            }
        }
        if ch != 3 {
            return Err(format!("byte 28: the header says {ch} channels; expected 3 (RGB)"));
        }
        let values = nu
            .checked_mul(nv)
            .and_then(|x| x.checked_mul(ni * ni))
            .and_then(|x| x.checked_mul(no * no))
            .and_then(|x| x.checked_mul(3))
            .ok_or("the header sizes at bytes 12..28 overflow")?;
        let expected = values.checked_mul(4).and_then(|x| x.checked_add(HEADER + dl)).ok_or("the description length at byte 32 overflows")?;
        if b.len() != expected {
            return Err(format!(
                "the file ends at byte {} but its header (nu={nu}, nv={nv}, ni={ni}, no={no}, description {dl} bytes) needs {expected} bytes{}",
                b.len(),
                if b.len() < expected { " (truncated?)" } else { " (trailing data)" }
            ));
        }
        let description = std::str::from_utf8(&b[HEADER..HEADER + dl]).map_err(|e| format!("byte {}: the description is not UTF-8", HEADER + e.valid_up_to()))?.to_string();
        let body = &b[HEADER + dl..];
        let mut data = Vec::with_capacity(values);
        for (k, c) in body.chunks_exact(4).enumerate() {
            let x = f32::from_le_bytes(c.try_into().unwrap());
            if !(x.is_finite() && x >= 0.0 && x as f64 <= crate::measured::MAX_MEASURED_VALUE) {
                return Err(format!("byte {}: value {k} is {x}; expected a finite BRDF value ≥ 0 and ≤ {:e} (the limit)", HEADER + dl + 4 * k, crate::measured::MAX_MEASURED_VALUE));
            }
            data.push(x);
        }
        Ok(BtfTable { nu, nv, ni, no, data, description })
    }
}

/// Measure a BTF: for each incident bin centre of an `ni × ni` grid, shoot
/// `settings.rays` rays onto the tile; exits go to `nu × nv` texels and
/// `no × no` outgoing bins. Single and multiple scattering are summed.
pub fn measure(hf: &HeightField, facet: &Facet, ni: usize, no: usize, nu: usize, nv: usize, settings: Settings) -> BtfTable {
    let mut t = BtfTable::zeros(nu, nv, ni, no);
    let gi = Grid::new(ni);
    for i in 0..gi.cells() {
        let wi = gi.center(i);
        let s = Settings { seed: settings.seed.wrapping_add(i as u64 * 7919), ..settings };
        let hs = simulate_texels(hf, facet, wi, Grid::new(no), nu, nv, s);
        for (tex, h) in hs.iter().enumerate() {
            let (fs, fm) = h.brdf();
            for o in 0..no * no {
                let k = t.index(tex, i, o);
                for c in 0..3 {
                    t.data[k + c] = fs[o][c] + fm[o][c];
                }
            }
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_corruption() {
        let mut t = BtfTable::zeros(2, 3, 2, 4);
        for (k, x) in t.data.iter_mut().enumerate() {
            *x = k as f32 * 0.5;
        }
        t.description = "{\"test\": true}".into();
        let b = t.to_bytes();
        assert_eq!(BtfTable::from_bytes(&b).unwrap(), t);
        assert!(BtfTable::from_bytes(&b[..b.len() - 1]).unwrap_err().contains("truncated"));
        let mut bad = b.clone();
        bad[0] = b'X';
        assert!(BtfTable::from_bytes(&bad).unwrap_err().contains("magic"));
        let mut huge = b.clone();
        huge[12..16].copy_from_slice(&4000u32.to_le_bytes());
        assert!(BtfTable::from_bytes(&huge).unwrap_err().contains("needs"));
        let mut neg = b.clone();
        let n = neg.len();
        neg[n - 4..].copy_from_slice(&(-1.0f32).to_le_bytes());
        assert!(BtfTable::from_bytes(&neg).unwrap_err().contains("≥ 0"));
    }
}
