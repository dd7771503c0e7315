//! The 22 joint angles in CyberGlove channel order.

/// Number of joint angles in a pose.
pub const JOINT_COUNT: usize = 22;

/// Snake-case joint names in CyberGlove order: the column names wherever angles are written.
pub const JOINT_NAMES: [&str; JOINT_COUNT] = [
    "thumb_rotation",
    "thumb_mcp",
    "thumb_ip",
    "thumb_abduction",
    "index_mcp",
    "index_pip",
    "index_dip",
    "middle_mcp",
    "middle_pip",
    "middle_dip",
    "middle_index_abduction",
    "ring_mcp",
    "ring_pip",
    "ring_dip",
    "ring_middle_abduction",
    "little_mcp",
    "little_pip",
    "little_dip",
    "little_ring_abduction",
    "palm_arch",
    "wrist_pitch",
    "wrist_yaw",
];

/// One joint angle of the pose vector; the discriminant is its index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Joint {
    /// Thumb roll across the palm (opposition).
    ThumbRotation = 0,
    /// Thumb metacarpophalangeal flexion.
    ThumbMcp,
    /// Thumb interphalangeal flexion.
    ThumbIp,
    /// Thumb–index spread (radial abduction at the CMC).
    ThumbAbduction,
    /// Index MCP flexion.
    IndexMcp,
    /// Index PIP flexion.
    IndexPip,
    /// Index DIP flexion.
    IndexDip,
    /// Middle MCP flexion.
    MiddleMcp,
    /// Middle PIP flexion.
    MiddlePip,
    /// Middle DIP flexion.
    MiddleDip,
    /// Spread between middle and index fingers.
    MiddleIndexAbduction,
    /// Ring MCP flexion.
    RingMcp,
    /// Ring PIP flexion.
    RingPip,
    /// Ring DIP flexion.
    RingDip,
    /// Spread between ring and middle fingers.
    RingMiddleAbduction,
    /// Little MCP flexion.
    LittleMcp,
    /// Little PIP flexion.
    LittlePip,
    /// Little DIP flexion.
    LittleDip,
    /// Spread between little and ring fingers.
    LittleRingAbduction,
    /// Palm arch (cupping of the ulnar metacarpals).
    PalmArch,
    /// Wrist flexion (+) / extension (−).
    WristPitch,
    /// Wrist radial (+) / ulnar (−) deviation.
    WristYaw,
}

impl Joint {
    /// Every joint, in index order.
    pub const ALL: [Joint; JOINT_COUNT] = [
        Joint::ThumbRotation,
        Joint::ThumbMcp,
        Joint::ThumbIp,
        Joint::ThumbAbduction,
        Joint::IndexMcp,
        Joint::IndexPip,
        Joint::IndexDip,
        Joint::MiddleMcp,
        Joint::MiddlePip,
        Joint::MiddleDip,
        Joint::MiddleIndexAbduction,
        Joint::RingMcp,
        Joint::RingPip,
        Joint::RingDip,
        Joint::RingMiddleAbduction,
        Joint::LittleMcp,
        Joint::LittlePip,
        Joint::LittleDip,
        Joint::LittleRingAbduction,
        Joint::PalmArch,
        Joint::WristPitch,
        Joint::WristYaw,
    ];

    /// Position in the pose vector.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The snake-case name (`JOINT_NAMES[self.index()]`).
    pub const fn name(self) -> &'static str {
        JOINT_NAMES[self as usize]
    }

    /// The joint with this snake-case name, if any.
    pub fn from_name(name: &str) -> Option<Joint> {
        JOINT_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| Joint::ALL[i])
    }

    /// The joint at this index, if `i < JOINT_COUNT`.
    pub fn from_index(i: usize) -> Option<Joint> {
        Joint::ALL.get(i).copied()
    }
}

impl std::fmt::Display for Joint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_indices_agree() {
        for (i, j) in Joint::ALL.iter().enumerate() {
            assert_eq!(j.index(), i);
            assert_eq!(Joint::from_name(j.name()), Some(*j));
            assert_eq!(Joint::from_index(i), Some(*j));
        }
        assert_eq!(Joint::from_name("thumb"), None);
        assert_eq!(Joint::from_index(22), None);
        assert_eq!(Joint::WristYaw.name(), "wrist_yaw");
        assert_eq!(Joint::MiddleIndexAbduction.index(), 10);
    }
}
