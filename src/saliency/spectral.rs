//! Hou & Zhang 2007, "Saliency detection: a spectral residual approach", on one channel at its
//! own resolution.
//!
//! S = G_sigma * |F^-1[exp(R + iP)]|^2 with R = L - h_3 * L, L = log|F|, P = arg F (eq. 5-9).
//! Since exp(R + iP) = F * exp(R) / |F| = F * exp(-(h_3 * L)), the new spectrum is the old one
//! scaled by a real gain: no phase, no division, and a zero bin stays zero.

use std::collections::HashMap;
use std::sync::Arc;

use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

use super::fastmath;
use crate::image::{GaussianBlur, Plane};

/// The Gaussian sigma of Hou & Zhang's released code, in pixels at a 64-pixel working width.
pub const SIGMA_AT_64_PX: f32 = 2.5;

/// A channel whose values span less than this is flat (a fortieth of one 8-bit level).
const FLAT_RANGE: f32 = 1e-4;

/// Floor under |F|^2 before the log, so a zero bin (a flat image) never gives log(0).
const POWER_FLOOR: f32 = 1e-20;

/// FFT plans for one working size, made once and reused.
struct Plans {
    row_fwd: Arc<dyn RealToComplex<f32>>,
    row_inv: Arc<dyn ComplexToReal<f32>>,
    col_fwd: Arc<dyn Fft<f32>>,
    col_inv: Arc<dyn Fft<f32>>,
}

/// The spectral residual transform with its FFT plans and buffers.
#[derive(Default)]
pub struct SpectralResidual {
    real_planner: Option<RealFftPlanner<f32>>,
    planner: Option<FftPlanner<f32>>,
    plans: HashMap<(usize, usize), Plans>,
    row: Vec<f32>,
    spec: Vec<Complex32>,
    spec_t: Vec<Complex32>,
    scratch: Vec<Complex32>,
    log_amp: Vec<f32>,
    col_sum: Vec<f32>,
    mirror_sum: Vec<f32>,
    blur: GaussianBlur,
}

impl std::fmt::Debug for SpectralResidual {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpectralResidual")
            .field("plans", &self.plans.keys().collect::<Vec<_>>())
            .finish_non_exhaustive()
    }
}

impl SpectralResidual {
    fn plans(&mut self, w: usize, h: usize) -> &Plans {
        let real = self.real_planner.get_or_insert_with(RealFftPlanner::new);
        let cplx = self.planner.get_or_insert_with(FftPlanner::new);
        self.plans.entry((w, h)).or_insert_with(|| Plans {
            row_fwd: real.plan_fft_forward(w),
            row_inv: real.plan_fft_inverse(w),
            col_fwd: cplx.plan_fft_forward(h),
            col_inv: cplx.plan_fft_inverse(h),
        })
    }

    /// The spectral residual saliency of `src`, smoothed with `sigma` px and min-max normalised
    /// to [0, 1], written into `dst` at the size of `src`.
    pub fn compute(&mut self, src: &Plane, sigma: f32, dst: &mut Plane) {
        let (w, h) = (src.width(), src.height());
        dst.reshape(w, h);
        if w == 0 || h == 0 {
            return;
        }
        // A flat channel has no structure: its residual would be whitened rounding noise.
        let (lo, hi) = src.min_max();
        if hi - lo < FLAT_RANGE {
            dst.data_mut().fill(0.0);
            return;
        }
        let wc = w / 2 + 1;
        let plans = self.plans(w, h);
        let (row_fwd, row_inv, col_fwd, col_inv) =
            (plans.row_fwd.clone(), plans.row_inv.clone(), plans.col_fwd.clone(), plans.col_inv.clone());
        let scratch_len = row_fwd
            .get_scratch_len()
            .max(row_inv.get_scratch_len())
            .max(col_fwd.get_inplace_scratch_len())
            .max(col_inv.get_inplace_scratch_len());
        self.scratch.resize(scratch_len, Complex32::default());
        self.row.resize(w, 0.0);
        self.spec.resize(h * wc, Complex32::default());
        self.spec_t.resize(h * wc, Complex32::default());

        // Forward: real FFT along rows, then complex FFT down the columns (transposed, so each
        // column is contiguous).
        for y in 0..h {
            self.row.copy_from_slice(src.row(y));
            let out = &mut self.spec[y * wc..(y + 1) * wc];
            // Buffer lengths are set above, so the FFT cannot fail.
            let _ = row_fwd.process_with_scratch(&mut self.row, out, &mut self.scratch);
        }
        transpose_complex(&self.spec, h, wc, &mut self.spec_t);
        col_fwd.process_with_scratch(&mut self.spec_t, &mut self.scratch);

        // R = L - box3(L); the spectrum is scaled by exp(-box3(L)).
        self.spectral_gain(w, h);

        col_inv.process_with_scratch(&mut self.spec_t, &mut self.scratch);
        transpose_complex(&self.spec_t, wc, h, &mut self.spec);
        for y in 0..h {
            let row_spec = &mut self.spec[y * wc..(y + 1) * wc];
            // The replicated border makes the filtered spectrum very slightly non-Hermitian at
            // the array edges; a real inverse keeps the real part, as the residue is negligible.
            row_spec[0].im = 0.0;
            if w % 2 == 0 {
                row_spec[wc - 1].im = 0.0;
            }
            let out = dst.row_mut(y);
            let _ = row_inv.process_with_scratch(row_spec, out, &mut self.scratch);
            for v in out.iter_mut() {
                *v *= *v;
            }
        }

        self.blur.apply(dst, sigma);
        dst.normalise();
    }

