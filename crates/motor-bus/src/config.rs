//! Robot-hand descriptions and motor-model ranges, read from TOML files.
//!
//! The format is documented in `docs/motor-bus.md`; `fixtures/robot-hands/` holds examples.
//! Every error names the file, the line and column, and the field.

use std::collections::{BTreeMap, HashMap};
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::error::ConfigError;
use crate::names::{HUMAN_JOINT_NAMES, human_joint_index};

/// Source text plus its path, to turn byte spans into line/column errors.
pub(crate) struct Source<'a> {
    pub(crate) path: &'a Path,
    pub(crate) text: &'a str,
}

impl Source<'_> {
    pub(crate) fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = &self.text.as_bytes()[..offset];
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        let col = offset
            - before
                .iter()
                .rposition(|&b| b == b'\n')
                .map_or(0, |p| p + 1)
            + 1;
        (line, col)
    }

    pub(crate) fn err(
        &self,
        span: Range<usize>,
        field: &str,
        message: impl Into<String>,
    ) -> ConfigError {
        let (line, column) = self.line_col(span.start);
        ConfigError::Invalid {
            path: self.path.to_path_buf(),
            line,
            column,
            field: field.to_string(),
            message: message.into(),
        }
    }

    /// Converts a TOML/serde error: the field comes from the message (`missing field `x``)
    /// or, failing that, from the key on the line the span points at.
    fn toml_err(&self, e: &toml::de::Error) -> ConfigError {
        let span = e.span().unwrap_or(0..0);
        let msg = e.message().to_string();
        let field = backticked(&msg)
            .or_else(|| self.key_at(span.start))
            .unwrap_or_else(|| "-".into());
        self.err(span, &field, msg)
    }

    fn key_at(&self, offset: usize) -> Option<String> {
        let offset = offset.min(self.text.len());
        let start = self.text[..offset].rfind('\n').map_or(0, |p| p + 1);
        let end = self.text[start..]
            .find('\n')
            .map_or(self.text.len(), |p| start + p);
        let line = &self.text[start..end];
        let trimmed = line.trim();
        if let Some(eq) = trimmed.find('=') {
            let key = trimmed[..eq].trim().trim_matches('"');
            let key = key.rsplit(['{', ',']).next().unwrap_or(key).trim();
            if !key.is_empty() && !key.starts_with('[') {
                return Some(key.to_string());
            }
        }
        if trimmed.starts_with('[') {
            return Some(
                trimmed
                    .trim_matches(|c| c == '[' || c == ']')
                    .trim()
                    .to_string(),
            );
        }
        None
    }
}

fn backticked(msg: &str) -> Option<String> {
    let a = msg.find('`')?;
    let b = msg[a + 1..].find('`')?;
    Some(msg[a + 1..a + 1 + b].to_string())
}

/// Reads a TOML file: a regular file of at most `copycat_base::files::MAX_CONFIG_FILE`
/// bytes (a device or FIFO is refused before anything is read).
fn read(path: &Path) -> Result<String, ConfigError> {
    copycat_base::read_to_string_bounded(path, copycat_base::files::MAX_CONFIG_FILE).map_err(
        |source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Motor models
// ---------------------------------------------------------------------------------------------

/// A closed interval `[min, max]` used by the MIT-mode fixed-point packing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// Lower end.
    pub min: f32,
    /// Upper end.
    pub max: f32,
}

impl Span {
    /// A span; the caller guarantees `min < max` (checked when read from a file).
    pub const fn new(min: f32, max: f32) -> Self {
        Self { min, max }
    }
}

/// MIT-mode packing ranges of one motor model (never constants: they differ per model).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MitRanges {
    /// Position, rad.
    pub position: Span,
    /// Velocity, rad/s.
    pub velocity: Span,
    /// Proportional gain, N·m/rad.
    pub kp: Span,
    /// Derivative gain, N·m·s/rad.
    pub kd: Span,
    /// Torque, N·m.
    pub torque: Span,
}

/// The motor-model table (`fixtures/motor-models.toml`).
#[derive(Clone, Debug, Default)]
pub struct MotorModels {
    models: BTreeMap<String, MitRanges>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    position: Spanned<[f32; 2]>,
    velocity: Spanned<[f32; 2]>,
    kp: Spanned<[f32; 2]>,
    kd: Spanned<[f32; 2]>,
    torque: Spanned<[f32; 2]>,
    #[allow(dead_code)]
    #[serde(default)]
    note: Option<String>,
}

impl MotorModels {
    /// Reads a motor-model file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        Self::parse(&read(path)?, path)
    }

    /// Parses motor-model TOML; `path` is used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let src = Source { path, text };
        let raw: BTreeMap<String, Spanned<RawModel>> =
            toml::from_str(text).map_err(|e| src.toml_err(&e))?;
        let mut models = BTreeMap::new();
        for (name, m) in raw {
            let m = m.into_inner();
            let span = |s: &Spanned<[f32; 2]>, field: &str| -> Result<Span, ConfigError> {
                let [lo, hi] = *s.get_ref();
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(src.err(
                        s.span(),
                        field,
                        format!(
                            "model {name}: need finite [min, max] with min < max, got [{lo}, {hi}]"
                        ),
                    ));
                }
                Ok(Span::new(lo, hi))
            };
            let r = MitRanges {
                position: span(&m.position, "position")?,
                velocity: span(&m.velocity, "velocity")?,
                kp: span(&m.kp, "kp")?,
                kd: span(&m.kd, "kd")?,
                torque: span(&m.torque, "torque")?,
            };
            if r.kp.min < 0.0 || r.kd.min < 0.0 {
                return Err(src.err(
                    m.kp.span(),
                    "kp",
                    format!("model {name}: gain ranges cannot be negative"),
                ));
            }
            models.insert(name, r);
        }
        Ok(Self { models })
    }

    /// Ranges of a model by name.
    pub fn get(&self, name: &str) -> Option<&MitRanges> {
        self.models.get(name)
    }

    /// Model names, sorted.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.models.keys().map(String::as_str)
    }
}

