//! Dyadic Gaussian pyramids (Burt & Adelson 1983) as Itti, Koch & Niebur use them: each level
//! is the one below smoothed with the separable 5-tap binomial kernel [1 4 6 4 1] / 16 and
//! decimated by two, `((w + 1) / 2) x ((h + 1) / 2)` as OpenCV's `pyrDown`, borders reflected
//! (reflect-101).

use crate::image::{Plane, reflect101};

/// Levels in an Itti pyramid: 0 is the input, 8 is 1/256 of it.
pub const LEVELS: usize = 9;

const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];

/// The size of the level above a `w` x `h` level.
#[must_use]
pub fn down_size(w: usize, h: usize) -> (usize, usize) {
    (w.div_ceil(2).max(1), h.div_ceil(2).max(1))
}

/// Row-by-row builder of one pyramid step: rows of the source are fed in order, filtered and
/// decimated along x at once; [`PyrDown::finish`] filters and decimates along y.
#[derive(Clone, Debug, Default)]
pub struct PyrDown {
    src: (usize, usize),
    tmp: Plane,
    even: Vec<f32>,
    odd: Vec<f32>,
}

impl PyrDown {
    /// Starts a step from a `w` x `h` level.
    pub fn begin(&mut self, w: usize, h: usize) {
        self.src = (w, h);
        self.tmp.reshape(down_size(w, h).0, h);
    }

    /// Filters and decimates source row `y` along x.
    pub fn push_row(&mut self, y: usize, row: &[f32]) {
        let w = self.src.0;
        let dw = down_size(w, 1).0;
        // Split into even and odd samples, each with one reflected sample either side, so that
        // out[x] = k0 (e[x-1] + e[x+1]) + k1 (o[x-1] + o[x]) + k2 e[x] runs over contiguous data.
        let e = &mut self.even;
        let o = &mut self.odd;
        let half = w / 2;
        e.resize(dw + 2, 0.0);
        o.resize(dw + 1, 0.0);
        e[0] = row[reflect101(-2, w)];
        o[0] = row[reflect101(-1, w)];
        for (x, pair) in row.chunks_exact(2).enumerate() {
            e[x + 1] = pair[0];
            o[x + 1] = pair[1];
        }
        if w % 2 == 1 {
            e[half + 1] = row[w - 1];
            o[half + 1] = row[reflect101(w as isize, w)];
        }
        e[dw + 1] = row[reflect101(2 * dw as isize, w)];
        filter_row(&mut self.tmp.row_mut(y)[..dw], e, o);
    }

    /// Filters and decimates along y into `dst`.
    pub fn finish(&self, dst: &mut Plane) {
        let (w, h) = self.src;
        let (dw, dh) = down_size(w, h);
        dst.reshape(dw, dh);
        for y in 0..dh {
            let c = 2 * y as isize;
            let rows: [&[f32]; 5] = std::array::from_fn(|i| self.tmp.row(reflect101(c + i as isize - 2, h)));
            filter_column(dst.row_mut(y), rows);
        }
    }

    /// One whole step.
    pub fn apply(&mut self, src: &Plane, dst: &mut Plane) {
        self.begin(src.width(), src.height());
        for y in 0..src.height() {
            self.push_row(y, src.row(y));
        }
        self.finish(dst);
    }
}

/// One row of the filter along x: `e` holds the even samples and `o` the odd ones, each with one
/// reflected sample either side (`e[x + 1]` is sample 2x; `o[x]` is 2x − 1 and `o[x + 1]` 2x + 1).
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn filter_row(out: &mut [f32], e: &[f32], o: &[f32]) {
    let dw = out.len();
    let (e0, e1, e2) = (&e[..dw], &e[1..=dw], &e[2..dw + 2]);
    let (o0, o1) = (&o[..dw], &o[1..=dw]);
    for x in 0..dw {
        out[x] = K[0] * (e0[x] + e2[x]) + K[1] * (o0[x] + o1[x]) + K[2] * e1[x];
    }
}

/// One output row of the filter along y from its five source rows.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn filter_column(out: &mut [f32], rows: [&[f32]; 5]) {
    for (x, o) in out.iter_mut().enumerate() {
        *o = K[0] * (rows[0][x] + rows[4][x]) + K[1] * (rows[1][x] + rows[3][x]) + K[2] * rows[2][x];
    }
}

/// Bilinear sampling of `src` at `(x * scale + offset, y * scale + offset)` for every pixel
/// of a `w` x `h` output, edges clamped.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn sample_affine(src: &Plane, w: usize, h: usize, scale: (f64, f64), offset: (f64, f64), dst: &mut Plane) {
    dst.reshape(w, h);
    let (sw, sh) = (src.width(), src.height());
    if sw == 0 || sh == 0 {
        dst.data_mut().fill(0.0);
        return;
    }
    let axis = |n_out: usize, n_in: usize, s: f64, o: f64| -> Vec<(usize, usize, f32)> {
        (0..n_out)
            .map(|i| {
                let p = (i as f64 * s + o).clamp(0.0, (n_in - 1) as f64);
                let a = (p.floor() as usize).min(n_in - 1);
                (a, (a + 1).min(n_in - 1), (p - a as f64) as f32)
            })
            .collect()
    };
    let xs = axis(w, sw, scale.0, offset.0);
    let ys = axis(h, sh, scale.1, offset.1);
    for (y, &(y0, y1, fy)) in ys.iter().enumerate() {
        let (r0, r1) = (src.row(y0), src.row(y1));
        for (d, &(x0, x1, fx)) in dst.row_mut(y).iter_mut().zip(&xs) {
            let top = r0[x0] + (r0[x1] - r0[x0]) * fx;
            let bottom = r1[x0] + (r1[x1] - r1[x0]) * fx;
            *d = top + (bottom - top) * fy;
        }
    }
}

