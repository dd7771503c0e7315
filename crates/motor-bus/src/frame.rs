//! Classic CAN frames (up to 8 data bytes), independent of any transport.

use std::fmt;

/// Largest standard (11-bit) identifier.
pub const CAN_SFF_MAX: u32 = 0x7FF;
/// Largest extended (29-bit) identifier.
pub const CAN_EFF_MAX: u32 = 0x1FFF_FFFF;
/// Error-frame flag in a Linux CAN id (`CAN_ERR_FLAG`): set on the identifier of an error
/// frame, above its [`error_class`] bits.
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// Error-class bits of an error frame (Linux `can/error.h`), as carried in the identifier.
pub mod error_class {
    /// TX timeout (by netdevice driver).
    pub const TX_TIMEOUT: u32 = 0x001;
    /// Lost arbitration.
    pub const LOST_ARBITRATION: u32 = 0x002;
    /// Controller problems (details in data\[1\]).
    pub const CONTROLLER: u32 = 0x004;
    /// Protocol violations (details in data\[2\], data\[3\]).
    pub const PROTOCOL: u32 = 0x008;
    /// Transceiver status.
    pub const TRANSCEIVER: u32 = 0x010;
    /// No acknowledgement on transmission.
    pub const NO_ACK: u32 = 0x020;
    /// Bus off.
    pub const BUS_OFF: u32 = 0x040;
    /// Bus error (may flood).
    pub const BUS_ERROR: u32 = 0x080;
    /// Controller restarted.
    pub const RESTARTED: u32 = 0x100;
}

/// What kind of frame this is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrameKind {
    /// A data frame.
    Data,
    /// A remote-transmission request (no data, a requested length).
    Remote,
    /// An error frame reported by the controller (identifier = error-class bits).
    Error,
}

/// A frame could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The identifier does not fit the chosen identifier width.
    #[error("CAN identifier {id:#X} exceeds the {bits}-bit range")]
    IdOutOfRange {
        /// The identifier given.
        id: u32,
        /// 11 or 29.
        bits: u8,
    },
    /// More than 8 data bytes.
    #[error("classic CAN carries at most 8 data bytes, got {0}")]
    TooLong(usize),
}

/// A classic CAN frame. Plain data, `Copy`, no allocation.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: u32,
    extended: bool,
    kind: FrameKind,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// A data frame with a standard (11-bit) identifier.
    pub fn new(id: u32, data: &[u8]) -> Result<Self, FrameError> {
        if id > CAN_SFF_MAX {
            return Err(FrameError::IdOutOfRange { id, bits: 11 });
        }
        Self::build(id, false, FrameKind::Data, data)
    }

    /// A data frame with an extended (29-bit) identifier.
    pub fn new_extended(id: u32, data: &[u8]) -> Result<Self, FrameError> {
        if id > CAN_EFF_MAX {
            return Err(FrameError::IdOutOfRange { id, bits: 29 });
        }
        Self::build(id, true, FrameKind::Data, data)
    }

    /// A remote-transmission request for `len` bytes.
    pub fn new_remote(id: u32, extended: bool, len: u8) -> Result<Self, FrameError> {
        let max = if extended { CAN_EFF_MAX } else { CAN_SFF_MAX };
        if id > max {
            return Err(FrameError::IdOutOfRange {
                id,
                bits: if extended { 29 } else { 11 },
            });
        }
        if len > 8 {
            return Err(FrameError::TooLong(len as usize));
        }
        Ok(Self {
            id,
            extended,
            kind: FrameKind::Remote,
            len,
            data: [0; 8],
        })
    }

    /// An error frame as the Linux CAN stack reports it: `class` is a set of
    /// [`error_class`] bits, `data` the details (always 8 bytes).
    pub fn new_error(class: u32, data: [u8; 8]) -> Self {
        Self {
            id: class & CAN_EFF_MAX,
            extended: true,
            kind: FrameKind::Error,
            len: 8,
            data,
        }
    }

    /// An 8-byte data frame with a standard identifier, for the hot path: the identifier is
    /// masked to 11 bits rather than checked.
    #[inline]
    pub const fn standard8(id: u16, data: [u8; 8]) -> Self {
        Self {
            id: (id as u32) & CAN_SFF_MAX,
            extended: false,
            kind: FrameKind::Data,
            len: 8,
            data,
        }
    }

    fn build(id: u32, extended: bool, kind: FrameKind, data: &[u8]) -> Result<Self, FrameError> {
        if data.len() > 8 {
            return Err(FrameError::TooLong(data.len()));
        }
        let mut d = [0u8; 8];
        d[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            extended,
            kind,
            len: data.len() as u8,
            data: d,
        })
    }

    /// The identifier (for error frames: the error-class bits).
    #[inline]
    pub fn id(&self) -> u32 {
        self.id
    }

    /// Whether the identifier is 29-bit.
    #[inline]
    pub fn is_extended(&self) -> bool {
        self.extended
    }

    /// Data, remote or error frame.
    #[inline]
    pub fn kind(&self) -> FrameKind {
        self.kind
    }

    /// Data length (for a remote frame: the requested length).
    #[inline]
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// True when the frame carries no data bytes.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The data bytes (empty for a remote frame).
    #[inline]
    pub fn data(&self) -> &[u8] {
        match self.kind {
            FrameKind::Remote => &[],
            _ => &self.data[..self.len as usize],
        }
    }

    /// True for a standard-id data frame with this identifier.
    #[inline]
    pub fn is_standard_data(&self, id: u32) -> bool {
        !self.extended && self.kind == FrameKind::Data && self.id == id
    }
}

impl fmt::Debug for CanFrame {
    // candump's compact notation reads better in test failures than a struct dump.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{self}")
    }
}

impl fmt::Display for CanFrame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind {
            FrameKind::Error => write!(f, "{:08X}#", self.id | CAN_ERR_FLAG)?,
            _ if self.extended => write!(f, "{:08X}#", self.id)?,
            _ => write!(f, "{:03X}#", self.id)?,
        }
        if self.kind == FrameKind::Remote {
            write!(f, "R")?;
            if self.len > 0 {
                write!(f, "{}", self.len)?;
            }
            return Ok(());
        }
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_ids_and_lengths() {
        assert_eq!(
            CanFrame::new(0x800, &[]),
            Err(FrameError::IdOutOfRange {
                id: 0x800,
                bits: 11
            })
        );
        assert_eq!(CanFrame::new(1, &[0; 9]), Err(FrameError::TooLong(9)));
        assert!(CanFrame::new_extended(0x2000_0000, &[]).is_err());
        assert!(CanFrame::new_remote(0x7FF, false, 9).is_err());
    }

    #[test]
    fn display_is_candump_notation() {
        let f = CanFrame::new(0x1, &[0xFF, 0xFC]).unwrap();
        assert_eq!(f.to_string(), "001#FFFC");
        let e = CanFrame::new_extended(0x1234, &[1]).unwrap();
        assert_eq!(e.to_string(), "00001234#01");
        let r = CanFrame::new_remote(0x123, false, 4).unwrap();
        assert_eq!(r.to_string(), "123#R4");
        assert!(r.data().is_empty());
        let b = CanFrame::new_error(error_class::BUS_OFF, [0; 8]);
        assert_eq!(b.to_string(), "20000040#0000000000000000");
    }
}
