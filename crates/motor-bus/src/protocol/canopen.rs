//! CANopen (CiA 301) with the CiA 402 drive profile, in cyclic synchronous position mode.
//!
//! Identifiers (predefined connection set): NMT 0x000, SYNC 0x080, EMCY 0x080+node,
//! TPDO1–4 0x180/0x280/0x380/0x480+node, RPDO1–4 0x200/0x300/0x400/0x500+node,
//! SDO response 0x580+node, SDO request 0x600+node, heartbeat 0x700+node.
//!
//! The driver maps RPDO1 = controlword (0x6040, 16 bit) + target position (0x607A, INT32) and
//! TPDO1 = statusword (0x6041) + actual position (0x6064), both little-endian, sets mode 8
//! (cyclic synchronous position) through expedited SDO downloads, checks it with an SDO upload
//! of 0x6061, starts the node and walks the controlword state machine
//! shutdown (0x06) → switch on (0x07) → enable operation (0x0F), resetting a fault (0x80) first.

use std::time::Duration;

use crate::frame::CanFrame;
use crate::protocol::{EnableStatus, MotorCommand, MotorFeedback, MotorProtocol, ProtocolError};

pub use crate::protocol::sdo_abort::{
    ABORT_DEVICE_STATE, ABORT_NO_OBJECT, ABORT_VALUE_RANGE, abort_text,
};

/// NMT command specifiers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum NmtCommand {
    /// Start remote node (→ operational).
    Start = 0x01,
    /// Stop remote node.
    Stop = 0x02,
    /// Enter pre-operational.
    PreOperational = 0x80,
    /// Reset node.
    ResetNode = 0x81,
    /// Reset communication.
    ResetCommunication = 0x82,
}

impl NmtCommand {
    /// From the command byte.
    pub fn from_byte(b: u8) -> Option<Self> {
        Some(match b {
            0x01 => Self::Start,
            0x02 => Self::Stop,
            0x80 => Self::PreOperational,
            0x81 => Self::ResetNode,
            0x82 => Self::ResetCommunication,
            _ => return None,
        })
    }
}

/// NMT state as sent in the heartbeat.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum NmtState {
    /// Boot-up message.
    BootUp = 0x00,
    /// Stopped.
    Stopped = 0x04,
    /// Operational (PDOs active).
    Operational = 0x05,
    /// Pre-operational (SDO only).
    PreOperational = 0x7F,
}

/// Controlword commands (object 0x6040).
pub mod controlword {
    /// Shutdown: → ready to switch on (power stage off).
    pub const SHUTDOWN: u16 = 0x0006;
    /// Switch on: → switched on.
    pub const SWITCH_ON: u16 = 0x0007;
    /// Enable operation: → operation enabled.
    pub const ENABLE_OPERATION: u16 = 0x000F;
    /// Disable voltage: → switch on disabled.
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    /// Quick stop.
    pub const QUICK_STOP: u16 = 0x0002;
    /// Fault reset (rising edge of bit 7).
    pub const FAULT_RESET: u16 = 0x0080;
}

/// Object indices used here.
pub mod object {
    /// Controlword.
    pub const CONTROLWORD: u16 = 0x6040;
    /// Statusword.
    pub const STATUSWORD: u16 = 0x6041;
    /// Modes of operation.
    pub const MODES_OF_OPERATION: u16 = 0x6060;
    /// Modes of operation display.
    pub const MODES_OF_OPERATION_DISPLAY: u16 = 0x6061;
    /// Position actual value.
    pub const POSITION_ACTUAL: u16 = 0x6064;
    /// Target position.
    pub const TARGET_POSITION: u16 = 0x607A;
    /// Profile velocity.
    pub const PROFILE_VELOCITY: u16 = 0x6081;
    /// RPDO1 communication parameters.
    pub const RPDO1_COMM: u16 = 0x1400;
    /// RPDO1 mapping.
    pub const RPDO1_MAP: u16 = 0x1600;
    /// TPDO1 communication parameters.
    pub const TPDO1_COMM: u16 = 0x1800;
    /// TPDO1 mapping.
    pub const TPDO1_MAP: u16 = 0x1A00;
}

/// Mode of operation: cyclic synchronous position.
pub const MODE_CSP: u8 = 8;
/// Mode of operation: profile position.
pub const MODE_PROFILE_POSITION: u8 = 1;

