#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod build;
mod format;
mod net;
mod sampling;
mod spec;

use std::path::{Path, PathBuf};

use std::sync::Arc;

use estimator::{Estimator, EstimatorError, ModelError, Models, Net, Projection, Regressor};
use hlac::{FeaturePipeline, HlacError, PipelineConfig};
use serde::{Deserialize, Serialize};
use som_index::{EntryId, Index};

pub use build::{
    BuildConfig, BuildReport, DEFAULT_BEAM, DEFAULT_BOTTOM_BEAM, DEFAULT_REDUCE, MAX_CHUNK,
    MAX_TOP_CLASSES, StageTimes, build, default_index, default_pipeline, layer_fanouts_for,
    peak_rss_kib,
};
pub use format::{FORMAT_VERSION, MAGIC, OLDEST_READABLE_VERSION};
pub use net::{
    DEFAULT_NET, MAX_NET_FILE, NET_FILE_MAGIC, NetFile, NetTraining, default_net, net_samples,
    train_net,
};
pub use sampling::{
    EntryLook, EntryRenderer, MAX_INDIVIDUALS, MAX_JITTER_DEG, NET_WIDE_TURNS, Sampling,
    entry_look, entry_pose, individual_shape, mix_seed,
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
    /// Fitting a per-frame model (the projection or the angle regressor) failed.
    #[error("{0}")]
    Model(#[from] ModelError),
    /// The database's parts do not make an estimator.
    #[error("{0}")]
    Estimator(#[from] EstimatorError),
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
    /// What the embedded network was trained on, if the file has one (left out otherwise,
    /// so files without one read as before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub net: Option<NetTraining>,
}

impl DbHeader {
    /// The key postures the entries interpolate, as hand poses (what a held-out sequence
    /// of the same postures is drawn from).
    pub fn key_postures(&self) -> Result<Vec<hand_model::KeyPosture>, hand_model::PoseError> {
        self.postures
            .iter()
            .map(|(name, a)| {
                Ok(hand_model::KeyPosture {
                    name: name.clone(),
                    pose: hand_model::HandPose::from_slice(a)?,
                })
            })
            .collect()
    }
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
    individuals: Vec<u32>,
    /// The index and the per-frame models, as the estimator takes them.
    models: Models,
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
            models: Models {
                index: Arc::new(index),
                pipeline: header.pipeline.into(),
                projection: projection.map(Arc::new),
                regressor: None,
                net: None,
            },
            header,
            individuals,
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
        self.models.regressor = Some(Arc::new(regressor));
        Ok(self)
    }

    /// Attaches the learnt network, checking that it reads this pipeline's working images
    /// and gives the 22 angles, and that the header records its training.
    pub fn with_net(mut self, net: Net) -> Result<Self, DbError> {
        let size = self.header.pipeline.size;
        if net.shape().input != size || net.outputs() != self.header.payload_dim {
            return Err(DbError::Corrupt {
                origin: "database".into(),
                what: format!(
                    "the network reads {}-pixel images and gives {} values; the pipeline's \
                     working image is {size} pixels and the index holds {} angles",
                    net.shape().input,
                    net.outputs(),
                    self.header.payload_dim
                ),
            });
        }
        if self.header.net.is_none() {
            return Err(DbError::Corrupt {
                origin: "database".into(),
                what: "the file has a network but its header does not say how it was trained"
                    .into(),
            });
        }
        self.models.net = Some(Arc::new(net));
        Ok(self)
    }

    /// The learnt network, if the file has one (files before format version 4 do not).
    pub fn net(&self) -> Option<&Net> {
        self.models.net.as_deref()
    }

    /// The learnt direct estimate of the angles from the index's features, if the file has
    /// one (files before format version 3 do not).
    pub fn regressor(&self) -> Option<&Regressor> {
        self.models.regressor.as_deref()
    }

    /// The header.
    pub fn header(&self) -> &DbHeader {
        &self.header
    }

    /// The search index (features, payloads = 22 angles, classes).
    pub fn index(&self) -> &Index {
        &self.models.index
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.models.index.len()
    }

    /// True for a database without entries.
    pub fn is_empty(&self) -> bool {
        self.models.index.len() == 0
    }

    /// The individual id of every entry.
    pub fn individuals(&self) -> &[u32] {
        &self.individuals
    }

    /// The 22 joint angles of an entry.
    pub fn angles(&self, entry: EntryId) -> &[f32] {
        self.models.index.payload(entry)
    }

    /// The pipeline configuration the database was built with.
    pub fn pipeline_config(&self) -> PipelineConfig {
        self.header.pipeline.into()
    }

    /// The per-frame path for this database's frames: hlac's pipeline configured exactly as
    /// the database's, its projection and regressor, and a tracker over its index, so camera
    /// frames and database entries cannot disagree on preprocessing.
    pub fn estimator(&self, tracker: tracker::TrackerConfig) -> Result<Estimator, DbError> {
        Ok(Estimator::new(self.models.clone(), tracker)?)
    }

    /// The index and the per-frame models, as [`Estimator::new`] takes them.
    pub fn models(&self) -> &Models {
        &self.models
    }

    /// The learnt reduction from the pipeline's features to the index's, if any.
    pub fn projection(&self) -> Option<&Projection> {
        self.models.projection.as_deref()
    }

    /// Writes the database to `path` atomically (temporary file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), DbError> {
        let header = serde_json::to_vec(&self.header).map_err(|e| DbError::Corrupt {
            origin: path.display().to_string(),
            what: format!("cannot encode header: {e}"),
        })?;
        let index = self.models.index.to_bytes();
        let projection = self.projection_bytes();
        let regressor = self.regressor_bytes();
        let net = self.net_bytes();
        format::write_atomic(path, |w| {
            format::encode_to(
                w,
                &header,
                &index,
                &projection,
                &regressor,
                &net,
                &self.individuals,
            )
        })
    }

    /// The whole file image in memory.
    pub fn to_bytes(&self) -> Vec<u8> {
        // Encoding the header cannot fail: it holds only plain data.
        let header = serde_json::to_vec(&self.header).unwrap_or_default();
        let index = self.models.index.to_bytes();
        let mut out = Vec::new();
        // Writing into a Vec cannot fail.
        let projection = self.projection_bytes();
        let regressor = self.regressor_bytes();
        let net = self.net_bytes();
        let _ = format::encode_to(
            &mut out,
            &header,
            &index,
            &projection,
            &regressor,
            &net,
            &self.individuals,
        );
        out
    }

    fn net_bytes(&self) -> Vec<u8> {
        self.models
            .net
            .as_ref()
            .map(|n| n.to_bytes())
            .unwrap_or_default()
    }

    fn regressor_bytes(&self) -> Vec<u8> {
        self.models
            .regressor
            .as_ref()
            .map(|r| r.to_bytes())
            .unwrap_or_default()
    }

    fn projection_bytes(&self) -> Vec<u8> {
        self.models
            .projection
            .as_ref()
            .map(|p| p.to_bytes())
            .unwrap_or_default()
    }

    /// Reads a database file, checking magic, version, checksum and consistency.
    /// The file must be a regular file of at most [`MAX_DATABASE_FILE`]
    /// bytes that starts with the magic; both are checked before it is read whole.
    pub fn load(path: &Path) -> Result<Self, DbError> {
        use std::io::Read;
        let io = |source| DbError::Io {
            path: path.to_path_buf(),
            source,
        };
        let (file, len) = copycat_base::open_bounded(path, MAX_DATABASE_FILE).map_err(io)?;
        let mut bytes = Vec::new();
        let mut file = file.take(len);
        (&mut file)
            .take(MAGIC.len() as u64)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes[..] != MAGIC {
            return Err(DbError::NotADatabase {
                origin: path.display().to_string(),
            });
        }
        bytes.reserve_exact(usize::try_from(len).unwrap_or(0));
        file.read_to_end(&mut bytes).map_err(io)?;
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
        let net = if s.net.is_empty() {
            None
        } else {
            Some(Net::from_bytes(s.net).map_err(|e| corrupt(e.to_string()))?)
        };
        let db = Self::new(header, index, individuals, projection);
        let db = match regressor {
            Some(r) => db.and_then(|d| d.with_regressor(r)),
            None => db,
        };
        let db = match net {
            Some(n) => db.and_then(|d| d.with_net(n)),
            None => db,
        };
        // Every error names the file, once (docs/database.md): a bad setting in a header
        // that passed its checksum is the file's fault, like any other damage.
        db.map_err(|e| match e {
            DbError::Corrupt { what, .. } => corrupt(what),
            e @ (DbError::Io { .. } | DbError::NotADatabase { .. } | DbError::Version { .. }) => e,
            other => corrupt(other.to_string()),
        })
    }
}

/// Largest database file read, bytes (a million entries take about 300 MB).
pub const MAX_DATABASE_FILE: u64 = 16 << 30;

/// Reads a regular file of at most `max` bytes whole; a special file (a FIFO, a device) or a
/// larger file is an error before anything is read.
pub(crate) fn read_bounded(path: &Path, max: u64) -> Result<Vec<u8>, DbError> {
    let io = |source| DbError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(DbError::Corrupt {
            origin: path.display().to_string(),
            what: "not a regular file".into(),
        });
    }
    if meta.len() > max {
        return Err(DbError::Corrupt {
            origin: path.display().to_string(),
            what: format!(
                "{} bytes, more than the {max} a file of this kind may have",
                meta.len()
            ),
        });
    }
    std::fs::read(path).map_err(io)
}
