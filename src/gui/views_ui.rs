//! The centre: thumbnails of every map, the large view with zoom and pan, overlays (boxes,
//! labels, tracks, masks, truth), mask drawing; and the right panel with the values under the
//! cursor, the score, the hazards and the timings.

use std::fmt::Write as _;

use eframe::egui::{self, Color32, Pos2, Rect, RichText, Sense, Stroke, TextureHandle, Vec2};

use super::app::{MaskTool, View, Workbench};
use crate::hazard::HazardStatus;
use crate::preprocess::Region;
use crate::segment::BlobStatus;
use crate::stereo::is_valid;

const KEPT: Color32 = Color32::from_rgb(60, 230, 90);
const FILTERED: Color32 = Color32::from_rgb(255, 150, 40);
const SMALL_BLOB: Color32 = Color32::from_rgb(150, 150, 150);
const MASK: Color32 = Color32::from_rgba_premultiplied(140, 20, 20, 110);
const TRAIL: Color32 = Color32::from_rgb(255, 230, 60);
const OUTLINE: Color32 = Color32::from_rgb(80, 200, 255);

/// Where an image of `size` pixels sits in `area`, zoomed and panned.
#[derive(Clone, Copy, Debug)]
pub(super) struct Placement {
    pub rect: Rect,
    pub scale: f32,
}

impl Placement {
    fn new(area: Rect, size: Vec2, zoom: f32, offset: Vec2) -> Self {
        let fit = (area.width() / size.x).min(area.height() / size.y).max(1e-3);
        let scale = fit * zoom;
        let rect = Rect::from_center_size(area.center() + offset, size * scale);
        Self { rect, scale }
    }

    fn to_screen(self, p: [f32; 2]) -> Pos2 {
        self.rect.min + Vec2::new(p[0], p[1]) * self.scale
    }

    fn to_image(self, p: Pos2) -> [f32; 2] {
        let v = (p - self.rect.min) / self.scale;
        [v.x, v.y]
    }
}

impl Workbench {
    pub(super) fn views_ui(&mut self, ui: &mut egui::Ui) {
        if let Some(e) = self.error().map(str::to_owned) {
            ui.colored_label(Color32::from_rgb(255, 110, 90), RichText::new(format!("Error: {e}")).strong());
        }
        if self.source.is_none() {
            ui.centered_and_justified(|ui| {
                ui.label("Open an image, a folder of images or a stereo sequence (File -> Open, or drop it here).");
            });
            return;
        }
        self.thumbnails_ui(ui);
        if self.settings.view == View::Hazards {
            ui.horizontal(|ui| {
                let o = &mut self.settings.overlays;
                ui.label(RichText::new("Show:").small());
                ui.checkbox(&mut o.truth, "truth");
                ui.checkbox(&mut o.masks, "masks");
                ui.checkbox(&mut o.filtered, "filtered");
                ui.checkbox(&mut o.trails, "trails");
                ui.label(
                    RichText::new("kept boxes green, filtered orange (reason), small blobs grey; truth blue").small(),
                );
            });
        } else {
            ui.separator();
        }
        let view = self.settings.view.clone();
        match view {
            View::FeatureGrid => self.feature_grid_ui(ui),
            View::Compare => self.compare_ui(ui),
            _ => {
                let tex = self.texture_for(&view);
                match tex {
                    Some(t) => self.image_view_ui(ui, &t, view == View::Hazards),
                    None => {
                        ui.label(if self.is_computing() { "computing…" } else { "nothing to show in this view" });
                    }
                }
            }
        }
    }

    fn texture_for(&self, view: &View) -> Option<TextureHandle> {
        match view {
            View::Hazards | View::Input => self.tex.input.clone(),
            View::Equalised => self.tex.equalised.clone(),
            View::Saliency => self.tex.saliency.clone(),
            View::Binary => self.tex.binary.clone(),
            View::Disparity => self.tex.disparity.clone(),
            View::Contrast => self.tex.contrast.clone(),
            View::Instances => self.tex.instances.clone(),
            View::Height => self.tex.height.clone(),
            View::Feature(name) => self.tex.features.iter().find(|(n, _)| n == name).map(|(_, t)| t.clone()),
            View::FeatureGrid | View::Compare => None,
        }
    }

