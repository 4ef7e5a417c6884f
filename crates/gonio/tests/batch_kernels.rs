//! Every batch path (SoA chunk kernels, SIMD math) against the model's own
//! scalar `eval`, `pdf` and `sample`, pair by pair, on directions that include
//! grazing, below-horizon and unusable ones. The scalar path is the
//! reference (it is what the Mitsuba cross-checks test).

use gonio::bsdf::Context;
use gonio::params::{Dict, Value};
use gonio::sampling::Pcg32;
use gonio::Vec3;

fn rgb(v: [f64; 3]) -> Value {
    Value::List(v.iter().map(|x| Value::Float(*x)).collect())
}

/// Model configurations the kernels must reproduce: each hot model in several forms.
fn configs() -> Vec<Dict> {
    let d = |t: &str, kv: &[(&str, Value)]| {
        let mut d = Dict::new();
        d.set("type", Value::Str(t.into()));
        for (k, v) in kv {
            d.set(*k, v.clone());
        }
        d
    };
    let s = |x: &str| Value::Str(x.into());
    let f = Value::Float;
    let b = Value::Bool;
    let checker = |c0: f64, c1: f64| Value::Dict(d("checkerboard", &[("color0", f(c0)), ("color1", f(c1))]));
    vec![
        d("diffuse", &[("reflectance", rgb([0.2, 0.5, 0.8]))]),
        d("roughconductor", &[("distribution", s("ggx")), ("alpha_u", f(0.1)), ("alpha_v", f(0.3)), ("material", s("Au"))]),
        d("roughconductor", &[("distribution", s("ggx")), ("alpha", f(0.02)), ("material", s("Cu"))]),
        d("roughconductor", &[("distribution", s("beckmann")), ("alpha", f(0.4)), ("material", s("Al"))]),
        d("roughconductor", &[("distribution", s("ggx")), ("alpha", f(0.5)), ("sample_visible", b(false))]),
        d("roughconductor", &[("distribution", s("ggx")), ("alpha", f(0.3)), ("height_correlated", b(true)), ("material", s("Ag"))]),
        d("roughdielectric", &[("distribution", s("ggx")), ("alpha", f(0.2)), ("int_ior", s("bk7")), ("ext_ior", s("air"))]),
        d("roughdielectric", &[("distribution", s("ggx")), ("alpha_u", f(0.05)), ("alpha_v", f(0.4)), ("int_ior", f(1.33))]),
        d("roughdielectric", &[("distribution", s("beckmann")), ("alpha", f(0.3)), ("int_ior", f(2.4))]),
        d("principled", &[("base_color", rgb([0.8, 0.3, 0.2])), ("roughness", f(0.4)), ("metallic", f(0.3)), ("spec_trans", f(0.2))]),
        d("principled", &[("roughness", f(0.05)), ("anisotropic", f(0.7)), ("clearcoat", f(0.8)), ("sheen", f(0.5))]),
        d("principled", &[("metallic", f(1.0)), ("roughness", f(0.9))]),
        d("principled", &[("spec_trans", f(1.0)), ("roughness", f(0.2)), ("eta", f(1.5))]),
        d("principled", &[("flatness", f(0.6)), ("spec_tint", f(0.5)), ("sheen_tint", f(0.4)), ("sheen", f(0.3)), ("clearcoat", f(0.5)), ("clearcoat_gloss", f(0.7))]),
        d("roughconductor", &[("distribution", s("beckmann")), ("alpha_u", f(0.08)), ("alpha_v", f(0.5)), ("sample_visible", b(false)), ("material", s("Au"))]),
        d("roughconductor", &[("distribution", s("beckmann")), ("alpha", f(0.3)), ("height_correlated", b(true)), ("material", s("Cu"))]),
        d("roughdielectric", &[("distribution", s("ggx")), ("alpha", f(0.3)), ("sample_visible", b(false)), ("int_ior", f(1.5))]),
        d("roughdielectric", &[("distribution", s("beckmann")), ("alpha_u", f(0.2)), ("alpha_v", f(0.6)), ("height_correlated", b(true)), ("int_ior", f(1.7))]),
        // Textured parameters: the chunk constants are made per chunk at the batch's uv
        // (uniform ones once at load); checked at a uv in each checkerboard's second color.
        d("roughconductor", &[("distribution", s("ggx")), ("alpha", checker(0.05, 0.4)), ("material", s("Au"))]),
        d("roughdielectric", &[("distribution", s("ggx")), ("alpha", checker(0.4, 0.1)), ("int_ior", f(1.5))]),
        d("principled", &[("roughness", checker(0.8, 0.2)), ("metallic", checker(0.0, 0.6)), ("spec_trans", f(0.3))]),
        // Wrappers forward chunks to the nested kernels.
        d("twosided", &[("bsdf", Value::Dict(d("roughconductor", &[("distribution", s("ggx")), ("alpha", f(0.2)), ("material", s("Au"))])))]),
        d("twosided", &[("a", Value::Dict(d("diffuse", &[]))), ("b", Value::Dict(d("roughconductor", &[("alpha", f(0.3))])))]),
        d("blendbsdf", &[("weight", f(0.3)), ("a", Value::Dict(d("diffuse", &[]))), ("b", Value::Dict(d("roughconductor", &[("distribution", s("ggx")), ("alpha", f(0.1))])))]),
    ]
    .into_iter()
    .chain(measured_files().iter().map(|p| d("measured", &[("filename", s(&p.display().to_string()))])))
    .chain(merl_files().iter().map(|p| d("merl", &[("filename", s(&p.display().to_string()))])))
    .collect()
}

