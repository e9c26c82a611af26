//! The workbench driven by its widgets' labels (egui_kittest, headless: no display, no GPU).
#![cfg(feature = "gui")]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use cairn::Preset;
use cairn::gui::egui;
use cairn::gui::worker::Work;
use cairn::gui::{Settings, Workbench};
use egui::Key;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo")
}

fn mastcam() -> PathBuf {
    assets().join("marsdata/images/1044_1044MR0045730190204467E01_DXXX.jpg")
}

fn rudinac() -> Preset {
    let Ok(p) = Preset::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/rudinac.ron")) else {
        panic!("the bundled Rudinac preset loads")
    };
    p
}

/// A workbench on `path` with `preset` as the saved parameters.
fn harness(path: PathBuf, preset: Preset) -> Harness<'static, Workbench> {
    let settings = Settings { preset: None, saved: Some(preset), ..Settings::default() };
    let wb = Workbench::new(settings, Some(path), &assets().join("sequence"));
    Harness::builder().with_size([1500.0, 950.0]).build_ui_state(|ui, wb: &mut Workbench| wb.show(ui), wb)
}

/// Steps the UI until the worker has answered the newest request (a guard against a hang, not
/// a timing check).
fn settle(h: &mut Harness<'_, Workbench>) {
    let start = Instant::now();
    loop {
        h.step();
        if !h.state().is_computing() && h.state().shown().is_some() || h.state().error().is_some() {
            h.step();
            if !h.state().is_computing() {
                return;
            }
        }
        assert!(start.elapsed() < Duration::from_mins(2), "the worker did not answer within two minutes");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn generation(h: &Harness<'_, Workbench>) -> u64 {
    h.state().shown().map_or(0, |s| s.generation)
}

/// Moves a slider and waits for the answer to it.
fn slide(h: &mut Harness<'_, Workbench>, label: &str, value: f64) {
    let g = generation(h);
    h.get_by_role_and_label(egui::accesskit::Role::Slider, label).set_value_accesskit(value);
    settle(h);
    assert!(generation(h) > g, "a new answer landed after {label}");
}

#[test]
fn moving_a_weight_slider_changes_the_parameters_and_after_the_worker_the_map() {
    let mut h = harness(mastcam(), rudinac());
    settle(&mut h);
    let Some(before) = h.state().shown().map(|s| s.result.saliency.clone()) else { panic!("a first answer") };
    let g0 = generation(&h);
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "w_RG").set_value_accesskit(0.9);
    h.step();
    assert!((h.state().preset().rudinac.w_rg - 0.9).abs() < 1e-6, "the slider set the weight");
    settle(&mut h);
    let Some(s) = h.state().shown() else { panic!("an answer") };
    assert!(s.generation > g0, "a new answer landed");
    assert_eq!(s.work, Work::From(cairn::pipeline::Reentry::Combine), "a weight change only recombines");
    assert_ne!(s.result.saliency, before, "the final map changed with the weight");
}

#[test]
fn toggling_equalisation_recomputes_from_the_start_and_shows_the_equalised_input() {
    let mut p = rudinac();
    p.equalise = false;
    let mut h = harness(mastcam(), p);
    settle(&mut h);
    h.get_by_label("Equalise R, G, B").click();
    h.step();
    assert!(h.state().preset().equalise);
    settle(&mut h);
    let Some(s) = h.state().shown() else { panic!("an answer") };
    assert_eq!(s.work, Work::Full);
    assert!(s.equalised.is_some(), "the equalised input came with the answer");
    assert!(h.query_by_label("Equalised").is_some(), "its thumbnail is offered");
}

#[test]
fn undo_and_redo_walk_a_change_back_and_forth() {
    let mut h = harness(mastcam(), rudinac());
    settle(&mut h);
    let original = h.state().preset().clone();
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "w_BY").set_value_accesskit(0.1);
    h.step();
    h.step();
    assert_ne!(h.state().preset(), &original);
    assert!(h.query_by_label_contains("unsaved changes").is_some(), "the menu bar says there are unsaved changes");
    h.key_press_modifiers(egui::Modifiers::COMMAND, Key::Z);
    h.step();
    assert_eq!(h.state().preset(), &original, "Ctrl+Z undid the change");
    h.key_press_modifiers(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, Key::Z);
    h.step();
    assert!((h.state().preset().rudinac.w_by - 0.1).abs() < 1e-6, "Ctrl+Shift+Z redid it");
}

