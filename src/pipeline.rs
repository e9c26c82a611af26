//! `Pipeline::run`: one frame through every stage, into a `FrameResult` that holds every
//! intermediate map, so the CLI, the workbench and the viewers read it and nobody recomputes.
//!
//! The stages can also be re-entered part way: `recombine` after a weight change reuses the
//! feature maps, `rethreshold` after a threshold or blob-limit change reuses the final map;
//! `update_beside` does either with a caller's work (the workbench's previews) on a second thread
//! beside the instance stage, and after `same_frame_next` a rerun of the same frame keeps the
//! instance stage's contrast maps when nothing they read changed.
//!
//! `run_stereo` adds the ground stage and matching where the candidates need depth (with the
//! ground stage's half-resolution map, not for boxes surely beyond the range rule, and over only
//! the disparities each window needs: `surely_beyond`, `disparities_needed`); `run_mono`
//! places one camera's candidates on the ground under the rover, and with the ground stage on
//! excludes the sky and far terrain by the mount's plane.

use std::sync::Arc;
use std::time::Instant;

use nalgebra::Isometry3;

use crate::ground::{
    GroundFit, GroundModel, MeasuredRock, exclusion_mask, fit_ground, height_map, keep_matched_within, measured_height,
    rock_extent, sample_points,
};
use crate::hazard::{Hazard, MonoCamera, in_world, localise, place_on_fitted_ground, place_on_ground};
use crate::image::resize::BilinearResizer;
use crate::image::{Plane, RgbBytes, RgbPlanes, RgbSource};
use crate::preprocess::mask::fill_masked;
use crate::preprocess::{Mask, equalise_rgb_into};
use crate::preset::Preset;
use crate::saliency::{FeatureMaps, IttiModel, ModelKind, RudinacModel, SaliencyModel, SpectralModel};
use crate::segment::{BinaryMap, Blob, BlobFinder, BlobStatus, InstanceFinder, threshold_into};
use crate::stereo::roi::windows_for_boxes;
use crate::stereo::{DisparityMap, DisparityMode, Grey8, Rig, Sgm};

/// Stage ids, as they appear in `timings_ms`.
pub mod stage {
    /// Per-channel histogram equalisation.
    pub const EQUALISE: &str = "equalise";
    /// Filling masked pixels before saliency.
    pub const MASK_FILL: &str = "mask_fill";
    /// The model's feature maps (resize to working size, transforms).
    pub const FEATURES: &str = "saliency_features";
    /// Weighted combination of the feature maps.
    pub const COMBINE: &str = "saliency_combine";
    /// Upsampling to full size, masking and normalisation.
    pub const UPSAMPLE: &str = "saliency_upsample";
    /// Otsu and the binary map.
    pub const THRESHOLD: &str = "threshold";
    /// Connected components and blob statistics.
    pub const BLOBS: &str = "blobs";
    /// The instance stage's full-resolution contrast maps.
    pub const INSTANCES_CONTRAST: &str = "instances_contrast";
    /// Hysteresis regions split into one candidate per rock, with outlines and features.
    pub const INSTANCES_SPLIT: &str = "instances_split";
    /// The learned candidate score and the score cut.
    pub const INSTANCES_SCORE: &str = "instances_score";
    /// Both images to 8-bit grey for matching.
    pub const GREY_PAIR: &str = "grey_pair";
    /// The ground stage's matching: the frame at half resolution (or the full-frame map).
    pub const GROUND_DISPARITY: &str = "ground_disparity";
    /// The ground surface fitted to the disparity.
    pub const GROUND_FIT: &str = "ground_fit";
    /// The height map and the pixels beyond the horizon.
    pub const GROUND_HEIGHT: &str = "ground_height";
    /// One camera with the ground stage on: the sky and far terrain from the mount's plane.
    pub const GROUND_HORIZON_MONO: &str = "ground_horizon_mono";
    /// Semi-global matching (regions of interest or the full frame), or reading a given map.
    pub const DISPARITY: &str = "disparity";
    /// Disparity at each blob, 3D position, size (measured heights with the ground), filters.
    pub const LOCALISE: &str = "localise";
}

/// The first stage a parameter change reaches: where the pipeline is re-entered after it, so a
/// weight change only recombines the cached feature maps and a threshold change only
/// re-thresholds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Reentry {
    /// From the start: the model, equalisation, masks or a model's own parameters.
    Features,
    /// Recombine the feature maps: a channel weight.
    Combine,
    /// Threshold and blobs again.
    Threshold,
    /// Candidates again from the cached contrast maps: an instance parameter.
    Instances,
    /// Scores and the score cut again: the score model or `min_score`.
    Score,
    /// Disparity and positions again: a stereo parameter.
    Depth,
    /// Positions and filters again: a hazard parameter.
    Localise,
}

impl Reentry {
    /// The earliest stage the change from `before` to `after` reaches; `None` when nothing the
    /// frame's detection depends on changed (tracking parameters act across frames).
    #[must_use]
    pub fn between(before: &Preset, after: &Preset) -> Option<Self> {
        let weights_of = |p: &Preset| {
            let mut q = p.clone();
            q.rudinac.w_i = 0.0;
            q.rudinac.w_rg = 0.0;
            q.rudinac.w_by = 0.0;
            q.itti = crate::saliency::IttiParams::default();
            q
        };
        let (b, a) = (weights_of(before), weights_of(after));
        let (bi, ai) = (&before.instances, &after.instances);
        let ground_of = |p: &Preset| {
            let mut g = p.ground.clone();
            g.height_weight = 0.0;
            g.seed_height_m = 0.0;
            g.grow_height_m = 0.0;
            g
        };
        let seeds_of = |p: &Preset| (p.ground.seed_height_m, p.ground.grow_height_m);
        let contrast_of = |i: &crate::segment::InstanceParams| (i.enabled, i.background_sigma, i.smooth_px);
        let candidates_of = |i: &crate::segment::InstanceParams| {
            let mut i = i.clone();
            i.min_score = 0.0;
            i.score = None;
            i
        };
        if (b.model, b.equalise, &b.masks, &b.spectral, &b.rudinac, &b.itti)
            != (a.model, a.equalise, &a.masks, &a.spectral, &a.rudinac, &a.itti)
            || contrast_of(bi) != contrast_of(ai)
            || ground_of(before) != ground_of(after)
        {
            Some(Self::Features)
        } else if before.rudinac != after.rudinac
            || before.itti != after.itti
            || before.ground.height_weight != after.ground.height_weight
        {
            Some(Self::Combine)
        } else if before.threshold != after.threshold || before.blobs != after.blobs {
            Some(Self::Threshold)
        } else if candidates_of(bi) != candidates_of(ai) || seeds_of(before) != seeds_of(after) {
            Some(Self::Instances)
        } else if bi != ai {
            Some(Self::Score)
        } else if before.stereo != after.stereo || before.hazard.max_range_m != after.hazard.max_range_m {
            // The range rule also decides which boxes are matched (`surely_beyond`).
            Some(Self::Depth)
        } else if before.hazard != after.hazard {
            Some(Self::Localise)
        } else {
            // Only the tracker's parameters (which act across frames) may differ here; anything
            // else, such as a section added later and not named above, recomputes from the start.
            let mut b = before.clone();
            b.track.clone_from(&after.track);
            b.version = after.version;
            (b != *after).then_some(Self::Features)
        }
    }
}

/// Where a frame's disparity came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DisparitySource {
    /// Matched around the kept blobs only.
    SgmRoi,
    /// Matched over the whole frame.
    SgmFull,
    /// Read from the sequence's `disparity/` folder.
    Precomputed,
}

/// The right image and geometry that make a frame stereo.
pub struct StereoInput<'a> {
    /// The rectified right image, the size of the left.
    pub right: &'a dyn RgbSource,
    /// The rig the pair was taken with.
    pub rig: &'a Rig,
    /// The rover's pose for this frame, when known.
    pub world_from_rover: Option<Isometry3<f64>>,
    /// A disparity map to use instead of matching.
    pub precomputed: Option<&'a DisparityMap>,
}

/// What the depth stages need between a run and a later re-threshold.
#[derive(Debug)]
struct StereoState {
    rig: Rig,
    world_from_camera: Option<Isometry3<f64>>,
    precomputed: bool,
    /// The full-frame map is made once per frame; blobs do not change it.
    /// The parameters the full-frame map was matched with, once it has been.
    full_done: Option<crate::stereo::StereoParams>,
    /// The ground stage matched this frame at half resolution (`Pipeline::ground_disp`).
    ground_half: bool,
}

/// How long each stage took on one frame, in milliseconds, in pipeline order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timings(pub Vec<(&'static str, f64)>);

impl Timings {
    fn set(&mut self, stage: &'static str, since: Instant) {
        self.set_ms(stage, since.elapsed().as_secs_f64() * 1e3);
    }

    fn set_ms(&mut self, stage: &'static str, ms: f64) {
        match self.0.iter_mut().find(|(s, _)| *s == stage) {
            Some(entry) => entry.1 = ms,
            None => self.0.push((stage, ms)),
        }
    }

    /// Sum of all stages.
    #[must_use]
    pub fn total_ms(&self) -> f64 {
        self.0.iter().map(|(_, ms)| ms).sum()
    }
}

/// Where [`Pipeline::detect`]'s saliency model reads the frame from.
#[derive(Clone, Copy)]
enum SaliencyInput {
    /// The frame with its masked pixels filled.
    Filled,
    /// The equalised frame.
    Equalised,
    /// The frame as it came.
    Raw,
}

