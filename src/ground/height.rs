//! Heights above the fitted ground: the per-pixel map, the pixels beyond the ground's useful
//! range (above the horizon, or too far), and a rock's measured height.

use nalgebra::{Point3, Vector3};

use super::fit::GroundPoint;
use super::{GroundModel, GroundParams};
use crate::image::Plane;
use crate::stereo::{DisparityMap, Rig};

/// About this many points are offered to the fit, whatever the image size.
const FIT_POINTS: usize = 6_000;
/// A rock's height is this quantile of its points' heights: 1, its highest point. Matching
/// rounds off a small rock's top, so the 95th percentile measured generated rocks 2 cm low
/// (README, Results); the pipeline caps the height at the rock's width against mismatches.
pub const HEIGHT_QUANTILE: f64 = 1.0;
/// At most this many of a region's points are used to measure it.
const MAX_HEIGHT_POINTS: usize = 4096;
/// Fewest points on a rock for its height to be measured.
pub const MIN_HEIGHT_POINTS: usize = 8;

/// Full-resolution pixel coordinates (u, v) and disparity of pixel (x, y) of a map made at
/// `1/scale` resolution by averaging `scale`×`scale` blocks.
fn full_res(x: usize, y: usize, d: f32, scale: usize) -> (f64, f64, f64) {
    let s = scale as f64;
    let off = (s - 1.0) / 2.0;
    (x as f64 * s + off, y as f64 * s + off, f64::from(d) * s)
}

/// The 3D point (camera frame) of full-resolution pixel (u, v) of a full-resolution map.
fn point_at(disp: &DisparityMap, rig: &Rig, u: usize, v: usize) -> Option<Point3<f64>> {
    disp.get(u, v).and_then(|d| rig.triangulate(u as f64, v as f64, f64::from(d)))
}

/// The points a fit is offered from `disp` (made at `1/scale` resolution): an even grid of valid
/// disparities within `max_fit_range_m`, off the excluded pixels, each with its height tolerance
/// (`inlier_m` plus the height the disparity noise moves it by, which grows as range squared).
#[must_use]
pub fn sample_points(
    disp: &DisparityMap,
    scale: usize,
    rig: &Rig,
    up: &Vector3<f64>,
    params: &GroundParams,
) -> Vec<GroundPoint> {
    let (w, h) = (disp.width(), disp.height());
    let step = ((w * h) as f64 / FIT_POINTS as f64).sqrt().ceil().max(1.0) as usize;
    let mut out = Vec::with_capacity(FIT_POINTS + w + h);
    for y in (step / 2..h).step_by(step) {
        let row = disp.row(y);
        for x in (step / 2..w).step_by(step) {
            let d = row[x];
            if !crate::stereo::is_valid(d) {
                continue;
            }
            let (u, v, d) = full_res(x, y, d, scale);
            let Some(p) = rig.triangulate(u, v, d) else { continue };
            if p.z > params.max_fit_range_m {
                continue;
            }
            // dZ = Z² / (f·B) per pixel of disparity, along the ray; its vertical share.
            let along = p.z * p.z / (rig.fx * rig.baseline_m) * params.disparity_noise_px;
            let vertical = rig.ray(u, v).dot(up).abs();
            out.push(GroundPoint { p, tol_m: params.inlier_m + along * vertical });
        }
    }
    out
}

/// The height above `model` (m) of every full-resolution pixel of a `width`×`height` frame from
/// `disp` (made at `1/scale` resolution); NaN where the disparity is invalid.
pub fn height_map(
    disp: &DisparityMap,
    scale: usize,
    rig: &Rig,
    model: &GroundModel,
    width: usize,
    height: usize,
    out: &mut Plane,
) {
    out.reshape(width, height);
    let (dw, dh) = (disp.width(), disp.height());
    let mut small = vec![f32::NAN; dw * dh];
    for y in 0..dh {
        for (x, &d) in disp.row(y).iter().enumerate() {
            if crate::stereo::is_valid(d) {
                let (u, v, d) = full_res(x, y, d, scale);
                if let Some(p) = rig.triangulate(u, v, d) {
                    small[y * dw + x] = model.height(&p) as f32;
                }
            }
        }
    }
    let data = out.data_mut();
    if dw == 0 || dh == 0 {
        data.fill(f32::NAN);
        return;
    }
    let sx: Vec<usize> = (0..width).map(|x| (x / scale).min(dw - 1)).collect();
    for (y, row) in data.chunks_exact_mut(width.max(1)).enumerate().take(height) {
        let small_row = &small[(y / scale).min(dh - 1) * dw..][..dw];
        for (d, &x) in row.iter_mut().zip(&sx) {
            *d = small_row[x];
        }
    }
}

