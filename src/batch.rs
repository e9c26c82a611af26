//! A preset over a whole source, frame after frame with tracking: the loop that `cairn run`, the
//! workbench's batch run and its "Send to Rerun" share. A bad frame is reported and skipped; the
//! others go on.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::error::{Error, Result};
use crate::hazard::HazardStatus;
use crate::image::LoadLimits;
use crate::input::frames::{Frame, FrameKind, FrameSource};
use crate::saliency::ModelKind;
use crate::track::{TrackStats, Tracker};
use crate::{FrameResult, Pipeline, Preset};

/// Something the user should hear about during a run.
#[derive(Debug)]
pub enum Notice {
    /// The frame could not be loaded or run, or the observer failed on it; it was skipped.
    Skipped {
        /// Its index.
        index: usize,
        /// Why.
        error: Error,
    },
    /// The source has poses but none for this frame: its world positions stay empty.
    PoseMissing {
        /// Its index.
        index: usize,
        /// Its file name.
        name: String,
        /// The poses file.
        poses: std::path::PathBuf,
    },
    /// The first grey image met by a colour model.
    Grey {
        /// The image.
        path: std::path::PathBuf,
        /// The model that falls back to intensity.
        model: ModelKind,
    },
    /// The source has poses but its rig no mount, so nothing can be placed in the world.
    NoMount {
        /// The rig file.
        rig: std::path::PathBuf,
    },
}

impl std::fmt::Display for Notice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Notice::Skipped { index, error } => write!(f, "skipped frame {index}: {error}"),
            Notice::PoseMissing { index, name, poses } => {
                write!(
                    f,
                    "frame {index} ({name}) has no pose in {}: its world positions are left null",
                    poses.display()
                )
            }
            Notice::Grey { path, model } => write!(
                f,
                "{} has no colour: the colour channels are zero and the {} model falls back to intensity",
                path.display(),
                model.id()
            ),
            Notice::NoMount { rig } => write!(
                f,
                "{}: the rig gives no mount or rover_from_camera, so poses cannot place hazards in the world",
                rig.display()
            ),
        }
    }
}

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    /// Frames in the source.
    pub frames: usize,
    /// Frames skipped.
    pub failed: usize,
    /// Frames done before a cancel (all of them otherwise).
    pub done: usize,
    /// Hazards kept.
    pub hazards: usize,
    /// Kept hazards with a 3D position.
    pub placed: usize,
    /// Blobs filtered by size or range.
    pub filtered: usize,
    /// True when any frame had depth (stereo or a ground plane).
    pub depth: bool,
    /// Wall time.
    pub seconds: f64,
    /// The tracker's figures.
    pub tracks: TrackStats,
}

/// Runs `preset` over every frame of `source`, tracking hazards from frame to frame. `on_frame`
/// sees each frame once its hazards carry track ids; an error from it skips the frame like a
/// bad image would. `cancel`, when set, stops the run between frames.
pub fn run_source(
    source: &FrameSource,
    preset: &Preset,
    cancel: Option<&AtomicBool>,
    on_frame: &mut dyn FnMut(&Frame, &FrameResult, &Tracker) -> Result<()>,
    on_notice: &mut dyn FnMut(Notice),
) -> Summary {
    let mut pipeline = Pipeline::new(preset.clone());
    let mut tracker = Tracker::new(preset.track.clone());
    let mut result = FrameResult::default();
    let mut sum = Summary { frames: source.len(), ..Summary::default() };
    if let Some(seq) = source.stereo()
        && seq.has_poses
        && seq.rig.rover_from_camera.is_none()
    {
        on_notice(Notice::NoMount { rig: seq.root.join("rig.ron") });
    }
    let mut told_grey = false;
    let start = Instant::now();
    for i in 0..source.len() {
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            break;
        }
        sum.done += 1;
        let mut step = || -> Result<()> {
            let frame = source.load(i, LoadLimits::default())?;
            if frame.pose_missing
                && let Some(seq) = source.stereo()
            {
                on_notice(Notice::PoseMissing {
                    index: i,
                    name: frame.name.clone(),
                    poses: seq.root.join("poses.csv"),
                });
            }
            frame.run(&mut pipeline, &mut result)?;
            if frame.image.is_grey && !told_grey && preset.model != ModelKind::SpectralResidual {
                told_grey = true;
                on_notice(Notice::Grey { path: frame.path.clone(), model: preset.model });
            }
            sum.depth |= !matches!(frame.kind, FrameKind::Image);
            tracker.update(&mut result.hazards);
            on_frame(&frame, &result, &tracker)?;
            for h in &result.hazards {
                if h.status == HazardStatus::Kept {
                    sum.hazards += 1;
                    sum.placed += usize::from(h.position_cam_m.is_some());
                } else {
                    sum.filtered += 1;
                }
            }
            Ok(())
        };
        if let Err(error) = step() {
            sum.failed += 1;
            on_notice(Notice::Skipped { index: i, error });
        }
    }
    sum.seconds = start.elapsed().as_secs_f64();
    sum.tracks = tracker.finish();
    sum
}
