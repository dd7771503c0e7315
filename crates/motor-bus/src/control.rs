//! The control loop: enable, stream, watch, disable.
//!
//! [`Controller::step`] does one cycle and can be called by the app once per camera frame;
//! [`Controller::spawn`] runs it on its own thread at the configured rate. Either way:
//! the first steps run the enable handshake (and start the targets from the measured
//! positions), later steps retarget and send one command per motor (plus SYNC for CANopen),
//! and [`Controller::shutdown`] sends the disable frames. A [`ControllerGuard`] disables on
//! drop (so a panic unwinding through it disables too), and [`Controller::watch_shutdown`]
//! turns a flag set by the application (e.g. from the Ctrl-C handler it installs) into a
//! shutdown at the next cycle. The library installs no signal handler itself.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::config::{MotorConfig, RobotHand};
use crate::frame::{CanFrame, FrameKind, error_class};
use crate::protocol::canopen::{self, Cia402Motor};
use crate::protocol::mit::MitMotor;
use crate::protocol::{EnableStatus, MotorCommand, MotorProtocol, ProtocolError};
use crate::retarget::{HandEstimate, JointTarget, RetargetMode, Retargeter};
use crate::transport::{BusError, CanBus};

/// Where the loop is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoopPhase {
    /// Not started; the first step begins enabling.
    Idle,
    /// Enable handshake in progress.
    Enabling,
    /// Streaming commands.
    Running,
    /// Disabled (shut down, or enabling failed).
    Disabled,
}

/// A control-loop error. Bus errors are not among them: they are counted, reported and
/// retried.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// A motor did not complete its enable handshake; all motors were sent their disable
    /// frames.
    #[error("enable failed: {0}")]
    EnableFailed(ProtocolError),
    /// The enable handshake did not finish within `enable_timeout_ms`.
    #[error("enable timed out after {ms} ms; still waiting for: {waiting}")]
    EnableTimeout {
        /// The timeout.
        ms: u32,
        /// Motors not yet enabled.
        waiting: String,
    },
    /// The flag given to [`Controller::watch_shutdown`] was set (by the application's Ctrl-C
    /// handler, say); the motors have been sent their disable frames.
    #[error("shutdown requested; motors disabled")]
    Interrupted,
    /// Some disable frames could not be sent even after retries.
    #[error("{unsent} disable frame(s) could not be sent: {last}")]
    DisableIncomplete {
        /// How many.
        unsent: usize,
        /// The last bus error.
        last: BusError,
    },
    /// `step` was called after shutdown.
    #[error("the controller is disabled")]
    Disabled,
}

/// Bus-health counters (what was reported and retried).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Frames sent.
    pub sent: u64,
    /// Frames received.
    pub received: u64,
    /// Sends refused with ENOBUFS.
    pub no_buffer_space: u64,
    /// Sends refused while bus-off.
    pub bus_off_sends: u64,
    /// Error frames received.
    pub error_frames: u64,
    /// Bus-off events (error frames with the bus-off class).
    pub bus_off_events: u64,
    /// Other send/receive I/O errors.
    pub io_errors: u64,
    /// Commands dropped after retries (superseded by the next cycle).
    pub dropped_commands: u64,
    /// Protocol errors in received frames (malformed, drive faults, SDO aborts).
    pub protocol_errors: u64,
    /// Cycles that started later than 3 periods after the previous one.
    pub overruns: u64,
}

/// Health of one motor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorHealth {
    /// Has replied within `motor_silent_ms`.
    pub responding: bool,
    /// Last reported position, joint degrees.
    pub position_deg: Option<f32>,
    /// Last drive error code (0 = none).
    pub error_code: u16,
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// Phase after the step.
    pub phase: LoopPhase,
    /// Retargeting mode (while running).
    pub mode: RetargetMode,
    /// Frames sent this step.
    pub frames_sent: usize,
}

/// Immediate resend attempts after ENOBUFS within one cycle.
const SEND_RETRIES: u32 = 2;
/// Resend attempts of a disable frame at shutdown (with a short pause between).
const DISABLE_RETRIES: u32 = 50;
/// Frames drained per cycle at most (a babbling node must not stall the loop).
const MAX_RX_PER_CYCLE: usize = 4096;

