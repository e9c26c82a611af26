//! Rocks, not groups: candidates with full-resolution extents, one per rock.
//!
//! The saliency map says where to look, but at Itti's scale 4 (a 40×30 grid for a 640×480
//! frame) one blob covers a cluster of rocks and its box is the cluster's. This stage works on
//! the full-resolution image instead:
//!
//! 1. **Local contrast.** Each channel is smoothed lightly and compared with its background: a
//!    Gaussian of `background_sigma` × the image width, computed at a quarter of the resolution
//!    and, in a second pass, with the first pass's candidates left out (normalised convolution),
//!    so a large rock does not pull its own background towards it. The residual is divided by
//!    the local spread of the residuals (the texture of the sand around it), which makes the
//!    threshold adapt: rippled or tracked sand needs more contrast than smooth sand. The contrast
//!    `z` is the root-mean-square of the three channels' normalised residuals.
//! 2. **Hysteresis.** Pixels with `z ≥ grow_z` that are 8-connected to a pixel with
//!    `z ≥ seed_z`; small holes (a rock's lit top, as bright as the sand) are filled.
//! 3. **Instance separation.** Each region is split by a watershed of its distance transform:
//!    two basins stay apart where the saddle between them lies deeper than `split_depth` of the
//!    lower peak (the dynamics criterion), so two touching rocks give two candidates and one
//!    elongated rock stays one. With `shadow_cut`, a dark basin that tapers away from a wide end
//!    (a rock backlit or lit from the side, run into its cast shadow) keeps its wide end, about
//!    as long as it is wide (`cut_shadow_tails`), unless it lies along the frame's bottom edge
//!    (the top of a rock leaving the view, whose taper is the edge's doing). With `sign_split`,
//!    a basin with both strongly lit and strongly dark parts is first cut into its lit and its
//!    dark pixels (`split_by_sign`), for the join to share them out. With `shade_join`, a lit
//!    basin then claims the shaded face beyond its terminator (a low sun splits a rock into a
//!    bright and a dark half), and the rest of that dark region, the rock's cast shadow, is
//!    dropped; with `shade_band` it also crosses a rounded rock's smooth terminator, the band of
//!    its region the edge trim left out, and with `shade_side` it claims only on the side it
//!    darkens towards.
//! 4. **Candidates.** Each piece gets its box, area, outline (the convex hull of its pixels) and
//!    the features the candidate score reads (see [`super::score::FEATURE_NAMES`]); two of them
//!    read the frame's sun side, which the other candidates' shading sets.
//!
//! The split contrast regions (steps 2-3) are kept between calls on the same maps: a saliency
//! weight or threshold change redoes only the salient regions and step 4.
//!
//! The regions of step 2 may instead be the saliency binary map's, split the same way
//! ([`RegionSource`]): alone, after the contrast regions (`Both`: the salient regions the
//! contrast covers less than half of), before them (`SaliencyFirst`: the contrast regions the
//! salient ones cover less than half of, the small rocks; what `mars_mastcam.ron` uses), or the
//! regions that stand above the ground.

use serde::{Deserialize, Serialize};

use super::BinaryMap;
use crate::image::resize::{BilinearResizer, lerp_rows};
use crate::image::{GaussianBlur, Plane, RgbPlanes, RgbSource};
use crate::preprocess::Mask;

/// What the candidates' regions are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum RegionSource {
    /// Hysteresis regions of the full-resolution contrast, trimmed at `edge_share` of their
    /// peak: boundaries from the rock itself.
    Contrast,
    /// The saliency binary map, split into one region per rock: the paper's regions, separated.
    Saliency,
    /// Both: the contrast regions, and the split saliency regions that the contrast regions
    /// cover less than half of (large, textured rocks that contrast breaks up).
    Both,
    /// Both, the other way round: the split saliency regions (whole rocks, the saliency map's
    /// outlines), and the contrast regions that they cover less than half of (rocks too small
    /// for the saliency map's coarse scales).
    SaliencyFirst,
    /// Only the regions that stand above the ground (the ground stage's height map, seeded at
    /// `seed_height_m`): geometry alone.
    Height,
}

/// The ground stage's height map, as the instance stage reads it: regions standing higher than
/// `seed_m` (grown over pixels higher than `grow_m`) become candidates of their own where the
/// other regions do not cover them, and every candidate gets its height features.
#[derive(Clone, Copy, Debug)]
pub struct HeightRegions<'a> {
    /// Height above the ground per pixel (m; NaN unknown), full resolution.
    pub map: &'a Plane,
    /// Seed height (m; 0: the map gives features only, no regions).
    pub seed_m: f32,
    /// Growth height (m).
    pub grow_m: f32,
}

/// Where candidates may come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SearchRegion {
    /// Only regions that touch the saliency binary map: the paper's "where to look".
    Salient,
    /// Anywhere outside the masks; saliency is then one of the score's features.
    Everywhere,
}

/// Parameters of the instance stage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InstanceParams {
    /// Run the stage: hazards come from its candidates instead of the saliency blobs.
    pub enabled: bool,
    /// What the candidates' regions are.
    pub regions: RegionSource,
    /// Where candidates may come from.
    pub search: SearchRegion,
    /// Gaussian sigma of the background, as a fraction of the image width.
    pub background_sigma: f32,
    /// Gaussian sigma of the light smoothing before contrast (px).
    pub smooth_px: f32,
    /// Contrast a region must reach somewhere (in local standard deviations).
    pub seed_z: f32,
    /// Contrast a pixel needs to join a region.
    pub grow_z: f32,
    /// A region's boundary: pixels with at least this share of the region's peak contrast
    /// (0.5: the half-contrast contour).
    pub edge_share: f32,
    /// Two basins of a region stay apart where the saddle between them is lower than their
    /// peaks by this share of the lower peak (0 splits at every maximum, 1 never splits).
    pub split_depth: f32,
    /// The shaded side joined to its lit side (0: off). Under a low sun a rock's lit face and
    /// its shaded face are two regions of opposite sign with the terminator, as bright as the
    /// sand, between them, and the lit one alone is half the rock. Each bright region claims the
    /// dark pixels it reaches across a gap of a few pixels, up to this many times its own
    /// thickness (twice its largest inscribed radius) beyond the terminator: the shaded face;
    /// the rest of that dark region, the cast shadow beyond the rock, is dropped.
    pub shade_join: f32,
    /// The signed contrast a bright region must reach to claim a shaded side: a face turned to
    /// a low sun stands out by several local deviations, a brighter patch of sand beside a dark
    /// rock by little more than `seed_z`.
    pub shade_lit_z: f32,
    /// The terminator band a lit face may cross to its shaded face, up to this many times its
    /// thickness (0: only a gap of a few pixels). On a rounded rock under a low sun the shading
    /// runs smoothly from the lit face through the sand's brightness to the shaded face: the
    /// band between stands out a little (one hysteresis region holds both faces) but less than
    /// `edge_share` of the region's peak, so the trim cuts the rock in two with a band wider
    /// than the gap between them. The band is the region's pixels the trim left out.
    pub shade_band: f32,
    /// A lit face claims only what lies on the side it darkens towards (beyond its centroid,
    /// away from its brightest part): its shaded face, not the cast shadow of a neighbour that
    /// reaches its sunlit side.
    pub shade_side: bool,
    /// A region with both a strongly lit and a strongly dark part (at least this share of its
    /// pixels at `shade_lit_z` or more, and as many at −`shade_lit_z` or less) is cut into its
    /// lit and its dark pixels before the shade join, which then gives each dark part to the
    /// lit face nearest it (0: off). Under a low sun a rock's lit face grows into the cast
    /// shadow it borders and on into whatever that shadow touches: the flank of a smaller rock
    /// standing in it, which the smaller rock then lacks.
    pub sign_split: f32,
    /// A dark candidate shaped like a rock and its cast shadow (elongated, wide at one end and
    /// tapering to the other) keeps its wide end only, this many times its greatest width long
    /// along its axis (0: off). A rock backlit or lit from the side runs into its own shadow as
    /// one dark region whose box is three to five times the rock's. A region lying along the
    /// frame's bottom edge and touching it is left whole: the edge cuts it across its width.
    pub shadow_cut: f32,
    /// Candidates with fewer pixels are dropped.
    pub min_area_px: u32,
    /// Candidates covering more than this share of the image are dropped (ground, sky).
    pub max_area_frac: f32,
    /// Candidates reaching the frame's top, left and right edges are dropped: the sky, the
    /// horizon band or a seam along the top of the frame, never one rock (a rock in view has
    /// ground or sky beside it). For a camera that may see the horizon without a ground stage to
    /// exclude it (`presets/default.ron`).
    pub drop_top_band: bool,
    /// Candidates whose score is below this are not hazards (`low_score`).
    pub min_score: f32,
    /// The learned candidate score; `None` keeps every candidate within the area limits.
    pub score: Option<super::score::ScoreModel>,
}

impl Default for InstanceParams {
    fn default() -> Self {
        Self {
            enabled: false,
            regions: RegionSource::Contrast,
            search: SearchRegion::Everywhere,
            background_sigma: 0.1,
            smooth_px: 1.0,
            seed_z: 3.0,
            grow_z: 1.5,
            edge_share: 0.3,
            split_depth: 0.5,
            shade_join: 0.0,
            shade_lit_z: 5.0,
            shade_band: 0.0,
            shade_side: false,
            sign_split: 0.0,
            shadow_cut: 0.0,
            min_area_px: 30,
            max_area_frac: 0.1,
            drop_top_band: false,
            min_score: 0.5,
            score: None,
        }
    }
}

impl InstanceParams {
    /// Checks the values; the error names the key.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        let unit = |key: &'static str, v: f32, lo: f32, hi: f32| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err((key, format!("{key} must be in [{lo}, {hi}], got {v}")))
            }
        };
        unit("background_sigma", self.background_sigma, 0.005, 0.5)?;
        unit("smooth_px", self.smooth_px, 0.0, 8.0)?;
        unit("seed_z", self.seed_z, 0.0, 100.0)?;
        unit("grow_z", self.grow_z, 0.0, 100.0)?;
        unit("split_depth", self.split_depth, 0.0, 1.0)?;
        unit("edge_share", self.edge_share, 0.0, 1.0)?;
        unit("shade_join", self.shade_join, 0.0, 4.0)?;
        unit("shade_lit_z", self.shade_lit_z, 0.0, 100.0)?;
        unit("shade_band", self.shade_band, 0.0, 4.0)?;
        unit("sign_split", self.sign_split, 0.0, 0.5)?;
        unit("shadow_cut", self.shadow_cut, 0.0, 4.0)?;
        unit("max_area_frac", self.max_area_frac, 0.0, 1.0)?;
        unit("min_score", self.min_score, 0.0, 1.0)?;
        if self.grow_z > self.seed_z {
            return Err((
                "grow_z",
                format!("grow_z ({}) is above seed_z ({}): no pixel could grow a region", self.grow_z, self.seed_z),
            ));
        }
        if let Some(m) = &self.score {
            m.validate().map_err(|msg| ("score", msg))?;
        }
        Ok(())
    }
}

/// One candidate rock at full resolution.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Bounding box (x, y, w, h) of its pixels.
    pub bbox: [u32; 4],
    /// Pixel count.
    pub area_px: u32,
    /// Mean position of its pixels.
    pub centroid_px: [f32; 2],
    /// Mean saliency over its pixels.
    pub saliency: f32,
    /// Its outline: the convex hull of its pixels, pixel centres at integer coordinates.
    pub outline: Vec<[u32; 2]>,
    /// The score features, in the order of [`super::score::FEATURE_NAMES`].
    pub features: Vec<f32>,
}

/// The stage's full-resolution maps, kept in `FrameResult` for previews and re-entry.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InstanceMaps {
    /// Local contrast `z` (local standard deviations).
    pub contrast: Plane,
    /// Signed contrast: the mean of the channels' normalised residuals (negative: darker).
    pub signed: Plane,
    /// Chroma contrast: |red residual − blue residual| in local standard deviations.
    pub chroma: Plane,
}

/// Computes the contrast maps and candidates; keeps its buffers between frames.
#[derive(Clone, Debug, Default)]
pub struct InstanceFinder {
    blur: GaussianBlur,
    smooth: RgbPlanes,
    small: Plane,
    small_w: Plane,
    small_sq: Plane,
    /// Background and spread per channel on the coarse grid, each row expanded to the frame's
    /// width ([`BilinearResizer::expand_rows`]); `combine` blends the rows as it reads them.
    background: [Vec<f32>; 3],
    spread: [Vec<f32>; 3],
    up: Option<BilinearResizer>,
    weights: Vec<f32>,
    join: JoinScratch,
    /// The split contrast regions of the last call of [`Self::candidates`], for the next one on
    /// the same maps (a saliency change redoes the rest only); [`Self::contrast`] drops them.
    contrast_regions: Option<(ContrastKey, Vec<u32>)>,
    /// The salient regions' split for the next call of [`Self::candidates`], made beside the
    /// contrast maps ([`Self::offer_salient_split`]); taken (or dropped) by that call.
    salient_split: Option<Vec<u32>>,
}

/// The shade join's per-pixel tables, kept between frames (a frame's worth of ids, owners and
/// distances would otherwise be allocated and zeroed on every call).
#[derive(Clone, Debug, Default)]
struct JoinScratch {
    /// Basin label to dense id for the shadow cut and the shade join: all `u32::MAX` between
    /// calls ...
    slot: Vec<u32>,
    /// ... when this is true (false before the first call, and if a call was cut short).
    slot_clean: bool,
    /// `gather`'s table from basin label to accumulator: all `u32::MAX` between calls.
    gather_slot: Vec<u32>,
    /// `gather_slot` is all `u32::MAX` (false before the first call, and if a call was cut short).
    gather_clean: bool,
    owner: Vec<u32>,
    d: Vec<u8>,
    /// The terminator band pixels crossed on the way (with `shade_band`).
    t: Vec<u8>,
    queue: std::collections::VecDeque<u32>,
    claimed: Vec<u32>,
}

/// Residual spread floor: 1/255, the quantisation of an 8-bit image, so flat synthetic sand does
/// not turn its last bit of noise into contrast.
const SPREAD_FLOOR: f32 = 1.0 / 255.0;
/// Pixels of the first pass at or above this contrast (and the holes they enclose) are left out
/// of the second pass's background and spread.
const BACKGROUND_EXCLUDE_Z: f32 = 1.0;
/// The background is estimated on a grid this many times coarser than the image.
const BACKGROUND_DECIMATION: usize = 4;

impl InstanceFinder {
    /// The contrast maps of `img` (masked pixels get zero contrast).
    pub fn contrast(
        &mut self,
        img: &dyn RgbSource,
        params: &InstanceParams,
        mask: Option<&Mask>,
        out: &mut InstanceMaps,
    ) {
        let (w, h) = img.size();
        self.contrast_regions = None;
        self.smooth.copy_from(img);
        for p in self.smooth.planes_mut() {
            self.blur.apply(p, params.smooth_px);
        }
        let excluded: Vec<bool> = mask.map_or_else(|| vec![false; w * h], |m| m.excluded().to_vec());
        // 1 on the pixels that count, 0 on the masked ones: the contrast is multiplied by it.
        let keep: Vec<f32> = excluded.iter().map(|&e| f32::from(u8::from(!e))).collect();
        // Pass 1: background and spread from every unmasked pixel; pass 2 leaves out the pixels
        // pass 1 found, so rocks do not lift their own background and spread.
        self.weights.clear();
        self.weights.extend(excluded.iter().map(|&e| if e { 0.0 } else { 1.0 }));
        let sigma = params.background_sigma * w as f32;
        for pass in 0..2 {
            self.estimate_background(w, h, sigma);
            // The first pass only decides what to leave out: its contrast alone is needed.
            self.combine(w, h, &keep, pass == 1, out);
            if pass == 0 {
                // Leave out whatever stands out at all, and the inside of it (a large rock's
                // middle is pulled towards its own colour by the background blur).
                let found: Vec<bool> = out.contrast.data().iter().map(|&z| z >= BACKGROUND_EXCLUDE_Z).collect();
                let found = fill_holes(&found, w, h, (w * h) / 20);
                for ((wt, &f), &e) in self.weights.iter_mut().zip(&found).zip(&excluded) {
                    *wt = if e || f { 0.0 } else { 1.0 };
                }
            }
        }
    }

