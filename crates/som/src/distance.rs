//! Squared Euclidean distance (the paper's eq. 4), the kernel every search and the training
//! spend their time in.
//!
//! On x86-64 with AVX-512F (compilers from Rust 1.89) or AVX2 and FMA, probed once at run
//! time, an explicit SIMD kernel is used; elsewhere a portable one. All of them add in one
//! order that depends only on the vector length (fused multiply-adds into 64 partial sums,
//! then a fixed tree), so a distance, and so a trained map or a search answer, is
//! bit-identical whatever the thread count and whichever kernel the CPU picks; the tests hold
//! every kernel the CPU can run to the portable one, bit for bit. The byte-row kernels
//! ([`squared_euclidean_bytes_bounded`]) sum exactly in integers.

use std::sync::OnceLock;

type Kernel = fn(&[f32], &[f32], f32) -> f32;

/// Elements summed between two checks of the early-abandon bound.
const BLOCK: usize = 256;

fn kernel() -> Kernel {
    static KERNEL: OnceLock<Kernel> = OnceLock::new();
    *KERNEL.get_or_init(|| {
        #[cfg(all(target_arch = "x86_64", som_avx512))]
        {
            if copycat_base::CpuFeatures::get().avx512f {
                return avx512_entry::<f32>;
            }
        }
        #[cfg(target_arch = "x86_64")]
        {
            if copycat_base::CpuFeatures::get().avx2_fma() {
                return avx2_entry::<f32>;
            }
        }
        squared_euclidean_bounded_portable
    })
}

type KernelU8 = fn(&[f32], &[u8], f32) -> f32;

fn kernel_u8() -> KernelU8 {
    static KERNEL: OnceLock<KernelU8> = OnceLock::new();
    *KERNEL.get_or_init(|| {
        #[cfg(all(target_arch = "x86_64", som_avx512))]
        {
            if copycat_base::CpuFeatures::get().avx512f {
                return avx512_entry::<u8>;
            }
        }
        #[cfg(target_arch = "x86_64")]
        {
            if copycat_base::CpuFeatures::get().avx2_fma() {
                return avx2_entry::<u8>;
            }
        }
        squared_euclidean_u8_portable
    })
}

/// Squared Euclidean distance between `a` and a row of byte values (exactly converted to
/// `f32`), with early abandon as in [`squared_euclidean_bounded`]. Reads a quarter of the bytes
/// of the `f32` row: for features that are small integer counts (binary-contour HLAC) this
/// storage is lossless.
#[inline]
pub fn squared_euclidean_u8_bounded(a: &[f32], b: &[u8], bound: f32) -> f32 {
    kernel_u8()(a, b, bound)
}

/// The portable reference of [`squared_euclidean_u8_bounded`].
pub fn squared_euclidean_u8_portable(a: &[f32], b: &[u8], bound: f32) -> f32 {
    bounded_portable(a, b, bound)
}

// One summation order for every kernel, so a database or a search answer is bit-identical on
// every CPU, not only for every thread count. Per block of `BLOCK` elements: 64 partial sums
// (the AVX-512 kernel's four 16-lane registers; eight registers in the AVX2 kernel), element
// `i` into partial `i mod 64` by fused multiply-add while 64 remain, then 16 at a time into
// partials 0–15; the registers added pairwise, `(r0 + r1) + (r2 + r3)`, then halved 16 → 8 →
// 4 → 2 → 1; then the last < 16 elements one by one (unfused), and the block's sum added to
// the running total before the early-abandon check.

/// Partial sums per block (see above).
const PARTIALS: usize = 64;
/// Width of the tail step that still goes into partial sums.
const STEP: usize = 16;

/// Row element types: `f32` itself, or bytes converted exactly.
trait RowElem: Copy {
    fn widen(self) -> f32;
    /// Eight elements at `p` as floats.
    ///
    /// # Safety
    /// `p..p + 8` must be readable; only call from code compiled with AVX2.
    #[cfg(target_arch = "x86_64")]
    unsafe fn load8(p: *const Self) -> std::arch::x86_64::__m256;
    /// Sixteen elements at `p` as floats.
    ///
    /// # Safety
    /// `p..p + 16` must be readable; only call from code compiled with AVX-512F.
    #[cfg(all(target_arch = "x86_64", som_avx512))]
    unsafe fn load16(p: *const Self) -> std::arch::x86_64::__m512;
}

impl RowElem for f32 {
    #[inline(always)]
    fn widen(self) -> f32 {
        self
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn load8(p: *const f32) -> std::arch::x86_64::__m256 {
        // SAFETY: the caller guarantees 8 readable floats and AVX2.
        unsafe { std::arch::x86_64::_mm256_loadu_ps(p) }
    }
    #[cfg(all(target_arch = "x86_64", som_avx512))]
    #[allow(clippy::incompatible_msrv)]
    #[inline(always)]
    unsafe fn load16(p: *const f32) -> std::arch::x86_64::__m512 {
        // SAFETY: the caller guarantees 16 readable floats and AVX-512F.
        unsafe { std::arch::x86_64::_mm512_loadu_ps(p) }
    }
}

impl RowElem for u8 {
    #[inline(always)]
    fn widen(self) -> f32 {
        f32::from(self)
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn load8(p: *const u8) -> std::arch::x86_64::__m256 {
        use std::arch::x86_64::*;
        // SAFETY: the caller guarantees 8 readable bytes and AVX2.
        unsafe { _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(p as *const __m128i))) }
    }
    #[cfg(all(target_arch = "x86_64", som_avx512))]
    #[allow(clippy::incompatible_msrv)]
    #[inline(always)]
    unsafe fn load16(p: *const u8) -> std::arch::x86_64::__m512 {
        use std::arch::x86_64::*;
        // SAFETY: the caller guarantees 16 readable bytes and AVX-512F.
        unsafe { _mm512_cvtepi32_ps(_mm512_cvtepu8_epi32(_mm_loadu_si128(p as *const __m128i))) }
    }
}

