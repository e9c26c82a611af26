//! Decoding PNG, JPEG and TIFF (8/16-bit; grey, grey+alpha, RGB, RGBA) into planar `f32`.
//!
//! A file whose data ends early or is corrupt is refused ([`Error::Damaged`]) unless the limits
//! accept damaged frames: then the rows that decoded are kept, the rest is zero, and
//! [`LoadedImage::damaged`] says from which row (`damage.rs` finds it for JPEG; PNG and TIFF are
//! read row by row and strip by strip up to the first failure).

use std::io::Cursor;
use std::path::Path;

use ::image::{DynamicImage, ImageFormat, ImageReader, Limits};

use super::damage::{JpegScan, jpeg_scan_end};
use super::{Pixels, Plane, RgbBytes, RgbPlanes};
use crate::error::{Error, Result, one_line};

/// Decoding limits, so a hostile or corrupt header cannot make cairn allocate without bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadLimits {
    /// Largest width or height accepted, in pixels.
    pub max_side_px: u32,
    /// Largest image area accepted, in pixels.
    pub max_pixels: u64,
    /// Largest allocation the decoder may make, in bytes.
    pub max_alloc_bytes: u64,
    /// Keep the rows of a damaged image that decoded (flagged in [`LoadedImage::damaged`])
    /// instead of refusing the file.
    pub accept_damaged: bool,
}

impl Default for LoadLimits {
    fn default() -> Self {
        // 16k x 16k covers every rover and orbital camera product cairn is meant for; 64 MP keeps
        // one frame's planar f32 buffers (~1 GiB) within a rover computer's memory.
        Self { max_side_px: 16_384, max_pixels: 64_000_000, max_alloc_bytes: 1 << 30, accept_damaged: false }
    }
}

impl LoadLimits {
    /// True when a `width` × `height` image is within the side and area limits.
    #[must_use]
    pub fn admits(&self, width: u32, height: u32) -> bool {
        width <= self.max_side_px
            && height <= self.max_side_px
            && u64::from(width) * u64::from(height) <= self.max_pixels
    }
}

/// A decoded image.
#[derive(Clone, Debug)]
pub struct LoadedImage {
    /// The pixels: 8-bit planes for 8-bit files, `f32` planes in [0, 1] for deeper ones. A grey
    /// image has the same plane three times.
    pub rgb: Pixels,
    /// True when the file has no colour (grey, or RGB with R = G = B everywhere).
    pub is_grey: bool,
    /// Set when the file is damaged and damaged frames are accepted: the rows from
    /// `rows_from` on are not from the file (zero, or the decoder's fill).
    pub damaged: Option<Damage>,
}

/// Where a damaged image stops being the file's.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Damage {
    /// The first row that did not decode (the image's height when only its end is missing).
    pub rows_from: usize,
    /// What is wrong with the file.
    pub reason: String,
}

/// Loads an image file into planar `f32` in [0, 1].
pub fn load_rgb(path: &Path, limits: LoadLimits) -> Result<LoadedImage> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read", e))?;
    decode_rgb(path, &bytes, limits)
}

