//! Chamfer 3-4 distances of a mask's object pixels to its background, a row at a time.
//!
//! The two raster passes of the usual algorithm take, at each object pixel, the least of its
//! value, the three neighbours in the row already done (+3 straight, +4 diagonal) and the
//! previous pixel along the row (+3). The first three do not depend on the row being done,
//! so they are taken for the whole row at once, in whole chunks the compiler vectorises.
//! What is left is a running minimum along the row, `s[j] = min(t[j], s[j - 1] + 3)`, with
//! `s` kept in a register: an add and a minimum a pixel, without the branches and the
//! store-to-load round trip of the pixel-by-pixel passes. Minima and sums of integers are
//! exact in any order, so the distances are those of the pixel-by-pixel passes; the
//! proptests below compare them on random masks.

use std::ops::Range;

/// An object pixel's starting distance, larger than any distance it can end with; also the
/// value of the pixels outside the frame, so that they are never a nearest background
/// (`FAR + 3` exceeds every object pixel's distance).
pub(crate) const FAR: u16 = u16::MAX / 2;

/// [`FAR`] as the passes store it: signed, whose minimum and saturating sum SSE2 has (the
/// unsigned minimum of 16-bit lanes needs SSE4.1). Sums saturate at `FAR`, so `FAR + 3`
/// still never wins a minimum.
const FAR16: i16 = FAR as i16;

/// Row loops run whole chunks of this many pixels (the rows are padded), so they compile to
/// vector instructions on every target.
const LANES: usize = 16;

/// Columns of border left of the frame: a window starts one column left of the object's box,
/// and the neighbour terms read one more.
const LEFT: usize = 2;

/// Distances and the buffers of their passes.
#[derive(Debug, Clone, Default)]
pub(crate) struct Chamfer {
    /// Pixel (x, y) at `(y + 1) * stride + x + LEFT`, with a border of `FAR`.
    d: Vec<i16>,
    stride: usize,
    /// A row's values before the pass along it.
    t: Vec<i16>,
}

impl Chamfer {
    /// The distance at pixel `(x, y)` of the last [`run`](Self::run): 0 on the background,
    /// and 3 per straight step, 4 per diagonal one, to the nearest background pixel inside
    /// the frame.
    #[inline]
    pub(crate) fn at(&self, x: usize, y: usize) -> u16 {
        self.d[(y + 1) * self.stride + x + LEFT] as u16
    }

    /// Distances of the packed `w`×`h` `mask` (non-zero = object), whose object pixels all
    /// lie in columns `xs` and rows `ys`. Returns the largest distance and the index
    /// `y * w + x` of its first pixel in raster order (`(0, 0)` without object pixels).
    pub(crate) fn run(
        &mut self,
        mask: &[u8],
        w: usize,
        h: usize,
        xs: Range<usize>,
        ys: Range<usize>,
    ) -> (u16, usize) {
        // The window of a row: the column left of the box, the box, the column right of it,
        // rounded up to whole chunks.
        let nb = xs.len();
        let np = (nb + 2).div_ceil(LANES) * LANES;
        let p0 = xs.start + LEFT - 1;
        // The neighbour terms read one column either side of the window.
        let stride = (w + LEFT + 1).max(p0 + np + 1);
        self.stride = stride;
        self.d.clear();
        self.d.resize((h + 2) * stride, FAR16);
        for (y, m) in mask[..w * h].chunks_exact(w).enumerate() {
            let row = &mut self.d[(y + 1) * stride + LEFT..][..w];
            for (o, &m) in row.iter_mut().zip(m) {
                *o = if m == 0 { 0 } else { FAR16 };
            }
        }
        // Every row's values are written whole before they are read.
        self.t.clear();
        self.t.resize(np, 0);
        for y in ys.clone() {
            self.row::<true>(y + 1, y, p0, nb, np);
        }
        let (mut best, mut at) = (0i16, 0usize);
        for y in ys.rev() {
            let row = self.row::<false>(y + 1, y + 2, p0, nb, np);
            // Rows are visited upward, so `>=` leaves the topmost row of the largest value,
            // and in it the first pixel: the first in raster order.
            let m = row.iter().copied().max().unwrap_or(0);
            if m >= best {
                let x = row.iter().position(|&v| v == m).unwrap_or(0);
                best = m;
                at = y * w + xs.start + x;
            }
        }
        if best == 0 { (0, 0) } else { (best as u16, at) }
    }

