//! `cairn run`: the detector over an image or a folder, JSONL out, maps on request.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::Context;
use cairn::batch::{Notice, RecordedFrame, RunOptions, Summary, run_source};
use cairn::hazard::{DepthSource, Hazard, HazardStatus};
use cairn::image::LoadLimits;
use cairn::input::bag::{Bag, BagOptions, is_bag_path};
use cairn::input::frames::{Frame, FrameSource};
use cairn::input::sequence::is_stereo_sequence;
use cairn::output::mcap::McapWriter;
use cairn::output::{
    FrameRecord, JsonlWriter, save_binary_png, save_height_png, save_instances_png, save_map_png, save_overlay_png,
};
use cairn::{FrameResult, Preset};
use clap::Args;

/// Arguments of `cairn run`.
#[derive(Args, Debug)]
#[allow(clippy::struct_excessive_bools)] // command-line switches
pub struct RunArgs {
    /// Preset file (RON); the built-in default when omitted.
    #[arg(long)]
    pub preset: Option<PathBuf>,
    /// An image file, a folder of images (taken in file-name order), a stereo sequence
    /// folder (`rig.ron`, `left/`, `right/`, optional `disparity/` and `poses.csv`), or a ROS 2
    /// bag (`.mcap`).
    #[arg(long, required_unless_present = "left", conflicts_with = "left")]
    pub input: Option<PathBuf>,
    #[command(flatten)]
    pub bag: BagArgs,
    /// The left image of a single rectified pair (with --right and --rig).
    #[arg(long, requires_all = ["right", "rig"])]
    pub left: Option<PathBuf>,
    /// The right image of the pair.
    #[arg(long, requires = "left")]
    pub right: Option<PathBuf>,
    /// The pair's rig file (RON).
    #[arg(long, requires = "left")]
    pub rig: Option<PathBuf>,
    /// Match the pair even when the sequence has a `disparity/` folder (to score the matcher on
    /// a synthetic sequence, whose `disparity/` is the truth).
    #[arg(long = "match")]
    pub match_pairs: bool,
    /// Write a Rerun recording of the run to this file (view it with `rerun FILE`).
    #[cfg(feature = "rerun")]
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// Start the Rerun viewer and stream the run to it (`pip install rerun-sdk==0.36.3`).
    #[cfg(feature = "rerun")]
    #[arg(long, conflicts_with = "rrd")]
    pub spawn: bool,
    /// Stream the run to a running Rerun viewer (default rerun+http://127.0.0.1:9876/proxy).
    #[cfg(feature = "rerun")]
    #[arg(long, num_args = 0..=1, default_missing_value = "", conflicts_with_all = ["rrd", "spawn"])]
    pub connect: Option<String>,
    /// Write one JSON object per frame to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the results as MCAP for Foxglove and Rerun (the image with boxes and outlines, the
    /// maps, hazard spheres in the camera and world frames, the transforms, each frame's
    /// record), on the input's timeline.
    #[arg(long)]
    pub mcap_out: Option<PathBuf>,
    /// Write `<stem>_saliency.png`, `<stem>_binary.png`, `<stem>_boxes.png`, with the instance
    /// stage `<stem>_instances.png`, with the ground stage `<stem>_height.png` (mm + 32768) and,
    /// with stereo, `<stem>_disparity.png` (16-bit, 1/256 px) for every frame into this folder.
    #[arg(long)]
    pub save_maps: Option<PathBuf>,
    /// Process a damaged image (its data ends early or is corrupt) instead of skipping it: the
    /// rows that decoded are used, the lost rows are masked out, and the record says
    /// `"damaged": {"rows_from": …}`.
    #[arg(long)]
    pub accept_damaged: bool,
    /// Continue a run that was stopped (Ctrl-C, SIGTERM, a full disk): keep the complete lines
    /// of `--out`'s `.partial` file and go on from the frame after the last of them. Give the
    /// same input and preset; the tracker is rebuilt from the recorded hazards, so the output
    /// ends as an uninterrupted run's would.
    #[arg(long, requires = "out")]
    pub resume: bool,
    /// Detect from a stereo sequence's (or pair's) left images alone, as on a rover whose right
    /// camera is lost: the right images are not read, and hazards are placed on the ground
    /// under the rover through the rig's mount (range, size and tracks without disparity).
    #[arg(long, conflicts_with = "match_pairs")]
    pub left_only: bool,
    /// Frames detected at once (default: one per core). Tracking and the output stay in frame
    /// order: the JSONL is the same as with `--jobs 1`, apart from timings.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub jobs: Option<u16>,
}

