//! A learnt linear reduction of the HLAC features before they are indexed.
//!
//! 1,600 contour HLAC counts per image are sparse (≈ 15 % non-zero) and strongly correlated:
//! their first 128 principal components hold ≈ 95 % of the variance, and nearest-neighbour
//! answers on those 128 components match the full features' within the noise of the
//! evaluation (docs/accuracy.md). Indexing 128 bytes per entry instead of 1,600 makes every
//! search read 12× less memory, so the per-frame time is short and nearly uniform (the
//! database fits in the core's L2 cache).
//!
//! The map is affine, `y = bias + x · W`, learnt by principal component analysis on the
//! database's own features, and scaled so the projected coordinates fill bytes centred on
//! 64; each output is rounded and clamped to `0..=127`. Rounding keeps the index's compact
//! byte rows, and values below 128 keep its byte distance kernels on their fast path (a
//! byte of 128 or more sends a block to an exact scalar fallback, ≈ 10× slower), so every
//! entry costs the same. Only a rotation plus one common scale is
//! applied, so Euclidean distances between projected features approximate the original
//! ones (times the scale) up to the discarded variance and the rounding.

use copycat_base::splitmix64 as splitmix;
use rayon::prelude::*;

use crate::ModelError;

/// Largest magnitude of a stored weight or offset: a fit maps features to coordinates of at
/// most [`MAX_COORDINATE`] with weights far below this; a file with more is damaged.
pub const MAX_WEIGHT: f32 = 1e6;

/// Most rows the principal components are fitted on (the first entries of the database,
/// which are an independent sample: every entry's pose and look come from its own seed).
pub const FIT_ROWS: usize = 4096;

/// Subspace iterations of the fit. The basis only has to span the dominant subspace
/// (distances do not depend on a rotation within it), which converges quickly: on the
/// default database's features, 8 iterations capture 94.90 % of the variance in 128
/// coordinates against 94.93 % for the exact eigenvectors.
const ITERATIONS: usize = 8;

/// Projected coordinates of the fit sample reach at most this far from [`CENTRE`] (the
/// rest of the byte range is margin for frames beyond the sample's).
const HALF_RANGE: f64 = 60.0;

/// The value a coordinate at the sample's mean gets.
const CENTRE: f64 = 64.0;

/// Largest coordinate: the index's byte kernels are exact and fastest below 128.
pub const MAX_COORDINATE: f32 = 127.0;

/// An affine map from `dim_in` features to `dim_out` byte-valued coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct Projection {
    dim_in: usize,
    dim_out: usize,
    /// `dim_in` rows of `dim_out` weights: row `i` is what feature `i` adds per unit.
    weights: Vec<f32>,
    bias: Vec<f32>,
}

impl Projection {
    /// Fits the map on `rows` (row-major, `dim_in` values each) by principal component
    /// analysis: the mean, the covariance, its `dim_out` dominant eigenvectors by subspace
    /// iteration from a basis seeded by `seed`, and one scale for all coordinates.
    /// Deterministic: the same rows and seed give the same bits on any machine and thread
    /// count (every sum runs in a fixed order, in `f64`).
    pub fn fit(rows: &[f32], dim_in: usize, dim_out: usize, seed: u64) -> Result<Self, ModelError> {
        Self::fit_with(rows, dim_in, dim_out, None, seed)
    }

    /// Like [`Projection::fit`], but `targets.1` of the `dim_out` coordinates are the ridge
    /// regression of the targets (`targets.0`: row-major, `targets.1` values per row, e.g.
    /// the 22 joint angles of each fitted entry) on the features, and the rest are the
    /// leading principal components. The regression coordinates are weighted so their
    /// spread is [`SUPERVISED_WEIGHT`] × the components': distances then favour the
    /// directions that tell poses apart. On the default evaluation 106 components + 22
    /// regressed angles took the 4-NN blend of exhaustive search from 6.76° to 6.40° RMS and
    /// the 16-NN blend from 6.55° to 5.97° (docs/accuracy.md).
    pub fn fit_supervised(
        rows: &[f32],
        targets: (&[f32], usize),
        dim_in: usize,
        dim_out: usize,
        seed: u64,
    ) -> Result<Self, ModelError> {
        Self::fit_with(rows, dim_in, dim_out, Some(targets), seed)
    }

