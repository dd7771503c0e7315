//! The one function from a grey frame to the feature vector.

use crate::config::HlacConfig;
use crate::contour::{ContourConfig, ContourExtractor};
use crate::extractor::Hlac;
use crate::localise::{LocaliseConfig, Localiser, Located};
use crate::mask::{MaskConfig, Masker};
use crate::palm::{Palm, PalmConfig, PalmFinder};
use crate::reduce::{
    Axial, ReduceScratch, SquareRegion, TurnedScratch, TurnedSquare, reduce_into,
    reduce_turned_into,
};
use crate::shading::Shading;
use crate::thumbnail::{Thumbnail, ThumbnailConfig};
use crate::view::{FrameView, luma};
use crate::{GrayView, HlacError};

/// Placement by the object mask and the palm: the colour (or brightness) mask against the
/// frame's own background, then the palm normalisation (wrist cut, palm-sized and
/// palm-oriented square); the working image is the fine mask of that square (0 or 255).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SegmentConfig {
    /// The mask stage.
    pub mask: MaskConfig,
    /// The palm normalisation.
    pub palm: PalmConfig,
}

/// Configuration of the whole path from a grey frame to features.
///
/// `Default` is the paper: the frame's width reduced to 64 pixels in both directions and
/// centred vertically (eq. 1), the contour (silhouette and internal edges), binary HLAC on
/// 8×8 cells, distance 1, normalised: 1,600 values. No localisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PipelineConfig {
    /// Side of the square working image (the paper: 64).
    pub size: usize,
    /// The HLAC stage. The working image side must be a multiple of its `cols` and `rows`.
    pub hlac: HlacConfig,
    /// The contour stage; `None` computes grey HLAC on the reduced image instead.
    pub contour: Option<ContourConfig>,
    /// Position correction before the reduction; `None` is the paper's fixed placement
    /// ([`SquareRegion::paper`]).
    pub localise: Option<LocaliseConfig>,
    /// The silhouette thumbnail appended after the HLAC features (coverage and shading on a
    /// coarse grid, see [`ThumbnailConfig`]); needs the contour stage. `None` (the default)
    /// gives the HLAC features alone.
    pub thumbnail: Option<ThumbnailConfig>,
    /// Placement by the object mask and the palm instead of `localise` (which must then be
    /// `None`); needs the contour stage.
    pub segment: Option<SegmentConfig>,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            size: 64,
            hlac: HlacConfig::default(),
            contour: Some(ContourConfig::default()),
            localise: None,
            thumbnail: None,
            segment: None,
        }
    }
}

impl PipelineConfig {
    /// The paper's pipeline with position correction on (default [`LocaliseConfig`]).
    pub fn localised() -> Self {
        Self {
            localise: Some(LocaliseConfig::default()),
            ..Self::default()
        }
    }

    /// The paper's pipeline placed by the object mask and the palm (default
    /// [`SegmentConfig`]).
    pub fn segmented() -> Self {
        Self {
            segment: Some(SegmentConfig::default()),
            ..Self::default()
        }
    }

    /// Number of features: `hlac.cols * hlac.rows * 25`, plus the thumbnail's
    /// `2 · side²` when it is on.
    pub fn feature_len(&self) -> usize {
        self.hlac.feature_len() + self.thumbnail.map_or(0, |t| t.feature_len())
    }

