//! Presets: every parameter of the detector as plain data, saved as RON.
//!
//! Loading checks the text strictly (unknown fields, wrong types) and then the values (weights
//! finite and non-negative, not all zero, sizes in range, a version this program knows), and
//! every error names the file and, where it applies, the line and column. Saving writes a
//! temporary file beside the target, syncs it and renames it over the target, so a crash never
//! leaves half a preset.
//!
//! Two defaults: [`Preset::default`] is every field's own value (what a field left out of a
//! file takes: the paper's saliency pipeline, the instance stage off), and [`Preset::builtin`] is
//! `presets/default.ron`, built into the library: what `cairn run`, the workbench and the Python
//! binding use when no preset is given (the instance stage on, with a score learnt on real and
//! generated scenes).

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hazard::HazardParams;
use crate::preprocess::Region;
use crate::saliency::{IttiParams, ModelKind, RudinacParams, SpectralParams, WorkingWidth};
use crate::segment::{BlobLimits, InstanceParams, ThresholdMode};
use crate::stereo::StereoParams;
use crate::track::TrackParams;

/// The preset format version this program writes and the newest it reads.
pub const PRESET_VERSION: u32 = 1;

/// Every parameter of the detector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Preset {
    /// Format version; a preset from a newer cairn is refused rather than misread.
    pub version: u32,
    /// Which saliency model runs.
    pub model: ModelKind,
    /// Histogram-equalise R, G and B separately before saliency.
    pub equalise: bool,
    /// Fixed regions excluded from equalisation, normalisation, thresholding and blobs.
    pub masks: Vec<Region>,
    /// Parameters of the grey spectral residual model.
    pub spectral: SpectralParams,
    /// Parameters of the Rudinac model.
    pub rudinac: RudinacParams,
    /// Parameters of the Itti model.
    pub itti: IttiParams,
    /// How the final map is thresholded.
    pub threshold: ThresholdMode,
    /// Which blobs are kept.
    pub blobs: BlobLimits,
    /// Instance separation, full-resolution extents and the learned candidate score.
    pub instances: InstanceParams,
    /// The ground from stereo: height above it, the horizon, measured heights.
    pub ground: crate::ground::GroundParams,
    /// Stereo matching.
    pub stereo: StereoParams,
    /// Rock size model and hazard filters.
    pub hazard: HazardParams,
    /// Tracking from frame to frame.
    pub track: TrackParams,
}

impl Default for Preset {
    fn default() -> Self {
        Self {
            version: PRESET_VERSION,
            // On Curiosity Mastcam images (MarsData Rock-B) Itti without equalisation scores best
            // of the three models, and equalisation lowers every model's score (README.md).
            model: ModelKind::Itti,
            equalise: false,
            masks: Vec::new(),
            spectral: SpectralParams::default(),
            rudinac: RudinacParams::default(),
            itti: IttiParams::default(),
            threshold: ThresholdMode::Otsu,
            blobs: BlobLimits::default(),
            instances: InstanceParams::default(),
            ground: crate::ground::GroundParams::default(),
            stereo: StereoParams::default(),
            hazard: HazardParams::default(),
            track: TrackParams::default(),
        }
    }
}

/// Whether a save may replace an existing file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Overwrite {
    /// Refuse when the target exists.
    No,
    /// Replace the target (atomically).
    Yes,
}

/// One problem with a preset's values: which field (its key in the RON text) and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Invalid {
    /// The section the field sits in (`rudinac`, `itti` …), when it is not at the top level.
    pub section: Option<&'static str>,
    /// The field's key as written in the file, used to point at its line.
    pub key: &'static str,
    /// What is wrong.
    pub message: String,
}

/// `presets/default.ron`, as [`Preset::builtin`] parses it.
const BUILTIN_RON: &str = include_str!("../presets/default.ron");

