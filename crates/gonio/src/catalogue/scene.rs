//! Scenes through the catalogue: Mitsuba 3's XML and `load_dict` structure
//! become a description ([`Obj`]); every object is checked against its
//! plugin's declarations, its nested BSDFs and textures are built first, and
//! then the object from them; the parts make a [`Scene`].

use super::{did_you_mean, load, load_in, plugins, texture, Build, PLUGINS};
use crate::bsdf::Bsdf;
use crate::error::{Error, Result};
use crate::params::{Dict, Value};
use crate::render::camera::Camera;
use crate::render::desc::{Category, Obj, Prop, Props};
use crate::render::emitter::Emitter;
use crate::render::film::Film;
use crate::render::scene::{self as parts, Overrides, Scene};
use crate::render::{dict, xml};
use std::collections::HashMap;
use std::sync::Arc;

/// What a `<scene>` may hold.
const SCENE_CHILDREN: &[Category] = &[Category::Shape, Category::Emitter, Category::Sensor, Category::Integrator, Category::Bsdf, Category::Texture];

/// Load a scene from an XML file with `-D name=value` definitions.
pub fn load_xml(path: &std::path::Path, defines: &[(String, String)], ov: &Overrides) -> Result<Scene> {
    scene(&xml::load_file(path, defines)?, ov)
}

/// Load a scene from a dictionary (`{"type": "scene", ...}`); relative files against `base_dir`.
pub fn load_dict(d: &Dict, base_dir: Option<std::path::PathBuf>, ov: &Overrides) -> Result<Scene> {
    scene(&dict::load_dict(d, base_dir, category_of)?, ov)
}

/// The kind of a dictionary's `type` name, as the catalogue declares it
/// (an unknown name is taken for a BSDF, whose loader then names it).
pub fn category_of(ty: &str) -> Category {
    if ty == "scene" {
        return Category::Scene;
    }
    PLUGINS.iter().find(|p| p.name == ty).map_or(Category::Bsdf, |p| p.kind)
}

/// The plugin of `o`'s category and type, the builder `pick` takes from it,
/// and `o`'s properties checked against the plugin's declarations.
fn plugin<'a, T>(o: &'a Obj, pick: impl Fn(&Build) -> Option<T>) -> Result<(T, Props<'a>)> {
    let found = plugins(o.category).filter(|p| p.name == o.ty).find_map(|p| pick(&p.build).map(|b| (p, b)));
    let Some((p, build)) = found else {
        let known: Vec<&str> = plugins(o.category).map(|p| p.name).collect();
        let hint = did_you_mean(&o.ty, known.iter().copied());
        return Err(o.err(format!("unknown {} type '{}'{hint} (known: {})", o.category.tag(), o.ty, known.join(", "))));
    };
    Ok((build, Props::check(o, p.params, p.children)?))
}

