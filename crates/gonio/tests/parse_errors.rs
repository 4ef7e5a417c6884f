//! Errors a person can act on: for every parser, a truncated or corrupted
//! file gives an error that names the file, where in it the problem is
//! (byte offset for binary formats, line for text) and what was expected.
//! The files are made here (valid ones, then damaged at a known place); the
//! real files of `../shared/data` are truncated as well when that folder exists.

use gonio::measured::merl::{Merl, FILE_BYTES};
use gonio::measured::tensor::TensorFile;
use gonio::microsurface::btf_file::BtfTable;
use gonio::render::{image, obj, ply, serialized};
use std::io::Write;
use std::path::{Path, PathBuf};

fn tmp(name: &str, data: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gonio-parse-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::File::create(&p).unwrap().write_all(data).unwrap();
    p
}

/// The message names the file and contains every one of `parts`.
#[track_caller]
fn says(msg: &str, file: &str, parts: &[&str]) {
    assert!(msg.contains(file), "the error does not name the file '{file}': {msg}");
    for p in parts {
        assert!(msg.contains(p), "the error does not say '{p}': {msg}");
    }
}

fn shared() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if p.is_dir() {
        Some(p)
    } else {
        eprintln!("skipping the real-file cases: {} is absent", p.display());
        None
    }
}

// ---------------------------------------------------------------- tensor

fn tensor_bytes(fields: &[(&str, u8, &[u64])]) -> (Vec<u8>, Vec<usize>) {
    let mut head = b"tensor_file\0".to_vec();
    head.extend_from_slice(&[1, 0]);
    head.extend_from_slice(&(fields.len() as u32).to_le_bytes());
    let meta: usize = fields.iter().map(|(n, _, s)| 2 + n.len() + 2 + 1 + 8 + 8 * s.len()).sum();
    // Fields packed in order, 8-byte aligned (the layout the reader requires).
    let start = (head.len() + meta).div_ceil(8) * 8;
    let (mut body, mut header_at) = (vec![], vec![]);
    for (n, dt, shape) in fields {
        body.resize(body.len().div_ceil(8) * 8, 0);
        let offset = start + body.len();
        header_at.push(head.len());
        head.extend_from_slice(&(n.len() as u16).to_le_bytes());
        head.extend_from_slice(n.as_bytes());
        head.extend_from_slice(&(shape.len() as u16).to_le_bytes());
        head.push(*dt);
        head.extend_from_slice(&(offset as u64).to_le_bytes());
        for s in *shape {
            head.extend_from_slice(&s.to_le_bytes());
        }
        let len = shape.iter().product::<u64>() as usize * 4;
        body.extend(std::iter::repeat(0u8).take(len));
    }
    head.resize(start, 0);
    head.extend_from_slice(&body);
    (head, header_at)
}

