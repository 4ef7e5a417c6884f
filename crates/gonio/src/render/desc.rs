//! The scene description: a tree of plugin objects with typed properties,
//! as Mitsuba 3's XML and `load_dict` both express it. The XML loader and
//! the dictionary loader produce this; the scene builder consumes it and
//! rejects every property it does not know, naming the object and its line.

use super::transform::Transform;
use crate::error::{closest_names, Error, Result};
use crate::params::{Dict, Value};
use std::path::PathBuf;

/// The kind of plugin an object is (the XML tag).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    Scene,
    Shape,
    Bsdf,
    Emitter,
    Sensor,
    Film,
    Rfilter,
    Sampler,
    Integrator,
    Texture,
}

impl Category {
    pub fn from_tag(tag: &str) -> Option<Category> {
        Some(match tag {
            "scene" => Category::Scene,
            "shape" => Category::Shape,
            "bsdf" => Category::Bsdf,
            "emitter" => Category::Emitter,
            "sensor" => Category::Sensor,
            "film" => Category::Film,
            "rfilter" => Category::Rfilter,
            "sampler" => Category::Sampler,
            "integrator" => Category::Integrator,
            "texture" => Category::Texture,
            _ => return None,
        })
    }
    pub fn tag(self) -> &'static str {
        match self {
            Category::Scene => "scene",
            Category::Shape => "shape",
            Category::Bsdf => "bsdf",
            Category::Emitter => "emitter",
            Category::Sensor => "sensor",
            Category::Film => "film",
            Category::Rfilter => "rfilter",
            Category::Sampler => "sampler",
            Category::Integrator => "integrator",
            Category::Texture => "texture",
        }
    }
}

/// A property value.
#[derive(Clone, Debug)]
pub enum Prop {
    Float(f64),
    Int(i64),
    Bool(bool),
    Str(String),
    Rgb([f64; 3]),
    /// `<point>` or `<vector>`.
    Vec3([f64; 3]),
    Transform(Transform),
    Obj(Obj),
}

impl Prop {
    pub fn describe(&self) -> &'static str {
        match self {
            Prop::Float(_) => "a float",
            Prop::Int(_) => "an integer",
            Prop::Bool(_) => "a boolean",
            Prop::Str(_) => "a string",
            Prop::Rgb(_) => "an rgb colour",
            Prop::Vec3(_) => "a point/vector",
            Prop::Transform(_) => "a transform",
            Prop::Obj(_) => "an object",
        }
    }
}

/// Where an object or property was written: "scene.xml:12", or a dictionary key path.
#[derive(Clone, Debug, Default)]
pub struct Loc(pub String);

impl std::fmt::Display for Loc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[derive(Clone, Debug)]
pub struct Entry {
    /// Property name; unnamed nested objects get "" (Mitsuba allows them for bsdfs, emitters...).
    pub name: String,
    pub value: Prop,
    pub loc: Loc,
}

/// One plugin object: `<shape type="sphere" id="...">` and its properties.
#[derive(Clone, Debug)]
pub struct Obj {
    pub category: Category,
    pub ty: String,
    pub id: Option<String>,
    pub loc: Loc,
    pub entries: Vec<Entry>,
    /// Folder relative file names are resolved against.
    pub base_dir: Option<PathBuf>,
}

impl Obj {
    pub fn err(&self, msg: impl std::fmt::Display) -> Error {
        Error::Invalid(format!("{}: {} '{}': {msg}", self.loc, self.category.tag(), self.ty))
    }
    fn entry_err(&self, e: &Entry, msg: impl std::fmt::Display) -> Error {
        Error::Invalid(format!("{}: {} '{}': parameter '{}': {msg}", e.loc, self.category.tag(), self.ty, e.name))
    }

