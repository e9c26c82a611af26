//! Pre-processing before saliency: the fixed-region mask and per-channel histogram equalisation.

pub mod equalise;
pub mod mask;

pub use equalise::{equalise_rgb, equalise_rgb_into};
pub use mask::{Mask, Region};
