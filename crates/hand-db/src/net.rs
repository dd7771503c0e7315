//! The learnt network's training data and file: working images rendered from the hand model
//! (nothing else), the training, and a file that says which pipeline made its inputs.
//!
//! The network (`estimator::Net`) is trained once, apart from any database (`cargo xtask
//! learn`), and kept as a file; a database build embeds it after checking that the file's
//! pipeline is the build's own, since a network read another pipeline's working images
//! would answer nonsense.

use std::path::Path;

use estimator::{Net, NetConfig};
use hand_model::KeyPosture;
use hand_render::Frame;
use hlac::FeaturePipeline;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::sampling::{EntryRenderer, Sampling, entry_look, entry_pose, individual_shape};
use crate::{DbError, PipelineSpec};

/// The first bytes of a network file.
pub const NET_FILE_MAGIC: [u8; 8] = *b"CCHNET01";

/// What a network was trained on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetTraining {
    /// The pipeline whose working images it reads.
    pub pipeline: PipelineSpec,
    /// How the training poses, individuals and looks were drawn.
    pub sampling: Sampling,
    /// Training images.
    pub samples: usize,
    /// The seed of the training images (as a database seed: entries `0..samples`).
    pub data_seed: u64,
    /// The training settings (layer sizes, epochs, batch, step size, seed, augmentation).
    pub config: NetConfig,
    /// The key postures' names (their angles are in the file's header only through the
    /// training images).
    pub postures: Vec<String>,
}

/// A trained network with what it was trained on.
#[derive(Clone, Debug, PartialEq)]
pub struct NetFile {
    /// What it was trained on.
    pub training: NetTraining,
    /// The network.
    pub net: Net,
}

impl NetFile {
    /// The file image: magic, the JSON training record's length (u32 LE) and bytes, the
    /// network (`Net::to_bytes`), and a BLAKE3 checksum of everything before it.
    pub fn to_bytes(&self) -> Vec<u8> {
        // Encoding plain data cannot fail.
        let json = serde_json::to_vec(&self.training).unwrap_or_default();
        let mut out = Vec::new();
        out.extend_from_slice(&NET_FILE_MAGIC);
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(&json);
        out.extend_from_slice(&self.net.to_bytes());
        let sum = blake3::hash(&out);
        out.extend_from_slice(sum.as_bytes());
        out
    }

    /// Decodes [`NetFile::to_bytes`]; `origin` names it in errors.
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<Self, DbError> {
        let corrupt = |what: String| DbError::Corrupt {
            origin: origin.to_string(),
            what,
        };
        if bytes.len() < 8 || bytes[..8] != NET_FILE_MAGIC {
            return Err(corrupt("not a copycat network file (bad magic)".into()));
        }
        if bytes.len() < 12 + 32 {
            return Err(corrupt("truncated network file".into()));
        }
        let (body, sum) = bytes.split_at(bytes.len() - 32);
        if blake3::hash(body).as_bytes() != sum {
            return Err(corrupt("checksum mismatch (truncated or damaged)".into()));
        }
        let len = u32::from_le_bytes([body[8], body[9], body[10], body[11]]) as usize;
        let end = 12usize
            .checked_add(len)
            .filter(|&e| e <= body.len())
            .ok_or_else(|| corrupt(format!("training record length {len} runs past the end")))?;
        let training: NetTraining = serde_json::from_slice(&body[12..end])
            .map_err(|e| corrupt(format!("training record: {e}")))?;
        let net = Net::from_bytes(&body[end..]).map_err(|e| corrupt(e.to_string()))?;
        Ok(Self { training, net })
    }

    /// Whether the network reads the working images `pipeline` makes: the same working
    /// image side and placement (localiser or segment stage with the same settings); the
    /// HLAC grid and the thumbnail, which the network does not read, may differ.
    pub fn fits(&self, pipeline: &hlac::PipelineConfig) -> bool {
        let (a, b) = (&self.training.pipeline, PipelineSpec::from(*pipeline));
        a.size == b.size && a.localise == b.localise && a.segment == b.segment
    }

