//! Training: self-organisation by eq. (3), self-multiplication, self-extinction and a final
//! balancing pass.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{Initialisation, SomConfig};
use crate::distance::{squared_euclidean, squared_euclidean_bounded};
use crate::error::SomError;
use crate::neighbours::neighbour_lists;
use crate::split::split_two;

/// One affine map `scaled = (x - offset) * scale` shared by every component of a space.
///
/// A single map per space (not one per component) keeps Euclidean distances proportional to
/// the unscaled ones, so the winner found during training is the winner the search's eq. (4)
/// would find, and neighbour classes are the nearest in the payload's own units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scaling {
    /// Subtracted first (the minimum value of the space).
    pub offset: f32,
    /// Multiplied second (`1 / (max - min)`, or 1 when all values are equal).
    pub scale: f32,
}

impl Scaling {
    /// The map sending the minimum of `values` to 0 and the maximum to 1.
    pub fn fit(values: &[f32]) -> Self {
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for &v in values {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if !lo.is_finite() || !hi.is_finite() {
            return Scaling {
                offset: 0.0,
                scale: 1.0,
            };
        }
        let range = hi - lo;
        let scale = if range > 0.0 && (1.0 / range).is_finite() {
            1.0 / range
        } else {
            1.0
        };
        Scaling { offset: lo, scale }
    }
    /// Into the training space.
    #[inline]
    pub fn apply(&self, x: f32) -> f32 {
        (x - self.offset) * self.scale
    }
    /// Back to the original units.
    #[inline]
    pub fn invert(&self, y: f32) -> f32 {
        y / self.scale + self.offset
    }
}

/// What training did, for logs and tests.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Epochs run in all rounds.
    pub epochs: usize,
    /// Self-organisation rounds run.
    pub rounds: usize,
    /// Rounds that ended by convergence rather than by the epoch limit.
    pub converged_rounds: usize,
    /// Classes split by self-multiplication during the rounds.
    pub splits: usize,
    /// Classes removed by self-extinction during the rounds.
    pub extinctions: usize,
    /// Classes split by the final balancing pass.
    pub balance_splits: usize,
    /// Classes dissolved by the final balancing pass.
    pub balance_dissolved: usize,
    /// Largest representative movement in the last epoch (scaled feature space).
    pub last_movement: f32,
}

/// The trained classes: representatives (in the data's own units), members and neighbours.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Som {
    feature_dim: usize,
    payload_dim: usize,
    class_features: Vec<f32>,
    class_payloads: Vec<f32>,
    members: Vec<Vec<u32>>,
    neighbours: Vec<Vec<u32>>,
    assignment: Vec<u32>,
    feature_scaling: Scaling,
    payload_scaling: Scaling,
    report: TrainReport,
}

impl Som {
    /// Feature dimension.
    pub fn feature_dim(&self) -> usize {
        self.feature_dim
    }
    /// Payload dimension.
    pub fn payload_dim(&self) -> usize {
        self.payload_dim
    }
    /// Number of classes.
    pub fn class_count(&self) -> usize {
        self.members.len()
    }
    /// Representative feature vector of class `c` (original units). Panics if `c` is out of range.
    pub fn class_feature(&self, c: usize) -> &[f32] {
        &self.class_features[c * self.feature_dim..(c + 1) * self.feature_dim]
    }
    /// Representative payload vector of class `c` (original units). Panics if `c` is out of range.
    pub fn class_payload(&self, c: usize) -> &[f32] {
        &self.class_payloads[c * self.payload_dim..(c + 1) * self.payload_dim]
    }
    /// All representative features, class after class.
    pub fn class_features(&self) -> &[f32] {
        &self.class_features
    }
    /// All representative payloads, class after class.
    pub fn class_payloads(&self) -> &[f32] {
        &self.class_payloads
    }
    /// Items of class `c`, ascending. Panics if `c` is out of range.
    pub fn members(&self, c: usize) -> &[u32] {
        &self.members[c]
    }
    /// Neighbour classes of `c`, nearest first (payload space). Panics if `c` is out of range.
    pub fn neighbours(&self, c: usize) -> &[u32] {
        &self.neighbours[c]
    }
    /// Class of every item.
    pub fn assignment(&self) -> &[u32] {
        &self.assignment
    }
    /// The feature scaling used for training.
    pub fn feature_scaling(&self) -> Scaling {
        self.feature_scaling
    }
    /// The payload scaling used for training.
    pub fn payload_scaling(&self) -> Scaling {
        self.payload_scaling
    }
    /// What training did.
    pub fn report(&self) -> &TrainReport {
        &self.report
    }
    /// Class sizes, class by class.
    pub fn class_sizes(&self) -> Vec<usize> {
        self.members.iter().map(Vec::len).collect()
    }
}

