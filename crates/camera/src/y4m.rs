//! YUV4MPEG2 (`.y4m`) streams: what `ffmpeg -f yuv4mpegpipe` writes and most video tools
//! read. A stream is one header line (`YUV4MPEG2 W320 H240 F30:1 C420jpeg ...`), then per
//! frame a `FRAME` line and the planes (Y, then Cb and Cr unless mono), 8 bits a sample.
//!
//! Read: `Cmono` gives grey frames, byte for byte; `C420jpeg`, `C420paldv`, `C420mpeg2`,
//! `C420` (one chroma sample per 2×2 pixels, the siting ignored), `C422` and `C444` give RGB
//! frames (BT.601, studio range unless the header says `XCOLORRANGE=FULL`). Written: grey
//! frames as `Cmono`, colour frames as `C444` (no chroma subsampling, so thin coloured
//! lines in annotated frames survive).

use std::io::{BufRead, Write};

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

/// Converts planar YUV (`chroma` layout) to interleaved RGB, `3 · width · height` bytes.
pub fn planes_to_rgb(
    planes: &[u8],
    width: usize,
    height: usize,
    chroma: Chroma,
    full_range: bool,
    out: &mut [u8],
) {
    #[cfg(target_arch = "x86_64")]
    if copycat_base::CpuFeatures::get().avx2 {
        // SAFETY: the CPU has AVX2 (the project's one run-time check).
        unsafe { planes_to_rgb_avx2(planes, width, height, chroma, full_range, out) };
        return;
    }
    planes_to_rgb_portable(planes, width, height, chroma, full_range, out)
}

/// The same code compiled for AVX2: the baseline x86-64 target has no 32-bit vector
/// multiply (SSE4.1's `pmulld`), so without it the conversion stays scalar, ≈ 6× slower.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn planes_to_rgb_avx2(
    planes: &[u8],
    width: usize,
    height: usize,
    chroma: Chroma,
    full_range: bool,
    out: &mut [u8],
) {
    planes_to_rgb_portable(planes, width, height, chroma, full_range, out)
}

/// The conversion for any CPU (and the reference the AVX2 build is tested against).
#[inline(always)]
fn planes_to_rgb_portable(
    planes: &[u8],
    width: usize,
    height: usize,
    chroma: Chroma,
    full_range: bool,
    out: &mut [u8],
) {
    if full_range {
        planes_to_rgb_with::<true>(planes, width, height, chroma, out)
    } else {
        planes_to_rgb_with::<false>(planes, width, height, chroma, out)
    }
}

/// BT.601 in 8-bit fixed point (×256): studio range (Y 16–235) or full range.
#[inline(always)]
fn convert<const FULL: bool>(y: u8, u: u8, v: u8) -> [u8; 3] {
    if FULL {
        yuv_to_rgb_full(y, u, v)
    } else {
        yuv_to_rgb(y, u, v)
    }
}

/// The luma's share of R, G and B (×256), as [`yuv_to_rgb`] / [`yuv_to_rgb_full`] compute it.
#[inline(always)]
fn luma_term<const FULL: bool>(y: u8) -> i32 {
    if FULL {
        256 * i32::from(y)
    } else {
        298 * (i32::from(y) - 16)
    }
}

/// The chroma's shares of R, G and B (×256).
#[inline(always)]
fn chroma_terms<const FULL: bool>(u: u8, v: u8) -> [i32; 3] {
    let (d, e) = (i32::from(u) - 128, i32::from(v) - 128);
    if FULL {
        [359 * e, -88 * d - 183 * e, 454 * d]
    } else {
        [409 * e, -100 * d - 208 * e, 516 * d]
    }
}

#[inline(always)]
fn clip(x: i32) -> u8 {
    ((x + 128) >> 8).clamp(0, 255) as u8
}