    /// Checks every stage's configuration and that the working image divides into the grid.
    pub fn validate(&self) -> Result<(), HlacError> {
        if self.size == 0 || self.size > 4096 {
            return Err(HlacError::InvalidConfig {
                field: "PipelineConfig.size",
                value: self.size.to_string(),
                reason: "must be between 1 and 4096",
            });
        }
        self.hlac.cell_size(self.size, self.size)?;
        if let Some(c) = &self.contour {
            c.validate()?;
        }
        if let Some(l) = &self.localise {
            l.validate()?;
        }
        if let Some(seg) = &self.segment {
            seg.mask.validate()?;
            seg.palm.validate()?;
            if self.localise.is_some() {
                return Err(HlacError::InvalidConfig {
                    field: "PipelineConfig.localise",
                    value: "Some".into(),
                    reason: "placement is by the segment stage: turn localise off",
                });
            }
            if self.contour.is_none() {
                return Err(HlacError::InvalidConfig {
                    field: "PipelineConfig.segment",
                    value: "Some".into(),
                    reason: "the segment stage's working image is a mask: turn the contour on",
                });
            }
        }
        if let Some(t) = &self.thumbnail {
            t.validate(self.size)?;
            if self.contour.is_none() {
                return Err(HlacError::InvalidConfig {
                    field: "PipelineConfig.thumbnail",
                    value: "Some".into(),
                    reason: "the thumbnail reads the contour stage's object mask: turn the contour on",
                });
            }
        }
        Ok(())
    }
}

/// Longest frame side the pipeline takes (camera frames are far smaller; the reduction's
/// 32-bit block sums hold a 64×64 reduction of frames up to 262,656 pixels a side).
pub const MAX_FRAME_SIDE: usize = 65_536;

/// Grey frame → feature vector, with every buffer owned and reused: after the first frame
/// (of a given size) no call allocates.
///
/// The stages: localisation (optional) or the paper's fixed placement → reduction to
/// `size`×`size` ([`reduce_into`], eq. 1) → contour ([`ContourExtractor`], optional) →
/// HLAC ([`Hlac`]: binary on the contour, grey otherwise). The intermediate images of the
/// last frame can be read back for inspection.
#[derive(Debug)]
pub struct FeaturePipeline {
    config: PipelineConfig,
    reduce: ReduceScratch,
    turned: TurnedScratch,
    localiser: Option<Localiser>,
    contour: Option<ContourExtractor>,
    hlac: Hlac,
    thumbnail: Option<Thumbnail>,
    working: Vec<u8>,
    contour_img: Vec<u8>,
    last_region: Option<SquareRegion>,
    last_located: Option<Located>,
    segment: Option<Segmenter>,
    /// A colour frame's luma, for the grey stages.
    grey: Vec<u8>,
    /// The hand's shading in the working square, when asked for ([`Self::set_shading`]).
    shading: Option<(Shading, Vec<u8>)>,
    /// [`Self::set_axial_scale`].
    axial_scale: f32,
}

/// The segment stage's parts and buffers.
#[derive(Debug)]
struct Segmenter {
    masker: Masker,
    palm: PalmFinder,
    last: Option<Placement>,
    /// The palm the last frame's mask gave, in survey pixels.
    found: Option<Palm>,
    /// The last frame's width and height.
    frame_size: Option<(usize, usize)>,
}

/// Where the segment stage put the working square in the last frame, in frame pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// The palm (centre, radius, axis, wrist), scaled to frame pixels.
    pub palm: Palm,
    /// The working square, in frame pixels.
    pub square: TurnedSquare,
    /// Frame pixels per survey pixel.
    pub block: usize,
    /// Where the cut ran: this many palm radii behind the centre along the axis (when a
    /// limb was found).
    pub cut: f32,
    /// How the square's rows were spaced along the axis ([`FeaturePipeline::set_axial_scale`]).
    pub axial: Axial,
}

impl FeaturePipeline {
    /// A validated pipeline.
    pub fn new(config: PipelineConfig) -> Result<Self, HlacError> {
        config.validate()?;
        let n = config.size * config.size;
        Ok(Self {
            config,
            reduce: ReduceScratch::new(),
            turned: TurnedScratch::new(),
            localiser: config.localise.map(Localiser::new).transpose()?,
            contour: config.contour.map(ContourExtractor::new).transpose()?,
            hlac: Hlac::new(config.hlac)?,
            thumbnail: config.thumbnail.map(Thumbnail::new).transpose()?,
            working: vec![0; n],
            contour_img: vec![0; n],
            last_region: None,
            last_located: None,
            segment: match config.segment {
                Some(s) => Some(Segmenter {
                    masker: Masker::new(s.mask)?,
                    palm: PalmFinder::new(s.palm)?,
                    last: None,
                    found: None,
                    frame_size: None,
                }),
                None => None,
            },
            grey: Vec::new(),
            shading: None,
            axial_scale: 1.0,
        })
    }

