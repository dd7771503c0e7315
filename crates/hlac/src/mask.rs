//! The object mask: which pixels of a frame belong to the object in front of a plain
//! background, from colour where the frame has colour. Generic: it knows nothing of hands
//! beyond an optional gate for colours no skin has.
//!
//! 1. **Survey.** The frame is reduced by block means (eq. 1, over a 2×2 grid of samples
//!    of each block) until its longer side is at most [`MaskConfig::survey_side`]: a coarse
//!    image that the background model, the threshold and the coarse mask (which the palm is
//!    found in) come from. The fine mask of the working square is then classified from the
//!    frame itself with the same model ([`Masker::sample_square`]).
//! 2. **Colour features.** Per survey pixel: two chromaticity coordinates and the log of
//!    the brightness, `a = (R − G) / (s + k)`, `b = (R + G − 2B) / 2(s + k)`,
//!    `l = ln(s + k)` with `s = R + G + B` and `k` = [`DARK_OFFSET`] (which keeps the
//!    chromaticity of dark pixels from exploding in noise). A grey frame has `l` alone.
//! 3. **Background model.** The frame's border band is taken as background: a plain
//!    background fills the border except where the object (a forearm) leaves the frame. So
//!    the model is robust: the border pixels closest to their median (the [`MaskConfig::trim`]
//!    share) give the mean and covariance of the background's features, and the covariance
//!    gets floors ([`MaskConfig::chroma_sigma`], [`MaskConfig::brightness_sigma`]) so that a
//!    perfectly flat border does not make every speck of noise an object, and so that the
//!    brightness of the background may vary (vignetting, a soft shadow) more than its
//!    colour does: shadows and uneven light change brightness, not chromaticity.
//! 4. **Score and threshold.** Every pixel's Mahalanobis distance to the background model;
//!    with [`MaskConfig::skin_gate`], pixels whose colour is clearly saturated and of a hue
//!    no skin has (blue, green, purple: a sleeve, say) score 0, whatever their distance;
//!    Otsu's threshold on the scores, kept within [`MaskConfig::min_score`] ..
//!    [`MaskConfig::max_score`].
//! 5. **Clean-up.** The largest 8-connected object component is kept; holes in it smaller
//!    than [`MaskConfig::max_hole`] of its area are filled (noise), larger ones stay (the
//!    ring of an "O" handshape). An object smaller than [`MaskConfig::min_object`] of the
//!    survey is no object: the mask is empty.

use crate::HlacError;
use crate::components::Components;
use crate::view::{ColourPixels, FrameView, GrayView, YuvIn};

/// Added to the brightness sum before dividing: dark pixels' chromaticity is mostly noise.
pub const DARK_OFFSET: f32 = 30.0;

/// Largest survey side accepted in a configuration.
pub const MAX_SURVEY_SIDE: usize = 1024;

/// Parameters of the mask stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaskConfig {
    /// Longer side of the survey image, pixels (default 64; a frame already that small is
    /// used as it is). The survey only has to show the palm and the background: the fine
    /// mask is classified at the working image's resolution.
    pub survey_side: usize,
    /// Width of the border band taken as background, as a fraction of the survey's shorter
    /// side (default 0.03; at least 2 pixels).
    pub border: f32,
    /// Share of the border pixels, those closest to the border's median colour, that the
    /// background model is estimated from (default 0.6): the rest may be the object leaving
    /// the frame.
    pub trim: f32,
    /// Floor of the background's spread in each chromaticity coordinate (default 0.02).
    pub chroma_sigma: f32,
    /// Floor of the background's spread in log-brightness (default 0.25: a shadow or a
    /// vignetted corner a quarter darker stays background).
    pub brightness_sigma: f32,
    /// Smallest threshold on the distance to the background model (default 3).
    pub min_score: f32,
    /// Largest threshold on the distance to the background model (default 6): a strong
    /// object (a saturated sleeve) does not push Otsu's threshold past a paler one (pale
    /// skin on white paper scores about 6 to 8).
    pub max_score: f32,
    /// Exclude pixels of a colour no skin has (default on; colour frames only).
    pub skin_gate: bool,
    /// Holes smaller than this fraction of the object's area are filled (default 0.01).
    pub max_hole: f32,
    /// An object smaller than this fraction of the survey's area is no object (default
    /// 0.005).
    pub min_object: f32,
}

impl Default for MaskConfig {
    fn default() -> Self {
        Self {
            survey_side: 64,
            border: 0.03,
            trim: 0.6,
            chroma_sigma: 0.02,
            brightness_sigma: 0.25,
            min_score: 3.0,
            max_score: 6.0,
            skin_gate: true,
            max_hole: 0.01,
            min_object: 0.005,
        }
    }
}

impl MaskConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), HlacError> {
        let bad = |field: &'static str, value: String, reason: &'static str| {
            Err(HlacError::InvalidConfig {
                field,
                value,
                reason,
            })
        };
        if !(8..=MAX_SURVEY_SIDE).contains(&self.survey_side) {
            return bad(
                "MaskConfig.survey_side",
                self.survey_side.to_string(),
                "must be in 8..=1024",
            );
        }
        if !(self.border > 0.0 && self.border <= 0.25) {
            return bad(
                "MaskConfig.border",
                self.border.to_string(),
                "must be in (0, 0.25]",
            );
        }
        if !(self.trim >= 0.1 && self.trim <= 1.0) {
            return bad(
                "MaskConfig.trim",
                self.trim.to_string(),
                "must be in [0.1, 1]",
            );
        }
        for (field, v) in [
            ("MaskConfig.chroma_sigma", self.chroma_sigma),
            ("MaskConfig.brightness_sigma", self.brightness_sigma),
        ] {
            if !(v > 0.0 && v <= 10.0) {
                return bad(field, v.to_string(), "must be in (0, 10]");
            }
        }
        if !(self.min_score > 0.0 && self.min_score <= self.max_score && self.max_score <= 1000.0) {
            return bad(
                "MaskConfig.min_score",
                format!("{}..{}", self.min_score, self.max_score),
                "needs 0 < min_score <= max_score <= 1000",
            );
        }
        for (field, v) in [
            ("MaskConfig.max_hole", self.max_hole),
            ("MaskConfig.min_object", self.min_object),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(field, v.to_string(), "must be in [0, 1]");
            }
        }
        Ok(())
    }
}

/// The background model the last frame was segmented with, and what came of it.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct MaskStats {
    /// Survey pixels per frame pixel along each axis (the block side).
    pub block: usize,
    /// The distance threshold used.
    pub threshold: f32,
    /// Object pixels in the survey mask.
    pub area: usize,
    /// Whether the frame had colour.
    pub colour: bool,
}

/// Turns frames into object masks; owns its buffers (no allocation per frame after the
/// first frame of a size).
#[derive(Debug, Clone)]
pub struct Masker {
    config: MaskConfig,
    /// Survey size.
    width: usize,
    height: usize,
    block: usize,
    /// Per survey pixel of a colour frame: the features (a, b, l interleaved).
    feat: Vec<f32>,
    /// Per survey pixel of a grey frame: the sum of its samples, which all its features
    /// (grey level, `l`, score, class) are functions of.
    sums: Vec<u16>,
    /// Survey column offsets of the samples of a grey frame (clamped to the frame).
    cols: Vec<[u32; 2]>,
    /// The border pixels' features, gathered in border order.
    border_feat: Vec<f32>,
    /// Per sample sum of a grey frame, for one and for four samples a survey pixel.
    sum_tables: [SumTable; 2],
    /// Per frame column, the sum of a grey survey row's two tap rows there.
    pair_sums: Vec<u16>,
    /// Per sample sum, the number of border pixels with it (grey frames).
    border_count: Vec<u32>,
    /// Per sample sum of the last grey frame: the distance to the background model, Otsu's
    /// bin and the class.
    sum_dist: Vec<f32>,
    sum_bin: Vec<u8>,
    sum_class: Vec<u8>,
    /// Per survey pixel: its grey level (block mean luma).
    grey: Vec<u8>,
    /// Per survey pixel: 1 object, 0 background.
    mask: Vec<u8>,
    score: Vec<f32>,
    border: Vec<usize>,
    tmp: Vec<f32>,
    sorted: Vec<f32>,
    /// The coarse mask dilated by one pixel: where the fine mask may hold object.
    guide: Vec<u8>,
    /// The coarse mask dilated across its rows only (the guide's first pass).
    guide_tmp: Vec<u8>,
    /// Per frame column, its survey column; per frame row, its survey row's first index.
    guide_cols: Vec<u32>,
    guide_rows: Vec<u32>,
    /// The survey's width, height and block that `guide_cols` and `guide_rows` are for.
    guide_geometry: (usize, usize, usize),
    comps: Components,
    stats: MaskStats,
    /// The last frame's background model, for the fine mask.
    model: Option<Model>,
    /// ln(s + DARK_OFFSET) for the brightness sum s in quarter steps, s = i / 4.
    log_lut: Vec<f32>,
    /// Per channel sum S of a colour survey pixel of one and of four samples, the factor
    /// `1 / (S / n + DARK_OFFSET)` of its chromaticities: the division once per sum.
    survey_recip: [Vec<f32>; 2],
    /// Per weighted channel sum S of a fine-mask pixel (four samples' worth), the factor
    /// `1 / (S + 4 · DARK_OFFSET)` of its chromaticities.
    fine_recip: Vec<f32>,
}

