#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod config;
pub mod error;
mod index;
mod large;
mod rows;
pub mod storage;
pub mod synthetic;

pub use config::{IndexConfig, IndexConfigBuilder};
pub use error::IndexError;
pub use index::{ClassId, EntryId, Hit, Index, SearchScratch, SearchWork};
pub use large::{CELL_RATIO, DEFAULT_SAMPLE, SampledBuildReport};
pub use rows::FeatureRows;
pub use storage::{FORMAT_VERSION, Header, MAGIC, OLDEST_READABLE_VERSION, read_header};