/// Work to do with a frame's saliency and new binary maps beside the instance stage
/// ([`Pipeline::update_beside`]); the flag is true when the saliency map is new too.
pub type Beside<'a> = Box<dyn FnOnce(&Plane, &BinaryMap, bool) + Send + 'a>;

/// Everything the pipeline made from one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameResult {
    /// Frame width in pixels.
    pub width: usize,
    /// Frame height in pixels.
    pub height: usize,
    /// True when the frame had no colour, so colour channels fell back to intensity.
    pub is_grey: bool,
    /// The equalised input, 8 bits per channel (empty when equalisation is off).
    pub equalised: RgbBytes,
    /// The model's named feature maps at working resolution.
    pub features: FeatureMaps,
    /// The combined map at working resolution.
    pub working_map: Plane,
    /// The final saliency map at full resolution in [0, 1]; masked pixels are 0.
    pub saliency: Plane,
    /// The threshold applied to `saliency` (map units).
    pub threshold: f32,
    /// The binary map at full resolution.
    pub binary: BinaryMap,
    /// Every blob, kept or filtered, with its status: the saliency blobs, or with the instance
    /// stage on, its candidates (one per rock, full-resolution boxes and outlines).
    pub blobs: Vec<Blob>,
    /// With the instance stage on: the saliency map's own blobs, before separation.
    pub salient_blobs: Vec<Blob>,
    /// With the instance stage on: its full-resolution contrast maps.
    pub instance_maps: crate::segment::InstanceMaps,
    /// With the instance stage on: per pixel, the index + 1 in `blobs` of the candidate it
    /// belongs to (0: none), row-major; empty when the stage is off.
    pub instance_ids: Vec<u32>,
    /// With the instance stage on: each candidate's score features (parallel to `blobs`, in the
    /// order of `segment::score::FEATURE_NAMES`), what `cairn tune` learns the score from.
    pub candidate_features: Vec<Vec<f32>>,
    /// The ground found in this frame (status `off` without the ground stage or stereo).
    pub ground: GroundFit,
    /// With the ground stage: each pixel's height above the ground (m; NaN where unknown or
    /// excluded), from the ground stage's matching.
    pub height_above_ground: Plane,
    /// With the ground stage: this frame's mask, the preset's masks and the sky and far terrain
    /// beyond the ground's range (`None` without the stage, or when the ground was not found).
    pub excluded: Option<Arc<Mask>>,
    /// The left disparity (empty without stereo; outside the regions of interest invalid in
    /// ROI mode).
    pub disparity: DisparityMap,
    /// Where `disparity` came from (`None` without stereo).
    pub disparity_source: Option<DisparitySource>,
    /// Pixels matched, margins included (0 for a given map).
    pub matched_px: usize,
    /// The left camera's pose in the world, when the rig and the frame's pose give it.
    pub world_from_camera: Option<Isometry3<f64>>,
    /// One hazard per kept blob, placed in metres when the frame is stereo, with its verdict.
    pub hazards: Vec<Hazard>,
    /// Per-stage timings of the last (re)computation.
    pub timings: Timings,
}

impl FrameResult {
    /// The blobs that passed the filters.
    pub fn kept_blobs(&self) -> impl Iterator<Item = &Blob> {
        self.blobs.iter().filter(|b| b.status == crate::segment::BlobStatus::Kept)
    }
}

/// The three saliency models, each with its parameters, plans and buffers; the preset's `model`
/// says which one runs.
#[derive(Debug, Default)]
struct Models {
    spectral: SpectralModel,
    rudinac: RudinacModel,
    itti: IttiModel,
}

impl Models {
    fn get(&self, kind: ModelKind) -> &dyn SaliencyModel {
        match kind {
            ModelKind::SpectralResidual => &self.spectral,
            ModelKind::Rudinac => &self.rudinac,
            ModelKind::Itti => &self.itti,
        }
    }

    fn get_mut(&mut self, kind: ModelKind) -> &mut dyn SaliencyModel {
        match kind {
            ModelKind::SpectralResidual => &mut self.spectral,
            ModelKind::Rudinac => &mut self.rudinac,
            ModelKind::Itti => &mut self.itti,
        }
    }
}

/// The detector: a preset and the buffers and FFT plans its stages reuse from frame to frame.
#[derive(Debug)]
pub struct Pipeline {
    preset: Preset,
    models: Models,
    /// The rasterised masks for the current frame size, shared so stages can hold it cheaply.
    mask: Arc<Mask>,
    /// The rows lost to a damaged file in the current frame (masked from there down), and the
    /// value `mask` was made for.
    lost_from: Option<usize>,
    mask_lost_from: Option<usize>,
    upsample: BilinearResizer,
    blob_finder: BlobFinder,
    instance_finder: InstanceFinder,
    /// The saliency input with masked pixels filled, when masks are set.
    filled: RgbPlanes,
    sgm: Sgm,
    grey_left: Grey8,
    grey_right: Grey8,
    /// The ground stage's matcher and half-resolution pair and map.
    ground_sgm: Sgm,
    half_left: Grey8,
    half_right: Grey8,
    ground_disp: DisparityMap,
    stereo: Option<StereoState>,
    mono: Option<MonoCamera>,
    /// Runs the independent parts of one frame on two threads ([`Self::set_parallel`]).
    parallel: bool,
    /// Set by [`Self::same_frame_next`], taken by the next run.
    same_frame: bool,
    /// What the last run's contrast maps were made from, besides the frame.
    contrast_from: Option<ContrastFrom>,
}

/// What the instance stage's contrast maps depend on besides the frame: the parameters they read
/// and the mask (the preset's and the ground stage's).
#[derive(Clone, Debug, PartialEq)]
struct ContrastFrom {
    smooth_px: f32,
    background_sigma: f32,
    size: (usize, usize),
    excluded: Option<Vec<bool>>,
}

impl ContrastFrom {
    fn of(p: &crate::segment::InstanceParams, mask: Option<&Mask>, size: (usize, usize)) -> Self {
        Self {
            smooth_px: p.smooth_px,
            background_sigma: p.background_sigma,
            size,
            excluded: mask.map(|m| m.excluded().to_vec()),
        }
    }
}

impl Pipeline {
    /// A pipeline running `preset`.
    #[must_use]
    pub fn new(preset: Preset) -> Self {
        let mut p = Self {
            preset: Preset::default(),
            models: Models::default(),
            mask: Arc::default(),
            lost_from: None,
            mask_lost_from: None,
            upsample: BilinearResizer::default(),
            blob_finder: BlobFinder::default(),
            instance_finder: InstanceFinder::default(),
            filled: RgbPlanes::default(),
            sgm: Sgm::default(),
            grey_left: Grey8::default(),
            grey_right: Grey8::default(),
            ground_sgm: Sgm::default(),
            half_left: Grey8::default(),
            half_right: Grey8::default(),
            ground_disp: DisparityMap::default(),
            stereo: None,
            mono: None,
            parallel: false,
            same_frame: false,
            contrast_from: None,
        };
        p.set_preset(preset);
        p
    }

    /// The preset in use.
    #[must_use]
    pub fn preset(&self) -> &Preset {
        &self.preset
    }

    /// With `on`, a frame's independent parts run side by side on two threads: the instance
    /// stage's contrast maps and contrast regions on one, the saliency model, the threshold and
    /// the salient regions' split on the other. The results are the same; the contrast stage's
    /// timing then includes the contrast regions' split. For one frame at a time on a machine
    /// whose other cores would idle (the workbench); a batch runs a frame per thread instead, and
    /// `cairn bench` measures one thread. Off by default.
    pub fn set_parallel(&mut self, on: bool) {
        self.parallel = on;
    }

    /// Says that the next run is of the frame whose result it will write over, again: a change
    /// the re-entry points do not cover (equalisation, the model, its pyramid) reruns the frame,
    /// but the instance stage's contrast maps, which read the raw frame, are kept when their own
    /// parameters and the mask are unchanged (and with them the contrast regions). For the
    /// workbench, which knows when the frame is the same; the flag lasts one run.
    pub fn same_frame_next(&mut self) {
        self.same_frame = true;
    }

    /// Switches to another preset, keeping buffers and plans.
    pub fn set_preset(&mut self, preset: Preset) {
        if preset.masks != self.preset.masks {
            self.mask = Arc::default();
        }
        self.models.spectral.params = preset.spectral.clone();
        self.models.rudinac.params = preset.rudinac.clone();
        self.models.itti.params = preset.itti.clone();
        self.preset = preset;
    }

    /// The frame's mask: the ground stage's for this frame when it made one, else the preset's.
    fn mask_for(&mut self, frame: Option<&Arc<Mask>>, w: usize, h: usize) -> Option<Arc<Mask>> {
        if let Some(m) = frame.filter(|m| m.size() == (w, h)) {
            return Some(Arc::clone(m));
        }
        self.fixed_mask_for(w, h)
    }

    /// Masks the rows from `row` down in the frames that follow (a damaged file's lost rows), or
    /// nothing with `None`. They join the preset's masks as a fixed region.
    pub fn set_lost_rows(&mut self, row: Option<usize>) {
        self.lost_from = row;
    }

