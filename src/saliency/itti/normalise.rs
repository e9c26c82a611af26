//! Itti, Koch & Niebur's map normalisation operator N(.) (1998, section II): scale the map to a
//! fixed range [0, M], find its local maxima, take the mean m of those other than the global
//! maximum, and multiply the map by (M - m)^2. A map with one strong peak keeps its weight; a
//! map with many comparable peaks is suppressed. Here M = 1.

use crate::image::Plane;

/// Local maxima below this (after scaling to [0, 1]) are noise and do not count, as in Walther &
/// Koch's SaliencyToolbox.
pub const LOCAL_MAX_FLOOR: f32 = 0.1;

/// Independent accumulator lanes of the local-maximum scan.
const LANES: usize = 8;

/// The weight (1 - m)^2 of a map already scaled to [0, 1].
///
/// A pixel is a local maximum when it is at least its 8 neighbours, that is when it equals the
/// 3x3 grey dilation of the map (computed separably, so every pass vectorises).
#[must_use]
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub fn weight(map: &Plane) -> f32 {
    let (w, h) = (map.width(), map.height());
    if w == 0 || h == 0 {
        return 1.0;
    }
    let d = map.data();
    // Horizontal 3-max of every row.
    let mut hmax = vec![0.0f32; w * h];
    for y in 0..h {
        let row = &d[y * w..(y + 1) * w];
        let out = &mut hmax[y * w..(y + 1) * w];
        out[0] = if w > 1 { row[0].max(row[1]) } else { row[0] };
        for x in 1..w.saturating_sub(1) {
            out[x] = row[x - 1].max(row[x]).max(row[x + 1]);
        }
        if w > 1 {
            out[w - 1] = row[w - 2].max(row[w - 1]);
        }
    }
    // Per-lane sums, counts and maxima of the local maxima, so the scan vectorises.
    let (mut sums, mut counts, mut tops) = ([0.0f32; LANES], [0u32; LANES], [f32::NEG_INFINITY; LANES]);
    let mut dil = vec![0.0f32; w];
    for y in 0..h {
        let up = &hmax[y.saturating_sub(1) * w..(y.saturating_sub(1) + 1) * w];
        let mid = &hmax[y * w..(y + 1) * w];
        let down = &hmax[(y + 1).min(h - 1) * w..((y + 1).min(h - 1) + 1) * w];
        for (((o, &a), &b), &c) in dil.iter_mut().zip(up).zip(mid).zip(down) {
            *o = a.max(b).max(c);
        }
        let row = &d[y * w..(y + 1) * w];
        let (vc, mc) = (row.chunks_exact(LANES), dil.chunks_exact(LANES));
        let (vr, mr) = (vc.remainder(), mc.remainder());
        for (vs, ms) in vc.zip(mc) {
            for k in 0..LANES {
                count_max(vs[k], ms[k], &mut sums[k], &mut counts[k], &mut tops[k]);
            }
        }
        for (k, (&v, &m)) in vr.iter().zip(mr).enumerate() {
            count_max(v, m, &mut sums[k], &mut counts[k], &mut tops[k]);
        }
    }
    let sum: f64 = sums.iter().map(|&v| f64::from(v)).sum();
    let n = counts.iter().sum::<u32>() as usize;
    let global = tops.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    // Leave one instance of the global maximum out.
    let m = if n > 1 { ((sum - f64::from(global)) / (n - 1) as f64) as f32 } else { 0.0 };
    (1.0 - m) * (1.0 - m)
}

/// Adds `v` to one lane's sum, count and maximum when it is a local maximum: at least `m`, the
/// 3x3 dilation at its place, and at least the floor. `&` and selects rather than `&&` and
/// branches, so the lane loop vectorises.
#[inline(always)]
#[allow(clippy::needless_bitwise_bool, clippy::inline_always)]
fn count_max(v: f32, m: f32, sum: &mut f32, count: &mut u32, top: &mut f32) {
    let hit = (v >= LOCAL_MAX_FLOOR) & (v >= m);
    let kept = if hit { v } else { 0.0 };
    *sum += kept;
    *count += u32::from(hit);
    *top = if kept > *top { kept } else { *top };
}

/// N(map): scales `map` to [0, 1] in place, then multiplies it by its weight.
pub fn apply(map: &mut Plane) {
    map.normalise();
    let w = weight(map);
    for v in map.data_mut() {
        *v *= w;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn peaks(centres: &[(usize, usize)]) -> Plane {
        Plane::from_fn(64, 64, |x, y| {
            centres
                .iter()
                .map(|&(cx, cy)| {
                    let d2 = (x as f32 - cx as f32).powi(2) + (y as f32 - cy as f32).powi(2);
                    (-d2 / 8.0).exp()
                })
                .sum()
        })
    }

    #[test]
    fn one_peak_keeps_more_weight_than_many_equal_peaks() {
        let mut one = peaks(&[(32, 32)]);
        let mut many = peaks(&[(10, 10), (30, 10), (50, 10), (10, 40), (30, 40), (50, 40)]);
        one.normalise();
        many.normalise();
        let (w1, wm) = (weight(&one), weight(&many));
        assert!((w1 - 1.0).abs() < 1e-6, "{w1}");
        assert!(wm < 0.01, "{wm}");
    }

    #[test]
    fn a_strong_peak_among_weak_ones_is_promoted() {
        let mut m = peaks(&[(32, 32), (10, 10), (50, 50)]);
        // Make the two side peaks a third as high.
        for y in 0..64 {
            for x in 0..64 {
                if (x as i32 - 32).abs() > 12 || (y as i32 - 32).abs() > 12 {
                    m.row_mut(y)[x] /= 3.0;
                }
            }
        }
        m.normalise();
        let w = weight(&m);
        assert!(w > 0.4 && w < 0.5, "{w}"); // (1 - 1/3)^2 = 0.444
    }

    #[test]
    fn flat_and_empty_maps_are_harmless() {
        let mut flat = Plane::filled(5, 5, 0.3);
        apply(&mut flat);
        assert!(flat.data().iter().all(|&v| v == 0.0));
        assert_eq!(weight(&Plane::new(0, 0)), 1.0);
    }
}
