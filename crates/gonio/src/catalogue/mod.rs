//! The catalogue: every plugin gonio builds from a dictionary or a scene, of
//! every kind (BSDF, texture, shape, emitter, sensor, film, reconstruction
//! filter, sampler, integrator), declared once as `{name, kind, params,
//! build}` ([`Plugin`]) in [`PLUGINS`], and the loader that builds them:
//! an object is checked against its plugin's [`ParamDecl`]s, its nested
//! objects (BSDFs, textures; a shape's BSDF, a film's filter) are built
//! first, and then the plugin from them ([`load`], [`scene`]).
//!
//! The catalogue stands above the models (`bsdf/`, `measured/`,
//! `microsurface/`) and the renderer's parts (`render/`): they declare their
//! plugins and never name it; it lists them. Everything that asks "which
//! plugins exist" (the loader and its "did you mean" errors, Python's
//! `gonio.models()` and `gonio.plugins()`, the docs, the explorer's sliders)
//! asks it. There is no global registry and no set-up call.
//!
//! Adding a plugin is one declaration and one entry here: a BSDF model file
//! declares its `MODEL` (its parameters as [`ParamDecl`]s and its build
//! function) and [`PLUGINS`] gets `Plugin::bsdf(&bsdf::NAME::MODEL)`; a
//! texture or scene plugin declares its parameters and build function beside
//! its code (`render/bitmap.rs`, `render/scene.rs`) and gets one entry.

use crate::bsdf::{Bsdf, Build as BsdfBuild, Model};
use crate::error::{closest_names, did_you_mean, Error, Result};
use crate::params::{Dict, ParamDecl, Params, Value};
use crate::render::camera::Camera;
use crate::render::desc::{Category, Props};
use crate::render::emitter::Emitter;
use crate::render::film::{Film, Filter};
use crate::render::scene::{self as parts, Integrator};
use crate::render::shape::Shape;
use crate::texture::{Checkerboard, Tex, Texture};
use crate::{bsdf, measured, render};

pub mod scene;
use std::path::Path;
use std::sync::Arc;

/// One plugin: its `type` name, its kind (the XML tag it stands under), its
/// parameters and how it is built.
#[derive(Debug)]
pub struct Plugin {
    pub name: &'static str,
    pub kind: Category,
    pub params: &'static [ParamDecl],
    /// The categories of the objects a scene may nest in it (a shape's
    /// `<bsdf>`, a sensor's `<film>`); BSDFs and textures nest through `params`.
    pub children: &'static [Category],
    pub build: Build,
}

