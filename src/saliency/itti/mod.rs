//! Itti, Koch & Niebur 1998, "A model of saliency-based visual attention for rapid scene
//! analysis": 42 centre-surround feature maps over dyadic Gaussian pyramids (6 intensity, 12
//! colour opponency, 24 orientation), each weighted by the normalisation operator N(.), summed
//! across scales into three conspicuity maps at scale 4, and combined with weights.

mod gabor;
pub mod normalise;

use serde::{Deserialize, Serialize};

use super::pyramid::{LEVELS, PyrDown, down_size, interpolate_down_levels, to_centre_aligned};
use super::{FeatureMaps, ModelKind, SaliencyModel};
use crate::image::{Plane, RgbSource, RowScratch};
use gabor::{GaborPair, GaborScratch, THETAS_DEG};

/// Centre scales c.
pub const CENTRES: [usize; 3] = [2, 3, 4];
/// Surround offsets: s = c + delta.
pub const DELTAS: [usize; 2] = [3, 4];
/// The scale of the conspicuity maps.
pub const CONSPICUITY_SCALE: usize = 4;
/// Names of the conspicuity maps.
pub const CONSPICUITY: [&str; 3] = ["I_bar", "C_bar", "O_bar"];

/// Parameters of the Itti model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IttiParams {
    /// Weight of the intensity conspicuity map.
    pub w_i: f32,
    /// Weight of the colour conspicuity map.
    pub w_c: f32,
    /// Weight of the orientation conspicuity map.
    pub w_o: f32,
}

impl Default for IttiParams {
    fn default() -> Self {
        Self { w_i: 1.0 / 3.0, w_c: 1.0 / 3.0, w_o: 1.0 / 3.0 }
    }
}

/// Pixels whose intensity is below this fraction of the image's maximum have no hue (Itti et
/// al. 1998: r, g, b are normalised by I only where I > max(I) / 10).
const HUE_FLOOR: f32 = 0.1;

/// The Itti model with its pyramids and scratch buffers.
#[derive(Debug, Default)]
pub struct IttiModel {
    /// Its parameters.
    pub params: IttiParams,
    scratch: RowScratch,
    rows: [Vec<f32>; 3],
    steps: [PyrDown; 3],
    /// Pyramids of intensity, R - G and B - Y; level 0 is never stored.
    pyr: [[Plane; LEVELS]; 3],
    /// Gabor energy of the intensity pyramid per orientation.
    orient: [[Plane; LEVELS]; 4],
    gabors: Vec<GaborPair>,
    gabor_scratch: GaborScratch,
    surround: Plane,
    step: PyrDown,
    tmp: [Plane; 2],
    sum: Plane,
    sum_theta: Plane,
}

/// Map name of a feature: `I(2,5)`, `RG(3,7)`, `BY(4,8)`, `O45(2,6)`.
#[must_use]
pub fn feature_name(kind: &str, c: usize, s: usize) -> String {
    format!("{kind}({c},{s})")
}

impl IttiModel {
    /// A model with `params`.
    #[must_use]
    pub fn new(params: IttiParams) -> Self {
        Self { params, ..Self::default() }
    }

