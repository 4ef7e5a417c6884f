//! Wavefront OBJ meshes: `v`, `vt`, `vn`, `f` (polygons fan-triangulated,
//! negative indices); texture v is flipped (v ← 1 − v) as Mitsuba does.
//! Materials, groups and smoothing groups are ignored.

use super::mesh::Mesh;
use crate::error::{Error, Result};
use crate::geometry::{Vec2, Vec3};
use std::collections::HashMap;
use std::path::Path;

pub fn load(path: &Path) -> Result<Mesh> {
    let text = crate::files::read_to_string(path, crate::files::MAX_FILE_BYTES).map_err(|e| Error::file(path, format!("cannot read the OBJ mesh: {e}")))?;
    parse(&text, &path.display().to_string())
}

pub fn parse(text: &str, name: &str) -> Result<Mesh> {
    let (mut pos, mut tex, mut nrm) = (vec![], vec![], vec![]);
    let mut mesh = Mesh { name: name.to_string(), ..Default::default() };
    let mut keys: HashMap<(i64, i64, i64), u32> = HashMap::new();
    let (mut any_uv, mut any_n) = (false, false);
    let mut uvs: Vec<Vec2> = vec![];
    let mut ns: Vec<Vec3> = vec![];
    for (ln, line) in text.lines().enumerate() {
        let bad = |what: &str| Error::file(name, format!("line {}: {what}: '{}'", ln + 1, line.trim()));
        let mut it = line.split_whitespace();
        let Some(tag) = it.next() else { continue };
        let nums = |it: std::str::SplitWhitespace, k: usize| -> Option<Vec<f32>> {
            let v: Vec<f32> = it.take(k).map(|t| t.parse().ok()).collect::<Option<_>>()?;
            (v.len() == k && v.iter().all(|x| x.is_finite())).then_some(v)
        };
        match tag {
            "v" => {
                let v = nums(it, 3).ok_or_else(|| bad("a vertex needs three numbers"))?;
                pos.push(Vec3::new(v[0], v[1], v[2]));
            }
            "vt" => {
                let v = nums(it, 2).ok_or_else(|| bad("a texture coordinate needs two numbers"))?;
                tex.push(Vec2::new(v[0], 1.0 - v[1]));
            }
            "vn" => {
                let v = nums(it, 3).ok_or_else(|| bad("a normal needs three numbers"))?;
                nrm.push(Vec3::new(v[0], v[1], v[2]).normalize_or_zero());
            }
            "f" => {
                let mut face = vec![];
                for corner in it {
                    let mut parts = corner.split('/');
                    let mut idx = [0i64; 3];
                    let counts = [pos.len(), tex.len(), nrm.len()];
                    for (k, slot) in idx.iter_mut().enumerate() {
                        match parts.next() {
                            None | Some("") => {
                                if k == 0 {
                                    return Err(bad("a face corner needs a vertex index"));
                                }
                            }
                            Some(s) => {
                                let i: i64 = s.parse().map_err(|_| bad("bad face index"))?;
                                let r = if i < 0 { counts[k] as i64 + i } else { i - 1 };
                                if r < 0 || r >= counts[k] as i64 {
                                    return Err(bad("face index out of range"));
                                }
                                *slot = r + 1;
                            }
                        }
                    }
                    let key = (idx[0], idx[1], idx[2]);
                    let id = *keys.entry(key).or_insert_with(|| {
                        mesh.p.push(pos[(idx[0] - 1) as usize]);
                        uvs.push(if idx[1] > 0 { any_uv = true; tex[(idx[1] - 1) as usize] } else { Vec2::ZERO });
                        ns.push(if idx[2] > 0 { any_n = true; nrm[(idx[2] - 1) as usize] } else { Vec3::ZERO });
                        (mesh.p.len() - 1) as u32
                    });
                    face.push(id);
                }
                if face.len() < 3 {
                    return Err(bad("a face needs at least three corners"));
                }
                for k in 1..face.len() - 1 {
                    mesh.tri.push([face[0], face[k], face[k + 1]]);
                }
            }
            _ => {} // o, g, s, usemtl, mtllib, comments: no effect on geometry.
        }
    }
    if any_uv {
        mesh.uv = uvs;
    }
    if any_n && ns.iter().all(|n| *n != Vec3::ZERO) {
        mesh.n = ns;
    }
    Ok(mesh)
}
