//! The catalogue of bad (and odd but valid) inputs: one row per case, each run through the CLI.
//! Every refusal is one line on stderr that names the file and the cause; nothing panics; in a
//! sequence the other frames are still processed.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines)]

use std::ffi::OsString;
use std::path::Path;
use std::process::Command;

/// What a case expects.
struct Expect {
    /// Exit status success.
    ok: bool,
    /// Text stderr must contain (the file and the cause).
    says: &'static str,
    /// JSONL lines written (frames processed), when the case writes one.
    lines: Option<usize>,
}

fn cairn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cairn"))
}

fn png(path: &Path, w: u32, h: u32) {
    image::RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 7 % 255) as u8, (y * 5 % 255) as u8, 90]))
        .save(path)
        .unwrap();
}

fn textured_pair(dir: &Path, name: &str) {
    let tex = |x: u32, y: u32| {
        ((x.wrapping_mul(2_654_435_761) ^ y.wrapping_mul(40_503)).wrapping_mul(2_246_822_519) >> 24) as u8
    };
    let l = image::RgbImage::from_fn(96, 64, |x, y| image::Rgb([tex(x + 100, y), tex(x + 100, y), tex(x + 100, y)]));
    let r = image::RgbImage::from_fn(96, 64, |x, y| image::Rgb([tex(x + 108, y), tex(x + 108, y), tex(x + 108, y)]));
    std::fs::create_dir_all(dir.join("left")).unwrap();
    std::fs::create_dir_all(dir.join("right")).unwrap();
    l.save(dir.join("left").join(name)).unwrap();
    r.save(dir.join("right").join(name)).unwrap();
}

const RIG: &str = "(width: 96, height: 64, fx: 80.0, fy: 80.0, cx: 47.5, cy: 31.5, baseline_m: 0.1)";

/// A three-frame stereo sequence.
fn sequence(dir: &Path) {
    std::fs::write(dir.join("rig.ron"), RIG).unwrap();
    for n in ["a.png", "b.png", "c.png"] {
        textured_pair(dir, n);
    }
}

