//! The ground, per stereo frame: a robust surface fitted to the disparity, the height of every
//! pixel above it, the horizon it implies, and the heights of rocks measured on it.
//!
//! - [`fit`]: RANSAC for a plane in the camera frame (the rig's mount, when known, is the first
//!   hypothesis and bounds the tilt), then a smooth quadratic correction in the plane's own
//!   coordinates, refitted on its inliers, so gentle slopes and undulation are followed. Too few
//!   points, or no plane that could be ground (a wall), is a [`GroundStatus`], never a panic.
//! - [`height`]: the height-above-ground map (m) from a disparity map at full or half resolution,
//!   the excluded pixels (above the horizon, or where the ground lies beyond `exclude_beyond_m`),
//!   and a rock's measured height from the 3D points on it.
//!
//! The pipeline runs it before detection when `ground.enabled` (stage ids `ground_disparity`,
//! `ground_fit`, `ground_height`): matching at half resolution over the frame (or the full-frame
//! map when the preset matches the full frame), so the ground, the horizon and the height channel
//! are known before saliency looks at the image.

pub mod fit;
pub mod height;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

pub use fit::GroundPoint;

pub use fit::fit_ground;
pub use height::{
    MeasuredRock, exclusion_mask, height_map, keep_matched_within, measured_height, rock_extent, sample_points,
};

/// The ground stage's parameters (preset section `ground`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GroundParams {
    /// Fit the ground on stereo frames (needs a right image).
    pub enabled: bool,
    /// The surface fitted: a plane, or a plane with a smooth quadratic correction.
    pub surface: Surface,
    /// Match at half resolution for the ground and the height map (4× fewer pixels, half the
    /// disparities); off: match the full frame at full resolution. A preset that matches the
    /// full frame anyway (`stereo.mode: Full`) uses that map.
    pub half_resolution: bool,
    /// A point within this of the surface (plus its disparity noise) is ground (m).
    pub inlier_m: f64,
    /// Disparity noise (px at full resolution) turned into a height tolerance that grows with
    /// range squared.
    pub disparity_noise_px: f64,
    /// Points farther than this are not used for the fit (m).
    pub max_fit_range_m: f64,
    /// RANSAC hypotheses.
    pub iterations: u32,
    /// The fit fails when fewer of the usable points than this share are ground.
    pub min_inlier_share: f64,
    /// With a mount: the ground's normal may differ from the mount's "up" by at most this
    /// (degrees); without one, from the camera's "up" by at most `max_tilt_deg`.
    pub max_prior_deviation_deg: f64,
    /// Without a mount: the largest camera tilt a ground plane may imply (degrees).
    pub max_tilt_deg: f64,
    /// Exclude pixels above the horizon and where the ground lies beyond this range (m): the
    /// sky and far terrain. 0: exclude nothing.
    pub exclude_beyond_m: f64,
    /// Fill the excluded pixels before saliency, as fixed masks are; off: only zero them after
    /// it (cheaper, and enough when the instance stage makes the candidates; a saliency-only
    /// detector needs the fill, README, Results).
    pub fill_excluded: bool,
    /// Side of the cells on which the ground's local level is taken after the quadratic (m; 0:
    /// none): undulation and ripples a quadratic cannot follow.
    pub grid_cell_m: f64,
    /// A measured rock's box grows over the pixels around it that stand at least this share of
    /// its height (and `grow_height_m`) above the ground, connected to it (0: boxes as found).
    pub extent_share: f64,
    /// Weight of the height channel beside the saliency map (0: saliency alone).
    pub height_weight: f32,
    /// Height at which the height channel saturates (m).
    pub height_full_m: f64,
    /// Regions standing at least this high seed height candidates in the instance stage (m;
    /// 0: none).
    pub seed_height_m: f64,
    /// Height candidates grow over pixels at least this high (m).
    pub grow_height_m: f64,
}

impl Default for GroundParams {
    fn default() -> Self {
        Self {
            enabled: false,
            surface: Surface::Quadratic,
            half_resolution: true,
            inlier_m: 0.03,
            disparity_noise_px: 0.3,
            max_fit_range_m: 8.0,
            iterations: 200,
            min_inlier_share: 0.25,
            max_prior_deviation_deg: 15.0,
            max_tilt_deg: 70.0,
            exclude_beyond_m: 10.0,
            fill_excluded: true,
            grid_cell_m: 1.0,
            extent_share: 0.0,
            height_weight: 0.0,
            height_full_m: 0.3,
            seed_height_m: 0.0,
            grow_height_m: 0.03,
        }
    }
}

