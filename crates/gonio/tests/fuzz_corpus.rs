//! The fuzz corpus as a regression test on stable Rust: every seed and every
//! crash found by `make fuzz` (fuzz/corpus/<target>/, fuzz/regressions/<target>/),
//! plus deterministic truncations and byte flips of each, go through the same
//! parsers as the fuzz targets (`gonio::fuzzing::parse`). None may panic.

use gonio::fuzzing::{parse, TARGETS};
use std::path::Path;

fn files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir).map(|r| r.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.is_file()).collect()).unwrap_or_default();
    v.sort();
    v
}

#[test]
fn corpus_and_mutations_never_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let mut seeds_ok = 0;
    for t in TARGETS {
        let seeds = files(&root.join("corpus").join(t));
        assert!(!seeds.is_empty(), "no seed corpus for fuzz target '{t}' (run fuzz/make_corpus.py)");
        for p in seeds.iter().chain(files(&root.join("regressions").join(t)).iter()) {
            let data = std::fs::read(p).unwrap();
            if parse(t, &data) {
                seeds_ok += 1;
            }
            // Truncations and single-byte corruptions: the shapes fuzzers find first.
            let n = data.len();
            for cut in [0, 1, 4, 8, 12, 16, n / 3, n / 2, n.saturating_sub(1)] {
                parse(t, &data[..cut.min(n)]);
            }
            for k in 0..n.min(64) {
                let mut m = data.clone();
                let i = (k * 7919) % n;
                m[i] ^= [0xFF, 0x80, 0x01, 0x7F][k % 4];
                parse(t, &m);
            }
        }
    }
    assert!(seeds_ok >= TARGETS.len() - 2, "most seeds are valid files ({seeds_ok} parsed)");
}
