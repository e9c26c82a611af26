//! Whole-sequence jobs on their own threads: a batch run of the current preset (per-frame
//! figures for a plot) and "Send to Rerun". Each can be cancelled between frames.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use eframe::egui;

use crate::Preset;
use crate::batch::{Notice, RunOptions, Summary, run_source};
use crate::eval::truth::{load_truth, truth_path};
use crate::hazard::HazardStatus;
use crate::input::frames::FrameSource;

/// One frame of a batch run.
#[derive(Clone, Debug, Default)]
pub struct BatchRow {
    /// Frame index.
    pub frame: usize,
    /// Hazards kept.
    pub hazards: usize,
    /// Kept hazards that belong to a confirmed track.
    pub tracked: usize,
    /// Object F1 against the truth, when the frame has truth.
    pub object_f1: Option<f64>,
    /// Pixel F1 against the truth.
    pub pixel_f1: Option<f64>,
    /// Blobs matching no rock.
    pub false_positives: Option<u64>,
}

/// What a finished batch run made.
#[derive(Clone, Debug, Default)]
pub struct BatchOutcome {
    /// Per frame, in order (skipped frames absent).
    pub rows: Vec<BatchRow>,
    /// The run's totals and the tracker's figures.
    pub summary: Summary,
    /// What was reported on the way.
    pub notices: Vec<String>,
    /// The preset it ran.
    pub preset: Preset,
}

impl BatchOutcome {
    /// Mean object F1 over the frames with truth.
    #[must_use]
    pub fn mean_object_f1(&self) -> Option<f64> {
        let v: Vec<f64> = self.rows.iter().filter_map(|r| r.object_f1).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }
}

/// A running (or finished) job.
pub struct Job<T> {
    /// Frames done.
    pub progress: Arc<AtomicUsize>,
    /// Frames in all.
    pub total: usize,
    cancel: Arc<AtomicBool>,
    outcome: Arc<Mutex<Option<T>>>,
    /// The outcome once it landed.
    pub done: Option<T>,
}

impl<T: Send + 'static> Job<T> {
    fn spawn(
        total: usize,
        ctx: egui::Context,
        work: impl FnOnce(&AtomicBool, &AtomicUsize) -> T + Send + 'static,
    ) -> Self {
        let progress: Arc<AtomicUsize> = Arc::default();
        let cancel: Arc<AtomicBool> = Arc::default();
        let outcome: Arc<Mutex<Option<T>>> = Arc::default();
        let (p, c, o) = (Arc::clone(&progress), Arc::clone(&cancel), Arc::clone(&outcome));
        let spawned = std::thread::Builder::new().name("cairn-job".into()).spawn(move || {
            let t = work(&c, &p);
            *o.lock().unwrap_or_else(PoisonError::into_inner) = Some(t);
            ctx.request_repaint();
        });
        if spawned.is_err() {
            cancel.store(true, Ordering::Relaxed);
        }
        Self { progress, total, cancel, outcome, done: None }
    }

    /// Asks the job to stop after the frame in hand.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Moves a landed outcome into `done`; true once finished.
    pub fn poll(&mut self) -> bool {
        if self.done.is_none() {
            self.done = self.outcome.lock().unwrap_or_else(PoisonError::into_inner).take();
        }
        self.done.is_some()
    }

    /// Fraction done.
    #[must_use]
    pub fn fraction(&self) -> f32 {
        self.progress.load(Ordering::Relaxed) as f32 / self.total.max(1) as f32
    }
}

/// The batch run.
pub type BatchJob = Job<BatchOutcome>;

/// Starts a batch run of `preset` over `source`.
pub fn start_batch(source: Arc<FrameSource>, preset: Preset, ctx: egui::Context) -> BatchJob {
    let total = source.len();
    Job::spawn(total, ctx.clone(), move |cancel, progress| {
        let mut rows = Vec::new();
        let mut notices = Vec::new();
        let mut on_frame = |f: &crate::input::frames::Frame, r: &crate::FrameResult, _: &crate::track::Tracker| {
            let score = truth_path(&source, f.index).and_then(|p| load_truth(&p).ok()).and_then(|t| t.score_frame(r));
            let kept: Vec<_> = r.hazards.iter().filter(|h| h.status == HazardStatus::Kept).collect();
            rows.push(BatchRow {
                frame: f.index,
                hazards: kept.len(),
                tracked: kept.iter().filter(|h| h.track_id.is_some()).count(),
                object_f1: score.map(|s| s.objects.f1()),
                pixel_f1: score.map(|s| s.pixels.f1()),
                false_positives: score.map(|s| s.objects.fp),
            });
            progress.fetch_add(1, Ordering::Relaxed);
            ctx.request_repaint();
            Ok(())
        };
        let mut on_notice = |n: Notice| {
            if matches!(n, Notice::Skipped { .. }) {
                progress.fetch_add(1, Ordering::Relaxed);
            }
            notices.push(format!("cairn: {n}"));
        };
        let summary = run_source(
            &source,
            &preset,
            &RunOptions { cancel: Some(cancel), ..RunOptions::default() },
            &mut on_frame,
            &mut on_notice,
        );
        BatchOutcome { rows, summary, notices, preset }
    })
}

/// "Send to Rerun": the outcome is a line to show.
pub type RerunJob = Job<Result<String, String>>;

/// Logs the whole source under `preset` to a spawned viewer (`url` empty), to the viewer at
/// `url`, or into a recording file when `url` ends in `.rrd`.
#[cfg(feature = "rerun")]
pub fn start_rerun(source: Arc<FrameSource>, preset: Preset, url: String, ctx: egui::Context) -> RerunJob {
    use crate::viz::rerun::{Recording, Target};
    let total = source.len();
    Job::spawn(total, ctx.clone(), move |cancel, progress| {
        let url = url.trim();
        let to_file = std::path::Path::new(url).extension().is_some_and(|e| e.eq_ignore_ascii_case("rrd"));
        let target = if url.is_empty() {
            Target::Spawn
        } else if to_file {
            Target::Save(url.into())
        } else {
            Target::Connect(Some(url.to_string()))
        };
        let mut rec = Recording::start(&target).map_err(|e| format!("cairn: {e}"))?;
        let mut on_frame = |f: &crate::input::frames::Frame, r: &crate::FrameResult, t: &crate::track::Tracker| {
            rec.log_frame(f, r, t)?;
            progress.fetch_add(1, Ordering::Relaxed);
            ctx.request_repaint();
            Ok(())
        };
        let summary = run_source(
            &source,
            &preset,
            &RunOptions { cancel: Some(cancel), ..RunOptions::default() },
            &mut on_frame,
            &mut |_| {},
        );
        let n = rec.finish().map_err(|e| format!("cairn: {e}"))?;
        let to = if to_file { format!("to {url}") } else { "to the Rerun viewer".into() };
        Ok(format!("sent {n} frames {to} ({} skipped, {} hazards kept)", summary.failed, summary.hazards))
    })
}
