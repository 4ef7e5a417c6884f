//! Issue #19 (Rust side): hostile or careless input never crashes, hangs or
//! gives a silently wrong value. Each case here is one the issue found:
//! nesting and expansion bombs in scenes, files that are not regular files,
//! decompression bombs, corrupted measured data and PLY indices. Every error
//! must name the file and the limit or the reason.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("gonio-robust-inputs-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn tmp(name: &str, data: &[u8]) -> PathBuf {
    let p = dir().join(name);
    std::fs::write(&p, data).unwrap();
    p
}

/// The message names `file` and says each of `parts`.
#[track_caller]
fn says(msg: &str, file: &str, parts: &[&str]) {
    assert!(msg.contains(file), "the error does not name the file '{file}': {msg}");
    for p in parts {
        assert!(msg.contains(p), "the error does not say '{p}': {msg}");
    }
}

fn scene_err(name: &str, xml: &str) -> String {
    let p = tmp(name, xml.as_bytes());
    match gonio::render::xml::load_file(&p, &[]) {
        Ok(_) => panic!("{name}: accepted"),
        Err(e) => e.to_string(),
    }
}

// ---------------------------------------------------------------- scenes

#[test]
fn deep_nesting_is_refused_with_the_limit() {
    let n = 5000;
    let xml = format!("<scene version=\"3.0.0\"><shape type=\"sphere\">{}{}</shape></scene>", "<bsdf type=\"twosided\">".repeat(n), "</bsdf>".repeat(n));
    let e = scene_err("deep.xml", &xml);
    says(&e, "deep.xml", &["nested more than 64 deep", "limit"]);
    // At the limit it parses (the scene's own checks come later).
    let ok = format!("<scene version=\"3.0.0\"><shape type=\"sphere\">{}{}</shape></scene>", "<bsdf type=\"twosided\">".repeat(60), "</bsdf>".repeat(60));
    gonio::render::xml::load_str(&ok, "ok.xml", None, &[]).unwrap();
}

#[test]
fn exponential_default_expansion_is_bounded() {
    // Each <default> repeats the previous one ten times: 10^10 bytes at the last.
    let mut xml = String::from("<scene version=\"3.0.0\"><default name=\"a0\" value=\"1234567890\"/>");
    for k in 1..10 {
        xml += &format!("<default name=\"a{k}\" value=\"{}\"/>", format!("$a{}", k - 1).repeat(10));
    }
    xml += "<integrator type=\"path\"><string name=\"x\" value=\"$a9\"/></integrator></scene>";
    assert!(xml.len() < 1200);
    let t = std::time::Instant::now();
    let e = scene_err("defaults.xml", &xml);
    says(&e, "defaults.xml", &["1048576 bytes", "limit"]);
    assert!(t.elapsed() < Duration::from_secs(5));
}

#[test]
fn exponential_reference_expansion_is_bounded() {
    // Each object references the previous one ten times: 10^9 objects at level 9.
    let mut xml = String::from("<scene version=\"3.0.0\"><bsdf type=\"diffuse\" id=\"b0\"/>");
    for k in 1..10 {
        xml += &format!("<bsdf type=\"blendbsdf\" id=\"b{k}\">{}</bsdf>", format!("<ref id=\"b{}\"/>", k - 1).repeat(10));
    }
    xml += "</scene>";
    let e = scene_err("refs.xml", &xml);
    says(&e, "refs.xml", &["objects (the limit)", "131072"]);
}

#[test]
fn include_says_it_is_not_supported() {
    let e = scene_err("include.xml", "<scene version=\"3.0.0\"><include filename=\"other.xml\"/></scene>");
    says(&e, "include.xml", &["<include> is not supported"]);
    assert!(!e.contains("'name' attribute"), "{e}");
}

// ---------------------------------------------------------------- not regular files

/// Run `f` on a thread; a reader that blocks fails the test instead of hanging it.
fn within<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(10)).unwrap_or_else(|_| panic!("{what}: the reader did not return within 10 s (it blocks)"))
}

