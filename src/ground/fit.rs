//! Fitting the ground: RANSAC for the plane, least squares on its inliers, then the quadratic
//! correction refitted on the points it keeps.

use nalgebra::{Matrix3, Point3, SMatrix, SVector, Vector3};

use super::{GroundFit, GroundModel, GroundParams, GroundStatus, Surface};
use crate::stereo::Rig;

/// Fewest points a fit is tried on.
pub const MIN_POINTS: usize = 50;
/// Hypotheses are scored on at most this many points (spread evenly over the set).
const SCORE_POINTS: usize = 2000;
/// The camera must stand at least this high above a plane for it to be ground (m).
const MIN_CAMERA_HEIGHT_M: f64 = 0.1;
/// Ridge penalty on the quadratic correction's coefficients (a share of the normal matrix's mean
/// diagonal), so a thin strip of ground leaves the normal equations solvable.
const QUAD_RIDGE: f64 = 1e-6;

/// A camera-frame point offered to the fit, with its height tolerance (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundPoint {
    /// The point (m).
    pub p: Point3<f64>,
    /// How far from the surface it may lie and still be ground (m).
    pub tol_m: f64,
}

/// A small deterministic generator (SplitMix64), so a frame always gives the same fit.
struct SplitMix(u64);

impl SplitMix {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z % n as u64) as usize
    }
}

/// Fits the ground to `points`. `prior` (the rig's mount) is tried first and bounds the normal;
/// when the fit fails it is returned with status `Prior`.
#[must_use]
pub fn fit_ground(points: &[GroundPoint], prior: Option<&GroundModel>, params: &GroundParams, rig: &Rig) -> GroundFit {
    let mut out = GroundFit { points: points.len(), ..GroundFit::default() };
    let fail = |mut out: GroundFit, status: GroundStatus, message: String| {
        out.message = Some(message);
        match prior {
            Some(p) => {
                out.status = GroundStatus::Prior;
                out.describe(p.clone(), rig);
            }
            None => out.status = status,
        }
        out
    };
    if points.len() < MIN_POINTS {
        return fail(
            out,
            GroundStatus::TooFewPoints,
            format!("{} valid disparities within range, {MIN_POINTS} needed to fit the ground", points.len()),
        );
    }
    let up_ref = prior.map_or(-Vector3::y(), |p| p.normal);
    let max_dev = if prior.is_some() { params.max_prior_deviation_deg } else { params.max_tilt_deg };
    let cos_limit = max_dev.to_radians().cos();
    let admissible = |n: &Vector3<f64>, h: f64| n.dot(&up_ref) >= cos_limit && h >= MIN_CAMERA_HEIGHT_M;

    let stride = points.len().div_ceil(SCORE_POINTS).max(1);
    let subset: Vec<&GroundPoint> = points.iter().step_by(stride).collect();
    let score = |n: &Vector3<f64>, h: f64| subset.iter().filter(|q| (n.dot(&q.p.coords) + h).abs() < q.tol_m).count();

    let mut best: Option<(usize, Vector3<f64>, f64)> = None;
    let consider = |n: Vector3<f64>, h: f64, best: &mut Option<(usize, Vector3<f64>, f64)>| {
        if admissible(&n, h) {
            let s = score(&n, h);
            if best.is_none_or(|(bs, _, _)| s > bs) {
                *best = Some((s, n, h));
            }
        }
    };
    if let Some(p) = prior {
        consider(p.normal, p.offset_m, &mut best);
    }
    let mut rng = SplitMix(0x00C0_FFEE ^ points.len() as u64);
    let mut rejected_tilt = 0usize;
    for _ in 0..params.iterations {
        let (i, j, k) = (rng.below(points.len()), rng.below(points.len()), rng.below(points.len()));
        let (a, b, c) = (points[i].p, points[j].p, points[k].p);
        let Some(mut n) = (b - a).cross(&(c - a)).try_normalize(1e-12) else { continue };
        if n.dot(&up_ref) < 0.0 {
            n = -n;
        }
        let h = -n.dot(&a.coords);
        if !admissible(&n, h) {
            rejected_tilt += 1;
            continue;
        }
        consider(n, h, &mut best);
    }
    let Some((_, mut n, mut h)) = best else {
        return fail(
            out,
            GroundStatus::NoGround,
            format!(
                "no plane through the points could be ground: all {rejected_tilt} tried were tilted more than \
                 {max_dev}° from up or had the camera below them (a wall or a cliff?)"
            ),
        );
    };

    // Least squares on the inliers, twice (the inlier set moves with the plane).
    for _ in 0..2 {
        let inl: Vec<&GroundPoint> = points.iter().filter(|q| (n.dot(&q.p.coords) + h).abs() < q.tol_m).collect();
        if let Some((n2, h2)) = plane_lsq(&inl, &up_ref)
            && admissible(&n2, h2)
        {
            (n, h) = (n2, h2);
        }
    }
    let mut model = GroundModel::plane(n, h);
    if params.surface == Surface::Quadratic {
        fit_correction(points, &mut model);
    }
    if params.grid_cell_m > 0.0 {
        fit_levels(points, &mut model, params.grid_cell_m);
    }
    let residuals: Vec<f64> = points
        .iter()
        .filter_map(|q| {
            let r = model.height(&q.p);
            (r.abs() < q.tol_m).then_some(r)
        })
        .collect();
    out.inliers = residuals.len();
    if residuals.len() < 2 * MIN_POINTS {
        return fail(
            out,
            GroundStatus::TooFewPoints,
            format!("only {} points lie on the ground, {} needed to trust the fit", residuals.len(), 2 * MIN_POINTS),
        );
    }
    let share = residuals.len() as f64 / points.len() as f64;
    if share < params.min_inlier_share {
        return fail(
            out,
            GroundStatus::NoGround,
            format!(
                "only {:.0} % of the points lie on the best ground surface ({:.0} % needed)",
                100.0 * share,
                100.0 * params.min_inlier_share
            ),
        );
    }
    let n_in = residuals.len() as f64;
    out.residual_rms_m = Some((residuals.iter().map(|r| r * r).sum::<f64>() / n_in).sqrt());
    let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
    abs.sort_by(f64::total_cmp);
    out.residual_median_m = Some(abs[abs.len() / 2]);
    out.status = GroundStatus::Fitted;
    out.describe(model, rig);
    out
}

