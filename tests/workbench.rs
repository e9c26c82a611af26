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

/// Types `path` into the open path window.
fn type_path(h: &mut Harness<'_, Workbench>, path: &Path) {
    h.get_by_role_and_label(egui::accesskit::Role::TextInput, "Path").click();
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::TextInput, "Path").type_text(&path.display().to_string());
    h.run_steps(2);
}

fn save_as(h: &mut Harness<'_, Workbench>, path: &Path) {
    h.get_by_label("File").click();
    h.run_steps(3);
    h.get_by_label("Save preset as…").click();
    h.run_steps(2);
    type_path(h, path);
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
    h.get_by_label("File").click();
    h.run_steps(3);
    h.get_by_label("Export for deployment…").click();
    h.run_steps(2);
    type_path(&mut h, &path);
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
