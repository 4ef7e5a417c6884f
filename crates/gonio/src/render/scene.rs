//! The scene: shapes and their BSDFs, a BVH, emitters, the sensor, film,
//! sampler and integrator settings, built from a description ([`Obj`]),
//! rejecting every unknown plugin and parameter with its location.

use super::bvh::{Aabb, Bvh, Tree, Tri};
use super::camera::{Camera, Projection};
use super::desc::{Category, Obj, Prop};
use super::emitter::Emitter;
use super::envmap::Envmap;
use super::film::{Film, Filter};
use super::mesh::{self, Mesh};
use super::ray::Ray;
use super::shape::{Geometry, Interaction, Shape, Sphere};
use super::transform::Transform;
use crate::bsdf::Bsdf;
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::Vec3;
use crate::params::ParamDecl;
use crate::texture::Tex;
use std::collections::HashMap;
use std::sync::Arc;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Integrator {
    /// Mitsuba's `direct`: MIS of emitter and BSDF samples at the first hit.
    Direct { emitter_samples: u32, bsdf_samples: u32, hide_emitters: bool },
    /// Mitsuba's `path`: NEE with MIS, Russian roulette from `rr_depth`.
    Path { max_depth: i64, rr_depth: i64, hide_emitters: bool },
}

#[derive(Debug)]
pub struct Scene {
    pub shapes: Vec<Shape>,
    /// Sphere shapes in the order of `sphere_tree`'s leaves.
    pub spheres: Vec<usize>,
    pub sphere_tree: Tree,
    pub bvh: Bvh,
    pub emitters: Vec<Emitter>,
    /// Emitters reached by escaping rays (constant, envmap).
    pub env: Vec<usize>,
    pub camera: Camera,
    pub film: Film,
    pub spp: u32,
    pub seed: u64,
    pub integrator: Integrator,
}

/// Overrides of the scene's own settings.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    pub spp: Option<u32>,
    pub seed: Option<u64>,
}

impl Scene {
    pub fn intersect(&self, ray: &Ray) -> Option<Interaction> {
        let hit = self.bvh.intersect(ray, false);
        let tmax = hit.map(|h| h.t).unwrap_or(ray.tmax);
        let mut sphere_hit = None;
        let mut t_sphere = tmax;
        self.sphere_tree.traverse(&Ray { tmax, ..*ray }, false, |first, count, tmax| {
            let mut found = false;
            for &i in &self.spheres[first..first + count] {
                if let Some(t) = self.sphere_t(i, ray, *tmax) {
                    *tmax = t;
                    t_sphere = t;
                    sphere_hit = Some(i);
                    found = true;
                }
            }
            found
        });
        if let Some(i) = sphere_hit {
            return Some(self.shapes[i].interaction(i, 0, 0.0, 0.0, ray.at(t_sphere), t_sphere));
        }
        hit.map(|h| self.shapes[h.shape as usize].interaction(h.shape as usize, h.prim as usize, h.b1, h.b2, ray.at(h.t), h.t))
    }

    fn sphere_t(&self, i: usize, ray: &Ray, tmax: f32) -> Option<f32> {
        match &self.shapes[i].geom {
            Geometry::Sphere(sp) => Shape::intersect_sphere(sp, ray.o, ray.d, tmax),
            Geometry::Mesh(_) => None,
        }
    }

    pub fn occluded(&self, ray: &Ray) -> bool {
        self.sphere_tree.traverse(ray, true, |first, count, tmax| self.spheres[first..first + count].iter().any(|&i| self.sphere_t(i, ray, *tmax).is_some()))
            || self.bvh.intersect(ray, true).is_some()
    }

