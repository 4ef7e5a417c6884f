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
