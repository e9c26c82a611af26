//! Criterion benchmarks of the engine's stages at the frame sizes rovers use, one `BenchmarkId`
//! per size. `cairn bench` prints the same stages in the OpenCV peer's format for side-by-side
//! ratios; this is the place for tracking cairn against itself (`cargo bench`).
#![allow(missing_docs, clippy::unwrap_used)]

use cairn::image::{Pixels, RgbBytes};
use cairn::preprocess::equalise_rgb_into;
use cairn::saliency::ModelKind;
use cairn::{FrameResult, Pipeline, Preset};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

/// A deterministic sandy scene with a few darker rocks.
fn scene(w: usize, h: usize) -> Pixels {
    let mut seed = 7u32;
    let mut planes: [Vec<u8>; 3] = std::array::from_fn(|_| Vec::with_capacity(w * h));
    for y in 0..h {
        for x in 0..w {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let noise = (seed >> 27) as i32 - 16;
            let rock = [(0.3, 0.6), (0.7, 0.4), (0.5, 0.8)].iter().any(|&(cx, cy)| {
                let (dx, dy) = (x as f32 / w as f32 - cx, y as f32 / h as f32 - cy);
                dx * dx + dy * dy < 0.003
            });
            let base = if rock { [90, 70, 60] } else { [170, 140, 110] };
            for (p, b) in planes.iter_mut().zip(base) {
                p.push((b + noise).clamp(0, 255) as u8);
            }
        }
    }
    Pixels::Bytes(RgbBytes::from_planes(w, h, planes).unwrap())
}

fn stages(c: &mut Criterion) {
    let sizes = [(640usize, 480usize), (1024, 768), (1280, 960)];
    let mut group = c.benchmark_group("equalise");
    for &(w, h) in &sizes {
        let img = scene(w, h);
        let mut out = RgbBytes::default();
        group.bench_with_input(BenchmarkId::from_parameter(format!("{w}x{h}")), &img, |b, img| {
            b.iter(|| equalise_rgb_into(img, None, &mut out));
        });
    }
    group.finish();
    for model in [ModelKind::SpectralResidual, ModelKind::Rudinac, ModelKind::Itti] {
        let mut group = c.benchmark_group(format!("pipeline_{}", model.id()));
        for &(w, h) in &sizes {
            let img = scene(w, h);
            let mut pipeline = Pipeline::new(Preset { model, ..Preset::default() });
            let mut out = FrameResult::default();
            group.bench_with_input(BenchmarkId::from_parameter(format!("{w}x{h}")), &img, |b, img| {
                b.iter(|| pipeline.run(img, false, &mut out).unwrap());
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = stages
}
criterion_main!(benches);
