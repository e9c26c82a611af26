//! Disparity files: PFM bytes, and the same bytes read as a 16-bit PNG and a float TIFF.
#![no_main]

use cairn::image::LoadLimits;
use cairn::stereo::DisparityMap;
use cairn::stereo::disparity::read_pfm;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let limits = LoadLimits { max_side_px: 1024, max_pixels: 1 << 18, max_alloc_bytes: 16 << 20, ..LoadLimits::default() };
    if let Ok(d) = read_pfm(data, limits) {
        assert!(d.data().iter().all(|v| v.is_finite() && *v >= 0.0), "invalid values are read as 0");
    }
    let dir = std::env::temp_dir().join(format!("cairn-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    for name in ["d.png", "d.tif"] {
        let p = dir.join(name);
        if std::fs::write(&p, data).is_ok() {
            let _ = DisparityMap::load(&p, limits);
        }
    }
});
