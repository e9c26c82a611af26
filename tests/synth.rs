//! `cairn synth`: the rendered truth agrees with the geometry, is deterministic, and the detector
//! scores well on an easy generated sequence end to end.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::cast_possible_truncation, clippy::cast_sign_loss)]

use std::path::Path;
use std::process::Command;

fn cairn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cairn"))
}

fn synth(out: &Path, extra: &[&str]) {
    let st = cairn().args(["synth", "--out"]).arg(out).args(extra).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
}

fn truth(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("truth/truth.json")).unwrap()).unwrap()
}

#[test]
fn truth_disparity_boxes_and_masks_agree_with_the_geometry() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), &["--frames", "2", "--width", "320", "--height", "240", "--seed", "5"]);
    let rig = cairn::stereo::Rig::load(&dir.path().join("rig.ron")).unwrap();
    let t = truth(dir.path());
    let rocks: std::collections::HashMap<u64, &serde_json::Value> =
        t["rocks"].as_array().unwrap().iter().map(|r| (r["id"].as_u64().unwrap(), r)).collect();
    let mut checked = 0;
    for f in t["frames"].as_array().unwrap() {
        let stem = f["image"].as_str().unwrap().trim_end_matches(".png");
        let disp = cairn::stereo::DisparityMap::load(
            &dir.path().join(format!("disparity/{stem}.png")),
            cairn::image::LoadLimits::default(),
        )
        .unwrap();
        let ids = image::open(dir.path().join(format!("truth/{stem}_ids.png"))).unwrap().into_luma16();
        for v in f["rocks"].as_array().unwrap() {
            let id = v["id"].as_u64().unwrap() as u16;
            let b: Vec<u32> = v["bbox"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as u32).collect();
            let (mut n, mut zs) = (0, Vec::new());
            for (x, y, p) in ids.enumerate_pixels() {
                if p.0[0] != id {
                    continue;
                }
                n += 1;
                assert!(
                    x >= b[0] && x < b[0] + b[2] && y >= b[1] && y < b[1] + b[3],
                    "rock {id} pixel outside its box"
                );
                if let Some(d) = disp.get(x as usize, y as usize) {
                    zs.push(rig.fx * rig.baseline_m / f64::from(d));
                }
            }
            assert_eq!(n, v["visible_px"].as_u64().unwrap(), "rock {id}");
            if n < 30 {
                continue;
            }
            // Z from the exact disparity sits on the rock: within a diameter of its centroid.
            zs.sort_by(f64::total_cmp);
            let z = zs[zs.len() / 2];
            let c = v["centroid_cam_m"][2].as_f64().unwrap();
            let dia = rocks[&u64::from(id)]["diameter_m"].as_f64().unwrap();
            assert!((z - c).abs() < dia, "rock {id}: Z {z} from disparity vs centroid {c} (diameter {dia})");
            let range = v["range_m"].as_f64().unwrap();
            let cc: Vec<f64> = v["centroid_cam_m"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            assert!((range - (cc[0] * cc[0] + cc[1] * cc[1] + cc[2] * cc[2]).sqrt()).abs() < 1e-3, "written to 0.1 mm");
            checked += 1;
        }
    }
    assert!(checked >= 5, "only {checked} rocks large enough to check");
}

#[test]
fn the_same_seed_gives_the_same_bytes_and_another_seed_does_not() {
    let (a, b, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let args = ["--frames", "2", "--width", "160", "--height", "120", "--preset-scene", "sandy"];
    synth(a.path(), &args);
    synth(b.path(), &args);
    synth(c.path(), &[&args[..], &["--seed", "2"]].concat());
    for rel in [
        "rig.ron",
        "poses.csv",
        "left/0001.png",
        "right/0000.png",
        "disparity/0001.png",
        "truth/0000_ids.png",
        "truth/truth.json",
    ] {
        assert_eq!(std::fs::read(a.path().join(rel)).unwrap(), std::fs::read(b.path().join(rel)).unwrap(), "{rel}");
    }
    assert_ne!(
        std::fs::read(a.path().join("left/0000.png")).unwrap(),
        std::fs::read(c.path().join("left/0000.png")).unwrap()
    );
    // A second run into the same folder is refused: nothing is overwritten unasked.
    let st = cairn().args(["synth", "--out"]).arg(a.path()).args(args).output().unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("already holds a sequence"));
}

