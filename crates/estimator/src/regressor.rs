//! A learnt direct estimate of the joint angles from the query coordinates.
//!
//! Nearest neighbours answer with angles the database holds; between its entries and for
//! hands unlike its individuals they are off by the features' ambiguity. A regressor
//! trained on the same entries makes errors of another kind (it interpolates and smooths),
//! so a mix of the two is better than either (docs/accuracy.md).
//!
//! The model is an extreme learning machine: `hidden` rectified units, each the sum of
//! `fan_in` input coordinates with random signs plus a random offset (fixed from the build
//! seed, never trained), then a ridge regression of the angles on the units and the inputs
//! themselves. The only fit is one linear solve, so it is deterministic (every sum in a
//! fixed order, in `f64`) and takes seconds.
//!
//! Which inputs a unit sums is random but laid out for speed: the inputs are shuffled into
//! `blocks` random orders once per query, and each unit reads `fan_in` consecutive values of
//! one shuffled block, so its inputs are distinct and random. Units come in groups of eight
//! whose windows slide by one (unit `j` starts `j` after its group's random start): term `t`
//! of the eight units is then one contiguous vector load, and a query costs `blocks ×
//! dim_in` copies, `hidden × fan_in / 8` vector multiply-adds and one `(hidden + dim_in) ×
//! dim_out` readout, of which the AVX2 path reads only the rows of units that are not zero
//! (about half are: rectified); criterion `regressor` in copycat-eval's `frame` bench times
//! it (docs/speed.md).

use rayon::prelude::*;

use copycat_base::splitmix64 as splitmix;

use crate::ModelError;
#[cfg(target_arch = "x86_64")]
use crate::projection::avx2;
use crate::projection::{ridge, sparse_moments};

/// Largest magnitude of a stored weight, offset or constant term. A fit on features of at
/// most `MAX_COORDINATE` and angles of at most 180° gives weights orders of magnitude below;
/// a file with more is damaged (a weight of 1e38 would give angles of 1e33°).
pub const MAX_WEIGHT: f32 = 1e6;

/// [`RegressorConfig::fit_rows`]'s default: the database builder fits the regressor on the
/// first this many entries (the fit's cost grows with them; twice as many gave 0.01° on the
/// default evaluation).
pub const REGRESSOR_FIT_ROWS: usize = 16_384;

/// How the regressor is shaped and fitted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegressorConfig {
    /// Random rectified units (default 2,048; at most the fit rows, rounded down to a
    /// multiple of 8).
    pub hidden: usize,
    /// Inputs each unit sums (default 16).
    pub fan_in: usize,
    /// Ridge strength relative to the mean variance of the units (default 0.01).
    pub ridge: f64,
    /// Entries the database builder fits it on, the first ones (default
    /// [`REGRESSOR_FIT_ROWS`]).
    pub fit_rows: usize,
}

impl Default for RegressorConfig {
    fn default() -> Self {
        Self {
            hidden: 2048,
            fan_in: 16,
            ridge: 1e-2,
            fit_rows: REGRESSOR_FIT_ROWS,
        }
    }
}

/// The fitted regressor: query coordinates (`dim_in`) → angles (`dim_out`).
#[derive(Clone, Debug, PartialEq)]
pub struct Regressor {
    dim_in: usize,
    dim_out: usize,
    hidden: usize,
    fan_in: usize,
    blocks: usize,
    /// `blocks` random orders of the inputs (`blocks × dim_in` input indices).
    orders: Vec<u32>,
    /// Where each unit's window starts in the shuffled copy (`block × dim_in + offset`).
    starts: Vec<u32>,
    /// Each unit's `fan_in` weights (its signs, scaled to the inputs' spread).
    weights: Vec<f32>,
    /// Each unit's offset.
    offsets: Vec<f32>,
    /// `(hidden + dim_in)` rows of `stride` values (the first `dim_out` used, the rest 0):
    /// what each unit, then each input, adds to the output.
    readout: Vec<f32>,
    /// The output's constant term.
    bias: Vec<f32>,
    /// For groups of eight units with sliding windows (see [`Regressor::fit`]): term `t` of
    /// the eight units' weights side by side, `hidden / 8 × fan_in × 8` (derived, not
    /// stored); empty when the units are not so grouped.
    grouped: Vec<f32>,
    /// When every weight has one magnitude (as [`Regressor::fit`] draws them: signs times
    /// one scale), that magnitude, and `grouped`'s signs: entry `g · fan_in + t` is the
    /// byte offset in [`SIGN_MASKS`] of the mask of term `t` of group `g` (bit `j` of
    /// `offset / 32` is lane `j`'s sign; an offset, so that no shift is needed per term).
    /// Derived, not stored.
    signs: Option<(f32, Vec<u16>)>,
}

/// Readout row stride for `n` outputs: the next multiple of 8 (whole vector registers).
fn padded(n: usize) -> usize {
    n.div_ceil(8) * 8
}

/// Buffers of one query, reused between queries.
#[derive(Clone, Debug, Default)]
pub struct RegressorScratch {
    shuffled: Vec<f32>,
    units: Vec<f32>,
    acc: Vec<f32>,
    odd: Vec<f32>,
    /// The readout's values side by side, for the AVX2 path: the units (which it writes
    /// here, not into `units`), then the inputs.
    #[cfg(target_arch = "x86_64")]
    z: Vec<f32>,
    /// The rows of `z` that are not zero, even rows then odd rows (each with room for a
    /// vector's overrun).
    #[cfg(target_arch = "x86_64")]
    live: [Vec<u32>; 2],
}

