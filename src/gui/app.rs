//! The workbench's state and frame loop. Persisted settings (`Settings`) are kept apart from
//! runtime state (textures, the worker, jobs).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use eframe::egui::{self, Key, KeyboardShortcut, Modifiers, TextureHandle, TextureOptions};
use serde::{Deserialize, Serialize};

use super::history::History;
use super::jobs::{BatchJob, RerunJob};
use super::worker::{Answer, Image, Request, Shown, Worker};
use crate::Preset;
use crate::input::frames::FrameSource;

/// What the window remembers between runs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// The source open at exit.
    pub source: Option<PathBuf>,
    /// The frame shown at exit.
    pub frame: usize,
    /// The preset file the parameters came from.
    pub preset_path: Option<PathBuf>,
    /// The parameters at exit, saved or not: nothing tuned is lost when the window closes.
    pub preset: Option<Preset>,
    /// The saved preset they were tuned from (to show unsaved changes and a diff).
    pub saved: Option<Preset>,
    /// Playback rate (frames per second).
    pub rate_fps: f32,
    /// Playback speed of a bag, against its recorded time (1 = as recorded).
    pub bag_speed: f32,
    /// The main view.
    pub view: View,
    /// Overlays on the Hazards view.
    pub overlays: Overlays,
}

/// What the Hazards view draws over the image (one switch each, as the checkboxes show them).
#[allow(clippy::struct_excessive_bools)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Overlays {
    /// The truth mask, when the source has one.
    pub truth: bool,
    /// The fixed-region masks.
    pub masks: bool,
    /// Blobs and hazards that were filtered out.
    pub filtered: bool,
    /// Track trails.
    pub trails: bool,
}

impl Default for Overlays {
    fn default() -> Self {
        Self { truth: true, masks: true, filtered: true, trails: true }
    }
}

/// What the centre shows large.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum View {
    /// The image with boxes, tracks, masks and truth.
    #[default]
    Hazards,
    /// The image as loaded.
    Input,
    /// After histogram equalisation.
    Equalised,
    /// The final saliency map.
    Saliency,
    /// The binary map.
    Binary,
    /// The disparity map.
    Disparity,
    /// The instance stage's full-resolution contrast.
    Contrast,
    /// The instance stage's candidates, one colour each.
    Instances,
    /// Height above the ground (the ground stage).
    Height,
    /// Every feature map in a labelled grid.
    FeatureGrid,
    /// One feature map, by name.
    Feature(String),
    /// A and B side by side.
    Compare,
}

/// Textures of the answer on screen.
#[derive(Default)]
pub(super) struct Textures {
    pub input: Option<TextureHandle>,
    pub input_pixels: Option<Image>,
    pub equalised: Option<TextureHandle>,
    pub features: Vec<(String, TextureHandle)>,
    pub saliency: Option<TextureHandle>,
    pub binary: Option<TextureHandle>,
    pub contrast: Option<TextureHandle>,
    pub instances: Option<TextureHandle>,
    pub height: Option<TextureHandle>,
    pub excluded: Option<TextureHandle>,
    pub disparity: Option<TextureHandle>,
    pub truth: Option<TextureHandle>,
    pub b_binary: Option<TextureHandle>,
}

/// A window asking for a path or a confirmation.
pub(super) enum Modal {
    /// Type (or browse for) a path.
    Path { purpose: PathPurpose, text: String },
    /// The file exists: overwrite it?
    Overwrite { path: PathBuf, purpose: PathPurpose },
    /// The parameters have unsaved changes: drop them?
    Discard { then: Discard },
}

/// What replaces unsaved parameters once the user agrees.
#[derive(Clone, Debug)]
pub(super) enum Discard {
    /// Another preset file.
    Open(PathBuf),
    /// The saved preset.
    Revert,
}

/// What a path window is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum PathPurpose {
    OpenSource,
    OpenPreset,
    SavePresetAs,
    Export,
}

/// Mask drawing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) enum MaskTool {
    #[default]
    Off,
    Rect,
    Polygon,
    Move,
}

/// Zoom and pan of the main view.
#[derive(Clone, Copy, Debug)]
pub(super) struct ZoomPan {
    pub zoom: f32,
    pub offset: egui::Vec2,
}

impl Default for ZoomPan {
    fn default() -> Self {
        Self { zoom: 1.0, offset: egui::Vec2::ZERO }
    }
}

