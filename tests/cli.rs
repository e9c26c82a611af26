//! The command-line contract: `cairn run` output format, maps, bad frames, `bench` lines, `eval`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::case_sensitive_file_extension_comparisons)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn cairn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cairn"))
}

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/marsdata")
}

fn first_image() -> PathBuf {
    let mut v: Vec<_> = std::fs::read_dir(assets().join("images")).unwrap().map(|e| e.unwrap().path()).collect();
    v.sort();
    v[0].clone()
}

#[test]
fn run_writes_one_json_line_per_frame_and_the_maps() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("h.jsonl");
    let maps = dir.path().join("maps");
    let st = cairn()
        .args(["run", "--input"])
        .arg(assets().join("images"))
        .arg("--out")
        .arg(&out)
        .arg("--save-maps")
        .arg(&maps)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{stderr}");
    assert!(stderr.contains("4 frames, 0 failed"), "{stderr}");
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 4);
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(l["frame"], i);
        assert_eq!((l["width"].as_u64(), l["height"].as_u64()), (Some(560), Some(500)));
        let image = l["image"].as_str().unwrap();
        assert!(image.ends_with(".jpg"));
        let hazards = l["hazards"].as_array().unwrap();
        assert!(!hazards.is_empty(), "no hazard in {image}");
        for h in hazards {
            let b: Vec<u64> = h["bbox"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
            let c: Vec<f64> = h["centre_px"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            assert!(c[0] >= b[0] as f64 && c[0] <= (b[0] + b[2]) as f64);
            assert!(c[1] >= b[1] as f64 && c[1] <= (b[1] + b[3]) as f64);
            assert!(h["area_px"].as_u64().unwrap() <= b[2] * b[3]);
            let s = h["saliency"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&s));
        }
        assert!(l["timings_ms"].as_object().unwrap().contains_key("saliency_features"));
        let stem = image.trim_end_matches(".jpg");
        for kind in ["saliency", "binary"] {
            let p = maps.join(format!("{stem}_{kind}.png"));
            let img = image::open(&p).unwrap();
            assert_eq!((img.width(), img.height()), (560, 500), "{}", p.display());
        }
        let bin = image::open(maps.join(format!("{stem}_binary.png"))).unwrap().to_luma8();
        assert!(bin.pixels().all(|p| p.0[0] == 0 || p.0[0] == 255));
    }
    assert!(!dir.path().join("h.jsonl.partial").exists());
}

#[test]
fn a_bad_frame_is_reported_skipped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(first_image(), dir.path().join("a.jpg")).unwrap();
    std::fs::write(dir.path().join("b.png"), b"this is not a PNG").unwrap();
    std::fs::copy(first_image(), dir.path().join("c.jpg")).unwrap();
    let out = dir.path().join("h.jsonl");
    let st = cairn().args(["run", "--input"]).arg(dir.path()).arg("--out").arg(&out).output().unwrap();
    let stderr = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success());
    let bad: Vec<&str> = stderr.lines().filter(|l| l.contains("b.png")).collect();
    assert_eq!(bad.len(), 1, "{stderr}");
    assert!(bad[0].contains("not a readable image"), "{stderr}");
    assert!(stderr.contains("3 frames, 1 failed"), "{stderr}");
    let text = std::fs::read_to_string(&out).unwrap();
    let frames: Vec<String> = text
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["image"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(frames, ["a.jpg", "c.jpg"]);
}

#[test]
fn a_bad_preset_is_one_line_naming_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.ron");
    std::fs::write(&p, "(\n  rudinac: (w_rg: -1.0),\n)\n").unwrap();
    let st = cairn().args(["run", "--input"]).arg(first_image()).arg("--preset").arg(&p).output().unwrap();
    assert!(!st.status.success());
    let stderr = String::from_utf8_lossy(&st.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("bad.ron:2:13: rudinac weight w_rg must be a finite number >= 0"), "{stderr}");
}