/// Chooses `item` in the File menu and types `path` into the window it opens.
fn file_menu_path(h: &mut Harness<'_, Workbench>, item: &str, path: &Path) {
    h.get_by_label("File").click();
    h.run_steps(3);
    h.get_by_label(item).click();
    h.run_steps(2);
    type_path(h, path);
}

/// Types `path` into the open path window.
fn type_path(h: &mut Harness<'_, Workbench>, path: &Path) {
    h.get_by_role_and_label(egui::accesskit::Role::TextInput, "Path").click();
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::TextInput, "Path").type_text(&path.display().to_string());
    h.run_steps(2);
}

fn save_as(h: &mut Harness<'_, Workbench>, path: &Path) {
    file_menu_path(h, "Save preset as…", path);
    h.get_by_label("Save").click();
    // A new window sizes itself on its first frame and shows on the next.
    h.run_steps(3);
}

#[test]
fn a_saved_preset_loads_back_equal_and_an_existing_file_is_only_replaced_when_asked() {
    let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
    let path = dir.path().join("tuned.ron");
    let mut h = harness(mastcam(), rudinac());
    settle(&mut h);
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "w_I").set_value_accesskit(0.7);
    h.step();
    save_as(&mut h, &path);
    assert!(h.state().preset_on_disk_equals(&path), "{}", h.state().messages().join("\n"));
    assert!(!h.state().is_dirty());
    assert!(h.query_by_label_contains("unsaved changes").is_none());

    // A second tuning saved over the same name: asked first, file untouched until Replace.
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "w_I").set_value_accesskit(0.2);
    h.step();
    let Ok(before) = std::fs::read_to_string(&path) else { panic!("saved") };
    let mut h2 = harness(mastcam(), h.state().preset().clone());
    settle(&mut h2);
    save_as(&mut h2, &path);
    assert!(h2.query_by_label("Replace").is_some(), "the user is asked before the file is replaced");
    assert_eq!(std::fs::read_to_string(&path).ok(), Some(before), "nothing written yet");
    h2.get_by_label("Replace").click();
    h2.step();
    h2.step();
    assert!(h2.state().preset_on_disk_equals(&path));
}

#[test]
fn an_exported_preset_runs_unchanged_in_the_headless_engine() {
    let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
    let path = dir.path().join("deploy.ron");
    let mut h = harness(mastcam(), rudinac());
    settle(&mut h);
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "w_RG").set_value_accesskit(0.6);
    h.step();
    file_menu_path(&mut h, "Export for deployment…", &path);
    h.get_by_label("Export").click();
    h.step();
    let Ok(text) = std::fs::read_to_string(&path) else { panic!("exported: {}", h.state().messages().join("\n")) };
    assert!(text.starts_with("// Exported by cairn"), "provenance first:\n{text}");
    assert!(text.contains("Tuned on: "), "{text}");
    assert!(h.state().preset_on_disk_equals(&path));

    let out = dir.path().join("run.jsonl");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_cairn"))
        .args(["run", "--preset"])
        .arg(&path)
        .arg("--input")
        .arg(mastcam())
        .arg("--out")
        .arg(&out)
        .output();
    let Ok(status) = status else { panic!("cairn runs") };
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    // The headless run finds the same blobs as the workbench showed.
    settle(&mut h);
    let Ok(jsonl) = std::fs::read_to_string(&out) else { panic!("jsonl written") };
    let Ok(record) = serde_json::from_str::<serde_json::Value>(jsonl.trim()) else { panic!("one JSON line: {jsonl}") };
    let Some(hazards) = record["hazards"].as_array() else { panic!("hazards listed: {jsonl}") };
    let Some(shown) = h.state().shown() else { panic!("an answer") };
    let from_cli: Vec<serde_json::Value> = hazards.iter().map(|h| h["bbox"].clone()).collect();
    let from_gui: Vec<serde_json::Value> = shown.result.hazards.iter().map(|h| serde_json::json!(h.bbox)).collect();
    assert!(!from_gui.is_empty(), "the Mastcam image has hazards");
    assert_eq!(from_cli, from_gui, "the same boxes headless and in the workbench");
}

