//! Parameter declarations and the validated parameter set.
//!
//! Every model declares its parameters once ([`ParamDecl`]: name, kind,
//! default, valid range, slider range, one-line doc). That one declaration
//! drives the dictionary loader and its validation errors, the Python
//! docstrings, the fitter's bounds and the explorer's controls.

use crate::color::Rgb;
use crate::error::{closest_names, Error, Result};
use crate::texture::{Tex, UvTransform};

/// A value in a Mitsuba-style dictionary, as it arrives from Python, JSON or XML.
#[derive(Clone, Debug)]
pub enum Value {
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    List(Vec<Value>),
    Dict(Dict),
}

impl Value {
    pub fn describe(&self) -> String {
        match self {
            Value::Bool(b) => format!("the boolean {b}"),
            Value::Int(i) => format!("the integer {i}"),
            Value::Float(x) => format!("the number {x}"),
            Value::Str(s) => format!("the string '{s}'"),
            Value::List(l) => format!("a list of {} items", l.len()),
            Value::Dict(d) => match d.type_name() {
                Some(t) => format!("a dictionary of type '{t}'"),
                None => "a dictionary".to_string(),
            },
        }
    }
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Float(x) => Some(*x),
            Value::Int(i) => Some(*i as f64),
            _ => None,
        }
    }
}

/// An ordered dictionary (Python and XML order matter for nested BSDFs).
#[derive(Clone, Debug, Default)]
pub struct Dict(pub Vec<(String, Value)>);

impl Dict {
    pub fn new() -> Dict {
        Dict(Vec::new())
    }
    pub fn get(&self, key: &str) -> Option<&Value> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }
    pub fn set(&mut self, key: impl Into<String>, value: Value) -> &mut Self {
        let key = key.into();
        if let Some(slot) = self.0.iter_mut().find(|(k, _)| *k == key) {
            slot.1 = value;
        } else {
            self.0.push((key, value));
        }
        self
    }
    pub fn with(mut self, key: &str, value: Value) -> Self {
        self.set(key, value);
        self
    }
    pub fn type_name(&self) -> Option<&str> {
        match self.get("type") {
            Some(Value::Str(s)) => Some(s),
            _ => None,
        }
    }
}

/// What a parameter holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    Float,
    Int,
    Bool,
    /// An RGB colour: a number (grey), three numbers, or `{"type": "rgb", "value": ...}`.
    Rgb,
    /// One of a fixed set of names.
    Enum(&'static [&'static str]),
    /// A free string.
    Str,
    /// A path to a file.
    File,
    /// An index of refraction: a number or a name of `materials::IORS`.
    Ior,
    /// A texture's affine map of (u, v) (Mitsuba's `to_uv`): 6 or 9 numbers, row-major.
    UvTransform,
    /// A scene's point or vector (`<point>`, `<vector>`, three numbers).
    Point,
    /// A scene's 4×4 transform (`<transform>`, a 4×4 nested list).
    Transform,
}

impl Kind {
    pub fn name(&self) -> &'static str {
        match self {
            Kind::Float => "float",
            Kind::Int => "int",
            Kind::Bool => "bool",
            Kind::Rgb => "rgb",
            Kind::Enum(_) => "enum",
            Kind::Str => "string",
            Kind::File => "file",
            Kind::Ior => "ior",
            Kind::UvTransform => "uv_transform",
            Kind::Point => "point",
            Kind::Transform => "transform",
        }
    }
}

/// A declared default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Default {
    /// No default: absent unless given (e.g. `eta` of `conductor`, which
    /// otherwise comes from `material`).
    None,
    Float(f64),
    Int(i64),
    Bool(bool),
    Rgb([f64; 3]),
    Str(&'static str),
}

/// One parameter declaration.
#[derive(Clone, Copy, Debug)]
pub struct ParamDecl {
    pub name: &'static str,
    pub kind: Kind,
    pub default: Default,
    /// Valid range (inclusive) for numbers and each RGB channel.
    pub min: f64,
    pub max: f64,
    /// The range a person or a fitter explores (slider and bound).
    pub ui_min: f64,
    pub ui_max: f64,
    /// Whether a texture may stand for the value (spatially varying BRDF).
    pub texture: bool,
    pub doc: &'static str,
}

