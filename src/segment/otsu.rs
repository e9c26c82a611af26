//! Otsu's threshold (Otsu 1979): the level that maximises the between-class variance
//! sigma_B^2(t) = w0(t) w1(t) (mu0(t) - mu1(t))^2 (Yeomans et al. 2015, eq. 1), over 256 bins.

use serde::{Deserialize, Serialize};

use crate::image::Plane;
use crate::preprocess::Mask;
use crate::preprocess::equalise::{histogram_u8, quantise_u8};

/// How the final map becomes a binary map. A pixel is salient when its value is at or above
/// the threshold.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum ThresholdMode {
    /// Otsu's level.
    Otsu,
    /// Otsu's level plus an offset in map units (-1..1); positive keeps less.
    OtsuOffset(f32),
    /// A fixed level in map units (0..1).
    Manual(f32),
    /// Hysteresis: regions must reach Otsu's level somewhere and take in every connected pixel
    /// down to this share of it (0..1), so a rock's fainter side stays with its brightest part
    /// and weaker rocks next to strong ones are not cut off at one global level.
    Hysteresis(f32),
}

impl Default for ThresholdMode {
    fn default() -> Self {
        ThresholdMode::Otsu
    }
}

/// A binary map, one byte per pixel (0 or 1).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct BinaryMap {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl BinaryMap {
    /// An all-zero map.
    #[must_use]
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![0; width * height] }
    }

    /// Wraps `data` (0 or 1 per pixel); `None` when the length does not match.
    #[must_use]
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Option<Self> {
        (data.len() == width * height).then_some(Self { width, height, data })
    }

    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }

    /// The salient pixels as a mask.
    #[must_use]
    pub fn foreground(&self) -> Vec<bool> {
        self.data().iter().map(|&v| v != 0).collect()
    }

    /// Row-major 0/1 values.
    #[must_use]
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// The pixels, row-major, 0 or 1 each (the map given up, no copy).
    #[must_use]
    pub fn into_vec(self) -> Vec<u8> {
        self.data
    }

    /// Row `y`.
    #[must_use]
    pub fn row(&self, y: usize) -> &[u8] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Number of set pixels.
    #[must_use]
    pub fn count(&self) -> usize {
        self.data.iter().map(|&v| v as usize).sum()
    }

    fn reshape(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(width * height, 0);
    }
}

/// Otsu's threshold on a 256-bin histogram: the bin t such that bins <= t form the background.
/// When several levels tie (an empty valley), the middle of the tied run is returned. `None`
/// when the histogram has fewer than two occupied bins.
#[must_use]
pub fn otsu_threshold(hist: &[u64; 256]) -> Option<u8> {
    let total: u64 = hist.iter().sum();
    let sum_all: f64 = hist.iter().enumerate().map(|(k, &c)| k as f64 * c as f64).sum();
    let (mut w0, mut sum0) = (0u64, 0.0f64);
    let mut best = -1.0f64;
    let (mut first, mut last) = (None, 0usize);
    for (t, &c) in hist.iter().enumerate().take(255) {
        w0 += c;
        sum0 += t as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0 || w1 == 0 {
            continue;
        }
        let (p0, p1) = (w0 as f64 / total as f64, w1 as f64 / total as f64);
        let mu0 = sum0 / w0 as f64;
        let mu1 = (sum_all - sum0) / w1 as f64;
        let var_b = p0 * p1 * (mu0 - mu1) * (mu0 - mu1);
        if var_b > best * (1.0 + 1e-12) {
            best = var_b;
            first = Some(t);
            last = t;
        } else if (var_b - best).abs() <= best * 1e-12 {
            last = t;
        }
    }
    first.map(|f| usize::midpoint(f, last) as u8)
}

