//! How a rendered frame looks: skin and background colours, light and the hand's soft shadow
//! on the background, the camera's vignetting, blur and sensor noise, a sleeve over the
//! forearm, and the image-plane transform of a camera that is not exactly where the database
//! camera was.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::compose::luma_f32;

/// Appearance of one rendered frame.
///
/// Shading is Lambertian: a hand pixel's channel `c` is
/// `skin · skin_tint[c] · light_intensity · (ambient + (1 − ambient)·max(0, n·l))` levels,
/// where `n` is the surface normal and `l` the unit light direction (a sleeve replaces
/// `skin · skin_tint` by its colour); the background is the flat colour
/// `background · background_tint`, darkened where the hand's soft shadow falls on it. Then
/// vignetting, a Gaussian blur and sensor noise of `noise_sigma`, and the grey image is the
/// BT.601 luma of the colour one. Tints are colours of luma 1 (`[1, 1, 1]` is neutral), so
/// `skin` and `background` stay the grey levels they always were.
///
/// [`Appearance::database`] and [`Appearance::sample`] are neutral grey looks without shadow,
/// vignetting, blur or sleeve; [`Appearance::photo_like`] draws every option.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Appearance {
    /// Skin albedo: grey level (luma) of a surface facing a unit light (0–255).
    pub skin: f32,
    /// Share of light that reaches every surface regardless of its normal (0–1). It keeps
    /// silhouettes brighter than the background while grazing surfaces darken.
    pub ambient: f32,
    /// Direction toward the light in the world frame (+Z toward the camera); need not be unit.
    pub light_dir: [f32; 3],
    /// Light intensity multiplier.
    pub light_intensity: f32,
    /// Background grey level (luma, 0–255).
    pub background: f32,
    /// Standard deviation of the sensor noise in the grey image, levels (0 = none).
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
    /// Skin colour relative to its grey level: RGB multipliers of luma 1 (neutral: 1, 1, 1).
    /// See [`Appearance::skin_rgb`] and [`Appearance::set_skin_rgb`].
    #[serde(default = "neutral")]
    pub skin_tint: [f32; 3],
    /// Background colour relative to its grey level, as `skin_tint`.
    #[serde(default = "neutral")]
    pub background_tint: [f32; 3],
    /// Darkening of the background inside the hand's cast shadow (0 = no shadow, 1 = black).
    #[serde(default)]
    pub shadow: f32,
    /// Distance from the hand to the background plane behind it, mm: the shadow lies offset
    /// from the hand by this distance along the light direction.
    #[serde(default = "default_shadow_distance")]
    pub shadow_distance_mm: f32,
    /// Standard deviation of the shadow's penumbra on the background plane, mm.
    #[serde(default = "default_shadow_blur")]
    pub shadow_blur_mm: f32,
    /// Vignetting: relative brightness lost at the image corners (0 = none, 0.3 = corners at
    /// 70 %), falling off with the square of the distance from the centre.
    #[serde(default)]
    pub vignette: f32,
    /// Standard deviation of a Gaussian blur of the final image, output pixels (0 = sharp).
    #[serde(default)]
    pub blur_sigma: f32,
    /// Colour noise: besides the grey noise of `noise_sigma` shared by the three channels,
    /// each channel gets an independent deviate of about `noise_chroma · noise_sigma` whose
    /// luma is zero (the grey image's noise stays `noise_sigma`). 0 = grey noise only.
    #[serde(default)]
    pub noise_chroma: f32,
    /// A sleeve over the forearm, if any.
    #[serde(default)]
    pub sleeve: Option<Sleeve>,
    /// Wrapped diffuse light, 0–1: the Lambert term becomes `max(0, (n·l + wrap)/(1 + wrap))`,
    /// so light reaches a little past the terminator, as it does in skin (light scattered
    /// under the surface) and under the broad lights of a room. 0 = plain Lambert.
    #[serde(default)]
    pub wrap: f32,
    /// The hand and forearm turned about the forearm's long axis (the Y axis through the
    /// wrist centre), degrees: positive brings the thumb side toward the camera (a right
    /// hand's supination seen from the palm side), as people rarely hold the palm square on.
    #[serde(default)]
    pub turn_deg: f32,
    /// The hand and forearm tilted about the X axis through the wrist centre, degrees:
    /// positive leans the fingers toward the camera.
    #[serde(default)]
    pub tilt_deg: f32,
}

/// A sleeve: the forearm is cloth-coloured from `start_mm` beyond the wrist crease on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sleeve {
    /// Distance from the wrist centre along the forearm where the sleeve begins, mm
    /// (0 = right at the wrist).
    pub start_mm: f32,
    /// The cloth's colour: RGB levels of a surface facing a unit light (0–255).
    pub rgb: [f32; 3],
}