/// CiA 402 drive states, decoded from the statusword.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cia402State {
    /// Not ready to switch on (mask 0x4F, value 0x00).
    NotReadyToSwitchOn,
    /// Switch on disabled (0x4F, 0x40).
    SwitchOnDisabled,
    /// Ready to switch on (0x6F, 0x21).
    ReadyToSwitchOn,
    /// Switched on (0x6F, 0x23).
    SwitchedOn,
    /// Operation enabled (0x6F, 0x27).
    OperationEnabled,
    /// Quick stop active (0x6F, 0x07).
    QuickStopActive,
    /// Fault reaction active (0x4F, 0x0F).
    FaultReactionActive,
    /// Fault (0x4F, 0x08).
    Fault,
}

impl Cia402State {
    /// Decodes a statusword; `None` for a bit pattern no state has.
    pub fn from_statusword(sw: u16) -> Option<Self> {
        Some(match (sw & 0x4F, sw & 0x6F) {
            (0x00, _) => Self::NotReadyToSwitchOn,
            (0x40, _) => Self::SwitchOnDisabled,
            (_, 0x21) => Self::ReadyToSwitchOn,
            (_, 0x23) => Self::SwitchedOn,
            (_, 0x27) => Self::OperationEnabled,
            (_, 0x07) => Self::QuickStopActive,
            (0x0F, _) => Self::FaultReactionActive,
            (0x08, _) => Self::Fault,
            _ => return None,
        })
    }

    /// The statusword bits that identify the state (bit 4 voltage enabled set when powered).
    pub fn statusword_bits(self) -> u16 {
        match self {
            Self::NotReadyToSwitchOn => 0x00,
            Self::SwitchOnDisabled => 0x40,
            Self::ReadyToSwitchOn => 0x21 | 0x10,
            Self::SwitchedOn => 0x23 | 0x10,
            Self::OperationEnabled => 0x27 | 0x10,
            Self::QuickStopActive => 0x07 | 0x10,
            Self::FaultReactionActive => 0x0F,
            Self::Fault => 0x08,
        }
    }
}

/// NMT frame.
pub fn nmt(cmd: NmtCommand, node: u8) -> CanFrame {
    frame(0x000, &[cmd as u8, node])
}

/// SYNC frame (no data).
pub fn sync() -> CanFrame {
    frame(0x080, &[])
}

/// Heartbeat frame of a node.
pub fn heartbeat(node: u8, state: NmtState) -> CanFrame {
    frame(0x700 + node as u32, &[state as u8])
}

/// EMCY frame: error code (LE), error register, 5 vendor bytes.
pub fn emcy(node: u8, code: u16, register: u8) -> CanFrame {
    let c = code.to_le_bytes();
    frame(0x080 + node as u32, &[c[0], c[1], register, 0, 0, 0, 0, 0])
}

fn frame(id: u32, data: &[u8]) -> CanFrame {
    // Callers pass ids below 0x800 and at most 8 bytes.
    CanFrame::new(id, data).unwrap_or_else(|_| CanFrame::standard8(0, [0; 8]))
}

/// Expedited SDO download of `size` (1–4) bytes of `value`: command 0x2F/0x2B/0x27/0x23.
pub fn sdo_download(node: u8, index: u16, sub: u8, value: u32, size: u8) -> CanFrame {
    let size = size.clamp(1, 4);
    let cmd = 0x23 | ((4 - size) << 2);
    let i = index.to_le_bytes();
    let v = value.to_le_bytes();
    let mut d = [cmd, i[0], i[1], sub, 0, 0, 0, 0];
    d[4..4 + size as usize].copy_from_slice(&v[..size as usize]);
    CanFrame::standard8(0x600 + node as u16, d)
}

/// SDO upload request (command 0x40).
pub fn sdo_upload(node: u8, index: u16, sub: u8) -> CanFrame {
    let i = index.to_le_bytes();
    CanFrame::standard8(0x600 + node as u16, [0x40, i[0], i[1], sub, 0, 0, 0, 0])
}

/// SDO download acknowledgement (0x60), as a drive sends it.
pub fn sdo_download_ack(node: u8, index: u16, sub: u8) -> CanFrame {
    let i = index.to_le_bytes();
    CanFrame::standard8(0x580 + node as u16, [0x60, i[0], i[1], sub, 0, 0, 0, 0])
}