/// Hamerly bounds of one item: its class, an upper bound on the distance to that class and a
/// lower bound on the distance to every other class. Representatives move little per epoch
/// (learning rates of 1 % and less), so most items keep their winner without a full search.
#[derive(Clone, Copy, Debug)]
struct Bound {
    class: u32,
    upper: f32,
    lower: f32,
}

const UNKNOWN: Bound = Bound {
    class: u32::MAX,
    upper: f32::INFINITY,
    lower: 0.0,
};

fn validate(
    features: &[f32],
    feature_dim: usize,
    payloads: &[f32],
    payload_dim: usize,
) -> Result<usize, SomError> {
    if feature_dim == 0 {
        return Err(SomError::ZeroDimension { what: "feature" });
    }
    if payload_dim == 0 {
        return Err(SomError::ZeroDimension { what: "payload" });
    }
    let n = features.len() / feature_dim;
    if features.len() % feature_dim != 0 {
        return Err(SomError::Length {
            what: "feature",
            len: features.len(),
            expected: n * feature_dim,
            items: n,
            dim: feature_dim,
        });
    }
    if payloads.len() != n * payload_dim {
        return Err(SomError::Length {
            what: "payload",
            len: payloads.len(),
            expected: n * payload_dim,
            items: n,
            dim: payload_dim,
        });
    }
    if n == 0 {
        return Err(SomError::Empty);
    }
    if n >= u32::MAX as usize {
        return Err(SomError::TooMany(n));
    }
    for (what, buf, dim) in [
        ("feature", features, feature_dim),
        ("payload", payloads, payload_dim),
    ] {
        if let Some(i) = buf.iter().position(|v| !v.is_finite()) {
            return Err(SomError::NonFinite {
                what,
                item: i / dim,
                component: i % dim,
                value: buf[i],
            });
        }
    }
    Ok(n)
}

