//! A simulated bus with simulated motors, for tests and the demo.
//!
//! Each motor is an inertia with viscous damping, driven by a torque:
//! - MIT drives follow the bgkatz firmware: enter/exit/zero frames, the PD law
//!   `τ = Kp·(p_des − p) + Kd·(v_des − v) + τ_ff` with the gains the host sent (after the
//!   same fixed-point quantisation), torque saturated to the model's range, a reply to every
//!   frame addressed to them, and the command zeroed (Kp = Kd = τ_ff = 0, i.e. limp) when
//!   the bus has been quiet for `quiet_timeout_ms`.
//! - CiA 402 drives implement NMT, expedited SDO on an object dictionary, RPDO1/TPDO1 (TPDO1
//!   on SYNC), the controlword state machine, cyclic synchronous position with their own PD
//!   loop, and a fault (EMCY 0x8130, power stage off) when RPDOs stop for the timeout.
//!
//! Physics advances in fixed 250 µs steps to whatever `now` the caller passes, so a test is
//! deterministic and runs faster than real time.

use std::collections::{HashMap, VecDeque};
use std::time::Duration;

use crate::config::{MitRanges, MotorConfig, RobotHand};
use crate::frame::{CanFrame, FrameKind};
use crate::protocol::MotorCommand;
use crate::protocol::canopen::{self, Cia402State, NmtCommand, NmtState, SdoRequest, object};
use crate::protocol::mit::{self, MitReply, Special};
use crate::transport::{BusError, CanBus};

/// Physics time step.
pub const SIM_STEP: Duration = Duration::from_micros(250);

/// Physical parameters shared by simulated motors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plant {
    /// Inertia, kg·m².
    pub inertia: f32,
    /// Viscous damping, N·m·s/rad.
    pub damping: f32,
}

impl Plant {
    fn step(&self, pos: &mut f32, vel: &mut f32, torque: f32, dt: f32) {
        // Semi-implicit Euler: stable for the stiff PD gains used here at 250 µs.
        let acc = (torque - self.damping * *vel) / self.inertia;
        *vel += acc * dt;
        *pos += *vel * dt;
    }
}

/// A simulated MIT-mode drive.
#[derive(Clone, Debug)]
pub struct SimMitMotor {
    /// CAN id.
    pub id: u16,
    reply_id: u16,
    ranges: MitRanges,
    plant: Plant,
    quiet_timeout: Duration,
    reply_len: usize,
    /// True (physical) shaft position, rad.
    pub position: f32,
    /// True shaft velocity, rad/s.
    pub velocity: f32,
    zero_offset: f32,
    /// In motor mode (else rest mode: no torque, commands ignored).
    pub motor_mode: bool,
    /// The command being followed (as quantised by the fixed-point packing).
    pub command: MotorCommand,
    torque: f32,
    last_rx: Duration,
    /// Times the quiet-bus timeout zeroed the command.
    pub timeouts: u32,
    /// Commands received.
    pub commands_received: u64,
}

impl SimMitMotor {
    /// A drive at rest at `position` (rad).
    pub fn new(
        id: u16,
        reply_id: u16,
        ranges: MitRanges,
        plant: Plant,
        quiet_timeout: Duration,
        reply_len: usize,
        position: f32,
    ) -> Self {
        Self {
            id,
            reply_id,
            ranges,
            plant,
            quiet_timeout,
            reply_len,
            position,
            velocity: 0.0,
            zero_offset: 0.0,
            motor_mode: false,
            command: MotorCommand::default(),
            torque: 0.0,
            last_rx: Duration::ZERO,
            timeouts: 0,
            commands_received: 0,
        }
    }

    /// Position as the drive reports it (after zeroing), rad.
    pub fn reported_position(&self) -> f32 {
        self.position - self.zero_offset
    }

