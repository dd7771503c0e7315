//! Bit-parallel binary HLAC: 64 pixels per machine word, patterns as ANDs of shifted rows,
//! popcounts per cell segment.

use crate::masks::{MASKS, PATTERN_COUNT};
use crate::{GrayView, Kernel};

/// Packed binary image: bit `x % 64` of word `x / 64` is pixel `x` (1 = non-zero), with
/// `pad` all-zero rows above and below so that rows `y ± d` never leave the buffer.
#[derive(Default, Debug)]
pub(crate) struct BitImage {
    pub(crate) words: usize,
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) pad: usize,
    pub(crate) data: Vec<u64>,
    /// Scratch of the AVX2 counter: the rows shifted left, then right, by the distance.
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    pub(crate) shifted: Vec<u64>,
}

impl BitImage {
    /// Sets the geometry. The buffer is zeroed only when the geometry changes (allocating
    /// only when it grows): the pad rows are never written, and every packer writes every
    /// word of every image row.
    pub(crate) fn reset(&mut self, width: usize, height: usize, pad: usize) {
        let words = width.div_ceil(64);
        let len = words * (height + 2 * pad);
        if (width, height, pad) == (self.width, self.height, self.pad) && self.data.len() == len {
            return;
        }
        self.width = width;
        self.height = height;
        self.pad = pad;
        self.words = words;
        self.data.clear();
        self.data.resize(len, 0);
    }

    /// Row `y` of the image (`0 <= y < height`), as `words` words.
    pub(crate) fn row_mut(&mut self, y: usize) -> &mut [u64] {
        let start = (y + self.pad) * self.words;
        &mut self.data[start..start + self.words]
    }

    /// Packs a grey view (non-zero = 1).
    pub(crate) fn pack(&mut self, img: &GrayView<'_>, pad: usize, kernel: Kernel) {
        self.reset(img.width(), img.height(), pad);
        #[cfg(all(target_arch = "x86_64", hlac_avx512))]
        if kernel == Kernel::Avx512 && img.width() == 64 && kernel.is_supported() {
            for y in 0..img.height() {
                let src = img.row(y);
                // SAFETY: the AVX-512 features were checked just above.
                let bits = unsafe { avx512::pack64(src) };
                self.row_mut(y)[0] = bits;
            }
            return;
        }
        #[cfg(all(target_arch = "x86_64", hlac_avx512))]
        if kernel == Kernel::Avx2 && kernel.is_supported() {
            // SAFETY: AVX2 was checked just above.
            return unsafe { avx2::pack(self, img) };
        }
        let _ = kernel;
        for y in 0..img.height() {
            let src = img.row(y);
            pack_row(src, self.row_mut(y));
        }
    }
}

/// Packs one row of bytes into bits (non-zero = 1), eight bytes at a time.
pub(crate) fn pack_row(src: &[u8], dst: &mut [u64]) {
    const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    const HIGH: u64 = 0x8080_8080_8080_8080;
    // Gathers the low bit of each byte into the top byte, byte i to bit 56 + i.
    const GATHER: u64 = 0x0102_0408_1020_4080;
    dst.fill(0);
    let mut chunks = src.chunks_exact(8);
    for (i, c) in chunks.by_ref().enumerate() {
        let mut b = [0u8; 8];
        b.copy_from_slice(c);
        let x = u64::from_le_bytes(b);
        // High bit of each byte set exactly when the byte is non-zero.
        let nz = (((x & LOW7) + LOW7) | x) & HIGH;
        let bits = ((nz >> 7).wrapping_mul(GATHER)) >> 56;
        dst[i / 8] |= bits << ((i % 8) * 8);
    }
    let base = src.len() - chunks.remainder().len();
    for (j, &v) in chunks.remainder().iter().enumerate() {
        let x = base + j;
        dst[x / 64] |= u64::from(v != 0) << (x % 64);
    }
}

/// Row `row` shifted so that bit `x` of the result is pixel `x + s` of the row (0 outside).
fn shift_row(row: &[u64], s: isize, out: &mut [u64]) {
    let n = row.len() as isize;
    let q = s.div_euclid(64);
    let r = s.rem_euclid(64) as u32;
    let word = |k: isize| -> u64 {
        if (0..n).contains(&k) {
            row[k as usize]
        } else {
            0
        }
    };
    for (k, o) in out.iter_mut().enumerate() {
        let k = k as isize + q;
        *o = if r == 0 {
            word(k)
        } else {
            (word(k) >> r) | (word(k + 1) << (64 - r))
        };
    }
}

