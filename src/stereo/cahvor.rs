//! The CAHVOR camera model (Yakimovsky & Cunningham 1978; Gennery 2001) of the Mars rovers'
//! cameras, as PDS labels give it: C the centre of projection, A the optical axis, H and V the
//! horizontal and vertical image vectors, O the axis of radial distortion, R its coefficients.
//!
//! A point P projects to x = (p′·H)/(p′·A), y = (p′·V)/(p′·A), p′ = p + μλ, where p = P − C,
//! ζ = p·O, λ = p − ζO, τ = λ·λ/ζ², μ = r0 + r1·τ + r2·τ². Pixel centres at integer
//! coordinates, x along the line (right), y down the lines.

use nalgebra::{Matrix3, Point3, Rotation3, Vector3};

/// A CAHVOR model in some frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cahvor {
    /// Centre of projection.
    pub c: Vector3<f64>,
    /// Optical axis (unit).
    pub a: Vector3<f64>,
    /// Horizontal vector.
    pub h: Vector3<f64>,
    /// Vertical vector.
    pub v: Vector3<f64>,
    /// Distortion axis (unit).
    pub o: Vector3<f64>,
    /// Radial distortion coefficients r0, r1, r2.
    pub r: [f64; 3],
}

impl Cahvor {
    /// The CAHV model of an undistorted pinhole camera (fx, fy, cx, cy) whose axes (x right,
    /// y down, z forward) sit at `pose` in some frame: a rig's left camera in the rover frame.
    #[must_use]
    pub fn from_pinhole(fx: f64, fy: f64, cx: f64, cy: f64, pose: &nalgebra::Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        let (x, y, a) = (r * Vector3::x(), r * Vector3::y(), r * Vector3::z());
        Self { c: pose.translation.vector, a, h: x * fx + a * cx, v: y * fy + a * cy, o: a, r: [0.0; 3] }
    }

    /// The same model with every vector mapped by `m` (an orthogonal change of frame).
    #[must_use]
    pub fn transformed(&self, m: &Matrix3<f64>) -> Self {
        Self { c: m * self.c, a: m * self.a, h: m * self.h, v: m * self.v, o: m * self.o, r: self.r }
    }

    /// Pinhole parameters of the CAHV part: (fx, fy, cx, cy) = (|A×H|, |A×V|, A·H, A·V).
    #[must_use]
    pub fn pinhole(&self) -> (f64, f64, f64, f64) {
        (self.a.cross(&self.h).norm(), self.a.cross(&self.v).norm(), self.a.dot(&self.h), self.a.dot(&self.v))
    }

    /// The camera's axes (x right, y down, z along A) as a rotation in the model's frame.
    #[must_use]
    pub fn rotation(&self) -> Rotation3<f64> {
        let (fx, _, cx, _) = self.pinhole();
        let z = self.a.normalize();
        // H′ = (H − cx·A)/fx is the camera's x axis; V′ the y axis, which the calibration leaves
        // a little off square, so y is taken as z × x.
        let x = (self.h - self.a * cx) / fx;
        let x = (x - z * z.dot(&x)).normalize();
        let y = z.cross(&x);
        Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]))
    }

    /// Image position of a point, distortion included; `None` behind the camera.
    #[must_use]
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64)> {
        let p = p.coords - self.c;
        let zeta = p.dot(&self.o);
        if zeta <= 0.0 {
            return None;
        }
        let lambda = p - self.o * zeta;
        let tau = lambda.dot(&lambda) / (zeta * zeta);
        let mu = self.r[0] + self.r[1] * tau + self.r[2] * tau * tau;
        let q = p + lambda * mu;
        let d = q.dot(&self.a);
        (d > 0.0).then(|| (q.dot(&self.h) / d, q.dot(&self.v) / d))
    }

    /// The unit viewing ray through image position (x, y), distortion removed by iterating the
    /// forward model (a few steps reach 1e-6 px at Navcam distortions).
    #[must_use]
    pub fn ray(&self, x: f64, y: f64) -> Vector3<f64> {
        let rot = self.rotation();
        let (fx, fy, cx, cy) = self.pinhole();
        let pin = |u: f64, v: f64| rot * Vector3::new((u - cx) / fx, (v - cy) / fy, 1.0).normalize();
        let (mut u, mut v) = (x, y);
        let mut d = pin(u, v);
        for _ in 0..20 {
            let Some((px, py)) = self.project(&Point3::from(self.c + d)) else { break };
            let (ex, ey) = (x - px, y - py);
            if ex.abs() < 1e-9 && ey.abs() < 1e-9 {
                break;
            }
            u += ex;
            v += ey;
            d = pin(u, v);
        }
        d
    }
}