impl Regressor {
    /// Fits the regressor on `rows` (row-major, `dim_in` query coordinates each: what the
    /// index holds) and `targets` (`dim_out` values per row), with the random units drawn
    /// from `seed`. Deterministic: the same inputs give the same bits on any thread count.
    pub fn fit(
        rows: &[f32],
        dim_in: usize,
        targets: &[f32],
        dim_out: usize,
        config: &RegressorConfig,
        seed: u64,
    ) -> Result<Self, ModelError> {
        let bad = |m: String| ModelError::Invalid(format!("angle regressor: {m}"));
        if dim_in == 0 || dim_out == 0 || rows.len() % dim_in != 0 {
            return Err(bad(format!(
                "{} values are not whole rows of {dim_in} inputs",
                rows.len()
            )));
        }
        let m = rows.len() / dim_in;
        if m < 2 || targets.len() != m * dim_out {
            return Err(bad(format!(
                "{m} rows and {} target values of {dim_out} per row (need ≥ 2 rows, one target \
                 row each)",
                targets.len()
            )));
        }
        if config.hidden == 0 || config.fan_in == 0 || config.fan_in > dim_in {
            return Err(bad(format!(
                "{} units of {} inputs each over {dim_in} inputs",
                config.hidden, config.fan_in
            )));
        }
        if !(config.ridge.is_finite() && config.ridge > 0.0) {
            return Err(bad(format!(
                "ridge strength {} must be positive",
                config.ridge
            )));
        }
        if let Some(i) = rows.iter().chain(targets).position(|v| !v.is_finite()) {
            return Err(bad(format!("value {i} of the fit data is not finite")));
        }
        // No more units than fit rows (rounded down to whole groups of eight): more could not
        // be told apart by the regression, and small databases fit in a moment.
        let h = config.hidden.min((m / 8).max(1) * 8);
        let k = config.fan_in;
        // Inputs centred and scaled to unit spread, so the random offsets are on their scale.
        let mean_in = rows.iter().map(|&v| f64::from(v)).sum::<f64>() / rows.len() as f64;
        let var = rows
            .iter()
            .map(|&v| (f64::from(v) - mean_in).powi(2))
            .sum::<f64>()
            / rows.len() as f64;
        let spread = if var > 0.0 { var.sqrt() } else { 1.0 };
        let mut state = seed ^ 0x0E1A_57C0_FFEE_D00D;
        let mut next = || {
            state = splitmix(state);
            state
        };
        // Enough shuffled blocks that the units' windows rarely coincide.
        // Units come in groups of eight whose windows slide by one input (unit j of a group
        // starts j after the group's start), so a query computes eight units with one vector
        // load per term; too few inputs for that and each unit gets its own window.
        let grouped = h % 8 == 0 && dim_in >= k + 7;
        let windows = if grouped {
            dim_in - k - 6
        } else {
            dim_in - k + 1
        };
        let slots = if grouped { h / 8 } else { h };
        let blocks = slots.div_ceil(windows).max(1);
        let mut orders = Vec::with_capacity(blocks * dim_in);
        for _ in 0..blocks {
            let mut o: Vec<u32> = (0..dim_in as u32).collect();
            for i in (1..dim_in).rev() {
                let j = (next() % (i as u64 + 1)) as usize;
                o.swap(i, j);
            }
            orders.extend(o);
        }
        let norm = 1.0 / ((k as f64).sqrt() * spread);
        let mut starts = Vec::with_capacity(h);
        let mut weights = Vec::with_capacity(h * k);
        let mut offsets = Vec::with_capacity(h);
        let mut group_start = 0;
        for u in 0..h {
            if !grouped || u % 8 == 0 {
                let slot = if grouped { u / 8 } else { u };
                let at = (next() % windows as u64) as usize;
                group_start = (slot % blocks) * dim_in + at;
            }
            let start = if grouped {
                group_start + u % 8
            } else {
                group_start
            };
            starts.push(start as u32);
            let mut sum = 0f64;
            for _ in 0..k {
                let w = if next() & 1 == 0 { norm } else { -norm };
                sum += w;
                weights.push(w);
            }
            // Uniform with spread 0.5 on the centred inputs; the centring folded in.
            let b = ((next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3f64.sqrt();
            offsets.push(b - sum * mean_in);
        }
        let d = h + dim_in;
        let z: Vec<f32> = rows
            .par_chunks(dim_in)
            .flat_map_iter(|x| {
                let mut zr = vec![0f32; d];
                for u in 0..h {
                    let s = starts[u] as usize;
                    let (block, at) = (s / dim_in, s % dim_in);
                    let order = &orders[block * dim_in + at..block * dim_in + at + k];
                    let mut pre = offsets[u];
                    for (&i, &w) in order.iter().zip(&weights[u * k..(u + 1) * k]) {
                        pre += w * f64::from(x[i as usize]);
                    }
                    zr[u] = pre.max(0.0) as f32;
                }
                for (o, &v) in zr[h..].iter_mut().zip(x) {
                    *o = ((f64::from(v) - mean_in) / spread) as f32;
                }
                zr
            })
            .collect();
        let (zmean, nz, cov) = sparse_moments(&z, d);
        let r = ridge(&cov, &nz, &zmean, targets, dim_out, m, config.ridge)?;
        let mut tmean = vec![0f64; dim_out];
        for t in targets.chunks_exact(dim_out) {
            for (a, &v) in tmean.iter_mut().zip(t) {
                *a += f64::from(v);
            }
        }
        tmean.iter_mut().for_each(|a| *a /= m as f64);
        // out = tmean + Σ_j (z_j − z̄_j) r_j, the inputs' part taken on raw coordinates.
        let stride = padded(dim_out);
        let mut readout = vec![0f32; d * stride];
        let mut bias = tmean;
        for o in 0..dim_out {
            let ro = &r[o * d..(o + 1) * d];
            for (j, &w) in ro.iter().enumerate() {
                bias[o] -= zmean[j] * w;
                let w_raw = if j < h {
                    w
                } else {
                    bias[o] -= w * mean_in / spread;
                    w / spread
                };
                readout[j * stride + o] = w_raw as f32;
            }
        }
        Self::from_parts(RegressorParts {
            dim_in,
            dim_out,
            fan_in: k,
            orders,
            starts,
            weights: weights.iter().map(|&w| w as f32).collect(),
            offsets: offsets.iter().map(|&b| b as f32).collect(),
            readout,
            bias: bias.iter().map(|&b| b as f32).collect(),
        })
    }

    /// A regressor from its parts, checked.
    pub fn from_parts(parts: RegressorParts) -> Result<Self, ModelError> {
        let RegressorParts {
            dim_in,
            dim_out,
            fan_in,
            orders,
            starts,
            weights,
            offsets,
            readout,
            bias,
        } = parts;
        let bad = |m: String| ModelError::Invalid(format!("angle regressor: {m}"));
        let hidden = starts.len();
        let stride = padded(dim_out);
        let blocks = orders.len().checked_div(dim_in).unwrap_or(0);
        let shapes_ok = dim_in > 0
            && dim_out > 0
            && hidden > 0
            && (1..=dim_in).contains(&fan_in)
            && blocks > 0
            && orders.len() == blocks * dim_in
            && hidden.checked_mul(fan_in) == Some(weights.len())
            && offsets.len() == hidden
            && hidden
                .checked_add(dim_in)
                .and_then(|n| n.checked_mul(stride))
                == Some(readout.len())
            && bias.len() == dim_out;
        if !shapes_ok {
            return Err(bad(format!(
                "{dim_in} inputs, {dim_out} outputs, {hidden} units of {fan_in}: got {} order \
                 values, {} weights, {} offsets, {} readout weights, {} biases",
                orders.len(),
                weights.len(),
                offsets.len(),
                readout.len(),
                bias.len()
            )));
        }
        for (b, order) in orders.chunks_exact(dim_in).enumerate() {
            let mut seen = vec![false; dim_in];
            for &i in order {
                if i as usize >= dim_in || std::mem::replace(&mut seen[i as usize], true) {
                    return Err(bad(format!(
                        "block {b} is not an order of the {dim_in} inputs"
                    )));
                }
            }
        }
        if let Some(u) = starts
            .iter()
            .position(|&s| s as usize / dim_in >= blocks || s as usize % dim_in + fan_in > dim_in)
        {
            return Err(bad(format!(
                "unit {u}'s window ({}) leaves its block",
                starts[u]
            )));
        }
        if weights
            .iter()
            .chain(&offsets)
            .chain(&readout)
            .chain(&bias)
            .any(|v| !v.is_finite())
        {
            return Err(bad("a weight is not finite".into()));
        }
        if let Some(v) = weights
            .iter()
            .chain(&offsets)
            .chain(&readout)
            .chain(&bias)
            .find(|v| v.abs() > MAX_WEIGHT)
        {
            return Err(bad(format!(
                "a weight of {v:e} is beyond ±{MAX_WEIGHT:e} (no fit gives one)"
            )));
        }
        if readout
            .chunks_exact(stride)
            .any(|row| row[dim_out..].iter().any(|&v| v != 0.0))
        {
            return Err(bad("a readout row's padding is not zero".into()));
        }
        let is_grouped = hidden % 8 == 0
            && starts.chunks_exact(8).all(|g| {
                g.iter().enumerate().all(|(j, &s)| s == g[0] + j as u32)
                    && (g[7] as usize % dim_in) + fan_in <= dim_in
            });
        let mut grouped = Vec::new();
        if is_grouped {
            grouped.reserve(hidden * fan_in);
            for g in 0..hidden / 8 {
                for t in 0..fan_in {
                    for j in 0..8 {
                        grouped.push(weights[(8 * g + j) * fan_in + t]);
                    }
                }
            }
        }
        // A sign flips a product exactly (rounding is symmetric), so such a model's terms
        // are its inputs times the one scale, signs flipped: two bytes per term instead of
        // a vector of weights (AVX2 path).
        let signs = weights
            .first()
            .map(|w| w.abs())
            .filter(|&m| !grouped.is_empty() && weights.iter().all(|w| w.abs() == m))
            .map(|m| {
                let offsets = grouped
                    .chunks_exact(8)
                    .map(|lanes| {
                        let bits = lanes
                            .iter()
                            .enumerate()
                            .fold(0u16, |b, (j, w)| b | (u16::from(w.is_sign_negative()) << j));
                        bits * size_of::<[u32; 8]>() as u16
                    })
                    .collect();
                (m, offsets)
            });
        Ok(Self {
            dim_in,
            dim_out,
            hidden,
            fan_in,
            blocks,
            orders,
            starts,
            weights,
            offsets,
            readout,
            bias,
            grouped,
            signs,
        })
    }

    /// Query coordinates in.
    pub fn dim_in(&self) -> usize {
        self.dim_in
    }

    /// Angles out.
    pub fn dim_out(&self) -> usize {
        self.dim_out
    }

    /// Random units.
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// The angles estimated from the query coordinates `x` into `out` (allocates its
    /// buffers; [`Self::predict_into`] reuses them).
    pub fn predict(&self, x: &[f32], out: &mut [f32]) -> Result<(), ModelError> {
        self.predict_into(x, out, &mut RegressorScratch::default())
    }

    /// [`Self::predict`] with reusable buffers: no allocation after the first query.
    pub fn predict_into(
        &self,
        x: &[f32],
        out: &mut [f32],
        scratch: &mut RegressorScratch,
    ) -> Result<(), ModelError> {
        if x.len() != self.dim_in || out.len() != self.dim_out {
            return Err(ModelError::Invalid(format!(
                "angle regressor {} → {}: got {} inputs and room for {}",
                self.dim_in,
                self.dim_out,
                x.len(),
                out.len()
            )));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(ModelError::Invalid(format!(
                "angle regressor: input {i} is not finite"
            )));
        }
        scratch.shuffled.resize(self.blocks * self.dim_in, 0.0);
        scratch.units.resize(self.hidden, 0.0);
        scratch.acc.resize(padded(self.dim_out), 0.0);
        scratch.odd.resize(padded(self.dim_out), 0.0);
        #[cfg(target_arch = "x86_64")]
        if avx2() {
            // SAFETY: the CPU has AVX2 (checked at run time).
            unsafe { predict_avx2(self, x, scratch) };
            out.copy_from_slice(&scratch.acc[..self.dim_out]);
            return Ok(());
        }
        predict_body(self, x, scratch);
        out.copy_from_slice(&scratch.acc[..self.dim_out]);
        Ok(())
    }

    /// Little-endian image: `dim_in`, `dim_out`, `hidden`, `fan_in`, `blocks` (u32), the
    /// orders and window starts (u32), then weights, offsets, readout and bias (f32).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        let words = [
            self.dim_in,
            self.dim_out,
            self.hidden,
            self.fan_in,
            self.blocks,
        ];
        for v in words {
            out.extend_from_slice(&(v as u32).to_le_bytes());
        }
        for v in self.orders.iter().chain(&self.starts) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in self
            .weights
            .iter()
            .chain(&self.offsets)
            .chain(&self.readout)
            .chain(&self.bias)
        {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Decodes [`Regressor::to_bytes`], checking lengths and values.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        let bad = |m: String| ModelError::Invalid(format!("angle regressor section: {m}"));
        if bytes.len() < 20 || bytes.len() % 4 != 0 {
            return Err(bad(format!("{} bytes is not a regressor", bytes.len())));
        }
        let word = |i: usize| {
            u32::from_le_bytes([
                bytes[4 * i],
                bytes[4 * i + 1],
                bytes[4 * i + 2],
                bytes[4 * i + 3],
            ])
        };
        let [dim_in, dim_out, hidden, fan_in, blocks] = [0, 1, 2, 3, 4].map(|i| word(i) as usize);
        let stride = padded(dim_out);
        let lens = (|| {
            let orders = blocks.checked_mul(dim_in)?;
            let weights = hidden.checked_mul(fan_in)?;
            let readout = hidden.checked_add(dim_in)?.checked_mul(stride)?;
            let total = 5usize
                .checked_add(orders)?
                .checked_add(hidden)?
                .checked_add(weights)?
                .checked_add(hidden)?
                .checked_add(readout)?
                .checked_add(dim_out)?;
            Some((orders, weights, readout, total))
        })();
        let Some((n_orders, n_weights, n_readout, total)) = lens else {
            return Err(bad("its dimensions overflow".into()));
        };
        if total != bytes.len() / 4 {
            return Err(bad(format!(
                "{dim_in} inputs, {dim_out} outputs, {hidden} units of {fan_in} in {blocks} \
                 blocks do not fit {} bytes",
                bytes.len()
            )));
        }
        let mut at = 5;
        let mut take_u32 = |n: usize| {
            let v: Vec<u32> = (at..at + n).map(word).collect();
            at += n;
            v
        };
        let orders = take_u32(n_orders);
        let starts = take_u32(hidden);
        let floats: Vec<f32> = (5 + n_orders + hidden..total)
            .map(|i| f32::from_bits(word(i)))
            .collect();
        let (weights, rest) = floats.split_at(n_weights);
        let (offsets, rest) = rest.split_at(hidden);
        let (readout, bias) = rest.split_at(n_readout);
        Self::from_parts(RegressorParts {
            dim_in,
            dim_out,
            fan_in,
            orders,
            starts,
            weights: weights.to_vec(),
            offsets: offsets.to_vec(),
            readout: readout.to_vec(),
            bias: bias.to_vec(),
        })
    }
}

/// The parts of a [`Regressor`] ([`Regressor::from_parts`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RegressorParts {
    /// Query coordinates in.
    pub dim_in: usize,
    /// Angles out.
    pub dim_out: usize,
    /// Inputs each unit sums.
    pub fan_in: usize,
    /// Random orders of the inputs, `dim_in` indices each.
    pub orders: Vec<u32>,
    /// Each unit's window: `block × dim_in + offset` (one per unit).
    pub starts: Vec<u32>,
    /// `fan_in` weights per unit.
    pub weights: Vec<f32>,
    /// One offset per unit.
    pub offsets: Vec<f32>,
    /// `(units + dim_in)` rows of `dim_out` rounded up to a multiple of 8 (padding zero).
    pub readout: Vec<f32>,
    /// `dim_out` constant terms.
    pub bias: Vec<f32>,
}

