//! Frames from image files (PNG, JPEG, PGM/PPM): colour images as colour frames, grey ones
//! as grey frames.

use std::path::{Path, PathBuf};

use crate::{CameraError, Frame, FrameSource, PixelFormat};

const EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "pgm", "ppm", "pnm"];

/// A source reading image files in order: colour images give RGB frames, grey images
/// (and grey-with-alpha) grey frames; an alpha channel is dropped.
#[derive(Clone, Debug)]
pub struct ImageFiles {
    paths: Vec<PathBuf>,
    next: usize,
}

impl ImageFiles {
    /// Every image file directly inside `dir`, sorted by file name.
    pub fn from_dir(dir: &Path) -> Result<Self, CameraError> {
        let entries = std::fs::read_dir(dir).map_err(|source| CameraError::Directory {
            path: dir.to_path_buf(),
            source,
        })?;
        let mut paths = Vec::new();
        for entry in entries {
            let entry = entry.map_err(|source| CameraError::Directory {
                path: dir.to_path_buf(),
                source,
            })?;
            let path = entry.path();
            if path.is_file() && is_image(&path) {
                paths.push(path);
            }
        }
        paths.sort();
        if paths.is_empty() {
            return Err(CameraError::NoImages(dir.display().to_string()));
        }
        Ok(Self { paths, next: 0 })
    }

    /// The given files, in the given order (any extension; the decoder guesses the format).
    pub fn from_list(paths: Vec<PathBuf>) -> Result<Self, CameraError> {
        if paths.is_empty() {
            return Err(CameraError::NoImages("an empty list".into()));
        }
        Ok(Self { paths, next: 0 })
    }

    /// A directory (all its images) or a single file.
    pub fn open(path: &Path) -> Result<Self, CameraError> {
        if path.is_dir() {
            Self::from_dir(path)
        } else {
            Self::from_list(vec![path.to_path_buf()])
        }
    }

    /// The files this source reads, in order.
    pub fn paths(&self) -> &[PathBuf] {
        &self.paths
    }
}

fn is_image(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        .unwrap_or(false)
}

/// Largest image file read, bytes.
pub const MAX_IMAGE_FILE: u64 = 256 << 20;
/// Largest image side decoded, pixels (a header may claim any size).
pub const MAX_IMAGE_SIDE: u32 = 16_384;
/// Most memory one decode may take, bytes.
pub const MAX_IMAGE_ALLOC: u64 = 1 << 30;

/// Reads one image file into `frame`: RGB when the image has colour, grey otherwise. The
/// file must be a regular file of at most [`MAX_IMAGE_FILE`] bytes whose first bytes name
/// a known format, and its header may claim at most [`MAX_IMAGE_SIDE`] pixels a side: all
/// checked before the image is decoded.
pub fn read_image(path: &Path, frame: &mut Frame) -> Result<(), CameraError> {
    let err = |message: String| CameraError::Image {
        path: path.to_path_buf(),
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| err(e.to_string()))?;
    if !meta.is_file() {
        return Err(err(
            "not a regular file (a device, FIFO or directory)".into()
        ));
    }
    if meta.len() > MAX_IMAGE_FILE {
        return Err(err(format!(
            "{} bytes, more than the {MAX_IMAGE_FILE} an image may have",
            meta.len()
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
    decode_image(&bytes, frame).map_err(err)
}

/// Decodes an image file's bytes into `frame` (see [`read_image`]); the message says why not.
pub fn decode_image(bytes: &[u8], frame: &mut Frame) -> Result<(), String> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    if reader.format().is_none() {
        return Err("not an image of a known format (PNG, JPEG, PGM/PPM, ...)".into());
    }
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    limits.max_alloc = Some(MAX_IMAGE_ALLOC);
    reader.limits(limits);
    // The JPEG decoder (zune-jpeg 0.5) panics on some damaged files instead of returning an
    // error (kept in fixtures/fuzz/image/): such a file is an error like any other.
    let img = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| reader.decode()))
        .map_err(|_| "the decoder failed on this damaged file".to_string())?
        .map_err(|e| e.to_string())?;
    if img.color().has_color() {
        let rgb = img.into_rgb8();
        let (w, h) = rgb.dimensions();
        frame.resize(w as usize, h as usize, PixelFormat::Rgb);
        frame.data.copy_from_slice(rgb.as_raw());
    } else {
        let grey = img.into_luma8();
        let (w, h) = grey.dimensions();
        frame.resize(w as usize, h as usize, PixelFormat::Grey);
        frame.data.copy_from_slice(grey.as_raw());
    }
    Ok(())
}

impl FrameSource for ImageFiles {
    fn next_into(&mut self, frame: &mut Frame) -> Result<bool, CameraError> {
        let Some(path) = self.paths.get(self.next) else {
            return Ok(false);
        };
        read_image(path, frame)?;
        self.next += 1;
        Ok(true)
    }

    fn remaining(&self) -> Option<usize> {
        Some(self.paths.len() - self.next)
    }
}
