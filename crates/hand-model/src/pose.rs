//! The pose vector: 22 joint angles in degrees.

use serde::{Deserialize, Serialize};

use crate::joint::{JOINT_COUNT, Joint};

/// Why a pose (or an angle) was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// An angle was NaN or infinite.
    #[error("joint `{joint}`: angle {value} is not a finite number")]
    NotFinite {
        /// The joint whose angle was refused.
        joint: Joint,
        /// The offending value.
        value: f32,
    },
    /// An angle lies outside the joint's range of motion.
    #[error("joint `{joint}`: angle {value}° is outside its range {min}° … {max}°")]
    OutOfRange {
        /// The joint whose angle was refused.
        joint: Joint,
        /// The offending value.
        value: f32,
        /// Smallest allowed angle.
        min: f32,
        /// Largest allowed angle.
        max: f32,
    },
    /// A slice had the wrong number of angles.
    #[error("a pose has {JOINT_COUNT} angles, got {0}")]
    WrongLength(usize),
}

/// A hand pose: 22 finite joint angles in degrees, CyberGlove order, flexion positive.
///
/// Every angle is finite by construction (constructors refuse NaN and infinities); ranges are
/// checked separately with [`crate::JointLimits`], because a clamped and an unclamped pose are
/// both legitimate values to hold.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "PoseRepr", into = "PoseRepr")]
pub struct HandPose {
    angles: [f32; JOINT_COUNT],
}

/// Serialised form: a plain array of 22 degrees, validated on the way in.
#[derive(Serialize, Deserialize)]
#[serde(transparent)]
struct PoseRepr([f32; JOINT_COUNT]);

impl TryFrom<PoseRepr> for HandPose {
    type Error = PoseError;
    fn try_from(r: PoseRepr) -> Result<Self, PoseError> {
        HandPose::from_degrees(r.0)
    }
}
impl From<HandPose> for PoseRepr {
    fn from(p: HandPose) -> Self {
        PoseRepr(p.angles)
    }
}

impl Default for HandPose {
    fn default() -> Self {
        HandPose::ZERO
    }
}

impl HandPose {
    /// All angles zero: the flat open hand with fingers together.
    pub const ZERO: HandPose = HandPose {
        angles: [0.0; JOINT_COUNT],
    };

    /// A pose from 22 angles in degrees; NaN or infinity is an error naming the joint.
    pub fn from_degrees(angles: [f32; JOINT_COUNT]) -> Result<Self, PoseError> {
        for (j, &a) in Joint::ALL.iter().zip(angles.iter()) {
            check_finite(*j, a)?;
        }
        Ok(HandPose { angles })
    }

    /// A pose from a slice that must hold exactly 22 angles.
    pub fn from_slice(angles: &[f32]) -> Result<Self, PoseError> {
        let a: [f32; JOINT_COUNT] = angles
            .try_into()
            .map_err(|_| PoseError::WrongLength(angles.len()))?;
        HandPose::from_degrees(a)
    }

    /// The 22 angles in degrees.
    pub fn angles(&self) -> &[f32; JOINT_COUNT] {
        &self.angles
    }

    /// One angle in degrees.
    pub fn get(&self, j: Joint) -> f32 {
        self.angles[j.index()]
    }

    /// Sets one angle; NaN or infinity is refused and leaves the pose unchanged.
    pub fn set(&mut self, j: Joint, deg: f32) -> Result<(), PoseError> {
        check_finite(j, deg)?;
        self.angles[j.index()] = deg;
        Ok(())
    }

    /// This pose with one angle changed (builder style).
    pub fn with(mut self, j: Joint, deg: f32) -> Result<Self, PoseError> {
        self.set(j, deg)?;
        Ok(self)
    }

    /// Linear interpolation: `t = 0` gives `self`, `t = 1` gives `other`.
    ///
    /// `t` is clamped to `[0, 1]` (a NaN `t` counts as 0), so the result always lies between
    /// the two poses and stays finite.
    pub fn lerp(&self, other: &HandPose, t: f32) -> HandPose {
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
        let mut angles = [0.0; JOINT_COUNT];
        for (i, a) in angles.iter_mut().enumerate() {
            let (x, y) = (self.angles[i], other.angles[i]);
            // a + (b - a)·t can overflow for huge opposite angles; this form cannot.
            *a = x * (1.0 - t) + y * t;
        }
        HandPose { angles }
    }
}

fn check_finite(joint: Joint, value: f32) -> Result<(), PoseError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(PoseError::NotFinite { joint, value })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_and_infinity_name_the_joint() {
        let mut a = [0.0; JOINT_COUNT];
        a[5] = f32::NAN;
        let e = HandPose::from_degrees(a).unwrap_err();
        assert!(e.to_string().contains("index_pip"), "{e}");
        let mut p = HandPose::ZERO;
        let e = p.set(Joint::WristYaw, f32::INFINITY).unwrap_err();
        assert!(e.to_string().contains("wrist_yaw"), "{e}");
        assert_eq!(p, HandPose::ZERO);
        assert_eq!(
            HandPose::from_slice(&[0.0; 3]),
            Err(PoseError::WrongLength(3))
        );
    }

    #[test]
    fn lerp_ends_and_middle() {
        let a = HandPose::ZERO.with(Joint::IndexMcp, 10.0).unwrap();
        let b = HandPose::ZERO.with(Joint::IndexMcp, 90.0).unwrap();
        assert_eq!(a.lerp(&b, 0.0), a);
        assert_eq!(a.lerp(&b, 1.0), b);
        assert_eq!(a.lerp(&b, 0.25).get(Joint::IndexMcp), 30.0);
        assert_eq!(a.lerp(&b, 7.0), b);
        assert_eq!(a.lerp(&b, f32::NAN), a);
    }

    #[test]
    fn serde_round_trip_and_refuses_bad_arrays() {
        let p = HandPose::ZERO.with(Joint::ThumbIp, 12.5).unwrap();
        let s = serde_json::to_string(&p).unwrap();
        let back: HandPose = serde_json::from_str(&s).unwrap();
        assert_eq!(back, p);
        assert!(serde_json::from_str::<HandPose>("[1,2,3]").is_err());
    }
}
