//! One JSON object per frame per line:
//! `{"frame": i, "image": "<file name>", "width": W, "height": H, "disparity_source": "sgm_roi" |
//! "sgm_full" | "precomputed" | null, "matched_px": n, "hazards": [{"bbox": [x, y, w, h],
//! "centre_px": [u, v], "area_px": n, "saliency": s, "disparity_px": d | null, "depth_source":
//! "centre" | "box_median" | "invalid" | "none", "position_cam_m": [x, y, z] | null,
//! "position_world_m": [x, y, z] | null, "range_m", "diameter_m", "height_m": m | null,
//! "height_source": "measured" | "golombek", "status": "kept" | "too_small" | "too_large" |
//! "too_far" | "too_low", "track_id": n | null, "score": s, "outline": [[x, y], …]}],
//! "ground": {"status": "fitted" | "prior" | "too_few_points" | "no_ground", "points", "inliers",
//! "residual_rms_m", "residual_median_m", "camera_height_m", "tilt_deg", "roll_deg",
//! "horizon_row", "message"?}, "timings_ms": {"<stage>": ms}}`.
//! `ground` appears only with the ground stage on a stereo frame.
//! Every blob that passed the pixel-area limits is listed; `status` says whether it is a hazard.
//! `score` and `outline` appear only with the instance stage (the learnt score, when the preset
//! has one; the rock's outline as the convex hull of its pixels); candidates under the score cut
//! are not listed.
//!
//! Lines go to `<out>.partial` as each frame finishes (flushed, so a crash keeps every finished
//! frame) and the file is renamed to `<out>` when the run ends.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::hazard::{DepthSource, HazardStatus, HeightSource};
use crate::pipeline::{DisparitySource, FrameResult};

/// One hazard in a frame record.
#[derive(Clone, Debug, Serialize)]
pub struct HazardRecord {
    /// Bounding box (x, y, w, h) in pixels.
    pub bbox: [u32; 4],
    /// Box centre in pixels.
    pub centre_px: [f32; 2],
    /// Blob area in pixels.
    pub area_px: u32,
    /// Mean saliency over the blob.
    pub saliency: f32,
    /// The disparity the hazard stands at (px).
    pub disparity_px: Option<f64>,
    /// Where that disparity came from.
    pub depth_source: DepthSource,
    /// The rock's centre in the camera frame (m).
    pub position_cam_m: Option<[f64; 3]>,
    /// The rock's centre in the world frame (m).
    pub position_world_m: Option<[f64; 3]>,
    /// Distance from the camera (m).
    pub range_m: Option<f64>,
    /// Width (m).
    pub diameter_m: Option<f64>,
    /// Height (m).
    pub height_m: Option<f64>,
    /// Where the height came from: measured above the ground model, or the Golombek ratio.
    pub height_source: HeightSource,
    /// Kept, or the filter that removed it.
    pub status: HazardStatus,
    /// The confirmed track it belongs to (null while tentative, or without tracking).
    pub track_id: Option<u64>,
    /// The learnt candidate score in [0, 1] (instance stage with a score model only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub score: Option<f32>,
    /// The rock's outline at full resolution, `[[x, y], …]`: the convex hull of its pixels
    /// (instance stage only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub outline: Vec<[u32; 2]>,
}

/// One frame's line.
#[derive(Clone, Debug, Serialize)]
pub struct FrameRecord {
    /// Frame index in the run.
    pub frame: usize,
    /// The image's file name.
    pub image: String,
    /// Frame width.
    pub width: usize,
    /// Frame height.
    pub height: usize,
    /// Where the disparity came from (null without stereo).
    pub disparity_source: Option<DisparitySource>,
    /// Pixels matched, margins included.
    pub matched_px: usize,
    /// The ground found (with the ground stage on a stereo frame).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground: Option<crate::ground::GroundFit>,
    /// The kept blobs, placed and judged.
    pub hazards: Vec<HazardRecord>,
    /// Per-stage timings in milliseconds.
    pub timings_ms: serde_json::Map<String, serde_json::Value>,
}

