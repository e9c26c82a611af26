//! Property tests: no image size and no pixel content makes the pipeline panic or produce NaN.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::case_sensitive_file_extension_comparisons)]

use cairn::image::{Plane, RgbPlanes};
use cairn::saliency::{ModelKind, WorkingWidth};
use cairn::segment::ThresholdMode;
use cairn::{FrameResult, Pipeline, Preset};
use proptest::prelude::*;

#[derive(Clone, Copy, Debug)]
enum Content {
    Zero,
    Max,
    Noise(u64),
}

fn image(w: usize, h: usize, content: Content) -> RgbPlanes {
    match content {
        Content::Zero => RgbPlanes::new(w, h),
        Content::Max => RgbPlanes::from_grey(Plane::filled(w, h, 1.0)),
        Content::Noise(seed) => {
            let mut s = seed | 1;
            RgbPlanes::from_fn(w, h, |_, _| {
                let mut next = || {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    (s >> 40) as f32 / (1u64 << 24) as f32
                };
                [next(), next(), next()]
            })
        }
    }
}

fn content() -> impl Strategy<Value = Content> {
    prop_oneof![Just(Content::Zero), Just(Content::Max), any::<u64>().prop_map(Content::Noise)]
}

fn size() -> impl Strategy<Value = (usize, usize)> {
    prop_oneof![Just((1, 1)), Just((1, 7)), Just((7, 1)), Just((2000, 3)), Just((3, 900)), (1usize..200, 1usize..160),]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn no_size_or_content_panics_or_yields_nan(
        (w, h) in size(),
        content in content(),
        model in prop_oneof![Just(ModelKind::Rudinac), Just(ModelKind::SpectralResidual), Just(ModelKind::Itti)],
        equalise in any::<bool>(),
        full in any::<bool>(),
        offset in -0.5f32..0.5,
    ) {
        let ww = if full { WorkingWidth::Full } else { WorkingWidth::Px(w.min(64) as u32) };
        let mut preset = Preset { model, equalise, threshold: ThresholdMode::OtsuOffset(offset), ..Preset::default() };
        preset.spectral.working_width = ww;
        preset.rudinac.working_width = ww;
        preset.blobs.min_area_px = 0;
        let img = image(w, h, content);
        let mut out = FrameResult::default();
        let grey = matches!(content, Content::Zero | Content::Max);
        prop_assert!(Pipeline::new(preset).run(&img, grey, &mut out).is_ok());
        prop_assert_eq!((out.saliency.width(), out.saliency.height()), (w, h));
        prop_assert_eq!((out.binary.width(), out.binary.height()), (w, h));
        prop_assert!(out.saliency.data().iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
        for b in &out.blobs {
            prop_assert!(b.saliency.is_finite());
            prop_assert!(b.bbox[0] + b.bbox[2] <= w as u32 && b.bbox[1] + b.bbox[3] <= h as u32);
        }
        if !matches!(content, Content::Noise(_)) {
            // A flat image has nothing salient.
            prop_assert_eq!(out.binary.count(), 0);
        }
    }
}
