//! Position correction: find the object against a plain background, and choose the square
//! region that centres and scale-normalises it. Generic: it knows nothing of hands.
//!
//! 1. **Survey.** The frame is reduced by block means (eq. 1, the longer side to 64
//!    blocks, two evenly spaced rows of each block read) and segmented like the contour stage: Otsu's threshold, background = the
//!    class holding most of the border, no object when the contrast is below
//!    [`LocaliseConfig::min_contrast`].
//! 2. **Bounding box.** Survey components smaller than
//!    [`LocaliseConfig::min_component`] of the largest are dropped; rows and columns of the
//!    survey holding at least two object pixels give a coarse box; each side is then refined at full
//!    resolution by scanning a band of frame rows or columns (one survey block either side
//!    of the coarse edge) with the same threshold.
//! 3. **Touching borders.** A side of the box within one survey block of the frame edge
//!    touches it: the object may continue beyond the frame (a forearm leaving the bottom),
//!    so its extent along that axis is not a property of the object.
//! 4. **Size.** The side `S` of the object square is the largest extent over the axes that
//!    touch no border; an axis that touches one contributes its extent capped at
//!    [`LocaliseConfig::along_cap`] × that. So once enough of a forearm is visible, how much
//!    more is visible changes nothing. (If both axes touch borders, `S` is the larger
//!    extent.) The region's side is `S × (1 + 2 × margin)`.
//! 5. **Placement.** Along an axis that touches one border, the region is anchored on the
//!    opposite side (its edge `margin × S` beyond the object's far edge); along an axis that
//!    touches none or both, it is centred on the box.
//!
//! The region may extend beyond the frame; the reduction replicates edge pixels there, so
//! the object continues rather than ending in an artificial line.

use crate::components::Components;
use crate::contour::{Segmentation, segment};
use crate::reduce::{ReduceScratch, SquareRegion, TurnedSquare, reduce_rows};
use crate::{GrayView, HlacError};

/// Parameters of the localisation stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocaliseConfig {
    /// Free space around the object on each side, as a fraction of its size (default
    /// 0.08: the object spans about 54 of 64 pixels).
    pub margin: f32,
    /// Cap on the extent along an axis whose object touches a frame border, relative to
    /// the extent across (default 1.5).
    pub along_cap: f32,
    /// Smallest object/background contrast in grey levels (default 12); below it the frame
    /// is taken as empty and the paper's fixed placement is used.
    pub min_contrast: u8,
    /// Survey components smaller than this fraction of the largest are ignored (default
    /// 0.05), so a speck or a shaded corner does not stretch the box.
    pub min_component: f32,
    /// Undo the object's in-plane rotation (default on). When the object leaves the frame
    /// through exactly one border (a forearm), the axis of the part crossing that border is
    /// measured and the region is turned so that this axis is perpendicular to the border;
    /// otherwise the region is turned by 0°. Either way the turned reduction is used, so
    /// frames with and without rotation are resampled the same way.
    pub derotate: bool,
    /// Largest rotation undone, in degrees (default 30); a larger measured angle is clamped.
    pub max_rotation_deg: f32,
}

impl Default for LocaliseConfig {
    fn default() -> Self {
        Self {
            margin: 0.08,
            along_cap: 1.5,
            min_contrast: 12,
            min_component: 0.05,
            derotate: true,
            max_rotation_deg: 30.0,
        }
    }
}

impl LocaliseConfig {
    /// Checks the ranges: `0 <= margin <= 1`, `0.25 <= along_cap <= 16`.
    pub fn validate(&self) -> Result<(), HlacError> {
        if !(0.0..=1.0).contains(&self.margin) {
            return Err(HlacError::InvalidConfig {
                field: "LocaliseConfig.margin",
                value: self.margin.to_string(),
                reason: "must be in [0, 1]",
            });
        }
        if !(0.25..=16.0).contains(&self.along_cap) {
            return Err(HlacError::InvalidConfig {
                field: "LocaliseConfig.along_cap",
                value: self.along_cap.to_string(),
                reason: "must be in [0.25, 16]",
            });
        }
        if !(0.0..=1.0).contains(&self.min_component) {
            return Err(HlacError::InvalidConfig {
                field: "LocaliseConfig.min_component",
                value: self.min_component.to_string(),
                reason: "must be in [0, 1]",
            });
        }
        if !(0.0..=60.0).contains(&self.max_rotation_deg) {
            return Err(HlacError::InvalidConfig {
                field: "LocaliseConfig.max_rotation_deg",
                value: self.max_rotation_deg.to_string(),
                reason: "must be in [0, 60]",
            });
        }
        Ok(())
    }
}

