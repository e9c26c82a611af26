//! The compute worker: one thread that owns the pipelines and their caches, fed by a
//! latest-value-wins mailbox. While a slider is dragged only the newest request is run; each
//! answer carries the generation of the request it answers, so the UI drops stale ones. An
//! answer carries the preview images of the stages it ran again only (the UI keeps the rest);
//! one replaced before the UI took it hands its images on to its successor (`Shown::inherit`).
//! Its result is a display copy (`display_copy`: what the views read, without the instance
//! stage's working buffers). The pipelines run a frame's independent stages on two threads
//! (`Pipeline::set_parallel`): the worker computes one frame at a time while the UI waits. After
//! a weight or threshold change the saliency and binary previews are made on the second thread
//! beside the instance stage (`Pipeline::update_beside`), and a rerun of the same frame from its
//! features (equalisation, the model) keeps the contrast maps (`Pipeline::same_frame_next`).

use std::collections::HashMap;
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::Instant;

use eframe::egui::{self, ColorImage};

use super::images::{
    binary_image, contrast_image, disparity_image, excluded_image, height_image, instances_image, plane_image,
    rgb_image, truth_image,
};
use crate::eval::truth::{LiveScore, TruthMask, load_truth, truth_path};
use crate::image::LoadLimits;
use crate::input::frames::{CameraInfo, Frame, FrameSource};
use crate::pipeline::Reentry;
use crate::track::{TrackStats, Tracker};
use crate::{FrameResult, Pipeline, Preset};

/// An image ready for upload, shared (not copied) with the texture made from it.
pub type Image = Arc<ColorImage>;

/// Bins of the final map's histogram.
pub const HISTOGRAM_BINS: usize = 64;

/// What the UI asks for: frame `frame` of `source` under `preset` (and under `b`, when A/B is
/// on).
#[derive(Clone)]
pub struct Request {
    /// Counts up with every request; answers carry it back.
    pub generation: u64,
    /// The open source, and an id that changes when another is opened.
    pub source: Arc<FrameSource>,
    /// See `source`.
    pub source_id: u64,
    /// The frame to show.
    pub frame: usize,
    /// The parameters being tuned (A).
    pub preset: Preset,
    /// The pinned parameters (B), for side-by-side comparison.
    pub b: Option<Preset>,
}

/// How far the worker went back for an answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Work {
    /// The frame was loaded and every stage ran.
    Full,
    /// The pipeline was re-entered at this stage.
    From(Reentry),
    /// Nothing the frame depends on changed.
    Nothing,
}

/// The pinned tuning's view of the frame.
pub struct BSide {
    /// Its binary map.
    pub binary: Image,
    /// Its result (the display copy, see [`display_copy`]), shared with the worker until B runs
    /// again.
    pub result: Arc<FrameResult>,
    /// Its score, when the frame has truth.
    pub score: Option<LiveScore>,
}

/// Tracks on the frames shown so far.
#[derive(Clone, Debug, Default)]
pub struct TrackView {
    /// The first frame tracked with the current parameters.
    pub from: usize,
    /// Each track's box centres (px), oldest first, on the frames since `from`.
    pub trails: Vec<(u64, Vec<[f32; 2]>)>,
    /// The tracker's figures since `from`.
    pub stats: TrackStats,
}

