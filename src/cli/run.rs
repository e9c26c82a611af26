//! `cairn run`: the detector over an image or a folder, JSONL out, maps on request.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use cairn::hazard::HazardStatus;
use cairn::image::{LoadLimits, load_rgb};
use cairn::input::sequence::{StereoSequence, is_stereo_sequence};
use cairn::output::{FrameRecord, JsonlWriter, save_binary_png, save_map_png, save_overlay_png};
use cairn::pipeline::StereoInput;
use cairn::saliency::ModelKind;
use cairn::stereo::DisparityMap;
use cairn::{Error, FrameResult, Pipeline, Preset};
use clap::Args;

/// Arguments of `cairn run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Preset file (RON); the built-in default when omitted.
    #[arg(long)]
    pub preset: Option<PathBuf>,
    /// An image file, a folder of images (taken in file-name order), or a stereo sequence
    /// folder (`rig.ron`, `left/`, `right/`, optional `disparity/` and `poses.csv`).
    #[arg(long, required_unless_present = "left", conflicts_with = "left")]
    pub input: Option<PathBuf>,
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
    /// Write `<stem>_saliency.png`, `<stem>_binary.png`, `<stem>_boxes.png` and, with stereo,
    /// `<stem>_disparity.png` (16-bit, 1/256 px) for every frame into this folder.
    #[arg(long)]
    pub save_maps: Option<PathBuf>,
}

/// What a run did.
#[derive(Default)]
struct Summary {
    frames: usize,
    failed: usize,
    hazards: usize,
    placed: usize,
    filtered: usize,
    stereo: bool,
    seconds: f64,
    tracks: Option<cairn::track::TrackStats>,
}

/// Where the frames come from.
enum Frames {
    Mono(Vec<PathBuf>),
    Stereo(Box<StereoSequence>),
}

impl Frames {
    fn open(args: &RunArgs) -> anyhow::Result<Self> {
        if let (Some(l), Some(r), Some(rig)) = (&args.left, &args.right, &args.rig) {
            return Ok(Frames::Stereo(Box::new(StereoSequence::pair(l, r, rig)?)));
        }
        let input = args.input.as_deref().context("give --input, or --left, --right and --rig")?;
        Self::open_path(input)
    }

    fn open_path(input: &Path) -> anyhow::Result<Self> {
        Ok(if is_stereo_sequence(input) {
            Frames::Stereo(Box::new(StereoSequence::open(input)?))
        } else {
            Frames::Mono(cairn::input::list_images(input)?)
        })
    }

    fn len(&self) -> usize {
        match self {
            Frames::Mono(f) => f.len(),
            Frames::Stereo(s) => s.frames.len(),
        }
    }
}