fn should_log(count: u64) -> bool {
    // 1, 2, 4, 8, …: a persistent fault stays visible without flooding the log.
    count.is_power_of_two()
}

/// The control loop over a bus `B`.
pub struct Controller<B: CanBus> {
    hand: RobotHand,
    motors: Vec<Box<dyn MotorProtocol>>,
    retarget: Retargeter,
    bus: B,
    phase: LoopPhase,
    enable_started: Duration,
    enabled: Vec<bool>,
    out: Vec<CanFrame>,
    /// Enable/disable frames that must get through: retried every cycle until sent.
    critical: VecDeque<CanFrame>,
    measured: Vec<Option<f32>>,
    health: Vec<MotorHealth>,
    stats: BusStats,
    last_step: Option<Duration>,
    shutdown_flag: Option<Arc<AtomicBool>>,
    any_sync: bool,
}

impl<B: CanBus> Controller<B> {
    /// A controller for `hand` on `bus`; one protocol driver per joint from the description.
    pub fn new(hand: RobotHand, bus: B) -> Self {
        let motors: Vec<Box<dyn MotorProtocol>> = hand
            .joints
            .iter()
            .map(|j| -> Box<dyn MotorProtocol> {
                match &j.motor {
                    MotorConfig::Mit {
                        motor_id,
                        model,
                        ranges,
                    } => Box::new(MitMotor::new(
                        *motor_id,
                        hand.bus.mit_reply_id,
                        model.clone(),
                        *ranges,
                    )),
                    MotorConfig::Canopen {
                        node_id,
                        counts_per_rad,
                    } => Box::new(Cia402Motor::new(*node_id, *counts_per_rad)),
                }
            })
            .collect();
        Self::with_protocols(hand, bus, motors)
    }

    /// A controller with caller-supplied protocol drivers (one per joint, in joint order): the
    /// way to plug in another protocol.
    pub fn with_protocols(hand: RobotHand, bus: B, motors: Vec<Box<dyn MotorProtocol>>) -> Self {
        let n = hand.joints.len();
        let any_sync = motors.iter().any(|m| m.wants_sync());
        Self {
            retarget: Retargeter::new(&hand),
            hand,
            motors,
            bus,
            phase: LoopPhase::Idle,
            enable_started: Duration::ZERO,
            enabled: vec![false; n],
            out: Vec::with_capacity(2 * n + 4),
            critical: VecDeque::new(),
            measured: vec![None; n],
            health: vec![
                MotorHealth {
                    responding: false,
                    position_deg: None,
                    error_code: 0
                };
                n
            ],
            stats: BusStats::default(),
            last_step: None,
            shutdown_flag: None,
            any_sync,
        }
    }

    /// Checks `flag` every step; when it is set, the controller shuts down and `step` returns
    /// [`ControlError::Interrupted`]. The application decides who sets it, e.g. a Ctrl-C
    /// handler it installs, or another thread.
    pub fn watch_shutdown(&mut self, flag: Arc<AtomicBool>) {
        self.shutdown_flag = Some(flag);
    }

