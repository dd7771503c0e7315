//! Errors of reading configuration files: robot-hand descriptions, motor-model tables and
//! URDF files.
//!
//! A module of its own, below [`crate::config`] and [`crate::urdf`] which both return it, so
//! that neither of those has to import the other for it.

use std::path::PathBuf;

/// A configuration file could not be read or is malformed.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file was read but a field is missing, malformed or inconsistent.
    #[error("{}:{line}:{column}: field `{field}`: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// 1-based line of the offending item.
        line: usize,
        /// 1-based column of the offending item.
        column: usize,
        /// The field (or table) at fault.
        field: String,
        /// What is wrong.
        message: String,
    },
}

impl ConfigError {
    /// The line the error points at, if it is about the content of a file.
    pub fn line(&self) -> Option<usize> {
        match self {
            ConfigError::Invalid { line, .. } => Some(*line),
            ConfigError::Io { .. } => None,
        }
    }

    /// The field the error is about, if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            ConfigError::Invalid { field, .. } => Some(field),
            ConfigError::Io { .. } => None,
        }
    }
}
