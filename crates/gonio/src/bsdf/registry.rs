//! The registry: every model's declaration, and loading a BSDF from a
//! Mitsuba-3-style dictionary.

use super::Bsdf;
use crate::error::{closest_names, Error, Result};
use crate::params::{Dict, ParamDecl, Params, Value};
use std::sync::Arc;

/// A model's declaration: what it is, where it comes from, its parameters.
#[derive(Debug)]
pub struct Model {
    /// The `type` name (Mitsuba 3's where the model is Mitsuba's).
    pub name: &'static str,
    /// One line: what the model is.
    pub summary: &'static str,
    /// The paper (or book section) its formulas come from.
    pub paper: &'static str,
    pub params: &'static [ParamDecl],
    /// Whether it can be anisotropic (with the right parameters).
    pub anisotropic: bool,
    /// Physically plausible: reciprocal and energy conserving for valid parameters.
    pub plausible: bool,
    /// Same dictionary, same BSDF as Mitsuba 3.
    pub mitsuba: bool,
    /// How many nested BSDF dictionaries it takes (blendbsdf: 2, twosided: 1 or 2).
    pub nested: usize,
    pub build: fn(&Params) -> Result<Arc<dyn Bsdf>>,
}

impl Model {
    pub fn param(&self, name: &str) -> Option<&'static ParamDecl> {
        self.params.iter().find(|p| p.name == name)
    }
}

static MODELS: &[&Model] = &[
    &super::diffuse::MODEL,
    &super::conductor::MODEL,
    &super::dielectric::MODEL,
    &super::roughconductor::MODEL,
    &super::roughdielectric::MODEL,
    &super::plastic::MODEL,
    &super::roughplastic::MODEL,
    &super::blendbsdf::MODEL,
    &super::twosided::MODEL,
    &super::principled::MODEL,
    &super::cook_torrance::MODEL,
    &super::phong_original::MODEL,
    &super::phong::MODEL,
    &super::blinn_phong::MODEL,
    &super::ward::MODEL,
    &super::lafortune::MODEL,
    &super::ashikhmin_shirley::MODEL,
    &super::oren_nayar::MODEL,
    &crate::measured::rgl::MODEL,
    &crate::measured::merl::MODEL,
    &super::tabulated::MODEL,
    &super::btf::MODEL,
    &super::subsurface::MODEL,
];

/// Every registered model.
pub fn models() -> &'static [&'static Model] {
    MODELS
}

pub fn model(name: &str) -> Result<&'static Model> {
    MODELS.iter().copied().find(|m| m.name == name).ok_or_else(|| Error::UnknownModel {
        name: name.to_string(),
        suggestions: closest_names(name, MODELS.iter().map(|m| m.name)),
    })
}

/// A BSDF together with the declaration and parameters it was built from.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub model: &'static Model,
    pub params: Params,
    pub dict: Dict,
    pub bsdf: Arc<dyn Bsdf>,
}

/// Build a BSDF from a dictionary such as `{"type": "diffuse", "reflectance": 0.3}`.
pub fn load(dict: &Dict) -> Result<Loaded> {
    load_in(dict, None)
}

/// As [`load`], resolving relative file names against `base_dir`.
pub fn load_in(dict: &Dict, base_dir: Option<&std::path::Path>) -> Result<Loaded> {
    let ty = match dict.get("type") {
        Some(Value::Str(s)) => s.as_str(),
        Some(v) => return Err(Error::Invalid(format!("a BSDF's 'type' must be a string, got {}", v.describe()))),
        None => return Err(Error::Invalid("a BSDF dictionary needs a 'type' (e.g. {\"type\": \"diffuse\"})".into())),
    };
    let m = model(ty)?;
    let mut params = Params::parse(m.name, m.params, dict, m.nested)?;
    params.base_dir = base_dir.map(|p| p.to_path_buf());
    let bsdf = (m.build)(&params)?;
    Ok(Loaded { model: m, params, dict: dict.clone(), bsdf })
}

/// Build the nested BSDFs of a parameter set (declared `bsdf` parameters
/// first, then unnamed nested dictionaries, in order).
pub fn load_nested(params: &Params) -> Result<Vec<Arc<dyn Bsdf>>> {
    let mut out = vec![];
    for d in params.decls.iter().filter(|d| d.kind == crate::params::Kind::Bsdf) {
        if let Some(inner) = params.bsdf_dict(d.name) {
            out.push(load_in(&inner, params.base_dir.as_deref()).map_err(|e| nest_err(params.model, d.name, e))?.bsdf);
        }
    }
    for (name, inner) in &params.nested {
        out.push(load_in(inner, params.base_dir.as_deref()).map_err(|e| nest_err(params.model, name, e))?.bsdf);
    }
    Ok(out)
}

fn nest_err(model: &str, name: &str, e: Error) -> Error {
    Error::Invalid(format!("{model}: in nested BSDF '{name}': {e}"))
}
