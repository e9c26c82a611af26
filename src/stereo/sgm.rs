//! Semi-global matching (Hirschmüller 2008) on a rectified pair, over the whole frame or over
//! windows of it.
//!
//! Per window: census codes of both images; the cost volume C(x, y, d) = Hamming distance of the
//! left code at x and the right code at x − d (8 bits); path costs along 4 or 8 directions,
//! L_r(p, d) = C(p, d) + min(L_r(p−r, d), L_r(p−r, d±1) + P1, min_k L_r(p−r, k) + P2)
//! − min_k L_r(p−r, k) (Hirschmüller 2008, eq. 13), kept in 8 bits since a path cost never
//! exceeds max C + P2 ≤ 255; their sum S in 16 bits; winner-take-all on S with a uniqueness
//! test; a parabola through S at d−1, d, d+1 for the subpixel offset; and a left-right check
//! against the right image's winners, read off the same S along its diagonals (d_R(x − d) =
//! argmin_d S(x, d)). Pixels that fail a test, or whose window has too little contrast to match,
//! are left invalid (0).
//!
//! Two sweeps cover the paths without keeping eight volumes: down the window (left→right,
//! right→left, top→bottom, and the two downward diagonals with 8 paths) and back up it
//! (bottom→top and the two upward diagonals), where each finished row goes straight to the
//! winner-take-all. The costs are made once, in the downward sweep, and kept for the upward one.

// The kernels are `#[inline(always)]` on purpose: they must be compiled into each
// `#[target_feature]` entry point (AVX-512, AVX2, baseline) to use its instructions.
#![allow(clippy::inline_always)]

use serde::{Deserialize, Serialize};

use super::census::{Census, CensusWindow, Grey8};
use super::disparity::DisparityMap;

/// Which disparity the pipeline computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DisparityMode {
    /// Only around the kept blobs (the paper's point: depth only where a hazard may be).
    Roi,
    /// The whole frame (previews, scoring).
    Full,
}

/// How many aggregation paths.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Paths {
    /// Left, right, up, down.
    Four,
    /// The four and the four diagonals.
    Eight,
}

/// Stereo matching parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StereoParams {
    /// Around the blobs only, or the whole frame.
    pub mode: DisparityMode,
    /// Disparities searched: 0 ..= num_disparities − 1 (px); a multiple of 16, 16 ..= 256.
    pub num_disparities: u32,
    /// Penalty for a disparity change of one pixel between neighbours (cost units, census bits).
    pub p1: u32,
    /// Penalty for a larger change (cost units); P1 < P2 and census bits + P2 ≤ 255.
    pub p2: u32,
    /// The census window.
    pub census: CensusWindow,
    /// Aggregation paths.
    pub paths: Paths,
    /// The runner-up (more than one disparity away) must cost at least this fraction more than
    /// the winner, else the pixel is ambiguous and left invalid (0 turns the test off).
    pub uniqueness: f32,
    /// Largest disagreement between the left and right winners (px) before a pixel counts as
    /// occluded or mismatched.
    pub lr_max_diff_px: u32,
    /// Least grey-level standard deviation over the census window (8-bit levels); flatter
    /// windows are textureless and left invalid.
    pub min_texture: f32,
    /// Refine winners to subpixel with a parabola.
    pub subpixel: bool,
    /// Extra pixels matched around each region of interest so that paths settle before they
    /// reach it.
    pub roi_margin_px: u32,
}

impl Default for StereoParams {
    fn default() -> Self {
        Self {
            mode: DisparityMode::Roi,
            num_disparities: 64,
            // Census bits as costs: P1 ~ a third of a 31-bit code's typical mismatch, P2 so a
            // jump pays about four bad pixels' worth (the values libSGM uses for census 9x7).
            p1: 10,
            p2: 120,
            census: CensusWindow::default(),
            paths: Paths::Four,
            uniqueness: 0.05,
            lr_max_diff_px: 1,
            min_texture: 1.0,
            subpixel: true,
            roi_margin_px: 24,
        }
    }
}

impl StereoParams {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let d = self.num_disparities;
        if !d.is_multiple_of(16) || !(16..=256).contains(&d) {
            return Err((
                "num_disparities",
                format!("num_disparities must be a multiple of 16 from 16 to 256, got {d}"),
            ));
        }
        self.census.validate().map_err(|m| ("census", m))?;
        if self.p1 == 0 || self.p1 >= self.p2 {
            return Err(("p1", format!("penalties need 0 < p1 < p2, got p1 {} and p2 {}", self.p1, self.p2)));
        }
        let bits = self.census.bits();
        if bits + self.p2 > 255 {
            return Err((
                "p2",
                format!(
                    "p2 {} plus the census window's {bits} bits must be at most 255 (path costs are 8-bit)",
                    self.p2
                ),
            ));
        }
        if !(self.uniqueness.is_finite() && (0.0..1.0).contains(&self.uniqueness)) {
            return Err(("uniqueness", format!("uniqueness must be in [0, 1), got {}", self.uniqueness)));
        }
        if !(self.min_texture.is_finite() && self.min_texture >= 0.0) {
            return Err(("min_texture", format!("min_texture must be >= 0 grey levels, got {}", self.min_texture)));
        }
        if self.lr_max_diff_px > d {
            return Err((
                "lr_max_diff_px",
                format!("lr_max_diff_px {} exceeds num_disparities {d}", self.lr_max_diff_px),
            ));
        }
        if self.roi_margin_px > 1024 {
            return Err(("roi_margin_px", format!("roi_margin_px must be at most 1024, got {}", self.roi_margin_px)));
        }
        Ok(())
    }
}

