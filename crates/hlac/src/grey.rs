//! Fast grey HLAC: `f = pixel / 255` in a zero-padded `f32` buffer, column sums with one
//! accumulator row per pattern (portable, vectorised by the compiler); or one cell row of
//! eight pixels per AVX2 register, the same operations in the same order (bit-identical);
//! or sixteen pixels per AVX-512 register with fused multiply-adds.

use crate::masks::{MASKS, PATTERN_COUNT};
use crate::{GrayView, Kernel};

/// Zero-padded `f32` copy of a grey image: pixel `(x, y)` at `(y + pad) * stride + x + pad`.
#[derive(Default, Debug)]
pub(crate) struct PaddedF32 {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) pad: usize,
    pub(crate) stride: usize,
    pub(crate) data: Vec<f32>,
}

impl PaddedF32 {
    /// Copies `img` in, scaled to [0, 1]. The border stays zero: it is zeroed only when the
    /// geometry changes, and the interior is all that is ever written.
    pub(crate) fn load(&mut self, img: &GrayView<'_>, pad: usize, kernel: Kernel) {
        #[cfg(all(target_arch = "x86_64", hlac_avx512))]
        if kernel == Kernel::Avx512 && kernel.is_supported() {
            // SAFETY: the CPU features were checked just above.
            return unsafe { self.load_avx512(img, pad) };
        }
        #[cfg(all(target_arch = "x86_64", hlac_avx512))]
        if kernel == Kernel::Avx2 && kernel.is_supported() {
            // SAFETY: AVX2 was checked just above.
            return unsafe { self.load_avx2(img, pad) };
        }
        let _ = kernel;
        self.load_body(img, pad)
    }

    /// The same conversion compiled for AVX2 (eight pixels per instruction; the same
    /// multiply, so the same bits).
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    #[target_feature(enable = "avx2")]
    fn load_avx2(&mut self, img: &GrayView<'_>, pad: usize) {
        self.load_body(img, pad)
    }

    /// The same conversion compiled for AVX-512 (sixteen pixels per instruction).
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    #[target_feature(enable = "avx512f,avx512bw")]
    fn load_avx512(&mut self, img: &GrayView<'_>, pad: usize) {
        self.load_body(img, pad)
    }

