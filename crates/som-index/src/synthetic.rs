//! Deterministic synthetic data shaped like the Copycat database, for tests, benches and
//! demonstrations.
//!
//! Payloads lie along smooth one-dimensional manifolds: segments between adjoining "key"
//! vectors (like interpolated key postures), plus a small individual variation. Features are a
//! smooth non-linear map of the payload (random Fourier features, non-negative like HLAC
//! counts, and by default rounded to integers like counts), plus a little per-item noise (like
//! rendering differences). So entries near in payload space are near in feature space, and
//! each manifold forms elongated clusters.
//! Item `i` depends only on `(seed, i)`: any item can be generated alone, in any order, on any
//! thread.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::error::IndexError;
use crate::rows::FeatureRows;

/// Parameters of the generator.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticSpec {
    /// Feature dimension (1,600 for the paper's HLAC features).
    pub feature_dim: usize,
    /// Payload dimension (22 joint angles).
    pub payload_dim: usize,
    /// Number of key vectors; item segments join key `j` to key `j + 1`.
    pub keys: usize,
    /// Payload range of the keys: each component uniform in `[0, payload_range]`.
    pub payload_range: f32,
    /// Individual variation: each payload component moves by up to ± this.
    pub variation: f32,
    /// Phase change (radians) of a feature per unit of payload, roughly.
    pub frequency: f32,
    /// Feature amplitude: features lie in `[0, 2 × amplitude]` before noise.
    pub amplitude: f32,
    /// Per-item feature noise: uniform in ± this.
    pub feature_noise: f32,
    /// Round features to integers in `[0, 255]`, like HLAC counts of a binary contour image
    /// (the index then stores them as bytes).
    pub integer_features: bool,
    /// Seed.
    pub seed: u64,
}

impl Default for SyntheticSpec {
    fn default() -> Self {
        Self {
            feature_dim: 1600,
            payload_dim: 22,
            keys: 40,
            payload_range: 90.0,
            variation: 2.0,
            frequency: 0.02,
            amplitude: 8.0,
            feature_noise: 0.1,
            integer_features: true,
            seed: 1,
        }
    }
}

/// A generator built from a [`SyntheticSpec`].
#[derive(Clone, Debug)]
pub struct Synthetic {
    spec: SyntheticSpec,
    keys: Vec<f32>,
    omega: Vec<f32>,
    phase: Vec<f32>,
}

fn rng_for(seed: u64, stream: u64, index: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    r.set_stream(index);
    r
}

const KEYS: u64 = 1;
const MAP: u64 = 2;
const ITEM: u64 = 3;
const QUERY: u64 = 4;

impl Synthetic {
    /// A generator; the keys and the feature map are drawn from the seed.
    pub fn new(spec: SyntheticSpec) -> Self {
        let (fd, pd) = (spec.feature_dim, spec.payload_dim);
        let mut r = rng_for(spec.seed, KEYS, 0);
        let keys = (0..spec.keys.max(1) * pd)
            .map(|_| r.random::<f32>() * spec.payload_range)
            .collect();
        let mut r = rng_for(spec.seed, MAP, 0);
        // Components uniform in ±w with w chosen so a payload step of 1 along a random
        // direction changes the phase by about `frequency`.
        let w = spec.frequency * (3.0f32).sqrt();
        let omega = (0..fd * pd)
            .map(|_| (r.random::<f32>() * 2.0 - 1.0) * w)
            .collect();
        let phase = (0..fd)
            .map(|_| r.random::<f32>() * std::f32::consts::TAU)
            .collect();
        Self {
            spec,
            keys,
            omega,
            phase,
        }
    }

    /// The spec.
    pub fn spec(&self) -> &SyntheticSpec {
        &self.spec
    }