/// MERL tables tabulated from analytic models (no MERL file is in ../shared):
/// a sharp gold highlight, which the square-root θh spacing resolves near
/// the pole, and a rough plastic; both hold no-data bins below the horizon.
fn merl_files() -> Vec<std::path::PathBuf> {
    let dir = std::env::temp_dir().join(format!("gonio-batch-kernels-merl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut d = Dict::new();
    for (k, v) in [("type", "roughconductor"), ("distribution", "ggx"), ("material", "Au")] {
        d.set(k, Value::Str(v.into()));
    }
    d.set("alpha", Value::Float(0.15));
    let mut e = Dict::new();
    e.set("type", Value::Str("roughplastic".into()));
    e.set("alpha", Value::Float(0.3));
    e.set("diffuse_reflectance", rgb([0.6, 0.3, 0.1]));
    [("gold", d), ("plastic", e)]
        .into_iter()
        .map(|(name, dict)| {
            let p = dir.join(format!("{name}.binary"));
            gonio::measured::merl::export(&*gonio::load(&dict).unwrap().bsdf, &p).unwrap();
            p
        })
        .collect()
}

/// RGL files for the `measured` kernels: the real (isotropic) materials of
/// ../shared where present, and synthetic anisotropic ones that exercise the
/// azimuth folding (no anisotropic file is in ../shared).
fn measured_files() -> Vec<std::path::PathBuf> {
    let shared = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/measured");
    let mut files: Vec<_> = std::fs::read_dir(&shared).map(|r| r.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "bsdf")).collect()).unwrap_or_default();
    files.sort();
    if files.is_empty() {
        eprintln!("RGL materials not found in {} (../shared absent): testing the synthetic anisotropic files only", shared.display());
    }
    let dir = std::env::temp_dir().join(format!("gonio-batch-kernels-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Measured azimuth ranges 2π, π and π/2: folding by 1 (none), 2 and 4.
    for (k, phi_max) in [std::f32::consts::PI, 0.0, -std::f32::consts::FRAC_PI_2].into_iter().enumerate() {
        let p = dir.join(format!("synthetic_anisotropic_{k}.bsdf"));
        write_synthetic_rgl(&p, -std::f32::consts::PI, phi_max, 40 + k as u64);
        files.push(p);
    }
    files
}

/// A tensor file with smooth positive random tables of the RGL layout.
fn write_synthetic_rgl(path: &std::path::Path, phi_min: f32, phi_max: f32, seed: u64) {
    let mut rng = Pcg32::new(seed, 1);
    let (np, nt, n) = (4usize, 5usize, 9usize);
    let phi: Vec<f32> = (0..np).map(|i| phi_min + (phi_max - phi_min) * i as f32 / (np - 1) as f32).collect();
    let theta: Vec<f32> = (0..nt).map(|i| 1.4 * (i as f32 / (nt - 1) as f32).powf(1.5)).collect();
    // Smooth in every index, as measured tables are (white noise per cell
    // makes warps so steep that f32 rounding differences of the angles grow
    // past the tolerance), with random phases per table.
    let mut table = |len: usize| -> Vec<f32> {
        let (a, b) = (6.283 * rng.next_f32(), 6.283 * rng.next_f32());
        (0..len).map(|i| 0.3 + 0.35 * ((i % n) as f32 * 0.5 + a).sin().abs() + 0.35 * ((i / n) as f32 * 0.3 + b).cos().abs()).collect()
    };
    let fields: Vec<(&str, Vec<u64>, Vec<f32>)> = vec![
        ("phi_i", vec![np as u64], phi),
        ("theta_i", vec![nt as u64], theta),
        ("ndf", vec![n as u64, n as u64], table(n * n)),
        ("sigma", vec![n as u64, n as u64], table(n * n)),
        ("vndf", vec![np as u64, nt as u64, n as u64, n as u64], table(np * nt * n * n)),
        ("luminance", vec![np as u64, nt as u64, n as u64, n as u64], table(np * nt * n * n)),
        ("rgb", vec![np as u64, nt as u64, 3, n as u64, n as u64], table(np * nt * 3 * n * n)),
    ];
    // Header: magic, version 1.0, field count; per field name, ndim, dtype, offset, shape.
    let header_len = 18 + fields.iter().map(|(k, s, _)| 2 + k.len() + 2 + 1 + 8 + 8 * s.len()).sum::<usize>() + (2 + 8 + 2 + 1 + 8 + 8);
    // Fields start 8-byte aligned, packed in header order (as RGL's files and the reader require).
    let body_start = header_len.div_ceil(8) * 8;
    let mut head = b"tensor_file\0".to_vec();
    head.extend_from_slice(&[1, 0]);
    head.extend_from_slice(&(fields.len() as u32 + 1).to_le_bytes());
    let mut body = vec![];
    let mut put = |head: &mut Vec<u8>, name: &str, dtype: u8, shape: &[u64], bytes: &[u8]| {
        head.extend_from_slice(&(name.len() as u16).to_le_bytes());
        head.extend_from_slice(name.as_bytes());
        head.extend_from_slice(&(shape.len() as u16).to_le_bytes());
        head.push(dtype);
        head.extend_from_slice(&((body_start + body.len()) as u64).to_le_bytes());
        for s in shape {
            head.extend_from_slice(&s.to_le_bytes());
        }
        body.extend_from_slice(bytes);
        body.resize(body.len().div_ceil(8) * 8, 0);
    };
    for (name, shape, v) in &fields {
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        put(&mut head, name, 10, shape, &bytes);
    }
    put(&mut head, "jacobian", 1, &[1], &[1]);
    assert_eq!(head.len(), header_len);
    head.resize(body_start, 0);
    head.extend_from_slice(&body);
    std::fs::write(path, head).unwrap();
}

/// Directions of every kind: random over the sphere, near and exactly at the
/// horizon, unnormalized, zero and non-finite.
fn directions(rng: &mut Pcg32, n: usize) -> Vec<[f32; 3]> {
    (0..n)
        .map(|i| match i % 16 {
            0 => [0.0, 0.0, 0.0],
            1 => [f32::NAN, 0.0, 1.0],
            2 => {
                let p = rng.next_f32() * 6.283;
                [p.cos(), p.sin(), 0.0]
            }
            3 => {
                let p = rng.next_f32() * 6.283;
                [p.cos(), p.sin(), 1e-4 * rng.next_f32()]
            }
            4 => [3.0 * rng.next_f32(), -2.0, 5.0 * rng.next_f32()],
            _ => gonio::sampling::square_to_uniform_sphere(rng.next_vec2()).to_array(),
        })
        .collect()
}

fn close(a: f32, b: f32, rel: f32, abs: f32) -> bool {
    (a - b).abs() <= abs + rel * a.abs().max(b.abs())
}

/// Every kernel variant this processor runs (portable, AVX2, AVX-512) against the scalar path.
#[test]
fn chunk_kernels_match_the_scalar_path() {
    use gonio::simd::Level;
    for level in [Level::Portable, Level::Avx2, Level::Avx512] {
        if level > gonio::simd::hardware_level() {
            eprintln!("{level:?}: not on this processor, skipped");
            continue;
        }
        assert_eq!(gonio::simd::set_level(level), level);
        eprintln!("== kernel variant {}", level.name());
        check_every_config(level);
    }
}

/// `level`'s kernels against the scalar path. The FMA variants round each
/// fused multiply-add once where the scalar path rounds twice; in an
/// ill-conditioned lane (principled sample at α ≈ 0.001: the pdf of the drawn
/// direction, re-derived from its half vector, magnifies a 1e-7 change of wi by
/// about 1/α) that moves a value past the tolerance, so those variants may
/// differ in 1 lane in 500 (measured: at most 22 of 20,000, that config; the
/// others at most 3; the same on aarch64, whose every variant fuses), the
/// unfused one (x86-64's portable, the scalar path's own arithmetic) in 1 in 2000.
fn check_every_config(level: gonio::simd::Level) {
    let allowed = |n: usize| if level.fuses() { n / 500 } else { n / 2000 };
    let importance = Context { mode: gonio::TransportMode::Importance, ..Context::default() };
    let runs = configs().into_iter().flat_map(|d| {
        // Refraction scales by η² in radiance mode only: check both modes where it refracts.
        let refracts = matches!(d.type_name(), Some("roughdielectric") | Some("principled"));
        let textured = gonio::load(&d).is_ok_and(|b| b.bsdf.is_spatially_varying());
        // In a checkerboard's second cell, so that the constants at uv = 0 would be wrong there.
        let base = if textured { Context { uv: gonio::Vec2::new(0.75, 0.25), ..Context::default() } } else { Context::default() };
        let mut v = vec![(d.clone(), base)];
        if refracts {
            v.push((d, Context { mode: importance.mode, ..base }));
        }
        v
    });
    for (dict, ctx) in runs {
        let b = gonio::load(&dict).unwrap_or_else(|e| panic!("{e}")).bsdf;
        let mut rng = Pcg32::new(7, 11);
        let n = 20_000;
        let mut wi = directions(&mut rng, n);
        let wo = directions(&mut rng, n);
        // Half the pairs as reflection/transmission around wo, where lobes are non-zero.
        for i in (0..n).step_by(2) {
            if let Some(s) = gonio::batch::sanitize(wo[i]).and_then(|w| b.sample(&ctx, w, rng.next_vec3())) {
                wi[i] = s.wi.to_array();
            }
        }
        let mut f = vec![[0f32; 3]; n];
        let mut p = vec![0f32; n];
        gonio::batch::eval(&*b, &ctx, &wi, &wo, &mut f);
        gonio::batch::pdf(&*b, &ctx, &wi, &wo, &mut p);
        let mut bad = 0;
        for i in 0..n {
            let (fs, ps) = match (gonio::batch::sanitize(wi[i]), gonio::batch::sanitize(wo[i])) {
                (Some(a), Some(c)) => b.eval_pdf(&ctx, a, c),
                _ => (Vec3::ZERO, 0.0),
            };
            let ok = (0..3).all(|c| close(f[i][c], fs[c], 2e-4, 1e-6)) && close(p[i], ps, 2e-4, 1e-6);
            if !ok {
                bad += 1;
                if bad < 5 {
                    eprintln!("{:?}: wi {:?} wo {:?}: batch f {:?} pdf {} vs scalar {:?} {}", dict.type_name(), wi[i], wo[i], f[i], p[i], fs, ps);
                }
            }
        }
        // Directions a hair from a lobe boundary (or, for `measured`, from a seam
        // of its warps, where the scalar path itself jumps by ~1e-5) may fall
        // either side in f32.
        eprintln!("{:?}: {bad} of {n} eval/pdf pairs differ", dict.get("filename").or(dict.get("type")));
        assert!(bad <= allowed(n), "{dict:?} {ctx:?}: {bad} of {n} eval/pdf pairs differ from the scalar path");

        let u: Vec<[f32; 3]> = (0..n).map(|_| rng.next_vec3().to_array()).collect();
        let (mut swi, mut sw, mut sp, mut sl, mut se) = (vec![[0f32; 3]; n], vec![[0f32; 3]; n], vec![0f32; n], vec![0u32; n], vec![0f32; n]);
        gonio::batch::sample(&*b, &ctx, &wo, &u, gonio::batch::SampleOut { wi: (&mut swi).into(), weight: (&mut sw).into(), pdf: &mut sp, lobe: &mut sl, eta: &mut se });
        let mut bad = 0;
        for i in 0..n {
            let s = gonio::batch::sanitize(wo[i]).and_then(|w| b.sample(&ctx, w, Vec3::from_array(u[i])));
            let ok = match s {
                Some(s) if s.pdf > 0.0 && s.weight.is_finite() => {
                    sl[i] == s.lobe.0
                        && (0..3).all(|c| close(swi[i][c], s.wi[c], 1e-4, 2e-5))
                        && (0..3).all(|c| close(sw[i][c], s.weight[c], 5e-4, 1e-6))
                        && close(sp[i], s.pdf, 5e-4, 1e-6)
                        && close(se[i], s.eta, 1e-6, 0.0)
                }
                _ => sl[i] == 0 && sp[i] == 0.0,
            };
            if !ok {
                bad += 1;
                if bad < 5 {
                    eprintln!("{:?}: wo {:?} u {:?}: batch {:?} {:?} {} {} vs scalar {:?}", dict.type_name(), wo[i], u[i], swi[i], sw[i], sp[i], sl[i], s);
                }
            }
            assert!(swi[i].iter().chain(sw[i].iter()).all(|x| x.is_finite()) && sp[i].is_finite() && sp[i] >= 0.0);
        }
        eprintln!("{:?}: {bad} of {n} samples differ", dict.get("filename").or(dict.get("type")));
        assert!(bad <= allowed(n), "{dict:?} {ctx:?}: {bad} of {n} samples differ from the scalar path");
    }
}