/// A rectangle of pixels: columns `x0..x1`, rows `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

impl Rect {
    /// Width.
    #[must_use]
    pub fn width(&self) -> usize {
        self.x1.saturating_sub(self.x0)
    }

    /// Height.
    #[must_use]
    pub fn height(&self) -> usize {
        self.y1.saturating_sub(self.y0)
    }

    /// Pixel count.
    #[must_use]
    pub fn area(&self) -> usize {
        self.width() * self.height()
    }

    /// The smallest rectangle holding both.
    #[must_use]
    pub fn union(&self, o: &Rect) -> Rect {
        Rect { x0: self.x0.min(o.x0), y0: self.y0.min(o.y0), x1: self.x1.max(o.x1), y1: self.y1.max(o.y1) }
    }

    /// True when they share a pixel.
    #[must_use]
    pub fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

/// One matching window: the pixels matched (`crop`) and the pixels written out (`target`, inside
/// the crop; the rest is margin for the paths to settle).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    /// Matched.
    pub crop: Rect,
    /// Written to the map.
    pub target: Rect,
}

/// Which build of the kernels runs: the best the CPU has, or a given one (for tests and
/// comparisons). Asking for one the CPU lacks falls back to the baseline.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Kernel {
    /// The best the CPU has.
    #[default]
    Auto,
    /// AVX-512 (F, BW, VL, VPOPCNTDQ) with 64-lane chunks.
    Avx512,
    /// AVX2 with 32-lane chunks.
    Avx2,
    /// The target's baseline (SSE2 on x86-64) with 16-lane chunks.
    Baseline,
}

/// The matcher, with the buffers it reuses from frame to frame.
#[derive(Debug, Default)]
pub struct Sgm {
    /// The kernel build to run.
    pub kernel: Kernel,
    left: Census,
    right: Census,
    /// The window's costs, made in the downward sweep and read again in the upward one.
    cost: Vec<u8>,
    sum: Vec<u16>,
    down: Vec<u8>,
    down_min: Vec<u8>,
    row_bufs: Vec<u8>,
    row_mins: Vec<u8>,
    scratch: Scratch,
}

#[derive(Debug, Default)]
struct Scratch {
    codes_l: Vec<u32>,
    codes_r: Vec<u32>,
    texture: Vec<f32>,
    right_cost: Vec<u16>,
    right_disp: Vec<u16>,
    best: Vec<u32>,
    disp: Vec<f32>,
    total: Vec<u16>,
}

/// What a matching run covered.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MatchStats {
    /// Pixels matched, margins included.
    pub matched_px: usize,
    /// Windows matched.
    pub windows: usize,
}

impl Sgm {
    /// Matches the whole frame into `out`.
    pub fn full(&mut self, left: &Grey8, right: &Grey8, p: &StereoParams, out: &mut DisparityMap) -> MatchStats {
        let all = Rect { x0: 0, y0: 0, x1: left.width(), y1: left.height() };
        self.windows(left, right, p, &[Window { crop: all, target: all }], out)
    }

    /// Matches each window, writing its target pixels into `out` (reset to all invalid, the size
    /// of the left image). The pair must be the same size.
    pub fn windows(
        &mut self,
        left: &Grey8,
        right: &Grey8,
        p: &StereoParams,
        windows: &[Window],
        out: &mut DisparityMap,
    ) -> MatchStats {
        self.windows_searching(left, right, p, windows, &[], out)
    }

    /// As [`Sgm::windows`], searching window `i` over `searched[i]` disparities instead of
    /// `p.num_disparities` where one is given (a multiple of 16 no larger than it: a window
    /// whose scene is known to be far needs fewer, and costs less).
    pub fn windows_searching(
        &mut self,
        left: &Grey8,
        right: &Grey8,
        p: &StereoParams,
        windows: &[Window],
        searched: &[u32],
        out: &mut DisparityMap,
    ) -> MatchStats {
        out.reset(left.width(), left.height());
        let mut stats = MatchStats::default();
        if left.width() != right.width() || left.height() != right.height() || windows.is_empty() {
            return stats;
        }
        self.left.prepare(left, p.census);
        self.right.prepare(right, p.census);
        let mut narrowed = p.clone();
        for (i, w) in windows.iter().enumerate() {
            let nd = searched.get(i).copied().filter(|&n| n >= 16 && n % 16 == 0 && n < p.num_disparities);
            let p = match nd {
                Some(nd) => {
                    narrowed.num_disparities = nd;
                    narrowed.lr_max_diff_px = p.lr_max_diff_px.min(nd);
                    &narrowed
                }
                None => p,
            };
            let crop = Rect {
                x0: w.crop.x0.min(left.width()),
                y0: w.crop.y0.min(left.height()),
                x1: w.crop.x1.min(left.width()),
                y1: w.crop.y1.min(left.height()),
            };
            if crop.area() == 0 {
                continue;
            }
            stats.matched_px += crop.area();
            stats.windows += 1;
            simd::window(self, p, crop, w.target, out);
        }
        stats
    }
}

/// The kernels, compiled twice: for the baseline target and with AVX2, chosen at run time.
mod simd {
    #![allow(unsafe_code)]

    use super::{DisparityMap, Rect, Sgm, StereoParams};

