//! The engine's error type. Every variant names the file (when there is one) and what is wrong,
//! so the CLI can print it as one line.

use std::path::{Path, PathBuf};

/// Everything the engine can fail at.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be read or written at the OS level.
    #[error("{}: {action}: {cause}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What was being done ("cannot read", "cannot write" …).
        action: &'static str,
        /// The OS error. Not marked as the error's source: the message already says it, and a
        /// chained report would say it twice.
        cause: std::io::Error,
    },
    /// The bytes are not an image cairn can decode.
    #[error("{}: not a readable image: {reason}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's explanation.
        reason: String,
    },
    /// The image's data ends early or is corrupt (refused unless damaged frames are accepted).
    #[error("{}: damaged image: {reason}", path.display())]
    Damaged {
        /// The file.
        path: PathBuf,
        /// What is wrong and from which row.
        reason: String,
    },
    /// The image header claims more pixels than the decoding limits allow.
    #[error(
        "{}: image header claims {width}x{height} pixels, over the limit of {max_side} px a side / {max_megapixels} megapixels; refused before decoding",
        path.display()
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Claimed width.
        width: u32,
        /// Claimed height.
        height: u32,
        /// Largest side allowed.
        max_side: u32,
        /// Largest area allowed, in megapixels.
        max_megapixels: u64,
    },
    /// A preset could not be parsed or holds a value outside its range.
    #[error("{}{}: {message}", path.display(), location.map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default())]
    Preset {
        /// The preset file.
        path: PathBuf,
        /// Line and column (1-based) where the problem is, when known.
        location: Option<(usize, usize)>,
        /// What is wrong.
        message: String,
    },
    /// A parameter does not fit the frame it is applied to (say a working width wider than the
    /// image).
    #[error("{}: {message}", path.display())]
    Frame {
        /// The image the frame came from.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A structured file (rig, poses, disparity) is malformed or holds a value out of range.
    #[error("{}{}: {message}", path.display(), location.map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default())]
    Content {
        /// The file.
        path: PathBuf,
        /// Line and column (1-based) where the problem is, when known.
        location: Option<(usize, usize)>,
        /// What is wrong.
        message: String,
    },
    /// A file that cairn reads (ground truth, predictions) has the wrong content.
    #[error("{}: {message}", path.display())]
    BadInput {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl AsRef<Path>, action: &'static str, source: std::io::Error) -> Self {
        Self::Io { path: path.as_ref().to_path_buf(), action, cause: source }
    }

    /// A decoder's complaint about `path`, on one line (decoders end some messages with a newline).
    pub fn decode(path: impl AsRef<Path>, reason: impl std::fmt::Display) -> Self {
        Self::Decode { path: path.as_ref().to_path_buf(), reason: one_line(&reason.to_string()) }
    }

    /// A content error on `path`.
    pub fn bad_input(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Self::BadInput { path: path.as_ref().to_path_buf(), message: message.into() }
    }
}

impl Error {
    /// A content error at a place in a text file.
    pub fn content(path: impl AsRef<Path>, location: Option<(usize, usize)>, message: impl Into<String>) -> Self {
        Self::Content { path: path.as_ref().to_path_buf(), location, message: message.into() }
    }
}

/// `text` on one line: runs of whitespace, newlines included, become one space.
#[must_use]
pub fn one_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// What a caught panic said (its `&str` or `String` payload; empty when it said neither).
#[must_use]
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_default()
}

/// The engine's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
