//! The `cairn` command line: run the detector, benchmark it, score it.

mod cli;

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

fn main() -> ExitCode {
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
