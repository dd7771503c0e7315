//! `copycat run`: the live loop. Frames from any source (a V4L2 camera, a video file through
//! ffmpeg, a Y4M file or pipe, raw frames, images) go through the one `Estimator`; the
//! angles drive the robot hand on a SocketCAN bus, the simulated bus, or the simulated bus
//! logged to a candump file. The end of the stream, a stream error, any other error, a
//! panic and Ctrl-C all disable the motors (the controller's guard, or its loop thread's).
//!
//! Two clocks: in real time (`--realtime`, a camera, or a real bus) the robot's control
//! loop runs on its own thread at its rate on the wall clock, and the frames are paced at
//! the source's rate; otherwise every frame is one control step on a simulated clock at the
//! robot's rate, as fast as the machine goes, so a run is reproducible.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use camera::{Frame, FrameSource, SourceKind, SourceOptions, Y4mWriter};
use copycat_base::atomic::AtomicFile;
use copycat_eval::overlay::{Caption, Overlay};
use estimator::{Estimator, Summary};
use hand_db::Database;
use motor_bus::candump::{CandumpWriter, LoggingBus, Timestamp};
use motor_bus::{CanBus, ControlError, Controller, ControllerGuard, LoopHandle, RobotHand, SimBus};

use crate::commands::{DEFAULT_DB, DEFAULT_ROBOT, RunArgs};
use crate::config::{FilterSection, RunConfig};
use crate::link;
use crate::record::{RecordFormat, Recorder, Row};
use crate::table::state_name;

/// The default camera.
const DEFAULT_CAMERA: &str = "/dev/video0";
/// How often the live status line is redrawn on a terminal.
const STATUS_EVERY: Duration = Duration::from_millis(250);
/// How often a status line is printed when stderr is not a terminal.
const STATUS_LINE_EVERY: Duration = Duration::from_secs(2);

/// The bus a run drives.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BusSpec {
    /// A SocketCAN interface.
    SocketCan(String),
    /// The simulated bus with the robot's simulated motors.
    Sim,
    /// The simulated bus, every frame logged to this file (candump -L).
    Log(PathBuf),
}

impl BusSpec {
    /// `socketcan:IFACE`, `sim`, `log:FILE`, or a bare interface name (`can0`).
    pub fn parse(s: &str) -> Result<Self> {
        Ok(match s.split_once(':') {
            None if s == "sim" => BusSpec::Sim,
            None if !s.is_empty() => BusSpec::SocketCan(s.to_string()),
            Some(("socketcan", iface)) if !iface.is_empty() => {
                BusSpec::SocketCan(iface.to_string())
            }
            Some(("log", file)) if !file.is_empty() => BusSpec::Log(PathBuf::from(file)),
            _ => anyhow::bail!("--bus {s}: use socketcan:IFACE, sim or log:FILE"),
        })
    }
}

/// Everything a run needs, from the command line over the config file over the defaults.
struct Settings {
    db: PathBuf,
    source: SourceOptions,
    mirror: bool,
    bus: Option<BusSpec>,
    robot: PathBuf,
    log: Option<PathBuf>,
    frames: Option<u64>,
    realtime: bool,
    record: Option<(PathBuf, RecordFormat)>,
    overlay: Option<PathBuf>,
    quiet: bool,
    filter: FilterSection,
    axial_scales: Option<Vec<f32>>,
}

