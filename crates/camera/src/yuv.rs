//! YUV to RGB (ITU-R BT.601, the studio range cameras send: Y 16–235, U and V 16–240),
//! in integers.

/// One pixel's RGB from its Y, U (Cb) and V (Cr).
#[inline]
pub fn yuv_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    // 8-bit fixed point of 1.164, 1.596, 0.392, 0.813, 2.017 (×256).
    let c = 298 * (i32::from(y) - 16);
    let d = i32::from(u) - 128;
    let e = i32::from(v) - 128;
    let clip = |x: i32| ((x + 128) >> 8).clamp(0, 255) as u8;
    [
        clip(c + 409 * e),
        clip(c - 100 * d - 208 * e),
        clip(c + 516 * d),
    ]
}

/// One pixel's RGB from full-range (JPEG) Y, U and V: Y 0–255, U and V centred on 128.
#[inline]
pub fn yuv_to_rgb_full(y: u8, u: u8, v: u8) -> [u8; 3] {
    // 8-bit fixed point of 1.402, 0.344, 0.714, 1.772 (×256).
    let c = 256 * i32::from(y);
    let d = i32::from(u) - 128;
    let e = i32::from(v) - 128;
    let clip = |x: i32| ((x + 128) >> 8).clamp(0, 255) as u8;
    [
        clip(c + 359 * e),
        clip(c - 88 * d - 183 * e),
        clip(c + 454 * d),
    ]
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

/// A YUYV (YUV 4:2:2: Y0 U Y1 V for two pixels) row of `width` pixels into RGB (`3 · width`
/// bytes). An odd last pixel uses the pair's chroma.
pub fn yuyv_to_rgb(src: &[u8], width: usize, out: &mut [u8]) {
    for x in 0..width {
        let pair = &src[(x / 2) * 4..];
        let y = if x % 2 == 0 { pair[0] } else { pair[2] };
        out[3 * x..3 * x + 3].copy_from_slice(&yuv_to_rgb(y, pair[1], pair[3]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn studio_range_corners_and_primaries() {
        assert_eq!(yuv_to_rgb(16, 128, 128), [0, 0, 0]);
        assert_eq!(yuv_to_rgb(235, 128, 128), [255, 255, 255]);
        assert_eq!(yuv_to_rgb(126, 128, 128), [128, 128, 128]);
        // BT.601 studio-range red, green and blue (Y, Cb, Cr of the 100 % bars).
        let near = |a: [u8; 3], b: [u8; 3]| a.iter().zip(&b).all(|(x, y)| x.abs_diff(*y) <= 2);
        assert!(
            near(yuv_to_rgb(81, 90, 240), [255, 0, 0]),
            "{:?}",
            yuv_to_rgb(81, 90, 240)
        );
        assert!(
            near(yuv_to_rgb(145, 54, 34), [0, 255, 0]),
            "{:?}",
            yuv_to_rgb(145, 54, 34)
        );
        assert!(
            near(yuv_to_rgb(41, 240, 110), [0, 0, 255]),
            "{:?}",
            yuv_to_rgb(41, 240, 110)
        );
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
    fn yuyv_rows_share_chroma_per_pair() {
        let src = [235, 128, 16, 128, 81, 90, 81, 240];
        let mut out = [0u8; 12];
        yuyv_to_rgb(&src, 4, &mut out);
        assert_eq!(&out[..6], &[255, 255, 255, 0, 0, 0]);
        assert_eq!(&out[6..9], &out[9..12]);
    }
}
