//! Synthetic Mars-yard stereo sequences with exact ground truth (`cairn synth`).
//!
//! A sequence folder in the stereo-sequence format (`rig.ron`, `left/`, `right/`, `disparity/`
//! with the exact left disparity as 16-bit PNG in 1/256 px, `poses.csv`) plus `truth/`: a rock
//! instance-id image per frame for the left camera (`<stem>_ids.png`, 16-bit, 0 = no rock) and
//! `truth.json` (per rock: id, world centroid, diameter, height; per frame: each visible rock's
//! left-image box, visible pixel count, camera-frame centroid and range).

pub mod render;
pub mod rng;
pub mod scene;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

pub use scene::{SCENE_NAMES, Scene, SceneParams};

use crate::error::{Error, Result};
use crate::preset::{Overwrite, write_atomic};
use crate::stereo::{DisparityMap, Mount, Rig};

/// Image files the generator writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// Lossless PNG.
    Png,
    /// JPEG at quality 92 (a tenth of the size; for bundled demos).
    Jpeg,
}

/// Everything `cairn synth` takes.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthParams {
    /// Frames to render.
    pub frames: usize,
    /// The seed: the same seed gives the same bytes.
    pub seed: u64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Horizontal field of view (degrees).
    pub hfov_deg: f64,
    /// Stereo baseline (m).
    pub baseline_m: f64,
    /// Camera mount on the rover.
    pub mount: Mount,
    /// Forward motion per frame (m).
    pub step_m: f64,
    /// Amplitude of a slow heading sway (degrees; 0 for a straight drive).
    pub yaw_deg: f64,
    /// The terrain.
    pub scene: SceneParams,
    /// File format of the images.
    pub format: ImageFormat,
}

impl Default for SynthParams {
    fn default() -> Self {
        // The FASTER rover's hazard camera as the paper describes it: a Bumblebee2-like pair,
        // 0.12 m baseline, ~66° across, tilted 22° down with the ground ~5 m ahead at mid-image,
        // which needs a mount 2 m high (tan 22° × 5 m).
        Self {
            frames: 20,
            seed: 1,
            width: 640,
            height: 480,
            hfov_deg: 66.0,
            baseline_m: 0.12,
            mount: Mount { height_m: 2.0, tilt_deg: 22.0, forward_m: 0.0, left_m: 0.0 },
            step_m: 0.05,
            yaw_deg: 0.0,
            scene: SceneParams::default(),
            format: ImageFormat::Png,
        }
    }
}

impl SynthParams {
    /// The rectified left camera.
    #[must_use]
    pub fn rig(&self) -> Rig {
        let fx = f64::from(self.width) / 2.0 / (self.hfov_deg.to_radians() / 2.0).tan();
        Rig::pinhole(
            self.width,
            self.height,
            fx,
            (f64::from(self.width) - 1.0) / 2.0,
            (f64::from(self.height) - 1.0) / 2.0,
            self.baseline_m,
        )
        .with_mount(self.mount)
    }

    /// Checks the values.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if self.frames == 0 || self.frames > 100_000 {
            return Err(format!("frames must be 1 to 100000, got {}", self.frames));
        }
        if !(16..=8192).contains(&self.width) || !(16..=8192).contains(&self.height) {
            return Err(format!("image size {}x{} must be 16 to 8192 px a side", self.width, self.height));
        }
        if !(self.hfov_deg > 1.0 && self.hfov_deg < 170.0) {
            return Err(format!("hfov_deg must be in (1, 170), got {}", self.hfov_deg));
        }
        if !(self.baseline_m.is_finite() && self.baseline_m > 0.0) {
            return Err(format!("baseline must be a positive number, got {}", self.baseline_m));
        }
        if !(self.mount.height_m.is_finite() && self.mount.height_m > 0.2) {
            return Err(format!("mount height must be above 0.2 m, got {}", self.mount.height_m));
        }
        if !(self.mount.tilt_deg > -10.0 && self.mount.tilt_deg < 80.0) {
            return Err(format!("tilt must be in (-10, 80) degrees, got {}", self.mount.tilt_deg));
        }
        if !(self.step_m.is_finite() && self.step_m >= 0.0 && self.step_m <= 2.0) {
            return Err(format!("step must be 0 to 2 m per frame, got {}", self.step_m));
        }
        if !(self.yaw_deg.is_finite() && self.yaw_deg.abs() <= 45.0) {
            return Err(format!("yaw sway must be within ±45 degrees, got {}", self.yaw_deg));
        }
        self.scene.validate()
    }

    /// The rover's pose at frame `i`: forward along world x, with an optional slow sway.
    #[must_use]
    pub fn world_from_rover(&self, scene: &Scene, i: usize) -> Isometry3<f64> {
        let x = self.step_m * i as f64;
        let yaw = self.yaw_deg.to_radians() * (i as f64 * 0.15).sin();
        let z = scene.height(x, 0.0);
        Isometry3::from_parts(Translation3::new(x, 0.0, z), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw))
    }
}