/// The workbench.
pub struct Workbench {
    pub(super) settings: Settings,
    pub(super) demo: PathBuf,
    pub(super) preset: Preset,
    pub(super) saved: Preset,
    pub(super) preset_path: Option<PathBuf>,
    /// Paths the user has agreed to overwrite in this session.
    pub(super) overwrite_ok: Vec<PathBuf>,
    pub(super) history: History,
    pub(super) source: Option<Arc<FrameSource>>,
    pub(super) source_path: Option<PathBuf>,
    pub(super) source_id: u64,
    pub(super) source_error: Option<String>,
    pub(super) frame: usize,
    pub(super) playing: bool,
    pub(super) next_step_s: f64,
    worker: Option<Worker>,
    generation: u64,
    requested: Option<(u64, usize, Preset, Option<Preset>)>,
    /// The newest generation answered (shown or failed).
    answered: u64,
    pub(super) shown: Option<Box<Shown>>,
    pub(super) frame_error: Option<(usize, String)>,
    pub(super) tex: Textures,
    pub(super) b: Option<Preset>,
    pub(super) zoom: ZoomPan,
    pub(super) hover_px: Option<[f32; 2]>,
    pub(super) mask_tool: MaskTool,
    pub(super) drawing: Vec<[f32; 2]>,
    pub(super) selected_mask: Option<usize>,
    pub(super) batch: Option<BatchJob>,
    pub(super) rerun: Option<RerunJob>,
    #[cfg_attr(not(feature = "rerun"), allow(dead_code))] // typed beside "Send to Rerun"
    pub(super) rerun_url: String,
    pub(super) messages: Vec<String>,
    pub(super) modal: Option<Modal>,
    pub(super) show_diff: bool,
    pub(super) ui_frame_ms: f32,
    title: String,
}

impl Workbench {
    /// A workbench from the previous session's settings, opening `path` if given, else the
    /// last source, else the demo at `demo`.
    #[must_use]
    pub fn new(settings: Settings, path: Option<PathBuf>, demo: &Path) -> Self {
        let saved = settings.saved.clone().unwrap_or_else(Preset::builtin);
        let preset = settings.preset.clone().unwrap_or_else(|| saved.clone());
        let mut history = History::default();
        history.reset(&preset);
        let mut wb = Self {
            demo: demo.to_path_buf(),
            preset,
            saved,
            preset_path: settings.preset_path.clone(),
            overwrite_ok: Vec::new(),
            history,
            source: None,
            source_path: None,
            source_id: 0,
            source_error: None,
            frame: 0,
            playing: false,
            next_step_s: 0.0,
            worker: None,
            generation: 0,
            requested: None,
            answered: 0,
            shown: None,
            frame_error: None,
            tex: Textures::default(),
            b: None,
            zoom: ZoomPan::default(),
            hover_px: None,
            mask_tool: MaskTool::Off,
            drawing: Vec::new(),
            selected_mask: None,
            batch: None,
            rerun: None,
            rerun_url: String::new(),
            messages: Vec::new(),
            modal: None,
            show_diff: false,
            ui_frame_ms: 0.0,
            title: String::new(),
            settings,
        };
        if wb.settings.bag_speed.is_nan() || wb.settings.bag_speed <= 0.0 {
            wb.settings.bag_speed = 1.0;
        }
        if wb.settings.rate_fps <= 0.0 {
            wb.settings.rate_fps = 4.0;
        }
        let remembered_frame = wb.settings.frame;
        match (path, wb.settings.source.clone()) {
            (Some(p), _) => wb.open_source(&p),
            (None, Some(p)) if p.exists() => {
                wb.open_source(&p);
                wb.frame = remembered_frame.min(wb.frame_count().saturating_sub(1));
            }
            _ => wb.open_demo(),
        }
        wb
    }

    /// Applies the command line's choices over the remembered ones.
    pub fn apply_launch(&mut self, launch: &super::Launch) {
        if let Some(p) = &launch.preset {
            self.open_preset(p);
        }
        if let Some(p) = &launch.compare {
            match Preset::load(p) {
                Ok(b) => {
                    self.b = Some(b);
                    self.settings.view = View::Compare;
                }
                Err(e) => self.note(format!("cairn: {e}")),
            }
        }
        if let Some(v) = &launch.view {
            self.settings.view = v.clone();
        }
        if let Some(f) = launch.frame {
            self.set_frame(f);
        }
    }

