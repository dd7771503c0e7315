//! Video files (MP4, MKV, AVI, WebM, ...) through an `ffmpeg` child process:
//! `ffmpeg -i FILE -f yuv4mpegpipe -pix_fmt yuv420p -`, read by the Y4M reader. Nothing is
//! linked: without ffmpeg installed, opening says so.

use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::y4m::Y4mReader;
use crate::{CameraError, Frame, FrameSource};

/// Bytes of ffmpeg's error output kept for the message (its last lines say what failed).
const STDERR_KEPT: usize = 4096;

/// How long ffmpeg gets to exit after its output is closed before it is killed.
const EXIT_WAIT: Duration = Duration::from_secs(2);

/// Frames decoded by an `ffmpeg` child process.
pub struct FfmpegVideo {
    path: PathBuf,
    child: Child,
    reader: Option<Y4mReader<BufReader<ChildStdout>>>,
    stderr: Option<JoinHandle<String>>,
}

impl FfmpegVideo {
    /// Starts decoding `path` with the `ffmpeg` found on the `PATH`.
    pub fn open(path: &Path) -> Result<Self, CameraError> {
        Self::open_with(path, Path::new("ffmpeg"))
    }

    /// Starts decoding `path` with `program` (another ffmpeg build).
    pub fn open_with(path: &Path, program: &Path) -> Result<Self, CameraError> {
        let fail = |message: String| CameraError::Video {
            path: path.to_path_buf(),
            message,
        };
        if !path.is_file() {
            return Err(fail("no such file".into()));
        }
        let mut child = Command::new(program)
            .args(["-nostdin", "-hide_banner", "-loglevel", "error", "-i"])
            .arg(path)
            .args(["-f", "yuv4mpegpipe", "-pix_fmt", "yuv420p", "-"])
            // ffmpeg reads keys from stdin unless told not to; it must not take ours.
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::NotFound {
                    fail(format!(
                        "reading video files needs ffmpeg, and `{}` is not installed (install it, \
                         e.g. `apt-get install ffmpeg`, or give a Y4M file or pipe: \
                         `ffmpeg -i clip.mp4 -f yuv4mpegpipe - | copycat run --camera -`)",
                        program.display()
                    ))
                } else {
                    fail(format!("cannot start {}: {e}", program.display()))
                }
            })?;
        let stderr = child.stderr.take().map(|mut err| {
            // Drained on its own thread so a chatty ffmpeg never blocks on a full pipe.
            std::thread::spawn(move || {
                let mut all = Vec::new();
                let mut buf = [0u8; 1024];
                while let Ok(n) = err.read(&mut buf) {
                    if n == 0 {
                        break;
                    }
                    all.extend_from_slice(&buf[..n]);
                    if all.len() > 2 * STDERR_KEPT {
                        all.drain(..all.len() - STDERR_KEPT);
                    }
                }
                String::from_utf8_lossy(&all).trim().to_string()
            })
        });
        let stdout = child
            .stdout
            .take()
            .ok_or_else(|| fail("no output pipe".into()))?;
        let mut me = Self {
            path: path.to_path_buf(),
            child,
            reader: None,
            stderr,
        };
        match Y4mReader::new(
            BufReader::with_capacity(1 << 20, stdout),
            path.display().to_string(),
        ) {
            Ok(r) => me.reader = Some(r),
            Err(e) => {
                me.stop_within(EXIT_WAIT);
                return Err(me.failure(e));
            }
        }
        Ok(me)
    }

    /// The file being decoded.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Waits for ffmpeg; its own words when it failed.
    fn ffmpeg_failed(&mut self) -> Option<CameraError> {
        let status = self.child.wait().ok();
        let said = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        match status {
            Some(s) if !s.success() => Some(CameraError::Video {
                path: self.path.clone(),
                message: format!(
                    "ffmpeg failed ({s}){}{}",
                    if said.is_empty() { "" } else { ": " },
                    said.lines().last().unwrap_or("")
                ),
            }),
            _ => None,
        }
    }

    /// Waits up to `limit` for ffmpeg to exit, then kills it.
    fn stop_within(&mut self, limit: Duration) {
        let start = Instant::now();
        while start.elapsed() < limit {
            match self.child.try_wait() {
                Ok(Some(_)) | Err(_) => return,
                Ok(None) => std::thread::sleep(Duration::from_millis(10)),
            }
        }
        let _ = self.child.kill();
    }

    /// ffmpeg's failure when it failed, else `e`.
    fn failure(&mut self, e: CameraError) -> CameraError {
        self.ffmpeg_failed().unwrap_or(e)
    }
}

impl FrameSource for FfmpegVideo {
    fn next_into(&mut self, frame: &mut Frame) -> Result<bool, CameraError> {
        let Some(reader) = self.reader.as_mut() else {
            return Ok(false);
        };
        match reader.next_into(frame) {
            Ok(true) => Ok(true),
            Ok(false) => {
                self.reader = None;
                // A clean end of the pipe is the end only if ffmpeg says it succeeded.
                match self.ffmpeg_failed() {
                    Some(e) => Err(e),
                    None => Ok(false),
                }
            }
            Err(e) => {
                // Closing our end makes ffmpeg exit at its next write; its status then says
                // whether the stream broke because ffmpeg failed.
                self.reader = None;
                self.stop_within(EXIT_WAIT);
                Err(self.failure(e))
            }
        }
    }

    fn frame_rate(&self) -> Option<f64> {
        self.reader.as_ref().and_then(|r| r.header().fps())
    }
}

impl Drop for FfmpegVideo {
    fn drop(&mut self) {
        // Stopped before the end (a frame limit, Ctrl-C): ffmpeg must not outlive us.
        if self.reader.take().is_some() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
        if let Some(h) = self.stderr.take() {
            let _ = h.join();
        }
    }
}