/// Decodes image bytes; `path` only names the source in errors and hints the format.
pub fn decode_rgb(path: &Path, bytes: &[u8], limits: LoadLimits) -> Result<LoadedImage> {
    let decode_err = |reason: String| Error::decode(path, reason);
    if bytes.is_empty() {
        return Err(decode_err("the file is empty".into()));
    }
    // The format from the magic bytes; unknown bytes let the extension choose the decoder, whose
    // message ("invalid PNG signature") says more than "unknown format".
    let guessed =
        ImageReader::new(Cursor::new(bytes)).with_guessed_format().map_err(|e| decode_err(e.to_string()))?.format();
    let format = guessed
        .or_else(|| ImageFormat::from_path(path).ok())
        .ok_or_else(|| decode_err("not a PNG, JPEG or TIFF file".into()))?;
    let reader = || ImageReader::with_format(Cursor::new(bytes), format);

    let (width, height) = reader().into_dimensions().map_err(|e| match guessed {
        // The bytes begin as a PNG, JPEG or TIFF does, but the header or directory does not
        // read: the file is cut short or corrupt.
        Some(f @ (ImageFormat::Png | ImageFormat::Jpeg | ImageFormat::Tiff)) => Error::Damaged {
            path: path.to_path_buf(),
            reason: format!(
                "damaged {} file: {}; its header or directory does not read (nothing to keep)",
                format_name(f),
                one_line(&e.to_string()).trim_end_matches('.')
            ),
        },
        _ => decode_err(e.to_string()),
    })?;
    if !limits.admits(width, height) {
        return Err(Error::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
            max_side: limits.max_side_px,
            max_megapixels: limits.max_pixels / 1_000_000,
        });
    }
    if width == 0 || height == 0 {
        return Err(decode_err(format!("image is {width}x{height}: it has no pixels")));
    }

    let decode = || -> Result<DynamicImage> {
        let mut r = reader();
        let mut lim = Limits::default();
        lim.max_image_width = Some(limits.max_side_px);
        lim.max_image_height = Some(limits.max_side_px);
        lim.max_alloc = Some(limits.max_alloc_bytes);
        r.limits(lim);
        r.decode().map_err(|e| decode_err(e.to_string()))
    };
    let damaged = |d: &Damage| {
        let tail = if d.rows_from == 0 {
            " (no row decoded, nothing to keep)"
        } else if d.rows_from >= height as usize {
            " (every row decoded, but the file fails its own check); --accept-damaged processes it"
        } else if limits.accept_damaged {
            ""
        } else {
            "; --accept-damaged processes the rows above it"
        };
        Error::Damaged {
            path: path.to_path_buf(),
            reason: format!("{}, from row {} of {height}{tail}", d.reason, d.rows_from),
        }
    };
    match format {
        ImageFormat::Jpeg => {
            let mut good = bytes.len();
            let damage = match jpeg_scan_end(bytes) {
                JpegScan::Whole => None,
                JpegScan::Damaged { rows_from, reason, good_bytes } => {
                    good = good_bytes;
                    Some(Damage { rows_from, reason })
                }
                JpegScan::NotBaseline => match progressive_jpeg_check(bytes) {
                    Ok(()) => None,
                    Err(reason) => {
                        return Err(Error::Damaged {
                            path: path.to_path_buf(),
                            reason: format!(
                                "{reason} (a progressive JPEG: the damage cannot be placed in rows, so the file is refused even with --accept-damaged)"
                            ),
                        });
                    }
                },
            };
            match damage {
                None => Ok(to_planes(&decode()?)),
                Some(d) if !limits.accept_damaged || d.rows_from == 0 => Err(damaged(&d)),
                Some(d) => {
                    // Decode the good part alone: what follows the damage may not even parse.
                    let mut cut = bytes[..good.min(bytes.len())].to_vec();
                    cut.extend_from_slice(&[0xFF, 0xD9]);
                    let img = ::image::load_from_memory_with_format(&cut, ImageFormat::Jpeg)
                        .map_err(|e| damaged(&Damage { reason: format!("{} ({e})", d.reason), ..d.clone() }))?;
                    Ok(accepted(&img, d))
                }
            }
        }
        f @ (ImageFormat::Png | ImageFormat::Tiff) => match decode() {
            Ok(img) => Ok(to_planes(&img)),
            Err(Error::Decode { reason, .. }) => {
                let partial = if f == ImageFormat::Png { png_rows(bytes) } else { tiff_strips(bytes) };
                // (`reason` is already on one line: `Error::decode` made it.)
                let reason = format!("damaged {} data: {}", format_name(f), reason.trim_end_matches('.'));
                let d = Damage { rows_from: partial.as_ref().map_or(0, |p| p.1), reason };
                match partial {
                    Some((img, rows)) if limits.accept_damaged && rows > 0 => Ok(accepted(&img, d)),
                    _ => Err(damaged(&d)),
                }
            }
            Err(e) => Err(e),
        },
        _ => Ok(to_planes(&decode()?)),
    }
}

