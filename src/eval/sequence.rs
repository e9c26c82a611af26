//! Scoring `cairn run`'s hazards on a synthetic sequence against its `truth/`.
//!
//! Targets are the rocks a rover must see: in view with at least `min_visible_px` pixels, at
//! least `min_diameter_m` wide and within `max_range_m`. Other rocks in view are "don't care": a
//! hazard on one is neither right nor wrong. A hazard (status `kept`) matches a rock when their
//! boxes overlap with IoU ≥ 0.3 or the hazard's box centre lies on the rock's pixels; matching is
//! one to one, best overlap first.

use std::collections::HashMap;
use std::path::Path;

use serde::Deserialize;

use super::disparity::{DisparityScore, score_disparity};
use super::masks::box_iou;
use super::truth::IdImage;
use crate::error::{Error, Result};
use crate::image::LoadLimits;
use crate::stereo::DisparityMap;

/// Which rocks count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Targets {
    /// Narrowest rock that counts (m).
    pub min_diameter_m: f64,
    /// Farthest rock that counts (m).
    pub max_range_m: f64,
    /// Fewest visible pixels for a rock to count.
    pub min_visible_px: u32,
    /// Lowest rock that counts (m): the hazard rule's `min_height_m`.
    pub min_height_m: f64,
}

impl Targets {
    /// The rocks that count under a preset's hazard limits.
    #[must_use]
    pub fn for_hazards(h: &crate::hazard::HazardParams) -> Self {
        Self {
            min_diameter_m: h.min_diameter_m,
            max_range_m: h.max_range_m,
            min_visible_px: 50,
            min_height_m: h.min_height_m,
        }
    }
}

impl Default for Targets {
    fn default() -> Self {
        Self::for_hazards(&crate::hazard::HazardParams::default())
    }
}

#[derive(Deserialize)]
struct TruthFile {
    rocks: Vec<RockTruth>,
    frames: Vec<FrameTruth>,
}

#[derive(Deserialize)]
struct RockTruth {
    id: u32,
    diameter_m: f64,
    height_m: f64,
}

#[derive(Deserialize)]
struct FrameTruth {
    image: String,
    rocks: Vec<Visible>,
}

#[derive(Deserialize)]
#[allow(clippy::struct_field_names)] // the names of truth.json
struct Visible {
    id: u32,
    bbox: [u32; 4],
    visible_px: u32,
    centroid_cam_m: [f64; 3],
    range_m: f64,
}

/// Errors of the matched hazards within one range bin.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct RangeBin {
    /// Lower edge (m).
    pub from_m: f64,
    /// Upper edge (m).
    pub to_m: f64,
    /// Matched hazards with a position.
    pub n: usize,
    /// Mean position error (m).
    pub mean_err_m: f64,
    /// Mean position error over range.
    pub mean_rel_err: f64,
}

/// The scores of one run over one sequence.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SequenceScore {
    /// Frames scored.
    pub frames: usize,
    /// Target rocks over all frames.
    pub targets: usize,
    /// Targets matched.
    pub true_positives: usize,
    /// Hazards matching nothing.
    pub false_positives: usize,
    /// Precision.
    pub precision: f64,
    /// Recall.
    pub recall: f64,
    /// F1.
    pub f1: f64,
    /// False positives per frame.
    pub fp_per_frame: f64,
    /// Position errors by truth range: 0-2, 2-4, 4-6 m and beyond.
    pub range_bins: Vec<RangeBin>,
    /// Mean position error over all matched hazards with a position (m).
    pub mean_err_m: f64,
    /// Mean of error / range.
    pub mean_rel_err: f64,
    /// Median of error / range.
    pub median_rel_err: f64,
    /// Matched hazards without a position.
    pub matched_without_position: usize,
    /// Mean |diameter error| (m) and relative to the true diameter.
    pub diameter_err_m: f64,
    /// Mean |diameter error| / diameter.
    pub diameter_rel_err: f64,
    /// Median |diameter error| / diameter.
    pub diameter_median_rel_err: f64,
    /// Matched hazards whose box holds the box centres of more than one rock (of 50 px or more
    /// in view): boxes around a group, not a rock.
    pub multi_rock_boxes: usize,
    /// Mean |height error| (m).
    pub height_err_m: f64,
    /// Median |height error| (m).
    pub height_median_err_m: f64,
    /// Share of the matched hazards whose height was measured (not from the Golombek ratio).
    pub measured_height_share: f64,
    /// Full-frame disparity scores, over the frames where cairn matched the whole frame and its
    /// map was given.
    pub disparity: Option<DisparityScore>,
    /// Multiple-object tracking accuracy, 1 − (misses + false positives + ID switches) / targets
    /// (Bernardin & Stiefelhagen 2008); hazards without a confirmed track count as detections.
    pub mota: f64,
    /// ID switches: a target matched to another track than the last time it was matched.
    pub id_switches: usize,
    /// Identity F1 (Ristani et al. 2016): the share of detections with the right identity under
    /// the best one-to-one map between rocks and tracks.
    pub idf1: f64,
}