    fn fit_with(
        rows: &[f32],
        dim_in: usize,
        dim_out: usize,
        targets: Option<(&[f32], usize)>,
        seed: u64,
    ) -> Result<Self, ModelError> {
        let bad = |m: String| ModelError::Invalid(format!("feature projection: {m}"));
        if dim_in == 0 || dim_out == 0 || dim_out > dim_in {
            return Err(bad(format!(
                "cannot reduce {dim_in} features to {dim_out} (need 1 ≤ out ≤ in)"
            )));
        }
        if rows.len() % dim_in != 0 {
            return Err(bad(format!(
                "{} values are not whole rows of {dim_in}",
                rows.len()
            )));
        }
        let m = rows.len() / dim_in;
        if m < 2 {
            return Err(bad(format!("{m} rows cannot give a covariance (need 2)")));
        }
        if let Some(i) = rows.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!(
                "row {} feature {} is not finite ({})",
                i / dim_in,
                i % dim_in,
                rows[i]
            )));
        }
        let t_dim = match targets {
            None => 0,
            Some((t, n)) => {
                if n == 0 || n >= dim_out || t.len() != n * m {
                    return Err(bad(format!(
                        "{} target values of {n} per row for {m} rows and {dim_out} \
                         coordinates (need 1 ≤ per row < coordinates)",
                        t.len()
                    )));
                }
                if let Some(i) = t.iter().position(|v| !v.is_finite()) {
                    return Err(bad(format!(
                        "target {} of row {} is not finite",
                        i % n,
                        i / n
                    )));
                }
                n
            }
        };
        let d = dim_in;
        let k = dim_out - t_dim;
        let (mean, nz, cov) = sparse_moments(rows, d);

        // Subspace iteration: V ← orth(C V); V stored as k basis vectors of d values.
        let mut state = seed ^ 0x005E_EDC0_DE0F_AC75;
        let mut v: Vec<f64> = (0..d * k)
            .map(|_| {
                state = splitmix(state);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        orthonormalise(&mut v, d, k);
        let mut w = vec![0f64; d * k];
        for _ in 0..ITERATIONS {
            // Each product C·v_c on its own thread, summed in a fixed order: deterministic.
            // Four rows of C at a time: four independent chains (`dot4`), the same sums.
            w.par_chunks_mut(d)
                .zip(v.par_chunks(d))
                .for_each(|(out, vc)| {
                    let mut quads = out.chunks_exact_mut(4);
                    for (o, c) in (&mut quads).zip(cov.chunks_exact(4 * d)) {
                        let r = |q: usize| &c[q * d..(q + 1) * d];
                        o.copy_from_slice(&dot4([r(0), r(1), r(2), r(3)], vc));
                    }
                    let rest = cov[(d - d % 4) * d..].chunks_exact(d);
                    for (o, crow) in quads.into_remainder().iter_mut().zip(rest) {
                        *o = dot(crow, vc);
                    }
                });
            std::mem::swap(&mut v, &mut w);
            orthonormalise(&mut v, d, k);
        }
        if let Some((t, n)) = targets {
            let r = ridge(&cov, &nz, &mean, t, n, m, RIDGE)?;
            append_weighted(&mut v, &r, &nz, &mean, d, k, n);
        }
        let k = dim_out;
        // Row-major d × k copy: feature i's contribution to every coordinate, contiguous.
        let mut vt = vec![0f64; d * k];
        for (c, vc) in v.chunks_exact(d).enumerate() {
            for (i, &b) in vc.iter().enumerate() {
                vt[i * k + c] = b;
            }
        }

        // One scale for every coordinate (keeps distances Euclidean), from the sample's
        // largest centred coordinate: (x − μ)·V = x·V − μ·V, x·V over non-zero features.
        let shift: Vec<f64> = v.chunks_exact(d).map(|vc| dot(&mean, vc)).collect();
        // A maximum does not depend on the order it is taken in.
        let reach = nz
            .par_iter()
            .map(|r| {
                let mut y = shift.iter().map(|s| -s).collect::<Vec<f64>>();
                for &(i, x) in r {
                    for (o, &b) in y.iter_mut().zip(&vt[i * k..(i + 1) * k]) {
                        *o += x * b;
                    }
                }
                y.iter().fold(0f64, |a, b| a.max(b.abs()))
            })
            .reduce(|| 0.0, f64::max);
        let scale = if reach > 0.0 { HALF_RANGE / reach } else { 1.0 };
        let weights: Vec<f32> = vt.iter().map(|&b| (b * scale) as f32).collect();
        let bias: Vec<f32> = shift.iter().map(|s| (CENTRE - scale * s) as f32).collect();
        Self::from_parts(d, k, weights, bias)
    }

    /// A map from its parts (`weights`: `dim_in` rows of `dim_out`), checked.
    pub fn from_parts(
        dim_in: usize,
        dim_out: usize,
        weights: Vec<f32>,
        bias: Vec<f32>,
    ) -> Result<Self, ModelError> {
        let bad = |m: String| ModelError::Invalid(format!("feature projection: {m}"));
        if dim_in == 0 || dim_out == 0 {
            return Err(bad(format!("dimensions {dim_in} → {dim_out}")));
        }
        if Some(weights.len()) != dim_in.checked_mul(dim_out) || bias.len() != dim_out {
            return Err(bad(format!(
                "{dim_in} → {dim_out} needs {} weights and {dim_out} offsets, got {} and {}",
                dim_in.saturating_mul(dim_out),
                weights.len(),
                bias.len()
            )));
        }
        if weights.iter().chain(&bias).any(|v| !v.is_finite()) {
            return Err(bad("a weight or offset is not finite".into()));
        }
        if let Some(v) = weights.iter().chain(&bias).find(|v| v.abs() > MAX_WEIGHT) {
            return Err(bad(format!(
                "a weight or offset of {v:e} is beyond ±{MAX_WEIGHT:e} (no fit gives one)"
            )));
        }
        Ok(Self {
            dim_in,
            dim_out,
            weights,
            bias,
        })
    }

    /// Features in.
    pub fn dim_in(&self) -> usize {
        self.dim_in
    }

    /// Coordinates out.
    pub fn dim_out(&self) -> usize {
        self.dim_out
    }

    /// Projects `x` (`dim_in` values) into `out` (`dim_out` whole numbers in
    /// `0..=`[`MAX_COORDINATE`]).
    /// Zero features cost nothing (HLAC rows are mostly zeros). A NaN feature is refused.
    pub fn apply(&self, x: &[f32], out: &mut [f32]) -> Result<(), ModelError> {
        if x.len() != self.dim_in || out.len() != self.dim_out {
            return Err(ModelError::Invalid(format!(
                "feature projection {} → {}: got {} features and room for {}",
                self.dim_in,
                self.dim_out,
                x.len(),
                out.len()
            )));
        }
        if let Some(i) = x.iter().position(|v| v.is_nan()) {
            return Err(ModelError::Invalid(format!(
                "feature projection: feature {i} is NaN"
            )));
        }
        self.project_into(x, out);
        Ok(())
    }

    /// [`Projection::apply`] without the checks, for callers that made them (lengths equal
    /// to `dim_in`/`dim_out`, no NaN).
    pub(crate) fn project_into(&self, x: &[f32], out: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        if avx2() {
            // SAFETY: the CPU has AVX2 (checked at run time).
            unsafe { project_avx2(self, x, out) };
            return;
        }
        project_blocks(self, x, out);
    }

    /// Projects whole rows of `dim_in` features (a database's, say) into `out` (resized),
    /// in parallel; each row is computed on its own, so the result does not depend on the
    /// thread count. The rows must be free of NaN (hlac's features are).
    pub fn project_rows(&self, rows: &[f32], out: &mut Vec<f32>) {
        let n = rows.len() / self.dim_in;
        out.resize(n * self.dim_out, 0.0);
        out.par_chunks_mut(self.dim_out)
            .zip(rows.par_chunks(self.dim_in))
            .for_each(|(o, r)| self.project_into(r, o));
    }

    /// Little-endian image: `dim_in`, `dim_out` (u32), weights, offsets (f32).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(8 + 4 * (self.weights.len() + self.bias.len()));
        out.extend_from_slice(&(self.dim_in as u32).to_le_bytes());
        out.extend_from_slice(&(self.dim_out as u32).to_le_bytes());
        for v in self.weights.iter().chain(&self.bias) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Decodes [`Projection::to_bytes`], checking lengths and values.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        let bad = |m: String| ModelError::Invalid(format!("feature projection section: {m}"));
        if bytes.len() < 8 {
            return Err(bad(format!(
                "{} bytes, shorter than its 8-byte head",
                bytes.len()
            )));
        }
        let dim_in = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as usize;
        let dim_out = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]) as usize;
        let values = dim_in
            .checked_mul(dim_out)
            .and_then(|n| n.checked_add(dim_out))
            .ok_or_else(|| bad(format!("dimensions {dim_in} → {dim_out} overflow")))?;
        if Some(bytes.len() - 8) != values.checked_mul(4) {
            return Err(bad(format!(
                "{dim_in} → {dim_out} needs {} bytes of values, found {}",
                values.saturating_mul(4),
                bytes.len() - 8
            )));
        }
        let mut vals = bytes[8..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
        let weights: Vec<f32> = vals.by_ref().take(dim_in * dim_out).collect();
        let bias: Vec<f32> = vals.collect();
        Self::from_parts(dim_in, dim_out, weights, bias)
    }
}

