//! Deterministic randomness for the scene generator: a SplitMix64 stream for sampling, and
//! hash-based value noise for textures, both the same on every platform for a seed.

/// SplitMix64 (Steele, Lea & Flood 2014): small, fast, and good enough for sampling a scene.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A stream for `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.0)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

/// The SplitMix64 finaliser: a 64-bit hash.
#[inline]
#[must_use]
pub fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A hash of a lattice point and a seed, in [0, 1).
#[inline]
#[must_use]
pub fn hash2(ix: i64, iy: i64, seed: u64) -> f64 {
    let h =
        mix((ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F) ^ seed);
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// ⌊x⌋ as an integer without a libm call (the baseline x86-64 target has no rounding
/// instruction); `x` within ±2⁶².
#[inline]
#[must_use]
pub fn floor_i64(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x { i - 1 } else { i }
}

/// Smooth value noise in [0, 1] at (x, y), lattice spacing 1.
#[inline]
#[must_use]
pub fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (ix, iy) = (floor_i64(x), floor_i64(y));
    let (fx, fy) = (ix as f64, iy as f64);
    let (tx, ty) = (x - fx, y - fy);
    // Quintic fade (Perlin 2002): continuous slope, so shading shows no lattice.
    let s = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
    let (sx, sy) = (s(tx), s(ty));
    let a = hash2(ix, iy, seed);
    let b = hash2(ix + 1, iy, seed);
    let c = hash2(ix, iy + 1, seed);
    let d = hash2(ix + 1, iy + 1, seed);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

/// Octaves of value noise: wavelength `scale`, each octave half the wavelength and `gain` the
/// amplitude; result in [0, 1].
#[must_use]
pub fn fbm(x: f64, y: f64, scale: f64, octaves: u32, gain: f64, seed: u64) -> f64 {
    let (mut sum, mut amp, mut norm, mut f) = (0.0, 1.0, 0.0, 1.0 / scale);
    for o in 0..octaves {
        sum += amp * value_noise(x * f, y * f, seed.wrapping_add(u64::from(o) * 7919));
        norm += amp;
        amp *= gain;
        f *= 2.0;
    }
    sum / norm
}

/// A standard normal sample from two uniforms (Box-Muller), deterministic per key.
#[must_use]
pub fn gauss(key: u64) -> f64 {
    let a = mix(key);
    let b = mix(a ^ 0xD6E8_FEB8_6659_FD93);
    let u1 = ((a >> 11) as f64 + 1.0) * (1.0 / ((1u64 << 53) as f64 + 1.0));
    let u2 = (b >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_repeat_for_a_seed_and_stay_in_range() {
        let (mut a, mut b) = (Rng::new(7), Rng::new(7));
        for _ in 0..1000 {
            let (x, y) = (a.uniform(), b.uniform());
            assert_eq!(x, y);
            assert!((0.0..1.0).contains(&x));
        }
        assert_ne!(Rng::new(7).next_u64(), Rng::new(8).next_u64());
    }

    #[test]
    fn value_noise_is_continuous_and_bounded() {
        for i in 0..200 {
            let x = f64::from(i) * 0.0137;
            let v = value_noise(x, 0.3, 1);
            let w = value_noise(x + 1e-6, 0.3, 1);
            assert!((0.0..=1.0).contains(&v));
            assert!((v - w).abs() < 1e-4);
        }
        let g: f64 = (0..10_000).map(gauss).sum::<f64>() / 10_000.0;
        assert!(g.abs() < 0.05, "{g}");
    }
}
