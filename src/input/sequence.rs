//! Stereo sequences: a folder with `rig.ron`, `left/` and `right/` (the same file names), and
//! optionally `disparity/` (`<stem>.pfm` or `<stem>.png`, the left disparity) and `poses.csv`
//! (`frame,x,y,z,qw,qx,qy,qz`: world_from_rover per frame, `frame` being the frame's index in
//! file-name order or its file name or stem).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;

use crate::error::{Error, Result};
use crate::input::list_images;
use crate::stereo::Rig;
use crate::stereo::rig::isometry_from_parts;

/// One stereo frame's files.
#[derive(Clone, Debug, PartialEq)]
pub struct StereoFrame {
    /// The left image's file name.
    pub name: String,
    /// The left image.
    pub left: PathBuf,
    /// The right image (it may be missing: that frame then fails alone).
    pub right: PathBuf,
    /// A precomputed left disparity, when the sequence has one for this frame.
    pub disparity: Option<PathBuf>,
    /// The rover's pose, when `poses.csv` gives one.
    pub world_from_rover: Option<Isometry3<f64>>,
}

/// A stereo sequence, opened.
#[derive(Clone, Debug)]
pub struct StereoSequence {
    /// The folder.
    pub root: PathBuf,
    /// The rig.
    pub rig: Rig,
    /// The frames in file-name order.
    pub frames: Vec<StereoFrame>,
    /// True when the sequence has `poses.csv`.
    pub has_poses: bool,
    /// The left camera alone: the right images are not read, and frames are placed on the
    /// ground under the rover through the rig's mount (`cairn run --left-only`).
    pub left_only: bool,
}

/// True when `path` is a folder laid out as a stereo sequence.
#[must_use]
pub fn is_stereo_sequence(path: &Path) -> bool {
    path.join("rig.ron").is_file() && path.join("left").is_dir()
}

impl StereoSequence {
    /// Opens a sequence folder; the error names what is missing or malformed.
    pub fn open(root: &Path) -> Result<Self> {
        let rig = Rig::load(&root.join("rig.ron"))?;
        let left_dir = root.join("left");
        let right_dir = root.join("right");
        if !right_dir.is_dir() {
            return Err(Error::bad_input(root, "a stereo sequence needs a right/ folder beside left/"));
        }
        let lefts = list_images(&left_dir)?;
        let disp_dir = root.join("disparity");
        let poses_path = root.join("poses.csv");
        let poses = if poses_path.is_file() {
            let text =
                std::fs::read_to_string(&poses_path).map_err(|e| Error::io(&poses_path, "cannot read poses", e))?;
            Some(parse_poses(&text, &poses_path)?)
        } else {
            None
        };
        let mut frames = Vec::with_capacity(lefts.len());
        for (i, left) in lefts.into_iter().enumerate() {
            let name = left.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let stem = left.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let disparity =
                ["pfm", "png"].iter().map(|ext| disp_dir.join(format!("{stem}.{ext}"))).find(|p| p.is_file());
            let world_from_rover = poses.as_ref().and_then(|p| {
                p.get(&PoseKey::Index(i))
                    .or_else(|| p.get(&PoseKey::Name(name.clone())))
                    .or_else(|| p.get(&PoseKey::Name(stem.clone())))
                    .copied()
            });
            frames.push(StereoFrame { right: right_dir.join(&name), name, left, disparity, world_from_rover });
        }
        Ok(Self { root: root.to_path_buf(), rig, frames, has_poses: poses.is_some(), left_only: false })
    }

    /// A one-frame sequence from a pair and a rig file.
    pub fn pair(left: &Path, right: &Path, rig: &Path) -> Result<Self> {
        let rig = Rig::load(rig)?;
        let name = left.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let frame = StereoFrame {
            name,
            left: left.to_path_buf(),
            right: right.to_path_buf(),
            disparity: None,
            world_from_rover: None,
        };
        let root = left.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok(Self { root, rig, frames: vec![frame], has_poses: false, left_only: false })
    }
}

/// How a line of `poses.csv` names its frame.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum PoseKey {
    /// The frame's index in file-name order.
    Index(usize),
    /// The frame's file name or stem.
    Name(String),
}