/// How a plugin is built, by kind.
#[derive(Debug)]
pub enum Build {
    /// A BSDF model, with its card (summary, paper, flags) and build function.
    Bsdf(&'static Model),
    /// A texture, from its validated parameters.
    Texture(fn(&Params) -> Result<Arc<dyn Texture>>),
    /// A shape, from its checked properties and its BSDF (built first).
    Shape(fn(&Props, Arc<dyn Bsdf>) -> Result<Shape>),
    Emitter(fn(&Props) -> Result<Emitter>),
    /// A sensor's camera, for its film (built first).
    Sensor(fn(&Props, &Film) -> Result<Camera>),
    /// A film, with its reconstruction filter (built first; `None`: the default).
    Film(fn(&Props, Option<Filter>) -> Result<Film>),
    Rfilter(fn(&Props) -> Result<Filter>),
    /// A sampler's samples per pixel and seed.
    Sampler(fn(&Props) -> Result<(u32, u64)>),
    Integrator(fn(&Props) -> Result<Integrator>),
}

impl Plugin {
    /// A BSDF model's entry: its name and parameters are the model's own.
    const fn bsdf(m: &'static Model) -> Plugin {
        Plugin { name: m.name, kind: Category::Bsdf, params: m.params, children: &[], build: Build::Bsdf(m) }
    }
    const fn texture(name: &'static str, params: &'static [ParamDecl], build: fn(&Params) -> Result<Arc<dyn Texture>>) -> Plugin {
        Plugin { name, kind: Category::Texture, params, children: &[], build: Build::Texture(build) }
    }
    const fn shape(name: &'static str, params: &'static [ParamDecl], build: fn(&Props, Arc<dyn Bsdf>) -> Result<Shape>) -> Plugin {
        Plugin { name, kind: Category::Shape, params, children: &[Category::Bsdf, Category::Emitter], build: Build::Shape(build) }
    }
    const fn emitter(name: &'static str, params: &'static [ParamDecl], build: fn(&Props) -> Result<Emitter>) -> Plugin {
        Plugin { name, kind: Category::Emitter, params, children: &[], build: Build::Emitter(build) }
    }
    const fn sensor(name: &'static str, params: &'static [ParamDecl], build: fn(&Props, &Film) -> Result<Camera>) -> Plugin {
        Plugin { name, kind: Category::Sensor, params, children: &[Category::Film, Category::Sampler], build: Build::Sensor(build) }
    }
    const fn rfilter(name: &'static str, params: &'static [ParamDecl], build: fn(&Props) -> Result<Filter>) -> Plugin {
        Plugin { name, kind: Category::Rfilter, params, children: &[], build: Build::Rfilter(build) }
    }
    const fn integrator(name: &'static str, params: &'static [ParamDecl], build: fn(&Props) -> Result<Integrator>) -> Plugin {
        Plugin { name, kind: Category::Integrator, params, children: &[], build: Build::Integrator(build) }
    }
}

/// Every plugin, in the order `gonio.models()` and the docs list them.
pub static PLUGINS: &[Plugin] = &[
    Plugin::bsdf(&bsdf::diffuse::MODEL),
    Plugin::bsdf(&bsdf::conductor::MODEL),
    Plugin::bsdf(&bsdf::dielectric::MODEL),
    Plugin::bsdf(&bsdf::roughconductor::MODEL),
    Plugin::bsdf(&bsdf::roughdielectric::MODEL),
    Plugin::bsdf(&bsdf::plastic::MODEL),
    Plugin::bsdf(&bsdf::roughplastic::MODEL),
    Plugin::bsdf(&bsdf::blendbsdf::MODEL),
    Plugin::bsdf(&bsdf::twosided::MODEL),
    Plugin::bsdf(&bsdf::principled::MODEL),
    Plugin::bsdf(&bsdf::cook_torrance::MODEL),
    Plugin::bsdf(&bsdf::phong_original::MODEL),
    Plugin::bsdf(&bsdf::phong::MODEL),
    Plugin::bsdf(&bsdf::blinn_phong::MODEL),
    Plugin::bsdf(&bsdf::ward::MODEL),
    Plugin::bsdf(&bsdf::lafortune::MODEL),
    Plugin::bsdf(&bsdf::ashikhmin_shirley::MODEL),
    Plugin::bsdf(&bsdf::oren_nayar::MODEL),
    Plugin::bsdf(&measured::rgl::MODEL),
    Plugin::bsdf(&measured::merl::MODEL),
    Plugin::bsdf(&bsdf::tabulated::MODEL),
    Plugin::bsdf(&bsdf::btf::MODEL),
    Plugin::bsdf(&bsdf::subsurface::MODEL),
    Plugin::texture("checkerboard", CHECKERBOARD, checkerboard),
    Plugin::texture("bitmap", render::bitmap::PARAMS, render::bitmap::build),
    Plugin::shape("sphere", parts::SPHERE, parts::sphere),
    Plugin::shape("rectangle", parts::UNIT_SHAPE, parts::rectangle),
    Plugin::shape("disk", parts::UNIT_SHAPE, parts::disk),
    Plugin::shape("cube", parts::UNIT_SHAPE, parts::cube),
    Plugin::shape("obj", parts::OBJ, parts::obj),
    Plugin::shape("ply", parts::PLY, parts::ply),
    Plugin::shape("serialized", parts::SERIALIZED, parts::serialized),
    Plugin::emitter("point", parts::POINT, parts::point),
    Plugin::emitter("directional", parts::DIRECTIONAL, parts::directional),
    Plugin::emitter("spot", parts::SPOT, parts::spot),
    Plugin { name: "area", kind: Category::Emitter, params: parts::AREA, children: &[Category::Texture], build: Build::Emitter(parts::area) },
    Plugin::emitter("constant", parts::CONSTANT, parts::constant),
    Plugin::emitter("envmap", parts::ENVMAP, parts::envmap),
    Plugin::sensor("perspective", parts::PERSPECTIVE, parts::perspective),
    Plugin::sensor("orthographic", parts::ORTHOGRAPHIC, parts::orthographic),
    Plugin { name: "hdrfilm", kind: Category::Film, params: parts::HDRFILM, children: &[Category::Rfilter], build: Build::Film(parts::hdrfilm) },
    Plugin::rfilter("box", parts::BOX, parts::box_filter),
    Plugin::rfilter("gaussian", parts::GAUSSIAN, parts::gaussian),
    Plugin { name: "independent", kind: Category::Sampler, params: parts::INDEPENDENT, children: &[], build: Build::Sampler(parts::independent) },
    Plugin::integrator("direct", parts::DIRECT, parts::direct),
    Plugin::integrator("path", parts::PATH, parts::path),
];

/// gonio's `checkerboard` (Mitsuba 3's parameters).
static CHECKERBOARD: &[ParamDecl] = &[
    ParamDecl::rgb("color0", 0.4, f64::NEG_INFINITY, f64::INFINITY, "colour of the cells where ⌊u⌋ + ⌊v⌋ is even").no_texture(),
    ParamDecl::rgb("color1", 0.2, f64::NEG_INFINITY, f64::INFINITY, "colour of the other cells").no_texture(),
    ParamDecl::uv_transform("to_uv", "affine map of (u, v) before the lookup"),
];

fn checkerboard(p: &Params) -> Result<Arc<dyn Texture>> {
    Ok(Arc::new(Checkerboard { color0: p.rgb("color0")?, color1: p.rgb("color1")?, to_uv: p.uv_transform("to_uv") }))
}

/// The plugins of one kind.
pub fn plugins(kind: Category) -> impl Iterator<Item = &'static Plugin> {
    PLUGINS.iter().filter(move |p| p.kind == kind)
}

