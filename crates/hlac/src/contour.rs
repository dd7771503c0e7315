//! Contour extraction: a binary image of fixed line width (1 pixel) and fixed edge value
//! (1), independent of lighting and skin tone.
//!
//! The operator, on the reduced grey image:
//!
//! 1. **Segmentation.** Otsu's threshold on the image's histogram splits it into two
//!    classes. The class holding most of the image border is the background (so a bright
//!    object on a dark background and a dark one on a light background both work). If the
//!    two class means differ by less than [`ContourConfig::min_contrast`] there is no object:
//!    the contour is empty and so are the features.
//!    Object components (8-connected) smaller than [`ContourConfig::min_component`] of the
//!    largest are dropped (specks, a shaded corner).
//! 2. **Silhouette.** Object pixels with at least one 4-neighbour in the background: an
//!    8-connected line one pixel wide, inside the object. Outside the image the object is
//!    taken to continue (edge replication), so an object leaving the image (a forearm) gets
//!    no line along the image edge.
//! 3. **Internal edges** (optional). Inside the object (pixels whose eight neighbours are
//!    all object), Sobel gradient magnitudes of at least
//!    [`ContourConfig::edge_ratio`] × the object/background contrast (a step of the full
//!    contrast gives 1.0), thinned to one pixel by non-maximum suppression across the edge.
//!    These are the discontinuities a finger lying over the palm makes. Both thresholds are
//!    relative to the contrast Otsu measured, so a brighter light or a darker skin changes
//!    neither the silhouette nor which internal edges are kept.

use crate::components::Components;
use crate::{GrayView, HlacError};

/// Parameters of the contour operator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContourConfig {
    /// Draw internal edges as well as the silhouette.
    pub internal_edges: bool,
    /// Internal-edge threshold: gradient magnitude as a fraction of the object/background
    /// contrast (0 < ratio ≤ 4; the default 0.35).
    pub edge_ratio: f32,
    /// Smallest difference of the two Otsu class means (grey levels) that counts as an
    /// object; below it the image is taken as empty (default 12).
    pub min_contrast: u8,
    /// Object components (8-connected) smaller than this fraction of the largest are
    /// dropped before the contour is drawn: specks, shading in a corner (default 0.05).
    pub min_component: f32,
}

impl Default for ContourConfig {
    fn default() -> Self {
        Self {
            internal_edges: true,
            edge_ratio: 0.35,
            min_contrast: 12,
            min_component: 0.05,
        }
    }
}

impl ContourConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), HlacError> {
        if !(self.edge_ratio > 0.0 && self.edge_ratio <= 4.0) {
            return Err(HlacError::InvalidConfig {
                field: "ContourConfig.edge_ratio",
                value: self.edge_ratio.to_string(),
                reason: "must be in (0, 4]",
            });
        }
        if !(0.0..=1.0).contains(&self.min_component) {
            return Err(HlacError::InvalidConfig {
                field: "ContourConfig.min_component",
                value: self.min_component.to_string(),
                reason: "must be in [0, 1]",
            });
        }
        Ok(())
    }
}

/// What the segmentation found.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Segmentation {
    /// Otsu threshold: class 0 is `<= threshold`, class 1 `> threshold`.
    pub threshold: u8,
    /// Mean of the darker class.
    pub dark_mean: f32,
    /// Mean of the brighter class.
    pub bright_mean: f32,
    /// Whether the object is the brighter class.
    pub object_is_bright: bool,
    /// Whether an object was found (contrast at least `min_contrast`).
    pub found: bool,
}

impl Segmentation {
    /// `bright_mean - dark_mean`.
    pub fn contrast(&self) -> f32 {
        self.bright_mean - self.dark_mean
    }

    /// Whether grey value `v` belongs to the object.
    #[inline]
    pub fn is_object(&self, v: u8) -> bool {
        self.found && ((v > self.threshold) == self.object_is_bright)
    }
}

