//! A bus wrapper that injects faults, to test that the control loop reports them and carries on.

use std::time::Duration;

use crate::frame::{CanFrame, error_class};
use crate::transport::{BusError, CanBus};

/// What to inject.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultPlan {
    /// Every n-th send fails with ENOBUFS (`None`: never).
    pub enobufs_every: Option<u32>,
    /// Sends in this half-open index range fail with ENOBUFS (a burst: the queue stays full).
    pub enobufs_burst: Option<(u64, u64)>,
    /// Error frames (with these error-class bits) appear on the receive side at these times.
    pub error_frames: Vec<(Duration, u32)>,
    /// During this window the controller is bus-off: sends fail with `BusOff`, and a bus-off
    /// error frame is received when it starts and a "restarted" one when it ends.
    pub bus_off: Option<(Duration, Duration)>,
    /// Every n-th receive fails with an I/O error (`None`: never).
    pub recv_error_every: Option<u32>,
}

/// Counts of what was injected.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultCounts {
    /// ENOBUFS returned.
    pub enobufs: u64,
    /// `BusOff` returned.
    pub bus_off: u64,
    /// Error frames delivered.
    pub error_frames: u64,
    /// Receive errors returned.
    pub recv_errors: u64,
    /// Frames that went through to the inner bus.
    pub passed: u64,
}

/// Wraps a bus and injects the faults of a [`FaultPlan`].
pub struct FaultyBus<B> {
    inner: B,
    plan: FaultPlan,
    sends: u64,
    recvs: u64,
    delivered: Vec<bool>,
    bus_off_announced: (bool, bool),
    /// What was injected so far.
    pub counts: FaultCounts,
}

impl<B: CanBus> FaultyBus<B> {
    /// Wraps `inner`.
    pub fn new(inner: B, plan: FaultPlan) -> Self {
        let n = plan.error_frames.len();
        Self {
            inner,
            plan,
            sends: 0,
            recvs: 0,
            delivered: vec![false; n],
            bus_off_announced: (false, false),
            counts: FaultCounts::default(),
        }
    }

    /// The wrapped bus.
    pub fn inner(&self) -> &B {
        &self.inner
    }

    /// The wrapped bus, mutably.
    pub fn inner_mut(&mut self) -> &mut B {
        &mut self.inner
    }

    fn in_bus_off(&self, now: Duration) -> bool {
        self.plan.bus_off.is_some_and(|(a, b)| now >= a && now < b)
    }
}

impl<B: CanBus> CanBus for FaultyBus<B> {
    fn send(&mut self, now: Duration, frame: &CanFrame) -> Result<(), BusError> {
        let i = self.sends;
        self.sends += 1;
        if self.in_bus_off(now) {
            self.counts.bus_off += 1;
            return Err(BusError::BusOff);
        }
        let every = self
            .plan
            .enobufs_every
            .is_some_and(|n| n > 0 && (i + 1) % n as u64 == 0);
        let burst = self
            .plan
            .enobufs_burst
            .is_some_and(|(a, b)| i >= a && i < b);
        if every || burst {
            self.counts.enobufs += 1;
            return Err(BusError::NoBufferSpace);
        }
        self.counts.passed += 1;
        self.inner.send(now, frame)
    }

    fn try_recv(&mut self, now: Duration) -> Result<Option<CanFrame>, BusError> {
        self.recvs += 1;
        if self
            .plan
            .recv_error_every
            .is_some_and(|n| n > 0 && self.recvs % n as u64 == 0)
        {
            self.counts.recv_errors += 1;
            return Err(BusError::Io {
                op: "receiving",
                source: std::io::Error::other("injected receive error"),
            });
        }
        if let Some((a, b)) = self.plan.bus_off {
            if now >= a && !self.bus_off_announced.0 {
                self.bus_off_announced.0 = true;
                self.counts.error_frames += 1;
                return Ok(Some(CanFrame::new_error(error_class::BUS_OFF, [0; 8])));
            }
            if now >= b && !self.bus_off_announced.1 {
                self.bus_off_announced.1 = true;
                self.counts.error_frames += 1;
                return Ok(Some(CanFrame::new_error(error_class::RESTARTED, [0; 8])));
            }
        }
        for (k, (t, class)) in self.plan.error_frames.iter().enumerate() {
            if now >= *t && !self.delivered[k] {
                self.delivered[k] = true;
                self.counts.error_frames += 1;
                return Ok(Some(CanFrame::new_error(*class, [0; 8])));
            }
        }
        self.inner.try_recv(now)
    }
}
