//! One JSON object per frame per line:
//! `{"frame": i, "image": "<file name>", "width": W, "height": H, "hazards": [{"bbox": [x, y, w, h],
//! "centre_px": [u, v], "area_px": n, "saliency": s}], "timings_ms": {"<stage>": ms}}`.
//!
//! Lines go to `<out>.partial` as each frame finishes (flushed, so a crash keeps every finished
//! frame) and the file is renamed to `<out>` when the run ends.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::pipeline::FrameResult;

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
    /// The kept blobs.
    pub hazards: Vec<HazardRecord>,
    /// Per-stage timings in milliseconds.
    pub timings_ms: serde_json::Map<String, serde_json::Value>,
}

impl FrameRecord {
    /// The record of `result` for frame `frame` from file `image`.
    #[must_use]
    pub fn new(frame: usize, image: &str, result: &FrameResult) -> Self {
        let hazards = result
            .kept_blobs()
            .map(|b| HazardRecord {
                bbox: b.bbox,
                centre_px: b.centre_px,
                area_px: b.area_px,
                saliency: round4(b.saliency),
            })
            .collect();
        let timings_ms = result
            .timings
            .0
            .iter()
            .map(|(s, ms)| ((*s).to_string(), serde_json::Value::from(round4(*ms as f32))))
            .collect();
        Self { frame, image: image.to_string(), width: result.width, height: result.height, hazards, timings_ms }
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