    /// Background and residual spread per channel, by normalised convolution with `weights`.
    fn estimate_background(&mut self, w: usize, h: usize, sigma: f32) {
        let f = BACKGROUND_DECIMATION;
        let (sw, sh) = (w.div_ceil(f), h.div_ceil(f));
        if self.up.as_ref().is_none_or(|u| !u.fits((sw, sh), (w, h))) {
            self.up = Some(BilinearResizer::new(sw, sh, w, h));
        }
        let s_sigma = (sigma / f as f32).max(0.5);
        decimate(&self.weights, w, h, None, &mut self.small_w);
        let mut wsum = self.small_w.clone();
        self.blur.apply(&mut wsum, s_sigma);
        for c in 0..3 {
            // Background: blur(I·w) / blur(w).
            let channel = self.smooth.planes()[c].data();
            decimate(channel, w, h, Some(&self.weights), &mut self.small);
            self.blur.apply(&mut self.small, s_sigma);
            let mut bg = self.small.clone();
            for (b, &ws) in bg.data_mut().iter_mut().zip(wsum.data()) {
                *b = if ws > 1e-6 { *b / ws } else { 0.0 };
            }
            // Spread: blur(w·(I − B)²) / blur(w), with B taken on the coarse grid.
            let mut sq = std::mem::take(&mut self.small_sq);
            sq.reshape(sw, sh);
            decimate_sq_residual(channel, &self.weights, w, h, &bg, &mut sq);
            self.blur.apply(&mut sq, s_sigma);
            for (s, &ws) in sq.data_mut().iter_mut().zip(wsum.data()) {
                *s = if ws > 1e-6 { (*s / ws).max(0.0).sqrt().max(SPREAD_FLOOR) } else { SPREAD_FLOOR };
            }
            if let Some(up) = &self.up {
                up.expand_rows(&bg, &mut self.background[c]);
                up.expand_rows(&sq, &mut self.spread[c]);
            }
            self.small_sq = sq;
        }
    }

    /// The contrast map, and with `all` the signed and chroma maps too.
    fn combine(&self, w: usize, h: usize, keep: &[f32], all: bool, out: &mut InstanceMaps) {
        out.contrast.reshape(w, h);
        if all {
            out.signed.reshape(w, h);
            out.chroma.reshape(w, h);
        }
        let Some(up) = &self.up else { return };
        // Background and spread are blended from their two expanded coarse rows as each frame row
        // is read (the arithmetic of `BilinearResizer::resize`, so the maps are the same as
        // upsampling them first): six full-resolution planes are never written or read.
        let mut row_bufs = vec![0.0f32; 6 * w];
        for y in 0..h {
            let (a, b, f) = up.row_source(y);
            for (c, out) in row_bufs.chunks_exact_mut(w).enumerate() {
                let rows = if c < 3 { &self.background[c] } else { &self.spread[c - 3] };
                lerp_rows(out, &rows[a * w..(a + 1) * w], &rows[b * w..(b + 1) * w], f);
            }
            let [b0, b1, b2, p0, p1, p2]: [&[f32]; 6] = std::array::from_fn(|c| &row_bufs[c * w..(c + 1) * w]);
            let r = y * w..(y + 1) * w;
            let sm = self.smooth.planes().map(|p| &p.data()[r.clone()]);
            let contrast = &mut out.contrast.data_mut()[r.clone()];
            let rest = all.then(|| (&mut out.signed.data_mut()[r.clone()], &mut out.chroma.data_mut()[r.clone()]));
            contrast_row(sm, [b0, b1, b2], [p0, p1, p2], &keep[r.clone()], contrast, rest);
        }
    }

    /// The candidates in `maps`: hysteresis regions, split into instances. With
    /// [`SearchRegion::Salient`] only regions touching `salient` are kept. `height` adds the
    /// regions that stand up, and the height features. `ids` receives the candidate index + 1 at
    /// each of its pixels (0 elsewhere).
    pub fn candidates(
        &mut self,
        maps: &InstanceMaps,
        saliency: &Plane,
        salient: &BinaryMap,
        height: Option<HeightRegions<'_>>,
        params: &InstanceParams,
        ids: &mut Vec<u32>,
    ) -> Vec<Candidate> {
        let (w, h) = (maps.contrast.width(), maps.contrast.height());
        let has_salient = salient.width() == w && salient.height() == h;
        let mut offered = self.salient_split.take().filter(|b| b.len() == w * h);
        let height = height.filter(|hr| hr.map.width() == w && hr.map.height() == h);
        let mut height_fg = height.filter(|hr| hr.seed_m > 0.0).map(|hr| {
            let hz: Vec<f32> = hr.map.data().iter().map(|&v| if v.is_finite() { v } else { 0.0 }).collect();
            let fg = hysteresis(&hz, w, h, hr.seed_m, hr.grow_m);
            fill_holes(&fg, w, h, (w * h) / 400)
        });
        let from_contrast =
            params.regions != RegionSource::Height && !(params.regions == RegionSource::Saliency && has_salient);
        let gated = params.search == SearchRegion::Salient && has_salient;
        let basins: std::borrow::Cow<'_, [u32]> = if from_contrast && !gated {
            self.keep_contrast_regions(maps, params);
            // Borrowed: the saliency-first regions only read them.
            std::borrow::Cow::Borrowed(self.contrast_regions.as_ref().map_or(&[][..], |(_, b)| b.as_slice()))
        } else {
            let (mut fg, band) = if params.regions == RegionSource::Height {
                (height_fg.take().unwrap_or_else(|| vec![false; w * h]), None)
            } else if params.regions == RegionSource::Saliency && has_salient {
                (salient.foreground(), None)
            } else {
                contrast_foreground(maps, params)
            };
            if gated {
                keep_touching(&mut fg, salient.data(), w, h);
            }
            std::borrow::Cow::Owned(self.split_regions(&fg, band.as_deref(), maps, params))
        };
        // `slot` maps basin labels to compact indices for `add_uncovered` and `gather`.
        let (slot, clean) = (&mut self.join.gather_slot, &mut self.join.gather_clean);
        if !*clean || slot.len() != 3 * w * h {
            slot.clear();
            slot.resize(3 * w * h, u32::MAX);
        }
        *clean = false;
        let mut salient_split = || offered.take().unwrap_or_else(|| salient_regions(salient, params));
        let mut basins = match params.regions {
            RegionSource::Both if has_salient => {
                let mut b = basins.into_owned();
                add_uncovered(&mut b, &salient_split(), w * h, slot);
                b
            }
            RegionSource::SaliencyFirst if has_salient => {
                let mut salient_basins = salient_split();
                add_uncovered(&mut salient_basins, &basins, w * h, slot);
                salient_basins
            }
            _ => basins.into_owned(),
        };
        // (Taken above when the height regions are the only ones.)
        if let Some(hfg) = &height_fg {
            add_uncovered(&mut basins, &split_plain(hfg, w, h, params.split_depth), 2 * w * h, slot);
        }
        let max_area = (params.max_area_frac * (w * h) as f32) as u64;
        let out = gather(
            &basins,
            maps,
            saliency,
            height.map(|hr| hr.map),
            w,
            h,
            params.min_area_px,
            max_area,
            params.drop_top_band,
            ids,
            slot,
        );
        *clean = true;
        out
    }

    /// Splits the contrast regions of `maps` and keeps them for [`Self::candidates`], unless the
    /// ones kept are already of these maps and parameters. They do not depend on the saliency map,
    /// so a weight or threshold change reuses them: their split, shadow cut and shade join are
    /// about half the stage's time (20 of 44 ms at 1024×768). Nothing is done when the
    /// parameters take no contrast regions or gate them by the salient regions.
    pub fn split_contrast_regions(&mut self, maps: &InstanceMaps, params: &InstanceParams) {
        if takes_ungated_contrast_regions(params) {
            self.keep_contrast_regions(maps, params);
        }
    }

    /// Drops the split contrast regions kept from the last call, so that the next call of
    /// [`Self::candidates`] splits them again as it does on new maps (`cairn bench` times the
    /// whole stage this way).
    pub fn forget_contrast_regions(&mut self) {
        self.contrast_regions = None;
    }

    /// The work of [`Self::split_contrast_regions`], whatever the parameters.
    fn keep_contrast_regions(&mut self, maps: &InstanceMaps, params: &InstanceParams) {
        let key = ContrastKey::of(maps, params);
        if self.contrast_regions.as_ref().is_some_and(|(k, _)| *k == key) {
            return;
        }
        let (fg, band) = contrast_foreground(maps, params);
        let b = self.split_regions(&fg, band.as_deref(), maps, params);
        self.contrast_regions = Some((key, b));
    }

    /// Hands the next call of [`Self::candidates`] the split of its salient regions, made
    /// elsewhere by [`salient_regions`] from the same binary map and parameters (the workbench
    /// makes it beside the contrast maps).
    pub fn offer_salient_split(&mut self, basins: Vec<u32>) {
        self.salient_split = Some(basins);
    }

    /// `fg` split into one basin per rock (with the join, each cut by sign first: `sign_split`),
    /// each dark basin cut from the shadow it runs into (`shadow_cut`), and with contrast
    /// regions each lit basin joined to its shaded face (`shade_join`, across the terminator
    /// bands of `band`, the regions before their trim).
    fn split_regions(
        &mut self,
        fg: &[bool],
        band: Option<&[bool]>,
        maps: &InstanceMaps,
        params: &InstanceParams,
    ) -> Vec<u32> {
        let (w, h) = (maps.contrast.width(), maps.contrast.height());
        let dist = chamfer_distance(fg, w, h);
        let mut basins = watershed_split(&dist, fg, w, h, params.split_depth);
        // The shadow cut and the shade join share `slot`, all NONE between calls unless one
        // was cut short.
        if !self.join.slot_clean {
            self.join.slot.clear();
        }
        self.join.slot_clean = false;
        let joins = params.shade_join > 0.0
            && matches!(params.regions, RegionSource::Contrast | RegionSource::Both | RegionSource::SaliencyFirst);
        // Only where the join shares the parts out again.
        if joins && params.sign_split > 0.0 {
            split_by_sign(&mut basins, maps.signed.data(), params.shade_lit_z, params.sign_split, &mut self.join.slot);
        }
        if params.shadow_cut > 0.0 {
            cut_shadow_tails(&mut basins, maps.signed.data(), w, params.shadow_cut, &mut self.join.slot);
        }
        if joins {
            join_shaded(
                &mut basins,
                &dist,
                maps.signed.data(),
                w,
                h,
                ShadeReach {
                    join: params.shade_join,
                    lit_z: params.shade_lit_z,
                    band: params.shade_band,
                    side: params.shade_side,
                },
                band,
                &mut self.join,
            );
        }
        self.join.slot_clean = true;
        basins
    }
}

/// True when [`InstanceFinder::candidates`] takes contrast regions that the salient regions do not
/// gate (so they can be split before the saliency map exists).
fn takes_ungated_contrast_regions(p: &InstanceParams) -> bool {
    matches!(p.regions, RegionSource::Contrast | RegionSource::Both | RegionSource::SaliencyFirst)
        && p.search != SearchRegion::Salient
}

/// True when [`InstanceFinder::candidates`] splits the salient regions on their own (the
/// saliency-first and both-sources region modes), so [`salient_regions`] can be made beforehand.
#[must_use]
pub fn takes_salient_split(p: &InstanceParams) -> bool {
    matches!(p.regions, RegionSource::Both | RegionSource::SaliencyFirst)
}

/// The salient regions of `salient` split into one basin per rock (a watershed of their
/// distance transform), as [`InstanceFinder::candidates`] splits them.
#[must_use]
pub fn salient_regions(salient: &BinaryMap, params: &InstanceParams) -> Vec<u32> {
    split_plain(&salient.foreground(), salient.width(), salient.height(), params.split_depth)
}

/// `fg` split into one basin per rock by a watershed of its distance transform, with no shadow
/// cut or shade join (the salient and the height regions).
fn split_plain(fg: &[bool], w: usize, h: usize, split_depth: f32) -> Vec<u32> {
    watershed_split(&chamfer_distance(fg, w, h), fg, w, h, split_depth)
}

/// The contrast regions before their split: hysteresis on the contrast map, trimmed to the
/// edge, holes filled.
/// With `shade_band`, also the regions before the trim (the terminator bands a lit face may
/// cross, [`join_shaded`]).
fn contrast_foreground(maps: &InstanceMaps, params: &InstanceParams) -> (Vec<bool>, Option<Vec<bool>>) {
    let (w, h) = (maps.contrast.width(), maps.contrast.height());
    let mut band = (params.shade_band > 0.0).then(Vec::new);
    let fg = hysteresis_and_untrimmed(
        maps.contrast.data(),
        w,
        h,
        params.seed_z,
        params.grow_z,
        params.edge_share,
        band.as_mut(),
    );
    (fill_holes(&fg, w, h, (w * h) / 400), band)
}

/// What the contrast regions of [`InstanceFinder::candidates`] depend on, besides the contrast
/// run that made the maps (a run drops the kept regions): the planes they are, by address and
/// size, so another frame's maps never match, and the parameters of their split.
#[derive(Clone, Debug, PartialEq)]
struct ContrastKey {
    planes: [(usize, usize); 2],
    params: [u32; 10],
    regions: RegionSource,
}

impl ContrastKey {
    fn of(maps: &InstanceMaps, p: &InstanceParams) -> Self {
        let plane = |m: &Plane| (m.data().as_ptr() as usize, m.data().len());
        Self {
            planes: [plane(&maps.contrast), plane(&maps.signed)],
            params: [
                p.seed_z,
                p.grow_z,
                p.edge_share,
                p.split_depth,
                p.shadow_cut,
                p.shade_join,
                p.shade_lit_z,
                p.shade_band,
                f32::from(u8::from(p.shade_side)),
                p.sign_split,
            ]
            .map(f32::to_bits),
            regions: p.regions,
        }
    }
}

/// Background pixels a bright basin may cross to reach its shaded side, at most (the
/// terminator between a lit and a shaded face is as bright as the sand).
const SHADE_GAP_MAX: u32 = 4;

/// How far [`join_shaded`] reaches: `join` × a lit basin's thickness into the dark basins,
/// from basins whose signed contrast reaches `lit_z`, across `band` × its thickness of
/// terminator band.
#[derive(Clone, Copy, Debug)]
struct ShadeReach {
    join: f32,
    lit_z: f32,
    band: f32,
    /// Only on the side each lit basin darkens towards.
    side: bool,
}

