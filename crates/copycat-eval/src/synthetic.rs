//! Held-out synthetic sequences: unseen individuals, smooth trajectories off the database's
//! interpolation lines, camera-like appearance, with the truth for every frame.

use hand_model::{HandPose, HandShape, JOINT_COUNT, KeyPosture};
use hand_render::{Appearance, Frame, RenderConfig, Renderer};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use camera::{CameraError, FrameSource, PixelFormat};

/// Domain tags mixed into every seed, so held-out individuals and appearances can never be the
/// ones a database built from the same user seed uses (the database uses other tags).
const TAG_INDIVIDUAL: u64 = 0x4845_4c44_4f55_5449; // "HELDOUTI"
const TAG_APPEARANCE: u64 = 0x4845_4c44_4f55_5441; // "HELDOUTA"
const TAG_TRAJECTORY: u64 = 0x4845_4c44_4f55_5454; // "HELDOUTT"

pub use hand_model::mix_seed;

/// How the held-out sequences are drawn. The defaults are what the accuracy figures quote.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SyntheticConfig {
    /// Master seed of the evaluation.
    pub seed: u64,
    /// Total number of frames.
    pub frames: usize,
    /// Frames per sequence; every sequence has its own (unseen) individual and appearance.
    pub sequence_len: usize,
    /// Shortest and longest eased transition between two targets, in frames.
    pub transition_frames: (usize, usize),
    /// Shortest and longest hold at a target, in frames.
    pub hold_frames: (usize, usize),
    /// Probability that a move to the next target is a fast jump (one frame) instead of eased.
    pub jump_probability: f32,
    /// Per-joint offset range (degrees, uniform in ±this) added to each target blend.
    pub joint_offset_deg: f32,
    /// Largest number of key postures blended into one target (2 or 3).
    pub max_blend: usize,
    /// Camera-like appearance perturbations: skin, light, background and sensor noise from
    /// `Appearance::sample`, shift/scale/rotation from the ranges below. Off: the database look.
    pub perturb_appearance: bool,
    /// Largest shift of the hand in the image, pixels (uniform in ±this, per axis).
    pub max_shift_px: f32,
    /// Largest relative change of scale (uniform in 1 ± this).
    pub max_scale_change: f32,
    /// Largest in-plane rotation, degrees (uniform in ±this).
    pub max_rotation_deg: f32,
}

impl Default for SyntheticConfig {
    fn default() -> Self {
        Self {
            seed: 2026,
            frames: 2000,
            sequence_len: 250,
            transition_frames: (15, 45),
            hold_frames: (0, 20),
            jump_probability: 0.08,
            joint_offset_deg: 3.0,
            max_blend: 3,
            perturb_appearance: true,
            max_shift_px: 12.0,
            max_scale_change: 0.1,
            max_rotation_deg: 12.0,
        }
    }
}

impl SyntheticConfig {
    fn validate(&self, postures: usize) -> Result<(), CameraError> {
        let bad = |m: &str| Err(CameraError::Config(m.to_string()));
        if postures < 3 {
            return bad("the synthetic source needs at least 3 key postures");
        }
        if self.sequence_len == 0 {
            return bad("sequence_len must be at least 1");
        }
        if self.transition_frames.0 == 0 || self.transition_frames.0 > self.transition_frames.1 {
            return bad("transition_frames must be (min >= 1, max >= min)");
        }
        if self.hold_frames.0 > self.hold_frames.1 {
            return bad("hold_frames must be (min, max >= min)");
        }
        if !(0.0..=1.0).contains(&self.jump_probability) {
            return bad("jump_probability must lie in [0, 1]");
        }
        // Upper bounds beyond any meaningful value, so a draw in ±bound stays finite.
        for (name, v, max) in [
            ("joint_offset_deg", self.joint_offset_deg, 360.0),
            ("max_shift_px", self.max_shift_px, 10_000.0),
            ("max_rotation_deg", self.max_rotation_deg, 360.0),
        ] {
            if !(0.0..=max).contains(&v) {
                return Err(CameraError::Config(format!(
                    "{name} must lie in [0, {max}], not {v}"
                )));
            }
        }
        if !(0.0..0.5).contains(&self.max_scale_change) {
            return Err(CameraError::Config(format!(
                "max_scale_change must lie in [0, 0.5), not {}",
                self.max_scale_change
            )));
        }
        if !(2..=3).contains(&self.max_blend) {
            return bad("max_blend must be 2 or 3");
        }
        Ok(())
    }
}

