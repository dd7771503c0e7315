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
    /// Column sums over the current block of rows, one per region column.
    rowsum: Vec<u32>,
    /// Block sums of one output row, divided by the block widths.
    acc: Vec<f32>,
    /// Per output column: first region column, width, reciprocal width.
    cols: Vec<(usize, usize, f32)>,
    /// Running window sums of `rowsum`.
    window: Vec<u32>,
    /// Per output row: first region row, height, reciprocal height.
    rows: Vec<(usize, usize, f32)>,
    /// Frame rows of the current block.
    row_idx: Vec<usize>,
}

impl ReduceScratch {
    /// Empty scratch; it grows on first use.
    pub fn new() -> Self {
        Self::default()
    }
}

/// Block ranges `[a, b)` of the `n` outputs over a side of `side` pixels: integer
/// boundaries `floor(j·side/n)` (for the paper's 320 → 64, exactly 5 pixels per block),
/// never empty, so a region smaller than the output repeats pixels (nearest neighbour)
/// instead of leaving holes. Computed incrementally: one division per call, not per block.
fn blocks(side: usize, n: usize, out: &mut Vec<(usize, usize, f32)>) {
    out.clear();
    let (step, rem) = (side / n, side % n);
    let (mut q, mut r) = (0usize, 0usize);
    for _ in 0..n {
        let a = q.min(side - 1);
        q += step;
        r += rem;
        if r >= n {
            q += 1;
            r -= n;
        }
        let b = q.max(a + 1);
        out.push((a, b - a, 1.0 / (b - a) as f32));
    }
}

/// Eq. (1): reduces `region` of `frame` to a `size`×`size` image of block means (rounded to
/// the nearest integer, ties to even), written row-major into `out` (`size * size` bytes).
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
    reduce_rows(frame, region, size, out, scratch, usize::MAX)
}

/// [`reduce_into`] using at most `max_rows` evenly spaced rows of each block (all columns):
/// the localiser's survey, which needs no more.
pub(crate) fn reduce_rows(
    frame: GrayView<'_>,
    region: SquareRegion,
    size: usize,
    out: &mut [u8],
    scratch: &mut ReduceScratch,
    max_rows: usize,
) -> Result<(), HlacError> {
    #[cfg(target_arch = "x86_64")]
    if crate::kernel::avx2_supported() {
        // SAFETY: AVX2 was detected on this CPU just above.
        return unsafe { reduce_avx2(frame, region, size, out, scratch, max_rows) };
    }
    reduce_body(frame, region, size, out, scratch, max_rows)
}

/// The same code compiled for AVX2 (wider vector additions).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn reduce_avx2(
    frame: GrayView<'_>,
    region: SquareRegion,
    size: usize,
    out: &mut [u8],
    scratch: &mut ReduceScratch,
    max_rows: usize,
) -> Result<(), HlacError> {
    reduce_body(frame, region, size, out, scratch, max_rows)
}

/// Rounds a mean in [0, 255] to the nearest integer (ties to even) with the float
/// "magic number": adding 2²³ leaves the integer in the low mantissa bits. Branch-free, so
/// the loop vectorises.
#[inline(always)]
fn round_u8(v: f32) -> u8 {
    const MAGIC: f32 = 8_388_608.0;
    (v.clamp(0.0, 255.0) + MAGIC).to_bits() as u8
}

/// `acc[j] = inv · Σ_{l<K} rowsum[j·K + l]` for equal blocks of width `K`.
#[inline(always)]
fn hsum_equal<const K: usize>(rowsum: &[u32], acc: &mut [f32], inv: f32) {
    for (a, block) in acc.iter_mut().zip(rowsum.chunks_exact(K)) {
        let mut sum = 0u32;
        for &v in block {
            sum += v;
        }
        *a = sum as f32 * inv;
    }
}

/// `acc[j] = inv_j · Σ rowsum[start_j .. start_j + n_j]` for blocks of width `K` or
/// `K + 1` (branch-free: the extra column is weighted by 0 or 1).
#[inline(always)]
fn hsum<const K: usize>(rowsum: &[u32], cols: &[(usize, usize, f32)], acc: &mut [f32]) {
    let last = rowsum.len() - 1;
    for (a, &(start, n, inv)) in acc.iter_mut().zip(cols) {
        let block = &rowsum[start..start + K];
        let mut sum = 0u32;
        for &v in block {
            sum += v;
        }
        sum += rowsum[(start + K).min(last)] * u32::from(n > K);
        *a = sum as f32 * inv;
    }
}

