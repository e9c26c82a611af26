//! The learned candidate score: logistic regression over a candidate's features, stored in the
//! preset, so an engineer can teach cairn a new object class from a few labelled frames.
//!
//! score = σ(b + Σ wᵢ (fᵢ − μᵢ) / sᵢ + Σ stumps), the features standardised with the means and
//! spreads of the training set. Training is Newton's method on the L2-penalised log-likelihood
//! (iteratively reweighted least squares), with the two classes weighted to equal total weight,
//! so a set with few rocks among many candidates does not learn to say "no rock" everywhere;
//! then [`ScoreModel::train_boosted`] adds gradient-boosted stumps (one feature, one threshold,
//! two values added to the logit) fitted to what the weighted sum leaves, which let one score
//! hold rocks lit from behind (bright) and from the side (neither bright nor dark). With a depth
//! of 2 each round is a small tree instead: a split, and a split of each of its sides, stored as
//! two stumps gated on the first split, which holds what no sum of one-feature terms can (a dark,
//! unshaded region is a rock's cast shadow where it is flat, a dark rock where it stands up). The
//! model is a dozen weights and a few dozen stumps: small enough to read in the preset, and cheap
//! enough to score every candidate.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// The features, in the order [`features`] writes them.
pub const FEATURE_NAMES: [&str; 17] = [
    "ln_area_share",
    "mean_contrast",
    "peak_contrast",
    "mean_signed_contrast",
    "dark_share",
    "mean_chroma",
    "mean_saliency",
    "peak_saliency",
    "fill",
    "aspect",
    "ring_contrast",
    "ring_signed_contrast",
    "shading_asymmetry",
    "peak_height_m",
    "mean_height_m",
    "sun_shading",
    "sun_ring",
];

/// What a candidate's features are made from.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stats {
    /// Pixel count.
    pub area_px: f64,
    /// Pixels in the frame: the area feature is the candidate's share of it, so a score learnt
    /// at one image size holds at another.
    pub image_px: f64,
    /// Mean local contrast.
    pub mean_z: f64,
    /// Peak local contrast.
    pub max_z: f64,
    /// Mean signed contrast (negative: darker than the background).
    pub mean_signed: f64,
    /// Share of pixels darker than the background.
    pub dark_share: f64,
    /// Mean chroma contrast.
    pub mean_chroma: f64,
    /// Mean saliency.
    pub mean_saliency: f64,
    /// Peak saliency.
    pub max_saliency: f64,
    /// Area over box area.
    pub fill: f64,
    /// Short over long box side.
    pub aspect: f64,
    /// Mean contrast of the ring around it (texture).
    pub ring_z: f64,
    /// Mean signed contrast of the ring around it (a lit rock beside a shadow, or the reverse).
    pub ring_signed: f64,
    /// Largest difference of mean signed contrast between opposite halves (lit and shaded sides).
    pub asymmetry: f64,
    /// The 95th percentile of its pixels' heights above the ground (m; 0 without a ground).
    pub peak_height_m: f64,
    /// Mean height of its pixels above the ground (m; 0 without a ground).
    pub mean_height_m: f64,
    /// Its shading along the frame's sun direction: the signed contrast of its half towards the
    /// sun less that of the half away from it (deviations). One sun lights every rock of a frame
    /// from the same side, so rocks agree on that side; the sand's texture does not.
    pub sun_shading: f64,
    /// The same for the ring around it: a rock's cast shadow lies on its side away from the sun.
    pub sun_ring: f64,
}

/// The feature vector of `s`, in the order of [`FEATURE_NAMES`].
#[must_use]
pub fn features(s: &Stats) -> Vec<f32> {
    [
        (s.area_px.max(1.0) / s.image_px.max(1.0)).ln(),
        s.mean_z,
        s.max_z.min(50.0),
        s.mean_signed.clamp(-50.0, 50.0),
        s.dark_share,
        s.mean_chroma.min(50.0),
        s.mean_saliency,
        s.max_saliency,
        s.fill,
        s.aspect,
        s.ring_z.min(50.0),
        s.ring_signed.clamp(-50.0, 50.0),
        s.asymmetry.min(50.0),
        s.peak_height_m.clamp(-1.0, 5.0),
        s.mean_height_m.clamp(-1.0, 5.0),
        s.sun_shading.clamp(-50.0, 50.0),
        s.sun_ring.clamp(-50.0, 50.0),
    ]
    .map(|v| v as f32)
    .to_vec()
}