/// Joins each bright basin's shaded side to it. A breadth-first search from every bright basin
/// (one whose signed contrast reaches `lit_z` somewhere), from all their pixels at once, crosses
/// a gap of background (a third of the basin's thickness, 2 to [`SHADE_GAP_MAX`] px), then runs
/// through dark basins' pixels up to `reach` × the bright basin's thickness (twice its largest
/// chamfer distance) beyond that gap; each dark pixel it reaches is relabelled to the nearest
/// bright basin. What no bright basin reached of a dark basin that lost pixels to one is the
/// cast shadow beyond the rock, and is dropped (measured: precision under a low sun 0.87 → 0.90
/// with stereo, 0.73 → 0.76 from the left image alone, README); a dark basin no bright one
/// reached stays a candidate of its own (a dark rock). `scratch.slot` is all `u32::MAX` on entry
/// (or not a frame's size), and is again on return. With `band` (the regions before the
/// edge trim), a bright basin also crosses up to `reach.band` × its thickness of band pixels
/// (the smooth terminator of a rounded rock), which count towards neither limit.
#[allow(clippy::too_many_arguments)]
fn join_shaded(
    basins: &mut [u32],
    dist: &[u32],
    signed: &[f32],
    w: usize,
    h: usize,
    reach: ShadeReach,
    band: Option<&[bool]>,
    scratch: &mut JoinScratch,
) {
    const NONE: u32 = u32::MAX;
    #[derive(Clone, Copy)]
    struct Basin {
        sum: f32,
        top: f32,
        peak: u32,
        lost: bool,
        // Pixel count, coordinate sums, and coordinate sums weighted by the positive signed
        // contrast (with `side`).
        moments: [f64; 6],
    }
    let ShadeReach { join: reach, lit_z, band: band_reach, side } = reach;
    let n = w * h;
    if signed.len() != n || basins.len() != n || dist.len() != n {
        return;
    }
    let band = band.filter(|b| b.len() == n);
    let JoinScratch { slot, owner, d, t, queue, claimed, .. } = scratch;
    // Dense ids of the basins (labels are pixel indices), with their signed sum and peak and
    // their largest chamfer distance; taken a run of one basin at a time, in raster order.
    fit_slot(slot, n);
    let mut all: Vec<Basin> = Vec::new();
    let mut labels: Vec<u32> = Vec::new();
    dense_ids(basins, slot, &mut labels, |xs, xe, k| {
        if k == all.len() {
            all.push(Basin { sum: 0.0, top: f32::MIN, peak: 0, lost: false, moments: [0.0; 6] });
        }
        let e = &mut all[k];
        for i in xs..xe {
            e.sum += signed[i];
            e.top = e.top.max(signed[i]);
            e.peak = e.peak.max(dist[i]);
        }
        if side {
            for i in xs..xe {
                let (x, y, v) = ((i % w) as f64, (i / w) as f64, f64::from(signed[i].max(0.0)));
                let m = &mut e.moments;
                m[0] += 1.0;
                m[1] += x;
                m[2] += y;
                m[3] += v;
                m[4] += v * x;
                m[5] += v * y;
            }
        }
    });
    let id = |b: u32| if b == NONE { NONE } else { slot[b as usize] };
    let bright = |k: u32| k != NONE && all[k as usize].sum > 0.0 && all[k as usize].top >= lit_z;
    let dark = |k: u32| k != NONE && all[k as usize].sum < 0.0;
    // With `side`, per basin its centroid and the direction from its brightest part to it (the
    // way it darkens); none where its brightness is even (the shift under a tenth of a pixel).
    let towards: Vec<Option<([f64; 2], [f64; 2])>> = all
        .iter()
        .map(|e| {
            let m = &e.moments;
            if !side || m[0] == 0.0 || m[3] <= 0.0 {
                return None;
            }
            let c = [m[1] / m[0], m[2] / m[0]];
            let d = [c[0] - m[4] / m[3], c[1] - m[5] / m[3]];
            (d[0].hypot(d[1]) >= 0.1).then_some((c, d))
        })
        .collect();
    let on_side = |o: u32, q: usize| {
        towards[o as usize].is_none_or(|(c, d)| {
            let (x, y) = ((q % w) as f64, (q / w) as f64);
            (x - c[0]) * d[0] + (y - c[1]) * d[1] > 0.0
        })
    };
    // Limits in whole pixels per bright basin: thickness = 2 × peak / 3 (chamfer units).
    let limits: Vec<(u8, u8, u8)> = all
        .iter()
        .map(|e| {
            let thick = 2.0 * e.peak as f32 / 3.0;
            let gap = ((thick / 3.0).round() as u32).clamp(2, SHADE_GAP_MAX);
            let band_max = if band.is_some() { (band_reach * thick).round().min(255.0) as u8 } else { 0 };
            (gap as u8, (gap + (reach * thick).round() as u32).min(255) as u8, band_max)
        })
        .collect();
    // The owner (a bright basin's dense id) of each pixel reached, and its distance.
    owner.clear();
    owner.resize(n, NONE);
    d.clear();
    d.resize(n, 0);
    t.clear();
    if band.is_some() {
        t.resize(n, 0);
    }
    // Only a bright basin's edge pixels (a neighbour outside every bright basin) can reach
    // beyond it: they start the search, in raster order.
    queue.clear();
    for (xs, xe, b) in basin_runs(basins) {
        let k = id(b);
        if !bright(k) {
            continue;
        }
        for i in xs..xe {
            owner[i] = k;
            if neighbours(i, w, h).any(|q| !bright(id(basins[q]))) {
                queue.push_back(i as u32);
            }
        }
    }
    claimed.clear();
    while let Some(p) = queue.pop_front() {
        let p = p as usize;
        let o = owner[p];
        let (gap, limit, band_max) = limits[o as usize];
        let next = d[p].saturating_add(1);
        let in_dark = dark(id(basins[p]));
        let banded = if band.is_some() { t[p] } else { 0 };
        for q in neighbours(p, w, h) {
            if owner[q] != NONE {
                continue;
            }
            let k = id(basins[q]);
            // A band pixel is crossed from the bright side without counting towards the gap.
            let on_band = k == NONE && !in_dark && banded < band_max && band.is_some_and(|b| b[q]);
            let ok = if side && !on_side(o, q) {
                false
            } else if on_band {
                true
            } else if k == NONE {
                // Background: only on the way from the bright side, within the gap.
                !in_dark && next <= gap
            } else {
                dark(k) && next <= limit
            };
            if ok {
                owner[q] = o;
                d[q] = if on_band { d[p] } else { next };
                if band.is_some() {
                    t[q] = banded + u8::from(on_band);
                }
                queue.push_back(q as u32);
                if k != NONE {
                    claimed.push(q as u32);
                }
            }
        }
    }
    // What a lit face left of a dark basin it claimed from is that rock's cast shadow: dropped.
    for &q in claimed.iter() {
        let k = id(basins[q as usize]);
        all[k as usize].lost = true;
    }
    for &q in claimed.iter() {
        basins[q as usize] = labels[owner[q as usize] as usize];
    }
    // (Only dark basins lose pixels: a bright label is never marked.)
    if !claimed.is_empty() {
        let lost: Vec<(usize, usize)> = basin_runs(basins)
            .filter(|&(_, _, b)| all[slot[b as usize] as usize].lost)
            .map(|(xs, xe, _)| (xs, xe))
            .collect();
        for (xs, xe) in lost {
            basins[xs..xe].fill(NONE);
        }
    }
    forget_dense_ids(slot, &labels);
}

/// [`cut_shadow_tails`] looks at candidates of at least this many pixels ...
const SHADOW_CUT_MIN_PX: usize = 60;
/// ... at least this elongated (the square root of the ratio of their principal moments) ...
const SHADOW_CUT_MIN_ELONGATION: f32 = 1.8;
/// ... with at least this share of their pixels darker than their surroundings ...
const SHADOW_CUT_MIN_DARK: f32 = 0.6;
/// ... and one end this many times as wide as the other (mean widths of the end thirds along
/// the axis): an ellipse or a rock lying long is as wide at both ends and keeps every pixel.
const SHADOW_CUT_MIN_TAPER: f32 = 1.5;

/// Cuts each dark basin shaped like a rock and its cast shadow to the rock (see
/// [`InstanceParams::shadow_cut`]): along its principal axis the pixels beyond `length` × its
/// greatest width from the wide end are dropped, when that is at least a fifth of them.
/// `slot` is scratch (a frame's worth of basin label to dense id): all `u32::MAX` on entry (or
/// not the frame's size), and again on return.
fn cut_shadow_tails(basins: &mut [u32], signed: &[f32], w: usize, length: f32, slot: &mut Vec<u32>) {
    const NONE: u32 = u32::MAX;
    fit_slot(slot, basins.len());
    // Each basin's pixels and dark pixels, a run of one basin at a time; only those large and
    // dark enough to be a rock and its shadow have their pixels listed (in raster order) and are
    // looked at further.
    let mut counts: Vec<(usize, usize)> = Vec::new();
    let mut labels: Vec<u32> = Vec::new();
    dense_ids(basins, slot, &mut labels, |xs, xe, k| {
        if k == counts.len() {
            counts.push((0, 0));
        }
        counts[k].0 += xe - xs;
        counts[k].1 += signed[xs..xe].iter().filter(|&&v| v < 0.0).count();
    });
    let mut lists: Vec<Vec<usize>> = Vec::new();
    let list_of: Vec<u32> = counts
        .iter()
        .map(|&(n, dark)| {
            if n < SHADOW_CUT_MIN_PX || (dark as f32) < SHADOW_CUT_MIN_DARK * n as f32 {
                return NONE;
            }
            lists.push(Vec::with_capacity(n));
            (lists.len() - 1) as u32
        })
        .collect();
    if !lists.is_empty() {
        for (xs, xe, b) in basin_runs(basins) {
            let l = list_of[slot[b as usize] as usize];
            if l != NONE {
                lists[l as usize].extend(xs..xe);
            }
        }
    }
    forget_dense_ids(slot, &labels);
    for px in &lists {
        let n = px.len();
        let pos = |i: usize| ((i % w) as f32, (i / w) as f32);
        let (mut mx, mut my) = (0.0f32, 0.0f32);
        for &i in px {
            let (x, y) = pos(i);
            mx += x;
            my += y;
        }
        let (mx, my) = (mx / n as f32, my / n as f32);
        let (mut sxx, mut syy, mut sxy) = (0.0f32, 0.0f32, 0.0f32);
        for &i in px {
            let (x, y) = pos(i);
            let (dx, dy) = (x - mx, y - my);
            sxx += dx * dx;
            syy += dy * dy;
            sxy += dx * dy;
        }
        let (a, d, b) = (sxx / n as f32, syy / n as f32, sxy / n as f32);
        let half_gap = (((a - d) / 2.0).powi(2) + b * b).sqrt();
        let (l1, l2) = ((a + d) / 2.0 + half_gap, ((a + d) / 2.0 - half_gap).max(1e-3));
        if (l1 / l2).sqrt() < SHADOW_CUT_MIN_ELONGATION {
            continue;
        }
        let theta = 0.5 * (2.0 * b).atan2(a - d);
        let (ex, ey) = (theta.cos(), theta.sin());
        // The frame's bottom edge along the axis cuts the region across its width: what is seen
        // of a rock the rover is leaving below the view (a dome's top) is as wide as the edge
        // lets it be, and its taper says nothing of a shadow.
        if ex.abs() >= ey.abs() && px.iter().any(|&i| i / w + 1 == basins.len() / w) {
            continue;
        }
        let ts: Vec<f32> = px
            .iter()
            .map(|&i| {
                let (x, y) = pos(i);
                (x - mx) * ex + (y - my) * ey
            })
            .collect();
        let (t0, t1) = ts.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &t| (lo.min(t), hi.max(t)));
        let bins = (t1 - t0).floor() as usize + 1;
        if bins < 6 {
            continue;
        }
        // Pixels per unit of length along the axis: the width across it.
        let mut width = vec![0.0f32; bins];
        for &t in &ts {
            width[((t - t0).floor() as usize).min(bins - 1)] += 1.0;
        }
        let third = bins / 3;
        let mean = |r: std::ops::Range<usize>| {
            let n = r.len().max(1) as f32;
            width[r].iter().sum::<f32>() / n
        };
        let (head, tail) = (mean(0..third), mean(bins - third..bins));
        let wide_first = head >= tail;
        let (wide, narrow) = if wide_first { (head, tail) } else { (tail, head) };
        if wide < SHADOW_CUT_MIN_TAPER * narrow.max(1e-3) {
            continue;
        }
        let greatest = width.iter().copied().fold(0.0f32, f32::max);
        let keep = length * greatest;
        let beyond = |t: f32| if wide_first { t - t0 > keep } else { t1 - t > keep };
        let dropped = ts.iter().filter(|&&t| beyond(t)).count();
        if 5 * dropped < n {
            continue;
        }
        for (&i, &t) in px.iter().zip(&ts) {
            if beyond(t) {
                basins[i] = NONE;
            }
        }
    }
}

/// Splits each basin with both a strongly lit and a strongly dark part (at least `share` of its
/// pixels at `lit_z` or more, and as many at −`lit_z` or less) into its lit pixels (signed
/// contrast ≥ 0) and its dark ones, so that the shade join gives the dark part to the nearest
/// lit face instead of keeping it with the one it grew from. `slot` as for `cut_shadow_tails`.
fn split_by_sign(basins: &mut [u32], signed: &[f32], lit_z: f32, share: f32, slot: &mut Vec<u32>) {
    const NONE: u32 = u32::MAX;
    let n = basins.len();
    fit_slot(slot, n);
    let mut counts: Vec<[usize; 3]> = Vec::new();
    let mut labels: Vec<u32> = Vec::new();
    dense_ids(basins, slot, &mut labels, |xs, xe, k| {
        if k == counts.len() {
            counts.push([0; 3]);
        }
        let c = &mut counts[k];
        c[0] += xe - xs;
        for &v in &signed[xs..xe] {
            c[1] += usize::from(v >= lit_z);
            c[2] += usize::from(v <= -lit_z);
        }
    });
    let split: Vec<bool> =
        counts.iter().map(|c| c[1] as f32 >= share * c[0] as f32 && c[2] as f32 >= share * c[0] as f32).collect();
    if split.iter().any(|&s| s) {
        // The runs of the basins to cut (taken first: the labels change under them), then the
        // part without the label's own pixel takes its first pixel, in raster order, as its label.
        let runs: Vec<(usize, usize, usize)> = basin_runs(basins)
            .map(|(xs, xe, b)| (xs, xe, slot[b as usize] as usize))
            .filter(|&(_, _, k)| split[k])
            .collect();
        let mut new_label: Vec<u32> = vec![NONE; labels.len()];
        let own_dark: Vec<bool> =
            labels.iter().map(|&b| (b as usize) < n && basins[b as usize] == b && signed[b as usize] < 0.0).collect();
        for (xs, xe, k) in runs {
            for i in xs..xe {
                if (signed[i] < 0.0) != own_dark[k] {
                    if new_label[k] == NONE {
                        new_label[k] = i as u32;
                    }
                    basins[i] = new_label[k];
                }
            }
        }
    }
    forget_dense_ids(slot, &labels);
}

/// Makes `slot` a table of `n` entries, all `u32::MAX`, unless it already has `n` (then its
/// entries are all `u32::MAX` already: [`dense_ids`] users leave it so on return).
fn fit_slot(slot: &mut Vec<u32>, n: usize) {
    if slot.len() != n {
        slot.clear();
        slot.resize(n, u32::MAX);
    }
}

