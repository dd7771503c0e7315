//! Removal of small connected components from a binary mask, by runs: each row's runs of
//! object pixels are joined (union-find) with the 8-connected runs of the row above, so the
//! cost is in runs, not pixels.

/// A run of object pixels `[start, end)` in `row`.
#[derive(Clone, Copy, Debug)]
struct Run {
    row: u32,
    start: u32,
    end: u32,
}

/// Reusable buffers.
#[derive(Default, Debug, Clone)]
pub(crate) struct Components {
    runs: Vec<Run>,
    parent: Vec<u32>,
    area: Vec<u32>,
    /// Per root: whether its component reaches the image border.
    outside: Vec<bool>,
    /// One row's pixels as bits ([`row_bits`]).
    bits: Vec<u64>,
    /// Per row of a narrow mask, its background and the part reached from the border
    /// ([`Components::reach_border`]), and its holes.
    bg: Vec<u64>,
    reach: Vec<u64>,
    holes: Vec<u64>,
}

/// The high bit of every byte of a word.
const HIGH: u64 = 0x8080_8080_8080_8080;

/// The high bit of every byte of `w` that is an object pixel: non-zero, or with `invert`
/// zero. Per byte, `(b & 0x7f) + 0x7f` sets the high bit for any non-zero low bits and
/// never carries into the next byte.
#[inline(always)]
fn object_bytes(w: u64, invert: bool) -> u64 {
    const LOW: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    let nonzero = (((w & LOW) + LOW) | w) & HIGH;
    if invert { !nonzero & HIGH } else { nonzero }
}

/// The first column from `x` on whose pixel is object (`want`) or not (`!want`), or the
/// row's end: eight pixels a step.
#[inline(always)]
pub(crate) fn next_change(row: &[u8], mut x: usize, want: bool, invert: bool) -> usize {
    while let Some(bytes) = row.get(x..x + 8) {
        let w = u64::from_le_bytes(bytes.try_into().unwrap_or([0; 8]));
        let on = object_bytes(w, invert);
        let hits = if want { on } else { !on & HIGH };
        if hits != 0 {
            // Little-endian: the first pixel is the lowest byte.
            return x + (hits.trailing_zeros() / 8) as usize;
        }
        x += 8;
    }
    while x < row.len() && ((row[x] != 0) != invert) != want {
        x += 1;
    }
    x
}

/// Multiplying the high bits of a word's bytes (bit `8j + 7`) by this gathers them into its
/// top byte (bit `56 + j`): no two partial products meet there, so nothing carries into it.
const GATHER: u64 = 0x0002_0408_1020_4081;

/// The object pixels of `row` as bits: bit `x % 64` of word `x / 64` for pixel `x`, object
/// where non-zero (or with `invert` zero); 64 pixels a step with SSE2, else eight.
fn row_bits(row: &[u8], invert: bool, out: &mut Vec<u64>) {
    out.clear();
    out.extend(row.chunks(64).map(|block| block_bits(block, invert)));
}

/// [`row_bits`] of at most 64 pixels, built in a register.
#[inline(always)]
fn block_bits(block: &[u8], invert: bool) -> u64 {
    #[cfg(target_arch = "x86_64")]
    if let Ok(b) = <&[u8; 64]>::try_from(block) {
        return block_bits_sse2(b, invert);
    }
    let mut word = 0u64;
    let mut chunks = block.chunks_exact(8);
    for (k, c) in chunks.by_ref().enumerate() {
        let w = u64::from_le_bytes(c.try_into().unwrap_or([0; 8]));
        word |= (object_bytes(w, invert).wrapping_mul(GATHER) >> 56) << (8 * k);
    }
    let base = block.len() - chunks.remainder().len();
    for (j, &v) in chunks.remainder().iter().enumerate() {
        word |= u64::from((v != 0) != invert) << (base + j);
    }
    word
}

/// [`block_bits`] of 64 pixels with SSE2, which every x86-64 CPU has: a compare and a
/// byte mask per 16 pixels.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn block_bits_sse2(block: &[u8; 64], invert: bool) -> u64 {
    use std::arch::x86_64::{
        __m128i, _mm_cmpeq_epi8, _mm_loadu_si128, _mm_movemask_epi8, _mm_setzero_si128,
    };
    let mut zero_bits = 0u64;
    for (k, c) in block.chunks_exact(16).enumerate() {
        // SAFETY: SSE2 is part of x86-64; the load reads the 16 bytes of `c`.
        let m = unsafe {
            let v = _mm_loadu_si128(c.as_ptr().cast::<__m128i>());
            _mm_movemask_epi8(_mm_cmpeq_epi8(v, _mm_setzero_si128()))
        };
        zero_bits |= u64::from(m as u16) << (16 * k);
    }
    if invert { zero_bits } else { !zero_bits }
}