/// Expedited SDO upload response with `size` bytes (0x4F/0x4B/0x47/0x43), as a drive sends it.
pub fn sdo_upload_reply(node: u8, index: u16, sub: u8, value: u32, size: u8) -> CanFrame {
    let size = size.clamp(1, 4);
    let cmd = 0x43 | ((4 - size) << 2);
    let i = index.to_le_bytes();
    let v = value.to_le_bytes();
    let mut d = [cmd, i[0], i[1], sub, 0, 0, 0, 0];
    d[4..4 + size as usize].copy_from_slice(&v[..size as usize]);
    CanFrame::standard8(0x580 + node as u16, d)
}

/// SDO abort (0x80) with a 32-bit abort code.
pub fn sdo_abort(node: u8, index: u16, sub: u8, code: u32, from_server: bool) -> CanFrame {
    let i = index.to_le_bytes();
    let c = code.to_le_bytes();
    let base = if from_server { 0x580 } else { 0x600 };
    CanFrame::standard8(
        base + node as u16,
        [0x80, i[0], i[1], sub, c[0], c[1], c[2], c[3]],
    )
}

/// A request a drive receives on 0x600+node (decoded by the simulator).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoRequest {
    /// Expedited download.
    Download {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Value (little-endian, `size` bytes).
        value: u32,
        /// 1–4 bytes.
        size: u8,
    },
    /// Upload request.
    Upload {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
    },
    /// Abort from the client.
    Abort {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Abort code.
        code: u32,
    },
}

/// A response the host receives on 0x580+node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoResponse {
    /// Download acknowledged.
    DownloadAck {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
    },
    /// Expedited upload data.
    Upload {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Value (little-endian).
        value: u32,
        /// Size in bytes, if indicated.
        size: Option<u8>,
    },
    /// Aborted.
    Abort {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Abort code.
        code: u32,
    },
}

fn sdo_fields(frame: &CanFrame) -> Result<([u8; 8], u16, u8), ProtocolError> {
    let d = frame.data();
    if d.len() != 8 {
        return Err(ProtocolError::BadReply {
            id: frame.id(),
            reason: format!("SDO frames are 8 bytes, got {}", d.len()),
        });
    }
    let mut a = [0u8; 8];
    a.copy_from_slice(d);
    Ok((a, u16::from_le_bytes([a[1], a[2]]), a[3]))
}

fn expedited_value(cmd: u8, a: &[u8; 8]) -> (u32, Option<u8>) {
    let raw = u32::from_le_bytes([a[4], a[5], a[6], a[7]]);
    if cmd & 0x01 != 0 {
        let size = 4 - ((cmd >> 2) & 0x3);
        let mask = if size == 4 {
            u32::MAX
        } else {
            (1u32 << (8 * size)) - 1
        };
        (raw & mask, Some(size))
    } else {
        (raw, None)
    }
}

/// Decodes an SDO request (0x600+node).
pub fn parse_sdo_request(frame: &CanFrame) -> Result<SdoRequest, ProtocolError> {
    let (a, index, sub) = sdo_fields(frame)?;
    let cmd = a[0];
    match cmd >> 5 {
        1 if cmd & 0x02 != 0 => {
            let (value, size) = expedited_value(cmd, &a);
            Ok(SdoRequest::Download {
                index,
                sub,
                value,
                size: size.unwrap_or(4),
            })
        }
        2 => Ok(SdoRequest::Upload { index, sub }),
        4 => Ok(SdoRequest::Abort {
            index,
            sub,
            code: u32::from_le_bytes([a[4], a[5], a[6], a[7]]),
        }),
        _ => Err(ProtocolError::BadReply {
            id: frame.id(),
            reason: format!("unsupported SDO command {cmd:#04X} (only expedited transfers)"),
        }),
    }
}