/// Expands `$m!(p)` for the 25 patterns, so kernels are unrolled with constant indices.
macro_rules! for_each_pattern {
    ($m:ident) => {
        $m!(0);
        $m!(1);
        $m!(2);
        $m!(3);
        $m!(4);
        $m!(5);
        $m!(6);
        $m!(7);
        $m!(8);
        $m!(9);
        $m!(10);
        $m!(11);
        $m!(12);
        $m!(13);
        $m!(14);
        $m!(15);
        $m!(16);
        $m!(17);
        $m!(18);
        $m!(19);
        $m!(20);
        $m!(21);
        $m!(22);
        $m!(23);
        $m!(24);
    };
}
// For the SIMD modules; the portable kernel below uses the macro directly.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
pub(crate) use for_each_pattern;

/// Index (0..9) of a neighbour `(dy, dx)` in the 3×3 table of shifted rows.
const fn nb_index(dy: i8, dx: i8) -> usize {
    ((dy + 1) * 3 + (dx + 1)) as usize
}

/// For each pattern, the table indices of the reference pixel and its two neighbours; a
/// missing neighbour repeats the reference (AND with itself changes nothing).
const PATTERN_NB: [[usize; 3]; PATTERN_COUNT] = {
    let mut t = [[4usize; 3]; PATTERN_COUNT];
    let mut p = 0;
    while p < PATTERN_COUNT {
        let m = MASKS[p];
        let mut k = 0;
        while k < m.len() {
            t[p][k + 1] = nb_index(m[k].0, m[k].1);
            k += 1;
        }
        p += 1;
    }
    t
};

/// A cell's share of one row word.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Segment {
    cell_col: usize,
    word: usize,
    mask: u64,
}

/// Scratch of the general bit-parallel kernel.
#[derive(Default, Debug)]
pub(crate) struct GeneralScratch {
    nb: Vec<u64>,
    prod: Vec<u64>,
    segments: Vec<Segment>,
    key: (usize, usize),
}

impl GeneralScratch {
    fn prepare(&mut self, width: usize, cell_width: usize) {
        let words = width.div_ceil(64);
        self.nb.resize(9 * words, 0);
        self.prod.resize(words, 0);
        if self.key == (width, cell_width) && !self.segments.is_empty() {
            return;
        }
        self.key = (width, cell_width);
        self.segments.clear();
        for cell_col in 0..width / cell_width {
            let (start, end) = (cell_col * cell_width, (cell_col + 1) * cell_width);
            let mut x = start;
            while x < end {
                let word = x / 64;
                let stop = end.min((word + 1) * 64);
                let lo = x % 64;
                let len = stop - x;
                let mask = if len == 64 {
                    u64::MAX
                } else {
                    ((1u64 << len) - 1) << lo
                };
                self.segments.push(Segment {
                    cell_col,
                    word,
                    mask,
                });
                x = stop;
            }
        }
    }
}

/// Any geometry: rows of several words, cells of any width. `counts` is cell-major and
/// zeroed here.
pub(crate) fn counts_general(
    bits: &BitImage,
    cols: usize,
    cell_height: usize,
    distance: usize,
    scratch: &mut GeneralScratch,
    counts: &mut [u32],
) {
    let (w, h, nw) = (bits.width, bits.height, bits.words);
    let cell_width = w / cols;
    scratch.prepare(w, cell_width);
    counts.fill(0);
    let d = distance as isize;
    let GeneralScratch {
        nb, prod, segments, ..
    } = scratch;
    for y in 0..h {
        let cell_row = y / cell_height;
        for dy in -1isize..=1 {
            let ry = (y + bits.pad) as isize + dy * d;
            let row = &bits.data[ry as usize * nw..][..nw];
            for dx in -1isize..=1 {
                let idx = ((dy + 1) * 3 + dx + 1) as usize;
                shift_row(row, dx * d, &mut nb[idx * nw..][..nw]);
            }
        }
        for (p, &[a, b, c]) in PATTERN_NB.iter().enumerate() {
            for (k, pr) in prod.iter_mut().enumerate() {
                *pr = nb[a * nw + k] & nb[b * nw + k] & nb[c * nw + k];
            }
            for s in segments.iter() {
                let cell = cell_row * cols + s.cell_col;
                counts[cell * PATTERN_COUNT + p] += (prod[s.word] & s.mask).count_ones();
            }
        }
    }
}