/// Copies the inputs into the model's shuffled orders.
#[inline(always)]
fn shuffle(p: &Regressor, x: &[f32], s: &mut RegressorScratch) {
    for (dst, order) in s
        .shuffled
        .chunks_exact_mut(p.dim_in)
        .zip(p.orders.chunks_exact(p.dim_in))
    {
        for (d, &i) in dst.iter_mut().zip(order) {
            *d = x[i as usize];
        }
    }
}

/// One query without vector instructions: shuffle, units, readout. The sums run in the same
/// order as [`predict_avx2`]'s (each unit: its offset, then its terms in order; the readout:
/// even rows and odd rows apart, then their sum, then the bias; no fused multiply-add), so
/// both give the same bits.
fn predict_body(p: &Regressor, x: &[f32], s: &mut RegressorScratch) {
    shuffle(p, x, s);
    let k = p.fan_in;
    if p.grouped.is_empty() {
        for (((u, &start), ws), &off) in s
            .units
            .iter_mut()
            .zip(&p.starts)
            .zip(p.weights.chunks_exact(k))
            .zip(&p.offsets)
        {
            let v = &s.shuffled[start as usize..start as usize + k];
            let mut pre = off;
            for (a, b) in v.iter().zip(ws) {
                pre += a * b;
            }
            *u = pre.max(0.0);
        }
    } else {
        // Lane j of a group is unit j, whose term t is the shuffled input at the group's
        // start + j + t.
        for (((us, ws), offs), sts) in s
            .units
            .chunks_exact_mut(8)
            .zip(p.grouped.chunks_exact(8 * k))
            .zip(p.offsets.chunks_exact(8))
            .zip(p.starts.chunks_exact(8))
        {
            let base = sts[0] as usize;
            for (j, u) in us.iter_mut().enumerate() {
                let mut pre = offs[j];
                for t in 0..k {
                    pre += s.shuffled[base + t + j] * ws[t * 8 + j];
                }
                *u = pre.max(0.0);
            }
        }
    }
    let stride = s.acc.len();
    s.acc.fill(0.0);
    s.odd.fill(0.0);
    let rows = s.units.iter().chain(x).zip(p.readout.chunks_exact(stride));
    for (r, (&z, row)) in rows.enumerate() {
        let part = if r & 1 == 0 { &mut s.acc } else { &mut s.odd };
        for (a, &w) in part.iter_mut().zip(row) {
            *a += z * w;
        }
    }
    for (o, (v, &odd)) in s.acc.iter_mut().zip(&s.odd).enumerate() {
        *v = (*v + odd) + p.bias.get(o).copied().unwrap_or(0.0);
    }
}

