//! Bags written here with the `mcap` crate's writer and cairn's CDR writer (the Python tests
//! check against an independent writer): the demo sequence as a stereo bag, raw and compressed,
//! and every kind of bad bag.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::ros::{self, Header, Transform, write};
use super::*;
use crate::image::{Pixels, load_rgb};
use mcap::records::MessageHeader;

const DEMO: &str = "assets/demo/sequence";
const T0: i64 = 1_700_000_000_000_000_000;
const PERIOD: i64 = 100_000_000;

/// How a test bag is made.
#[derive(Clone)]
#[allow(clippy::struct_excessive_bools)] // one switch per kind of bag
struct Make {
    frames: usize,
    raw: bool,
    chunked: bool,
    summary: bool,
    camera_info: bool,
    focal: f64,
    encoding: &'static str,
    right_width: Option<u32>,
}

impl Default for Make {
    fn default() -> Self {
        Self {
            frames: 3,
            raw: false,
            chunked: true,
            summary: true,
            camera_info: true,
            focal: 0.0,
            encoding: "rgb8",
            right_width: None,
        }
    }
}

fn interleaved(img: &LoadedImage) -> Vec<u8> {
    let Pixels::Bytes(b) = &img.rgb else { panic!("8-bit demo frames") };
    let (w, h) = (b.width(), b.height());
    let mut out = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        let [r, g, bl] = b.rows(y);
        for x in 0..w {
            out.extend_from_slice(&[r[x], g[x], bl[x]]);
        }
    }
    out
}

fn write_bag(path: &Path, m: &Make) {
    let rig = Rig::load(&Path::new(DEMO).join("rig.ron")).unwrap();
    let opts = mcap::WriteOptions::new()
        .use_chunks(m.chunked)
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(200_000))
        .emit_summary_records(m.summary)
        .emit_summary_offsets(m.summary)
        .emit_chunk_indexes(m.summary)
        .emit_message_indexes(m.summary)
        .emit_statistics(m.summary);
    let mut w = opts.create(std::io::BufWriter::new(std::fs::File::create(path).unwrap())).unwrap();
    let schema = |w: &mut mcap::Writer<_>, name: &str| w.add_schema(name, "ros2msg", b"").unwrap();
    let image_type = if m.raw { ros::IMAGE } else { ros::COMPRESSED_IMAGE };
    let suffix = if m.raw { "image_rect" } else { "image_rect/compressed" };
    let (si, sc, st) = (schema(&mut w, image_type), schema(&mut w, ros::CAMERA_INFO), schema(&mut w, ros::TF_MESSAGE));
    let meta = BTreeMap::new();
    let left = w.add_channel(si, &format!("/stereo/left/{suffix}"), "cdr", &meta).unwrap();
    let right = w.add_channel(si, &format!("/stereo/right/{suffix}"), "cdr", &meta).unwrap();
    let (lci, rci) = (
        w.add_channel(sc, "/stereo/left/camera_info", "cdr", &meta).unwrap(),
        w.add_channel(sc, "/stereo/right/camera_info", "cdr", &meta).unwrap(),
    );
    let tf = w.add_channel(st, "/tf", "cdr", &meta).unwrap();
    let tf_static = w.add_channel(st, "/tf_static", "cdr", &meta).unwrap();
    let mut seq = 0;
    let mut put = |w: &mut mcap::Writer<_>, channel_id: u16, t: i64, data: &[u8]| {
        seq += 1;
        let h = MessageHeader { channel_id, sequence: seq, log_time: t as u64, publish_time: t as u64 };
        w.write_to_known_channel(&h, data).unwrap();
    };
    let mount = rig.rover_from_camera.unwrap();
    let stat =
        Transform { stamp_ns: T0, parent: "base_link".into(), child: "left_optical".into(), parent_from_child: mount };
    put(&mut w, tf_static, T0, &write::tf_message(&[stat]));
    let poses = crate::input::sequence::parse_poses(
        &std::fs::read_to_string(Path::new(DEMO).join("poses.csv")).unwrap(),
        Path::new("poses.csv"),
    )
    .unwrap();
    let fx = if m.focal != 0.0 || !m.camera_info { m.focal } else { rig.fx };
    for i in 0..m.frames {
        let t = T0 + i as i64 * PERIOD;
        let h = |frame: &str| Header { stamp_ns: t, frame_id: frame.into() };
        if m.camera_info {
            let k = [fx, 0.0, rig.cx, 0.0, rig.fy, rig.cy, 0.0, 0.0, 1.0];
            let p = |tx: f64| [fx, 0.0, rig.cx, tx, 0.0, rig.fy, rig.cy, 0.0, 0.0, 0.0, 1.0, 0.0];
            put(&mut w, lci, t, &write::camera_info(&h("left_optical"), rig.width, rig.height, k, p(0.0)));
            put(
                &mut w,
                rci,
                t,
                &write::camera_info(&h("right_optical"), rig.width, rig.height, k, p(-fx * rig.baseline_m)),
            );
        }
        let key = crate::input::sequence::PoseKey::Index(i);
        if let Some(pose) = poses.get(&key) {
            let tr =
                Transform { stamp_ns: t, parent: "odom".into(), child: "base_link".into(), parent_from_child: *pose };
            put(&mut w, tf, t, &write::tf_message(&[tr]));
        }
        for (side, ch, frame) in [("left", left, "left_optical"), ("right", right, "right_optical")] {
            let file = Path::new(DEMO).join(side).join(format!("{i:04}.jpg"));
            let msg = if m.raw {
                let img = load_rgb(&file, LoadLimits::default()).unwrap();
                let mut data = interleaved(&img);
                let (mut width, height) = (img.rgb.width() as u32, img.rgb.height() as u32);
                if side == "right"
                    && let Some(rw) = m.right_width
                {
                    data.truncate((rw * height * 3) as usize);
                    width = rw;
                }
                write::raw_image(&h(frame), width, height, m.encoding, width * 3, &data)
            } else {
                write::compressed_image(&h(frame), "jpeg", &std::fs::read(&file).unwrap())
            };
            // The right image a millisecond late: pairs are matched within the tolerance.
            put(&mut w, ch, t + 1_000_000, &msg);
        }
    }
    w.finish().unwrap();
}