    /// The preset's own masks and a damaged file's lost rows, without what the ground stage
    /// excludes.
    fn fixed_mask_for(&mut self, w: usize, h: usize) -> Option<Arc<Mask>> {
        let lost = self.lost_from.filter(|&r| r < h);
        if self.preset.masks.is_empty() && lost.is_none() {
            return None;
        }
        if self.mask.size() != (w, h) || self.mask_lost_from != lost {
            let mut m = Mask::rasterise(&self.preset.masks, w, h);
            if let Some(r) = lost {
                let mut ex = m.excluded().to_vec();
                ex[r * w..].fill(true);
                m = Mask::from_excluded(w, h, ex).unwrap_or(m);
            }
            self.mask = Arc::new(m);
            self.mask_lost_from = lost;
        }
        Some(Arc::clone(&self.mask))
    }

    /// Runs every stage on a single image (no depth); the error says what in the preset does
    /// not fit the frame.
    pub fn run(&mut self, img: &dyn RgbSource, is_grey: bool, out: &mut FrameResult) -> Result<(), String> {
        self.forget_depth(out);
        self.detect(img, is_grey, out)
    }

    /// Forgets the previous frame's stereo, camera and ground.
    fn forget_depth(&mut self, out: &mut FrameResult) {
        self.stereo = None;
        self.mono = None;
        clear_ground(out);
        out.timings.0.clear();
        out.disparity.reset(0, 0);
        out.disparity_source = None;
        out.matched_px = 0;
        out.world_from_camera = None;
    }

