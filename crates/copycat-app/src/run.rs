//! `copycat run`: the live system. A V4L2 camera (feature `v4l`) feeds the tracker; the
//! angles drive the robot hand on a SocketCAN bus (feature `socketcan`). Ctrl-C, an error or
//! a panic disables the motors (the controller's guard), and a lost hand triggers the robot
//! file's lost-hand policy.

use std::time::Instant;

use anyhow::{Context, Result};
use camera::{Frame, FrameSource};
use hand_db::Database;
use motor_bus::candump::{CandumpWriter, LoggingBus, Timestamp};
use motor_bus::{CanBus, ControlError, Controller, RobotHand};

use crate::commands::RunArgs;
use crate::link;

/// Runs the live loop.
pub fn run(args: &RunArgs) -> Result<()> {
    let db = Database::load(&args.db.db).with_context(|| {
        format!(
            "loading {} (build one with `copycat db build` or run `copycat demo`)",
            args.db.db.display()
        )
    })?;
    let mut robot = RobotHand::load(&args.robot)?;
    if let Some(bus) = &args.bus {
        robot.bus.interface = bus.clone();
    }
    let source = open_camera(args)?;
    let bus = open_bus(&robot.bus.interface)?;
    match &args.log {
        Some(path) => {
            let log = CandumpWriter::create(path, &robot.bus.interface, Timestamp::now())
                .with_context(|| format!("creating {}", path.display()))?;
            let bus = drive(args, &db, robot, source, LoggingBus::new(bus, log))?;
            bus.finish()?;
            Ok(())
        }
        None => drive(args, &db, robot, source, bus).map(drop),
    }
}

/// Streams frames to the robot until the camera ends, `--frames` is reached or Ctrl-C.
fn drive<B: CanBus>(
    args: &RunArgs,
    db: &Database,
    robot: RobotHand,
    mut source: Box<dyn FrameSource>,
    bus: B,
) -> Result<B> {
    let mut estimator = db.estimator(tracker::TrackerConfig::default())?;
    let mut controller = Controller::new(robot, bus);
    controller.watch_shutdown(link::ctrl_c_flag()?);
    let mut controller = controller.guard();
    let start = Instant::now();
    let mut frame = Frame::default();
    let mut n = 0u64;
    loop {
        if args.frames.is_some_and(|max| n >= max) {
            break;
        }
        let estimate = match source.next_into(&mut frame) {
            Ok(true) => {
                let view = frame.view()?;
                Some(link::to_robot(&estimator.estimate(view)?))
            }
            Ok(false) => break,
            // A failed grab is a lost hand for this cycle, not the end: the policy applies.
            Err(e) => {
                tracing::warn!("camera: {e}");
                None
            }
        };
        match controller.step(start.elapsed(), estimate.as_ref()) {
            Ok(_) => {}
            Err(ControlError::Interrupted) => {
                eprintln!("interrupted: motors disabled");
                return Ok(controller.into_inner().into_bus());
            }
            Err(e) => return Err(e.into()),
        }
        n += 1;
    }
    controller.shutdown(start.elapsed())?;
    eprintln!("{n} frames; motors disabled");
    Ok(controller.into_inner().into_bus())
}

#[cfg(feature = "v4l")]
fn open_camera(args: &RunArgs) -> Result<Box<dyn FrameSource>> {
    let cam = camera::V4lCamera::open(&args.camera, 320, 240)?;
    Ok(Box::new(cam))
}

#[cfg(not(feature = "v4l"))]
fn open_camera(args: &RunArgs) -> Result<Box<dyn FrameSource>> {
    anyhow::bail!(
        "cannot open camera {}: this copycat was built without V4L2 support; rebuild with \
         `cargo run --release -p copycat-app --features v4l,socketcan -- run` (needs libclang-dev)",
        args.camera.display()
    )
}

#[cfg(feature = "socketcan")]
fn open_bus(interface: &str) -> Result<motor_bus::transport::socketcan::SocketCanBus> {
    Ok(motor_bus::transport::socketcan::SocketCanBus::open(
        interface,
    )?)
}

#[cfg(not(feature = "socketcan"))]
fn open_bus(interface: &str) -> Result<motor_bus::SimBus> {
    anyhow::bail!(
        "cannot open CAN interface {interface}: this copycat was built without SocketCAN support; \
         rebuild with `--features socketcan` (or try `copycat demo`, which uses a simulated bus)"
    )
}
