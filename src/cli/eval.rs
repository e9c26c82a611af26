//! `cairn eval`: pixel scores of saved maps against ground-truth masks.

use std::path::PathBuf;
use std::process::ExitCode;

use cairn::eval::sequence::{Targets, evaluate_sequence};
use cairn::eval::{MaskEval, ObjectCounts, PixelCounts, evaluate_dirs};
use cairn::preset::{Overwrite, write_atomic};
use clap::Args;

/// Arguments of `cairn eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Folder of ground-truth masks, `<stem>.png`.
    #[arg(long, required_unless_present = "input", requires = "predictions")]
    pub truth: Option<PathBuf>,
    /// Folder written by `cairn run --save-maps`.
    #[arg(long, requires = "truth")]
    pub predictions: Option<PathBuf>,
    /// A synthetic sequence with `truth/` (from `cairn synth`): score hazards against it.
    #[arg(long, conflicts_with = "truth", requires = "hazards")]
    pub input: Option<PathBuf>,
    /// The JSONL that `cairn run --out` wrote for `--input`.
    #[arg(long, requires = "input")]
    pub hazards: Option<PathBuf>,
    /// The `--save-maps` folder of that run: adds disparity scores for full-frame runs.
    #[arg(long, requires = "input")]
    pub maps: Option<PathBuf>,
    /// The preset of that run: its hazard limits (min diameter, max range) pick the rocks that
    /// count.
    #[arg(long, requires = "input")]
    pub preset: Option<PathBuf>,
    /// Also write the scores as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.3}"))
}

fn line(name: &str, c: &PixelCounts, o: &ObjectCounts, images: usize) -> String {
    format!(
        "{name:<36} pixels P={:.3} R={:.3} F1={:.3} IoU={:.3} | objects P={:.3} R={:.3} F1={:.3} FP/img={:.2}",
        c.precision(),
        c.recall(),
        c.f1(),
        c.iou(),
        o.precision(),
        o.recall(),
        o.f1(),
        o.fp as f64 / images.max(1) as f64
    )
}

/// `cairn eval`.
pub fn eval(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    if let (Some(seq), Some(hazards)) = (&args.input, &args.hazards) {
        return eval_sequence(args, seq, hazards);
    }
    let (Some(truth), Some(predictions)) = (&args.truth, &args.predictions) else {
        anyhow::bail!("give --truth and --predictions, or --input and --hazards");
    };
    let ev: MaskEval = evaluate_dirs(truth, predictions)?;
    for s in &ev.skipped {
        eprintln!("cairn: skipped {s}");
    }
    if ev.images.is_empty() {
        anyhow::bail!("{}: no prediction matched a mask in {}", predictions.display(), truth.display());
    }
    let n = ev.images.len();
    println!(
        "{:<44} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>5} {:>5} {:>5}",
        "image", "P_pix", "R_pix", "F1_pix", "IoU", "AUC", "MAE", "rocks", "found", "FP"
    );
    for s in &ev.images {
        let c = &s.counts;
        let o = &s.objects;
        println!(
            "{:<44} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6} {:>6} {:>5} {:>5} {:>5}",
            s.stem,
            c.precision(),
            c.recall(),
            c.f1(),
            c.iou(),
            fmt_opt(s.auc),
            fmt_opt(s.mae),
            o.tp + o.fn_,
            o.tp,
            o.fp
        );
    }
    println!();
    println!("{}", line(&format!("all {n} images"), &ev.pooled, &ev.objects, n));
    let h = &ev.hazard_objects;
    println!(
        "{:<36} objects P={:.3} R={:.3} F1={:.3} FP/img={:.2}",
        "hazard-sized (>= 1 % of the image)",
        h.precision(),
        h.recall(),
        h.f1(),
        h.fp as f64 / n.max(1) as f64
    );
    println!("{}", line("reference: whole image marked rock", &ev.all_rock.pixels, &ev.all_rock.objects, n));
    println!("{}", line("reference: nothing marked", &ev.nothing.pixels, &ev.nothing.objects, n));
    println!(
        "mean per-image pixel F1={:.3}  mean AUC={}  mean MAE={}",
        ev.mean_f1(),
        fmt_opt(ev.mean_auc()),
        fmt_opt(ev.mean_mae())
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&ev)?;
        write_atomic(path, text.as_bytes(), Overwrite::Yes)?;
    }
    println!(
        "F1_obj={:.4} F1_pix={:.4} AUC={} FP_img={:.3}",
        ev.objects.f1(),
        ev.pooled.f1(),
        ev.mean_auc().map_or_else(|| "nan".into(), |v| format!("{v:.4}")),
        ev.fp_per_image()
    );
    Ok(ExitCode::SUCCESS)
}

