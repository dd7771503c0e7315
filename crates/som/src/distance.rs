//! Squared Euclidean distance (the paper's eq. 4), the kernel every search and the training
//! spend their time in.
//!
//! On x86-64 with AVX-512F (compilers from Rust 1.89) or AVX2 and FMA, probed once at run
//! time, an explicit SIMD kernel with four independent accumulators is used; elsewhere a
//! portable kernel with eight accumulators that the compiler vectorises. The portable kernel is the reference the fast one is tested against.
//! Each is deterministic: its summation order depends only on the vector length (so results
//! are identical whatever the thread count; they may differ in the last bits between CPUs
//! that pick different kernels).

use std::sync::OnceLock;

type Kernel = fn(&[f32], &[f32], f32) -> f32;

/// Elements summed between two checks of the early-abandon bound.
const BLOCK: usize = 256;

fn kernel() -> Kernel {
    static KERNEL: OnceLock<Kernel> = OnceLock::new();
    *KERNEL.get_or_init(|| {
        #[cfg(all(target_arch = "x86_64", som_avx512))]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return avx512_entry;
            }
        }
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return avx2_entry;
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
            if std::arch::is_x86_feature_detected!("avx512f") {
                return avx512_u8_entry;
            }
        }
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return avx2_u8_entry;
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
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut total = 0.0f32;
    let mut start = 0;
    while start < n {
        let end = (start + BLOCK).min(n);
        let (ca, cb) = (&a[start..end], &b[start..end]);
        let mut acc = [0.0f32; 8];
        let mut xa = ca.chunks_exact(8);
        let mut xb = cb.chunks_exact(8);
        for (pa, pb) in (&mut xa).zip(&mut xb) {
            for l in 0..8 {
                let d = pa[l] - pb[l] as f32;
                acc[l] += d * d;
            }
        }
        let mut s =
            ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
        for (x, y) in xa.remainder().iter().zip(xb.remainder()) {
            let d = x - *y as f32;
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

#[cfg(target_arch = "x86_64")]
fn avx2_u8_entry(a: &[f32], b: &[u8], bound: f32) -> f32 {
    // SAFETY: only selected after `is_x86_feature_detected!` confirmed AVX2 and FMA.
    unsafe { squared_euclidean_u8_avx2(a, b, bound) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn squared_euclidean_u8_avx2(a: &[f32], b: &[u8], bound: f32) -> f32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut total = 0.0f32;
    let mut start = 0;
    // SAFETY: every load reads 8 floats / 8 bytes at offsets `i..i + 8 <= n`.
    unsafe {
        let row = |i: usize| {
            _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(
                pb.add(i) as *const __m128i
            )))
        };
        while start < n {
            let end = (start + BLOCK).min(n);
            let mut acc0 = _mm256_setzero_ps();
            let mut acc1 = _mm256_setzero_ps();
            let mut acc2 = _mm256_setzero_ps();
            let mut acc3 = _mm256_setzero_ps();
            let mut i = start;
            while i + 32 <= end {
                let d0 = _mm256_sub_ps(_mm256_loadu_ps(pa.add(i)), row(i));
                let d1 = _mm256_sub_ps(_mm256_loadu_ps(pa.add(i + 8)), row(i + 8));
                let d2 = _mm256_sub_ps(_mm256_loadu_ps(pa.add(i + 16)), row(i + 16));
                let d3 = _mm256_sub_ps(_mm256_loadu_ps(pa.add(i + 24)), row(i + 24));
                acc0 = _mm256_fmadd_ps(d0, d0, acc0);
                acc1 = _mm256_fmadd_ps(d1, d1, acc1);
                acc2 = _mm256_fmadd_ps(d2, d2, acc2);
                acc3 = _mm256_fmadd_ps(d3, d3, acc3);
                i += 32;
            }
            while i + 8 <= end {
                let d0 = _mm256_sub_ps(_mm256_loadu_ps(pa.add(i)), row(i));
                acc0 = _mm256_fmadd_ps(d0, d0, acc0);
                i += 8;
            }
            let acc = _mm256_add_ps(_mm256_add_ps(acc0, acc1), _mm256_add_ps(acc2, acc3));
            let lo = _mm256_castps256_ps128(acc);
            let hi = _mm256_extractf128_ps(acc, 1);
            let s4 = _mm_add_ps(lo, hi);
            let s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
            let s1 = _mm_add_ss(s2, _mm_shuffle_ps(s2, s2, 1));
            let mut s = _mm_cvtss_f32(s1);
            while i < end {
                let d = *pa.add(i) - *pb.add(i) as f32;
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

// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
fn avx512_u8_entry(a: &[f32], b: &[u8], bound: f32) -> f32 {
    // SAFETY: only selected after `is_x86_feature_detected!` confirmed AVX-512F.
    unsafe { squared_euclidean_u8_avx512(a, b, bound) }
}

// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
#[target_feature(enable = "avx512f")]
unsafe fn squared_euclidean_u8_avx512(a: &[f32], b: &[u8], bound: f32) -> f32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut total = 0.0f32;
    let mut start = 0;
    // SAFETY: every load reads 16 floats / 16 bytes at offsets `i..i + 16 <= n`.
    unsafe {
        let row = |i: usize| {
            _mm512_cvtepi32_ps(_mm512_cvtepu8_epi32(_mm_loadu_si128(
                pb.add(i) as *const __m128i
            )))
        };
        while start < n {
            let end = (start + BLOCK).min(n);
            let mut acc0 = _mm512_setzero_ps();
            let mut acc1 = _mm512_setzero_ps();
            let mut acc2 = _mm512_setzero_ps();
            let mut acc3 = _mm512_setzero_ps();
            let mut i = start;
            while i + 64 <= end {
                let d0 = _mm512_sub_ps(_mm512_loadu_ps(pa.add(i)), row(i));
                let d1 = _mm512_sub_ps(_mm512_loadu_ps(pa.add(i + 16)), row(i + 16));
                let d2 = _mm512_sub_ps(_mm512_loadu_ps(pa.add(i + 32)), row(i + 32));
                let d3 = _mm512_sub_ps(_mm512_loadu_ps(pa.add(i + 48)), row(i + 48));
                acc0 = _mm512_fmadd_ps(d0, d0, acc0);
                acc1 = _mm512_fmadd_ps(d1, d1, acc1);
                acc2 = _mm512_fmadd_ps(d2, d2, acc2);
                acc3 = _mm512_fmadd_ps(d3, d3, acc3);
                i += 64;
            }
            while i + 16 <= end {
                let d0 = _mm512_sub_ps(_mm512_loadu_ps(pa.add(i)), row(i));
                acc0 = _mm512_fmadd_ps(d0, d0, acc0);
                i += 16;
            }
            let acc = _mm512_add_ps(_mm512_add_ps(acc0, acc1), _mm512_add_ps(acc2, acc3));
            let mut s = _mm512_reduce_add_ps(acc);
            while i < end {
                let d = *pa.add(i) - *pb.add(i) as f32;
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

type KernelBytes = fn(&[u8], &[u8], f32) -> f32;

/// Bytes summed between two checks of the early-abandon bound by the byte kernels (the sum is
/// exact in integers, so the block size changes only how early a row is abandoned).
const BYTE_BLOCK: usize = 512;

fn kernel_bytes() -> KernelBytes {
    static KERNEL: OnceLock<KernelBytes> = OnceLock::new();
    *KERNEL.get_or_init(|| {
        #[cfg(all(target_arch = "x86_64", som_avx512))]
        {
            if std::arch::is_x86_feature_detected!("avx512bw") {
                if std::arch::is_x86_feature_detected!("avx512vnni") {
                    return avx512_vnni_bytes_entry;
                }
                return avx512_bytes_entry;
            }
        }
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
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
    // SAFETY: only selected after `is_x86_feature_detected!` confirmed AVX2.
    unsafe { squared_euclidean_bytes_avx2(a, b, bound) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn squared_euclidean_bytes_avx2(a: &[u8], b: &[u8], bound: f32) -> f32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut total = 0u64;
    let mut start = 0;
    // SAFETY: every load reads 32 bytes at offsets `i..i + 32 <= n`, inside both slices.
    unsafe {
        let ones = _mm256_set1_epi16(1);
        while start < n {
            let end = (start + BYTE_BLOCK).min(n);
            let mut acc = _mm256_setzero_si256();
            let mut high = _mm256_setzero_si256();
            let mut i = start;
            while i + 32 <= end {
                let x = _mm256_loadu_si256(pa.add(i) as *const __m256i);
                let y = _mm256_loadu_si256(pb.add(i) as *const __m256i);
                high = _mm256_or_si256(high, _mm256_or_si256(x, y));
                // |x − y| ≤ 127 when both are below 128; pairs of squares ≤ 2 × 127² fit i16.
                let d = _mm256_abs_epi8(_mm256_sub_epi8(x, y));
                let sq = _mm256_madd_epi16(_mm256_maddubs_epi16(d, d), ones);
                acc = _mm256_add_epi32(acc, sq);
                i += 32;
            }
            let s = if _mm256_movemask_epi8(high) == 0 {
                let mut lanes = [0i32; 8];
                _mm256_storeu_si256(lanes.as_mut_ptr() as *mut __m256i, acc);
                let vec: u64 = lanes.iter().map(|&v| v as u64).sum();
                vec + bytes_block_exact(&a[i..end], &b[i..end])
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

// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
fn avx512_bytes_entry(a: &[u8], b: &[u8], bound: f32) -> f32 {
    // SAFETY: only selected after `is_x86_feature_detected!` confirmed AVX-512BW.
    unsafe { squared_euclidean_bytes_avx512(a, b, bound) }
}

// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
fn avx512_vnni_bytes_entry(a: &[u8], b: &[u8], bound: f32) -> f32 {
    // SAFETY: only selected after `is_x86_feature_detected!` confirmed AVX-512BW and VNNI.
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
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut total = 0.0f32;
    let mut start = 0;
    while start < n {
        let end = (start + BLOCK).min(n);
        let (ca, cb) = (&a[start..end], &b[start..end]);
        let mut acc = [0.0f32; 8];
        let mut xa = ca.chunks_exact(8);
        let mut xb = cb.chunks_exact(8);
        for (pa, pb) in (&mut xa).zip(&mut xb) {
            for l in 0..8 {
                let d = pa[l] - pb[l];
                acc[l] += d * d;
            }
        }
        let mut s =
            ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
        for (x, y) in xa.remainder().iter().zip(xb.remainder()) {
            let d = x - y;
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

#[cfg(target_arch = "x86_64")]
fn avx2_entry(a: &[f32], b: &[f32], bound: f32) -> f32 {
    // SAFETY: only selected after `is_x86_feature_detected!` confirmed AVX2 and FMA.
    unsafe { squared_euclidean_avx2(a, b, bound) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn squared_euclidean_avx2(a: &[f32], b: &[f32], bound: f32) -> f32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut total = 0.0f32;
    let mut start = 0;
    // SAFETY: every load reads 8 floats at offsets `i..i + 8 <= n`, inside both slices.
    unsafe {
        while start < n {
            let end = (start + BLOCK).min(n);
            let mut acc0 = _mm256_setzero_ps();
            let mut acc1 = _mm256_setzero_ps();
            let mut acc2 = _mm256_setzero_ps();
            let mut acc3 = _mm256_setzero_ps();
            let mut i = start;
            while i + 32 <= end {
                let d0 = _mm256_sub_ps(_mm256_loadu_ps(pa.add(i)), _mm256_loadu_ps(pb.add(i)));
                let d1 = _mm256_sub_ps(
                    _mm256_loadu_ps(pa.add(i + 8)),
                    _mm256_loadu_ps(pb.add(i + 8)),
                );
                let d2 = _mm256_sub_ps(
                    _mm256_loadu_ps(pa.add(i + 16)),
                    _mm256_loadu_ps(pb.add(i + 16)),
                );
                let d3 = _mm256_sub_ps(
                    _mm256_loadu_ps(pa.add(i + 24)),
                    _mm256_loadu_ps(pb.add(i + 24)),
                );
                acc0 = _mm256_fmadd_ps(d0, d0, acc0);
                acc1 = _mm256_fmadd_ps(d1, d1, acc1);
                acc2 = _mm256_fmadd_ps(d2, d2, acc2);
                acc3 = _mm256_fmadd_ps(d3, d3, acc3);
                i += 32;
            }
            while i + 8 <= end {
                let d0 = _mm256_sub_ps(_mm256_loadu_ps(pa.add(i)), _mm256_loadu_ps(pb.add(i)));
                acc0 = _mm256_fmadd_ps(d0, d0, acc0);
                i += 8;
            }
            let acc = _mm256_add_ps(_mm256_add_ps(acc0, acc1), _mm256_add_ps(acc2, acc3));
            let lo = _mm256_castps256_ps128(acc);
            let hi = _mm256_extractf128_ps(acc, 1);
            let s4 = _mm_add_ps(lo, hi);
            let s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
            let s1 = _mm_add_ss(s2, _mm_shuffle_ps(s2, s2, 1));
            let mut s = _mm_cvtss_f32(s1);
            while i < end {
                let d = *pa.add(i) - *pb.add(i);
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

// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
fn avx512_entry(a: &[f32], b: &[f32], bound: f32) -> f32 {
    // SAFETY: only selected after `is_x86_feature_detected!` confirmed AVX-512F.
    unsafe { squared_euclidean_avx512(a, b, bound) }
}

// Only compiled where the intrinsics are stable (build.rs), above the crate's MSRV.
#[allow(clippy::incompatible_msrv)]
#[cfg(all(target_arch = "x86_64", som_avx512))]
#[target_feature(enable = "avx512f")]
unsafe fn squared_euclidean_avx512(a: &[f32], b: &[f32], bound: f32) -> f32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut total = 0.0f32;
    let mut start = 0;
    // SAFETY: every load reads 16 floats at offsets `i..i + 16 <= n`, inside both slices.
    unsafe {
        while start < n {
            let end = (start + BLOCK).min(n);
            let mut acc0 = _mm512_setzero_ps();
            let mut acc1 = _mm512_setzero_ps();
            let mut acc2 = _mm512_setzero_ps();
            let mut acc3 = _mm512_setzero_ps();
            let mut i = start;
            while i + 64 <= end {
                let d0 = _mm512_sub_ps(_mm512_loadu_ps(pa.add(i)), _mm512_loadu_ps(pb.add(i)));
                let d1 = _mm512_sub_ps(
                    _mm512_loadu_ps(pa.add(i + 16)),
                    _mm512_loadu_ps(pb.add(i + 16)),
                );
                let d2 = _mm512_sub_ps(
                    _mm512_loadu_ps(pa.add(i + 32)),
                    _mm512_loadu_ps(pb.add(i + 32)),
                );
                let d3 = _mm512_sub_ps(
                    _mm512_loadu_ps(pa.add(i + 48)),
                    _mm512_loadu_ps(pb.add(i + 48)),
                );
                acc0 = _mm512_fmadd_ps(d0, d0, acc0);
                acc1 = _mm512_fmadd_ps(d1, d1, acc1);
                acc2 = _mm512_fmadd_ps(d2, d2, acc2);
                acc3 = _mm512_fmadd_ps(d3, d3, acc3);
                i += 64;
            }
            while i + 16 <= end {
                let d0 = _mm512_sub_ps(_mm512_loadu_ps(pa.add(i)), _mm512_loadu_ps(pb.add(i)));
                acc0 = _mm512_fmadd_ps(d0, d0, acc0);
                i += 16;
            }
            let acc = _mm512_add_ps(_mm512_add_ps(acc0, acc1), _mm512_add_ps(acc2, acc3));
            let mut s = _mm512_reduce_add_ps(acc);
            while i < end {
                let d = *pa.add(i) - *pb.add(i);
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

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_kernels_match_when_available() {
        if !(std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma"))
        {
            return;
        }
        let a = data(1601, 8);
        let b = data(1601, 9);
        let want = naive(&a, &b);
        let got = avx2_entry(&a, &b, f32::INFINITY);
        assert!(((got as f64) - want).abs() <= 1e-5 * want);
        let bu: Vec<u8> = (0..1601).map(|i| (i % 200) as u8).collect();
        let bf: Vec<f32> = bu.iter().map(|&x| x as f32).collect();
        assert_eq!(
            avx2_u8_entry(&a, &bu, f32::INFINITY),
            avx2_entry(&a, &bf, f32::INFINITY)
        );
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
            if std::arch::is_x86_feature_detected!("avx2") {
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
        if std::arch::is_x86_feature_detected!("avx2") {
            v.push(("avx2", avx2_bytes_entry));
        }
        #[cfg(all(target_arch = "x86_64", som_avx512))]
        if std::arch::is_x86_feature_detected!("avx512bw") {
            v.push(("avx512", avx512_bytes_entry));
            if std::arch::is_x86_feature_detected!("avx512vnni") {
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