    /// Opens the bundled demo: the synthetic stereo sequence with the hazard-camera preset.
    pub fn open_demo(&mut self) {
        let demo = self.demo.clone();
        // The project's presets/ beside assets/ (assets/demo/sequence → the crate's root).
        let preset = demo.ancestors().map(|d| d.join("presets/faster_hazcam.ron")).find(|p| p.is_file());
        if self.settings.preset.is_none()
            && let Some(p) = preset
        {
            self.open_preset(&p);
        }
        self.open_source(&demo);
    }

    /// Opens an image, a folder or a stereo sequence; a fault is shown in the window.
    pub fn open_source(&mut self, path: &Path) {
        self.source_id += 1;
        self.frame = 0;
        self.playing = false;
        self.shown = None;
        self.frame_error = None;
        self.tex = Textures::default();
        self.requested = None;
        // Answers still in flight are for the old source.
        self.answered = self.generation;
        self.batch = None;
        self.source_path = Some(path.to_path_buf());
        match FrameSource::open(path) {
            Ok(mut s) => {
                // The demo's `disparity/` is its truth: match its pairs, as `cairn demo` does.
                if path == self.demo {
                    s.match_pairs();
                }
                self.source = Some(Arc::new(s));
                self.source_error = None;
                self.settings.source = Some(path.to_path_buf());
            }
            Err(e) => {
                self.source = None;
                self.source_error = Some(e.to_string());
            }
        }
    }

    /// Replaces the parameters with a preset file's; a fault is shown in the window.
    pub fn open_preset(&mut self, path: &Path) {
        match Preset::load(path) {
            Ok(p) => {
                self.preset = p.clone();
                self.saved = p;
                self.preset_path = Some(path.to_path_buf());
                self.history.reset(&self.preset);
                self.note(format!("opened preset {}", path.display()));
            }
            Err(e) => self.note(format!("cairn: {e}")),
        }
    }

    /// Replaces the parameters, asking first when that would drop unsaved changes.
    pub(super) fn replace_parameters(&mut self, then: Discard) {
        if self.is_dirty() {
            self.modal = Some(Modal::Discard { then });
        } else {
            self.discard_into(then);
        }
    }

    pub(super) fn discard_into(&mut self, then: Discard) {
        match then {
            Discard::Open(p) => self.open_preset(&p),
            Discard::Revert => self.preset = self.saved.clone(),
        }
    }

    /// The preset file the parameters came from.
    #[must_use]
    pub fn preset_path(&self) -> Option<&Path> {
        self.preset_path.as_deref()
    }

    /// The parameters being tuned.
    #[must_use]
    pub fn preset(&self) -> &Preset {
        &self.preset
    }

    /// The answer on screen.
    #[must_use]
    pub fn shown(&self) -> Option<&Shown> {
        self.shown.as_deref()
    }

    /// The fault with the open source or the frame on screen, if any.
    #[must_use]
    pub fn error(&self) -> Option<&str> {
        self.source_error.as_deref().or(self.frame_error.as_ref().map(|(_, m)| m.as_str()))
    }

    /// True while the worker has not answered the newest request.
    #[must_use]
    pub fn is_computing(&self) -> bool {
        self.requested.as_ref().is_some_and(|(g, ..)| self.answered < *g)
            || self.worker.as_ref().is_some_and(Worker::is_busy)
    }

    /// True while the worker thread computes or has a request waiting (false once its answer
    /// waits for the next UI frame to take it): what wakes eframe's loop, for the latency bench.
    #[must_use]
    pub fn worker_is_busy(&self) -> bool {
        self.worker.as_ref().is_some_and(Worker::is_busy)
    }

    /// True when the parameters differ from the saved preset.
    #[must_use]
    pub fn is_dirty(&self) -> bool {
        self.preset != self.saved
    }

    /// The messages shown in the status line, oldest first.
    #[must_use]
    pub fn messages(&self) -> &[String] {
        &self.messages
    }

    /// The settings as they would be saved now.
    #[must_use]
    pub fn settings(&self) -> Settings {
        let mut s = self.settings.clone();
        s.preset = Some(self.preset.clone());
        s.saved = Some(self.saved.clone());
        s.preset_path.clone_from(&self.preset_path);
        s.frame = self.frame;
        s
    }

    pub(super) fn note(&mut self, m: String) {
        self.messages.push(m);
        if self.messages.len() > 50 {
            self.messages.remove(0);
        }
    }

