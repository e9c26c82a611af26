//! Where frames come from: an image file, a folder of images in file-name order, a stereo
//! sequence folder ([`sequence`]; or its left camera alone, `FrameSource::left_only`), or a ROS 2
//! bag in MCAP ([`bag`]).

pub mod bag;
pub mod frames;
pub mod pds;
pub mod sequence;

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::image::is_image_path;

/// The images named by `path`: the file itself, or the images in the folder sorted by file name.
/// A folder without images is an error; a single file is returned even if its extension is
/// unusual, so the decoder can say what is wrong with it.
pub fn list_images(path: &Path) -> Result<Vec<PathBuf>> {
    list_folder(path).map(|(images, _)| images)
}

/// [`list_images`], and the PDS labels beside them, in one pass over the folder (a folder of
/// 100 000 images is listed once, never once per frame).
pub fn list_folder(path: &Path) -> Result<(Vec<PathBuf>, Vec<PathBuf>)> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, "cannot open input", e))?;
    if meta.is_file() {
        let labels = path.parent().map(pds::labels_in).unwrap_or_default();
        return Ok((vec![path.to_path_buf()], labels));
    }
    let rd = std::fs::read_dir(path).map_err(|e| Error::io(path, "cannot read folder", e))?;
    let (mut files, mut labels) = (Vec::new(), Vec::new());
    for e in rd.filter_map(std::result::Result::ok) {
        let p = e.path();
        let (image, label) = (is_image_path(&p), pds::is_label_path(&p));
        if !image && !label {
            continue;
        }
        // The entry's own type (no extra stat per file); a link is followed to see what it names.
        if !e.file_type().is_ok_and(|t| t.is_file() || (t.is_symlink() && p.is_file())) {
            continue;
        }
        if image {
            files.push(p);
        } else {
            labels.push(p);
        }
    }
    files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    if files.is_empty() {
        return Err(Error::bad_input(path, "no images (.png, .jpg, .jpeg, .tif, .tiff) in this folder"));
    }
    Ok((files, labels))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folder_listing_is_sorted_and_keeps_only_images() {
        let dir = tempfile::tempdir().unwrap();
        for n in ["b.png", "a.JPG", "c.txt", "d.tif"] {
            std::fs::write(dir.path().join(n), b"x").unwrap();
        }
        let names: Vec<_> = list_images(dir.path())
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["a.JPG", "b.png", "d.tif"]);
    }

    #[test]
    fn an_empty_folder_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        let e = list_images(dir.path()).unwrap_err().to_string();
        assert!(e.ends_with("no images (.png, .jpg, .jpeg, .tif, .tiff) in this folder"), "{e}");
    }
}
