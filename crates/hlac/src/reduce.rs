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
    /// Per output column, for mixed block widths: where its sum is read in `window`.
    pick: Vec<u32>,
    /// Per output column: reciprocal width (the `cols` values, contiguous).
    inv_cols: Vec<f32>,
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

/// Longest block side whose pixel sum (at most 255 per pixel) fits the reduction's 32-bit
/// sums: 255 · 4104² < 2³².
const MAX_BLOCK_SIDE: usize = 4104;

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
/// `K + 1`: whole-row window sums first (`win[x]` = the `K` columns from `x`, then
/// `win[off + x]` = the `K + 1` columns from `x`), so each block is one indexed read
/// (`pick[j]` = `start_j`, plus `off` for a wide block). Integer sums: the order of
/// additions changes nothing.
#[inline(always)]
fn hsum<const K: usize>(
    rowsum: &[u32],
    pick: &[u32],
    inv: &[f32],
    win: &mut Vec<u32>,
    acc: &mut [f32],
) {
    let side = rowsum.len();
    let n = side + 1 - K;
    // Every value is overwritten below: resized (and zeroed) only when the length changes.
    if win.len() != 2 * n {
        win.clear();
        win.resize(2 * n, 0);
    }
    let (narrow, wide) = win.split_at_mut(n);
    for (x, w) in narrow.iter_mut().enumerate() {
        let mut sum = 0u32;
        for &v in &rowsum[x..x + K] {
            sum += v;
        }
        *w = sum;
    }
    for ((w, &a), &b) in wide.iter_mut().zip(narrow.iter()).zip(&rowsum[K..]) {
        *w = a + b;
    }
    pick_scaled(win, pick, inv, acc);
}

/// `acc[j] = win[pick[j]] as f32 * inv[j]`.
#[inline]
fn pick_scaled(win: &[u32], pick: &[u32], inv: &[f32], acc: &mut [f32]) {
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    if crate::kernel::avx2_supported() {
        // SAFETY: AVX2 was detected on this CPU just above.
        return unsafe { pick_scaled_avx2(win, pick, inv, acc) };
    }
    for ((a, &p), &r) in acc.iter_mut().zip(pick).zip(inv) {
        *a = win[p as usize] as f32 * r;
    }
}

/// [`pick_scaled`] eight columns at a time with a gather (the compiler does not vectorise
/// the indexed reads). Sums stay below 2³¹, where the signed conversion equals `as f32`.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
#[allow(clippy::incompatible_msrv)]
#[target_feature(enable = "avx2")]
fn pick_scaled_avx2(win: &[u32], pick: &[u32], inv: &[f32], acc: &mut [f32]) {
    use std::arch::x86_64::*;
    let n = acc.len().min(pick.len()).min(inv.len());
    // The gather reads unchecked: one pass proves every index in bounds.
    let top = pick[..n].iter().fold(0u32, |a, &p| a.max(p));
    assert!(
        n == 0 || (top as usize) < win.len(),
        "block index out of range"
    );
    let n8 = n - n % 8;
    for j in (0..n8).step_by(8) {
        // SAFETY: `j + 8 <= n` for the unaligned loads and store; every gathered index is
        // below `win.len()` (checked above).
        unsafe {
            let idx = _mm256_loadu_si256(pick.as_ptr().add(j).cast());
            let g = _mm256_i32gather_epi32::<4>(win.as_ptr().cast(), idx);
            let r = _mm256_loadu_ps(inv.as_ptr().add(j));
            _mm256_storeu_ps(
                acc.as_mut_ptr().add(j),
                _mm256_mul_ps(_mm256_cvtepi32_ps(g), r),
            );
        }
    }
    for j in n8..n {
        acc[j] = win[pick[j] as usize] as f32 * inv[j];
    }
}

