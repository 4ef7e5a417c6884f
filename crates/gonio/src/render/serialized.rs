//! Mitsuba's `serialized` mesh format: several zlib-compressed meshes in one
//! file, an offset table at the end. Per mesh: u16 magic 0x041C, u16 version
//! (3 or 4), then a zlib stream with u32 flags, (v4) a NUL-terminated name,
//! u64 vertex and triangle counts, positions, optional normals (flag 0x1),
//! uvs (0x2), colours (0x8), and u32 (or u64) indices; 0x1000 = single,
//! 0x2000 = double precision. The last u32 is the mesh count, preceded by
//! one offset per mesh (u64 in v4, u32 in v3).

use super::mesh::Mesh;
use crate::error::{Error, Result};
use crate::geometry::{Vec2, Vec3};
use std::io::Read;
use std::path::Path;

const MAGIC: u16 = 0x041C;

pub fn load(path: &Path, shape_index: usize) -> Result<Mesh> {
    let data = crate::files::read(path, crate::files::MAX_FILE_BYTES).map_err(|e| Error::file(path, format!("cannot read the serialized mesh: {e}")))?;
    parse(&data, shape_index, &path.display().to_string())
}

pub fn parse(data: &[u8], shape_index: usize, name: &str) -> Result<Mesh> {
    let bad = |m: String| Error::file(name, format!("malformed serialized mesh: {m}"));
    if data.len() < 8 || u16::from_le_bytes([data[0], data[1]]) != MAGIC {
        return Err(bad(format!("byte 0: expected the magic 0x041C, got {} (not a Mitsuba .serialized file?)", if data.len() < 2 { "the end of the file".into() } else { format!("0x{:04X}", u16::from_le_bytes([data[0], data[1]])) })));
    }
    let version = u16::from_le_bytes([data[2], data[3]]);
    if version != 3 && version != 4 {
        return Err(bad(format!("byte 2: unsupported version {version} (expected 3 or 4)")));
    }
    let count_at = data.len() - 4;
    let count = u32::from_le_bytes(data[count_at..].try_into().unwrap()) as usize;
    if shape_index >= count {
        return Err(bad(format!("shape_index {shape_index} is out of range: the mesh count at byte {count_at} (the last 4 bytes) says {count} meshes")));
    }
    let w: usize = if version == 4 { 8 } else { 4 };
    let table = w.checked_mul(count).and_then(|t| data.len().checked_sub(4 + t)).ok_or_else(|| {
        bad(format!("the mesh count {count} at byte {count_at} needs an offset table of {count} × {w} bytes before it, more than the {}-byte file holds", data.len()))
    })?;
    let off_at = |i: usize| -> usize {
        let b = &data[table + w * i..table + w * i + w];
        if w == 8 { u64::from_le_bytes(b.try_into().unwrap()) as usize } else { u32::from_le_bytes(b.try_into().unwrap()) as usize }
    };
    let start = off_at(shape_index);
    let end = if shape_index + 1 < count { off_at(shape_index + 1) } else { table };
    if start.checked_add(4).is_none_or(|s4| s4 > end) || end > data.len() {
        return Err(bad(format!(
            "the offset table at byte {} puts mesh {shape_index} at bytes {start}..{end}, outside the file's {} bytes before the table (corrupted?)",
            table + w * shape_index,
            table
        )));
    }
    let mut raw = vec![];
    // Bounded: a few compressed bytes must not inflate into gigabytes.
    const MAX_INFLATED: u64 = 1 << 30;
    let zstart = start + 4;
    flate2::read::ZlibDecoder::new(&data[zstart..end])
        .take(MAX_INFLATED + 1)
        .read_to_end(&mut raw)
        .map_err(|e| bad(format!("mesh {shape_index}: the zlib stream at bytes {zstart}..{end} is corrupted ({e}) after inflating {} bytes", raw.len())))?;
    if raw.len() as u64 > MAX_INFLATED {
        return Err(bad(format!("mesh {shape_index}: the zlib stream at byte {zstart} inflates to more than {MAX_INFLATED} bytes")));
    }
    let mut c = Cursor { b: &raw, p: 0 };
    // Offsets inside the inflated stream: the file offset of the compressed bytes does not map to them.
    let eof = |c: &Cursor, what: &str| bad(format!("mesh {shape_index} (zlib stream at byte {zstart}): it ends at byte {} of {} inflated bytes, where {what} was expected", c.p, raw.len()));
    let flags = c.u32().ok_or_else(|| eof(&c, "the u32 flags"))?;
    let mut mesh = Mesh::default();
    if version == 4 {
        let n = raw[c.p..].iter().position(|&x| x == 0).ok_or_else(|| eof(&c, "a NUL-terminated mesh name"))?;
        mesh.name = String::from_utf8_lossy(&raw[c.p..c.p + n]).into_owned();
        c.p += n + 1;
    }
    if mesh.name.is_empty() {
        mesh.name = format!("{name}#{shape_index}");
    }
    let counts_at = c.p;
    let nv = c.u64().ok_or_else(|| eof(&c, "the u64 vertex count"))? as usize;
    let nt = c.u64().ok_or_else(|| eof(&c, "the u64 triangle count"))? as usize;
    let double = flags & 0x2000 != 0;
    let real = if double { 8 } else { 4 };
    // Checked: the counts come from the file.
    let need = nv.checked_mul(3 * real).and_then(|v| nt.checked_mul(12).and_then(|t| v.checked_add(t)));
    if nv == 0 || nt == 0 || need.is_none_or(|n| n > raw.len()) {
        return Err(bad(format!(
            "mesh {shape_index} (zlib stream at byte {zstart}): byte {counts_at} of the inflated stream claims {nv} vertices and {nt} triangles; expected at least one of each, fitting in its {} bytes",
            raw.len()
        )));
    }
    let vec3s = |c: &mut Cursor| -> Option<Vec<Vec3>> { (0..nv).map(|_| Some(Vec3::new(c.real(double)?, c.real(double)?, c.real(double)?))).collect() };
    mesh.p = vec3s(&mut c).ok_or_else(|| eof(&c, "vertex positions"))?;
    if flags & 0x1 != 0 {
        let n = vec3s(&mut c).ok_or_else(|| eof(&c, "vertex normals"))?;
        if flags & 0x10 == 0 {
            mesh.n = n.into_iter().map(|n| n.normalize_or_zero()).collect();
        }
    }
    if flags & 0x2 != 0 {
        mesh.uv = (0..nv).map(|_| Some(Vec2::new(c.real(double)?, c.real(double)?))).collect::<Option<_>>().ok_or_else(|| eof(&c, "texture coordinates"))?;
    }
    if flags & 0x8 != 0 {
        vec3s(&mut c).ok_or_else(|| eof(&c, "vertex colours"))?; // not used
    }
    let wide = nv > u32::MAX as usize;
    mesh.tri = (0..nt)
        .map(|_| {
            let mut t = [0u32; 3];
            for x in &mut t {
                *x = if wide { c.u64()? as u32 } else { c.u32()? };
            }
            Some(t)
        })
        .collect::<Option<_>>()
        .ok_or_else(|| eof(&c, "triangle indices"))?;
    Ok(mesh)
}

struct Cursor<'a> {
    b: &'a [u8],
    p: usize,
}

impl Cursor<'_> {
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let s = self.b.get(self.p..self.p + N)?;
        self.p += N;
        s.try_into().ok()
    }
    fn u32(&mut self) -> Option<u32> {
        self.take::<4>().map(u32::from_le_bytes)
    }
    fn u64(&mut self) -> Option<u64> {
        self.take::<8>().map(u64::from_le_bytes)
    }
    fn real(&mut self, double: bool) -> Option<f32> {
        if double {
            self.take::<8>().map(|b| f64::from_le_bytes(b) as f32)
        } else {
            self.take::<4>().map(f32::from_le_bytes)
        }
    }
}
