//! Normalisation by the object's body rather than its bounding box: for a hand, the palm
//! sets the position, the scale and the orientation, and the forearm is cut off at the
//! wrist, so how much forearm (or sleeve) shows changes nothing. The rule works on an
//! object mask and is the same for every image, rendered or photographed.
//!
//! 1. **Body.** The Euclidean distance transform of the mask (the frame's outside counts as
//!    background) gives the largest inscribed disc: its centre `c` is the palm's centre and
//!    its radius `r` the scale (the centre is the mean of the near-maximal pixels around the
//!    maximum, so a flat ridge gives its middle).
//! 2. **Limb.** Where the mask leaves the frame through its border, the longest run of
//!    border pixels is the limb (a forearm); otherwise the limb is the thickest angular
//!    cluster of mask pixels around the body, favouring clusters below it (a hand seen by a
//!    camera rarely points down). The wrist point `w` is the centroid of the limb's pixels
//!    in the annulus [`PalmConfig::annulus`] around `c`, within 45° of the limb's
//!    direction: where the limb meets the body, so its far course (a forearm entering the
//!    frame at an angle) does not turn the axis.
//! 3. **Axis and cut.** The axis `u` points from `w` through `c` (wrist to fingers); mask
//!    pixels more than [`PalmConfig::cut`] · r behind `c` along `u` are removed (the
//!    forearm). Without a limb the axis is the image's up and nothing is cut.
//! 4. **Region.** The square of side [`PalmConfig::side`] · r centred
//!    [`PalmConfig::offset`] · r ahead of `c` along `u`, turned so that `u` points up.

use crate::HlacError;
use crate::chamfer::{Chamfer, FAR};
use crate::reduce::TurnedSquare;

/// Parameters of the palm normalisation, in units of the palm radius `r`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PalmConfig {
    /// Mask pixels farther than this behind the palm centre along the axis are cut (the
    /// forearm), default 1.3.
    pub cut: f32,
    /// Inner and outer radius of the annulus where the limb meets the body, default
    /// (1.3, 1.9).
    pub annulus: (f32, f32),
    /// Side of the working square, default 7. On the renders of every key posture for 17
    /// individuals the hand reaches 3.6 r ahead of the palm centre (fingertips) and 3.1 r
    /// to the side (an abducted thumb), and the cut leaves 1.3 r behind it (copycat-eval's
    /// `palm_geometry` example): the square spans −2.1 … 4.9 r along the axis and ±3.5 r
    /// across, room for longer fingers than the model's.
    pub side: f32,
    /// Offset of the square's centre ahead of the palm centre along the axis, default 1.4.
    pub offset: f32,
    /// Smallest border run taken as a limb, default 0.6 (a fingertip touching the border is
    /// narrower).
    pub min_limb: f32,
}

impl Default for PalmConfig {
    fn default() -> Self {
        Self {
            cut: 1.3,
            annulus: (1.3, 1.9),
            side: 7.0,
            offset: 1.4,
            min_limb: 0.6,
        }
    }
}

impl PalmConfig {
    /// Where the palm centre lies in the working square ([`Palm::square`]), as fractions
    /// of its side (x right, y down): on the axis, `offset` radii behind the square's
    /// centre. Whatever errs in the palm's radius or axis scales or turns the working
    /// image about this point.
    pub fn centre_in_square(&self) -> [f32; 2] {
        [0.5, 0.5 + self.offset / self.side]
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), HlacError> {
        let bad = |field: &'static str, value: String, reason: &'static str| {
            Err(HlacError::InvalidConfig {
                field,
                value,
                reason,
            })
        };
        if !(self.cut > 0.0 && self.cut <= 20.0) {
            return bad("PalmConfig.cut", self.cut.to_string(), "must be in (0, 20]");
        }
        let (a, b) = self.annulus;
        if !(a > 0.0 && a < b && b <= 20.0) {
            return bad(
                "PalmConfig.annulus",
                format!("({a}, {b})"),
                "needs 0 < inner < outer <= 20",
            );
        }
        if !(self.side > 0.5 && self.side <= 50.0) {
            return bad(
                "PalmConfig.side",
                self.side.to_string(),
                "must be in (0.5, 50]",
            );
        }
        if self.offset.is_nan() || self.offset.abs() > 20.0 {
            return bad(
                "PalmConfig.offset",
                self.offset.to_string(),
                "must be in [-20, 20]",
            );
        }
        if !(self.min_limb >= 0.0 && self.min_limb <= 20.0) {
            return bad(
                "PalmConfig.min_limb",
                self.min_limb.to_string(),
                "must be in [0, 20]",
            );
        }
        Ok(())
    }
}

/// Pixels by which a distance may fall short of the largest and still count toward the
/// palm's centre.
const NEAR_MAX: f32 = 0.5;

