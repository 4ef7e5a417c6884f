//! Stanford PLY meshes: ASCII and binary (little or big endian); vertex
//! `x y z`, optional `nx ny nz` and `u v` (or `s t`, `texture_u texture_v`),
//! faces as index lists (fan-triangulated). Other properties are skipped.

use super::mesh::Mesh;
use crate::error::{Error, Result};
use crate::geometry::{Vec2, Vec3};
use std::path::Path;

#[derive(Clone, Copy, PartialEq)]
enum Fmt {
    Ascii,
    Le,
    Be,
}

#[derive(Clone, Debug)]
enum PropT {
    Scalar(String),
    List(String, String),
}

struct Element {
    name: String,
    count: usize,
    props: Vec<(String, PropT)>,
    /// Header line that declares it (for errors).
    line: usize,
}

fn size_of(t: &str) -> Option<usize> {
    Some(match t {
        "char" | "uchar" | "int8" | "uint8" => 1,
        "short" | "ushort" | "int16" | "uint16" => 2,
        "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
        "double" | "float64" => 8,
        _ => return None,
    })
}

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    fmt: Fmt,
    tokens: std::str::SplitAsciiWhitespace<'a>,
}

impl<'a> Reader<'a> {
    /// The next value of type `t`; the error says where the file stopped making sense.
    fn read(&mut self, t: &str) -> std::result::Result<f64, String> {
        if self.fmt == Fmt::Ascii {
            let Some(tok) = self.tokens.next() else {
                return Err(format!("the file ends (at line {}) where a {t} was expected (truncated?)", self.line_at(self.data.len())));
            };
            let at = tok.as_ptr() as usize - self.data.as_ptr() as usize;
            return tok.parse().map_err(|_| format!("line {}: expected a {t}, got '{}'", self.line_at(at), tok.chars().take(40).collect::<String>()));
        }
        let n = size_of(t).ok_or_else(|| format!("unknown type '{t}'"))?;
        let Some(b) = self.data.get(self.pos..self.pos + n) else {
            return Err(format!("the file ends at byte {} where a {n}-byte {t} was expected at byte {} (truncated?)", self.data.len(), self.pos));
        };
        self.pos += n;
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(b);
        if self.fmt == Fmt::Be {
            a[..n].reverse();
        }
        Ok(match t {
            "char" | "int8" => a[0] as i8 as f64,
            "uchar" | "uint8" => a[0] as f64,
            "short" | "int16" => i16::from_le_bytes([a[0], a[1]]) as f64,
            "ushort" | "uint16" => u16::from_le_bytes([a[0], a[1]]) as f64,
            "int" | "int32" => i32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            "uint" | "uint32" => u32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            "float" | "float32" => f32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            _ => f64::from_le_bytes(a),
        })
    }

    /// 1-based line number of byte `at` (only computed for an error).
    fn line_at(&self, at: usize) -> usize {
        1 + self.data[..at.min(self.data.len())].iter().filter(|&&c| c == b'\n').count()
    }
}

/// Fewest bytes one item of an element takes in the body (0: it takes none).
fn min_item_bytes(e: &Element, fmt: Fmt) -> usize {
    e.props
        .iter()
        .map(|(_, p)| match (fmt, p) {
            // a token and a separator
            (Fmt::Ascii, _) => 2,
            (_, PropT::Scalar(t)) => size_of(t).unwrap_or(1),
            (_, PropT::List(ct, _)) => size_of(ct).unwrap_or(1),
        })
        .sum()
}

pub fn load(path: &Path) -> Result<Mesh> {
    let data = crate::files::read(path, crate::files::MAX_FILE_BYTES).map_err(|e| Error::file(path, format!("cannot read the PLY mesh: {e}")))?;
    parse(&data, &path.display().to_string())
}

pub fn parse(data: &[u8], name: &str) -> Result<Mesh> {
    let bad = |m: String| Error::file(name, format!("malformed PLY: {m}"));
    let (fmt, elements, body) = parse_header(data).map_err(bad)?;
    check_counts(&elements, fmt, data.len(), body).map_err(bad)?;
    let text = if fmt == Fmt::Ascii {
        std::str::from_utf8(&data[body..]).map_err(|e| bad(format!("the ASCII body is not text (byte {} is not UTF-8)", body + e.valid_up_to())))?
    } else {
        ""
    };
    let mut r = Reader { data, pos: body, fmt, tokens: text.split_ascii_whitespace() };
    read_body(&mut r, &elements, name).map_err(bad)
}

/// The header: the body's format, the elements it declares and the byte where the body starts.
fn parse_header(data: &[u8]) -> std::result::Result<(Fmt, Vec<Element>, usize), String> {
    let end = data.windows(10).position(|w| w == b"end_header").ok_or_else(|| format!("no 'end_header' line in its {} bytes (expected a text header ending in 'end_header')", data.len()))?;
    let header = std::str::from_utf8(&data[..end]).map_err(|e| format!("the header is not text (byte {} is not UTF-8)", e.valid_up_to()))?;
    let mut body = end + 10;
    while body < data.len() && (data[body] == b'\r' || data[body] == b'\n') {
        body += 1;
        if data[body - 1] == b'\n' {
            break;
        }
    }
    let mut lines = header.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err("line 1: expected 'ply'".into());
    }
    let mut fmt = None;
    let mut elements: Vec<Element> = vec![];
    for (k, l) in lines.enumerate() {
        let ln = k + 2;
        let at = |m: String| format!("line {ln}: {m}");
        let t: Vec<&str> = l.split_whitespace().collect();
        match t.as_slice() {
            ["format", f, _] => {
                fmt = Some(match *f {
                    "ascii" => Fmt::Ascii,
                    "binary_little_endian" => Fmt::Le,
                    "binary_big_endian" => Fmt::Be,
                    _ => return Err(at(format!("unknown format '{f}' (expected ascii, binary_little_endian or binary_big_endian)"))),
                })
            }
            ["element", n, c] => elements.push(Element {
                name: n.to_string(),
                count: c.parse().map_err(|_| at(format!("element '{n}': expected a count, got '{c}'")))?,
                props: vec![],
                line: ln,
            }),
            ["property", "list", ct, it, n] => add_property(&mut elements, n, &[ct, it], PropT::List(ct.to_string(), it.to_string())).map_err(at)?,
            ["property", ty, n] => add_property(&mut elements, n, &[ty], PropT::Scalar(ty.to_string())).map_err(at)?,
            ["comment", ..] | ["obj_info", ..] | [] => {}
            _ => return Err(at(format!("unknown header line '{}' (expected format, element, property, comment or end_header)", l.chars().take(60).collect::<String>()))),
        }
    }
    let fmt = fmt.ok_or("no 'format' line in the header")?;
    Ok((fmt, elements, body))
}

