//! Oriented Gabor energy on one pyramid level: |even| + |odd| responses of 9x9 Gabor kernels
//! (period 7 px, sigma 7/3, aspect 1; the parameters of Walther & Koch's SaliencyToolbox), the
//! even kernel made zero-mean so flat regions give no response.

use crate::image::{Plane, reflect101};

/// Kernel side in pixels.
const SIDE: usize = 9;
const HALF: usize = SIDE / 2;
/// Wavelength (period) in pixels.
const LAMBDA: f32 = 7.0;
/// Gaussian envelope sigma in pixels.
const SIGMA: f32 = 7.0 / 3.0;

/// The four orientations of Itti et al. 1998, in degrees.
pub const THETAS_DEG: [u32; 4] = [0, 45, 90, 135];

/// An even/odd pair of kernels for one orientation, with the separable factors used to apply
/// them: with an isotropic envelope g(x) g(y) and phase a x + b y,
/// cos(a x + b y) = cos(a x) cos(b y) - sin(a x) sin(b y) and
/// sin(a x + b y) = sin(a x) cos(b y) + cos(a x) sin(b y),
/// so both kernels are sums of products of four 1-D kernels.
#[derive(Clone, Debug)]
pub struct GaborPair {
    #[cfg_attr(not(test), allow(dead_code))]
    even: [f32; SIDE * SIDE],
    #[cfg_attr(not(test), allow(dead_code))]
    odd: [f32; SIDE * SIDE],
    /// g(x) cos(a x), g(x) sin(a x) along x; g(y) cos(b y), g(y) sin(b y) along y.
    x_cos: [f32; SIDE],
    x_sin: [f32; SIDE],
    y_cos: [f32; SIDE],
    y_sin: [f32; SIDE],
    /// Mean of the raw even kernel, removed to make it zero-DC.
    even_mean: f32,
}

impl GaborPair {
    /// The kernels for orientation `theta_deg`.
    #[must_use]
    pub fn new(theta_deg: u32) -> Self {
        let t = (theta_deg as f32).to_radians();
        let (s, c) = t.sin_cos();
        let mut even = [0.0f32; SIDE * SIDE];
        let mut odd = [0.0f32; SIDE * SIDE];
        for j in 0..SIDE {
            for i in 0..SIDE {
                let (x, y) = (i as f32 - HALF as f32, j as f32 - HALF as f32);
                let xr = x * c + y * s;
                let yr = -x * s + y * c;
                let env = (-(xr * xr + yr * yr) / (2.0 * SIGMA * SIGMA)).exp();
                let phase = 2.0 * std::f32::consts::PI * xr / LAMBDA;
                even[j * SIDE + i] = env * phase.cos();
                odd[j * SIDE + i] = env * phase.sin();
            }
        }
        let mean = even.iter().sum::<f32>() / (SIDE * SIDE) as f32;
        for e in &mut even {
            *e -= mean;
        }
        let k = 2.0 * std::f32::consts::PI / LAMBDA;
        let (a, b) = (k * c, k * s);
        let g = |d: f32| (-d * d / (2.0 * SIGMA * SIGMA)).exp();
        let factor = |f: &dyn Fn(f32) -> f32| -> [f32; SIDE] { std::array::from_fn(|i| f(i as f32 - HALF as f32)) };
        Self {
            even,
            odd,
            x_cos: factor(&|x| g(x) * (a * x).cos()),
            x_sin: factor(&|x| g(x) * (a * x).sin()),
            y_cos: factor(&|y| g(y) * (b * y).cos()),
            y_sin: factor(&|y| g(y) * (b * y).sin()),
            even_mean: mean,
        }
    }
}

/// Gabor energy by direct 2-D correlation: the reference the separable version is tested
/// against.
#[cfg(test)]
fn energy_direct(src: &Plane, pair: &GaborPair, dst: &mut Plane, padded: &mut Plane, acc: &mut [Vec<f32>; 2]) {
    let (w, h) = (src.width(), src.height());
    pad_reflect(src, padded);
    dst.reshape(w, h);
    let pw = padded.width();
    let [acc_e, acc_o] = acc;
    acc_e.resize(w, 0.0);
    acc_o.resize(w, 0.0);
    // The even kernel is point-symmetric and the odd one antisymmetric about the centre, so
    // taps (i, j) and (-i, -j) share one sum and one difference: 41 pairs instead of 81 taps.
    for y in 0..h {
        acc_e.fill(0.0);
        acc_o.fill(0.0);
        for j in 0..SIDE {
            for i in 0..SIDE {
                let t = j * SIDE + i;
                let mirror = SIDE * SIDE - 1 - t;
                if t > mirror {
                    break;
                }
                let (ke, ko) = (pair.even[t], pair.odd[t]);
                let a = &padded.data()[(y + j) * pw + i..(y + j) * pw + i + w];
                let (mj, mi) = (mirror / SIDE, mirror % SIDE);
                let b = &padded.data()[(y + mj) * pw + mi..(y + mj) * pw + mi + w];
                if t == mirror {
                    for ((e, o), &v) in acc_e.iter_mut().zip(acc_o.iter_mut()).zip(a) {
                        *e += ke * v;
                        *o += ko * v;
                    }
                } else {
                    for (((e, o), &p), &q) in acc_e.iter_mut().zip(acc_o.iter_mut()).zip(a).zip(b) {
                        *e += ke * (p + q);
                        *o += ko * (p - q);
                    }
                }
            }
        }
        for ((d, e), o) in dst.row_mut(y).iter_mut().zip(acc_e.iter()).zip(acc_o.iter()) {
            *d = e.abs() + o.abs();
        }
    }
}

