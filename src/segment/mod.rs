//! From saliency map to objects: Otsu's threshold (or hysteresis), the binary map, 8-connected
//! blobs (`blobs.rs`); and, when a preset switches it on, the instance stage (`instances.rs`:
//! full-resolution contrast, one candidate per rock, touching rocks split, a dark rock cut from
//! the cast shadow it runs into, a low-sun rock's lit and shaded faces joined, outlines) with its learned candidate score
//! (`score.rs`).

pub mod blobs;
pub mod instances;
pub mod otsu;
pub mod score;

pub use blobs::{Blob, BlobFinder, BlobLimits, BlobStatus};
pub use instances::{
    Candidate, HeightRegions, InstanceFinder, InstanceMaps, InstanceParams, RegionSource, SearchRegion,
};
pub use otsu::{BinaryMap, ThresholdMode, otsu_threshold, threshold_into};
pub use score::ScoreModel;
