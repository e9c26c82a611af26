//! `cairn study` and `cairn tune`: the model comparison of Yeomans et al. on a labelled image
//! set, and a coarse coordinate search for the preset that scores best on it.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use cairn::Preset;
use cairn::eval::MaskEval;
use cairn::eval::learn::{Example, candidate_scores, examples_from_sequence, examples_from_set, fit};
use cairn::eval::study::{Labelled, evaluate, evaluate_variants, load_labelled};
use cairn::preset::Overwrite;
use cairn::saliency::{ModelKind, WorkingWidth};
use cairn::segment::{ScoreModel, ThresholdMode};
use clap::Args;

/// Arguments shared by `study` and `tune`.
#[derive(Args, Debug)]
pub struct SetArgs {
    /// Folder of images.
    #[arg(long)]
    pub images: PathBuf,
    /// Folder of ground-truth masks, `<stem>.png`.
    #[arg(long)]
    pub truth: PathBuf,
    /// Preset whose other settings (masks, blob limits …) every variant starts from (without
    /// it: the paper's pipeline, every field's own value).
    #[arg(long)]
    pub base: Option<PathBuf>,
}

/// Arguments of `cairn tune`.
#[derive(Args, Debug)]
pub struct TuneArgs {
    /// Folder of images (with `--truth`).
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Folder of ground-truth masks, `<stem>.png`.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Synthetic sequences with `truth/` (with `--score`; repeat or separate with commas).
    #[arg(long, value_delimiter = ',')]
    pub input: Vec<PathBuf>,
    /// Preset whose other settings every variant starts from (without it: the paper's pipeline
    /// for the saliency search, the built-in default for `--score`).
    #[arg(long)]
    pub base: Option<PathBuf>,
    /// Learn the candidate score of the instance stage (and its cut) from the labelled frames,
    /// instead of searching the saliency parameters.
    #[arg(long)]
    pub score: bool,
    /// Where to save the best preset.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace `--out` if it exists.
    #[arg(long)]
    pub force: bool,
    /// Also tune on each half of the set and score on the other, to show how well the tuning
    /// carries over to images it has not seen.
    #[arg(long)]
    pub cross_check: bool,
    /// With `--score`: rounds of boosted stumps on top of the logistic score (0: the logistic
    /// score alone, for a few labelled frames that more rounds would learn by heart).
    #[arg(long, default_value_t = cairn::eval::learn::BOOST_ROUNDS)]
    pub boost_rounds: usize,
    /// With `--score`: each boosting round's depth: 1, a stump (one split of one feature); 2, a
    /// split and a split of each of its sides, which learns pairs of features (a dark, unshaded
    /// region is a shadow where it is flat; README, "Boosting rounds of depth two").
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub tree_depth: u8,
}

fn row(name: &str, ev: &MaskEval) -> String {
    format!(
        "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.3} |",
        ev.objects.f1(),
        ev.objects.precision(),
        ev.objects.recall(),
        ev.hazard_objects.recall(),
        ev.pooled.f1(),
        ev.mean_auc().unwrap_or(f64::NAN),
        ev.fp_per_image(),
        ev.objective()
    )
}

const HEADER: &str = "| configuration | F1 obj | P obj | R obj | R hazard | F1 pix | AUC | FP/img | objective |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|";

/// The variants of the study: each model at the paper's settings, with and without equalisation.
fn study_variants(base: &Preset) -> Vec<(String, Preset)> {
    let mut v = Vec::new();
    for eq in [false, true] {
        let tag = if eq { "eq" } else { "raw" };
        let mut p = base.clone();
        p.equalise = eq;
        p.model = ModelKind::Itti;
        v.push((format!("Itti, {tag}"), p.clone()));
        for ww in [WorkingWidth::Px(64), WorkingWidth::Px(256)] {
            p.model = ModelKind::SpectralResidual;
            p.spectral.working_width = ww;
            v.push((format!("spectral residual {}, {tag}", ww.tag()), p.clone()));
        }
        for ww in [WorkingWidth::Px(64), WorkingWidth::Px(256), WorkingWidth::Full] {
            p.model = ModelKind::Rudinac;
            p.rudinac.working_width = ww;
            v.push((format!("Rudinac {}, {tag}", ww.tag()), p.clone()));
        }
    }
    v
}