    /// One cycle at time `now` (monotonic, since any fixed origin). `estimate` is the estimate
    /// that arrived since the last step, if any.
    pub fn step(
        &mut self,
        now: Duration,
        estimate: Option<&HandEstimate>,
    ) -> Result<StepReport, ControlError> {
        if self
            .shutdown_flag
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
            && self.phase != LoopPhase::Disabled
        {
            tracing::info!("shutdown requested: disabling motors");
            self.shutdown(now)?;
            return Err(ControlError::Interrupted);
        }
        if let Some(prev) = self.last_step {
            let gap = now.saturating_sub(prev);
            if gap > self.hand.period() * 3 {
                self.stats.overruns += 1;
                if should_log(self.stats.overruns) {
                    tracing::warn!(
                        "control loop late: {:.1} ms between cycles (period {:.1} ms), {} times",
                        gap.as_secs_f64() * 1e3,
                        self.hand.period().as_secs_f64() * 1e3,
                        self.stats.overruns
                    );
                }
            }
        }
        self.last_step = Some(now);
        self.out.clear();
        let sent_before = self.stats.sent;
        self.flush_critical(now);
        self.receive(now);
        match self.phase {
            LoopPhase::Disabled => return Err(ControlError::Disabled),
            LoopPhase::Idle => {
                tracing::info!(
                    "enabling {} motors of `{}`",
                    self.motors.len(),
                    self.hand.name
                );
                let mut out = std::mem::take(&mut self.out);
                for m in &mut self.motors {
                    m.begin_enable(now, &mut out);
                }
                self.critical.extend(out.drain(..));
                self.out = out;
                self.enable_started = now;
                self.phase = LoopPhase::Enabling;
                self.flush_critical(now);
            }
            LoopPhase::Enabling => self.poll_enable(now)?,
            LoopPhase::Running => {
                self.watchdog(now);
                self.retarget.step(now, estimate, &self.measured);
                self.encode(now);
            }
        }
        if self.any_sync && self.phase != LoopPhase::Disabled {
            self.send_stream(now, &[canopen::sync()]);
        }
        Ok(StepReport {
            phase: self.phase,
            mode: self.retarget.mode(),
            frames_sent: (self.stats.sent - sent_before) as usize,
        })
    }

    fn poll_enable(&mut self, now: Duration) -> Result<(), ControlError> {
        let mut out = std::mem::take(&mut self.out);
        let mut failure = None;
        for (i, m) in self.motors.iter_mut().enumerate() {
            if self.enabled[i] {
                continue;
            }
            match m.poll_enable(now, &mut out) {
                Ok(EnableStatus::Enabled) => {
                    self.enabled[i] = true;
                    tracing::debug!("{} enabled", m.label());
                }
                Ok(EnableStatus::Pending) => {}
                Err(e) => {
                    failure = Some(e);
                    break;
                }
            }
        }
        self.critical.extend(out.drain(..));
        self.out = out;
        self.flush_critical(now);
        if let Some(e) = failure {
            tracing::error!("enable failed: {e}; disabling");
            let _ = self.shutdown(now);
            return Err(ControlError::EnableFailed(e));
        }
        if self.enabled.iter().all(|&e| e) {
            self.update_measured();
            self.retarget.reset_to(now, &self.measured);
            for h in &mut self.health {
                h.responding = true; // every motor answered the handshake
            }
            self.phase = LoopPhase::Running;
            tracing::info!(
                "all motors enabled; streaming at {} Hz",
                self.hand.control.rate_hz
            );
            return Ok(());
        }
        let timeout = Duration::from_millis(self.hand.control.enable_timeout_ms as u64);
        if now.saturating_sub(self.enable_started) > timeout {
            let waiting: Vec<String> = self
                .motors
                .iter()
                .zip(&self.enabled)
                .filter(|(_, e)| !**e)
                .map(|(m, _)| m.label())
                .collect();
            let _ = self.shutdown(now);
            return Err(ControlError::EnableTimeout {
                ms: self.hand.control.enable_timeout_ms,
                waiting: waiting.join(", "),
            });
        }
        Ok(())
    }

    fn encode(&mut self, now: Duration) {
        let mut out = std::mem::take(&mut self.out);
        out.clear();
        let targets = self.retarget.targets();
        for ((m, j), t) in self.motors.iter_mut().zip(&self.hand.joints).zip(targets) {
            let cmd = MotorCommand {
                position: j.motor_rad(t.position_deg),
                velocity: t.velocity_deg_s.to_radians() * j.ratio,
                kp: t.kp,
                kd: t.kd,
                torque_ff: 0.0,
            };
            if let Err(e) = m.encode_command(&cmd, &mut out) {
                // Unreachable by construction (targets are finite); never send such a frame.
                self.stats.protocol_errors += 1;
                tracing::error!("{}: {e}", m.label());
            }
        }
        self.send_stream(now, &out);
        self.out = out;
    }

