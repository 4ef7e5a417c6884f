//! Every parser of files that come from elsewhere, fed raw bytes: the entry
//! point of the cargo-fuzz targets (`fuzz/`) and of the regression corpus
//! test (`tests/fuzz_corpus.rs`), so both exercise exactly the same code.
//! A parser may refuse its input with an error; it may never panic, hang or
//! allocate what the input merely claims.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Fuzz targets: the format each one feeds.
pub const TARGETS: &[&str] = &["tensor", "merl", "xml", "serialized", "obj", "ply", "exr", "hdr", "png", "btf"];

fn temp_file(ext: &str, data: &[u8]) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let p = std::env::temp_dir().join(format!("gonio-fuzz-{}-{}.{ext}", std::process::id(), N.fetch_add(1, Ordering::Relaxed)));
    std::fs::write(&p, data).expect("temp dir writable");
    p
}

/// Parse `data` as `target`'s format; true if it was accepted.
pub fn parse(target: &str, data: &[u8]) -> bool {
    match target {
        "tensor" => crate::measured::tensor::TensorFile::parse(std::path::Path::new("fuzz.bsdf"), data.to_vec())
            .and_then(|tf| crate::measured::rgl::Rgl::from_tensor(&tf))
            .is_ok(),
        "serialized" => (0..2).any(|i| crate::render::serialized::parse(data, i, "fuzz").is_ok()),
        "obj" => crate::render::obj::parse(&String::from_utf8_lossy(data), "fuzz.obj").is_ok(),
        "ply" => crate::render::ply::parse(data, "fuzz.ply").is_ok(),
        "hdr" => crate::render::image::parse_hdr(data).is_ok(),
        "btf" => crate::microsurface::btf_file::BtfTable::from_bytes(data).is_ok(),
        "merl" | "exr" | "png" | "xml" => {
            let ext = match target {
                "merl" => "binary",
                t => t,
            };
            let p = temp_file(ext, data);
            let ok = match target {
                "merl" => crate::measured::merl::Merl::open(&p).is_ok(),
                "xml" => crate::catalogue::scene::load_xml(&p, &[], &Default::default()).is_ok(),
                _ => crate::render::image::read(&p, false).is_ok(),
            };
            let _ = std::fs::remove_file(&p);
            ok
        }
        other => panic!("unknown fuzz target '{other}' (known: {})", TARGETS.join(", ")),
    }
}
