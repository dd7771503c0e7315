//! MIT mode: the mini-cheetah motor-controller protocol (bgkatz/motorcontrol `can.c`), spoken
//! by CubeMars AK, T-Motor and similar drives.
//!
//! One classic 8-byte frame per motor per cycle, standard id = motor id. Fixed-point fields,
//! big-endian bit packing (p 16 bit, v 12, Kp 12, Kd 12, t_ff 12):
//!
//! ```text
//! d0 = p[15:8]          d1 = p[7:0]
//! d2 = v[11:4]          d3 = v[3:0]<<4 | kp[11:8]    d4 = kp[7:0]
//! d5 = kd[11:4]         d6 = kd[3:0]<<4 | t[11:8]     d7 = t[7:0]
//! ```
//!
//! `x_int = (x − min)·(2^bits − 1)/(max − min)`, clamped to the range; the firmware truncates,
//! this encoder rounds to nearest (both are within 1 LSB of each other). The reply is
//! `d0 = id, d1..2 = p, d3 = v[11:4], d4 = v[3:0]<<4 | t[11:8], d5 = t[7:0]` plus, on AK drives,
//! `d6 = temperature (°C), d7 = error code`; 6- and 8-byte replies are both accepted. The
//! current field is packed in the torque range (bgkatz `pack_reply` sends the torque estimate).

use std::time::Duration;

use crate::config::{MitRanges, Span};
use crate::frame::CanFrame;
use crate::protocol::{EnableStatus, MotorCommand, MotorFeedback, MotorProtocol, ProtocolError};

/// Enter motor mode.
pub const ENTER_MOTOR_MODE: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC];
/// Exit motor mode (the drive goes limp).
pub const EXIT_MOTOR_MODE: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD];
/// Set the current position as zero.
pub const SET_ZERO: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFE];

/// One of the three special frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Special {
    /// `… FC`.
    EnterMotorMode,
    /// `… FD`.
    ExitMotorMode,
    /// `… FE`.
    SetZero,
}

/// Recognises a special frame's data.
pub fn special(data: &[u8]) -> Option<Special> {
    if data.len() != 8 || data[..7].iter().any(|&b| b != 0xFF) {
        return None;
    }
    match data[7] {
        0xFC => Some(Special::EnterMotorMode),
        0xFD => Some(Special::ExitMotorMode),
        0xFE => Some(Special::SetZero),
        _ => None,
    }
}

/// Float → unsigned fixed point with `bits` bits over `span`, clamped, rounded to nearest.
/// The caller has checked `x` is finite.
#[inline(always)]
pub fn float_to_uint(x: f32, span: Span, bits: u32) -> u16 {
    let max_int = ((1u32 << bits) - 1) as f32;
    let x = x.clamp(span.min, span.max);
    let v = (x - span.min) * (max_int / (span.max - span.min)) + 0.5;
    // `as` saturates, and v is in [0.5, max_int + 0.5].
    (v as u32).min(max_int as u32) as u16
}

/// Unsigned fixed point → float (the firmware's `uint_to_float`).
#[inline(always)]
pub fn uint_to_float(x: u16, span: Span, bits: u32) -> f32 {
    let max_int = ((1u32 << bits) - 1) as f32;
    x as f32 * (span.max - span.min) / max_int + span.min
}

/// One LSB of a field, in its unit.
pub fn lsb(span: Span, bits: u32) -> f32 {
    (span.max - span.min) / ((1u32 << bits) - 1) as f32
}

/// Packs a command. Values outside the model's ranges are clamped; a non-finite value is an
/// error (a NaN would otherwise become raw 0, i.e. full negative position).
///
/// A command whose bytes would equal a special frame (all fields at maximum, which needs
/// Kp and Kd at their maxima) gets its torque lowered by up to 3 LSB so that the drive can
/// never read it as enter/exit/zero.
#[inline]
pub fn encode_command(r: &MitRanges, cmd: &MotorCommand) -> Result<[u8; 8], ProtocolError> {
    if let Some(field) = cmd.non_finite_field() {
        return Err(ProtocolError::NonFinite(field));
    }
    let p = float_to_uint(cmd.position, r.position, 16);
    let v = float_to_uint(cmd.velocity, r.velocity, 12);
    let kp = float_to_uint(cmd.kp, r.kp, 12);
    let kd = float_to_uint(cmd.kd, r.kd, 12);
    let mut t = float_to_uint(cmd.torque_ff, r.torque, 12);
    if p == 0xFFFF && v == 0xFFF && kp == 0xFFF && kd == 0xFFF && t >= 0xFFC {
        t = 0xFFB;
    }
    Ok(pack(p, v, kp, kd, t))
}