#[test]
fn a_bad_file_shows_its_error_in_the_window() {
    let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
    let bad = dir.path().join("broken.png");
    assert!(std::fs::write(&bad, b"not a png at all").is_ok());
    let mut h = harness(bad.clone(), rudinac());
    settle(&mut h);
    let Some(e) = h.state().error().map(str::to_owned) else { panic!("an error is shown") };
    assert!(e.contains("broken.png"), "names the file: {e}");
    assert!(h.query_all_by_label_contains("broken.png").next().is_some(), "the error is on screen");

    let mut h = harness(dir.path().join("missing"), rudinac());
    h.step();
    assert!(h.query_all_by_label_contains("missing").next().is_some(), "a missing path is reported on screen");
}

#[test]
fn unsaved_parameters_survive_a_restart_through_the_persisted_settings() {
    let mut h = harness(mastcam(), rudinac());
    settle(&mut h);
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "w_RG").set_value_accesskit(0.25);
    h.step();
    let settings = h.state().settings();
    let Ok(text) = ron::to_string(&settings) else { panic!("settings serialise") };
    let Ok(back) = ron::from_str::<Settings>(&text) else { panic!("settings read back") };
    let wb = Workbench::new(back, None, &assets().join("sequence"));
    assert_eq!(wb.preset(), h.state().preset(), "the unsaved tuning is back");
    assert!(wb.is_dirty(), "and still marked unsaved");
}

#[test]
fn the_demo_sequence_plays_forward_with_tracks() {
    let settings = Settings::default();
    let wb = Workbench::new(settings, None, &assets().join("sequence"));
    let mut h = Harness::builder().with_size([1500.0, 950.0]).build_ui_state(|ui, wb: &mut Workbench| wb.show(ui), wb);
    settle(&mut h);
    assert!(
        h.state().preset_path().is_some_and(|p| p.ends_with("presets/faster_hazcam.ron")),
        "the demo opens under the hazard-camera preset: {:?}",
        h.state().preset_path()
    );
    assert!(h.state().shown().is_some_and(|s| s.result.disparity_source.is_some()), "stereo on the demo");
    for _ in 0..3 {
        h.key_press(Key::ArrowRight);
        settle(&mut h);
    }
    let Some(s) = h.state().shown() else { panic!("an answer") };
    assert_eq!(s.frame, 3);
    assert_eq!(s.tracks.from, 0, "stepping forward one frame at a time keeps tracking");
    assert_eq!(s.tracks.stats.frames, 4);
}

fn png(path: &Path, w: u32, h: u32) {
    let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 7 % 255) as u8, (y * 5 % 255) as u8, 90]));
    assert!(img.save(path).is_ok());
}

/// A two-frame stereo sequence of textured 96x64 pairs.
fn sequence(dir: &Path, rig: &str) {
    for side in ["left", "right"] {
        assert!(std::fs::create_dir_all(dir.join(side)).is_ok());
        for n in ["a.png", "b.png"] {
            png(&dir.join(side).join(n), 96, 64);
        }
    }
    assert!(std::fs::write(dir.join("rig.ron"), rig).is_ok());
}

const RIG: &str = "(width: 96, height: 64, fx: 80.0, fy: 80.0, cx: 47.5, cy: 31.5, baseline_m: 0.1)";

type Setup = fn(&Path) -> PathBuf;

