//! `cairn eval`: pixel scores of saved maps against ground-truth masks.

use std::path::PathBuf;
use std::process::ExitCode;

use cairn::eval::{MaskEval, ObjectCounts, PixelCounts, evaluate_dirs};
use cairn::preset::{Overwrite, write_atomic};
use clap::Args;

/// Arguments of `cairn eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Folder of ground-truth masks, `<stem>.png`.
    #[arg(long)]
    pub truth: PathBuf,
    /// Folder written by `cairn run --save-maps`.
    #[arg(long)]
    pub predictions: PathBuf,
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
    let ev: MaskEval = evaluate_dirs(&args.truth, &args.predictions)?;
    for s in &ev.skipped {
        eprintln!("cairn: skipped {s}");
    }
    if ev.images.is_empty() {
        anyhow::bail!("{}: no prediction matched a mask in {}", args.predictions.display(), args.truth.display());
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