    /// Sets how long the working image shows the hand along its axis against across it: the
    /// segment stage's square is read with its rows `1 / scale` times as far apart as its
    /// columns, about the palm centre's row, so the hand appears squashed along its axis to
    /// `scale` of its length (the wrist cut moves with it). The square's scale comes from
    /// the palm's width, which a hand turned about its forearm, or a narrow one, makes
    /// small against the hand's length; a scale below 1 undoes that. 1 (the default) reads
    /// the plain square, bit for bit as without this setting. Only the segment stage reads
    /// it. Refused unless finite and within [0.25, 4].
    pub fn set_axial_scale(&mut self, scale: f32) -> Result<(), HlacError> {
        Self::check_axial_scale(scale)?;
        self.axial_scale = scale;
        Ok(())
    }

    /// Whether [`Self::set_axial_scale`] takes `scale`: finite and within [0.25, 4].
    pub fn check_axial_scale(scale: f32) -> Result<(), HlacError> {
        if (0.25..=4.0).contains(&scale) {
            Ok(())
        } else {
            Err(HlacError::InvalidConfig {
                field: "FeaturePipeline::set_axial_scale",
                value: scale.to_string(),
                reason: "must lie in [0.25, 4]",
            })
        }
    }

    /// The axial scale [`Self::set_axial_scale`] set (1 unless set).
    pub fn axial_scale(&self) -> f32 {
        self.axial_scale
    }

    /// Also samples the hand's shading over the working square in every frame
    /// ([`Self::shading_image`]; the segment stage only). Off by default: it costs a pass
    /// over the hand that only readers of the shading need.
    pub fn set_shading(&mut self, on: bool) {
        if on != self.shading.is_some() {
            let n = self.config.size * self.config.size;
            self.shading = on.then(|| (Shading::default(), vec![0; n]));
        }
    }

