//! Gaussian smoothing with replicated borders: a direct separable kernel for small sigma, and
//! the recursive filter of Young & van Vliet (1995) for large sigma, whose cost does not grow
//! with sigma.

use super::Plane;

/// Above this sigma the recursive filter is used; below it the direct kernel is both exact and
/// cheap (at most 2 * ceil(2 * 4) + 1 = 17 taps).
const RECURSIVE_FROM_SIGMA: f32 = 4.0;
/// The direct kernel's most taps: 2 * ceil(2 * sigma) + 1 for sigma below [`RECURSIVE_FROM_SIGMA`].
const MAX_TAPS: usize = 17;

/// A Gaussian blur with its scratch buffers, reused from call to call.
#[derive(Clone, Debug, Default)]
pub struct GaussianBlur {
    kernel: Vec<f32>,
    kernel_sigma: f32,
    tmp: Plane,
    state: Vec<f32>,
}

/// `out[x] = Σ_j kernel[j] · taps[j][x]`, each sum taken from zero in tap order; eight outputs
/// at a time are held in registers over all the taps (the blur's horizontal and vertical passes).
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn weighted_sum(out: &mut [f32], kernel: &[f32], taps: &[&[f32]]) {
    let (chunks, rest) = out.as_chunks_mut::<8>();
    for (c, o) in chunks.iter_mut().enumerate() {
        let mut acc = [0.0f32; 8];
        for (&kj, src) in kernel.iter().zip(taps) {
            let src = &src[c * 8..c * 8 + 8];
            for i in 0..8 {
                acc[i] += kj * src[i];
            }
        }
        *o = acc;
    }
    let done = chunks.len() * 8;
    for (i, d) in rest.iter_mut().enumerate() {
        *d = kernel.iter().zip(taps).fold(0.0f32, |a, (&kj, src)| a + kj * src[done + i]);
    }
}

impl GaussianBlur {
    /// Blurs `img` in place with standard deviation `sigma` pixels. A kernel truncated at
    /// 2 sigma (2 * ceil(2 sigma) + 1 taps) matches Hou & Zhang's released code; larger sigma
    /// use the recursive approximation, within about 1 % of the truncated kernel.
    pub fn apply(&mut self, img: &mut Plane, sigma: f32) {
        if !(sigma > 0.0 && sigma.is_finite()) || img.is_empty() {
            return;
        }
        if sigma < RECURSIVE_FROM_SIGMA {
            self.direct(img, sigma);
        } else {
            self.recursive(img, sigma);
        }
    }

    fn direct(&mut self, img: &mut Plane, sigma: f32) {
        if self.kernel_sigma != sigma || self.kernel.is_empty() {
            let radius = (2.0 * sigma).ceil() as usize;
            let k: Vec<f32> = (0..=2 * radius)
                .map(|i| {
                    let d = i as f32 - radius as f32;
                    (-d * d / (2.0 * sigma * sigma)).exp()
                })
                .collect();
            let sum: f32 = k.iter().sum();
            self.kernel = k.into_iter().map(|v| v / sum).collect();
            self.kernel_sigma = sigma;
        }
        let r = self.kernel.len() / 2;
        let (w, h) = (img.width(), img.height());

        // Horizontal, into `tmp`: the outputs whose taps all lie in the row sum slices of it; the
        // `r` at each end clamp their taps to the edge pixel (a replicated border). Each output is
        // summed from zero in tap order either way, so the result does not depend on which.
        let n = self.kernel.len();
        self.tmp.reshape(w, h);
        for y in 0..h {
            let (src, dst) = (img.row(y), self.tmp.row_mut(y));
            let inner = w.saturating_sub(2 * r);
            if inner > 0 {
                let mut taps: [&[f32]; MAX_TAPS] = [&[]; MAX_TAPS];
                for (j, t) in taps[..n].iter_mut().enumerate() {
                    *t = &src[j..j + inner];
                }
                weighted_sum(&mut dst[r..r + inner], &self.kernel, &taps[..n]);
            }
            let edge = |x: usize| {
                self.kernel
                    .iter()
                    .enumerate()
                    .fold(0.0f32, |a, (j, &kj)| a + kj * src[(x + j).saturating_sub(r).min(w - 1)])
            };
            let (left, right) = if inner > 0 { (r, r + inner) } else { (w, w) };
            for x in (0..left).chain(right..w) {
                dst[x] = edge(x);
            }
        }

        // Vertical, back into `img`: each output row is a weighted sum of clamped rows.
        for y in 0..h {
            let mut taps: [&[f32]; MAX_TAPS] = [&[]; MAX_TAPS];
            for (j, t) in taps[..n].iter_mut().enumerate() {
                *t = self.tmp.row((y + j).saturating_sub(r).min(h - 1));
            }
            weighted_sum(img.row_mut(y), &self.kernel, &taps[..n]);
        }
    }

