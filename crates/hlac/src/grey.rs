//! Fast grey HLAC, exact: every product of up to three pixel values (0–255) is an integer
//! below 2²⁴ and every cell's sum an integer, so the portable kernel (`u32` products, column
//! sums, `u64` cell totals; vectorised by the compiler) and the AVX2 kernel (sixteen pixels
//! per register in 16-bit lanes, products summed in pairs by `vpmaddwd`) compute the same
//! integers, in any order, and end in the same two roundings (the sum to `f32`, then its
//! product with `1 / 255^k`): the same bits. The AVX-512 kernel keeps sixteen `f32` pixels
//! per register with fused multiply-adds.

use crate::masks::{MASKS, PATTERN_COUNT};
use crate::{GrayView, Kernel};

/// Zero-padded copy of a grey image as `u16` pixel values: pixel `(x, y)` at
/// `(y + pad) * stride + x + pad`. Rows are padded to a whole number of 16-pixel registers
/// (plus `pad` on each side), so the AVX2 kernel's last pair of cells can be read whole.
#[derive(Default, Debug)]
pub(crate) struct PaddedU16 {
    width: usize,
    height: usize,
    pad: usize,
    stride: usize,
    data: Vec<u16>,
}

impl PaddedU16 {
    /// Copies `img` in. The border stays zero: it is zeroed only when the geometry changes,
    /// and the interior is all that is ever written.
    fn load(&mut self, img: &GrayView<'_>, pad: usize) {
        self.load_body(img, pad)
    }

    /// The same copy compiled for AVX2 (sixteen pixels per instruction).
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    #[target_feature(enable = "avx2")]
    fn load_avx2(&mut self, img: &GrayView<'_>, pad: usize) {
        self.load_body(img, pad)
    }

    #[inline(always)]
    fn load_body(&mut self, img: &GrayView<'_>, pad: usize) {
        let (w, h) = (img.width(), img.height());
        if (w, h, pad) != (self.width, self.height, self.pad) || self.data.is_empty() {
            self.width = w;
            self.height = h;
            self.pad = pad;
            self.stride = w.div_ceil(16) * 16 + 2 * pad;
            self.data.clear();
            self.data.resize(self.stride * (h + 2 * pad), 0);
        }
        for y in 0..h {
            let dst = &mut self.data[(y + pad) * self.stride + pad..][..w];
            for (o, &v) in dst.iter_mut().zip(img.row(y)) {
                *o = u16::from(v);
            }
        }
    }
}

/// `1 / 255^k` for k = 1, 2, 3, rounded to `f32` (255³ is exact in `f64`).
const SCALES: [f32; 3] = [
    (1.0 / 255.0f64) as f32,
    (1.0 / 65_025.0f64) as f32,
    (1.0 / 16_581_375.0f64) as f32,
];

/// What a cell's integer sum of pattern `p` is multiplied by: `1 / 255^k` for its `k`
/// pixel values (three for every pattern when normalised).
fn scale(p: usize, normalise: bool) -> f32 {
    if normalise {
        SCALES[2]
    } else {
        SCALES[MASKS[p].len()]
    }
}

/// A cell's feature from its exact integer sum: rounded to `f32`, then scaled. The AVX2
/// kernel does the same in vector form (`vcvtdq2ps`, `vmulps`), so equal sums give equal
/// bits.
#[inline(always)]
fn feature(sum: u64, scale: f32) -> f32 {
    sum as f32 * scale
}

/// Scratch of the portable kernel: one accumulator row per pattern, the squares of the
/// reference row, and the current row of cells' totals. Products of two pixel values (at
/// most 65,025) are kept in `u16`, so the third value is a widening `u16 × u16 → u32`
/// multiply, which SSE2 and NEON have.
#[derive(Default, Debug)]
struct GreyScratch {
    colsum: Vec<u32>,
    r2: Vec<u16>,
    totals: Vec<u64>,
}

/// Rows a column sum takes before it is emptied into the totals: 256 products below 2²⁴
/// each stay below 2³².
const FLUSH_ROWS: usize = 256;