/// A logistic regression over the named features.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoreModel {
    /// The features it reads, by name (checked against this cairn's).
    pub features: Vec<String>,
    /// Training mean of each feature.
    pub mean: Vec<f32>,
    /// Training standard deviation of each feature.
    pub scale: Vec<f32>,
    /// Weight of each standardised feature.
    pub weights: Vec<f32>,
    /// Intercept.
    pub bias: f32,
    /// Boosted stumps added to the logistic logit (none: a plain logistic regression).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stumps: Vec<Stump>,
}

/// One boosted stump: adds `below` to the score's logit when the feature is below `threshold`,
/// else `above`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stump {
    /// The feature it reads, by name.
    pub feature: String,
    /// Where it splits.
    pub threshold: f32,
    /// Added below the threshold.
    pub below: f32,
    /// Added at or above it.
    pub above: f32,
    /// Where the stump applies (none: everywhere); elsewhere it adds nothing. A depth-2 round is
    /// two stumps gated on the two sides of one split.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gate: Option<Gate>,
}

/// Where a gated [`Stump`] applies: one side of a split of a feature.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    /// The feature it reads, by name.
    pub feature: String,
    /// Where it splits.
    pub threshold: f32,
    /// The side: below the threshold (true), or at or above it (false).
    pub below: bool,
}

/// Gradient boosting on top of the logistic fit: rounds, shrinkage, candidate thresholds per
/// feature (quantiles), and the least share of the total Hessian weight a side of a split holds.
const BOOST_SHRINKAGE: f64 = 0.1;
const BOOST_BINS: usize = 32;
const BOOST_MIN_SIDE: f64 = 0.02;