/// Weights of border runs by side: bottom, left or right, top (see `PalmFinder::border_limb`).
pub const SIDE_WEIGHTS: [f32; 3] = [1.0, 0.5, 0.25];

/// Where a limb leaves the frame.
#[derive(Clone, Copy, Debug)]
struct Entry {
    /// The middle of its border run.
    at: (f32, f32),
    /// The inward normal of that side.
    inward: (f32, f32),
}

/// How the limb (the wrist side) was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimbCue {
    /// The mask leaves the frame through its border there.
    Border,
    /// The thickest cluster of mask pixels around the palm (nothing reaches the border).
    Cluster,
    /// No limb: the axis is the image's up, nothing is cut.
    None,
}

/// The palm found in a mask, in the mask's pixel coordinates (x right, y down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Palm {
    /// Centre of the largest inscribed disc.
    pub centre: (f32, f32),
    /// Its radius.
    pub radius: f32,
    /// Unit axis from the wrist through the centre (toward the fingers).
    pub axis: (f32, f32),
    /// The wrist point (where the limb meets the body), if a limb was found.
    pub wrist: Option<(f32, f32)>,
    /// How the limb was found.
    pub cue: LimbCue,
}

impl Palm {
    /// The working square (in the mask's coordinates) the configuration places on this
    /// palm: centred ahead of the palm along the axis, turned so the axis points up.
    pub fn square(&self, c: &PalmConfig) -> TurnedSquare {
        let (ux, uy) = self.axis;
        let r = self.radius;
        TurnedSquare {
            cx: self.centre.0 + c.offset * r * ux,
            cy: self.centre.1 + c.offset * r * uy,
            side: c.side * r,
            // The square's up (0, −1) maps to (sin a, −cos a): that must be the axis.
            angle: libm::atan2f(ux, -uy),
        }
    }
}

/// Finds the palm in masks and cuts the forearm; owns its buffers.
#[derive(Debug, Clone, Default)]
pub struct PalmFinder {
    config: PalmConfig,
    /// Chamfer 3-4 distances to the background (3 per pixel step).
    chamfer: Chamfer,
    /// Boundary points around the disc: columns and rows.
    edge_x: Vec<i32>,
    edge_y: Vec<i32>,
    /// Pixels near the chamfer maximum with their exact squared distance.
    candidates: Vec<(i64, i64, f32)>,
    /// One row's flags of [`edge_pixels`].
    flags: Vec<u8>,
    /// The boundary points' columns, then rows, as `i16` (masks up to [`SMALL_SIDE`]).
    edge16: Vec<i16>,
}

/// The columns and rows holding object pixels of the packed `w`×`h` mask; `None` when it
/// has none.
fn object_bounds(
    mask: &[u8],
    w: usize,
    h: usize,
) -> Option<(std::ops::Range<usize>, std::ops::Range<usize>)> {
    let rows = mask[..w * h].chunks_exact(w);
    let y0 = rows.clone().position(|r| first_set(r).is_some())?;
    let y1 = h - rows.rev().position(|r| first_set(r).is_some())?;
    let (mut x0, mut x1) = (w, 0);
    for r in mask[y0 * w..y1 * w].chunks_exact(w) {
        if let Some(a) = first_set(r) {
            x0 = x0.min(a);
            x1 = x1.max(last_set(r).map_or(0, |b| b + 1));
        }
    }
    Some((x0..x1, y0..y1))
}

/// The first non-zero byte of `r`, eight bytes at a time (the mask is mostly background):
/// the labelling's scan.
fn first_set(r: &[u8]) -> Option<usize> {
    let x = crate::components::next_change(r, 0, true, false);
    (x < r.len()).then_some(x)
}

/// The last non-zero byte of `r`, eight bytes at a time from the end.
fn last_set(r: &[u8]) -> Option<usize> {
    let words = r.rchunks_exact(8);
    let head = words.remainder();
    for (k, c) in words.enumerate() {
        let v = u64::from_le_bytes(c.try_into().unwrap_or_default());
        if v != 0 {
            return Some(r.len() - 8 * (k + 1) + 7 - (v.leading_zeros() / 8) as usize);
        }
    }
    head.iter().rposition(|&v| v != 0)
}