#[cfg(unix)]
#[test]
fn every_reader_refuses_fifos_and_devices() {
    type Reader = fn(&Path) -> Result<(), String>;
    fn e<T>(r: gonio::Result<T>) -> Result<(), String> {
        r.map(|_| ()).map_err(|e| e.to_string())
    }
    let readers: &[(&str, Reader)] = &[
        ("binary", |p| e(gonio::measured::merl::Merl::open(p))),
        ("gbtf", |p| e(gonio::microsurface::btf_file::BtfTable::read(p))),
        ("bsdf", |p| e(gonio::measured::tensor::TensorFile::open(p))),
        ("xml", |p| e(gonio::render::xml::load_file(p, &[]))),
        ("ply", |p| e(gonio::render::ply::load(p))),
        ("obj", |p| e(gonio::render::obj::load(p))),
        ("serialized", |p| e(gonio::render::serialized::load(p, 0))),
        ("exr", |p| e(gonio::render::image::read(p, false))),
        ("hdr", |p| e(gonio::render::image::read(p, false))),
        ("png", |p| e(gonio::render::image::read(p, false))),
    ];
    let d = dir().join("special");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    for (ext, read) in readers {
        let fifo = d.join(format!("fifo.{ext}"));
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        let zero = d.join(format!("zero.{ext}"));
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
        for (p, kind) in [(fifo, "FIFO"), (zero, "character device")] {
            let read = *read;
            let q = p.clone();
            let msg = within(&p.display().to_string(), move || read(&q)).expect_err("accepted");
            says(&msg, &p.display().to_string(), &[kind, "not a regular file"]);
        }
    }
}

// ---------------------------------------------------------------- measured data

use gonio::measured::tensor::TensorFile;
use gonio::measured::Rgl;
use gonio::Bsdf;

fn tiny_rgl() -> (PathBuf, Vec<u8>) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/tensor/tiny_rgl.bsdf");
    let b = std::fs::read(&p).unwrap();
    (p, b)
}

/// f of an RGL material at a fixed set of direction pairs (bit patterns).
fn fingerprint(r: &Rgl) -> Vec<u32> {
    let ctx = gonio::Context::default();
    let mut out = vec![];
    for k in 0..24 {
        let (t1, p1, t2, p2) = (0.05 + 0.06 * k as f32, 0.3 * k as f32, 1.4 - 0.05 * k as f32, 2.0 + 0.2 * k as f32);
        let f = r.eval(&ctx, gonio::geometry::spherical_direction(t1, p1), gonio::geometry::spherical_direction(t2, p2));
        out.extend(f.to_array().map(f32::to_bits));
    }
    out
}

/// The header of a tensor file ends where its first field's data starts.
fn header_len(b: &[u8]) -> usize {
    TensorFile::parse(Path::new("x.bsdf"), b.to_vec()).unwrap().fields.iter().map(|f| f.offset).min().unwrap()
}

#[test]
fn every_tensor_header_byte_flip_is_refused_or_harmless() {
    let (_, b) = tiny_rgl();
    let good = fingerprint(&Rgl::from_tensor(&TensorFile::parse(Path::new("tiny.bsdf"), b.clone()).unwrap()).unwrap());
    let n = header_len(&b);
    let (mut refused, mut same) = (0, 0);
    for i in 0..n {
        for mask in [0x01u8, 0x10, 0x80, 0xFF] {
            let mut m = b.clone();
            m[i] ^= mask;
            match TensorFile::parse(Path::new("tiny.bsdf"), m).and_then(|t| Rgl::from_tensor(&t)) {
                Err(_) => refused += 1,
                Ok(r) => {
                    assert_eq!(fingerprint(&r), good, "byte {i} ^ {mask:#x} of the header was accepted and changed the data");
                    same += 1;
                }
            }
        }
    }
    // Most flips break a name, a type or an extent; the rest (the description's text) change no value.
    assert!(refused > 3 * same, "{refused} refused, {same} accepted");
}

/// `tiny_rgl.bsdf` with the float32 data of `field` changed by `f`.
fn patched(field: &str, f: impl Fn(usize, f32) -> f32) -> Vec<u8> {
    let (_, mut b) = tiny_rgl();
    let t = TensorFile::parse(Path::new("x.bsdf"), b.clone()).unwrap();
    let fl = t.fields.iter().find(|x| x.name == field).unwrap();
    for k in 0..fl.len {
        let at = fl.offset + 4 * k;
        let v = f32::from_le_bytes(b[at..at + 4].try_into().unwrap());
        b[at..at + 4].copy_from_slice(&f(k, v).to_le_bytes());
    }
    b
}