    fn thumbnails_ui(&mut self, ui: &mut egui::Ui) {
        let mut entries: Vec<(View, String, Option<TextureHandle>)> = vec![
            (View::Hazards, "Hazards".into(), self.tex.input.clone()),
            (View::Input, "Input".into(), self.tex.input.clone()),
        ];
        if self.preset.equalise {
            entries.push((View::Equalised, "Equalised".into(), self.tex.equalised.clone()));
        }
        // Rudinac's channels and the spectral map are few: show each; Itti's 45 go in the grid.
        if self.tex.features.len() <= 4 {
            for (n, t) in &self.tex.features {
                entries.push((View::Feature(n.clone()), format!("map {n}"), Some(t.clone())));
            }
        } else {
            let first = self.tex.features.iter().find(|(n, _)| n == "I").or(self.tex.features.first());
            entries.push((
                View::FeatureGrid,
                format!("{} feature maps", self.tex.features.len()),
                first.map(|(_, t)| t.clone()),
            ));
        }
        entries.push((View::Saliency, "Saliency".into(), self.tex.saliency.clone()));
        entries.push((View::Binary, "Binary".into(), self.tex.binary.clone()));
        if self.tex.contrast.is_some() {
            entries.push((View::Contrast, "Contrast".into(), self.tex.contrast.clone()));
            entries.push((View::Instances, "Instances".into(), self.tex.instances.clone()));
        }
        if self.tex.height.is_some() {
            entries.push((View::Height, "Height".into(), self.tex.height.clone()));
        }
        if self.tex.disparity.is_some() {
            entries.push((View::Disparity, "Disparity".into(), self.tex.disparity.clone()));
        }
        if self.b.is_some() {
            entries.push((View::Compare, "A | B".into(), self.tex.b_binary.clone()));
        }
        egui::ScrollArea::horizontal().id_salt("thumbs").show(ui, |ui| {
            ui.horizontal(|ui| {
                for (view, label, tex) in entries {
                    let selected = self.settings.view == view;
                    ui.vertical(|ui| {
                        let clicked = match &tex {
                            Some(t) => {
                                let size = t.size_vec2();
                                let h = 58.0;
                                let w = (size.x / size.y.max(1.0) * h).clamp(30.0, 110.0);
                                let mut r = ui
                                    .add(egui::Image::new(t).fit_to_exact_size(Vec2::new(w, h)).sense(Sense::click()));
                                if selected {
                                    ui.painter().rect_stroke(
                                        r.rect,
                                        2.0,
                                        Stroke::new(2.0, Color32::LIGHT_BLUE),
                                        egui::StrokeKind::Outside,
                                    );
                                }
                                r = r.on_hover_text(format!("Show {label} large"));
                                r.clicked()
                            }
                            None => false,
                        };
                        if ui.selectable_label(selected, &label).clicked() || clicked {
                            self.settings.view = view.clone();
                        }
                    });
                }
            });
        });
    }

    fn feature_grid_ui(&mut self, ui: &mut egui::Ui) {
        ui.label(
            RichText::new(
                "Itti-Koch-Niebur feature maps: centre-surround I(c,s), RG(c,s), BY(c,s), O0..O135(c,s); conspicuity I, C, O. Click one to enlarge.",
            )
            .small(),
        );
        let maps = self.tex.features.clone();
        egui::ScrollArea::vertical().id_salt("grid").show(ui, |ui| {
            let cols = ((ui.available_width() / 150.0).floor() as usize).max(1);
            let w = (ui.available_width() / cols as f32 - 8.0).max(60.0);
            egui::Grid::new("features").spacing([6.0, 6.0]).show(ui, |ui| {
                for (i, (name, t)) in maps.iter().enumerate() {
                    ui.vertical(|ui| {
                        let size = t.size_vec2();
                        let h = w * size.y / size.x.max(1.0);
                        if ui
                            .add(egui::Image::new(t).fit_to_exact_size(Vec2::new(w, h)).sense(Sense::click()))
                            .clicked()
                        {
                            self.settings.view = View::Feature(name.clone());
                        }
                        ui.label(RichText::new(format!("{name}  {}×{}", size.x, size.y)).small());
                    });
                    if (i + 1) % cols == 0 {
                        ui.end_row();
                    }
                }
            });
        });
    }

