//! Left-image disparity maps and their files.
//!
//! Convention: d = u_left − u_right in pixels; a pixel with no trustworthy match holds 0 (never a
//! made-up value). Reading accepts 0 or any non-finite value as invalid. Files:
//! - PFM (`Pf`, one float32 channel, rows bottom to top, the scale's sign giving the byte order);
//!   cairn writes little-endian, invalid = 0;
//! - 16-bit PNG in 1/256 px (KITTI's convention), 0 = invalid;
//! - 32-bit float TIFF (Middlebury's ground truth), read only.

use std::path::Path;

use crate::error::{Error, Result};
use crate::image::LoadLimits;

/// A disparity map the size of the left image; 0 = invalid.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DisparityMap {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

/// Whether a stored disparity is a match.
#[inline]
#[must_use]
pub fn is_valid(d: f32) -> bool {
    d.is_finite() && d > 0.0
}

impl DisparityMap {
    /// An all-invalid map.
    #[must_use]
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![0.0; width * height] }
    }

    /// A map from row-major values; non-finite and negative values become invalid (0).
    #[must_use]
    pub fn from_vec(width: usize, height: usize, mut data: Vec<f32>) -> Option<Self> {
        if data.len() != width * height {
            return None;
        }
        for v in &mut data {
            if !is_valid(*v) {
                *v = 0.0;
            }
        }
        Some(Self { width, height, data })
    }

    /// Resizes to `width` × `height` and marks every pixel invalid, keeping the allocation.
    pub fn reset(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.clear();
        self.data.resize(width * height, 0.0);
    }

    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }

    /// True for a map with no pixels.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Row-major values, 0 = invalid.
    #[must_use]
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The disparities in pixels, 0 where there is no match, row-major (the map given up, no copy).
    #[must_use]
    pub fn into_vec(self) -> Vec<f32> {
        self.data
    }

    /// Row-major values, mutable.
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// Row `y`.
    #[must_use]
    pub fn row(&self, y: usize) -> &[f32] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Row `y`, mutable.
    pub fn row_mut(&mut self, y: usize) -> &mut [f32] {
        &mut self.data[y * self.width..(y + 1) * self.width]
    }

    /// The disparity at (x, y) when it is valid.
    #[must_use]
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        (x < self.width && y < self.height).then(|| self.data[y * self.width + x]).filter(|&d| is_valid(d))
    }

    /// Share of valid pixels.
    #[must_use]
    pub fn density(&self) -> f64 {
        if self.data.is_empty() {
            return 0.0;
        }
        self.data.iter().filter(|&&d| is_valid(d)).count() as f64 / self.data.len() as f64
    }

    /// Largest valid disparity (0 when none).
    #[must_use]
    pub fn max(&self) -> f32 {
        self.data.iter().copied().filter(|&d| is_valid(d)).fold(0.0, f32::max)
    }

    /// Reads a PFM, a 16-bit PNG (1/256 px) or a float TIFF, by extension.
    pub fn load(path: &Path, limits: LoadLimits) -> Result<Self> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
        match ext.as_str() {
            "pfm" => {
                let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read disparity", e))?;
                read_pfm(&bytes, limits).map_err(|m| Error::bad_input(path, m))
            }
            "png" => read_png16(path, limits),
            "tif" | "tiff" => read_tiff_f32(path, limits),
            _ => Err(Error::bad_input(path, "a disparity file must be .pfm, a 16-bit .png or a float .tif")),
        }
    }

    /// Writes a little-endian grey PFM, atomically; invalid pixels are 0.
    pub fn save_pfm(&self, path: &Path) -> Result<()> {
        let mut bytes = format!("Pf\n{} {}\n-1.0\n", self.width, self.height).into_bytes();
        bytes.reserve(self.data.len() * 4);
        for y in (0..self.height).rev() {
            for &d in self.row(y) {
                bytes.extend_from_slice(&(if is_valid(d) { d } else { 0.0 }).to_le_bytes());
            }
        }
        crate::preset::write_atomic(path, &bytes, crate::Overwrite::Yes)
    }

    /// Writes a 16-bit grey PNG in 1/256 px (0 = invalid; disparities over 255.99 px clip).
    pub fn save_png16(&self, path: &Path) -> Result<()> {
        let mut bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut bytes, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Sixteen);
            let mut w = enc.write_header().map_err(|e| Error::bad_input(path, e.to_string()))?;
            let mut raw = Vec::with_capacity(self.data.len() * 2);
            for &d in &self.data {
                let v = if is_valid(d) { (d * 256.0).round().clamp(1.0, 65535.0) as u16 } else { 0 };
                raw.extend_from_slice(&v.to_be_bytes());
            }
            w.write_image_data(&raw).map_err(|e| Error::bad_input(path, e.to_string()))?;
        }
        crate::preset::write_atomic(path, &bytes, crate::Overwrite::Yes)
    }
}

