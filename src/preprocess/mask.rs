//! Fixed regions excluded from the detector: the rover's own equipment, a Mars-yard wall. They
//! sit at fixed places in the frame, so they are given in normalised image coordinates (0..1,
//! x right, y down) and rasterised for each frame size.

use serde::{Deserialize, Serialize};

use crate::image::resize::{AreaResizer, BilinearResizer, working_size};
use crate::image::{GaussianBlur, Plane, RgbPlanes, RgbSource};

/// One excluded region in normalised image coordinates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Region {
    /// An axis-aligned rectangle from (x0, y0) to (x1, y1).
    Rect {
        /// Left edge, 0..1.
        x0: f32,
        /// Top edge, 0..1.
        y0: f32,
        /// Right edge, 0..1.
        x1: f32,
        /// Bottom edge, 0..1.
        y1: f32,
    },
    /// A simple polygon through the given (x, y) vertices (even-odd fill).
    Polygon(Vec<(f32, f32)>),
}

impl Region {
    /// Checks that the region is well formed; the message says what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let unit = |v: f32| v.is_finite() && (0.0..=1.0).contains(&v);
        match self {
            Region::Rect { x0, y0, x1, y1 } => {
                if ![x0, y0, x1, y1].iter().all(|v| unit(**v)) {
                    return Err(format!("mask rectangle ({x0}, {y0})-({x1}, {y1}) must lie in 0..1"));
                }
                if x0 >= x1 || y0 >= y1 {
                    return Err(format!("mask rectangle ({x0}, {y0})-({x1}, {y1}) needs x0 < x1 and y0 < y1"));
                }
            }
            Region::Polygon(pts) => {
                if pts.len() < 3 {
                    return Err(format!("mask polygon has {} vertices; it needs at least 3", pts.len()));
                }
                if !pts.iter().all(|(x, y)| unit(*x) && unit(*y)) {
                    return Err("mask polygon vertices must lie in 0..1".into());
                }
            }
        }
        Ok(())
    }

    /// Moves the region by (dx, dy) in frame fractions, kept inside the frame.
    pub fn translate(&mut self, dx: f32, dy: f32) {
        let (lo_x, hi_x, lo_y, hi_y) = match self {
            Region::Rect { x0, y0, x1, y1 } => (*x0, *x1, *y0, *y1),
            Region::Polygon(pts) => pts.iter().fold((1.0f32, 0.0f32, 1.0f32, 0.0f32), |(a, b, c, d), &(x, y)| {
                (a.min(x), b.max(x), c.min(y), d.max(y))
            }),
        };
        let dx = dx.clamp(-lo_x, 1.0 - hi_x);
        let dy = dy.clamp(-lo_y, 1.0 - hi_y);
        match self {
            Region::Rect { x0, y0, x1, y1 } => {
                *x0 += dx;
                *x1 += dx;
                *y0 += dy;
                *y1 += dy;
            }
            Region::Polygon(pts) => {
                for (x, y) in pts {
                    *x += dx;
                    *y += dy;
                }
            }
        }
    }

    /// True when the point (px, py), in frame fractions, lies inside.
    #[must_use]
    pub fn contains(&self, px: f32, py: f32) -> bool {
        match self {
            Region::Rect { x0, y0, x1, y1 } => px >= *x0 && px < *x1 && py >= *y0 && py < *y1,
            Region::Polygon(pts) => {
                // Even-odd rule by ray casting to +x.
                let mut inside = false;
                let n = pts.len();
                for i in 0..n {
                    let (xi, yi) = pts[i];
                    let (xj, yj) = pts[(i + n - 1) % n];
                    if (yi > py) != (yj > py) && px < (xj - xi) * (py - yi) / (yj - yi) + xi {
                        inside = !inside;
                    }
                }
                inside
            }
        }
    }
}

/// A rasterised mask: `true` marks an excluded pixel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mask {
    width: usize,
    height: usize,
    excluded: Vec<bool>,
    count: usize,
}