impl ScoreModel {
    /// Checks that the model reads features this cairn computes (any of them, each once), with
    /// finite numbers.
    pub fn validate(&self) -> Result<(), String> {
        let names: Vec<&str> = self.features.iter().map(String::as_str).collect();
        let unknown: Vec<&str> = names.iter().copied().filter(|n| !FEATURE_NAMES.contains(n)).collect();
        if !unknown.is_empty() {
            return Err(format!(
                "score model reads features [{}] that this cairn does not compute (it computes [{}]); retrain it with cairn tune",
                unknown.join(", "),
                FEATURE_NAMES.join(", ")
            ));
        }
        if let Some(dup) = names.iter().enumerate().find(|(i, n)| names[..*i].contains(n)) {
            return Err(format!("score model reads feature {} twice", dup.1));
        }
        let n = names.len();
        if n == 0 {
            return Err("score model reads no features".into());
        }
        if self.mean.len() != n || self.scale.len() != n || self.weights.len() != n {
            return Err(format!("score model reads {n} features, so needs {n} means, scales and weights"));
        }
        if !self.mean.iter().chain(&self.weights).chain([&self.bias]).all(|v| v.is_finite()) {
            return Err("score model holds a number that is not finite".into());
        }
        if !self.scale.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err("score model scales must be finite and > 0".into());
        }
        let reads =
            self.stumps.iter().flat_map(|s| std::iter::once(&s.feature).chain(s.gate.as_ref().map(|g| &g.feature)));
        if let Some(f) = reads.map(String::as_str).find(|f| !FEATURE_NAMES.contains(f)) {
            return Err(format!(
                "score model has a stump on feature {f} that this cairn does not compute; retrain it with cairn tune"
            ));
        }
        if !self.stumps.iter().all(|s| {
            s.threshold.is_finite()
                && s.below.is_finite()
                && s.above.is_finite()
                && s.gate.as_ref().is_none_or(|g| g.threshold.is_finite())
        }) {
            return Err("score model holds a stump with a number that is not finite".into());
        }
        Ok(())
    }

    /// The probability that a candidate with features `f` is of the class.
    #[must_use]
    /// `f` holds every feature in the order of [`FEATURE_NAMES`]; the model reads its own.
    pub fn score(&self, f: &[f32]) -> f32 {
        sigmoid(self.logit(f))
    }

    /// [`Self::score`] of each of `fs`, with each stump's features found by name once for all of
    /// them instead of once per candidate (a model of a few hundred gated stumps on a frame's
    /// hundred candidates).
    #[must_use]
    pub fn scores<'f>(&self, fs: impl IntoIterator<Item = &'f [f32]>) -> Vec<f32> {
        let ix = self.indexed();
        fs.into_iter().map(|f| sigmoid(ix.logit(f))).collect()
    }

    /// The score's logit for features `f` (in the order of [`FEATURE_NAMES`]).
    #[must_use]
    pub fn logit(&self, f: &[f32]) -> f32 {
        self.indexed().logit(f)
    }

    /// The model with the index of each feature it reads.
    fn indexed(&self) -> Indexed<'_> {
        let index = |name: &str| FEATURE_NAMES.iter().position(|n| *n == name);
        Indexed {
            stumps: self
                .stumps
                .iter()
                .map(|s| (s, index(&s.feature), s.gate.as_ref().map(|g| (index(&g.feature), g))))
                .collect(),
            linear: self
                .features
                .iter()
                .zip(&self.mean)
                .zip(&self.scale)
                .zip(&self.weights)
                .map(|(((name, &m), &sc), &w)| (index(name), m, sc, w))
                .collect(),
            bias: self.bias,
        }
    }

    /// Fits a model to `samples` (features, is-of-the-class) with L2 penalty `lambda` on the
    /// standardised weights. `None` when either class is missing.
    #[must_use]
    pub fn train(samples: &[(Vec<f32>, bool)], lambda: f64) -> Option<Self> {
        let n = samples.len();
        let d = FEATURE_NAMES.len();
        let pos = samples.iter().filter(|s| s.1).count();
        if pos == 0 || pos == n || samples.iter().any(|s| s.0.len() != d) {
            return None;
        }
        let mut mean = vec![0.0f64; d];
        for (f, _) in samples {
            for (m, &v) in mean.iter_mut().zip(f) {
                *m += f64::from(v) / n as f64;
            }
        }
        let mut scale = vec![0.0f64; d];
        for (f, _) in samples {
            for ((s, &v), m) in scale.iter_mut().zip(f).zip(&mean) {
                *s += (f64::from(v) - m).powi(2) / n as f64;
            }
        }
        for s in &mut scale {
            *s = s.sqrt();
        }
        // A feature that never varies in the training set (the heights, on images without
        // stereo) carries nothing: the model leaves it out and reads only the others.
        let used: Vec<usize> = (0..d).filter(|&j| scale[j] > 1e-9).collect();
        let (mean, scale): (Vec<f64>, Vec<f64>) = used.iter().map(|&j| (mean[j], scale[j])).unzip();
        let d = used.len();
        if d == 0 {
            return None;
        }
        // Design matrix with a leading column of ones.
        let x = DMatrix::from_fn(n, d + 1, |i, j| {
            if j == 0 { 1.0 } else { (f64::from(samples[i].0[used[j - 1]]) - mean[j - 1]) / scale[j - 1] }
        });
        let y = DVector::from_fn(n, |i, _| f64::from(u8::from(samples[i].1)));
        // Class weights: each class carries half the total weight.
        let (wp, wn) = (n as f64 / (2.0 * pos as f64), n as f64 / (2.0 * (n - pos) as f64));
        let cw = DVector::from_fn(n, |i, _| if samples[i].1 { wp } else { wn });
        let mut beta = DVector::zeros(d + 1);
        for _ in 0..50 {
            let eta = &x * &beta;
            let p = eta.map(|t| 1.0 / (1.0 + (-t).exp()));
            let s = DVector::from_fn(n, |i, _| cw[i] * (p[i] * (1.0 - p[i])).max(1e-9));
            let grad_resid = DVector::from_fn(n, |i, _| cw[i] * (y[i] - p[i]));
            let mut grad = x.transpose() * grad_resid;
            let mut hess = x.transpose() * DMatrix::from_diagonal(&s) * &x;
            for j in 1..=d {
                grad[j] -= lambda * n as f64 * beta[j];
                hess[(j, j)] += lambda * n as f64;
            }
            let Some(step) = hess.cholesky().map(|c| c.solve(&grad)) else { break };
            beta += &step;
            if step.amax() < 1e-8 {
                break;
            }
        }
        if !beta.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Self {
            features: used.iter().map(|&j| FEATURE_NAMES[j].to_string()).collect(),
            mean: mean.iter().map(|&v| v as f32).collect(),
            scale: scale.iter().map(|&v| v as f32).collect(),
            weights: beta.iter().skip(1).map(|&v| v as f32).collect(),
            bias: beta[0] as f32,
            stumps: Vec::new(),
        })
    }

    /// The logistic fit of [`Self::train`], then `rounds` of gradient boosting with stumps on
    /// its logit: each round fits one split of one feature to the gradient of the (class-
    /// weighted) log-likelihood by a Newton step, shrunk by a tenth. The stumps let the score
    /// hold classes that no single weighted sum of the features separates (a rock lit from the
    /// side is neither bright nor dark; one lit from behind is bright). With `depth` 2 each round
    /// then splits each side of its split again where that gains most (two stumps gated on the
    /// first split): pairs of features, which no sum of one-feature terms holds.
    #[must_use]
    pub fn train_boosted(samples: &[(Vec<f32>, bool)], lambda: f64, rounds: usize, depth: usize) -> Option<Self> {
        let mut model = Self::train(samples, lambda)?;
        let n = samples.len();
        let d = FEATURE_NAMES.len();
        let pos = samples.iter().filter(|s| s.1).count();
        let (wp, wn) = (n as f64 / (2.0 * pos as f64), n as f64 / (2.0 * (n - pos) as f64));
        let mut logit: Vec<f64> = samples.iter().map(|(f, _)| f64::from(model.logit(f))).collect();
        // Candidate thresholds per feature: its quantiles; each sample's bin under them.
        let mut cuts: Vec<Vec<f32>> = Vec::with_capacity(d);
        let mut bins: Vec<Vec<u8>> = Vec::with_capacity(d);
        for j in 0..d {
            let mut v: Vec<f32> = samples.iter().map(|(f, _)| f[j]).collect();
            v.sort_by(f32::total_cmp);
            let mut c: Vec<f32> = (1..BOOST_BINS).map(|k| v[k * (n - 1) / BOOST_BINS]).collect();
            c.dedup();
            bins.push(samples.iter().map(|(f, _)| c.partition_point(|&t| t <= f[j]) as u8).collect());
            cuts.push(c);
        }
        for _ in 0..rounds {
            let (mut g, mut hs) = (vec![0.0f64; n], vec![0.0f64; n]);
            for (i, (_, y)) in samples.iter().enumerate() {
                let p = 1.0 / (1.0 + (-logit[i]).exp());
                let w = if *y { wp } else { wn };
                g[i] = w * (f64::from(u8::from(*y)) - p);
                hs[i] = w * (p * (1.0 - p)).max(1e-9);
            }
            let Some(Split { gain, total_h, feature: j, cut: k, below, above }) =
                best_split(&g, &hs, &bins, &cuts, lambda, |_| true)
            else {
                break;
            };
            if gain <= 1e-9 * total_h {
                break;
            }
            let mut add = |feature: usize, cut: usize, below: f64, above: f64, gate: Option<Gate>| {
                let (feature, threshold) = (FEATURE_NAMES[feature], cuts[feature][cut]);
                let (below, above) = (below as f32, above as f32);
                // Rounds that split where an earlier one did add to its stump: the same function,
                // a few dozen lines in the preset instead of one per round.
                match model
                    .stumps
                    .iter_mut()
                    .find(|s| s.feature == feature && s.threshold == threshold && s.gate == gate)
                {
                    Some(s) => {
                        s.below += below;
                        s.above += above;
                    }
                    None => model.stumps.push(Stump { feature: feature.to_string(), threshold, below, above, gate }),
                }
            };
            if depth < 2 {
                let (below, above) = (BOOST_SHRINKAGE * below, BOOST_SHRINKAGE * above);
                for i in 0..n {
                    logit[i] += if (bins[j][i] as usize) <= k { below } else { above };
                }
                add(j, k, below, above, None);
                continue;
            }
            // Depth 2: each side of the split split again where that gains most (a side with no
            // split left takes its own Newton step).
            for side_below in [true, false] {
                let inside = |i: usize| ((bins[j][i] as usize) <= k) == side_below;
                let gate =
                    Some(Gate { feature: FEATURE_NAMES[j].to_string(), threshold: cuts[j][k], below: side_below });
                let own = if side_below { below } else { above };
                let (j2, k2, b2, a2) = best_split(&g, &hs, &bins, &cuts, lambda, inside)
                    .map_or((j, k, own, own), |c| (c.feature, c.cut, c.below, c.above));
                let (b2, a2) = (BOOST_SHRINKAGE * b2, BOOST_SHRINKAGE * a2);
                for i in (0..n).filter(|&i| inside(i)) {
                    logit[i] += if (bins[j2][i] as usize) <= k2 { b2 } else { a2 };
                }
                add(j2, k2, b2, a2, gate);
            }
        }
        Some(model)
    }
}

