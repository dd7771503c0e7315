//! The one function from a grey frame to the feature vector.

use crate::config::HlacConfig;
use crate::contour::{ContourConfig, ContourExtractor};
use crate::extractor::Hlac;
use crate::localise::{LocaliseConfig, Localiser, Located};
use crate::reduce::{ReduceScratch, SquareRegion, TurnedScratch, reduce_into, reduce_turned_into};
use crate::thumbnail::{Thumbnail, ThumbnailConfig};
use crate::{GrayView, HlacError};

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
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            size: 64,
            hlac: HlacConfig::default(),
            contour: Some(ContourConfig::default()),
            localise: None,
            thumbnail: None,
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
        })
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
    pub fn prepare(&mut self, frame: GrayView<'_>) -> Result<(), HlacError> {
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
        self.last_located = self.localiser.as_mut().and_then(|l| l.locate(frame));
        let region = self
            .last_located
            .map(|l| l.region)
            .unwrap_or_else(|| SquareRegion::paper(frame.width(), frame.height()));
        self.last_region = Some(region);
        match self.last_located.and_then(|l| l.turned) {
            Some(turned) => reduce_turned_into(
                frame,
                turned,
                self.config.size,
                &mut self.working,
                &mut self.turned,
            )?,
            None => reduce_into(
                frame,
                region,
                self.config.size,
                &mut self.working,
                &mut self.reduce,
            )?,
        }
        if let Some(c) = self.contour.as_mut() {
            let s = self.config.size;
            c.extract(GrayView::packed(&self.working, s, s), &mut self.contour_img)?;
        }
        Ok(())
    }

    /// THE function: features of a grey frame of any size into `out`
    /// (`feature_len()` values, cell-major, 25 per cell). The database builder and the live
    /// camera path both call this, so they cannot disagree on preprocessing.
    pub fn features(&mut self, frame: GrayView<'_>, out: &mut [f32]) -> Result<(), HlacError> {
        if out.len() != self.feature_len() {
            return Err(HlacError::OutputLength {
                expected: self.feature_len(),
                got: out.len(),
            });
        }
        self.prepare(frame)?;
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
    pub fn features_u8(&mut self, frame: GrayView<'_>, out: &mut [u8]) -> Result<(), HlacError> {
        self.require_contour()?;
        self.prepare(frame)?;
        let s = self.config.size;
        self.hlac
            .binary_u8(GrayView::packed(&self.contour_img, s, s), out)
    }

    /// Features as compact `u16` counts (contour on only). Refused when a cell holds more
    /// than 65,535 pixels.
    pub fn features_u16(&mut self, frame: GrayView<'_>, out: &mut [u16]) -> Result<(), HlacError> {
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
}

/// Convenience: builds a pipeline, runs it on one frame and returns the features. For many
/// frames, keep a [`FeaturePipeline`] instead (it reuses its buffers).
pub fn frame_features(frame: GrayView<'_>, config: &PipelineConfig) -> Result<Vec<f32>, HlacError> {
    let mut p = FeaturePipeline::new(*config)?;
    let mut out = vec![0.0; p.feature_len()];
    p.features(frame, &mut out)?;
    Ok(out)
}
