//! Building large indexes: the layered SOM trained on a sample, every other entry assigned to
//! a class of it, then the whole re-organised so the result has the trained index's shape.
//!
//! [`Index::build`] self-organises all entries at once; its cost grows with entries × classes,
//! so it is out of reach beyond a few tens of thousands of entries. [`Index::build_sampled`]:
//!
//! 1. **Sample.** `min(sample, n / 20)` entries drawn by the seeded RNG are organised by
//!    [`Index::build`]: bottom classes ("cells") and upper layers. A cell receives ≥ 20× its
//!    sample members, so it is re-organised into ≥ ~20 classes: with only a few classes per
//!    cell, many classes would touch a cell boundary, which the re-organisation cannot move
//!    (measured: 4 classes per cell lose 2–6 points of coarse-to-fine agreement against the
//!    full SOM; 20–50 per cell match it).
//! 2. **Assign.** Every other entry joins the cell of its nearest sample entry (coarse-to-fine
//!    search of the sample index), in parallel; each answer depends only on the entry and the
//!    fixed sample index.
//! 3. **Re-organise the bottom.** Each cell (its sample members and the entries assigned to
//!    it) is self-organised by `som::train` with the bottom configuration: classes of about
//!    `class_size` entries, all in the size range, representatives trained by eq. (3). Cells
//!    are independent: in parallel.
//! 4. **Re-train the upper layers**, bottom-up: the new classes of a layer are grouped by the
//!    sample-index class above their origin, and each group is self-organised with that
//!    layer's fan-out. Every layer keeps its ideal fan-out; layers grow in proportion.
//! 5. **Neighbour lists** recomputed exactly (payload space), **storage** reordered class by
//!    class in place.
//!
//! Every parallel step computes per-cell or per-entry results collected in order, and every
//! SOM is seeded from (seed, layer, group): the index is the same whatever the thread count.

use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::IndexConfig;
use crate::error::IndexError;
use crate::index::{Block, DEAD, Index, IndexData, Layer, SearchScratch};
use crate::rows::FeatureRows;

/// The default sample [`Index::build_sampled`] self-organises: 20,000 entries, a little above
/// the paper's 15,000-entry database, so that database is built by the full SOM.
pub const DEFAULT_SAMPLE: usize = 20_000;

/// What a sampled build did and what each stage cost (wall time).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SampledBuildReport {
    /// Entries in the index.
    pub entries: usize,
    /// Entries the SOM was trained on (all of them when there are at most `sample`).
    pub sample: usize,
    /// Bottom classes of the sample index (the cells the other entries were assigned to).
    pub cells: usize,
    /// Training the layered SOM on the sample ([`Index::build`]).
    pub sample_build: Duration,
    /// Assigning the other entries to cells.
    pub assign: Duration,
    /// Self-organising every cell into bottom classes.
    pub bottom: Duration,
    /// Re-training the upper layers.
    pub upper: Duration,
    /// Exact neighbour lists.
    pub neighbours: Duration,
    /// Reordering the storage and checking the result.
    pub assemble: Duration,
}

/// Mixes a seed with two stream numbers (splitmix64 finaliser): independent seeds for each
/// layer and group.
fn mix(seed: u64, a: u64, b: u64) -> u64 {
    use copycat_base::seed::{GOLDEN_GAMMA, splitmix64_finalise};
    splitmix64_finalise(
        seed ^ a.wrapping_add(1).wrapping_mul(GOLDEN_GAMMA)
            ^ b.wrapping_add(1).wrapping_mul(0xD1B5_4A32_D192_ED03),
    )
}

/// Stream of the sample choice (layers use 0..=8).
const SAMPLE_STREAM: u64 = 100;

/// Entries per sample entry at least: each cell is re-organised into about this many classes.
pub const CELL_RATIO: usize = 20;

/// Classes trained from one group: representatives and members (ids of the group's items).
struct Trained {
    features: Vec<f32>,
    payloads: Vec<f32>,
    members: Vec<Vec<u32>>,
}

/// Self-organises `items` (ids into `rows_of`) with `cfg` re-seeded by `seed`.
fn train_group(
    items: &[u32],
    fd: usize,
    pd: usize,
    gather: impl Fn(u32, &mut [f32], &mut [f32]),
    cfg: &som::SomConfig,
    seed: u64,
) -> Result<Trained, IndexError> {
    let mut f = vec![0.0f32; items.len() * fd];
    let mut p = vec![0.0f32; items.len() * pd];
    for ((&i, fr), pr) in items
        .iter()
        .zip(f.chunks_exact_mut(fd))
        .zip(p.chunks_exact_mut(pd))
    {
        gather(i, fr, pr);
    }
    let cfg = cfg
        .to_builder()
        .seed(seed)
        .check()
        .map_err(|e| IndexError::Config(e.to_string()))?;
    let s = som::train(&f, fd, &p, pd, &cfg)?;
    Ok(Trained {
        features: s.class_features().to_vec(),
        payloads: s.class_payloads().to_vec(),
        members: (0..s.class_count())
            .map(|c| s.members(c).iter().map(|&j| items[j as usize]).collect())
            .collect(),
    })
}

