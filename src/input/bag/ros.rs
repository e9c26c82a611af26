//! The ROS 2 messages cairn reads from a bag, decoded from CDR: `sensor_msgs/msg/Image`,
//! `sensor_msgs/msg/CompressedImage`, `sensor_msgs/msg/CameraInfo`, `tf2_msgs/msg/TFMessage`
//! and `nav_msgs/msg/Odometry`; and raw images turned into cairn's pixels.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use super::cdr::Cdr;
#[cfg(test)]
use super::cdr::CdrWriter;
use crate::image::{LoadLimits, LoadedImage, Pixels, Plane, RgbBytes, RgbPlanes};

/// `sensor_msgs/msg/Image`.
pub const IMAGE: &str = "sensor_msgs/msg/Image";
/// `sensor_msgs/msg/CompressedImage`.
pub const COMPRESSED_IMAGE: &str = "sensor_msgs/msg/CompressedImage";
/// `sensor_msgs/msg/CameraInfo`.
pub const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";
/// `tf2_msgs/msg/TFMessage` (on `/tf` and `/tf_static`).
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
/// `nav_msgs/msg/Odometry`.
pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";

/// The raw encodings cairn reads.
pub const RAW_ENCODINGS: [&str; 8] = ["rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16", "8UC1", "8UC3"];

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Header {
    /// The stamp in nanoseconds since the epoch of its clock.
    pub stamp_ns: i64,
    /// The frame the data is in.
    pub frame_id: String,
}

fn header(r: &mut Cdr<'_>) -> Result<Header, String> {
    let sec = r.i32("header.stamp.sec")?;
    let nsec = r.u32("header.stamp.nanosec")?;
    let frame_id = r.string("header.frame_id")?;
    Ok(Header { stamp_ns: i64::from(sec) * 1_000_000_000 + i64::from(nsec), frame_id })
}

/// A stamp (ns) as whole seconds and the nanoseconds after them (both ≥ 0 past the second).
#[must_use]
pub fn split_ns(ns: i64) -> (i64, i64) {
    (ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000))
}

/// `topic@seconds.nanoseconds`: a message's name in records and errors.
#[must_use]
pub fn stamped(topic: &str, ns: i64) -> String {
    let (sec, nsec) = split_ns(ns);
    format!("{topic}@{sec}.{nsec:09}")
}

/// The header alone: the first fields of every stamped message.
pub fn read_header(msg: &[u8]) -> Result<Header, String> {
    header(&mut Cdr::new(msg)?)
}

/// A raw image, its data borrowed from the message.
#[derive(Debug)]
pub struct RawImage<'a> {
    /// The header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `rgb8`, `mono16`, …
    pub encoding: String,
    /// True when 16-bit samples are big-endian.
    pub big_endian: bool,
    /// Bytes per row.
    pub step: u32,
    /// The pixels.
    pub data: &'a [u8],
}

/// Decodes a `sensor_msgs/msg/Image`.
pub fn raw_image(msg: &[u8]) -> Result<RawImage<'_>, String> {
    let mut r = Cdr::new(msg)?;
    Ok(RawImage {
        header: header(&mut r)?,
        height: r.u32("height")?,
        width: r.u32("width")?,
        encoding: r.string("encoding")?,
        big_endian: r.u8("is_bigendian")? != 0,
        step: r.u32("step")?,
        data: r.bytes("data")?,
    })
}

/// Decodes a `sensor_msgs/msg/CompressedImage`: its header, format and data.
pub fn compressed_image(msg: &[u8]) -> Result<(Header, String, &[u8]), String> {
    let mut r = Cdr::new(msg)?;
    let h = header(&mut r)?;
    let format = r.string("format")?;
    Ok((h, format, r.bytes("data")?))
}