/// Bad inputs opened in the workbench: each shows its error in the window, naming the file.
#[test]
fn every_bad_input_opened_in_the_workbench_shows_its_error_in_the_window() {
    let cases: Vec<(&str, Setup, &str)> = vec![
        (
            "empty file",
            |d| {
                assert!(std::fs::write(d.join("e.png"), b"").is_ok());
                d.join("e.png")
            },
            "e.png: not a readable image",
        ),
        (
            "text named .png",
            |d| {
                assert!(std::fs::write(d.join("x.png"), b"hello").is_ok());
                d.join("x.png")
            },
            "x.png: not a readable image",
        ),
        (
            "truncated JPEG",
            |d| {
                let img = image::RgbImage::from_fn(64, 64, |x, y| image::Rgb([x as u8, y as u8, 7]));
                assert!(img.save(d.join("full.jpg")).is_ok());
                let Ok(b) = std::fs::read(d.join("full.jpg")) else { panic!("written") };
                assert!(std::fs::write(d.join("t.jpg"), &b[..b.len() / 3]).is_ok());
                d.join("t.jpg")
            },
            "t.jpg: damaged image: damaged JPEG file",
        ),
        ("missing path", |d| d.join("nowhere"), "nowhere: cannot open input"),
        (
            "folder without images",
            |d| {
                assert!(std::fs::write(d.join("notes.txt"), b"x").is_ok());
                d.to_path_buf()
            },
            "no images",
        ),
        (
            "sequence without right/",
            |d| {
                sequence(d, RIG);
                assert!(std::fs::remove_dir_all(d.join("right")).is_ok());
                d.to_path_buf()
            },
            "right/",
        ),
        (
            "rig with zero focal length",
            |d| {
                sequence(d, "(width: 96, height: 64, fx: 0.0, fy: 80.0, cx: 47.5, cy: 31.5, baseline_m: 0.1)");
                d.to_path_buf()
            },
            "rig.ron",
        ),
        (
            "rig for another image size",
            |d| {
                sequence(d, "(width: 640, height: 480, fx: 80.0, fy: 80.0, cx: 47.5, cy: 31.5, baseline_m: 0.1)");
                d.to_path_buf()
            },
            "640x480",
        ),
        (
            "missing right image",
            |d| {
                sequence(d, RIG);
                assert!(std::fs::remove_file(d.join("right/a.png")).is_ok());
                d.to_path_buf()
            },
            "no right image",
        ),
        (
            "right image of another size",
            |d| {
                sequence(d, RIG);
                png(&d.join("right/a.png"), 90, 64);
                d.to_path_buf()
            },
            "the right image is 90x64",
        ),
        (
            "disparity map of the wrong size",
            |d| {
                sequence(d, RIG);
                assert!(std::fs::create_dir_all(d.join("disparity")).is_ok());
                let mut b = b"Pf\n10 10\n-1\n".to_vec();
                b.extend(std::iter::repeat_n(0u8, 400));
                assert!(std::fs::write(d.join("disparity/a.pfm"), b).is_ok());
                d.to_path_buf()
            },
            "a.pfm",
        ),
        (
            "poses with a bad number",
            |d| {
                sequence(d, RIG);
                assert!(std::fs::write(d.join("poses.csv"), "0,1,2,x,1,0,0,0\n").is_ok());
                d.to_path_buf()
            },
            "poses.csv:1",
        ),
    ];
    for (name, setup, says) in cases {
        let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
        let path = setup(dir.path());
        let settings = Settings { saved: Some(rudinac()), ..Settings::default() };
        let wb = Workbench::new(settings, Some(path), &assets().join("sequence"));
        let mut h =
            Harness::builder().with_size([1500.0, 950.0]).build_ui_state(|ui, wb: &mut Workbench| wb.show(ui), wb);
        settle(&mut h);
        let Some(e) = h.state().error().map(str::to_owned) else { panic!("{name}: no error shown") };
        eprintln!("{name} | {e}");
        assert!(e.contains(says), "{name}: {e:?} does not say {says:?}");
        assert!(!e.contains('\n'), "{name}: one line: {e:?}");
        assert!(h.query_all_by_label_contains(says).next().is_some(), "{name}: the error is on screen");
    }
}

#[test]
fn a_bad_frame_in_a_sequence_is_reported_and_the_next_frame_still_shows() {
    let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
    sequence(dir.path(), RIG);
    assert!(std::fs::write(dir.path().join("left/a.png"), b"broken").is_ok());
    let settings = Settings { saved: Some(rudinac()), ..Settings::default() };
    let wb = Workbench::new(settings, Some(dir.path().to_path_buf()), &assets().join("sequence"));
    let mut h = Harness::builder().with_size([1500.0, 950.0]).build_ui_state(|ui, wb: &mut Workbench| wb.show(ui), wb);
    settle(&mut h);
    assert!(h.state().error().is_some_and(|e| e.contains("a.png")));
    h.key_press(Key::ArrowRight);
    settle(&mut h);
    assert!(h.state().error().is_none(), "{:?}", h.state().error());
    assert_eq!(h.state().shown().map(|s| s.frame), Some(1));
}

#[test]
fn opening_a_preset_over_unsaved_changes_asks_first() {
    let mut h = harness(mastcam(), rudinac());
    settle(&mut h);
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "w_RG").set_value_accesskit(0.05);
    h.step();
    let tuned = h.state().preset().clone();
    file_menu_path(&mut h, "Open preset…", &Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/itti.ron"));
    h.get_by_label("Open").click();
    h.run_steps(3);
    assert!(h.query_by_label("Discard").is_some(), "asked before the tuning is dropped");
    assert_eq!(h.state().preset(), &tuned, "nothing dropped yet");
    h.get_by_label("Keep them").click();
    h.run_steps(2);
    assert_eq!(h.state().preset(), &tuned, "kept");
    assert!(h.query_by_label("Discard").is_none());
}

