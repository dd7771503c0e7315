#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod files;
#[cfg(feature = "v4l")]
mod v4l_source;
mod yuv;

use std::path::PathBuf;

use hlac::{FrameView, GrayView, RgbView};

pub use files::{ImageFiles, MAX_IMAGE_FILE, MAX_IMAGE_SIDE, decode_image, read_image};
#[cfg(feature = "v4l")]
pub use v4l_source::V4lCamera;
pub use yuv::{yuv_to_rgb, yuyv_to_rgb};

/// How a frame's bytes encode its pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PixelFormat {
    /// One grey byte a pixel.
    #[default]
    Grey,
    /// Three bytes a pixel: R, G, B.
    Rgb,
}

impl PixelFormat {
    /// Bytes a pixel.
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Grey => 1,
            PixelFormat::Rgb => 3,
        }
    }
}

/// A frame: row-major, tightly packed, grey or colour (a colour camera or image gives
/// colour, a grey one grey).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Frame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// What the bytes encode.
    pub format: PixelFormat,
    /// `width * height * format.bytes_per_pixel()` bytes, row-major.
    pub data: Vec<u8>,
}

impl Frame {
    /// A black frame of the given size and format.
    pub fn new(width: usize, height: usize, format: PixelFormat) -> Self {
        Self {
            width,
            height,
            format,
            data: vec![0; width * height * format.bytes_per_pixel()],
        }
    }

    /// Resizes the frame in place, reusing its buffer (no allocation when it does not grow).
    pub fn resize(&mut self, width: usize, height: usize, format: PixelFormat) {
        self.width = width;
        self.height = height;
        self.format = format;
        self.data
            .resize(width * height * format.bytes_per_pixel(), 0);
    }

    /// The frame as the vision pipeline reads it.
    pub fn view(&self) -> Result<FrameView<'_>, hlac::HlacError> {
        Ok(match self.format {
            PixelFormat::Grey => {
                FrameView::Grey(GrayView::new(&self.data, self.width, self.height)?)
            }
            PixelFormat::Rgb => FrameView::Rgb(RgbView::new(&self.data, self.width, self.height)?),
        })
    }

    /// Mirrors the frame left to right in place (a left hand seen as a right hand).
    pub fn mirror(&mut self) {
        let bpp = self.format.bytes_per_pixel();
        for row in self.data.chunks_exact_mut((self.width * bpp).max(1)) {
            let n = row.len() / bpp;
            for x in 0..n / 2 {
                for c in 0..bpp {
                    row.swap(x * bpp + c, (n - 1 - x) * bpp + c);
                }
            }
        }
    }
}

/// Anything that yields frames: image files, a camera, a generated sequence.
pub trait FrameSource {
    /// Reads the next frame into `frame` (resizing it if needed). `Ok(false)` at the end of
    /// the stream, in which case `frame` is left unchanged.
    fn next_into(&mut self, frame: &mut Frame) -> Result<bool, CameraError>;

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