/// The short name of a format in messages.
fn format_name(f: ImageFormat) -> &'static str {
    match f {
        ImageFormat::Png => "PNG",
        ImageFormat::Jpeg => "JPEG",
        ImageFormat::Tiff => "TIFF",
        _ => "image",
    }
}

/// What a damaged file gave, accepted: its rows from `d.rows_from` on zeroed, the damage noted.
fn accepted(img: &DynamicImage, d: Damage) -> LoadedImage {
    let mut loaded = to_planes(img);
    zero_rows_from(&mut loaded.rgb, d.rows_from);
    loaded.damaged = Some(d);
    loaded
}

/// The decoder in strict mode, for JPEGs the scan walk does not cover.
fn progressive_jpeg_check(bytes: &[u8]) -> std::result::Result<(), String> {
    use zune_core::{bytestream::ZCursor, options::DecoderOptions};
    let opts = DecoderOptions::default().set_strict_mode(true);
    let mut d = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), opts);
    d.decode().map(|_| ()).map_err(|e| format!("damaged JPEG data: {e}"))
}

/// Zeroes the rows from `row` on (what a damaged file did not give).
fn zero_rows_from(px: &mut Pixels, row: usize) {
    match px {
        Pixels::Bytes(b) => {
            let (w, h) = (b.width(), b.height());
            for plane in &mut b.planes {
                if let Some(tail) = plane.get_mut(row.min(h) * w..) {
                    tail.fill(0);
                }
            }
        }
        Pixels::Float(f) => {
            let w = f.r.width();
            for plane in f.planes_mut() {
                let n = plane.data().len();
                plane.data_mut()[(row * w).min(n)..].fill(0.0);
            }
        }
    }
}

/// A PNG read row by row up to the first failure: the image (rows after the failure zero) and
/// the rows read. `None` when not even the header reads, or the file is interlaced (its rows
/// arrive in passes over the whole image).
fn png_rows(bytes: &[u8]) -> Option<(DynamicImage, usize)> {
    let mut dec = png::Decoder::new(Cursor::new(bytes));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().ok()?;
    if reader.info().interlaced {
        return None;
    }
    let (w, h) = (reader.info().width, reader.info().height);
    let (ct, depth) = reader.output_color_type();
    let line = reader.output_line_size(w)?;
    let mut buf = vec![0u8; line.checked_mul(h as usize)?];
    let mut rows = 0usize;
    while let Ok(Some(row)) = reader.next_row() {
        let data = row.data();
        let Some(dst) = buf.get_mut(rows * line..(rows + 1) * line) else { break };
        dst.copy_from_slice(data.get(..line)?);
        rows += 1;
    }
    let img = raw_to_image(w, h, buf, channels_of(ct)?, depth == png::BitDepth::Sixteen, true)?;
    Some((img, rows))
}

fn channels_of(ct: png::ColorType) -> Option<usize> {
    Some(match ct {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return None,
    })
}

/// Raw interleaved 8- or 16-bit samples (16-bit big- or little-endian) as an image.
fn raw_to_image(
    w: u32,
    h: u32,
    buf: Vec<u8>,
    channels: usize,
    sixteen: bool,
    big_endian: bool,
) -> Option<DynamicImage> {
    use ::image::{ImageBuffer, Luma, LumaA, Rgb, Rgba};
    if !sixteen {
        return Some(match channels {
            1 => DynamicImage::ImageLuma8(ImageBuffer::<Luma<u8>, _>::from_raw(w, h, buf)?),
            2 => DynamicImage::ImageLumaA8(ImageBuffer::<LumaA<u8>, _>::from_raw(w, h, buf)?),
            3 => DynamicImage::ImageRgb8(ImageBuffer::<Rgb<u8>, _>::from_raw(w, h, buf)?),
            4 => DynamicImage::ImageRgba8(ImageBuffer::<Rgba<u8>, _>::from_raw(w, h, buf)?),
            _ => return None,
        });
    }
    let v: Vec<u16> = buf
        .chunks_exact(2)
        .map(|b| if big_endian { u16::from_be_bytes([b[0], b[1]]) } else { u16::from_le_bytes([b[0], b[1]]) })
        .collect();
    Some(match channels {
        1 => DynamicImage::ImageLuma16(ImageBuffer::<Luma<u16>, _>::from_raw(w, h, v)?),
        2 => DynamicImage::ImageLumaA16(ImageBuffer::<LumaA<u16>, _>::from_raw(w, h, v)?),
        3 => DynamicImage::ImageRgb16(ImageBuffer::<Rgb<u16>, _>::from_raw(w, h, v)?),
        4 => DynamicImage::ImageRgba16(ImageBuffer::<Rgba<u16>, _>::from_raw(w, h, v)?),
        _ => return None,
    })
}

