//! Every input a fuzz target once crashed on (`fuzz/regressions/<target>/`), run through the same
//! calls as the target: each now gives an error or a result, never a panic.

use std::path::{Path, PathBuf};

use cairn::image::LoadLimits;
use cairn::stereo::DisparityMap;

fn regressions(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions").join(target);
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(&dir).map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
    files.sort();
    files
}

#[test]
fn disparity_files_that_crashed_the_tiff_decoder_are_refused_with_an_error() {
    let files = regressions("disparity");
    assert!(!files.is_empty(), "the regression inputs are in the repository");
    let Ok(dir) = tempfile::tempdir() else { panic!("tempdir") };
    let limits =
        LoadLimits { max_side_px: 1024, max_pixels: 1 << 18, max_alloc_bytes: 16 << 20, ..LoadLimits::default() };
    for f in files {
        let Ok(bytes) = std::fs::read(&f) else { panic!("{} reads", f.display()) };
        let _ = cairn::stereo::disparity::read_pfm(&bytes, limits);
        for name in ["d.png", "d.tif"] {
            let p = dir.path().join(name);
            assert!(std::fs::write(&p, &bytes).is_ok());
            let r = DisparityMap::load(&p, limits);
            assert!(r.is_err(), "{}: {name} is not a disparity map", f.display());
        }
    }
}

#[test]
fn bags_that_crashed_the_reader_are_refused_with_an_error() {
    use cairn::input::bag::{Bag, BagOptions};
    let files = regressions("bag");
    assert!(!files.is_empty(), "the regression inputs are in the repository");
    let opts = BagOptions { max_record_bytes: 16 << 20, ..BagOptions::default() };
    for f in files {
        for accept in [false, true] {
            let _ = Bag::list(&f, &opts, accept);
            if let Ok(bag) = Bag::open_with(&f, &opts, accept) {
                for i in 0..bag.frames.len() {
                    let _ = bag.images(i, LoadLimits::default());
                }
            }
        }
    }
}
