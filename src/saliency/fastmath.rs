//! Branch-free `ln` and `exp` for the spectral residual's per-bin work, written so the compiler
//! can vectorise them (libm's scalar calls were a tenth of a full-size transform). Both are
//! accurate to a few units in the last place of `f32` over the range the transform uses.

/// Natural logarithm of a positive, finite `x` (relative error below 1e-6).
#[inline]
#[must_use]
pub fn ln(x: f32) -> f32 {
    const SQRT2: f32 = std::f32::consts::SQRT_2;
    let bits = x.to_bits();
    let mut e = ((bits >> 23) & 0xff) as i32 - 127;
    let mut m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000); // [1, 2)
    if m > SQRT2 {
        m *= 0.5;
        e += 1;
    }
    // ln m = 2 atanh(t), t = (m - 1) / (m + 1), |t| < 0.172.
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    let series = t * (2.0 + t2 * (2.0 / 3.0 + t2 * (2.0 / 5.0 + t2 * (2.0 / 7.0 + t2 * (2.0 / 9.0)))));
    e as f32 * std::f32::consts::LN_2 + series
}

/// e^x for x in about [-87, 88]; beyond that it saturates to 0 or a large finite value.
#[inline]
#[must_use]
pub fn exp(x: f32) -> f32 {
    // Round to nearest by the 1.5 * 2^23 trick: the sum's low mantissa bits then hold
    // 0x40_0000 + n, so n comes out with integer arithmetic, which vectorises.
    const ROUND: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 88.0);
    let y = x * std::f32::consts::LOG2_E;
    let shifted = y + ROUND;
    let n = shifted - ROUND;
    let n_int = (shifted.to_bits() as i32).wrapping_sub(0x4b40_0000);
    let f = (y - n) * std::f32::consts::LN_2; // |f| <= ln2 / 2
    // e^f by its Taylor series to f^7 (error < 2e-8 on the interval).
    let p = 1.0
        + f * (1.0
            + f * (0.5
                + f * (1.0 / 6.0 + f * (1.0 / 24.0 + f * (1.0 / 120.0 + f * (1.0 / 720.0 + f * (1.0 / 5040.0)))))));
    let scale = f32::from_bits((n_int.wrapping_add(127) as u32) << 23);
    p * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_matches_the_standard_library() {
        let mut x = 1e-30f32;
        while x < 1e30 {
            let (got, want) = (ln(x), x.ln());
            assert!((got - want).abs() <= 2e-6 * want.abs().max(1.0), "ln({x}) = {got}, want {want}");
            x *= 1.37;
        }
    }

    #[test]
    fn exp_matches_the_standard_library() {
        let mut x = -80.0f32;
        while x < 80.0 {
            let (got, want) = (exp(x), x.exp());
            // f32 rounding of x * log2(e) costs about |x| * 6e-8 in relative terms.
            assert!((got - want).abs() <= 1e-5 * want, "exp({x}) = {got}, want {want}");
            x += 0.173;
        }
        assert!(exp(-200.0) >= 0.0 && exp(-200.0) < 1e-37);
        assert!(exp(200.0).is_finite());
    }
}
