#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod appearance;
pub mod camera;
pub mod hash_fixtures;
mod render;

pub use appearance::Appearance;
pub use camera::Camera;
pub use render::{Frame, HEIGHT, NO_PRIMITIVE, RenderConfig, RenderJob, Renderer, WIDTH};
