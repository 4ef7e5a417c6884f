//! Images: linear RGB float pixels; readers for OpenEXR (the `exr` crate),
//! Radiance RGBE `.hdr` (gonio's own reader, Ward 1991: new-style run-length
//! scanlines and flat ones) and PNG (sRGB decoded to linear); writers for
//! EXR (linear) and PNG (sRGB, 8 bit). Writers go to a temporary file that is
//! renamed into place, so no half-written file is left behind.

use crate::color::Rgb;
use crate::error::{Error, Result};
use std::path::Path;

#[derive(Clone, Debug)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    /// Row-major from the top row.
    pub data: Vec<Rgb>,
}

impl Image {
    pub fn new(width: usize, height: usize) -> Image {
        Image { width, height, data: vec![Rgb::ZERO; width * height] }
    }
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Rgb {
        self.data[y * self.width + x]
    }
}

pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

pub fn linear_to_srgb(c: f32) -> f32 {
    if c <= 0.0031308 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 }
}

/// Read an image by extension: .exr, .hdr/.rgbe, .png. `raw` keeps PNG values as stored (no sRGB decoding).
pub fn read(path: &Path, raw: bool) -> Result<Image> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if !path.is_file() {
        return Err(Error::file(path, "image file not found"));
    }
    let img = match ext.as_str() {
        "exr" => read_exr(path)?,
        "hdr" | "rgbe" | "pic" => read_hdr(path)?,
        "png" => read_png(path, raw)?,
        _ => return Err(Error::file(path, "unsupported image format (use .exr, .hdr or .png)")),
    };
    if img.width == 0 || img.height == 0 {
        return Err(Error::file(path, "the image is empty"));
    }
    if img.data.iter().any(|c| !c.is_finite()) {
        return Err(Error::file(path, "the image has non-finite pixels"));
    }
    Ok(img)
}

fn read_exr(path: &Path) -> Result<Image> {
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| Image::new(res.width(), res.height()),
        |img: &mut Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let w = img.width;
            img.data[pos.y() * w + pos.x()] = Rgb::new(r, g, b);
        },
    )
    .map_err(|e| Error::file(path, format!("cannot read the EXR image: {e}")))?;
    Ok(img.layer_data.channel_data.pixels)
}

/// Largest image gonio reads (2^28 pixels: 16384 × 16384).
pub const MAX_PIXELS: u64 = 1 << 28;

fn read_png(path: &Path, raw: bool) -> Result<Image> {
    let bad = |e: String| Error::file(path, format!("cannot read the PNG image: {e}"));
    let file = std::fs::File::open(path).map_err(|e| bad(e.to_string()))?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(|e| bad(e.to_string()))?;
    // The header's size claim is checked against a limit and the file before allocating.
    let (hw, hh) = (reader.info().width as u64, reader.info().height as u64);
    let file_len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    if hw * hh > MAX_PIXELS {
        return Err(bad(format!("the header claims {hw} × {hh} pixels, more than the limit of {MAX_PIXELS}")));
    }
    let size = reader.output_buffer_size().ok_or_else(|| bad("image too large".into()))?;
    if size as u64 > 1024 * file_len.max(1) + (1 << 20) {
        return Err(bad(format!("the header claims {hw} × {hh} pixels ({size} bytes), implausible for a file of {file_len} bytes")));
    }
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf).map_err(|e| bad(e.to_string()))?;
    let (w, h) = (info.width as usize, info.height as usize);
    let ch = info.color_type.samples();
    let wide = info.bit_depth == png::BitDepth::Sixteen;
    let max = if wide { 65535.0 } else { 255.0 };
    let sample = |i: usize| -> f32 {
        let v = if wide { u16::from_be_bytes([buf[2 * i], buf[2 * i + 1]]) as f32 } else { buf[i] as f32 };
        let v = v / max;
        if raw { v } else { srgb_to_linear(v) }
    };
    let mut img = Image::new(w, h);
    for k in 0..w * h {
        let base = k * ch;
        img.data[k] = if ch >= 3 { Rgb::new(sample(base), sample(base + 1), sample(base + 2)) } else { Rgb::splat(sample(base)) };
    }
    Ok(img)
}

/// Radiance RGBE (.hdr), Ward's "Real Pixels" (Graphics Gems II, 1991).
fn read_hdr(path: &Path) -> Result<Image> {
    let data = std::fs::read(path).map_err(|e| Error::file(path, format!("cannot read the HDR image: {e}")))?;
    parse_hdr(&data).map_err(|m| Error::file(path, format!("malformed Radiance HDR image: {m}")))
}

