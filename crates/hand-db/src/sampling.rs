//! Which pose and individual every database entry gets: a pure function of (seed, index), so
//! the database is the same whatever the thread count or chunk size.

use hand_model::{HandPose, HandShape, JOINT_COUNT, KeyPosture};
use hand_render::Appearance;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::DbError;

/// Domain tags: the database's seeds never coincide with the held-out evaluation's (the
/// camera crate uses other tags with the same mixing function).
const TAG_ENTRY: u64 = 0x4442_454e_5452_5900; // "DBENTRY"
const TAG_INDIVIDUAL: u64 = 0x4442_494e_4449_5600; // "DBINDIV"
const TAG_LOOK: u64 = 0x4442_4c4f_4f4b_0000; // "DBLOOK"
const TAG_PHOTO: u64 = 0x4442_5048_4f54_4f00; // "DBPHOTO"

pub use hand_model::mix_seed;

/// How poses are drawn from the key postures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sampling {
    /// Number of distinct individuals (hand shapes); entry `i` belongs to `i % individuals`.
    pub individuals: usize,
    /// Largest number of key postures blended into one entry: 2 is the paper's linear
    /// interpolation between two postures; 3 (the default) also fills the triangles between
    /// them, which lowers the oracle floor from 4.1° to 2.9° RMS (docs/accuracy.md).
    pub max_blend: usize,
    /// Fraction of entries that blend `max_blend` postures (when it is 3); the rest blend 2.
    pub triple_fraction: f32,
    /// Per-joint jitter (degrees, uniform in ±this) added before clamping to the limits.
    pub jitter_deg: f32,
    /// Fraction of entries rendered with a camera-like look (`Appearance::sample`: skin
    /// tone, light direction and intensity, background, sensor noise) instead of the
    /// paper's plain CG look. The contour's internal edges follow shading, so a database
    /// that has seen varied light matches camera frames better (docs/accuracy.md). Files
    /// written before this field existed used the plain look: it defaults to 0 there.
    #[serde(default)]
    pub varied_look: f32,
    /// Whether varied-look entries also take the look's image-plane shift, scale and
    /// in-plane rotation (which the position correction mostly undoes).
    #[serde(default)]
    pub varied_geometry: bool,
    /// Fraction of entries rendered as a small colour photograph
    /// (`Appearance::photo_like` in `RenderConfig::photo`: a 100×100 frame, the hand 61–97
    /// px tall, skin tones from pale to dark, bright, mid-grey and dark backgrounds, soft
    /// shadows, vignetting, blur, sleeves, the hand turned and tilted), before the
    /// `varied_look` draw; the rest as before. Files written before this field existed
    /// had none: it defaults to 0 there.
    #[serde(default)]
    pub photo_look: f32,
    /// Share of the photo-like entries whose view is turned beyond ±30° about the forearm
    /// (`Appearance::photo_like_turned`: 30–80° either way, up to nearly side-on). The
    /// default database has none (0); the network's training images have
    /// [`NET_WIDE_TURNS`]. Files written before this field existed had none: it defaults
    /// to 0 there.
    #[serde(default)]
    pub wide_turns: f32,
}

/// [`Sampling::wide_turns`] of the network's training images (`cargo xtask learn`): the
/// network, trained with augmentation, learns what a turned hand looks like, while the
/// nearest-neighbour search over HLAC features finds more look-alikes the more views the
/// database spreads its entries over (docs/real-photos.md, "What each step bought").
pub const NET_WIDE_TURNS: f32 = 0.4;

impl Default for Sampling {
    fn default() -> Self {
        Self {
            individuals: 32,
            max_blend: 3,
            triple_fraction: 0.5,
            jitter_deg: 0.0,
            varied_look: 1.0,
            varied_geometry: false,
            photo_look: 0.5,
            wide_turns: 0.0,
        }
    }
}

/// Most individuals a database may draw: each one's hand shape is made before the entries,
/// and entry ids of individuals are 32-bit.
pub const MAX_INDIVIDUALS: usize = 1 << 20;

/// Largest per-joint jitter, degrees: wider than any joint's range, so a larger value only
/// pins more entries to the limits (and a huge one would overflow the random draw).
pub const MAX_JITTER_DEG: f32 = 360.0;

impl Sampling {
    /// Checks the ranges against the number of key postures.
    pub fn validate(&self, postures: usize) -> Result<(), DbError> {
        let bad = |m: String| Err(DbError::Config(m));
        if self.individuals == 0 {
            return bad("individuals must be at least 1".into());
        }
        if self.individuals > MAX_INDIVIDUALS {
            return bad(format!(
                "individuals must be at most {MAX_INDIVIDUALS}, not {}",
                self.individuals
            ));
        }
        if !(2..=3).contains(&self.max_blend) {
            return bad(format!("max_blend must be 2 or 3, not {}", self.max_blend));
        }
        if postures < self.max_blend {
            return bad(format!(
                "{} key postures cannot make blends of {}",
                postures, self.max_blend
            ));
        }
        if !(0.0..=1.0).contains(&self.triple_fraction) {
            return bad("triple_fraction must lie in [0, 1]".into());
        }
        if !(0.0..=MAX_JITTER_DEG).contains(&self.jitter_deg) {
            return bad(format!(
                "jitter_deg must lie in [0, {MAX_JITTER_DEG}], not {}",
                self.jitter_deg
            ));
        }
        if !(0.0..=1.0).contains(&self.varied_look) {
            return bad("varied_look must lie in [0, 1]".into());
        }
        if !(0.0..=1.0).contains(&self.photo_look) {
            return bad("photo_look must lie in [0, 1]".into());
        }
        if !(0.0..=1.0).contains(&self.wide_turns) {
            return bad("wide_turns must lie in [0, 1]".into());
        }
        Ok(())
    }
}

