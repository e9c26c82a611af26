//! Workbench latency on a 1024x768 frame, driven through its widgets as a user would (egui_kittest,
//! no GPU): a weight change until the redrawn result is on screen, a threshold change, a full
//! recompute (the equalisation toggle; with the instance stage on, a contrast parameter, since
//! equalisation keeps the contrast maps), and the UI's own frame time while the worker computes.
//! Goals (issue "The tuning workbench"): weight or threshold ≤ 30 ms, full Rudinac ≤ 100 ms, UI
//! frames ≤ 33 ms; and with the instance stage on (the built-in default, issue "Rocks, not
//! groups"), the same goals. `cargo bench --bench workbench`.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use cairn::gui::egui::accesskit::Role;
use cairn::gui::{Settings, Workbench};
use cairn::segment::ThresholdMode;
use cairn::{Preset, saliency::ModelKind};
use criterion::{Criterion, criterion_group, criterion_main};
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;

/// The allocator of the `cairn` binary that runs the workbench, set up as it sets it up: with the
/// system allocator instead, a weight change's buffers were mapped, faulted in and unmapped again
/// each time (the engine's part of it 62-67 ms against 29-32 ms, measured 2026-12-25).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The bundled Mastcam image scaled to 1024x768, written once.
fn frame_1024x768() -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/demo/marsdata/images/1044_1044MR0045730190204467E01_DXXX.jpg");
    let out = std::env::temp_dir().join("cairn-bench-1024x768.png");
    if !out.is_file() {
        let img = image::open(&src).unwrap().resize_exact(1024, 768, image::imageops::FilterType::Triangle);
        img.to_rgb8().save(&out).unwrap();
    }
    out
}

fn harness(model: ModelKind) -> Harness<'static, Workbench> {
    harness_with(Preset { model, equalise: false, threshold: ThresholdMode::Manual(0.5), ..Preset::default() })
}

fn harness_with(preset: Preset) -> Harness<'static, Workbench> {
    let settings = Settings { saved: Some(preset), ..Settings::default() };
    let wb = Workbench::new(settings, Some(frame_1024x768()), Path::new(""));
    let mut h = Harness::builder().with_size([1500.0, 950.0]).build_ui_state(|ui, wb: &mut Workbench| wb.show(ui), wb);
    wait_for_answer(&mut h, 0);
    h
}

/// Steps the UI until an answer newer than `after` is on screen; returns the time taken. The UI
/// thread is stepped as eframe steps it: while the worker computes, a frame every 50 ms (the
/// workbench's `request_repaint_after`), and a frame as soon as the worker's answer is waiting
/// (its `request_repaint`). Stepping it flat out instead (as this bench did before 2026-12-25)
/// took a core from the worker, whose frame runs on two threads: the instance stage's contrast
/// side measured 77-94 ms with the UI spinning against 52-58 ms alone.
fn wait_for_answer(h: &mut Harness<'_, Workbench>, after: u64) -> Duration {
    let t = Instant::now();
    loop {
        h.step();
        if h.state().shown().is_some_and(|s| s.generation > after) && !h.state().is_computing() {
            return t.elapsed();
        }
        assert!(t.elapsed() < Duration::from_mins(1), "no answer: {:?}", h.state().error());
        let frame = Instant::now();
        while h.state().worker_is_busy() && frame.elapsed() < Duration::from_millis(50) {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
}

fn generation(h: &Harness<'_, Workbench>) -> u64 {
    h.state().shown().map_or(0, |s| s.generation)
}

/// Times a change made through a slider until its result is drawn.
fn slider_latency(c: &mut Criterion, name: &str, model: ModelKind, label: &str, values: [f64; 2]) {
    slider_latency_on(c, name, harness(model), label, values);
}

fn slider_latency_on(c: &mut Criterion, name: &str, mut h: Harness<'static, Workbench>, label: &str, values: [f64; 2]) {
    let mut k = 0usize;
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let g = generation(&h);
                let t = Instant::now();
                h.get_by_role_and_label(Role::Slider, label).set_value_accesskit(values[k % 2]);
                k += 1;
                wait_for_answer(&mut h, g);
                total += t.elapsed();
            }
            total
        });
    });
}

/// Times the equalisation toggle (a recompute from the first stage) until its result is drawn.
fn full_recompute(c: &mut Criterion, name: &str, mut h: Harness<'static, Workbench>) {
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let g = generation(&h);
                let t = Instant::now();
                h.get_by_label("Equalise R, G, B").click();
                wait_for_answer(&mut h, g);
                total += t.elapsed();
            }
            total
        });
    });
}

fn latency(c: &mut Criterion) {
    cairn::allocator::keep_freed_memory();
    slider_latency(c, "weight_change_to_redraw/rudinac_1024x768", ModelKind::Rudinac, "w_RG", [0.2, 0.8]);
    slider_latency(c, "weight_change_to_redraw/itti_1024x768", ModelKind::Itti, "w_O", [0.2, 0.8]);
    slider_latency(c, "threshold_change_to_redraw/rudinac_1024x768", ModelKind::Rudinac, "level", [0.4, 0.6]);

    // The built-in default: Itti, the instance stage on (the salient regions split, the contrast
    // regions beside them, the score). A weight or threshold change redoes the split too.
    slider_latency_on(
        c,
        "weight_change_to_redraw/default_1024x768",
        harness_with(Preset::builtin()),
        "w_I",
        [0.6, 0.9],
    );
    slider_latency_on(
        c,
        "threshold_change_to_redraw/default_1024x768",
        harness_with(Preset::builtin()),
        "offset",
        [-0.1, -0.05],
    );
    slider_latency_on(
        c,
        "score_cut_change_to_redraw/default_1024x768",
        harness_with(Preset::builtin()),
        "score cut",
        [0.5, 0.6],
    );
    // A contrast parameter: the contrast maps, the saliency model and everything after them.
    slider_latency_on(
        c,
        "full_recompute_to_redraw/default_1024x768",
        harness_with(Preset::builtin()),
        "background σ",
        [0.12, 0.1],
    );
    // Equalisation reruns the frame from the saliency model's features; the contrast maps read the
    // raw frame and are kept.
    full_recompute(c, "equalise_toggle_to_redraw/default_1024x768", harness_with(Preset::builtin()));

    full_recompute(c, "full_recompute_to_redraw/rudinac_1024x768", harness(ModelKind::Rudinac));

    // The UI's frame time while the worker runs the slowest model from the start.
    let mut h = harness(ModelKind::Itti);
    c.bench_function("ui_frame_while_worker_runs/itti_1024x768", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut n = 0u64;
            while n < iters {
                let g = generation(&h);
                h.get_by_label("Equalise R, G, B").click();
                h.step();
                while h.state().is_computing() && n < iters {
                    let t = Instant::now();
                    h.step();
                    total += t.elapsed();
                    n += 1;
                }
                wait_for_answer(&mut h, g);
            }
            total
        });
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(8));
    targets = latency
}
criterion_main!(benches);