    /// Reject any named property not in `known` and any nested object of a
    /// category not in `children`.
    pub fn check(&self, known: &[&str], children: &[Category]) -> Result<()> {
        for e in &self.entries {
            if let Prop::Obj(o) = &e.value {
                if e.name.is_empty() || !known.contains(&e.name.as_str()) {
                    if !children.contains(&o.category) {
                        return Err(Error::Invalid(format!(
                            "{}: {} '{}' cannot contain a <{}> (it takes {})",
                            o.loc,
                            self.category.tag(),
                            self.ty,
                            o.category.tag(),
                            if children.is_empty() { "no nested objects".to_string() } else { children.iter().map(|c| format!("<{}>", c.tag())).collect::<Vec<_>>().join(", ") }
                        )));
                    }
                    continue;
                }
            }
            if !known.contains(&e.name.as_str()) {
                let sugg = closest_names(&e.name, known.iter().copied());
                let hint = if sugg.is_empty() { String::new() } else { format!(" (did you mean '{}'?)", sugg[0]) };
                return Err(Error::Invalid(format!(
                    "{}: {} '{}': unknown parameter '{}'{hint} (it takes {})",
                    e.loc,
                    self.category.tag(),
                    self.ty,
                    e.name,
                    known.join(", ")
                )));
            }
        }
        Ok(())
    }

