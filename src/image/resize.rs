//! Area-averaging downsampling (OpenCV `INTER_AREA`) and bilinear upsampling (`INTER_LINEAR`,
//! pixel centres at integer coordinates plus one half), both separable and allocation-free once
//! warmed up.

use super::Plane;

/// The working size for a requested width with the aspect ratio kept: `round(h * w' / w)`, at
/// least one row.
#[must_use]
pub fn working_size(width: usize, height: usize, work_width: usize) -> (usize, usize) {
    if work_width >= width || width == 0 {
        return (width, height);
    }
    let h = ((height as f64) * (work_width as f64) / (width as f64)).round() as usize;
    (work_width.max(1), h.max(1))
}

/// One output sample of an area filter: the first input index and the weights from there on.
#[derive(Clone, Debug, Default)]
struct Taps {
    start: Vec<usize>,
    len: Vec<usize>,
    weights: Vec<f32>,
    offsets: Vec<usize>,
    /// The longest tap list, and every list padded to it (zero weights), with starts moved left
    /// where needed so each window stays inside the input: a fixed-length inner loop.
    max_len: usize,
    padded: Vec<f32>,
    padded_start: Vec<usize>,
}

impl Taps {
    /// Box-coverage weights for mapping `n_in` samples to `n_out <= n_in` samples.
    fn area(n_in: usize, n_out: usize) -> Self {
        let mut t = Taps::default();
        let scale = n_in as f64 / n_out as f64;
        for o in 0..n_out {
            let lo = o as f64 * scale;
            let hi = ((o + 1) as f64 * scale).min(n_in as f64);
            let first = lo.floor() as usize;
            let last = (hi.ceil() as usize).min(n_in).max(first + 1);
            t.start.push(first);
            t.offsets.push(t.weights.len());
            t.len.push(last - first);
            for i in first..last {
                let cover = (hi.min((i + 1) as f64) - lo.max(i as f64)).max(0.0);
                t.weights.push((cover / scale) as f32);
            }
        }
        t.max_len = t.len.iter().copied().max().unwrap_or(1);
        for o in 0..n_out {
            let start = t.start[o].min(n_in.saturating_sub(t.max_len));
            let lead = t.start[o] - start;
            t.padded_start.push(start);
            let mut wts = vec![0.0f32; t.max_len];
            wts[lead..lead + t.len[o]].copy_from_slice(t.weights(o));
            t.padded.extend(wts);
        }
        t
    }

    fn weights(&self, o: usize) -> &[f32] {
        &self.weights[self.offsets[o]..self.offsets[o] + self.len[o]]
    }
}

/// A reusable area-averaging resampler from `src` size to a smaller `dst` size.
///
/// Rows are fed one at a time through [`AreaResizer::push_row`], so a caller can compute a
/// derived channel (grey, colour opponency) row by row and never store it at full size. Each
/// row is first added, weighted, into the output rows it covers (a pass along x that
/// vectorises); the short horizontal reduction runs once per output row at the end.
#[derive(Clone, Debug, Default)]
pub struct AreaResizer {
    src: (usize, usize),
    dst: (usize, usize),
    h: Taps,
    /// For each source row, the (output row, weight) pairs it contributes to.
    v_by_src: Vec<Vec<(usize, f32)>>,
}

impl AreaResizer {
    /// A resampler from `src_w` x `src_h` to `dst_w` x `dst_h` (each no larger than the source).
    #[must_use]
    pub fn new(src_w: usize, src_h: usize, dst_w: usize, dst_h: usize) -> Self {
        let dst_w = dst_w.clamp(1, src_w.max(1));
        let dst_h = dst_h.clamp(1, src_h.max(1));
        let v = Taps::area(src_h, dst_h);
        let mut v_by_src = vec![Vec::new(); src_h];
        for o in 0..dst_h {
            for (k, &w) in v.weights(o).iter().enumerate() {
                if w > 0.0 {
                    v_by_src[v.start[o] + k].push((o, w));
                }
            }
        }
        Self { src: (src_w, src_h), dst: (dst_w, dst_h), h: Taps::area(src_w, dst_w), v_by_src }
    }

