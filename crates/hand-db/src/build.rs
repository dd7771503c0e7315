//! The builder: key postures → interpolation → individuals → render → features → index.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use hand_model::KeyPosture;
use hand_render::Frame;
use hlac::{FeaturePipeline, PipelineConfig};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use som_index::{FeatureRows, Index, IndexConfig, SampledBuildReport};

use crate::sampling::{EntryRenderer, Sampling, entry_look, entry_pose, individual_shape};
use crate::{Database, DbError, DbHeader, FORMAT_VERSION, PAYLOAD_DIM, ProjectionSpec};
use estimator::{FIT_ROWS, Projection, Regressor, RegressorConfig};

/// What to build.
#[derive(Clone, Debug)]
pub struct BuildConfig {
    /// Number of entries (the paper: 15,000).
    pub entries: usize,
    /// Seed: the same seed gives a byte-identical file whatever the thread count.
    pub seed: u64,
    /// How poses and individuals are drawn.
    pub sampling: Sampling,
    /// The frame-to-features pipeline (position correction on by default).
    pub pipeline: PipelineConfig,
    /// The index (self-organised classes) configuration (default [`default_index`]).
    pub index: IndexConfig,
    /// Entries the index's SOM is trained on: up to this many entries are self-organised all
    /// together (the paper's build); beyond, a seeded sample of this size is, the other
    /// entries are assigned to its classes and the index is re-organised
    /// (`som_index::Index::build_sampled`). Default `som_index::DEFAULT_SAMPLE` (20,000).
    pub sample: usize,
    /// The key postures.
    pub postures: Vec<KeyPosture>,
    /// Entries rendered per parallel chunk (bounds the memory of in-flight images).
    pub chunk: usize,
    /// Draw a progress bar on stderr.
    pub progress: bool,
    /// Coordinates the features are reduced to before indexing ([`Projection`], principal
    /// components fitted on the first [`FIT_ROWS`] entries); 0 indexes the pipeline's
    /// features as they are (the paper). Default [`DEFAULT_REDUCE`].
    pub reduce: usize,
    /// Make [`PAYLOAD_DIM`] of the `reduce` coordinates the ridge regression of the joint
    /// angles on the features ([`Projection::fit_supervised`]); the rest stay principal
    /// components. Default true.
    pub supervised: bool,
    /// Give the index as many upper layers as the number of entries needs
    /// ([`layer_fanouts_for`], replacing `index`'s fan-outs); false keeps `index`'s as they
    /// are. Default true: the paper's layers up to ≈ 30,000 entries, more beyond.
    pub scale_layers: bool,
    /// Fit a direct estimate of the angles from the index's features ([`Regressor`], on the
    /// first [`RegressorConfig::fit_rows`] entries) and store it in the file; the tracker averages
    /// it with its nearest neighbours' blend. `None` for none. Default on.
    pub regressor: Option<RegressorConfig>,
    /// A trained network to embed (`cargo xtask learn` makes one); its pipeline must be the
    /// build's own.
    pub net: Option<crate::NetFile>,
}

/// Most classes the index's top layer should hold: the coarse-to-fine search compares every
/// frame with all of them (≈ 30 for the paper's 15,000 entries).
pub const MAX_TOP_CLASSES: usize = 64;

/// Fan-outs of the index's upper layers (top first) for `entries` entries in bottom classes of
/// about `class_size`: the paper's `[5, 10]`, with layers of fan-out 10 added under the top
/// while the top layer would hold more than [`MAX_TOP_CLASSES`]. So the search's first step
/// stays small as the database grows: 1,000,000 entries get `[5, 10, 10, 10]` (≈ 20 top
/// classes instead of ≈ 2,000).
pub fn layer_fanouts_for(entries: usize, class_size: usize) -> Vec<usize> {
    let mut fanouts = vec![5, 10];
    let top = |f: &[usize]| entries / f.iter().fold(class_size.max(1), |a, &b| a * b);
    while top(&fanouts) > MAX_TOP_CLASSES {
        fanouts.insert(1, 10);
    }
    fanouts
}

