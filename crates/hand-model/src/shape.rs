//! Individual hand shapes: the paper's "individual differences".

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::joint::Joint;
use crate::limits::JointLimits;

/// Digits in anatomical order (thumb first); the index into per-digit arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Digit {
    /// The thumb (three segments: metacarpal, proximal, distal).
    Thumb = 0,
    /// The index finger.
    Index,
    /// The middle finger.
    Middle,
    /// The ring finger.
    Ring,
    /// The little finger.
    Little,
}

impl Digit {
    /// All digits, thumb first.
    pub const ALL: [Digit; 5] = [
        Digit::Thumb,
        Digit::Index,
        Digit::Middle,
        Digit::Ring,
        Digit::Little,
    ];
    /// The four fingers (not the thumb).
    pub const FINGERS: [Digit; 4] = [Digit::Index, Digit::Middle, Digit::Ring, Digit::Little];
    /// Position in per-digit arrays.
    pub const fn index(self) -> usize {
        self as usize
    }
    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Digit::Thumb => "thumb",
            Digit::Index => "index",
            Digit::Middle => "middle",
            Digit::Ring => "ring",
            Digit::Little => "little",
        }
    }
}

/// Segment lengths and breadth of one digit, millimetres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DigitShape {
    /// Metacarpal length (finger: carpus to MCP; thumb: CMC to MCP).
    pub metacarpal: f32,
    /// Proximal phalanx length.
    pub proximal: f32,
    /// Middle phalanx length (0 for the thumb, which has none).
    pub middle: f32,
    /// Distal phalanx length, to the fingertip.
    pub distal: f32,
    /// Breadth at the PIP joint (thumb: at the IP joint); distal parts are narrower.
    pub breadth: f32,
}

/// One individual's hand: bone lengths, widths, movable range and the shape of the palm.
///
/// [`HandShape::default`] is the reference hand (hand length 189 mm, breadth 85 mm, segment
/// fractions of Buchholz et al. 1992); [`HandShape::sample`] draws an individual from the
/// distribution of `docs/hand-model.md` §5.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandShape {
    /// Hand length HL (wrist crease to middle fingertip), mm.
    pub hand_length: f32,
    /// Hand breadth HB across the MCP row, mm.
    pub hand_breadth: f32,
    /// Per digit (thumb, index, middle, ring, little).
    pub digits: [DigitShape; 5],
    /// Palm thickness (dorsal to palmar), mm.
    pub palm_thickness: f32,
    /// Scale of maximum flexion of every finger and thumb joint (movable range).
    pub flex_scale: f32,
    /// Largest MCP hyperextension, degrees (positive number; the limit is its negative).
    pub hyperextension: f32,
    /// Thumb CMC offset from its reference position, mm: radial (x) and palmar (z).
    pub thumb_base_offset: [f32; 2],
    /// Scale of the thenar eminence (thumb-side palm bulk).
    pub thenar_scale: f32,
    /// Scale `k` of the arc of the MCP row (axial offsets of the knuckles from the middle's).
    pub mcp_arc: f32,
    /// Palmar offsets of the index, middle, ring and little MCP heads (transverse arch), mm.
    pub arch_offsets: [f32; 4],
}

/// Segment fractions of HL (metacarpal, proximal, middle, distal), Buchholz et al. 1992.
const SEGMENT_FRACTIONS: [[f32; 4]; 5] = [
    [0.251, 0.196, 0.0, 0.158],
    [0.374, 0.265, 0.143, 0.097],
    [0.373, 0.277, 0.170, 0.108],
    [0.336, 0.259, 0.165, 0.107],
    [0.295, 0.206, 0.117, 0.093],
];
/// Breadths at the PIP (thumb IP) joint for HB = 85 mm.
const BREADTHS: [f32; 5] = [21.0, 20.0, 20.0, 19.0, 16.0];
/// Reference hand length and breadth, mm.
pub const DEFAULT_HAND_LENGTH: f32 = 189.0;
/// Reference hand breadth, mm.
pub const DEFAULT_HAND_BREADTH: f32 = 85.0;
/// Reference transverse arch: index and little MCP heads sit slightly palmar of the middle's.
const DEFAULT_ARCH: [f32; 4] = [1.5, 0.0, 1.0, 3.0];

/// Why a hand shape is unusable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("hand shape: `{field}` = {value} is not a {expect}")]
pub struct ShapeError {
    /// The offending field.
    pub field: &'static str,
    /// Its value.
    pub value: f32,
    /// What was expected.
    pub expect: &'static str,
}