    /// True when this resampler maps `src` to `dst`.
    #[must_use]
    pub fn fits(&self, src: (usize, usize), dst: (usize, usize)) -> bool {
        self.src == src && self.dst == dst
    }

    /// Output size.
    #[must_use]
    pub fn dst_size(&self) -> (usize, usize) {
        self.dst
    }

    /// Clears `acc`, which collects the vertically reduced rows (`src_w` x `dst_h`).
    pub fn begin(&self, acc: &mut Plane) {
        acc.reshape(self.src.0, self.dst.1);
        acc.data_mut().fill(0.0);
    }

    /// Adds the grey level r + g + b (0..765) of source row `y` of an 8-bit image into the
    /// output rows it covers: rows that lie wholly inside one output row are summed as 16-bit
    /// integers in `int_acc` (eight lanes per instruction instead of four), the rest as `f32`.
    /// [`AreaResizer::fold_int`] then adds the integer sums into `acc`.
    pub fn push_grey_bytes(&self, y: usize, rgb: [&[u8]; 3], acc: &mut Plane, int_acc: &mut Vec<u16>) {
        let w = self.src.0;
        let whole = 1.0 / (self.src.1 as f64 / self.dst.1 as f64);
        int_acc.resize(w * self.dst.1, 0);
        let [r, g, b] = rgb;
        match self.v_by_src[y].as_slice() {
            &[(o, wt)] if self.int_rows_fit() && (f64::from(wt) - whole).abs() < 1e-6 => {
                let row = &mut int_acc[o * w..(o + 1) * w];
                for (((a, &r), &g), &b) in row.iter_mut().zip(r).zip(g).zip(b) {
                    *a += u16::from(r) + u16::from(g) + u16::from(b);
                }
            }
            contributions => {
                for &(o, wt) in contributions {
                    let k = wt / 765.0;
                    for (((a, &r), &g), &b) in acc.row_mut(o).iter_mut().zip(r).zip(g).zip(b) {
                        *a += k * f32::from(u16::from(r) + u16::from(g) + u16::from(b));
                    }
                }
            }
        }
    }

    /// True when the most source rows one output row can hold, times 765, fits in 16 bits.
    fn int_rows_fit(&self) -> bool {
        (self.src.1 as f64 / self.dst.1 as f64).ceil() * 765.0 <= f64::from(u16::MAX)
    }

    /// Adds the integer sums of [`AreaResizer::push_grey_bytes`] into `acc`, scaled to the
    /// mean of r, g, b in [0, 1], and clears them.
    pub fn fold_int(&self, int_acc: &mut [u16], acc: &mut Plane) {
        let whole = (1.0 / (self.src.1 as f64 / self.dst.1 as f64) / 765.0) as f32;
        for (a, i) in acc.data_mut().iter_mut().zip(int_acc.iter_mut()) {
            *a += whole * f32::from(*i);
            *i = 0;
        }
    }

    /// Adds source row `y` into the output rows it covers.
    pub fn push_row(&self, y: usize, row: &[f32], acc: &mut Plane) {
        for &(o, w) in &self.v_by_src[y] {
            for (a, &v) in acc.row_mut(o).iter_mut().zip(row) {
                *a += w * v;
            }
        }
    }

    /// Reduces `acc` horizontally into `dst`.
    pub fn finish(&self, acc: &Plane, dst: &mut Plane) {
        let (dw, dh) = self.dst;
        dst.reshape(dw, dh);
        if dw == self.src.0 {
            dst.data_mut().copy_from_slice(acc.data());
            return;
        }
        match self.h.max_len {
            1 => self.finish_fixed::<1>(acc, dst),
            2 => self.finish_fixed::<2>(acc, dst),
            3 => self.finish_fixed::<3>(acc, dst),
            4 => self.finish_fixed::<4>(acc, dst),
            5 => self.finish_fixed::<5>(acc, dst),
            6 => self.finish_fixed::<6>(acc, dst),
            7 => self.finish_fixed::<7>(acc, dst),
            8 => self.finish_fixed::<8>(acc, dst),
            k => {
                for o in 0..dh {
                    let row = acc.row(o);
                    let taps = self.h.padded_start.iter().zip(self.h.padded.chunks_exact(k));
                    for (d, (&s, w)) in dst.row_mut(o).iter_mut().zip(taps) {
                        *d = row[s..s + k].iter().zip(w).map(|(a, b)| a * b).sum();
                    }
                }
            }
        }
    }

