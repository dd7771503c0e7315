//! Errors of configuration and training.

use thiserror::Error;

/// A hyper-parameter that failed validation in [`crate::SomConfigBuilder::check`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// The ideal class size must be at least 1.
    #[error("ideal class size must be at least 1, got {0}")]
    ClassSize(usize),
    /// The winner's learning rate must be finite and in (0, 1].
    #[error("winner learning rate must be in (0, 1], got {0}")]
    WinnerRate(f32),
    /// The neighbours' learning rate must be finite, in [0, 1] and not above the winner's.
    #[error(
        "neighbour learning rate must be in [0, winner rate = {winner}] (the paper: lower than the winner's), got {rate}"
    )]
    NeighbourRate {
        /// The rejected neighbour rate.
        rate: f32,
        /// The winner rate it was compared with.
        winner: f32,
    },
    /// The neighbour-class count k must be at least 1.
    #[error("neighbour class count k must be at least 1, got {0}")]
    NeighbourCount(usize),
    /// The epoch count per round must be at least 1.
    #[error("maximum epochs per round must be at least 1, got {0}")]
    Epochs(usize),
    /// The convergence tolerance must be finite and non-negative.
    #[error("convergence tolerance must be finite and >= 0, got {0}")]
    Tolerance(f32),
}

/// Why training could not run.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SomError {
    /// There was no data to organise.
    #[error("no data: at least one item is needed")]
    Empty,
    /// A dimension was zero.
    #[error("{what} dimension must be at least 1")]
    ZeroDimension {
        /// `"feature"` or `"payload"`.
        what: &'static str,
    },
    /// A flat buffer's length is not `items × dimension`, or the two buffers disagree.
    #[error(
        "{what} buffer has {len} values, expected {expected} ({items} items × dimension {dim})"
    )]
    Length {
        /// `"feature"` or `"payload"`.
        what: &'static str,
        /// The buffer length.
        len: usize,
        /// The expected length.
        expected: usize,
        /// The item count (taken from the feature buffer).
        items: usize,
        /// The dimension.
        dim: usize,
    },
    /// A value was NaN or infinite.
    #[error("{what} value of item {item}, component {component} is not finite ({value})")]
    NonFinite {
        /// `"feature"` or `"payload"`.
        what: &'static str,
        /// The item index.
        item: usize,
        /// The component index inside the item.
        component: usize,
        /// The offending value.
        value: f32,
    },
    /// More items than class and entry ids (`u32`) can address.
    #[error("{0} items exceed the u32 id space")]
    TooMany(usize),
}
