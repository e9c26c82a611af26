//! Learning the candidate score from labelled frames: every candidate of the instance stage is
//! an example, labelled the way the scores that judge it count: matched one to one to a truth
//! rock (an image set's mask components at box IoU ≥ 0.3; a synthetic sequence's id image as
//! `cairn eval --input` matches, box IoU ≥ 0.3 or the box centre on the rock), so a second piece
//! of a rock is not a rock. [`label_candidates`] (at least half the pixels on rock) is the
//! per-pixel alternative. [`ScoreModel::train`] fits the score to the examples; the score cut is
//! the one that maximises F1 over the training candidates.

use std::path::Path;

use rayon::prelude::*;

use super::masks::ObjectCounts;
use super::study::Labelled;
use super::truth::IdImage;
use crate::error::{Error, Result};
use crate::image::LoadLimits;
use crate::input::frames::FrameSource;
use crate::pipeline::{FrameResult, Pipeline};
use crate::preset::Preset;
use crate::segment::ScoreModel;

/// One candidate's features and whether it is a rock.
pub type Example = (Vec<f32>, bool);

/// Share of a candidate's pixels that must be rock for it to count as one.
pub const ROCK_SHARE: f64 = 0.5;

/// The examples of one frame: each candidate in `out` labelled against `rock` (row-major flags
/// of the same size).
#[must_use]
pub fn label_candidates(out: &FrameResult, rock: &[bool]) -> Vec<Example> {
    let n = out.candidate_features.len();
    let (mut on, mut all) = (vec![0u64; n], vec![0u64; n]);
    for (&id, &r) in out.instance_ids.iter().zip(rock) {
        if id > 0 && (id as usize) <= n {
            all[id as usize - 1] += 1;
            on[id as usize - 1] += u64::from(r);
        }
    }
    out.candidate_features
        .iter()
        .enumerate()
        .map(|(i, f)| (f.clone(), all[i] > 0 && on[i] as f64 >= ROCK_SHARE * all[i] as f64))
        .collect()
}

/// The examples of one frame labelled the way the object scores count: a candidate is a rock
/// when it is matched one to one to a truth rock (an 8-connected component of `rock`) at box
/// IoU ≥ 0.3, best overlap first; a second piece of a rock already matched is not.
#[must_use]
pub fn label_candidates_one_to_one(out: &FrameResult, rock: &[bool]) -> Vec<Example> {
    let speck = ((super::masks::SPECK_FRACTION * (out.width * out.height) as f64).ceil() as u32).max(1);
    let truth = super::masks::component_boxes(rock, out.width, out.height, speck);
    let boxes: Vec<[u32; 4]> = out.blobs.iter().map(|b| b.bbox).collect();
    let mut rockish = vec![false; boxes.len()];
    for (_, j) in super::masks::matched_pairs(&truth, &boxes) {
        rockish[j] = true;
    }
    out.candidate_features.iter().cloned().zip(rockish).collect()
}

/// The examples of one synthetic frame labelled the way the sequence scorer counts
/// (`cairn eval --input`): a candidate is a rock when it is matched one to one to a rock of the
/// id image, at box IoU ≥ 0.3 or with its box centre on that rock's pixels, best match first and
/// a centre on the rock before any overlap. A second piece of a rock already matched, which the
/// scorer counts as a false positive, is not a rock, even when it lies on the rock's pixels.
#[must_use]
pub fn label_candidates_by_id(out: &FrameResult, ids: &IdImage) -> Vec<Example> {
    let n = out.candidate_features.len().min(out.blobs.len());
    // Each rock's box, from its pixels.
    let mut boxes: std::collections::BTreeMap<u16, [u32; 4]> = std::collections::BTreeMap::new();
    for (i, &id) in ids.ids.iter().enumerate() {
        if id == 0 {
            continue;
        }
        let (x, y) = ((i % ids.width) as u32, (i / ids.width) as u32);
        let b = boxes.entry(id).or_insert([x, y, x, y]);
        *b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
    }
    let rocks: Vec<(u32, [u32; 4])> =
        boxes.into_iter().map(|(id, [x0, y0, x1, y1])| (u32::from(id), [x0, y0, x1 - x0 + 1, y1 - y0 + 1])).collect();
    let candidates: Vec<Option<([u32; 4], [f64; 2])>> =
        out.blobs.iter().take(n).map(|b| Some((b.bbox, b.centre_px.map(f64::from)))).collect();
    let mut rockish = vec![false; n];
    for (ci, _) in super::sequence::match_to_rocks(&candidates, &rocks, ids) {
        rockish[ci] = true;
    }
    out.candidate_features.iter().take(n).cloned().zip(rockish).collect()
}

