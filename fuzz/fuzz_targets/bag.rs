//! ROS 2 bags (MCAP): opening (the record walk, chunk decompression and CRCs, CDR decoding of
//! images, camera infos and transforms, topic choice, pairing), and reading every frame, never
//! panic, whether damaged bags are refused or read up to the damage.
#![no_main]

use cairn::image::LoadLimits;
use cairn::input::bag::{Bag, BagOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(dir) = tempfile::tempdir() else { return };
    let path = dir.path().join("f.mcap");
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let limits = LoadLimits { max_side_px: 512, max_pixels: 1 << 16, max_alloc_bytes: 16 << 20, ..LoadLimits::default() };
    let opts = BagOptions { max_record_bytes: 16 << 20, ..BagOptions::default() };
    let _ = Bag::list(&path, &opts, true);
    for accept in [false, true] {
        if let Ok(bag) = Bag::open_with(&path, &opts, accept) {
            for i in 0..bag.frames.len().min(8) {
                let _ = bag.images(i, limits);
            }
        }
    }
    let mono = BagOptions { right_topic: Some(String::new()), ..opts };
    if let Ok(bag) = Bag::open_with(&path, &mono, true) {
        let _ = bag.images(0, limits);
    }
});