/// Otsu's threshold of a histogram, with the two class means. `None` when the histogram
/// has fewer than two distinct values.
pub fn otsu(hist: &[u32; 256]) -> Option<(u8, f32, f32)> {
    if let Some(two) = otsu_two_levels(hist) {
        return Some(two);
    }
    otsu_scan(hist)
}

/// [`otsu`] of a histogram with exactly two non-zero bins `a < b` (a mask), without the
/// scan: every threshold from `a` to `b − 1` splits the same way, so the lowest, `a`, wins,
/// and the class means are `a` and `b` exactly. `None` for any other histogram.
fn otsu_two_levels(hist: &[u32; 256]) -> Option<(u8, f32, f32)> {
    // Counted first with a loop the compiler vectorises: most histograms leave here.
    if hist.iter().filter(|&&h| h != 0).count() != 2 {
        return None;
    }
    let a = hist.iter().position(|&h| h != 0)?;
    let b = hist.iter().rposition(|&h| h != 0)?;
    Some((a as u8, a as f32, b as f32))
}

/// [`otsu`] by scanning every threshold.
fn otsu_scan(hist: &[u32; 256]) -> Option<(u8, f32, f32)> {
    let n: u64 = hist.iter().map(|&h| u64::from(h)).sum();
    let total: u64 = hist
        .iter()
        .enumerate()
        .map(|(i, &h)| i as u64 * u64::from(h))
        .sum();
    let (nf, tf) = (n as f64, total as f64);
    let (mut w0, mut s0) = (0u64, 0u64);
    // Between-class variance ∝ (total·w0 − n·s0)² / (w0·w1): compared as fractions, so the
    // loop has no division.
    let mut best: Option<(f64, f64, usize, u64, u64)> = None;
    for (t, &h) in hist.iter().enumerate().take(255) {
        w0 += u64::from(h);
        s0 += t as u64 * u64::from(h);
        let w1 = n - w0;
        if w0 == 0 || w1 == 0 {
            continue;
        }
        let diff = tf * w0 as f64 - nf * s0 as f64;
        let (num, den) = (diff * diff, w0 as f64 * w1 as f64);
        // Strictly greater: among equal splits the lowest threshold wins.
        if best.is_none_or(|(bn, bd, ..)| num * bd > bn * den) {
            best = Some((num, den, t, w0, s0));
        }
    }
    best.map(|(_, _, t, w0, s0)| {
        let m0 = s0 as f64 / w0 as f64;
        let m1 = (total - s0) as f64 / (n - w0) as f64;
        (t as u8, m0 as f32, m1 as f32)
    })
}

/// Histogram of an image, with four interleaved tables so that runs of one grey level (a
/// plain background) do not serialise on one counter. A mask (only 0 and 255, as the
/// segment stage's working image is) is counted by comparisons instead, which vectorise:
/// its two counters would serialise even on four tables.
#[inline]
pub fn histogram(img: &GrayView<'_>) -> [u32; 256] {
    histogram_and_mask(img).0
}

/// [`histogram`], and whether the image is a mask (every pixel 0 or 255).
fn histogram_and_mask(img: &GrayView<'_>) -> ([u32; 256], bool) {
    if let Some(high) = mask_count(img) {
        let mut hist = [0u32; 256];
        hist[255] = high;
        hist[0] = (img.width() * img.height()) as u32 - high;
        return (hist, true);
    }
    (histogram_tables(img), false)
}

/// The number of 255 pixels when every pixel is 0 or 255; `None` (soon, for most grey
/// images: at their first row with another value) otherwise.
fn mask_count(img: &GrayView<'_>) -> Option<u32> {
    let mut high = 0u32;
    for y in 0..img.height() {
        let row = img.row(y);
        // Or-ed and summed over the row as bytes and words: loops the compiler vectorises.
        let other = row
            .iter()
            .fold(0u8, |a, &v| a | u8::from(v != 0 && v != 255));
        if other != 0 {
            return None;
        }
        high += row.iter().map(|&v| u32::from(v & 1)).sum::<u32>();
    }
    Some(high)
}

