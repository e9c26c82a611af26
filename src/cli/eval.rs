//! `cairn eval`: pixel scores of saved maps against ground-truth masks.

use std::path::PathBuf;
use std::process::ExitCode;

use cairn::eval::{MaskEval, PixelCounts, evaluate_dirs};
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

fn line(name: &str, c: &PixelCounts) -> String {
    format!("{name:<44} P={:.3} R={:.3} F1={:.3} IoU={:.3}", c.precision(), c.recall(), c.f1(), c.iou())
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
    println!("{:<44} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}", "image", "P", "R", "F1", "IoU", "AUC", "MAE");
    for s in &ev.images {
        let c = &s.counts;
        println!(
            "{:<44} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>7} {:>7}",
            s.stem,
            c.precision(),
            c.recall(),
            c.f1(),
            c.iou(),
            fmt_opt(s.auc),
            fmt_opt(s.mae)
        );
    }
    println!();
    println!("{}", line(&format!("pooled over {} images", ev.images.len()), &ev.pooled));
    println!("{}", line("reference: whole image marked rock", &ev.all_rock));
    println!(
        "{}",
        line(
            "reference: nothing marked",
            &PixelCounts { fn_: ev.all_rock.tp, tn: ev.all_rock.fp, ..PixelCounts::default() }
        )
    );
    println!(
        "mean per-image F1={:.3}  mean AUC={}  mean MAE={}",
        ev.mean_f1(),
        fmt_opt(ev.mean_auc()),
        fmt_opt(ev.mean_mae())
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&ev)?;
        write_atomic(path, text.as_bytes(), Overwrite::Yes)?;
    }
    println!(
        "F1_pix={:.4} P_pix={:.4} R_pix={:.4} IoU_pix={:.4} AUC={}",
        ev.pooled.f1(),
        ev.pooled.precision(),
        ev.pooled.recall(),
        ev.pooled.iou(),
        ev.mean_auc().map_or_else(|| "nan".into(), |v| format!("{v:.4}"))
    );
    Ok(ExitCode::SUCCESS)
}