/// Entries of the brightness logarithm table: sums 0 ..= 765 in quarter steps.
const LOG_STEPS: usize = 4 * 765 + 1;

impl Masker {
    /// A validated mask stage.
    pub fn new(config: MaskConfig) -> Result<Self, HlacError> {
        config.validate()?;
        let mut masker = Self {
            config,
            width: 0,
            height: 0,
            block: 1,
            feat: Vec::new(),
            sums: Vec::new(),
            cols: Vec::new(),
            border_feat: Vec::new(),
            sum_tables: [SumTable::default(), SumTable::default()],
            pair_sums: Vec::new(),
            border_count: Vec::new(),
            sum_dist: Vec::new(),
            sum_bin: Vec::new(),
            sum_class: Vec::new(),
            grey: Vec::new(),
            mask: Vec::new(),
            score: Vec::new(),
            border: Vec::new(),
            tmp: Vec::new(),
            sorted: Vec::new(),
            guide: Vec::new(),
            guide_tmp: Vec::new(),
            guide_cols: Vec::new(),
            guide_rows: Vec::new(),
            guide_geometry: (0, 0, 0),
            comps: Components::default(),
            stats: MaskStats::default(),
            model: None,
            log_lut: (0..LOG_STEPS)
                .map(|i| libm::logf(i as f32 / 4.0 + DARK_OFFSET))
                .collect(),
            // The same f32 arithmetic as per pixel (sums of integers and quarters are exact).
            survey_recip: [1usize, 4].map(|n| {
                let norm = 1.0 / n as f32;
                (0..=(n * 765) as u32)
                    .map(|s| 1.0 / (s as f32 * norm + DARK_OFFSET))
                    .collect()
            }),
            fine_recip: (0..=4 * 765u32)
                .map(|s| 1.0 / (s as f32 + 4.0 * DARK_OFFSET))
                .collect(),
        };
        masker.sum_tables = [1, 2].map(|n| masker.sum_table(n));
        Ok(masker)
    }

    /// The grey level and the feature `l` of every sum of `n`×`n` grey samples: the same
    /// arithmetic as per pixel, done once per sum.
    fn sum_table(&self, n: usize) -> SumTable {
        let norm = 1.0 / (n * n) as f32;
        let feat: Vec<f32> = (0..=(n * n * 255) as u32)
            .map(|s| self.log_brightness(3.0 * (s as f32 * norm)))
            .collect();
        let monotone = feat.windows(2).all(|p| p[0].total_cmp(&p[1]).is_le());
        SumTable { feat, monotone }
    }

    /// ln(s + DARK_OFFSET) of a brightness sum `s` in 0 ..= 765 (quarter steps).
    #[inline]
    fn log_brightness(&self, s: f32) -> f32 {
        // An i32 conversion is a single instruction; the clamp keeps any input in the table.
        let i = ((s * 4.0 + 0.5) as i32).clamp(0, LOG_STEPS as i32 - 1);
        self.log_lut[i as usize]
    }

    /// ln(s + DARK_OFFSET) of a brightness sum given in quarters (`4 · s`, a whole number).
    #[inline]
    fn log_quarters(&self, quarters: u32) -> f32 {
        self.log_lut[(quarters as usize).min(LOG_STEPS - 1)]
    }

    /// The features of the sums of four samples (channel sums `r`, `g`, `b`): the mean's
    /// brightness in quarters is exactly the sum of the sums. `1 / (r + g + b + 4k)` comes
    /// from [`Self::fine_recip`] (the float sum of the channels is exact).
    #[inline]
    fn colour_features4(&self, r: u32, g: u32, b: u32) -> [f32; 3] {
        let (rf, gf, bf) = (r as f32, g as f32, b as f32);
        let s = ((r + g + b) as usize).min(self.fine_recip.len() - 1);
        let k = self.fine_recip[s];
        [
            (rf - gf) * k,
            0.5 * (rf + gf - 2.0 * bf) * k,
            self.log_quarters(r + g + b),
        ]
    }

    /// The configuration.
    pub fn config(&self) -> &MaskConfig {
        &self.config
    }

    /// Segments `frame`; the mask, its grey survey image and the statistics are then
    /// readable. Returns the object's area in survey pixels (0: no object).
    pub fn segment(&mut self, frame: FrameView<'_>) -> Result<usize, HlacError> {
        if frame.is_empty() {
            return Err(HlacError::EmptyFrame {
                width: frame.width(),
                height: frame.height(),
            });
        }
        let longer = frame.width().max(frame.height());
        self.block = longer.div_ceil(self.config.survey_side).max(1);
        // A frame smaller than one block in a direction still gives one survey pixel.
        self.width = (frame.width() / self.block).max(1);
        self.height = (frame.height() / self.block).max(1);
        let n = self.width * self.height;
        self.mask.clear();
        self.mask.resize(n, 0);
        let channels = match frame {
            FrameView::Grey(v) => {
                // The survey reads two rows of every block and the fine mask most of the
                // rest: asked for all at once, the frame's loads overlap.
                crate::localise::prefetch_frame(v);
                self.survey_grey(v);
                1
            }
            FrameView::Rgb(v) => {
                // As for grey frames: three bytes a pixel.
                crate::localise::prefetch_frame(v.bytes());
                self.survey_colour(v);
                3
            }
            FrameView::Yuv(v) => {
                for plane in v.planes() {
                    crate::localise::prefetch_frame(plane);
                }
                if v.format().full_range {
                    self.survey_colour(YuvIn::<true>(v));
                } else {
                    self.survey_colour(YuvIn::<false>(v));
                }
                3
            }
        };
        self.stats = MaskStats {
            block: self.block,
            colour: channels == 3,
            ..MaskStats::default()
        };
        self.model = None;
        let Some(model) = self.background(channels) else {
            return Ok(0);
        };
        let threshold = if channels == 1 {
            self.classify_grey(&model)
        } else {
            self.score.clear();
            self.score.resize(n, 0.0);
            self.score_pixels(&model);
            if self.config.skin_gate {
                // Colours no skin has are no candidates, so they do not raise the threshold.
                for (s, f) in self.score.iter_mut().zip(self.feat.chunks_exact(3)) {
                    if not_skin(f) {
                        *s = 0.0;
                    }
                }
            }
            let mut hist = [0u32; 256];
            let k = self.score_bin_scale();
            for &s in &self.score {
                hist[score_bin(s, k)] += 1;
            }
            let threshold = self.threshold(&hist);
            for (m, &s) in self.mask.iter_mut().zip(&self.score) {
                *m = u8::from(s > threshold);
            }
            threshold
        };
        self.stats.threshold = threshold;
        self.model = Some(model);
        let (w, h) = (self.width, self.height);
        let area = self.comps.keep_largest(&mut self.mask, w, h);
        let area = if area > 0 {
            area + self
                .comps
                .fill_holes(&mut self.mask, w, h, self.config.max_hole * area as f32)
        } else {
            0
        };
        let area = if (area as f32) < self.config.min_object * n as f32 {
            self.mask.fill(0);
            0
        } else {
            area
        };
        self.stats.area = area;
        Ok(area)
    }

    /// The offsets within a block of the samples a survey pixel averages: a 2×2 grid at
    /// its quarter points (the pixel itself for one-pixel blocks). The survey only has to
    /// show the palm and the background, so four samples a block are enough.
    fn taps(&self) -> ([usize; 2], usize) {
        let b = self.block;
        if b == 1 {
            ([0, 0], 1)
        } else {
            ([b / 4, (3 * b) / 4], 2)
        }
    }

