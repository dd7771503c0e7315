//! YUV4MPEG2 (`.y4m`) streams: what `ffmpeg -f yuv4mpegpipe` writes and most video tools
//! read. A stream is one header line (`YUV4MPEG2 W320 H240 F30:1 C420jpeg ...`), then per
//! frame a `FRAME` line and the planes (Y, then Cb and Cr unless mono), 8 bits a sample.
//!
//! Read: `Cmono` gives grey frames, byte for byte; `C420jpeg`, `C420paldv`, `C420mpeg2`,
//! `C420` (one chroma sample per 2×2 pixels, the siting ignored), `C422` and `C444` give
//! planar YUV frames ([`PixelFormat::Yuv`]), byte for byte: the pipeline reads them as BT.601
//! (studio range unless the header says `XCOLORRANGE=FULL`) where it samples them, so reading
//! a colour stream costs one copy. Written: grey frames as `Cmono`, YUV frames as they are,
//! RGB frames as `C444` (no chroma subsampling, so thin coloured lines in annotated frames
//! survive).

use std::io::{BufRead, Write};

use hlac::{GrayView, Subsampling, YuvFormat, YuvView};

use crate::yuv::{rgb_to_yuv, yuv_to_rgb, yuv_to_rgb_full};
use crate::{CameraError, Frame, FrameSource, PixelFormat};

/// Longest header or `FRAME` line accepted: real headers are under 100 bytes, and a bound
/// keeps a stream that is not Y4M from being read whole in search of a newline.
pub const MAX_LINE: usize = 4096;
/// Largest width or height accepted (8K video is 7680 wide).
pub const MAX_SIDE: usize = 16_384;

/// How the chroma planes are laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Chroma {
    /// Luma only (`Cmono`).
    Mono,
    /// One Cb and one Cr sample per 2×2 pixels (`C420jpeg`, `C420paldv`, `C420mpeg2`, `C420`).
    C420,
    /// One per 2×1 pixels (`C422`).
    C422,
    /// One per pixel (`C444`).
    C444,
}

impl Chroma {
    /// Columns and rows of one chroma plane for a `width` × `height` frame (0 × 0 for mono).
    pub fn plane_size(self, width: usize, height: usize) -> (usize, usize) {
        match self {
            Chroma::Mono => (0, 0),
            Chroma::C420 => (width.div_ceil(2), height.div_ceil(2)),
            Chroma::C422 => (width.div_ceil(2), height),
            Chroma::C444 => (width, height),
        }
    }

    /// Bytes of one frame's planes.
    pub fn frame_len(self, width: usize, height: usize) -> usize {
        let (cw, ch) = self.plane_size(width, height);
        width * height + 2 * cw * ch
    }

    /// The chroma planes' sampling, `None` for mono.
    pub fn subsampling(self) -> Option<Subsampling> {
        match self {
            Chroma::Mono => None,
            Chroma::C420 => Some(Subsampling::S420),
            Chroma::C422 => Some(Subsampling::S422),
            Chroma::C444 => Some(Subsampling::S444),
        }
    }

    /// The layout of a sampling.
    pub fn of(subsampling: Subsampling) -> Chroma {
        match subsampling {
            Subsampling::S420 => Chroma::C420,
            Subsampling::S422 => Chroma::C422,
            Subsampling::S444 => Chroma::C444,
        }
    }

    fn tag(self) -> &'static str {
        match self {
            Chroma::Mono => "mono",
            Chroma::C420 => "420jpeg",
            Chroma::C422 => "422",
            Chroma::C444 => "444",
        }
    }
}

/// A stream's header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Y4mHeader {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Frame rate as a fraction (numerator, denominator), when given.
    pub rate: Option<(u32, u32)>,
    /// The chroma layout (`C420jpeg` when the header names none, as the format says).
    pub chroma: Chroma,
    /// Full-range samples (`XCOLORRANGE=FULL`); otherwise studio range (Y 16–235).
    pub full_range: bool,
}

impl Y4mHeader {
    /// A header for `width` × `height` frames at `rate` frames a second.
    pub fn new(width: usize, height: usize, chroma: Chroma, rate: Option<(u32, u32)>) -> Self {
        Self {
            width,
            height,
            rate,
            chroma,
            full_range: false,
        }
    }

    /// Frames a second, when the header gives a usable rate.
    pub fn fps(&self) -> Option<f64> {
        let (n, d) = self.rate?;
        (n > 0 && d > 0).then(|| f64::from(n) / f64::from(d))
    }