#[cfg(feature = "rerun")]
#[test]
fn send_to_rerun_logs_every_frame_of_the_sequence_under_the_current_preset() {
    let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
    let rrd = dir.path().join("sent.rrd");
    let wb = Workbench::new(Settings::default(), None, &assets().join("sequence"));
    let mut h = Harness::builder().with_size([1500.0, 950.0]).build_ui_state(|ui, wb: &mut Workbench| wb.show(ui), wb);
    settle(&mut h);
    h.get_by_role_and_label(egui::accesskit::Role::TextInput, "to").click();
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::TextInput, "to").type_text(&rrd.display().to_string());
    h.run_steps(2);
    h.get_by_label("Send to Rerun").click();
    let start = Instant::now();
    while !h.state().messages().iter().any(|m| m.contains("sent ")) {
        h.step();
        assert!(start.elapsed() < Duration::from_mins(3), "{:?}", h.state().messages());
        std::thread::sleep(Duration::from_millis(20));
    }
    let Some(m) = h.state().messages().iter().find(|m| m.contains("sent ")) else { panic!("reported") };
    assert!(m.contains("sent 16 frames") && m.contains("0 skipped"), "{m}");
    let Ok(meta) = std::fs::metadata(&rrd) else { panic!("the recording was written") };
    assert!(meta.len() > 10_000, "{} bytes", meta.len());
}

#[test]
fn a_batch_run_covers_the_sequence_and_scores_it_against_the_truth() {
    let wb = Workbench::new(Settings::default(), None, &assets().join("sequence"));
    let mut h = Harness::builder().with_size([1500.0, 950.0]).build_ui_state(|ui, wb: &mut Workbench| wb.show(ui), wb);
    settle(&mut h);
    h.get_by_label("Run over the sequence").click();
    let start = Instant::now();
    while h.query_by_label("Close the plot").is_none() {
        h.step();
        assert!(start.elapsed() < Duration::from_mins(3), "{:?}", h.state().messages());
        std::thread::sleep(Duration::from_millis(20));
    }
    let Some(m) = h.state().messages().iter().find(|m| m.starts_with("batch run")) else { panic!("reported") };
    assert!(m.contains("16 frames, 0 skipped"), "{m}");
    assert!(h.query_all_by_label_contains("mean object F1").next().is_some(), "scored against the truth");
}

#[test]
fn a_rectangle_drawn_on_the_image_becomes_a_mask_and_delete_removes_it() {
    let mut h = harness(mastcam(), rudinac());
    settle(&mut h);
    h.get_by_label("rectangle").click();
    h.run_steps(2);
    // The middle of the large view (between the 330 px left and 340 px right panels).
    let (a, b) = (egui::pos2(700.0, 450.0), egui::pos2(820.0, 560.0));
    h.hover_at(a);
    h.step();
    h.drag_at(a);
    h.step();
    for i in 1..=6 {
        h.hover_at(a + (b - a) * (i as f32 / 6.0));
        h.step();
    }
    h.drop_at(b);
    h.run_steps(2);
    let masks = h.state().preset().masks.clone();
    assert_eq!(masks.len(), 1, "one rectangle drawn");
    let cairn::preprocess::Region::Rect { x0, y0, x1, y1 } = masks[0] else { panic!("a rectangle") };
    assert!(x1 > x0 && y1 > y0 && (0.0..=1.0).contains(&x0) && (0.0..=1.0).contains(&y1), "{:?}", masks[0]);
    settle(&mut h);
    assert_eq!(h.state().shown().map(|s| s.work), Some(Work::Full), "a new mask recomputes from the start");
    h.key_press(Key::Delete);
    h.run_steps(2);
    assert!(h.state().preset().masks.is_empty(), "Delete removed the selected mask");
}