/// The portable kernel: the summation order above, written out. `mul_add` rounds once, as the
/// SIMD kernels' FMA does; on a CPU without FMA it is a library call (slow, but exact).
fn bounded_portable<T: RowElem>(a: &[f32], b: &[T], bound: f32) -> f32 {
    let n = a.len().min(b.len());
    let mut total = 0.0f32;
    let mut start = 0;
    while start < n {
        let end = (start + BLOCK).min(n);
        let (ca, cb) = (&a[start..end], &b[start..end]);
        let mut acc = [0.0f32; PARTIALS];
        let mut i = 0;
        while i + PARTIALS <= ca.len() {
            for (l, p) in acc.iter_mut().enumerate() {
                let d = ca[i + l] - cb[i + l].widen();
                *p = d.mul_add(d, *p);
            }
            i += PARTIALS;
        }
        while i + STEP <= ca.len() {
            for (l, p) in acc[..STEP].iter_mut().enumerate() {
                let d = ca[i + l] - cb[i + l].widen();
                *p = d.mul_add(d, *p);
            }
            i += STEP;
        }
        let r: [f32; STEP] = std::array::from_fn(|j| {
            (acc[j] + acc[STEP + j]) + (acc[2 * STEP + j] + acc[3 * STEP + j])
        });
        let h: [f32; 8] = std::array::from_fn(|j| r[j] + r[8 + j]);
        let q: [f32; 4] = std::array::from_fn(|j| h[j] + h[4 + j]);
        let mut s = (q[0] + q[2]) + (q[1] + q[3]);
        for (x, y) in ca[i..].iter().zip(&cb[i..]) {
            let d = x - y.widen();
            s += d * d;
        }
        total += s;
        if total > bound {
            return total;
        }
        start = end;
    }
    total
}

/// 8 lanes → 1 in the order above (4 + 4, then lanes 0 + 2 and 1 + 3, then those two).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn reduce8(v: std::arch::x86_64::__m256) -> f32 {
    use std::arch::x86_64::*;
    // SAFETY: only inlined into functions compiled with AVX2.
    unsafe {
        let s4 = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
        let s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
        _mm_cvtss_f32(_mm_add_ss(s2, _mm_shuffle_ps(s2, s2, 1)))
    }
}

/// The AVX2 body: each 16-lane partial register of the order above is a pair of 8-lane
/// registers (`l*` lanes 0–7, `h*` lanes 8–15). Inlined into the `target_feature` wrappers.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn bounded_avx2<T: RowElem>(a: &[f32], b: &[T], bound: f32) -> f32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut total = 0.0f32;
    let mut start = 0;
    // SAFETY: every vector load reads 8 elements at offsets `i..i + 8 <= end <= n`, inside
    // both slices; the wrappers run only where AVX2 and FMA were detected.
    unsafe {
        let d8 = |i: usize| _mm256_sub_ps(_mm256_loadu_ps(pa.add(i)), T::load8(pb.add(i)));
        while start < n {
            let end = (start + BLOCK).min(n);
            let z = _mm256_setzero_ps();
            let (mut l0, mut l1, mut l2, mut l3) = (z, z, z, z);
            let (mut h0, mut h1, mut h2, mut h3) = (z, z, z, z);
            let mut i = start;
            while i + PARTIALS <= end {
                let (a0, b0) = (d8(i), d8(i + 8));
                let (a1, b1) = (d8(i + 16), d8(i + 24));
                let (a2, b2) = (d8(i + 32), d8(i + 40));
                let (a3, b3) = (d8(i + 48), d8(i + 56));
                l0 = _mm256_fmadd_ps(a0, a0, l0);
                h0 = _mm256_fmadd_ps(b0, b0, h0);
                l1 = _mm256_fmadd_ps(a1, a1, l1);
                h1 = _mm256_fmadd_ps(b1, b1, h1);
                l2 = _mm256_fmadd_ps(a2, a2, l2);
                h2 = _mm256_fmadd_ps(b2, b2, h2);
                l3 = _mm256_fmadd_ps(a3, a3, l3);
                h3 = _mm256_fmadd_ps(b3, b3, h3);
                i += PARTIALS;
            }
            while i + STEP <= end {
                let (a0, b0) = (d8(i), d8(i + 8));
                l0 = _mm256_fmadd_ps(a0, a0, l0);
                h0 = _mm256_fmadd_ps(b0, b0, h0);
                i += STEP;
            }
            let lo = _mm256_add_ps(_mm256_add_ps(l0, l1), _mm256_add_ps(l2, l3));
            let hi = _mm256_add_ps(_mm256_add_ps(h0, h1), _mm256_add_ps(h2, h3));
            let mut s = reduce8(_mm256_add_ps(lo, hi));
            while i < end {
                let d = *pa.add(i) - (*pb.add(i)).widen();
                s += d * d;
                i += 1;
            }
            total += s;
            if total > bound {
                return total;
            }
            start = end;
        }
    }
    total
}