/// Most cells along either axis of the level grid.
const MAX_GRID_CELLS: usize = 64;
/// Fewest points in a cell for its level to be taken.
const MIN_CELL_POINTS: usize = 8;

/// The local levels of `model`'s ground on cells of `cell_m`: per cell the median height of the
/// points within three tolerances of the surface (rocks stand out of that band and do not lift
/// it), cells with too few points taking their neighbours' mean, or none.
fn fit_levels(points: &[GroundPoint], model: &mut GroundModel, cell_m: f64) {
    let near: Vec<(f64, f64, f64)> = points
        .iter()
        .filter_map(|q| {
            let r = model.height(&q.p);
            (r.abs() < 3.0 * q.tol_m).then(|| (model.axis_a.dot(&q.p.coords), model.axis_b.dot(&q.p.coords), r))
        })
        .collect();
    if near.len() < MIN_POINTS {
        return;
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &(a, b, _) in &near {
        lo = [lo[0].min(a), lo[1].min(b)];
        hi = [hi[0].max(a), hi[1].max(b)];
    }
    let cells = |span: f64| ((span / cell_m).ceil() as usize).clamp(1, MAX_GRID_CELLS);
    let (na, nb) = (cells(hi[0] - lo[0]), cells(hi[1] - lo[1]));
    let mut bins: Vec<Vec<f64>> = vec![Vec::new(); na * nb];
    for &(a, b, r) in &near {
        let i = (((a - lo[0]) / cell_m) as usize).min(na - 1);
        let j = (((b - lo[1]) / cell_m) as usize).min(nb - 1);
        bins[j * na + i].push(r);
    }
    let mut levels: Vec<Option<f64>> = bins
        .iter_mut()
        .map(|v| {
            (v.len() >= MIN_CELL_POINTS).then(|| {
                let k = v.len() / 2;
                v.select_nth_unstable_by(k, f64::total_cmp);
                v[k]
            })
        })
        .collect();
    // Empty cells: the mean of their known neighbours, grown outwards a ring at a time.
    for _ in 0..na.max(nb) {
        if levels.iter().all(Option::is_some) {
            break;
        }
        let prev = levels.clone();
        for j in 0..nb {
            for i in 0..na {
                if prev[j * na + i].is_some() {
                    continue;
                }
                let mut sum = (0.0, 0);
                for (di, dj) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let (x, y) = (i as i64 + di, j as i64 + dj);
                    if x >= 0
                        && y >= 0
                        && (x as usize) < na
                        && (y as usize) < nb
                        && let Some(v) = prev[y as usize * na + x as usize]
                    {
                        sum = (sum.0 + v, sum.1 + 1);
                    }
                }
                if sum.1 > 0 {
                    levels[j * na + i] = Some(sum.0 / f64::from(sum.1));
                }
            }
        }
    }
    let levels: Vec<f64> = levels.into_iter().map(|v| v.unwrap_or(0.0)).collect();
    model.grid = Some(super::LevelGrid { origin: lo, cell_m, na, nb, levels });
}