#[test]
fn on_an_easy_sequence_the_default_preset_finds_and_places_the_rocks() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("sparse.ron");
    // Few, dark rocks on light sand: the high-contrast case.
    std::fs::write(&scene, "(rock_k: 0.03, min_diameter_m: 0.15, max_diameter_m: 0.8, rock_rgb: (0.12, 0.08, 0.07))")
        .unwrap();
    let seq = dir.path().join("seq");
    synth(&seq, &["--frames", "6", "--seed", "3", "--scene", scene.to_str().unwrap()]);
    let out = dir.path().join("h.jsonl");
    // The hazard-camera preset: the default with the sky and horizon masked.
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/faster_hazcam.ron");
    let st = cairn()
        .args(["run", "--match", "--input"])
        .arg(&seq)
        .arg("--preset")
        .arg(&preset)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let st = cairn().args(["eval", "--input"]).arg(&seq).arg("--hazards").arg(&out).output().unwrap();
    let stdout = String::from_utf8_lossy(&st.stdout);
    assert!(st.status.success(), "{stdout}{}", String::from_utf8_lossy(&st.stderr));
    let last = stdout.lines().last().unwrap();
    let field = |k: &str| -> f64 {
        last.split_whitespace().find_map(|kv| kv.strip_prefix(&format!("{k}="))).unwrap().parse().unwrap()
    };
    // Generous bounds (the note has the real numbers).
    assert!(field("R") >= 0.35, "{stdout}");
    assert!(field("P") >= 0.5, "{stdout}");
    assert!(field("rel_loc_err") <= 0.10, "{stdout}");
    assert!(field("FP_frame") <= 2.0, "{stdout}");
    // Static rocks seen from a smoothly moving rover keep their tracks.
    assert!(field("IDSW") <= 1.0, "{stdout}");
    assert!(field("MOTA") > 0.0 && field("IDF1") > 0.2, "{stdout}");
}

#[test]
fn cairn_demo_runs_and_scores_the_bundled_demo_headless() {
    let dir = tempfile::tempdir().unwrap();
    let st = cairn().arg("demo").current_dir(dir.path()).output().unwrap();
    let stderr = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{stderr}");
    assert!(stderr.contains("16 frames, 0 failed") && stderr.contains("against the truth: detection P="), "{stderr}");
    for f in ["cairn-demo/sequence.jsonl", "cairn-demo/mastcam.jsonl", "cairn-demo/sequence_maps/0000_boxes.png"] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    let first = std::fs::read_to_string(dir.path().join("cairn-demo/sequence.jsonl")).unwrap();
    let rec: serde_json::Value = serde_json::from_str(first.lines().next().unwrap()).unwrap();
    assert_eq!(rec["disparity_source"], "sgm_roi", "the demo matches the pairs itself");
}

fn demo_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo")
}

fn stat(text: &str, key: &str) -> f64 {
    text.split_whitespace()
        .find_map(|w| w.strip_prefix(&format!("{key}=")))
        .map_or(f64::NAN, |v| v.trim_end_matches(',').parse().unwrap_or(f64::NAN))
}

#[test]
fn the_demo_prints_the_figures_the_readme_shows() {
    // README, Set-up: "detection P=0.99 R=0.91 F1=0.95" on the sequence under faster_hazcam.ron.
    let dir = tempfile::tempdir().unwrap();
    let st = cairn().arg("demo").current_dir(dir.path()).output().unwrap();
    let stderr = String::from_utf8_lossy(&st.stderr);
    let line = stderr.lines().find(|l| l.contains("against the truth")).unwrap_or_default();
    for (key, readme) in [("P", 0.99), ("R", 0.91), ("F1", 0.95)] {
        let v = stat(line, key);
        assert!((v - readme).abs() <= 0.015, "{key}={v}, README says {readme}: {line}");
    }
    assert!(stderr.contains("4 frames, 0 failed, 90 hazards"), "{stderr}");
}

