//! 22 human angles → robot joint targets: map, clamp, smooth, rate-limit, and apply the
//! tracking-loss policy.
//!
//! Per joint and per step: `goal = clamp(offset + Σ gain·human[source])` →
//! One Euro filter → clamp → velocity/acceleration limiter. When the estimate is bad (lost,
//! confidence below `min_confidence`, or a NaN in a source angle) the goal is held; once the last
//! good estimate is `lost_after_ms` old the configured policy takes over. Everything sent on
//! is finite and within the joint limits.

use std::time::Duration;

use crate::config::{JointConfig, LostPolicy, RobotHand, TrackingConfig};
use crate::filter::{OneEuro, RateLimiter};
use crate::names::HUMAN_JOINTS;

/// Whether the vision side is tracking the hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrackingState {
    /// The hand is tracked.
    Tracking,
    /// The hand is lost (searching, or out of view).
    Lost,
}

/// One estimate from the vision side: 22 angles in degrees (CyberGlove order, see
/// [`crate::HUMAN_JOINT_NAMES`]), a confidence in [0, 1] and the tracking state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandEstimate {
    /// Angles, degrees, flexion positive.
    pub angles_deg: [f32; HUMAN_JOINTS],
    /// Confidence, 0 (none) … 1.
    pub confidence: f32,
    /// Tracking state.
    pub tracking: TrackingState,
}

impl HandEstimate {
    /// A tracked estimate with full confidence.
    pub fn tracked(angles_deg: [f32; HUMAN_JOINTS]) -> Self {
        Self {
            angles_deg,
            confidence: 1.0,
            tracking: TrackingState::Tracking,
        }
    }

    /// A "hand lost" estimate (angles zero, confidence zero).
    pub fn lost() -> Self {
        Self {
            angles_deg: [0.0; HUMAN_JOINTS],
            confidence: 0.0,
            tracking: TrackingState::Lost,
        }
    }
}

/// What the retargeter is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RetargetMode {
    /// Following good estimates.
    Following,
    /// Estimates are bad but for less than `lost_after_ms`: holding the last goal.
    Grace,
    /// The tracking-loss policy is active.
    Lost(LostPolicy),
}

/// A target for one robot joint, in joint space.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JointTarget {
    /// Position, degrees (within the joint's limits).
    pub position_deg: f32,
    /// Velocity of the rate-limited trajectory, degrees per second.
    pub velocity_deg_s: f32,
    /// Position gain to send (the configured gain, scaled down when relaxing).
    pub kp: f32,
    /// Damping gain to send.
    pub kd: f32,
}

/// The retargeting state of a whole hand.
#[derive(Clone, Debug)]
pub struct Retargeter {
    joints: Vec<JointConfig>,
    tracking: TrackingConfig,
    max_step: f32,
    filters: Vec<OneEuro>,
    limiters: Vec<RateLimiter>,
    goals: Vec<f32>,
    targets: Vec<JointTarget>,
    last_now: Option<Duration>,
    last_good: Option<Duration>,
    started: Duration,
    /// 1 = full gains, 0 = relaxed gains.
    gain_blend: f32,
    mode: RetargetMode,
}

impl Retargeter {
    /// A retargeter for this hand, at rest at each joint's `home_deg`.
    pub fn new(hand: &RobotHand) -> Self {
        let joints = hand.joints.clone();
        let filters = joints.iter().map(|_| OneEuro::new(hand.filter)).collect();
        let limiters = joints
            .iter()
            .map(|j| {
                RateLimiter::new(
                    j.home_deg,
                    j.limits.velocity_deg_s,
                    j.limits.acceleration_deg_s2,
                )
            })
            .collect();
        let goals = joints.iter().map(|j| j.home_deg).collect();
        let targets = joints
            .iter()
            .map(|j| JointTarget {
                position_deg: j.home_deg,
                velocity_deg_s: 0.0,
                kp: j.kp,
                kd: j.kd,
            })
            .collect();
        Self {
            joints,
            tracking: hand.tracking,
            max_step: hand.control.max_step_ms as f32 / 1000.0,
            filters,
            limiters,
            goals,
            targets,
            last_now: None,
            last_good: None,
            started: Duration::ZERO,
            gain_blend: 1.0,
            mode: RetargetMode::Lost(hand.tracking.policy),
        }
    }

    /// Starts from measured joint positions (degrees; `None` or non-finite: `home_deg`),
    /// clamped to the limits, at rest, at time `now`. Called when the motors are enabled, so
    /// the first targets continue from where the hand really is.
    pub fn reset_to(&mut self, now: Duration, measured_deg: &[Option<f32>]) {
        for (i, j) in self.joints.iter().enumerate() {
            let m = measured_deg
                .get(i)
                .copied()
                .flatten()
                .filter(|x| x.is_finite())
                .unwrap_or(j.home_deg);
            let p = j.limits.clamp(m);
            self.limiters[i].reset(p);
            self.goals[i] = p;
            self.filters[i].reset();
            self.targets[i] = JointTarget {
                position_deg: p,
                velocity_deg_s: 0.0,
                kp: j.kp,
                kd: j.kd,
            };
        }
        self.last_now = Some(now);
        self.last_good = None;
        self.started = now;
        self.gain_blend = 1.0;
        self.mode = RetargetMode::Grace;
    }

