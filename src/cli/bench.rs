//! `cairn bench`: times each stage alone (its input made beforehand) and prints one JSON line per
//! stage in the format of the OpenCV peer (`../shared/peers/README.md`), with the same stage ids
//! where the work is the same, so `compare.py` can put the two side by side.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use cairn::ground::GroundParams;
use cairn::image::resize::BilinearResizer;
use cairn::image::{LoadLimits, Plane, RgbBytes, RgbSource, load_rgb};
use cairn::pipeline::{StereoInput, stage as ids};
use cairn::preprocess::equalise_rgb_into;
use cairn::saliency::{
    FeatureMaps, IttiModel, ModelKind, RudinacModel, RudinacParams, SaliencyModel, SpectralModel, SpectralParams,
    WorkingWidth,
};
use cairn::segment::{BinaryMap, BlobFinder, BlobLimits, ThresholdMode, threshold_into};
use cairn::stereo::roi::windows_for_boxes;
use cairn::stereo::{DisparityMap, DisparityMode, Grey8, Paths, Rig, Sgm, StereoParams};
use cairn::{FrameResult, Pipeline, Preset};
use clap::Args;
use serde_json::json;

/// Arguments of `cairn bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// An image, or a folder of images (each is benchmarked).
    #[arg(long)]
    pub input: PathBuf,
    /// Timed runs per stage.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Untimed runs before timing.
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
    /// Worker threads (a rayon pool of this size runs every stage).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Also write the JSON lines to this file.
    #[arg(long)]
    pub json_out: Option<PathBuf>,
    /// The right image of a rectified pair (with a single `--input`); in a folder, `X_right.png`
    /// pairs with `X_left.png`. With a pair the stereo stages are timed too.
    #[arg(long)]
    pub right: Option<PathBuf>,
    /// The pair's rig; without one, the peer's assumed camera (f = 0.8 W, centred, 0.30 m).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Time only the stages whose id starts with one of these (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
}

impl BenchArgs {
    fn wants(&self, stage: &str) -> bool {
        self.only.is_empty() || self.only.iter().any(|p| stage.starts_with(p.as_str()))
    }
}