/// `dst[x] += Σ rows[k][x]`, one pass over `dst`.
#[inline(always)]
fn add_rows<const K: usize>(dst: &mut [u32], rows: [&[u8]; K]) {
    const CHUNK: usize = 16;
    let n = dst.len();
    let full = n - n % CHUNK;
    for (c, d) in dst[..full].chunks_exact_mut(CHUNK).enumerate() {
        let mut acc = [0u32; CHUNK];
        for r in rows {
            let src = &r[c * CHUNK..][..CHUNK];
            for (a, &v) in acc.iter_mut().zip(src) {
                *a += u32::from(v);
            }
        }
        for (o, a) in d.iter_mut().zip(acc) {
            *o += a;
        }
    }
    for x in full..n {
        for r in rows {
            dst[x] += u32::from(r[x]);
        }
    }
}

#[inline(always)]
fn reduce_body(
    frame: GrayView<'_>,
    region: SquareRegion,
    size: usize,
    out: &mut [u8],
    scratch: &mut ReduceScratch,
    max_rows: usize,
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
    // Region columns [c_lo, c_hi) lie inside the frame; the others replicate an edge column.
    let c_lo = (-region.x).clamp(0, side as i64) as usize;
    let c_hi = (w - region.x).clamp(c_lo as i64, side as i64) as usize;
    let ReduceScratch {
        rowsum,
        acc,
        cols,
        window,
        rows,
        row_idx,
    } = scratch;
    rowsum.clear();
    rowsum.resize(side, 0);
    acc.clear();
    acc.resize(size, 0.0);
    blocks(side, size, cols);
    blocks(side, size, rows);
    let widest = cols.iter().map(|c| c.1).max().unwrap_or(1);
    let narrowest = cols.iter().map(|c| c.1).min().unwrap_or(1);
    let mut previous: Option<(i64, usize)> = None;
    for i in 0..size {
        let (ra, rows_n, inv_rows) = rows[i];
        let rb = ra + rows_n;
        // The block's source rows (clamped into the frame), or an evenly spaced subset.
        let used = rows_n.min(max_rows.max(1));
        let inv_rows = if used == rows_n {
            inv_rows
        } else {
            1.0 / used as f32
        };
        row_idx.clear();
        row_idx.extend((0..used).map(|t| {
            let k = if used == rows_n {
                t
            } else {
                (2 * t + 1) * rows_n / (2 * used)
            };
            (region.y + (ra + k) as i64).clamp(0, h - 1) as usize
        }));
        // A block made only of replicated copies of one frame row (above or below the
        // frame) that the previous block also was gives the same output row: copy it.
        let (ya, yb) = (region.y + ra as i64, region.y + rb as i64);
        let key = if yb <= 1 {
            Some((0, rb - ra))
        } else if ya >= h - 1 {
            Some((h - 1, rb - ra))
        } else {
            None
        };
        if key.is_some() && previous == key {
            out.copy_within((i - 1) * size..i * size, i * size);
            continue;
        }
        previous = key;
        rowsum.fill(0);
        if c_hi > c_lo {
            let (x0, n) = ((region.x + c_lo as i64) as usize, c_hi - c_lo);
            // Up to four rows at a time are summed in registers, so the column sums are
            // loaded and stored once per group rather than once per row.
            for group in row_idx.chunks(4) {
                let row = |k: usize| &frame.row(group[k.min(group.len() - 1)])[x0..x0 + n];
                let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
                let dst = &mut rowsum[c_lo..c_hi];
                match group.len() {
                    4 => add_rows::<4>(dst, [r0, r1, r2, r3]),
                    3 => add_rows::<3>(dst, [r0, r1, r2]),
                    2 => add_rows::<2>(dst, [r0, r1]),
                    _ => add_rows::<1>(dst, [r0]),
                }
            }
        }
        // Columns left and right of the frame replicate its edge columns.
        if c_lo > 0 || c_hi < side {
            let column =
                |x: usize| -> u32 { row_idx.iter().map(|&y| u32::from(frame.row(y)[x])).sum() };
            if c_lo > 0 {
                let v = column(0);
                rowsum[..c_lo].fill(v);
            }
            if c_hi < side {
                let v = column((w - 1) as usize);
                rowsum[c_hi..].fill(v);
            }
        }
        if (1..=8).contains(&narrowest) && narrowest == widest && widest * size == side {
            // The paper's 320 → 64: equal blocks tiling the region.
            let inv = cols[0].2;
            match narrowest {
                1 => hsum_equal::<1>(rowsum, acc, inv),
                2 => hsum_equal::<2>(rowsum, acc, inv),
                3 => hsum_equal::<3>(rowsum, acc, inv),
                4 => hsum_equal::<4>(rowsum, acc, inv),
                5 => hsum_equal::<5>(rowsum, acc, inv),
                6 => hsum_equal::<6>(rowsum, acc, inv),
                7 => hsum_equal::<7>(rowsum, acc, inv),
                _ => hsum_equal::<8>(rowsum, acc, inv),
            }
        } else if (1..=8).contains(&narrowest) && widest <= narrowest + 1 {
            // Other sizes mix widths k and k + 1: sums with k known at compile time.
            match narrowest {
                1 => hsum::<1>(rowsum, cols, acc),
                2 => hsum::<2>(rowsum, cols, acc),
                3 => hsum::<3>(rowsum, cols, acc),
                4 => hsum::<4>(rowsum, cols, acc),
                5 => hsum::<5>(rowsum, cols, acc),
                6 => hsum::<6>(rowsum, cols, acc),
                7 => hsum::<7>(rowsum, cols, acc),
                _ => hsum::<8>(rowsum, cols, acc),
            }
        } else {
            // Block sums: window[x] holds the sum of n consecutive column sums from x, grown one
            // width at a time (whole-row vector additions); each block picks its width's value.
            // Block widths take at most two values, so at most two picking passes run.
            window.clear();
            window.extend_from_slice(rowsum);
            for n in 1..=widest {
                if n > 1 {
                    let (win, add) = (&mut window[..side + 1 - n], &rowsum[n - 1..]);
                    for (a, &v) in win.iter_mut().zip(add) {
                        *a += v;
                    }
                }
                if n == narrowest && n == widest {
                    for (a, &(start, _, inv)) in acc.iter_mut().zip(cols.iter()) {
                        *a = window[start] as f32 * inv;
                    }
                } else if n >= narrowest {
                    for (a, &(start, width, inv)) in acc.iter_mut().zip(cols.iter()) {
                        if width == n {
                            *a = window[start] as f32 * inv;
                        }
                    }
                }
            }
        }
        let dst = &mut out[i * size..(i + 1) * size];
        for (o, &mean) in dst.iter_mut().zip(acc.iter()) {
            *o = round_u8(mean * inv_rows);
        }
    }
    Ok(())
}

