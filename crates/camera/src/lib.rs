#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod ffmpeg;
mod files;
pub mod raw;
mod source;
mod v4l_common;
#[cfg(feature = "v4l")]
mod v4l_source;
pub mod y4m;
mod yuv;

use std::path::PathBuf;

use hlac::{FrameView, GrayView, RgbView};

pub use ffmpeg::FfmpegVideo;
pub use files::{
    EXTENSIONS, ImageFiles, MAX_IMAGE_FILE, MAX_IMAGE_SIDE, decode_image, is_image, read_image,
};
pub use raw::{RawFormat, RawFrames, parse_size};
pub use source::{SourceKind, SourceOptions};
#[cfg(not(feature = "v4l"))]
pub use v4l_common::list_cameras;
pub use v4l_common::{CameraInfo, CameraMode, V4lFormat, V4lOptions};
#[cfg(feature = "v4l")]
pub use v4l_source::{CAPTURE_TIMEOUT, V4lCamera, list_cameras};
pub use y4m::{Chroma, Y4mHeader, Y4mReader, Y4mWriter};
pub use yuv::{rgb_to_yuv, yuv_to_rgb, yuv_to_rgb_full, yuyv_to_rgb};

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

    /// Frames a second the source was recorded or is sent at, when it says (a Y4M header,
    /// a camera's setting): what a real-time replay paces itself to.
    fn frame_rate(&self) -> Option<f64> {
        None
    }

    /// Whether frames arrive at their own pace (a camera), so that reading them is already
    /// real time.
    fn is_live(&self) -> bool {
        false
    }
}

impl<S: FrameSource + ?Sized> FrameSource for Box<S> {
    fn next_into(&mut self, frame: &mut Frame) -> Result<bool, CameraError> {
        (**self).next_into(frame)
    }
    fn remaining(&self) -> Option<usize> {
        (**self).remaining()
    }
    fn frame_rate(&self) -> Option<f64> {
        (**self).frame_rate()
    }
    fn is_live(&self) -> bool {
        (**self).is_live()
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
    /// A stream (Y4M, raw frames) is unreadable, truncated or corrupt; `frame` is the
    /// 0-based number of the frame being read, when past the header.
    #[error("{name}: {}{message}", frame.map(|f| format!("frame {f}: ")).unwrap_or_default())]
    Stream {
        /// The file, or `stdin`.
        name: String,
        /// The frame being read.
        frame: Option<u64>,
        /// What went wrong.
        message: String,
    },
    /// A video file could not be decoded (ffmpeg missing, or failing).
    #[error("cannot read video {path}: {message}")]
    Video {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// This build lacks what was asked for.
    #[error("{0}")]
    Unsupported(String),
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
