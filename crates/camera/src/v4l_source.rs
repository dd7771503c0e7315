//! Live frames from a V4L2 camera (feature `v4l`), and the list of cameras.

use std::path::Path;
use std::time::Duration;

use v4l::FourCC;
use v4l::buffer::Type;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;

use crate::v4l_common::{CameraInfo, CameraMode, V4lFormat, V4lOptions};
use crate::{CameraError, Frame, FrameSource, PixelFormat, yuyv_to_rgb};

/// How long a capture waits for a frame before the camera counts as gone (unplugged, or
/// stalled): the stream then ends with an error instead of hanging.
pub const CAPTURE_TIMEOUT: Duration = Duration::from_secs(2);

impl V4lFormat {
    fn fourcc(self) -> FourCC {
        FourCC::new(match self {
            V4lFormat::Yuyv => b"YUYV",
            V4lFormat::Mjpeg => b"MJPG",
            V4lFormat::Grey => b"GREY",
        })
    }
}

/// A V4L2 capture device delivering colour frames where it can: unless told which, it asks
/// for YUYV, then MJPEG (both become RGB frames), then GREY (grey frames).
pub struct V4lCamera {
    device: String,
    stream: Stream<'static>,
    width: usize,
    height: usize,
    stride: usize,
    wire: V4lFormat,
    fps: Option<f64>,
}

impl V4lCamera {
    /// Opens `device` (e.g. `/dev/video0`) at the requested size; the driver may pick another
    /// size, which the frames then have.
    pub fn open(device: &Path, width: u32, height: u32) -> Result<Self, CameraError> {
        Self::open_with(&V4lOptions {
            device: device.to_path_buf(),
            size: Some((width, height)),
            ..V4lOptions::default()
        })
    }

    /// Opens a device with the given size, frame rate and pixel format (each the driver's
    /// nearest when it cannot give exactly that; a pixel format it lacks is an error).
    pub fn open_with(options: &V4lOptions) -> Result<Self, CameraError> {
        let device = &options.device;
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
            .map_err(|e| fail(format!("query format (is it a V4L2 capture device?): {e}")))?;
        if let Some((w, h)) = options.size {
            format.width = w;
            format.height = h;
        }
        let wanted: Vec<V4lFormat> = match options.format {
            Some(f) => vec![f],
            None => vec![V4lFormat::Yuyv, V4lFormat::Mjpeg, V4lFormat::Grey],
        };
        let mut wire = None;
        let mut got = format;
        for w in wanted {
            format.fourcc = w.fourcc();
            got = dev
                .set_format(&format)
                .map_err(|e| fail(format!("set format: {e}")))?;
            if got.fourcc == w.fourcc() {
                wire = Some(w);
                break;
            }
        }
        let Some(wire) = wire else {
            return Err(fail(format!(
                "the device does not offer {} (it gave {}; `copycat cameras` lists what it offers)",
                options
                    .format
                    .map_or("YUYV, MJPG or GREY".to_string(), |f| f.to_string()),
                got.fourcc
            )));
        };
        let mut fps = None;
        if let Some(rate) = options.fps {
            let params = v4l::video::capture::Parameters::with_fps(rate);
            let set = dev
                .set_params(&params)
                .map_err(|e| fail(format!("set frame rate {rate}: {e}")))?;
            let i = set.interval;
            if i.numerator > 0 {
                fps = Some(f64::from(i.denominator) / f64::from(i.numerator));
            }
        } else if let Ok(p) = dev.params() {
            let i = p.interval;
            if i.numerator > 0 {
                fps = Some(f64::from(i.denominator) / f64::from(i.numerator));
            }
        }
        let mut stream = Stream::with_buffers(&dev, Type::VideoCapture, 4)
            .map_err(|e| fail(format!("start streaming: {e}")))?;
        stream.set_timeout(CAPTURE_TIMEOUT);
        let bpp = match wire {
            V4lFormat::Yuyv => 2,
            V4lFormat::Mjpeg | V4lFormat::Grey => 1,
        };
        let stride = (got.stride as usize).max(got.width as usize * bpp);
        Ok(Self {
            device: name,
            stream,
            width: got.width as usize,
            height: got.height as usize,
            stride,
            wire,
            fps,
        })
    }
}