fn bag(name: &str, m: &Make) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    write_bag(&p, m);
    (dir, p)
}

#[test]
fn a_stereo_bag_gives_the_sequence_frames_rig_and_poses() {
    for raw in [false, true] {
        let (_d, p) = bag("drive.mcap", &Make { raw, ..Make::default() });
        let b = Bag::open(&p, &BagOptions::default()).unwrap();
        assert!(b.is_stereo(), "raw {raw}");
        assert_eq!(b.frames.len(), 3);
        assert!(b.left_topic.starts_with("/stereo/left/"), "{}", b.left_topic);
        let rig = b.rig.as_ref().unwrap();
        let want = Rig::load(&Path::new(DEMO).join("rig.ron")).unwrap();
        assert_eq!((rig.width, rig.height), (want.width, want.height));
        for (a, e) in [
            (rig.fx, want.fx),
            (rig.fy, want.fy),
            (rig.cx, want.cx),
            (rig.cy, want.cy),
            (rig.baseline_m, want.baseline_m),
        ] {
            assert!((a - e).abs() < 1e-9, "{a} vs {e}");
        }
        let d = rig.rover_from_camera.unwrap().to_homogeneous() - want.rover_from_camera.unwrap().to_homogeneous();
        assert!(d.norm() < 1e-9);
        assert!(b.has_poses);
        let poses = crate::input::sequence::parse_poses(
            &std::fs::read_to_string(Path::new(DEMO).join("poses.csv")).unwrap(),
            Path::new("p"),
        )
        .unwrap();
        for (i, f) in b.frames.iter().enumerate() {
            let want = poses[&crate::input::sequence::PoseKey::Index(i)];
            assert!((f.world_from_rover.unwrap().to_homogeneous() - want.to_homogeneous()).norm() < 1e-9);
            let (l, r) = b.images(i, LoadLimits::default()).unwrap();
            let fl =
                load_rgb(&Path::new(DEMO).join("left").join(format!("{i:04}.jpg")), LoadLimits::default()).unwrap();
            let fr =
                load_rgb(&Path::new(DEMO).join("right").join(format!("{i:04}.jpg")), LoadLimits::default()).unwrap();
            assert_eq!(interleaved(&l), interleaved(&fl), "frame {i} left, raw {raw}");
            assert_eq!(interleaved(&r.unwrap()), interleaved(&fr), "frame {i} right");
        }
        assert!(b.notes.is_empty(), "{:?}", b.notes);
        assert_eq!(b.frames[1].name, format!("{}@1700000000.100000000", b.left_topic));
    }
}

#[test]
fn bags_without_summary_or_chunks_read_the_same() {
    let (_d, full) = bag("a.mcap", &Make::default());
    let (_e, bare) = bag("b.mcap", &Make { summary: false, ..Make::default() });
    let (_f, flat) = bag("c.mcap", &Make { chunked: false, ..Make::default() });
    let a = Bag::open(&full, &BagOptions::default()).unwrap();
    for p in [bare, flat] {
        let b = Bag::open(&p, &BagOptions::default()).unwrap();
        assert_eq!(b.frames.len(), a.frames.len());
        for i in 0..a.frames.len() {
            assert_eq!(
                interleaved(&b.images(i, LoadLimits::default()).unwrap().0),
                interleaved(&a.images(i, LoadLimits::default()).unwrap().0)
            );
        }
    }
}

