//! The subcommands. `anyhow` lives here and in `main` only; the engine returns `cairn::Error`.

pub mod bench;
pub mod disparity;
pub mod eval;
pub mod run;
pub mod study;
pub mod synth;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use cairn::Preset;

/// Loads `--preset`, or the built-in default.
pub fn load_preset(path: Option<&Path>) -> anyhow::Result<Preset> {
    Ok(match path {
        Some(p) => Preset::load(p)?,
        None => Preset::default(),
    })
}

/// `cairn preset FILE`: validate and print.
pub fn check_preset(file: &Path) -> anyhow::Result<ExitCode> {
    let p = Preset::load(file)?;
    println!("{}", p.to_ron());
    eprintln!("cairn: {} is a valid preset (version {})", file.display(), p.version);
    Ok(ExitCode::SUCCESS)
}

/// The folder holding the bundled demo data: `assets/` beside the crate, or in the current
/// folder.
pub fn assets_dir() -> PathBuf {
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    if built.is_dir() { built } else { PathBuf::from("assets") }
}
