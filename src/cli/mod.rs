//! The subcommands. `anyhow` lives here and in `main` only; the engine returns `cairn::Error`.

pub mod bench;
pub mod bundled;
pub mod disparity;
pub mod eval;
pub mod run;
pub mod study;
pub mod synth;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use cairn::Preset;

/// Loads `--preset`: a file, or the name of a bundled preset (`faster_hazcam`), or the built-in
/// default when none is given.
pub fn load_preset(path: Option<&Path>) -> anyhow::Result<Preset> {
    Ok(match path {
        Some(p) if !p.exists() => match bundled::preset_text(p) {
            Some((name, text)) => Preset::from_ron(text, Path::new(&name))?,
            None => Preset::load(p)
                .map_err(|e| anyhow::anyhow!("{e} (bundled presets: {})", bundled::preset_names().join(", ")))?,
        },
        Some(p) => Preset::load(p)?,
        None => Preset::builtin(),
    })
}

/// `cairn preset FILE`: validate and print.
pub fn check_preset(file: &Path) -> anyhow::Result<ExitCode> {
    let p = Preset::load(file)?;
    println!("{}", p.to_ron());
    eprintln!("cairn: {} is a valid preset (version {})", file.display(), p.version);
    Ok(ExitCode::SUCCESS)
}

/// The folder holding the bundled demo data: `assets/` of the build tree while it exists, else
/// the copy that [`bundled::data_dir`] unpacks from the binary.
pub fn assets_dir() -> anyhow::Result<PathBuf> {
    bundled::data_dir().map(|d| d.join("assets"))
}