    fn receive(&mut self, now: Duration, f: &CanFrame, rx: &mut VecDeque<CanFrame>) {
        if !f.is_standard_data(self.id as u32) || f.len() != 8 {
            return;
        }
        let mut d = [0u8; 8];
        d.copy_from_slice(f.data());
        self.last_rx = now;
        match mit::special(&d) {
            Some(Special::EnterMotorMode) => {
                self.motor_mode = true;
                self.command = MotorCommand::default();
            }
            Some(Special::ExitMotorMode) => {
                self.motor_mode = false;
                self.command = MotorCommand::default();
            }
            Some(Special::SetZero) => self.zero_offset = self.position,
            None => {
                if self.motor_mode {
                    self.command = mit::decode_command(&self.ranges, &d);
                    self.commands_received += 1;
                }
            }
        }
        let reply = MitReply {
            motor_id: self.id as u8,
            position: self.reported_position(),
            velocity: self.velocity,
            torque: self.torque,
            temperature: Some(30),
            error_code: Some(0),
        };
        let (bytes, len) = mit::encode_reply(&self.ranges, &reply, self.reply_len);
        if let Ok(fr) = CanFrame::new(self.reply_id as u32, &bytes[..len]) {
            rx.push_back(fr);
        }
    }

    fn physics(&mut self, now: Duration, dt: f32) {
        if self.motor_mode
            && now.saturating_sub(self.last_rx) > self.quiet_timeout
            && self.command != MotorCommand::default()
        {
            // Firmware behaviour: a quiet bus zeroes the command, the joint goes limp.
            self.command = MotorCommand::default();
            self.timeouts += 1;
        }
        let c = &self.command;
        self.torque = if self.motor_mode {
            let p = self.reported_position();
            (c.kp * (c.position - p) + c.kd * (c.velocity - self.velocity) + c.torque_ff)
                .clamp(self.ranges.torque.min, self.ranges.torque.max)
        } else {
            0.0
        };
        self.plant
            .step(&mut self.position, &mut self.velocity, self.torque, dt);
    }
}

/// A simulated CiA 402 drive.
#[derive(Clone, Debug)]
pub struct SimCia402Drive {
    /// Node id.
    pub node: u8,
    counts_per_rad: f64,
    plant: Plant,
    kp: f32,
    kd: f32,
    max_torque: f32,
    quiet_timeout: Duration,
    /// NMT state.
    pub nmt: NmtState,
    /// CiA 402 state.
    pub state: Cia402State,
    od: HashMap<(u16, u8), u32>,
    mode: u8,
    last_cw: u16,
    /// Target, encoder counts.
    pub target: i32,
    /// True shaft position, rad.
    pub position: f32,
    /// True shaft velocity, rad/s.
    pub velocity: f32,
    last_rpdo: Duration,
    /// Error code of the last fault (0 = none).
    pub error_code: u16,
    /// SDO requests served.
    pub sdo_count: u32,
}