#[test]
fn tensor_errors_give_byte_offsets() {
    let (ok, header_at) = tensor_bytes(&[("theta_i", 10, &[4]), ("ndf", 10, &[3, 5])]);
    let p = Path::new("damaged.bsdf");
    assert!(TensorFile::parse(p, ok.clone()).is_ok());
    // Cut inside the first field's shape (name 2 + 7, ndim 2, dtype 1, offset 8, then the shape).
    let cut = header_at[0] + 27;
    let e = TensorFile::parse(p, ok[..cut].to_vec()).unwrap_err().to_string();
    says(&e, "damaged.bsdf", &["truncated", &format!("at byte {} of {cut}", header_at[0] + 20), "field 'theta_i' (from byte 18)"]);
    // An unknown element type: the byte that holds it.
    let mut bad = ok.clone();
    let dt_at = header_at[1] + 2 + 3 + 2;
    bad[dt_at] = 42;
    let e = TensorFile::parse(p, bad).unwrap_err().to_string();
    says(&e, "damaged.bsdf", &[&format!("byte {dt_at}"), "unknown element type 42", "expected 1 to 11"]);
    // A wrong magic, a wrong version.
    let mut bad = ok.clone();
    bad[0] = b'x';
    says(&TensorFile::parse(p, bad).unwrap_err().to_string(), "damaged.bsdf", &["byte 0", "tensor_file"]);
    let mut bad = ok.clone();
    bad[12] = 7;
    says(&TensorFile::parse(p, bad).unwrap_err().to_string(), "damaged.bsdf", &["byte 12", "version 7.0", "expected 1"]);
    // A non-finite value: its byte.
    let mut bad = ok.clone();
    let t = TensorFile::parse(p, ok.clone()).unwrap();
    let at = t.fields[1].offset + 4 * 6;
    bad[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    let e = TensorFile::parse(p, bad).unwrap().f32s("ndf").unwrap_err().to_string();
    says(&e, "damaged.bsdf", &[&format!("at byte {at}"), "element 6", "expected finite"]);
    // Data cut short: the field, its offset and the file's size.
    let e = TensorFile::parse(p, ok[..ok.len() - 4].to_vec()).unwrap_err().to_string();
    says(&e, "damaged.bsdf", &["field 'ndf'", &format!("header at byte {}", header_at[1]), &format!("only {} bytes", ok.len() - 4)]);
    // Not an RGL material: which field is missing, which are there.
    let e = gonio::measured::rgl::Rgl::from_tensor(&TensorFile::parse(p, ok).unwrap()).unwrap_err().to_string();
    says(&e, "damaged.bsdf", &["'phi_i' is missing", "'theta_i'", "'ndf'"]);
}

#[test]
fn real_rgl_file_truncated_and_reshaped() {
    let Some(data) = shared() else { return };
    let src = data.join("measured/paper_white_rgb.bsdf");
    let bytes = std::fs::read(&src).unwrap();
    let p = tmp("paper_cut.bsdf", &bytes[..bytes.len() / 2]);
    let e = gonio::measured::rgl::Rgl::open(&p).unwrap_err().to_string();
    says(&e, "paper_cut.bsdf", &["claims", "at offset", &format!("only {} bytes", bytes.len() / 2), "truncated or corrupted"]);
    // A shape that does not fit the others: its field and where its data is.
    let tf = TensorFile::parse(&src, bytes.clone()).unwrap();
    let vndf = tf.fields.iter().find(|f| f.name == "vndf").unwrap().clone();
    let mut bad = bytes.clone();
    // The shape words follow name, ndim, dtype and offset in the header: find them by value.
    let needle: Vec<u8> = vndf.shape.iter().flat_map(|&s| (s as u64).to_le_bytes()).collect();
    let at = bad.windows(needle.len()).position(|w| w == needle).unwrap();
    // Swap the first two dimensions: same size, but they no longer match phi_i and theta_i.
    assert_ne!(vndf.shape[0], vndf.shape[1]);
    bad[at..at + 8].copy_from_slice(&(vndf.shape[1] as u64).to_le_bytes());
    bad[at + 8..at + 16].copy_from_slice(&(vndf.shape[0] as u64).to_le_bytes());
    let p = tmp("paper_reshaped.bsdf", &bad);
    let e = gonio::measured::rgl::Rgl::open(&p).unwrap_err().to_string();
    says(&e, "paper_reshaped.bsdf", &["'vndf'", &format!("data at byte {}", vndf.offset)]);
}

// ---------------------------------------------------------------- MERL

#[test]
fn merl_errors_give_byte_offsets() {
    let mut head = Vec::new();
    for d in [90i32, 90, 180] {
        head.extend_from_slice(&d.to_le_bytes());
    }
    let p = tmp("short.binary", &head[..7]);
    says(&Merl::open(&p).unwrap_err().to_string(), "short.binary", &["byte 7", "12-byte header"]);
    let mut dims = head.clone();
    dims[8..12].copy_from_slice(&90i32.to_le_bytes());
    let p = tmp("dims.binary", &dims);
    says(&Merl::open(&p).unwrap_err().to_string(), "dims.binary", &["bytes 0..12", "[90, 90, 90]", "expected [90, 90, 180]"]);
    let p = tmp("cut.binary", &head);
    says(&Merl::open(&p).unwrap_err().to_string(), "cut.binary", &["ends at byte 12", &format!("need {FILE_BYTES} bytes"), "truncated"]);
    // A whole table with one NaN: its byte, channel and bin.
    let mut full = head.clone();
    full.resize(FILE_BYTES as usize, 0);
    let n = gonio::measured::merl::N;
    let i = gonio::measured::merl::index(3, 4, 5);
    let at = 12 + 8 * (n + i); // green plane
    full[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let p = tmp("nan.binary", &full);
    says(&Merl::open(&p).unwrap_err().to_string(), "nan.binary", &[&format!("byte {at}"), "channel G", "θh 3, θd 4, φd 5", "expected a finite number"]);
}

// ---------------------------------------------------------------- serialized

fn serialized_triangle() -> Vec<u8> {
    let mut mesh = 0x1000u32.to_le_bytes().to_vec();
    mesh.extend_from_slice(b"tri\0");
    mesh.extend_from_slice(&3u64.to_le_bytes());
    mesh.extend_from_slice(&1u64.to_le_bytes());
    for x in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        mesh.extend_from_slice(&x.to_le_bytes());
    }
    for i in [0u32, 1, 2] {
        mesh.extend_from_slice(&i.to_le_bytes());
    }
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(&mesh).unwrap();
    let mut out = vec![0x1C, 0x04, 4, 0];
    out.extend(z.finish().unwrap());
    out.extend_from_slice(&0u64.to_le_bytes());
    out.extend_from_slice(&1u32.to_le_bytes());
    out
}

#[test]
fn serialized_errors_give_byte_offsets() {
    let ok = serialized_triangle();
    assert_eq!(serialized::parse(&ok, 0, "t.serialized").unwrap().tri.len(), 1);
    let e = serialized::parse(&ok, 2, "t.serialized").unwrap_err().to_string();
    says(&e, "t.serialized", &["shape_index 2", &format!("byte {}", ok.len() - 4), "1 meshes"]);
    let mut bad = ok.clone();
    bad[2] = 9;
    says(&serialized::parse(&bad, 0, "t.serialized").unwrap_err().to_string(), "t.serialized", &["byte 2", "version 9", "expected 3 or 4"]);
    let mut bad = ok.clone();
    bad[0] = 0;
    says(&serialized::parse(&bad, 0, "t.serialized").unwrap_err().to_string(), "t.serialized", &["byte 0", "expected the magic 0x041C"]);
    // The offset table points past the data.
    let mut bad = ok.clone();
    let n = bad.len();
    bad[n - 12..n - 4].copy_from_slice(&1000u64.to_le_bytes());
    let e = serialized::parse(&bad, 0, "t.serialized").unwrap_err().to_string();
    says(&e, "t.serialized", &[&format!("offset table at byte {}", n - 12), "bytes 1000.."]);
    // Compressed bytes damaged: the stream's place in the file.
    let mut bad = ok.clone();
    for b in &mut bad[8..20] {
        *b ^= 0x5A;
    }
    let e = serialized::parse(&bad, 0, "t.serialized").unwrap_err().to_string();
    says(&e, "t.serialized", &["bytes 4..", "mesh 0", "zlib"]);
}

#[test]
fn real_serialized_file_truncated() {
    let Some(data) = shared() else { return };
    let bytes = std::fs::read(data.join("scenes/matpreview/matpreview.serialized")).unwrap();
    // Drop the middle of the file but keep the offset table: the meshes' streams end early.
    let mut cut = bytes[..bytes.len() / 3].to_vec();
    let tail = 4 + 8 * u32::from_le_bytes(bytes[bytes.len() - 4..].try_into().unwrap()) as usize;
    cut.extend_from_slice(&bytes[bytes.len() - tail..]);
    let e = (0..8).find_map(|i| serialized::parse(&cut, i, "matpreview_cut.serialized").err()).expect("a mesh of the cut file fails").to_string();
    says(&e, "matpreview_cut.serialized", &["byte"]);
}

// ---------------------------------------------------------------- PLY

#[test]
fn ply_errors_give_lines_and_bytes() {
    let header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n";
    let mut ok = header.as_bytes().to_vec();
    for x in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        ok.extend_from_slice(&x.to_le_bytes());
    }
    ok.push(3);
    for i in [0u32, 1, 2] {
        ok.extend_from_slice(&i.to_le_bytes());
    }
    assert_eq!(ply::parse(&ok, "m.ply").unwrap().tri.len(), 1);
    // Binary body cut inside the face: the byte where it ends and what was expected.
    let cut = ok.len() - 6;
    let e = ply::parse(&ok[..cut], "m.ply").unwrap_err().to_string();
    says(&e, "m.ply", &["element 'face' item 0", "'vertex_indices'", &format!("ends at byte {cut}"), "4-byte uint"]);
    // A count that the body cannot hold is refused before anything is read (it used to loop for ever).
    let mut huge = header.replace("element face 1", "element face 1000000000000").into_bytes();
    huge.extend_from_slice(&ok[header.len()..]);
    let e = ply::parse(&huge, "m.ply").unwrap_err().to_string();
    says(&e, "m.ply", &["line 7", "element 'face' claims 1000000000000 items"]);
    let empty_element = "ply\nformat binary_little_endian 1.0\nelement junk 1000000000000000\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    assert!(ply::parse(empty_element.as_bytes(), "m.ply").is_ok(), "an element without properties holds nothing");
    // Header errors: the line.
    let e = ply::parse(header.replace("property float y", "property flaot y").as_bytes(), "m.ply").unwrap_err().to_string();
    says(&e, "m.ply", &["line 5", "unknown type 'flaot'", "expected"]);
    let e = ply::parse(header.replace("binary_little_endian", "binary_middle_endian").as_bytes(), "m.ply").unwrap_err().to_string();
    says(&e, "m.ply", &["line 2", "expected ascii, binary_little_endian or binary_big_endian"]);
    // ASCII body: the line of the bad token.
    let ascii = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 one 0\n3 0 1 2\n";
    let e = ply::parse(ascii.as_bytes(), "a.ply").unwrap_err().to_string();
    says(&e, "a.ply", &["line 12", "expected a float, got 'one'", "element 'vertex' item 2"]);
}