/// A stripped 8- or 16-bit TIFF read strip by strip up to the first failure: the image and the
/// rows read. `None` for tiled or other sample types.
fn tiff_strips(bytes: &[u8]) -> Option<(DynamicImage, usize)> {
    use tiff::ColorType as C;
    use tiff::decoder::{Decoder, DecodingResult};
    let mut dec = Decoder::new(Cursor::new(bytes)).ok()?;
    let (w, h) = dec.dimensions().ok()?;
    let (channels, sixteen) = match dec.colortype().ok()? {
        C::Gray(8) => (1, false),
        C::Gray(16) => (1, true),
        C::GrayA(8) => (2, false),
        C::GrayA(16) => (2, true),
        C::RGB(8) => (3, false),
        C::RGB(16) => (3, true),
        C::RGBA(8) => (4, false),
        C::RGBA(16) => (4, true),
        _ => return None,
    };
    let strips = dec.strip_count().ok()?;
    let rows_per_strip = dec.chunk_dimensions().1 as usize;
    let line = w as usize * channels * if sixteen { 2 } else { 1 };
    let mut buf = vec![0u8; line.checked_mul(h as usize)?];
    let mut rows = 0usize;
    for s in 0..strips {
        let Ok(chunk) = dec.read_chunk(s) else { break };
        let data: Vec<u8> = match chunk {
            DecodingResult::U8(v) => v,
            DecodingResult::U16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            _ => return None,
        };
        let start = s as usize * rows_per_strip * line;
        let n = data.len().min(buf.len().saturating_sub(start));
        buf[start..start + n].copy_from_slice(&data[..n]);
        rows = (s as usize * rows_per_strip + n / line).min(h as usize);
    }
    let img = raw_to_image(w, h, buf, channels, sixteen, false)?;
    Some((img, rows))
}