/// Where the object was found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Located {
    /// The square region to reduce.
    pub region: SquareRegion,
    /// Object bounding box in frame pixels, inclusive: `(x0, y0, x1, y1)`.
    pub bbox: (usize, usize, usize, usize),
    /// Which frame borders the object touches: left, top, right, bottom.
    pub touches: [bool; 4],
    /// With [`LocaliseConfig::derotate`]: the turned square to reduce instead of `region`
    /// (`region` is then the axis-aligned square around the object, for display).
    pub turned: Option<TurnedSquare>,
}

/// Side of the survey image: the frame's longer side is reduced to this many blocks.
const SURVEY: usize = 64;
/// Rows per survey block actually read (the box is refined at full resolution anyway).
const SURVEY_ROWS: usize = 2;
/// Object pixels a survey row or column needs to count (specks do not).
const MIN_SURVEY_COUNT: u32 = 2;
/// Object pixels a full-resolution row or column needs in the refinement.
const MIN_FULL_COUNT: u32 = 2;

/// Reusable localiser.
#[derive(Debug, Clone)]
pub struct Localiser {
    config: LocaliseConfig,
    survey: Vec<u8>,
    reduce: ReduceScratch,
    rows: Vec<u32>,
    cols: Vec<u32>,
    band: Vec<u32>,
    mask: Vec<u8>,
    components: Components,
    last_segmentation: Segmentation,
}

