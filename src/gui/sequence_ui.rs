//! The bottom panel: the frame scrubber, play/pause, stepping and rate; the batch run with its
//! progress and plot; Send to Rerun.

use std::fmt::Write as _;

use eframe::egui::{self, RichText};
use egui_plot::{Legend, Line, Plot, PlotPoints};

use super::app::Workbench;
use super::jobs;

impl Workbench {
    pub(super) fn playback_ui(&mut self, ui: &mut egui::Ui) {
        let n = self.frame_count();
        ui.horizontal(|ui| {
            ui.add_enabled_ui(n > 1, |ui| {
                if ui.button("|<").on_hover_text("First frame").clicked() {
                    self.playing = false;
                    self.set_frame(0);
                }
                if ui.button("<").on_hover_text("Step back (<-)").clicked() {
                    self.playing = false;
                    self.set_frame(self.frame.saturating_sub(1));
                }
                let label = if self.playing { "Pause" } else { "Play" };
                if ui.button(label).on_hover_text("Play or pause (space)").clicked() {
                    self.playing = !self.playing;
                }
                if ui.button(">").on_hover_text("Step forward (->)").clicked() {
                    self.playing = false;
                    self.set_frame(self.frame + 1);
                }
                let mut f = self.frame;
                let max = n.saturating_sub(1);
                if ui.add(egui::Slider::new(&mut f, 0..=max).text("frame")).changed() {
                    self.playing = false;
                    self.set_frame(f);
                }
                if self.source.as_ref().is_some_and(|s| s.bag().is_some()) {
                    // A bag plays on its own clock: the message stamps, sped up or slowed down.
                    ui.add(
                        egui::Slider::new(&mut self.settings.bag_speed, 0.1..=10.0)
                            .logarithmic(true)
                            .text("x recorded time"),
                    );
                } else {
                    ui.add(
                        egui::Slider::new(&mut self.settings.rate_fps, 0.5..=30.0).logarithmic(true).text("frames/s"),
                    );
                }
            });
            if let Some(src) = &self.source {
                let at = src.bag().and_then(|b| {
                    let t0 = b.frames.first()?.stamp_ns;
                    Some(format!("t = {:+.3} s, ", (b.frames.get(self.frame)?.stamp_ns - t0) as f64 * 1e-9))
                });
                let line = format!("{} of {n}: {}{}", self.frame, at.unwrap_or_default(), src.name(self.frame));
                ui.label(RichText::new(line).small());
            }
        });
        ui.horizontal(|ui| {
            let can = self.source.is_some() && self.batch.as_ref().is_none_or(|b| b.done.is_some());
            if ui
                .add_enabled(can, egui::Button::new("Run over the sequence"))
                .on_hover_text("Run the current preset over every frame with tracking, then plot the figures")
                .clicked()
                && let Some(src) = self.source.clone()
            {
                self.batch = Some(jobs::start_batch(src, self.preset.clone(), ui.ctx().clone()));
            }
            if let Some(b) = &self.batch {
                if b.done.is_none() {
                    ui.add(egui::ProgressBar::new(b.fraction()).desired_width(200.0).show_percentage());
                    if ui.button("Cancel").clicked() {
                        b.cancel();
                    }
                } else if ui.button("Close the plot").clicked() {
                    self.batch = None;
                }
            }
            ui.separator();
            self.rerun_ui(ui);
        });
        self.batch_plot_ui(ui);
    }

    #[cfg(feature = "rerun")]
    fn rerun_ui(&mut self, ui: &mut egui::Ui) {
        let running = self.rerun.as_ref().is_some_and(|r| r.done.is_none());
        if ui
            .add_enabled(self.source.is_some() && !running, egui::Button::new("Send to Rerun"))
            .on_hover_text(
                "Log the whole sequence with the current preset to the Rerun viewer: a new one, the one at the URL typed beside, or a .rrd file",
            )
            .clicked()
            && let Some(src) = self.source.clone()
        {
            self.rerun = Some(jobs::start_rerun(src, self.preset.clone(), self.rerun_url.clone(), ui.ctx().clone()));
        }
        let label = ui.label(RichText::new("to").small());
        ui.add(
            egui::TextEdit::singleline(&mut self.rerun_url)
                .hint_text("a new viewer, rerun+http://…, or FILE.rrd")
                .desired_width(230.0),
        )
        .labelled_by(label.id);
        if let Some(r) = &self.rerun
            && r.done.is_none()
        {
            ui.add(egui::ProgressBar::new(r.fraction()).desired_width(120.0));
            if ui.button("Stop").clicked() {
                r.cancel();
            }
        }
    }

