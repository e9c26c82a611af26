//! Grey 8-bit images for matching, and the census transform (Zabih & Woodfill 1994).
//!
//! A census code holds one bit per comparison inside a window around the pixel. Windows of up to
//! 33 pixels compare every pixel with the centre (dense census); larger ones compare each pixel
//! with its mirror image through the centre (centre-symmetric census, Spangenberg et al. 2013),
//! which halves the bits and ignores noise at the centre. Either way a code fits 32 bits, and the
//! Hamming distance of two codes is the matching cost. Census ignores gain and offset
//! differences between the two cameras, which rover stereo pairs always have.

use serde::{Deserialize, Serialize};

use crate::image::RgbSource;

/// An 8-bit grey image.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Grey8 {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl Grey8 {
    /// An image from row-major bytes.
    #[must_use]
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Option<Self> {
        (data.len() == width * height).then_some(Self { width, height, data })
    }

    /// An image from a function of (x, y).
    #[must_use]
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> u8) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Self { width, height, data }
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

    /// Row-major bytes.
    #[must_use]
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// Row `y`.
    #[must_use]
    pub fn row(&self, y: usize) -> &[u8] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// `src` at half its size into `self`, each pixel the rounded mean of a 2×2 block (an odd
    /// last row or column is dropped), reusing the buffer.
    pub fn set_half_of(&mut self, src: &Grey8) {
        let (w, h) = (src.width / 2, src.height / 2);
        self.width = w;
        self.height = h;
        self.data.clear();
        for y in 0..h {
            let (a, b) = (src.row(2 * y), src.row(2 * y + 1));
            self.data.extend((0..w).map(|x| {
                let s = u16::from(a[2 * x]) + u16::from(a[2 * x + 1]) + u16::from(b[2 * x]) + u16::from(b[2 * x + 1]);
                ((s + 2) / 4) as u8
            }));
        }
    }

    /// The intensity (r + g + b) / 3 of `img`, rounded to 8 bits, into `self`.
    pub fn set_from(&mut self, img: &dyn RgbSource) {
        let (w, h) = img.size();
        self.width = w;
        self.height = h;
        self.data.clear();
        self.data.resize(w * h, 0);
        if let Some(b) = img.as_bytes() {
            for y in 0..h {
                let [r, g, bl] = b.rows(y);
                let dst = &mut self.data[y * w..(y + 1) * w];
                for (((d, &r), &g), &bl) in dst.iter_mut().zip(r).zip(g).zip(bl) {
                    // (r + g + b + 1) / 3 rounded, in integers: exact for 8-bit input.
                    *d = ((u16::from(r) + u16::from(g) + u16::from(bl) + 1) / 3) as u8;
                }
            }
            return;
        }
        let mut scratch = crate::image::RowScratch::default();
        let mut row = vec![0.0f32; w];
        for y in 0..h {
            img.grey_row(y, &mut scratch, &mut row);
            for (d, &v) in self.data[y * w..(y + 1) * w].iter_mut().zip(&row) {
                *d = (v * 255.0 + 0.5).clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// The census window, width × height, both odd.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CensusWindow {
    /// Window width (odd, 3..=9).
    pub width: u32,
    /// Window height (odd, 3..=9).
    pub height: u32,
}

impl Default for CensusWindow {
    fn default() -> Self {
        // 9x7 centre-symmetric: 31 bits, the window of Spangenberg et al.'s embedded SGM.
        Self { width: 9, height: 7 }
    }
}

impl CensusWindow {
    /// Checks the size; the message says what is allowed.
    pub fn validate(&self) -> Result<(), String> {
        let ok = |v: u32| v % 2 == 1 && (3..=9).contains(&v);
        if !ok(self.width) || !ok(self.height) || self.width * self.height > 65 {
            return Err(format!(
                "census window {}x{} must be odd sizes from 3 to 9 with at most 65 pixels (9x7 is the largest)",
                self.width, self.height
            ));
        }
        Ok(())
    }

    /// True when every pixel is compared with the centre.
    #[must_use]
    pub fn is_dense(&self) -> bool {
        self.width * self.height - 1 <= 32
    }

    /// Bits per code, the largest possible matching cost.
    #[must_use]
    pub fn bits(&self) -> u32 {
        let n = self.width * self.height - 1;
        if self.is_dense() { n } else { n / 2 }
    }

    /// Half-width and half-height.
    #[must_use]
    pub fn radii(&self) -> (usize, usize) {
        ((self.width / 2) as usize, (self.height / 2) as usize)
    }

    /// The compared pairs as offsets (dx_a, dy_a, dx_b, dy_b): bit = I(a) < I(b).
    fn pairs(self) -> Vec<[isize; 4]> {
        let (rx, ry) = self.radii();
        let (rx, ry) = (rx as isize, ry as isize);
        let mut out = Vec::new();
        for dy in -ry..=ry {
            for dx in -rx..=rx {
                if (dx, dy) == (0, 0) {
                    continue;
                }
                if self.is_dense() {
                    out.push([dx, dy, 0, 0]);
                } else if (dy, dx) < (0, 0) {
                    // Each mirror pair once: the half before the centre in raster order.
                    out.push([dx, dy, -dx, -dy]);
                }
            }
        }
        out
    }
}

/// Census codes of a rectangle of an image, computed on an edge-replicated copy so that windows
/// reaching past the image border stay defined.
#[derive(Clone, Debug, Default)]
pub struct Census {
    padded: Vec<u8>,
    pw: usize,
    rx: usize,
    ry: usize,
    window: Option<CensusWindow>,
    pairs: Vec<[isize; 4]>,
}

impl Census {
    /// Prepares `img` for windows of `window`.
    pub fn prepare(&mut self, img: &Grey8, window: CensusWindow) {
        let (rx, ry) = window.radii();
        if self.window != Some(window) {
            self.pairs = window.pairs();
            self.window = Some(window);
        }
        let (w, h) = (img.width(), img.height());
        let (pw, ph) = (w + 2 * rx, h + 2 * ry);
        self.padded.clear();
        self.padded.resize(pw * ph, 0);
        for py in 0..ph {
            let sy = py.saturating_sub(ry).min(h.saturating_sub(1));
            let src = img.row(sy);
            let dst = &mut self.padded[py * pw..(py + 1) * pw];
            dst[rx..rx + w].copy_from_slice(src);
            let (first, last) = (src.first().copied().unwrap_or(0), src.last().copied().unwrap_or(0));
            dst[..rx].fill(first);
            dst[rx + w..].fill(last);
        }
        self.pw = pw;
        self.rx = rx;
        self.ry = ry;
    }

    /// Codes of columns `x0..x1` of row `y`, into `out` (`x1 − x0` long). Always inlined, so
    /// that the matcher's AVX-512 and AVX2 builds vectorise it with their instructions.
    #[inline(always)]
    #[allow(clippy::inline_always)]
    pub fn row(&self, y: usize, x0: usize, x1: usize, out: &mut [u32]) {
        let n = x1 - x0;
        let out = &mut out[..n];
        out.fill(0);
        let (pw, rx, ry) = (self.pw, self.rx as isize, self.ry as isize);
        let at = |dx: isize, dy: isize| {
            let start = ((y as isize + ry + dy) as usize) * pw + (x0 as isize + rx + dx) as usize;
            &self.padded[start..start + n]
        };
        for &[ax, ay, bx, by] in &self.pairs {
            let (a, b) = (at(ax, ay), at(bx, by));
            for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
                *o = (*o << 1) | u32::from(a < b);
            }
        }
    }

    /// Sum and sum of squares of the grey levels over the window at each of columns `x0..x1`
    /// of row `y`: the local contrast for the texture check.
    pub fn window_std(&self, y: usize, x0: usize, x1: usize, out: &mut [f32]) {
        let n = x1 - x0;
        let (pw, rx, ry) = (self.pw, self.rx, self.ry);
        let (ww, wh) = (2 * rx + 1, 2 * ry + 1);
        let count = (ww * wh) as f32;
        let mut col_sum = vec![0u32; n + 2 * rx];
        let mut col_sq = vec![0u32; n + 2 * rx];
        for dy in 0..wh {
            let row = &self.padded[(y + dy) * pw + x0..(y + dy) * pw + x0 + n + 2 * rx];
            for ((s, q), &v) in col_sum.iter_mut().zip(col_sq.iter_mut()).zip(row) {
                let v = u32::from(v);
                *s += v;
                *q += v * v;
            }
        }
        let (mut s, mut q) = (0u32, 0u32);
        for i in 0..ww - 1 {
            s += col_sum[i];
            q += col_sq[i];
        }
        for (x, o) in out[..n].iter_mut().enumerate() {
            s += col_sum[x + ww - 1];
            q += col_sq[x + ww - 1];
            let mean = s as f32 / count;
            *o = (q as f32 / count - mean * mean).max(0.0).sqrt();
            s -= col_sum[x];
            q -= col_sq[x];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn codes(img: &Grey8, window: CensusWindow, y: usize) -> Vec<u32> {
        let mut c = Census::default();
        c.prepare(img, window);
        let mut out = vec![0; img.width()];
        c.row(y, 0, img.width(), &mut out);
        out
    }

    #[test]
    fn window_sizes_give_the_documented_bit_counts() {
        assert_eq!(CensusWindow { width: 5, height: 5 }.bits(), 24);
        assert_eq!(CensusWindow { width: 9, height: 7 }.bits(), 31);
        assert_eq!(CensusWindow { width: 7, height: 7 }.bits(), 24);
        assert_eq!(CensusWindow { width: 3, height: 3 }.bits(), 8);
        assert!(CensusWindow { width: 9, height: 9 }.validate().is_err());
        assert!(CensusWindow { width: 4, height: 5 }.validate().is_err());
        assert_eq!(CensusWindow::default().validate(), Ok(()));
        for w in [CensusWindow { width: 5, height: 5 }, CensusWindow::default()] {
            assert_eq!(w.pairs().len() as u32, w.bits());
        }
    }

    #[test]
    fn a_flat_image_has_all_zero_codes_and_a_bright_centre_sets_every_dense_bit() {
        let flat = Grey8::from_fn(12, 9, |_, _| 100);
        assert!(codes(&flat, CensusWindow::default(), 4).iter().all(|&c| c == 0));
        let spot = Grey8::from_fn(12, 9, |x, y| if (x, y) == (6, 4) { 200 } else { 100 });
        let c = codes(&spot, CensusWindow { width: 5, height: 5 }, 4);
        assert_eq!(c[6], (1 << 24) - 1, "every neighbour is darker than the centre");
        // The pixel left of the spot sees it once, at offset (+1, 0): not a "darker" bit.
        assert_eq!(c[5].count_ones(), 0);
    }

    #[test]
    fn codes_are_shift_invariant_and_borders_are_replicated() {
        let img = Grey8::from_fn(40, 11, |x, y| ((x * 37 + y * 91) % 251) as u8);
        let shifted = Grey8::from_fn(40, 11, |x, y| if x >= 3 { ((((x - 3) * 37) + y * 91) % 251) as u8 } else { 0 });
        let (a, b) = (codes(&img, CensusWindow::default(), 5), codes(&shifted, CensusWindow::default(), 5));
        for x in 10..32 {
            assert_eq!(a[x], b[x + 3]);
        }
        // A row computed in part equals the same columns of the whole row.
        let mut c = Census::default();
        c.prepare(&img, CensusWindow::default());
        let mut part = vec![0; 7];
        c.row(0, 30, 37, &mut part);
        assert_eq!(part, codes(&img, CensusWindow::default(), 0)[30..37]);
    }

    #[test]
    fn window_std_is_zero_on_flat_ground_and_matches_a_direct_sum() {
        let img = Grey8::from_fn(20, 10, |x, y| ((x * 13 + y * 7) % 50) as u8);
        let mut c = Census::default();
        let win = CensusWindow { width: 5, height: 3 };
        c.prepare(&img, win);
        let mut out = vec![0.0; 20];
        c.window_std(4, 0, 20, &mut out);
        for x in 2..18 {
            let vals: Vec<f32> = (3..6)
                .flat_map(|y| (x - 2..x + 3).map(move |xx| (xx, y)))
                .map(|(xx, y)| f32::from(img.row(y)[xx]))
                .collect();
            let m = vals.iter().sum::<f32>() / 15.0;
            let sd = (vals.iter().map(|v| (v - m) * (v - m)).sum::<f32>() / 15.0).sqrt();
            assert!((out[x] - sd).abs() < 1e-3, "x {x}: {} vs {sd}", out[x]);
        }
        let flat = Grey8::from_fn(20, 10, |_, _| 7);
        c.prepare(&flat, win);
        c.window_std(4, 0, 20, &mut out);
        assert!(out.iter().all(|&s| s == 0.0));
    }
}