fn rgl_result(b: Vec<u8>) -> Result<Rgl, String> {
    TensorFile::parse(Path::new("bad.bsdf"), b).and_then(|t| Rgl::from_tensor(&t)).map_err(|e| e.to_string())
}

#[test]
fn corrupted_rgl_values_are_refused_on_load() {
    let cases: Vec<(&str, Vec<u8>, &[&str])> = vec![
        ("rgb × −1000", patched("rgb", |_, v| -1000.0 * v), &["'rgb'", "negative"]),
        ("rgb × 1e37", patched("rgb", |_, v| 1e37 * v), &["'rgb'", "|value| ≤ 1e4"]),
        ("ndf negated", patched("ndf", |_, v| -v), &["'ndf'", "byte"]),
        ("sigma negated", patched("sigma", |_, v| -v), &["'sigma'", "projected area > 0"]),
        ("sigma zero", patched("sigma", |k, v| if k == 5 { 0.0 } else { v }), &["'sigma'", "element 5"]),
        ("luminance negative", patched("luminance", |k, v| if k == 7 { -v } else { v }), &["'luminance'", "element 7", "≥ 0"]),
        ("vndf slice zero", patched("vndf", |k, v| if k < 16 { 0.0 } else { v }), &["'vndf' slice 0", "zero everywhere"]),
    ];
    for (what, b, parts) in cases {
        let e = rgl_result(b).map(|_| ()).expect_err(what);
        says(&e, "bad.bsdf", parts);
    }
    // Small negative values (out-of-gamut spectra) stay legal, as in Mitsuba.
    rgl_result(patched("rgb", |k, v| if k % 10 == 0 { -0.01 } else { v })).unwrap();
}

#[test]
fn rgl_files_of_the_database_pass_the_value_checks() {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/measured");
    let Ok(rd) = std::fs::read_dir(&d) else {
        eprintln!("skipping: {} is absent", d.display());
        return;
    };
    for p in rd.map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "bsdf")) {
        Rgl::open(&p).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn merl_dimensions_and_overflowing_values() {
    use gonio::measured::merl::{write_values, Merl, N};
    // Huge dimensions are named as such, not as "not positive".
    let mut head = vec![];
    for d in [3i32, i32::MAX, i32::MAX] {
        head.extend_from_slice(&d.to_le_bytes());
    }
    let p = tmp("huge.binary", &head);
    let e = Merl::open(&p).unwrap_err().to_string();
    says(&e, "huge.binary", &["[3, 2147483647, 2147483647]", "expected [90, 90, 180]"]);
    assert!(!e.contains("not positive"), "{e}");
    head[4..8].copy_from_slice(&(-5i32).to_le_bytes());
    let e = Merl::open(&tmp("neg.binary", &head)).unwrap_err().to_string();
    says(&e, "neg.binary", &["dimension 1 at byte 4 is -5, not positive"]);
    // A value that overflows float32 once scaled: an error, not f = 0.
    let p = dir().join("over.binary");
    write_values(&p, &std::array::from_fn(|_| vec![0.5f32; N])).unwrap();
    let mut b = std::fs::read(&p).unwrap();
    let at = 12 + 8 * (N + 1000);
    b[at..at + 8].copy_from_slice(&1e300f64.to_le_bytes());
    std::fs::write(&p, &b).unwrap();
    let e = Merl::open(&p).unwrap_err().to_string();
    says(&e, "over.binary", &[&format!("byte {at}"), "channel G", "above the limit of 1e10"]);
}

#[test]
fn btf_values_beyond_the_limit_are_refused() {
    use gonio::microsurface::btf_file::BtfTable;
    let mut t = BtfTable::zeros(1, 1, 2, 2);
    t.data.iter_mut().for_each(|x| *x = 0.25);
    let mut b = t.to_bytes();
    let n = b.len();
    b[n - 8..n - 4].copy_from_slice(&3e38f32.to_le_bytes());
    let e = BtfTable::from_bytes(&b).unwrap_err();
    assert!(e.contains("3e38") || e.contains("300000"), "{e}");
    assert!(e.contains("the limit"), "{e}");
}

// ---------------------------------------------------------------- meshes and images

#[test]
fn negative_ply_indices_name_the_face() {
    let ply = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 -1 2\n";
    let e = gonio::render::ply::parse(ply, "neg.ply").unwrap_err().to_string();
    says(&e, "neg.ply", &["face 1", "vertex index 1 is -1", "≥ 0"]);
    let mut ok = ply.to_vec();
    ok.truncate(ok.len() - 9);
    ok.extend_from_slice(b"3 2 1 0\n");
    assert_eq!(gonio::render::ply::parse(&ok, "ok.ply").unwrap().tri, vec![[0, 1, 2], [2, 1, 0]]);
}

/// A PNG whose header claims `w × h` RGB pixels, with a few bytes of (one-colour) data.
fn png_header(w: u32, h: u32) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, t: &[u8], d: &[u8]) {
        out.extend_from_slice(&(d.len() as u32).to_be_bytes());
        out.extend_from_slice(t);
        out.extend_from_slice(d);
        let mut crc = 0xFFFF_FFFFu32;
        for &b in t.iter().chain(d) {
            crc ^= b as u32;
            for _ in 0..8 {
                crc = if crc & 1 != 0 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
            }
        }
        out.extend_from_slice(&(!crc).to_be_bytes());
    }
    let mut b = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(&mut b, b"IHDR", &ihdr);
    chunk(&mut b, b"IDAT", &[0x78, 0x9c, 0x03, 0x00]);
    chunk(&mut b, b"IEND", &[]);
    b
}