    fn update_measured(&mut self) {
        for (i, (m, j)) in self.motors.iter().zip(&self.hand.joints).enumerate() {
            let f = m.feedback();
            self.measured[i] = f.map(|f| j.joint_deg(f.position)).filter(|x| x.is_finite());
            self.health[i].position_deg = self.measured[i];
            self.health[i].error_code = f.map_or(0, |f| f.error_code);
        }
    }

    fn watchdog(&mut self, now: Duration) {
        let silent = Duration::from_millis(self.hand.control.motor_silent_ms as u64);
        for (m, h) in self.motors.iter().zip(&mut self.health) {
            let ok = m
                .last_heard()
                .is_some_and(|t| now.saturating_sub(t) <= silent);
            if ok != h.responding {
                if ok {
                    tracing::info!("{} is responding again", m.label());
                } else {
                    tracing::warn!(
                        "{} has not replied for {} ms",
                        m.label(),
                        self.hand.control.motor_silent_ms
                    );
                }
                h.responding = ok;
            }
        }
        self.update_measured();
    }

    fn receive(&mut self, now: Duration) {
        for _ in 0..MAX_RX_PER_CYCLE {
            match self.bus.try_recv(now) {
                Ok(None) => break,
                Ok(Some(f)) => {
                    self.stats.received += 1;
                    if f.kind() == FrameKind::Error {
                        self.stats.error_frames += 1;
                        if f.id() & error_class::BUS_OFF != 0 {
                            self.stats.bus_off_events += 1;
                            tracing::error!(
                                "CAN bus-off reported (error frame {f}); sends are retried until the controller restarts"
                            );
                        } else if should_log(self.stats.error_frames) {
                            tracing::warn!(
                                "CAN error frame {f} ({} so far)",
                                self.stats.error_frames
                            );
                        }
                        continue;
                    }
                    for m in &mut self.motors {
                        match m.handle_frame(now, &f) {
                            Ok(true) => break,
                            Ok(false) => continue,
                            Err(e) => {
                                self.stats.protocol_errors += 1;
                                if should_log(self.stats.protocol_errors) {
                                    tracing::warn!(
                                        "{e} ({} protocol errors so far)",
                                        self.stats.protocol_errors
                                    );
                                }
                                break;
                            }
                        }
                    }
                }
                Err(e) => {
                    self.count_error(&e, "receiving");
                    break;
                }
            }
        }
    }

    fn count_error(&mut self, e: &BusError, what: &str) {
        let n = match e {
            BusError::NoBufferSpace => {
                self.stats.no_buffer_space += 1;
                self.stats.no_buffer_space
            }
            BusError::BusOff => {
                self.stats.bus_off_sends += 1;
                self.stats.bus_off_sends
            }
            _ => {
                self.stats.io_errors += 1;
                self.stats.io_errors
            }
        };
        if should_log(n) {
            tracing::warn!("CAN error while {what}: {e} ({n} times)");
        }
    }

    /// Sends streaming frames: a refused frame is retried a couple of times, then dropped (the
    /// next cycle's command supersedes it; the drive keeps the last one meanwhile).
    fn send_stream(&mut self, now: Duration, frames: &[CanFrame]) {
        for f in frames {
            let mut tries = 0;
            loop {
                match self.bus.send(now, f) {
                    Ok(()) => {
                        self.stats.sent += 1;
                        break;
                    }
                    Err(e) => {
                        self.count_error(&e, "sending");
                        tries += 1;
                        if !e.is_transient() || tries > SEND_RETRIES {
                            self.stats.dropped_commands += 1;
                            break;
                        }
                    }
                }
            }
        }
    }

    /// Sends queued critical frames in order; stops at the first refusal (kept for next cycle).
    fn flush_critical(&mut self, now: Duration) {
        while let Some(f) = self.critical.front().copied() {
            match self.bus.send(now, &f) {
                Ok(()) => {
                    self.stats.sent += 1;
                    self.critical.pop_front();
                }
                Err(e) => {
                    self.count_error(&e, "sending an enable/disable frame");
                    break;
                }
            }
        }
    }