/// Every BSDF model.
pub fn models() -> Vec<&'static Model> {
    PLUGINS
        .iter()
        .filter_map(|p| match p.build {
            Build::Bsdf(m) => Some(m),
            _ => None,
        })
        .collect()
}

/// The BSDF model of that `type` name, or an error suggesting the closest names.
pub fn model(name: &str) -> Result<&'static Model> {
    models().into_iter().find(|m| m.name == name).ok_or_else(|| Error::UnknownModel {
        name: name.to_string(),
        suggestions: closest_names(name, plugins(Category::Bsdf).map(|p| p.name)),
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
pub fn load_in(dict: &Dict, base_dir: Option<&Path>) -> Result<Loaded> {
    let ty = match dict.get("type") {
        Some(Value::Str(s)) => s.as_str(),
        Some(v) => return Err(Error::Invalid(format!("a BSDF's 'type' must be a string, got {}", v.describe()))),
        None => return Err(Error::Invalid("a BSDF dictionary needs a 'type' (e.g. {\"type\": \"diffuse\"})".into())),
    };
    let m = model(ty)?;
    let mut params = Params::parse(m.name, m.params, dict, m.nested, &|decl, d| texture(m.name, decl, d, base_dir))?;
    params.base_dir = base_dir.map(Path::to_path_buf);
    let bsdf = match m.build {
        BsdfBuild::Leaf(build) => build(&params)?,
        BsdfBuild::Nested { build, defaults } => {
            let mut nested = Vec::with_capacity(params.nested.len());
            for (name, inner) in &params.nested {
                let b = load_in(inner, base_dir).map_err(|e| Error::Invalid(format!("{}: in nested BSDF '{name}': {e}", m.name)))?;
                nested.push(b.bsdf);
            }
            if nested.is_empty() {
                for ty in defaults {
                    nested.push(load(&Dict::new().with("type", Value::Str(ty.to_string())))?.bsdf);
                }
            }
            build(&params, nested)?
        }
    };
    Ok(Loaded { model: m, params, dict: dict.clone(), bsdf })
}

/// Build the texture `d` describes, for parameter `decl` of plugin `owner`
/// (errors name both); relative file names against `base_dir`.
pub fn texture(owner: &str, decl: &ParamDecl, d: &Dict, base_dir: Option<&Path>) -> Result<Tex> {
    let ty = d.type_name().unwrap_or("");
    let found = PLUGINS.iter().find_map(|p| match p.build {
        Build::Texture(build) if p.name == ty => Some((p, build)),
        _ => None,
    });
    let Some((plugin, build)) = found else {
        let known: Vec<&str> = plugins(Category::Texture).map(|p| p.name).collect();
        let hint = did_you_mean(ty, known.iter().copied());
        return Err(Error::value(owner, decl.name, format!("unknown texture type '{ty}'{hint} (known: {})", known.join(", "))));
    };
    let built = Params::parse(plugin.name, plugin.params, d, 0, &|inner, td| texture(plugin.name, inner, td, base_dir)).and_then(|mut p| {
        p.base_dir = base_dir.map(Path::to_path_buf);
        build(&p)
    });
    built.map(Tex::Map).map_err(|e| Error::value(owner, decl.name, e.to_string()))
}