/// The AVX-512 body: the order above with one register per 16 partial sums.
// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
#[inline(always)]
unsafe fn bounded_avx512<T: RowElem>(a: &[f32], b: &[T], bound: f32) -> f32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut total = 0.0f32;
    let mut start = 0;
    // SAFETY: every vector load reads 16 elements at offsets `i..i + 16 <= end <= n`, inside
    // both slices; the wrappers run only where AVX-512F was detected.
    unsafe {
        let d16 = |i: usize| _mm512_sub_ps(_mm512_loadu_ps(pa.add(i)), T::load16(pb.add(i)));
        while start < n {
            let end = (start + BLOCK).min(n);
            let z = _mm512_setzero_ps();
            let (mut r0, mut r1, mut r2, mut r3) = (z, z, z, z);
            let mut i = start;
            while i + PARTIALS <= end {
                let (d0, d1, d2, d3) = (d16(i), d16(i + 16), d16(i + 32), d16(i + 48));
                r0 = _mm512_fmadd_ps(d0, d0, r0);
                r1 = _mm512_fmadd_ps(d1, d1, r1);
                r2 = _mm512_fmadd_ps(d2, d2, r2);
                r3 = _mm512_fmadd_ps(d3, d3, r3);
                i += PARTIALS;
            }
            while i + STEP <= end {
                let d0 = d16(i);
                r0 = _mm512_fmadd_ps(d0, d0, r0);
                i += STEP;
            }
            let r = _mm512_add_ps(_mm512_add_ps(r0, r1), _mm512_add_ps(r2, r3));
            // Lanes 0–7 + lanes 8–15 (spelt out rather than `_mm512_reduce_add_ps`, whose
            // order is the library's to choose).
            let lo = _mm512_castps512_ps256(r);
            let hi = _mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(r)));
            let mut s = reduce8(_mm256_add_ps(lo, hi));
            while i < end {
                let d = *pa.add(i) - (*pb.add(i)).widen();
                s += d * d;
                i += 1;
            }
            total += s;
            if total > bound {
                return total;
            }
            start = end;
        }
    }
    total
}

