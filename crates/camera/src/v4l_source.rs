//! Live frames from a V4L2 camera (feature `v4l`).

use std::path::Path;

use v4l::FourCC;
use v4l::buffer::Type;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;

use crate::{CameraError, Frame, FrameSource, PixelFormat, yuyv_to_rgb};

/// What the device sends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Wire {
    /// YUV 4:2:2, converted to RGB.
    Yuyv,
    /// Motion JPEG, decoded to RGB.
    Mjpeg,
    /// Grey, as it is.
    Grey,
}

/// A V4L2 capture device delivering colour frames where it can: it asks for YUYV, then
/// MJPEG (both become RGB frames), then GREY (grey frames).
pub struct V4lCamera {
    device: String,
    stream: Stream<'static>,
    width: usize,
    height: usize,
    stride: usize,
    wire: Wire,
}

impl V4lCamera {
    /// Opens `device` (e.g. `/dev/video0`) at the requested size; the driver may pick another
    /// size, which the frames then have.
    pub fn open(device: &Path, width: u32, height: u32) -> Result<Self, CameraError> {
        let name = device.display().to_string();
        let fail = |message: String| CameraError::Device {
            device: name.clone(),
            message,
        };
        if !device.exists() {
            return Err(fail("no such device (is a V4L2 camera connected?)".into()));
        }
        let dev = v4l::Device::with_path(device).map_err(|e| fail(format!("open: {e}")))?;
        let mut format = dev
            .format()
            .map_err(|e| fail(format!("query format: {e}")))?;
        format.width = width;
        format.height = height;
        let mut wire = None;
        let mut got = format;
        for (code, w) in [
            (b"YUYV", Wire::Yuyv),
            (b"MJPG", Wire::Mjpeg),
            (b"GREY", Wire::Grey),
        ] {
            format.fourcc = FourCC::new(code);
            got = dev
                .set_format(&format)
                .map_err(|e| fail(format!("set format: {e}")))?;
            if got.fourcc == FourCC::new(code) {
                wire = Some(w);
                break;
            }
        }
        let Some(wire) = wire else {
            return Err(fail(format!(
                "the device offers none of YUYV, MJPG, GREY (got {})",
                got.fourcc
            )));
        };
        let stream = Stream::with_buffers(&dev, Type::VideoCapture, 4)
            .map_err(|e| fail(format!("start streaming: {e}")))?;
        let bpp = match wire {
            Wire::Yuyv => 2,
            Wire::Mjpeg | Wire::Grey => 1,
        };
        let stride = (got.stride as usize).max(got.width as usize * bpp);
        Ok(Self {
            device: name,
            stream,
            width: got.width as usize,
            height: got.height as usize,
            stride,
            wire,
        })
    }
}

impl FrameSource for V4lCamera {
    fn next_into(&mut self, frame: &mut Frame) -> Result<bool, CameraError> {
        let (buf, meta) = self.stream.next().map_err(|e| CameraError::Device {
            device: self.device.clone(),
            message: format!("capture: {e}"),
        })?;
        let fail = |message: String| CameraError::Device {
            device: self.device.clone(),
            message,
        };
        if self.wire == Wire::Mjpeg {
            let used = (meta.bytesused as usize).min(buf.len());
            let img = image::load_from_memory_with_format(&buf[..used], image::ImageFormat::Jpeg)
                .map_err(|e| fail(format!("MJPEG frame: {e}")))?
                .into_rgb8();
            let (w, h) = img.dimensions();
            frame.resize(w as usize, h as usize, PixelFormat::Rgb);
            frame.data.copy_from_slice(img.as_raw());
            return Ok(true);
        }
        if buf.len() < self.stride * self.height {
            return Err(fail(format!(
                "short buffer: {} bytes for {}x{}",
                buf.len(),
                self.width,
                self.height
            )));
        }
        match self.wire {
            Wire::Yuyv => {
                frame.resize(self.width, self.height, PixelFormat::Rgb);
                for (y, row) in frame.data.chunks_exact_mut(3 * self.width).enumerate() {
                    yuyv_to_rgb(&buf[y * self.stride..], self.width, row);
                }
            }
            _ => {
                frame.resize(self.width, self.height, PixelFormat::Grey);
                for (y, row) in frame.data.chunks_exact_mut(self.width).enumerate() {
                    row.copy_from_slice(&buf[y * self.stride..][..self.width]);
                }
            }
        }
        Ok(true)
    }
}
