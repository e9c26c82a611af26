//! The tuning workbench (feature `gui`): an eframe/egui 0.37 desktop app over the engine. It
//! only reads `FrameResult`s; every stage runs on the worker thread ([`worker`]).
//!
//! - `app.rs`: the state, the frame loop, persistence, keyboard shortcuts
//! - `params_ui.rs`: the left panel (model, weights, threshold and histogram, limits, masks)
//! - `views_ui.rs`: the centre (every map, zoom and pan, overlays, hover values, mask drawing)
//! - `presets_ui.rs`: open, save, export, diff, undo; the file windows
//! - `sequence_ui.rs`: playback, tracks, batch runs and their plot, Send to Rerun
//! - `worker.rs`, `jobs.rs`: the compute thread and the whole-sequence jobs

mod app;
mod history;
mod images;
mod jobs;
mod params_ui;
mod presets_ui;
mod sequence_ui;
mod views_ui;
pub mod worker;

use std::path::PathBuf;

pub use app::{Settings, View, Workbench};
/// The egui the workbench is built with, for tests and embedders.
pub use eframe::egui;

/// How the window opens.
#[derive(Clone, Debug, Default)]
pub struct Launch {
    /// An image, a folder or a stereo sequence; else the last source, else the demo.
    pub path: Option<PathBuf>,
    /// The bundled demo sequence.
    pub demo: PathBuf,
    /// A preset to start from instead of the remembered parameters.
    pub preset: Option<PathBuf>,
    /// A preset to pin as B for side-by-side comparison.
    pub compare: Option<PathBuf>,
    /// The view to show first.
    pub view: Option<View>,
    /// The frame to show first.
    pub frame: Option<usize>,
}

/// Opens the workbench window.
pub fn run(launch: Launch) -> eframe::Result {
    let options = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default()
            .with_title("cairn")
            .with_app_id("cairn")
            .with_inner_size([1560.0, 960.0])
            .with_min_inner_size([900.0, 600.0])
            .with_drag_and_drop(true),
        ..Default::default()
    };
    eframe::run_native(
        "cairn",
        options,
        Box::new(move |cc| {
            let stored: Option<Settings> = cc.storage.and_then(|s| eframe::get_value(s, eframe::APP_KEY));
            let mut wb = Workbench::new(stored.unwrap_or_default(), launch.path.clone(), &launch.demo);
            wb.apply_launch(&launch);
            Ok(Box::new(wb))
        }),
    )
}