/// One answer.
pub struct Shown {
    /// The request's generation.
    pub generation: u64,
    /// The frame shown.
    pub frame: usize,
    /// Its file name.
    pub name: String,
    /// What the pipeline made, as the views read it ([`display_copy`]: the instance stage's
    /// working buffers stay on the worker).
    pub result: FrameResult,
    /// The camera, when the frame has one.
    pub camera: Option<CameraInfo>,
    /// The input image, when the frame changed since the last answer.
    pub input: Option<Image>,
    /// The truth drawn as a translucent overlay, with the input.
    pub truth_overlay: Option<Image>,
    /// The equalised input (when equalisation is on), when it changed.
    pub equalised: Option<Image>,
    /// The feature maps by name, when they changed.
    pub features: Option<Vec<(String, Image)>>,
    /// The final saliency map, when it was made again (`None`: the one shown stands).
    pub saliency: Option<Image>,
    /// Its histogram over [0, 1] in `HISTOGRAM_BINS` bins, when the map was made again (`None`:
    /// the one shown stands).
    pub histogram: Option<Vec<u64>>,
    /// The binary map, when it was made again (`None`: the one shown stands).
    pub binary: Option<Image>,
    /// The disparity map, with stereo, when it was matched again (`None` as for `contrast`).
    pub disparity: Option<Image>,
    /// The instance stage's contrast map, when the stage is on and the map was made again (after
    /// a full run: `None` means the stage is off; after a partial one, the map shown stands).
    pub contrast: Option<Image>,
    /// The instance-id map (one colour per kept candidate), when the stage is on and the
    /// candidates or their scores were made again (`None` as for `contrast`).
    pub instances: Option<Image>,
    /// Height above the ground, with the ground stage on a stereo frame, after a full run
    /// (`None` as for `contrast`).
    pub height: Option<Image>,
    /// The pixels the ground stage excluded (sky, far terrain), as a tinted overlay, after a full
    /// run (`None` as for `contrast`).
    pub excluded: Option<Image>,
    /// The frame's truth, when the source has it (and a message when it could not be read).
    pub truth: Option<Result<TruthMask, String>>,
    /// The live score against the truth.
    pub score: Option<LiveScore>,
    /// The pinned tuning, when A/B is on.
    pub b: Option<BSide>,
    /// Tracks.
    pub tracks: TrackView,
    /// What the worker redid.
    pub work: Work,
    /// Every map that exists is in this answer (a full run, or one it replaced untaken): a
    /// missing `contrast` or `instances` then means the stage is off.
    pub all_maps: bool,
    /// Wall time of the answer on the worker, image conversion included (ms).
    pub compute_ms: f64,
}

impl Shown {
    /// Takes from `older`, an answer replaced before the UI saw it, the images this one did not
    /// make again, so that none stands stale on screen.
    fn inherit(&mut self, older: Shown) {
        if self.work == Work::Full || older.frame != self.frame {
            // A full run made everything of its own (and a new frame or source is one).
            return;
        }
        if self.input.is_none() {
            self.input = older.input;
            self.truth_overlay = older.truth_overlay;
        }
        self.equalised = self.equalised.take().or(older.equalised);
        self.features = self.features.take().or(older.features);
        self.saliency = self.saliency.take().or(older.saliency);
        self.histogram = self.histogram.take().or(older.histogram);
        self.binary = self.binary.take().or(older.binary);
        if !self.all_maps {
            self.contrast = self.contrast.take().or(older.contrast);
            self.instances = self.instances.take().or(older.instances);
            self.disparity = self.disparity.take().or(older.disparity);
            self.height = self.height.take().or(older.height);
            self.excluded = self.excluded.take().or(older.excluded);
            self.all_maps = older.all_maps;
        }
    }
}

/// An answer, or what went wrong with the frame.
pub enum Answer {
    /// The frame, computed.
    Shown(Box<Shown>),
    /// The frame could not be loaded or run.
    Failed {
        /// The request's generation.
        generation: u64,
        /// The frame.
        frame: usize,
        /// One line naming the file and the fault.
        message: String,
    },
}

impl Answer {
    /// The generation answered.
    #[must_use]
    pub fn generation(&self) -> u64 {
        match self {
            Answer::Shown(s) => s.generation,
            Answer::Failed { generation, .. } => *generation,
        }
    }
}

#[derive(Default)]
struct Slot<T> {
    value: Mutex<Option<T>>,
    ready: Condvar,
}