/// A command encoder with the model's scale factors precomputed (no division per field):
/// what [`MitMotor`] uses on the hot path. Same output as [`encode_command`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MitCodec {
    min: [f32; 5],
    max: [f32; 5],
    scale: [f32; 5],
    top: [u32; 5],
}

impl MitCodec {
    /// The encoder for a model's ranges.
    pub fn new(r: &MitRanges) -> Self {
        let spans = [r.position, r.velocity, r.kp, r.kd, r.torque];
        let bits = [16u32, 12, 12, 12, 12];
        let mut c = Self {
            min: [0.0; 5],
            max: [0.0; 5],
            scale: [0.0; 5],
            top: [0; 5],
        };
        for i in 0..5 {
            let top = (1u32 << bits[i]) - 1;
            c.min[i] = spans[i].min;
            c.max[i] = spans[i].max;
            c.scale[i] = top as f32 / (spans[i].max - spans[i].min);
            c.top[i] = top;
        }
        c
    }

    /// Packs a command (see [`encode_command`]).
    #[inline]
    pub fn encode(&self, cmd: &MotorCommand) -> Result<[u8; 8], ProtocolError> {
        let x = [cmd.position, cmd.velocity, cmd.kp, cmd.kd, cmd.torque_ff];
        // Non-short-circuit `&`: one branch for the common, all-finite case.
        if !(x[0].is_finite()
            & x[1].is_finite()
            & x[2].is_finite()
            & x[3].is_finite()
            & x[4].is_finite())
        {
            return Err(ProtocolError::NonFinite(
                cmd.non_finite_field().unwrap_or("command"),
            ));
        }
        let mut q = [0u16; 5];
        for i in 0..5 {
            // max/min rather than clamp: no min ≤ max assertion on the hot path (checked at load).
            let v = (x[i].max(self.min[i]).min(self.max[i]) - self.min[i]) * self.scale[i] + 0.5;
            q[i] = (v as u32).min(self.top[i]) as u16;
        }
        if q[0] == 0xFFFF && q[1] == 0xFFF && q[2] == 0xFFF && q[3] == 0xFFF && q[4] >= 0xFFC {
            q[4] = 0xFFB;
        }
        Ok(pack(q[0], q[1], q[2], q[3], q[4]))
    }
}

/// Packs raw field values into the 8 bytes.
#[inline(always)]
pub fn pack(p: u16, v: u16, kp: u16, kd: u16, t: u16) -> [u8; 8] {
    [
        (p >> 8) as u8,
        p as u8,
        (v >> 4) as u8,
        (((v & 0xF) << 4) | (kp >> 8)) as u8,
        kp as u8,
        (kd >> 4) as u8,
        (((kd & 0xF) << 4) | (t >> 8)) as u8,
        t as u8,
    ]
}

/// Raw fields of a command frame: (p, v, kp, kd, t).
pub fn unpack(d: &[u8; 8]) -> (u16, u16, u16, u16, u16) {
    let p = (d[0] as u16) << 8 | d[1] as u16;
    let v = (d[2] as u16) << 4 | (d[3] as u16) >> 4;
    let kp = ((d[3] & 0xF) as u16) << 8 | d[4] as u16;
    let kd = (d[5] as u16) << 4 | (d[6] as u16) >> 4;
    let t = ((d[6] & 0xF) as u16) << 8 | d[7] as u16;
    (p, v, kp, kd, t)
}

/// Unpacks a command (what the drive does on receipt: bgkatz `unpack_cmd`).
pub fn decode_command(r: &MitRanges, d: &[u8; 8]) -> MotorCommand {
    let (p, v, kp, kd, t) = unpack(d);
    MotorCommand {
        position: uint_to_float(p, r.position, 16),
        velocity: uint_to_float(v, r.velocity, 12),
        kp: uint_to_float(kp, r.kp, 12),
        kd: uint_to_float(kd, r.kd, 12),
        torque_ff: uint_to_float(t, r.torque, 12),
    }
}

