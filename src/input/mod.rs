//! Where frames come from: an image file, a folder of images in file-name order, or a stereo
//! sequence folder ([`sequence`]).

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
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, "cannot open input", e))?;
    if meta.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let rd = std::fs::read_dir(path).map_err(|e| Error::io(path, "cannot read folder", e))?;
    // The entry's own type (no extra stat per file, which counts in a folder of 100 000
    // images); a link is followed to see what it names.
    let mut files: Vec<PathBuf> = rd
        .filter_map(std::result::Result::ok)
        .filter(|e| is_image_path(&e.path()))
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file() || (t.is_symlink() && e.path().is_file())))
        .map(|e| e.path())
        .collect();
    files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    if files.is_empty() {
        return Err(Error::bad_input(path, "no images (.png, .jpg, .jpeg, .tif, .tiff) in this folder"));
    }
    Ok(files)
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
