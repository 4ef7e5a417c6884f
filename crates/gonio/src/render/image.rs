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
    /// A black image, or an error naming the size when its memory cannot be had
    /// (where `new` would abort the process).
    pub fn try_new(width: usize, height: usize) -> std::result::Result<Image, String> {
        let n = width.checked_mul(height).ok_or_else(|| format!("{width} × {height} pixels overflow"))?;
        let mut data = Vec::new();
        data.try_reserve_exact(n).map_err(|_| format!("cannot allocate {width} × {height} pixels ({} bytes)", n as u128 * 12))?;
        data.resize(n, Rgb::ZERO);
        Ok(Image { width, height, data })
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

/// Largest image gonio reads, checked against the header before any pixel is
/// decoded: 2^27 pixels (16384 × 8192, the largest published panoramas), 1.6 GB
/// as linear RGB floats; an environment map needs about four times that.
pub const MAX_PIXELS: u64 = 1 << 27;

/// Pixel values at or above this are not radiance but corruption (their sums and
/// products overflow float32 in the renderer).
pub const MAX_PIXEL_VALUE: f32 = 1e30;

/// Read an image by extension: .exr, .hdr/.rgbe, .png. `raw` keeps PNG values as stored (no sRGB decoding).
/// Pixels must be finite, ≥ 0 and below [`MAX_PIXEL_VALUE`]; otherwise the
/// error names the file, the first such pixel and how many there are.
pub fn read(path: &Path, raw: bool) -> Result<Image> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if !path.exists() {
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
    check_pixels(&img).map_err(|e| Error::file(path, e))?;
    Ok(img)
}

/// Every pixel finite, ≥ 0 and below [`MAX_PIXEL_VALUE`]: a negative texel
/// makes negative radiance, a huge one infinite renders.
fn check_pixels(img: &Image) -> std::result::Result<(), String> {
    let ok = |c: &Rgb| c.to_array().iter().all(|v| (0.0..MAX_PIXEL_VALUE).contains(v));
    let Some(i) = img.data.iter().position(|c| !ok(c)) else { return Ok(()) };
    let count = img.data.iter().filter(|c| !ok(c)).count();
    Err(format!(
        "pixel (x {}, y {}) is {:?}, and {count} of {} pixels are negative, non-finite or ≥ {MAX_PIXEL_VALUE:e}; expected radiance values in [0, {MAX_PIXEL_VALUE:e}) (clamp the image first)",
        i % img.width,
        i / img.width,
        img.data[i].to_array(),
        img.data.len()
    ))
}

/// A reader that knows how far the decoder got, so that a decoder's error can
/// say at which byte of the file it was found.
struct Counting<R> {
    inner: R,
    pos: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl<R> Counting<R> {
    fn new(inner: R) -> (Counting<R>, std::sync::Arc<std::sync::atomic::AtomicU64>) {
        let pos = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        (Counting { inner, pos: pos.clone() }, pos)
    }
    fn advance(&self, n: usize) {
        self.pos.fetch_add(n as u64, std::sync::atomic::Ordering::Relaxed);
    }
}

impl<R: std::io::Read> std::io::Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.advance(n);
        Ok(n)
    }
}

impl<R: std::io::BufRead> std::io::BufRead for Counting<R> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        self.inner.fill_buf()
    }
    fn consume(&mut self, n: usize) {
        self.advance(n);
        self.inner.consume(n)
    }
}

impl<R: std::io::Seek> std::io::Seek for Counting<R> {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        let p = self.inner.seek(to)?;
        self.pos.store(p, std::sync::atomic::Ordering::Relaxed);
        Ok(p)
    }
}

fn position(pos: &std::sync::atomic::AtomicU64, file_len: u64) -> String {
    format!("found at byte {} of {file_len}", pos.load(std::sync::atomic::Ordering::Relaxed).min(file_len))
}

/// Decoded bytes a header may claim for a file of `file_len` bytes: compression
/// ratios beyond 1024 : 1 are not images but decompression bombs.
fn plausible_bytes(file_len: u64) -> u64 {
    1024 * file_len.max(1) + (1 << 20)
}

