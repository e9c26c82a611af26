//! The demo data (`assets/demo`) and the presets (`presets/`), built into the binary, so a
//! `cairn` installed with `cargo install` runs `cairn demo`, the workbench demo and
//! `--preset faster_hazcam` from any folder with the build tree gone.
//!
//! While the build tree exists its files are used (edits show at once). Otherwise the bundle
//! is unpacked once into `$CAIRN_DATA_DIR`, or `$XDG_DATA_HOME/cairn/<version>` (by default
//! `~/.local/share/cairn/<version>`): written to a temporary folder beside it and renamed into
//! place, so a second process never sees half of it.

use std::path::{Path, PathBuf};

use anyhow::Context;
use include_dir::{Dir, include_dir};

static DEMO: Dir<'static> = include_dir!("$CARGO_MANIFEST_DIR/assets/demo");
static PRESETS: Dir<'static> = include_dir!("$CARGO_MANIFEST_DIR/presets");

/// The folder holding `assets/demo` and `presets/`.
pub fn data_dir() -> anyhow::Result<PathBuf> {
    if let Some(d) = std::env::var_os("CAIRN_DATA_DIR").filter(|d| !d.is_empty()) {
        return unpacked(&PathBuf::from(d));
    }
    let tree = Path::new(env!("CARGO_MANIFEST_DIR"));
    if tree.join("assets/demo").is_dir() && tree.join("presets").is_dir() {
        return Ok(tree.to_path_buf());
    }
    let base = std::env::var_os("XDG_DATA_HOME")
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/share")))
        .context("cannot find a folder for cairn's demo data: set CAIRN_DATA_DIR, XDG_DATA_HOME or HOME")?;
    unpacked(&base.join("cairn").join(env!("CARGO_PKG_VERSION")))
}

/// `dir` with the bundle in it, unpacked now if it is not there yet.
fn unpacked(dir: &Path) -> anyhow::Result<PathBuf> {
    let stamp = dir.join(".cairn-bundle");
    if stamp.is_file() {
        return Ok(dir.to_path_buf());
    }
    if dir.exists() {
        // A folder without the stamp (a user's): never unpack over it. An empty one is taken.
        if !std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_none()) {
            anyhow::bail!("{}: exists but is not cairn's demo data; move it away or set CAIRN_DATA_DIR", dir.display());
        }
        let _ = std::fs::remove_dir(dir);
    }
    let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent)
        .with_context(|| format!("{}: cannot create the folder for cairn's demo data", parent.display()))?;
    let tmp = parent.join(format!(".cairn-unpack-{}", std::process::id()));
    let write = || -> std::io::Result<()> {
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)?;
        }
        extract(&DEMO, &tmp.join("assets/demo"))?;
        extract(&PRESETS, &tmp.join("presets"))?;
        std::fs::write(tmp.join(".cairn-bundle"), env!("CARGO_PKG_VERSION"))
    };
    if let Err(e) = write() {
        let _ = std::fs::remove_dir_all(&tmp);
        anyhow::bail!("{}: cannot unpack cairn's demo data: {e}", tmp.display());
    }
    if let Err(e) = std::fs::rename(&tmp, dir) {
        let _ = std::fs::remove_dir_all(&tmp);
        // Another process may have unpacked it first.
        if !stamp.is_file() {
            anyhow::bail!("{}: cannot unpack cairn's demo data: {e}", dir.display());
        }
    }
    Ok(dir.to_path_buf())
}

fn extract(d: &Dir<'_>, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for f in d.files() {
        let name = f.path().file_name().map_or_else(PathBuf::new, PathBuf::from);
        std::fs::write(to.join(name), f.contents())?;
    }
    for sub in d.dirs() {
        let name = sub.path().file_name().map_or_else(PathBuf::new, PathBuf::from);
        extract(sub, &to.join(name))?;
    }
    Ok(())
}

/// A bundled preset named by `p` (`faster_hazcam` or `faster_hazcam.ron`, no folder): its
/// file name and text.
pub fn preset_text(p: &Path) -> Option<(String, &'static str)> {
    if p.components().count() != 1 {
        return None;
    }
    let name = p.to_string_lossy();
    let file = if name.ends_with(".ron") { name.into_owned() } else { format!("{name}.ron") };
    PRESETS.get_file(&file).and_then(|f| f.contents_utf8()).map(|t| (file, t))
}

/// The bundled presets' names.
pub fn preset_names() -> Vec<String> {
    let mut v: Vec<String> =
        PRESETS.files().filter_map(|f| f.path().file_stem().map(|s| s.to_string_lossy().into_owned())).collect();
    v.sort();
    v
}