impl Preset {
    /// The built-in default, `presets/default.ron`: Itti saliency, and the instance stage with
    /// a candidate score learnt on Curiosity Mastcam images and generated drives (README,
    /// *The default preset*). What a run uses when no preset is given.
    #[must_use]
    pub fn builtin() -> Self {
        // The file is checked by a unit test, so this parse cannot fail in a released build; if
        // it ever did, the field defaults are still a working detector.
        Self::from_ron(BUILTIN_RON, Path::new("presets/default.ron")).unwrap_or_default()
    }

    /// Parses RON text; `path` names the source in errors.
    pub fn from_ron(text: &str, path: &Path) -> Result<Self> {
        let preset: Preset = ron::from_str(text).map_err(|e| Error::Preset {
            path: path.to_path_buf(),
            location: Some((e.span.start.line, e.span.start.col)),
            message: e.code.to_string(),
        })?;
        if let Err(inv) = preset.validate() {
            return Err(Error::Preset {
                path: path.to_path_buf(),
                location: inv
                    .section
                    .and_then(|sec| locate_key_in(text, sec, inv.key))
                    .or_else(|| locate_key(text, inv.key)),
                message: inv.message,
            });
        }
        Ok(preset)
    }

    /// Loads and checks a preset file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, "cannot read preset", e))?;
        Self::from_ron(&text, path)
    }

    /// The preset as pretty RON text.
    #[must_use]
    pub fn to_ron(&self) -> String {
        let cfg = ron::ser::PrettyConfig::new().depth_limit(4).struct_names(false);
        // Serialising plain data into a String cannot fail.
        ron::ser::to_string_pretty(self, cfg).unwrap_or_default()
    }

    /// Writes the preset atomically (temporary file, sync, rename). With `Overwrite::No` an
    /// existing target is an error and is left untouched.
    pub fn save(&self, path: &Path, overwrite: Overwrite) -> Result<()> {
        if let Err(inv) = self.validate() {
            return Err(Error::Preset { path: path.to_path_buf(), location: None, message: inv.message });
        }
        let mut text = self.to_ron();
        text.push('\n');
        write_atomic(path, text.as_bytes(), overwrite)
    }

    /// Writes the preset for deployment: `provenance` as `//` comment lines above it, then the
    /// file is loaded back through the engine's own loader and must equal `self`.
    pub fn export(&self, path: &Path, provenance: &[String], overwrite: Overwrite) -> Result<()> {
        if let Err(inv) = self.validate() {
            return Err(Error::Preset { path: path.to_path_buf(), location: None, message: inv.message });
        }
        let mut text = String::new();
        for line in provenance {
            for l in line.lines() {
                text.push_str("// ");
                text.push_str(l);
                text.push('\n');
            }
        }
        text.push_str(&self.to_ron());
        text.push('\n');
        write_atomic(path, text.as_bytes(), overwrite)?;
        let back = Self::load(path)?;
        if &back != self {
            return Err(Error::Preset {
                path: path.to_path_buf(),
                location: None,
                message: "the exported preset does not load back equal to the one in use".into(),
            });
        }
        Ok(())
    }

    /// What differs from `before`: one entry per changed value, keyed by its path in the preset
    /// (`rudinac.w_rg`, `threshold`), with both values as RON-like text.
    #[must_use]
    pub fn diff(&self, before: &Preset) -> Vec<Change> {
        let (Ok(a), Ok(b)) = (serde_json::to_value(before), serde_json::to_value(self)) else {
            return Vec::new();
        };
        let mut out = Vec::new();
        diff_values("", &a, &b, &mut out);
        out
    }

    /// Checks every value against its documented range.
    pub fn validate(&self) -> std::result::Result<(), Invalid> {
        let bad = |key: &'static str, message: String| Err(Invalid { section: None, key, message });
        if self.version > PRESET_VERSION {
            return bad(
                "version",
                format!(
                    "preset version {} is newer than this cairn reads ({PRESET_VERSION}); upgrade cairn",
                    self.version
                ),
            );
        }
        if self.version == 0 {
            return bad("version", "preset version 0 does not exist; the first version is 1".into());
        }
        for (key, ww) in [("working_width", self.spectral.working_width), ("working_width", self.rudinac.working_width)]
        {
            if ww == WorkingWidth::Px(0) {
                return bad(key, "working width must be at least 1 px (or Full)".into());
            }
        }
        for (key, sigma) in
            [("sigma_at_64_px", self.spectral.sigma_at_64_px), ("sigma_at_64_px", self.rudinac.sigma_at_64_px)]
        {
            if !(sigma.is_finite() && sigma > 0.0 && sigma <= 64.0) {
                return bad(key, format!("sigma_at_64_px must be in (0, 64] px, got {sigma}"));
            }
        }
        let r = &self.rudinac;
        check_weights("rudinac", [("w_i", r.w_i), ("w_rg", r.w_rg), ("w_by", r.w_by)])?;
        let it = &self.itti;
        check_weights("itti", [("w_i", it.w_i), ("w_c", it.w_c), ("w_o", it.w_o)])?;
        if !(r.chroma_floor.is_finite() && (0.0..1.0).contains(&r.chroma_floor)) {
            return bad("chroma_floor", format!("chroma_floor must be in [0, 1), got {}", r.chroma_floor));
        }
        match self.threshold {
            ThresholdMode::Otsu => {}
            ThresholdMode::OtsuOffset(o) if o.is_finite() && (-1.0..=1.0).contains(&o) => {}
            ThresholdMode::OtsuOffset(o) => {
                return bad("threshold", format!("Otsu offset must be in [-1, 1], got {o}"));
            }
            ThresholdMode::Manual(v) if v.is_finite() && (0.0..=1.0).contains(&v) => {}
            ThresholdMode::Manual(v) => {
                return bad("threshold", format!("manual threshold must be in [0, 1], got {v}"));
            }
            ThresholdMode::Hysteresis(r) if r.is_finite() && (0.0..=1.0).contains(&r) => {}
            ThresholdMode::Hysteresis(r) => {
                return bad("threshold", format!("hysteresis ratio must be in [0, 1], got {r}"));
            }
        }
        if let Some(max) = self.blobs.max_area_px
            && max < self.blobs.min_area_px
        {
            return bad(
                "max_area_px",
                format!("max_area_px ({max}) is below min_area_px ({}): no blob could be kept", self.blobs.min_area_px),
            );
        }
        for region in &self.masks {
            region.validate().or_else(|m| bad("masks", m))?;
        }
        let in_section = |section: &'static str| move |(key, message)| Invalid { section: Some(section), key, message };
        self.stereo.validate().map_err(in_section("stereo"))?;
        self.hazard.validate().map_err(in_section("hazard"))?;
        self.instances.validate().map_err(in_section("instances"))?;
        self.ground.validate().map_err(in_section("ground"))?;
        self.track.validate().map_err(in_section("track"))?;
        Ok(())
    }
}