#[cfg(test)]
#[allow(clippy::unreadable_literal)] // numbers as the PDS label writes them
mod tests {
    use super::*;

    /// The first Navcam frame's model from the sol 797 drive (ROVER_NAV_FRAME).
    pub(crate) fn navcam() -> Cahvor {
        Cahvor {
            c: Vector3::new(0.919793, 0.344649, -1.8811),
            a: Vector3::new(0.880724, -0.00568853, 0.473577),
            h: Vector3::new(113.326, 305.454, 59.8235),
            v: Vector3::new(-34.7634, 0.256212, 328.976),
            o: Vector3::new(0.880724, -0.00569088, 0.473578),
            r: [0.0, 0.000116412, 0.00639452],
        }
    }

    #[test]
    fn the_navcam_model_has_the_documented_focal_length_and_principal_point() {
        let (fx, fy, cx, cy) = navcam().pinhole();
        assert!((fx - 306.0).abs() < 2.0 && (fy - 306.0).abs() < 2.0, "{fx} {fy}");
        assert!((cx - 126.4).abs() < 0.2 && (cy - 125.2).abs() < 0.2, "{cx} {cy}");
        let r = navcam().rotation();
        assert!((r.matrix().transpose() * r.matrix() - Matrix3::identity()).norm() < 1e-9);
    }

    #[test]
    fn rays_project_back_to_their_pixels_through_the_distortion() {
        let m = navcam();
        for (x, y) in [(126.4, 125.2), (10.0, 20.0), (250.0, 240.0), (0.0, 255.0)] {
            let d = m.ray(x, y);
            let (px, py) = m.project(&Point3::from(m.c + d * 3.0)).unwrap();
            assert!((px - x).abs() < 1e-6 && (py - y).abs() < 1e-6, "({x}, {y}) -> ({px}, {py})");
        }
        // The principal point looks along A.
        assert!((m.ray(m.pinhole().2, m.pinhole().3) - m.a.normalize()).norm() < 1e-3);
    }

    #[test]
    fn a_pinhole_on_a_mount_projects_as_the_pinhole_does() {
        let mount = crate::stereo::Mount { height_m: 2.0, tilt_deg: 22.0, forward_m: 0.3, left_m: 0.1 };
        let pose = mount.rover_from_camera();
        let (fx, fy, cx, cy) = (492.76, 490.0, 319.5, 239.5);
        let m = Cahvor::from_pinhole(fx, fy, cx, cy, &pose);
        let (gx, gy, gcx, gcy) = m.pinhole();
        assert!((gx - fx).abs() < 1e-9 && (gy - fy).abs() < 1e-9 && (gcx - cx).abs() < 1e-9 && (gcy - cy).abs() < 1e-9);
        // A point 4 m ahead on the ground, seen through the camera frame and through the model.
        let p = Point3::new(4.0, -0.5, 0.0);
        let q = pose.inverse() * p;
        let (u, v) = m.project(&p).unwrap();
        assert!((u - (fx * q.x / q.z + cx)).abs() < 1e-9 && (v - (fy * q.y / q.z + cy)).abs() < 1e-9);
        // Rays go back through the pixel; the horizon row of a 22° tilt lies above the middle.
        let d = m.ray(u, v);
        assert!((d - (p.coords - m.c).normalize()).norm() < 1e-9);
        assert!(m.ray(cx, cy - fy * 22f64.to_radians().tan() + 1.0).z < 0.0);
        assert!(m.ray(cx, cy - fy * 22f64.to_radians().tan() - 1.0).z > 0.0);
    }
}