/// Gives the basins of `basins` (labels are pixel indices) dense ids 0, 1, … in the order their
/// first runs come, in `slot` (indexed by label: all `u32::MAX` on entry; [`forget_dense_ids`]
/// makes it so again) and in `labels` (each id's label). `each(start, end, id)` is called for every
/// run of one basin, in raster order; a new basin's id is the number of basins before it.
fn dense_ids(basins: &[u32], slot: &mut [u32], labels: &mut Vec<u32>, mut each: impl FnMut(usize, usize, usize)) {
    labels.clear();
    for (xs, xe, b) in basin_runs(basins) {
        let s = &mut slot[b as usize];
        if *s == u32::MAX {
            *s = labels.len() as u32;
            labels.push(b);
        }
        each(xs, xe, *s as usize);
    }
}

/// Sets `slot` back to all `u32::MAX` after [`dense_ids`] gave `labels` their ids.
fn forget_dense_ids(slot: &mut [u32], labels: &[u32]) {
    for &b in labels {
        slot[b as usize] = u32::MAX;
    }
}

/// Adds to `basins` each basin of `extra` whose pixels are less than half covered by `basins`,
/// on its uncovered pixels, labelled `offset` + its own label so the sets never collide (the
/// labels are pixel indices: offsets of one and two frame sizes keep the saliency and the height
/// regions apart).
fn add_uncovered(basins: &mut [u32], extra: &[u32], offset: usize, slot: &mut [u32]) {
    const NONE: u32 = u32::MAX;
    // Per basin of `extra`: its pixels and those `basins` covers, in a compact table that `slot`
    // (all NONE on entry, and again on return) indexes by label. Taken a run of one basin at a
    // time (the counts are per basin, so a run may go on into the next row).
    let extra = &extra[..extra.len().min(basins.len())];
    let mut counts: Vec<[u32; 2]> = Vec::new();
    let mut labels: Vec<u32> = Vec::new();
    dense_ids(extra, slot, &mut labels, |xs, xe, k| {
        if k == counts.len() {
            counts.push([0, 0]);
        }
        counts[k][0] += (xe - xs) as u32;
        counts[k][1] += basins[xs..xe].iter().map(|&b| u32::from(b != NONE)).sum::<u32>();
    });
    for (xs, xe, e) in basin_runs(extra) {
        let [total, covered] = counts[slot[e as usize] as usize];
        if 2 * covered < total {
            for b in basins[xs..xe].iter_mut().filter(|b| **b == NONE) {
                *b = (offset + e as usize) as u32;
            }
        }
    }
    forget_dense_ids(slot, &labels);
}

/// One row of the contrast maps from the smoothed image `s`, the background `b` and the spread
/// `p` of each channel: the contrast, and with `rest` the signed and chroma maps too. Every slice
/// is cut to the row's length, so the per-pixel reads need no bounds checks; no branch in the
/// loop (an excluded pixel's value is multiplied away by `keep`, not skipped), so the divisions
/// and roots vectorise.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn contrast_row(
    s: [&[f32]; 3],
    b: [&[f32]; 3],
    p: [&[f32]; 3],
    keep: &[f32],
    contrast: &mut [f32],
    rest: Option<(&mut [f32], &mut [f32])>,
) {
    let w = contrast.len();
    let ([s0, s1, s2], [b0, b1, b2], [p0, p1, p2]) = (s.map(|v| &v[..w]), b.map(|v| &v[..w]), p.map(|v| &v[..w]));
    let keep = &keep[..w];
    if let Some((signed, chroma)) = rest {
        let (signed, chroma) = (&mut signed[..w], &mut chroma[..w]);
        for i in 0..w {
            let k = keep[i];
            let (z0, z1, z2) = ((s0[i] - b0[i]) / p0[i] * k, (s1[i] - b1[i]) / p1[i] * k, (s2[i] - b2[i]) / p2[i] * k);
            contrast[i] = ((z0 * z0 + z1 * z1 + z2 * z2) / 3.0).sqrt();
            signed[i] = (z0 + z1 + z2) / 3.0;
            chroma[i] = (z0 - z2).abs();
        }
    } else {
        for i in 0..w {
            let k = keep[i];
            let (z0, z1, z2) = ((s0[i] - b0[i]) / p0[i] * k, (s1[i] - b1[i]) / p1[i] * k, (s2[i] - b2[i]) / p2[i] * k);
            contrast[i] = ((z0 * z0 + z1 * z1 + z2 * z2) / 3.0).sqrt();
        }
    }
}

/// Block means of `src` (`w`×`h`) over [`BACKGROUND_DECIMATION`]² blocks, optionally weighted
/// (sum of w·v / count), summed as [`block_means`] sums.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn decimate(src: &[f32], w: usize, h: usize, weights: Option<&[f32]>, dst: &mut Plane) {
    dst.reshape(w.div_ceil(BACKGROUND_DECIMATION), h.div_ceil(BACKGROUND_DECIMATION));
    block_means(w, h, dst, |_, rows, cols| {
        for y in rows {
            let row = &src[y * w..(y + 1) * w];
            if let Some(wt) = weights {
                for ((c, &v), &k) in cols.iter_mut().zip(row).zip(&wt[y * w..(y + 1) * w]) {
                    *c += v * k;
                }
            } else {
                for (c, &v) in cols.iter_mut().zip(row) {
                    *c += v;
                }
            }
        }
    });
}

/// Block means of w·(v − B)², B the coarse background at the block (summed as [`block_means`]
/// sums; B is spread over its block's columns once per block row).
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn decimate_sq_residual(src: &[f32], weights: &[f32], w: usize, h: usize, bg: &Plane, dst: &mut Plane) {
    let mut b = vec![0.0f32; w];
    block_means(w, h, dst, |by, rows, cols| {
        for (spread, &bv) in b.chunks_mut(BACKGROUND_DECIMATION).zip(bg.row(by)) {
            spread.fill(bv);
        }
        for y in rows {
            let (row, wt) = (&src[y * w..(y + 1) * w], &weights[y * w..(y + 1) * w]);
            for (((c, &v), &k), &bv) in cols.iter_mut().zip(row).zip(wt).zip(&b) {
                let d = v - bv;
                *c += k * d * d;
            }
        }
    });
}

/// Block means into `dst` (already of the coarse grid's size): for each block row `by`,
/// `add_rows(by, its frame rows, column sums)` adds its frame rows into one row of column sums, a
/// whole frame row at a time (which vectorises), and each block's mean is then the sum of its
/// columns over its area. Inlined into its callers, so the additions run under their target
/// features.
#[inline(always)]
fn block_means(
    w: usize,
    h: usize,
    dst: &mut Plane,
    mut add_rows: impl FnMut(usize, std::ops::Range<usize>, &mut [f32]),
) {
    const F: usize = BACKGROUND_DECIMATION;
    let mut cols = vec![0.0f32; w];
    for by in 0..h.div_ceil(F) {
        cols.fill(0.0);
        add_rows(by, by * F..((by + 1) * F).min(h), &mut cols);
        let (blocks, last) = cols.as_chunks::<F>();
        let out = dst.row_mut(by);
        for (o, b) in out.iter_mut().zip(blocks) {
            *o = b.iter().sum();
        }
        if let Some(o) = out.get_mut(blocks.len()) {
            *o = last.iter().sum();
        }
    }
    divide_by_block_area(dst, w, h, F);
}

/// Turns block sums into block means: blocks are f × f inside, smaller along the right and
/// bottom edges.
fn divide_by_block_area(dst: &mut Plane, w: usize, h: usize, f: usize) {
    for by in 0..h.div_ceil(f) {
        let rows = (h - by * f).min(f);
        for (bx, d) in dst.row_mut(by).iter_mut().enumerate() {
            let cols = (w - bx * f).min(f);
            *d /= (rows * cols) as f32;
        }
    }
}

const NEIGHBOURS8: [(isize, isize); 8] = [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)];

/// Column and row of pixel `i` in a frame `w` wide. A 32-bit division where the index allows it
/// (every frame cairn reads): cheaper than a 64-bit one, and this runs for every foreground pixel
/// of the watershed, the shade join and the candidate statistics.
fn pixel_xy(i: usize, w: usize) -> (u32, u32) {
    match (u32::try_from(i), u32::try_from(w)) {
        (Ok(i), Ok(w)) if w > 0 => (i % w, i / w),
        _ => ((i % w) as u32, (i / w) as u32),
    }
}

fn neighbours(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (x, y) = pixel_xy(i, w);
    let (x, y) = (x as usize, y as usize);
    let mut buf = [0usize; 8];
    let mut len = 0;
    if x > 0 && y > 0 && x + 1 < w && y + 1 < h {
        // Inside the frame (nearly every pixel): all eight, in the order of NEIGHBOURS8.
        buf = [i - w - 1, i - w, i - w + 1, i - 1, i + 1, i + w - 1, i + w, i + w + 1];
        len = 8;
    } else {
        for &(dx, dy) in &NEIGHBOURS8 {
            let (nx, ny) = (x as isize + dx, y as isize + dy);
            if nx >= 0 && ny >= 0 && (nx as usize) < w && (ny as usize) < h {
                buf[len] = ny as usize * w + nx as usize;
                len += 1;
            }
        }
    }
    buf.into_iter().take(len)
}

/// Pixels with `z ≥ low` 8-connected to a pixel with `z ≥ high`.
#[must_use]
pub fn hysteresis(z: &[f32], w: usize, h: usize, high: f32, low: f32) -> Vec<bool> {
    hysteresis_trimmed(z, w, h, high, low, 0.0)
}

/// [`hysteresis`], and with `share` > 0 each region trimmed to its pixels of at least `share` of
/// its peak contrast (the rock's own boundary at its half-contrast level, not where the light
/// smoothing and the sand's calm let a faint halo pass the growing threshold). The regions are
/// the 8-connected runs of `z ≥ low` joined by a union-find: one pass over the pixels.
fn hysteresis_trimmed(z: &[f32], w: usize, h: usize, high: f32, low: f32, share: f32) -> Vec<bool> {
    hysteresis_and_untrimmed(z, w, h, high, low, share, None)
}

/// [`hysteresis_trimmed`], and in `untrimmed` (when given) the regions before the trim.
fn hysteresis_and_untrimmed(
    z: &[f32],
    w: usize,
    h: usize,
    high: f32,
    low: f32,
    share: f32,
    mut untrimmed: Option<&mut Vec<bool>>,
) -> Vec<bool> {
    let mut out = vec![false; w * h];
    if let Some(u) = untrimmed.as_deref_mut() {
        u.clear();
        u.resize(w * h, false);
    }
    let mut r = Runs::of(w, h, |i| z[i] >= low, true);
    let n = r.runs.len();
    let (mut seeded, mut peak) = (vec![false; n], vec![0.0f32; n]);
    for i in 0..n {
        let (y, x0, x1) = r.runs[i];
        let o = y as usize * w;
        let top = z[o + x0 as usize..o + x1 as usize].iter().copied().fold(0.0f32, f32::max);
        let k = r.root(i) as usize;
        seeded[k] |= top >= high;
        peak[k] = peak[k].max(top);
    }
    for i in 0..n {
        let (y, x0, x1) = r.runs[i];
        let k = r.root(i) as usize;
        if seeded[k] {
            let o = y as usize * w;
            let cut = share * peak[k];
            let run = o + x0 as usize..o + x1 as usize;
            for (d, &v) in out[run.clone()].iter_mut().zip(&z[run.clone()]) {
                *d = share <= 0.0 || v >= cut;
            }
            if let Some(u) = untrimmed.as_deref_mut() {
                u[run].fill(true);
            }
        }
    }
    out
}

/// The runs of a mask (a row's stretches of `inside` pixels: row, first x, one past the last),
/// in raster order, with a union-find that joins the runs of consecutive rows that touch (share
/// a column, or with `eight` a corner too): connected regions at a few thousand runs a frame
/// where a flood fill visits every pixel.
struct Runs {
    runs: Vec<(u32, u32, u32)>,
    parent: Vec<u32>,
}

impl Runs {
    fn of(w: usize, h: usize, inside: impl Fn(usize) -> bool, eight: bool) -> Self {
        let mut runs: Vec<(u32, u32, u32)> = Vec::new();
        let mut row_start = Vec::with_capacity(h + 1);
        for y in 0..h {
            row_start.push(runs.len());
            let o = y * w;
            let mut x = 0;
            while x < w {
                if !inside(o + x) {
                    x += 1;
                    continue;
                }
                let x0 = x;
                while x < w && inside(o + x) {
                    x += 1;
                }
                runs.push((y as u32, x0 as u32, x as u32));
            }
        }
        row_start.push(runs.len());
        let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
        let reach = u32::from(eight);
        for y in 1..h {
            let (above, here) = (row_start[y - 1]..row_start[y], row_start[y]..row_start[y + 1]);
            let mut j = above.start;
            for i in here {
                let (_, x0, x1) = runs[i];
                // Runs above that end before this one starts (less the corner) touch no later run.
                while j < above.end && runs[j].2 + reach <= x0 {
                    j += 1;
                }
                let mut k = j;
                while k < above.end && runs[k].1 < x1 + reach {
                    let (a, b) = (root(&mut parent, i as u32), root(&mut parent, k as u32));
                    if a != b {
                        parent[a.max(b) as usize] = a.min(b);
                    }
                    k += 1;
                }
            }
        }
        Self { runs, parent }
    }

    /// The region of run `i` (its root run).
    fn root(&mut self, i: usize) -> u32 {
        root(&mut self.parent, i as u32)
    }
}

/// Fills holes (background regions, 4-connected, not reaching the border) of at most
/// `max_hole` pixels.
fn fill_holes(fg: &[bool], w: usize, h: usize, max_hole: usize) -> Vec<bool> {
    let mut out = fg.to_vec();
    let mut r = Runs::of(w, h, |i| !fg[i], false);
    let n = r.runs.len();
    let (mut size, mut border) = (vec![0usize; n], vec![false; n]);
    for i in 0..n {
        let (y, x0, x1) = r.runs[i];
        let k = r.root(i) as usize;
        size[k] += (x1 - x0) as usize;
        border[k] |= y == 0 || y as usize + 1 == h || x0 == 0 || x1 as usize == w;
    }
    for i in 0..n {
        let (y, x0, x1) = r.runs[i];
        let k = r.root(i) as usize;
        if !border[k] && size[k] <= max_hole {
            let o = y as usize * w;
            out[o + x0 as usize..o + x1 as usize].fill(true);
        }
    }
    out
}

/// Clears the 8-connected regions of `fg` that share no pixel with `salient`.
fn keep_touching(fg: &mut [bool], salient: &[u8], w: usize, h: usize) {
    let mut r = Runs::of(w, h, |i| fg[i], true);
    let n = r.runs.len();
    let mut touched = vec![false; n];
    for i in 0..n {
        let (y, x0, x1) = r.runs[i];
        let o = y as usize * w;
        let k = r.root(i) as usize;
        touched[k] |= salient[o + x0 as usize..o + x1 as usize].iter().any(|&v| v != 0);
    }
    for i in 0..n {
        let (y, x0, x1) = r.runs[i];
        if !touched[r.root(i) as usize] {
            let o = y as usize * w;
            fg[o + x0 as usize..o + x1 as usize].fill(false);
        }
    }
}

