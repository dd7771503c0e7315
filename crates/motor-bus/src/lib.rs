#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod candump;
pub mod config;
pub mod control;
pub mod dbc;
pub mod error;
pub mod filter;
pub mod frame;
pub mod names;
pub mod protocol;
pub mod retarget;
pub mod transport;
pub mod urdf;

pub use candump::{CandumpWriter, LogEntry, LoggingBus, Timestamp, read_log};
pub use config::{JointConfig, LostPolicy, MotorConfig, MotorModels, RobotHand};
pub use control::{ControlError, Controller, ControllerGuard, LoopHandle, LoopPhase, StepReport};
pub use error::ConfigError;
pub use frame::{CanFrame, FrameKind};
pub use names::{HUMAN_JOINT_NAMES, HUMAN_JOINTS, human_joint_index};
pub use protocol::{MotorCommand, MotorFeedback, MotorProtocol, ProtocolError};
pub use retarget::{HandEstimate, JointTarget, RetargetMode, Retargeter, TrackingState};
pub use transport::sim::SimBus;
pub use transport::{BusError, CanBus};