/// Portable kernel, any geometry: per image row, each pattern's products (`u32`, exact) are
/// added into a per-column accumulator row (vectorised over x); at the end of each row of
/// cells, or every [`FLUSH_ROWS`] rows, the columns are added into `u64` cell totals.
/// `out` is cell-major.
#[inline(always)]
fn portable_body(img: &PaddedU16, grid: Grid, scratch: &mut GreyScratch, out: &mut [f32]) {
    let Grid {
        cols,
        cell_height,
        distance,
        normalise,
    } = grid;
    let (w, h, s, pad) = (img.width, img.height, img.stride, img.pad);
    let cell_width = w / cols;
    let d = distance as isize;
    scratch.colsum.clear();
    scratch.colsum.resize(PATTERN_COUNT * w, 0);
    scratch.r2.resize(w, 0);
    scratch.totals.clear();
    scratch.totals.resize(cols * PATTERN_COUNT, 0);
    let scales: [f32; PATTERN_COUNT] = std::array::from_fn(|p| scale(p, normalise));
    let GreyScratch { colsum, r2, totals } = scratch;
    let mut rows_in = 0;
    for y in 0..h {
        let centre = (y + pad) * s + pad;
        let c = &img.data[centre..centre + w];
        let at = |dy: i8, dx: i8| -> &[u16] {
            let start = (centre as isize + d * (dy as isize * s as isize + dx as isize)) as usize;
            &img.data[start..start + w]
        };
        for (o, &v) in r2.iter_mut().zip(c) {
            *o = v * v;
        }
        for (p, mask) in MASKS.iter().enumerate() {
            let acc = &mut colsum[p * w..(p + 1) * w];
            match (mask.len(), normalise) {
                (0, true) => acc
                    .iter_mut()
                    .zip(c.iter().zip(r2.iter()))
                    .for_each(|(a, (&c, &r2))| *a += u32::from(r2) * u32::from(c)),
                (0, false) => acc.iter_mut().zip(c).for_each(|(a, &c)| *a += u32::from(c)),
                (1, true) => {
                    let n = at(mask[0].0, mask[0].1);
                    acc.iter_mut()
                        .zip(r2.iter().zip(n))
                        .for_each(|(a, (&r2, &n))| *a += u32::from(r2) * u32::from(n))
                }
                (1, false) => {
                    let n = at(mask[0].0, mask[0].1);
                    acc.iter_mut()
                        .zip(c.iter().zip(n))
                        .for_each(|(a, (&c, &n))| *a += u32::from(c * n))
                }
                _ => {
                    let n1 = at(mask[0].0, mask[0].1);
                    let n2 = at(mask[1].0, mask[1].1);
                    acc.iter_mut()
                        .zip(c.iter().zip(n1.iter().zip(n2)))
                        .for_each(|(a, (&c, (&n1, &n2)))| {
                            // c · n1 <= 65,025 fits a u16, as in the AVX2 kernel.
                            *a += u32::from(c * n1) * u32::from(n2)
                        })
                }
            }
        }
        rows_in += 1;
        let row_of_cells_done = (y + 1) % cell_height == 0;
        if row_of_cells_done || rows_in == FLUSH_ROWS {
            for (p, acc) in colsum.chunks_exact_mut(w).enumerate() {
                for (cx, seg) in acc.chunks_exact(cell_width).enumerate() {
                    totals[cx * PATTERN_COUNT + p] +=
                        seg.iter().map(|&v| u64::from(v)).sum::<u64>();
                }
                acc.fill(0);
            }
            rows_in = 0;
        }
        if row_of_cells_done {
            let first = (y / cell_height) * cols * PATTERN_COUNT;
            let row_out = &mut out[first..first + cols * PATTERN_COUNT];
            for (i, (o, t)) in row_out.iter_mut().zip(totals.iter_mut()).enumerate() {
                *o = feature(*t, scales[i % PATTERN_COUNT]);
                *t = 0;
            }
        }
    }
}

/// The portable kernel compiled for the baseline CPU.
fn portable(img: &PaddedU16, grid: Grid, scratch: &mut GreyScratch, out: &mut [f32]) {
    portable_body(img, grid, scratch, out)
}

/// The portable kernel compiled for AVX2: what the SIMD kernels hand the geometries they do
/// not take to (integers, so the same bits as [`portable`]).
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
#[target_feature(enable = "avx2")]
fn portable_avx2(img: &PaddedU16, grid: Grid, scratch: &mut GreyScratch, out: &mut [f32]) {
    portable_body(img, grid, scratch, out)
}

/// True when the AVX-512 grey kernel handles this geometry.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
fn avx512_fits(width: usize, cols: usize) -> bool {
    width % 16 == 0 && width == cols * 8
}

/// Tallest cell the AVX2 grey kernel takes: a cell's sum, 8 · height products below 255³,
/// must stay below 2³¹ in its 32-bit lanes.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
const AVX2_MAX_CELL_HEIGHT: usize = 16;

/// True when the AVX2 grey kernel handles this geometry: 8-pixel-wide cells (two to a
/// register) at most [`AVX2_MAX_CELL_HEIGHT`] rows high.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
fn avx2_fits(width: usize, cols: usize, cell_height: usize) -> bool {
    width == cols * 8 && cell_height <= AVX2_MAX_CELL_HEIGHT
}

/// How an image's grey features are laid out and computed.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Grid {
    pub(crate) cols: usize,
    pub(crate) cell_height: usize,
    pub(crate) distance: usize,
    pub(crate) normalise: bool,
}

/// The grey stage's buffers, reused between images, and its one dispatch.
#[derive(Default, Debug)]
pub(crate) struct Grey {
    padded: PaddedU16,
    scratch: GreyScratch,
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    padded_f32: PaddedF32,
}