/// The first pixel from `x` on whose bit (of [`row_bits`]) is `want`, or `len` (the row's
/// length) when there is none.
#[inline(always)]
fn next_bit(bits: &[u64], x: usize, want: bool, len: usize) -> usize {
    let mut i = x / 64;
    let Some(&first) = bits.get(i) else {
        return len;
    };
    let flip = |w: u64| if want { w } else { !w };
    let mut word = flip(first) & (!0u64 << (x % 64));
    loop {
        if word != 0 {
            // Bits past the row's end are clear, so their complement stops at `len`.
            return (i * 64 + word.trailing_zeros() as usize).min(len);
        }
        i += 1;
        match bits.get(i) {
            Some(&w) => word = flip(w),
            None => return len,
        }
    }
}

/// The runs of `b` (bits) that hold a bit of `seeds` (a subset of `b`), whole: from each
/// seed up to its run's end by one add (the carry runs through the run), and down to its
/// start by five doubling steps.
#[inline(always)]
fn runs_through(seeds: u64, b: u64) -> u64 {
    let mut x = seeds | ((b.wrapping_add(seeds) ^ b) & b);
    let mut g = b;
    for k in [1, 2, 4, 8, 16, 32] {
        x |= g & (x >> k);
        g &= g >> k;
    }
    x
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

impl Components {
    /// Clears the 8-connected components of `mask` (row `y` at `mask[y * stride + offset..]`,
    /// `width` pixels, non-zero = object) whose area is below `min_fraction` of the largest
    /// one's. Returns the area kept.
    pub(crate) fn keep_large(
        &mut self,
        mask: &mut [u8],
        width: usize,
        height: usize,
        stride: usize,
        offset: usize,
        min_fraction: f32,
    ) -> usize {
        self.runs.clear();
        self.parent.clear();
        let mut prev = 0..0;
        for y in 0..height {
            let row = &mask[y * stride + offset..][..width];
            let first = self.runs.len();
            let mut x = next_change(row, 0, true, false);
            while x < width {
                let start = x;
                x = next_change(row, x, false, false);
                self.push_run(y, start, x, prev.clone());
                x = next_change(row, x, true, false);
            }
            prev = first..self.runs.len();
        }
        self.roots_and_areas();
        let largest = self.area.iter().copied().max().unwrap_or(0);
        let min_area = (largest as f32 * min_fraction).ceil() as u32;
        let mut kept = 0;
        for i in 0..self.runs.len() {
            let root = self.parent[i] as usize;
            let r = self.runs[i];
            if self.area[root] < min_area {
                let row = &mut mask[r.row as usize * stride + offset..][..width];
                row[r.start as usize..r.end as usize].fill(0);
            } else {
                kept += (r.end - r.start) as usize;
            }
        }
        kept
    }
}

impl Components {
    /// Labels the 8-connected components of `mask` (packed, `width` × `height`, non-zero =
    /// object, or with `invert` zero = object): runs, their roots and each root's area.
    fn label(&mut self, mask: &[u8], width: usize, height: usize, invert: bool) {
        // The row as bits once: each run's ends are then a bit search away.
        self.label_bits(width, height, |y, bits| {
            row_bits(&mask[y * width..][..width], invert, bits)
        });
    }

    /// [`Self::label`] of the mask whose row `y`, as [`row_bits`] gives it (no bit set at
    /// or past `width`), `row(y, bits)` writes into `bits`.
    #[inline(always)]
    fn label_bits(
        &mut self,
        width: usize,
        height: usize,
        mut row: impl FnMut(usize, &mut Vec<u64>),
    ) {
        self.runs.clear();
        self.parent.clear();
        let mut prev = 0..0;
        let mut bits = std::mem::take(&mut self.bits);
        for y in 0..height {
            row(y, &mut bits);
            let first = self.runs.len();
            let mut x = next_bit(&bits, 0, true, width);
            while x < width {
                let start = x;
                x = next_bit(&bits, x, false, width);
                self.push_run(y, start, x, prev.clone());
                x = next_bit(&bits, x, true, width);
            }
            prev = first..self.runs.len();
        }
        self.bits = bits;
        self.roots_and_areas();
    }

    /// Adds the run `start..end` of row `y` and joins it with the runs `above` (of the row
    /// above) that touch it, diagonals included.
    #[inline(always)]
    fn push_run(&mut self, y: usize, start: usize, end: usize, above: std::ops::Range<usize>) {
        let id = self.runs.len() as u32;
        self.runs.push(Run {
            row: y as u32,
            start: start as u32,
            end: end as u32,
        });
        self.parent.push(id);
        for j in above {
            let r = self.runs[j];
            if r.end + 1 > start as u32 && r.start < end as u32 + 1 {
                let (a, b) = (find(&mut self.parent, j as u32), find(&mut self.parent, id));
                if a != b {
                    let (lo, hi) = (a.min(b), a.max(b));
                    self.parent[hi as usize] = lo;
                }
            }
        }
    }

    /// Points every run at its root and sums each root's area.
    fn roots_and_areas(&mut self) {
        self.area.clear();
        self.area.resize(self.runs.len(), 0);
        for i in 0..self.runs.len() {
            let root = find(&mut self.parent, i as u32) as usize;
            self.parent[i] = root as u32;
            self.area[root] += self.runs[i].end - self.runs[i].start;
        }
    }

    /// Keeps only the largest 8-connected object component of the packed `mask` (the first
    /// in raster order among equals); returns its area.
    pub(crate) fn keep_largest(&mut self, mask: &mut [u8], width: usize, height: usize) -> usize {
        self.label(mask, width, height, false);
        let mut best = (0u32, usize::MAX);
        for (i, &a) in self.area.iter().enumerate() {
            if a > best.0 {
                best = (a, i);
            }
        }
        for i in 0..self.runs.len() {
            if self.parent[i] as usize != best.1 {
                let r = self.runs[i];
                mask[r.row as usize * width..][r.start as usize..r.end as usize].fill(0);
            }
        }
        best.0 as usize
    }

    /// Fills the holes of the packed `mask` (background components that touch no image
    /// border) of area at most `max_area`; returns the pixels filled.
    ///
    /// Masks up to 64 pixels wide (the survey's and the fine mask's) first find the
    /// background reachable from the border with one word a row ([`Self::reach_border`]):
    /// most masks have no hole, and then nothing is labelled. Holes there are labelled
    /// alone; they are exactly the background components that touch no border, so the
    /// areas and the pixels filled are those of labelling the whole background.
    pub(crate) fn fill_holes(
        &mut self,
        mask: &mut [u8],
        width: usize,
        height: usize,
        max_area: f32,
    ) -> usize {
        if (1..=64).contains(&width) && height > 0 {
            if !self.reach_border(mask, width, height) {
                return 0;
            }
            // The holes, one word a row (no bit past `width`: `reach` lies in `bg`),
            // labelled as objects.
            self.holes.clear();
            let rows = self.bg.iter().zip(&self.reach);
            self.holes.extend(rows.map(|(&bg, &reach)| bg & !reach));
            let holes = std::mem::take(&mut self.holes);
            self.label_bits(width, height, |y, bits| {
                bits.clear();
                bits.push(holes[y]);
            });
            self.holes = holes;
            let mut filled = 0;
            for i in 0..self.runs.len() {
                if self.area[self.parent[i] as usize] as f32 <= max_area {
                    let r = self.runs[i];
                    mask[r.row as usize * width..][r.start as usize..r.end as usize].fill(1);
                    filled += (r.end - r.start) as usize;
                }
            }
            return filled;
        }
        self.fill_holes_by_labels(mask, width, height, max_area)
    }

    /// Background pixels of the packed `mask` (`width` <= 64) reachable from the image
    /// border through 8-connected background, as one word a row in `reach` (the background
    /// in `bg`). Returns whether some background is not reachable (a hole).
    ///
    /// Sweeps down and up the rows, each row taking the background next to (or diagonal
    /// to) the reached pixels of the row before and then the whole background runs those
    /// touch, until an upward sweep adds nothing: the downward sweep before it left nothing
    /// to add going down, so then nothing is left to add at all.
    fn reach_border(&mut self, mask: &[u8], width: usize, height: usize) -> bool {
        let full = u64::MAX >> (64 - width);
        self.bg.clear();
        self.bg.extend(
            mask[..width * height]
                .chunks_exact(width)
                .map(|r| block_bits(r, true)),
        );
        let edges = 1 | (1 << (width - 1));
        self.reach.clear();
        self.reach.extend(self.bg.iter().enumerate().map(|(y, &b)| {
            let seeds = if y == 0 || y + 1 == height {
                full
            } else {
                edges
            };
            runs_through(b & seeds, b)
        }));
        // Row `r` (background `b`) after the reached row `from` next to it; most rows of a
        // later sweep gain nothing, and skip the fill.
        let step = |r: u64, from: u64, b: u64| {
            let new = (from | (from << 1) | (from >> 1)) & b & !r;
            if new == 0 {
                r
            } else {
                runs_through(r | new, b)
            }
        };
        let (bg, reach) = (&self.bg, &mut self.reach);
        loop {
            for y in 1..height {
                reach[y] = step(reach[y], reach[y - 1], bg[y]);
            }
            let mut changed = false;
            for y in (0..height - 1).rev() {
                let r = step(reach[y], reach[y + 1], bg[y]);
                changed |= r != reach[y];
                reach[y] = r;
            }
            if !changed {
                break;
            }
        }
        bg.iter().zip(reach.iter()).any(|(&b, &r)| b & !r != 0)
    }

    /// [`Self::fill_holes`] by labelling the whole background: any width.
    fn fill_holes_by_labels(
        &mut self,
        mask: &mut [u8],
        width: usize,
        height: usize,
        max_area: f32,
    ) -> usize {
        self.label(mask, width, height, true);
        // Roots that reach the border are the outside, not holes.
        let outside = &mut self.outside;
        outside.clear();
        outside.resize(self.runs.len(), false);
        for (i, r) in self.runs.iter().enumerate() {
            if r.row == 0 || r.row as usize + 1 == height || r.start == 0 || r.end as usize == width
            {
                outside[self.parent[i] as usize] = true;
            }
        }
        let mut filled = 0;
        for i in 0..self.runs.len() {
            let root = self.parent[i] as usize;
            if !outside[root] && self.area[root] as f32 <= max_area {
                let r = self.runs[i];
                mask[r.row as usize * width..][r.start as usize..r.end as usize].fill(1);
                filled += (r.end - r.start) as usize;
            }
        }
        filled
    }
}

/// `n` random mask pixels (0 or 1), each object with probability `density` eighths: the
/// masks of the proptests here and in the chamfer's.
#[cfg(test)]
pub(crate) fn random_mask(n: usize, density: u32, seed: u64) -> Vec<u8> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = copycat_base::splitmix64(s);
            u8::from((s % 8) < u64::from(density))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// The word-at-a-time scan finds the same change as a pixel-at-a-time one, for any
        /// byte values (non-zero is object) and either polarity.
        #[test]
        fn next_change_equals_the_plain_scan(
            row in proptest::collection::vec(prop_oneof![Just(0u8), Just(1u8), any::<u8>()], 0..80),
            from in 0usize..90,
            want: bool,
            invert: bool,
        ) {
            let from = from.min(row.len());
            let plain = (from..row.len())
                .find(|&x| ((row[x] != 0) != invert) == want)
                .unwrap_or(row.len());
            prop_assert_eq!(next_change(&row, from, want, invert), plain);
        }

        /// The bit searches find the same change as a pixel-at-a-time scan.
        #[test]
        fn next_bit_equals_the_plain_scan(
            row in proptest::collection::vec(prop_oneof![Just(0u8), Just(1u8), any::<u8>()], 0..200),
            from in 0usize..210,
            want: bool,
            invert: bool,
        ) {
            let from = from.min(row.len());
            let plain = (from..row.len())
                .find(|&x| ((row[x] != 0) != invert) == want)
                .unwrap_or(row.len());
            let mut bits = Vec::new();
            row_bits(&row, invert, &mut bits);
            prop_assert_eq!(next_bit(&bits, from, want, row.len()), plain);
        }

        /// Labelling by bits gives the runs, roots and areas of labelling by byte scans.
        #[test]
        fn labels_from_bits_are_those_from_byte_scans(
            w in 1usize..150,
            h in 1usize..12,
            cells in proptest::collection::vec(prop_oneof![3 => Just(0u8), 2 => Just(1u8), 1 => any::<u8>()], 1800),
            invert: bool,
        ) {
            let mask = &cells[..w * h];
            let mut c = Components::default();
            c.label(mask, w, h, invert);
            let mut want = Components::default();
            want.label_by_scans(mask, w, h, invert);
            let runs = |c: &Components| c.runs.iter().map(|r| (r.row, r.start, r.end)).collect::<Vec<_>>();
            prop_assert_eq!(runs(&c), runs(&want));
            prop_assert_eq!(&c.parent, &want.parent);
            prop_assert_eq!(&c.area, &want.area);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

        /// Narrow masks' holes found from the border give the mask and the count that
        /// labelling the whole background gives, whatever the holes' sizes and the limit.
        #[test]
        fn holes_from_the_border_are_those_of_the_labels(
            w in 1usize..=64,
            h in 1usize..40,
            density in 1u32..8,
            max_area in 0.0f32..40.0,
            seed in any::<u64>(),
        ) {
            let mask = random_mask(w * h, density, seed);
            let (mut a, mut b) = (mask.clone(), mask);
            let mut c = Components::default();
            let got = c.fill_holes(&mut a, w, h, max_area);
            let want = Components::default().fill_holes_by_labels(&mut b, w, h, max_area);
            prop_assert_eq!(got, want);
            prop_assert_eq!(a, b);
        }

        /// Whole runs through seeds, as a pixel walk finds them.
        #[test]
        fn runs_through_seeds_are_the_plain_runs(b: u64, pick: u64) {
            let seeds = b & pick;
            let mut want = 0u64;
            for i in 0..64 {
                if (seeds >> i) & 1 == 1 {
                    let (mut lo, mut hi) = (i, i);
                    while lo > 0 && (b >> (lo - 1)) & 1 == 1 { lo -= 1; }
                    while hi < 63 && (b >> (hi + 1)) & 1 == 1 { hi += 1; }
                    for j in lo..=hi { want |= 1 << j; }
                }
            }
            prop_assert_eq!(runs_through(seeds, b), want);
        }
    }

    impl Components {
        /// [`Components::label`] finding runs with [`next_change`], as it did.
        fn label_by_scans(&mut self, mask: &[u8], width: usize, height: usize, invert: bool) {
            self.runs.clear();
            self.parent.clear();
            let mut prev = 0..0;
            for y in 0..height {
                let row = &mask[y * width..][..width];
                let first = self.runs.len();
                let mut x = next_change(row, 0, true, invert);
                while x < width {
                    let start = x;
                    x = next_change(row, x, false, invert);
                    self.push_run(y, start, x, prev.clone());
                    x = next_change(row, x, true, invert);
                }
                prev = first..self.runs.len();
            }
            self.roots_and_areas();
        }
    }

    #[test]
    fn small_blobs_go_large_ones_stay() {
        let (w, h) = (12, 6);
        let mut m = vec![0u8; w * h];
        // A 4×4 block (16), a diagonal neighbour pixel joining it, a far 1-pixel speck.
        for y in 1..5 {
            for x in 1..5 {
                m[y * w + x] = 1;
            }
        }
        m[5 * w + 5] = 1;
        m[w + 10] = 1;
        let mut c = Components::default();
        let kept = c.keep_large(&mut m, w, h, w, 0, 0.2);
        assert_eq!(kept, 17);
        assert_eq!(m[w + 10], 0);
        assert_eq!(m[5 * w + 5], 1);
    }

    #[test]
    fn the_largest_component_stays_and_small_holes_fill() {
        let (w, h) = (10, 8);
        let mut m = vec![0u8; w * h];
        // A 6×6 ring with a 1-pixel hole and a 2×2 hole, and a far 2-pixel blob.
        for y in 1..7 {
            for x in 1..7 {
                m[y * w + x] = 1;
            }
        }
        m[2 * w + 2] = 0;
        for y in 4..6 {
            for x in 4..6 {
                m[y * w + x] = 0;
            }
        }
        m[w + 9] = 1;
        m[2 * w + 9] = 1;
        let mut c = Components::default();
        assert_eq!(c.keep_largest(&mut m, w, h), 31);
        assert_eq!(m[w + 9], 0);
        assert_eq!(c.fill_holes(&mut m, w, h, 1.0), 1);
        assert_eq!(m[2 * w + 2], 1);
        assert_eq!(m[4 * w + 4], 0, "a hole larger than max_area stays");
        assert_eq!(c.fill_holes(&mut m, w, h, 4.0), 4);
        assert_eq!(m.iter().filter(|&&v| v == 1).count(), 36);
    }
}
