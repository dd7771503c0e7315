//! `cargo xtask soak --minutes N`: the live loop for a long time, without hardware. The
//! held-out synthetic camera (`copycat_eval::SyntheticSource`) is paced at a camera rate
//! (60 fps by default); every frame goes through the estimator and the robot's controller
//! onto the simulated bus, as `copycat run` does with a camera and SocketCAN. Once a minute
//! it prints resident memory, latency percentiles, missed deadlines and bus errors, and at
//! the end the whole run's figures.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use camera::{Frame, FrameSource};
use copycat_eval::{SyntheticConfig, SyntheticSource};
use estimator::Summary;
use hand_db::Database;
use motor_bus::control::BusStats;
use motor_bus::{Controller, HandEstimate, RobotHand, SimBus};

use crate::workspace_root;

/// Options of `cargo xtask soak`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// How long to run, minutes.
    #[arg(long, default_value_t = 1.0)]
    pub minutes: f64,
    /// Camera frames per second (the pace: each frame has one period to go through).
    #[arg(long, default_value_t = 60.0)]
    pub fps: f64,
    /// The database (build it with `cargo xtask train`).
    #[arg(long, default_value = "target/copycat-db.bin")]
    pub db: PathBuf,
    /// Robot-hand description (default: fixtures/robot-hands/mit-22.toml).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Seed of the held-out synthetic sequence.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Report every this many seconds.
    #[arg(long, default_value_t = 60.0)]
    pub every: f64,
}

/// Resident memory of this process, KiB (`VmRSS` of /proc/self/status; Linux only).
fn resident_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// Every counted bus fault (what the demo calls bus errors, plus dropped commands, protocol
/// errors and bus-off).
fn bus_errors(s: &BusStats) -> u64 {
    s.no_buffer_space
        + s.bus_off_sends
        + s.error_frames
        + s.bus_off_events
        + s.io_errors
        + s.dropped_commands
        + s.protocol_errors
}

