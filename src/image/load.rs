//! Decoding PNG, JPEG and TIFF (8/16-bit; grey, grey+alpha, RGB, RGBA) into planar `f32`.

use std::io::Cursor;
use std::path::Path;

use ::image::{DynamicImage, ImageFormat, ImageReader, Limits};

use super::{Pixels, Plane, RgbBytes, RgbPlanes};
use crate::error::{Error, Result};

/// Decoding limits, so a hostile or corrupt header cannot make cairn allocate without bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadLimits {
    /// Largest width or height accepted, in pixels.
    pub max_side_px: u32,
    /// Largest image area accepted, in pixels.
    pub max_pixels: u64,
    /// Largest allocation the decoder may make, in bytes.
    pub max_alloc_bytes: u64,
}

impl Default for LoadLimits {
    fn default() -> Self {
        // 16k x 16k covers every rover and orbital camera product cairn is meant for; 64 MP keeps
        // one frame's planar f32 buffers (~1 GiB) within a rover computer's memory.
        Self { max_side_px: 16_384, max_pixels: 64_000_000, max_alloc_bytes: 1 << 30 }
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
    let reader = || -> Result<ImageReader<Cursor<&[u8]>>> {
        let mut r =
            ImageReader::new(Cursor::new(bytes)).with_guessed_format().map_err(|e| decode_err(e.to_string()))?;
        if r.format().is_none() {
            // Unknown magic bytes: let the extension choose the decoder, whose message
            // ("invalid PNG signature") says more than "unknown format".
            match ImageFormat::from_path(path) {
                Ok(f) => r.set_format(f),
                Err(_) => return Err(decode_err("not a PNG, JPEG or TIFF file".into())),
            }
        }
        Ok(r)
    };

    let (width, height) = reader()?.into_dimensions().map_err(|e| decode_err(e.to_string()))?;
    let too_large = width > limits.max_side_px
        || height > limits.max_side_px
        || u64::from(width) * u64::from(height) > limits.max_pixels;
    if too_large {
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

    let mut r = reader()?;
    let mut lim = Limits::default();
    lim.max_image_width = Some(limits.max_side_px);
    lim.max_image_height = Some(limits.max_side_px);
    lim.max_alloc = Some(limits.max_alloc_bytes);
    r.limits(lim);
    let img = r.decode().map_err(|e| decode_err(e.to_string()))?;
    Ok(to_planes(&img))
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
        return LoadedImage { rgb: Pixels::Bytes(rgb), is_grey };
    }
    if !img.color().has_color() {
        let luma = img.to_luma32f();
        let grey = Plane::from_vec(w, h, luma.into_raw()).unwrap_or_else(|| Plane::new(w, h));
        return LoadedImage { rgb: Pixels::Float(RgbPlanes::from_grey(grey)), is_grey: true };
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
    LoadedImage { rgb: Pixels::Float(planes), is_grey }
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
