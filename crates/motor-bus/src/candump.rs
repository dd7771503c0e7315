//! can-utils `candump -L` log files: `(1700000000.123456) can0 001#FFFFFFFFFFFFFFFC`.
//!
//! The same format `canplayer` replays onto a real bus and python-can's `LogReader` reads.
//! Standard ids are written with 3 hex digits, extended ids with 8, error frames as
//! `CAN_ERR_FLAG | class` with 8 digits, remote frames as `123#R` (or `123#R4` with a length).

use std::fmt::Write as _;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use copycat_base::atomic::AtomicFile;

use crate::frame::{CAN_EFF_MAX, CAN_ERR_FLAG, CanFrame, FrameKind};
use crate::transport::{BusError, CanBus};

/// A log timestamp: seconds and microseconds since the Unix epoch (exact, no float).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Timestamp {
    /// Whole seconds.
    pub secs: u64,
    /// Microseconds, 0..1_000_000.
    pub micros: u32,
}

impl Timestamp {
    /// `base + offset`, to the microsecond.
    pub fn offset(base: Timestamp, offset: Duration) -> Self {
        let total = base.micros as u128 + offset.as_micros();
        Self {
            secs: base.secs + (total / 1_000_000) as u64,
            micros: (total % 1_000_000) as u32,
        }
    }

    /// The current wall-clock time.
    pub fn now() -> Self {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Self {
            secs: d.as_secs(),
            micros: d.subsec_micros(),
        }
    }
}

/// One line of a log.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogEntry {
    /// When.
    pub timestamp: Timestamp,
    /// Interface name.
    pub interface: String,
    /// The frame.
    pub frame: CanFrame,
}

/// A log could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// I/O error.
    #[error("{}: {source}", path.display())]
    Io {
        /// File.
        path: PathBuf,
        /// Error.
        source: std::io::Error,
    },
    /// A malformed line.
    #[error("{}:{line}: {message} in `{text}`", path.display())]
    Parse {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
        /// The line.
        text: String,
    },
}

/// Formats one log line (without the newline).
pub fn format_line(out: &mut String, ts: Timestamp, interface: &str, frame: &CanFrame) {
    let _ = write!(
        out,
        "({:010}.{:06}) {} {}",
        ts.secs, ts.micros, interface, frame
    );
}

/// Parses one log line.
pub fn parse_line(line: &str) -> Result<LogEntry, String> {
    let mut parts = line.split_ascii_whitespace();
    let ts = parts.next().ok_or("empty line")?;
    let iface = parts.next().ok_or("missing interface")?;
    let frame = parts.next().ok_or("missing frame")?;
    // candump -x appends a direction/flags field; anything beyond is ignored like canplayer does.
    let ts = ts
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .ok_or("timestamp must be `(secs.micros)`")?;
    let (s, us) = ts
        .split_once('.')
        .ok_or("timestamp must be `(secs.micros)`")?;
    let secs: u64 = s.parse().map_err(|_| format!("bad seconds `{s}`"))?;
    if us.len() != 6 {
        return Err(format!("timestamp needs 6 microsecond digits, got `{us}`"));
    }
    let micros: u32 = us.parse().map_err(|_| format!("bad microseconds `{us}`"))?;
    let (id, data) = frame.split_once('#').ok_or("frame must be `ID#DATA`")?;
    if data.starts_with('#') {
        return Err("CAN FD frames (`##`) are not supported".into());
    }
    let raw = u32::from_str_radix(id, 16).map_err(|_| format!("bad CAN id `{id}`"))?;
    let frame = if let Some(r) = data.strip_prefix('R').or_else(|| data.strip_prefix('r')) {
        let len = if r.is_empty() {
            0
        } else {
            r.parse::<u8>()
                .map_err(|_| format!("bad remote length `{r}`"))?
        };
        CanFrame::new_remote(raw & CAN_EFF_MAX, id.len() == 8, len).map_err(|e| e.to_string())?
    } else {
        let data = data.split('_').next().unwrap_or(data); // `_<len8_dlc>` suffix
        let clean: String = data.chars().filter(|c| *c != '.').collect();
        // Byte-position slicing below needs one byte per character.
        if let Some(c) = clean.chars().find(|c| !c.is_ascii_hexdigit()) {
            return Err(format!(
                "bad character `{c}` in data `{data}` (hex digits only)"
            ));
        }
        if clean.len() % 2 != 0 {
            return Err(format!("odd number of hex digits in `{data}`"));
        }
        let mut bytes = Vec::with_capacity(clean.len() / 2);
        for i in (0..clean.len()).step_by(2) {
            bytes.push(
                u8::from_str_radix(&clean[i..i + 2], 16)
                    .map_err(|_| format!("bad data byte `{}`", &clean[i..i + 2]))?,
            );
        }
        match id.len() {
            3 => CanFrame::new(raw, &bytes).map_err(|e| e.to_string())?,
            8 if raw & CAN_ERR_FLAG != 0 => {
                let mut d = [0u8; 8];
                if bytes.len() > 8 {
                    return Err("error frame with more than 8 bytes".into());
                }
                d[..bytes.len()].copy_from_slice(&bytes);
                CanFrame::new_error(raw & !CAN_ERR_FLAG, d)
            }
            8 => CanFrame::new_extended(raw, &bytes).map_err(|e| e.to_string())?,
            n => {
                return Err(format!(
                    "CAN id must have 3 (standard) or 8 (extended) hex digits, got {n}"
                ));
            }
        }
    };
    Ok(LogEntry {
        timestamp: Timestamp { secs, micros },
        interface: iface.to_string(),
        frame,
    })
}

