//! One blob to one hazard: the disparity it stands at, its position, its size, its verdict.

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

use super::rock::{HazardParams, centre_depth_behind_face};
use crate::segment::Blob;
use crate::stereo::roi::middle_half;
use crate::stereo::{DisparityMap, Rig};

/// Where a hazard's disparity came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthSource {
    /// The disparity at the box centre.
    Centre,
    /// The median of the valid disparities in the middle half of the box (the centre had none).
    BoxMedian,
    /// No valid disparity in the middle half of the box: the hazard has no position.
    Invalid,
    /// No stereo for this frame.
    None,
    /// No disparity (or one camera): the ray through the box's bottom centre met the ground
    /// plane (the mono camera's, or the ground stage's).
    GroundPlane,
}

/// Where a hazard's height came from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeightSource {
    /// The diameter times the Golombek ratio (no ground model, or too few points on the rock).
    #[default]
    Golombek,
    /// Measured: the top of the rock's 3D points above the ground model.
    Measured,
}

/// Why a hazard is kept or not.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HazardStatus {
    /// A hazard.
    Kept,
    /// Narrower than `min_diameter_m`.
    TooSmall,
    /// Wider than `max_diameter_m`.
    TooLarge,
    /// Beyond `max_range_m`.
    TooFar,
    /// Lower than `min_height_m`: the rover clears it.
    TooLow,
}

/// A blob placed in metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hazard {
    /// Index of the blob in `FrameResult::blobs`.
    pub blob: usize,
    /// The blob's box (x, y, w, h), px.
    pub bbox: [u32; 4],
    /// The disparity used (px).
    pub disparity_px: Option<f64>,
    /// Where the disparity came from.
    pub depth_source: DepthSource,
    /// The rock's centre in the camera frame (m).
    pub position_cam_m: Option<[f64; 3]>,
    /// The rock's centre in the world frame (m), with a pose.
    pub position_world_m: Option<[f64; 3]>,
    /// Distance from the camera to the rock's centre (m).
    pub range_m: Option<f64>,
    /// Width of the box at the rock's depth (m).
    pub diameter_m: Option<f64>,
    /// Height (m): measured above the ground, or from the diameter and the Golombek ratio.
    pub height_m: Option<f64>,
    /// Where the height came from.
    pub height_source: HeightSource,
    /// Kept, or the filter that removed it.
    pub status: HazardStatus,
    /// The confirmed track it belongs to (set by the tracker; `None` while tentative).
    pub track_id: Option<u64>,
}

impl Hazard {
    /// A kept hazard for blob `index` with no position yet.
    #[must_use]
    pub fn unplaced(index: usize, bbox: [u32; 4], depth_source: DepthSource) -> Self {
        Self {
            blob: index,
            bbox,
            disparity_px: None,
            depth_source,
            position_cam_m: None,
            position_world_m: None,
            range_m: None,
            diameter_m: None,
            height_m: None,
            height_source: HeightSource::Golombek,
            status: HazardStatus::Kept,
            track_id: None,
        }
    }

    /// Places the hazard: its size (height from the Golombek ratio), its centre in the camera
    /// (and world) frame, its range, and the filters' verdict.
    pub fn place(
        &mut self,
        diameter_m: f64,
        position_cam_m: [f64; 3],
        position_world_m: Option<[f64; 3]>,
        range_m: f64,
        params: &HazardParams,
    ) {
        self.diameter_m = Some(diameter_m);
        self.height_m = Some(diameter_m * params.height_ratio);
        self.height_source = HeightSource::Golombek;
        self.position_cam_m = Some(position_cam_m);
        self.position_world_m = position_world_m;
        self.range_m = Some(range_m);
        self.rejudge(params);
    }

    /// Replaces the Golombek height with a measured one, and the position with the centre the
    /// ground model gives (over the rock's top, at half its height), and judges again.
    pub fn set_measured(
        &mut self,
        height_m: f64,
        position_cam_m: [f64; 3],
        position_world_m: Option<[f64; 3]>,
        params: &HazardParams,
    ) {
        self.height_m = Some(height_m);
        self.height_source = HeightSource::Measured;
        self.position_cam_m = Some(position_cam_m);
        self.position_world_m = position_world_m;
        self.range_m = Some(position_cam_m.iter().map(|v| v * v).sum::<f64>().sqrt());
        self.rejudge(params);
    }

    /// A box that the frame's left or right edge cuts holds only part of the rock's width, so its
    /// width would call a large rock leaving the view small; its height in the image is whole.
    /// Such a hazard's diameter is taken from the taller of its box's sides (at its range a rock
    /// on the ground looks about as tall as it is wide, a little less: the estimate errs small),
    /// its Golombek height follows, and it is judged again. Returns whether it was cut.
    pub fn widen_if_cut(&mut self, frame_w: u32, params: &HazardParams) -> bool {
        let [x, _, w, h] = self.bbox;
        let cut = x == 0 || x + w >= frame_w;
        let Some(d) = self.diameter_m else { return false };
        if !cut || h <= w || w == 0 {
            return false;
        }
        let widened = d * f64::from(h) / f64::from(w);
        self.diameter_m = Some(widened);
        if self.height_source == HeightSource::Golombek {
            self.height_m = Some(widened * params.height_ratio);
        }
        self.rejudge(params);
        true
    }

