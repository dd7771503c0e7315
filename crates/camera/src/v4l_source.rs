//! Live frames from a V4L2 camera (feature `v4l`).

use std::path::Path;

use v4l::FourCC;
use v4l::buffer::Type;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;

use crate::{CameraError, FrameSource, GreyFrame};

/// A V4L2 capture device delivering grey frames (it asks for GREY, falls back to YUYV and
/// keeps the luma channel).
pub struct V4lCamera {
    device: String,
    stream: Stream<'static>,
    width: usize,
    height: usize,
    stride: usize,
    yuyv: bool,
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
        format.fourcc = FourCC::new(b"GREY");
        let mut got = dev
            .set_format(&format)
            .map_err(|e| fail(format!("set format: {e}")))?;
        if got.fourcc != FourCC::new(b"GREY") {
            format.fourcc = FourCC::new(b"YUYV");
            got = dev
                .set_format(&format)
                .map_err(|e| fail(format!("set format: {e}")))?;
        }
        let yuyv = got.fourcc == FourCC::new(b"YUYV");
        if !yuyv && got.fourcc != FourCC::new(b"GREY") {
            return Err(fail(format!(
                "the device offers neither GREY nor YUYV (got {})",
                got.fourcc
            )));
        }
        let stream = Stream::with_buffers(&dev, Type::VideoCapture, 4)
            .map_err(|e| fail(format!("start streaming: {e}")))?;
        let bpp = if yuyv { 2 } else { 1 };
        let stride = (got.stride as usize).max(got.width as usize * bpp);
        Ok(Self {
            device: name,
            stream,
            width: got.width as usize,
            height: got.height as usize,
            stride,
            yuyv,
        })
    }
}

impl FrameSource for V4lCamera {
    fn next_into(&mut self, frame: &mut GreyFrame) -> Result<bool, CameraError> {
        let (buf, _meta) = self.stream.next().map_err(|e| CameraError::Device {
            device: self.device.clone(),
            message: format!("capture: {e}"),
        })?;
        if buf.len() < self.stride * self.height {
            return Err(CameraError::Device {
                device: self.device.clone(),
                message: format!(
                    "short buffer: {} bytes for {}x{}",
                    buf.len(),
                    self.width,
                    self.height
                ),
            });
        }
        frame.resize(self.width, self.height);
        for (y, row) in frame.data.chunks_exact_mut(self.width).enumerate() {
            let src = &buf[y * self.stride..];
            if self.yuyv {
                for (x, px) in row.iter_mut().enumerate() {
                    *px = src[2 * x];
                }
            } else {
                row.copy_from_slice(&src[..self.width]);
            }
        }
        Ok(true)
    }
}
