//! Borrowed 8-bit grey and colour images.

use crate::HlacError;
use crate::yuv::YuvView;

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

    /// The pixels as one row-major slice of `width · height` bytes when the view is tightly
    /// packed (`stride == width`); otherwise a packed copy.
    pub fn data_packed(&self) -> std::borrow::Cow<'a, [u8]> {
        let n = self.width * self.height;
        if self.stride == self.width {
            std::borrow::Cow::Borrowed(&self.data[..n])
        } else {
            std::borrow::Cow::Owned(
                (0..self.height)
                    .flat_map(|y| self.row(y).to_vec())
                    .collect(),
            )
        }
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

/// A borrowed 8-bit RGB image: interleaved `R, G, B` bytes, row-major, `stride` *pixels*
/// from one row to the next (`3 · stride` bytes).
///
/// Construction checks the geometry once, so every accessor afterwards is in bounds.
#[derive(Clone, Copy, Debug)]
pub struct RgbView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> RgbView<'a> {
    /// A view of a tightly packed image (`3 · width` bytes a row).
    pub fn new(data: &'a [u8], width: usize, height: usize) -> Result<Self, HlacError> {
        Self::with_stride(data, width, height, width)
    }

    /// A view whose rows start `stride` pixels apart (`stride >= width`).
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
                .and_then(|n| n.checked_mul(3))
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

    /// Pixels from one row to the next.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// True when the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }

    /// Row `y`: `3 · width` bytes. Panics if `y >= height`, like slice indexing.
    pub fn row(&self, y: usize) -> &'a [u8] {
        assert!(y < self.height, "row {y} out of {} rows", self.height);
        let start = 3 * y * self.stride;
        &self.data[start..start + 3 * self.width]
    }

    /// The frame's bytes as a grey view `3 · width` wide (for memory hints).
    pub(crate) fn bytes(&self) -> GrayView<'a> {
        GrayView {
            data: self.data,
            width: 3 * self.width,
            height: self.height,
            stride: 3 * self.stride,
        }
    }

    /// The pixel at column `x`, row `y`, or `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<[u8; 3]> {
        (x < self.width && y < self.height).then(|| {
            let i = 3 * (y * self.stride + x);
            [self.data[i], self.data[i + 1], self.data[i + 2]]
        })
    }
}

/// A frame as the pipeline takes it: grey or colour. Colour frames let the hand mask use
/// colour; grey ones are segmented by brightness alone.
#[derive(Clone, Copy, Debug)]
pub enum FrameView<'a> {
    /// One byte a pixel.
    Grey(GrayView<'a>),
    /// Three bytes a pixel, R G B.
    Rgb(RgbView<'a>),
    /// Planar YUV, read as the RGB it converts to (only where the pipeline samples it).
    Yuv(YuvView<'a>),
}

impl<'a> FrameView<'a> {
    /// Width in pixels.
    pub fn width(&self) -> usize {
        match self {
            FrameView::Grey(v) => v.width(),
            FrameView::Rgb(v) => v.width(),
            FrameView::Yuv(v) => v.width(),
        }
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        match self {
            FrameView::Grey(v) => v.height(),
            FrameView::Rgb(v) => v.height(),
            FrameView::Yuv(v) => v.height(),
        }
    }

    /// True when the frame has no pixels.
    pub fn is_empty(&self) -> bool {
        self.width() == 0 || self.height() == 0
    }

    /// The pixel at column `x`, row `y` as RGB (grey repeated), or `None` outside the frame.
    pub fn get_rgb(&self, x: usize, y: usize) -> Option<[u8; 3]> {
        match self {
            FrameView::Grey(v) => v.get(x, y).map(|g| [g, g, g]),
            FrameView::Rgb(v) => v.get(x, y),
            FrameView::Yuv(v) => v.get(x, y),
        }
    }

    /// Whether the frame has colour.
    pub fn is_colour(&self) -> bool {
        matches!(self, FrameView::Rgb(_) | FrameView::Yuv(_))
    }
}

impl<'a> From<YuvView<'a>> for FrameView<'a> {
    fn from(v: YuvView<'a>) -> Self {
        FrameView::Yuv(v)
    }
}

/// A colour frame the mask samples pixel by pixel: interleaved RGB or planar YUV. Monomorphised,
/// so each layout's reads compile to its own indexing.
pub(crate) trait ColourPixels: Copy {
    /// Width and height in pixels.
    fn size(&self) -> (usize, usize);
    /// The R, G and B sums of the in-frame pixels at `taps` (column, row): what the mask
    /// averages. Planar YUV converts the sums of its samples once rather than each pixel.
    fn rgb_sum(&self, taps: &[(usize, usize)]) -> [u32; 3];
}

impl ColourPixels for RgbView<'_> {
    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
    #[inline(always)]
    fn rgb_sum(&self, taps: &[(usize, usize)]) -> [u32; 3] {
        let mut sum = [0u32; 3];
        for &(x, y) in taps {
            let i = 3 * (y * self.stride + x);
            sum[0] += u32::from(self.data[i]);
            sum[1] += u32::from(self.data[i + 1]);
            sum[2] += u32::from(self.data[i + 2]);
        }
        sum
    }
}

/// A YUV frame of a range known at compile time, as the mask reads it.
#[derive(Clone, Copy)]
pub(crate) struct YuvIn<'a, const FULL: bool>(pub(crate) YuvView<'a>);

impl<const FULL: bool> ColourPixels for YuvIn<'_, FULL> {
    fn size(&self) -> (usize, usize) {
        (self.0.width(), self.0.height())
    }
    #[inline(always)]
    fn rgb_sum(&self, taps: &[(usize, usize)]) -> [u32; 3] {
        self.0.rgb_sum_in::<FULL>(taps)
    }
}

impl<'a> From<GrayView<'a>> for FrameView<'a> {
    fn from(v: GrayView<'a>) -> Self {
        FrameView::Grey(v)
    }
}

impl<'a> From<RgbView<'a>> for FrameView<'a> {
    fn from(v: RgbView<'a>) -> Self {
        FrameView::Rgb(v)
    }
}

/// ITU-R BT.601 luma of an RGB pixel in integers (exact for neutral greys: `luma(v, v, v) =
/// v`), the grey level a colour frame has for the grey stages.
#[inline]
pub fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((77 * r as u32 + 150 * g as u32 + 29 * b as u32 + 128) >> 8) as u8
}