/// [`histogram`] by table increments, any image.
fn histogram_tables(img: &GrayView<'_>) -> [u32; 256] {
    let mut parts = [[0u32; 256]; 4];
    for y in 0..img.height() {
        let row = img.row(y);
        let mut chunks = row.chunks_exact(4);
        for c in chunks.by_ref() {
            parts[0][c[0] as usize] += 1;
            parts[1][c[1] as usize] += 1;
            parts[2][c[2] as usize] += 1;
            parts[3][c[3] as usize] += 1;
        }
        for &v in chunks.remainder() {
            parts[0][v as usize] += 1;
        }
    }
    let mut hist = parts[0];
    for part in &parts[1..] {
        for (h, &p) in hist.iter_mut().zip(part) {
            *h += p;
        }
    }
    hist
}

/// Segments a grey image: Otsu threshold, background = the class holding most of the border.
#[inline]
pub fn segment(img: &GrayView<'_>, min_contrast: u8) -> Segmentation {
    if img.is_empty() {
        return Segmentation::default();
    }
    segment_by(img, &histogram(img), min_contrast)
}

/// [`segment`] of a non-empty `img` whose histogram is `hist`.
fn segment_by(img: &GrayView<'_>, hist: &[u32; 256], min_contrast: u8) -> Segmentation {
    let Some((threshold, dark_mean, bright_mean)) = otsu(hist) else {
        return Segmentation::default();
    };
    let (w, h) = (img.width(), img.height());
    let (mut bright, mut border) = (0usize, 0usize);
    let mut count = |v: u8| {
        border += 1;
        bright += usize::from(v > threshold);
    };
    for &v in img.row(0).iter().chain(img.row(h - 1)) {
        count(v);
    }
    for y in 1..h.saturating_sub(1) {
        let r = img.row(y);
        count(r[0]);
        count(r[w - 1]);
    }
    let object_is_bright = 2 * bright < border;
    Segmentation {
        threshold,
        dark_mean,
        bright_mean,
        object_is_bright,
        found: bright_mean - dark_mean >= f32::from(min_contrast),
    }
}

/// Sizes a buffer, zeroing it only when its length changes: every caller overwrites what
/// it reads, except a border that must stay zero and is never written.
fn ensure_len<T: Copy + Default>(v: &mut Vec<T>, n: usize) {
    if v.len() != n {
        v.clear();
        v.resize(n, T::default());
    }
}

/// What [`ContourExtractor`] may leave out because it cannot change the output.
#[derive(Clone, Copy, Debug)]
struct Shortcuts {
    /// A mask (only 0 and 255) gets no internal-edge pass.
    masks: bool,
    /// The image's non-zero pixels form at most one 8-connected component.
    one_component: bool,
}

impl Shortcuts {
    /// For any image.
    const ANY: Self = Self {
        masks: true,
        one_component: false,
    };
    /// For a mask of at most one component.
    const ONE_COMPONENT: Self = Self {
        masks: true,
        one_component: true,
    };
    /// None: every pass runs (the reference the shortcuts are tested against).
    #[cfg(test)]
    const NONE: Self = Self {
        masks: false,
        one_component: false,
    };
}

/// Reusable contour extractor.
#[derive(Debug, Clone)]
pub struct ContourExtractor {
    config: ContourConfig,
    width: usize,
    height: usize,
    /// Replicate-padded object mask, `(w + 2) × (h + 2)`.
    mask: Vec<u8>,
    /// Replicate-padded grey image as i16.
    grey: Vec<i16>,
    /// Sobel magnitudes squared, padded (zero border).
    mag: Vec<i32>,
    gx: Vec<i16>,
    gy: Vec<i16>,
    tmp: Vec<i16>,
    components: Components,
    last: Segmentation,
}