/// Decodes an SDO response (0x580+node).
pub fn parse_sdo_response(frame: &CanFrame) -> Result<SdoResponse, ProtocolError> {
    let (a, index, sub) = sdo_fields(frame)?;
    let cmd = a[0];
    match cmd >> 5 {
        3 => Ok(SdoResponse::DownloadAck { index, sub }),
        2 if cmd & 0x02 != 0 => {
            let (value, size) = expedited_value(cmd, &a);
            Ok(SdoResponse::Upload {
                index,
                sub,
                value,
                size,
            })
        }
        4 => Ok(SdoResponse::Abort {
            index,
            sub,
            code: u32::from_le_bytes([a[4], a[5], a[6], a[7]]),
        }),
        _ => Err(ProtocolError::BadReply {
            id: frame.id(),
            reason: format!("unsupported SDO response {cmd:#04X} (only expedited transfers)"),
        }),
    }
}

/// RPDO1: controlword + target position (6 bytes, little-endian).
pub fn rpdo1(node: u8, controlword: u16, target: i32) -> CanFrame {
    let c = controlword.to_le_bytes();
    let t = target.to_le_bytes();
    frame(0x200 + node as u32, &[c[0], c[1], t[0], t[1], t[2], t[3]])
}

/// Decodes RPDO1 data: (controlword, target).
pub fn parse_rpdo1(frame: &CanFrame) -> Result<(u16, i32), ProtocolError> {
    let d = frame.data();
    if d.len() != 6 {
        return Err(ProtocolError::BadReply {
            id: frame.id(),
            reason: format!("RPDO1 is 6 bytes, got {}", d.len()),
        });
    }
    Ok((
        u16::from_le_bytes([d[0], d[1]]),
        i32::from_le_bytes([d[2], d[3], d[4], d[5]]),
    ))
}

/// TPDO1: statusword + position actual value (6 bytes, little-endian).
pub fn tpdo1(node: u8, statusword: u16, position: i32) -> CanFrame {
    let s = statusword.to_le_bytes();
    let p = position.to_le_bytes();
    frame(0x180 + node as u32, &[s[0], s[1], p[0], p[1], p[2], p[3]])
}

/// Decodes TPDO1 data: (statusword, position).
pub fn parse_tpdo1(frame: &CanFrame) -> Result<(u16, i32), ProtocolError> {
    let d = frame.data();
    if d.len() != 6 {
        return Err(ProtocolError::BadReply {
            id: frame.id(),
            reason: format!("TPDO1 is 6 bytes, got {}", d.len()),
        });
    }
    Ok((
        u16::from_le_bytes([d[0], d[1]]),
        i32::from_le_bytes([d[2], d[3], d[4], d[5]]),
    ))
}

/// The SDO writes that configure a node for this driver: PDO mapping and CSP mode.
/// Each entry is (index, subindex, value, size in bytes).
pub fn configuration(node: u8) -> Vec<(u16, u8, u32, u8)> {
    let n = node as u32;
    use object::*;
    vec![
        (RPDO1_COMM, 1, 0x8000_0200 + n, 4), // RPDO1 invalid while remapping
        (RPDO1_MAP, 0, 0, 1),
        (RPDO1_MAP, 1, 0x6040_0010, 4), // controlword, 16 bit
        (RPDO1_MAP, 2, 0x607A_0020, 4), // target position, 32 bit
        (RPDO1_MAP, 0, 2, 1),
        (RPDO1_COMM, 2, 0xFF, 1), // asynchronous: act on receipt
        (RPDO1_COMM, 1, 0x200 + n, 4),
        (TPDO1_COMM, 1, 0x8000_0180 + n, 4),
        (TPDO1_MAP, 0, 0, 1),
        (TPDO1_MAP, 1, 0x6041_0010, 4), // statusword
        (TPDO1_MAP, 2, 0x6064_0020, 4), // position actual value
        (TPDO1_MAP, 0, 2, 1),
        (TPDO1_COMM, 2, 1, 1), // synchronous, every SYNC
        (TPDO1_COMM, 1, 0x180 + n, 4),
        (MODES_OF_OPERATION, 0, MODE_CSP as u32, 1),
    ]
}

/// Time between resends of an unanswered request during enable.
const RETRY: Duration = Duration::from_millis(100);
/// Sends of one request before the handshake gives up.
const TRIES: u32 = 5;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Idle,
    /// Sent configuration entry `step`, waiting for its ack.
    Config {
        step: usize,
    },
    /// Sent the 0x6061 upload, waiting for the value.
    Verify,
    /// Sent NMT start, waiting for the first TPDO1.
    Started,
    /// Sent this controlword, waiting for the state it leads to.
    Walk {
        cw: u16,
    },
    Enabled,
}

