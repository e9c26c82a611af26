//! Ground truth beside a source, for scoring a frame live: MarsData-style `masks/<stem>.png`
//! (in the images' folder or beside it) or a synthetic sequence's `truth/<stem>_ids.png`.

use std::path::{Path, PathBuf};

use super::masks::{ObjectCounts, PixelCounts, read_flags, score_image};
use crate::error::{Error, Result};
use crate::input::frames::FrameSource;
use crate::segment::BinaryMap;

/// A frame's rock pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthMask {
    /// Where it was read from.
    pub path: PathBuf,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// True on rock, row-major.
    pub rock: Vec<bool>,
}

/// A synthetic sequence's instance image: each pixel the id of the rock seen there, 0 for none.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IdImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major ids.
    pub ids: Vec<u16>,
}

impl IdImage {
    /// Reads `truth/<stem>_ids.png` (16-bit grey).
    pub fn load(path: &Path) -> Result<Self> {
        let img = ::image::ImageReader::open(path)
            .map_err(|e| Error::io(path, "cannot read truth", e))?
            .decode()
            .map_err(|e| Error::decode(path, e))?
            .into_luma16();
        Ok(Self { width: img.width() as usize, height: img.height() as usize, ids: img.into_raw() })
    }

    /// The rock at (x, y), if any.
    #[must_use]
    pub fn get(&self, x: usize, y: usize) -> Option<u16> {
        (x < self.width).then(|| self.ids.get(y * self.width + x).copied()).flatten().filter(|&id| id != 0)
    }
}

/// How one binary map scores against a truth mask.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveScore {
    /// Object-level counts (box IoU matching).
    pub objects: ObjectCounts,
    /// Pixel-level counts.
    pub pixels: PixelCounts,
}

/// The truth file for frame `i`, when the source has one.
#[must_use]
pub fn truth_path(source: &FrameSource, i: usize) -> Option<PathBuf> {
    let image = source.path(i)?;
    let stem = image.file_stem()?.to_string_lossy().into_owned();
    match source {
        FrameSource::Stereo(seq) => {
            Some(seq.root.join("truth").join(format!("{stem}_ids.png"))).filter(|p| p.is_file())
        }
        // A bag's truth would be a topic of its own: none is read yet.
        FrameSource::Bag(_) => None,
        FrameSource::Mono(..) => {
            let dir = image.parent()?;
            let candidates = [dir.join("masks"), dir.parent().map(|p| p.join("masks")).unwrap_or_default()];
            candidates.into_iter().map(|d| d.join(format!("{stem}.png"))).find(|p| p.is_file())
        }
    }
}

/// Reads a truth file: an id image (`*_ids.png`, rock where non-zero) or a 0/255 mask.
pub fn load_truth(path: &Path) -> Result<TruthMask> {
    let is_ids = path.file_stem().is_some_and(|s| s.to_string_lossy().ends_with("_ids"));
    let (width, height, rock) = if is_ids {
        let img = IdImage::load(path)?;
        (img.width, img.height, img.ids.iter().map(|&v| v != 0).collect())
    } else {
        read_flags(path)?
    };
    Ok(TruthMask { path: path.to_path_buf(), width, height, rock })
}

impl TruthMask {
    /// Scores what a frame predicts: its kept instance candidates when the instance stage ran
    /// (one object each), else its binary map. `None` when the sizes differ.
    #[must_use]
    pub fn score_frame(&self, result: &crate::pipeline::FrameResult) -> Option<LiveScore> {
        if (result.width, result.height) != (self.width, self.height) {
            return None;
        }
        let (pred, objects) = super::study::predicted_objects(result);
        let s =
            super::masks::score_image_objects("", self.width, self.height, &self.rock, &pred, objects.as_deref(), None);
        Some(LiveScore { objects: s.objects, pixels: s.counts })
    }

    /// Scores `binary`; `None` when the sizes differ.
    #[must_use]
    pub fn score(&self, binary: &BinaryMap) -> Option<LiveScore> {
        if (binary.width(), binary.height()) != (self.width, self.height) {
            return None;
        }
        let pred: Vec<bool> = binary.data().iter().map(|&v| v != 0).collect();
        let s = score_image("", self.width, self.height, &self.rock, &pred, None);
        Some(LiveScore { objects: s.objects, pixels: s.counts })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_binary_map_equal_to_the_truth_scores_one() {
        let (w, h) = (40, 30);
        let rock: Vec<bool> = (0..w * h).map(|i| (10..20).contains(&(i % w)) && (5..15).contains(&(i / w))).collect();
        let truth = TruthMask { path: PathBuf::new(), width: w, height: h, rock: rock.clone() };
        let Some(binary) = BinaryMap::from_vec(w, h, rock.iter().map(|&r| u8::from(r) * 255).collect()) else {
            panic!("sizes match");
        };
        let Some(s) = truth.score(&binary) else { panic!("sizes match") };
        assert_eq!((s.objects.tp, s.objects.fp, s.objects.fn_), (1, 0, 0));
        assert_eq!(s.pixels.f1(), 1.0);
        assert!(truth.score(&BinaryMap::new(w + 1, h)).is_none());
    }

    #[test]
    fn the_bundled_demo_has_truth_for_its_sequence_and_its_mastcam_images() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo");
        for dir in ["sequence", "marsdata/images"] {
            let Ok(source) = FrameSource::open(&assets.join(dir)) else { panic!("{dir} opens") };
            let Some(p) = truth_path(&source, 0) else { panic!("{dir} has truth") };
            let Ok(t) = load_truth(&p) else { panic!("{} loads", p.display()) };
            assert!(t.rock.iter().any(|&r| r), "{} marks some rock", p.display());
        }
    }
}
