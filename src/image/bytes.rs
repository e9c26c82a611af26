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
pub trait RgbSource {
    /// Width and height in pixels.
    fn size(&self) -> (usize, usize);

    /// Row `y` of R, G and B. Planar `f32` images lend their own rows; others convert into
    /// `scratch`.
    fn rows<'a>(&'a self, y: usize, scratch: &'a mut RowScratch) -> [&'a [f32]; 3];

    /// The 8-bit planes, when the image is stored that way (stages may then work on integers).
    fn as_bytes(&self) -> Option<&RgbBytes> {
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

impl RgbSource for RgbPlanes {
    fn size(&self) -> (usize, usize) {
        (self.width(), self.height())
    }

    fn rows<'a>(&'a self, y: usize, _scratch: &'a mut RowScratch) -> [&'a [f32]; 3] {
        [self.r.row(y), self.g.row(y), self.b.row(y)]
    }
}

impl RgbSource for RgbBytes {
    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn rows<'a>(&'a self, y: usize, scratch: &'a mut RowScratch) -> [&'a [f32]; 3] {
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
