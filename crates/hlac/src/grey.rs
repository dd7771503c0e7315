//! Fast grey HLAC: `f = pixel / 255` in a zero-padded `f32` buffer, column sums with one
//! accumulator row per pattern (portable, vectorised by the compiler), or sixteen pixels
//! per AVX-512 register with fused multiply-adds.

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
    pub(crate) fn load(&mut self, img: &GrayView<'_>, pad: usize) {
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
pub(crate) fn avx512_fits(width: usize, cols: usize) -> bool {
    width % 16 == 0 && width == cols * 8
}

/// Dispatches to the chosen kernel (AVX-512 only where its geometry fits).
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
    #[cfg(target_arch = "x86_64")]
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
    let _ = kernel;
    portable(img, cols, cell_height, distance, normalise, scratch, out)
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::PaddedF32;
    use crate::masks::{MASKS, PATTERN_COUNT};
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
    /// 25 accumulators kept in registers over the cell's rows.
    #[target_feature(enable = "avx512f")]
    pub(super) fn cells8<const NORMALISE: bool>(
        img: &PaddedF32,
        cell_height: usize,
        distance: usize,
        out: &mut [f32],
    ) {
        let (w, h, s, pad) = (img.width, img.height, img.stride, img.pad);
        let d = distance as isize;
        let cols = w / 8;
        assert!(w % 16 == 0 && pad >= distance && s == w + 2 * pad);
        assert!(img.data.len() >= s * (h + 2 * pad));
        assert!(out.len() >= (h / cell_height) * cols * PATTERN_COUNT);
        let base_ptr = img.data.as_ptr();
        for cy in 0..h / cell_height {
            for x0 in (0..w).step_by(16) {
                let mut acc = [_mm512_setzero_ps(); PATTERN_COUNT + 3];
                for y in cy * cell_height..(cy + 1) * cell_height {
                    let centre = ((y + pad) * s + pad + x0) as isize;
                    // SAFETY: every offset is within ±d rows and ±d columns of a pixel of
                    // the image, and the buffer has `pad >= d` zero rows and columns on
                    // every side (asserted above), so 16 floats from there are in bounds.
                    let ld = |dy: i8, dx: i8| unsafe {
                        _mm512_loadu_ps(
                            base_ptr.offset(centre + d * (dy as isize * s as isize + dx as isize)),
                        )
                    };
                    let c = ld(0, 0);
                    let r2 = _mm512_mul_ps(c, c);
                    for (p, mask) in MASKS.iter().enumerate() {
                        acc[p] = match mask.len() {
                            0 if NORMALISE => _mm512_fmadd_ps(r2, c, acc[p]),
                            0 => _mm512_add_ps(c, acc[p]),
                            1 if NORMALISE => _mm512_fmadd_ps(r2, ld(mask[0].0, mask[0].1), acc[p]),
                            1 => _mm512_fmadd_ps(c, ld(mask[0].0, mask[0].1), acc[p]),
                            _ => {
                                let q = _mm512_mul_ps(c, ld(mask[0].0, mask[0].1));
                                _mm512_fmadd_ps(q, ld(mask[1].0, mask[1].1), acc[p])
                            }
                        };
                    }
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