impl Default for HandShape {
    fn default() -> Self {
        HandShape::with_size(DEFAULT_HAND_LENGTH, DEFAULT_HAND_BREADTH)
    }
}

impl HandShape {
    /// The reference proportions scaled to a hand length and breadth (mm).
    pub fn with_size(hand_length: f32, hand_breadth: f32) -> HandShape {
        let bs = hand_breadth / DEFAULT_HAND_BREADTH;
        let mut digits = [DigitShape {
            metacarpal: 0.0,
            proximal: 0.0,
            middle: 0.0,
            distal: 0.0,
            breadth: 0.0,
        }; 5];
        for (d, out) in digits.iter_mut().enumerate() {
            let f = SEGMENT_FRACTIONS[d];
            *out = DigitShape {
                metacarpal: f[0] * hand_length,
                proximal: f[1] * hand_length,
                middle: f[2] * hand_length,
                distal: f[3] * hand_length,
                breadth: BREADTHS[d] * bs,
            };
        }
        HandShape {
            hand_length,
            hand_breadth,
            digits,
            palm_thickness: 30.0 * bs,
            flex_scale: 1.0,
            hyperextension: 45.0,
            thumb_base_offset: [0.0, 0.0],
            thenar_scale: 1.0,
            mcp_arc: 1.0,
            arch_offsets: DEFAULT_ARCH,
        }
    }

    /// A deterministic individual for `(seed, index)`: the same pair always gives the same hand.
    ///
    /// HL ~ N(189, 10) mm (clamped to ±3σ), breadth ∝ HL with ±4 %, each segment ±4 %,
    /// breadths ±5 %, flexion scale U(0.85, 1.05), hyperextension U(0°, 30°), thumb base
    /// ±3 mm radial / ±5 mm palmar, thenar ±15 %, MCP-row arc k ∈ U(0.5, 1.5), arch ±3 mm.
    pub fn sample(seed: u64, index: u64) -> HandShape {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index);
        let hl = DEFAULT_HAND_LENGTH + 10.0 * gaussian(&mut rng).clamp(-3.0, 3.0);
        let hb = DEFAULT_HAND_BREADTH * hl / DEFAULT_HAND_LENGTH * uniform(&mut rng, 0.96, 1.04);
        let mut s = HandShape::with_size(hl, hb);
        for d in s.digits.iter_mut() {
            d.metacarpal *= uniform(&mut rng, 0.96, 1.04);
            d.proximal *= uniform(&mut rng, 0.96, 1.04);
            d.middle *= uniform(&mut rng, 0.96, 1.04);
            d.distal *= uniform(&mut rng, 0.96, 1.04);
            d.breadth *= uniform(&mut rng, 0.95, 1.05);
        }
        s.flex_scale = uniform(&mut rng, 0.85, 1.05);
        s.hyperextension = uniform(&mut rng, 0.0, 30.0);
        s.thumb_base_offset = [uniform(&mut rng, -3.0, 3.0), uniform(&mut rng, -5.0, 5.0)];
        s.thenar_scale = uniform(&mut rng, 0.85, 1.15);
        s.mcp_arc = uniform(&mut rng, 0.5, 1.5);
        for (a, base) in s.arch_offsets.iter_mut().zip(DEFAULT_ARCH) {
            *a = base + uniform(&mut rng, -3.0, 3.0);
        }
        s
    }

    /// Checks every field is finite and in a physically meaningful range.
    pub fn validate(&self) -> Result<(), ShapeError> {
        let positive = |field: &'static str, value: f32| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ShapeError {
                    field,
                    value,
                    expect: "finite positive number",
                })
            }
        };
        let finite = |field: &'static str, value: f32| {
            if value.is_finite() {
                Ok(())
            } else {
                Err(ShapeError {
                    field,
                    value,
                    expect: "finite number",
                })
            }
        };
        positive("hand_length", self.hand_length)?;
        positive("hand_breadth", self.hand_breadth)?;
        for d in &self.digits {
            positive("digits.metacarpal", d.metacarpal)?;
            positive("digits.proximal", d.proximal)?;
            finite("digits.middle", d.middle)?;
            positive("digits.distal", d.distal)?;
            positive("digits.breadth", d.breadth)?;
        }
        positive("palm_thickness", self.palm_thickness)?;
        positive("flex_scale", self.flex_scale)?;
        finite("hyperextension", self.hyperextension)?;
        finite("thumb_base_offset", self.thumb_base_offset[0])?;
        finite("thumb_base_offset", self.thumb_base_offset[1])?;
        positive("thenar_scale", self.thenar_scale)?;
        finite("mcp_arc", self.mcp_arc)?;
        for a in self.arch_offsets {
            finite("arch_offsets", a)?;
        }
        Ok(())
    }

    /// This individual's ranges of motion: the default limits with maximum flexion of the
    /// finger and thumb joints scaled by `flex_scale` and MCP hyperextension limited to
    /// `hyperextension`. Abductions, arch and wrist keep the population range.
    pub fn limits(&self) -> JointLimits {
        let mut l = JointLimits::default();
        let flexing = [
            Joint::ThumbMcp,
            Joint::ThumbIp,
            Joint::IndexMcp,
            Joint::IndexPip,
            Joint::IndexDip,
            Joint::MiddleMcp,
            Joint::MiddlePip,
            Joint::MiddleDip,
            Joint::RingMcp,
            Joint::RingPip,
            Joint::RingDip,
            Joint::LittleMcp,
            Joint::LittlePip,
            Joint::LittleDip,
        ];
        for j in flexing {
            l.max[j.index()] *= self.flex_scale;
        }
        for j in [
            Joint::IndexMcp,
            Joint::MiddleMcp,
            Joint::RingMcp,
            Joint::LittleMcp,
        ] {
            l.min[j.index()] = -self.hyperextension.max(0.0);
        }
        l
    }

    /// One digit's shape.
    pub fn digit(&self, d: Digit) -> &DigitShape {
        &self.digits[d.index()]
    }
}