/// Chamfer (3-4) distance from each foreground pixel to the nearest background pixel or the
/// image border, in units of a third of a pixel (Borgefors 1986).
#[must_use]
pub fn chamfer_distance(fg: &[bool], w: usize, h: usize) -> Vec<u32> {
    const BIG: u32 = u32::MAX / 2;
    let mut d: Vec<u32> = fg.iter().map(|&f| if f { BIG } else { 0 }).collect();
    // Outside the image counts as background (0). Each pass reads its neighbours by index, the
    // frame's edges tested once per pixel rather than per neighbour.
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if d[i] == 0 {
                continue;
            }
            let left = if x > 0 { d[i - 1] } else { 0 };
            let (up, up_left, up_right) = if y > 0 {
                (d[i - w], if x > 0 { d[i - w - 1] } else { 0 }, if x + 1 < w { d[i - w + 1] } else { 0 })
            } else {
                (0, 0, 0)
            };
            d[i] = d[i].min((left + 3).min(up + 3).min(up_left + 4).min(up_right + 4));
        }
    }
    for y in (0..h).rev() {
        for x in (0..w).rev() {
            let i = y * w + x;
            if d[i] == 0 {
                continue;
            }
            let right = if x + 1 < w { d[i + 1] } else { 0 };
            let (down, down_right, down_left) = if y + 1 < h {
                (d[i + w], if x + 1 < w { d[i + w + 1] } else { 0 }, if x > 0 { d[i + w - 1] } else { 0 })
            } else {
                (0, 0, 0)
            };
            d[i] = d[i].min((right + 3).min(down + 3).min(down_right + 4).min(down_left + 4));
        }
    }
    d
}

/// A basin's peak must lie at least 3 px (chamfer units of 1/3 px) from the background for it to
/// be a rock of its own …
const MIN_PEAK: u32 = 9;
/// … and stand at least 2 px above where it meets another: protrusions and noise on an outline
/// never split a rock.
const MIN_DEPTH: f32 = 6.0;

fn root(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

/// The foreground pixels sorted by distance, stable (raster order within a level), by a counting
/// sort into one array: `(max, start, order)` with `order[start[l]..start[l + 1]]` the pixels at
/// level `l`, for `l` up to the largest distance `max`.
fn by_level(dist: &[u32], fg: &[bool]) -> (usize, Vec<usize>, Vec<u32>) {
    let max_d = dist.iter().copied().max().unwrap_or(0) as usize;
    let mut start = vec![0usize; max_d + 2];
    for (&f, &d) in fg.iter().zip(dist) {
        if f {
            start[d as usize + 1] += 1;
        }
    }
    for l in 1..start.len() {
        start[l] += start[l - 1];
    }
    let mut order = vec![0u32; start[max_d + 1]];
    let mut next = start.clone();
    for (i, (&f, &d)) in fg.iter().zip(dist).enumerate() {
        if f {
            order[next[d as usize]] = i as u32;
            next[d as usize] += 1;
        }
    }
    (max_d, start, order)
}

/// Where the basins `roots` (distinct union-find roots) meet at `level`: the one with the highest
/// peak takes in each other, unless both are rocks of their own, whose peaks stand at least
/// MIN_PEAK high and above the meeting level by `split_depth` of their height (at least
/// MIN_DEPTH). Returns the highest.
fn join_at(roots: &mut [u32], parent: &mut [u32], peak: &[u32], level: u32, split_depth: f32) -> u32 {
    let significant = |pk: u32| -> bool {
        let depth = (split_depth * pk as f32).max(MIN_DEPTH);
        pk >= MIN_PEAK && (pk - level) as f32 >= depth
    };
    roots.sort_by_key(|&r| std::cmp::Reverse(peak[r as usize]));
    let top = roots[0];
    for &r in &roots[1..] {
        if significant(peak[r as usize]) && significant(peak[top as usize]) {
            continue; // two rocks: the saddle is deep enough
        }
        parent[r as usize] = top;
    }
    top
}

/// A basin of its own for pixel `p`, at its peak `level`: its index in the union-find.
fn new_basin(parent: &mut Vec<u32>, peak: &mut Vec<u32>, first: &mut Vec<u32>, level: u32, p: u32) -> u32 {
    let b = parent.len() as u32;
    parent.push(b);
    peak.push(level);
    first.push(p);
    b
}

/// Splits the foreground by a watershed of `dist` with markers chosen by their dynamics: pixels
/// are flooded from the highest distance down; where two basins meet, they stay apart when both
/// peaks stand above the meeting level by `split_depth` of their height (and at least a pixel),
/// else the lower joins the higher. Returns a basin label per pixel (`u32::MAX` = background):
/// the index of the pixel where the basin began, its first pixel at its peak level.
///
/// Each pixel holds the basin it was flooded into; the merging of basins is a union-find over
/// the basins alone, a table small enough to stay in cache, so a pixel's neighbours are read
/// from the three rows around it and never chased across the frame.
#[must_use]
pub fn watershed_split(dist: &[u32], fg: &[bool], w: usize, h: usize, split_depth: f32) -> Vec<u32> {
    const NONE: u32 = u32::MAX;
    let n = w * h;
    let (max_d, start, order) = by_level(dist, fg);
    // Per pixel, the basin it was flooded into; per basin, its parent in the union-find, its
    // peak level and its first pixel.
    let mut basin: Vec<u32> = vec![NONE; n];
    let mut parent: Vec<u32> = Vec::new();
    let mut peak: Vec<u32> = Vec::new();
    let mut first: Vec<u32> = Vec::new();
    let mut roots: Vec<u32> = Vec::with_capacity(8);
    for level in (0..=max_d).rev() {
        let level32 = level as u32;
        for &p in &order[start[level]..start[level + 1]] {
            let i = p as usize;
            let (x, y) = (i % w, i / w);
            if x > 0 && y > 0 && x + 1 < w && y + 1 < h {
                // Inside the frame, most pixels have no labelled neighbour or one basin all round:
                // tested without a branch per neighbour.
                let around = [
                    basin[i - w - 1],
                    basin[i - w],
                    basin[i - w + 1],
                    basin[i - 1],
                    basin[i + 1],
                    basin[i + w - 1],
                    basin[i + w],
                    basin[i + w + 1],
                ];
                let least = around.iter().copied().fold(NONE, u32::min);
                if around.iter().all(|&b| b == least || b == NONE) {
                    basin[i] = if least == NONE {
                        new_basin(&mut parent, &mut peak, &mut first, level32, p)
                    } else {
                        root(&mut parent, least)
                    };
                    continue;
                }
            }
            roots.clear();
            for q in neighbours(i, w, h) {
                let b = basin[q];
                if b != NONE {
                    let r = root(&mut parent, b);
                    if !roots.contains(&r) {
                        roots.push(r);
                    }
                }
            }
            let Some(&only) = roots.first() else {
                basin[i] = new_basin(&mut parent, &mut peak, &mut first, level32, p);
                continue;
            };
            let top =
                if roots.len() == 1 { only } else { join_at(&mut roots, &mut parent, &peak, level32, split_depth) };
            basin[i] = top;
        }
    }
    // Every basin's label is its root's first pixel.
    let label: Vec<u32> = (0..parent.len() as u32).map(|b| first[root(&mut parent, b) as usize]).collect();
    for b in &mut basin {
        if *b != NONE {
            *b = label[*b as usize];
        }
    }
    basin
}

#[derive(Clone, Copy)]
struct Acc {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    n: u64,
    sx: f64,
    sy: f64,
    sal: f64,
    sal_max: f32,
    z: f64,
    z_max: f32,
    signed: f64,
    dark: u64,
    chroma: f64,
    // Signed contrast per half: left, right, top, bottom (sums and counts).
    halves: [(f64, u64); 4],
}

/// A kept basin's accumulator and its shading: the signed-contrast differences (right less
/// left, bottom less top) inside it and in its ring, the largest difference between opposite
/// halves, and the ring's contrast and signed contrast.
#[derive(Clone, Copy)]
struct Kept {
    k: usize,
    inside: [f64; 2],
    asymmetry: f64,
    ring_dir: [f64; 2],
    ring: f64,
    ring_signed: f64,
}

/// The mean of each half's (sum, count): left, right, top, bottom; 0 for an empty half.
fn half_means(halves: &[(f64, u64); 4]) -> [f64; 4] {
    halves.map(|(s, n)| if n > 0 { s / n as f64 } else { 0.0 })
}

/// One candidate per basin within the area limits, with its statistics and features.
#[allow(clippy::too_many_arguments)]
fn gather(
    basins: &[u32],
    maps: &InstanceMaps,
    saliency: &Plane,
    height: Option<&Plane>,
    w: usize,
    h: usize,
    min_area: u32,
    max_area: u64,
    drop_top_band: bool,
    ids: &mut Vec<u32>,
    slot: &mut [u32],
) -> Vec<Candidate> {
    const NONE: u32 = u32::MAX;
    // Basin labels are pixel indices (below 3 w h: three label spaces): a dense table, `slot`
    // (3 w h entries, all NONE on entry), maps each to its accumulator. It is kept between calls
    // and left all NONE again at the end, so it is neither allocated nor cleared per frame.
    let mut accs: Vec<Acc> = Vec::new();
    // The basin of each accumulator, in the order of their first pixels.
    let mut labels: Vec<u32> = Vec::new();
    let mut heights: Vec<Vec<f32>> = Vec::new();
    let has_sal = saliency.width() == w && saliency.height() == h;
    let (z, sg, ch) = (maps.contrast.data(), maps.signed.data(), maps.chroma.data());
    // Each pass takes a row's runs of one basin at a time, the run's accumulator held in
    // registers; within an accumulator the pixels are still added one by one in raster order, so
    // the sums are those of a pass pixel by pixel, to the bit.
    for_row_runs(basins, w, |y, xs, xe, b| {
        let row = y * w;
        if slot[b as usize] == NONE {
            slot[b as usize] = accs.len() as u32;
            labels.push(b);
            accs.push(Acc {
                x0: u32::MAX,
                y0: u32::MAX,
                x1: 0,
                y1: 0,
                n: 0,
                sx: 0.0,
                sy: 0.0,
                sal: 0.0,
                sal_max: 0.0,
                z: 0.0,
                z_max: 0.0,
                signed: 0.0,
                dark: 0,
                chroma: 0.0,
                halves: [(0.0, 0); 4],
            });
            heights.push(Vec::new());
        }
        let k = slot[b as usize] as usize;
        let mut a = accs[k];
        let (x0, x1, yy) = (xs as u32, xe as u32 - 1, y as u32);
        a.x0 = a.x0.min(x0);
        a.y0 = a.y0.min(yy);
        a.x1 = a.x1.max(x1);
        a.y1 = a.y1.max(yy);
        let len = (xe - xs) as u64;
        a.n += len;
        // Sums of whole numbers, exact in f64 whatever their order.
        a.sx += (xs as u64 * len + len * (len - 1) / 2) as f64;
        a.sy += (y as u64 * len) as f64;
        let span = row + xs..row + xe;
        // One loop for every sum, so that their chains of additions overlap.
        let planes = z[span.clone()].iter().zip(&sg[span.clone()]).zip(&ch[span.clone()]);
        if has_sal {
            for (((&zv, &sv), &cv), &v) in planes.zip(&saliency.data()[span.clone()]) {
                a.sal += f64::from(v);
                a.sal_max = a.sal_max.max(v);
                a.z += f64::from(zv);
                a.z_max = a.z_max.max(zv);
                a.signed += f64::from(sv);
                a.dark += u64::from(sv < 0.0);
                a.chroma += f64::from(cv);
            }
        } else {
            for ((&zv, &sv), &cv) in planes {
                a.z += f64::from(zv);
                a.z_max = a.z_max.max(zv);
                a.signed += f64::from(sv);
                a.dark += u64::from(sv < 0.0);
                a.chroma += f64::from(cv);
            }
        }
        if let Some(p) = height {
            heights[k].extend(p.data()[span].iter().copied().filter(|v| v.is_finite()));
        }
        accs[k] = a;
    });
    // Second pass for the halves (needs the boxes).
    for_row_runs(basins, w, |y, xs, xe, b| {
        let row = y * w;
        let k = slot[b as usize] as usize;
        let mut halves = accs[k].halves;
        let (cx2, cy2) = (accs[k].x0 + accs[k].x1, accs[k].y0 + accs[k].y1);
        let hy = 2 + usize::from(2 * y as u32 >= cy2);
        for (x, &v) in (xs..xe).zip(&sg[row + xs..row + xe]) {
            let v = f64::from(v);
            let hx = usize::from(2 * x as u32 >= cx2);
            halves[hx].0 += v;
            halves[hx].1 += 1;
            halves[hy].0 += v;
            halves[hy].1 += 1;
        }
        accs[k].halves = halves;
    });
    // Keep order stable: raster order of each basin's first pixel.
    let order: Vec<(u32, usize)> = labels.iter().enumerate().map(|(k, &b)| (b, k)).collect();
    let mut keep: Vec<Option<usize>> = vec![None; accs.len()];
    // Each kept candidate's shading (brighter half's side, inside and in its ring), for the
    // frame's sun direction.
    let mut kept: Vec<Kept> = Vec::new();
    for &(basin, k) in &order {
        let a = accs[k];
        if a.n < u64::from(min_area) || a.n > max_area.max(1) {
            continue;
        }
        if drop_top_band && a.y0 == 0 && a.x0 == 0 && a.x1 as usize + 1 == w {
            continue;
        }
        keep[k] = Some(kept.len());
        let [l, r, t, b] = half_means(&a.halves);
        let (bw, bh) = (a.x1 - a.x0 + 1, a.y1 - a.y0 + 1);
        let (ring, ring_signed, ring_dir) = ring_contrast(z, sg, basins, basin, w, h, [a.x0, a.y0, bw, bh]);
        let asymmetry = (l - r).abs().max((t - b).abs());
        kept.push(Kept { k, inside: [r - l, b - t], asymmetry, ring_dir, ring, ring_signed });
    }
    // The sun's side in the image: the sum of every candidate's shading, inside and around it.
    // Sand texture points every way and cancels; rocks agree. Each candidate is read against
    // the sum of the others, so its own shading does not set the direction it is measured on.
    let total =
        kept.iter().fold([0.0f64; 2], |s, c| [s[0] + c.inside[0] + c.ring_dir[0], s[1] + c.inside[1] + c.ring_dir[1]]);
    let mut out = Vec::with_capacity(kept.len());
    for &Kept { k, inside, asymmetry, ring_dir, ring, ring_signed } in &kept {
        let a = accs[k];
        let n = a.n as f64;
        let (bw, bh) = (a.x1 - a.x0 + 1, a.y1 - a.y0 + 1);
        let others = [total[0] - inside[0] - ring_dir[0], total[1] - inside[1] - ring_dir[1]];
        let norm = others[0].hypot(others[1]);
        let along = |v: [f64; 2]| if norm > 1e-9 { (v[0] * others[0] + v[1] * others[1]) / norm } else { 0.0 };
        let (peak_height_m, mean_height_m) = height_stats(&mut heights[k]);
        let features = super::score::features(&super::score::Stats {
            area_px: n,
            image_px: (w * h) as f64,
            mean_z: a.z / n,
            max_z: f64::from(a.z_max),
            mean_signed: a.signed / n,
            dark_share: a.dark as f64 / n,
            mean_chroma: a.chroma / n,
            mean_saliency: a.sal / n,
            max_saliency: f64::from(a.sal_max),
            fill: n / (f64::from(bw) * f64::from(bh)),
            aspect: f64::from(bw.min(bh)) / f64::from(bw.max(bh)),
            ring_z: ring,
            ring_signed,
            asymmetry,
            peak_height_m,
            mean_height_m,
            sun_shading: along(inside),
            sun_ring: along(ring_dir),
        });
        out.push(Candidate {
            bbox: [a.x0, a.y0, bw, bh],
            area_px: a.n as u32,
            centroid_px: [(a.sx / n) as f32, (a.sy / n) as f32],
            saliency: (a.sal / n) as f32,
            outline: Vec::new(),
            features,
        });
    }
    ids.clear();
    ids.resize(w * h, 0);
    // The two ends of each row of each candidate are all the hull needs.
    let mut points: Vec<Vec<[u32; 2]>> = vec![Vec::new(); out.len()];
    let mut span: Vec<Option<(u32, u32, u32)>> = vec![None; out.len()]; // (y, x_min, x_max)
    for_row_runs(basins, w, |y, xs, xe, b| {
        let row = y * w;
        let Some(c) = keep[slot[b as usize] as usize] else { return };
        ids[row + xs..row + xe].fill(c as u32 + 1);
        let (y, x0, x1) = (y as u32, xs as u32, xe as u32 - 1);
        match &mut span[c] {
            Some((sy, _, end)) if *sy == y => *end = x1,
            s => {
                if let Some((sy, a, b)) = *s {
                    points[c].extend([[a, sy], [b, sy]]);
                }
                *s = Some((y, x0, x1));
            }
        }
    });
    for (c, s) in span.iter().enumerate() {
        if let Some((sy, x0, x1)) = *s {
            points[c].extend([[x0, sy], [x1, sy]]);
        }
    }
    for (c, pts) in out.iter_mut().zip(points) {
        c.outline = convex_hull(pts);
    }
    for &b in &labels {
        slot[b as usize] = NONE;
    }
    out
}

/// `f(row, start, end, basin)` for the runs of one basin in each row of a frame `w` wide of basin
/// labels, background left out, `end` exclusive.
/// (Nested loops: a flattened iterator measured about a millisecond slower on a weight change,
/// two alternated runs.)
fn for_row_runs(basins: &[u32], w: usize, mut f: impl FnMut(usize, usize, usize, u32)) {
    for (y, row) in basins.chunks(w.max(1)).enumerate() {
        for (xs, xe, b) in basin_runs(row) {
            f(y, xs, xe, b);
        }
    }
}

/// The runs of one basin in a row (or a frame) of basin labels, background left out:
/// `(start, end, basin)` with `end` exclusive.
fn basin_runs(row: &[u32]) -> impl Iterator<Item = (usize, usize, u32)> + '_ {
    let mut x = 0;
    // Eight labels at a time while they are all the same (one comparison of a vector), then one
    // at a time.
    let skip = |x: &mut usize, b: u32| {
        while *x + 8 <= row.len() && row[*x..*x + 8].iter().all(|&v| v == b) {
            *x += 8;
        }
        while *x < row.len() && row[*x] == b {
            *x += 1;
        }
    };
    std::iter::from_fn(move || {
        skip(&mut x, u32::MAX);
        if x == row.len() {
            return None;
        }
        let (start, b) = (x, row[x]);
        skip(&mut x, b);
        Some((start, x, b))
    })
}

