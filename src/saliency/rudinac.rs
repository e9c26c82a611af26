//! Rudinac & Jonker 2010: spectral residual on an intensity and two colour-opponency channels,
//! each normalised, then a weighted sum.

use serde::{Deserialize, Serialize};

use super::spectral::{SIGMA_AT_64_PX, SpectralResidual};
use super::{FeatureMaps, ModelKind, SaliencyModel, WorkingWidth};
use crate::image::resize::AreaResizer;
use crate::image::{Plane, RgbSource, RowScratch};

/// Below this max(r, g, b) the opponency channels are zero: hue is noise in the dark (as in
/// Walther & Koch's SaliencyToolbox).
pub const CHROMA_FLOOR: f32 = 0.1;

/// Parameters of the Rudinac model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RudinacParams {
    /// Resolution the transform runs at.
    pub working_width: WorkingWidth,
    /// Weight of the intensity map M_I.
    pub w_i: f32,
    /// Weight of the red-green map M_RG.
    pub w_rg: f32,
    /// Weight of the blue-yellow map M_BY.
    pub w_by: f32,
    /// max(r, g, b) below which the colour channels are zero.
    pub chroma_floor: f32,
    /// Gaussian sigma in pixels at a 64 px working width.
    pub sigma_at_64_px: f32,
}

impl Default for RudinacParams {
    fn default() -> Self {
        Self {
            working_width: WorkingWidth::Px(64),
            w_i: 1.0 / 3.0,
            w_rg: 1.0 / 3.0,
            w_by: 1.0 / 3.0,
            chroma_floor: CHROMA_FLOOR,
            sigma_at_64_px: SIGMA_AT_64_PX,
        }
    }
}

/// The channel maps' names, in the order of the weights.
pub const CHANNELS: [&str; 3] = ["I", "RG", "BY"];

/// Rudinac's channels of one pixel: M_I = (r+g+b)/3, M_RG = (r-g)/max(r,g,b),
/// M_BY = (b-min(r,g))/max(r,g,b), the last two zero where max(r,g,b) < `floor`.
#[inline]
#[must_use]
pub fn rudinac_channels(r: f32, g: f32, b: f32, floor: f32) -> [f32; 3] {
    let mx = r.max(g).max(b);
    let inv = if mx >= floor && mx > 0.0 { 1.0 / mx } else { 0.0 };
    [(r + g + b) * (1.0 / 3.0), (r - g) * inv, (b - r.min(g)) * inv]
}

/// The Rudinac model with its buffers.
#[derive(Debug, Default)]
pub struct RudinacModel {
    /// Its parameters.
    pub params: RudinacParams,
    sr: SpectralResidual,
    resizer: AreaResizer,
    rows: [Vec<f32>; 3],
    scratch: RowScratch,
    tmp: [Plane; 3],
    small: [Plane; 3],
}

impl RudinacModel {
    /// A model with `params`.
    #[must_use]
    pub fn new(params: RudinacParams) -> Self {
        Self { params, ..Self::default() }
    }
}

impl SaliencyModel for RudinacModel {
    fn kind(&self) -> ModelKind {
        ModelKind::Rudinac
    }

