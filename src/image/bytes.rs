//! An 8-bit planar RGB image, and the row interface through which the saliency models read
//! either kind of image.
//!
//! Histogram equalisation maps every pixel to one of 256 levels, so its output is exactly an
//! 8-bit image: storing it as bytes loses nothing and moves a quarter of the memory.

use super::RgbPlanes;

/// Three 8-bit planes (R, G, B) of equal size; level k stands for k / 255.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RgbBytes {
    width: usize,
    height: usize,
    /// The R, G and B planes, row-major.
    pub planes: [Vec<u8>; 3],
}

impl RgbBytes {
    /// Wraps three planes of `width * height` bytes; `None` when a length does not match.
    #[must_use]
    pub fn from_planes(width: usize, height: usize, planes: [Vec<u8>; 3]) -> Option<Self> {
        planes.iter().all(|p| p.len() == width * height).then_some(Self { width, height, planes })
    }

    /// Makes the image `width` x `height`, reusing its allocations; contents are unspecified.
    pub fn reshape(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        for p in &mut self.planes {
            p.resize(width * height, 0);
        }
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

    /// True when the image holds no pixel.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.width * self.height == 0
    }

    /// Row `y` of R, G and B converted to `f32` in [0, 1] in `scratch`.
    pub fn rows_f32<'a>(&'a self, y: usize, scratch: &'a mut RowScratch) -> [&'a [f32]; 3] {
        let w = self.width;
        for (plane, row) in self.planes.iter().zip(scratch.rows.iter_mut()) {
            row.resize(w, 0.0);
            for (d, &s) in row.iter_mut().zip(&plane[y * w..(y + 1) * w]) {
                *d = f32::from(s) * (1.0 / 255.0);
            }
        }
        let [r, g, b] = &scratch.rows;
        [r, g, b]
    }

    /// Row `y` of each plane.
    #[must_use]
    pub fn rows(&self, y: usize) -> [&[u8]; 3] {
        let span = y * self.width..(y + 1) * self.width;
        [&self.planes[0][span.clone()], &self.planes[1][span.clone()], &self.planes[2][span]]
    }

    /// The image as `f32` planes in [0, 1].
    #[must_use]
    pub fn to_planes(&self) -> RgbPlanes {
        let mut out = RgbPlanes::new(self.width, self.height);
        for (src, dst) in self.planes.iter().zip(out.planes_mut()) {
            for (d, &s) in dst.data_mut().iter_mut().zip(src) {
                *d = f32::from(s) * (1.0 / 255.0);
            }
        }
        out
    }
}

/// Scratch rows for sources that must convert before they can hand out `f32` rows.
#[derive(Clone, Debug, Default)]
pub struct RowScratch {
    rows: [Vec<f32>; 3],
}

/// An RGB image that can be read row by row as `f32` in [0, 1].
pub trait RgbSource: Sync {
    /// Width and height in pixels.
    fn size(&self) -> (usize, usize);

    /// Row `y` of R, G and B. Planar `f32` images lend their own rows; others convert into
    /// `scratch`.
    fn rows<'a>(&'a self, y: usize, scratch: &'a mut RowScratch) -> [&'a [f32]; 3];

    /// The 8-bit planes, when the image is stored that way (stages may then work on integers).
    fn as_bytes(&self) -> Option<&RgbBytes> {
        None
    }

    /// The `f32` planes, when the image is stored that way.
    fn as_planes(&self) -> Option<&RgbPlanes> {
        None
    }

    /// Row `y` of the intensity (r + g + b) / 3, written into `out` (`width` long).
    fn grey_row(&self, y: usize, scratch: &mut RowScratch, out: &mut [f32]) {
        let [r, g, b] = self.rows(y, scratch);
        for (((d, &r), &g), &b) in out.iter_mut().zip(r).zip(g).zip(b) {
            *d = (r + g + b) * (1.0 / 3.0);
        }
    }
}

impl RgbPlanes {
    /// Copies `src` into these planes, reshaped to its size (no allocation when the size holds).
    pub fn copy_from(&mut self, src: &dyn RgbSource) {
        let (w, h) = src.size();
        self.reshape(w, h);
        let mut scratch = RowScratch::default();
        for y in 0..h {
            let rows = src.rows(y, &mut scratch);
            for (plane, row) in self.planes_mut().into_iter().zip(rows) {
                plane.row_mut(y).copy_from_slice(row);
            }
        }
    }
}

impl RgbSource for RgbPlanes {
    fn size(&self) -> (usize, usize) {
        (self.width(), self.height())
    }

    fn rows<'a>(&'a self, y: usize, _scratch: &'a mut RowScratch) -> [&'a [f32]; 3] {
        [self.r.row(y), self.g.row(y), self.b.row(y)]
    }

    fn as_planes(&self) -> Option<&RgbPlanes> {
        Some(self)
    }
}

/// A decoded frame: 8-bit sources stay 8-bit (a quarter of the memory traffic of `f32`, and
/// exact), deeper ones become `f32` planes in [0, 1].
#[derive(Clone, Debug, PartialEq)]
pub enum Pixels {
    /// 8 bits per channel.
    Bytes(RgbBytes),
    /// 16-bit or float sources.
    Float(RgbPlanes),
}

impl Pixels {
    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> usize {
        self.size().0
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> usize {
        self.size().1
    }

    /// The frame as `f32` planes (a copy for 8-bit frames).
    #[must_use]
    pub fn to_planes(&self) -> RgbPlanes {
        match self {
            Pixels::Bytes(b) => b.to_planes(),
            Pixels::Float(p) => p.clone(),
        }
    }
}

impl RgbSource for Pixels {
    fn size(&self) -> (usize, usize) {
        match self {
            Pixels::Bytes(b) => b.size(),
            Pixels::Float(p) => p.size(),
        }
    }

    fn rows<'a>(&'a self, y: usize, scratch: &'a mut RowScratch) -> [&'a [f32]; 3] {
        match self {
            Pixels::Bytes(b) => b.rows_f32(y, scratch),
            Pixels::Float(p) => p.rows(y, scratch),
        }
    }

    fn as_bytes(&self) -> Option<&RgbBytes> {
        match self {
            Pixels::Bytes(b) => Some(b),
            Pixels::Float(_) => None,
        }
    }

    fn as_planes(&self) -> Option<&RgbPlanes> {
        match self {
            Pixels::Bytes(_) => None,
            Pixels::Float(p) => Some(p),
        }
    }

    fn grey_row(&self, y: usize, scratch: &mut RowScratch, out: &mut [f32]) {
        match self {
            Pixels::Bytes(b) => b.grey_row(y, scratch, out),
            Pixels::Float(p) => p.grey_row(y, scratch, out),
        }
    }
}

impl RgbSource for RgbBytes {
    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn rows<'a>(&'a self, y: usize, scratch: &'a mut RowScratch) -> [&'a [f32]; 3] {
        self.rows_f32(y, scratch)
    }

    fn as_bytes(&self) -> Option<&RgbBytes> {
        Some(self)
    }

    fn grey_row(&self, y: usize, _scratch: &mut RowScratch, out: &mut [f32]) {
        // Sum the bytes as integers: one conversion per pixel instead of three.
        let w = self.width;
        let span = y * w..(y + 1) * w;
        let (r, g, b) = (&self.planes[0][span.clone()], &self.planes[1][span.clone()], &self.planes[2][span]);
        for (((d, &r), &g), &b) in out.iter_mut().zip(r).zip(g).zip(b) {
            *d = f32::from(u16::from(r) + u16::from(g) + u16::from(b)) * (1.0 / 765.0);
        }
    }
}
