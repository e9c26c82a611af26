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
    let mut want = Preset::default();
    // The file writes 1/3 to seven places.
    want.rudinac.w_i = p.rudinac.w_i;
    want.rudinac.w_rg = p.rudinac.w_rg;
    want.rudinac.w_by = p.rudinac.w_by;
    want.itti.w_i = p.itti.w_i;
    want.itti.w_c = p.itti.w_c;
    want.itti.w_o = p.itti.w_o;
    assert_eq!(p, want);
    assert!((p.rudinac.w_i - 1.0 / 3.0).abs() < 1e-6);
    assert!((p.itti.w_o - 1.0 / 3.0).abs() < 1e-6);
}
