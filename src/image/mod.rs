//! Planar `f32` image buffers, loading through the `image` crate with decoding limits, and the
//! resampling the saliency models need.

mod blur;
mod bytes;
mod load;
mod plane;
pub mod resize;

pub use blur::GaussianBlur;
pub use bytes::{Pixels, RgbBytes, RgbSource, RowScratch};
pub use load::{LoadLimits, LoadedImage, decode_rgb, load_rgb};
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