/// [`predict_body`] in AVX2 registers: eight units per vector (four groups in flight), the
/// readout eight outputs per vector (up to [`READOUT_GROUPS`] vectors, two partial sums).
///
/// # Safety
/// The CPU must have AVX2, and `s`'s buffers must be sized for `p` (as
/// [`Regressor::predict_into`] does).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn predict_avx2(p: &Regressor, x: &[f32], s: &mut RegressorScratch) {
    let stride = s.acc.len();
    let groups_out = stride / 8;
    if p.grouped.is_empty() || groups_out > READOUT_GROUPS {
        predict_body(p, x, s);
        return;
    }
    shuffle(p, x, s);
    let k = p.fan_in;
    let groups = p.hidden / 8;
    // Bounds: `from_parts` checked that every group's windows (start + 7 + fan_in) stay in
    // their block, so every load below is inside `shuffled`, `grouped` and `offsets`.
    let off = p.offsets.as_ptr();
    // The units go straight into the readout's values, the inputs after them.
    s.z.resize(p.hidden + p.dim_in, 0.0);
    let units = s.z.as_mut_ptr();
    // SAFETY (both arms): groups 0..groups exist; see the bounds note above.
    match &p.signs {
        Some((scale, signs)) => {
            // Each input times the scale once: a term is then that product, its sign
            // flipped where the weight is negative, the same bits as the input times the
            // weight.
            for v in s.shuffled.iter_mut() {
                *v *= scale;
            }
            unsafe { all_units_avx2::<true>(p, &s.shuffled, &[], signs, off, units, groups, k) };
        }
        None => unsafe {
            all_units_avx2::<false>(p, &s.shuffled, &p.grouped, &[], off, units, groups, k)
        },
    }
    // Which of the readout's rows are not zero: a zero adds nothing (below), and about half
    // the units are zero, so their rows are not read.
    s.z[p.hidden..].copy_from_slice(x);
    // SAFETY: AVX2 (this function's contract).
    unsafe { live_rows_avx2(&s.z, &mut s.live) };
    let mut out = [0f32; 8 * READOUT_GROUPS];
    let (z, [even, odd]) = (&s.z[..], &s.live);
    // SAFETY: the readout holds hidden + dim_in rows of 8 × groups_out values, one per value
    // of `z`, and the live rows index `z`.
    unsafe {
        match groups_out {
            1 => readout_avx2::<1>(p, z, even, odd, &mut out),
            2 => readout_avx2::<2>(p, z, even, odd, &mut out),
            3 => readout_avx2::<3>(p, z, even, odd, &mut out),
            _ => readout_avx2::<4>(p, z, even, odd, &mut out),
        }
    }
    for (o, v) in s.acc.iter_mut().enumerate() {
        *v = out[o] + p.bias.get(o).copied().unwrap_or(0.0);
    }
}

