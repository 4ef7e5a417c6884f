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
    fn read(&mut self, t: &str) -> Option<f64> {
        if self.fmt == Fmt::Ascii {
            return self.tokens.next()?.parse().ok();
        }
        let n = size_of(t)?;
        let b = self.data.get(self.pos..self.pos + n)?;
        self.pos += n;
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(b);
        if self.fmt == Fmt::Be {
            a[..n].reverse();
        }
        Some(match t {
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
}

pub fn load(path: &Path) -> Result<Mesh> {
    let data = std::fs::read(path).map_err(|e| Error::file(path, format!("cannot read the PLY mesh: {e}")))?;
    parse(&data, &path.display().to_string())
}

pub fn parse(data: &[u8], name: &str) -> Result<Mesh> {
    let bad = |m: String| Error::file(name, format!("malformed PLY: {m}"));
    let end = data.windows(10).position(|w| w == b"end_header").ok_or_else(|| bad("no 'end_header'".into()))?;
    let header = std::str::from_utf8(&data[..end]).map_err(|_| bad("header is not text".into()))?;
    let mut body = end + 10;
    while body < data.len() && (data[body] == b'\r' || data[body] == b'\n') {
        body += 1;
        if data[body - 1] == b'\n' {
            break;
        }
    }
    let mut lines = header.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err(bad("does not start with 'ply'".into()));
    }
    let mut fmt = None;
    let mut elements: Vec<Element> = vec![];
    for l in lines {
        let t: Vec<&str> = l.split_whitespace().collect();
        match t.as_slice() {
            ["format", f, _] => {
                fmt = Some(match *f {
                    "ascii" => Fmt::Ascii,
                    "binary_little_endian" => Fmt::Le,
                    "binary_big_endian" => Fmt::Be,
                    _ => return Err(bad(format!("unknown format '{f}'"))),
                })
            }
            ["element", n, c] => elements.push(Element { name: n.to_string(), count: c.parse().map_err(|_| bad(format!("bad count in '{l}'")))?, props: vec![] }),
            ["property", "list", ct, it, n] => {
                let e = elements.last_mut().ok_or_else(|| bad("property before element".into()))?;
                if size_of(ct).is_none() || size_of(it).is_none() {
                    return Err(bad(format!("unknown type in '{l}'")));
                }
                e.props.push((n.to_string(), PropT::List(ct.to_string(), it.to_string())));
            }
            ["property", ty, n] => {
                let e = elements.last_mut().ok_or_else(|| bad("property before element".into()))?;
                if size_of(ty).is_none() {
                    return Err(bad(format!("unknown type in '{l}'")));
                }
                e.props.push((n.to_string(), PropT::Scalar(ty.to_string())));
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            _ => return Err(bad(format!("unknown header line '{l}'"))),
        }
    }
    let fmt = fmt.ok_or_else(|| bad("no 'format' line".into()))?;
    let text = if fmt == Fmt::Ascii { std::str::from_utf8(&data[body..]).map_err(|_| bad("ASCII body is not text".into()))? } else { "" };
    let mut r = Reader { data, pos: body, fmt, tokens: text.split_ascii_whitespace() };
    let truncated = || bad("the file ends early (truncated?)".into());
    let mut mesh = Mesh { name: name.to_string(), ..Default::default() };
    let (mut normals, mut uvs) = (vec![], vec![]);
    for e in &elements {
        let find = |names: &[&str]| e.props.iter().position(|(n, _)| names.contains(&n.as_str()));
        let (ix, iy, iz) = (find(&["x"]), find(&["y"]), find(&["z"]));
        let (inx, iny, inz) = (find(&["nx"]), find(&["ny"]), find(&["nz"]));
        let (iu, iv) = (find(&["u", "s", "texture_u", "texture_s"]), find(&["v", "t", "texture_v", "texture_t"]));
        let iface = find(&["vertex_indices", "vertex_index"]);
        if e.name == "vertex" && (ix.is_none() || iy.is_none() || iz.is_none()) {
            return Err(bad("vertices need x, y, z".into()));
        }
        let mut vals = vec![0f64; e.props.len()];
        for _ in 0..e.count {
            let mut face: Vec<u32> = vec![];
            for (k, (_, p)) in e.props.iter().enumerate() {
                match p {
                    PropT::Scalar(t) => vals[k] = r.read(t).ok_or_else(truncated)?,
                    PropT::List(ct, it) => {
                        let n = r.read(ct).ok_or_else(truncated)? as usize;
                        for _ in 0..n {
                            let i = r.read(it).ok_or_else(truncated)?;
                            if Some(k) == iface {
                                face.push(i as u32);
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
                    return Err(bad("a face with fewer than three vertices".into()));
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
