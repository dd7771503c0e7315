//! One name for every source: `copycat run --camera DEV|FILE|DIR|-` opens what it names.

use std::fmt;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::files::{ImageFiles, is_image};
use crate::raw::{RawFormat, RawFrames};
use crate::y4m::Y4mReader;
use crate::{CameraError, FfmpegVideo, FrameSource, V4lFormat, V4lOptions};

/// What kind of source a name is read as.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SourceKind {
    /// Decided from the name (see [`SourceOptions::kind_of`]).
    #[default]
    Auto,
    /// A V4L2 camera.
    V4l,
    /// An image file or a directory of them (recursively).
    Images,
    /// A Y4M file, or standard input.
    Y4m,
    /// Headerless frames of a stated size and pixel format, from a file or standard input.
    Raw,
    /// A video file, decoded by `ffmpeg`.
    Video,
}

impl fmt::Display for SourceKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SourceKind::Auto => "auto",
            SourceKind::V4l => "v4l",
            SourceKind::Images => "images",
            SourceKind::Y4m => "y4m",
            SourceKind::Raw => "raw",
            SourceKind::Video => "video",
        })
    }
}

impl FromStr for SourceKind {
    type Err = CameraError;
    fn from_str(s: &str) -> Result<Self, CameraError> {
        Ok(match s {
            "auto" => SourceKind::Auto,
            "v4l" | "v4l2" | "camera" => SourceKind::V4l,
            "images" | "image" | "dir" => SourceKind::Images,
            "y4m" => SourceKind::Y4m,
            "raw" => SourceKind::Raw,
            "video" | "ffmpeg" => SourceKind::Video,
            other => {
                return Err(CameraError::Config(format!(
                    "unknown source kind `{other}` (use auto, v4l, images, y4m, raw or video)"
                )));
            }
        })
    }
}

/// File extensions read as raw frames.
const RAW_EXTENSIONS: [&str; 5] = ["raw", "yuv", "rgb", "grey", "gray"];

/// A source by name, with what to ask of it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceOptions {
    /// A device (`/dev/video0`), a file, a directory, or `-` for standard input.
    pub input: String,
    /// How to read it.
    pub kind: SourceKind,
    /// Frame size: asked of a camera; required for raw frames.
    pub size: Option<(usize, usize)>,
    /// Frames a second: asked of a camera; stated for raw frames and images, which carry
    /// none (Y4M and video files carry their own).
    pub fps: Option<f64>,
    /// Pixel format: a camera's (`yuyv`, `mjpeg`, `grey`) or raw frames' (`grey`, `rgb24`,
    /// `yuyv`, `i420`).
    pub pixel_format: Option<String>,
}

impl SourceOptions {
    /// Options for `input` read by its name.
    pub fn new(input: impl Into<String>) -> Self {
        Self {
            input: input.into(),
            ..Self::default()
        }
    }