// ---------------------------------------------------------------- OBJ

#[test]
fn obj_errors_give_lines() {
    let e = obj::parse("v 0 0 0\nv 1 0 0\n# a comment\nv 0 1\nf 1 2 3\n", "q.obj").unwrap_err().to_string();
    says(&e, "q.obj", &["line 4", "three numbers"]);
    let e = obj::parse("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 9\n", "q.obj").unwrap_err().to_string();
    says(&e, "q.obj", &["line 5", "out of range"]);
}

// ---------------------------------------------------------------- XML

#[test]
fn xml_errors_give_lines() {
    let p = tmp("bad.xml", b"<scene version=\"3.0.0\">\n  <bsdf type=\"diffuse\">\n    <rgb name=\"reflectance\" value=\"0.5 0.5\"/>\n  </bsdf>\n</scene>\n");
    let e = gonio::catalogue::scene::load_xml(&p, &[], &Default::default()).unwrap_err().to_string();
    says(&e, "bad.xml", &[":3", "<rgb>", "one or three numbers"]);
    let p = tmp("broken.xml", b"<scene version=\"3.0.0\">\n  <bsdf type=\"diffuse\">\n  </bsd>\n</scene>\n");
    let e = gonio::catalogue::scene::load_xml(&p, &[], &Default::default()).unwrap_err().to_string();
    says(&e, "broken.xml", &["malformed XML", "3:"]);
    // Deep nesting is an error, not a stack overflow.
    let mut deep = String::from("<scene version=\"3.0.0\">");
    for _ in 0..100_000 {
        deep.push_str("<bsdf type=\"twosided\">");
    }
    let p = tmp("deep.xml", deep.as_bytes());
    let e = gonio::catalogue::scene::load_xml(&p, &[], &Default::default()).unwrap_err().to_string();
    says(&e, "deep.xml", &[]);
}

