//! Reader of Wenzel Jakob's `tensor_file` container, the format of the RGL
//! material database (Dupuy & Jakob 2018, "An Adaptive Parameterization for
//! Efficient Material Acquisition and Rendering").
//!
//! Layout (little endian): magic `tensor_file\0`, u8 major, u8 minor, u32
//! field count; per field: u16 name length, name, u16 ndim, u8 dtype,
//! u64 offset, u64 shape[ndim]; the data of each field at its offset.
//!
//! Every size in the header is checked against the real file size (and
//! `MAX_FILE_BYTES`) before anything is allocated, so a corrupted or hostile
//! header gives an error naming the file and the field, never a huge
//! allocation or a panic; every field's extent is checked against the others
//! (packed in header order, 8-byte aligned), so no corrupted offset reads
//! padding or another field as data.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Largest tensor file accepted (the largest RGL spectral anisotropic files are ~100 MB).
pub const MAX_FILE_BYTES: u64 = 1 << 30;

/// Element types (the numbering of Mitsuba's struct types).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DType {
    U8 = 1,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F16,
    F32,
    F64,
}

impl DType {
    fn from_u8(v: u8) -> Option<DType> {
        use DType::*;
        Some(match v {
            1 => U8,
            2 => I8,
            3 => U16,
            4 => I16,
            5 => U32,
            6 => I32,
            7 => U64,
            8 => I64,
            9 => F16,
            10 => F32,
            11 => F64,
            _ => return None,
        })
    }
    pub fn size(self) -> usize {
        use DType::*;
        match self {
            U8 | I8 => 1,
            U16 | I16 | F16 => 2,
            U32 | I32 | F32 => 4,
            U64 | I64 | F64 => 8,
        }
    }
    pub fn name(self) -> &'static str {
        use DType::*;
        match self {
            U8 => "uint8",
            I8 => "int8",
            U16 => "uint16",
            I16 => "int16",
            U32 => "uint32",
            I32 => "int32",
            U64 => "uint64",
            I64 => "int64",
            F16 => "float16",
            F32 => "float32",
            F64 => "float64",
        }
    }
}

/// One field's header.
#[derive(Clone, Debug)]
pub struct Field {
    pub name: String,
    pub dtype: DType,
    pub offset: usize,
    pub shape: Vec<usize>,
    /// Number of elements (product of the shape).
    pub len: usize,
}

/// A parsed tensor file: the bytes and the field headers.
#[derive(Clone, Debug)]
pub struct TensorFile {
    pub path: PathBuf,
    pub version: (u8, u8),
    pub fields: Vec<Field>,
    bytes: Vec<u8>,
}

struct Cursor<'a> {
    path: &'a Path,
    b: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        if self.b.len() - self.pos < n {
            return Err(Error::file(self.path, format!("truncated tensor file: the header ends inside {what} (at byte {} of {})", self.pos, self.b.len())));
        }
        let s = &self.b[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.take(1, what)?[0])
    }
    fn u16(&mut self, what: &str) -> Result<u16> {
        Ok(u16::from_le_bytes(self.take(2, what)?.try_into().unwrap()))
    }
    fn u32(&mut self, what: &str) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4, what)?.try_into().unwrap()))
    }
    fn u64(&mut self, what: &str) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8, what)?.try_into().unwrap()))
    }
}

/// The fields' data are packed in header order, each at the first multiple of
/// 8 bytes after the header or the previous field (the layout Mitsuba's and
/// gonio's writers produce and every RGL file has). Checked exactly: a
/// corrupted offset or shape would otherwise read padding, another field's
/// bytes or the header's as data (a 1-byte shift of `jacobian` into its padding
/// turned it off).
fn check_extents(path: &Path, fields: &[Field], header_end: usize) -> Result<()> {
    let mut end = header_end;
    let mut prev = "the header".to_string();
    for f in fields.iter().filter(|f| f.len > 0) {
        let expected = end.div_ceil(8) * 8;
        if f.offset != expected {
            return Err(Error::file(
                path,
                format!(
                    "corrupted tensor file: field '{}' claims its data at byte {}, but {prev} ends at byte {end}, so it must start at byte {expected} (8-byte aligned, fields packed in header order)",
                    f.name, f.offset
                ),
            ));
        }
        end = f.offset + f.len * f.dtype.size();
        prev = format!("field '{}'", f.name);
    }
    Ok(())
}

