//! The Mars-yard: an undulating regolith height field with multi-scale albedo, sand ripples and
//! wheel tracks, and rocks as partly buried ellipsoids with sizes from Golombek's model.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::rng::{Rng, fbm, value_noise};

/// Everything that describes the terrain and its rocks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneParams {
    /// Height of the large undulations (m, peak to trough about twice this).
    pub undulation_m: f64,
    /// Sand ripple height (m); 0 for none.
    pub ripple_m: f64,
    /// Ripple wavelength (m).
    pub ripple_wavelength_m: f64,
    /// Ripple crest direction from the world x axis (degrees).
    pub ripple_dir_deg: f64,
    /// Draw an earlier rover's wheel tracks along the path.
    pub tracks: bool,
    /// Albedo contrast of the regolith texture (0..1).
    pub texture_contrast: f64,
    /// Sand colour, linear RGB in 0..1.
    pub sand_rgb: [f64; 3],
    /// Rock colour, linear RGB in 0..1 (a parameter away from the sand's).
    pub rock_rgb: [f64; 3],
    /// Golombek's k: the fraction of the ground covered by rocks of any size.
    pub rock_k: f64,
    /// Smallest rock drawn (m).
    pub min_diameter_m: f64,
    /// Largest rock drawn (m).
    pub max_diameter_m: f64,
    /// Visible height / diameter (Golombek & Rapp 1997: about 0.5).
    pub height_ratio: f64,
    /// Sun elevation above the horizon (degrees).
    pub sun_elevation_deg: f64,
    /// Sun azimuth from the world x axis, counter-clockwise (degrees).
    pub sun_azimuth_deg: f64,
    /// Share of light from the sky (shadows are this bright).
    pub ambient: f64,
    /// Sensor noise, standard deviation in 8-bit levels.
    pub noise_levels: f64,
}

impl Default for SceneParams {
    fn default() -> Self {
        easy()
    }
}

/// The `easy` scenario, and the defaults.
fn easy() -> SceneParams {
    SceneParams {
        undulation_m: 0.08,
        ripple_m: 0.0,
        ripple_wavelength_m: 0.35,
        ripple_dir_deg: 70.0,
        tracks: false,
        texture_contrast: 0.25,
        sand_rgb: [0.62, 0.45, 0.32],
        rock_rgb: [0.30, 0.20, 0.16],
        rock_k: 0.06,
        min_diameter_m: 0.06,
        max_diameter_m: 1.2,
        height_ratio: 0.5,
        sun_elevation_deg: 45.0,
        sun_azimuth_deg: 135.0,
        ambient: 0.3,
        noise_levels: 1.5,
    }
}

/// The named scenarios: `easy` (dark rocks on light sand, high sun), `sandy` (strong ripples and
/// wheel tracks), `subtle` (rocks close to the sand's colour, low sun, long shadows).
pub const SCENE_NAMES: [&str; 3] = ["easy", "sandy", "subtle"];

impl SceneParams {
    /// A named scenario.
    #[must_use]
    pub fn preset(name: &str) -> Option<Self> {
        let easy = easy();
        match name {
            "easy" => Some(easy),
            "sandy" => Some(Self {
                ripple_m: 0.02,
                tracks: true,
                texture_contrast: 0.35,
                rock_rgb: [0.36, 0.24, 0.18],
                ..easy
            }),
            "subtle" => Some(Self {
                ripple_m: 0.01,
                tracks: true,
                rock_rgb: [0.52, 0.38, 0.28],
                sun_elevation_deg: 18.0,
                sun_azimuth_deg: 160.0,
                ambient: 0.25,
                noise_levels: 2.5,
                ..easy
            }),
            _ => None,
        }
    }

    /// Golombek's q(k) = 1.79 + 0.152 / k (Golombek & Rapp 1997).
    #[must_use]
    pub fn q(&self) -> f64 {
        1.79 + 0.152 / self.rock_k
    }