    fn features(&mut self, img: &dyn RgbSource, is_grey: bool, maps: &mut FeatureMaps) -> Result<(), String> {
        let (w, h) = img.size();
        let (ww, wh) = self.params.working_width.size_for(w, h)?;
        if !self.resizer.fits((w, h), (ww, wh)) {
            self.resizer = AreaResizer::new(w, h, ww, wh);
        }
        let floor = self.params.chroma_floor;
        // Without colour, RG and BY are zero everywhere: their maps are zero, skip the work.
        let n_channels = if is_grey { 1 } else { 3 };
        for k in 0..n_channels {
            self.rows[k].resize(w, 0.0);
            self.resizer.begin(&mut self.tmp[k]);
        }
        for y in 0..h {
            let [rr, gr, br] = img.rows(y, &mut self.scratch);
            let [ri, rrg, rby] = &mut self.rows;
            if is_grey {
                ri.copy_from_slice(rr);
            } else {
                let (ri, rrg, rby) = (&mut ri[..w], &mut rrg[..w], &mut rby[..w]);
                let (rr, gr, br) = (&rr[..w], &gr[..w], &br[..w]);
                for x in 0..w {
                    let [i, rg, by] = rudinac_channels(rr[x], gr[x], br[x], floor);
                    ri[x] = i;
                    rrg[x] = rg;
                    rby[x] = by;
                }
            }
            for k in 0..n_channels {
                self.resizer.push_row(y, &self.rows[k], &mut self.tmp[k]);
            }
        }
        maps.clear();
        let sigma = self.params.sigma_at_64_px * ww as f32 / 64.0;
        for (k, name) in CHANNELS.iter().enumerate() {
            let out = maps.push(name);
            if k < n_channels {
                self.resizer.finish(&self.tmp[k], &mut self.small[k]);
                self.sr.compute(&self.small[k], sigma, out);
            } else {
                *out = Plane::new(ww, wh);
            }
        }
        Ok(())
    }

    fn combine(&self, maps: &FeatureMaps, out: &mut Plane) {
        let p = &self.params;
        let weights = [p.w_i, p.w_rg, p.w_by];
        let Some(first) = maps.get(CHANNELS[0]) else {
            out.reshape(0, 0);
            return;
        };
        out.reshape(first.width(), first.height());
        out.data_mut().fill(0.0);
        for (name, wt) in CHANNELS.iter().zip(weights) {
            if let Some(m) = maps.get(name)
                && wt != 0.0
                && m.width() == out.width()
            {
                for (o, &v) in out.data_mut().iter_mut().zip(m.data()) {
                    *o += wt * v;
                }
            }
        }
        out.normalise();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channels_of_pure_colours_and_grey() {
        let f = CHROMA_FLOOR;
        assert_eq!(rudinac_channels(1.0, 0.0, 0.0, f), [1.0 / 3.0, 1.0, 0.0]); // red
        assert_eq!(rudinac_channels(0.0, 1.0, 0.0, f), [1.0 / 3.0, -1.0, 0.0]); // green
        assert_eq!(rudinac_channels(0.0, 0.0, 1.0, f), [1.0 / 3.0, 0.0, 1.0]); // blue
        assert_eq!(rudinac_channels(1.0, 1.0, 0.0, f), [2.0 / 3.0, 0.0, -1.0]); // yellow
        assert_eq!(rudinac_channels(0.5, 0.5, 0.5, f), [0.5, 0.0, 0.0]); // grey
        // Too dark for hue: only intensity survives.
        let [i, rg, by] = rudinac_channels(0.05, 0.0, 0.09, f);
        assert!((i - 0.14 / 3.0).abs() < 1e-7);
        assert_eq!((rg, by), (0.0, 0.0));
        assert_eq!(rudinac_channels(0.0, 0.0, 0.0, f), [0.0, 0.0, 0.0]);
    }

    #[test]
    fn a_red_patch_on_grey_ground_is_found_through_the_colour_channel() {
        let img = crate::image::RgbPlanes::from_fn(128, 96, |x, y| {
            if (80..90).contains(&x) && (30..40).contains(&y) { [0.6, 0.3, 0.3] } else { [0.4, 0.4, 0.4] }
        });
        let mut m = RudinacModel::new(RudinacParams { w_i: 0.0, w_rg: 1.0, w_by: 0.0, ..RudinacParams::default() });
        let mut maps = FeatureMaps::default();
        assert!(m.features(&img, false, &mut maps).is_ok());
        let mut out = Plane::default();
        m.combine(&maps, &mut out);
        assert_eq!((out.width(), out.height()), (64, 48));
        // The patch sits at working coordinates (40..45, 15..20).
        let peak = out.get(42, 17).unwrap_or(0.0);
        assert!(peak > 0.8, "peak {peak}");
        assert!(out.get(10, 40).unwrap_or(1.0) < 0.2);
    }
}
