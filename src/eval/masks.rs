//! Scores of binary (and saliency) maps against ground-truth rock masks.
//!
//! Pixel level: precision, recall, F1 and IoU pooled over every pixel of the set (and the
//! per-image mean F1), ROC AUC of the saliency map per image, and its mean absolute error.
//!
//! Object level: ground-truth rocks are the 8-connected components of the mask and predicted
//! objects those of the binary map (with the instance stage's id map beside it, one object per
//! instance even where rocks touch), both ignoring specks under 0.02 % of the image. Rocks and
//! blobs are matched one to one, greedily in decreasing order of box IoU, a pair qualifying at
//! IoU >= 0.3; an unmatched blob is a false positive, an unmatched rock a miss. The same is
//! scored for hazard-sized objects alone (over 1 % of the image area, on both sides).
//!
//! Files: the truth folder holds `<stem>.png` (any channel >= 127 is rock, so yellow masks work);
//! the predictions folder holds `<stem>_binary.png` and optionally `<stem>_saliency.png`, as
//! `cairn run --save-maps` writes them.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::image::Plane;
use crate::segment::{BinaryMap, BlobFinder, BlobLimits};

/// Confusion counts over pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct PixelCounts {
    /// Rock marked rock.
    pub tp: u64,
    /// Ground marked rock.
    pub fp: u64,
    /// Rock marked ground.
    pub fn_: u64,
    /// Ground marked ground.
    pub tn: u64,
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

impl PixelCounts {
    /// Counts `pred` against `truth`.
    #[must_use]
    pub fn of(pred: &[bool], truth: &[bool]) -> Self {
        let mut c = Self::default();
        for (&p, &t) in pred.iter().zip(truth) {
            match (p, t) {
                (true, true) => c.tp += 1,
                (true, false) => c.fp += 1,
                (false, true) => c.fn_ += 1,
                (false, false) => c.tn += 1,
            }
        }
        c
    }

    /// Adds another set of counts.
    pub fn add(&mut self, o: &Self) {
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
        self.tn += o.tn;
    }

    /// TP / (TP + FP); 0 when nothing is predicted.
    #[must_use]
    pub fn precision(&self) -> f64 {
        ratio(self.tp, self.tp + self.fp)
    }

    /// TP / (TP + FN); 0 when there is no rock.
    #[must_use]
    pub fn recall(&self) -> f64 {
        ratio(self.tp, self.tp + self.fn_)
    }

    /// 2 TP / (2 TP + FP + FN).
    #[must_use]
    pub fn f1(&self) -> f64 {
        ratio(2 * self.tp, 2 * self.tp + self.fp + self.fn_)
    }

    /// TP / (TP + FP + FN).
    #[must_use]
    pub fn iou(&self) -> f64 {
        ratio(self.tp, self.tp + self.fp + self.fn_)
    }
}

/// Components smaller than this fraction of the image are specks, not rocks.
pub const SPECK_FRACTION: f64 = 0.0002;
/// Components larger than this fraction of the image are hazard-sized.
pub const HAZARD_FRACTION: f64 = 0.01;
/// Box IoU at which a blob and a rock may be matched.
pub const MATCH_IOU: f64 = 0.3;

/// Object-level counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ObjectCounts {
    /// Rocks matched by a blob.
    pub tp: u64,
    /// Blobs matching no rock.
    pub fp: u64,
    /// Rocks matched by no blob.
    pub fn_: u64,
}

impl ObjectCounts {
    /// Adds another set of counts.
    pub fn add(&mut self, o: &Self) {
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
    }

    /// Matched blobs over all blobs.
    #[must_use]
    pub fn precision(&self) -> f64 {
        ratio(self.tp, self.tp + self.fp)
    }

    /// Matched rocks over all rocks.
    #[must_use]
    pub fn recall(&self) -> f64 {
        ratio(self.tp, self.tp + self.fn_)
    }