/// Per-byte popcounts of a word (each byte 0..=8).
#[inline(always)]
fn byte_popcounts(x: u64) -> u64 {
    let x = x - ((x >> 1) & 0x5555_5555_5555_5555);
    let x = (x & 0x3333_3333_3333_3333) + ((x >> 2) & 0x3333_3333_3333_3333);
    (x + (x >> 4)) & 0x0f0f_0f0f_0f0f_0f0f
}

#[inline(always)]
fn shl(x: u64, s: usize) -> u64 {
    x.checked_shl(s as u32).unwrap_or(0)
}

#[inline(always)]
fn shr(x: u64, s: usize) -> u64 {
    x.checked_shr(s as u32).unwrap_or(0)
}

/// The common geometry, portably: 64-pixel rows (one word), 8-pixel-wide cells (one byte of
/// the word each), any cell height. Byte popcounts of a row are summed in byte lanes over up
/// to 31 rows (31 · 8 < 256) before they are spread into the counts.
pub(crate) fn counts_64x8(
    bits: &BitImage,
    cell_height: usize,
    distance: usize,
    counts: &mut [u32],
) {
    debug_assert_eq!(bits.width, 64);
    counts.fill(0);
    let d = distance;
    let rows = &bits.data;
    let cell_rows = bits.height / cell_height;
    for cy in 0..cell_rows {
        let mut acc = [0u64; PATTERN_COUNT];
        let mut pending = 0;
        let cell_counts = &mut counts[cy * 8 * PATTERN_COUNT..][..8 * PATTERN_COUNT];
        for y in cy * cell_height..(cy + 1) * cell_height {
            let ry = y + bits.pad;
            let (up, mid, down) = (rows[ry - d], rows[ry], rows[ry + d]);
            // Bit x of the neighbour at dx = -1 is pixel x - d: shift left; dx = +1 right.
            let nb = [
                shl(up, d),
                up,
                shr(up, d),
                shl(mid, d),
                mid,
                shr(mid, d),
                shl(down, d),
                down,
                shr(down, d),
            ];
            macro_rules! step {
                ($p:literal) => {
                    let [i, j, k] = PATTERN_NB[$p];
                    acc[$p] += byte_popcounts(nb[i] & nb[j] & nb[k]);
                };
            }
            for_each_pattern!(step);
            pending += 1;
            if pending == 31 {
                spread(&mut acc, cell_counts);
                pending = 0;
            }
        }
        spread(&mut acc, cell_counts);
    }
}

/// Adds byte-lane sums into the cell-major counts of one row of 8 cells, and clears them.
fn spread(acc: &mut [u64; PATTERN_COUNT], cell_counts: &mut [u32]) {
    for (p, a) in acc.iter_mut().enumerate() {
        for b in 0..8 {
            cell_counts[b * PATTERN_COUNT + p] += ((*a >> (8 * b)) & 0xff) as u32;
        }
        *a = 0;
    }
}

/// `out[i] = counts[i] as f32`, the same conversion on every path, compiled for AVX2 where a
/// SIMD kernel runs: eight conversions per instruction instead of four.
pub(crate) fn counts_to_f32(kernel: Kernel, counts: &[u32], out: &mut [f32]) {
    #[inline(always)]
    fn body(counts: &[u32], out: &mut [f32]) {
        for (o, &c) in out.iter_mut().zip(counts) {
            *o = c as f32;
        }
    }
    // A safe `#[target_feature]` function needs a newer compiler than the crate's
    // rust-version; `hlac_avx512` (Rust ≥ 1.89) marks one.
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    {
        #[target_feature(enable = "avx2")]
        fn body_avx2(counts: &[u32], out: &mut [f32]) {
            body(counts, out)
        }
        if kernel != Kernel::Portable && crate::kernel::avx2_supported() {
            // SAFETY: AVX2 was checked just above.
            return unsafe { body_avx2(counts, out) };
        }
    }
    let _ = kernel;
    body(counts, out)
}

