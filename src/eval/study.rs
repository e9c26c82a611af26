//! Scoring a preset on a labelled image set in memory, the ground for the model study and for
//! tuning: every image goes through `Pipeline::run` and is scored against its mask, in parallel
//! over images (one pipeline per worker).

use std::path::Path;

use rayon::prelude::*;

use super::masks::{MaskEval, read_flags, score_image};
use crate::error::{Error, Result};
use crate::image::{LoadLimits, LoadedImage, load_rgb};
use crate::pipeline::{FrameResult, Pipeline};
use crate::preset::Preset;

/// One image with its ground-truth mask.
#[derive(Clone, Debug)]
pub struct Labelled {
    /// File stem.
    pub stem: String,
    /// The decoded image.
    pub image: LoadedImage,
    /// Per-pixel rock flags.
    pub truth: Vec<bool>,
}

/// Loads every image in `images` that has a mask `<stem>.png` (or other image type) in `masks`.
/// Images without a mask are skipped; a mask of the wrong size is an error.
pub fn load_labelled(images: &Path, masks: &Path) -> Result<Vec<Labelled>> {
    let files = crate::input::list_images(images)?;
    let mut out = Vec::new();
    for path in files {
        let Some(stem) = path.file_stem().map(|s| s.to_string_lossy().into_owned()) else { continue };
        let Some(mask_path) =
            ["png", "PNG", "tif", "jpg"].iter().map(|e| masks.join(format!("{stem}.{e}"))).find(|p| p.is_file())
        else {
            continue;
        };
        let image = load_rgb(&path, LoadLimits::default())?;
        let (mw, mh, truth) = read_flags(&mask_path)?;
        let (w, h) = (image.rgb.width(), image.rgb.height());
        if (mw, mh) != (w, h) {
            return Err(Error::bad_input(&mask_path, format!("mask is {mw}x{mh} but its image is {w}x{h}")));
        }
        out.push(Labelled { stem, image, truth });
    }
    if out.is_empty() {
        return Err(Error::bad_input(images, format!("no image here has a mask in {}", masks.display())));
    }
    Ok(out)
}

/// Runs `preset` on every labelled image and scores the results. A frame the preset cannot run
/// on (say a working width wider than the image) is an error naming the image.
pub fn evaluate(preset: &Preset, set: &[Labelled]) -> Result<MaskEval> {
    let scored: Vec<Result<_>> = set
        .par_iter()
        .map_init(
            || (Pipeline::new(preset.clone()), FrameResult::default()),
            |(pipeline, out), item| {
                pipeline
                    .run(&item.image.rgb, item.image.is_grey, out)
                    .map_err(|message| Error::Frame { path: item.stem.clone().into(), message })?;
                let pred: Vec<bool> = out.binary.data().iter().map(|&b| b != 0).collect();
                let s = score_image(&item.stem, out.width, out.height, &item.truth, &pred, Some(out.saliency.data()));
                Ok((s, out.width, out.height))
            },
        )
        .collect();
    let mut ev = MaskEval::default();
    for (r, item) in scored.into_iter().zip(set) {
        let (s, w, h) = r?;
        ev.push(s, w, h, &item.truth);
    }
    Ok(ev)
}
