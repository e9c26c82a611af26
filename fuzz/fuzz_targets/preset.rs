//! Preset text: parsing and validation never panic; a preset that loads saves and loads back equal.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(p) = cairn::Preset::from_ron(text, Path::new("fuzz.ron")) {
        let back = cairn::Preset::from_ron(&p.to_ron(), Path::new("fuzz.ron"));
        assert_eq!(back.ok().as_ref(), Some(&p), "a valid preset round-trips");
    }
});
