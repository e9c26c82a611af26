//! Regions of interest for the matcher: the pixels that the localisation of each blob reads
//! (the middle half of its box, which holds the centre), grown by the margin the paths need to
//! settle, and merged where matching one union costs no more than matching both.

use super::sgm::{Rect, Window};

/// The middle half of a box (x, y, w, h): where the box-median fallback reads disparities. At
/// least the centre pixel.
#[must_use]
pub fn middle_half(bbox: [u32; 4]) -> Rect {
    let [x, y, w, h] = bbox.map(|v| v as usize);
    let (cx, cy) = (x + w.saturating_sub(1) / 2, y + h.saturating_sub(1) / 2);
    let x0 = (x + w / 4).min(cx);
    let y0 = (y + h / 4).min(cy);
    Rect { x0, y0, x1: (x + (3 * w).div_ceil(4)).max(cx + 1), y1: (y + (3 * h).div_ceil(4)).max(cy + 1) }
}

/// Matching windows covering the middle half of every box, `margin` pixels around each, clipped
/// to the image and merged where that is no dearer. A window reaching into the strip left of
/// column `num_disparities − 1`, where the search is cut short by the image edge, is widened to
/// take in the first 32 fully searched columns: the evidence that the matcher needs to trust a
/// pixel in the strip.
#[must_use]
pub fn windows_for_boxes(
    boxes: &[[u32; 4]],
    width: usize,
    height: usize,
    margin: usize,
    num_disparities: usize,
) -> Vec<Window> {
    let strip = num_disparities.saturating_sub(1);
    let mut out: Vec<Window> = boxes
        .iter()
        .map(|&b| {
            let t = middle_half(b);
            let target = Rect { x0: t.x0.min(width), y0: t.y0.min(height), x1: t.x1.min(width), y1: t.y1.min(height) };
            let mut crop = Rect {
                x0: target.x0.saturating_sub(margin),
                y0: target.y0.saturating_sub(margin),
                x1: (target.x1 + margin).min(width),
                y1: (target.y1 + margin).min(height),
            };
            if target.x0 < strip {
                crop.x1 = crop.x1.max((strip + 32).min(width));
            }
            Window { crop, target }
        })
        .filter(|w| w.target.area() > 0)
        .collect();
    // Merge pairs until none is worth merging; n is the number of blobs, a handful.
    loop {
        let mut merged = false;
        'outer: for i in 0..out.len() {
            for j in i + 1..out.len() {
                let (a, b) = (out[i], out[j]);
                let u = a.crop.union(&b.crop);
                if a.crop.overlaps(&b.crop) && u.area() <= a.crop.area() + b.crop.area() {
                    out[i] = Window { crop: u, target: a.target.union(&b.target) };
                    out.swap_remove(j);
                    merged = true;
                    break 'outer;
                }
            }
        }
        if !merged {
            return out;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_middle_half_holds_the_centre_even_for_tiny_boxes() {
        assert_eq!(middle_half([10, 20, 40, 8]), Rect { x0: 20, y0: 22, x1: 40, y1: 26 });
        assert_eq!(middle_half([5, 5, 1, 1]), Rect { x0: 5, y0: 5, x1: 6, y1: 6 });
        assert_eq!(middle_half([5, 5, 2, 3]), Rect { x0: 5, y0: 5, x1: 7, y1: 8 });
    }

    #[test]
    fn overlapping_windows_merge_and_distant_ones_do_not() {
        let w = windows_for_boxes(&[[100, 100, 40, 40], [120, 110, 40, 40], [400, 300, 20, 20]], 640, 480, 16, 64);
        assert_eq!(w.len(), 2);
        assert_eq!(w[0].target, Rect { x0: 110, y0: 110, x1: 150, y1: 140 });
        assert_eq!(w[0].crop, Rect { x0: 94, y0: 94, x1: 166, y1: 156 });
        assert_eq!(w[1].crop, Rect { x0: 389, y0: 289, x1: 431, y1: 331 });
    }

    #[test]
    fn a_window_in_the_left_edge_strip_reaches_the_first_fully_searched_columns() {
        let w = windows_for_boxes(&[[10, 100, 40, 40]], 640, 480, 16, 128);
        assert_eq!((w[0].crop.x0, w[0].crop.x1), (4, 127 + 32));
        assert_eq!(w[0].target, Rect { x0: 20, y0: 110, x1: 40, y1: 130 });
    }

    #[test]
    fn windows_are_clipped_to_the_image() {
        let w = windows_for_boxes(&[[600, 450, 40, 30]], 640, 480, 24, 64);
        assert_eq!(w[0].crop.x1, 640);
        assert_eq!(w[0].crop.y1, 480);
        assert!(w[0].target.x1 <= 640 && w[0].target.y1 <= 480);
    }
}
