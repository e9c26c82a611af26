//! Planar `f32` image buffers, loading through the `image` crate with decoding limits and the
//! check for damaged files (`damage.rs`), and the resampling the saliency models need.

mod blur;
mod bytes;
pub mod damage;
mod load;
mod plane;
pub mod resize;

pub use blur::GaussianBlur;
pub use bytes::{Pixels, RgbBytes, RgbSource, RowScratch};
pub use load::{Damage, LoadLimits, LoadedImage, decode_rgb, load_rgb};
pub use plane::{Plane, RgbPlanes, min_max, normalise_with as plane_normalise_with};

/// A value in [0, 1] as an 8-bit level (clamped, rounded).
#[inline]
#[must_use]
pub fn unit_to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// An RGB source as 8-bit interleaved RGB, row by row: what image encoders and viewers take.
#[must_use]
pub fn rgb24(src: &dyn RgbSource) -> Vec<u8> {
    let (w, h) = src.size();
    let mut out = Vec::with_capacity(w * h * 3);
    let mut scratch = RowScratch::default();
    for y in 0..h {
        let [r, g, b] = src.rows(y, &mut scratch);
        for ((&r, &g), &b) in r.iter().zip(g).zip(b) {
            out.extend_from_slice(&[unit_to_u8(r), unit_to_u8(g), unit_to_u8(b)]);
        }
    }
    out
}

/// File extensions cairn reads as images (lower case).
pub const IMAGE_EXTENSIONS: [&str; 5] = ["png", "jpg", "jpeg", "tif", "tiff"];

/// True when the path's extension is one cairn reads.
#[must_use]
pub fn is_image_path(path: &std::path::Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// Reflect-101 index into 0..n (…, 2, 1, 0, 1, 2, …, n-2, n-1, n-2, …).
#[inline]
#[must_use]
pub fn reflect101(i: isize, n: usize) -> usize {
    if n <= 1 {
        return 0;
    }
    let n = n as isize;
    let period = 2 * (n - 1);
    let mut i = i.rem_euclid(period);
    if i >= n {
        i = period - i;
    }
    i as usize
}