impl TensorFile {
    /// Read and parse `path`.
    pub fn open(path: impl AsRef<Path>) -> Result<TensorFile> {
        let path = path.as_ref();
        let bytes = crate::files::read(path, MAX_FILE_BYTES).map_err(|e| Error::file(path, format!("cannot read the tensor file: {e}")))?;
        TensorFile::parse(path, bytes)
    }

    /// Parse the bytes of a tensor file (`path` only names it in errors).
    pub fn parse(path: &Path, bytes: Vec<u8>) -> Result<TensorFile> {
        let mut c = Cursor { path, b: &bytes, pos: 0 };
        if bytes.len() < 18 {
            return Err(Error::file(path, format!("not a tensor file: only {} bytes (truncated?)", bytes.len())));
        }
        if c.take(12, "the magic")? != b"tensor_file\0" {
            return Err(Error::file(path, "not a tensor file: byte 0 does not start the magic 'tensor_file\\0'"));
        }
        let version = (c.u8("the version")?, c.u8("the version")?);
        if version.0 != 1 {
            return Err(Error::file(path, format!("byte 12: unknown tensor file version {}.{} (expected 1.x)", version.0, version.1)));
        }
        let n_fields = c.u32("the field count")? as usize;
        // A field header takes at least 2 + 2 + 1 + 8 bytes: a count beyond that is corruption.
        if n_fields > (bytes.len() - 18) / 13 {
            return Err(Error::file(path, format!("corrupted tensor file: the field count at byte 14 claims {n_fields} fields, more than {} bytes can hold", bytes.len())));
        }
        let mut fields = Vec::with_capacity(n_fields);
        for k in 0..n_fields {
            let header_at = c.pos;
            let what = format!("the header of field {k}");
            let nlen = c.u16(&what)? as usize;
            let name = String::from_utf8_lossy(c.take(nlen, &what)?).into_owned();
            let what = format!("the header of field '{name}' (from byte {header_at})");
            let ndim_at = c.pos;
            let ndim = c.u16(&what)? as usize;
            let dt = c.u8(&what)?;
            let dtype = DType::from_u8(dt)
                .ok_or_else(|| Error::file(path, format!("field '{name}': byte {}: unknown element type {dt} (expected 1 to 11, uint8 ... float64)", ndim_at + 2)))?;
            let offset = c.u64(&what)?;
            if ndim > 16 {
                return Err(Error::file(path, format!("field '{name}': byte {ndim_at}: {ndim} dimensions (expected at most 16; corrupted header?)")));
            }
            let mut shape = Vec::with_capacity(ndim);
            let mut len: u64 = 1;
            for _ in 0..ndim {
                let s = c.u64(&what)?;
                len = len.checked_mul(s).ok_or_else(|| Error::file(path, format!("field '{name}': byte {}: its shape overflows 64 bits (corrupted header)", c.pos - 8)))?;
                shape.push(s);
            }
            let nbytes = len.checked_mul(dtype.size() as u64);
            let end = nbytes.and_then(|n| n.checked_add(offset));
            match end {
                Some(e) if e <= bytes.len() as u64 => {}
                _ => {
                    return Err(Error::file(
                        path,
                        format!(
                            "field '{name}' (header at byte {header_at}) of shape {shape:?} ({}) claims {} bytes at offset {offset}, but the file has only {} bytes (truncated or corrupted)",
                            dtype.name(),
                            nbytes.map(|n| n.to_string()).unwrap_or_else(|| "more than 2^64".into()),
                            bytes.len()
                        ),
                    ))
                }
            }
            fields.push(Field { name, dtype, offset: offset as usize, shape: shape.iter().map(|&s| s as usize).collect(), len: len as usize });
        }
        check_extents(path, &fields, c.pos)?;
        Ok(TensorFile { path: path.to_path_buf(), version, fields, bytes })
    }

    pub fn has(&self, name: &str) -> bool {
        self.fields.iter().any(|f| f.name == name)
    }