    /// The horizontal reduction with the tap count known at compile time.
    fn finish_fixed<const K: usize>(&self, acc: &Plane, dst: &mut Plane) {
        for o in 0..self.dst.1 {
            let row = acc.row(o);
            let taps = self.h.padded_start.iter().zip(self.h.padded.chunks_exact(K));
            for (d, (&s, w)) in dst.row_mut(o).iter_mut().zip(taps) {
                let win = &row[s..s + K];
                let mut sum = 0.0;
                for k in 0..K {
                    sum += win[k] * w[k];
                }
                *d = sum;
            }
        }
    }

    /// Resamples a whole plane.
    pub fn resize(&self, src: &Plane, acc: &mut Plane, dst: &mut Plane) {
        self.begin(acc);
        for y in 0..src.height() {
            self.push_row(y, src.row(y), acc);
        }
        self.finish(acc, dst);
    }
}

/// `out = p + (q − p) · f` pixel by pixel: the blend of two expanded rows.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub fn lerp_rows(out: &mut [f32], p: &[f32], q: &[f32], f: f32) {
    for ((d, &p), &q) in out.iter_mut().zip(p).zip(q) {
        *d = p + (q - p) * f;
    }
}

/// The column runs of [`BilinearResizer`] between its first and its last when they are all four
/// columns long, with the same four weights, each from the source pair after the last's: a
/// fourfold upsampling's runs between its two edges.
#[derive(Clone, Copy, Debug, PartialEq)]
struct FourfoldRuns {
    /// How many there are (from the second run on).
    count: usize,
    /// The first run's first output column and first source column.
    out_start: usize,
    src_start: usize,
    /// The weights of the second source column in every run.
    weights: [f32; 4],
}

impl FourfoldRuns {
    /// The stretch of `runs` between the first and the last, when it is one.
    fn find(runs: &[(usize, usize)], x0: &[usize], x1: &[usize], fx: &[f32]) -> Option<Self> {
        let inner = runs.get(1..runs.len().checked_sub(1)?)?;
        let &(out_start, _) = inner.first()?;
        let weights: [f32; 4] = fx.get(out_start..out_start + 4)?.try_into().ok()?;
        let src_start = x0[out_start];
        let regular = inner.iter().enumerate().all(|(k, &(s, e))| {
            e == s + 4
                && s == out_start + 4 * k
                && x0[s] == src_start + k
                && x1[s] == x0[s] + 1
                && fx[s..e].iter().zip(&weights).all(|(a, b)| a.to_bits() == b.to_bits())
        });
        regular.then_some(Self { count: inner.len(), out_start, src_start, weights })
    }
}

/// Each row of `src` expanded to `out`'s width: by `runs` of output columns that share a source
/// pair when there are few of them (upsampling), else column by column; `(x0, x1, fx)` are each
/// output column's two source columns and the weight of the second. A [`FourfoldRuns`] stretch
/// is written four columns at a time (the same arithmetic, `a + (b − a) · f`).
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn expand_rows(
    src: &Plane,
    runs: Option<&[(usize, usize)]>,
    fourfold: Option<FourfoldRuns>,
    (x0, x1, fx): (&[usize], &[usize], &[f32]),
    out: &mut [f32],
) {
    let dw = fx.len();
    for y in 0..src.height() {
        let row = src.row(y);
        let out = &mut out[y * dw..(y + 1) * dw];
        if let Some(runs) = runs {
            let run = |out: &mut [f32], start: usize, end: usize| {
                let (a, b) = (row[x0[start]], row[x1[start]]);
                let d = b - a;
                for (o, &f) in out[start..end].iter_mut().zip(&fx[start..end]) {
                    *o = a + d * f;
                }
            };
            let Some(r) = fourfold else {
                for &(start, end) in runs {
                    run(out, start, end);
                }
                continue;
            };
            for &(start, end) in &runs[..1] {
                run(out, start, end);
            }
            let block = &mut out[r.out_start..r.out_start + 4 * r.count];
            let pairs = &row[r.src_start..=r.src_start + r.count];
            for (o, p) in block.chunks_exact_mut(4).zip(pairs.windows(2)) {
                let (a, d) = (p[0], p[1] - p[0]);
                for j in 0..4 {
                    o[j] = a + d * r.weights[j];
                }
            }
            for &(start, end) in &runs[1 + r.count..] {
                run(out, start, end);
            }
        } else {
            for (o, d) in out.iter_mut().enumerate() {
                let (a, b, f) = (row[x0[o]], row[x1[o]], fx[o]);
                *d = a + (b - a) * f;
            }
        }
    }
}

