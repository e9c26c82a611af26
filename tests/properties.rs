//! Property tests: no image size and no pixel content makes the pipeline panic or produce NaN.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::case_sensitive_file_extension_comparisons)]

use cairn::image::{Plane, RgbPlanes};
use cairn::pipeline::Reentry;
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

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// The workbench's stage cache is exact: re-entering the pipeline part way after a change
    /// gives what running the frame from the start under the new parameters gives.
    #[test]
    fn re_entering_after_a_change_equals_running_from_the_start(
        seed in any::<u64>(),
        model in prop_oneof![Just(ModelKind::Rudinac), Just(ModelKind::Itti)],
        weights in (0.0f32..1.0, 0.0f32..1.0, 0.01f32..1.0),
        level in 0.05f32..0.95,
        min_area in 0u32..200,
        change in 0usize..3,
    ) {
        let img = image(160, 120, Content::Noise(seed));
        let before = Preset { model, equalise: false, ..Preset::default() };
        let mut after = before.clone();
        match change {
            0 => {
                after.rudinac.w_i = weights.0;
                after.rudinac.w_rg = weights.1;
                after.rudinac.w_by = weights.2;
                after.itti.w_i = weights.0;
                after.itti.w_c = weights.1;
                after.itti.w_o = weights.2;
            }
            1 => after.threshold = ThresholdMode::Manual(level),
            _ => after.blobs.min_area_px = min_area,
        }
        let mut cached = Pipeline::new(before);
        let mut out = FrameResult::default();
        prop_assert!(cached.run(&img, false, &mut out).is_ok());
        prop_assert_ne!(
            cached.update(after.clone(), &mut out),
            Some(Reentry::Features),
            "a weight, threshold or blob change re-enters"
        );
        let mut fresh = FrameResult::default();
        prop_assert!(Pipeline::new(after).run(&img, false, &mut fresh).is_ok());
        prop_assert_eq!(&out.saliency, &fresh.saliency);
        prop_assert_eq!(out.threshold, fresh.threshold);
        prop_assert_eq!(&out.binary, &fresh.binary);
        prop_assert_eq!(&out.blobs, &fresh.blobs);
        prop_assert_eq!(&out.hazards, &fresh.hazards);
    }
}