    /// The hand's shading in the last frame's working square ([`crate::shading`]): 0 off
    /// the hand, 1–255 on it, 128 at its mean luma. `None` unless [`Self::set_shading`] is
    /// on and the segment stage places the square.
    pub fn shading_image(&self) -> Option<GrayView<'_>> {
        let s = self.config.size;
        match (&self.shading, self.segment.is_some()) {
            (Some((_, img)), true) => Some(GrayView::packed(img, s, s)),
            _ => None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// Number of features per frame (1,600 by default).
    pub fn feature_len(&self) -> usize {
        self.config.feature_len()
    }

    /// The HLAC stage (for example to choose its kernel).
    pub fn hlac_mut(&mut self) -> &mut Hlac {
        &mut self.hlac
    }

    /// Runs the preprocessing only (placement, reduction, contour), leaving the images for
    /// [`Self::working_image`] and [`Self::contour_image`].
    pub fn prepare<'f>(&mut self, frame: impl Into<FrameView<'f>>) -> Result<(), HlacError> {
        let frame = frame.into();
        if frame.is_empty() {
            return Err(HlacError::EmptyFrame {
                width: frame.width(),
                height: frame.height(),
            });
        }
        if frame.width().max(frame.height()) > MAX_FRAME_SIDE {
            return Err(HlacError::FrameTooLarge {
                width: frame.width(),
                height: frame.height(),
                max_side: MAX_FRAME_SIDE,
            });
        }
        if self.segment.is_some() {
            self.place_by_segment(frame)?;
        } else {
            let grey = match frame {
                FrameView::Grey(v) => v,
                FrameView::Rgb(v) => {
                    self.grey.clear();
                    for y in 0..v.height() {
                        self.grey
                            .extend(v.row(y).chunks_exact(3).map(|p| luma(p[0], p[1], p[2])));
                    }
                    GrayView::packed(&self.grey, v.width(), v.height())
                }
                FrameView::Yuv(v) => {
                    // The luma of the RGB it converts to, as for an RGB frame (not the Y
                    // plane, whose weights and range differ), so both give the same features.
                    let mut rgb = std::mem::take(&mut self.grey);
                    v.to_rgb(&mut rgb);
                    let n = v.width() * v.height();
                    for i in 0..n {
                        rgb[i] = luma(rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]);
                    }
                    rgb.truncate(n);
                    self.grey = rgb;
                    GrayView::packed(&self.grey, v.width(), v.height())
                }
            };
            Self::place_by_localiser(
                &self.config,
                grey,
                &mut self.localiser,
                &mut self.last_located,
                &mut self.last_region,
                &mut self.working,
                &mut self.reduce,
                &mut self.turned,
            )?;
        }
        self.extract_contour()
    }

    /// The contour of the working image. The segment stage's working image is its fine
    /// mask, one component at most ([`crate::mask::Masker::sample_square`]).
    fn extract_contour(&mut self) -> Result<(), HlacError> {
        if let Some(c) = self.contour.as_mut() {
            let s = self.config.size;
            let img = GrayView::packed(&self.working, s, s);
            if self.segment.is_some() {
                c.extract_one_component(img, &mut self.contour_img)?;
            } else {
                c.extract(img, &mut self.contour_img)?;
            }
        }
        Ok(())
    }

    /// Localisation (or the paper's fixed placement) and the reduction of a grey frame.
    #[allow(clippy::too_many_arguments)]
    fn place_by_localiser(
        config: &PipelineConfig,
        frame: GrayView<'_>,
        localiser: &mut Option<Localiser>,
        last_located: &mut Option<Located>,
        last_region: &mut Option<SquareRegion>,
        working: &mut [u8],
        reduce: &mut ReduceScratch,
        turned: &mut TurnedScratch,
    ) -> Result<(), HlacError> {
        *last_located = localiser.as_mut().and_then(|l| l.locate(frame));
        let region = last_located
            .map(|l| l.region)
            .unwrap_or_else(|| SquareRegion::paper(frame.width(), frame.height()));
        *last_region = Some(region);
        match last_located.and_then(|l| l.turned) {
            Some(t) => reduce_turned_into(frame, t, config.size, working, turned),
            None => reduce_into(frame, region, config.size, working, reduce),
        }
    }

    /// The object mask, the palm, the cut, and the cut mask's coverage in the palm's square.
    fn place_by_segment(&mut self, frame: FrameView<'_>) -> Result<(), HlacError> {
        let Some(seg) = self.segment.as_mut() else {
            return Ok(());
        };
        self.last_located = None;
        // Until this frame is read through, nothing may be read again.
        seg.frame_size = None;
        seg.found = None;
        let area = seg.masker.segment(frame)?;
        let (sw, sh) = seg.masker.survey_size();
        seg.frame_size = Some((frame.width(), frame.height()));
        seg.found = if area > 0 {
            seg.palm.find_and_cut(seg.masker.mask_mut(), sw, sh)
        } else {
            None
        };
        self.sample_placed(frame)
    }

    /// The segment stage's second half: the working square of the palm the last
    /// [`Self::place_by_segment`] found, read from `frame` at the current axial scale.
    fn sample_placed(&mut self, frame: FrameView<'_>) -> Result<(), HlacError> {
        let Some(seg) = self.segment.as_mut() else {
            return Ok(());
        };
        let Some(config) = self.config.segment else {
            return Ok(());
        };
        seg.last = None;
        let Some(palm) = seg.found else {
            // Nothing in view: an empty working image, so empty features.
            self.working.fill(0);
            if let Some((_, img)) = self.shading.as_mut() {
                img.fill(0);
            }
            self.last_region = None;
            return Ok(());
        };
        let b = seg.masker.stats().block as f32;
        let sq = palm.square(&config.palm);
        // The square in frame pixels: a survey pixel is `b` frame pixels wide.
        let square = TurnedSquare {
            cx: sq.cx * b,
            cy: sq.cy * b,
            side: sq.side * b,
            angle: sq.angle,
        };
        // The cut, in the square's rows: the axis points up, the palm centre lies `offset`
        // radii below the square's centre and the cut `cut` radii below that.
        let size = self.config.size;
        let p = &config.palm;
        // Rows spaced about the palm centre's row, `offset` radii below the square's centre.
        let axial = if self.axial_scale == 1.0 {
            Axial::SAME
        } else {
            Axial {
                pitch: 1.0 / self.axial_scale,
                anchor: square.side * p.offset / p.side,
            }
        };
        // The cut's distance from the palm shrinks with the rows' pitch (÷ 1 is exact).
        let cut_row = (palm.cue != crate::palm::LimbCue::None)
            .then(|| size as f32 * (0.5 + (p.offset + p.cut / axial.pitch) / p.side));
        seg.masker
            .sample_square(frame, square, axial, size, cut_row, &mut self.working)?;
        if let Some((shading, img)) = self.shading.as_mut() {
            shading.sample(frame, square, axial, size, &self.working, img)?;
        }
        let scale = |(x, y): (f32, f32)| (x * b, y * b);
        let placement = Placement {
            palm: Palm {
                centre: scale(palm.centre),
                radius: palm.radius * b,
                wrist: palm.wrist.map(scale),
                ..palm
            },
            square,
            block: seg.masker.stats().block,
            cut: config.palm.cut,
            axial,
        };
        self.last_region = Some(placement.square.bounding_region());
        seg.last = Some(placement);
        Ok(())
    }

    /// THE function: features of a grey frame of any size into `out`
    /// (`feature_len()` values, cell-major, 25 per cell). The database builder and the live
    /// camera path both call this, so they cannot disagree on preprocessing.
    pub fn features<'f>(
        &mut self,
        frame: impl Into<FrameView<'f>>,
        out: &mut [f32],
    ) -> Result<(), HlacError> {
        if out.len() != self.feature_len() {
            return Err(HlacError::OutputLength {
                expected: self.feature_len(),
                got: out.len(),
            });
        }
        self.prepare(frame)?;
        self.features_of_working(out)
    }

    /// Features of the frame last read, again, at the current axial scale
    /// ([`Self::set_axial_scale`]), into `out` as [`Self::features`] writes them. The
    /// segment stage keeps that frame's mask and palm and reads only the working square
    /// from `frame` again, so `frame` must be the frame last read; one of another size, or
    /// a pipeline without the segment stage, is read whole, as by [`Self::features`].
    pub fn features_again<'f>(
        &mut self,
        frame: impl Into<FrameView<'f>>,
        out: &mut [f32],
    ) -> Result<(), HlacError> {
        let frame = frame.into();
        let same = self
            .segment
            .as_ref()
            .is_some_and(|s| s.frame_size == Some((frame.width(), frame.height())));
        if !same {
            return self.features(frame, out);
        }
        if out.len() != self.feature_len() {
            return Err(HlacError::OutputLength {
                expected: self.feature_len(),
                got: out.len(),
            });
        }
        self.sample_placed(frame)?;
        self.extract_contour()?;
        self.features_of_working(out)
    }

    /// The features of the working and contour images in place.
    fn features_of_working(&mut self, out: &mut [f32]) -> Result<(), HlacError> {
        let s = self.config.size;
        let (hlac_out, thumb_out) = out.split_at_mut(self.config.hlac.feature_len());
        match &self.contour {
            Some(contour) => {
                self.hlac
                    .binary(GrayView::packed(&self.contour_img, s, s), hlac_out)?;
                match self.thumbnail.as_mut() {
                    Some(t) => t.compute(GrayView::packed(&self.working, s, s), contour, thumb_out),
                    None => Ok(()),
                }
            }
            None => self
                .hlac
                .grey(GrayView::packed(&self.working, s, s), hlac_out),
        }
    }

    /// Features as compact `u8` counts (contour on only: grey features are not counts).
    /// Refused when a cell holds more than 255 pixels, so no count is ever clipped.
    pub fn features_u8<'f>(
        &mut self,
        frame: impl Into<FrameView<'f>>,
        out: &mut [u8],
    ) -> Result<(), HlacError> {
        self.require_contour()?;
        self.prepare(frame)?;
        let s = self.config.size;
        self.hlac
            .binary_u8(GrayView::packed(&self.contour_img, s, s), out)
    }

    /// Features as compact `u16` counts (contour on only). Refused when a cell holds more
    /// than 65,535 pixels.
    pub fn features_u16<'f>(
        &mut self,
        frame: impl Into<FrameView<'f>>,
        out: &mut [u16],
    ) -> Result<(), HlacError> {
        self.require_contour()?;
        self.prepare(frame)?;
        let s = self.config.size;
        self.hlac
            .binary_u16(GrayView::packed(&self.contour_img, s, s), out)
    }

    fn require_contour(&self) -> Result<(), HlacError> {
        if self.config.thumbnail.is_some() {
            return Err(HlacError::InvalidConfig {
                field: "PipelineConfig.thumbnail",
                value: "Some".into(),
                reason: "integer output holds HLAC counts only: the thumbnail is not counts",
            });
        }
        if self.contour.is_none() {
            return Err(HlacError::InvalidConfig {
                field: "PipelineConfig.contour",
                value: "None".into(),
                reason: "integer output needs the binary contour stage",
            });
        }
        Ok(())
    }

    /// The reduced `size`×`size` grey image of the last frame.
    pub fn working_image(&self) -> GrayView<'_> {
        let s = self.config.size;
        GrayView::packed(&self.working, s, s)
    }

    /// The contour image of the last frame (0/1), if the contour stage is on.
    pub fn contour_image(&self) -> Option<GrayView<'_>> {
        let s = self.config.size;
        self.contour
            .as_ref()
            .map(|_| GrayView::packed(&self.contour_img, s, s))
    }

    /// The square region of the frame the last frame was reduced from.
    pub fn last_region(&self) -> Option<SquareRegion> {
        self.last_region
    }

    /// What localisation found in the last frame (`None` if off or nothing found).
    pub fn last_located(&self) -> Option<Located> {
        self.last_located
    }

    /// Where the segment stage placed the last frame's square (`None` if the stage is off
    /// or nothing was found).
    pub fn last_placement(&self) -> Option<Placement> {
        self.segment.as_ref().and_then(|s| s.last)
    }

    /// The segment stage's survey mask of the last frame, after the cut (1 object, 0
    /// background; survey pixels are [`Placement::block`] frame pixels wide).
    pub fn last_mask(&self) -> Option<GrayView<'_>> {
        self.segment.as_ref().map(|s| s.masker.mask())
    }

    /// The segment stage's mask statistics of the last frame.
    pub fn last_mask_stats(&self) -> Option<crate::mask::MaskStats> {
        self.segment.as_ref().map(|s| s.masker.stats())
    }
}

/// Convenience: builds a pipeline, runs it on one frame and returns the features. For many
/// frames, keep a [`FeaturePipeline`] instead (it reuses its buffers).
pub fn frame_features<'f>(
    frame: impl Into<FrameView<'f>>,
    config: &PipelineConfig,
) -> Result<Vec<f32>, HlacError> {
    let mut p = FeaturePipeline::new(*config)?;
    let mut out = vec![0.0; p.feature_len()];
    p.features(frame, &mut out)?;
    Ok(out)
}