/// Self-organises `features` (`n × feature_dim`, row-major) paired with `payloads`
/// (`n × payload_dim`) into classes of about `config.ideal_class_size()` items.
///
/// Winners are chosen in feature space, neighbour classes in payload space. After the rounds of
/// eq. (3), self-multiplication and self-extinction, a balancing pass guarantees that every
/// class holds between [`SomConfig::size_range`] items (when there are at least `min` items;
/// fewer make a single class). The result depends only on the data and the configuration,
/// not on the number of rayon threads.
pub fn train(
    features: &[f32],
    feature_dim: usize,
    payloads: &[f32],
    payload_dim: usize,
    config: &SomConfig,
) -> Result<Som, SomError> {
    let n = validate(features, feature_dim, payloads, payload_dim)?;
    let (fd, pd) = (feature_dim, payload_dim);
    let fscale = Scaling::fit(features);
    let pscale = Scaling::fit(payloads);
    let xs: Vec<f32> = features.par_iter().map(|&v| fscale.apply(v)).collect();
    let ps: Vec<f32> = payloads.par_iter().map(|&v| pscale.apply(v)).collect();
    let ideal = config.ideal_class_size();
    let (lo, hi) = config.size_range();
    let k = config.neighbour_count();
    let mut report = TrainReport::default();

    // Initial classes.
    let c0 = ((n + ideal / 2) / ideal).clamp(1, n);
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed());
    let (mut cf, mut cp) = match config.initialisation() {
        Initialisation::DataSamples => {
            let mut picks = rand::seq::index::sample(&mut rng, n, c0).into_vec();
            // Sorted so class order follows data order: neighbouring classes in memory tend to
            // be neighbours in the data.
            picks.sort_unstable();
            let mut cf = Vec::with_capacity(c0 * fd);
            let mut cp = Vec::with_capacity(c0 * pd);
            for &i in &picks {
                cf.extend_from_slice(&xs[i * fd..(i + 1) * fd]);
                cp.extend_from_slice(&ps[i * pd..(i + 1) * pd]);
            }
            (cf, cp)
        }
        Initialisation::Uniform => {
            use rand::Rng;
            let cf: Vec<f32> = (0..c0 * fd).map(|_| rng.random::<f32>()).collect();
            let cp: Vec<f32> = (0..c0 * pd).map(|_| rng.random::<f32>()).collect();
            (cf, cp)
        }
    };
    let mut neigh = neighbour_lists(&cp, pd, k);
    let mut bounds = vec![UNKNOWN; n];

    for _round in 0..config.max_rounds().max(1) {
        report.rounds += 1;
        let mut converged = false;
        for _ in 0..config.max_epochs() {
            assign(&xs, fd, &cf, &mut bounds);
            // Scale of the convergence test: the mean item-to-winner distance (upper bounds).
            let spread = bounds.iter().map(|b| b.upper as f64).sum::<f64>() / n as f64;
            let moved = update_epoch(&xs, &ps, fd, pd, &bounds, &mut cf, &mut cp, &neigh, config);
            report.epochs += 1;
            let (max1, arg1, max2) = top_two(&moved);
            report.last_movement = max1;
            for b in bounds.iter_mut() {
                b.upper += moved[b.class as usize];
                b.lower -= if b.class as usize == arg1 { max2 } else { max1 };
            }
            if (max1 as f64) <= config.tolerance() as f64 * spread {
                converged = true;
                break;
            }
        }
        if converged {
            report.converged_rounds += 1;
        }
        if config.max_rounds() == 0 {
            break;
        }
        assign(&xs, fd, &cf, &mut bounds);
        let changed = multiply_and_extinguish(
            &xs,
            &ps,
            fd,
            pd,
            lo,
            hi,
            &mut cf,
            &mut cp,
            &mut bounds,
            &mut report,
        );
        if !changed {
            break;
        }
        neigh = neighbour_lists(&cp, pd, k);
    }

    assign(&xs, fd, &cf, &mut bounds);
    let c = cf.len() / fd;
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); c];
    for (i, b) in bounds.iter().enumerate() {
        members[b.class as usize].push(i as u32);
    }
    balance(
        &xs,
        &ps,
        fd,
        pd,
        lo,
        hi,
        &mut cf,
        &mut cp,
        &mut members,
        &mut report,
    );

    let c = members.len();
    let neighbours = neighbour_lists(&cp, pd, k);
    let mut assignment = vec![0u32; n];
    for (ci, m) in members.iter().enumerate() {
        for &i in m {
            assignment[i as usize] = ci as u32;
        }
    }
    let class_features = cf.iter().map(|&v| fscale.invert(v)).collect();
    let class_payloads = cp.iter().map(|&v| pscale.invert(v)).collect();
    debug_assert_eq!(neighbours.len(), c);
    Ok(Som {
        feature_dim: fd,
        payload_dim: pd,
        class_features,
        class_payloads,
        members,
        neighbours,
        assignment,
        feature_scaling: fscale,
        payload_scaling: pscale,
        report,
    })
}

/// Largest value, its index, and the largest value at any other index.
fn top_two(v: &[f32]) -> (f32, usize, f32) {
    let (mut m1, mut a1, mut m2) = (0.0f32, usize::MAX, 0.0f32);
    for (i, &x) in v.iter().enumerate() {
        if x > m1 {
            m2 = m1;
            m1 = x;
            a1 = i;
        } else if x > m2 {
            m2 = x;
        }
    }
    (m1, a1, m2)
}