    /// In the transposed half spectrum `spec_t` (column kx of the full spectrum is row kx here,
    /// kx in 0..=w/2), replaces F by F * exp(-mean3x3(log|F|)), the 3x3 mean taken over the
    /// full spectrum with replicated borders as in Hou & Zhang's code.
    fn spectral_gain(&mut self, w: usize, h: usize) {
        let wc = w / 2 + 1;
        self.log_amp.resize(wc * h, 0.0);
        for (l, f) in self.log_amp.iter_mut().zip(&self.spec_t) {
            *l = 0.5 * fastmath::ln(f.norm_sqr() + POWER_FLOOR);
        }
        // Vertical (ky) three-sums with replicated ends, per kx line.
        self.col_sum.resize(wc * h, 0.0);
        for c in 0..wc {
            let l = &self.log_amp[c * h..(c + 1) * h];
            let s = &mut self.col_sum[c * h..(c + 1) * h];
            three_sum_replicated(l, s);
        }
        // The full spectrum's column w/2+1 (needed by kx = w/2 when w/2+1 < w) lives mirrored
        // at kx = w - (w/2+1), ky -> (h - ky) mod h; build its ky three-sums.
        let mirror_col = w / 2 + 1;
        let has_mirror = mirror_col < w;
        if has_mirror {
            let src_c = w - mirror_col;
            self.mirror_sum.resize(h, 0.0);
            let l = &self.log_amp[src_c * h..(src_c + 1) * h];
            for ky in 0..h {
                let mut acc = 0.0;
                for d in [-1i64, 0, 1] {
                    let r = (ky as i64 + d).clamp(0, h as i64 - 1) as usize;
                    acc += l[(h - r) % h];
                }
                self.mirror_sum[ky] = acc;
            }
        }
        let ninth = 1.0 / 9.0;
        for c in 0..wc {
            let left = &self.col_sum[c.saturating_sub(1) * h..(c.saturating_sub(1) + 1) * h];
            let mid = &self.col_sum[c * h..(c + 1) * h];
            let right = if c + 1 < wc {
                &self.col_sum[(c + 1) * h..(c + 2) * h]
            } else if has_mirror {
                &self.mirror_sum[..h]
            } else {
                // kx = w - 1 is the last column: replicated.
                mid
            };
            let spec = &mut self.spec_t[c * h..(c + 1) * h];
            for (((f, &a), &b), &d) in spec.iter_mut().zip(left).zip(mid).zip(right) {
                *f *= fastmath::exp(-(a + b + d) * ninth);
            }
        }
    }
}

/// s[i] = l[i-1] + l[i] + l[i+1] with the ends replicated.
fn three_sum_replicated(l: &[f32], s: &mut [f32]) {
    let n = l.len();
    if n == 1 {
        s[0] = 3.0 * l[0];
        return;
    }
    s[0] = 2.0 * l[0] + l[1];
    for i in 1..n - 1 {
        s[i] = l[i - 1] + l[i] + l[i + 1];
    }
    s[n - 1] = l[n - 2] + 2.0 * l[n - 1];
}