    /// Writes the file atomically.
    pub fn save(&self, path: &Path) -> Result<(), DbError> {
        copycat_base::write_atomic(path, &self.to_bytes()).map_err(|source| DbError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a network file.
    pub fn load(path: &Path) -> Result<Self, DbError> {
        let bytes = crate::read_bounded(path, MAX_NET_FILE)?;
        Self::from_bytes(&bytes, &path.display().to_string())
    }
}

/// The network committed with the project (`fixtures/net/hand.net`, made by `cargo xtask
/// learn`), built into the library as the default key postures are, so a build needs no
/// file beside the binary.
pub const DEFAULT_NET: &[u8] = include_bytes!("../../../fixtures/net/hand.net");

/// The built-in network ([`DEFAULT_NET`]), decoded and checked.
pub fn default_net() -> Result<NetFile, DbError> {
    NetFile::from_bytes(DEFAULT_NET, "the built-in network (fixtures/net/hand.net)")
}

/// Largest network file read, bytes (the default network is about 100 KB).
pub const MAX_NET_FILE: u64 = 64 << 20;

/// Renders `samples` training images as database entries `0..samples` of a build from
/// `seed` would be (its sampling, key postures and pipeline), keeping each image's working
/// image (`pipeline.size`² bytes; with `shading`, the hand's shading over it instead) and
/// 22 angles. In parallel; every image depends only on
/// its index, so the data is the same whatever the thread count.
pub fn net_samples(
    pipeline: &hlac::PipelineConfig,
    sampling: &Sampling,
    postures: &[KeyPosture],
    samples: usize,
    seed: u64,
    shading: bool,
) -> Result<(Vec<u8>, Vec<f32>), DbError> {
    sampling.validate(postures.len())?;
    if shading && pipeline.segment.is_none() {
        return Err(DbError::Config(
            "the hand's shading needs a pipeline with the segment stage".into(),
        ));
    }
    let side = pipeline.size;
    let shapes: Vec<_> = (0..sampling.individuals as u32)
        .map(|k| individual_shape(seed, k))
        .collect();
    let mut masks = vec![0u8; samples * side * side];
    let mut angles = vec![0f32; samples * crate::PAYLOAD_DIM];
    masks
        .par_chunks_mut(side * side)
        .zip(angles.par_chunks_mut(crate::PAYLOAD_DIM))
        .enumerate()
        .try_for_each_init(
            || -> Result<(EntryRenderer, Frame, FeaturePipeline), DbError> {
                Ok((EntryRenderer::default(), Frame::new(0, 0), {
                    let mut p = FeaturePipeline::new(*pipeline)?;
                    p.set_shading(shading);
                    p
                }))
            },
            |state, (i, (m, a))| -> Result<(), DbError> {
                let (renderer, frame, p) =
                    state.as_mut().map_err(|e| DbError::Config(e.to_string()))?;
                let (pose, individual, _) = entry_pose(seed, i as u64, sampling, postures, |k| {
                    shapes[k as usize].clone()
                })?;
                let look = entry_look(seed, i as u64, sampling);
                let view = renderer.render(&pose, &shapes[individual as usize], &look, frame)?;
                p.prepare(view)?;
                let w = match p.shading_image() {
                    Some(s) if shading => s,
                    _ => p.working_image(),
                };
                m.copy_from_slice(&w.data_packed());
                a.copy_from_slice(pose.angles());
                Ok(())
            },
        )?;
    Ok((masks, angles))
}

/// Renders the training images and trains the network.
pub fn train_net(
    pipeline: &hlac::PipelineConfig,
    sampling: &Sampling,
    postures: &[KeyPosture],
    samples: usize,
    data_seed: u64,
    config: &NetConfig,
) -> Result<NetFile, DbError> {
    if samples == 0 {
        return Err(DbError::Config(
            "the network needs at least one sample".into(),
        ));
    }
    if config.shape.input != pipeline.size {
        return Err(DbError::Config(format!(
            "the network reads {}-pixel images, the pipeline's working image is {}",
            config.shape.input, pipeline.size
        )));
    }
    let (masks, angles) = net_samples(
        pipeline,
        sampling,
        postures,
        samples,
        data_seed,
        config.shape.shading,
    )?;
    let net = Net::fit(&masks, &angles, config)?;
    Ok(NetFile {
        training: NetTraining {
            pipeline: (*pipeline).into(),
            sampling: sampling.clone(),
            samples,
            data_seed,
            config: config.clone(),
            postures: postures.iter().map(|p| p.name.clone()).collect(),
        },
        net,
    })
}
