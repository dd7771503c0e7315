//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong in this crate. Every variant says what was wrong and with
/// which numbers, so a caller can print it as is.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum HlacError {
    /// A pixel buffer is shorter than its declared geometry needs.
    #[error(
        "pixel buffer too short: {width}x{height} with stride {stride} needs {needed} bytes, got {got}"
    )]
    BufferTooShort {
        /// Declared width in pixels.
        width: usize,
        /// Declared height in pixels.
        height: usize,
        /// Declared row stride in bytes.
        stride: usize,
        /// Bytes the geometry needs.
        needed: usize,
        /// Bytes supplied.
        got: usize,
    },
    /// The row stride is smaller than the width.
    #[error("row stride {stride} is smaller than the width {width}")]
    StrideTooSmall {
        /// Declared width in pixels.
        width: usize,
        /// Declared row stride in bytes.
        stride: usize,
    },
    /// `width * height` (or `stride * height`) does not fit in `usize`.
    #[error("image geometry {width}x{height} overflows the address space")]
    GeometryOverflow {
        /// Declared width in pixels.
        width: usize,
        /// Declared height in pixels.
        height: usize,
    },
    /// The image is not divisible into the configured grid of cells.
    #[error(
        "a {width}x{height} image does not divide into a grid of {cols}x{rows} cells \
         (width must be a multiple of {cols}, height a multiple of {rows}, both non-zero)"
    )]
    GridMismatch {
        /// Image width in pixels.
        width: usize,
        /// Image height in pixels.
        height: usize,
        /// Cells across.
        cols: usize,
        /// Cells down.
        rows: usize,
    },
    /// An output slice has the wrong length.
    #[error("output slice has {got} elements, expected {expected}")]
    OutputLength {
        /// Length the configuration produces.
        expected: usize,
        /// Length supplied.
        got: usize,
    },
    /// A compact integer output was asked for a grid whose counts can exceed the type.
    #[error(
        "{ty} output refused: a cell of {cell_pixels} pixels can count up to {cell_pixels}, \
         more than {ty} holds ({max}); use a wider type or smaller cells"
    )]
    CountOverflow {
        /// The integer type asked for.
        ty: &'static str,
        /// Pixels per cell (the largest possible count).
        cell_pixels: usize,
        /// Largest value of the type.
        max: usize,
    },
    /// A configuration value is out of range.
    #[error("invalid configuration: {field} = {value}: {reason}")]
    InvalidConfig {
        /// The field, as `struct.field`.
        field: &'static str,
        /// The value given, printed.
        value: String,
        /// What the allowed range is.
        reason: &'static str,
    },
    /// The image size does not match what the stage was configured for.
    #[error("image is {width}x{height}, this stage expects {expected_width}x{expected_height}")]
    SizeMismatch {
        /// Image width given.
        width: usize,
        /// Image height given.
        height: usize,
        /// Width expected.
        expected_width: usize,
        /// Height expected.
        expected_height: usize,
    },
    /// A frame with no pixels was given to a stage that needs some.
    #[error("empty frame ({width}x{height}): the pipeline needs at least one pixel")]
    EmptyFrame {
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
    },
    /// A frame (or reduced region) so large that a block's pixel sum would overflow.
    #[error("frame {width}x{height} is too large: sides up to {max_side} pixels are reduced")]
    FrameTooLarge {
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
        /// The longest side accepted here.
        max_side: usize,
    },
}
