//! The table of damaged files: each is refused as a bad frame with a one-line reason, and with
//! `--accept-damaged` processed with its lost rows masked out and flagged in the JSONL.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn cairn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cairn"))
}

/// A textured 320×240 scene with a few dark "rocks": every 8×8 block has detail, as a real
/// frame does.
fn scene() -> image::RgbImage {
    image::RgbImage::from_fn(320, 240, |x, y| {
        let n = ((x.wrapping_mul(2_654_435_761) ^ y.wrapping_mul(40_503)).wrapping_mul(2_246_822_519) >> 26) as u8;
        let rock = [(80u32, 60u32, 18u32), (220, 150, 25), (150, 200, 14)]
            .iter()
            .any(|&(cx, cy, r)| (x.abs_diff(cx)).pow(2) + (y.abs_diff(cy)).pow(2) < r * r);
        let base = if rock { 40 } else { 150 };
        image::Rgb([base + n, base + n / 2 + 10, base + 5])
    })
}

fn jpeg(img: &image::DynamicImage) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Jpeg).unwrap();
    out.into_inner()
}

fn encoded(img: &image::DynamicImage, f: image::ImageFormat) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, f).unwrap();
    out.into_inner()
}

/// Where the scan data starts (after the SOS segment).
fn scan_start(b: &[u8]) -> usize {
    let sos = b.windows(2).position(|w| w == [0xFF, 0xDA]).unwrap();
    sos + 2 + (usize::from(b[sos + 2]) << 8 | usize::from(b[sos + 3]))
}

/// A grey 320×240 TIFF laid out as cameras write it: the directory first, then strips of 16
/// rows, uncompressed.
fn tiff_directory_first(data: &[u8], bits: u16) -> Vec<u8> {
    let (w, h, rows) = (320u32, 240u32, 16u32);
    let strips = h.div_ceil(rows);
    let line = w * u32::from(bits / 8);
    let entries: u16 = 9;
    let ifd_len = 2 + 12 * u32::from(entries) + 4;
    let offsets_at = 8 + ifd_len;
    let counts_at = offsets_at + 4 * strips;
    let data_at = counts_at + 4 * strips;
    let mut b = b"II*\0".to_vec();
    b.extend_from_slice(&8u32.to_le_bytes());
    b.extend_from_slice(&entries.to_le_bytes());
    let mut entry = |tag: u16, typ: u16, count: u32, value: u32| {
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&typ.to_le_bytes());
        b.extend_from_slice(&count.to_le_bytes());
        b.extend_from_slice(&value.to_le_bytes());
    };
    entry(256, 4, 1, w); // width
    entry(257, 4, 1, h); // height
    entry(258, 3, 1, u32::from(bits)); // bits per sample
    entry(259, 3, 1, 1); // no compression
    entry(262, 3, 1, 1); // black is zero
    entry(273, 4, strips, offsets_at); // strip offsets
    entry(277, 3, 1, 1); // samples per pixel
    entry(278, 4, 1, rows); // rows per strip
    entry(279, 4, strips, counts_at); // strip byte counts
    b.extend_from_slice(&0u32.to_le_bytes());
    for s in 0..strips {
        b.extend_from_slice(&(data_at + s * rows * line).to_le_bytes());
    }
    for s in 0..strips {
        b.extend_from_slice(&(rows.min(h - s * rows) * line).to_le_bytes());
    }
    b.extend_from_slice(data);
    b
}

fn cut(b: &[u8], share: f64) -> Vec<u8> {
    b[..(b.len() as f64 * share) as usize].to_vec()
}

/// A damaged file and what is expected of it.
struct Case {
    name: &'static str,
    file: &'static str,
    bytes: Vec<u8>,
    /// Text the refusal must contain.
    says: &'static str,
    /// With `--accept-damaged`: the rows the lost part must start within, or `None` when the file
    /// is refused even then (nothing to keep, or no way to place the damage).
    rows: Option<(usize, usize)>,
}