impl Mask {
    /// Rasterises `regions` for a `width` x `height` frame; a pixel is excluded when its centre
    /// falls inside any region.
    #[must_use]
    pub fn rasterise(regions: &[Region], width: usize, height: usize) -> Self {
        let mut excluded = vec![false; width * height];
        for region in regions {
            for y in 0..height {
                let py = (y as f32 + 0.5) / height as f32;
                for x in 0..width {
                    let px = (x as f32 + 0.5) / width as f32;
                    if region.contains(px, py) {
                        excluded[y * width + x] = true;
                    }
                }
            }
        }
        let count = excluded.iter().filter(|e| **e).count();
        Self { width, height, excluded, count }
    }

    /// A mask from per-pixel flags (row-major, `true` = excluded) for a `width` x `height`
    /// frame; `None` when the flags do not fill the frame exactly.
    #[must_use]
    pub fn from_excluded(width: usize, height: usize, excluded: Vec<bool>) -> Option<Self> {
        (excluded.len() == width * height).then(|| {
            let count = excluded.iter().filter(|e| **e).count();
            Self { width, height, excluded, count }
        })
    }

    /// Frame size the mask was made for.
    #[must_use]
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Per-pixel flags, row-major; `true` = excluded.
    #[must_use]
    pub fn excluded(&self) -> &[bool] {
        &self.excluded
    }

    /// Number of excluded pixels.
    #[must_use]
    pub fn excluded_count(&self) -> usize {
        self.count
    }

    /// True when nothing is excluded.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }
}

/// Copies `src` into `dst` with the masked pixels replaced by a smooth continuation of the
/// unmasked surroundings (normalised convolution at about 64 px wide: blur of the unmasked
/// pixels divided by the blur of the unmasked weight). Masked equipment then adds no contrast,
/// edges or orientation energy of its own to any saliency model, and its boundary carries no
/// step in mean colour.
pub fn fill_masked(src: &dyn RgbSource, mask: &Mask, dst: &mut RgbPlanes) {
    let (w, h) = src.size();
    dst.copy_from(src);
    if mask.is_empty() || mask.size() != (w, h) {
        return;
    }
    let (lw, lh) = working_size(w, h, FILL_WIDTH_PX.min(w));
    let down = AreaResizer::new(w, h, lw, lh);
    let ex = mask.excluded();
    let valid = Plane::from_fn(w, h, |x, y| if ex[y * w + x] { 0.0 } else { 1.0 });
    let (mut acc, mut weight0) = (Plane::default(), Plane::default());
    down.resize(&valid, &mut acc, &mut weight0);
    let mut blur = GaussianBlur::default();
    let mut up = BilinearResizer::new(lw, lh, w, h);
    let (mut low0, mut low, mut weight, mut fill, mut full) =
        (Plane::default(), Plane::default(), Plane::default(), Plane::default(), Plane::default());
    for plane in dst.planes_mut() {
        let weighted = Plane::from_fn(w, h, |x, y| if ex[y * w + x] { 0.0 } else { plane.data()[y * w + x] });
        down.resize(&weighted, &mut acc, &mut low0);
        // Normalised convolution at growing scales: each grid cell takes the value of the
        // smallest scale at which enough unmasked pixels are near it.
        fill.reshape(lw, lh);
        fill.data_mut().fill(f32::NAN);
        let mut sigma = FILL_SIGMA_PX;
        while fill.data().iter().any(|v| v.is_nan()) && sigma <= 4.0 * lw.max(lh) as f32 {
            low.clone_from(&low0);
            weight.clone_from(&weight0);
            blur.apply(&mut low, sigma);
            blur.apply(&mut weight, sigma);
            for ((f, &v), &wt) in fill.data_mut().iter_mut().zip(low.data()).zip(weight.data()) {
                if f.is_nan() && wt > 0.05 {
                    *f = v / wt;
                }
            }
            sigma *= 2.0;
        }
        for f in fill.data_mut() {
            if f.is_nan() {
                *f = 0.0;
            }
        }
        up.resize(&fill, &mut full);
        for ((v, &f), &e) in plane.data_mut().iter_mut().zip(full.data()).zip(ex) {
            if e {
                *v = f;
            }
        }
    }
}

