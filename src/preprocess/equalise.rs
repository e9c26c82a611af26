//! Histogram equalisation of R, G and B separately (Yeomans et al. 2015, eq. 6-7): 256 bins, each
//! value mapped through the channel's cumulative histogram. Masked pixels do not count.
//!
//! The output has 256 levels by construction, so it is an 8-bit image ([`RgbBytes`]).

use super::Mask;
use crate::image::{Plane, RgbBytes, RgbSource, RowScratch};

const BINS: usize = 256;

/// Equalises each channel of `src` into `dst` (resized as needed). With a mask, only pixels
/// outside it are counted; masked pixels are mapped through the same table.
pub fn equalise_rgb_into(src: &dyn RgbSource, mask: Option<&Mask>, dst: &mut RgbBytes) {
    let (w, h) = src.size();
    dst.reshape(w, h);
    let mask = mask.filter(|m| !m.is_empty() && m.size() == (w, h));
    if let Some(bytes) = src.as_bytes() {
        // 8-bit input is already quantised: count and map, as an 8-bit equaliser does.
        for (s, d) in bytes.planes.iter().zip(dst.planes.iter_mut()) {
            let lut = equalisation_lut(&histogram_u8(s, mask.map(Mask::excluded)));
            for (o, &v) in d.iter_mut().zip(s) {
                *o = lut[v as usize];
            }
        }
    } else if let Some(planes) = src.as_planes() {
        for (s, d) in planes.planes().into_iter().zip(dst.planes.iter_mut()) {
            equalise_plane(s, mask, d);
        }
    } else {
        let mut scratch = RowScratch::default();
        for y in 0..h {
            let rows = src.rows(y, &mut scratch);
            for (row, d) in rows.iter().zip(dst.planes.iter_mut()) {
                quantise_u8(row, &mut d[y * w..(y + 1) * w]);
            }
        }
        for d in &mut dst.planes {
            let lut = equalisation_lut(&histogram_u8(d, mask.map(Mask::excluded)));
            for v in d.iter_mut() {
                *v = lut[*v as usize];
            }
        }
    }
}

/// Convenience wrapper returning a new image.
#[must_use]
pub fn equalise_rgb(src: &dyn RgbSource, mask: Option<&Mask>) -> RgbBytes {
    let mut dst = RgbBytes::default();
    equalise_rgb_into(src, mask, &mut dst);
    dst
}

/// Quantises [0, 1] values to 8-bit levels: round to nearest (ties to even), negatives and NaN
/// to 0, above 1 to 255. Adding 2^23 puts the rounded integer in the low mantissa bits, which
/// vectorises where a float-to-int cast does not (5x faster here).
pub fn quantise_u8(src: &[f32], dst: &mut [u8]) {
    const MAGIC: f32 = 8_388_608.0; // 2^23
    for (d, &v) in dst.iter_mut().zip(src) {
        let f = v * 255.0;
        let f = if f > 0.0 { f } else { 0.0 };
        let f = if f < 255.0 { f } else { 255.0 };
        *d = (f + MAGIC).to_bits() as u8;
    }
}

/// A 256-bin histogram of bytes, counted into four interleaved tables so that runs of equal
/// values do not stall on one counter; `skip` marks pixels to leave out.
#[must_use]
pub fn histogram_u8(bins: &[u8], skip: Option<&[bool]>) -> [u64; BINS] {
    let mut h = [[0u32; BINS]; 4];
    match skip {
        None => {
            let mut chunks = bins.chunks_exact(4);
            for c in &mut chunks {
                h[0][c[0] as usize] += 1;
                h[1][c[1] as usize] += 1;
                h[2][c[2] as usize] += 1;
                h[3][c[3] as usize] += 1;
            }
            for &b in chunks.remainder() {
                h[0][b as usize] += 1;
            }
        }
        Some(skip) => {
            for (&b, &ex) in bins.iter().zip(skip) {
                h[0][b as usize] += u32::from(!ex);
            }
        }
    }
    let mut out = [0u64; BINS];
    for (k, o) in out.iter_mut().enumerate() {
        *o = h.iter().map(|t| u64::from(t[k])).sum();
    }
    out
}