/// The horizon's row at column `u`: where rays run parallel to the ground plane.
#[must_use]
pub fn horizon_row(model: &GroundModel, rig: &Rig, u: f64) -> Option<f64> {
    let n = model.normal;
    // n · ((u − cx)/fx, (v − cy)/fy, 1) = 0, solved for v.
    (n.y.abs() > 1e-9).then(|| rig.cy - rig.fy * (n.z + n.x * (u - rig.cx) / rig.fx) / n.y)
}

/// Per pixel of a `width`×`height` frame, `true` where the ray does not meet the ground plane
/// within `beyond_m`: the sky, and terrain too far to matter. Rocks standing up near that range
/// are seen against nearer ground, so are kept.
#[must_use]
#[allow(clippy::needless_bitwise_bool)] // `|` keeps the per-pixel loop free of branches, so it vectorises
pub fn exclusion_mask(model: &GroundModel, rig: &Rig, width: usize, height: usize, beyond_m: f64) -> Vec<bool> {
    let mut out = vec![false; width * height];
    if beyond_m <= 0.0 {
        return out;
    }
    let (n, h2) = (model.normal, beyond_m * beyond_m);
    let rxs: Vec<f64> = (0..width).map(|x| (x as f64 - rig.cx) / rig.fx).collect();
    for (y, row) in out.chunks_exact_mut(width.max(1)).enumerate().take(height) {
        let ry = (y as f64 - rig.cy) / rig.fy;
        let (nyry, ryry) = (n.y * ry, ry * ry);
        for (e, &rx) in row.iter_mut().zip(&rxs) {
            // The unnormalised ray r meets the plane at t·r, t = −h / (n·r), range t·|r|; at or
            // above the horizon (n·r ≥ 0) it never does. Without a branch, so it vectorises.
            let nd = n.x * rx + nyry + n.z;
            let t = -model.offset_m / nd;
            *e = (nd >= -1e-12) | nd.is_nan() | (t * t * (rx * rx + ryry + 1.0) > h2);
        }
    }
    out
}

/// The extent of the rock standing at `seeds` (full-resolution pixels), from geometry: the pixels
/// around `bbox` (within its size again on each side) whose full-resolution disparity puts them
/// at least `min_height_m` above `model`, connected to a seed, never over a `blocked` pixel (another
/// candidate's: neighbouring rocks stay apart). Under a low sun a rock's
/// candidate may be its lit face alone, or its shadowed side; what stands up is the whole rock.
/// `None` when no seed stands that high.
#[must_use]
pub fn rock_extent(
    disp: &DisparityMap,
    rig: &Rig,
    model: &GroundModel,
    seeds: &[(usize, usize)],
    bbox: [u32; 4],
    min_height_m: f64,
    blocked: impl Fn(usize, usize) -> bool,
) -> Option<[u32; 4]> {
    let (w, h) = (disp.width(), disp.height());
    let [x, y, bw, bh] = bbox.map(|v| v as usize);
    let (mx, my) = (bw.max(4), bh.max(4));
    let (x0, y0) = (x.saturating_sub(mx), y.saturating_sub(my));
    let (x1, y1) = ((x + bw + mx).min(w), (y + bh + my).min(h));
    let (ww, wh) = (x1.checked_sub(x0)?, y1.checked_sub(y0)?);
    let stands: Vec<bool> = (0..ww * wh)
        .map(|i| {
            let (u, v) = (x0 + i % ww, y0 + i / ww);
            point_at(disp, rig, u, v).is_some_and(|p| model.height(&p) >= min_height_m) && !blocked(u, v)
        })
        .collect();
    let mut seen = vec![false; ww * wh];
    let mut stack: Vec<usize> = seeds
        .iter()
        .filter(|&&(u, v)| u >= x0 && u < x1 && v >= y0 && v < y1)
        .map(|&(u, v)| (v - y0) * ww + (u - x0))
        .filter(|&i| stands[i])
        .collect();
    if stack.is_empty() {
        return None;
    }
    for &i in &stack {
        seen[i] = true;
    }
    let (mut lo, mut hi) = ([usize::MAX; 2], [0usize; 2]);
    while let Some(i) = stack.pop() {
        let (cx, cy) = (i % ww, i / ww);
        lo = [lo[0].min(cx), lo[1].min(cy)];
        hi = [hi[0].max(cx), hi[1].max(cy)];
        let mut push = |j: usize| {
            if stands[j] && !seen[j] {
                seen[j] = true;
                stack.push(j);
            }
        };
        if cx > 0 {
            push(i - 1);
        }
        if cx + 1 < ww {
            push(i + 1);
        }
        if cy > 0 {
            push(i - ww);
        }
        if cy + 1 < wh {
            push(i + ww);
        }
    }
    Some([(x0 + lo[0]) as u32, (y0 + lo[1]) as u32, (hi[0] - lo[0] + 1) as u32, (hi[1] - lo[1] + 1) as u32])
}