impl SimCia402Drive {
    /// A drive, pre-operational and switch-on-disabled, at `position` (rad). Its boot-up
    /// heartbeat is queued on `rx`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        node: u8,
        counts_per_rad: f64,
        plant: Plant,
        kp: f32,
        kd: f32,
        quiet_timeout: Duration,
        position: f32,
    ) -> Self {
        let n = node as u32;
        let mut od = HashMap::new();
        od.insert((object::RPDO1_COMM, 1), 0x200 + n);
        od.insert((object::RPDO1_COMM, 2), 0xFF);
        od.insert((object::TPDO1_COMM, 1), 0x180 + n);
        od.insert((object::TPDO1_COMM, 2), 1);
        od.insert((object::RPDO1_MAP, 0), 2);
        od.insert((object::RPDO1_MAP, 1), 0x6040_0010);
        od.insert((object::RPDO1_MAP, 2), 0x607A_0020);
        od.insert((object::TPDO1_MAP, 0), 2);
        od.insert((object::TPDO1_MAP, 1), 0x6041_0010);
        od.insert((object::TPDO1_MAP, 2), 0x6064_0020);
        od.insert((object::PROFILE_VELOCITY, 0), 0);
        od.insert((0x1017, 0), 0);
        Self {
            node,
            counts_per_rad,
            plant,
            kp,
            kd,
            max_torque: 50.0,
            quiet_timeout,
            nmt: NmtState::PreOperational,
            state: Cia402State::SwitchOnDisabled,
            od,
            mode: 0,
            last_cw: 0,
            target: 0,
            position,
            velocity: 0.0,
            last_rpdo: Duration::ZERO,
            error_code: 0,
            sdo_count: 0,
        }
    }

    fn counts(&self) -> i32 {
        (self.position as f64 * self.counts_per_rad).round() as i32
    }

    /// The statusword the drive would report.
    pub fn statusword(&self) -> u16 {
        let mut sw = self.state.statusword_bits() | 0x0200; // bit 9: remote
        if self.state == Cia402State::OperationEnabled {
            let err = (self.target as f64 / self.counts_per_rad) as f32 - self.position;
            if err.abs() < 0.01 {
                sw |= 0x0400; // target reached
            }
            if self.mode == canopen::MODE_CSP {
                sw |= 0x1000; // drive follows the command value
            }
        }
        sw
    }

    fn apply_controlword(&mut self, now: Duration, cw: u16) {
        use Cia402State::*;
        let rising_reset = cw & 0x80 != 0 && self.last_cw & 0x80 == 0;
        self.last_cw = cw;
        if self.state == Fault {
            if rising_reset {
                self.state = SwitchOnDisabled;
                self.error_code = 0;
            }
            return;
        }
        let low = cw & 0x0F;
        let next = match (self.state, low) {
            (_, x) if x & 0x02 == 0 => SwitchOnDisabled, // disable voltage
            (OperationEnabled, x) if x & 0x06 == 0x02 => QuickStopActive,
            (_, x) if x & 0x06 == 0x02 => SwitchOnDisabled,
            (SwitchOnDisabled, 0x06) | (SwitchOnDisabled, 0x0E) => ReadyToSwitchOn,
            (ReadyToSwitchOn | SwitchedOn | OperationEnabled, 0x06)
            | (ReadyToSwitchOn | SwitchedOn | OperationEnabled, 0x0E) => ReadyToSwitchOn,
            (ReadyToSwitchOn, 0x07) => SwitchedOn,
            (OperationEnabled, 0x07) => SwitchedOn,
            (SwitchedOn, 0x0F) => OperationEnabled,
            (s, _) => s,
        };
        if next == OperationEnabled && self.state != OperationEnabled {
            // Start from the present position: a CSP drive never jumps on enable.
            self.target = self.counts();
            self.last_rpdo = now;
        }
        self.state = next;
    }

    fn fault(&mut self, code: u16, rx: &mut VecDeque<CanFrame>) {
        self.state = Cia402State::Fault;
        self.error_code = code;
        rx.push_back(canopen::emcy(self.node, code, 0x11));
    }

    fn receive(&mut self, now: Duration, f: &CanFrame, rx: &mut VecDeque<CanFrame>) {
        if f.is_extended() || f.kind() != FrameKind::Data {
            return;
        }
        let n = self.node as u32;
        let id = f.id();
        let d = f.data();
        if id == 0x000 && d.len() == 2 && (d[1] == self.node || d[1] == 0) {
            match NmtCommand::from_byte(d[0]) {
                Some(NmtCommand::Start) => self.nmt = NmtState::Operational,
                Some(NmtCommand::Stop) => self.nmt = NmtState::Stopped,
                Some(NmtCommand::PreOperational) => self.nmt = NmtState::PreOperational,
                Some(NmtCommand::ResetNode) | Some(NmtCommand::ResetCommunication) => {
                    let keep = (self.position, self.velocity);
                    *self = Self::new(
                        self.node,
                        self.counts_per_rad,
                        self.plant,
                        self.kp,
                        self.kd,
                        self.quiet_timeout,
                        keep.0,
                    );
                    self.velocity = keep.1;
                    rx.push_back(canopen::heartbeat(self.node, NmtState::BootUp));
                }
                None => {}
            }
            return;
        }
        if self.nmt == NmtState::Stopped {
            return;
        }
        if id == 0x600 + n {
            self.sdo_count += 1;
            let Ok(req) = canopen::parse_sdo_request(f) else {
                rx.push_back(canopen::sdo_abort(self.node, 0, 0, 0x0504_0001, true));
                return;
            };
            match req {
                SdoRequest::Download {
                    index, sub, value, ..
                } => {
                    let known = self.od.contains_key(&(index, sub))
                        || matches!(
                            index,
                            object::CONTROLWORD
                                | object::MODES_OF_OPERATION
                                | object::TARGET_POSITION
                        );
                    if !known {
                        rx.push_back(canopen::sdo_abort(
                            self.node,
                            index,
                            sub,
                            canopen::ABORT_NO_OBJECT,
                            true,
                        ));
                        return;
                    }
                    match index {
                        object::CONTROLWORD => self.apply_controlword(now, value as u16),
                        object::MODES_OF_OPERATION => {
                            if value != canopen::MODE_CSP as u32
                                && value != canopen::MODE_PROFILE_POSITION as u32
                            {
                                rx.push_back(canopen::sdo_abort(
                                    self.node,
                                    index,
                                    sub,
                                    canopen::ABORT_VALUE_RANGE,
                                    true,
                                ));
                                return;
                            }
                            self.mode = value as u8;
                        }
                        object::TARGET_POSITION => self.target = value as i32,
                        _ => {
                            // PDO parameters may only change in pre-operational.
                            if (0x1400..0x1C00).contains(&index)
                                && self.nmt == NmtState::Operational
                            {
                                rx.push_back(canopen::sdo_abort(
                                    self.node,
                                    index,
                                    sub,
                                    canopen::ABORT_DEVICE_STATE,
                                    true,
                                ));
                                return;
                            }
                            self.od.insert((index, sub), value);
                        }
                    }
                    rx.push_back(canopen::sdo_download_ack(self.node, index, sub));
                }
                SdoRequest::Upload { index, sub } => {
                    let v = match (index, sub) {
                        (object::STATUSWORD, 0) => Some((self.statusword() as u32, 2)),
                        (object::MODES_OF_OPERATION_DISPLAY, 0)
                        | (object::MODES_OF_OPERATION, 0) => Some((self.mode as u32, 1)),
                        (object::POSITION_ACTUAL, 0) => Some((self.counts() as u32, 4)),
                        (object::CONTROLWORD, 0) => Some((self.last_cw as u32, 2)),
                        k => self.od.get(&k).map(|v| (*v, 4)),
                    };
                    match v {
                        Some((v, size)) => {
                            rx.push_back(canopen::sdo_upload_reply(self.node, index, sub, v, size))
                        }
                        None => rx.push_back(canopen::sdo_abort(
                            self.node,
                            index,
                            sub,
                            canopen::ABORT_NO_OBJECT,
                            true,
                        )),
                    }
                }
                SdoRequest::Abort { .. } => {}
            }
            return;
        }
        if self.nmt != NmtState::Operational {
            return;
        }
        let rpdo_valid = self
            .od
            .get(&(object::RPDO1_COMM, 1))
            .is_some_and(|v| v & 0x8000_0000 == 0);
        if id == 0x200 + n && rpdo_valid {
            if let Ok((cw, target)) = canopen::parse_rpdo1(f) {
                self.last_rpdo = now;
                self.apply_controlword(now, cw);
                if self.state == Cia402State::OperationEnabled && self.mode == canopen::MODE_CSP {
                    self.target = target;
                }
            }
            return;
        }
        let tpdo_valid = self
            .od
            .get(&(object::TPDO1_COMM, 1))
            .is_some_and(|v| v & 0x8000_0000 == 0);
        if id == 0x080 && d.is_empty() && tpdo_valid {
            rx.push_back(canopen::tpdo1(self.node, self.statusword(), self.counts()));
        }
    }

    fn physics(&mut self, now: Duration, dt: f32, rx: &mut VecDeque<CanFrame>) {
        let torque = if self.state == Cia402State::OperationEnabled {
            if now.saturating_sub(self.last_rpdo) > self.quiet_timeout {
                self.fault(0x8130, rx); // life guard / heartbeat error
                0.0
            } else {
                let goal = (self.target as f64 / self.counts_per_rad) as f32;
                (self.kp * (goal - self.position) - self.kd * self.velocity)
                    .clamp(-self.max_torque, self.max_torque)
            }
        } else {
            0.0
        };
        self.plant
            .step(&mut self.position, &mut self.velocity, torque, dt);
    }
}