pub fn parse_hdr(data: &[u8]) -> std::result::Result<Image, String> {
    let mut pos = 0;
    let mut line = || -> Option<String> {
        let end = data[pos..].iter().position(|&b| b == b'\n')?;
        let s = String::from_utf8_lossy(&data[pos..pos + end]).into_owned();
        pos += end + 1;
        Some(s)
    };
    let first = line().ok_or("no header")?;
    if !first.starts_with("#?") {
        return Err("does not start with '#?' (RADIANCE or RGBE)".into());
    }
    loop {
        let l = line().ok_or("the header does not end")?;
        if l.trim().is_empty() {
            break;
        }
        if let Some(f) = l.strip_prefix("FORMAT=") {
            if f.trim() != "32-bit_rle_rgbe" {
                return Err(format!("unsupported format '{}' (only 32-bit_rle_rgbe)", f.trim()));
            }
        }
    }
    let res = line().ok_or("no resolution line")?;
    let t: Vec<&str> = res.split_whitespace().collect();
    let (h, w) = match t.as_slice() {
        ["-Y", h, "+X", w] => (h.parse::<usize>().map_err(|_| "bad height")?, w.parse::<usize>().map_err(|_| "bad width")?),
        _ => return Err(format!("unsupported resolution line '{res}' (only '-Y H +X W')")),
    };
    if w == 0 || h == 0 || w.saturating_mul(h) > 1 << 28 {
        return Err(format!("bad size {w}×{h}"));
    }
    let mut img = Image::new(w, h);
    let mut scan = vec![[0u8; 4]; w];
    let short = || "the pixel data ends early".to_string();
    for y in 0..h {
        let rle = w >= 8 && w < 32768 && data.len() >= pos + 4 && data[pos] == 2 && data[pos + 1] == 2 && data[pos + 2] & 0x80 == 0;
        if rle {
            if ((data[pos + 2] as usize) << 8 | data[pos + 3] as usize) != w {
                return Err("scanline width mismatch".into());
            }
            pos += 4;
            for c in 0..4 {
                let mut x = 0;
                while x < w {
                    let n = *data.get(pos).ok_or_else(short)? as usize;
                    pos += 1;
                    if n > 128 {
                        let n = n - 128;
                        let v = *data.get(pos).ok_or_else(short)?;
                        pos += 1;
                        if x + n > w {
                            return Err("run past the end of a scanline".into());
                        }
                        for px in &mut scan[x..x + n] {
                            px[c] = v;
                        }
                        x += n;
                    } else {
                        if n == 0 || x + n > w {
                            return Err("bad run length".into());
                        }
                        let src = data.get(pos..pos + n).ok_or_else(short)?;
                        for (k, &v) in src.iter().enumerate() {
                            scan[x + k][c] = v;
                        }
                        pos += n;
                        x += n;
                    }
                }
            }
        } else {
            // Flat (uncompressed) scanline.
            for px in scan.iter_mut() {
                let s = data.get(pos..pos + 4).ok_or_else(short)?;
                px.copy_from_slice(s);
                pos += 4;
            }
        }
        for (x, px) in scan.iter().enumerate() {
            img.data[y * w + x] = if px[3] == 0 {
                Rgb::ZERO
            } else {
                let f = 2f32.powi(px[3] as i32 - 136);
                Rgb::new(px[0] as f32 * f, px[1] as f32 * f, px[2] as f32 * f)
            };
        }
    }
    Ok(img)
}

fn temp_path(path: &Path) -> std::path::PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Write linear RGB as EXR (.exr) or sRGB PNG (.png), via a temporary file.
pub fn write(img: &Image, path: &Path) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext != "exr" && ext != "png" {
        return Err(Error::file(path, "output must be .exr (linear) or .png (sRGB)"));
    }
    let tmp = temp_path(path);
    let res = if ext == "exr" {
        exr::prelude::write_rgb_file(&tmp, img.width, img.height, |x, y| {
            let c = img.get(x, y);
            (c.x, c.y, c.z)
        })
        .map_err(|e| Error::file(path, format!("cannot write the EXR image: {e}")))
    } else {
        write_png(img, &tmp).map_err(|e| Error::file(path, format!("cannot write the PNG image: {e}")))
    };
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::file(path, format!("cannot move the image into place: {e}"))
    })
}

fn write_png(img: &Image, path: &Path) -> std::result::Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), img.width as u32, img.height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    let mut w = enc.write_header().map_err(|e| e.to_string())?;
    let bytes: Vec<u8> = img
        .data
        .iter()
        .flat_map(|c| [c.x, c.y, c.z])
        .map(|v| (linear_to_srgb(if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 }) * 255.0 + 0.5) as u8)
        .collect();
    w.write_image_data(&bytes).map_err(|e| e.to_string())?;
    w.finish().map_err(|e| e.to_string())
}
