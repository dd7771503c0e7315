//! A small convolutional network from the working image (the hand's mask, as hlac's segment
//! stage normalises it) to the 22 joint angles: the learnt direct estimate that the tracker
//! mixes with its neighbours' blend. A network of the shading (`NetShape::shading`) also
//! reads the hand's shading inside the mask (hlac's `FeaturePipeline::shading_image`) as a
//! second channel.
//!
//! The mask is pooled 2×2 to `side`×`side` (32), then three convolutions with ReLU
//! (4×4 stride 2, 3×3 stride 2, 3×3 stride 2; zero padding 1) halve it three times to 4×4,
//! a dense layer with ReLU and a linear one give the angles (in units of their training
//! spread, added to their training mean). About 180,000 multiply-adds a frame, laid out so
//! the innermost loop runs over output channels (contiguous, vectorised). With AVX2 the two
//! dense layers read only the weights of their non-zero inputs (most are zero after the
//! ReLU), which gives the same bits (`LiveInputs`).
//!
//! [`Net::fit`] trains it on masks rendered from the project's own hand model only (Adam on
//! the mean squared error, mini-batches, on-the-fly augmentation by small shifts, turns,
//! scalings and boundary noise), from a seed, in `f32` with every sum in a fixed order:
//! the same inputs and seed give the same bits whatever the thread count (batches are split
//! into fixed groups whose gradients are summed in order).

use rayon::prelude::*;

use crate::ModelError;

/// The network's layer sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct NetShape {
    /// Side of the working image the network reads (the pipeline's `size`, 64).
    pub input: usize,
    /// Output channels of the three convolutions.
    pub channels: [usize; 3],
    /// Units of the dense layer.
    pub hidden: usize,
    /// Outputs (22 angles).
    pub outputs: usize,
    /// Whether it also reads the hand's shading (hlac's `FeaturePipeline::shading_image`):
    /// the image it reads is then that shading (0 off the hand, 1–255 on it, 128 at the
    /// hand's mean), and its first layer sees two channels, the coverage and the shading.
    /// Networks written before it existed read the mask alone (left out of the training
    /// record when off, so their records read as before).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub shading: bool,
}

impl Default for NetShape {
    fn default() -> Self {
        Self {
            input: 64,
            channels: [8, 16, 24],
            hidden: 48,
            outputs: 22,
            shading: false,
        }
    }
}

impl NetShape {
    /// Side after the 2×2 pooling.
    fn pooled(&self) -> usize {
        self.input / 2
    }

    /// Channels of the pooled input: the coverage, and the shading if read.
    pub fn input_channels(&self) -> usize {
        1 + usize::from(self.shading)
    }

    /// The three convolutions: (kernel, input side, output side, input channels, output
    /// channels).
    fn convs(&self) -> [(usize, usize, usize, usize, usize); 3] {
        let s0 = self.pooled();
        let (s1, s2, s3) = (s0 / 2, s0 / 4, s0 / 8);
        let [c1, c2, c3] = self.channels;
        let c0 = self.input_channels();
        [
            (4, s0, s1, c0, c1),
            (3, s1, s2, c1, c2),
            (3, s2, s3, c2, c3),
        ]
    }

    /// Values into the dense layer.
    fn flat(&self) -> usize {
        let s3 = self.pooled() / 8;
        s3 * s3 * self.channels[2]
    }

    /// Number of parameters (weights and biases).
    pub fn parameters(&self) -> usize {
        let convs: usize = self
            .convs()
            .iter()
            .map(|&(k, _, _, ci, co)| k * k * ci * co + co)
            .sum();
        convs + self.flat() * self.hidden + self.hidden + self.hidden * self.outputs + self.outputs
    }

    /// Checks the sizes: the input a multiple of 16 from 16 to 256, channels multiples of
    /// [`LANES`] up to 256, units from 1 to 256, outputs from 1 to 64.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |m: String| Err(ModelError::Invalid(format!("network shape: {m}")));
        if !(16..=256).contains(&self.input) || self.input % 16 != 0 {
            return bad(format!(
                "the input side must be a multiple of 16 in 16..=256, not {}",
                self.input
            ));
        }
        if self
            .channels
            .iter()
            .any(|c| !(1..=256).contains(c) || c % LANES != 0)
            || !(1..=256).contains(&self.hidden)
        {
            return bad(format!(
                "channels {:?} must be multiples of {LANES} up to 256 and units {} lie in 1..=256",
                self.channels, self.hidden
            ));
        }
        if !(1..=64).contains(&self.outputs) {
            return bad(format!("outputs must lie in 1..=64, not {}", self.outputs));
        }
        Ok(())
    }
}

/// How [`Net::fit`] trains.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NetConfig {
    /// Layer sizes.
    pub shape: NetShape,
    /// Passes over the training set.
    pub epochs: usize,
    /// Samples per step.
    pub batch: usize,
    /// Adam's step size at the start (it decays along a half cosine to a hundredth).
    pub learning_rate: f32,
    /// Seed of the initial weights, the order of the samples and the augmentation.
    pub seed: u64,
    /// Largest shift of an augmented mask, working-image pixels.
    pub shift: f32,
    /// Largest turn of an augmented mask, degrees.
    pub turn_deg: f32,
    /// Largest relative scaling of an augmented mask. The working image's scale is the
    /// palm's inscribed radius, which a hand turned about its forearm narrows (by the
    /// cosine of the turn) and whose ratio to the fingers differs between people: ±20 %
    /// covers a turn of about 35° and a tenth either way in proportions.
    pub scale: f32,
    /// Chance that a boundary pixel of an augmented mask flips.
    pub boundary_noise: f32,
    /// The point augmentation turns and scales about, as fractions of the side (x, y):
    /// where the working image's scale and axis come from (the palm centre for hlac's
    /// segment stage), so an augmented sample errs as that measurement errs.
    #[serde(default = "default_centre")]
    pub centre: [f32; 2],
    /// Largest lengthening of an augmented mask along the hand's axis (the working image's
    /// vertical) against across it: the factor is drawn in `[1, 1 + stretch]`. The scale
    /// comes from the palm's width, so a hand turned by θ about its forearm arrives
    /// lengthened by 1/cos θ, which an even scaling does not draw. 0 (the default) draws
    /// nothing, so older recipes train as before.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stretch: f32,
}

/// Whether a stretch is the default (none): such configs serialise as before the field.
fn is_zero(v: &f32) -> bool {
    *v == 0.0
}

/// [`NetConfig::centre`]'s default: the middle of the image.
fn default_centre() -> [f32; 2] {
    [0.5, 0.5]
}

impl Default for NetConfig {
    fn default() -> Self {
        Self {
            shape: NetShape::default(),
            epochs: 12,
            batch: 64,
            learning_rate: 2e-3,
            seed: 1,
            shift: 2.0,
            turn_deg: 6.0,
            scale: 0.2,
            boundary_noise: 0.15,
            centre: default_centre(),
            stretch: 0.0,
        }
    }
}

/// Lanes of the forward pass's accumulators: channels and units come in blocks of this
/// many, so the innermost loop is one vector of fused multiply-adds.
pub const LANES: usize = 8;

/// Samples whose gradients one task sums, in order: the batch is split into groups of this
/// size whatever the thread count, and the groups' sums are added in order.
const GROUP: usize = 8;

/// Floor of an output's training spread, degrees: an angle that hardly varies in training
/// is not magnified.
const MIN_SPREAD: f32 = 5.0;

/// The trained network.
#[derive(Clone, Debug, PartialEq)]
pub struct Net {
    shape: NetShape,
    /// All parameters: per convolution its weights `[ky][kx][ci][co]` then biases `[co]`;
    /// the dense layer's `[in][out]` then biases; the output layer's likewise.
    params: Vec<f32>,
    /// Per output: the training mean and spread the outputs are in units of.
    mean: Vec<f32>,
    spread: Vec<f32>,
}

/// Buffers of one forward pass (and of the backward pass in training).
#[derive(Clone, Debug, Default)]
pub struct NetScratch {
    /// Activations: the pooled input, the three convolutions' outputs, the dense layer's,
    /// the outputs.
    act: [Vec<f32>; 6],
    /// Gradients with respect to the same.
    grad: [Vec<f32>; 6],
    /// The augmented mask (training).
    mask: Vec<u8>,
    /// Each convolution's input with its zero border, and the (side, channels) it was laid
    /// out for: the border is zeroed only when that changes.
    pad: [(usize, usize, Vec<f32>); 3],
    /// The dense layers' non-zero inputs (AVX2 pass).
    live: LiveInputs,
}

/// A dense layer's non-zero inputs, by the partial sum each goes into (`i % PARTS`): step
/// `s` holds the `s`-th non-zero input of each residue, value and index, and the residues
/// with fewer are padded with zeros (index 0) to the longest one's count.
///
/// An input of zero adds `0 · w = ±0` to its partial sum (every weight is finite), which
/// leaves the sum as it is: a sum starts at +0 and, rounding to nearest, never becomes −0
/// (`x + (−x)` is +0, and ±0 added to a non-zero sum changes nothing). So a pass over these
/// steps gives every partial sum the value the pass over all inputs gives, bit for bit, and
/// the ReLU layers' outputs are mostly zero (about three quarters of the dense layer's
/// inputs on the default evaluation), so it reads a quarter of the weights.
#[derive(Clone, Debug, Default)]
// Only the AVX2 pass reads the lists; the portable pass, the reference, sums every input.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
struct LiveInputs {
    vals: Vec<[f32; PARTS]>,
    rows: Vec<[u32; PARTS]>,
}