/// Each weight of a model's section finite and non-negative, and not all zero.
fn check_weights(section: &'static str, weights: [(&'static str, f32); 3]) -> std::result::Result<(), Invalid> {
    for (key, w) in weights {
        if !w.is_finite() || w < 0.0 {
            return Err(Invalid {
                section: Some(section),
                key,
                message: format!("{section} weight {key} must be a finite number >= 0, got {w}"),
            });
        }
    }
    if weights.iter().all(|(_, w)| *w == 0.0) {
        let names: Vec<&str> = weights.iter().map(|(k, _)| *k).collect();
        return Err(Invalid {
            section: Some(section),
            key: weights[0].0,
            message: format!("the {section} weights {} are all zero: nothing would be salient", names.join(", ")),
        });
    }
    Ok(())
}

/// Line and column of the first `key:` after the first `section:` in RON text.
fn locate_key_in(text: &str, section: &str, key: &str) -> Option<(usize, usize)> {
    let (sl, _) = locate_key(text, section)?;
    let rest: String = text.lines().skip(sl - 1).collect::<Vec<_>>().join("\n");
    // The section's own line may hold the key too: `rudinac: (w_rg: -1.0)`.
    let (l, c) = locate_key(&rest, key)?;
    Some((l + sl - 1, c))
}