    /// Runs every stage on a single image whose camera model and mount are known: the blobs are
    /// placed on the ground plane under the rover.
    pub fn run_mono(
        &mut self,
        img: &dyn RgbSource,
        is_grey: bool,
        camera: &MonoCamera,
        out: &mut FrameResult,
    ) -> Result<(), String> {
        self.forget_depth(out);
        let gp = &self.preset.ground;
        if gp.enabled && gp.exclude_beyond_m > 0.0 {
            // No disparity to fit a ground to: the mount's plane says where the sky and the far
            // terrain are, as the fitted ground does on a stereo frame.
            let t = Instant::now();
            let (w, h) = img.size();
            let mut ex = camera.beyond(w, h, gp.exclude_beyond_m);
            exclude_also(&mut ex, self.fixed_mask_for(w, h).as_deref());
            out.excluded = Mask::from_excluded(w, h, ex).map(Arc::new);
            out.timings.set(stage::GROUND_HORIZON_MONO, t);
        }
        self.detect(img, is_grey, out)?;
        self.mono = Some(camera.clone());
        out.world_from_camera = camera.world_from_rover.map(|wr| {
            wr * nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::from(camera.model.c),
                nalgebra::UnitQuaternion::from_rotation_matrix(&camera.model.rotation()),
            )
        });
        self.relocalise(out);
        Ok(())
    }

    /// Runs every stage on a stereo frame: detection on the left image, then disparity where
    /// the blobs need it (or everywhere, or from the given map) and their positions in metres.
    pub fn run_stereo(
        &mut self,
        left: &dyn RgbSource,
        is_grey: bool,
        stereo: &StereoInput<'_>,
        out: &mut FrameResult,
    ) -> Result<(), String> {
        let (w, h) = left.size();
        let (rw, rh) = stereo.right.size();
        if (rw, rh) != (w, h) {
            return Err(format!("the right image is {rw}x{rh} but the left is {w}x{h}"));
        }
        stereo.rig.check_size(w, h)?;
        out.timings.0.clear();
        out.matched_px = 0;
        let precomputed = if let Some(d) = stereo.precomputed {
            if (d.width(), d.height()) != (w, h) {
                return Err(format!("the disparity map is {}x{} but the images are {w}x{h}", d.width(), d.height()));
            }
            out.disparity.clone_from(d);
            out.disparity_source = Some(DisparitySource::Precomputed);
            true
        } else {
            let t = Instant::now();
            self.grey_left.set_from(left);
            self.grey_right.set_from(stereo.right);
            out.timings.set(stage::GREY_PAIR, t);
            out.disparity.reset(w, h);
            false
        };
        out.world_from_camera = stereo.world_from_rover.zip(stereo.rig.rover_from_camera).map(|(wr, rc)| wr * rc);
        self.stereo = Some(StereoState {
            rig: stereo.rig.clone(),
            world_from_camera: out.world_from_camera,
            precomputed,
            full_done: None,
            ground_half: false,
        });
        clear_ground(out);
        if self.preset.ground.enabled {
            self.ground_stage(stereo.rig, precomputed, out);
        }
        self.detect(left, is_grey, out)
    }

    /// The ground stage: matching for the ground (half resolution over the frame, or the
    /// full-frame map), the fit, the height map, and this frame's mask (the preset's masks and
    /// the pixels beyond the ground's range).
    fn ground_stage(&mut self, rig: &Rig, precomputed: bool, out: &mut FrameResult) {
        let gp = self.preset.ground.clone();
        let (w, h) = (rig.width as usize, rig.height as usize);
        let fixed = self.fixed_mask_for(w, h);
        let t = Instant::now();
        let scale = if precomputed {
            1
        } else if gp.half_resolution && self.preset.stereo.mode != DisparityMode::Full {
            self.half_left.set_half_of(&self.grey_left);
            self.half_right.set_half_of(&self.grey_right);
            let mut p = self.preset.stereo.clone();
            p.num_disparities = (p.num_disparities / 2).next_multiple_of(16).max(16);
            p.lr_max_diff_px = p.lr_max_diff_px.min(p.num_disparities);
            self.ground_sgm.full(&self.half_left, &self.half_right, &p, &mut self.ground_disp);
            2
        } else {
            // The full frame at full resolution: the map the depth stage makes in full mode (made
            // once here and reused there), or asked for by `half_resolution: false`.
            let p = self.preset.stereo.clone();
            let stats = self.sgm.full(&self.grey_left, &self.grey_right, &p, &mut out.disparity);
            out.matched_px = stats.matched_px;
            out.disparity_source = Some(DisparitySource::SgmFull);
            if let Some(st) = &mut self.stereo {
                st.full_done = Some(p);
            }
            1
        };
        out.timings.set(stage::GROUND_DISPARITY, t);
        if let Some(st) = &mut self.stereo {
            st.ground_half = scale == 2;
        }
        let disp = if scale == 2 { &self.ground_disp } else { &out.disparity };

        let t = Instant::now();
        let prior = rig.rover_from_camera.as_ref().map(GroundModel::from_mount);
        let up = prior.as_ref().map_or(-nalgebra::Vector3::y(), |p| p.normal);
        let points = sample_points(disp, scale, rig, &up, &gp);
        out.ground = fit_ground(&points, prior.as_ref(), &gp, rig);
        out.timings.set(stage::GROUND_FIT, t);

        let t = Instant::now();
        if let Some(model) = out.ground.model.clone() {
            height_map(disp, scale, rig, &model, w, h, &mut out.height_above_ground);
            if gp.exclude_beyond_m > 0.0 {
                let mut ex = exclusion_mask(&model, rig, w, h, gp.exclude_beyond_m);
                keep_matched_within(&mut ex, disp, scale, rig, gp.exclude_beyond_m);
                exclude_also(&mut ex, fixed.as_deref());
                for (v, &e) in out.height_above_ground.data_mut().iter_mut().zip(&ex) {
                    if e {
                        *v = f32::NAN;
                    }
                }
                out.excluded = Mask::from_excluded(w, h, ex).map(Arc::new);
            }
        }
        out.timings.set(stage::GROUND_HEIGHT, t);
    }

    fn detect(&mut self, img: &dyn RgbSource, is_grey: bool, out: &mut FrameResult) -> Result<(), String> {
        let (w, h) = img.size();
        if w == 0 || h == 0 {
            return Err("image has no pixels".into());
        }
        out.width = w;
        out.height = h;
        out.is_grey = is_grey;

        let t = Instant::now();
        let mask = self.mask_for(out.excluded.as_ref(), w, h);
        // The contrast maps of the same frame, from the same parameters and mask, are kept.
        let same_frame = std::mem::take(&mut self.same_frame);
        let keep_contrast = if self.preset.instances.enabled {
            let from = ContrastFrom::of(&self.preset.instances, mask.as_deref(), (w, h));
            let maps = &out.instance_maps.contrast;
            let keep =
                same_frame && self.contrast_from.as_ref() == Some(&from) && (maps.width(), maps.height()) == (w, h);
            self.contrast_from = Some(from);
            keep
        } else {
            self.contrast_from = None;
            false
        };
        if self.preset.equalise {
            equalise_rgb_into(img, mask.as_deref(), &mut out.equalised);
            out.timings.set(stage::EQUALISE, t);
        } else {
            out.equalised.reshape(0, 0);
        }
        let mut src: &dyn RgbSource = if self.preset.equalise { &out.equalised } else { img };
        // The sky and far terrain the ground stage excludes are filled like a fixed mask, or
        // with `fill_excluded: false` only zeroed after saliency: filling a third of the frame
        // costs more than the rest of detection (README, Results).
        let fill = if out.excluded.is_some() && !self.preset.ground.fill_excluded {
            self.fixed_mask_for(w, h)
        } else {
            mask.clone()
        };
        if let Some(m) = &fill {
            let t = Instant::now();
            fill_masked(src, m, &mut self.filled);
            src = &self.filled;
            out.timings.set(stage::MASK_FILL, t);
        }

        if self.parallel && self.preset.instances.enabled {
            let from = if fill.is_some() {
                SaliencyInput::Filled
            } else if self.preset.equalise {
                SaliencyInput::Equalised
            } else {
                SaliencyInput::Raw
            };
            return self.detect_parallel(img, from, is_grey, mask.as_deref(), keep_contrast, out);
        }
        let t = Instant::now();
        self.models.get_mut(self.preset.model).features(src, is_grey, &mut out.features)?;
        out.timings.set(stage::FEATURES, t);
        if self.preset.instances.enabled {
            // The raw image, not the equalised one: equalisation turns the sand's texture into
            // contrast (README, Results).
            let t = Instant::now();
            if !keep_contrast {
                self.instance_finder.contrast(img, &self.preset.instances, mask.as_deref(), &mut out.instance_maps);
            }
            out.timings.set(stage::INSTANCES_CONTRAST, t);
        } else {
            out.instance_maps = crate::segment::InstanceMaps::default();
        }
        self.recombine(out);
        Ok(())
    }

    /// [`Self::detect`]'s stages from the features on, with the instance stage on, on two
    /// threads ([`Self::set_parallel`]): the contrast maps and regions on one, the saliency
    /// model, its threshold and the salient regions' split on the other; then the candidates.
    fn detect_parallel(
        &mut self,
        img: &dyn RgbSource,
        from: SaliencyInput,
        is_grey: bool,
        mask: Option<&Mask>,
        keep_contrast: bool,
        out: &mut FrameResult,
    ) -> Result<(), String> {
        // The contrast side owns the finder and the maps while it works.
        let mut finder = std::mem::take(&mut self.instance_finder);
        let mut maps = std::mem::take(&mut out.instance_maps);
        let params = self.preset.instances.clone();
        let (features, salient, contrast_ms) = std::thread::scope(|scope| {
            let contrast = scope.spawn(|| {
                let t = Instant::now();
                if !keep_contrast {
                    finder.contrast(img, &params, mask, &mut maps);
                }
                finder.split_contrast_regions(&maps, &params);
                t.elapsed().as_secs_f64() * 1e3
            });
            let t = Instant::now();
            let src: &dyn RgbSource = match from {
                SaliencyInput::Filled => &self.filled,
                SaliencyInput::Equalised => &out.equalised,
                SaliencyInput::Raw => img,
            };
            let features = self.models.get_mut(self.preset.model).features(src, is_grey, &mut out.features);
            out.timings.set(stage::FEATURES, t);
            // In the order a run on one thread lists it; its time is known after the join.
            out.timings.set_ms(stage::INSTANCES_CONTRAST, 0.0);
            let salient = features.is_ok().then(|| {
                self.combine_stage(out);
                self.threshold_stage(out);
                crate::segment::instances::takes_salient_split(&params)
                    .then(|| crate::segment::instances::salient_regions(&out.binary, &params))
            });
            let contrast_ms = contrast.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
            (features, salient.flatten(), contrast_ms)
        });
        self.instance_finder = finder;
        out.instance_maps = maps;
        out.timings.set_ms(stage::INSTANCES_CONTRAST, contrast_ms);
        features?;
        // Offered only where the next call of the finder is this frame's candidates.
        if let Some(basins) = salient.filter(|_| !out.instance_maps.contrast.is_empty()) {
            self.instance_finder.offer_salient_split(basins);
        }
        self.reinstance(out);
        Ok(())
    }

    /// Recomputes from the feature maps on: after a weight change.
    pub fn recombine(&mut self, out: &mut FrameResult) {
        self.combine_stage(out);
        self.rethreshold(out);
    }

    /// The saliency map from the feature maps: combined, upsampled, the height channel added.
    fn combine_stage(&mut self, out: &mut FrameResult) {
        let t = Instant::now();
        self.models.get(self.preset.model).combine(&out.features, &mut out.working_map);
        out.timings.set(stage::COMBINE, t);

        let t = Instant::now();
        let (w, h) = (out.width, out.height);
        let src = (out.working_map.width(), out.working_map.height());
        if !self.upsample.fits(src, (w, h)) {
            self.upsample = BilinearResizer::new(src.0, src.1, w, h);
        }
        self.upsample.resize(&out.working_map, &mut out.saliency);
        let gp = self.preset.ground.clone();
        if gp.enabled
            && gp.height_weight > 0.0
            && out.height_above_ground.width() == w
            && out.height_above_ground.height() == h
        {
            // The height channel: height over `height_full_m`, clamped to [0, 1], weighted
            // beside the saliency map.
            let (wg, full) = (gp.height_weight, gp.height_full_m as f32);
            for (s, &hv) in out.saliency.data_mut().iter_mut().zip(out.height_above_ground.data()) {
                let g = if hv.is_finite() { (hv / full).clamp(0.0, 1.0) } else { 0.0 };
                *s = (*s + wg * g) / (1.0 + wg);
            }
        }
        match self.mask_for(out.excluded.as_ref(), w, h) {
            Some(mask) => normalise_outside_mask(&mut out.saliency, &mask),
            None if gp.enabled && gp.height_weight > 0.0 => {
                let (lo, hi) = out
                    .saliency
                    .data()
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
                crate::image::plane_normalise_with(out.saliency.data_mut(), lo, hi);
            }
            None => {}
        }
        out.timings.set(stage::UPSAMPLE, t);
    }

    /// Recomputes the binary map and blobs: after a threshold or blob-limit change.
    pub fn rethreshold(&mut self, out: &mut FrameResult) {
        self.rethreshold_beside(out, None, false);
    }

    /// [`Self::rethreshold`], with `beside` ([`Self::reinstance_beside`]); `saliency_new` says the
    /// saliency map was combined again first.
    fn rethreshold_beside(&mut self, out: &mut FrameResult, beside: Option<Beside<'_>>, saliency_new: bool) {
        self.threshold_stage(out);
        self.reinstance_beside(out, beside.map(|f| (f, saliency_new)));
    }

    /// The binary map and the saliency blobs.
    fn threshold_stage(&mut self, out: &mut FrameResult) {
        let t = Instant::now();
        let (w, h) = (out.width, out.height);
        let mode = self.preset.threshold;
        let mask = self.mask_for(out.excluded.as_ref(), w, h);
        out.threshold = threshold_into(&out.saliency, mode, mask.as_deref(), &mut out.binary);
        out.timings.set(stage::THRESHOLD, t);

        let t = Instant::now();
        self.blob_finder.find(&out.binary, &out.saliency, &self.preset.blobs, &mut out.blobs);
        out.timings.set(stage::BLOBS, t);
        if self.preset.instances.enabled {
            out.salient_blobs = std::mem::take(&mut out.blobs);
        } else {
            out.salient_blobs.clear();
        }
    }

    /// Recomputes the candidates from the cached contrast maps: after an instance parameter
    /// changed (or the saliency blobs, which gate them under `SearchRegion::Salient`).
    pub fn reinstance(&mut self, out: &mut FrameResult) {
        self.reinstance_beside(out, None);
    }

    /// [`Self::reinstance`], with `beside` given the saliency and binary maps (and its flag);
    /// with two threads ([`Self::set_parallel`]) it runs on the second while the candidates are
    /// made.
    fn reinstance_beside(&mut self, out: &mut FrameResult, beside: Option<(Beside<'_>, bool)>) {
        let params = &self.preset.instances;
        if !params.enabled || out.instance_maps.contrast.is_empty() {
            if let Some((f, new)) = beside {
                f(&out.saliency, &out.binary, new);
            }
            out.instance_ids.clear();
            out.candidate_features.clear();
            self.redepth(out);
            return;
        }
        let t = Instant::now();
        let height = (self.preset.ground.enabled && !out.height_above_ground.is_empty()).then_some(
            crate::segment::HeightRegions {
                map: &out.height_above_ground,
                seed_m: self.preset.ground.seed_height_m as f32,
                grow_m: self.preset.ground.grow_height_m as f32,
            },
        );
        let finder = &mut self.instance_finder;
        let (maps, saliency, binary, ids) = (&out.instance_maps, &out.saliency, &out.binary, &mut out.instance_ids);
        let candidates = match beside {
            Some((f, new)) if self.parallel => std::thread::scope(|s| {
                s.spawn(move || f(saliency, binary, new));
                finder.candidates(maps, saliency, binary, height, params, ids)
            }),
            beside => {
                if let Some((f, new)) = beside {
                    f(saliency, binary, new);
                }
                finder.candidates(maps, saliency, binary, height, params, ids)
            }
        };
        out.candidate_features = candidates.iter().map(|c| c.features.clone()).collect();
        out.blobs = candidates
            .into_iter()
            .map(|c| {
                let [x, y, w, h] = c.bbox;
                Blob {
                    bbox: c.bbox,
                    centre_px: [x as f32 + (w as f32 - 1.0) / 2.0, y as f32 + (h as f32 - 1.0) / 2.0],
                    centroid_px: c.centroid_px,
                    area_px: c.area_px,
                    saliency: c.saliency,
                    status: BlobStatus::Kept,
                    score: None,
                    outline: c.outline,
                }
            })
            .collect();
        out.timings.set(stage::INSTANCES_SPLIT, t);
        self.rescore(out);
    }

    /// Scores the candidates again and applies the score cut: after the model or `min_score`
    /// changed.
    pub fn rescore(&mut self, out: &mut FrameResult) {
        let params = &self.preset.instances;
        if params.enabled && !out.instance_ids.is_empty() {
            let t = Instant::now();
            let scores = params.score.as_ref().map(|m| m.scores(out.candidate_features.iter().map(Vec::as_slice)));
            for (k, b) in out.blobs.iter_mut().take(out.candidate_features.len()).enumerate() {
                b.score = scores.as_ref().and_then(|s| s.get(k).copied());
                b.status = match b.score {
                    Some(s) if s < params.min_score => BlobStatus::LowScore,
                    _ => BlobStatus::Kept,
                };
            }
            out.timings.set(stage::INSTANCES_SCORE, t);
        }
        self.redepth(out);
    }

    /// Recomputes the disparity the blobs need and their positions: after the blobs changed.
    pub fn redepth(&mut self, out: &mut FrameResult) {
        if let Some(st) = &mut self.stereo
            && !st.precomputed
        {
            let p = &self.preset.stereo;
            let t = Instant::now();
            match p.mode {
                DisparityMode::Full if st.full_done.as_ref() == Some(p) => {}
                DisparityMode::Full => {
                    let stats = self.sgm.full(&self.grey_left, &self.grey_right, p, &mut out.disparity);
                    out.matched_px = stats.matched_px;
                    out.disparity_source = Some(DisparitySource::SgmFull);
                    st.full_done = Some(p.clone());
                }
                DisparityMode::Roi => {
                    // A box whose nearest half-resolution disparity already puts it well beyond
                    // the range rule is not matched again: the fitted ground places it, and it is
                    // filtered `too_far` all the same (a third to a half of a hazard camera's
                    // candidates lie between the range rule and the far exclusion).
                    let half = (st.ground_half && out.ground.model.is_some()).then_some(&self.ground_disp);
                    let far = self.preset.hazard.max_range_m * FAR_SKIP_MARGIN;
                    let boxes: Vec<[u32; 4]> = out
                        .kept_blobs()
                        .map(|b| b.bbox)
                        .filter(|&b| !half.is_some_and(|d| surely_beyond(d, b, &st.rig, far)))
                        .collect();
                    let windows = windows_for_boxes(
                        &boxes,
                        out.width,
                        out.height,
                        p.roi_margin_px as usize,
                        p.num_disparities as usize,
                    );
                    // Where the half-resolution map shows a window's scene to be far, it is searched
                    // over fewer disparities.
                    let searched: Vec<u32> = half
                        .map_or_else(Vec::new, |d| windows.iter().map(|w| disparities_needed(d, w.crop, p)).collect());
                    let stats = self.sgm.windows_searching(
                        &self.grey_left,
                        &self.grey_right,
                        p,
                        &windows,
                        &searched,
                        &mut out.disparity,
                    );
                    out.matched_px = stats.matched_px;
                    out.disparity_source = Some(DisparitySource::SgmRoi);
                }
            }
            out.timings.set(stage::DISPARITY, t);
        }
        self.relocalise(out);
    }

    /// Switches to `preset` and redoes the frame in `out` from the first stage the change
    /// reaches, which it returns (`None`: nothing to redo). At [`Reentry::Features`] nothing is
    /// redone: the caller runs the frame again.
    pub fn update(&mut self, preset: Preset, out: &mut FrameResult) -> Option<Reentry> {
        self.update_beside(preset, out, None)
    }

    /// [`Self::update`], and when the change reaches the saliency or binary map, `beside` given
    /// the new maps; with two threads ([`Self::set_parallel`]) it runs on the second while the
    /// candidates are made. The workbench turns the maps into its previews there.
    pub fn update_beside(
        &mut self,
        preset: Preset,
        out: &mut FrameResult,
        beside: Option<Beside<'_>>,
    ) -> Option<Reentry> {
        let reentry = Reentry::between(&self.preset, &preset);
        self.set_preset(preset);
        match reentry {
            Some(Reentry::Features) | None => {}
            Some(Reentry::Combine) => {
                self.combine_stage(out);
                self.rethreshold_beside(out, beside, true);
            }
            Some(Reentry::Threshold) => self.rethreshold_beside(out, beside, false),
            Some(Reentry::Instances) => self.reinstance(out),
            Some(Reentry::Score) => self.rescore(out),
            Some(Reentry::Depth) => self.redepth(out),
            Some(Reentry::Localise) => self.relocalise(out),
        }
        reentry
    }

    /// Places the kept blobs again: after a change of the hazard parameters.
    pub fn relocalise(&mut self, out: &mut FrameResult) {
        let t = Instant::now();
        let stereo = self.stereo.as_ref().map(|st| (&out.disparity, &st.rig));
        let wfc = self.stereo.as_ref().and_then(|st| st.world_from_camera);
        let params = &self.preset.hazard;
        let mono = if self.stereo.is_none() { self.mono.as_ref() } else { None };
        let mut hazards: Vec<Hazard> = out
            .blobs
            .iter()
            .enumerate()
            .filter(|(_, b)| b.status == crate::segment::BlobStatus::Kept)
            .map(|(i, b)| match mono {
                Some(cam) => place_on_ground(i, b, cam, params),
                None => localise(i, b, stereo, params, wfc.as_ref()),
            })
            .collect();
        if let (Some((disp, rig)), Some(model)) = (stereo, out.ground.model.as_ref()) {
            for hz in &mut hazards {
                if hz.depth_source == crate::hazard::DepthSource::Invalid {
                    // No disparity on it (the strip at the left edge the right camera does not
                    // see, a textureless face): the fitted ground places it, as one camera's
                    // ground plane does.
                    place_on_fitted_ground(hz, rig, model, wfc.as_ref(), params);
                } else if hz.position_cam_m.is_some() {
                    let blob = out.blobs[hz.blob].bbox;
                    measure_on_ground(
                        hz,
                        blob,
                        &out.instance_ids,
                        out.width,
                        disp,
                        rig,
                        model,
                        wfc.as_ref(),
                        &self.preset,
                    );
                }
            }
        }
        for hz in &mut hazards {
            hz.widen_if_cut(out.width as u32, params);
        }
        out.hazards = hazards;
        if self.stereo.is_some() || self.mono.is_some() {
            out.timings.set(stage::LOCALISE, t);
        }
    }
}