/// A simulated node on the bus.
#[derive(Clone, Debug)]
pub enum SimNode {
    /// MIT-mode drive.
    Mit(SimMitMotor),
    /// CiA 402 drive.
    Cia402(SimCia402Drive),
}

impl SimNode {
    /// True shaft position, rad.
    pub fn position(&self) -> f32 {
        match self {
            SimNode::Mit(m) => m.reported_position(),
            SimNode::Cia402(d) => d.position,
        }
    }
}

/// The simulated bus.
#[derive(Clone, Debug)]
pub struct SimBus {
    time: Duration,
    nodes: Vec<SimNode>,
    rx: VecDeque<CanFrame>,
    /// Every frame sent by the host, with its time (for tests).
    pub sent: Vec<(Duration, CanFrame)>,
    /// Keep `sent` (on by default; off for long demos).
    pub record: bool,
}

impl SimBus {
    /// An empty bus.
    pub fn new() -> Self {
        Self {
            time: Duration::ZERO,
            nodes: Vec::new(),
            rx: VecDeque::new(),
            sent: Vec::new(),
            record: true,
        }
    }

    /// A bus with one simulated motor per joint of `hand`, each starting at the joint's
    /// `home_deg` plus `start_offset_deg` (to show that enabling starts from where the hand is).
    pub fn for_hand(hand: &RobotHand, start_offset_deg: f32) -> Self {
        let mut bus = Self::new();
        let s = &hand.simulation;
        let plant = Plant {
            inertia: s.inertia,
            damping: s.damping,
        };
        let quiet = Duration::from_millis(s.quiet_timeout_ms as u64);
        for j in &hand.joints {
            let start = j.motor_rad(j.limits.clamp(j.home_deg + start_offset_deg));
            match &j.motor {
                MotorConfig::Mit {
                    motor_id, ranges, ..
                } => bus.add(SimNode::Mit(SimMitMotor::new(
                    *motor_id,
                    hand.bus.mit_reply_id,
                    *ranges,
                    plant,
                    quiet,
                    s.reply_len as usize,
                    start,
                ))),
                MotorConfig::Canopen {
                    node_id,
                    counts_per_rad,
                } => {
                    bus.add(SimNode::Cia402(SimCia402Drive::new(
                        *node_id,
                        *counts_per_rad,
                        plant,
                        s.drive_kp,
                        s.drive_kd,
                        quiet,
                        start,
                    )));
                    bus.rx
                        .push_back(canopen::heartbeat(*node_id, NmtState::BootUp));
                }
            }
        }
        bus
    }