impl RawImage<'_> {
    /// The image as cairn's pixels, checked: a known encoding, a step that holds a row, data that
    /// holds every row, a size within `limits`.
    pub fn to_loaded(&self, limits: LoadLimits) -> Result<LoadedImage, String> {
        let (w, h) = (self.width as usize, self.height as usize);
        if w == 0 || h == 0 {
            return Err(format!("the image is {w}x{h}: it has no pixels"));
        }
        if !limits.admits(self.width, self.height) {
            return Err(format!(
                "the image is {w}x{h}, larger than cairn reads ({} px a side, {} MP)",
                limits.max_side_px,
                limits.max_pixels / 1_000_000
            ));
        }
        let (channels, sample) = match self.encoding.as_str() {
            "rgb8" | "bgr8" | "8UC3" => (3, 1),
            "rgba8" | "bgra8" => (4, 1),
            "mono8" | "8UC1" => (1, 1),
            "mono16" | "16UC1" => (1, 2),
            other => {
                return Err(format!(
                    "image encoding '{other}' is not supported (cairn reads {}); debayer it first",
                    RAW_ENCODINGS.join(", ")
                ));
            }
        };
        let row = w * channels * sample;
        let step = self.step as usize;
        if step < row {
            return Err(format!("step {step} is shorter than a row of {w} {} pixels ({row} bytes)", self.encoding));
        }
        let need = step * (h - 1) + row;
        if self.data.len() < need {
            return Err(format!(
                "data is {} bytes but a {w}x{h} {} image with step {step} needs {need}",
                self.data.len(),
                self.encoding
            ));
        }
        let rows = (0..h).map(|y| &self.data[y * step..y * step + row]);
        if sample == 2 {
            let mut grey = Vec::with_capacity(w * h);
            for r in rows {
                grey.extend(r.chunks_exact(2).map(|b| {
                    let v = if self.big_endian {
                        u16::from_be_bytes([b[0], b[1]])
                    } else {
                        u16::from_le_bytes([b[0], b[1]])
                    };
                    f32::from(v) / 65535.0
                }));
            }
            let plane = Plane::from_vec(w, h, grey).ok_or("the image's size overflows")?;
            return Ok(LoadedImage { rgb: Pixels::Float(RgbPlanes::from_grey(plane)), is_grey: true, damaged: None });
        }
        let mut planes: [Vec<u8>; 3] = std::array::from_fn(|_| Vec::with_capacity(w * h));
        let bgr = self.encoding.starts_with("bgr");
        for r in rows {
            if channels == 1 {
                for p in &mut planes {
                    p.extend_from_slice(r);
                }
                continue;
            }
            for px in r.chunks_exact(channels) {
                let (red, blue) = if bgr { (px[2], px[0]) } else { (px[0], px[2]) };
                planes[0].push(red);
                planes[1].push(px[1]);
                planes[2].push(blue);
            }
        }
        let is_grey = planes[0] == planes[1] && planes[1] == planes[2];
        let rgb = RgbBytes::from_planes(w, h, planes).ok_or("the image's size overflows")?;
        Ok(LoadedImage { rgb: Pixels::Bytes(rgb), is_grey, damaged: None })
    }
}

/// `sensor_msgs/msg/CameraInfo`, the fields cairn uses.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInfoMsg {
    /// The header.
    pub header: Header,
    /// Image rows.
    pub height: u32,
    /// Image columns.
    pub width: u32,
    /// The intrinsic matrix of the raw image, row-major.
    pub k: [f64; 9],
    /// The projection matrix of the rectified image, row-major: `P[3] = −fx′·B` for the
    /// right camera of a rectified pair.
    pub p: [f64; 12],
}

/// Decodes a `sensor_msgs/msg/CameraInfo`.
pub fn camera_info(msg: &[u8]) -> Result<CameraInfoMsg, String> {
    let mut r = Cdr::new(msg)?;
    let header = header(&mut r)?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    r.string("distortion_model")?;
    r.skip_f64s("d")?;
    let k = r.f64s::<9>("k")?;
    r.f64s::<9>("r")?;
    let p = r.f64s::<12>("p")?;
    Ok(CameraInfoMsg { header, height, width, k, p })
}

/// One `geometry_msgs/msg/TransformStamped`: `parent_from_child`.
#[derive(Clone, Debug, PartialEq)]
pub struct Transform {
    /// The stamp (ns).
    pub stamp_ns: i64,
    /// The parent frame (`header.frame_id`).
    pub parent: String,
    /// The child frame.
    pub child: String,
    /// The child's pose in the parent.
    pub parent_from_child: Isometry3<f64>,
}

fn pose(t: [f64; 3], q_xyzw: [f64; 4], what: &str) -> Result<Isometry3<f64>, String> {
    let [x, y, z, w] = q_xyzw;
    let n = (x * x + y * y + z * z + w * w).sqrt();
    if !(n.is_finite() && (n - 1.0).abs() < 1e-3) || t.iter().any(|v| !v.is_finite()) {
        return Err(format!("{what}: not a rigid transform (quaternion norm {n:.4}, translation {t:?})"));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    ))
}

