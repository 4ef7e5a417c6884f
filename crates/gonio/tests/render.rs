//! Renderer internals: the BVH against brute force, the RGBE and serialized
//! readers on hand-made files, and the XML loader.

use gonio::render::bvh::{intersect_tri, Bvh, Tri};
use gonio::render::ray::Ray;
use gonio::sampling::Pcg32;
use gonio::Vec3;

fn rand_vec(r: &mut Pcg32, s: f32) -> Vec3 {
    Vec3::new(r.next_f32() - 0.5, r.next_f32() - 0.5, r.next_f32() - 0.5) * s
}

/// Closest hit (t, prim) by testing every triangle.
fn brute(tris: &[Tri], ray: &Ray) -> Option<(f32, u32)> {
    tris.iter().filter_map(|t| intersect_tri(t, ray, ray.tmax).map(|h| (h.0, t.prim))).min_by(|a, b| a.0.total_cmp(&b.0))
}

/// The BVH (both box-test paths: AVX2 where available, and the portable one) against brute force.
fn check_bvh(tris: Vec<Tri>, rays: &[Ray], min_hits: usize) {
    let mut bvh = Bvh::build(tris.clone());
    assert_eq!(bvh.len(), tris.len());
    for portable in [false, true] {
        bvh.set_portable(portable);
        let mut hits = 0;
        for ray in rays {
            let want = brute(&tris, ray);
            let got = bvh.intersect(ray, false).map(|h| (h.t, h.prim));
            // The packet test reproduces the one-triangle test bit for bit: same t, same triangle.
            assert_eq!(want, got, "ray {ray:?} (portable: {portable})");
            assert_eq!(want.is_some(), bvh.intersect(ray, true).is_some(), "any-hit, ray {ray:?}");
            hits += want.is_some() as usize;
        }
        assert!(hits >= min_hits, "the test must exercise hits ({hits})");
    }
}

#[test]
fn bvh_matches_brute_force() {
    let mut r = Pcg32::new(7, 1);
    let tris: Vec<Tri> = (0..3000)
        .map(|k| {
            let c = rand_vec(&mut r, 10.0);
            let (a, b) = (rand_vec(&mut r, 0.8), rand_vec(&mut r, 0.8));
            Tri { v0: c, e1: a, e2: b, shape: 0, prim: k }
        })
        .collect();
    let mut rays: Vec<Ray> = (0..3000).map(|_| Ray::new(rand_vec(&mut r, 14.0), rand_vec(&mut r, 1.0).normalize())).collect();
    // Finite segments and rays along the axes (a zero direction component).
    for k in 0..600 {
        let mut d = rand_vec(&mut r, 1.0);
        d[k % 3] = 0.0;
        rays.push(Ray { o: rand_vec(&mut r, 14.0), d: d.normalize(), tmax: if k % 2 == 0 { 4.0 } else { f32::INFINITY } });
    }
    check_bvh(tris, &rays, 300);
}

#[test]
fn bvh_degenerate_inputs() {
    let mut r = Pcg32::new(9, 4);
    // 2000 triangles around one point (coincident centroids: median splits only),
    // and 2000 at exponentially spaced distances (a deep SAH tree).
    // Vertices c + a, c − a, c + b with |b| ≤ |a| per axis: every bounding box is centred on c.
    let c = Vec3::splat(-0.25);
    let mut tris: Vec<Tri> = (0..2000)
        .map(|k| {
            let a = rand_vec(&mut r, 2.0);
            let b = a * Vec3::new(2.0 * r.next_f32() - 1.0, 2.0 * r.next_f32() - 1.0, 2.0 * r.next_f32() - 1.0);
            Tri { v0: c + a, e1: -2.0 * a, e2: b - a, shape: 0, prim: k }
        })
        .collect();
    for k in 0..2000u32 {
        let x = 1.02f32.powi(k as i32);
        tris.push(Tri { v0: Vec3::new(x, 0.1 * (k % 7) as f32, -0.5), e1: Vec3::new(0.0, 1.0, 0.0) * x.sqrt(), e2: Vec3::new(0.01 * x, 0.0, 1.0), shape: 1, prim: 2000 + k });
    }
    let rays: Vec<Ray> = (0..1500)
        .map(|k| {
            let target = if k % 2 == 0 { rand_vec(&mut r, 1.0) } else { Vec3::new(1.02f32.powf(r.next_f32() * 2000.0), r.next_f32() - 0.5, r.next_f32() - 0.5) };
            let o = target + rand_vec(&mut r, 1.0).normalize() * 30.0;
            Ray::new(o, (target - o).normalize())
        })
        .collect();
    check_bvh(tris, &rays, 500);
}

