//! Mitsuba 3 XML scenes: `<default>` and `$name` substitution, `<ref id>`,
//! nested objects, typed properties and `<transform>` blocks. Every element
//! or attribute this loader does not know is an error naming the file and line.
//!
//! Hostile scenes are bounded: nesting deeper than [`MAX_DEPTH`] objects, a
//! `$name` expansion longer than [`MAX_VALUE_BYTES`] or all of them together
//! beyond [`MAX_EXPANDED_BYTES`] (`<default>`s that repeat each other grow
//! exponentially), and more than [`MAX_OBJECTS`] objects once every `<ref>` is
//! expanded (a reference copies the whole object) are errors naming the file,
//! the line and the limit.

use super::desc::{Category, Entry, Loc, Obj, Prop};
use super::transform::Transform;
use crate::error::{Error, Result};
use crate::geometry::Vec3;
use glam::Mat4;
use roxmltree::{Document, Node};
use std::cell::Cell;
use std::collections::HashMap;
use std::path::Path;

/// Largest scene file read (64 MiB; scenes keep their meshes in other files).
pub const MAX_SCENE_BYTES: u64 = 64 << 20;
/// Deepest nesting of objects (`<bsdf>` in `<bsdf>` ...); real scenes nest a handful.
pub const MAX_DEPTH: usize = 64;
/// Longest value after `$name` substitution (1 MiB).
pub const MAX_VALUE_BYTES: usize = 1 << 20;
/// Total bytes produced by `$name` substitution in one scene (64 MiB).
pub const MAX_EXPANDED_BYTES: usize = 64 << 20;
/// Objects in a scene once every `<ref>` is expanded (the copies kept for
/// references included).
pub const MAX_OBJECTS: usize = 1 << 17;

struct Ctx<'a> {
    file: String,
    doc: &'a Document<'a>,
    defines: HashMap<String, String>,
    /// Names the scene uses (`$name`) or declares (`<default>`): a `-D` outside them is a typo.
    known: std::cell::RefCell<std::collections::HashSet<String>>,
    /// Objects by id, with the number of objects each holds (itself included).
    ids: HashMap<String, (Obj, usize)>,
    base_dir: Option<std::path::PathBuf>,
    /// Bytes `$name` substitution has produced so far.
    expanded: Cell<usize>,
    /// Objects built so far, references expanded.
    objects: usize,
}

impl<'a> Ctx<'a> {
    fn loc(&self, n: Node) -> Loc {
        let pos = self.doc.text_pos_at(n.range().start);
        Loc(format!("{}:{}", self.file, pos.row))
    }
    fn err(&self, n: Node, msg: impl std::fmt::Display) -> Error {
        Error::Invalid(format!("{}: <{}>: {msg}", self.loc(n), n.tag_name().name()))
    }
    /// An attribute with `$name` substituted.
    fn attr(&self, n: Node, name: &str) -> Result<Option<String>> {
        let Some(v) = n.attribute(name) else { return Ok(None) };
        Ok(Some(self.subst(n, v)?))
    }
    fn req(&self, n: Node, name: &str) -> Result<String> {
        self.attr(n, name)?.ok_or_else(|| self.err(n, format!("needs a '{name}' attribute")))
    }
    fn subst(&self, n: Node, v: &str) -> Result<String> {
        if !v.contains('$') {
            return Ok(v.to_string());
        }
        let mut out = String::new();
        let mut rest = v;
        while let Some(i) = rest.find('$') {
            out.push_str(&rest[..i]);
            let tail = &rest[i + 1..];
            let len = tail.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(tail.len());
            let name = &tail[..len];
            self.known.borrow_mut().insert(name.to_string());
            match self.defines.get(name) {
                Some(val) => out.push_str(val),
                None => return Err(self.err(n, format!("'${name}' is not defined (add <default name=\"{name}\" value=\"...\"/> or -D {name}=...)"))),
            }
            rest = &tail[len..];
            // Checked at every step: `<default>`s that repeat each other grow exponentially.
            if out.len() > MAX_VALUE_BYTES {
                return Err(self.err(n, format!("the value grows beyond {MAX_VALUE_BYTES} bytes (the limit) when '$name' references are substituted")));
            }
        }
        out.push_str(rest);
        let total = self.expanded.get() + out.len();
        if total > MAX_EXPANDED_BYTES {
            return Err(self.err(n, format!("'$name' substitution has produced more than {MAX_EXPANDED_BYTES} bytes in this scene (the limit)")));
        }
        self.expanded.set(total);
        Ok(out)
    }
    fn check_attrs(&self, n: Node, allowed: &[&str]) -> Result<()> {
        for a in n.attributes() {
            if !allowed.contains(&a.name()) {
                return Err(self.err(n, format!("unknown attribute '{}' (allowed: {})", a.name(), allowed.join(", "))));
            }
        }
        Ok(())
    }
}