    pub(super) fn window(sgm: &mut Sgm, p: &StereoParams, crop: Rect, target: Rect, out: &mut DisparityMap) {
        #[cfg(target_arch = "x86_64")]
        {
            use super::Kernel;
            match sgm.kernel {
                Kernel::Auto | Kernel::Avx512 if avx512() => {
                    // SAFETY: the CPU has just been checked for every feature the function
                    // enables; the function itself is safe Rust.
                    unsafe { window_avx512(sgm, p, crop, target, out) };
                    return;
                }
                Kernel::Auto | Kernel::Avx2 if avx2() => {
                    // SAFETY: as above.
                    unsafe { window_avx2(sgm, p, crop, target, out) };
                    return;
                }
                _ => {}
            }
        }
        super::window_impl::<16>(sgm, p, crop, target, out);
    }

    /// The CPU runs the AVX-512 build.
    #[cfg(target_arch = "x86_64")]
    pub(super) fn avx512() -> bool {
        use std::arch::is_x86_feature_detected as has;
        has!("avx512f") && has!("avx512bw") && has!("avx512vl") && has!("avx512vpopcntdq") && avx2()
    }

    /// The CPU runs the AVX2 build.
    #[cfg(target_arch = "x86_64")]
    pub(super) fn avx2() -> bool {
        use std::arch::is_x86_feature_detected as has;
        has!("avx2") && has!("popcnt") && has!("bmi1") && has!("bmi2") && has!("lzcnt")
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vpopcntdq,avx2,popcnt,bmi1,bmi2,lzcnt")]
    fn window_avx512(sgm: &mut Sgm, p: &StereoParams, crop: Rect, target: Rect, out: &mut DisparityMap) {
        match p.num_disparities % 64 {
            0 => super::window_impl::<64>(sgm, p, crop, target, out),
            32 => super::window_impl::<32>(sgm, p, crop, target, out),
            _ => super::window_impl::<16>(sgm, p, crop, target, out),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,popcnt,bmi1,bmi2,lzcnt")]
    fn window_avx2(sgm: &mut Sgm, p: &StereoParams, crop: Rect, target: Rect, out: &mut DisparityMap) {
        if p.num_disparities.is_multiple_of(32) {
            super::window_impl::<32>(sgm, p, crop, target, out);
        } else {
            super::window_impl::<16>(sgm, p, crop, target, out);
        }
    }
}

/// One path step at one pixel: `prev` is the previous pixel's path costs with a 255 sentinel at
/// each end (d = −1 and d = D); `out` receives this pixel's the same way. Returns the minimum
/// over d.
#[inline(always)]
fn step<const L: usize>(c: &[u8], prev: &[u8], prev_min: u8, p1: u8, p2: u8, out: &mut [u8]) -> u8 {
    let n = c.len();
    let (cs, _) = c.as_chunks::<L>();
    let (pm, _) = prev[..n].as_chunks::<L>();
    let (p0, _) = prev[1..=n].as_chunks::<L>();
    let (pp, _) = prev[2..n + 2].as_chunks::<L>();
    out[0] = u8::MAX;
    out[n + 1] = u8::MAX;
    let (os, _) = out[1..=n].as_chunks_mut::<L>();
    // prev_min + P2 ≤ 255 and C + (best − prev_min) ≤ C + P2 ≤ 255: validated, so no overflow.
    let top = prev_min + p2;
    let mut mn = [u8::MAX; L];
    for ((((o, c), pm), p0), pp) in os.iter_mut().zip(cs).zip(pm).zip(p0).zip(pp) {
        // Loads into locals, one store of the chunk: the compiler cannot tell that `out` and
        // the inputs never overlap, and would otherwise go byte by byte.
        let (c, pm, p0, pp) = (*c, *pm, *p0, *pp);
        let mut v = [0u8; L];
        for j in 0..L {
            let best = p0[j].min(pm[j].saturating_add(p1)).min(pp[j].saturating_add(p1)).min(top);
            v[j] = c[j] + (best - prev_min);
            mn[j] = mn[j].min(v[j]);
        }
        *o = v;
    }
    hmin::<L>(&mn)
}

/// The smallest lane.
#[inline(always)]
fn hmin<const L: usize>(v: &[u8; L]) -> u8 {
    v.iter().copied().fold(u8::MAX, u8::min)
}

/// The first pixel of a path: its cost alone.
#[inline(always)]
fn start<const L: usize>(c: &[u8], out: &mut [u8]) -> u8 {
    let n = c.len();
    out[1..=n].copy_from_slice(c);
    out[0] = u8::MAX;
    out[n + 1] = u8::MAX;
    let mut mn = [u8::MAX; L];
    for ch in c.as_chunks::<L>().0 {
        for j in 0..L {
            mn[j] = mn[j].min(ch[j]);
        }
    }
    hmin::<L>(&mn)
}

/// Hamming distances of `code` to each of `others`, as 8-bit costs.
#[inline(always)]
fn hamming_row<const L: usize>(out: &mut [u8], code: u32, others: &[u32]) {
    let (out, _) = out.as_chunks_mut::<L>();
    let (others, _) = others.as_chunks::<L>();
    for (o, r) in out.iter_mut().zip(others) {
        let r = *r;
        let mut v = [0u8; L];
        for j in 0..L {
            v[j] = (code ^ r[j]).count_ones() as u8;
        }
        *o = v;
    }
}

/// acc = a + b + c + d, widened.
#[inline(always)]
fn sum4<const L: usize>(acc: &mut [u16], a: &[u8], b: &[u8], c: &[u8], d: &[u8]) {
    let (acc, _) = acc.as_chunks_mut::<L>();
    let (a, _) = a.as_chunks::<L>();
    let (b, _) = b.as_chunks::<L>();
    let (c, _) = c.as_chunks::<L>();
    let (d, _) = d.as_chunks::<L>();
    for ((((s, a), b), c), d) in acc.iter_mut().zip(a).zip(b).zip(c).zip(d) {
        let (a, b, c, d) = (*a, *b, *c, *d);
        let mut v = [0u16; L];
        for j in 0..L {
            v[j] = u16::from(a[j]) + u16::from(b[j]) + u16::from(c[j]) + u16::from(d[j]);
        }
        *s = v;
    }
}

/// acc = a + b + c, widened.
#[inline(always)]
fn sum3<const L: usize>(acc: &mut [u16], a: &[u8], b: &[u8], c: &[u8]) {
    let (acc, _) = acc.as_chunks_mut::<L>();
    let (a, _) = a.as_chunks::<L>();
    let (b, _) = b.as_chunks::<L>();
    let (c, _) = c.as_chunks::<L>();
    for (((s, a), b), c) in acc.iter_mut().zip(a).zip(b).zip(c) {
        let (a, b, c) = (*a, *b, *c);
        let mut v = [0u16; L];
        for j in 0..L {
            v[j] = u16::from(a[j]) + u16::from(b[j]) + u16::from(c[j]);
        }
        *s = v;
    }
}

/// dst = src + a, widened (`dst` may be `src` read before).
#[inline(always)]
fn add_into<const L: usize>(dst: &mut [u16], src: &[u16], a: &[u8]) {
    let (dst, _) = dst.as_chunks_mut::<L>();
    let (src, _) = src.as_chunks::<L>();
    let (a, _) = a.as_chunks::<L>();
    for ((d, s), a) in dst.iter_mut().zip(src).zip(a) {
        let (s, a) = (*s, *a);
        let mut v = [0u16; L];
        for j in 0..L {
            v[j] = s[j] + u16::from(a[j]);
        }
        *d = v;
    }
}

/// acc += a, widened.
#[inline(always)]
fn add_assign<const L: usize>(acc: &mut [u16], a: &[u8]) {
    let (acc, _) = acc.as_chunks_mut::<L>();
    let (a, _) = a.as_chunks::<L>();
    for (s, a) in acc.iter_mut().zip(a) {
        let (mut v, a) = (*s, *a);
        for j in 0..L {
            v[j] += u16::from(a[j]);
        }
        *s = v;
    }
}

/// Path buffers for one direction: three rows (row y in buffer y mod 3, so rows y − 1, y and
/// y + 1 are all at hand), each column D + 2 bytes with a 255 sentinel at each end, and each
/// column's minimum.
struct RowPaths<'a> {
    rows: [&'a mut [u8]; 3],
    mins: [&'a mut [u8]; 3],
}

/// The buffer `cur` to write and the buffer `prev` to read, which differ.
fn pick<'b, T>(bufs: &'b mut [&mut [T]; 3], cur: usize, prev: usize) -> (&'b mut [T], &'b [T]) {
    let [a, b, c] = bufs;
    match (cur, prev) {
        (0, 1) => (a, b),
        (0, _) => (a, c),
        (1, 0) => (b, a),
        (1, _) => (b, c),
        (_, 0) => (c, a),
        _ => (c, b),
    }
}

impl RowPaths<'_> {
    /// Column `x` of row `y`: a step from column `f` of row `py` when `from` is `Some((py, f))`,
    /// else the start of a path.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn step<const L: usize>(
        &mut self,
        c: &[u8],
        y: usize,
        x: usize,
        from: Option<(usize, usize)>,
        stride: usize,
        p1: u8,
        p2: u8,
    ) {
        let cur = y % 3;
        if let Some((py, f)) = from {
            let (row, prev) = pick(&mut self.rows, cur, py % 3);
            let (mins, prev_mins) = pick(&mut self.mins, cur, py % 3);
            let o = &mut row[x * stride..(x + 1) * stride];
            mins[x] = step::<L>(c, &prev[f * stride..(f + 1) * stride], prev_mins[f], p1, p2, o);
        } else {
            let o = &mut self.rows[cur][x * stride..(x + 1) * stride];
            self.mins[cur][x] = start::<L>(c, o);
        }
    }

    /// Row `y`'s path costs at column `x`, without the sentinels.
    #[inline(always)]
    fn at(&self, y: usize, x: usize, stride: usize, nd: usize) -> &[u8] {
        &self.rows[y % 3][x * stride + 1..][..nd]
    }
}

/// The 8-bit costs of one row: Hamming distances between each left code and the right codes
/// at x − d, read from the reversed right row (index rn − 1 − (x − rx0) + d); disparities
/// that would fall off the left edge of the image cost the most.
#[inline(always)]
fn cost_row<const L: usize>(
    left: &[u32],
    right_rev: &[u32],
    x0: usize,
    rx0: usize,
    nd: usize,
    max_cost: u8,
    out: &mut [u8],
) {
    let rn = right_rev.len();
    for (x, (c, &cl)) in out.chunks_exact_mut(nd).zip(left).enumerate() {
        let ax = x0 + x;
        let valid = nd.min(ax - rx0 + 1);
        let base = rn - 1 - (ax - rx0);
        let r = &right_rev[base..base + valid];
        if valid == nd {
            hamming_row::<L>(c, cl, r);
        } else {
            for (c, &r) in c[..valid].iter_mut().zip(r) {
                *c = (cl ^ r).count_ones() as u8;
            }
            c[valid..].fill(max_cost);
        }
    }
}

#[inline(always)]
fn window_impl<const L: usize>(sgm: &mut Sgm, p: &StereoParams, crop: Rect, target: Rect, out: &mut DisparityMap) {
    let nd = p.num_disparities as usize;
    let (cw, ch) = (crop.width(), crop.height());
    let stride = nd + 2;
    let max_cost = p.census.bits() as u8;
    let (p1, p2) = (p.p1 as u8, p.p2 as u8);
    let eight = p.paths == Paths::Eight;

    // Census codes of the window: left rows, and right rows (from x0 − D + 1) reversed so that
    // each pixel's candidates are contiguous. Costs are made from them a row at a time in the
    // downward sweep and kept for the upward one (8 bits per disparity, as the downward path
    // costs are): making them again there took a tenth of a full-frame match.
    let rx0 = crop.x0.saturating_sub(nd - 1);
    let rn = crop.x1 - rx0;
    let s = &mut sgm.scratch;
    s.codes_l.resize(cw * ch, 0);
    s.codes_r.resize(rn * ch, 0);
    for y in 0..ch {
        let ay = crop.y0 + y;
        sgm.left.row(ay, crop.x0, crop.x1, &mut s.codes_l[y * cw..(y + 1) * cw]);
        let r = &mut s.codes_r[y * rn..(y + 1) * rn];
        sgm.right.row(ay, rx0, crop.x1, r);
        r.reverse();
    }
    sgm.cost.resize(cw * ch * nd, 0);
    // What the upward sweep needs of the downward one, per pixel and disparity.
    if eight {
        sgm.sum.resize(cw * ch * nd, 0);
    } else {
        sgm.down.resize(cw * ch * stride, 0);
        sgm.down_min.resize(cw * ch, 0);
    }

    // Path buffers: three rows for each vertical or diagonal direction (TB, TL, TR going down;
    // reused for BT, BL, BR), a row for LR and a pixel pair for RL.
    let dirs = if eight { 3 } else { 1 };
    let row_len = cw * stride;
    sgm.row_bufs.clear();
    sgm.row_bufs.resize((3 * dirs + 1) * row_len + 2 * stride, u8::MAX);
    sgm.row_mins.clear();
    sgm.row_mins.resize(3 * dirs * cw, 0);
    let (rows, pix) = sgm.row_bufs.split_at_mut(3 * dirs * row_len);
    let (lr_row, rest) = pix.split_at_mut(row_len);
    let (mut rl_a, mut rl_b) = rest.split_at_mut(stride);
    let mut row_chunks = rows.chunks_mut(row_len);
    let mut min_chunks = sgm.row_mins.chunks_mut(cw);
    let mut paths: Vec<RowPaths<'_>> = Vec::with_capacity(dirs);
    for _ in 0..dirs {
        let (Some(r0), Some(r1), Some(r2), Some(m0), Some(m1), Some(m2)) = (
            row_chunks.next(),
            row_chunks.next(),
            row_chunks.next(),
            min_chunks.next(),
            min_chunks.next(),
            min_chunks.next(),
        ) else {
            return;
        };
        paths.push(RowPaths { rows: [r0, r1, r2], mins: [m0, m1, m2] });
    }
    let s = &mut sgm.scratch;
    let costs = &mut sgm.cost[..cw * ch * nd];

    // Sweep 1, down. With 4 paths L_TB itself is kept for the whole window (8 bits); with 8,
    // the sum L_TB + L_TL + L_TR (16 bits). Each row's costs are kept for the sweep up.
    for y in 0..ch {
        let cost = &mut costs[y * cw * nd..(y + 1) * cw * nd];
        cost_row::<L>(
            &s.codes_l[y * cw..(y + 1) * cw],
            &s.codes_r[y * rn..(y + 1) * rn],
            crop.x0,
            rx0,
            nd,
            max_cost,
            cost,
        );
        let above = y > 0;
        if !eight {
            let (before, rest) = sgm.down.split_at_mut(y * cw * stride);
            let (before_min, rest_min) = sgm.down_min.split_at_mut(y * cw);
            for x in 0..cw {
                let c = &cost[x * nd..(x + 1) * nd];
                let o = &mut rest[x * stride..(x + 1) * stride];
                rest_min[x] = if above {
                    let i = (y - 1) * cw + x;
                    step::<L>(c, &before[i * stride..(i + 1) * stride], before_min[i], p1, p2, o)
                } else {
                    start::<L>(c, o)
                };
            }
            continue;
        }
        for x in 0..cw {
            let c = &cost[x * nd..(x + 1) * nd];
            paths[0].step::<L>(c, y, x, above.then(|| (y - 1, x)), stride, p1, p2);
            paths[1].step::<L>(c, y, x, (above && x > 0).then(|| (y - 1, x - 1)), stride, p1, p2);
            paths[2].step::<L>(c, y, x, (above && x + 1 < cw).then(|| (y - 1, x + 1)), stride, p1, p2);
            let acc = &mut sgm.sum[(y * cw + x) * nd..][..nd];
            sum3::<L>(acc, paths[0].at(y, x, stride, nd), paths[1].at(y, x, stride, nd), paths[2].at(y, x, stride, nd));
        }
    }

    // Sweep 2, up. Left to right: L_BT (+ L_BL + L_BR) and L_LR. Right to left: L_RL, the total
    // with the downward sum, and straight to the winner-take-all; each finished row to the checks.
    s.total.resize(nd, 0);
    for y in (0..ch).rev() {
        let ay = crop.y0 + y;
        let wanted = (target.y0..target.y1).contains(&ay);
        if !wanted && y < target.y0.saturating_sub(crop.y0) {
            // Rows above the target feed only rows above the target.
            break;
        }
        let cost = &costs[y * cw * nd..(y + 1) * cw * nd];
        let below = y + 1 < ch;
        let mut lr_min = 0u8;
        for x in 0..cw {
            let c = &cost[x * nd..(x + 1) * nd];
            paths[0].step::<L>(c, y, x, below.then_some((y + 1, x)), stride, p1, p2);
            if eight {
                paths[1].step::<L>(c, y, x, (below && x > 0).then(|| (y + 1, x - 1)), stride, p1, p2);
                paths[2].step::<L>(c, y, x, (below && x + 1 < cw).then(|| (y + 1, x + 1)), stride, p1, p2);
            }
            let (done, now) = lr_row.split_at_mut(x * stride);
            let o = &mut now[..stride];
            lr_min = if x == 0 { start::<L>(c, o) } else { step::<L>(c, &done[(x - 1) * stride..], lr_min, p1, p2, o) };
        }
        if !wanted {
            continue;
        }
        s.begin_row(cw, nd);
        let mut rl_min = 0u8;
        for x in (0..cw).rev() {
            let c = &cost[x * nd..(x + 1) * nd];
            rl_min = if x == cw - 1 { start::<L>(c, rl_b) } else { step::<L>(c, rl_a, rl_min, p1, p2, rl_b) };
            let total = &mut s.total[..nd];
            let (lr, rl, bt) = (&lr_row[x * stride + 1..][..nd], &rl_b[1..=nd], paths[0].at(y, x, stride, nd));
            if eight {
                add_into::<L>(total, &sgm.sum[(y * cw + x) * nd..][..nd], bt);
                add_assign::<L>(total, lr);
                add_assign::<L>(total, rl);
                for rp in &paths[1..] {
                    add_assign::<L>(total, rp.at(y, x, stride, nd));
                }
            } else {
                let tb = &sgm.down[(y * cw + x) * stride + 1..][..nd];
                sum4::<L>(total, tb, bt, lr, rl);
            }
            s.select_pixel::<L>(p, crop.x0 + x, x, nd);
            std::mem::swap(&mut rl_a, &mut rl_b);
        }
        s.finish_row(&sgm.left, p, crop, target, ay, out);
    }
}

impl Scratch {
    fn begin_row(&mut self, cw: usize, nd: usize) {
        self.right_cost.clear();
        self.right_cost.resize(cw + nd, u16::MAX);
        self.right_disp.clear();
        self.right_disp.resize(cw + nd, u16::MAX);
        self.best.resize(cw, 0);
        self.disp.resize(cw, 0.0);
    }

