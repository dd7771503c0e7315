//! Planar YUV frames (what video files, Y4M pipes and many cameras deliver) and their
//! conversion to RGB (ITU-R BT.601, in integers).
//!
//! The pipeline reads a [`YuvView`] as the RGB frame it converts to, pixel by pixel, so a
//! YUV frame gives exactly the features of its RGB conversion; but only the pixels the
//! hand mask samples are converted, not the whole frame.

use crate::HlacError;

/// One pixel's RGB from its studio-range Y, U (Cb) and V (Cr): Y 16–235, U and V 16–240,
/// what cameras and video files send.
#[inline]
pub fn yuv_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    convert::<false>(y, u, v)
}

/// One pixel's RGB from full-range (JPEG) Y, U and V: Y 0–255, U and V centred on 128.
#[inline]
pub fn yuv_to_rgb_full(y: u8, u: u8, v: u8) -> [u8; 3] {
    convert::<true>(y, u, v)
}

/// One pixel's studio-range Y, U (Cb) and V (Cr) from RGB (BT.601, the inverse of
/// [`yuv_to_rgb`] within a level or two).
#[inline]
pub fn rgb_to_yuv(r: u8, g: u8, b: u8) -> [u8; 3] {
    let (r, g, b) = (i32::from(r), i32::from(g), i32::from(b));
    let y = ((66 * r + 129 * g + 25 * b + 128) >> 8) + 16;
    let u = ((-38 * r - 74 * g + 112 * b + 128) >> 8) + 128;
    let v = ((112 * r - 94 * g - 18 * b + 128) >> 8) + 128;
    [y as u8, u.clamp(0, 255) as u8, v.clamp(0, 255) as u8]
}

/// The luma's share of R, G and B (×256): 8-bit fixed point of 1.164 (studio) or 1.
#[inline(always)]
fn luma_term<const FULL: bool>(y: u8) -> i32 {
    if FULL {
        256 * i32::from(y)
    } else {
        298 * (i32::from(y) - 16)
    }
}

/// The chroma's shares of R, G and B (×256): 1.596, 0.392, 0.813, 2.017 (studio) or 1.402,
/// 0.344, 0.714, 1.772 (full range).
#[inline(always)]
fn chroma_terms<const FULL: bool>(u: u8, v: u8) -> [i32; 3] {
    let (d, e) = (i32::from(u) - 128, i32::from(v) - 128);
    if FULL {
        [359 * e, -88 * d - 183 * e, 454 * d]
    } else {
        [409 * e, -100 * d - 208 * e, 516 * d]
    }
}

#[inline(always)]
fn clip(x: i32) -> u8 {
    ((x + 128) >> 8).clamp(0, 255) as u8
}

/// The channel sums of `n` pixels from the sums of their Y, U and V: the RGB of their mean
/// times `n`, rounded once (for one pixel exactly [`convert`]; for more, within a level or
/// two a pixel of the sum of their RGBs, except where a pixel's colour clips).
#[inline(always)]
fn convert_sums<const FULL: bool>(n: u32, y: u32, u: u32, v: u32) -> [u32; 3] {
    let n = n as i32;
    let (y, d, e) = (y as i32, u as i32 - 128 * n, v as i32 - 128 * n);
    let c = if FULL { 256 * y } else { 298 * (y - 16 * n) };
    let [r, g, b] = if FULL {
        [359 * e, -88 * d - 183 * e, 454 * d]
    } else {
        [409 * e, -100 * d - 208 * e, 516 * d]
    };
    let clip = |x: i32| ((x + 128) >> 8).clamp(0, 255 * n) as u32;
    [clip(c + r), clip(c + g), clip(c + b)]
}

#[inline(always)]
fn convert<const FULL: bool>(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = luma_term::<FULL>(y);
    let [r, g, b] = chroma_terms::<FULL>(u, v);
    [clip(c + r), clip(c + g), clip(c + b)]
}

