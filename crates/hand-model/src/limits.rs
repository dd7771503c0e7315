//! Ranges of motion and clamping.

use serde::{Deserialize, Serialize};

use crate::joint::{JOINT_COUNT, Joint};
use crate::pose::{HandPose, PoseError};

/// Per-joint ranges of motion in degrees (inclusive).
///
/// [`JointLimits::default`] is the population range of `docs/hand-model.md` §3;
/// [`crate::HandShape::limits`] narrows it for one individual.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointLimits {
    /// Smallest angle of each joint.
    pub min: [f32; JOINT_COUNT],
    /// Largest angle of each joint.
    pub max: [f32; JOINT_COUNT],
}

/// Default (min, max) per joint, degrees, CyberGlove order.
///
/// Thumb rotation goes to 75° (the glove-style target says ±60°) because the ASL digits
/// 6–9 and "O" need the thumb opposed further to reach the ring and little fingertips.
/// Abductions may go slightly negative (fingers crossing toward each other).
const DEFAULT_LIMITS: [(f32, f32); JOINT_COUNT] = [
    (-60.0, 75.0), // thumb_rotation
    (-10.0, 55.0), // thumb_mcp
    (-15.0, 80.0), // thumb_ip
    (0.0, 60.0),   // thumb_abduction
    (-45.0, 90.0), // index_mcp
    (0.0, 110.0),  // index_pip
    (0.0, 90.0),   // index_dip
    (-45.0, 90.0), // middle_mcp
    (0.0, 110.0),  // middle_pip
    (0.0, 90.0),   // middle_dip
    (-10.0, 25.0), // middle_index_abduction (17±3)
    (-45.0, 90.0), // ring_mcp
    (0.0, 110.0),  // ring_pip
    (0.0, 90.0),   // ring_dip
    (-10.0, 20.0), // ring_middle_abduction (14±2)
    (-45.0, 90.0), // little_mcp
    (0.0, 110.0),  // little_pip
    (0.0, 90.0),   // little_dip
    (-10.0, 40.0), // little_ring_abduction (32±7)
    (0.0, 40.0),   // palm_arch
    (-70.0, 75.0), // wrist_pitch: extension 70, flexion 75
    (-35.0, 20.0), // wrist_yaw: ulnar 35, radial 20
];

impl Default for JointLimits {
    fn default() -> Self {
        let mut min = [0.0; JOINT_COUNT];
        let mut max = [0.0; JOINT_COUNT];
        for (i, (lo, hi)) in DEFAULT_LIMITS.iter().enumerate() {
            min[i] = *lo;
            max[i] = *hi;
        }
        JointLimits { min, max }
    }
}

impl JointLimits {
    /// The range of one joint.
    pub fn range(&self, j: Joint) -> (f32, f32) {
        (self.min[j.index()], self.max[j.index()])
    }

    /// Clamps every angle independently into `[min, max]` of its joint.
    ///
    /// Clamping is per joint and has no coupling: an angle above the range becomes `max`,
    /// below becomes `min`, inside is unchanged. A pose is always finite, so the result is too.
    pub fn clamp(&self, pose: &HandPose) -> HandPose {
        let mut a = *pose.angles();
        for (i, v) in a.iter_mut().enumerate() {
            // max-then-min, not f32::clamp: that panics when a user's limits have min > max.
            *v = v.max(self.min[i]).min(self.max[i]);
        }
        // Limits are finite unless a user wrote NaN into them; fall back to the input then.
        HandPose::from_degrees(a).unwrap_or(*pose)
    }

    /// The first joint (in index order) outside its range, as an error.
    pub fn check(&self, pose: &HandPose) -> Result<(), PoseError> {
        for j in Joint::ALL {
            self.check_angle(j, pose.get(j))?;
        }
        Ok(())
    }

    /// Checks one angle against its joint's range (NaN is refused too).
    pub fn check_angle(&self, joint: Joint, value: f32) -> Result<(), PoseError> {
        if !value.is_finite() {
            return Err(PoseError::NotFinite { joint, value });
        }
        let (min, max) = self.range(joint);
        if value < min || value > max {
            return Err(PoseError::OutOfRange {
                joint,
                value,
                min,
                max,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamp_moves_only_out_of_range_angles() {
        let l = JointLimits::default();
        let p = HandPose::ZERO
            .with(Joint::IndexPip, 150.0)
            .unwrap()
            .with(Joint::IndexMcp, -80.0)
            .unwrap()
            .with(Joint::MiddleMcp, 30.0)
            .unwrap();
        let c = l.clamp(&p);
        assert_eq!(c.get(Joint::IndexPip), 110.0);
        assert_eq!(c.get(Joint::IndexMcp), -45.0);
        assert_eq!(c.get(Joint::MiddleMcp), 30.0);
        assert!(l.check(&c).is_ok());
        let e = l.check(&p).unwrap_err();
        assert!(
            matches!(
                e,
                PoseError::OutOfRange {
                    joint: Joint::IndexMcp,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("index_mcp"));
        assert!(l.check_angle(Joint::PalmArch, f32::NAN).is_err());
    }

    #[test]
    fn defaults_follow_the_reference_table() {
        let l = JointLimits::default();
        assert_eq!(l.range(Joint::ThumbMcp), (-10.0, 55.0));
        assert_eq!(l.range(Joint::ThumbIp), (-15.0, 80.0));
        assert_eq!(l.range(Joint::RingMcp), (-45.0, 90.0));
        assert_eq!(l.range(Joint::WristPitch), (-70.0, 75.0));
        assert_eq!(l.range(Joint::PalmArch), (0.0, 40.0));
        for j in Joint::ALL {
            let (lo, hi) = l.range(j);
            assert!(lo < hi, "{j}");
            assert!(lo <= 0.0 && hi >= 0.0, "zero pose must be legal for {j}");
        }
    }
}