/// An AVX2 kernel for either row type (a plain `fn`, so it can be a [`Kernel`]/[`KernelU8`]).
#[cfg(target_arch = "x86_64")]
fn avx2_entry<T: RowElem>(a: &[f32], b: &[T], bound: f32) -> f32 {
    // SAFETY: only selected after `CpuFeatures` confirmed AVX2 and FMA.
    unsafe { avx2_kernel(a, b, bound) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn avx2_kernel<T: RowElem>(a: &[f32], b: &[T], bound: f32) -> f32 {
    // SAFETY: this function is compiled with the features the body needs.
    unsafe { bounded_avx2(a, b, bound) }
}

/// An AVX-512 kernel for either row type.
// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
fn avx512_entry<T: RowElem>(a: &[f32], b: &[T], bound: f32) -> f32 {
    // SAFETY: only selected after `CpuFeatures` confirmed AVX-512F.
    unsafe { avx512_kernel(a, b, bound) }
}

#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
#[target_feature(enable = "avx512f")]
unsafe fn avx512_kernel<T: RowElem>(a: &[f32], b: &[T], bound: f32) -> f32 {
    // SAFETY: this function is compiled with the features the body needs.
    unsafe { bounded_avx512(a, b, bound) }
}

type KernelBytes = fn(&[u8], &[u8], f32) -> f32;

/// Bytes summed between two checks of the early-abandon bound by the byte kernels (the sum is
/// exact in integers, so the block size changes only how early a row is abandoned).
#[cfg(target_arch = "x86_64")]
const BYTE_BLOCK: usize = 512;

fn kernel_bytes() -> KernelBytes {
    static KERNEL: OnceLock<KernelBytes> = OnceLock::new();
    *KERNEL.get_or_init(|| {
        #[cfg(all(target_arch = "x86_64", som_avx512))]
        {
            if copycat_base::CpuFeatures::get().avx512bw {
                if copycat_base::CpuFeatures::get().avx512vnni {
                    return avx512_vnni_bytes_entry;
                }
                return avx512_bytes_entry;
            }
        }
        #[cfg(target_arch = "x86_64")]
        {
            if copycat_base::CpuFeatures::get().avx2 {
                return avx2_bytes_entry;
            }
        }
        squared_euclidean_bytes_portable
    })
}

/// Squared Euclidean distance between two byte rows, computed exactly in integers and returned
/// as the nearest `f32`; early abandon as in [`squared_euclidean_bounded`]. Every kernel gives
/// the same result. For queries that are themselves integer counts (a camera frame's HLAC
/// features), the fastest path.
///
/// The SIMD kernels take a short path for bytes below 128 (binary HLAC counts on 8×8 cells
/// are at most 64): the difference then fits a signed byte and its square is summed by the
/// byte multiply-add instructions, 64 bytes per step. A block holding any byte of 128 or more
/// is summed again by the general (widening) path, so the result is exact for every input.
#[inline]
pub fn squared_euclidean_bytes_bounded(a: &[u8], b: &[u8], bound: f32) -> f32 {
    kernel_bytes()(a, b, bound)
}

/// The exact squared Euclidean distances from `q` to each row of `rows` (`q.len()` bytes
/// each, row after row), one per row into `out` (`rows.len() / q.len()` of them): each what
/// [`squared_euclidean_bytes_bounded`] returns without a bound. One call for a block of rows,
/// so that a search scanning a class reads its rows in one loop (the query's loads shared,
/// no call and dispatch per row). Panics unless the lengths match.
pub fn squared_euclidean_bytes_rows(q: &[u8], rows: &[u8], out: &mut [f32]) {
    let dim = q.len();
    assert!(
        dim > 0 && rows.len() == dim * out.len(),
        "{} bytes of rows for {} rows of {dim}",
        rows.len(),
        out.len()
    );
    #[cfg(target_arch = "x86_64")]
    if copycat_base::CpuFeatures::get().avx2 {
        // SAFETY: AVX2 was just confirmed; the lengths were checked above.
        unsafe { bytes_rows_avx2(q, rows, out) };
        return;
    }
    let k = kernel_bytes();
    for (o, row) in out.iter_mut().zip(rows.chunks_exact(dim)) {
        *o = k(q, row, f32::INFINITY);
    }
}

/// [`squared_euclidean_bytes_rows`] with AVX2: the single-row kernel on each row, without
/// a bound (so each row's distance is the same integer), inlined into one loop.
///
/// # Safety
/// The CPU must have AVX2, and `rows.len() == q.len() * out.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn bytes_rows_avx2(q: &[u8], rows: &[u8], out: &mut [f32]) {
    for (o, row) in out.iter_mut().zip(rows.chunks_exact(q.len())) {
        // SAFETY: AVX2 (this function's feature).
        *o = unsafe { squared_euclidean_bytes_avx2(q, row, f32::INFINITY) };
    }
}

/// The portable reference of [`squared_euclidean_bytes_bounded`].
pub fn squared_euclidean_bytes_portable(a: &[u8], b: &[u8], bound: f32) -> f32 {
    let n = a.len().min(b.len());
    let mut total = 0u64;
    for (ca, cb) in a[..n].chunks(BLOCK).zip(b[..n].chunks(BLOCK)) {
        let s: u32 = ca
            .iter()
            .zip(cb)
            .map(|(&x, &y)| (x as i32 - y as i32).pow(2) as u32)
            .sum();
        total += s as u64;
        if total as f32 > bound {
            return total as f32;
        }
    }
    total as f32
}

/// Exact sum of squared differences of two equal-length byte slices (any values): the
/// fallback of the SIMD byte kernels for a block holding a byte of 128 or more.
#[cfg(target_arch = "x86_64")]
#[cold]
#[inline(never)]
fn bytes_block_exact(a: &[u8], b: &[u8]) -> u64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as i64 - y as i64).pow(2) as u64)
        .sum()
}

#[cfg(target_arch = "x86_64")]
fn avx2_bytes_entry(a: &[u8], b: &[u8], bound: f32) -> f32 {
    // SAFETY: only selected after `CpuFeatures` confirmed AVX2.
    unsafe { squared_euclidean_bytes_avx2(a, b, bound) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn squared_euclidean_bytes_avx2(a: &[u8], b: &[u8], bound: f32) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut total = 0u64;
    let mut start = 0;
    while start < n {
        let end = (start + BYTE_BLOCK).min(n);
        // SAFETY: AVX2 (this function's feature); the block lies in both slices.
        total += unsafe { bytes_block_avx2(a, b, start, end) };
        if total as f32 > bound {
            return total as f32;
        }
        start = end;
    }
    total as f32
}

/// The exact sum of squared differences of `a[start..end]` and `b[start..end]` (at most
/// [`BYTE_BLOCK`] bytes): 32 bytes an instruction while no byte reaches 128, otherwise
/// (and for the last `< 32` bytes) [`bytes_block_exact`].
///
/// # Safety
/// The CPU must have AVX2, `start <= end <= BYTE_BLOCK + start`, and both slices must hold
/// `end` bytes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn bytes_block_avx2(a: &[u8], b: &[u8], start: usize, end: usize) -> u64 {
    use std::arch::x86_64::*;
    debug_assert!(start <= end && end - start <= BYTE_BLOCK && a.len() >= end && b.len() >= end);
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let ones = _mm256_set1_epi16(1);
    let mut acc = _mm256_setzero_si256();
    let mut high = _mm256_setzero_si256();
    let mut i = start;
    while i + 32 <= end {
        // SAFETY: `i + 32 <= end`, inside both slices (the caller's contract).
        let (x, y) = unsafe {
            (
                _mm256_loadu_si256(pa.add(i) as *const __m256i),
                _mm256_loadu_si256(pb.add(i) as *const __m256i),
            )
        };
        high = _mm256_or_si256(high, _mm256_or_si256(x, y));
        // |x − y| ≤ 127 when both are below 128; pairs of squares ≤ 2 × 127² fit i16.
        let d = _mm256_abs_epi8(_mm256_sub_epi8(x, y));
        let sq = _mm256_madd_epi16(_mm256_maddubs_epi16(d, d), ones);
        acc = _mm256_add_epi32(acc, sq);
        i += 32;
    }
    if _mm256_movemask_epi8(high) != 0 {
        return bytes_block_exact(&a[start..end], &b[start..end]);
    }
    // Eight non-negative lanes, summed in 64 bits.
    let lo = _mm256_cvtepu32_epi64(_mm256_castsi256_si128(acc));
    let hi = _mm256_cvtepu32_epi64(_mm256_extracti128_si256::<1>(acc));
    let s = _mm256_add_epi64(lo, hi);
    let s = _mm_add_epi64(_mm256_castsi256_si128(s), _mm256_extracti128_si256::<1>(s));
    let s = _mm_add_epi64(s, _mm_unpackhi_epi64(s, s));
    let tail = if i < end {
        bytes_block_exact(&a[i..end], &b[i..end])
    } else {
        0
    };
    _mm_cvtsi128_si64(s) as u64 + tail
}

// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
fn avx512_bytes_entry(a: &[u8], b: &[u8], bound: f32) -> f32 {
    // SAFETY: only selected after `CpuFeatures` confirmed AVX-512BW.
    unsafe { squared_euclidean_bytes_avx512(a, b, bound) }
}

// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
fn avx512_vnni_bytes_entry(a: &[u8], b: &[u8], bound: f32) -> f32 {
    // SAFETY: only selected after `CpuFeatures` confirmed AVX-512BW and VNNI.
    unsafe { squared_euclidean_bytes_avx512_vnni(a, b, bound) }
}

/// The AVX-512BW byte kernel (without VNNI).
// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn squared_euclidean_bytes_avx512(a: &[u8], b: &[u8], bound: f32) -> f32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut total = 0u64;
    let mut start = 0;
    // SAFETY: full loads read 64 bytes at `i..i + 64 <= n`; the last partial step uses masked
    // loads that touch only the bytes `i..end`, inside both slices.
    unsafe {
        let ones = _mm512_set1_epi16(1);
        while start < n {
            let end = (start + BYTE_BLOCK).min(n);
            let mut acc = _mm512_setzero_si512();
            let mut high = _mm512_setzero_si512();
            let mut i = start;
            while i < end {
                let m: __mmask64 = if end - i >= 64 {
                    u64::MAX
                } else {
                    (1u64 << (end - i)) - 1
                };
                let x = _mm512_maskz_loadu_epi8(m, pa.add(i) as *const i8);
                let y = _mm512_maskz_loadu_epi8(m, pb.add(i) as *const i8);
                high = _mm512_or_si512(high, _mm512_or_si512(x, y));
                // |x − y| ≤ 127 when both are below 128; pairs of squares ≤ 2 × 127² fit i16.
                let d = _mm512_abs_epi8(_mm512_sub_epi8(x, y));
                let sq = _mm512_madd_epi16(_mm512_maddubs_epi16(d, d), ones);
                acc = _mm512_add_epi32(acc, sq);
                i += 64;
            }
            let s = if _mm512_movepi8_mask(high) == 0 {
                _mm512_reduce_add_epi32(acc) as u32 as u64
            } else {
                bytes_block_exact(&a[start..end], &b[start..end])
            };
            total += s;
            if total as f32 > bound {
                return total as f32;
            }
            start = end;
        }
    }
    total as f32
}

/// The AVX-512 byte kernel with VNNI: one `vpdpbusd` sums four squares per lane.
// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
#[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
unsafe fn squared_euclidean_bytes_avx512_vnni(a: &[u8], b: &[u8], bound: f32) -> f32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut total = 0u64;
    let mut start = 0;
    // SAFETY: as in `squared_euclidean_bytes_avx512`.
    unsafe {
        while start < n {
            let end = (start + BYTE_BLOCK).min(n);
            // Two accumulators: `vpdpbusd` has a few cycles of latency.
            let mut acc0 = _mm512_setzero_si512();
            let mut acc1 = _mm512_setzero_si512();
            let mut high = _mm512_setzero_si512();
            let mut i = start;
            while i + 128 <= end {
                let x0 = _mm512_loadu_si512(pa.add(i) as *const __m512i);
                let y0 = _mm512_loadu_si512(pb.add(i) as *const __m512i);
                let x1 = _mm512_loadu_si512(pa.add(i + 64) as *const __m512i);
                let y1 = _mm512_loadu_si512(pb.add(i + 64) as *const __m512i);
                high = _mm512_ternarylogic_epi32::<0xFE>(high, x0, y0);
                high = _mm512_ternarylogic_epi32::<0xFE>(high, x1, y1);
                let d0 = _mm512_abs_epi8(_mm512_sub_epi8(x0, y0));
                let d1 = _mm512_abs_epi8(_mm512_sub_epi8(x1, y1));
                acc0 = _mm512_dpbusd_epi32(acc0, d0, d0);
                acc1 = _mm512_dpbusd_epi32(acc1, d1, d1);
                i += 128;
            }
            while i < end {
                let m: __mmask64 = if end - i >= 64 {
                    u64::MAX
                } else {
                    (1u64 << (end - i)) - 1
                };
                let x = _mm512_maskz_loadu_epi8(m, pa.add(i) as *const i8);
                let y = _mm512_maskz_loadu_epi8(m, pb.add(i) as *const i8);
                high = _mm512_ternarylogic_epi32::<0xFE>(high, x, y);
                let d = _mm512_abs_epi8(_mm512_sub_epi8(x, y));
                acc0 = _mm512_dpbusd_epi32(acc0, d, d);
                i += 64;
            }
            let s = if _mm512_movepi8_mask(high) == 0 {
                _mm512_reduce_add_epi32(_mm512_add_epi32(acc0, acc1)) as u32 as u64
            } else {
                bytes_block_exact(&a[start..end], &b[start..end])
            };
            total += s;
            if total as f32 > bound {
                return total as f32;
            }
            start = end;
        }
    }
    total as f32
}