    /// Adds a node.
    pub fn add(&mut self, node: SimNode) {
        self.nodes.push(node);
    }

    /// The nodes, in the order added (for a hand: joint order).
    pub fn nodes(&self) -> &[SimNode] {
        &self.nodes
    }

    /// The nodes, mutably (tests push a joint, say).
    pub fn nodes_mut(&mut self) -> &mut [SimNode] {
        &mut self.nodes
    }

    /// The simulation clock.
    pub fn time(&self) -> Duration {
        self.time
    }

    /// Runs the physics up to `to`.
    pub fn advance(&mut self, to: Duration) {
        let dt = SIM_STEP.as_secs_f32();
        while self.time + SIM_STEP <= to {
            self.time += SIM_STEP;
            for n in &mut self.nodes {
                match n {
                    SimNode::Mit(m) => m.physics(self.time, dt),
                    SimNode::Cia402(d) => d.physics(self.time, dt, &mut self.rx),
                }
            }
        }
    }
}

impl Default for SimBus {
    fn default() -> Self {
        Self::new()
    }
}

impl CanBus for SimBus {
    fn send(&mut self, now: Duration, frame: &CanFrame) -> Result<(), BusError> {
        self.advance(now);
        if self.record {
            self.sent.push((now, *frame));
        }
        for n in &mut self.nodes {
            match n {
                SimNode::Mit(m) => m.receive(now, frame, &mut self.rx),
                SimNode::Cia402(d) => d.receive(now, frame, &mut self.rx),
            }
        }
        Ok(())
    }

