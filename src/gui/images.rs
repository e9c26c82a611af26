//! Engine buffers as egui images, made on the worker so the UI thread only uploads them.

use eframe::egui::{Color32, ColorImage};

use crate::eval::truth::TruthMask;
use crate::image::{Plane, RgbSource, RowScratch};
use crate::segment::BinaryMap;
use crate::stereo::{DisparityMap, is_valid};

/// An RGB source as an opaque image.
pub fn rgb_image(src: &dyn RgbSource) -> ColorImage {
    let (w, h) = src.size();
    let mut scratch = RowScratch::default();
    let mut pixels = Vec::with_capacity(w * h);
    for y in 0..h {
        let [r, g, b] = src.rows(y, &mut scratch);
        pixels.extend(r.iter().zip(g).zip(b).map(|((&r, &g), &b)| Color32::from_rgb(to_u8(r), to_u8(g), to_u8(b))));
    }
    ColorImage::new([w, h], pixels)
}

/// The instance stage's contrast map: 0 to 8 local standard deviations in grey.
pub fn contrast_image(p: &Plane) -> ColorImage {
    let pixels = p.data().iter().map(|&v| Color32::from_gray(to_u8(v / 8.0))).collect();
    ColorImage::new([p.width(), p.height()], pixels)
}

/// Height above the ground: 0 m dark blue to `full_m` and above red, unknown black.
pub fn height_image(p: &Plane, full_m: f32) -> ColorImage {
    // The ramp in 256 steps, made once (a colour conversion per pixel costs more than the map).
    let ramp: Vec<Color32> = (0..256)
        .map(|i| {
            let t = i as f32 / 255.0;
            Color32::from(eframe::egui::ecolor::Hsva::new(0.66 * (1.0 - t), 0.85, 0.35 + 0.6 * t, 1.0))
        })
        .collect();
    let pixels = p
        .data()
        .iter()
        .map(|&v| if v.is_finite() { ramp[usize::from(to_u8(v / full_m))] } else { Color32::BLACK })
        .collect();
    ColorImage::new([p.width(), p.height()], pixels)
}

/// The instance-id map: each kept candidate in a colour of its own, filtered ones dark grey.
pub fn instances_image(ids: &[u32], w: usize, h: usize, kept: &[bool]) -> ColorImage {
    // One colour per id, made once: a colour conversion per pixel is most of the image's cost.
    let palette: Vec<Color32> = std::iter::once(Color32::BLACK)
        .chain(kept.iter().enumerate().map(|(i, &k)| if k { instance_colour(i as u32 + 1) } else { FILTERED }))
        .collect();
    let pixels = ids.iter().map(|&id| palette.get(id as usize).copied().unwrap_or(FILTERED)).collect();
    ColorImage::new([w, h], pixels)
}

/// A filtered candidate in the instance-id map.
const FILTERED: Color32 = Color32::from_gray(70);

/// Candidate `id`'s colour: golden-ratio hues, so neighbours get distinct colours.
fn instance_colour(id: u32) -> Color32 {
    let hue = (id as f32 * 0.618_034).fract();
    Color32::from(eframe::egui::ecolor::Hsva::new(hue, 0.75, 0.95, 1.0))
}

/// A map scaled from its own minimum to maximum, in grey.
pub fn plane_image(p: &Plane) -> ColorImage {
    let (lo, hi) = p.min_max();
    let scale = if hi > lo { 1.0 / (hi - lo) } else { 0.0 };
    let pixels = p
        .data()
        .iter()
        .map(|&v| {
            let g = to_u8((v - lo) * scale);
            Color32::from_gray(g)
        })
        .collect();
    ColorImage::new([p.width(), p.height()], pixels)
}

/// A binary map: salient pixels white.
pub fn binary_image(b: &BinaryMap) -> ColorImage {
    let pixels = b.data().iter().map(|&v| if v != 0 { Color32::WHITE } else { Color32::BLACK }).collect();
    ColorImage::new([b.width(), b.height()], pixels)
}

/// The truth's rock pixels in translucent blue, the rest transparent, to lay over the image.
pub fn truth_image(t: &TruthMask) -> ColorImage {
    let rock = Color32::from_rgba_unmultiplied(40, 140, 255, 60);
    let pixels = t.rock.iter().map(|&r| if r { rock } else { Color32::TRANSPARENT }).collect();
    ColorImage::new([t.width, t.height], pixels)
}

/// The pixels the ground stage excluded this frame (sky, far terrain), tinted like a mask.
pub fn excluded_image(excluded: &[bool], w: usize, h: usize) -> ColorImage {
    let tint = Color32::from_rgba_unmultiplied(140, 20, 20, 90);
    let pixels = excluded.iter().map(|&e| if e { tint } else { Color32::TRANSPARENT }).collect();
    ColorImage::new([w, h], pixels)
}

/// A disparity map in a perceptual ramp (near = warm), invalid pixels black.
pub fn disparity_image(d: &DisparityMap) -> ColorImage {
    let max = d.max().max(1.0);
    let pixels = d.data().iter().map(|&v| if is_valid(v) { ramp(v / max) } else { Color32::BLACK }).collect();
    ColorImage::new([d.width(), d.height()], pixels)
}

/// Blue -> green -> yellow -> red for t in [0, 1].
pub fn ramp(t: f32) -> Color32 {
    const STOPS: [[f32; 3]; 5] =
        [[0.05, 0.05, 0.45], [0.0, 0.55, 0.85], [0.2, 0.8, 0.3], [0.98, 0.85, 0.1], [0.85, 0.1, 0.05]];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - i as f32;
    let c = |k: usize| to_u8(STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f);
    Color32::from_rgb(c(0), c(1), c(2))
}

fn to_u8(v: f32) -> u8 {
    crate::image::unit_to_u8(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_is_stretched_to_black_and_white_and_keeps_its_orientation() {
        let p = Plane::from_fn(3, 2, |x, y| (x + 3 * y) as f32);
        let img = plane_image(&p);
        assert_eq!(img.size, [3, 2]);
        assert_eq!(img.pixels[0], Color32::from_gray(0));
        assert_eq!(img.pixels[5], Color32::from_gray(255));
        assert_eq!(img.pixels[1], Color32::from_gray(51));
    }

    #[test]
    fn invalid_disparity_is_black_and_the_ramp_runs_cold_to_warm() {
        let Some(d) = DisparityMap::from_vec(2, 1, vec![0.0, 8.0]) else { panic!("2x1") };
        let img = disparity_image(&d);
        assert_eq!(img.pixels[0], Color32::BLACK);
        let (cold, warm) = (ramp(0.0), ramp(1.0));
        assert!(cold.b() > cold.r() && warm.r() > warm.b());
    }
}