/// The least-squares plane through `pts` (normal oriented toward `up`), or `None` for fewer than
/// three points.
fn plane_lsq(pts: &[&GroundPoint], up: &Vector3<f64>) -> Option<(Vector3<f64>, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let c = pts.iter().fold(Vector3::zeros(), |a, q| a + q.p.coords) / pts.len() as f64;
    let mut cov = Matrix3::zeros();
    for q in pts {
        let d = q.p.coords - c;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let k = eig.eigenvalues.imin();
    let mut n: Vector3<f64> = eig.eigenvectors.column(k).into_owned();
    if n.dot(up) < 0.0 {
        n = -n;
    }
    Some((n, -n.dot(&c)))
}

/// Fits the quadratic correction of `model` by iterated trimmed least squares: first on the
/// points within three tolerances of the plane, then on those within two of the surface.
fn fit_correction(points: &[GroundPoint], model: &mut GroundModel) {
    let ab = |m: &GroundModel, p: &Point3<f64>| (m.axis_a.dot(&p.coords), m.axis_b.dot(&p.coords));
    // The correction is fitted in units of a few metres, scaled so the normal equations are
    // well conditioned.
    for (round, reach) in [3.0, 2.0, 1.5].into_iter().enumerate() {
        let mut ata = SMatrix::<f64, 6, 6>::zeros();
        let mut atb = SVector::<f64, 6>::zeros();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let mut n = 0usize;
        for q in points {
            let r = if round == 0 { model.plane_height(&q.p) } else { model.height(&q.p) };
            if r.abs() >= reach * q.tol_m {
                continue;
            }
            let (a, b) = ab(model, &q.p);
            let row = SVector::<f64, 6>::from([1.0, a, b, a * a, a * b, b * b]);
            let w = 1.0 / (q.tol_m * q.tol_m);
            ata += row * row.transpose() * w;
            atb += row * (model.plane_height(&q.p) * w);
            lo = [lo[0].min(a), lo[1].min(b)];
            hi = [hi[0].max(a), hi[1].max(b)];
            n += 1;
        }
        if n < MIN_POINTS {
            return;
        }
        let ridge = QUAD_RIDGE * ata.trace() / 6.0;
        for i in 1..6 {
            ata[(i, i)] += ridge;
        }
        let Some(sol) = ata.cholesky().map(|c| c.solve(&atb)) else { return };
        if sol.iter().any(|v| !v.is_finite()) {
            return;
        }
        model.quad = [sol[0], sol[1], sol[2], sol[3], sol[4], sol[5]];
        model.fitted_ab = [[lo[0], hi[0]], [lo[1], hi[1]]];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stereo::Mount;

    fn rig() -> Rig {
        Rig::pinhole(640, 480, 500.0, 319.5, 239.5, 0.12)
    }

    /// Points of the plane seen by a camera `height` m up, tilted `tilt` degrees down, rolled
    /// `roll` degrees, on a grid of rays below the horizon.
    fn plane_points(height: f64, tilt: f64, roll: f64, bump: impl Fn(f64, f64) -> f64) -> Vec<GroundPoint> {
        let (t, r) = (tilt.to_radians(), roll.to_radians());
        let up0 = Vector3::new(0.0, -t.cos(), -t.sin());
        let rot = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), r);
        let up = rot * up0;
        let model = GroundModel::plane(up, height);
        let rig = rig();
        let mut pts = Vec::new();
        for v in (0..480).step_by(8) {
            for u in (0..640).step_by(8) {
                let ray = rig.ray(f64::from(u), f64::from(v));
                if let Some(d) = model.ray_distance(&ray) {
                    let p = Point3::from(ray * d);
                    let (a, b) = (model.axis_a.dot(&p.coords), model.axis_b.dot(&p.coords));
                    let p = p + up * bump(a, b);
                    if p.z < 8.0 {
                        pts.push(GroundPoint { p, tol_m: 0.03 });
                    }
                }
            }
        }
        pts
    }

    #[test]
    fn a_planes_points_give_its_height_tilt_and_roll_back() {
        let pts = plane_points(1.5, 25.0, 4.0, |_, _| 0.0);
        let fit = fit_ground(&pts, None, &GroundParams::default(), &rig());
        assert_eq!(fit.status, GroundStatus::Fitted, "{fit:?}");
        assert!((fit.camera_height_m.unwrap() - 1.5).abs() < 1e-6, "{fit:?}");
        assert!((fit.tilt_deg.unwrap() - 25.0).abs() < 1e-4, "{fit:?}");
        assert!((fit.roll_deg.unwrap() - 4.0).abs() < 1e-4, "{fit:?}");
        assert!(fit.residual_rms_m.unwrap() < 1e-6);
        assert_eq!(fit.inliers, fit.points);
    }

    #[test]
    fn rocks_on_the_plane_are_outliers_and_do_not_lift_it() {
        // A fifth of the points stand 0.2-0.4 m up on rocks.
        let mut pts = plane_points(2.0, 22.0, 0.0, |_, _| 0.0);
        let up = GroundModel::from_mount(
            &Mount { height_m: 2.0, tilt_deg: 22.0, forward_m: 0.0, left_m: 0.0 }.rover_from_camera(),
        )
        .normal;
        for (i, q) in pts.iter_mut().enumerate() {
            if i % 5 == 0 {
                q.p += up * (0.2 + 0.2 * ((i / 5) % 2) as f64);
            }
        }
        let fit = fit_ground(&pts, None, &GroundParams::default(), &rig());
        assert_eq!(fit.status, GroundStatus::Fitted);
        assert!((fit.camera_height_m.unwrap() - 2.0).abs() < 0.005, "{fit:?}");
        assert!((fit.tilt_deg.unwrap() - 22.0).abs() < 0.2, "{fit:?}");
        let share = fit.inliers as f64 / fit.points as f64;
        assert!((share - 0.8).abs() < 0.01, "{share}");
    }

    #[test]
    fn a_gentle_swell_is_followed_by_the_quadratic_surface() {
        // Ground rising 0.15 m over 4 m ahead, curving: a plane leaves residuals of centimetres.
        let swell = |a: f64, b: f64| 0.003 * b * b + 0.02 * a;
        let pts = plane_points(2.0, 22.0, 0.0, swell);
        let no_grid = GroundParams { grid_cell_m: 0.0, ..GroundParams::default() };
        let quad = fit_ground(&pts, None, &no_grid, &rig());
        let plane = fit_ground(&pts, None, &GroundParams { surface: Surface::Plane, ..no_grid }, &rig());
        assert_eq!(quad.status, GroundStatus::Fitted);
        assert!(quad.residual_rms_m.unwrap() < 0.003, "{quad:?}");
        assert!(quad.inliers > plane.inliers || plane.residual_rms_m.unwrap() > 0.005, "{plane:?}");
    }

    #[test]
    fn a_local_mound_the_quadratic_cannot_follow_is_followed_by_the_level_grid() {
        // A mound 6 cm high, 1.5 m across, 4 m ahead, on flat ground.
        let mound = |a: f64, b: f64| 0.06 * (-((a * a + (b - 4.0) * (b - 4.0)) / (2.0 * 0.75 * 0.75))).exp();
        let pts = plane_points(2.0, 22.0, 0.0, mound);
        let with = fit_ground(&pts, None, &GroundParams::default(), &rig());
        let without = fit_ground(&pts, None, &GroundParams { grid_cell_m: 0.0, ..GroundParams::default() }, &rig());
        let (rw, ro) = (with.residual_rms_m.unwrap_or(1.0), without.residual_rms_m.unwrap_or(0.0));
        assert!(rw < 0.6 * ro, "with the grid {rw}, without {ro}");
        assert!(with.model.as_ref().is_some_and(|m| m.grid.is_some()));
    }

    #[test]
    fn too_few_points_a_wall_and_no_points_are_states_not_panics() {
        let p = GroundParams::default();
        let none = fit_ground(&[], None, &p, &rig());
        assert_eq!(none.status, GroundStatus::TooFewPoints);
        assert!(none.message.as_deref().unwrap_or("").contains("0 valid disparities"), "{none:?}");
        // A wall 3 m ahead, facing the camera.
        let wall: Vec<GroundPoint> = (0..400)
            .map(|i| GroundPoint {
                p: Point3::new(f64::from(i % 20) * 0.1 - 1.0, f64::from(i / 20) * 0.1 - 1.0, 3.0),
                tol_m: 0.03,
            })
            .collect();
        let w = fit_ground(&wall, None, &p, &rig());
        assert_eq!(w.status, GroundStatus::NoGround, "{w:?}");
        assert!(w.message.as_deref().unwrap_or("").contains("wall"), "{w:?}");
        // With a mount, the mount's plane stands in.
        let mount = Mount { height_m: 2.0, tilt_deg: 22.0, forward_m: 0.0, left_m: 0.0 };
        let prior = GroundModel::from_mount(&mount.rover_from_camera());
        let w = fit_ground(&wall, Some(&prior), &p, &rig());
        assert_eq!(w.status, GroundStatus::Prior);
        assert!((w.tilt_deg.unwrap() - 22.0).abs() < 1e-9 && (w.camera_height_m.unwrap() - 2.0).abs() < 1e-9);
    }
}