    /// Block sums of a grey frame (over the taps) and the survey grey levels. The feature `l`
    /// of a pixel is a function of its sum alone ([`SumTable`]), so it is not stored.
    fn survey_grey(&mut self, v: GrayView<'_>) {
        let (w, h, b) = (self.width, self.height, self.block);
        self.sums.clear();
        self.sums.resize(w * h, 0);
        let (offs, n) = self.taps();
        let last = v.height() - 1;
        let last_col = v.width() - 1;
        // Clamped: a frame shorter than one block in a direction (1×1, 320×1) has one survey
        // pixel there, whose taps would fall outside it.
        self.cols.clear();
        self.cols.extend((0..w).map(|x| {
            [
                (x * b + offs[0]).min(last_col) as u32,
                (x * b + offs[1]).min(last_col) as u32,
            ]
        }));
        for sy in 0..h {
            let rows = [
                v.row((sy * b + offs[0]).min(last)),
                v.row((sy * b + offs[1]).min(last)),
            ];
            let sums = &mut self.sums[sy * w..(sy + 1) * w];
            if n == 1 {
                for (s, &[c, _]) in sums.iter_mut().zip(&self.cols) {
                    *s = u16::from(rows[0][c as usize]);
                }
            } else if w * b <= v.width() {
                // No tap clamped: each survey pixel reads its block's columns. The two tap
                // rows are added first, column by column (vectorised), so that a survey
                // pixel adds two of those sums; integers, so the order does not matter.
                let [r0, r1] = rows.map(|r| &r[..w * b]);
                let (o0, o1) = (offs[0], offs[1]);
                assert!(o0 < b && o1 < b);
                self.pair_sums.clear();
                self.pair_sums.extend(
                    r0.iter()
                        .zip(r1)
                        .map(|(&a, &c)| u16::from(a) + u16::from(c)),
                );
                for (s, p) in sums.iter_mut().zip(self.pair_sums.chunks_exact(b)) {
                    *s = p[o0] + p[o1];
                }
            } else {
                let [r0, r1] = rows;
                for (s, &[c0, c1]) in sums.iter_mut().zip(&self.cols) {
                    let (c0, c1) = (c0 as usize, c1 as usize);
                    *s = u16::from(r0[c0])
                        + u16::from(r0[c1])
                        + u16::from(r1[c0])
                        + u16::from(r1[c1]);
                }
            }
        }
        // The grey level, the rounded mean of the samples, in one vectorised pass: see
        // [`grey_of_sum`].
        self.grey.clear();
        self.grey
            .extend(self.sums.iter().map(|&s| grey_of_sum(s, n * n)));
    }

    /// Scores, threshold and classes of a grey frame's survey pixels: every pixel with the
    /// same sum has the same score, so each sum is scored once and the pixels only count
    /// and look up. Returns the threshold.
    fn classify_grey(&mut self, model: &Model) -> f32 {
        let n = self.taps().1;
        let feat_of = self.sum_tables[n - 1].feat.as_slice();
        // Each sum's distance and bin once (vectorised loops).
        self.sum_dist.clear();
        self.sum_dist
            .extend(feat_of.iter().map(|&f| model.distance1(f)));
        let k = self.score_bin_scale();
        self.sum_bin.clear();
        self.sum_bin
            .extend(self.sum_dist.iter().map(|&d| score_bin(d, k) as u8));
        // Most pixels fall in the background's few bins: four partial histograms keep the
        // increments of one bin from waiting on each other.
        let bin = self.sum_bin.as_slice();
        let mut part = [[0u32; 256]; 4];
        let mut quads = self.sums.chunks_exact(4);
        for q in &mut quads {
            for (h, &s) in part.iter_mut().zip(q) {
                h[bin[s as usize] as usize] += 1;
            }
        }
        for &s in quads.remainder() {
            part[0][bin[s as usize] as usize] += 1;
        }
        let mut hist = [0u32; 256];
        for (b, v) in hist.iter_mut().enumerate() {
            *v = part.iter().map(|h| h[b]).sum();
        }
        let threshold = self.threshold(&hist);
        self.sum_class.clear();
        self.sum_class
            .extend(self.sum_dist.iter().map(|&d| u8::from(d > threshold)));
        let class = self.sum_class.as_slice();
        match background_sums(class) {
            // The classes are 1, then 0 over one run of sums, then 1 (a non-decreasing
            // feature makes the distance fall, then rise): two comparisons a pixel, which
            // vectorise, instead of a lookup.
            Some((lo, hi)) => {
                for (m, &s) in self.mask.iter_mut().zip(&self.sums) {
                    *m = u8::from(s < lo || s > hi);
                }
            }
            None => {
                for (m, &s) in self.mask.iter_mut().zip(&self.sums) {
                    *m = class[s as usize];
                }
            }
        }
        threshold
    }

    /// Block means of a colour frame (over the taps): survey grey levels (luma) and the
    /// features a, b, l.
    fn survey_colour<V: ColourPixels>(&mut self, v: V) {
        let (w, h, b) = (self.width, self.height, self.block);
        let vw = v.size().0;
        self.grey.clear();
        self.grey.resize(w * h, 0);
        self.feat.clear();
        self.feat.resize(3 * w * h, 0.0);
        let (offs, n) = self.taps();
        // Clamped: a frame shorter than one block in a direction (1×1, 320×1) has one survey
        // pixel there, whose taps would fall outside it.
        self.cols.clear();
        self.cols.extend((0..w).map(|x| {
            [
                (x * b + offs[0]).min(vw - 1) as u32,
                (x * b + offs[1]).min(vw - 1) as u32,
            ]
        }));
        if n == 1 {
            self.survey_colour_taps::<V, 1>(v, offs);
        } else {
            self.survey_colour_taps::<V, 4>(v, offs);
        }
    }

    /// [`Self::survey_colour`] for `N` (1 or 4) samples a survey pixel. The mean is the
    /// channel sum over `N`, so the grey level (a sum of quarters, exact in f32, rounded) is
    /// computed in integers, and the chromaticities' factor and `l` are per-sum lookups.
    #[inline(always)]
    fn survey_colour_taps<V: ColourPixels, const N: usize>(&mut self, v: V, offs: [usize; 2]) {
        let (w, h, b) = (self.width, self.height, self.block);
        let vh = v.size().1;
        let norm = 1.0 / N as f32;
        // floor(T / 256 / N + 0.5) of the integer T = 77 R + 150 G + 29 B.
        let (round, shift) = if N == 1 { (128, 8) } else { (512, 10) };
        let recip = &self.survey_recip[usize::from(N != 1)];
        let log = &self.log_lut;
        let quarters = 4 / N as u32;
        for sy in 0..h {
            let rows = [
                (sy * b + offs[0]).min(vh - 1),
                (sy * b + offs[1]).min(vh - 1),
            ];
            let grey = &mut self.grey[sy * w..(sy + 1) * w];
            let feat = &mut self.feat[3 * sy * w..3 * (sy + 1) * w];
            for ((g, f), &[c0, c1]) in grey
                .iter_mut()
                .zip(feat.chunks_exact_mut(3))
                .zip(&self.cols)
            {
                let taps: [(usize, usize); N] = std::array::from_fn(|k| {
                    (if k % 2 == 0 { c0 } else { c1 } as usize, rows[k / 2])
                });
                let [rs, gs, bs] = v.rgb_sum(&taps);
                let s = rs + gs + bs;
                *g = ((77 * rs + 150 * gs + 29 * bs + round) >> shift) as u8;
                let [r, gr, bl] = [rs, gs, bs].map(|c| c as f32 * norm);
                let k = recip[(s as usize).min(recip.len() - 1)];
                f[0] = (r - gr) * k;
                f[1] = 0.5 * (r + gr - 2.0 * bl) * k;
                f[2] = log[((s * quarters) as usize).min(LOG_STEPS - 1)];
            }
        }
    }

