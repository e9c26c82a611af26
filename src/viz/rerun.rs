//! The Rerun recording of a run: per frame on the `frame` timeline (and the `time` timeline when
//! the frames have timestamps), the left image under a
//! pinhole camera posed in the world, the saliency, binary and depth maps, every blob's box with
//! its track and range, every kept hazard as a sphere coloured by track with the track's trail,
//! and the rover's path. Written to a file, to a spawned viewer, or streamed to a running one.

use std::collections::HashMap;
use std::path::PathBuf;

use nalgebra::Isometry3;
use rerun::blueprint::{Blueprint, BlueprintActivation, Horizontal, Spatial2DView, Spatial3DView, Vertical};

use crate::error::{Error, Result};
use crate::hazard::HazardStatus;
use crate::input::frames::Frame;
use crate::pipeline::FrameResult;
use crate::segment::BlobStatus;
use crate::stereo::is_valid;
use crate::track::Tracker;

/// Where the recording goes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Target {
    /// An `.rrd` file.
    Save(PathBuf),
    /// A new viewer process (`rerun` on the PATH).
    Spawn,
    /// A running viewer, at this URL or the default `rerun+http://127.0.0.1:9876/proxy`.
    Connect(Option<String>),
}

/// A live recording.
pub struct Recording {
    rec: rerun::RecordingStream,
    path: Vec<[f32; 3]>,
    frames: usize,
}

/// Entity paths, so that tests and blueprints agree.
pub mod paths {
    /// The rover's pose.
    pub const ROVER: &str = "world/rover";
    /// The rover's path.
    pub const PATH: &str = "world/rover_path";
    /// The camera: Transform3D + Pinhole.
    pub const CAMERA: &str = "world/camera";
    /// The left image (under the pinhole).
    pub const IMAGE: &str = "world/camera/image";
    /// Every blob's box (under the pinhole).
    pub const BOXES: &str = "world/camera/image/blobs";
    /// Depth from disparity (under the pinhole).
    pub const DEPTH: &str = "world/camera/image/depth";
    /// Kept hazards as spheres.
    pub const HAZARDS: &str = "world/hazards";
    /// Track trails.
    pub const TRAILS: &str = "world/trails";
    /// The saliency map.
    pub const SALIENCY: &str = "maps/saliency";
    /// The binary map.
    pub const BINARY: &str = "maps/binary";
    /// Height above the ground (m, 32-bit float; 0 where unknown), with the ground stage.
    pub const HEIGHT: &str = "maps/height";
}

fn rr_err(e: impl std::fmt::Display) -> Error {
    Error::bad_input("rerun", e.to_string())
}

/// A colour for a track id (or grey for none), spread around the hue circle.
fn track_colour(id: Option<u64>) -> [u8; 3] {
    let Some(id) = id else { return [160, 160, 160] };
    let h = (id as f64 * 0.618_033_988_75).fract() * 6.0;
    let (i, f) = (h.floor() as u32, h.fract());
    let (v, s) = (235.0, 0.75);
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let (r, g, b) = match i {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    [r as u8, g as u8, b as u8]
}

/// A rigid transform as Rerun's Transform3D.
fn transform(iso: &Isometry3<f64>) -> rerun::Transform3D {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    rerun::Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
    )
}

fn f3(p: [f64; 3]) -> [f32; 3] {
    p.map(|v| v as f32)
}