/// Winner (nearest representative in feature space) of every item, using and refreshing the
/// Hamerly bounds; items are independent, so this runs in parallel without changing results.
fn assign(xs: &[f32], fd: usize, cf: &[f32], bounds: &mut [Bound]) {
    let c = cf.len() / fd;
    // First the cheap test of the bounds; items that fail it need a full search.
    bounds
        .par_iter_mut()
        .zip(xs.par_chunks_exact(fd))
        .for_each(|(b, x)| {
            if (b.class as usize) < c {
                if b.upper <= b.lower {
                    return;
                }
                let a = b.class as usize;
                b.upper = squared_euclidean(x, &cf[a * fd..(a + 1) * fd]).sqrt();
                if b.upper <= b.lower {
                    return;
                }
            }
            b.class = u32::MAX;
        });
    let todo: Vec<u32> = bounds
        .iter()
        .enumerate()
        .filter(|(_, b)| b.class == u32::MAX)
        .map(|(i, _)| i as u32)
        .collect();
    // Full searches in tiles of items: each representative is read once per tile (from L3)
    // and then compared with every item of the tile (from L2), instead of streaming all
    // representatives once per item. Each item's result does not depend on the tiling.
    const TILE: usize = 32;
    let results: Vec<Bound> = todo
        .par_chunks(TILE)
        .flat_map_iter(|tile| {
            let mut best = [(f32::INFINITY, 0u32, f32::INFINITY); TILE];
            for (j, row) in cf.chunks_exact(fd).enumerate() {
                for (t, &i) in tile.iter().enumerate() {
                    let x = &xs[i as usize * fd..(i as usize + 1) * fd];
                    let (b, bi, second) = &mut best[t];
                    let d = squared_euclidean_bounded(x, row, *second);
                    if d < *b {
                        *second = *b;
                        *b = d;
                        *bi = j as u32;
                    } else if d < *second {
                        *second = d;
                    }
                }
            }
            best.into_iter()
                .take(tile.len())
                .map(|(b, bi, second)| Bound {
                    class: bi,
                    upper: b.sqrt(),
                    lower: second.sqrt(),
                })
        })
        .collect();
    for (&i, r) in todo.iter().zip(results) {
        bounds[i as usize] = r;
    }
}

/// One pass of eq. (3) over the data in data order: each item pulls its winner with the
/// winner rate and the winner's neighbour classes with the neighbour rate. A class's new value
/// depends only on the ordered list of items pulling on it, so classes are updated in parallel
/// and the result equals the sequential pass. Returns how far each representative moved.
#[allow(clippy::too_many_arguments)]
fn update_epoch(
    xs: &[f32],
    ps: &[f32],
    fd: usize,
    pd: usize,
    bounds: &[Bound],
    cf: &mut [f32],
    cp: &mut [f32],
    neigh: &[Vec<u32>],
    config: &SomConfig,
) -> Vec<f32> {
    let c = cf.len() / fd;
    let (aw, an) = (config.winner_rate(), config.neighbour_rate());
    let mut pulls: Vec<Vec<(u32, f32)>> = vec![Vec::new(); c];
    for (i, b) in bounds.iter().enumerate() {
        let w = b.class as usize;
        pulls[w].push((i as u32, aw));
        if an > 0.0 {
            for &nb in &neigh[w] {
                pulls[nb as usize].push((i as u32, an));
            }
        }
    }
    cf.par_chunks_exact_mut(fd)
        .zip(cp.par_chunks_exact_mut(pd))
        .zip(pulls.par_iter())
        .map(|((f, p), list)| {
            let before: Vec<f32> = f.to_vec();
            for &(i, a) in list {
                let i = i as usize;
                pull(f, &xs[i * fd..(i + 1) * fd], a);
                pull(p, &ps[i * pd..(i + 1) * pd], a);
            }
            squared_euclidean(&before, f).sqrt()
        })
        .collect()
}

/// Eq. (3): `C = C - α (C - D)`.
#[inline]
fn pull(c: &mut [f32], d: &[f32], alpha: f32) {
    for (c, &d) in c.iter_mut().zip(d) {
        *c -= alpha * (*c - d);
    }
}

