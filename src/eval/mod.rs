//! Scoring against ground truth: masks (`masks.rs`, `study.rs`), disparity (`disparity.rs`),
//! synthetic sequences (`sequence.rs`), live scores beside a source (`truth.rs`), and learning the
//! instance stage's candidate score from labelled frames (`learn.rs`).

pub mod disparity;
pub mod learn;
pub mod masks;
pub mod sequence;
pub mod study;
pub mod truth;

pub use disparity::{DisparityScore, score_disparity};
pub use masks::{ImageScore, MaskEval, ObjectCounts, PixelCounts, Reference, evaluate_dirs, score_image};