/// `preset` with the instance stage on and no score, so every candidate is an example.
fn unscored(preset: &Preset) -> Preset {
    let mut p = preset.clone();
    p.instances.enabled = true;
    p.instances.score = None;
    p
}

/// The examples of each image of a labelled set, labelled one to one as its object scores count
/// (a second piece of a rock is not a rock).
pub fn examples_from_set(preset: &Preset, set: &[Labelled]) -> Result<Vec<Vec<Example>>> {
    let p = unscored(preset);
    set.par_iter()
        .map_init(
            || (Pipeline::new(p.clone()), FrameResult::default()),
            |(pipeline, out), item| {
                pipeline
                    .run(&item.image.rgb, item.image.is_grey, out)
                    .map_err(|message| Error::Frame { path: item.stem.clone().into(), message })?;
                Ok(label_candidates_one_to_one(out, &item.truth))
            },
        )
        .collect()
}

/// The examples of each frame of a synthetic sequence with `truth/<stem>_ids.png`. Stereo
/// frames run as `cairn run --match` runs them (the pair matched, not the folder's exact
/// disparity), so a score that reads the height features learns from the heights it will see.
pub fn examples_from_sequence(preset: &Preset, seq: &Path) -> Result<Vec<Vec<Example>>> {
    let mut source = FrameSource::open(seq)?;
    source.match_pairs();
    let p = unscored(preset);
    (0..source.len())
        .into_par_iter()
        .map_init(
            || (Pipeline::new(p.clone()), FrameResult::default()),
            |(pipeline, out), i| {
                let frame = source.load(i, LoadLimits::default())?;
                frame.run(pipeline, out)?;
                let stem = frame.path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                let ids_path = seq.join("truth").join(format!("{stem}_ids.png"));
                let ids = IdImage::load(&ids_path)?;
                if (ids.width, ids.height) != (out.width, out.height) {
                    return Err(Error::bad_input(
                        &ids_path,
                        format!("truth is {}x{} but the image is {}x{}", ids.width, ids.height, out.width, out.height),
                    ));
                }
                Ok(label_candidates_by_id(out, &ids))
            },
        )
        .collect()
}

/// Candidate-level precision, recall and F1 of `model` at cut `cut` on `examples`.
#[must_use]
pub fn candidate_scores(model: &ScoreModel, cut: f32, examples: &[Example]) -> (f64, f64, f64) {
    let mut c = ObjectCounts::default();
    let scores = model.scores(examples.iter().map(|(f, _)| f.as_slice()));
    for (s, (_, rock)) in scores.into_iter().zip(examples) {
        match (s >= cut, *rock) {
            (true, true) => c.tp += 1,
            (true, false) => c.fp += 1,
            (false, true) => c.fn_ += 1,
            (false, false) => {}
        }
    }
    (c.precision(), c.recall(), c.f1())
}

/// L2 penalty on the standardised weights: enough to keep a dozen weights finite on a small,
/// nearly separable set.
pub const PENALTY: f64 = 1e-3;

/// Rounds of boosted stumps on top of the logistic fit, `cairn tune --boost-rounds`' default
/// (README, "Boosted stumps": 300 against 0 and 100 on the generated sequences, and on Rock-B's
/// held-back halves).
pub const BOOST_ROUNDS: usize = 300;

