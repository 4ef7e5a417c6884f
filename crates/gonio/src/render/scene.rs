//! The scene: shapes and their BSDFs, a BVH, emitters, the sensor, film,
//! sampler and integrator settings; and each scene plugin's parameters and
//! build function, which the catalogue lists (it checks an object against
//! them, builds its nested BSDFs and textures first, and assembles the scene).

use super::bvh::{Aabb, Bvh, Tree, Tri};
use super::camera::{Camera, Projection};
use super::desc::Props;
use super::emitter::Emitter;
use super::envmap::Envmap;
use super::film::{Film, Filter};
use super::mesh::{self, Mesh};
use super::ray::Ray;
use super::shape::{Geometry, Interaction, Shape, Sphere};
use super::transform::Transform;
use crate::bsdf::Bsdf;
use crate::color::Rgb;
use crate::error::Result;
use crate::geometry::Vec3;
use crate::params::ParamDecl;
use crate::texture::Tex;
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
        // The hit's triangle record is a cache miss after the walk: start loading it on each closer hit.
        let hit = self.bvh.intersect_prefetching(ray, false, |h| self.shapes[h.shape as usize].prefetch_hit(h.prim as usize));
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

    /// The scene of these parts, with its acceleration structures: a BVH over
    /// the meshes' triangles and a tree over the analytic spheres.
    pub fn new(shapes: Vec<Shape>, emitters: Vec<Emitter>, camera: Camera, film: Film, spp: u32, seed: u64, integrator: Integrator) -> Scene {
        let mut tris = vec![];
        let mut spheres = vec![];
        for (si, s) in shapes.iter().enumerate() {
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
            .map(|&i| match &shapes[i].geom {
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
        let env = emitters.iter().enumerate().filter(|(_, e)| matches!(e, Emitter::Constant { .. } | Emitter::Envmap(_))).map(|(i, _)| i).collect();
        Scene { shapes, spheres: sphere_order, sphere_tree, bvh, emitters, env, camera, film, spp, seed, integrator }
    }
}

// The scene plugins: each type's parameters and build function, listed by
// the catalogue (which builds a shape's BSDF and an area light's texture first).

const INF: f64 = f64::INFINITY;
const TO_WORLD: ParamDecl = ParamDecl::transform("to_world", "object-to-world transform");
const FLIP_NORMALS: ParamDecl = ParamDecl::boolean("flip_normals", false, "flip the shape's normals (its inside faces out)");
const FACE_NORMALS: ParamDecl = ParamDecl::boolean("face_normals", false, "flat shading: ignore the mesh's vertex normals");
const MESH_FILE: ParamDecl = ParamDecl::file("filename", "mesh file");

pub static SPHERE: &[ParamDecl] = &[
    TO_WORLD,
    FLIP_NORMALS,
    ParamDecl::point("center", [0.0; 3], "centre (before to_world)"),
    ParamDecl::float("radius", 1.0, -INF, INF, "radius (before to_world); must be positive"),
];
/// `rectangle`, `disk` and `cube`: unit shapes placed by `to_world`.
pub static UNIT_SHAPE: &[ParamDecl] = &[TO_WORLD, FLIP_NORMALS];
pub static OBJ: &[ParamDecl] =
    &[TO_WORLD, FLIP_NORMALS, MESH_FILE, FACE_NORMALS, ParamDecl::boolean("flip_tex_coords", true, "v → 1 − v (Mitsuba's default for OBJ files)")];
pub static PLY: &[ParamDecl] = &[TO_WORLD, FLIP_NORMALS, MESH_FILE, FACE_NORMALS];
pub static SERIALIZED: &[ParamDecl] =
    &[TO_WORLD, FLIP_NORMALS, MESH_FILE, ParamDecl::int("shape_index", 0, 0.0, i32::MAX as f64, "which shape of the file"), FACE_NORMALS];

/// A shape of `geom` with its BSDF (the catalogue built it from the shape's nested `<bsdf>`).
fn shape(p: &Props, geom: Geometry, bsdf: Arc<dyn Bsdf>) -> Result<Shape> {
    Ok(Shape::new(geom, p.boolean("flip_normals")?, bsdf))
}

pub fn sphere(p: &Props, bsdf: Arc<dyn Bsdf>) -> Result<Shape> {
    let c = v3(p.rgb("center")?);
    let r = p.float("radius")? as f32;
    if !(r > 0.0) {
        return Err(p.err(format!("radius must be positive, got {r}")));
    }
    let m = p.transform("to_world")?.m * glam::Mat4::from_translation(c) * glam::Mat4::from_scale(Vec3::splat(r));
    let t = Transform::new(m).ok_or_else(|| p.err("degenerate transform"))?;
    let center = t.point(Vec3::ZERO);
    let radius = (t.point(Vec3::X) - center).length();
    shape(p, Geometry::Sphere(Sphere { center, radius, to_world: t }), bsdf)
}

pub fn rectangle(p: &Props, bsdf: Arc<dyn Bsdf>) -> Result<Shape> {
    placed(p, mesh::rectangle(), bsdf)
}
pub fn disk(p: &Props, bsdf: Arc<dyn Bsdf>) -> Result<Shape> {
    placed(p, mesh::disk(), bsdf)
}
pub fn cube(p: &Props, bsdf: Arc<dyn Bsdf>) -> Result<Shape> {
    placed(p, mesh::cube(), bsdf)
}
pub fn obj(p: &Props, bsdf: Arc<dyn Bsdf>) -> Result<Shape> {
    let mut m = super::obj::load(&p.path("filename")?)?;
    if !p.boolean("flip_tex_coords")? {
        for uv in &mut m.uv {
            uv.y = 1.0 - uv.y;
        }
    }
    from_file(p, m, bsdf)
}
pub fn ply(p: &Props, bsdf: Arc<dyn Bsdf>) -> Result<Shape> {
    from_file(p, super::ply::load(&p.path("filename")?)?, bsdf)
}
pub fn serialized(p: &Props, bsdf: Arc<dyn Bsdf>) -> Result<Shape> {
    let idx = p.int("shape_index")? as usize;
    from_file(p, super::serialized::load(&p.path("filename")?, idx)?, bsdf)
}

/// A mesh moved into place by `to_world`.
fn placed(p: &Props, mut m: Mesh, bsdf: Arc<dyn Bsdf>) -> Result<Shape> {
    m.validate().map_err(|e| p.err(e))?;
    m.transform(&p.transform("to_world")?);
    shape(p, Geometry::Mesh(m), bsdf)
}

/// A mesh read from a file: flat with `face_normals`, else smooth (normals
/// recomputed when the file has none, as Mitsuba does).
fn from_file(p: &Props, mut m: Mesh, bsdf: Arc<dyn Bsdf>) -> Result<Shape> {
    m.validate().map_err(|e| p.err(e))?;
    m.transform(&p.transform("to_world")?);
    if p.boolean("face_normals")? {
        m.n.clear();
    } else if m.n.is_empty() {
        m.recompute_normals();
    }
    shape(p, Geometry::Mesh(m), bsdf)
}

fn nonneg(p: &Props, name: &str) -> Result<Rgb> {
    let c = p.rgb(name)?;
    if c.iter().any(|x| *x < 0.0 || !x.is_finite()) {
        return Err(p.err(format!("'{name}' must be finite and non-negative, got {c:?}")));
    }
    Ok(rgb(c))
}

pub static POINT: &[ParamDecl] = &[
    ParamDecl::rgb("intensity", 1.0, -INF, INF, "radiant intensity (W/sr)"),
    ParamDecl::point("position", [0.0; 3], "position (else to_world's origin)"),
    TO_WORLD,
];
pub static DIRECTIONAL: &[ParamDecl] = &[
    ParamDecl::rgb("irradiance", 1.0, -INF, INF, "irradiance (W/m²) on a surface facing the light"),
    ParamDecl::point("direction", [0.0; 3], "direction of travel (else to_world's +z)"),
    TO_WORLD,
];
pub static SPOT: &[ParamDecl] = &[
    ParamDecl::rgb("intensity", 1.0, -INF, INF, "radiant intensity (W/sr) on the axis"),
    ParamDecl::float("cutoff_angle", 20.0, 0.0, 180.0, "half-angle of the cone, in degrees"),
    ParamDecl::float("beam_width", 15.0, 0.0, 180.0, "half-angle of full intensity, in degrees (default ¾ of cutoff_angle)").optional(),
    TO_WORLD,
];
pub static CONSTANT: &[ParamDecl] = &[ParamDecl::rgb("radiance", 1.0, -INF, INF, "radiance from every direction")];
pub static ENVMAP: &[ParamDecl] = &[
    ParamDecl::file("filename", "latitude-longitude image: OpenEXR, Radiance .hdr or PNG"),
    ParamDecl::float("scale", 1.0, 0.0, INF, "factor on the image's radiance"),
    TO_WORLD,
];
/// `area`: only nested in the shape that emits; `radiance` may be a texture.
pub static AREA: &[ParamDecl] = &[ParamDecl::rgb("radiance", 1.0, -INF, INF, "emitted radiance")];

pub fn point(p: &Props) -> Result<Emitter> {
    let pos = if p.has("position") { v3(p.rgb("position")?) } else { p.transform("to_world")?.point(Vec3::ZERO) };
    Ok(Emitter::Point { pos, intensity: nonneg(p, "intensity")? })
}
pub fn directional(p: &Props) -> Result<Emitter> {
    let d = if p.has("direction") { v3(p.rgb("direction")?) } else { p.transform("to_world")?.vector(Vec3::Z) };
    let d = d.normalize_or_zero();
    if d == Vec3::ZERO {
        return Err(p.err("the direction is zero"));
    }
    Ok(Emitter::Directional { dir: d, irradiance: nonneg(p, "irradiance")? })
}
pub fn spot(p: &Props) -> Result<Emitter> {
    let t = p.transform("to_world")?;
    let cutoff = p.float("cutoff_angle")? as f32;
    let beam = p.opt_float("beam_width")?.map_or(cutoff * 0.75, |b| b as f32);
    if beam > cutoff {
        return Err(p.err("beam_width must not exceed cutoff_angle"));
    }
    Ok(Emitter::Spot {
        pos: t.point(Vec3::ZERO),
        to_world: t,
        intensity: nonneg(p, "intensity")?,
        cos_cutoff: cutoff.to_radians().cos(),
        cutoff: cutoff.to_radians(),
        beam_width: beam.to_radians(),
    })
}
pub fn constant(p: &Props) -> Result<Emitter> {
    Ok(Emitter::Constant { radiance: nonneg(p, "radiance")? })
}
pub fn envmap(p: &Props) -> Result<Emitter> {
    let img = super::image::read(&p.path("filename")?, false)?;
    Ok(Emitter::Envmap(Envmap::new(img, p.float("scale")? as f32, p.transform("to_world")?)))
}
pub fn area(p: &Props) -> Result<Emitter> {
    Err(p.err("an area emitter must be nested inside the <shape> that emits"))
}
/// An area light's radiance: the texture the catalogue built, or a constant.
pub fn area_radiance(p: &Props, texture: Option<Tex>) -> Result<Tex> {
    match texture {
        Some(t) => Ok(t),
        None => Ok(Tex::Const(nonneg(p, "radiance")?)),
    }
}

pub static PATH: &[ParamDecl] = &[
    ParamDecl::int("max_depth", -1, i64::MIN as f64, i64::MAX as f64, "longest path (−1: unbounded)"),
    ParamDecl::int("rr_depth", 5, 1.0, i64::MAX as f64, "depth from which Russian roulette starts"),
    ParamDecl::boolean("hide_emitters", false, "camera rays pass through emitters"),
];
pub static DIRECT: &[ParamDecl] = &[
    ParamDecl::int("emitter_samples", 1, 0.0, (1 << 20) as f64, "emitter samples per hit (default shading_samples)").optional(),
    ParamDecl::int("bsdf_samples", 1, 0.0, (1 << 20) as f64, "BSDF samples per hit (default shading_samples)").optional(),
    ParamDecl::int("shading_samples", 1, 0.0, (1 << 20) as f64, "both, unless given on their own"),
    ParamDecl::boolean("hide_emitters", false, "camera rays pass through emitters"),
];

pub fn path(p: &Props) -> Result<Integrator> {
    let max_depth = p.int("max_depth")?;
    if max_depth < -1 {
        return Err(p.err("max_depth must be -1 (unbounded) or ≥ 0"));
    }
    Ok(Integrator::Path { max_depth, rr_depth: p.int("rr_depth")?, hide_emitters: p.boolean("hide_emitters")? })
}
pub fn direct(p: &Props) -> Result<Integrator> {
    let shading = p.int("shading_samples")?;
    let es = p.opt_int("emitter_samples")?.unwrap_or(shading) as u32;
    let bs = p.opt_int("bsdf_samples")?.unwrap_or(shading) as u32;
    let (es, bs) = if es + bs == 0 { (1, 1) } else { (es, bs) };
    Ok(Integrator::Direct { emitter_samples: es, bsdf_samples: bs, hide_emitters: p.boolean("hide_emitters")? })
}
/// A scene without an integrator: Mitsuba's default `path`.
pub const DEFAULT_INTEGRATOR: Integrator = Integrator::Path { max_depth: -1, rr_depth: 5, hide_emitters: false };

pub static HDRFILM: &[ParamDecl] = &[
    ParamDecl::int("width", 768, 1.0, (1 << 15) as f64, "pixels across"),
    ParamDecl::int("height", 576, 1.0, (1 << 15) as f64, "pixels down"),
    ParamDecl::choice("pixel_format", &["rgb", "rgba"], "rgb", "accepted; gonio writes RGB"),
    ParamDecl::string("component_format", "float16", "accepted and ignored (the output file decides)"),
    ParamDecl::string("file_format", "openexr", "accepted and ignored (the output file decides)"),
    ParamDecl::boolean("sample_border", false, "accepted and ignored"),
];
/// A sensor without a film: Mitsuba's default `hdrfilm`.
pub const DEFAULT_FILM: Film = Film { width: 768, height: 576, filter: Filter::Gaussian { stddev: 0.5 } };

pub fn hdrfilm(p: &Props, filter: Option<Filter>) -> Result<Film> {
    let film = Film { width: p.int("width")? as usize, height: p.int("height")? as usize, filter: filter.unwrap_or(DEFAULT_FILM.filter) };
    let pixels = (film.width * film.height) as u64;
    if pixels > super::image::MAX_PIXELS {
        return Err(p.err(format!(
            "a film of {} × {} pixels is more than the limit of {} pixels (it would need about {} GB)",
            film.width,
            film.height,
            super::image::MAX_PIXELS,
            pixels * super::film::BYTES_PER_PIXEL as u64 >> 30
        )));
    }
    Ok(film)
}

pub static BOX: &[ParamDecl] = &[];
pub static GAUSSIAN: &[ParamDecl] = &[ParamDecl::float("stddev", 0.5, 0.05, 1.5, "standard deviation in pixels")];

pub fn box_filter(_: &Props) -> Result<Filter> {
    Ok(Filter::Box)
}
pub fn gaussian(p: &Props) -> Result<Filter> {
    Ok(Filter::Gaussian { stddev: p.float("stddev")? as f32 })
}

pub static INDEPENDENT: &[ParamDecl] = &[
    ParamDecl::int("sample_count", 4, 1.0, (1 << 24) as f64, "samples per pixel"),
    ParamDecl::int("seed", 0, 0.0, i64::MAX as f64, "random seed"),
];
/// A sensor without a sampler: 4 samples per pixel, seed 0.
pub const DEFAULT_SAMPLER: (u32, u64) = (4, 0);

/// The sampler's (samples per pixel, seed).
pub fn independent(p: &Props) -> Result<(u32, u64)> {
    Ok((p.int("sample_count")? as u32, p.int("seed")? as u64))
}

pub static PERSPECTIVE: &[ParamDecl] = &[
    TO_WORLD,
    ParamDecl::float("near_clip", 0.01, 0.0, INF, "near clipping distance"),
    ParamDecl::float("far_clip", 10000.0, 0.0, INF, "far clipping distance"),
    ParamDecl::float("fov", 90.0, 1e-3, 179.9, "field of view in degrees, along fov_axis"),
    ParamDecl::choice("fov_axis", &["x", "y", "diagonal", "smaller", "larger"], "x", "the axis fov spans"),
    ParamDecl::float("focus_distance", 0.0, -INF, INF, "accepted and ignored: a pinhole camera").optional(),
];
pub static ORTHOGRAPHIC: &[ParamDecl] = &[
    TO_WORLD,
    ParamDecl::float("near_clip", 0.01, 0.0, INF, "near clipping distance"),
    ParamDecl::float("far_clip", 10000.0, 0.0, INF, "far clipping distance"),
];

fn clips(p: &Props) -> Result<(f32, f32)> {
    let near = p.float("near_clip")? as f32;
    let far = p.float("far_clip")? as f32;
    if far <= near {
        return Err(p.err("far_clip must exceed near_clip"));
    }
    Ok((near, far))
}
pub fn perspective(p: &Props, film: &Film) -> Result<Camera> {
    let to_world = p.transform("to_world")?;
    let (near, far) = clips(p)?;
    let fov = p.float("fov")? as f32;
    Ok(Camera::perspective(to_world, fov, &p.string("fov_axis")?, film.width, film.height, near, far))
}
pub fn orthographic(p: &Props, film: &Film) -> Result<Camera> {
    let to_world = p.transform("to_world")?;
    let (near, far) = clips(p)?;
    Ok(Camera { to_world, projection: Projection::Orthographic { aspect: film.width as f32 / film.height as f32 }, near_clip: near, far_clip: far })
}

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32)
}
fn rgb(a: [f64; 3]) -> Rgb {
    Rgb::new(a[0] as f32, a[1] as f32, a[2] as f32)
}