/// A reusable bilinear resampler (half-pixel centres, edge samples clamped).
#[derive(Clone, Debug, Default)]
pub struct BilinearResizer {
    src: (usize, usize),
    dst: (usize, usize),
    x0: Vec<usize>,
    x1: Vec<usize>,
    fx: Vec<f32>,
    y0: Vec<usize>,
    y1: Vec<usize>,
    fy: Vec<f32>,
    /// Ranges of output columns with the same source pair.
    x_runs: Vec<(usize, usize)>,
    /// Where those ranges are a fourfold upsampling's.
    fourfold: Option<FourfoldRuns>,
    /// Each source row expanded to the output width.
    expanded: Vec<f32>,
}

fn bilinear_axis(n_in: usize, n_out: usize) -> (Vec<usize>, Vec<usize>, Vec<f32>) {
    let scale = n_in as f64 / n_out as f64;
    let last = n_in.saturating_sub(1);
    let mut i0 = Vec::with_capacity(n_out);
    let mut i1 = Vec::with_capacity(n_out);
    let mut f = Vec::with_capacity(n_out);
    for o in 0..n_out {
        let s = ((o as f64 + 0.5) * scale - 0.5).clamp(0.0, last as f64);
        let a = (s.floor() as usize).min(last);
        i0.push(a);
        i1.push((a + 1).min(last));
        f.push((s - a as f64) as f32);
    }
    (i0, i1, f)
}

impl BilinearResizer {
    /// A resampler from `src_w` x `src_h` to `dst_w` x `dst_h`.
    #[must_use]
    pub fn new(src_w: usize, src_h: usize, dst_w: usize, dst_h: usize) -> Self {
        let (x0, x1, fx) = bilinear_axis(src_w, dst_w);
        let (y0, y1, fy) = bilinear_axis(src_h, dst_h);
        let mut x_runs = Vec::new();
        let mut start = 0;
        for o in 1..=dst_w {
            if o == dst_w || x0[o] != x0[start] || x1[o] != x1[start] {
                x_runs.push((start, o));
                start = o;
            }
        }
        let fourfold = FourfoldRuns::find(&x_runs, &x0, &x1, &fx);
        Self {
            src: (src_w, src_h),
            dst: (dst_w, dst_h),
            x0,
            x1,
            fx,
            y0,
            y1,
            fy,
            x_runs,
            fourfold,
            expanded: Vec::new(),
        }
    }

    /// True when this resampler maps `src` to `dst`.
    #[must_use]
    pub fn fits(&self, src: (usize, usize), dst: (usize, usize)) -> bool {
        self.src == src && self.dst == dst
    }

    /// The first half of [`BilinearResizer::resize`]: every row of `src` expanded to the output
    /// width, into `out` (`src.height()` rows of `dst_w`). Output row `o` is then
    /// `ra + (rb − ra) · f` of the expanded rows `(a, b, f) =` [`BilinearResizer::row_source`]`(o)`,
    /// the same arithmetic as `resize`, so a caller can blend rows as it reads them instead of
    /// writing the whole output.
    pub fn expand_rows(&self, src: &Plane, out: &mut Vec<f32>) {
        let dw = self.dst.0;
        out.resize(dw * src.height(), 0.0);
        let runs = (self.x_runs.len() * 4 <= dw).then_some(&self.x_runs[..]);
        expand_rows(src, runs, self.fourfold.filter(|_| runs.is_some()), (&self.x0, &self.x1, &self.fx), out);
    }

