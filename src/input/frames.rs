//! A run's frames, whatever their layout: an image, a folder of images (each perhaps with a PDS
//! label that gives its camera and pose), a stereo sequence, or a ROS 2 bag. One loader for `cairn run`, the
//! workbench and the Rerun recording, so they read a folder the same way.

use std::path::{Path, PathBuf};

use nalgebra::Isometry3;

use super::bag::{Bag, BagOptions, is_bag_path};
use super::pds::{LabelGeometry, label_among};
use super::sequence::{StereoSequence, is_stereo_sequence};
use crate::error::{Error, Result};
use crate::hazard::MonoCamera;
use crate::image::{Damage, LoadLimits, LoadedImage, load_rgb};
use crate::pipeline::StereoInput;
use crate::stereo::{DisparityMap, Rig};
use crate::{FrameResult, Pipeline};

/// Where the frames come from.
#[derive(Clone, Debug)]
pub enum FrameSource {
    /// Single images in file-name order, and the PDS labels in their folder (listed once).
    Mono(Vec<PathBuf>, Vec<PathBuf>),
    /// A stereo sequence (or one pair).
    Stereo(Box<StereoSequence>),
    /// A ROS 2 bag: one camera, or a stereo pair with its rig.
    Bag(std::sync::Arc<Bag>),
}

/// The camera a frame was taken with, for viewers (pinhole terms in pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraInfo {
    /// Focal length along u (px).
    pub fx: f64,
    /// Focal length along v (px).
    pub fy: f64,
    /// Principal point u (px).
    pub cx: f64,
    /// Principal point v (px).
    pub cy: f64,
    /// Stereo baseline (m); 0 for a single camera.
    pub baseline_m: f64,
    /// The rover's pose in the world, when known.
    pub world_from_rover: Option<Isometry3<f64>>,
    /// When the image was taken (s since the Unix epoch), when its label says.
    pub time_secs: Option<f64>,
}

impl CameraInfo {
    /// The left camera of a stereo rig.
    #[must_use]
    pub fn of_rig(rig: &Rig, world_from_rover: Option<Isometry3<f64>>, time_secs: Option<f64>) -> Self {
        Self { fx: rig.fx, fy: rig.fy, cx: rig.cx, cy: rig.cy, baseline_m: rig.baseline_m, world_from_rover, time_secs }
    }
}

/// What a frame carries besides its (left) image.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // one per frame in hand, never stored in bulk
pub enum FrameKind {
    /// An image alone: detection only.
    Image,
    /// An image with a camera model and mount from its PDS label: ground-plane placement.
    Mono(MonoCamera),
    /// A stereo pair, perhaps with a precomputed disparity map.
    Stereo {
        /// The right image.
        right: LoadedImage,
        /// Where it was read from.
        right_path: PathBuf,
        /// The sequence's map for this frame.
        disparity: Option<DisparityMap>,
        /// Where that map was read from.
        disparity_path: Option<PathBuf>,
        /// The sequence's rig.
        rig: Rig,
    },
}

/// One frame, loaded.
#[derive(Debug)]
pub struct Frame {
    /// Its position in the source.
    pub index: usize,
    /// The (left) image's file name.
    pub name: String,
    /// The (left) image's path.
    pub path: PathBuf,
    /// The (left) image.
    pub image: LoadedImage,
    /// Depth and pose sources.
    pub kind: FrameKind,
    /// The camera, when the frame has one.
    pub camera: Option<CameraInfo>,
    /// The rover's pose, when known.
    pub world_from_rover: Option<Isometry3<f64>>,
    /// True when the source has poses but none for this frame.
    pub pose_missing: bool,
    /// The frame's stamp (ns since the epoch of its clock), when the source gives one (a bag's
    /// header stamp).
    pub stamp_ns: Option<i64>,
}