/// The 95th percentile and the mean of a candidate's known heights (m); zeros when none is known.
fn height_stats(hs: &mut [f32]) -> (f64, f64) {
    if hs.is_empty() {
        return (0.0, 0.0);
    }
    hs.sort_by(f32::total_cmp);
    let k = ((hs.len() - 1) as f64 * 0.95).round() as usize;
    let mean = hs.iter().map(|&v| f64::from(v)).sum::<f64>() / hs.len() as f64;
    (f64::from(hs[k]), mean)
}

/// Mean contrast and mean signed contrast over the ring of pixels in the box grown by half its
/// size on each side, outside its own pixels: the first is low on clean sand and high in
/// texture; the second tells a shadow beside a lit rock (bright ring) from a rock beside its
/// own shadow (dark ring). Third, the ring's brighter side: its right half's mean signed
/// contrast less its left half's, and its bottom half's less its top half's (a rock's cast
/// shadow darkens the side away from the sun).
fn ring_contrast(
    z: &[f32],
    sg: &[f32],
    basins: &[u32],
    own: u32,
    w: usize,
    h: usize,
    bbox: [u32; 4],
) -> (f64, f64, [f64; 2]) {
    let [x, y, bw, bh] = bbox.map(|v| v as usize);
    let (mx, my) = (bw.div_ceil(2).max(2), bh.div_ceil(2).max(2));
    let (x0, y0) = (x.saturating_sub(mx), y.saturating_sub(my));
    let (x1, y1) = ((x + bw + mx).min(w), (y + bh + my).min(h));
    // Twice the box centre, to split the ring into halves without rounding.
    let (cx2, cy2) = (2 * x + bw, 2 * y + bh);
    let (mut s, mut ss, mut n) = (0.0f64, 0.0f64, 0u64);
    // Signed contrast per half: left, right, top, bottom (sums and counts).
    let mut halves = [(0.0f64, 0u64); 4];
    // Sample every other pixel: the ring of a large rock is large.
    for yy in (y0..y1).step_by(2) {
        let hy = 2 + usize::from(2 * yy + 1 >= cy2);
        for xx in (x0..x1).step_by(2) {
            let i = yy * w + xx;
            if basins[i] != own {
                let v = f64::from(sg[i]);
                s += f64::from(z[i]);
                ss += v;
                n += 1;
                let hx = usize::from(2 * xx + 1 >= cx2);
                halves[hx].0 += v;
                halves[hx].1 += 1;
                halves[hy].0 += v;
                halves[hy].1 += 1;
            }
        }
    }
    let [l, r, t, b] = half_means(&halves);
    let dir = [r - l, b - t];
    if n == 0 { (0.0, 0.0, dir) } else { (s / n as f64, ss / n as f64, dir) }
}