fn pfm(w: u32, h: u32, v: f32) -> Vec<u8> {
    let mut b = format!("Pf\n{w} {h}\n-1\n").into_bytes();
    for _ in 0..w * h {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

type Setup = fn(&Path) -> Vec<OsString>;

fn os(v: &[&str]) -> Vec<OsString> {
    v.iter().map(OsString::from).collect()
}

fn run_input(dir: &Path, input: &Path) -> Vec<OsString> {
    let mut a = os(&["run", "--input"]);
    a.push(input.into());
    a.push("--out".into());
    a.push(dir.join("out.jsonl").into());
    a
}

fn with_preset(dir: &Path, text: &str) -> Vec<OsString> {
    let img = dir.join("i.png");
    png(&img, 80, 60);
    std::fs::write(dir.join("p.ron"), text).unwrap();
    let mut a = run_input(dir, &img);
    a.push("--preset".into());
    a.push(dir.join("p.ron").into());
    a
}

fn cases() -> Vec<(&'static str, Setup, Expect)> {
    let refused = |says| Expect { ok: false, says, lines: None };
    let accepted = |lines| Expect { ok: true, says: "0 failed", lines: Some(lines) };
    vec![
        (
            "empty file",
            |d| {
                std::fs::write(d.join("e.png"), b"").unwrap();
                run_input(d, &d.join("e.png"))
            },
            Expect { ok: false, says: "e.png: not a readable image: the file is empty", lines: Some(0) },
        ),
        (
            "truncated PNG",
            |d| {
                png(&d.join("full.png"), 64, 64);
                let b = std::fs::read(d.join("full.png")).unwrap();
                std::fs::write(d.join("t.png"), &b[..b.len() / 2]).unwrap();
                run_input(d, &d.join("t.png"))
            },
            Expect { ok: false, says: "t.png: damaged image: damaged PNG data", lines: Some(0) },
        ),
        (
            "truncated JPEG",
            |d| {
                let img = image::RgbImage::from_fn(64, 64, |x, y| image::Rgb([x as u8, y as u8, 7]));
                img.save(d.join("full.jpg")).unwrap();
                let b = std::fs::read(d.join("full.jpg")).unwrap();
                std::fs::write(d.join("t.jpg"), &b[..b.len() / 3]).unwrap();
                run_input(d, &d.join("t.jpg"))
            },
            Expect {
                ok: false,
                says: "t.jpg: damaged image: damaged JPEG file: Format error decoding Jpeg: I/O errors Not enough bytes",
                lines: Some(0),
            },
        ),
        (
            "text named .png",
            |d| {
                std::fs::write(d.join("x.png"), b"hello, I am not an image").unwrap();
                run_input(d, &d.join("x.png"))
            },
            Expect { ok: false, says: "x.png: not a readable image", lines: Some(0) },
        ),
        (
            "1x1 image",
            |d| {
                png(&d.join("one.png"), 1, 1);
                run_input(d, &d.join("one.png"))
            },
            accepted(1),
        ),
        (
            "header claims 100000x100000",
            |d| {
                // A valid PNG signature and IHDR for 100000×100000, nothing after it.
                let mut b = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A, 0, 0, 0, 13];
                b.extend_from_slice(b"IHDR");
                b.extend_from_slice(&100_000u32.to_be_bytes());
                b.extend_from_slice(&100_000u32.to_be_bytes());
                b.extend_from_slice(&[8, 2, 0, 0, 0]);
                let crc = crc32(&b[12..]);
                b.extend_from_slice(&crc.to_be_bytes());
                // One tiny IDAT (an empty zlib stream) and IEND: a decoder reads the header, then
                // would allocate 30 GB for the pixels.
                let idat = [0x78, 0x9C, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01];
                b.extend_from_slice(&(idat.len() as u32).to_be_bytes());
                let start = b.len();
                b.extend_from_slice(b"IDAT");
                b.extend_from_slice(&idat);
                let crc = crc32(&b[start..]);
                b.extend_from_slice(&crc.to_be_bytes());
                b.extend_from_slice(&[0, 0, 0, 0]);
                b.extend_from_slice(b"IEND");
                b.extend_from_slice(&crc32(b"IEND").to_be_bytes());
                std::fs::write(d.join("bomb.png"), b).unwrap();
                run_input(d, &d.join("bomb.png"))
            },
            Expect { ok: false, says: "bomb.png: image header claims 100000x100000 pixels", lines: Some(0) },
        ),
        (
            "16-bit PNG",
            |d| {
                let img = image::ImageBuffer::<image::Rgb<u16>, _>::from_fn(40, 30, |x, y| {
                    image::Rgb([(x * 900) as u16, (y * 700) as u16, 3000])
                });
                img.save(d.join("deep.png")).unwrap();
                run_input(d, &d.join("deep.png"))
            },
            accepted(1),
        ),
        (
            "grey PNG",
            |d| {
                image::GrayImage::from_fn(40, 30, |x, y| image::Luma([(x * 5 + y) as u8]))
                    .save(d.join("g.png"))
                    .unwrap();
                run_input(d, &d.join("g.png"))
            },
            accepted(1),
        ),
        (
            "grey+alpha PNG",
            |d| {
                image::GrayAlphaImage::from_fn(40, 30, |x, y| image::LumaA([(x * 5 + y) as u8, 200]))
                    .save(d.join("ga.png"))
                    .unwrap();
                run_input(d, &d.join("ga.png"))
            },
            accepted(1),
        ),
        (
            "RGBA PNG",
            |d| {
                image::RgbaImage::from_fn(40, 30, |x, y| image::Rgba([(x * 5) as u8, y as u8, 9, 128]))
                    .save(d.join("a.png"))
                    .unwrap();
                run_input(d, &d.join("a.png"))
            },
            accepted(1),
        ),
        (
            "left and right of different sizes",
            |d| {
                sequence(d);
                png(&d.join("right/b.png"), 48, 32);
                run_input(d, d)
            },
            Expect { ok: false, says: "b.png: the right image is 48x32 but the left is 96x64", lines: Some(2) },
        ),
        (
            "missing right image",
            |d| {
                sequence(d);
                std::fs::remove_file(d.join("right/c.png")).unwrap();
                run_input(d, d)
            },
            Expect { ok: false, says: "no right image", lines: Some(2) },
        ),
        (
            "rig for another image size",
            |d| {
                sequence(d);
                std::fs::write(d.join("rig.ron"), RIG.replace("width: 96", "width: 640")).unwrap();
                run_input(d, d)
            },
            Expect { ok: false, says: "the rig is for 640x64 images but this frame is 96x64", lines: Some(0) },
        ),
        (
            "negative focal length",
            |d| {
                sequence(d);
                std::fs::write(d.join("rig.ron"), RIG.replace("fx: 80.0", "fx: -80.0")).unwrap();
                run_input(d, d)
            },
            refused("rig.ron:1:25: fx must be a positive number, got -80"),
        ),
        (
            "zero baseline",
            |d| {
                sequence(d);
                std::fs::write(d.join("rig.ron"), RIG.replace("baseline_m: 0.1", "baseline_m: 0.0")).unwrap();
                run_input(d, d)
            },
            refused("baseline_m must be a positive number, got 0"),
        ),
        (
            "disparity with NaN and infinities (invalid pixels)",
            |d| {
                sequence(d);
                std::fs::create_dir(d.join("disparity")).unwrap();
                let mut b = pfm(96, 64, 8.0);
                let n = b.len();
                b[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
                b[n - 8..n - 4].copy_from_slice(&f32::INFINITY.to_le_bytes());
                std::fs::write(d.join("disparity/a.pfm"), b).unwrap();
                run_input(d, d)
            },
            accepted(3),
        ),
        (
            "disparity all NaN",
            |d| {
                sequence(d);
                std::fs::create_dir(d.join("disparity")).unwrap();
                std::fs::write(d.join("disparity/b.pfm"), pfm(96, 64, f32::NAN)).unwrap();
                run_input(d, d)
            },
            accepted(3),
        ),
        (
            "disparity of the wrong size",
            |d| {
                sequence(d);
                std::fs::create_dir(d.join("disparity")).unwrap();
                std::fs::write(d.join("disparity/b.pfm"), pfm(10, 10, 8.0)).unwrap();
                run_input(d, d)
            },
            Expect { ok: false, says: "b.pfm: the disparity map is 10x10 but the images are 96x64", lines: Some(2) },
        ),
        (
            "truncated disparity file",
            |d| {
                sequence(d);
                std::fs::create_dir(d.join("disparity")).unwrap();
                std::fs::write(d.join("disparity/a.pfm"), b"Pf\n96 64\n-1\n\0\0").unwrap();
                run_input(d, d)
            },
            Expect { ok: false, says: "a.pfm: PFM data is truncated", lines: Some(2) },
        ),
        (
            "poses file with a missing frame",
            |d| {
                sequence(d);
                std::fs::write(d.join("poses.csv"), "frame,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n2,1,0,0,1,0,0,0\n")
                    .unwrap();
                run_input(d, d)
            },
            Expect { ok: true, says: "frame 1 (b.png) has no pose in", lines: Some(3) },
        ),
        (
            "poses file with a bad number",
            |d| {
                sequence(d);
                std::fs::write(d.join("poses.csv"), "0,0,zero,0,1,0,0,0\n").unwrap();
                run_input(d, d)
            },
            refused("poses.csv:1:5: 'zero' is not a finite number"),
        ),
        (
            "poses file with a non-unit quaternion",
            |d| {
                sequence(d);
                std::fs::write(d.join("poses.csv"), "0,0,0,0,0.5,0,0,0\n").unwrap();
                run_input(d, d)
            },
            refused("poses.csv:1:1: quaternion (w 0.5, x 0, y 0, z 0) has norm 0.500000, not 1"),
        ),
        (
            "preset with an unknown field",
            |d| with_preset(d, "(modle: Itti)"),
            refused("p.ron:1:2: Unexpected field named `modle`"),
        ),
        (
            "preset with a misspelt model",
            |d| with_preset(d, "(model: Iti)"),
            refused("p.ron:1:9: Unexpected variant named `Iti`"),
        ),
        ("preset with a wrong type", |d| with_preset(d, "(equalise: 1)"), refused("p.ron:1:")),
        (
            "preset with a negative weight",
            |d| with_preset(d, "(itti: (w_c: -1.0))"),
            refused("itti weight w_c must be a finite number >= 0, got -1"),
        ),
        (
            "preset with all weights zero",
            |d| with_preset(d, "(itti: (w_i: 0.0, w_c: 0.0, w_o: 0.0))"),
            refused("the itti weights w_i, w_c, w_o are all zero"),
        ),
        (
            "preset whose height candidates could grow nothing",
            |d| with_preset(d, "(ground: (enabled: true, seed_height_m: 0.05, grow_height_m: 0.1))"),
            refused("p.ron:1:47: grow_height_m (0.1) is above seed_height_m (0.05): regions could not grow"),
        ),
        (
            "preset with a negative clearance",
            |d| with_preset(d, "(hazard: (min_height_m: -0.1))"),
            refused("min_height_m must be a finite number >= 0, got -0.1"),
        ),
        (
            "preset whose instance stage could grow nothing",
            |d| with_preset(d, "(instances: (enabled: true, grow_z: 5.0))"),
            refused("p.ron:1:29: grow_z (5) is above seed_z (3): no pixel could grow a region"),
        ),
        (
            "preset with a score model for other features",
            |d| {
                with_preset(
                    d,
                    "(instances: (enabled: true, score: Some((features: [\"a\"], mean: [0.0], scale: [1.0], weights: [1.0], bias: 0.0))))",
                )
            },
            refused("score model reads features [a] that this cairn does not compute (it computes [ln_area"),
        ),
        (
            "preset with NaN",
            |d| with_preset(d, "(rudinac: (w_rg: NaN))"),
            refused("rudinac weight w_rg must be a finite number >= 0, got NaN"),
        ),
        (
            "preset with working width 0",
            |d| with_preset(d, "(model: Rudinac, rudinac: (working_width: Px(0)))"),
            refused("working width must be at least 1 px"),
        ),
        (
            "preset with a working width wider than the image",
            |d| with_preset(d, "(model: Rudinac, rudinac: (working_width: Px(500)))"),
            Expect { ok: false, says: "i.png: working width 500 px is wider than the 80x60 image", lines: Some(0) },
        ),
        (
            "preset with min area above max area",
            |d| with_preset(d, "(blobs: (min_area_px: 500, max_area_px: Some(100)))"),
            refused("max_area_px (100) is below min_area_px (500)"),
        ),
        (
            "preset from a future version",
            |d| with_preset(d, "(version: 99)"),
            refused("preset version 99 is newer than this cairn reads (1)"),
        ),
        (
            "preset with a bad disparity range",
            |d| with_preset(d, "(stereo: (num_disparities: 50))"),
            refused("num_disparities must be a multiple of 16"),
        ),
        (
            "preset keeping no rock",
            |d| with_preset(d, "(hazard: (min_diameter_m: 2.0, max_diameter_m: 1.0))"),
            refused("max_diameter_m (1) is below min_diameter_m (2)"),
        ),
        (
            "input that does not exist",
            |d| run_input(d, &d.join("nowhere")),
            refused("nowhere: cannot open input: No such file or directory"),
        ),
        (
            "output that cannot be written",
            |d| {
                png(&d.join("i.png"), 40, 30);
                std::fs::write(d.join("file"), b"x").unwrap();
                let mut a = os(&["run", "--input"]);
                a.push(d.join("i.png").into());
                a.push("--out".into());
                a.push(d.join("file/out.jsonl").into());
                a
            },
            refused("file: is not a folder, so"),
        ),
        (
            "sequence with no images",
            |d| {
                std::fs::write(d.join("rig.ron"), RIG).unwrap();
                std::fs::create_dir_all(d.join("left")).unwrap();
                std::fs::create_dir_all(d.join("right")).unwrap();
                run_input(d, d)
            },
            refused("left: no images (.png, .jpg, .jpeg, .tif, .tiff) in this folder"),
        ),
        (
            "folder of images with no images",
            |d| {
                std::fs::write(d.join("notes.txt"), b"x").unwrap();
                run_input(d, d)
            },
            refused("no images (.png, .jpg, .jpeg, .tif, .tiff) in this folder"),
        ),
        (
            "malformed PDS label",
            |d| {
                png(&d.join("navcam_0001M_.png"), 40, 30);
                std::fs::write(d.join("navcam_0001M1.LBL"), "PDS_VERSION_ID = PDS3\nGROUP = GEOMETRIC_CAMERA_MODEL_PARMS\n  MODEL_TYPE = PSPH\nEND_GROUP = GEOMETRIC_CAMERA_MODEL_PARMS\nEND\n").unwrap();
                run_input(d, d)
            },
            Expect { ok: false, says: "navcam_0001M1.LBL: no CAHV or CAHVOR camera model", lines: Some(0) },
        ),
    ]
}

/// CRC-32 (ISO-HDLC) for the PNG chunk in the decompression-bomb case.
fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 == 1 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

#[test]
fn every_bad_input_gets_one_clear_line_and_nothing_panics() {
    let cases = cases();
    assert!(cases.len() >= 30, "{} cases", cases.len());
    let mut failures = Vec::new();
    for (name, setup, want) in cases {
        let dir = tempfile::tempdir().unwrap();
        let args = setup(dir.path());
        let out = cairn().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        let mut problems = Vec::new();
        if out.status.success() != want.ok {
            problems.push(format!("exit {:?}, want success = {}", out.status.code(), want.ok));
        }
        if !stderr.contains(want.says) {
            problems.push(format!("stderr lacks {:?}", want.says));
        }
        if stderr.contains("panicked") || stderr.contains("RUST_BACKTRACE") {
            problems.push("panicked".into());
        }
        // Each message is one line: the line that says it holds the whole of it.
        if !want.ok && !stderr.lines().any(|l| l.contains(want.says) && l.starts_with("cairn: ")) {
            problems.push("the message is not one 'cairn: …' line".into());
        }
        if let Some(n) = want.lines {
            let text = std::fs::read_to_string(dir.path().join("out.jsonl")).unwrap_or_default();
            let got = text.lines().count();
            if got != n {
                problems.push(format!("{got} frames written, want {n}"));
            }
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{name}: {}\n    stderr: {}",
                problems.join("; "),
                stderr.trim().replace('\n', "\n            ")
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}