/// Width of the grid the fill is computed on.
const FILL_WIDTH_PX: usize = 64;
/// Gaussian sigma of the fill, in pixels of that grid (3 % of the image width).
const FILL_SIGMA_PX: f32 = 2.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_moved_region_stays_inside_the_frame() {
        let mut r = Region::Rect { x0: 0.6, y0: 0.1, x1: 0.9, y1: 0.3 };
        r.translate(0.5, -0.5);
        let Region::Rect { x0, y0, x1, y1 } = r else { panic!("still a rectangle") };
        for (got, want) in [(x0, 0.7), (y0, 0.0), (x1, 1.0), (y1, 0.2)] {
            assert!((got - want).abs() < 1e-6, "{got} != {want}");
        }
        let mut p = Region::Polygon(vec![(0.1, 0.1), (0.3, 0.1), (0.2, 0.4)]);
        p.translate(0.1, 0.0);
        assert!(p.contains(0.3, 0.2) && !p.contains(0.15, 0.2));
    }

    #[test]
    fn rectangle_excludes_exactly_the_pixels_whose_centres_it_covers() {
        let m = Mask::rasterise(&[Region::Rect { x0: 0.25, y0: 0.5, x1: 0.75, y1: 1.0 }], 8, 4);
        let want: Vec<bool> = (0..32).map(|i| (2..6).contains(&(i % 8)) && i / 8 >= 2).collect();
        assert_eq!(m.excluded(), want.as_slice());
        assert_eq!(m.excluded_count(), 8);
    }

    #[test]
    fn triangle_excludes_the_lower_left_half() {
        let tri = Region::Polygon(vec![(0.0, 0.0), (0.0, 1.0), (1.0, 1.0)]);
        let m = Mask::rasterise(&[tri], 10, 10);
        for y in 0..10 {
            for x in 0..10 {
                let inside = x < y; // centres strictly below the diagonal
                assert_eq!(m.excluded()[y * 10 + x], inside, "({x}, {y})");
            }
        }
    }

    #[test]
    fn fill_replaces_only_masked_pixels_with_the_surroundings() {
        // Left half 0.2, right half 0.6, a bright 1.0 patch in the middle of the right half.
        let img = RgbPlanes::from_fn(128, 64, |x, y| {
            let v = if (80..100).contains(&x) && (20..40).contains(&y) {
                1.0
            } else if x < 64 {
                0.2
            } else {
                0.6
            };
            [v, v, v]
        });
        let mask = Mask::rasterise(&[Region::Rect { x0: 0.6, y0: 0.28, x1: 0.8, y1: 0.66 }], 128, 64);
        let mut out = RgbPlanes::default();
        fill_masked(&img, &mask, &mut out);
        for (i, (&a, &b)) in img.r.data().iter().zip(out.r.data()).enumerate() {
            if mask.excluded()[i] {
                assert!((b - 0.6).abs() < 0.05, "pixel {i}: filled with {b}");
            } else {
                assert_eq!(a, b);
            }
        }
    }

    #[test]
    fn malformed_regions_are_rejected() {
        assert!(Region::Rect { x0: 0.5, y0: 0.0, x1: 0.2, y1: 1.0 }.validate().is_err());
        assert!(Region::Rect { x0: f32::NAN, y0: 0.0, x1: 0.2, y1: 1.0 }.validate().is_err());
        assert!(Region::Polygon(vec![(0.0, 0.0), (1.0, 1.0)]).validate().is_err());
        assert!(Region::Polygon(vec![(0.0, 0.0), (1.0, 1.0), (1.5, 0.0)]).validate().is_err());
    }
}
