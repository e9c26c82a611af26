//! Histogram equalisation of R, G and B separately (Yeomans et al. 2015, eq. 6-7): 256 bins, each
//! value mapped through the channel's cumulative histogram. Masked pixels do not count.

use super::Mask;
use crate::image::{Plane, RgbPlanes};

const BINS: usize = 256;

/// Equalises each channel of `src` into `dst` (resized as needed). With a mask, only pixels
/// outside it are counted; masked pixels are mapped through the same table.
pub fn equalise_rgb_into(src: &RgbPlanes, mask: Option<&Mask>, dst: &mut RgbPlanes, bins: &mut Vec<u8>) {
    dst.reshape(src.width(), src.height());
    let mask = mask.filter(|m| !m.is_empty() && m.size() == (src.width(), src.height()));
    for (s, d) in src.planes().into_iter().zip(dst.planes_mut()) {
        equalise_plane(s, mask, d, bins);
    }
}

/// Convenience wrapper returning a new image.
#[must_use]
pub fn equalise_rgb(src: &RgbPlanes, mask: Option<&Mask>) -> RgbPlanes {
    let mut dst = RgbPlanes::default();
    equalise_rgb_into(src, mask, &mut dst, &mut Vec::new());
    dst
}

/// Quantises [0, 1] to a bin (round to nearest, as an 8-bit image would hold it).
#[inline]
fn bin_of(v: f32) -> u8 {
    // `as u8` saturates and maps NaN to 0.
    (v * 255.0 + 0.5) as u8
}

fn equalise_plane(src: &Plane, mask: Option<&Mask>, dst: &mut Plane, bins: &mut Vec<u8>) {
    bins.clear();
    bins.extend(src.data().iter().map(|&v| bin_of(v)));

    // Four interleaved histograms break the store-to-load dependency between equal neighbours.
    let mut hist = [[0u32; BINS]; 4];
    let total = match mask {
        None => {
            let mut chunks = bins.chunks_exact(4);
            for c in &mut chunks {
                hist[0][c[0] as usize] += 1;
                hist[1][c[1] as usize] += 1;
                hist[2][c[2] as usize] += 1;
                hist[3][c[3] as usize] += 1;
            }
            for &b in chunks.remainder() {
                hist[0][b as usize] += 1;
            }
            bins.len()
        }
        Some(m) => {
            for (&b, &ex) in bins.iter().zip(m.excluded()) {
                hist[0][b as usize] += u32::from(!ex);
            }
            bins.len() - m.excluded_count()
        }
    };
    let lut = equalisation_lut(&hist, total);
    for (d, &b) in dst.data_mut().iter_mut().zip(bins.iter()) {
        *d = lut[b as usize];
    }
}

/// The mapping of eq. 7: bin k goes to (cdf(k) - cdf_min) / (N - cdf_min), in [0, 1], where
/// cdf_min is the count of the lowest occupied bin (so the darkest level maps to 0, as OpenCV's
/// `equalizeHist` does). A single-level channel maps to itself.
fn equalisation_lut(hist: &[[u32; BINS]; 4], total: usize) -> [f32; BINS] {
    let mut lut = [0.0f32; BINS];
    let counts: Vec<u64> = (0..BINS).map(|k| hist.iter().map(|h| u64::from(h[k])).sum()).collect();
    let first = counts.iter().position(|&c| c > 0);
    let Some(first) = first else {
        return identity_lut();
    };
    let cdf_min = counts[first];
    let denom = total as u64 - cdf_min;
    if denom == 0 {
        return identity_lut();
    }
    let mut cdf = 0u64;
    for (k, l) in lut.iter_mut().enumerate() {
        cdf += counts[k];
        // Round to one of 256 output levels, as an 8-bit equaliser does.
        let level = ((cdf.saturating_sub(cdf_min)) as f64 * 255.0 / denom as f64).round();
        *l = (level / 255.0) as f32;
    }
    lut
}

fn identity_lut() -> [f32; BINS] {
    let mut lut = [0.0f32; BINS];
    for (k, l) in lut.iter_mut().enumerate() {
        *l = k as f32 / 255.0;
    }
    lut
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::Region;

    fn histogram(p: &Plane) -> Vec<usize> {
        let mut h = vec![0; BINS];
        for &v in p.data() {
            h[bin_of(v) as usize] += 1;
        }
        h
    }

    #[test]
    fn equalisation_gives_a_flat_cumulative_histogram() {
        // A dark, low-contrast ramp: 256 x 64 pixels over levels 40..72, each level 512 pixels.
        let img = RgbPlanes::from_fn(256, 64, |x, _| {
            let v = (40 + x / 8) as f32 / 255.0;
            [v, v, v]
        });
        let eq = equalise_rgb(&img, None);
        let h = histogram(&eq.g);
        let total = (256 * 64) as f64;
        let mut cdf = 0.0;
        for (k, &c) in h.iter().enumerate() {
            cdf += c as f64;
            // The CDF of the output follows the identity line within one input level's share.
            let ideal = (k as f64 + 1.0) / 256.0;
            assert!((cdf / total - ideal).abs() <= 1.0 / 32.0 + 1e-9, "k={k}: {} vs {ideal}", cdf / total);
        }
        let (lo, hi) = eq.g.min_max();
        assert_eq!((lo, hi), (0.0, 1.0));
    }

    #[test]
    fn masked_pixels_do_not_count_in_the_histogram() {
        // Left half dark (what we care about), right half a bright rover part, masked.
        let img = RgbPlanes::from_fn(8, 2, |x, _| {
            let v = if x < 4 { [0.1, 0.2, 0.3, 0.4][x] } else { 1.0 };
            [v, v, v]
        });
        let mask = Mask::rasterise(&[Region::Rect { x0: 0.5, y0: 0.0, x1: 1.0, y1: 1.0 }], 8, 2);
        let eq = equalise_rgb(&img, Some(&mask));
        // Unmasked levels spread over the full range on their own.
        let row: Vec<f32> = eq.r.row(0)[..4].to_vec();
        assert_eq!(row[0], 0.0);
        assert_eq!(row[3], 1.0);
        assert!(row[1] > 0.2 && row[2] > 0.5);
    }

    #[test]
    fn a_constant_channel_is_left_alone() {
        let img = RgbPlanes::from_fn(5, 5, |_, _| [0.5, 0.0, 1.0]);
        let eq = equalise_rgb(&img, None);
        assert!(eq.r.data().iter().all(|&v| (v - 128.0 / 255.0).abs() < 1e-6));
        assert!(eq.g.data().iter().all(|&v| v == 0.0));
    }
}
