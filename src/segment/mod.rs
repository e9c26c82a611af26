//! From saliency map to objects: Otsu's threshold, the binary map, 8-connected blobs.

pub mod blobs;
pub mod otsu;

pub use blobs::{Blob, BlobFinder, BlobLimits, BlobStatus};
pub use otsu::{BinaryMap, ThresholdMode, otsu_threshold, threshold_into};
