//! Saliency models behind one interface. Each model computes named feature maps (the expensive
//! part) and combines them with its weights into a map at working resolution (the cheap part),
//! so a weight change only recombines.

mod fastmath;
pub mod itti;
pub mod pyramid;
mod rudinac;
pub mod spectral;
mod sr_model;

use serde::{Deserialize, Serialize};

pub use itti::{IttiModel, IttiParams};
pub use rudinac::{RudinacModel, RudinacParams, rudinac_channels};
pub use spectral::SpectralResidual;
pub use sr_model::{SpectralModel, SpectralParams};

use crate::image::{Plane, RgbSource};

/// Which model turns the image into a saliency map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ModelKind {
    /// Hou & Zhang 2007 spectral residual on the grey image.
    SpectralResidual,
    /// Rudinac & Jonker 2010: spectral residual on intensity, red-green and blue-yellow.
    Rudinac,
    /// Itti, Koch & Niebur 1998: 42 centre-surround feature maps over Gaussian pyramids.
    #[default]
    Itti,
}

impl ModelKind {
    /// Stable lower-case id used in file names and bench stage ids.
    #[must_use]
    pub fn id(self) -> &'static str {
        match self {
            ModelKind::SpectralResidual => "sr",
            ModelKind::Rudinac => "rudinac",
            ModelKind::Itti => "itti",
        }
    }
}

/// The resolution a spectral model works at: a width in pixels (aspect ratio kept) or the
/// input's own size.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum WorkingWidth {
    /// This many pixels wide; the height follows the aspect ratio.
    Px(u32),
    /// The input's full resolution.
    Full,
}

impl Default for WorkingWidth {
    fn default() -> Self {
        // Hou & Zhang's setting: saliency is a property of the coarse layout.
        WorkingWidth::Px(64)
    }
}

impl WorkingWidth {
    /// The working size for an input of `width` x `height`, or an error when the requested width
    /// is wider than the input.
    pub fn size_for(self, width: usize, height: usize) -> Result<(usize, usize), String> {
        match self {
            WorkingWidth::Full => Ok((width, height)),
            WorkingWidth::Px(0) => Err("working width must be at least 1 px".into()),
            WorkingWidth::Px(n) if n as usize > width => {
                Err(format!("working width {n} px is wider than the {width}x{height} image"))
            }
            WorkingWidth::Px(n) => Ok(crate::image::resize::working_size(width, height, n as usize)),
        }
    }

    /// A short tag for stage ids and reports: `w64`, `full`.
    #[must_use]
    pub fn tag(self) -> String {
        match self {
            WorkingWidth::Px(n) => format!("w{n}"),
            WorkingWidth::Full => "full".into(),
        }
    }
}

/// A map with a name, at whatever resolution its model made it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NamedMap {
    /// The map's name, e.g. `I`, `RG`, `BY`.
    pub name: String,
    /// Its values, normalised to [0, 1].
    pub map: Plane,
}

/// The named intermediate maps of one model on one frame. Storage is reused between frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FeatureMaps {
    maps: Vec<NamedMap>,
    len: usize,
    /// The size of the image the maps were made from, for models whose maps sit on their own
    /// sampling grid (Itti's pyramid).
    pub input_size: Option<(usize, usize)>,
}

impl FeatureMaps {
    /// Forgets the maps but keeps their storage.
    pub fn clear(&mut self) {
        self.len = 0;
        self.input_size = None;
    }

    /// A plane to write the next map into, named `name`.
    pub fn push(&mut self, name: &str) -> &mut Plane {
        if self.len == self.maps.len() {
            self.maps.push(NamedMap::default());
        }
        let slot = &mut self.maps[self.len];
        slot.name.clear();
        slot.name.push_str(name);
        self.len += 1;
        &mut slot.map
    }

    /// The maps in the order the model made them.
    pub fn iter(&self) -> std::slice::Iter<'_, NamedMap> {
        self.maps[..self.len].iter()
    }

    /// The map called `name`.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<&Plane> {
        self.iter().find(|m| m.name == name).map(|m| &m.map)
    }

    /// Number of maps.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there is no map.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl<'a> IntoIterator for &'a FeatureMaps {
    type Item = &'a NamedMap;
    type IntoIter = std::slice::Iter<'a, NamedMap>;

    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

/// What every saliency model offers.
pub trait SaliencyModel {
    /// The model's kind.
    fn kind(&self) -> ModelKind;

    /// Computes the feature maps of `img` (already pre-processed). `is_grey` tells the model the
    /// image has no colour, so colour channels may be skipped.
    fn features(&mut self, img: &dyn RgbSource, is_grey: bool, maps: &mut FeatureMaps) -> Result<(), String>;

    /// Combines the feature maps with the model's weights into a map in [0, 1] at working
    /// resolution.
    fn combine(&self, maps: &FeatureMaps, out: &mut Plane);
}
