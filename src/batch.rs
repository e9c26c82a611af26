//! A preset over a whole source, frame after frame with tracking: the loop that `cairn run`, the
//! workbench's batch run and its "Send to Rerun" share. A bad frame is reported and skipped; the
//! others go on. A failed write stops the run (the next write would fail too), as does a cancel
//! between frames; a stopped run can be continued ([`RunOptions::resume`]) from the records it
//! wrote, the tracker rebuilt by replaying their hazards. The tracker sees every position,
//! range and diameter rounded to the millimetre, as the JSONL records them, so a replay gives it
//! exactly what the uninterrupted run gave it.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, PoisonError, mpsc};
use std::time::Instant;

use crate::error::{Error, Result};
use crate::hazard::{Hazard, HazardStatus};
use crate::image::{Damage, LoadLimits};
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
    /// A damaged image was accepted: the rows from `damage.rows_from` on are masked out.
    Damaged {
        /// Its index.
        index: usize,
        /// The damaged file.
        path: std::path::PathBuf,
        /// Where and why.
        damage: Damage,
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
            Notice::Damaged { index, path, damage } => write!(
                f,
                "frame {index}: {} is damaged ({}): rows {} and below are masked out",
                path.display(),
                damage.reason,
                damage.rows_from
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
    /// The write that failed and stopped the run: the frame it was for, and the error's line.
    pub stopped: Option<(usize, String)>,
    /// True when a cancel stopped the run before its last frame.
    pub cancelled: bool,
    /// The frames taken from an earlier run's records (`RunOptions::resume`).
    pub replayed: usize,
    /// The last frame done (recorded, replayed or skipped), if any.
    pub last_frame: Option<usize>,
}

/// One frame of an earlier run, as its record gives it: enough to rebuild the tracker.
#[derive(Clone, Debug)]
pub struct RecordedFrame {
    /// The frame's index.
    pub index: usize,
    /// Its hazards: status, positions, range and diameter (the rest is not needed).
    pub hazards: Vec<Hazard>,
}

/// How to run a source.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunOptions<'a> {
    /// Stops the run between frames when set.
    pub cancel: Option<&'a AtomicBool>,
    /// Decoding limits, and whether damaged images are accepted.
    pub limits: LoadLimits,
    /// The frames an earlier run recorded, in order: replayed into the tracker (not detected
    /// again), and the run continues after the last of them.
    pub resume: Option<&'a [RecordedFrame]>,
    /// Frames detected at once (0 or 1: one after the other). Detection runs on this many
    /// threads, a pipeline each, each taking the next frame when it is free (at most two frames
    /// per thread ahead of the one recorded next); tracking, notices and `on_frame` stay in frame
    /// order, so the output is the same as with one job.
    pub jobs: usize,
}

/// Loads and detects frame `i` into `out`. A panic in the engine (a bug) fails this frame alone,
/// with a message naming it, and the pipeline is made afresh: the run goes on, and with several
/// jobs no thread is lost while the others wait for its frame.
fn detect_frame(
    source: &FrameSource,
    i: usize,
    limits: LoadLimits,
    pipeline: &mut Pipeline,
    out: FrameResult,
) -> (Result<Frame>, FrameResult) {
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut out = out;
        let frame = source.load(i, limits).and_then(|f| f.run(pipeline, &mut out).map(|()| f));
        (frame, out)
    }));
    run.unwrap_or_else(|payload| {
        let what = Some(crate::error::panic_message(payload.as_ref()))
            .filter(|m| !m.is_empty())
            .unwrap_or_else(|| "no message".to_owned());
        *pipeline = Pipeline::new(pipeline.preset().clone());
        let path = source.path(i).map_or_else(|| std::path::PathBuf::from(source.name(i)), Path::to_path_buf);
        let message = format!("internal error while detecting (a bug in cairn, please report it): {what}");
        (Err(Error::Frame { path, message }), FrameResult::default())
    })
}

/// True when the error is a failed write of the run's output: the run stops there.
fn is_write_failure(e: &Error) -> bool {
    matches!(e, Error::Io { action: "cannot write", .. })
}

/// Rounds what the tracker reads to the millimetre, as the frame record does.
fn to_millimetres(hazards: &mut [Hazard]) {
    let mm = |x: f64| (x * 1e3).round() / 1e3;
    for h in hazards {
        h.position_cam_m = h.position_cam_m.map(|p| p.map(mm));
        h.position_world_m = h.position_world_m.map(|p| p.map(mm));
        h.range_m = h.range_m.map(mm);
        h.diameter_m = h.diameter_m.map(mm);
    }
}

fn count_hazards(sum: &mut Summary, hazards: &[Hazard]) {
    for h in hazards {
        if h.status == HazardStatus::Kept {
            sum.hazards += 1;
            sum.placed += usize::from(h.position_cam_m.is_some());
        } else {
            sum.filtered += 1;
        }
    }
}