/// How the two chroma planes are sampled against the luma plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Subsampling {
    /// One Cb and one Cr sample per 2×2 pixels (4:2:0, `yuv420p`, I420).
    S420,
    /// One per 2×1 pixels (4:2:2 planar).
    S422,
    /// One per pixel (4:4:4).
    S444,
}

impl Subsampling {
    /// Columns and rows of one chroma plane for a `width` × `height` frame.
    pub fn plane_size(self, width: usize, height: usize) -> (usize, usize) {
        match self {
            Subsampling::S420 => (width.div_ceil(2), height.div_ceil(2)),
            Subsampling::S422 => (width.div_ceil(2), height),
            Subsampling::S444 => (width, height),
        }
    }

    /// Right shifts from a pixel's column and row to its chroma sample's.
    fn shifts(self) -> (u32, u32) {
        match self {
            Subsampling::S420 => (1, 1),
            Subsampling::S422 => (1, 0),
            Subsampling::S444 => (0, 0),
        }
    }
}

/// The layout and range of a planar YUV frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct YuvFormat {
    /// The chroma planes' sampling.
    pub subsampling: Subsampling,
    /// Full-range (JPEG) levels rather than the studio range video uses.
    pub full_range: bool,
}

impl YuvFormat {
    /// Studio-range 4:2:0, what video files and `ffmpeg -pix_fmt yuv420p` give.
    pub const I420: YuvFormat = YuvFormat {
        subsampling: Subsampling::S420,
        full_range: false,
    };

    /// Bytes of one `width` × `height` frame's three planes, `None` on overflow.
    pub fn frame_len(self, width: usize, height: usize) -> Option<usize> {
        let (cw, ch) = self.subsampling.plane_size(width, height);
        width
            .checked_mul(height)?
            .checked_add(cw.checked_mul(ch)?.checked_mul(2)?)
    }
}

/// A borrowed planar YUV frame: the Y plane (`width` × `height`), then the Cb and the Cr
/// plane ([`Subsampling::plane_size`]), each row-major and tightly packed, as Y4M, I420 and
/// `ffmpeg -f rawvideo` lay them out.
///
/// A pixel reads as the RGB of its Y and its chroma sample (the nearest, siting ignored), as
/// [`yuv_to_rgb`] or [`yuv_to_rgb_full`] give it. Construction checks the geometry once.
#[derive(Clone, Copy, Debug)]
pub struct YuvView<'a> {
    y: &'a [u8],
    u: &'a [u8],
    v: &'a [u8],
    width: usize,
    height: usize,
    chroma_width: usize,
    /// Right shifts from a pixel's column and row to its chroma sample's.
    shift: (u32, u32),
    format: YuvFormat,
}