/// One rock seen in one frame.
#[derive(Clone, Debug, Serialize)]
pub struct VisibleRock {
    /// The rock's id.
    pub id: u32,
    /// Its box in the left image (x, y, w, h).
    pub bbox: [u32; 4],
    /// Pixels of it in the left image (rocks showing fewer than [`MIN_LISTED_PX`] are not listed).
    pub visible_px: u32,
    /// Its centroid (on its axis at half its height) in the left camera frame (m).
    pub centroid_cam_m: [f64; 3],
    /// Distance from the left camera (m).
    pub range_m: f64,
}

/// One frame's truth.
#[derive(Clone, Debug, Serialize)]
pub struct FrameTruth {
    /// Frame index.
    pub frame: usize,
    /// Left image file name.
    pub image: String,
    /// The rocks in view.
    pub rocks: Vec<VisibleRock>,
}

/// A rock's truth.
#[derive(Clone, Debug, Serialize)]
pub struct RockTruth {
    /// Id (the instance image's value).
    pub id: u32,
    /// Centroid in the world (m).
    pub centroid_world_m: [f64; 3],
    /// Visible width (m).
    pub diameter_m: f64,
    /// Visible height (m).
    pub height_m: f64,
}

/// `truth.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Truth {
    /// The seed.
    pub seed: u64,
    /// The scene's parameters.
    pub scene: SceneParams,
    /// Every rock placed.
    pub rocks: Vec<RockTruth>,
    /// Per frame.
    pub frames: Vec<FrameTruth>,
}

/// What was written.
#[derive(Clone, Debug)]
pub struct SynthSummary {
    /// Frames written.
    pub frames: usize,
    /// Rocks in the scene.
    pub rocks: usize,
    /// Mean rocks in view per frame.
    pub visible_per_frame: f64,
}

/// Renders the sequence into `out` (which must not hold a sequence already unless `overwrite`);
/// `progress` is called after each frame.
pub fn write_sequence(
    p: &SynthParams,
    out: &Path,
    overwrite: Overwrite,
    mut progress: impl FnMut(usize),
) -> Result<SynthSummary> {
    p.validate().map_err(|m| Error::bad_input(out, m))?;
    if overwrite == Overwrite::No && out.join("rig.ron").exists() {
        return Err(Error::bad_input(out, "already holds a sequence (rig.ron); choose another folder or pass --force"));
    }
    let dirs: Vec<PathBuf> = ["left", "right", "disparity", "truth"].iter().map(|d| out.join(d)).collect();
    for d in &dirs {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, "cannot create folder", e))?;
    }
    let rig = p.rig();
    let travel = p.step_m * p.frames as f64;
    let scene = Scene::generate(&p.scene, p.seed, (1.0, travel + 30.0), (-16.0, 16.0));
    write_atomic(&out.join("rig.ron"), (rig.to_ron() + "\n").as_bytes(), Overwrite::Yes)?;

    let rover_from_camera = rig.rover_from_camera.unwrap_or_else(Isometry3::identity);
    let right_offset = Isometry3::translation(p.baseline_m, 0.0, 0.0);
    let mut poses = String::from("frame,x,y,z,qw,qx,qy,qz\n");
    let mut frames = Vec::with_capacity(p.frames);
    let ext = match p.format {
        ImageFormat::Png => "png",
        ImageFormat::Jpeg => "jpg",
    };
    for i in 0..p.frames {
        let stem = format!("{i:04}");
        let wfr = p.world_from_rover(&scene, i);
        let wfc = wfr * rover_from_camera;
        let key = mix64(p.seed, i as u64);
        let left = render::render(&scene, &rig, &wfc, key);
        let right = render::render(&scene, &rig, &(wfc * right_offset), key ^ 0xA5A5_5A5A);
        let name = format!("{stem}.{ext}");
        save_rgb(&out.join("left").join(&name), &left, p.format)?;
        save_rgb(&out.join("right").join(&name), &right, p.format)?;
        // Exact disparity of each left pixel's surface point: d = fx·B / Z.
        let disp: Vec<f32> = left
            .depth
            .iter()
            .map(|&z| if z > 0.0 { (rig.fx * rig.baseline_m / f64::from(z)) as f32 } else { 0.0 })
            .collect();
        if let Some(map) = DisparityMap::from_vec(left.width, left.height, disp) {
            map.save_png16(&out.join("disparity").join(format!("{stem}.png")))?;
        }
        save_ids(&out.join("truth").join(format!("{stem}_ids.png")), &left)?;
        let t = wfr.translation.vector;
        let q = wfr.rotation.quaternion();
        let _ = writeln!(poses, "{i},{:.6},{:.6},{:.6},{:.9},{:.9},{:.9},{:.9}", t.x, t.y, t.z, q.w, q.i, q.j, q.k);
        frames.push(FrameTruth { frame: i, image: name, rocks: visible_rocks(&scene, &left, &wfc) });
        progress(i);
    }
    write_atomic(&out.join("poses.csv"), poses.as_bytes(), Overwrite::Yes)?;
    let visible = frames.iter().map(|f| f.rocks.len()).sum::<usize>() as f64 / p.frames as f64;
    let truth = Truth {
        seed: p.seed,
        scene: p.scene.clone(),
        rocks: scene
            .rocks
            .iter()
            .map(|r| RockTruth {
                id: r.id,
                centroid_world_m: r.centroid_world_m.map(round6),
                diameter_m: round6(r.diameter_m),
                height_m: round6(r.height_m),
            })
            .collect(),
        frames,
    };
    let json = serde_json::to_string(&truth).map_err(|e| Error::bad_input(out, e.to_string()))?;
    write_atomic(&out.join("truth").join("truth.json"), json.as_bytes(), Overwrite::Yes)?;
    Ok(SynthSummary { frames: p.frames, rocks: scene.rocks.len(), visible_per_frame: visible })
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

