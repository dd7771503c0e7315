//! The real bus: a raw SocketCAN socket through the `socketcan` crate (feature `socketcan`).

use std::io::ErrorKind;
use std::time::Duration;

use socketcan::{CanSocket, EmbeddedFrame, ExtendedId, Frame, Socket, SocketOptions, StandardId};

use crate::frame::{CanFrame, FrameKind, error_class};
use crate::transport::{BusError, CanBus};

/// `EAFNOSUPPORT`: the kernel has no PF_CAN.
const EAFNOSUPPORT: i32 = 97;
/// `ENOBUFS`: transmit queue full.
const ENOBUFS: i32 = 105;
/// `ENETDOWN`: interface down (or bus-off with no auto-restart).
const ENETDOWN: i32 = 100;

/// A SocketCAN interface, non-blocking, receiving error frames.
pub struct SocketCanBus {
    socket: CanSocket,
    interface: String,
}

impl SocketCanBus {
    /// Opens `interface` (e.g. `can0`). On a kernel without CAN support the error says so
    /// and names the interface.
    pub fn open(interface: &str) -> Result<Self, BusError> {
        let socket = match CanSocket::open(interface) {
            Ok(s) => s,
            Err(e) => return Err(classify_open_error(interface, e)),
        };
        let io = |op| move |source| BusError::Io { op, source };
        socket
            .set_nonblocking(true)
            .map_err(io("setting non-blocking mode"))?;
        socket
            .set_error_filter_accept_all()
            .map_err(io("enabling error frames"))?;
        Ok(Self {
            socket,
            interface: interface.to_string(),
        })
    }

    /// The interface name.
    pub fn interface(&self) -> &str {
        &self.interface
    }
}

/// Turns an open failure into a clear error. `CanSocket::open` resolves the interface name
/// before creating the socket, so a kernel without CAN reports "no such device" for `can0`: a
/// probe socket bound to all interfaces (index 0) tells the two cases apart.
fn classify_open_error(interface: &str, e: std::io::Error) -> BusError {
    if e.raw_os_error() == Some(EAFNOSUPPORT) {
        return BusError::NoCanSupport {
            interface: interface.into(),
            detail: e.to_string(),
        };
    }
    if e.kind() == ErrorKind::NotFound || e.raw_os_error() == Some(19) {
        return match CanSocket::open_iface(0) {
            Err(p) if p.raw_os_error() == Some(EAFNOSUPPORT) => BusError::NoCanSupport {
                interface: interface.into(),
                detail: p.to_string(),
            },
            _ => BusError::NoSuchInterface {
                interface: interface.into(),
                detail: e.to_string(),
            },
        };
    }
    BusError::Io {
        op: "opening the CAN interface",
        source: e,
    }
}

fn to_socketcan(f: &CanFrame) -> Option<socketcan::CanFrame> {
    let id: socketcan::Id = if f.is_extended() {
        ExtendedId::new(f.id())?.into()
    } else {
        StandardId::new(f.id() as u16)?.into()
    };
    match f.kind() {
        FrameKind::Data => socketcan::CanFrame::new(id, f.data()),
        FrameKind::Remote => socketcan::CanFrame::new_remote(id, f.len()),
        FrameKind::Error => None,
    }
}

fn from_socketcan(f: &socketcan::CanFrame) -> Option<CanFrame> {
    match f {
        socketcan::CanFrame::Error(e) => {
            let mut d = [0u8; 8];
            let src = e.data();
            d[..src.len().min(8)].copy_from_slice(&src[..src.len().min(8)]);
            Some(CanFrame::new_error(e.error_bits(), d))
        }
        socketcan::CanFrame::Remote(r) => {
            CanFrame::new_remote(r.raw_id(), r.is_extended(), r.dlc() as u8).ok()
        }
        socketcan::CanFrame::Data(d) => {
            if d.is_extended() {
                CanFrame::new_extended(d.raw_id(), d.data()).ok()
            } else {
                CanFrame::new(d.raw_id(), d.data()).ok()
            }
        }
    }
}

impl CanBus for SocketCanBus {
    fn send(&mut self, _now: Duration, frame: &CanFrame) -> Result<(), BusError> {
        let f = to_socketcan(frame).ok_or_else(|| BusError::Io {
            op: "sending",
            source: std::io::Error::new(
                ErrorKind::InvalidInput,
                format!("frame {frame} cannot be sent"),
            ),
        })?;
        match self.socket.write_frame(&f) {
            Ok(()) => Ok(()),
            Err(e) if e.raw_os_error() == Some(ENOBUFS) || e.kind() == ErrorKind::WouldBlock => {
                Err(BusError::NoBufferSpace)
            }
            Err(e) if e.raw_os_error() == Some(ENETDOWN) => Err(BusError::BusOff),
            Err(source) => Err(BusError::Io {
                op: "sending",
                source,
            }),
        }
    }

    fn try_recv(&mut self, _now: Duration) -> Result<Option<CanFrame>, BusError> {
        match self.socket.read_frame() {
            Ok(f) => Ok(from_socketcan(&f)),
            Err(e) if e.kind() == ErrorKind::WouldBlock => Ok(None),
            Err(source) => Err(BusError::Io {
                op: "receiving",
                source,
            }),
        }
    }
}

/// Error-class bits that mean the controller is bus-off.
pub const BUS_OFF_CLASS: u32 = error_class::BUS_OFF;

#[cfg(test)]
mod tests {
    use super::*;

    /// This machine's kernel has no CAN (see can-motor-protocol.md). Where CAN exists but
    /// `can0` does not, the error must still name the interface.
    #[test]
    fn opening_without_can_support_is_a_clear_error() {
        let Err(e) = SocketCanBus::open("can0") else {
            // A machine with a real can0: nothing to check here.
            return;
        };
        let msg = e.to_string();
        assert!(msg.contains("`can0`"), "{msg}");
        let probe = CanSocket::open_iface(0);
        if probe.as_ref().err().and_then(|e| e.raw_os_error()) == Some(EAFNOSUPPORT) {
            assert!(matches!(e, BusError::NoCanSupport { .. }), "{e:?}");
            assert!(msg.contains("CAN support is missing"), "{msg}");
        } else {
            assert!(
                matches!(e, BusError::NoSuchInterface { .. } | BusError::Io { .. }),
                "{e:?}"
            );
        }
    }

    #[test]
    fn frames_convert_both_ways() {
        for f in [
            CanFrame::new(0x123, &[1, 2, 3]).unwrap(),
            CanFrame::new_extended(0x1234_5678, &[9; 8]).unwrap(),
            CanFrame::new_remote(0x7FF, false, 4).unwrap(),
        ] {
            assert_eq!(from_socketcan(&to_socketcan(&f).unwrap()), Some(f));
        }
    }
}
