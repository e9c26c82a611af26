//! Whole-pipeline regression on the real Mastcam images bundled in `assets/demo/marsdata` (with their
//! MarsData rock masks): the number of hazards and the pixel F1 of the binary map against the
//! mask must stay where they were when this test was written. A deliberate change to the
//! detector updates the table below, with the reason in the commit.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use cairn::eval::PixelCounts;
use cairn::image::{LoadLimits, load_rgb};
use cairn::{FrameResult, Pipeline, Preset};

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/marsdata")
}

fn mask(stem: &str) -> Vec<bool> {
    let img = image::open(assets().join(format!("masks/{stem}.png"))).unwrap().to_rgb8();
    img.pixels().map(|p| p.0.iter().any(|&c| c > 127)).collect()
}

/// (preset file, image stem, kept hazards, pixel F1) as measured.
const EXPECTED: &[(&str, &str, usize, f64)] = &[
    ("default.ron", "1044_1044MR0045730190204467E01_DXXX", 24, 0.6920),
    ("default.ron", "1401_1401ML0068650120601763E01_DXXX", 30, 0.7435),
    ("default.ron", "1524_1524ML0077720070604331E01_DXXX", 13, 0.6395),
    ("default.ron", "522_0522ML0020620010203098E01_DXXX", 23, 0.5707),
    ("spectral_residual.ron", "1044_1044MR0045730190204467E01_DXXX", 16, 0.4919),
    ("spectral_residual.ron", "1401_1401ML0068650120601763E01_DXXX", 11, 0.5055),
    ("spectral_residual.ron", "1524_1524ML0077720070604331E01_DXXX", 7, 0.5714),
    ("spectral_residual.ron", "522_0522ML0020620010203098E01_DXXX", 13, 0.2579),
    ("rudinac.ron", "1044_1044MR0045730190204467E01_DXXX", 12, 0.4138),
    ("rudinac.ron", "1401_1401ML0068650120601763E01_DXXX", 9, 0.4368),
    ("rudinac.ron", "1524_1524ML0077720070604331E01_DXXX", 11, 0.3603),
    ("rudinac.ron", "522_0522ML0020620010203098E01_DXXX", 10, 0.1982),
    ("itti.ron", "1044_1044MR0045730190204467E01_DXXX", 13, 0.6349),
    ("itti.ron", "1401_1401ML0068650120601763E01_DXXX", 14, 0.6635),
    ("itti.ron", "1524_1524ML0077720070604331E01_DXXX", 7, 0.5402),
    ("itti.ron", "522_0522ML0020620010203098E01_DXXX", 9, 0.5299),
    ("mars_mastcam.ron", "1044_1044MR0045730190204467E01_DXXX", 29, 0.7015),
    ("mars_mastcam.ron", "1401_1401ML0068650120601763E01_DXXX", 29, 0.7354),
    ("mars_mastcam.ron", "1524_1524ML0077720070604331E01_DXXX", 14, 0.6579),
    ("mars_mastcam.ron", "522_0522ML0020620010203098E01_DXXX", 28, 0.5565),
];

fn measure(preset: &str, stem: &str) -> (usize, f64) {
    let preset = Preset::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("presets").join(preset)).unwrap();
    let img = load_rgb(&assets().join(format!("images/{stem}.jpg")), LoadLimits::default()).unwrap();
    let mut out = FrameResult::default();
    Pipeline::new(preset).run(&img.rgb, img.is_grey, &mut out).unwrap();
    // With the instance stage on, the kept candidates' pixels are what the frame predicts.
    let (pred, _) = cairn::eval::study::predicted_objects(&out);
    (out.kept_blobs().count(), PixelCounts::of(&pred, &mask(stem)).f1())
}

/// The presets the table covers.
const PRESETS: &[&str] = &["default.ron", "spectral_residual.ron", "rudinac.ron", "itti.ron", "mars_mastcam.ron"];

#[test]
fn bundled_mastcam_images_score_as_recorded() {
    // `CAIRN_UPDATE_REGRESSION=1 cargo test --test regression -- --nocapture` prints a new table.
    if std::env::var_os("CAIRN_UPDATE_REGRESSION").is_some() {
        let mut stems: Vec<String> = std::fs::read_dir(assets().join("images"))
            .unwrap()
            .map(|e| e.unwrap().path().file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        stems.sort();
        for preset in PRESETS {
            for stem in &stems {
                let (n, f1) = measure(preset, stem);
                println!("    (\"{preset}\", \"{stem}\", {n}, {f1:.4}),");
            }
        }
        return;
    }
    for preset in PRESETS {
        assert!(EXPECTED.iter().any(|e| e.0 == *preset), "{preset} has no recorded rows");
    }
    for &(preset, stem, n, f1) in EXPECTED {
        let (got_n, got_f1) = measure(preset, stem);
        assert!(got_n.abs_diff(n) <= 1, "{preset} {stem}: {got_n} hazards, recorded {n}");
        assert!((got_f1 - f1).abs() < 0.02, "{preset} {stem}: pixel F1 {got_f1:.4}, recorded {f1:.4}");
    }
}
