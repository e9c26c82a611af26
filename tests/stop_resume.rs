//! A full disk or a stop loses nothing: a failed write stops the run with one line and keeps
//! every complete record (no torn line); SIGTERM/SIGINT finish the frame in hand and say how to
//! resume; `--resume` ends with the same output as an uninterrupted run.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn cairn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cairn"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs `script` (sh) in a private mount namespace where `mnt` is a fresh tmpfs of `kib` KiB:
/// a small disk that fills up. Needs root or unprivileged user namespaces.
fn with_small_disk(mnt: &Path, kib: u32, script: &str) -> Output {
    std::fs::create_dir_all(mnt).unwrap();
    let full = format!("mount -t tmpfs -o size={kib}k cairn-full-disk '{}' && {script}", mnt.display());
    let out = Command::new("unshare").args(["-rm", "sh", "-c", &full]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("mount:") && !err.contains("unshare:"), "cannot make a small disk here: {err}");
    out
}

/// The lines of a JSONL file; each must be a whole JSON object ending in a newline.
fn whole_lines(path: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.is_empty() || text.ends_with('\n'), "{}: ends in a torn line", path.display());
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{}: a torn line ({e})", path.display())))
        .collect()
}

/// The records without their timings (which differ from run to run).
fn without_timings(path: &Path) -> Vec<String> {
    whole_lines(path)
        .into_iter()
        .map(|mut v| {
            v.as_object_mut().unwrap().remove("timings_ms");
            v.to_string()
        })
        .collect()
}

#[test]
fn a_full_disk_stops_the_run_with_one_line_and_keeps_every_complete_record() {
    let dir = tempfile::tempdir().unwrap();
    let (mnt, keep) = (dir.path().join("disk"), dir.path().join("kept"));
    std::fs::create_dir_all(&keep).unwrap();
    let images = root().join("assets/demo/marsdata/images");
    let script = format!(
        // The paper's Itti preset: records the size the disk below was chosen for (the default's
        // outlines make each record several times larger).
        "'{exe}' run --preset itti --input '{images}' --out '{m}/x.jsonl'; echo $? > '{k}/rc'; cp '{m}'/* '{k}/'",
        exe = env!("CARGO_BIN_EXE_cairn"),
        images = images.display(),
        m = mnt.display(),
        k = keep.display()
    );
    let out = with_small_disk(&mnt, 8, &script);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(std::fs::read_to_string(keep.join("rc")).unwrap().trim(), "1", "{err}");
    let lines = whole_lines(&keep.join("x.jsonl.partial"));
    assert!(!lines.is_empty() && lines.len() < 4, "{} records kept\n{err}", lines.len());
    let stop = format!(
        "x.jsonl.partial: cannot write: No space left on device (os error 28); the run stopped at frame {}",
        lines.len()
    );
    let line = err.lines().find(|l| l.contains("cannot write")).unwrap_or_default();
    assert!(line.contains(&stop) && line.contains("--resume"), "{err}");
    assert_eq!(err.lines().filter(|l| l.contains("cannot write")).count(), 1, "one line, not one per frame: {err}");
    assert!(!keep.join("x.jsonl").exists(), "an incomplete run is never renamed into place");
    // The summary counts the frames that were recorded, none of them as failed.
    assert!(err.contains(&format!("cairn: {} of 4 frames done, 0 failed", lines.len())), "{err}");
}

#[test]
fn a_full_disk_for_the_maps_stops_before_the_frame_is_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let mnt = dir.path().join("disk");
    let out_jsonl = dir.path().join("m.jsonl");
    let images = root().join("assets/demo/marsdata/images");
    let script = format!(
        "'{exe}' run --input '{images}' --out '{o}' --save-maps '{m}/maps'",
        exe = env!("CARGO_BIN_EXE_cairn"),
        images = images.display(),
        o = out_jsonl.display(),
        m = mnt.display()
    );
    let out = with_small_disk(&mnt, 64, &script);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    let lines = whole_lines(&dir.path().join("m.jsonl.partial"));
    let line = err.lines().find(|l| l.contains("cannot write")).unwrap_or_default();
    assert!(line.contains("/maps/") && line.contains("No space left on device"), "{err}");
    assert!(line.contains(&format!("the run stopped at frame {}", lines.len())), "{} records\n{err}", lines.len());
    assert!(!err.contains("4 frames, 4 failed"), "{err}");
}

/// The child of the preset test: saves preset A, fills the disk, then tries to save B over it.
#[test]
#[ignore = "run by a_preset_saved_on_a_full_disk_leaves_the_old_file_whole"]
fn full_disk_preset_child() {
    let Some(dir) = std::env::var_os("CAIRN_FULL_DISK").map(PathBuf::from) else { return };
    let path = dir.join("tuned.ron");
    let mut a = cairn::Preset::default();
    a.itti.w_i = 0.25;
    a.save(&path, cairn::Overwrite::No).unwrap();
    // Fill what is left.
    let mut f = std::fs::File::create(dir.join("fill")).unwrap();
    let block = vec![0u8; 4096];
    while std::io::Write::write_all(&mut f, &block).is_ok() {}
    let mut b = a.clone();
    b.masks =
        (0..200).map(|i| cairn::preprocess::Region::Rect { x0: 0.0, y0: i as f32 / 400.0, x1: 0.5, y1: 0.5 }).collect();
    let e = b.save(&path, cairn::Overwrite::Yes).unwrap_err().to_string();
    assert!(e.contains("tuned.ron: cannot write: No space left on device"), "{e}");
    assert_eq!(cairn::Preset::load(&path).unwrap(), a, "the old preset is whole");
    let strays: Vec<_> = std::fs::read_dir(&dir).unwrap().filter_map(Result::ok).map(|e| e.file_name()).collect();
    assert_eq!(strays.len(), 2, "no temporary file left behind: {strays:?}");
    println!("full-disk preset child: ok");
}

