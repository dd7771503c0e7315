//! Resolution change, the paper's eq. (1): block means over a square region of the frame.

use crate::{GrayView, HlacError};

/// A square region of a frame, in frame pixels: top-left corner and side. It may extend
/// beyond the frame; pixels outside take the value of the nearest frame pixel (edge
/// replication), so an object leaving the frame continues instead of being cut by a line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SquareRegion {
    /// Column of the left edge (may be negative).
    pub x: i64,
    /// Row of the top edge (may be negative).
    pub y: i64,
    /// Side in frame pixels (at least 1).
    pub side: usize,
}

impl SquareRegion {
    /// The paper's fixed placement: a square as wide as the frame, centred vertically. Eq.
    /// (1) uses blocks of `width / 64` pixels in *both* directions ("vertically with 320
    /// pixels"), so a 320×240 frame fills rows 8..56 of the 64×64 image and the 8 rows above
    /// and below replicate the frame's top and bottom rows. A portrait frame loses equal
    /// parts at top and bottom.
    pub fn paper(width: usize, height: usize) -> Self {
        let side = width.max(1);
        let y = (height as i64 - side as i64).div_euclid(2);
        SquareRegion { x: 0, y, side }
    }
}

/// Reusable buffers of [`reduce_into`].
#[derive(Default, Debug, Clone)]
pub struct ReduceScratch {
    rowsum: Vec<u32>,
    cols: Vec<(usize, usize, f32)>,
}

impl ReduceScratch {
    /// Empty scratch; it grows to the frame width on first use.
    pub fn new() -> Self {
        Self::default()
    }
}

/// Start of block `j` of `n` over a side of `side` pixels (integer boundaries,
/// `floor(j·side/n)`; for the paper's 320 → 64, exactly 5 pixels per block).
fn block_start(j: usize, side: usize, n: usize) -> usize {
    ((j as u128 * side as u128) / n as u128) as usize
}

/// Block range `[a, b)` of output index `j`: never empty, so a region smaller than the
/// output repeats pixels (nearest neighbour) instead of leaving holes.
fn block(j: usize, side: usize, n: usize) -> (usize, usize) {
    let a = block_start(j, side, n);
    let b = block_start(j + 1, side, n).max(a + 1);
    (a, b)
}

/// Eq. (1): reduces `region` of `frame` to a `size`×`size` image of block means (rounded to
/// the nearest integer), written row-major into `out` (`size * size` bytes).
///
/// `gr(i, j) = (1/r) Σ_k Σ_l go(y0 + i·s + k, x0 + j·s + l)` with `s = side / size` (block
/// boundaries rounded down when `s` is not an integer) and `r` the block's pixel count.
/// Any frame size works; pixels outside the frame replicate the nearest edge pixel.
pub fn reduce_into(
    frame: GrayView<'_>,
    region: SquareRegion,
    size: usize,
    out: &mut [u8],
    scratch: &mut ReduceScratch,
) -> Result<(), HlacError> {
    if frame.is_empty() {
        return Err(HlacError::EmptyFrame {
            width: frame.width(),
            height: frame.height(),
        });
    }
    if size == 0 || region.side == 0 {
        return Err(HlacError::InvalidConfig {
            field: if size == 0 {
                "size"
            } else {
                "SquareRegion.side"
            },
            value: "0".into(),
            reason: "must be at least 1",
        });
    }
    let expected = size * size;
    if out.len() != expected {
        return Err(HlacError::OutputLength {
            expected,
            got: out.len(),
        });
    }
    let (w, h) = (frame.width() as i64, frame.height() as i64);
    let side = region.side;
    // Frame columns the region touches (clamped), so only those are summed.
    let x_lo = region.x.clamp(0, w - 1);
    let x_hi = (region.x + side as i64 - 1).clamp(0, w - 1);
    let span = (x_hi - x_lo + 1) as usize;
    scratch.rowsum.clear();
    scratch.rowsum.resize(span, 0);
    // Column blocks and their reciprocal widths, once per call (no division per pixel).
    scratch.cols.clear();
    scratch.cols.extend((0..size).map(|j| {
        let (a, b) = block(j, side, size);
        (a, b, 1.0 / (b - a) as f32)
    }));
    let ReduceScratch { rowsum, cols } = scratch;
    for i in 0..size {
        let (ra, rb) = block(i, side, size);
        rowsum.fill(0);
        for k in ra..rb {
            let y = (region.y + k as i64).clamp(0, h - 1) as usize;
            let src = &frame.row(y)[x_lo as usize..][..span];
            for (a, &v) in rowsum.iter_mut().zip(src) {
                *a += u32::from(v);
            }
        }
        let inv_rows = 1.0 / (rb - ra) as f32;
        let dst = &mut out[i * size..(i + 1) * size];
        for (o, &(ca, cb, inv_cols)) in dst.iter_mut().zip(cols.iter()) {
            let (xa, xb) = (region.x + ca as i64, region.x + cb as i64);
            let sum: u64 = if xa >= 0 && xb <= w {
                // The common case: the block lies inside the frame.
                let a = (xa - x_lo) as usize;
                rowsum[a..a + (cb - ca)].iter().map(|&v| u64::from(v)).sum()
            } else {
                (xa..xb)
                    .map(|x| u64::from(rowsum[(x.clamp(0, w - 1) - x_lo) as usize]))
                    .sum()
            };
            *o = (sum as f32 * (inv_rows * inv_cols) + 0.5).min(255.0) as u8;
        }
    }
    Ok(())
}
