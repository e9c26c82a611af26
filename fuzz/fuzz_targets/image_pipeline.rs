//! Image bytes through the decoder (small limits; damaged files refused or accepted) and the
//! whole pipeline under each model, the lost rows of an accepted damaged file masked.
#![no_main]

use std::path::Path;

use cairn::image::{LoadLimits, decode_rgb};
use cairn::saliency::ModelKind;
use cairn::{FrameResult, Pipeline, Preset};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&selector, bytes)) = data.split_first() else { return };
    let accept_damaged = selector & 0x80 != 0;
    let limits = LoadLimits { max_side_px: 512, max_pixels: 1 << 16, max_alloc_bytes: 16 << 20, accept_damaged };
    let name = ["f.png", "f.jpg", "f.tif"][usize::from(selector % 3)];
    let Ok(img) = decode_rgb(Path::new(name), bytes, limits) else { return };
    let model = [ModelKind::Itti, ModelKind::Rudinac, ModelKind::SpectralResidual][usize::from(selector / 3 % 3)];
    let preset = Preset { model, equalise: selector & 0x40 != 0, ..Preset::default() };
    let mut pipeline = Pipeline::new(preset);
    if let Some(d) = &img.damaged {
        assert!(accept_damaged && d.rows_from > 0 && d.rows_from <= img.rgb.height());
        pipeline.set_lost_rows(Some(d.rows_from));
    }
    let mut out = FrameResult::default();
    if pipeline.run(&img.rgb, img.is_grey, &mut out).is_ok() {
        assert_eq!((out.binary.width(), out.binary.height()), (out.width, out.height));
        assert!(out.saliency.data().iter().all(|v| v.is_finite()));
    }
});