/// An integer property given as a float: integral values are integers; a
/// fraction is an error naming the property (it was before `Props::int`'s cast);
/// an integral float beyond 64 bits is out of range, where the cast would
/// have saturated it to i64::MAX and rendered with that.
#[test]
fn xml_integer_properties_given_as_floats() {
    let scene = |v: &str| format!("<scene version=\"3.0.0\">\n  <integrator type=\"path\">\n    <float name=\"max_depth\" value=\"{v}\"/>\n  </integrator>\n  <sensor type=\"perspective\"><film type=\"hdrfilm\"/></sensor>\n  <shape type=\"sphere\"/>\n</scene>\n");
    let load = |name: &str, v: &str| gonio::catalogue::scene::load_xml(&tmp(name, scene(v).as_bytes()), &[], &Default::default());
    assert!(load("int-3.xml", "3").is_ok());
    let e = load("int-2.5.xml", "2.5").unwrap_err().to_string();
    says(&e, "int-2.5.xml", &[":3", "parameter 'max_depth'", "must be an integer"]);
    let e = load("int-1e300.xml", "1e300").unwrap_err().to_string();
    says(&e, "int-1e300.xml", &[":3", "parameter 'max_depth'", "1e300 is out of its range"]);
}

// ---------------------------------------------------------------- images

