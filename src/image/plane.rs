//! The buffers every stage reads and writes: one `f32` plane, or three planes for R, G, B.

/// A single-channel `f32` image stored row-major, `width * height` values.
///
/// Values are nominally in [0, 1]; stages document where they leave that range.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Plane {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl Plane {
    /// A plane of the given size filled with `value`.
    #[must_use]
    pub fn filled(width: usize, height: usize, value: f32) -> Self {
        Self { width, height, data: vec![value; width * height] }
    }

    /// A plane of zeros.
    #[must_use]
    pub fn new(width: usize, height: usize) -> Self {
        Self::filled(width, height, 0.0)
    }

    /// Wraps `data`; `None` when its length is not `width * height`.
    #[must_use]
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Option<Self> {
        (data.len() == width * height).then_some(Self { width, height, data })
    }

    /// Builds a plane from a function of the pixel coordinates.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> f32) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Self { width, height, data }
    }

    /// Makes this plane `width` x `height`, reusing its allocation; contents are unspecified
    /// (callers overwrite every value).
    pub fn reshape(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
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

    /// True when the plane holds no pixel.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// All values, row-major.
    #[must_use]
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The values, row-major (the map given up, no copy).
    #[must_use]
    pub fn into_vec(self) -> Vec<f32> {
        self.data
    }

    /// All values, row-major, mutable.
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// The value at (x, y), or `None` outside the plane.
    #[must_use]
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        (x < self.width && y < self.height).then(|| self.data[y * self.width + x])
    }

    /// Row `y` as a slice. Panics when `y` is out of range, like slice indexing.
    #[must_use]
    pub fn row(&self, y: usize) -> &[f32] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Row `y` as a mutable slice.
    pub fn row_mut(&mut self, y: usize) -> &mut [f32] {
        let w = self.width;
        &mut self.data[y * w..(y + 1) * w]
    }

    /// Smallest and largest value; (0, 0) for an empty plane.
    #[must_use]
    pub fn min_max(&self) -> (f32, f32) {
        min_max(&self.data)
    }

    /// Rescales to [0, 1] in place (MATLAB `mat2gray`); a flat plane becomes all zeros.
    pub fn normalise(&mut self) {
        let (lo, hi) = self.min_max();
        normalise_with(&mut self.data, lo, hi);
    }
}

/// Smallest and largest of `values`; (0, 0) when empty. NaN values are ignored.
#[must_use]
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub fn min_max(values: &[f32]) -> (f32, f32) {
    // Sixteen independent lanes, so the reduction vectorises (a branchy select would
    // mispredict on noisy maps; measured 3x slower). Each lane keeps `v` where `v < lo` (the
    // packed minimum's own rule, so it vectorises; `f32::min`'s did not): a NaN compares false
    // and is ignored, as `f32::min` ignores it.
    const LANES: usize = 16;
    let mut lo = [f32::INFINITY; LANES];
    let mut hi = [f32::NEG_INFINITY; LANES];
    let (chunks, rest) = values.as_chunks::<LANES>();
    // The two reductions in two loops: as one, the vectoriser interleaved and reversed them.
    for c in chunks {
        for (l, &v) in lo.iter_mut().zip(c) {
            *l = if v < *l { v } else { *l };
        }
    }
    for c in chunks {
        for (h, &v) in hi.iter_mut().zip(c) {
            *h = if v > *h { v } else { *h };
        }
    }
    for &v in rest {
        lo[0] = lo[0].min(v);
        hi[0] = hi[0].max(v);
    }
    let lo = lo.iter().fold(f32::INFINITY, |a, &b| a.min(b));
    let hi = hi.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    if lo > hi { (0.0, 0.0) } else { (lo, hi) }
}

/// Maps [lo, hi] to [0, 1]; everything becomes 0 when the range is empty or not finite.
pub fn normalise_with(values: &mut [f32], lo: f32, hi: f32) {
    let range = hi - lo;
    if range > f32::MIN_POSITIVE && range.is_finite() {
        let scale = 1.0 / range;
        for v in values {
            *v = ((*v - lo) * scale).clamp(0.0, 1.0);
        }
    } else {
        values.fill(0.0);
    }
}

/// An RGB image as three planes of equal size, values in [0, 1].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RgbPlanes {
    /// Red.
    pub r: Plane,
    /// Green.
    pub g: Plane,
    /// Blue.
    pub b: Plane,
}

impl RgbPlanes {
    /// A black image.
    #[must_use]
    pub fn new(width: usize, height: usize) -> Self {
        Self { r: Plane::new(width, height), g: Plane::new(width, height), b: Plane::new(width, height) }
    }

    /// An image with the same grey plane in all three channels.
    #[must_use]
    pub fn from_grey(grey: Plane) -> Self {
        Self { r: grey.clone(), g: grey.clone(), b: grey }
    }

    /// Builds an image from a function returning (r, g, b) for each pixel.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> [f32; 3]) -> Self {
        let mut img = Self::new(width, height);
        for y in 0..height {
            for x in 0..width {
                let [r, g, b] = f(x, y);
                let i = y * width + x;
                img.r.data_mut()[i] = r;
                img.g.data_mut()[i] = g;
                img.b.data_mut()[i] = b;
            }
        }
        img
    }

    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> usize {
        self.r.width()
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> usize {
        self.r.height()
    }

    /// Resizes all three planes, reusing their allocations.
    pub fn reshape(&mut self, width: usize, height: usize) {
        self.r.reshape(width, height);
        self.g.reshape(width, height);
        self.b.reshape(width, height);
    }

    /// The three planes in R, G, B order.
    #[must_use]
    pub fn planes(&self) -> [&Plane; 3] {
        [&self.r, &self.g, &self.b]
    }

    /// The three planes in R, G, B order, mutable.
    pub fn planes_mut(&mut self) -> [&mut Plane; 3] {
        [&mut self.r, &mut self.g, &mut self.b]
    }

    /// Mean of R, G and B per pixel, written into `dst`.
    pub fn grey_into(&self, dst: &mut Plane) {
        dst.reshape(self.width(), self.height());
        let third = 1.0 / 3.0;
        for (((d, &r), &g), &b) in dst.data_mut().iter_mut().zip(self.r.data()).zip(self.g.data()).zip(self.b.data()) {
            *d = (r + g + b) * third;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_max_is_the_fold_of_min_and_max_and_ignores_nan() {
        // Lengths below, at and past the sixteen lanes, with a remainder; NaN anywhere.
        for n in [0usize, 1, 5, 16, 17, 40, 203] {
            let mut v: Vec<f32> = (0..n).map(|i| ((i * 7919) % 61) as f32 / 3.0 - 9.5).collect();
            for i in (3..n).step_by(11) {
                v[i] = f32::NAN;
            }
            let lo = v.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let want = if lo > hi { (0.0, 0.0) } else { (lo, hi) };
            assert_eq!(min_max(&v), want, "n = {n}");
        }
        assert_eq!(min_max(&[f32::NAN, f32::NAN]), (0.0, 0.0));
    }
}