/// A decoded reply.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MitReply {
    /// Motor id (d0).
    pub motor_id: u8,
    /// Position, rad.
    pub position: f32,
    /// Velocity, rad/s.
    pub velocity: f32,
    /// Torque, N·m.
    pub torque: f32,
    /// Temperature, °C (8-byte replies only).
    pub temperature: Option<u8>,
    /// Error code, 0 = none, 1 = over-temperature … (8-byte replies only).
    pub error_code: Option<u8>,
}

/// Decodes a 6- or 8-byte reply.
pub fn decode_reply(r: &MitRanges, id: u32, d: &[u8]) -> Result<MitReply, ProtocolError> {
    if d.len() != 6 && d.len() != 8 {
        return Err(ProtocolError::BadReply {
            id,
            reason: format!("MIT replies are 6 or 8 bytes, got {}", d.len()),
        });
    }
    let p = (d[1] as u16) << 8 | d[2] as u16;
    let v = (d[3] as u16) << 4 | (d[4] as u16) >> 4;
    let t = ((d[4] & 0xF) as u16) << 8 | d[5] as u16;
    Ok(MitReply {
        motor_id: d[0],
        position: uint_to_float(p, r.position, 16),
        velocity: uint_to_float(v, r.velocity, 12),
        torque: uint_to_float(t, r.torque, 12),
        temperature: d.get(6).copied(),
        error_code: d.get(7).copied(),
    })
}

/// Encodes a reply (what a drive sends; used by the simulator). Returns the bytes and length.
pub fn encode_reply(r: &MitRanges, reply: &MitReply, len: usize) -> ([u8; 8], usize) {
    let p = float_to_uint(finite_or(reply.position, 0.0), r.position, 16);
    let v = float_to_uint(finite_or(reply.velocity, 0.0), r.velocity, 12);
    let t = float_to_uint(finite_or(reply.torque, 0.0), r.torque, 12);
    let d = [
        reply.motor_id,
        (p >> 8) as u8,
        p as u8,
        (v >> 4) as u8,
        (((v & 0xF) << 4) | (t >> 8)) as u8,
        t as u8,
        reply.temperature.unwrap_or(0),
        reply.error_code.unwrap_or(0),
    ];
    (d, if len == 6 { 6 } else { 8 })
}

fn finite_or(x: f32, d: f32) -> f32 {
    if x.is_finite() { x } else { d }
}

/// Retry interval of the enter-motor-mode request.
const ENTER_RETRY: Duration = Duration::from_millis(100);
/// Enter-motor-mode requests sent before giving up.
const ENTER_TRIES: u32 = 5;

#[derive(Clone, Copy, Debug, PartialEq)]
enum State {
    Rest,
    Entering {
        sent_at: Duration,
        tries: u32,
        heard: bool,
    },
    Enabled,
}

/// An MIT-mode motor.
#[derive(Clone, Debug)]
pub struct MitMotor {
    motor_id: u16,
    reply_id: u16,
    model: String,
    ranges: MitRanges,
    codec: MitCodec,
    state: State,
    feedback: Option<MotorFeedback>,
    last_heard: Option<Duration>,
}

impl MitMotor {
    /// A motor with this CAN id, replying on `reply_id`, with its model's ranges.
    pub fn new(motor_id: u16, reply_id: u16, model: impl Into<String>, ranges: MitRanges) -> Self {
        Self {
            motor_id,
            reply_id,
            model: model.into(),
            ranges,
            codec: MitCodec::new(&ranges),
            state: State::Rest,
            feedback: None,
            last_heard: None,
        }
    }

    /// The set-zero frame for this motor (not sent by the control loop: zeroing is a set-up
    /// step a person does with the joint at its reference pose).
    pub fn zero_frame(&self) -> CanFrame {
        CanFrame::standard8(self.motor_id, SET_ZERO)
    }

    /// The model's ranges.
    pub fn ranges(&self) -> &MitRanges {
        &self.ranges
    }
}