/// How a ROS 2 bag is read (`--input drive.mcap`).
#[derive(Args, Debug, Default, Clone)]
pub struct BagArgs {
    /// List the bag's topics, their types and message counts, and the topics cairn would read;
    /// then stop.
    #[arg(long)]
    pub list: bool,
    /// The left (or only) camera's image topic (sensor_msgs/msg/Image or CompressedImage);
    /// found when the bag's topic names make it unambiguous.
    #[arg(long)]
    pub left_topic: Option<String>,
    /// The right camera's image topic; `--right-topic ''` reads the left camera alone.
    #[arg(long)]
    pub right_topic: Option<String>,
    /// Largest difference of header stamps for a left and a right image to be a pair (ms).
    #[arg(long, default_value_t = 5.0)]
    pub pair_tolerance_ms: f64,
    /// The rover's frame in the bag's transform tree.
    #[arg(long, default_value = "base_link")]
    pub base_frame: String,
    /// The world frame (default: the root of the tree above the rover's frame, e.g. odom or map).
    #[arg(long)]
    pub world_frame: Option<String>,
}

impl BagArgs {
    /// The reader's options.
    pub fn options(&self) -> anyhow::Result<BagOptions> {
        anyhow::ensure!(
            self.pair_tolerance_ms.is_finite() && self.pair_tolerance_ms >= 0.0,
            "--pair-tolerance-ms must be a number of milliseconds >= 0, got {}",
            self.pair_tolerance_ms
        );
        Ok(BagOptions {
            left_topic: self.left_topic.clone(),
            right_topic: self.right_topic.clone(),
            pair_tolerance_ns: (self.pair_tolerance_ms * 1e6).round() as i64,
            base_frame: self.base_frame.clone(),
            world_frame: self.world_frame.clone(),
            ..BagOptions::default()
        })
    }
}

/// Prints a bag's topics, and what cairn would read of it (one walk over the bag when it opens
/// as asked; the topics alone otherwise).
fn list_bag(path: &Path, args: &BagArgs, accept_damaged: bool) -> anyhow::Result<ExitCode> {
    let opts = args.options()?;
    let opened = Bag::open_with(path, &opts, accept_damaged);
    let topics = match &opened {
        Ok(b) => b.topics.clone(),
        Err(_) => Bag::list(path, &opts, accept_damaged)?,
    };
    let w = topics.iter().map(|t| t.topic.len()).max().unwrap_or(5).max(5);
    let sw = topics.iter().map(|t| t.schema.len()).max().unwrap_or(4).max(4);
    println!("{:<w$}  {:<sw$}  {:<8}  {:>8}", "topic", "type", "encoding", "messages");
    for t in &topics {
        println!("{:<w$}  {:<sw$}  {:<8}  {:>8}", t.topic, t.schema, t.encoding, t.count);
    }
    match opened {
        Ok(b) => {
            let rig = b.rig.as_ref().map_or_else(String::new, |r| {
                format!(
                    ", rig {}x{} fx {:.2} baseline {:.4} m{}",
                    r.width,
                    r.height,
                    r.fx,
                    r.baseline_m,
                    if r.rover_from_camera.is_some() { ", mounted" } else { "" }
                )
            });
            println!(
                "cairn reads: left {}{}: {} frames{rig}{}",
                b.left_topic,
                b.right_topic.as_ref().map_or_else(String::new, |r| format!(", right {r}")),
                b.frames.len(),
                if b.has_poses { ", with poses" } else { "" }
            );
            for n in &b.notes {
                println!("note: {n}");
            }
        }
        Err(e) => println!("cairn cannot read frames from it as asked: {e}"),
    }
    Ok(ExitCode::SUCCESS)
}

/// Where a run's output goes and how it runs.
#[derive(Clone, Copy, Debug, Default)]
struct Output<'a> {
    out: Option<&'a Path>,
    mcap: Option<&'a Path>,
    maps: Option<&'a Path>,
    /// Continue `out`'s `.partial` (its records become `run.resume`).
    resume: bool,
    run: RunOptions<'a>,
}

