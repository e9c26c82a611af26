//! The rectified stereo rig: the left camera's pinhole intrinsics, the baseline, and where the
//! camera sits on the rover.
//!
//! Frames (README "Coordinate frames"):
//! - camera: x right, y down, z forward (along the optical axis), origin at the left camera's
//!   centre of projection;
//! - rover: x forward, y left, z up, origin on the ground directly under the camera unless
//!   `rover_from_camera` says otherwise;
//! - pixels: (u, v) with pixel centres at integer coordinates, u to the right, v down;
//! - disparity d = u_left − u_right (px), so Z = fx·B / d.
//!
//! A `rig.ron` is written by outside tools, so it accepts the short form
//! `(width: 640, height: 480, fx: 493.0, fy: 493.0, cx: 319.5, cy: 239.5, baseline_m: 0.12,
//! mount: (height_m: 2.0, tilt_deg: 22.0))`, and instead of `mount` a full
//! `rover_from_camera: (translation_m: (x, y, z), rotation_wxyz: (w, x, y, z))`.

use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Point3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How far a quaternion's norm may be from 1 before it is refused rather than normalised
/// (six written decimals give errors near 1e-6; 1e-3 catches a typo, not rounding).
pub const UNIT_QUATERNION_TOLERANCE: f64 = 1e-3;

/// The camera's mount on the rover: height above the ground and downward tilt, looking along the
/// rover's forward axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mount {
    /// Height of the camera above the ground under the rover (m).
    pub height_m: f64,
    /// Downward tilt of the optical axis below the horizontal (degrees).
    pub tilt_deg: f64,
    /// Camera position ahead of the rover origin (m); the origin is under the camera by default.
    #[serde(default)]
    pub forward_m: f64,
    /// Camera position left of the rover origin (m).
    #[serde(default)]
    pub left_m: f64,
}

impl Mount {
    /// The camera's pose in the rover frame.
    #[must_use]
    pub fn rover_from_camera(&self) -> Isometry3<f64> {
        let (s, c) = self.tilt_deg.to_radians().sin_cos();
        // Columns: the camera's x (right), y (down) and z (forward) axes in rover coordinates.
        // Tilting down by θ turns the optical axis from +x toward −z.
        let x_cam = Vector3::new(0.0, -1.0, 0.0);
        let y_cam = Vector3::new(-s, 0.0, -c);
        let z_cam = Vector3::new(c, 0.0, -s);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x_cam, y_cam, z_cam]));
        Isometry3::from_parts(
            Translation3::new(self.forward_m, self.left_m, self.height_m),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    }
}

/// A rigid transform as outside tools write it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseFile {
    /// Translation (m).
    pub translation_m: (f64, f64, f64),
    /// Rotation as a unit quaternion (w, x, y, z).
    pub rotation_wxyz: (f64, f64, f64, f64),
}

/// The rig file's fields, as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigFile {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    baseline_m: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mount: Option<Mount>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rover_from_camera: Option<PoseFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    name: Option<String>,
}

/// A rectified stereo rig, checked: positive focal lengths and baseline, a unit rotation.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    /// Image width the intrinsics are for (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Focal length along u (px).
    pub fx: f64,
    /// Focal length along v (px).
    pub fy: f64,
    /// Principal point u (px).
    pub cx: f64,
    /// Principal point v (px).
    pub cy: f64,
    /// Distance between the two centres of projection (m).
    pub baseline_m: f64,
    /// The mount, when the rig was given that way.
    pub mount: Option<Mount>,
    /// The left camera's pose in the rover frame; `None` when the rig says nothing of it, so
    /// world positions cannot be given.
    pub rover_from_camera: Option<Isometry3<f64>>,
    /// A free-form name.
    pub name: Option<String>,
}

/// A pose given as (w, x, y, z) and a translation, checked for a unit quaternion.
pub fn isometry_from_parts(t: [f64; 3], q_wxyz: [f64; 4]) -> std::result::Result<Isometry3<f64>, String> {
    if t.iter().chain(&q_wxyz).any(|v| !v.is_finite()) {
        return Err("translation and quaternion must be finite numbers".into());
    }
    let [w, x, y, z] = q_wxyz;
    let q = Quaternion::new(w, x, y, z);
    let n = q.norm();
    if (n - 1.0).abs() > UNIT_QUATERNION_TOLERANCE {
        return Err(format!("quaternion (w {w}, x {x}, y {y}, z {z}) has norm {n:.6}, not 1"));
    }
    Ok(Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), UnitQuaternion::from_quaternion(q)))
}

