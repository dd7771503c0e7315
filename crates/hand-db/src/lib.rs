#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod build;
mod format;
mod projection;
mod regressor;
mod sampling;
mod spec;

use std::path::{Path, PathBuf};

use std::sync::Arc;

use hlac::{FeaturePipeline, GrayView, HlacError, PipelineConfig};
use serde::{Deserialize, Serialize};
use som_index::{EntryId, Index};

pub use build::{
    BuildConfig, BuildReport, DEFAULT_BEAM, DEFAULT_BOTTOM_BEAM, DEFAULT_REDUCE, MAX_CHUNK,
    MAX_TOP_CLASSES, StageTimes, build, default_index, default_pipeline, layer_fanouts_for,
    peak_rss_kib,
};
pub use format::{FORMAT_VERSION, MAGIC, OLDEST_READABLE_VERSION};
pub use projection::{FIT_ROWS, MAX_COORDINATE, Projection};
pub use regressor::{
    REGRESSOR_FIT_ROWS, Regressor, RegressorConfig, RegressorParts, RegressorScratch,
};
pub use sampling::{
    MAX_INDIVIDUALS, MAX_JITTER_DEG, Sampling, entry_look, entry_pose, individual_shape, mix_seed,
};
pub use spec::{ContourSpec, LocaliseSpec, PipelineSpec};
/// The default [`BuildConfig::sample`]: up to this many entries the index is self-organised
/// all together; beyond, from a sample (`som_index::Index::build_sampled`).
pub const DEFAULT_INDEX_SAMPLE: usize = som_index::DEFAULT_SAMPLE;

/// Number of payload values per entry: the 22 joint angles.
pub const PAYLOAD_DIM: usize = hand_model::JOINT_COUNT;

/// Errors of building, saving and loading a database.
#[derive(Debug, thiserror::Error)]
pub enum DbError {
    /// A build option is invalid.
    #[error("invalid database configuration: {0}")]
    Config(String),
    /// A generated pose was rejected by the hand model.
    #[error("entry {index}: invalid pose: {message}")]
    Pose {
        /// The entry.
        index: u64,
        /// Why.
        message: String,
    },
    /// The feature pipeline failed.
    #[error("features: {0}")]
    Features(#[from] HlacError),
    /// The index could not be built or decoded.
    #[error("index: {0}")]
    Index(#[from] som_index::IndexError),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The bytes do not start with the database magic.
    #[error("{origin}: not a copycat hand database (bad magic)")]
    NotADatabase {
        /// The file (or "bytes").
        origin: String,
    },
    /// The file was written by an incompatible format version.
    #[error(
        "{origin}: database format version {found}, this build reads versions 1 to {supported}"
    )]
    Version {
        /// The file.
        origin: String,
        /// The version in the file.
        found: u32,
        /// The version this build reads.
        supported: u32,
    },
    /// The file is damaged or truncated.
    #[error("{origin}: corrupt database: {what}")]
    Corrupt {
        /// The file.
        origin: String,
        /// What is wrong.
        what: String,
    },
}

/// The database file's header: everything needed to reproduce it and to treat camera frames
/// exactly as the database's images were treated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DbHeader {
    /// The file format version.
    pub format_version: u32,
    /// Number of entries.
    pub entries: usize,
    /// Features per entry.
    pub feature_dim: usize,
    /// Payload values per entry (22 joint angles).
    pub payload_dim: usize,
    /// The build seed.
    pub seed: u64,
    /// The frame-to-features pipeline used for every database image; the tracker must use the
    /// same on camera frames.
    pub pipeline: PipelineSpec,
    /// How poses and individuals were drawn.
    pub sampling: Sampling,
    /// The key postures the entries interpolate (name, 22 angles).
    pub postures: Vec<(String, Vec<f32>)>,
    /// The software that wrote the file.
    pub builder: String,
    /// The learnt reduction between the pipeline's features and the index, if any
    /// (absent in files written before it existed: features indexed as computed).
    #[serde(default)]
    pub projection: Option<ProjectionSpec>,
}

