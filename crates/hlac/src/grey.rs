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
        // Low half + high half: [a.lo + a.hi | e.lo + e.hi] pairs a with a + 4.
        let half = |x: __m256, y: __m256| {
            _mm256_add_ps(
                _mm256_permute2f128_ps::<0x20>(x, y),
                _mm256_permute2f128_ps::<0x31>(x, y),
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

    /// A pixel's 3×3 neighbourhood at distance d, eight pixels (one cell row) per register.
    #[derive(Clone, Copy)]
    struct Nb {
        ul: __m256,
        uc: __m256,
        ur: __m256,
        ml: __m256,
        c: __m256,
        mr: __m256,
        dl: __m256,
        dc: __m256,
        dr: __m256,
    }

    /// Cells 8 pixels wide: one register per cell row. Each lane is one column of the
    /// portable kernel's accumulator row, fed the same products in the same order (no fused
    /// multiply-add), and the cell sum is [`super::sum8`]'s tree, so the output is
    /// bit-identical to the portable kernel's.
    ///
    /// The 25 accumulators and the nine neighbours do not fit the 16 registers, so the
    /// cell's rows are run three times, each time for the patterns sharing a first product
    /// `c · n1` (computed once per row, as the compiler does in the portable kernel): the
    /// accumulators stay in registers, only the cheap loads repeat.
    #[target_feature(enable = "avx2")]
    pub(super) fn cells8<const NORMALISE: bool>(
        img: &PaddedF32,
        cell_height: usize,
        distance: usize,
        out: &mut [f32],
    ) {
        let (w, h, s, pad) = (img.width, img.height, img.stride, img.pad);
        let d = distance;
        let cols = w / 8;
        assert!(w % 8 == 0 && pad >= distance && s == w + 2 * pad);
        assert!(img.data.len() >= s * (h + 2 * pad));
        assert!(out.len() >= (h / cell_height) * cols * PATTERN_COUNT);
        let data = img.data.as_ptr();
        // `centre` is the index of pixel (x, y) with x a multiple of 8 and y < h.
        let load = |centre: usize| -> Nb {
            // SAFETY: every load starts within d rows and d columns of pixel (x, y) and
            // reads 8 floats, ending at most d columns right of x + 7 < w; the buffer has
            // pad >= d zero rows and columns on every side (asserted above), so every read
            // is inside `img.data`.
            unsafe {
                let up = data.add(centre - d * s);
                let mid = data.add(centre);
                let down = data.add(centre + d * s);
                Nb {
                    ul: _mm256_loadu_ps(up.sub(d)),
                    uc: _mm256_loadu_ps(up),
                    ur: _mm256_loadu_ps(up.add(d)),
                    ml: _mm256_loadu_ps(mid.sub(d)),
                    c: _mm256_loadu_ps(mid),
                    mr: _mm256_loadu_ps(mid.add(d)),
                    dl: _mm256_loadu_ps(down.sub(d)),
                    dc: _mm256_loadu_ps(down),
                    dr: _mm256_loadu_ps(down.add(d)),
                }
            }
        };
        let add = |a: &mut __m256, v: __m256| *a = _mm256_add_ps(*a, v);
        let mul = _mm256_mul_ps;
        let zero = _mm256_setzero_ps();
        for cy in 0..h / cell_height {
            for cx in 0..cols {
                let first = (cy * cell_height + pad) * s + pad + cx * 8;
                let rows = (0..cell_height).map(|i| first + i * s);
                let mut acc = [zero; PATTERN_COUNT];
                // The portable kernel's expressions: r2 * c, r2 * n (or c, c * n), and
                // (c * n1) * n2, grouped by n1.
                // M1–M5 and the patterns through the pixel above (n1 = uc).
                let mut a = [zero; 10];
                for centre in rows.clone() {
                    let n = load(centre);
                    let c = n.c;
                    if NORMALISE {
                        let r2 = mul(c, c);
                        add(&mut a[0], mul(r2, c));
                        add(&mut a[1], mul(r2, n.mr));
                        add(&mut a[2], mul(r2, n.ur));
                        add(&mut a[3], mul(r2, n.uc));
                        add(&mut a[4], mul(r2, n.ul));
                    } else {
                        add(&mut a[0], c);
                        add(&mut a[1], mul(c, n.mr));
                        add(&mut a[2], mul(c, n.ur));
                        add(&mut a[3], mul(c, n.uc));
                        add(&mut a[4], mul(c, n.ul));
                    }
                    let cuc = mul(c, n.uc);
                    add(&mut a[5], mul(cuc, n.dc));
                    add(&mut a[6], mul(cuc, n.dl));
                    add(&mut a[7], mul(cuc, n.dr));
                    add(&mut a[8], mul(cuc, n.ml));
                    add(&mut a[9], mul(cuc, n.mr));
                }
                acc[..5].copy_from_slice(&a[..5]);
                [acc[7], acc[10], acc[15], acc[17], acc[23]] = [a[5], a[6], a[7], a[8], a[9]];
                // n1 = ul and n1 = ur.
                let mut a = [zero; 9];
                for centre in rows.clone() {
                    let n = load(centre);
                    let (cul, cur) = (mul(n.c, n.ul), mul(n.c, n.ur));
                    add(&mut a[0], mul(cul, n.dr));
                    add(&mut a[1], mul(cul, n.dc));
                    add(&mut a[2], mul(cul, n.mr));
                    add(&mut a[3], mul(cul, n.dl));
                    add(&mut a[4], mul(cul, n.ur));
                    add(&mut a[5], mul(cur, n.dl));
                    add(&mut a[6], mul(cur, n.ml));
                    add(&mut a[7], mul(cur, n.dc));
                    add(&mut a[8], mul(cur, n.dr));
                }
                [acc[8], acc[11], acc[16], acc[18], acc[24]] = [a[0], a[1], a[2], a[3], a[4]];
                [acc[6], acc[9], acc[14], acc[22]] = [a[5], a[6], a[7], a[8]];
                // n1 = ml, mr and dl.
                let mut a = [zero; 6];
                for centre in rows {
                    let n = load(centre);
                    let (cml, cmr, cdl) = (mul(n.c, n.ml), mul(n.c, n.mr), mul(n.c, n.dl));
                    add(&mut a[0], mul(cml, n.mr));
                    add(&mut a[1], mul(cml, n.dr));
                    add(&mut a[2], mul(cml, n.dc));
                    add(&mut a[3], mul(cmr, n.dl));
                    add(&mut a[4], mul(cmr, n.dc));
                    add(&mut a[5], mul(cdl, n.dr));
                }
                [acc[5], acc[12], acc[19], acc[13], acc[21], acc[20]] =
                    [a[0], a[1], a[2], a[3], a[4], a[5]];
                let cell = &mut out[(cy * cols + cx) * PATTERN_COUNT..][..PATTERN_COUNT];
                for g in 0..3 {
                    let group: &[__m256; 8] = (&acc[8 * g..8 * g + 8]).try_into().unwrap();
                    let sums = reduce8(group);
                    // SAFETY: eight floats into the eight-float slice of the cell.
                    unsafe { _mm256_storeu_ps(cell[8 * g..8 * g + 8].as_mut_ptr(), sums) };
                }
                cell[24] = reduce1(acc[24]);
            }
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