fn mean_of(rows: &[f32], dim: usize, members: &[u32], out: &mut [f32]) {
    out.iter_mut().for_each(|v| *v = 0.0);
    for &m in members {
        let m = m as usize;
        for (o, &x) in out.iter_mut().zip(&rows[m * dim..(m + 1) * dim]) {
            *o += x;
        }
    }
    let inv = 1.0 / members.len().max(1) as f32;
    out.iter_mut().for_each(|v| *v *= inv);
}

/// Self-multiplication (classes above `hi` split by 2-means of their members) and
/// self-extinction (classes below `lo` removed; their items find a new winner next epoch).
/// Bounds stay valid: items of changed classes get a full search, the others' lower bounds
/// are lowered to their exact distance to the new representatives. Returns whether anything
/// changed.
#[allow(clippy::too_many_arguments)]
fn multiply_and_extinguish(
    xs: &[f32],
    ps: &[f32],
    fd: usize,
    pd: usize,
    lo: usize,
    hi: usize,
    cf: &mut Vec<f32>,
    cp: &mut Vec<f32>,
    bounds: &mut [Bound],
    report: &mut TrainReport,
) -> bool {
    let c = cf.len() / fd;
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); c];
    for (i, b) in bounds.iter().enumerate() {
        members[b.class as usize].push(i as u32);
    }
    let largest = (0..c)
        .max_by_key(|&j| (members[j].len(), usize::MAX - j))
        .unwrap_or(0);
    let mut new_cf = Vec::with_capacity(cf.len());
    let mut new_cp = Vec::with_capacity(cp.len());
    // Old class -> new class for unchanged survivors; u32::MAX for removed or split.
    let mut remap = vec![u32::MAX; c];
    let mut fresh_from = usize::MAX;
    let mut splits = Vec::new();
    let mut any = false;
    for j in 0..c {
        let m = members[j].len();
        if m < lo && j != largest {
            report.extinctions += 1;
            any = true;
        } else if m > hi {
            splits.push(j);
            any = true;
        } else {
            remap[j] = (new_cf.len() / fd) as u32;
            new_cf.extend_from_slice(&cf[j * fd..(j + 1) * fd]);
            new_cp.extend_from_slice(&cp[j * pd..(j + 1) * pd]);
        }
    }
    if !any {
        return false;
    }
    let mut buf_f = vec![0.0f32; fd];
    let mut buf_p = vec![0.0f32; pd];
    for &j in &splits {
        if fresh_from == usize::MAX {
            fresh_from = new_cf.len() / fd;
        }
        let (a, b) = split_two(xs, fd, &members[j], 1, members[j].len() - 1);
        for half in [&a, &b] {
            mean_of(xs, fd, half, &mut buf_f);
            mean_of(ps, pd, half, &mut buf_p);
            new_cf.extend_from_slice(&buf_f);
            new_cp.extend_from_slice(&buf_p);
        }
        report.splits += 1;
    }
    let fresh = if fresh_from == usize::MAX {
        &new_cf[0..0]
    } else {
        &new_cf[fresh_from * fd..]
    };
    bounds
        .par_iter_mut()
        .zip(xs.par_chunks_exact(fd))
        .for_each(|(b, x)| {
            let r = remap[b.class as usize];
            if r == u32::MAX {
                *b = UNKNOWN;
                return;
            }
            b.class = r;
            let mut lower2 = b.lower * b.lower;
            for row in fresh.chunks_exact(fd) {
                lower2 = lower2.min(squared_euclidean_bounded(x, row, lower2));
            }
            b.lower = b.lower.min(lower2.sqrt());
        });
    *cf = new_cf;
    *cp = new_cp;
    true
}