#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
impl LiveInputs {
    /// Lists `input`'s non-zero values.
    fn gather(&mut self, input: &[f32]) {
        let per = input.len().div_ceil(PARTS);
        self.vals.clear();
        self.vals.resize(per, [0.0; PARTS]);
        self.rows.clear();
        self.rows.resize(per, [0; PARTS]);
        let mut n = [0usize; PARTS];
        for (c, quad) in input.chunks(PARTS).enumerate() {
            for (q, &v) in quad.iter().enumerate() {
                // Written always, kept only when non-zero (no unpredictable branch): a slot
                // not kept holds a zero, as the padding must. n[q] ≤ c < per.
                self.vals[n[q]][q] = v;
                self.rows[n[q]][q] = (c * PARTS + q) as u32;
                n[q] += usize::from(v != 0.0);
            }
        }
        let steps = n.into_iter().max().unwrap_or(0);
        self.vals.truncate(steps);
        self.rows.truncate(steps);
    }
}

/// Offsets of each layer's weights and biases in the parameter vector.
#[derive(Clone, Copy, Debug)]
struct Layout {
    conv: [(usize, usize); 3],
    dense: (usize, usize),
    out: (usize, usize),
    total: usize,
}

fn layout(shape: &NetShape) -> Layout {
    let mut at = 0;
    let mut conv = [(0, 0); 3];
    for (c, &(k, _, _, ci, co)) in conv.iter_mut().zip(&shape.convs()) {
        *c = (at, at + k * k * ci * co);
        at += k * k * ci * co + co;
    }
    let dense = (at, at + shape.flat() * shape.hidden);
    at += shape.flat() * shape.hidden + shape.hidden;
    let out = (at, at + shape.hidden * shape.outputs);
    at += shape.hidden * shape.outputs + shape.outputs;
    Layout {
        conv,
        dense,
        out,
        total: at,
    }
}

impl Net {
    /// The layer sizes.
    pub fn shape(&self) -> &NetShape {
        &self.shape
    }

    /// Outputs per frame.
    pub fn outputs(&self) -> usize {
        self.shape.outputs
    }

    /// The estimate for a working image (`input`² bytes, object non-zero) into `out`
    /// (`outputs()` values).
    pub fn predict(
        &self,
        working: &[u8],
        out: &mut [f32],
        scratch: &mut NetScratch,
    ) -> Result<(), ModelError> {
        let n = self.shape.input * self.shape.input;
        if working.len() != n || out.len() != self.shape.outputs {
            return Err(ModelError::Invalid(format!(
                "network: got a {}-pixel image and room for {} outputs, it takes {n} and gives {}",
                working.len(),
                out.len(),
                self.shape.outputs
            )));
        }
        forward(&self.shape, &self.params, working, scratch);
        for (((o, &y), &m), &s) in out
            .iter_mut()
            .zip(&scratch.act[5])
            .zip(&self.mean)
            .zip(&self.spread)
        {
            *o = m + s * y;
        }
        Ok(())
    }

    /// Trains a network on `masks` (`shape.input`² bytes each, object non-zero) and their
    /// `targets` (`shape.outputs` values each).
    pub fn fit(masks: &[u8], targets: &[f32], config: &NetConfig) -> Result<Net, ModelError> {
        let shape = config.shape;
        shape.validate()?;
        let bad = |m: String| Err(ModelError::Invalid(format!("network fit: {m}")));
        let n_px = shape.input * shape.input;
        let n = masks.len() / n_px;
        if n == 0 || masks.len() != n * n_px || targets.len() != n * shape.outputs {
            return bad(format!(
                "{} mask bytes and {} targets do not make whole samples of {n_px} and {}",
                masks.len(),
                targets.len(),
                shape.outputs
            ));
        }
        if targets.iter().any(|t| !t.is_finite()) {
            return bad("a target is not finite".into());
        }
        if config.epochs == 0 || config.batch == 0 || config.batch > 1 << 16 {
            return bad("epochs and batch must be at least 1 (batch at most 65536)".into());
        }
        if !(config.learning_rate > 0.0 && config.learning_rate < 1.0) {
            return bad(format!(
                "the learning rate must lie in (0, 1), not {}",
                config.learning_rate
            ));
        }
        if !config.centre.iter().all(|c| (0.0..=1.0).contains(c)) {
            return bad(format!(
                "the augmentation's centre must lie in the image ([0, 1] each), not {:?}",
                config.centre
            ));
        }
        if !(0.0..=1.0).contains(&config.stretch) {
            return bad(format!(
                "the augmentation's stretch must lie in [0, 1], not {}",
                config.stretch
            ));
        }
        // Output normalisation: every sum in order, in f64.
        let k = shape.outputs;
        let mut mean = vec![0f64; k];
        for t in targets.chunks_exact(k) {
            for (m, &v) in mean.iter_mut().zip(t) {
                *m += f64::from(v);
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut var = vec![0f64; k];
        for t in targets.chunks_exact(k) {
            for ((s, &v), &m) in var.iter_mut().zip(t).zip(&mean) {
                *s += (f64::from(v) - m).powi(2);
            }
        }
        let mean: Vec<f32> = mean.iter().map(|&m| m as f32).collect();
        let spread: Vec<f32> = var
            .iter()
            .map(|&v| ((v / n as f64).sqrt() as f32).max(MIN_SPREAD))
            .collect();
        let goal: Vec<f32> = targets
            .chunks_exact(k)
            .flat_map(|t| {
                t.iter()
                    .zip(&mean)
                    .zip(&spread)
                    .map(|((&v, &m), &s)| (v - m) / s)
            })
            .collect();

        let lay = layout(&shape);
        let mut params = init_params(&shape, &lay, config.seed);
        let (mut m1, mut m2) = (vec![0f32; lay.total], vec![0f32; lay.total]);
        let steps_per_epoch = n.div_ceil(config.batch);
        let total_steps = (steps_per_epoch * config.epochs) as f32;
        let mut step = 0u64;
        // β₁ᵗ and β₂ᵗ of Adam's bias correction, as running products.
        let mut decay = (1f32, 1f32);
        let mut order: Vec<usize> = (0..n).collect();
        for epoch in 0..config.epochs {
            shuffle(
                &mut order,
                copycat_base::splitmix64(config.seed ^ (epoch as u64 + 1) << 32),
            );
            for batch in order.chunks(config.batch) {
                // Per group of samples, the summed gradient, in parallel; then in order.
                let groups: Vec<Vec<f32>> = batch
                    .par_chunks(GROUP)
                    .enumerate()
                    .map_init(NetScratch::default, |scratch, (g, items)| {
                        let mut grad = vec![0f32; lay.total];
                        for (j, &i) in items.iter().enumerate() {
                            let salt = copycat_base::splitmix64(
                                config.seed
                                    ^ (step << 20)
                                    ^ ((g * GROUP + j) as u64)
                                    ^ 0xA5A5_0000_0000_0000,
                            );
                            augment(
                                &masks[i * n_px..(i + 1) * n_px],
                                shape.input,
                                config,
                                salt,
                                &mut scratch.mask,
                            );
                            let mask = std::mem::take(&mut scratch.mask);
                            forward(&shape, &params, &mask, scratch);
                            backward(
                                &shape,
                                &lay,
                                &params,
                                &goal[i * k..(i + 1) * k],
                                scratch,
                                &mut grad,
                            );
                            scratch.mask = mask;
                        }
                        grad
                    })
                    .collect();
                let mut grad = vec![0f32; lay.total];
                for g in &groups {
                    for (a, &b) in grad.iter_mut().zip(g) {
                        *a += b;
                    }
                }
                let scale = 1.0 / batch.len() as f32;
                step += 1;
                let progress = step as f32 / total_steps;
                // libm's cosine: the same bits on every platform.
                let lr = config.learning_rate
                    * (0.01 + 0.99 * 0.5 * (1.0 + libm::cosf(std::f32::consts::PI * progress)));
                decay.0 *= ADAM_B1;
                decay.1 *= ADAM_B2;
                adam(&mut params, &grad, scale, &mut m1, &mut m2, decay, lr);
            }
        }
        Ok(Net {
            shape,
            params,
            mean,
            spread,
        })
    }

    /// Little-endian image: magic, the shape (u32s), the output mean and spread, the
    /// parameters (f32). A network of the mask alone is written as before ([`NET_MAGIC`],
    /// six words of shape); one that reads the shading too under [`NET_MAGIC_SHADING`],
    /// with a seventh word, its input channels.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(64 + 4 * (self.params.len() + 2 * self.mean.len()));
        let s = &self.shape;
        out.extend_from_slice(if s.shading {
            NET_MAGIC_SHADING
        } else {
            NET_MAGIC
        });
        let mut words = vec![
            s.input,
            s.channels[0],
            s.channels[1],
            s.channels[2],
            s.hidden,
            s.outputs,
        ];
        if s.shading {
            words.push(s.input_channels());
        }
        for v in words {
            out.extend_from_slice(&(v as u32).to_le_bytes());
        }
        for v in self.mean.iter().chain(&self.spread).chain(&self.params) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Decodes [`Net::to_bytes`], checking the shape, the length and the values.
    pub fn from_bytes(bytes: &[u8]) -> Result<Net, ModelError> {
        let bad = |m: String| ModelError::Invalid(format!("network section: {m}"));
        let magic = bytes.get(..NET_MAGIC.len());
        let shading = magic == Some(NET_MAGIC_SHADING);
        let words = if shading { 7 } else { 6 };
        if bytes.len() < NET_MAGIC.len() + 4 * words || !(shading || magic == Some(NET_MAGIC)) {
            return Err(bad("not a copycat network (bad magic or too short)".into()));
        }
        let word = |i: usize| {
            let at = NET_MAGIC.len() + 4 * i;
            u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]) as usize
        };
        let shape = NetShape {
            input: word(0),
            channels: [word(1), word(2), word(3)],
            hidden: word(4),
            outputs: word(5),
            shading,
        };
        if shading && word(6) != shape.input_channels() {
            return Err(bad(format!(
                "a network of the shading reads {} input channels, not {}",
                shape.input_channels(),
                word(6)
            )));
        }
        shape.validate().map_err(|e| bad(e.to_string()))?;
        let floats = 2 * shape.outputs + shape.parameters();
        let body = &bytes[NET_MAGIC.len() + 4 * words..];
        if body.len() != 4 * floats {
            return Err(bad(format!(
                "the shape needs {} bytes of values, found {}",
                4 * floats,
                body.len()
            )));
        }
        let vals: Vec<f32> = body
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if let Some(i) = vals.iter().position(|v| !v.is_finite() || v.abs() > 1e6) {
            return Err(bad(format!(
                "value {i} is not a finite weight of reasonable size"
            )));
        }
        let k = shape.outputs;
        if vals[k..2 * k].iter().any(|&s| s <= 0.0) {
            return Err(bad("an output spread is not positive".into()));
        }
        Ok(Net {
            shape,
            mean: vals[..k].to_vec(),
            spread: vals[k..2 * k].to_vec(),
            params: vals[2 * k..].to_vec(),
        })
    }
}