/// For each byte, eight lanes holding the sign bit where the byte's bit of that lane is set.
#[cfg(target_arch = "x86_64")]
#[repr(align(32))]
struct SignMasks([[u32; 8]; 256]);

#[cfg(target_arch = "x86_64")]
static SIGN_MASKS: SignMasks = {
    let mut t = [[0u32; 8]; 256];
    let mut m = 0;
    while m < 256 {
        let mut j = 0;
        while j < 8 {
            if (m >> j) & 1 == 1 {
                t[m][j] = 0x8000_0000;
            }
            j += 1;
        }
        m += 1;
    }
    SignMasks(t)
};

/// Every unit (`groups` groups of eight) into `units`: four groups at a time (four sums in
/// flight, in registers), then one at a time.
///
/// # Safety
/// As [`units_avx2`], for groups `0..groups`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn all_units_avx2<const SIGNED: bool>(
    p: &Regressor,
    sh: &[f32],
    w: &[f32],
    signs: &[u16],
    off: *const f32,
    units: *mut f32,
    groups: usize,
    k: usize,
) {
    let mut g = 0;
    while g + 4 <= groups {
        // SAFETY: groups g..g + 4 exist (the caller's contract).
        unsafe { units_avx2::<4, SIGNED>(p, sh, w, signs, off, units, g, k) };
        g += 4;
    }
    while g < groups {
        // SAFETY: as above, for one group.
        unsafe { units_avx2::<1, SIGNED>(p, sh, w, signs, off, units, g, k) };
        g += 1;
    }
}