    /// Checks the values.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(format!("{name} must be a positive number, got {v}")) }
        };
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(format!("{name} must be a number >= 0, got {v}")) }
        };
        nonneg("undulation_m", self.undulation_m)?;
        nonneg("ripple_m", self.ripple_m)?;
        pos("ripple_wavelength_m", self.ripple_wavelength_m)?;
        pos("rock_k", self.rock_k)?;
        if self.rock_k > 0.5 {
            return Err(format!("rock_k must be at most 0.5 (half the ground), got {}", self.rock_k));
        }
        pos("min_diameter_m", self.min_diameter_m)?;
        pos("max_diameter_m", self.max_diameter_m)?;
        if self.max_diameter_m < self.min_diameter_m {
            return Err("max_diameter_m is below min_diameter_m".into());
        }
        pos("height_ratio", self.height_ratio)?;
        if !(self.sun_elevation_deg > 0.0 && self.sun_elevation_deg <= 90.0) {
            return Err(format!("sun_elevation_deg must be in (0, 90], got {}", self.sun_elevation_deg));
        }
        if !(0.0..=1.0).contains(&self.ambient) || !(0.0..=1.0).contains(&self.texture_contrast) {
            return Err("ambient and texture_contrast must be in [0, 1]".into());
        }
        nonneg("noise_levels", self.noise_levels)?;
        for c in self.sand_rgb.iter().chain(&self.rock_rgb) {
            if !(0.0..=1.0).contains(c) {
                return Err(format!("colours must be in [0, 1], got {c}"));
            }
        }
        Ok(())
    }

    /// The unit vector toward the sun.
    #[must_use]
    pub fn sun(&self) -> Vector3<f64> {
        let (se, ce) = self.sun_elevation_deg.to_radians().sin_cos();
        let (sa, ca) = self.sun_azimuth_deg.to_radians().sin_cos();
        Vector3::new(ce * ca, ce * sa, se)
    }
}

/// One rock: an ellipsoid with semi-axes (a, b) across and c up, turned by `yaw` about the
/// vertical, its centre below the ground so that `height_m` of it shows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rock {
    /// Instance id (1-based; 0 in the instance image is no rock).
    pub id: u32,
    /// Ellipsoid centre (world, m).
    pub centre: [f64; 3],
    /// Semi-axes (m).
    pub axes: [f64; 3],
    /// Turn about the vertical (radians).
    pub yaw: f64,
    /// Visible width at the ground (m).
    pub diameter_m: f64,
    /// Visible height above the ground (m).
    pub height_m: f64,
    /// The point cairn reports as a rock's position: on its vertical axis at half its visible
    /// height (m, world).
    pub centroid_world_m: [f64; 3],
    /// Colour (linear RGB).
    pub rgb: [f64; 3],
}

/// The terrain and its rocks.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The parameters.
    pub params: SceneParams,
    /// The rocks.
    pub rocks: Vec<Rock>,
    /// Lateral position of the wheel tracks (world y, m).
    pub track_y: f64,
    seed: u64,
    /// sin and cos of the ripple direction.
    ripple_dir: (f64, f64),
    /// The slowly varying parts of the height (undulation, ripple patches and wobble) sampled
    /// every 10 cm over the scene, so that marching a ray costs a lookup, not noise octaves.
    smooth: Option<Fields>,
    /// Rock ids by 1 m cell of world (x, y), for shadow rays.
    grid: std::collections::HashMap<(i64, i64), Vec<usize>>,
}

