#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod appearance;
pub mod compose;
pub mod hash_fixtures;
pub mod pinhole;
mod render;

pub use appearance::{Appearance, BackgroundKind, SKIN_TONES_LAB, Sleeve, lab_to_srgb, skin_tone};
pub use pinhole::Pinhole;
pub use render::{
    Frame, HEIGHT, MAX_SUPERSAMPLE, NO_PRIMITIVE, RenderConfig, RenderJob, Renderer, WIDTH,
};