    /// Intensity, R - G and B - Y rows of the input, each pushed into the first pyramid step.
    fn level_one(&mut self, img: &dyn RgbSource) {
        let (w, h) = img.size();
        let mut max_i = 0.0f32;
        self.rows[0].resize(w, 0.0);
        for y in 0..h {
            img.grey_row(y, &mut self.scratch, &mut self.rows[0]);
            max_i = max_i.max(crate::image::min_max(&self.rows[0]).1);
        }
        let floor = HUE_FLOOR * max_i;
        for s in &mut self.steps {
            s.begin(w, h);
        }
        for row in &mut self.rows {
            row.resize(w, 0.0);
        }
        for y in 0..h {
            let [r, g, b] = img.rows(y, &mut self.scratch);
            let [ri, rrg, rby] = &mut self.rows;
            let (r, g, b) = (&r[..w], &g[..w], &b[..w]);
            let (ri, rrg, rby) = (&mut ri[..w], &mut rrg[..w], &mut rby[..w]);
            for x in 0..w {
                let (r, g, b) = (r[x], g[x], b[x]);
                let i = (r + g + b) * (1.0 / 3.0);
                ri[x] = i;
                let inv = if i > floor && i > 0.0 { 1.0 / i } else { 0.0 };
                let (r, g, b) = (r * inv, g * inv, b * inv);
                // Broadly tuned colour channels, negatives set to zero (Itti et al. 1998, sec. II).
                let rr = (r - (g + b) / 2.0).max(0.0);
                let gg = (g - (r + b) / 2.0).max(0.0);
                let bb = (b - (r + g) / 2.0).max(0.0);
                let yy = ((r + g) / 2.0 - (r - g).abs() / 2.0 - b).max(0.0);
                rrg[x] = rr - gg;
                rby[x] = bb - yy;
            }
            for k in 0..3 {
                self.steps[k].push_row(y, &self.rows[k]);
            }
        }
        for k in 0..3 {
            self.steps[k].finish(&mut self.pyr[k][1]);
        }
    }

    /// Adds N(kind(c, s)) of every centre and surround of each of `kinds`, reduced to the
    /// conspicuity scale, into `acc`: the across-scale sum of Itti et al.
    fn add_across_scales(
        maps: &FeatureMaps,
        kinds: &[&str],
        step: &mut PyrDown,
        tmp: &mut [Plane; 2],
        acc: &mut Plane,
    ) {
        let mut weighted = Plane::default();
        for kind in kinds {
            for c in CENTRES {
                for d in DELTAS {
                    if let Some(m) = maps.get(&feature_name(kind, c, c + d)) {
                        weighted.clone_from(m);
                        normalise::apply(&mut weighted);
                        Self::add_reduced(&weighted, c, step, tmp, acc);
                    }
                }
            }
        }
    }

    /// Adds `map` (at pyramid level `level`), reduced to the conspicuity scale by further
    /// pyramid steps, into `acc`: the across-scale addition of Itti et al.
    fn add_reduced(map: &Plane, level: usize, step: &mut PyrDown, tmp: &mut [Plane; 2], acc: &mut Plane) {
        let out = if level >= CONSPICUITY_SCALE {
            map
        } else {
            tmp[0].clone_from(map);
            for _ in level..CONSPICUITY_SCALE {
                let [a, b] = tmp;
                step.apply(a, b);
                std::mem::swap(a, b);
            }
            &tmp[0]
        };
        for (a, &v) in acc.data_mut().iter_mut().zip(out.data()) {
            *a += v;
        }
    }
}

impl SaliencyModel for IttiModel {
    fn kind(&self) -> ModelKind {
        ModelKind::Itti
    }