impl FrameSource {
    /// Opens an image file, a folder of images, a stereo sequence folder, or a bag (its topics
    /// found as [`BagOptions::default`] says; [`FrameSource::open_with`] chooses them).
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_with(path, &BagOptions::default(), false)
    }

    /// [`FrameSource::open`], a bag read as `bag` says; `accept_damaged` reads a bag cut short up
    /// to the cut (its notes say so).
    pub fn open_with(path: &Path, bag: &BagOptions, accept_damaged: bool) -> Result<Self> {
        Ok(if is_bag_path(path) {
            FrameSource::Bag(std::sync::Arc::new(Bag::open_with(path, bag, accept_damaged)?))
        } else if is_stereo_sequence(path) {
            FrameSource::Stereo(Box::new(StereoSequence::open(path)?))
        } else {
            let (images, labels) = super::list_folder(path)?;
            FrameSource::Mono(images, labels)
        })
    }

    /// Where the source's poses come from (`poses.csv` of a sequence, the bag itself).
    #[must_use]
    pub fn poses_path(&self) -> Option<PathBuf> {
        match self {
            FrameSource::Stereo(s) => Some(s.root.join("poses.csv")),
            FrameSource::Bag(b) => Some(b.path.clone()),
            FrameSource::Mono(..) => None,
        }
    }

    /// The bag, if this is one.
    #[must_use]
    pub fn bag(&self) -> Option<&Bag> {
        match self {
            FrameSource::Bag(b) => Some(b),
            _ => None,
        }
    }

    /// The names of the camera, rover and world frames, for outputs that carry transforms: the
    /// bag's own (the left image's `frame_id`, `--base-frame`, the world frame found), else
    /// `camera`, `rover`, `world`.
    #[must_use]
    pub fn frame_ids(&self) -> [String; 3] {
        match self {
            FrameSource::Bag(b) => [
                if b.camera_frame.is_empty() { "camera".into() } else { b.camera_frame.clone() },
                b.base_frame.clone(),
                b.world_frame.clone(),
            ],
            _ => ["camera".into(), "rover".into(), "world".into()],
        }
    }

    /// One rectified pair with its rig file.
    pub fn pair(left: &Path, right: &Path, rig: &Path) -> Result<Self> {
        Ok(FrameSource::Stereo(Box::new(StereoSequence::pair(left, right, rig)?)))
    }

    /// How many frames.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            FrameSource::Mono(f, _) => f.len(),
            FrameSource::Stereo(s) => s.frames.len(),
            FrameSource::Bag(b) => b.frames.len(),
        }
    }

    /// True when there are no frames.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// True for a stereo sequence.
    #[must_use]
    pub fn is_stereo(&self) -> bool {
        match self {
            FrameSource::Stereo(_) => true,
            FrameSource::Bag(b) => b.is_stereo(),
            FrameSource::Mono(..) => false,
        }
    }

    /// The stereo sequence, if this is one.
    #[must_use]
    pub fn stereo(&self) -> Option<&StereoSequence> {
        match self {
            FrameSource::Stereo(s) => Some(s),
            FrameSource::Mono(..) | FrameSource::Bag(_) => None,
        }
    }

    /// The rig, for a stereo source.
    #[must_use]
    pub fn rig(&self) -> Option<&Rig> {
        match self {
            FrameSource::Bag(b) => b.rig.as_ref(),
            _ => self.stereo().map(|s| &s.rig),
        }
    }

    /// Ignores the sequence's `disparity/` maps, so the pairs are matched (a synthetic
    /// sequence's maps are its truth).
    pub fn match_pairs(&mut self) {
        if let FrameSource::Stereo(s) = self {
            for f in &mut s.frames {
                f.disparity = None;
            }
        }
    }

    /// Reads a stereo sequence's left images alone: each frame is one camera's, placed on the
    /// ground under the rover through the rig's mount (without a mount, detection alone). Only
    /// stereo sequence folders and pairs have a left camera to single out; `false` otherwise.
    pub fn left_only(&mut self) -> bool {
        if let FrameSource::Stereo(s) = self {
            s.left_only = true;
            for f in &mut s.frames {
                f.disparity = None;
            }
            true
        } else {
            false
        }
    }

    /// The folder the source was opened from (the image's folder for a single image).
    #[must_use]
    pub fn root(&self) -> PathBuf {
        match self {
            FrameSource::Stereo(s) => s.root.clone(),
            FrameSource::Bag(b) => b.path.clone(),
            FrameSource::Mono(files, _) => match files.as_slice() {
                [one] => one.parent().map(Path::to_path_buf).unwrap_or_default(),
                many => many.first().and_then(|f| f.parent()).map(Path::to_path_buf).unwrap_or_default(),
            },
        }
    }

    /// The (left) image path of frame `i`.
    #[must_use]
    pub fn path(&self, i: usize) -> Option<&Path> {
        match self {
            FrameSource::Mono(f, _) => f.get(i).map(PathBuf::as_path),
            FrameSource::Stereo(s) => s.frames.get(i).map(|f| f.left.as_path()),
            FrameSource::Bag(b) => (i < b.frames.len()).then_some(b.path.as_path()),
        }
    }

    /// The (left) image file name of frame `i` (for a bag, `topic@seconds.nanoseconds`).
    #[must_use]
    pub fn name(&self, i: usize) -> String {
        if let FrameSource::Bag(b) = self {
            return b.frames.get(i).map(|f| f.name.clone()).unwrap_or_default();
        }
        self.path(i).and_then(Path::file_name).map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
    }

    /// Loads frame `i`: images, labels, the precomputed disparity. The error names the file.
    pub fn load(&self, i: usize, limits: LoadLimits) -> Result<Frame> {
        let Some(path) = self.path(i).map(Path::to_path_buf) else {
            return Err(Error::bad_input(self.root(), format!("there is no frame {i}: the source has {}", self.len())));
        };
        let name = self.name(i);
        if let FrameSource::Bag(bag) = self {
            return load_bag_frame(bag, i, name, limits);
        }
        let image = load_rgb(&path, limits)?;
        let (w, h) = (image.rgb.width(), image.rgb.height());
        match self {
            FrameSource::Mono(_, labels) => {
                let Some(label) = label_among(&path, labels) else {
                    return Ok(Frame {
                        index: i,
                        name,
                        path,
                        image,
                        kind: FrameKind::Image,
                        camera: None,
                        world_from_rover: None,
                        pose_missing: false,
                        stamp_ns: None,
                    });
                };
                let g = LabelGeometry::load(&label)?;
                if (g.width as usize, g.height as usize) != (w, h) {
                    return Err(Error::Frame {
                        path: label.clone(),
                        message: format!(
                            "the label's camera model is for {}x{} images but {name} is {w}x{h}",
                            g.width, g.height
                        ),
                    });
                }
                let cam = MonoCamera { model: g.camera, world_from_rover: g.world_from_rover, ground_z_m: 0.0 };
                let (fx, fy, cx, cy) = cam.model.pinhole();
                let camera = CameraInfo {
                    fx,
                    fy,
                    cx,
                    cy,
                    baseline_m: 0.0,
                    world_from_rover: cam.world_from_rover,
                    time_secs: g.start_time_secs(),
                };
                Ok(Frame {
                    index: i,
                    name,
                    path,
                    image,
                    world_from_rover: cam.world_from_rover,
                    kind: FrameKind::Mono(cam),
                    camera: Some(camera),
                    pose_missing: false,
                    stamp_ns: None,
                })
            }
            FrameSource::Bag(_) => unreachable!("bag frames are loaded above"),
            FrameSource::Stereo(seq) if seq.left_only => {
                let f = &seq.frames[i];
                let cam = MonoCamera::of_rig(&seq.rig, f.world_from_rover);
                let camera = cam
                    .as_ref()
                    .map(|_| CameraInfo { baseline_m: 0.0, ..CameraInfo::of_rig(&seq.rig, f.world_from_rover, None) });
                Ok(Frame {
                    index: i,
                    name,
                    path,
                    image,
                    kind: cam.map_or(FrameKind::Image, FrameKind::Mono),
                    camera,
                    world_from_rover: f.world_from_rover,
                    pose_missing: seq.has_poses && f.world_from_rover.is_none(),
                    stamp_ns: None,
                })
            }
            FrameSource::Stereo(seq) => {
                let f = &seq.frames[i];
                let right = load_rgb(&f.right, limits).map_err(|e| match e {
                    Error::Io { cause, .. } if cause.kind() == std::io::ErrorKind::NotFound => {
                        Error::Frame { path: path.clone(), message: format!("no right image {}", f.right.display()) }
                    }
                    other => other,
                })?;
                let disparity = f.disparity.as_deref().map(|d| DisparityMap::load(d, limits)).transpose()?;
                let rig = &seq.rig;
                let camera = CameraInfo::of_rig(rig, f.world_from_rover, None);
                Ok(Frame {
                    index: i,
                    name,
                    path,
                    image,
                    kind: FrameKind::Stereo {
                        right,
                        right_path: f.right.clone(),
                        disparity,
                        disparity_path: f.disparity.clone(),
                        rig: rig.clone(),
                    },
                    camera: Some(camera),
                    world_from_rover: f.world_from_rover,
                    pose_missing: seq.has_poses && f.world_from_rover.is_none(),
                    stamp_ns: None,
                })
            }
        }
    }
}