    /// The two expanded source rows output row `o` blends, and the weight of the second.
    #[must_use]
    pub fn row_source(&self, o: usize) -> (usize, usize, f32) {
        (self.y0[o], self.y1[o], self.fy[o])
    }

    /// Resamples `src` into `dst`.
    pub fn resize(&mut self, src: &Plane, dst: &mut Plane) {
        let (dw, dh) = self.dst;
        dst.reshape(dw, dh);
        if (src.width(), src.height()) == (dw, dh) {
            dst.data_mut().copy_from_slice(src.data());
            return;
        }
        // Expand every source row to the output width once; each output row is then a
        // vectorisable blend of two expanded rows.
        let mut expanded = std::mem::take(&mut self.expanded);
        self.expand_rows(src, &mut expanded);
        self.expanded = expanded;
        for o in 0..dh {
            let (a, b, f) = (self.y0[o], self.y1[o], self.fy[o]);
            lerp_rows(dst.row_mut(o), &self.expanded[a * dw..(a + 1) * dw], &self.expanded[b * dw..(b + 1) * dw], f);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn working_size_keeps_aspect_ratio() {
        assert_eq!(working_size(640, 480, 64), (64, 48));
        assert_eq!(working_size(560, 500, 64), (64, 57));
        assert_eq!(working_size(640, 480, 640), (640, 480));
        assert_eq!(working_size(10000, 1, 64), (64, 1));
    }

    #[test]
    fn area_resize_averages_exact_blocks() {
        let src = Plane::from_fn(4, 2, |x, _| x as f32);
        let r = AreaResizer::new(4, 2, 2, 1);
        let (mut tmp, mut dst) = (Plane::default(), Plane::default());
        r.resize(&src, &mut tmp, &mut dst);
        assert_eq!(dst.data(), &[0.5, 2.5]);
    }

    #[test]
    fn area_resize_preserves_the_mean_for_fractional_factors() {
        let src = Plane::from_fn(7, 5, |x, y| (x * 3 + y * 5) as f32 % 4.0);
        let r = AreaResizer::new(7, 5, 3, 2);
        let (mut tmp, mut dst) = (Plane::default(), Plane::default());
        r.resize(&src, &mut tmp, &mut dst);
        let mean_src: f32 = src.data().iter().sum::<f32>() / 35.0;
        let mean_dst: f32 = dst.data().iter().sum::<f32>() / 6.0;
        assert!((mean_src - mean_dst).abs() < 1e-5, "{mean_src} vs {mean_dst}");
    }

    #[test]
    fn expanded_rows_are_each_column_blended_from_its_pair_to_the_bit() {
        // Fourfold (the four-at-a-time stretch), near-fourfold and other factors, and downsampling.
        for (sw, dw) in [(160usize, 640usize), (256, 1024), (5, 20), (2, 8), (7, 27), (40, 121), (33, 11)] {
            let src = Plane::from_fn(sw, 3, |x, y| ((x * 37 + y * 11) % 23) as f32 / 7.0 - 1.1);
            let r = BilinearResizer::new(sw, 3, dw, 5);
            if sw * 4 == dw && sw >= 4 {
                assert!(r.fourfold.is_some(), "{sw} -> {dw} is a fourfold upsampling");
            }
            let mut out = Vec::new();
            r.expand_rows(&src, &mut out);
            for y in 0..3 {
                for o in 0..dw {
                    let (a, b) = (src.row(y)[r.x0[o]], src.row(y)[r.x1[o]]);
                    let want = a + (b - a) * r.fx[o];
                    assert_eq!(out[y * dw + o].to_bits(), want.to_bits(), "{sw} -> {dw}, row {y}, column {o}");
                }
            }
        }
    }

    #[test]
    fn bilinear_upsampling_of_a_ramp_stays_a_ramp_inside() {
        let src = Plane::from_fn(2, 1, |x, _| x as f32);
        let mut r = BilinearResizer::new(2, 1, 4, 1);
        let mut dst = Plane::default();
        r.resize(&src, &mut dst);
        assert_eq!(dst.data(), &[0.0, 0.25, 0.75, 1.0]);
    }
}
