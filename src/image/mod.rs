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