impl Grey {
    /// The features of `img` into `out` with `kernel`: the AVX-512 kernel where it was
    /// chosen and fits; else, where the CPU has AVX2 (and the portable kernel was not
    /// chosen), the AVX2 kernel where it fits and the portable one compiled for AVX2 where
    /// it does not; else the portable kernel.
    pub(crate) fn features(
        &mut self,
        kernel: Kernel,
        img: &GrayView<'_>,
        grid: Grid,
        out: &mut [f32],
    ) {
        let Grid {
            cell_height,
            distance,
            normalise,
            ..
        } = grid;
        #[cfg(all(target_arch = "x86_64", hlac_avx512))]
        if kernel == Kernel::Avx512 && avx512_fits(img.width(), grid.cols) && kernel.is_supported()
        {
            // SAFETY: the CPU features were checked just above.
            unsafe {
                self.padded_f32.load_avx512(img, distance);
                if normalise {
                    avx512::cells8::<true>(&self.padded_f32, cell_height, distance, out)
                } else {
                    avx512::cells8::<false>(&self.padded_f32, cell_height, distance, out)
                }
            }
            return;
        }
        #[cfg(all(target_arch = "x86_64", hlac_avx512))]
        if kernel != Kernel::Portable && Kernel::Avx2.is_supported() {
            // SAFETY (every call): AVX2 was checked just above.
            unsafe {
                self.padded.load_avx2(img, distance);
                let padded = &self.padded;
                if !avx2_fits(padded.width, grid.cols, cell_height) {
                    portable_avx2(padded, grid, &mut self.scratch, out)
                } else if normalise {
                    avx2::cells8::<true>(padded, cell_height, distance, out)
                } else {
                    avx2::cells8::<false>(padded, cell_height, distance, out)
                }
            }
            return;
        }
        let _ = (kernel, cell_height, normalise);
        self.padded.load(img, distance);
        portable(&self.padded, grid, &mut self.scratch, out)
    }
}

/// Zero-padded `f32` copy of a grey image for the AVX-512 kernel: pixel `(x, y)` at
/// `(y + pad) * stride + x + pad`, scaled to [0, 1].
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
#[derive(Default, Debug)]
pub(crate) struct PaddedF32 {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) pad: usize,
    pub(crate) stride: usize,
    pub(crate) data: Vec<f32>,
}

#[cfg(all(target_arch = "x86_64", hlac_avx512))]
impl PaddedF32 {
    /// Copies `img` in, scaled to [0, 1]; the border stays zero (as [`PaddedU16::load`]).
    /// The caller has checked AVX-512.
    #[target_feature(enable = "avx512f,avx512bw")]
    pub(crate) fn load_avx512(&mut self, img: &GrayView<'_>, pad: usize) {
        let (w, h) = (img.width(), img.height());
        if (w, h, pad) != (self.width, self.height, self.pad) || self.data.is_empty() {
            self.width = w;
            self.height = h;
            self.pad = pad;
            self.stride = w + 2 * pad;
            self.data.clear();
            self.data.resize(self.stride * (h + 2 * pad), 0.0);
        }
        const SCALE: f32 = 1.0 / 255.0;
        for y in 0..h {
            let dst = &mut self.data[(y + pad) * self.stride + pad..][..w];
            for (o, &v) in dst.iter_mut().zip(img.row(y)) {
                *o = f32::from(v) * SCALE;
            }
        }
    }
}

// Written with intrinsics called as safe functions inside `#[target_feature]` functions,
// which needs a newer compiler than the crate's rust-version; `hlac_avx512` (Rust ≥ 1.89)
// marks one.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
#[allow(clippy::incompatible_msrv)]
mod avx2 {
    use super::PaddedU16;
    use crate::masks::{MASKS, PATTERN_COUNT};
    use std::arch::x86_64::*;
    use std::mem::MaybeUninit;

    /// One row of a pixel's 3×3 neighbourhood at distance d: columns x - d, x and x + d,
    /// sixteen pixels (two cell rows) per register as 16-bit lanes.
    #[derive(Clone, Copy)]
    struct Row {
        l: __m256i,
        c: __m256i,
        r: __m256i,
    }

    /// Cells of one strip whose accumulators are kept before they are summed.
    const BLOCK: usize = 8;

    /// The accumulators of a block of cell pairs, written by the five passes before they
    /// are read. Each holds `i32` sums of pixel pairs: lanes 0–3 the left cell, 4–7 the
    /// right one.
    type Acc = [[MaybeUninit<__m256i>; PATTERN_COUNT]; BLOCK];

    /// The five passes over a strip, each a group of patterns whose accumulators fit the
    /// sixteen registers with the rows it reads, and the output slots of its accumulators.
    /// A: orders 0 and 1. UC, UL, UR: second order through the pixel above, above left and
    /// above right (first product `c · n1`). M: the rest (`n1` = left, right, below left).
    const PASS_A: u8 = 0;
    const PASS_UC: u8 = 1;
    const PASS_UL: u8 = 2;
    const PASS_UR: u8 = 3;
    const PASS_M: u8 = 4;
    const SLOTS: [&[usize]; 5] = [
        &[0, 1, 2, 3, 4],
        &[7, 10, 15, 17, 23],
        &[8, 11, 16, 18, 24],
        &[6, 9, 14, 22],
        &[5, 12, 19, 13, 21, 20],
    ];

    /// The passes write every accumulator of a cell, so none is read unwritten.
    const _: () = {
        let mut seen = [false; PATTERN_COUNT];
        let mut p = 0;
        while p < SLOTS.len() {
            let mut i = 0;
            while i < SLOTS[p].len() {
                assert!(!seen[SLOTS[p][i]]);
                seen[SLOTS[p][i]] = true;
                i += 1;
            }
            p += 1;
        }
        let mut slot = 0;
        while slot < PATTERN_COUNT {
            assert!(seen[slot]);
            slot += 1;
        }
    };

    /// The 3×3 offsets `(dy, dx)` as indices `3 · (dy + 1) + (dx + 1)`.
    const UL: usize = 0;
    const UC: usize = 1;
    const UR: usize = 2;
    const ML: usize = 3;
    const C: usize = 4;
    const MR: usize = 5;
    const DL: usize = 6;
    const DC: usize = 7;
    const DR: usize = 8;

