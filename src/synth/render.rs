//! Rendering one camera's view of a scene by ray casting: the ground as a height field, marched
//! up each image column from the bottom (a higher ray meets the ground no nearer than the ray
//! below it, so each ray starts where the last one hit), rocks as ellipsoids tested per 16-pixel
//! tile, Lambertian shading with the rocks' cast shadows, sky above the horizon, sensor noise.

use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;

use super::rng::{gauss, mix};
use super::scene::{Scene, hit_rock};
use crate::stereo::Rig;

const TILE: usize = 16;
const MAX_RANGE_M: f64 = 80.0;

/// One rendered view.
#[derive(Clone, Debug, Default)]
pub struct View {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// 8-bit sRGB, interleaved.
    pub rgb: Vec<u8>,
    /// Rock id per pixel (0 = ground or sky).
    pub instance: Vec<u16>,
    /// Depth Z along the optical axis per pixel (m; 0 for sky).
    pub depth: Vec<f32>,
}

struct Hit {
    t: f64,
    p: Point3<f64>,
    n: Vector3<f64>,
    rock: Option<usize>,
}

/// Renders the view of a camera with `rig`'s intrinsics at `world_from_camera`; `key` seeds the
/// sensor noise.
#[must_use]
pub fn render(scene: &Scene, rig: &Rig, world_from_camera: &Isometry3<f64>, key: u64) -> View {
    let (w, h) = (rig.width as usize, rig.height as usize);
    let tiles = rock_tiles(scene, rig, world_from_camera, w, h);
    let tiles_x = w.div_ceil(TILE);
    let origin = world_from_camera * Point3::origin();
    let sun = scene.params.sun();
    let max_top = scene.rocks.iter().map(|r| r.centre[2] + r.axes[2]).fold(f64::NEG_INFINITY, f64::max);
    let columns: Vec<Vec<([u8; 3], u16, f32)>> = (0..w)
        .into_par_iter()
        .map(|u| {
            let mut col = vec![([0u8; 3], 0u16, 0f32); h];
            let mut t_prev = 0.0;
            for v in (0..h).rev() {
                let dir_cam = Vector3::new((u as f64 - rig.cx) / rig.fx, (v as f64 - rig.cy) / rig.fy, 1.0);
                let z_per_t = 1.0 / dir_cam.norm();
                let d = world_from_camera.rotation * (dir_cam * z_per_t);
                let ground = march(scene, &origin, &d, t_prev * 0.97);
                if let Some(t) = ground {
                    t_prev = t;
                }
                let mut best: Option<Hit> = ground.map(|t| {
                    let p = origin + d * t;
                    Hit { t, p, n: scene.normal(p.x, p.y, p.z), rock: None }
                });
                for &ri in &tiles[(v / TILE) * tiles_x + u / TILE] {
                    let rock = &scene.rocks[ri];
                    if let Some((t, n)) = hit_rock(rock, &origin, &d)
                        && best.as_ref().is_none_or(|b| t < b.t)
                    {
                        best = Some(Hit { t, p: origin + d * t, n, rock: Some(ri) });
                    }
                }
                let px_key = mix(key ^ ((u as u64) << 32) ^ v as u64);
                col[v] = match best {
                    None => (noisy(sky(&d), scene.params.noise_levels, px_key), 0, 0.0),
                    Some(hit) => {
                        let albedo = match hit.rock {
                            Some(ri) => scene.rock_albedo(&scene.rocks[ri], &hit.p),
                            None => scene.ground_albedo(hit.p.x, hit.p.y),
                        };
                        let lambert = hit.n.dot(&sun).max(0.0);
                        let lit = if lambert > 0.0 && in_shadow(scene, &hit.p, &hit.n, &sun, max_top, hit.rock) {
                            0.0
                        } else {
                            lambert
                        };
                        let a = scene.params.ambient;
                        let light = a * (0.6 + 0.4 * hit.n.z) + (1.0 - a) * lit * 1.15;
                        let rgb = albedo.map(|c| c * light);
                        let id = hit.rock.map_or(0, |ri| scene.rocks[ri].id as u16);
                        (noisy(rgb, scene.params.noise_levels, px_key), id, (hit.t * z_per_t) as f32)
                    }
                };
            }
            col
        })
        .collect();
    let mut view =
        View { width: w, height: h, rgb: vec![0; w * h * 3], instance: vec![0; w * h], depth: vec![0.0; w * h] };
    for (u, col) in columns.into_iter().enumerate() {
        for (v, (rgb, id, z)) in col.into_iter().enumerate() {
            let i = v * w + u;
            view.rgb[3 * i..3 * i + 3].copy_from_slice(&rgb);
            view.instance[i] = id;
            view.depth[i] = z;
        }
    }
    view
}

