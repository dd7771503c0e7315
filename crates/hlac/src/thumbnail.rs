//! The silhouette thumbnail: a coarse picture of the segmented object, appended to the HLAC
//! features when [`PipelineConfig::thumbnail`](crate::PipelineConfig::thumbnail) is on.
//!
//! The contour's HLAC counts say where the outline runs and which way, cell by cell. They
//! say nothing about the inside: how much of a cell the object covers, or that a finger
//! folded over the palm makes it brighter or darker there. The thumbnail adds both, on a
//! `side`×`side` grid of blocks of the working image:
//!
//! - **coverage**: the fraction of the block's pixels that belong to the object (the
//!   contour stage's mask, small components dropped);
//! - **shading**: the mean over the block of the object's grey values divided by the
//!   object's mean grey value (background pixels count 0). Dividing by the object's own mean
//!   makes it independent of the light's intensity and the skin's tone; what remains is the
//!   shading's pattern, which is what a folded finger changes.
//!
//! Both are multiplied by [`ThumbnailConfig::scale`] so their spread is comparable to the HLAC
//! counts' (a learnt projection downstream weighs features by their variance). Output:
//! `side²` coverage values then `side²` shading values, blocks row-major. Sums run over
//! whole numbers in a fixed order, so the values are the same on every machine.

use crate::{ContourExtractor, GrayView, HlacError, Segmentation};

/// Parameters of the silhouette thumbnail.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThumbnailConfig {
    /// Blocks across and down (the working image's side must be a multiple; default 16,
    /// i.e. 4×4-pixel blocks of the 64×64 working image).
    pub side: usize,
    /// Factor applied to both halves (coverage in 0..=1 and shading near 1 before it; the
    /// default 12 gives them about the total variance of the 1,600 contour HLAC counts).
    pub scale: f32,
}

impl Default for ThumbnailConfig {
    fn default() -> Self {
        Self {
            side: 16,
            scale: 12.0,
        }
    }
}

impl ThumbnailConfig {
    /// Values appended to the features: `2 · side²`.
    pub fn feature_len(&self) -> usize {
        2 * self.side * self.side
    }

    /// Checks the ranges and that `size` (the working image's side) divides into blocks.
    pub fn validate(&self, size: usize) -> Result<(), HlacError> {
        if self.side == 0 || size % self.side != 0 {
            return Err(HlacError::InvalidConfig {
                field: "ThumbnailConfig.side",
                value: self.side.to_string(),
                reason: "must be at least 1 and divide the working image's side",
            });
        }
        if !(self.scale.is_finite() && self.scale > 0.0) {
            return Err(HlacError::InvalidConfig {
                field: "ThumbnailConfig.scale",
                value: self.scale.to_string(),
                reason: "must be finite and positive",
            });
        }
        Ok(())
    }
}

/// The thumbnail stage, with its block sums reused between frames (no allocation after the
/// first frame of a given size).
#[derive(Debug, Clone)]
pub struct Thumbnail {
    config: ThumbnailConfig,
    count: Vec<u32>,
    sum: Vec<u32>,
    col_count: Vec<u16>,
    col_sum: Vec<u16>,
}

/// Rows whose column sums fit 16 bits: 257 · 255 ≤ 65,535.
const SUB_BAND: usize = 257;