/// A square turned about its centre, in continuous frame coordinates (pixel `(x, y)` covers
/// `[x, x + 1) × [y, y + 1)`). Output pixel `(i, j)` of a reduction to `size`×`size` is taken
/// at the frame point `centre + R · (u, v)` with `u = (j + ½)·side/size − side/2`,
/// `v = (i + ½)·side/size − side/2` and `R = [[cos a, −sin a], [sin a, cos a]]`: the square's
/// own "up" is the frame's up turned by `angle` (x right, y down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TurnedSquare {
    /// Centre, frame column.
    pub cx: f32,
    /// Centre, frame row.
    pub cy: f32,
    /// Side in frame pixels (> 0).
    pub side: f32,
    /// Turn in radians.
    pub angle: f32,
}

impl TurnedSquare {
    /// The frame point of square coordinates `(u, v)` (relative to the centre). Evaluates
    /// the sine and cosine on every call: for many points, turn them with those once.
    pub fn to_frame(&self, u: f32, v: f32) -> (f32, f32) {
        let (s, c) = (libm::sinf(self.angle), libm::cosf(self.angle));
        (self.cx + c * u - s * v, self.cy + s * u + c * v)
    }

    /// The smallest axis-aligned [`SquareRegion`] holding the turned square (whole pixels).
    pub fn bounding_region(&self) -> SquareRegion {
        let (s, c) = (libm::sinf(self.angle), libm::cosf(self.angle));
        let span = self.side * (c.abs() + s.abs());
        // One pixel either side, so bilinear taps at the square's edge stay inside.
        let side = (span.ceil() as usize).max(1) + 2;
        SquareRegion {
            x: libm::floorf(self.cx - side as f32 / 2.0) as i64,
            y: libm::floorf(self.cy - side as f32 / 2.0) as i64,
            side,
        }
    }

    fn check(&self) -> Result<(), HlacError> {
        let bad = |field: &'static str, v: f32| HlacError::InvalidConfig {
            field,
            value: v.to_string(),
            reason: "must be finite (side > 0 and at most 1e6)",
        };
        for (f, v) in [
            ("TurnedSquare.cx", self.cx),
            ("TurnedSquare.cy", self.cy),
            ("TurnedSquare.angle", self.angle),
        ] {
            if !v.is_finite() || v.abs() > 1e6 {
                return Err(bad(f, v));
            }
        }
        if !(self.side > 0.0 && self.side <= 1e6) {
            return Err(bad("TurnedSquare.side", self.side));
        }
        Ok(())
    }
}