fn neutral() -> [f32; 3] {
    [1.0; 3]
}
fn default_shadow_distance() -> f32 {
    150.0
}
fn default_shadow_blur() -> f32 {
    8.0
}

/// Reference skin colours from lightest to darkest as CIELAB (D65) colours of skin
/// reflectance: the span of measured skin colour across the skin-typology (ITA) classes,
/// from very light (L* 74, ITA ≈ 60°) through intermediate and tan to dark (L* 34,
/// ITA ≈ −50°), with redness a* 9–13 and yellowness b* 13–20. [`skin_tone`] interpolates
/// between them and converts to sRGB.
pub const SKIN_TONES_LAB: [[f32; 3]; 6] = [
    [74.0, 9.0, 14.0],
    [66.0, 11.0, 16.0],
    [58.0, 12.0, 18.0],
    [51.0, 13.0, 20.0],
    [43.0, 13.0, 19.0],
    [34.0, 11.0, 14.0],
];

/// A skin colour at `t` ∈ [0, 1] along [`SKIN_TONES_LAB`], from the lightest (0) to the
/// darkest (1), linearly interpolated in CIELAB and converted to 8-bit sRGB levels of a
/// surface facing a unit light (a perfect white reflector would be 255); `t` is clamped.
pub fn skin_tone(t: f32) -> [f32; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (SKIN_TONES_LAB.len() - 1) as f32;
    let i = (x as usize).min(SKIN_TONES_LAB.len() - 2);
    let f = x - i as f32;
    let (a, b) = (SKIN_TONES_LAB[i], SKIN_TONES_LAB[i + 1]);
    lab_to_srgb([
        a[0] + (b[0] - a[0]) * f,
        a[1] + (b[1] - a[1]) * f,
        a[2] + (b[2] - a[2]) * f,
    ])
}

/// CIELAB (D65 white) to 8-bit sRGB levels, through `libm` so every platform agrees.
pub fn lab_to_srgb(lab: [f32; 3]) -> [f32; 3] {
    let fy = (lab[0] + 16.0) / 116.0;
    let fx = fy + lab[1] / 500.0;
    let fz = fy - lab[2] / 200.0;
    let finv = |f: f32| {
        if f > 6.0 / 29.0 {
            f * f * f
        } else {
            3.0 * (6.0f32 / 29.0).powi(2) * (f - 4.0 / 29.0)
        }
    };
    let (x, y, z) = (0.950_47 * finv(fx), finv(fy), 1.088_83 * finv(fz));
    let lin = [
        3.240_6 * x - 1.537_2 * y - 0.498_6 * z,
        -0.968_9 * x + 1.875_8 * y + 0.041_5 * z,
        0.055_7 * x - 0.204_0 * y + 1.057_0 * z,
    ];
    lin.map(|c| {
        let c = c.clamp(0.0, 1.0);
        let e = if c <= 0.003_130_8 {
            12.92 * c
        } else {
            1.055 * libm::powf(c, 1.0 / 2.4) - 0.055
        };
        255.0 * e
    })
}

/// Which plain background a photo-like look stands in front of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum BackgroundKind {
    /// Paper or a white wall: luma 185–240.
    Bright,
    /// A mid-grey wall, table or cloth: luma 90–150.
    Mid,
    /// A dark cloth or an unlit room: luma 12–55.
    Dark,
}

impl BackgroundKind {
    /// The luma range of this kind of background.
    pub fn luma_range(self) -> (f32, f32) {
        match self {
            BackgroundKind::Bright => (185.0, 240.0),
            BackgroundKind::Mid => (90.0, 150.0),
            BackgroundKind::Dark => (12.0, 55.0),
        }
    }