    /// The robust background model from the border band: mean and inverse covariance.
    fn background(&mut self, channels: usize) -> Option<Model> {
        let (w, h) = (self.width, self.height);
        let band = ((self.config.border * w.min(h) as f32).round() as usize)
            .max(2)
            .min(w.min(h).div_ceil(2));
        self.border.clear();
        for y in 0..h {
            if y < band || y + band >= h {
                self.border.extend((0..w).map(|x| y * w + x));
            } else {
                self.border.extend((0..band).map(|x| y * w + x));
                self.border.extend((w - band..w).map(|x| y * w + x));
            }
        }
        let n = self.border.len();
        if n < 4 {
            return None;
        }
        // The border's features, in border order.
        self.border_feat.clear();
        if channels == 1 {
            let feat_of = &self.sum_tables[self.taps().1 - 1].feat;
            self.border_feat
                .extend(self.border.iter().map(|&i| feat_of[self.sums[i] as usize]));
        } else {
            for &i in &self.border {
                self.border_feat
                    .extend_from_slice(&self.feat[channels * i..channels * i + channels]);
            }
        }
        let feat = &self.border_feat;
        // Median per feature, then the trim share of border pixels nearest to it (L1 in
        // units of the floors).
        let floors = floors(&self.config, channels);
        let dist = |f: &[f32], median: &[f32; 3]| -> f32 {
            (0..channels)
                .map(|c| (f[c] - median[c]).abs() / floors[c])
                .sum()
        };
        let keep = ((self.config.trim * n as f32).ceil() as usize).clamp(2, n);
        let table = &self.sum_tables[self.taps().1 - 1];
        let mut median = [0f32; 3];
        let cut = if channels == 1 && table.monotone {
            // A grey pixel's feature is a non-decreasing function of its sum, so both order
            // statistics come from the border's counts per sum, without sorting.
            self.border_count.clear();
            self.border_count.resize(table.feat.len(), 0);
            for &i in &self.border {
                self.border_count[self.sums[i] as usize] += 1;
            }
            let (m, cut) =
                grey_order_stats(&self.border_count, &table.feat, n / 2, keep - 1, |f, m| {
                    dist(&[f], &[m, 0.0, 0.0])
                });
            median[0] = m;
            self.tmp.clear();
            self.tmp.extend(feat.iter().map(|&f| dist(&[f], &median)));
            cut
        } else {
            for (c, m) in median.iter_mut().enumerate().take(channels) {
                self.tmp.clear();
                self.tmp
                    .extend(feat.iter().skip(c).step_by(channels).copied());
                let mid = self.tmp.len() / 2;
                *m = *self.tmp.select_nth_unstable_by(mid, f32::total_cmp).1;
            }
            self.tmp.clear();
            for f in feat.chunks_exact(channels) {
                self.tmp.push(dist(f, &median));
            }
            self.sorted.clear();
            self.sorted.extend_from_slice(&self.tmp);
            *self
                .sorted
                .select_nth_unstable_by(keep - 1, f32::total_cmp)
                .1
        };
        let mut mean = [0f64; 3];
        let mut count = 0usize;
        for (k, f) in feat.chunks_exact(channels).enumerate() {
            if self.tmp[k] <= cut {
                for (m, &v) in mean.iter_mut().zip(f) {
                    *m += f64::from(v);
                }
                count += 1;
            }
        }
        mean.iter_mut().for_each(|m| *m /= count as f64);
        let mut cov = [[0f64; 3]; 3];
        for (k, f) in feat.chunks_exact(channels).enumerate() {
            if self.tmp[k] <= cut {
                for a in 0..channels {
                    let da = f[a] as f64 - mean[a];
                    for b in 0..channels {
                        let db = f[b] as f64 - mean[b];
                        cov[a][b] += da * db;
                    }
                }
            }
        }
        for (a, row) in cov.iter_mut().enumerate() {
            for v in row.iter_mut() {
                *v /= count as f64;
            }
            row[a] += (floors[a] as f64).powi(2);
        }
        let inv = invert(&cov, channels)?;
        Some(Model {
            mean: mean.map(|m| m as f32),
            inv: inv.map(|r| r.map(|v| v as f32)),
        })
    }

    /// The colour survey pixels' scores (grey frames: [`Self::classify_grey`]).
    fn score_pixels(&mut self, m: &Model) {
        for (s, f) in self.score.iter_mut().zip(self.feat.chunks_exact(3)) {
            *s = m.distance3([f[0], f[1], f[2]]);
        }
    }

    /// The fine mask: every pixel of the `size`×`size` square `square` (frame coordinates;
    /// its rows spaced along its up as `axial` says, [`crate::reduce::Axial::SAME`] for the
    /// plain square) classified with the last frame's background model and threshold, from
    /// the mean of four samples of the frame spread over the pixel's footprint (one when the footprint
    /// is at most 1.5 frame pixels; nearest pixel each, the frame's edge repeated outside),
    /// where the last coarse mask (as cut) dilated by one survey pixel allows object; rows
    /// from `cut_row` down (the forearm) and everything else are background; the largest
    /// component is kept and small holes filled. Writes 255 for
    /// object and 0 for background into `out`; returns the object's area in pixels.
    pub fn sample_square(
        &mut self,
        frame: FrameView<'_>,
        square: crate::reduce::TurnedSquare,
        axial: crate::reduce::Axial,
        size: usize,
        cut_row: Option<f32>,
        out: &mut [u8],
    ) -> Result<usize, HlacError> {
        if out.len() != size * size {
            return Err(HlacError::OutputLength {
                expected: size * size,
                got: out.len(),
            });
        }
        out.fill(0);
        let Some(m) = self.model else {
            return Ok(0);
        };
        let (w, h) = (frame.width(), frame.height());
        if w == 0 || h == 0 {
            return Ok(0);
        }
        let gate = self.config.skin_gate;
        // Compared squared: no square root per pixel.
        let t2 = self.stats.threshold * self.stats.threshold;
        let last_row = cut_row.map_or(size, |c| (c.max(0.0).ceil() as usize).min(size));
        let grid = FineGrid::new(square, axial, size);
        let (ex, ey, four) = (grid.step.0, grid.step.1, grid.four);
        let start = |i: usize| grid.row_start(i);
        // Only pixels near the coarse mask can be object: the coarse mask dilated by one
        // survey pixel guides the sampling, and everything else is background unread.
        let (sw, sh, blk) = (self.width, self.height, self.block);
        self.dilate_guide();
        // Survey column and row (as its first pixel's index) of every frame column and row
        // the survey covers: frame pixel p lies in survey pixel p / blk; positions beyond
        // are clamped to the covered range, which clamps their survey pixel alike.
        // Each survey index repeated `blk` times: no division per frame column and row.
        // They depend on the survey's geometry alone: built when it changes.
        if self.guide_geometry != (sw, sh, blk) {
            self.guide_geometry = (sw, sh, blk);
            self.guide_cols.clear();
            self.guide_cols
                .extend((0..sw as u32).flat_map(|c| std::iter::repeat_n(c, blk)));
            self.guide_rows.clear();
            self.guide_rows
                .extend((0..sh as u32).flat_map(|r| std::iter::repeat_n(r * sw as u32, blk)));
        }
        let guide = Guide::new(&self.guide, &self.guide_cols, &self.guide_rows);
        let classify = |r, g, b| {
            let f = self.colour_features4(r, g, b);
            u8::from(!(gate && not_skin(&f)) && m.distance3_sq(f) > t2)
        };
        // A pixel covering little more than one frame pixel reads one sample, weighted as
        // four; a larger footprint is averaged over four.
        let scan = FineScan {
            size,
            last_row,
            step: (ex, ey),
            one_tap: grid.one_tap,
            four,
        };
        match frame {
            FrameView::Grey(f) => {
                // A pixel's class is a function of its weighted sum of samples (at most
                // 4 · 255): classified once per sum. Brightness sum 3 · mean grey =
                // 3 · sum / 4, in quarters 3 · sum.
                // The feature of a four-sample sum is the survey's: the same table.
                let mut class = [0u8; 4 * 255 + 1];
                for (c, &l) in class.iter_mut().zip(&self.sum_tables[1].feat) {
                    *c = u8::from(m.distance1_sq(l) > t2);
                }
                for (i, row) in out.chunks_exact_mut(size).enumerate().take(last_row) {
                    let (x, y) = start(i);
                    if grid.one_tap {
                        grey_fine_row(f, [(0, 0)], 4, &class, &guide, (x, y, ex, ey), row);
                    } else {
                        grey_fine_row(f, four, 1, &class, &guide, (x, y, ex, ey), row);
                    }
                }
            }
            FrameView::Rgb(f) => scan.colour(f, out, &start, &guide, &classify),
            FrameView::Yuv(f) if f.format().full_range => {
                scan.colour(YuvIn::<true>(f), out, &start, &guide, &classify)
            }
            FrameView::Yuv(f) => scan.colour(YuvIn::<false>(f), out, &start, &guide, &classify),
        }
        let area = self.comps.keep_largest(out, size, size);
        let area = if area > 0 {
            area + self
                .comps
                .fill_holes(out, size, size, self.config.max_hole * area as f32)
        } else {
            0
        };
        for v in out.iter_mut() {
            *v = 0u8.wrapping_sub(*v);
        }
        Ok(area)
    }

    /// Bins of the distance histogram per unit distance: 256 bins over 0..4·max_score.
    fn score_bin_scale(&self) -> f32 {
        255.0 / (4.0 * self.config.max_score)
    }

    /// The coarse mask dilated by one survey pixel (3×3) into the guide, by rows then
    /// columns.
    fn dilate_guide(&mut self) {
        let (sw, sh) = (self.width, self.height);
        // Rows dilated across, into `guide_tmp`.
        self.guide_tmp.clear();
        self.guide_tmp.resize(sw * sh, 0);
        for (src, dst) in self
            .mask
            .chunks_exact(sw)
            .zip(self.guide_tmp.chunks_exact_mut(sw))
        {
            dst[0] = src[0] | src.get(1).copied().unwrap_or(0);
            if sw > 1 {
                // Three shifted slices: a loop the compiler vectorises.
                let (l, c, r) = (&src[..sw - 2], &src[1..sw - 1], &src[2..]);
                for (d, ((&a, &b), &e)) in dst[1..sw - 1].iter_mut().zip(l.iter().zip(c).zip(r)) {
                    *d = a | b | e;
                }
                dst[sw - 1] = src[sw - 2] | src[sw - 1];
            }
        }
        // Then down the columns: each row or-ed with the rows above and below it.
        self.guide.clear();
        self.guide.resize(sw * sh, 0);
        let tmp = &self.guide_tmp;
        for (y, dst) in self.guide.chunks_exact_mut(sw).enumerate() {
            let row = |r: usize| &tmp[r * sw..(r + 1) * sw];
            let (up, down) = (row(y.saturating_sub(1)), row((y + 1).min(sh - 1)));
            for (d, ((&a, &b), &c)) in dst.iter_mut().zip(up.iter().zip(row(y)).zip(down)) {
                *d = a | b | c;
            }
        }
    }

