//! What a V4L2 camera is asked for and what `list_cameras` reports: plain data, compiled
//! with or without the `v4l` feature so callers need no feature gates of their own.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use crate::CameraError;

/// A pixel format a V4L2 camera can send that the source converts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum V4lFormat {
    /// YUV 4:2:2 (`YUYV`), converted to RGB.
    Yuyv,
    /// Motion JPEG (`MJPG`), decoded to RGB.
    Mjpeg,
    /// Grey (`GREY`), as it is.
    Grey,
}

impl fmt::Display for V4lFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            V4lFormat::Yuyv => "YUYV",
            V4lFormat::Mjpeg => "MJPG",
            V4lFormat::Grey => "GREY",
        })
    }
}

impl FromStr for V4lFormat {
    type Err = CameraError;
    fn from_str(s: &str) -> Result<Self, CameraError> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "yuyv" | "yuyv422" | "yuy2" => V4lFormat::Yuyv,
            "mjpg" | "mjpeg" => V4lFormat::Mjpeg,
            "grey" | "gray" => V4lFormat::Grey,
            other => {
                return Err(CameraError::Config(format!(
                    "unknown camera pixel format `{other}` (use yuyv, mjpeg or grey)"
                )));
            }
        })
    }
}

/// What to ask a V4L2 camera for.
#[derive(Clone, Debug, PartialEq)]
pub struct V4lOptions {
    /// The device, e.g. `/dev/video0`.
    pub device: PathBuf,
    /// Width and height (default: the driver's current size).
    pub size: Option<(u32, u32)>,
    /// Frames a second (default: the driver's current rate).
    pub fps: Option<u32>,
    /// The pixel format (default: YUYV, else MJPEG, else GREY).
    pub format: Option<V4lFormat>,
}

impl Default for V4lOptions {
    fn default() -> Self {
        Self {
            device: PathBuf::from("/dev/video0"),
            size: None,
            fps: None,
            format: None,
        }
    }
}

/// One pixel format and frame size a camera offers, with its frame rates.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraMode {
    /// The V4L2 four-character code (`YUYV`, `MJPG`, ...).
    pub fourcc: String,
    /// `640x480`, or a range of sizes.
    pub size: String,
    /// Frame rates offered at that size (empty when the driver lists none).
    pub fps: Vec<f64>,
}

/// One V4L2 capture device.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInfo {
    /// Its node, e.g. `/dev/video0`.
    pub device: PathBuf,
    /// Its name, as the driver gives it.
    pub card: String,
    /// What it offers.
    pub modes: Vec<CameraMode>,
    /// Why it could not be queried, if it could not.
    pub problem: Option<String>,
}

/// Every V4L2 capture device: this build has no V4L2 support (feature `v4l`), so this says
/// so, naming any `/dev/video*` nodes it cannot query.
#[cfg(not(feature = "v4l"))]
pub fn list_cameras() -> Result<Vec<CameraInfo>, CameraError> {
    let mut nodes: Vec<String> = std::fs::read_dir("/dev")
        .map(|d| {
            d.filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with("video"))
                .map(|n| format!("/dev/{n}"))
                .collect()
        })
        .unwrap_or_default();
    nodes.sort();
    Err(CameraError::Unsupported(format!(
        "this build has no V4L2 support (rebuild with `--features v4l`, which needs \
         libclang-dev){}",
        if nodes.is_empty() {
            String::new()
        } else {
            format!("; video nodes present: {}", nodes.join(", "))
        }
    )))
}