    /// A slightly tinted plain background of this kind: luma uniform in its range, each
    /// channel within ±4 % (warm paper, cool walls), as RGB levels.
    pub fn sample(self, rng: &mut impl Rng) -> [f32; 3] {
        let (lo, hi) = self.luma_range();
        let level = lo + (hi - lo) * rng.random::<f32>();
        let mut tint = [0.0f32; 3];
        for t in tint.iter_mut() {
            *t = 1.0 + 0.08 * (rng.random::<f32>() - 0.5);
        }
        let l = luma_f32(tint);
        tint.map(|t| (level * t / l).min(255.0))
    }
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
            skin_tint: neutral(),
            background_tint: neutral(),
            shadow: 0.0,
            shadow_distance_mm: default_shadow_distance(),
            shadow_blur_mm: default_shadow_blur(),
            vignette: 0.0,
            blur_sigma: 0.0,
            noise_chroma: 0.0,
            sleeve: None,
            turn_deg: 0.0,
            tilt_deg: 0.0,
            wrap: 0.0,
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
            ..Appearance::database()
        }
    }

    /// A look like a small camera's photograph of a hand held up in front of a plain
    /// background, deterministic for `(seed, index)`. Every option is drawn:
    ///
    /// - skin: a tone uniform along [`skin_tone`] (pale to dark measured skin colours), each
    ///   channel varied ±4 %;
    /// - background: bright (paper, white wall) with probability 0.55, mid-grey 0.25, dark
    ///   0.2 ([`BackgroundKind`]), slightly tinted;
    /// - light: within ≈ 30° of the view axis, more often from above; intensity (exposure)
    ///   0.85–1.15, ambient 0.35–0.6, wrap 0.2–0.6 (softer terminators, as skin shows);
    /// - shadow: darkening 0.05–0.3 on a plane 30–200 mm behind the hand, penumbra σ
    ///   6–20 mm;
    /// - vignetting 0–0.35 (none in a third of the looks), blur σ 0.25–0.7 px (lens and
    ///   the camera's own downscaling), noise σ 0.3–2 levels with colour noise 0.2–0.8 (a
    ///   small image is a downscaled sensor image: little noise is left);
    /// - sleeve: none in 35 % of the looks (a bare forearm leaving the frame); otherwise from
    ///   0–15 mm (at the wrist, a quarter of the sleeves) or 15–130 mm beyond the wrist, in a
    ///   random cloth colour (any hue, saturation ≤ 0.7, value 20–235);
    /// - framing for [`RenderConfig::photo`](crate::RenderConfig::photo): scale 0.85–1.35
    ///   (a hand of 61–97 px in its 100×100 frame), shift ±8 px across and −4…+10 px down
    ///   (so 0–40 mm of forearm shows below the wrist), rotation ±15°, not mirrored (use
    ///   [`Appearance::mirrored`]);
    /// - view: the hand turned ±30° about the forearm and tilted ±12°.
    ///
    /// Nothing guarantees contrast: a dark hand before a dark cloth is drawn as often as
    /// real life shows one.
    pub fn photo_like(seed: u64, index: u64) -> Appearance {
        Self::photo_like_turned(seed, index, 0.0)
    }

    /// [`Appearance::photo_like`], with a `wide` share (in [0, 1], clamped) of the views
    /// turned beyond ±30° about the forearm: 30–[`WIDE_TURN_DEG`]° either way, up to nearly
    /// side-on, as people turn a hand they show to a camera. The rest keep the ±30° draw
    /// (`wide` 0 gives [`Appearance::photo_like`] exactly). A turned hand's palm looks
    /// narrower, so its fingers look longer against the palm radius that sets the working
    /// image's scale.
    pub fn photo_like_turned(seed: u64, index: u64, wide: f32) -> Appearance {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7068_6f74_6f6c_696b);
        rng.set_stream(index);
        let mut u = |lo: f32, hi: f32| lo + (hi - lo) * rng.random::<f32>();
        let tone = skin_tone(u(0.0, 1.0));
        let skin_rgb = [
            tone[0] * u(0.96, 1.04),
            tone[1] * u(0.96, 1.04),
            tone[2] * u(0.96, 1.04),
        ];
        let kind = match u(0.0, 1.0) {
            k if k < 0.55 => BackgroundKind::Bright,
            k if k < 0.8 => BackgroundKind::Mid,
            _ => BackgroundKind::Dark,
        };
        let ambient = u(0.35, 0.6);
        let light_dir = [u(-0.4, 0.4), u(-0.2, 0.5), 1.0];
        let light_intensity = u(0.85, 1.15);
        let shadow = u(0.05, 0.3);
        let shadow_distance_mm = u(30.0, 200.0);
        let shadow_blur_mm = u(6.0, 20.0);
        let vignette = if u(0.0, 1.0) < 1.0 / 3.0 {
            0.0
        } else {
            u(0.0, 0.35)
        };
        let blur_sigma = u(0.25, 0.7);
        let noise_sigma = u(0.3, 2.0);
        let noise_chroma = u(0.2, 0.8);
        let sleeve = match u(0.0, 1.0) {
            k if k < 0.35 => None,
            k => {
                let start_mm = if k < 0.35 + 0.65 * 0.25 {
                    u(0.0, 15.0)
                } else {
                    u(15.0, 130.0)
                };
                let (hue, sat, val) = (u(0.0, 6.0), u(0.0, 0.7), u(20.0, 235.0));
                Some(Sleeve {
                    start_mm,
                    rgb: hsv(hue, sat, val),
                })
            }
        };
        let scale = u(0.85, 1.35);
        let shift = [u(-8.0, 8.0), u(-4.0, 10.0)];
        let rotation_deg = u(-15.0, 15.0);
        let mut rng2 = ChaCha8Rng::seed_from_u64(seed ^ 0x6267_5f63_6f6c_6f72);
        rng2.set_stream(index);
        let background_rgb = kind.sample(&mut rng2);
        let noise_seed = rng2.random::<u64>();
        let turn_deg = photo_turn_deg(rng2.random::<f32>(), wide);
        let tilt_deg = -12.0 + 24.0 * rng2.random::<f32>();
        let wrap = 0.2 + 0.4 * rng2.random::<f32>();
        let mut look = Appearance {
            ambient,
            light_dir,
            light_intensity,
            noise_sigma,
            shift,
            scale,
            rotation_deg,
            mirror: false,
            noise_seed,
            shadow,
            shadow_distance_mm,
            shadow_blur_mm,
            vignette,
            blur_sigma,
            noise_chroma,
            sleeve,
            turn_deg,
            tilt_deg,
            wrap,
            ..Appearance::database()
        };
        look.set_skin_rgb(skin_rgb);
        look.set_background_rgb(background_rgb);
        look
    }

    /// The skin's colour: RGB levels of a surface facing a unit light (`skin · skin_tint`).
    pub fn skin_rgb(&self) -> [f32; 3] {
        self.skin_tint.map(|t| t * self.skin)
    }

    /// Sets the skin's colour (RGB levels): `skin` becomes its luma, `skin_tint` the rest.
    pub fn set_skin_rgb(&mut self, rgb: [f32; 3]) {
        (self.skin, self.skin_tint) = split_colour(rgb);
    }

    /// The background's colour: RGB levels (`background · background_tint`).
    pub fn background_rgb(&self) -> [f32; 3] {
        self.background_tint.map(|t| t * self.background)
    }

    /// Sets the background's colour (RGB levels), as [`Appearance::set_skin_rgb`].
    pub fn set_background_rgb(&mut self, rgb: [f32; 3]) {
        (self.background, self.background_tint) = split_colour(rgb);
    }

    /// True when every colour of the look is a neutral grey (skin, background, sleeve) and
    /// its noise has no colour: the three channels of the frame are then equal.
    pub fn is_neutral(&self) -> bool {
        let grey = |c: [f32; 3]| c[0] == c[1] && c[1] == c[2];
        self.skin_tint == neutral()
            && self.background_tint == neutral()
            && self.sleeve.is_none_or(|s| grey(s.rgb))
            && (self.noise_chroma.is_nan() || self.noise_chroma <= 0.0)
    }

    /// True when the look has no image-space effect (shadow, vignetting, blur): the renderer
    /// then writes the traced colours straight to the frame.
    pub fn is_plain(&self) -> bool {
        !(self.shadow > 0.0 || self.vignette > 0.0 || self.blur_sigma > 0.0)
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

/// Photo-like views are turned up to this about the forearm (uniformly in ±this), except
/// the wide share of [`Appearance::photo_like_turned`].
pub const NEAR_TURN_DEG: f32 = 30.0;
/// The widest turn of a photo-like view: nearly side-on, the fingers still apart.
pub const WIDE_TURN_DEG: f32 = 80.0;

/// The turn about the forearm of a photo-like view, from one uniform draw `u` in [0, 1):
/// a `wide` share turned [`NEAR_TURN_DEG`]–[`WIDE_TURN_DEG`] either way, the rest within
/// ±[`NEAR_TURN_DEG`] (for `wide` 0 the very expression of the original ±30° draw, so
/// renders and their hashes stay as they were).
pub fn photo_turn_deg(u: f32, wide: f32) -> f32 {
    let near = 1.0 - wide.clamp(0.0, 1.0);
    if u < near || near >= 1.0 {
        -NEAR_TURN_DEG + 2.0 * NEAR_TURN_DEG * (u / near)
    } else {
        // The rest of the draw, spread over [0, 2): its half gives the side, its fraction
        // the size.
        let v = 2.0 * (u - near) / (1.0 - near);
        let side = if v < 1.0 { -1.0 } else { 1.0 };
        side * (NEAR_TURN_DEG + (WIDE_TURN_DEG - NEAR_TURN_DEG) * v.fract())
    }
}

/// A colour as its luma and a tint of luma 1; black (or a NaN) is neutral at level 0.
fn split_colour(rgb: [f32; 3]) -> (f32, [f32; 3]) {
    let l = luma_f32(rgb);
    if l > 0.0 {
        (l, rgb.map(|c| c / l))
    } else {
        (0.0, neutral())
    }
}

/// HSV (hue in sextants 0–6, saturation 0–1, value in levels) to RGB levels.
fn hsv(h: f32, s: f32, v: f32) -> [f32; 3] {
    let i = (h as usize).min(5);
    let f = h - i as f32;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    match i {
        0 => [v, t, p],
        1 => [q, v, p],
        2 => [p, v, t],
        3 => [p, q, v],
        4 => [t, p, v],
        _ => [v, p, q],
    }
}