/// Squared Euclidean distance between `a` and `b` (over the shorter of the two lengths; callers
/// pass equal lengths).
#[inline]
pub fn squared_euclidean(a: &[f32], b: &[f32]) -> f32 {
    kernel()(a, b, f32::INFINITY)
}

/// Squared Euclidean distance with early abandon: once the partial sum exceeds `bound` the
/// computation may stop and return that partial sum (which is then `> bound`). When the result is
/// `<= bound` it is exactly what [`squared_euclidean`] returns.
#[inline]
pub fn squared_euclidean_bounded(a: &[f32], b: &[f32], bound: f32) -> f32 {
    kernel()(a, b, bound)
}

/// The portable reference kernel (also the fallback on CPUs without AVX2/FMA).
pub fn squared_euclidean_portable(a: &[f32], b: &[f32]) -> f32 {
    squared_euclidean_bounded_portable(a, b, f32::INFINITY)
}

fn squared_euclidean_bounded_portable(a: &[f32], b: &[f32], bound: f32) -> f32 {
    bounded_portable(a, b, bound)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(n: usize, seed: u32) -> Vec<f32> {
        // A small LCG: independent of the rand crate so the test data never changes.
        let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (s >> 8) as f32 / (1u32 << 24) as f32 * 4.0 - 2.0
            })
            .collect()
    }

    fn naive(a: &[f32], b: &[f32]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| ((*x as f64) - (*y as f64)).powi(2))
            .sum()
    }

    #[test]
    fn matches_naive_double_precision_for_many_lengths() {
        for n in [0usize, 1, 7, 8, 9, 31, 32, 33, 255, 256, 257, 1600, 1601] {
            let a = data(n, 1);
            let b = data(n, 2);
            let want = naive(&a, &b);
            for got in [
                squared_euclidean(&a, &b),
                squared_euclidean_portable(&a, &b),
            ] {
                assert!(
                    ((got as f64) - want).abs() <= 1e-5 * want.max(1.0),
                    "n={n}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn byte_rows_match_the_float_kernel_on_the_same_values() {
        for n in [
            0usize, 1, 7, 8, 15, 16, 17, 33, 64, 255, 256, 257, 1600, 1601,
        ] {
            let a = data(n, 5);
            let b: Vec<u8> = (0..n).map(|i| ((i * 37) % 65) as u8).collect();
            let bf: Vec<f32> = b.iter().map(|&x| x as f32).collect();
            let want = naive(&a, &bf);
            for got in [
                squared_euclidean_u8_bounded(&a, &b, f32::INFINITY),
                squared_euclidean_u8_portable(&a, &b, f32::INFINITY),
            ] {
                assert!(
                    ((got as f64) - want).abs() <= 1e-5 * want.max(1.0),
                    "n={n}: {got} vs {want}"
                );
            }
            // Same values, same summation structure: the dispatched kernels agree exactly.
            assert_eq!(
                squared_euclidean_u8_bounded(&a, &b, f32::INFINITY),
                squared_euclidean(&a, &bf),
                "n={n}"
            );
        }
    }

    /// Every float kernel this CPU can run, the reference first.
    fn float_kernels() -> Vec<(&'static str, Kernel, KernelU8)> {
        let mut v: Vec<(&'static str, Kernel, KernelU8)> = vec![(
            "portable",
            squared_euclidean_bounded_portable,
            squared_euclidean_u8_portable,
        )];
        #[cfg(target_arch = "x86_64")]
        if copycat_base::CpuFeatures::get().avx2_fma() {
            v.push(("avx2", avx2_entry::<f32>, avx2_entry::<u8>));
        }
        #[cfg(all(target_arch = "x86_64", som_avx512))]
        if copycat_base::CpuFeatures::get().avx512f {
            v.push(("avx512", avx512_entry::<f32>, avx512_entry::<u8>));
        }
        v
    }

    /// The order of the module's header, written as plainly as possible (an independent
    /// statement of it, not the portable kernel's code).
    fn canonical(a: &[f32], b: &[f32]) -> f32 {
        let mut total = 0.0f32;
        for (ca, cb) in a.chunks(BLOCK).zip(b.chunks(BLOCK)) {
            let full = ca.len() / 16 * 16;
            let mut p = [0.0f32; 64];
            for i in 0..full {
                // Whole 64-element steps spread over all partials; the 16-element tail
                // steps reuse partials 0–15.
                let lane = if i < ca.len() / 64 * 64 {
                    i % 64
                } else {
                    i % 16
                };
                let d = ca[i] - cb[i];
                p[lane] = d.mul_add(d, p[lane]);
            }
            let mut v: Vec<f32> = (0..16)
                .map(|j| (p[j] + p[16 + j]) + (p[32 + j] + p[48 + j]))
                .collect();
            while v.len() > 2 {
                let h = v.len() / 2;
                v = (0..h).map(|j| v[j] + v[h + j]).collect();
            }
            let mut s = v[0] + v[1];
            for i in full..ca.len() {
                let d = ca[i] - cb[i];
                s += d * d;
            }
            total += s;
        }
        total
    }

    #[test]
    fn every_float_kernel_follows_the_one_order() {
        for n in [
            0usize, 1, 15, 16, 17, 63, 64, 65, 80, 128, 255, 256, 257, 1600, 1601,
        ] {
            let a = data(n, 11);
            let b = data(n, 12);
            let bu: Vec<u8> = (0..n).map(|i| ((i * 53 + 3) % 256) as u8).collect();
            let bf: Vec<f32> = bu.iter().map(|&x| f32::from(x)).collect();
            for (name, k, ku) in float_kernels() {
                let got = k(&a, &b, f32::INFINITY);
                assert_eq!(got.to_bits(), canonical(&a, &b).to_bits(), "{name} n={n}");
                assert_eq!(
                    ku(&a, &bu, f32::INFINITY).to_bits(),
                    canonical(&a, &bf).to_bits(),
                    "{name} u8 n={n}"
                );
            }
        }
    }

    proptest::proptest! {
        // Any lengths (every tail), magnitudes from tiny to large: bit for bit the portable
        // kernel's answer, so results cannot depend on the CPU; early abandon as documented.
        #[test]
        fn float_kernels_agree_bit_for_bit(
            n in 0usize..1700,
            seed in 0u32..1000,
            scale in proptest::sample::select(vec![1e-3f32, 1.0, 37.0, 1e4]),
        ) {
            let a: Vec<f32> = data(n, seed).iter().map(|x| x * scale).collect();
            let b: Vec<f32> = data(n, seed + 7919).iter().map(|x| x * scale).collect();
            let bu: Vec<u8> = data(n, seed + 31).iter().map(|x| ((x + 2.0) * 63.0) as u8).collect();
            let want = squared_euclidean_bounded_portable(&a, &b, f32::INFINITY);
            let want_u8 = squared_euclidean_u8_portable(&a, &bu, f32::INFINITY);
            for (name, k, ku) in float_kernels() {
                proptest::prop_assert_eq!(k(&a, &b, f32::INFINITY).to_bits(), want.to_bits(), "{}", name);
                proptest::prop_assert_eq!(ku(&a, &bu, f32::INFINITY).to_bits(), want_u8.to_bits(), "{}", name);
                proptest::prop_assert_eq!(k(&a, &b, want).to_bits(), want.to_bits(), "{}", name);
                if want > 0.0 {
                    let bound = want * 0.3;
                    let got = k(&a, &b, bound);
                    proptest::prop_assert!(got > bound && got <= want * 1.0001, "{}", name);
                }
            }
        }
    }

    proptest::proptest! {
        // Any length (tails, several blocks), bytes above 127 in some rows: each row's
        // distance is the single-row kernel's without a bound, bit for bit.
        #[test]
        fn byte_rows_are_the_single_row_distances(
            dim in 1usize..1100,
            n in 0usize..6,
            seed in 0u32..1000,
            high in proptest::bool::ANY,
        ) {
            let top = if high { 256 } else { 128 };
            let bytes = |k: usize, s: u32| -> Vec<u8> {
                data(k, s).iter().map(|x| (((x + 2.0) / 4.0) * top as f32) as u8).collect()
            };
            let q = bytes(dim, seed);
            let rows = bytes(dim * n, seed + 77);
            let mut got = vec![-1.0f32; n];
            squared_euclidean_bytes_rows(&q, &rows, &mut got);
            for (g, row) in got.iter().zip(rows.chunks_exact(dim)) {
                let want = squared_euclidean_bytes_bounded(&q, row, f32::INFINITY);
                proptest::prop_assert_eq!(g.to_bits(), want.to_bits());
                let exact: u64 = q.iter().zip(row).map(|(&x, &y)| (x as i64 - y as i64).pow(2) as u64).sum();
                proptest::prop_assert_eq!(g.to_bits(), (exact as f32).to_bits());
            }
        }
    }

    #[test]
    fn byte_rows_refuse_rows_of_another_length() {
        let r = std::panic::catch_unwind(|| {
            squared_euclidean_bytes_rows(&[1, 2, 3], &[0; 7], &mut [0.0; 2]);
        });
        assert!(r.is_err());
    }

    #[test]
    fn byte_kernels_are_exact_and_agree() {
        for n in [0usize, 1, 15, 16, 17, 31, 32, 33, 255, 256, 257, 1600, 1601] {
            let a: Vec<u8> = (0..n).map(|i| ((i * 91 + 7) % 256) as u8).collect();
            let b: Vec<u8> = (0..n).map(|i| ((i * 13 + 100) % 256) as u8).collect();
            let exact: u64 = a
                .iter()
                .zip(&b)
                .map(|(&x, &y)| (x as i64 - y as i64).pow(2) as u64)
                .sum();
            assert_eq!(
                squared_euclidean_bytes_portable(&a, &b, f32::INFINITY),
                exact as f32,
                "n={n}"
            );
            assert_eq!(
                squared_euclidean_bytes_bounded(&a, &b, f32::INFINITY),
                exact as f32,
                "n={n}"
            );
            #[cfg(target_arch = "x86_64")]
            if copycat_base::CpuFeatures::get().avx2 {
                assert_eq!(
                    avx2_bytes_entry(&a, &b, f32::INFINITY),
                    exact as f32,
                    "n={n}"
                );
            }
        }
        let a = vec![0u8; 1600];
        let b = vec![255u8; 1600];
        let early = squared_euclidean_bytes_bounded(&a, &b, 1000.0);
        assert!(early > 1000.0 && early < 1600.0 * 65025.0);
    }

    /// Every byte kernel this CPU can run, the reference first.
    fn byte_kernels() -> Vec<(&'static str, KernelBytes)> {
        let mut v: Vec<(&'static str, KernelBytes)> =
            vec![("portable", squared_euclidean_bytes_portable)];
        #[cfg(target_arch = "x86_64")]
        if copycat_base::CpuFeatures::get().avx2 {
            v.push(("avx2", avx2_bytes_entry));
        }
        #[cfg(all(target_arch = "x86_64", som_avx512))]
        if copycat_base::CpuFeatures::get().avx512bw {
            v.push(("avx512", avx512_bytes_entry));
            if copycat_base::CpuFeatures::get().avx512vnni {
                v.push(("avx512vnni", avx512_vnni_bytes_entry));
            }
        }
        v
    }

    fn exact_bytes(a: &[u8], b: &[u8]) -> u64 {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| (x as i64 - y as i64).pow(2) as u64)
            .sum()
    }

    proptest::proptest! {
        // Small counts (the short path below 128), any bytes (the widening fallback), and
        // rows with a single high byte somewhere (one block falls back, the others not).
        #[test]
        fn every_byte_kernel_is_exact(
            n in 0usize..1700,
            seed in 0u32..1000,
            range in proptest::sample::select(vec![2u32, 65, 128, 256]),
            high_at in proptest::option::of(0usize..1700),
        ) {
            let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(7);
            let mut next = || {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                ((s >> 8) % range) as u8
            };
            let a: Vec<u8> = (0..n).map(|_| next()).collect();
            let mut b: Vec<u8> = (0..n).map(|_| next()).collect();
            if let Some(h) = high_at.filter(|&h| h < n) {
                b[h] = 200;
            }
            let exact = exact_bytes(&a, &b);
            for (name, k) in byte_kernels() {
                proptest::prop_assert_eq!(k(&a, &b, f32::INFINITY), exact as f32, "{}", name);
                // At the exact value as the bound nothing is abandoned.
                proptest::prop_assert_eq!(k(&a, &b, exact as f32), exact as f32, "{}", name);
                // Below it, a kernel may stop early but always returns more than the bound.
                if exact > 0 {
                    let bound = exact as f32 * 0.3;
                    let got = k(&a, &b, bound);
                    proptest::prop_assert!(got > bound && got <= exact as f32, "{}", name);
                }
            }
        }
    }

    #[test]
    fn byte_kernels_handle_the_extremes() {
        for n in [1usize, 63, 64, 65, 127, 128, 129, 511, 512, 513, 1600] {
            for (x, y) in [
                (0u8, 127u8),
                (127, 0),
                (0, 128),
                (255, 0),
                (128, 127),
                (64, 64),
            ] {
                let a = vec![x; n];
                let b = vec![y; n];
                let exact = exact_bytes(&a, &b) as f32;
                for (name, k) in byte_kernels() {
                    assert_eq!(k(&a, &b, f32::INFINITY), exact, "{name} n={n} {x} {y}");
                    // Swapped arguments: the same distance.
                    assert_eq!(k(&b, &a, f32::INFINITY), exact, "{name} n={n} {x} {y}");
                }
            }
        }
    }

    #[test]
    fn known_value() {
        let a = [1.0f32, 2.0, 3.0];
        let b = [4.0f32, 6.0, 3.0];
        assert_eq!(squared_euclidean(&a, &b), 25.0);
        assert_eq!(squared_euclidean_portable(&a, &b), 25.0);
    }

    #[test]
    fn bounded_is_exact_below_the_bound_and_exceeds_it_otherwise() {
        let a = data(1600, 3);
        let b = data(1600, 4);
        let full = squared_euclidean(&a, &b);
        assert_eq!(squared_euclidean_bounded(&a, &b, full), full);
        assert_eq!(squared_euclidean_bounded(&a, &b, f32::INFINITY), full);
        let early = squared_euclidean_bounded(&a, &b, full * 0.1);
        assert!(early > full * 0.1 && early <= full);
    }
}