impl FrameRecord {
    /// The record of `result` for frame `frame` from file `image`.
    #[must_use]
    pub fn new(frame: usize, image: &str, result: &FrameResult) -> Self {
        let r3 = |v: Option<f64>| v.map(|x| (x * 1e3).round() / 1e3);
        let p3 = |v: Option<[f64; 3]>| v.map(|p| p.map(|x| (x * 1e3).round() / 1e3));
        let hazards = result
            .hazards
            .iter()
            .filter_map(|h| {
                let b = result.blobs.get(h.blob)?;
                // The hazard's box: the blob's, or the rock's extent from geometry.
                let centre_px = if h.bbox == b.bbox {
                    b.centre_px
                } else {
                    let [x, y, w, hh] = h.bbox.map(|v| v as f32);
                    [x + (w - 1.0) / 2.0, y + (hh - 1.0) / 2.0]
                };
                Some(HazardRecord {
                    bbox: h.bbox,
                    centre_px,
                    area_px: b.area_px,
                    saliency: round4(b.saliency),
                    disparity_px: r3(h.disparity_px),
                    depth_source: h.depth_source,
                    position_cam_m: p3(h.position_cam_m),
                    position_world_m: p3(h.position_world_m),
                    range_m: r3(h.range_m),
                    diameter_m: r3(h.diameter_m),
                    height_m: r3(h.height_m),
                    height_source: h.height_source,
                    status: h.status,
                    track_id: h.track_id,
                    score: b.score.map(round4),
                    outline: b.outline.clone(),
                })
            })
            .collect();
        let timings_ms = result
            .timings
            .0
            .iter()
            .map(|(s, ms)| ((*s).to_string(), serde_json::Value::from(round4(*ms as f32))))
            .collect();
        Self {
            frame,
            image: image.to_string(),
            width: result.width,
            height: result.height,
            disparity_source: result.disparity_source,
            matched_px: result.matched_px,
            ground: (result.ground.status != crate::ground::GroundStatus::Off).then(|| {
                let mut g = result.ground.clone();
                let r = |v: Option<f64>| v.map(|x| (x * 1e4).round() / 1e4);
                g.residual_rms_m = r(g.residual_rms_m);
                g.residual_median_m = r(g.residual_median_m);
                g.camera_height_m = r(g.camera_height_m);
                g.tilt_deg = r(g.tilt_deg);
                g.roll_deg = r(g.roll_deg);
                g.horizon_row = r(g.horizon_row);
                g
            }),
            hazards,
            timings_ms,
        }
    }
}

fn round4(v: f32) -> f32 {
    (v * 1e4).round() / 1e4
}

/// Writes frame records line by line, then moves the file into place.
#[derive(Debug)]
pub struct JsonlWriter {
    target: PathBuf,
    partial: PathBuf,
    out: BufWriter<File>,
}

impl JsonlWriter {
    /// Starts `path.partial`.
    pub fn create(path: &Path) -> Result<Self> {
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        let file = File::create(&partial).map_err(|e| Error::io(&partial, "cannot write", e))?;
        Ok(Self { target: path.to_path_buf(), partial, out: BufWriter::new(file) })
    }

    /// Appends one record and flushes it to the OS.
    pub fn write(&mut self, record: &FrameRecord) -> Result<()> {
        let line = serde_json::to_string(record).map_err(|e| Error::bad_input(&self.target, e.to_string()))?;
        let io = |e| Error::io(&self.partial, "cannot write", e);
        self.out.write_all(line.as_bytes()).map_err(io)?;
        self.out.write_all(b"\n").map_err(io)?;
        self.out.flush().map_err(io)
    }

    /// Syncs and renames the file into place.
    pub fn finish(self) -> Result<PathBuf> {
        let Self { target, partial, out } = self;
        let file = out.into_inner().map_err(|e| Error::io(&partial, "cannot write", e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&partial, "cannot write", e))?;
        std::fs::rename(&partial, &target).map_err(|e| Error::io(&target, "cannot write", e))?;
        Ok(target)
    }
}
