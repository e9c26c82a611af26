//! PDS labels (ODL text): parsing and the camera geometry never panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = cairn::input::pds::Odl::parse(text);
    if let Ok(g) = cairn::input::pds::LabelGeometry::from_text(text, Path::new("x.lbl")) {
        let _ = g.start_time_secs();
        let _ = g.camera.pinhole();
    }
});
