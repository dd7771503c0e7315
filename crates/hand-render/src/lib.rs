#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod appearance;
pub mod compose;
pub mod hash_fixtures;
pub mod pinhole;
mod render;

pub use appearance::{
    Appearance, BackgroundKind, NEAR_TURN_DEG, SKIN_TONES_LAB, Sleeve, WIDE_TURN_DEG, lab_to_srgb,
    photo_turn_deg, skin_tone,
};
pub use pinhole::Pinhole;
pub use render::{
    Frame, HEIGHT, MAX_SUPERSAMPLE, NO_PRIMITIVE, RenderConfig, RenderJob, Renderer, WIDTH,
};
