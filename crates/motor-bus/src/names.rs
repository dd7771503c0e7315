//! The 22 human joint names, in CyberGlove order (`docs/hand-model.md` §1).
//!
//! motor-bus keeps its own copy so that it depends on no vision crate; a test checks the order
//! against the project's hand-model document.

/// Number of human joint angles in an estimate.
pub const HUMAN_JOINTS: usize = 22;

/// The human joint names, snake_case, in CyberGlove channel order. Angles are in degrees,
/// flexion positive.
pub const HUMAN_JOINT_NAMES: [&str; HUMAN_JOINTS] = [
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

/// Index of a human joint by its snake_case name, or `None` if the name is unknown.
pub fn human_joint_index(name: &str) -> Option<usize> {
    HUMAN_JOINT_NAMES.iter().position(|n| *n == name)
}