fn hdr_flat(w: usize, h: usize) -> Vec<u8> {
    let mut b = format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n").into_bytes();
    b.extend(std::iter::repeat([128u8, 64, 32, 129]).take(w * h).flatten());
    b
}

#[test]
fn hdr_errors_give_lines_and_bytes() {
    let ok = hdr_flat(4, 3);
    assert_eq!(image::parse_hdr(&ok).unwrap().width, 4);
    let p = tmp("cut.hdr", &ok[..ok.len() - 3]);
    let e = image::read(&p, false).unwrap_err().to_string();
    says(&e, "cut.hdr", &["scanline 2 of 3", &format!("ends at byte {}", ok.len() - 3), "truncated"]);
    let bad = String::from_utf8_lossy(&ok).replace("-Y 3 +X 4", "+Y 3 +X 4");
    let p = tmp("res.hdr", bad.as_bytes());
    says(&image::read(&p, false).unwrap_err().to_string(), "res.hdr", &["line 4", "expected '-Y H +X W'"]);
    let bad = String::from_utf8_lossy(&ok).replace("32-bit_rle_rgbe", "32-bit_rle_xyze");
    let p = tmp("fmt.hdr", bad.as_bytes());
    says(&image::read(&p, false).unwrap_err().to_string(), "fmt.hdr", &["line 2", "expected 32-bit_rle_rgbe"]);
    // A size no file of this length can hold: refused before the image is allocated.
    let p = tmp("huge.hdr", b"#?RADIANCE\n\n-Y 8192 +X 8192\n\x02\x02\x20\x00");
    says(&image::read(&p, false).unwrap_err().to_string(), "huge.hdr", &["line 3", "8192×8192", "cannot be stored"]);
    // Run-length data with a bad run: the byte of the run.
    let mut rle = b"#?RADIANCE\n\n-Y 1 +X 8\n".to_vec();
    let start = rle.len();
    rle.extend_from_slice(&[2, 2, 0, 8, 0]);
    let p = tmp("run.hdr", &rle);
    says(&image::read(&p, false).unwrap_err().to_string(), "run.hdr", &[&format!("byte {}", start + 4), "run length 0", "expected 1 to 8"]);
}

#[test]
fn real_hdr_and_exr_truncated() {
    let Some(data) = shared() else { return };
    let hdr = std::fs::read(data.join("envmaps/studio_small.hdr")).unwrap();
    let p = tmp("studio_cut.hdr", &hdr[..hdr.len() / 2]);
    says(&image::read(&p, false).unwrap_err().to_string(), "studio_cut.hdr", &[&format!("ends at byte {}", hdr.len() / 2), "scanline"]);
    let exr = std::fs::read(data.join("scenes/matpreview/envmap.exr")).unwrap();
    let p = tmp("envmap_cut.exr", &exr[..exr.len() / 2]);
    says(&image::read(&p, false).unwrap_err().to_string(), "envmap_cut.exr", &["cannot read the EXR image", "found at byte", &format!("of {}", exr.len() / 2)]);
}