impl ParamDecl {
    pub const fn float(name: &'static str, default: f64, min: f64, max: f64, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::Float, default: Default::Float(default), min, max, ui_min: min, ui_max: max, texture: false, doc }
    }
    pub const fn rgb(name: &'static str, default: f64, min: f64, max: f64, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::Rgb, default: Default::Rgb([default, default, default]), min, max, ui_min: min, ui_max: max, texture: true, doc }
    }
    pub const fn rgb3(name: &'static str, default: [f64; 3], min: f64, max: f64, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::Rgb, default: Default::Rgb(default), min, max, ui_min: min, ui_max: max, texture: true, doc }
    }
    pub const fn boolean(name: &'static str, default: bool, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::Bool, default: Default::Bool(default), min: 0.0, max: 1.0, ui_min: 0.0, ui_max: 1.0, texture: false, doc }
    }
    pub const fn int(name: &'static str, default: i64, min: f64, max: f64, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::Int, default: Default::Int(default), min, max, ui_min: min, ui_max: max, texture: false, doc }
    }
    pub const fn choice(name: &'static str, options: &'static [&'static str], default: &'static str, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::Enum(options), default: Default::Str(default), min: 0.0, max: 0.0, ui_min: 0.0, ui_max: 0.0, texture: false, doc }
    }
    pub const fn ior(name: &'static str, default: &'static str, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::Ior, default: Default::Str(default), min: 1e-3, max: 100.0, ui_min: 1.0, ui_max: 3.0, texture: false, doc }
    }
    pub const fn file(name: &'static str, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::File, default: Default::None, min: 0.0, max: 0.0, ui_min: 0.0, ui_max: 0.0, texture: false, doc }
    }
    pub const fn string(name: &'static str, default: &'static str, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::Str, default: Default::Str(default), min: 0.0, max: 0.0, ui_min: 0.0, ui_max: 0.0, texture: false, doc }
    }
    pub const fn uv_transform(name: &'static str, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::UvTransform, default: Default::None, min: 0.0, max: 0.0, ui_min: 0.0, ui_max: 0.0, texture: false, doc }
    }
    pub const fn point(name: &'static str, default: [f64; 3], doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::Point, default: Default::Rgb(default), min: f64::NEG_INFINITY, max: f64::INFINITY, ui_min: 0.0, ui_max: 0.0, texture: false, doc }
    }
    pub const fn transform(name: &'static str, doc: &'static str) -> ParamDecl {
        ParamDecl { name, kind: Kind::Transform, default: Default::None, min: 0.0, max: 0.0, ui_min: 0.0, ui_max: 0.0, texture: false, doc }
    }
    /// Same declaration without a default (the parameter is optional).
    pub const fn optional(mut self) -> ParamDecl {
        self.default = Default::None;
        self
    }
    /// Narrower slider / fitter range than the valid range.
    pub const fn ui(mut self, lo: f64, hi: f64) -> ParamDecl {
        self.ui_min = lo;
        self.ui_max = hi;
        self
    }
    pub const fn no_texture(mut self) -> ParamDecl {
        self.texture = false;
        self
    }
    pub const fn textured(mut self) -> ParamDecl {
        self.texture = true;
        self
    }
}

/// A validated value.
#[derive(Clone, Debug)]
pub enum Parsed {
    Float(f32),
    Int(i64),
    Bool(bool),
    Rgb(Rgb),
    Str(String),
    Tex(Tex),
    Uv(UvTransform),
}

/// Builds the texture that a texturable parameter's dictionary describes
/// (the catalogue's loader: parameters never know which textures exist).
pub type TextureBuilder<'a> = &'a dyn Fn(&ParamDecl, &Dict) -> Result<Tex>;