#[test]
fn the_hazard_camera_preset_boxes_rocks_one_each_with_outlines_and_an_instance_map() {
    let dir = tempfile::tempdir().unwrap();
    let seq = demo_dir().join("sequence");
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/faster_hazcam.ron");
    let out = dir.path().join("run.jsonl");
    let maps = dir.path().join("maps");
    let st = cairn()
        .args(["run", "--input"])
        .arg(&seq)
        .arg("--preset")
        .arg(&preset)
        .arg("--out")
        .arg(&out)
        .arg("--save-maps")
        .arg(&maps)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let rec: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    let hz = &rec["hazards"][0];
    assert!(hz["outline"].as_array().is_some_and(|o| o.len() >= 3), "{hz}");
    assert!(hz["score"].as_f64().is_some_and(|s| (0.0..=1.0).contains(&s)), "{hz}");
    assert!(rec["timings_ms"]["instances_split"].is_number(), "{rec}");
    // The ground stage found the rig's ground (2 m below a camera tilted 22°) and measured the
    // hazards on it.
    let g = &rec["ground"];
    assert_eq!(g["status"], "fitted", "{g}");
    assert!(g["camera_height_m"].as_f64().is_some_and(|v| (v - 2.0).abs() < 0.1), "{g}");
    assert!(g["tilt_deg"].as_f64().is_some_and(|v| (v - 22.0).abs() < 1.0), "{g}");
    assert!(g["residual_rms_m"].as_f64().is_some_and(|v| v < 0.05), "{g}");
    let placed: Vec<&serde_json::Value> = rec["hazards"]
        .as_array()
        .map(|a| a.iter().filter(|h| h["status"] == "kept" && h["depth_source"] != "ground_plane").collect())
        .unwrap_or_default();
    assert!(!placed.is_empty() && placed.iter().all(|h| h["height_source"] == "measured"), "{rec}");
    assert!(maps.join("0000_height.png").is_file());
    // The id map names each hazard's pixels by its JSONL number + 1.
    let ids = cairn::eval::truth::IdImage::load(&maps.join("0000_instances.png")).unwrap();
    let [x, y, w, h] = [0, 1, 2, 3].map(|i| hz["bbox"][i].as_u64().unwrap() as usize);
    let inside = (y..y + h)
        .flat_map(|yy| (x..x + w).map(move |xx| (xx, yy)))
        .filter(|&(xx, yy)| ids.get(xx, yy) == Some(1))
        .count();
    assert_eq!(inside as u64, hz["area_px"].as_u64().unwrap());

    let ev = cairn()
        .args(["eval", "--input"])
        .arg(&seq)
        .arg("--hazards")
        .arg(&out)
        .arg("--preset")
        .arg(&preset)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&ev.stdout);
    assert!(ev.status.success(), "{stdout}");
    let last = stdout.lines().last().unwrap_or_default();
    // Before the instance stage: P 0.85, R 0.30 on this sequence.
    assert!(stat(last, "R") >= 0.6 && stat(last, "P") >= 0.65, "{stdout}");
    assert!(stdout.contains("boxes holding more than one rock:") && stdout.contains("median"), "{stdout}");
    assert!(stdout.contains("% measured)"), "{stdout}");
}

#[test]
fn tune_learns_a_candidate_score_from_a_sequence_and_cross_checks_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("learnt.ron");
    let tune = |flags: &[&str], out: &Path| {
        cairn()
            .arg("tune")
            .args(flags)
            .arg("--input")
            .arg(demo_dir().join("sequence"))
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    let st = tune(&["--score", "--cross-check"], &out);
    let stdout = String::from_utf8_lossy(&st.stdout);
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    // Both held-back halves are scored, candidate by candidate.
    let rows: Vec<&str> = stdout.lines().filter(|l| l.contains("half | the other")).collect();
    assert_eq!(rows.len(), 2, "{stdout}");
    for r in rows {
        let f1: f64 = r.split('|').map(str::trim).rfind(|c| !c.is_empty()).unwrap().parse().unwrap();
        assert!(f1 > 0.6, "{r}");
    }
    let p = cairn::Preset::load(&out).unwrap();
    assert!(p.instances.enabled && p.instances.score.as_ref().is_some_and(|m| !m.stumps.is_empty()));
    // With no boosting rounds the score is the logistic regression alone.
    let plain = dir.path().join("plain.ron");
    let st = tune(&["--score", "--boost-rounds", "0"], &plain);
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let p = cairn::Preset::load(&plain).unwrap();
    assert!(p.instances.score.as_ref().is_some_and(|m| m.stumps.is_empty() && !m.weights.is_empty()));
    // It never overwrites without --force.
    let again = tune(&["--score"], &out);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists"));
}