/// What became of a run.
struct Outcome {
    summary: Summary,
    /// The `.partial` file kept when the run stopped early.
    kept_partial: Option<PathBuf>,
}

/// SIGINT and SIGTERM set `stop` (the run finishes the frame in hand) and record the signal; a
/// second signal ends the process at once.
fn catch_stop_signals(stop: &Arc<AtomicBool>, which: &Arc<AtomicUsize>) -> anyhow::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(stop))?;
        signal_hook::flag::register_usize(sig, Arc::clone(which), sig as usize)?;
        signal_hook::flag::register(sig, Arc::clone(stop))?;
    }
    Ok(())
}

fn signal_name(sig: usize) -> &'static str {
    match sig {
        2 => "SIGINT",
        15 => "SIGTERM",
        _ => "a signal",
    }
}

/// Opens what the arguments name.
fn open_frames(args: &RunArgs) -> anyhow::Result<FrameSource> {
    if let (Some(l), Some(r), Some(rig)) = (&args.left, &args.right, &args.rig) {
        return Ok(FrameSource::pair(l, r, rig)?);
    }
    let input = args.input.as_deref().context("give --input, or --left, --right and --rig")?;
    let source = FrameSource::open_with(input, &args.bag.options()?, args.accept_damaged)?;
    for n in source.bag().map(|b| b.notes.as_slice()).unwrap_or_default() {
        eprintln!("cairn: {}: {n}", input.display());
    }
    Ok(source)
}

