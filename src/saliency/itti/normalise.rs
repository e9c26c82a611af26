//! Itti, Koch & Niebur's map normalisation operator N(.) (1998, section II): scale the map to a
//! fixed range [0, M], find its local maxima, take the mean m of those other than the global
//! maximum, and multiply the map by (M - m)^2. A map with one strong peak keeps its weight; a
//! map with many comparable peaks is suppressed. Here M = 1.

use crate::image::Plane;

/// Local maxima below this (after scaling to [0, 1]) are noise and do not count, as in Walther &
/// Koch's SaliencyToolbox.
pub const LOCAL_MAX_FLOOR: f32 = 0.1;

/// The weight (1 - m)^2 of a map already scaled to [0, 1].
#[must_use]
pub fn weight(map: &Plane) -> f32 {
    let (w, h) = (map.width(), map.height());
    let d = map.data();
    let (mut sum, mut n) = (0.0f64, 0usize);
    let mut global = f32::NEG_INFINITY;
    for y in 0..h {
        for x in 0..w {
            let v = d[y * w + x];
            if v < LOCAL_MAX_FLOOR {
                continue;
            }
            let mut is_max = true;
            'n: for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    if d[ny as usize * w + nx as usize] > v {
                        is_max = false;
                        break 'n;
                    }
                }
            }
            if is_max {
                sum += f64::from(v);
                n += 1;
                global = global.max(v);
            }
        }
    }
    // Leave one instance of the global maximum out.
    let m = if n > 1 { ((sum - f64::from(global)) / (n - 1) as f64) as f32 } else { 0.0 };
    (1.0 - m) * (1.0 - m)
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
