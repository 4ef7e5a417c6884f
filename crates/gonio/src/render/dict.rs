//! Scenes as dictionaries (Mitsuba 3's `load_dict`): `{"type": "scene",
//! "sensor": {...}, "light": {"type": "constant"}, "ball": {"type": "sphere",
//! "bsdf": {...}}}`. The category of each nested object follows from its
//! type name (the catalogue says which); `{"type": "ref", "id": "key"}`
//! refers to a top-level entry.

use super::desc::{Category, Entry, Loc, Obj, Prop};
use super::transform::Transform;
use crate::error::{Error, Result};
use crate::params::{Dict, Value};
use std::collections::HashMap;

/// The category of a `type` name (the catalogue's).
pub type CategoryOf = fn(&str) -> Category;

pub fn load_dict(d: &Dict, base_dir: Option<std::path::PathBuf>, category_of: CategoryOf) -> Result<Obj> {
    match d.type_name() {
        Some("scene") => {}
        Some(t) => return Err(Error::Invalid(format!("a scene dictionary needs \"type\": \"scene\", got '{t}'"))),
        None => return Err(Error::Invalid("a scene dictionary needs \"type\": \"scene\"".into())),
    }
    let mut ids: HashMap<String, Obj> = HashMap::new();
    // Top-level entries are addressable by their key (and by an explicit "id").
    let mut root = Obj { category: Category::Scene, ty: "scene".into(), id: None, loc: Loc("scene dict".into()), entries: vec![], base_dir: base_dir.clone() };
    for (k, v) in &d.0 {
        if k == "type" {
            continue;
        }
        let path = format!("scene dict['{k}']");
        let Value::Dict(inner) = v else {
            return Err(Error::Invalid(format!("{path}: a scene entry must be a dictionary with a 'type', got {}", v.describe())));
        };
        let o = object(inner, &path, &ids, &base_dir, category_of)?;
        ids.insert(k.clone(), o.clone());
        if let Some(id) = &o.id {
            ids.insert(id.clone(), o.clone());
        }
        root.entries.push(Entry { name: String::new(), value: Prop::Obj(o), loc: Loc(path) });
    }
    Ok(root)
}

fn object(d: &Dict, path: &str, ids: &HashMap<String, Obj>, base_dir: &Option<std::path::PathBuf>, category_of: CategoryOf) -> Result<Obj> {
    let ty = match d.get("type") {
        Some(Value::Str(s)) => s.clone(),
        _ => return Err(Error::Invalid(format!("{path}: needs a string 'type'"))),
    };
    if ty == "ref" {
        let Some(Value::Str(id)) = d.get("id") else { return Err(Error::Invalid(format!("{path}: a ref needs an 'id'"))) };
        return ids.get(id).cloned().ok_or_else(|| Error::Invalid(format!("{path}: no top-level entry '{id}' defined before this reference")));
    }
    let mut o = Obj { category: category_of(&ty), ty, id: None, loc: Loc(path.to_string()), entries: vec![], base_dir: base_dir.clone() };
    for (k, v) in &d.0 {
        if k == "type" {
            continue;
        }
        if k == "id" {
            if let Value::Str(s) = v {
                o.id = Some(s.clone());
                continue;
            }
        }
        let p = format!("{path}['{k}']");
        let value = prop(k, v, &p, ids, base_dir, category_of)?;
        o.entries.push(Entry { name: k.clone(), value, loc: Loc(p) });
    }
    Ok(o)
}

fn floats(l: &[Value]) -> Option<Vec<f64>> {
    l.iter().map(|x| x.as_f64()).collect()
}

fn prop(key: &str, v: &Value, path: &str, ids: &HashMap<String, Obj>, base_dir: &Option<std::path::PathBuf>, category_of: CategoryOf) -> Result<Prop> {
    Ok(match v {
        Value::Bool(b) => Prop::Bool(*b),
        Value::Int(i) => Prop::Int(*i),
        Value::Float(x) => Prop::Float(*x),
        Value::Str(s) => Prop::Str(s.clone()),
        Value::List(l) => {
            // A 4×4 nested list, 16 numbers (row-major) → a transform; 3 numbers → rgb/point.
            let flat: Option<Vec<f64>> = if l.len() == 4 && l.iter().all(|r| matches!(r, Value::List(x) if x.len() == 4)) {
                l.iter().map(|r| if let Value::List(x) = r { floats(x) } else { None }).collect::<Option<Vec<_>>>().map(|rows| rows.concat())
            } else {
                floats(l)
            };
            match flat {
                Some(n) if n.len() == 16 => {
                    let m = Transform::from_rows(&n.try_into().unwrap());
                    Prop::Transform(Transform::new(m).ok_or_else(|| Error::Invalid(format!("{path}: degenerate transform (not invertible)")))?)
                }
                Some(n) if n.len() == 3 => Prop::Rgb([n[0], n[1], n[2]]),
                Some(n) if n.len() == 1 => Prop::Float(n[0]),
                _ => return Err(Error::Invalid(format!("{path}: '{key}' must be 3 numbers (a colour or point) or a 4×4 matrix, got {}", v.describe()))),
            }
        }
        Value::Dict(inner) => match inner.type_name() {
            Some("rgb") | Some("spectrum") => match inner.get("value") {
                Some(x) if x.as_f64().is_some() => Prop::Rgb([x.as_f64().unwrap(); 3]),
                Some(Value::List(l)) if l.len() == 3 && floats(l).is_some() => {
                    let n = floats(l).unwrap();
                    Prop::Rgb([n[0], n[1], n[2]])
                }
                _ => return Err(Error::Invalid(format!("{path}: an rgb dictionary needs a 'value' of one or three numbers"))),
            },
            _ => Prop::Obj(object(inner, path, ids, base_dir, category_of)?),
        },
    })
}