/// A seed for one of the scene's noise fields.
fn salt(seed: u64, k: u64) -> u64 {
    seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The visible half-width of a rock of diameter `d` buried so `h` shows: c = 0.6 d puts the
/// ellipsoid's centre 0.1 d below the ground.
fn shape(d: f64, h: f64) -> (f64, f64) {
    let c = (0.6 * d).max(h * 1.05);
    (c, h - c)
}

/// Draws one diameter from Golombek's model between `lo` and `hi`: F_k(D) = k·exp(−q·D) is the
/// fraction of the ground covered by rocks at least D wide, so the number of rocks per unit area
/// and diameter is −F'(D) / (π D² / 4) ∝ exp(−q·D) / D²; sampled by inverting its tabulated
/// cumulative distribution.
pub struct GolombekSampler {
    d: Vec<f64>,
    cdf: Vec<f64>,
    /// Rocks per square metre between the limits.
    pub per_m2: f64,
}

impl GolombekSampler {
    /// The sampler for `k` between diameters `lo` and `hi` (m).
    #[must_use]
    pub fn new(k: f64, lo: f64, hi: f64) -> Self {
        let q = 1.79 + 0.152 / k;
        let n = 4096;
        let mut d = Vec::with_capacity(n + 1);
        let mut cdf = Vec::with_capacity(n + 1);
        let density = |x: f64| k * q * (-q * x).exp() / (std::f64::consts::PI * x * x / 4.0);
        let mut acc = 0.0;
        for i in 0..=n {
            // Geometric spacing: the density falls as 1/D².
            let x = lo * (hi / lo).powf(i as f64 / n as f64);
            if i > 0 {
                let x0 = d[i - 1];
                acc += 0.5 * (density(x0) + density(x)) * (x - x0);
            }
            d.push(x);
            cdf.push(acc);
        }
        Self { d, cdf, per_m2: acc }
    }

    /// One diameter.
    pub fn sample(&self, rng: &mut Rng) -> f64 {
        let target = rng.uniform() * self.per_m2;
        let i = self.cdf.partition_point(|&c| c < target).clamp(1, self.d.len() - 1);
        let (c0, c1) = (self.cdf[i - 1], self.cdf[i]);
        let t = if c1 > c0 { (target - c0) / (c1 - c0) } else { 0.0 };
        self.d[i - 1] + t * (self.d[i] - self.d[i - 1])
    }
}

impl Scene {
    /// Scatters rocks over the rectangle `x_range` × `y_range` (world m) for `seed`.
    #[must_use]
    pub fn generate(params: &SceneParams, seed: u64, x_range: (f64, f64), y_range: (f64, f64)) -> Self {
        let mut rng = Rng::new(seed);
        let mut scene = Self {
            params: params.clone(),
            rocks: Vec::new(),
            track_y: rng.range(-0.4, 0.4),
            seed,
            ripple_dir: params.ripple_dir_deg.to_radians().sin_cos(),
            smooth: None,
            grid: std::collections::HashMap::new(),
        };
        scene.smooth =
            Some(Fields::sample(&scene, (x_range.0 - 4.0, x_range.1 + 10.0), (y_range.0 - 10.0, y_range.1 + 10.0)));
        let sampler = GolombekSampler::new(params.rock_k, params.min_diameter_m, params.max_diameter_m);
        let area = (x_range.1 - x_range.0) * (y_range.1 - y_range.0);
        let count = (sampler.per_m2 * area).round() as usize;
        let mut diameters: Vec<f64> = (0..count).map(|_| sampler.sample(&mut rng)).collect();
        // Large rocks first, so small ones fill the gaps.
        diameters.sort_by(|a, b| b.total_cmp(a));
        for d in diameters {
            for _attempt in 0..8 {
                let (x, y) = (rng.range(x_range.0, x_range.1), rng.range(y_range.0, y_range.1));
                if params.tracks && (y - scene.track_y).abs() < 1.0 + d / 2.0 {
                    continue; // the tracks run where an earlier rover found a clear path
                }
                let (cx, cy) = (x.floor() as i64, y.floor() as i64);
                let overlaps = (cx - 2..=cx + 2).flat_map(|gx| (cy - 2..=cy + 2).map(move |gy| (gx, gy))).any(|cell| {
                    scene.grid.get(&cell).is_some_and(|ids| {
                        ids.iter().any(|&i| {
                            let r = &scene.rocks[i];
                            let (dx, dy) = (r.centre[0] - x, r.centre[1] - y);
                            (dx * dx + dy * dy).sqrt() < 0.5 * (r.diameter_m + d) * 1.05
                        })
                    })
                });
                if overlaps {
                    continue;
                }
                let elong = rng.range(0.8, 1.2);
                let yaw = rng.range(0.0, std::f64::consts::PI);
                let h = params.height_ratio * d * rng.range(0.85, 1.15);
                let (c, dz) = shape(d, h);
                let ground = scene.height(x, y);
                let (a, b) = (d / 2.0 * elong.sqrt(), d / 2.0 / elong.sqrt());
                // Visible width at the ground, across its wider axis: the ellipse cut there.
                let cut = (1.0 - (dz / c).powi(2)).max(0.0).sqrt();
                let shade = rng.range(0.85, 1.15);
                let rgb = params.rock_rgb.map(|v| (v * shade).clamp(0.0, 1.0));
                let id = scene.rocks.len() as u32 + 1;
                let rock = Rock {
                    id,
                    centre: [x, y, ground + dz],
                    axes: [a, b, c],
                    yaw,
                    diameter_m: 2.0 * a.max(b) * cut,
                    height_m: h,
                    centroid_world_m: [x, y, ground + h / 2.0],
                    rgb,
                };
                let reach = a.max(b);
                let index = scene.rocks.len();
                for gx in ((x - reach).floor() as i64)..=((x + reach).floor() as i64) {
                    for gy in ((y - reach).floor() as i64)..=((y + reach).floor() as i64) {
                        scene.grid.entry((gx, gy)).or_default().push(index);
                    }
                }
                scene.rocks.push(rock);
                break;
            }
        }
        scene
    }

    /// The smooth fields at (x, y): undulation height, ripple wobble, ripple patch strength.
    fn smooth_at(&self, x: f64, y: f64) -> [f64; 3] {
        if let Some(f) = &self.smooth
            && let Some(v) = f.at(x, y)
        {
            return v;
        }
        self.smooth_exact(x, y)
    }

    fn smooth_exact(&self, x: f64, y: f64) -> [f64; 3] {
        let p = &self.params;
        [
            p.undulation_m * 2.0 * (fbm(x, y, 6.0, 3, 0.45, salt(self.seed, 1)) - 0.5),
            0.6 * value_noise(x * 0.7, y * 0.7, salt(self.seed, 2)),
            value_noise(x * 0.25, y * 0.25, salt(self.seed, 3)),
        ]
    }

    /// Ground height (m) at world (x, y).
    #[must_use]
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let p = &self.params;
        let [undulation, wobble, patch] = self.smooth_at(x, y);
        let mut h = undulation;
        if p.ripple_m > 0.0 {
            let (s, c) = self.ripple_dir;
            let along = x * c + y * s;
            let phase = std::f64::consts::TAU * along / p.ripple_wavelength_m + std::f64::consts::TAU * wobble;
            h += p.ripple_m * patch * phase.sin();
        }
        if p.tracks {
            h -= 0.012 * self.track_weight(x, y);
        }
        h
    }

    /// How far inside a wheel track (x, y) is: 1 on a track's centre line, 0 off it.
    fn track_weight(&self, _x: f64, y: f64) -> f64 {
        // Two tracks 1.2 m apart, 0.25 m wide, along world x.
        let mut w: f64 = 0.0;
        for off in [-0.6, 0.6] {
            let dy = (y - self.track_y - off) / 0.11;
            if dy.abs() < 4.0 {
                w = w.max((-(dy * dy) * 0.5).exp());
            }
        }
        w
    }

    /// Surface normal of the ground at (x, y), where the height is `h`.
    #[must_use]
    pub fn normal(&self, x: f64, y: f64, h: f64) -> Vector3<f64> {
        let e = 0.005;
        let hx = (self.height(x + e, y) - h) / e;
        let hy = (self.height(x, y + e) - h) / e;
        Vector3::new(-hx, -hy, 1.0).normalize()
    }

    /// Ground albedo (linear RGB) at (x, y).
    #[must_use]
    pub fn ground_albedo(&self, x: f64, y: f64) -> [f64; 3] {
        let p = &self.params;
        let coarse = fbm(x, y, 3.0, 4, 0.55, salt(self.seed, 4)) - 0.5;
        let fine = fbm(x, y, 0.08, 2, 0.5, salt(self.seed, 5)) - 0.5;
        let mut m = 1.0 + p.texture_contrast * (1.2 * coarse + 0.8 * fine);
        if p.tracks {
            // Tread marks: compacted, darker soil with cross bars every 0.15 m.
            let t = self.track_weight(x, y);
            let bars = if (x / 0.15).rem_euclid(1.0) < 0.35 { 1.0 } else { 0.0 };
            m *= 1.0 - t * (0.12 + 0.1 * bars);
        }
        p.sand_rgb.map(|c| (c * m).clamp(0.0, 1.0))
    }

    /// Rock albedo at a surface point: its colour with a fine mottle.
    #[must_use]
    pub fn rock_albedo(&self, rock: &Rock, p: &Point3<f64>) -> [f64; 3] {
        let n = value_noise(p.x * 20.0 + p.z * 13.0, p.y * 20.0 - p.z * 7.0, salt(self.seed, 100 + u64::from(rock.id)))
            - 0.5;
        rock.rgb.map(|c| (c * (1.0 + 0.3 * n)).clamp(0.0, 1.0))
    }

    /// Rocks whose footprint touches the 1 m cell holding (x, y).
    pub fn rocks_near(&self, x: f64, y: f64) -> impl Iterator<Item = &Rock> {
        self.grid
            .get(&(super::rng::floor_i64(x), super::rng::floor_i64(y)))
            .into_iter()
            .flat_map(|v| v.iter().filter_map(|&i| self.rocks.get(i)))
    }
}