fn png_chunk(t: &[u8], d: &[u8]) -> Vec<u8> {
    let mut c = (d.len() as u32).to_be_bytes().to_vec();
    c.extend_from_slice(t);
    c.extend_from_slice(d);
    let mut h = flate2::Crc::new();
    h.update(t);
    h.update(d);
    c.extend_from_slice(&h.sum().to_be_bytes());
    c
}

fn png_rgb(w: u32, h: u32) -> Vec<u8> {
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    let raw: Vec<u8> = (0..h).flat_map(|_| std::iter::once(0u8).chain(std::iter::repeat(200u8).take(3 * w as usize))).collect();
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(&raw).unwrap();
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(png_chunk(b"IHDR", &ihdr));
    png.extend(png_chunk(b"IDAT", &z.finish().unwrap()));
    png.extend(png_chunk(b"IEND", b""));
    png
}

#[test]
fn png_and_exr_errors_give_byte_offsets() {
    let ok = png_rgb(5, 4);
    let p = tmp("ok.png", &ok);
    assert_eq!(image::read(&p, false).unwrap().width, 5);
    let mut bad = ok.clone();
    bad[40] ^= 0xFF; // inside IDAT: its CRC no longer matches
    let p = tmp("crc.png", &bad);
    says(&image::read(&p, false).unwrap_err().to_string(), "crc.png", &["cannot read the PNG image", "found at byte"]);
    let p = tmp("giga.png", &png_rgb(5, 4).iter().enumerate().map(|(i, &b)| if (16..20).contains(&i) { [0u8, 1, 0, 0][i - 16] } else { b }).collect::<Vec<_>>());
    says(&image::read(&p, false).unwrap_err().to_string(), "giga.png", &["cannot read the PNG image"]);
    // EXR written by gonio, then cut: the byte the decoder stopped at.
    let mut img = image::Image::new(6, 5);
    img.data.iter_mut().enumerate().for_each(|(i, c)| *c = gonio::color::Rgb::splat(i as f32 * 0.1));
    let p = tmp("ok.exr", b"");
    image::write(&img, &p).unwrap();
    let exr = std::fs::read(&p).unwrap();
    let p = tmp("cut.exr", &exr[..exr.len() - 10]);
    says(&image::read(&p, false).unwrap_err().to_string(), "cut.exr", &["cannot read the EXR image", "found at byte", &format!("of {}", exr.len() - 10)]);
    // A header that claims far more pixels than the file can hold: refused before allocating.
    let mut big = exr.clone();
    let key = b"dataWindow\0box2i\0";
    let at = big.windows(key.len()).position(|w| w == key).unwrap() + key.len() + 4;
    for (k, v) in [0i32, 0, 99_999, 99_999].into_iter().enumerate() {
        big[at + 4 * k..at + 4 * k + 4].copy_from_slice(&v.to_le_bytes());
    }
    let p = tmp("big.exr", &big);
    says(&image::read(&p, false).unwrap_err().to_string(), "big.exr", &["cannot read the EXR image"]);
}

// ---------------------------------------------------------------- gonio's BTF

#[test]
fn btf_errors_give_byte_offsets() {
    let mut t = BtfTable::zeros(2, 1, 2, 2);
    t.description = "{}".into();
    let ok = t.to_bytes();
    let mut bad = ok.clone();
    bad[20..24].copy_from_slice(&0u32.to_le_bytes());
    says(&BtfTable::from_bytes(&bad).unwrap_err(), "", &["byte 20", "ni = 0", "expected 1 to 256"]);
    let mut bad = ok.clone();
    let at = 36 + 2 + 4 * 5;
    bad[at..at + 4].copy_from_slice(&(-1f32).to_le_bytes());
    says(&BtfTable::from_bytes(&bad).unwrap_err(), "", &[&format!("byte {at}"), "value 5", "expected a finite BRDF value"]);
    let p = tmp("cut.gbtf", &ok[..ok.len() - 1]);
    says(&BtfTable::read(&p).unwrap_err().to_string(), "cut.gbtf", &[&format!("ends at byte {}", ok.len() - 1), &format!("needs {} bytes", ok.len()), "truncated"]);
}