/// Add property `n` of `types` to the last element declared.
fn add_property(elements: &mut [Element], n: &str, types: &[&str], p: PropT) -> std::result::Result<(), String> {
    const TYPES: &str = "char, uchar, short, ushort, int, uint, float, double or int8 ... float64";
    let e = elements.last_mut().ok_or("a property before any 'element' line")?;
    if let Some(ty) = types.iter().find(|ty| size_of(ty).is_none()) {
        return Err(format!("property '{n}': unknown type '{ty}' (expected {TYPES})"));
    }
    e.props.push((n.to_string(), p));
    Ok(())
}

/// Every count the header claims must fit in the bytes that follow it, before anything is read.
fn check_counts(elements: &[Element], fmt: Fmt, len: usize, body: usize) -> std::result::Result<(), String> {
    let mut need = 0usize;
    for e in elements {
        let per = min_item_bytes(e, fmt);
        match e.count.checked_mul(per).and_then(|n| n.checked_add(need)) {
            Some(t) if t <= len - body + 1 => need = t,
            _ => {
                return Err(format!(
                    "line {}: element '{}' claims {} items of at least {per} bytes each, but only {} bytes follow the header (byte {body} on): the file is truncated",
                    e.line,
                    e.name,
                    e.count,
                    len - body
                ))
            }
        }
    }
    Ok(())
}

/// A vertex index as read (a number of any PLY type): a whole number in [0, 2³²).
fn vertex_index(i: f64, face: usize, k: usize) -> std::result::Result<u32, String> {
    if i >= 0.0 && i <= u32::MAX as f64 && i.fract() == 0.0 {
        Ok(i as u32)
    } else {
        Err(format!("face {face}: vertex index {k} is {i}; expected a whole number ≥ 0"))
    }
}

/// The elements' items: vertices (position, normal, uv), faces (fan-triangulated); others skipped.
fn read_body(r: &mut Reader, elements: &[Element], name: &str) -> std::result::Result<Mesh, String> {
    let mut mesh = Mesh { name: name.to_string(), ..Default::default() };
    let (mut normals, mut uvs) = (vec![], vec![]);
    for e in elements {
        let find = |names: &[&str]| e.props.iter().position(|(n, _)| names.contains(&n.as_str()));
        let (ix, iy, iz) = (find(&["x"]), find(&["y"]), find(&["z"]));
        let (inx, iny, inz) = (find(&["nx"]), find(&["ny"]), find(&["nz"]));
        let (iu, iv) = (find(&["u", "s", "texture_u", "texture_s"]), find(&["v", "t", "texture_v", "texture_t"]));
        let iface = find(&["vertex_indices", "vertex_index"]);
        if e.name == "vertex" && (ix.is_none() || iy.is_none() || iz.is_none()) {
            return Err(format!("line {}: element 'vertex' needs properties x, y and z", e.line));
        }
        if e.props.is_empty() {
            continue; // its items hold nothing
        }
        let mut vals = vec![0f64; e.props.len()];
        for item in 0..e.count {
            let mut face: Vec<u32> = vec![];
            for (k, (pname, p)) in e.props.iter().enumerate() {
                let ctx = |m: String| format!("element '{}' item {item} of {}, property '{pname}': {m}", e.name, e.count);
                match p {
                    PropT::Scalar(t) => vals[k] = r.read(t).map_err(ctx)?,
                    PropT::List(ct, it) => {
                        let n = r.read(ct).map_err(ctx)? as usize;
                        for j in 0..n {
                            let i = r.read(it).map_err(ctx)?;
                            if Some(k) == iface {
                                face.push(vertex_index(i, item, j)?);
                            }
                        }
                    }
                }
            }
            if e.name == "vertex" {
                let g = |i: Option<usize>| i.map(|i| vals[i] as f32).unwrap_or(0.0);
                mesh.p.push(Vec3::new(g(ix), g(iy), g(iz)));
                if inx.is_some() {
                    normals.push(Vec3::new(g(inx), g(iny), g(inz)).normalize_or_zero());
                }
                if iu.is_some() {
                    uvs.push(Vec2::new(g(iu), g(iv)));
                }
            } else if e.name == "face" {
                if face.len() < 3 {
                    return Err(format!("face {item} has {} vertex indices (expected at least 3)", face.len()));
                }
                for k in 1..face.len() - 1 {
                    mesh.tri.push([face[0], face[k], face[k + 1]]);
                }
            }
        }
    }
    if normals.len() == mesh.p.len() {
        mesh.n = normals;
    }
    if uvs.len() == mesh.p.len() {
        mesh.uv = uvs;
    }
    Ok(mesh)
}