/// How far beyond the range rule a box's nearest half-resolution depth must lie for the box not
/// to be matched at full resolution, and the share of its nearest half-resolution disparity a
/// window's search keeps to spare: half-resolution disparities are a pixel coarser, and a rock's
/// nearest face is nearer than the ground behind it.
const FAR_SKIP_MARGIN: f64 = 1.25;

/// Over the half-resolution pixels of `r` (full-resolution pixels) that lie in `half`: how many
/// there are, how many are valid, and the largest valid disparity (the nearest point; 0 if none).
fn nearest_at_half(half: &DisparityMap, r: crate::stereo::Rect) -> (usize, usize, f32) {
    let xs = r.x0 / 2..r.x1.div_ceil(2).min(half.width());
    let ys = r.y0 / 2..r.y1.div_ceil(2).min(half.height());
    let total = xs.len() * ys.len();
    let (valid, nearest) = ys
        .flat_map(|y| xs.clone().map(move |x| (x, y)))
        .filter_map(|(x, y)| half.get(x, y))
        .fold((0usize, 0.0f32), |(n, m), d| (n + 1, m.max(d)));
    (total, valid, nearest)
}

/// Whether every valid disparity of the half-resolution map `half` in the middle half of `bbox`
/// (full-resolution pixels) puts it at a depth beyond `depth_m`. False where fewer than a quarter
/// of those pixels are valid (a textureless rock's face unmatched, a few far pixels beside it).
fn surely_beyond(half: &DisparityMap, bbox: [u32; 4], rig: &Rig, depth_m: f64) -> bool {
    let (total, valid, nearest) = nearest_at_half(half, crate::stereo::roi::middle_half(bbox));
    4 * valid >= total && valid > 0 && rig.depth(2.0 * f64::from(nearest)).is_none_or(|z| z > depth_m)
}

/// The disparities a matching window needs (a multiple of 32, the wide kernels' lanes), from the
/// nearest valid disparity of the half-resolution map `half` over its crop with a quarter
/// ([`FAR_SKIP_MARGIN`]) and 4 px to spare; `p.num_disparities` where that is no fewer, where the
/// crop reaches into the strip at the left edge (the search there is cut short by the edge, and
/// the evidence rule reads the full strip), or where under half the crop's half-resolution pixels
/// are valid.
fn disparities_needed(half: &DisparityMap, crop: crate::stereo::Rect, p: &crate::stereo::StereoParams) -> u32 {
    let full = p.num_disparities;
    if crop.x0 + 1 < full as usize {
        return full;
    }
    let (total, valid, nearest) = nearest_at_half(half, crop);
    if 2 * valid < total {
        return full;
    }
    let need = (2.0 * f64::from(nearest) * FAR_SKIP_MARGIN + 4.0).ceil() as u32;
    need.div_ceil(32).saturating_mul(32).min(full)
}