fn load(args: &SetArgs) -> anyhow::Result<(Vec<Labelled>, Preset)> {
    // Without `--base` the study and the saliency search start from the paper's pipeline (the
    // field defaults, the instance stage off), not the built-in default: they compare and tune
    // the saliency models, and the README's tables come from this.
    let base = match args.base.as_deref() {
        Some(p) => super::load_preset(Some(p))?,
        None => Preset::default(),
    };
    let t = Instant::now();
    let set = load_labelled(&args.images, &args.truth)?;
    eprintln!("cairn: {} labelled images loaded in {:.1} s", set.len(), t.elapsed().as_secs_f64());
    Ok((set, base))
}

/// `cairn study`.
pub fn study(args: &SetArgs) -> anyhow::Result<ExitCode> {
    let (set, base) = load(args)?;
    println!("{HEADER}");
    for (name, p) in study_variants(&base) {
        let ev = evaluate(&p, &set)?;
        println!("{}", row(&name, &ev));
    }
    let all = evaluate(&base, &set)?;
    println!(
        "| reference: whole image marked | {:.3} | | | | {:.3} | | | |",
        all.all_rock.objects.f1(),
        all.all_rock.pixels.f1()
    );
    Ok(ExitCode::SUCCESS)
}

/// One axis of the search: a name and the variants of the current preset along it.
type Axis = (&'static str, fn(&Preset) -> Vec<Preset>);

fn weight_grid() -> Vec<[f32; 3]> {
    // The simplex in steps of a quarter: 15 weight triples.
    let mut g = Vec::new();
    for a in 0..=4 {
        for b in 0..=(4 - a) {
            g.push([a as f32 / 4.0, b as f32 / 4.0, (4 - a - b) as f32 / 4.0]);
        }
    }
    g
}

fn axes() -> Vec<Axis> {
    vec![
        ("model and equalisation", |p| {
            let mut v = Vec::new();
            for model in [ModelKind::SpectralResidual, ModelKind::Rudinac, ModelKind::Itti] {
                for eq in [false, true] {
                    v.push(Preset { model, equalise: eq, ..p.clone() });
                }
            }
            v
        }),
        ("working width", |p| {
            [32u32, 64, 128, 256]
                .into_iter()
                .map(|n| {
                    let mut q = p.clone();
                    q.spectral.working_width = WorkingWidth::Px(n);
                    q.rudinac.working_width = WorkingWidth::Px(n);
                    q
                })
                .collect()
        }),
        ("channel weights", |p| {
            weight_grid()
                .into_iter()
                .filter(|w| w.iter().sum::<f32>() > 0.0)
                .map(|[a, b, c]| {
                    let mut q = p.clone();
                    match p.model {
                        ModelKind::Rudinac => (q.rudinac.w_i, q.rudinac.w_rg, q.rudinac.w_by) = (a, b, c),
                        ModelKind::Itti => (q.itti.w_i, q.itti.w_c, q.itti.w_o) = (a, b, c),
                        ModelKind::SpectralResidual => {}
                    }
                    q
                })
                .collect()
        }),
        ("threshold", |p| {
            [-0.25f32, -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.2]
                .into_iter()
                .map(|o| Preset {
                    threshold: if o == 0.0 { ThresholdMode::Otsu } else { ThresholdMode::OtsuOffset(o) },
                    ..p.clone()
                })
                .collect()
        }),
        ("minimum blob area", |p| {
            [50u32, 150, 400, 1000]
                .into_iter()
                .map(|a| {
                    let mut q = p.clone();
                    q.blobs.min_area_px = a;
                    q
                })
                .collect()
        }),
    ]
}

/// Coordinate search: each axis in turn keeps its best variant; two rounds.
fn search(start: &Preset, set: &[Labelled], verbose: bool) -> anyhow::Result<(Preset, MaskEval)> {
    let mut best = start.clone();
    let mut best_ev = evaluate(&best, set)?;
    for round in 1..=2 {
        for (name, variants) in axes() {
            for cand in variants(&best) {
                if cand == best {
                    continue;
                }
                let ev = evaluate(&cand, set)?;
                if ev.objective() > best_ev.objective() + 1e-9 {
                    best = cand;
                    best_ev = ev;
                }
            }
            if verbose {
                eprintln!("cairn: round {round}, {name}: objective {:.4}", best_ev.objective());
            }
        }
    }
    Ok((best, best_ev))
}

/// `cairn tune`.
pub fn tune(args: &TuneArgs) -> anyhow::Result<ExitCode> {
    if args.out.exists() && !args.force {
        anyhow::bail!("{}: exists; choose another name or pass --force to replace it", args.out.display());
    }
    if args.score {
        return tune_score(args);
    }
    let (Some(images), Some(truth)) = (&args.images, &args.truth) else {
        anyhow::bail!("cairn tune needs --images and --truth (or --score with --input sequences)");
    };
    let set_args = SetArgs { images: images.clone(), truth: truth.clone(), base: args.base.clone() };
    let (set, base) = load(&set_args)?;
    let start_ev = evaluate(&base, &set)?;
    println!("{HEADER}");
    println!("{}", row("starting preset", &start_ev));
    if args.cross_check {
        let (a, b) = halves(&set);
        for (name, train, test) in [("even", &a, &b), ("odd", &b, &a)] {
            let (p, _) = search(&base, train, false)?;
            let before = evaluate(&base, test)?;
            let after = evaluate(&p, test)?;
            println!(
                "{}",
                row(
                    &format!(
                        "starting preset on the {} half it was not tuned on",
                        if name == "even" { "odd" } else { "even" }
                    ),
                    &before
                )
            );
            println!("{}", row(&format!("tuned on the {name} half, scored on the other"), &after));
        }
    }
    let (best, ev) = search(&base, &set, true)?;
    println!("{}", row("tuned on the whole set", &ev));
    best.save(&args.out, if args.force { Overwrite::Yes } else { Overwrite::No })?;
    eprintln!("cairn: tuned preset written to {}", args.out.display());
    println!("{}", best.to_ron());
    Ok(ExitCode::SUCCESS)
}

/// Even and odd items.
fn halves<T: Clone>(items: &[T]) -> (Vec<T>, Vec<T>) {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for (i, item) in items.iter().enumerate() {
        if i % 2 == 0 { a.push(item.clone()) } else { b.push(item.clone()) }
    }
    (a, b)
}

/// `base` with the instance stage on under `model` and its cut.
fn with_score(base: &Preset, model: ScoreModel, cut: f32) -> Preset {
    let mut p = base.clone();
    p.instances.enabled = true;
    p.instances.score = Some(model);
    p.instances.min_score = cut;
    p
}

/// On an image set the cut is the one with the best objective (mean of object and pixel F1)
/// over the training images, which is what the set is scored by; elsewhere `cut` stands.
fn best_cut_on_images(base: &Preset, model: &ScoreModel, cut: f32, images: &[Labelled]) -> anyhow::Result<f32> {
    if images.is_empty() {
        return Ok(cut);
    }
    // Each image runs once; every other cut only re-scores its candidates.
    let cuts: Vec<f32> = (1..20).map(|k| k as f32 * 0.05).collect();
    let variants: Vec<Preset> = cuts.iter().map(|&c| with_score(base, model.clone(), c)).collect();
    let evs = evaluate_variants(&with_score(base, model.clone(), cut), &variants, images)?;
    let mut best = (cut, evs[0].objective());
    for (&c, ev) in cuts.iter().zip(&evs[1..]) {
        if ev.objective() > best.1 + 1e-9 {
            best = (c, ev.objective());
        }
    }
    Ok(best.0)
}

/// `cairn tune --score`: the candidate score learnt from an image set's masks and/or sequences'
/// truth ids, cross-checked on held-back halves.
fn tune_score(args: &TuneArgs) -> anyhow::Result<ExitCode> {
    let base = super::load_preset(args.base.as_deref())?;
    let t = Instant::now();
    let set = match (&args.images, &args.truth) {
        (Some(images), Some(truth)) => load_labelled(images, truth)?,
        (None, None) => Vec::new(),
        _ => anyhow::bail!("--images and --truth go together"),
    };
    if set.is_empty() && args.input.is_empty() {
        anyhow::bail!("cairn tune --score needs --images and --truth, or --input sequences with truth/");
    }
    // Groups of examples: one per image, and one per sequence (its frames share their rocks, so
    // a sequence is held back whole).
    let mut groups: Vec<Vec<Example>> = examples_from_set(&base, &set)?;
    let n_images = groups.len();
    for seq in &args.input {
        let frames = examples_from_sequence(&base, seq)?;
        if args.input.len() == 1 {
            // One sequence: its first and second halves are the two groups to cross-check.
            let half = frames.len().div_ceil(2);
            groups.push(frames[..half].concat());
            groups.push(frames[half..].concat());
        } else {
            groups.push(frames.concat());
        }
    }
    let all: Vec<Example> = groups.concat();
    let rocks = all.iter().filter(|e| e.1).count();
    eprintln!(
        "cairn: {} candidates ({} on rocks) from {} images and {} sequences in {:.1} s",
        all.len(),
        rocks,
        n_images,
        args.input.len(),
        t.elapsed().as_secs_f64()
    );
    if args.cross_check {
        let (a, b) = halves(&groups);
        let (set_a, set_b) = halves(&set);
        println!("| trained on | scored on | cut | P cand | R cand | F1 cand |\n|---|---|---:|---:|---:|---:|");
        let mut rows = Vec::new();
        for (name, train, test, test_set) in [("even", &a, &b, &set_b), ("odd", &b, &a, &set_a)] {
            let Some((model, cut)) = fit(&train.concat(), args.boost_rounds, usize::from(args.tree_depth)) else {
                anyhow::bail!("the {name} half holds only one class of candidate: label more frames");
            };
            let train_set = if name == "even" { &set_a } else { &set_b };
            let cut = if n_images == groups.len() { best_cut_on_images(&base, &model, cut, train_set)? } else { cut };
            let (p, r, f1) = candidate_scores(&model, cut, &test.concat());
            println!("| {name} half | the other | {cut:.2} | {p:.3} | {r:.3} | {f1:.3} |");
            if !test_set.is_empty() && n_images == groups.len() {
                rows.push((name, evaluate(&with_score(&base, model, cut), test_set)?));
            }
        }
        if !rows.is_empty() {
            println!("{HEADER}");
            for (name, ev) in rows {
                println!("{}", row(&format!("trained on the {name} half, scored on the other"), &ev));
            }
        }
    }
    let Some((model, cut)) = fit(&all, args.boost_rounds, usize::from(args.tree_depth)) else {
        anyhow::bail!("the labelled frames hold only one class of candidate: label more frames");
    };
    let cut = if args.input.is_empty() { best_cut_on_images(&base, &model, cut, &set)? } else { cut };
    let (p, r, f1) = candidate_scores(&model, cut, &all);
    eprintln!("cairn: score cut {cut:.2}; on the training candidates P {p:.3} R {r:.3} F1 {f1:.3}");
    let best = with_score(&base, model, cut);
    if !set.is_empty() {
        println!("{HEADER}");
        println!("{}", row("starting preset", &evaluate(&base, &set)?));
        println!("{}", row("with the learnt score, on the whole set", &evaluate(&best, &set)?));
    }
    best.save(&args.out, if args.force { Overwrite::Yes } else { Overwrite::No })?;
    eprintln!("cairn: preset with the learnt score written to {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}