/// `cairn run`.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    if args.bag.list {
        let input = args.input.as_deref().context("--list needs --input BAG")?;
        anyhow::ensure!(
            is_bag_path(input),
            "{}: --list lists a ROS 2 bag's topics; this is not an .mcap file",
            input.display()
        );
        return list_bag(input, &args.bag, args.accept_damaged);
    }
    let preset = super::load_preset(args.preset.as_deref())?;
    let mut frames = open_frames(args)?;
    if args.match_pairs {
        frames.match_pairs();
    }
    if args.left_only && !frames.left_only() {
        let what = if frames.bag().is_some() {
            "for a bag, --right-topic '' reads its left camera alone"
        } else {
            "this input has one camera already"
        };
        anyhow::bail!(
            "{}: --left-only reads the left images of a stereo sequence folder or pair; {what}",
            frames.root().display()
        );
    }
    #[cfg(feature = "rerun")]
    let target = match (&args.rrd, args.spawn, &args.connect) {
        (Some(p), _, _) => Some(cairn::viz::rerun::Target::Save(p.clone())),
        (None, true, _) => Some(cairn::viz::rerun::Target::Spawn),
        (None, false, Some(url)) => Some(cairn::viz::rerun::Target::Connect((!url.is_empty()).then(|| url.clone()))),
        _ => None,
    };
    #[cfg(feature = "rerun")]
    let mut recording = target.as_ref().map(cairn::viz::rerun::Recording::start).transpose()?;
    let mut observer = |frame: &Frame, r: &FrameResult, t: &cairn::track::Tracker| -> cairn::Result<()> {
        #[cfg(feature = "rerun")]
        if let Some(rec) = recording.as_mut() {
            rec.log_frame(frame, r, t)?;
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (frame, r, t);
        Ok(())
    };
    let stop = Arc::new(AtomicBool::new(false));
    let which = Arc::new(AtomicUsize::new(0));
    catch_stop_signals(&stop, &which)?;
    let output = Output {
        out: args.out.as_deref(),
        mcap: args.mcap_out.as_deref(),
        maps: args.save_maps.as_deref(),
        resume: args.resume,
        run: RunOptions {
            cancel: Some(&stop),
            limits: LoadLimits { accept_damaged: args.accept_damaged, ..LoadLimits::default() },
            resume: None,
            jobs: args.jobs.map_or_else(|| std::thread::available_parallelism().map_or(1, usize::from), usize::from),
        },
    };
    let outcome = detect_observed(&preset, &frames, &output, &mut observer)?;
    let s = &outcome.summary;
    #[cfg(feature = "rerun")]
    if let Some(rec) = recording {
        let n = rec.finish()?;
        match &target {
            Some(cairn::viz::rerun::Target::Save(p)) => eprintln!(
                "cairn: Rerun recording of {n} frames written to {} (view it with `rerun {}`)",
                p.display(),
                p.display()
            ),
            _ => eprintln!("cairn: {n} frames sent to the Rerun viewer"),
        }
    }
    let kept = |what: &str| match &outcome.kept_partial {
        Some(p) => format!("{what} in {}; run the same command with --resume to continue", p.display()),
        None => String::new(),
    };
    if let Some((i, e)) = &s.stopped {
        print_summary(s, None, None);
        eprintln!("cairn: {e}; the run stopped at frame {i}: {}", kept("the frames before it are"));
        return Ok(ExitCode::FAILURE);
    }
    if s.cancelled {
        let sig = which.load(Ordering::Relaxed);
        print_summary(s, None, None);
        let done = s.last_frame.map_or_else(|| "before the first frame".to_string(), |f| format!("after frame {f}"));
        let tail = if outcome.kept_partial.is_some() {
            format!(": {}", kept("the finished frames are"))
        } else {
            String::new()
        };
        eprintln!("cairn: stopped by {} {done} ({} of {} frames done){tail}", signal_name(sig), s.done, s.frames);
        return Ok(ExitCode::from(u8::try_from(128 + sig).unwrap_or(130)));
    }
    print_summary(s, args.out.as_deref(), args.save_maps.as_deref());
    Ok(if s.failed > 0 { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

/// `cairn demo` (and `cairn` with no arguments when built without the workbench): run the
/// detector on the bundled demo (the synthetic stereo sequence, scored against its truth, then
/// the Mastcam images) and say where the results went.
pub fn demo() -> anyhow::Result<ExitCode> {
    let assets = super::assets_dir()?;
    let presets = assets.parent().map_or_else(|| PathBuf::from("presets"), |d| d.join("presets"));
    let load = |name: &str| -> anyhow::Result<Preset> {
        let p = presets.join(name);
        Ok(if p.is_file() { Preset::load(&p)? } else { Preset::builtin() })
    };
    let out_dir = PathBuf::from("cairn-demo");
    let mut failed = 0;

    let seq = assets.join("demo/sequence");
    if is_stereo_sequence(&seq) {
        let preset = load("faster_hazcam.ron")?;
        let mut frames = FrameSource::open(&seq)?;
        frames.match_pairs(); // the folder's disparity is the truth
        let (jsonl, maps) = (out_dir.join("sequence.jsonl"), out_dir.join("sequence_maps"));
        eprintln!("cairn: demo 1/2 — the hazard-camera preset on the synthetic stereo sequence {}", seq.display());
        let s = detect(&preset, &frames, Some(&jsonl), Some(&maps))?;
        print_summary(&s, Some(&jsonl), Some(&maps));
        failed += s.failed;
        let targets = cairn::eval::sequence::Targets::for_hazards(&preset.hazard);
        let sc = cairn::eval::sequence::evaluate_sequence(&seq, &jsonl, None, targets)?;
        eprintln!(
            "cairn: against the truth: detection P={:.2} R={:.2} F1={:.2}, {:.2} false positives per frame, position error {:.2} m ({:.1} % of range)",
            sc.precision,
            sc.recall,
            sc.f1,
            sc.fp_per_frame,
            sc.mean_err_m,
            100.0 * sc.mean_rel_err
        );
    }

    let input = assets.join("demo/marsdata/images");
    let preset = load("default.ron")?;
    let (jsonl, maps) = (out_dir.join("mastcam.jsonl"), out_dir.join("mastcam_maps"));
    eprintln!("cairn: demo 2/2 — the default preset on the bundled Mastcam images in {}", input.display());
    let s = detect(&preset, &FrameSource::open(&input)?, Some(&jsonl), Some(&maps))?;
    print_summary(&s, Some(&jsonl), Some(&maps));
    failed += s.failed;
    eprintln!("cairn: see `cairn --help` for the commands; `cairn run --help` for running on your own images");
    Ok(if failed > 0 { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

fn print_summary(s: &Summary, out: Option<&Path>, maps: Option<&Path>) {
    let fresh = s.done.saturating_sub(s.replayed);
    let fps = if s.seconds > 0.0 { fresh as f64 / s.seconds } else { 0.0 };
    // A run that stopped early says how far it got.
    let frames = if s.done < s.frames {
        format!("{} of {} frames done", s.done, s.frames)
    } else {
        format!("{} frames", s.frames)
    };
    if let Some(o) = out {
        eprintln!("cairn: hazards written to {}", o.display());
    }
    if let Some(m) = maps {
        eprintln!("cairn: maps written to {}", m.display());
    }
    if s.depth {
        eprintln!(
            "cairn: {frames}, {} failed, {} hazards ({} placed in 3D), {} rocks filtered by size or range, {fps:.1} frames/s",
            s.failed, s.hazards, s.placed, s.filtered
        );
        if let Some(t) = Some(&s.tracks).filter(|t| t.frames > 1) {
            let (mean, max) = t.length_mean_max();
            eprintln!(
                "cairn: tracks: {} confirmed, {mean:.1} frames long on average (longest {max}), {:.0} % of placed hazards in confirmed tracks, {:.1} tracks per frame, {} jumps, {} flickers",
                t.lengths.len(),
                100.0 * t.confirmed_share(),
                t.tracks_per_frame(),
                t.jumps,
                t.flickers
            );
        }
    } else {
        eprintln!("cairn: {frames}, {} failed, {} hazards, {fps:.1} frames/s", s.failed, s.hazards);
    }
}

fn detect(preset: &Preset, frames: &FrameSource, out: Option<&Path>, maps: Option<&Path>) -> anyhow::Result<Summary> {
    let output = Output { out, maps, ..Output::default() };
    let outcome = detect_observed(preset, frames, &output, &mut |_, _, _| Ok(()))?;
    if let Some((i, e)) = outcome.summary.stopped {
        anyhow::bail!("{e} (at frame {i})");
    }
    Ok(outcome.summary)
}

/// The frames an earlier run recorded in `lines` (of `partial`), checked against the source.
fn recorded_frames(lines: &[String], partial: &Path, frames: &FrameSource) -> anyhow::Result<Vec<RecordedFrame>> {
    let mut out: Vec<RecordedFrame> = Vec::with_capacity(lines.len());
    for (n, line) in lines.iter().enumerate() {
        let bad = |what: String| anyhow::anyhow!("{}:{}: cannot resume: {what}", partial.display(), n + 1);
        let v: serde_json::Value =
            serde_json::from_str(line).map_err(|e| bad(format!("the line is not a frame record ({e})")))?;
        let index = v["frame"].as_u64().ok_or_else(|| bad("the line has no frame number".into()))? as usize;
        let image = v["image"].as_str().unwrap_or_default();
        if index >= frames.len() {
            return Err(bad(format!(
                "frame {index} is beyond the input's {} frames: the file is from another run",
                frames.len()
            )));
        }
        if out.last().is_some_and(|l| l.index >= index) {
            return Err(bad(format!("frame {index} comes after a later frame: the file is not one run's")));
        }
        if frames.name(index) != image {
            return Err(bad(format!(
                "frame {index} is {image} there but {} in the input: the file is from another run",
                frames.name(index)
            )));
        }
        let f3 = |x: &serde_json::Value| -> Option<[f64; 3]> {
            let a = x.as_array()?;
            Some([a.first()?.as_f64()?, a.get(1)?.as_f64()?, a.get(2)?.as_f64()?])
        };
        let hazards = v["hazards"]
            .as_array()
            .map(|hs| {
                hs.iter()
                    .enumerate()
                    .map(|(k, h)| {
                        let mut z = Hazard::unplaced(k, [0; 4], DepthSource::None);
                        z.status = if h["status"] == "kept" { HazardStatus::Kept } else { HazardStatus::TooSmall };
                        z.position_cam_m = f3(&h["position_cam_m"]);
                        z.position_world_m = f3(&h["position_world_m"]);
                        z.range_m = h["range_m"].as_f64();
                        z.diameter_m = h["diameter_m"].as_f64();
                        z
                    })
                    .collect()
            })
            .unwrap_or_default();
        out.push(RecordedFrame { index, hazards });
    }
    Ok(out)
}

type Observer<'a> = dyn FnMut(&Frame, &FrameResult, &cairn::track::Tracker) -> cairn::Result<()> + 'a;

fn detect_observed(
    preset: &Preset,
    frames: &FrameSource,
    output: &Output<'_>,
    observer: &mut Observer<'_>,
) -> anyhow::Result<Outcome> {
    let (out, maps) = (output.out, output.maps);
    if let Some(dir) = maps {
        std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create the maps folder", dir.display()))?;
    }
    if let Some(o) = out
        && let Some(parent) = o.parent().filter(|p| !p.as_os_str().is_empty())
    {
        if parent.exists() && !parent.is_dir() {
            anyhow::bail!("{}: is not a folder, so {} cannot be written there", parent.display(), o.display());
        }
        std::fs::create_dir_all(parent)
            .with_context(|| format!("{}: cannot create the output folder", parent.display()))?;
    }
    let (mut writer, recorded) = match out {
        Some(o) if output.resume => {
            let (w, lines) = JsonlWriter::resume(o)?;
            let rec = recorded_frames(&lines, w.partial(), frames)?;
            let next = rec.last().map_or(0, |r| r.index + 1);
            eprintln!(
                "cairn: resuming {}: {} frames recorded, continuing at frame {next} of {}",
                w.partial().display(),
                rec.len(),
                frames.len()
            );
            (Some(w), rec)
        }
        Some(o) => (Some(JsonlWriter::create(o)?), Vec::new()),
        None => (None, Vec::new()),
    };
    anyhow::ensure!(
        !(output.resume && output.mcap.is_some()),
        "--resume continues the JSONL only: run again without --mcap-out, or start the run over"
    );
    let mut mcap = output.mcap.map(|p| McapWriter::create(p, frames.frame_ids())).transpose()?;
    let n_frames = frames.len();

    let bar = if std::io::stderr().is_terminal() && n_frames > 1 {
        let b = indicatif::ProgressBar::new(n_frames as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {per_sec} eta {eta}") {
            b.set_style(style);
        }
        b.set_position(recorded.last().map_or(0, |r| r.index as u64 + 1));
        Some(b)
    } else {
        None
    };
    let report = |msg: String| match &bar {
        Some(b) => b.println(msg),
        None => eprintln!("{msg}"),
    };

    // The record is written last: a frame is done once its line is in the file, so a failed map
    // write stops the run before the frame counts.
    let mut on_frame = |frame: &Frame, result: &FrameResult, tracker: &cairn::track::Tracker| -> cairn::Result<()> {
        observer(frame, result, tracker)?;
        if let Some(m) = mcap.as_mut() {
            m.write_frame(frame, result)?;
        }
        if let Some(dir) = maps {
            // A bag's frames share its file: they are named by index.
            let stem = if frames.bag().is_some() {
                format!("frame{:06}", frame.index)
            } else {
                frame.path.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
            };
            save_map_png(&dir.join(format!("{stem}_saliency.png")), &result.saliency)?;
            save_binary_png(&dir.join(format!("{stem}_binary.png")), &result.binary)?;
            save_overlay_png(&dir.join(format!("{stem}_boxes.png")), &frame.image.rgb, result)?;
            save_instances_png(&dir.join(format!("{stem}_instances.png")), result)?;
            save_height_png(&dir.join(format!("{stem}_height.png")), result)?;
            if !result.disparity.is_empty() {
                result.disparity.save_png16(&dir.join(format!("{stem}_disparity.png")))?;
            }
        }
        if let Some(w) = writer.as_mut() {
            w.write(&FrameRecord::of_frame(frame, result))?;
        }
        if let Some(b) = &bar {
            b.inc(1);
        }
        Ok(())
    };
    let mut on_notice = |n: Notice| {
        if matches!(n, Notice::Skipped { .. })
            && let Some(b) = &bar
        {
            b.inc(1);
        }
        report(format!("cairn: {n}"));
    };
    let opts = RunOptions { resume: Some(&recorded), ..output.run };
    let sum = run_source(frames, preset, &opts, &mut on_frame, &mut on_notice);
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if let Some(m) = mcap {
        if sum.stopped.is_some() || sum.cancelled {
            let p = m.keep_partial()?;
            eprintln!("cairn: the MCAP of the frames done is {}", p.display());
        } else {
            let p = m.finish()?;
            eprintln!("cairn: results for Foxglove and Rerun written to {}", p.display());
        }
    }
    let kept_partial = match writer {
        Some(w) if sum.stopped.is_some() || sum.cancelled => Some(w.keep_partial()),
        Some(w) => {
            w.finish()?;
            None
        }
        None => None,
    };
    Ok(Outcome { summary: sum, kept_partial })
}
