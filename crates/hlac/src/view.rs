//! Borrowed 8-bit grey images.

use crate::HlacError;

/// A borrowed 8-bit grey image: row-major, `stride` bytes from one row to the next.
///
/// Construction checks the geometry once, so every accessor afterwards is in bounds.
#[derive(Clone, Copy, Debug)]
pub struct GrayView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> GrayView<'a> {
    /// A view of a tightly packed image (`stride == width`).
    pub fn new(data: &'a [u8], width: usize, height: usize) -> Result<Self, HlacError> {
        Self::with_stride(data, width, height, width)
    }

    /// A view whose rows start `stride` bytes apart (`stride >= width`). The last row needs
    /// only `width` bytes, so a sub-image of a larger buffer is accepted.
    pub fn with_stride(
        data: &'a [u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, HlacError> {
        if stride < width {
            return Err(HlacError::StrideTooSmall { width, stride });
        }
        let needed = if width == 0 || height == 0 {
            0
        } else {
            stride
                .checked_mul(height - 1)
                .and_then(|n| n.checked_add(width))
                .ok_or(HlacError::GeometryOverflow { width, height })?
        };
        if data.len() < needed {
            return Err(HlacError::BufferTooShort {
                width,
                height,
                stride,
                needed,
                got: data.len(),
            });
        }
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Bytes from one row to the next.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// True when the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }

    /// Row `y` (`width` pixels). Panics if `y >= height`, like slice indexing.
    pub fn row(&self, y: usize) -> &'a [u8] {
        assert!(y < self.height, "row {y} out of {} rows", self.height);
        let start = y * self.stride;
        &self.data[start..start + self.width]
    }

    /// The underlying bytes: row `y` starts at `y * stride`; at least
    /// `(height − 1) · stride + width` of them.
    pub(crate) fn data(&self) -> &'a [u8] {
        self.data
    }

    /// The pixel at column `x`, row `y`, or `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        (x < self.width && y < self.height).then(|| self.data[y * self.stride + x])
    }
}

impl<'a> GrayView<'a> {
    /// A tightly packed view of a buffer the crate sized itself (an internal invariant, not
    /// user input).
    pub(crate) fn packed(data: &'a [u8], width: usize, height: usize) -> Self {
        assert!(
            data.len() >= width * height,
            "internal buffer smaller than its image"
        );
        Self {
            data,
            width,
            height,
            stride: width,
        }
    }
}