    /// Per slot, the pixel `step` multiplies the biased first product by (the second
    /// operand of its `vpmaddwd`), whose window sum corrects the bias.
    const SECOND: [usize; PATTERN_COUNT] = [
        C, MR, UR, UC, UL, // pass A: c³ and c² · n
        MR, DL, DC, DR, ML, DL, DC, DR, DL, DC, DR, MR, ML, DL, DC, DR, DC, DR, MR, UR,
    ];

    /// Each slot's second operand is one of its pattern's pixels (M1's: the centre).
    const _: () = {
        let mut slot = 0;
        while slot < PATTERN_COUNT {
            let (dy, dx) = ((SECOND[slot] / 3) as i8 - 1, (SECOND[slot] % 3) as i8 - 1);
            let mask = MASKS[slot];
            let mut found = mask.is_empty() && SECOND[slot] == C;
            let mut i = 0;
            while i < mask.len() {
                found |= mask[i].0 == dy && mask[i].1 == dx;
                i += 1;
            }
            assert!(found);
            slot += 1;
        }
    };

    /// `a = v` for a cell's first row, else `a += v` (exact integers: the same either way).
    #[inline(always)]
    fn put<const FIRST: bool>(a: &mut __m256i, v: __m256i) {
        // SAFETY: only called from `avx2` functions (the callers' target feature).
        *a = if FIRST {
            v
        } else {
            unsafe { _mm256_add_epi32(*a, v) }
        };
    }

    /// `a[i] += Σ pairs of p · n[i]` (`vpmaddwd`; assigned on a cell's first row).
    #[inline(always)]
    fn times<const FIRST: bool, const N: usize>(a: &mut [__m256i], p: __m256i, n: [__m256i; N]) {
        for (a, n) in a.iter_mut().zip(n) {
            // SAFETY: only called from `avx2` functions (the callers' target feature).
            put::<FIRST>(a, unsafe { _mm256_madd_epi16(p, n) });
        }
    }

    /// `x · y - 32768` as `i16`: the product of two pixels (at most 65,025) needs all 16
    /// bits, and `vpmaddwd` reads signed lanes, so it is biased by 2¹⁵ (flipping the top
    /// bit) and the bias times the window sum of the second operand is added back after
    /// the passes.
    #[inline(always)]
    fn biased(x: __m256i, y: __m256i) -> __m256i {
        // SAFETY: only called from `avx2` functions (the callers' target feature).
        unsafe { _mm256_xor_si256(_mm256_mullo_epi16(x, y), _mm256_set1_epi16(i16::MIN)) }
    }

    /// One reference row of pass `P`: the products `c² · c`, `c² · n` (or `c · n`) and
    /// `(c · n1) · n2`, summed in pairs of pixels into the accumulators.
    #[inline(always)]
    fn step<const P: u8, const NORMALISE: bool, const FIRST: bool>(
        a: &mut [__m256i; 6],
        u: Row,
        m: Row,
        d: Row,
    ) {
        let c = m.c;
        match P {
            PASS_A => {
                if NORMALISE {
                    let w = biased(c, c);
                    times::<FIRST, 5>(&mut a[..5], w, [c, m.r, u.r, u.c, u.l]);
                } else {
                    // M1 is the window sum itself, set after the passes.
                    times::<FIRST, 4>(&mut a[1..5], c, [m.r, u.r, u.c, u.l]);
                }
            }
            PASS_UC => times::<FIRST, 5>(a, biased(c, u.c), [d.c, d.l, d.r, m.l, m.r]),
            PASS_UL => times::<FIRST, 5>(a, biased(c, u.l), [d.r, d.c, m.r, d.l, u.r]),
            PASS_UR => times::<FIRST, 4>(a, biased(c, u.r), [d.l, m.l, d.c, d.r]),
            _ => {
                times::<FIRST, 3>(&mut a[..3], biased(c, m.l), [m.r, d.r, d.c]);
                times::<FIRST, 2>(&mut a[3..5], biased(c, m.r), [d.l, d.c]);
                times::<FIRST, 1>(&mut a[5..], biased(c, d.l), [d.r]);
            }
        }
    }

    /// The padded image seen from one strip (sixteen columns from `x0`) at distance `d`.
    struct Strip {
        data: *const u16,
        stride: usize,
        /// Index of pixel (x0, 0).
        origin: usize,
        d: usize,
    }

    impl Strip {
        /// Sixteen pixels of row `y` (`-d <= y <= h - 1 + d`) from column `x0 + dx`
        /// (`-d <= dx <= d`).
        #[inline(always)]
        fn at(&self, y: isize, dx: isize) -> __m256i {
            let at = self.origin as isize + y * self.stride as isize + dx;
            // SAFETY: `cells8` asserts pad >= d on every side and rows of whole 16-pixel
            // registers, so rows -d..h + d and columns x0 - d..x0 + 16 + d are inside the
            // buffer; the callers stay in those rows and columns.
            unsafe { _mm256_loadu_si256(self.data.offset(at) as *const __m256i) }
        }

        /// Row `y` at columns x0 - d, x0 and x0 + d.
        #[inline(always)]
        fn row(&self, y: isize) -> Row {
            let d = self.d as isize;
            Row {
                l: self.at(y, -d),
                c: self.at(y, 0),
                r: self.at(y, d),
            }
        }
    }