impl MotorProtocol for MitMotor {
    fn label(&self) -> String {
        format!("MIT id {} ({})", self.motor_id, self.model)
    }

    fn begin_enable(&mut self, now: Duration, out: &mut Vec<CanFrame>) {
        out.push(CanFrame::standard8(self.motor_id, ENTER_MOTOR_MODE));
        self.state = State::Entering {
            sent_at: now,
            tries: 1,
            heard: false,
        };
    }

    fn poll_enable(
        &mut self,
        now: Duration,
        out: &mut Vec<CanFrame>,
    ) -> Result<EnableStatus, ProtocolError> {
        match self.state {
            State::Enabled => Ok(EnableStatus::Enabled),
            State::Rest => {
                self.begin_enable(now, out);
                Ok(EnableStatus::Pending)
            }
            // The reply to "enter" carries the position the ramp must start from.
            State::Entering { heard: true, .. } => {
                self.state = State::Enabled;
                Ok(EnableStatus::Enabled)
            }
            State::Entering {
                sent_at,
                tries,
                heard: false,
            } => {
                if now.saturating_sub(sent_at) >= ENTER_RETRY {
                    if tries >= ENTER_TRIES {
                        return Err(ProtocolError::NoAnswer {
                            motor: self.label(),
                            tries,
                            stage: "enter motor mode",
                        });
                    }
                    out.push(CanFrame::standard8(self.motor_id, ENTER_MOTOR_MODE));
                    self.state = State::Entering {
                        sent_at: now,
                        tries: tries + 1,
                        heard: false,
                    };
                }
                Ok(EnableStatus::Pending)
            }
        }
    }

    #[inline]
    fn encode_command(
        &mut self,
        cmd: &MotorCommand,
        out: &mut Vec<CanFrame>,
    ) -> Result<(), ProtocolError> {
        let d = self.codec.encode(cmd)?;
        out.push(CanFrame::standard8(self.motor_id, d));
        Ok(())
    }

    fn handle_frame(&mut self, now: Duration, frame: &CanFrame) -> Result<bool, ProtocolError> {
        if !frame.is_standard_data(self.reply_id as u32)
            || frame.data().first() != Some(&(self.motor_id as u8))
        {
            return Ok(false);
        }
        let r = decode_reply(&self.ranges, frame.id(), frame.data())?;
        self.last_heard = Some(now);
        let code = r.error_code.unwrap_or(0) as u16;
        self.feedback = Some(MotorFeedback {
            position: r.position,
            velocity: Some(r.velocity),
            torque: Some(r.torque),
            temperature: r.temperature,
            error_code: code,
        });
        if let State::Entering { sent_at, tries, .. } = self.state {
            self.state = State::Entering {
                sent_at,
                tries,
                heard: true,
            };
        }
        if code != 0 {
            return Err(ProtocolError::DriveFault {
                motor: self.label(),
                code,
            });
        }
        Ok(true)
    }

    fn feedback(&self) -> Option<MotorFeedback> {
        self.feedback
    }

    fn last_heard(&self) -> Option<Duration> {
        self.last_heard
    }

