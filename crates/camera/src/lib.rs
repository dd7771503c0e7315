#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod files;
#[cfg(feature = "v4l")]
mod v4l_source;

use std::path::PathBuf;

pub use files::ImageFiles;
#[cfg(feature = "v4l")]
pub use v4l_source::V4lCamera;

/// A grey frame: row-major, stride = width, one byte per pixel.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GreyFrame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` grey levels, row-major.
    pub data: Vec<u8>,
}

impl GreyFrame {
    /// A black frame of the given size.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0; width * height],
        }
    }

    /// Resizes the frame in place, reusing its buffer (no allocation when it does not grow).
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(width * height, 0);
    }
}

/// Anything that yields grey frames: image files, a camera, a generated sequence.
pub trait FrameSource {
    /// Reads the next frame into `frame` (resizing it if needed). `Ok(false)` at the end of
    /// the stream, in which case `frame` is left unchanged.
    fn next_into(&mut self, frame: &mut GreyFrame) -> Result<bool, CameraError>;

    /// The number of frames left, when known.
    fn remaining(&self) -> Option<usize> {
        None
    }
}

/// Errors of the frame sources.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// An image file could not be read or decoded.
    #[error("cannot read image {path}: {message}")]
    Image {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A directory could not be listed.
    #[error("cannot list directory {path}: {source}")]
    Directory {
        /// The directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A directory or list held no image file.
    #[error("no image files (png, jpg, jpeg, pgm, ppm, pnm) in {0}")]
    NoImages(String),
    /// A video device could not be opened or configured.
    #[error("cannot use video device {device}: {message}")]
    Device {
        /// The device path, e.g. `/dev/video0`.
        device: String,
        /// What went wrong.
        message: String,
    },
    /// The configuration of a source is invalid.
    #[error("invalid source configuration: {0}")]
    Config(String),
    /// A generated (rendered) frame could not be made.
    #[error("synthetic frame {index}: {message}")]
    Synthetic {
        /// The frame index.
        index: usize,
        /// What went wrong.
        message: String,
    },
}
