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
//! `ground` appears only with the ground stage on a stereo frame; `"damaged": {"rows_from": n,
//! "reason": "…"}` only for a damaged image accepted with `--accept-damaged` (its rows from
//! `rows_from` down were masked out).
//! Every blob that passed the pixel-area limits is listed; `status` says whether it is a hazard.
//! `score` and `outline` appear only with the instance stage (the learnt score, when the preset
//! has one; the rock's outline as the convex hull of its pixels); candidates under the score cut
//! are not listed.
//!
//! Lines go to `<out>.partial` as each frame finishes, each written whole in one call; a write
//! that fails is cut back to the last complete line, so the file never ends in a torn record. A
//! crash or a stop keeps every finished frame; the file is renamed to `<out>` when the run ends.
//! [`JsonlWriter::resume`] reopens a `.partial` to continue it.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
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
    /// Set when the image was damaged and accepted: where its lost rows start, and why.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damaged: Option<crate::image::Damage>,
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
            damaged: None,
            hazards,
            timings_ms,
        }
    }

    /// The record of a frame of a run: its index, its file name and, when it was accepted damaged,
    /// where its damage starts.
    #[must_use]
    pub fn of_frame(frame: &crate::input::frames::Frame, result: &FrameResult) -> Self {
        Self::new(frame.index, &frame.name, result).with_damage(frame.damage().map(|(_, d)| d))
    }

    /// The record with the frame's damage noted.
    #[must_use]
    pub fn with_damage(mut self, damage: Option<crate::image::Damage>) -> Self {
        self.damaged = damage;
        self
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
    out: File,
    /// Bytes of complete lines in the file.
    committed: u64,
}

/// `<path>.partial`.
#[must_use]
pub fn partial_path(path: &Path) -> PathBuf {
    let mut partial = path.as_os_str().to_owned();
    partial.push(".partial");
    PathBuf::from(partial)
}

impl JsonlWriter {
    /// Starts `path.partial` (empty).
    pub fn create(path: &Path) -> Result<Self> {
        let partial = partial_path(path);
        let out = File::create(&partial).map_err(|e| Error::io(&partial, "cannot write", e))?;
        Ok(Self { target: path.to_path_buf(), partial, out, committed: 0 })
    }

    /// Reopens `path.partial` to continue it: its complete lines are returned and kept, a torn
    /// last line (a crash mid-write) is cut off.
    pub fn resume(path: &Path) -> Result<(Self, Vec<String>)> {
        let partial = partial_path(path);
        let mut out = std::fs::OpenOptions::new().read(true).write(true).open(&partial).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                let what = if path.exists() { "the run it names is complete" } else { "no stopped run to continue" };
                Error::bad_input(&partial, format!("cannot resume: the file does not exist ({what})"))
            } else {
                Error::io(&partial, "cannot read", e)
            }
        })?;
        let mut text = Vec::new();
        out.read_to_end(&mut text).map_err(|e| Error::io(&partial, "cannot read", e))?;
        let complete = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let lines = std::str::from_utf8(&text[..complete])
            .map_err(|_| Error::bad_input(&partial, "cannot resume: the file is not UTF-8 text"))?
            .lines()
            .map(str::to_string)
            .collect();
        let committed = complete as u64;
        out.set_len(committed).map_err(|e| Error::io(&partial, "cannot write", e))?;
        out.seek(SeekFrom::Start(committed)).map_err(|e| Error::io(&partial, "cannot write", e))?;
        Ok((Self { target: path.to_path_buf(), partial, out, committed }, lines))
    }

    /// The file being written.
    #[must_use]
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// Appends one record, whole: on a failed write the file is cut back to its last complete
    /// line and the error names it.
    pub fn write(&mut self, record: &FrameRecord) -> Result<()> {
        let mut line = serde_json::to_vec(record).map_err(|e| Error::bad_input(&self.target, e.to_string()))?;
        line.push(b'\n');
        if let Err(e) = self.out.write_all(&line) {
            // Cut the torn tail off; if even that fails the next resume cuts it.
            let _ = self.out.set_len(self.committed);
            let _ = self.out.seek(SeekFrom::Start(self.committed));
            return Err(Error::io(&self.partial, "cannot write", e));
        }
        self.committed += line.len() as u64;
        Ok(())
    }

    /// Syncs and renames the file into place.
    pub fn finish(self) -> Result<PathBuf> {
        let Self { target, partial, out, .. } = self;
        out.sync_all().map_err(|e| Error::io(&partial, "cannot write", e))?;
        std::fs::rename(&partial, &target).map_err(|e| Error::io(&target, "cannot write", e))?;
        Ok(target)
    }

    /// Syncs the complete lines and leaves the file as `.partial` (a stopped run).
    #[must_use]
    pub fn keep_partial(self) -> PathBuf {
        let _ = self.out.sync_all();
        self.partial
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resume_cuts_a_torn_line_and_appends_after_the_complete_ones() {
        let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
        let out = dir.path().join("run.jsonl");
        let partial = partial_path(&out);
        std::fs::write(&partial, b"{\"frame\":0}\n{\"frame\":1}\n{\"fra").unwrap_or_default();
        let Ok((mut w, lines)) = JsonlWriter::resume(&out) else { panic!("resume") };
        assert_eq!(lines, ["{\"frame\":0}", "{\"frame\":1}"]);
        let r = FrameRecord::new(2, "c.png", &crate::FrameResult::default());
        assert!(w.write(&r).is_ok());
        assert!(w.finish().is_ok());
        let text = std::fs::read_to_string(&out).unwrap_or_default();
        assert_eq!(text.lines().count(), 3);
        assert!(text.lines().nth(2).unwrap_or_default().starts_with("{\"frame\":2,"));
        assert!(!partial.exists());
    }

    #[test]
    fn resume_without_a_partial_file_says_so() {
        let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
        let e = JsonlWriter::resume(&dir.path().join("x.jsonl")).map(|_| ()).map_err(|e| e.to_string());
        let msg = e.err().unwrap_or_default();
        assert!(msg.ends_with("cannot resume: the file does not exist (no stopped run to continue)"), "{msg}");
    }

    #[test]
    #[cfg(target_os = "linux")]
    fn a_failed_write_names_the_file_and_leaves_no_torn_line() {
        // /dev/full accepts the open and fails every write with "no space left on device".
        let mut w = JsonlWriter {
            target: PathBuf::from("run.jsonl"),
            partial: PathBuf::from("/dev/full"),
            out: match std::fs::OpenOptions::new().write(true).open("/dev/full") {
                Ok(f) => f,
                Err(e) => panic!("/dev/full: {e}"),
            },
            committed: 0,
        };
        let e = w.write(&FrameRecord::new(0, "a.png", &crate::FrameResult::default())).map_err(|e| e.to_string());
        let msg = e.err().unwrap_or_default();
        assert!(msg.starts_with("/dev/full: cannot write: No space left on device"), "{msg}");
    }
}