/// Outputs accumulated per block of this many, in registers: eight AVX2 accumulators, so
/// the default 128 outputs take two passes over a frame's non-zero features, not four.
const BLOCK: usize = 64;

/// Features gathered per pass (their non-zero ones, on the stack).
const GATHER: usize = 512;

/// The projection: the non-zero features of a stretch of `x` are gathered without branches,
/// then each block of outputs is accumulated in registers over them. Every output is the
/// same sum in the same order (bias, then features in increasing order) whatever the block,
/// stretch or instruction set (no fused multiply-add), so the database and the camera path
/// agree bit for bit on every machine.
#[inline(always)]
fn project_blocks(p: &Projection, x: &[f32], out: &mut [f32]) {
    let k = p.dim_out;
    out.copy_from_slice(&p.bias);
    let mut idx = [0u32; GATHER];
    let mut val = [0f32; GATHER];
    for (c, xs) in x.chunks(GATHER).enumerate() {
        let mut n = 0;
        for (i, &v) in xs.iter().enumerate() {
            // Written always, kept only when non-zero: no unpredictable branch.
            idx[n] = (c * GATHER + i) as u32;
            val[n] = v;
            n += usize::from(v != 0.0);
        }
        let (idx, val) = (&idx[..n], &val[..n]);
        let mut start = 0;
        while start < k {
            let len = BLOCK.min(k - start);
            let o = &mut out[start..start + len];
            if len == BLOCK {
                let mut acc = [0f32; BLOCK];
                acc.copy_from_slice(o);
                for (&i, &xi) in idx.iter().zip(val) {
                    let at = i as usize * k + start;
                    let w = &p.weights[at..at + BLOCK];
                    for (a, &wv) in acc.iter_mut().zip(w) {
                        *a += xi * wv;
                    }
                }
                o.copy_from_slice(&acc);
            } else {
                for (&i, &xi) in idx.iter().zip(val) {
                    let at = i as usize * k + start;
                    for (a, &wv) in o.iter_mut().zip(&p.weights[at..at + len]) {
                        *a += xi * wv;
                    }
                }
            }
            start += len;
        }
    }
    for o in out.iter_mut() {
        // Infinite features saturate; halves round away from zero (`f32::round`).
        *o = o.round().clamp(0.0, MAX_COORDINATE);
    }
}

/// [`project_blocks`] compiled for AVX2 (8 lanes; still separate multiply and add).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn project_avx2(p: &Projection, x: &[f32], out: &mut [f32]) {
    project_blocks(p, x, out)
}

/// Whether the CPU has AVX2 (the workspace's one probe).
#[cfg(target_arch = "x86_64")]
pub(crate) fn avx2() -> bool {
    copycat_base::CpuFeatures::get().avx2
}

/// Ridge strength, relative to the mean variance of the features.
const RIDGE: f64 = 0.01;

/// Spread of the regression coordinates relative to the principal components'. On the
/// default evaluation weights 2 / 3 / 4 / 6 gave tracker RMS errors of 5.93 / 5.96 / 6.01 /
/// 6.20° (6.58° without regressed coordinates).
pub const SUPERVISED_WEIGHT: f64 = 2.0;

/// Ridge regression of the `n` targets per row on the features: `n` vectors of `d` weights,
/// solving `(C + λ I) R = C_xy` by Cholesky (`C` the features' covariance, `λ` =
/// `relative` × its mean diagonal).
pub(crate) fn ridge(
    cov: &[f64],
    nz: &[Vec<(usize, f64)>],
    mean: &[f64],
    targets: &[f32],
    n: usize,
    m: usize,
    relative: f64,
) -> Result<Vec<f64>, ModelError> {
    let d = mean.len();
    let mut tmean = vec![0f64; n];
    for row in targets.chunks_exact(n) {
        for (a, &t) in tmean.iter_mut().zip(row) {
            *a += f64::from(t);
        }
    }
    tmean.iter_mut().for_each(|a| *a /= m as f64);
    // Cross-covariance, d × n, from the non-zero features (rows in order).
    let mut cxy = vec![0f64; d * n];
    for (r, t) in nz.iter().zip(targets.chunks_exact(n)) {
        for &(i, x) in r {
            for (c, &tv) in cxy[i * n..(i + 1) * n].iter_mut().zip(t) {
                *c += x * f64::from(tv);
            }
        }
    }
    for i in 0..d {
        for j in 0..n {
            cxy[i * n + j] = cxy[i * n + j] / m as f64 - mean[i] * tmean[j];
        }
    }
    let lambda = relative * (0..d).map(|i| cov[i * d + i]).sum::<f64>() / d as f64;
    let lambda = if lambda > 0.0 { lambda } else { relative };
    let l = cholesky(cov, d, lambda)?;
    Ok(solve(&l, &cxy, d, n))
}