/// Median, min, mean and 90th percentile in ms, as the peer computes them.
fn time_stage(runs: usize, warmup: usize, mut f: impl FnMut()) -> serde_json::Value {
    if runs == 0 {
        return json!({});
    }
    for _ in 0..warmup {
        f();
    }
    let ts: Vec<f64> = (0..runs.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    summary(ts)
}

/// Median, minimum, mean and 90th percentile of stage times (ms).
fn summary(mut ts: Vec<f64>) -> serde_json::Value {
    if ts.is_empty() {
        return json!({});
    }
    ts.sort_by(f64::total_cmp);
    let n = ts.len();
    let median = if n % 2 == 1 { ts[n / 2] } else { f64::midpoint(ts[n / 2 - 1], ts[n / 2]) };
    let r4 = |v: f64| (v * 1e4).round() / 1e4;
    json!({
        "median_ms": r4(median),
        "min_ms": r4(ts[0]),
        "mean_ms": r4(ts.iter().sum::<f64>() / n as f64),
        "p90_ms": r4(ts[(n - 1).min(9 * n / 10)]),
    })
}

/// The peer calls its synthetic pairs "synthetic"; real images go by their stem.
fn input_name(path: &Path) -> String {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    if stem.starts_with("synthetic_") && stem.ends_with("_left") { "synthetic".into() } else { stem }
}

/// Saliency at a working width, to a full-size map: features, combination, upsampling.
struct FullMap {
    maps: FeatureMaps,
    working: Plane,
    up: BilinearResizer,
}

impl FullMap {
    fn new() -> Self {
        Self { maps: FeatureMaps::default(), working: Plane::default(), up: BilinearResizer::default() }
    }

    fn compute(&mut self, model: &mut dyn SaliencyModel, img: &dyn RgbSource, out: &mut Plane) -> Result<(), String> {
        model.features(img, false, &mut self.maps)?;
        model.combine(&self.maps, &mut self.working);
        let src = (self.working.width(), self.working.height());
        let dst = img.size();
        if !self.up.fits(src, dst) {
            self.up = BilinearResizer::new(src.0, src.1, dst.0, dst.1);
        }
        self.up.resize(&self.working, out);
        Ok(())
    }
}

/// `cairn bench`.
pub fn bench(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads.max(1)).build()?;
    let files = cairn::input::list_images(&args.input)?;
    let files: Vec<PathBuf> = files.into_iter().filter(|p| !input_name(p).ends_with("_right")).collect();
    let rig = args.rig.as_deref().map(Rig::load).transpose()?;
    let mut lines = Vec::new();
    for path in &files {
        let img = load_rgb(path, LoadLimits::default())?;
        pool.install(|| bench_image(args, &input_name(path), &img.rgb, &mut lines))
            .with_context(|| format!("{}: benchmark failed", path.display()))?;
        let right_path = match &args.right {
            Some(r) if files.len() == 1 => Some(r.clone()),
            _ => sibling_right(path),
        };
        if let Some(rp) = right_path {
            let right = load_rgb(&rp, LoadLimits::default())?;
            let (w, h) = img.rgb.size();
            let rig = rig.clone().unwrap_or_else(|| {
                Rig::pinhole(w as u32, h as u32, 0.8 * w as f64, w as f64 / 2.0, h as f64 / 2.0, 0.30)
            });
            pool.install(|| bench_stereo(args, &input_name(path), &img.rgb, &right.rgb, &rig, &mut lines))
                .with_context(|| format!("{} + {}: stereo benchmark failed", path.display(), rp.display()))?;
        }
    }
    if let Some(out) = &args.json_out {
        let mut text = String::new();
        for l in &lines {
            text.push_str(l);
            text.push('\n');
        }
        std::fs::write(out, text).with_context(|| format!("{}: cannot write", out.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}

/// `X_right.ext` beside `X_left.ext`, when it exists.
fn sibling_right(left: &Path) -> Option<PathBuf> {
    let name = left.file_name()?.to_string_lossy().into_owned();
    let stem = left.file_stem()?.to_string_lossy().into_owned();
    let base = stem.strip_suffix("_left").or_else(|| stem.strip_suffix("-left"))?;
    let sep = &stem[base.len()..=base.len()];
    let right = left.with_file_name(name.replacen(&stem, &format!("{base}{sep}right"), 1));
    right.is_file().then_some(right)
}

/// Prints and keeps the stage lines of one input, in the peer's format.
fn emitter<'a>(
    args: &'a BenchArgs,
    name: &'a str,
    (w, h): (usize, usize),
    lines: &'a mut Vec<String>,
) -> impl FnMut(&str, &str, serde_json::Value, serde_json::Value) + 'a {
    let load1 = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .unwrap_or(-1.0);
    move |stage: &str, imp: &str, stats: serde_json::Value, params: serde_json::Value| {
        if stats.as_object().is_none_or(serde_json::Map::is_empty) {
            return;
        }
        let mut obj = json!({
            "type": "stage", "harness": "cairn", "input": name, "width": w, "height": h,
            "threads": args.threads, "runs": args.runs, "warmup": args.warmup, "load1_at_start": load1,
            "stage": stage, "impl": imp, "params": params,
        });
        if let (Some(o), Some(s)) = (obj.as_object_mut(), stats.as_object()) {
            o.extend(s.clone());
        }
        let line = obj.to_string();
        println!("{line}");
        lines.push(line);
    }
}

/// The stereo stages: grey conversion, full-frame matching, and whole frames with ROI matching.
fn bench_stereo(
    args: &BenchArgs,
    name: &str,
    left: &dyn RgbSource,
    right: &dyn RgbSource,
    rig: &Rig,
    lines: &mut Vec<String>,
) -> anyhow::Result<()> {
    let (w, h) = left.size();
    if right.size() != (w, h) {
        anyhow::bail!("the right image is {}x{} but the left is {w}x{h}", right.size().0, right.size().1);
    }
    rig.check_size(w, h).map_err(anyhow::Error::msg)?;
    let mut emit = emitter(args, name, (w, h), lines);
    let warm = args.warmup;
    let runs = |stage: &str| if args.wants(stage) { args.runs.max(1) } else { 0 };

    let (mut gl, mut gr) = (Grey8::default(), Grey8::default());
    let t = time_stage(runs("grey_pair"), warm, || {
        gl.set_from(left);
        gr.set_from(right);
    });
    emit("grey_pair", "(r + g + b) / 3 to 8 bits, both images", t, json!({}));
    gl.set_from(left);
    gr.set_from(right);

    let mut sgm = Sgm::default();
    let mut disp = DisparityMap::default();
    for (stage, paths) in [("disparity_sgbm3way_b5", Paths::Four), ("disparity_sgm_full_8paths", Paths::Eight)] {
        let p = StereoParams { paths, mode: DisparityMode::Full, ..StereoParams::default() };
        let t = time_stage(runs(stage), warm, || {
            sgm.full(&gl, &gr, &p, &mut disp);
        });
        emit(
            stage,
            &format!(
                "cairn SGM, full frame: census {}x{}, {paths:?} paths, LR check, subpixel",
                p.census.width, p.census.height
            ),
            t,
            json!({"num_disparities": p.num_disparities, "p1": p.p1, "p2": p.p2, "valid_pct": (1e3 * disp.density()).round() / 10.0}),
        );
    }

    // Whole frames. `frame_total` does what the peer's does (equalise, SR at 64 px, Otsu,
    // blobs of at least 0.05 % of the image, disparity, points) with cairn's ROI matching;
    // `frame_total_default` runs the default preset.
    let min_area = ((0.0005 * (w * h) as f64) as u32).max(1);
    let peer_like = Preset {
        model: ModelKind::SpectralResidual,
        equalise: true,
        blobs: BlobLimits { min_area_px: min_area, max_area_px: None },
        ..Preset::default()
    };
    // `frame_total_ground` adds the ground stage to `frame_total` (half-resolution matching over
    // the frame, the fit, the height map and horizon, the excluded pixels filled, measured
    // heights), `frame_total_ground_zeroed` zeroes them instead; `frame_total_hazcam`
    // is the hazard-camera detector as shipped (`presets/faster_hazcam.ron`: the instance stage
    // with its score, and the ground stage).
    // Both with the height channel on (w_G = 1 beside the saliency map).
    let with_ground = Preset {
        ground: GroundParams { enabled: true, height_weight: 1.0, ..GroundParams::default() },
        ..peer_like.clone()
    };
    // The same with the excluded pixels zeroed after saliency instead of filled (faster_hazcam's
    // setting).
    let zeroed = Preset {
        ground: GroundParams { enabled: true, fill_excluded: false, height_weight: 1.0, ..GroundParams::default() },
        ..peer_like.clone()
    };
    let hazcam = shipped_hazcam()?;
    for (stage, preset) in [
        ("frame_total", peer_like),
        ("frame_total_default", Preset::builtin()),
        ("frame_total_ground", with_ground),
        ("frame_total_ground_zeroed", zeroed),
        ("frame_total_hazcam", hazcam),
    ] {
        let mut pipeline = Pipeline::new(preset);
        let mut result = FrameResult::default();
        let input = StereoInput { right, rig, world_from_rover: None, precomputed: None };
        pipeline.run_stereo(left, false, &input, &mut result).map_err(anyhow::Error::msg)?;
        let mut ground_ms: Vec<[f64; 3]> = Vec::new();
        let t = time_stage(runs(stage), warm, || {
            let _ = pipeline.run_stereo(left, false, &input, &mut result);
            let of = |id: &str| result.timings.0.iter().find(|(s, _)| *s == id).map_or(0.0, |(_, ms)| *ms);
            ground_ms.push([of(ids::GROUND_DISPARITY), of(ids::GROUND_FIT), of(ids::GROUND_HEIGHT)]);
        });
        if stage == "frame_total_ground" {
            // The ground stage's own parts, from the timed runs (not the warm-ups).
            let timed = ground_ms.split_off(ground_ms.len().saturating_sub(runs(stage)));
            for (k, (id, what)) in [
                (ids::GROUND_DISPARITY, "cairn SGM over the frame at half resolution, half the disparities"),
                (ids::GROUND_FIT, "RANSAC plane + least squares + quadratic correction"),
                (ids::GROUND_HEIGHT, "height map + horizon and far-range exclusion"),
            ]
            .into_iter()
            .enumerate()
            {
                if args.wants(id) || args.wants(stage) {
                    let status = format!("{:?}", result.ground.status).to_lowercase();
                    emit(id, what, summary(timed.iter().map(|t| t[k]).collect()), json!({"ground": status}));
                }
            }
        }
        let placed = result.hazards.iter().filter(|hz| hz.position_cam_m.is_some()).count();
        emit(
            stage,
            "cairn Pipeline::run_stereo: equalise? + saliency + otsu + blobs + grey + ROI SGM + localise",
            t,
            json!({
                "model": pipeline.preset().model.id(),
                "boxes": result.hazards.len(),
                "placed": placed,
                "matched_pct": (1e3 * result.matched_px as f64 / (w * h) as f64).round() / 10.0,
            }),
        );
        if stage == "frame_total" {
            let windows: Vec<[u32; 4]> = result.kept_blobs().map(|b| b.bbox).collect();
            let p = pipeline.preset().stereo.clone();
            let wins = windows_for_boxes(&windows, w, h, p.roi_margin_px as usize, p.num_disparities as usize);
            let t = time_stage(runs("disparity_sgm_roi"), warm, || {
                sgm.windows(&gl, &gr, &p, &wins, &mut disp);
            });
            emit(
                "disparity_sgm_roi",
                "cairn SGM over the frame_total boxes' regions of interest",
                t,
                json!({"windows": wins.len()}),
            );
            let t = time_stage(runs("points3d"), warm, || pipeline.relocalise(&mut result));
            emit(
                "points3d",
                "disparity at box centres (median fallback) + 3D + size + filters",
                t,
                json!({"boxes": result.hazards.len()}),
            );
        }
    }
    Ok(())
}

fn bench_image(args: &BenchArgs, name: &str, img: &dyn RgbSource, lines: &mut Vec<String>) -> anyhow::Result<()> {
    let (w, h) = img.size();
    let mut emit = emitter(args, name, (w, h), lines);
    let warm = args.warmup;
    // A stage left out by --only is run zero times and not printed.
    let runs = |stage: &str| if args.wants(stage) { args.runs.max(1) } else { 0 };

    let mut eq = RgbBytes::default();
    equalise_rgb_into(img, None, &mut eq);
    emit(
        "equalize_rgb",
        "per-channel 256-bin equalisation, f32 planes in, 8-bit planes out",
        time_stage(runs("equalize_rgb"), warm, || equalise_rgb_into(img, None, &mut eq)),
        json!({}),
    );

    let widths: Vec<WorkingWidth> = [64u32, 128, 256]
        .into_iter()
        .filter(|&n| n as usize <= w)
        .map(WorkingWidth::Px)
        .chain([WorkingWidth::Full])
        .collect();
    let mut full = FullMap::new();
    let mut sr_w64 = Plane::default();
    let mut out = Plane::default();
    for ww in &widths {
        let (ew, eh) = ww.size_for(w, h).map_err(anyhow::Error::msg)?;
        let mut sr = SpectralModel::new(SpectralParams { working_width: *ww, ..SpectralParams::default() });
        full.compute(&mut sr, &eq, &mut out).map_err(anyhow::Error::msg)?;
        if *ww == WorkingWidth::Px(64) {
            sr_w64 = out.clone();
        }
        let id = format!("saliency_sr_{}", ww.tag());
        let t = time_stage(runs(&id), warm, || {
            let _ = full.compute(&mut sr, &eq, &mut out);
        });
        emit(&id, "spectral residual, realfft", t, json!({"work_w": ew, "work_h": eh}));

        let mut rud = RudinacModel::new(RudinacParams { working_width: *ww, ..RudinacParams::default() });
        let id = format!("saliency_rudinac_{}", ww.tag());
        let t = time_stage(runs(&id), warm, || {
            let _ = full.compute(&mut rud, &eq, &mut out);
        });
        emit(
            &id,
            "3-channel spectral residual, realfft",
            t,
            json!({"work_w": ew, "work_h": eh, "weights": vec![1.0 / 3.0; 3]}),
        );
    }
    let mut itti = IttiModel::default();
    let t = time_stage(runs("saliency_itti"), warm, || {
        let _ = full.compute(&mut itti, &eq, &mut out);
    });
    emit(
        "saliency_itti",
        "Itti-Koch-Niebur 1998, 42 feature maps, 9-level pyramids",
        t,
        json!({"feature_maps": 42, "pyramid_levels": 9}),
    );

    if sr_w64.is_empty() {
        sr_w64 = out.clone();
    }

    let mut binary = BinaryMap::default();
    threshold_into(&sr_w64, ThresholdMode::Otsu, None, &mut binary);
    emit(
        "otsu_u8",
        "256-bin Otsu on the [0,1] map + binary map",
        time_stage(runs("otsu_u8"), warm, || {
            threshold_into(&sr_w64, ThresholdMode::Otsu, None, &mut binary);
        }),
        json!({"saliency": "sr_w64"}),
    );

    // The peer keeps components of area >= 0.05 % of the image.
    let min_area = ((0.0005 * (w * h) as f64) as u32).max(1);
    let limits = BlobLimits { min_area_px: min_area, max_area_px: None };
    let mut finder = BlobFinder::default();
    let mut blobs = Vec::new();
    finder.find(&binary, &sr_w64, &limits, &mut blobs);
    let n_components = blobs.len();
    emit(
        "connected_components",
        "run-length 8-connected labelling + per-blob stats",
        time_stage(runs("connected_components"), warm, || finder.find(&binary, &sr_w64, &limits, &mut blobs)),
        json!({"components": n_components}),
    );

    for (stage, model) in
        [("detect_total", ModelKind::SpectralResidual), ("detect_total_rudinac_w64", ModelKind::Rudinac)]
    {
        let preset = Preset { model, equalise: true, blobs: limits.clone(), ..Preset::default() };
        let mut pipeline = Pipeline::new(preset);
        let mut result = FrameResult::default();
        let t = time_stage(runs(stage), warm, || {
            let _ = pipeline.run(img, false, &mut result);
        });
        let kept = result.kept_blobs().count();
        emit(
            stage,
            "equalise + saliency w64 + otsu + blobs (Pipeline::run)",
            t,
            json!({"saliency": format!("{}_w64", model.id()), "boxes": kept, "min_area": min_area}),
        );
    }

    // The instance stage on top of the peer's chain, as faster_hazcam.ron runs it (without its
    // mask): the contrast maps, the split, the score, and the whole chain.
    let hazcam = shipped_hazcam()?;
    let instances = cairn::segment::InstanceParams { enabled: true, ..hazcam.instances };
    let preset = Preset {
        model: ModelKind::SpectralResidual,
        equalise: true,
        blobs: limits.clone(),
        instances: instances.clone(),
        ..Preset::default()
    };
    let mut pipeline = Pipeline::new(preset);
    let mut result = FrameResult::default();
    let _ = pipeline.run(img, false, &mut result);
    let mut finder = cairn::segment::InstanceFinder::default();
    let mut maps = cairn::segment::InstanceMaps::default();
    emit(
        "instances_contrast",
        "full-resolution local contrast, two passes (InstanceFinder::contrast)",
        time_stage(runs("instances_contrast"), warm, || finder.contrast(img, &instances, None, &mut maps)),
        json!({}),
    );
    // The maps the split reads, also when only the split's stages are timed (`--only`).
    finder.contrast(img, &instances, None, &mut maps);
    let mut ids = Vec::new();
    // The split without the shaded faces joined, then with them (the preset's `shade_join`): the
    // difference is the join's cost.
    let unjoined = cairn::segment::InstanceParams { shade_join: 0.0, ..instances.clone() };
    for (stage, what, params) in [
        (
            "instances_split",
            "hysteresis, hole filling, distance transform, watershed split, features (InstanceFinder::candidates)",
            &unjoined,
        ),
        (
            "instances_split_shade_join",
            "instances_split with each lit face joined to its shaded face (shade_join)",
            &instances,
        ),
    ] {
        finder.forget_contrast_regions();
        let n = finder.candidates(&maps, &result.saliency, &result.binary, None, params, &mut ids).len();
        emit(
            stage,
            what,
            time_stage(runs(stage), warm, || {
                // Split again each run, as on a new frame (the finder keeps the split regions of
                // the same maps for a saliency change).
                finder.forget_contrast_regions();
                let _ = finder.candidates(&maps, &result.saliency, &result.binary, None, params, &mut ids);
            }),
            json!({"candidates": n, "shade_join": params.shade_join}),
        );
    }
    // The candidates again from the regions split above: what a weight or threshold change in
    // the workbench redoes (the salient regions, the gather of each candidate's features).
    emit(
        "instances_candidates_kept",
        "the candidates from the kept contrast regions (InstanceFinder::candidates after a saliency change)",
        time_stage(runs("instances_candidates_kept"), warm, || {
            let _ = finder.candidates(&maps, &result.saliency, &result.binary, None, &instances, &mut ids);
        }),
        json!({}),
    );
    emit(
        "instances_score",
        "the learnt score and cut (Pipeline::rescore)",
        time_stage(runs("instances_score"), warm, || pipeline.rescore(&mut result)),
        json!({}),
    );
    let t = time_stage(runs("detect_total_instances"), warm, || {
        let _ = pipeline.run(img, false, &mut result);
    });
    emit(
        "detect_total_instances",
        "detect_total + the instance stage (Pipeline::run)",
        t,
        json!({"saliency": "sr_w64", "hazards": result.kept_blobs().count()}),
    );
    Ok(())
}

/// `presets/faster_hazcam.ron` as built into the binary: the hazard-camera detector the bench
/// times as shipped.
fn shipped_hazcam() -> anyhow::Result<Preset> {
    Ok(Preset::from_ron(include_str!("../../presets/faster_hazcam.ron"), std::path::Path::new("faster_hazcam.ron"))?)
}