// ---------------------------------------------------------------------------------------------
// Robot hand
// ---------------------------------------------------------------------------------------------

/// Where a joint's motor sits and how it is spoken to.
#[derive(Clone, Debug, PartialEq)]
pub enum MotorConfig {
    /// A drive speaking MIT mode (mini-cheetah firmware).
    Mit {
        /// CAN id of the motor (commands are sent with this standard id).
        motor_id: u16,
        /// Model name from the motor-model table.
        model: String,
        /// That model's packing ranges.
        ranges: MitRanges,
    },
    /// A CiA 402 drive in cyclic synchronous position mode.
    Canopen {
        /// CANopen node id, 1..=127.
        node_id: u8,
        /// Encoder counts per radian of motor shaft (object 0x607A/0x6064 units).
        counts_per_rad: f64,
    },
}

/// Limits of one robot joint, in joint space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lowest position, degrees.
    pub min_deg: f32,
    /// Highest position, degrees.
    pub max_deg: f32,
    /// Largest speed, degrees per second.
    pub velocity_deg_s: f32,
    /// Largest acceleration, degrees per second squared.
    pub acceleration_deg_s2: f32,
}

impl JointLimits {
    /// Clamps a position (degrees) into the limits. NaN maps to the midpoint.
    #[inline]
    pub fn clamp(&self, deg: f32) -> f32 {
        if deg.is_nan() {
            0.5 * (self.min_deg + self.max_deg)
        } else {
            deg.clamp(self.min_deg, self.max_deg)
        }
    }
}

/// One term of a mapping: `gain × human[source]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MappingTerm {
    /// Index into the 22 human angles.
    pub source: usize,
    /// sign × scale.
    pub gain: f32,
}

/// Target (degrees) = `offset_deg + Σ gain·human[source]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mapping {
    /// The terms; empty means a constant target.
    pub terms: Vec<MappingTerm>,
    /// Constant added, degrees.
    pub offset_deg: f32,
}

impl Mapping {
    /// Evaluates the mapping; NaN if any source it reads is not finite.
    #[inline]
    pub fn eval(&self, human_deg: &[f32; 22]) -> f32 {
        let mut acc = self.offset_deg;
        for t in &self.terms {
            let x = human_deg[t.source];
            if !x.is_finite() {
                return f32::NAN;
            }
            acc += t.gain * x;
        }
        acc
    }
}

/// One motorised robot joint.
#[derive(Clone, Debug, PartialEq)]
pub struct JointConfig {
    /// Joint name (unique within the hand; matches the URDF joint for import).
    pub name: String,
    /// Motor and protocol.
    pub motor: MotorConfig,
    /// Limits in joint space.
    pub limits: JointLimits,
    /// Position gain sent to an MIT drive, N·m/rad at the motor.
    pub kp: f32,
    /// Damping gain sent to an MIT drive, N·m·s/rad at the motor.
    pub kd: f32,
    /// Motor radians per joint radian (negative reverses direction).
    pub ratio: f32,
    /// Joint angle (degrees) at which the motor reads zero.
    pub zero_deg: f32,
    /// Pose used by the `home` policy and as the simulator's start, degrees.
    pub home_deg: f32,
    /// How the target follows the human angles.
    pub mapping: Mapping,
}

impl JointConfig {
    /// Motor position (rad) for a joint angle (degrees).
    #[inline]
    pub fn motor_rad(&self, joint_deg: f32) -> f32 {
        (joint_deg - self.zero_deg).to_radians() * self.ratio
    }

    /// Joint angle (degrees) for a motor position (rad).
    #[inline]
    pub fn joint_deg(&self, motor_rad: f32) -> f32 {
        (motor_rad / self.ratio).to_degrees() + self.zero_deg
    }
}

/// A passive joint that follows a motorised one (a linkage, or a URDF `<mimic>`):
/// `value = multiplier × follows + offset`.
#[derive(Clone, Debug, PartialEq)]
pub struct MimicJoint {
    /// Name of the passive joint.
    pub name: String,
    /// Index of the motorised joint it follows (into [`RobotHand::joints`]).
    pub follows: usize,
    /// Multiplier (e.g. ⅔ for a DIP coupled to its PIP).
    pub multiplier: f32,
    /// Offset, degrees.
    pub offset_deg: f32,
}

/// Bus settings.
#[derive(Clone, Debug, PartialEq)]
pub struct BusConfig {
    /// SocketCAN interface name.
    pub interface: String,
    /// CAN id the MIT drives reply with (the firmware's "CAN master id").
    pub mit_reply_id: u16,
}

/// Control-loop settings.
#[derive(Clone, Debug, PartialEq)]
pub struct ControlConfig {
    /// Streaming rate, Hz (default 150, the camera rate of the paper).
    pub rate_hz: f32,
    /// How long the enable handshake may take before it is abandoned, ms.
    pub enable_timeout_ms: u32,
    /// A motor that has not replied for this long is reported silent, ms.
    pub motor_silent_ms: u32,
    /// Largest time step the rate limiter will integrate over, ms (a stalled caller cannot
    /// turn into a large jump).
    pub max_step_ms: u32,
}

