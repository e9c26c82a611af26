//! The `cairn` command line: run the detector, benchmark it, score it.

mod cli;

/// mimalloc instead of the system allocator: with `--jobs 2` glibc's malloc mapped and unmapped
/// each frame's large buffers (the kernel's time went from 1 % to 8 % of the run) and two jobs
/// ran at 1.72-1.82× one; see README, `--jobs`.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Saliency-based rock hazard detection for planetary rover images.
#[derive(Parser, Debug)]
#[command(name = "cairn", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Open the tuning workbench on an image, a folder of images or a stereo sequence (the
    /// bundled demo, or the last source, when none is given). The default with no command.
    #[cfg(feature = "gui")]
    Gui(GuiArgs),
    /// Run the detector on the bundled demo without a window and say where the results went.
    Demo,
    /// Detect hazards in an image or a folder of images.
    Run(cli::run::RunArgs),
    /// Time each stage and print JSON lines comparable with the OpenCV peer.
    Bench(cli::bench::BenchArgs),
    /// Full-frame left disparity of a rectified pair (PFM), optionally scored against truth.
    Disparity(cli::disparity::DisparityArgs),
    /// Render a synthetic Mars-yard stereo sequence with ground truth.
    Synth(cli::synth::SynthArgs),
    /// Score binary and saliency maps against ground-truth masks.
    Eval(cli::eval::EvalArgs),
    /// Score each saliency model, with and without equalisation, on a labelled image set.
    Study(cli::study::SetArgs),
    /// Search for the preset that scores best on a labelled image set.
    Tune(cli::study::TuneArgs),
    /// Check a preset file and print it with every default filled in.
    Preset {
        /// The preset to check.
        file: PathBuf,
    },
}

/// Arguments of `cairn gui`.
#[cfg(feature = "gui")]
#[derive(clap::Args, Debug, Default)]
struct GuiArgs {
    /// An image, a folder of images, a stereo sequence folder or a ROS 2 bag (`.mcap`, its
    /// topics found as `cairn run` finds them).
    path: Option<PathBuf>,
    /// Start from this preset instead of the parameters remembered from the last session.
    #[arg(long)]
    preset: Option<PathBuf>,
    /// Pin this preset as B and show A and B side by side.
    #[arg(long)]
    compare: Option<PathBuf>,
    /// The view to show first.
    #[arg(long, value_enum)]
    view: Option<GuiView>,
    /// The frame to show first.
    #[arg(long)]
    frame: Option<usize>,
}

/// Views `cairn gui --view` can open on.
#[cfg(feature = "gui")]
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum GuiView {
    Hazards,
    Input,
    Saliency,
    Binary,
    Disparity,
    Contrast,
    Instances,
    Height,
    FeatureGrid,
    Compare,
}

#[cfg(feature = "gui")]
fn gui(args: GuiArgs) -> anyhow::Result<ExitCode> {
    use cairn::gui::View;
    if let Some(p) = &args.path
        && !p.exists()
    {
        // The window shows the fault too; say it here for a mistyped path on the command line.
        eprintln!("cairn: {}: no such file or folder (the workbench shows the error)", p.display());
    }
    let view = args.view.map(|v| match v {
        GuiView::Hazards => View::Hazards,
        GuiView::Input => View::Input,
        GuiView::Saliency => View::Saliency,
        GuiView::Binary => View::Binary,
        GuiView::Disparity => View::Disparity,
        GuiView::Contrast => View::Contrast,
        GuiView::Instances => View::Instances,
        GuiView::Height => View::Height,
        GuiView::FeatureGrid => View::FeatureGrid,
        GuiView::Compare => View::Compare,
    });
    let launch = cairn::gui::Launch {
        path: args.path,
        demo: cli::assets_dir()?.join("demo/sequence"),
        preset: args.preset,
        compare: args.compare,
        view,
        frame: args.frame,
    };
    cairn::gui::run(launch).map_err(|e| {
        anyhow::anyhow!(
            "cannot open the workbench window ({e}); without a display, `cairn demo` and `cairn run` work headless"
        )
    })?;
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    // Freed memory kept until exit (`cairn::allocator`; `MIMALLOC_PURGE_DELAY` overrides).
    cairn::allocator::keep_freed_memory();
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Run(args)) => cli::run::run(&args),
        Some(Command::Bench(args)) => cli::bench::bench(&args),
        Some(Command::Eval(args)) => cli::eval::eval(&args),
        Some(Command::Disparity(args)) => cli::disparity::disparity(&args),
        Some(Command::Synth(args)) => cli::synth::synth(&args),
        Some(Command::Study(args)) => cli::study::study(&args),
        Some(Command::Tune(args)) => cli::study::tune(&args),
        Some(Command::Preset { file }) => cli::check_preset(&file),
        Some(Command::Demo) => cli::run::demo(),
        #[cfg(feature = "gui")]
        Some(Command::Gui(args)) => gui(args),
        #[cfg(feature = "gui")]
        None => gui(GuiArgs::default()),
        #[cfg(not(feature = "gui"))]
        None => cli::run::demo(),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("cairn: {e:#}");
            ExitCode::FAILURE
        }
    }
}