impl Thumbnail {
    /// A thumbnail stage (the block grid is checked against each image).
    pub fn new(config: ThumbnailConfig) -> Result<Self, HlacError> {
        config.validate(config.side.max(1))?;
        Ok(Self {
            config,
            count: Vec::new(),
            sum: Vec::new(),
            col_count: Vec::new(),
            col_sum: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ThumbnailConfig {
        &self.config
    }

    /// The thumbnail of `working` (the grey image the contour stage just segmented) under
    /// `contour`'s object mask into `out` (`config().feature_len()` values).
    pub fn compute(
        &mut self,
        working: GrayView<'_>,
        contour: &ContourExtractor,
        out: &mut [f32],
    ) -> Result<(), HlacError> {
        let (w, h) = (working.width(), working.height());
        let side = self.config.side;
        if w % side != 0 || h % side != 0 {
            return Err(HlacError::InvalidConfig {
                field: "ThumbnailConfig.side",
                value: side.to_string(),
                reason: "must divide the working image's width and height",
            });
        }
        if contour.mask_size() != (w, h) {
            return Err(HlacError::OutputLength {
                expected: contour.mask_size().0 * contour.mask_size().1,
                got: w * h,
            });
        }
        if out.len() != self.config.feature_len() {
            return Err(HlacError::OutputLength {
                expected: self.config.feature_len(),
                got: out.len(),
            });
        }
        let config = self.config;
        self.compute_with(
            &config,
            working,
            |y| contour.mask_row(y),
            contour.segmentation(),
            out,
        );
        Ok(())
    }

    /// Writes the thumbnail of `grey` under `mask` (`mask_row(y)` gives row `y` of the 0/1
    /// object mask) into `out` (`config.feature_len()` values). An image without an object
    /// gives zeros.
    pub(crate) fn compute_with<'m>(
        &mut self,
        config: &ThumbnailConfig,
        grey: GrayView<'_>,
        mask_row: impl Fn(usize) -> &'m [u8],
        seg: Segmentation,
        out: &mut [f32],
    ) {
        let side = config.side;
        let n = side * side;
        debug_assert_eq!(out.len(), 2 * n);
        #[cfg(target_arch = "x86_64")]
        if crate::kernel::avx2_supported() {
            // SAFETY: AVX2 was detected on this CPU just above.
            unsafe { self.block_sums_avx2(grey, &mask_row, side) };
        } else {
            self.block_sums(grey, &mask_row, side);
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.block_sums(grey, &mask_row, side);
        let object_mean = if seg.object_is_bright {
            seg.bright_mean
        } else {
            seg.dark_mean
        };
        if !seg.found || object_mean <= 0.0 {
            out.fill(0.0);
            return;
        }
        let area = ((grey.width() / side) * (grey.height() / side)) as f32;
        let (cov_k, shade_k) = (config.scale / area, config.scale / (area * object_mean));
        let (cov, shade) = out.split_at_mut(n);
        for (o, &c) in cov.iter_mut().zip(&self.count) {
            *o = c as f32 * cov_k;
        }
        for (o, &s) in shade.iter_mut().zip(&self.sum) {
            *o = s as f32 * shade_k;
        }
    }

    /// [`Self::block_sums`] compiled for AVX2 (sixteen columns an instruction; integers,
    /// so the same sums).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn block_sums_avx2<'m>(
        &mut self,
        grey: GrayView<'_>,
        mask_row: &impl Fn(usize) -> &'m [u8],
        side: usize,
    ) {
        self.block_sums(grey, mask_row, side)
    }

    /// Each block's object pixels (`count`) and their grey sum (`sum`), `side`×`side`
    /// blocks row-major.
    #[inline(always)]
    fn block_sums<'m>(
        &mut self,
        grey: GrayView<'_>,
        mask_row: &impl Fn(usize) -> &'m [u8],
        side: usize,
    ) {
        let (w, h) = (grey.width(), grey.height());
        let (bw, bh) = (w / side, h / side);
        self.count.clear();
        self.count.resize(side * side, 0);
        self.sum.clear();
        self.sum.resize(side * side, 0);
        // Column sums over a band's rows first (straight-line loops over whole rows, which
        // the compiler vectorises), then each block's `bw` columns. In 16 bits, twice the
        // lanes of 32: a column gains at most 255 a row, so up to `SUB_BAND` rows fit, and a
        // taller band is summed in parts (exact integers, so the same sums). Each part
        // clears the column sums first.
        self.col_count.resize(w, 0);
        self.col_sum.resize(w, 0);
        for by in 0..side {
            let counts = &mut self.count[by * side..(by + 1) * side];
            let sums = &mut self.sum[by * side..(by + 1) * side];
            let mut y0 = by * bh;
            while y0 < (by + 1) * bh {
                let y1 = (y0 + SUB_BAND).min((by + 1) * bh);
                self.col_count.fill(0);
                self.col_sum.fill(0);
                for y in y0..y1 {
                    let (g, m) = (&grey.row(y)[..w], &mask_row(y)[..w]);
                    for (((c, s), &gv), &mv) in self
                        .col_count
                        .iter_mut()
                        .zip(self.col_sum.iter_mut())
                        .zip(g)
                        .zip(m)
                    {
                        // The mask is 0/1: `0 - mv` is all ones or zero.
                        *c += u16::from(mv);
                        *s += u16::from(gv & 0u8.wrapping_sub(mv));
                    }
                }
                // The usual widths compiled with their width known, which the compiler
                // unrolls and vectorises.
                match bw {
                    4 => add_blocks::<4>(&self.col_count, &self.col_sum, counts, sums, bw),
                    8 => add_blocks::<8>(&self.col_count, &self.col_sum, counts, sums, bw),
                    2 => add_blocks::<2>(&self.col_count, &self.col_sum, counts, sums, bw),
                    _ => add_blocks::<0>(&self.col_count, &self.col_sum, counts, sums, bw),
                }
                y0 = y1;
            }
        }
    }
}

/// Adds each block's column sums (`bw` columns, or `BW` when it is not 0) to its count and
/// sum.
#[inline(always)]
fn add_blocks<const BW: usize>(
    col_count: &[u16],
    col_sum: &[u16],
    counts: &mut [u32],
    sums: &mut [u32],
    bw: usize,
) {
    let bw = if BW > 0 { BW } else { bw };
    let wide = |c: &[u16]| c.iter().map(|&v| u32::from(v)).sum::<u32>();
    let blocks = col_count.chunks_exact(bw).zip(col_sum.chunks_exact(bw));
    for ((c, s), (cc, cs)) in counts.iter_mut().zip(sums.iter_mut()).zip(blocks) {
        *c += wide(cc);
        *s += wide(cs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch() -> Thumbnail {
        Thumbnail::new(ThumbnailConfig::default()).unwrap()
    }

    fn seg(mean: f32) -> Segmentation {
        Segmentation {
            threshold: 50,
            dark_mean: 10.0,
            bright_mean: mean,
            object_is_bright: true,
            found: true,
        }
    }

    #[test]
    fn hand_computed_blocks() {
        // 4×4 image, 2×2 blocks of 2×2 pixels; the object is the left column pair of the top
        // row of blocks plus one pixel of the bottom-right block.
        let grey: Vec<u8> = vec![
            100, 100, 0, 0, //
            200, 100, 0, 0, //
            0, 0, 0, 0, //
            0, 0, 0, 50, //
        ];
        let mask: Vec<u8> = grey.iter().map(|&v| u8::from(v > 0)).collect();
        let cfg = ThumbnailConfig {
            side: 2,
            scale: 2.0,
        };
        let mut out = vec![0.0; cfg.feature_len()];
        scratch().compute_with(
            &cfg,
            GrayView::packed(&grey, 4, 4),
            |y| &mask[y * 4..(y + 1) * 4],
            seg(125.0),
            &mut out,
        );
        // coverage: 4/4, 0, 0, 1/4 (× 2); shading: 500/(4·125), 0, 0, 50/(4·125) (× 2).
        let want = [2.0, 0.0, 0.0, 0.5, 2.0, 0.0, 0.0, 0.2];
        for (i, (o, w)) in out.iter().zip(want).enumerate() {
            assert!((o - w).abs() < 1e-6, "value {i}: {o} vs {w}");
        }
    }

    #[test]
    fn shading_ignores_the_light_intensity() {
        let grey: Vec<u8> = (0..64).map(|i| 60 + (i as u8 % 7) * 10).collect();
        let mask = [1u8; 64];
        let brighter: Vec<u8> = grey.iter().map(|&v| v * 2).collect();
        let cfg = ThumbnailConfig {
            side: 4,
            scale: 1.0,
        };
        let run = |g: &[u8], mean: f32| {
            let mut out = vec![0.0; cfg.feature_len()];
            scratch().compute_with(
                &cfg,
                GrayView::packed(g, 8, 8),
                |y| &mask[y * 8..(y + 1) * 8],
                seg(mean),
                &mut out,
            );
            out
        };
        let mean = grey.iter().map(|&v| v as f32).sum::<f32>() / 64.0;
        let (a, b) = (run(&grey, mean), run(&brighter, 2.0 * mean));
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-6, "{x} vs {y}");
        }
        assert!(
            a[16..].iter().any(|&v| (v - 1.0).abs() > 0.01),
            "shading varies"
        );
    }

    proptest::proptest! {
        /// Every block's coverage and shading is its pixels' plain count and sum (scaled),
        /// for any grid that divides the image, bands taller than the 16-bit column sums
        /// hold included.
        #[test]
        fn blocks_are_their_pixels_sums(
            (side, bw, bh) in (1usize..5, 1usize..6, proptest::sample::select(vec![1usize, 2, 7, 256, 257, 258, 600])),
            seed: u64,
            bright: bool,
        ) {
            let (w, h) = (side * bw, side * bh);
            let mut r = seed | 1;
            let mut next = move || {
                r ^= r << 13;
                r ^= r >> 7;
                r ^= r << 17;
                r
            };
            // Bright images on a full mask fill the column sums to their limit.
            let grey: Vec<u8> = (0..w * h)
                .map(|_| if bright { 255 - (next() % 2) as u8 } else { next() as u8 })
                .collect();
            let mask: Vec<u8> = (0..w * h)
                .map(|_| u8::from(bright || next() % 4 != 0))
                .collect();
            let cfg = ThumbnailConfig { side, scale: 1.0 };
            let mut out = vec![0.0; cfg.feature_len()];
            let mean = 100.0;
            scratch().compute_with(
                &cfg,
                GrayView::packed(&grey, w, h),
                |y| &mask[y * w..(y + 1) * w],
                seg(mean),
                &mut out,
            );
            let n = side * side;
            let area = (bw * bh) as f32;
            for b in 0..n {
                let (bx, by) = (b % side, b / side);
                let (mut c, mut s) = (0u64, 0u64);
                for y in by * bh..(by + 1) * bh {
                    for x in bx * bw..(bx + 1) * bw {
                        let m = u64::from(mask[y * w + x]);
                        c += m;
                        s += m * u64::from(grey[y * w + x]);
                    }
                }
                proptest::prop_assert_eq!(out[b].to_bits(), (c as f32 * (1.0 / area)).to_bits());
                proptest::prop_assert_eq!(out[n + b].to_bits(), (s as f32 * (1.0 / (area * mean))).to_bits());
            }
        }
    }

    #[test]
    fn no_object_gives_zeros() {
        let grey = vec![30u8; 16];
        let mask = [0u8; 16];
        let cfg = ThumbnailConfig {
            side: 2,
            scale: 1.0,
        };
        let mut out = vec![7.0; cfg.feature_len()];
        let none = Segmentation::default();
        scratch().compute_with(
            &cfg,
            GrayView::packed(&grey, 4, 4),
            |y| &mask[y * 4..(y + 1) * 4],
            none,
            &mut out,
        );
        assert!(out.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn validation() {
        assert!(ThumbnailConfig::default().validate(64).is_ok());
        assert!(
            ThumbnailConfig {
                side: 0,
                scale: 1.0
            }
            .validate(64)
            .is_err()
        );
        assert!(
            ThumbnailConfig {
                side: 5,
                scale: 1.0
            }
            .validate(64)
            .is_err()
        );
        assert!(
            ThumbnailConfig {
                side: 16,
                scale: f32::NAN
            }
            .validate(64)
            .is_err()
        );
        assert!(
            ThumbnailConfig {
                side: 16,
                scale: -1.0
            }
            .validate(64)
            .is_err()
        );
    }
}
