//! Image-space steps after ray casting: the grey of a colour, separable blurs (exact
//! Gaussian for the lens, iterated boxes for the soft shadow), vignetting and sensor noise.
//!
//! Every step is plain `f32` arithmetic in a fixed loop order, so a frame's bytes depend only
//! on its inputs.

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// ITU-R BT.601 luma of an 8-bit RGB triple in integer arithmetic:
/// `(77·R + 150·G + 29·B + 128) >> 8`. The weights sum to 256, so a neutral grey
/// (R = G = B = v) maps exactly to v.
#[inline]
pub fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((77 * r as u32 + 150 * g as u32 + 29 * b as u32 + 128) >> 8) as u8
}

/// The same weights on real-valued levels (used to split a colour into level and tint).
#[inline]
pub fn luma_f32(c: [f32; 3]) -> f32 {
    (77.0 * c[0] + 150.0 * c[1] + 29.0 * c[2]) / 256.0
}

/// Level → u8, rounding; NaN becomes 0 (`as` saturates), never a panic.
#[inline]
pub fn quantise(v: f32) -> u8 {
    (v + 0.5).clamp(0.0, 255.0) as u8
}

/// Index of a mirrored sample: the half-sample symmetric extension of `0..n`
/// (… 1 0 | 0 1 … n−1 | n−1 n−2 …), periodic with period 2n.
#[inline]
fn reflect(i: isize, n: usize) -> usize {
    let n2 = 2 * n as isize;
    let m = i.rem_euclid(n2);
    if m < n as isize {
        m as usize
    } else {
        (n2 - 1 - m) as usize
    }
}

/// Normalised Gaussian taps `w[0..=r]` (centre first) for standard deviation `sigma`, with
/// radius `r = ceil(3σ)`.
fn gaussian_taps(sigma: f32) -> Vec<f32> {
    let r = (3.0 * sigma).ceil().max(1.0) as usize;
    let mut w: Vec<f32> = (0..=r)
        .map(|k| libm::expf(-0.5 * (k as f32 / sigma) * (k as f32 / sigma)))
        .collect();
    let sum: f32 = w[0] + 2.0 * w[1..].iter().sum::<f32>();
    for v in w.iter_mut() {
        *v /= sum;
    }
    w
}

/// Gaussian blur of an interleaved image with `ch` channels, in place (`tmp` is scratch).
///
/// The border is the half-sample symmetric extension, whose convolution matrix is symmetric:
/// each pixel's light is spread over the image with weights summing to one, so the mean of
/// the image is preserved (up to rounding).
pub fn gaussian_blur(
    img: &mut [f32],
    tmp: &mut Vec<f32>,
    w: usize,
    h: usize,
    ch: usize,
    sigma: f32,
) {
    // (NaN sigma: no blur.)
    if sigma.is_nan() || sigma <= 0.0 || w == 0 || h == 0 {
        return;
    }
    // Beyond a few image sizes the kernel is the image mean anyway; keep it bounded.
    let sigma = sigma.min(4.0 * w.max(h) as f32);
    let taps = gaussian_taps(sigma);
    let r = taps.len() - 1;
    let stride = w * ch;
    tmp.clear();
    tmp.resize(img.len() + (w + 2 * r) * ch, 0.0);
    let (out, ext) = tmp.split_at_mut(img.len());
    // Horizontal: each row, extended by r mirrored pixels on each side, into `out`.
    for y in 0..h {
        let row = &img[y * stride..(y + 1) * stride];
        for (e, px) in ext.chunks_exact_mut(ch).enumerate() {
            let src = reflect(e as isize - r as isize, w) * ch;
            px.copy_from_slice(&row[src..src + ch]);
        }
        // Value k0 of the row sits at ext index k0 + r·ch; whole shifted slices at a time.
        let dst = &mut out[y * stride..(y + 1) * stride];
        for (d, &c) in dst.iter_mut().zip(&ext[r * ch..r * ch + stride]) {
            *d = taps[0] * c;
        }
        for (k, &t) in taps.iter().enumerate().skip(1) {
            let left = &ext[(r - k) * ch..(r - k) * ch + stride];
            let right = &ext[(r + k) * ch..(r + k) * ch + stride];
            for ((d, &a), &b) in dst.iter_mut().zip(left).zip(right) {
                *d += t * (a + b);
            }
        }
    }
    // Vertical: whole rows at a time (the mirrored row indices once per row and tap).
    for y in 0..h {
        let dst = &mut img[y * stride..(y + 1) * stride];
        let centre = &out[y * stride..(y + 1) * stride];
        for (d, &c) in dst.iter_mut().zip(centre) {
            *d = taps[0] * c;
        }
        for (k, &t) in taps.iter().enumerate().skip(1) {
            let up = reflect(y as isize - k as isize, h) * stride;
            let down = reflect(y as isize + k as isize, h) * stride;
            let (u, dn) = (&out[up..up + stride], &out[down..down + stride]);
            for ((d, &a), &b) in dst.iter_mut().zip(u).zip(dn) {
                *d += t * (a + b);
            }
        }
    }
}