/// Longest line of a candump log (a real one is under 60 bytes): a file without line
/// breaks is refused at this length, not read into one string.
pub const MAX_LINE: usize = 4096;

/// Reads a whole log file: a regular file of at most `copycat_base::files::MAX_CANDUMP_FILE`
/// bytes (a device or FIFO is refused before anything is read).
pub fn read_log(path: impl AsRef<Path>) -> Result<Vec<LogEntry>, LogError> {
    let path = path.as_ref();
    let io = |source| LogError::Io {
        path: path.to_path_buf(),
        source,
    };
    let (f, _) =
        copycat_base::open_bounded(path, copycat_base::files::MAX_CANDUMP_FILE).map_err(io)?;
    read_log_from(BufReader::new(f), path)
}

/// Reads a log from any reader; `path` is used in errors. Lines are at most [`MAX_LINE`]
/// bytes of UTF-8.
pub fn read_log_from(mut r: impl BufRead, path: &Path) -> Result<Vec<LogEntry>, LogError> {
    let mut out = Vec::new();
    let mut buf = Vec::new();
    for i in 0.. {
        buf.clear();
        let io = |source| LogError::Io {
            path: path.to_path_buf(),
            source,
        };
        let n = (&mut r)
            .take(MAX_LINE as u64 + 1)
            .read_until(b'\n', &mut buf)
            .map_err(io)?;
        if n == 0 {
            break;
        }
        if buf.last() == Some(&b'\n') {
            buf.pop();
            if buf.last() == Some(&b'\r') {
                buf.pop();
            }
        } else if n > MAX_LINE {
            return Err(LogError::Parse {
                path: path.to_path_buf(),
                line: i + 1,
                message: format!("a line of more than {MAX_LINE} bytes"),
                text: String::from_utf8_lossy(&buf[..80]).into_owned(),
            });
        }
        let line = std::str::from_utf8(&buf).map_err(|_| {
            io(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("line {} is not UTF-8", i + 1),
            ))
        })?;
        if line.trim().is_empty() {
            continue;
        }
        let e = parse_line(line).map_err(|message| LogError::Parse {
            path: path.to_path_buf(),
            line: i + 1,
            message,
            text: line.to_string(),
        })?;
        out.push(e);
    }
    Ok(out)
}

/// Writes a candump log. With [`CandumpWriter::create`] the file is written atomically
/// (copycat-base's [`AtomicFile`]: a temporary file beside it, synced and renamed into place
/// by [`CandumpWriter::finish`], or on drop, so a session cut short keeps its log), and a
/// reader never sees a half-written log under the final name.
pub struct CandumpWriter {
    out: Option<Sink>,
    interface: String,
    base: Timestamp,
    line: String,
}