/// What the header records of a database's feature projection (the map itself is a section
/// of the file).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProjectionSpec {
    /// Features the pipeline computes.
    pub from: usize,
    /// Coordinates the index holds (`DbHeader::feature_dim`).
    pub to: usize,
    /// Entries the principal components were fitted on (the first ones).
    pub fit_rows: usize,
    /// Coordinates that are the regressed joint angles (the last ones; 0 = all are
    /// principal components).
    #[serde(default)]
    pub regressed: usize,
}

/// A loaded (or freshly built) database: header, index and each entry's individual.
#[derive(Debug)]
pub struct Database {
    header: DbHeader,
    index: Index,
    individuals: Vec<u32>,
    projection: Option<Arc<Projection>>,
    regressor: Option<Arc<Regressor>>,
}

impl Database {
    /// Assembles a database, checking that the parts agree (`projection`: the map from the
    /// pipeline's features to the index's, if the index holds reduced features).
    pub fn new(
        header: DbHeader,
        index: Index,
        individuals: Vec<u32>,
        projection: Option<Projection>,
    ) -> Result<Self, DbError> {
        let origin = "database";
        let mismatch = |what: String| DbError::Corrupt {
            origin: origin.into(),
            what,
        };
        if index.len() != header.entries || individuals.len() != header.entries {
            return Err(mismatch(format!(
                "header says {} entries, index has {}, individual ids {}",
                header.entries,
                index.len(),
                individuals.len()
            )));
        }
        if index.feature_dim() != header.feature_dim || index.payload_dim() != header.payload_dim {
            return Err(mismatch(format!(
                "header dims {}x{}, index dims {}x{}",
                header.feature_dim,
                header.payload_dim,
                index.feature_dim(),
                index.payload_dim()
            )));
        }
        if header.payload_dim != PAYLOAD_DIM {
            return Err(mismatch(format!(
                "entries hold {} angles; a hand database holds {PAYLOAD_DIM}",
                header.payload_dim
            )));
        }
        if let Some(bad) = individuals
            .iter()
            .position(|&i| i as usize >= header.sampling.individuals)
        {
            return Err(mismatch(format!(
                "entry {bad} belongs to individual {}, but the header draws {} individuals",
                individuals[bad], header.sampling.individuals
            )));
        }
        if let Some(h) = header.projection.filter(|h| h.regressed > h.to) {
            return Err(mismatch(format!(
                "the header records {} regressed angles among {} coordinates",
                h.regressed, h.to
            )));
        }
        let computed = FeaturePipeline::new(header.pipeline.into())?.feature_len();
        let spec = projection.as_ref().map(|p| (p.dim_in(), p.dim_out()));
        match (spec, header.projection) {
            (None, None) if computed != header.feature_dim => {
                return Err(mismatch(format!(
                    "the stored pipeline makes {computed} features, the header says {}",
                    header.feature_dim
                )));
            }
            (None, None) => {}
            (Some((from, to)), Some(h))
                if from == computed && to == header.feature_dim && h.from == from && h.to == to => {
            }
            (Some((from, to)), h) => {
                return Err(mismatch(format!(
                    "the projection maps {from} → {to} features; the pipeline makes {computed}, \
                     the index holds {}, the header records {h:?}",
                    header.feature_dim
                )));
            }
            (None, Some(h)) => {
                return Err(mismatch(format!(
                    "the header records a projection {} → {} but the file has none",
                    h.from, h.to
                )));
            }
        }
        Ok(Self {
            header,
            index,
            individuals,
            projection: projection.map(Arc::new),
            regressor: None,
        })
    }

    /// Attaches the learnt angle regressor, checking that it reads the index's features and
    /// writes its payload.
    pub fn with_regressor(mut self, regressor: Regressor) -> Result<Self, DbError> {
        if regressor.dim_in() != self.header.feature_dim
            || regressor.dim_out() != self.header.payload_dim
        {
            return Err(DbError::Corrupt {
                origin: "database".into(),
                what: format!(
                    "the regressor maps {} → {} values; the index holds {} features and {} angles",
                    regressor.dim_in(),
                    regressor.dim_out(),
                    self.header.feature_dim,
                    self.header.payload_dim
                ),
            });
        }
        self.regressor = Some(Arc::new(regressor));
        Ok(self)
    }