/// Dispatches the common geometry to the chosen kernel.
pub(crate) fn counts_64x8_with(
    kernel: Kernel,
    bits: &mut BitImage,
    cell_height: usize,
    distance: usize,
    counts: &mut [u32],
) {
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    if kernel == Kernel::Avx512 && cell_height == 8 && kernel.is_supported() {
        // SAFETY: the CPU features were checked just above.
        unsafe { avx512::counts_64x8(bits, distance, counts) };
        return;
    }
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    if avx2_counts(kernel, cell_height) {
        // SAFETY: `avx2_counts` checked AVX2.
        unsafe { avx2::counts_64x8::<false>(bits, cell_height, distance, counts) };
        return;
    }
    let _ = kernel;
    counts_64x8(bits, cell_height, distance, counts);
}

/// Whether the AVX2 counter is the kernel that runs for `cell_height` (then
/// [`features_64x8_avx2`] gives the features).
pub(crate) fn avx2_counts(kernel: Kernel, cell_height: usize) -> bool {
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    if kernel == Kernel::Avx2 && avx2::fits(cell_height) && kernel.is_supported() {
        return true;
    }
    let _ = (kernel, cell_height);
    false
}

/// The common geometry's features as `f32` straight from the AVX2 counter: the values
/// [`counts_64x8_with`] and then [`counts_to_f32`] give, without the second pass. Only
/// where [`avx2_counts`] holds (asserted).
pub(crate) fn features_64x8_avx2(
    bits: &mut BitImage,
    cell_height: usize,
    distance: usize,
    out: &mut [f32],
) {
    assert!(avx2_counts(Kernel::Avx2, cell_height));
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    {
        // SAFETY: u32 and f32 have the same size and alignment, and every bit pattern is
        // valid for both; the cast slice lives for the call only.
        let as_u32 =
            unsafe { std::slice::from_raw_parts_mut(out.as_mut_ptr().cast::<u32>(), out.len()) };
        // SAFETY: the assert above checked AVX2.
        unsafe { avx2::counts_64x8::<true>(bits, cell_height, distance, as_u32) };
    }
    #[cfg(not(all(target_arch = "x86_64", hlac_avx512)))]
    let _ = (bits, distance, out);
}

// Written with intrinsics called as safe functions inside `#[target_feature]` functions,
// which needs a newer compiler than the crate's rust-version; `hlac_avx512` (Rust ≥ 1.89)
// marks one.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
#[allow(clippy::incompatible_msrv)]
mod avx2 {
    use super::{BitImage, PATTERN_NB};
    use crate::GrayView;
    use crate::masks::PATTERN_COUNT;
    use std::arch::x86_64::*;

    /// Packs every row of `img` into `bits` (already reset to its geometry).
    #[target_feature(enable = "avx2")]
    pub(super) fn pack(bits: &mut BitImage, img: &GrayView<'_>) {
        if img.width() == 64 && bits.words == 1 {
            return pack64(bits, img);
        }
        for y in 0..img.height() {
            pack_row(img.row(y), bits.row_mut(y));
        }
    }

    /// [`pack`] for 64-pixel rows, one word each: the words of the image rows are
    /// consecutive, so one loop walks them with the source rows, without a tail per row.
    #[target_feature(enable = "avx2")]
    fn pack64(bits: &mut BitImage, img: &GrayView<'_>) {
        let (h, stride) = (img.height(), img.stride());
        let data = img.data();
        let words = &mut bits.data[bits.pad..bits.pad + h];
        // Rows 0..h of 64 bytes each: the view holds (h - 1) · stride + 64 bytes.
        assert!(h == 0 || data.len() >= (h - 1) * stride + 64);
        for (y, word) in words.iter_mut().enumerate() {
            // SAFETY: bytes y · stride .. y · stride + 64 lie inside `data` (asserted above,
            // y < h).
            *word = unsafe { word64(data.as_ptr().add(y * stride)) };
        }
    }