impl Settings {
    fn resolve(args: &RunArgs) -> Result<Self> {
        let file = match &args.config {
            Some(path) => RunConfig::load(path)?,
            None => RunConfig::default(),
        };
        let c = file.camera;
        let mut source = SourceOptions::new(
            args.camera
                .clone()
                .or(c.source)
                .unwrap_or_else(|| DEFAULT_CAMERA.to_string()),
        );
        if let Some(kind) = args.camera_kind.clone().or(c.kind) {
            source.kind = kind.parse::<SourceKind>()?;
        }
        if let Some(size) = args.size.clone().or(c.size) {
            source.size = Some(camera::parse_size(&size)?);
        }
        source.fps = args.fps.or(c.fps);
        if let Some(f) = source.fps {
            if !(f.is_finite() && f > 0.0 && f <= 10_000.0) {
                anyhow::bail!("frame rate {f}: use a number of frames a second in (0, 10000]");
            }
        }
        source.pixel_format = args.pixel_format.clone().or(c.pixel_format);
        let bus = args
            .bus
            .clone()
            .or(file.bus.spec)
            .map(|s| BusSpec::parse(&s))
            .transpose()?;
        let r = file.run;
        let record = match args.record.clone().or(r.record) {
            Some(path) => {
                let format = RecordFormat::choose(
                    &path,
                    args.record_format.as_deref().or(r.record_format.as_deref()),
                )?;
                Some((path, format))
            }
            None => None,
        };
        Ok(Self {
            db: args
                .db
                .clone()
                .or(file.database.file)
                .unwrap_or_else(|| PathBuf::from(DEFAULT_DB)),
            source,
            mirror: args.mirror || c.mirror.unwrap_or(false),
            bus,
            robot: args
                .robot
                .clone()
                .or(file.robot.file)
                .unwrap_or_else(|| PathBuf::from(DEFAULT_ROBOT)),
            log: args.log.clone().or(file.bus.log),
            frames: args.frames.or(r.frames),
            realtime: args.realtime || r.realtime.unwrap_or(false),
            record,
            overlay: args.overlay.clone().or(r.overlay),
            quiet: args.quiet || r.quiet.unwrap_or(false),
            filter: file.filter,
            axial_scales: args.axial_scales.clone().or(file.database.axial_scales),
        })
    }
}

/// Where annotated frames go.
enum OverlayOut {
    /// One Y4M file.
    Y4m(Y4mWriter<AtomicFile>),
    /// A directory of `frame-NNNNNN.png`.
    Pngs(PathBuf),
}

impl OverlayOut {
    /// A `.y4m` path is a file (its directory must exist); anything else a directory,
    /// created if missing (not its parents).
    fn create(path: &Path, fps: Option<f64>) -> Result<Self> {
        let is_y4m = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("y4m"));
        if is_y4m {
            let out = AtomicFile::create(path)
                .with_context(|| format!("creating overlay {}", path.display()))?;
            // The Y4M rate as a fraction: a whole rate exactly, else in thousandths.
            let rate = fps.map(|f| {
                if f.fract() == 0.0 {
                    (f as u32, 1)
                } else {
                    ((f * 1000.0).round() as u32, 1000)
                }
            });
            return Ok(OverlayOut::Y4m(Y4mWriter::new(out, rate)));
        }
        if !path.is_dir() {
            std::fs::create_dir(path).with_context(|| {
                format!(
                    "creating overlay directory {} (its parent must exist)",
                    path.display()
                )
            })?;
        }
        Ok(OverlayOut::Pngs(path.to_path_buf()))
    }

    fn write(&mut self, frame_no: u64, img: &image::RgbImage) -> Result<()> {
        match self {
            OverlayOut::Y4m(w) => {
                let frame = Frame {
                    width: img.width() as usize,
                    height: img.height() as usize,
                    format: camera::PixelFormat::Rgb,
                    data: img.as_raw().clone(),
                };
                w.write_frame(&frame).context("writing the overlay Y4M")
            }
            OverlayOut::Pngs(dir) => {
                let path = dir.join(format!("frame-{frame_no:06}.png"));
                let mut png = Vec::new();
                img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)?;
                copycat_base::write_atomic(&path, &png)
                    .with_context(|| format!("writing {}", path.display()))
            }
        }
    }

    fn finish(self) -> Result<()> {
        match self {
            OverlayOut::Y4m(w) => {
                let file = w.into_inner().context("writing the overlay Y4M")?;
                let target = file.target().to_path_buf();
                file.commit()
                    .with_context(|| format!("writing {}", target.display()))
            }
            OverlayOut::Pngs(_) => Ok(()),
        }
    }
}

/// The per-frame side of a run: source, estimator, record, overlay, status.
struct Live {
    db: Database,
    estimator: Estimator,
    source: Box<dyn FrameSource>,
    settings: Settings,
    recorder: Option<Recorder>,
    overlay: Option<(Overlay, OverlayOut)>,
    shutdown: Arc<AtomicBool>,
    /// Real time: paced frames, the control loop on its own thread.
    realtime: bool,
}

/// How the frames ended.
enum Ending {
    /// The stream ended (or `--frames` was reached).
    Done,
    /// Ctrl-C.
    Interrupted,
    /// The stream broke: truncated, corrupt, unplugged.
    StreamError(camera::CameraError),
}

/// What the loop hands the robot: one step per frame on a simulated clock, or a loop of
/// its own on the wall clock.
enum Drive<B: CanBus + 'static> {
    Stepped {
        // Boxed: the controller is large, the handle small.
        guard: Box<ControllerGuard<B>>,
        steps: u32,
    },
    Spawned(LoopHandle<B>),
}