#[test]
fn a_preset_saved_on_a_full_disk_leaves_the_old_file_whole() {
    let dir = tempfile::tempdir().unwrap();
    let mnt = dir.path().join("disk");
    let exe = std::env::current_exe().unwrap();
    let script = format!(
        "CAIRN_FULL_DISK='{m}' '{exe}' full_disk_preset_child --exact --ignored --nocapture",
        m = mnt.display(),
        exe = exe.display()
    );
    let out = with_small_disk(&mnt, 16, &script);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("full-disk preset child: ok"),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Starts a run and sends `signal` once `lines` records are in its `.partial`.
fn stopped_run(seq: &Path, out: &Path, signal: &str, lines: usize) -> (Output, usize) {
    let partial = PathBuf::from(format!("{}.partial", out.display()));
    let child = cairn()
        // One job, so the stop lands between single frames (with more, the frames in hand
        // finish together); the resumes run with the default jobs.
        .args(["run", "--match", "--jobs", "1", "--preset"])
        .arg(root().join("presets/faster_hazcam.ron"))
        .arg("--input")
        .arg(seq)
        .arg("--out")
        .arg(out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        let n = std::fs::read_to_string(&partial).map_or(0, |t| t.lines().count());
        if n >= lines || start.elapsed() > Duration::from_mins(2) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let kill = Command::new("kill").args(["-s", signal, &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let done = child.wait_with_output().unwrap();
    let n = whole_lines(&partial).len();
    (done, n)
}

#[test]
fn a_stopped_run_resumed_at_five_points_ends_as_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let seq = root().join("assets/demo/sequence");
    let preset = root().join("presets/faster_hazcam.ron");
    let whole = dir.path().join("whole.jsonl");
    let run = cairn()
        .args(["run", "--match", "--preset"])
        .arg(&preset)
        .arg("--input")
        .arg(&seq)
        .arg("--out")
        .arg(&whole)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let expected = without_timings(&whole);
    let frames = expected.len();
    assert!(frames >= 12, "{frames}");

    for (k, (signal, at)) in [("TERM", 1), ("INT", 3), ("TERM", 6), ("TERM", 9), ("INT", 13)].into_iter().enumerate() {
        let out = dir.path().join(format!("stop{k}.jsonl"));
        let (stopped, n) = stopped_run(&seq, &out, signal, at);
        let err = String::from_utf8_lossy(&stopped.stderr);
        let code = if signal == "TERM" { 143 } else { 130 };
        assert_eq!(stopped.status.code(), Some(code), "SIG{signal} at {at}: {err}");
        assert!(n >= at && n < frames, "stopped with {n} records");
        let said = format!("stopped by SIG{signal} after frame {}", n - 1);
        assert!(err.contains(&said) && err.contains("--resume"), "{err}");
        assert!(err.contains(&format!("stop{k}.jsonl.partial")), "{err}");
        // A crash in the middle of a write would leave a torn line: resume cuts it.
        if k == 2 {
            let partial = PathBuf::from(format!("{}.partial", out.display()));
            let mut text = std::fs::read(&partial).unwrap();
            text.extend_from_slice(b"{\"frame\": 99, \"ima");
            std::fs::write(&partial, text).unwrap();
        }
        let resumed = cairn()
            .args(["run", "--match", "--resume", "--preset"])
            .arg(&preset)
            .arg("--input")
            .arg(&seq)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&resumed.stderr);
        assert!(resumed.status.success(), "{err}");
        assert!(err.contains(&format!("{n} frames recorded, continuing at frame {n} of {frames}")), "{err}");
        assert_eq!(without_timings(&out), expected, "resumed after {n} frames: the output differs");
        // The summary counts the whole run, replayed frames included.
        let whole_summary = String::from_utf8_lossy(&run.stderr);
        let pick = |s: &str| {
            s.lines().find(|l| l.contains("frames,")).map(|l| l.split(", ").take(4).collect::<Vec<_>>().join(", "))
        };
        assert_eq!(pick(&err), pick(&whole_summary));
        let tracks = |s: &str| s.lines().find(|l| l.starts_with("cairn: tracks:")).map(str::to_string);
        assert_eq!(tracks(&err), tracks(&whole_summary), "the rebuilt tracker counts as the whole run's");
    }
}

#[test]
fn resume_refuses_a_partial_file_from_another_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.jsonl");
    std::fs::write(dir.path().join("o.jsonl.partial"), "{\"frame\":0,\"image\":\"elsewhere.png\",\"hazards\":[]}\n")
        .unwrap();
    let r = cairn()
        .args(["run", "--resume", "--input"])
        .arg(root().join("assets/demo/marsdata/images"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert!(err.contains("o.jsonl.partial:1: cannot resume: frame 0 is elsewhere.png there but"), "{err}");
    assert!(err.contains("the file is from another run"), "{err}");
    let r = cairn()
        .args(["run", "--resume", "--input"])
        .arg(root().join("assets/demo/marsdata/images"))
        .arg("--out")
        .arg(dir.path().join("none.jsonl"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("none.jsonl.partial: cannot resume: the file does not exist"), "{err}");
}