#[inline(always)]
fn planes_to_rgb_with<const FULL: bool>(
    planes: &[u8],
    width: usize,
    height: usize,
    chroma: Chroma,
    out: &mut [u8],
) {
    let (cw, ch) = chroma.plane_size(width, height);
    let (y_plane, rest) = planes.split_at(width * height);
    let (u_plane, v_plane) = rest.split_at(cw * ch);
    for (row, out_row) in out.chunks_exact_mut(3 * width).enumerate().take(height) {
        let ys = &y_plane[row * width..][..width];
        match chroma {
            Chroma::Mono => {
                for (px, &y) in out_row.chunks_exact_mut(3).zip(ys) {
                    px.copy_from_slice(&convert::<FULL>(y, 128, 128));
                }
            }
            Chroma::C444 => {
                let us = &u_plane[row * cw..][..cw];
                let vs = &v_plane[row * cw..][..cw];
                for (((px, &y), &u), &v) in out_row.chunks_exact_mut(3).zip(ys).zip(us).zip(vs) {
                    px.copy_from_slice(&convert::<FULL>(y, u, v));
                }
            }
            Chroma::C420 | Chroma::C422 => {
                let crow = if chroma == Chroma::C420 { row / 2 } else { row };
                let us = &u_plane[crow * cw..][..cw];
                let vs = &v_plane[crow * cw..][..cw];
                // Two pixels share one chroma pair: its three terms are computed once.
                let pairs = width / 2;
                let (y_pairs, out_pairs) = (&ys[..2 * pairs], &mut out_row[..6 * pairs]);
                for (i, px) in out_pairs.chunks_exact_mut(6).enumerate() {
                    let [r, g, b] = chroma_terms::<FULL>(us[i], vs[i]);
                    let c0 = luma_term::<FULL>(y_pairs[2 * i]);
                    let c1 = luma_term::<FULL>(y_pairs[2 * i + 1]);
                    px[0] = clip(c0 + r);
                    px[1] = clip(c0 + g);
                    px[2] = clip(c0 + b);
                    px[3] = clip(c1 + r);
                    px[4] = clip(c1 + g);
                    px[5] = clip(c1 + b);
                }
                if width % 2 == 1 {
                    out_row[3 * (width - 1)..].copy_from_slice(&convert::<FULL>(
                        ys[width - 1],
                        us[pairs],
                        vs[pairs],
                    ));
                }
            }
        }
    }
}

impl<R: BufRead> FrameSource for Y4mReader<R> {
    fn next_into(&mut self, frame: &mut Frame) -> Result<bool, CameraError> {
        let (w, hh) = (self.header.width, self.header.height);
        if self.header.chroma == Chroma::Mono {
            // Straight into the frame: a grey stream is copied once.
            let mut data = std::mem::take(&mut frame.data);
            data.resize(w * hh, 0);
            let r = self.next_frame_into(&mut data);
            let done = matches!(r, Ok(true));
            if done {
                frame.width = w;
                frame.height = hh;
                frame.format = PixelFormat::Grey;
            } else {
                // Left unchanged at the end, as the trait says.
                data.resize(
                    frame.width * frame.height * frame.format.bytes_per_pixel(),
                    0,
                );
            }
            frame.data = data;
            return r;
        }
        if !self.next_planes()? {
            return Ok(false);
        }
        let h = &self.header;
        {
            frame.resize(h.width, h.height, PixelFormat::Rgb);
            planes_to_rgb(
                &self.planes,
                h.width,
                h.height,
                h.chroma,
                h.full_range,
                &mut frame.data,
            );
        }
        Ok(true)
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
        let chroma = match frame.format {
            PixelFormat::Grey => Chroma::Mono,
            PixelFormat::Rgb => Chroma::C444,
        };
        let header = Y4mHeader::new(frame.width, frame.height, chroma, self.rate);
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
        match frame.format {
            PixelFormat::Grey => self.out.write_all(&frame.data),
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
    fn the_dispatched_conversion_equals_the_portable_one() {
        let (w, h) = (37, 9);
        for chroma in [Chroma::C420, Chroma::C422, Chroma::C444, Chroma::Mono] {
            for full in [false, true] {
                let planes: Vec<u8> = (0..chroma.frame_len(w, h))
                    .map(|i| (i * 97 % 256) as u8)
                    .collect();
                let (mut a, mut b) = (vec![0; 3 * w * h], vec![0; 3 * w * h]);
                planes_to_rgb(&planes, w, h, chroma, full, &mut a);
                planes_to_rgb_portable(&planes, w, h, chroma, full, &mut b);
                assert_eq!(a, b, "{chroma:?} full {full}");
            }
        }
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
    fn colour_planes_become_rgb() {
        // 2×2, 4:2:0: one chroma pair (pure red in BT.601 studio range) for all four.
        let stream = b"YUV4MPEG2 W2 H2 C420jpeg\nFRAME\n\x51\x51\x51\x51\x5a\xf0";
        let mut r = Y4mReader::new(&stream[..], "t").unwrap();
        let mut f = Frame::default();
        assert!(r.next_into(&mut f).unwrap());
        assert_eq!(f.format, PixelFormat::Rgb);
        for px in f.data.chunks(3) {
            assert!(px[0] > 250 && px[1] < 5 && px[2] < 5, "{px:?}");
        }
        assert!(!r.next_into(&mut f).unwrap());
    }
}