    /// Pass `P` over the strip's cells `cy0..cy0 + n` (`n <= BLOCK`), rows of `ch` (or
    /// `FIXED` when it is not 0, so the compiler unrolls them), into `acc`.
    ///
    /// With `CARRY` (distance 1), each row is loaded once: the row below the reference
    /// becomes the next reference, which becomes the row above; only what the pass reads
    /// stays in registers. Otherwise the three rows are loaded for every reference row.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn pass<const P: u8, const NORMALISE: bool, const CARRY: bool, const FIXED: usize>(
        strip: &Strip,
        cy0: usize,
        n: usize,
        ch: usize,
        acc: &mut Acc,
    ) {
        // SAFETY: only called from `avx2` functions (the callers' target feature).
        let zero = unsafe { _mm256_setzero_si256() };
        let ch = if FIXED > 0 { FIXED } else { ch };
        let d = strip.d as isize;
        let rows = |y: isize, u: Row, m: Row| -> (Row, Row, Row) {
            if CARRY {
                (u, m, strip.row(y + 1))
            } else {
                (strip.row(y - d), strip.row(y), strip.row(y + d))
            }
        };
        let y0 = (cy0 * ch) as isize;
        let (mut u, mut m) = if CARRY {
            (strip.row(y0 - 1), strip.row(y0))
        } else {
            // Not read: every row comes from `rows`.
            let z = Row {
                l: zero,
                c: zero,
                r: zero,
            };
            (z, z)
        };
        for (k, cell) in acc.iter_mut().enumerate().take(n) {
            let mut a = [zero; 6];
            let y = y0 + (k * ch) as isize;
            let (ru, rm, rd) = rows(y, u, m);
            step::<P, NORMALISE, true>(&mut a, ru, rm, rd);
            (u, m) = (rm, rd);
            for i in 1..ch as isize {
                let (ru, rm, rd) = rows(y + i, u, m);
                step::<P, NORMALISE, false>(&mut a, ru, rm, rd);
                (u, m) = (rm, rd);
            }
            for (&slot, &v) in SLOTS[P as usize].iter().zip(&a) {
                cell[slot] = MaybeUninit::new(v);
            }
        }
    }

    /// The window sums of the nine neighbours over the cell pair at rows `y0..y0 + ch`, as
    /// `i32` sums of pixel pairs (the accumulators' lanes): entry `3 · (dy + 1) + (dx + 1)`
    /// sums the pixels at `(x + d·dx, y + d·dy)`. A column's sum is at most 16 · 255, so
    /// the 16-bit lanes add (and subtract, wrapping) exactly.
    ///
    /// Plain loops, no closures: a closure handed to an iterator adapter was not inlined
    /// into the kernel, and its intrinsics became calls.
    #[inline(always)]
    fn window_sums<const FIXED: usize>(strip: &Strip, y0: isize, ch: usize) -> Windows {
        let d = strip.d as isize;
        let ch = if FIXED > 0 { FIXED } else { ch } as isize;
        // SAFETY: only called from `avx2` functions (the callers' target feature); the rows
        // read are y0 - d..y0 + ch + d, inside `Strip::at`'s range.
        unsafe {
            let ones = _mm256_set1_epi16(1);
            let mut out = [_mm256_setzero_si256(); 9];
            for (dxi, dx) in [-d, 0, d].into_iter().enumerate() {
                let mut windows = [_mm256_setzero_si256(); 3];
                if d <= ch {
                    let mut centre = _mm256_setzero_si256();
                    for y in y0..y0 + ch {
                        centre = _mm256_add_epi16(centre, strip.at(y, dx));
                    }
                    // The window d rows up: + the d rows above, - the cell's last d rows;
                    // the window d rows down likewise.
                    let (mut up, mut down) = (centre, centre);
                    for i in 1..=d {
                        let above =
                            _mm256_sub_epi16(strip.at(y0 - i, dx), strip.at(y0 + ch - i, dx));
                        up = _mm256_add_epi16(up, above);
                        let below = _mm256_sub_epi16(
                            strip.at(y0 + ch + i - 1, dx),
                            strip.at(y0 + i - 1, dx),
                        );
                        down = _mm256_add_epi16(down, below);
                    }
                    windows = [up, centre, down];
                } else {
                    for (dyi, w) in windows.iter_mut().enumerate() {
                        let from = y0 + (dyi as isize - 1) * d;
                        for y in from..from + ch {
                            *w = _mm256_add_epi16(*w, strip.at(y, dx));
                        }
                    }
                }
                for (dyi, &w) in windows.iter().enumerate() {
                    out[3 * dyi + dxi] = _mm256_madd_epi16(w, ones);
                }
            }
            let centre = out[C];
            for w in out.iter_mut() {
                *w = _mm256_slli_epi32::<15>(*w);
            }
            Windows {
                biased: out,
                centre,
            }
        }
    }

    /// The nine window sums of a cell pair ([`window_sums`]).
    struct Windows {
        /// Each times 2¹⁵: what the bias took from the products with that neighbour.
        biased: [__m256i; 9],
        /// The centre's window sum itself (M1 unnormalised).
        centre: __m256i,
    }

    /// Lane sums of four accumulators: lanes 0–3 the left cell's four sums, 4–7 the right
    /// cell's (exact integers, so the order of the adds does not matter).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce4(a: __m256i, b: __m256i, c: __m256i, d: __m256i) -> __m256i {
        let ab = _mm256_add_epi32(_mm256_unpacklo_epi32(a, b), _mm256_unpackhi_epi32(a, b));
        let cd = _mm256_add_epi32(_mm256_unpacklo_epi32(c, d), _mm256_unpackhi_epi32(c, d));
        _mm256_add_epi32(_mm256_unpacklo_epi64(ab, cd), _mm256_unpackhi_epi64(ab, cd))
    }

    /// A cell pair's accumulators after the passes, with what turns them into features.
    struct Cell<'a> {
        a: &'a [__m256i; PATTERN_COUNT],
        /// The window sums of [`window_sums`].
        win: &'a Windows,
        /// Each group's four scales, for both cells.
        scale4: &'a [__m256; 7],
    }

    impl Cell<'_> {
        /// Pattern `p`'s exact sums (pairs of pixels, both cells): the biased products plus
        /// 2¹⁵ times the window sum of their second operand. Unnormalised, M1 is the
        /// centre's window sum and M2–M5 had no bias; past M25, zero.
        #[inline(always)]
        fn sum<const NORMALISE: bool>(&self, p: usize) -> __m256i {
            // SAFETY: only called from `avx2` functions (the callers' target feature).
            unsafe {
                match p {
                    PATTERN_COUNT.. => _mm256_setzero_si256(),
                    0 if !NORMALISE => self.win.centre,
                    1..=4 if !NORMALISE => self.a[p],
                    _ => _mm256_add_epi32(self.a[p], self.win.biased[SECOND[p]]),
                }
            }
        }

        /// Patterns `4·G..4·G + 4` (the last group, M25 alone): summed over each cell,
        /// scaled, and stored into the left cell's 25 features and the right cell's.
        #[inline(always)]
        fn group<const NORMALISE: bool, const G: usize>(
            &self,
            left: &mut [f32],
            right: Option<&mut [f32]>,
        ) {
            let q = 4 * G;
            // SAFETY: only called from `avx2` functions; each store writes four floats of
            // a cell's 25 (the last group, one), inside the slices.
            unsafe {
                let r = reduce4(
                    self.sum::<NORMALISE>(q),
                    self.sum::<NORMALISE>(q + 1),
                    self.sum::<NORMALISE>(q + 2),
                    self.sum::<NORMALISE>(q + 3),
                );
                let f = _mm256_mul_ps(_mm256_cvtepi32_ps(r), self.scale4[G]);
                let (lo, hi) = (_mm256_castps256_ps128(f), _mm256_extractf128_ps::<1>(f));
                if q + 4 <= PATTERN_COUNT {
                    _mm_storeu_ps(left[q..q + 4].as_mut_ptr(), lo);
                    if let Some(right) = right {
                        _mm_storeu_ps(right[q..q + 4].as_mut_ptr(), hi);
                    }
                } else {
                    left[q] = _mm_cvtss_f32(lo);
                    if let Some(right) = right {
                        right[q] = _mm_cvtss_f32(hi);
                    }
                }
            }
        }
    }

    /// The five passes, the bias corrections and the cell sums for every cell of the image.
    #[inline(always)]
    fn cells<const NORMALISE: bool, const CARRY: bool, const FIXED: usize>(
        img: &PaddedU16,
        cell_height: usize,
        distance: usize,
        out: &mut [f32],
    ) {
        let (w, s, pad) = (img.width, img.stride, img.pad);
        let cols = w / 8;
        let cells_y = img.height / cell_height;
        let scales: [f32; PATTERN_COUNT] = std::array::from_fn(|p| super::scale(p, NORMALISE));
        // SAFETY (every block below): `cells` runs inside `cells8` (AVX2).
        let scale4: [__m256; 7] = std::array::from_fn(|g| {
            let at = |i: usize| scales.get(4 * g + i).copied().unwrap_or(0.0);
            unsafe { _mm256_setr_ps(at(0), at(1), at(2), at(3), at(0), at(1), at(2), at(3)) }
        });
        let mut acc: Acc = [[MaybeUninit::uninit(); PATTERN_COUNT]; BLOCK];
        for pair in 0..cols.div_ceil(2) {
            let strip = Strip {
                data: img.data.as_ptr(),
                stride: s,
                origin: pad * s + pad + pair * 16,
                d: distance,
            };
            let right = 2 * pair + 1 < cols;
            let mut cy0 = 0;
            while cy0 < cells_y {
                let n = (cells_y - cy0).min(BLOCK);
                pass::<PASS_A, NORMALISE, CARRY, FIXED>(&strip, cy0, n, cell_height, &mut acc);
                pass::<PASS_UC, NORMALISE, CARRY, FIXED>(&strip, cy0, n, cell_height, &mut acc);
                pass::<PASS_UL, NORMALISE, CARRY, FIXED>(&strip, cy0, n, cell_height, &mut acc);
                pass::<PASS_UR, NORMALISE, CARRY, FIXED>(&strip, cy0, n, cell_height, &mut acc);
                pass::<PASS_M, NORMALISE, CARRY, FIXED>(&strip, cy0, n, cell_height, &mut acc);
                for (k, a) in acc.iter().enumerate().take(n) {
                    // SAFETY: the five passes just wrote every slot of cells 0..n (the
                    // `SLOTS` check above), and `MaybeUninit<T>` has `T`'s layout.
                    let a = unsafe { &*(a as *const _ as *const [__m256i; PATTERN_COUNT]) };
                    let cy = cy0 + k;
                    let win =
                        window_sums::<FIXED>(&strip, (cy * cell_height) as isize, cell_height);
                    let left = (cy * cols + 2 * pair) * PATTERN_COUNT;
                    let (l, r) = out[left..].split_at_mut(PATTERN_COUNT);
                    let mut r = if right {
                        Some(&mut r[..PATTERN_COUNT])
                    } else {
                        None
                    };
                    let cell = Cell {
                        a,
                        win: &win,
                        scale4: &scale4,
                    };
                    cell.group::<NORMALISE, 0>(l, r.as_deref_mut());
                    cell.group::<NORMALISE, 1>(l, r.as_deref_mut());
                    cell.group::<NORMALISE, 2>(l, r.as_deref_mut());
                    cell.group::<NORMALISE, 3>(l, r.as_deref_mut());
                    cell.group::<NORMALISE, 4>(l, r.as_deref_mut());
                    cell.group::<NORMALISE, 5>(l, r.as_deref_mut());
                    cell.group::<NORMALISE, 6>(l, r);
                }
                cy0 += n;
            }
        }
    }

    /// Cells 8 pixels wide, two per register: sixteen pixels as 16-bit lanes, the products
    /// of three pixels summed in pairs by `vpmaddwd` into 32-bit lanes, all exact, so the
    /// output is bit-identical to the portable kernel's (see the module's documentation).
    ///
    /// The image is run as strips of sixteen columns, top to bottom. The 25 accumulators
    /// and the nine neighbours do not fit the 16 registers, so each strip is run five
    /// times, once per group of patterns. The multiplies bound the kernel, half as many
    /// as in `f32` (sixteen pixels each): at distance 1 a row is loaded once per pass and
    /// carried, and the usual cell height (8) is unrolled so the carried rows need no moves.
    #[target_feature(enable = "avx2")]
    pub(super) fn cells8<const NORMALISE: bool>(
        img: &PaddedU16,
        cell_height: usize,
        distance: usize,
        out: &mut [f32],
    ) {
        let (w, h, s, pad) = (img.width, img.height, img.stride, img.pad);
        assert!(w % 8 == 0 && distance >= 1);
        assert!((1..=super::AVX2_MAX_CELL_HEIGHT).contains(&cell_height));
        assert!(pad >= distance && s >= w.div_ceil(16) * 16 + 2 * pad);
        assert!(img.data.len() >= s * (h + 2 * pad));
        assert!(out.len() >= (h / cell_height) * (w / 8) * PATTERN_COUNT);
        match (distance, cell_height) {
            (1, 8) => cells::<NORMALISE, true, 8>(img, cell_height, distance, out),
            (1, _) => cells::<NORMALISE, true, 0>(img, cell_height, distance, out),
            _ => cells::<NORMALISE, false, 0>(img, cell_height, distance, out),
        }
    }
}

