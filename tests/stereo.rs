//! Stereo through the command line, on a constructed pair whose answer is known: a textured wall
//! at disparity 10 px and a red textured rock in front of it at 30 px.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::cast_possible_truncation, clippy::cast_sign_loss)]

use std::path::Path;
use std::process::Command;

const W: u32 = 320;
const H: u32 = 240;
const FX: f64 = 300.0;
const BASELINE: f64 = 0.2;
/// The rock's box in the left image.
const ROCK: [u32; 4] = [140, 100, 40, 40];
const ROCK_D: u32 = 30;
const WALL_D: u32 = 10;

fn cairn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cairn"))
}

fn noise(x: u32, y: u32, seed: u32) -> f32 {
    let v = (x.wrapping_mul(2_654_435_761) ^ y.wrapping_mul(40_503) ^ seed).wrapping_mul(2_246_822_519);
    ((v >> 13) % 1000) as f32 / 1000.0
}

fn in_rock(x: u32, y: u32) -> bool {
    let [rx, ry, rw, rh] = ROCK;
    (rx..rx + rw).contains(&x) && (ry..ry + rh).contains(&y)
}

/// Left sees wall texture at u and rock texture at u; right sees each `d` px to the left.
fn pixel(u: u32, y: u32, rock: bool) -> image::Rgb<u8> {
    if rock {
        let n = noise(u + 1000, y, 7);
        image::Rgb([(140.0 + 80.0 * n) as u8, (50.0 + 40.0 * n) as u8, (40.0 + 30.0 * n) as u8])
    } else {
        let n = noise(u + 1000, y, 3);
        let g = (110.0 + 60.0 * n) as u8;
        image::Rgb([g, g.saturating_sub(10), g.saturating_sub(25)])
    }
}

fn write_pair(left: &Path, right: &Path) {
    let l = image::RgbImage::from_fn(W, H, |x, y| pixel(x, y, in_rock(x, y)));
    let r = image::RgbImage::from_fn(W, H, |x, y| {
        if in_rock(x + ROCK_D, y) { pixel(x + ROCK_D, y, true) } else { pixel(x + WALL_D, y, false) }
    });
    l.save(left).unwrap();
    r.save(right).unwrap();
}

const RIG: &str = "(width: 320, height: 240, fx: 300.0, fy: 300.0, cx: 159.5, cy: 119.5, baseline_m: 0.2,
    mount: (height_m: 1.0, tilt_deg: 0.0))";

/// A sequence folder of `n` identical frames, with poses 1 m apart along world x.
fn sequence(root: &Path, n: usize) {
    std::fs::create_dir_all(root.join("left")).unwrap();
    std::fs::create_dir_all(root.join("right")).unwrap();
    std::fs::write(root.join("rig.ron"), RIG).unwrap();
    let mut poses = vec!["frame,x,y,z,qw,qx,qy,qz".to_string()];
    for i in 0..n {
        let name = format!("f{i:03}.png");
        write_pair(&root.join("left").join(&name), &root.join("right").join(&name));
        poses.push(format!("{i},{i}.0,0,0,1,0,0,0"));
    }
    let poses = poses.join("\n") + "\n";
    std::fs::write(root.join("poses.csv"), poses).unwrap();
}

fn run(args: &[&std::ffi::OsStr]) -> (bool, String, Vec<serde_json::Value>, tempfile::TempDir) {
    let out_dir = tempfile::tempdir().unwrap();
    let out = out_dir.path().join("h.jsonl");
    let st = cairn().arg("run").args(args).arg("--out").arg(&out).output().unwrap();
    let stderr = String::from_utf8_lossy(&st.stderr).into_owned();
    let lines = std::fs::read_to_string(&out)
        .map(|t| t.lines().map(|l| serde_json::from_str(l).unwrap()).collect())
        .unwrap_or_default();
    (st.status.success(), stderr, lines, out_dir)
}