/// Fits the score to `examples` (the logistic fit, then `boost_rounds` of boosting, each round a
/// tree of `depth` 1 or 2) and picks the cut with the best F1 (cuts 0.05 … 0.95); `None` when the
/// examples hold one class.
#[must_use]
pub fn fit(examples: &[Example], boost_rounds: usize, depth: usize) -> Option<(ScoreModel, f32)> {
    let model = ScoreModel::train_boosted(examples, PENALTY, boost_rounds, depth)?;
    let cut = (1..20)
        .map(|k| k as f32 * 0.05)
        .map(|c| (c, candidate_scores(&model, c, examples).2))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0.5, |(c, _)| c);
    Some((model, cut))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::RgbPlanes;

    #[test]
    fn candidates_on_truth_rocks_are_labelled_rocks_and_others_not() {
        // Two dark discs; only the left one is in the truth.
        let img = RgbPlanes::from_fn(200, 100, |x, y| {
            let d = |cx: f32| (x as f32 - cx).powi(2) + (y as f32 - 50.0).powi(2) <= 144.0;
            if d(50.0) || d(150.0) { [0.3, 0.25, 0.2] } else { [0.7, 0.55, 0.42] }
        });
        let truth: Vec<bool> = (0..200 * 100)
            .map(|i| ((i % 200) as f32 - 50.0).powi(2) + ((i / 200) as f32 - 50.0).powi(2) <= 144.0)
            .collect();
        let mut p = Pipeline::new(unscored(&Preset::default()));
        let mut out = FrameResult::default();
        assert!(p.run(&img, false, &mut out).is_ok());
        let ex = label_candidates(&out, &truth);
        assert_eq!(ex.len(), 2, "{:?}", out.blobs.iter().map(|b| b.bbox).collect::<Vec<_>>());
        let left = out.blobs.iter().position(|b| b.centroid_px[0] < 100.0).unwrap_or(9);
        assert!(ex[left].1 && !ex[1 - left].1);
    }

    #[test]
    fn a_second_piece_of_a_rock_is_not_a_rock_when_labelled_by_id() {
        // Two dark discs, the left one larger. Labelled as two rocks, both are rocks; labelled
        // as pieces of one rock (one id under both), only the piece that matches the rock's box
        // best is, as `cairn eval` counts the other as a false positive. Per pixel, both would be.
        let disc = |x: usize, y: usize, cx: f32, r: f32| (x as f32 - cx).powi(2) + (y as f32 - 50.0).powi(2) <= r * r;
        let img = RgbPlanes::from_fn(200, 100, |x, y| {
            if disc(x, y, 60.0, 16.0) || disc(x, y, 130.0, 10.0) { [0.3, 0.25, 0.2] } else { [0.7, 0.55, 0.42] }
        });
        let mut p = Pipeline::new(unscored(&Preset::default()));
        let mut out = FrameResult::default();
        assert!(p.run(&img, false, &mut out).is_ok());
        assert_eq!(out.blobs.len(), 2, "{:?}", out.blobs.iter().map(|b| b.bbox).collect::<Vec<_>>());
        let ids_of = |left: u16, right: u16| IdImage {
            width: 200,
            height: 100,
            ids: (0..200 * 100)
                .map(|i| {
                    let (x, y) = (i % 200, i / 200);
                    if disc(x, y, 60.0, 16.0) {
                        left
                    } else if disc(x, y, 130.0, 10.0) {
                        right
                    } else {
                        0
                    }
                })
                .collect(),
        };
        let big = out.blobs.iter().position(|b| b.centroid_px[0] < 100.0).unwrap_or(9);
        let two = label_candidates_by_id(&out, &ids_of(1, 2));
        assert!(two.iter().all(|e| e.1), "two rocks: both candidates are rocks");
        let one = label_candidates_by_id(&out, &ids_of(1, 1));
        assert!(one[big].1 && !one[1 - big].1, "one rock in two pieces: only the larger piece is the rock");
        let rock: Vec<bool> = ids_of(1, 1).ids.iter().map(|&v| v != 0).collect();
        assert!(label_candidates(&out, &rock).iter().all(|e| e.1), "per pixel, both pieces are on rock");
    }
}