/// A CiA 402 drive.
#[derive(Clone, Debug)]
pub struct Cia402Motor {
    node: u8,
    counts_per_rad: f64,
    phase: Phase,
    sent_at: Duration,
    tries: u32,
    /// The request of the current phase was answered.
    answered: bool,
    uploaded: Option<u32>,
    state: Option<Cia402State>,
    position_counts: Option<i32>,
    last_target: i32,
    error_code: u16,
    last_heard: Option<Duration>,
}

impl Cia402Motor {
    /// A drive at `node`, with `counts_per_rad` encoder counts per motor radian.
    pub fn new(node: u8, counts_per_rad: f64) -> Self {
        Self {
            node,
            counts_per_rad,
            phase: Phase::Idle,
            sent_at: Duration::ZERO,
            tries: 0,
            answered: false,
            uploaded: None,
            state: None,
            position_counts: None,
            last_target: 0,
            error_code: 0,
            last_heard: None,
        }
    }

    /// The drive state from the last statusword.
    pub fn state(&self) -> Option<Cia402State> {
        self.state
    }

    /// Motor radians → encoder counts (rounded, saturating).
    pub fn counts(&self, rad: f32) -> i32 {
        let c = (rad as f64 * self.counts_per_rad).round();
        c.clamp(i32::MIN as f64, i32::MAX as f64) as i32
    }

    fn request(&self, out: &mut Vec<CanFrame>, retry: bool) {
        match self.phase {
            Phase::Config { step } => {
                let (i, s, v, n) = configuration(self.node)[step];
                out.push(sdo_download(self.node, i, s, v, n));
            }
            Phase::Verify => out.push(sdo_upload(self.node, object::MODES_OF_OPERATION_DISPLAY, 0)),
            Phase::Started => out.push(nmt(NmtCommand::Start, self.node)),
            Phase::Walk { cw } => {
                // Fault reset acts on a rising edge of bit 7: a resend needs a low first.
                if retry && cw == controlword::FAULT_RESET {
                    out.push(rpdo1(
                        self.node,
                        controlword::DISABLE_VOLTAGE,
                        self.last_target,
                    ));
                }
                out.push(rpdo1(self.node, cw, self.last_target));
            }
            Phase::Idle | Phase::Enabled => {}
        }
    }

    fn enter(&mut self, now: Duration, phase: Phase, out: &mut Vec<CanFrame>) {
        self.phase = phase;
        self.tries = 1;
        self.answered = false;
        self.sent_at = now;
        self.request(out, false);
    }

    fn stage(&self) -> &'static str {
        match self.phase {
            Phase::Config { .. } => "SDO configuration",
            Phase::Verify => "mode check (0x6061)",
            Phase::Started => "NMT start, waiting for TPDO1",
            Phase::Walk { .. } => "controlword state machine",
            Phase::Idle | Phase::Enabled => "idle",
        }
    }

    /// Next controlword on the way to operation enabled, from the current state.
    fn next_cw(state: Cia402State) -> Option<u16> {
        use Cia402State::*;
        match state {
            Fault => Some(controlword::FAULT_RESET),
            SwitchOnDisabled | NotReadyToSwitchOn | QuickStopActive => Some(controlword::SHUTDOWN),
            ReadyToSwitchOn => Some(controlword::SWITCH_ON),
            SwitchedOn => Some(controlword::ENABLE_OPERATION),
            OperationEnabled => None,
            FaultReactionActive => Some(controlword::DISABLE_VOLTAGE),
        }
    }

    /// From a known drive state: the next controlword, or done.
    fn walk(&mut self, now: Duration, out: &mut Vec<CanFrame>) -> EnableStatus {
        match self.state.and_then(Self::next_cw) {
            None if self.state.is_some() => {
                self.phase = Phase::Enabled;
                EnableStatus::Enabled
            }
            Some(cw) if self.phase != (Phase::Walk { cw }) => {
                self.enter(now, Phase::Walk { cw }, out);
                EnableStatus::Pending
            }
            _ => EnableStatus::Pending,
        }
    }
}

impl MotorProtocol for Cia402Motor {
    fn label(&self) -> String {
        format!("CiA 402 node {}", self.node)
    }