/// Frame `i` of a bag: its images decoded from their messages, the bag's rig, the pose at its
/// stamp.
fn load_bag_frame(bag: &Bag, i: usize, name: String, limits: LoadLimits) -> Result<Frame> {
    let (image, right) = bag.images(i, limits)?;
    let f = &bag.frames[i];
    let time_secs = Some(f.stamp_ns as f64 * 1e-9);
    let (kind, camera) = match (right, &bag.rig) {
        (Some(right), Some(rig)) => {
            let camera = CameraInfo::of_rig(rig, f.world_from_rover, time_secs);
            let kind = FrameKind::Stereo {
                right,
                right_path: bag.path.clone(),
                disparity: None,
                disparity_path: None,
                rig: rig.clone(),
            };
            (kind, Some(camera))
        }
        _ => (FrameKind::Image, None),
    };
    Ok(Frame {
        index: i,
        name,
        path: bag.path.clone(),
        image,
        kind,
        camera,
        world_from_rover: f.world_from_rover,
        pose_missing: bag.has_poses && f.world_from_rover.is_none(),
        stamp_ns: Some(f.stamp_ns),
    })
}

impl Frame {
    /// With damaged images accepted: the damaged file and where its damage starts (of the pair,
    /// the one whose damage starts higher). Its rows from there on are masked out when it runs.
    #[must_use]
    pub fn damage(&self) -> Option<(PathBuf, Damage)> {
        let left = self.image.damaged.clone().map(|d| (self.path.clone(), d));
        let right = match &self.kind {
            FrameKind::Stereo { right, right_path, .. } => right.damaged.clone().map(|d| (right_path.clone(), d)),
            _ => None,
        };
        match (left, right) {
            (Some(l), Some(r)) => Some(if r.1.rows_from < l.1.rows_from { r } else { l }),
            (l, r) => l.or(r),
        }
    }

    /// Runs every stage of `pipeline` on the frame: detection, then depth as far as the frame
    /// allows (stereo with its rig, ground plane from a label). The error names the file at fault.
    pub fn run(&self, pipeline: &mut Pipeline, out: &mut FrameResult) -> Result<()> {
        let frame_err = |message: String| Error::Frame { path: self.path.clone(), message };
        let img = &self.image;
        pipeline.set_lost_rows(self.damage().map(|(_, d)| d.rows_from));
        match &self.kind {
            FrameKind::Image => pipeline.run(&img.rgb, img.is_grey, out).map_err(frame_err),
            FrameKind::Mono(cam) => pipeline.run_mono(&img.rgb, img.is_grey, cam, out).map_err(frame_err),
            FrameKind::Stereo { right, disparity, disparity_path, rig, .. } => {
                let input = StereoInput {
                    right: &right.rgb,
                    rig,
                    world_from_rover: self.world_from_rover,
                    precomputed: disparity.as_ref(),
                };
                pipeline.run_stereo(&img.rgb, img.is_grey, &input, out).map_err(|m| match disparity_path {
                    Some(d) if m.starts_with("the disparity map") => Error::Frame { path: d.clone(), message: m },
                    _ => frame_err(m),
                })
            }
        }
    }
}