/// Units of groups `g .. g + N` (eight per group) into `units`. Term `t` of a group is its
/// window's input times the weights `w` (`8 · ((g + q) · k + t)` onwards), or, with
/// `SIGNED`, for a model whose weights are signs times one scale, the input already times
/// that scale with its sign flipped where the weight is negative (the mask at offset
/// `signs[(g + q) · k + t]` of [`SIGN_MASKS`]): the bits the product with the weight gives,
/// since rounding is symmetric.
///
/// # Safety
/// AVX2; the groups exist and their windows lie inside `sh` (checked by `from_parts`), and
/// `w` holds their weights (`SIGNED` off) or `signs` their offsets of masks (`SIGNED` on).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn units_avx2<const N: usize, const SIGNED: bool>(
    p: &Regressor,
    sh: &[f32],
    w: &[f32],
    signs: &[u16],
    off: *const f32,
    units: *mut f32,
    g: usize,
    k: usize,
) {
    use std::arch::x86_64::*;
    let base: [usize; N] = std::array::from_fn(|q| p.starts[8 * (g + q)] as usize);
    let masks = SIGN_MASKS.0.as_ptr().cast::<u8>();
    // SAFETY (whole body): the caller's contract; an offset is one of the 256 masks'.
    let mut a: [__m256; N] =
        std::array::from_fn(|q| unsafe { _mm256_loadu_ps(off.add(8 * (g + q))) });
    for t in 0..k {
        for q in 0..N {
            unsafe {
                let v = _mm256_loadu_ps(sh.as_ptr().add(base[q] + t));
                let term = if SIGNED {
                    let at = *signs.get_unchecked((g + q) * k + t) as usize;
                    _mm256_xor_ps(v, _mm256_load_ps(masks.add(at).cast()))
                } else {
                    _mm256_mul_ps(v, _mm256_loadu_ps(w.as_ptr().add(((g + q) * k + t) * 8)))
                };
                a[q] = _mm256_add_ps(a[q], term);
            }
        }
    }
    for (q, aq) in a.iter().enumerate() {
        unsafe {
            _mm256_storeu_ps(
                units.add(8 * (g + q)),
                _mm256_max_ps(*aq, _mm256_setzero_ps()),
            )
        };
    }
}

/// For each byte, the positions (0–7) of its set bits, lowest first, one per byte.
#[cfg(target_arch = "x86_64")]
const SET_BITS: [u64; 256] = {
    let mut t = [0u64; 256];
    let mut m = 0;
    while m < 256 {
        let (mut b, mut n, mut v) = (0, 0, 0u64);
        while b < 8 {
            if (m >> b) & 1 == 1 {
                v |= (b as u64) << (8 * n);
                n += 1;
            }
            b += 1;
        }
        t[m] = v;
        m += 1;
    }
    t
};

/// The indices of the values of `z` that are not zero (NaN counts as not zero), even
/// indices into `live[0]` and odd ones into `live[1]`, each in increasing order; each list
/// is left with its length, and room behind it for a vector's overrun.
///
/// # Safety
/// AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn live_rows_avx2(z: &[f32], live: &mut [Vec<u32>; 2]) {
    use std::arch::x86_64::*;
    for l in live.iter_mut() {
        l.clear();
        // Every index could be live; 8 more for the last vector's overrun. Written through
        // the spare capacity and the length set at the end: nothing to clear first.
        l.reserve(z.len() + 8);
    }
    let mut n = [0usize; 2];
    let zero = _mm256_setzero_ps();
    let blocks = z.len() / 8;
    for b in 0..blocks {
        // SAFETY: block b lies in `z`; each list has room for 8 past its count, which is at
        // most the indices below 8 · b.
        unsafe {
            let v = _mm256_loadu_ps(z.as_ptr().add(8 * b));
            let m = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_NEQ_UQ>(v, zero)) as usize;
            let base = _mm256_set1_epi32(8 * b as i32);
            // Lane j's index has lane j's parity (8 · b is even).
            for (parity, bits) in [(0, m & 0x55), (1, m & 0xAA)] {
                let at = _mm_cvtsi64_si128(SET_BITS[bits] as i64);
                let idx = _mm256_add_epi32(_mm256_cvtepu8_epi32(at), base);
                let list = live[parity].as_mut_ptr().add(n[parity]);
                _mm256_storeu_si256(list.cast(), idx);
                n[parity] += bits.count_ones() as usize;
            }
        }
    }
    for (r, &v) in z.iter().enumerate().skip(8 * blocks) {
        // NaN is not equal to zero either: kept, as the vector compare keeps it.
        if v != 0.0 {
            // SAFETY: the count stays below the capacity (at most one per index).
            unsafe { live[r & 1].as_mut_ptr().add(n[r & 1]).write(r as u32) };
            n[r & 1] += 1;
        }
    }
    for (l, &n) in live.iter_mut().zip(&n) {
        // SAFETY: the first n values were written above, within the capacity.
        unsafe { l.set_len(n) };
    }
}

/// The readout, `G` vectors of 8 outputs, even and odd rows in separate sums, into `out`,
/// over the rows whose value is not zero (`even`, `odd`: [`live_rows_avx2`]). A zero row
/// would add ±0 to a sum that starts at +0 and can never become −0 (in round-to-nearest a
/// sum is −0 only if both terms are), so leaving it out changes no bit: the sums are those
/// of every row in order, as [`predict_body`] adds them.
///
/// # Safety
/// AVX2; the readout's rows are `8 × G` values, one row per value of `z`, and `even` and
/// `odd` index `z`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn readout_avx2<const G: usize>(
    p: &Regressor,
    z: &[f32],
    even: &[u32],
    odd: &[u32],
    out: &mut [f32; 8 * READOUT_GROUPS],
) {
    use std::arch::x86_64::*;
    let stride = 8 * G;
    let rows = p.readout.as_ptr();
    let zero = _mm256_setzero_ps();
    let mut acc = [[zero; G]; 2];
    // One row into sum `part` (0 even, 1 odd).
    let mut add = |part: usize, r: u32| {
        let r = r as usize;
        // SAFETY: row r exists and z[r] too (the caller's contract).
        unsafe {
            let b = _mm256_set1_ps(*z.get_unchecked(r));
            for (gi, a) in acc[part].iter_mut().enumerate() {
                let wv = _mm256_loadu_ps(rows.add(r * stride + 8 * gi));
                *a = _mm256_add_ps(*a, _mm256_mul_ps(b, wv));
            }
        }
    };
    // The two sums side by side (independent chains), then the longer one's rest.
    let both = even.len().min(odd.len());
    for (&e, &o) in even.iter().zip(odd) {
        add(0, e);
        add(1, o);
    }
    for &e in &even[both..] {
        add(0, e);
    }
    for &o in &odd[both..] {
        add(1, o);
    }
    for (gi, (&e, &o)) in acc[0].iter().zip(&acc[1]).enumerate() {
        // SAFETY: `out` holds READOUT_GROUPS ≥ G vectors.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr().add(8 * gi), _mm256_add_ps(e, o)) };
    }
}