    fn recursive(&mut self, img: &mut Plane, sigma: f32) {
        let c = YvvCoefficients::new(sigma);
        recursive_columns(img, &c, &mut self.state);
        recursive_rows(img, &c);
    }
}

/// Young & van Vliet 1995, eq. 11-13 (q from sigma) and eq. 8 (b0..b3).
#[derive(Clone, Copy, Debug)]
struct YvvCoefficients {
    gain: f32,
    a1: f32,
    a2: f32,
    a3: f32,
}

impl YvvCoefficients {
    fn new(sigma: f32) -> Self {
        let s = f64::from(sigma);
        let q = if s >= 2.5 { 0.98711 * s - 0.96330 } else { 3.97156 - 4.14554 * (1.0 - 0.26891 * s).sqrt() };
        let (q2, q3) = (q * q, q * q * q);
        let b0 = 1.57825 + 2.44413 * q + 1.4281 * q2 + 0.422_205 * q3;
        let b1 = 2.44413 * q + 2.85619 * q2 + 1.26661 * q3;
        let b2 = -(1.4281 * q2 + 1.26661 * q3);
        let b3 = 0.422_205 * q3;
        let (a1, a2, a3) = ((b1 / b0) as f32, (b2 / b0) as f32, (b3 / b0) as f32);
        // The gain from the rounded coefficients, so a constant passes through exactly.
        Self { gain: 1.0 - (a1 + a2 + a3), a1, a2, a3 }
    }
}

/// Runs the causal then the anti-causal recursion down every column at once: each step is a
/// vectorisable pass over one row that reads the three rows already filtered. Borders start
/// from the steady state of a replicated edge.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn recursive_columns(img: &mut Plane, c: &YvvCoefficients, edge: &mut Vec<f32>) {
    let (w, h) = (img.width(), img.height());
    let YvvCoefficients { gain, a1, a2, a3 } = *c;
    let data = img.data_mut();
    edge.clear();
    edge.extend_from_slice(&data[..w]);
    for y in 0..h {
        let (done, rest) = data.split_at_mut(y * w);
        let row = &mut rest[..w];
        let prev = |k: usize| if y >= k { &done[(y - k) * w..(y - k + 1) * w] } else { &edge[..] };
        let (p1, p2, p3) = (prev(1), prev(2), prev(3));
        for (((v, &q1), &q2), &q3) in row.iter_mut().zip(p1).zip(p2).zip(p3) {
            *v = gain * *v + a1 * q1 + a2 * q2 + a3 * q3;
        }
    }
    edge.clear();
    edge.extend_from_slice(&data[(h - 1) * w..]);
    for y in (0..h).rev() {
        let (head, done) = data.split_at_mut((y + 1) * w);
        let row = &mut head[y * w..];
        let next = |k: usize| if y + k < h { &done[(k - 1) * w..k * w] } else { &edge[..] };
        let (n1, n2, n3) = (next(1), next(2), next(3));
        for (((v, &q1), &q2), &q3) in row.iter_mut().zip(n1).zip(n2).zip(n3) {
            *v = gain * *v + a1 * q1 + a2 * q2 + a3 * q3;
        }
    }
}