/// The UI's handle on the worker thread.
pub struct Worker {
    requests: Arc<Slot<Option<Request>>>,
    answers: Arc<Mutex<Option<Answer>>>,
    busy: Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Worker {
    /// Starts the thread; it asks `ctx` to repaint when an answer lands.
    #[must_use]
    pub fn spawn(ctx: egui::Context) -> Self {
        let requests: Arc<Slot<Option<Request>>> = Arc::default();
        let answers: Arc<Mutex<Option<Answer>>> = Arc::default();
        let busy: Arc<std::sync::atomic::AtomicBool> = Arc::default();
        let (rq, an, bz) = (Arc::clone(&requests), Arc::clone(&answers), Arc::clone(&busy));
        let thread = std::thread::Builder::new()
            .name("cairn-worker".into())
            .spawn(move || {
                let mut state = State::default();
                loop {
                    let req = {
                        let mut slot = rq.value.lock().unwrap_or_else(PoisonError::into_inner);
                        loop {
                            if let Some(r) = slot.take() {
                                break r;
                            }
                            slot = rq.ready.wait(slot).unwrap_or_else(PoisonError::into_inner);
                        }
                    };
                    // `None` is the request to stop.
                    let Some(req) = req else { return };
                    bz.store(true, std::sync::atomic::Ordering::Release);
                    // A fault in a stage must not take the worker down with the user's tuning
                    // on screen: report it and start again from a clean state.
                    let answer = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| state.answer(&req)))
                        .unwrap_or_else(|_| {
                            state = State::default();
                            Answer::Failed {
                                generation: req.generation,
                                frame: req.frame,
                                message: format!(
                                    "internal error on frame {} (please report it); the worker restarted",
                                    req.frame
                                ),
                            }
                        });
                    let mut slot = an.lock().unwrap_or_else(PoisonError::into_inner);
                    // An answer the UI has not taken yet is replaced, but the images only it
                    // carries (a new frame's input and maps) go on with its successor.
                    let answer = match (slot.take(), answer) {
                        (Some(Answer::Shown(older)), Answer::Shown(mut newer)) => {
                            newer.inherit(*older);
                            Answer::Shown(newer)
                        }
                        (_, answer) => answer,
                    };
                    *slot = Some(answer);
                    drop(slot);
                    bz.store(false, std::sync::atomic::Ordering::Release);
                    ctx.request_repaint();
                }
            })
            .ok();
        Self { requests, answers, busy, thread }
    }

    /// Posts a request, replacing any the worker has not started yet.
    pub fn request(&self, req: Request) {
        *self.requests.value.lock().unwrap_or_else(PoisonError::into_inner) = Some(Some(req));
        self.requests.ready.notify_one();
    }

    /// The newest answer, if one landed since the last call.
    #[must_use]
    pub fn take_answer(&self) -> Option<Answer> {
        self.answers.lock().unwrap_or_else(PoisonError::into_inner).take()
    }

    /// True while the worker computes.
    #[must_use]
    pub fn is_busy(&self) -> bool {
        self.busy.load(std::sync::atomic::Ordering::Acquire)
            || self.requests.value.lock().unwrap_or_else(PoisonError::into_inner).is_some()
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        *self.requests.value.lock().unwrap_or_else(PoisonError::into_inner) = Some(None);
        self.requests.ready.notify_one();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// What the worker keeps between requests.
struct State {
    source_id: Option<u64>,
    frame: Option<Frame>,
    a: Pipeline,
    ra: FrameResult,
    a_valid: bool,
    b: Pipeline,
    rb: FrameResult,
    b_key: Option<(usize, Preset)>,
    /// B's binary map and display copy, made when B last ran.
    b_shown: Option<(Image, Arc<FrameResult>)>,
    truth: Option<(usize, Option<Result<TruthMask, String>>)>,
    tracks: TrackState,
    equalise_shown: bool,
}

impl Default for State {
    fn default() -> Self {
        Self {
            source_id: None,
            frame: None,
            a: parallel(Pipeline::new(Preset::default())),
            ra: FrameResult::default(),
            a_valid: false,
            b: parallel(Pipeline::new(Preset::default())),
            rb: FrameResult::default(),
            b_key: None,
            b_shown: None,
            truth: None,
            tracks: TrackState::default(),
            equalise_shown: false,
        }
    }
}

impl State {
    fn answer(&mut self, req: &Request) -> Answer {
        let t = Instant::now();
        let failed = |message: String| Answer::Failed { generation: req.generation, frame: req.frame, message };
        // The sliders can combine into values the engine refuses (P2 plus the census bits above
        // 255, say): say which, as loading such a preset would.
        for p in std::iter::once(&req.preset).chain(req.b.as_ref()) {
            if let Err(inv) = p.validate() {
                let key = inv.section.map_or_else(|| inv.key.to_string(), |s| format!("{s}.{}", inv.key));
                return failed(format!("parameters: {key}: {}", inv.message));
            }
        }
        if self.source_id != Some(req.source_id) {
            self.source_id = Some(req.source_id);
            self.frame = None;
            self.b_key = None;
            self.truth = None;
            self.tracks = TrackState::default();
        }
        let mut new_frame = false;
        if self.frame.as_ref().is_none_or(|f| f.index != req.frame) {
            self.a_valid = false;
            self.b_key = None;
            self.frame = None;
            match req.source.load(req.frame, LoadLimits::default()) {
                Ok(f) => self.frame = Some(f),
                Err(e) => return failed(e.to_string()),
            }
            new_frame = true;
        }
        let Some(frame) = self.frame.as_ref() else { return failed("no frame".into()) };

        // A change that reaches the saliency or binary map: their previews are made beside the
        // instance stage, on the pipeline's second thread.
        let mut early: Option<Early> = None;
        let beside: crate::pipeline::Beside<'_> = Box::new(|saliency, binary, saliency_new| {
            early = Some(Early {
                saliency: saliency_new.then(|| Arc::new(plane_image(saliency))),
                histogram: saliency_new.then(|| histogram(saliency.data())),
                binary: Arc::new(binary_image(binary)),
            });
        });
        let work = match self.a_valid.then(|| self.a.update_beside(req.preset.clone(), &mut self.ra, Some(beside))) {
            Some(None) => Work::Nothing,
            Some(Some(r)) if r != Reentry::Features => Work::From(r),
            _ => {
                if self.a_valid {
                    // The same frame again, from its features (a new frame clears `a_valid`).
                    self.a.same_frame_next();
                }
                self.a.set_preset(req.preset.clone());
                if let Err(e) = frame.run(&mut self.a, &mut self.ra) {
                    self.a_valid = false;
                    return failed(e.to_string());
                }
                self.a_valid = true;
                Work::Full
            }
        };
        self.tracks.step(req.frame, &req.preset, &mut self.ra.hazards);

        if let Some(bp) = &req.b {
            let key = (req.frame, bp.clone());
            if self.b_key.as_ref() != Some(&key) {
                self.b.set_preset(bp.clone());
                if let Err(e) = frame.run(&mut self.b, &mut self.rb) {
                    return failed(format!("B: {e}"));
                }
                self.b_key = Some(key);
                self.b_shown = Some((Arc::new(binary_image(&self.rb.binary)), Arc::new(display_copy(&self.rb))));
            }
        }

        if self.truth.as_ref().is_none_or(|(i, _)| *i != req.frame) {
            let truth = truth_path(&req.source, req.frame).map(|p| load_truth(&p).map_err(|e| e.to_string()));
            self.truth = Some((req.frame, truth));
        }
        let truth = self.truth.as_ref().and_then(|(_, t)| t.clone());
        let score_of = |r: &FrameResult| truth.as_ref().and_then(|t| t.as_ref().ok()).and_then(|t| t.score_frame(r));

        let features_changed = work == Work::Full;
        // Each preview is turned into an image again only when its stage ran again: at 1024×768
        // an image is 3 MB and a few milliseconds, and a score cut redoes none of the maps.
        let redid = |stage: Reentry| match work {
            Work::Full => true,
            Work::From(r) => r <= stage,
            Work::Nothing => false,
        };
        let (early_saliency, early_histogram, early_binary) =
            early.map_or((None, None, None), |e| (e.saliency, e.histogram, Some(e.binary)));
        let equalise_changed = features_changed || self.equalise_shown != req.preset.equalise;
        self.equalise_shown = req.preset.equalise;
        let shown = Shown {
            generation: req.generation,
            frame: req.frame,
            name: frame.name.clone(),
            camera: frame.camera,
            input: new_frame.then(|| Arc::new(rgb_image(&frame.image.rgb))),
            truth_overlay: truth
                .as_ref()
                .and_then(|t| t.as_ref().ok())
                .filter(|_| new_frame)
                .map(|t| Arc::new(truth_image(t))),
            equalised: (equalise_changed
                && req.preset.equalise
                && crate::image::RgbSource::size(&self.ra.equalised) != (0, 0))
                .then(|| Arc::new(rgb_image(&self.ra.equalised))),
            features: features_changed
                .then(|| self.ra.features.iter().map(|m| (m.name.clone(), Arc::new(plane_image(&m.map)))).collect()),
            saliency: redid(Reentry::Combine)
                .then(|| early_saliency.unwrap_or_else(|| Arc::new(plane_image(&self.ra.saliency)))),
            histogram: redid(Reentry::Combine)
                .then(|| early_histogram.unwrap_or_else(|| histogram(self.ra.saliency.data()))),
            binary: redid(Reentry::Threshold)
                .then(|| early_binary.unwrap_or_else(|| Arc::new(binary_image(&self.ra.binary)))),
            disparity: (redid(Reentry::Depth) && !self.ra.disparity.is_empty())
                .then(|| Arc::new(disparity_image(&self.ra.disparity))),
            contrast: (redid(Reentry::Features) && !self.ra.instance_maps.contrast.is_empty())
                .then(|| Arc::new(contrast_image(&self.ra.instance_maps.contrast))),
            instances: (redid(Reentry::Score) && !self.ra.instance_ids.is_empty()).then(|| {
                let kept: Vec<bool> =
                    self.ra.blobs.iter().map(|b| b.status == crate::segment::BlobStatus::Kept).collect();
                Arc::new(instances_image(&self.ra.instance_ids, self.ra.width, self.ra.height, &kept))
            }),
            // The ground stage runs in a full run only.
            excluded: self
                .ra
                .excluded
                .as_ref()
                .filter(|_| features_changed)
                .map(|m| Arc::new(excluded_image(m.excluded(), self.ra.width, self.ra.height))),
            height: (features_changed && !self.ra.height_above_ground.is_empty())
                .then(|| Arc::new(height_image(&self.ra.height_above_ground, req.preset.ground.height_full_m as f32))),
            score: score_of(&self.ra),
            b: req.b.as_ref().zip(self.b_shown.as_ref()).map(|(_, (binary, result))| BSide {
                binary: Arc::clone(binary),
                result: Arc::clone(result),
                score: score_of(&self.rb),
            }),
            truth,
            tracks: self.tracks.view(),
            result: display_copy(&self.ra),
            work,
            all_maps: work == Work::Full,
            compute_ms: t.elapsed().as_secs_f64() * 1e3,
        };
        Answer::Shown(Box::new(shown))
    }
}

