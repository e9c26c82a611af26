//! `cairn run`: the detector over an image or a folder, JSONL out, maps on request.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use cairn::image::{LoadLimits, load_rgb};
use cairn::output::{FrameRecord, JsonlWriter, save_binary_png, save_map_png};
use cairn::saliency::ModelKind;
use cairn::{Error, FrameResult, Pipeline, Preset};
use clap::Args;

/// Arguments of `cairn run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Preset file (RON); the built-in default when omitted.
    #[arg(long)]
    pub preset: Option<PathBuf>,
    /// An image file or a folder of images (taken in file-name order).
    #[arg(long)]
    pub input: PathBuf,
    /// Write one JSON object per frame to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write `<stem>_saliency.png` and `<stem>_binary.png` for every frame into this folder.
    #[arg(long)]
    pub save_maps: Option<PathBuf>,
}

/// What a run did.
struct Summary {
    frames: usize,
    failed: usize,
    hazards: usize,
    seconds: f64,
}

/// `cairn run`.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let preset = super::load_preset(args.preset.as_deref())?;
    let s = detect(&preset, &args.input, args.out.as_deref(), args.save_maps.as_deref())?;
    print_summary(&s, args.out.as_deref(), args.save_maps.as_deref());
    Ok(if s.failed > 0 { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

/// `cairn` with no arguments: until the workbench lands, run the default preset on the bundled
/// images and say where the results went.
pub fn demo() -> anyhow::Result<ExitCode> {
    let assets = super::assets_dir();
    let input = assets.join("marsdata/images");
    let preset_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/default.ron");
    let preset = if preset_path.is_file() { Preset::load(&preset_path)? } else { Preset::default() };
    let out_dir = PathBuf::from("cairn-demo");
    let maps = out_dir.join("maps");
    let jsonl = out_dir.join("hazards.jsonl");
    eprintln!("cairn: demo — default preset on the bundled images in {}", input.display());
    let s = detect(&preset, &input, Some(&jsonl), Some(&maps))?;
    print_summary(&s, Some(&jsonl), Some(&maps));
    eprintln!("cairn: see `cairn --help` for the commands; `cairn run --help` for running on your own images");
    Ok(if s.failed > 0 { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

fn print_summary(s: &Summary, out: Option<&Path>, maps: Option<&Path>) {
    let fps = if s.seconds > 0.0 { s.frames as f64 / s.seconds } else { 0.0 };
    if let Some(o) = out {
        eprintln!("cairn: hazards written to {}", o.display());
    }
    if let Some(m) = maps {
        eprintln!("cairn: maps written to {}", m.display());
    }
    eprintln!("cairn: {} frames, {} failed, {} hazards, {fps:.1} frames/s", s.frames, s.failed, s.hazards);
}

fn detect(preset: &Preset, input: &Path, out: Option<&Path>, maps: Option<&Path>) -> anyhow::Result<Summary> {
    let files = cairn::input::list_images(input)?;
    if let Some(dir) = maps {
        std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create the maps folder", dir.display()))?;
    }
    if let Some(o) = out
        && let Some(parent) = o.parent().filter(|p| !p.as_os_str().is_empty())
    {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("{}: cannot create the output folder", parent.display()))?;
    }
    let mut writer = out.map(JsonlWriter::create).transpose()?;

    let bar = if std::io::stderr().is_terminal() && files.len() > 1 {
        let b = indicatif::ProgressBar::new(files.len() as u64);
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
    let mut result = FrameResult::default();
    let (mut failed, mut hazards, mut told_grey) = (0, 0, false);
    let start = Instant::now();
    for (i, path) in files.iter().enumerate() {
        let frame = (|| -> cairn::Result<()> {
            let img = load_rgb(path, LoadLimits::default())?;
            pipeline
                .run(&img.rgb, img.is_grey, &mut result)
                .map_err(|message| Error::Frame { path: path.clone(), message })?;
            if img.is_grey && !told_grey && preset.model != ModelKind::SpectralResidual {
                told_grey = true;
                report(format!(
                    "cairn: {} has no colour: the colour channels are zero and the {} model falls back to intensity",
                    path.display(),
                    preset.model.id()
                ));
            }
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let record = FrameRecord::new(i, &name, &result);
            hazards += record.hazards.len();
            if let Some(w) = writer.as_mut() {
                w.write(&record)?;
            }
            if let Some(dir) = maps {
                let stem = path.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                save_map_png(&dir.join(format!("{stem}_saliency.png")), &result.saliency)?;
                save_binary_png(&dir.join(format!("{stem}_binary.png")), &result.binary)?;
            }
            Ok(())
        })();
        if let Err(e) = frame {
            failed += 1;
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
    Ok(Summary { frames: files.len(), failed, hazards, seconds: start.elapsed().as_secs_f64() })
}