    #[inline(always)]
    fn load_body(&mut self, img: &GrayView<'_>, pad: usize) {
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

/// Scratch of the portable kernel: one accumulator row per pattern, and row products.
#[derive(Default, Debug)]
pub(crate) struct GreyScratch {
    colsum: Vec<f32>,
    r2: Vec<f32>,
}

/// Portable kernel, any geometry: per image row, each pattern's products are added into a
/// per-column accumulator row (vectorised over x); at the end of each row of cells the
/// columns are summed per cell with eight partial sums. `out` is cell-major.
#[inline(always)]
fn portable_body(
    img: &PaddedF32,
    cols: usize,
    cell_height: usize,
    distance: usize,
    normalise: bool,
    scratch: &mut GreyScratch,
    out: &mut [f32],
) {
    let (w, h, s, pad) = (img.width, img.height, img.stride, img.pad);
    let cell_width = w / cols;
    let d = distance as isize;
    scratch.colsum.clear();
    scratch.colsum.resize(PATTERN_COUNT * w, 0.0);
    scratch.r2.resize(w, 0.0);
    let GreyScratch { colsum, r2 } = scratch;
    for y in 0..h {
        let centre = (y + pad) * s + pad;
        let c = &img.data[centre..centre + w];
        let at = |dy: i8, dx: i8| -> &[f32] {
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
                    .for_each(|(a, (&c, &r2))| *a += r2 * c),
                (0, false) => acc.iter_mut().zip(c).for_each(|(a, &c)| *a += c),
                (1, true) => {
                    let n = at(mask[0].0, mask[0].1);
                    acc.iter_mut()
                        .zip(r2.iter().zip(n))
                        .for_each(|(a, (&r2, &n))| *a += r2 * n)
                }
                (1, false) => {
                    let n = at(mask[0].0, mask[0].1);
                    acc.iter_mut()
                        .zip(c.iter().zip(n))
                        .for_each(|(a, (&c, &n))| *a += c * n)
                }
                _ => {
                    let n1 = at(mask[0].0, mask[0].1);
                    let n2 = at(mask[1].0, mask[1].1);
                    acc.iter_mut()
                        .zip(c.iter().zip(n1.iter().zip(n2)))
                        .for_each(|(a, (&c, (&n1, &n2)))| *a += c * n1 * n2)
                }
            }
        }
        if (y + 1) % cell_height == 0 {
            let cell_row = y / cell_height;
            for p in 0..PATTERN_COUNT {
                let acc = &mut colsum[p * w..(p + 1) * w];
                for (cx, seg) in acc.chunks_exact(cell_width).enumerate() {
                    out[(cell_row * cols + cx) * PATTERN_COUNT + p] = sum8(seg);
                }
                acc.fill(0.0);
            }
        }
    }
}

/// Sum with eight partial sums (vectorisable; a fixed order, so deterministic).
#[inline(always)]
fn sum8(v: &[f32]) -> f32 {
    let mut part = [0f32; 8];
    let mut chunks = v.chunks_exact(8);
    for c in chunks.by_ref() {
        for (p, &x) in part.iter_mut().zip(c) {
            *p += x;
        }
    }
    let tail: f32 = chunks.remainder().iter().sum();
    ((part[0] + part[4]) + (part[1] + part[5])) + ((part[2] + part[6]) + (part[3] + part[7])) + tail
}

/// The portable kernel compiled for the baseline CPU.
pub(crate) fn portable(
    img: &PaddedF32,
    cols: usize,
    cell_height: usize,
    distance: usize,
    normalise: bool,
    scratch: &mut GreyScratch,
    out: &mut [f32],
) {
    portable_body(img, cols, cell_height, distance, normalise, scratch, out)
}

/// True when the AVX-512 grey kernel handles this geometry.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
pub(crate) fn avx512_fits(width: usize, cols: usize) -> bool {
    width % 16 == 0 && width == cols * 8
}

/// True when the AVX2 grey kernel handles this geometry: 8-pixel-wide cells, one register
/// per cell row.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
pub(crate) fn avx2_fits(width: usize, cols: usize) -> bool {
    width == cols * 8
}

/// Dispatches to the chosen kernel (AVX2 and AVX-512 only where their geometry fits).
#[allow(clippy::too_many_arguments)]
pub(crate) fn grey_with(
    kernel: Kernel,
    img: &PaddedF32,
    cols: usize,
    cell_height: usize,
    distance: usize,
    normalise: bool,
    scratch: &mut GreyScratch,
    out: &mut [f32],
) {
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    if kernel == Kernel::Avx512 && avx512_fits(img.width, cols) && kernel.is_supported() {
        // SAFETY: the CPU features were checked just above.
        unsafe {
            if normalise {
                avx512::cells8::<true>(img, cell_height, distance, out)
            } else {
                avx512::cells8::<false>(img, cell_height, distance, out)
            }
        }
        return;
    }
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    if kernel == Kernel::Avx2 && avx2_fits(img.width, cols) && kernel.is_supported() {
        // SAFETY: AVX2 was checked just above.
        unsafe {
            if normalise {
                avx2::cells8::<true>(img, cell_height, distance, out)
            } else {
                avx2::cells8::<false>(img, cell_height, distance, out)
            }
        }
        return;
    }
    let _ = kernel;
    portable(img, cols, cell_height, distance, normalise, scratch, out)
}

// Written with intrinsics called as safe functions inside `#[target_feature]` functions,
// which needs a newer compiler than the crate's rust-version; `hlac_avx512` (Rust ≥ 1.89)
// marks one.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
#[allow(clippy::incompatible_msrv)]
mod avx2 {
    use super::PaddedF32;
    use crate::masks::PATTERN_COUNT;
    use std::arch::x86_64::*;
    use std::mem::MaybeUninit;