/// Parses PFM bytes (one channel; a three-channel `PF` is refused since disparity has one).
pub fn read_pfm(bytes: &[u8], limits: LoadLimits) -> std::result::Result<DisparityMap, String> {
    // Header: three whitespace-separated tokens after the magic, then one whitespace byte.
    let mut pos = 0;
    let mut token = || -> std::result::Result<&str, String> {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() && pos - start < 32 {
            pos += 1;
        }
        std::str::from_utf8(&bytes[start..pos]).map_err(|_| "not a PFM file: the header is not text".to_string())
    };
    let magic = token()?;
    match magic {
        "Pf" => {}
        "PF" => return Err("a colour PFM (PF) is not a disparity map; write one channel (Pf)".into()),
        _ => return Err("not a PFM file: it does not start with Pf".into()),
    }
    let bad_header = || "not a PFM file: the header needs width, height and scale".to_string();
    let w: usize = token()?.parse().map_err(|_| bad_header())?;
    let h: usize = token()?.parse().map_err(|_| bad_header())?;
    let scale: f32 = token()?.parse().map_err(|_| bad_header())?;
    if !scale.is_finite() || scale == 0.0 {
        return Err(format!("PFM scale must be a non-zero number, got {scale}"));
    }
    check_size(w, h, limits)?;
    pos += 1; // the single whitespace byte before the data
    let need = w * h * 4;
    let data = bytes.get(pos..).unwrap_or_default();
    if data.len() < need {
        return Err(format!("PFM data is truncated: {w}x{h} needs {need} bytes, the file has {}", data.len()));
    }
    let little = scale < 0.0;
    let mut out = vec![0.0f32; w * h];
    for (i, chunk) in data[..need].chunks_exact(4).enumerate() {
        let b = [chunk[0], chunk[1], chunk[2], chunk[3]];
        let v = if little { f32::from_le_bytes(b) } else { f32::from_be_bytes(b) };
        // Rows are stored bottom to top.
        let (y, x) = (h - 1 - i / w, i % w);
        out[y * w + x] = v;
    }
    DisparityMap::from_vec(w, h, out).ok_or_else(|| "PFM size mismatch".to_string())
}

fn check_size(w: usize, h: usize, limits: LoadLimits) -> std::result::Result<(), String> {
    if w == 0 || h == 0 {
        return Err(format!("disparity map of {w}x{h} has no pixels"));
    }
    if w > limits.max_side_px as usize || h > limits.max_side_px as usize || (w * h) as u64 > limits.max_pixels {
        return Err(format!(
            "disparity header claims {w}x{h} pixels, over the limit of {} px a side / {} megapixels",
            limits.max_side_px,
            limits.max_pixels / 1_000_000
        ));
    }
    Ok(())
}

fn read_png16(path: &Path, limits: LoadLimits) -> Result<DisparityMap> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, "cannot read disparity", e))?;
    let bad = |m: String| Error::bad_input(path, m);
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    dec.set_transformations(png::Transformations::IDENTITY);
    let mut reader = dec.read_info().map_err(|e| bad(format!("not a readable PNG: {e}")))?;
    let info = reader.info();
    let (w, h) = (info.width as usize, info.height as usize);
    check_size(w, h, limits).map_err(bad)?;
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
        return Err(bad(format!(
            "a disparity PNG must be 16-bit grey in 1/256 px, this one is {:?} {:?}",
            info.color_type, info.bit_depth
        )));
    }
    let mut buf = vec![0u8; reader.output_buffer_size().ok_or_else(|| bad("PNG too large".into()))?];
    let frame = reader.next_frame(&mut buf).map_err(|e| bad(format!("not a readable PNG: {e}")))?;
    let raw = &buf[..frame.buffer_size()];
    let data = raw.chunks_exact(2).map(|c| f32::from(u16::from_be_bytes([c[0], c[1]])) / 256.0).collect();
    DisparityMap::from_vec(w, h, data).ok_or_else(|| bad("PNG size mismatch".into()))
}