/// A model's parameters after validation against its declarations.
#[derive(Clone, Debug)]
pub struct Params {
    pub model: &'static str,
    pub decls: &'static [ParamDecl],
    values: Vec<(&'static str, Parsed)>,
    /// Nested BSDF dictionaries not bound to a declared name, in order.
    pub nested: Vec<(String, Dict)>,
    /// Folder that relative file names are resolved against.
    pub base_dir: Option<std::path::PathBuf>,
}

fn in_range(model: &str, d: &ParamDecl, x: f64) -> Result<()> {
    if !x.is_finite() {
        return Err(Error::value(model, d.name, format!("must be finite, got {x}")));
    }
    if x < d.min || x > d.max {
        return Err(Error::value(model, d.name, format!("{x} is out of its range [{}, {}]", d.min, d.max)));
    }
    Ok(())
}

fn type_err(model: &str, d: &ParamDecl, expected: &str, v: &Value) -> Error {
    Error::ParameterType { model: model.into(), name: d.name.into(), expected: expected.into(), got: v.describe() }
}

/// Parse an RGB value: a number, a list of three, or {"type": "rgb", "value": ...}.
pub fn parse_rgb(model: &str, d: &ParamDecl, v: &Value) -> Result<Option<Rgb>> {
    let rgb = match v {
        Value::Float(_) | Value::Int(_) => {
            let x = v.as_f64().unwrap();
            [x, x, x]
        }
        Value::List(l) if l.len() == 3 && l.iter().all(|x| x.as_f64().is_some()) => {
            [l[0].as_f64().unwrap(), l[1].as_f64().unwrap(), l[2].as_f64().unwrap()]
        }
        Value::Dict(dict) if matches!(dict.type_name(), Some("rgb") | Some("spectrum")) => {
            let inner = dict.get("value").ok_or_else(|| Error::value(model, d.name, "an 'rgb' dictionary needs a 'value'"))?;
            return parse_rgb(model, d, inner);
        }
        Value::Dict(_) => return Ok(None),
        _ => return Err(type_err(model, d, "a number, three numbers or an rgb dictionary", v)),
    };
    for x in rgb {
        in_range(model, d, x)?;
    }
    Ok(Some(Rgb::new(rgb[0] as f32, rgb[1] as f32, rgb[2] as f32)))
}

impl Params {
    /// Validate `dict` against `decls`, building the textures it holds with
    /// `texture`. Keys `type` and `id` are reserved.
    pub fn parse(model: &'static str, decls: &'static [ParamDecl], dict: &Dict, nested_allowed: usize, texture: TextureBuilder) -> Result<Params> {
        let mut p = Params { model, decls, values: Vec::new(), nested: Vec::new(), base_dir: None };
        for (key, v) in &dict.0 {
            if key == "type" || key == "id" {
                continue;
            }
            let Some(d) = decls.iter().find(|d| d.name == key) else {
                if let Value::Dict(inner) = v {
                    if nested_allowed > p.nested.len() && inner.type_name().is_some() {
                        p.nested.push((key.clone(), inner.clone()));
                        continue;
                    }
                }
                return Err(Error::UnknownParameter {
                    model: model.into(),
                    name: key.clone(),
                    suggestions: closest_names(key, decls.iter().map(|d| d.name)),
                });
            };
            let parsed = Self::parse_one(model, d, v, texture)?;
            p.values.push((d.name, parsed));
        }
        Ok(p)
    }

