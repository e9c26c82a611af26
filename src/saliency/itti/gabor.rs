//! Oriented Gabor energy on one pyramid level: |even| + |odd| responses of 9x9 Gabor kernels
//! (period 7 px, sigma 7/3, aspect 1; the parameters of Walther & Koch's SaliencyToolbox), the
//! even kernel made zero-mean so flat regions give no response.

use crate::image::Plane;

/// Kernel side in pixels.
const SIDE: usize = 9;
const HALF: usize = SIDE / 2;
/// Wavelength (period) in pixels.
const LAMBDA: f32 = 7.0;
/// Gaussian envelope sigma in pixels.
const SIGMA: f32 = 7.0 / 3.0;

/// The four orientations of Itti et al. 1998, in degrees.
pub const THETAS_DEG: [u32; 4] = [0, 45, 90, 135];

/// An even/odd pair of kernels for one orientation.
#[derive(Clone, Debug)]
pub struct GaborPair {
    even: [f32; SIDE * SIDE],
    odd: [f32; SIDE * SIDE],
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
        Self { even, odd }
    }
}

/// Gabor energy of `src` for `pair`, written into `dst` (same size); borders reflect-101.
/// `padded`, `acc_e` and `acc_o` are scratch.
pub fn energy(src: &Plane, pair: &GaborPair, dst: &mut Plane, padded: &mut Plane, acc: &mut [Vec<f32>; 2]) {
    let (w, h) = (src.width(), src.height());
    pad_reflect(src, padded);
    dst.reshape(w, h);
    let pw = padded.width();
    let [acc_e, acc_o] = acc;
    acc_e.resize(w, 0.0);
    acc_o.resize(w, 0.0);
    for y in 0..h {
        acc_e.fill(0.0);
        acc_o.fill(0.0);
        for j in 0..SIDE {
            let prow = &padded.data()[(y + j) * pw..(y + j + 1) * pw];
            for i in 0..SIDE {
                let (ke, ko) = (pair.even[j * SIDE + i], pair.odd[j * SIDE + i]);
                let s = &prow[i..i + w];
                for ((e, o), &v) in acc_e.iter_mut().zip(acc_o.iter_mut()).zip(s) {
                    *e += ke * v;
                    *o += ko * v;
                }
            }
        }
        for ((d, e), o) in dst.row_mut(y).iter_mut().zip(acc_e.iter()).zip(acc_o.iter()) {
            *d = e.abs() + o.abs();
        }
    }
}

/// Copies `src` into `dst` with a HALF-pixel reflect-101 border on every side.
fn pad_reflect(src: &Plane, dst: &mut Plane) {
    let (w, h) = (src.width(), src.height());
    let (pw, ph) = (w + 2 * HALF, h + 2 * HALF);
    dst.reshape(pw, ph);
    let refl = |i: isize, n: usize| -> usize {
        if n == 1 {
            return 0;
        }
        let period = 2 * (n as isize - 1);
        let mut i = i.rem_euclid(period);
        if i >= n as isize {
            i = period - i;
        }
        i as usize
    };
    for py in 0..ph {
        let sy = refl(py as isize - HALF as isize, h);
        let srow = src.row(sy);
        let drow = dst.row_mut(py);
        for px in 0..pw {
            drow[px] = srow[refl(px as isize - HALF as isize, w)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_input_gives_no_energy() {
        let (mut dst, mut pad, mut acc) = (Plane::default(), Plane::default(), [Vec::new(), Vec::new()]);
        energy(&Plane::filled(20, 15, 0.6), &GaborPair::new(45), &mut dst, &mut pad, &mut acc);
        assert!(dst.data().iter().all(|v| v.abs() < 1e-5));
    }

    #[test]
    fn vertical_stripes_excite_theta_zero_more_than_ninety() {
        let stripes = Plane::from_fn(40, 40, |x, _| if (x / 3) % 2 == 0 { 1.0 } else { 0.0 });
        let (mut d0, mut d90, mut pad, mut acc) =
            (Plane::default(), Plane::default(), Plane::default(), [Vec::new(), Vec::new()]);
        energy(&stripes, &GaborPair::new(0), &mut d0, &mut pad, &mut acc);
        energy(&stripes, &GaborPair::new(90), &mut d90, &mut pad, &mut acc);
        let (e0, e90) = (d0.get(20, 20).unwrap(), d90.get(20, 20).unwrap());
        assert!(e0 > 5.0 * e90, "{e0} vs {e90}");
    }
}