/// Where the lines go.
enum Sink {
    File(AtomicFile),
    Other(BufWriter<Box<dyn Write + Send>>),
}

impl Sink {
    fn writer(&mut self) -> &mut dyn Write {
        match self {
            Sink::File(f) => f,
            Sink::Other(w) => w,
        }
    }
}

impl CandumpWriter {
    /// A log file at `path`, frames stamped `base + now`. The directory must exist.
    pub fn create(
        path: impl AsRef<Path>,
        interface: &str,
        base: Timestamp,
    ) -> Result<Self, LogError> {
        let path = path.as_ref();
        let f = AtomicFile::create(path).map_err(|source| LogError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self {
            out: Some(Sink::File(f)),
            interface: interface.into(),
            base,
            line: String::new(),
        })
    }

    /// A log written to any writer.
    pub fn new(w: impl Write + Send + 'static, interface: &str, base: Timestamp) -> Self {
        Self {
            out: Some(Sink::Other(BufWriter::new(Box::new(w)))),
            interface: interface.into(),
            base,
            line: String::new(),
        }
    }

    /// Appends one frame seen at `now` (time since the loop started).
    pub fn write(&mut self, now: Duration, frame: &CanFrame) -> std::io::Result<()> {
        self.line.clear();
        format_line(
            &mut self.line,
            Timestamp::offset(self.base, now),
            &self.interface,
            frame,
        );
        self.line.push('\n');
        match self.out.as_mut() {
            Some(sink) => sink.writer().write_all(self.line.as_bytes()),
            None => Err(std::io::Error::other("the log was already closed")),
        }
    }

    /// Flushes and moves the file into place.
    pub fn finish(mut self) -> Result<(), LogError> {
        self.close()
    }

    fn close(&mut self) -> Result<(), LogError> {
        match self.out.take() {
            Some(Sink::File(f)) => {
                let path = f.target().to_path_buf();
                f.commit().map_err(|source| LogError::Io { path, source })
            }
            Some(Sink::Other(mut w)) => w.flush().map_err(|source| LogError::Io {
                path: PathBuf::from("(log writer)"),
                source,
            }),
            None => Ok(()),
        }
    }
}

impl Drop for CandumpWriter {
    fn drop(&mut self) {
        if let Err(e) = self.close() {
            tracing::warn!("candump log not closed cleanly: {e}");
        }
    }
}

/// A bus wrapper that logs every frame sent and received, as candump on the same bus would.
pub struct LoggingBus<B> {
    inner: B,
    log: Option<CandumpWriter>,
    failed: bool,
}

impl<B: CanBus> LoggingBus<B> {
    /// Wraps `inner`, logging to `log`.
    pub fn new(inner: B, log: CandumpWriter) -> Self {
        Self {
            inner,
            log: Some(log),
            failed: false,
        }
    }

    /// The wrapped bus.
    pub fn inner(&self) -> &B {
        &self.inner
    }

    /// The wrapped bus, mutably.
    pub fn inner_mut(&mut self) -> &mut B {
        &mut self.inner
    }

    /// Closes the log (renaming it into place) and returns the bus.
    pub fn finish(mut self) -> Result<B, LogError> {
        if let Some(l) = self.log.take() {
            l.finish()?;
        }
        Ok(self.inner)
    }

    fn record(&mut self, now: Duration, f: &CanFrame) {
        if let Some(l) = &mut self.log {
            if let Err(e) = l.write(now, f) {
                if !self.failed {
                    tracing::warn!("candump log write failed, logging stops: {e}");
                    self.failed = true;
                }
            }
        }
    }
}

impl<B: CanBus> CanBus for LoggingBus<B> {
    fn send(&mut self, now: Duration, frame: &CanFrame) -> Result<(), BusError> {
        self.inner.send(now, frame)?;
        self.record(now, frame);
        Ok(())
    }

    fn try_recv(&mut self, now: Duration) -> Result<Option<CanFrame>, BusError> {
        let f = self.inner.try_recv(now)?;
        if let Some(f) = &f {
            self.record(now, f);
        }
        Ok(f)
    }
}

