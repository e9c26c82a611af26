//! Memory over a long run: a generated 1000-frame stereo sequence through the same loop as
//! `cairn run` (matching, tracking, JSONL written frame by frame), with the resident and peak
//! memory of the process sampled along the way. Memory must stay flat: the peak after the last
//! frame should equal the peak after the first few. Linux only (/proc/self/status).
//! Then an archive-sized folder: 100 000 images (hard links to one small frame,
//! CAIRN_ARCHIVE_IMAGES=N for another count) listed and started, with the time to list it,
//! the time to the first frame and memory along the run.
//! `cargo bench --bench memory` (CAIRN_MEMORY_FRAMES=N for another length).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use cairn::batch::run_source;
use cairn::input::frames::FrameSource;
use cairn::output::{FrameRecord, JsonlWriter};
use cairn::synth::{ImageFormat, SynthParams, write_sequence};
use cairn::{Overwrite, Preset};

/// (resident, peak) in MiB, from /proc/self/status.
fn memory_mib() -> (f64, f64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |k: &str| -> f64 {
        status
            .lines()
            .find_map(|l| l.strip_prefix(k))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse::<f64>().ok())
            .map_or(f64::NAN, |kib| kib / 1024.0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

fn main() {
    sequence();
    archive();
}

/// A folder of `n` images, listed and run: listing and first-frame times, memory on the way.
fn archive() {
    let n: usize = std::env::var("CAIRN_ARCHIVE_IMAGES").ok().and_then(|v| v.parse().ok()).unwrap_or(100_000);
    let dir = std::env::temp_dir().join(format!("cairn-archive-{n}"));
    let one = dir.join("frame_0000000.png");
    if !dir.join(format!("frame_{:07}.png", n - 1)).is_file() {
        eprintln!("making a folder of {n} images in {} …", dir.display());
        std::fs::create_dir_all(&dir).unwrap();
        image::RgbImage::from_fn(64, 48, |x, y| image::Rgb([(x * 4) as u8, (y * 5) as u8, ((x * y) % 251) as u8]))
            .save(&one)
            .unwrap();
        // A file system allows some tens of thousands of links to one file: a fresh original
        // every 50 000.
        for i in 1..n {
            let p = dir.join(format!("frame_{i:07}.png"));
            let original = dir.join(format!("frame_{:07}.png", i / 50_000 * 50_000));
            if p.exists() {
                continue;
            }
            if original == p {
                std::fs::copy(&one, &p).unwrap();
            } else {
                std::fs::hard_link(&original, &p).unwrap();
            }
        }
    }
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    let t = std::time::Instant::now();
    let source = FrameSource::open(&dir).unwrap();
    let listed = t.elapsed().as_secs_f64();
    let preset = Preset::default();
    let out = std::env::temp_dir().join(format!("cairn-archive-{n}.jsonl"));
    let mut writer = JsonlWriter::create(&out).unwrap();
    // CAIRN_ARCHIVE_FRAMES: stop after that many frames (all by default).
    let stop_after: usize = std::env::var("CAIRN_ARCHIVE_FRAMES").ok().and_then(|v| v.parse().ok()).unwrap_or(n);
    let marks = [1, 1000, stop_after / 4, stop_after / 2, 3 * stop_after / 4, stop_after];
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mut on_frame = |f: &cairn::input::frames::Frame, r: &cairn::FrameResult, _: &cairn::track::Tracker| {
        writer.write(&FrameRecord::new(f.index, &f.name, r))?;
        if f.index == 0 {
            println!(
                "{{\"bench\":\"archive_start\",\"images\":{n},\"list_s\":{listed:.3},\"first_frame_s\":{:.3}}}",
                t.elapsed().as_secs_f64()
            );
        }
        if marks.contains(&(f.index + 1)) {
            let (rss, peak) = memory_mib();
            println!(
                "{{\"bench\":\"archive_memory\",\"frames_done\":{},\"rss_mib\":{rss:.1},\"peak_mib\":{peak:.1}}}",
                f.index + 1
            );
        }
        if f.index + 1 >= stop_after {
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        Ok(())
    };
    let opts = cairn::batch::RunOptions { cancel: Some(&stop), ..cairn::batch::RunOptions::default() };
    let sum = run_source(&source, &preset, &opts, &mut on_frame, &mut |n| eprintln!("cairn: {n}"));
    writer.finish().unwrap();
    println!(
        "{{\"bench\":\"archive_summary\",\"frames\":{},\"failed\":{},\"seconds\":{:.1}}}",
        sum.done, sum.failed, sum.seconds
    );
}

fn sequence() {
    let frames: usize = std::env::var("CAIRN_MEMORY_FRAMES").ok().and_then(|v| v.parse().ok()).unwrap_or(1000);
    let dir = std::env::temp_dir().join(format!("cairn-memory-{frames}"));
    if !dir.join("rig.ron").is_file() {
        eprintln!("generating a {frames}-frame sequence in {} …", dir.display());
        let p = SynthParams { frames, width: 512, height: 384, format: ImageFormat::Jpeg, ..SynthParams::default() };
        write_sequence(&p, &dir, Overwrite::Yes, |_| {}).unwrap();
    }
    // Generating the sequence is not what is measured: reset the peak (Linux: "5" clears VmHWM).
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    let (rss0, peak0) = memory_mib();
    println!("{{\"bench\":\"memory\",\"frames_done\":0,\"rss_mib\":{rss0:.1},\"peak_mib\":{peak0:.1}}}");
    let mut source = FrameSource::open(&dir).unwrap();
    source.match_pairs();
    let preset = Preset::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/faster_hazcam.ron")).unwrap();
    let out = std::env::temp_dir().join(format!("cairn-memory-{frames}.jsonl"));
    let mut writer = JsonlWriter::create(&out).unwrap();
    let marks = [1, 10, frames / 4, frames / 2, 3 * frames / 4, frames];
    let mut on_frame = |f: &cairn::input::frames::Frame, r: &cairn::FrameResult, _: &cairn::track::Tracker| {
        writer.write(&FrameRecord::new(f.index, &f.name, r))?;
        if marks.contains(&(f.index + 1)) {
            let (rss, peak) = memory_mib();
            println!(
                "{{\"bench\":\"memory\",\"frames_done\":{},\"rss_mib\":{rss:.1},\"peak_mib\":{peak:.1}}}",
                f.index + 1
            );
        }
        Ok(())
    };
    let opts = cairn::batch::RunOptions::default();
    let sum = run_source(&source, &preset, &opts, &mut on_frame, &mut |n| eprintln!("cairn: {n}"));
    writer.finish().unwrap();
    println!(
        "{{\"bench\":\"memory_summary\",\"frames\":{},\"failed\":{},\"hazards\":{},\"seconds\":{:.1}}}",
        sum.done, sum.failed, sum.hazards, sum.seconds
    );
}