    #[cfg(not(feature = "rerun"))]
    fn rerun_ui(&mut self, ui: &mut egui::Ui) {
        ui.label(RichText::new("Rerun: built without the `rerun` feature").small());
    }

    fn batch_plot_ui(&mut self, ui: &mut egui::Ui) {
        let Some(out) = self.batch.as_ref().and_then(|b| b.done.as_ref()) else { return };
        let s = &out.summary;
        let (mean, max) = s.tracks.length_mean_max();
        let mut line = format!(
            "{} frames ({} skipped) in {:.1} s · {} hazards kept · tracks: {} confirmed, {mean:.1} frames on average (longest {max}), {:.0} % of placed hazards in confirmed tracks, {} jumps, {} flickers",
            s.done,
            s.failed,
            s.seconds,
            s.hazards,
            s.tracks.lengths.len(),
            100.0 * s.tracks.confirmed_share(),
            s.tracks.jumps,
            s.tracks.flickers
        );
        if let Some(f1) = out.mean_object_f1() {
            let _ = write!(line, " · mean object F1 {f1:.3}");
        }
        if out.preset != self.preset {
            line.push_str(" · (parameters changed since this run)");
        }
        ui.label(RichText::new(line).small());
        let rows = &out.rows;
        let pts = |f: &dyn Fn(&jobs::BatchRow) -> Option<f64>| -> PlotPoints<'static> {
            rows.iter().filter_map(|r| f(r).map(|v| [r.frame as f64, v])).collect::<Vec<[f64; 2]>>().into()
        };
        let frame = self.frame as f64;
        let clicked = Plot::new("batch")
            .height(130.0)
            .legend(Legend::default())
            .x_axis_label("frame")
            .show(ui, |plot| {
                plot.line(Line::new("hazards kept", pts(&|r| Some(r.hazards as f64))));
                plot.line(Line::new("in confirmed tracks", pts(&|r| Some(r.tracked as f64))));
                if rows.iter().any(|r| r.object_f1.is_some()) {
                    plot.line(Line::new("object F1 × 10", pts(&|r| r.object_f1.map(|v| 10.0 * v))));
                    plot.line(Line::new("pixel F1 × 10", pts(&|r| r.pixel_f1.map(|v| 10.0 * v))));
                    plot.line(Line::new("false positives", pts(&|r| r.false_positives.map(|v| v as f64))));
                }
                plot.vline(egui_plot::VLine::new("shown", frame));
                plot.response().clicked().then(|| plot.pointer_coordinate()).flatten()
            })
            .inner;
        for n in out.notices.iter().take(3) {
            ui.label(RichText::new(n).small());
        }
        if let Some(p) = clicked {
            self.playing = false;
            self.set_frame(p.x.round().max(0.0) as usize);
        }
    }

    /// Steps the playback when the frame on screen has been answered and its time is up.
    pub(super) fn playback_tick(&mut self, ctx: &egui::Context) {
        if !self.playing {
            return;
        }
        let n = self.frame_count();
        if self.frame + 1 >= n {
            self.playing = false;
            return;
        }
        let now = ctx.input(|i| i.time);
        let answered = self.shown.as_ref().is_some_and(|s| s.frame == self.frame) && !self.is_computing();
        if answered && now >= self.next_step_s {
            self.frame += 1;
            // A bag waits the recorded gap to the frame after (at the chosen speed).
            let gap = self.source.as_ref().and_then(|s| s.bag()).and_then(|b| {
                let (a, c) = (b.frames.get(self.frame)?, b.frames.get(self.frame + 1)?);
                Some((c.stamp_ns - a.stamp_ns) as f64 * 1e-9)
            });
            self.next_step_s = now
                + match gap {
                    Some(g) => (g / f64::from(self.settings.bag_speed.max(0.1))).clamp(0.0, 10.0),
                    None => 1.0 / f64::from(self.settings.rate_fps.max(0.1)),
                };
        }
        ctx.request_repaint_after(std::time::Duration::from_millis(15));
    }

    /// Moves finished jobs' outcomes in and reports them.
    pub(super) fn jobs_poll(&mut self, _ctx: &egui::Context) {
        let mut notes = Vec::new();
        if let Some(b) = &mut self.batch
            && b.done.is_none()
            && b.poll()
            && let Some(out) = &b.done
        {
            notes.push(format!("batch run: {} frames, {} skipped", out.summary.done, out.summary.failed));
            notes.extend(out.notices.iter().cloned());
        }
        if let Some(r) = &mut self.rerun
            && r.done.is_none()
            && r.poll()
            && let Some(res) = &r.done
        {
            notes.push(match res {
                Ok(m) | Err(m) => m.clone(),
            });
        }
        for n in notes {
            self.note(n);
        }
    }
}