fn cases() -> Vec<Case> {
    let colour = image::DynamicImage::ImageRgb8(scene());
    let grey = image::DynamicImage::ImageLuma8(image::DynamicImage::ImageRgb8(scene()).to_luma8());
    let grey16 = image::DynamicImage::ImageLuma16(image::DynamicImage::ImageRgb8(scene()).to_luma16());
    let rgb16 = image::DynamicImage::ImageRgb16(image::DynamicImage::ImageRgb8(scene()).to_rgb16());
    let j = jpeg(&colour);
    let jg = jpeg(&grey);
    let s = scan_start(&j);
    let scan = j.len() - s;
    let mid = |share: f64| s + (scan as f64 * share) as usize;
    let p8 = encoded(&colour, image::ImageFormat::Png);
    let p16 = encoded(&grey16, image::ImageFormat::Png);
    let prgb16 = encoded(&rgb16, image::ImageFormat::Png);
    let t8 = encoded(&colour, image::ImageFormat::Tiff);
    let t16 = encoded(&grey16, image::ImageFormat::Tiff);
    let ifd_first = tiff_directory_first(&grey.to_luma8().into_raw(), 8);
    let ifd_first16 = tiff_directory_first(
        &grey16.to_luma16().into_raw().iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<_>>(),
        16,
    );

    let mut premature_eoi = j[..mid(0.4)].to_vec();
    premature_eoi.extend_from_slice(&[0xFF, 0xD9]);
    let mut corrupt = j.clone();
    // A burst of line noise in the middle of the scan (a fixed pseudo-random sequence).
    let mut x = 0x1234_5678u32;
    for b in &mut corrupt[mid(0.5)..mid(0.5) + 400] {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        *b = (x >> 24) as u8;
    }
    let mut marker = j.clone();
    let m = mid(0.6);
    marker[m..m + 2].copy_from_slice(&[0xFF, 0xC4]);
    let mut crc = p8.clone();
    let idat = crc.windows(4).position(|w| w == b"IDAT").unwrap();
    let at = idat + 4 + (crc.len() - idat) / 2;
    crc[at] ^= 0x5A;
    // The CRC field itself changed: the data is whole but cannot be trusted.
    let mut bad_crc = p8.clone();
    let len = u32::from_be_bytes([p8[idat - 4], p8[idat - 3], p8[idat - 2], p8[idat - 1]]) as usize;
    bad_crc[idat + 4 + len] ^= 0xFF;

    vec![
        Case {
            name: "JPEG cut to a third",
            file: "third.jpg",
            bytes: cut(&j, 0.33),
            says: "cut short",
            rows: Some((1, 120)),
        },
        Case {
            name: "JPEG cut at two thirds",
            file: "two_thirds.jpg",
            bytes: cut(&j, 0.67),
            says: "cut short",
            rows: Some((80, 200)),
        },
        Case {
            name: "JPEG missing its last kilobyte",
            file: "tail.jpg",
            bytes: j[..j.len() - 1024].to_vec(),
            says: "cut short",
            rows: Some((150, 239)),
        },
        Case {
            name: "JPEG with a premature end-of-image marker",
            file: "eoi.jpg",
            bytes: premature_eoi,
            says: "an end-of-image marker inside the scan",
            rows: Some((40, 140)),
        },
        Case {
            name: "JPEG with line noise in its scan",
            file: "noise.jpg",
            bytes: corrupt,
            says: "damaged image",
            rows: Some((60, 200)),
        },
        Case {
            name: "JPEG with a marker in its scan",
            file: "marker.jpg",
            bytes: marker,
            says: "a marker inside the scan",
            rows: Some((100, 200)),
        },
        Case {
            name: "grey JPEG cut in half",
            file: "grey.jpg",
            bytes: cut(&jg, 0.5),
            says: "cut short",
            rows: Some((60, 180)),
        },
        Case {
            name: "JPEG cut right after its scan header",
            file: "header.jpg",
            bytes: j[..s + 4].to_vec(),
            says: "from row 0 of 240 (no row decoded, nothing to keep)",
            rows: None,
        },
        Case {
            name: "PNG cut in half",
            file: "half.png",
            bytes: cut(&p8, 0.5),
            says: "damaged PNG data",
            rows: Some((60, 180)),
        },
        Case {
            name: "PNG with a corrupt byte in its data",
            file: "byte.png",
            bytes: crc,
            says: "damaged PNG data",
            rows: Some((60, 200)),
        },
        Case {
            name: "PNG whose data fails its CRC",
            file: "crc.png",
            bytes: bad_crc,
            says: "CRC error",
            rows: Some((1, 240)),
        },
        Case {
            name: "16-bit grey PNG cut at a third",
            file: "g16.png",
            bytes: cut(&p16, 0.33),
            says: "damaged PNG data",
            rows: Some((20, 140)),
        },
        Case {
            name: "16-bit RGB PNG cut at two thirds",
            file: "rgb16.png",
            bytes: cut(&prgb16, 0.67),
            says: "damaged PNG data",
            rows: Some((100, 220)),
        },
        Case { name: "PNG cut inside its header", file: "head.png", bytes: p8[..40].to_vec(), says: "t", rows: None },
        // `image` writes the directory after the data: cut, the file has none.
        Case {
            name: "TIFF cut in half (directory last)",
            file: "half.tif",
            bytes: cut(&t8, 0.5),
            says: "damaged TIFF file",
            rows: None,
        },
        Case {
            name: "16-bit TIFF cut at a third (directory last)",
            file: "g16.tif",
            bytes: cut(&t16, 0.33),
            says: "damaged TIFF file",
            rows: None,
        },
        Case {
            name: "TIFF (directory first) cut in half",
            file: "strips.tif",
            bytes: cut(&ifd_first, 0.5),
            says: "damaged TIFF data",
            rows: Some((96, 128)),
        },
        Case {
            name: "16-bit TIFF (directory first) cut at two thirds",
            file: "strips16.tif",
            bytes: cut(&ifd_first16, 0.67),
            says: "damaged TIFF data",
            rows: Some((144, 176)),
        },
    ]
}

