//! The hand's shading inside its working square: what the silhouette does not show (a finger
//! folded in front of the palm, fingers pressed together, seen edge-on) often shows as
//! light and shadow inside it.
//!
//! [`Shading::sample`] reads the frame's luma over the working square that the segment stage
//! placed, at the pixels its mask calls object, and normalises it by the hand's own mean and
//! spread, so the skin's tone and the exposure drop out and only the pattern inside the hand
//! is left. Background stays 0; object pixels get 1–255, 128 at the hand's mean.

use crate::HlacError;
use crate::mask::FineGrid;
use crate::reduce::{Axial, TurnedSquare};
use crate::view::{ColourPixels, FrameView, YuvIn};

/// Grey levels per spread of the hand's luma about [`MID`].
pub const GAIN: f32 = 48.0;
/// The value of an object pixel at the hand's mean luma.
pub const MID: u8 = 128;
/// Smallest spread divided by, in luma levels: a nearly flat hand (a grey render without
/// light, a dim frame) is not stretched into noise.
pub const MIN_SPREAD: f32 = 4.0;

/// Samples the shading; owns its buffer, so after the first frame of a size nothing is
/// allocated.
#[derive(Clone, Debug, Default)]
pub struct Shading {
    /// Luma ×4 per pixel of the last square.
    sums: Vec<u16>,
}

impl Shading {
    /// The shading of the `size`×`size` square `square` (frame coordinates, its rows spaced
    /// as `axial` says, as the mask was sampled: [`crate::Masker::sample_square`]) into
    /// `out`, at the non-zero pixels of `mask` (the same square's mask); every other pixel
    /// is 0. A pixel's luma is the mean of four
    /// samples over its footprint (one when the footprint is at most 1.5 frame pixels; nearest
    /// pixel each, the frame's edge repeated outside). Object pixels become
    /// `clamp(round(MID + GAIN · (luma − mean) / max(spread, MIN_SPREAD)), 1, 255)`, the mean and
    /// spread taken over the object. Integer sums in a fixed order: the same bits everywhere.
    pub fn sample(
        &mut self,
        frame: FrameView<'_>,
        square: TurnedSquare,
        axial: Axial,
        size: usize,
        mask: &[u8],
        out: &mut [u8],
    ) -> Result<(), HlacError> {
        let n = size * size;
        for len in [mask.len(), out.len()] {
            if len != n {
                return Err(HlacError::OutputLength {
                    expected: n,
                    got: len,
                });
            }
        }
        out.fill(0);
        let (w, h) = (frame.width(), frame.height());
        if w == 0 || h == 0 || size == 0 || square.side.is_nan() || square.side <= 0.0 {
            return Ok(());
        }
        // The taps, as the fine mask places them.
        let grid = FineGrid::new(square, axial, size);
        let (ex, ey) = grid.step;
        let taps: &[(i64, i64)] = if grid.one_tap { &[(0, 0)] } else { &grid.four };
        let (maxx, maxy) = (w as i64 - 1, h as i64 - 1);
        // Luma ×4 per object pixel (four samples summed, or one times four), kept in `out`'s
        // place until the statistics are known: u16 fits 4 · 255.
        let sums = &mut self.sums;
        sums.clear();
        sums.resize(n, 0);
        let (mut total, mut squares, mut count) = (0u64, 0u64, 0u64);
        for row in 0..size {
            let (mut x, mut y) = grid.row_start(row);
            for col in 0..size {
                let i = row * size + col;
                if mask[i] != 0 {
                    let mut at = [(0usize, 0usize); 4];
                    for (a, &(dx, dy)) in at.iter_mut().zip(taps) {
                        *a = (
                            ((x + dx) >> 16).clamp(0, maxx) as usize,
                            ((y + dy) >> 16).clamp(0, maxy) as usize,
                        );
                    }
                    let at = &at[..taps.len()];
                    let luma4 = match frame {
                        FrameView::Grey(g) => {
                            at.iter().map(|&(x, y)| u32::from(g.row(y)[x])).sum::<u32>()
                        }
                        FrameView::Rgb(v) => luma_of(v.rgb_sum(at)),
                        FrameView::Yuv(v) if v.format().full_range => {
                            luma_of(YuvIn::<true>(v).rgb_sum(at))
                        }
                        FrameView::Yuv(v) => luma_of(YuvIn::<false>(v).rgb_sum(at)),
                    } * (4 / taps.len() as u32);
                    sums[i] = luma4 as u16;
                    total += u64::from(luma4);
                    squares += u64::from(luma4) * u64::from(luma4);
                    count += 1;
                }
                x += ex;
                y += ey;
            }
        }
        if count == 0 {
            return Ok(());
        }
        let mean = total as f64 / count as f64;
        let var = (squares as f64 / count as f64 - mean * mean).max(0.0);
        // In quarter levels, as the sums are.
        let spread = (var.sqrt() as f32).max(4.0 * MIN_SPREAD);
        let k = GAIN / spread;
        let mean = mean as f32;
        for (o, (&s, &m)) in out.iter_mut().zip(sums.iter().zip(mask)) {
            if m != 0 {
                let v = f32::from(MID) + k * (f32::from(s) - mean);
                *o = v.round().clamp(1.0, 255.0) as u8;
            }
        }
        Ok(())
    }
}