/// One Euro filter tuning (Casiez, Roussel & Vogel, CHI 2012).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OneEuroConfig {
    /// Off switch (the targets then pass unfiltered to the rate limiter).
    pub enabled: bool,
    /// Cut-off at rest, Hz: lower = smoother, more lag when slow.
    pub min_cutoff_hz: f32,
    /// Speed coefficient, 1/degree: higher = less lag when fast.
    pub beta: f32,
    /// Cut-off of the derivative estimate, Hz.
    pub d_cutoff_hz: f32,
}

/// What to do when the hand is lost or the estimate is unreliable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LostPolicy {
    /// Keep the last good pose, with full gains.
    Hold,
    /// Ramp the gains down so the hand goes limp (damped).
    Relax,
    /// Move (rate-limited) to each joint's `home_deg`.
    Home,
}

/// Tracking-loss settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingConfig {
    /// Estimates below this confidence count as bad.
    pub min_confidence: f32,
    /// The policy starts once the last good estimate is this old, ms. Reaction time:
    /// at most `lost_after_ms` plus one control period.
    pub lost_after_ms: u32,
    /// The policy.
    pub policy: LostPolicy,
    /// With `hold` or `home`: relax after this much more time lost, ms (none = never).
    pub relax_after_ms: Option<u32>,
    /// Gains ramp between full and relaxed over this time, ms.
    pub relax_ramp_ms: u32,
    /// Kp multiplier when relaxed (0 = limp).
    pub relax_kp_scale: f32,
    /// Kd multiplier when relaxed (keeps some damping so the fingers do not flop).
    pub relax_kd_scale: f32,
}

/// Parameters of the simulated motors (demo and tests).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimulationConfig {
    /// Inertia at the motor output, kg·m².
    pub inertia: f32,
    /// Viscous damping at the motor output, N·m·s/rad.
    pub damping: f32,
    /// The drive zeroes its command (MIT) or faults (CiA 402) after this much bus silence, ms.
    pub quiet_timeout_ms: u32,
    /// MIT reply length: 6 or 8 bytes.
    pub reply_len: u8,
    /// Gains of a CiA 402 drive's own position loop (Kp N·m/rad, Kd N·m·s/rad).
    pub drive_kp: f32,
    /// See `drive_kp`.
    pub drive_kd: f32,
}