/// Thresholds `map` into `dst` and returns the level used (map units). Masked pixels are never
/// set and do not count in Otsu's histogram. A map with a single level sets nothing.
pub fn threshold_into(map: &Plane, mode: ThresholdMode, mask: Option<&Mask>, dst: &mut BinaryMap) -> f32 {
    dst.reshape(map.width(), map.height());
    let mask = mask.filter(|m| !m.is_empty() && m.size() == (map.width(), map.height()));
    let level = match mode {
        ThresholdMode::Manual(v) => {
            binarise_f32(map, v, dst);
            v
        }
        ThresholdMode::Hysteresis(ratio) => {
            quantise_u8(map.data(), &mut dst.data);
            if let Some(t) = otsu_threshold(&histogram_u8(&dst.data, mask.map(Mask::excluded))) {
                let high = (f32::from(t) + 0.5) / 255.0;
                let set = super::instances::hysteresis(map.data(), map.width(), map.height(), high, high * ratio);
                for (d, s) in dst.data.iter_mut().zip(set) {
                    *d = u8::from(s);
                }
                high
            } else {
                dst.data.fill(0);
                f32::INFINITY
            }
        }
        ThresholdMode::Otsu | ThresholdMode::OtsuOffset(_) => {
            // The 8-bit levels go into the output buffer first, as an 8-bit conversion would.
            quantise_u8(map.data(), &mut dst.data);
            let t = otsu_threshold(&histogram_u8(&dst.data, mask.map(Mask::excluded)));
            let offset = if let ThresholdMode::OtsuOffset(o) = mode { o } else { 0.0 };
            match t {
                // Levels above t are salient: v rounds above t exactly when v >= (t + 0.5) / 255.
                Some(t) if offset == 0.0 => {
                    for d in &mut dst.data {
                        *d = u8::from(*d > t);
                    }
                    (f32::from(t) + 0.5) / 255.0
                }
                Some(t) => {
                    let level = (f32::from(t) + 0.5) / 255.0 + offset;
                    binarise_f32(map, level, dst);
                    level
                }
                None => {
                    dst.data.fill(0);
                    f32::INFINITY
                }
            }
        }
    };
    if let Some(m) = mask {
        for (d, &ex) in dst.data.iter_mut().zip(m.excluded()) {
            *d &= u8::from(!ex);
        }
    }
    level
}

fn binarise_f32(map: &Plane, level: f32, dst: &mut BinaryMap) {
    for (d, &v) in dst.data.iter_mut().zip(map.data()) {
        *d = u8::from(v >= level);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_splits_a_bimodal_histogram_at_the_valley() {
        let mut h = [0u64; 256];
        // Two Gaussian-ish modes at 60 and 190 with an empty valley between 90 and 160.
        for k in 30..=90 {
            h[k] = 100 - (k as i64 - 60).unsigned_abs() * 3;
        }
        for k in 160..=220 {
            h[k] = 50 - (k as i64 - 190).unsigned_abs();
        }
        let t = otsu_threshold(&h);
        assert!(t.is_some_and(|t| (90..160).contains(&t)), "{t:?}");
        // Every t in 90..=159 splits the same way; the middle of that run is returned.
        assert_eq!(t, Some(124));
    }

    #[test]
    fn otsu_on_two_levels_separates_them() {
        let mut h = [0u64; 256];
        h[10] = 500;
        h[11] = 3;
        h[200] = 20;
        let t = otsu_threshold(&h).unwrap_or(0);
        assert!((11..200).contains(&(t as usize)), "{t}");
    }

    #[test]
    fn a_flat_map_sets_no_pixel() {
        let mut b = BinaryMap::default();
        threshold_into(&Plane::filled(4, 4, 0.3), ThresholdMode::Otsu, None, &mut b);
        assert_eq!(b.count(), 0);
    }

    #[test]
    fn manual_and_offset_thresholds() {
        let map = Plane::from_fn(10, 1, |x, _| x as f32 / 9.0);
        let mut b = BinaryMap::default();
        let lvl = threshold_into(&map, ThresholdMode::Manual(0.5), None, &mut b);
        assert_eq!(lvl, 0.5);
        assert_eq!(b.data(), &[0, 0, 0, 0, 0, 1, 1, 1, 1, 1]);
        let plain = threshold_into(&map, ThresholdMode::Otsu, None, &mut b);
        let n_plain = b.count();
        let raised = threshold_into(&map, ThresholdMode::OtsuOffset(0.2), None, &mut b);
        assert!((raised - plain - 0.2).abs() < 1e-6);
        assert!(b.count() < n_plain);
    }

    #[test]
    fn hysteresis_keeps_the_faint_side_of_a_strong_region_and_drops_faint_regions_alone() {
        // A strong peak (1.0) with a faint shoulder (0.3) beside it, and a faint patch alone.
        let map = Plane::from_fn(12, 1, |x, _| match x {
            2 => 1.0,
            3 | 4 | 8 | 9 => 0.3,
            _ => 0.0,
        });
        let mut b = BinaryMap::default();
        threshold_into(&map, ThresholdMode::Hysteresis(0.4), None, &mut b);
        assert_eq!(b.data(), &[0, 0, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn masked_pixels_are_never_salient() {
        use crate::preprocess::{Mask, Region};
        let map = Plane::from_fn(4, 1, |x, _| if x % 2 == 0 { 1.0 } else { 0.0 });
        let mask = Mask::rasterise(&[Region::Rect { x0: 0.0, y0: 0.0, x1: 0.25, y1: 1.0 }], 4, 1);
        let mut b = BinaryMap::default();
        threshold_into(&map, ThresholdMode::Otsu, Some(&mask), &mut b);
        assert_eq!(b.data(), &[0, 0, 1, 0]);
    }
}