/// Interpolates level `s` of a pyramid to the grid of level `c < s` (size `w` x `h`): the
/// surround of the centre-surround operator. Level-l pixel x sits at input coordinate x * 2^l
/// (pyrDown keeps the even samples), so level-c pixel x samples level s at x / 2^(s-c).
pub fn interpolate_down_levels(src: &Plane, levels_apart: usize, w: usize, h: usize, dst: &mut Plane) {
    let k = 1.0 / f64::from(1u32 << levels_apart);
    sample_affine(src, w, h, (k, k), (0.0, 0.0), dst);
}

/// Resamples a level-`l` map onto the centre-aligned grid of the same size that plain
/// bilinear upsampling to `full_w` x `full_h` expects: output pixel X stands for input pixel
/// (X + 0.5) * full / n - 0.5, which lies at level coordinate ((X + 0.5) * full / n - 0.5) / 2^l.
pub fn to_centre_aligned(src: &Plane, level: usize, full_w: usize, full_h: usize, dst: &mut Plane) {
    let (n_w, n_h) = (src.width().max(1), src.height().max(1));
    let p = f64::from(1u32 << level);
    let sx = full_w as f64 / n_w as f64 / p;
    let sy = full_h as f64 / n_h as f64 / p;
    sample_affine(src, n_w, n_h, (sx, sy), (0.5 * sx - 0.5 / p, 0.5 * sy - 0.5 / p), dst);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pyramid_sizes_for_odd_and_tiny_inputs() {
        let mut sizes = vec![(641usize, 479usize)];
        for _ in 1..LEVELS {
            let (w, h) = *sizes.last().unwrap();
            sizes.push(down_size(w, h));
        }
        assert_eq!(sizes, [(641, 479), (321, 240), (161, 120), (81, 60), (41, 30), (21, 15), (11, 8), (6, 4), (3, 2)]);
        assert_eq!(down_size(1, 1), (1, 1));
        assert_eq!(down_size(2, 1), (1, 1));
        let mut p = PyrDown::default();
        for (w, h) in [(1, 1), (2, 3), (3, 1), (5, 5), (7, 2)] {
            let src = Plane::from_fn(w, h, |x, y| (x + 2 * y) as f32);
            let mut dst = Plane::default();
            p.apply(&src, &mut dst);
            assert_eq!((dst.width(), dst.height()), down_size(w, h));
            assert!(dst.data().iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn a_constant_stays_constant_and_a_ramp_keeps_its_slope() {
        let mut p = PyrDown::default();
        let mut dst = Plane::default();
        p.apply(&Plane::filled(9, 7, 0.25), &mut dst);
        assert!(dst.data().iter().all(|&v| (v - 0.25).abs() < 1e-6));
        // The binomial kernel is symmetric: a linear ramp is reproduced at the decimated centres.
        p.apply(&Plane::from_fn(16, 4, |x, _| x as f32), &mut dst);
        for x in 1..7 {
            assert!((dst.get(x, 1).unwrap() - 2.0 * x as f32).abs() < 1e-5);
        }
    }

    #[test]
    fn level_interpolation_follows_the_pyramid_sampling_grid() {
        // Level s holds x at input coordinate 4x (two levels up): sampling it back at level c
        // gives x / 4 exactly.
        let coarse = Plane::from_fn(4, 1, |x, _| (4 * x) as f32);
        let mut fine = Plane::default();
        interpolate_down_levels(&coarse, 2, 13, 1, &mut fine);
        for x in 0..13 {
            assert!((fine.get(x, 0).unwrap() - (x as f32).min(12.0)).abs() < 1e-5, "{x}");
        }
    }

    #[test]
    fn centre_alignment_undoes_the_pyramid_shift() {
        // A level-4 map of a ramp in input coordinates: value = input x of each sample (16 X).
        let lvl = Plane::from_fn(8, 1, |x, _| (16 * x) as f32);
        let mut c = Plane::default();
        to_centre_aligned(&lvl, 4, 128, 16, &mut c);
        // Centre-aligned pixel X stands for input x = 16 X + 7.5.
        for x in 0..7 {
            assert!((c.get(x, 0).unwrap() - (16.0 * x as f32 + 7.5)).abs() < 1e-4);
        }
    }

    #[test]
    fn reflect101_mirrors_without_repeating_the_edge() {
        let idx: Vec<usize> = (-3..8).map(|i| reflect101(i, 5)).collect();
        assert_eq!(idx, [3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1]);
    }
}