impl<'a> YuvView<'a> {
    /// A view of `planes`: Y, then Cb, then Cr (at least [`YuvFormat::frame_len`] bytes).
    pub fn new(
        planes: &'a [u8],
        width: usize,
        height: usize,
        format: YuvFormat,
    ) -> Result<Self, HlacError> {
        let needed = format
            .frame_len(width, height)
            .ok_or(HlacError::GeometryOverflow { width, height })?;
        if planes.len() < needed {
            return Err(HlacError::BufferTooShort {
                width,
                height,
                stride: width,
                needed,
                got: planes.len(),
            });
        }
        let (cw, ch) = format.subsampling.plane_size(width, height);
        let (y, rest) = planes.split_at(width * height);
        let (u, rest) = rest.split_at(cw * ch);
        Ok(Self {
            y,
            u,
            v: &rest[..cw * ch],
            width,
            height,
            chroma_width: cw,
            shift: format.subsampling.shifts(),
            format,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// True when the frame has no pixels.
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }

    /// The layout and range.
    pub fn format(&self) -> YuvFormat {
        self.format
    }

    /// The luma plane, `width · height` bytes.
    pub fn luma_plane(&self) -> &'a [u8] {
        self.y
    }

    /// The Y, Cb and Cr planes as grey views (for memory hints).
    pub(crate) fn planes(&self) -> [crate::GrayView<'a>; 3] {
        let (cw, ch) = self.format.subsampling.plane_size(self.width, self.height);
        [
            crate::GrayView::packed(self.y, self.width, self.height),
            crate::GrayView::packed(self.u, cw, ch),
            crate::GrayView::packed(self.v, cw, ch),
        ]
    }

    /// The RGB of the pixel at column `x`, row `y`, or `None` outside the frame.
    pub fn get(&self, x: usize, y: usize) -> Option<[u8; 3]> {
        (x < self.width && y < self.height).then(|| self.rgb(x, y))
    }

    /// The RGB of an in-frame pixel (panics outside, like slice indexing).
    #[inline(always)]
    pub(crate) fn rgb(&self, x: usize, y: usize) -> [u8; 3] {
        let luma = self.y[y * self.width + x];
        let c = (y >> self.shift.1) * self.chroma_width + (x >> self.shift.0);
        let (u, v) = (self.u[c], self.v[c]);
        if self.format.full_range {
            convert::<true>(luma, u, v)
        } else {
            convert::<false>(luma, u, v)
        }
    }

    /// The channel sums of the pixels at `taps` (in frame), converted from the sums of
    /// their samples ([`convert_sums`]): one conversion for all of them.
    #[inline(always)]
    pub(crate) fn rgb_sum_in<const FULL: bool>(&self, taps: &[(usize, usize)]) -> [u32; 3] {
        let (mut y, mut u, mut v) = (0u32, 0u32, 0u32);
        for &(x, row) in taps {
            y += u32::from(self.y[row * self.width + x]);
            let c = (row >> self.shift.1) * self.chroma_width + (x >> self.shift.0);
            u += u32::from(self.u[c]);
            v += u32::from(self.v[c]);
        }
        convert_sums::<FULL>(taps.len() as u32, y, u, v)
    }

    /// The whole frame as interleaved RGB, `3 · width · height` bytes into `out` (resized).
    /// Pixel for pixel what [`Self::get`] reads.
    pub fn to_rgb(&self, out: &mut Vec<u8>) {
        out.resize(3 * self.width * self.height, 0);
        self.convert_rgb(out);
    }

    /// [`Self::to_rgb`] into a caller's buffer of at least `3 · width · height` bytes
    /// (shorter is an error).
    pub fn to_rgb_slice(&self, out: &mut [u8]) -> Result<(), HlacError> {
        let n = 3 * self.width * self.height;
        if out.len() < n {
            return Err(HlacError::OutputLength {
                expected: n,
                got: out.len(),
            });
        }
        self.convert_rgb(&mut out[..n]);
        Ok(())
    }

    /// The conversion into exactly `3 · width · height` bytes, AVX2 where the CPU has it.
    fn convert_rgb(&self, out: &mut [u8]) {
        #[cfg(target_arch = "x86_64")]
        if crate::kernel::avx2_supported() {
            // SAFETY: the CPU has AVX2 (the workspace's one run-time check).
            unsafe { self.rgb_frame_avx2(out) };
            return;
        }
        self.rgb_frame_portable(out)
    }

    /// The same code compiled for AVX2: the baseline x86-64 target has no 32-bit vector
    /// multiply (SSE4.1's `pmulld`), so without it the conversion stays scalar, ≈ 6× slower.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn rgb_frame_avx2(&self, out: &mut [u8]) {
        self.rgb_frame_portable(out)
    }

    /// The conversion for any CPU (and the reference the AVX2 build is tested against).
    #[inline(always)]
    fn rgb_frame_portable(&self, out: &mut [u8]) {
        if self.format.full_range {
            self.rgb_frame_with::<true>(out)
        } else {
            self.rgb_frame_with::<false>(out)
        }
    }