/// Decodes a `tf2_msgs/msg/TFMessage`.
pub fn tf_message(msg: &[u8]) -> Result<Vec<Transform>, String> {
    let mut r = Cdr::new(msg)?;
    let n = r.count("transforms", 4 + 4 + 4 + 4 + 56)?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let h = header(&mut r)?;
        let child = r.string("child_frame_id")?;
        let t = r.f64s::<3>("transform.translation")?;
        let q = r.f64s::<4>("transform.rotation")?;
        let parent_from_child = pose(t, q, &format!("transform {} -> {child}", h.frame_id))?;
        out.push(Transform { stamp_ns: h.stamp_ns, parent: h.frame_id, child, parent_from_child });
    }
    Ok(out)
}

/// Decodes a `nav_msgs/msg/Odometry` as the transform it states (`frame_id` → `child_frame_id`).
pub fn odometry(msg: &[u8]) -> Result<Transform, String> {
    let mut r = Cdr::new(msg)?;
    let h = header(&mut r)?;
    let child = r.string("child_frame_id")?;
    let t = r.f64s::<3>("pose.pose.position")?;
    let q = r.f64s::<4>("pose.pose.orientation")?;
    let parent_from_child = pose(t, q, &format!("odometry {} -> {child}", h.frame_id))?;
    Ok(Transform { stamp_ns: h.stamp_ns, parent: h.frame_id, child, parent_from_child })
}

/// Writers of the same messages, for the tests (the Python tests and the example bag use an
/// independent writer, python/examples/to_rosbag.py).
#[cfg(test)]
pub mod write {
    use super::{CdrWriter, Header, Transform};

    fn header(w: &mut CdrWriter, h: &Header) {
        let (sec, nsec) = super::split_ns(h.stamp_ns);
        w.i32(i32::try_from(sec).unwrap_or(i32::MAX)).u32(u32::try_from(nsec).unwrap_or(0)).string(&h.frame_id);
    }

    /// A `sensor_msgs/msg/Image`.
    #[must_use]
    pub fn raw_image(h: &Header, width: u32, height: u32, encoding: &str, step: u32, data: &[u8]) -> Vec<u8> {
        let mut w = CdrWriter::new();
        header(&mut w, h);
        w.u32(height).u32(width).string(encoding).u8(0).u32(step).bytes(data);
        w.finish()
    }

    /// A `sensor_msgs/msg/CompressedImage`.
    #[must_use]
    pub fn compressed_image(h: &Header, format: &str, data: &[u8]) -> Vec<u8> {
        let mut w = CdrWriter::new();
        header(&mut w, h);
        w.string(format).bytes(data);
        w.finish()
    }

    /// A `sensor_msgs/msg/CameraInfo` of a rectified camera (no distortion).
    #[must_use]
    pub fn camera_info(h: &Header, width: u32, height: u32, k: [f64; 9], p: [f64; 12]) -> Vec<u8> {
        let mut w = CdrWriter::new();
        header(&mut w, h);
        w.u32(height).u32(width).string("plumb_bob").u32(5);
        for _ in 0..5 {
            w.f64(0.0);
        }
        for v in k {
            w.f64(v);
        }
        for v in [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] {
            w.f64(v);
        }
        for v in p {
            w.f64(v);
        }
        w.u32(1).u32(1).u32(0).u32(0).u32(0).u32(0).u8(0);
        w.finish()
    }