    pub(super) fn frame_count(&self) -> usize {
        self.source.as_ref().map_or(0, |s| s.len())
    }

    pub(super) fn set_frame(&mut self, i: usize) {
        let n = self.frame_count();
        if n > 0 {
            self.frame = i.min(n - 1);
        }
    }

    /// Undo one parameter change.
    pub fn undo(&mut self) {
        if let Some(p) = self.history.undo(&self.preset) {
            self.preset = p;
        }
    }

    /// Redo one undone change.
    pub fn redo(&mut self) {
        if let Some(p) = self.history.redo(&self.preset) {
            self.preset = p;
        }
    }

    /// Posts a request when what should be on screen changed.
    fn request_if_needed(&mut self, ctx: &egui::Context) {
        let Some(source) = self.source.clone() else { return };
        let worker = self.worker.get_or_insert_with(|| Worker::spawn(ctx.clone()));
        let same =
            self.requested.as_ref().is_some_and(|(_, f, p, b)| *f == self.frame && *p == self.preset && *b == self.b);
        if same {
            return;
        }
        self.generation += 1;
        worker.request(Request {
            generation: self.generation,
            source,
            source_id: self.source_id,
            frame: self.frame,
            preset: self.preset.clone(),
            b: self.b.clone(),
        });
        self.requested = Some((self.generation, self.frame, self.preset.clone(), self.b.clone()));
    }

    fn take_answers(&mut self, ctx: &egui::Context) {
        let Some(answer) = self.worker.as_ref().and_then(Worker::take_answer) else { return };
        if answer.generation() < self.answered {
            return; // older than the one on screen
        }
        self.answered = answer.generation();
        match answer {
            Answer::Shown(mut s) => {
                self.frame_error = None;
                // The histogram of a saliency map not made again is the one shown.
                if s.histogram.is_none() {
                    s.histogram = self.shown.as_mut().and_then(|p| p.histogram.take());
                }
                self.upload(ctx, &s);
                self.shown = Some(s);
            }
            Answer::Failed { frame, message, .. } => {
                if self.frame_error.as_ref().is_none_or(|(f, m)| *f != frame || *m != message) {
                    self.note(format!("cairn: {message}"));
                }
                // Keep nothing of another frame on screen under this frame's error.
                if self.shown.as_ref().is_some_and(|s| s.frame != frame) {
                    self.shown = None;
                    self.tex = Textures::default();
                }
                self.frame_error = Some((frame, message));
                self.playing = false;
            }
        }
    }

    fn upload(&mut self, ctx: &egui::Context, s: &Shown) {
        let opts = TextureOptions::NEAREST;
        // The images are shared with the answer, not copied.
        let load = |name: &str, img: &Image| ctx.load_texture(name, Arc::clone(img), opts);
        if let Some(i) = &s.input {
            self.tex.input = Some(load("input", i));
            self.tex.input_pixels = Some(Arc::clone(i));
            self.tex.truth = s.truth_overlay.as_ref().map(|t| load("truth", t));
        }
        if let Some(e) = &s.equalised {
            self.tex.equalised = Some(load("equalised", e));
        }
        if !self.preset.equalise {
            self.tex.equalised = None;
        }
        if let Some(f) = &s.features {
            self.tex.features = f.iter().map(|(n, img)| (n.clone(), load(n, img))).collect();
        }
        // A map the worker did not make again stands as it is shown (with `all_maps` every map
        // that exists is sent, so there a missing one is cleared).
        let full = s.all_maps;
        if let Some(m) = &s.saliency {
            self.tex.saliency = Some(load("saliency", m));
        }
        if let Some(m) = &s.binary {
            self.tex.binary = Some(load("binary", m));
        }
        let replace = |shown: &mut Option<TextureHandle>, name: &str, img: &Option<Image>| {
            if full || img.is_some() {
                *shown = img.as_ref().map(|i| load(name, i));
            }
        };
        replace(&mut self.tex.disparity, "disparity", &s.disparity);
        replace(&mut self.tex.contrast, "contrast", &s.contrast);
        replace(&mut self.tex.instances, "instances", &s.instances);
        replace(&mut self.tex.height, "height", &s.height);
        replace(&mut self.tex.excluded, "excluded", &s.excluded);
        self.tex.b_binary = s.b.as_ref().map(|b| load("b_binary", &b.binary));
    }

