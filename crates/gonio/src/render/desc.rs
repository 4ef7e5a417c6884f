//! The scene description: a tree of plugin objects with typed properties,
//! as Mitsuba 3's XML and `load_dict` both express it. The XML loader and
//! the dictionary loader produce this; [`Props`] checks an object against its
//! plugin's declarations and rejects every property it does not know or of
//! the wrong kind, naming the object and its line.

use super::transform::Transform;
use crate::error::{did_you_mean, Error, Result};
use crate::params::{Default, Dict, Kind, ParamDecl, Value};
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

    /// Check a property against its declaration: kind, finiteness, range, options.
    fn check_value(&self, e: &Entry, d: &ParamDecl, v: &Prop) -> Result<()> {
        let range = |x: f64| {
            if x < d.min || x > d.max {
                return Err(self.entry_err(e, format!("{x} is out of its range [{}, {}]", d.min, d.max)));
            }
            Ok(())
        };
        let int = |i: i64| {
            if (i as f64) < d.min || (i as f64) > d.max {
                return Err(self.entry_err(e, format!("{i} is out of its range [{}, {}]", d.min as i64, d.max as i64)));
            }
            Ok(())
        };
        let wrong = |what: &str| Err(self.entry_err(e, format!("must be {what}, got {}", v.describe())));
        match (d.kind, v) {
            (Kind::Float, Prop::Float(x)) if !x.is_finite() => Err(self.entry_err(e, format!("must be finite, got {x}"))),
            (Kind::Float, Prop::Float(x)) => range(*x),
            (Kind::Float, Prop::Int(i)) => range(*i as f64),
            (Kind::Float, _) => wrong("a float"),
            (Kind::Int, Prop::Int(i)) => int(*i),
            // An integral float is an integer, range-checked before the cast (which would
            // saturate one beyond 64 bits to i64::MAX); a fraction is refused below.
            (Kind::Int, Prop::Float(x)) if x.fract() == 0.0 && (*x < d.min || *x > d.max) => {
                Err(self.entry_err(e, format!("{x:e} is out of its range [{}, {}]", d.min as i64, d.max as i64)))
            }
            (Kind::Int, Prop::Float(x)) if x.fract() == 0.0 => int(*x as i64),
            (Kind::Int, _) => wrong("an integer"),
            (Kind::Bool, Prop::Bool(_)) => Ok(()),
            (Kind::Bool, _) => wrong("a boolean"),
            (Kind::Enum(options), Prop::Str(s)) if !options.contains(&s.as_str()) => {
                let hint = did_you_mean(s, options.iter().copied());
                Err(self.entry_err(e, format!("'{s}' is not one of {}{hint}", options.join(", "))))
            }
            (Kind::Str | Kind::File | Kind::Enum(_), Prop::Str(_)) => Ok(()),
            (Kind::Str | Kind::File | Kind::Enum(_), _) => wrong("a string"),
            (Kind::Rgb, Prop::Rgb(_) | Prop::Vec3(_) | Prop::Float(_) | Prop::Int(_)) => Ok(()),
            (Kind::Rgb, _) => wrong("an rgb colour"),
            (Kind::Point, Prop::Vec3(_) | Prop::Rgb(_)) => Ok(()),
            (Kind::Point, _) => wrong("a point or vector"),
            (Kind::Transform, Prop::Transform(_)) => Ok(()),
            (Kind::Transform, _) => wrong("a transform"),
            (Kind::Ior | Kind::UvTransform, _) => Err(self.entry_err(e, "is not a scene property")),
        }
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

    /// A file property resolved against the scene's folder; it must exist.
    pub fn path(&self, name: &str) -> Result<PathBuf> {
        let Some(Entry { value: Prop::Str(s), .. }) = self.get(name) else { return Err(self.err(format!("needs a '{name}'"))) };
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
    pub fn transform(&self, name: &str) -> Result<Transform> {
        match self.get(name) {
            None => Ok(Transform::IDENTITY),
            Some(e) => match &e.value {
                Prop::Transform(t) => Ok(*t),
                v => Err(self.entry_err(e, format!("must be a transform, got {}", v.describe()))),
            },
        }
    }

    /// This object as a gonio dictionary (for the BSDF and texture loaders).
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

/// An object's properties checked against its plugin's declarations: every
/// named property is declared and of its declared kind and range, every
/// nested object of a category the plugin takes. Values come with the
/// declared defaults; the errors name the object, its line and the property.
pub struct Props<'a> {
    obj: &'a Obj,
    decls: &'static [ParamDecl],
}

impl<'a> Props<'a> {
    pub fn check(obj: &'a Obj, decls: &'static [ParamDecl], children: &[Category]) -> Result<Props<'a>> {
        for e in &obj.entries {
            match &e.value {
                // A nested object's category decides; its name is free, as in Mitsuba.
                Prop::Obj(o) if !children.contains(&o.category) => {
                    let takes = if children.is_empty() { "no nested objects".to_string() } else { tags(children) };
                    return Err(Error::Invalid(format!("{}: {} '{}' cannot contain a <{}> (it takes {takes})", o.loc, obj.category.tag(), obj.ty, o.category.tag())));
                }
                Prop::Obj(_) => {}
                v => match decls.iter().find(|d| d.name == e.name) {
                    Some(d) => obj.check_value(e, d, v)?,
                    None => {
                        let hint = did_you_mean(&e.name, decls.iter().map(|d| d.name));
                        let mut takes: Vec<String> = decls.iter().map(|d| d.name.to_string()).collect();
                        if !children.is_empty() {
                            takes.push(format!("nested {}", tags(children)));
                        }
                        let takes = if takes.is_empty() { "no parameters".to_string() } else { takes.join(", ") };
                        return Err(Error::Invalid(format!("{}: {} '{}': unknown parameter '{}'{hint} (it takes {takes})", e.loc, obj.category.tag(), obj.ty, e.name)));
                    }
                },
            }
        }
        Ok(Props { obj, decls })
    }

    fn decl(&self, name: &str) -> &'static ParamDecl {
        self.decls.iter().find(|d| d.name == name).unwrap_or_else(|| panic!("{} '{}': '{name}' is not declared", self.obj.category.tag(), self.obj.ty))
    }
    pub fn err(&self, msg: impl std::fmt::Display) -> Error {
        self.obj.err(msg)
    }
    /// Whether the object gives this property.
    pub fn has(&self, name: &str) -> bool {
        self.obj.get(name).is_some()
    }
    pub fn float(&self, name: &str) -> Result<f64> {
        match (self.obj.get(name).map(|e| &e.value), self.decl(name).default) {
            (Some(Prop::Float(x)), _) => Ok(*x),
            (Some(Prop::Int(i)), _) => Ok(*i as f64),
            (_, Default::Float(x)) => Ok(x),
            _ => Err(self.err(format!("needs a '{name}'"))),
        }
    }
    /// A float without a default: `None` when not given.
    pub fn opt_float(&self, name: &str) -> Result<Option<f64>> {
        if self.has(name) { self.float(name).map(Some) } else { Ok(None) }
    }
    pub fn int(&self, name: &str) -> Result<i64> {
        match (self.obj.get(name).map(|e| &e.value), self.decl(name).default) {
            (Some(Prop::Int(i)), _) => Ok(*i),
            // `check` has refused fractions and floats beyond the declared range.
            (Some(Prop::Float(x)), _) => Ok(*x as i64),
            (_, Default::Int(i)) => Ok(i),
            _ => Err(self.err(format!("needs a '{name}'"))),
        }
    }
    /// An integer without a default: `None` when not given.
    pub fn opt_int(&self, name: &str) -> Result<Option<i64>> {
        if self.has(name) { self.int(name).map(Some) } else { Ok(None) }
    }
    pub fn boolean(&self, name: &str) -> Result<bool> {
        match (self.obj.get(name).map(|e| &e.value), self.decl(name).default) {
            (Some(Prop::Bool(b)), _) => Ok(*b),
            (_, Default::Bool(b)) => Ok(b),
            _ => Err(self.err(format!("needs a '{name}'"))),
        }
    }
    /// A string or a choice (checked against its options).
    pub fn string(&self, name: &str) -> Result<String> {
        match (self.obj.get(name).map(|e| &e.value), self.decl(name).default) {
            (Some(Prop::Str(s)), _) => Ok(s.clone()),
            (_, Default::Str(s)) => Ok(s.to_string()),
            _ => Err(self.err(format!("needs a '{name}'"))),
        }
    }
    /// A file resolved against the scene's folder; it must exist.
    pub fn path(&self, name: &str) -> Result<PathBuf> {
        self.decl(name);
        self.obj.path(name)
    }
    /// A colour, or a point or vector, with its declared default.
    pub fn rgb(&self, name: &str) -> Result<[f64; 3]> {
        match (self.obj.get(name).map(|e| &e.value), self.decl(name).default) {
            (Some(Prop::Rgb(c) | Prop::Vec3(c)), _) => Ok(*c),
            (Some(Prop::Float(x)), _) => Ok([*x; 3]),
            (Some(Prop::Int(i)), _) => Ok([*i as f64; 3]),
            (_, Default::Rgb(c)) => Ok(c),
            (_, Default::Float(x)) => Ok([x; 3]),
            _ => Err(self.err(format!("needs a '{name}'"))),
        }
    }
    pub fn transform(&self, name: &str) -> Result<Transform> {
        self.decl(name);
        self.obj.transform(name)
    }
}

fn tags(children: &[Category]) -> String {
    children.iter().map(|c| format!("<{}>", c.tag())).collect::<Vec<_>>().join(", ")
}