impl GroundParams {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let pos = |key: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err((key, format!("{key} must be a number > 0, got {v}"))) }
        };
        let non_neg = |key: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 { Ok(()) } else { Err((key, format!("{key} must be a number >= 0, got {v}"))) }
        };
        pos("inlier_m", self.inlier_m)?;
        non_neg("disparity_noise_px", self.disparity_noise_px)?;
        pos("max_fit_range_m", self.max_fit_range_m)?;
        non_neg("exclude_beyond_m", self.exclude_beyond_m)?;
        non_neg("grid_cell_m", self.grid_cell_m)?;
        if !(self.extent_share.is_finite() && (0.0..=1.0).contains(&self.extent_share)) {
            return Err(("extent_share", format!("extent_share must be in [0, 1], got {}", self.extent_share)));
        }
        if self.grid_cell_m > 0.0 && self.grid_cell_m < 0.1 {
            return Err((
                "grid_cell_m",
                format!("grid_cell_m must be 0 (off) or at least 0.1 m, got {}", self.grid_cell_m),
            ));
        }
        pos("height_full_m", self.height_full_m)?;
        non_neg("seed_height_m", self.seed_height_m)?;
        non_neg("grow_height_m", self.grow_height_m)?;
        non_neg("height_weight", f64::from(self.height_weight))?;
        if !(1..=100_000).contains(&self.iterations) {
            return Err(("iterations", format!("iterations must be 1 to 100000, got {}", self.iterations)));
        }
        if !(self.min_inlier_share.is_finite() && (0.0..=1.0).contains(&self.min_inlier_share)) {
            return Err((
                "min_inlier_share",
                format!("min_inlier_share must be in [0, 1], got {}", self.min_inlier_share),
            ));
        }
        for (key, v) in [("max_prior_deviation_deg", self.max_prior_deviation_deg), ("max_tilt_deg", self.max_tilt_deg)]
        {
            if !(v.is_finite() && v > 0.0 && v <= 90.0) {
                return Err((key, format!("{key} must be in (0, 90] degrees, got {v}")));
            }
        }
        if self.seed_height_m > 0.0 && self.grow_height_m > self.seed_height_m {
            return Err((
                "grow_height_m",
                format!(
                    "grow_height_m ({}) is above seed_height_m ({}): regions could not grow from their seeds",
                    self.grow_height_m, self.seed_height_m
                ),
            ));
        }
        Ok(())
    }
}

/// The ground surface fitted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Surface {
    /// One plane.
    Plane,
    /// A plane with a quadratic correction in its own coordinates (gentle slopes, undulation).
    #[default]
    Quadratic,
}

/// How the frame's ground was found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GroundStatus {
    /// The stage is off, or the frame has no stereo.
    #[default]
    Off,
    /// Fitted to this frame's disparity.
    Fitted,
    /// Too little ground was seen; the rig's mount gives the plane instead.
    Prior,
    /// Too few valid disparities to fit anything, and no mount to fall back on.
    TooFewPoints,
    /// No plane that could be ground (tilted beyond the limits, or the camera below it: a wall,
    /// a cliff), and no mount to fall back on.
    NoGround,
}

/// A ground surface in the camera frame: height(P) = n·P + h − s(a, b) − g(a, b), with (a, b)
/// the point's coordinates along the plane, s the quadratic correction (zero for a plane) and g
/// the grid of local levels (none unless `grid_cell_m` > 0).
#[derive(Clone, Debug, PartialEq)]
pub struct GroundModel {
    /// The plane's unit normal, pointing up (away from the ground, toward the camera side).
    pub normal: Vector3<f64>,
    /// The camera's height above the plane (m): n·0 + h.
    pub offset_m: f64,
    /// First in-plane axis (the camera's x projected onto the plane).
    pub axis_a: Vector3<f64>,
    /// Second in-plane axis (n × a: forward along the ground).
    pub axis_b: Vector3<f64>,
    /// Quadratic correction s(a, b) = c0 + c1 a + c2 b + c3 a² + c4 ab + c5 b² (m).
    pub quad: [f64; 6],
    /// The range of a and b the correction was fitted over; outside it, it is held at its edge
    /// value rather than extrapolated.
    pub fitted_ab: [[f64; 2]; 2],
    /// Local ground levels left after the quadratic, on a square grid in (a, b).
    pub grid: Option<LevelGrid>,
}

/// The ground's local level (m) on square cells of the plane's (a, b) coordinates, interpolated
/// bilinearly between cell centres and held at the edge cells.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelGrid {
    /// (a, b) of the first cell's corner.
    pub origin: [f64; 2],
    /// Cell side (m).
    pub cell_m: f64,
    /// Cells along a.
    pub na: usize,
    /// Cells along b.
    pub nb: usize,
    /// Levels, row-major over b then a.
    pub levels: Vec<f64>,
}

impl LevelGrid {
    /// The level at (a, b).
    #[must_use]
    pub fn level(&self, a: f64, b: f64) -> f64 {
        let fa = ((a - self.origin[0]) / self.cell_m - 0.5).clamp(0.0, (self.na - 1) as f64);
        let fb = ((b - self.origin[1]) / self.cell_m - 0.5).clamp(0.0, (self.nb - 1) as f64);
        // Both are clamped to ≥ 0 (or NaN, which casts to 0 as its floor does): truncation is
        // their floor, without a call to libm's `floor` per point.
        let (ia, ib) = (fa as usize, fb as usize);
        let (ja, jb) = ((ia + 1).min(self.na - 1), (ib + 1).min(self.nb - 1));
        let (ta, tb) = (fa - ia as f64, fb - ib as f64);
        let at = |i: usize, j: usize| self.levels[j * self.na + i];
        let top = at(ia, ib) * (1.0 - ta) + at(ja, ib) * ta;
        let bottom = at(ia, jb) * (1.0 - ta) + at(ja, jb) * ta;
        top * (1.0 - tb) + bottom * tb
    }
}