impl Rig {
    /// A rig with no mount: world positions unavailable.
    #[must_use]
    pub fn pinhole(width: u32, height: u32, fx: f64, cx: f64, cy: f64, baseline_m: f64) -> Self {
        Self { width, height, fx, fy: fx, cx, cy, baseline_m, mount: None, rover_from_camera: None, name: None }
    }

    /// The same rig on a mount.
    #[must_use]
    pub fn with_mount(mut self, mount: Mount) -> Self {
        self.rover_from_camera = Some(mount.rover_from_camera());
        self.mount = Some(mount);
        self
    }

    /// Parses a rig file's text; `path` names it in errors.
    pub fn from_ron(text: &str, path: &Path) -> Result<Self> {
        let opts = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let f: RigFile = opts.from_str(text).map_err(|e| {
            Error::content(path, Some((e.span.start.line, e.span.start.col)), format!("not a rig file: {}", e.code))
        })?;
        Self::from_file(f).map_err(|(key, message)| Error::content(path, crate::preset::locate_key(text, key), message))
    }

    /// Loads and checks `rig.ron`.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, "cannot read rig", e))?;
        Self::from_ron(&text, path)
    }

    /// The rig as RON text, in the short form when it came with a mount.
    #[must_use]
    pub fn to_ron(&self) -> String {
        let f = RigFile {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            baseline_m: self.baseline_m,
            mount: self.mount,
            rover_from_camera: match (self.mount, self.rover_from_camera) {
                (None, Some(iso)) => {
                    let t = iso.translation.vector;
                    let q = iso.rotation.quaternion();
                    Some(PoseFile { translation_m: (t.x, t.y, t.z), rotation_wxyz: (q.w, q.i, q.j, q.k) })
                }
                _ => None,
            },
            name: self.name.clone(),
        };
        let cfg = ron::ser::PrettyConfig::new().struct_names(false);
        let opts = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        // Plain numbers into a String cannot fail.
        opts.to_string_pretty(&f, cfg).unwrap_or_default()
    }

    fn from_file(f: RigFile) -> std::result::Result<Self, (&'static str, String)> {
        if f.width == 0 || f.height == 0 {
            return Err(("width", format!("image size {}x{} has no pixels", f.width, f.height)));
        }
        for (key, v) in [("fx", f.fx), ("fy", f.fy), ("baseline_m", f.baseline_m)] {
            if !(v.is_finite() && v > 0.0) {
                return Err((key, format!("{key} must be a positive number, got {v}")));
            }
        }
        for (key, v) in [("cx", f.cx), ("cy", f.cy)] {
            if !v.is_finite() {
                return Err((key, format!("{key} must be a finite number, got {v}")));
            }
        }
        let rover_from_camera = match (f.mount, f.rover_from_camera) {
            (Some(_), Some(_)) => {
                return Err(("rover_from_camera", "give either mount or rover_from_camera, not both".into()));
            }
            (Some(m), None) => {
                if !(m.height_m.is_finite() && m.height_m >= 0.0) {
                    return Err(("height_m", format!("mount height_m must be >= 0 m, got {}", m.height_m)));
                }
                if !(m.tilt_deg.is_finite() && m.tilt_deg > -90.0 && m.tilt_deg < 90.0) {
                    return Err((
                        "tilt_deg",
                        format!("mount tilt_deg must be in (-90, 90) degrees, got {}", m.tilt_deg),
                    ));
                }
                if !(m.forward_m.is_finite() && m.left_m.is_finite()) {
                    return Err(("forward_m", "mount offsets must be finite numbers".into()));
                }
                Some(m.rover_from_camera())
            }
            (None, Some(p)) => {
                let (tx, ty, tz) = p.translation_m;
                let (w, x, y, z) = p.rotation_wxyz;
                Some(isometry_from_parts([tx, ty, tz], [w, x, y, z]).map_err(|m| ("rotation_wxyz", m))?)
            }
            (None, None) => None,
        };
        Ok(Self {
            width: f.width,
            height: f.height,
            fx: f.fx,
            fy: f.fy,
            cx: f.cx,
            cy: f.cy,
            baseline_m: f.baseline_m,
            mount: f.mount,
            rover_from_camera,
            name: f.name,
        })
    }

    /// Whether the rig describes images of this size; the error says how they differ.
    pub fn check_size(&self, width: usize, height: usize) -> std::result::Result<(), String> {
        if (width, height) == (self.width as usize, self.height as usize) {
            Ok(())
        } else {
            Err(format!("the rig is for {}x{} images but this frame is {width}x{height}", self.width, self.height))
        }
    }

    /// Depth Z (m) of a disparity (px); `None` for a disparity that is not positive and finite.
    #[must_use]
    pub fn depth(&self, disparity_px: f64) -> Option<f64> {
        (disparity_px.is_finite() && disparity_px > 0.0).then(|| self.fx * self.baseline_m / disparity_px)
    }

    /// The disparity (px) of a point at depth `z_m`.
    #[must_use]
    pub fn disparity(&self, z_m: f64) -> f64 {
        self.fx * self.baseline_m / z_m
    }

    /// The camera-frame point seen at pixel (u, v) with disparity `d` (pinhole model).
    #[must_use]
    pub fn triangulate(&self, u: f64, v: f64, disparity_px: f64) -> Option<Point3<f64>> {
        let z = self.depth(disparity_px)?;
        Some(Point3::new((u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z))
    }

    /// Pixel (u, v) and disparity of a camera-frame point in front of the camera.
    #[must_use]
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        (p.z > 0.0).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy, self.disparity(p.z)))
    }

    /// The unit viewing ray through pixel (u, v), in the camera frame.
    #[must_use]
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHORT: &str = "(width: 640, height: 480, fx: 493.0, fy: 493.0, cx: 319.5, cy: 239.5, baseline_m: 0.12,
        mount: (height_m: 2.0, tilt_deg: 22.0))";

    fn rig() -> Rig {
        Rig::from_ron(SHORT, Path::new("rig.ron")).unwrap()
    }

    #[test]
    fn the_short_form_from_the_issue_parses() {
        let r = rig();
        assert_eq!((r.width, r.height, r.fx, r.cx, r.baseline_m), (640, 480, 493.0, 319.5, 0.12));
        assert_eq!(r.mount.unwrap().tilt_deg, 22.0);
        assert!(r.rover_from_camera.is_some());
    }

    #[test]
    fn the_optical_axis_of_a_22_degree_mount_meets_the_ground_about_5_m_ahead() {
        let iso = rig().rover_from_camera.unwrap();
        let origin = iso * Point3::origin();
        let axis = iso * Vector3::z();
        assert!((origin - Point3::new(0.0, 0.0, 2.0)).norm() < 1e-12);
        // Ground z = 0: origin + t·axis.
        let t = -origin.z / axis.z;
        let hit = origin + axis * t;
        assert!((hit.x - 2.0 / 22f64.to_radians().tan()).abs() < 1e-9, "{hit}");
        assert!(hit.x > 4.9 && hit.x < 5.0 && hit.y.abs() < 1e-12);
        // Camera x (right) is rover −y; camera y (down) has a downward component.
        assert!((iso * Vector3::x() - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert!((iso * Vector3::y()).z < -0.9);
    }

    #[test]
    fn triangulation_matches_hand_computed_points() {
        let r = rig();
        // d = 493 * 0.12 / 2 = 29.58 px puts the principal point 2 m away.
        let p = r.triangulate(319.5, 239.5, 29.58).unwrap();
        assert!((p - Point3::new(0.0, 0.0, 2.0)).norm() < 1e-12);
        // 100 px right and 50 px down at Z = 4 m: X = 100·4/493, Y = 50·4/493.
        let p = r.triangulate(419.5, 289.5, 493.0 * 0.12 / 4.0).unwrap();
        assert!((p - Point3::new(400.0 / 493.0, 200.0 / 493.0, 4.0)).norm() < 1e-12);
        assert_eq!(r.triangulate(10.0, 10.0, 0.0), None);
        assert_eq!(r.triangulate(10.0, 10.0, f64::NAN), None);
    }

    #[test]
    fn world_to_camera_to_pixel_and_back_is_the_identity() {
        let r = rig();
        let rover_from_camera = r.rover_from_camera.unwrap();
        let world_from_rover = isometry_from_parts([10.0, -3.0, 0.5], [0.9, 0.1, -0.05, 0.3]);
        assert!(world_from_rover.is_err(), "a non-unit quaternion is refused");
        let q = Quaternion::new(0.9, 0.1, -0.05, 0.3).normalize();
        let world_from_rover = isometry_from_parts([10.0, -3.0, 0.5], [q.w, q.i, q.j, q.k]).unwrap();
        let world_from_camera = world_from_rover * rover_from_camera;
        for p_world in [Point3::new(13.0, -2.0, 0.2), Point3::new(11.5, -4.0, -0.3)] {
            let p_cam = world_from_camera.inverse() * p_world;
            let (u, v, d) = r.project(&p_cam).unwrap();
            let back = world_from_camera * r.triangulate(u, v, d).unwrap();
            assert!((back - p_world).norm() < 1e-9, "{p_world} -> {back}");
        }
    }

    #[test]
    fn a_full_rover_from_camera_replaces_the_mount_and_round_trips_through_text() {
        let text = "(width: 64, height: 48, fx: 50.0, fy: 51.0, cx: 31.5, cy: 23.5, baseline_m: 0.3,
            rover_from_camera: (translation_m: (0.5, 0.0, 1.5), rotation_wxyz: (0.5, -0.5, 0.5, -0.5)), name: \"test\")";
        let r = Rig::from_ron(text, Path::new("r.ron")).unwrap();
        assert!(r.mount.is_none());
        let back = Rig::from_ron(&r.to_ron(), Path::new("again.ron")).unwrap();
        assert_eq!(back, r);
        assert_eq!(Rig::from_ron(&rig().to_ron(), Path::new("a")).unwrap(), rig());
    }

    #[test]
    fn malformed_rigs_name_the_file_the_place_and_the_fault() {
        let cases = [
            (SHORT.replace("fx: 493.0", "fx: -493.0"), "rig.ron:1:27: fx must be a positive number, got -493"),
            (SHORT.replace("fy: 493.0", "fy: 0.0"), "rig.ron:1:38: fy must be a positive number, got 0"),
            (SHORT.replace("baseline_m: 0.12", "baseline_m: 0.0"), "baseline_m must be a positive number, got 0"),
            (SHORT.replace("width: 640", "width: 0"), "image size 0x480 has no pixels"),
            (SHORT.replace("tilt_deg: 22.0", "tilt_deg: 95.0"), "mount tilt_deg must be in (-90, 90) degrees"),
            (SHORT.replace("fx:", "focal:"), "not a rig file: Unexpected field named `focal`"),
            (SHORT.replace("640", "\"640\""), "rig.ron:1:8: not a rig file: Expected integer"),
            ("(width: 640)".into(), "not a rig file"),
            (String::new(), "not a rig file"),
        ];
        for (text, want) in cases {
            let e = Rig::from_ron(&text, Path::new("rig.ron")).unwrap_err().to_string();
            assert!(e.starts_with("rig.ron"), "{e}");
            assert!(e.contains(want), "{text}\n  gave {e}\n  want {want}");
            assert!(!e.contains('\n'), "{e}");
        }
        let q = "(width: 64, height: 48, fx: 50.0, fy: 51.0, cx: 31.5, cy: 23.5, baseline_m: 0.3,
            rover_from_camera: (translation_m: (0.5, 0.0, 1.5), rotation_wxyz: (1.0, 1.0, 0.0, 0.0)))";
        let e = Rig::from_ron(q, Path::new("q.ron")).unwrap_err().to_string();
        assert!(e.contains("q.ron:2:65: quaternion") && e.contains("not 1"), "{e}");
    }

    #[test]
    fn a_size_mismatch_is_described() {
        assert_eq!(rig().check_size(640, 480), Ok(()));
        assert_eq!(
            rig().check_size(1024, 768),
            Err("the rig is for 640x480 images but this frame is 1024x768".to_string())
        );
    }
}