/// The first bytes of a network image (of the mask alone).
pub const NET_MAGIC: &[u8; 8] = b"CCNET001";
/// The first bytes of a network image that reads the shading as well.
pub const NET_MAGIC_SHADING: &[u8; 8] = b"CCNET002";

/// He-initialised weights (uniform with the variance 2 / fan-in), zero biases.
fn init_params(shape: &NetShape, lay: &Layout, seed: u64) -> Vec<f32> {
    let mut p = vec![0f32; lay.total];
    let mut state = copycat_base::splitmix64(seed ^ 0x4E45_5449_4E49_5400);
    let mut uniform = |limit: f32| {
        state = copycat_base::splitmix64(state);
        // 24 random bits to [-1, 1).
        ((state >> 40) as f32 / (1u64 << 23) as f32 - 1.0) * limit
    };
    for (&(k, _, _, ci, _), &(w0, w1)) in shape.convs().iter().zip(&lay.conv) {
        let limit = (6.0 / (k * k * ci) as f32).sqrt();
        p[w0..w1].iter_mut().for_each(|w| *w = uniform(limit));
    }
    let limit = (6.0 / shape.flat() as f32).sqrt();
    p[lay.dense.0..lay.dense.1]
        .iter_mut()
        .for_each(|w| *w = uniform(limit));
    let limit = (3.0 / shape.hidden as f32).sqrt();
    p[lay.out.0..lay.out.1]
        .iter_mut()
        .for_each(|w| *w = uniform(limit));
    p
}

