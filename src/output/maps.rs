//! Maps as PNG files, written atomically.

use std::io::Cursor;
use std::path::Path;

use ::image::{EncodableLayout, ImageBuffer, ImageFormat, Luma, PixelWithColorType, RgbImage};

use crate::error::{Error, Result};
use crate::hazard::HazardStatus;
use crate::image::{Plane, RgbSource};
use crate::pipeline::FrameResult;
use crate::preset::{Overwrite, write_atomic};
use crate::segment::BinaryMap;

/// Encodes `img` as PNG and writes it atomically.
fn save_png<P>(path: &Path, img: &ImageBuffer<P, Vec<P::Subpixel>>) -> Result<()>
where
    P: PixelWithColorType,
    [P::Subpixel]: EncodableLayout,
{
    let mut bytes = Cursor::new(Vec::new());
    img.write_to(&mut bytes, ImageFormat::Png).map_err(|e| Error::bad_input(path, e.to_string()))?;
    write_atomic(path, bytes.get_ref(), Overwrite::Yes)
}

/// Writes `px` (row-major, `w`×`h`) as an 8- or 16-bit grey PNG.
fn save_grey<T>(path: &Path, w: usize, h: usize, px: Vec<T>) -> Result<()>
where
    T: ::image::Primitive,
    Luma<T>: PixelWithColorType<Subpixel = T>,
    [T]: EncodableLayout,
{
    let img = ImageBuffer::<Luma<T>, Vec<T>>::from_raw(w as u32, h as u32, px)
        .ok_or_else(|| Error::bad_input(path, "map size does not match its data"))?;
    save_png(path, &img)
}

/// Writes a [0, 1] map as 8-bit grey (0..255).
pub fn save_map_png(path: &Path, map: &Plane) -> Result<()> {
    let px: Vec<u8> = map.data().iter().map(|&v| crate::image::unit_to_u8(v)).collect();
    save_grey(path, map.width(), map.height(), px)
}

/// Writes a binary map as 0 / 255.
pub fn save_binary_png(path: &Path, map: &BinaryMap) -> Result<()> {
    let px: Vec<u8> = map.data().iter().map(|&v| if v != 0 { 255 } else { 0 }).collect();
    save_grey(path, map.width(), map.height(), px)
}

/// Writes the instance-id map of a frame whose instance stage ran: 16-bit grey, each pixel the
/// index + 1 of the hazard (in JSONL order) whose rock covers it, 0 elsewhere. `false`: the
/// stage did not run, nothing is written.
pub fn save_instances_png(path: &Path, result: &FrameResult) -> Result<bool> {
    if result.instance_ids.len() != result.width * result.height || result.instance_ids.is_empty() {
        return Ok(false);
    }
    // Candidate (blob) index -> hazard number + 1.
    let mut number = vec![0u16; result.blobs.len() + 1];
    for (n, hz) in result.hazards.iter().enumerate() {
        if let Some(slot) = number.get_mut(hz.blob + 1) {
            *slot = u16::try_from(n + 1).unwrap_or(u16::MAX);
        }
    }
    let px: Vec<u16> = result.instance_ids.iter().map(|&id| number.get(id as usize).copied().unwrap_or(0)).collect();
    save_grey(path, result.width, result.height, px)?;
    Ok(true)
}

/// Writes the ground stage's height map: 16-bit grey, millimetres above the ground plus 32768
/// (so 32768 is on the ground, 32868 10 cm above it), 0 where unknown or excluded. `false`: the
/// frame has no height map, nothing is written.
pub fn save_height_png(path: &Path, result: &FrameResult) -> Result<bool> {
    let map = &result.height_above_ground;
    if map.is_empty() {
        return Ok(false);
    }
    let px: Vec<u16> = map
        .data()
        .iter()
        .map(|&v| if v.is_finite() { (v * 1000.0 + 32768.0).round().clamp(1.0, 65535.0) as u16 } else { 0 })
        .collect();
    save_grey(path, map.width(), map.height(), px)?;
    Ok(true)
}