    /// Lane sum of one accumulator in [`super::sum8`]'s order:
    /// `((p0 + p4) + (p1 + p5)) + ((p2 + p6) + (p3 + p7))`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce1(a: __m256) -> f32 {
        let q = _mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps::<1>(a));
        let h = _mm_hadd_ps(q, q);
        _mm_cvtss_f32(_mm_hadd_ps(h, h))
    }

    /// Lane sums of eight accumulators, each in [`reduce1`]'s order, as one register
    /// (lane j = accumulator j).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce8(a: &[__m256; 8]) -> __m256 {
        // Pairs p with p + 4: [x.lo | y.hi] + [x.hi | y.lo] = [x.lo + x.hi | y.lo + y.hi]
        // (`y.hi + y.lo` is `y.lo + y.hi` to the bit). One lane-crossing permute and a
        // blend, where two permutes were: the lane sums are a sixth of the kernel.
        let half = |x: __m256, y: __m256| {
            _mm256_add_ps(
                _mm256_blend_ps::<0xF0>(x, y),
                _mm256_permute2f128_ps::<0x21>(x, y),
            )
        };
        let (t04, t15, t26, t37) = (
            half(a[0], a[4]),
            half(a[1], a[5]),
            half(a[2], a[6]),
            half(a[3], a[7]),
        );
        // Pairwise sums twice: (p0 + p4) + (p1 + p5), then that + ((p2 + p6) + (p3 + p7)).
        _mm256_hadd_ps(_mm256_hadd_ps(t04, t15), _mm256_hadd_ps(t26, t37))
    }

    /// One row of a pixel's 3×3 neighbourhood at distance d: columns x - d, x and x + d,
    /// eight pixels (one cell row) per register.
    #[derive(Clone, Copy)]
    struct Row {
        l: __m256,
        c: __m256,
        r: __m256,
    }

    /// Cells of one strip whose accumulators are kept before their lanes are summed.
    const BLOCK: usize = 8;

    /// The accumulators of a block of cells, written by the five passes before the lane
    /// sums read them. Left uninitialised: zeroing them (6.4 KB) cost 2 % of the kernel.
    type Acc = [[MaybeUninit<__m256>; PATTERN_COUNT]; BLOCK];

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

    /// The passes write every accumulator of a cell, so the lane sums read none unwritten.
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

    /// `a += v`, or `a = v` for a cell's first row: the portable kernel adds that row's
    /// product to 0.0, and products of pixels in [0, 1] are never negative, so `0.0 + v`
    /// is `v` exactly.
    #[inline(always)]
    fn put<const FIRST: bool>(a: &mut __m256, v: __m256) {
        // SAFETY: only called from `avx2` functions (the callers' target feature).
        *a = if FIRST {
            v
        } else {
            unsafe { _mm256_add_ps(*a, v) }
        };
    }

    /// `a[i] += p · n[i]` (assigned on a cell's first row, as [`put`]).
    #[inline(always)]
    fn times<const FIRST: bool, const N: usize>(a: &mut [__m256], p: __m256, n: [__m256; N]) {
        for (a, n) in a.iter_mut().zip(n) {
            // SAFETY: only called from `avx2` functions (the callers' target feature).
            put::<FIRST>(a, unsafe { _mm256_mul_ps(p, n) });
        }
    }

    /// One reference row of pass `P`: the portable kernel's products, `r2 · c`, `r2 · n`
    /// (or `c`, `c · n`) and `(c · n1) · n2`, added in its order.
    #[inline(always)]
    fn step<const P: u8, const NORMALISE: bool, const FIRST: bool>(
        a: &mut [__m256; 6],
        u: Row,
        m: Row,
        d: Row,
    ) {
        // SAFETY: only called from `avx2` functions (the callers' target feature).
        let mul = |x: __m256, y: __m256| unsafe { _mm256_mul_ps(x, y) };
        let c = m.c;
        match P {
            PASS_A => {
                let w = if NORMALISE { mul(c, c) } else { c };
                put::<FIRST>(&mut a[0], if NORMALISE { mul(w, c) } else { c });
                times::<FIRST, 4>(&mut a[1..], w, [m.r, u.r, u.c, u.l]);
            }
            PASS_UC => times::<FIRST, 5>(a, mul(c, u.c), [d.c, d.l, d.r, m.l, m.r]),
            PASS_UL => times::<FIRST, 5>(a, mul(c, u.l), [d.r, d.c, m.r, d.l, u.r]),
            PASS_UR => times::<FIRST, 4>(a, mul(c, u.r), [d.l, m.l, d.c, d.r]),
            _ => {
                times::<FIRST, 3>(&mut a[..3], mul(c, m.l), [m.r, d.r, d.c]);
                times::<FIRST, 2>(&mut a[3..5], mul(c, m.r), [d.l, d.c]);
                times::<FIRST, 1>(&mut a[5..], mul(c, d.l), [d.r]);
            }
        }
    }

    /// The padded image seen from one strip (eight columns from `x0`) at distance `d`.
    struct Strip {
        data: *const f32,
        stride: usize,
        /// Index of pixel (x0, 0).
        origin: usize,
        d: usize,
    }

    impl Strip {
        /// Row `y` (`-d <= y <= h - 1 + d`) at columns x0 - d, x0 and x0 + d.
        #[inline(always)]
        fn row(&self, y: isize) -> Row {
            let at = (self.origin as isize + y * self.stride as isize) as usize;
            // SAFETY: `cells8` asserts pad >= d on every side of the w×h image and
            // x0 + 8 <= w, so rows -d..h + d and columns x0 - d..x0 + 8 + d are inside
            // the buffer; the callers stay in those rows.
            unsafe {
                let p = self.data.add(at);
                Row {
                    l: _mm256_loadu_ps(p.sub(self.d)),
                    c: _mm256_loadu_ps(p),
                    r: _mm256_loadu_ps(p.add(self.d)),
                }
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
        let zero = unsafe { _mm256_setzero_ps() };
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

    /// The five passes and the lane sums for every cell of the image.
    #[inline(always)]
    fn cells<const NORMALISE: bool, const CARRY: bool, const FIXED: usize>(
        img: &PaddedF32,
        cell_height: usize,
        distance: usize,
        out: &mut [f32],
    ) {
        let (w, s, pad) = (img.width, img.stride, img.pad);
        let cols = w / 8;
        let cells_y = img.height / cell_height;
        let mut acc: Acc = [[MaybeUninit::uninit(); PATTERN_COUNT]; BLOCK];
        for cx in 0..cols {
            let strip = Strip {
                data: img.data.as_ptr(),
                stride: s,
                origin: pad * s + pad + cx * 8,
                d: distance,
            };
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
                    let a = unsafe { &*(a as *const _ as *const [__m256; PATTERN_COUNT]) };
                    let cell = &mut out[((cy0 + k) * cols + cx) * PATTERN_COUNT..][..PATTERN_COUNT];
                    for g in 0..3 {
                        let group: &[__m256; 8] = (&a[8 * g..8 * g + 8]).try_into().unwrap();
                        // SAFETY: `cells` runs inside `cells8` (AVX2); eight floats into
                        // the eight-float slice of the cell.
                        unsafe {
                            let sums = reduce8(group);
                            _mm256_storeu_ps(cell[8 * g..8 * g + 8].as_mut_ptr(), sums)
                        };
                    }
                    // SAFETY: as above.
                    cell[24] = unsafe { reduce1(a[24]) };
                }
                cy0 += n;
            }
        }
    }

    /// Cells 8 pixels wide: one register per cell row. Each lane is one column of the
    /// portable kernel's accumulator row, fed the same products in the same order (no fused
    /// multiply-add), and the cell sum is [`super::sum8`]'s tree, so the output is
    /// bit-identical to the portable kernel's.
    ///
    /// The image is run as strips of eight columns, top to bottom. The 25 accumulators and
    /// the nine neighbours do not fit the 16 registers, so each strip is run five times,
    /// once per group of patterns. The multiplies bound the kernel, so the loads and moves
    /// around them are what is kept down: at distance 1 a row is loaded once per pass and
    /// carried, and the usual cell height (8) is unrolled so the carried rows need no moves.
    #[target_feature(enable = "avx2")]
    pub(super) fn cells8<const NORMALISE: bool>(
        img: &PaddedF32,
        cell_height: usize,
        distance: usize,
        out: &mut [f32],
    ) {
        let (w, h, s, pad) = (img.width, img.height, img.stride, img.pad);
        assert!(w % 8 == 0 && cell_height >= 1 && distance >= 1);
        assert!(pad >= distance && s == w + 2 * pad);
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