/// The hazard whose box holds the rock's centre.
fn rock_hazard(frame: &serde_json::Value) -> &serde_json::Value {
    let [rx, ry, rw, rh] = ROCK;
    let (cx, cy) = (f64::from(rx + rw / 2), f64::from(ry + rh / 2));
    frame["hazards"]
        .as_array()
        .unwrap()
        .iter()
        .find(|h| {
            let b: Vec<f64> = h["bbox"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            b[0] <= cx && cx <= b[0] + b[2] && b[1] <= cy && cy <= b[1] + b[3] && b[2] < 80.0
        })
        .unwrap_or_else(|| panic!("no hazard on the rock: {frame}"))
}

#[test]
fn a_stereo_sequence_places_the_rock_at_its_range_size_and_world_position() {
    let dir = tempfile::tempdir().unwrap();
    sequence(dir.path(), 2);
    let (ok, stderr, lines, _keep) = run(&["--input".as_ref(), dir.path().as_os_str()]);
    assert!(ok, "{stderr}");
    assert!(stderr.contains("2 frames, 0 failed"), "{stderr}");
    assert_eq!(lines.len(), 2);
    let z = FX * BASELINE / f64::from(ROCK_D); // 2 m to the rock's face
    for (i, frame) in lines.iter().enumerate() {
        assert_eq!(frame["disparity_source"], "sgm_roi");
        assert!(frame["matched_px"].as_u64().unwrap() < u64::from(W * H) / 2, "ROI matched too much");
        let h = rock_hazard(frame);
        assert_eq!(h["depth_source"], "centre");
        assert!((h["disparity_px"].as_f64().unwrap() - f64::from(ROCK_D)).abs() < 0.25, "{h}");
        let cam: Vec<f64> = h["position_cam_m"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let range = h["range_m"].as_f64().unwrap();
        // The centre lies behind the face by (√3/4)·D along the ray: between Z and Z + D/2.
        let d = h["diameter_m"].as_f64().unwrap();
        let box_w = f64::from(rock_hazard(frame)["bbox"][2].as_u64().unwrap() as u32);
        assert!((d - box_w * z / FX).abs() < 0.01, "diameter {d}");
        // Saliency boxes grow past the rock's edge (Itti's coarse scales); at most double here.
        assert!((40.0 * z / FX..2.0 * 40.0 * z / FX).contains(&d), "diameter {d} for a 40 px rock at {z} m");
        assert!(cam[2] > z && cam[2] < z + d / 2.0 + 0.01, "{cam:?}");
        assert!((range - (cam[0] * cam[0] + cam[1] * cam[1] + cam[2] * cam[2]).sqrt()).abs() < 0.01);
        assert!((h["height_m"].as_f64().unwrap() - 0.5 * d).abs() < 0.002);
        assert_eq!(h["status"], "kept");
        // Level camera 1 m up, rover i m along world x: world = (i + Z, −X, 1 − Y).
        let wp: Vec<f64> = h["position_world_m"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let want = [i as f64 + cam[2], -cam[0], 1.0 - cam[1]];
        for k in 0..3 {
            assert!((wp[k] - want[k]).abs() < 0.002, "frame {i}: world {wp:?}, want {want:?}");
        }
    }
}

#[test]
fn a_single_pair_runs_with_left_right_and_rig_and_full_mode_matches_everything() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r, rig) = (dir.path().join("l.png"), dir.path().join("r.png"), dir.path().join("rig.ron"));
    write_pair(&l, &r);
    std::fs::write(&rig, RIG).unwrap();
    let preset = dir.path().join("full.ron");
    std::fs::write(&preset, "(stereo: (mode: Full))").unwrap();
    let maps = dir.path().join("maps");
    let (ok, stderr, lines, _keep) = run(&[
        "--left".as_ref(),
        l.as_os_str(),
        "--right".as_ref(),
        r.as_os_str(),
        "--rig".as_ref(),
        rig.as_os_str(),
        "--preset".as_ref(),
        preset.as_os_str(),
        "--save-maps".as_ref(),
        maps.as_os_str(),
    ]);
    assert!(ok, "{stderr}");
    assert_eq!(lines[0]["disparity_source"], "sgm_full");
    assert_eq!(lines[0]["matched_px"], W * H);
    assert!(rock_hazard(&lines[0])["position_world_m"].is_null(), "no pose, no world position");
    let disp = maps.join("l_disparity.png");
    let img = image::open(&disp).unwrap().into_luma16();
    // 1/256 px: the wall at 10 px reads 2560 (right of the rock, away from edges and shadows).
    let v = img.get_pixel(250, 60).0[0];
    assert!((f64::from(v) / 256.0 - f64::from(WALL_D)).abs() < 0.25, "{v}");
    assert!(maps.join("l_boxes.png").is_file());
}

#[test]
fn a_missing_right_image_fails_that_frame_only_and_names_it() {
    let dir = tempfile::tempdir().unwrap();
    sequence(dir.path(), 3);
    let gone = dir.path().join("right/f001.png");
    std::fs::remove_file(&gone).unwrap();
    let (ok, stderr, lines, _keep) = run(&["--input".as_ref(), dir.path().as_os_str()]);
    assert!(!ok);
    assert!(
        stderr.contains("skipped frame 1") && stderr.contains(&format!("no right image {}", gone.display())),
        "{stderr}"
    );
    assert_eq!(lines.len(), 2, "the other frames are processed");
    assert!(stderr.contains("3 frames, 1 failed"), "{stderr}");
}

#[test]
fn a_rig_that_does_not_fit_the_images_and_a_wrong_sized_disparity_are_frame_errors() {
    let dir = tempfile::tempdir().unwrap();
    sequence(dir.path(), 2);
    std::fs::write(dir.path().join("rig.ron"), RIG.replace("width: 320", "width: 640")).unwrap();
    let (ok, stderr, _, _keep) = run(&["--input".as_ref(), dir.path().as_os_str()]);
    assert!(!ok);
    assert!(stderr.contains("the rig is for 640x240 images but this frame is 320x240"), "{stderr}");

    std::fs::write(dir.path().join("rig.ron"), RIG).unwrap();
    std::fs::create_dir(dir.path().join("disparity")).unwrap();
    // Frame 0 gets a good precomputed map (all 12 px), frame 1 one of the wrong size.
    let mut pfm = format!("Pf\n{W} {H}\n-1\n").into_bytes();
    for _ in 0..W * H {
        pfm.extend_from_slice(&12.0f32.to_le_bytes());
    }
    std::fs::write(dir.path().join("disparity/f000.pfm"), &pfm).unwrap();
    std::fs::write(dir.path().join("disparity/f001.pfm"), b"Pf\n4 4\n-1\n").unwrap();
    let (ok, stderr, lines, _keep) = run(&["--input".as_ref(), dir.path().as_os_str()]);
    assert!(!ok);
    assert!(stderr.contains("f001.pfm"), "{stderr}");
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0]["disparity_source"], "precomputed");
    assert_eq!(rock_hazard(&lines[0])["disparity_px"], 12.0);
}