    fn compare_ui(&mut self, ui: &mut egui::Ui) {
        let Some(s) = &self.shown else { return };
        let Some(b) = &s.b else {
            ui.label("Pin the current parameters as B (right panel) to compare two tunings.");
            return;
        };
        let score_text = |sc: Option<crate::eval::truth::LiveScore>, kept: usize| match sc {
            Some(sc) => format!(
                "{kept} hazards · object F1 {:.2} · pixel F1 {:.2} · {} false positives",
                sc.objects.f1(),
                sc.pixels.f1(),
                sc.objects.fp
            ),
            None => format!("{kept} hazards"),
        };
        let a_kept = s.result.hazards.iter().filter(|h| h.status == HazardStatus::Kept).count();
        let b_kept = b.result.hazards.iter().filter(|h| h.status == HazardStatus::Kept).count();
        let (ta, tb) = (self.tex.binary.clone(), self.tex.b_binary.clone());
        let (sa, sb) = (score_text(s.score, a_kept), score_text(b.score, b_kept));
        ui.columns(2, |cols| {
            for (ui, (title, tex, text)) in cols.iter_mut().zip([("A (tuning)", ta, sa), ("B (pinned)", tb, sb)]) {
                ui.strong(title);
                ui.label(text);
                if let Some(t) = tex {
                    let avail = ui.available_size();
                    let size = t.size_vec2();
                    let k = (avail.x / size.x).min((avail.y - 10.0) / size.y).max(0.01);
                    ui.add(egui::Image::new(&t).fit_to_exact_size(size * k));
                }
            }
        });
    }