/// The same recursion along every row. Rows are taken four at a time so that four independent
/// dependency chains keep the floating-point units busy (a single row's recursion waits on its
/// own previous output at every step).
fn recursive_rows(img: &mut Plane, c: &YvvCoefficients) {
    let w = img.width();
    let YvvCoefficients { gain, a1, a2, a3 } = *c;
    for block in img.data_mut().chunks_mut(4 * w) {
        let n = block.len() / w;
        let mut r: [&mut [f32]; 4] = [&mut [], &mut [], &mut [], &mut []];
        for (slot, row) in r.iter_mut().zip(block.chunks_exact_mut(w)) {
            *slot = row;
        }
        // Causal pass, started from the steady state of each row's first value.
        let mut p1 = [0.0f32; 4];
        for k in 0..n {
            p1[k] = r[k][0];
        }
        let (mut p2, mut p3) = (p1, p1);
        for x in 0..w {
            for k in 0..n {
                let v = gain * r[k][x] + a1 * p1[k] + a2 * p2[k] + a3 * p3[k];
                p3[k] = p2[k];
                p2[k] = p1[k];
                p1[k] = v;
                r[k][x] = v;
            }
        }
        // Anti-causal pass, started from the steady state of each row's last causal value.
        for k in 0..n {
            p1[k] = r[k][w - 1];
        }
        let (mut p2, mut p3) = (p1, p1);
        for x in (0..w).rev() {
            for k in 0..n {
                let v = gain * r[k][x] + a1 * p1[k] + a2 * p2[k] + a3 * p3[k];
                p3[k] = p2[k];
                p2[k] = p1[k];
                p1[k] = v;
                r[k][x] = v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_weighted_sum_is_each_output_summed_from_zero_in_tap_order() {
        // Whichever build of it runs here (AVX2 or the baseline), the same bits as the plain sum.
        let taps: Vec<Vec<f32>> =
            (0..7).map(|j| (0..45).map(|x| ((x * 31 + j * 17) % 29) as f32 / 9.0 - 1.3).collect()).collect();
        let kernel = [0.05f32, 0.11, 0.2, 0.28, 0.2, 0.11, 0.05];
        let refs: Vec<&[f32]> = taps.iter().map(Vec::as_slice).collect();
        let mut out = vec![0.0f32; 45];
        weighted_sum(&mut out, &kernel, &refs);
        for (x, &o) in out.iter().enumerate() {
            let want = kernel.iter().zip(&taps).fold(0.0f32, |a, (&k, t)| a + k * t[x]);
            assert_eq!(o.to_bits(), want.to_bits(), "x = {x}");
        }
    }

    fn impulse(w: usize, h: usize) -> Plane {
        Plane::from_fn(w, h, |x, y| if x == w / 2 && y == h / 2 { 1.0 } else { 0.0 })
    }

    #[test]
    fn the_direct_blur_equals_a_plain_tap_by_tap_sum_to_the_bit() {
        // Widths that leave a remainder after the blocks of eight, and one narrower than a block.
        for (w, h, sigma) in [(21usize, 9usize, 1.0f32), (8, 3, 1.5), (5, 7, 0.7), (37, 2, 3.0)] {
            let src = Plane::from_fn(w, h, |x, y| ((x * 31 + y * 17) % 13) as f32 / 5.0);
            let mut got = src.clone();
            let mut blur = GaussianBlur::default();
            blur.apply(&mut got, sigma);
            let k = blur.kernel.clone();
            let r = k.len() / 2;
            let clamp = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
            let mut horiz = Plane::from_fn(w, h, |_, _| 0.0);
            for y in 0..h {
                for x in 0..w {
                    let mut a = 0.0f32;
                    for (j, &kj) in k.iter().enumerate() {
                        a += kj * src.row(y)[clamp(x as isize + j as isize - r as isize, w)];
                    }
                    horiz.row_mut(y)[x] = a;
                }
            }
            for y in 0..h {
                for x in 0..w {
                    let mut a = 0.0f32;
                    for (j, &kj) in k.iter().enumerate() {
                        a += kj * horiz.row(clamp(y as isize + j as isize - r as isize, h))[x];
                    }
                    assert_eq!(got.row(y)[x], a, "{w}x{h} sigma {sigma} at ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn direct_blur_keeps_the_mass_of_an_impulse() {
        let mut p = impulse(31, 31);
        GaussianBlur::default().apply(&mut p, 2.5);
        let sum: f32 = p.data().iter().sum();
        assert!((sum - 1.0).abs() < 1e-4, "{sum}");
        assert!(p.get(15, 15) > p.get(16, 15) && p.get(16, 15) > p.get(17, 15));
    }

    #[test]
    fn recursive_blur_matches_the_gaussian_it_approximates() {
        let sigma = 8.0;
        let mut p = impulse(129, 129);
        GaussianBlur::default().apply(&mut p, sigma);
        let sum: f32 = p.data().iter().sum();
        assert!((sum - 1.0).abs() < 0.01, "mass {sum}");
        // A 2D Gaussian's profile through the centre.
        let peak = 1.0 / (2.0 * std::f32::consts::PI * sigma * sigma);
        for d in [0usize, 4, 8, 16] {
            let want = peak * (-((d * d) as f32) / (2.0 * sigma * sigma)).exp();
            let got = p.get(64 + d, 64).unwrap_or(0.0);
            assert!((got - want).abs() < 0.03 * peak, "d={d}: {got} vs {want}");
        }
    }

    #[test]
    fn blurring_a_constant_leaves_it_constant() {
        for sigma in [1.0, 2.5, 6.0, 25.0] {
            let mut p = Plane::filled(40, 23, 0.7);
            GaussianBlur::default().apply(&mut p, sigma);
            let worst = p.data().iter().map(|v| (v - 0.7).abs()).fold(0.0, f32::max);
            // The recursive filter (sigma >= 4) amplifies f32 rounding a little: still far below
            // one 8-bit level.
            assert!(worst < 1e-3, "sigma {sigma}: off by {worst}");
        }
    }
}