    /// Sends every motor's disable frames (MIT exit motor mode, CiA 402 shutdown), retrying
    /// refused frames; the controller is then disabled. Idempotent.
    pub fn shutdown(&mut self, now: Duration) -> Result<(), ControlError> {
        if self.phase == LoopPhase::Disabled {
            return Ok(());
        }
        self.phase = LoopPhase::Disabled;
        self.critical.clear();
        let mut frames = Vec::new();
        for m in &mut self.motors {
            m.disable_frames(&mut frames);
        }
        let mut unsent = 0;
        let mut last = None;
        for f in &frames {
            let mut ok = false;
            for attempt in 0..DISABLE_RETRIES {
                match self.bus.send(now, f) {
                    Ok(()) => {
                        self.stats.sent += 1;
                        ok = true;
                        break;
                    }
                    Err(e) => {
                        self.count_error(&e, "sending a disable frame");
                        let transient = e.is_transient();
                        last = Some(e);
                        if !transient {
                            break;
                        }
                        // A full queue drains in well under a millisecond at 1 Mbit/s.
                        if attempt > 0 {
                            std::thread::sleep(Duration::from_micros(200));
                        }
                    }
                }
            }
            if !ok {
                unsent += 1;
            }
        }
        tracing::info!(
            "motors disabled ({} frames, {} unsent)",
            frames.len(),
            unsent
        );
        match last {
            Some(last) if unsent > 0 => Err(ControlError::DisableIncomplete { unsent, last }),
            _ => Ok(()),
        }
    }

    /// Wraps the controller so that dropping it (including during a panic) disables the
    /// motors.
    pub fn guard(self) -> ControllerGuard<B> {
        ControllerGuard {
            inner: Some(self),
            last_now: Duration::ZERO,
        }
    }

    /// Where the loop is.
    pub fn phase(&self) -> LoopPhase {
        self.phase
    }

    /// The current joint targets (joint order).
    pub fn targets(&self) -> &[JointTarget] {
        self.retarget.targets()
    }

    /// The retargeter (mode, last good estimate …).
    pub fn retargeter(&self) -> &Retargeter {
        &self.retarget
    }

    /// Per-motor health (joint order).
    pub fn health(&self) -> &[MotorHealth] {
        &self.health
    }

    /// Bus counters.
    pub fn stats(&self) -> BusStats {
        self.stats
    }

    /// The hand description.
    pub fn hand(&self) -> &RobotHand {
        &self.hand
    }

    /// The bus.
    pub fn bus(&self) -> &B {
        &self.bus
    }

    /// The bus, mutably.
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// Gives the bus back (without disabling: call [`Controller::shutdown`] first).
    pub fn into_bus(self) -> B {
        self.bus
    }
}

impl<B: CanBus + 'static> Controller<B> {
    /// Runs the loop on its own thread at `rate_hz`, on the wall clock. Submit estimates with
    /// [`LoopHandle::submit`]; stop with [`LoopHandle::stop`] (dropping the handle also stops
    /// and disables). A panic in the loop thread disables through the guard while unwinding.
    pub fn spawn(self) -> LoopHandle<B> {
        let shared = Arc::new(Shared {
            estimate: Mutex::new(None),
            stop: AtomicBool::new(false),
            status: Mutex::new(None),
        });
        let s = shared.clone();
        let period = self.hand.period();
        let thread = std::thread::spawn(move || -> Result<Controller<B>, ControlError> {
            let mut guard = self.guard();
            let start = Instant::now();
            let mut next = start;
            loop {
                let now = start.elapsed();
                if s.stop.load(Ordering::SeqCst) {
                    guard.shutdown(now)?;
                    break;
                }
                let est = s.estimate.lock().map(|mut e| e.take()).unwrap_or(None);
                let report = guard.step(now, est.as_ref());
                if let Ok(mut st) = s.status.lock() {
                    *st = Some(LoopStatus {
                        report: report.as_ref().ok().copied(),
                        stats: guard.stats(),
                        health: guard.health().to_vec(),
                    });
                }
                match report {
                    Ok(_) => {}
                    Err(ControlError::Interrupted) => break,
                    Err(e) => return Err(e),
                }
                next += period;
                let now_i = Instant::now();
                if next > now_i {
                    std::thread::sleep(next - now_i);
                } else if now_i - next > period {
                    next = now_i; // fell behind: do not try to catch up with a burst
                }
            }
            Ok(guard.into_inner())
        });
        LoopHandle {
            shared,
            thread: Some(thread),
        }
    }
}