/// Reusable buffers of [`reduce_turned_into`].
#[derive(Default, Debug, Clone)]
pub struct TurnedScratch {
    inter: Vec<u8>,
    reduce: ReduceScratch,
}

impl TurnedScratch {
    /// Empty scratch; it grows on first use.
    pub fn new() -> Self {
        Self::default()
    }
}

/// Eq. (1) over a turned square: the axis-aligned square around it is first reduced by block
/// means ([`reduce_into`]) to about the output resolution (a square smaller than twice the
/// output is kept at the frame's), then each output pixel is
/// read from that image by bilinear interpolation at its turned position. Two stages keep
/// the cost near that of the plain reduction (the frame is read once, by the vectorised
/// block sums) while the block means keep the anti-aliasing of eq. (1). Pixels outside the
/// frame replicate its edge, as in [`reduce_into`].
pub fn reduce_turned_into(
    frame: GrayView<'_>,
    square: TurnedSquare,
    size: usize,
    out: &mut [u8],
    scratch: &mut TurnedScratch,
) -> Result<(), HlacError> {
    square.check()?;
    if size == 0 || size > 4096 {
        return Err(HlacError::InvalidConfig {
            field: "size",
            value: size.to_string(),
            reason: "must be between 1 and 4096",
        });
    }
    if out.len() != size * size {
        return Err(HlacError::OutputLength {
            expected: size * size,
            got: out.len(),
        });
    }
    let bound = square.bounding_region();
    // A small square is read at the frame's own resolution (its block sums are cheap and
    // bilinear reads of block means of 1–2 pixels would blur thin lines); a large one is
    // first reduced to about the output pitch, which halves the block sums at no cost in
    // accuracy (8.62° vs 8.68° RMS exhaustive with a 2× intermediate).
    let per_output = bound.side as f32 / square.side * size as f32;
    let m = if 2.0 * per_output >= bound.side as f32 {
        bound.side
    } else {
        (per_output.ceil() as usize).min(bound.side)
    }
    .clamp(2, 4 * size);
    scratch.inter.resize(m * m, 0);
    reduce_into(frame, bound, m, &mut scratch.inter, &mut scratch.reduce)?;
    let inter = &scratch.inter;
    // Bilinear reads in 16.16 fixed point: integer steps along a row keep the loop cheap
    // and the result exact whatever the platform.
    const ONE: f32 = 65_536.0;
    let inv_pitch = m as f32 / bound.side as f32;
    let (s, c) = (libm::sinf(square.angle), libm::cosf(square.angle));
    let step = square.side / size as f32 * inv_pitch;
    let half = square.side / 2.0 * inv_pitch;
    // The square's centre in intermediate coordinates (block j is centred near j + ½).
    let (ox, oy) = (
        (square.cx - bound.x as f32) * inv_pitch - 0.5,
        (square.cy - bound.y as f32) * inv_pitch - 0.5,
    );
    let (dx, dy) = ((c * step * ONE) as i32, (s * step * ONE) as i32);
    let hi = (((m - 1) << 16) - 1) as i32;
    for i in 0..size {
        let v = (i as f32 + 0.5) * step - half;
        let u = 0.5 * step - half;
        let mut gx = ((ox + c * u - s * v) * ONE) as i32;
        let mut gy = ((oy + s * u + c * v) * ONE) as i32;
        for o in &mut out[i * size..(i + 1) * size] {
            let (x, y) = (gx.clamp(0, hi), gy.clamp(0, hi));
            let (x0, y0) = ((x >> 16) as usize, (y >> 16) as usize);
            let (fx, fy) = (((x >> 8) & 0xff) as u32, ((y >> 8) & 0xff) as u32);
            let r0 = &inter[y0 * m + x0..y0 * m + x0 + 2];
            let r1 = &inter[(y0 + 1) * m + x0..(y0 + 1) * m + x0 + 2];
            let top = u32::from(r0[0]) * (256 - fx) + u32::from(r0[1]) * fx;
            let bottom = u32::from(r1[0]) * (256 - fx) + u32::from(r1[1]) * fx;
            *o = ((top * (256 - fy) + bottom * fy + 32_768) >> 16) as u8;
            gx += dx;
            gy += dy;
        }
    }
    Ok(())
}