fn numbers(s: &str) -> Option<Vec<f64>> {
    s.split(|c: char| c == ',' || c.is_whitespace()).filter(|t| !t.is_empty()).map(|t| t.parse::<f64>().ok()).collect()
}

/// Load a scene file, with `-D name=value` overrides of its `<default>`s.
pub fn load_file(path: &Path, defines: &[(String, String)]) -> Result<Obj> {
    let text = crate::files::read_to_string(path, MAX_SCENE_BYTES).map_err(|e| Error::file(path, format!("cannot read the scene: {e}")))?;
    let base = path.parent().map(|p| if p.as_os_str().is_empty() { Path::new(".").to_path_buf() } else { p.to_path_buf() });
    load_str(&text, &path.display().to_string(), base, defines)
}

/// Load a scene from XML text; `file` names it in errors.
pub fn load_str(text: &str, file: &str, base_dir: Option<std::path::PathBuf>, defines: &[(String, String)]) -> Result<Obj> {
    let doc = Document::parse(text).map_err(|e| Error::Invalid(format!("{file}: malformed XML: {e}")))?;
    let root = doc.root_element();
    let mut ctx = Ctx { file: file.to_string(), doc: &doc, defines: defines.iter().cloned().collect(), known: Default::default(), ids: HashMap::new(), base_dir, expanded: Cell::new(0), objects: 0 };
    if root.tag_name().name() != "scene" {
        return Err(ctx.err(root, "the root element must be <scene>"));
    }
    if let Some(v) = root.attribute("version") {
        let major: u32 = v.split('.').next().and_then(|m| m.parse().ok()).unwrap_or(0);
        if major < 2 {
            return Err(ctx.err(root, format!("version {v} is a Mitsuba 0.x scene; only Mitsuba 2/3 scenes (version=\"2.0.0\" or \"3.0.0\") are supported")));
        }
    }
    ctx.check_attrs(root, &["version"])?;
    let (scene, _) = object(&mut ctx, root, Category::Scene, 0)?;
    let known = ctx.known.borrow();
    let unused: Vec<&str> = defines.iter().map(|(k, _)| k.as_str()).filter(|k| !known.contains(*k)).collect();
    if !unused.is_empty() {
        let mut names: Vec<&String> = known.iter().collect();
        names.sort();
        let has = if names.is_empty() { "none".to_string() } else { names.iter().map(|n| n.as_str()).collect::<Vec<_>>().join(", ") };
        return Err(Error::Invalid(format!("{file}: -D {}: the scene has no parameter of that name (its parameters: {has})", unused.join(", "))));
    }
    drop(known);
    Ok(scene)
}