/// Fisher–Yates with splitmix64.
fn shuffle(v: &mut [usize], seed: u64) {
    let mut state = seed;
    for i in (1..v.len()).rev() {
        state = copycat_base::splitmix64(state);
        let j = (state % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
}

/// Adam's decay rates of the gradient's first and second moments.
const ADAM_B1: f32 = 0.9;
const ADAM_B2: f32 = 0.999;

/// One Adam step on the summed gradient times `scale`; `decay` holds β₁ᵗ and β₂ᵗ.
fn adam(
    p: &mut [f32],
    g: &[f32],
    scale: f32,
    m1: &mut [f32],
    m2: &mut [f32],
    decay: (f32, f32),
    lr: f32,
) {
    const EPS: f32 = 1e-8;
    let (c1, c2) = (1.0 - decay.0, 1.0 - decay.1);
    for (((w, &gr), a), b) in p.iter_mut().zip(g).zip(m1.iter_mut()).zip(m2.iter_mut()) {
        let gr = gr * scale;
        *a = ADAM_B1 * *a + (1.0 - ADAM_B1) * gr;
        *b = ADAM_B2 * *b + (1.0 - ADAM_B2) * gr * gr;
        *w -= lr * (*a / c1) / ((*b / c2).sqrt() + EPS);
    }
}

/// The augmented copy of a working image: turned, scaled and shifted about the centre
/// (nearest pixel, values kept, outside is background), then boundary pixels flipped at
/// random (to background 0, or to the hand at 128). With the shading, its contrast and a
/// light gradient across the hand are then varied and noise added ([`SHADING_JITTER`]).
fn augment(src: &[u8], side: usize, c: &NetConfig, seed: u64, out: &mut Vec<u8>) {
    let mut state = seed;
    let mut u = || {
        state = copycat_base::splitmix64(state);
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let turn = (2.0 * u() - 1.0) * c.turn_deg.to_radians();
    let zoom = 1.0 + (2.0 * u() - 1.0) * c.scale;
    let (dx, dy) = ((2.0 * u() - 1.0) * c.shift, (2.0 * u() - 1.0) * c.shift);
    // Drawn only when asked for, so recipes without it keep their random stream. Half the
    // samples keep their proportions: most views face the camera.
    let stretch = if c.stretch > 0.0 {
        1.0 + (2.0 * u() - 1.0).max(0.0) * c.stretch
    } else {
        1.0
    };
    let (s, co) = (libm::sinf(turn) / zoom, libm::cosf(turn) / zoom);
    let (hx, hy) = (side as f32 * c.centre[0], side as f32 * c.centre[1]);
    out.clear();
    out.resize(side * side, 0);
    for y in 0..side {
        for x in 0..side {
            let (px, py) = (x as f32 + 0.5 - hx - dx, y as f32 + 0.5 - hy - dy);
            let (sx, sy) = (co * px + s * py + hx, (-s * px + co * py) / stretch + hy);
            if sx >= 0.0 && sy >= 0.0 && (sx as usize) < side && (sy as usize) < side {
                out[y * side + x] = src[sy as usize * side + sx as usize];
            }
        }
    }
    if c.boundary_noise > 0.0 {
        let orig: Vec<bool> = out.iter().map(|&v| v != 0).collect();
        for y in 1..side - 1 {
            for x in 1..side - 1 {
                let i = y * side + x;
                let v = orig[i];
                let edge = orig[i - 1] != v
                    || orig[i + 1] != v
                    || orig[i - side] != v
                    || orig[i + side] != v;
                if edge && u() < c.boundary_noise {
                    out[i] = if v { 0 } else { 128 };
                }
            }
        }
    }
    if c.shape.shading {
        let [gain, ramp, noise] = SHADING_JITTER;
        let g = 1.0 + (2.0 * u() - 1.0) * gain;
        // A gradient of up to `ramp` levels across the side, in a random direction.
        let dir = u() * std::f32::consts::TAU;
        let (gx, gy) = (
            libm::cosf(dir) * ramp / side as f32,
            libm::sinf(dir) * ramp / side as f32,
        );
        let mid = side as f32 / 2.0;
        for y in 0..side {
            for x in 0..side {
                let o = &mut out[y * side + x];
                if *o != 0 {
                    let light = gx * (x as f32 - mid) + gy * (y as f32 - mid);
                    let v = 128.0 + g * (f32::from(*o) - 128.0) + light + (2.0 * u() - 1.0) * noise;
                    *o = v.round().clamp(1.0, 255.0) as u8;
                }
            }
        }
    }
}

/// How much augmentation varies the shading: its contrast (± share), a light gradient
/// across the image (levels) and per-pixel noise (± levels). Real light differs from the
/// renderer's in ways no render draws: the hand's own normalisation removes tone and
/// exposure, and these cover what is left of contrast, gradient and sensor noise.
const SHADING_JITTER: [f32; 3] = [0.3, 24.0, 6.0];

/// The forward pass: activations into `s.act`. On CPUs with AVX2 and FMA the whole pass is
/// compiled for them and the multiply-adds run in AVX2 registers; every one is fused on
/// every CPU, in one order, so the outputs are the same bits everywhere.
fn forward(shape: &NetShape, p: &[f32], mask: &[u8], s: &mut NetScratch) {
    #[cfg(target_arch = "x86_64")]
    if copycat_base::CpuFeatures::get().avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked at run time).
        unsafe { forward_avx2(shape, p, mask, s) };
        return;
    }
    forward_body::<false>(shape, p, mask, s);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn forward_avx2(shape: &NetShape, p: &[f32], mask: &[u8], s: &mut NetScratch) {
    forward_body::<true>(shape, p, mask, s);
}

/// The pass itself; `SIMD` only where AVX2 and FMA are present.
#[inline(always)]
fn forward_body<const SIMD: bool>(shape: &NetShape, p: &[f32], mask: &[u8], s: &mut NetScratch) {
    let lay = layout(shape);
    let side = shape.input;
    let s0 = shape.pooled();
    // 2×2 pooling of the mask to [-0.5, 0.5]; with the shading, channels last, the mean
    // over the block of (v − 128) / 128 on the hand and 0 off it.
    let a0 = &mut s.act[0];
    a0.clear();
    if shape.shading {
        a0.resize(2 * s0 * s0, 0.0);
        for y in 0..s0 {
            for x in 0..s0 {
                let i = 2 * y * side + 2 * x;
                let (mut on, mut shade) = (0i32, 0i32);
                for v in [mask[i], mask[i + 1], mask[i + side], mask[i + side + 1]] {
                    if v != 0 {
                        on += 1;
                        shade += i32::from(v) - 128;
                    }
                }
                a0[2 * (y * s0 + x)] = on as f32 * 0.25 - 0.5;
                a0[2 * (y * s0 + x) + 1] = shade as f32 * (0.25 / 128.0);
            }
        }
    } else {
        a0.resize(s0 * s0, 0.0);
        // Row pairs as pairs of bytes: no index arithmetic per pixel, so it vectorises.
        for (o, rows) in a0.chunks_exact_mut(s0).zip(mask.chunks_exact(2 * side)) {
            let (r0, r1) = rows.split_at(side);
            for ((o, a), b) in o.iter_mut().zip(r0.chunks_exact(2)).zip(r1.chunks_exact(2)) {
                let on = u32::from(a[0] != 0)
                    + u32::from(a[1] != 0)
                    + u32::from(b[0] != 0)
                    + u32::from(b[1] != 0);
                *o = on as f32 * 0.25 - 0.5;
            }
        }
    }
    for (l, (&(k, si, so, ci, co), &(w0, b0))) in shape.convs().iter().zip(&lay.conv).enumerate() {
        let (input, output) = split_pair(&mut s.act, l);
        conv_forward::<SIMD>(
            input,
            &mut s.pad[l],
            output,
            &p[w0..b0],
            &p[b0..b0 + co],
            k,
            si,
            so,
            ci,
            co,
            true,
        );
    }
    let (input, output) = split_pair(&mut s.act, 3);
    dense_forward::<SIMD>(
        input,
        output,
        &p[lay.dense.0..lay.dense.1],
        &p[lay.dense.1..lay.dense.1 + shape.hidden],
        shape.flat(),
        shape.hidden,
        true,
        &mut s.live,
    );
    let (input, output) = split_pair(&mut s.act, 4);
    dense_forward::<SIMD>(
        input,
        output,
        &p[lay.out.0..lay.out.1],
        &p[lay.out.1..lay.out.1 + shape.outputs],
        shape.hidden,
        shape.outputs,
        false,
        &mut s.live,
    );
}

#[inline(always)]
/// Layer `l`'s input and output activations.
fn split_pair(act: &mut [Vec<f32>; 6], l: usize) -> (&[f32], &mut Vec<f32>) {
    let (a, b) = act.split_at_mut(l + 1);
    (&a[l], &mut b[0])
}

/// Partial sums per output: the multiply-adds of one output go round-robin into this many
/// accumulators (added in a fixed order at the end), so that they are not one chain of
/// dependent instructions.
const PARTS: usize = 4;

/// The terms of [`fma_finish`]: `segs` segments of `run` source values each, segment `g`
/// of output `p` at `src[p][g * seg_stride..][..run]`; term `j` of segment `g` meets weight
/// row `g * run + j` and goes into partial sum `j % PARTS` (as one run of one output's
/// block over each segment in turn, on accumulators it keeps, would add them).
#[derive(Clone, Copy)]
struct Terms {
    run: usize,
    segs: usize,
    seg_stride: usize,
}

/// `P` outputs (pixels, each with its own source) × `B` blocks of channels (`blk`,
/// `blk + LANES`, …), from zero over all segments of `terms`, then finished as [`finish`]
/// does into `out[p][b · LANES..]` (each `out[p]` starting at channel `blk`, `bias` too).
/// The accumulators stay in registers: each source value is broadcast once for all blocks,
/// and the `P · B · PARTS` chains are independent, so the fused multiply-adds overlap
/// instead of waiting on each other. Every partial sum receives exactly the terms
/// that run gives it, in the same order: the same bits (tested against it).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fma_finish<const SIMD: bool, const P: usize, const B: usize>(
    src: [&[f32]; P],
    terms: Terms,
    rows: &[f32],
    stride: usize,
    blk: usize,
    bias: &[f32],
    out: [&mut [f32]; P],
    relu: bool,
) {
    let Terms {
        run,
        segs,
        seg_stride,
    } = terms;
    assert!(run > 0 && segs > 0);
    assert!(src.iter().all(|s| (segs - 1) * seg_stride + run <= s.len()));
    assert!((segs * run - 1) * stride + blk + B * LANES <= rows.len());
    assert!(bias.len() >= B * LANES && out.iter().all(|o| o.len() >= B * LANES));
    #[cfg(target_arch = "x86_64")]
    if SIMD {
        // SAFETY: SIMD is set only inside `forward_avx2`, on a CPU with AVX2 and FMA; the
        // bounds are checked above.
        unsafe { fma_finish_avx2::<P, B>(src, terms, rows, stride, blk, bias, out, relu) };
        return;
    }
    for (s, o) in src.iter().zip(out) {
        let mut acc = [[[0f32; LANES]; PARTS]; B];
        for g in 0..segs {
            for j in 0..run {
                let v = s[g * seg_stride + j];
                let t = g * run + j;
                for (b, a) in acc.iter_mut().enumerate() {
                    let row = &rows[t * stride + blk + b * LANES..][..LANES];
                    for (x, &w) in a[j % PARTS].iter_mut().zip(row) {
                        *x = v.mul_add(w, *x);
                    }
                }
            }
        }
        for (b, a) in acc.iter().enumerate() {
            finish(a, &bias[b * LANES..], &mut o[b * LANES..], relu);
        }
    }
}

/// [`fma_finish`] in AVX2 registers. The caller checks every bound, and calls it only from
/// code compiled for AVX2 and FMA (into which it is inlined).
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn fma_finish_avx2<const P: usize, const B: usize>(
    src: [&[f32]; P],
    terms: Terms,
    rows: &[f32],
    stride: usize,
    blk: usize,
    bias: &[f32],
    out: [&mut [f32]; P],
    relu: bool,
) {
    use std::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_max_ps, _mm256_set1_ps,
        _mm256_setzero_ps, _mm256_storeu_ps,
    };
    let Terms {
        run,
        segs,
        seg_stride,
    } = terms;
    // SAFETY: the caller checked that every segment of every source, every weight row read
    // (from `blk`, B · LANES wide), the biases and the outputs lie in their slices.
    unsafe {
        let zero = _mm256_setzero_ps();
        let mut a = [[[zero; PARTS]; B]; P];
        for g in 0..segs {
            let w = rows.as_ptr().add(g * run * stride + blk);
            let base: [*const f32; P] =
                std::array::from_fn(|p| src[p].as_ptr().add(g * seg_stride));
            // Term j into partial sum j % PARTS: whole quads with the partial sums named
            // at compile time (so they stay in registers), then the rest.
            let term = |a: &mut [[[__m256; PARTS]; B]; P], j: usize, q: usize| {
                let row = w.add(j * stride);
                let wb: [__m256; B] = std::array::from_fn(|b| _mm256_loadu_ps(row.add(b * LANES)));
                for p in 0..P {
                    let v = _mm256_set1_ps(*base[p].add(j));
                    for b in 0..B {
                        a[p][b][q] = _mm256_fmadd_ps(v, wb[b], a[p][b][q]);
                    }
                }
            };
            let quads = run / PARTS;
            for qd in 0..quads {
                let j = qd * PARTS;
                term(&mut a, j, 0);
                term(&mut a, j + 1, 1);
                term(&mut a, j + 2, 2);
                term(&mut a, j + 3, 3);
            }
            for j in quads * PARTS..run {
                match j % PARTS {
                    0 => term(&mut a, j, 0),
                    1 => term(&mut a, j, 1),
                    _ => term(&mut a, j, 2),
                }
            }
        }
        for (a, o) in a.iter().zip(out) {
            for (b, &[p0, p1, p2, p3]) in a.iter().enumerate() {
                let sum = _mm256_add_ps(_mm256_add_ps(p0, p1), _mm256_add_ps(p2, p3));
                let mut v = _mm256_add_ps(_mm256_loadu_ps(bias.as_ptr().add(b * LANES)), sum);
                if relu {
                    // max(v, 0) gives 0 for NaN and for −0, as `finish` does.
                    v = _mm256_max_ps(v, zero);
                }
                _mm256_storeu_ps(o.as_mut_ptr().add(b * LANES), v);
            }
        }
    }
}

/// `b + ((p0 + p1) + (p2 + p3))` per lane.
#[inline(always)]
fn finish(acc: &[[f32; LANES]; PARTS], b: &[f32], out: &mut [f32], relu: bool) {
    // Fixed sizes, so the lanes compile to vector instructions.
    let b: &[f32; LANES] = b[..LANES].try_into().expect("a block of biases");
    let out: &mut [f32; LANES] = (&mut out[..LANES]).try_into().expect("a block of outputs");
    for l in 0..LANES {
        let v = b[l] + ((acc[0][l] + acc[1][l]) + (acc[2][l] + acc[3][l]));
        out[l] = if relu { relu_of(v) } else { v };
    }
}