/// Appends to `out` the background pixels of the packed mask (`w` wide, `mask.len() / w`
/// tall, non-zero = object) in columns `area.0` and rows `area.1` that have an object pixel
/// among their four neighbours in the frame, in raster order. Each row's pixels are flagged
/// at once (a loop the compiler vectorises), and the flags read eight at a time (most are
/// clear). A neighbour outside the frame is replaced by the pixel itself, background
/// wherever a flag can be set, so it adds nothing.
fn edge_pixels(
    mask: &[u8],
    w: usize,
    area: (std::ops::Range<usize>, std::ops::Range<usize>),
    flags: &mut Vec<u8>,
    out: (&mut Vec<i32>, &mut Vec<i32>),
) {
    let (xs, ys) = area;
    let (ex, ey) = out;
    let h = mask.len() / w.max(1);
    if xs.is_empty() || xs.end > w || ys.end > h {
        return;
    }
    let (x0, x1) = (xs.start, xs.end);
    // Columns whose left and right neighbours are both in the frame.
    let (a, b) = (x0.max(1), x1.min(w - 1));
    for y in ys {
        let row = &mask[y * w..(y + 1) * w];
        let above = if y > 0 {
            &mask[(y - 1) * w..y * w]
        } else {
            row
        };
        let below = if y + 1 < h {
            &mask[(y + 1) * w..(y + 2) * w]
        } else {
            row
        };
        let flag =
            |c: u8, l: u8, r: u8, u: u8, d: u8| u8::from(c == 0) & u8::from((l | r | u | d) != 0);
        flags.clear();
        flags.resize(x1 - x0, 0);
        if a < b {
            let inner = &mut flags[a - x0..b - x0];
            for ((((f, &c), &l), &r), (&u, &d)) in inner
                .iter_mut()
                .zip(&row[a..b])
                .zip(&row[a - 1..b - 1])
                .zip(&row[a + 1..b + 1])
                .zip(above[a..b].iter().zip(&below[a..b]))
            {
                *f = flag(c, l, r, u, d);
            }
        }
        // The frame's first and last columns, if in the area.
        for x in [x0, x1 - 1] {
            if x < a || x >= b {
                let (l, r) = (row[x.saturating_sub(1)], row[(x + 1).min(w - 1)]);
                flags[x - x0] = flag(row[x], l, r, above[x], below[x]);
            }
        }
        let mut words = flags.chunks_exact(8);
        let mut at = x0;
        for c in words.by_ref() {
            let mut v = u64::from_le_bytes(c.try_into().unwrap_or_default());
            while v != 0 {
                // Little-endian: the first column is the lowest byte.
                let k = (v.trailing_zeros() / 8) as usize;
                ex.push((at + k) as i32);
                ey.push(y as i32);
                v &= !(0xff << (8 * k));
            }
            at += 8;
        }
        for (k, &f) in words.remainder().iter().enumerate() {
            if f != 0 {
                ex.push((at + k) as i32);
                ey.push(y as i32);
            }
        }
    }
}

/// Masks up to this side keep every squared distance between two of their pixels within
/// `i16` (2 · 127² = 32,258), for [`nearest_sq16`].
const SMALL_SIDE: usize = 128;

/// [`nearest_sq`] in 16-bit lanes, whose multiply, add and minimum SSE2 has (the 32-bit
/// multiply and minimum need SSE4.1), for points and `(x, y)` in `0..SMALL_SIDE`.
#[inline]
fn nearest_sq16(xs: &[i16], ys: &[i16], x: i16, y: i16) -> i32 {
    if xs.is_empty() {
        return i32::MAX;
    }
    i32::from(nearest_in::<i16, 16>(xs, ys, x, y, i16::MAX))
}

/// The least squared distance from `(x, y)` to the points `(xs[k], ys[k])` (`i32::MAX`
/// when there are none).
#[inline]
fn nearest_sq(xs: &[i32], ys: &[i32], x: i32, y: i32) -> i32 {
    nearest_in::<i32, 8>(xs, ys, x, y, i32::MAX)
}

/// The least squared distance from `(x, y)` to the points, `far` when there are none:
/// `N` independent minima, so the loop vectorises.
#[inline(always)]
fn nearest_in<T, const N: usize>(xs: &[T], ys: &[T], x: T, y: T, far: T) -> T
where
    T: Copy
        + Ord
        + std::ops::Sub<Output = T>
        + std::ops::Mul<Output = T>
        + std::ops::Add<Output = T>,
{
    let d2 = |a: T, b: T| {
        let (dx, dy) = (a - x, b - y);
        dx * dx + dy * dy
    };
    let mut best = [far; N];
    let (cx, cy) = (xs.chunks_exact(N), ys.chunks_exact(N));
    let (rx, ry) = (cx.remainder(), cy.remainder());
    for (a, b) in cx.zip(cy) {
        for ((m, &a), &b) in best.iter_mut().zip(a).zip(b) {
            *m = (*m).min(d2(a, b));
        }
    }
    let m = best.into_iter().fold(far, T::min);
    rx.iter().zip(ry).fold(m, |m, (&a, &b)| m.min(d2(a, b)))
}