/// Line and column (1-based) of the first `key:` in RON text.
pub(crate) fn locate_key(text: &str, key: &str) -> Option<(usize, usize)> {
    for (i, line) in text.lines().enumerate() {
        let mut from = 0;
        while let Some(pos) = line[from..].find(key) {
            let at = from + pos;
            let before_ok =
                at == 0 || !line.as_bytes()[at - 1].is_ascii_alphanumeric() && line.as_bytes()[at - 1] != b'_';
            let after = line[at + key.len()..].trim_start();
            if before_ok && after.starts_with(':') {
                return Some((i + 1, at + 1));
            }
            from = at + key.len();
        }
    }
    None
}

/// One changed value between two presets.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Change {
    /// Its path in the preset, `section.key`.
    pub key: String,
    /// The value before.
    pub from: String,
    /// The value now.
    pub to: String,
}

fn diff_values(prefix: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<Change>) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(ma), Value::Object(mb)) if ma.keys().eq(mb.keys()) => {
            for (k, va) in ma {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                diff_values(&key, va, &mb[k], out);
            }
        }
        _ if a != b => {
            let show = |v: &Value| match v {
                Value::Number(n) => n.as_f64().map_or_else(|| n.to_string(), |f| format!("{}", f as f32)),
                other => other.to_string(),
            };
            out.push(Change { key: prefix.to_string(), from: show(a), to: show(b) });
        }
        _ => {}
    }
}

