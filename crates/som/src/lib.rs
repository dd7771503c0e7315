#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod config;
pub mod distance;
pub mod error;
pub mod neighbours;
pub mod split;
pub mod train;

pub use config::{Initialisation, SomConfig, SomConfigBuilder, size_range};
pub use error::{ConfigError, SomError};
pub use neighbours::neighbour_lists;
pub use split::split_two;
pub use train::{Scaling, Som, TrainReport, train};
