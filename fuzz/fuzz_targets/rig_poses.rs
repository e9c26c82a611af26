//! Rig files and poses.csv: parsing never panics.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(rig) = cairn::stereo::Rig::from_ron(text, Path::new("rig.ron")) {
        let _ = rig.check_size(640, 480);
        let _ = rig.triangulate(10.0, 10.0, 5.0);
    }
    let _ = cairn::input::sequence::parse_poses(text, Path::new("poses.csv"));
});
