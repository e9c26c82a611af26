//! Maps as PNG files, written atomically.

use std::io::Cursor;
use std::path::Path;

use ::image::{GrayImage, ImageFormat};

use crate::error::{Error, Result};
use crate::image::Plane;
use crate::preset::{Overwrite, write_atomic};
use crate::segment::BinaryMap;

fn save_grey(path: &Path, img: &GrayImage) -> Result<()> {
    let mut bytes = Cursor::new(Vec::new());
    img.write_to(&mut bytes, ImageFormat::Png).map_err(|e| Error::bad_input(path, e.to_string()))?;
    write_atomic(path, bytes.get_ref(), Overwrite::Yes)
}

/// Writes a [0, 1] map as 8-bit grey (0..255).
pub fn save_map_png(path: &Path, map: &Plane) -> Result<()> {
    let px: Vec<u8> = map.data().iter().map(|&v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8).collect();
    let img = GrayImage::from_raw(map.width() as u32, map.height() as u32, px)
        .ok_or_else(|| Error::bad_input(path, "map size does not match its data"))?;
    save_grey(path, &img)
}

/// Writes a binary map as 0 / 255.
pub fn save_binary_png(path: &Path, map: &BinaryMap) -> Result<()> {
    let px: Vec<u8> = map.data().iter().map(|&v| if v != 0 { 255 } else { 0 }).collect();
    let img = GrayImage::from_raw(map.width() as u32, map.height() as u32, px)
        .ok_or_else(|| Error::bad_input(path, "map size does not match its data"))?;
    save_grey(path, &img)
}
