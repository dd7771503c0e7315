//! The pipeline configuration as stored in the file header. `hlac` knows nothing of files, so
//! this mirror gives it a stable, readable (JSON) form; every field is stored, and adding a
//! field to hlac's configuration breaks this file's build on purpose (the format must follow).

use hlac::{
    ContourConfig, HlacConfig, LocaliseConfig, MaskConfig, PalmConfig, PipelineConfig,
    SegmentConfig, ThumbnailConfig,
};
use serde::{Deserialize, Serialize};

/// [`PipelineConfig`] in storable form.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipelineSpec {
    /// Side of the square working image.
    pub size: usize,
    /// HLAC cells across.
    pub cols: usize,
    /// HLAC cells down.
    pub rows: usize,
    /// HLAC displacement.
    pub distance: usize,
    /// The paper's normalisation.
    pub normalise: bool,
    /// The contour stage.
    pub contour: Option<ContourSpec>,
    /// The localisation (position correction) stage.
    pub localise: Option<LocaliseSpec>,
    /// The silhouette thumbnail after the HLAC features (databases written before it existed
    /// had none).
    #[serde(default)]
    pub thumbnail: Option<ThumbnailSpec>,
    /// Placement by the object mask and the palm (databases written before it existed
    /// had none; left out of the header when off, so their headers read as before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segment: Option<SegmentSpec>,
}

/// [`SegmentConfig`] in storable form: hlac's mask and palm configurations, field by field.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegmentSpec {
    /// Survey image's longer side.
    pub survey_side: usize,
    /// Border band, fraction of the shorter survey side.
    pub border: f32,
    /// Share of border pixels the background model uses.
    pub trim: f32,
    /// Chromaticity spread floor.
    pub chroma_sigma: f32,
    /// Log-brightness spread floor.
    pub brightness_sigma: f32,
    /// Smallest distance threshold.
    pub min_score: f32,
    /// Largest distance threshold.
    pub max_score: f32,
    /// Exclude colours no skin has.
    pub skin_gate: bool,
    /// Largest hole filled, fraction of the object.
    pub max_hole: f32,
    /// Smallest object, fraction of the survey.
    pub min_object: f32,
    /// Wrist cut behind the palm centre, palm radii.
    pub cut: f32,
    /// Annulus where the limb meets the palm, palm radii.
    pub annulus: (f32, f32),
    /// Working square's side, palm radii.
    pub side: f32,
    /// Working square's offset ahead of the palm centre, palm radii.
    pub offset: f32,
    /// Shortest border run taken as a limb, palm radii.
    pub min_limb: f32,
}

impl From<SegmentConfig> for SegmentSpec {
    fn from(c: SegmentConfig) -> Self {
        let SegmentConfig {
            mask:
                MaskConfig {
                    survey_side,
                    border,
                    trim,
                    chroma_sigma,
                    brightness_sigma,
                    min_score,
                    max_score,
                    skin_gate,
                    max_hole,
                    min_object,
                },
            palm:
                PalmConfig {
                    cut,
                    annulus,
                    side,
                    offset,
                    min_limb,
                },
        } = c;
        Self {
            survey_side,
            border,
            trim,
            chroma_sigma,
            brightness_sigma,
            min_score,
            max_score,
            skin_gate,
            max_hole,
            min_object,
            cut,
            annulus,
            side,
            offset,
            min_limb,
        }
    }
}

impl From<SegmentSpec> for SegmentConfig {
    fn from(s: SegmentSpec) -> Self {
        SegmentConfig {
            mask: MaskConfig {
                survey_side: s.survey_side,
                border: s.border,
                trim: s.trim,
                chroma_sigma: s.chroma_sigma,
                brightness_sigma: s.brightness_sigma,
                min_score: s.min_score,
                max_score: s.max_score,
                skin_gate: s.skin_gate,
                max_hole: s.max_hole,
                min_object: s.min_object,
            },
            palm: PalmConfig {
                cut: s.cut,
                annulus: s.annulus,
                side: s.side,
                offset: s.offset,
                min_limb: s.min_limb,
            },
        }
    }
}

/// [`ThumbnailConfig`] in storable form.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThumbnailSpec {
    /// Blocks across and down.
    pub side: usize,
    /// Factor on coverage and shading.
    pub scale: f32,
}

/// [`ContourConfig`] in storable form.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContourSpec {
    /// Internal edges as well as the silhouette.
    pub internal_edges: bool,
    /// Internal-edge threshold ratio.
    pub edge_ratio: f32,
    /// Smallest object/background contrast.
    pub min_contrast: u8,
    /// Smallest object component kept, fraction of the largest.
    pub min_component: f32,
}

/// [`LocaliseConfig`] in storable form.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocaliseSpec {
    /// Free space around the object, fraction of its size.
    pub margin: f32,
    /// Cap on the extent along a border-touching axis.
    pub along_cap: f32,
    /// Smallest object/background contrast.
    pub min_contrast: u8,
    /// Smallest object component kept, fraction of the largest.
    pub min_component: f32,
    /// Undo the in-plane rotation (databases written before it existed did not: default off).
    #[serde(default)]
    pub derotate: bool,
    /// Largest rotation undone, degrees.
    #[serde(default = "default_max_rotation_deg")]
    pub max_rotation_deg: f32,
}

fn default_max_rotation_deg() -> f32 {
    LocaliseConfig::default().max_rotation_deg
}

impl From<PipelineConfig> for PipelineSpec {
    fn from(c: PipelineConfig) -> Self {
        let PipelineConfig {
            size,
            hlac:
                HlacConfig {
                    cols,
                    rows,
                    distance,
                    normalise,
                },
            contour,
            localise,
            thumbnail,
            segment,
        } = c;
        Self {
            size,
            cols,
            rows,
            distance,
            normalise,
            contour: contour.map(
                |ContourConfig {
                     internal_edges,
                     edge_ratio,
                     min_contrast,
                     min_component,
                 }| {
                    ContourSpec {
                        internal_edges,
                        edge_ratio,
                        min_contrast,
                        min_component,
                    }
                },
            ),
            localise: localise.map(
                |LocaliseConfig {
                     margin,
                     along_cap,
                     min_contrast,
                     min_component,
                     derotate,
                     max_rotation_deg,
                 }| {
                    LocaliseSpec {
                        margin,
                        along_cap,
                        min_contrast,
                        min_component,
                        derotate,
                        max_rotation_deg,
                    }
                },
            ),
            thumbnail: thumbnail
                .map(|ThumbnailConfig { side, scale }| ThumbnailSpec { side, scale }),
            segment: segment.map(SegmentSpec::from),
        }
    }
}

impl From<PipelineSpec> for PipelineConfig {
    fn from(s: PipelineSpec) -> Self {
        PipelineConfig {
            size: s.size,
            hlac: HlacConfig {
                cols: s.cols,
                rows: s.rows,
                distance: s.distance,
                normalise: s.normalise,
            },
            contour: s.contour.map(|c| ContourConfig {
                internal_edges: c.internal_edges,
                edge_ratio: c.edge_ratio,
                min_contrast: c.min_contrast,
                min_component: c.min_component,
            }),
            localise: s.localise.map(|l| LocaliseConfig {
                margin: l.margin,
                along_cap: l.along_cap,
                min_contrast: l.min_contrast,
                min_component: l.min_component,
                derotate: l.derotate,
                max_rotation_deg: l.max_rotation_deg,
            }),
            thumbnail: s.thumbnail.map(|t| ThumbnailConfig {
                side: t.side,
                scale: t.scale,
            }),
            segment: s.segment.map(SegmentConfig::from),
        }
    }
}
