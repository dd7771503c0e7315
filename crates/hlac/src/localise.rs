//! Position correction: find the object against a plain background, and choose the square
//! region that centres and scale-normalises it. Generic: it knows nothing of hands.
//!
//! 1. **Survey.** The frame is reduced by block means (blocks of `ceil(max(w, h) / 128)`
//!    pixels) and segmented like the contour stage: Otsu's threshold, background = the
//!    class holding most of the border, no object when the contrast is below
//!    [`LocaliseConfig::min_contrast`].
//! 2. **Bounding box.** Rows and columns of the survey holding at least two object pixels
//!    give a coarse box (isolated specks do not count); each side is then refined at full
//!    resolution by scanning a band of frame rows or columns with the same threshold.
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

use crate::contour::{Segmentation, segment};
use crate::reduce::SquareRegion;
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
}

impl Default for LocaliseConfig {
    fn default() -> Self {
        Self {
            margin: 0.08,
            along_cap: 1.5,
            min_contrast: 12,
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
        Ok(())
    }
}

/// Where the object was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Located {
    /// The square region to reduce.
    pub region: SquareRegion,
    /// Object bounding box in frame pixels, inclusive: `(x0, y0, x1, y1)`.
    pub bbox: (usize, usize, usize, usize),
    /// Which frame borders the object touches: left, top, right, bottom.
    pub touches: [bool; 4],
}

/// Largest survey side: the survey is at most this many blocks along the longer side.
const SURVEY_MAX: usize = 128;
/// Object pixels a survey row or column needs to count (specks do not).
const MIN_SURVEY_COUNT: u32 = 2;
/// Object pixels a full-resolution row or column needs in the refinement.
const MIN_FULL_COUNT: u32 = 2;

/// Reusable localiser.
#[derive(Debug, Clone)]
pub struct Localiser {
    config: LocaliseConfig,
    survey: Vec<u8>,
    colsum: Vec<u32>,
    rows: Vec<u32>,
    cols: Vec<u32>,
    last_segmentation: Segmentation,
}