    /// A `tf2_msgs/msg/TFMessage`.
    #[must_use]
    pub fn tf_message(transforms: &[Transform]) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.u32(u32::try_from(transforms.len()).unwrap_or(u32::MAX));
        for t in transforms {
            header(&mut w, &Header { stamp_ns: t.stamp_ns, frame_id: t.parent.clone() });
            w.string(&t.child);
            let v = t.parent_from_child.translation.vector;
            let q = t.parent_from_child.rotation.quaternion();
            for x in [v.x, v.y, v.z, q.i, q.j, q.k, q.w] {
                w.f64(x);
            }
        }
        w.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_images_of_every_encoding_become_rgb() {
        let h = Header { stamp_ns: 1_700_000_000_123_456_789, frame_id: "cam".into() };
        // 2x1 pixels: red, blue.
        for (enc, px, step) in [
            ("rgb8", vec![255, 0, 0, 0, 0, 255], 6),
            ("bgr8", vec![0, 0, 255, 255, 0, 0], 6),
            ("rgba8", vec![255, 0, 0, 9, 0, 0, 255, 9, 0, 0], 10),
            ("bgra8", vec![0, 0, 255, 9, 255, 0, 0, 9], 8),
        ] {
            let msg = write::raw_image(&h, 2, 1, enc, step, &px);
            let img = raw_image(&msg).unwrap();
            assert_eq!(img.header, h);
            let l = img.to_loaded(LoadLimits::default()).unwrap();
            let Pixels::Bytes(b) = &l.rgb else { panic!("{enc}: not 8-bit") };
            assert_eq!(b.rows(0), [&[255u8, 0][..], &[0, 0][..], &[0, 255][..]], "{enc}");
            assert!(!l.is_grey);
        }
        let msg = write::raw_image(&h, 2, 1, "mono16", 4, &[0, 0, 255, 255]);
        let l = raw_image(&msg).unwrap().to_loaded(LoadLimits::default()).unwrap();
        assert!(l.is_grey);
        let Pixels::Float(p) = &l.rgb else { panic!("mono16 is not float") };
        assert_eq!(p.planes()[0].data(), &[0.0, 1.0]);
    }

    #[test]
    fn bad_raw_images_say_what_is_wrong() {
        let h = Header::default();
        let e = |msg: Vec<u8>| raw_image(&msg).unwrap().to_loaded(LoadLimits::default()).unwrap_err();
        assert!(e(write::raw_image(&h, 2, 2, "bayer_rggb8", 2, &[0; 4])).contains("'bayer_rggb8' is not supported"));
        assert!(e(write::raw_image(&h, 2, 2, "rgb8", 6, &[0; 8])).contains("needs 12"));
        assert!(e(write::raw_image(&h, 2, 2, "rgb8", 4, &[0; 12])).contains("shorter than a row"));
        assert!(e(write::raw_image(&h, 0, 2, "rgb8", 0, &[])).contains("no pixels"));
        let cut = write::raw_image(&h, 2, 2, "rgb8", 6, &[0; 12]);
        assert!(raw_image(&cut[..cut.len() - 3]).unwrap_err().contains("while reading data"));
    }

    #[test]
    fn odometry_reads_as_a_transform() {
        let mut w = CdrWriter::new();
        w.i32(3).u32(500).string("odom").string("base_link");
        // pose.pose: position, orientation (a quarter turn about z), then the covariance and the
        // twist, which are not read.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        for v in [1.0, 2.0, 0.5, 0.0, 0.0, h, h] {
            w.f64(v);
        }
        for _ in 0..36 {
            w.f64(0.0);
        }
        let t = odometry(&w.finish()).unwrap();
        assert_eq!((t.parent.as_str(), t.child.as_str(), t.stamp_ns), ("odom", "base_link", 3_000_000_500));
        let p = t.parent_from_child * nalgebra::Point3::new(1.0, 0.0, 0.0);
        assert!((p - nalgebra::Point3::new(1.0, 3.0, 0.5)).norm() < 1e-12, "{p}");
    }

    #[test]
    fn camera_info_and_transforms_round_trip() {
        let h = Header { stamp_ns: 5, frame_id: "left".into() };
        let k = [500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0];
        let p = [500.0, 0.0, 319.5, -60.0, 0.0, 500.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0];
        let ci = camera_info(&write::camera_info(&h, 640, 480, k, p)).unwrap();
        assert_eq!((ci.width, ci.height, ci.k, ci.p), (640, 480, k, p));
        let t = Transform {
            stamp_ns: 7,
            parent: "base_link".into(),
            child: "left".into(),
            parent_from_child: Isometry3::from_parts(
                Translation3::new(0.1, 0.0, 2.0),
                UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
            ),
        };
        let back = tf_message(&write::tf_message(std::slice::from_ref(&t))).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!((back[0].parent.as_str(), back[0].child.as_str(), back[0].stamp_ns), ("base_link", "left", 7));
        assert!((back[0].parent_from_child.to_homogeneous() - t.parent_from_child.to_homogeneous()).norm() < 1e-12);
    }
}