#[test]
fn sphere_tree_matches_brute_force() {
    use gonio::render::bvh::{Aabb, Tree};
    use gonio::render::shape::{Shape, Sphere};
    use gonio::render::transform::Transform;
    let mut r = Pcg32::new(5, 8);
    let spheres: Vec<Sphere> = (0..400)
        .map(|_| Sphere { center: rand_vec(&mut r, 20.0), radius: 0.05 + r.next_f32().powi(3) * 2.0, to_world: Transform::IDENTITY })
        .collect();
    let bounds: Vec<Aabb> = spheres.iter().map(|s| Aabb::new(s.center - Vec3::splat(s.radius), s.center + Vec3::splat(s.radius))).collect();
    let mut order = vec![];
    let tree = Tree::build(&bounds, |n| n, 4, |prims| {
        let first = order.len();
        order.extend_from_slice(prims);
        (first, prims.len())
    });
    let mut hits = 0;
    for _ in 0..2000 {
        let ray = Ray::new(rand_vec(&mut r, 30.0), rand_vec(&mut r, 1.0).normalize());
        let want = spheres.iter().enumerate().filter_map(|(i, s)| Shape::intersect_sphere(s, ray.o, ray.d, ray.tmax).map(|t| (t, i))).min_by(|a, b| a.0.total_cmp(&b.0));
        let mut got = None;
        tree.traverse(&ray, false, |first, count, tmax| {
            let mut found = false;
            for &k in &order[first..first + count] {
                if let Some(t) = Shape::intersect_sphere(&spheres[k as usize], ray.o, ray.d, *tmax) {
                    (*tmax, got, found) = (t, Some((t, k as usize)), true);
                }
            }
            found
        });
        assert_eq!(want, got);
        hits += want.is_some() as usize;
    }
    assert!(hits > 200, "{hits}");
}

#[test]
fn rgbe_run_length_scanlines() {
    // 8×1 image, new-style RLE: R a run of 8 × 128, G literal bytes, B a run, E = 129 (2^1).
    let mut f = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 8\n".to_vec();
    f.extend([2, 2, 0, 8]);
    f.extend([128 + 8, 128]);
    f.extend([8, 0, 16, 32, 48, 64, 80, 96, 112]);
    f.extend([128 + 8, 64]);
    f.extend([128 + 8, 129]);
    let img = gonio::render::image::parse_hdr(&f).unwrap();
    assert_eq!((img.width, img.height), (8, 1));
    // value = byte · 2^(e − 136) = byte / 128 for e = 129
    assert_eq!(img.get(3, 0), Vec3::new(1.0, 48.0 / 128.0, 0.5));
    assert!(gonio::render::image::parse_hdr(&f[..f.len() - 3]).is_err());
}

#[test]
fn serialized_v3_and_v4() {
    use std::io::Write;
    for version in [3u16, 4] {
        let mut out = vec![];
        let mut offsets = vec![];
        for k in 0..2u32 {
            let mut body = vec![];
            body.extend(0x1000u32.to_le_bytes());
            if version == 4 {
                body.extend(b"m\0");
            }
            body.extend(3u64.to_le_bytes());
            body.extend(1u64.to_le_bytes());
            for x in [0.0f32, 0.0, k as f32, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
                body.extend(x.to_le_bytes());
            }
            for i in [0u32, 1, 2] {
                body.extend(i.to_le_bytes());
            }
            offsets.push(out.len());
            out.extend(0x041Cu16.to_le_bytes());
            out.extend(version.to_le_bytes());
            let mut z = flate2::write::ZlibEncoder::new(vec![], flate2::Compression::default());
            z.write_all(&body).unwrap();
            out.extend(z.finish().unwrap());
        }
        for o in &offsets {
            if version == 4 {
                out.extend((*o as u64).to_le_bytes());
            } else {
                out.extend((*o as u32).to_le_bytes());
            }
        }
        out.extend(2u32.to_le_bytes());
        let m = gonio::render::serialized::parse(&out, 1, "t").unwrap();
        assert_eq!(m.p[0], Vec3::new(0.0, 0.0, 1.0));
        assert_eq!(m.tri, vec![[0, 1, 2]]);
        let e = gonio::render::serialized::parse(&out, 2, "t").unwrap_err().to_string();
        assert!(e.contains("out of range"), "{e}");
    }
}

