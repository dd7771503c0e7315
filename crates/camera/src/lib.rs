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

use hlac::{FrameView, GrayView, RgbView, YuvView};
pub use hlac::{Subsampling, YuvFormat};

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
    /// Planar YUV as video delivers it (the Y plane, then Cb and Cr): kept as it came, so a
    /// stream costs one copy, and converted only where the pipeline samples it.
    Yuv(YuvFormat),
}

impl PixelFormat {
    /// Bytes of one `width` × `height` frame (saturating: no real frame comes near).
    pub fn frame_len(self, width: usize, height: usize) -> usize {
        let n = width.saturating_mul(height);
        match self {
            PixelFormat::Grey => n,
            PixelFormat::Rgb => n.saturating_mul(3),
            PixelFormat::Yuv(f) => f.frame_len(width, height).unwrap_or(usize::MAX),
        }
    }
}

/// A frame: row-major, tightly packed, grey, colour or planar YUV (a colour camera or image
/// gives colour, a grey one grey, a video YUV).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Frame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// What the bytes encode.
    pub format: PixelFormat,
    /// `format.frame_len(width, height)` bytes.
    pub data: Vec<u8>,
}

impl Frame {
    /// A black frame of the given size and format (zero bytes: for YUV, a dark green).
    pub fn new(width: usize, height: usize, format: PixelFormat) -> Self {
        Self {
            width,
            height,
            format,
            data: vec![0; format.frame_len(width, height)],
        }
    }

    /// Resizes the frame in place, reusing its buffer (no allocation when it does not grow).
    pub fn resize(&mut self, width: usize, height: usize, format: PixelFormat) {
        self.width = width;
        self.height = height;
        self.format = format;
        self.data.resize(format.frame_len(width, height), 0);
    }

    /// The frame as the vision pipeline reads it.
    pub fn view(&self) -> Result<FrameView<'_>, hlac::HlacError> {
        Ok(match self.format {
            PixelFormat::Grey => {
                FrameView::Grey(GrayView::new(&self.data, self.width, self.height)?)
            }
            PixelFormat::Rgb => FrameView::Rgb(RgbView::new(&self.data, self.width, self.height)?),
            PixelFormat::Yuv(f) => {
                FrameView::Yuv(YuvView::new(&self.data, self.width, self.height, f)?)
            }
        })
    }

    /// The frame with planar YUV converted to interleaved RGB (grey and RGB frames are
    /// returned as they are): for code that wants every pixel, such as drawing.
    pub fn to_interleaved(&self) -> Result<Frame, hlac::HlacError> {
        let PixelFormat::Yuv(f) = self.format else {
            return Ok(self.clone());
        };
        let mut data = Vec::new();
        YuvView::new(&self.data, self.width, self.height, f)?.to_rgb(&mut data);
        Ok(Frame {
            width: self.width,
            height: self.height,
            format: PixelFormat::Rgb,
            data,
        })
    }

    /// Mirrors the frame left to right in place (a left hand seen as a right hand). A YUV
    /// frame stays YUV, plane by plane, except when its width is odd and its chroma
    /// subsampled: mirrored chroma pairs would no longer line up with their pixels, so that
    /// frame becomes RGB first.
    pub fn mirror(&mut self) {
        let (w, h) = (self.width, self.height);
        match self.format {
            PixelFormat::Grey => mirror_rows(&mut self.data, w, 1),
            PixelFormat::Rgb => mirror_rows(&mut self.data, w, 3),
            PixelFormat::Yuv(f) if w % 2 == 0 || f.subsampling == Subsampling::S444 => {
                let (cw, ch) = f.subsampling.plane_size(w, h);
                let luma_len = (w * h).min(self.data.len());
                let (luma, chroma) = self.data.split_at_mut(luma_len);
                mirror_rows(luma, w, 1);
                let chroma_len = (cw * ch).min(chroma.len());
                mirror_rows(&mut chroma[..chroma_len], cw, 1);
                mirror_rows(&mut chroma[chroma_len..], cw, 1);
            }
            PixelFormat::Yuv(_) => {
                // A frame whose buffer does not fit its size has nothing sound to mirror.
                if let Ok(rgb) = self.to_interleaved() {
                    *self = rgb;
                    mirror_rows(&mut self.data, w, 3);
                }
            }
        }
    }
}

/// Mirrors each row of `width` pixels of `bpp` bytes.
fn mirror_rows(data: &mut [u8], width: usize, bpp: usize) {
    for row in data.chunks_exact_mut((width * bpp).max(1)) {
        let n = row.len() / bpp;
        for x in 0..n / 2 {
            for c in 0..bpp {
                row.swap(x * bpp + c, (n - 1 - x) * bpp + c);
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