fn read_exr(path: &Path) -> Result<Image> {
    let bad = |e: String| Error::file(path, format!("cannot read the EXR image: {e}"));
    let (file, file_len) = crate::files::open(path).map_err(bad)?;
    // The header's size claims are checked against a limit and the file before any pixel is allocated.
    let (r, pos) = Counting::new(std::io::BufReader::new(file));
    let meta = exr::meta::MetaData::read_from_buffered(r, false).map_err(|e| bad(format!("{e} (in the header, {})", position(&pos, file_len))))?;
    for (k, h) in meta.headers.iter().enumerate() {
        let (w, hh) = (h.layer_size.width() as u64, h.layer_size.height() as u64);
        let pixels = w.saturating_mul(hh);
        if pixels > MAX_PIXELS {
            return Err(bad(format!("layer {k}: the header claims {w} × {hh} pixels, more than the limit of {MAX_PIXELS}")));
        }
        let bytes = pixels.saturating_mul(h.channels.bytes_per_pixel as u64);
        if bytes > plausible_bytes(file_len) {
            return Err(bad(format!("layer {k}: the header claims {w} × {hh} pixels ({bytes} bytes), implausible for a file of {file_len} bytes")));
        }
    }
    let (r, pos) = Counting::new(std::io::BufReader::new(crate::files::open(path).map_err(bad)?.0));
    use exr::prelude::{ReadChannels, ReadLayers};
    let img = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |res: exr::math::Vec2<usize>, _: &exr::prelude::RgbaChannels| Image::new(res.width(), res.height()),
            |img: &mut Image, p: exr::math::Vec2<usize>, (r, g, b, _a): (f32, f32, f32, f32)| {
                let w = img.width;
                img.data[p.y() * w + p.x()] = Rgb::new(r, g, b);
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(r)
        .map_err(|e| bad(format!("{e} ({})", position(&pos, file_len))))?;
    Ok(img.layer_data.channel_data.pixels)
}

fn read_png(path: &Path, raw: bool) -> Result<Image> {
    let bad = |e: String| Error::file(path, format!("cannot read the PNG image: {e}"));
    let (file, file_len) = crate::files::open(path).map_err(bad)?;
    let (r, pos) = Counting::new(std::io::BufReader::new(file));
    let mut dec = png::Decoder::new(r);
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(|e| bad(format!("{e} (in the header, {})", position(&pos, file_len))))?;
    // The header's size claim is checked against a limit and the file before allocating.
    let (hw, hh) = (reader.info().width as u64, reader.info().height as u64);
    if hw * hh > MAX_PIXELS {
        return Err(bad(format!("the header (IHDR, byte 16) claims {hw} × {hh} pixels, more than the limit of {MAX_PIXELS}")));
    }
    let size = reader.output_buffer_size().ok_or_else(|| bad(format!("the header (IHDR, byte 16) claims {hw} × {hh} pixels, too large to decode")))?;
    if size as u64 > plausible_bytes(file_len) {
        return Err(bad(format!("the header (IHDR, byte 16) claims {hw} × {hh} pixels ({size} bytes), implausible for a file of {file_len} bytes")));
    }
    let mut buf = Vec::new();
    buf.try_reserve_exact(size).map_err(|_| bad(format!("cannot allocate {size} bytes to decode {hw} × {hh} pixels")))?;
    buf.resize(size, 0);
    let info = reader.next_frame(&mut buf).map_err(|e| bad(format!("{e} ({})", position(&pos, file_len))))?;
    let (w, h) = (info.width as usize, info.height as usize);
    let ch = info.color_type.samples();
    let wide = info.bit_depth == png::BitDepth::Sixteen;
    let max = if wide { 65535.0 } else { 255.0 };
    let sample = |i: usize| -> f32 {
        let v = if wide { u16::from_be_bytes([buf[2 * i], buf[2 * i + 1]]) as f32 } else { buf[i] as f32 };
        let v = v / max;
        if raw { v } else { srgb_to_linear(v) }
    };
    let mut img = Image::try_new(w, h).map_err(bad)?;
    for k in 0..w * h {
        let base = k * ch;
        img.data[k] = if ch >= 3 { Rgb::new(sample(base), sample(base + 1), sample(base + 2)) } else { Rgb::splat(sample(base)) };
    }
    Ok(img)
}

/// Radiance RGBE (.hdr), Ward's "Real Pixels" (Graphics Gems II, 1991).
fn read_hdr(path: &Path) -> Result<Image> {
    let data = crate::files::read(path, crate::files::MAX_FILE_BYTES).map_err(|e| Error::file(path, format!("cannot read the HDR image: {e}")))?;
    parse_hdr(&data).map_err(|m| Error::file(path, format!("malformed Radiance HDR image: {m}")))
}

pub fn parse_hdr(data: &[u8]) -> std::result::Result<Image, String> {
    let (mut pos, mut ln) = (0, 0);
    let line = |pos: &mut usize, ln: &mut usize| -> Option<(usize, String)> {
        let end = data[*pos..].iter().position(|&b| b == b'\n')?;
        let s = String::from_utf8_lossy(&data[*pos..*pos + end]).into_owned();
        *pos += end + 1;
        *ln += 1;
        Some((*ln, s))
    };
    let (_, first) = line(&mut pos, &mut ln).ok_or("line 1: no header line (expected '#?RADIANCE' or '#?RGBE')")?;
    if !first.starts_with("#?") {
        return Err("line 1: does not start with '#?' (expected '#?RADIANCE' or '#?RGBE')".into());
    }
    loop {
        let (n, l) = line(&mut pos, &mut ln).ok_or_else(|| format!("the header does not end: no empty line after line {ln} (expected one before the resolution line)"))?;
        if l.trim().is_empty() {
            break;
        }
        if let Some(f) = l.strip_prefix("FORMAT=") {
            if f.trim() != "32-bit_rle_rgbe" {
                return Err(format!("line {n}: unsupported format '{}' (expected 32-bit_rle_rgbe)", f.trim()));
            }
        }
    }
    let (n, res) = line(&mut pos, &mut ln).ok_or_else(|| format!("line {}: no resolution line (expected '-Y H +X W')", ln + 1))?;
    let t: Vec<&str> = res.split_whitespace().collect();
    let (h, w) = match t.as_slice() {
        ["-Y", h, "+X", w] => (
            h.parse::<usize>().map_err(|_| format!("line {n}: height '{h}' is not a whole number"))?,
            w.parse::<usize>().map_err(|_| format!("line {n}: width '{w}' is not a whole number"))?,
        ),
        _ => return Err(format!("line {n}: unsupported resolution line '{}' (expected '-Y H +X W')", res.chars().take(60).collect::<String>())),
    };
    if w == 0 || h == 0 || w.saturating_mul(h) as u64 > MAX_PIXELS {
        return Err(format!("line {n}: size {w}×{h}; expected 1 to {MAX_PIXELS} pixels (the limit)"));
    }
    // Every pixel takes at least 2 bytes (a run of 127 costs 2 bytes per channel); more is impossible in the bytes left.
    let left = data.len() - pos;
    if (w * h) as u128 > 64 * left as u128 + 64 {
        return Err(format!("line {n}: size {w}×{h} cannot be stored in the {left} bytes after the header (truncated or corrupted)"));
    }
    let mut img = Image::try_new(w, h)?;
    let mut scan = vec![[0u8; 4]; w];
    for y in 0..h {
        let short = |at: usize| format!("scanline {y} of {h}: the pixel data ends at byte {} (expected more at byte {at}; truncated?)", data.len());
        let rle = (8..32768).contains(&w) && data.len() >= pos + 4 && data[pos] == 2 && data[pos + 1] == 2 && data[pos + 2] & 0x80 == 0;
        if rle {
            let sw = (data[pos + 2] as usize) << 8 | data[pos + 3] as usize;
            if sw != w {
                return Err(format!("byte {pos}: scanline {y} says width {sw}; expected {w}"));
            }
            pos += 4;
            for c in 0..4 {
                let mut x = 0;
                while x < w {
                    let n = *data.get(pos).ok_or_else(|| short(pos))? as usize;
                    let run_at = pos;
                    pos += 1;
                    if n > 128 {
                        let n = n - 128;
                        let v = *data.get(pos).ok_or_else(|| short(pos))?;
                        pos += 1;
                        if x + n > w {
                            return Err(format!("byte {run_at}: scanline {y}: a run of {n} from x = {x} passes its end (width {w})"));
                        }
                        for px in &mut scan[x..x + n] {
                            px[c] = v;
                        }
                        x += n;
                    } else {
                        if n == 0 || x + n > w {
                            return Err(format!("byte {run_at}: scanline {y}: run length {n} at x = {x}; expected 1 to {}", (w - x).min(128)));
                        }
                        let src = data.get(pos..pos + n).ok_or_else(|| short(pos + n))?;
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
                let s = data.get(pos..pos + 4).ok_or_else(|| short(pos + 4))?;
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

/// Write linear RGB as EXR (.exr) or sRGB PNG (.png), via a temporary file.
pub fn write(img: &Image, path: &Path) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext != "exr" && ext != "png" {
        return Err(Error::file(path, "output must be .exr (linear) or .png (sRGB)"));
    }
    let kind = if ext == "exr" { "EXR" } else { "PNG" };
    crate::files::write_atomic(path, |tmp| {
        if ext == "exr" {
            exr::prelude::write_rgb_file(tmp, img.width, img.height, |x, y| {
                let c = img.get(x, y);
                (c.x, c.y, c.z)
            })
            .map_err(|e| e.to_string())
        } else {
            write_png(img, tmp)
        }
    })
    .map_err(|e| Error::file(path, format!("cannot write the {kind} image: {e}")))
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