/// Runs `preset` over every frame of `source`, tracking hazards from frame to frame. `on_frame`
/// sees each frame once its hazards carry track ids; an error from it skips the frame like a
/// bad image would, except a failed write, which stops the run (`Summary::stopped`).
pub fn run_source(
    source: &FrameSource,
    preset: &Preset,
    opts: &RunOptions<'_>,
    on_frame: &mut dyn FnMut(&Frame, &FrameResult, &Tracker) -> Result<()>,
    on_notice: &mut dyn FnMut(Notice),
) -> Summary {
    let mut tracker = Tracker::new(preset.track.clone());
    let mut sum = Summary { frames: source.len(), ..Summary::default() };
    if let Some(seq) = source.stereo()
        && seq.has_poses
        && seq.rig.rover_from_camera.is_none()
    {
        on_notice(Notice::NoMount { rig: seq.root.join("rig.ron") });
    }
    let mut first = 0;
    for rec in opts.resume.unwrap_or_default() {
        let mut hazards = rec.hazards.clone();
        to_millimetres(&mut hazards);
        tracker.update(&mut hazards);
        count_hazards(&mut sum, &hazards);
        sum.depth |= hazards.iter().any(|h| h.position_cam_m.is_some());
        sum.failed += rec.index.saturating_sub(first);
        sum.replayed += 1;
        sum.done += (rec.index + 1).saturating_sub(first);
        sum.last_frame = Some(rec.index);
        first = rec.index + 1;
    }
    let mut told_grey = false;
    let mut cancelled = false;
    let start = Instant::now();
    let cancel_asked = || opts.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    // Tracks, reports and records frame `k`, in frame order; true when the run must stop there.
    let mut record = |k: usize, frame: Result<Frame>, r: &mut FrameResult| -> bool {
        let step = || -> Result<()> {
            let frame = frame?;
            if frame.pose_missing
                && let Some(poses) = source.poses_path()
            {
                on_notice(Notice::PoseMissing { index: k, name: frame.name.clone(), poses });
            }
            if let Some((path, damage)) = frame.damage() {
                on_notice(Notice::Damaged { index: k, path, damage });
            }
            if frame.image.is_grey && !told_grey && preset.model != ModelKind::SpectralResidual {
                told_grey = true;
                on_notice(Notice::Grey { path: frame.path.clone(), model: preset.model });
            }
            sum.depth |= !matches!(frame.kind, FrameKind::Image);
            to_millimetres(&mut r.hazards);
            tracker.update(&mut r.hazards);
            on_frame(&frame, r, &tracker)?;
            count_hazards(&mut sum, &r.hazards);
            Ok(())
        };
        match step() {
            Ok(()) => {}
            Err(error) if is_write_failure(&error) => {
                sum.stopped = Some((k, error.to_string()));
                return true;
            }
            Err(error) => {
                sum.failed += 1;
                on_notice(Notice::Skipped { index: k, error });
            }
        }
        sum.done += 1;
        sum.last_frame = Some(k);
        false
    };
    let jobs = opts.jobs.max(1);
    if jobs == 1 {
        let mut pipeline = Pipeline::new(preset.clone());
        let mut result = FrameResult::default();
        for k in first..source.len() {
            if cancel_asked() {
                cancelled = true;
                break;
            }
            let (frame, mut r) = detect_frame(source, k, opts.limits, &mut pipeline, std::mem::take(&mut result));
            let stop = record(k, frame, &mut r);
            result = r;
            if stop {
                break;
            }
        }
    } else {
        // `jobs` threads, a pipeline each, take frame numbers from a queue that holds at most
        // `2 × jobs` frames ahead of the one recorded next: no thread waits for a batch to end,
        // and the frames come back in any order, to be recorded in frame order here.
        let (task_tx, task_rx) = mpsc::channel::<(usize, FrameResult)>();
        let task_rx = Mutex::new(task_rx);
        let (done_tx, done_rx) = mpsc::channel();
        std::thread::scope(|s| {
            for _ in 0..jobs {
                let (task_rx, done_tx) = (&task_rx, done_tx.clone());
                s.spawn(move || {
                    let mut pipeline = Pipeline::new(preset.clone());
                    loop {
                        let task = task_rx.lock().unwrap_or_else(PoisonError::into_inner).recv();
                        let Ok((k, out)) = task else { break };
                        if done_tx.send((k, detect_frame(source, k, opts.limits, &mut pipeline, out))).is_err() {
                            break;
                        }
                    }
                });
            }
            drop(done_tx);
            let mut task_tx = Some(task_tx);
            let (mut next, mut sent) = (first, first);
            let mut arrived = BTreeMap::new();
            let mut spare: Vec<FrameResult> = Vec::new();
            'run: loop {
                while sent < source.len() && sent < next + 2 * jobs {
                    let Some(tx) = &task_tx else { break };
                    if cancel_asked() {
                        cancelled = true;
                        task_tx = None;
                        break;
                    }
                    if tx.send((sent, spare.pop().unwrap_or_default())).is_err() {
                        task_tx = None;
                        break;
                    }
                    sent += 1;
                }
                if next == sent {
                    break;
                }
                let Ok((k, detected)) = done_rx.recv() else { break };
                arrived.insert(k, detected);
                while let Some((frame, mut r)) = arrived.remove(&next) {
                    let stop = record(next, frame, &mut r);
                    spare.push(r);
                    next += 1;
                    if stop {
                        break 'run;
                    }
                }
            }
            // Dropping the queue ends the threads once each has finished the frame in hand.
            drop(task_tx);
        });
    }
    sum.cancelled = cancelled;
    sum.seconds = start.elapsed().as_secs_f64();
    sum.tracks = tracker.finish();
    sum
}