    /// One row of a pass: row `cur` (bordered index) over the window `p0..p0 + np`, whose
    /// box pixels are `1..=nb`, from the finished row `other` (above for the forward pass,
    /// below for the backward one). Returns the box's new distances.
    fn row<const FORWARD: bool>(
        &mut self,
        cur: usize,
        other: usize,
        p0: usize,
        nb: usize,
        np: usize,
    ) -> &[i16] {
        let s = self.stride;
        let Self { d, t, .. } = self;
        let (here, near) = (&d[cur * s + p0..][..np], &d[other * s + p0 - 1..][..np + 2]);
        // An object pixel's value and its neighbours in the finished row (vectorised: whole
        // chunks); the background stays 0.
        for (((t, v), c), (l, r)) in t
            .chunks_exact_mut(LANES)
            .zip(here.chunks_exact(LANES))
            .zip(near[1..].chunks_exact(LANES))
            .zip(near.chunks_exact(LANES).zip(near[2..].chunks_exact(LANES)))
        {
            for ((t, &v), ((&c, &l), &r)) in t.iter_mut().zip(v).zip(c.iter().zip(l).zip(r)) {
                let n = c
                    .saturating_add(3)
                    .min(l.saturating_add(4))
                    .min(r.saturating_add(4));
                *t = if v == 0 { 0 } else { v.min(n) };
            }
        }
        // Along the row, in the pass's direction, from the pixel outside the box (the
        // background, or the frame's outside, which no step from it may lower: FAR + 3 is
        // never a minimum): one add and one minimum a pixel, in registers.
        let (left, right) = (here[0], here[nb + 1]);
        let out = &mut d[cur * s + p0 + 1..][..nb];
        let box_t = &t[1..=nb];
        if FORWARD {
            let mut v = i32::from(left);
            for (o, &t) in out.iter_mut().zip(box_t) {
                v = (v + 3).min(i32::from(t));
                *o = v as i16;
            }
        } else {
            let mut v = i32::from(right);
            for (o, &t) in out.iter_mut().zip(box_t).rev() {
                v = (v + 3).min(i32::from(t));
                *o = v as i16;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The pixel-by-pixel passes the row passes replaced: distances (unbordered) and the
    /// largest with its first pixel in raster order.
    fn plain(mask: &[u8], w: usize, h: usize) -> (Vec<u16>, u16, usize) {
        let mut d: Vec<u16> = mask.iter().map(|&m| if m == 0 { 0 } else { FAR }).collect();
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let mut v = d[i];
                if v == 0 {
                    continue;
                }
                if x > 0 {
                    v = v.min(d[i - 1] + 3);
                }
                if y > 0 {
                    v = v.min(d[i - w] + 3);
                    if x > 0 {
                        v = v.min(d[i - w - 1] + 4);
                    }
                    if x + 1 < w {
                        v = v.min(d[i - w + 1] + 4);
                    }
                }
                d[i] = v;
            }
        }
        let (mut best, mut at) = (0u16, 0usize);
        for y in (0..h).rev() {
            for x in (0..w).rev() {
                let i = y * w + x;
                let mut v = d[i];
                if v == 0 {
                    continue;
                }
                if x + 1 < w {
                    v = v.min(d[i + 1] + 3);
                }
                if y + 1 < h {
                    v = v.min(d[i + w] + 3);
                    if x + 1 < w {
                        v = v.min(d[i + w + 1] + 4);
                    }
                    if x > 0 {
                        v = v.min(d[i + w - 1] + 4);
                    }
                }
                d[i] = v;
                if v >= best {
                    best = v;
                    at = i;
                }
            }
        }
        (d, best, if best == 0 { 0 } else { at })
    }

    /// Columns and rows holding object pixels (plainly), or `None`.
    fn bounds(mask: &[u8], w: usize, h: usize) -> Option<(Range<usize>, Range<usize>)> {
        let on: Vec<usize> = (0..w * h).filter(|&i| mask[i] != 0).collect();
        let x0 = on.iter().map(|i| i % w).min()?;
        let x1 = on.iter().map(|i| i % w).max()? + 1;
        let y0 = on.iter().map(|i| i / w).min()?;
        let y1 = on.iter().map(|i| i / w).max()? + 1;
        Some((x0..x1, y0..y1))
    }

    fn check(mask: &[u8], w: usize, h: usize, c: &mut Chamfer) -> Result<(), TestCaseError> {
        let Some((xs, ys)) = bounds(mask, w, h) else {
            return Ok(());
        };
        let (d, best, at) = plain(mask, w, h);
        let got = c.run(mask, w, h, xs, ys);
        prop_assert_eq!(got, (best, at));
        for y in 0..h {
            for x in 0..w {
                prop_assert_eq!(
                    c.at(x, y),
                    d[y * w + x],
                    "pixel ({}, {}) of {}×{}",
                    x,
                    y,
                    w,
                    h
                );
            }
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

        /// Random masks of any size (sparse, dense, touching the frame's edges): the row
        /// passes give the pixel passes' distances, largest and its pixel.
        #[test]
        fn row_passes_equal_the_pixel_passes(
            w in 1usize..80,
            h in 1usize..40,
            density in 0u32..=8,
            seed in any::<u64>(),
        ) {
            let mask = crate::components::random_mask(w * h, density, seed);
            check(&mask, w, h, &mut Chamfer::default())?;
        }

        /// Blobs (a disc and a band to an edge, like a hand and its forearm) one after the
        /// other in the same buffers: the geometry changing between runs changes nothing.
        #[test]
        fn blobs_in_reused_buffers_equal_the_pixel_passes(
            shapes in proptest::collection::vec(
                (8usize..70, 6usize..50, 0.0f32..1.0, 0.0f32..1.0, 1.0f32..20.0, 0.0f32..12.0),
                1..4,
            ),
        ) {
            let mut c = Chamfer::default();
            for (w, h, fx, fy, r, band) in shapes {
                let (cx, cy) = (fx * w as f32, fy * h as f32);
                let mask: Vec<u8> = (0..w * h)
                    .map(|i| {
                        let (dx, dy) = ((i % w) as f32 - cx, (i / w) as f32 - cy);
                        u8::from(dx * dx + dy * dy <= r * r || (dx.abs() <= band && dy >= 0.0))
                    })
                    .collect();
                check(&mask, w, h, &mut c)?;
            }
        }
    }

    #[test]
    fn a_full_frame_has_no_background_and_an_empty_one_no_object() {
        let mut c = Chamfer::default();
        // All object: nothing is ever lowered from FAR.
        let (best, _) = c.run(&[1; 12], 4, 3, 0..4, 0..3);
        assert_eq!(best, FAR);
        // One object pixel in the middle of background: one straight step.
        let mut m = vec![0u8; 25];
        m[12] = 1;
        assert_eq!(c.run(&m, 5, 5, 2..3, 2..3), (3, 12));
    }
}