impl Recording {
    /// Starts a recording to `target` with the cairn layout.
    pub fn start(target: &Target) -> Result<Self> {
        let b = rerun::RecordingStreamBuilder::new("cairn");
        let rec = match target {
            Target::Save(p) => {
                b.save(p).map_err(|e| Error::bad_input(p, format!("cannot write the recording: {e}")))?
            }
            Target::Spawn => b.spawn().map_err(|e| {
                rr_err(format!("cannot start the viewer (is `rerun` on the PATH? pip install rerun-sdk==0.36.3): {e}"))
            })?,
            Target::Connect(url) => {
                let url = url.clone().unwrap_or_else(|| "rerun+http://127.0.0.1:9876/proxy".into());
                b.connect_grpc_opts(url.clone())
                    .map_err(|e| rr_err(format!("cannot connect to the viewer at {url}: {e}")))?
            }
        };
        let blueprint = Blueprint::new(Horizontal::new([
            Spatial3DView::new("3D").with_origin("world").into(),
            Vertical::new([
                Spatial2DView::new("camera").with_origin(paths::IMAGE).into(),
                Horizontal::new([
                    Spatial2DView::new("saliency").with_origin(paths::SALIENCY).into(),
                    Spatial2DView::new("binary").with_origin(paths::BINARY).into(),
                    Spatial2DView::new("height").with_origin(paths::HEIGHT).into(),
                ])
                .into(),
            ])
            .into(),
        ]));
        blueprint.send(&rec, BlueprintActivation::default()).map_err(rr_err)?;
        // World: x forward/north, y left/west, z up.
        rec.log_static("world", &rerun::ViewCoordinates::FLU()).map_err(rr_err)?;
        Ok(Self { rec, path: Vec::new(), frames: 0 })
    }