    fn shortcuts(&mut self, ctx: &egui::Context) {
        let typing = ctx.egui_wants_keyboard_input();
        let (undo, redo, save) = ctx.input_mut(|i| {
            (
                i.consume_shortcut(&KeyboardShortcut::new(Modifiers::COMMAND | Modifiers::SHIFT, Key::Z)),
                i.consume_shortcut(&KeyboardShortcut::new(Modifiers::COMMAND, Key::Z)),
                i.consume_shortcut(&KeyboardShortcut::new(Modifiers::COMMAND, Key::S)),
            )
        });
        // Shift+Z is checked first: Ctrl+Z would also match it.
        if undo {
            self.redo();
        } else if redo {
            self.undo();
        }
        if save {
            self.save_preset();
        }
        if typing {
            return;
        }
        let (space, left, right, del, esc, enter) = ctx.input(|i| {
            (
                i.key_pressed(Key::Space),
                i.key_pressed(Key::ArrowLeft),
                i.key_pressed(Key::ArrowRight),
                i.key_pressed(Key::Delete),
                i.key_pressed(Key::Escape),
                i.key_pressed(Key::Enter),
            )
        });
        if space {
            self.playing = !self.playing;
        }
        if left {
            self.playing = false;
            self.set_frame(self.frame.saturating_sub(1));
        }
        if right {
            self.playing = false;
            self.set_frame(self.frame + 1);
        }
        if del
            && let Some(i) = self.selected_mask.take()
            && i < self.preset.masks.len()
        {
            self.preset.masks.remove(i);
        }
        if esc {
            self.drawing.clear();
        }
        if enter {
            self.finish_polygon();
        }
    }

    fn drop_files(&mut self, ctx: &egui::Context) {
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw.dropped_files.iter().map(|f| f.path().to_path_buf()).filter(|p| !p.as_os_str().is_empty()).collect()
        });
        if let Some(p) = dropped.first() {
            if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("ron")) && !p.ends_with("rig.ron") {
                self.replace_parameters(Discard::Open(p.clone()));
            } else {
                self.open_source(p);
            }
        }
    }

    fn update_title(&mut self, ctx: &egui::Context) {
        let name = self
            .preset_path
            .as_ref()
            .and_then(|p| p.file_name())
            .map_or_else(|| "default preset".to_string(), |n| n.to_string_lossy().into_owned());
        let src = self
            .source_path
            .as_ref()
            .and_then(|p| p.file_name())
            .map(|n| format!(" on {}", n.to_string_lossy()))
            .unwrap_or_default();
        let title = format!("cairn — {name}{}{src}", if self.is_dirty() { " •" } else { "" });
        if title != self.title {
            ctx.send_viewport_cmd(egui::ViewportCommand::Title(title.clone()));
            self.title = title;
        }
    }

    /// The whole window, inside `ui` (the eframe root, or a test harness).
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let started = std::time::Instant::now();
        let ctx = ui.ctx().clone();
        self.take_answers(&ctx);
        self.drop_files(&ctx);
        self.shortcuts(&ctx);
        self.jobs_poll(&ctx);

        egui::Panel::top("menu").show(ui, |ui| self.menu_ui(ui));
        egui::Panel::bottom("playback").show(ui, |ui| self.playback_ui(ui));
        egui::Panel::left("params").resizable(true).default_size(330.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.params_ui(ui));
        });
        egui::Panel::right("inspect").resizable(true).default_size(340.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.inspect_ui(ui));
        });
        egui::CentralPanel::default().show(ui, |ui| self.views_ui(ui));
        self.modal_ui(&ctx);

        // One slider drag is one undo step: commit when the pointer is up.
        if !ctx.input(|i| i.pointer.any_down()) {
            self.history.commit(&self.preset);
        }
        self.playback_tick(&ctx);
        self.request_if_needed(&ctx);
        self.update_title(&ctx);
        if self.is_computing() || self.batch.is_some() || self.rerun.is_some() {
            ctx.request_repaint_after(std::time::Duration::from_millis(50));
        }
        let ms = started.elapsed().as_secs_f32() * 1e3;
        self.ui_frame_ms = if self.ui_frame_ms == 0.0 { ms } else { 0.9 * self.ui_frame_ms + 0.1 * ms };
    }
}

impl eframe::App for Workbench {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, eframe::APP_KEY, &self.settings());
    }

    fn auto_save_interval(&self) -> std::time::Duration {
        // Tuned parameters are what the user made: keep them safe soon after a change.
        std::time::Duration::from_secs(5)
    }
}
