//! Nothing the user made is lost: a process killed (SIGKILL) in the middle of saving presets
//! over and over leaves the file on disk whole, either the old preset or the new one.

use std::path::{Path, PathBuf};
use std::time::Duration;

use cairn::{Overwrite, Preset};

fn preset_a() -> Preset {
    let mut p = Preset::default();
    p.itti.w_i = 0.25;
    p
}

fn preset_b() -> Preset {
    // A longer file than A, so a torn write could not pass for either.
    let mut p = Preset::default();
    p.itti.w_i = 0.75;
    p.masks = (0..40)
        .map(|i| cairn::preprocess::Region::Rect {
            x0: 0.0,
            y0: i as f32 / 100.0,
            x1: 0.5,
            y1: i as f32 / 100.0 + 0.01,
        })
        .collect();
    p
}

/// The child: saves A and B alternately to `$CAIRN_SAVE_LOOP` until killed.
#[test]
#[ignore = "run by saving_in_a_loop_and_killed_leaves_a_whole_preset"]
fn save_loop_child() {
    let Some(path) = std::env::var_os("CAIRN_SAVE_LOOP").map(PathBuf::from) else { return };
    let (a, b) = (preset_a(), preset_b());
    for i in 0u64.. {
        let p = if i % 2 == 0 { &a } else { &b };
        if let Err(e) = p.save(&path, Overwrite::Yes) {
            panic!("save failed: {e}");
        }
    }
}

/// True when the file holds B, false for A; anything else fails.
fn check_whole(path: &Path, round: u32) -> bool {
    let loaded = Preset::load(path);
    let Ok(p) = loaded else { panic!("round {round}: {} is not a whole preset: {loaded:?}", path.display()) };
    assert!(p == preset_a() || p == preset_b(), "round {round}: the file is neither the old nor the new preset");
    p == preset_b()
}

#[test]
fn saving_in_a_loop_and_killed_leaves_a_whole_preset() {
    let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
    let path = dir.path().join("tuned.ron");
    assert!(preset_a().save(&path, Overwrite::No).is_ok());
    let Ok(exe) = std::env::current_exe() else { panic!("the test binary") };
    let mut seen = [0u32; 2];
    for round in 0..24u32 {
        let child = std::process::Command::new(&exe)
            .args(["--exact", "save_loop_child", "--include-ignored", "--test-threads", "1"])
            .env("CAIRN_SAVE_LOOP", &path)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn();
        let Ok(mut child) = child else { panic!("spawn the saving child") };
        // Kill at a different point of the loop each round.
        std::thread::sleep(Duration::from_millis(30 + u64::from(round) * 7));
        assert!(child.kill().is_ok(), "SIGKILL the child");
        let _ = child.wait();
        seen[usize::from(check_whole(&path, round))] += 1;
    }
    // The child really was saving: the kills found both presets on disk.
    assert!(seen[0] > 0 && seen[1] > 0, "A {} times, B {} times", seen[0], seen[1]);
}