/// The first ground hit along o + t·d from `t0` on: steps of 1 % of the distance (5 mm at
/// least), then two secant refinements.
fn march(scene: &Scene, o: &Point3<f64>, d: &Vector3<f64>, t0: f64) -> Option<f64> {
    let f = |t: f64| {
        let p = o + d * t;
        p.z - scene.height(p.x, p.y)
    };
    let mut t = t0.max(0.05);
    let mut ft = f(t);
    // Started under the ground (the ray below hit a crest): back off toward the camera.
    while ft < 0.0 && t > 0.05 {
        t *= 0.8;
        ft = f(t);
    }
    if ft < 0.0 {
        return Some(t);
    }
    loop {
        let step = (0.01 * t).max(0.005);
        let t1 = t + step;
        if t1 > MAX_RANGE_M || (d.z >= 0.0 && ft > 0.5) {
            return None;
        }
        let f1 = f(t1);
        if f1 < 0.0 {
            let (mut a, mut fa, mut b, mut fb) = (t, ft, t1, f1);
            for _ in 0..2 {
                let m = a + (b - a) * fa / (fa - fb);
                let fm = f(m);
                if fm < 0.0 {
                    (b, fb) = (m, fm);
                } else {
                    (a, fa) = (m, fm);
                }
            }
            return Some(a + (b - a) * fa / (fa - fb));
        }
        (t, ft) = (t1, f1);
    }
}

/// True when a rock stands between `p` and the sun.
fn in_shadow(
    scene: &Scene,
    p: &Point3<f64>,
    n: &Vector3<f64>,
    sun: &Vector3<f64>,
    max_top: f64,
    own: Option<usize>,
) -> bool {
    if sun.z <= 0.0 {
        return true;
    }
    let o = p + n * 0.002;
    let reach = ((max_top - o.z) / sun.z).clamp(0.0, 30.0);
    let horiz = (sun.x * sun.x + sun.y * sun.y).sqrt();
    let mut tested: Vec<u32> = Vec::new();
    let mut s = 0.0;
    while s <= reach * horiz + 0.5 {
        let t = if horiz > 0.0 { s / horiz } else { 0.0 };
        let q = o + sun * t;
        for rock in scene.rocks_near(q.x, q.y) {
            if tested.contains(&rock.id) {
                continue;
            }
            tested.push(rock.id);
            if own.is_some_and(|i| scene.rocks[i].id == rock.id) {
                // A rock's own far side is dark by its normal already; its near side cannot
                // shadow itself on a convex shape.
                continue;
            }
            if hit_rock(rock, &o, sun).is_some() {
                return true;
            }
        }
        s += 0.5;
        if horiz == 0.0 {
            break;
        }
    }
    false
}

/// A dusty butterscotch sky, lighter toward the horizon.
fn sky(d: &Vector3<f64>) -> [f64; 3] {
    let up = d.z.clamp(0.0, 1.0);
    let k = 1.0 - 0.5 * up;
    [0.80 * k, 0.64 * k, 0.50 * k]
}

/// Linear RGB to 8-bit sRGB-like (gamma 2.2) with Gaussian sensor noise of `sigma` levels.
fn noisy(rgb: [f64; 3], sigma: f64, key: u64) -> [u8; 3] {
    let mut out = [0u8; 3];
    for (c, (o, v)) in out.iter_mut().zip(rgb).enumerate() {
        let level = 255.0 * v.clamp(0.0, 1.0).powf(1.0 / 2.2) + sigma * gauss(key ^ ((c as u64 + 1) * 0x51_7CC1));
        *o = level.round().clamp(0.0, 255.0) as u8;
    }
    out
}

/// For each 16×16 tile, the rocks whose bounding sphere can be seen in it.
fn rock_tiles(scene: &Scene, rig: &Rig, world_from_camera: &Isometry3<f64>, w: usize, h: usize) -> Vec<Vec<usize>> {
    let (tx, ty) = (w.div_ceil(TILE), h.div_ceil(TILE));
    let mut tiles = vec![Vec::new(); tx * ty];
    let camera_from_world = world_from_camera.inverse();
    for (i, r) in scene.rocks.iter().enumerate() {
        let c = camera_from_world * Point3::from(r.centre);
        let rad = r.axes.iter().copied().fold(0.0, f64::max) * 1.02;
        if c.z + rad <= 0.05 || c.coords.norm() > MAX_RANGE_M + rad {
            continue;
        }
        // Tangent lines from the camera to the sphere's outline, in the x–z and y–z planes.
        let span = |a: f64, f: f64, centre: f64, n: usize| -> Option<(usize, usize)> {
            let r_az = (a * a + c.z * c.z).sqrt();
            if r_az <= rad {
                return Some((0, n - 1));
            }
            let theta = a.atan2(c.z);
            let alpha = (rad / r_az).asin();
            let lo = theta - alpha;
            let hi = theta + alpha;
            let half = std::f64::consts::FRAC_PI_2 - 1e-6;
            let plo = if lo <= -half { f64::NEG_INFINITY } else { centre + f * lo.tan() };
            let phi = if hi >= half { f64::INFINITY } else { centre + f * hi.tan() };
            if phi < 0.0 || plo > (n - 1) as f64 {
                return None;
            }
            Some((plo.max(0.0).floor() as usize, phi.min((n - 1) as f64).ceil() as usize))
        };
        let (Some((u0, u1)), Some((v0, v1))) = (span(c.x, rig.fx, rig.cx, w), span(c.y, rig.fy, rig.cy, h)) else {
            continue;
        };
        for ty_ in v0 / TILE..=v1 / TILE {
            for tx_ in u0 / TILE..=u1 / TILE {
                tiles[ty_ * tx + tx_].push(i);
            }
        }
    }
    tiles
}