    /// Winner-take-all with the uniqueness test and the subpixel parabola for the pixel at crop
    /// column `x` (image column `ax`) from its total costs in `self.total`.
    ///
    /// The right image's winner at x − d is taken over the left pixels whose winner points at
    /// it (as OpenCV's SGBM does): one update per pixel instead of D.
    #[inline(always)]
    fn select_pixel<const L: usize>(&mut self, p: &StereoParams, ax: usize, x: usize, nd: usize) {
        let valid = nd.min(ax + 1);
        let sx = &self.total[..valid];
        let full = valid == nd;
        // Keys (S << 8 | d): one vectorised minimum gives the winner and breaks ties low.
        let best_key = if full {
            let mut best = [u32::MAX; L];
            for (ci, ch) in sx.as_chunks::<L>().0.iter().enumerate() {
                let (ch, d0) = (*ch, (ci * L) as u32);
                for j in 0..L {
                    best[j] = best[j].min((u32::from(ch[j]) << 8) | (d0 + j as u32));
                }
            }
            best.iter().copied().fold(u32::MAX, u32::min)
        } else {
            // Near the left edge only d ≤ x is possible.
            sx.iter().enumerate().map(|(d, &v)| (u32::from(v) << 8) | d as u32).fold(u32::MAX, u32::min)
        };
        let bd = (best_key & 0xFF) as usize;
        let best = (best_key >> 8) as u16;
        // The least cost more than one disparity from the winner: blank the winner and its two
        // neighbours (kept for the parabola), then one vectorised minimum.
        let lo = bd.saturating_sub(1);
        let hi = (bd + 2).min(valid);
        let mut near = [0u16; 3];
        near[..hi - lo].copy_from_slice(&self.total[lo..hi]);
        self.total[lo..hi].fill(u16::MAX);
        let sx = &self.total[..valid];
        let runner_up = if full {
            let mut m = [u16::MAX; L];
            for ch in sx.as_chunks::<L>().0 {
                let ch = *ch;
                for j in 0..L {
                    m[j] = m[j].min(ch[j]);
                }
            }
            m.iter().copied().fold(u16::MAX, u16::min)
        } else {
            sx.iter().copied().fold(u16::MAX, u16::min)
        };
        self.best[x] = best_key;
        let ambiguous = runner_up != u16::MAX && f32::from(runner_up) * (1.0 - p.uniqueness) < f32::from(best);
        // A winner at either end of the searched range may be a minimum cut off by it: the true
        // match can lie beyond.
        if bd == 0 || bd + 1 == valid || ambiguous {
            self.disp[x] = 0.0;
            return;
        }
        let r = x + nd - bd;
        if best < self.right_cost[r] {
            self.right_cost[r] = best;
            self.right_disp[r] = bd as u16;
        }
        self.disp[x] = if p.subpixel {
            // near = S(bd − 1), S(bd), S(bd + 1), since bd ≥ 1 here.
            let (a, b, c) = (f32::from(near[0]), f32::from(near[1]), f32::from(near[2]));
            let denom = a + c - 2.0 * b;
            let off = if denom > 0.0 { ((a - c) / (2.0 * denom)).clamp(-0.5, 0.5) } else { 0.0 };
            bd as f32 + off
        } else {
            bd as f32
        };
    }

