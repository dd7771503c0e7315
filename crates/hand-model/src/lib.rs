#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod geom;
mod joint;
mod kinematics;
mod limits;
mod pose;
mod postures;
mod shape;

pub use geom::{Mat3, Vec3};
pub use joint::{JOINT_COUNT, JOINT_NAMES, Joint};
pub use kinematics::{
    Bone, FINGER_RADII, POINT_COUNT, PRIMITIVE_COUNT, PRIMITIVE_SEGMENTS, Primitive,
    PrimitiveShape, Segment, Skeleton, THUMB_AXIAL_COUPLING, THUMB_RADII, THUMB_REST_PALMAR,
    THUMB_REST_PRONATION, THUMB_REST_RADIAL, forward_kinematics, primitives_joined,
};
pub use limits::JointLimits;
pub use pose::{HandPose, PoseError};
pub use postures::{
    DEFAULT_POSTURES_ORIGIN, DEFAULT_POSTURES_TOML, KeyPosture, PostureFileError, default_postures,
    find_posture, load_postures, parse_postures,
};
pub use shape::{
    DEFAULT_HAND_BREADTH, DEFAULT_HAND_LENGTH, Digit, DigitShape, HandShape, ShapeError,
};

/// Mixes a seed, a domain tag and an index into one 64-bit seed (splitmix64 finaliser): one
/// independent RNG stream per (purpose, item), so parallel work stays deterministic. Shared by
/// the database builder and the held-out camera sequences, which use different tags.
pub fn mix_seed(seed: u64, tag: u64, index: u64) -> u64 {
    use copycat_base::seed::{GOLDEN_GAMMA, splitmix64_finalise};
    splitmix64_finalise(
        seed ^ tag.rotate_left(17) ^ index.wrapping_mul(GOLDEN_GAMMA).rotate_left(31),
    )
}