    /// The goal the mapping gives for an estimate, clamped to the limits (no filtering, no
    /// rate limiting). NaN sources give the joint's current goal.
    pub fn map(&self, angles_deg: &[f32; HUMAN_JOINTS]) -> Vec<f32> {
        self.joints
            .iter()
            .zip(&self.goals)
            .map(|(j, g)| {
                let x = j.mapping.eval(angles_deg);
                if x.is_finite() { j.limits.clamp(x) } else { *g }
            })
            .collect()
    }

    /// Whether an estimate is good enough to follow.
    pub fn is_good(&self, e: &HandEstimate) -> bool {
        e.tracking == TrackingState::Tracking
            && e.confidence.is_finite()
            && e.confidence >= self.tracking.min_confidence
            && self.joints.iter().all(|j| {
                j.mapping
                    .terms
                    .iter()
                    .all(|t| e.angles_deg[t.source].is_finite())
            })
    }

    /// Advances to `now`. `estimate` is the estimate that arrived since the last step (`None`
    /// if none did); `measured_deg` the joints' measured positions, used while relaxed so the
    /// target follows a limp finger (and a later re-grip starts where it is).
    pub fn step(
        &mut self,
        now: Duration,
        estimate: Option<&HandEstimate>,
        measured_deg: &[Option<f32>],
    ) -> &[JointTarget] {
        let dt_raw = self
            .last_now
            .map_or(0.0, |t| now.saturating_sub(t).as_secs_f32());
        // A stalled caller must not turn into one large (if rate-limited) jump.
        let dt = dt_raw.min(self.max_step);
        self.last_now = Some(now);
        let good = estimate.filter(|e| self.is_good(e));
        let ramp = self.tracking.relax_ramp_ms as f32 / 1000.0;
        let blend_step = if ramp > 0.0 { dt / ramp } else { 1.0 };

        let mut relaxing = false;
        if let Some(e) = good {
            let reacquired = matches!(self.mode, RetargetMode::Lost(_));
            self.last_good = Some(now);
            self.mode = RetargetMode::Following;
            for (i, j) in self.joints.iter().enumerate() {
                let g = j.limits.clamp(j.mapping.eval(&e.angles_deg));
                if reacquired {
                    self.filters[i].reset();
                }
                self.goals[i] = j.limits.clamp(self.filters[i].filter(g, dt));
            }
        } else {
            let since = self.last_good.unwrap_or(self.started);
            let age = now.saturating_sub(since);
            let lost_after = Duration::from_millis(self.tracking.lost_after_ms as u64);
            if age < lost_after {
                self.mode = RetargetMode::Grace;
            } else {
                let policy = self.tracking.policy;
                self.mode = RetargetMode::Lost(policy);
                let relax_at = self
                    .tracking
                    .relax_after_ms
                    .map(|ms| lost_after + Duration::from_millis(ms as u64));
                relaxing = policy == LostPolicy::Relax || relax_at.is_some_and(|t| age >= t);
                if policy == LostPolicy::Home {
                    for (g, j) in self.goals.iter_mut().zip(&self.joints) {
                        *g = j.home_deg;
                    }
                }
            }
        }
        self.gain_blend = if relaxing {
            (self.gain_blend - blend_step).max(0.0)
        } else {
            (self.gain_blend + blend_step).min(1.0)
        };

        let (rk, rd) = (self.tracking.relax_kp_scale, self.tracking.relax_kd_scale);
        let b = self.gain_blend;
        for (i, j) in self.joints.iter().enumerate() {
            let lim = &mut self.limiters[i];
            if relaxing {
                // Limp: the target follows the finger so that gains coming back do not yank it.
                if let Some(m) = measured_deg
                    .get(i)
                    .copied()
                    .flatten()
                    .filter(|x| x.is_finite())
                {
                    lim.reset(j.limits.clamp(m));
                    self.goals[i] = lim.position;
                }
            }
            let p = j.limits.clamp(lim.step(self.goals[i], dt));
            lim.position = p;
            self.targets[i] = JointTarget {
                position_deg: p,
                velocity_deg_s: lim.velocity,
                kp: j.kp * (rk + (1.0 - rk) * b),
                kd: j.kd * (rd + (1.0 - rd) * b),
            };
        }
        &self.targets
    }

    /// The current targets.
    pub fn targets(&self) -> &[JointTarget] {
        &self.targets
    }

    /// What the retargeter is doing.
    pub fn mode(&self) -> RetargetMode {
        self.mode
    }

    /// When the last good estimate arrived.
    pub fn last_good(&self) -> Option<Duration> {
        self.last_good
    }

    /// 1 = full gains, 0 = fully relaxed.
    pub fn gain_blend(&self) -> f32 {
        self.gain_blend
    }

    /// The joints, in command order.
    pub fn joints(&self) -> &[JointConfig] {
        &self.joints
    }
}

/// The full robot pose: motorised joint values followed by the mimic joints derived from them.
pub fn robot_pose(hand: &RobotHand, joint_deg: &[f32]) -> Vec<(String, f32)> {
    let mut v: Vec<(String, f32)> = hand
        .joints
        .iter()
        .zip(joint_deg)
        .map(|(j, &d)| (j.name.clone(), d))
        .collect();
    for m in &hand.mimics {
        let src = joint_deg.get(m.follows).copied().unwrap_or(f32::NAN);
        v.push((m.name.clone(), m.multiplier * src + m.offset_deg));
    }
    v
}