/// Whether a frame is an error frame (convenience for log consumers).
pub fn is_error(f: &CanFrame) -> bool {
    f.kind() == FrameKind::Error
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::error_class;

    #[test]
    fn parses_the_documented_example() {
        let e = parse_line("(1700000000.123456) can0 001#FFFFFFFFFFFFFFFC").unwrap();
        assert_eq!(
            e.timestamp,
            Timestamp {
                secs: 1_700_000_000,
                micros: 123_456
            }
        );
        assert_eq!(e.interface, "can0");
        assert_eq!(
            e.frame,
            CanFrame::new(1, &crate::protocol::mit::ENTER_MOTOR_MODE).unwrap()
        );
        let mut s = String::new();
        format_line(&mut s, e.timestamp, &e.interface, &e.frame);
        assert_eq!(s, "(1700000000.123456) can0 001#FFFFFFFFFFFFFFFC");
    }

    #[test]
    fn all_frame_kinds_round_trip() {
        let frames = [
            CanFrame::new(0x080, &[]).unwrap(),
            CanFrame::new_extended(0x1ABC_DEF0, &[1, 2, 3]).unwrap(),
            CanFrame::new_remote(0x123, false, 0).unwrap(),
            CanFrame::new_remote(0x123, false, 6).unwrap(),
            CanFrame::new_error(
                error_class::BUS_OFF | error_class::CONTROLLER,
                [0, 4, 0, 0, 0, 0, 0, 0],
            ),
        ];
        for f in frames {
            let mut s = String::new();
            format_line(&mut s, Timestamp { secs: 5, micros: 7 }, "vcan0", &f);
            assert_eq!(parse_line(&s).unwrap().frame, f, "{s}");
        }
    }

    #[test]
    fn bad_lines_are_errors_with_line_numbers() {
        let text = "(1.000000) can0 001#00\n(1.000001) can0 0012#00\n";
        let e = read_log_from(text.as_bytes(), Path::new("x.log"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.log:2:"), "{e}");
        for bad in [
            "1.000000 can0 001#00",
            "(1.0) can0 001#00",
            "(1.000000) can0 001",
            "(1.000000) can0 001#0",
            "(1.000000) can0 001##100",
            "(1.000000) can0 800#00",
            "(1.000000) can0 001#0011223344556677889",
            "(1700000000.000000) can0 123#aé0",
            "(1.000000) can0 001#0é",
            "(1.000000) can0 001#+1",
        ] {
            assert!(parse_line(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn timestamps_add_exactly() {
        let t = Timestamp::offset(
            Timestamp {
                secs: 10,
                micros: 999_999,
            },
            Duration::from_micros(2),
        );
        assert_eq!(
            t,
            Timestamp {
                secs: 11,
                micros: 1
            }
        );
    }

    proptest::proptest! {
        #[test]
        fn log_round_trip(frames in proptest::collection::vec((0u32..0x800, proptest::collection::vec(0u8.., 0..=8), 0u64..5_000_000), 1..50)) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("s.log");
            let base = Timestamp { secs: 1_700_000_000, micros: 0 };
            let mut w = CandumpWriter::create(&path, "can0", base).unwrap();
            let mut want = Vec::new();
            for (id, data, us) in &frames {
                let f = CanFrame::new(*id, data).unwrap();
                let now = Duration::from_micros(*us);
                w.write(now, &f).unwrap();
                want.push((Timestamp::offset(base, now), f));
            }
            proptest::prop_assert!(!path.exists(), "only the .partial file exists before finish");
            w.finish().unwrap();
            let got: Vec<_> = read_log(&path).unwrap().into_iter().map(|e| (e.timestamp, e.frame)).collect();
            proptest::prop_assert_eq!(got, want);
        }

        /// Any text, valid or not: an entry or an error, never a panic.
        #[test]
        fn any_line_parses_or_errs(data in "\\PC{0,24}", id in "[0-9a-fA-Fé]{0,9}") {
            let _ = parse_line(&format!("(1700000000.000000) can0 {id}#{data}"));
            let _ = parse_line(&data);
        }
    }
}