impl ContourExtractor {
    /// A validated extractor.
    pub fn new(config: ContourConfig) -> Result<Self, HlacError> {
        config.validate()?;
        Ok(Self {
            config,
            width: 0,
            height: 0,
            mask: Vec::new(),
            grey: Vec::new(),
            mag: Vec::new(),
            gx: Vec::new(),
            gy: Vec::new(),
            tmp: Vec::new(),
            components: Components::default(),
            last: Segmentation::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ContourConfig {
        &self.config
    }

    /// The segmentation of the last image.
    pub fn segmentation(&self) -> Segmentation {
        self.last
    }

    /// Object mask of the last image (1 = object), row-major, `width × height`, copied into
    /// `out`.
    pub fn mask_into(&self, out: &mut [u8]) -> Result<(), HlacError> {
        let (w, h) = (self.width, self.height);
        if out.len() != w * h {
            return Err(HlacError::OutputLength {
                expected: w * h,
                got: out.len(),
            });
        }
        for y in 0..h {
            out[y * w..(y + 1) * w].copy_from_slice(&self.mask[(y + 1) * (w + 2) + 1..][..w]);
        }
        Ok(())
    }

    /// Width and height of the last image.
    pub(crate) fn mask_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Row `y` of the last image's object mask (1 = object), `width` values.
    pub(crate) fn mask_row(&self, y: usize) -> &[u8] {
        let pw = self.width + 2;
        &self.mask[(y + 1) * pw + 1..][..self.width]
    }

    /// Extracts the contour of `img` into `out` (`width × height`, 1 on the contour, 0
    /// elsewhere).
    pub fn extract(
        &mut self,
        img: GrayView<'_>,
        out: &mut [u8],
    ) -> Result<Segmentation, HlacError> {
        self.extract_as(img, out, Shortcuts::ANY)
    }

    /// [`Self::extract`] of a mask whose non-zero pixels form at most one 8-connected
    /// component, as the segment stage's fine mask does ([`crate::mask::Masker`] keeps its
    /// largest component and fills holes in it). The small components' pass is then left
    /// out when the object is the non-zero class: it would drop nothing. The output is
    /// [`Self::extract`]'s for such a mask; for another image it may keep small
    /// components that [`Self::extract`] drops.
    pub(crate) fn extract_one_component(
        &mut self,
        img: GrayView<'_>,
        out: &mut [u8],
    ) -> Result<Segmentation, HlacError> {
        self.extract_as(img, out, Shortcuts::ONE_COMPONENT)
    }

    fn extract_as(
        &mut self,
        img: GrayView<'_>,
        out: &mut [u8],
        known: Shortcuts,
    ) -> Result<Segmentation, HlacError> {
        #[cfg(target_arch = "x86_64")]
        if crate::kernel::avx2_supported() {
            // SAFETY: AVX2 was detected on this CPU just above.
            return unsafe { self.extract_avx2(img, out, known) };
        }
        self.extract_body(img, out, known)
    }

    /// The same code compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn extract_avx2(
        &mut self,
        img: GrayView<'_>,
        out: &mut [u8],
        known: Shortcuts,
    ) -> Result<Segmentation, HlacError> {
        self.extract_body(img, out, known)
    }

    #[inline(always)]
    fn extract_body(
        &mut self,
        img: GrayView<'_>,
        out: &mut [u8],
        known: Shortcuts,
    ) -> Result<Segmentation, HlacError> {
        let (w, h) = (img.width(), img.height());
        if out.len() != w * h {
            return Err(HlacError::OutputLength {
                expected: w * h,
                got: out.len(),
            });
        }
        out.fill(0);
        self.width = w;
        self.height = h;
        let (pw, ph) = (w + 2, h + 2);
        ensure_len(&mut self.mask, pw * ph);
        if img.is_empty() {
            self.mask.fill(0);
            self.last = Segmentation::default();
            return Ok(self.last);
        }
        let (hist, is_mask) = histogram_and_mask(&img);
        let seg = segment_by(&img, &hist, self.config.min_contrast);
        self.last = seg;
        if !seg.found {
            self.mask.fill(0);
            return Ok(seg);
        }
        // Object mask, small components dropped, then the border replicated.
        for y in 0..h {
            let row = &mut self.mask[(y + 1) * pw + 1..][..w];
            for (o, &v) in row.iter_mut().zip(img.row(y)) {
                *o = u8::from((v > seg.threshold) == seg.object_is_bright);
            }
        }
        // One component is kept whole: it is the largest, and `min_component` ≤ 1.
        if !(known.one_component && seg.object_is_bright) {
            self.components
                .keep_large(&mut self.mask, w, h, pw, pw + 1, self.config.min_component);
        }
        self.mask.copy_within(pw..2 * pw, 0);
        self.mask.copy_within(h * pw..(h + 1) * pw, (h + 1) * pw);
        for y in 0..ph {
            let row = &mut self.mask[y * pw..(y + 1) * pw];
            row[0] = row[1];
            row[w + 1] = row[w];
        }
        // Silhouette: object with a 4-neighbour in the background.
        let m = &self.mask;
        for y in 0..h {
            let up = &m[y * pw + 1..][..w];
            let mid = &m[(y + 1) * pw..][..pw];
            let down = &m[(y + 2) * pw + 1..][..w];
            let dst = &mut out[y * w..(y + 1) * w];
            let (left, centre, right) = (&mid[..w], &mid[1..=w], &mid[2..]);
            for (x, o) in dst.iter_mut().enumerate() {
                let all = up[x] & down[x] & left[x] & right[x];
                *o = centre[x] & (all ^ 1);
            }
        }
        // In a mask, a pixel whose eight neighbours are object sees one grey level in its
        // 3×3 window, so its Sobel magnitude is 0, below any threshold: no internal edge.
        if self.config.internal_edges && !(known.masks && is_mask) {
            self.internal_edges(&img, seg, out);
        }
        Ok(seg)
    }

    /// Sobel magnitude, non-maximum suppressed, inside the object; ORed into `out`.
    #[inline(always)]
    fn internal_edges(&mut self, img: &GrayView<'_>, seg: Segmentation, out: &mut [u8]) {
        let (w, h) = (self.width, self.height);
        let (pw, ph) = (w + 2, h + 2);
        ensure_len(&mut self.grey, pw * ph);
        for y in 0..ph {
            let src = img.row(y.clamp(1, h) - 1);
            let row = &mut self.grey[y * pw..(y + 1) * pw];
            for (o, &v) in row[1..=w].iter_mut().zip(src) {
                *o = i16::from(v);
            }
            row[0] = row[1];
            row[w + 1] = row[w];
        }
        // Separable Sobel on the padded image, results for the interior w × h. Written as
        // whole-row slice operations so the compiler vectorises them.
        ensure_len(&mut self.gx, w * h);
        ensure_len(&mut self.gy, w * h);
        ensure_len(&mut self.tmp, pw * ph);
        let g = &self.grey;
        // tmp = horizontal difference (for gx), per padded row.
        for (r, t) in g.chunks_exact(pw).zip(self.tmp.chunks_exact_mut(pw)) {
            for ((o, &a), &b) in t[1..=w].iter_mut().zip(&r[..w]).zip(&r[2..]) {
                *o = b - a;
            }
        }
        for (y, gx) in self.gx.chunks_exact_mut(w).enumerate() {
            let a = &self.tmp[y * pw + 1..][..w];
            let b = &self.tmp[(y + 1) * pw + 1..][..w];
            let c = &self.tmp[(y + 2) * pw + 1..][..w];
            for (((o, &a), &b), &c) in gx.iter_mut().zip(a).zip(b).zip(c) {
                *o = a + 2 * b + c;
            }
        }
        // tmp = horizontal smoothing (for gy).
        for (r, t) in g.chunks_exact(pw).zip(self.tmp.chunks_exact_mut(pw)) {
            for (((o, &a), &b), &c) in t[1..=w].iter_mut().zip(&r[..w]).zip(&r[1..=w]).zip(&r[2..])
            {
                *o = a + 2 * b + c;
            }
        }
        for (y, gy) in self.gy.chunks_exact_mut(w).enumerate() {
            let a = &self.tmp[y * pw + 1..][..w];
            let c = &self.tmp[(y + 2) * pw + 1..][..w];
            for ((o, &a), &c) in gy.iter_mut().zip(a).zip(c) {
                *o = c - a;
            }
        }
        // Only the interior is written: the zero border stays from the allocation.
        ensure_len(&mut self.mag, pw * ph);
        for (y, (gx, gy)) in self
            .gx
            .chunks_exact(w)
            .zip(self.gy.chunks_exact(w))
            .enumerate()
        {
            let m = &mut self.mag[(y + 1) * pw + 1..][..w];
            for ((o, &a), &b) in m.iter_mut().zip(gx).zip(gy) {
                *o = i32::from(a) * i32::from(a) + i32::from(b) * i32::from(b);
            }
        }
        // A step of the full contrast gives a Sobel magnitude of 4 × contrast.
        let thr = self.config.edge_ratio * 4.0 * seg.contrast();
        let thr2 = (thr * thr).min(i32::MAX as f32) as i32;
        let (mask, mag) = (&self.mask, &self.mag);
        let thr2 = thr2.max(1);
        for y in 0..h {
            let row = (y + 1) * pw + 1;
            // Most rows hold no candidate: a vectorised test skips them.
            if !mag[row..row + w]
                .iter()
                .fold(false, |any, &m| any | (m >= thr2))
            {
                continue;
            }
            for x in 0..w {
                let i = row + x;
                let m = mag[i];
                if m < thr2 {
                    continue;
                }
                // Interior: all eight neighbours are object.
                let interior = mask[i - pw - 1]
                    & mask[i - pw]
                    & mask[i - pw + 1]
                    & mask[i - 1]
                    & mask[i]
                    & mask[i + 1]
                    & mask[i + pw - 1]
                    & mask[i + pw]
                    & mask[i + pw + 1];
                if interior == 0 {
                    continue;
                }
                let (gx, gy) = (i32::from(self.gx[y * w + x]), i32::from(self.gy[y * w + x]));
                // Direction quantised to 4 bins (tan 22.5° ≈ 106/256).
                let (ax, ay) = (gx.abs() * 256, gy.abs() * 256);
                let step: isize = if ay <= gx.abs() * 106 {
                    1
                } else if ax <= gy.abs() * 106 {
                    pw as isize
                } else if (gx > 0) == (gy > 0) {
                    pw as isize + 1
                } else {
                    pw as isize - 1
                };
                let i = i as isize;
                let (before, after) = (mag[(i - step) as usize], mag[(i + step) as usize]);
                // Strict on one side, so a two-pixel plateau keeps one pixel.
                if m > before && m >= after {
                    out[y * w + x] = 1;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The histogram counts every grey level once per pixel: masks (0 and 255 only, by
        /// comparisons) and any other image (by tables) alike, at any stride.
        #[test]
        fn histograms_count_every_pixel(
            (w, h) in (1usize..40, 1usize..40),
            pad in 0usize..5,
            seed: u64,
            mask: bool,
            stray in proptest::option::of((0usize..1600, 1u8..255)),
        ) {
            let stride = w + pad;
            let mut r = seed | 1;
            let mut bytes: Vec<u8> = (0..stride * h)
                .map(|_| {
                    r ^= r << 13;
                    r ^= r >> 7;
                    r ^= r << 17;
                    let v = (r >> 24) as u8;
                    if mask { if v & 1 == 1 { 255 } else { 0 } } else { v }
                })
                .collect();
            // One grey pixel in a mask sends it to the tables.
            if let Some((at, v)) = stray {
                let (x, y) = (at % w, (at / w) % h);
                bytes[y * stride + x] = v;
            }
            let img = GrayView::with_stride(&bytes, w, h, stride).unwrap();
            let mut want = [0u32; 256];
            for y in 0..h {
                for &v in img.row(y) {
                    want[v as usize] += 1;
                }
            }
            prop_assert_eq!(histogram(&img), want);
            prop_assert_eq!(histogram_tables(&img), want);
        }

        /// Otsu's two-level shortcut gives the scan's threshold and means, bit for bit; any
        /// other histogram goes to the scan.
        #[test]
        fn otsu_of_two_levels_is_the_scans(
            a in 0usize..255,
            gap in 1usize..256,
            (na, nb) in (1u32..1_000_000, 1u32..1_000_000),
            others in proptest::collection::vec((0usize..256, 0u32..1000), 0..4),
        ) {
            let b = (a + gap).min(255);
            prop_assume!(a < b);
            let mut hist = [0u32; 256];
            hist[a] = na;
            hist[b] = nb;
            prop_assert_eq!(otsu_two_levels(&hist), Some((a as u8, a as f32, b as f32)));
            prop_assert_eq!(otsu(&hist), otsu_scan(&hist));
            for (i, n) in others {
                hist[i] += n;
            }
            prop_assert_eq!(otsu(&hist), otsu_scan(&hist));
        }

        /// The shortcuts change nothing: a mask's contour with and without its internal-edge
        /// pass, and a one-component mask's with and without its small components' pass,
        /// are the same contour, object mask and segmentation as with every pass; so are
        /// grey images' (which take no shortcut).
        #[test]
        fn contour_shortcuts_change_nothing(
            (w, h) in (3usize..48, 3usize..48),
            seed: u64,
            density in 0.2f64..0.8,
            kind in 0u8..3,
        ) {
            let mut r = seed | 1;
            let mut next = move || {
                r ^= r << 13;
                r ^= r >> 7;
                r ^= r << 17;
                (r >> 11) as f64 / (1u64 << 53) as f64
            };
            // Blobs: a pixel is object where it lies in one of a few random discs, with
            // specks where it does not.
            let discs: Vec<(f64, f64, f64)> = (0..4)
                .map(|_| (next() * w as f64, next() * h as f64, 1.0 + next() * w as f64 / 2.0))
                .collect();
            let mut bits: Vec<u8> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f64, (i / w) as f64);
                    let inside = discs
                        .iter()
                        .any(|&(cx, cy, r)| (x - cx).powi(2) + (y - cy).powi(2) < r * r);
                    u8::from(inside != (next() < (1.0 - density) * 0.1))
                })
                .collect();
            let config = ContourConfig::default();
            let mut one = ContourExtractor::new(config).unwrap();
            let mut all = ContourExtractor::new(config).unwrap();
            let (mut got, mut want) = (vec![0u8; w * h], vec![0u8; w * h]);
            let (mut got_mask, mut want_mask) = (vec![0u8; w * h], vec![0u8; w * h]);
            let img: Vec<u8> = match kind {
                // Grey: the blobs at two levels with a ramp, so edges lie inside them.
                0 => bits
                    .iter()
                    .enumerate()
                    .map(|(i, &b)| 40 + 120 * b + ((i % w) * 90 / w) as u8)
                    .collect(),
                // A mask of any components.
                1 => bits.iter().map(|&b| 0u8.wrapping_sub(b)).collect(),
                // A mask of one component, as the segment stage leaves it.
                _ => {
                    let mut c = Components::default();
                    let area = c.keep_largest(&mut bits, w, h);
                    c.fill_holes(&mut bits, w, h, 0.1 * area as f32);
                    bits.iter().map(|&b| 0u8.wrapping_sub(b)).collect()
                }
            };
            let view = GrayView::new(&img, w, h).unwrap();
            let known = if kind == 2 { Shortcuts::ONE_COMPONENT } else { Shortcuts::ANY };
            let seg = one.extract_as(view, &mut got, known).unwrap();
            let seg_all = all.extract_as(view, &mut want, Shortcuts::NONE).unwrap();
            prop_assert_eq!(seg, seg_all);
            prop_assert_eq!(&got, &want);
            one.mask_into(&mut got_mask).unwrap();
            all.mask_into(&mut want_mask).unwrap();
            prop_assert_eq!(got_mask, want_mask);
        }
    }
}