fn equalise_plane(src: &Plane, mask: Option<&Mask>, dst: &mut [u8]) {
    quantise_u8(src.data(), dst);
    let hist = histogram_u8(dst, mask.map(Mask::excluded));
    let lut = equalisation_lut(&hist);
    for d in dst.iter_mut() {
        *d = lut[*d as usize];
    }
}

/// The mapping of eq. 7: level k goes to round(255 (cdf(k) - cdf_min) / (N - cdf_min)), where
/// cdf_min is the count of the lowest occupied level (so the darkest level maps to 0, as OpenCV's
/// `equalizeHist` does). A channel with a single level is left as it is.
fn equalisation_lut(hist: &[u64; BINS]) -> [u8; BINS] {
    let mut lut = [0u8; BINS];
    for (k, l) in lut.iter_mut().enumerate() {
        *l = k as u8;
    }
    let total: u64 = hist.iter().sum();
    let Some(first) = hist.iter().position(|&c| c > 0) else {
        return lut;
    };
    let cdf_min = hist[first];
    let denom = total - cdf_min;
    if denom == 0 {
        return lut;
    }
    let mut cdf = 0u64;
    for (k, l) in lut.iter_mut().enumerate() {
        cdf += hist[k];
        *l = ((cdf.saturating_sub(cdf_min)) as f64 * 255.0 / denom as f64).round() as u8;
    }
    lut
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::RgbPlanes;
    use crate::preprocess::Region;

    #[test]
    fn equalisation_gives_a_flat_cumulative_histogram() {
        // A dark, low-contrast ramp: 256 x 64 pixels over levels 40..72, each level 512 pixels.
        let img = RgbPlanes::from_fn(256, 64, |x, _| {
            let v = (40 + x / 8) as f32 / 255.0;
            [v, v, v]
        });
        let eq = equalise_rgb(&img, None);
        let h = histogram_u8(&eq.planes[1], None);
        let total = (256 * 64) as f64;
        let mut cdf = 0.0;
        for (k, &c) in h.iter().enumerate() {
            cdf += c as f64;
            // The CDF of the output follows the identity line within one input level's share.
            let ideal = (k as f64 + 1.0) / 256.0;
            assert!((cdf / total - ideal).abs() <= 1.0 / 32.0 + 1e-9, "k={k}: {} vs {ideal}", cdf / total);
        }
        let (lo, hi) = (eq.planes[1].iter().min(), eq.planes[1].iter().max());
        assert_eq!((lo, hi), (Some(&0), Some(&255)));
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
        let row = &eq.planes[0][..4];
        assert_eq!(row[0], 0);
        assert_eq!(row[3], 255);
        assert!(row[1] > 50 && row[2] > 128);
    }

    #[test]
    fn a_constant_channel_is_left_alone() {
        let img = RgbPlanes::from_fn(5, 5, |_, _| [0.5, 0.0, 1.0]);
        let eq = equalise_rgb(&img, None);
        assert!(eq.planes[0].iter().all(|&v| v == 128));
        assert!(eq.planes[1].iter().all(|&v| v == 0));
        assert!(eq.planes[2].iter().all(|&v| v == 255));
    }

    #[test]
    fn byte_and_float_inputs_equalise_identically() {
        let img = RgbPlanes::from_fn(37, 23, |x, y| {
            let v = ((x * 7 + y * 13) % 50 + 30) as f32 / 255.0;
            [v, v * 0.5, 1.0 - v]
        });
        let bytes = equalise_rgb(&img, None);
        let as_bytes = RgbBytes::from_planes(
            37,
            23,
            std::array::from_fn(|k| {
                let mut q = vec![0u8; 37 * 23];
                quantise_u8(img.planes()[k].data(), &mut q);
                q
            }),
        )
        .unwrap();
        assert_eq!(equalise_rgb(&as_bytes, None), bytes);
    }

    #[test]
    fn quantisation_rounds_and_saturates() {
        let mut out = [0u8; 6];
        quantise_u8(&[0.0, 1.0, 0.5, -3.0, 7.0, f32::NAN], &mut out);
        assert_eq!(out, [0, 255, 128, 0, 255, 0]);
    }
}
