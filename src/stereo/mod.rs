//! Stereo: the rig, 8-bit grey pairs, the census transform, semi-global matching over the frame
//! or over regions of interest, and disparity files; `cahvor.rs` holds the CAHVOR camera model
//! of the PDS labels (and the CAHV of a rig's pinhole camera on its mount).

pub mod cahvor;
pub mod census;
pub mod disparity;
pub mod rig;
pub mod roi;
pub mod sgm;

pub use census::{CensusWindow, Grey8};
pub use disparity::{DisparityMap, is_valid};
pub use rig::{Mount, Rig};
pub use sgm::{DisparityMode, Kernel, MatchStats, Paths, Rect, Sgm, StereoParams, Window};