    fn rejudge(&mut self, params: &HazardParams) {
        if let (Some(d), Some(r), Some(h)) = (self.diameter_m, self.range_m, self.height_m) {
            // Every diameter is a box side at the rock's depth, so a pixel at the rock is the
            // diameter over that side: the width, or for a box the frame's edge cuts its height
            // (`widen_if_cut`). The wider side stands for both (for a box taller than wide the
            // margin comes out a little smaller than asked, never larger).
            let [_, _, w, bh] = self.bbox;
            let per_px = d / f64::from(w.max(bh).max(1));
            let range = super::rock::Range { range_m: r, disparity_px: self.disparity_px };
            self.status = super::rock::judge(d, h, range, per_px, params);
        }
    }
}

/// The disparity a box stands at: at its centre, else the median over the middle half of the
/// box, else none.
#[must_use]
pub fn sample_disparity(bbox: [u32; 4], centre_px: [f32; 2], disp: &DisparityMap) -> (Option<f64>, DepthSource) {
    let (u, v) = (centre_px[0].round().max(0.0) as usize, centre_px[1].round().max(0.0) as usize);
    if let Some(d) = disp.get(u, v) {
        return (Some(f64::from(d)), DepthSource::Centre);
    }
    let r = middle_half(bbox);
    let mut vals: Vec<f32> = Vec::new();
    for y in r.y0..r.y1.min(disp.height()) {
        for x in r.x0..r.x1.min(disp.width()) {
            if let Some(d) = disp.get(x, y) {
                vals.push(d);
            }
        }
    }
    if vals.is_empty() {
        return (None, DepthSource::Invalid);
    }
    vals.sort_by(f32::total_cmp);
    let n = vals.len();
    let med = if n % 2 == 1 {
        f64::from(vals[n / 2])
    } else {
        f64::midpoint(f64::from(vals[n / 2 - 1]), f64::from(vals[n / 2]))
    };
    (Some(med), DepthSource::BoxMedian)
}

/// A camera-frame point in the world frame, when the camera's pose is known.
#[must_use]
pub fn in_world(world_from_camera: Option<&Isometry3<f64>>, p: &Point3<f64>) -> Option<[f64; 3]> {
    world_from_camera.map(|t| {
        let w = t * p;
        [w.x, w.y, w.z]
    })
}