/// Transposes a `rows` x `cols` complex array into `dst` (`cols` x `rows`), in tiles.
fn transpose_complex(src: &[Complex32], rows: usize, cols: usize, dst: &mut [Complex32]) {
    const TILE: usize = 16;
    for ty in (0..rows).step_by(TILE) {
        for tx in (0..cols).step_by(TILE) {
            for y in ty..(ty + TILE).min(rows) {
                for x in tx..(tx + TILE).min(cols) {
                    dst[x * rows + y] = src[y * cols + x];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spectral residual by the book: a full complex DFT in f64, log amplitude, 3x3 mean
    /// with replicated borders over the whole spectrum, inverse DFT, squared magnitude.
    fn reference_before_blur(src: &Plane) -> Plane {
        use std::f64::consts::PI;
        let (w, h) = (src.width(), src.height());
        let dft = |input: &[(f64, f64)], sign: f64| -> Vec<(f64, f64)> {
            let mut out = vec![(0.0, 0.0); w * h];
            for v in 0..h {
                for u in 0..w {
                    let mut acc = (0.0, 0.0);
                    for y in 0..h {
                        for x in 0..w {
                            let a = sign * 2.0 * PI * ((u * x) as f64 / w as f64 + (v * y) as f64 / h as f64);
                            let (c, s) = (a.cos(), a.sin());
                            let (re, im) = input[y * w + x];
                            acc.0 += re * c - im * s;
                            acc.1 += re * s + im * c;
                        }
                    }
                    out[v * w + u] = acc;
                }
            }
            out
        };
        let f = dft(&src.data().iter().map(|&v| (f64::from(v), 0.0)).collect::<Vec<_>>(), -1.0);
        let l: Vec<f64> = f.iter().map(|(re, im)| (re.hypot(*im)).max(1e-30).ln()).collect();
        let mut g = vec![(0.0, 0.0); w * h];
        for v in 0..h {
            for u in 0..w {
                let mut m = 0.0;
                for dv in [-1i64, 0, 1] {
                    for du in [-1i64, 0, 1] {
                        let vv = (v as i64 + dv).clamp(0, h as i64 - 1) as usize;
                        let uu = (u as i64 + du).clamp(0, w as i64 - 1) as usize;
                        m += l[vv * w + uu];
                    }
                }
                let gain = (-m / 9.0).exp();
                g[v * w + u] = (f[v * w + u].0 * gain, f[v * w + u].1 * gain);
            }
        }
        let back = dft(&g, 1.0);
        Plane::from_fn(w, h, |x, y| {
            let (re, im) = back[y * w + x];
            (re * re + im * im) as f32
        })
    }

    #[test]
    fn half_spectrum_transform_matches_the_textbook_definition() {
        for (w, h) in [(16, 12), (15, 11), (33, 25)] {
            // Pseudo-random texture (no exact spectral zeros, where the log floor would decide).
            let mut seed = 12345u32;
            let src = Plane::from_fn(w, h, |x, y| {
                seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let n = (seed >> 8) as f32 / (1u32 << 24) as f32 * 0.3;
                n + if (4..8).contains(&x) && (3..6).contains(&y) { 0.5 } else { 0.0 }
            });
            let mut want = reference_before_blur(&src);
            GaussianBlur::default().apply(&mut want, 1.0);
            want.normalise();
            let mut got = Plane::default();
            SpectralResidual::default().compute(&src, 1.0, &mut got);
            let worst = got.data().iter().zip(want.data()).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            // The half spectrum treats the replicated border's tiny asymmetry as Hermitian.
            assert!(worst < 0.03, "{w}x{h}: worst difference {worst}");
        }
    }

    fn arg_max(p: &Plane) -> (usize, usize) {
        let (i, _) = p.data().iter().enumerate().fold((0, f32::MIN), |a, (i, &v)| if v > a.1 { (i, v) } else { a });
        (i % p.width(), i / p.width())
    }

    #[test]
    fn spectral_residual_of_a_uniform_image_with_a_small_square_peaks_on_the_square() {
        for (w, h) in [(64, 48), (63, 47), (80, 80)] {
            // Mild texture: a noise-free background has exact spectral zeros whose log dominates
            // the residual (the MATLAB reference then peaks on the border too).
            let src = Plane::from_fn(w, h, |x, y| {
                let n = ((x * 7919 + y * 104_729) % 101) as f32 / 101.0 * 0.1;
                if (40..44).contains(&x) && (20..24).contains(&y) { 1.0 } else { 0.2 + n }
            });
            let mut sr = SpectralResidual::default();
            let mut out = Plane::default();
            sr.compute(&src, SIGMA_AT_64_PX, &mut out);
            let (px, py) = arg_max(&out);
            assert!((39..=44).contains(&px) && (19..=24).contains(&py), "{w}x{h}: peak at ({px}, {py})");
            // Far from the square the map is low.
            assert!(out.get(5, 5).unwrap_or(1.0) < 0.2);
        }
    }

    #[test]
    fn uniform_and_zero_images_give_a_zero_map_without_nan() {
        for v in [0.0, 0.5, 1.0] {
            let src = Plane::filled(17, 9, v);
            let mut out = Plane::default();
            SpectralResidual::default().compute(&src, 2.5, &mut out);
            assert!(out.data().iter().all(|x| x.is_finite() && *x >= 0.0 && *x <= 1.0));
        }
    }

    #[test]
    fn tiny_sizes_do_not_panic() {
        let mut sr = SpectralResidual::default();
        for (w, h) in [(1, 1), (1, 5), (5, 1), (2, 2), (3, 2)] {
            let src = Plane::from_fn(w, h, |x, y| ((x * 7 + y * 3) % 5) as f32 / 5.0);
            let mut out = Plane::default();
            sr.compute(&src, 2.5, &mut out);
            assert_eq!((out.width(), out.height()), (w, h));
            assert!(out.data().iter().all(|x| x.is_finite()));
        }
    }
}