/// The object at `n`, `depth` objects deep, and the number of objects it holds (itself included).
fn object(ctx: &mut Ctx, n: Node, cat: Category, depth: usize) -> Result<(Obj, usize)> {
    if depth > MAX_DEPTH {
        return Err(ctx.err(n, format!("objects are nested more than {MAX_DEPTH} deep (the limit)")));
    }
    ctx.objects += 1;
    let mut count = 1;
    ctx.check_attrs(n, &["type", "id", "name", "version"])?;
    let ty = if cat == Category::Scene { "scene".to_string() } else { ctx.req(n, "type")? };
    let mut obj = Obj { category: cat, ty, id: ctx.attr(n, "id")?, loc: ctx.loc(n), entries: vec![], base_dir: ctx.base_dir.clone() };
    for c in n.children().filter(|c| c.is_element()) {
        let tag = c.tag_name().name();
        let loc = ctx.loc(c);
        if tag == "default" {
            if cat != Category::Scene {
                return Err(ctx.err(c, "<default> is only allowed directly inside <scene>"));
            }
            ctx.check_attrs(c, &["name", "value"])?;
            let name = ctx.req(c, "name")?;
            let value = ctx.req(c, "value")?;
            ctx.known.borrow_mut().insert(name.clone());
            ctx.defines.entry(name).or_insert(value);
            continue;
        }
        if let Some(sub) = Category::from_tag(tag) {
            if sub == Category::Scene {
                return Err(ctx.err(c, "a <scene> cannot be nested"));
            }
            let name = ctx.attr(c, "name")?.unwrap_or_default();
            let (o, k) = object(ctx, c, sub, depth + 1)?;
            count += k;
            if let Some(id) = &o.id {
                // The copy kept for references counts too.
                ctx.objects += k;
                ctx.ids.insert(id.clone(), (o.clone(), k));
            }
            obj.entries.push(Entry { name, value: Prop::Obj(o), loc });
            continue;
        }
        if tag == "ref" {
            ctx.check_attrs(c, &["id", "name"])?;
            let id = ctx.req(c, "id")?;
            let Some((o, k)) = ctx.ids.get(&id) else {
                return Err(ctx.err(c, format!("no object with id '{id}' was defined before this reference")));
            };
            // A reference copies the object: counted before copying, so that
            // references of references cannot grow exponentially.
            ctx.objects += k;
            if ctx.objects > MAX_OBJECTS {
                return Err(ctx.err(c, format!("the scene holds more than {MAX_OBJECTS} objects (the limit) once its references are expanded")));
            }
            count += k;
            let o = o.clone();
            let name = ctx.attr(c, "name")?.unwrap_or_default();
            obj.entries.push(Entry { name, value: Prop::Obj(o), loc });
            continue;
        }
        if tag == "include" {
            return Err(ctx.err(c, "<include> is not supported by gonio's scene loader; copy the included file's objects into this scene"));
        }
        let name = ctx.req(c, "name")?;
        let value = property(ctx, c, tag)?;
        if obj.entries.iter().any(|e| e.name == name) {
            return Err(ctx.err(c, format!("parameter '{name}' is given twice")));
        }
        obj.entries.push(Entry { name, value, loc });
    }
    if ctx.objects > MAX_OBJECTS {
        return Err(ctx.err(n, format!("the scene holds more than {MAX_OBJECTS} objects (the limit)")));
    }
    Ok((obj, count))
}

fn property(ctx: &Ctx, c: Node, tag: &str) -> Result<Prop> {
    let value = |ctx: &Ctx| ctx.req(c, "value");
    Ok(match tag {
        "float" => {
            ctx.check_attrs(c, &["name", "value"])?;
            let v = value(ctx)?;
            Prop::Float(v.trim().parse().map_err(|_| ctx.err(c, format!("'{v}' is not a number")))?)
        }
        "integer" => {
            ctx.check_attrs(c, &["name", "value"])?;
            let v = value(ctx)?;
            Prop::Int(v.trim().parse().map_err(|_| ctx.err(c, format!("'{v}' is not an integer")))?)
        }
        "boolean" => {
            ctx.check_attrs(c, &["name", "value"])?;
            match value(ctx)?.trim() {
                "true" => Prop::Bool(true),
                "false" => Prop::Bool(false),
                v => return Err(ctx.err(c, format!("'{v}' is not true or false"))),
            }
        }
        "string" => {
            ctx.check_attrs(c, &["name", "value"])?;
            Prop::Str(value(ctx)?)
        }
        "rgb" | "spectrum" => {
            ctx.check_attrs(c, &["name", "value"])?;
            let v = value(ctx)?;
            match numbers(&v).as_deref() {
                Some([x]) => Prop::Rgb([*x; 3]),
                Some([r, g, b]) if tag == "rgb" => Prop::Rgb([*r, *g, *b]),
                _ if tag == "spectrum" => return Err(ctx.err(c, format!("'{v}': only a constant spectrum (one number) is supported; use <rgb>"))),
                _ => return Err(ctx.err(c, format!("'{v}' is not one or three numbers"))),
            }
        }
        "point" | "vector" => Prop::Vec3(xyz(ctx, c, 0.0)?),
        "transform" => {
            ctx.check_attrs(c, &["name"])?;
            let mut m = Mat4::IDENTITY;
            for t in c.children().filter(|t| t.is_element()) {
                m = transform_op(ctx, t)? * m;
            }
            Prop::Transform(Transform::new(m).ok_or_else(|| ctx.err(c, "degenerate transform (not invertible)"))?)
        }
        _ => {
            return Err(ctx.err(
                c,
                "unknown element (known: scene objects shape, bsdf, emitter, sensor, film, rfilter, sampler, integrator, texture; \
                 properties float, integer, boolean, string, rgb, spectrum, point, vector, transform; ref, default)",
            ))
        }
    })
}