    fn begin_enable(&mut self, now: Duration, out: &mut Vec<CanFrame>) {
        out.push(nmt(NmtCommand::PreOperational, self.node));
        self.state = None;
        self.enter(now, Phase::Config { step: 0 }, out);
    }

    fn poll_enable(
        &mut self,
        now: Duration,
        out: &mut Vec<CanFrame>,
    ) -> Result<EnableStatus, ProtocolError> {
        let phase = self.phase;
        match phase {
            Phase::Idle => {
                self.begin_enable(now, out);
                return Ok(EnableStatus::Pending);
            }
            Phase::Enabled => return Ok(EnableStatus::Enabled),
            Phase::Config { step } if self.answered => {
                let next = if step + 1 < configuration(self.node).len() {
                    Phase::Config { step: step + 1 }
                } else {
                    Phase::Verify
                };
                self.enter(now, next, out);
                return Ok(EnableStatus::Pending);
            }
            Phase::Verify if self.answered => {
                let mode = self.uploaded.unwrap_or(0) as u8;
                if mode != MODE_CSP {
                    return Err(ProtocolError::UnexpectedValue {
                        node: self.node,
                        index: object::MODES_OF_OPERATION_DISPLAY,
                        sub: 0,
                        got: mode as u32,
                        expected: MODE_CSP as u32,
                    });
                }
                self.enter(now, Phase::Started, out);
                return Ok(EnableStatus::Pending);
            }
            Phase::Started if self.answered => {
                // Start the walk from where the drive is, so enabling never jumps.
                self.last_target = self.position_counts.unwrap_or(0);
                return Ok(self.walk(now, out));
            }
            Phase::Walk { .. } if self.walk(now, out) == EnableStatus::Enabled => {
                return Ok(EnableStatus::Enabled);
            }
            _ => {}
        }
        if now.saturating_sub(self.sent_at) >= RETRY {
            if self.tries >= TRIES {
                return Err(ProtocolError::NoAnswer {
                    motor: self.label(),
                    tries: self.tries,
                    stage: self.stage(),
                });
            }
            self.tries += 1;
            self.sent_at = now;
            self.request(out, true);
        }
        Ok(EnableStatus::Pending)
    }

    fn encode_command(
        &mut self,
        cmd: &MotorCommand,
        out: &mut Vec<CanFrame>,
    ) -> Result<(), ProtocolError> {
        if !cmd.position.is_finite() {
            return Err(ProtocolError::NonFinite("position"));
        }
        self.last_target = self.counts(cmd.position);
        out.push(rpdo1(
            self.node,
            controlword::ENABLE_OPERATION,
            self.last_target,
        ));
        Ok(())
    }

    fn handle_frame(&mut self, now: Duration, frame: &CanFrame) -> Result<bool, ProtocolError> {
        if frame.is_extended() || frame.kind() != crate::frame::FrameKind::Data {
            return Ok(false);
        }
        let n = self.node as u32;
        let id = frame.id();
        if id == 0x180 + n {
            let (sw, pos) = parse_tpdo1(frame)?;
            self.last_heard = Some(now);
            self.state = Cia402State::from_statusword(sw);
            self.position_counts = Some(pos);
            if self.phase == Phase::Started {
                self.answered = true;
            }
            if self.phase == Phase::Enabled && self.state != Some(Cia402State::OperationEnabled) {
                let code = self.error_code;
                self.phase = Phase::Idle;
                return Err(ProtocolError::DriveFault {
                    motor: format!("{} left operation enabled ({:?})", self.label(), self.state),
                    code,
                });
            }
            return Ok(true);
        }
        if id == 0x580 + n {
            self.last_heard = Some(now);
            match parse_sdo_response(frame)? {
                SdoResponse::Abort { index, sub, code } => {
                    return Err(ProtocolError::SdoAbort {
                        node: self.node,
                        index,
                        sub,
                        code,
                    });
                }
                SdoResponse::DownloadAck { index, sub } => {
                    if let Phase::Config { step } = self.phase {
                        let (i, s, _, _) = configuration(self.node)[step];
                        self.answered |= (i, s) == (index, sub);
                    }
                }
                SdoResponse::Upload { index, value, .. } => {
                    if self.phase == Phase::Verify && index == object::MODES_OF_OPERATION_DISPLAY {
                        self.uploaded = Some(value);
                        self.answered = true;
                    }
                }
            }
            return Ok(true);
        }
        if id == 0x080 + n {
            let d = frame.data();
            self.last_heard = Some(now);
            if d.len() >= 2 {
                self.error_code = u16::from_le_bytes([d[0], d[1]]);
                if self.error_code != 0 {
                    return Err(ProtocolError::DriveFault {
                        motor: self.label(),
                        code: self.error_code,
                    });
                }
            }
            return Ok(true);
        }
        if id == 0x700 + n {
            self.last_heard = Some(now);
            return Ok(true);
        }
        Ok(false)
    }