#[test]
fn images_beyond_the_pixel_limit_are_refused_before_decoding() {
    let p = tmp("bomb.png", &png_header(16384, 16384));
    let e = gonio::render::image::read(&p, false).unwrap_err().to_string();
    says(&e, "bomb.png", &["16384 × 16384", "more than the limit of 134217728"]);
    let hdr = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 16384 +X 16384\n".to_vec();
    let e = gonio::render::image::parse_hdr(&hdr).unwrap_err();
    assert!(e.contains("16384×16384") && e.contains("134217728"), "{e}");
}

#[test]
fn negative_or_huge_pixels_are_refused_with_the_count() {
    use gonio::render::image::{read, write, Image};
    let mut img = Image::new(4, 3);
    img.data.iter_mut().for_each(|c| *c = gonio::Rgb::splat(0.5));
    let p = dir().join("ok.exr");
    write(&img, &p).unwrap();
    read(&p, false).unwrap();
    img.data[5] = gonio::Rgb::new(0.2, -0.85, 0.1);
    img.data[9] = gonio::Rgb::splat(3e38);
    let p = dir().join("bad.exr");
    write(&img, &p).unwrap();
    let e = read(&p, false).unwrap_err().to_string();
    says(&e, "bad.exr", &["pixel (x 1, y 1)", "2 of 12 pixels", "negative, non-finite or ≥ 1e30"]);
}

#[test]
fn concurrent_image_writes_to_one_path_all_succeed_whole() {
    use gonio::render::image::{write, Image};
    let d = dir().join("concurrent");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let target = d.join("out.png");
    let images: Vec<Image> = (0..4)
        .map(|k| {
            let mut img = Image::new(64 + k, 48);
            img.data.iter_mut().enumerate().for_each(|(i, c)| *c = gonio::Rgb::splat(((i * (k + 3)) % 97) as f32 / 97.0));
            img
        })
        .collect();
    let encoded: Vec<Vec<u8>> = images
        .iter()
        .enumerate()
        .map(|(k, img)| {
            let p = d.join(format!("ref{k}.png"));
            write(img, &p).unwrap();
            let b = std::fs::read(&p).unwrap();
            std::fs::remove_file(&p).unwrap();
            b
        })
        .collect();
    for round in 0..15 {
        std::thread::scope(|s| {
            let hs: Vec<_> = images.iter().map(|img| s.spawn(|| write(img, &target))).collect();
            for h in hs {
                h.join().unwrap().unwrap_or_else(|e| panic!("round {round}: {e}"));
            }
        });
        let got = std::fs::read(&target).unwrap();
        assert!(encoded.contains(&got), "round {round}: the file equals none of the four images");
    }
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "temporary files left behind");
}