/// `p` on two threads for one frame ([`Pipeline::set_parallel`]): the worker computes one frame
/// at a time while the UI thread mostly waits, and the machine has at least two cores.
fn parallel(mut p: Pipeline) -> Pipeline {
    p.set_parallel(true);
    p
}

/// What the views read of `r`: all but the instance stage's working buffers (its contrast maps,
/// the instance-id map, the candidates' features and the saliency blobs before separation), the
/// equalised input and the working-resolution map. At 1024×768 those are 15-20 MB that the UI
/// never reads (its previews come as images), and copying them took milliseconds per answer.
fn display_copy(r: &FrameResult) -> FrameResult {
    FrameResult {
        width: r.width,
        height: r.height,
        is_grey: r.is_grey,
        features: r.features.clone(),
        saliency: r.saliency.clone(),
        threshold: r.threshold,
        binary: r.binary.clone(),
        blobs: r.blobs.clone(),
        ground: r.ground.clone(),
        height_above_ground: r.height_above_ground.clone(),
        excluded: r.excluded.clone(),
        disparity: r.disparity.clone(),
        disparity_source: r.disparity_source,
        matched_px: r.matched_px,
        world_from_camera: r.world_from_camera,
        hazards: r.hazards.clone(),
        timings: r.timings.clone(),
        ..FrameResult::default()
    }
}