/// Groups `0..n` by `key` (ascending within each group), for `groups` keys.
fn group_by(key: &[u32], groups: usize) -> Vec<Vec<u32>> {
    let mut out: Vec<Vec<u32>> = vec![Vec::new(); groups];
    for (i, &k) in key.iter().enumerate() {
        out[k as usize].push(i as u32);
    }
    out
}

impl Index {
    /// Builds an index of any size: the layered SOM is trained on `min(sample, n / 20)`
    /// entries drawn by the seeded RNG, every other entry joins the class of its nearest
    /// sample entry, and the
    /// index is then re-organised: each such class self-organised into classes of about
    /// `class_size` entries (all within [`IndexConfig::class_size_range`]), the upper layers
    /// re-trained on the new classes with their fan-outs, neighbour lists recomputed exactly.
    /// Entry `i` is row `i` of `rows`; `payloads` is `rows.len() × payload_dim`.
    ///
    /// With at most `sample` entries this is [`Index::build`] (the same index). Rows held as
    /// bytes stay bytes; they are reordered in place, so the build needs little more memory
    /// than its input. Same input, configuration and sample → the same index, whatever the
    /// number of rayon threads. [`DEFAULT_SAMPLE`] is the default sample.
    pub fn build_sampled(
        rows: FeatureRows,
        payloads: Vec<f32>,
        payload_dim: usize,
        config: &IndexConfig,
        sample: usize,
    ) -> Result<(Index, SampledBuildReport), IndexError> {
        let (fd, pd) = (rows.dim(), payload_dim);
        let n = rows.len();
        if sample == 0 {
            return Err(IndexError::Config(
                "the sample must hold at least 1 entry".into(),
            ));
        }
        if pd == 0 {
            return Err(som::SomError::ZeroDimension { what: "payload" }.into());
        }
        if payloads.len() != n * pd {
            return Err(som::SomError::Length {
                what: "payload",
                len: payloads.len(),
                expected: n * pd,
                items: n,
                dim: pd,
            }
            .into());
        }
        if n == 0 {
            return Err(som::SomError::Empty.into());
        }
        if n >= DEAD as usize {
            return Err(IndexError::Full(n));
        }
        if let Some(i) = payloads.iter().position(|v| !v.is_finite()) {
            return Err(som::SomError::NonFinite {
                what: "payload",
                item: i / pd,
                component: i % pd,
                value: payloads[i],
            }
            .into());
        }
        let mut report = SampledBuildReport {
            entries: n,
            sample: n.min(sample),
            ..Default::default()
        };
        let t = Instant::now();
        if n <= sample {
            let index = Index::build(&rows.to_f32(), fd, &payloads, pd, config)?;
            report.cells = index.bottom_class_count();
            report.sample_build = t.elapsed();
            return Ok((index, report));
        }

        // 1. The layered SOM of a sample.
        let sample = sample.min(n / CELL_RATIO).max(1);
        report.sample = sample;
        let seed = config.params().seed;
        let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, SAMPLE_STREAM, 0));
        let mut picks = rand::seq::index::sample(&mut rng, n, sample).into_vec();
        picks.sort_unstable();
        let s = {
            let mut f = vec![0.0f32; sample * fd];
            let mut p = Vec::with_capacity(sample * pd);
            for (&i, fr) in picks.iter().zip(f.chunks_exact_mut(fd)) {
                rows.row_into(i, fr);
                p.extend_from_slice(&payloads[i * pd..(i + 1) * pd]);
            }
            Index::build(&f, fd, &p, pd, config)?
        };
        let cells = s.bottom_class_count();
        report.cells = cells;
        report.sample_build = t.elapsed();

        // 2. Every other entry joins the cell of its nearest sample entry.
        let t = Instant::now();
        let mut cell = vec![DEAD; n];
        for (j, &i) in picks.iter().enumerate() {
            cell[i] = s.class_of(j as u32);
        }
        drop(picks);
        const CHUNK: usize = 256;
        cell.par_chunks_mut(CHUNK).enumerate().try_for_each_init(
            || (SearchScratch::new(), vec![0.0f32; fd]),
            |(scratch, q), (ci, chunk)| -> Result<(), IndexError> {
                for (k, c) in chunk.iter_mut().enumerate() {
                    if *c == DEAD {
                        rows.row_into(ci * CHUNK + k, q);
                        *c = s.search_coarse(q, 1, scratch)?[0].class;
                    }
                }
                Ok(())
            },
        )?;
        report.assign = t.elapsed();

        // 3. Each cell self-organised into bottom classes.
        let t = Instant::now();
        let gather_entry = |i: u32, f: &mut [f32], p: &mut [f32]| {
            let i = i as usize;
            rows.row_into(i, f);
            p.copy_from_slice(&payloads[i * pd..(i + 1) * pd]);
        };
        let trained: Vec<Trained> = group_by(&cell, cells)
            .par_iter()
            .enumerate()
            .map(|(c, items)| {
                train_group(
                    items,
                    fd,
                    pd,
                    gather_entry,
                    config.bottom_som(),
                    mix(seed, 0, c as u64),
                )
            })
            .collect::<Result<_, _>>()?;
        drop(cell);
        let mut class_features = Vec::new();
        let mut class_payloads = Vec::new();
        let mut class_members: Vec<Vec<u32>> = Vec::new();
        // The sample cell each new class came from: its origin in the sample index.
        let mut origin: Vec<u32> = Vec::new();
        for (c, t) in trained.into_iter().enumerate() {
            class_features.extend_from_slice(&t.features);
            class_payloads.extend_from_slice(&t.payloads);
            origin.extend(std::iter::repeat_n(c as u32, t.members.len()));
            class_members.extend(t.members);
        }
        report.bottom = t.elapsed();

        // 4. Upper layers, bottom-up: the classes below grouped by the sample class above
        // their origin, each group self-organised with the layer's fan-out.
        let t = Instant::now();
        let layers = s.d.upper.len();
        let mut upper: Vec<Layer> = Vec::with_capacity(layers);
        {
            let (mut below_f, mut below_p) = (class_features.clone(), class_payloads.clone());
            for l in (0..layers).rev() {
                let parent_of_origin: Vec<u32> =
                    origin.iter().map(|&o| s.parents[l][o as usize]).collect();
                let groups = group_by(&parent_of_origin, s.d.upper[l].children.len());
                let gather = |x: u32, f: &mut [f32], p: &mut [f32]| {
                    let x = x as usize;
                    f.copy_from_slice(&below_f[x * fd..(x + 1) * fd]);
                    p.copy_from_slice(&below_p[x * pd..(x + 1) * pd]);
                };
                let trained: Vec<Trained> = groups
                    .par_iter()
                    .enumerate()
                    .map(|(g, items)| {
                        train_group(
                            items,
                            fd,
                            pd,
                            gather,
                            &config.upper_som()[l],
                            mix(seed, l as u64 + 1, g as u64),
                        )
                    })
                    .collect::<Result<_, _>>()?;
                let mut layer = Layer {
                    features: Vec::new(),
                    payloads: Vec::new(),
                    children: Vec::new(),
                };
                let mut next_origin = Vec::new();
                for (g, t) in trained.into_iter().enumerate() {
                    layer.features.extend_from_slice(&t.features);
                    layer.payloads.extend_from_slice(&t.payloads);
                    next_origin.extend(std::iter::repeat_n(g as u32, t.members.len()));
                    layer.children.extend(t.members);
                }
                below_f = layer.features.clone();
                below_p = layer.payloads.clone();
                origin = next_origin;
                upper.push(layer);
            }
        }
        upper.reverse();
        drop(s);
        report.upper = t.elapsed();

        // 5. Exact neighbour lists; storage class by class.
        let t = Instant::now();
        let neighbours = som::neighbour_lists(&class_payloads, pd, config.neighbour_count());
        report.neighbours = t.elapsed();

        let t = Instant::now();
        let mut order = Vec::with_capacity(n);
        let mut blocks = Vec::with_capacity(class_members.len());
        let mut entry_row = vec![0u32; n];
        let mut entry_class = vec![0u32; n];
        for (k, m) in class_members.iter().enumerate() {
            blocks.push(Block {
                start: order.len() as u32,
                len: m.len() as u32,
                cap: m.len() as u32,
            });
            for &e in m {
                entry_row[e as usize] = order.len() as u32;
                entry_class[e as usize] = k as u32;
                order.push(e);
            }
        }
        drop(class_members);
        let mut row_payloads = Vec::with_capacity(n * pd);
        for &e in &order {
            let e = e as usize;
            row_payloads.extend_from_slice(&payloads[e * pd..(e + 1) * pd]);
        }
        drop(payloads);
        let (features_u8, features) = rows.into_permuted(&order);
        let d = IndexData {
            config: config.clone(),
            feature_dim: fd as u32,
            payload_dim: pd as u32,
            features,
            features_u8,
            payloads: row_payloads,
            row_entry: order,
            entry_row,
            entry_class,
            blocks,
            class_features,
            class_payloads,
            neighbours,
            upper,
        };
        let index = Index::from_data(d).map_err(|reason| IndexError::Format {
            origin: "<build>".into(),
            reason,
        })?;
        report.assemble = t.elapsed();
        Ok((index, report))
    }
}