    /// The learnt direct estimate of the angles from the index's features, if the file has
    /// one (files before format version 3 do not).
    pub fn regressor(&self) -> Option<&Regressor> {
        self.regressor.as_deref()
    }

    /// The header.
    pub fn header(&self) -> &DbHeader {
        &self.header
    }

    /// The search index (features, payloads = 22 angles, classes).
    pub fn index(&self) -> &Index {
        &self.index
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// True for a database without entries.
    pub fn is_empty(&self) -> bool {
        self.index.len() == 0
    }

    /// The individual id of every entry.
    pub fn individuals(&self) -> &[u32] {
        &self.individuals
    }

    /// The 22 joint angles of an entry.
    pub fn angles(&self, entry: EntryId) -> &[f32] {
        self.index.payload(entry)
    }

    /// The pipeline configuration the database was built with.
    pub fn pipeline_config(&self) -> PipelineConfig {
        self.header.pipeline.into()
    }

    /// The frame-to-query function for this database: hlac's pipeline configured exactly as
    /// the database's, then its projection (if any), so camera frames and database entries
    /// cannot disagree on preprocessing.
    pub fn feature_pipeline(&self) -> Result<FramePipeline, DbError> {
        let mut p = FramePipeline::new(
            FeaturePipeline::new(self.header.pipeline.into())?,
            self.projection.clone(),
        )?;
        p.regressor = self.regressor.clone();
        Ok(p)
    }

    /// The learnt reduction from the pipeline's features to the index's, if any.
    pub fn projection(&self) -> Option<&Projection> {
        self.projection.as_deref()
    }

    /// Writes the database to `path` atomically (temporary file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), DbError> {
        let header = serde_json::to_vec(&self.header).map_err(|e| DbError::Corrupt {
            origin: path.display().to_string(),
            what: format!("cannot encode header: {e}"),
        })?;
        let index = self.index.to_bytes();
        let projection = self.projection_bytes();
        let regressor = self.regressor_bytes();
        format::write_atomic(path, |w| {
            format::encode_to(
                w,
                &header,
                &index,
                &projection,
                &regressor,
                &self.individuals,
            )
        })
    }

    /// The whole file image in memory.
    pub fn to_bytes(&self) -> Vec<u8> {
        // Encoding the header cannot fail: it holds only plain data.
        let header = serde_json::to_vec(&self.header).unwrap_or_default();
        let index = self.index.to_bytes();
        let mut out = Vec::new();
        // Writing into a Vec cannot fail.
        let projection = self.projection_bytes();
        let regressor = self.regressor_bytes();
        let _ = format::encode_to(
            &mut out,
            &header,
            &index,
            &projection,
            &regressor,
            &self.individuals,
        );
        out
    }

    fn regressor_bytes(&self) -> Vec<u8> {
        self.regressor
            .as_ref()
            .map(|r| r.to_bytes())
            .unwrap_or_default()
    }

    fn projection_bytes(&self) -> Vec<u8> {
        self.projection
            .as_ref()
            .map(|p| p.to_bytes())
            .unwrap_or_default()
    }

    /// Reads a database file, checking magic, version, checksum and consistency.
    pub fn load(path: &Path) -> Result<Self, DbError> {
        let bytes = std::fs::read(path).map_err(|source| DbError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes_named(&bytes, &path.display().to_string())
    }

    /// Decodes a file image.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, DbError> {
        Self::from_bytes_named(bytes, "bytes")
    }

