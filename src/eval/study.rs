//! Scoring a preset on a labelled image set in memory, the ground for the model study and for
//! tuning: every image goes through `Pipeline::run` and is scored against its mask, in parallel
//! over images (one pipeline per worker).

use std::path::Path;

use rayon::prelude::*;

use super::masks::{ImageScore, MaskEval, read_flags, score_image_objects};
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

/// A predicted object: its box and pixel count.
pub type Object = ([u32; 4], u32);

/// What a frame predicts as rock: with the instance stage on, the pixels and boxes of its kept
/// candidates (one object each, even where they touch); else the binary map, whose components
/// are the objects.
#[must_use]
pub fn predicted_objects(out: &FrameResult) -> (Vec<bool>, Option<Vec<Object>>) {
    if out.instance_ids.is_empty() {
        return (out.binary.data().iter().map(|&b| b != 0).collect(), None);
    }
    let kept: Vec<bool> = out.blobs.iter().map(|b| b.status == crate::segment::BlobStatus::Kept).collect();
    let pred =
        out.instance_ids.iter().map(|&id| id > 0 && kept.get(id as usize - 1).copied().unwrap_or(false)).collect();
    let objects = out
        .blobs
        .iter()
        .filter(|b| b.status == crate::segment::BlobStatus::Kept)
        .map(|b| (b.bbox, b.area_px))
        .collect();
    (pred, Some(objects))
}

/// Runs `preset` on every labelled image and scores the results. A frame the preset cannot run
/// on (say a working width wider than the image) is an error naming the image.
pub fn evaluate(preset: &Preset, set: &[Labelled]) -> Result<MaskEval> {
    let mut evs = evaluate_variants(preset, &[], set)?;
    Ok(evs.remove(0))
}

/// Scores `preset` and then each of `variants` on every labelled image, each image run once:
/// a variant re-enters the pipeline where it differs (a score cut only re-scores), which
/// `Pipeline::update` proves equal to a run from the start. One evaluation per preset, in order.
pub fn evaluate_variants(preset: &Preset, variants: &[Preset], set: &[Labelled]) -> Result<Vec<MaskEval>> {
    let scored: Vec<Result<Vec<ImageScore>>> = set
        .par_iter()
        .map_init(
            || (Pipeline::new(preset.clone()), FrameResult::default()),
            |(pipeline, out), item| {
                let fail = |message| Error::Frame { path: item.stem.clone().into(), message };
                pipeline.set_preset(preset.clone());
                pipeline.run(&item.image.rgb, item.image.is_grey, out).map_err(fail)?;
                let mut scores = vec![score_item(item, out)];
                for v in variants {
                    if pipeline.update(v.clone(), out) == Some(crate::pipeline::Reentry::Features) {
                        pipeline.run(&item.image.rgb, item.image.is_grey, out).map_err(fail)?;
                    }
                    scores.push(score_item(item, out));
                }
                Ok(scores)
            },
        )
        .collect();
    let mut evs = vec![MaskEval::default(); variants.len() + 1];
    for (r, item) in scored.into_iter().zip(set) {
        let (w, h) = crate::image::RgbSource::size(&item.image.rgb);
        for (ev, s) in evs.iter_mut().zip(r?) {
            ev.push(s, w, h, &item.truth);
        }
    }
    Ok(evs)
}

/// One image's scores against its mask.
fn score_item(item: &Labelled, out: &FrameResult) -> ImageScore {
    let (pred, objects) = predicted_objects(out);
    score_image_objects(
        &item.stem,
        out.width,
        out.height,
        &item.truth,
        &pred,
        objects.as_deref(),
        Some(out.saliency.data()),
    )
}