#[test]
fn bench_prints_peer_compatible_stage_lines() {
    let st = cairn().args(["bench", "--runs", "2", "--warmup", "0", "--input"]).arg(first_image()).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let stdout = String::from_utf8_lossy(&st.stdout);
    let lines: Vec<serde_json::Value> = stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let stages: Vec<&str> = lines.iter().map(|l| l["stage"].as_str().unwrap()).collect();
    for want in [
        "equalize_rgb",
        "saliency_sr_w64",
        "saliency_sr_full",
        "saliency_rudinac_w64",
        "otsu_u8",
        "connected_components",
        "detect_total",
    ] {
        assert!(stages.contains(&want), "missing {want} in {stages:?}");
    }
    for l in &lines {
        assert_eq!(l["type"], "stage");
        assert_eq!(l["harness"], "cairn");
        assert_eq!((l["width"].as_u64(), l["height"].as_u64(), l["threads"].as_u64()), (Some(560), Some(500), Some(1)));
        assert!(l["median_ms"].as_f64().unwrap() >= 0.0);
    }
}

#[test]
fn eval_scores_saved_maps_and_ends_with_the_summary_line() {
    let dir = tempfile::tempdir().unwrap();
    let maps = dir.path().join("maps");
    let st =
        cairn().args(["run", "--input"]).arg(assets().join("images")).arg("--save-maps").arg(&maps).output().unwrap();
    assert!(st.status.success());
    let st =
        cairn().args(["eval", "--truth"]).arg(assets().join("masks")).arg("--predictions").arg(&maps).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let stdout = String::from_utf8_lossy(&st.stdout);
    let last = stdout.lines().last().unwrap();
    assert!(last.starts_with("F1_obj="), "{last}");
    let fields: Vec<(&str, f64)> = last
        .split_whitespace()
        .map(|kv| {
            let (k, v) = kv.split_once('=').unwrap();
            (k, v.parse().unwrap())
        })
        .collect();
    let keys: Vec<&str> = fields.iter().map(|(k, _)| *k).collect();
    assert_eq!(keys, ["F1_obj", "F1_pix", "AUC", "FP_img"]);
    for (k, v) in &fields[..3] {
        assert!(*v > 0.0 && *v <= 1.0, "{k}={v}");
    }
}