/// A rock measured on the ground: its height and the point on its axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeasuredRock {
    /// The [`HEIGHT_QUANTILE`] of its points' heights above the ground (m).
    pub height_m: f64,
    /// The mean of its highest points (those within a fifth of the height of the top), the
    /// rock's top, which for a rock that rests on the ground lies over its middle.
    pub top: Point3<f64>,
    /// Points used.
    pub points: usize,
}

impl MeasuredRock {
    /// The rock's centre: on the vertical through its top, at half its height above the ground.
    #[must_use]
    pub fn centre(&self, model: &GroundModel) -> Point3<f64> {
        let above = model.height(&self.top);
        self.top - model.normal * (above - self.height_m / 2.0)
    }
}

/// Clears the exclusion of each pixel whose disparity (in `disp`, made at `1/scale` resolution)
/// places it within `range_m` of the camera: a rock taller than the camera stands above the
/// horizon, and what matching places within range stays in, whatever the ground plane says.
pub fn keep_matched_within(excluded: &mut [bool], disp: &DisparityMap, scale: usize, rig: &Rig, range_m: f64) {
    let (dw, dh) = (disp.width(), disp.height());
    if dw == 0 || dh == 0 {
        return;
    }
    let w = rig.width as usize;
    if w == 0 {
        return;
    }
    // Z ≤ range is necessary for range ≤ range_m: d ≥ f·B / range (full-resolution pixels).
    let d_min = (rig.fx * rig.baseline_m / range_m) as f32 / scale as f32;
    let sx: Vec<usize> = (0..w).map(|x| (x / scale).min(dw - 1)).collect();
    for (y, row) in excluded.chunks_exact_mut(w).enumerate() {
        let drow = disp.row((y / scale).min(dh - 1));
        for (x, (e, &s)) in row.iter_mut().zip(&sx).enumerate() {
            if !*e {
                continue;
            }
            let d = drow[s];
            if crate::stereo::is_valid(d) && d >= d_min {
                let (u, v, d) = (x as f64, y as f64, f64::from(d) * scale as f64);
                if rig.triangulate(u, v, d).is_some_and(|p| p.coords.norm() <= range_m) {
                    *e = false;
                }
            }
        }
    }
}