/// A point from `value="x y z"` or `x=".." y=".." z=".."` (missing ones = `default`).
fn xyz(ctx: &Ctx, c: Node, default: f64) -> Result<[f64; 3]> {
    ctx.check_attrs(c, &["name", "value", "x", "y", "z", "angle"])?;
    if let Some(v) = ctx.attr(c, "value")? {
        return match numbers(&v).as_deref() {
            Some([x, y, z]) => Ok([*x, *y, *z]),
            Some([x]) => Ok([*x; 3]),
            _ => Err(ctx.err(c, format!("'{v}' is not three numbers"))),
        };
    }
    let mut out = [default; 3];
    for (i, k) in ["x", "y", "z"].iter().enumerate() {
        if let Some(v) = ctx.attr(c, k)? {
            out[i] = v.trim().parse().map_err(|_| ctx.err(c, format!("{k}='{v}' is not a number")))?;
        }
    }
    Ok(out)
}

fn vec_attr(ctx: &Ctx, c: Node, name: &str, default: Option<[f64; 3]>) -> Result<Vec3> {
    let v = match ctx.attr(c, name)? {
        Some(v) => match numbers(&v).as_deref() {
            Some([x, y, z]) => [*x, *y, *z],
            _ => return Err(ctx.err(c, format!("{name}='{v}' is not three numbers"))),
        },
        None => default.ok_or_else(|| ctx.err(c, format!("needs a '{name}' attribute")))?,
    };
    Ok(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32))
}

fn transform_op(ctx: &Ctx, t: Node) -> Result<Mat4> {
    let tag = t.tag_name().name();
    Ok(match tag {
        "translate" => {
            let v = xyz(ctx, t, 0.0)?;
            Mat4::from_translation(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32))
        }
        "scale" => {
            let v = xyz(ctx, t, 1.0)?;
            Mat4::from_scale(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32))
        }
        "rotate" => {
            let angle = ctx.req(t, "angle")?;
            let angle: f64 = angle.trim().parse().map_err(|_| ctx.err(t, format!("angle='{angle}' is not a number")))?;
            let a = xyz(ctx, t, 0.0)?;
            let axis = Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32).normalize_or_zero();
            if axis == Vec3::ZERO {
                return Err(ctx.err(t, "the rotation axis is zero"));
            }
            Mat4::from_axis_angle(axis, (angle as f32).to_radians())
        }
        "matrix" => {
            ctx.check_attrs(t, &["value"])?;
            let v = ctx.req(t, "value")?;
            match numbers(&v) {
                Some(n) if n.len() == 16 => Transform::from_rows(&n.try_into().unwrap()),
                Some(n) if n.len() == 9 => {
                    let r = [n[0], n[1], n[2], 0.0, n[3], n[4], n[5], 0.0, n[6], n[7], n[8], 0.0, 0.0, 0.0, 0.0, 1.0];
                    Transform::from_rows(&r)
                }
                _ => return Err(ctx.err(t, "value must be 16 (or 9) numbers, row-major")),
            }
        }
        "lookat" => {
            ctx.check_attrs(t, &["origin", "target", "up"])?;
            let o = vec_attr(ctx, t, "origin", None)?;
            let g = vec_attr(ctx, t, "target", None)?;
            let up = vec_attr(ctx, t, "up", Some([0.0, 1.0, 0.0]))?;
            Transform::look_at(o, g, up).ok_or_else(|| ctx.err(t, "degenerate look-at (origin = target, or up parallel to the view direction)"))?
        }
        _ => return Err(ctx.err(t, "unknown transform operation (known: translate, scale, rotate, matrix, lookat)")),
    })
}
