//! The left panel: every parameter of the preset, each with its unit and a reset to the saved
//! preset's value.

use std::ops::RangeInclusive;

use eframe::egui::{self, RichText};
use egui_plot::{Bar, BarChart, Plot, VLine};

use super::app::{MaskTool, Workbench};
use crate::saliency::{ModelKind, WorkingWidth};
use crate::segment::ThresholdMode;
use crate::stereo::{DisparityMode, Paths};

/// A slider with its unit, a typed-value box and a reset button. True when it changed.
fn slider<T: egui::emath::Numeric>(
    ui: &mut egui::Ui,
    label: &str,
    value: &mut T,
    range: RangeInclusive<T>,
    unit: &str,
    saved: T,
    help: &str,
) -> bool {
    ui.horizontal(|ui| {
        let mut changed = ui
            .add(egui::Slider::new(value, range).text(label).suffix(unit).clamping(egui::SliderClamping::Never))
            .on_hover_text(help)
            .changed();
        let differs = value.to_f64() != saved.to_f64();
        if ui
            .add_enabled(differs, egui::Button::new("reset").small())
            .on_hover_text(format!("Reset {label} to the preset's value ({}{unit})", fmt_num(saved.to_f64())))
            .clicked()
        {
            *value = saved;
            changed = true;
        }
        changed
    })
    .inner
}