    fn from_bytes_named(bytes: &[u8], origin: &str) -> Result<Self, DbError> {
        let s = format::decode(bytes, origin)?;
        let corrupt = |what: String| DbError::Corrupt {
            origin: origin.to_string(),
            what,
        };
        let header: DbHeader =
            serde_json::from_slice(s.header).map_err(|e| corrupt(format!("header: {e}")))?;
        if !(OLDEST_READABLE_VERSION..=FORMAT_VERSION).contains(&header.format_version) {
            return Err(DbError::Version {
                origin: origin.to_string(),
                found: header.format_version,
                supported: FORMAT_VERSION,
            });
        }
        let index = Index::from_bytes(s.index).map_err(|e| corrupt(format!("index: {e}")))?;
        let projection = if s.projection.is_empty() {
            None
        } else {
            Some(Projection::from_bytes(s.projection).map_err(|e| corrupt(e.to_string()))?)
        };
        let individuals = s
            .individuals
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let regressor = if s.regressor.is_empty() {
            None
        } else {
            Some(Regressor::from_bytes(s.regressor).map_err(|e| corrupt(e.to_string()))?)
        };
        let db = Self::new(header, index, individuals, projection);
        let db = match regressor {
            Some(r) => db.and_then(|d| d.with_regressor(r)),
            None => db,
        };
        db.map_err(|e| match e {
            DbError::Corrupt { what, .. } => corrupt(what),
            other => other,
        })
    }
}

/// Frame → query features for one database: hlac's pipeline, then the database's projection.
/// Holds its buffers, so a frame allocates nothing.
#[derive(Debug)]
pub struct FramePipeline {
    pipeline: FeaturePipeline,
    projection: Option<Arc<Projection>>,
    regressor: Option<Arc<Regressor>>,
    raw: Vec<f32>,
    direct: Vec<f32>,
    direct_scratch: RegressorScratch,
}

impl FramePipeline {
    /// Wraps `pipeline`, checking that `projection` (if any) takes its features.
    pub fn new(
        pipeline: FeaturePipeline,
        projection: Option<Arc<Projection>>,
    ) -> Result<Self, DbError> {
        let n = pipeline.feature_len();
        if let Some(p) = &projection
            && p.dim_in() != n
        {
            return Err(DbError::Config(format!(
                "the projection takes {} features, the pipeline makes {n}",
                p.dim_in()
            )));
        }
        let raw = if projection.is_some() {
            vec![0.0; n]
        } else {
            Vec::new()
        };
        Ok(Self {
            pipeline,
            projection,
            regressor: None,
            raw,
            direct: Vec::new(),
            direct_scratch: RegressorScratch::default(),
        })
    }

    /// Query features of a grey frame of any size into `out` (`feature_len()` values): the
    /// values the index holds for its entries.
    pub fn features(&mut self, frame: GrayView<'_>, out: &mut [f32]) -> Result<(), HlacError> {
        match &self.projection {
            None => self.pipeline.features(frame, out),
            Some(p) => {
                if out.len() != p.dim_out() {
                    return Err(HlacError::OutputLength {
                        expected: p.dim_out(),
                        got: out.len(),
                    });
                }
                self.pipeline.features(frame, &mut self.raw)?;
                // Lengths are checked above and the pipeline never yields NaN.
                p.project_into(&self.raw, out);
                Ok(())
            }
        }
    }

    /// Number of query features (the index's dimension).
    pub fn feature_len(&self) -> usize {
        self.projection
            .as_ref()
            .map_or(self.pipeline.feature_len(), |p| p.dim_out())
    }

    /// The projection applied after hlac, if any.
    pub fn projection(&self) -> Option<&Projection> {
        self.projection.as_deref()
    }

    /// The database's learnt direct estimate of the angles from these query features, if it
    /// has one ([`Regressor::predict`]).
    pub fn regressor(&self) -> Option<&Regressor> {
        self.regressor.as_deref()
    }

    /// The regressor's estimate of the angles from `features` (this pipeline's output for
    /// one frame), or `None` when the database has no regressor. The buffer is reused: no
    /// allocation after the first frame.
    pub fn direct_estimate(&mut self, features: &[f32]) -> Result<Option<&[f32]>, DbError> {
        let Some(r) = &self.regressor else {
            return Ok(None);
        };
        self.direct.resize(r.dim_out(), 0.0);
        r.predict_into(features, &mut self.direct, &mut self.direct_scratch)?;
        Ok(Some(&self.direct))
    }

    /// hlac's pipeline (its configuration, working and contour images).
    pub fn hlac(&self) -> &FeaturePipeline {
        &self.pipeline
    }
}
