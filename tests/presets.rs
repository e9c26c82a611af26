//! Every preset shipped in `presets/` loads through the engine's own loader.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::case_sensitive_file_extension_comparisons)]

use std::path::Path;

use cairn::Preset;

#[test]
fn every_bundled_preset_loads_and_validates() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "ron") {
            let p = Preset::load(&path);
            assert!(p.is_ok(), "{}: {}", path.display(), p.err().map(|e| e.to_string()).unwrap_or_default());
            n += 1;
        }
    }
    assert!(n >= 3, "expected at least three presets, found {n}");
}

#[test]
fn the_default_preset_file_is_the_built_in_default() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/default.ron");
    let p = Preset::load(&path).unwrap();
    assert_eq!(p, Preset::builtin());
    // It differs from the field defaults (what a file's missing fields take) only where README
    // *The default preset* says: Itti's weights and threshold, and the instance stage with its
    // score. Every other section is as a field left out gives it.
    let mut want = Preset::default();
    want.rudinac.w_i = p.rudinac.w_i;
    want.rudinac.w_rg = p.rudinac.w_rg;
    want.rudinac.w_by = p.rudinac.w_by;
    want.itti = p.itti.clone();
    want.threshold = p.threshold;
    want.instances = p.instances.clone();
    assert_eq!(p, want);
    assert!((p.rudinac.w_i - 1.0 / 3.0).abs() < 1e-6);
    assert!(p.instances.enabled && p.instances.score.is_some());
    assert!(!Preset::default().instances.enabled, "the field default stays the paper's pipeline");
}