/// Uniform in `[lo, hi)`.
fn uniform(rng: &mut ChaCha8Rng, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * rng.random::<f32>()
}

/// Standard normal by Box–Muller with `libm`, so every platform draws the same hands.
fn gaussian(rng: &mut ChaCha8Rng) -> f32 {
    // 1 - u lies in (0, 1]: the logarithm is finite.
    let u1 = 1.0 - rng.random::<f32>();
    let u2 = rng.random::<f32>();
    libm::sqrtf(-2.0 * libm::logf(u1)) * libm::cosf(2.0 * std::f32::consts::PI * u2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_matches_reference_fractions() {
        let s = HandShape::default();
        assert!((s.digit(Digit::Middle).proximal - 0.277 * 189.0).abs() < 1e-3);
        assert!((s.digit(Digit::Thumb).metacarpal - 0.251 * 189.0).abs() < 1e-3);
        assert_eq!(s.digit(Digit::Thumb).middle, 0.0);
        assert!(s.validate().is_ok());
        assert_eq!(s.limits(), JointLimits::default());
    }

    #[test]
    fn samples_are_deterministic_and_varied() {
        let a = HandShape::sample(7, 3);
        assert_eq!(a, HandShape::sample(7, 3));
        assert_ne!(a, HandShape::sample(7, 4));
        assert_ne!(a, HandShape::sample(8, 3));
        let n = 400;
        let mut sum = 0.0;
        let mut sq = 0.0;
        for i in 0..n {
            let s = HandShape::sample(1, i);
            assert!(s.validate().is_ok());
            assert!((0.85..=1.05).contains(&s.flex_scale));
            assert!((0.0..=30.0).contains(&s.hyperextension));
            assert!((0.5..=1.5).contains(&s.mcp_arc));
            assert!((159.0..=219.0).contains(&s.hand_length));
            sum += s.hand_length;
            sq += s.hand_length * s.hand_length;
        }
        let mean = sum / n as f32;
        let sd = (sq / n as f32 - mean * mean).sqrt();
        assert!((mean - 189.0).abs() < 2.0, "mean {mean}");
        assert!((sd - 10.0).abs() < 2.0, "sd {sd}");
    }

    #[test]
    fn individual_limits_scale_flexion_only() {
        let s = HandShape {
            flex_scale: 0.9,
            hyperextension: 10.0,
            ..HandShape::default()
        };
        let l = s.limits();
        assert_eq!(l.range(Joint::IndexPip), (0.0, 99.0));
        assert_eq!(l.range(Joint::RingMcp), (-10.0, 81.0));
        assert_eq!(l.range(Joint::MiddleIndexAbduction), (-10.0, 25.0));
        assert_eq!(l.range(Joint::WristPitch), (-70.0, 75.0));
    }

    #[test]
    fn validate_names_the_field() {
        let s = HandShape {
            palm_thickness: f32::NAN,
            ..HandShape::default()
        };
        let e = s.validate().unwrap_err();
        assert_eq!(e.field, "palm_thickness");
    }
}
