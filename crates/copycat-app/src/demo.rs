//! `copycat demo`: the whole system on built-in defaults, without hardware. A held-out
//! synthetic camera (an unseen individual, poses off the database's interpolation lines,
//! camera-like appearance) feeds the tracker; its angles drive a simulated robot hand over a
//! simulated CAN bus, and the traffic is logged as candump -L.

use std::time::Duration;

use anyhow::{Context, Result};
use camera::{Frame, FrameSource};
use copycat_eval::{SyntheticConfig, SyntheticSource};
use estimator::Summary;
use motor_bus::candump::{CandumpWriter, LoggingBus, Timestamp};
use motor_bus::{ControlError, Controller, RobotHand, SimBus};

use crate::commands::DemoArgs;
use crate::db::load_or_build;
use crate::link;

/// Joints 0–19: fingers and palm (the paper's figure pools these; the wrist is reported apart).
const FINGER_JOINTS: usize = 20;

/// Runs the demo.
pub fn run(args: &DemoArgs) -> Result<()> {
    if args.frames == 0 {
        anyhow::bail!("--frames must be at least 1");
    }
    // Every output path is checked before the work (a database build, the run).
    copycat_base::check_output_path(&args.log, args.create_dirs)
        .with_context(|| format!("cannot write {}", args.log.display()))?;
    let db = load_or_build(&args.db.db, args.entries, args.create_dirs)?;
    let robot = RobotHand::load(&args.robot)?;
    let postures = db.header().key_postures()?;
    let config = SyntheticConfig {
        seed: args.seed,
        frames: args.frames,
        ..SyntheticConfig::default()
    };
    let mut source = SyntheticSource::new(config, postures)?;
    let mut estimator = db.estimator(tracker::TrackerConfig::default())?;

    let log = CandumpWriter::create(&args.log, &robot.bus.interface, Timestamp::now())
        .with_context(|| format!("creating {}", args.log.display()))?;
    let bus = LoggingBus::new(SimBus::for_hand(&robot, 0.0), log);
    let mut controller = Controller::new(robot.clone(), bus);
    controller.watch_shutdown(link::ctrl_c_flag()?);
    // The guard disables the motors if anything below fails or panics.
    let mut controller = controller.guard();
    let period = robot.period();

    crate::outln!(
        "copycat demo: {} entries, {} held-out frames (seed {}), robot `{}` ({} joints, {} Hz, simulated bus)",
        db.len(),
        args.frames,
        args.seed,
        robot.name,
        robot.joints.len(),
        robot.control.rate_hz
    )?;
    crate::outln!(
        "{:>6} {:>9} {:>10} {:>10} {:>9} {:>8}  mode",
        "frame",
        "err(°)",
        "feat(µs)",
        "search(µs)",
        "conf",
        "robot(°)"
    )?;

    let mut frame = Frame::default();
    let mut abs_err_sum = 0.0f64;
    let mut err_count = 0u64;
    let mut window_err = 0.0f64;
    let mut window_n = 0u64;
    // Reserved up to a bound: `--frames` may ask for a run longer than memory holds.
    let mut latencies = Vec::with_capacity(args.frames.min(1 << 20));
    let mut robot_err_max = 0.0f32;
    let mut k = 0u32;
    let mut interrupted = false;
    while source.next_into(&mut frame)? {
        let truth = source
            .truth()
            .context("the synthetic source gives the truth")?
            .angles;
        let r = estimator.estimate(frame.view()?)?;
        latencies.push(r.times.total_us());
        let hand = copycat_eval::to_robot(&r);
        for (est, tru) in hand.angles_deg.iter().zip(&truth).take(FINGER_JOINTS) {
            let e = f64::from((est - tru).abs());
            abs_err_sum += e;
            window_err += e;
        }
        err_count += FINGER_JOINTS as u64;
        window_n += FINGER_JOINTS as u64;
        let now = period * k;
        let report = match controller.step(now, Some(&hand)) {
            Ok(report) => report,
            Err(ControlError::Interrupted) => {
                interrupted = true;
                break;
            }
            Err(e) => return Err(e.into()),
        };
        let sim = controller.bus().inner();
        for (i, (joint, target)) in robot.joints.iter().zip(controller.targets()).enumerate() {
            robot_err_max = robot_err_max
                .max((joint.joint_deg(sim.nodes()[i].position()) - target.position_deg).abs());
        }
        if args.every > 0 && k as usize % args.every == 0 {
            crate::outln!(
                "{:>6} {:>9.2} {:>10.1} {:>10.1} {:>9.2} {:>8.2}  {:?}/{:?}",
                k,
                window_err / window_n.max(1) as f64,
                r.times.features_us(),
                r.times.search_us(),
                r.search.confidence,
                robot_err_max,
                r.search.mode,
                report.mode
            )?;
            window_err = 0.0;
            window_n = 0;
            robot_err_max = 0.0;
        }
        k += 1;
    }
    controller.shutdown(period * k + Duration::from_millis(1))?;
    let stats = controller.stats();
    controller.into_inner().into_bus().finish()?;

    let latency = Summary::of(latencies);
    crate::outln!()?;
    if interrupted {
        crate::outln!("interrupted: motors disabled")?;
    }
    crate::outln!(
        "{} frames: finger-joint mean absolute error {:.2}°, re-acquisitions {}",
        k,
        abs_err_sum / err_count.max(1) as f64,
        estimator.tracker().reacquisitions()
    )?;
    crate::outln!(
        "per-frame latency (frame → angles, this build, one thread): p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs, {:.0} fps",
        latency.p50,
        latency.p99,
        latency.max,
        1e6 / latency.mean.max(1e-9)
    )?;
    crate::outln!(
        "CAN: {} frames sent, {} received, {} bus errors; motors disabled; log {}",
        stats.sent,
        stats.received,
        stats.no_buffer_space + stats.io_errors + stats.error_frames,
        args.log.display()
    )?;
    crate::outln!(
        "For the full accuracy and speed evaluation: copycat eval --db {}",
        args.db.db.display()
    )?;
    Ok(())
}