    /// Parses a header line (without its newline).
    pub fn parse(line: &[u8]) -> Result<Self, String> {
        let text = std::str::from_utf8(line).map_err(|_| "the header is not text".to_string())?;
        let mut words = text.split(' ');
        if words.next() != Some("YUV4MPEG2") {
            return Err("not a Y4M stream (it does not start with `YUV4MPEG2 `)".into());
        }
        let (mut width, mut height, mut rate) = (None, None, None);
        let mut chroma = Chroma::C420;
        let mut full_range = false;
        for w in words.filter(|w| !w.is_empty()) {
            // The tag is the first character, which need not be one byte (a damaged header).
            let mut chars = w.chars();
            let tag = chars.next().unwrap_or(' ');
            let value = chars.as_str();
            match tag {
                'W' => width = Some(parse_side(value, "width")?),
                'H' => height = Some(parse_side(value, "height")?),
                'F' => rate = Some(parse_ratio(value)?),
                'C' => {
                    chroma = match value {
                        "mono" => Chroma::Mono,
                        "420jpeg" | "420paldv" | "420mpeg2" | "420" => Chroma::C420,
                        "422" => Chroma::C422,
                        "444" => Chroma::C444,
                        other => {
                            return Err(format!(
                                "colour space C{other} is not supported (use mono, 420jpeg, \
                                 420paldv, 420mpeg2, 420, 422 or 444 at 8 bits: \
                                 `ffmpeg ... -pix_fmt yuv420p -f yuv4mpegpipe`)"
                            ));
                        }
                    }
                }
                'X' => {
                    if value == "COLORRANGE=FULL" {
                        full_range = true;
                    }
                }
                // Interlacing, aspect ratio: they do not change the samples' layout.
                'I' | 'A' => {}
                _ => return Err(format!("unknown header field `{w}`")),
            }
        }
        let width = width.ok_or("the header gives no width (W)")?;
        let height = height.ok_or("the header gives no height (H)")?;
        Ok(Self {
            width,
            height,
            rate,
            chroma,
            full_range,
        })
    }

    /// The header line, newline included.
    pub fn to_line(&self) -> String {
        let mut s = format!("YUV4MPEG2 W{} H{}", self.width, self.height);
        if let Some((n, d)) = self.rate {
            s += &format!(" F{n}:{d}");
        }
        s += &format!(" Ip A1:1 C{}", self.chroma.tag());
        if self.full_range {
            s += " XCOLORRANGE=FULL";
        }
        s.push('\n');
        s
    }
}

fn parse_side(v: &str, what: &str) -> Result<usize, String> {
    let n: usize = v
        .parse()
        .map_err(|_| format!("the {what} `{v}` is not a number"))?;
    if !(1..=MAX_SIDE).contains(&n) {
        return Err(format!("the {what} {n} is outside 1..={MAX_SIDE}"));
    }
    Ok(n)
}

fn parse_ratio(v: &str) -> Result<(u32, u32), String> {
    let bad = || format!("the frame rate `{v}` is not N:D");
    let (n, d) = v.split_once(':').ok_or_else(bad)?;
    Ok((n.parse().map_err(|_| bad())?, d.parse().map_err(|_| bad())?))
}

/// Reads one line (up to `\n`, which is dropped) of at most [`MAX_LINE`] bytes. `Ok(None)`
/// at a clean end (no byte at all).
fn read_line(r: &mut impl BufRead, line: &mut Vec<u8>) -> Result<Option<()>, String> {
    line.clear();
    loop {
        let buf = match r.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e.to_string()),
        };
        if buf.is_empty() {
            return if line.is_empty() {
                Ok(None)
            } else {
                Err(format!(
                    "the stream ends inside a line ({} bytes)",
                    line.len()
                ))
            };
        }
        let (take, done) = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (buf.len(), false),
        };
        let room = MAX_LINE.saturating_sub(line.len());
        line.extend_from_slice(&buf[..take.min(room + 1)]);
        r.consume(take);
        if line.len() > MAX_LINE {
            return Err(format!("a line longer than {MAX_LINE} bytes: not Y4M"));
        }
        if done {
            line.pop();
            return Ok(Some(()));
        }
    }
}

/// Reads exactly `buf.len()` bytes; the count read when the stream ends first.
fn read_full(r: &mut impl BufRead, buf: &mut [u8]) -> Result<usize, std::io::Error> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// A Y4M stream as frames (see the module page for what each colour space gives).
pub struct Y4mReader<R> {
    input: R,
    name: String,
    header: Y4mHeader,
    /// Frames read so far: the next frame's number (0-based).
    frame: u64,
    line: Vec<u8>,
    planes: Vec<u8>,
    ended: bool,
}