/// Fields sampled on a regular grid, read back bilinearly.
#[derive(Clone, Debug)]
struct Fields {
    x0: f64,
    y0: f64,
    nx: usize,
    ny: usize,
    data: Vec<[f32; 3]>,
}

impl Fields {
    const STEP: f64 = 0.1;

    fn sample(scene: &Scene, xr: (f64, f64), yr: (f64, f64)) -> Self {
        let nx = ((xr.1 - xr.0) / Self::STEP).ceil() as usize + 2;
        let ny = ((yr.1 - yr.0) / Self::STEP).ceil() as usize + 2;
        let mut data = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let v = scene.smooth_exact(xr.0 + i as f64 * Self::STEP, yr.0 + j as f64 * Self::STEP);
                data.push(v.map(|x| x as f32));
            }
        }
        Self { x0: xr.0, y0: yr.0, nx, ny, data }
    }

    fn at(&self, x: f64, y: f64) -> Option<[f64; 3]> {
        let (gx, gy) = ((x - self.x0) / Self::STEP, (y - self.y0) / Self::STEP);
        if gx < 0.0 || gy < 0.0 {
            return None;
        }
        let (i, j) = (gx as usize, gy as usize);
        if i + 1 >= self.nx || j + 1 >= self.ny {
            return None;
        }
        let (tx, ty) = (gx - i as f64, gy - j as f64);
        let at = |i: usize, j: usize| self.data[j * self.nx + i];
        let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
        let mut out = [0.0; 3];
        for k in 0..3 {
            let top = f64::from(a[k]) + (f64::from(b[k]) - f64::from(a[k])) * tx;
            let bottom = f64::from(c[k]) + (f64::from(d[k]) - f64::from(c[k])) * tx;
            out[k] = top + (bottom - top) * ty;
        }
        Some(out)
    }
}