/// A validated robot-hand description.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotHand {
    /// Name of the hand.
    pub name: String,
    /// The file it came from, if any.
    pub path: Option<PathBuf>,
    /// Bus settings.
    pub bus: BusConfig,
    /// Control-loop settings.
    pub control: ControlConfig,
    /// Smoothing.
    pub filter: OneEuroConfig,
    /// Tracking-loss policy.
    pub tracking: TrackingConfig,
    /// Simulated-motor parameters.
    pub simulation: SimulationConfig,
    /// Motorised joints, in the order they are commanded.
    pub joints: Vec<JointConfig>,
    /// Passive joints.
    pub mimics: Vec<MimicJoint>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHand {
    name: Spanned<String>,
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
    #[serde(default)]
    motor_models: Option<Spanned<String>>,
    #[serde(default)]
    urdf: Option<Spanned<String>>,
    #[serde(default)]
    bus: Option<RawBus>,
    #[serde(default)]
    control: Option<Spanned<RawControl>>,
    #[serde(default)]
    filter: Option<Spanned<RawFilter>>,
    #[serde(default)]
    tracking: Option<Spanned<RawTracking>>,
    #[serde(default)]
    simulation: Option<Spanned<RawSimulation>>,
    #[serde(default)]
    joint: Vec<Spanned<RawJoint>>,
    #[serde(default)]
    mimic: Vec<Spanned<RawMimic>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawBus {
    interface: Option<String>,
    mit_reply_id: Option<Spanned<u32>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawControl {
    rate_hz: Option<Spanned<f32>>,
    enable_timeout_ms: Option<u32>,
    motor_silent_ms: Option<u32>,
    max_step_ms: Option<Spanned<u32>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawFilter {
    enabled: Option<bool>,
    min_cutoff_hz: Option<Spanned<f32>>,
    beta: Option<Spanned<f32>>,
    d_cutoff_hz: Option<Spanned<f32>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawTracking {
    min_confidence: Option<Spanned<f32>>,
    lost_after_ms: Option<u32>,
    policy: Option<Spanned<String>>,
    relax_after_ms: Option<u32>,
    relax_ramp_ms: Option<u32>,
    relax_kp_scale: Option<Spanned<f32>>,
    relax_kd_scale: Option<Spanned<f32>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    inertia: Option<Spanned<f32>>,
    damping: Option<Spanned<f32>>,
    quiet_timeout_ms: Option<u32>,
    reply_len: Option<Spanned<u8>>,
    drive_kp: Option<Spanned<f32>>,
    drive_kd: Option<Spanned<f32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJoint {
    name: Spanned<String>,
    #[serde(default)]
    protocol: Option<Spanned<String>>,
    #[serde(default)]
    motor_id: Option<Spanned<u32>>,
    #[serde(default)]
    model: Option<Spanned<String>>,
    #[serde(default)]
    node_id: Option<Spanned<u32>>,
    #[serde(default)]
    counts_per_rad: Option<Spanned<f64>>,
    #[serde(default)]
    position_limits_deg: Option<Spanned<[f32; 2]>>,
    #[serde(default)]
    velocity_limit_deg_s: Option<Spanned<f32>>,
    #[serde(default)]
    acceleration_limit_deg_s2: Option<Spanned<f32>>,
    #[serde(default)]
    kp: Option<Spanned<f32>>,
    #[serde(default)]
    kd: Option<Spanned<f32>>,
    #[serde(default)]
    ratio: Option<Spanned<f32>>,
    #[serde(default)]
    zero_deg: Option<f32>,
    #[serde(default)]
    home_deg: Option<Spanned<f32>>,
    #[serde(default)]
    source: Option<Spanned<String>>,
    #[serde(default)]
    sign: Option<Spanned<f32>>,
    #[serde(default)]
    scale: Option<f32>,
    #[serde(default)]
    offset_deg: Option<f32>,
    #[serde(default)]
    terms: Option<Vec<Spanned<RawTerm>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTerm {
    source: Spanned<String>,
    #[serde(default)]
    sign: Option<Spanned<f32>>,
    #[serde(default)]
    scale: Option<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMimic {
    name: Spanned<String>,
    follows: Spanned<String>,
    multiplier: f32,
    #[serde(default)]
    offset_deg: f32,
}

/// Default streaming rate: the paper's camera/estimation rate (150–160 fps).
pub const DEFAULT_RATE_HZ: f32 = 150.0;
/// Slowest accepted streaming rate: below it the watchdogs and rate limits, which act once
/// per period, would react too late to be a safety net.
pub const MIN_RATE_HZ: f32 = 1.0;
/// Fastest accepted streaming rate: a 1 Mbit/s bus carries ≈ 8,000 8-byte frames a second.
pub const MAX_RATE_HZ: f32 = 10_000.0;

fn finite_pos(src: &Source, v: &Spanned<f32>, field: &str) -> Result<f32, ConfigError> {
    let x = *v.get_ref();
    if !(x.is_finite() && x > 0.0) {
        return Err(src.err(
            v.span(),
            field,
            format!("must be a finite number > 0, got {x}"),
        ));
    }
    Ok(x)
}

fn finite_nonneg(src: &Source, v: &Spanned<f32>, field: &str) -> Result<f32, ConfigError> {
    let x = *v.get_ref();
    if !(x.is_finite() && x >= 0.0) {
        return Err(src.err(
            v.span(),
            field,
            format!("must be a finite number ≥ 0, got {x}"),
        ));
    }
    Ok(x)
}

fn sign_of(src: &Source, v: &Option<Spanned<f32>>) -> Result<f32, ConfigError> {
    match v {
        None => Ok(1.0),
        Some(s) if *s.get_ref() == 1.0 || *s.get_ref() == -1.0 => Ok(*s.get_ref()),
        Some(s) => Err(src.err(
            s.span(),
            "sign",
            format!("must be 1 or -1, got {}", s.get_ref()),
        )),
    }
}

fn human_source(src: &Source, s: &Spanned<String>) -> Result<usize, ConfigError> {
    human_joint_index(s.get_ref()).ok_or_else(|| {
        src.err(
            s.span(),
            "source",
            format!(
                "unknown human joint `{}`; expected one of: {}",
                s.get_ref(),
                HUMAN_JOINT_NAMES.join(", ")
            ),
        )
    })
}

impl RobotHand {
    /// Reads a robot-hand file. The motor-model table is `motor_models` in the file (relative
    /// to it), by default `../motor-models.toml`; a `urdf` entry imports limits and mimic joints.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = read(path)?;
        let src = Source { path, text: &text };
        let raw: RawHand = toml::from_str(&text).map_err(|e| src.toml_err(&e))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let models_rel = raw
            .motor_models
            .as_ref()
            .map_or("../motor-models.toml", |s| s.get_ref().as_str());
        let models_path = dir.join(models_rel);
        let models = MotorModels::load(&models_path).map_err(|e| match (e, &raw.motor_models) {
            (ConfigError::Io { source, .. }, Some(s)) => src.err(
                s.span(),
                "motor_models",
                format!("cannot read {}: {source}", models_path.display()),
            ),
            (e, _) => e,
        })?;
        let urdf = match &raw.urdf {
            Some(u) => {
                let upath = dir.join(u.get_ref());
                Some(crate::urdf::Urdf::load(&upath)?)
            }
            None => None,
        };
        let mut hand = Self::from_raw(raw, &src, &models, urdf.as_ref())?;
        hand.path = Some(path.to_path_buf());
        Ok(hand)
    }

    /// Parses robot-hand TOML with a given motor-model table; `path` is used in errors.
    /// A `urdf` entry is ignored here (there is no directory to resolve it against): use
    /// [`RobotHand::load`] or [`RobotHand::apply_urdf`].
    pub fn parse(text: &str, path: &Path, models: &MotorModels) -> Result<Self, ConfigError> {
        let src = Source { path, text };
        let raw: RawHand = toml::from_str(text).map_err(|e| src.toml_err(&e))?;
        Self::from_raw(raw, &src, models, None)
    }

    fn from_raw(
        raw: RawHand,
        src: &Source,
        models: &MotorModels,
        urdf: Option<&crate::urdf::Urdf>,
    ) -> Result<Self, ConfigError> {
        let name = raw.name.get_ref().trim().to_string();
        if name.is_empty() {
            return Err(src.err(raw.name.span(), "name", "must not be empty"));
        }
        let bus_raw = raw.bus.unwrap_or_default();
        let mit_reply_id = match &bus_raw.mit_reply_id {
            None => 0,
            Some(s) if *s.get_ref() <= 0x7FF => *s.get_ref() as u16,
            Some(s) => {
                return Err(src.err(
                    s.span(),
                    "mit_reply_id",
                    format!("{:#X} is not an 11-bit CAN id", s.get_ref()),
                ));
            }
        };
        let bus = BusConfig {
            interface: bus_raw.interface.unwrap_or_else(|| "can0".into()),
            mit_reply_id,
        };

        let (c, _cspan) = split(raw.control);
        let rate_hz = match &c.rate_hz {
            Some(r) => {
                let x = finite_pos(src, r, "rate_hz")?;
                if !(MIN_RATE_HZ..=MAX_RATE_HZ).contains(&x) {
                    return Err(src.err(
                        r.span(),
                        "rate_hz",
                        format!("must be in [{MIN_RATE_HZ}, {MAX_RATE_HZ}] Hz, got {x}"),
                    ));
                }
                x
            }
            None => DEFAULT_RATE_HZ,
        };
        let max_step_ms = match &c.max_step_ms {
            Some(m) if *m.get_ref() == 0 => {
                return Err(src.err(m.span(), "max_step_ms", "must be > 0"));
            }
            Some(m) => *m.get_ref(),
            None => 50,
        };
        let control = ControlConfig {
            rate_hz,
            enable_timeout_ms: c.enable_timeout_ms.unwrap_or(2000),
            motor_silent_ms: c.motor_silent_ms.unwrap_or(100),
            max_step_ms,
        };

        let (f, _) = split(raw.filter);
        let filter = OneEuroConfig {
            enabled: f.enabled.unwrap_or(true),
            min_cutoff_hz: f
                .min_cutoff_hz
                .as_ref()
                .map_or(Ok(1.5), |v| finite_pos(src, v, "min_cutoff_hz"))?,
            beta: f
                .beta
                .as_ref()
                .map_or(Ok(0.02), |v| finite_nonneg(src, v, "beta"))?,
            d_cutoff_hz: f
                .d_cutoff_hz
                .as_ref()
                .map_or(Ok(1.0), |v| finite_pos(src, v, "d_cutoff_hz"))?,
        };

        let (t, _) = split(raw.tracking);
        let policy = match &t.policy {
            None => LostPolicy::Hold,
            Some(p) => match p.get_ref().as_str() {
                "hold" => LostPolicy::Hold,
                "relax" => LostPolicy::Relax,
                "home" => LostPolicy::Home,
                other => {
                    return Err(src.err(
                        p.span(),
                        "policy",
                        format!("unknown policy `{other}`; expected hold, relax or home"),
                    ));
                }
            },
        };
        let min_confidence = match &t.min_confidence {
            None => 0.5,
            Some(v) if (0.0..=1.0).contains(v.get_ref()) => *v.get_ref(),
            Some(v) => {
                return Err(src.err(
                    v.span(),
                    "min_confidence",
                    format!("must be in [0, 1], got {}", v.get_ref()),
                ));
            }
        };
        let tracking = TrackingConfig {
            min_confidence,
            lost_after_ms: t.lost_after_ms.unwrap_or(100),
            policy,
            relax_after_ms: t.relax_after_ms,
            relax_ramp_ms: t.relax_ramp_ms.unwrap_or(200),
            relax_kp_scale: t
                .relax_kp_scale
                .as_ref()
                .map_or(Ok(0.0), |v| finite_nonneg(src, v, "relax_kp_scale"))?,
            relax_kd_scale: t
                .relax_kd_scale
                .as_ref()
                .map_or(Ok(0.5), |v| finite_nonneg(src, v, "relax_kd_scale"))?,
        };

        let (s, _) = split(raw.simulation);
        let reply_len = match &s.reply_len {
            None => 8,
            Some(v) if *v.get_ref() == 6 || *v.get_ref() == 8 => *v.get_ref(),
            Some(v) => {
                return Err(src.err(
                    v.span(),
                    "reply_len",
                    format!("MIT replies are 6 or 8 bytes, got {}", v.get_ref()),
                ));
            }
        };
        let simulation = SimulationConfig {
            inertia: s
                .inertia
                .as_ref()
                .map_or(Ok(0.002), |v| finite_pos(src, v, "inertia"))?,
            damping: s
                .damping
                .as_ref()
                .map_or(Ok(0.02), |v| finite_nonneg(src, v, "damping"))?,
            quiet_timeout_ms: s.quiet_timeout_ms.unwrap_or(50),
            reply_len,
            drive_kp: s
                .drive_kp
                .as_ref()
                .map_or(Ok(20.0), |v| finite_pos(src, v, "drive_kp"))?,
            drive_kd: s
                .drive_kd
                .as_ref()
                .map_or(Ok(0.5), |v| finite_nonneg(src, v, "drive_kd"))?,
        };

        if raw.joint.is_empty() {
            return Err(src.err(0..0, "joint", "a robot hand needs at least one [[joint]]"));
        }
        let mut joints = Vec::with_capacity(raw.joint.len());
        let mut names: HashMap<String, usize> = HashMap::new();
        // Every CAN id a joint's motor uses, to catch collisions on the bus.
        let mut ids: HashMap<u32, String> = HashMap::new();
        for rj in &raw.joint {
            let j = rj.get_ref();
            let jname = j.name.get_ref().clone();
            if names.insert(jname.clone(), joints.len()).is_some() {
                return Err(src.err(
                    j.name.span(),
                    "name",
                    format!("joint `{jname}` is defined twice"),
                ));
            }
            let joint = parse_joint(src, rj, models)?;
            for id in can_ids_of(&joint.motor) {
                if let Some(other) = ids.insert(id, jname.clone()) {
                    let field = match joint.motor {
                        MotorConfig::Mit { .. } => "motor_id",
                        MotorConfig::Canopen { .. } => "node_id",
                    };
                    let span = j
                        .motor_id
                        .as_ref()
                        .or(j.node_id.as_ref())
                        .map_or(rj.span(), |s| s.span());
                    return Err(src.err(
                        span,
                        field,
                        format!("CAN id {id:#05X} of joint `{jname}` is already used by `{other}`"),
                    ));
                }
            }
            joints.push(joint);
        }
        if joints
            .iter()
            .any(|j| matches!(j.motor, MotorConfig::Mit { .. }))
        {
            if let Some(other) = ids.get(&(mit_reply_id as u32)) {
                let span = bus_raw.mit_reply_id.as_ref().map_or(0..0, |s| s.span());
                return Err(src.err(
                    span,
                    "mit_reply_id",
                    format!("MIT reply id {mit_reply_id:#05X} is already used by joint `{other}`"),
                ));
            }
        }
        // NMT (0x000) and SYNC (0x080) are broadcast: an MIT motor or reply id must avoid them
        // whenever a CANopen drive shares the bus.
        let any_canopen = joints
            .iter()
            .any(|j| matches!(j.motor, MotorConfig::Canopen { .. }));
        if any_canopen {
            for (rj, j) in raw.joint.iter().zip(&joints) {
                if let MotorConfig::Mit { motor_id, .. } = j.motor {
                    if motor_id == 0
                        || motor_id == 0x080
                        || mit_reply_id == 0
                        || mit_reply_id == 0x080
                    {
                        return Err(src.err(rj.span(), "motor_id", "an MIT id or mit_reply_id of 0x000 or 0x080 collides with CANopen NMT/SYNC on this bus"));
                    }
                }
            }
        }

        let mut mimics = Vec::new();
        for rm in &raw.mimic {
            let m = rm.get_ref();
            let follows = *names.get(m.follows.get_ref()).ok_or_else(|| {
                src.err(
                    m.follows.span(),
                    "follows",
                    format!("no motorised joint named `{}`", m.follows.get_ref()),
                )
            })?;
            if names.contains_key(m.name.get_ref()) {
                return Err(src.err(
                    m.name.span(),
                    "name",
                    format!(
                        "`{}` is a motorised joint, it cannot also be a mimic",
                        m.name.get_ref()
                    ),
                ));
            }
            if !m.multiplier.is_finite() || !m.offset_deg.is_finite() {
                return Err(src.err(
                    rm.span(),
                    "multiplier",
                    "multiplier and offset_deg must be finite",
                ));
            }
            mimics.push(MimicJoint {
                name: m.name.get_ref().clone(),
                follows,
                multiplier: m.multiplier,
                offset_deg: m.offset_deg,
            });
        }

        let mut hand = RobotHand {
            name,
            path: None,
            bus,
            control,
            filter,
            tracking,
            simulation,
            joints,
            mimics,
        };
        if let Some(u) = urdf {
            // URDF errors keep the URDF's own path and line.
            hand.apply_urdf(u)?;
        }
        Ok(hand)
    }

    /// Replaces position and velocity limits of joints that the URDF names, and adds its mimic
    /// joints. Joints the URDF does not mention keep their limits.
    pub fn apply_urdf(&mut self, urdf: &crate::urdf::Urdf) -> Result<(), ConfigError> {
        let path = urdf.path.clone();
        for j in &mut self.joints {
            if let Some(u) = urdf.joints.iter().find(|u| u.name == j.name) {
                if let Some(l) = u.limit {
                    let (lo, hi) = (l.lower.to_degrees() as f32, l.upper.to_degrees() as f32);
                    if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
                        return Err(ConfigError::Invalid {
                            path: path.clone(),
                            line: u.line,
                            column: 1,
                            field: "limit".into(),
                            message: format!(
                                "joint `{}`: lower {} ≥ upper {}",
                                u.name, l.lower, l.upper
                            ),
                        });
                    }
                    let vel = if l.velocity > 0.0 {
                        l.velocity.to_degrees() as f32
                    } else {
                        j.limits.velocity_deg_s
                    };
                    if let MotorConfig::Mit { ranges, model, .. } = &j.motor {
                        let at_motor = |deg: f32| (deg - j.zero_deg).to_radians() * j.ratio;
                        let out_of_range = [lo, hi].iter().any(|&d| {
                            !(ranges.position.min..=ranges.position.max).contains(&at_motor(d))
                        });
                        if out_of_range || vel.to_radians() * j.ratio.abs() > ranges.velocity.max {
                            return Err(ConfigError::Invalid {
                                path: path.clone(),
                                line: u.line,
                                column: 1,
                                field: "limit".into(),
                                message: format!(
                                    "joint `{}`: URDF limits [{lo:.1}°, {hi:.1}°] at {vel:.0}°/s exceed {model}'s range",
                                    u.name
                                ),
                            });
                        }
                    }
                    j.limits.min_deg = lo;
                    j.limits.max_deg = hi;
                    j.limits.velocity_deg_s = vel;
                    j.home_deg = j.home_deg.clamp(lo, hi);
                }
            }
        }
        for u in &urdf.joints {
            if let Some(m) = &u.mimic {
                if self.mimics.iter().any(|x| x.name == u.name) {
                    continue;
                }
                let follows = self
                    .joints
                    .iter()
                    .position(|j| j.name == m.joint)
                    .ok_or_else(|| ConfigError::Invalid {
                        path: path.clone(),
                        line: u.line,
                        column: 1,
                        field: "mimic".into(),
                        message: format!(
                            "joint `{}` mimics `{}`, which is not a motorised joint of the hand",
                            u.name, m.joint
                        ),
                    })?;
                self.mimics.push(MimicJoint {
                    name: u.name.clone(),
                    follows,
                    multiplier: m.multiplier as f32,
                    offset_deg: m.offset.to_degrees() as f32,
                });
            }
        }
        Ok(())
    }

    /// Index of a motorised joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Control period (1 / rate).
    pub fn period(&self) -> std::time::Duration {
        std::time::Duration::from_secs_f64(1.0 / self.control.rate_hz as f64)
    }
}

fn split<T: Default>(s: Option<Spanned<T>>) -> (T, Range<usize>) {
    match s {
        Some(s) => {
            let span = s.span();
            (s.into_inner(), span)
        }
        None => (T::default(), 0..0),
    }
}

/// The CAN ids a motor occupies (MIT: its command id; the shared reply id is checked apart).
pub(crate) fn can_ids_of(m: &MotorConfig) -> Vec<u32> {
    match m {
        MotorConfig::Mit { motor_id, .. } => vec![*motor_id as u32],
        MotorConfig::Canopen { node_id, .. } => {
            let n = *node_id as u32;
            vec![
                0x080 + n,
                0x180 + n,
                0x200 + n,
                0x580 + n,
                0x600 + n,
                0x700 + n,
            ]
        }
    }
}

fn parse_joint(
    src: &Source,
    rj: &Spanned<RawJoint>,
    models: &MotorModels,
) -> Result<JointConfig, ConfigError> {
    let j = rj.get_ref();
    let jname = j.name.get_ref().clone();
    let whole = rj.span();
    let need = |field: &str| {
        src.err(
            whole.clone(),
            field,
            format!("joint `{jname}`: missing field `{field}`"),
        )
    };
    let protocol = j.protocol.as_ref().map_or("mit", |p| p.get_ref().as_str());
    let motor = match protocol {
        "mit" => {
            let id = j.motor_id.as_ref().ok_or_else(|| need("motor_id"))?;
            // The reply carries the id in one byte, so MIT ids stop at 255.
            if !(1..=0xFF).contains(id.get_ref()) {
                return Err(src.err(
                    id.span(),
                    "motor_id",
                    format!("MIT motor ids are 1..=255, got {}", id.get_ref()),
                ));
            }
            let model = j.model.as_ref().ok_or_else(|| need("model"))?;
            let ranges = *models.get(model.get_ref()).ok_or_else(|| {
                let known: Vec<&str> = models.names().collect();
                src.err(
                    model.span(),
                    "model",
                    format!(
                        "unknown motor model `{}`; known: {}",
                        model.get_ref(),
                        known.join(", ")
                    ),
                )
            })?;
            MotorConfig::Mit {
                motor_id: *id.get_ref() as u16,
                model: model.get_ref().clone(),
                ranges,
            }
        }
        "canopen" => {
            let node = j.node_id.as_ref().ok_or_else(|| need("node_id"))?;
            if !(1..=127).contains(node.get_ref()) {
                return Err(src.err(
                    node.span(),
                    "node_id",
                    format!("CANopen node ids are 1..=127, got {}", node.get_ref()),
                ));
            }
            let cpr = j
                .counts_per_rad
                .as_ref()
                .ok_or_else(|| need("counts_per_rad"))?;
            if !(cpr.get_ref().is_finite() && *cpr.get_ref() > 0.0) {
                return Err(src.err(cpr.span(), "counts_per_rad", "must be a finite number > 0"));
            }
            MotorConfig::Canopen {
                node_id: *node.get_ref() as u8,
                counts_per_rad: *cpr.get_ref(),
            }
        }
        other => {
            let span = j.protocol.as_ref().map_or(whole.clone(), |p| p.span());
            return Err(src.err(
                span,
                "protocol",
                format!("unknown protocol `{other}`; expected mit or canopen"),
            ));
        }
    };
    let lim = j
        .position_limits_deg
        .as_ref()
        .ok_or_else(|| need("position_limits_deg"))?;
    let [lo, hi] = *lim.get_ref();
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(src.err(
            lim.span(),
            "position_limits_deg",
            format!("need finite [min, max] with min < max, got [{lo}, {hi}]"),
        ));
    }
    let vel = finite_pos(
        src,
        j.velocity_limit_deg_s
            .as_ref()
            .ok_or_else(|| need("velocity_limit_deg_s"))?,
        "velocity_limit_deg_s",
    )?;
    let acc = finite_pos(
        src,
        j.acceleration_limit_deg_s2
            .as_ref()
            .ok_or_else(|| need("acceleration_limit_deg_s2"))?,
        "acceleration_limit_deg_s2",
    )?;
    let ratio = match &j.ratio {
        None => 1.0,
        Some(r) if r.get_ref().is_finite() && *r.get_ref() != 0.0 => *r.get_ref(),
        Some(r) => return Err(src.err(r.span(), "ratio", "must be finite and non-zero")),
    };
    let zero_deg = j.zero_deg.unwrap_or(0.0);
    // NaN would pass every range check below and reach the motor as a NaN target.
    if !zero_deg.is_finite() {
        return Err(src.err(
            whole.clone(),
            "zero_deg",
            format!("must be a finite number, got {zero_deg}"),
        ));
    }
    let (kp, kd) = match &motor {
        MotorConfig::Mit { ranges, model, .. } => {
            let kp_s = j.kp.as_ref().ok_or_else(|| need("kp"))?;
            let kd_s = j.kd.as_ref().ok_or_else(|| need("kd"))?;
            let kp = finite_nonneg(src, kp_s, "kp")?;
            let kd = finite_nonneg(src, kd_s, "kd")?;
            if kp < ranges.kp.min || kp > ranges.kp.max {
                return Err(src.err(
                    kp_s.span(),
                    "kp",
                    format!(
                        "{kp} is outside {model}'s Kp range [{}, {}]",
                        ranges.kp.min, ranges.kp.max
                    ),
                ));
            }
            if kd < ranges.kd.min || kd > ranges.kd.max {
                return Err(src.err(
                    kd_s.span(),
                    "kd",
                    format!(
                        "{kd} is outside {model}'s Kd range [{}, {}]",
                        ranges.kd.min, ranges.kd.max
                    ),
                ));
            }
            // The whole joint range, seen at the motor, must be encodable.
            for deg in [lo, hi] {
                let m = (deg - zero_deg).to_radians() * ratio;
                if m < ranges.position.min || m > ranges.position.max {
                    return Err(src.err(lim.span(), "position_limits_deg", format!("{deg}° is {m:.3} rad at the motor, outside {model}'s range [{}, {}] rad", ranges.position.min, ranges.position.max)));
                }
            }
            let vm = vel.to_radians() * ratio.abs();
            if vm > ranges.velocity.max {
                let span = j
                    .velocity_limit_deg_s
                    .as_ref()
                    .map_or(whole.clone(), |s| s.span());
                return Err(src.err(
                    span,
                    "velocity_limit_deg_s",
                    format!(
                        "{vel}°/s is {vm:.2} rad/s at the motor, above {model}'s {} rad/s",
                        ranges.velocity.max
                    ),
                ));
            }
            (kp, kd)
        }
        MotorConfig::Canopen { counts_per_rad, .. } => {
            // The whole joint range, seen at the drive, must fit the 32-bit target position
            // (and the velocity limit the 32-bit profile velocity), or the drive would get a
            // saturated target: the check MIT's packing ranges give.
            for deg in [lo, hi] {
                let counts = f64::from((deg - zero_deg).to_radians() * ratio) * counts_per_rad;
                if !(f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&counts) {
                    return Err(src.err(
                        lim.span(),
                        "position_limits_deg",
                        format!(
                            "{deg}° is {counts:.3e} counts at the drive ({counts_per_rad} counts/rad), \
                             outside the 32-bit target position's range"
                        ),
                    ));
                }
            }
            let counts_s = f64::from(vel.to_radians() * ratio.abs()) * counts_per_rad;
            if counts_s > f64::from(i32::MAX) {
                let span = j
                    .velocity_limit_deg_s
                    .as_ref()
                    .map_or(whole.clone(), |s| s.span());
                return Err(src.err(
                    span,
                    "velocity_limit_deg_s",
                    format!(
                        "{vel}°/s is {counts_s:.3e} counts/s at the drive, outside the 32-bit \
                         profile velocity's range"
                    ),
                ));
            }
            (
                j.kp.as_ref()
                    .map_or(Ok(0.0), |v| finite_nonneg(src, v, "kp"))?,
                j.kd.as_ref()
                    .map_or(Ok(0.0), |v| finite_nonneg(src, v, "kd"))?,
            )
        }
    };
    let home_deg = match &j.home_deg {
        None => 0.0f32.clamp(lo, hi),
        Some(h) if (lo..=hi).contains(h.get_ref()) => *h.get_ref(),
        Some(h) => {
            return Err(src.err(
                h.span(),
                "home_deg",
                format!(
                    "{} is outside the position limits [{lo}, {hi}]",
                    h.get_ref()
                ),
            ));
        }
    };
    let mapping = match (&j.source, &j.terms) {
        (Some(_), Some(t)) => {
            let span = t.first().map_or(whole.clone(), |x| x.span());
            return Err(src.err(
                span,
                "terms",
                "give either `source` (with sign/scale) or `terms`, not both",
            ));
        }
        (Some(s), None) => {
            let gain = sign_of(src, &j.sign)? * j.scale.unwrap_or(1.0);
            Mapping {
                terms: vec![MappingTerm {
                    source: human_source(src, s)?,
                    gain,
                }],
                offset_deg: j.offset_deg.unwrap_or(0.0),
            }
        }
        (None, Some(ts)) => {
            let mut terms = Vec::new();
            for t in ts {
                let t = t.get_ref();
                terms.push(MappingTerm {
                    source: human_source(src, &t.source)?,
                    gain: sign_of(src, &t.sign)? * t.scale.unwrap_or(1.0),
                });
            }
            if j.sign.is_some() || j.scale.is_some() {
                return Err(src.err(
                    whole,
                    "sign",
                    "with `terms`, put sign and scale inside each term",
                ));
            }
            Mapping {
                terms,
                offset_deg: j.offset_deg.unwrap_or(0.0),
            }
        }
        (None, None) => Mapping {
            terms: Vec::new(),
            offset_deg: j.offset_deg.unwrap_or(home_deg),
        },
    };
    if mapping.terms.iter().any(|t| !t.gain.is_finite()) || !mapping.offset_deg.is_finite() {
        return Err(src.err(whole, "scale", "scale and offset_deg must be finite"));
    }
    Ok(JointConfig {
        name: jname,
        motor,
        limits: JointLimits {
            min_deg: lo,
            max_deg: hi,
            velocity_deg_s: vel,
            acceleration_deg_s2: acc,
        },
        kp,
        kd,
        ratio,
        zero_deg,
        home_deg,
        mapping,
    })
}
