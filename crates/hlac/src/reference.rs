//! Plain scalar reference implementations: one pixel, one pattern at a time, straight from
//! the definition. The fast kernels are tested against these.

use crate::config::HlacConfig;
use crate::masks::{MASKS, PATTERN_COUNT};
use crate::{GrayView, HlacError};

fn check_out(len: usize, expected: usize) -> Result<(), HlacError> {
    if len != expected {
        return Err(HlacError::OutputLength { expected, got: len });
    }
    Ok(())
}

/// Pixel value or 0 outside the image (the zero padding of the golden convention).
fn pixel(img: &GrayView<'_>, x: isize, y: isize) -> u8 {
    if x < 0 || y < 0 {
        return 0;
    }
    img.get(x as usize, y as usize).unwrap_or(0)
}

/// Grey HLAC by the definition: `f = pixel / 255`, accumulated in `f64` per cell, output in
/// cell-major order (cell = row·cols + column, 25 patterns per cell).
pub fn grey_reference(
    img: GrayView<'_>,
    config: &HlacConfig,
    out: &mut [f32],
) -> Result<(), HlacError> {
    let (cw, ch) = config.cell_size(img.width(), img.height())?;
    check_out(out.len(), config.feature_len())?;
    let d = config.distance as isize;
    let f = |x: isize, y: isize| f64::from(pixel(&img, x, y)) / 255.0;
    for cy in 0..config.rows {
        for cx in 0..config.cols {
            let mut acc = [0f64; PATTERN_COUNT];
            for y in cy * ch..(cy + 1) * ch {
                for x in cx * cw..(cx + 1) * cw {
                    let (x, y) = (x as isize, y as isize);
                    let r = f(x, y);
                    for (p, mask) in MASKS.iter().enumerate() {
                        let mut v = r;
                        for &(dy, dx) in mask.iter() {
                            v *= f(x + d * dx as isize, y + d * dy as isize);
                        }
                        if config.normalise {
                            // Raise every pattern to a product of three values.
                            for _ in mask.len()..2 {
                                v *= r;
                            }
                        }
                        acc[p] += v;
                    }
                }
            }
            let cell = cy * config.cols + cx;
            for (o, a) in out[cell * PATTERN_COUNT..][..PATTERN_COUNT]
                .iter_mut()
                .zip(acc)
            {
                *o = a as f32;
            }
        }
    }
    Ok(())
}

/// Binary HLAC by the definition: `f = 1` where the pixel is non-zero, counts per cell in
/// cell-major order. The normalisation does not change binary counts.
pub fn binary_reference(
    img: GrayView<'_>,
    config: &HlacConfig,
    out: &mut [u32],
) -> Result<(), HlacError> {
    let (cw, ch) = config.cell_size(img.width(), img.height())?;
    check_out(out.len(), config.feature_len())?;
    let d = config.distance as isize;
    let f = |x: isize, y: isize| pixel(&img, x, y) != 0;
    for cy in 0..config.rows {
        for cx in 0..config.cols {
            let cell = cy * config.cols + cx;
            let acc = &mut out[cell * PATTERN_COUNT..][..PATTERN_COUNT];
            acc.fill(0);
            for y in cy * ch..(cy + 1) * ch {
                for x in cx * cw..(cx + 1) * cw {
                    let (x, y) = (x as isize, y as isize);
                    if !f(x, y) {
                        continue;
                    }
                    for (p, mask) in MASKS.iter().enumerate() {
                        if mask
                            .iter()
                            .all(|&(dy, dx)| f(x + d * dx as isize, y + d * dy as isize))
                        {
                            acc[p] += 1;
                        }
                    }
                }
            }
        }
    }
    Ok(())
}