#[test]
fn tune_refuses_to_overwrite_an_existing_preset() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mine.ron");
    std::fs::write(&out, "(model: Itti)\n").unwrap();
    let st = cairn()
        .args(["tune", "--images"])
        .arg(assets().join("images"))
        .arg("--truth")
        .arg(assets().join("masks"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!st.status.success());
    let stderr = String::from_utf8_lossy(&st.stderr);
    assert!(stderr.contains("mine.ron: exists"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "(model: Itti)\n");
}

#[test]
fn study_scores_every_model_on_the_bundled_images() {
    let st = cairn()
        .args(["study", "--images"])
        .arg(assets().join("images"))
        .arg("--truth")
        .arg(assets().join("masks"))
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let stdout = String::from_utf8_lossy(&st.stdout);
    let rows: Vec<&str> = stdout.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| configuration")).collect();
    // 6 variants with and without equalisation, and the whole-image reference.
    assert_eq!(rows.len(), 13, "{stdout}");
    for r in &rows[..12] {
        let f1: f64 = r.split('|').nth(2).unwrap().trim().parse().unwrap();
        assert!((0.0..=1.0).contains(&f1), "{r}");
    }
}

#[test]
fn the_bundled_demo_and_presets_work_from_any_folder_without_the_build_tree() {
    // CAIRN_DATA_DIR makes the binary unpack its built-in copy, as an installed one does.
    let data = tempfile::tempdir().unwrap();
    let cwd = tempfile::tempdir().unwrap();
    let dir = data.path().join("bundle");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cairn"))
        .arg("demo")
        .current_dir(cwd.path())
        .env("CAIRN_DATA_DIR", &dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains(&format!("{}", dir.join("assets/demo/sequence").display())), "{err}");
    assert!(dir.join("presets/faster_hazcam.ron").is_file() && dir.join(".cairn-bundle").is_file());
    assert!(cwd.path().join("cairn-demo/sequence.jsonl").is_file());
    // A bundled preset by name, from a folder that has no presets/.
    let img = dir.join("assets/demo/marsdata/images");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cairn"))
        .args(["run", "--preset", "mars_mastcam", "--input"])
        .arg(&img)
        .current_dir(cwd.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cairn"))
        .args(["run", "--preset", "no_such_preset", "--input"])
        .arg(&img)
        .current_dir(cwd.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no_such_preset: cannot read") && err.contains("(bundled presets: bumblebee_xb3_1280, default,"),
        "{err}"
    );
}

#[test]
fn two_jobs_give_the_same_output_as_one() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let runs = [
        (root.join("assets/demo/sequence"), Some(root.join("presets/faster_hazcam.ron"))),
        (root.join("assets/demo/marsdata/images"), None),
    ];
    for (k, (input, preset)) in runs.iter().enumerate() {
        let mut outs = Vec::new();
        for jobs in ["1", "2"] {
            let out = dir.path().join(format!("{k}-{jobs}.jsonl"));
            let mut cmd = cairn();
            cmd.args(["run", "--match", "--jobs", jobs, "--input"]).arg(input).arg("--out").arg(&out);
            if let Some(p) = preset {
                cmd.arg("--preset").arg(p);
            }
            let r = cmd.output().unwrap();
            assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
            let lines: Vec<serde_json::Value> = std::fs::read_to_string(&out)
                .unwrap()
                .lines()
                .map(|l| {
                    let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                    v.as_object_mut().unwrap().remove("timings_ms");
                    v
                })
                .collect();
            outs.push(lines);
        }
        assert!(!outs[0].is_empty());
        assert_eq!(outs[0], outs[1], "{}: --jobs 2 differs from --jobs 1", input.display());
    }
}

/// The bundled bag (the demo sequence's first four frames as a ROS 2 bag) gives the folder's
/// hazards, and `--mcap-out` writes every frame's messages on the bag's timeline.
#[test]
fn the_bundled_bag_gives_the_sequence_hazards_and_an_mcap_out() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let preset = root.join("presets/faster_hazcam.ron");
    let folder = dir.path().join("folder.jsonl");
    let st = cairn()
        .args(["run", "--match", "--jobs", "1", "--input"])
        .arg(root.join("assets/demo/sequence"))
        .arg("--preset")
        .arg(&preset)
        .arg("--out")
        .arg(&folder)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let (bag_out, mcap_out) = (dir.path().join("bag.jsonl"), dir.path().join("results.mcap"));
    let st = cairn()
        .args(["run", "--jobs", "2", "--input"])
        .arg(root.join("assets/demo/drive.mcap"))
        .arg("--preset")
        .arg(&preset)
        .arg("--out")
        .arg(&bag_out)
        .arg("--mcap-out")
        .arg(&mcap_out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let strip = |line: &str| {
        let mut v: serde_json::Value = serde_json::from_str(line).unwrap();
        let o = v.as_object_mut().unwrap();
        o.remove("timings_ms");
        o.remove("image");
        v
    };
    let want: Vec<_> = std::fs::read_to_string(&folder).unwrap().lines().take(4).map(strip).collect();
    let got: Vec<_> = std::fs::read_to_string(&bag_out).unwrap().lines().map(strip).collect();
    assert_eq!(got, want);
    let bytes = std::fs::read(&mcap_out).unwrap();
    let mut per_topic = std::collections::BTreeMap::<String, Vec<u64>>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        per_topic.entry(m.channel.topic.clone()).or_default().push(m.log_time);
    }
    let stamps: Vec<u64> = (0..4).map(|i| 1_700_000_000_000_000_000 + i * 100_000_000).collect();
    for topic in cairn::output::mcap::TOPICS {
        let n = if topic == "/cairn/tf" { 2 } else { 1 };
        let want: Vec<u64> = stamps.iter().flat_map(|&t| std::iter::repeat_n(t, n)).collect();
        assert_eq!(per_topic.get(topic), Some(&want), "{topic}");
    }
}

/// `--left-only` detects from the left camera alone (the right images are not read) and places
/// the hazards on the ground under the rover through the rig's mount; the demo's rocks are
/// still found and placed within a few percent of their range. An input with one camera is
/// refused in one line.
#[test]
fn left_only_detects_from_one_camera_and_places_on_the_mounts_ground() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let seq = root.join("assets/demo/sequence");
    let out = dir.path().join("l.jsonl");
    let r = cairn()
        .args(["run", "--left-only", "--jobs", "1", "--preset"])
        .arg(root.join("presets/faster_hazcam.ron"))
        .arg("--input")
        .arg(&seq)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let mut kept = 0;
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert!(v.get("disparity_source").is_none_or(serde_json::Value::is_null), "{line}");
        for h in v["hazards"].as_array().unwrap().iter().filter(|h| h["status"] == "kept") {
            assert_eq!(h["depth_source"], "ground_plane", "{h}");
            assert!(h["range_m"].as_f64().unwrap() < 5.5, "{h}");
            kept += 1;
        }
    }
    assert!(kept > 100, "{kept} hazards kept");
    let e = cairn()
        .args(["eval", "--input"])
        .arg(&seq)
        .arg("--hazards")
        .arg(&out)
        .arg("--preset")
        .arg(root.join("presets/faster_hazcam.ron"))
        .output()
        .unwrap();
    let summary = String::from_utf8_lossy(&e.stdout);
    let last = summary.lines().last().unwrap_or_default();
    let field = |k: &str| -> f64 {
        last.split_whitespace().find_map(|t| t.strip_prefix(k)).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)
    };
    // Measured: P 0.987, R 0.886, mean position error 2.4 % of range (stereo: 0.99 / 0.91 / 1.9 %).
    assert!(field("P=") >= 0.95 && field("R=") >= 0.75 && field("rel_loc_err=") <= 0.05, "{last}");
    let r = cairn().args(["run", "--left-only", "--input"]).arg(assets().join("images")).output().unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success() && err.contains("--left-only reads the left images of a stereo sequence folder or pair; this input has one camera already"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

/// Without `--preset` a run takes the built-in default (`presets/default.ron`: the instance stage
/// and its score), which finds most of the demo's rocks from the left image alone; the paper's
/// pipeline it replaced found a quarter of them (README, *The default preset*).
#[test]
fn the_built_in_default_finds_most_of_the_demo_rocks_from_the_left_image() {
    let dir = tempfile::tempdir().unwrap();
    let seq = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/sequence");
    let field = |last: &str, k: &str| -> f64 {
        last.split_whitespace().find_map(|t| t.strip_prefix(k)).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)
    };
    let score = |preset: Option<&str>| -> (f64, f64) {
        let out = dir.path().join(format!("{}.jsonl", preset.unwrap_or("builtin")));
        let mut cmd = cairn();
        cmd.args(["run", "--left-only", "--jobs", "1", "--input"]).arg(&seq).arg("--out").arg(&out);
        if let Some(p) = preset {
            cmd.args(["--preset", p]);
        }
        let r = cmd.output().unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let e = cairn().args(["eval", "--input"]).arg(&seq).arg("--hazards").arg(&out).output().unwrap();
        let summary = String::from_utf8_lossy(&e.stdout);
        let last = summary.lines().last().unwrap_or_default().to_string();
        (field(&last, "P="), field(&last, "R="))
    };
    // Measured: P 0.939, R 0.703; the paper's pipeline, the default before, P 0.860, R 0.246.
    let (p, r) = score(None);
    assert!(p >= 0.9 && r >= 0.65, "built-in default: P {p} R {r}");
    let (p_named, r_named) = score(Some("default"));
    assert_eq!((p_named, r_named), (p, r), "the bundled default.ron is the built-in default");
}