/// An approximately Gaussian blur of one channel by three box passes in each direction
/// (running sums: the cost does not grow with `sigma`), symmetric borders as above.
pub fn box_blur3(img: &mut [f32], tmp: &mut Vec<f32>, w: usize, h: usize, sigma: f32) {
    if sigma.is_nan() || sigma <= 0.0 || w == 0 || h == 0 {
        return;
    }
    // Three boxes of half-width r have variance 3·((2r+1)² − 1)/12 = r(r+1).
    let r = ((libm::sqrtf(4.0 * sigma * sigma + 1.0) - 1.0) * 0.5)
        .round()
        .max(1.0) as usize;
    let inv = 1.0 / (2 * r + 1) as f32;
    tmp.clear();
    tmp.resize(w * h + w.max(h) + 2 * r + 1 + w, 0.0);
    let (rows, rest) = tmp.split_at_mut(w * h);
    let (ext, acc) = rest.split_at_mut(w.max(h) + 2 * r + 1);
    for _ in 0..3 {
        // Horizontal, row by row through an extended copy.
        for y in 0..h {
            let line = &mut img[y * w..(y + 1) * w];
            for (i, e) in ext.iter_mut().enumerate().take(w + 2 * r) {
                *e = line[reflect(i as isize - r as isize, w)];
            }
            let mut s: f32 = ext[..2 * r + 1].iter().sum();
            for (k, v) in line.iter_mut().enumerate() {
                *v = s * inv;
                if k + 1 < w {
                    s += ext[k + 2 * r + 1] - ext[k];
                }
            }
        }
        // Vertical: a running sum of whole rows.
        let acc = &mut acc[..w];
        acc.fill(0.0);
        for k in 0..=2 * r {
            let src = reflect(k as isize - r as isize, h) * w;
            for (a, &v) in acc.iter_mut().zip(&img[src..src + w]) {
                *a += v;
            }
        }
        for y in 0..h {
            for (d, &a) in rows[y * w..(y + 1) * w].iter_mut().zip(acc.iter()) {
                *d = a * inv;
            }
            if y + 1 < h {
                let add = reflect(y as isize + r as isize + 1, h) * w;
                let sub = reflect(y as isize - r as isize, h) * w;
                for ((a, &p), &m) in acc
                    .iter_mut()
                    .zip(&img[add..add + w])
                    .zip(&img[sub..sub + w])
                {
                    *a += p - m;
                }
            }
        }
        img[..w * h].copy_from_slice(rows);
    }
}

/// Sensor noise: approximately normal deviates, each the sum of four 16-bit uniforms of one
/// ChaCha8 word (mean 0, variance 1), cheap and identical on every platform.
pub struct Noise {
    rng: ChaCha8Rng,
}

impl Noise {
    /// The noise stream of one frame.
    pub fn new(seed: u64) -> Noise {
        Noise {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Three uniform deviates of unit variance (mean 0) from one word: cheap colour noise.
    #[inline(always)]
    pub fn uniform3(&mut self) -> [f32; 3] {
        // U(0,1) has variance 1/12.
        const K: f32 = 3.464_101_6 / 65536.0;
        let r = self.rng.next_u64();
        [
            ((r & 0xffff) as f32 - 32767.5) * K,
            (((r >> 16) & 0xffff) as f32 - 32767.5) * K,
            (((r >> 32) & 0xffff) as f32 - 32767.5) * K,
        ]
    }

    /// The next deviate (unit variance).
    #[inline(always)]
    pub fn deviate(&mut self) -> f32 {
        // Sum of 4 U(0,1) has mean 2 and variance 1/3.
        const K: f32 = 1.732_050_8 / 65536.0;
        let r = self.rng.next_u64();
        let s = (r & 0xffff) + ((r >> 16) & 0xffff) + ((r >> 32) & 0xffff) + (r >> 48);
        (s as f32 - 2.0 * 65535.5) * K
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn luma_is_exact_for_greys_and_weights_the_channels() {
        for v in 0..=255u8 {
            assert_eq!(luma(v, v, v), v);
        }
        assert_eq!(luma(255, 0, 0), 77);
        assert_eq!(luma(0, 255, 0), 149);
        assert_eq!(luma(0, 0, 255), 29);
        assert!((luma_f32([10.0, 10.0, 10.0]) - 10.0).abs() < 1e-5);
    }

    #[test]
    fn blurs_preserve_the_mean_and_spread_a_point() {
        let (w, h) = (37, 23);
        let mut img: Vec<f32> = (0..w * h * 3).map(|i| ((i * 7919) % 251) as f32).collect();
        let mean = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
        let m0 = mean(&img);
        let mut tmp = Vec::new();
        gaussian_blur(&mut img, &mut tmp, w, h, 3, 2.5);
        assert!(
            (mean(&img) - m0).abs() < 1e-3 * m0,
            "{} vs {m0}",
            mean(&img)
        );
        let mut one: Vec<f32> = (0..w * h).map(|i| ((i * 31) % 17) as f32).collect();
        let m1 = mean(&one);
        box_blur3(&mut one, &mut tmp, w, h, 4.0);
        assert!((mean(&one) - m1).abs() < 1e-3 * m1);
        // A single bright pixel spreads to a bump of about the requested width.
        let mut dot = vec![0.0f32; 41 * 41];
        dot[20 * 41 + 20] = 1.0;
        gaussian_blur(&mut dot, &mut tmp, 41, 41, 1, 3.0);
        let var: f32 = (0..41)
            .map(|x| (x as f32 - 20.0).powi(2) * (0..41).map(|y| dot[y * 41 + x]).sum::<f32>())
            .sum();
        assert!((var.sqrt() - 3.0).abs() < 0.1, "{}", var.sqrt());
        let mut dot = vec![0.0f32; 81 * 81];
        dot[40 * 81 + 40] = 1.0;
        box_blur3(&mut dot, &mut tmp, 81, 81, 6.0);
        let var: f32 = (0..81)
            .map(|x| (x as f32 - 40.0).powi(2) * (0..81).map(|y| dot[y * 81 + x]).sum::<f32>())
            .sum();
        assert!((var.sqrt() - 6.0).abs() < 0.6, "{}", var.sqrt());
    }
}