fn to_planes(img: &DynamicImage) -> LoadedImage {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let eight_bit = matches!(
        img,
        DynamicImage::ImageLuma8(_)
            | DynamicImage::ImageLumaA8(_)
            | DynamicImage::ImageRgb8(_)
            | DynamicImage::ImageRgba8(_)
    );
    if eight_bit {
        let bytes = if img.color().has_color() {
            let raw = img.to_rgb8().into_raw();
            let mut planes: [Vec<u8>; 3] = std::array::from_fn(|_| Vec::with_capacity(w * h));
            for px in raw.chunks_exact(3) {
                planes[0].push(px[0]);
                planes[1].push(px[1]);
                planes[2].push(px[2]);
            }
            planes
        } else {
            let grey = img.to_luma8().into_raw();
            [grey.clone(), grey.clone(), grey]
        };
        let is_grey = bytes[0] == bytes[1] && bytes[1] == bytes[2];
        let rgb = RgbBytes::from_planes(w, h, bytes).unwrap_or_default();
        return LoadedImage { rgb: Pixels::Bytes(rgb), is_grey, damaged: None };
    }
    if !img.color().has_color() {
        let luma = img.to_luma32f();
        let grey = Plane::from_vec(w, h, luma.into_raw()).unwrap_or_else(|| Plane::new(w, h));
        return LoadedImage { rgb: Pixels::Float(RgbPlanes::from_grey(grey)), is_grey: true, damaged: None };
    }
    let rgb = img.to_rgb32f();
    let mut planes = RgbPlanes::new(w, h);
    let raw = rgb.as_raw();
    let [r, g, b] = planes.planes_mut();
    for (i, px) in raw.chunks_exact(3).enumerate() {
        r.data_mut()[i] = px[0];
        g.data_mut()[i] = px[1];
        b.data_mut()[i] = px[2];
    }
    let is_grey = planes.r == planes.g && planes.g == planes.b;
    LoadedImage { rgb: Pixels::Float(planes), is_grey, damaged: None }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png_bytes(img: &DynamicImage) -> Vec<u8> {
        let mut out = Cursor::new(Vec::new());
        img.write_to(&mut out, ImageFormat::Png).unwrap_or_default();
        out.into_inner()
    }

    #[test]
    fn sixteen_bit_grey_is_scaled_to_unit_range_and_flagged_grey() {
        let img = DynamicImage::ImageLuma16(::image::ImageBuffer::from_fn(3, 2, |x, _| {
            ::image::Luma([if x == 0 { 0 } else { 65535 }])
        }));
        let loaded = decode_rgb(Path::new("g16.png"), &png_bytes(&img), LoadLimits::default());
        let loaded = loaded.map_err(|e| e.to_string());
        assert!(loaded.is_ok(), "{loaded:?}");
        let Ok(loaded) = loaded else { return };
        assert!(loaded.is_grey);
        let planes = loaded.rgb.to_planes();
        assert!(matches!(loaded.rgb, Pixels::Float(_)));
        assert_eq!(planes.r.get(0, 0), Some(0.0));
        assert_eq!(planes.b.get(2, 1), Some(1.0));
    }

    #[test]
    fn rgba_keeps_colour_and_drops_alpha() {
        let img = DynamicImage::ImageRgba8(::image::ImageBuffer::from_fn(2, 2, |_, _| ::image::Rgba([255, 0, 0, 10])));
        let Ok(loaded) = decode_rgb(Path::new("a.png"), &png_bytes(&img), LoadLimits::default()) else {
            panic!("RGBA must load");
        };
        assert!(!loaded.is_grey);
        assert!(matches!(loaded.rgb, Pixels::Bytes(_)));
        let planes = loaded.rgb.to_planes();
        assert_eq!(planes.r.get(1, 1), Some(1.0));
        assert_eq!(planes.g.get(1, 1), Some(0.0));
    }

    #[test]
    fn text_named_png_is_a_decode_error_naming_the_file() {
        let err = decode_rgb(Path::new("notes.png"), b"hello, not an image", LoadLimits::default());
        let msg = err.map(|_| ()).map_err(|e| e.to_string()).err().unwrap_or_default();
        assert!(msg.starts_with("notes.png: not a readable image"), "{msg}");
    }

    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }

    #[test]
    fn header_claiming_huge_size_is_refused_before_decoding() {
        let small = png_bytes(&DynamicImage::new_luma8(1, 1));
        // Patch the IHDR width and height (bytes 16..24) to 100000 x 100000.
        let mut bomb = small.clone();
        bomb[16..20].copy_from_slice(&100_000u32.to_be_bytes());
        bomb[20..24].copy_from_slice(&100_000u32.to_be_bytes());
        // Fix the chunk's CRC (over type and data, bytes 12..29) so only the size is wrong.
        let crc = crc32(&bomb[12..29]);
        bomb[29..33].copy_from_slice(&crc.to_be_bytes());
        let err = decode_rgb(Path::new("bomb.png"), &bomb, LoadLimits::default());
        assert!(matches!(err, Err(Error::TooLarge { width: 100_000, height: 100_000, .. })), "{err:?}");
    }

    #[test]
    fn empty_file_says_it_is_empty() {
        let err = decode_rgb(Path::new("e.jpg"), b"", LoadLimits::default()).map(|_| ()).map_err(|e| e.to_string());
        assert_eq!(err, Err("e.jpg: not a readable image: the file is empty".to_string()));
    }
}