/// Asks the cache for every row of the frame before the survey reads it. A fresh camera
/// frame is not in the cache, and the survey's sparse rows (two of every block) defeat the
/// hardware's own prefetching: issued all at once, the loads overlap (≈ 10 % of a frame's
/// features, `cargo bench -p copycat-eval --bench frame -- features_only`). A hint only:
/// results do not depend on it.
#[inline]
pub(crate) fn prefetch_frame(frame: GrayView<'_>) {
    #[cfg(target_arch = "x86_64")]
    for y in 0..frame.height() {
        let row = frame.row(y);
        let fetch = |off: usize| {
            // SAFETY: the address lies inside the row, and a prefetch never faults anyway.
            #[allow(unused_unsafe)]
            unsafe {
                use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
                _mm_prefetch::<_MM_HINT_T0>(row.as_ptr().add(off).cast());
            }
        };
        // Every 64-byte line the row touches: steps of 64, and its last byte. A plain
        // loop: an iterator chain here costs more than the prefetches.
        let mut off = 0;
        while off < row.len() {
            fetch(off);
            off += 64;
        }
        if row.len() > 1 {
            fetch(row.len() - 1);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = frame;
}

/// Start of survey block `j` in frame pixels.
fn survey_start(j: usize, side: usize) -> usize {
    j * side / SURVEY
}

impl Localiser {
    /// A validated localiser.
    pub fn new(config: LocaliseConfig) -> Result<Self, HlacError> {
        config.validate()?;
        Ok(Self {
            config,
            survey: vec![0; SURVEY * SURVEY],
            reduce: ReduceScratch::new(),
            rows: Vec::new(),
            cols: Vec::new(),
            band: Vec::new(),
            mask: Vec::new(),
            components: Components::default(),
            last_segmentation: Segmentation::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &LocaliseConfig {
        &self.config
    }

    /// Segmentation of the last survey.
    pub fn segmentation(&self) -> Segmentation {
        self.last_segmentation
    }

    /// Finds the object; `None` for an empty frame or one without an object.
    pub fn locate(&mut self, frame: GrayView<'_>) -> Option<Located> {
        #[cfg(target_arch = "x86_64")]
        if crate::kernel::avx2_supported() {
            // SAFETY: AVX2 was detected on this CPU just above.
            return unsafe { self.locate_avx2(frame) };
        }
        self.locate_body(frame)
    }

    /// The same code compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn locate_avx2(&mut self, frame: GrayView<'_>) -> Option<Located> {
        self.locate_body(frame)
    }

    #[inline(always)]
    fn locate_body(&mut self, frame: GrayView<'_>) -> Option<Located> {
        if frame.is_empty() {
            return None;
        }
        let (w, h) = (frame.width(), frame.height());
        let side = w.max(h);
        // Survey: the paper's reduction over a square as large as the longer side, anchored
        // top-left; only its blocks that cover the frame are used.
        let region = SquareRegion { x: 0, y: 0, side };
        prefetch_frame(frame);
        reduce_rows(
            frame,
            region,
            SURVEY,
            &mut self.survey,
            &mut self.reduce,
            SURVEY_ROWS,
        )
        .ok()?;
        let covering = |n: usize| {
            (0..SURVEY)
                .take_while(|&j| survey_start(j, side) < n)
                .count()
        };
        let (sw, sh) = (covering(w), covering(h));
        let survey = GrayView::with_stride(&self.survey, sw, sh, SURVEY).ok()?;
        let seg = segment(&survey, self.config.min_contrast);
        self.last_segmentation = seg;
        if !seg.found {
            return None;
        }
        // Survey mask with small components (specks, shaded corners) dropped.
        self.mask.clear();
        self.mask.resize(sw * sh, 0);
        for y in 0..sh {
            for (m, &v) in self.mask[y * sw..(y + 1) * sw]
                .iter_mut()
                .zip(survey.row(y))
            {
                *m = u8::from(seg.is_object(v));
            }
        }
        self.components
            .keep_large(&mut self.mask, sw, sh, sw, 0, self.config.min_component);
        self.rows.clear();
        self.rows.resize(sh, 0);
        self.cols.clear();
        self.cols.resize(sw, 0);
        for (r, mask) in self.rows.iter_mut().zip(self.mask.chunks_exact(sw)) {
            // The row total in a register (a store per pixel into `rows` would serialise).
            let mut total = 0u32;
            for (c, &m) in self.cols.iter_mut().zip(mask) {
                let o = u32::from(m);
                total += o;
                *c += o;
            }
            *r = total;
        }
        let first = |v: &[u32]| v.iter().position(|&c| c >= MIN_SURVEY_COUNT);
        let last = |v: &[u32]| v.iter().rposition(|&c| c >= MIN_SURVEY_COUNT);
        let (sx0, sx1) = (first(&self.cols)?, last(&self.cols)?);
        let (sy0, sy1) = (first(&self.rows)?, last(&self.rows)?);
        // Coarse box in frame pixels, and the refinement band half-width.
        let b = side.div_ceil(SURVEY);
        let (fx0, fx1) = (
            survey_start(sx0, side),
            survey_start(sx1 + 1, side).min(w) - 1,
        );
        let (fy0, fy1) = (
            survey_start(sy0, side),
            survey_start(sy1 + 1, side).min(h) - 1,
        );
        // The coarse edge (blocks at least half covered, roughly) is within a block of the
        // true one.
        let band = |c: usize, n: usize| (c.saturating_sub(b + 1), (c + b + 1).min(n - 1));
        // Object test as arithmetic (vectorises): (v > t) XOR "object is dark".
        let obj = ObjTest {
            threshold: seg.threshold,
            flip: u32::from(!seg.object_is_bright),
        };
        let row_count =
            |y: usize| -> u32 { frame.row(y)[fx0..=fx1].iter().map(|&v| obj.of(v)).sum() };
        let (lo, hi) = band(fy0, h);
        let y0 = (lo..=hi)
            .find(|&y| row_count(y) >= MIN_FULL_COUNT)
            .unwrap_or(fy0);
        let (lo, hi) = band(fy1, h);
        let y1 = (lo..=hi)
            .rev()
            .find(|&y| row_count(y) >= MIN_FULL_COUNT)
            .unwrap_or(fy1);
        let (y0, y1) = (y0.min(y1), y0.max(y1));
        // Columns: count object pixels of the two bands row by row (contiguous reads).
        let (llo, lhi) = band(fx0, w);
        let (rlo, rhi) = band(fx1, w);
        let (nl, nr) = (lhi - llo + 1, rhi - rlo + 1);
        self.band.clear();
        self.band.resize(nl + nr, 0);
        for y in y0..=y1 {
            let row = frame.row(y);
            let (left, right) = self.band.split_at_mut(nl);
            for (c, &v) in left.iter_mut().zip(&row[llo..=lhi]) {
                *c += obj.of(v);
            }
            for (c, &v) in right.iter_mut().zip(&row[rlo..=rhi]) {
                *c += obj.of(v);
            }
        }
        let x0 = self.band[..nl]
            .iter()
            .position(|&c| c >= MIN_FULL_COUNT)
            .map_or(fx0, |i| llo + i);
        let x1 = self.band[nl..]
            .iter()
            .rposition(|&c| c >= MIN_FULL_COUNT)
            .map_or(fx1, |i| rlo + i);
        let (x0, x1) = (x0.min(x1), x0.max(x1));
        let touches = [x0 < b, y0 < b, x1 + b >= w, y1 + b >= h];
        let bbox = (x0, y0, x1, y1);
        let turned = self.config.derotate.then(|| {
            let max = self.config.max_rotation_deg.to_radians();
            let angle = axis_angle(frame, obj, bbox, touches).clamp(-max, max);
            self.turned_square(frame, obj, bbox, touches, angle, (sw, sh, side))
        });
        Some(Located {
            region: self.region_for(bbox, touches),
            bbox,
            touches,
            turned,
        })
    }

    /// The turned square for an object whose axis is `angle` from the vertical: the object's
    /// extent in turned coordinates (coarse from the survey mask, refined at full resolution
    /// by scanning turned lines), then the placement of [`Self::region_for`] in those
    /// coordinates.
    fn turned_square(
        &self,
        frame: GrayView<'_>,
        obj: ObjTest,
        bbox: (usize, usize, usize, usize),
        touches: [bool; 4],
        angle: f32,
        (sw, sh, side): (usize, usize, usize),
    ) -> TurnedSquare {
        let (x0, y0, x1, y1) = bbox;
        // Pivot: the centre of the axis-aligned box.
        let (px, py) = ((x0 + x1 + 1) as f32 / 2.0, (y0 + y1 + 1) as f32 / 2.0);
        let (sn, cs) = (libm::sinf(angle), libm::cosf(angle));
        // Turned coordinates (u, v) about the pivot → frame point.
        let to_frame = move |u: f32, v: f32| (px + cs * u - sn * v, py + sn * u + cs * v);
        // Extent in turned coordinates, `[lo, hi)` on each axis.
        let (lo, hi) = if angle == 0.0 {
            (
                [x0 as f32 - px, y0 as f32 - py],
                [(x1 + 1) as f32 - px, (y1 + 1) as f32 - py],
            )
        } else {
            let (s, c) = (sn, cs);
            // Survey blocks: centres turned back, widened by the block's turned half-extent.
            let half = side as f32 / SURVEY as f32 / 2.0 * (c.abs() + s.abs());
            let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
            // Block centres per survey column, once (not a division per masked block).
            let mut centres = [0f32; SURVEY];
            for (x, cx) in centres.iter_mut().enumerate().take(sw) {
                *cx = (survey_start(x, side) + survey_start(x + 1, side)) as f32 / 2.0 - px;
            }
            for y in 0..sh {
                let row = &self.mask[y * sw..(y + 1) * sw];
                // Only a row's first and last object blocks can set its extremes: the
                // turned coordinates are linear in the column, so they are extreme at the
                // ends of the row's span. (Any interior block's u and v lie between theirs.)
                let (Some(first), Some(last)) = (
                    row.iter().position(|&m| m != 0),
                    row.iter().rposition(|&m| m != 0),
                ) else {
                    continue;
                };
                let cy = (survey_start(y, side) + survey_start(y + 1, side)) as f32 / 2.0 - py;
                for x in [first, last] {
                    let cx = centres[x];
                    let (u, v) = (c * cx + s * cy, -s * cx + c * cy);
                    lo = [lo[0].min(u - half), lo[1].min(v - half)];
                    hi = [hi[0].max(u + half), hi[1].max(v + half)];
                }
            }
            if !(lo[0] < hi[0] && lo[1] < hi[1]) {
                lo = [x0 as f32 - px, y0 as f32 - py];
                hi = [(x1 + 1) as f32 - px, (y1 + 1) as f32 - py];
            }
            // Refine each side: turned lines one pixel apart, from the coarse (outer) edge
            // inwards, until one holds enough object pixels.
            let band = 3 * side.div_ceil(SURVEY) + 2;
            // Object pixels on the turned line at `at` on `axis`, sampled at t + ½ for t from
            // `from` while below `to` (only whether there are enough matters).
            let count = |axis: usize, at: f32, from: f32, to: f32| -> u32 {
                // `to_frame` regrouped as (a + b·t) + c per coordinate: the same roundings.
                let line = if axis == 0 {
                    TurnedLine {
                        x: [px + cs * at, -sn, 0.0],
                        y: [py + sn * at, cs, 0.0],
                    }
                } else {
                    TurnedLine {
                        x: [px, cs, -(sn * at)],
                        y: [py, sn, cs * at],
                    }
                };
                line.count(frame, obj, libm::floorf(from) + 0.5, to, MIN_FULL_COUNT)
            };
            let coarse = (lo, hi);
            for axis in 0..2 {
                let other = 1 - axis;
                let (a, b) = (coarse.0[other], coarse.1[other]);
                let start = libm::floorf(coarse.0[axis]) + 0.5;
                if let Some(k) =
                    (0..band).find(|&k| count(axis, start + k as f32, a, b) >= MIN_FULL_COUNT)
                {
                    lo[axis] = start + k as f32 - 0.5;
                }
                let start = libm::ceilf(coarse.1[axis]) - 0.5;
                if let Some(k) =
                    (0..band).find(|&k| count(axis, start - k as f32, a, b) >= MIN_FULL_COUNT)
                {
                    hi[axis] = start - k as f32 + 0.5;
                }
                if lo[axis] >= hi[axis] {
                    (lo[axis], hi[axis]) = (coarse.0[axis], coarse.1[axis]);
                }
            }
            (lo, hi)
        };
        let (start, square) = self.place(lo, hi, touches, false);
        let centre = [start[0] + square / 2.0, start[1] + square / 2.0];
        let (cx, cy) = to_frame(centre[0] as f32, centre[1] as f32);
        TurnedSquare {
            cx,
            cy,
            side: square as f32,
            angle,
        }
    }

    /// Steps 4 and 5: the square region for a box and the borders it touches.
    pub fn region_for(
        &self,
        bbox: (usize, usize, usize, usize),
        touches: [bool; 4],
    ) -> SquareRegion {
        let (x0, y0, x1, y1) = bbox;
        let (start, side) = self.place(
            [x0 as f32, y0 as f32],
            [(x1 + 1) as f32, (y1 + 1) as f32],
            touches,
            true,
        );
        SquareRegion {
            x: start[0].round() as i64,
            y: start[1].round() as i64,
            side: side as usize,
        }
    }

    /// Steps 4 and 5 on an extent `[lo, hi)` per axis: the square's start on each axis and
    /// its side (rounded to whole pixels when `whole`, as the axis-aligned region needs).
    fn place(
        &self,
        lo: [f32; 2],
        hi: [f32; 2],
        touches: [bool; 4],
        whole: bool,
    ) -> ([f64; 2], f64) {
        let (lo, hi) = (lo.map(f64::from), hi.map(f64::from));
        let ext = [hi[0] - lo[0], hi[1] - lo[1]];
        let cut = [touches[0] || touches[2], touches[1] || touches[3]];
        let reliable = (0..2)
            .filter(|&a| !cut[a])
            .map(|a| ext[a])
            .fold(0.0, f64::max);
        let s = if reliable > 0.0 {
            (0..2)
                .map(|a| {
                    if cut[a] {
                        ext[a].min(f64::from(self.config.along_cap) * reliable)
                    } else {
                        ext[a]
                    }
                })
                .fold(0.0, f64::max)
        } else {
            ext[0].max(ext[1])
        };
        let m = f64::from(self.config.margin) * s;
        let side = if whole {
            (s + 2.0 * m).round().max(1.0)
        } else {
            (s + 2.0 * m).max(1.0)
        };
        let place = |a: usize, touch_lo: bool, touch_hi: bool| -> f64 {
            match (touch_lo, touch_hi) {
                (false, true) => lo[a] - m,
                (true, false) => hi[a] + m - side,
                _ => (lo[a] + hi[a] - side) / 2.0,
            }
        };
        (
            [
                place(0, touches[0], touches[2]),
                place(1, touches[1], touches[3]),
            ],
            side,
        )
    }
}

/// Angle (radians, in `(-π/2, π/2)`) of the axis of the part of the object that crosses the
/// one frame border it touches, measured from that border's normal, with the sign convention
/// of [`TurnedSquare`]; 0 unless exactly one border is touched. The midpoints of the object's
/// longest run on lines parallel to the border, over a depth of about 0.6 × the width at the
/// border, are fitted by least squares: the slope is the axis.
fn axis_angle(
    frame: GrayView<'_>,
    obj: ObjTest,
    bbox: (usize, usize, usize, usize),
    touches: [bool; 4],
) -> f32 {
    if touches.iter().filter(|&&t| t).count() != 1 {
        return 0.0;
    }
    let border = touches.iter().position(|&t| t).unwrap_or(3);
    let (x0, y0, x1, y1) = bbox;
    // Lines at depth k from the box edge on the border's side; `a` runs along the line.
    let (along, depth) = match border {
        0 | 2 => ((y0, y1), x1 - x0),
        _ => ((x0, x1), y1 - y0),
    };
    let (data, stride) = (frame.data(), frame.stride());
    // Midpoint and length of the longest run of object pixels on line k.
    let run = |k: usize| -> Option<(f64, usize)> {
        let (best, best_start) = match border {
            0 | 2 => {
                let x = if border == 0 { x0 + k } else { x1 - k };
                let column = data[along.0 * stride + x..].iter().step_by(stride);
                longest_run(column.take(along.1 - along.0 + 1), obj)
            }
            _ => {
                let y = if border == 1 { y0 + k } else { y1 - k };
                longest_run_row(&frame.row(y)[along.0..=along.1], obj)
            }
        };
        let best_start = along.0 + best_start;
        (best >= 3).then(|| (best_start as f64 + (best as f64 - 1.0) / 2.0, best))
    };
    const FIRST: usize = 2;
    let Some((_, width)) = (FIRST <= depth).then(|| run(FIRST)).flatten() else {
        return 0.0;
    };
    let span = ((0.6 * width as f64).round() as usize).min(depth / 3);
    if span < 4 {
        return 0.0;
    }
    // Least squares over every second line: slope of midpoint against depth.
    let (mut n, mut sk, mut sm, mut skk, mut skm) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
    for k in (FIRST..=FIRST + span).step_by(2) {
        if let Some((m, _)) = run(k) {
            let kf = k as f64;
            n += 1.0;
            sk += kf;
            sm += m;
            skk += kf * kf;
            skm += kf * m;
        }
    }
    let den = n * skk - sk * sk;
    if n < 3.0 || den <= 0.0 {
        return 0.0;
    }
    let slope = (n * skm - sk * sm) / den;
    // Bottom and left: the axis turns with the slope; top and right: against it.
    let sign = if border == 0 || border == 3 {
        1.0
    } else {
        -1.0
    };
    libm::atanf((sign * slope) as f32)
}

/// The object test of a segmentation as arithmetic (it vectorises): `(v > threshold)` XOR
/// "the object is the dark class".
#[derive(Clone, Copy, Debug)]
struct ObjTest {
    threshold: u8,
    flip: u32,
}

impl ObjTest {
    /// 1 for an object pixel, else 0.
    #[inline(always)]
    fn of(self, v: u8) -> u32 {
        u32::from(v > self.threshold) ^ self.flip
    }
}

/// Length and start (index in `values`) of the first longest run of object pixels (the start
/// means nothing when the length is 0). Branch-free per pixel.
#[inline]
fn longest_run<'a>(values: impl Iterator<Item = &'a u8>, obj: ObjTest) -> (usize, usize) {
    let (mut best, mut best_end, mut len) = (0usize, 0usize, 0usize);
    for (a, &v) in values.enumerate() {
        len = (len + 1) * obj.of(v) as usize;
        // Strictly longer only: the first of equal runs is kept.
        let longer = len > best;
        best = if longer { len } else { best };
        best_end = if longer { a } else { best_end };
    }
    (best, (best_end + 1).saturating_sub(best))
}

/// [`longest_run`] over a contiguous row: the object test packed 64 pixels to a word, then
/// whole runs of ones and zeros skipped by bit counts (a few steps per run, not per pixel).
#[inline]
fn longest_run_row(row: &[u8], obj: ObjTest) -> (usize, usize) {
    let (mut best, mut best_start) = (0usize, 0usize);
    // The current run of object pixels (it may continue into the next word).
    let (mut start, mut len) = (0usize, 0usize);
    for (k, chunk) in row.chunks(64).enumerate() {
        let mut w = 0u64;
        for (i, &v) in chunk.iter().enumerate() {
            w |= u64::from(obj.of(v)) << i;
        }
        let (n, base) = (chunk.len(), k * 64);
        let mut pos = 0;
        while pos < n {
            let rest = w >> pos;
            if rest & 1 == 0 {
                len = 0;
                pos += if rest == 0 {
                    n - pos
                } else {
                    (rest.trailing_zeros() as usize).min(n - pos)
                };
                continue;
            }
            if len == 0 {
                start = base + pos;
            }
            let ones = ((!rest).trailing_zeros() as usize).min(n - pos);
            len += ones;
            pos += ones;
            if len > best {
                (best, best_start) = (len, start);
            }
        }
    }
    (best, best_start)
}

/// A line of frame points `(x[0] + x[1]·t) + x[2]`, `(y[0] + y[1]·t) + y[2]`.
#[derive(Clone, Copy, Debug)]
struct TurnedLine {
    x: [f32; 3],
    y: [f32; 3],
}

/// Below this magnitude, `t0 + k` equals `k` additions of 1 to `t0` (both exact).
#[cfg(target_arch = "x86_64")]
const EXACT_STEPS: f32 = 4_194_304.0;

impl TurnedLine {
    /// Object pixels at the line's points for `t = t0, t0 + 1, …` while `t < to`, each read
    /// at the pixel holding it (points outside the frame count nothing); stops once
    /// `enough` are counted.
    #[inline]
    fn count(&self, frame: GrayView<'_>, obj: ObjTest, t0: f32, to: f32, enough: u32) -> u32 {
        #[cfg(all(target_arch = "x86_64", hlac_avx512))]
        if crate::kernel::avx2_supported()
            && t0.abs() < EXACT_STEPS
            && to.abs() < EXACT_STEPS
            && frame.data().len() >= 4
            && frame.data().len() < (1 << 30)
        {
            // SAFETY: AVX2 was detected on this CPU just above.
            return unsafe { self.count_avx2(frame, obj, t0, to, enough) };
        }
        self.count_scalar(frame, obj, t0, to, enough)
    }

    /// One point at a time.
    fn count_scalar(
        &self,
        frame: GrayView<'_>,
        obj: ObjTest,
        t0: f32,
        to: f32,
        enough: u32,
    ) -> u32 {
        let (mut n, mut t) = (0, t0);
        while t < to {
            let fx = (self.x[0] + self.x[1] * t) + self.x[2];
            let fy = (self.y[0] + self.y[1] * t) + self.y[2];
            if fx >= 0.0 && fy >= 0.0 {
                let (ix, iy) = (fx as usize, fy as usize);
                if ix < frame.width() && iy < frame.height() {
                    n += obj.of(frame.row(iy)[ix]);
                    if n >= enough {
                        return n;
                    }
                }
            }
            t += 1.0;
        }
        n
    }

    /// Eight points at a time: the same float operations per lane (`t0 + k` is exact, see
    /// [`EXACT_STEPS`]), the in-frame test as `0 <= f < size` (equal to truncating then
    /// comparing), and the pixels fetched by a gather.
    #[cfg(all(target_arch = "x86_64", hlac_avx512))]
    #[allow(clippy::incompatible_msrv)]
    #[target_feature(enable = "avx2")]
    fn count_avx2(&self, frame: GrayView<'_>, obj: ObjTest, t0: f32, to: f32, enough: u32) -> u32 {
        use std::arch::x86_64::*;
        let data = frame.data();
        let last = data.len() as i32 - 1;
        let lanes = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
        let [ax, bx, cx] = [0, 1, 2].map(|i| _mm256_set1_ps(self.x[i]));
        let [ay, by, cy] = [0, 1, 2].map(|i| _mm256_set1_ps(self.y[i]));
        let (zero, wf, hf) = (
            _mm256_setzero_ps(),
            _mm256_set1_ps(frame.width() as f32),
            _mm256_set1_ps(frame.height() as f32),
        );
        let (stride, three) = (
            _mm256_set1_epi32(frame.stride() as i32),
            _mm256_set1_epi32(3),
        );
        let (thr, flip, byte) = (
            _mm256_set1_epi32(i32::from(obj.threshold)),
            _mm256_set1_epi32(-(obj.flip as i32)),
            _mm256_set1_epi32(0xff),
        );
        let tov = _mm256_set1_ps(to);
        let (mut n, mut base) = (0u32, t0);
        while base < to {
            let t = _mm256_add_ps(_mm256_set1_ps(base), lanes);
            let fx = _mm256_add_ps(_mm256_add_ps(ax, _mm256_mul_ps(bx, t)), cx);
            let fy = _mm256_add_ps(_mm256_add_ps(ay, _mm256_mul_ps(by, t)), cy);
            let inside = _mm256_and_ps(
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GE_OQ>(fx, zero),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(fx, wf),
                ),
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GE_OQ>(fy, zero),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(fy, hf),
                ),
            );
            let live =
                _mm256_castps_si256(_mm256_and_ps(inside, _mm256_cmp_ps::<_CMP_LT_OQ>(t, tov)));
            // Lanes outside read pixel 0 (their result is masked off below).
            let at = _mm256_and_si256(
                _mm256_add_epi32(
                    _mm256_mullo_epi32(_mm256_cvttps_epi32(fy), stride),
                    _mm256_cvttps_epi32(fx),
                ),
                live,
            );
            // Four bytes ending at the pixel (fewer before it near the start), so no read
            // passes the end of the data.
            let back = _mm256_min_epi32(at, three);
            let from = _mm256_sub_epi32(at, back);
            debug_assert!({
                let mut v = [0i32; 8];
                // SAFETY: an unaligned store of eight lanes into eight i32s.
                unsafe { _mm256_storeu_si256(v.as_mut_ptr().cast(), at) };
                v.iter().all(|&i| (0..=last).contains(&i))
            });
            // SAFETY: every lane's `at` is a pixel of the frame (in-frame lanes) or 0, so
            // `from..from + 4` lies within `data` (at least 4 bytes, checked by the caller).
            let g = unsafe { _mm256_i32gather_epi32::<1>(data.as_ptr().cast(), from) };
            let v = _mm256_and_si256(_mm256_srlv_epi32(g, _mm256_slli_epi32::<3>(back)), byte);
            let is_obj = _mm256_xor_si256(_mm256_cmpgt_epi32(v, thr), flip);
            let hits = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_and_si256(is_obj, live)));
            n += hits.count_ones();
            if n >= enough {
                return n;
            }
            base += 8.0;
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reduce::tests::noise;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// The turned-line count equals the plain loop over `to_frame` points (running `t`,
        /// bounds checked per point), up to the early stop.
        #[test]
        fn turned_line_count_equals_the_plain_loop(
            w in 1usize..120, h in 1usize..90, extra in 0usize..5,
            angle in prop_oneof![Just(0.0f32), Just(std::f32::consts::FRAC_PI_2), -1.2f32..1.2],
            px2 in -40i32..280, py2 in -40i32..220, at2 in -180i32..180,
            from in -150f32..150.0, len in 0f32..260.0, axis in 0usize..2,
            threshold in prop_oneof![Just(250u8), any::<u8>()], dark: bool, enough in 1u32..6,
            seed: u64,
        ) {
            // Half-integer positions: at 0° and 90° points land exactly on pixel borders
            // and on the frame's edges.
            let (px, py, at) = (px2 as f32 / 2.0, py2 as f32 / 2.0, at2 as f32 / 2.0);
            let stride = w + extra;
            let img = noise(stride * h, seed);
            let frame = GrayView::with_stride(&img, w, h, stride).unwrap();
            let obj = ObjTest { threshold, flip: u32::from(dark) };
            let (sn, cs) = (libm::sinf(angle), libm::cosf(angle));
            let to = from + len;
            let mut want = 0;
            let mut t = libm::floorf(from) + 0.5;
            while t < to {
                let (u, v) = if axis == 0 { (at, t) } else { (t, at) };
                let (fx, fy) = (px + cs * u - sn * v, py + sn * u + cs * v);
                if fx >= 0.0 && fy >= 0.0 {
                    let (ix, iy) = (fx as usize, fy as usize);
                    if ix < w && iy < h {
                        want += obj.of(frame.row(iy)[ix]);
                    }
                }
                t += 1.0;
            }
            let line = if axis == 0 {
                TurnedLine { x: [px + cs * at, -sn, 0.0], y: [py + sn * at, cs, 0.0] }
            } else {
                TurnedLine { x: [px, cs, -(sn * at)], y: [py, sn, cs * at] }
            };
            let t0 = libm::floorf(from) + 0.5;
            let got = line.count(frame, obj, t0, to, enough);
            prop_assert_eq!(got >= enough, want >= enough);
            if want < enough {
                prop_assert_eq!(got, want);
            }
            let scalar = line.count_scalar(frame, obj, t0, to, enough);
            prop_assert_eq!(scalar.min(enough), want.min(enough));
        }

        /// Points exactly on the frame's far edges (x = width, y = height) are outside:
        /// an all-object frame counts exactly its in-frame points, the last row included.
        #[test]
        fn turned_line_count_stops_at_the_frame_edges(w in 1usize..40, h in 1usize..40, row in 0usize..40) {
            let img = vec![200u8; w * h];
            let frame = GrayView::new(&img, w, h).unwrap();
            let obj = ObjTest { threshold: 100, flip: 0 };
            let many = u32::MAX;
            // Along a row: x = t from −5.5 past w + 5 (pixel centres), then the same points
            // shifted by ½ (on pixel borders, the far edge included); likewise a column.
            let y = (row % h) as f32 + 0.5;
            for shift in [0.0, 0.5] {
                let line = TurnedLine { x: [shift, 1.0, -0.0], y: [0.0, 0.0, y] };
                prop_assert_eq!(line.count(frame, obj, -5.5, w as f32 + 5.0, many), w as u32);
                let column = TurnedLine { x: [0.0, 0.0, (row % w) as f32 + 0.5], y: [shift, 1.0, -0.0] };
                prop_assert_eq!(column.count(frame, obj, -5.5, h as f32 + 5.0, many), h as u32);
            }
        }

        /// Long runs crossing 64-pixel words: the packed row scan equals the plain one.
        #[test]
        fn packed_runs_cross_words(runs in proptest::collection::vec((0u8..2, 1usize..150), 0..8)) {
            let v: Vec<u8> = runs.iter().flat_map(|&(b, n)| std::iter::repeat_n(200 * b, n)).collect();
            let obj = ObjTest { threshold: 100, flip: 0 };
            let (a, b) = (longest_run_row(&v, obj), longest_run(v.iter(), obj));
            prop_assert_eq!(a.0, b.0);
            if a.0 > 0 {
                prop_assert_eq!(a.1, b.1);
            }
        }

        /// The branch-free longest run equals the plain run tracking.
        #[test]
        fn longest_run_equals_the_plain_loop(v in proptest::collection::vec(prop_oneof![Just(0u8), Just(3u8), 0u8..4], 0..300), threshold in 0u8..3) {
            let obj = ObjTest { threshold, flip: 0 };
            let (mut best, mut best_start, mut start, mut len) = (0usize, 0usize, 0usize, 0usize);
            for (a, &p) in v.iter().enumerate() {
                if obj.of(p) == 1 {
                    if len == 0 {
                        start = a;
                    }
                    len += 1;
                    if len > best {
                        (best, best_start) = (len, start);
                    }
                } else {
                    len = 0;
                }
            }
            let (got, got_start) = longest_run(v.iter(), obj);
            prop_assert_eq!(got, best);
            let (row, row_start) = longest_run_row(&v, obj);
            prop_assert_eq!(row, best);
            if best > 0 {
                prop_assert_eq!(got_start, best_start);
                prop_assert_eq!(row_start, best_start);
            }
        }
    }
}