/// `cairn eval --input SEQ --hazards FILE`.
fn eval_sequence(args: &EvalArgs, seq: &std::path::Path, hazards: &std::path::Path) -> anyhow::Result<ExitCode> {
    let preset = super::load_preset(args.preset.as_deref())?;
    let targets = Targets::for_hazards(&preset.hazard);
    let s = evaluate_sequence(seq, hazards, args.maps.as_deref(), targets)?;
    println!(
        "{} frames; target rocks (>= {} m wide{}, <= {} m away, >= {} px in view): {}",
        s.frames,
        targets.min_diameter_m,
        if targets.min_height_m > 0.0 { format!(", >= {} m high", targets.min_height_m) } else { String::new() },
        targets.max_range_m,
        targets.min_visible_px,
        s.targets
    );
    println!(
        "detection: P={:.3} R={:.3} F1={:.3}, {} matched, {} false positives ({:.2} per frame)",
        s.precision, s.recall, s.f1, s.true_positives, s.false_positives, s.fp_per_frame
    );
    println!("{:<12} {:>5} {:>12} {:>10}", "range", "n", "error (m)", "err/range");
    for b in &s.range_bins {
        let label = if b.to_m.is_finite() { format!("{}-{} m", b.from_m, b.to_m) } else { format!("> {} m", b.from_m) };
        println!("{label:<12} {:>5} {:>12.3} {:>10.3}", b.n, b.mean_err_m, b.mean_rel_err);
    }
    println!(
        "all          {:>5} {:>12.3} {:>10.3}   (median err/range {:.3}; {} matched without a position)",
        s.range_bins.iter().map(|b| b.n).sum::<usize>(),
        s.mean_err_m,
        s.mean_rel_err,
        s.median_rel_err,
        s.matched_without_position
    );
    println!(
        "size: diameter error {:.3} m ({:.1} %, median {:.1} %), height error {:.3} m (median {:.3} m, {:.0} % measured)",
        s.diameter_err_m,
        100.0 * s.diameter_rel_err,
        100.0 * s.diameter_median_rel_err,
        s.height_err_m,
        s.height_median_err_m,
        100.0 * s.measured_height_share
    );
    println!(
        "boxes holding more than one rock: {} of {} matched ({:.1} %)",
        s.multi_rock_boxes,
        s.true_positives,
        if s.true_positives > 0 { 100.0 * s.multi_rock_boxes as f64 / s.true_positives as f64 } else { 0.0 }
    );
    println!("tracking: MOTA {:.3}, IDF1 {:.3}, {} ID switches", s.mota, s.idf1, s.id_switches);
    if let Some(d) = &s.disparity {
        println!(
            "disparity (full-frame runs): bad-1 {:.2} %, bad-2 {:.2} %, mean abs error {:.3} px, {:.1} % matched",
            d.bad1_pct, d.bad2_pct, d.mae_px, d.density_pct
        );
    }
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&s)? + "\n";
        write_atomic(path, text.as_bytes(), Overwrite::Yes)?;
    }
    println!(
        "F1_det={:.3} P={:.3} R={:.3} loc_err_m={:.3} rel_loc_err={:.3} FP_frame={:.2} MOTA={:.3} IDF1={:.3} IDSW={}",
        s.f1, s.precision, s.recall, s.mean_err_m, s.mean_rel_err, s.fp_per_frame, s.mota, s.idf1, s.id_switches
    );
    Ok(ExitCode::SUCCESS)
}