impl<B: CanBus + Send + 'static> Drive<B> {
    /// Hands over one frame's estimate; `Ok(false)` when the controller stopped on Ctrl-C.
    fn feed(&mut self, hand: &motor_bus::HandEstimate) -> Result<bool> {
        match self {
            Drive::Stepped { guard, steps } => {
                let now = guard.hand().period() * *steps;
                *steps += 1;
                match guard.step(now, Some(hand)) {
                    Ok(_) => Ok(true),
                    Err(ControlError::Interrupted) => Ok(false),
                    Err(e) => Err(e.into()),
                }
            }
            Drive::Spawned(h) => {
                if h.is_finished() {
                    return Ok(false);
                }
                h.submit(*hand);
                Ok(true)
            }
        }
    }

    /// Disables the motors and returns the bus.
    fn finish(self) -> Result<B> {
        match self {
            Drive::Stepped { mut guard, steps } => {
                let now = guard.hand().period() * steps + Duration::from_millis(1);
                guard.shutdown(now)?;
                Ok((*guard).into_inner().into_bus())
            }
            Drive::Spawned(h) => match h.stop() {
                Ok(c) => Ok(c.into_bus()),
                // Stopped by Ctrl-C already: its own step disabled the motors.
                Err(ControlError::Interrupted) => {
                    anyhow::bail!("the control loop was interrupted; motors disabled")
                }
                Err(e) => Err(e.into()),
            },
        }
    }
}

/// Runs `copycat run`.
pub fn run(args: &RunArgs) -> Result<()> {
    let settings = Settings::resolve(args)?;
    let db = Database::load(&settings.db).with_context(|| {
        format!(
            "loading {} (build one with `copycat db build` or run `copycat demo`)",
            settings.db.display()
        )
    })?;
    let mut robot = RobotHand::load(&settings.robot)?;
    let f = &settings.filter;
    robot.filter.enabled = f.enabled.unwrap_or(robot.filter.enabled);
    robot.filter.min_cutoff_hz = f.min_cutoff_hz.unwrap_or(robot.filter.min_cutoff_hz);
    robot.filter.beta = f.beta.unwrap_or(robot.filter.beta);
    robot.filter.d_cutoff_hz = f.d_cutoff_hz.unwrap_or(robot.filter.d_cutoff_hz);
    for (name, v) in [
        ("min_cutoff_hz", robot.filter.min_cutoff_hz),
        ("beta", robot.filter.beta),
        ("d_cutoff_hz", robot.filter.d_cutoff_hz),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            anyhow::bail!("[filter] {name} = {v}: must be a finite number ≥ 0");
        }
    }
    let mut tracker = tracker::TrackerConfig::default();
    if let Some(s) = settings.filter.smoothing {
        tracker.smoothing = s;
    }
    let mut estimator = db
        .estimator(tracker)
        .context("the [filter] smoothing or the database")?;
    if let Some(a) = &settings.axial_scales {
        estimator
            .set_axial_scales(a)
            .context("[database] axial_scales (or --axial-scales)")?;
    }
    let bus = settings
        .bus
        .clone()
        .unwrap_or_else(|| BusSpec::SocketCan(robot.bus.interface.clone()));
    if let BusSpec::SocketCan(iface) = &bus {
        robot.bus.interface = iface.clone();
    }
    // Output files first: a bad path fails before any motor moves.
    let recorder = settings
        .record
        .as_ref()
        .map(|(path, format)| Recorder::create(path, *format))
        .transpose()?;
    let source = settings
        .source
        .open()
        .with_context(|| format!("opening the camera {}", settings.source.input))?;
    let overlay = match &settings.overlay {
        Some(path) => Some((
            Overlay::new(&db)?,
            OverlayOut::create(path, source.frame_rate().or(settings.source.fps))?,
        )),
        None => None,
    };
    let realtime = settings.realtime || source.is_live() || matches!(bus, BusSpec::SocketCan(_));
    let mut live = Live {
        db,
        estimator,
        source,
        settings,
        recorder,
        overlay,
        shutdown: link::ctrl_c_flag()?,
        realtime,
    };
    let log = live.settings.log.clone();
    match bus {
        BusSpec::Sim => with_log(&mut live, robot, sim_bus, log.as_deref()),
        BusSpec::Log(path) => {
            if log.is_some() {
                anyhow::bail!("--bus log:FILE already logs the traffic; drop --log");
            }
            with_log(&mut live, robot, sim_bus, Some(&path))
        }
        BusSpec::SocketCan(iface) => {
            let bus = open_socketcan(&iface)?;
            with_log(&mut live, robot, move |_| bus, log.as_deref())
        }
    }
}