/// Where a ray from `o` along `d` (unit) first meets `rock`'s ellipsoid, if at all: the ray
/// parameter and the outward normal.
#[must_use]
pub fn hit_rock(rock: &Rock, o: &Point3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
    let [a, b, c] = rock.axes;
    let (s, co) = rock.yaw.sin_cos();
    // Into the ellipsoid's frame: translate, turn by −yaw, scale to the unit sphere.
    let rel = o - Point3::from(rock.centre);
    let to_local = |v: Vector3<f64>| Vector3::new((co * v.x + s * v.y) / a, (-s * v.x + co * v.y) / b, v.z / c);
    let (lo, ld) = (to_local(rel), to_local(*d));
    let qa = ld.dot(&ld);
    let qb = 2.0 * lo.dot(&ld);
    let qc = lo.dot(&lo) - 1.0;
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return None;
    }
    let t = (-qb - disc.sqrt()) / (2.0 * qa);
    if t <= 1e-6 {
        return None;
    }
    let pl = lo + ld * t;
    // The gradient of the implicit surface, back in the world frame.
    let g = Vector3::new(pl.x / a, pl.y / b, pl.z / c);
    let n = Vector3::new(co * g.x - s * g.y, s * g.x + co * g.y, g.z).normalize();
    Some((t, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_golombek_sampler_reproduces_the_cumulative_fractional_area() {
        let (k, lo, hi) = (0.08, 0.05, 2.0);
        let s = GolombekSampler::new(k, lo, hi);
        let mut rng = Rng::new(3);
        let n = 200_000;
        let mut area: Vec<(f64, f64)> = (0..n)
            .map(|_| {
                let d = s.sample(&mut rng);
                (d, std::f64::consts::PI * d * d / 4.0)
            })
            .collect();
        area.sort_by(|a, b| b.0.total_cmp(&a.0));
        // The covered fraction of rocks ≥ D over the ground that holds n rocks, against
        // F_k(D) − F_k(hi) (the model truncated at hi).
        let ground = n as f64 / s.per_m2;
        let q = 1.79 + 0.152 / k;
        let f = |d: f64| k * (-q * d).exp();
        let mut acc = 0.0;
        let mut checked = 0;
        let mut next = [1.0, 0.5, 0.3, 0.2, 0.1];
        for &(d, a) in &area {
            acc += a;
            if let Some(pos) = next.iter().position(|&x| d <= x) {
                let want = f(next[pos]) - f(hi);
                let got = acc / ground;
                assert!((got - want).abs() < 0.08 * want + 1e-4, "D {}: {got} vs {want}", next[pos]);
                next[pos] = -1.0;
                checked += 1;
            }
        }
        assert_eq!(checked, 5);
        // And the whole range covers F(lo) − F(hi) of the ground (the rare large rocks carry
        // most of the area, hence the sampling tolerance).
        let total = acc / ground;
        assert!((total - (f(lo) - f(hi))).abs() < 0.05 * f(lo), "{total} vs {}", f(lo) - f(hi));
    }

    #[test]
    fn a_ray_down_onto_a_rock_meets_its_top_at_the_visible_height() {
        let scene = Scene::generate(&SceneParams { rock_k: 0.01, ..SceneParams::default() }, 1, (0.0, 1.0), (0.0, 1.0));
        let rock = Rock {
            id: 1,
            centre: [0.0, 0.0, -0.05],
            axes: [0.25, 0.25, 0.3],
            yaw: 0.3,
            diameter_m: 0.5,
            height_m: 0.25,
            centroid_world_m: [0.0, 0.0, 0.125],
            rgb: [0.3; 3],
        };
        let (t, n) = hit_rock(&rock, &Point3::new(0.0, 0.0, 2.0), &Vector3::new(0.0, 0.0, -1.0)).unwrap();
        assert!((t - 1.75).abs() < 1e-9, "{t}");
        assert!((n - Vector3::z()).norm() < 1e-9);
        assert!(hit_rock(&rock, &Point3::new(1.0, 0.0, 2.0), &Vector3::new(0.0, 0.0, -1.0)).is_none());
        assert!(scene.params.validate().is_ok());
        for name in SCENE_NAMES {
            assert!(SceneParams::preset(name).unwrap().validate().is_ok(), "{name}");
        }
    }
}
