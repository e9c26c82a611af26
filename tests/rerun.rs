//! The Rerun recording of a run on the bundled demo, read back with Rerun's own decoder.
#![cfg(feature = "rerun")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

#[test]
fn a_recording_of_the_demo_holds_every_entity_on_the_frame_timeline() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("demo.rrd");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let st = Command::new(env!("CARGO_BIN_EXE_cairn"))
        .args(["run", "--match", "--input"])
        .arg(root.join("assets/demo/sequence"))
        .arg("--preset")
        .arg(root.join("presets/faster_hazcam.ron"))
        .arg("--rrd")
        .arg(&rrd)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{stderr}");
    assert!(stderr.contains("Rerun recording of 16 frames written to"), "{stderr}");

    let file = std::io::BufReader::new(std::fs::File::open(&rrd).unwrap());
    let msgs = re_log_encoding::Decoder::<re_log_types::LogMsg>::decode_eager(file).unwrap();
    // Entity path → archetypes logged there; and the frames seen on the `frame` timeline.
    let mut entities: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut frames: BTreeSet<i64> = BTreeSet::new();
    for msg in msgs {
        let re_log_types::LogMsg::ArrowMsg(store, arrow) = msg.unwrap() else { continue };
        if store.kind() != re_log_types::StoreKind::Recording {
            continue; // the blueprint
        }
        let chunk = re_chunk::Chunk::from_arrow_msg(&arrow).unwrap();
        let archetypes = entities.entry(chunk.entity_path().to_string()).or_default();
        for d in chunk.component_descriptors() {
            if let Some(a) = &d.archetype {
                archetypes.insert(a.short_name().to_string());
            }
        }
        for (name, col) in chunk.timelines() {
            if *name == "frame" {
                frames.extend(col.times_raw().iter().copied());
            }
        }
    }
    for (path, archetype) in [
        ("/world/camera", "Transform3D"),
        ("/world/camera/image", "Pinhole"),
        ("/world/camera/image", "Image"),
        ("/world/camera/image/blobs", "Boxes2D"),
        ("/world/camera/image/depth", "DepthImage"),
        ("/world/hazards", "Ellipsoids3D"),
        ("/world/trails", "LineStrips3D"),
        ("/world/rover", "Transform3D"),
        ("/world/rover_path", "LineStrips3D"),
        ("/maps/saliency", "Image"),
        ("/maps/binary", "Image"),
    ] {
        assert!(entities.get(path).is_some_and(|a| a.contains(archetype)), "no {archetype} at {path}: {entities:?}");
    }
    assert_eq!(frames, (0..16).collect::<BTreeSet<i64>>());
}