/// Luma (BT.601, as [`crate::luma`]) of summed R, G and B: the sum's luma.
fn luma_of([r, g, b]: [u32; 3]) -> u32 {
    (77 * r + 150 * g + 29 * b + 128) >> 8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{GrayView, RgbView};

    fn square(side: f32) -> TurnedSquare {
        TurnedSquare {
            cx: side / 2.0,
            cy: side / 2.0,
            side,
            angle: 0.0,
        }
    }

    #[test]
    fn a_flat_hand_reads_mid_grey_and_background_stays_zero() {
        let frame = vec![90u8; 32 * 32];
        let mut mask = vec![0u8; 16 * 16];
        mask[16 * 4..16 * 12].fill(255);
        let mut out = vec![7u8; 16 * 16];
        let view = GrayView::new(&frame, 32, 32).unwrap();
        Shading::default()
            .sample(view.into(), square(32.0), Axial::SAME, 16, &mask, &mut out)
            .unwrap();
        for (o, m) in out.iter().zip(&mask) {
            assert_eq!(*o, if *m != 0 { MID } else { 0 });
        }
    }

    #[test]
    fn shading_is_normalised_by_the_hand_alone() {
        // Left half of the hand at 60, right half at 100 (grey), and the same pattern twice
        // as bright and in colour: the same output, ±GAIN about MID.
        let mask = vec![255u8; 8 * 8];
        let grey: Vec<u8> = (0..8 * 8)
            .map(|i| if i % 8 < 4 { 60 } else { 100 })
            .collect();
        let rgb: Vec<u8> = grey.iter().flat_map(|&v| [2 * v, 2 * v, 2 * v]).collect();
        let (mut a, mut b) = (vec![0u8; 64], vec![0u8; 64]);
        let g = GrayView::new(&grey, 8, 8).unwrap();
        Shading::default()
            .sample(g.into(), square(8.0), Axial::SAME, 8, &mask, &mut a)
            .unwrap();
        let c = RgbView::new(&rgb, 8, 8).unwrap();
        Shading::default()
            .sample(c.into(), square(8.0), Axial::SAME, 8, &mask, &mut b)
            .unwrap();
        assert_eq!(a, b);
        assert_eq!(a[0], MID - GAIN as u8);
        assert_eq!(a[7], MID + GAIN as u8);
    }

    #[test]
    fn wrong_lengths_are_errors_and_an_empty_mask_is_all_background() {
        let frame = vec![50u8; 16];
        let view = GrayView::new(&frame, 4, 4).unwrap();
        let mut out = vec![1u8; 16];
        assert!(
            Shading::default()
                .sample(view.into(), square(4.0), Axial::SAME, 4, &[0; 15], &mut out)
                .is_err()
        );
        assert!(
            Shading::default()
                .sample(
                    view.into(),
                    square(4.0),
                    Axial::SAME,
                    4,
                    &[0; 16],
                    &mut out[..3]
                )
                .is_err()
        );
        Shading::default()
            .sample(view.into(), square(4.0), Axial::SAME, 4, &[0; 16], &mut out)
            .unwrap();
        assert!(out.iter().all(|&v| v == 0));
    }
}