/// `L Lᵀ r = b` for each of the `n` columns `b` of `cxy` (`d` × `n`, row-major), `L` the
/// [`cholesky`] factor: `L z = b` forwards, then `Lᵀ r = z` backwards; the results
/// target-major. Four targets at a time, interleaved: their sums are independent chains
/// that share each read of `L`, in the same order as one target at a time (the same bits,
/// tested against it). A target past the last one repeats the last, unused.
fn solve(l: &[f64], cxy: &[f64], d: usize, n: usize) -> Vec<f64> {
    let zero = sum_start();
    let mut out = vec![0f64; n * d];
    let mut z = vec![[0f64; 4]; d];
    for t0 in (0..n).step_by(4) {
        let ts: [usize; 4] = std::array::from_fn(|q| (t0 + q).min(n - 1));
        for i in 0..d {
            let li = &l[i * d..i * d + i];
            let mut s = [zero; 4];
            for (&x, zk) in li.iter().zip(&z[..i]) {
                for q in 0..4 {
                    s[q] += x * zk[q];
                }
            }
            for q in 0..4 {
                z[i][q] = (cxy[i * n + ts[q]] - s[q]) / l[i * d + i];
            }
        }
        for i in (0..d).rev() {
            let mut s = z[i];
            for j in i + 1..d {
                let x = l[j * d + i];
                for q in 0..4 {
                    s[q] -= x * z[j][q];
                }
            }
            for q in 0..4 {
                z[i][q] = s[q] / l[i * d + i];
            }
        }
        for (q, &t) in ts.iter().enumerate().take(n - t0) {
            for (o, zi) in out[t * d..(t + 1) * d].iter_mut().zip(&z) {
                *o = zi[q];
            }
        }
    }
    out
}

/// Rows of the Cholesky factor [`cholesky`] computes together.
const CHOLESKY_ROWS: usize = 4;

/// The Cholesky factor `L` (lower triangle, row-major, `d` × `d`) of `C + λ I`, `C` the
/// `d` × `d` row-major `cov`: `L[i][j] = (C[i][j] + λ[i = j] − Σ_{k<j} L[i][k] L[j][k]) /
/// L[j][j]`, and the square root of that numerator on the diagonal, each sum in `k` order
/// as [`dot`] adds it. Rows are computed [`CHOLESKY_ROWS`] at a time: their sums for one
/// `j` are independent chains, which overlap instead of each waiting on its own additions
/// (a sum in a fixed order is one chain of dependent additions), and they read row `j`
/// once for all. Every entry is the same arithmetic in the same order as one row at a
/// time: the same bits (tested against it).
fn cholesky(cov: &[f64], d: usize, lambda: f64) -> Result<Vec<f64>, ModelError> {
    let mut l = vec![0f64; d * d];
    for i0 in (0..d).step_by(CHOLESKY_ROWS) {
        let rows = CHOLESKY_ROWS.min(d - i0);
        for j in 0..i0 + rows {
            // The block's rows from j on (row j itself first, if in the block: the others
            // divide by its diagonal).
            let first = j.max(i0) - i0;
            // Row j's first j entries, written by earlier steps (row j may be in the block).
            let lj = &l[j * d..j * d + j];
            // Four chains in registers, one per row of the block. A row above j (whose
            // sum is not needed) or past the last one sums something harmless, unused.
            let row = |q: usize| {
                if q < rows {
                    &l[(i0 + q) * d..(i0 + q) * d + j]
                } else {
                    lj
                }
            };
            let sums = dot4([row(0), row(1), row(2), row(3)], lj);
            for (q, &dot) in sums.iter().enumerate().take(rows).skip(first) {
                let i = i0 + q;
                let s = cov[i * d + j] + if i == j { lambda } else { 0.0 } - dot;
                if i == j {
                    if s <= 0.0 {
                        return Err(ModelError::Invalid(format!(
                            "feature projection: the regression's system is not positive \
                             definite at feature {i}"
                        )));
                    }
                    l[i * d + i] = s.sqrt();
                } else {
                    l[i * d + j] = s / l[j * d + j];
                }
            }
        }
    }
    Ok(l)
}

/// Appends the `n` regression vectors `r` to the `k` component vectors `v`, weighted so the
/// sample's regression coordinates spread [`SUPERVISED_WEIGHT`] × as much as its component
/// coordinates (root mean square over rows and coordinates, summed in row order).
fn append_weighted(
    v: &mut Vec<f64>,
    r: &[f64],
    nz: &[Vec<(usize, f64)>],
    mean: &[f64],
    d: usize,
    k: usize,
    n: usize,
) {
    let spread = |basis: &[f64], count: usize| -> f64 {
        let shift: Vec<f64> = basis.chunks_exact(d).map(|b| dot(mean, b)).collect();
        let per_row: Vec<f64> = nz
            .par_iter()
            .map(|row| {
                (0..count)
                    .map(|c| {
                        let b = &basis[c * d..(c + 1) * d];
                        let y: f64 = row.iter().map(|&(i, x)| x * b[i]).sum::<f64>() - shift[c];
                        y * y
                    })
                    .sum::<f64>()
            })
            .collect();
        (per_row.iter().sum::<f64>() / (nz.len() * count).max(1) as f64).sqrt()
    };
    let (sp, sr) = (spread(v, k), spread(r, n));
    let g = if sr > 0.0 {
        SUPERVISED_WEIGHT * sp / sr
    } else {
        1.0
    };
    v.extend(r.iter().map(|x| x * g));
}

/// What [`sparse_moments`] returns: the mean, each row's non-zero values (index, value),
/// and the covariance.
pub(crate) type Moments = (Vec<f64>, Vec<Vec<(usize, f64)>>, Vec<f64>);

/// Sample rows per block of [`sparse_moments`] (32 rows of 2,000-odd `f32` values, about
/// 280 KB: inside a 512 KB L2 cache).
const MOMENT_BLOCK: usize = 32;