    pub fn build(root: &Obj, ov: &Overrides) -> Result<Scene> {
        root.check(&[], &[Category::Shape, Category::Emitter, Category::Sensor, Category::Integrator, Category::Bsdf, Category::Texture])?;
        let mut b = Builder { bsdfs: HashMap::new(), shapes: vec![], emitters: vec![] };
        for o in root.children(Category::Shape) {
            b.shape(o)?;
        }
        for o in root.children(Category::Emitter) {
            let e = emitter(o)?;
            b.emitters.push(e);
        }
        let sensors: Vec<&Obj> = root.children(Category::Sensor).collect();
        let sensor = match sensors.as_slice() {
            [s] => *s,
            [] => return Err(Error::Invalid(format!("{}: the scene has no <sensor> (add a perspective camera)", root.loc))),
            [_, s, ..] => return Err(s.err("only one sensor per scene is supported")),
        };
        if b.shapes.is_empty() && b.emitters.is_empty() {
            return Err(Error::Invalid(format!("{}: the scene is empty: it has no shapes and no emitters", root.loc)));
        }
        let integrators: Vec<&Obj> = root.children(Category::Integrator).collect();
        let integrator = match integrators.as_slice() {
            [] => Integrator::Path { max_depth: -1, rr_depth: 5, hide_emitters: false },
            [i] => integrator(i)?,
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
        let mut tris = vec![];
        let mut spheres = vec![];
        for (si, s) in b.shapes.iter().enumerate() {
            match &s.geom {
                Geometry::Mesh(m) => {
                    for (k, t) in m.tri.iter().enumerate() {
                        let (p0, p1, p2) = (m.p[t[0] as usize], m.p[t[1] as usize], m.p[t[2] as usize]);
                        tris.push(Tri { v0: p0, e1: p1 - p0, e2: p2 - p0, shape: si as u32, prim: k as u32 });
                    }
                }
                Geometry::Sphere(_) => spheres.push(si),
            }
        }
        let bvh = Bvh::build(tris);
        let sphere_bounds: Vec<Aabb> = spheres
            .iter()
            .map(|&i| match &b.shapes[i].geom {
                Geometry::Sphere(sp) => Aabb::new(sp.center - Vec3::splat(sp.radius), sp.center + Vec3::splat(sp.radius)),
                Geometry::Mesh(_) => unreachable!(),
            })
            .collect();
        let mut sphere_order = Vec::with_capacity(spheres.len());
        let sphere_tree = Tree::build(&sphere_bounds, |n| n, 4, |prims| {
            let first = sphere_order.len();
            sphere_order.extend(prims.iter().map(|&k| spheres[k as usize]));
            (first, prims.len())
        });
        let env = b.emitters.iter().enumerate().filter(|(_, e)| matches!(e, Emitter::Constant { .. } | Emitter::Envmap(_))).map(|(i, _)| i).collect();
        Ok(Scene { shapes: b.shapes, spheres: sphere_order, sphere_tree, bvh, emitters: b.emitters, env, camera, film, spp, seed, integrator })
    }
}

struct Builder {
    bsdfs: HashMap<String, Arc<dyn Bsdf>>,
    shapes: Vec<Shape>,
    emitters: Vec<Emitter>,
}

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32)
}
fn rgb(a: [f64; 3]) -> Rgb {
    Rgb::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

fn nonneg(o: &Obj, name: &str, c: [f64; 3]) -> Result<Rgb> {
    if c.iter().any(|x| *x < 0.0 || !x.is_finite()) {
        return Err(o.err(format!("'{name}' must be finite and non-negative, got {c:?}")));
    }
    Ok(rgb(c))
}

impl Builder {
    fn bsdf(&mut self, o: &Obj) -> Result<Arc<dyn Bsdf>> {
        if let Some(id) = &o.id {
            if let Some(b) = self.bsdfs.get(id) {
                return Ok(b.clone());
            }
        }
        let loaded = crate::catalogue::load_in(&o.to_dict(), o.base_dir.as_deref()).map_err(|e| o.err(e))?;
        if let Some(id) = &o.id {
            self.bsdfs.insert(id.clone(), loaded.bsdf.clone());
        }
        Ok(loaded.bsdf)
    }

    fn shape(&mut self, o: &Obj) -> Result<()> {
        let common = ["to_world", "flip_normals", "bsdf", "emitter"];
        let children = [Category::Bsdf, Category::Emitter];
        let known: Vec<&str> = match o.ty.as_str() {
            "sphere" => vec!["center", "radius"],
            "rectangle" | "disk" | "cube" => vec![],
            "obj" => vec!["filename", "face_normals", "flip_tex_coords"],
            "ply" => vec!["filename", "face_normals"],
            "serialized" => vec!["filename", "shape_index", "face_normals"],
            t => {
                return Err(o.err(format!("unknown shape type '{t}' (known: {})", super::dict::SHAPES.join(", "))));
            }
        };
        let all: Vec<&str> = common.iter().chain(known.iter()).copied().collect();
        o.check(&all, &children)?;
        let to_world = o.transform("to_world")?;
        let flip = o.boolean("flip_normals", false)?;
        let geom = match o.ty.as_str() {
            "sphere" => {
                let c = v3(o.vec3("center", [0.0; 3])?);
                let r = o.float("radius", 1.0)? as f32;
                if !(r > 0.0) {
                    return Err(o.err(format!("radius must be positive, got {r}")));
                }
                let m = to_world.m * glam::Mat4::from_translation(c) * glam::Mat4::from_scale(Vec3::splat(r));
                let t = Transform::new(m).ok_or_else(|| o.err("degenerate transform"))?;
                let center = t.point(Vec3::ZERO);
                let radius = (t.point(Vec3::X) - center).length();
                Geometry::Sphere(Sphere { center, radius, to_world: t })
            }
            ty => {
                let mut m: Mesh = match ty {
                    "rectangle" => mesh::rectangle(),
                    "disk" => mesh::disk(),
                    "cube" => mesh::cube(),
                    "obj" => super::obj::load(&o.path("filename")?)?,
                    "ply" => super::ply::load(&o.path("filename")?)?,
                    _ => {
                        let idx = o.int_in("shape_index", 0, 0, i32::MAX as i64)? as usize;
                        super::serialized::load(&o.path("filename")?, idx)?
                    }
                };
                if ty == "obj" && !o.boolean("flip_tex_coords", true)? {
                    for uv in &mut m.uv {
                        uv.y = 1.0 - uv.y;
                    }
                }
                m.validate().map_err(|e| o.err(e))?;
                m.transform(&to_world);
                if o.boolean("face_normals", false)? {
                    m.n.clear();
                } else if m.n.is_empty() && matches!(ty, "obj" | "ply" | "serialized") {
                    m.recompute_normals();
                }
                Geometry::Mesh(m)
            }
        };
        let bsdf_obj: Vec<&Obj> = o.children(Category::Bsdf).collect();
        let has_emitter = o.children(Category::Emitter).next().is_some();
        let bsdf = match bsdf_obj.as_slice() {
            // Mitsuba's default: diffuse 0.5, black for a shape that emits (lamps do not reflect).
            [] => {
                let d = crate::params::Dict::new().with("type", crate::params::Value::Str("diffuse".into()));
                let d = if has_emitter { d.with("reflectance", crate::params::Value::Float(0.0)) } else { d };
                crate::catalogue::load(&d)?.bsdf
            }
            [b] => self.bsdf(b)?,
            [_, b, ..] => return Err(b.err("a shape takes one BSDF")),
        };
        let mut shape = Shape::new(geom, flip, bsdf);
        let ems: Vec<&Obj> = o.children(Category::Emitter).collect();
        if let Some(e) = ems.first() {
            if ems.len() > 1 {
                return Err(ems[1].err("a shape takes one emitter"));
            }
            if e.ty != "area" {
                return Err(e.err("only an 'area' emitter can be attached to a shape"));
            }
            e.check(&["radiance"], &[Category::Texture])?;
            let radiance = match e.get("radiance").map(|x| &x.value) {
                Some(Prop::Obj(t)) => {
                    let decl = ParamDecl::rgb("radiance", 1.0, 0.0, f64::INFINITY, "");
                    crate::catalogue::texture("area", &decl, &t.to_dict(), t.base_dir.as_deref()).map_err(|er| e.err(er))?
                }
                _ => Tex::Const(nonneg(e, "radiance", e.rgb("radiance", [1.0; 3])?)?),
            };
            if !(shape.area > 0.0) {
                return Err(o.err("an area light on a shape with zero area"));
            }
            shape.emitter = Some(self.emitters.len());
            self.emitters.push(Emitter::Area { shape: self.shapes.len(), radiance });
        }
        self.shapes.push(shape);
        Ok(())
    }
}

fn emitter(o: &Obj) -> Result<Emitter> {
    let to_world = || o.transform("to_world");
    Ok(match o.ty.as_str() {
        "point" => {
            o.check(&["intensity", "position", "to_world"], &[])?;
            let pos = if o.get("position").is_some() { v3(o.vec3("position", [0.0; 3])?) } else { to_world()?.point(Vec3::ZERO) };
            Emitter::Point { pos, intensity: nonneg(o, "intensity", o.rgb("intensity", [1.0; 3])?)? }
        }
        "directional" => {
            o.check(&["irradiance", "direction", "to_world"], &[])?;
            let d = if o.get("direction").is_some() { v3(o.vec3("direction", [0.0; 3])?) } else { to_world()?.vector(Vec3::Z) };
            let d = d.normalize_or_zero();
            if d == Vec3::ZERO {
                return Err(o.err("the direction is zero"));
            }
            Emitter::Directional { dir: d, irradiance: nonneg(o, "irradiance", o.rgb("irradiance", [1.0; 3])?)? }
        }
        "spot" => {
            o.check(&["intensity", "cutoff_angle", "beam_width", "to_world"], &[])?;
            let t = to_world()?;
            let cutoff = o.float_in("cutoff_angle", 20.0, 0.0, 180.0)? as f32;
            let beam = o.float_in("beam_width", cutoff as f64 * 0.75, 0.0, 180.0)? as f32;
            if beam > cutoff {
                return Err(o.err("beam_width must not exceed cutoff_angle"));
            }
            Emitter::Spot {
                pos: t.point(Vec3::ZERO),
                to_world: t,
                intensity: nonneg(o, "intensity", o.rgb("intensity", [1.0; 3])?)?,
                cos_cutoff: cutoff.to_radians().cos(),
                cutoff: cutoff.to_radians(),
                beam_width: beam.to_radians(),
            }
        }
        "constant" => {
            o.check(&["radiance"], &[])?;
            Emitter::Constant { radiance: nonneg(o, "radiance", o.rgb("radiance", [1.0; 3])?)? }
        }
        "envmap" => {
            o.check(&["filename", "scale", "to_world"], &[])?;
            let img = super::image::read(&o.path("filename")?, false)?;
            Emitter::Envmap(Envmap::new(img, o.float_in("scale", 1.0, 0.0, f64::INFINITY)? as f32, to_world()?))
        }
        "area" => return Err(o.err("an area emitter must be nested inside the <shape> that emits")),
        t => return Err(o.err(format!("unknown emitter type '{t}' (known: {})", super::dict::EMITTERS.join(", ")))),
    })
}

fn integrator(o: &Obj) -> Result<Integrator> {
    Ok(match o.ty.as_str() {
        "path" => {
            o.check(&["max_depth", "rr_depth", "hide_emitters"], &[])?;
            let max_depth = o.int("max_depth", -1)?;
            if max_depth < -1 {
                return Err(o.err("max_depth must be -1 (unbounded) or ≥ 0"));
            }
            Integrator::Path { max_depth, rr_depth: o.int_in("rr_depth", 5, 1, i64::MAX)?, hide_emitters: o.boolean("hide_emitters", false)? }
        }
        "direct" => {
            o.check(&["emitter_samples", "bsdf_samples", "shading_samples", "hide_emitters"], &[])?;
            let shading = o.int_in("shading_samples", 1, 0, 1 << 20)?;
            let es = o.int_in("emitter_samples", shading, 0, 1 << 20)? as u32;
            let bs = o.int_in("bsdf_samples", shading, 0, 1 << 20)? as u32;
            let (es, bs) = if es + bs == 0 { (1, 1) } else { (es, bs) };
            Integrator::Direct { emitter_samples: es, bsdf_samples: bs, hide_emitters: o.boolean("hide_emitters", false)? }
        }
        t => return Err(o.err(format!("unknown integrator type '{t}' (known: {})", super::dict::INTEGRATORS.join(", ")))),
    })
}

fn sensor_of(o: &Obj) -> Result<(Camera, Film, u32, u64)> {
    let common = ["to_world", "near_clip", "far_clip", "film", "sampler"];
    let extra: &[&str] = match o.ty.as_str() {
        "perspective" => &["fov", "fov_axis", "focus_distance"],
        "orthographic" => &[],
        t => return Err(o.err(format!("unknown sensor type '{t}' (known: {})", super::dict::SENSORS.join(", ")))),
    };
    let all: Vec<&str> = common.iter().chain(extra.iter()).copied().collect();
    o.check(&all, &[Category::Film, Category::Sampler])?;
    let mut film = Film { width: 768, height: 576, filter: Filter::Gaussian { stddev: 0.5 } };
    if let Some(f) = o.children(Category::Film).next() {
        if f.ty != "hdrfilm" {
            return Err(f.err("unknown film type (known: hdrfilm)"));
        }
        f.check(&["width", "height", "rfilter", "pixel_format", "component_format", "file_format", "sample_border"], &[Category::Rfilter])?;
        film.width = f.int_in("width", 768, 1, 1 << 15)? as usize;
        film.height = f.int_in("height", 576, 1, 1 << 15)? as usize;
        let pixels = (film.width * film.height) as u64;
        if pixels > super::image::MAX_PIXELS {
            return Err(f.err(format!(
                "a film of {} × {} pixels is more than the limit of {} pixels (it would need about {} GB)",
                film.width,
                film.height,
                super::image::MAX_PIXELS,
                pixels * super::film::BYTES_PER_PIXEL as u64 >> 30
            )));
        }
        f.choice("pixel_format", &["rgb", "rgba"], "rgb")?;
        if let Some(r) = f.children(Category::Rfilter).next() {
            film.filter = match r.ty.as_str() {
                "box" => {
                    r.check(&[], &[])?;
                    Filter::Box
                }
                "gaussian" => {
                    r.check(&["stddev"], &[])?;
                    Filter::Gaussian { stddev: r.float_in("stddev", 0.5, 0.05, 1.5)? as f32 }
                }
                t => return Err(r.err(format!("unknown rfilter type '{t}' (known: box, gaussian)"))),
            };
        }
    }
    let (mut spp, mut seed) = (4u32, 0u64);
    if let Some(s) = o.children(Category::Sampler).next() {
        if s.ty != "independent" {
            return Err(s.err(format!("unknown sampler type '{}' (known: independent)", s.ty)));
        }
        s.check(&["sample_count", "seed"], &[])?;
        spp = s.int_in("sample_count", 4, 1, 1 << 24)? as u32;
        seed = s.int_in("seed", 0, 0, i64::MAX)? as u64;
    }
    let to_world = o.transform("to_world")?;
    let near = o.float_in("near_clip", 0.01, 0.0, f64::INFINITY)? as f32;
    let far = o.float_in("far_clip", 10000.0, 0.0, f64::INFINITY)? as f32;
    if far <= near {
        return Err(o.err("far_clip must exceed near_clip"));
    }
    let camera = if o.ty == "perspective" {
        let fov = o.float_in("fov", 90.0, 1e-3, 179.9)? as f32;
        let axis = o.choice("fov_axis", &["x", "y", "diagonal", "smaller", "larger"], "x")?;
        Camera::perspective(to_world, fov, &axis, film.width, film.height, near, far)
    } else {
        Camera { to_world, projection: Projection::Orthographic { aspect: film.width as f32 / film.height as f32 }, near_clip: near, far_clip: far }
    };
    Ok((camera, film, spp, seed))
}