impl PalmFinder {
    /// A validated palm stage.
    pub fn new(config: PalmConfig) -> Result<Self, HlacError> {
        config.validate()?;
        Ok(Self {
            config,
            ..Self::default()
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PalmConfig {
        &self.config
    }

    /// Finds the palm in the packed `mask` (`width` × `height`, non-zero = object) and cuts
    /// the forearm from it in place. `None` when the mask is empty.
    pub fn find_and_cut(&mut self, mask: &mut [u8], width: usize, height: usize) -> Option<Palm> {
        let palm = self.find(mask, width, height)?;
        if palm.cue != LimbCue::None {
            let (cx, cy) = palm.centre;
            let (ux, uy) = palm.axis;
            let limit = -self.config.cut * palm.radius;
            // Only object pixels can change: the object's bounding box.
            let (xs, ys) = object_bounds(mask, width, height)?;
            for y in ys {
                let py = y as f32 + 0.5 - cy;
                let row = &mut mask[y * width..(y + 1) * width];
                for x in xs.clone() {
                    let px = x as f32 + 0.5 - cx;
                    if px * ux + py * uy < limit {
                        row[x] = 0;
                    }
                }
            }
        }
        Some(palm)
    }

    /// Finds the palm without changing the mask.
    pub fn find(&mut self, mask: &[u8], width: usize, height: usize) -> Option<Palm> {
        if width == 0 || height == 0 || mask.len() < width * height {
            return None;
        }
        let (centre, radius) = self.inscribed_disc(mask, width, height)?;
        let (cue, toward, inward) = match self.border_limb(mask, width, height, radius) {
            Some(e) => (LimbCue::Border, e.at, Some(e.inward)),
            None => match self.cluster_limb(mask, width, height, centre, radius) {
                Some(d) => (LimbCue::Cluster, d, None),
                None => {
                    return Some(Palm {
                        centre,
                        radius,
                        axis: (0.0, -1.0),
                        wrist: None,
                        cue: LimbCue::None,
                    });
                }
            },
        };
        let unit = |(dx, dy): (f32, f32)| {
            let len = (dx * dx + dy * dy).sqrt();
            (len > 1e-3).then(|| (dx / len, dy / len))
        };
        let (wrist, axis) = match self.wrist_point(mask, width, height, centre, radius, toward) {
            Some(w) => (w, unit((centre.0 - w.0, centre.1 - w.1))),
            // The limb leaves right at the edge, inside the annulus: its course is not in
            // view, so the axis is the edge's inward normal.
            None => (
                toward,
                inward.or_else(|| unit((centre.0 - toward.0, centre.1 - toward.1))),
            ),
        };
        Some(Palm {
            centre,
            radius,
            axis: axis.unwrap_or((0.0, -1.0)),
            wrist: Some(wrist),
            cue,
        })
    }

    /// The largest disc inside the mask: its centre (the mean of the pixels whose exact
    /// distance to the background is within one pixel of the largest, near the largest) and
    /// its radius (that largest distance). Distances are to in-frame background pixels: the
    /// frame's outside continues its edge pixels, so an object the frame cuts (a palm at the
    /// border) is not made thinner by the cut. `None` without object or background.
    ///
    /// A chamfer 3-4 distance transform (two raster passes, within 8 % of the Euclidean
    /// distance) finds where the disc lies; exact distances are then taken only there, to
    /// the background pixels next to the object around it.
    fn inscribed_disc(&mut self, mask: &[u8], w: usize, h: usize) -> Option<((f32, f32), f32)> {
        // Only object pixels change, so the passes visit the object's bounding box alone;
        // everything outside it stays 0.
        let (xs, ys) = object_bounds(mask, w, h)?;
        let (best, at) = self.chamfer.run(mask, w, h, xs, ys);
        if best == 0 || best >= FAR {
            return None;
        }
        // Exact distances near the chamfer's maximum.
        let approx = best as f32 / 3.0;
        let (ax, ay) = ((at % w) as i64, (at / w) as i64);
        let near = (0.5 * approx).ceil() as i64 + 2;
        let reach = near + (1.2 * approx).ceil() as i64 + 3;
        let (bx0, bx1) = ((ax - reach).max(0), (ax + reach + 1).min(w as i64));
        let (by0, by1) = ((ay - reach).max(0), (ay + reach + 1).min(h as i64));
        self.edge_x.clear();
        self.edge_y.clear();
        edge_pixels(
            mask,
            w,
            (bx0 as usize..bx1 as usize, by0 as usize..by1 as usize),
            &mut self.flags,
            (&mut self.edge_x, &mut self.edge_y),
        );
        if self.edge_x.is_empty() {
            return None;
        }
        let floor = (0.85 * best as f32) as u16;
        self.candidates.clear();
        let small = w <= SMALL_SIDE && h <= SMALL_SIDE;
        if small {
            self.edge16.clear();
            self.edge16.extend(self.edge_x.iter().map(|&v| v as i16));
            self.edge16.extend(self.edge_y.iter().map(|&v| v as i16));
        }
        let (ex16, ey16) = self.edge16.split_at(self.edge16.len() / 2);
        for y in (ay - near).max(0)..(ay + near + 1).min(h as i64) {
            for x in (ax - near).max(0)..(ax + near + 1).min(w as i64) {
                if self.chamfer.at(x as usize, y as usize) < floor {
                    continue;
                }
                // Squared distances between pixels are whole numbers (exact in f32 up to
                // 2^24, far beyond any mask), so the nearest is found in integers.
                let d2 = if small {
                    nearest_sq16(ex16, ey16, x as i16, y as i16)
                } else {
                    nearest_sq(&self.edge_x, &self.edge_y, x as i32, y as i32)
                };
                self.candidates.push((x, y, d2 as f32));
            }
        }
        let &(bx, by, b2) = self
            .candidates
            .iter()
            .max_by(|a, b| a.2.total_cmp(&b.2).then(b.1.cmp(&a.1)).then(b.0.cmp(&a.0)))?;
        let radius = b2.sqrt();
        // The centre: the mean of the candidates within a fraction of a pixel of the
        // largest distance (a flat ridge gives its middle).
        let lo = (radius - NEAR_MAX).max(0.0).powi(2);
        let (mut sx, mut sy, mut n) = (0f32, 0f32, 0f32);
        for &(x, y, d2) in &self.candidates {
            let (dx, dy) = ((x - bx) as f32, (y - by) as f32);
            if d2 >= lo && dx * dx + dy * dy <= b2 {
                sx += x as f32;
                sy += y as f32;
                n += 1.0;
            }
        }
        Some(((sx / n + 0.5, sy / n + 0.5), radius))
    }

    /// Where the limb leaves the frame: the middle of the best run of mask pixels along one
    /// side of the border, and that side's inward normal. A run's score is its length times
    /// its side's weight ([`SIDE_WEIGHTS`]: a hand seen by a camera mostly enters from below,
    /// seldom from the side, rarely from above); runs shorter than `min_limb · r` (a
    /// fingertip touching the edge) do not count, nor does a side covered end to end.
    fn border_limb(&self, mask: &[u8], w: usize, h: usize, r: f32) -> Option<Entry> {
        let mut best: Option<(f32, Entry)> = None;
        // Sides: bottom, left, right, top; each as its pixels in order and inward normal.
        type Side = (Vec<(usize, usize)>, (f32, f32), f32);
        let sides: [Side; 4] = [
            (
                (0..w).map(|x| (x, h - 1)).collect(),
                (0.0, -1.0),
                SIDE_WEIGHTS[0],
            ),
            (
                (0..h).map(|y| (0, y)).collect(),
                (1.0, 0.0),
                SIDE_WEIGHTS[1],
            ),
            (
                (0..h).map(|y| (w - 1, y)).collect(),
                (-1.0, 0.0),
                SIDE_WEIGHTS[1],
            ),
            (
                (0..w).map(|x| (x, 0)).collect(),
                (0.0, 1.0),
                SIDE_WEIGHTS[2],
            ),
        ];
        for (pixels, inward, weight) in sides {
            let on = |&(x, y): &(usize, usize)| mask[y * w + x] != 0;
            if pixels.iter().all(on) {
                continue;
            }
            let mut k = 0;
            while k < pixels.len() {
                if !on(&pixels[k]) {
                    k += 1;
                    continue;
                }
                let start = k;
                while k < pixels.len() && on(&pixels[k]) {
                    k += 1;
                }
                let len = k - start;
                if (len as f32) < self.config.min_limb * r {
                    continue;
                }
                let score = len as f32 * weight;
                if best.is_none_or(|(s, _)| score > s) {
                    let (a, b) = (pixels[start], pixels[k - 1]);
                    let mid = (
                        (a.0 + b.0) as f32 / 2.0 + 0.5,
                        (a.1 + b.1) as f32 / 2.0 + 0.5,
                    );
                    best = Some((score, Entry { at: mid, inward }));
                }
            }
        }
        best.map(|(_, e)| e)
    }

    /// The direction of the thickest angular cluster of mask pixels in the annulus around
    /// the palm, weighted toward the image's bottom; a point on it, or `None` when the
    /// annulus is empty.
    fn cluster_limb(
        &self,
        mask: &[u8],
        w: usize,
        h: usize,
        c: (f32, f32),
        r: f32,
    ) -> Option<(f32, f32)> {
        const BINS: usize = 36;
        let mut hist = [0f32; BINS];
        self.annulus_pixels(mask, w, h, c, r, |dx, dy| {
            let a = libm::atan2f(dy, dx);
            let b = (((a / std::f32::consts::TAU) + 1.0) * BINS as f32) as usize % BINS;
            hist[b] += 1.0;
        });
        if hist.iter().all(|&v| v == 0.0) {
            return None;
        }
        // Clusters: runs of occupied bins (circular).
        let start = (0..BINS).find(|&b| hist[b] == 0.0);
        let Some(start) = start else {
            // The annulus is full all round: no limb stands out.
            return None;
        };
        let mut best: Option<(f32, f32)> = None; // (score, angle)
        let mut k = 0;
        while k < BINS {
            let b = (start + k) % BINS;
            if hist[b] == 0.0 {
                k += 1;
                continue;
            }
            let (mut count, mut sx, mut sy) = (0f32, 0f32, 0f32);
            while k < BINS && hist[(start + k) % BINS] > 0.0 {
                let bb = (start + k) % BINS;
                let a = (bb as f32 + 0.5) / BINS as f32 * std::f32::consts::TAU;
                count += hist[bb];
                sx += hist[bb] * libm::cosf(a);
                sy += hist[bb] * libm::sinf(a);
                k += 1;
            }
            let angle = libm::atan2f(sy, sx);
            // Image y points down: sin(angle) = 1 is straight below the palm.
            let score = count * (1.0 + libm::sinf(angle)).max(0.05);
            if best.is_none_or(|(s, _)| score > s) {
                best = Some((score, angle));
            }
        }
        let (_, angle) = best?;
        let d = self.config.annulus.1 * r;
        Some((c.0 + d * libm::cosf(angle), c.1 + d * libm::sinf(angle)))
    }

    /// The centroid of the mask pixels in the annulus within 45° of the direction toward
    /// `toward`.
    fn wrist_point(
        &self,
        mask: &[u8],
        w: usize,
        h: usize,
        c: (f32, f32),
        r: f32,
        toward: (f32, f32),
    ) -> Option<(f32, f32)> {
        let (tx, ty) = (toward.0 - c.0, toward.1 - c.1);
        let tl = (tx * tx + ty * ty).sqrt();
        if tl < 1e-3 {
            return None;
        }
        let (tx, ty) = (tx / tl, ty / tl);
        let (mut sx, mut sy, mut n) = (0f32, 0f32, 0f32);
        self.annulus_pixels(mask, w, h, c, r, |dx, dy| {
            let d = (dx * dx + dy * dy).sqrt();
            if dx * tx + dy * ty >= std::f32::consts::FRAC_1_SQRT_2 * d {
                sx += dx;
                sy += dy;
                n += 1.0;
            }
        });
        // A few pixels (a corner of the annulus clipping the frame) say nothing of the
        // limb's course: at least a limb's width across the annulus's depth.
        let depth = (self.config.annulus.1 - self.config.annulus.0) * r;
        let needed = (self.config.min_limb * r * depth).max(1.0);
        (n >= needed).then(|| (c.0 + sx / n, c.1 + sy / n))
    }

    /// Calls `f(dx, dy)` for every mask pixel whose centre lies in the annulus around `c`.
    fn annulus_pixels(
        &self,
        mask: &[u8],
        w: usize,
        h: usize,
        c: (f32, f32),
        r: f32,
        mut f: impl FnMut(f32, f32),
    ) {
        let (inner, outer) = (self.config.annulus.0 * r, self.config.annulus.1 * r);
        let (i2, o2) = (inner * inner, outer * outer);
        let x0 = ((c.0 - outer).floor().max(0.0)) as usize;
        let x1 = ((c.0 + outer).ceil().max(0.0) as usize).min(w);
        let y0 = ((c.1 - outer).floor().max(0.0)) as usize;
        let y1 = ((c.1 + outer).ceil().max(0.0) as usize).min(h);
        for y in y0..y1 {
            let dy = y as f32 + 0.5 - c.1;
            for x in x0..x1 {
                if mask[y * w + x] == 0 {
                    continue;
                }
                let dx = x as f32 + 0.5 - c.0;
                let d2 = dx * dx + dy * dy;
                if d2 >= i2 && d2 <= o2 {
                    f(dx, dy);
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
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// `centre_in_square` names the point of the working square that the palm's
        /// centre maps to, for any palm and any square layout.
        #[test]
        fn the_palm_centre_lies_where_centre_in_square_says(
            x in 0.0f32..300.0,
            y in 0.0f32..300.0,
            radius in 1.0f32..50.0,
            turn in -3.1f32..3.1,
            offset in -3.0f32..3.0,
            side in 2.0f32..12.0,
        ) {
            let palm = Palm {
                centre: (x, y),
                radius,
                axis: (libm::sinf(turn), -libm::cosf(turn)),
                wrist: None,
                cue: LimbCue::None,
            };
            let config = PalmConfig { offset, side, ..PalmConfig::default() };
            let square = palm.square(&config);
            let [u, v] = config.centre_in_square();
            let (fx, fy) = square.to_frame((u - 0.5) * square.side, (v - 0.5) * square.side);
            prop_assert!((fx - x).abs() < 1e-3 * (1.0 + radius) && (fy - y).abs() < 1e-3 * (1.0 + radius),
                "({fx}, {fy}) vs ({x}, {y})");
        }

        /// The integer nearest-point search equals the f32 fold it replaced, bit for bit.
        #[test]
        fn nearest_sq_equals_the_float_fold(
            points in proptest::collection::vec((0i32..1100, 0i32..1100), 1..60),
            x in 0i32..1100,
            y in 0i32..1100,
        ) {
            let (xs, ys): (Vec<i32>, Vec<i32>) = points.iter().copied().unzip();
            let (xf, yf) = (x as f32, y as f32);
            let fold = points
                .iter()
                .map(|&(ex, ey)| {
                    let (ex, ey) = (ex as f32, ey as f32);
                    (ex - xf) * (ex - xf) + (ey - yf) * (ey - yf)
                })
                .fold(f32::INFINITY, f32::min);
            prop_assert_eq!((nearest_sq(&xs, &ys, x, y) as f32).to_bits(), fold.to_bits());
        }

        /// The 16-bit nearest-point search equals the 32-bit one on masks up to SMALL_SIDE.
        #[test]
        fn nearest_sq16_equals_nearest_sq(
            points in proptest::collection::vec((0i32..SMALL_SIDE as i32, 0i32..SMALL_SIDE as i32), 0..80),
            x in 0i32..SMALL_SIDE as i32,
            y in 0i32..SMALL_SIDE as i32,
        ) {
            let (xs, ys): (Vec<i32>, Vec<i32>) = points.iter().copied().unzip();
            let small = |v: &[i32]| v.iter().map(|&c| c as i16).collect::<Vec<i16>>();
            prop_assert_eq!(
                nearest_sq16(&small(&xs), &small(&ys), x as i16, y as i16),
                nearest_sq(&xs, &ys, x, y)
            );
        }

        /// The word-at-a-time scans find the bytes the plain scans find.
        #[test]
        fn first_and_last_set_bytes_are_the_plain_scans(
            cells in proptest::collection::vec(prop_oneof![6 => Just(0u8), 1 => any::<u8>()], 0..70),
        ) {
            prop_assert_eq!(first_set(&cells), cells.iter().position(|&v| v != 0));
            prop_assert_eq!(last_set(&cells), cells.iter().rposition(|&v| v != 0));
        }

        /// The row-at-once edge scan finds the pixels, in the order, of the pixel-by-pixel
        /// scan it replaced, for any area of any mask (the frame's edges included).
        #[test]
        fn edge_pixels_are_the_plain_scans(
            w in 1usize..40,
            h in 1usize..30,
            area in (0usize..40, 0usize..41, 0usize..30, 0usize..31),
            cells in proptest::collection::vec(prop_oneof![2 => Just(0u8), 1 => any::<u8>()], 1200),
        ) {
            let mask = &cells[..w * h];
            let xs = area.0.min(w)..area.1.min(w);
            let ys = area.2.min(h)..area.3.min(h);
            let mut want = (Vec::new(), Vec::new());
            for y in ys.clone() {
                let row = &mask[y * w..(y + 1) * w];
                let above = (y > 0).then(|| &mask[(y - 1) * w..y * w]);
                let below = (y + 1 < h).then(|| &mask[(y + 1) * w..(y + 2) * w]);
                for x in xs.clone() {
                    if row[x] != 0 {
                        continue;
                    }
                    let next = (x > 0 && row[x - 1] != 0)
                        || (x + 1 < w && row[x + 1] != 0)
                        || above.is_some_and(|r| r[x] != 0)
                        || below.is_some_and(|r| r[x] != 0);
                    if next {
                        want.0.push(x as i32);
                        want.1.push(y as i32);
                    }
                }
            }
            let mut got = (Vec::new(), Vec::new());
            edge_pixels(mask, w, (xs, ys), &mut Vec::new(), (&mut got.0, &mut got.1));
            prop_assert_eq!(got, want);
        }

        /// The object's bounding box is that of its pixels.
        #[test]
        fn object_bounds_bound_the_object(
            w in 1usize..20,
            h in 1usize..20,
            cells in proptest::collection::vec(prop_oneof![4 => Just(0u8), 1 => any::<u8>()], 400),
        ) {
            let mask = &cells[..w * h];
            let on: Vec<(usize, usize)> = (0..w * h)
                .filter(|&i| mask[i] != 0)
                .map(|i| (i % w, i / w))
                .collect();
            let want = (!on.is_empty()).then(|| {
                let x0 = on.iter().map(|p| p.0).min().unwrap_or(0);
                let x1 = on.iter().map(|p| p.0).max().unwrap_or(0) + 1;
                let y0 = on.iter().map(|p| p.1).min().unwrap_or(0);
                let y1 = on.iter().map(|p| p.1).max().unwrap_or(0) + 1;
                (x0..x1, y0..y1)
            });
            prop_assert_eq!(object_bounds(mask, w, h), want);
        }
    }

    /// Brute-force squared distance to the nearest background pixel. The outside repeats
    /// the edge pixels, so its background is never nearer than the edge's own.
    fn brute(mask: &[u8], w: usize, h: usize, x: usize, y: usize) -> f32 {
        let mut best = f32::INFINITY;
        for yy in 0..h as i64 {
            for xx in 0..w as i64 {
                if mask[yy as usize * w + xx as usize] != 0 {
                    continue;
                }
                let (dx, dy) = (xx - x as i64, yy - y as i64);
                best = best.min((dx * dx + dy * dy) as f32);
            }
        }
        best
    }

    #[test]
    fn the_inscribed_disc_is_the_largest_exact_distance() {
        let (w, h) = (23, 17);
        let mut f = PalmFinder::new(PalmConfig::default()).unwrap();
        for seed in 0..40u64 {
            // Blobs: a random disc and noise, so the largest distance varies.
            let mut state = seed;
            let mut rnd = || {
                state = copycat_base::splitmix64(state);
                state
            };
            let (cx, cy, r) = (
                (rnd() % w as u64) as f32,
                (rnd() % h as u64) as f32,
                2.0 + (rnd() % 9) as f32,
            );
            let mask: Vec<u8> = (0..w * h)
                .map(|i| {
                    let (dx, dy) = ((i % w) as f32 - cx, (i / w) as f32 - cy);
                    u8::from(dx * dx + dy * dy <= r * r || rnd() % 10 == 0)
                })
                .collect();
            let mut want = 0f32;
            for y in 0..h {
                for x in 0..w {
                    if mask[y * w + x] != 0 {
                        want = want.max(brute(&mask, w, h, x, y));
                    }
                }
            }
            match f.inscribed_disc(&mask, w, h) {
                Some((_, radius)) => assert!(
                    (radius - want.sqrt()).abs() < 1e-5,
                    "seed {seed}: {radius} vs {}",
                    want.sqrt()
                ),
                None => assert!(want == 0.0 || want == f32::INFINITY, "seed {seed}"),
            }
        }
    }

    /// A disc of radius `r` at `(cx, cy)` and a band `bw` wide from it to the bottom edge.
    fn hand(w: usize, h: usize, cx: f32, cy: f32, r: f32, bw: f32) -> Vec<u8> {
        let mut m = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                let disc = dx * dx + dy * dy <= r * r;
                let arm = dx.abs() <= bw / 2.0 && dy >= 0.0;
                m[y * w + x] = u8::from(disc || arm);
            }
        }
        m
    }

    #[test]
    fn a_disc_with_an_arm_gives_its_centre_radius_and_an_upward_axis() {
        let (w, h) = (120, 100);
        let mut m = hand(w, h, 60.0, 40.0, 15.0, 16.0);
        let mut f = PalmFinder::new(PalmConfig::default()).unwrap();
        let p = f.find_and_cut(&mut m, w, h).unwrap();
        assert_eq!(p.cue, LimbCue::Border);
        assert!(
            (p.centre.0 - 60.0).abs() < 1.0 && (p.centre.1 - 40.0).abs() < 1.0,
            "{p:?}"
        );
        assert!((p.radius - 15.0).abs() < 1.0, "{p:?}");
        assert!(p.axis.0.abs() < 0.02 && p.axis.1 < -0.999, "{p:?}");
        // The arm is cut 1.3 r below the centre.
        let cut_row = (40.0 + 1.3 * p.radius).ceil() as usize + 1;
        assert!((cut_row..h).all(|y| m[y * w + 60] == 0));
        assert_eq!(m[(40 + 15) * w + 60], 1);
        let sq = p.square(f.config());
        assert!(sq.angle.abs() < 0.02 && (sq.side - 7.0 * p.radius).abs() < 1e-3);
    }

    #[test]
    fn a_tilted_arm_turns_the_axis_and_no_arm_means_up() {
        let (w, h) = (100, 100);
        // An arm leaving toward the bottom right at 45°.
        let mut m = vec![0u8; w * h];
        let (cx, cy, r) = (40.0f32, 40.0f32, 12.0f32);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                let along = (dx + dy) / 2f32.sqrt();
                let across = (dx - dy) / 2f32.sqrt();
                let arm = along >= 0.0 && across.abs() <= 7.0;
                m[y * w + x] = u8::from(dx * dx + dy * dy <= r * r || arm);
            }
        }
        let mut f = PalmFinder::new(PalmConfig::default()).unwrap();
        let p = f.find(&m, w, h).unwrap();
        let s = std::f32::consts::FRAC_1_SQRT_2;
        assert!(
            (p.axis.0 + s).abs() < 0.05 && (p.axis.1 + s).abs() < 0.05,
            "{p:?}"
        );
        // A lone disc: no limb, the axis is up.
        let lone = hand(w, h, 50.0, 50.0, 10.0, 0.0);
        let p = f.find(&lone, w, h).unwrap();
        assert_eq!((p.cue, p.axis), (LimbCue::None, (0.0, -1.0)));
        assert!(f.find(&vec![0u8; w * h], w, h).is_none());
    }
}