/// Parses `poses.csv`: an optional header line starting with `frame`, then
/// `frame,x,y,z,qw,qx,qy,qz` per line (blank lines and `#` comments skipped). Every fault names
/// the line.
pub fn parse_poses(text: &str, path: &Path) -> Result<HashMap<PoseKey, Isometry3<f64>>> {
    let mut out = HashMap::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        let at = |col: usize, m: String| Error::content(path, Some((i + 1, col)), m);
        if line.is_empty() || line.starts_with('#') || (out.is_empty() && line.starts_with("frame")) {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 8 {
            return Err(at(1, format!("expected 8 fields frame,x,y,z,qw,qx,qy,qz, found {}", fields.len())));
        }
        let key = match fields[0].parse::<usize>() {
            Ok(n) => PoseKey::Index(n),
            Err(_) if !fields[0].is_empty() => PoseKey::Name(fields[0].to_string()),
            Err(_) => return Err(at(1, "the frame field is empty".into())),
        };
        let mut v = [0f64; 7];
        let mut col = fields[0].len() + 2;
        for (k, f) in fields[1..].iter().enumerate() {
            v[k] = f
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| at(col, format!("'{f}' is not a finite number")))?;
            col += f.len() + 1;
        }
        let iso = isometry_from_parts([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]]).map_err(|m| at(1, m))?;
        if out.insert(key.clone(), iso).is_some() {
            return Err(at(1, format!("frame {} has a second pose", fields[0])));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_parse_by_index_or_name_with_a_header() {
        let text = "frame,x,y,z,qw,qx,qy,qz\n0,1,2,3,1,0,0,0\n\n# a comment\nimg_0001.png, 4, 5, 6, 0.7071068, 0, 0, 0.7071068\n";
        let p = parse_poses(text, Path::new("poses.csv")).unwrap();
        assert_eq!(p.len(), 2);
        let a = p[&PoseKey::Index(0)];
        assert_eq!(a.translation.vector, nalgebra::Vector3::new(1.0, 2.0, 3.0));
        let b = p[&PoseKey::Name("img_0001.png".into())];
        // A quarter turn about z takes rover x (forward) to world y.
        let fwd = b.rotation * nalgebra::Vector3::x();
        assert!((fwd - nalgebra::Vector3::y()).norm() < 1e-6);
    }

    #[test]
    fn malformed_poses_name_the_line_and_the_fault() {
        let cases = [
            ("0,1,2,3,1,0,0\n", "poses.csv:1:1: expected 8 fields"),
            ("0,1,2,x,1,0,0,0\n", "poses.csv:1:7: 'x' is not a finite number"),
            ("frame\n0,1,2,3,NaN,0,0,0\n", "poses.csv:2:9: 'NaN' is not a finite number"),
            ("0,1,2,3,1,1,0,0\n", "poses.csv:1:1: quaternion (w 1, x 1, y 0, z 0) has norm 1.414214, not 1"),
            ("0,1,2,3,1,0,0,0\n0,1,2,3,1,0,0,0\n", "poses.csv:2:1: frame 0 has a second pose"),
            (",1,2,3,1,0,0,0\n", "the frame field is empty"),
        ];
        for (text, want) in cases {
            let e = parse_poses(text, Path::new("poses.csv")).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }

    #[test]
    fn a_sequence_folder_pairs_frames_by_name_and_finds_disparity_and_poses() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        for sub in ["left", "right", "disparity"] {
            std::fs::create_dir(root.join(sub)).unwrap();
        }
        std::fs::write(
            root.join("rig.ron"),
            "(width: 8, height: 6, fx: 5.0, fy: 5.0, cx: 3.5, cy: 2.5, baseline_m: 0.1)",
        )
        .unwrap();
        for n in ["a.png", "b.png"] {
            image::RgbImage::new(8, 6).save(root.join("left").join(n)).unwrap();
        }
        image::RgbImage::new(8, 6).save(root.join("right/a.png")).unwrap();
        std::fs::write(root.join("disparity/b.pfm"), b"Pf\n8 6\n-1\n").unwrap();
        std::fs::write(root.join("poses.csv"), "frame,x,y,z,qw,qx,qy,qz\nb,1,0,0,1,0,0,0\n").unwrap();
        assert!(is_stereo_sequence(root));
        let s = StereoSequence::open(root).unwrap();
        assert_eq!(s.frames.len(), 2);
        assert!(s.has_poses);
        assert!(s.frames[0].world_from_rover.is_none() && s.frames[1].world_from_rover.is_some());
        assert!(s.frames[0].disparity.is_none() && s.frames[1].disparity.is_some());
        assert!(s.frames[0].right.is_file() && !s.frames[1].right.is_file());
        std::fs::remove_file(root.join("right/a.png")).unwrap();
        std::fs::remove_dir(root.join("right")).unwrap();
        let e = StereoSequence::open(root).unwrap_err().to_string();
        assert!(e.ends_with("a stereo sequence needs a right/ folder beside left/"), "{e}");
    }
}