    pub fn get(&self, name: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.name == name)
    }

    pub fn children(&self, cat: Category) -> impl Iterator<Item = &Obj> {
        self.entries.iter().filter_map(move |e| match &e.value {
            Prop::Obj(o) if o.category == cat => Some(o),
            _ => None,
        })
    }

    pub fn float(&self, name: &str, default: f64) -> Result<f64> {
        match self.get(name) {
            None => Ok(default),
            Some(e) => match &e.value {
                Prop::Float(x) if x.is_finite() => Ok(*x),
                Prop::Int(i) => Ok(*i as f64),
                Prop::Float(x) => Err(self.entry_err(e, format!("must be finite, got {x}"))),
                v => Err(self.entry_err(e, format!("must be a float, got {}", v.describe()))),
            },
        }
    }
    pub fn float_in(&self, name: &str, default: f64, lo: f64, hi: f64) -> Result<f64> {
        let x = self.float(name, default)?;
        if x < lo || x > hi {
            let e = self.get(name).unwrap();
            return Err(self.entry_err(e, format!("{x} is out of its range [{lo}, {hi}]")));
        }
        Ok(x)
    }
    pub fn int(&self, name: &str, default: i64) -> Result<i64> {
        match self.get(name) {
            None => Ok(default),
            Some(e) => match &e.value {
                Prop::Int(i) => Ok(*i),
                Prop::Float(x) if x.fract() == 0.0 => Ok(*x as i64),
                v => Err(self.entry_err(e, format!("must be an integer, got {}", v.describe()))),
            },
        }
    }
    pub fn int_in(&self, name: &str, default: i64, lo: i64, hi: i64) -> Result<i64> {
        let x = self.int(name, default)?;
        if x < lo || x > hi {
            let e = self.get(name).unwrap();
            return Err(self.entry_err(e, format!("{x} is out of its range [{lo}, {hi}]")));
        }
        Ok(x)
    }
    pub fn boolean(&self, name: &str, default: bool) -> Result<bool> {
        match self.get(name) {
            None => Ok(default),
            Some(e) => match &e.value {
                Prop::Bool(b) => Ok(*b),
                v => Err(self.entry_err(e, format!("must be a boolean, got {}", v.describe()))),
            },
        }
    }
    pub fn string(&self, name: &str) -> Result<Option<String>> {
        match self.get(name) {
            None => Ok(None),
            Some(e) => match &e.value {
                Prop::Str(s) => Ok(Some(s.clone())),
                v => Err(self.entry_err(e, format!("must be a string, got {}", v.describe()))),
            },
        }
    }
    pub fn choice(&self, name: &str, options: &[&str], default: &str) -> Result<String> {
        let s = self.string(name)?.unwrap_or_else(|| default.to_string());
        if !options.contains(&s.as_str()) {
            return Err(self.entry_err(self.get(name).unwrap(), format!("'{s}' is not one of {}", options.join(", "))));
        }
        Ok(s)
    }
    /// A file property resolved against the scene's folder; it must exist.
    pub fn path(&self, name: &str) -> Result<PathBuf> {
        let Some(s) = self.string(name)? else { return Err(self.err(format!("needs a '{name}'"))) };
        let p = PathBuf::from(&s);
        let p = match (&self.base_dir, p.is_relative()) {
            (Some(b), true) => b.join(p),
            _ => p,
        };
        if !p.is_file() {
            return Err(self.entry_err(self.get(name).unwrap(), format!("file '{}' not found", p.display())));
        }
        Ok(p)
    }
    pub fn rgb(&self, name: &str, default: [f64; 3]) -> Result<[f64; 3]> {
        match self.get(name) {
            None => Ok(default),
            Some(e) => match &e.value {
                Prop::Rgb(c) | Prop::Vec3(c) => Ok(*c),
                Prop::Float(x) => Ok([*x; 3]),
                Prop::Int(i) => Ok([*i as f64; 3]),
                v => Err(self.entry_err(e, format!("must be an rgb colour, got {}", v.describe()))),
            },
        }
    }
    pub fn vec3(&self, name: &str, default: [f64; 3]) -> Result<[f64; 3]> {
        match self.get(name) {
            None => Ok(default),
            Some(e) => match &e.value {
                Prop::Vec3(c) | Prop::Rgb(c) => Ok(*c),
                v => Err(self.entry_err(e, format!("must be a point or vector, got {}", v.describe()))),
            },
        }
    }
    pub fn transform(&self, name: &str) -> Result<Transform> {
        match self.get(name) {
            None => Ok(Transform::IDENTITY),
            Some(e) => match &e.value {
                Prop::Transform(t) => Ok(*t),
                v => Err(self.entry_err(e, format!("must be a transform, got {}", v.describe()))),
            },
        }
    }

    /// This object as a gonio dictionary (for the BSDF registry and textures).
    pub fn to_dict(&self) -> Dict {
        let mut d = Dict::new();
        d.set("type", Value::Str(self.ty.clone()));
        let mut unnamed = 0;
        for e in &self.entries {
            let v = match &e.value {
                Prop::Float(x) => Value::Float(*x),
                Prop::Int(i) => Value::Int(*i),
                Prop::Bool(b) => Value::Bool(*b),
                // Bitmap file names are resolved here: the texture builder only sees the dictionary.
                Prop::Str(s) if self.category == Category::Texture && e.name == "filename" => match &self.base_dir {
                    Some(b) if std::path::Path::new(s).is_relative() => Value::Str(b.join(s).display().to_string()),
                    _ => Value::Str(s.clone()),
                },
                Prop::Str(s) => Value::Str(s.clone()),
                Prop::Rgb(c) | Prop::Vec3(c) => Value::List(c.iter().map(|x| Value::Float(*x)).collect()),
                Prop::Transform(t) => {
                    // A 2-D affine map of (u, v) from the 4×4 (Mitsuba's to_uv): rows/columns 0, 1, 3.
                    let m = t.m;
                    let r = |i: usize, j: usize| Value::Float(m.col(j)[i] as f64);
                    Value::List(vec![r(0, 0), r(0, 1), r(0, 3), r(1, 0), r(1, 1), r(1, 3), Value::Float(0.0), Value::Float(0.0), Value::Float(1.0)])
                }
                Prop::Obj(o) => Value::Dict(o.to_dict()),
            };
            let name = if e.name.is_empty() {
                unnamed += 1;
                format!("_nested{unnamed}")
            } else {
                e.name.clone()
            };
            d.set(name, v);
        }
        d
    }
}