    /// Left-right and texture checks for a finished row; writes the target's pixels.
    fn finish_row(
        &mut self,
        left: &Census,
        p: &StereoParams,
        crop: Rect,
        target: Rect,
        ay: usize,
        out: &mut DisparityMap,
    ) {
        let nd = p.num_disparities as usize;
        let cw = crop.width();
        let lo = target.x0.max(crop.x0) - crop.x0;
        let hi = target.x1.min(crop.x1).saturating_sub(crop.x0);
        if lo >= hi {
            return;
        }
        self.texture.resize(cw, 0.0);
        if p.min_texture > 0.0 {
            left.window_std(ay, crop.x0 + lo, crop.x0 + hi, &mut self.texture[lo..hi]);
        }
        // Left of column D − 1 the search is cut short by the image edge: a point nearer than
        // the column allows is not in the right image at all, and whatever matched instead
        // would be made up. Such a pixel is kept only when the row's first fully searched
        // columns show the scene there to be far enough to be seen (on rover ground the
        // disparity changes slowly along a row); with no such evidence it stays invalid, as
        // OpenCV leaves the whole strip.
        let first_full = (nd - 1).saturating_sub(crop.x0);
        let evidence = self.disp.get(first_full..(first_full + 32).min(cw)).unwrap_or_default();
        let edge_limit = evidence
            .iter()
            .copied()
            .filter(|&d| d > 0.0)
            .fold(None, |m: Option<f32>, d| Some(m.map_or(d, |m| m.max(d))))
            .map_or(f32::INFINITY, |d| d + p.lr_max_diff_px as f32);
        let row = out.row_mut(ay);
        for x in lo..hi {
            let d = self.disp[x];
            if d <= 0.0 || (crop.x0 + x + 1 < nd && (crop.x0 + x) as f32 <= edge_limit) {
                continue;
            }
            let bd = (self.best[x] & 0xFF) as usize;
            let rd = self.right_disp[x + nd - bd];
            let lr_ok = rd != u16::MAX && usize::from(rd).abs_diff(bd) <= p.lr_max_diff_px as usize;
            let textured = p.min_texture <= 0.0 || self.texture[x] >= p.min_texture;
            if lr_ok && textured {
                row[crop.x0 + x] = d;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textured plane and a nearer textured square, shifted by known disparities.
    fn pair(w: usize, h: usize, bg_d: usize, fg_d: usize, fg: Rect) -> (Grey8, Grey8) {
        let tex = |x: usize, y: usize, seed: usize| -> u8 {
            let v = (x.wrapping_mul(2_654_435_761) ^ y.wrapping_mul(40503) ^ seed).wrapping_mul(2_246_822_519);
            ((v >> 13) % 200 + 28) as u8
        };
        let in_fg = |x: usize, y: usize| (fg.x0..fg.x1).contains(&x) && (fg.y0..fg.y1).contains(&y);
        let left =
            Grey8::from_fn(
                w,
                h,
                |x, y| {
                    if in_fg(x, y) { tex(x + 1000 - fg_d, y, 7) } else { tex(x + 1000 - bg_d, y, 3) }
                },
            );
        let right = Grey8::from_fn(w, h, |x, y| {
            // The square seen in the right image sits fg_d to the left.
            if in_fg(x + fg_d, y) { tex(x + 1000, y, 7) } else { tex(x + 1000, y, 3) }
        });
        (left, right)
    }

    #[test]
    fn a_window_searched_over_fewer_disparities_gives_the_same_map_when_its_scene_is_within_them() {
        let fg = Rect { x0: 120, y0: 30, x1: 160, y1: 70 };
        let (l, r) = pair(240, 100, 8, 20, fg);
        let p = StereoParams::default(); // 64 disparities
        let win = Window {
            crop: Rect { x0: 90, y0: 10, x1: 200, y1: 90 },
            target: Rect { x0: 110, y0: 25, x1: 170, y1: 75 },
        };
        let mut sgm = Sgm::default();
        let (mut all, mut narrow) = (DisparityMap::new(0, 0), DisparityMap::new(0, 0));
        sgm.windows(&l, &r, &p, &[win], &mut all);
        let stats = sgm.windows_searching(&l, &r, &p, &[win], &[32], &mut narrow);
        assert_eq!(stats.windows, 1);
        let mut valid = 0;
        for y in 25..75 {
            for x in 110..170 {
                assert_eq!(all.get(x, y), narrow.get(x, y), "({x}, {y})");
                valid += usize::from(all.get(x, y).is_some());
            }
        }
        assert!(valid > 2000, "{valid}");
        // A count that is not a multiple of 16, or not fewer, is the full search.
        let mut again = DisparityMap::new(0, 0);
        sgm.windows_searching(&l, &r, &p, &[win], &[40], &mut again);
        assert!((0..100).all(|y| (0..240).all(|x| again.get(x, y) == all.get(x, y))));
    }

    #[test]
    fn integer_shifts_come_back_and_the_occluded_strip_is_invalid() {
        let fg = Rect { x0: 100, y0: 30, x1: 160, y1: 90 };
        let (l, r) = pair(240, 120, 8, 24, fg);
        let mut sgm = Sgm::default();
        let mut out = DisparityMap::new(0, 0);
        for paths in [Paths::Four, Paths::Eight] {
            let p = StereoParams { paths, ..StereoParams::default() };
            sgm.full(&l, &r, &p, &mut out);
            let (mut bg_ok, mut fg_ok, mut wrong) = (0, 0, 0);
            // Away from the left edge (no match there) and the census radius at the borders.
            for y in 4..116 {
                for x in 64..236 {
                    let Some(d) = out.get(x, y) else { continue };
                    // Beyond a census window (4 px) from the square's edges, every match is exact.
                    let inside = (fg.x0 + 6..fg.x1 - 6).contains(&x) && (fg.y0 + 6..fg.y1 - 6).contains(&y);
                    let outside = !(fg.x0 - 24..fg.x1 + 6).contains(&x) || !(fg.y0 - 6..fg.y1 + 6).contains(&y);
                    if inside {
                        if (d - 24.0).abs() <= 0.25 { fg_ok += 1 } else { wrong += 1 }
                    } else if outside {
                        if (d - 8.0).abs() <= 0.25 { bg_ok += 1 } else { wrong += 1 }
                    }
                }
            }
            assert_eq!(wrong, 0, "{paths:?}");
            assert!(fg_ok > 46 * 46, "{paths:?}: {fg_ok}");
            assert!(bg_ok > 12_000, "{paths:?}: {bg_ok}");
            // Left of the square, the background that the square hides in the right image
            // (16 px: the disparity step) must not get a confident wrong answer.
            let mut occl_wrong = 0;
            for y in fg.y0 + 5..fg.y1 - 5 {
                for x in fg.x0 - 14..fg.x0 - 2 {
                    if let Some(d) = out.get(x, y)
                        && (d - 8.0).abs() > 1.0
                    {
                        occl_wrong += 1;
                    }
                }
            }
            assert!(occl_wrong < 20, "{paths:?}: {occl_wrong} occluded pixels with a wrong disparity");
        }
    }

    #[test]
    fn a_textureless_patch_is_invalid_not_guessed() {
        let (mut l, mut r) = pair(200, 100, 10, 10, Rect { x0: 0, y0: 0, x1: 0, y1: 0 });
        let flat = |img: &mut Grey8| {
            *img = Grey8::from_fn(200, 100, |x, y| {
                if (80..140).contains(&x) && (30..70).contains(&y) { 120 } else { img.row(y)[x] }
            });
        };
        flat(&mut l);
        flat(&mut r);
        let mut out = DisparityMap::new(0, 0);
        Sgm::default().full(&l, &r, &StereoParams::default(), &mut out);
        for y in 35..65 {
            for x in 90..130 {
                assert_eq!(out.get(x, y), None, "({x}, {y})");
            }
        }
        assert!(out.get(40, 50).is_some_and(|d| (d - 10.0).abs() < 0.25));
    }

    #[test]
    fn a_window_gives_the_full_frame_answer_inside_its_target() {
        let (l, r) = pair(300, 160, 12, 30, Rect { x0: 150, y0: 50, x1: 220, y1: 110 });
        let p = StereoParams::default();
        let mut sgm = Sgm::default();
        let (mut full, mut part) = (DisparityMap::new(0, 0), DisparityMap::new(0, 0));
        sgm.full(&l, &r, &p, &mut full);
        let target = Rect { x0: 160, y0: 60, x1: 200, y1: 100 };
        let crop = Rect { x0: 136, y0: 36, x1: 224, y1: 124 };
        let stats = sgm.windows(&l, &r, &p, &[Window { crop, target }], &mut part);
        assert_eq!(stats.matched_px, crop.area());
        let (mut same, mut n) = (0, 0);
        for y in 0..160 {
            for x in 0..300 {
                let inside = (target.x0..target.x1).contains(&x) && (target.y0..target.y1).contains(&y);
                if !inside {
                    assert_eq!(part.get(x, y), None);
                    continue;
                }
                n += 1;
                if let (Some(a), Some(b)) = (full.get(x, y), part.get(x, y))
                    && (a - b).abs() < 0.01
                {
                    same += 1;
                }
            }
        }
        assert!(same as f64 > 0.97 * n as f64, "{same} of {n}");
    }

    #[test]
    fn every_kernel_build_gives_the_same_map() {
        let (l, r) = pair(300, 120, 12, 30, Rect { x0: 150, y0: 30, x1: 220, y1: 90 });
        for paths in [Paths::Four, Paths::Eight] {
            for nd in [48, 64] {
                let p = StereoParams { paths, num_disparities: nd, ..StereoParams::default() };
                let mut maps = Vec::new();
                for kernel in [Kernel::Baseline, Kernel::Avx2, Kernel::Avx512] {
                    let mut sgm = Sgm { kernel, ..Sgm::default() };
                    let mut out = DisparityMap::default();
                    sgm.full(&l, &r, &p, &mut out);
                    maps.push(out);
                }
                assert!(maps[0].density() > 0.5, "{paths:?} {nd}");
                assert_eq!(maps[0], maps[1], "{paths:?} {nd}: AVX2");
                assert_eq!(maps[0], maps[2], "{paths:?} {nd}: AVX-512");
            }
        }
    }

    #[test]
    fn parameters_out_of_range_are_named() {
        let bad = |f: fn(&mut StereoParams)| {
            let mut p = StereoParams::default();
            f(&mut p);
            p.validate().unwrap_err().0
        };
        assert_eq!(bad(|p| p.num_disparities = 60), "num_disparities");
        assert_eq!(bad(|p| p.num_disparities = 0), "num_disparities");
        assert_eq!(bad(|p| p.p1 = 200), "p1");
        assert_eq!(bad(|p| p.p2 = 240), "p2");
        assert_eq!(bad(|p| p.uniqueness = f32::NAN), "uniqueness");
        assert_eq!(bad(|p| p.census = CensusWindow { width: 2, height: 2 }), "census");
        assert_eq!(StereoParams::default().validate(), Ok(()));
    }
}
