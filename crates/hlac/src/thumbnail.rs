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
    col_count: Vec<u32>,
    col_sum: Vec<u32>,
}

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
        let (w, h) = (grey.width(), grey.height());
        let (bw, bh) = (w / side, h / side);
        self.count.clear();
        self.count.resize(n, 0);
        self.sum.clear();
        self.sum.resize(n, 0);
        // Column sums over one band of `bh` rows first (straight-line loops over whole rows,
        // which the compiler vectorises), then each block's `bw` columns.
        self.col_count.clear();
        self.col_count.resize(w, 0);
        self.col_sum.clear();
        self.col_sum.resize(w, 0);
        for by in 0..side {
            self.col_count.fill(0);
            self.col_sum.fill(0);
            for y in by * bh..(by + 1) * bh {
                let (g, m) = (grey.row(y), &mask_row(y)[..w]);
                for (((c, s), &gv), &mv) in self
                    .col_count
                    .iter_mut()
                    .zip(self.col_sum.iter_mut())
                    .zip(g)
                    .zip(m)
                {
                    // The mask is 0/1: `0 - mv` is all ones or zero.
                    *c += u32::from(mv);
                    *s += u32::from(gv & 0u8.wrapping_sub(mv));
                }
            }
            let counts = &mut self.count[by * side..(by + 1) * side];
            let sums = &mut self.sum[by * side..(by + 1) * side];
            for (bx, (c, s)) in counts.iter_mut().zip(sums.iter_mut()).enumerate() {
                *c = self.col_count[bx * bw..(bx + 1) * bw].iter().sum();
                *s = self.col_sum[bx * bw..(bx + 1) * bw].iter().sum();
            }
        }
        let object_mean = if seg.object_is_bright {
            seg.bright_mean
        } else {
            seg.dark_mean
        };
        if !seg.found || object_mean <= 0.0 {
            out.fill(0.0);
            return;
        }
        let area = (bw * bh) as f32;
        let (cov_k, shade_k) = (config.scale / area, config.scale / (area * object_mean));
        let (cov, shade) = out.split_at_mut(n);
        for (o, &c) in cov.iter_mut().zip(&self.count) {
            *o = c as f32 * cov_k;
        }
        for (o, &s) in shade.iter_mut().zip(&self.sum) {
            *o = s as f32 * shade_k;
        }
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
