//! `cairn disparity`: the full-frame left disparity of a rectified pair, as a PFM, for scoring
//! matchers; with `--truth`, the Middlebury bad-pixel scores too.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use cairn::eval::score_disparity;
use cairn::image::{LoadLimits, load_rgb};
use cairn::stereo::{DisparityMap, Grey8, Sgm};
use clap::Args;

/// Arguments of `cairn disparity`.
#[derive(Args, Debug)]
pub struct DisparityArgs {
    /// The rectified left image.
    #[arg(long)]
    pub left: PathBuf,
    /// The rectified right image.
    #[arg(long)]
    pub right: PathBuf,
    /// Where to write the left disparity (PFM, float32 px, invalid = 0; `.png` writes 16-bit in
    /// 1/256 px instead).
    #[arg(long)]
    pub out: PathBuf,
    /// Disparities searched (a multiple of 16); the preset's when omitted.
    #[arg(long)]
    pub max_disparity: Option<u32>,
    /// Preset whose `stereo` section sets the matcher; the built-in default when omitted.
    #[arg(long)]
    pub preset: Option<PathBuf>,
    /// Ground-truth left disparity (PFM, 16-bit PNG or float TIFF; 0 = unknown) to score against.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Pixels to score (white = scored, e.g. Middlebury's non-occluded mask).
    #[arg(long, requires = "truth")]
    pub truth_mask: Option<PathBuf>,
}

/// `cairn disparity`.
pub fn disparity(args: &DisparityArgs) -> anyhow::Result<ExitCode> {
    let preset = super::load_preset(args.preset.as_deref())?;
    let mut params = preset.stereo.clone();
    if let Some(n) = args.max_disparity {
        params.num_disparities = n;
        params.validate().map_err(|(_, m)| anyhow::anyhow!("--max-disparity {n}: {m}"))?;
    }
    let l = load_rgb(&args.left, LoadLimits::default())?;
    let r = load_rgb(&args.right, LoadLimits::default())?;
    if l.rgb.width() != r.rgb.width() || l.rgb.height() != r.rgb.height() {
        bail!(
            "{}: the right image is {}x{} but the left ({}) is {}x{}",
            args.right.display(),
            r.rgb.width(),
            r.rgb.height(),
            args.left.display(),
            l.rgb.width(),
            l.rgb.height()
        );
    }
    let (mut gl, mut gr) = (Grey8::default(), Grey8::default());
    gl.set_from(&l.rgb);
    gr.set_from(&r.rgb);
    let mut map = DisparityMap::default();
    let t = Instant::now();
    Sgm::default().full(&gl, &gr, &params, &mut map);
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let is_png = args.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if is_png {
        map.save_png16(&args.out)?;
    } else {
        map.save_pfm(&args.out)?;
    }
    eprintln!(
        "cairn: {}x{} disparity ({} disparities, {:.1} % valid) in {ms:.1} ms written to {}",
        map.width(),
        map.height(),
        params.num_disparities,
        100.0 * map.density(),
        args.out.display()
    );
    if let Some(truth_path) = &args.truth {
        let truth = DisparityMap::load(truth_path, LoadLimits::default())?;
        let mask = match &args.truth_mask {
            Some(m) => {
                let (w, h, flags) = cairn::eval::masks::read_flags(m)?;
                if (w, h) != (truth.width(), truth.height()) {
                    bail!("{}: mask is {w}x{h} but the truth is {}x{}", m.display(), truth.width(), truth.height());
                }
                Some(flags)
            }
            None => None,
        };
        let s = score_disparity(&map, &truth, mask.as_deref()).with_context(|| {
            format!(
                "{}: truth is {}x{} but the pair is {}x{}",
                truth_path.display(),
                truth.width(),
                truth.height(),
                map.width(),
                map.height()
            )
        })?;
        println!("{}", serde_json::to_string(&s)?);
        eprintln!(
            "cairn: bad-1 {:.2} %, bad-2 {:.2} %, mean abs error {:.3} px, {:.1} % of {} scored pixels matched (invalid counts as bad)",
            s.bad1_pct, s.bad2_pct, s.mae_px, s.density_pct, s.scored_px
        );
    }
    Ok(ExitCode::SUCCESS)
}