/// A 320×240 stereo sequence in `seq`: the rig and each (name, left bytes, right bytes) pair.
fn stereo_sequence(seq: &Path, pairs: &[(&str, &[u8], &[u8])]) {
    for side in ["left", "right"] {
        std::fs::create_dir_all(seq.join(side)).unwrap();
    }
    let rig = "(width: 320, height: 240, fx: 300.0, fy: 300.0, cx: 159.5, cy: 119.5, baseline_m: 0.1)";
    std::fs::write(seq.join("rig.ron"), rig).unwrap();
    for (name, left, right) in pairs {
        std::fs::write(seq.join("left").join(name), left).unwrap();
        std::fs::write(seq.join("right").join(name), right).unwrap();
    }
}

fn records(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn damaged_files_are_refused_with_a_reason_and_accepted_with_their_lost_rows_masked() {
    let dir = tempfile::tempdir().unwrap();
    let mut table = Vec::new();
    for c in cases() {
        let path: PathBuf = dir.path().join(c.file);
        std::fs::write(&path, &c.bytes).unwrap();
        let out = dir.path().join(format!("{}.jsonl", c.file));
        let run = cairn().arg("run").arg("--input").arg(&path).arg("--out").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&run.stderr).into_owned();
        assert!(!run.status.success(), "{}: accepted without --accept-damaged\n{err}", c.name);
        let line = err.lines().find(|l| l.contains(c.file)).unwrap_or_default().to_string();
        assert!(line.starts_with("cairn: skipped frame 0: ") && line.contains(c.file), "{}: {err}", c.name);
        assert!(line.contains(c.says), "{}: expected {:?} in {line}", c.name, c.says);
        assert!(!err.contains("panicked"), "{}: {err}", c.name);
        assert_eq!(records(&out).len(), 0, "{}: a refused frame has no record", c.name);

        let run = cairn()
            .arg("run")
            .arg("--input")
            .arg(&path)
            .arg("--out")
            .arg(&out)
            .arg("--accept-damaged")
            .output()
            .unwrap();
        let err2 = String::from_utf8_lossy(&run.stderr).into_owned();
        match c.rows {
            None => {
                assert!(!run.status.success(), "{}: nothing to keep, yet accepted\n{err2}", c.name);
                table.push(format!(
                    "{} | refused | refused: {}",
                    c.name,
                    line.trim_start_matches("cairn: skipped frame 0: ")
                ));
            }
            Some((lo, hi)) => {
                assert!(run.status.success(), "{}: --accept-damaged refused it\n{err2}", c.name);
                let recs = records(&out);
                assert_eq!(recs.len(), 1, "{}", c.name);
                let from = recs[0]["damaged"]["rows_from"].as_u64().unwrap_or(u64::MAX) as usize;
                assert!((lo..=hi).contains(&from), "{}: lost rows from {from}, expected {lo}..={hi}", c.name);
                assert!(recs[0]["damaged"]["reason"].as_str().is_some_and(|r| !r.is_empty()), "{}", c.name);
                // Nothing is found in the lost rows.
                for h in recs[0]["hazards"].as_array().unwrap() {
                    let b: Vec<u64> = h["bbox"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
                    assert!(
                        (b[1] + b[3]) as usize <= from,
                        "{}: a box {b:?} reaches the lost rows from {from}",
                        c.name
                    );
                }
                assert!(err2.contains("is damaged") && err2.contains("are masked out"), "{}: {err2}", c.name);
                let kept = if from >= 240 {
                    "flagged, every row decoded".to_string()
                } else {
                    format!("rows {from}-239 masked")
                };
                table.push(format!("{} | {} | {kept}", c.name, line.trim_start_matches("cairn: skipped frame 0: ")));
            }
        }
    }
    assert!(table.len() >= 15, "{} cases", table.len());
    eprintln!("{}", table.join("\n"));
}

#[test]
fn a_whole_file_has_no_damage_record() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("whole.jpg");
    std::fs::write(&path, jpeg(&image::DynamicImage::ImageRgb8(scene()))).unwrap();
    let out = dir.path().join("w.jsonl");
    let run = cairn().arg("run").arg("--input").arg(&path).arg("--out").arg(&out).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(records(&out)[0].get("damaged").is_none());
}