    /// The large view: zoom with the wheel, pan by dragging (right button while drawing masks),
    /// double-click to fit.
    fn image_view_ui(&mut self, ui: &mut egui::Ui, tex: &TextureHandle, overlays: bool) {
        let area = ui.available_rect_before_wrap();
        let (resp, painter) = ui.allocate_painter(area.size(), Sense::click_and_drag());
        let Some(shown) = &self.shown else { return };
        let size = Vec2::new(shown.result.width as f32, shown.result.height as f32);
        let tex_size = tex.size_vec2();
        let size = if size.x > 0.0 { size } else { tex_size };

        // Zoom about the cursor.
        if let Some(hover) = resp.hover_pos() {
            let (scroll, pinch) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta()));
            let factor = pinch * (scroll * 0.002).exp();
            if (factor - 1.0).abs() > 1e-4 {
                let before = Placement::new(area, size, self.zoom.zoom, self.zoom.offset);
                let at = before.to_image(hover);
                self.zoom.zoom = (self.zoom.zoom * factor).clamp(0.2, 40.0);
                let after = Placement::new(area, size, self.zoom.zoom, self.zoom.offset);
                self.zoom.offset += hover - after.to_screen(at);
            }
        }
        let drawing = overlays && self.mask_tool != MaskTool::Off;
        let pans = if drawing { resp.dragged_by(egui::PointerButton::Secondary) } else { resp.dragged() };
        if pans || resp.dragged_by(egui::PointerButton::Middle) {
            self.zoom.offset += resp.drag_delta();
        }
        if resp.double_clicked() && !drawing {
            self.zoom = super::app::ZoomPan::default();
        }
        let place = Placement::new(area, size, self.zoom.zoom, self.zoom.offset);
        let painter = painter.with_clip_rect(area);
        let uv = Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
        painter.image(tex.id(), place.rect, uv, Color32::WHITE);
        self.hover_px = resp
            .hover_pos()
            .map(|p| place.to_image(p))
            .filter(|p| p[0] >= 0.0 && p[1] >= 0.0 && p[0] < size.x && p[1] < size.y);

        if overlays {
            let o = self.settings.overlays;
            if o.truth
                && let Some(t) = &self.tex.truth
            {
                painter.image(t.id(), place.rect, uv, Color32::WHITE);
            }
            if o.masks || drawing {
                if let Some(t) = &self.tex.excluded {
                    // What the ground stage left out this frame: above the horizon, too far.
                    painter.image(t.id(), place.rect, uv, Color32::WHITE);
                }
                self.paint_masks(&painter, place, size);
            }
            self.paint_hazards(&painter, place, area, o);
            if drawing {
                self.mask_interaction(&resp, place, size);
            }
        }
        let zoom_text = format!("{:.0} %", place.scale * 100.0);
        painter.text(
            area.right_bottom() - Vec2::new(6.0, 6.0),
            egui::Align2::RIGHT_BOTTOM,
            zoom_text,
            egui::FontId::proportional(12.0),
            Color32::LIGHT_GRAY,
        );
    }

    fn paint_masks(&self, painter: &egui::Painter, place: Placement, size: Vec2) {
        let to = |x: f32, y: f32| place.to_screen([x * size.x, y * size.y]);
        for (i, m) in self.preset.masks.iter().enumerate() {
            let stroke = if self.selected_mask == Some(i) {
                Stroke::new(2.5, Color32::WHITE)
            } else {
                Stroke::new(1.5, Color32::RED)
            };
            match m {
                Region::Rect { x0, y0, x1, y1 } => {
                    let r = Rect::from_min_max(to(*x0, *y0), to(*x1, *y1));
                    painter.rect(r, 0.0, MASK, stroke, egui::StrokeKind::Inside);
                }
                Region::Polygon(pts) => {
                    let pts: Vec<Pos2> = pts.iter().map(|&(x, y)| to(x, y)).collect();
                    painter.add(egui::Shape::closed_line(pts, stroke));
                }
            }
        }
        if !self.drawing.is_empty() {
            let pts: Vec<Pos2> = self.drawing.iter().map(|p| place.to_screen(*p)).collect();
            for p in &pts {
                painter.circle_filled(*p, 3.0, Color32::WHITE);
            }
            if self.mask_tool == MaskTool::Rect && pts.len() == 2 {
                painter.rect_stroke(
                    Rect::from_two_pos(pts[0], pts[1]),
                    0.0,
                    Stroke::new(1.5, Color32::WHITE),
                    egui::StrokeKind::Inside,
                );
            } else {
                painter.add(egui::Shape::line(pts, Stroke::new(1.5, Color32::WHITE)));
            }
        }
    }

    fn paint_hazards(&self, painter: &egui::Painter, place: Placement, area: Rect, o: super::app::Overlays) {
        let Some(s) = &self.shown else { return };
        let font = egui::FontId::proportional(12.0);
        for b in s.result.blobs.iter().filter(|b| o.filtered && b.status != BlobStatus::Kept) {
            let [x, y, w, h] = b.bbox.map(|v| v as f32);
            let r = Rect::from_min_max(place.to_screen([x, y]), place.to_screen([x + w, y + h]));
            painter.rect_stroke(r, 0.0, Stroke::new(1.0, SMALL_BLOB), egui::StrokeKind::Outside);
        }
        for (_, trail) in s.tracks.trails.iter().filter(|_| o.trails) {
            let pts: Vec<Pos2> = trail.iter().map(|c| place.to_screen(*c)).collect();
            if pts.len() > 1 {
                painter.add(egui::Shape::line(pts, Stroke::new(2.0, TRAIL)));
            }
        }
        for h in s.result.hazards.iter().filter(|h| o.filtered || h.status == HazardStatus::Kept) {
            if let Some(b) = s.result.blobs.get(h.blob).filter(|b| b.outline.len() > 2) {
                // The rock's own outline (instance stage), inside its box.
                let pts: Vec<Pos2> =
                    b.outline.iter().map(|p| place.to_screen([p[0] as f32 + 0.5, p[1] as f32 + 0.5])).collect();
                painter.add(egui::Shape::closed_line(pts, Stroke::new(1.0, OUTLINE)));
            }
            let [x, y, w, bh] = h.bbox.map(|v| v as f32);
            let r = Rect::from_min_max(place.to_screen([x, y]), place.to_screen([x + w, y + bh]));
            let (color, width) = if h.status == HazardStatus::Kept { (KEPT, 2.0) } else { (FILTERED, 1.2) };
            painter.rect_stroke(r, 0.0, Stroke::new(width, color), egui::StrokeKind::Outside);
            let mut label = String::new();
            if let Some(id) = h.track_id {
                let _ = write!(label, "#{id} ");
            }
            match (h.range_m, h.diameter_m) {
                (Some(z), Some(d)) => {
                    let _ = write!(label, "{z:.1} m, {d:.2} m wide");
                }
                _ => {
                    let _ = write!(label, "{}×{} px", h.bbox[2], h.bbox[3]);
                }
            }
            if h.status != HazardStatus::Kept {
                let _ = write!(label, " ({})", status_text(h.status));
            }
            let galley = painter.layout_no_wrap(label, font.clone(), color);
            // Above the box, kept inside the view.
            let gs = galley.size();
            let x = r.left().clamp(area.left(), (area.right() - gs.x).max(area.left()));
            let y = (r.top() - 2.0 - gs.y).max(area.top());
            let bg = Rect::from_min_size(Pos2::new(x, y), gs).expand(1.0);
            painter.rect_filled(bg, 2.0, Color32::from_black_alpha(170));
            painter.galley(bg.min + Vec2::splat(1.0), galley, color);
        }
    }

    fn mask_interaction(&mut self, resp: &egui::Response, place: Placement, size: Vec2) {
        let clamp = |p: [f32; 2]| [p[0].clamp(0.0, size.x), p[1].clamp(0.0, size.y)];
        let pointer = resp.interact_pointer_pos().map(|p| clamp(place.to_image(p)));
        match self.mask_tool {
            MaskTool::Off => {}
            MaskTool::Rect => {
                if resp.drag_started_by(egui::PointerButton::Primary)
                    && let Some(p) = pointer
                {
                    self.drawing = vec![p, p];
                }
                if resp.dragged_by(egui::PointerButton::Primary)
                    && let Some(p) = pointer
                    && self.drawing.len() == 2
                {
                    self.drawing[1] = p;
                }
                if resp.drag_stopped() && self.drawing.len() == 2 {
                    let (a, b) = (self.drawing[0], self.drawing[1]);
                    self.drawing.clear();
                    let (x0, x1) = (a[0].min(b[0]) / size.x, a[0].max(b[0]) / size.x);
                    let (y0, y1) = (a[1].min(b[1]) / size.y, a[1].max(b[1]) / size.y);
                    if (x1 - x0) * size.x >= 2.0 && (y1 - y0) * size.y >= 2.0 {
                        self.preset.masks.push(Region::Rect { x0, y0, x1, y1 });
                        self.selected_mask = Some(self.preset.masks.len() - 1);
                    }
                }
            }
            MaskTool::Polygon => {
                if resp.double_clicked() {
                    self.finish_polygon();
                } else if resp.clicked()
                    && let Some(p) = pointer
                {
                    self.drawing.push(p);
                }
            }
            MaskTool::Move => {
                if (resp.clicked() || resp.drag_started_by(egui::PointerButton::Primary))
                    && let Some(p) = pointer
                {
                    let (fx, fy) = (p[0] / size.x, p[1] / size.y);
                    self.selected_mask = self.preset.masks.iter().rposition(|m| m.contains(fx, fy));
                }
                if resp.dragged_by(egui::PointerButton::Primary)
                    && let Some(i) = self.selected_mask
                    && let Some(m) = self.preset.masks.get_mut(i)
                {
                    let d = resp.drag_delta() / place.scale;
                    m.translate(d.x / size.x, d.y / size.y);
                }
            }
        }
    }

    /// Closes the polygon being drawn into a mask.
    pub(super) fn finish_polygon(&mut self) {
        if self.mask_tool != MaskTool::Polygon || self.drawing.len() < 3 {
            return;
        }
        let Some(s) = &self.shown else { return };
        let (w, h) = (s.result.width.max(1) as f32, s.result.height.max(1) as f32);
        let pts = self.drawing.drain(..).map(|p| ((p[0] / w).clamp(0.0, 1.0), (p[1] / h).clamp(0.0, 1.0))).collect();
        self.preset.masks.push(Region::Polygon(pts));
        self.selected_mask = Some(self.preset.masks.len() - 1);
    }

    /// The right panel.
    pub(super) fn inspect_ui(&mut self, ui: &mut egui::Ui) {
        self.ab_ui(ui);
        ui.separator();
        let Some(s) = &self.shown else {
            ui.label(if self.is_computing() { "computing…" } else { "no frame yet" });
            return;
        };
        ui.heading(format!("Frame {} · {}", s.frame, s.name));
        ui.label(format!("{}×{} px{}", s.result.width, s.result.height, if s.result.is_grey { ", grey" } else { "" }));
        if let Some(t) = &s.truth {
            match (t, s.score) {
                (Ok(t), Some(sc)) => {
                    ui.label(
                        RichText::new(format!(
                            "Truth ({}): object F1 {:.2} · pixel F1 {:.2} · {} false positives · {} of {} rocks found",
                            t.path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default(),
                            sc.objects.f1(),
                            sc.pixels.f1(),
                            sc.objects.fp,
                            sc.objects.tp,
                            sc.objects.tp + sc.objects.fn_
                        ))
                        .strong(),
                    );
                }
                (Ok(t), None) => {
                    ui.label(format!("Truth {}: its size does not match the image", t.path.display()));
                }
                (Err(e), _) => {
                    ui.colored_label(Color32::from_rgb(255, 110, 90), format!("truth: {e}"));
                }
            }
        }

        ui.separator();
        ui.strong("Under the cursor");
        self.hover_ui(ui);

        ui.separator();
        let Some(s) = &self.shown else { return };
        let kept = s.result.hazards.iter().filter(|h| h.status == HazardStatus::Kept).count();
        ui.strong(format!("Hazards: {kept} kept, {} filtered", s.result.hazards.len() - kept));
        egui::Grid::new("hazards").striped(true).num_columns(7).show(ui, |ui| {
            for h in ["id", "box (px)", "range", "diameter", "height", "status", "depth"] {
                ui.label(RichText::new(h).small().strong());
            }
            ui.end_row();
            let m = |v: Option<f64>| v.map_or_else(|| "–".to_string(), |v| format!("{v:.2} m"));
            for h in &s.result.hazards {
                ui.label(h.track_id.map_or_else(|| "–".into(), |id| format!("#{id}")));
                ui.label(RichText::new(format!("{}×{}", h.bbox[2], h.bbox[3])).small());
                ui.label(m(h.range_m));
                ui.label(m(h.diameter_m));
                ui.label(m(h.height_m));
                ui.label(status_text(h.status));
                ui.label(RichText::new(format!("{:?}", h.depth_source).to_lowercase()).small());
                ui.end_row();
            }
        });

        ui.separator();
        ui.strong("Tracks");
        let t = &s.tracks;
        if t.stats.frames > 0 {
            let (mean, max) = t.stats.length_mean_max();
            ui.label(format!(
                "since frame {}: {} confirmed, {mean:.1} frames long on average (longest {max}), {:.0} % of placed hazards in confirmed tracks, {} jumps, {} flickers",
                t.from,
                t.stats.lengths.len(),
                100.0 * t.stats.confirmed_share(),
                t.stats.jumps,
                t.stats.flickers
            ));
        }
        ui.label(
            RichText::new("Tracking continues while you step forward one frame at a time with the same parameters.")
                .small(),
        );

        ui.separator();
        ui.strong("Timings");
        ui.label(format!(
            "{} in {:.1} ms on the worker; UI frame {:.1} ms",
            match s.work {
                super::worker::Work::Full => "full recompute".to_string(),
                super::worker::Work::From(r) => format!("re-entered at {r:?}").to_lowercase(),
                super::worker::Work::Nothing => "no change".to_string(),
            },
            s.compute_ms,
            self.ui_frame_ms
        ));
        egui::Grid::new("timings").num_columns(2).show(ui, |ui| {
            for (stage, ms) in &s.result.timings.0 {
                ui.label(*stage);
                ui.label(format!("{ms:.2} ms"));
                ui.end_row();
            }
        });
    }

    fn hover_ui(&self, ui: &mut egui::Ui) {
        self.hover_values_ui(ui);
        let (Some(s), Some([x, y])) = (&self.shown, self.hover_px) else { return };
        if s.result.features.len() <= 4 {
            return;
        }
        egui::CollapsingHeader::new(format!("all {} feature maps at the cursor", s.result.features.len()))
            .id_salt("hover_features")
            .show(ui, |ui| {
                egui::Grid::new("hover_f").num_columns(2).striped(true).show(ui, |ui| feature_rows_ui(ui, s, x, y));
            });
    }

    fn hover_values_ui(&self, ui: &mut egui::Ui) {
        let (Some(s), Some([x, y])) = (&self.shown, self.hover_px) else {
            ui.label(RichText::new("hover over the image to read every map at that pixel").small());
            return;
        };
        let (w, h) = (s.result.width, s.result.height);
        let (xi, yi) = ((x as usize).min(w.saturating_sub(1)), (y as usize).min(h.saturating_sub(1)));
        egui::Grid::new("hover").num_columns(2).striped(true).show(ui, |ui| {
            ui.label("pixel");
            ui.label(format!("({xi}, {yi})"));
            ui.end_row();
            if let Some(img) = &self.tex.input_pixels
                && let Some(c) = img.pixels.get(yi * img.size[0] + xi)
            {
                ui.label("input RGB");
                ui.label(format!("{} {} {}", c.r(), c.g(), c.b()));
                ui.end_row();
            }
            if let Some(v) = s.result.saliency.get(xi, yi) {
                ui.label("saliency");
                ui.label(format!("{v:.3} (threshold {:.3})", s.result.threshold));
                ui.end_row();
            }
            if let Some(v) = s.result.binary.data().get(yi * w + xi) {
                ui.label("binary");
                ui.label(if *v != 0 { "salient" } else { "background" });
                ui.end_row();
            }
            if let Some(d) = s.result.disparity.get(xi, yi) {
                ui.label("disparity");
                if is_valid(d) {
                    let depth = s.camera.filter(|c| c.baseline_m > 0.0).map(|c| c.fx * c.baseline_m / f64::from(d));
                    ui.label(match depth {
                        Some(z) => format!("{d:.2} px -> Z {z:.2} m"),
                        None => format!("{d:.2} px"),
                    });
                } else {
                    ui.label("invalid");
                }
                ui.end_row();
            }
            if let Some(v) = s.result.height_above_ground.get(xi, yi) {
                ui.label("height above ground");
                ui.label(if v.is_finite() { format!("{v:.3} m") } else { "unknown".into() });
                ui.end_row();
            }
            if s.result.features.len() > 4 {
                ui.label(RichText::new("feature maps").small());
                ui.label(RichText::new("(below)").small());
                ui.end_row();
            } else {
                feature_rows_ui(ui, s, x, y);
            }
        });
    }
}

/// One grid row per feature map: its value at image pixel (x, y), read at the map's own scale.
fn feature_rows_ui(ui: &mut egui::Ui, s: &super::worker::Shown, x: f32, y: f32) {
    let (w, h) = (s.result.width as f32, s.result.height as f32);
    for m in &s.result.features {
        let (mw, mh) = (m.map.width(), m.map.height());
        if mw == 0 || mh == 0 {
            continue;
        }
        let (mx, my) = ((x / w * mw as f32) as usize, (y / h * mh as f32) as usize);
        if let Some(v) = m.map.get(mx.min(mw - 1), my.min(mh - 1)) {
            ui.label(RichText::new(&m.name).small());
            ui.label(RichText::new(format!("{v:.3}")).small());
            ui.end_row();
        }
    }
}

fn status_text(s: HazardStatus) -> &'static str {
    match s {
        HazardStatus::Kept => "kept",
        HazardStatus::TooSmall => "too small",
        HazardStatus::TooLarge => "too large",
        HazardStatus::TooFar => "too far",
        HazardStatus::TooLow => "too low",
    }
}