/// Runs the soak.
pub fn run(args: &Args) -> Result<()> {
    if args.minutes.is_nan() || args.minutes <= 0.0 || args.minutes > 7.0 * 24.0 * 60.0 {
        anyhow::bail!("--minutes must lie in (0, 10080], not {}", args.minutes);
    }
    if args.fps.is_nan() || args.fps < 1.0 || args.fps > 1000.0 {
        anyhow::bail!("--fps must lie in [1, 1000], not {}", args.fps);
    }
    if args.every.is_nan() || args.every <= 0.0 {
        anyhow::bail!("--every must be positive");
    }
    let root = workspace_root();
    let db_path = if args.db.is_absolute() {
        args.db.clone()
    } else {
        root.join(&args.db)
    };
    let db = Database::load(&db_path).with_context(|| {
        format!(
            "loading {} (build it with `cargo xtask train`)",
            db_path.display()
        )
    })?;
    let robot_path = args
        .robot
        .clone()
        .unwrap_or_else(|| root.join("fixtures/robot-hands/mit-22.toml"));
    let robot = RobotHand::load(&robot_path)?;
    let postures = db.header().key_postures()?;
    let period = Duration::from_secs_f64(1.0 / args.fps);
    let total = (args.minutes * 60.0 * args.fps).ceil() as usize;
    let config = SyntheticConfig {
        seed: args.seed,
        frames: total,
        ..SyntheticConfig::default()
    };
    let mut source = SyntheticSource::new(config, postures)?;
    let mut estimator = db.estimator(tracker::TrackerConfig::default())?;
    let mut bus = SimBus::for_hand(&robot, 0.0);
    // The test record of every frame sent would grow without end.
    bus.record = false;
    let mut controller = Controller::new(robot.clone(), bus).guard();

    // Every sample of the run, written in place: the buffers are touched now, so resident
    // memory does not grow as they fill.
    let mut all_estimate = vec![f64::NAN; total];
    let mut all_cycle = vec![f64::NAN; total];
    let per_report = (args.every * args.fps).ceil() as usize + 1;
    let mut win_estimate: Vec<f64> = Vec::with_capacity(per_report);
    let mut win_cycle: Vec<f64> = Vec::with_capacity(per_report);

    println!(
        "soak: {} min at {} fps ({total} frames), database {} ({} entries), robot `{}` ({} joints, simulated bus)",
        args.minutes,
        args.fps,
        db_path.display(),
        db.len(),
        robot.name,
        robot.joints.len()
    );
    println!(
        "{:>7} {:>7} {:>9} {:>28} {:>28} {:>7} {:>6} {:>5}",
        "minute",
        "frames",
        "RSS(MiB)",
        "estimate p50/p99/max (µs)",
        "frame p50/p99/max (µs)",
        "missed",
        "buserr",
        "lost"
    );

    let mut frame = Frame::default();
    let start = Instant::now();
    let mut next_report = Duration::from_secs_f64(args.every);
    let (mut missed, mut win_missed) = (0u64, 0u64);
    let (mut lost, mut win_lost) = (0u64, 0u64);
    let mut last_bus_errors = 0u64;
    let mut rss_first: Option<u64> = None;
    let (mut rss_min, mut rss_max) = (u64::MAX, 0u64);
    let mut k = 0usize;
    // The controller runs at the robot's rate, the camera at its own: each control cycle
    // sends the newest estimate if one arrived since the last cycle (as a camera thread
    // handing frames to the control loop would).
    let control = robot.period();
    let mut next_control = Duration::ZERO;
    let mut pending: Option<HandEstimate> = None;
    while k < total {
        let deadline = period * (k as u32 + 1);
        let frame_at = period * k as u32;
        // Control cycles due before this frame's time.
        while next_control <= frame_at {
            if let Some(wait) = next_control.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            controller.step(start.elapsed(), pending.take().as_ref())?;
            next_control += control;
        }
        if let Some(wait) = frame_at.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        let t0 = Instant::now();
        if !source.next_into(&mut frame)? {
            break;
        }
        let r = estimator.estimate(frame.view()?)?;
        let hand = copycat_eval::to_robot(&r);
        if hand.tracking == motor_bus::TrackingState::Lost {
            lost += 1;
            win_lost += 1;
        }
        pending = Some(hand);
        let cycle = t0.elapsed();
        let done = start.elapsed();
        all_estimate[k] = r.times.total_us();
        all_cycle[k] = cycle.as_secs_f64() * 1e6;
        win_estimate.push(all_estimate[k]);
        win_cycle.push(all_cycle[k]);
        if done > deadline {
            missed += 1;
            win_missed += 1;
        }
        k += 1;
        if done >= next_report || k == total {
            let rss = resident_kib();
            if let Some(r) = rss {
                // The first report is after warm-up (buffers, first sequences): growth counts
                // from there.
                rss_first.get_or_insert(r);
                rss_min = rss_min.min(r);
                rss_max = rss_max.max(r);
            }
            let errors = bus_errors(&controller.stats());
            let e = Summary::of(win_estimate.drain(..));
            let c = Summary::of(win_cycle.drain(..));
            println!(
                "{:>7.1} {:>7} {:>9} {:>28} {:>28} {:>7} {:>6} {:>5}",
                done.as_secs_f64() / 60.0,
                k,
                rss.map_or("?".into(), |r| format!("{:.1}", r as f64 / 1024.0)),
                format!("{:.0} / {:.0} / {:.0}", e.p50, e.p99, e.max),
                format!("{:.0} / {:.0} / {:.0}", c.p50, c.p99, c.max),
                win_missed,
                errors - last_bus_errors,
                win_lost
            );
            last_bus_errors = errors;
            win_missed = 0;
            win_lost = 0;
            next_report += Duration::from_secs_f64(args.every);
        }
    }
    // Read before the summaries below, which copy every sample.
    let rss_last = resident_kib();
    let mut controller = controller.into_inner();
    controller.shutdown(start.elapsed())?;
    let stats = controller.stats();
    let wall = start.elapsed();
    let e = Summary::of(all_estimate[..k].iter().copied());
    let c = Summary::of(all_cycle[..k].iter().copied());
    let minutes = wall.as_secs_f64() / 60.0;
    println!();
    println!(
        "{k} frames in {:.1} min; estimate (frame → angles) p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs; \
         frame (render + estimate) p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        minutes, e.p50, e.p99, e.max, c.p50, c.p99, c.max
    );
    println!(
        "missed deadlines {missed} ({:.2}/min, period {:.2} ms); frames lost (no hand / lost-hand policy) {lost}",
        missed as f64 / minutes.max(1e-9),
        period.as_secs_f64() * 1e3
    );
    println!(
        "CAN: {} frames sent, {} received, {} bus errors ({:.2}/min), {} control overruns (cycles late by over 3 periods)",
        stats.sent,
        stats.received,
        bus_errors(&stats),
        bus_errors(&stats) as f64 / minutes.max(1e-9),
        stats.overruns
    );
    if let Some(first) = rss_first {
        println!(
            "resident memory: first report {:.1} MiB, min {:.1}, max {:.1}, last − first {:+.1} MiB",
            first as f64 / 1024.0,
            rss_min as f64 / 1024.0,
            rss_max as f64 / 1024.0,
            (rss_last.unwrap_or(first) as f64 - first as f64) / 1024.0
        );
    }
    Ok(())
}