    /// Otsu's threshold on the histogram of the distances ([`score_bin`]), clamped.
    fn threshold(&self, hist: &[u32; 256]) -> f32 {
        let top = 4.0 * self.config.max_score;
        let t = crate::contour::otsu(hist)
            .map(|(t, _, _)| (t as f32 + 1.0) / 255.0 * top)
            .unwrap_or(self.config.min_score);
        t.clamp(self.config.min_score, self.config.max_score)
    }

    /// The survey mask of the last frame (1 object, 0 background), `survey_size()` pixels.
    pub fn mask(&self) -> GrayView<'_> {
        GrayView::packed(&self.mask, self.width, self.height)
    }

    /// The survey grey image of the last frame (block-mean luma).
    pub fn survey(&self) -> GrayView<'_> {
        GrayView::packed(&self.grey, self.width, self.height)
    }

    /// Width and height of the survey image.
    pub fn survey_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// What the last frame's segmentation found.
    pub fn stats(&self) -> MaskStats {
        self.stats
    }

    /// The survey mask, mutable (for stages that cut it).
    pub(crate) fn mask_mut(&mut self) -> &mut [u8] {
        &mut self.mask
    }
}

/// Where the fine mask's pixels sample the frame: the `size`×`size` square (frame
/// coordinates) as a fixed-point grid. The frame position is affine in the square's
/// (column, row): one step right moves (cos, sin)·step, one step down (−sin, cos)·step. The
/// four taps sit ±¼ of a step around each pixel's centre (one tap, weighted as four, when
/// the step is at most 1.5 frame pixels). Positions have 16 fractional bits, so a tap is an
/// add, a shift and an integer clamp (the frame's edge repeated outside). The mask and the
/// shading ([`crate::shading`]) both read the frame through it, so they see the same pixels.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FineGrid {
    /// One column to the right, fixed point (x, y).
    pub(crate) step: (i64, i64),
    /// The four taps' offsets from a pixel's centre, fixed point.
    pub(crate) four: [(i64, i64); 4],
    /// One tap per pixel instead of four.
    pub(crate) one_tap: bool,
    square: crate::reduce::TurnedSquare,
    axial: crate::reduce::Axial,
    sin: f32,
    cos: f32,
    /// Square side per pixel, frame pixels.
    pixel: f32,
}

impl FineGrid {
    /// The grid of `square` sampled at `size`×`size`, its rows spaced as `axial` says.
    pub(crate) fn new(
        square: crate::reduce::TurnedSquare,
        axial: crate::reduce::Axial,
        size: usize,
    ) -> Self {
        let (sin, cos) = (libm::sinf(square.angle), libm::cosf(square.angle));
        let pixel = square.side / size as f32;
        let (ex, ey) = (fixed(cos * pixel), fixed(sin * pixel));
        // A pixel's footprint along the axis follows its rows (× 1 is exact).
        let along = pixel * axial.pitch;
        let (fx, fy) = (fixed(-sin * along), fixed(cos * along));
        let four = [(-1i64, -1i64), (1, -1), (-1, 1), (1, 1)]
            .map(|(du, dv)| ((du * ex + dv * fx) / 4, (du * ey + dv * fy) / 4));
        Self {
            step: (ex, ey),
            four,
            one_tap: pixel <= 1.5,
            square,
            axial,
            sin,
            cos,
            pixel,
        }
    }

    /// The centre of row `i`'s first pixel, fixed point (x, y).
    pub(crate) fn row_start(&self, i: usize) -> (i64, i64) {
        let (sin, cos, step, half) = (self.sin, self.cos, self.pixel, self.square.side / 2.0);
        let (u0, v0) = (
            0.5 * step - half,
            self.axial.apply((i as f32 + 0.5) * step - half),
        );
        (
            fixed(self.square.cx + cos * u0 - sin * v0),
            fixed(self.square.cy + sin * u0 + cos * v0),
        )
    }
}

/// A frame position in [`FineGrid`]'s fixed point (16 fractional bits).
fn fixed(v: f32) -> i64 {
    (v * 65536.0) as i64
}

/// The geometry of one fine-mask scan: `size` × `size` output pixels, rows below
/// `last_row` left background, `step` the fixed-point frame offset of one pixel to the right,
/// and the taps: one weighted as four (`one_tap`), or `four` (fixed-point offsets around a
/// pixel's centre).
struct FineScan {
    size: usize,
    last_row: usize,
    step: (i64, i64),
    one_tap: bool,
    four: [(i64, i64); 4],
}

impl FineScan {
    /// Classifies the pixels of a colour frame from the weighted channel sums of their taps:
    /// one generic body for interleaved RGB and planar YUV, so both classify alike.
    #[inline(always)]
    fn colour<V: ColourPixels>(
        &self,
        v: V,
        out: &mut [u8],
        start: &impl Fn(usize) -> (i64, i64),
        guide: &Guide<'_>,
        classify: &impl Fn(u32, u32, u32) -> u8,
    ) {
        if self.one_tap {
            self.colour_taps(v, [(0, 0)], 4, out, start, guide, classify);
        } else {
            self.colour_taps(v, self.four, 1, out, start, guide, classify);
        }
    }

    /// [`Self::colour`] for `N` taps of weight `weight` (nearest pixel each, the frame's
    /// edge repeated outside), compiled per tap count.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn colour_taps<V: ColourPixels, const N: usize>(
        &self,
        v: V,
        taps: [(i64, i64); N],
        weight: u32,
        out: &mut [u8],
        start: &impl Fn(usize) -> (i64, i64),
        guide: &Guide<'_>,
        classify: &impl Fn(u32, u32, u32) -> u8,
    ) {
        let (ex, ey) = self.step;
        let (w, h) = v.size();
        let (maxx, maxy) = (w as i64 - 1, h as i64 - 1);
        for (i, row) in out
            .chunks_exact_mut(self.size)
            .enumerate()
            .take(self.last_row)
        {
            let (mut x, mut y) = start(i);
            for o in row {
                if guide.allows(x, y) {
                    let at: [(usize, usize); N] = std::array::from_fn(|k| {
                        let (dx, dy) = taps[k];
                        (
                            ((x + dx) >> 16).clamp(0, maxx) as usize,
                            ((y + dy) >> 16).clamp(0, maxy) as usize,
                        )
                    });
                    let [r, g, b] = v.rgb_sum(&at);
                    *o = classify(r * weight, g * weight, b * weight);
                }
                x += ex;
                y += ey;
            }
        }
    }
}

/// Where the coarse guide allows object, looked up from fixed-point frame positions.
struct Guide<'a> {
    /// The dilated coarse mask, survey pixels.
    mask: &'a [u8],
    /// Per frame column the survey covers, its survey column.
    cols: &'a [u32],
    /// Per frame row the survey covers, the index of its survey row's first pixel.
    rows: &'a [u32],
}

impl<'a> Guide<'a> {
    /// A guide over `mask`. Panics unless every column's and row's entry together index
    /// inside `mask` (the lookups below rely on it) and both tables are non-empty.
    fn new(mask: &'a [u8], cols: &'a [u32], rows: &'a [u32]) -> Self {
        let most = |t: &[u32]| t.iter().copied().max().map(u64::from);
        match (most(cols), most(rows)) {
            (Some(c), Some(r)) => {
                assert!(c + r < mask.len() as u64, "guide tables outside the mask")
            }
            _ => panic!("empty guide tables"),
        }
        Self { mask, cols, rows }
    }

    /// Whether the survey pixel under fixed-point position (x, y) (16 fractional bits) is
    /// guided; positions outside the covered frame count as its nearest edge.
    #[inline(always)]
    fn allows(&self, x: i64, y: i64) -> bool {
        // SAFETY: clamped, every position is inside the tables.
        unsafe { self.allows_at::<true>(x, y) }
    }

