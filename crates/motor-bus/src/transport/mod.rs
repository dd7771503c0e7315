//! Transports behind one trait: the simulated bus, wrappers that log or inject faults, and
//! (feature `socketcan`) the real bus.

use std::time::Duration;

use crate::frame::CanFrame;

pub mod fault;
pub mod sim;
#[cfg(feature = "socketcan")]
pub mod socketcan;

/// A transport error. The control loop reports these and carries on.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The transmit queue is full (ENOBUFS): the frame was not sent.
    #[error("no buffer space (ENOBUFS): transmit queue full")]
    NoBufferSpace,
    /// The controller is bus-off: nothing can be sent until it restarts.
    #[error("CAN controller is bus-off")]
    BusOff,
    /// Another I/O error.
    #[error("CAN I/O error while {op}: {source}")]
    Io {
        /// What was being done.
        op: &'static str,
        /// The error.
        source: std::io::Error,
    },
    /// The kernel has no CAN support at all.
    #[error(
        "cannot open CAN interface `{interface}`: CAN support is missing in this kernel ({detail}); load the `can` and `can_raw` modules, or use the simulated bus or a candump log"
    )]
    NoCanSupport {
        /// Interface asked for.
        interface: String,
        /// The OS error text.
        detail: String,
    },
    /// CAN works but there is no such interface.
    #[error(
        "cannot open CAN interface `{interface}`: no such interface ({detail}); `ip link show type can` lists the ones there are"
    )]
    NoSuchInterface {
        /// Interface asked for.
        interface: String,
        /// The OS error text.
        detail: String,
    },
}

impl BusError {
    /// True for errors that are expected to clear by themselves (queue full, bus-off).
    pub fn is_transient(&self) -> bool {
        matches!(self, BusError::NoBufferSpace | BusError::BusOff)
    }
}

/// A CAN bus. `now` is the control loop's clock (time since it started): a real bus ignores
/// it, the simulated bus advances its physics to it.
pub trait CanBus: Send {
    /// Sends one frame (non-blocking).
    fn send(&mut self, now: Duration, frame: &CanFrame) -> Result<(), BusError>;

    /// Receives one frame if one is waiting (non-blocking). Error frames reported by the
    /// controller arrive as frames of kind [`crate::FrameKind::Error`].
    fn try_recv(&mut self, now: Duration) -> Result<Option<CanFrame>, BusError>;
}

impl<B: CanBus + ?Sized> CanBus for Box<B> {
    fn send(&mut self, now: Duration, frame: &CanFrame) -> Result<(), BusError> {
        (**self).send(now, frame)
    }
    fn try_recv(&mut self, now: Duration) -> Result<Option<CanFrame>, BusError> {
        (**self).try_recv(now)
    }
}