    /// 2 TP / (2 TP + FP + FN).
    #[must_use]
    pub fn f1(&self) -> f64 {
        ratio(2 * self.tp, 2 * self.tp + self.fp + self.fn_)
    }
}

/// IoU of two (x, y, w, h) boxes.
#[must_use]
pub fn box_iou(a: [u32; 4], b: [u32; 4]) -> f64 {
    let (ax1, ay1, bx1, by1) = (a[0] + a[2], a[1] + a[3], b[0] + b[2], b[1] + b[3]);
    let iw = ax1.min(bx1).saturating_sub(a[0].max(b[0]));
    let ih = ay1.min(by1).saturating_sub(a[1].max(b[1]));
    let inter = u64::from(iw) * u64::from(ih);
    let union = u64::from(a[2]) * u64::from(a[3]) + u64::from(b[2]) * u64::from(b[3]) - inter;
    ratio(inter, union)
}

/// One-to-one greedy matching in decreasing box IoU; returns the counts.
#[must_use]
pub fn match_objects(truth: &[[u32; 4]], pred: &[[u32; 4]]) -> ObjectCounts {
    let tp = matched_pairs(truth, pred).len() as u64;
    ObjectCounts { tp, fp: pred.len() as u64 - tp, fn_: truth.len() as u64 - tp }
}