    fn features(&mut self, img: &dyn RgbSource, is_grey: bool, maps: &mut FeatureMaps) -> Result<(), String> {
        if self.gabors.is_empty() {
            self.gabors = THETAS_DEG.iter().map(|&t| GaborPair::new(t)).collect();
        }
        self.level_one(img);
        for k in 0..3 {
            // Without colour R - G and B - Y are zero: their pyramids stay zero.
            if is_grey && k > 0 {
                for l in 2..LEVELS {
                    let (w, h) = (self.pyr[0][l - 1].width(), self.pyr[0][l - 1].height());
                    let (dw, dh) = down_size(w, h);
                    self.pyr[k][l] = Plane::new(dw, dh);
                }
                continue;
            }
            let mut step = PyrDown::default();
            for l in 2..LEVELS {
                let (lower, upper) = self.pyr[k].split_at_mut(l);
                step.apply(&lower[l - 1], &mut upper[0]);
            }
        }
        for (t, pair) in self.gabors.iter().enumerate() {
            for l in CENTRES[0]..LEVELS {
                gabor::energy(&self.pyr[0][l], pair, &mut self.orient[t][l], &mut self.gabor_scratch);
            }
        }

        maps.clear();
        maps.input_size = Some(img.size());
        // Centre-surround differences, each scaled to [0, 1] (the first step of N).
        // RG and BY use |(R-G)(c) - (R-G)(s)|, the double-opponency every reference
        // implementation uses, rather than the paper's literal |(R-G)(c) ⊖ (G-R)(s)|.
        let kinds: Vec<(String, usize, Option<usize>)> =
            vec![("I".to_string(), 0, None), ("RG".to_string(), 1, None), ("BY".to_string(), 2, None)]
                .into_iter()
                .chain(THETAS_DEG.iter().enumerate().map(|(t, deg)| (format!("O{deg}"), 0, Some(t))))
                .collect();
        for (kind, k, theta) in &kinds {
            for c in CENTRES {
                for d in DELTAS {
                    let s = c + d;
                    let (centre, surround_src) = match theta {
                        None => (&self.pyr[*k][c], &self.pyr[*k][s]),
                        Some(t) => (&self.orient[*t][c], &self.orient[*t][s]),
                    };
                    interpolate_down_levels(surround_src, s - c, centre.width(), centre.height(), &mut self.surround);
                    let out = maps.push(&feature_name(kind, c, s));
                    out.reshape(centre.width(), centre.height());
                    for ((o, &a), &b) in out.data_mut().iter_mut().zip(centre.data()).zip(self.surround.data()) {
                        *o = (a - b).abs();
                    }
                    out.normalise();
                }
            }
        }

        // Conspicuity maps at scale 4: across-scale sums of N(feature).
        let size = (self.pyr[0][CONSPICUITY_SCALE].width(), self.pyr[0][CONSPICUITY_SCALE].height());
        let mut conspicuity: Vec<Plane> = Vec::with_capacity(3);
        for group in [&["I"][..], &["RG", "BY"][..]] {
            self.sum = Plane::new(size.0, size.1);
            Self::add_across_scales(maps, group, &mut self.step, &mut self.tmp, &mut self.sum);
            conspicuity.push(self.sum.clone());
        }
        self.sum = Plane::new(size.0, size.1);
        for deg in THETAS_DEG {
            self.sum_theta = Plane::new(size.0, size.1);
            let kind = format!("O{deg}");
            Self::add_across_scales(maps, &[kind.as_str()], &mut self.step, &mut self.tmp, &mut self.sum_theta);
            normalise::apply(&mut self.sum_theta);
            for (a, &v) in self.sum.data_mut().iter_mut().zip(self.sum_theta.data()) {
                *a += v;
            }
        }
        conspicuity.push(self.sum.clone());
        for (name, mut m) in CONSPICUITY.iter().zip(conspicuity) {
            m.normalise();
            *maps.push(name) = m;
        }
        Ok(())
    }

