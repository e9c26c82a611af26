//! cairn: saliency-based rock hazard detection for planetary rover images.
//!
//! The engine follows the pipeline of Yeomans, Shaukat & Gao (ASTRA 2015): pre-processing
//! ([`preprocess`]: fixed-region masks, per-channel histogram equalisation), a saliency model
//! ([`saliency`]: Hou & Zhang spectral residual, Rudinac & Jonker), segmentation ([`segment`]:
//! Otsu or hysteresis, 8-connected blobs), and beyond the paper the instance stage
//! ([`segment::instances`]: one candidate per rock at full resolution, touching rocks split, a
//! low-sun rock's lit and shaded faces joined, outlines) with its learnt candidate score ([`segment::score`]: a logistic regression plus boosted stumps, trained by [`eval::learn`]);
//! then stereo ([`stereo`]), the ground from stereo ([`ground`]: the surface fitted per frame, the
//! height above it, the horizon, measured rock heights), placement and hazard rules ([`hazard`])
//! and tracking ([`track`]).
//! [`Pipeline::run`] takes one frame through all of it into a [`FrameResult`]; a [`Preset`]
//! holds every parameter ([`Preset::builtin`], `presets/default.ron`, is the default a run without
//! a preset uses; [`Preset::default`] is every field's own value). [`batch`] runs a preset over a
//! whole source (stops on a failed write or a cancel, resumes from an earlier run's records);
//! [`image`] decodes with limits and tells a damaged file from a whole one; [`input`] reads the
//! sources (image folders, PDS-labelled images, stereo sequences, or their left camera alone,
//! ROS 2 bags in MCAP) and [`output`] writes the results (JSONL, maps, MCAP with Foxglove
//! schemas). Nothing here depends on a GUI, nor on Python: the Python package (`python/`,
//! cairn-hazards) is its own crate that binds this one. [`allocator`] holds the mimalloc settings
//! the programs that link cairn share.
//!
//! The hot float loops (the contrast maps, the blurs and resampling, Itti's filters) are built
//! for AVX2 and the x86-64 baseline with `#[multiversion]` and chosen at run time, as the stereo
//! kernels are by hand (`stereo::sgm`); FMA is never enabled, so both builds give the same bits.

pub mod allocator;
pub mod batch;
pub mod error;
pub mod eval;
pub mod ground;
#[cfg(feature = "gui")]
pub mod gui;
pub mod hazard;
pub mod image;
pub mod input;
pub mod output;
pub mod pipeline;
pub mod preprocess;
pub mod preset;
pub mod saliency;
pub mod segment;
pub mod stereo;
pub mod synth;
pub mod track;
pub mod viz;

pub use error::{Error, Result};
/// The linear-algebra crate of the engine's poses (`Isometry3`), for callers that pass poses.
pub use nalgebra;
pub use pipeline::{FrameResult, Pipeline, Timings};
pub use preset::{Overwrite, PRESET_VERSION, Preset};