    fn parse_one(model: &str, d: &ParamDecl, v: &Value, texture: TextureBuilder) -> Result<Parsed> {
        Ok(match d.kind {
            Kind::Float => match v {
                Value::Float(_) | Value::Int(_) => {
                    let x = v.as_f64().unwrap();
                    in_range(model, d, x)?;
                    Parsed::Float(x as f32)
                }
                Value::Dict(td) if d.texture => Parsed::Tex(texture(d, td)?),
                _ => return Err(type_err(model, d, "a number", v)),
            },
            Kind::Int => match v {
                Value::Int(i) => {
                    in_range(model, d, *i as f64)?;
                    Parsed::Int(*i)
                }
                Value::Float(x) if x.fract() == 0.0 => {
                    in_range(model, d, *x)?;
                    Parsed::Int(*x as i64)
                }
                _ => return Err(type_err(model, d, "an integer", v)),
            },
            Kind::Bool => match v {
                Value::Bool(b) => Parsed::Bool(*b),
                Value::Str(s) if s == "true" || s == "false" => Parsed::Bool(s == "true"),
                _ => return Err(type_err(model, d, "true or false", v)),
            },
            Kind::Rgb => match parse_rgb(model, d, v)? {
                Some(c) => Parsed::Rgb(c),
                None => match v {
                    Value::Dict(td) if d.texture => Parsed::Tex(texture(d, td)?),
                    _ => return Err(type_err(model, d, "a number, three numbers or an rgb dictionary", v)),
                },
            },
            Kind::Enum(options) => match v {
                Value::Str(s) => {
                    if let Some(o) = options.iter().find(|o| o.eq_ignore_ascii_case(s)) {
                        Parsed::Str(o.to_string())
                    } else {
                        let sugg = closest_names(s, options.iter().copied());
                        let hint = if sugg.is_empty() { String::new() } else { format!(" (did you mean '{}'?)", sugg[0]) };
                        return Err(Error::value(model, d.name, format!("'{s}' is not one of {}{hint}", options.join(", "))));
                    }
                }
                _ => return Err(type_err(model, d, &format!("one of {}", options.join(", ")), v)),
            },
            Kind::Str | Kind::File => match v {
                Value::Str(s) => Parsed::Str(s.clone()),
                _ => return Err(type_err(model, d, "a string", v)),
            },
            Kind::Ior => match v {
                Value::Float(_) | Value::Int(_) => {
                    let x = v.as_f64().unwrap();
                    in_range(model, d, x)?;
                    Parsed::Float(x as f32)
                }
                Value::Str(s) => match crate::materials::ior(s) {
                    Some(x) => Parsed::Float(x),
                    None => {
                        let sugg = closest_names(s, crate::materials::IORS.iter().map(|(n, _)| *n));
                        let hint = if sugg.is_empty() { String::new() } else { format!(" (did you mean '{}'?)", sugg[0]) };
                        return Err(Error::value(model, d.name, format!("unknown material '{s}' for an index of refraction{hint}")));
                    }
                },
                _ => return Err(type_err(model, d, "a number or a material name", v)),
            },
            Kind::UvTransform => {
                let nums: Vec<f32> = match v {
                    Value::List(l) => l.iter().filter_map(|x| x.as_f64()).map(|x| x as f32).collect(),
                    _ => vec![],
                };
                if nums.len() != 6 && nums.len() != 9 {
                    return Err(Error::value(model, d.name, "must be 6 or 9 numbers (a row-major affine matrix)"));
                }
                Parsed::Uv(UvTransform([[nums[0], nums[1], nums[2]], [nums[3], nums[4], nums[5]]]))
            }
            Kind::Point | Kind::Transform => return Err(Error::value(model, d.name, "is a scene property, not one of a dictionary")),
        })
    }

    fn decl(&self, name: &str) -> &'static ParamDecl {
        self.decls.iter().find(|d| d.name == name).unwrap_or_else(|| panic!("{}: '{name}' is not declared", self.model))
    }

    pub fn get(&self, name: &str) -> Option<&Parsed> {
        self.values.iter().find(|(n, _)| *n == name).map(|(_, v)| v)
    }

    /// Whether the user gave this parameter.
    pub fn has(&self, name: &str) -> bool {
        self.get(name).is_some()
    }

    /// Value as given, or the declared default.
    pub fn value(&self, name: &str) -> Option<Parsed> {
        if let Some(v) = self.get(name) {
            return Some(v.clone());
        }
        let d = self.decl(name);
        match d.default {
            Default::None => None,
            Default::Float(x) => Some(match d.kind {
                Kind::Rgb => Parsed::Rgb(Rgb::splat(x as f32)),
                _ => Parsed::Float(x as f32),
            }),
            Default::Int(i) => Some(Parsed::Int(i)),
            Default::Bool(b) => Some(Parsed::Bool(b)),
            Default::Rgb(c) => Some(Parsed::Rgb(Rgb::new(c[0] as f32, c[1] as f32, c[2] as f32))),
            Default::Str(s) => Some(match d.kind {
                Kind::Ior => Parsed::Float(crate::materials::ior(s).unwrap_or_else(|| s.parse().unwrap_or(1.0))),
                _ => Parsed::Str(s.to_string()),
            }),
        }
    }