fn read_tiff_f32(path: &Path, limits: LoadLimits) -> Result<DisparityMap> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, "cannot read disparity", e))?;
    let bad = |m: String| Error::bad_input(path, m);
    let mut dec = tiff::decoder::Decoder::new(std::io::BufReader::new(file))
        .map_err(|e| bad(format!("not a readable TIFF: {e}")))?;
    let (w, h) = dec.dimensions().map_err(|e| bad(format!("not a readable TIFF: {e}")))?;
    check_size(w as usize, h as usize, limits).map_err(bad)?;
    let data = match dec.read_image().map_err(|e| bad(format!("not a readable TIFF: {e}")))? {
        tiff::decoder::DecodingResult::F32(v) => v,
        tiff::decoder::DecodingResult::F64(v) => v.into_iter().map(|x| x as f32).collect(),
        _ => return Err(bad("a disparity TIFF must hold one float channel".into())),
    };
    DisparityMap::from_vec(w as usize, h as usize, data)
        .ok_or_else(|| bad("a disparity TIFF must hold one float channel".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> DisparityMap {
        DisparityMap::from_vec(3, 2, vec![1.5, 0.0, 63.25, f32::NAN, 10.0, f32::INFINITY]).unwrap()
    }

    #[test]
    fn non_finite_and_zero_values_are_invalid() {
        let m = sample();
        assert_eq!(m.get(0, 0), Some(1.5));
        assert_eq!(m.get(1, 0), None);
        assert_eq!(m.get(0, 1), None);
        assert_eq!(m.get(2, 1), None);
        assert_eq!(m.get(5, 5), None);
        assert!((m.density() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn pfm_and_png16_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let m = sample();
        let pfm = dir.path().join("d.pfm");
        m.save_pfm(&pfm).unwrap();
        assert_eq!(DisparityMap::load(&pfm, LoadLimits::default()).unwrap(), m);
        let png = dir.path().join("d.png");
        m.save_png16(&png).unwrap();
        assert_eq!(DisparityMap::load(&png, LoadLimits::default()).unwrap(), m);
    }

    #[test]
    fn big_endian_pfm_rows_are_read_bottom_to_top() {
        let mut bytes = b"Pf\n2 2\n1.0\n".to_vec();
        for v in [3.0f32, 4.0, 1.0, 2.0] {
            bytes.extend_from_slice(&v.to_be_bytes());
        }
        let m = read_pfm(&bytes, LoadLimits::default()).unwrap();
        assert_eq!(m.data(), &[1.0, 2.0, 3.0, 4.0]);
    }

    #[test]
    fn malformed_pfms_are_described() {
        let lim = LoadLimits::default();
        assert_eq!(read_pfm(b"", lim).unwrap_err(), "not a PFM file: it does not start with Pf");
        assert_eq!(read_pfm(b"P6\n1 1\n255\n", lim).unwrap_err(), "not a PFM file: it does not start with Pf");
        assert!(read_pfm(b"PF\n1 1\n-1\n", lim).unwrap_err().contains("colour PFM"));
        assert!(read_pfm(b"Pf\n2 x\n-1\n", lim).unwrap_err().contains("needs width, height and scale"));
        assert!(read_pfm(b"Pf\n2 2\n0\n", lim).unwrap_err().contains("scale must be a non-zero"));
        assert!(read_pfm(b"Pf\n2 2\n-1\n\0\0\0\0", lim).unwrap_err().contains("truncated: 2x2 needs 16 bytes"));
        assert!(read_pfm(b"Pf\n100000 100000\n-1\n", lim).unwrap_err().contains("over the limit"));
        assert!(read_pfm(b"Pf\n0 5\n-1\n", lim).unwrap_err().contains("no pixels"));
    }

    #[test]
    fn an_8_bit_png_is_not_taken_for_a_disparity_map() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("grey8.png");
        image::GrayImage::new(4, 4).save(&p).unwrap();
        let e = DisparityMap::load(&p, LoadLimits::default()).unwrap_err().to_string();
        assert!(e.contains("grey8.png") && e.contains("must be 16-bit grey"), "{e}");
    }
}