    /// [`Self::allows`], or without its clamps (`CLAMP` false) for a position known to lie
    /// inside the covered frame.
    ///
    /// # Safety
    /// Without `CLAMP`, `x >> 16` must lie in `0..cols.len()` and `y >> 16` in
    /// `0..rows.len()`.
    #[inline(always)]
    unsafe fn allows_at<const CLAMP: bool>(&self, x: i64, y: i64) -> bool {
        let clamp = |v: i64, len: usize| if CLAMP { v.clamp(0, len as i64 - 1) } else { v };
        let (cx, cy) = (
            clamp(x >> 16, self.cols.len()) as usize,
            clamp(y >> 16, self.rows.len()) as usize,
        );
        debug_assert!(cx < self.cols.len() && cy < self.rows.len());
        // SAFETY: the indices are in the tables (clamped, or the caller's contract), and
        // any column's entry plus any row's lies in the mask (`new`). Unchecked because
        // this runs for every pixel of the fine mask.
        unsafe {
            let g = self.cols.get_unchecked(cx) + self.rows.get_unchecked(cy);
            *self.mask.get_unchecked(g as usize) != 0
        }
    }
}

/// One row of a grey frame's fine mask: pixel `k` centred at fixed-point `(x, y) + k·(ex,
/// ey)` (`walk`), where the guide allows object, is the class of the weighted sum of its
/// `N` taps (nearest pixel each, the frame's edge repeated outside); other pixels are left.
#[inline(always)]
fn grey_fine_row<const N: usize>(
    f: GrayView<'_>,
    taps: [(i64, i64); N],
    weight: u32,
    class: &[u8; 4 * 255 + 1],
    guide: &Guide<'_>,
    walk: (i64, i64, i64, i64),
    out: &mut [u8],
) {
    let (maxx, maxy) = (f.width() as i64 - 1, f.height() as i64 - 1);
    let (x, y, ex, ey) = walk;
    // Positions move along a line, so a row's first and last pixels bound every tap and
    // guide position: when all lie inside, no clamp can change one, and the row runs
    // without them (most rows: the hand is rarely at the frame's edge).
    let n = out.len().max(1) as i64 - 1;
    let ends = [(x, y), (x + n * ex, y + n * ey)];
    let (gw, gh) = (guide.cols.len() as i64 - 1, guide.rows.len() as i64 - 1);
    let inside = ends.iter().all(|&(px, py)| {
        (0..=gw).contains(&(px >> 16))
            && (0..=gh).contains(&(py >> 16))
            && taps.iter().all(|&(dx, dy)| {
                (0..=maxx).contains(&((px + dx) >> 16)) && (0..=maxy).contains(&((py + dy) >> 16))
            })
    });
    // SAFETY: unclamped only when every position of the row lies inside (just checked).
    unsafe {
        if inside {
            grey_fine_row_in::<N, false>(f, taps, weight, class, guide, walk, out)
        } else {
            grey_fine_row_in::<N, true>(f, taps, weight, class, guide, walk, out)
        }
    }
}

/// [`grey_fine_row`] with its clamps (`CLAMP`), or without, for a row known inside.
///
/// # Safety
/// Without `CLAMP`, every pixel's guide position and taps must lie inside the guide's
/// tables and the frame (as [`grey_fine_row`] checks from the row's two ends).
#[inline(always)]
unsafe fn grey_fine_row_in<const N: usize, const CLAMP: bool>(
    f: GrayView<'_>,
    taps: [(i64, i64); N],
    weight: u32,
    class: &[u8; 4 * 255 + 1],
    guide: &Guide<'_>,
    walk: (i64, i64, i64, i64),
    out: &mut [u8],
) {
    let (data, stride) = (f.data(), f.stride());
    let (maxx, maxy) = (f.width() as i64 - 1, f.height() as i64 - 1);
    // A weight times N taps is four samples' worth: the sum indexes the class table.
    assert!(weight as usize * N <= 4);
    let (mut x, mut y, ex, ey) = walk;
    let clamp = |v: i64, max: i64| if CLAMP { v.clamp(0, max) } else { v };
    for o in out {
        // SAFETY: the caller's contract (clamped, the position is inside anyway).
        if unsafe { guide.allows_at::<CLAMP>(x, y) } {
            let mut sum = 0u32;
            for (dx, dy) in taps {
                let py = clamp((y + dy) >> 16, maxy) as usize;
                let px = clamp((x + dx) >> 16, maxx) as usize;
                debug_assert!(px <= maxx as usize && py <= maxy as usize);
                // SAFETY: (px, py) is in the frame (clamped, or the caller's contract),
                // whose view holds `py · stride + px` ([`GrayView::data`]). Unchecked: four
                // reads a pixel.
                sum += u32::from(unsafe { *data.get_unchecked(py * stride + px) });
            }
            // At most 4 · 255 (the assertion above).
            *o = class[(sum * weight) as usize];
        }
        x += ex;
        y += ey;
    }
}

/// The histogram bin of distance `s` at `k` bins per unit: `(s · k) as i32` clamped to
/// 0..=255 (NaN: 0). Clamped as a float first, so that the conversion needs no saturation
/// and a loop of bins vectorises.
#[inline]
// `clamp` keeps a NaN, which the conversion below must not see.
#[allow(clippy::manual_clamp)]
fn score_bin(s: f32, k: f32) -> usize {
    // `max` returns 0 for NaN; then the value is finite and in 0..=255.
    let v = (s * k).max(0.0).min(255.0);
    // SAFETY: `v` is finite, and its truncation (0..=255) fits an i32.
    unsafe { v.to_int_unchecked::<i32>() as usize }
}

/// What a grey survey pixel's sum of samples gives, per sum.
#[derive(Debug, Clone, Default)]
struct SumTable {
    /// The feature `l` of the block mean.
    feat: Vec<f32>,
    /// Whether `feat` never decreases with the sum (a logarithm's table does: checked).
    monotone: bool,
}

/// Order statistics of a grey border from its pixels' count per sum (`counts`) and the
/// feature of each sum (`feat`, non-decreasing): the feature at sorted position `mid` (the
/// median), and the distance `d(feature, median)` at sorted position `kth` among the
/// pixels' distances to it. The distance grows away from the median's sum on both sides (a
/// non-decreasing feature), so the nearest pixels are those of the sums met by walking
/// outwards from it, the nearer side first. These are the values sorting would give.
fn grey_order_stats(
    counts: &[u32],
    feat: &[f32],
    mid: usize,
    kth: usize,
    d: impl Fn(f32, f32) -> f32,
) -> (f32, f32) {
    let mut seen = 0usize;
    let mut centre = counts.len() - 1;
    for (s, &c) in counts.iter().enumerate() {
        seen += c as usize;
        if seen > mid {
            centre = s;
            break;
        }
    }
    let median = feat[centre];
    // `down` walks from the median's sum down, `up` from the next one up.
    let (mut down, mut up) = (Some(centre), centre + 1);
    let mut taken = 0usize;
    loop {
        while down.is_some_and(|s| counts[s] == 0) {
            down = down.and_then(|s| s.checked_sub(1));
        }
        while up < counts.len() && counts[up] == 0 {
            up += 1;
        }
        let lower = down.map(|s| (s, d(feat[s], median)));
        let upper = (up < counts.len()).then(|| (up, d(feat[up], median)));
        let (s, dist, from_below) = match (lower, upper) {
            (Some((s, a)), Some((_, b))) if a <= b => (s, a, true),
            (_, Some((s, b))) => (s, b, false),
            (Some((s, a)), None) => (s, a, true),
            (None, None) => return (median, 0.0),
        };
        taken += counts[s] as usize;
        if taken > kth {
            return (median, dist);
        }
        if from_below {
            down = s.checked_sub(1);
        } else {
            up = s + 1;
        }
    }
}

/// The run of background sums when the classes per sum (`class`, 0 or 1) are 1 but for one
/// run of 0 (possibly empty: then `(1, 0)`, which no sum lies in), as its first and last
/// sum; `None` for any other pattern.
fn background_sums(class: &[u8]) -> Option<(u16, u16)> {
    let Some(lo) = class.iter().position(|&c| c == 0) else {
        return Some((1, 0));
    };
    let hi = class.iter().rposition(|&c| c == 0)?;
    let (lo16, hi16) = (u16::try_from(lo).ok()?, u16::try_from(hi).ok()?);
    let runs = class[..lo].iter().all(|&c| c == 1)
        && class[lo..=hi].iter().all(|&c| c == 0)
        && class[hi + 1..].iter().all(|&c| c == 1);
    runs.then_some((lo16, hi16))
}

/// The survey grey level of a sum of `taps` (1 or 4) samples: their mean rounded,
/// `(s / taps + 0.5) as u8` in f32. The quotient by 1 or 4 and the added half are exact in
/// f32, so this is the integer `(s + taps / 2) / taps`, which vectorises.
#[inline(always)]
fn grey_of_sum(s: u16, taps: usize) -> u8 {
    if taps == 1 {
        s as u8
    } else {
        ((s + 2) >> 2) as u8
    }
}

/// The background model: mean and inverse covariance of the features.
#[derive(Clone, Copy, Debug)]
struct Model {
    mean: [f32; 3],
    inv: [[f32; 3]; 3],
}

