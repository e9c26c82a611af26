//! `cairn run --mcap-out results.mcap`: a run's results as an MCAP file that Foxglove and
//! Rerun's MCAP importer open, on one timeline with the input's stamps (a bag's header stamps;
//! a label's start time; else 0.1 s a frame from 0). Foxglove schemas, protobuf-encoded with
//! their descriptors (the `foxglove` crate):
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/cairn/image` | `foxglove.CompressedImage` (JPEG) | the (left) image, in the camera frame |
//! | `/cairn/annotations` | `foxglove.ImageAnnotations` | boxes, outlines and labels over it |
//! | `/cairn/saliency`, `/cairn/binary` | `foxglove.RawImage` (`mono8`) | the saliency and binary maps |
//! | `/cairn/disparity` | `foxglove.RawImage` (`32FC1`, px) | the disparity of a pair |
//! | `/cairn/hazards` | `foxglove.SceneUpdate` | kept hazards as spheres in the camera frame |
//! | `/cairn/hazards_world` | `foxglove.SceneUpdate` | the same in the world frame, with a pose |
//! | `/cairn/hazard_points` | `foxglove.PointCloud` | the kept hazards' centres and diameters in the camera frame (what Rerun's importer draws in 3D) |
//! | `/cairn/tf` | `foxglove.FrameTransform` | world → rover (with a pose), rover → camera (with a mount) |
//! | `/cairn/record` | JSON, no schema | the frame's JSONL record |
//!
//! The file is written as `results.mcap.partial` and renamed when the run ends.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::Encode;
use foxglove::messages::{
    Color, CompressedImage, FrameTransform, ImageAnnotations, PackedElementField, Point2, PointCloud, PointsAnnotation,
    Pose, Quaternion, RawImage, SceneEntity, SceneUpdate, SpherePrimitive, TextAnnotation, Timestamp, Vector3,
    packed_element_field, points_annotation,
};
use nalgebra::Isometry3;

use crate::FrameResult;
use crate::error::{Error, Result};
use crate::hazard::HazardStatus;
use crate::input::frames::Frame;
use crate::output::FrameRecord;

/// The topics, in the order they are declared.
pub const TOPICS: [&str; 10] = [
    "/cairn/image",
    "/cairn/annotations",
    "/cairn/saliency",
    "/cairn/binary",
    "/cairn/disparity",
    "/cairn/hazards",
    "/cairn/hazards_world",
    "/cairn/tf",
    "/cairn/record",
    "/cairn/hazard_points",
];

struct Channels {
    image: u16,
    annotations: u16,
    saliency: u16,
    binary: u16,
    disparity: u16,
    hazards: u16,
    hazards_world: u16,
    tf: u16,
    record: u16,
    points: u16,
}

/// An MCAP file being written.
pub struct McapWriter {
    path: PathBuf,
    partial: PathBuf,
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    ch: Channels,
    seq: u32,
    frame_ids: [String; 3],
}

fn channel<T: Encode>(w: &mut mcap::Writer<BufWriter<std::fs::File>>, topic: &str) -> mcap::McapResult<u16> {
    let schema = T::get_schema().map_or(Ok(0), |s| w.add_schema(&s.name, &s.encoding, &s.data))?;
    w.add_channel(schema, topic, &T::get_message_encoding(), &BTreeMap::new())
}

fn stamp(ns: u64) -> Timestamp {
    Timestamp::new(u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX), (ns % 1_000_000_000) as u32)
}

fn vec3(v: [f64; 3]) -> Vector3 {
    Vector3 { x: v[0], y: v[1], z: v[2] }
}

fn colour(status: HazardStatus) -> Color {
    match status {
        HazardStatus::Kept => Color { r: 1.0, g: 0.35, b: 0.1, a: 0.8 },
        _ => Color { r: 0.6, g: 0.6, b: 0.6, a: 0.5 },
    }
}

fn transform(time: Timestamp, parent: &str, child: &str, iso: &Isometry3<f64>) -> FrameTransform {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    FrameTransform {
        timestamp: Some(time),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: Some(Vector3 { x: t.x, y: t.y, z: t.z }),
        rotation: Some(Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }),
    }
}

impl McapWriter {
    /// Starts `path.partial`; `frame_ids` names the camera, rover and world frames.
    pub fn create(path: &Path, frame_ids: [String; 3]) -> Result<Self> {
        let partial = PathBuf::from(format!("{}.partial", path.display()));
        let file = std::fs::File::create(&partial).map_err(|e| Error::io(&partial, "cannot write", e))?;
        let werr =
            |e: mcap::McapError| Error::Frame { path: partial.clone(), message: format!("cannot write MCAP: {e}") };
        let opts = mcap::WriteOptions::new().compression(Some(mcap::Compression::Zstd)).library("cairn");
        let mut writer = opts.create(BufWriter::new(file)).map_err(werr)?;
        let json = |w: &mut mcap::Writer<_>, topic: &str| w.add_channel(0, topic, "json", &BTreeMap::new());
        let ch = Channels {
            image: channel::<CompressedImage>(&mut writer, TOPICS[0]).map_err(werr)?,
            annotations: channel::<ImageAnnotations>(&mut writer, TOPICS[1]).map_err(werr)?,
            saliency: channel::<RawImage>(&mut writer, TOPICS[2]).map_err(werr)?,
            binary: channel::<RawImage>(&mut writer, TOPICS[3]).map_err(werr)?,
            disparity: channel::<RawImage>(&mut writer, TOPICS[4]).map_err(werr)?,
            hazards: channel::<SceneUpdate>(&mut writer, TOPICS[5]).map_err(werr)?,
            hazards_world: channel::<SceneUpdate>(&mut writer, TOPICS[6]).map_err(werr)?,
            tf: channel::<FrameTransform>(&mut writer, TOPICS[7]).map_err(werr)?,
            record: json(&mut writer, TOPICS[8]).map_err(werr)?,
            points: channel::<PointCloud>(&mut writer, TOPICS[9]).map_err(werr)?,
        };
        Ok(Self { path: path.to_path_buf(), partial, writer, ch, seq: 0, frame_ids })
    }

    /// The file being written.
    #[must_use]
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    fn put<T: Encode>(&mut self, channel: u16, time_ns: u64, msg: &T) -> Result<()> {
        let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
        msg.encode(&mut buf).map_err(|e| Error::Frame {
            path: self.partial.clone(),
            message: format!("cannot encode a message: {e}"),
        })?;
        self.put_raw(channel, time_ns, &buf)
    }

    fn put_raw(&mut self, channel_id: u16, time_ns: u64, data: &[u8]) -> Result<()> {
        self.seq += 1;
        let header =
            mcap::records::MessageHeader { channel_id, sequence: self.seq, log_time: time_ns, publish_time: time_ns };
        self.writer.write_to_known_channel(&header, data).map_err(|e| match e {
            mcap::McapError::Io(io) => Error::io(&self.partial, "cannot write", io),
            other => Error::Frame { path: self.partial.clone(), message: format!("cannot write MCAP: {other}") },
        })
    }

    /// The time of a frame on the file's timeline (ns).
    #[must_use]
    pub fn time_of(frame: &Frame) -> u64 {
        if let Some(ns) = frame.stamp_ns {
            return u64::try_from(ns).unwrap_or(0);
        }
        if let Some(t) = frame.camera.and_then(|c| c.time_secs).filter(|t| t.is_finite() && *t >= 0.0) {
            return (t * 1e9).round() as u64;
        }
        frame.index as u64 * 100_000_000
    }

    /// Writes one frame's results.
    pub fn write_frame(&mut self, frame: &Frame, result: &FrameResult) -> Result<()> {
        let ns = Self::time_of(frame);
        let time = stamp(ns);
        let [camera, rover, world] = self.frame_ids.clone();
        let (w, h) = (result.width as u32, result.height as u32);

        // The image, as JPEG: what the annotations are drawn over.
        let mut jpeg = Vec::new();
        let rgb = crate::image::rgb24(&frame.image.rgb);
        ::image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
            .encode(&rgb, w, h, ::image::ExtendedColorType::Rgb8)
            .map_err(|e| Error::Frame {
                path: self.partial.clone(),
                message: format!("cannot encode the image: {e}"),
            })?;
        let img = CompressedImage {
            timestamp: Some(time),
            frame_id: camera.clone(),
            data: jpeg.into(),
            format: "jpeg".into(),
        };
        self.put(self.ch.image, ns, &img)?;

        // Boxes, outlines and labels.
        let record = FrameRecord::of_frame(frame, result);
        let mut ann = ImageAnnotations { timestamp: Some(time), ..ImageAnnotations::default() };
        for (i, hz) in record.hazards.iter().enumerate() {
            let kept = hz.status == HazardStatus::Kept;
            let c = colour(hz.status);
            let [x, y, bw, bh] = hz.bbox.map(f64::from);
            let corners = [(x, y), (x + bw, y), (x + bw, y + bh), (x, y + bh)];
            ann.points.push(PointsAnnotation {
                timestamp: Some(time),
                r#type: points_annotation::Type::LineLoop as i32,
                points: corners.iter().map(|&(x, y)| Point2 { x, y }).collect(),
                outline_color: Some(c),
                thickness: if kept { 2.0 } else { 1.0 },
                ..PointsAnnotation::default()
            });
            if kept && hz.outline.len() > 2 {
                ann.points.push(PointsAnnotation {
                    timestamp: Some(time),
                    r#type: points_annotation::Type::LineLoop as i32,
                    points: hz.outline.iter().map(|p| Point2 { x: f64::from(p[0]), y: f64::from(p[1]) }).collect(),
                    outline_color: Some(Color { r: 0.2, g: 0.9, b: 1.0, a: 0.9 }),
                    thickness: 1.0,
                    ..PointsAnnotation::default()
                });
            }
            if kept {
                let label = match (hz.track_id, hz.range_m) {
                    (Some(t), Some(r)) => format!("#{t} {r:.1} m"),
                    (Some(t), None) => format!("#{t}"),
                    (None, Some(r)) => format!("{i}: {r:.1} m"),
                    (None, None) => format!("{i}"),
                };
                ann.texts.push(TextAnnotation {
                    timestamp: Some(time),
                    position: Some(Point2 { x, y: (y - 4.0).max(0.0) }),
                    text: label,
                    font_size: 12.0,
                    text_color: Some(Color { r: 1.0, g: 1.0, b: 1.0, a: 1.0 }),
                    background_color: Some(Color { r: 0.0, g: 0.0, b: 0.0, a: 0.6 }),
                    ..TextAnnotation::default()
                });
            }
        }
        self.put(self.ch.annotations, ns, &ann)?;

        // The maps.
        let mono = |data: Vec<u8>| RawImage {
            timestamp: Some(time),
            frame_id: camera.clone(),
            width: w,
            height: h,
            encoding: "mono8".into(),
            step: w,
            data: data.into(),
        };
        let sal: Vec<u8> = result.saliency.data().iter().map(|&v| crate::image::unit_to_u8(v)).collect();
        if sal.len() == (w * h) as usize {
            self.put(self.ch.saliency, ns, &mono(sal))?;
        }
        let bin: Vec<u8> = result.binary.data().iter().map(|&b| if b != 0 { 255 } else { 0 }).collect();
        if bin.len() == (w * h) as usize {
            self.put(self.ch.binary, ns, &mono(bin))?;
        }
        if !result.disparity.is_empty() {
            let d = &result.disparity;
            let bytes: Vec<u8> = d.data().iter().flat_map(|v| v.to_le_bytes()).collect();
            let raw = RawImage {
                timestamp: Some(time),
                frame_id: camera.clone(),
                width: d.width() as u32,
                height: d.height() as u32,
                encoding: "32FC1".into(),
                step: d.width() as u32 * 4,
                data: bytes.into(),
            };
            self.put(self.ch.disparity, ns, &raw)?;
        }

        // Spheres, in the camera frame and (with a pose) in the world.
        let spheres = |world: bool| -> Vec<SpherePrimitive> {
            record
                .hazards
                .iter()
                .filter(|hz| hz.status == HazardStatus::Kept)
                .filter_map(|hz| {
                    let p = if world { hz.position_world_m } else { hz.position_cam_m }?;
                    let d = hz.diameter_m.unwrap_or(0.1).max(0.02);
                    Some(SpherePrimitive {
                        pose: Some(Pose {
                            position: Some(vec3(p)),
                            orientation: Some(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }),
                        }),
                        size: Some(vec3([d, d, d])),
                        color: Some(colour(hz.status)),
                    })
                })
                .collect()
        };
        let scene = |frame_id: &str, spheres: Vec<SpherePrimitive>| SceneUpdate {
            deletions: Vec::new(),
            entities: vec![SceneEntity {
                timestamp: Some(time),
                frame_id: frame_id.into(),
                id: "hazards".into(),
                spheres,
                ..SceneEntity::default()
            }],
        };
        let cam_spheres = spheres(false);
        let mut data = Vec::with_capacity(cam_spheres.len() * 16);
        for sp in &cam_spheres {
            let (p, d) = (sp.pose.as_ref().and_then(|q| q.position.as_ref()), sp.size.as_ref().map_or(0.0, |v| v.x));
            if let Some(p) = p {
                for v in [p.x, p.y, p.z, d] {
                    data.extend_from_slice(&(v as f32).to_le_bytes());
                }
            }
        }
        let field = |name: &str, offset: u32| PackedElementField {
            name: name.into(),
            offset,
            r#type: packed_element_field::NumericType::Float32 as i32,
        };
        let cloud = PointCloud {
            timestamp: Some(time),
            frame_id: camera.clone(),
            pose: Some(Pose {
                position: Some(vec3([0.0; 3])),
                orientation: Some(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }),
            }),
            point_stride: 16,
            fields: vec![field("x", 0), field("y", 4), field("z", 8), field("diameter", 12)],
            data: data.into(),
        };
        self.put(self.ch.points, ns, &cloud)?;
        self.put(self.ch.hazards, ns, &scene(&camera, cam_spheres))?;
        let world_spheres = spheres(true);
        if !world_spheres.is_empty() {
            self.put(self.ch.hazards_world, ns, &scene(&world, world_spheres))?;
        }

        // The transforms.
        let rover_from_camera = match &frame.kind {
            crate::input::frames::FrameKind::Stereo { rig, .. } => rig.rover_from_camera,
            // A label's CAHVOR model places the camera, but not as a rigid mount: no transform.
            crate::input::frames::FrameKind::Mono(_) | crate::input::frames::FrameKind::Image => None,
        };
        if let Some(wr) = frame.world_from_rover {
            self.put(self.ch.tf, ns, &transform(time, &world, &rover, &wr))?;
        }
        if let Some(rc) = rover_from_camera {
            self.put(self.ch.tf, ns, &transform(time, &rover, &camera, &rc))?;
        }

        // The record itself.
        let line = serde_json::to_vec(&record).map_err(|e| Error::Frame {
            path: self.partial.clone(),
            message: format!("cannot encode the record: {e}"),
        })?;
        self.put_raw(self.ch.record, ns, &line)
    }

    /// Closes the file and renames it into place.
    pub fn finish(mut self) -> Result<PathBuf> {
        self.close()?;
        std::fs::rename(&self.partial, &self.path).map_err(|e| Error::io(&self.path, "cannot write", e))?;
        Ok(self.path)
    }

    /// Closes the file and leaves it as `.partial` (a stopped run): a valid MCAP of the frames done.
    pub fn keep_partial(mut self) -> Result<PathBuf> {
        self.close()?;
        Ok(self.partial)
    }

    fn close(&mut self) -> Result<()> {
        self.writer
            .finish()
            .map(|_| ())
            .map_err(|e| Error::Frame { path: self.partial.clone(), message: format!("cannot finish MCAP: {e}") })
    }
}