/// A rock's measured height and top from the 3D points at `pixels` (full-resolution (u, v) of a
/// full-resolution disparity map); `None` with fewer than [`MIN_HEIGHT_POINTS`].
#[must_use]
pub fn measured_height(
    disp: &DisparityMap,
    rig: &Rig,
    model: &GroundModel,
    pixels: impl Iterator<Item = (usize, usize)>,
) -> Option<MeasuredRock> {
    let pixels: Vec<(usize, usize)> = pixels.collect();
    // A large region is sampled evenly: a few thousand points measure it as well as all.
    let stride = pixels.len().div_ceil(MAX_HEIGHT_POINTS).max(1);
    let mut pts: Vec<(f64, Point3<f64>)> = pixels
        .into_iter()
        .step_by(stride)
        .filter_map(|(u, v)| {
            let p = point_at(disp, rig, u, v)?;
            let h = model.height(&p);
            h.is_finite().then_some((h, p))
        })
        .collect();
    if pts.len() < MIN_HEIGHT_POINTS {
        return None;
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let k = ((pts.len() - 1) as f64 * HEIGHT_QUANTILE).round() as usize;
    let top_m = pts[k].0;
    let height_m = top_m.max(0.0);
    let band = (0.2 * height_m).max(0.01);
    let top: Vec<&Point3<f64>> = pts.iter().filter(|(h, _)| *h >= top_m - band).map(|(_, p)| p).collect();
    let top = Point3::from(top.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / top.len().max(1) as f64);
    Some(MeasuredRock { height_m, top, points: pts.len() })
}

/// The exact disparity of a camera 1.2 m over flat ground, tilted 30° down, with a box
/// 0.25 m high, 0.4 m wide and deep, its near face 3 m ahead along the ground.
#[cfg(test)]
pub(crate) fn box_scene() -> (Rig, DisparityMap, GroundModel) {
    use crate::stereo::Mount;
    let mount = Mount { height_m: 1.2, tilt_deg: 30.0, forward_m: 0.0, left_m: 0.0 };
    let rig = Rig::pinhole(640, 480, 500.0, 319.5, 239.5, 0.12).with_mount(mount);
    let wfc = mount.rover_from_camera();
    let truth = GroundModel::from_mount(&wfc);
    let mut disp = DisparityMap::new(640, 480);
    let o = nalgebra::Point3::from(wfc.translation.vector);
    for v in 0..480 {
        for u in 0..640 {
            let ray_c = rig.ray(u as f64, v as f64);
            let d = wfc.rotation * ray_c;
            // The ground z = 0, and the box x in [3, 3.4], y in [−0.2, 0.2], z in [0, 0.25].
            let mut t_hit = if d.z < -1e-9 { -o.z / d.z } else { f64::INFINITY };
            let (lo, hi) = ([3.0, -0.2, 0.0], [3.4, 0.2, 0.25]);
            let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
            let mut hit = true;
            for k in 0..3 {
                if d[k].abs() < 1e-12 {
                    if o[k] < lo[k] || o[k] > hi[k] {
                        hit = false;
                    }
                    continue;
                }
                let (a, b) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
            if hit && t0 <= t1 {
                t_hit = t_hit.min(t0);
            }
            if t_hit.is_finite() {
                let z = ray_c.z * t_hit;
                disp.data_mut()[v * 640 + u] = (rig.fx * rig.baseline_m / z) as f32;
            }
        }
    }
    (rig, disp, truth)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground::{GroundStatus, fit_ground};

    #[test]
    fn a_box_of_known_height_measures_within_a_centimetre_at_three_metres() {
        let (rig, disp, truth) = box_scene();
        let params = GroundParams::default();
        let pts = sample_points(&disp, 1, &rig, &truth.normal, &params);
        let fit = fit_ground(&pts, None, &params, &rig);
        assert_eq!(fit.status, GroundStatus::Fitted);
        let model = fit.model.clone().unwrap();
        assert!((fit.camera_height_m.unwrap() - 1.2).abs() < 1e-3, "{fit:?}");
        assert!((fit.tilt_deg.unwrap() - 30.0).abs() < 0.05, "{fit:?}");
        // The box's pixels: where the disparity stands above the ground by more than 1 cm.
        let mut hmap = Plane::default();
        height_map(&disp, 1, &rig, &model, 640, 480, &mut hmap);
        let on_box: Vec<(usize, usize)> =
            (0..640 * 480).filter(|&i| hmap.data()[i] > 0.01).map(|i| (i % 640, i / 640)).collect();
        assert!(on_box.len() > 500, "{}", on_box.len());
        let rock = measured_height(&disp, &rig, &model, on_box.into_iter()).unwrap();
        assert!(rock.points > 500);
        assert!((rock.height_m - 0.25).abs() < 0.01, "{rock:?}");
        // Its centre: 3.2 m ahead of the camera along the ground, 0.125 m up, in the middle.
        let c = model.height(&rock.centre(&model));
        assert!((c - 0.125).abs() < 0.01, "{c}");
        // Half resolution gives the same ground.
        let half = DisparityMap::from_vec(
            320,
            240,
            (0..320 * 240).map(|i| disp.get((i % 320) * 2, (i / 320) * 2).map_or(0.0, |d| d / 2.0)).collect(),
        )
        .unwrap();
        let fit2 = fit_ground(&sample_points(&half, 2, &rig, &truth.normal, &params), None, &params, &rig);
        assert!((fit2.camera_height_m.unwrap() - 1.2).abs() < 0.01, "{fit2:?}");
    }

    #[test]
    fn a_rock_found_by_half_its_face_extends_to_all_of_it_but_not_over_its_neighbour() {
        let (rig, disp, truth) = box_scene();
        let on_box: Vec<(usize, usize)> = (0..640 * 480)
            .map(|i| (i % 640, i / 640))
            .filter(|&(u, v)| {
                disp.get(u, v)
                    .and_then(|d| rig.triangulate(u as f64, v as f64, f64::from(d)))
                    .is_some_and(|p| truth.height(&p) > 0.01)
            })
            .collect();
        let (u0, u1) = (on_box.iter().map(|p| p.0).min().unwrap_or(0), on_box.iter().map(|p| p.0).max().unwrap_or(0));
        let (v0, v1) = (on_box.iter().map(|p| p.1).min().unwrap_or(0), on_box.iter().map(|p| p.1).max().unwrap_or(0));
        let mid = (u0 + u1) / 2;
        let left: Vec<(usize, usize)> = on_box.iter().copied().filter(|p| p.0 < mid).collect();
        let half = [u0 as u32, v0 as u32, (mid - u0) as u32, (v1 - v0 + 1) as u32];
        let full = rock_extent(&disp, &rig, &truth, &left, half, 0.05, |_, _| false).unwrap();
        // Within a few pixels: the lowest 5 cm of its near face, the widest in the image, is left out.
        assert!((full[2] as i64 - (u1 - u0 + 1) as i64).abs() <= 3, "{full:?} vs {u0}..{u1}");
        // With the right half another candidate's, the extent stops at it.
        let stopped = rock_extent(&disp, &rig, &truth, &left, half, 0.05, |u, _| u >= mid).unwrap();
        assert!(stopped[0] as usize + stopped[2] as usize <= mid, "{stopped:?}");
        // Seeds that do not stand up give nothing.
        assert_eq!(rock_extent(&disp, &rig, &truth, &[(5, 470)], [0, 465, 10, 10], 0.05, |_, _| false), None);
    }

    #[test]
    fn the_horizon_of_a_known_rig_is_where_its_tilt_puts_it() {
        // 30° down with fy = 500: the horizon is 500·tan 30° = 288.7 px above the centre row.
        let (rig, _, truth) = box_scene();
        let row = horizon_row(&truth, &rig, 319.5).unwrap();
        assert!((row - (239.5 - 500.0 * 30f64.to_radians().tan())).abs() < 1e-6, "{row}");
        // Everything above it is excluded; below, only what lies beyond the range.
        let m = exclusion_mask(&truth, &rig, 640, 480, 10.0);
        assert!(m[0] && !m[479 * 640 + 320]);
        // The ray meeting the ground at 10 m: 1.2 m down over 10 m, atan(0.12) below horizontal.
        let v10 = 239.5 - 500.0 * (30f64.to_radians() - (1.2f64 / 10.0).atan()).tan();
        let vv = v10.round() as usize;
        assert!(m[(vv - 2) * 640 + 320] && !m[(vv + 2) * 640 + 320], "{v10}");
    }

    #[test]
    fn all_invalid_disparity_gives_no_points_and_a_clear_state() {
        let rig = Rig::pinhole(64, 48, 50.0, 31.5, 23.5, 0.1);
        let disp = DisparityMap::new(64, 48);
        let p = GroundParams::default();
        let pts = sample_points(&disp, 1, &rig, &-Vector3::y(), &p);
        assert!(pts.is_empty());
        assert_eq!(fit_ground(&pts, None, &p, &rig).status, GroundStatus::TooFewPoints);
    }
}