    pub fn field(&self, name: &str) -> Result<&Field> {
        self.fields.iter().find(|f| f.name == name).ok_or_else(|| {
            let have: Vec<_> = self.fields.iter().take(12).map(|f| format!("'{}'", f.name)).collect();
            Error::file(&self.path, format!("field '{name}' is missing (not an RGL material file? its fields: {})", if have.is_empty() { "none".into() } else { have.join(", ") }))
        })
    }

    fn raw(&self, f: &Field) -> &[u8] {
        &self.bytes[f.offset..f.offset + f.len * f.dtype.size()]
    }

    /// A float32 field as a vector; NaN or infinite values are an error naming the field.
    pub fn f32s(&self, name: &str) -> Result<Vec<f32>> {
        let f = self.field(name)?;
        if f.dtype != DType::F32 {
            return Err(Error::file(&self.path, format!("field '{name}' (data at byte {}) must be float32, it is {}", f.offset, f.dtype.name())));
        }
        let v: Vec<f32> = self.raw(f).chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::file(&self.path, format!("field '{name}' holds a non-finite value ({}) at byte {} (element {i} of shape {:?}); expected finite numbers", v[i], f.offset + 4 * i, f.shape)));
        }
        Ok(v)
    }

    /// A uint8 field's bytes.
    pub fn u8s(&self, name: &str) -> Result<&[u8]> {
        let f = self.field(name)?;
        if f.dtype != DType::U8 {
            return Err(Error::file(&self.path, format!("field '{name}' (data at byte {}) must be uint8, it is {}", f.offset, f.dtype.name())));
        }
        Ok(self.raw(f))
    }

    /// File size in bytes.
    pub fn size(&self) -> usize {
        self.bytes.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(fields: &[(&str, u8, u64, &[u64])], body: usize) -> Vec<u8> {
        let mut b = b"tensor_file\0".to_vec();
        b.extend_from_slice(&[1, 0]);
        b.extend_from_slice(&(fields.len() as u32).to_le_bytes());
        for (name, dt, off, shape) in fields {
            b.extend_from_slice(&(name.len() as u16).to_le_bytes());
            b.extend_from_slice(name.as_bytes());
            b.extend_from_slice(&(shape.len() as u16).to_le_bytes());
            b.push(*dt);
            b.extend_from_slice(&off.to_le_bytes());
            for s in *shape {
                b.extend_from_slice(&s.to_le_bytes());
            }
        }
        b.resize(b.len() + body, 0);
        b
    }

    #[test]
    fn header_sizes_are_checked_before_allocation() {
        let p = Path::new("t.bsdf");
        let ok = file(&[("a", 10, 48, &[4, 2])], 64);
        let t = TensorFile::parse(p, ok).unwrap();
        assert_eq!(t.f32s("a").unwrap().len(), 8);
        // Gigabytes claimed, a few bytes present.
        let e = TensorFile::parse(p, file(&[("a", 10, 48, &[1 << 30, 1 << 10])], 64)).unwrap_err().to_string();
        assert!(e.contains("t.bsdf") && e.contains("'a'") && e.contains("truncated or corrupted"), "{e}");
        // A shape whose product overflows 64 bits.
        let e = TensorFile::parse(p, file(&[("a", 10, 48, &[u64::MAX, 3])], 64)).unwrap_err().to_string();
        assert!(e.contains("overflow") || e.contains("2^64"), "{e}");
        // An offset past the end, an unknown type, a field count beyond the file.
        assert!(TensorFile::parse(p, file(&[("a", 10, 1 << 40, &[1])], 64)).is_err());
        assert!(TensorFile::parse(p, file(&[("a", 42, 64, &[1])], 64)).unwrap_err().to_string().contains("unknown element type"));
        let mut many = file(&[("a", 10, 40, &[1])], 64);
        many[14..18].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(TensorFile::parse(p, many).unwrap_err().to_string().contains("fields"));
        // NaN in the data.
        let mut nan = file(&[("a", 10, 40, &[2])], 64);
        nan[44..48].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(TensorFile::parse(p, nan).unwrap().f32s("a").unwrap_err().to_string().contains("non-finite"));
    }
}
