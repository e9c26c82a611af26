//! Pixel-level scores of binary (and saliency) maps against ground-truth rock masks: precision,
//! recall, F1 and IoU pooled over every pixel of the set (and the per-image mean F1), ROC AUC of
//! the saliency map per image, and its mean absolute error against the mask.
//!
//! Files: the truth folder holds `<stem>.png` (any channel >= 127 is rock, so yellow masks work);
//! the predictions folder holds `<stem>_binary.png` and optionally `<stem>_saliency.png`, as
//! `cairn run --save-maps` writes them.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};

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
    /// The same pooled counts if every pixel were marked rock (a reference floor).
    pub all_rock: PixelCounts,
    /// Images that could not be scored, with the reason.
    pub skipped: Vec<String>,
}

impl MaskEval {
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

/// Reads a mask or map image as grey 0..255 (the maximum over channels, so a yellow mask reads
/// as white).
fn read_grey(path: &Path) -> Result<(usize, usize, Vec<u8>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read", e))?;
    let img = ::image::load_from_memory(&bytes)
        .map_err(|e| Error::Decode { path: path.to_path_buf(), reason: e.to_string() })?;
    let rgb = img.to_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let px = rgb.pixels().map(|p| p.0[0].max(p.0[1]).max(p.0[2])).collect();
    Ok((w, h, px))
}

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

/// Scores every truth mask in `truth_dir` that has a `<stem>_binary.png` in `pred_dir`.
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
        let scored = (|| -> Result<ImageScore> {
            let (tw, th, t) = read_grey(&tpath)?;
            let truth: Vec<bool> = t.iter().map(|&v| v >= 127).collect();
            let (bw, bh, b) = read_grey(&bpath)?;
            if (bw, bh) != (tw, th) {
                return Err(Error::bad_input(&bpath, format!("is {bw}x{bh} but its mask is {tw}x{th}")));
            }
            let pred: Vec<bool> = b.iter().map(|&v| v >= 127).collect();
            let counts = PixelCounts::of(&pred, &truth);
            let spath = pred_dir.join(format!("{stem}_saliency.png"));
            let (mut auc, mut mae) = (None, None);
            if spath.exists() {
                let (sw, sh, s) = read_grey(&spath)?;
                if (sw, sh) != (tw, th) {
                    return Err(Error::bad_input(&spath, format!("is {sw}x{sh} but its mask is {tw}x{th}")));
                }
                let score: Vec<f32> = s.iter().map(|&v| f32::from(v) / 255.0).collect();
                auc = roc_auc(&score, &truth);
                let err: f64 =
                    score.iter().zip(&truth).map(|(&s, &t)| (f64::from(s) - f64::from(u8::from(t))).abs()).sum();
                mae = Some(err / score.len().max(1) as f64);
            }
            Ok(ImageScore { stem: stem.clone(), counts, auc, mae })
        })();
        match scored {
            Ok(s) => {
                ev.pooled.add(&s.counts);
                let c = &s.counts;
                ev.all_rock.add(&PixelCounts { tp: c.tp + c.fn_, fp: c.fp + c.tn, fn_: 0, tn: 0 });
                ev.images.push(s);
            }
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

    #[test]
    fn auc_is_one_for_a_perfect_ranking_half_for_ties_and_none_for_one_class() {
        assert_eq!(roc_auc(&[0.9, 0.8, 0.1, 0.2], &[true, true, false, false]), Some(1.0));
        assert_eq!(roc_auc(&[0.1, 0.2, 0.9, 0.8], &[true, true, false, false]), Some(0.0));
        assert_eq!(roc_auc(&[0.5, 0.5], &[true, false]), Some(0.5));
        assert_eq!(roc_auc(&[0.5, 0.5], &[true, true]), None);
    }
}
