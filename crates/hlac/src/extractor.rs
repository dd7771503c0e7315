//! The HLAC stage on a prepared image: [`Hlac`] owns the scratch buffers.

use crate::binary::{self, BitImage, GeneralScratch};
use crate::config::HlacConfig;
use crate::grey::{self, Grey};
use crate::{GrayView, HlacError, Kernel};

/// HLAC features of prepared images (for example the 64×64 contour image), with reusable
/// buffers: after the first image of a given size, no call allocates.
///
/// ```
/// use hlac::{GrayView, Hlac, HlacConfig};
/// let mut img = vec![0u8; 64 * 64];
/// img[32 * 64 + 32] = 1; // one pixel
/// let mut hlac = Hlac::new(HlacConfig::default())?;
/// let mut counts = vec![0u8; hlac.feature_len()];
/// hlac.binary_u8(GrayView::new(&img, 64, 64)?, &mut counts)?;
/// // The pixel is in cell (row 4, column 4); only M1 (the pixel itself) sees it.
/// let cell = 4 * 8 + 4;
/// assert_eq!(counts[cell * 25], 1);
/// assert_eq!(counts.iter().map(|&c| c as u32).sum::<u32>(), 1);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Hlac {
    config: HlacConfig,
    kernel: Kernel,
    bits: BitImage,
    general: GeneralScratch,
    grey: Grey,
    counts: Vec<u32>,
}

impl Hlac {
    /// A validated extractor using the best kernel of this CPU ([`Kernel::detect`]).
    pub fn new(config: HlacConfig) -> Result<Self, HlacError> {
        config.validate()?;
        Ok(Self {
            config,
            kernel: Kernel::detect(),
            bits: BitImage::default(),
            general: GeneralScratch::default(),
            grey: Grey::default(),
            counts: vec![0; config.feature_len()],
        })
    }

    /// The configuration.
    pub fn config(&self) -> &HlacConfig {
        &self.config
    }

    /// Number of values per image: `cols * rows * 25`.
    pub fn feature_len(&self) -> usize {
        self.config.feature_len()
    }

    /// The kernel in use.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Chooses the kernel (for comparisons and benchmarks); refuses one this CPU lacks.
    pub fn set_kernel(&mut self, kernel: Kernel) -> Result<(), HlacError> {
        if !kernel.is_supported() {
            return Err(HlacError::InvalidConfig {
                field: "Hlac.kernel",
                value: kernel.name().to_string(),
                reason: "this CPU does not support the kernel",
            });
        }
        self.kernel = kernel;
        Ok(())
    }

    fn check_out(&self, len: usize) -> Result<(), HlacError> {
        let expected = self.feature_len();
        if len != expected {
            return Err(HlacError::OutputLength { expected, got: len });
        }
        Ok(())
    }

    /// Grey features, `f = pixel / 255`, into `out` (`feature_len()` values, cell-major:
    /// cell = row·cols + column, 25 patterns per cell). The portable and AVX2 kernels give
    /// each feature as its exact sum of products of pixel values (an integer) rounded to
    /// `f32`, times `1 / 255^k` rounded to `f32` (`k` = 3 normalised, else the pattern's
    /// order + 1); the AVX-512 kernel agrees to float rounding.
    pub fn grey(&mut self, img: GrayView<'_>, out: &mut [f32]) -> Result<(), HlacError> {
        let (_, ch) = self.config.cell_size(img.width(), img.height())?;
        self.check_out(out.len())?;
        let c = self.config;
        let grid = grey::Grid {
            cols: c.cols,
            cell_height: ch,
            distance: c.distance,
            normalise: c.normalise,
        };
        self.grey.features(self.kernel, &img, grid, out);
        Ok(())
    }

    /// Binary counts (`f = 1` where the pixel is non-zero) as `u32`, cell-major.
    pub fn binary_counts(&mut self, img: GrayView<'_>, out: &mut [u32]) -> Result<(), HlacError> {
        self.check_out(out.len())?;
        let (_, ch) = self.config.cell_size(img.width(), img.height())?;
        self.bits.pack(&img, self.config.distance, self.kernel);
        Self::count_packed(
            &self.config,
            self.kernel,
            &mut self.bits,
            &mut self.general,
            ch,
            out,
        );
        Ok(())
    }

    fn count_packed(
        config: &HlacConfig,
        kernel: Kernel,
        bits: &mut BitImage,
        general: &mut GeneralScratch,
        cell_height: usize,
        out: &mut [u32],
    ) {
        if bits.width == 64 && config.cols == 8 {
            binary::counts_64x8_with(kernel, bits, cell_height, config.distance, out);
        } else {
            binary::counts_general(
                bits,
                config.cols,
                cell_height,
                config.distance,
                general,
                out,
            );
        }
    }

    fn counts_into_scratch(&mut self, img: GrayView<'_>) -> Result<(), HlacError> {
        let mut counts = std::mem::take(&mut self.counts);
        counts.resize(self.feature_len(), 0);
        let r = self.binary_counts(img, &mut counts);
        self.counts = counts;
        r
    }

    /// Binary features as `f32` (exact integer counts), cell-major.
    pub fn binary(&mut self, img: GrayView<'_>, out: &mut [f32]) -> Result<(), HlacError> {
        self.check_out(out.len())?;
        let (_, ch) = self.config.cell_size(img.width(), img.height())?;
        if img.width() == 64 && self.config.cols == 8 && binary::avx2_counts(self.kernel, ch) {
            // The AVX2 counter writes the features itself: no pass over the counts.
            self.bits.pack(&img, self.config.distance, self.kernel);
            binary::features_64x8_avx2(&mut self.bits, ch, self.config.distance, out);
            return Ok(());
        }
        self.counts_into_scratch(img)?;
        binary::counts_to_f32(self.kernel, &self.counts, out);
        Ok(())
    }

    /// Binary counts as `u16`. Refused with [`HlacError::CountOverflow`] (before any work)
    /// when a cell has more than 65,535 pixels, since a count can reach the cell's pixel
    /// count; so no value is ever clipped.
    pub fn binary_u16(&mut self, img: GrayView<'_>, out: &mut [u16]) -> Result<(), HlacError> {
        self.check_out(out.len())?;
        self.check_compact(&img, "u16", u16::MAX as usize)?;
        self.counts_into_scratch(img)?;
        for (o, &c) in out.iter_mut().zip(&self.counts) {
            *o = c as u16;
        }
        Ok(())
    }

    /// Binary counts as `u8`. Refused with [`HlacError::CountOverflow`] (before any work)
    /// when a cell has more than 255 pixels (the paper's 8×8 cells hold 64, fine); so no
    /// value is ever clipped or wrapped.
    pub fn binary_u8(&mut self, img: GrayView<'_>, out: &mut [u8]) -> Result<(), HlacError> {
        self.check_out(out.len())?;
        self.check_compact(&img, "u8", u8::MAX as usize)?;
        self.counts_into_scratch(img)?;
        for (o, &c) in out.iter_mut().zip(&self.counts) {
            *o = c as u8;
        }
        Ok(())
    }

    fn check_compact(
        &self,
        img: &GrayView<'_>,
        ty: &'static str,
        max: usize,
    ) -> Result<(), HlacError> {
        let (cw, ch) = self.config.cell_size(img.width(), img.height())?;
        let cell_pixels = cw.saturating_mul(ch);
        if cell_pixels > max {
            return Err(HlacError::CountOverflow {
                ty,
                cell_pixels,
                max,
            });
        }
        Ok(())
    }
}