/// Disables the motors when dropped. Derefs to the [`Controller`].
pub struct ControllerGuard<B: CanBus> {
    inner: Option<Controller<B>>,
    last_now: Duration,
}

impl<B: CanBus> ControllerGuard<B> {
    /// One cycle (see [`Controller::step`]); remembers `now` for the disable on drop.
    pub fn step(
        &mut self,
        now: Duration,
        estimate: Option<&HandEstimate>,
    ) -> Result<StepReport, ControlError> {
        self.last_now = now;
        match &mut self.inner {
            Some(c) => c.step(now, estimate),
            None => Err(ControlError::Disabled),
        }
    }

    /// Takes the controller out without disabling it.
    pub fn into_inner(mut self) -> Controller<B> {
        match self.inner.take() {
            Some(c) => c,
            // `inner` is only taken here, and this consumes the guard.
            None => unreachable!("ControllerGuard emptied twice"),
        }
    }
}

impl<B: CanBus> std::ops::Deref for ControllerGuard<B> {
    type Target = Controller<B>;
    fn deref(&self) -> &Controller<B> {
        match &self.inner {
            Some(c) => c,
            None => unreachable!("ControllerGuard used after into_inner"),
        }
    }
}

impl<B: CanBus> std::ops::DerefMut for ControllerGuard<B> {
    fn deref_mut(&mut self) -> &mut Controller<B> {
        match &mut self.inner {
            Some(c) => c,
            None => unreachable!("ControllerGuard used after into_inner"),
        }
    }
}

impl<B: CanBus> Drop for ControllerGuard<B> {
    fn drop(&mut self) {
        if let Some(c) = &mut self.inner {
            if c.phase() != LoopPhase::Disabled {
                if std::thread::panicking() {
                    tracing::error!("panic in the control loop: disabling motors");
                }
                if let Err(e) = c.shutdown(self.last_now) {
                    tracing::error!("disable on drop incomplete: {e}");
                }
            }
        }
    }
}

/// Status published by a spawned loop after each cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopStatus {
    /// The last step's report (`None` if it failed).
    pub report: Option<StepReport>,
    /// Bus counters.
    pub stats: BusStats,
    /// Per-motor health.
    pub health: Vec<MotorHealth>,
}

struct Shared {
    estimate: Mutex<Option<HandEstimate>>,
    stop: AtomicBool,
    status: Mutex<Option<LoopStatus>>,
}

/// Handle to a loop running on its own thread.
pub struct LoopHandle<B: CanBus> {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<Result<Controller<B>, ControlError>>>,
}

impl<B: CanBus> LoopHandle<B> {
    /// Hands the loop a new estimate (the latest one wins).
    pub fn submit(&self, estimate: HandEstimate) {
        if let Ok(mut e) = self.shared.estimate.lock() {
            *e = Some(estimate);
        }
    }

    /// The status after the last cycle.
    pub fn status(&self) -> Option<LoopStatus> {
        self.shared.status.lock().ok().and_then(|s| s.clone())
    }

    /// Whether the loop thread has ended (stopped, interrupted or failed).
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Stops the loop (disabling the motors) and returns the controller.
    pub fn stop(mut self) -> Result<Controller<B>, ControlError> {
        self.join()
    }

    fn join(&mut self) -> Result<Controller<B>, ControlError> {
        self.shared.stop.store(true, Ordering::SeqCst);
        match self.thread.take() {
            Some(t) => match t.join() {
                Ok(r) => r,
                Err(_) => Err(ControlError::Disabled),
            },
            None => Err(ControlError::Disabled),
        }
    }
}

impl<B: CanBus> Drop for LoopHandle<B> {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.join();
        }
    }
}
