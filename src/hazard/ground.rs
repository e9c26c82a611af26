//! Hazards placed on a ground plane: each blob's ground contact (the bottom centre of its box)
//! found by intersecting its viewing ray with the ground. With one camera ([`place_on_ground`])
//! the plane is the one under the rover, through the camera model and the camera's mount, so
//! mono image sets (the Navcam drives) get positions, sizes and tracks; on a stereo frame
//! ([`place_on_fitted_ground`]) it is the ground stage's fitted plane, for a blob with no
//! disparity.

use nalgebra::{Isometry3, Point3, Vector3};

use super::localise::{DepthSource, Hazard, in_world};
use super::rock::HazardParams;
use crate::ground::GroundModel;
use crate::segment::Blob;
use crate::stereo::Rig;
use crate::stereo::cahvor::Cahvor;

/// A rock's centre from its ground contact: seen along `ray`, its axis stands half a diameter
/// beyond the contact point along the ground (`fallback` for a ray straight down), its centroid
/// half its height up (`up`, unit).
fn centre_from_contact(
    contact: &Vector3<f64>,
    ray: &Vector3<f64>,
    up: &Vector3<f64>,
    fallback: Vector3<f64>,
    diameter: f64,
    height: f64,
) -> Vector3<f64> {
    let along = (ray - up * up.dot(ray)).try_normalize(1e-12).unwrap_or(fallback);
    contact + along * (diameter / 2.0) + up * (height / 2.0)
}

/// One camera's geometry for a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MonoCamera {
    /// The camera model in the rover frame (x forward, y left, z up).
    pub model: Cahvor,
    /// The rover's pose, when known.
    pub world_from_rover: Option<Isometry3<f64>>,
    /// Height of the ground plane in the rover frame (m; 0 = the frame's origin is on the ground).
    pub ground_z_m: f64,
}

/// Places blob number `index` on the ground plane.
#[must_use]
pub fn place_on_ground(index: usize, blob: &Blob, cam: &MonoCamera, params: &HazardParams) -> Hazard {
    let mut h = Hazard::unplaced(index, blob.bbox, DepthSource::Invalid);
    let [x, y, w, bh] = blob.bbox.map(f64::from);
    // The contact point: the middle of the box's bottom row.
    let (u, v) = (x + (w - 1.0) / 2.0, y + bh - 1.0);
    let m = &cam.model;
    let d = m.ray(u, v);
    if d.z >= -1e-6 {
        return h; // at or above the horizon: the ray never meets the ground
    }
    let t = (cam.ground_z_m - m.c.z) / d.z;
    let contact = m.c + d * t;
    let (fx, _, _, _) = m.pinhole();
    // Depth along the optical axis sets the scale of the box.
    let z_axis = t * d.dot(&m.a.normalize());
    let diameter = w * z_axis / fx;
    let height = diameter * params.height_ratio;
    let centre = centre_from_contact(&contact, &d, &Vector3::z(), Vector3::x(), diameter, height);
    let rot = m.rotation();
    let cam_p = rot.inverse() * (centre - m.c);
    let world = cam.world_from_rover.map(|wr| {
        let p = wr * Point3::from(centre);
        [p.x, p.y, p.z]
    });
    h.depth_source = DepthSource::GroundPlane;
    h.place(diameter, [cam_p.x, cam_p.y, cam_p.z], world, (centre - m.c).norm(), params);
    h
}

impl MonoCamera {
    /// The left camera of a stereo rig with a mount, as one camera: its frames placed on the
    /// ground under the rover when the right image is not used. `None` without a mount.
    #[must_use]
    pub fn of_rig(rig: &Rig, world_from_rover: Option<Isometry3<f64>>) -> Option<Self> {
        let pose = rig.rover_from_camera?;
        Some(Self {
            model: Cahvor::from_pinhole(rig.fx, rig.fy, rig.cx, rig.cy, &pose),
            world_from_rover,
            ground_z_m: 0.0,
        })
    }

    /// Per pixel of a `width`×`height` frame, `true` where the viewing ray meets the ground under
    /// the rover farther than `beyond_m` from the camera, or not at all: the sky and far terrain,
    /// as the ground stage excludes them on a stereo frame, from the mount alone. Each column's
    /// boundary is found by bisection (the ground's range grows up the image), so a frame costs
    /// a dozen rays a column.
    #[must_use]
    pub fn beyond(&self, width: usize, height: usize, beyond_m: f64) -> Vec<bool> {
        let mut out = vec![false; width * height];
        if beyond_m <= 0.0 || height == 0 {
            return out;
        }
        let m = &self.model;
        let far = |u: usize, v: usize| {
            let d = m.ray(u as f64, v as f64);
            d.z >= -1e-9 || (self.ground_z_m - m.c.z) / d.z > beyond_m
        };
        for u in 0..width {
            // The first row (from the top) whose ground lies within range.
            let first_near = if far(u, height - 1) {
                height
            } else if far(u, 0) {
                let (mut lo, mut hi) = (0, height - 1); // far(lo), not far(hi)
                while hi - lo > 1 {
                    let mid = lo + (hi - lo) / 2;
                    if far(u, mid) { lo = mid } else { hi = mid }
                }
                hi
            } else {
                0
            };
            for v in 0..first_near {
                out[v * width + u] = true;
            }
        }
        out
    }
}