/// `dst[x] += Σ rows[k][x]`, one pass over `dst`. At most four rows: their sum (≤ 1020)
/// is formed in 16-bit lanes (twice the pixels per vector of 32-bit ones), then widened once.
#[inline(always)]
fn add_rows<const K: usize>(dst: &mut [u32], rows: [&[u8]; K]) {
    const CHUNK: usize = 32;
    const { assert!(K <= 4, "16-bit sums hold at most 257 rows; four are used") };
    let n = dst.len();
    let full = n - n % CHUNK;
    for (c, d) in dst[..full].chunks_exact_mut(CHUNK).enumerate() {
        let mut acc = [0u16; CHUNK];
        for r in rows {
            let src = &r[c * CHUNK..][..CHUNK];
            for (a, &v) in acc.iter_mut().zip(src) {
                *a += u16::from(v);
            }
        }
        for (o, a) in d.iter_mut().zip(acc) {
            *o += u32::from(a);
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
    // Block sums are 32-bit: a block of b×b pixels sums to at most 255·b².
    let max_side = MAX_BLOCK_SIDE * size;
    if region.side > max_side {
        return Err(HlacError::FrameTooLarge {
            width: frame.width(),
            height: frame.height(),
            max_side,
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
        pick,
        inv_cols,
    } = scratch;
    pick.clear();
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
            if pick.len() != size {
                let off = (side + 1 - narrowest) as u32;
                pick.clear();
                pick.extend(
                    cols.iter()
                        .map(|&(start, n, _)| start as u32 + u32::from(n > narrowest) * off),
                );
                inv_cols.clear();
                inv_cols.extend(cols.iter().map(|c| c.2));
            }
            let (p, r) = (&pick[..], &inv_cols[..]);
            match narrowest {
                1 => hsum::<1>(rowsum, p, r, window, acc),
                2 => hsum::<2>(rowsum, p, r, window, acc),
                3 => hsum::<3>(rowsum, p, r, window, acc),
                4 => hsum::<4>(rowsum, p, r, window, acc),
                5 => hsum::<5>(rowsum, p, r, window, acc),
                6 => hsum::<6>(rowsum, p, r, window, acc),
                7 => hsum::<7>(rowsum, p, r, window, acc),
                _ => hsum::<8>(rowsum, p, r, window, acc),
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

/// How a working square's rows are spaced along its own up (the hand's axis), against its
/// columns: `pitch` times a column's spacing, about the row at `anchor` (square coordinate
/// `v`, frame pixels from the centre, down positive), which stays where it is. A pitch above
/// 1 reads a longer stretch of the axis into the same rows, so the hand shows squashed along
/// its axis by `1 / pitch`; [`Axial::SAME`] spaces rows as columns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axial {
    /// Row spacing over column spacing (finite, > 0).
    pub pitch: f32,
    /// The square coordinate `v` of the fixed row, frame pixels.
    pub anchor: f32,
}

impl Axial {
    /// Rows spaced as columns.
    pub const SAME: Axial = Axial {
        pitch: 1.0,
        anchor: 0.0,
    };

    /// Whether rows are spaced as columns (the plain square).
    pub fn is_same(&self) -> bool {
        self.pitch == 1.0
    }

    /// `v` moved as the pitch moves rows: unchanged, bit for bit, for [`Axial::SAME`].
    pub fn apply(&self, v: f32) -> f32 {
        if self.is_same() {
            v
        } else {
            self.anchor + (v - self.anchor) * self.pitch
        }
    }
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
    // Two bytes of slack: the vector taps read four bytes from each tap's position.
    scratch.inter.resize(m * m + TAP_SLACK, 0);
    reduce_into(
        frame,
        bound,
        m,
        &mut scratch.inter[..m * m],
        &mut scratch.reduce,
    )?;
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
    let taps = Taps { m, dx, dy, hi };
    for i in 0..size {
        let v = (i as f32 + 0.5) * step - half;
        let u = 0.5 * step - half;
        let gx = ((ox + c * u - s * v) * ONE) as i32;
        let gy = ((oy + s * u + c * v) * ONE) as i32;
        taps.row(inter, gx, gy, &mut out[i * size..(i + 1) * size]);
    }
    Ok(())
}

/// Bytes after the `m × m` intermediate image that vector tap reads may touch.
const TAP_SLACK: usize = 4;

/// One output row's bilinear taps into an `m × m` intermediate image: positions in 16.16
/// fixed point, stepping by `(dx, dy)` per output pixel and clamped to `[0, hi]` with
/// `hi = ((m − 1) << 16) − 1`, so the integer part is at most `m − 2` on both axes and every
/// tap `(x0 + {0, 1}, y0 + {0, 1})` lies inside the image.
#[derive(Clone, Copy, Debug)]
struct Taps {
    m: usize,
    dx: i32,
    dy: i32,
    hi: i32,
}

impl Taps {
    /// Fills `out` from `inter` (`m * m + TAP_SLACK` bytes) starting at `(gx, gy)`.
    #[inline]
    fn row(&self, inter: &[u8], gx: i32, gy: i32, out: &mut [u8]) {
        debug_assert!(self.m >= 2 && inter.len() >= self.m * self.m + TAP_SLACK);
        #[cfg(all(target_arch = "x86_64", hlac_avx512))]
        if crate::kernel::avx2_supported() {
            // SAFETY: AVX2 was detected on this CPU just above.
            return unsafe { self.row_avx2(inter, gx, gy, out) };
        }
        self.row_scalar(inter, gx, gy, out);
    }

    /// The definition, one pixel at a time (positions advance with wrapping additions).
    #[inline]
    fn row_scalar(&self, inter: &[u8], mut gx: i32, mut gy: i32, out: &mut [u8]) {
        let m = self.m;
        for o in out {
            let (x, y) = (gx.clamp(0, self.hi), gy.clamp(0, self.hi));
            let (x0, y0) = ((x >> 16) as usize, (y >> 16) as usize);
            let (fx, fy) = (((x >> 8) & 0xff) as u32, ((y >> 8) & 0xff) as u32);
            let r0 = &inter[y0 * m + x0..y0 * m + x0 + 2];
            let r1 = &inter[(y0 + 1) * m + x0..(y0 + 1) * m + x0 + 2];
            let top = u32::from(r0[0]) * (256 - fx) + u32::from(r0[1]) * fx;
            let bottom = u32::from(r1[0]) * (256 - fx) + u32::from(r1[1]) * fx;
            *o = ((top * (256 - fy) + bottom * fy + 32_768) >> 16) as u8;
            gx = gx.wrapping_add(self.dx);
            gy = gy.wrapping_add(self.dy);
        }
    }

    /// Eight pixels at a time: the same integer arithmetic in 32-bit lanes, each tap pair
    /// fetched by one 32-bit gather (its low two bytes). Built where `std::arch` intrinsics
    /// are safe to call in `target_feature` code (the AVX-512 kernels' compilers, Rust 1.89+).
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    #[allow(clippy::incompatible_msrv)]
    #[target_feature(enable = "avx2")]
    fn row_avx2(&self, inter: &[u8], gx: i32, gy: i32, out: &mut [u8]) {
        use std::arch::x86_64::*;
        let n8 = out.len() - out.len() % 8;
        let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let (dx, dy) = (_mm256_set1_epi32(self.dx), _mm256_set1_epi32(self.dy));
        // Lane k starts at g + k·d (wrapping, as the scalar loop's repeated additions).
        let mut xs = _mm256_add_epi32(_mm256_set1_epi32(gx), _mm256_mullo_epi32(lanes, dx));
        let mut ys = _mm256_add_epi32(_mm256_set1_epi32(gy), _mm256_mullo_epi32(lanes, dy));
        let (dx8, dy8) = (
            _mm256_set1_epi32(self.dx.wrapping_mul(8)),
            _mm256_set1_epi32(self.dy.wrapping_mul(8)),
        );
        let (zero, hi) = (_mm256_setzero_si256(), _mm256_set1_epi32(self.hi));
        let m = _mm256_set1_epi32(self.m as i32);
        let (byte, full, half) = (
            _mm256_set1_epi32(0xff),
            _mm256_set1_epi32(256),
            _mm256_set1_epi32(32_768),
        );
        let base = inter.as_ptr() as *const i32;
        for chunk in out[..n8].chunks_exact_mut(8) {
            let x = _mm256_min_epi32(_mm256_max_epi32(xs, zero), hi);
            let y = _mm256_min_epi32(_mm256_max_epi32(ys, zero), hi);
            let (x0, y0) = (_mm256_srli_epi32::<16>(x), _mm256_srli_epi32::<16>(y));
            let fx = _mm256_and_si256(_mm256_srli_epi32::<8>(x), byte);
            let fy = _mm256_and_si256(_mm256_srli_epi32::<8>(y), byte);
            let at = _mm256_add_epi32(_mm256_mullo_epi32(y0, m), x0);
            // SAFETY: `at ≤ (m − 2)·m + m − 2` and `at + m ≤ m² − 2` (the clamp above), so
            // each four-byte read ends within the TAP_SLACK bytes after the image.
            let (g0, g1) = unsafe {
                (
                    _mm256_i32gather_epi32::<1>(base, at),
                    _mm256_i32gather_epi32::<1>(base, _mm256_add_epi32(at, m)),
                )
            };
            let wx = _mm256_sub_epi32(full, fx);
            let pair = |g: __m256i| {
                let a = _mm256_and_si256(g, byte);
                let b = _mm256_and_si256(_mm256_srli_epi32::<8>(g), byte);
                _mm256_add_epi32(_mm256_mullo_epi32(a, wx), _mm256_mullo_epi32(b, fx))
            };
            let (top, bottom) = (pair(g0), pair(g1));
            let r = _mm256_add_epi32(
                _mm256_add_epi32(
                    _mm256_mullo_epi32(top, _mm256_sub_epi32(full, fy)),
                    _mm256_mullo_epi32(bottom, fy),
                ),
                half,
            );
            let r = _mm256_srli_epi32::<16>(r);
            // Values are 0..=255: two saturating packs keep them, lane order 0..3 | 4..7.
            let p = _mm256_packus_epi16(_mm256_packus_epi32(r, r), zero);
            let lo = _mm_cvtsi128_si32(_mm256_castsi256_si128(p)) as u32;
            let hi4 = _mm_cvtsi128_si32(_mm256_extracti128_si256::<1>(p)) as u32;
            chunk[..4].copy_from_slice(&lo.to_le_bytes());
            chunk[4..].copy_from_slice(&hi4.to_le_bytes());
            xs = _mm256_add_epi32(xs, dx8);
            ys = _mm256_add_epi32(ys, dy8);
        }
        let k = n8 as i32;
        self.row_scalar(
            inter,
            gx.wrapping_add(self.dx.wrapping_mul(k)),
            gy.wrapping_add(self.dy.wrapping_mul(k)),
            &mut out[n8..],
        );
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Eq. (1) straight from the definition, with the fast code's float steps (integer block
    /// sum, times the reciprocal width, times the reciprocal row count, rounded to even).
    fn reduce_reference(
        frame: GrayView<'_>,
        region: SquareRegion,
        size: usize,
        max_rows: usize,
    ) -> Vec<u8> {
        let side = region.side;
        let block = |j: usize| {
            let a = (j * side / size).min(side - 1);
            let b = ((j + 1) * side / size).max(a + 1);
            (a, b - a)
        };
        let px = |x: i64, y: i64| {
            let x = x.clamp(0, frame.width() as i64 - 1) as usize;
            let y = y.clamp(0, frame.height() as i64 - 1) as usize;
            frame.row(y)[x]
        };
        let mut out = vec![0u8; size * size];
        for i in 0..size {
            let (ra, rn) = block(i);
            let used = rn.min(max_rows.max(1));
            let inv_rows = 1.0 / used as f32;
            for j in 0..size {
                let (ca, cn) = block(j);
                let mut sum = 0u32;
                for t in 0..used {
                    let k = if used == rn {
                        t
                    } else {
                        (2 * t + 1) * rn / (2 * used)
                    };
                    for l in 0..cn {
                        sum +=
                            u32::from(px(region.x + (ca + l) as i64, region.y + (ra + k) as i64));
                    }
                }
                let mean = sum as f32 * (1.0 / cn as f32) * inv_rows;
                out[i * size + j] = mean.clamp(0.0, 255.0).round_ties_even() as u8;
            }
        }
        out
    }

    /// Deterministic pseudo-random bytes (xorshift), shared by the crate's unit tests.
    pub(crate) fn noise(n: usize, seed: u64) -> Vec<u8> {
        let mut s = seed | 1;
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 24) as u8
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

        /// Every block-width path (equal tiling, mixed widths, wide blocks, blocks smaller
        /// than a pixel) and the survey's row subsets equal the definition.
        #[test]
        fn reduction_equals_the_definition(
            w in 1usize..90, h in 1usize..70, x in -40i64..60, y in -40i64..60,
            side in 1usize..160, size in 1usize..40, max_rows in prop_oneof![Just(usize::MAX), 1usize..4],
            seed: u64,
        ) {
            let img = noise(w * h, seed);
            let frame = GrayView::new(&img, w, h).unwrap();
            let region = SquareRegion { x, y, side };
            let mut out = vec![0u8; size * size];
            reduce_rows(frame, region, size, &mut out, &mut ReduceScratch::new(), max_rows).unwrap();
            prop_assert_eq!(out, reduce_reference(frame, region, size, max_rows));
        }

        /// The vector bilinear taps equal the scalar ones, clamping included.
        #[test]
        fn vector_taps_equal_scalar_taps(
            m in 2usize..80, len in 0usize..70, gx in -300_000i32..6_000_000,
            gy in -300_000i32..6_000_000, dx in -200_000i32..200_000, dy in -200_000i32..200_000,
            seed: u64,
        ) {
            let inter = noise(m * m + TAP_SLACK, seed);
            let taps = Taps { m, dx, dy, hi: (((m - 1) << 16) - 1) as i32 };
            let (mut fast, mut slow) = (vec![0u8; len], vec![0u8; len]);
            taps.row(&inter, gx, gy, &mut fast);
            taps.row_scalar(&inter, gx, gy, &mut slow);
            prop_assert_eq!(fast, slow);
        }
    }
}
