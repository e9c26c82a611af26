//! Scoring against ground truth.

pub mod disparity;
pub mod learn;
pub mod masks;
pub mod sequence;
pub mod study;
pub mod truth;

pub use disparity::{DisparityScore, score_disparity};
pub use masks::{ImageScore, MaskEval, ObjectCounts, PixelCounts, Reference, evaluate_dirs, score_image};