/// max(v, 0), and 0 for NaN and −0 (as the AVX2 `max` with 0 second gives).
#[inline(always)]
fn relu_of(v: f32) -> f32 {
    if v > 0.0 { v } else { 0.0 }
}

/// One output's next blocks of channels from `blk` (up to three of the `n / LANES`, `n` a
/// multiple of [`LANES`]): [`fma_finish`] from `src` into `out[blk..]`; returns the channels
/// done.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn next_blocks<const SIMD: bool>(
    src: &[f32],
    terms: Terms,
    w: &[f32],
    stride: usize,
    blk: usize,
    n: usize,
    bias: &[f32],
    out: &mut [f32],
    relu: bool,
) -> usize {
    let (o, bias) = (&mut out[blk..], &bias[blk..]);
    match (n - blk) / LANES {
        1 => {
            fma_finish::<SIMD, 1, 1>([src], terms, w, stride, blk, bias, [o], relu);
            LANES
        }
        // Four as two and two: no block left alone.
        2 | 4 => {
            fma_finish::<SIMD, 1, 2>([src], terms, w, stride, blk, bias, [o], relu);
            2 * LANES
        }
        _ => {
            fma_finish::<SIMD, 1, 3>([src], terms, w, stride, blk, bias, [o], relu);
            3 * LANES
        }
    }
}

/// A convolution with zero padding 1 and stride 2, channels last: output `[y][x][co]`,
/// `co` a multiple of [`LANES`]. The input is first copied into `pad` with its zero border,
/// so every output has all `k·k·ci` taps; per output, row of taps `ky` and block of
/// channels, tap `j` of the row (in (kx, ci) order) goes into partial sum `j % PARTS`.
/// With `relu`, every output is `max(·, 0)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn conv_forward<const SIMD: bool>(
    input: &[f32],
    pad: &mut (usize, usize, Vec<f32>),
    out: &mut Vec<f32>,
    w: &[f32],
    b: &[f32],
    k: usize,
    si: usize,
    so: usize,
    ci: usize,
    co: usize,
    relu: bool,
) {
    let ps = si + 2;
    if (pad.0, pad.1) != (ps, ci) {
        *pad = (ps, ci, vec![0.0; ps * ps * ci]);
    }
    // Only the interior is written: the border stays zero.
    let pad = &mut pad.2;
    for y in 0..si {
        pad[((y + 1) * ps + 1) * ci..((y + 1) * ps + 1 + si) * ci]
            .copy_from_slice(&input[y * si * ci..(y + 1) * si * ci]);
    }
    // Every output is written below: no clearing.
    out.resize(so * so * co, 0.0);
    // Row ky of a pixel's taps: its k taps, all channels, contiguous in `pad` (one
    // segment each) and in `w`.
    let terms = Terms {
        run: k * ci,
        segs: k,
        seg_stride: ps * ci,
    };
    let w = &w[..k * k * ci * co];
    // The default network's three shapes with their runs and segments as constants, so
    // that the loops over them unroll: the first layer's runs are a single quad of taps,
    // where the loop's own bookkeeping had cost more than its multiply-adds. The same terms
    // in the same order: the same bits.
    let pad = pad.as_slice();
    match (terms.run, terms.segs) {
        (4, 4) => conv_pixels::<SIMD, 4, 4>(pad, out, w, b, terms, so, co, ps, ci, relu),
        (24, 3) => conv_pixels::<SIMD, 24, 3>(pad, out, w, b, terms, so, co, ps, ci, relu),
        (48, 3) => conv_pixels::<SIMD, 48, 3>(pad, out, w, b, terms, so, co, ps, ci, relu),
        _ => conv_pixels::<SIMD, 0, 0>(pad, out, w, b, terms, so, co, ps, ci, relu),
    }
}

/// The output pixels of [`conv_forward`], from its zero-bordered input `pad` (`ps` wide,
/// `ci` channels): each pixel's taps are `terms`, whose run and segments are `RUN` and
/// `SEGS` when those are not 0 (the caller has matched them: constants, so the loops over
/// them unroll).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn conv_pixels<const SIMD: bool, const RUN: usize, const SEGS: usize>(
    pad: &[f32],
    out: &mut [f32],
    w: &[f32],
    b: &[f32],
    terms: Terms,
    so: usize,
    co: usize,
    ps: usize,
    ci: usize,
    relu: bool,
) {
    let terms = if RUN > 0 {
        debug_assert_eq!((terms.run, terms.segs), (RUN, SEGS));
        Terms {
            run: RUN,
            segs: SEGS,
            ..terms
        }
    } else {
        terms
    };
    let blocks = co / LANES;
    for oy in 0..so {
        let at = |ox: usize| &pad[(2 * oy * ps + 2 * ox) * ci..];
        let row = &mut out[oy * so * co..(oy + 1) * so * co];
        let mut ox = 0;
        while ox < so {
            let pixels = &mut row[ox * co..];
            if blocks == 1 && ox + 2 < so {
                // One block a pixel: three pixels at a time, for twelve chains.
                let mut o = pixels.chunks_exact_mut(co);
                let outs = std::array::from_fn(|_| o.next().expect("three pixels"));
                let src = [at(ox), at(ox + 1), at(ox + 2)];
                fma_finish::<SIMD, 3, 1>(src, terms, w, co, 0, b, outs, relu);
                ox += 3;
                continue;
            }
            // Up to three blocks at a time, for up to twelve chains.
            let pixel = &mut pixels[..co];
            let mut blk = 0;
            while blk < co {
                blk += next_blocks::<SIMD>(at(ox), terms, w, co, blk, co, b, pixel, relu);
            }
            ox += 1;
        }
    }
}

/// A dense layer: `out[j] = b[j] + Σ_i in[i] · w[i][j]`, input `i` into partial sum
/// `i % PARTS`, the partial sums added in a fixed order; with `relu`, `max(out[j], 0)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn dense_forward<const SIMD: bool>(
    input: &[f32],
    out: &mut Vec<f32>,
    w: &[f32],
    b: &[f32],
    n_in: usize,
    n_out: usize,
    relu: bool,
    live: &mut LiveInputs,
) {
    // Every output is written below: no clearing.
    out.resize(n_out, 0.0);
    let full = n_out - n_out % LANES;
    let input = &input[..n_in];
    let w = &w[..n_in * n_out];
    // With AVX2, the blocks of eight outputs over the non-zero inputs only: the same bits.
    let mut blk = live_dense::<SIMD>(input, w, n_out, full, b, out, relu, live);
    let terms = Terms {
        run: n_in,
        segs: 1,
        seg_stride: 0,
    };
    // Up to three blocks at a time: every input broadcast once for them.
    while blk < full {
        blk += next_blocks::<SIMD>(input, terms, w, n_out, blk, full, b, out, relu);
    }
    for j in full..n_out {
        let mut acc = [0f32; PARTS];
        for (i, (&v, row)) in input.iter().zip(w.chunks_exact(n_out)).enumerate() {
            acc[i % PARTS] = v.mul_add(row[j], acc[i % PARTS]);
        }
        let v = b[j] + ((acc[0] + acc[1]) + (acc[2] + acc[3]));
        out[j] = if relu { relu_of(v) } else { v };
    }
}

/// With `SIMD` (AVX2 and FMA), a dense layer's first `full` outputs (whole blocks) from
/// its non-zero inputs only ([`LiveInputs`]); returns the outputs done (0 without `SIMD`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn live_dense<const SIMD: bool>(
    input: &[f32],
    w: &[f32],
    n_out: usize,
    full: usize,
    b: &[f32],
    out: &mut [f32],
    relu: bool,
    live: &mut LiveInputs,
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if SIMD {
        assert!(w.len() >= input.len() * n_out && b.len() >= full && out.len() >= full);
        live.gather(input);
        let mut blk = 0;
        while blk < full {
            let (o, bias) = (&mut out[blk..full], &b[blk..full]);
            // SAFETY: SIMD is set only inside `forward_avx2` (AVX2 and FMA). Every listed
            // input is below input.len(), so its row of n_out weights lies in `w` (checked
            // above), and `o` and `bias` hold the blocks asked for.
            blk += unsafe {
                match (full - blk) / LANES {
                    1 => live_blocks_avx2::<1>(live, w, n_out, blk, bias, o, relu),
                    // Four as two and two, as `next_blocks` does.
                    2 | 4 => live_blocks_avx2::<2>(live, w, n_out, blk, bias, o, relu),
                    _ => live_blocks_avx2::<3>(live, w, n_out, blk, bias, o, relu),
                }
            };
        }
        return full;
    }
    let _ = (input, w, n_out, full, b, out, relu, live);
    0
}

