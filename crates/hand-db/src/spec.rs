//! The pipeline configuration as stored in the file header. `hlac` knows nothing of files, so
//! this mirror gives it a stable, readable (JSON) form; every field is stored, and adding a
//! field to hlac's configuration breaks this file's build on purpose (the format must follow).

use hlac::{ContourConfig, HlacConfig, LocaliseConfig, PipelineConfig, ThumbnailConfig};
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
        }
    }
}