/// Scratch planes for [`energy`].
#[derive(Clone, Debug, Default)]
pub struct GaborScratch {
    padded: Plane,
    h_cos: Plane,
    h_sin: Plane,
    h_box: Plane,
    rows: [Vec<f32>; 5],
}

/// Gabor energy |even| + |odd| of `src` for `pair`, written into `dst` (same size); borders
/// reflect-101. Applied as separable passes: about a third of the work of the 9x9 correlation.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub fn energy(src: &Plane, pair: &GaborPair, dst: &mut Plane, sc: &mut GaborScratch) {
    let (w, h) = (src.width(), src.height());
    pad_reflect(src, &mut sc.padded);
    let (pw, ph) = (sc.padded.width(), sc.padded.height());
    // Horizontal passes over every padded row: g cos, g sin and the 9-box sum.
    for p in [&mut sc.h_cos, &mut sc.h_sin, &mut sc.h_box] {
        p.reshape(w, ph);
        p.data_mut().fill(0.0);
    }
    for y in 0..ph {
        let row = &sc.padded.data()[y * pw..(y + 1) * pw];
        let hc = &mut sc.h_cos.data_mut()[y * w..(y + 1) * w];
        let hs = &mut sc.h_sin.data_mut()[y * w..(y + 1) * w];
        let hb = &mut sc.h_box.data_mut()[y * w..(y + 1) * w];
        for i in 0..SIDE {
            let s = &row[i..i + w];
            let (kc, ks) = (pair.x_cos[i], pair.x_sin[i]);
            for (((c, sn), b), &v) in hc.iter_mut().zip(hs.iter_mut()).zip(hb.iter_mut()).zip(s) {
                *c += kc * v;
                *sn += ks * v;
                *b += v;
            }
        }
    }
    dst.reshape(w, h);
    for r in &mut sc.rows {
        r.resize(w, 0.0);
    }
    let m = pair.even_mean;
    for y in 0..h {
        let [cc, ss, scs, cs, bx] = &mut sc.rows;
        let (cc, ss, scs, cs, bx) = (&mut cc[..w], &mut ss[..w], &mut scs[..w], &mut cs[..w], &mut bx[..w]);
        cc.fill(0.0);
        ss.fill(0.0);
        scs.fill(0.0);
        cs.fill(0.0);
        bx.fill(0.0);
        for j in 0..SIDE {
            let (kc, ks) = (pair.y_cos[j], pair.y_sin[j]);
            let hc = &sc.h_cos.data()[(y + j) * w..(y + j + 1) * w];
            let hs = &sc.h_sin.data()[(y + j) * w..(y + j + 1) * w];
            let hb = &sc.h_box.data()[(y + j) * w..(y + j + 1) * w];
            for x in 0..w {
                cc[x] += kc * hc[x];
                ss[x] += ks * hs[x];
                scs[x] += kc * hs[x];
                cs[x] += ks * hc[x];
                bx[x] += hb[x];
            }
        }
        let out = &mut dst.data_mut()[y * w..(y + 1) * w];
        for x in 0..w {
            let even = cc[x] - ss[x] - m * bx[x];
            let odd = scs[x] + cs[x];
            out[x] = even.abs() + odd.abs();
        }
    }
}

/// Copies `src` into `dst` with a HALF-pixel reflect-101 border on every side.
fn pad_reflect(src: &Plane, dst: &mut Plane) {
    let (w, h) = (src.width(), src.height());
    let (pw, ph) = (w + 2 * HALF, h + 2 * HALF);
    dst.reshape(pw, ph);
    for py in 0..ph {
        let sy = reflect101(py as isize - HALF as isize, h);
        let srow = src.row(sy);
        let drow = dst.row_mut(py);
        for px in 0..pw {
            drow[px] = srow[reflect101(px as isize - HALF as isize, w)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_input_gives_no_energy() {
        let (mut dst, mut sc) = (Plane::default(), GaborScratch::default());
        energy(&Plane::filled(20, 15, 0.6), &GaborPair::new(45), &mut dst, &mut sc);
        assert!(dst.data().iter().all(|v| v.abs() < 1e-5));
    }

    #[test]
    fn separable_energy_equals_the_direct_correlation() {
        let mut seed = 7u32;
        let src = Plane::from_fn(23, 17, |_, _| {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32
        });
        for t in THETAS_DEG {
            let pair = GaborPair::new(t);
            let (mut a, mut b, mut pad, mut acc) =
                (Plane::default(), Plane::default(), Plane::default(), [Vec::new(), Vec::new()]);
            energy_direct(&src, &pair, &mut a, &mut pad, &mut acc);
            energy(&src, &pair, &mut b, &mut GaborScratch::default());
            let worst = a.data().iter().zip(b.data()).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
            assert!(worst < 1e-4, "theta {t}: {worst}");
        }
    }

    #[test]
    fn vertical_stripes_excite_theta_zero_more_than_ninety() {
        let stripes = Plane::from_fn(40, 40, |x, _| if (x / 3) % 2 == 0 { 1.0 } else { 0.0 });
        let (mut d0, mut d90, mut sc) = (Plane::default(), Plane::default(), GaborScratch::default());
        energy(&stripes, &GaborPair::new(0), &mut d0, &mut sc);
        energy(&stripes, &GaborPair::new(90), &mut d90, &mut sc);
        let (e0, e90) = (d0.get(20, 20).unwrap(), d90.get(20, 20).unwrap());
        assert!(e0 > 5.0 * e90, "{e0} vs {e90}");
    }
}
