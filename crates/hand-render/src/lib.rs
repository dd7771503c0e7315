#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod appearance;
pub mod hash_fixtures;
pub mod pinhole;
mod render;

pub use appearance::Appearance;
pub use pinhole::Pinhole;
pub use render::{Frame, HEIGHT, NO_PRIMITIVE, RenderConfig, RenderJob, Renderer, WIDTH};