/// Build the scene `root` describes, rejecting every unknown plugin and
/// parameter with its location.
pub fn scene(root: &Obj, ov: &Overrides) -> Result<Scene> {
    Props::check(root, &[], SCENE_CHILDREN)?;
    let mut bsdfs: HashMap<String, Arc<dyn Bsdf>> = HashMap::new();
    let (mut shapes, mut emitters) = (vec![], vec![]);
    for o in root.children(Category::Shape) {
        let (build, p) = plugin(o, |b| if let Build::Shape(f) = b { Some(*f) } else { None })?;
        let lights: Vec<&Obj> = o.children(Category::Emitter).collect();
        let bsdf = match o.children(Category::Bsdf).collect::<Vec<_>>().as_slice() {
            // Mitsuba's default: diffuse 0.5, black for a shape that emits (lamps do not reflect).
            [] => {
                let d = Dict::new().with("type", Value::Str("diffuse".into()));
                let d = if lights.is_empty() { d } else { d.with("reflectance", Value::Float(0.0)) };
                load(&d)?.bsdf
            }
            [b] => bsdf_of(b, &mut bsdfs)?,
            [_, b, ..] => return Err(b.err("a shape takes one BSDF")),
        };
        let mut shape = build(&p, bsdf)?;
        if let Some(e) = lights.first() {
            if lights.len() > 1 {
                return Err(lights[1].err("a shape takes one emitter"));
            }
            if e.ty != "area" {
                return Err(e.err("only an 'area' emitter can be attached to a shape"));
            }
            let (_, ep) = plugin(e, |b| if let Build::Emitter(f) = b { Some(*f) } else { None })?;
            let tex = match e.get("radiance").map(|x| &x.value) {
                Some(Prop::Obj(t)) => Some(texture("area", &parts::AREA[0], &t.to_dict(), t.base_dir.as_deref()).map_err(|er| e.err(er))?),
                _ => None,
            };
            let radiance = parts::area_radiance(&ep, tex)?;
            if !(shape.area > 0.0) {
                return Err(o.err("an area light on a shape with zero area"));
            }
            shape.emitter = Some(emitters.len());
            emitters.push(Emitter::Area { shape: shapes.len(), radiance });
        }
        shapes.push(shape);
    }
    for o in root.children(Category::Emitter) {
        let (build, p) = plugin(o, |b| if let Build::Emitter(f) = b { Some(*f) } else { None })?;
        emitters.push(build(&p)?);
    }
    let sensors: Vec<&Obj> = root.children(Category::Sensor).collect();
    let sensor = match sensors.as_slice() {
        [s] => *s,
        [] => return Err(Error::Invalid(format!("{}: the scene has no <sensor> (add a perspective camera)", root.loc))),
        [_, s, ..] => return Err(s.err("only one sensor per scene is supported")),
    };
    if shapes.is_empty() && emitters.is_empty() {
        return Err(Error::Invalid(format!("{}: the scene is empty: it has no shapes and no emitters", root.loc)));
    }
    let integrator = match root.children(Category::Integrator).collect::<Vec<_>>().as_slice() {
        [] => parts::DEFAULT_INTEGRATOR,
        [i] => {
            let (build, p) = plugin(i, |b| if let Build::Integrator(f) = b { Some(*f) } else { None })?;
            build(&p)?
        }
        [_, i, ..] => return Err(i.err("only one integrator per scene")),
    };
    let (camera, film, mut spp, mut seed) = sensor_of(sensor)?;
    if let Some(s) = ov.spp {
        spp = s;
    }
    if let Some(s) = ov.seed {
        seed = s;
    }
    if spp == 0 {
        return Err(Error::Invalid("spp must be at least 1".into()));
    }
    Ok(Scene::new(shapes, emitters, camera, film, spp, seed, integrator))
}

/// A shape's BSDF; one with an `id` is built once and shared.
fn bsdf_of(o: &Obj, cache: &mut HashMap<String, Arc<dyn Bsdf>>) -> Result<Arc<dyn Bsdf>> {
    if let Some(b) = o.id.as_ref().and_then(|id| cache.get(id)) {
        return Ok(b.clone());
    }
    let b = load_in(&o.to_dict(), o.base_dir.as_deref()).map_err(|e| o.err(e))?.bsdf;
    if let Some(id) = &o.id {
        cache.insert(id.clone(), b.clone());
    }
    Ok(b)
}

/// The sensor's camera, its film (with its reconstruction filter) and its
/// sampler's samples per pixel and seed: the nested objects first.
fn sensor_of(o: &Obj) -> Result<(Camera, Film, u32, u64)> {
    let (camera_of, p) = plugin(o, |b| if let Build::Sensor(f) = b { Some(*f) } else { None })?;
    let film = match o.children(Category::Film).next() {
        None => parts::DEFAULT_FILM,
        Some(f) => {
            let (film_of, fp) = plugin(f, |b| if let Build::Film(f) = b { Some(*f) } else { None })?;
            let filter = match f.children(Category::Rfilter).next() {
                None => None,
                Some(r) => {
                    let (filter_of, rp) = plugin(r, |b| if let Build::Rfilter(f) = b { Some(*f) } else { None })?;
                    Some(filter_of(&rp)?)
                }
            };
            film_of(&fp, filter)?
        }
    };
    let (spp, seed) = match o.children(Category::Sampler).next() {
        None => parts::DEFAULT_SAMPLER,
        Some(s) => {
            let (sampler_of, sp) = plugin(s, |b| if let Build::Sampler(f) = b { Some(*f) } else { None })?;
            sampler_of(&sp)?
        }
    };
    Ok((camera_of(&p, &film)?, film, spp, seed))
}
