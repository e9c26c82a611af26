//! Scoring against ground truth.

pub mod masks;

pub use masks::{ImageScore, MaskEval, PixelCounts, evaluate_dirs};
