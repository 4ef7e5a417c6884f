//! Writes roughplastic's precomputed interface tables, crates/gonio/data/roughplastic_tables.bin
//! (see gonio::bsdf::roughplastic_tables): `cargo run --release -p gonio --example roughplastic_tables`.
//! Run it after changing the grid (the crate compiles against any file of the grid's size).

fn main() -> std::io::Result<()> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/roughplastic_tables.bin");
    let t = std::time::Instant::now();
    let bytes = gonio::bsdf::roughplastic_tables::file_bytes();
    let tmp = path.with_extension("bin.tmp");
    std::fs::write(&tmp, &bytes)?;
    std::fs::rename(&tmp, &path)?;
    eprintln!("{}: {} bytes in {:.1} s", path.display(), bytes.len(), t.elapsed().as_secs_f64());
    Ok(())
}