impl GroundModel {
    /// The plane n·P + h = 0 with `normal` pointing up, no correction.
    #[must_use]
    pub fn plane(normal: Vector3<f64>, offset_m: f64) -> Self {
        let n = normal.normalize();
        let x = Vector3::x();
        let a = (x - n * n.dot(&x)).try_normalize(1e-9).unwrap_or_else(|| n.cross(&Vector3::z()).normalize());
        let b = n.cross(&a);
        Self { normal: n, offset_m, axis_a: a, axis_b: b, quad: [0.0; 6], fitted_ab: [[0.0; 2]; 2], grid: None }
    }

    /// The plane the rig's mount implies: up is the rover's +z, the camera `height_m` above it.
    #[must_use]
    pub fn from_mount(rover_from_camera: &nalgebra::Isometry3<f64>) -> Self {
        let up = rover_from_camera.rotation.inverse() * Vector3::z();
        Self::plane(up, rover_from_camera.translation.vector.z)
    }

    /// The correction s at in-plane coordinates (a, b).
    #[must_use]
    pub fn correction(&self, a: f64, b: f64) -> f64 {
        let q = &self.quad;
        let [[a0, a1], [b0, b1]] = self.fitted_ab;
        let (a, b) = (a.clamp(a0, a1.max(a0)), b.clamp(b0, b1.max(b0)));
        q[0] + q[1] * a + q[2] * b + q[3] * a * a + q[4] * a * b + q[5] * b * b
    }

    /// Height of a camera-frame point above the ground surface (m; negative below it).
    #[must_use]
    pub fn height(&self, p: &Point3<f64>) -> f64 {
        let v = p.coords;
        let (a, b) = (self.axis_a.dot(&v), self.axis_b.dot(&v));
        let level = self.grid.as_ref().map_or(0.0, |g| g.level(a, b));
        self.normal.dot(&v) + self.offset_m - self.correction(a, b) - level
    }

    /// Height above the plane alone, without the correction.
    #[must_use]
    pub fn plane_height(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) + self.offset_m
    }

    /// The camera's tilt below the horizontal implied by the plane (degrees): the angle between
    /// the optical axis and the plane.
    #[must_use]
    pub fn tilt_deg(&self) -> f64 {
        (-self.normal.z).clamp(-1.0, 1.0).asin().to_degrees()
    }

    /// The camera's roll relative to the plane (degrees; positive: the ground rises to the
    /// right of the image).
    #[must_use]
    pub fn roll_deg(&self) -> f64 {
        self.normal.x.atan2(-self.normal.y).to_degrees()
    }

    /// Where the ray through pixel (u, v) meets the plane, as a distance along the ray (m), or
    /// `None` when it points at or above the horizon.
    #[must_use]
    pub fn ray_distance(&self, ray: &Vector3<f64>) -> Option<f64> {
        let nd = self.normal.dot(ray);
        (nd < -1e-12).then(|| -self.offset_m / nd).filter(|t| *t > 0.0)
    }
}

/// The ground found in one frame, as JSONL reports it.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct GroundFit {
    /// How it was found.
    pub status: GroundStatus,
    /// The surface (with `Prior`, the mount's plane).
    #[serde(skip)]
    pub model: Option<GroundModel>,
    /// Points offered to the fit.
    pub points: usize,
    /// Points on the ground.
    pub inliers: usize,
    /// Root mean square of the inliers' heights above the surface (m).
    pub residual_rms_m: Option<f64>,
    /// Median absolute height of the inliers (m).
    pub residual_median_m: Option<f64>,
    /// The camera's height above the ground plane (m).
    pub camera_height_m: Option<f64>,
    /// The camera's tilt below the ground plane (degrees).
    pub tilt_deg: Option<f64>,
    /// The camera's roll over the ground plane (degrees).
    pub roll_deg: Option<f64>,
    /// The horizon's row at the image's middle column (px; may lie outside the image).
    pub horizon_row: Option<f64>,
    /// What went wrong, in a sentence, when the status is not `Fitted`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
}

impl GroundFit {
    /// Fills the derived figures from `model` for a rig with principal point (cx, cy) and focal
    /// lengths (fx, fy), image width `width`.
    pub(crate) fn describe(&mut self, model: GroundModel, rig: &crate::stereo::Rig) {
        self.camera_height_m = Some(model.offset_m);
        self.tilt_deg = Some(model.tilt_deg());
        self.roll_deg = Some(model.roll_deg());
        self.horizon_row = height::horizon_row(&model, rig, f64::from(rig.width - 1) / 2.0);
        self.model = Some(model);
    }
}
