//! Bytes through the JPEG scan walk that tells a damaged JPEG from a whole one: never a panic,
//! and a good-data offset inside the file.
#![no_main]

use cairn::image::damage::{JpegScan, jpeg_scan_end};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let JpegScan::Damaged { good_bytes, reason, .. } = jpeg_scan_end(data) {
        assert!(good_bytes <= data.len());
        assert!(!reason.is_empty());
    }
});