/// A gate with its feature's index.
type GateAt<'m> = (Option<usize>, &'m Gate);

/// A model with the index of each feature it reads: each stump with its feature's and its gate's,
/// and each weighted feature with its mean, scale and weight.
struct Indexed<'m> {
    stumps: Vec<(&'m Stump, Option<usize>, Option<GateAt<'m>>)>,
    linear: Vec<(Option<usize>, f32, f32, f32)>,
    bias: f32,
}

impl Indexed<'_> {
    /// The logit for features `f` (in the order of [`FEATURE_NAMES`]): the gated stumps that
    /// apply, the intercept, the weighted standardised features (a feature `f` lacks counts as
    /// its mean).
    fn logit(&self, f: &[f32]) -> f32 {
        let at = |i: Option<usize>| i.and_then(|i| f.get(i)).copied();
        let boost: f32 = self
            .stumps
            .iter()
            .filter(|(_, _, gate)| gate.is_none_or(|(gi, g)| at(gi).is_some_and(|x| (x < g.threshold) == g.below)))
            .map(|(s, i, _)| match at(*i) {
                Some(x) if x < s.threshold => s.below,
                Some(_) => s.above,
                None => 0.0,
            })
            .sum();
        boost + self.bias + self.linear.iter().map(|&(i, m, sc, w)| w * (at(i).unwrap_or(m) - m) / sc).sum::<f32>()
    }
}