    fn combine(&self, maps: &FeatureMaps, out: &mut Plane) {
        let p = &self.params;
        let Some(first) = maps.get(CONSPICUITY[0]) else {
            out.reshape(0, 0);
            return;
        };
        out.reshape(first.width(), first.height());
        out.data_mut().fill(0.0);
        let mut n = Plane::default();
        for (name, wt) in CONSPICUITY.iter().zip([p.w_i, p.w_c, p.w_o]) {
            if let Some(m) = maps.get(name)
                && wt != 0.0
            {
                n.clone_from(m);
                normalise::apply(&mut n);
                for (o, &v) in out.data_mut().iter_mut().zip(n.data()) {
                    *o += wt * v;
                }
            }
        }
        // Move from the pyramid's sampling grid to the centre-aligned one the pipeline's
        // bilinear upsampling assumes (otherwise the map sits 7.5 px up and left at full size).
        if let Some(&full) = maps.input_size.as_ref() {
            n.clone_from(out);
            to_centre_aligned(&n, CONSPICUITY_SCALE, full.0, full.1, out);
        }
        out.normalise();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::RgbPlanes;

    fn run(img: &RgbPlanes, params: IttiParams) -> (FeatureMaps, Plane) {
        let mut m = IttiModel::new(params);
        let mut maps = FeatureMaps::default();
        assert!(m.features(img, false, &mut maps).is_ok());
        let mut out = Plane::default();
        m.combine(&maps, &mut out);
        (maps, out)
    }

    fn arg_max(p: &Plane) -> (usize, usize) {
        let (i, _) = p.data().iter().enumerate().fold((0, f32::MIN), |a, (i, &v)| if v > a.1 { (i, v) } else { a });
        (i % p.width(), i / p.width())
    }

    #[test]
    fn there_are_42_feature_maps_and_3_conspicuity_maps_by_name() {
        let img = RgbPlanes::from_fn(256, 192, |x, y| [(x % 7) as f32 / 7.0, (y % 5) as f32 / 5.0, 0.3]);
        let (maps, out) = run(&img, IttiParams::default());
        assert_eq!(maps.len(), 45);
        for name in [
            "I(2,5)",
            "I(4,8)",
            "RG(3,7)",
            "BY(2,6)",
            "O0(2,5)",
            "O45(4,8)",
            "O90(3,6)",
            "O135(4,7)",
            "I_bar",
            "C_bar",
            "O_bar",
        ] {
            assert!(maps.get(name).is_some(), "{name} missing");
        }
        // Scale 2 of 256 x 192 is 64 x 48; the conspicuity maps and the output are at scale 4.
        assert_eq!(maps.get("I(2,6)").map(|m| (m.width(), m.height())), Some((64, 48)));
        assert_eq!((out.width(), out.height()), (16, 12));
    }

    #[test]
    fn a_red_disc_on_green_is_found_through_colour() {
        let img = RgbPlanes::from_fn(256, 256, |x, y| {
            let (dx, dy) = (x as f32 - 180.0, y as f32 - 70.0);
            if dx * dx + dy * dy < 144.0 { [0.8, 0.2, 0.1] } else { [0.25, 0.55, 0.2] }
        });
        let (maps, _) = run(&img, IttiParams::default());
        let c = maps.get("C_bar").unwrap();
        let (px, py) = arg_max(c);
        // Scale 4 = 1/16: the disc is at (11.25, 4.4).
        assert!((10..=12).contains(&px) && (3..=5).contains(&py), "C_bar peak at ({px}, {py})");
        // With colour alone, the final map finds it too.
        let (_, out) = run(&img, IttiParams { w_i: 0.0, w_c: 1.0, w_o: 0.0 });
        let (qx, qy) = arg_max(&out);
        assert!((10..=12).contains(&qx) && (3..=5).contains(&qy), "S peak at ({qx}, {qy})");
    }

    #[test]
    fn an_oriented_bar_among_bars_of_the_other_orientation_pops_out_through_orientation() {
        // A grid of vertical bars, one horizontal bar at cell (5, 2). Bars are 24 x 88 px in
        // 128 px cells: at the centre scales (1/4 to 1/16) they span the Gabor period of 7 px.
        let img = RgbPlanes::from_fn(1024, 1024, |x, y| {
            let (cx, cy) = (x / 128, y / 128);
            let (lx, ly) = (x % 128, y % 128);
            let bar = if (cx, cy) == (5, 2) {
                (20..108).contains(&lx) && (52..76).contains(&ly)
            } else {
                (52..76).contains(&lx) && (20..108).contains(&ly)
            };
            let v = if bar { 0.9 } else { 0.1 };
            [v, v, v]
        });
        let (maps, _) = run(&img, IttiParams::default());
        let o = maps.get("O_bar").unwrap();
        let (px, py) = arg_max(o);
        // Cell (5, 2) is centred at (704, 320), i.e. (44, 20) at scale 4.
        assert!((41..=47).contains(&px) && (17..=23).contains(&py), "O_bar peak at ({px}, {py})");
    }

    #[test]
    fn no_size_panics() {
        let mut m = IttiModel::default();
        let mut maps = FeatureMaps::default();
        for (w, h) in [(1, 1), (2, 1), (1, 9), (17, 3), (300, 2)] {
            let img = RgbPlanes::from_fn(w, h, |x, y| [(x % 3) as f32 / 3.0, (y % 2) as f32, 0.5]);
            assert!(m.features(&img, false, &mut maps).is_ok());
            let mut out = Plane::default();
            m.combine(&maps, &mut out);
            assert!(out.data().iter().all(|v| v.is_finite()));
        }
    }
}