/// The truth behind one synthetic frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// The 22 joint angles (degrees, CyberGlove order).
    pub angles: [f32; JOINT_COUNT],
    /// Sequence number (also the individual's index in the held-out individual stream).
    pub sequence: usize,
    /// Frame number within its sequence.
    pub frame_in_sequence: usize,
    /// The individual's shape.
    pub shape: HandShape,
    /// The appearance the frame was rendered with.
    pub appearance: Appearance,
    /// True on the first frame after a fast jump (a target reached in one frame).
    pub jump: bool,
}

/// One sequence's pose trajectory, generated ahead (a few hundred poses).
struct Sequence {
    shape: HandShape,
    appearance: Appearance,
    poses: Vec<HandPose>,
    jumps: Vec<bool>,
}

/// The held-out synthetic source: renders each frame with `hand-render`.
pub struct SyntheticSource {
    config: SyntheticConfig,
    postures: Vec<KeyPosture>,
    renderer: Renderer,
    render: Frame,
    produced: usize,
    current: Option<(usize, Sequence)>,
    truth: Option<Truth>,
}

impl SyntheticSource {
    /// A source over `postures` (usually `hand_model::load_postures` of the key-posture file).
    pub fn new(config: SyntheticConfig, postures: Vec<KeyPosture>) -> Result<Self, CameraError> {
        config.validate(postures.len())?;
        let renderer = Renderer::new(RenderConfig::default());
        let render = Frame::new(0, 0);
        Ok(Self {
            config,
            postures,
            renderer,
            render,
            produced: 0,
            current: None,
            truth: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SyntheticConfig {
        &self.config
    }

    /// The truth behind the last frame read.
    pub fn truth(&self) -> Option<&Truth> {
        self.truth.as_ref()
    }

    /// The pose and truth of frame `index` without rendering (same values `next_into` gives).
    pub fn truth_at(&mut self, index: usize) -> Result<Truth, CameraError> {
        let seq = index / self.config.sequence_len;
        let k = index % self.config.sequence_len;
        self.ensure_sequence(seq)?;
        let (_, s) = self
            .current
            .as_ref()
            .ok_or_else(|| CameraError::Synthetic {
                index,
                message: "sequence missing".into(),
            })?;
        Ok(Truth {
            angles: *s.poses[k].angles(),
            sequence: seq,
            frame_in_sequence: k,
            shape: s.shape.clone(),
            appearance: s.appearance.clone(),
            jump: s.jumps[k],
        })
    }

    fn ensure_sequence(&mut self, seq: usize) -> Result<(), CameraError> {
        if self.current.as_ref().is_some_and(|(i, _)| *i == seq) {
            return Ok(());
        }
        let s = generate_sequence(&self.config, &self.postures, seq)?;
        self.current = Some((seq, s));
        Ok(())
    }
}

/// Eased (smoothstep) interpolation parameter.
fn ease(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// A random target: a blend of 2..=max_blend distinct key postures with random weights, plus
/// per-joint offsets, clamped to the individual's joint limits.
fn random_target(
    rng: &mut ChaCha8Rng,
    config: &SyntheticConfig,
    postures: &[KeyPosture],
    shape: &HandShape,
) -> Result<HandPose, String> {
    let n = if config.max_blend == 3 && rng.random::<bool>() {
        3
    } else {
        2
    };
    let mut picks = [0usize; 3];
    let mut chosen = 0;
    while chosen < n {
        let p = rng.random_range(0..postures.len());
        if !picks[..chosen].contains(&p) {
            picks[chosen] = p;
            chosen += 1;
        }
    }
    // Dirichlet(1) weights: normalised exponentials.
    let mut w = [0f32; 3];
    for wi in w.iter_mut().take(n) {
        let u: f32 = rng.random_range(1e-6f32..1.0);
        *wi = -libm::logf(u);
    }
    let total: f32 = w[..n].iter().sum();
    let mut angles = [0f32; JOINT_COUNT];
    for (i, p) in picks[..n].iter().enumerate() {
        for (a, b) in angles.iter_mut().zip(postures[*p].pose.angles()) {
            *a += w[i] / total * b;
        }
    }
    let off = config.joint_offset_deg;
    for a in angles.iter_mut() {
        if off > 0.0 {
            *a += rng.random_range(-off..=off);
        }
    }
    let pose = HandPose::from_degrees(angles).map_err(|e| e.to_string())?;
    Ok(shape.limits().clamp(&pose))
}

fn generate_sequence(
    config: &SyntheticConfig,
    postures: &[KeyPosture],
    seq: usize,
) -> Result<Sequence, CameraError> {
    let err = |message: String| CameraError::Synthetic {
        index: seq * config.sequence_len,
        message,
    };
    let shape = HandShape::sample(mix_seed(config.seed, TAG_INDIVIDUAL, 0), seq as u64);
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(config.seed, TAG_TRAJECTORY, seq as u64));
    let appearance = if config.perturb_appearance {
        let mut a = Appearance::sample(mix_seed(config.seed, TAG_APPEARANCE, 0), seq as u64);
        // The geometric perturbation comes from this source's own ranges (options).
        let mut sym = |m: f32| {
            if m > 0.0 {
                rng.random_range(-m..=m)
            } else {
                0.0
            }
        };
        a.shift = [sym(config.max_shift_px), sym(config.max_shift_px)];
        a.scale = 1.0 + sym(config.max_scale_change);
        a.rotation_deg = sym(config.max_rotation_deg);
        a
    } else {
        Appearance::database()
    };
    let len = config.sequence_len;
    let mut poses = Vec::with_capacity(len);
    let mut jumps = Vec::with_capacity(len);
    let mut from = random_target(&mut rng, config, postures, &shape).map_err(err)?;
    while poses.len() < len {
        // Hold.
        let hold = rng.random_range(config.hold_frames.0..=config.hold_frames.1);
        for _ in 0..hold {
            poses.push(from);
            jumps.push(false);
        }
        let to = random_target(&mut rng, config, postures, &shape).map_err(err)?;
        if rng.random::<f32>() < config.jump_probability {
            poses.push(to);
            jumps.push(true);
        } else {
            let steps = rng.random_range(config.transition_frames.0..=config.transition_frames.1);
            for s in 1..=steps {
                poses.push(from.lerp(&to, ease(s as f32 / steps as f32)));
                jumps.push(false);
            }
        }
        from = to;
    }
    poses.truncate(len);
    jumps.truncate(len);
    Ok(Sequence {
        shape,
        appearance,
        poses,
        jumps,
    })
}

impl FrameSource for SyntheticSource {
    fn next_into(&mut self, frame: &mut camera::Frame) -> Result<bool, CameraError> {
        if self.produced >= self.config.frames {
            return Ok(false);
        }
        let index = self.produced;
        let truth = self.truth_at(index)?;
        let pose = HandPose::from_degrees(truth.angles).map_err(|e| CameraError::Synthetic {
            index,
            message: e.to_string(),
        })?;
        self.renderer
            .render_into(&pose, &truth.shape, &truth.appearance, &mut self.render);
        frame.resize(self.render.width, self.render.height, PixelFormat::Grey);
        frame.data.copy_from_slice(&self.render.grey);
        self.truth = Some(truth);
        self.produced += 1;
        Ok(true)
    }

    fn remaining(&self) -> Option<usize> {
        Some(self.config.frames - self.produced)
    }
}