impl FrameSource for V4lCamera {
    fn next_into(&mut self, frame: &mut Frame) -> Result<bool, CameraError> {
        let (buf, meta) = self.stream.next().map_err(|e| CameraError::Device {
            device: self.device.clone(),
            message: if e.kind() == std::io::ErrorKind::TimedOut {
                format!(
                    "no frame for {} s (unplugged or stalled?)",
                    CAPTURE_TIMEOUT.as_secs()
                )
            } else {
                format!("capture: {e}")
            },
        })?;
        let fail = |message: String| CameraError::Device {
            device: self.device.clone(),
            message,
        };
        if self.wire == V4lFormat::Mjpeg {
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
            V4lFormat::Yuyv => {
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

    fn frame_rate(&self) -> Option<f64> {
        self.fps
    }

    fn is_live(&self) -> bool {
        true
    }
}

/// Every V4L2 capture device (`/dev/video*`) with its pixel formats, sizes and frame
/// rates; an empty list when there is none.
pub fn list_cameras() -> Result<Vec<CameraInfo>, CameraError> {
    let mut nodes: Vec<_> = v4l::context::enum_devices()
        .into_iter()
        .map(|n| n.path().to_path_buf())
        .collect();
    nodes.sort();
    let mut out = Vec::new();
    for path in nodes {
        let name = path.display().to_string();
        let mut info = CameraInfo {
            device: path.clone(),
            card: String::new(),
            modes: Vec::new(),
            problem: None,
        };
        let dev = match v4l::Device::with_path(&path) {
            Ok(d) => d,
            Err(e) => {
                info.problem = Some(format!("cannot open: {e}"));
                out.push(info);
                continue;
            }
        };
        match dev.query_caps() {
            Ok(caps) => {
                if !caps
                    .capabilities
                    .contains(v4l::capability::Flags::VIDEO_CAPTURE)
                {
                    // Metadata nodes that UVC drivers add beside each camera.
                    continue;
                }
                info.card = caps.card;
            }
            Err(e) => info.problem = Some(format!("not a V4L2 device ({name}): {e}")),
        }
        for desc in dev.enum_formats().unwrap_or_default() {
            let fourcc = desc.fourcc.str().unwrap_or("????").to_string();
            for size in dev.enum_framesizes(desc.fourcc).unwrap_or_default() {
                match size.size {
                    v4l::framesize::FrameSizeEnum::Discrete(d) => {
                        let fps = dev
                            .enum_frameintervals(desc.fourcc, d.width, d.height)
                            .unwrap_or_default()
                            .into_iter()
                            .filter_map(|i| match i.interval {
                                v4l::frameinterval::FrameIntervalEnum::Discrete(f)
                                    if f.numerator > 0 =>
                                {
                                    Some(f64::from(f.denominator) / f64::from(f.numerator))
                                }
                                _ => None,
                            })
                            .collect();
                        info.modes.push(CameraMode {
                            fourcc: fourcc.clone(),
                            size: format!("{}x{}", d.width, d.height),
                            fps,
                        });
                    }
                    // A range of sizes: listed as the range, not every step of it.
                    v4l::framesize::FrameSizeEnum::Stepwise(s) => info.modes.push(CameraMode {
                        fourcc: fourcc.clone(),
                        size: format!(
                            "{}x{} to {}x{} in steps of {}x{}",
                            s.min_width,
                            s.min_height,
                            s.max_width,
                            s.max_height,
                            s.step_width,
                            s.step_height
                        ),
                        fps: Vec::new(),
                    }),
                }
            }
        }
        out.push(info);
    }
    Ok(out)
}