/// Outputs up to `8 ×` this keep their readout accumulators in registers.
#[cfg(target_arch = "x86_64")]
const READOUT_GROUPS: usize = 4;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_values::sparse_values;

    /// A test model's shape (the fit rows are the builder's business, not `fit`'s).
    fn config(hidden: usize, fan_in: usize, ridge: f64) -> RegressorConfig {
        RegressorConfig {
            hidden,
            fan_in,
            ridge,
            fit_rows: 0,
        }
    }

    /// Rows of 8 inputs in 0..=127 and two targets: a linear one and a bent one.
    fn data(m: usize) -> (Vec<f32>, Vec<f32>) {
        let mut s = 7u64;
        let mut rows = Vec::new();
        let mut t = Vec::new();
        for _ in 0..m {
            let x: Vec<f32> = (0..8)
                .map(|_| {
                    s = splitmix(s);
                    (s % 128) as f32
                })
                .collect();
            t.push(0.5 * x[0] - 0.25 * x[3] + 3.0);
            t.push((x[1] - 64.0).abs() * 0.5);
            rows.extend(x);
        }
        (rows, t)
    }

    fn rms(p: &Regressor, rows: &[f32], t: &[f32]) -> f64 {
        let mut out = [0f32; 2];
        let mut s = 0.0;
        for (x, tt) in rows.chunks_exact(8).zip(t.chunks_exact(2)) {
            p.predict(x, &mut out).unwrap();
            s += out
                .iter()
                .zip(tt)
                .map(|(a, b)| f64::from(a - b).powi(2))
                .sum::<f64>();
        }
        (s / t.len() as f64).sqrt()
    }

    #[test]
    fn learns_linear_and_bent_targets_on_held_out_rows() {
        let (rows, t) = data(3000);
        let cfg = config(128, 4, 1e-4);
        let p = Regressor::fit(&rows[..2000 * 8], 8, &t[..4000], 2, &cfg, 1).unwrap();
        // A linear model cannot follow |x − 64| (uncorrelated with x): it leaves ≈ 9.2 RMS on
        // that target, ≈ 6.5 over both. The units bend it.
        let held = rms(&p, &rows[2000 * 8..], &t[4000..]);
        assert!(held < 4.0, "held-out RMS {held}");
        // The purely linear part is learnt almost exactly.
        let mut out = [0f32; 2];
        p.predict(&rows[..8], &mut out).unwrap();
        assert!((out[0] - t[0]).abs() < 1.0, "{} vs {}", out[0], t[0]);
    }

    #[test]
    fn deterministic_and_round_trips() {
        let (rows, t) = data(600);
        let cfg = config(64, 3, 1e-3);
        let a = Regressor::fit(&rows, 8, &t, 2, &cfg, 5).unwrap();
        let b = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap()
            .install(|| Regressor::fit(&rows, 8, &t, 2, &cfg, 5).unwrap());
        assert_eq!(a, b);
        let c = Regressor::fit(&rows, 8, &t, 2, &cfg, 6).unwrap();
        assert_ne!(a, c, "the seed draws the units");
        let back = Regressor::from_bytes(&a.to_bytes()).unwrap();
        assert_eq!(back, a);
        assert_eq!(back.to_bytes(), a.to_bytes());
    }

    #[test]
    fn predict_is_the_stored_model() {
        let (rows, t) = data(400);
        let cfg = config(37, 5, 1e-3);
        let p = Regressor::fit(&rows, 8, &t, 2, &cfg, 9).unwrap();
        let mut scratch = RegressorScratch::default();
        for x in rows.chunks_exact(8).take(50) {
            // The model read straight from its parts, in f64.
            let mut want = p.bias.iter().map(|&b| f64::from(b)).collect::<Vec<_>>();
            for u in 0..p.hidden {
                let s = p.starts[u] as usize;
                let mut pre = f64::from(p.offsets[u]);
                for j in 0..p.fan_in {
                    let i = p.orders[s + j] as usize;
                    pre += f64::from(p.weights[u * p.fan_in + j]) * f64::from(x[i]);
                }
                for (o, w) in want.iter_mut().enumerate() {
                    *w += pre.max(0.0) * f64::from(p.readout[u * 8 + o]);
                }
            }
            for (i, &v) in x.iter().enumerate() {
                for (o, w) in want.iter_mut().enumerate() {
                    *w += f64::from(v) * f64::from(p.readout[(p.hidden + i) * 8 + o]);
                }
            }
            let mut got = [0f32; 2];
            p.predict_into(x, &mut got, &mut scratch).unwrap();
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (f64::from(*g) - w).abs() < 1e-3 * (1.0 + w.abs()),
                    "{g} vs {w}"
                );
            }
        }
    }

    #[test]
    fn grouped_units_give_the_stored_model() {
        // 16 inputs (8 of them noise): room for groups of eight sliding windows of 4.
        let (rows8, t) = data(300);
        let rows: Vec<f32> = rows8
            .chunks_exact(8)
            .enumerate()
            .flat_map(|(r, x)| {
                let mut v = x.to_vec();
                v.extend((0..8).map(|j| ((r * 31 + j * 17) % 128) as f32));
                v
            })
            .collect();
        let cfg = config(40, 4, 1e-3);
        let p = Regressor::fit(&rows, 16, &t, 2, &cfg, 3).unwrap();
        assert_eq!(
            p.grouped.len(),
            40 * 4,
            "the fit lays the units out in groups"
        );
        let mut scratch = RegressorScratch::default();
        for x in rows.chunks_exact(16).take(40) {
            let mut got = [0f32; 2];
            p.predict_into(x, &mut got, &mut scratch).unwrap();
            // The same model without the grouped layout, unit by unit.
            let mut plain = p.clone();
            plain.grouped.clear();
            let mut want = [0f32; 2];
            plain.predict(x, &mut want).unwrap();
            assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits));
        }
        // The portable loop and the AVX2 one agree bit for bit.
        for x in rows.chunks_exact(16).take(40) {
            let mut got = [0f32; 2];
            p.predict_into(x, &mut got, &mut scratch).unwrap();
            predict_body(&p, x, &mut scratch);
            let portable: Vec<u32> = scratch.acc[..2].iter().map(|v| v.to_bits()).collect();
            assert_eq!(got.map(f32::to_bits).to_vec(), portable);
        }
        let back = Regressor::from_bytes(&p.to_bytes()).unwrap();
        assert_eq!(back, p, "the layout is derived again on load");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(96))]
        /// The AVX2 path, whose readout skips the rows of zero units and inputs, gives the
        /// portable path's bits (which adds every row), on grouped models with many zero
        /// units, zero and −0 inputs, readout weights of both signs, and outputs of one to
        /// four vectors; `dim_in` 21 leaves a tail of values past the last whole vector.
        #[test]
        fn the_avx2_readout_over_live_rows_gives_the_portable_bits(
            seed in 0u64..1 << 40,
            groups in 1usize..6,
            blocks in 1usize..3,
            dim_out in 1usize..33,
            dim_in in proptest::sample::select(vec![21usize, 24]),
            signed in proptest::bool::ANY,
        ) {
            let fan_in = 4;
            let hidden = 8 * groups;
            let mut orders = Vec::new();
            for b in 0..blocks {
                let mut o: Vec<u32> = (0..dim_in as u32).collect();
                for i in (1..dim_in).rev() {
                    o.swap(i, (splitmix(seed ^ (b * 977 + i) as u64) % (i as u64 + 1)) as usize);
                }
                orders.extend(o);
            }
            let windows = (dim_in - fan_in - 6) as u64;
            let starts: Vec<u32> = (0..hidden)
                .map(|u| {
                    let g = (u / 8) as u64;
                    let at = splitmix(seed ^ (g << 20)) % windows;
                    ((g as usize % blocks) * dim_in + at as usize + u % 8) as u32
                })
                .collect();
            let stride = padded(dim_out);
            let mut readout = sparse_values(seed ^ 3, (hidden + dim_in) * stride, 2);
            for row in readout.chunks_exact_mut(stride) {
                row[dim_out..].fill(0.0);
            }
            // Offsets mostly negative: about half the units are zero.
            let offsets: Vec<f32> = sparse_values(seed ^ 4, hidden, 1)
                .iter()
                .map(|v| v - 0.5)
                .collect();
            let p = Regressor::from_parts(RegressorParts {
                dim_in,
                dim_out,
                fan_in,
                orders,
                starts,
                weights: if signed {
                    // Signs times one scale, as the fit draws them: the sign-byte units.
                    let scale = sparse_values(seed ^ 6, 1, 0)[0].abs().max(1e-30);
                    (0..hidden * fan_in)
                        .map(|i| if splitmix(seed ^ i as u64) & 1 == 0 { scale } else { -scale })
                        .collect()
                } else {
                    sparse_values(seed ^ 1, hidden * fan_in, 1)
                },
                offsets,
                readout,
                bias: sparse_values(seed ^ 5, dim_out, 4),
            })
            .unwrap();
            proptest::prop_assert!(!p.grouped.is_empty());
            proptest::prop_assert_eq!(p.signs.is_some(), signed);
            let mut scratch = RegressorScratch::default();
            let mut got = vec![0f32; dim_out];
            for q in 0..8u64 {
                let x = sparse_values(seed ^ (q << 32), dim_in, 3);
                p.predict_into(&x, &mut got, &mut scratch).unwrap();
                predict_body(&p, &x, &mut scratch);
                let want: Vec<u32> = scratch.acc[..dim_out].iter().map(|v| v.to_bits()).collect();
                let got: Vec<u32> = got.iter().map(|v| v.to_bits()).collect();
                proptest::prop_assert_eq!(got, want);
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn live_rows_are_the_values_not_zero_by_parity() {
        if !avx2() {
            return;
        }
        for n in [0usize, 1, 7, 8, 9, 23, 64, 70] {
            let mut z = sparse_values(n as u64, n, 4);
            if n > 2 {
                z[1] = f32::NAN;
            }
            let mut live = [Vec::new(), Vec::new()];
            // SAFETY: the CPU has AVX2 (checked above).
            unsafe { live_rows_avx2(&z, &mut live) };
            for (parity, got) in live.iter().enumerate() {
                let want: Vec<u32> = (0..n as u32)
                    .filter(|&r| r as usize % 2 == parity && !(z[r as usize] == 0.0))
                    .collect();
                assert_eq!(got, &want, "n {n}, parity {parity}");
            }
        }
    }

    #[test]
    fn bad_inputs_are_refused() {
        let (rows, t) = data(50);
        let cfg = RegressorConfig::default();
        let small = config(8, 2, 1e-3);
        // More inputs per unit than there are inputs.
        assert!(Regressor::fit(&rows, 8, &t, 2, &cfg, 1).is_err());
        assert!(Regressor::fit(&rows[..7], 8, &t, 2, &small, 1).is_err());
        assert!(Regressor::fit(&rows, 8, &t[..3], 2, &small, 1).is_err());
        let mut nan = rows.clone();
        nan[9] = f32::NAN;
        let e = Regressor::fit(&nan, 8, &t, 2, &small, 1).unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
        let p = Regressor::fit(&rows, 8, &t, 2, &small, 1).unwrap();
        let mut out = [0f32; 2];
        assert!(p.predict(&rows[..7], &mut out).is_err());
        assert!(p.predict(&nan[8..16], &mut out).is_err());
        let bytes = p.to_bytes();
        assert!(Regressor::from_bytes(&bytes[..bytes.len() - 4]).is_err());
        let mut wrong = bytes.clone();
        wrong[20..24].copy_from_slice(&99u32.to_le_bytes()); // an input beyond the 8
        let e = Regressor::from_bytes(&wrong).unwrap_err();
        assert!(e.to_string().contains("not an order"), "{e}");
    }
}