    fn try_recv(&mut self, now: Duration) -> Result<Option<CanFrame>, BusError> {
        self.advance(now);
        Ok(self.rx.pop_front())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Span;
    use crate::protocol::canopen::controlword;

    const R: MitRanges = MitRanges {
        position: Span::new(-12.5, 12.5),
        velocity: Span::new(-50.0, 50.0),
        kp: Span::new(0.0, 500.0),
        kd: Span::new(0.0, 5.0),
        torque: Span::new(-18.0, 18.0),
    };
    const PLANT: Plant = Plant {
        inertia: 0.002,
        damping: 0.02,
    };

    fn cmd(p: f32) -> CanFrame {
        let c = MotorCommand {
            position: p,
            velocity: 0.0,
            kp: 20.0,
            kd: 0.5,
            torque_ff: 0.0,
        };
        CanFrame::standard8(1, mit::encode_command(&R, &c).unwrap())
    }

    #[test]
    fn mit_motor_follows_pd_and_goes_limp_on_a_quiet_bus() {
        let mut bus = SimBus::new();
        bus.add(SimNode::Mit(SimMitMotor::new(
            1,
            0x7F,
            R,
            PLANT,
            Duration::from_millis(50),
            8,
            0.0,
        )));
        let mut t = Duration::ZERO;
        bus.send(t, &CanFrame::standard8(1, mit::ENTER_MOTOR_MODE))
            .unwrap();
        let reply = bus.try_recv(t).unwrap().unwrap();
        assert_eq!((reply.id(), reply.data()[0], reply.len()), (0x7F, 1, 8));
        for _ in 0..150 {
            t += Duration::from_micros(6667);
            bus.send(t, &cmd(1.0)).unwrap();
            while bus.try_recv(t).unwrap().is_some() {}
        }
        let SimNode::Mit(m) = &bus.nodes()[0] else {
            unreachable!()
        };
        assert!(
            (m.position - 1.0).abs() < 0.002,
            "PD settles on the command: {}",
            m.position
        );
        // Quiet bus: after the timeout the command is zeroed and nothing holds the joint.
        bus.advance(t + Duration::from_millis(49));
        let SimNode::Mit(m) = &bus.nodes()[0] else {
            unreachable!()
        };
        assert_eq!(m.timeouts, 0);
        bus.advance(t + Duration::from_millis(60));
        let SimNode::Mit(m) = &bus.nodes()[0] else {
            unreachable!()
        };
        assert_eq!((m.timeouts, m.command), (1, MotorCommand::default()));
    }

    #[test]
    fn mit_motor_ignores_commands_in_rest_mode_and_zeroes() {
        let mut bus = SimBus::new();
        bus.add(SimNode::Mit(SimMitMotor::new(
            1,
            0,
            R,
            PLANT,
            Duration::from_millis(50),
            6,
            0.3,
        )));
        bus.send(Duration::ZERO, &cmd(1.0)).unwrap();
        assert_eq!(bus.try_recv(Duration::ZERO).unwrap().unwrap().len(), 6);
        let SimNode::Mit(m) = &bus.nodes()[0] else {
            unreachable!()
        };
        assert_eq!(m.commands_received, 0);
        bus.send(Duration::ZERO, &CanFrame::standard8(1, mit::SET_ZERO))
            .unwrap();
        let r = bus.try_recv(Duration::ZERO).unwrap().unwrap();
        let dec = mit::decode_reply(&R, r.id(), r.data()).unwrap();
        assert!(dec.position.abs() <= mit::lsb(R.position, 16));
    }

    #[test]
    fn cia402_drive_walks_the_state_machine() {
        let mut bus = SimBus::new();
        bus.add(SimNode::Cia402(SimCia402Drive::new(
            10,
            1000.0,
            PLANT,
            20.0,
            0.5,
            Duration::from_millis(100),
            0.25,
        )));
        let t = Duration::ZERO;
        let st = |bus: &SimBus| match &bus.nodes()[0] {
            SimNode::Cia402(d) => d.state,
            _ => unreachable!(),
        };
        // PDOs are ignored before NMT start.
        bus.send(t, &canopen::rpdo1(10, controlword::SHUTDOWN, 0))
            .unwrap();
        assert_eq!(st(&bus), Cia402State::SwitchOnDisabled);
        bus.send(t, &canopen::sdo_download(10, 0x6060, 0, 8, 1))
            .unwrap();
        assert_eq!(
            canopen::parse_sdo_response(&bus.try_recv(t).unwrap().unwrap()).unwrap(),
            canopen::SdoResponse::DownloadAck {
                index: 0x6060,
                sub: 0
            }
        );
        bus.send(t, &canopen::sdo_upload(10, 0x9999, 0)).unwrap();
        assert!(matches!(
            canopen::parse_sdo_response(&bus.try_recv(t).unwrap().unwrap()).unwrap(),
            canopen::SdoResponse::Abort {
                code: canopen::ABORT_NO_OBJECT,
                ..
            }
        ));
        bus.send(t, &canopen::nmt(NmtCommand::Start, 10)).unwrap();
        // Switch on straight from "switch on disabled" is not a valid transition.
        bus.send(t, &canopen::rpdo1(10, controlword::SWITCH_ON, 0))
            .unwrap();
        assert_eq!(st(&bus), Cia402State::SwitchOnDisabled);
        for (cw, want) in [
            (controlword::SHUTDOWN, Cia402State::ReadyToSwitchOn),
            (controlword::SWITCH_ON, Cia402State::SwitchedOn),
            (controlword::ENABLE_OPERATION, Cia402State::OperationEnabled),
        ] {
            bus.send(t, &canopen::rpdo1(10, cw, 250)).unwrap();
            assert_eq!(st(&bus), want);
        }
        bus.send(t, &canopen::sync()).unwrap();
        let (sw, pos) = canopen::parse_tpdo1(&bus.try_recv(t).unwrap().unwrap()).unwrap();
        assert_eq!(
            (Cia402State::from_statusword(sw), pos),
            (Some(Cia402State::OperationEnabled), 250)
        );
        // No RPDO for longer than the timeout → fault with EMCY.
        bus.advance(Duration::from_millis(150));
        assert_eq!(st(&bus), Cia402State::Fault);
        let e = bus.try_recv(bus.time()).unwrap().unwrap();
        assert_eq!((e.id(), e.data()[0], e.data()[1]), (0x08A, 0x30, 0x81));
        bus.send(bus.time(), &canopen::rpdo1(10, controlword::FAULT_RESET, 0))
            .unwrap();
        assert_eq!(st(&bus), Cia402State::SwitchOnDisabled);
    }
}