/// The previews made beside the instance stage ([`crate::Pipeline::update_beside`]): the
/// saliency map's and its histogram when the change reached it, and the binary map's.
struct Early {
    saliency: Option<Arc<ColorImage>>,
    histogram: Option<Vec<u64>>,
    binary: Arc<ColorImage>,
}

/// Counts of `values` (in [0, 1]) in `HISTOGRAM_BINS` bins.
fn histogram(values: &[f32]) -> Vec<u64> {
    // The nearest bin, rounded by adding a half (the value is not negative): `f32::round` is a
    // call into libm per pixel. Neighbouring pixels of a smooth map fall in the same bin, so four
    // tables take turns, each count waiting on its own table's last.
    let top = (HISTOGRAM_BINS - 1) as f32;
    let bin = |v: f32| ((v.clamp(0.0, 1.0) * top + 0.5) as usize).min(HISTOGRAM_BINS - 1);
    let mut tables = [[0u64; HISTOGRAM_BINS]; 4];
    let mut quads = values.chunks_exact(4);
    for q in &mut quads {
        for (t, &v) in tables.iter_mut().zip(q) {
            t[bin(v)] += 1;
        }
    }
    for &v in quads.remainder() {
        tables[0][bin(v)] += 1;
    }
    (0..HISTOGRAM_BINS).map(|b| tables.iter().map(|t| t[b]).sum()).collect()
}