/// The (truth, prediction) pairs of the one-to-one greedy matching in decreasing box IoU, each
/// pair at IoU ≥ 0.3.
#[must_use]
pub fn matched_pairs(truth: &[[u32; 4]], pred: &[[u32; 4]]) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, &t) in truth.iter().enumerate() {
        for (j, &p) in pred.iter().enumerate() {
            let iou = box_iou(t, p);
            if iou >= MATCH_IOU {
                pairs.push((iou, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let (mut used_t, mut used_p) = (vec![false; truth.len()], vec![false; pred.len()]);
    let mut matched = Vec::new();
    for (_, i, j) in pairs {
        if !used_t[i] && !used_p[j] {
            used_t[i] = true;
            used_p[j] = true;
            matched.push((i, j));
        }
    }
    matched
}

/// Boxes of the 8-connected components of `map` with at least `min_area` pixels.
#[must_use]
pub fn component_boxes(map: &[bool], w: usize, h: usize, min_area: u32) -> Vec<[u32; 4]> {
    let Some(bin) = BinaryMap::from_vec(w, h, map.iter().map(|&b| u8::from(b)).collect()) else {
        return Vec::new();
    };
    let mut blobs = Vec::new();
    BlobFinder::default().find(
        &bin,
        &Plane::default(),
        &BlobLimits { min_area_px: min_area, max_area_px: None },
        &mut blobs,
    );
    blobs.into_iter().filter(|b| b.area_px >= min_area).map(|b| b.bbox).collect()
}

/// Scores one image: `pred` and `truth` are per-pixel flags of the same `w` x `h` frame, and
/// `saliency` (values in [0, 1]) is optional.
#[must_use]
pub fn score_image(
    stem: &str,
    w: usize,
    h: usize,
    truth: &[bool],
    pred: &[bool],
    saliency: Option<&[f32]>,
) -> ImageScore {
    score_image_objects(stem, w, h, truth, pred, None, saliency)
}

/// [`score_image`] with the predicted objects given as boxes (the instance stage's candidates,
/// which may touch) instead of the components of `pred`; specks are left out as there.
#[must_use]
pub fn score_image_objects(
    stem: &str,
    w: usize,
    h: usize,
    truth: &[bool],
    pred: &[bool],
    pred_objects: Option<&[([u32; 4], u32)]>,
    saliency: Option<&[f32]>,
) -> ImageScore {
    let counts = PixelCounts::of(pred, truth);
    let area = (w * h) as f64;
    let speck = (SPECK_FRACTION * area).ceil() as u32;
    let hazard = (HAZARD_FRACTION * area).ceil() as u32;
    let t_boxes = component_boxes(truth, w, h, speck.max(1));
    let p_boxes = match pred_objects {
        Some(objs) => objs.iter().filter(|(_, a)| *a >= speck.max(1)).map(|(b, _)| *b).collect(),
        None => component_boxes(pred, w, h, speck.max(1)),
    };
    let big = |b: &[u32; 4], m: &[bool]| -> bool {
        // Area of the component is not kept with the box; count its pixels inside the box.
        let mut n = 0u32;
        for y in b[1]..b[1] + b[3] {
            let row = &m[y as usize * w..];
            n += row[b[0] as usize..(b[0] + b[2]) as usize].iter().map(|&v| u32::from(v)).sum::<u32>();
        }
        n >= hazard
    };
    let t_big: Vec<[u32; 4]> = t_boxes.iter().copied().filter(|b| big(b, truth)).collect();
    let p_big: Vec<[u32; 4]> = p_boxes.iter().copied().filter(|b| big(b, pred)).collect();
    let objects = match_objects(&t_boxes, &p_boxes);
    let hazard_objects = match_objects(&t_big, &p_big);
    let (auc, mae) = match saliency {
        Some(s) => {
            let err: f64 = s.iter().zip(truth).map(|(&s, &t)| (f64::from(s) - f64::from(u8::from(t))).abs()).sum();
            (roc_auc(s, truth), Some(err / s.len().max(1) as f64))
        }
        None => (None, None),
    };
    ImageScore { stem: stem.to_string(), counts, objects, hazard_objects, auc, mae }
}

/// ROC AUC of `score` (in [0, 1]) for separating `truth`, from 256-bin histograms (ties count
/// half). `None` when the truth has only one class.
#[must_use]
pub fn roc_auc(score: &[f32], truth: &[bool]) -> Option<f64> {
    let mut pos = [0u64; 256];
    let mut neg = [0u64; 256];
    for (&s, &t) in score.iter().zip(truth) {
        let b = (s.clamp(0.0, 1.0) * 255.0 + 0.5) as usize;
        if t {
            pos[b] += 1;
        } else {
            neg[b] += 1;
        }
    }
    let (np, nn): (u64, u64) = (pos.iter().sum(), neg.iter().sum());
    if np == 0 || nn == 0 {
        return None;
    }
    // P(score_pos > score_neg) + P(equal) / 2.
    let mut neg_below = 0u64;
    let mut acc = 0.0f64;
    for b in 0..256 {
        acc += pos[b] as f64 * (neg_below as f64 + 0.5 * neg[b] as f64);
        neg_below += neg[b];
    }
    Some(acc / (np as f64 * nn as f64))
}

/// One image's scores.
#[derive(Clone, Debug, Serialize)]
pub struct ImageScore {
    /// The image stem.
    pub stem: String,
    /// Pixel counts of the binary map.
    pub counts: PixelCounts,
    /// Object counts.
    pub objects: ObjectCounts,
    /// Object counts for hazard-sized rocks and blobs alone.
    pub hazard_objects: ObjectCounts,
    /// ROC AUC of the saliency map, when one was found and the truth has both classes.
    pub auc: Option<f64>,
    /// Mean absolute error of the saliency map against the 0/1 mask.
    pub mae: Option<f64>,
}

/// Scores of a whole set.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MaskEval {
    /// Per image, in file-name order.
    pub images: Vec<ImageScore>,
    /// Pooled over all pixels.
    pub pooled: PixelCounts,
    /// Object counts over all images.
    pub objects: ObjectCounts,
    /// Object counts for hazard-sized objects over all images.
    pub hazard_objects: ObjectCounts,
    /// Reference: every pixel marked rock (one blob, the whole frame).
    pub all_rock: Reference,
    /// Reference: nothing marked.
    pub nothing: Reference,
    /// Images that could not be scored, with the reason.
    pub skipped: Vec<String>,
}

/// The scores of a reference prediction.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Reference {
    /// Pixel counts.
    pub pixels: PixelCounts,
    /// Object counts.
    pub objects: ObjectCounts,
}

impl MaskEval {
    /// Adds one image's scores, with its reference predictions.
    pub fn push(&mut self, score: ImageScore, w: usize, h: usize, truth: &[bool]) {
        self.pooled.add(&score.counts);
        self.objects.add(&score.objects);
        self.hazard_objects.add(&score.hazard_objects);
        let all = vec![true; truth.len()];
        let none = vec![false; truth.len()];
        for (reference, pred) in [(&mut self.all_rock, &all), (&mut self.nothing, &none)] {
            let s = score_image("", w, h, truth, pred, None);
            reference.pixels.add(&s.counts);
            reference.objects.add(&s.objects);
        }
        self.images.push(score);
    }

    /// False positive blobs per image.
    #[must_use]
    pub fn fp_per_image(&self) -> f64 {
        ratio(self.objects.fp, self.images.len() as u64)
    }

    /// The figure a tuner maximises: the mean of object F1 and pooled pixel F1.
    #[must_use]
    pub fn objective(&self) -> f64 {
        0.5 * (self.objects.f1() + self.pooled.f1())
    }

    /// Mean of the per-image F1.
    #[must_use]
    pub fn mean_f1(&self) -> f64 {
        mean(self.images.iter().map(|s| s.counts.f1()))
    }

    /// Mean of the per-image AUC over images that have one.
    #[must_use]
    pub fn mean_auc(&self) -> Option<f64> {
        let v: Vec<f64> = self.images.iter().filter_map(|s| s.auc).collect();
        (!v.is_empty()).then(|| mean(v.into_iter()))
    }

    /// Mean of the per-image MAE over images that have one.
    #[must_use]
    pub fn mean_mae(&self) -> Option<f64> {
        let v: Vec<f64> = self.images.iter().filter_map(|s| s.mae).collect();
        (!v.is_empty()).then(|| mean(v.into_iter()))
    }
}

fn mean(it: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in it {
        s += v;
        n += 1;
    }
    if n == 0 { 0.0 } else { s / n as f64 }
}

/// Reads a mask or map image as grey in [0, 1], the maximum over channels (so a yellow mask
/// reads as white), through the engine's loader and its decoding limits.
pub fn read_grey(path: &Path) -> Result<(usize, usize, Vec<f32>)> {
    let img = crate::image::load_rgb(path, crate::image::LoadLimits::default())?;
    let (w, h) = (img.rgb.width(), img.rgb.height());
    let planes = img.rgb.to_planes();
    let [r, g, b] = planes.planes();
    let px = r.data().iter().zip(g.data()).zip(b.data()).map(|((&r, &g), &b)| r.max(g).max(b)).collect();
    Ok((w, h, px))
}

/// A mask or binary map as per-pixel flags: any channel at or above 127 / 255 is set.
pub fn read_flags(path: &Path) -> Result<(usize, usize, Vec<bool>)> {
    let (w, h, v) = read_grey(path)?;
    Ok((w, h, v.into_iter().map(|v| v >= MASK_LEVEL).collect()))
}

/// The level at or above which a mask pixel is rock.
const MASK_LEVEL: f32 = 127.0 / 255.0;

fn image_stems(dir: &Path) -> Result<Vec<(String, PathBuf)>> {
    let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, "cannot read folder", e))?;
    let mut out: Vec<(String, PathBuf)> = rd
        .filter_map(std::result::Result::ok)
        .map(|e| e.path())
        .filter(|p| crate::image::is_image_path(p))
        .filter_map(|p| Some((p.file_stem()?.to_string_lossy().into_owned(), p)))
        .collect();
    out.sort();
    Ok(out)
}

