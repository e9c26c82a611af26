//! 8-connected blobs of a binary map, by run-length labelling: each row is cut into runs of set
//! pixels, runs that touch (8-connectivity) across consecutive rows are merged with union-find,
//! and per-blob statistics are gathered from the runs. Cost grows with the number of runs, not of
//! pixels, after one scan.

use serde::{Deserialize, Serialize};

use super::BinaryMap;
use crate::image::Plane;

/// Area limits for keeping a blob.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BlobLimits {
    /// Blobs with fewer pixels are dropped as noise.
    pub min_area_px: u32,
    /// Blobs with more pixels are dropped (a whole-sky or whole-ground blob); `None` = no limit.
    pub max_area_px: Option<u32>,
}

impl Default for BlobLimits {
    fn default() -> Self {
        // 0.05 % of a 640x480 frame, the peer's setting.
        Self { min_area_px: 150, max_area_px: None }
    }
}

/// Whether a blob was kept, and if not why.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BlobStatus {
    /// Within the limits.
    Kept,
    /// Smaller than `min_area_px`.
    TooSmall,
    /// Larger than `max_area_px`.
    TooLarge,
    /// A candidate whose learned score is below the preset's `min_score`.
    LowScore,
}

/// One connected component of the binary map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Blob {
    /// Bounding box (x, y, width, height) in pixels.
    pub bbox: [u32; 4],
    /// Centre of the bounding box, pixel centres at integer coordinates.
    pub centre_px: [f32; 2],
    /// Mean position of the blob's pixels.
    pub centroid_px: [f32; 2],
    /// Number of pixels.
    pub area_px: u32,
    /// Mean saliency over the blob's pixels.
    pub saliency: f32,
    /// Kept or filtered.
    pub status: BlobStatus,
    /// The learned candidate score in [0, 1], when a score model ran.
    #[serde(default)]
    pub score: Option<f32>,
    /// The outline at full resolution (the convex hull of the rock's pixels), when the instance
    /// stage made the blob; empty for a saliency blob.
    #[serde(default)]
    pub outline: Vec<[u32; 2]>,
}

#[derive(Clone, Copy, Debug)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32, // exclusive
}

#[derive(Clone, Copy, Debug)]
struct Stats {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    area: u64,
    sum_x: f64,
    sum_y: f64,
    sum_s: f64,
}

/// Finds blobs; keeps its buffers between frames.
#[derive(Clone, Debug, Default)]
pub struct BlobFinder {
    runs: Vec<Run>,
    parent: Vec<u32>,
    root_slot: Vec<u32>,
    stats: Vec<Stats>,
}

const ONES: u64 = 0x0101_0101_0101_0101;

