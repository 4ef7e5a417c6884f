//! Render a scene file from Rust: `cargo run --release --example render_scene -- scene.xml out.exr [spp]`.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: render_scene scene.xml out.exr|out.png [spp]");
        std::process::exit(2);
    }
    let ov = gonio::render::Overrides { spp: args.get(3).and_then(|s| s.parse().ok()), seed: None };
    let t0 = std::time::Instant::now();
    let scene = gonio::render::load_xml(std::path::Path::new(&args[1]), &[], &ov).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let t1 = std::time::Instant::now();
    let img = gonio::render::render(&scene, &gonio::render::Options { overrides: ov, progress: true });
    eprintln!("load {:.2}s render {:.2}s, {} triangles", (t1 - t0).as_secs_f64(), t1.elapsed().as_secs_f64(), scene.bvh.tris.len());
    if let Err(e) = gonio::render::image::write(&img, std::path::Path::new(&args[2])) {
        eprintln!("error: {e}");
        std::process::exit(2);
    }
}