/// `B` blocks of a dense layer's outputs from `blk`, over its non-zero inputs `live`, into
/// `out[..B · LANES]` (biases from `bias`), as [`fma_finish`] over all inputs gives them:
/// input `i` into partial sum `i % PARTS` in increasing order, then `finish`. Returns the
/// outputs done.
///
/// # Safety
/// Inlined only into code compiled for AVX2 and FMA; every listed index `i` has its row
/// `w[i · stride + blk ..][..B · LANES]`, and `bias` and `out` hold `B · LANES` values.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn live_blocks_avx2<const B: usize>(
    live: &LiveInputs,
    w: &[f32],
    stride: usize,
    blk: usize,
    bias: &[f32],
    out: &mut [f32],
    relu: bool,
) -> usize {
    use std::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_max_ps, _mm256_set1_ps,
        _mm256_setzero_ps, _mm256_storeu_ps,
    };
    debug_assert!(bias.len() >= B * LANES && out.len() >= B * LANES);
    // SAFETY: the caller's contract.
    unsafe {
        let zero = _mm256_setzero_ps();
        let mut a = [[zero; PARTS]; B];
        let w = w.as_ptr().add(blk);
        for (vals, rows) in live.vals.iter().zip(&live.rows) {
            // One step: a term of each partial sum, named at compile time.
            let term = |a: &mut [[__m256; PARTS]; B], q: usize| {
                let v = _mm256_set1_ps(vals[q]);
                let row = w.add(rows[q] as usize * stride);
                for (b, ab) in a.iter_mut().enumerate() {
                    ab[q] = _mm256_fmadd_ps(v, _mm256_loadu_ps(row.add(b * LANES)), ab[q]);
                }
            };
            term(&mut a, 0);
            term(&mut a, 1);
            term(&mut a, 2);
            term(&mut a, 3);
        }
        for (b, &[p0, p1, p2, p3]) in a.iter().enumerate() {
            let sum = _mm256_add_ps(_mm256_add_ps(p0, p1), _mm256_add_ps(p2, p3));
            let mut v = _mm256_add_ps(_mm256_loadu_ps(bias.as_ptr().add(b * LANES)), sum);
            if relu {
                // max(v, 0) gives 0 for NaN and for −0, as `finish` does.
                v = _mm256_max_ps(v, zero);
            }
            _mm256_storeu_ps(out.as_mut_ptr().add(b * LANES), v);
        }
    }
    B * LANES
}

/// The backward pass of one sample against its normalised `goal`, adding the parameter
/// gradients of half the squared error into `grad`.
fn backward(
    shape: &NetShape,
    lay: &Layout,
    p: &[f32],
    goal: &[f32],
    s: &mut NetScratch,
    grad: &mut [f32],
) {
    // Output: d(½‖y − goal‖²)/dy.
    let n_out = shape.outputs;
    let g5 = &mut s.grad[5];
    g5.clear();
    g5.extend(s.act[5].iter().zip(goal).map(|(y, t)| y - t));
    // Output layer.
    dense_backward(
        &s.act[4],
        &s.grad[5].clone(),
        &mut s.grad[4],
        &p[lay.out.0..lay.out.1],
        grad,
        lay.out,
        shape.hidden,
        n_out,
    );
    relu_backward(&s.act[4], &mut s.grad[4]);
    let g4 = s.grad[4].clone();
    dense_backward(
        &s.act[3],
        &g4,
        &mut s.grad[3],
        &p[lay.dense.0..lay.dense.1],
        grad,
        lay.dense,
        shape.flat(),
        shape.hidden,
    );
    for (l, (&(k, si, so, ci, co), &(w0, b0))) in
        shape.convs().iter().zip(&lay.conv).enumerate().rev()
    {
        relu_backward(&s.act[l + 1], &mut s.grad[l + 1]);
        let g_out = s.grad[l + 1].clone();
        let (input, g_in) = (&s.act[l], &mut s.grad[l]);
        conv_backward(
            input,
            &g_out,
            g_in,
            &p[w0..b0],
            grad,
            (w0, b0),
            k,
            si,
            so,
            ci,
            co,
            l > 0,
        );
    }
}

fn relu_backward(act: &[f32], g: &mut [f32]) {
    for (gv, &a) in g.iter_mut().zip(act) {
        if a <= 0.0 {
            *gv = 0.0;
        }
    }
}

/// Gradients of a dense layer: parameters into `grad` at `(w0, b0)`, input into `g_in`.
#[allow(clippy::too_many_arguments)]
fn dense_backward(
    input: &[f32],
    g_out: &[f32],
    g_in: &mut Vec<f32>,
    w: &[f32],
    grad: &mut [f32],
    (w0, b0): (usize, usize),
    n_in: usize,
    n_out: usize,
) {
    for (gb, &g) in grad[b0..b0 + n_out].iter_mut().zip(g_out) {
        *gb += g;
    }
    g_in.clear();
    g_in.resize(n_in, 0.0);
    for i in 0..n_in {
        let row = &w[i * n_out..(i + 1) * n_out];
        let gw = &mut grad[w0 + i * n_out..w0 + (i + 1) * n_out];
        let v = input[i];
        let mut acc = 0f32;
        for ((gwj, &wj), &g) in gw.iter_mut().zip(row).zip(g_out) {
            *gwj += v * g;
            acc += wj * g;
        }
        g_in[i] = acc;
    }
}