/// Andrew's monotone chain; `pts` need not be sorted. The corners in order around the hull,
/// starting at the leftmost (then topmost) point and going right along the top first.
#[must_use]
pub fn convex_hull(mut pts: Vec<[u32; 2]>) -> Vec<[u32; 2]> {
    pts.sort_unstable();
    pts.dedup();
    if pts.len() <= 2 {
        return pts;
    }
    let cross = |o: [u32; 2], a: [u32; 2], b: [u32; 2]| -> i64 {
        let (ox, oy) = (i64::from(o[0]), i64::from(o[1]));
        (i64::from(a[0]) - ox) * (i64::from(b[1]) - oy) - (i64::from(a[1]) - oy) * (i64::from(b[0]) - ox)
    };
    let mut hull: Vec<[u32; 2]> = Vec::with_capacity(pts.len() * 2);
    for &p in &pts {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower = hull.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while hull.len() >= lower && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_contrast_row_is_the_plain_arithmetic_of_its_background_and_spread() {
        fn refs(a: &[Vec<f32>; 3]) -> [&[f32]; 3] {
            [a[0].as_slice(), a[1].as_slice(), a[2].as_slice()]
        }
        // Whichever build of it runs here (AVX2 or the baseline), the same bits as the formula.
        let w = 37;
        let v = |seed: usize, scale: f32, off: f32| -> Vec<f32> {
            (0..w).map(|x| ((x * 7919 + seed * 104_729) % 1000) as f32 / 1000.0 * scale + off).collect()
        };
        let (s, b, p) = (
            [v(1, 1.0, 0.0), v(2, 1.0, 0.0), v(3, 1.0, 0.0)],
            [v(4, 0.8, 0.1), v(5, 0.8, 0.1), v(6, 0.8, 0.1)],
            [v(7, 0.2, 0.01), v(8, 0.2, 0.01), v(9, 0.2, 0.01)],
        );
        let keep: Vec<f32> = (0..w).map(|x| f32::from(u8::from(x % 5 != 3))).collect();
        let (mut contrast, mut signed, mut chroma) = (vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]);
        contrast_row(refs(&s), refs(&b), refs(&p), &keep, &mut contrast, Some((&mut signed, &mut chroma)));
        for i in 0..w {
            let z = |c: usize| (s[c][i] - b[c][i]) / p[c][i] * keep[i];
            let (z0, z1, z2) = (z(0), z(1), z(2));
            assert_eq!(contrast[i].to_bits(), ((z0 * z0 + z1 * z1 + z2 * z2) / 3.0).sqrt().to_bits());
            assert_eq!(signed[i].to_bits(), ((z0 + z1 + z2) / 3.0).to_bits());
            assert_eq!(chroma[i].to_bits(), (z0 - z2).abs().to_bits());
        }
    }

    #[test]
    fn block_sums_by_columns_equal_the_sums_a_block_at_a_time() {
        // Sizes that leave partial blocks at the right and bottom edges.
        for (w, h) in [(10usize, 7usize), (16, 8), (3, 5), (17, 1)] {
            let v: Vec<f32> = (0..w * h).map(|i| ((i * 37) % 23) as f32 / 7.0).collect();
            let k: Vec<f32> = (0..w * h).map(|i| f32::from(u8::from(i % 5 != 2))).collect();
            // The reference: each block's sum in raster order within each of its rows, rows in
            // order, then the mean over the block's area; the sums down the columns first agree
            // to the rounding of a few additions.
            let reference = |f: &dyn Fn(usize) -> f32| -> Vec<f32> {
                let (sw, sh) = (w.div_ceil(4), h.div_ceil(4));
                let mut out = vec![0.0f32; sw * sh];
                for y in 0..h {
                    for bx in 0..sw {
                        let acc = (bx * 4..(bx * 4 + 4).min(w)).fold(0.0f32, |a, x| a + f(y * w + x));
                        out[(y / 4) * sw + bx] += acc;
                    }
                }
                for by in 0..sh {
                    for bx in 0..sw {
                        out[by * sw + bx] /= (((h - by * 4).min(4)) * ((w - bx * 4).min(4))) as f32;
                    }
                }
                out
            };
            let mut d = Plane::default();
            decimate(&v, w, h, Some(&k), &mut d);
            let close = |got: &[f32], want: &[f32], what: &str| {
                assert_eq!(got.len(), want.len(), "{w}x{h} {what}");
                for (g, r) in got.iter().zip(want) {
                    assert!((g - r).abs() <= 1e-5 * r.abs().max(1.0), "{w}x{h} {what}: {g} against {r}");
                }
            };
            close(d.data(), &reference(&|i| v[i] * k[i]), "weighted");
            decimate(&v, w, h, None, &mut d);
            close(d.data(), &reference(&|i| v[i]), "plain");
            let mut bg = Plane::default();
            bg.reshape(w.div_ceil(4), h.div_ceil(4));
            for (i, b) in bg.data_mut().iter_mut().enumerate() {
                *b = i as f32 * 0.3;
            }
            let mut sq = Plane::default();
            sq.reshape(w.div_ceil(4), h.div_ceil(4));
            decimate_sq_residual(&v, &k, w, h, &bg, &mut sq);
            let sw = w.div_ceil(4);
            let want = reference(&|i| {
                let b = bg.data()[(i / w / 4) * sw + (i % w) / 4];
                let dv = v[i] - b;
                k[i] * dv * dv
            });
            close(sq.data(), &want, "squared residual");
        }
    }

    /// Labels the 8-connected regions of `fg` into `labels` (1, 2, …; 0 = background) and returns
    /// each region's pixels, in order of their first pixel.
    fn regions(fg: &[bool], w: usize, h: usize, labels: &mut Vec<u32>) -> Vec<Vec<usize>> {
        labels.clear();
        labels.resize(w * h, 0);
        let mut out = Vec::new();
        for start in 0..w * h {
            if !fg[start] || labels[start] != 0 {
                continue;
            }
            let id = out.len() as u32 + 1;
            let mut region = vec![start];
            labels[start] = id;
            let mut k = 0;
            while k < region.len() {
                let i = region[k];
                k += 1;
                for n in neighbours(i, w, h) {
                    if fg[n] && labels[n] == 0 {
                        labels[n] = id;
                        region.push(n);
                    }
                }
            }
            out.push(region);
        }
        out
    }

    #[test]
    fn regions_touching_the_salient_pixels_are_kept_as_the_flood_fill_kept_them() {
        let mut seed = 99u64;
        let mut next = || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (seed >> 33) as f64 / f64::from(1u32 << 31)
        };
        for case in 0..200 {
            let (w, h) = (1 + case % 41, 1 + (case * 5) % 31);
            let fg: Vec<bool> = (0..w * h).map(|_| next() < 0.45).collect();
            let salient: Vec<u8> = (0..w * h).map(|_| u8::from(next() < 0.03)).collect();
            let mut runs = fg.clone();
            keep_touching(&mut runs, &salient, w, h);
            let mut flood = fg.clone();
            for region in regions(&fg, w, h, &mut Vec::new()) {
                if !region.iter().any(|&i| salient[i] != 0) {
                    for i in region {
                        flood[i] = false;
                    }
                }
            }
            assert_eq!(runs, flood, "{w}x{h}");
        }
    }

    /// The watershed that [`watershed_split`] replaced, its union-find over pixels, as the reference.
    fn watershed_by_pixels(dist: &[u32], fg: &[bool], w: usize, h: usize, split_depth: f32) -> Vec<u32> {
        const NONE: u32 = u32::MAX;
        let n = w * h;
        let (max_d, start, order) = by_level(dist, fg);
        let mut parent: Vec<u32> = vec![NONE; n];
        let mut peak: Vec<u32> = vec![0; n];
        let mut roots: Vec<u32> = Vec::with_capacity(8);
        for level in (0..=max_d).rev() {
            for &p in &order[start[level]..start[level + 1]] {
                let level = level as u32;
                roots.clear();
                for q in neighbours(p as usize, w, h) {
                    if parent[q] != NONE {
                        let r = root(&mut parent, q as u32);
                        if !roots.contains(&r) {
                            roots.push(r);
                        }
                    }
                }
                parent[p as usize] = p;
                if roots.is_empty() {
                    peak[p as usize] = level;
                    continue;
                }
                parent[p as usize] = join_at(&mut roots, &mut parent, &peak, level, split_depth);
            }
        }
        let mut out = vec![NONE; n];
        for i in 0..n {
            if parent[i] != NONE {
                out[i] = root(&mut parent, i as u32);
            }
        }
        out
    }

    /// The pixel-by-pixel flood fill that [`fill_holes`] replaced, as the reference.
    fn fill_holes_by_pixels(fg: &[bool], w: usize, h: usize, max_hole: usize) -> Vec<bool> {
        // On a grid padded by one pixel all round, so a pixel's four neighbours need no bounds
        // checks and a region reaches the border when it meets the padding.
        const OPEN: u8 = 0;
        const TAKEN: u8 = 1;
        const PAD: u8 = 2;
        let mut out = fg.to_vec();
        let pw = w + 2;
        let mut state = vec![PAD; pw * (h + 2)];
        for y in 0..h {
            for (s, &f) in state[(y + 1) * pw + 1..(y + 1) * pw + 1 + w].iter_mut().zip(&fg[y * w..(y + 1) * w]) {
                *s = if f { TAKEN } else { OPEN };
            }
        }
        let mut region: Vec<usize> = Vec::new();
        for start in 0..state.len() {
            if state[start] != OPEN {
                continue;
            }
            region.clear();
            region.push(start);
            state[start] = TAKEN;
            let mut k = 0;
            let mut touches_border = false;
            while k < region.len() {
                let p = region[k];
                k += 1;
                for q in [p - 1, p + 1, p - pw, p + pw] {
                    match state[q] {
                        OPEN => {
                            state[q] = TAKEN;
                            region.push(q);
                        }
                        PAD => touches_border = true,
                        _ => {}
                    }
                }
            }
            if !touches_border && region.len() <= max_hole {
                for &p in &region {
                    out[(p / pw - 1) * w + p % pw - 1] = true;
                }
            }
        }
        out
    }

    /// Hysteresis and the trim to the region's edge as they were, pixel by pixel: the
    /// reference for [`hysteresis_trimmed`].
    fn hysteresis_by_pixels(z: &[f32], w: usize, h: usize, high: f32, low: f32, share: f32) -> Vec<bool> {
        let mut out = vec![false; w * h];
        let mut stack: Vec<usize> = (0..w * h).filter(|&i| z[i] >= high).collect();
        for &i in &stack {
            out[i] = true;
        }
        while let Some(i) = stack.pop() {
            for n in neighbours(i, w, h) {
                if !out[n] && z[n] >= low {
                    out[n] = true;
                    stack.push(n);
                }
            }
        }
        trim_to_edge(&mut out, z, w, h, share, &mut Vec::new());
        out
    }

    /// Keeps, in each region, the pixels whose contrast is at least `share` of the region's peak:
    /// the rock's own boundary at its half-contrast level, not where the light smoothing and the
    /// sand's calm let a faint halo pass the growing threshold.
    fn trim_to_edge(fg: &mut [bool], z: &[f32], w: usize, h: usize, share: f32, labels: &mut Vec<u32>) {
        if share <= 0.0 {
            return;
        }
        for region in regions(fg, w, h, labels) {
            let peak = region.iter().map(|&i| z[i]).fold(0.0f32, f32::max);
            for i in region {
                if z[i] < share * peak {
                    fg[i] = false;
                }
            }
        }
    }

    #[test]
    fn hysteresis_on_runs_grows_and_trims_as_the_flood_fill_did() {
        let mut seed = 777u64;
        for case in 0..200 {
            let (w, h) = (1 + case % 41, 1 + (case * 5) % 31);
            let z: Vec<f32> = (0..w * h)
                .map(|_| {
                    seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                    (seed >> 40) as f32 / (1u64 << 24) as f32 * 6.0
                })
                .collect();
            for (high, low, share) in [(4.0, 2.0, 0.0), (4.0, 2.0, 0.3), (5.5, 1.0, 0.5), (3.0, 3.0, 0.9)] {
                assert_eq!(
                    hysteresis_trimmed(&z, w, h, high, low, share),
                    hysteresis_by_pixels(&z, w, h, high, low, share),
                    "{w}x{h} {high} {low} {share}"
                );
            }
        }
    }

    #[test]
    fn holes_are_filled_as_the_flood_fill_fills_them() {
        let mut seed = 12345u64;
        for case in 0..200 {
            let (w, h) = (1 + case % 37, 1 + (case * 7) % 29);
            let density = [0.2, 0.45, 0.6, 0.8][case % 4];
            let fg: Vec<bool> = (0..w * h)
                .map(|_| {
                    seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                    ((seed >> 33) as f64 / f64::from(1u32 << 31)) < density
                })
                .collect();
            for max_hole in [0, 1, 3, 10, w * h] {
                assert_eq!(
                    fill_holes(&fg, w, h, max_hole),
                    fill_holes_by_pixels(&fg, w, h, max_hole),
                    "{w}x{h} {max_hole}"
                );
            }
        }
    }

    fn disc(x: f32, y: f32, cx: f32, cy: f32, r: f32) -> bool {
        (x - cx).powi(2) + (y - cy).powi(2) <= r * r
    }

    /// Sand with a little texture, and dark discs.
    fn scene(w: usize, h: usize, discs: &[(f32, f32, f32)]) -> RgbPlanes {
        RgbPlanes::from_fn(w, h, |x, y| {
            let n = (((x * 7919 + y * 104_729) % 97) as f32 / 97.0 - 0.5) * 0.03;
            if discs.iter().any(|&(cx, cy, r)| disc(x as f32, y as f32, cx, cy, r)) {
                [0.35 + n, 0.28 + n, 0.25 + n]
            } else {
                [0.7 + n, 0.55 + n, 0.42 + n]
            }
        })
    }

    fn run(img: &RgbPlanes, params: &InstanceParams) -> Vec<Candidate> {
        let mut f = InstanceFinder::default();
        let mut maps = InstanceMaps::default();
        f.contrast(img, params, None, &mut maps);
        let mut ids = Vec::new();
        f.candidates(&maps, &Plane::default(), &BinaryMap::default(), None, params, &mut ids)
    }

    /// A dome under a low sun from the left: its lit half bright, a terminator band as bright as
    /// the sand, its shaded half dark, and a cast shadow reaching far to the right of it.
    fn low_sun_dome(w: usize, h: usize, cx: f32, cy: f32, r: f32) -> RgbPlanes {
        RgbPlanes::from_fn(w, h, |x, y| {
            let n = (((x * 7919 + y * 104_729) % 97) as f32 / 97.0 - 0.5) * 0.03;
            let (fx, fy) = (x as f32, y as f32);
            let sand = [0.6 + n, 0.47 + n, 0.36 + n];
            if disc(fx, fy, cx, cy, r) {
                let u = fx - cx; // -r (lit limb) … r (shaded limb)
                if u < -1.5 {
                    [0.85 + n, 0.7 + n, 0.58 + n]
                } else if u <= 1.5 {
                    sand
                } else {
                    [0.3 + n, 0.25 + n, 0.2 + n]
                }
            } else if fx > cx && fx < cx + 4.0 * r && (fy - cy).abs() < r * 0.8 {
                [0.4 + n, 0.32 + n, 0.26 + n] // the cast shadow, lighter than the shaded face
            } else {
                sand
            }
        })
    }

    #[test]
    fn the_shaded_face_joins_its_lit_face_and_the_cast_shadow_stays_out() {
        let (cx, r) = (60.0, 9.0);
        let img = low_sun_dome(160, 120, cx, 60.0, r);
        let lit_only = run(&img, &InstanceParams { enabled: true, ..InstanceParams::default() });
        let lit = lit_only.iter().find(|c| c.bbox[0] <= cx as u32 && c.bbox[0] + c.bbox[2] <= cx as u32 + 1);
        let lit = lit.expect("the lit half is a candidate");
        assert!(lit.bbox[2] as f32 <= r + 1.0, "without the join the lit half alone: {:?}", lit.bbox);
        let joined = run(&img, &InstanceParams { enabled: true, shade_join: 1.0, ..InstanceParams::default() });
        let rock = joined.iter().find(|c| c.bbox[0] <= (cx - r + 1.0) as u32).expect("the rock is a candidate");
        let width = rock.bbox[2] as f32;
        assert!((width - 2.0 * r - 1.0).abs() <= 2.0, "the joined box spans the dome: {:?}", rock.bbox);
        let shadow = lit_only.iter().any(|c| c.bbox[0] as f32 >= cx && c.bbox[2] as f32 > 2.0 * r);
        assert!(shadow, "without the join the cast shadow is a candidate of its own: {lit_only:?}");
        assert_eq!(joined.len(), 1, "with it, what is left of the shadow is dropped: {joined:?}");
    }

    /// A rounded rock under a low sun from the left: its shading runs smoothly from its lit limb
    /// through the sand's brightness to its shaded limb, and its cast shadow reaches to the right.
    fn smooth_dome(w: usize, h: usize, cx: f32, cy: f32, r: f32) -> RgbPlanes {
        RgbPlanes::from_fn(w, h, |x, y| {
            let n = (((x * 7919 + y * 104_729) % 97) as f32 / 97.0 - 0.5) * 0.03;
            let (fx, fy) = (x as f32, y as f32);
            if disc(fx, fy, cx, cy, r) {
                let s = -0.28 * (fx - cx) / r; // +0.28 at the lit limb, -0.28 at the shaded one
                [0.6 + s + n, 0.47 + s + n, 0.36 + s + n]
            } else if fx > cx && fx < cx + 3.0 * r && (fy - cy).abs() < r * 0.8 {
                [0.42 + n, 0.33 + n, 0.25 + n]
            } else {
                [0.6 + n, 0.47 + n, 0.36 + n]
            }
        })
    }

    #[test]
    fn a_lit_face_crosses_a_smooth_terminator_band_to_its_shaded_face() {
        let (cx, r) = (60.0, 12.0);
        let img = smooth_dome(200, 120, cx, 60.0, r);
        let joined = InstanceParams { enabled: true, shade_join: 1.0, ..InstanceParams::default() };
        // The trim leaves a band wider than the join's gap in the middle: two pieces.
        let apart = run(&img, &joined);
        let lit = apart.iter().find(|c| c.bbox[0] + c.bbox[2] <= cx as u32);
        assert!(lit.is_some(), "without the band the lit face is a candidate of its own: {apart:?}");
        let banded = run(&img, &InstanceParams { shade_band: 1.0, ..joined });
        let rock = banded.iter().find(|c| c.bbox[0] <= (cx - r + 1.0) as u32).expect("the rock is a candidate");
        let width = rock.bbox[2] as f32;
        assert!((width - 2.0 * r - 1.0).abs() <= 2.0, "the box spans the dome: {rock:?} of {banded:?}");
        assert_eq!(banded.len(), 1, "one candidate, what is left of the shadow dropped: {banded:?}");
    }

    #[test]
    fn with_shade_side_a_lit_face_claims_the_dark_beyond_its_terminator_only() {
        // A lit face (x 20-29) brightest at its left limb, darkening to the right; its shaded face
        // (x 32-41) beyond a 2 px gap on the right, and a neighbour's cast shadow (x 8-17) the
        // same gap away on its sunlit left.
        let (w, h) = (50usize, 20usize);
        let (mut basins, mut signed) = (vec![u32::MAX; w * h], vec![0.0f32; w * h]);
        for y in 5..15 {
            for x in 8..42 {
                let i = y * w + x;
                let (label, v) = match x {
                    8..18 => (5 * w + 8, -6.0),
                    20..30 => (5 * w + 20, 12.0 - (x - 20) as f32),
                    32..42 => (5 * w + 32, -6.0),
                    _ => continue,
                };
                basins[i] = label as u32;
                signed[i] = v;
            }
        }
        let fg: Vec<bool> = basins.iter().map(|&b| b != u32::MAX).collect();
        let dist = chamfer_distance(&fg, w, h);
        let run = |side: bool| {
            let mut b = basins.clone();
            let reach = ShadeReach { join: 2.0, lit_z: 5.0, band: 0.0, side };
            join_shaded(&mut b, &dist, &signed, w, h, reach, None, &mut JoinScratch::default());
            b
        };
        let lit = (5 * w + 20) as u32;
        let both = run(false);
        assert_eq!(both[10 * w + 33], lit, "the shaded face joins the lit face");
        assert_ne!(both[10 * w + 16], (5 * w + 8) as u32, "without the side rule the shadow is taken too");
        let one = run(true);
        assert_eq!(one[10 * w + 33], lit, "the shaded face joins the lit face");
        assert_eq!(one[10 * w + 16], (5 * w + 8) as u32, "the neighbour's shadow on the sunlit side stays");
    }

    #[test]
    fn a_region_lit_and_dark_is_cut_by_sign_and_the_join_gives_the_dark_to_the_nearest_lit_face() {
        // Basin A: a big rock's lit face (x 10-29) grown together with its cast shadow (x 30-69),
        // rows 10-29, lit on the whole (a bright basin: no other lit face may take from it).
        // Basin B: a small rock's lit face (x 72-81, rows 18-27) two pixels beyond the shadow's
        // end, where its own shaded flank lies in the shadow. Basin C: a dark rock
        // with a few lit pixels (under the share), and basin D: a dark rock.
        let (w, h) = (120usize, 60usize);
        let (mut basins, mut signed) = (vec![u32::MAX; w * h], vec![0.0f32; w * h]);
        let (a, b, c, d) = (10 * w + 10, 18 * w + 72, 40 * w + 10, 40 * w + 40);
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let (label, v) = match (x, y) {
                    (10..30, 10..30) => (a, 12.0),
                    (30..70, 10..30) => (a, -5.0),
                    (72..82, 18..28) => (b, 8.0),
                    (10..20, 40..50) => (c, if x == 10 && y < 42 { 8.0 } else { -8.0 }),
                    (40..50, 40..50) => (d, -8.0),
                    _ => continue,
                };
                basins[i] = label as u32;
                signed[i] = v;
            }
        }
        let fg: Vec<bool> = basins.iter().map(|&l| l != u32::MAX).collect();
        let dist = chamfer_distance(&fg, w, h);
        let mut cut = basins.clone();
        split_by_sign(&mut cut, &signed, 5.0, 0.1, &mut Vec::new());
        let shadow = cut[20 * w + 40];
        assert_eq!(cut[20 * w + 15], a as u32, "the lit face keeps the label");
        assert!(shadow != a as u32 && shadow != u32::MAX, "the shadow is a basin of its own");
        assert!((30..70).all(|x| cut[20 * w + x] == shadow));
        for (i, (&before, &after)) in basins.iter().zip(&cut).enumerate() {
            if before != a as u32 {
                assert_eq!(after, before, "the others keep every pixel as they were ({i})");
            }
        }
        let reach = ShadeReach { join: 1.0, lit_z: 5.0, band: 0.0, side: false };
        let join = |mut b: Vec<u32>| {
            join_shaded(&mut b, &dist, &signed, w, h, reach, None, &mut JoinScratch::default());
            b
        };
        let (whole, parted) = (join(basins.clone()), join(cut));
        let count = |v: &[u32], l: usize| v.iter().filter(|&&x| x == l as u32).count();
        assert_eq!(count(&whole, b), 100, "uncut, the small rock gets nothing of the shadow");
        assert_eq!(parted[22 * w + 68], b as u32, "cut, the shadow's end beside it is its flank");
        assert_eq!(parted[22 * w + 35], a as u32, "and the part beside the big rock is the big rock's");
        assert!(count(&parted, b) > 100);
        assert_eq!(parted[20 * w + 56], u32::MAX, "what neither reaches is the cast shadow, dropped");
    }

    #[test]
    fn a_rock_the_bottom_edge_cuts_stays_whole_and_a_shadow_running_into_it_is_cut() {
        // Basin 0: what is seen of a dark dome leaving the view at the bottom edge, four rows
        // tall, thinner at its right end (it tapers as a rock and its shadow do). Basin 1: a
        // disc of radius 10 with a shadow tapering down from it into the bottom edge.
        let (w, h) = (200, 120);
        let mut basins = vec![u32::MAX; w * h];
        let mut signed = vec![0.0f32; w * h];
        for (y, (x0, x1)) in [(116, (23, 34)), (117, (21, 35)), (118, (20, 37)), (119, (20, 38))] {
            for x in x0..=x1 {
                basins[y * w + x] = 0;
                signed[y * w + x] = -3.0;
            }
        }
        for y in 0..h {
            for x in 0..w {
                let (xf, yf) = (x as f32, y as f32);
                let disc = (xf - 120.0).powi(2) + (yf - 40.0).powi(2) <= 100.0;
                let half = 10.0 * (1.0 - (yf - 40.0) / 90.0);
                if disc || (yf >= 40.0 && (xf - 120.0).abs() <= half) {
                    basins[y * w + x] = 1;
                    signed[y * w + x] = -3.0;
                }
            }
        }
        let before = basins.clone();
        cut_shadow_tails(&mut basins, &signed, w, 1.2, &mut Vec::new());
        assert_eq!(basins.iter().filter(|&&b| b == 0).count(), 64, "the cut rock keeps every pixel");
        let ys: Vec<usize> = (0..w * h).filter(|&i| basins[i] == 1).map(|i| i / w).collect();
        assert_eq!(ys.iter().min().copied(), Some(30), "the rock's far edge stays");
        let y1 = ys.iter().max().copied().unwrap_or(0);
        assert!((50..=60).contains(&y1), "the shadow cut about 1.2 widths from the wide end, at {y1}");
        assert!(before.iter().filter(|&&b| b == 1).count() > ys.len());
    }

    #[test]
    fn a_dark_rock_and_its_tapering_shadow_keep_the_rock_and_an_ellipse_stays_whole() {
        // Basin 0: a disc of radius 10 at x = 20 and, from it, a shadow that tapers from the
        // disc's width to a point at x = 90, all dark. Basin 1: a dark ellipse 60 × 20 (as wide
        // at both ends). Basin 2: the same tapering shape, lit.
        let (w, h) = (200, 120);
        let mut basins = vec![u32::MAX; w * h];
        let mut signed = vec![0.0f32; w * h];
        let teardrop = |x: f32, y: f32, cy: f32| {
            let disc = (x - 20.0).powi(2) + (y - cy).powi(2) <= 100.0;
            let half = 10.0 * (1.0 - (x - 20.0) / 70.0);
            disc || ((20.0..=90.0).contains(&x) && (y - cy).abs() <= half)
        };
        for y in 0..h {
            for x in 0..w {
                let (xf, yf, i) = (x as f32, y as f32, y * w + x);
                if yf < 40.0 && teardrop(xf, yf, 20.0) {
                    basins[i] = 0;
                    signed[i] = -3.0;
                } else if ((xf - 130.0) / 30.0).powi(2) + ((yf - 20.0) / 10.0).powi(2) <= 1.0 {
                    basins[i] = 1;
                    signed[i] = -3.0;
                } else if yf >= 60.0 && teardrop(xf, yf, 90.0) {
                    basins[i] = 2;
                    signed[i] = 3.0;
                }
            }
        }
        let before = basins.clone();
        cut_shadow_tails(&mut basins, &signed, w, 1.2, &mut Vec::new());
        let xs: Vec<usize> = (0..w * h).filter(|&i| basins[i] == 0).map(|i| i % w).collect();
        let (x0, x1) = (xs.iter().min().copied(), xs.iter().max().copied());
        assert_eq!(x0, Some(10), "the rock's far edge stays");
        let x1 = x1.unwrap_or(0);
        assert!((30..=40).contains(&x1), "cut about 1.2 widths (24 px) from the wide end, at {x1}");
        for i in 0..w * h {
            if before[i] == 1 || before[i] == 2 {
                assert_eq!(basins[i], before[i], "the ellipse and the lit shape keep every pixel");
            }
        }
    }

    #[test]
    fn two_touching_discs_split_into_two_candidates() {
        // Radius 14, centres 28 px apart: the discs touch, and the light smoothing joins them
        // into one region with a neck a few pixels tall.
        let img = scene(200, 120, &[(80.0, 60.0, 14.0), (108.0, 60.0, 14.0)]);
        let c = run(&img, &InstanceParams::default());
        assert_eq!(c.len(), 2, "{:?}", c.iter().map(|c| c.bbox).collect::<Vec<_>>());
        let mut xs: Vec<f32> = c.iter().map(|c| c.centroid_px[0]).collect();
        xs.sort_by(f32::total_cmp);
        assert!((xs[0] - 80.0).abs() < 3.0 && (xs[1] - 108.0).abs() < 3.0, "{xs:?}");
    }

    #[test]
    fn an_elongated_rock_stays_one_candidate() {
        let img = RgbPlanes::from_fn(200, 120, |x, y| {
            let (dx, dy) = ((x as f32 - 100.0) / 30.0, (y as f32 - 60.0) / 12.0);
            if dx * dx + dy * dy <= 1.0 { [0.35, 0.28, 0.25] } else { [0.7, 0.55, 0.42] }
        });
        assert_eq!(run(&img, &InstanceParams::default()).len(), 1);
    }

    #[test]
    fn a_discs_outline_lies_within_a_pixel_of_its_radius() {
        let (cx, cy, r) = (100.0, 70.0, 20.0);
        let img = scene(200, 140, &[(cx, cy, r)]);
        let c = run(&img, &InstanceParams::default());
        assert_eq!(c.len(), 1);
        let [x, y, w, h] = c[0].bbox;
        // Pixels with centres within r: 81 × 81 box at 80..=120 (2r + 1 wide).
        assert!(
            (w as f32 - (2.0 * r + 1.0)).abs() <= 2.0 && (h as f32 - (2.0 * r + 1.0)).abs() <= 2.0,
            "{:?}",
            c[0].bbox
        );
        assert!((x as f32 - (cx - r)).abs() <= 1.0 && (y as f32 - (cy - r)).abs() <= 1.0);
        for p in &c[0].outline {
            let d = ((p[0] as f32 - cx).powi(2) + (p[1] as f32 - cy).powi(2)).sqrt();
            assert!((d - r).abs() <= 1.0, "outline point {p:?} at {d} from the centre");
        }
        assert!(c[0].outline.len() >= 8);
    }

    #[test]
    fn the_area_feature_is_the_same_for_the_same_scene_at_twice_the_size() {
        let small = run(&scene(200, 140, &[(100.0, 70.0, 20.0)]), &InstanceParams::default());
        let large = run(&scene(400, 280, &[(200.0, 140.0, 40.0)]), &InstanceParams::default());
        assert_eq!((small.len(), large.len()), (1, 1));
        let (a, b) = (small[0].features[0], large[0].features[0]);
        assert!((a - b).abs() < 0.1, "ln area share {a} at 200 px wide, {b} at 400 px");
    }

    #[test]
    fn rocks_lit_from_one_side_agree_on_the_sun_and_one_lit_from_the_other_does_not() {
        // Five domes lit from the left (bright left half, dark right half) and one lit from
        // the right: each is read against the others' shading, so the five score positive
        // and the odd one negative.
        let centres = [(30.0, 30.0), (90.0, 30.0), (150.0, 30.0), (30.0, 90.0), (90.0, 90.0), (150.0, 90.0)];
        let odd = 5;
        let r = 10.0;
        let img = RgbPlanes::from_fn(180, 120, |x, y| {
            let n = (((x * 7919 + y * 104_729) % 97) as f32 / 97.0 - 0.5) * 0.03;
            let (fx, fy) = (x as f32, y as f32);
            for (k, &(cx, cy)) in centres.iter().enumerate() {
                if disc(fx, fy, cx, cy, r) {
                    let lit = if k == odd { fx > cx } else { fx < cx };
                    return if lit { [0.85 + n, 0.7 + n, 0.58 + n] } else { [0.3 + n, 0.25 + n, 0.2 + n] };
                }
            }
            [0.6 + n, 0.47 + n, 0.36 + n]
        });
        let c = run(&img, &InstanceParams { enabled: true, ..InstanceParams::default() });
        assert_eq!(c.len(), centres.len(), "{:?}", c.iter().map(|c| c.bbox).collect::<Vec<_>>());
        let j = super::super::score::FEATURE_NAMES.iter().position(|n| *n == "sun_shading").unwrap();
        for (k, &(cx, cy)) in centres.iter().enumerate() {
            let cand = c
                .iter()
                .find(|c| (c.centroid_px[0] - cx).abs() < 3.0 && (c.centroid_px[1] - cy).abs() < 3.0)
                .expect("each dome is a candidate");
            let s = cand.features[j];
            if k == odd {
                assert!(s < -1.0, "the dome lit from the other side: {s}");
            } else {
                assert!(s > 1.0, "a dome lit as the others are: {s}");
            }
        }
    }

    #[test]
    fn saliency_first_keeps_the_salient_outline_and_adds_the_small_rocks_it_misses() {
        // A large dark disc whose salient region is a square around it (the coarse map's
        // outline), and a small disc the saliency map does not mark.
        let (w, h) = (200, 140);
        let img = scene(w, h, &[(60.0, 70.0, 20.0), (150.0, 70.0, 6.0)]);
        let salient: Vec<u8> =
            (0..w * h).map(|i| u8::from((36..=84).contains(&(i % w)) && (46..=94).contains(&(i / w)))).collect();
        let salient = BinaryMap::from_vec(w, h, salient).unwrap();
        let params =
            InstanceParams { enabled: true, regions: RegionSource::SaliencyFirst, ..InstanceParams::default() };
        let mut f = InstanceFinder::default();
        let mut maps = InstanceMaps::default();
        f.contrast(&img, &params, None, &mut maps);
        let c = f.candidates(&maps, &Plane::default(), &salient, None, &params, &mut Vec::new());
        let mut boxes: Vec<[u32; 4]> = c.iter().map(|c| c.bbox).collect();
        boxes.sort_unstable();
        assert_eq!(boxes.len(), 2, "the salient region once, and the small disc: {boxes:?}");
        assert_eq!(boxes[0], [36, 46, 49, 49], "the large disc keeps its salient region's outline");
        let [x, y, bw, bh] = boxes[1];
        assert!((x as i32 - 144).abs() <= 1 && (y as i32 - 64).abs() <= 1, "the small disc from contrast: {boxes:?}");
        assert!((bw as i32 - 13).abs() <= 2 && (bh as i32 - 13).abs() <= 2, "{boxes:?}");
    }

    #[test]
    fn the_contrast_regions_kept_for_a_saliency_change_give_what_a_fresh_finder_gives() {
        // Three discs; two salient maps (the first marks the left disc, the second the right).
        let (w, h) = (200, 140);
        let img = scene(w, h, &[(40.0, 70.0, 14.0), (100.0, 70.0, 8.0), (160.0, 70.0, 14.0)]);
        let square = |x0: usize, x1: usize| {
            let v: Vec<u8> =
                (0..w * h).map(|i| u8::from((x0..=x1).contains(&(i % w)) && (50..=90).contains(&(i / w)))).collect();
            BinaryMap::from_vec(w, h, v).unwrap()
        };
        let (left, right) = (square(20, 60), square(140, 180));
        let params =
            InstanceParams { enabled: true, regions: RegionSource::SaliencyFirst, ..InstanceParams::default() };
        let fresh = |salient: &BinaryMap, params: &InstanceParams| {
            let mut f = InstanceFinder::default();
            let mut maps = InstanceMaps::default();
            f.contrast(&img, params, None, &mut maps);
            let mut ids = Vec::new();
            let c = f.candidates(&maps, &Plane::default(), salient, None, params, &mut ids);
            (c, ids)
        };
        let mut f = InstanceFinder::default();
        let mut maps = InstanceMaps::default();
        f.contrast(&img, &params, None, &mut maps);
        let mut ids = Vec::new();
        let first = f.candidates(&maps, &Plane::default(), &left, None, &params, &mut ids);
        assert_eq!((first, ids.clone()), fresh(&left, &params));
        // The saliency changed, the maps did not: the kept regions give the fresh answer.
        let second = f.candidates(&maps, &Plane::default(), &right, None, &params, &mut ids);
        assert_eq!((second, ids.clone()), fresh(&right, &params));
        assert!(f.contrast_regions.is_some(), "kept from the one contrast run");
        // A parameter of the contrast regions changed: they are made again.
        let higher = InstanceParams { seed_z: 6.0, grow_z: 3.0, ..params.clone() };
        let third = f.candidates(&maps, &Plane::default(), &right, None, &higher, &mut ids);
        assert_eq!((third, ids.clone()), fresh(&right, &higher));
        // Other maps (another frame's) are never taken for these.
        let other_img = scene(w, h, &[(70.0, 70.0, 10.0)]);
        let mut other = InstanceMaps::default();
        let mut g = InstanceFinder::default();
        g.contrast(&other_img, &params, None, &mut other);
        let mut other_ids = Vec::new();
        let want = g.candidates(&other, &Plane::default(), &right, None, &params, &mut other_ids);
        assert_eq!(f.candidates(&other, &Plane::default(), &right, None, &params, &mut ids), want);
    }

    #[test]
    fn a_sky_band_across_the_top_is_dropped_and_the_rock_below_it_kept() {
        let (w, h) = (200, 150);
        let ground = scene(w, h, &[(100.0, 100.0, 12.0)]);
        // A pale strip of sky along the top of the frame, edge to edge.
        let img = RgbPlanes::from_fn(w, h, |x, y| {
            if y < 10 { [0.95, 0.9, 0.85] } else { ground.planes().map(|p| p.data()[y * w + x]) }
        });
        let params = InstanceParams { max_area_frac: 0.5, ..InstanceParams::default() };
        let spans_top = |c: &Candidate| c.bbox[0] == 0 && c.bbox[1] == 0 && c.bbox[2] as usize == w;
        let kept = run(&img, &params);
        assert!(kept.iter().any(spans_top), "without the rule the sky is a candidate: {kept:?}");
        let dropped = run(&img, &InstanceParams { drop_top_band: true, ..params });
        assert!(!dropped.iter().any(spans_top), "{dropped:?}");
        assert!(
            dropped.iter().any(|c| (c.centroid_px[0] - 100.0).abs() < 2.0 && (c.centroid_px[1] - 100.0).abs() < 2.0),
            "the rock stays: {dropped:?}"
        );
    }

    #[test]
    fn flat_sand_gives_no_candidate() {
        assert!(run(&scene(160, 120, &[]), &InstanceParams::default()).is_empty());
    }

    #[test]
    fn a_hull_of_a_square_is_its_four_corners() {
        let pts = vec![[0, 0], [2, 0], [1, 1], [0, 2], [2, 2], [1, 0]];
        assert_eq!(convex_hull(pts), vec![[0, 0], [2, 0], [2, 2], [0, 2]]);
    }

    #[test]
    fn the_distance_transform_peaks_at_a_squares_centre() {
        let (w, h) = (9, 9);
        let fg: Vec<bool> = (0..w * h).map(|i| (1..8).contains(&(i % w)) && (1..8).contains(&(i / w))).collect();
        let d = chamfer_distance(&fg, w, h);
        assert_eq!(d[4 * w + 4], 12); // four pixels from the background, 3 units each
        assert_eq!(d[w + 1], 3);
        assert_eq!(d[0], 0);
    }

    #[test]
    fn the_watershed_over_basins_gives_the_basins_of_the_watershed_over_pixels() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (seed >> 33) as f32 / (1u64 << 31) as f32
        };
        for case in 0..120 {
            let (w, h) = if case < 20 { (1 + case % 4, 1 + case / 4) } else { (8 + case % 57, 6 + (case * 7) % 45) };
            // Overlapping discs of several sizes, some touching the border, and speckle.
            let discs: Vec<(f32, f32, f32)> =
                (0..=case % 6).map(|_| (next() * w as f32, next() * h as f32, 2.0 + next() * 12.0)).collect();
            let speckle = if case % 3 == 0 { 0.05 } else { 0.0 };
            let fg: Vec<bool> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32, (i / w) as f32);
                    discs.iter().any(|&(cx, cy, r)| disc(x, y, cx, cy, r)) || next() < speckle
                })
                .collect();
            let d = chamfer_distance(&fg, w, h);
            for depth in [0.0, 0.15, 0.3, 0.6] {
                assert_eq!(
                    watershed_split(&d, &fg, w, h, depth),
                    watershed_by_pixels(&d, &fg, w, h, depth),
                    "case {case}, depth {depth}"
                );
            }
        }
    }
}
