//! Render a scene file from Rust:
//! `cargo run --release --example render_scene -- scene.xml out.exr [spp] [-D name=value ...]`.
fn main() {
    let mut args: Vec<String> = vec![];
    let mut defines: Vec<(String, String)> = vec![];
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let def = if a == "-D" { it.next() } else { a.strip_prefix("-D").map(str::to_string) };
        match def {
            Some(d) => match d.split_once('=') {
                Some((k, v)) => defines.push((k.to_string(), v.to_string())),
                None => {
                    eprintln!("error: -D expects name=value, got '{d}'");
                    std::process::exit(2);
                }
            },
            None => args.push(a),
        }
    }
    if args.len() < 2 {
        eprintln!("usage: render_scene scene.xml out.exr|out.png [spp] [-D name=value ...]");
        std::process::exit(2);
    }
    let ov = gonio::render::Overrides { spp: args.get(2).and_then(|s| s.parse().ok()), seed: None };
    let t0 = std::time::Instant::now();
    let scene = gonio::catalogue::scene::load_xml(std::path::Path::new(&args[0]), &defines, &ov).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let t1 = std::time::Instant::now();
    let img = gonio::render::render(&scene, &gonio::render::Options { overrides: ov, progress: true, cancel: None }).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let (nodes, packets) = scene.bvh.layout();
    eprintln!("load {:.2}s render {:.2}s, {} triangles ({nodes} BVH nodes, {packets} packets of 4)", (t1 - t0).as_secs_f64(), t1.elapsed().as_secs_f64(), scene.bvh.len());
    if let Err(e) = gonio::render::image::write(&img, std::path::Path::new(&args[1])) {
        eprintln!("error: {e}");
        std::process::exit(2);
    }
}