/// The simulated bus with the hand's simulated motors, starting where the hand's zero is.
fn sim_bus(hand: &RobotHand) -> SimBus {
    SimBus::for_hand(hand, 0.0)
}

/// Runs on `make(&robot)`'s bus, logged to `log` when given.
fn with_log<B: CanBus + Send + 'static>(
    live: &mut Live,
    robot: RobotHand,
    make: impl FnOnce(&RobotHand) -> B,
    log: Option<&Path>,
) -> Result<()> {
    let bus = make(&robot);
    match log {
        Some(path) => {
            let writer = CandumpWriter::create(path, &robot.bus.interface, Timestamp::now())
                .with_context(|| format!("creating {}", path.display()))?;
            let (bus, result) = drive(live, robot, LoggingBus::new(bus, writer))?;
            bus.finish()
                .with_context(|| format!("writing {}", path.display()))?;
            result
        }
        None => drive(live, robot, bus).and_then(|(_, result)| result),
    }
}

/// The loop: frames until the stream ends, `--frames`, Ctrl-C or an error; then the motors
/// are disabled and the files closed. Returns the bus and the run's verdict (a broken
/// stream is an error, reported after the motors are off and the files are saved).
fn drive<B: CanBus + Send + 'static>(
    live: &mut Live,
    robot: RobotHand,
    bus: B,
) -> Result<(B, Result<()>)> {
    let fps = live.source.frame_rate().or(live.settings.source.fps);
    let pace = live.realtime && !live.source.is_live();
    if pace && fps.is_none() {
        anyhow::bail!(
            "--realtime: {} states no frame rate; give one with --fps",
            live.settings.source.input
        );
    }
    let mut controller = Controller::new(robot, bus);
    controller.watch_shutdown(live.shutdown.clone());
    let mut drive = if live.realtime {
        Drive::Spawned(controller.spawn())
    } else {
        Drive::Stepped {
            guard: Box::new(controller.guard()),
            steps: 0,
        }
    };
    let mut status = Status::new(live.settings.quiet);
    let start = Instant::now();
    let mut frame = Frame::default();
    let mut latencies = Vec::new();
    let mut n = 0u64;
    let ending = loop {
        if live.shutdown.load(Ordering::SeqCst) {
            break Ending::Interrupted;
        }
        if live.settings.frames.is_some_and(|max| n >= max) {
            break Ending::Done;
        }
        match live.source.next_into(&mut frame) {
            Ok(true) => {}
            Ok(false) => break Ending::Done,
            Err(e) => break Ending::StreamError(e),
        }
        if pace {
            if let Some(fps) = fps {
                let due = start + Duration::from_secs_f64(n as f64 / fps);
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
            }
        }
        let t0 = Instant::now();
        if live.settings.mirror {
            frame.mirror();
        }
        let estimate = live
            .estimator
            .estimate(frame.view()?)
            .with_context(|| format!("estimating frame {n}"))?;
        let hand = copycat_eval::to_robot(&estimate);
        if !drive.feed(&hand)? {
            break Ending::Interrupted;
        }
        let latency = t0.elapsed();
        latencies.push(latency.as_secs_f64() * 1e6);
        let time_s = start.elapsed().as_secs_f64();
        if let Some(r) = live.recorder.as_mut() {
            r.write(&Row {
                frame: n,
                time_s,
                source_time_s: fps.map(|f| n as f64 / f),
                estimate: &estimate,
            })?;
        }
        if let Some((overlay, out)) = live.overlay.as_mut() {
            let caption = Caption {
                frame: n,
                state: state_name(estimate.state).replace('_', " "),
            };
            let img = overlay.annotate(&live.db, &frame, &live.estimator, &estimate, &caption)?;
            out.write(n, &img)?;
        }
        status.frame(n, latency, &estimate);
        n += 1;
    };
    let bus = drive.finish();
    status.end();
    // The files are saved however the frames ended.
    if let Some(r) = live.recorder.take() {
        r.finish()?;
    }
    if let Some((_, out)) = live.overlay.take() {
        out.finish()?;
    }
    let bus = bus?;
    let elapsed = start.elapsed().as_secs_f64();
    let lat = Summary::of(latencies);
    let mut say = format!(
        "{n} frames in {elapsed:.1} s ({:.1} fps); latency frame → motors p50 {:.2} ms, p99 {:.2} ms; motors disabled",
        n as f64 / elapsed.max(1e-9),
        lat.p50 / 1e3,
        lat.p99 / 1e3
    );
    if let Some((path, _)) = &live.settings.record {
        say += &format!("; record {}", path.display());
    }
    if let Some(path) = &live.settings.overlay {
        say += &format!("; overlay {}", path.display());
    }
    let result = match ending {
        Ending::Done => {
            eprint_quiet(&say);
            Ok(())
        }
        Ending::Interrupted => {
            eprint_quiet(&format!("interrupted: {say}"));
            Ok(())
        }
        Ending::StreamError(e) => {
            eprint_quiet(&say);
            Err(anyhow::Error::new(e).context(format!(
                "the stream broke after {n} good frames (motors disabled)"
            )))
        }
    };
    Ok((bus, result))
}

