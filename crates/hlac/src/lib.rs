#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod binary;
mod chamfer;
mod components;
mod config;
pub mod contour;
mod error;
mod extractor;
mod grey;
mod kernel;
pub mod localise;
pub mod mask;
mod masks;
pub mod palm;
mod pipeline;
pub mod reduce;
pub mod reference;
pub mod shading;
mod thumbnail;
mod view;
pub mod yuv;

pub use config::{HlacConfig, MAX_CELLS, MAX_DISTANCE};
pub use contour::{ContourConfig, ContourExtractor, Segmentation};
pub use error::HlacError;
pub use extractor::Hlac;
pub use kernel::Kernel;
pub use localise::{LocaliseConfig, Localiser, Located};
pub use mask::{MaskConfig, MaskStats, Masker};
pub use masks::{MASKS, PATTERN_COUNT, order};
pub use palm::{LimbCue, Palm, PalmConfig, PalmFinder};
pub use pipeline::{
    FeaturePipeline, MAX_FRAME_SIDE, PipelineConfig, Placement, SegmentConfig, frame_features,
};
pub use reduce::{
    Axial, ReduceScratch, SquareRegion, TurnedScratch, TurnedSquare, reduce_into,
    reduce_turned_into,
};
pub use shading::Shading;
pub use thumbnail::{Thumbnail, ThumbnailConfig};
pub use view::{FrameView, GrayView, RgbView, luma};
pub use yuv::{Subsampling, YuvFormat, YuvView, rgb_to_yuv, yuv_to_rgb, yuv_to_rgb_full};
