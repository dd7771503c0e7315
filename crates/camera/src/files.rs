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

/// Reads one image file into `frame`: RGB when the image has colour, grey otherwise.
pub fn read_image(path: &Path, frame: &mut Frame) -> Result<(), CameraError> {
    let err = |message: String| CameraError::Image {
        path: path.to_path_buf(),
        message,
    };
    let reader = image::ImageReader::open(path)
        .map_err(|e| err(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| err(e.to_string()))?;
    let img = reader.decode().map_err(|e| err(e.to_string()))?;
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