/// The box and pixel count of each non-zero id of a row-major id image `w` wide.
#[must_use]
pub fn id_boxes(ids: &[u16], w: usize) -> Vec<([u32; 4], u32)> {
    let mut acc: std::collections::BTreeMap<u16, [u32; 5]> = std::collections::BTreeMap::new();
    for (i, &id) in ids.iter().enumerate() {
        if id == 0 {
            continue;
        }
        let (x, y) = ((i % w) as u32, (i / w) as u32);
        let e = acc.entry(id).or_insert([x, y, x, y, 0]);
        e[0] = e[0].min(x);
        e[1] = e[1].min(y);
        e[2] = e[2].max(x);
        e[3] = e[3].max(y);
        e[4] += 1;
    }
    acc.values().map(|e| ([e[0], e[1], e[2] - e[0] + 1, e[3] - e[1] + 1], e[4])).collect()
}

/// Scores every truth mask in `truth_dir` that has a `<stem>_binary.png` in `pred_dir`. Where a
/// `<stem>_instances.png` (the instance stage's id map) lies beside it, its hazards are the
/// predicted objects and pixels, one object per id even where rocks touch.
pub fn evaluate_dirs(truth_dir: &Path, pred_dir: &Path) -> Result<MaskEval> {
    let mut ev = MaskEval::default();
    let truths = image_stems(truth_dir)?;
    if truths.is_empty() {
        return Err(Error::bad_input(truth_dir, "no mask images (PNG, JPEG, TIFF) in the folder"));
    }
    for (stem, tpath) in truths {
        let bpath = pred_dir.join(format!("{stem}_binary.png"));
        if !bpath.exists() {
            ev.skipped.push(format!("{}: no prediction for this mask", bpath.display()));
            continue;
        }
        let scored = (|| -> Result<(ImageScore, usize, usize, Vec<bool>)> {
            let (tw, th, truth) = read_flags(&tpath)?;
            let (bw, bh, mut pred) = read_flags(&bpath)?;
            if (bw, bh) != (tw, th) {
                return Err(Error::bad_input(&bpath, format!("is {bw}x{bh} but its mask is {tw}x{th}")));
            }
            let ipath = pred_dir.join(format!("{stem}_instances.png"));
            let objects = if ipath.exists() {
                let ids = super::truth::IdImage::load(&ipath)?;
                if (ids.width, ids.height) != (tw, th) {
                    return Err(Error::bad_input(
                        &ipath,
                        format!("is {}x{} but its mask is {tw}x{th}", ids.width, ids.height),
                    ));
                }
                pred = ids.ids.iter().map(|&v| v != 0).collect();
                Some(id_boxes(&ids.ids, tw))
            } else {
                None
            };
            let spath = pred_dir.join(format!("{stem}_saliency.png"));
            let saliency = if spath.exists() {
                let (sw, sh, s) = read_grey(&spath)?;
                if (sw, sh) != (tw, th) {
                    return Err(Error::bad_input(&spath, format!("is {sw}x{sh} but its mask is {tw}x{th}")));
                }
                Some(s)
            } else {
                None
            };
            Ok((
                score_image_objects(&stem, tw, th, &truth, &pred, objects.as_deref(), saliency.as_deref()),
                tw,
                th,
                truth,
            ))
        })();
        match scored {
            Ok((s, w, h, truth)) => ev.push(s, w, h, &truth),
            Err(e) => ev.skipped.push(e.to_string()),
        }
    }
    Ok(ev)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_scores_on_a_hand_made_case() {
        let truth = [true, true, false, false, true, false];
        let pred = [true, false, true, false, true, false];
        let c = PixelCounts::of(&pred, &truth);
        assert_eq!(c, PixelCounts { tp: 2, fp: 1, fn_: 1, tn: 2 });
        assert!((c.precision() - 2.0 / 3.0).abs() < 1e-12);
        assert!((c.recall() - 2.0 / 3.0).abs() < 1e-12);
        assert!((c.f1() - 2.0 / 3.0).abs() < 1e-12);
        assert!((c.iou() - 0.5).abs() < 1e-12);
    }

    fn boxes_image(w: usize, h: usize, rects: &[[usize; 4]]) -> Vec<bool> {
        let mut m = vec![false; w * h];
        for r in rects {
            for y in r[1]..r[1] + r[3] {
                for x in r[0]..r[0] + r[2] {
                    m[y * w + x] = true;
                }
            }
        }
        m
    }

    #[test]
    fn object_matching_on_constructed_masks() {
        // 100 x 100 image: three rocks; the prediction finds two (one well, one shifted), misses
        // one, adds one false blob, and a speck (below 0.02 % = 2 px) that does not count.
        let truth = boxes_image(100, 100, &[[10, 10, 20, 20], [60, 10, 10, 10], [10, 70, 15, 15]]);
        let pred = boxes_image(100, 100, &[[12, 12, 20, 20], [63, 13, 10, 10], [50, 60, 8, 8], [90, 90, 1, 1]]);
        let s = score_image("x", 100, 100, &truth, &pred, None);
        // IoU of the first pair = 324 / 476 = 0.68; of the second = 49 / 151 = 0.32: both match.
        assert_eq!(s.objects, ObjectCounts { tp: 2, fp: 1, fn_: 1 });
        assert!((s.objects.f1() - 4.0 / 6.0).abs() < 1e-12);
        // Hazard-sized (at least 1 % = 100 px): all three rocks (400, 100, 225 px) and the two
        // matching blobs (400, 100 px), not the 64 px false blob.
        assert_eq!(s.hazard_objects, ObjectCounts { tp: 2, fp: 0, fn_: 1 });
    }

    #[test]
    fn matching_is_one_to_one_and_prefers_the_best_pair() {
        let truth = [[0, 0, 10, 10], [8, 0, 10, 10]];
        let pred = [[1, 0, 10, 10]];
        let c = match_objects(&truth, &pred);
        assert_eq!(c, ObjectCounts { tp: 1, fp: 0, fn_: 1 });
        assert!((box_iou([0, 0, 10, 10], [5, 0, 10, 10]) - 50.0 / 150.0).abs() < 1e-12);
        assert_eq!(box_iou([0, 0, 2, 2], [5, 5, 2, 2]), 0.0);
    }

    #[test]
    fn references_score_as_expected() {
        let truth = boxes_image(10, 10, &[[0, 0, 5, 10]]);
        let mut ev = MaskEval::default();
        let s = score_image("x", 10, 10, &truth, &truth, None);
        ev.push(s, 10, 10, &truth);
        assert_eq!(ev.pooled.f1(), 1.0);
        assert_eq!(ev.objects, ObjectCounts { tp: 1, fp: 0, fn_: 0 });
        // Whole frame marked: pixel precision 0.5; its one box has IoU 0.5 with the rock.
        assert!((ev.all_rock.pixels.precision() - 0.5).abs() < 1e-12);
        assert_eq!(ev.all_rock.objects, ObjectCounts { tp: 1, fp: 0, fn_: 0 });
        assert_eq!(ev.nothing.objects, ObjectCounts { tp: 0, fp: 0, fn_: 1 });
    }

    #[test]
    fn auc_is_one_for_a_perfect_ranking_half_for_ties_and_none_for_one_class() {
        assert_eq!(roc_auc(&[0.9, 0.8, 0.1, 0.2], &[true, true, false, false]), Some(1.0));
        assert_eq!(roc_auc(&[0.1, 0.2, 0.9, 0.8], &[true, true, false, false]), Some(0.0));
        assert_eq!(roc_auc(&[0.5, 0.5], &[true, false]), Some(0.5));
        assert_eq!(roc_auc(&[0.5, 0.5], &[true, true]), None);
    }
}