impl<R: BufRead> Y4mReader<R> {
    /// Reads the header of `input`; `name` (a path, or `stdin`) goes into every error.
    pub fn new(mut input: R, name: impl Into<String>) -> Result<Self, CameraError> {
        let name = name.into();
        let mut line = Vec::new();
        let fail = |message: String| CameraError::Stream {
            name: name.clone(),
            frame: None,
            message,
        };
        match read_line(&mut input, &mut line).map_err(&fail)? {
            Some(()) => {}
            None => return Err(fail("the stream is empty (no Y4M header)".into())),
        }
        let header = Y4mHeader::parse(&line).map_err(&fail)?;
        Ok(Self {
            input,
            name,
            header,
            frame: 0,
            line,
            planes: Vec::new(),
            ended: false,
        })
    }

    /// The stream's header.
    pub fn header(&self) -> &Y4mHeader {
        &self.header
    }

    /// Frames read so far.
    pub fn frames_read(&self) -> u64 {
        self.frame
    }

    fn fail(&self, message: String) -> CameraError {
        CameraError::Stream {
            name: self.name.clone(),
            frame: Some(self.frame),
            message,
        }
    }

    /// Reads the next frame's planes (Y, Cb, Cr) as they are in the stream; `Ok(false)` at
    /// the end.
    pub fn next_planes(&mut self) -> Result<bool, CameraError> {
        let mut planes = std::mem::take(&mut self.planes);
        let h = &self.header;
        planes.resize(h.chroma.frame_len(h.width, h.height), 0);
        let r = self.next_frame_into(&mut planes);
        self.planes = planes;
        r
    }

    /// Reads the next frame's planes into `dst` (exactly one frame's bytes).
    fn next_frame_into(&mut self, dst: &mut [u8]) -> Result<bool, CameraError> {
        if self.ended {
            return Ok(false);
        }
        match read_line(&mut self.input, &mut self.line) {
            Ok(Some(())) => {}
            Ok(None) => {
                self.ended = true;
                return Ok(false);
            }
            Err(m) => {
                self.ended = true;
                return Err(self.fail(format!("truncated frame header: {m}")));
            }
        }
        if self.line != b"FRAME" && !self.line.starts_with(b"FRAME ") {
            self.ended = true;
            let shown = String::from_utf8_lossy(&self.line[..self.line.len().min(40)]).into_owned();
            return Err(self.fail(format!("corrupt stream: expected `FRAME`, found `{shown}`")));
        }
        let len = dst.len();
        let got = read_full(&mut self.input, dst).map_err(|e| {
            self.ended = true;
            self.fail(format!("read error: {e}"))
        })?;
        if got < len {
            self.ended = true;
            return Err(self.fail(format!(
                "truncated: the stream ends after {got} of the frame's {len} bytes"
            )));
        }
        self.frame += 1;
        Ok(true)
    }

    /// The planes of the frame last read by [`Self::next_planes`].
    pub fn planes(&self) -> &[u8] {
        &self.planes
    }
}

/// Converts planar YUV (`chroma` layout) to interleaved RGB, `3 · width · height` bytes of
/// `out` (a frame the pipeline reads as YUV needs no conversion: see [`PixelFormat::Yuv`]).
/// Short planes or a short `out` are an error.
pub fn planes_to_rgb(
    planes: &[u8],
    width: usize,
    height: usize,
    chroma: Chroma,
    full_range: bool,
    out: &mut [u8],
) -> Result<(), hlac::HlacError> {
    let n = width
        .checked_mul(height)
        .filter(|n| n.checked_mul(3).is_some())
        .ok_or(hlac::HlacError::GeometryOverflow { width, height })?;
    if out.len() < 3 * n {
        return Err(hlac::HlacError::OutputLength {
            expected: 3 * n,
            got: out.len(),
        });
    }
    let Some(subsampling) = chroma.subsampling() else {
        let grey = GrayView::new(planes, width, height)?;
        let convert = if full_range {
            yuv_to_rgb_full
        } else {
            yuv_to_rgb
        };
        for (px, &y) in out.chunks_exact_mut(3).zip(&grey.data_packed()[..]) {
            px.copy_from_slice(&convert(y, 128, 128));
        }
        return Ok(());
    };
    let format = YuvFormat {
        subsampling,
        full_range,
    };
    YuvView::new(planes, width, height, format)?.to_rgb_slice(out)
}

