//! The menu, presets (open, save, save as, revert, export for deployment, diff, undo) and the
//! path and overwrite windows. Every write is atomic and never replaces a file unasked.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use eframe::egui::{self, RichText};

use super::app::{Discard, Modal, PathPurpose, Workbench};
use crate::{Overwrite, Preset};

impl Workbench {
    pub(super) fn menu_ui(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Open images or sequence…").clicked() {
                    self.ask_path(PathPurpose::OpenSource);
                }
                if ui.button("Open the bundled demo").clicked() {
                    self.open_demo();
                }
                ui.separator();
                if ui.button("Open preset…").clicked() {
                    self.ask_path(PathPurpose::OpenPreset);
                }
                if ui.add(egui::Button::new("Save preset").shortcut_text("Ctrl+S")).clicked() {
                    self.save_preset();
                }
                if ui.button("Save preset as…").clicked() {
                    self.ask_path(PathPurpose::SavePresetAs);
                }
                if ui.add_enabled(self.is_dirty(), egui::Button::new("Revert to saved")).clicked() {
                    self.replace_parameters(Discard::Revert);
                }
                if ui.button("Export for deployment…").clicked() {
                    self.ask_path(PathPurpose::Export);
                }
            });
            ui.menu_button("Edit", |ui| {
                if ui
                    .add_enabled(self.history.can_undo(&self.preset), egui::Button::new("Undo").shortcut_text("Ctrl+Z"))
                    .clicked()
                {
                    self.undo();
                }
                if ui
                    .add_enabled(self.history.can_redo(), egui::Button::new("Redo").shortcut_text("Ctrl+Shift+Z"))
                    .clicked()
                {
                    self.redo();
                }
                ui.checkbox(&mut self.show_diff, "Show changes against the saved preset");
            });
            ui.separator();
            let name =
                self.preset_path.as_ref().map_or_else(|| "built-in default".to_string(), |p| p.display().to_string());
            ui.label(RichText::new(format!("preset: {name}")).small());
            if self.is_dirty() {
                let n = self.preset.diff(&self.saved).len();
                if ui
                    .link(RichText::new(format!("unsaved changes ({n})")).color(egui::Color32::from_rgb(255, 200, 80)))
                    .on_hover_text("Show what changed")
                    .clicked()
                {
                    self.show_diff = !self.show_diff;
                }
            }
            if self.is_computing() {
                ui.spinner();
            }
            if let Some(m) = self.messages.last() {
                ui.label(RichText::new(m).small());
            }
        });
        if self.show_diff {
            let mut open = true;
            egui::Window::new("Changes against the saved preset").open(&mut open).show(ui.ctx(), |ui| {
                let d = self.preset.diff(&self.saved);
                if d.is_empty() {
                    ui.label("none");
                }
                egui::Grid::new("diff").striped(true).show(ui, |ui| {
                    for c in d {
                        ui.monospace(c.key);
                        ui.monospace(c.from);
                        ui.label("->");
                        ui.monospace(c.to);
                        ui.end_row();
                    }
                });
            });
            self.show_diff &= open;
        }
    }

    /// A/B: pin the current tuning as B, compare side by side.
    pub(super) fn ab_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            if ui
                .button("Pin as B")
                .on_hover_text("Keep these parameters as B and compare A with it (A | B view)")
                .clicked()
            {
                self.b = Some(self.preset.clone());
                self.settings.view = super::app::View::Compare;
            }
            if self.b.is_some() {
                if ui.button("Clear B").clicked() {
                    self.b = None;
                    if self.settings.view == super::app::View::Compare {
                        self.settings.view = super::app::View::Hazards;
                    }
                }
                if let Some(b) = &self.b {
                    let n = self.preset.diff(b).len();
                    ui.label(format!("A differs from B in {n} values"));
                }
            }
        });
    }

    fn ask_path(&mut self, purpose: PathPurpose) {
        self.modal = Some(Modal::Path { purpose, text: String::new() });
    }

    /// The hint in an empty path window: where the current source or preset is.
    fn path_hint(&self, purpose: PathPurpose) -> String {
        let shown = match purpose {
            PathPurpose::OpenSource => self.source_path.as_ref(),
            PathPurpose::OpenPreset | PathPurpose::SavePresetAs | PathPurpose::Export => self.preset_path.as_ref(),
        };
        shown.map_or_else(|| "a path, or Browse…".into(), |p| format!("e.g. {}", p.display()))
    }

    /// Save: to the preset's own file (asking once per session before replacing it), or Save As.
    pub(super) fn save_preset(&mut self) {
        match self.preset_path.clone() {
            Some(p) => {
                let agreed = self.overwrite_ok.contains(&p);
                self.write_preset(&p, PathPurpose::SavePresetAs, agreed);
            }
            None => self.ask_path(PathPurpose::SavePresetAs),
        }
    }

    /// Writes the preset (or its export) to `path`; an existing file is only replaced with
    /// `overwrite`, else the user is asked.
    pub(super) fn write_preset(&mut self, path: &Path, purpose: PathPurpose, overwrite: bool) {
        if !overwrite && path.exists() {
            self.modal = Some(Modal::Overwrite { path: path.to_path_buf(), purpose });
            return;
        }
        let mode = if overwrite { Overwrite::Yes } else { Overwrite::No };
        let result = if purpose == PathPurpose::Export {
            self.preset.export(path, &self.provenance(), mode)
        } else {
            self.preset.save(path, mode)
        };
        match result {
            Ok(()) if purpose == PathPurpose::Export => {
                self.note(format!("exported {} (loaded back through the engine: equal)", path.display()));
            }
            Ok(()) => {
                self.saved = self.preset.clone();
                self.preset_path = Some(path.to_path_buf());
                if !self.overwrite_ok.iter().any(|p| p == path) {
                    self.overwrite_ok.push(path.to_path_buf());
                }
                self.note(format!("saved {}", path.display()));
            }
            Err(e) => self.note(format!("cairn: {e}")),
        }
    }

    /// Where the exported preset comes from.
    fn provenance(&self) -> Vec<String> {
        let mut lines = vec![
            format!("Exported by cairn {} on {}", env!("CARGO_PKG_VERSION"), utc_now()),
            format!(
                "Tuned on: {}",
                self.source_path.as_ref().map_or_else(|| "no source".into(), |p| p.display().to_string())
            ),
        ];
        if let Some(from) = &self.preset_path {
            lines.push(format!("Starting from the preset {}", from.display()));
        }
        if let Some(b) = self.batch.as_ref().and_then(|b| b.done.as_ref()).filter(|b| b.preset == self.preset) {
            let t = &b.summary.tracks;
            let mut s = format!(
                "Batch run: {} frames, {} skipped, {} hazards kept, {} confirmed tracks",
                b.summary.done,
                b.summary.failed,
                b.summary.hazards,
                t.lengths.len()
            );
            if let Some(f1) = b.mean_object_f1() {
                let _ = write!(s, ", mean object F1 {f1:.3} against the truth");
            }
            lines.push(s);
        } else if let Some(sc) = self.shown.as_ref().and_then(|s| s.score.map(|sc| (s.frame, sc))) {
            lines.push(format!(
                "Frame {} scores: object F1 {:.3}, pixel F1 {:.3}, {} false positives (no batch run with these parameters)",
                sc.0,
                sc.1.objects.f1(),
                sc.1.pixels.f1(),
                sc.1.objects.fp
            ));
        }
        lines.push("Runs unchanged in `cairn run --preset THIS_FILE`.".into());
        lines
    }

    pub(super) fn modal_ui(&mut self, ctx: &egui::Context) {
        let Some(modal) = self.modal.take() else { return };
        let mut keep = true;
        let mut action: Option<(PathPurpose, PathBuf, bool)> = None;
        let modal = match modal {
            Modal::Path { purpose, mut text } => {
                let hint = self.path_hint(purpose);
                let title = match purpose {
                    PathPurpose::OpenSource => "Open images, a stereo sequence or a ROS 2 bag (.mcap)",
                    PathPurpose::OpenPreset => "Open a preset",
                    PathPurpose::SavePresetAs => "Save the preset as",
                    PathPurpose::Export => "Export the preset for deployment",
                };
                egui::Window::new(title).collapsible(false).resizable(false).show(ctx, |ui| {
                    ui.horizontal(|ui| {
                        let label = ui.label("Path");
                        let r = ui
                            .add(egui::TextEdit::singleline(&mut text).hint_text(hint).desired_width(420.0))
                            .labelled_by(label.id);
                        if r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)) && !text.is_empty() {
                            action = Some((purpose, PathBuf::from(&text), false));
                        }
                        if ui.button("Browse…").clicked()
                            && let Some(p) = browse(purpose)
                        {
                            text = p.display().to_string();
                        }
                    });
                    ui.horizontal(|ui| {
                        let ok = match purpose {
                            PathPurpose::OpenSource | PathPurpose::OpenPreset => "Open",
                            PathPurpose::SavePresetAs => "Save",
                            PathPurpose::Export => "Export",
                        };
                        if ui.add_enabled(!text.is_empty(), egui::Button::new(ok)).clicked() {
                            action = Some((purpose, PathBuf::from(&text), false));
                        }
                        if ui.button("Cancel").clicked() {
                            keep = false;
                        }
                    });
                });
                Modal::Path { purpose, text }
            }
            Modal::Overwrite { path, purpose } => {
                egui::Window::new("Replace the file?").collapsible(false).resizable(false).show(ctx, |ui| {
                    ui.label(format!("{} exists. Replace it with the current parameters?", path.display()));
                    ui.horizontal(|ui| {
                        if ui.button("Replace").clicked() {
                            action = Some((purpose, path.clone(), true));
                        }
                        if ui.button("Cancel").clicked() {
                            keep = false;
                        }
                    });
                });
                Modal::Overwrite { path, purpose }
            }
            discard @ Modal::Discard { .. } => discard,
        };
        let modal = match modal {
            Modal::Discard { then } => {
                let mut go = false;
                egui::Window::new("Discard unsaved changes?").collapsible(false).resizable(false).show(ctx, |ui| {
                    let n = self.preset.diff(&self.saved).len();
                    ui.label(format!(
                        "The parameters have {n} unsaved changes. Discard them? (Save or Save As keeps them.)"
                    ));
                    ui.horizontal(|ui| {
                        go = ui.button("Discard").clicked();
                        if ui.button("Keep them").clicked() {
                            keep = false;
                        }
                    });
                });
                if go {
                    self.discard_into(then);
                    keep = false;
                    None
                } else {
                    Some(Modal::Discard { then })
                }
            }
            other => Some(other),
        };
        if keep
            && action.is_none()
            && let Some(m) = modal
        {
            self.modal = Some(m);
        }
        if let Some((purpose, path, overwrite)) = action {
            match purpose {
                PathPurpose::OpenSource => self.open_source(&path),
                PathPurpose::OpenPreset => self.replace_parameters(Discard::Open(path)),
                // A saved path is remembered as agreed to by `write_preset` itself.
                PathPurpose::SavePresetAs | PathPurpose::Export => self.write_preset(&path, purpose, overwrite),
            }
        }
    }

    /// Loads a preset through the engine's loader and reports whether it equals the current
    /// parameters (used by tests and after an export).
    #[must_use]
    pub fn preset_on_disk_equals(&self, path: &Path) -> bool {
        Preset::load(path).is_ok_and(|p| p == self.preset)
    }
}

/// The native file dialog (xdg portal); `None` when cancelled or when there is no portal.
fn browse(purpose: PathPurpose) -> Option<PathBuf> {
    let d = rfd::FileDialog::new();
    match purpose {
        PathPurpose::OpenSource => d.pick_folder(),
        PathPurpose::OpenPreset => d.add_filter("preset", &["ron"]).pick_file(),
        PathPurpose::SavePresetAs | PathPurpose::Export => d.add_filter("preset", &["ron"]).save_file(),
    }
}

/// The date and time now, UTC, as `YYYY-MM-DD HH:MM UTC`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let days = (secs / 86_400) as i64;
    let (y, m, d) = civil_from_days(days);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02} UTC", secs % 86_400 / 3600, secs % 3600 / 60)
}

/// Days since 1970-01-01 to a proleptic Gregorian date (H. Hinnant's civil_from_days).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates_from_day_counts() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(20_802), (2026, 12, 15));
    }
}