#[test]
fn xml_defaults_refs_and_errors() {
    use gonio::render::desc::Prop;
    let xml = r#"<scene version="3.0.0">
  <default name="r" value="2"/>
  <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.8, 0.1, 0.1"/></bsdf>
  <shape type="sphere"><float name="radius" value="$r"/><ref id="red"/></shape>
</scene>"#;
    let root = gonio::render::xml::load_str(xml, "s.xml", None, &[("r".into(), "3".into())]).unwrap();
    let shape = root.children(gonio::render::desc::Category::Shape).next().unwrap();
    assert!(matches!(shape.get("radius").unwrap().value, Prop::Float(x) if x == 3.0), "-D overrides <default>");
    assert_eq!(shape.children(gonio::render::desc::Category::Bsdf).next().unwrap().ty, "diffuse");
    let bad = xml.replace(r#"<ref id="red"/>"#, r#"<ref id="blue"/>"#);
    let e = gonio::render::xml::load_str(&bad, "s.xml", None, &[]).unwrap_err().to_string();
    assert!(e.starts_with("s.xml:4:") && e.contains("'blue'"), "{e}");
}

#[test]
fn bvh_over_a_large_grid() {
    // 200 k triangles in a bumpy grid (the build runs in parallel above 4096 primitives;
    // its speed is measured by `make bench`, not asserted here).
    let n = 316;
    let mut tris = vec![];
    for j in 0..n {
        for i in 0..n {
            let v0 = Vec3::new(i as f32, j as f32, ((i * 7 + j * 3) % 5) as f32 * 0.1);
            tris.push(Tri { v0, e1: Vec3::X, e2: Vec3::Y, shape: 0, prim: tris.len() as u32 });
            tris.push(Tri { v0: v0 + Vec3::X + Vec3::Y, e1: -Vec3::X, e2: -Vec3::Y, shape: 0, prim: tris.len() as u32 });
        }
    }
    let bvh = Bvh::build(tris.clone());
    let (nodes, packets) = bvh.layout();
    assert!(packets * 4 >= tris.len() && packets * 4 < tris.len() * 3 / 2, "packets {packets}");
    assert!(nodes > 0 && nodes < packets, "nodes {nodes}");
    let mut r = Pcg32::new(2, 2);
    for _ in 0..300 {
        let (x, y) = (r.next_f32() * n as f32, r.next_f32() * n as f32);
        let ray = Ray::new(Vec3::new(x, y, 5.0), (Vec3::new(x + 3.0 * (r.next_f32() - 0.5), y + 3.0 * (r.next_f32() - 0.5), 0.0) - Vec3::new(x, y, 5.0)).normalize());
        assert_eq!(brute(&tris, &ray), bvh.intersect(&ray, false).map(|h| (h.t, h.prim)));
    }
}

#[test]
fn bvh_matches_brute_force_on_matpreview() {
    // A real mesh: Mitsuba's material-preview scene (61,600 triangles: backdrop, core, shell).
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/scenes/matpreview/matpreview.serialized");
    if !file.exists() {
        eprintln!("skipped: {} is absent (../shared holds Mitsuba's material-preview scene)", file.display());
        return;
    }
    let mut tris = vec![];
    for shape in 0..3u32 {
        let m = gonio::render::serialized::load(&file, shape as usize).unwrap();
        for (k, t) in m.tri.iter().enumerate() {
            let (a, b, c) = (m.p[t[0] as usize], m.p[t[1] as usize], m.p[t[2] as usize]);
            tris.push(Tri { v0: a, e1: b - a, e2: c - a, shape, prim: k as u32 });
        }
    }
    // Rays toward points on random triangles (most hit, many graze neighbours),
    // from around the object, from inside its shells, and as finite segments.
    let mut r = Pcg32::new(3, 5);
    let rays: Vec<Ray> = (0..1200)
        .map(|k| {
            let t = &tris[(r.next_f32() * tris.len() as f32) as usize % tris.len()];
            let (u, v) = (r.next_f32(), r.next_f32());
            let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
            let target = t.v0 + t.e1 * u + t.e2 * v;
            let o = if k % 3 == 0 { rand_vec(&mut r, 0.5) + Vec3::new(0.0, 0.0, 1.0) } else { target + rand_vec(&mut r, 1.0).normalize() * 4.0 };
            Ray { o, d: (target - o).normalize(), tmax: if k % 5 == 0 { (target - o).length() * 0.999 } else { f32::INFINITY } }
        })
        .collect();
    check_bvh(tris, &rays, 700);
}