/// Classes kept per upper layer by the database's coarse-to-fine search (som-index's
/// default is 4). With 128-coordinate rows a wider search is cheap: on the default
/// evaluation, beams of 4/2, 6/3, 10/5 and 8/6 (upper/bottom) made the tracker agree with
/// exhaustive search on 80.8, 89.3, 95.5 and 96.3 % of frames, at a search median of
/// ≈ 7.5 → 12 µs (docs/accuracy.md).
pub const DEFAULT_BEAM: usize = 8;

/// Bottom classes the database's coarse-to-fine search scans with their neighbours
/// (som-index's default is 2).
pub const DEFAULT_BOTTOM_BEAM: usize = 6;

/// The database's index configuration: som-index's defaults (the paper's classes and
/// layers) with the wider search of [`DEFAULT_BEAM`] / [`DEFAULT_BOTTOM_BEAM`].
pub fn default_index() -> IndexConfig {
    IndexConfig::builder()
        .beam(DEFAULT_BEAM)
        .bottom_beam(DEFAULT_BOTTOM_BEAM)
        .check()
        .unwrap_or_default()
}

/// [`BuildConfig::reduce`]'s default: 128 coordinates (one byte each) for the 1,600 HLAC
/// features; the nearest neighbours are the same within the evaluation's noise and every
/// search reads 12× less memory (docs/accuracy.md).
pub const DEFAULT_REDUCE: usize = 128;

impl BuildConfig {
    /// The defaults: 15,000 entries, seed 1, the default key postures, the default pipeline
    /// with position correction, the paper's index.
    pub fn new(postures: Vec<KeyPosture>) -> Self {
        Self {
            entries: 15_000,
            seed: 1,
            sampling: Sampling::default(),
            pipeline: default_pipeline(),
            index: default_index(),
            sample: som_index::DEFAULT_SAMPLE,
            postures,
            chunk: 4096,
            progress: false,
            reduce: DEFAULT_REDUCE,
            supervised: true,
            scale_layers: true,
            regressor: Some(RegressorConfig::default()),
            net: None,
        }
    }
}

/// The pipeline the database uses by default: hlac's paper defaults placed by the object
/// mask and the palm (colour where the frame has colour; the forearm cut at the wrist; the
/// palm's size and orientation, not the bounding box's), with the silhouette's contour only
/// (no internal edges: they follow the shading, which changes with the light and the skin;
/// docs/accuracy.md).
///
/// The silhouette thumbnail ([`hlac::ThumbnailConfig`]: coverage and shading on 16×16
/// blocks, 512 values) follows the 1,600 HLAC counts. The counts see where the outline runs;
/// the thumbnail sees how much of each block the hand covers and the pattern of its shading,
/// which is where a finger folded over the palm shows.
pub fn default_pipeline() -> PipelineConfig {
    let mut p = PipelineConfig::segmented();
    if let Some(c) = p.contour.as_mut() {
        c.internal_edges = false;
    }
    p.thumbnail = Some(hlac::ThumbnailConfig::default());
    p
}

/// Time spent in each stage. Render and features are summed over worker threads (CPU time);
/// `parallel_wall` is the wall time of the section running them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimes {
    /// Pose sampling (CPU, summed over threads).
    pub poses: Duration,
    /// Rendering (CPU, summed over threads).
    pub render: Duration,
    /// Features: localisation, downscale, contour, HLAC (CPU, summed over threads).
    pub features: Duration,
    /// Wall time of the parallel poses+render+features section.
    pub parallel_wall: Duration,
    /// Fitting the feature projection (inside the parallel section's wall time).
    pub projection_fit: Duration,
    /// Building the index (self-organisation, layers, neighbours).
    pub index: Duration,
    /// Fitting the angle regressor (after the index).
    #[serde(default)]
    pub regressor_fit: Duration,
    /// The index build's own stages (sample SOM, assignment, re-organisation).
    pub index_stages: SampledBuildReport,
}