    /// Logs a frame loaded from a [`FrameSource`](crate::input::frames::FrameSource), with its
    /// camera (posed at `result.world_from_camera`, or at the world's origin when unknown).
    pub fn log_frame(&mut self, frame: &Frame, result: &FrameResult, tracker: &Tracker) -> Result<()> {
        let (index, img, camera) = (frame.index, &frame.image.rgb, frame.camera.as_ref());
        let rec = &self.rec;
        rec.set_time_sequence("frame", index as i64);
        if let Some(t) = camera.and_then(|c| c.time_secs) {
            rec.set_timestamp_secs_since_epoch("time", t);
        }
        let (w, h) = (result.width, result.height);
        let res = [w as u32, h as u32];
        // The camera, posed in the world.
        if let Some(cam) = camera {
            let wfc = result.world_from_camera.unwrap_or_else(Isometry3::identity);
            rec.log(paths::CAMERA, &transform(&wfc)).map_err(rr_err)?;
            rec.log(
                paths::IMAGE,
                &rerun::Pinhole::from_focal_length_and_resolution([cam.fx as f32, cam.fy as f32], [w as f32, h as f32])
                    .with_principal_point([cam.cx as f32, cam.cy as f32])
                    .with_image_plane_distance(1.0),
            )
            .map_err(rr_err)?;
            if let Some(wr) = cam.world_from_rover {
                rec.log(paths::ROVER, &transform(&wr)).map_err(rr_err)?;
                let t = wr.translation.vector;
                self.path.push([t.x as f32, t.y as f32, t.z as f32]);
                rec.log(paths::PATH, &rerun::LineStrips3D::new([self.path.clone()]).with_colors([[255, 220, 80]]))
                    .map_err(rr_err)?;
            }
            // Depth (Z) from disparity, where there is one.
            if !result.disparity.is_empty() && cam.baseline_m > 0.0 {
                let fb = (cam.fx * cam.baseline_m) as f32;
                let depth: Vec<u8> = result
                    .disparity
                    .data()
                    .iter()
                    .flat_map(|&d| (if is_valid(d) { fb / d } else { 0.0 }).to_le_bytes())
                    .collect();
                rec.log(
                    paths::DEPTH,
                    &rerun::DepthImage::from_data_type_and_bytes(depth, res, rerun::ChannelDatatype::F32)
                        .with_meter(1.0),
                )
                .map_err(rr_err)?;
            }
        }
        // The left image.
        rec.log(paths::IMAGE, &rerun::Image::from_rgb24(crate::image::rgb24(img), res)).map_err(rr_err)?;
        // The maps.
        let sal: Vec<u8> = result.saliency.data().iter().map(|&v| crate::image::unit_to_u8(v)).collect();
        rec.log(paths::SALIENCY, &rerun::Image::from_l8(sal, res)).map_err(rr_err)?;
        let bin: Vec<u8> = result.binary.data().iter().map(|&v| if v != 0 { 255 } else { 0 }).collect();
        rec.log(paths::BINARY, &rerun::Image::from_l8(bin, res)).map_err(rr_err)?;
        let hmap = &result.height_above_ground;
        if (hmap.width(), hmap.height()) == (w, h) {
            // Metres as 32-bit floats, so the viewer shows the height under the cursor.
            let hv: Vec<f32> = hmap.data().iter().map(|&v| if v.is_finite() { v } else { 0.0 }).collect();
            rec.log(paths::HEIGHT, &rerun::Image::from_elements(&hv, res, rerun::ColorModel::L)).map_err(rr_err)?;
        }
        // Every blob's box: hazards coloured by track (or status), filtered blobs grey.
        let hazard_of: HashMap<usize, &crate::hazard::Hazard> = result.hazards.iter().map(|hz| (hz.blob, hz)).collect();
        let (mut mins, mut sizes, mut colours, mut labels) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (i, b) in result.blobs.iter().enumerate() {
            let [x, y, bw, bh] = b.bbox;
            mins.push([x as f32, y as f32]);
            sizes.push([bw as f32, bh as f32]);
            let (colour, label) = match (b.status, hazard_of.get(&i)) {
                (BlobStatus::Kept, Some(hz)) => {
                    let range = hz.range_m.map_or_else(|| "no depth".to_string(), |r| format!("{r:.1} m"));
                    let id = hz.track_id.map_or_else(|| "·".to_string(), |t| format!("#{t}"));
                    let c = match hz.status {
                        HazardStatus::Kept => track_colour(hz.track_id.or(Some(0))),
                        _ => [255, 140, 0],
                    };
                    (c, format!("{id} {range}"))
                }
                _ => ([120, 120, 120], "filtered".to_string()),
            };
            colours.push(colour);
            labels.push(label);
        }
        rec.log(
            paths::BOXES,
            &rerun::Boxes2D::from_mins_and_sizes(mins, sizes).with_colors(colours).with_labels(labels),
        )
        .map_err(rr_err)?;
        // Kept hazards as spheres, and confirmed tracks' trails.
        let (mut centres, mut radii, mut colours, mut labels) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for hz in result.hazards.iter().filter(|hz| hz.status == HazardStatus::Kept) {
            let Some(p) = hz
                .position_world_m
                .or(hz.position_cam_m.filter(|_| camera.is_some() && result.world_from_camera.is_none()))
            else {
                continue;
            };
            centres.push(f3(p));
            radii.push((hz.diameter_m.unwrap_or(0.2) / 2.0) as f32);
            colours.push(track_colour(hz.track_id));
            labels.push(hz.track_id.map_or_else(String::new, |t| format!("#{t}")));
        }
        rec.log(
            paths::HAZARDS,
            &rerun::Ellipsoids3D::from_centers_and_radii(centres, radii)
                .with_colors(colours)
                .with_labels(labels)
                .with_fill_mode(rerun::FillMode::Solid),
        )
        .map_err(rr_err)?;
        let mut strips = Vec::new();
        let mut strip_colours = Vec::new();
        for hz in &result.hazards {
            if let Some(id) = hz.track_id
                && let Some((_, trail)) = tracker.track(id)
                && trail.len() > 1
            {
                strips.push(trail.iter().map(|&p| f3(p)).collect::<Vec<_>>());
                strip_colours.push(track_colour(Some(id)));
            }
        }
        rec.log(paths::TRAILS, &rerun::LineStrips3D::new(strips).with_colors(strip_colours)).map_err(rr_err)?;
        self.frames += 1;
        Ok(())
    }

    /// Flushes everything to the target.
    pub fn finish(self) -> Result<usize> {
        self.rec.flush_blocking().map_err(rr_err)?;
        Ok(self.frames)
    }
}