/// Measures a placed hazard on the ground model: its height and centre from the full-resolution
/// points on its own pixels (its candidate's with the instance stage, else its `blob` box), and
/// with `ground.extent_share` the whole rock's box when it is narrower than its height says.
#[allow(clippy::too_many_arguments)]
fn measure_on_ground(
    hz: &mut Hazard,
    blob: [u32; 4],
    ids: &[u32],
    frame_w: usize,
    disp: &DisparityMap,
    rig: &Rig,
    model: &GroundModel,
    world_from_camera: Option<&Isometry3<f64>>,
    preset: &Preset,
) {
    let [x, y, bw, bh] = blob.map(|v| v as usize);
    let own = hz.blob as u32 + 1;
    let pixels: Vec<(usize, usize)> = (y..y + bh)
        .flat_map(move |v| (x..x + bw).map(move |u| (u, v)))
        .filter(|&(u, v)| ids.is_empty() || ids[v * frame_w + u] == own)
        .collect();
    let Some(rock) = measured_height(disp, rig, model, pixels.iter().copied()) else { return };
    let other = |u: usize, v: usize| ids.get(v * frame_w + u).is_some_and(|&id| id != 0 && id != own);
    if let Some(b) = grown_extent(hz, &rock, &pixels, other, disp, rig, model, preset) {
        hz.bbox = b;
        hz.diameter_m = Some(f64::from(b[2]) * rock.top.z.max(1e-6) / rig.fx);
    }
    // A rock higher than it is wide is a mismatch more often than a rock.
    let cap = hz.diameter_m.unwrap_or(f64::INFINITY);
    let centre = rock.centre(model);
    let world = in_world(world_from_camera, &centre);
    hz.set_measured(rock.height_m.min(cap), [centre.x, centre.y, centre.z], world, &preset.hazard);
}

/// The whole rock's box, when `ground.extent_share` is on and the hazard is higher than the
/// smallest rock that counts and than a rock of its width would be (its candidate is part of a
/// rock: its lit face, its shadowed side): what stands that share of its height up around it,
/// never over another candidate (`other`), less the census radius on each side (matching fattens
/// a foreground by about that). `None` unless that is wider than the box it has.
#[allow(clippy::too_many_arguments)]
fn grown_extent(
    hz: &Hazard,
    rock: &MeasuredRock,
    pixels: &[(usize, usize)],
    other: impl Fn(usize, usize) -> bool,
    disp: &DisparityMap,
    rig: &Rig,
    model: &GroundModel,
    preset: &Preset,
) -> Option<[u32; 4]> {
    let (gp, params) = (&preset.ground, &preset.hazard);
    let narrow = rock.height_m >= params.height_ratio * params.min_diameter_m
        && hz.diameter_m.is_some_and(|d| rock.height_m > params.height_ratio * d);
    if !(gp.extent_share > 0.0 && rock.height_m > 0.0 && narrow) {
        return None;
    }
    let min_h = (gp.extent_share * rock.height_m).max(gp.grow_height_m);
    let (rx, ry) = preset.stereo.census.radii();
    rock_extent(disp, rig, model, pixels, hz.bbox, min_h, other)
        .map(|b| shrink(b, rx as u32, ry as u32))
        .filter(|b| b[2] > hz.bbox[2])
}

/// `b` shrunk by `rx` on the left and right and `ry` at the top and bottom, keeping a pixel.
fn shrink([x, y, w, h]: [u32; 4], rx: u32, ry: u32) -> [u32; 4] {
    let (dx, dy) = (rx.min(w.saturating_sub(1) / 2), ry.min(h.saturating_sub(1) / 2));
    [x + dx, y + dy, w - 2 * dx, h - 2 * dy]
}

/// Adds the pixels `fixed` excludes (the preset's masks, a damaged file's lost rows) to `ex`.
fn exclude_also(ex: &mut [bool], fixed: Option<&Mask>) {
    if let Some(fixed) = fixed {
        for (e, &f) in ex.iter_mut().zip(fixed.excluded()) {
            *e |= f;
        }
    }
}

/// Forgets the previous frame's ground: status off, no height map, no frame mask.
fn clear_ground(out: &mut FrameResult) {
    out.ground = GroundFit::default();
    out.height_above_ground.reshape(0, 0);
    out.excluded = None;
}

