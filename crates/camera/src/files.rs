//! Frames from image files (PNG, JPEG, PGM/PPM): colour images as colour frames, grey ones
//! as grey frames. Directories are searched recursively; a cut file is an error, never a
//! partly decoded image.

use std::path::{Path, PathBuf};

use crate::{CameraError, Frame, FrameSource, PixelFormat};

/// File extensions taken as images (compared without case).
pub const EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "pgm", "ppm", "pnm"];
/// Directory levels searched below the one given (a bound against symlink loops and
/// mistakes such as `/`).
pub const MAX_DEPTH: usize = 32;

/// A source reading image files in order: colour images give RGB frames, grey images
/// (and grey-with-alpha) grey frames; an alpha channel is dropped.
#[derive(Clone, Debug)]
pub struct ImageFiles {
    paths: Vec<PathBuf>,
    next: usize,
}

impl ImageFiles {
    /// Every image file inside `dir` and its subdirectories, in path order: paths compare
    /// component by component, each name byte for byte (so `a/10.png` comes before
    /// `a/2.png`, and everything in `a/` before `b.png`); number frames with leading zeros
    /// (`0001.png`) to keep them in sequence. Hidden entries (names starting with `.`) are skipped; symbolic links to
    /// directories are not followed.
    pub fn from_dir(dir: &Path) -> Result<Self, CameraError> {
        let mut paths = Vec::new();
        collect(dir, 0, &mut paths)?;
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

    /// A directory (all its images, recursively) or a single file.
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

fn collect(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) -> Result<(), CameraError> {
    let fail = |source| CameraError::Directory {
        path: dir.to_path_buf(),
        source,
    };
    if depth > MAX_DEPTH {
        return Err(fail(std::io::Error::other(format!(
            "more than {MAX_DEPTH} directory levels"
        ))));
    }
    for entry in std::fs::read_dir(dir).map_err(fail)? {
        let entry = entry.map_err(fail)?;
        if entry.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        let path = entry.path();
        let kind = entry.file_type().map_err(fail)?;
        if kind.is_dir() {
            collect(&path, depth + 1, out)?;
        } else if is_image(&path) && path.is_file() {
            out.push(path);
        }
    }
    Ok(())
}

/// Whether the file name has an image extension.
pub fn is_image(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        .unwrap_or(false)
}

/// Reads one image file into `frame`: RGB when the image has colour, grey otherwise.
///
/// The file must be a regular file of at most [`MAX_IMAGE_FILE`] bytes (a device, FIFO or
/// directory is refused before anything is read).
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
    decode_image(&bytes, path, frame)
}

/// Largest image file read, bytes.
pub const MAX_IMAGE_FILE: u64 = 256 << 20;
/// Largest image side decoded, pixels (a header may claim any size).
pub const MAX_IMAGE_SIDE: u32 = 16_384;
/// Most memory one decode may take, bytes.
pub const MAX_IMAGE_ALLOC: u64 = 1 << 30;

/// Decodes an image held in memory (`name` goes into errors), refusing cut files: the
/// `image` crate decodes a JPEG missing its end half-grey without complaint, so a JPEG
/// must end with its end-of-image marker and a PNG with its IEND chunk.
pub fn decode_image(bytes: &[u8], name: &Path, frame: &mut Frame) -> Result<(), CameraError> {
    let err = |message: String| CameraError::Image {
        path: name.to_path_buf(),
        message,
    };
    let format = image::guess_format(bytes).map_err(|e| err(e.to_string()))?;
    check_complete(bytes, format).map_err(err)?;
    let mut reader = image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    limits.max_alloc = Some(MAX_IMAGE_ALLOC);
    reader.limits(limits);
    // The JPEG decoder (zune-jpeg 0.5) panics on some damaged files instead of returning an
    // error (kept in fixtures/fuzz/image/): such a file is an error like any other.
    let img = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| reader.decode()))
        .map_err(|_| err("the decoder failed on this damaged file".into()))?
        .map_err(|e| err(e.to_string()))?;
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

/// The PNG trailer: an empty IEND chunk and its CRC.
const PNG_IEND: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82];

/// Whether the file ends as its format requires (PNM decoders check their sizes already).
fn check_complete(bytes: &[u8], format: image::ImageFormat) -> Result<(), String> {
    match format {
        image::ImageFormat::Jpeg => {
            // Some writers pad after the marker; an embedded thumbnail's marker sits early,
            // so only the file's end counts.
            let end = bytes
                .iter()
                .rposition(|&b| b != 0 && b != b'\n' && b != b'\r' && b != b' ')
                .map_or(0, |i| i + 1);
            if end < 4 || bytes[end - 2..end] != [0xFF, 0xD9] {
                return Err(
                    "truncated JPEG: no end-of-image marker (FF D9) at the end of the file".into(),
                );
            }
        }
        image::ImageFormat::Png if !bytes.ends_with(&PNG_IEND) => {
            return Err("truncated PNG: the file does not end with its IEND chunk".into());
        }
        _ => {}
    }
    Ok(())
}

impl FrameSource for ImageFiles {
    fn next_into(&mut self, frame: &mut Frame) -> Result<bool, CameraError> {
        let Some(path) = self.paths.get(self.next) else {
            return Ok(false);
        };
        // Past a bad file either way, so a caller that goes on gets the next image.
        self.next += 1;
        read_image(path, frame)?;
        Ok(true)
    }

    fn remaining(&self) -> Option<usize> {
        Some(self.paths.len() - self.next)
    }
}