    /// 64 bytes from `src` to a word's bits (non-zero = 1): a 32-byte compare with zero and
    /// `vpmovmskb` give the zero bytes 32 at once; their complement is the pixels set.
    ///
    /// # Safety
    ///
    /// 64 bytes are readable from `src` (no alignment needed).
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn word64(src: *const u8) -> u64 {
        let zero = _mm256_setzero_si256();
        // SAFETY: the caller's contract; loadu has no alignment need.
        let (lo, hi) = unsafe {
            (
                _mm256_loadu_si256(src.cast()),
                _mm256_loadu_si256(src.add(32).cast()),
            )
        };
        let zlo = _mm256_movemask_epi8(_mm256_cmpeq_epi8(lo, zero)) as u32;
        let zhi = _mm256_movemask_epi8(_mm256_cmpeq_epi8(hi, zero)) as u32;
        !(u64::from(zlo) | (u64::from(zhi) << 32))
    }

    /// One row of bytes to bits (non-zero = 1), a word at a time ([`word64`]); a tail
    /// shorter than a word goes through the portable packer.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn pack_row(src: &[u8], dst: &mut [u64]) {
        let full = (src.len() / 64).min(dst.len());
        for (k, word) in dst[..full].iter_mut().enumerate() {
            let chunk = &src[k * 64..k * 64 + 64];
            // SAFETY: `chunk` holds 64 bytes.
            *word = unsafe { word64(chunk.as_ptr()) };
        }
        // The tail starts on a word boundary, where the portable packer starts too.
        if full * 64 < src.len() || full < dst.len() {
            super::pack_row(&src[full * 64..], &mut dst[full..]);
        }
    }

    /// Cell heights the AVX2 counter takes: whole registers of 4 rows, and at most 28 rows
    /// so that a cell's count (≤ 8 · height) fits the byte lanes it is summed in.
    pub(super) fn fits(cell_height: usize) -> bool {
        cell_height % 4 == 0 && (4..=28).contains(&cell_height)
    }

    /// The nibble table of per-byte popcounts, for `vpshufb`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn nibble_table() -> __m256i {
        _mm256_setr_epi8(
            0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2,
            3, 3, 4,
        )
    }

    /// Sums a register's four 64-bit lanes in pairs, without a permute across its 128-bit
    /// halves (`vperm2i128` takes about three cycles on Zen 1, `vextracti128` a fraction of
    /// one: the pipes bench): qword 0 of the result holds lanes 0 + 2, qword 1 lanes 1 + 3.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn halves(v: __m256i) -> __m128i {
        _mm_add_epi8(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v))
    }

    /// Two patterns' byte counts, each summed over its four row lanes: qword 0 holds
    /// pattern `a`'s eight cell counts, qword 1 pattern `b`'s.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce2(a: __m256i, b: __m256i) -> __m128i {
        let (a, b) = (halves(a), halves(b));
        _mm_add_epi8(_mm_unpacklo_epi64(a, b), _mm_unpackhi_epi64(a, b))
    }

    /// Transposes an 8×8 byte block whose row j is pattern j's eight cell counts (two rows
    /// to a register) into cell-major order: qword c of the results (two to a register, in
    /// order) holds cell c's eight patterns.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn transpose8x8(r: [__m128i; 4]) -> [__m128i; 4] {
        // Interleave a register's two rows byte by byte: word c = cell c of two patterns.
        let zip = _mm_setr_epi8(0, 8, 1, 9, 2, 10, 3, 11, 4, 12, 5, 13, 6, 14, 7, 15);
        let y = r.map(|v| _mm_shuffle_epi8(v, zip));
        // Dword: a cell's four patterns; cells 0–3 in the low results, 4–7 in the high.
        let (e0, e1) = (
            _mm_unpacklo_epi16(y[0], y[1]),
            _mm_unpackhi_epi16(y[0], y[1]),
        );
        let (f0, f1) = (
            _mm_unpacklo_epi16(y[2], y[3]),
            _mm_unpackhi_epi16(y[2], y[3]),
        );
        [
            _mm_unpacklo_epi32(e0, f0),
            _mm_unpackhi_epi32(e0, f0),
            _mm_unpacklo_epi32(e1, f1),
            _mm_unpackhi_epi32(e1, f1),
        ]
    }

    /// Fills `shifted` with the image's rows shifted by `d` (pad rows included), the left
    /// shifts first and then the right ones: bit x of a left-shifted row is pixel x - d (the
    /// neighbour at dx = -1), of a right-shifted one pixel x + d. Shifts of 64 or more give
    /// 0, as the portable shl/shr.
    #[target_feature(enable = "avx2")]
    fn shift_rows(rows: &[u64], d: usize, shifted: &mut Vec<u64>) {
        let n = rows.len();
        shifted.resize(2 * n, 0);
        let (left, right) = shifted.split_at_mut(n);
        let count = _mm_set_epi64x(0, d as i64);
        let whole = n / 4 * 4;
        for k in (0..whole).step_by(4) {
            // SAFETY: words k..k + 4 lie inside `rows`, `left` and `right` (k + 4 <= n).
            unsafe {
                let v = _mm256_loadu_si256(rows.as_ptr().add(k).cast());
                _mm256_storeu_si256(left.as_mut_ptr().add(k).cast(), _mm256_sll_epi64(v, count));
                _mm256_storeu_si256(right.as_mut_ptr().add(k).cast(), _mm256_srl_epi64(v, count));
            }
        }
        for k in whole..n {
            left[k] = super::shl(rows[k], d);
            right[k] = super::shr(rows[k], d);
        }
    }

    /// Pattern `P`'s byte counts over `blocks` registers of four rows (byte b of lane l:
    /// cell column b, rows l, l + 4, … of the cell). `nb[q]` points at the first row of
    /// neighbour q = 3 (dy + 1) + (dx + 1): the neighbours are read from memory, where they
    /// are formed once an image, rather than held in registers. `B`, when not 0, is
    /// `blocks` known when compiling, so that the loop unrolls.
    ///
    /// # Safety
    ///
    /// `4 · blocks` rows are readable from each pointer of `nb`.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn pattern<const P: usize, const B: usize>(
        nb: &[*const u64; 9],
        blocks: usize,
    ) -> __m256i {
        let [_, a, b] = PATTERN_NB[P];
        let (table, low) = (nibble_table(), _mm256_set1_epi8(0x0f));
        let blocks = if B == 0 { blocks } else { B };
        let mut c = _mm256_setzero_si256();
        for r in 0..blocks {
            // SAFETY: the rows read are in range (the caller's contract).
            let row = |q: usize| unsafe { _mm256_loadu_si256(nb[q].add(4 * r).cast()) };
            let mut v = row(4);
            // A missing neighbour repeats the reference (index 4): no AND for it.
            if a != 4 {
                v = _mm256_and_si256(v, row(a));
            }
            if b != 4 {
                v = _mm256_and_si256(v, row(b));
            }
            let lo = _mm256_and_si256(v, low);
            let hi = _mm256_and_si256(_mm256_srli_epi16::<4>(v), low);
            c = _mm256_add_epi8(
                c,
                _mm256_add_epi8(
                    _mm256_shuffle_epi8(table, lo),
                    _mm256_shuffle_epi8(table, hi),
                ),
            );
        }
        c
    }

    /// The common geometry: 64-pixel rows, 8-pixel-wide cells, [`fits`] cell heights. A
    /// register holds four rows; each pattern is an AND of three shifted registers whose
    /// byte popcounts (one byte = one cell's 8 pixels) are summed in byte lanes over the
    /// cell's rows, then across the four lanes, then transposed to cell-major order.
    ///
    /// One pattern at a time over all of a cell row's registers, with the shifted rows read
    /// from memory (`shifted`, formed once an image): so a pattern's count is final before
    /// the next starts, and few registers are spilled. Holding all 25 patterns' counts and
    /// the nine neighbours at once, as this counter did before, needs about twice the 16
    /// registers: its spills and reloads were a quarter of its loop's instructions, and
    /// Zen 1 stores one 128-bit half a cycle.
    ///
    /// With `AS_F32`, each count is written as the bits of the `f32` it converts to (exact:
    /// counts are small integers), so `counts` can be a cast `f32` buffer and the features
    /// need no second pass over it.
    #[target_feature(enable = "avx2")]
    pub(super) fn counts_64x8<const AS_F32: bool>(
        bits: &mut BitImage,
        cell_height: usize,
        distance: usize,
        counts: &mut [u32],
    ) {
        // The paper's 8-row cells with their loops unrolled; other heights loop.
        if cell_height == 8 {
            counts_64x8_blocks::<AS_F32, 2>(bits, cell_height, distance, counts)
        } else {
            counts_64x8_blocks::<AS_F32, 0>(bits, cell_height, distance, counts)
        }
    }

    /// [`counts_64x8`] with `B` registers of four rows to a cell row (0: from the cell
    /// height, when running).
    #[target_feature(enable = "avx2")]
    fn counts_64x8_blocks<const AS_F32: bool, const B: usize>(
        bits: &mut BitImage,
        cell_height: usize,
        distance: usize,
        counts: &mut [u32],
    ) {
        let (d, h) = (distance, cell_height);
        let BitImage {
            data: rows,
            shifted,
            ..
        } = bits;
        let cell_rows = bits.height / h;
        assert!(fits(h) && bits.width == 64 && bits.words == 1 && bits.pad >= d);
        assert!(rows.len() >= bits.height + 2 * bits.pad);
        assert!(counts.len() >= cell_rows * 8 * PATTERN_COUNT);
        shift_rows(rows, d, shifted);
        let (left, right) = shifted.split_at(rows.len());
        let img = [left.as_ptr(), rows.as_ptr(), right.as_ptr()];
        for cy in 0..cell_rows {
            let y = cy * h + bits.pad;
            // Neighbour q's rows: image dx = q % 3 - 1, from row y + (q / 3 - 1) · d.
            let nb: [*const u64; 9] =
                std::array::from_fn(|q| img[q % 3].wrapping_add(y + (q / 3) * d - d));
            macro_rules! counts {
                ($($p:literal),*) => {
                    // SAFETY: rows y - d .. y + d + h of each image lie inside it: y + h <=
                    // height + pad, and the image has pad >= d zero rows on each side
                    // (asserted above); the shifted images have the same rows.
                    [$(unsafe { pattern::<$p, B>(&nb, h / 4) }),*]
                };
            }
            let out = &mut counts[cy * 8 * PATTERN_COUNT..][..8 * PATTERN_COUNT];
            // Patterns 8m..8m + 8 of the eight cells, widened to u32; each group is
            // finished before the next is counted.
            let groups = |m: usize| match m {
                0 => counts!(0, 1, 2, 3, 4, 5, 6, 7),
                1 => counts!(8, 9, 10, 11, 12, 13, 14, 15),
                _ => counts!(16, 17, 18, 19, 20, 21, 22, 23),
            };
            for m in 0..3 {
                let c = groups(m);
                let pairs = [
                    reduce2(c[0], c[1]),
                    reduce2(c[2], c[3]),
                    reduce2(c[4], c[5]),
                    reduce2(c[6], c[7]),
                ];
                for (k, v) in transpose8x8(pairs).into_iter().enumerate() {
                    let (mut lo, mut hi) = (
                        _mm256_cvtepu8_epi32(v),
                        _mm256_cvtepu8_epi32(_mm_unpackhi_epi64(v, v)),
                    );
                    if AS_F32 {
                        lo = _mm256_castps_si256(_mm256_cvtepi32_ps(lo));
                        hi = _mm256_castps_si256(_mm256_cvtepi32_ps(hi));
                    }
                    let b = 2 * k;
                    let (o0, o1) = (b * PATTERN_COUNT + 8 * m, (b + 1) * PATTERN_COUNT + 8 * m);
                    // SAFETY: eight u32 at o0 and at o1, both within the cell row's 200
                    // values (o1 + 8 <= 7 · 25 + 24 < 200).
                    unsafe {
                        _mm256_storeu_si256(out[o0..o0 + 8].as_mut_ptr().cast(), lo);
                        _mm256_storeu_si256(out[o1..o1 + 8].as_mut_ptr().cast(), hi);
                    }
                }
            }
            // Pattern 24, the 25th: its four lanes summed, in the low qword.
            let [c24] = counts!(24);
            let last = halves(c24);
            let last = _mm_add_epi8(last, _mm_unpackhi_epi64(last, last));
            let last = _mm_cvtsi128_si64(last) as u64;
            for b in 0..8 {
                let c = ((last >> (8 * b)) & 0xff) as u32;
                out[b * PATTERN_COUNT + 24] = if AS_F32 { (c as f32).to_bits() } else { c };
            }
        }
    }
}