/// What a build cost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BuildReport {
    /// Entries built.
    pub entries: usize,
    /// Worker threads used.
    pub threads: usize,
    /// Wall time of the whole build (excluding writing the file).
    pub wall: Duration,
    /// Per-stage times.
    pub stages: StageTimes,
    /// Peak resident memory of the process (VmHWM), KiB, where /proc is available.
    pub peak_rss_kib: Option<u64>,
}

/// The peak resident set size of this process (VmHWM of /proc/self/status), in KiB.
pub fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

struct Worker {
    renderer: EntryRenderer,
    frame: Frame,
    pipeline: FeaturePipeline,
}

/// `n` zeros, or an error naming `what` if the memory cannot be had (instead of an abort).
fn zeroed<T: Copy + Default>(n: usize, what: &str) -> Result<Vec<T>, DbError> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        DbError::Config(format!(
            "cannot allocate {n} values for {what}: not enough memory for this many entries"
        ))
    })?;
    v.resize(n, T::default());
    Ok(v)
}

/// Largest [`BuildConfig::chunk`]: a chunk's f32 features are held at once (≈ 8 KiB per
/// entry), so larger chunks only cost memory.
pub const MAX_CHUNK: usize = 1 << 20;

/// Builds a database in memory.
pub fn build(config: &BuildConfig) -> Result<(Database, BuildReport), DbError> {
    let start = Instant::now();
    if config.entries == 0 {
        return Err(DbError::Config("entries must be at least 1".into()));
    }
    if let Some(n) = &config.net {
        if !n.fits(&config.pipeline) {
            return Err(DbError::Config(
                "the network was trained on another pipeline's working images than this \
                 build's (retrain it with `cargo xtask learn`)"
                    .into(),
            ));
        }
    }
    if u32::try_from(config.entries).is_err() {
        return Err(DbError::Config(format!(
            "{} entries exceed the index's 32-bit entry ids",
            config.entries
        )));
    }
    if !(1..=MAX_CHUNK).contains(&config.chunk) {
        return Err(DbError::Config(format!(
            "chunk must lie in 1..={MAX_CHUNK} entries, not {}",
            config.chunk
        )));
    }
    if config.sample == 0 {
        return Err(DbError::Config(
            "the index sample must be at least 1 entry".into(),
        ));
    }
    config.sampling.validate(config.postures.len())?;
    let probe = FeaturePipeline::new(config.pipeline)?;
    let dim = probe.feature_len();
    drop(probe);
    if config.reduce > dim {
        return Err(DbError::Config(format!(
            "cannot reduce {dim} features to {} coordinates",
            config.reduce
        )));
    }

    let n = config.entries;
    let out_dim = if config.reduce == 0 {
        dim
    } else {
        config.reduce
    };
    // The projection is fitted on the first entries (an independent sample), whatever the
    // chunk size, so the file does not depend on it.
    let fit_target = if config.reduce == 0 {
        0
    } else {
        n.min(FIT_ROWS)
    };
    // Regressed coordinates need room for at least one component beside them.
    let supervised = config.supervised && out_dim > PAYLOAD_DIM;
    let mut fit_rows: Vec<f32> = Vec::new();
    let mut fit_angles: Vec<f32> = Vec::new();
    let mut projection: Option<Projection> = None;
    let mut projected: Vec<f32> = Vec::new();
    let mut t_fit = Duration::ZERO;
    // Features are kept compactly (one byte per value for contour HLAC counts and for
    // projected coordinates); only one chunk is ever held as f32, and no rendered image
    // outlives its entry.
    let mut rows = FeatureRows::with_capacity(out_dim, n)?;
    let mut chunk_features = zeroed(config.chunk.min(n) * dim, "a chunk's features")?;
    let mut payloads = zeroed(n * PAYLOAD_DIM, "the entries' angles")?;
    let mut individuals = zeroed(n, "the entries' individuals")?;
    let shapes: Vec<_> = (0..config.sampling.individuals as u32)
        .map(|i| individual_shape(config.seed, i))
        .collect();

    let bar = if config.progress {
        ProgressBar::with_draw_target(Some(n as u64), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("render+features");

    let t_poses = AtomicU64::new(0);
    let t_render = AtomicU64::new(0);
    let t_features = AtomicU64::new(0);
    let par_start = Instant::now();
    let chunk = config.chunk;
    for (c, (pay_chunk, ind_chunk)) in payloads
        .chunks_mut(chunk * PAYLOAD_DIM)
        .zip(individuals.chunks_mut(chunk))
        .enumerate()
    {
        let base = c * chunk;
        let feat_chunk = &mut chunk_features[..ind_chunk.len() * dim];
        feat_chunk
            .par_chunks_mut(dim)
            .zip(pay_chunk.par_chunks_mut(PAYLOAD_DIM))
            .zip(ind_chunk.par_iter_mut())
            .enumerate()
            .try_for_each_init(
                || -> Result<Worker, DbError> {
                    Ok(Worker {
                        renderer: EntryRenderer::default(),
                        frame: Frame::new(0, 0),
                        pipeline: FeaturePipeline::new(config.pipeline)?,
                    })
                },
                |worker, (i, ((f, p), ind))| -> Result<(), DbError> {
                    let w = worker
                        .as_mut()
                        .map_err(|e| DbError::Config(e.to_string()))?;
                    let index = (base + i) as u64;
                    let t0 = Instant::now();
                    let (pose, individual, _) = entry_pose(
                        config.seed,
                        index,
                        &config.sampling,
                        &config.postures,
                        |k| shapes[k as usize].clone(),
                    )?;
                    let t1 = Instant::now();
                    let look = entry_look(config.seed, index, &config.sampling);
                    let view = w.renderer.render(
                        &pose,
                        &shapes[individual as usize],
                        &look,
                        &mut w.frame,
                    )?;
                    let t2 = Instant::now();
                    w.pipeline.features(view, f)?;
                    let t3 = Instant::now();
                    p.copy_from_slice(pose.angles());
                    *ind = individual;
                    t_poses.fetch_add((t1 - t0).as_nanos() as u64, Ordering::Relaxed);
                    t_render.fetch_add((t2 - t1).as_nanos() as u64, Ordering::Relaxed);
                    t_features.fetch_add((t3 - t2).as_nanos() as u64, Ordering::Relaxed);
                    Ok(())
                },
            )?;
        if config.reduce == 0 {
            rows.push_rows(feat_chunk)?;
        } else {
            if projection.is_none() {
                fit_rows.extend_from_slice(feat_chunk);
                fit_angles.extend_from_slice(pay_chunk);
                if fit_rows.len() / dim >= fit_target {
                    let t = Instant::now();
                    let sample = &fit_rows[..fit_target * dim];
                    let p = if supervised {
                        let angles = &fit_angles[..fit_target * PAYLOAD_DIM];
                        Projection::fit_supervised(
                            sample,
                            (angles, PAYLOAD_DIM),
                            dim,
                            out_dim,
                            config.seed,
                        )?
                    } else {
                        Projection::fit(sample, dim, out_dim, config.seed)?
                    };
                    t_fit = t.elapsed();
                    p.project_rows(&fit_rows, &mut projected);
                    rows.push_rows(&projected)?;
                    fit_rows = Vec::new();
                    fit_angles = Vec::new();
                    projection = Some(p);
                }
            } else if let Some(p) = &projection {
                p.project_rows(feat_chunk, &mut projected);
                rows.push_rows(&projected)?;
            }
        }
        bar.inc(ind_chunk.len() as u64);
    }
    drop(chunk_features);
    drop(projected);
    let parallel_wall = par_start.elapsed();
    bar.set_message("index");
    let t_index = Instant::now();
    let scaled;
    let index_config = if config.scale_layers {
        let fanouts = layer_fanouts_for(n, config.index.class_size());
        scaled = config.index.to_builder().layer_fanouts(fanouts).check()?;
        &scaled
    } else {
        &config.index
    };
    let (index, index_stages) =
        Index::build_sampled(rows, payloads, PAYLOAD_DIM, index_config, config.sample)?;
    let index_time = t_index.elapsed();
    let t_reg = Instant::now();
    let regressor = match &config.regressor {
        Some(rc) => {
            bar.set_message("regressor");
            // The first entries (an independent sample), by entry id: the index's order of
            // storage does not matter.
            let m = n.min(rc.fit_rows.max(2));
            let mut x = Vec::with_capacity(m * out_dim);
            let mut t = Vec::with_capacity(m * PAYLOAD_DIM);
            for e in 0..m as u32 {
                x.extend_from_slice(&index.feature(e));
                t.extend_from_slice(index.payload(e));
            }
            Some(Regressor::fit(
                &x,
                out_dim,
                &t,
                PAYLOAD_DIM,
                rc,
                config.seed,
            )?)
        }
        None => None,
    };
    let regressor_time = t_reg.elapsed();
    bar.finish_and_clear();

    let header = DbHeader {
        format_version: FORMAT_VERSION,
        entries: n,
        feature_dim: out_dim,
        payload_dim: PAYLOAD_DIM,
        seed: config.seed,
        pipeline: config.pipeline.into(),
        sampling: config.sampling.clone(),
        postures: config
            .postures
            .iter()
            .map(|p| (p.name.clone(), p.pose.angles().to_vec()))
            .collect(),
        builder: format!("hand-db {}", env!("CARGO_PKG_VERSION")),
        projection: projection.as_ref().map(|_| ProjectionSpec {
            from: dim,
            to: out_dim,
            fit_rows: fit_target,
            regressed: if supervised { PAYLOAD_DIM } else { 0 },
        }),
        net: config.net.as_ref().map(|n| n.training.clone()),
    };
    let db = Database::new(header, index, individuals, projection)?;
    let db = match regressor {
        Some(r) => db.with_regressor(r)?,
        None => db,
    };
    let db = match &config.net {
        Some(n) => db.with_net(n.net.clone())?,
        None => db,
    };
    let report = BuildReport {
        entries: n,
        threads: rayon::current_num_threads(),
        wall: start.elapsed(),
        stages: StageTimes {
            poses: Duration::from_nanos(t_poses.into_inner()),
            render: Duration::from_nanos(t_render.into_inner()),
            features: Duration::from_nanos(t_features.into_inner()),
            parallel_wall,
            projection_fit: t_fit,
            index: index_time,
            regressor_fit: regressor_time,
            index_stages,
        },
        peak_rss_kib: peak_rss_kib(),
    };
    Ok((db, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_database_index_keeps_the_paper_classes_with_the_wider_search() {
        let c = default_index();
        assert_eq!(
            (c.beam(), c.bottom_beam()),
            (DEFAULT_BEAM, DEFAULT_BOTTOM_BEAM)
        );
        let paper = IndexConfig::default();
        assert_eq!(c.neighbour_count(), paper.neighbour_count());
        assert_eq!(c.class_size_range(), paper.class_size_range());
    }

    #[test]
    fn layers_grow_with_the_database_and_keep_the_top_small() {
        // The paper's layers for its 15,000 entries (≈ 30 top classes) and anything smaller.
        for n in [1, 500, 15_000, 32_000] {
            assert_eq!(layer_fanouts_for(n, 10), vec![5, 10], "{n} entries");
        }
        assert_eq!(layer_fanouts_for(150_000, 10), vec![5, 10, 10]);
        assert_eq!(layer_fanouts_for(1_000_000, 10), vec![5, 10, 10, 10]);
        for n in (0..40).map(|k| 1usize << k) {
            let f = layer_fanouts_for(n, 10);
            let span = f.iter().fold(10, |a, &b| a * b);
            assert!(n / span <= MAX_TOP_CLASSES, "{n} entries: {f:?}");
            // Only as deep as needed: one layer fewer would leave too many top classes.
            if f.len() > 2 {
                assert!(
                    n / (span / 10) > MAX_TOP_CLASSES,
                    "{n} entries: {f:?} too deep"
                );
            }
        }
    }
}
