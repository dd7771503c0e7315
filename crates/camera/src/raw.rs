//! Raw frames: a file or pipe of headerless frames of one size and pixel format, back to
//! back (what `ffmpeg -f rawvideo` writes, or a camera dump).

use std::io::BufRead;
use std::str::FromStr;

use crate::y4m::{Chroma, MAX_SIDE};
use crate::{CameraError, Frame, FrameSource, PixelFormat, YuvFormat, yuyv_to_rgb};

/// How a raw frame's bytes encode its pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RawFormat {
    /// One grey byte a pixel (ffmpeg `gray`, V4L2 `GREY`).
    Grey,
    /// R, G, B bytes (ffmpeg `rgb24`).
    Rgb24,
    /// Y0 U Y1 V, 4:2:2 packed (ffmpeg `yuyv422`, V4L2 `YUYV`).
    Yuyv,
    /// Planar 4:2:0: Y, then Cb and Cr at half size (ffmpeg `yuv420p`, `I420`).
    I420,
}

impl RawFormat {
    /// Bytes of one `width` × `height` frame.
    pub fn frame_len(self, width: usize, height: usize) -> usize {
        match self {
            RawFormat::Grey => width * height,
            RawFormat::Rgb24 => 3 * width * height,
            RawFormat::Yuyv => 4 * width.div_ceil(2) * height,
            RawFormat::I420 => Chroma::C420.frame_len(width, height),
        }
    }

    /// The names [`FromStr`] takes.
    pub const NAMES: &'static str = "grey, rgb24, yuyv, i420";
}

impl FromStr for RawFormat {
    type Err = CameraError;
    fn from_str(s: &str) -> Result<Self, CameraError> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "grey" | "gray" | "mono" => RawFormat::Grey,
            "rgb" | "rgb24" => RawFormat::Rgb24,
            "yuyv" | "yuyv422" | "yuy2" => RawFormat::Yuyv,
            "i420" | "yuv420p" => RawFormat::I420,
            other => {
                return Err(CameraError::Config(format!(
                    "unknown raw pixel format `{other}` (use {})",
                    RawFormat::NAMES
                )));
            }
        })
    }
}

/// Parses `WIDTHxHEIGHT` (e.g. `320x240`).
pub fn parse_size(s: &str) -> Result<(usize, usize), CameraError> {
    let bad = || CameraError::Config(format!("size `{s}` is not WIDTHxHEIGHT (e.g. 320x240)"));
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (usize, usize) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    if !(1..=MAX_SIDE).contains(&w) || !(1..=MAX_SIDE).contains(&h) {
        return Err(CameraError::Config(format!(
            "size {w}x{h}: each side must lie in 1..={MAX_SIDE}"
        )));
    }
    Ok((w, h))
}

/// Headerless frames of a known size and format.
pub struct RawFrames<R> {
    input: R,
    name: String,
    width: usize,
    height: usize,
    format: RawFormat,
    fps: Option<f64>,
    buf: Vec<u8>,
    frame: u64,
    ended: bool,
}

impl<R: BufRead> RawFrames<R> {
    /// Frames of `width` × `height` in `format` from `input`; `name` goes into errors.
    pub fn new(
        input: R,
        name: impl Into<String>,
        (width, height): (usize, usize),
        format: RawFormat,
    ) -> Result<Self, CameraError> {
        if !(1..=MAX_SIDE).contains(&width) || !(1..=MAX_SIDE).contains(&height) {
            return Err(CameraError::Config(format!(
                "raw frames of {width}x{height}: each side must lie in 1..={MAX_SIDE}"
            )));
        }
        Ok(Self {
            input,
            name: name.into(),
            width,
            height,
            format,
            fps: None,
            buf: vec![0; format.frame_len(width, height)],
            frame: 0,
            ended: false,
        })
    }

    /// States the stream's frame rate (raw frames carry none).
    pub fn with_fps(mut self, fps: Option<f64>) -> Self {
        self.fps = fps.filter(|f| f.is_finite() && *f > 0.0);
        self
    }
}

impl<R: BufRead> FrameSource for RawFrames<R> {
    fn next_into(&mut self, frame: &mut Frame) -> Result<bool, CameraError> {
        if self.ended {
            return Ok(false);
        }
        let mut got = 0;
        while got < self.buf.len() {
            match self.input.read(&mut self.buf[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.ended = true;
                    return Err(CameraError::Stream {
                        name: self.name.clone(),
                        frame: Some(self.frame),
                        message: format!("read error: {e}"),
                    });
                }
            }
        }
        if got == 0 {
            self.ended = true;
            return Ok(false);
        }
        if got < self.buf.len() {
            self.ended = true;
            return Err(CameraError::Stream {
                name: self.name.clone(),
                frame: Some(self.frame),
                message: format!(
                    "truncated: the stream ends after {got} of the frame's {} bytes \
                     ({}x{} {:?}: is the size or pixel format right?)",
                    self.buf.len(),
                    self.width,
                    self.height,
                    self.format
                ),
            });
        }
        let (w, h) = (self.width, self.height);
        match self.format {
            RawFormat::Grey => {
                frame.resize(w, h, PixelFormat::Grey);
                frame.data.copy_from_slice(&self.buf);
            }
            RawFormat::Rgb24 => {
                frame.resize(w, h, PixelFormat::Rgb);
                frame.data.copy_from_slice(&self.buf);
            }
            RawFormat::Yuyv => {
                frame.resize(w, h, PixelFormat::Rgb);
                let stride = 4 * w.div_ceil(2);
                for (y, row) in frame.data.chunks_exact_mut(3 * w).enumerate() {
                    yuyv_to_rgb(&self.buf[y * stride..], w, row);
                }
            }
            RawFormat::I420 => {
                // Kept planar, as Y4M is: the pipeline converts only what it samples.
                frame.resize(w, h, PixelFormat::Yuv(YuvFormat::I420));
                frame.data.copy_from_slice(&self.buf);
            }
        }
        self.frame += 1;
        Ok(true)
    }

    fn frame_rate(&self) -> Option<f64> {
        self.fps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_frames_pass_and_a_short_last_frame_is_named() {
        let bytes: Vec<u8> = (0..2 * 6 + 3).map(|i| i as u8).collect();
        let mut r = RawFrames::new(&bytes[..], "dump", (3, 2), RawFormat::Grey).unwrap();
        let mut f = Frame::default();
        assert!(r.next_into(&mut f).unwrap());
        assert_eq!(f.data, [0, 1, 2, 3, 4, 5]);
        assert!(r.next_into(&mut f).unwrap());
        let err = r.next_into(&mut f).unwrap_err().to_string();
        assert!(err.contains("dump") && err.contains("frame 2"), "{err}");
        assert!(!r.next_into(&mut f).unwrap());
    }

    #[test]
    fn sizes_and_formats_parse() {
        assert_eq!(parse_size("320x240").unwrap(), (320, 240));
        assert!(parse_size("320").is_err() && parse_size("0x5").is_err());
        assert_eq!("YUYV".parse::<RawFormat>().unwrap(), RawFormat::Yuyv);
        assert!("nv12".parse::<RawFormat>().is_err());
        assert_eq!(RawFormat::I420.frame_len(3, 3), 9 + 2 * 4);
    }
}