#[test]
fn topics_are_chosen_or_refused_with_the_reason() {
    let (_d, p) = bag("t.mcap", &Make::default());
    let only_left = BagOptions { right_topic: Some(String::new()), ..BagOptions::default() };
    let b = Bag::open(&p, &only_left).unwrap();
    assert!(!b.is_stereo());
    assert!(b.rig.is_none());
    let e = |o: BagOptions| Bag::open(&p, &o).unwrap_err().to_string();
    let m = e(BagOptions { left_topic: Some("/tf".into()), ..BagOptions::default() });
    assert!(m.contains("t.mcap: --left-topic /tf carries tf2_msgs/msg/TFMessage, not sensor_msgs/msg/Image"), "{m}");
    let m = e(BagOptions { left_topic: Some("/nope".into()), ..BagOptions::default() });
    assert!(
        m.contains(
            "no such topic (image topics: /stereo/left/image_rect/compressed, /stereo/right/image_rect/compressed)"
        ),
        "{m}"
    );
    let list: Vec<(&str, u64)> = b.topics.iter().map(|t| (t.topic.as_str(), t.count)).collect();
    assert!(list.contains(&("/stereo/left/image_rect/compressed", 3)) && list.contains(&("/tf_static", 1)), "{list:?}");
}

#[test]
fn bad_bags_are_one_line_errors() {
    let one_line = |m: &str| assert!(!m.contains('\n'), "{m}");
    // Truncated: cut in the middle of a chunk.
    let (_d, p) = bag("cut.mcap", &Make { frames: 8, ..Make::default() });
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let m = Bag::open(&p, &BagOptions::default()).unwrap_err().to_string();
    assert!(m.contains("cut.mcap: the bag is cut short"), "{m}");
    one_line(&m);
    // …and read up to the cut when damaged input is accepted.
    let b = Bag::open_with(&p, &BagOptions::default(), true).unwrap();
    assert!(
        !b.frames.is_empty() && b.frames.len() < 8 && b.notes.iter().any(|n| n.contains("cut short")),
        "{:?}",
        b.notes
    );
    // Not an MCAP file.
    std::fs::write(&p, b"hello world, not a bag").unwrap();
    assert!(Bag::open(&p, &BagOptions::default()).unwrap_err().to_string().contains("not an MCAP file"));
    // A chunk with a bad CRC: one byte of compressed data changed.
    let (_e, q) = bag("crc.mcap", &Make { raw: true, ..Make::default() });
    let mut bytes = std::fs::read(&q).unwrap();
    let at = bytes.windows(4).position(|w| w == b"zstd").unwrap() + 40;
    bytes[at] ^= 0x5a;
    std::fs::write(&q, &bytes).unwrap();
    let m = Bag::open(&q, &BagOptions::default()).unwrap_err().to_string();
    assert!(m.contains("crc.mcap: the chunk at byte") && m.contains("does not read"), "{m}");
    one_line(&m);
    // No camera info; a zero focal length.
    let (_f, r) = bag("noinfo.mcap", &Make { camera_info: false, ..Make::default() });
    let m = Bag::open(&r, &BagOptions::default()).unwrap_err().to_string();
    assert!(m.contains("no sensor_msgs/msg/CameraInfo for /stereo/left/image_rect/compressed"), "{m}");
    // Bayer data: said so when the frame is read.
    let (_h, t) = bag("bayer.mcap", &Make { raw: true, encoding: "bayer_rggb8", ..Make::default() });
    let b = Bag::open(&t, &BagOptions::default()).unwrap();
    let m = b.images(0, LoadLimits::default()).unwrap_err().to_string();
    assert!(
        m.contains(
            "bayer.mcap: /stereo/left/image_rect@1700000000.000000000: image encoding 'bayer_rggb8' is not supported"
        ),
        "{m}"
    );
    one_line(&m);
}

#[test]
fn a_zero_focal_length_is_refused() {
    // `focal` 0 means "the rig's"; -1 stands for a broken calibration.
    let (_d, p) = bag("f.mcap", &Make { focal: -1.0, ..Make::default() });
    let m = Bag::open(&p, &BagOptions::default()).unwrap_err().to_string();
    assert!(m.contains("has focal length fx -1"), "{m}");
}
