//! Scoring a disparity map against ground truth, as the Middlebury tables do: over the pixels
//! where the truth is known (and, optionally, a mask says non-occluded), the share whose error
//! exceeds 1 and 2 px. A pixel the matcher left invalid counts as bad, so sparsity is not free.

use crate::stereo::{DisparityMap, is_valid};

/// Bad-pixel rates and errors of one map.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct DisparityScore {
    /// Pixels scored (truth known, inside the mask).
    pub scored_px: usize,
    /// Share with error > 1 px or invalid (%).
    pub bad1_pct: f64,
    /// Share with error > 2 px or invalid (%).
    pub bad2_pct: f64,
    /// Mean absolute error over the scored pixels the matcher gave (px).
    pub mae_px: f64,
    /// Share of scored pixels the matcher gave (%).
    pub density_pct: f64,
}

/// Scores `pred` against `truth` over the pixels where `mask` (if any) is set; `None` when the
/// sizes differ.
#[must_use]
pub fn score_disparity(pred: &DisparityMap, truth: &DisparityMap, mask: Option<&[bool]>) -> Option<DisparityScore> {
    if (pred.width(), pred.height()) != (truth.width(), truth.height()) {
        return None;
    }
    if mask.is_some_and(|m| m.len() != truth.data().len()) {
        return None;
    }
    let (mut n, mut bad1, mut bad2, mut given, mut abs_sum) = (0usize, 0usize, 0usize, 0usize, 0f64);
    for (i, (&p, &t)) in pred.data().iter().zip(truth.data()).enumerate() {
        if !is_valid(t) || mask.is_some_and(|m| !m[i]) {
            continue;
        }
        n += 1;
        if !is_valid(p) {
            bad1 += 1;
            bad2 += 1;
            continue;
        }
        given += 1;
        let e = f64::from((p - t).abs());
        abs_sum += e;
        bad1 += usize::from(e > 1.0);
        bad2 += usize::from(e > 2.0);
    }
    let pct = |k: usize| if n == 0 { 0.0 } else { 100.0 * k as f64 / n as f64 };
    Some(DisparityScore {
        scored_px: n,
        bad1_pct: pct(bad1),
        bad2_pct: pct(bad2),
        mae_px: if given == 0 { 0.0 } else { abs_sum / given as f64 },
        density_pct: pct(given),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_pixels_count_as_bad_and_unknown_truth_is_skipped() {
        let truth = DisparityMap::from_vec(5, 1, vec![10.0, 10.0, 10.0, 10.0, 0.0]).unwrap();
        let pred = DisparityMap::from_vec(5, 1, vec![10.5, 11.5, 13.0, 0.0, 4.0]).unwrap();
        let s = score_disparity(&pred, &truth, None).unwrap();
        assert_eq!(s.scored_px, 4);
        assert_eq!((s.bad1_pct, s.bad2_pct, s.density_pct), (75.0, 50.0, 75.0));
        assert!((s.mae_px - 5.0 / 3.0).abs() < 1e-9);
        let mask = [true, true, false, true, true];
        let s = score_disparity(&pred, &truth, Some(&mask)).unwrap();
        assert_eq!((s.scored_px, s.bad2_pct), (3, 100.0 / 3.0));
        assert_eq!(score_disparity(&DisparityMap::new(2, 2), &truth, None), None);
    }
}
