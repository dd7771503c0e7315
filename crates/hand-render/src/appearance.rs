//! How a rendered frame looks: skin, light, background, sensor noise and the image-plane
//! transform of a camera that is not exactly where the database camera was.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Appearance of one rendered frame.
///
/// Shading is Lambertian: a hand pixel is
/// `skin · light_intensity · (ambient + (1 − ambient)·max(0, n·l))` grey levels, where `n` is
/// the surface normal and `l` the unit light direction; the background is a flat
/// `background` level; then Gaussian-like sensor noise of `noise_sigma` is added everywhere.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Appearance {
    /// Skin albedo: grey level of a surface facing a unit light (0–255).
    pub skin: f32,
    /// Share of light that reaches every surface regardless of its normal (0–1). It keeps
    /// silhouettes brighter than the background while grazing surfaces darken.
    pub ambient: f32,
    /// Direction toward the light in the world frame (+Z toward the camera); need not be unit.
    pub light_dir: [f32; 3],
    /// Light intensity multiplier.
    pub light_intensity: f32,
    /// Background grey level (0–255).
    pub background: f32,
    /// Standard deviation of the sensor noise, grey levels (0 = none).
    pub noise_sigma: f32,
    /// Image shift in pixels (x right, y down).
    pub shift: [f32; 2],
    /// Image scale about the image centre (1 = the database framing).
    pub scale: f32,
    /// In-plane rotation, degrees, counter-clockwise as seen in the image.
    pub rotation_deg: f32,
    /// Mirror the image left–right: a right hand then looks like a left hand.
    pub mirror: bool,
    /// Seed of the sensor noise.
    pub noise_seed: u64,
}

impl Default for Appearance {
    fn default() -> Self {
        Appearance::database()
    }
}

impl Appearance {
    /// The plain look of the database images: bright skin lit from the camera (slightly
    /// above), a dark uniform background, no noise, no transform.
    pub fn database() -> Appearance {
        Appearance {
            skin: 225.0,
            ambient: 0.5,
            light_dir: [0.0, 0.35, 1.0],
            light_intensity: 1.0,
            background: 30.0,
            noise_sigma: 0.0,
            shift: [0.0, 0.0],
            scale: 1.0,
            rotation_deg: 0.0,
            mirror: false,
            noise_seed: 0,
        }
    }

    /// A camera-like look for `(seed, index)`, deterministic: skin 170–235, ambient
    /// 0.42–0.55, light within about 40° of the view axis at intensity 0.85–1.1, background
    /// 10–40, noise σ 0.5–4, shift ±12 px, scale 0.9–1.1, rotation ±12°, not mirrored.
    ///
    /// The ranges keep the darkest hand pixel (a grazing surface) at least ≈ 25 grey levels
    /// above the background, so a plain threshold still separates hand and background.
    pub fn sample(seed: u64, index: u64) -> Appearance {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6170_7065_6172_616e);
        rng.set_stream(index);
        let mut u = |lo: f32, hi: f32| lo + (hi - lo) * rng.random::<f32>();
        let skin = u(170.0, 235.0);
        let ambient = u(0.42, 0.55);
        let light_dir = [u(-0.8, 0.8), u(-0.5, 0.9), 1.0];
        let light_intensity = u(0.85, 1.1);
        let background = u(10.0, 40.0);
        let noise_sigma = u(0.5, 4.0);
        let shift = [u(-12.0, 12.0), u(-12.0, 12.0)];
        let scale = u(0.9, 1.1);
        let rotation_deg = u(-12.0, 12.0);
        let noise_seed = rng.random::<u64>();
        Appearance {
            skin,
            ambient,
            light_dir,
            light_intensity,
            background,
            noise_sigma,
            shift,
            scale,
            rotation_deg,
            mirror: false,
            noise_seed,
        }
    }

    /// This look mirrored (for a left hand), everything else unchanged.
    pub fn mirrored(mut self) -> Appearance {
        self.mirror = !self.mirror;
        self
    }

    /// The darkest grey level a lit hand pixel can take before noise (a surface the light
    /// grazes), for checking that hand and background stay separable.
    pub fn darkest_skin(&self) -> f32 {
        self.skin * self.light_intensity * self.ambient
    }
}