    /// Writes item `i`'s features and payload.
    pub fn item(&self, i: u64, features: &mut [f32], payload: &mut [f32]) {
        let s = &self.spec;
        let pd = s.payload_dim;
        let mut r = rng_for(s.seed, ITEM, i);
        let nk = s.keys.max(1);
        let seg = r.random_range(0..nk);
        let (a, b) = (
            &self.keys[seg * pd..(seg + 1) * pd],
            &self.keys[((seg + 1) % nk) * pd..][..pd],
        );
        let t: f32 = r.random();
        for j in 0..pd {
            payload[j] = a[j] + t * (b[j] - a[j]) + (r.random::<f32>() * 2.0 - 1.0) * s.variation;
        }
        self.features_of(payload, features);
        for f in features.iter_mut() {
            *f += (r.random::<f32>() * 2.0 - 1.0) * s.feature_noise;
            if s.integer_features {
                *f = f.round().clamp(0.0, 255.0);
            }
        }
    }

    /// The noise-free features of a payload.
    pub fn features_of(&self, payload: &[f32], out: &mut [f32]) {
        let pd = self.spec.payload_dim;
        for (fi, o) in out.iter_mut().enumerate() {
            let w = &self.omega[fi * pd..(fi + 1) * pd];
            let arg: f32 = w.iter().zip(payload).map(|(w, p)| w * p).sum::<f32>() + self.phase[fi];
            *o = self.spec.amplitude * (1.0 + libm::sinf(arg));
        }
    }

    /// Items `0..n`: features `n × feature_dim` and payloads `n × payload_dim`, generated in
    /// parallel (identical whatever the thread count).
    pub fn generate(&self, n: usize) -> (Vec<f32>, Vec<f32>) {
        let (fd, pd) = (self.spec.feature_dim, self.spec.payload_dim);
        let mut f = vec![0.0f32; n * fd];
        let mut p = vec![0.0f32; n * pd];
        f.par_chunks_exact_mut(fd)
            .zip(p.par_chunks_exact_mut(pd))
            .enumerate()
            .for_each(|(i, (f, p))| {
                self.item(i as u64, f, p);
            });
        (f, p)
    }

    /// Items `0..n` as compact [`FeatureRows`] (bytes for integer features) and payloads,
    /// generated in parallel chunks so that no `f32` copy of all the features is ever held.
    /// Fails only for a zero feature or payload dimension.
    pub fn generate_rows(&self, n: usize) -> Result<(FeatureRows, Vec<f32>), IndexError> {
        const CHUNK: usize = 4096;
        let (fd, pd) = (self.spec.feature_dim, self.spec.payload_dim);
        if pd == 0 {
            return Err(IndexError::Config("payload dimension 0".into()));
        }
        let mut rows = FeatureRows::with_capacity(fd, n)?;
        let mut p = vec![0.0f32; n * pd];
        let mut f = vec![0.0f32; CHUNK * fd];
        let mut pc = vec![0.0f32; CHUNK * pd];
        for start in (0..n).step_by(CHUNK) {
            let m = CHUNK.min(n - start);
            f[..m * fd]
                .par_chunks_exact_mut(fd)
                .zip(pc[..m * pd].par_chunks_exact_mut(pd))
                .enumerate()
                .for_each(|(i, (f, p))| self.item((start + i) as u64, f, p));
            p[start * pd..(start + m) * pd].copy_from_slice(&pc[..m * pd]);
            rows.push_rows(&f[..m * fd])?;
        }
        Ok((rows, p))
    }

    /// Query `j`: `base` (an item's features) plus Gaussian noise of standard deviation `sigma`
    /// per component, drawn from `(seed, j)`.
    pub fn query(&self, base: &[f32], j: u64, sigma: f32, out: &mut [f32]) {
        let mut r = rng_for(self.spec.seed, QUERY, j);
        let mut it = out.iter_mut().zip(base).peekable();
        while it.peek().is_some() {
            // Box–Muller: two normal deviates per pair of uniforms.
            let u1: f32 = r.random::<f32>().max(f32::MIN_POSITIVE);
            let u2: f32 = r.random();
            let rad = libm::sqrtf(-2.0 * libm::logf(u1)) * sigma;
            let ang = std::f32::consts::TAU * u2;
            if let Some((o, b)) = it.next() {
                *o = b + rad * libm::cosf(ang);
            }
            if let Some((o, b)) = it.next() {
                *o = b + rad * libm::sinf(ang);
            }
        }
    }
}
