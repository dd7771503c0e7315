//! Errors of building, searching, inserting and storing an index.

use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong with an [`crate::Index`].
#[derive(Debug, Error)]
pub enum IndexError {
    /// A hyper-parameter was invalid.
    #[error("invalid index configuration: {0}")]
    Config(String),
    /// Training the classes failed (empty data, bad lengths, NaN ...).
    #[error("cannot organise the data: {0}")]
    Som(#[from] som::SomError),
    /// A vector had the wrong length.
    #[error("{what} has {got} values, expected {expected}")]
    Dimension {
        /// What was passed (`"query"`, `"feature"`, `"payload"`).
        what: &'static str,
        /// The expected length.
        expected: usize,
        /// The length passed.
        got: usize,
    },
    /// A vector held NaN or infinity.
    #[error("{what} component {component} is not finite ({value})")]
    NonFinite {
        /// What was passed.
        what: &'static str,
        /// The component index.
        component: usize,
        /// The offending value.
        value: f32,
    },
    /// `k = 0` asks for nothing.
    #[error("k must be at least 1")]
    ZeroK,
    /// A class id that the index does not have.
    #[error("unknown class {class} (the index has {count} bottom classes)")]
    UnknownClass {
        /// The id passed.
        class: u32,
        /// How many bottom classes there are.
        count: usize,
    },
    /// An entry id that the index does not have.
    #[error("unknown entry {entry} (the index has {count} entries)")]
    UnknownEntry {
        /// The id passed.
        entry: u32,
        /// How many entries there are.
        count: usize,
    },
    /// The index is full (ids are `u32`).
    #[error("the index cannot hold more than {0} entries")]
    Full(usize),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The bytes are not a valid index; says why and, for files, where.
    #[error("{origin}: not a valid som-index file: {reason}")]
    Format {
        /// File path, or `"<bytes>"`.
        origin: String,
        /// What is wrong.
        reason: String,
    },
    /// The file was written by an incompatible format version.
    #[error(
        "{origin}: format version {found} is not supported (this build reads version {supported})"
    )]
    Version {
        /// File path, or `"<bytes>"`.
        origin: String,
        /// The version in the file.
        found: u32,
        /// The version this build reads.
        supported: u32,
    },
    /// The file's dimensions are not the ones the caller expected.
    #[error(
        "{origin}: index has feature dimension {found_feature} and payload dimension {found_payload}, expected {expected_feature} and {expected_payload}"
    )]
    WrongDimensions {
        /// File path, or `"<bytes>"`.
        origin: String,
        /// Expected feature dimension.
        expected_feature: usize,
        /// Expected payload dimension.
        expected_payload: usize,
        /// Feature dimension in the file.
        found_feature: usize,
        /// Payload dimension in the file.
        found_payload: usize,
    },
}
