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

/// A noisy field with a few dark discs, the kind of frame the instance stage is for.
fn rocks(w: usize, h: usize, seed: u64) -> RgbPlanes {
    let noise = image(w, h, Content::Noise(seed));
    let [r, _, _] = noise.planes();
    let centres: Vec<(f32, f32, f32)> = (0..4)
        .map(|k| {
            let v = r.data()[(k * 7919 + seed as usize % 997) % (w * h)];
            ((v * w as f32) % w as f32, ((v * 7.0).fract() * h as f32), 3.0 + v * 12.0)
        })
        .collect();
    // Rocks 0 and 2 dark; 1 and 3 under a low sun: a lit half, a terminator as bright as the
    // sand, a shaded half (what the shade join works on).
    RgbPlanes::from_fn(w, h, |x, y| {
        let n = r.data()[y * w + x] * 0.05;
        let sand = [0.7 + n, 0.55 + n, 0.45 + n];
        let dark = [0.3 + n, 0.25 + n, 0.2 + n];
        let hit = centres
            .iter()
            .enumerate()
            .find(|&(_, &(cx, cy, rad))| (x as f32 - cx).powi(2) + (y as f32 - cy).powi(2) <= rad * rad);
        match hit {
            None => sand,
            Some((k, _)) if k % 2 == 0 => dark,
            Some((_, &(cx, _, _))) => {
                let u = x as f32 - cx;
                if u < -1.0 {
                    [0.95, 0.8 + n, 0.7 + n]
                } else if u <= 1.0 {
                    sand
                } else {
                    dark
                }
            }
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    /// The instance stage never panics, keeps its boxes and outlines inside the image, and its
    /// id map names exactly the candidates' pixels.
    #[test]
    fn instance_candidates_stay_inside_the_image_and_match_their_id_map(
        (w, h) in size(),
        seed in any::<u64>(),
        flat in any::<bool>(),
        split in 0.0f32..1.0,
        edge in 0.0f32..0.9,
        salient in any::<bool>(),
        regions in 0usize..3,
        join in prop_oneof![Just(0.0f32), 0.0f32..4.0],
        lit_z in 0.0f32..10.0,
        shadow in prop_oneof![Just(0.0f32), 0.0f32..4.0],
    ) {
        let img = if flat { image(w, h, Content::Max) } else { rocks(w, h, seed) };
        let mut preset = Preset::default();
        preset.instances.enabled = true;
        preset.instances.split_depth = split;
        preset.instances.edge_share = edge;
        preset.instances.shade_join = join;
        preset.instances.shade_lit_z = lit_z;
        preset.instances.shadow_cut = shadow;
        preset.instances.min_area_px = 1;
        preset.instances.regions = [cairn::segment::RegionSource::Contrast, cairn::segment::RegionSource::Saliency, cairn::segment::RegionSource::Both][regions];
        if salient {
            preset.instances.search = cairn::segment::SearchRegion::Salient;
        }
        let mut out = FrameResult::default();
        prop_assert!(Pipeline::new(preset).run(&img, flat, &mut out).is_ok());
        prop_assert_eq!(out.instance_ids.len(), w * h);
        prop_assert_eq!(out.candidate_features.len(), out.blobs.len());
        for (k, b) in out.blobs.iter().enumerate() {
            prop_assert!(b.bbox[0] + b.bbox[2] <= w as u32 && b.bbox[1] + b.bbox[3] <= h as u32);
            for p in &b.outline {
                prop_assert!(p[0] >= b.bbox[0] && p[0] < b.bbox[0] + b.bbox[2] && p[1] >= b.bbox[1] && p[1] < b.bbox[1] + b.bbox[3]);
            }
            let n = out.instance_ids.iter().filter(|&&id| id as usize == k + 1).count();
            prop_assert_eq!(n, b.area_px as usize);
            prop_assert!(out.candidate_features[k].iter().all(|v| v.is_finite()));
        }
        if flat {
            prop_assert!(out.blobs.is_empty());
        }
    }

    /// Re-entering at the instance stage (a split, boundary or shade-join change) or at the score cut gives
    /// what a run from the start gives.
    #[test]
    fn re_entering_the_instance_stage_equals_running_from_the_start(
        seed in any::<u64>(),
        split in 0.0f32..1.0,
        edge in 0.0f32..0.9,
        cut in 0.0f32..1.0,
        join in 0.0f32..4.0,
        change in 0usize..5,
    ) {
        let img = rocks(160, 120, seed);
        let hazcam = Preset::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/presets/faster_hazcam.ron"))).unwrap();
        let before = Preset { masks: Vec::new(), ..hazcam };
        let mut after = before.clone();
        let expected = match change {
            0 => { after.instances.split_depth = split; Reentry::Instances }
            1 => { after.instances.edge_share = edge; Reentry::Instances }
            2 => { after.instances.shade_join = join; Reentry::Instances }
            3 => { after.instances.shadow_cut = join; Reentry::Instances }
            _ => { after.instances.min_score = cut; Reentry::Score }
        };
        let mut cached = Pipeline::new(before.clone());
        let mut out = FrameResult::default();
        prop_assert!(cached.run(&img, false, &mut out).is_ok());
        let got = cached.update(after.clone(), &mut out);
        prop_assert!(got.is_none() || got == Some(expected), "{got:?}");
        let mut fresh = FrameResult::default();
        prop_assert!(Pipeline::new(after).run(&img, false, &mut fresh).is_ok());
        prop_assert_eq!(&out.blobs, &fresh.blobs);
        prop_assert_eq!(&out.instance_ids, &fresh.instance_ids);
        prop_assert_eq!(&out.hazards, &fresh.hazards);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// The ground stage never panics on any disparity map (noise, holes, a wall, nothing valid):
    /// it reports a state, its height map and exclusion fit the frame, and a fitted ground has a
    /// unit normal and a finite residual; every hazard is judged.
    #[test]
    fn the_ground_stage_reports_a_state_for_any_disparity(
        seed in any::<u64>(),
        valid_share in 0.0f64..1.0,
        base in 0.5f32..40.0,
        slope in -0.2f32..0.2,
        mount in any::<bool>(),
    ) {
        let (w, h) = (96usize, 72usize);
        let mut state = seed | 1;
        let mut rnd = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let data: Vec<f32> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                if rnd() < valid_share { (base + slope * y + 0.3 * x * slope + (rnd() as f32 - 0.5)).max(0.0) } else { 0.0 }
            })
            .collect();
        let disp = cairn::stereo::DisparityMap::from_vec(w, h, data).unwrap();
        let mut rig = cairn::stereo::Rig::pinhole(w as u32, h as u32, 80.0, 47.5, 35.5, 0.12);
        if mount {
            rig = rig.with_mount(cairn::stereo::Mount { height_m: 1.0, tilt_deg: 20.0, forward_m: 0.0, left_m: 0.0 });
        }
        let img = rocks(w, h, seed);
        let mut preset = Preset { equalise: false, ..Preset::default() };
        preset.ground.enabled = true;
        preset.hazard.min_height_m = 0.05;
        let input = cairn::pipeline::StereoInput { right: &img, rig: &rig, world_from_rover: None, precomputed: Some(&disp) };
        let mut out = FrameResult::default();
        prop_assert!(Pipeline::new(preset).run_stereo(&img, false, &input, &mut out).is_ok());
        prop_assert!(out.ground.status != cairn::ground::GroundStatus::Off);
        if let Some(m) = &out.ground.model {
            prop_assert!((m.normal.norm() - 1.0).abs() < 1e-9);
            prop_assert_eq!((out.height_above_ground.width(), out.height_above_ground.height()), (w, h));
        } else {
            prop_assert!(out.ground.message.is_some());
        }
        if out.ground.status == cairn::ground::GroundStatus::Fitted {
            prop_assert!(out.ground.residual_rms_m.is_some_and(f64::is_finite));
        }
        prop_assert!(out.excluded.as_ref().is_none_or(|m| m.size() == (w, h)));
        for hz in &out.hazards {
            prop_assert!(hz.height_m.is_none_or(|v| v.is_finite() && v >= 0.0));
        }
    }
}
