//! `cairn synth`: render a synthetic Mars-yard stereo sequence with ground truth.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use cairn::Overwrite;
use cairn::synth::{ImageFormat, SCENE_NAMES, SceneParams, SynthParams, write_sequence};
use clap::Args;

/// Arguments of `cairn synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// The folder to write the sequence into.
    #[arg(long)]
    pub out: PathBuf,
    /// Frames to render.
    #[arg(long, default_value_t = 20)]
    pub frames: usize,
    /// Random seed: the same seed gives the same bytes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Image width (px).
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Image height (px).
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// A named scenario: easy, sandy (ripples and wheel tracks) or subtle (low contrast, low sun).
    #[arg(long, default_value = "easy")]
    pub preset_scene: String,
    /// A scene file (RON, the fields of `SceneParams`), over the named scenario's values.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Camera height above the ground (m).
    #[arg(long, default_value_t = 2.0)]
    pub mount_height_m: f64,
    /// Camera tilt below the horizontal (degrees).
    #[arg(long, default_value_t = 22.0)]
    pub tilt_deg: f64,
    /// Stereo baseline (m).
    #[arg(long, default_value_t = 0.12)]
    pub baseline_m: f64,
    /// Horizontal field of view (degrees).
    #[arg(long, default_value_t = 66.0)]
    pub hfov_deg: f64,
    /// Forward motion per frame (m).
    #[arg(long, default_value_t = 0.05)]
    pub step_m: f64,
    /// Amplitude of a slow heading sway (degrees).
    #[arg(long, default_value_t = 0.0)]
    pub yaw_deg: f64,
    /// Write JPEG images (quality 92) instead of PNG.
    #[arg(long)]
    pub jpeg: bool,
    /// Replace a sequence already in `--out`.
    #[arg(long)]
    pub force: bool,
}

/// `cairn synth`.
pub fn synth(args: &SynthArgs) -> anyhow::Result<ExitCode> {
    let Some(mut scene) = SceneParams::preset(&args.preset_scene) else {
        bail!("--preset-scene {}: unknown scenario; choose one of {}", args.preset_scene, SCENE_NAMES.join(", "));
    };
    if let Some(path) = &args.scene {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read scene", path.display()))?;
        // The file's fields over the scenario's: parse into a map, then merge field by field.
        let base = ron::to_string(&scene)?;
        let mut merged: ron::Value = ron::from_str(&base)?;
        let over: ron::Value = ron::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{}:{}:{}: not a scene file: {}",
                path.display(),
                e.span.start.line,
                e.span.start.col,
                e.code
            )
        })?;
        if let (ron::Value::Map(m), ron::Value::Map(o)) = (&mut merged, over) {
            for (k, v) in o {
                m.insert(k, v);
            }
        }
        scene = merged.into_rust().map_err(|e| anyhow::anyhow!("{}: not a scene file: {e}", path.display()))?;
    }
    let mut params = SynthParams {
        frames: args.frames,
        seed: args.seed,
        width: args.width,
        height: args.height,
        hfov_deg: args.hfov_deg,
        baseline_m: args.baseline_m,
        step_m: args.step_m,
        yaw_deg: args.yaw_deg,
        scene,
        format: if args.jpeg { ImageFormat::Jpeg } else { ImageFormat::Png },
        ..SynthParams::default()
    };
    params.mount.height_m = args.mount_height_m;
    params.mount.tilt_deg = args.tilt_deg;
    let bar = (std::io::stderr().is_terminal() && args.frames > 1).then(|| {
        let b = indicatif::ProgressBar::new(args.frames as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames eta {eta}") {
            b.set_style(style);
        }
        b
    });
    let t = Instant::now();
    let overwrite = if args.force { Overwrite::Yes } else { Overwrite::No };
    let s = write_sequence(&params, &args.out, overwrite, |_| {
        if let Some(b) = &bar {
            b.inc(1);
        }
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let secs = t.elapsed().as_secs_f64();
    eprintln!(
        "cairn: {} frames of the {} scene written to {} ({} rocks, {:.1} in view per frame, {:.2} s per frame)",
        s.frames,
        args.preset_scene,
        args.out.display(),
        s.rocks,
        s.visible_per_frame,
        secs / s.frames as f64
    );
    Ok(ExitCode::SUCCESS)
}