    #[inline(always)]
    fn rgb_frame_with<const FULL: bool>(&self, out: &mut [u8]) {
        let (width, cw) = (self.width, self.chroma_width);
        let (sx, sy) = self.format.subsampling.shifts();
        for (row, out_row) in out
            .chunks_exact_mut(3 * width)
            .enumerate()
            .take(self.height)
        {
            let ys = &self.y[row * width..][..width];
            let crow = row >> sy;
            let us = &self.u[crow * cw..][..cw];
            let vs = &self.v[crow * cw..][..cw];
            if sx == 0 {
                for (((px, &y), &u), &v) in out_row.chunks_exact_mut(3).zip(ys).zip(us).zip(vs) {
                    px.copy_from_slice(&convert::<FULL>(y, u, v));
                }
                continue;
            }
            // Two pixels share one chroma pair: its three terms are computed once.
            let pairs = width / 2;
            let (y_pairs, out_pairs) = (&ys[..2 * pairs], &mut out_row[..6 * pairs]);
            for (i, px) in out_pairs.chunks_exact_mut(6).enumerate() {
                let [r, g, b] = chroma_terms::<FULL>(us[i], vs[i]);
                let c0 = luma_term::<FULL>(y_pairs[2 * i]);
                let c1 = luma_term::<FULL>(y_pairs[2 * i + 1]);
                px[0] = clip(c0 + r);
                px[1] = clip(c0 + g);
                px[2] = clip(c0 + b);
                px[3] = clip(c1 + r);
                px[4] = clip(c1 + g);
                px[5] = clip(c1 + b);
            }
            if width % 2 == 1 {
                out_row[3 * (width - 1)..].copy_from_slice(&convert::<FULL>(
                    ys[width - 1],
                    us[pairs],
                    vs[pairs],
                ));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn studio_range_corners_and_primaries() {
        assert_eq!(yuv_to_rgb(16, 128, 128), [0, 0, 0]);
        assert_eq!(yuv_to_rgb(235, 128, 128), [255, 255, 255]);
        assert_eq!(yuv_to_rgb(126, 128, 128), [128, 128, 128]);
        // BT.601 studio-range red, green and blue (Y, Cb, Cr of the 100 % bars).
        let near = |a: [u8; 3], b: [u8; 3]| a.iter().zip(&b).all(|(x, y)| x.abs_diff(*y) <= 2);
        assert!(near(yuv_to_rgb(81, 90, 240), [255, 0, 0]));
        assert!(near(yuv_to_rgb(145, 54, 34), [0, 255, 0]));
        assert!(near(yuv_to_rgb(41, 240, 110), [0, 0, 255]));
    }

    #[test]
    fn rgb_to_yuv_and_back_is_within_two_levels() {
        for r in (0..=255u8).step_by(15) {
            for g in (0..=255u8).step_by(15) {
                for b in (0..=255u8).step_by(15) {
                    let [y, u, v] = rgb_to_yuv(r, g, b);
                    let back = yuv_to_rgb(y, u, v);
                    for (x, z) in back.iter().zip([r, g, b]) {
                        assert!(x.abs_diff(z) <= 2, "{:?} -> {:?}", [r, g, b], back);
                    }
                }
            }
        }
        assert_eq!(yuv_to_rgb_full(0, 128, 128), [0, 0, 0]);
        assert_eq!(yuv_to_rgb_full(255, 128, 128), [255, 255, 255]);
    }

    #[test]
    fn short_planes_are_refused() {
        let planes = vec![0u8; 4 * 4 + 2 * 4 - 1];
        assert!(matches!(
            YuvView::new(&planes, 4, 4, YuvFormat::I420),
            Err(HlacError::BufferTooShort { needed: 24, .. })
        ));
        assert!(matches!(
            YuvView::new(&planes, usize::MAX, 3, YuvFormat::I420),
            Err(HlacError::GeometryOverflow { .. })
        ));
        let view = YuvView::new(&[0u8; 0], 0, 0, YuvFormat::I420).unwrap();
        assert!(view.is_empty());
        assert_eq!(view.get(0, 0), None);
    }

    #[test]
    fn a_pixel_reads_its_own_chroma_sample() {
        // 3×3 at 4:2:0: chroma planes are 2×2; pixel (2, 2) reads chroma sample (1, 1).
        let mut planes = vec![128u8; 9 + 8];
        planes[..9].fill(126);
        planes[9 + 3] = 240; // Cb of sample (1, 1)
        let view = YuvView::new(&planes, 3, 3, YuvFormat::I420).unwrap();
        assert_eq!(view.get(0, 0), Some([128, 128, 128]));
        assert_eq!(view.get(2, 2), Some(yuv_to_rgb(126, 240, 128)));
        assert_eq!(view.get(1, 2), Some([128, 128, 128]));
        assert_eq!(view.get(3, 0), None);
    }

    proptest! {
        /// One pixel's sums convert exactly as the pixel; four pixels' sums within three
        /// levels of the sum of their RGBs where no pixel's channel clips.
        #[test]
        fn converted_sums_match_summed_conversions(
            px in proptest::collection::vec(any::<(u8, u8, u8)>(), 1..=4),
            full in any::<bool>(),
        ) {
            let one = |(y, u, v): (u8, u8, u8)| {
                if full { convert::<true>(y, u, v) } else { convert::<false>(y, u, v) }
            };
            let unclipped = |(y, u, v): (u8, u8, u8)| {
                let c = if full { luma_term::<true>(y) } else { luma_term::<false>(y) };
                let t = if full { chroma_terms::<true>(u, v) } else { chroma_terms::<false>(u, v) };
                t.iter().all(|&t| (0..=255 * 256 - 129).contains(&(c + t)))
            };
            let n = px.len() as u32;
            let (y, u, v) = px.iter().fold((0, 0, 0), |(a, b, c), &(y, u, v)| {
                (a + u32::from(y), b + u32::from(u), c + u32::from(v))
            });
            let got = if full { convert_sums::<true>(n, y, u, v) } else { convert_sums::<false>(n, y, u, v) };
            let mut want = [0u32; 3];
            for &p in &px {
                for (w, c) in want.iter_mut().zip(one(p)) {
                    *w += u32::from(c);
                }
            }
            if n == 1 {
                prop_assert_eq!(got, want);
            } else if px.iter().all(|&p| unclipped(p)) {
                for (g, w) in got.iter().zip(&want) {
                    prop_assert!(g.abs_diff(*w) <= 3, "{:?} vs {:?}", got, want);
                }
            }
        }
    }

    fn subsampling() -> impl Strategy<Value = Subsampling> {
        prop_oneof![
            Just(Subsampling::S420),
            Just(Subsampling::S422),
            Just(Subsampling::S444)
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The whole-frame conversion (AVX2 where the CPU has it) and the portable one agree
        /// with the per-pixel reading the pipeline uses, at any size, layout and range.
        #[test]
        fn whole_frame_conversion_equals_per_pixel(
            w in 1usize..40,
            h in 1usize..12,
            s in subsampling(),
            full in any::<bool>(),
            seed in any::<u64>(),
        ) {
            let format = YuvFormat { subsampling: s, full_range: full };
            let n = format.frame_len(w, h).unwrap();
            let mut state = seed;
            let planes: Vec<u8> = (0..n)
                .map(|_| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    (state >> 56) as u8
                })
                .collect();
            let view = YuvView::new(&planes, w, h, format).unwrap();
            let mut fast = Vec::new();
            view.to_rgb(&mut fast);
            let mut portable = vec![0u8; 3 * w * h];
            view.rgb_frame_portable(&mut portable);
            prop_assert_eq!(&fast, &portable);
            for y in 0..h {
                for x in 0..w {
                    let i = 3 * (y * w + x);
                    prop_assert_eq!(&fast[i..i + 3], &view.get(x, y).unwrap()[..]);
                }
            }
        }
    }
}