fn mix64(a: u64, b: u64) -> u64 {
    rng::mix(a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ rng::mix(b))
}

/// Rocks showing fewer pixels than this are left out of a frame's list (they stay in the
/// instance image): far specks that no detector could box.
pub const MIN_LISTED_PX: u32 = 20;

fn visible_rocks(scene: &Scene, view: &render::View, world_from_camera: &Isometry3<f64>) -> Vec<VisibleRock> {
    let mut boxes: std::collections::BTreeMap<u16, [u32; 5]> = std::collections::BTreeMap::new();
    for (i, &id) in view.instance.iter().enumerate() {
        if id == 0 {
            continue;
        }
        let (x, y) = ((i % view.width) as u32, (i / view.width) as u32);
        let e = boxes.entry(id).or_insert([x, y, x, y, 0]);
        e[0] = e[0].min(x);
        e[1] = e[1].min(y);
        e[2] = e[2].max(x);
        e[3] = e[3].max(y);
        e[4] += 1;
    }
    let camera_from_world = world_from_camera.inverse();
    boxes
        .into_iter()
        .filter(|(_, b)| b[4] >= MIN_LISTED_PX)
        .filter_map(|(id, [x0, y0, x1, y1, n])| {
            let rock = scene.rocks.get(usize::from(id) - 1)?;
            let c = camera_from_world * Point3::from(rock.centroid_world_m);
            Some(VisibleRock {
                id: u32::from(id),
                bbox: [x0, y0, x1 - x0 + 1, y1 - y0 + 1],
                visible_px: n,
                centroid_cam_m: [c.x, c.y, c.z].map(round4),
                range_m: round4(c.coords.norm()),
            })
        })
        .collect()
}

fn save_rgb(path: &Path, view: &render::View, format: ImageFormat) -> Result<()> {
    let img = ::image::RgbImage::from_raw(view.width as u32, view.height as u32, view.rgb.clone())
        .ok_or_else(|| Error::bad_input(path, "image size does not match its data"))?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    let res = match format {
        ImageFormat::Png => img.write_to(&mut bytes, ::image::ImageFormat::Png),
        ImageFormat::Jpeg => ::image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 92).encode_image(&img),
    };
    res.map_err(|e| Error::bad_input(path, e.to_string()))?;
    write_atomic(path, bytes.get_ref(), Overwrite::Yes)
}

fn save_ids(path: &Path, view: &render::View) -> Result<()> {
    let img = ::image::ImageBuffer::<::image::Luma<u16>, Vec<u16>>::from_raw(
        view.width as u32,
        view.height as u32,
        view.instance.clone(),
    )
    .ok_or_else(|| Error::bad_input(path, "image size does not match its data"))?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, ::image::ImageFormat::Png).map_err(|e| Error::bad_input(path, e.to_string()))?;
    write_atomic(path, bytes.get_ref(), Overwrite::Yes)
}
