//! Fixed regions excluded from the detector: the rover's own equipment, a Mars-yard wall. They
//! sit at fixed places in the frame, so they are given in normalised image coordinates (0..1,
//! x right, y down) and rasterised for each frame size.

use serde::{Deserialize, Serialize};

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

    /// True when the pixel centre (u + 0.5, v + 0.5) / size lies inside.
    fn contains(&self, px: f32, py: f32) -> bool {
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

#[cfg(test)]
mod tests {
    use super::*;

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
    fn malformed_regions_are_rejected() {
        assert!(Region::Rect { x0: 0.5, y0: 0.0, x1: 0.2, y1: 1.0 }.validate().is_err());
        assert!(Region::Rect { x0: f32::NAN, y0: 0.0, x1: 0.2, y1: 1.0 }.validate().is_err());
        assert!(Region::Polygon(vec![(0.0, 0.0), (1.0, 1.0)]).validate().is_err());
        assert!(Region::Polygon(vec![(0.0, 0.0), (1.0, 1.0), (1.5, 0.0)]).validate().is_err());
    }
}