/// The individual (index and shape) of a database built from `seed`.
pub fn individual_shape(seed: u64, individual: u32) -> HandShape {
    HandShape::sample(mix_seed(seed, TAG_INDIVIDUAL, 0), individual as u64)
}

/// How an entry is rendered: its look, and whether in the small photograph's framing
/// (`RenderConfig::photo`) instead of the camera's (`RenderConfig::default`).
#[derive(Clone, Debug, PartialEq)]
pub struct EntryLook {
    /// The look.
    pub look: Appearance,
    /// Rendered in `RenderConfig::photo`.
    pub photo: bool,
}

/// Renders database entries: the camera's framing and the small photograph's, each as its
/// look asks.
#[derive(Debug)]
pub struct EntryRenderer {
    camera: hand_render::Renderer,
    photo: hand_render::Renderer,
}

impl Default for EntryRenderer {
    fn default() -> Self {
        Self {
            camera: hand_render::Renderer::new(hand_render::RenderConfig::default()),
            photo: hand_render::Renderer::new(hand_render::RenderConfig::photo()),
        }
    }
}

impl EntryRenderer {
    /// Renders `pose` of `shape` in `look` into `frame`, and returns the view the database's
    /// pipeline reads: colour for a colour look (segmented in colour, as a colour camera's
    /// frames are), grey for a grey one.
    pub fn render<'f>(
        &self,
        pose: &HandPose,
        shape: &HandShape,
        look: &EntryLook,
        frame: &'f mut hand_render::Frame,
    ) -> Result<hlac::FrameView<'f>, DbError> {
        let renderer = if look.photo {
            &self.photo
        } else {
            &self.camera
        };
        renderer.render_into(pose, shape, &look.look, frame);
        let (w, h) = (frame.width, frame.height);
        Ok(if look.look.is_neutral() {
            hlac::FrameView::Grey(hlac::GrayView::new(&frame.grey, w, h)?)
        } else {
            hlac::FrameView::Rgb(hlac::RgbView::new(&frame.rgb, w, h)?)
        })
    }
}

/// The look entry `index` of a database built from `seed` is rendered with: a small colour
/// photograph (for a `photo_look` fraction of entries), or the plain database look, or (for
/// a `varied_look` fraction of the rest) a camera-like one.
pub fn entry_look(seed: u64, index: u64, sampling: &Sampling) -> EntryLook {
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, TAG_LOOK, index));
    // Drawn only when the fraction is set, so databases without photos keep their looks.
    if sampling.photo_look > 0.0 && rng.random::<f32>() < sampling.photo_look {
        return EntryLook {
            look: Appearance::photo_like_turned(
                mix_seed(seed, TAG_PHOTO, 0),
                index,
                sampling.wide_turns,
            ),
            photo: true,
        };
    }
    let plain = EntryLook {
        look: Appearance::database(),
        photo: false,
    };
    if rng.random::<f32>() >= sampling.varied_look {
        return plain;
    }
    let look = Appearance::sample(mix_seed(seed, TAG_LOOK, u64::MAX), index);
    let look = if sampling.varied_geometry {
        look
    } else {
        Appearance {
            shift: plain.look.shift,
            scale: plain.look.scale,
            rotation_deg: plain.look.rotation_deg,
            ..look
        }
    };
    EntryLook { look, photo: false }
}

/// The pose and individual of entry `index` of a database built from `seed`.
pub fn entry_pose(
    seed: u64,
    index: u64,
    sampling: &Sampling,
    postures: &[KeyPosture],
    shape_of: impl FnOnce(u32) -> HandShape,
) -> Result<(HandPose, u32, HandShape), DbError> {
    let individual = (index % sampling.individuals as u64) as u32;
    let shape = shape_of(individual);
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, TAG_ENTRY, index));
    let n = if sampling.max_blend == 3 && rng.random::<f32>() < sampling.triple_fraction {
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
    let mut angles = [0f32; JOINT_COUNT];
    if n == 2 {
        // The paper: linear interpolation between two keys in an arbitrary proportion.
        let t: f32 = rng.random();
        let pose = postures[picks[0]].pose.lerp(&postures[picks[1]].pose, t);
        angles = *pose.angles();
    } else {
        // Uniform over the triangle (barycentric coordinates from sorted uniforms).
        let (mut u, mut v): (f32, f32) = (rng.random(), rng.random());
        if u > v {
            std::mem::swap(&mut u, &mut v);
        }
        let w = [u, v - u, 1.0 - v];
        for (wi, p) in w.iter().zip(picks) {
            for (a, b) in angles.iter_mut().zip(postures[p].pose.angles()) {
                *a += wi * b;
            }
        }
    }
    if sampling.jitter_deg > 0.0 {
        let j = sampling.jitter_deg;
        for a in angles.iter_mut() {
            *a += rng.random_range(-j..=j);
        }
    }
    let pose = HandPose::from_degrees(angles).map_err(|e| DbError::Pose {
        index,
        message: e.to_string(),
    })?;
    Ok((shape.limits().clamp(&pose), individual, shape))
}
