//! Motor protocols behind one trait, so other drives plug in.
//!
//! - [`mit`]: MIT mode (mini-cheetah firmware, CubeMars AK and similar), the default.
//! - [`canopen`]: CANopen CiA 402 drives in cyclic synchronous position mode.
//!
//! Each module has a pure codec (bytes ⇄ values, no state) and a driver implementing
//! [`MotorProtocol`] (the per-motor state: enable handshake, last feedback).

use std::time::Duration;

use crate::frame::CanFrame;

pub mod canopen;
pub mod mit;
mod sdo_abort;

/// A command for one motor, in motor units (after the joint → motor conversion).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct MotorCommand {
    /// Desired position, rad.
    pub position: f32,
    /// Desired (feed-forward) velocity, rad/s.
    pub velocity: f32,
    /// Position gain, N·m/rad (MIT drives; a CiA 402 drive uses its own loop).
    pub kp: f32,
    /// Damping gain, N·m·s/rad.
    pub kd: f32,
    /// Feed-forward torque, N·m.
    pub torque_ff: f32,
}

impl MotorCommand {
    /// The first field that is not finite, if any (such a command must never be sent).
    pub fn non_finite_field(&self) -> Option<&'static str> {
        [
            ("position", self.position),
            ("velocity", self.velocity),
            ("kp", self.kp),
            ("kd", self.kd),
            ("torque_ff", self.torque_ff),
        ]
        .into_iter()
        .find(|(_, v)| !v.is_finite())
        .map(|(n, _)| n)
    }
}

/// What a motor last reported.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct MotorFeedback {
    /// Position, rad.
    pub position: f32,
    /// Velocity, rad/s, if the protocol reports it.
    pub velocity: Option<f32>,
    /// Torque, N·m, if the protocol reports it.
    pub torque: Option<f32>,
    /// Temperature, °C, if reported.
    pub temperature: Option<u8>,
    /// Drive error code (MIT byte 7; CiA 402 EMCY error code), 0 = none.
    pub error_code: u16,
}

/// Progress of a motor's enable handshake.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EnableStatus {
    /// Still in progress.
    Pending,
    /// The motor accepts commands.
    Enabled,
}

/// A protocol-level error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    /// A command field was NaN or infinite; nothing was encoded.
    #[error("command field `{0}` is not finite; refusing to encode it")]
    NonFinite(&'static str),
    /// A reply frame had an unexpected length or content.
    #[error("malformed reply on id {id:#05X}: {reason}")]
    BadReply {
        /// The frame's CAN id.
        id: u32,
        /// What is wrong.
        reason: String,
    },
    /// A CANopen SDO transfer was aborted by the drive.
    #[error("node {node}: SDO {index:#06X}:{sub} aborted with code {code:#010X} ({})", sdo_abort::abort_text(*code))]
    SdoAbort {
        /// Node id.
        node: u8,
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Abort code.
        code: u32,
    },
    /// An SDO upload returned a value other than the one required.
    #[error("node {node}: object {index:#06X}:{sub} reads {got}, expected {expected}")]
    UnexpectedValue {
        /// Node id.
        node: u8,
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Value read.
        got: u32,
        /// Value required.
        expected: u32,
    },
    /// The drive reports a fault.
    #[error("{motor}: drive fault (error code {code:#06X})")]
    DriveFault {
        /// Which motor.
        motor: String,
        /// Error code (MIT byte 7 or CiA 402 EMCY code).
        code: u16,
    },
    /// The drive did not answer the enable handshake.
    #[error("{motor}: no answer during enable after {tries} tries ({stage})")]
    NoAnswer {
        /// Which motor.
        motor: String,
        /// How many times the request was sent.
        tries: u32,
        /// Handshake stage.
        stage: &'static str,
    },
}

/// A motor protocol driver: one instance per motor.
///
/// The control loop calls, per cycle: [`handle_frame`](Self::handle_frame) for every received
/// frame, then [`poll_enable`](Self::poll_enable) while enabling or
/// [`encode_command`](Self::encode_command) once enabled; [`disable_frames`](Self::disable_frames)
/// on shutdown. Frames are appended to `out`; nothing here touches a bus.
pub trait MotorProtocol: Send {
    /// A short label for logs, e.g. `MIT id 5 (AK80-9)`.
    fn label(&self) -> String;

    /// Starts the enable handshake (MIT: enter motor mode; CiA 402: NMT and SDO set-up).
    fn begin_enable(&mut self, now: Duration, out: &mut Vec<CanFrame>);

    /// Advances the handshake; may resend or send the next request.
    fn poll_enable(
        &mut self,
        now: Duration,
        out: &mut Vec<CanFrame>,
    ) -> Result<EnableStatus, ProtocolError>;

    /// Encodes one cycle's command. Fails (and appends nothing) on a non-finite field.
    fn encode_command(
        &mut self,
        cmd: &MotorCommand,
        out: &mut Vec<CanFrame>,
    ) -> Result<(), ProtocolError>;

    /// Offers a received frame. `Ok(true)` if it was this motor's, `Ok(false)` if not;
    /// an error if it was this motor's and reports a problem (malformed, fault, abort).
    fn handle_frame(&mut self, now: Duration, frame: &CanFrame) -> Result<bool, ProtocolError>;

    /// The last feedback, if any has arrived.
    fn feedback(&self) -> Option<MotorFeedback>;

    /// When this motor was last heard from.
    fn last_heard(&self) -> Option<Duration>;

    /// Frames that make the motor safe: MIT exit motor mode; CiA 402 shutdown.
    fn disable_frames(&mut self, out: &mut Vec<CanFrame>);

    /// Whether the protocol needs a SYNC frame after each cycle's commands.
    fn wants_sync(&self) -> bool {
        false
    }
}