/// Prints a line on stderr; a closed stderr is no reason to fail.
fn eprint_quiet(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// The one-line live status: fps, latency, confidence, tracking state.
struct Status {
    quiet: bool,
    terminal: bool,
    last: Instant,
    window_start: Instant,
    window_frames: u32,
    fps: f64,
    drawn: bool,
}

impl Status {
    fn new(quiet: bool) -> Self {
        let now = Instant::now();
        Self {
            quiet,
            terminal: std::io::stderr().is_terminal(),
            last: now,
            window_start: now,
            window_frames: 0,
            fps: 0.0,
            drawn: false,
        }
    }

    fn frame(&mut self, n: u64, latency: Duration, e: &estimator::FrameEstimate) {
        self.window_frames += 1;
        let now = Instant::now();
        let span = now - self.window_start;
        if span >= Duration::from_millis(500) {
            self.fps = f64::from(self.window_frames) / span.as_secs_f64();
            self.window_start = now;
            self.window_frames = 0;
        }
        let every = if self.terminal {
            STATUS_EVERY
        } else {
            STATUS_LINE_EVERY
        };
        if self.quiet || (now - self.last < every && n > 0) {
            return;
        }
        self.last = now;
        let line = format!(
            "frame {n:>6} | {:>6.1} fps | latency {:>6.2} ms | confidence {:.2} | match {:.2} | {}",
            self.fps,
            latency.as_secs_f64() * 1e3,
            e.search.confidence,
            e.match_quality,
            state_name(e.state).replace('_', " ")
        );
        let mut err = std::io::stderr();
        let _ = if self.terminal {
            self.drawn = true;
            write!(err, "\r{line}\x1b[K")
        } else {
            writeln!(err, "{line}")
        };
    }

    fn end(&mut self) {
        if self.drawn {
            let _ = writeln!(std::io::stderr());
            self.drawn = false;
        }
    }
}

#[cfg(feature = "socketcan")]
fn open_socketcan(interface: &str) -> Result<motor_bus::transport::socketcan::SocketCanBus> {
    motor_bus::transport::socketcan::SocketCanBus::open(interface)
        .with_context(|| format!("opening CAN interface {interface}"))
}

#[cfg(not(feature = "socketcan"))]
fn open_socketcan(interface: &str) -> Result<SimBus> {
    anyhow::bail!(
        "cannot open CAN interface {interface}: this copycat was built without SocketCAN support; \
         rebuild with `--features socketcan`, or use `--bus sim` (simulated motors) or \
         `--bus log:FILE` (simulated motors, the traffic logged)"
    )
}

/// `copycat cameras`: every V4L2 camera and what it offers, or why there are none.
pub fn cameras() -> Result<()> {
    let list = camera::list_cameras()?;
    let mut out = std::io::stdout().lock();
    if list.is_empty() {
        writeln!(
            out,
            "no V4L2 cameras (no /dev/video* capture device); use a video file, a Y4M stream \
             (`--camera -`) or a directory of images"
        )?;
        return Ok(());
    }
    for cam in list {
        writeln!(out, "{}  {}", cam.device.display(), cam.card)?;
        if let Some(p) = &cam.problem {
            writeln!(out, "    {p}")?;
        }
        for m in &cam.modes {
            let rates: Vec<String> = m.fps.iter().map(|f| format!("{f:.0}")).collect();
            writeln!(
                out,
                "    {}  {}{}",
                m.fourcc,
                m.size,
                if rates.is_empty() {
                    String::new()
                } else {
                    format!("  {} fps", rates.join("/"))
                }
            )?;
        }
    }
    Ok(())
}