    /// The kind the input is read as. By name: `-` is a Y4M stream on standard input (raw
    /// when a kind says so); `/dev/video*` a camera; a directory images; `.y4m` (or a file
    /// that starts `YUV4MPEG2 `) Y4M; `.png`, `.jpg`, `.jpeg`, `.pgm`, `.ppm`, `.pnm` an
    /// image; `.raw`, `.yuv`, `.rgb`, `.grey`, `.gray` raw frames; any other file a video.
    pub fn kind_of(&self) -> Result<SourceKind, CameraError> {
        if self.kind != SourceKind::Auto {
            return Ok(self.kind);
        }
        let input = self.input.as_str();
        if input.is_empty() {
            return Err(CameraError::Config("no source given".into()));
        }
        if input == "-" {
            return Ok(SourceKind::Y4m);
        }
        let path = Path::new(input);
        if input.starts_with("/dev/video") {
            return Ok(SourceKind::V4l);
        }
        if path.is_dir() {
            return Ok(SourceKind::Images);
        }
        if !path.exists() {
            return Err(CameraError::Config(format!(
                "{input}: no such file, directory or device"
            )));
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        if ext == "y4m" || starts_with_y4m_magic(path) {
            return Ok(SourceKind::Y4m);
        }
        if is_image(path) {
            return Ok(SourceKind::Images);
        }
        if RAW_EXTENSIONS.contains(&ext.as_str()) {
            return Ok(SourceKind::Raw);
        }
        // Device files other than /dev/video*: a camera under another name.
        if is_char_device(path) {
            return Ok(SourceKind::V4l);
        }
        Ok(SourceKind::Video)
    }

    /// Opens the source.
    pub fn open(&self) -> Result<Box<dyn FrameSource>, CameraError> {
        let kind = self.kind_of()?;
        let path = PathBuf::from(&self.input);
        let name = if self.input == "-" {
            "stdin".to_string()
        } else {
            self.input.clone()
        };
        Ok(match kind {
            SourceKind::Auto => unreachable!("kind_of resolves Auto"),
            SourceKind::V4l => open_v4l(self)?,
            SourceKind::Images => {
                if self.input == "-" {
                    return Err(CameraError::Config(
                        "images cannot be read from standard input as a stream (use Y4M or raw)"
                            .into(),
                    ));
                }
                Box::new(Paced::new(ImageFiles::open(&path)?, self.fps))
            }
            SourceKind::Y4m => Box::new(Y4mReader::new(self.reader()?, name)?),
            SourceKind::Raw => {
                let size = self.size.ok_or_else(|| {
                    CameraError::Config(format!("raw frames need a size (e.g. 320x240) for {name}"))
                })?;
                let format: RawFormat = self
                    .pixel_format
                    .as_deref()
                    .ok_or_else(|| {
                        CameraError::Config(format!(
                            "raw frames need a pixel format ({}) for {name}",
                            RawFormat::NAMES
                        ))
                    })?
                    .parse()?;
                Box::new(RawFrames::new(self.reader()?, name, size, format)?.with_fps(self.fps))
            }
            SourceKind::Video => Box::new(FfmpegVideo::open(&path)?),
        })
    }

    fn reader(&self) -> Result<BufReader<Box<dyn Read>>, CameraError> {
        // Large buffers: a 320×240 colour frame is 115 KB.
        const BUFFER: usize = 1 << 20;
        if self.input == "-" {
            return Ok(BufReader::with_capacity(
                BUFFER,
                Box::new(std::io::stdin()) as Box<dyn Read>,
            ));
        }
        let file = File::open(&self.input).map_err(|e| CameraError::Stream {
            name: self.input.clone(),
            frame: None,
            message: e.to_string(),
        })?;
        Ok(BufReader::with_capacity(BUFFER, Box::new(file)))
    }
}

fn starts_with_y4m_magic(path: &Path) -> bool {
    let mut head = [0u8; 10];
    File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|()| &head == b"YUV4MPEG2 ")
}

fn is_char_device(path: &Path) -> bool {
    use std::os::unix::fs::FileTypeExt;
    std::fs::metadata(path).is_ok_and(|m| m.file_type().is_char_device())
}

fn open_v4l(options: &SourceOptions) -> Result<Box<dyn FrameSource>, CameraError> {
    let size = options
        .size
        .map(|(w, h)| -> Result<(u32, u32), CameraError> {
            Ok((
                u32::try_from(w).map_err(|_| CameraError::Config("width too large".into()))?,
                u32::try_from(h).map_err(|_| CameraError::Config("height too large".into()))?,
            ))
        })
        .transpose()?;
    let fps = options
        .fps
        .map(|f| {
            if f.is_finite() && (1.0..=1000.0).contains(&f) {
                Ok(f.round() as u32)
            } else {
                Err(CameraError::Config(format!(
                    "a camera frame rate of {f} (use 1 to 1000)"
                )))
            }
        })
        .transpose()?;
    let format = options
        .pixel_format
        .as_deref()
        .map(str::parse::<V4lFormat>)
        .transpose()?;
    let v4l = V4lOptions {
        device: PathBuf::from(&options.input),
        size,
        fps,
        format,
    };
    open_camera(&v4l)
}

#[cfg(feature = "v4l")]
fn open_camera(options: &V4lOptions) -> Result<Box<dyn FrameSource>, CameraError> {
    Ok(Box::new(crate::V4lCamera::open_with(options)?))
}

#[cfg(not(feature = "v4l"))]
fn open_camera(options: &V4lOptions) -> Result<Box<dyn FrameSource>, CameraError> {
    Err(CameraError::Device {
        device: options.device.display().to_string(),
        message: "this build has no V4L2 support: rebuild with `--features v4l` (needs \
                  libclang-dev), or give a video file, a Y4M stream (`-`) or a directory of \
                  images"
            .into(),
    })
}

/// A source with a stated frame rate (images carry none).
struct Paced<S> {
    inner: S,
    fps: Option<f64>,
}

impl<S> Paced<S> {
    fn new(inner: S, fps: Option<f64>) -> Self {
        Self {
            inner,
            fps: fps.filter(|f| f.is_finite() && *f > 0.0),
        }
    }
}

impl<S: FrameSource> FrameSource for Paced<S> {
    fn next_into(&mut self, frame: &mut crate::Frame) -> Result<bool, CameraError> {
        self.inner.next_into(frame)
    }
    fn remaining(&self) -> Option<usize> {
        self.inner.remaining()
    }
    fn frame_rate(&self) -> Option<f64> {
        self.fps.or(self.inner.frame_rate())
    }
    fn is_live(&self) -> bool {
        self.inner.is_live()
    }
}