/// `cairn run`.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let preset = super::load_preset(args.preset.as_deref())?;
    let mut frames = Frames::open(args)?;
    if args.match_pairs
        && let Frames::Stereo(seq) = &mut frames
    {
        for f in &mut seq.frames {
            f.disparity = None;
        }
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
    let mut observer = |i: usize,
                        img: &dyn cairn::image::RgbSource,
                        r: &FrameResult,
                        cam: Option<Camera>,
                        t: &cairn::track::Tracker|
     -> cairn::Result<()> {
        #[cfg(feature = "rerun")]
        if let Some(rec) = recording.as_mut() {
            let view = cam.map(|c| cairn::viz::rerun::CameraView {
                fx: c.fx,
                fy: c.fy,
                cx: c.cx,
                cy: c.cy,
                baseline_m: c.baseline_m,
                world_from_camera: r.world_from_camera,
                world_from_rover: c.world_from_rover,
                time_secs: c.time_secs,
            });
            rec.log_frame(i, img, r, view.as_ref(), t)?;
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (i, img, r, cam, t);
        Ok(())
    };
    let s = detect_observed(&preset, &frames, args.out.as_deref(), args.save_maps.as_deref(), &mut observer)?;
    print_summary(&s, args.out.as_deref(), args.save_maps.as_deref());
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
    Ok(if s.failed > 0 { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

/// `cairn` with no arguments: until the workbench lands, run the detector on the bundled demo
/// (the synthetic stereo sequence, scored against its truth, then the Mastcam images) and say
/// where the results went.
pub fn demo() -> anyhow::Result<ExitCode> {
    let assets = super::assets_dir();
    let presets = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
    let load = |name: &str| -> anyhow::Result<Preset> {
        let p = presets.join(name);
        Ok(if p.is_file() { Preset::load(&p)? } else { Preset::default() })
    };
    let out_dir = PathBuf::from("cairn-demo");
    let mut failed = 0;

    let seq = assets.join("demo/sequence");
    if is_stereo_sequence(&seq) {
        let preset = load("faster_hazcam.ron")?;
        let mut frames = Frames::open_path(&seq)?;
        if let Frames::Stereo(s) = &mut frames {
            for f in &mut s.frames {
                f.disparity = None; // match the pairs: the folder's disparity is the truth
            }
        }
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
    let s = detect(&preset, &Frames::open_path(&input)?, Some(&jsonl), Some(&maps))?;
    print_summary(&s, Some(&jsonl), Some(&maps));
    failed += s.failed;
    eprintln!("cairn: see `cairn --help` for the commands; `cairn run --help` for running on your own images");
    Ok(if failed > 0 { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

fn file_name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

fn print_summary(s: &Summary, out: Option<&Path>, maps: Option<&Path>) {
    let fps = if s.seconds > 0.0 { s.frames as f64 / s.seconds } else { 0.0 };
    if let Some(o) = out {
        eprintln!("cairn: hazards written to {}", o.display());
    }
    if let Some(m) = maps {
        eprintln!("cairn: maps written to {}", m.display());
    }
    if s.stereo {
        eprintln!(
            "cairn: {} frames, {} failed, {} hazards ({} placed in 3D), {} rocks filtered by size or range, {fps:.1} frames/s",
            s.frames, s.failed, s.hazards, s.placed, s.filtered
        );
        if let Some(t) = s.tracks.as_ref().filter(|t| t.frames > 1) {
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
        eprintln!("cairn: {} frames, {} failed, {} hazards, {fps:.1} frames/s", s.frames, s.failed, s.hazards);
    }
}

/// What a frame's camera is, for viewers.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(not(feature = "rerun"), allow(dead_code))] // read by the Rerun recording only
struct Camera {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    baseline_m: f64,
    world_from_rover: Option<nalgebra::Isometry3<f64>>,
    time_secs: Option<f64>,
}

type Observer<'a> = dyn FnMut(
        usize,
        &dyn cairn::image::RgbSource,
        &FrameResult,
        Option<Camera>,
        &cairn::track::Tracker,
    ) -> cairn::Result<()>
    + 'a;

fn detect(preset: &Preset, frames: &Frames, out: Option<&Path>, maps: Option<&Path>) -> anyhow::Result<Summary> {
    detect_observed(preset, frames, out, maps, &mut |_, _, _, _, _| Ok(()))
}

fn detect_observed(
    preset: &Preset,
    frames: &Frames,
    out: Option<&Path>,
    maps: Option<&Path>,
    observer: &mut Observer<'_>,
) -> anyhow::Result<Summary> {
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
    let mut writer = out.map(JsonlWriter::create).transpose()?;
    let n_frames = frames.len();

    let bar = if std::io::stderr().is_terminal() && n_frames > 1 {
        let b = indicatif::ProgressBar::new(n_frames as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {per_sec} eta {eta}") {
            b.set_style(style);
        }
        Some(b)
    } else {
        None
    };
    let report = |msg: String| match &bar {
        Some(b) => b.println(msg),
        None => eprintln!("{msg}"),
    };

    let mut pipeline = Pipeline::new(preset.clone());
    let mut tracker = cairn::track::Tracker::new(preset.track.clone());
    let mut result = FrameResult::default();
    let mut sum = Summary { frames: n_frames, stereo: matches!(frames, Frames::Stereo(_)), ..Summary::default() };
    let mut told_grey = false;
    let mut mono_placed = false;
    if let Frames::Stereo(seq) = frames
        && seq.has_poses
        && seq.rig.rover_from_camera.is_none()
    {
        report(format!(
            "cairn: {}: the rig gives no mount or rover_from_camera, so poses cannot place hazards in the world",
            seq.root.join("rig.ron").display()
        ));
    }
    let start = Instant::now();
    for i in 0..n_frames {
        let (path, name) = match frames {
            Frames::Mono(files) => (files[i].clone(), file_name(&files[i])),
            Frames::Stereo(seq) => (seq.frames[i].left.clone(), seq.frames[i].name.clone()),
        };
        let frame = (|| -> cairn::Result<()> {
            let img = load_rgb(&path, LoadLimits::default())?;
            let mut camera: Option<Camera> = None;
            let frame_err = |message: String| Error::Frame { path: path.clone(), message };
            match frames {
                Frames::Mono(_) => match cairn::input::pds::label_for(&path) {
                    // A PDS label gives the camera model and the rover's pose: ground-plane positions.
                    Some(label) => {
                        let g = cairn::input::pds::LabelGeometry::load(&label)?;
                        let (w, h) = (img.rgb.width(), img.rgb.height());
                        if (g.width as usize, g.height as usize) != (w, h) {
                            return Err(Error::Frame {
                                path: label.clone(),
                                message: format!(
                                    "the label's camera model is for {}x{} images but {} is {w}x{h}",
                                    g.width, g.height, name
                                ),
                            });
                        }
                        let cam = cairn::hazard::MonoCamera {
                            model: g.camera,
                            world_from_rover: g.world_from_rover,
                            ground_z_m: 0.0,
                        };
                        mono_placed = true;
                        let (fx, fy, cx, cy) = cam.model.pinhole();
                        camera = Some(Camera {
                            fx,
                            fy,
                            cx,
                            cy,
                            baseline_m: 0.0,
                            world_from_rover: cam.world_from_rover,
                            time_secs: g.start_time_secs(),
                        });
                        pipeline.run_mono(&img.rgb, img.is_grey, &cam, &mut result).map_err(frame_err)?;
                    }
                    None => pipeline.run(&img.rgb, img.is_grey, &mut result).map_err(frame_err)?,
                },
                Frames::Stereo(seq) => {
                    let f = &seq.frames[i];
                    let right = load_rgb(&f.right, LoadLimits::default()).map_err(|e| match e {
                        Error::Io { cause, .. } if cause.kind() == std::io::ErrorKind::NotFound => {
                            frame_err(format!("no right image {}", f.right.display()))
                        }
                        other => other,
                    })?;
                    let given =
                        f.disparity.as_deref().map(|d| DisparityMap::load(d, LoadLimits::default())).transpose()?;
                    if seq.has_poses && f.world_from_rover.is_none() {
                        report(format!(
                            "cairn: frame {i} ({name}) has no pose in {}: its world positions are left null",
                            seq.root.join("poses.csv").display()
                        ));
                    }
                    camera = Some(Camera {
                        fx: seq.rig.fx,
                        fy: seq.rig.fy,
                        cx: seq.rig.cx,
                        cy: seq.rig.cy,
                        baseline_m: seq.rig.baseline_m,
                        world_from_rover: f.world_from_rover,
                        time_secs: None,
                    });
                    let input = StereoInput {
                        right: &right.rgb,
                        rig: &seq.rig,
                        world_from_rover: f.world_from_rover,
                        precomputed: given.as_ref(),
                    };
                    pipeline.run_stereo(&img.rgb, img.is_grey, &input, &mut result).map_err(|m| {
                        match &f.disparity {
                            Some(d) if m.starts_with("the disparity map") => {
                                Error::Frame { path: d.clone(), message: m }
                            }
                            _ => frame_err(m),
                        }
                    })?;
                }
            }
            if img.is_grey && !told_grey && preset.model != ModelKind::SpectralResidual {
                told_grey = true;
                report(format!(
                    "cairn: {} has no colour: the colour channels are zero and the {} model falls back to intensity",
                    path.display(),
                    preset.model.id()
                ));
            }
            tracker.update(&mut result.hazards);
            observer(i, &img.rgb, &result, camera, &tracker)?;
            let record = FrameRecord::new(i, &name, &result);
            for h in &result.hazards {
                match h.status {
                    HazardStatus::Kept => {
                        sum.hazards += 1;
                        sum.placed += usize::from(h.position_cam_m.is_some());
                    }
                    _ => sum.filtered += 1,
                }
            }
            if let Some(w) = writer.as_mut() {
                w.write(&record)?;
            }
            if let Some(dir) = maps {
                let stem = path.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                save_map_png(&dir.join(format!("{stem}_saliency.png")), &result.saliency)?;
                save_binary_png(&dir.join(format!("{stem}_binary.png")), &result.binary)?;
                save_overlay_png(&dir.join(format!("{stem}_boxes.png")), &img.rgb, &result)?;
                if !result.disparity.is_empty() {
                    result.disparity.save_png16(&dir.join(format!("{stem}_disparity.png")))?;
                }
            }
            Ok(())
        })();
        if let Err(e) = frame {
            sum.failed += 1;
            report(format!("cairn: skipped frame {i}: {e}"));
        }
        if let Some(b) = &bar {
            b.inc(1);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if let Some(w) = writer {
        w.finish()?;
    }
    sum.seconds = start.elapsed().as_secs_f64();
    sum.stereo |= mono_placed;
    sum.tracks = Some(tracker.finish());
    Ok(sum)
}