impl<R: BufRead> FrameSource for Y4mReader<R> {
    fn next_into(&mut self, frame: &mut Frame) -> Result<bool, CameraError> {
        let h = &self.header;
        // Straight into the frame, as the stream lays it out: one copy a frame, and colour
        // is converted only where the pipeline samples it.
        let format = match h.chroma.subsampling() {
            None => PixelFormat::Grey,
            Some(subsampling) => PixelFormat::Yuv(YuvFormat {
                subsampling,
                full_range: h.full_range,
            }),
        };
        let (w, hh) = (h.width, h.height);
        let mut data = std::mem::take(&mut frame.data);
        data.resize(format.frame_len(w, hh), 0);
        let r = self.next_frame_into(&mut data);
        if matches!(r, Ok(true)) {
            frame.width = w;
            frame.height = hh;
            frame.format = format;
        } else {
            // Left unchanged at the end, as the trait says.
            data.resize(frame.format.frame_len(frame.width, frame.height), 0);
        }
        frame.data = data;
        r
    }

    fn frame_rate(&self) -> Option<f64> {
        self.header.fps()
    }
}

/// Writes frames as a Y4M stream: grey frames as `Cmono` (exact), colour frames as `C444`
/// (BT.601 studio range, within a level or two of the RGB). Every frame must have the first
/// frame's size and format.
pub struct Y4mWriter<W: Write> {
    out: W,
    rate: Option<(u32, u32)>,
    header: Option<Y4mHeader>,
    planes: Vec<u8>,
}

impl<W: Write> Y4mWriter<W> {
    /// A writer at `rate` frames a second (numerator, denominator), if known; the header is
    /// written with the first frame.
    pub fn new(out: W, rate: Option<(u32, u32)>) -> Self {
        Self {
            out,
            rate,
            header: None,
            planes: Vec::new(),
        }
    }

    /// A writer of raw planes with the given header, written now.
    pub fn with_header(mut out: W, header: Y4mHeader) -> std::io::Result<Self> {
        out.write_all(header.to_line().as_bytes())?;
        Ok(Self {
            out,
            rate: header.rate,
            header: Some(header),
            planes: Vec::new(),
        })
    }

