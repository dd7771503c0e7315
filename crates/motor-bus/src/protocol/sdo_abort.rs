//! CANopen SDO abort codes (CiA 301) and their texts.
//!
//! A module of its own below both [`crate::protocol`] (whose `ProtocolError::SdoAbort` prints
//! the text) and [`crate::protocol::canopen`] (which re-exports everything here, its public
//! path), so that those two do not import each other.

/// Abort code: object does not exist.
pub const ABORT_NO_OBJECT: u32 = 0x0602_0000;
/// Abort code: value range exceeded.
pub const ABORT_VALUE_RANGE: u32 = 0x0609_0030;
/// Abort code: data cannot be transferred in the present device state.
pub const ABORT_DEVICE_STATE: u32 = 0x0800_0022;

/// Text for common abort codes.
pub fn abort_text(code: u32) -> &'static str {
    match code {
        0x0503_0000 => "toggle bit not alternated",
        0x0504_0000 => "SDO protocol timed out",
        0x0504_0001 => "command specifier not valid",
        0x0601_0000 => "unsupported access",
        0x0601_0002 => "attempt to write a read-only object",
        ABORT_NO_OBJECT => "object does not exist",
        0x0604_0041 => "object cannot be mapped to the PDO",
        0x0607_0010 => "data type does not match",
        0x0609_0011 => "subindex does not exist",
        ABORT_VALUE_RANGE => "value range exceeded",
        0x0800_0000 => "general error",
        ABORT_DEVICE_STATE => "not possible in the present device state",
        _ => "unknown abort code",
    }
}