/// Mean, non-zero values per row and covariance (`d` × `d`, row-major) of `rows` (`d` values
/// each, at least one row). Deterministic: every sum runs in row order, in `f64`, whatever
/// the thread count.
pub(crate) fn sparse_moments(rows: &[f32], d: usize) -> Moments {
    let m = rows.len() / d;
    let mut mean = vec![0f64; d];
    for r in rows.chunks_exact(d) {
        for (a, &x) in mean.iter_mut().zip(r) {
            *a += f64::from(x);
        }
    }
    mean.iter_mut().for_each(|a| *a /= m as f64);

    // Each row's non-zero values (HLAC rows are sparse), for the callers' sums over rows.
    let nz: Vec<Vec<(usize, f64)>> = rows
        .par_chunks(d)
        .map(|r| {
            r.iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(i, &v)| (i, f64::from(v)))
                .collect()
        })
        .collect();
    // Second moments, upper triangle, then mirrored and centred.
    let mut cov = vec![0f64; d * d];
    // Row `i` of the upper triangle sums over the sample rows in order, on one thread. The
    // sample is taken a block of rows at a time so the block stays in cache while every
    // row of the triangle reads it (the whole sample can be 100 MB); the order of each sum
    // is the same as without blocks.
    //
    // A sample row adds `x_i x_j` to entry (i, j) for its non-zero `x_i` and every `j ≥ i`:
    // the zero `x_j` too, whose ±0 terms change no sum (a sum starts at +0 and, rounding to
    // nearest, never becomes −0), so each entry is the sum of its non-zero terms in row
    // order, as a loop over the non-zero pairs alone gives it. The loop over every `j` is
    // contiguous, and vectorised.
    for block in rows.chunks(MOMENT_BLOCK * d) {
        cov.par_chunks_mut(d).enumerate().for_each(|(i, row)| {
            for r in block.chunks_exact(d) {
                if r[i] != 0.0 {
                    let xi = f64::from(r[i]);
                    for (c, &xj) in row[i..].iter_mut().zip(&r[i..]) {
                        *c += xi * f64::from(xj);
                    }
                }
            }
        });
    }
    for i in 0..d {
        for j in i..d {
            let c = cov[i * d + j] / m as f64 - mean[i] * mean[j];
            cov[i * d + j] = c;
            cov[j * d + i] = c;
        }
    }

    (mean, nz, cov)
}

/// Dot product in a fixed order.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// What [`dot`] (an iterator's sum) starts from, so that a sum written as a loop adds the
/// same terms to the same start (the sign of a zero sum included).
#[inline]
fn sum_start() -> f64 {
    std::iter::empty::<f64>().sum()
}

/// [`dot`] of each of four rows with `b` (over `b`'s length; every row at least as long),
/// bit for bit: the same terms added in the same order from the same start, as four
/// independent chains that overlap instead of each waiting on its own additions, and read
/// `b` once for all four.
#[inline]
fn dot4(rows: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
    let zero = sum_start();
    let n = b.len();
    let [r0, r1, r2, r3] = rows.map(|r| &r[..n]);
    let [mut s0, mut s1, mut s2, mut s3] = [zero; 4];
    for k in 0..n {
        let y = b[k];
        s0 += r0[k] * y;
        s1 += r1[k] * y;
        s2 += r2[k] * y;
        s3 += r3[k] * y;
    }
    [s0, s1, s2, s3]
}