/// Rescales the map to [0, 1] over the pixels outside the mask and zeroes the masked ones, so
/// the rover's own equipment neither sets the range nor becomes salient.
fn normalise_outside_mask(map: &mut Plane, mask: &Mask) {
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for (&v, &ex) in map.data().iter().zip(mask.excluded()) {
        if !ex {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        map.data_mut().fill(0.0);
        return;
    }
    crate::image::plane_normalise_with(map.data_mut(), lo, hi);
    for (v, &ex) in map.data_mut().iter_mut().zip(mask.excluded()) {
        if ex {
            *v = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::Region;

    #[test]
    fn a_box_is_surely_beyond_only_when_its_nearest_half_resolution_depth_is() {
        // f·B = 60 px·m: a full-resolution disparity of 10 px is 6 m, so 5 px at half resolution.
        let rig = Rig::pinhole(64, 48, 500.0, 31.5, 23.5, 0.12);
        let mut half = DisparityMap::new(32, 24);
        let bbox = [8, 8, 16, 16]; // middle half: x, y 12..20, half-resolution 6..10
        assert!(!surely_beyond(&half, bbox, &rig, 5.0), "no valid disparity: matched");
        for y in 6..10 {
            half.row_mut(y)[6..10].fill(5.0);
        }
        assert!(surely_beyond(&half, bbox, &rig, 5.0));
        assert!(!surely_beyond(&half, bbox, &rig, 6.5));
        // One nearer pixel (a rock's face at 4 m) keeps the box.
        half.row_mut(8)[7] = 7.5;
        assert!(!surely_beyond(&half, bbox, &rig, 5.0));
        // Disparities outside the middle half do not count.
        half.row_mut(8)[7] = 5.0;
        half.row_mut(2)[2] = 30.0;
        assert!(surely_beyond(&half, bbox, &rig, 5.0));
        // Three valid pixels of sixteen (a face left unmatched) are too few to judge by.
        for y in 6..10 {
            half.row_mut(y)[6..10].fill(f32::NAN);
        }
        half.row_mut(7)[6..9].fill(5.0);
        assert!(!surely_beyond(&half, bbox, &rig, 5.0));
        half.row_mut(8)[6] = 5.0;
        assert!(surely_beyond(&half, bbox, &rig, 5.0), "four of sixteen");
    }

    #[test]
    fn a_window_needs_the_disparities_of_its_nearest_half_resolution_point() {
        let p = crate::stereo::StereoParams::default(); // 64
        let mut half = DisparityMap::new(160, 120);
        let crop = crate::stereo::Rect { x0: 100, y0: 40, x1: 140, y1: 80 };
        assert_eq!(disparities_needed(&half, crop, &p), 64, "nothing valid: the full search");
        for y in 20..40 {
            half.row_mut(y)[50..70].fill(8.0); // 16 px at full resolution: 16 × 1.25 + 4 = 24
        }
        assert_eq!(disparities_needed(&half, crop, &p), 32);
        half.row_mut(30)[60] = 12.0; // 24 px: 34 → 64
        assert_eq!(disparities_needed(&half, crop, &p), 64);
        half.row_mut(30)[60] = 8.0;
        let strip = crate::stereo::Rect { x0: 40, ..crop };
        assert_eq!(disparities_needed(&half, strip, &p), 64, "the left edge's strip: the full search");
        for y in 20..40 {
            half.row_mut(y)[50..62].fill(f32::NAN); // 60 % invalid
        }
        assert_eq!(disparities_needed(&half, crop, &p), 64);
    }

    #[test]
    fn each_change_re_enters_at_the_first_stage_it_reaches() {
        let base = Preset::default();
        let with = |f: &dyn Fn(&mut Preset)| {
            let mut p = base.clone();
            f(&mut p);
            Reentry::between(&base, &p)
        };
        assert_eq!(with(&|_| {}), None);
        assert_eq!(with(&|p| p.equalise = !p.equalise), Some(Reentry::Features));
        assert_eq!(with(&|p| p.model = ModelKind::Rudinac), Some(Reentry::Features));
        assert_eq!(with(&|p| p.rudinac.chroma_floor = 0.2), Some(Reentry::Features));
        assert_eq!(with(&|p| p.rudinac.w_rg = 0.9), Some(Reentry::Combine));
        assert_eq!(with(&|p| p.itti.w_o = 0.0), Some(Reentry::Combine));
        assert_eq!(with(&|p| p.threshold = crate::segment::ThresholdMode::Manual(0.4)), Some(Reentry::Threshold));
        assert_eq!(with(&|p| p.blobs.min_area_px = 3), Some(Reentry::Threshold));
        assert_eq!(with(&|p| p.stereo.p2 = 200), Some(Reentry::Depth));
        assert_eq!(with(&|p| p.hazard.max_range_m = 9.0), Some(Reentry::Depth));
        assert_eq!(with(&|p| p.hazard.min_diameter_m = 0.3), Some(Reentry::Localise));
        assert_eq!(with(&|p| p.track.gate_m = 2.0), None);
        assert_eq!(with(&|p| p.instances.enabled = true), Some(Reentry::Features));
        assert_eq!(with(&|p| p.instances.background_sigma = 0.2), Some(Reentry::Features));
        assert_eq!(with(&|p| p.instances.split_depth = 0.9), Some(Reentry::Instances));
        assert_eq!(with(&|p| p.instances.seed_z = 5.0), Some(Reentry::Instances));
        assert_eq!(with(&|p| p.instances.min_score = 0.9), Some(Reentry::Score));
        assert_eq!(
            with(&|p| p.masks.push(Region::Rect { x0: 0.0, y0: 0.0, x1: 0.5, y1: 0.5 })),
            Some(Reentry::Features)
        );
    }

    /// Sandy ground with a darker, redder disc at (200, 150), radius 20.
    fn rock_scene_pixel(x: usize, y: usize) -> [f32; 3] {
        let n = (((x * 7919 + y * 104_729) % 97) as f32 / 97.0 - 0.5) * 0.04;
        let (dx, dy) = (x as f32 - 200.0, y as f32 - 150.0);
        if dx * dx + dy * dy < 400.0 { [0.35 + n, 0.2 + n, 0.15 + n] } else { [0.6 + n, 0.5 + n, 0.4 + n] }
    }

    fn rock_scene() -> RgbPlanes {
        RgbPlanes::from_fn(320, 240, rock_scene_pixel)
    }

    #[test]
    fn a_disc_on_sand_becomes_one_kept_blob_around_it() {
        for model in [ModelKind::Rudinac, ModelKind::SpectralResidual, ModelKind::Itti] {
            let mut p = Pipeline::new(Preset { model, equalise: false, ..Preset::default() });
            let mut out = FrameResult::default();
            assert!(p.run(&rock_scene(), false, &mut out).is_ok());
            let kept: Vec<_> = out.kept_blobs().collect();
            assert!(!kept.is_empty(), "{model:?}: no blob");
            let b = kept[0];
            let [x, y, w, h] = b.bbox;
            assert!(x <= 185 && x + w >= 215 && y <= 135 && y + h >= 165, "{model:?}: box {:?}", b.bbox);
            assert!(w < 120 && h < 120, "{model:?}: box {:?} too large", b.bbox);
            assert_eq!((out.binary.width(), out.binary.height()), (320, 240));
        }
    }

    #[test]
    fn masked_pixels_are_never_salient_and_do_not_set_the_range() {
        // A very bright patch (rover equipment) in the lower left, masked with a margin.
        let img = RgbPlanes::from_fn(320, 240, |x, y| {
            let base = rock_scene_pixel(x, y);
            if x < 60 && y > 200 { [1.0, 1.0, 1.0] } else { base }
        });
        let masks = vec![Region::Rect { x0: 0.0, y0: 0.75, x1: 0.3, y1: 1.0 }];
        let mut p = Pipeline::new(Preset { masks, equalise: false, ..Preset::default() });
        let mut out = FrameResult::default();
        assert!(p.run(&img, false, &mut out).is_ok());
        let m = Mask::rasterise(&p.preset().masks, 320, 240);
        for ((&b, &s), &ex) in out.binary.data().iter().zip(out.saliency.data()).zip(m.excluded()) {
            if ex {
                assert_eq!((b, s), (0, 0.0));
            }
        }
        // The range is set by the unmasked pixels: the map still reaches 1 outside the mask.
        let top =
            out.saliency.data().iter().zip(m.excluded()).filter(|(_, ex)| !**ex).fold(0.0f32, |a, (v, _)| a.max(*v));
        assert!(top > 0.9999, "{top}");
        // And the rock is still found.
        let kept: Vec<_> = out.kept_blobs().map(|b| b.bbox).collect();
        assert!(kept.iter().any(|&[x, y, w, h]| x <= 185 && x + w >= 215 && y <= 135 && y + h >= 165), "{kept:?}");
    }

    #[test]
    fn recombining_after_a_weight_change_matches_a_fresh_run() {
        let img = rock_scene();
        for model in [ModelKind::Rudinac, ModelKind::Itti] {
            let mut p = Pipeline::new(Preset { model, ..Preset::default() });
            let mut out = FrameResult::default();
            assert!(p.run(&img, false, &mut out).is_ok());
            let before = out.saliency.clone();
            let mut preset = p.preset().clone();
            preset.rudinac.w_rg = 0.9;
            preset.itti.w_c = 0.9;
            p.set_preset(preset.clone());
            p.recombine(&mut out);
            assert_ne!(out.saliency, before, "{model:?}: the weight change did nothing");
            let mut fresh = FrameResult::default();
            assert!(Pipeline::new(preset).run(&img, false, &mut fresh).is_ok());
            assert_eq!(out.saliency, fresh.saliency);
            assert_eq!(out.blobs, fresh.blobs);
        }
    }

    #[test]
    fn two_threads_give_what_one_thread_gives() {
        // The built-in default (salient regions split first, contrast regions beside them), the
        // contrast regions alone, and each with equalisation and a fixed mask, on a frame with
        // rocks; then a weight change on both.
        let (left, right) = rock_pair();
        let rig = Rig::pinhole(320, 240, 250.0, 159.5, 119.5, 0.16);
        let input = StereoInput { right: &right, rig: &rig, world_from_rover: None, precomputed: None };
        let contrast = {
            let mut p = Preset::builtin();
            p.instances.regions = crate::segment::RegionSource::Contrast;
            p
        };
        let masked = {
            let mut p = Preset::builtin();
            p.equalise = true;
            p.masks = vec![crate::preprocess::Region::Rect { x0: 0.0, y0: 0.0, x1: 1.0, y1: 0.2 }];
            p
        };
        for preset in [Preset::builtin(), contrast, masked] {
            let mut one = Pipeline::new(preset.clone());
            let mut two = Pipeline::new(preset.clone());
            two.set_parallel(true);
            let (mut a, mut b) = (FrameResult::default(), FrameResult::default());
            assert!(one.run(&rock_scene(), false, &mut a).is_ok());
            assert!(two.run(&rock_scene(), false, &mut b).is_ok());
            assert!(!a.blobs.is_empty(), "the scene gives candidates");
            let names = |r: &FrameResult| r.timings.0.iter().map(|(s, _)| *s).collect::<Vec<_>>();
            assert_eq!(names(&a), names(&b), "the same stages, in the same order");
            (a.timings, b.timings) = (Timings::default(), Timings::default());
            assert!(a == b, "one thread and two differ on {:?}", preset.instances.regions);
            assert!(one.run_stereo(&left, false, &input, &mut a).is_ok());
            assert!(two.run_stereo(&left, false, &input, &mut b).is_ok());
            let mut weight = preset.clone();
            weight.itti.w_i = 0.3;
            assert_eq!(one.update(weight.clone(), &mut a), Some(Reentry::Combine));
            // The second pipeline gives the new maps to work beside its instance stage.
            let mut seen: Option<(Plane, BinaryMap, bool)> = None;
            let beside: Beside<'_> = Box::new(|s, m, new| seen = Some((s.clone(), m.clone(), new)));
            assert_eq!(two.update_beside(weight.clone(), &mut b, Some(beside)), Some(Reentry::Combine));
            (a.timings, b.timings) = (Timings::default(), Timings::default());
            assert!(a == b, "after a weight change on a stereo frame");
            let (s, m, new) = seen.expect("the work beside ran");
            assert!(s == b.saliency && m == b.binary && new, "it saw the new maps");
            // A threshold change reaches the binary map: the work beside runs again.
            let mut level = weight;
            level.threshold = crate::segment::ThresholdMode::OtsuOffset(-0.02);
            let mut ran = false;
            let beside: Beside<'_> = Box::new(|_, _, new| ran = !new);
            assert_eq!(two.update_beside(level, &mut b, Some(beside)), Some(Reentry::Threshold));
            assert!(ran, "it ran, told the saliency map is the one before");
        }
    }

    #[test]
    fn the_same_frame_rerun_keeps_its_contrast_maps_and_gives_a_fresh_runs_result() {
        let other = RgbPlanes::from_fn(320, 240, |x, y| rock_scene_pixel((x + 60) % 320, y));
        for parallel in [false, true] {
            let mut p = Pipeline::new(Preset::builtin());
            p.set_parallel(parallel);
            let mut out = FrameResult::default();
            assert!(p.run(&rock_scene(), false, &mut out).is_ok());
            let maps = out.instance_maps.clone();
            // Equalisation toggled on the same frame: the result is a fresh run's.
            let mut eq = Preset::builtin();
            eq.equalise = !eq.equalise;
            p.set_preset(eq.clone());
            p.same_frame_next();
            assert!(p.run(&rock_scene(), false, &mut out).is_ok());
            let mut fresh = FrameResult::default();
            assert!(Pipeline::new(eq.clone()).run(&rock_scene(), false, &mut fresh).is_ok());
            (out.timings, fresh.timings) = (Timings::default(), Timings::default());
            assert!(out == fresh, "a rerun of the same frame differs from a fresh run (two threads: {parallel})");
            // The maps were kept, not made again: told (wrongly) that another image is the same
            // frame, the pipeline keeps the first one's maps.
            p.same_frame_next();
            assert!(p.run(&other, false, &mut out).is_ok());
            assert!(out.instance_maps == maps, "the contrast maps were made again");
            // Without the word, or with a contrast parameter changed, they are made again.
            assert!(p.run(&other, false, &mut out).is_ok());
            assert!(out.instance_maps != maps);
            assert!(p.run(&rock_scene(), false, &mut out).is_ok());
            assert!(out.instance_maps == maps);
            let mut smooth = eq;
            smooth.instances.smooth_px += 1.0;
            p.set_preset(smooth.clone());
            p.same_frame_next();
            assert!(p.run(&rock_scene(), false, &mut out).is_ok());
            let mut fresh = FrameResult::default();
            assert!(Pipeline::new(smooth).run(&rock_scene(), false, &mut fresh).is_ok());
            assert!(out.instance_maps == fresh.instance_maps && out.instance_maps != maps);
        }
    }

    /// The rock scene as a stereo pair: the disc at 20 px of disparity, the ground at 6 px.
    fn rock_pair() -> (RgbPlanes, RgbPlanes) {
        let tex = |x: usize, y: usize| ((x * 7919 + y * 104_729) % 97) as f32 / 97.0;
        let px = |u: usize, y: usize, rock: bool| {
            let n = tex(u + 500, y) * 0.3;
            if rock { [0.35 + n, 0.2 + n, 0.15 + n] } else { [0.5 + n, 0.4 + n, 0.3 + n] }
        };
        let in_rock = |x: usize, y: usize| {
            let (dx, dy) = (x as f32 - 200.0, y as f32 - 150.0);
            dx * dx + dy * dy < 400.0
        };
        let left = RgbPlanes::from_fn(320, 240, |x, y| px(x, y, in_rock(x, y)));
        let right =
            RgbPlanes::from_fn(
                320,
                240,
                |x, y| if in_rock(x + 20, y) { px(x + 20, y, true) } else { px(x + 6, y, false) },
            );
        (left, right)
    }

    #[test]
    fn a_stereo_frame_places_its_blobs_and_full_mode_matches_once() {
        let (left, right) = rock_pair();
        let rig = Rig::pinhole(320, 240, 250.0, 159.5, 119.5, 0.16);
        let input = StereoInput { right: &right, rig: &rig, world_from_rover: None, precomputed: None };
        let mut p = Pipeline::new(Preset { equalise: false, ..Preset::default() });
        let mut out = FrameResult::default();
        assert!(p.run_stereo(&left, false, &input, &mut out).is_ok());
        assert_eq!(out.disparity_source, Some(DisparitySource::SgmRoi));
        assert!(out.matched_px > 0 && out.matched_px < 320 * 240);
        let rock = out.hazards.iter().find(|h| h.depth_source == crate::hazard::DepthSource::Centre).unwrap();
        assert!((rock.disparity_px.unwrap() - 20.0).abs() < 0.5, "{rock:?}");
        // Z = 250 · 0.16 / 20 = 2 m to the face.
        assert!(rock.position_cam_m.unwrap()[2] > 2.0);
        for stage in [stage::GREY_PAIR, stage::DISPARITY, stage::LOCALISE] {
            assert!(out.timings.0.iter().any(|(s, _)| *s == stage), "{stage}");
        }

        let mut preset = p.preset().clone();
        preset.stereo.mode = DisparityMode::Full;
        p.set_preset(preset.clone());
        assert!(p.run_stereo(&left, false, &input, &mut out).is_ok());
        assert_eq!((out.disparity_source, out.matched_px), (Some(DisparitySource::SgmFull), 320 * 240));
        // A threshold change re-thresholds and re-places, but does not match the frame again.
        preset.threshold = crate::segment::ThresholdMode::Manual(0.9);
        p.set_preset(preset);
        p.rethreshold(&mut out);
        assert!(!out.timings.0.iter().any(|(s, ms)| *s == stage::DISPARITY && *ms > 50.0));
        assert_eq!(out.hazards.len(), out.kept_blobs().count());

        // A right image of another size is refused, naming both sizes.
        let small = RgbPlanes::new(160, 120);
        let bad = StereoInput { right: &small, rig: &rig, world_from_rover: None, precomputed: None };
        assert_eq!(
            p.run_stereo(&left, false, &bad, &mut out),
            Err("the right image is 160x120 but the left is 320x240".to_string())
        );
    }

    #[test]
    fn the_ground_stage_measures_a_box_and_calls_a_flat_shadow_too_low() {
        // A camera 1.2 m up, tilted 30° down, over flat ground with a box 0.25 m high 3 m
        // ahead (exact disparity), and a dark disc on the ground: a shadow, as dark as the box.
        let (rig, disp, truth) = crate::ground::height::box_scene();
        let tex = |x: usize, y: usize| ((x * 7919 + y * 104_729) % 97) as f32 / 97.0 * 0.06;
        let in_shadow = |x: usize, y: usize| {
            let (dx, dy) = (x as f32 - 150.0, y as f32 - 380.0);
            dx * dx + dy * dy < 900.0
        };
        let on_box = |x: usize, y: usize| {
            disp.get(x, y)
                .and_then(|d| rig.triangulate(x as f64, y as f64, f64::from(d)))
                .is_some_and(|p| truth.height(&p) > 0.01)
        };
        let left = RgbPlanes::from_fn(640, 480, |x, y| {
            let n = tex(x, y);
            if on_box(x, y) || in_shadow(x, y) { [0.25 + n, 0.18 + n, 0.15 + n] } else { [0.6 + n, 0.5 + n, 0.4 + n] }
        });
        let right = left.clone();
        let mut preset = Preset { equalise: false, ..Preset::default() };
        preset.ground.enabled = true;
        preset.hazard.min_height_m = 0.1;
        let input = StereoInput { right: &right, rig: &rig, world_from_rover: None, precomputed: Some(&disp) };
        let mut p = Pipeline::new(preset);
        let mut out = FrameResult::default();
        assert!(p.run_stereo(&left, false, &input, &mut out).is_ok());
        assert_eq!(out.ground.status, crate::ground::GroundStatus::Fitted, "{:?}", out.ground);
        assert!((out.ground.camera_height_m.unwrap_or(0.0) - 1.2).abs() < 0.01, "{:?}", out.ground);
        // The box is a hazard, its height measured.
        let boxed = out.hazards.iter().find(|h| {
            let [x, y, w, hh] = h.bbox;
            on_box((x + w / 2) as usize, (y + hh / 2) as usize)
        });
        let boxed = boxed.unwrap_or_else(|| panic!("no hazard on the box: {:?}", out.hazards));
        assert_eq!(
            (boxed.status, boxed.height_source),
            (crate::hazard::HazardStatus::Kept, crate::hazard::HeightSource::Measured)
        );
        assert!((boxed.height_m.unwrap_or(0.0) - 0.25).abs() < 0.02, "{boxed:?}");
        // The shadow is not.
        for h in &out.hazards {
            let [x, y, w, hh] = h.bbox;
            if in_shadow((x + w / 2) as usize, (y + hh / 2) as usize) {
                assert_eq!(h.status, crate::hazard::HazardStatus::TooLow, "{h:?}");
            }
        }
        // The rows whose ground lies beyond 10 m are excluded; the near ground is not.
        let excluded = out.excluded.as_ref().map(|m| m.excluded()).unwrap_or_default();
        assert!(excluded[0] && !excluded[479 * 640 + 320]);
        assert!(out.height_above_ground.get(320, 470).is_some_and(|v| v.abs() < 0.01));
        for id in [stage::GROUND_DISPARITY, stage::GROUND_FIT, stage::GROUND_HEIGHT] {
            assert!(out.timings.0.iter().any(|(s, _)| *s == id), "{id}");
        }
    }

    #[test]
    fn with_all_disparity_invalid_the_ground_stage_says_so_and_the_frame_still_runs() {
        let (left, right) = rock_pair();
        let rig = Rig::pinhole(320, 240, 250.0, 159.5, 119.5, 0.16);
        let disp = DisparityMap::new(320, 240);
        let input = StereoInput { right: &right, rig: &rig, world_from_rover: None, precomputed: Some(&disp) };
        let mut preset = Preset { equalise: false, ..Preset::default() };
        preset.ground.enabled = true;
        let mut out = FrameResult::default();
        assert!(Pipeline::new(preset).run_stereo(&left, false, &input, &mut out).is_ok());
        assert_eq!(out.ground.status, crate::ground::GroundStatus::TooFewPoints);
        assert!(out.ground.message.is_some() && out.height_above_ground.is_empty());
        assert!(out.hazards.iter().all(|h| h.height_source == crate::hazard::HeightSource::Golombek));
    }

    #[test]
    fn one_camera_with_the_ground_stage_excludes_the_sky_by_the_mount() {
        let rig = Rig::pinhole(320, 240, 250.0, 159.5, 119.5, 0.16).with_mount(crate::stereo::Mount {
            height_m: 1.2,
            tilt_deg: 20.0,
            forward_m: 0.0,
            left_m: 0.0,
        });
        let cam = MonoCamera::of_rig(&rig, None).unwrap_or_else(|| panic!("a mounted rig"));
        let mut preset = Preset { equalise: false, ..Preset::default() };
        preset.ground.enabled = true;
        let mut p = Pipeline::new(preset.clone());
        let mut out = FrameResult::default();
        assert!(p.run_mono(&rock_scene(), false, &cam, &mut out).is_ok());
        // 10 m from a camera 1.2 m up is 6.8° down, 13.2° above the axis: row 119.5 − 250 tan 13.2° = 61.3.
        let ex = out.excluded.as_ref().map(|m| m.excluded().to_vec()).unwrap_or_default();
        let first_kept = (0..240).find(|&v| !ex[v * 320 + 160]);
        assert_eq!(first_kept, Some(62), "{first_kept:?}");
        assert!(out.timings.0.iter().any(|(s, _)| *s == stage::GROUND_HORIZON_MONO));
        assert_eq!(out.ground.status, crate::ground::GroundStatus::Off);
        // Without the ground stage, nothing is excluded.
        preset.ground.enabled = false;
        assert!(Pipeline::new(preset).run_mono(&rock_scene(), false, &cam, &mut out).is_ok());
        assert!(out.excluded.is_none());
    }

    #[test]
    fn a_working_width_wider_than_the_image_is_an_error_not_a_panic() {
        let mut preset = Preset { model: ModelKind::Rudinac, ..Preset::default() };
        preset.rudinac.working_width = crate::saliency::WorkingWidth::Px(1000);
        let err = Pipeline::new(preset).run(&rock_scene(), false, &mut FrameResult::default());
        assert_eq!(err, Err("working width 1000 px is wider than the 320x240 image".into()));
    }
}