impl Model {
    /// Squared Mahalanobis distance of a grey pixel's feature `l`.
    #[inline]
    fn distance1_sq(&self, l: f32) -> f32 {
        let d = l - self.mean[0];
        d * d * self.inv[0][0]
    }

    /// Squared Mahalanobis distance of a colour pixel's features.
    #[inline]
    fn distance3_sq(&self, f: [f32; 3]) -> f32 {
        let q = &self.inv;
        let d = [
            f[0] - self.mean[0],
            f[1] - self.mean[1],
            f[2] - self.mean[2],
        ];
        let d2 = q[0][0] * d[0] * d[0]
            + q[1][1] * d[1] * d[1]
            + q[2][2] * d[2] * d[2]
            + 2.0 * (q[0][1] * d[0] * d[1] + q[0][2] * d[0] * d[2] + q[1][2] * d[1] * d[2]);
        d2.max(0.0)
    }

    /// Mahalanobis distance of a grey pixel's feature `l`.
    #[inline]
    fn distance1(&self, l: f32) -> f32 {
        self.distance1_sq(l).sqrt()
    }

    /// Mahalanobis distance of a colour pixel's features.
    #[inline]
    fn distance3(&self, f: [f32; 3]) -> f32 {
        self.distance3_sq(f).sqrt()
    }
}

fn floors(c: &MaskConfig, channels: usize) -> [f32; 3] {
    if channels == 1 {
        [c.brightness_sigma, 1.0, 1.0]
    } else {
        [c.chroma_sigma, c.chroma_sigma, c.brightness_sigma]
    }
}