    /// Writes one frame of planes exactly as given (Y, Cb, Cr in the header's layout).
    pub fn write_planes(&mut self, planes: &[u8]) -> std::io::Result<()> {
        let Some(h) = &self.header else {
            return Err(std::io::Error::other(
                "no header: use Y4mWriter::with_header",
            ));
        };
        if planes.len() != h.chroma.frame_len(h.width, h.height) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "{} bytes of planes for a {}x{} {:?} frame",
                    planes.len(),
                    h.width,
                    h.height,
                    h.chroma
                ),
            ));
        }
        self.out.write_all(b"FRAME\n")?;
        self.out.write_all(planes)
    }

    /// Writes one frame (the header first, with the first frame).
    pub fn write_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        let (chroma, full_range) = match frame.format {
            PixelFormat::Grey => (Chroma::Mono, false),
            PixelFormat::Rgb => (Chroma::C444, false),
            PixelFormat::Yuv(f) => (Chroma::of(f.subsampling), f.full_range),
        };
        let header = Y4mHeader {
            full_range,
            ..Y4mHeader::new(frame.width, frame.height, chroma, self.rate)
        };
        match &self.header {
            None => {
                if frame.width == 0 || frame.height == 0 {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::InvalidInput,
                        "an empty frame",
                    ));
                }
                self.out.write_all(header.to_line().as_bytes())?;
                self.header = Some(header);
            }
            Some(h) if *h != header => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!(
                        "a {}x{} {:?} frame in a {}x{} {:?} stream",
                        frame.width, frame.height, chroma, h.width, h.height, h.chroma
                    ),
                ));
            }
            Some(_) => {}
        }
        self.out.write_all(b"FRAME\n")?;
        if frame.data.len() != frame.format.frame_len(frame.width, frame.height) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "a {}x{} {:?} frame of {} bytes",
                    frame.width,
                    frame.height,
                    frame.format,
                    frame.data.len()
                ),
            ));
        }
        match frame.format {
            PixelFormat::Grey | PixelFormat::Yuv(_) => self.out.write_all(&frame.data),
            PixelFormat::Rgb => {
                let n = frame.width * frame.height;
                self.planes.resize(3 * n, 0);
                let (y, uv) = self.planes.split_at_mut(n);
                let (u, v) = uv.split_at_mut(n);
                for (i, px) in frame.data.chunks_exact(3).enumerate() {
                    let [yy, uu, vv] = rgb_to_yuv(px[0], px[1], px[2]);
                    (y[i], u[i], v[i]) = (yy, uu, vv);
                }
                self.out.write_all(&self.planes)
            }
        }
    }

    /// Flushes and returns the output.
    pub fn into_inner(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_parse_and_print() {
        let h = Y4mHeader::parse(b"YUV4MPEG2 W320 H240 F30000:1001 Ip A1:1 C420paldv XYSCSS=420")
            .unwrap();
        assert_eq!((h.width, h.height, h.chroma), (320, 240, Chroma::C420));
        assert!((h.fps().unwrap() - 29.97).abs() < 0.01);
        let back = Y4mHeader::parse(h.to_line().trim_end().as_bytes()).unwrap();
        assert_eq!(back, h);
        for bad in [
            &b"YUV4MPEG W3 H2"[..],
            b"YUV4MPEG2 H2",
            b"YUV4MPEG2 W0 H2",
            b"YUV4MPEG2 W3 H2 C420p10",
            b"YUV4MPEG2 W3 H2 Fx",
            b"YUV4MPEG2 W99999999 H2",
        ] {
            assert!(
                Y4mHeader::parse(bad).is_err(),
                "{}",
                String::from_utf8_lossy(bad)
            );
        }
        // No C tag: 4:2:0, as the format defines.
        assert_eq!(
            Y4mHeader::parse(b"YUV4MPEG2 W2 H2").unwrap().chroma,
            Chroma::C420
        );
    }

    #[test]
    fn a_header_field_starting_with_a_multibyte_character_is_an_error() {
        // Found by fuzzing: the tag was cut at byte 1, inside the character.
        let err = Y4mHeader::parse("YUV4MPEG2 W4 H2 é44".as_bytes()).unwrap_err();
        assert!(err.contains("unknown header field"), "{err}");
    }

    #[test]
    fn a_stream_without_newlines_is_refused_not_read_whole() {
        let junk = vec![b'Y'; 10 * MAX_LINE];
        let err = Y4mReader::new(&junk[..], "junk").err().unwrap().to_string();
        assert!(err.contains("junk") && err.contains("longer"), "{err}");
    }

    #[test]
    fn colour_planes_stay_planar_and_read_as_rgb() {
        // 2×2, 4:2:0: one chroma pair (pure red in BT.601 studio range) for all four.
        let stream = b"YUV4MPEG2 W2 H2 C420jpeg\nFRAME\n\x51\x51\x51\x51\x5a\xf0";
        let mut r = Y4mReader::new(&stream[..], "t").unwrap();
        let mut f = Frame::default();
        assert!(r.next_into(&mut f).unwrap());
        assert_eq!(f.format, PixelFormat::Yuv(YuvFormat::I420));
        assert_eq!(f.data, b"\x51\x51\x51\x51\x5a\xf0");
        let rgb = f.to_interleaved().unwrap();
        assert_eq!(rgb.format, PixelFormat::Rgb);
        for px in rgb.data.chunks(3) {
            assert!(px[0] > 250 && px[1] < 5 && px[2] < 5, "{px:?}");
        }
        let hlac::FrameView::Yuv(view) = f.view().unwrap() else {
            panic!("a YUV view");
        };
        assert_eq!(
            view.get(1, 1),
            Some([rgb.data[9], rgb.data[10], rgb.data[11]])
        );
        assert!(!r.next_into(&mut f).unwrap());
        assert_eq!(
            f.format,
            PixelFormat::Yuv(YuvFormat::I420),
            "unchanged at the end"
        );
    }

    #[test]
    fn yuv_frames_are_written_as_they_are_and_read_back() {
        let format = YuvFormat {
            subsampling: Subsampling::S422,
            full_range: true,
        };
        let frame = Frame {
            width: 3,
            height: 2,
            format: PixelFormat::Yuv(format),
            data: (0..format.frame_len(3, 2).unwrap())
                .map(|i| i as u8 * 9)
                .collect(),
        };
        let mut w = Y4mWriter::new(Vec::new(), None);
        w.write_frame(&frame).unwrap();
        let short = Frame {
            data: vec![0; 5],
            ..frame.clone()
        };
        assert!(w.write_frame(&short).is_err(), "a short frame is refused");
        let bytes = w.into_inner().unwrap();
        assert!(bytes.starts_with(b"YUV4MPEG2 W3 H2 Ip A1:1 C422 XCOLORRANGE=FULL\n"));
        let mut r = Y4mReader::new(&bytes[..], "t").unwrap();
        let mut back = Frame::default();
        assert!(r.next_into(&mut back).unwrap());
        assert_eq!(back, frame);
    }
}