/// Gram–Schmidt (modified, twice for stability) on the `k` vectors of `d` values stored one
/// after the other. A vector that vanishes is replaced by an axis not yet spanned.
fn orthonormalise(v: &mut [f64], d: usize, k: usize) {
    let remove_earlier = |v: &mut [f64], c: usize| {
        let (done, rest) = v.split_at_mut(c * d);
        let vc = &mut rest[..d];
        for p in done.chunks_exact(d) {
            let t = dot(vc, p);
            for (x, &y) in vc.iter_mut().zip(p) {
                *x -= t * y;
            }
        }
    };
    for c in 0..k {
        remove_earlier(v, c);
        remove_earlier(v, c);
        let mut norm = dot(&v[c * d..(c + 1) * d], &v[c * d..(c + 1) * d]).sqrt();
        if norm < 1e-12 {
            // Degenerate data (fewer directions than k): the first axis not yet spanned.
            for axis in 0..d {
                v[c * d..(c + 1) * d]
                    .iter_mut()
                    .enumerate()
                    .for_each(|(i, x)| {
                        *x = if i == axis { 1.0 } else { 0.0 };
                    });
                remove_earlier(v, c);
                norm = dot(&v[c * d..(c + 1) * d], &v[c * d..(c + 1) * d]).sqrt();
                if norm > 1e-6 {
                    break;
                }
            }
        }
        v[c * d..(c + 1) * d].iter_mut().for_each(|x| *x /= norm);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Cholesky factor one row at a time, as [`cholesky`] was first written: its
    /// reference.
    fn cholesky_by_rows(cov: &[f64], d: usize, lambda: f64) -> Option<Vec<f64>> {
        let mut l = vec![0f64; d * d];
        for i in 0..d {
            for j in 0..=i {
                let s = cov[i * d + j] + if i == j { lambda } else { 0.0 }
                    - dot(&l[i * d..i * d + j], &l[j * d..j * d + j]);
                if i == j {
                    if s <= 0.0 {
                        return None;
                    }
                    l[i * d + i] = s.sqrt();
                } else {
                    l[i * d + j] = s / l[j * d + j];
                }
            }
        }
        Some(l)
    }

    /// The second moments (upper triangle, before centring) over the non-zero pairs alone,
    /// as [`sparse_moments`] first summed them: its reference.
    fn moments_by_pairs(rows: &[f32], d: usize) -> Vec<f64> {
        let mut cov = vec![0f64; d * d];
        for r in rows.chunks_exact(d) {
            let nz: Vec<(usize, f64)> = r
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(i, &v)| (i, f64::from(v)))
                .collect();
            for (a, &(i, xi)) in nz.iter().enumerate() {
                for &(j, xj) in &nz[a..] {
                    cov[i * d + j] += xi * xj;
                }
            }
        }
        cov
    }

    /// [`solve`] one target at a time, as first written: its reference.
    fn solve_by_targets(l: &[f64], cxy: &[f64], d: usize, n: usize) -> Vec<f64> {
        let mut out = vec![0f64; n * d];
        for t in 0..n {
            let r = &mut out[t * d..(t + 1) * d];
            for i in 0..d {
                r[i] = (cxy[i * n + t] - dot(&l[i * d..i * d + i], &r[..i])) / l[i * d + i];
            }
            for i in (0..d).rev() {
                let mut s = r[i];
                for j in i + 1..d {
                    s -= l[j * d + i] * r[j];
                }
                r[i] = s / l[i * d + i];
            }
        }
        out
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// Four dot products at a time are each [`dot`]'s, bit for bit, over `b`'s length
        /// (rows longer than it too), signed zeros and empty rows included.
        #[test]
        fn four_dots_at_a_time_are_each_dot(seed in 0u64..1 << 40, n in 0usize..40, extra in 0usize..5) {
            let u = |i: u64| {
                let r = copycat_base::splitmix64(seed ^ i);
                if r % 5 == 0 { -0.0 } else { (r >> 11) as f64 / (1u64 << 53) as f64 - 0.5 }
            };
            let b: Vec<f64> = (0..n).map(|k| u(k as u64)).collect();
            let rows: Vec<Vec<f64>> = (0..4)
                .map(|q| (0..n + extra).map(|k| u((1000 * (q + 1) + k) as u64)).collect())
                .collect();
            let got = dot4([&rows[0], &rows[1], &rows[2], &rows[3]], &b);
            for (g, r) in got.iter().zip(&rows) {
                proptest::prop_assert_eq!(g.to_bits(), dot(&r[..n], &b).to_bits());
            }
        }

        /// Four targets at a time solve as one at a time, bit for bit, for any count of
        /// targets (groups whole and not).
        #[test]
        fn the_interleaved_solve_is_the_one_target_at_a_time_solve(
            seed in 0u64..1 << 40,
            d in 1usize..20,
            n in 1usize..11,
        ) {
            let u = |i: u64| (copycat_base::splitmix64(seed ^ i) >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            // A lower triangle with a diagonal away from zero, and any right-hand sides.
            let mut l = vec![0f64; d * d];
            for i in 0..d {
                for j in 0..i {
                    l[i * d + j] = u((i * d + j) as u64);
                }
                l[i * d + i] = 0.5 + u((i * d + i) as u64);
            }
            let cxy: Vec<f64> = (0..d * n).map(|i| 4.0 * u((d * d + i) as u64)).collect();
            let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            proptest::prop_assert_eq!(bits(&solve(&l, &cxy, d, n)), bits(&solve_by_targets(&l, &cxy, d, n)));
        }

        /// The moments summed over every `j` of a row's non-zero `x_i` are the ones summed
        /// over the non-zero pairs alone, bit for bit: rows mostly ±0, with subnormals
        /// (whose products vanish), over more than one block of rows.
        #[test]
        fn moments_over_whole_rows_are_the_sums_of_the_non_zero_pairs(
            seed in 0u64..1 << 40,
            d in 1usize..40,
            m in 1usize..3 * MOMENT_BLOCK,
        ) {
            let rows: Vec<f32> = (0..m * d)
                .map(|i| {
                    let r = copycat_base::splitmix64(seed ^ i as u64);
                    match r % 8 {
                        0 => -0.0,
                        1 => f32::from_bits((r >> 32) as u32 & 0x807f_ffff), // subnormal
                        2 | 3 => (r >> 40) as f32 / 1e6 - 8.0,
                        _ => 0.0,
                    }
                })
                .collect();
            let (mean, _, cov) = sparse_moments(&rows, d);
            let raw = moments_by_pairs(&rows, d);
            for i in 0..d {
                for j in i..d {
                    let c = raw[i * d + j] / m as f64 - mean[i] * mean[j];
                    proptest::prop_assert_eq!(cov[i * d + j].to_bits(), c.to_bits());
                    proptest::prop_assert_eq!(cov[j * d + i].to_bits(), c.to_bits());
                }
            }
        }

        /// The factor computed a block of rows at a time is the one computed a row at a
        /// time, bit for bit, for any size (blocks whole and not), and both refuse the
        /// same systems that are not positive definite.
        #[test]
        fn the_blocked_cholesky_is_the_row_by_row_one(
            seed in 0u64..1 << 40,
            d in 1usize..23,
            m in 1usize..30,
            lambda in proptest::prop_oneof![proptest::strategy::Just(0.0), 1e-9f64..1e-1, -1.0f64..-1e-3],
        ) {
            // A sample covariance of m rows (singular for m < d, so λ decides).
            let x: Vec<f64> = (0..m * d)
                .map(|i| (copycat_base::splitmix64(seed ^ i as u64) >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
                .collect();
            let mut cov = vec![0f64; d * d];
            for r in x.chunks_exact(d) {
                for i in 0..d {
                    for j in 0..d {
                        cov[i * d + j] += r[i] * r[j] / m as f64;
                    }
                }
            }
            let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            match (cholesky(&cov, d, lambda), cholesky_by_rows(&cov, d, lambda)) {
                (Ok(a), Some(b)) => proptest::prop_assert_eq!(bits(&a), bits(&b)),
                (Err(_), None) => {}
                (a, b) => proptest::prop_assert!(false, "{:?} against {:?}", a.is_ok(), b.is_some()),
            }
        }
    }

    /// Rows spread widely along two planted orthonormal directions of R^6 and slightly along
    /// the others, around a mean that is not zero.
    fn planted(n: usize) -> (Vec<f32>, [[f64; 6]; 2]) {
        let s = 0.5f64.sqrt();
        let dirs = [[s, s, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.6, 0.8, 0.0, 0.0]];
        let mut state = 7u64;
        let mut u = || {
            state = splitmix(state);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut rows = Vec::new();
        for _ in 0..n {
            let (a, b) = (40.0 * u(), 25.0 * u());
            for (d0, d1) in dirs[0].iter().zip(&dirs[1]) {
                let x = 10.0 + a * d0 + b * d1 + 0.3 * u();
                rows.push(x as f32);
            }
        }
        (rows, dirs)
    }

    #[test]
    fn fit_finds_the_planted_subspace() {
        let (rows, dirs) = planted(2000);
        let p = Projection::fit(&rows, 6, 2, 1).unwrap();
        // Each planted direction lies (almost) in the span of the weight columns.
        let col =
            |j: usize| -> Vec<f64> { (0..6).map(|i| f64::from(p.weights[i * 2 + j])).collect() };
        let (c0, c1) = (col(0), col(1));
        let n0: f64 = c0.iter().map(|x| x * x).sum::<f64>().sqrt();
        let n1: f64 = c1.iter().map(|x| x * x).sum::<f64>().sqrt();
        // One common scale: both columns have the same length.
        assert!((n0 / n1 - 1.0).abs() < 1e-6, "{n0} vs {n1}");
        for dir in dirs {
            let a: f64 = dir.iter().zip(&c0).map(|(d, c)| d * c).sum::<f64>() / n0;
            let b: f64 = dir.iter().zip(&c1).map(|(d, c)| d * c).sum::<f64>() / n1;
            assert!(
                a * a + b * b > 0.999,
                "direction {dir:?} outside the fit: {}",
                a * a + b * b
            );
        }
    }

    #[test]
    fn projected_distances_follow_the_original_ones() {
        let (rows, _) = planted(2000);
        let p = Projection::fit(&rows, 6, 2, 3).unwrap();
        let proj: Vec<[f32; 2]> = rows
            .chunks_exact(6)
            .map(|r| {
                let mut o = [0f32; 2];
                p.apply(r, &mut o).unwrap();
                o
            })
            .collect();
        // Coordinates are whole numbers within range, centred on 64.
        assert!(
            proj.iter()
                .flatten()
                .all(|v| v.fract() == 0.0 && (0.0..=MAX_COORDINATE).contains(v))
        );
        let mean: f32 = proj.iter().map(|o| o[0]).sum::<f32>() / proj.len() as f32;
        assert!((mean - 64.0).abs() < 2.0, "{mean}");
        // Ratios of distances survive (up to the dropped noise and the rounding).
        let d = |a: &[f32], b: &[f32]| -> f32 {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f32>()
                .sqrt()
        };
        let mut ratios = Vec::new();
        for i in (0..1900).step_by(37) {
            let (a, b) = (
                &rows[i * 6..i * 6 + 6],
                &rows[(i + 50) * 6..(i + 50) * 6 + 6],
            );
            let orig = d(a, b);
            if orig > 10.0 {
                ratios.push(d(&proj[i], &proj[i + 50]) / orig);
            }
        }
        let lo = ratios.iter().cloned().fold(f32::MAX, f32::min);
        let hi = ratios.iter().cloned().fold(0.0, f32::max);
        assert!(
            ratios.len() > 20 && hi / lo < 1.15,
            "{lo}..{hi} over {}",
            ratios.len()
        );
    }

    #[test]
    fn fit_is_deterministic() {
        let (rows, _) = planted(500);
        let a = Projection::fit(&rows, 6, 3, 9).unwrap();
        assert_eq!(a, Projection::fit(&rows, 6, 3, 9).unwrap());
        assert_eq!(a.dim_in(), 6);
        assert_eq!(a.dim_out(), 3);
    }

    #[test]
    fn bytes_round_trip_and_damage_is_refused() {
        let (rows, _) = planted(300);
        let p = Projection::fit(&rows, 6, 2, 1).unwrap();
        let bytes = p.to_bytes();
        assert_eq!(Projection::from_bytes(&bytes).unwrap(), p);
        for cut in [0, 7, 8, bytes.len() - 1] {
            let e = Projection::from_bytes(&bytes[..cut])
                .unwrap_err()
                .to_string();
            assert!(e.contains("projection"), "{e}");
        }
        let mut nan = bytes.clone();
        nan[8..12].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(
            Projection::from_bytes(&nan)
                .unwrap_err()
                .to_string()
                .contains("finite")
        );
        let mut huge = bytes;
        huge[0..4].copy_from_slice(&u32::MAX.to_le_bytes());
        huge[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(Projection::from_bytes(&huge).is_err());
    }

    #[test]
    fn bad_inputs_are_refused() {
        let (rows, _) = planted(10);
        assert!(Projection::fit(&rows, 6, 7, 1).is_err());
        assert!(Projection::fit(&rows, 6, 0, 1).is_err());
        assert!(Projection::fit(&rows[..7], 6, 2, 1).is_err());
        assert!(Projection::fit(&rows[..6], 6, 2, 1).is_err());
        let mut nan = rows.clone();
        nan[13] = f32::NAN;
        let e = Projection::fit(&nan, 6, 2, 1).unwrap_err().to_string();
        assert!(e.contains("row 2 feature 1"), "{e}");
        let p = Projection::fit(&rows, 6, 2, 1).unwrap();
        let mut out = [0f32; 2];
        assert!(p.apply(&rows[..5], &mut out).is_err());
        assert!(p.apply(&rows[..6], &mut [0f32; 3]).is_err());
        let mut q = rows[..6].to_vec();
        q[2] = f32::NAN;
        assert!(
            p.apply(&q, &mut out)
                .unwrap_err()
                .to_string()
                .contains("feature 2 is NaN")
        );
        // Out-of-range inputs saturate instead of wrapping.
        q[2] = 1e30;
        p.apply(&q, &mut out).unwrap();
        assert!(out.iter().all(|v| (0.0..=MAX_COORDINATE).contains(v)));
        assert!(Projection::from_parts(2, 1, vec![1.0], vec![0.0]).is_err());
    }

    proptest::proptest! {
        /// The blocked (and AVX2) projection is the plain in-order sum, bit for bit, for any
        /// sizes (blocks and remainders), sparse inputs and weights.
        #[test]
        fn blocked_projection_is_the_plain_sum(
            dim_in in proptest::prop_oneof![1usize..40, 500usize..600],
            dim_out in proptest::prop_oneof![1usize..80, 120usize..200],
            seed in 0u64..1000,
        ) {
            let mut state = seed;
            let mut u = || {
                state = splitmix(state);
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            let weights: Vec<f32> = (0..dim_in * dim_out).map(|_| (u() * 8.0 - 4.0) as f32).collect();
            let bias: Vec<f32> = (0..dim_out).map(|_| (u() * 127.0) as f32).collect();
            let p = Projection::from_parts(dim_in, dim_out, weights.clone(), bias.clone()).unwrap();
            let x: Vec<f32> = (0..dim_in)
                .map(|_| if u() < 0.6 { 0.0 } else { (u() * 20.0).floor() as f32 })
                .collect();
            let mut got = vec![0f32; dim_out];
            p.apply(&x, &mut got).unwrap();
            let mut plain = vec![0f32; dim_out];
            p.project_into(&x, &mut plain);
            for j in 0..dim_out {
                let mut a = bias[j];
                for i in 0..dim_in {
                    if x[i] != 0.0 {
                        a += x[i] * weights[i * dim_out + j];
                    }
                }
                let want = a.round().clamp(0.0, MAX_COORDINATE);
                proptest::prop_assert_eq!(got[j].to_bits(), want.to_bits(), "output {}", j);
                proptest::prop_assert_eq!(plain[j].to_bits(), want.to_bits());
            }
            let mut scalar = vec![0f32; dim_out];
            project_blocks(&p, &x, &mut scalar);
            proptest::prop_assert_eq!(scalar, got);
        }
    }

    #[test]
    fn supervised_fit_regresses_the_targets() {
        // Features: views of a hidden 2-D pose (a, b) mixed with a nuisance direction that
        // says nothing about the pose; targets: the pose in "degrees".
        let view = |a: f64, b: f64, nuisance: f64| -> [f32; 5] {
            [
                20.0 + 10.0 * a + nuisance,
                20.0 + 10.0 * b - nuisance,
                20.0 + 10.0 * (a + b),
                20.0 + nuisance,
                20.0 + 10.0 * (a - b),
            ]
            .map(|v| v as f32)
        };
        let mut state = 11u64;
        let mut u = || {
            state = splitmix(state);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut rows, mut targets) = (Vec::new(), Vec::new());
        for _ in 0..3000 {
            let (a, b, nuisance) = (u(), u(), 20.0 * u());
            rows.extend(view(a, b, nuisance));
            targets.extend([(100.0 * a) as f32, (100.0 * b) as f32]);
        }
        let p = Projection::fit_supervised(&rows, (&targets, 2), 5, 3, 4).unwrap();
        assert_eq!(
            p,
            Projection::fit_supervised(&rows, (&targets, 2), 5, 3, 4).unwrap()
        );
        let at = |v: [f32; 5]| {
            let mut o = [0f32; 3];
            p.apply(&v, &mut o).unwrap();
            o
        };
        // The nuisance moves the principal component, not the regressed coordinates.
        let (o1, o2) = (at(view(0.3, -0.2, -8.0)), at(view(0.3, -0.2, 8.0)));
        assert!((o1[0] - o2[0]).abs() > 10.0, "{o1:?} {o2:?}");
        assert!(
            (o1[1] - o2[1]).abs() <= 1.0 && (o1[2] - o2[2]).abs() <= 1.0,
            "{o1:?} {o2:?}"
        );
        // Each pose parameter moves its own regressed coordinate, linearly.
        let (base, da, db) = (
            at(view(0.0, 0.0, 0.0)),
            at(view(0.4, 0.0, 0.0)),
            at(view(0.0, 0.4, 0.0)),
        );
        assert!(
            (da[1] - base[1]).abs() > 8.0 && (da[2] - base[2]).abs() <= 1.0,
            "{base:?} {da:?}"
        );
        assert!(
            (db[2] - base[2]).abs() > 8.0 && (db[1] - base[1]).abs() <= 1.0,
            "{base:?} {db:?}"
        );
        let half = at(view(0.2, 0.0, 0.0));
        assert!(
            (2.0 * half[1] - base[1] - da[1]).abs() <= 2.0,
            "{base:?} {half:?} {da:?}"
        );
        // Bad targets are refused.
        assert!(Projection::fit_supervised(&rows, (&targets[..10], 2), 5, 3, 4).is_err());
        assert!(Projection::fit_supervised(&rows, (&targets, 2), 5, 2, 4).is_err());
        let mut nan = targets.clone();
        nan[7] = f32::NAN;
        let e = Projection::fit_supervised(&rows, (&nan, 2), 5, 3, 4)
            .unwrap_err()
            .to_string();
        assert!(e.contains("target 1 of row 3"), "{e}");
    }

    #[test]
    fn degenerate_data_still_gives_an_orthonormal_map() {
        // Every row equal but one coordinate: one direction of variance, three asked for.
        let mut rows = Vec::new();
        for i in 0..50 {
            rows.extend_from_slice(&[1.0, i as f32, 2.0, 3.0]);
        }
        let p = Projection::fit(&rows, 4, 3, 1).unwrap();
        // Weight columns (input i, output j at i * 3 + j): one common length, pairwise
        // orthogonal, the first along the one direction of variance.
        let col =
            |j: usize| -> Vec<f64> { (0..4).map(|i| f64::from(p.weights[i * 3 + j])).collect() };
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let cols: Vec<Vec<f64>> = (0..3).map(col).collect();
        let n2 = dot(&cols[0], &cols[0]);
        assert!(n2 > 0.0);
        for j in 0..3 {
            assert!(
                (dot(&cols[j], &cols[j]) / n2 - 1.0).abs() < 1e-6,
                "{cols:?}"
            );
            for k in 0..j {
                assert!(dot(&cols[j], &cols[k]).abs() < 1e-6 * n2, "{cols:?}");
            }
        }
        assert!(
            (cols[0][1].abs() / n2.sqrt() - 1.0).abs() < 1e-6,
            "{cols:?}"
        );
        // The first coordinate spreads the rows; the others, without variance, sit at 64.
        let at = |r: usize| {
            let mut out = [0f32; 3];
            p.apply(&rows[r * 4..r * 4 + 4], &mut out).unwrap();
            out
        };
        let (first, last) = (at(0), at(49));
        assert!((first[0] - last[0]).abs() > 100.0, "{first:?} {last:?}");
        assert_eq!(
            (first[1], first[2], last[1], last[2]),
            (64.0, 64.0, 64.0, 64.0)
        );
    }
}