/// Inverse of the leading `n`×`n` block (n = 1 or 3) of a covariance with positive floors on
/// its diagonal (so it is positive definite); `None` if it is not.
fn invert(m: &[[f64; 3]; 3], n: usize) -> Option<[[f64; 3]; 3]> {
    let mut out = [[0f64; 3]; 3];
    if n == 1 {
        if m[0][0] <= 0.0 {
            return None;
        }
        out[0][0] = 1.0 / m[0][0];
        return Some(out);
    }
    let c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    let c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    let c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    let det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
    if !(det > 0.0 && det.is_finite()) {
        return None;
    }
    let inv = 1.0 / det;
    out[0][0] = c00 * inv;
    out[1][0] = c01 * inv;
    out[2][0] = c02 * inv;
    out[0][1] = (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * inv;
    out[1][1] = (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * inv;
    out[2][1] = (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * inv;
    out[0][2] = (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * inv;
    out[1][2] = (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * inv;
    out[2][2] = (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * inv;
    Some(out)
}

/// Saturated colours of a hue outside the skin sector. Skin of every tone has a hue between
/// red and yellow (its chromaticity lies on a narrow locus, whatever the melanin): here the
/// sector from [`SKIN_HUE_MIN_DEG`] to [`SKIN_HUE_MAX_DEG`] in the `(a, b)` plane (0° = red
/// over green, 90° = yellow over blue), generous on both sides; colours less saturated than
/// [`SKIN_GATE_CHROMA`] (greys, pale skin under bluish light) are never excluded.
#[inline]
fn not_skin(ab: &[f32]) -> bool {
    let (a, b) = (ab[0], ab[1]);
    if a * a + b * b <= SKIN_GATE_CHROMA * SKIN_GATE_CHROMA {
        return false;
    }
    // Inside the sector iff on the inner side of both edge lines (the sector is < 180°).
    let (s0, c0) = SKIN_EDGE_MIN;
    let (s1, c1) = SKIN_EDGE_MAX;
    let after_min = c0 * b - s0 * a >= 0.0;
    let before_max = s1 * a - c1 * b >= 0.0;
    !(after_min && before_max)
}

/// The skin sector's first edge, degrees (toward magenta of red).
pub const SKIN_HUE_MIN_DEG: f32 = -25.0;
/// The skin sector's last edge, degrees (toward green of yellow).
pub const SKIN_HUE_MAX_DEG: f32 = 115.0;
/// Chromaticity below which the skin gate never excludes a pixel.
pub const SKIN_GATE_CHROMA: f32 = 0.06;
// sin and cos of the sector's edges.
const SKIN_EDGE_MIN: (f32, f32) = (-0.422_618_26, 0.906_307_8);
const SKIN_EDGE_MAX: (f32, f32) = (0.906_307_8, -0.422_618_26);

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_grey_level_of_a_sum_is_the_rounded_mean_in_f32() {
        for (taps, top) in [(1usize, 255u16), (4, 4 * 255)] {
            let norm = 1.0 / taps as f32;
            for s in 0..=top {
                assert_eq!(
                    grey_of_sum(s, taps),
                    (s as f32 * norm + 0.5) as u8,
                    "sum {s}"
                );
            }
        }
    }

    #[test]
    fn a_four_sample_sum_has_the_fine_masks_feature() {
        // The fine mask classifies a grey pixel's weighted sum S (brightness 3 · S / 4, in
        // quarters 3 · S) with the survey's four-sample table.
        let m = Masker::new(MaskConfig::default()).unwrap();
        for (s, &f) in m.sum_tables[1].feat.iter().enumerate() {
            assert_eq!(
                f.to_bits(),
                m.log_quarters(3 * s as u32).to_bits(),
                "sum {s}"
            );
        }
        assert_eq!(m.sum_tables[1].feat.len(), 4 * 255 + 1);
    }

    #[test]
    fn the_masker_tables_of_logarithms_never_decrease() {
        // The grey border's order statistics and the mask's two comparisons rest on it.
        let m = Masker::new(MaskConfig::default()).unwrap();
        assert!(m.sum_tables.iter().all(|t| t.monotone));
    }

    proptest! {
        /// A bin is the saturating conversion's, clamped: for any float, NaN and the
        /// infinities among them.
        #[test]
        fn score_bins_are_the_clamped_conversion(s_bits: u32, near in -1.0f32..5.0,
            k in prop_oneof![Just(255.0f32 / 4.0), 0.0f32..1e6, Just(f32::INFINITY)]) {
            for s in [f32::from_bits(s_bits), near] {
                let want = ((s * k) as i32).clamp(0, 255) as usize;
                prop_assert_eq!(score_bin(s, k), want, "{} · {}", s, k);
            }
        }

        /// The counting walk gives the values sorting gives: the median of the border's
        /// features and the `kth` smallest distance to it, any counts, ties and floors.
        #[test]
        fn grey_order_stats_are_those_of_sorting(
            sums in proptest::collection::vec(0u16..40, 1..300),
            steps in proptest::collection::vec(0u8..3, 40),
            floor in 0.05f32..2.0,
            share in 0.0f64..1.0,
        ) {
            // A non-decreasing feature with repeated values (steps of 0).
            let feat: Vec<f32> = steps
                .iter()
                .scan(-1.5f32, |f, &d| {
                    *f += 0.37 * f32::from(d);
                    Some(*f)
                })
                .collect();
            let mut counts = vec![0u32; feat.len()];
            for &s in &sums {
                counts[s as usize] += 1;
            }
            let n = sums.len();
            let kth = ((share * n as f64) as usize).min(n - 1);
            let d = |f: f32, m: f32| (f - m).abs() / floor;
            let (median, cut) = grey_order_stats(&counts, &feat, n / 2, kth, d);
            let mut fs: Vec<f32> = sums.iter().map(|&s| feat[s as usize]).collect();
            let want_median = *fs.select_nth_unstable_by(n / 2, f32::total_cmp).1;
            let mut ds: Vec<f32> = sums.iter().map(|&s| d(feat[s as usize], want_median)).collect();
            let want_cut = *ds.select_nth_unstable_by(kth, f32::total_cmp).1;
            prop_assert_eq!(median.to_bits(), want_median.to_bits());
            prop_assert_eq!(cut.to_bits(), want_cut.to_bits());
        }

        /// A fine-mask row gives the same pixels with and without its clamps when it lies
        /// inside the frame and the guide, and rows that leave either are still clamped.
        #[test]
        fn fine_rows_skip_their_clamps_only_inside(
            (w, h) in (1usize..40, 1usize..40),
            seed: u64,
            start in (-20i64..60, -20i64..60),
            step in (-3.0f64..3.0, -3.0f64..3.0),
            tap in (0.0f64..2.0, 0.0f64..2.0),
            len in 0usize..50,
            one_tap: bool,
        ) {
            let mut r = seed | 1;
            let mut next = move || {
                r ^= r << 13;
                r ^= r >> 7;
                r ^= r << 17;
                r
            };
            let frame: Vec<u8> = (0..w * h).map(|_| next() as u8).collect();
            let f = GrayView::new(&frame, w, h).unwrap();
            // A guide of 4×4-pixel blocks over the frame's covered part.
            let (gw, gh) = (w.div_ceil(4), h.div_ceil(4));
            let mask: Vec<u8> = (0..gw * gh).map(|_| u8::from(next() % 3 != 0)).collect();
            let cols: Vec<u32> = (0..(gw * 4).min(w) as u32).map(|x| x / 4).collect();
            let rows: Vec<u32> = (0..(gh * 4).min(h) as u32).map(|y| (y / 4) * gw as u32).collect();
            let guide = Guide::new(&mask, &cols, &rows);
            let class: [u8; 4 * 255 + 1] = std::array::from_fn(|s| (s % 7) as u8 + 1);
            let fx = |v: f64| (v * 65536.0) as i64;
            let walk = (start.0 * 65536, start.1 * 65536, fx(step.0), fx(step.1));
            let (tx, ty) = (fx(tap.0), fx(tap.1));
            let four = [(-tx, -ty), (tx, -ty), (-tx, ty), (tx, ty)];
            let (mut a, mut b) = (vec![0u8; len], vec![0u8; len]);
            if one_tap {
                grey_fine_row(f, [(0, 0)], 4, &class, &guide, walk, &mut a);
                // SAFETY: clamped.
                unsafe { grey_fine_row_in::<1, true>(f, [(0, 0)], 4, &class, &guide, walk, &mut b) };
            } else {
                grey_fine_row(f, four, 1, &class, &guide, walk, &mut a);
                // SAFETY: clamped.
                unsafe { grey_fine_row_in::<4, true>(f, four, 1, &class, &guide, walk, &mut b) };
            }
            prop_assert_eq!(a, b);
        }

        /// The run of background sums classifies every sum as the table does, and any other
        /// pattern is refused.
        #[test]
        fn background_sums_match_the_class_table(class in proptest::collection::vec(0u8..2, 1..60)) {
            let runs = class.windows(2).filter(|p| p[0] != p[1]).count();
            let shaped = match (class.first(), class.last()) {
                _ if !class.contains(&0) => true,
                (Some(&1), Some(&1)) => runs <= 2,
                (Some(&0), Some(&1)) | (Some(&1), Some(&0)) => runs <= 1,
                _ => runs == 0,
            };
            match background_sums(&class) {
                Some((lo, hi)) => {
                    prop_assert!(shaped);
                    for (s, &c) in class.iter().enumerate() {
                        let s = s as u16;
                        prop_assert_eq!(u8::from(s < lo || s > hi), c);
                    }
                }
                None => prop_assert!(!shaped),
            }
        }
    }
    use crate::view::RgbView;

    #[test]
    fn the_skin_sector_edges_match_their_angles() {
        for (deg, (s, c)) in [
            (SKIN_HUE_MIN_DEG, SKIN_EDGE_MIN),
            (SKIN_HUE_MAX_DEG, SKIN_EDGE_MAX),
        ] {
            let r = deg.to_radians();
            assert!(
                (r.sin() - s).abs() < 1e-6 && (r.cos() - c).abs() < 1e-6,
                "{deg}"
            );
        }
        let at = |deg: f32, chroma: f32| {
            let r = deg.to_radians();
            not_skin(&[chroma * r.cos(), chroma * r.sin()])
        };
        // Skin hues (red to yellow) pass at any saturation; blue, green, purple do not.
        for deg in [-20.0, 0.0, 30.0, 55.0, 90.0, 110.0] {
            assert!(!at(deg, 0.3), "{deg}");
        }
        for deg in [-60.0, 150.0, 180.0, -120.0] {
            assert!(at(deg, 0.3), "{deg}");
            assert!(!at(deg, 0.05), "greyish {deg}");
        }
    }

    fn rgb_frame(w: usize, h: usize, mut f: impl FnMut(usize, usize) -> [u8; 3]) -> Vec<u8> {
        let mut out = Vec::with_capacity(3 * w * h);
        for y in 0..h {
            for x in 0..w {
                out.extend(f(x, y));
            }
        }
        out
    }

    #[test]
    fn an_object_on_a_plain_background_is_found_and_emptiness_is_empty() {
        let (w, h) = (120, 90);
        let inside = |x: usize, y: usize| (40..80).contains(&x) && (20..90).contains(&y);
        // Skin-coloured block on grey paper, entering from the bottom.
        let data = rgb_frame(w, h, |x, y| {
            if inside(x, y) {
                [200, 150, 120]
            } else {
                [200, 200, 204]
            }
        });
        let mut m = Masker::new(MaskConfig {
            survey_side: 160,
            ..MaskConfig::default()
        })
        .unwrap();
        let area = m
            .segment(FrameView::Rgb(RgbView::new(&data, w, h).unwrap()))
            .unwrap();
        assert_eq!(area, 40 * 70);
        assert!(m.stats().colour);
        let mask = m.mask();
        for y in 0..h {
            for x in 0..w {
                assert_eq!(mask.row(y)[x] != 0, inside(x, y), "({x}, {y})");
            }
        }
        // The same block in grey on a dark background.
        let grey: Vec<u8> = (0..w * h)
            .map(|i| if inside(i % w, i / w) { 180 } else { 30 })
            .collect();
        assert_eq!(
            m.segment(FrameView::Grey(GrayView::new(&grey, w, h).unwrap()))
                .unwrap(),
            40 * 70
        );
        // Uniform frames and sensor noise alone hold no object.
        for v in [0u8, 128, 255] {
            let flat = vec![v; 3 * w * h];
            assert_eq!(
                m.segment(FrameView::Rgb(RgbView::new(&flat, w, h).unwrap()))
                    .unwrap(),
                0
            );
        }
        let mut state = 1u64;
        let noise = rgb_frame(w, h, |_, _| {
            state = copycat_base::splitmix64(state);
            let n = (state % 9) as u8;
            [120 + n, 121 + n, 119 + n]
        });
        assert_eq!(
            m.segment(FrameView::Rgb(RgbView::new(&noise, w, h).unwrap()))
                .unwrap(),
            0
        );
        assert!(
            m.segment(FrameView::Rgb(RgbView::new(&[], 0, 0).unwrap()))
                .is_err()
        );
    }

    #[test]
    fn a_blue_sleeve_is_not_skin_and_without_the_gate_it_does_not_hide_the_hand() {
        let (w, h) = (100, 100);
        let data = rgb_frame(w, h, |x, y| match (x, y) {
            (30..70, 10..60) => [205, 160, 130], // hand
            (30..70, 60..100) => [40, 60, 170],  // blue sleeve
            _ => [225, 225, 228],
        });
        let mut m = Masker::new(MaskConfig {
            survey_side: 160,
            ..MaskConfig::default()
        })
        .unwrap();
        let area = m
            .segment(FrameView::Rgb(RgbView::new(&data, w, h).unwrap()))
            .unwrap();
        assert_eq!(area, 40 * 50);
        let off = Masker::new(MaskConfig {
            skin_gate: false,
            survey_side: 160,
            ..MaskConfig::default()
        });
        let mut off = off.unwrap();
        assert_eq!(
            off.segment(FrameView::Rgb(RgbView::new(&data, w, h).unwrap()))
                .unwrap(),
            40 * 90
        );
    }

    #[test]
    fn large_frames_are_surveyed_by_blocks() {
        let (w, h) = (640, 480);
        let data: Vec<u8> = (0..w * h)
            .map(|i| {
                if (200..440).contains(&(i % w)) && i / w >= 100 {
                    200
                } else {
                    20
                }
            })
            .collect();
        let mut m = Masker::new(MaskConfig::default()).unwrap();
        let area = m
            .segment(FrameView::Grey(GrayView::new(&data, w, h).unwrap()))
            .unwrap();
        assert_eq!(m.stats().block, 10);
        assert_eq!(m.survey_size(), (64, 48));
        assert_eq!(area, 24 * 38);
    }

    #[test]
    fn bad_configurations_are_refused() {
        for c in [
            MaskConfig {
                survey_side: 2,
                ..MaskConfig::default()
            },
            MaskConfig {
                trim: 0.0,
                ..MaskConfig::default()
            },
            MaskConfig {
                min_score: 9.0,
                max_score: 8.0,
                ..MaskConfig::default()
            },
            MaskConfig {
                brightness_sigma: f32::NAN,
                ..MaskConfig::default()
            },
            MaskConfig {
                max_hole: 2.0,
                ..MaskConfig::default()
            },
        ] {
            assert!(Masker::new(c).is_err(), "{c:?}");
        }
    }

    #[test]
    fn the_inverse_inverts() {
        let m = [[2.0, 0.3, 0.1], [0.3, 1.5, -0.2], [0.1, -0.2, 0.9]];
        let inv = invert(&m, 3).unwrap();
        for (i, row) in m.iter().enumerate() {
            for j in 0..3 {
                let v: f64 = row.iter().zip(&inv).map(|(a, b)| a * b[j]).sum();
                assert!((v - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
        assert!(invert(&[[0.0; 3]; 3], 3).is_none());
    }
}