#[test]
fn malformed_poses_and_rigs_stop_the_run_with_the_place() {
    let dir = tempfile::tempdir().unwrap();
    sequence(dir.path(), 1);
    std::fs::write(dir.path().join("poses.csv"), "frame,x,y,z,qw,qx,qy,qz\n0,1,2,3,1,0.5,0,0\n").unwrap();
    let (ok, stderr, _, _keep) = run(&["--input".as_ref(), dir.path().as_os_str()]);
    assert!(!ok);
    assert!(stderr.contains("poses.csv:2:1: quaternion"), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    std::fs::remove_file(dir.path().join("poses.csv")).unwrap();
    std::fs::write(dir.path().join("rig.ron"), RIG.replace("baseline_m: 0.2", "baseline_m: -0.2")).unwrap();
    let (ok, stderr, _, _keep) = run(&["--input".as_ref(), dir.path().as_os_str()]);
    assert!(!ok);
    assert!(
        stderr.contains("rig.ron:1:") && stderr.contains("baseline_m must be a positive number, got -0.2"),
        "{stderr}"
    );
}

#[test]
fn cairn_disparity_writes_a_pfm_and_scores_it_against_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = (dir.path().join("l.png"), dir.path().join("r.png"));
    write_pair(&l, &r);
    // The truth: the rock at 30 px, the wall at 10 px.
    let mut truth = format!("Pf\n{W} {H}\n-1\n").into_bytes();
    for y in (0..H).rev() {
        for x in 0..W {
            let d = if in_rock(x, y) { ROCK_D } else { WALL_D } as f32;
            truth.extend_from_slice(&d.to_le_bytes());
        }
    }
    let truth_path = dir.path().join("truth.pfm");
    std::fs::write(&truth_path, truth).unwrap();
    let out = dir.path().join("d.pfm");
    let st = cairn()
        .args(["disparity", "--left"])
        .arg(&l)
        .arg("--right")
        .arg(&r)
        .arg("--out")
        .arg(&out)
        .args(["--max-disparity", "48", "--truth"])
        .arg(&truth_path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{stderr}");
    let score: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    // The 47-px strip at the left edge and the occluded band beside the rock are left invalid,
    // which counts as bad: about 17 % of the frame. Everything matched is within 1 px.
    assert!(score["bad2_pct"].as_f64().unwrap() < 22.0, "{score}");
    assert!(score["mae_px"].as_f64().unwrap() < 0.1, "{score}");
    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.starts_with(format!("Pf\n{W} {H}\n-1.0\n").as_bytes()));
    let bad = cairn()
        .args(["disparity", "--left"])
        .arg(&l)
        .arg("--right")
        .arg(&r)
        .arg("--out")
        .arg(&out)
        .args(["--max-disparity", "50"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("--max-disparity 50: num_disparities must be a multiple of 16")
    );
}

#[test]
fn bench_with_a_right_image_times_the_stereo_stages() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = (dir.path().join("pair_left.png"), dir.path().join("pair_right.png"));
    write_pair(&l, &r);
    // The folder form pairs X_left with X_right by name.
    let st = cairn()
        .args(["bench", "--runs", "1", "--warmup", "0", "--only", "grey,disparity,frame,points", "--input"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let stdout = String::from_utf8_lossy(&st.stdout);
    let lines: Vec<serde_json::Value> = stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let stages: Vec<&str> = lines.iter().map(|l| l["stage"].as_str().unwrap()).collect();
    for want in
        ["grey_pair", "disparity_sgbm3way_b5", "disparity_sgm_roi", "points3d", "frame_total", "frame_total_default"]
    {
        assert!(stages.contains(&want), "missing {want} in {stages:?}");
    }
    let ft = lines.iter().find(|l| l["stage"] == "frame_total").unwrap();
    assert_eq!(ft["input"], "pair_left");
    assert!(ft["params"]["boxes"].as_u64().unwrap() >= 1, "{ft}");
}

#[test]
fn a_mono_image_with_a_pds_label_gets_ground_plane_positions() {
    let dir = tempfile::tempdir().unwrap();
    // A level camera 2 m up looking along rover x (MSL frame: z down), f = 100 px, 101×101 px,
    // and a dark rock on light ground standing in the lower half.
    let label = "PDS_VERSION_ID = PDS3
GROUP = GEOMETRIC_CAMERA_MODEL_PARMS
  MODEL_TYPE = CAHVOR
  MODEL_COMPONENT_1 = (0.0,0.0,-2.0)
  MODEL_COMPONENT_2 = (1.0,0.0,0.0)
  MODEL_COMPONENT_3 = (50.0,100.0,0.0)
  MODEL_COMPONENT_4 = (50.0,0.0,100.0)
  MODEL_COMPONENT_5 = (1.0,0.0,0.0)
  MODEL_COMPONENT_6 = (0.0,0.0,0.0)
  REFERENCE_COORD_SYSTEM_NAME = \"ROVER_NAV_FRAME\"
END_GROUP = GEOMETRIC_CAMERA_MODEL_PARMS
GROUP = ROVER_COORD_SYSTEM_PARMS
  ORIGIN_OFFSET_VECTOR = (10.0,0.0,0.0)
  ORIGIN_ROTATION_QUATERNION = (1.0,0.0,0.0,0.0)
END_GROUP = ROVER_COORD_SYSTEM_PARMS
OBJECT = IMAGE
  LINES = 101
  LINE_SAMPLES = 101
END_OBJECT = IMAGE
END
";
    std::fs::write(dir.path().join("navcam_frame_1.LBL"), label).unwrap();
    let img = image::RgbImage::from_fn(101, 101, |x, y| {
        let n = (noise(x, y, 5) * 20.0) as u8;
        if (40..61).contains(&x) && (70..91).contains(&y) {
            image::Rgb([60 + n, 40, 30])
        } else {
            image::Rgb([190 + n / 2, 150, 110])
        }
    });
    img.save(dir.path().join("navcam_frame_0.png")).unwrap();
    let (ok, stderr, lines, _keep) = run(&["--input".as_ref(), dir.path().as_os_str()]);
    assert!(ok, "{stderr}");
    let h = lines[0]["hazards"]
        .as_array()
        .unwrap()
        .iter()
        .find(|h| h["depth_source"] == "ground_plane" && h["bbox"][1].as_u64().unwrap() > 50)
        .unwrap_or_else(|| panic!("no ground-plane hazard: {}", lines[0]));
    // The box's bottom row at v ≈ 90 looks 40 px below the axis: ground 5 m ahead, give or
    // take the box's margin; world x = 10 m (the pose) + that.
    let wp: Vec<f64> = h["position_world_m"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!((14.0..17.5).contains(&wp[0]), "{h}");
    assert!(wp[1].abs() < 0.5 && wp[2] > 0.0, "{h}");
    // A label for another image size is that frame's error.
    std::fs::write(dir.path().join("navcam_frame_1.LBL"), label.replace("LINES = 101", "LINES = 256")).unwrap();
    let (ok, stderr, _, _keep) = run(&["--input".as_ref(), dir.path().as_os_str()]);
    assert!(!ok && stderr.contains("the label's camera model is for 101x256 images"), "{stderr}");
}
