//! Tracking hazards from frame to frame: global assignment with a gate scaled by rock size,
//! tentative → confirmed → ended tracks, a Kalman-smoothed position, and the figures that say
//! whether the tracks move smoothly (the paper's check, as numbers).

pub mod assign;
pub mod tracker;

pub use assign::assign;
pub use tracker::{FrameTrackStats, TrackParams, TrackStats, Tracker};