impl Localiser {
    /// A validated localiser.
    pub fn new(config: LocaliseConfig) -> Result<Self, HlacError> {
        config.validate()?;
        Ok(Self {
            config,
            survey: Vec::new(),
            colsum: Vec::new(),
            rows: Vec::new(),
            cols: Vec::new(),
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
        if frame.is_empty() {
            return None;
        }
        let (w, h) = (frame.width(), frame.height());
        let b = w.max(h).div_ceil(SURVEY_MAX).max(1);
        let (sw, sh) = (w.div_ceil(b), h.div_ceil(b));
        self.build_survey(&frame, b, sw, sh);
        let survey = GrayView::new(&self.survey, sw, sh).ok()?;
        let seg = segment(&survey, self.config.min_contrast);
        self.last_segmentation = seg;
        if !seg.found {
            return None;
        }
        self.rows.clear();
        self.rows.resize(sh, 0);
        self.cols.clear();
        self.cols.resize(sw, 0);
        for y in 0..sh {
            for (x, &v) in survey.row(y).iter().enumerate() {
                let o = u32::from(seg.is_object(v));
                self.rows[y] += o;
                self.cols[x] += o;
            }
        }
        let first = |v: &[u32]| v.iter().position(|&c| c >= MIN_SURVEY_COUNT);
        let last = |v: &[u32]| v.iter().rposition(|&c| c >= MIN_SURVEY_COUNT);
        let (sx0, sx1) = (first(&self.cols)?, last(&self.cols)?);
        let (sy0, sy1) = (first(&self.rows)?, last(&self.rows)?);
        // Full-resolution refinement of each side, within the survey box's span.
        let (fx0, fx1) = (sx0 * b, ((sx1 + 1) * b).min(w) - 1);
        let (fy0, fy1) = (sy0 * b, ((sy1 + 1) * b).min(h) - 1);
        let row_count = |y: usize| -> u32 {
            frame.row(y)[fx0..=fx1]
                .iter()
                .map(|&v| u32::from(seg.is_object(v)))
                .sum()
        };
        let col_count = |x: usize| -> u32 {
            (fy0..=fy1)
                .map(|y| u32::from(seg.is_object(frame.row(y)[x])))
                .sum()
        };
        let band = |c: usize, n: usize| (c.saturating_sub(b), (c + 2 * b).min(n - 1));
        let (lo, hi) = band(fy0, h);
        let y0 = (lo..=hi)
            .find(|&y| row_count(y) >= MIN_FULL_COUNT)
            .unwrap_or(fy0);
        let (lo, hi) = band(fy1.saturating_sub(b), h);
        let y1 = (lo..=hi)
            .rev()
            .find(|&y| row_count(y) >= MIN_FULL_COUNT)
            .unwrap_or(fy1);
        let (lo, hi) = band(fx0, w);
        let x0 = (lo..=hi)
            .find(|&x| col_count(x) >= MIN_FULL_COUNT)
            .unwrap_or(fx0);
        let (lo, hi) = band(fx1.saturating_sub(b), w);
        let x1 = (lo..=hi)
            .rev()
            .find(|&x| col_count(x) >= MIN_FULL_COUNT)
            .unwrap_or(fx1);
        let (x0, x1) = (x0.min(x1), x0.max(x1));
        let (y0, y1) = (y0.min(y1), y0.max(y1));
        let touches = [x0 < b, y0 < b, x1 + b >= w, y1 + b >= h];
        Some(Located {
            region: self.region_for((x0, y0, x1, y1), touches),
            bbox: (x0, y0, x1, y1),
            touches,
        })
    }

    /// Steps 4 and 5: the square region for a box and the borders it touches.
    pub fn region_for(
        &self,
        bbox: (usize, usize, usize, usize),
        touches: [bool; 4],
    ) -> SquareRegion {
        let (x0, y0, x1, y1) = bbox;
        let ext = [(x1 - x0 + 1) as f64, (y1 - y0 + 1) as f64];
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
        let side = (s + 2.0 * m).round().max(1.0);
        let place = |lo: usize, hi: usize, touch_lo: bool, touch_hi: bool| -> i64 {
            let (lo, hi) = (lo as f64, hi as f64 + 1.0);
            let start = match (touch_lo, touch_hi) {
                (false, true) => lo - m,
                (true, false) => hi + m - side,
                _ => (lo + hi - side) / 2.0,
            };
            start.round() as i64
        };
        SquareRegion {
            x: place(x0, x1, touches[0], touches[2]),
            y: place(y0, y1, touches[1], touches[3]),
            side: side as usize,
        }
    }

    fn build_survey(&mut self, frame: &GrayView<'_>, b: usize, sw: usize, sh: usize) {
        let (w, h) = (frame.width(), frame.height());
        self.survey.clear();
        self.survey.resize(sw * sh, 0);
        self.colsum.clear();
        self.colsum.resize(w, 0);
        for sy in 0..sh {
            let (ya, yb) = (sy * b, ((sy + 1) * b).min(h));
            self.colsum.fill(0);
            for y in ya..yb {
                for (a, &v) in self.colsum.iter_mut().zip(frame.row(y)) {
                    *a += u32::from(v);
                }
            }
            let inv_rows = 1.0 / (yb - ya) as f32;
            let inv_full = inv_rows / b as f32;
            for (sx, o) in self.survey[sy * sw..(sy + 1) * sw].iter_mut().enumerate() {
                let (xa, xb) = (sx * b, ((sx + 1) * b).min(w));
                let sum: u32 = self.colsum[xa..xb].iter().sum();
                // A multiplication, not a division per pixel.
                let inv = if xb - xa == b {
                    inv_full
                } else {
                    inv_rows / (xb - xa) as f32
                };
                *o = (sum as f32 * inv + 0.5).min(255.0) as u8;
            }
        }
    }
}