#[derive(Default)]
struct Acc {
    err: f64,
    rel: f64,
    n: usize,
}

/// Scores the JSONL `hazards` against `seq/truth/`; `maps` (from `cairn run --save-maps`) adds
/// the disparity scores of full-frame runs.
pub fn evaluate_sequence(seq: &Path, hazards: &Path, maps: Option<&Path>, targets: Targets) -> Result<SequenceScore> {
    let truth_path = seq.join("truth").join("truth.json");
    let text = std::fs::read_to_string(&truth_path).map_err(|e| Error::io(&truth_path, "cannot read truth", e))?;
    let truth: TruthFile = serde_json::from_str(&text)
        .map_err(|e| Error::content(&truth_path, Some((e.line(), e.column())), format!("not a truth file: {e}")))?;
    let rocks: HashMap<u32, &RockTruth> = truth.rocks.iter().map(|r| (r.id, r)).collect();
    let frames: HashMap<&str, &FrameTruth> = truth.frames.iter().map(|f| (f.image.as_str(), f)).collect();
    let lines = std::fs::read_to_string(hazards).map_err(|e| Error::io(hazards, "cannot read hazards", e))?;

    let mut s = SequenceScore::default();
    let edges = [0.0, 2.0, 4.0, 6.0, f64::INFINITY];
    let mut bins: Vec<Acc> = (0..4).map(|_| Acc::default()).collect();
    let (mut all, mut diam, mut diam_rel, mut height, mut sized) = (Acc::default(), 0.0, 0.0, 0.0, 0usize);
    let mut disparity_scores: Vec<DisparityScore> = Vec::new();
    // Identity bookkeeping: each target's last track, and (rock, track) co-occurrences.
    let mut last_track: HashMap<u32, u64> = HashMap::new();
    let mut together: HashMap<(u32, u64), usize> = HashMap::new();
    let mut predicted_total = 0usize;
    let mut diam_rels: Vec<f64> = Vec::new();
    let (mut rels, mut height_errs, mut measured) = (Vec::new(), Vec::new(), 0usize);
    for (ln, line) in lines.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let rec: serde_json::Value = serde_json::from_str(line)
            .map_err(|e| Error::content(hazards, Some((ln + 1, e.column())), format!("not a cairn JSONL line: {e}")))?;
        let image = rec["image"].as_str().unwrap_or_default();
        let Some(ft) = frames.get(image) else {
            return Err(Error::content(
                hazards,
                Some((ln + 1, 1)),
                format!("frame {image} is not in {}", truth_path.display()),
            ));
        };
        s.frames += 1;
        let stem = Path::new(image).file_stem().map(|x| x.to_string_lossy().into_owned()).unwrap_or_default();
        let ids_path = seq.join("truth").join(format!("{stem}_ids.png"));
        let ids = IdImage::load(&ids_path)?;
        let preds: Vec<&serde_json::Value> =
            rec["hazards"].as_array().map(|a| a.iter().filter(|h| h["status"] == "kept").collect()).unwrap_or_default();
        let is_target = |v: &Visible| {
            let (d, hgt) = rocks.get(&v.id).map_or((0.0, 0.0), |r| (r.diameter_m, r.height_m));
            v.visible_px >= targets.min_visible_px
                && d >= targets.min_diameter_m
                && hgt >= targets.min_height_m
                && v.range_m <= targets.max_range_m
        };
        let boxes: Vec<Option<([u32; 4], [f64; 2])>> = preds
            .iter()
            .map(|h| {
                let c = &h["centre_px"];
                bbox(&h["bbox"]).map(|b| (b, [c[0].as_f64().unwrap_or(-1.0), c[1].as_f64().unwrap_or(-1.0)]))
            })
            .collect();
        let truth_boxes: Vec<(u32, [u32; 4])> = ft.rocks.iter().map(|v| (v.id, v.bbox)).collect();
        let mut pred_used = vec![false; preds.len()];
        for (pi, ti) in match_to_rocks(&boxes, &truth_boxes, &ids) {
            pred_used[pi] = true;
            let v = &ft.rocks[ti];
            if !is_target(v) {
                continue; // a don't-care rock: neither right nor wrong
            }
            s.true_positives += 1;
            let h = preds[pi];
            if let Some([x, y, w, hh]) = bbox(&h["bbox"]) {
                let inside = ft
                    .rocks
                    .iter()
                    .filter(|r| r.visible_px >= targets.min_visible_px)
                    .filter(|r| {
                        let (cx, cy) = (
                            f64::from(r.bbox[0]) + f64::from(r.bbox[2]) / 2.0,
                            f64::from(r.bbox[1]) + f64::from(r.bbox[3]) / 2.0,
                        );
                        cx >= f64::from(x) && cx <= f64::from(x + w) && cy >= f64::from(y) && cy <= f64::from(y + hh)
                    })
                    .count();
                if inside > 1 {
                    s.multi_rock_boxes += 1;
                }
            }
            if let Some(tid) = h["track_id"].as_u64() {
                if last_track.insert(v.id, tid).is_some_and(|old| old != tid) {
                    s.id_switches += 1;
                }
                *together.entry((v.id, tid)).or_default() += 1;
            }
            let Some(p) = point(&h["position_cam_m"]) else {
                s.matched_without_position += 1;
                continue;
            };
            let t = v.centroid_cam_m;
            let err = ((p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2) + (p[2] - t[2]).powi(2)).sqrt();
            let rel = err / v.range_m.max(1e-9);
            let b = edges.windows(2).position(|w| v.range_m >= w[0] && v.range_m < w[1]).unwrap_or(3);
            rels.push(rel);
            for acc in [&mut bins[b], &mut all] {
                acc.err += err;
                acc.rel += rel;
                acc.n += 1;
            }
            if let (Some(dp), Some(rock)) = (h["diameter_m"].as_f64(), rocks.get(&v.id)) {
                diam += (dp - rock.diameter_m).abs();
                diam_rel += (dp - rock.diameter_m).abs() / rock.diameter_m;
                diam_rels.push((dp - rock.diameter_m).abs() / rock.diameter_m);
                let he = (h["height_m"].as_f64().unwrap_or(0.0) - rock.height_m).abs();
                height += he;
                height_errs.push(he);
                measured += usize::from(h["height_source"] == "measured");
                sized += 1;
            }
        }
        s.targets += ft.rocks.iter().filter(|v| is_target(v)).count();
        s.false_positives += pred_used.iter().filter(|u| !**u).count();
        // Hazards counted by IDF1: the false positives and the true positives (not those on
        // don't-care rocks).
        predicted_total += pred_used.iter().filter(|u| !**u).count();
        if let Some(dir) = maps
            && rec["disparity_source"] == "sgm_full"
        {
            let pred_path = dir.join(format!("{stem}_disparity.png"));
            let truth_disp = seq.join("disparity").join(format!("{stem}.png"));
            if pred_path.is_file() && truth_disp.is_file() {
                let pred = DisparityMap::load(&pred_path, LoadLimits::default())?;
                let tr = DisparityMap::load(&truth_disp, LoadLimits::default())?;
                if let Some(sc) = score_disparity(&pred, &tr, None) {
                    disparity_scores.push(sc);
                }
            }
        }
    }
    if s.frames == 0 {
        return Err(Error::bad_input(hazards, "no frames"));
    }
    predicted_total += s.true_positives;
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let misses = s.targets - s.true_positives;
    s.mota =
        if s.targets == 0 { 0.0 } else { 1.0 - (misses + s.false_positives + s.id_switches) as f64 / s.targets as f64 };
    // IDF1: the best one-to-one map of rocks to tracks by frames together.
    let rock_ids: Vec<u32> = {
        let mut v: Vec<u32> = together.keys().map(|k| k.0).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let track_ids: Vec<u64> = {
        let mut v: Vec<u64> = together.keys().map(|k| k.1).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let idtp = if rock_ids.is_empty() {
        0
    } else {
        let cost: Vec<Vec<f64>> = rock_ids
            .iter()
            .map(|r| track_ids.iter().map(|t| -(together.get(&(*r, *t)).copied().unwrap_or(0) as f64)).collect())
            .collect();
        crate::track::assign(&cost)
            .iter()
            .enumerate()
            .filter_map(|(ri, ti)| ti.map(|ti| together.get(&(rock_ids[ri], track_ids[ti])).copied().unwrap_or(0)))
            .sum::<usize>()
    };
    let denom = s.targets + predicted_total;
    s.idf1 = if denom == 0 { 0.0 } else { 2.0 * idtp as f64 / denom as f64 };
    let predicted = s.true_positives + s.false_positives;
    s.precision = ratio(s.true_positives, predicted);
    s.recall = ratio(s.true_positives, s.targets);
    s.f1 = if s.precision + s.recall > 0.0 { 2.0 * s.precision * s.recall / (s.precision + s.recall) } else { 0.0 };
    s.fp_per_frame = ratio(s.false_positives, s.frames);
    s.range_bins = bins
        .iter()
        .enumerate()
        .map(|(i, a)| RangeBin {
            from_m: edges[i],
            to_m: edges[i + 1],
            n: a.n,
            mean_err_m: if a.n > 0 { a.err / a.n as f64 } else { 0.0 },
            mean_rel_err: if a.n > 0 { a.rel / a.n as f64 } else { 0.0 },
        })
        .collect();
    s.mean_err_m = if all.n > 0 { all.err / all.n as f64 } else { 0.0 };
    s.mean_rel_err = if all.n > 0 { all.rel / all.n as f64 } else { 0.0 };
    if sized > 0 {
        s.diameter_err_m = diam / sized as f64;
        s.diameter_rel_err = diam_rel / sized as f64;
        diam_rels.sort_by(f64::total_cmp);
        s.diameter_median_rel_err = diam_rels[diam_rels.len() / 2];
        s.height_err_m = height / sized as f64;
        height_errs.sort_by(f64::total_cmp);
        s.height_median_err_m = height_errs[height_errs.len() / 2];
        s.measured_height_share = measured as f64 / sized as f64;
    }
    if !rels.is_empty() {
        rels.sort_by(f64::total_cmp);
        s.median_rel_err = rels[rels.len() / 2];
    }
    if !disparity_scores.is_empty() {
        let n = disparity_scores.len() as f64;
        let mean = |f: fn(&DisparityScore) -> f64| disparity_scores.iter().map(f).sum::<f64>() / n;
        s.disparity = Some(DisparityScore {
            scored_px: disparity_scores.iter().map(|d| d.scored_px).sum(),
            bad1_pct: mean(|d| d.bad1_pct),
            bad2_pct: mean(|d| d.bad2_pct),
            mae_px: mean(|d| d.mae_px),
            density_pct: mean(|d| d.density_pct),
        });
    }
    Ok(s)
}

/// Matches boxes (box, centre in pixels; `None`: no box) to rocks (id, box) one to one as the
/// scorer counts: a pair when the boxes overlap at IoU ≥ 0.3 or the box centre lies on the rock's
/// pixels in `ids`, best first, a centre on the rock before any overlap. Returns (box, rock)
/// index pairs, best first.
#[must_use]
pub fn match_to_rocks(
    boxes: &[Option<([u32; 4], [f64; 2])>],
    rocks: &[(u32, [u32; 4])],
    ids: &IdImage,
) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (pi, &(pb, [cu, cv])) in boxes.iter().enumerate().filter_map(|(i, b)| b.as_ref().map(|b| (i, b))) {
        let (cu, cv) = (cu.round(), cv.round());
        let centre_id = if cu >= 0.0 && cv >= 0.0 { ids.get(cu as usize, cv as usize) } else { None };
        for (ti, &(id, tb)) in rocks.iter().enumerate() {
            let iou = box_iou(pb, tb);
            let on_rock = centre_id.is_some_and(|c| u32::from(c) == id);
            if iou >= 0.3 || on_rock {
                pairs.push((iou + if on_rock { 1.0 } else { 0.0 }, pi, ti));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut box_used, mut rock_used) = (vec![false; boxes.len()], vec![false; rocks.len()]);
    pairs
        .into_iter()
        .filter(|&(_, pi, ti)| {
            let free = !box_used[pi] && !rock_used[ti];
            if free {
                box_used[pi] = true;
                rock_used[ti] = true;
            }
            free
        })
        .map(|(_, pi, ti)| (pi, ti))
        .collect()
}

fn bbox(v: &serde_json::Value) -> Option<[u32; 4]> {
    let a = v.as_array()?;
    let g = |i: usize| a.get(i).and_then(serde_json::Value::as_u64).map(|x| x as u32);
    Some([g(0)?, g(1)?, g(2)?, g(3)?])
}

fn point(v: &serde_json::Value) -> Option<[f64; 3]> {
    let a = v.as_array()?;
    let g = |i: usize| a.get(i).and_then(serde_json::Value::as_f64);
    Some([g(0)?, g(1)?, g(2)?])
}