/// Gradients of a convolution (stride 2, padding 1): parameters into `grad`, and the input
/// gradient into `g_in` when `need_input`.
#[allow(clippy::too_many_arguments)]
fn conv_backward(
    input: &[f32],
    g_out: &[f32],
    g_in: &mut Vec<f32>,
    w: &[f32],
    grad: &mut [f32],
    (w0, b0): (usize, usize),
    k: usize,
    si: usize,
    so: usize,
    ci: usize,
    co: usize,
    need_input: bool,
) {
    g_in.clear();
    g_in.resize(si * si * ci, 0.0);
    for oy in 0..so {
        for ox in 0..so {
            let go = &g_out[(oy * so + ox) * co..(oy * so + ox + 1) * co];
            if go.iter().all(|&g| g == 0.0) {
                continue;
            }
            for (gb, &g) in grad[b0..b0 + co].iter_mut().zip(go) {
                *gb += g;
            }
            for ky in 0..k {
                let iy = (2 * oy + ky) as isize - 1;
                if iy < 0 || iy as usize >= si {
                    continue;
                }
                for kx in 0..k {
                    let ix = (2 * ox + kx) as isize - 1;
                    if ix < 0 || ix as usize >= si {
                        continue;
                    }
                    let at = (iy as usize * si + ix as usize) * ci;
                    let wk = (ky * k + kx) * ci * co;
                    for c in 0..ci {
                        let v = input[at + c];
                        let row = &w[wk + c * co..wk + (c + 1) * co];
                        let gw = &mut grad[w0 + wk + c * co..w0 + wk + (c + 1) * co];
                        let mut acc = 0f32;
                        for ((gwj, &wj), &g) in gw.iter_mut().zip(row).zip(go) {
                            *gwj += v * g;
                            acc += wj * g;
                        }
                        if need_input {
                            g_in[at + c] += acc;
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_values::sparse_values;

    fn tiny() -> NetShape {
        NetShape {
            input: 16,
            channels: [8, 8, 8],
            hidden: 8,
            outputs: 2,
            shading: false,
        }
    }

    /// A disc of radius `r` around `(cx, cy)` in a `side`×`side` mask.
    fn disc(side: usize, (cx, cy): (f32, f32), r: f32) -> Vec<u8> {
        (0..side * side)
            .map(|i| {
                let (x, y) = ((i % side) as f32 + 0.5 - cx, (i / side) as f32 + 0.5 - cy);
                u8::from(x * x + y * y <= r * r)
            })
            .collect()
    }

    /// A disc of radius `r` in the middle of the mask.
    fn blob(side: usize, r: f32) -> Vec<u8> {
        let h = side as f32 / 2.0;
        disc(side, (h, h), r)
    }

    #[test]
    fn augmentation_scales_about_its_centre() {
        let side = 64;
        // A disc of radius 4 around (32, 48): the centre a palm-centred config names.
        let disc = disc(side, (32.0, 48.0), 4.0);
        let centroid = |m: &[u8]| {
            let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
            for (i, &v) in m.iter().enumerate() {
                if v != 0 {
                    sx += (i % side) as f32 + 0.5;
                    sy += (i / side) as f32 + 0.5;
                    n += 1.0;
                }
            }
            (sx / n, sy / n)
        };
        let config = |centre: [f32; 2]| NetConfig {
            shift: 0.0,
            turn_deg: 30.0,
            scale: 0.3,
            boundary_noise: 0.0,
            centre,
            ..NetConfig::default()
        };
        let (palm, middle) = (config([0.5, 0.75]), config([0.5, 0.5]));
        let mut out = Vec::new();
        let mut moved = 0.0f32;
        for seed in 0..20 {
            augment(&disc, side, &palm, seed, &mut out);
            let (x, y) = centroid(&out);
            assert!((x - 32.0).abs() < 0.6 && (y - 48.0).abs() < 0.6, "{x} {y}");
            augment(&disc, side, &middle, seed, &mut out);
            let (x, y) = centroid(&out);
            moved = moved.max((x - 32.0).hypot(y - 48.0));
        }
        // About the image's middle the same turns and zooms carry the disc away.
        assert!(moved > 2.0, "{moved}");
        let mut bad = palm.clone();
        bad.centre = [0.5, f32::NAN];
        assert!(Net::fit(&disc, &[0.0; 22], &bad).is_err());
    }

    #[test]
    fn stretch_lengthens_along_the_axis_only_and_half_the_time() {
        let side = 64;
        // A disc of radius 8 around the palm-centred point (32, 40).
        let disc = disc(side, (32.0, 40.0), 8.0);
        // Extent across (x) and along (y) the axis.
        let extent = |m: &[u8]| {
            let (mut xs, mut ys) = (vec![], vec![]);
            for (i, &v) in m.iter().enumerate() {
                if v != 0 {
                    xs.push(i % side);
                    ys.push(i / side);
                }
            }
            let span = |v: &[usize]| (v.iter().max().unwrap() - v.iter().min().unwrap() + 1) as f32;
            (span(&xs), span(&ys))
        };
        let plain = NetConfig {
            shift: 0.0,
            turn_deg: 0.0,
            scale: 0.0,
            boundary_noise: 0.0,
            centre: [0.5, 40.0 / 64.0],
            ..NetConfig::default()
        };
        let stretched = NetConfig {
            stretch: 0.4,
            ..plain.clone()
        };
        let (mut out, mut kept, mut longest) = (Vec::new(), 0, 0.0f32);
        for seed in 0..200 {
            augment(&disc, side, &stretched, seed, &mut out);
            let (w, h) = extent(&out);
            assert_eq!(w, 16.0, "the width is kept (seed {seed})");
            assert!((16.0..=16.0 * 1.4 + 1.0).contains(&h), "{h} (seed {seed})");
            kept += usize::from(h == 16.0);
            longest = longest.max(h);
        }
        // Half the draws keep the proportions; the rest reach towards 1.4.
        assert!((70..=130).contains(&kept), "{kept} of 200 unstretched");
        assert!(longest >= 21.0, "{longest}");
        // Without a stretch nothing changes, and no draw is spent: the shift that follows
        // it in the stream is the one a config without the field makes.
        let shifted = NetConfig {
            shift: 2.0,
            ..plain.clone()
        };
        let mut a = Vec::new();
        for seed in 0..20 {
            augment(&disc, side, &shifted, seed, &mut a);
            augment(
                &disc,
                side,
                &NetConfig {
                    stretch: 0.0,
                    ..shifted.clone()
                },
                seed,
                &mut out,
            );
            assert_eq!(a, out);
        }
        // Out of range: refused.
        for bad in [-0.1, 1.5, f32::NAN] {
            let config = NetConfig {
                stretch: bad,
                ..plain.clone()
            };
            // A valid sample of the default shape, so the stretch is what is refused.
            let sample = vec![0u8; config.shape.input * config.shape.input];
            let err = Net::fit(&sample, &[0.0; 22], &config).unwrap_err();
            assert!(err.to_string().contains("stretch"), "{bad}: {err}");
        }
        // A recipe without it writes the JSON it wrote before the field existed.
        let json = serde_json::to_string(&NetConfig::default()).unwrap();
        assert!(!json.contains("stretch"), "{json}");
        let back: NetConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(back, NetConfig::default());
    }

    /// The loss on one sample for the parameter vector `p`.
    fn loss(shape: &NetShape, p: &[f32], mask: &[u8], goal: &[f32]) -> f64 {
        let mut s = NetScratch::default();
        forward(shape, p, mask, &mut s);
        s.act[5]
            .iter()
            .zip(goal)
            .map(|(y, t)| 0.5 * f64::from(y - t).powi(2))
            .sum()
    }

    #[test]
    fn gradients_match_finite_differences() {
        for shading in [false, true] {
            gradients_match_finite_differences_for(shading);
        }
    }

    fn gradients_match_finite_differences_for(shading: bool) {
        let shape = NetShape { shading, ..tiny() };
        let lay = layout(&shape);
        assert_eq!(lay.total, shape.parameters());
        let p = init_params(&shape, &lay, 3);
        let mask = if shading {
            lit_blob(16, 5.0, false)
        } else {
            blob(16, 5.0)
        };
        let goal = [0.7f32, -0.3];
        let mut s = NetScratch::default();
        forward(&shape, &p, &mask, &mut s);
        let mut grad = vec![0f32; lay.total];
        backward(&shape, &lay, &p, &goal, &mut s, &mut grad);
        // ReLU kinks make a few finite differences straddle a corner, so a small share of
        // parameters may disagree; the rest must match closely.
        let (mut checked, mut off) = (0, Vec::new());
        for i in (0..lay.total).step_by(5) {
            let h = 3e-3f32;
            let (mut up, mut down) = (p.clone(), p.clone());
            up[i] += h;
            down[i] -= h;
            let fd = (loss(&shape, &up, &mask, &goal) - loss(&shape, &down, &mask, &goal))
                / (2.0 * f64::from(h));
            let g = f64::from(grad[i]);
            if (fd - g).abs() > 1e-3 + 0.03 * g.abs().max(fd.abs()) {
                off.push((i, g, fd));
            }
            checked += 1;
        }
        assert!(
            off.len() * 20 <= checked,
            "{} of {checked} disagree: {off:?}",
            off.len()
        );
        assert!(checked > 20);
    }

    #[test]
    fn it_learns_a_size_and_the_bits_do_not_depend_on_the_threads() {
        // Discs of radius 2..7 px; the target is the radius.
        let shape = NetShape {
            outputs: 1,
            ..tiny()
        };
        let radii: Vec<f32> = (0..48).map(|i| 2.0 + (i % 12) as f32 * 0.45).collect();
        let masks: Vec<u8> = radii.iter().flat_map(|&r| blob(16, r)).collect();
        let config = NetConfig {
            shape,
            epochs: 60,
            batch: 16,
            learning_rate: 1e-2,
            shift: 0.0,
            turn_deg: 0.0,
            scale: 0.0,
            boundary_noise: 0.0,
            seed: 5,
            centre: [0.5, 0.5],
            stretch: 0.0,
        };
        let fit = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| Net::fit(&masks, &radii, &config).unwrap())
        };
        let net = fit(1);
        assert_eq!(net.to_bytes(), fit(3).to_bytes());
        let mut s = NetScratch::default();
        let mut err = 0f32;
        for (i, &r) in radii.iter().enumerate() {
            let mut out = [0f32];
            net.predict(&masks[i * 256..(i + 1) * 256], &mut out, &mut s)
                .unwrap();
            err += (out[0] - r).abs();
        }
        let mae = err / radii.len() as f32;
        // Predicting the mean would err by about 1.4 px.
        assert!(mae < 0.6, "mean error {mae} px");
        // The file image round-trips and damage is refused.
        let bytes = net.to_bytes();
        assert_eq!(Net::from_bytes(&bytes).unwrap(), net);
        assert!(Net::from_bytes(&bytes[..bytes.len() - 4]).is_err());
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert!(Net::from_bytes(&bad).is_err());
        let mut nan = bytes.clone();
        let at = nan.len() - 4;
        nan[at..].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(Net::from_bytes(&nan).is_err());
        let mut out = [0f32; 2];
        assert!(net.predict(&masks[..256], &mut out, &mut s).is_err());
    }

    /// A disc of radius `r` lit from the left (shading 60 at its left edge to 200 at its
    /// right), or flat when `flat`.
    fn lit_blob(side: usize, r: f32, flat: bool) -> Vec<u8> {
        let h = side as f32 / 2.0;
        (0..side * side)
            .map(|i| {
                let (x, y) = ((i % side) as f32 + 0.5 - h, (i / side) as f32 + 0.5 - h);
                if x * x + y * y > r * r {
                    0
                } else if flat {
                    128
                } else {
                    (130.0 + 70.0 * x / r) as u8
                }
            })
            .collect()
    }

    #[test]
    fn a_network_of_the_shading_learns_what_the_mask_does_not_show() {
        // Same discs, lit from the left or not at all: the target is the light, which
        // the mask alone cannot tell.
        let images: Vec<u8> = (0..48)
            .flat_map(|i| lit_blob(16, 5.0, i % 2 == 0))
            .collect();
        let targets: Vec<f32> = (0..48)
            .map(|i| if i % 2 == 0 { 0.0 } else { 10.0 })
            .collect();
        let config = |shading| NetConfig {
            shape: NetShape {
                outputs: 1,
                shading,
                ..tiny()
            },
            epochs: 40,
            batch: 16,
            learning_rate: 1e-2,
            shift: 0.0,
            turn_deg: 0.0,
            scale: 0.0,
            boundary_noise: 0.1,
            seed: 5,
            centre: [0.5, 0.5],
            stretch: 0.0,
        };
        let mae = |net: &Net| {
            let mut s = NetScratch::default();
            let mut err = 0f32;
            for (i, &t) in targets.iter().enumerate() {
                let mut out = [0f32];
                net.predict(&images[i * 256..(i + 1) * 256], &mut out, &mut s)
                    .unwrap();
                err += (out[0] - t).abs();
            }
            err / targets.len() as f32
        };
        let fit = |shading: bool, threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| Net::fit(&images, &targets, &config(shading)).unwrap())
        };
        let (shaded, blind) = (fit(true, 1), fit(false, 1));
        assert_eq!(shaded.to_bytes(), fit(true, 2).to_bytes());
        assert_eq!(shaded.shape().input_channels(), 2);
        // The mask alone can only answer the mean (error 5).
        assert!(
            mae(&shaded) < 1.5 && mae(&blind) > 4.0,
            "{} {}",
            mae(&shaded),
            mae(&blind)
        );
        // Its file says it reads the shading, and round-trips.
        let bytes = shaded.to_bytes();
        assert_eq!(&bytes[..8], NET_MAGIC_SHADING);
        assert_eq!(Net::from_bytes(&bytes).unwrap(), shaded);
        assert_eq!(&blind.to_bytes()[..8], NET_MAGIC);
        // A damaged channel count is refused.
        let mut bad = bytes.clone();
        bad[8 + 24] = 3;
        assert!(Net::from_bytes(&bad).is_err());
    }

    #[test]
    fn augmentation_keeps_shading_on_the_hand_and_varies_it_only_for_shading_networks() {
        let img = lit_blob(32, 9.0, false);
        let config = |shading| NetConfig {
            shape: NetShape {
                input: 32,
                shading,
                ..tiny()
            },
            shift: 0.0,
            turn_deg: 0.0,
            scale: 0.0,
            boundary_noise: 0.0,
            ..NetConfig::default()
        };
        let mut out = Vec::new();
        // Without turns or noise a mask network's copy is the image itself.
        augment(&img, 32, &config(false), 7, &mut out);
        assert_eq!(out, img);
        // A shading network's copy has the same hand, its values jittered but kept on it.
        let mut changed = 0;
        for seed in 0..10 {
            augment(&img, 32, &config(true), seed, &mut out);
            for (&a, &b) in out.iter().zip(&img) {
                assert_eq!(a != 0, b != 0);
                changed += usize::from(a != b);
            }
        }
        assert!(changed > 1000, "{changed}");
    }

    /// The reference `fma_finish` is tested against: adds `Σ_j src[j] · rows[j][blk..]`
    /// (one block of LANES) into `acc`, term `j` into partial sum `j % PARTS`, fused, one
    /// output and one block at a time, as the layers once did.
    fn fma_run(
        acc: &mut [[f32; LANES]; PARTS],
        src: &[f32],
        rows: &[f32],
        stride: usize,
        blk: usize,
    ) {
        for (j, &v) in src.iter().enumerate() {
            let row = &rows[j * stride + blk..j * stride + blk + LANES];
            for (x, &w) in acc[j % PARTS].iter_mut().zip(row) {
                *x = v.mul_add(w, *x);
            }
        }
    }

    /// `fma_finish` with `P` outputs and `B` blocks against `fma_run` called per output,
    /// block and segment on kept accumulators, then `finish`, on both paths.
    fn check_runs<const P: usize, const B: usize>(seed: u64, run: usize, segs: usize) {
        let seg_stride = run + 3;
        let stride = B * LANES + 5;
        let val = |i: u64| (copycat_base::splitmix64(seed ^ i) >> 40) as f32 / 8e6 - 1.0;
        let src_len = (segs - 1) * seg_stride + run;
        let srcs: Vec<Vec<f32>> = (0..P)
            .map(|p| (0..src_len).map(|i| val((p * 1000 + i) as u64)).collect())
            .collect();
        let rows: Vec<f32> = (0..segs * run * stride + 8)
            .map(|i| val(1 << 30 | i as u64))
            .collect();
        let bias: Vec<f32> = (0..B * LANES).map(|i| val(1 << 31 | i as u64)).collect();
        let (blk, terms) = (
            2,
            Terms {
                run,
                segs,
                seg_stride,
            },
        );
        let src: [&[f32]; P] = std::array::from_fn(|p| &srcs[p][..]);
        for relu in [false, true] {
            let mut want = vec![0f32; P * B * LANES];
            for (p, o) in want.chunks_exact_mut(B * LANES).enumerate() {
                for b in 0..B {
                    let mut a = [[0f32; LANES]; PARTS];
                    for g in 0..segs {
                        let s = &srcs[p][g * seg_stride..][..run];
                        fma_run(
                            &mut a,
                            s,
                            &rows[g * run * stride..],
                            stride,
                            blk + b * LANES,
                        );
                    }
                    finish(&a, &bias[b * LANES..], &mut o[b * LANES..], relu);
                }
            }
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            let mut got = vec![0f32; P * B * LANES];
            let mut o = got.chunks_exact_mut(B * LANES);
            let outs = std::array::from_fn(|_| o.next().unwrap());
            fma_finish::<false, P, B>(src, terms, &rows, stride, blk, &bias, outs, relu);
            assert_eq!(bits(&got), bits(&want));
            #[cfg(target_arch = "x86_64")]
            if copycat_base::CpuFeatures::get().avx2_fma() {
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn simd<const P: usize, const B: usize>(
                    src: [&[f32]; P],
                    terms: Terms,
                    rows: &[f32],
                    stride: usize,
                    blk: usize,
                    bias: &[f32],
                    out: [&mut [f32]; P],
                    relu: bool,
                ) {
                    fma_finish::<true, P, B>(src, terms, rows, stride, blk, bias, out, relu);
                }
                let mut fast = vec![0f32; P * B * LANES];
                let mut o = fast.chunks_exact_mut(B * LANES);
                let outs = std::array::from_fn(|_| o.next().unwrap());
                // SAFETY: the CPU has AVX2 and FMA (checked just above).
                unsafe { simd::<P, B>(src, terms, &rows, stride, blk, &bias, outs, relu) };
                assert_eq!(bits(&fast), bits(&want));
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// The layers' many-output, many-block runs give the one-block runs' bits.
        #[test]
        fn many_outputs_and_blocks_add_what_one_at_a_time_adds(
            seed in 0u64..1 << 40,
            run in 1usize..50,
            segs in 1usize..5,
        ) {
            check_runs::<1, 1>(seed, run, segs);
            check_runs::<3, 1>(seed, run, segs);
            check_runs::<1, 2>(seed, run, segs);
            check_runs::<1, 3>(seed, run, segs);
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// The lists hold each residue's non-zero inputs in order, then zeros only.
        #[test]
        fn live_inputs_list_the_non_zero_inputs_by_residue(seed in 0u64..1 << 40, n in 0usize..90) {
            let input = sparse_values(seed, n, 4);
            let mut live = LiveInputs::default();
            live.gather(&input);
            for q in 0..PARTS {
                let want: Vec<(u32, u32)> = (q..n)
                    .step_by(PARTS)
                    .filter(|&i| input[i] != 0.0)
                    .map(|i| (i as u32, input[i].to_bits()))
                    .collect();
                let got: Vec<(u32, f32)> =
                    live.rows.iter().zip(&live.vals).map(|(r, v)| (r[q], v[q])).collect();
                let (kept, pad) = got.split_at(want.len());
                let kept: Vec<(u32, u32)> = kept.iter().map(|&(r, v)| (r, v.to_bits())).collect();
                proptest::prop_assert_eq!(kept, want);
                proptest::prop_assert!(pad.iter().all(|&(r, v)| v == 0.0 && (r as usize) < n.max(1)));
            }
            let longest = (0..PARTS)
                .map(|q| (q..n).step_by(PARTS).filter(|&i| input[i] != 0.0).count())
                .max()
                .unwrap_or(0);
            proptest::prop_assert_eq!(live.vals.len(), longest);
        }

        /// A dense layer over its non-zero inputs (AVX2) gives the pass over all of them
        /// (portable), bit for bit, with inputs mostly ±0.
        #[test]
        fn the_dense_layer_over_its_non_zero_inputs_is_the_whole_sum(
            seed in 0u64..1 << 40,
            n_in in 1usize..100,
            n_out in 1usize..45,
            relu: bool,
        ) {
            let input = sparse_values(seed, n_in, 4);
            let val = |i: u64| (copycat_base::splitmix64(!seed ^ i) >> 40) as f32 / 8e6 - 1.0;
            let w: Vec<f32> = (0..n_in * n_out).map(|i| val(i as u64)).collect();
            let b: Vec<f32> = (0..n_out).map(|i| val(1 << 32 | i as u64)).collect();
            let mut live = LiveInputs::default();
            let mut want = Vec::new();
            dense_forward::<false>(&input, &mut want, &w, &b, n_in, n_out, relu, &mut live);
            #[cfg(target_arch = "x86_64")]
            if copycat_base::CpuFeatures::get().avx2_fma() {
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn simd(
                    input: &[f32],
                    out: &mut Vec<f32>,
                    w: &[f32],
                    b: &[f32],
                    n_in: usize,
                    n_out: usize,
                    relu: bool,
                    live: &mut LiveInputs,
                ) {
                    dense_forward::<true>(input, out, w, b, n_in, n_out, relu, live);
                }
                let mut got = Vec::new();
                // SAFETY: the CPU has AVX2 and FMA (checked just above).
                unsafe { simd(&input, &mut got, &w, &b, n_in, n_out, relu, &mut live) };
                let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                proptest::prop_assert_eq!(bits(&got), bits(&want));
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// The AVX2 pass gives the portable pass's bits, on any weights and any image.
        #[test]
        fn the_simd_pass_is_the_portable_pass(
            seed in 0u64..1 << 40,
            hidden in 1usize..40,
            outputs in 1usize..30,
            c in 1usize..4,
            shading: bool,
        ) {
            let shape = NetShape { input: 32, channels: [8 * c, 8, 16], hidden, outputs, shading };
            let lay = layout(&shape);
            let p: Vec<f32> = (0..lay.total)
                .map(|i| (copycat_base::splitmix64(seed ^ i as u64) >> 40) as f32 / 8e6 - 1.0)
                .collect();
            // Half background, the rest any shading.
            let mask: Vec<u8> = (0..32 * 32)
                .map(|i| {
                    let r = copycat_base::splitmix64(!seed ^ i as u64);
                    if r & 1 == 0 { 0 } else { (r >> 8) as u8 }
                })
                .collect();
            let mut a = NetScratch::default();
            let mut b = NetScratch::default();
            forward(&shape, &p, &mask, &mut a);
            forward_body::<false>(&shape, &p, &mask, &mut b);
            for (x, y) in a.act.iter().zip(&b.act) {
                let bits = |v: &Vec<f32>| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                proptest::prop_assert_eq!(bits(x), bits(y));
            }
        }
    }
}