// AVX-512 intrinsics are stable since Rust 1.89; build.rs sets `hlac_avx512` only there.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
#[allow(clippy::incompatible_msrv)]
mod avx512 {
    use super::PaddedF32;
    use crate::masks::PATTERN_COUNT;
    use std::arch::x86_64::*;

    /// Sums the lanes of four accumulators (lanes 0–7 one cell, 8–15 the next): returns a
    /// register whose 128-bit lane 0 holds the four sums of the left cell, lane 2 those of
    /// the right cell.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn reduce4(w0: __m512, w1: __m512, w2: __m512, w3: __m512) -> __m512 {
        let t01 = _mm512_add_ps(
            _mm512_shuffle_ps::<0x88>(w0, w1),
            _mm512_shuffle_ps::<0xDD>(w0, w1),
        );
        let t23 = _mm512_add_ps(
            _mm512_shuffle_ps::<0x88>(w2, w3),
            _mm512_shuffle_ps::<0xDD>(w2, w3),
        );
        let u = _mm512_add_ps(
            _mm512_shuffle_ps::<0x88>(t01, t23),
            _mm512_shuffle_ps::<0xDD>(t01, t23),
        );
        // 128-bit lane 0 += lane 1, lane 2 += lane 3.
        _mm512_add_ps(u, _mm512_shuffle_f32x4::<0b11_11_01_01>(u, u))
    }

    /// Cells 8 pixels wide, width a multiple of 16: 16 pixels (two cells) per register,
    /// 25 accumulators kept in registers over the cell's rows. The patterns are written out
    /// from `MASKS` (the tests compare this kernel with the reference on random images).
    #[target_feature(enable = "avx512f")]
    pub(super) fn cells8<const NORMALISE: bool>(
        img: &PaddedF32,
        cell_height: usize,
        distance: usize,
        out: &mut [f32],
    ) {
        let (w, h, s, pad) = (img.width, img.height, img.stride, img.pad);
        let d = distance;
        let cols = w / 8;
        assert!(w % 16 == 0 && pad >= distance && s == w + 2 * pad);
        assert!(img.data.len() >= s * (h + 2 * pad));
        assert!(out.len() >= (h / cell_height) * cols * PATTERN_COUNT);
        let data = img.data.as_ptr();
        for cy in 0..h / cell_height {
            for x0 in (0..w).step_by(16) {
                let mut acc = [_mm512_setzero_ps(); PATTERN_COUNT + 3];
                for y in cy * cell_height..(cy + 1) * cell_height {
                    let centre = (y + pad) * s + pad + x0;
                    // SAFETY: every load starts within d rows and d columns of pixel
                    // (x0, y) and reads 16 floats, ending at most d columns right of
                    // x0 + 15 < w; the buffer has pad >= d zero rows and columns on every
                    // side (asserted above), so every read is inside `img.data`.
                    let (nul, nuc, nur, nml, c, nmr, ndl, ndc, ndr) = unsafe {
                        let up = data.add(centre - d * s);
                        let mid = data.add(centre);
                        let down = data.add(centre + d * s);
                        (
                            _mm512_loadu_ps(up.sub(d)),
                            _mm512_loadu_ps(up),
                            _mm512_loadu_ps(up.add(d)),
                            _mm512_loadu_ps(mid.sub(d)),
                            _mm512_loadu_ps(mid),
                            _mm512_loadu_ps(mid.add(d)),
                            _mm512_loadu_ps(down.sub(d)),
                            _mm512_loadu_ps(down),
                            _mm512_loadu_ps(down.add(d)),
                        )
                    };
                    let r2 = _mm512_mul_ps(c, c);
                    // First-order weight: f(r)² normalised, f(r) plain.
                    let w1 = if NORMALISE { r2 } else { c };
                    acc[0] = if NORMALISE {
                        _mm512_fmadd_ps(r2, c, acc[0])
                    } else {
                        _mm512_add_ps(c, acc[0])
                    };
                    acc[1] = _mm512_fmadd_ps(w1, nmr, acc[1]);
                    acc[2] = _mm512_fmadd_ps(w1, nur, acc[2]);
                    acc[3] = _mm512_fmadd_ps(w1, nuc, acc[3]);
                    acc[4] = _mm512_fmadd_ps(w1, nul, acc[4]);
                    acc[5] = _mm512_fmadd_ps(_mm512_mul_ps(c, nml), nmr, acc[5]);
                    acc[6] = _mm512_fmadd_ps(_mm512_mul_ps(c, nur), ndl, acc[6]);
                    acc[7] = _mm512_fmadd_ps(_mm512_mul_ps(c, nuc), ndc, acc[7]);
                    acc[8] = _mm512_fmadd_ps(_mm512_mul_ps(c, nul), ndr, acc[8]);
                    acc[9] = _mm512_fmadd_ps(_mm512_mul_ps(c, nur), nml, acc[9]);
                    acc[10] = _mm512_fmadd_ps(_mm512_mul_ps(c, nuc), ndl, acc[10]);
                    acc[11] = _mm512_fmadd_ps(_mm512_mul_ps(c, nul), ndc, acc[11]);
                    acc[12] = _mm512_fmadd_ps(_mm512_mul_ps(c, nml), ndr, acc[12]);
                    acc[13] = _mm512_fmadd_ps(_mm512_mul_ps(c, nmr), ndl, acc[13]);
                    acc[14] = _mm512_fmadd_ps(_mm512_mul_ps(c, nur), ndc, acc[14]);
                    acc[15] = _mm512_fmadd_ps(_mm512_mul_ps(c, nuc), ndr, acc[15]);
                    acc[16] = _mm512_fmadd_ps(_mm512_mul_ps(c, nul), nmr, acc[16]);
                    acc[17] = _mm512_fmadd_ps(_mm512_mul_ps(c, nuc), nml, acc[17]);
                    acc[18] = _mm512_fmadd_ps(_mm512_mul_ps(c, nul), ndl, acc[18]);
                    acc[19] = _mm512_fmadd_ps(_mm512_mul_ps(c, nml), ndc, acc[19]);
                    acc[20] = _mm512_fmadd_ps(_mm512_mul_ps(c, ndl), ndr, acc[20]);
                    acc[21] = _mm512_fmadd_ps(_mm512_mul_ps(c, nmr), ndc, acc[21]);
                    acc[22] = _mm512_fmadd_ps(_mm512_mul_ps(c, nur), ndr, acc[22]);
                    acc[23] = _mm512_fmadd_ps(_mm512_mul_ps(c, nuc), nmr, acc[23]);
                    acc[24] = _mm512_fmadd_ps(_mm512_mul_ps(c, nul), nur, acc[24]);
                }
                let left = (cy * cols + x0 / 8) * PATTERN_COUNT;
                let right = left + PATTERN_COUNT;
                let mut g = 0;
                while g < PATTERN_COUNT {
                    let r = reduce4(acc[g], acc[g + 1], acc[g + 2], acc[g + 3]);
                    let (lo, hi) = (
                        _mm512_extractf32x4_ps::<0>(r),
                        _mm512_extractf32x4_ps::<2>(r),
                    );
                    let mut a = [0f32; 4];
                    let mut b = [0f32; 4];
                    // SAFETY: four floats into four-float arrays.
                    unsafe {
                        _mm_storeu_ps(a.as_mut_ptr(), lo);
                        _mm_storeu_ps(b.as_mut_ptr(), hi);
                    }
                    let n = (PATTERN_COUNT - g).min(4);
                    out[left + g..left + g + n].copy_from_slice(&a[..n]);
                    out[right + g..right + g + n].copy_from_slice(&b[..n]);
                    g += 4;
                }
            }
        }
    }
}