    fn disable_frames(&mut self, out: &mut Vec<CanFrame>) {
        out.push(CanFrame::standard8(self.motor_id, EXIT_MOTOR_MODE));
        self.state = State::Rest;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // AK80-9 (can-motor-protocol.md): p ±12.5 rad, v ±50 rad/s, Kp 0–500, Kd 0–5, t ±18 N·m.
    const AK80_9: MitRanges = MitRanges {
        position: Span::new(-12.5, 12.5),
        velocity: Span::new(-50.0, 50.0),
        kp: Span::new(0.0, 500.0),
        kd: Span::new(0.0, 5.0),
        torque: Span::new(-18.0, 18.0),
    };
    // AK80-64: v ±8, t ±144.
    const AK80_64: MitRanges = MitRanges {
        position: Span::new(-12.5, 12.5),
        velocity: Span::new(-8.0, 8.0),
        kp: Span::new(0.0, 500.0),
        kd: Span::new(0.0, 5.0),
        torque: Span::new(-144.0, 144.0),
    };

    #[test]
    fn golden_command_ak80_9() {
        // p = 1.0 rad:  (1 + 12.5)·65535/25 = 35388.9  → 35389 = 0x8A3D
        // v = 2.0 rad/s: (2 + 50)·4095/100  = 2129.4   → 2129  = 0x851
        // kp = 20:       20·4095/500         = 163.8    → 164   = 0x0A4
        // kd = 1.0:      1·4095/5            = 819      → 819   = 0x333
        // t = 1.0 N·m:   (1 + 18)·4095/36    = 2161.25  → 2161  = 0x871
        // d0 = 0x8A, d1 = 0x3D, d2 = v[11:4] = 0x85, d3 = v[3:0]<<4 | kp[11:8] = 0x10,
        // d4 = kp[7:0] = 0xA4, d5 = kd[11:4] = 0x33, d6 = kd[3:0]<<4 | t[11:8] = 0x38, d7 = 0x71
        let cmd = MotorCommand {
            position: 1.0,
            velocity: 2.0,
            kp: 20.0,
            kd: 1.0,
            torque_ff: 1.0,
        };
        assert_eq!(
            encode_command(&AK80_9, &cmd).unwrap(),
            [0x8A, 0x3D, 0x85, 0x10, 0xA4, 0x33, 0x38, 0x71]
        );
    }

    #[test]
    fn golden_command_ak80_64_negative_and_clamped() {
        // p = −0.5 rad: (−0.5 + 12.5)·65535/25 = 31456.8 → 31457 = 0x7AE1
        // v = −10 rad/s is outside ±8: clamped to −8 → 0 = 0x000
        // kp = 250: 250·4095/500 = 2047.5 is a tie, avoid: kp = 100 → 819 = 0x333
        // kd = 5 (max) → 4095 = 0xFFF
        // t = −36 N·m: (−36 + 144)·4095/288 = 1535.625 → 1536 = 0x600
        // d0 0x7A d1 0xE1 d2 0x00 d3 0x0<<4|0x3 = 0x03 d4 0x33 d5 0xFF d6 0xF<<4|0x6 = 0xF6 d7 0x00
        let cmd = MotorCommand {
            position: -0.5,
            velocity: -10.0,
            kp: 100.0,
            kd: 5.0,
            torque_ff: -36.0,
        };
        assert_eq!(
            encode_command(&AK80_64, &cmd).unwrap(),
            [0x7A, 0xE1, 0x00, 0x03, 0x33, 0xFF, 0xF6, 0x00]
        );
    }

    #[test]
    fn golden_reply() {
        // d0 = 5; p = 0x8000 = 32768 → 32768·25/65535 − 12.5 = 0.000190737 rad
        // v = d3<<4 | d4>>4 = 0x800 = 2048 → 2048·100/4095 − 50 = 0.012210 rad/s
        // t = (d4 & 0xF)<<8 | d5 = 0x800 → 2048·36/4095 − 18 = 0.0043956 N·m; temp 30 °C, err 0
        let d = [0x05, 0x80, 0x00, 0x80, 0x08, 0x00, 0x1E, 0x00];
        let r = decode_reply(&AK80_9, 0, &d).unwrap();
        assert_eq!(r.motor_id, 5);
        assert!((r.position - 0.000_190_737).abs() < 1e-6);
        assert!((r.velocity - 0.012_210).abs() < 1e-5);
        assert!((r.torque - 0.004_395_6).abs() < 1e-5);
        assert_eq!((r.temperature, r.error_code), (Some(30), Some(0)));
        let six = decode_reply(&AK80_9, 0, &d[..6]).unwrap();
        assert_eq!((six.position, six.temperature), (r.position, None));
        assert!(decode_reply(&AK80_9, 0, &d[..7]).is_err());
    }

    #[test]
    fn special_frames_are_exact_and_never_produced_by_commands() {
        assert_eq!(special(&ENTER_MOTOR_MODE), Some(Special::EnterMotorMode));
        assert_eq!(special(&EXIT_MOTOR_MODE), Some(Special::ExitMotorMode));
        assert_eq!(special(&SET_ZERO), Some(Special::SetZero));
        assert_eq!(special(&[0xFF; 8]), None);
        let max = MotorCommand {
            position: 99.0,
            velocity: 99.0,
            kp: 500.0,
            kd: 5.0,
            torque_ff: 99.0,
        };
        let d = encode_command(&AK80_9, &max).unwrap();
        assert_eq!(special(&d), None);
        assert_eq!(d[7], 0xFB);
    }

    #[test]
    fn nan_is_refused() {
        for i in 0..5 {
            let mut c = MotorCommand {
                position: 0.0,
                velocity: 0.0,
                kp: 1.0,
                kd: 0.1,
                torque_ff: 0.0,
            };
            let f = [
                &mut c.position,
                &mut c.velocity,
                &mut c.kp,
                &mut c.kd,
                &mut c.torque_ff,
            ];
            *f.into_iter().nth(i).unwrap() = f32::NAN;
            assert!(matches!(
                encode_command(&AK80_9, &c),
                Err(ProtocolError::NonFinite(_))
            ));
        }
        let inf = MotorCommand {
            position: f32::INFINITY,
            ..Default::default()
        };
        assert_eq!(
            encode_command(&AK80_9, &inf),
            Err(ProtocolError::NonFinite("position"))
        );
    }

    proptest::proptest! {
        #[test]
        fn command_round_trip_within_one_lsb(p in -20.0f32..20.0, v in -60.0f32..60.0, kp in 0.0f32..500.0,
                                             kd in 0.0f32..5.0, t in -20.0f32..20.0) {
            let c = MotorCommand { position: p, velocity: v, kp, kd, torque_ff: t };
            let back = decode_command(&AK80_9, &encode_command(&AK80_9, &c).unwrap());
            let r = &AK80_9;
            proptest::prop_assert!((back.position - p.clamp(-12.5, 12.5)).abs() <= lsb(r.position, 16));
            proptest::prop_assert!((back.velocity - v.clamp(-50.0, 50.0)).abs() <= lsb(r.velocity, 12));
            proptest::prop_assert!((back.kp - kp).abs() <= lsb(r.kp, 12));
            proptest::prop_assert!((back.kd - kd).abs() <= lsb(r.kd, 12));
            proptest::prop_assert!((back.torque_ff - t.clamp(-18.0, 18.0)).abs() <= lsb(r.torque, 12));
        }

        #[test]
        fn precomputed_codec_matches_the_reference(p in -20.0f32..20.0, v in -60.0f32..60.0, kp in 0.0f32..500.0,
                                                   kd in 0.0f32..5.0, t in -20.0f32..20.0) {
            let c = MotorCommand { position: p, velocity: v, kp, kd, torque_ff: t };
            let fast = MitCodec::new(&AK80_9).encode(&c).unwrap();
            let slow = encode_command(&AK80_9, &c).unwrap();
            let (f, r) = (unpack(&fast), unpack(&slow));
            let pairs = [(f.0, r.0), (f.1, r.1), (f.2, r.2), (f.3, r.3), (f.4, r.4)];
            proptest::prop_assert!(pairs.iter().all(|(a, b)| a.abs_diff(*b) <= 1), "{:?} vs {:?}", f, r);
        }

        #[test]
        fn raw_pack_unpack_is_exact(p in 0u16..=0xFFFF, v in 0u16..0x1000, kp in 0u16..0x1000, kd in 0u16..0x1000, t in 0u16..0x1000) {
            proptest::prop_assert_eq!(unpack(&pack(p, v, kp, kd, t)), (p, v, kp, kd, t));
        }

        #[test]
        fn reply_round_trip_within_one_lsb(p in -12.5f32..12.5, v in -50.0f32..50.0, t in -18.0f32..18.0, len in proptest::sample::select(vec![6usize, 8])) {
            let r = MitReply { motor_id: 7, position: p, velocity: v, torque: t, temperature: Some(41), error_code: Some(0) };
            let (d, n) = encode_reply(&AK80_9, &r, len);
            let back = decode_reply(&AK80_9, 0, &d[..n]).unwrap();
            proptest::prop_assert_eq!(back.motor_id, 7);
            proptest::prop_assert!((back.position - p).abs() <= lsb(AK80_9.position, 16));
            proptest::prop_assert!((back.velocity - v).abs() <= lsb(AK80_9.velocity, 12));
            proptest::prop_assert!((back.torque - t).abs() <= lsb(AK80_9.torque, 12));
        }
    }
}