    fn missing(&self, name: &str) -> Error {
        Error::value(self.model, name, "is required")
    }

    pub fn float(&self, name: &str) -> Result<f32> {
        match self.value(name) {
            Some(Parsed::Float(x)) => Ok(x),
            Some(Parsed::Int(i)) => Ok(i as f32),
            Some(Parsed::Tex(_)) => Err(Error::value(self.model, name, "a texture is not supported here; give a number")),
            Some(_) => unreachable!("{}: '{name}' is not a float", self.model),
            None => Err(self.missing(name)),
        }
    }
    pub fn opt_float(&self, name: &str) -> Result<Option<f32>> {
        if self.value(name).is_none() {
            return Ok(None);
        }
        self.float(name).map(Some)
    }
    pub fn int(&self, name: &str) -> Result<i64> {
        match self.value(name) {
            Some(Parsed::Int(i)) => Ok(i),
            _ => Err(self.missing(name)),
        }
    }
    pub fn boolean(&self, name: &str) -> Result<bool> {
        match self.value(name) {
            Some(Parsed::Bool(b)) => Ok(b),
            _ => Err(self.missing(name)),
        }
    }
    pub fn rgb(&self, name: &str) -> Result<Rgb> {
        match self.value(name) {
            Some(Parsed::Rgb(c)) => Ok(c),
            Some(Parsed::Float(x)) => Ok(Rgb::splat(x)),
            Some(Parsed::Tex(_)) => Err(Error::value(self.model, name, "a texture is not supported here; give a colour")),
            _ => Err(self.missing(name)),
        }
    }
    pub fn opt_rgb(&self, name: &str) -> Result<Option<Rgb>> {
        if self.value(name).is_none() {
            return Ok(None);
        }
        self.rgb(name).map(Some)
    }
    /// An RGB parameter that may be textured.
    pub fn tex(&self, name: &str) -> Result<Tex> {
        match self.value(name) {
            Some(Parsed::Tex(t)) => Ok(t),
            Some(Parsed::Rgb(c)) => Ok(Tex::Const(c)),
            Some(Parsed::Float(x)) => Ok(Tex::Const(Rgb::splat(x))),
            _ => Err(self.missing(name)),
        }
    }
    pub fn opt_tex(&self, name: &str) -> Result<Option<Tex>> {
        if self.value(name).is_none() {
            return Ok(None);
        }
        self.tex(name).map(Some)
    }
    /// A `to_uv` transform; the identity when not given.
    pub fn uv_transform(&self, name: &str) -> UvTransform {
        match self.value(name) {
            Some(Parsed::Uv(t)) => t,
            _ => UvTransform::IDENTITY,
        }
    }
    pub fn string(&self, name: &str) -> Result<String> {
        match self.value(name) {
            Some(Parsed::Str(s)) => Ok(s),
            _ => Err(self.missing(name)),
        }
    }
    pub fn opt_string(&self, name: &str) -> Option<String> {
        match self.value(name) {
            Some(Parsed::Str(s)) => Some(s),
            _ => None,
        }
    }
    /// A file parameter resolved against `base_dir`.
    pub fn path(&self, name: &str) -> Result<std::path::PathBuf> {
        let s = self.string(name)?;
        let p = std::path::PathBuf::from(&s);
        Ok(match (&self.base_dir, p.is_relative()) {
            (Some(b), true) => b.join(p),
            _ => p,
        })
    }
    /// The given values, for `repr` and round trips.
    pub fn given(&self) -> &[(&'static str, Parsed)] {
        &self.values
    }

    pub fn error(&self, name: &str, reason: impl Into<String>) -> Error {
        Error::value(self.model, name, reason)
    }
}
