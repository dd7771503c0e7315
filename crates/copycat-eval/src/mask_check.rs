//! How well the hand mask holds when the background and the skin change: the sample photos'
//! hands composited onto other plain backgrounds (bright, mid-grey, dark, with a soft
//! shadow or vignetting) in other skin tones, and renders whose true masks are known. Each
//! case reports the intersection over union (IoU) of masks; `cargo run --release -p
//! copycat-eval --example mask_iou` prints the table, and the tests hold it to a floor.

use camera::{Frame, PixelFormat};
use hlac::{FrameView, MaskConfig, Masker, RgbView};

use crate::EvalError;

/// A plain background to composite onto.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Backdrop {
    /// One colour everywhere.
    Plain([u8; 3]),
    /// One colour, darkened toward the corners (a cheap lens).
    Vignetted([u8; 3]),
    /// One colour with a soft shadow: a band darkened by half across the frame's right part.
    Shadowed([u8; 3]),
}

impl Backdrop {
    /// The backgrounds of the check: bright paper, mid-grey, dark, each plain, and bright
    /// paper vignetted and shadowed.
    pub const ALL: [(&'static str, Backdrop); 6] = [
        ("bright", Backdrop::Plain([236, 234, 228])),
        ("mid-grey", Backdrop::Plain([128, 128, 130])),
        ("dark", Backdrop::Plain([28, 27, 30])),
        ("bright, vignetted", Backdrop::Vignetted([236, 234, 228])),
        ("bright, soft shadow", Backdrop::Shadowed([236, 234, 228])),
        ("mid-grey, soft shadow", Backdrop::Shadowed([128, 128, 130])),
    ];

    fn at(&self, x: usize, y: usize, w: usize, h: usize) -> [u8; 3] {
        let (fx, fy) = ((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
        let (c, k) = match *self {
            Backdrop::Plain(c) => (c, 1.0),
            Backdrop::Vignetted(c) => {
                let d2 = (fx - 0.5).powi(2) + (fy - 0.5).powi(2);
                (c, 1.0 - 0.9 * d2)
            }
            Backdrop::Shadowed(c) => {
                // A soft-edged shadow from x = 0.65 w rightward, half as bright.
                let t = ((fx - 0.6) / 0.1).clamp(0.0, 1.0);
                (c, 1.0 - 0.5 * t)
            }
        };
        c.map(|v| (v as f32 * k).round().clamp(0.0, 255.0) as u8)
    }
}

/// A change of skin tone: the hand's pixels mapped before compositing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Skin {
    /// As photographed.
    AsIs,
    /// Darker skin: every channel scaled by this factor (the hue kept).
    Darker(f32),
    /// Paler skin: blended this far toward a pale skin tone.
    Paler(f32),
}

impl Skin {
    /// The tones of the check.
    pub const ALL: [(&'static str, Skin); 3] = [
        ("as photographed", Skin::AsIs),
        ("darker (x0.45)", Skin::Darker(0.45)),
        ("paler", Skin::Paler(0.5)),
    ];

    fn apply(&self, p: [u8; 3]) -> [u8; 3] {
        match *self {
            Skin::AsIs => p,
            Skin::Darker(k) => p.map(|v| (v as f32 * k).round() as u8),
            Skin::Paler(t) => {
                const PALE: [f32; 3] = [246.0, 214.0, 196.0];
                let mut o = [0u8; 3];
                for c in 0..3 {
                    o[c] = (p[c] as f32 * (1.0 - t) + PALE[c] * t).round() as u8;
                }
                o
            }
        }
    }
}

/// Intersection over union of two equally sized 0/1 masks (1 when both are empty).
pub fn iou(a: &[u8], b: &[u8]) -> f64 {
    let (mut inter, mut union) = (0usize, 0usize);
    for (&x, &y) in a.iter().zip(b) {
        inter += usize::from(x != 0 && y != 0);
        union += usize::from(x != 0 || y != 0);
    }
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

/// The mask of a frame (its survey mask, 0/1) and the survey's size.
pub fn mask_of(
    masker: &mut Masker,
    frame: FrameView<'_>,
) -> Result<(Vec<u8>, usize, usize), EvalError> {
    masker.segment(frame)?;
    let m = masker.mask();
    let data = (0..m.height()).flat_map(|y| m.row(y).to_vec()).collect();
    Ok((data, m.width(), m.height()))
}

/// The IoU between a colour photo's own mask and the mask of its hand composited onto
/// `backdrop` in `skin`'s tone. The masks are taken at the photo's full resolution (the
/// survey made as large as the photo), so they align pixel for pixel and test the colour
/// classification itself.
pub fn composite_iou(
    photo: &Frame,
    backdrop: Backdrop,
    skin: Skin,
    config: MaskConfig,
) -> Result<f64, EvalError> {
    if photo.format != PixelFormat::Rgb {
        return Err(EvalError::Options(
            "the composite check takes colour photos".into(),
        ));
    }
    let config = MaskConfig {
        survey_side: config.survey_side.max(photo.width.max(photo.height)),
        ..config
    };
    let (w, h) = (photo.width, photo.height);
    let mut masker = Masker::new(config)?;
    let (own, _, _) = mask_of(
        &mut masker,
        FrameView::Rgb(RgbView::new(&photo.data, w, h)?),
    )?;
    let mut out = vec![0u8; photo.data.len()];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let p = if own[i] != 0 {
                let s = &photo.data[3 * i..3 * i + 3];
                skin.apply([s[0], s[1], s[2]])
            } else {
                backdrop.at(x, y, w, h)
            };
            out[3 * i..3 * i + 3].copy_from_slice(&p);
        }
    }
    let (again, _, _) = mask_of(&mut masker, FrameView::Rgb(RgbView::new(&out, w, h)?))?;
    Ok(iou(&own, &again))
}

/// The IoU between the mask of a render and its true mask (the pixels showing the hand or
/// the forearm), both at the render's full resolution (the survey made as large as the
/// render).
pub fn render_iou(render: &hand_render::Frame, config: MaskConfig) -> Result<f64, EvalError> {
    let config = MaskConfig {
        survey_side: config.survey_side.max(render.width.max(render.height)),
        ..config
    };
    let mut masker = Masker::new(config)?;
    let view = FrameView::Grey(hlac::GrayView::new(
        &render.grey,
        render.width,
        render.height,
    )?);
    let (mask, sw, sh) = mask_of(&mut masker, view)?;
    let b = masker.stats().block;
    let mut truth = vec![0u8; sw * sh];
    for sy in 0..sh {
        for sx in 0..sw {
            let mut on = 0;
            for y in sy * b..sy * b + b {
                for x in sx * b..sx * b + b {
                    on +=
                        usize::from(render.prim[y * render.width + x] != hand_render::NO_PRIMITIVE);
                }
            }
            truth[sy * sw + sx] = u8::from(2 * on > b * b);
        }
    }
    Ok(iou(&mask, &truth))
}