fn fmt_num(v: f64) -> String {
    let s = format!("{v:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

impl Workbench {
    pub(super) fn params_ui(&mut self, ui: &mut egui::Ui) {
        let saved = self.saved.clone();
        let p = &mut self.preset;
        ui.heading("Saliency");
        egui::ComboBox::from_label("Model").selected_text(model_name(p.model)).show_ui(ui, |ui| {
            for m in [ModelKind::Itti, ModelKind::Rudinac, ModelKind::SpectralResidual] {
                ui.selectable_value(&mut p.model, m, model_name(m));
            }
        });
        ui.checkbox(&mut p.equalise, "Equalise R, G, B")
            .on_hover_text("Per-channel histogram equalisation before saliency (recomputes from the start)");
        match p.model {
            ModelKind::Itti => {
                let s = &saved.itti;
                slider(ui, "w_I", &mut p.itti.w_i, 0.0..=1.0, "", s.w_i, "Weight of the intensity conspicuity map");
                slider(ui, "w_C", &mut p.itti.w_c, 0.0..=1.0, "", s.w_c, "Weight of the colour conspicuity map");
                slider(ui, "w_O", &mut p.itti.w_o, 0.0..=1.0, "", s.w_o, "Weight of the orientation conspicuity map");
            }
            ModelKind::Rudinac => {
                let s = &saved.rudinac;
                let r = &mut p.rudinac;
                slider(ui, "w_I", &mut r.w_i, 0.0..=1.0, "", s.w_i, "Weight of the intensity channel");
                slider(ui, "w_RG", &mut r.w_rg, 0.0..=1.0, "", s.w_rg, "Weight of the red-green channel");
                slider(ui, "w_BY", &mut r.w_by, 0.0..=1.0, "", s.w_by, "Weight of the blue-yellow channel");
                working_width_ui(ui, "rudinac", &mut r.working_width, s.working_width);
                slider(
                    ui,
                    "blur σ at 64 px",
                    &mut r.sigma_at_64_px,
                    0.0..=8.0,
                    " px",
                    s.sigma_at_64_px,
                    "Smoothing of the residual, scaled with the working width",
                );
                slider(
                    ui,
                    "chroma floor",
                    &mut r.chroma_floor,
                    0.0..=0.5,
                    "",
                    s.chroma_floor,
                    "Below this intensity a pixel has no hue",
                );
            }
            ModelKind::SpectralResidual => {
                let s = &saved.spectral;
                working_width_ui(ui, "spectral", &mut p.spectral.working_width, s.working_width);
                slider(
                    ui,
                    "blur σ at 64 px",
                    &mut p.spectral.sigma_at_64_px,
                    0.0..=8.0,
                    " px",
                    s.sigma_at_64_px,
                    "Smoothing of the residual, scaled with the working width",
                );
            }
        }

        ui.separator();
        ui.heading("Threshold");
        let mut kind = match p.threshold {
            ThresholdMode::Otsu => 0,
            ThresholdMode::OtsuOffset(_) => 1,
            ThresholdMode::Manual(_) => 2,
            ThresholdMode::Hysteresis(_) => 3,
        };
        let before = kind;
        let names = ["Otsu", "Otsu + offset", "Manual", "Hysteresis"];
        egui::ComboBox::from_label("Mode").selected_text(names[kind]).show_ui(ui, |ui| {
            for (k, name) in names.iter().enumerate() {
                ui.selectable_value(&mut kind, k, *name);
            }
        });
        let shown_threshold = self.shown.as_ref().map_or(0.5, |s| s.result.threshold);
        if kind != before {
            p.threshold = match kind {
                0 => ThresholdMode::Otsu,
                1 => ThresholdMode::OtsuOffset(0.0),
                3 => ThresholdMode::Hysteresis(0.5),
                _ => ThresholdMode::Manual(shown_threshold),
            };
        }
        match &mut p.threshold {
            ThresholdMode::Otsu => {}
            ThresholdMode::OtsuOffset(o) => {
                let s = if let ThresholdMode::OtsuOffset(s) = saved.threshold { s } else { 0.0 };
                slider(ui, "offset", o, -0.5..=0.5, "", s, "Added to Otsu's level (map units); positive keeps less");
            }
            ThresholdMode::Manual(t) => {
                let s = if let ThresholdMode::Manual(s) = saved.threshold { s } else { shown_threshold };
                slider(ui, "level", t, 0.0..=1.0, "", s, "Fixed level in map units");
            }
            ThresholdMode::Hysteresis(r) => {
                let s = if let ThresholdMode::Hysteresis(s) = saved.threshold { s } else { 0.5 };
                slider(
                    ui,
                    "low / high",
                    r,
                    0.0..=1.0,
                    "",
                    s,
                    "Regions reaching Otsu's level grow down to this share of it",
                );
            }
        }
        self.histogram_ui(ui);

        let p = &mut self.preset;
        ui.separator();
        ui.heading("Blobs");
        slider(
            ui,
            "min area",
            &mut p.blobs.min_area_px,
            1..=5000,
            " px",
            saved.blobs.min_area_px,
            "Smaller blobs are dropped as noise",
        );
        let mut has_max = p.blobs.max_area_px.is_some();
        ui.horizontal(|ui| {
            if ui.checkbox(&mut has_max, "max area").changed() {
                p.blobs.max_area_px = has_max.then_some(200_000);
            }
            if let Some(m) = &mut p.blobs.max_area_px {
                ui.add(egui::DragValue::new(m).range(1..=u32::MAX).suffix(" px"));
            }
        });

        ui.separator();
        ui.heading("Instances");
        let s = &saved.instances;
        let ins = &mut p.instances;
        ui.checkbox(&mut ins.enabled, "One candidate per rock").on_hover_text(
            "Full-resolution contrast, touching rocks split, boxes and outlines from the rock itself, the learnt score",
        );
        if ins.enabled {
            use crate::segment::RegionSource;
            let region_names = [
                (
                    RegionSource::Contrast,
                    "contrast",
                    "Full-resolution contrast regions: boundaries from the rock itself",
                ),
                (RegionSource::Saliency, "saliency", "The saliency binary map's regions, split one per rock"),
                (
                    RegionSource::Both,
                    "both",
                    "Contrast regions, and the split salient regions they cover less than half of",
                ),
                (
                    RegionSource::SaliencyFirst,
                    "saliency first",
                    "Split salient regions (whole rocks), and the contrast regions they miss (small rocks)",
                ),
                (RegionSource::Height, "height", "Only what stands above the ground (needs the ground stage)"),
            ];
            let shown = region_names.iter().find(|r| r.0 == ins.regions).map_or("?", |r| r.1);
            egui::ComboBox::from_label("Regions").selected_text(shown).show_ui(ui, |ui| {
                for (v, name, tip) in region_names {
                    ui.selectable_value(&mut ins.regions, v, name).on_hover_text(tip);
                }
            });
            ui.horizontal(|ui| {
                ui.label("Search");
                ui.selectable_value(&mut ins.search, crate::segment::SearchRegion::Everywhere, "everywhere");
                ui.selectable_value(&mut ins.search, crate::segment::SearchRegion::Salient, "salient regions");
            });
            slider(
                ui,
                "background σ",
                &mut ins.background_sigma,
                0.005..=0.5,
                " × width",
                s.background_sigma,
                "Scale of the background a rock is compared with (recomputes the contrast)",
            );
            slider(ui, "seed z", &mut ins.seed_z, 0.0..=20.0, " σ", s.seed_z, "Contrast a region must reach somewhere");
            slider(
                ui,
                "grow z",
                &mut ins.grow_z,
                0.0..=20.0,
                " σ",
                s.grow_z,
                "Contrast a pixel needs to join a region",
            );
            slider(
                ui,
                "split depth",
                &mut ins.split_depth,
                0.0..=1.0,
                "",
                s.split_depth,
                "Saddle depth (share of the lower peak) that splits two touching rocks; 1 never splits",
            );
            slider(
                ui,
                "shade join",
                &mut ins.shade_join,
                0.0..=4.0,
                " × thickness",
                s.shade_join,
                "A lit region claims the shaded face beyond its terminator, up to this many times its own thickness (0: off)",
            );
            slider(
                ui,
                "shade band",
                &mut ins.shade_band,
                0.0..=4.0,
                " × thickness",
                s.shade_band,
                "A lit region crosses this many times its thickness of smooth terminator (its region's pixels the edge trim left out) to reach its shaded face (0: a gap of a few pixels only)",
            );
            slider(
                ui,
                "shadow cut",
                &mut ins.shadow_cut,
                0.0..=4.0,
                " × width",
                s.shadow_cut,
                "A dark region wide at one end and tapering away (a rock run into its cast shadow) keeps this many times its greatest width from the wide end (0: off)",
            );
            slider(
                ui,
                "sign split",
                &mut ins.sign_split,
                0.0..=0.5,
                " share",
                s.sign_split,
                "A region with at least this share of strongly lit and as much of strongly dark pixels is cut into its lit and dark parts before the shade join, which gives each dark part to the nearest lit face (0: off)",
            );
            slider(
                ui,
                "min area",
                &mut ins.min_area_px,
                1..=5000,
                " px",
                s.min_area_px,
                "Smaller candidates are dropped",
            );
            ui.checkbox(&mut ins.shade_side, "Shade on the far side only").on_hover_text(
                "A lit region claims only what lies on the side it darkens towards: its shaded face, not a neighbour's cast shadow on its sunlit side",
            );
            ui.checkbox(&mut ins.drop_top_band, "Drop the top band").on_hover_text(
                "Candidates reaching the frame's top, left and right edges (the sky, the horizon band) are not rocks",
            );
            if ins.score.is_some() {
                slider(
                    ui,
                    "score cut",
                    &mut ins.min_score,
                    0.0..=1.0,
                    "",
                    s.min_score,
                    "Candidates scoring less are not hazards",
                );
            } else {
                ui.label(
                    RichText::new("No score model: every candidate is kept (cairn tune --score learns one)").weak(),
                );
            }
        }

        ui.separator();
        ui.heading("Hazards");
        let s = &saved.hazard;
        let h = &mut p.hazard;
        slider(
            ui,
            "min diameter",
            &mut h.min_diameter_m,
            0.0..=1.0,
            " m",
            s.min_diameter_m,
            "Narrower rocks are filtered as too small",
        );
        slider(
            ui,
            "size margin",
            &mut h.size_margin_px,
            0.0..=5.0,
            " px",
            s.size_margin_px,
            "A rock is too small only if it would still be narrower than the min diameter with this many pixels more (the box's measurement error)",
        );
        slider(
            ui,
            "max diameter",
            &mut h.max_diameter_m,
            0.1..=10.0,
            " m",
            s.max_diameter_m,
            "Wider blobs are filtered as too large (not a rock)",
        );
        slider(
            ui,
            "max range",
            &mut h.max_range_m,
            0.5..=20.0,
            " m",
            s.max_range_m,
            "Farther rocks are filtered (Yeomans et al.: 4-5 m)",
        );
        slider(
            ui,
            "range margin",
            &mut h.range_margin_px,
            0.0..=2.0,
            " px",
            s.range_margin_px,
            "A stereo rock is too far only if it would still be beyond the max range with this much more disparity (the matching's error)",
        );
        slider(
            ui,
            "height ratio",
            &mut h.height_ratio,
            0.1..=1.0,
            "",
            s.height_ratio,
            "Height / diameter (Golombek & Rapp 1997: 0.5)",
        );
        slider(
            ui,
            "min height",
            &mut h.min_height_m,
            0.0..=1.0,
            " m",
            s.min_height_m,
            "Lower rocks are filtered as too low: the rover's clearance (0: off)",
        );

        if self.source.as_ref().is_some_and(|s| s.is_stereo()) {
            ui.separator();
            ui.heading("Ground");
            let s = &saved.ground;
            let g = &mut p.ground;
            ui.checkbox(&mut g.enabled, "Ground from stereo").on_hover_text(
                "Fit the ground to a half-resolution disparity: height above it, the horizon, measured rock heights",
            );
            if g.enabled {
                slider(
                    ui,
                    "height weight",
                    &mut g.height_weight,
                    0.0..=4.0,
                    "",
                    s.height_weight,
                    "Weight of \"stands up\" beside \"salient\" in the final map (w_G)",
                );
                slider(
                    ui,
                    "seed height",
                    &mut g.seed_height_m,
                    0.0..=1.0,
                    " m",
                    s.seed_height_m,
                    "Regions this high become candidates of their own (instance stage; 0: off)",
                );
                slider(
                    ui,
                    "exclude beyond",
                    &mut g.exclude_beyond_m,
                    0.0..=50.0,
                    " m",
                    s.exclude_beyond_m,
                    "Pixels above the horizon or whose ground lies farther are excluded (0: none)",
                );
            }
        }

        if self.source.as_ref().is_some_and(|s| s.is_stereo()) {
            ui.separator();
            ui.heading("Stereo");
            let s = &saved.stereo;
            let st = &mut p.stereo;
            ui.horizontal(|ui| {
                ui.label("Matching");
                ui.selectable_value(&mut st.mode, DisparityMode::Roi, "boxes only");
                ui.selectable_value(&mut st.mode, DisparityMode::Full, "full frame");
            });
            ui.horizontal(|ui| {
                ui.label("Paths");
                ui.selectable_value(&mut st.paths, Paths::Four, "4");
                ui.selectable_value(&mut st.paths, Paths::Eight, "8");
            });
            slider(
                ui,
                "disparities",
                &mut st.num_disparities,
                16..=256,
                " px",
                s.num_disparities,
                "Search range (multiple of 16)",
            );
            slider(ui, "P1", &mut st.p1, 0..=64, "", s.p1, "SGM penalty for a 1 px disparity step");
            slider(ui, "P2", &mut st.p2, 0..=255, "", s.p2, "SGM penalty for larger steps");
            slider(
                ui,
                "uniqueness",
                &mut st.uniqueness,
                0.0..=0.5,
                "",
                s.uniqueness,
                "Best cost must beat the second best by this fraction",
            );
            slider(
                ui,
                "left-right",
                &mut st.lr_max_diff_px,
                0..=8,
                " px",
                s.lr_max_diff_px,
                "Largest left-right disagreement kept",
            );
            slider(
                ui,
                "min texture",
                &mut st.min_texture,
                0.0..=20.0,
                "",
                s.min_texture,
                "Flatter windows are left invalid",
            );
            slider(
                ui,
                "box margin",
                &mut st.roi_margin_px,
                0..=64,
                " px",
                s.roi_margin_px,
                "Extra pixels matched around each box",
            );
            ui.checkbox(&mut st.subpixel, "sub-pixel (parabola)");
        }

        ui.separator();
        ui.heading("Tracking");
        let s = &saved.track;
        let t = &mut p.track;
        slider(
            ui,
            "confirm after",
            &mut t.confirm_hits,
            1..=10,
            " hits",
            s.confirm_hits,
            "A track gets an id after this many hits",
        );
        slider(
            ui,
            "drop after",
            &mut t.max_misses,
            0..=20,
            " misses",
            s.max_misses,
            "A track is dropped after this many missed frames",
        );
        slider(
            ui,
            "gate",
            &mut t.gate_m,
            0.05..=3.0,
            " m",
            s.gate_m,
            "Largest distance between a track and a detection",
        );

        ui.separator();
        self.masks_ui(ui);
    }

    fn histogram_ui(&self, ui: &mut egui::Ui) {
        const BINS: usize = super::worker::HISTOGRAM_BINS;
        let Some(s) = &self.shown else { return };
        let Some(histogram) = &s.histogram else { return };
        let bars: Vec<Bar> = histogram
            .iter()
            .enumerate()
            .map(|(i, &c)| Bar::new(i as f64 / (BINS - 1) as f64, (c as f64 + 1.0).log10()).width(1.0 / BINS as f64))
            .collect();
        ui.label(
            RichText::new(format!("Final map histogram (log count); threshold {:.3}", s.result.threshold)).small(),
        );
        Plot::new("histogram")
            .height(90.0)
            .show_axes([true, false])
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .show(ui, |plot| {
                plot.bar_chart(BarChart::new("count", bars).color(egui::Color32::from_rgb(120, 160, 210)));
                plot.vline(VLine::new("threshold", f64::from(s.result.threshold)).color(egui::Color32::RED).width(2.0));
            });
    }

    fn masks_ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Masks");
        ui.label(RichText::new("Fixed regions left out (rover body, sky): drawn on the Hazards view").small());
        ui.horizontal(|ui| {
            ui.selectable_value(&mut self.mask_tool, MaskTool::Off, "off");
            ui.selectable_value(&mut self.mask_tool, MaskTool::Rect, "rectangle")
                .on_hover_text("Drag on the image to add a rectangle");
            ui.selectable_value(&mut self.mask_tool, MaskTool::Polygon, "polygon")
                .on_hover_text("Click vertices; Enter or double-click closes it, Esc drops it");
            ui.selectable_value(&mut self.mask_tool, MaskTool::Move, "move")
                .on_hover_text("Click a mask to select it, drag to move it, Delete removes it");
        });
        let mut remove = None;
        for (i, m) in self.preset.masks.iter().enumerate() {
            ui.horizontal(|ui| {
                let text = match m {
                    crate::preprocess::Region::Rect { x0, y0, x1, y1 } => {
                        format!("rect {x0:.2},{y0:.2} – {x1:.2},{y1:.2}")
                    }
                    crate::preprocess::Region::Polygon(p) => format!("polygon, {} vertices", p.len()),
                };
                if ui.selectable_label(self.selected_mask == Some(i), text).clicked() {
                    self.selected_mask = Some(i);
                }
                if ui.small_button("delete").on_hover_text("Delete this mask").clicked() {
                    remove = Some(i);
                }
            });
        }
        if let Some(i) = remove {
            self.preset.masks.remove(i);
            self.selected_mask = None;
        }
    }
}

fn working_width_ui(ui: &mut egui::Ui, id: &str, w: &mut WorkingWidth, saved: WorkingWidth) {
    ui.horizontal(|ui| {
        let mut full = *w == WorkingWidth::Full;
        if ui.checkbox(&mut full, "full size").on_hover_text("Work at the input's own resolution").changed() {
            *w = if full { WorkingWidth::Full } else { WorkingWidth::Px(64) };
        }
        if let WorkingWidth::Px(px) = w {
            let s = if let WorkingWidth::Px(s) = saved { s } else { 64 };
            ui.push_id(id, |ui| {
                slider(ui, "working width", px, 16..=1024, " px", s, "The model works at this width (aspect kept)");
            });
        }
    });
}

fn model_name(m: ModelKind) -> &'static str {
    match m {
        ModelKind::Itti => "Itti-Koch-Niebur 1998",
        ModelKind::Rudinac => "Rudinac & Jonker 2010",
        ModelKind::SpectralResidual => "Hou & Zhang 2007 (spectral residual)",
    }
}