/// Tracking across the frames the user steps through: continued while they step forward one
/// frame at a time with the same parameters, started again at the current frame otherwise.
#[derive(Default)]
struct TrackState {
    tracker: Tracker,
    before: Tracker,
    preset: Option<Preset>,
    from: usize,
    last: Option<usize>,
    trails: HashMap<u64, Vec<(usize, [f32; 2])>>,
}

impl TrackState {
    fn step(&mut self, frame: usize, preset: &Preset, hazards: &mut [crate::hazard::Hazard]) {
        let same = self.preset.as_ref() == Some(preset);
        match self.last {
            Some(last) if same && frame == last => {
                self.tracker = self.before.clone();
                for t in self.trails.values_mut() {
                    t.retain(|(f, _)| *f != frame);
                }
            }
            Some(last) if same && frame == last + 1 => self.before = self.tracker.clone(),
            _ => {
                self.tracker = Tracker::new(preset.track.clone());
                self.before = self.tracker.clone();
                self.preset = Some(preset.clone());
                self.from = frame;
                self.trails.clear();
            }
        }
        self.tracker.update(hazards);
        for h in hazards.iter() {
            if let Some(id) = h.track_id {
                let [x, y, w, bh] = h.bbox;
                let c = [x as f32 + w as f32 / 2.0, y as f32 + bh as f32 / 2.0];
                self.trails.entry(id).or_default().push((frame, c));
            }
        }
        self.last = Some(frame);
    }

    fn view(&self) -> TrackView {
        let mut trails: Vec<(u64, Vec<[f32; 2]>)> =
            self.trails.iter().map(|(&id, t)| (id, t.iter().map(|(_, c)| *c).collect())).collect();
        trails.sort_by_key(|(id, _)| *id);
        TrackView { from: self.from, trails, stats: self.tracker.finish() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_histogram_counts_each_value_in_its_nearest_bin() {
        let top = (HISTOGRAM_BINS - 1) as f32;
        // Bin centres, values just either side of a half-bin edge, the ends, out-of-range and
        // NaN values: 73 in all, so the last falls outside the four-at-a-time loop.
        let mut values: Vec<f32> = (0..HISTOGRAM_BINS).map(|b| b as f32 / top).collect();
        values.extend([0.49 / top, 0.51 / top, 10.49 / top, 10.51 / top, -1.0, 2.0, f32::NAN, 1.0, 0.0]);
        assert_eq!(values.len() % 4, 1);
        let counts = histogram(&values);
        let mut expected = vec![0u64; HISTOGRAM_BINS];
        for &v in &values {
            let b = if v.is_nan() { 0 } else { (v.clamp(0.0, 1.0) * top).round() as usize };
            expected[b] += 1;
        }
        assert_eq!(counts, expected);
        assert_eq!(counts.iter().sum::<u64>(), values.len() as u64);
    }
}