/// Places blob number `index` using the disparity map (or `None` for a frame without stereo).
#[must_use]
pub fn localise(
    index: usize,
    blob: &Blob,
    stereo: Option<(&DisparityMap, &Rig)>,
    params: &HazardParams,
    world_from_camera: Option<&Isometry3<f64>>,
) -> Hazard {
    let mut h = Hazard::unplaced(index, blob.bbox, DepthSource::None);
    let Some((disp, rig)) = stereo else { return h };
    let (d, source) = sample_disparity(blob.bbox, blob.centre_px, disp);
    h.depth_source = source;
    h.disparity_px = d;
    let (u, v) = (f64::from(blob.centre_px[0]), f64::from(blob.centre_px[1]));
    let Some(front) = d.and_then(|d| rig.triangulate(u, v, d)) else {
        h.depth_source = DepthSource::Invalid;
        return h;
    };
    // Box width in pixels spans the rock's width at the depth of its face.
    let diameter = f64::from(blob.bbox[2]) * front.z / rig.fx;
    let centre: Point3<f64> = front + rig.ray(u, v) * centre_depth_behind_face(diameter);
    let world = in_world(world_from_camera, &centre);
    h.place(diameter, [centre.x, centre.y, centre.z], world, centre.coords.norm(), params);
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::BlobStatus;

    fn blob(bbox: [u32; 4]) -> Blob {
        let [x, y, w, h] = bbox;
        let centre_px = [x as f32 + (w as f32 - 1.0) / 2.0, y as f32 + (h as f32 - 1.0) / 2.0];
        Blob {
            bbox,
            centre_px,
            centroid_px: centre_px,
            area_px: w * h,
            saliency: 1.0,
            status: BlobStatus::Kept,
            score: None,
            outline: Vec::new(),
        }
    }

    fn rig() -> Rig {
        Rig::pinhole(640, 480, 500.0, 319.5, 239.5, 0.12)
    }

    #[test]
    fn a_box_at_the_principal_point_is_placed_and_sized_by_hand_computation() {
        // Box 50 px wide centred on the principal point, disparity 30 px: Z = 500·0.12/30 = 2 m,
        // D = 50·2/500 = 0.2 m, centre 0.2·√3/4 behind the face along the optical axis.
        let disp = DisparityMap::from_vec(640, 480, vec![30.0; 640 * 480]).unwrap();
        let b = blob([295, 215, 50, 50]);
        let h = localise(0, &b, Some((&disp, &rig())), &HazardParams::default(), None);
        assert_eq!(h.depth_source, DepthSource::Centre);
        let [x, y, z] = h.position_cam_m.unwrap();
        assert!(x.abs() < 1e-12 && y.abs() < 1e-12);
        assert!((z - (2.0 + 0.2 * 3f64.sqrt() / 4.0)).abs() < 1e-12, "{z}");
        assert!((h.diameter_m.unwrap() - 0.2).abs() < 1e-12);
        assert!((h.height_m.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(h.status, HazardStatus::Kept);
        assert_eq!(h.position_world_m, None);
    }

    #[test]
    fn an_invalid_centre_falls_back_to_the_box_median_then_to_no_position() {
        let mut disp = DisparityMap::new(640, 480);
        let b = blob([100, 100, 40, 40]);
        let h = localise(3, &b, Some((&disp, &rig())), &HazardParams::default(), None);
        assert_eq!(
            (h.depth_source, h.position_cam_m, h.status, h.blob),
            (DepthSource::Invalid, None, HazardStatus::Kept, 3)
        );
        // Three valid pixels in the middle half (110..130), one outside it that must be ignored.
        for (x, y, d) in [(112, 112, 10.0), (125, 128, 12.0), (115, 120, 30.0), (101, 101, 99.0)] {
            disp.data_mut()[y * 640 + x] = d;
        }
        let (d, src) = sample_disparity(b.bbox, b.centre_px, &disp);
        assert_eq!((d, src), (Some(12.0), DepthSource::BoxMedian));
        let h = localise(0, &b, None, &HazardParams::default(), None);
        assert_eq!(h.depth_source, DepthSource::None);
    }

    #[test]
    fn filters_decide_by_diameter_and_range() {
        let p = HazardParams::default();
        let r = rig();
        let at = |disp_px: f32, w: u32| {
            let disp = DisparityMap::from_vec(640, 480, vec![disp_px; 640 * 480]).unwrap();
            localise(0, &blob([320 - w / 2, 200, w, w]), Some((&disp, &r)), &p, None).status
        };
        // Z = 60/d. 10 px wide at 2 m is 4 cm: too small. 100 px at 2 m = 0.4 m: kept.
        assert_eq!(at(30.0, 10), HazardStatus::TooSmall);
        assert_eq!(at(30.0, 100), HazardStatus::Kept);
        // d = 10 → Z = 6 m: too far even when large.
        assert_eq!(at(10.0, 100), HazardStatus::TooFar);
        // 600 px at 3 m = 3.6 m wide: terrain.
        assert_eq!(at(20.0, 600), HazardStatus::TooLarge);
    }

    #[test]
    fn a_rock_the_frames_edge_cuts_is_sized_by_its_height_not_its_cut_width() {
        let p = HazardParams::default();
        let r = rig();
        // Z = 60/30 = 2 m: 40 px is 0.16 m (kept), 20 px 0.08 m (too small by width).
        let disp = DisparityMap::from_vec(640, 480, vec![30.0; 640 * 480]).unwrap();
        let place = |b: [u32; 4]| {
            let mut h = localise(0, &blob(b), Some((&disp, &r)), &p, None);
            let cut = h.widen_if_cut(640, &p);
            (h, cut)
        };
        // Half of a 40 px rock out of view on the left, and on the right: widened and kept.
        for b in [[0, 200, 20, 40], [620, 200, 20, 40]] {
            let (h, cut) = place(b);
            assert!(cut, "{b:?}");
            assert!((h.diameter_m.unwrap() - 0.16).abs() < 1e-9, "{:?}", h.diameter_m);
            assert!((h.height_m.unwrap() - 0.16 * p.height_ratio).abs() < 1e-9);
            assert_eq!(h.status, HazardStatus::Kept);
        }
        // The same box inside the frame, or at the edge but wider than tall: as measured.
        for b in [[300, 200, 20, 40], [0, 200, 40, 20]] {
            let (h, cut) = place(b);
            assert!(!cut, "{b:?}");
            assert!((h.diameter_m.unwrap() - f64::from(b[2]) * 2.0 / r.fx).abs() < 1e-9);
        }
        assert_eq!(place([300, 200, 20, 40]).0.status, HazardStatus::TooSmall);
    }

    #[test]
    fn world_positions_follow_the_pose() {
        let disp = DisparityMap::from_vec(640, 480, vec![30.0; 640 * 480]).unwrap();
        let rig = rig().with_mount(crate::stereo::Mount { height_m: 1.0, tilt_deg: 0.0, forward_m: 0.0, left_m: 0.0 });
        let world_from_rover = Isometry3::translation(10.0, 5.0, 0.0);
        let wfc = world_from_rover * rig.rover_from_camera.unwrap();
        let h = localise(0, &blob([295, 215, 50, 50]), Some((&disp, &rig)), &HazardParams::default(), Some(&wfc));
        let [x, y, z] = h.position_world_m.unwrap();
        // Level camera 1 m up looking along +x: the rock is ahead by its depth, at camera height.
        let depth = h.position_cam_m.unwrap()[2];
        assert!((x - (10.0 + depth)).abs() < 1e-9 && (y - 5.0).abs() < 1e-9 && (z - 1.0).abs() < 1e-9, "{x} {y} {z}");
    }
}