/// Writes `bytes` to `path` through a synced temporary file in the same folder and a rename, so
/// the target is always either the old file or the new one, whole.
pub fn write_atomic(path: &Path, bytes: &[u8], overwrite: Overwrite) -> Result<()> {
    if overwrite == Overwrite::No && path.exists() {
        return Err(Error::io(
            path,
            "will not overwrite",
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "the file exists (choose another name or allow overwriting)",
            ),
        ));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        Ok(())
    };
    if let Err(e) = write() {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, "cannot write", e));
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, "cannot write", e));
    }
    // Make the rename itself durable.
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diff_names_each_changed_value_with_both_sides() {
        let a = Preset::default();
        let mut b = a.clone();
        b.rudinac.w_rg = 0.75;
        b.equalise = !a.equalise;
        b.threshold = crate::segment::ThresholdMode::Manual(0.5);
        let d = b.diff(&a);
        let keys: Vec<&str> = d.iter().map(|c| c.key.as_str()).collect();
        assert_eq!(keys, ["equalise", "rudinac.w_rg", "threshold"]);
        assert_eq!(d[1].to, "0.75");
        assert!(a.diff(&a).is_empty());
    }

    #[test]
    fn an_exported_preset_loads_back_equal_and_keeps_its_provenance_comments() {
        let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
        let path = dir.path().join("deploy.ron");
        let mut p = Preset::default();
        p.itti.w_o = 0.5;
        let lines = vec!["cairn 0.1.0".to_string(), "tuned on assets/demo/sequence".to_string()];
        assert!(p.export(&path, &lines, Overwrite::No).is_ok());
        let Ok(text) = std::fs::read_to_string(&path) else { panic!("written") };
        assert!(text.starts_with("// cairn 0.1.0\n// tuned on assets/demo/sequence\n"));
        assert_eq!(Preset::load(&path).ok(), Some(p.clone()));
        assert!(p.export(&path, &lines, Overwrite::No).is_err(), "an existing export is not overwritten");
    }

    fn err_of(text: &str) -> String {
        match Preset::from_ron(text, Path::new("p.ron")) {
            Ok(_) => String::new(),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn default_preset_round_trips_through_ron() {
        let p = Preset::default();
        let back = Preset::from_ron(&p.to_ron(), Path::new("x.ron"));
        assert_eq!(back.ok(), Some(p));
    }

    #[test]
    fn the_builtin_default_parses_and_runs_the_instance_stage_with_its_score() {
        let p = Preset::from_ron(BUILTIN_RON, Path::new("presets/default.ron"));
        assert!(p.is_ok(), "{:?}", p.err());
        let p = p.unwrap_or_default();
        assert_eq!(p, Preset::builtin());
        assert!(p.instances.enabled && p.instances.score.is_some());
        assert_eq!(p.model, ModelKind::Itti);
    }

    #[test]
    fn missing_fields_take_their_defaults() {
        let p = Preset::from_ron("(model: SpectralResidual)", Path::new("x.ron"));
        assert_eq!(p.ok(), Some(Preset { model: ModelKind::SpectralResidual, ..Preset::default() }));
    }

    #[test]
    fn unknown_field_names_file_line_and_column() {
        let e = err_of("(\n  version: 1,\n  colour_boost: 2.0,\n)");
        assert!(e.starts_with("p.ron:3:"), "{e}");
        assert!(e.contains("colour_boost"), "{e}");
    }

    #[test]
    fn misspelt_model_and_wrong_type_are_parse_errors() {
        assert!(err_of("(model: Rudinak)").starts_with("p.ron:1:"));
        let e = err_of("(\n equalise: \"yes\",\n)");
        assert!(e.starts_with("p.ron:2:"), "{e}");
    }

    #[test]
    fn bad_values_point_at_their_line() {
        let e = err_of("(\n rudinac: (\n  w_i: 1.0,\n  w_rg: -0.5,\n ),\n)");
        assert!(e.starts_with("p.ron:4:3: rudinac weight w_rg must be"), "{e}");
        // The same key in another section is found in that section.
        let e = err_of("(\n rudinac: (w_i: 0.5),\n itti: (\n  w_i: -1.0,\n ),\n)");
        assert!(e.starts_with("p.ron:4:3: itti weight w_i must be"), "{e}");
        let e = err_of("(rudinac: (w_i: 0.0, w_rg: 0.0, w_by: 0.0))");
        assert!(e.contains("all zero"), "{e}");
        let e = err_of("(rudinac: (w_i: NaN))");
        assert!(e.contains("finite"), "{e}");
        let e = err_of("(version: 99)");
        assert!(e.starts_with("p.ron:1:2: preset version 99 is newer"), "{e}");
        let e = err_of("(spectral: (working_width: Px(0)))");
        assert!(e.contains("at least 1 px"), "{e}");
        let e = err_of("(blobs: (min_area_px: 500, max_area_px: Some(100)))");
        assert!(e.contains("below min_area_px"), "{e}");
        let e = err_of("(threshold: Manual(1.5))");
        assert!(e.contains("manual threshold"), "{e}");
    }

    #[test]
    fn save_is_atomic_and_never_silently_overwrites() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.ron");
        let p = Preset::default();
        p.save(&path, Overwrite::No).unwrap();
        assert_eq!(Preset::load(&path).unwrap(), p);
        let changed = Preset { equalise: false, ..Preset::default() };
        let e = changed.save(&path, Overwrite::No).unwrap_err().to_string();
        assert!(e.contains("will not overwrite"), "{e}");
        assert_eq!(Preset::load(&path).unwrap(), p);
        changed.save(&path, Overwrite::Yes).unwrap();
        assert_eq!(Preset::load(&path).unwrap(), changed);
        let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().filter_map(std::result::Result::ok).collect();
        assert_eq!(leftovers.len(), 1, "temporary files left behind");
    }
}
