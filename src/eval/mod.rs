//! Scoring against ground truth.

pub mod masks;
pub mod study;

pub use masks::{ImageScore, MaskEval, ObjectCounts, PixelCounts, Reference, evaluate_dirs, score_image};