fn sigmoid(t: f32) -> f32 {
    1.0 / (1.0 + (-t).exp())
}

/// A boosting round's best split: its gain, the Hessian weight of what it split, the feature and
/// cut (bins `..=cut` below it), and the Newton step on each side.
struct Split {
    gain: f64,
    total_h: f64,
    feature: usize,
    cut: usize,
    below: f64,
    above: f64,
}

/// The best split of the samples `inside` under gradients `g` and Hessians `hs`, by each
/// feature's binned values; `None` when no split leaves [`BOOST_MIN_SIDE`] of the weight on
/// each side.
fn best_split(
    g: &[f64],
    hs: &[f64],
    bins: &[Vec<u8>],
    cuts: &[Vec<f32>],
    lambda: f64,
    inside: impl Fn(usize) -> bool,
) -> Option<Split> {
    let n = g.len();
    let (mut gt, mut ht) = (0.0f64, 0.0f64);
    for i in (0..n).filter(|&i| inside(i)) {
        gt += g[i];
        ht += hs[i];
    }
    let mut best: Option<Split> = None;
    for (j, c) in cuts.iter().enumerate() {
        let m = c.len();
        if m == 0 {
            continue;
        }
        let (mut gb, mut hb) = (vec![0.0f64; m + 1], vec![0.0f64; m + 1]);
        for i in (0..n).filter(|&i| inside(i)) {
            let b = bins[j][i] as usize;
            gb[b] += g[i];
            hb[b] += hs[i];
        }
        let (mut gl, mut hl) = (0.0, 0.0);
        // A split at cut k sends bins 0..=k below it (values below cuts[k]).
        for k in 0..m {
            gl += gb[k];
            hl += hb[k];
            let (gr, hr) = (gt - gl, ht - hl);
            if hl < BOOST_MIN_SIDE * ht || hr < BOOST_MIN_SIDE * ht {
                continue;
            }
            let gain = gl * gl / (hl + lambda) + gr * gr / (hr + lambda) - gt * gt / (ht + lambda);
            if best.as_ref().is_none_or(|b| gain > b.gain) {
                best = Some(Split {
                    gain,
                    total_h: ht,
                    feature: j,
                    cut: k,
                    below: gl / (hl + lambda),
                    above: gr / (hr + lambda),
                });
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_score_model_learns_a_separable_toy_class() {
        // The class: large and dark, ln_area_share − 5 > mean signed contrast / 2 (a line in two
        // of the features); the other features are noise.
        let mut samples = Vec::new();
        let mut seed = 1u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            ((seed >> 33) as f64 / f64::from(1u32 << 31)) as f32
        };
        for _ in 0..400 {
            let mut f: Vec<f32> = (0..FEATURE_NAMES.len()).map(|_| rnd()).collect();
            f[0] = 3.0 + 4.0 * rnd();
            f[3] = -3.0 + 6.0 * rnd();
            let class = f[0] - 5.0 > 0.5 * f[3];
            samples.push((f, class));
        }
        let m = ScoreModel::train(&samples, 1e-4).unwrap_or_else(|| panic!("no model"));
        assert!(m.validate().is_ok());
        let right = samples.iter().filter(|(f, c)| (m.score(f) >= 0.5) == *c).count();
        assert!(right as f64 / samples.len() as f64 > 0.97, "{right} of {}", samples.len());
        assert!(m.weights[0] > 0.0 && m.weights[3] < 0.0, "{:?}", m.weights);
    }

    /// Uniform numbers in [0, 1) from a linear congruential generator seeded with `seed`.
    fn uniform(mut seed: u64) -> impl FnMut() -> f32 {
        move || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            ((seed >> 33) as f64 / f64::from(1u32 << 31)) as f32
        }
    }

    /// `n` samples from the generator seeded with `seed`: every feature uniform in [0, 1), then
    /// `class` sets the features it is about from the same stream and says the class.
    fn labelled(
        seed: u64,
        n: usize,
        class: impl Fn(&mut [f32], &mut dyn FnMut() -> f32) -> bool,
    ) -> Vec<(Vec<f32>, bool)> {
        let mut rnd = uniform(seed);
        (0..n)
            .map(|_| {
                let mut f: Vec<f32> = (0..FEATURE_NAMES.len()).map(|_| rnd()).collect();
                let c = class(&mut f, &mut rnd);
                (f, c)
            })
            .collect()
    }

    /// The share of `samples` that `m` puts on the right side of 0.5.
    fn accuracy(m: &ScoreModel, samples: &[(Vec<f32>, bool)]) -> f64 {
        samples.iter().filter(|(f, c)| (m.score(f) >= 0.5) == *c).count() as f64 / samples.len() as f64
    }

    #[test]
    fn boosted_stumps_learn_a_class_no_weighted_sum_separates() {
        // The class is a band of one feature (|f0| < 1): no single weighted sum separates it, so
        // the logistic fit alone is near chance; the stumps on top of it learn the band.
        let samples = labelled(7, 600, |f, rnd| {
            f[0] = -3.0 + 6.0 * rnd();
            f[0].abs() < 1.0
        });
        let right = |m: &ScoreModel| accuracy(m, &samples);
        let plain = ScoreModel::train(&samples, 1e-3).unwrap_or_else(|| panic!("no model"));
        let boosted = ScoreModel::train_boosted(&samples, 1e-3, 300, 1).unwrap_or_else(|| panic!("no model"));
        assert!(boosted.validate().is_ok());
        assert!(right(&plain) < 0.75, "the logistic fit alone: {}", right(&plain));
        assert!(right(&boosted) > 0.95, "with stumps: {}", right(&boosted));
        // Repeated splits are merged: one stump per (feature, threshold).
        let mut keys: Vec<(String, u32)> =
            boosted.stumps.iter().map(|s| (s.feature.clone(), s.threshold.to_bits())).collect();
        let n = keys.len();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), n);
        assert!(n < 300 && boosted.stumps.iter().any(|s| s.feature == FEATURE_NAMES[0]));
        // It survives the preset's RON.
        let back: ScoreModel =
            ron::from_str(&ron::to_string(&boosted).unwrap_or_default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back, boosted);
    }

    #[test]
    fn rounds_of_depth_two_learn_a_class_two_features_make_together() {
        // The class is where f0 and f1 have the same sign: each feature alone sees half of each
        // class on either side of any cut, so the logistic fit and its stumps stay near chance;
        // rounds of depth two (a split, and a split of each side) learn it.
        let samples = labelled(11, 800, |f, rnd| {
            (f[0], f[1]) = (2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0);
            (f[0] > 0.0) == (f[1] > 0.0)
        });
        let right = |m: &ScoreModel| accuracy(m, &samples);
        let stumps = ScoreModel::train_boosted(&samples, 1e-3, 300, 1).unwrap_or_else(|| panic!("no model"));
        let trees = ScoreModel::train_boosted(&samples, 1e-3, 300, 2).unwrap_or_else(|| panic!("no model"));
        assert!(right(&stumps) < 0.7, "stumps: {}", right(&stumps));
        assert!(right(&trees) > 0.95, "depth two: {}", right(&trees));
        assert!(trees.validate().is_ok());
        assert!(trees.stumps.iter().any(|s| s.gate.is_some()) && stumps.stumps.iter().all(|s| s.gate.is_none()));
        // The gates survive the preset's RON; a stump without one is written as before.
        let back: ScoreModel =
            ron::from_str(&ron::to_string(&trees).unwrap_or_default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back, trees);
        assert!(!ron::to_string(&stumps).unwrap_or_default().contains("gate"));
        // A gate on a feature this cairn does not compute is named.
        let mut bad = trees.clone();
        if let Some(g) = bad.stumps.iter_mut().find_map(|s| s.gate.as_mut()) {
            g.feature = "no_such_feature".into();
        }
        assert!(bad.validate().is_err_and(|e| e.contains("no_such_feature")));
        // Scoring many at once gives each one's score to the bit.
        let fs: Vec<Vec<f32>> = samples.iter().map(|(f, _)| f.clone()).collect();
        let one_by_one: Vec<u32> = fs.iter().map(|f| trees.score(f).to_bits()).collect();
        assert_eq!(
            trees.scores(fs.iter().map(Vec::as_slice)).iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            one_by_one
        );
    }

    #[test]
    fn one_class_alone_trains_no_model() {
        let samples = vec![(vec![0.0; FEATURE_NAMES.len()], true); 5];
        assert!(ScoreModel::train(&samples, 1e-3).is_none());
    }

    #[test]
    fn a_model_for_other_features_is_refused_with_the_names() {
        let m = ScoreModel {
            features: vec!["x".into()],
            mean: vec![0.0],
            scale: vec![1.0],
            weights: vec![1.0],
            bias: 0.0,
            stumps: Vec::new(),
        };
        let e = m.validate().err().unwrap_or_default();
        assert!(e.contains("reads features [x]") && e.contains("retrain"), "{e}");
        let mut m = m;
        m.features = vec!["fill".into(), "fill".into()];
        assert!(m.validate().err().unwrap_or_default().contains("fill twice"));
    }

    #[test]
    fn a_model_reads_its_own_features_by_name_and_constant_ones_are_left_out() {
        // Only "fill" varies; the class is fill > 0.5.
        let samples: Vec<(Vec<f32>, bool)> = (0..100)
            .map(|i| {
                let mut f = vec![1.0; FEATURE_NAMES.len()];
                let fill = FEATURE_NAMES.iter().position(|n| *n == "fill").unwrap_or(0);
                f[fill] = i as f32 / 100.0;
                (f, i >= 50)
            })
            .collect();
        let m = ScoreModel::train(&samples, 1e-3).unwrap_or_else(|| panic!("no model"));
        assert_eq!(m.features, vec!["fill".to_string()]);
        assert!(m.validate().is_ok());
        assert!(m.score(&samples[90].0) > 0.5 && m.score(&samples[10].0) < 0.5);
    }
}