    fn feedback(&self) -> Option<MotorFeedback> {
        self.position_counts.map(|c| MotorFeedback {
            position: (c as f64 / self.counts_per_rad) as f32,
            velocity: None,
            torque: None,
            temperature: None,
            error_code: self.error_code,
        })
    }

    fn last_heard(&self) -> Option<Duration> {
        self.last_heard
    }

    fn disable_frames(&mut self, out: &mut Vec<CanFrame>) {
        // PDO first (fast path), SDO as a second route in case the PDO is not mapped, then
        // leave operational so the drive stops acting on PDOs.
        out.push(rpdo1(self.node, controlword::SHUTDOWN, self.last_target));
        out.push(sdo_download(
            self.node,
            object::CONTROLWORD,
            0,
            controlword::SHUTDOWN as u32,
            2,
        ));
        out.push(nmt(NmtCommand::PreOperational, self.node));
        self.phase = Phase::Idle;
    }

    fn wants_sync(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_nmt_sync_heartbeat() {
        // NMT start node 10: id 0x000, [cmd 0x01, node 0x0A].
        let f = nmt(NmtCommand::Start, 10);
        assert_eq!((f.id(), f.data()), (0x000, &[0x01, 0x0A][..]));
        assert_eq!(nmt(NmtCommand::PreOperational, 3).data(), &[0x80, 0x03]);
        assert_eq!(nmt(NmtCommand::ResetCommunication, 3).data(), &[0x82, 0x03]);
        let s = sync();
        assert_eq!((s.id(), s.len()), (0x080, 0));
        let h = heartbeat(10, NmtState::Operational);
        assert_eq!((h.id(), h.data()), (0x70A, &[0x05][..]));
    }

    #[test]
    fn golden_sdo() {
        // Download 0x6060:00 = 8, 1 byte → 0x2F; index LE 60 60; sub 00; data 08 00 00 00.
        let f = sdo_download(10, 0x6060, 0, 8, 1);
        assert_eq!(
            (f.id(), f.data()),
            (0x60A, &[0x2F, 0x60, 0x60, 0x00, 0x08, 0, 0, 0][..])
        );
        // Download 0x1600:01 = 0x60400010, 4 bytes → 0x23; data LE 10 00 40 60.
        let f = sdo_download(10, 0x1600, 1, 0x6040_0010, 4);
        assert_eq!(f.data(), &[0x23, 0x00, 0x16, 0x01, 0x10, 0x00, 0x40, 0x60]);
        // Controlword 0x6040 = 0x0006, 2 bytes → 0x2B; 3 bytes → 0x27.
        assert_eq!(
            sdo_download(1, 0x6040, 0, 6, 2).data(),
            &[0x2B, 0x40, 0x60, 0x00, 0x06, 0x00, 0, 0]
        );
        assert_eq!(
            sdo_download(1, 0x2000, 5, 0x00AB_CDEF, 3).data(),
            &[0x27, 0x00, 0x20, 0x05, 0xEF, 0xCD, 0xAB, 0]
        );
        // Upload request 0x6061:00 → 0x40 61 60 00.
        let f = sdo_upload(10, 0x6061, 0);
        assert_eq!(
            (f.id(), f.data()),
            (0x60A, &[0x40, 0x61, 0x60, 0x00, 0, 0, 0, 0][..])
        );
        // Download ack from the drive: 0x58A, 0x60 + index + sub.
        let ack = CanFrame::new(0x58A, &[0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0]).unwrap();
        assert_eq!(
            parse_sdo_response(&ack).unwrap(),
            SdoResponse::DownloadAck {
                index: 0x6060,
                sub: 0
            }
        );
        // Expedited upload reply, 1 byte (0x4F) value 8.
        let up = CanFrame::new(0x58A, &[0x4F, 0x61, 0x60, 0x00, 0x08, 0xAA, 0xBB, 0xCC]).unwrap();
        assert_eq!(
            parse_sdo_response(&up).unwrap(),
            SdoResponse::Upload {
                index: 0x6061,
                sub: 0,
                value: 8,
                size: Some(1)
            }
        );
        // Abort 0x06020000 "object does not exist": data LE 00 00 02 06.
        let ab = CanFrame::new(0x58A, &[0x80, 0x34, 0x12, 0x01, 0x00, 0x00, 0x02, 0x06]).unwrap();
        assert_eq!(
            parse_sdo_response(&ab).unwrap(),
            SdoResponse::Abort {
                index: 0x1234,
                sub: 1,
                code: ABORT_NO_OBJECT
            }
        );
        assert!(parse_sdo_response(&CanFrame::new(0x58A, &[0x60]).unwrap()).is_err());
    }

    #[test]
    fn golden_pdo() {
        // RPDO1 cw 0x000F, target 100000 = 0x000186A0 → 0F 00 A0 86 01 00 on 0x20A.
        let f = rpdo1(10, 0x000F, 100_000);
        assert_eq!(
            (f.id(), f.data()),
            (0x20A, &[0x0F, 0x00, 0xA0, 0x86, 0x01, 0x00][..])
        );
        // TPDO1 statusword 0x0627 (operation enabled, bits 9/10 set), position −100000 =
        // 0xFFFE7960 → 27 06 60 79 FE FF.
        let t = CanFrame::new(0x18A, &[0x27, 0x06, 0x60, 0x79, 0xFE, 0xFF]).unwrap();
        let (sw, pos) = parse_tpdo1(&t).unwrap();
        assert_eq!((sw, pos), (0x0627, -100_000));
        assert_eq!(
            Cia402State::from_statusword(sw),
            Some(Cia402State::OperationEnabled)
        );
    }

    #[test]
    fn statusword_states_match_the_profile() {
        use Cia402State::*;
        for (sw, st) in [
            (0x0000, NotReadyToSwitchOn),
            (0x0250, SwitchOnDisabled),
            (0x0231, ReadyToSwitchOn),
            (0x0233, SwitchedOn),
            (0x0237, OperationEnabled),
            (0x0217, QuickStopActive),
            (0x021F, FaultReactionActive),
            (0x0218, Fault),
        ] {
            assert_eq!(
                Cia402State::from_statusword(sw),
                Some(st),
                "statusword {sw:#06X}"
            );
            assert_eq!(Cia402State::from_statusword(st.statusword_bits()), Some(st));
        }
    }

    proptest::proptest! {
        #[test]
        fn sdo_round_trip(index in 0u16.., sub in 0u8.., value in 0u32.., size in 1u8..=4) {
            let mask = if size == 4 { u32::MAX } else { (1u32 << (8 * size)) - 1 };
            let req = parse_sdo_request(&sdo_download(5, index, sub, value, size)).unwrap();
            proptest::prop_assert_eq!(req, SdoRequest::Download { index, sub, value: value & mask, size });
            let up = parse_sdo_response(&sdo_upload_reply(5, index, sub, value, size)).unwrap();
            proptest::prop_assert_eq!(up, SdoResponse::Upload { index, sub, value: value & mask, size: Some(size) });
            proptest::prop_assert_eq!(parse_sdo_request(&sdo_upload(5, index, sub)).unwrap(), SdoRequest::Upload { index, sub });
        }

        #[test]
        fn pdo_round_trip(cw in 0u16.., target in proptest::num::i32::ANY) {
            proptest::prop_assert_eq!(parse_rpdo1(&rpdo1(7, cw, target)).unwrap(), (cw, target));
            proptest::prop_assert_eq!(parse_tpdo1(&tpdo1(7, cw, target)).unwrap(), (cw, target));
        }

        #[test]
        fn position_counts_round_trip_within_one_lsb(rad in -50.0f32..50.0) {
            let m = Cia402Motor::new(1, 10_430.378);
            let back = (m.counts(rad) as f64 / 10_430.378) as f32;
            proptest::prop_assert!((back - rad).abs() <= 1.0 / 10_430.378 + 1e-5);
        }
    }
}
