//! The grey spectral residual model (Hou & Zhang 2007) at a working width.

use serde::{Deserialize, Serialize};

use super::spectral::{SIGMA_AT_64_PX, SpectralResidual};
use super::{FeatureMaps, ModelKind, SaliencyModel, WorkingWidth};
use crate::image::resize::AreaResizer;
use crate::image::{Plane, RgbSource, RowScratch};

/// Parameters of the grey spectral residual model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpectralParams {
    /// Resolution the transform runs at.
    pub working_width: WorkingWidth,
    /// Gaussian sigma in pixels at a 64 px working width; it scales with the width so every
    /// width blurs the same fraction of the image.
    pub sigma_at_64_px: f32,
}

impl Default for SpectralParams {
    fn default() -> Self {
        Self { working_width: WorkingWidth::Px(64), sigma_at_64_px: SIGMA_AT_64_PX }
    }
}

/// The grey spectral residual model with its buffers.
#[derive(Debug, Default)]
pub struct SpectralModel {
    /// Its parameters.
    pub params: SpectralParams,
    sr: SpectralResidual,
    resizer: AreaResizer,
    row: Vec<f32>,
    scratch: RowScratch,
    int_acc: Vec<u16>,
    tmp: Plane,
    small: Plane,
}

/// Name of the model's one feature map.
pub const SR_MAP: &str = "SR";

impl SpectralModel {
    /// A model with `params`.
    #[must_use]
    pub fn new(params: SpectralParams) -> Self {
        Self { params, ..Self::default() }
    }
}

impl SaliencyModel for SpectralModel {
    fn kind(&self) -> ModelKind {
        ModelKind::SpectralResidual
    }

    fn features(&mut self, img: &dyn RgbSource, _is_grey: bool, maps: &mut FeatureMaps) -> Result<(), String> {
        let (w, h) = img.size();
        let (ww, wh) = self.params.working_width.size_for(w, h)?;
        if !self.resizer.fits((w, h), (ww, wh)) {
            self.resizer = AreaResizer::new(w, h, ww, wh);
        }
        // Grey row by row, reduced as it is made: the full-size grey image is never stored.
        self.row.resize(w, 0.0);
        self.resizer.begin(&mut self.tmp);
        if let Some(bytes) = img.as_bytes() {
            for y in 0..h {
                self.resizer.push_grey_bytes(y, bytes.rows(y), &mut self.tmp, &mut self.int_acc);
            }
            self.resizer.fold_int(&mut self.int_acc, &mut self.tmp);
        } else {
            for y in 0..h {
                img.grey_row(y, &mut self.scratch, &mut self.row);
                self.resizer.push_row(y, &self.row, &mut self.tmp);
            }
        }
        self.resizer.finish(&self.tmp, &mut self.small);
        maps.clear();
        let sigma = self.params.sigma_at_64_px * ww as f32 / 64.0;
        self.sr.compute(&self.small, sigma, maps.push(SR_MAP));
        Ok(())
    }

    fn combine(&self, maps: &FeatureMaps, out: &mut Plane) {
        match maps.get(SR_MAP) {
            Some(m) => out.clone_from(m),
            None => out.reshape(0, 0),
        }
    }
}
