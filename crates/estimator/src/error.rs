//! Errors of the per-frame models and of the estimator.

/// Errors of fitting, decoding and applying the per-frame models (the projection and the
/// angle regressor).
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A fit input, a model's stored values or a query does not fit the model (wrong
    /// lengths, NaN, sizes that overflow).
    #[error("{0}")]
    Invalid(String),
}

/// Errors of [`crate::Estimator`].
#[derive(Debug, thiserror::Error)]
pub enum EstimatorError {
    /// The parts do not fit together (dimensions of the pipeline, projection, regressor and
    /// index).
    #[error("estimator: {0}")]
    Config(String),
    /// The frame could not be turned into features (empty or oversized frame, bad stride).
    #[error("features: {0}")]
    Features(#[from] hlac::HlacError),
    /// A per-frame model refused its input.
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// The search failed.
    #[error("tracker: {0}")]
    Tracker(#[from] tracker::TrackerError),
}
