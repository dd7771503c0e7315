//! Packed YUV 4:2:2 (YUYV, what most USB cameras send) to RGB. The per-pixel BT.601
//! conversions themselves live in `hlac::yuv`, which reads planar YUV frames directly.

pub use hlac::{rgb_to_yuv, yuv_to_rgb, yuv_to_rgb_full};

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
    fn yuyv_rows_share_chroma_per_pair() {
        let src = [235, 128, 16, 128, 81, 90, 81, 240];
        let mut out = [0u8; 12];
        yuyv_to_rgb(&src, 4, &mut out);
        assert_eq!(&out[..6], &[255, 255, 255, 0, 0, 0]);
        assert_eq!(&out[6..9], &out[9..12]);
    }
}