/// Appends the runs of set bytes in `row` (values 0 or 1).
fn row_runs(row: &[u8], y: u32, runs: &mut Vec<Run>) {
    let n = row.len();
    let mut x = 0;
    let mut start: Option<usize> = None;
    while x < n {
        // Skip whole words of background (or of foreground inside a run).
        if x + 8 <= n {
            let mut word = [0u8; 8];
            word.copy_from_slice(&row[x..x + 8]);
            let w = u64::from_le_bytes(word);
            if (start.is_none() && w == 0) || (start.is_some() && w == ONES) {
                x += 8;
                continue;
            }
        }
        match (start, row[x] != 0) {
            (None, true) => start = Some(x),
            (Some(s), false) => {
                runs.push(Run { y, x0: s as u32, x1: x as u32 });
                start = None;
            }
            _ => {}
        }
        x += 1;
    }
    if let Some(s) = start {
        runs.push(Run { y, x0: s as u32, x1: n as u32 });
    }
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

impl BlobFinder {
    /// The 8-connected blobs of `binary`, with mean saliency from `map` (same size), filtered by
    /// `limits`. Blobs come in raster order of their first pixel.
    pub fn find(&mut self, binary: &BinaryMap, map: &Plane, limits: &BlobLimits, out: &mut Vec<Blob>) {
        out.clear();
        self.runs.clear();
        let (w, h) = (binary.width(), binary.height());
        let mut row_start = 0usize;
        let mut prev = 0..0;
        self.parent.clear();
        for y in 0..h {
            row_runs(binary.row(y), y as u32, &mut self.runs);
            let cur = row_start..self.runs.len();
            for i in cur.clone() {
                self.parent.push(i as u32);
            }
            // Merge with touching runs of the previous row: two-pointer sweep over both lists.
            let mut j = prev.start;
            for i in cur.clone() {
                let r = self.runs[i];
                while j < prev.end && self.runs[j].x1 < r.x0 {
                    j += 1;
                }
                let mut k = j;
                while k < prev.end && self.runs[k].x0 <= r.x1 {
                    let (a, b) = (find(&mut self.parent, i as u32), find(&mut self.parent, k as u32));
                    if a != b {
                        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                        self.parent[hi as usize] = lo;
                    }
                    k += 1;
                }
            }
            prev = cur;
            row_start = self.runs.len();
        }

        // Gather statistics per root, in order of the root's first run (raster order).
        self.root_slot.clear();
        self.root_slot.resize(self.runs.len(), u32::MAX);
        self.stats.clear();
        let has_map = map.width() == w && map.height() == h;
        for i in 0..self.runs.len() {
            let root = find(&mut self.parent, i as u32) as usize;
            if self.root_slot[root] == u32::MAX {
                self.root_slot[root] = self.stats.len() as u32;
                self.stats.push(Stats {
                    x0: u32::MAX,
                    y0: u32::MAX,
                    x1: 0,
                    y1: 0,
                    area: 0,
                    sum_x: 0.0,
                    sum_y: 0.0,
                    sum_s: 0.0,
                });
            }
            let r = self.runs[i];
            let s = &mut self.stats[self.root_slot[root] as usize];
            let len = u64::from(r.x1 - r.x0);
            s.x0 = s.x0.min(r.x0);
            s.x1 = s.x1.max(r.x1 - 1);
            s.y0 = s.y0.min(r.y);
            s.y1 = s.y1.max(r.y);
            s.area += len;
            // Sum of x over x0..x1 = len * (x0 + x1 - 1) / 2.
            s.sum_x += len as f64 * (f64::from(r.x0) + f64::from(r.x1 - 1)) / 2.0;
            s.sum_y += len as f64 * f64::from(r.y);
            if has_map {
                let row = &map.row(r.y as usize)[r.x0 as usize..r.x1 as usize];
                s.sum_s += row.iter().map(|&v| f64::from(v)).sum::<f64>();
            }
        }
        for s in &self.stats {
            let area = s.area.min(u64::from(u32::MAX)) as u32;
            let status = if area < limits.min_area_px {
                BlobStatus::TooSmall
            } else if limits.max_area_px.is_some_and(|m| area > m) {
                BlobStatus::TooLarge
            } else {
                BlobStatus::Kept
            };
            let n = s.area as f64;
            out.push(Blob {
                bbox: [s.x0, s.y0, s.x1 - s.x0 + 1, s.y1 - s.y0 + 1],
                centre_px: [(s.x0 + s.x1) as f32 / 2.0, (s.y0 + s.y1) as f32 / 2.0],
                centroid_px: [(s.sum_x / n) as f32, (s.sum_y / n) as f32],
                area_px: area,
                saliency: (s.sum_s / n) as f32,
                status,
                score: None,
                outline: Vec::new(),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draw(w: usize, h: usize, pixels: &[(usize, usize)]) -> BinaryMap {
        let mut d = vec![0u8; w * h];
        for &(x, y) in pixels {
            d[y * w + x] = 1;
        }
        BinaryMap::from_vec(w, h, d).unwrap_or_default()
    }

    fn blobs(b: &BinaryMap, limits: &BlobLimits) -> Vec<Blob> {
        let mut out = Vec::new();
        BlobFinder::default().find(b, &Plane::filled(b.width(), b.height(), 0.5), limits, &mut out);
        out
    }

    const ALL: BlobLimits = BlobLimits { min_area_px: 0, max_area_px: None };

    #[test]
    fn blobs_and_boxes_on_a_drawn_image() {
        // A 3x2 rectangle, a diagonal of 3 pixels (one blob under 8-connectivity), a lone pixel.
        let mut px = vec![];
        for y in 1..3 {
            for x in 2..5 {
                px.push((x, y));
            }
        }
        px.extend([(10, 0), (11, 1), (12, 2), (0, 7)]);
        let out = blobs(&draw(16, 8, &px), &ALL);
        assert_eq!(out.len(), 3);
        assert_eq!(out[0].bbox, [10, 0, 3, 3]);
        assert_eq!(out[0].area_px, 3);
        assert_eq!(out[0].centre_px, [11.0, 1.0]);
        assert_eq!(out[1].bbox, [2, 1, 3, 2]);
        assert_eq!(out[1].area_px, 6);
        assert_eq!(out[1].centre_px, [3.0, 1.5]);
        assert_eq!(out[1].centroid_px, [3.0, 1.5]);
        assert_eq!(out[2].bbox, [0, 7, 1, 1]);
        assert!((out[1].saliency - 0.5).abs() < 1e-6);
    }

    #[test]
    fn a_u_shape_is_one_blob_even_though_its_arms_meet_late() {
        let mut px = vec![];
        for y in 0..5 {
            px.push((0, y));
            px.push((6, y));
        }
        for x in 0..7 {
            px.push((x, 5));
        }
        let out = blobs(&draw(20, 6, &px), &ALL);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].bbox, [0, 0, 7, 6]);
        assert_eq!(out[0].area_px, 17);
    }

    #[test]
    fn long_runs_crossing_word_boundaries_are_exact() {
        let px: Vec<_> = (3..37).map(|x| (x, 0)).chain((40..41).map(|x| (x, 0))).collect();
        let out = blobs(&draw(48, 1, &px), &ALL);
        assert_eq!(out.iter().map(|b| b.bbox).collect::<Vec<_>>(), vec![[3, 0, 34, 1], [40, 0, 1, 1]]);
    }

    #[test]
    fn area_limits_mark_blobs_instead_of_hiding_them() {
        let px: Vec<_> = (0..10).map(|x| (x, 0)).chain([(15, 0)]).collect();
        let out = blobs(&draw(20, 1, &px), &BlobLimits { min_area_px: 2, max_area_px: Some(5) });
        assert_eq!(out[0].status, BlobStatus::TooLarge);
        assert_eq!(out[1].status, BlobStatus::TooSmall);
    }
}