/// The final balancing pass: afterwards every class holds `lo..=hi` items (a single class when
/// there are fewer than `lo` items). Over-full classes are split along their 2-means direction
/// with the cut clamped into range; under-full classes are dissolved, each item moving to the
/// nearest class (feature space) that still has room.
#[allow(clippy::too_many_arguments)]
fn balance(
    xs: &[f32],
    ps: &[f32],
    fd: usize,
    pd: usize,
    lo: usize,
    hi: usize,
    cf: &mut Vec<f32>,
    cp: &mut Vec<f32>,
    members: &mut Vec<Vec<u32>>,
    report: &mut TrainReport,
) {
    let mut buf_f = vec![0.0f32; fd];
    let mut buf_p = vec![0.0f32; pd];
    let mut alive: Vec<bool> = vec![true; members.len()];
    // Empty classes first: they have no items to move.
    for (j, m) in members.iter().enumerate() {
        if m.is_empty() {
            alive[j] = false;
        }
    }
    loop {
        // Splits.
        let mut queue: Vec<usize> = (0..members.len())
            .filter(|&j| alive[j] && members[j].len() > hi)
            .collect();
        while let Some(j) = queue.pop() {
            let list = std::mem::take(&mut members[j]);
            let (a, b) = split_two(xs, fd, &list, lo, hi);
            report.balance_splits += 1;
            for (slot, half) in [(Some(j), a), (None, b)] {
                mean_of(xs, fd, &half, &mut buf_f);
                mean_of(ps, pd, &half, &mut buf_p);
                let id = match slot {
                    Some(j) => {
                        cf[j * fd..(j + 1) * fd].copy_from_slice(&buf_f);
                        cp[j * pd..(j + 1) * pd].copy_from_slice(&buf_p);
                        j
                    }
                    None => {
                        cf.extend_from_slice(&buf_f);
                        cp.extend_from_slice(&buf_p);
                        members.push(Vec::new());
                        alive.push(true);
                        members.len() - 1
                    }
                };
                let over = half.len() > hi;
                members[id] = half;
                if over {
                    queue.push(id);
                }
            }
        }
        // Dissolutions, smallest first.
        let alive_count = alive.iter().filter(|&&a| a).count();
        let mut small: Vec<usize> = (0..members.len())
            .filter(|&j| alive[j] && members[j].len() < lo)
            .collect();
        if small.is_empty() || alive_count <= 1 {
            break;
        }
        small.sort_by_key(|&j| (members[j].len(), j));
        let mut overfull = false;
        let mut left = alive_count;
        for j in small {
            if left <= 1 {
                break;
            }
            if !alive[j] || members[j].len() >= lo {
                continue;
            }
            let list = std::mem::take(&mut members[j]);
            alive[j] = false;
            left -= 1;
            report.balance_dissolved += 1;
            for i in list {
                let x = &xs[i as usize * fd..(i as usize + 1) * fd];
                let (mut best, mut bj) = (f32::INFINITY, usize::MAX);
                let (mut any_best, mut any_j) = (f32::INFINITY, usize::MAX);
                for (t, row) in cf.chunks_exact(fd).enumerate() {
                    if !alive[t] {
                        continue;
                    }
                    let d = squared_euclidean_bounded(x, row, any_best.max(best));
                    if d < any_best {
                        any_best = d;
                        any_j = t;
                    }
                    if members[t].len() < hi && d < best {
                        best = d;
                        bj = t;
                    }
                }
                let target = if bj != usize::MAX { bj } else { any_j };
                members[target].push(i);
                if members[target].len() > hi {
                    overfull = true;
                }
            }
        }
        if !overfull {
            // Dissolving only fills classes with room, so nothing new is under- or over-full,
            // but a dissolved class's items may have revived another small class: check again.
            if !(0..members.len()).any(|j| alive[j] && members[j].len() < lo) {
                break;
            }
        }
    }
    // Compact: drop dead classes, keep order; members sorted.
    let mut new_cf = Vec::with_capacity(cf.len());
    let mut new_cp = Vec::with_capacity(cp.len());
    let mut new_members = Vec::with_capacity(members.len());
    for j in 0..members.len() {
        if alive[j] && !members[j].is_empty() {
            new_cf.extend_from_slice(&cf[j * fd..(j + 1) * fd]);
            new_cp.extend_from_slice(&cp[j * pd..(j + 1) * pd]);
            let mut m = std::mem::take(&mut members[j]);
            m.sort_unstable();
            new_members.push(m);
        }
    }
    *cf = new_cf;
    *cp = new_cp;
    *members = new_members;
}