#[test]
fn a_damaged_right_image_masks_the_pair_from_its_lost_rows() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let j = jpeg(&image::DynamicImage::ImageRgb8(scene()));
    stereo_sequence(&seq, &[("a.jpg", &j, &j), ("b.jpg", &j, &cut(&j, 0.5))]);
    let out = dir.path().join("s.jsonl");
    let run = cairn().arg("run").arg("--input").arg(&seq).arg("--out").arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("skipped frame 1") && err.contains("right") && err.contains("b.jpg: damaged image"), "{err}");
    assert_eq!(records(&out).len(), 1);
    let run =
        cairn().arg("run").arg("--input").arg(&seq).arg("--out").arg(&out).arg("--accept-damaged").output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let recs = records(&out);
    assert_eq!(recs.len(), 2);
    assert!(recs[0].get("damaged").is_none());
    let from = recs[1]["damaged"]["rows_from"].as_u64().unwrap();
    assert!((40..200).contains(&from), "{from}");
}

#[test]
fn a_damaged_disparity_file_is_refused_with_or_without_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let j = jpeg(&image::DynamicImage::ImageRgb8(scene()));
    // A 16-bit PNG and a PFM disparity map (what a sequence's disparity/ holds), each cut short.
    let disp = image::ImageBuffer::<image::Luma<u16>, _>::from_fn(320, 240, |x, _| image::Luma([(2560 + x) as u16]));
    let png16 = encoded(&image::DynamicImage::ImageLuma16(disp), image::ImageFormat::Png);
    let mut pfm = b"Pf\n320 240\n-1\n".to_vec();
    for i in 0..320 * 240 {
        pfm.extend_from_slice(&(10.0 + (i % 320) as f32 / 100.0).to_le_bytes());
    }
    for (name, bytes, says) in [("a.png", cut(&png16, 0.5), "a.png: "), ("a.pfm", cut(&pfm, 0.5), "a.pfm: ")] {
        let seq = dir.path().join(format!("seq-{name}"));
        stereo_sequence(&seq, &[("a.jpg", &j, &j)]);
        std::fs::create_dir_all(seq.join("disparity")).unwrap();
        std::fs::write(seq.join("disparity").join(name), &bytes).unwrap();
        for flag in [None, Some("--accept-damaged")] {
            let mut cmd = cairn();
            cmd.arg("run").arg("--input").arg(&seq);
            cmd.args(flag);
            let run = cmd.output().unwrap();
            let err = String::from_utf8_lossy(&run.stderr);
            assert!(!run.status.success(), "{name} {flag:?}: {err}");
            let line = err.lines().find(|l| l.contains(says)).unwrap_or_default();
            assert!(line.starts_with("cairn: skipped frame 0: ") && !err.contains("panicked"), "{name}: {err}");
        }
    }
}