#[test]
fn parameters_the_engine_refuses_are_reported_in_the_window_and_the_worker_carries_on() {
    let mut h = harness(mastcam(), rudinac());
    settle(&mut h);
    // All three weights at zero: refused by the preset's own check.
    for w in ["w_I", "w_RG", "w_BY"] {
        h.get_by_role_and_label(egui::accesskit::Role::Slider, w).set_value_accesskit(0.0);
        h.step();
    }
    settle(&mut h);
    let Some(e) = h.state().error().map(str::to_owned) else { panic!("the refusal is shown") };
    assert!(e.starts_with("parameters: rudinac."), "{e}");
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "w_RG").set_value_accesskit(0.5);
    h.step();
    settle(&mut h);
    assert!(h.state().error().is_none(), "{:?}", h.state().error());
    assert!(h.state().shown().is_some());
}

#[test]
fn the_regions_picker_changes_where_candidates_come_from_and_recomputes_only_the_split() {
    let Ok(p) = Preset::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/mars_mastcam.ron")) else {
        panic!("the bundled Mastcam preset loads")
    };
    assert_eq!(p.instances.regions, cairn::segment::RegionSource::SaliencyFirst);
    let mut h = harness(mastcam(), p);
    settle(&mut h);
    let g0 = generation(&h);
    h.get_by_role_and_label(egui::accesskit::Role::ComboBox, "Regions").click();
    // The popup opens on the frame after the click.
    h.step();
    h.step();
    h.get_by_label("both").click();
    h.step();
    assert_eq!(h.state().preset().instances.regions, cairn::segment::RegionSource::Both);
    settle(&mut h);
    let Some(s) = h.state().shown() else { panic!("an answer") };
    assert!(s.generation > g0, "a new answer landed");
    assert_eq!(s.work, Work::From(cairn::pipeline::Reentry::Instances), "the contrast maps are kept");
}

#[test]
fn a_score_cut_change_sends_only_the_instance_map_and_a_weight_change_the_maps_it_redid() {
    let Ok(p) = Preset::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/mars_mastcam.ron")) else {
        panic!("the bundled Mastcam preset loads")
    };
    let mut h = harness(mastcam(), p);
    settle(&mut h);
    let Some(s) = h.state().shown() else { panic!("an answer") };
    assert_eq!(s.work, Work::Full);
    assert!(s.all_maps && s.saliency.is_some() && s.binary.is_some() && s.contrast.is_some() && s.instances.is_some());
    let histogram = s.histogram.clone();
    assert!(histogram.is_some(), "a full run sends the saliency map's histogram");

    // The score cut redoes no map but the kept candidates' colours.
    slide(&mut h, "score cut", 0.7);
    let Some(s) = h.state().shown() else { panic!("an answer") };
    assert_eq!(s.work, Work::From(cairn::pipeline::Reentry::Score));
    assert!(s.instances.is_some(), "the instance map is made again");
    assert!(!s.all_maps && s.saliency.is_none() && s.binary.is_none() && s.contrast.is_none(), "nothing else is");
    assert_eq!(s.histogram, histogram, "the histogram shown stands");

    // A weight redoes the saliency and binary maps and the candidates, not the contrast.
    slide(&mut h, "w_I", 0.5);
    let Some(s) = h.state().shown() else { panic!("an answer") };
    assert_eq!(s.work, Work::From(cairn::pipeline::Reentry::Combine));
    assert!(s.saliency.is_some() && s.binary.is_some() && s.instances.is_some());
    assert!(s.contrast.is_none(), "the contrast maps are kept");
}

#[test]
fn a_hazard_change_on_a_stereo_frame_keeps_the_disparity_height_and_exclusion_previews_shown() {
    // The demo sequence opens under faster_hazcam.ron: stereo, the ground stage on.
    let wb = Workbench::new(Settings::default(), None, &assets().join("sequence"));
    let mut h = Harness::builder().with_size([1500.0, 950.0]).build_ui_state(|ui, wb: &mut Workbench| wb.show(ui), wb);
    settle(&mut h);
    let Some(s) = h.state().shown() else { panic!("an answer") };
    assert_eq!(s.work, Work::Full);
    assert!(s.disparity.is_some() && s.height.is_some() && s.excluded.is_some(), "a full run sends every map");
    slide(&mut h, "height ratio", 0.6);
    let Some(s) = h.state().shown() else { panic!("an answer") };
    assert_eq!(s.work, Work::From(cairn::pipeline::Reentry::Localise));
    assert!(s.disparity.is_none() && s.height.is_none() && s.excluded.is_none(), "no stage behind them ran");
    // The previews made before stand: their thumbnails are still offered.
    h.get_by_label("Disparity");
    h.get_by_label("Height");
}
