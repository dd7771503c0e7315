#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod error;
mod estimate;
pub mod net;
pub mod presence;
pub mod projection;
pub mod regressor;
pub mod summary;
#[cfg(test)]
mod test_values;

pub use error::{EstimatorError, ModelError};
pub use estimate::{
    DEFAULT_AXIAL_SCALES, Estimator, FrameEstimate, MAX_AXIAL_SCALES, Models, StageTimes,
    TrackingState,
};
pub use net::{Net, NetConfig, NetScratch, NetShape};
pub use presence::{DistanceScale, Presence, PresenceConfig};
pub use projection::{FIT_ROWS, MAX_COORDINATE, Projection};
pub use regressor::{
    REGRESSOR_FIT_ROWS, Regressor, RegressorConfig, RegressorParts, RegressorScratch,
};
pub use summary::{Summary, percentile};