/// Places a hazard with no disparity on the ground stage's fitted plane: the ray through the
/// middle of its box's bottom row meets the plane there; the box width at that depth is its
/// diameter, its height the Golombek one. Left unplaced when the ray does not meet the ground.
pub fn place_on_fitted_ground(
    hz: &mut Hazard,
    rig: &Rig,
    model: &GroundModel,
    world_from_camera: Option<&Isometry3<f64>>,
    params: &HazardParams,
) {
    let [x, y, w, h] = hz.bbox.map(f64::from);
    let ray = rig.ray(x + (w - 1.0) / 2.0, y + h - 1.0);
    let Some(t) = model.ray_distance(&ray) else { return };
    let contact = ray * t;
    let diameter = w * contact.z / rig.fx;
    let height = diameter * params.height_ratio;
    let centre = Point3::from(centre_from_contact(&contact, &ray, &model.normal, model.axis_b, diameter, height));
    hz.depth_source = DepthSource::GroundPlane;
    let world = in_world(world_from_camera, &centre);
    hz.place(diameter, [centre.x, centre.y, centre.z], world, centre.coords.norm(), params);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hazard::HazardStatus;
    use crate::segment::BlobStatus;

    /// A level pinhole camera 2 m up looking along rover x: f = 100 px, principal point (50, 50).
    fn level() -> MonoCamera {
        let model = Cahvor {
            c: Vector3::new(0.0, 0.0, 2.0),
            a: Vector3::x(),
            h: Vector3::new(50.0, -100.0, 0.0),
            v: Vector3::new(50.0, 0.0, -100.0),
            o: Vector3::x(),
            r: [0.0; 3],
        };
        MonoCamera { model, world_from_rover: Some(Isometry3::translation(10.0, 0.0, 0.0)), ground_z_m: 0.0 }
    }

    #[test]
    fn one_camera_excludes_what_the_ground_stage_excludes_on_the_mounts_plane() {
        let rig = Rig::pinhole(640, 480, 492.76, 319.5, 239.5, 0.12).with_mount(crate::stereo::Mount {
            height_m: 2.0,
            tilt_deg: 22.0,
            forward_m: 0.0,
            left_m: 0.0,
        });
        let cam = MonoCamera::of_rig(&rig, None).unwrap();
        assert!(MonoCamera::of_rig(&Rig::pinhole(640, 480, 492.76, 319.5, 239.5, 0.12), None).is_none());
        let mono = cam.beyond(640, 480, 10.0);
        let plane = GroundModel::from_mount(rig.rover_from_camera.as_ref().unwrap());
        let stereo = crate::ground::exclusion_mask(&plane, &rig, 640, 480, 10.0);
        let differ = mono.iter().zip(&stereo).filter(|(a, b)| a != b).count();
        assert!(differ <= 640, "{differ} pixels differ");
        // By hand at the middle column: 10 m from a camera 2 m up is 11.5° down, 10.5° above the
        // axis of a camera tilted 22°: row 239.5 − 492.76 tan 10.46° = 148.5.
        let first_kept = (0..480).find(|&v| !mono[v * 640 + 320]).unwrap();
        assert!((148..=149).contains(&first_kept), "{first_kept}");
        assert!(cam.beyond(640, 480, 0.0).iter().all(|&e| !e));
    }

    #[test]
    fn a_box_resting_on_the_ground_is_placed_by_hand_computation() {
        // Bottom row v = 90: 40 px below the centre, so the ray drops 2 m over 5 m: contact 5 m
        // ahead. Width 21 px at 5 m: 1.05 m.
        let blob = Blob {
            bbox: [40, 80, 21, 11],
            centre_px: [50.0, 85.0],
            centroid_px: [50.0, 85.0],
            area_px: 200,
            saliency: 1.0,
            status: BlobStatus::Kept,
            score: None,
            outline: Vec::new(),
        };
        let p = HazardParams { max_diameter_m: 3.0, ..HazardParams::default() };
        let h = place_on_ground(0, &blob, &level(), &p);
        assert_eq!(h.depth_source, DepthSource::GroundPlane);
        let d = h.diameter_m.unwrap();
        assert!((d - 1.05).abs() < 1e-9, "{d}");
        let [wx, wy, wz] = h.position_world_m.unwrap();
        assert!((wx - (10.0 + 5.0 + d / 2.0)).abs() < 1e-9 && wy.abs() < 1e-9 && (wz - d * 0.25).abs() < 1e-9);
        assert_eq!(h.status, HazardStatus::TooFar, "5.5 m is past the 5 m limit");
        // Above the horizon there is no ground.
        let sky = Blob { bbox: [40, 10, 20, 20], ..blob };
        assert_eq!(place_on_ground(0, &sky, &level(), &p).depth_source, DepthSource::Invalid);
    }
}