/// 3x5 bitmaps of the digits 0-9, rows top to bottom, 3 bits each (MSB left).
const DIGITS: [[u8; 5]; 10] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 2, 2, 2],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
];

/// The frame with each hazard's box drawn over it and numbered in JSONL order: green for
/// hazards, orange for rocks filtered by size or range, yellow for boxes with no valid depth.
pub fn save_overlay_png(path: &Path, img: &dyn RgbSource, result: &FrameResult) -> Result<()> {
    let (w, h) = img.size();
    let Some(mut out) = RgbImage::from_raw(w as u32, h as u32, crate::image::rgb24(img)) else {
        return Err(Error::Frame { path: path.to_path_buf(), message: format!("cannot make a {w}x{h} picture") });
    };
    let scale = (w.max(h) / 400).max(1) as u32;
    // Rocks too small to matter are left off the picture: with the instance stage there are
    // hundreds, and they hide the rest.
    for (n, hz) in result.hazards.iter().enumerate().filter(|(_, hz)| hz.status != HazardStatus::TooSmall) {
        let colour = match (hz.status, hz.position_cam_m.is_some()) {
            (HazardStatus::Kept, true) => [40, 230, 60],
            (HazardStatus::Kept, false) => [250, 230, 40],
            (HazardStatus::TooLow, _) => [230, 70, 230],
            _ => [255, 140, 0],
        };
        let [bx, by, bw, bh] = hz.bbox;
        for t in 0..scale.max(2) {
            draw_rect(&mut out, bx + t, by + t, bw.saturating_sub(2 * t), bh.saturating_sub(2 * t), colour);
        }
        draw_number(&mut out, n, bx + 3 * scale, by + 3 * scale, scale + 1, colour);
        if let Some(b) = result.blobs.get(hz.blob) {
            draw_outline(&mut out, &b.outline, [80, 200, 255]);
        }
    }
    save_png(path, &out)
}

/// A closed polygon, one pixel wide.
fn draw_outline(img: &mut RgbImage, pts: &[[u32; 2]], c: [u8; 3]) {
    for (i, &a) in pts.iter().enumerate() {
        let b = pts[(i + 1) % pts.len()];
        let steps = a[0].abs_diff(b[0]).max(a[1].abs_diff(b[1])).max(1);
        for k in 0..=steps {
            let t = k as f32 / steps as f32;
            let x = (a[0] as f32 + (b[0] as f32 - a[0] as f32) * t).round() as u32;
            let y = (a[1] as f32 + (b[1] as f32 - a[1] as f32) * t).round() as u32;
            put(img, x, y, c);
        }
    }
}

fn put(img: &mut RgbImage, x: u32, y: u32, c: [u8; 3]) {
    if x < img.width() && y < img.height() {
        img.put_pixel(x, y, ::image::Rgb(c));
    }
}

fn draw_rect(img: &mut RgbImage, x: u32, y: u32, w: u32, h: u32, c: [u8; 3]) {
    if w == 0 || h == 0 {
        return;
    }
    for i in 0..w {
        put(img, x + i, y, c);
        put(img, x + i, y + h - 1, c);
    }
    for j in 0..h {
        put(img, x, y + j, c);
        put(img, x + w - 1, y + j, c);
    }
}

fn draw_number(img: &mut RgbImage, n: usize, x: u32, y: u32, s: u32, c: [u8; 3]) {
    let text = n.to_string();
    for (k, ch) in text.bytes().enumerate() {
        let glyph = DIGITS[usize::from(ch - b'0')];
        let gx = x + k as u32 * 4 * s;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..3u32 {
                if bits >> (2 - col) & 1 == 1 {
                    for dy in 0..s {
                        for dx in 0..s {
                            put(img, gx + col * s + dx, y + row as u32 * s + dy, c);
                        }
                    }
                }
            }
        }
    }
}