// AVX-512 intrinsics are stable since Rust 1.89; build.rs sets `hlac_avx512` only there.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
#[allow(clippy::incompatible_msrv)]
mod avx512 {
    #[allow(unused_imports)]
    use super::for_each_pattern;
    use super::{BitImage, PATTERN_NB};
    use crate::masks::PATTERN_COUNT;
    use std::arch::x86_64::*;

    /// One 64-pixel row of bytes to 64 bits (non-zero = 1).
    #[target_feature(enable = "avx512f,avx512bw")]
    pub(super) fn pack64(src: &[u8]) -> u64 {
        assert!(src.len() >= 64);
        // SAFETY: 64 readable bytes were checked just above; loadu has no alignment need.
        let v = unsafe { _mm512_loadu_si512(src.as_ptr().cast()) };
        _mm512_test_epi8_mask(v, v)
    }

    /// Eight rows per register (lane i = row i of a cell row): the pattern is a three-way
    /// AND (`vpternlogq`), `vpopcntb` counts each byte (= cell segment), `vpermb` transposes
    /// the 8×8 bytes so that `vpsadbw` sums each cell's eight rows into one lane.
    #[target_feature(enable = "avx512f,avx512bw,avx512bitalg,avx512vbmi")]
    pub(super) fn counts_64x8(bits: &BitImage, distance: usize, counts: &mut [u32]) {
        let d = distance;
        let rows = &bits.data;
        let cell_rows = bits.height / 8;
        assert!(bits.width == 64 && bits.height % 8 == 0 && bits.pad >= d);
        assert!(rows.len() >= bits.height + 2 * bits.pad);
        assert!(counts.len() >= cell_rows * 8 * PATTERN_COUNT);
        let shift = _mm512_set1_epi64(d as i64);
        let mut idx = [0u8; 64];
        for (j, v) in idx.iter_mut().enumerate() {
            *v = ((j % 8) * 8 + j / 8) as u8;
        }
        // SAFETY: 64 bytes read from a 64-byte array.
        let transpose = unsafe { _mm512_loadu_si512(idx.as_ptr().cast()) };
        let zero = _mm512_setzero_si512();
        let mut tmp = [0u32; PATTERN_COUNT * 8];
        for cy in 0..cell_rows {
            let ry = cy * 8 + bits.pad;
            // SAFETY: rows ry - d .. ry + d + 8 lie inside `rows` (asserted above: the image
            // has `pad >= d` zero rows on each side).
            let (up, mid, down) = unsafe {
                (
                    _mm512_loadu_si512(rows.as_ptr().add(ry - d).cast()),
                    _mm512_loadu_si512(rows.as_ptr().add(ry).cast()),
                    _mm512_loadu_si512(rows.as_ptr().add(ry + d).cast()),
                )
            };
            let nb = [
                _mm512_sllv_epi64(up, shift),
                up,
                _mm512_srlv_epi64(up, shift),
                _mm512_sllv_epi64(mid, shift),
                mid,
                _mm512_srlv_epi64(mid, shift),
                _mm512_sllv_epi64(down, shift),
                down,
                _mm512_srlv_epi64(down, shift),
            ];
            macro_rules! step {
                ($p:literal) => {
                    let [i, j, k] = PATTERN_NB[$p];
                    let v = _mm512_ternarylogic_epi64::<0x80>(nb[i], nb[j], nb[k]);
                    let c = _mm512_popcnt_epi8(v);
                    let t = _mm512_permutexvar_epi8(transpose, c);
                    let s = _mm512_sad_epu8(t, zero);
                    let s32 = _mm512_cvtepi64_epi32(s);
                    // SAFETY: 8 u32 written at tmp[p * 8..p * 8 + 8], inside the array.
                    unsafe { _mm256_storeu_si256(tmp.as_mut_ptr().add($p * 8).cast(), s32) };
                };
            }
            super::for_each_pattern!(step);
            let out = &mut counts[cy * 8 * PATTERN_COUNT..][..8 * PATTERN_COUNT];
            for b in 0..8 {
                for p in 0..PATTERN_COUNT {
                    out[b * PATTERN_COUNT + p] = tmp[p * 8 + b];
                }
            }
        }
    }
}
