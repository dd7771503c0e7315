//! Diagnostic strips: what the per-frame path saw in one image, and what it matched.
//!
//! Panels, left to right, each [`PANEL`] pixels square:
//! 1. the input, with the palm disc (green), the wrist point and axis (yellow), the cut
//!    line (red) and the working square (cyan) the segment stage placed;
//! 2. the hand mask after the cut (the survey mask);
//! 3. the normalised working image with its contour (red);
//! 4. the winning database entry re-rendered from its stored angles and individual (plain
//!    look), with its working square;
//! 5. that entry's working image and contour, as the database holds it;
//! 6. the estimate: the four-finger pattern, each finger's MCP and PIP + DIP flexion, the
//!    match distance and the confidences.
//!
//! [`Overlay::annotate`] draws the live view instead (the paper's Fig. 8): the input at its
//! own size with the estimated hand, re-rendered from the 22 estimated angles, drawn over
//! it as a contour where the per-frame path placed the hand, and labelled.

use camera::{Frame, PixelFormat};
use estimator::{Estimator, FrameEstimate};
use hand_db::Database;
use hand_model::{HandPose, Joint};
use hand_render::{Appearance, NO_PRIMITIVE, RenderConfig, Renderer};
use hlac::{FeaturePipeline, GrayView, Placement};
use image::{Rgb, RgbImage};

use crate::EvalError;
use crate::draw;
use crate::sign_digits::{FINGERS, pattern, pattern_string};

/// Side of one panel, pixels.
pub const PANEL: u32 = 128;
/// Panels in a strip.
pub const PANELS: u32 = 6;

const GREEN: Rgb<u8> = Rgb([40, 220, 60]);
const YELLOW: Rgb<u8> = Rgb([250, 220, 30]);
const RED: Rgb<u8> = Rgb([240, 40, 40]);
const CYAN: Rgb<u8> = Rgb([40, 200, 230]);
const WHITE: Rgb<u8> = Rgb([235, 235, 235]);
const GREY: Rgb<u8> = Rgb([150, 150, 150]);

/// Draws strips for frames estimated against one database.
pub struct Overlay {
    renderer: Renderer,
    pipeline: FeaturePipeline,
    seed: u64,
}

impl Overlay {
    /// Strips for `db`'s estimates.
    pub fn new(db: &Database) -> Result<Self, EvalError> {
        Ok(Self {
            renderer: Renderer::new(RenderConfig::default()),
            pipeline: FeaturePipeline::new(db.pipeline_config())?,
            seed: db.header().seed,
        })
    }

    /// The strip of `frame`, just estimated by `estimator` as `estimate`; `title` names it.
    pub fn strip(
        &mut self,
        db: &Database,
        frame: &Frame,
        estimator: &Estimator,
        estimate: &FrameEstimate,
        title: &str,
    ) -> Result<RgbImage, EvalError> {
        let mut out = RgbImage::from_pixel(PANEL * PANELS, PANEL + 12, Rgb([16, 16, 16]));
        let hl = estimator.hlac();
        // 1. The input and the placement.
        let (input, k) = fit_frame(frame);
        let mut p1 = input;
        if let Some(pl) = hl.last_placement() {
            draw_placement(&mut p1, &pl, k);
        }
        draw::paste(&mut out, &p1, 0, 0);
        // 2. The mask after the cut.
        if let Some(mask) = hl.last_mask() {
            let data: Vec<u8> = (0..mask.height())
                .flat_map(|y| mask.row(y).iter().map(|&m| m * 255))
                .collect();
            let (img, _) = fit_grey(&data, mask.width(), mask.height());
            draw::paste(&mut out, &img, i64::from(PANEL), 0);
        }
        // 3. The working image and its contour.
        let working = with_contour(hl);
        draw::paste(&mut out, &working, 2 * i64::from(PANEL), 0);
        // 4, 5. The winning entry re-rendered and its working image.
        let e = estimate.search.entry;
        if let Ok(pose) = HandPose::from_slice(db.angles(e)) {
            let individual = db.individuals()[e as usize];
            let shape = hand_db::individual_shape(self.seed, individual);
            let render = self.renderer.render(&pose, &shape, &Appearance::database());
            let view = GrayView::new(&render.grey, render.width, render.height)?;
            self.pipeline.prepare(view)?;
            let (mut img, k) = fit_grey(&render.grey, render.width, render.height);
            if let Some(pl) = self.pipeline.last_placement() {
                draw_placement(&mut img, &pl, k);
            }
            draw::paste(&mut out, &img, 3 * i64::from(PANEL), 0);
            let w = with_contour(&self.pipeline);
            draw::paste(&mut out, &w, 4 * i64::from(PANEL), 0);
        }
        // 6. The numbers.
        let x6 = 5 * i64::from(PANEL) + 4;
        let p = pattern(&estimate.angles);
        draw::text(
            &mut out,
            x6,
            4,
            &format!("IMRL {}", pattern_string(p)),
            WHITE,
            2,
        );
        for (f, name) in FINGERS.iter().enumerate() {
            let [mcp, pip, dip] = finger_joints(f);
            let a = &estimate.angles;
            let line = format!(
                "{:<6} {:>3.0} {:>3.0}",
                name,
                a[mcp.index()],
                a[pip.index()] + a[dip.index()]
            );
            let c = if p[f] { GREEN } else { GREY };
            draw::text(&mut out, x6, 26 + 11 * f as i64, &line, c, 1);
        }
        draw::text(&mut out, x6, 72, "       MCP PIP+DIP", GREY, 1);
        draw::text(
            &mut out,
            x6,
            86,
            &format!(
                "DIST {:.0} AXIAL {:.2}",
                estimate.search.distance,
                estimator.axial_scale()
            ),
            WHITE,
            1,
        );
        draw::text(
            &mut out,
            x6,
            97,
            &format!(
                "CONF {:.2} MATCH {:.2}",
                estimate.search.confidence, estimate.match_quality
            ),
            WHITE,
            1,
        );
        draw::text(&mut out, x6, 108, &format!("ENTRY {e}"), GREY, 1);
        // The title and the panels' names under them.
        let names = ["INPUT", "MASK", "WORKING", "ENTRY", "ENTRY WORKING", ""];
        for (i, n) in names.iter().enumerate() {
            draw::text(
                &mut out,
                i as i64 * i64::from(PANEL) + 2,
                i64::from(PANEL) + 3,
                n,
                GREY,
                1,
            );
        }
        let tw = draw::text_width(title, 1) as i64;
        draw::text(
            &mut out,
            i64::from(PANEL * PANELS) - tw - 2,
            i64::from(PANEL) + 3,
            title,
            WHITE,
            1,
        );
        Ok(out)
    }
}

/// Colour of the re-rendered estimate's contour in annotated frames.
pub const CONTOUR: Rgb<u8> = Rgb([40, 240, 60]);
/// Colour of the working square (where the hand was found) in annotated frames.
pub const SQUARE: Rgb<u8> = Rgb([40, 200, 230]);

/// What an annotated frame says about its estimate, besides the angles.
#[derive(Clone, Debug, Default)]
pub struct Caption {
    /// The frame's number in its stream (0-based).
    pub frame: u64,
    /// The tracking state, in words (`tracking`, `no hand`, ...).
    pub state: String,
}

impl Overlay {
    /// The live view of one frame (the paper's Fig. 8): the input at its own size, with the
    /// hand re-rendered from `estimate`'s 22 angles (in the winning entry's individual
    /// shape) drawn over it as a green contour, mapped from the rendering's working square
    /// onto the input's, the input's working square in cyan, and labels saying what is
    /// drawn, the frame, state, confidence and each finger's flexion.
    pub fn annotate(
        &mut self,
        db: &Database,
        frame: &Frame,
        estimator: &Estimator,
        estimate: &FrameEstimate,
        caption: &Caption,
    ) -> Result<RgbImage, EvalError> {
        let mut out = frame_rgb(frame);
        let input = estimator.hlac().last_placement();
        let seen = estimate.state.has_hand();
        if let (Some(pl), true) = (input, seen) {
            let pose = HandPose::from_degrees(estimate.angles)
                .map_err(|e| EvalError::Options(format!("the estimate's angles: {e}")))?;
            let individual = db.individuals()[estimate.search.entry as usize];
            let shape = hand_db::individual_shape(self.seed, individual);
            let render = self.renderer.render(&pose, &shape, &Appearance::database());
            let view = GrayView::new(&render.grey, render.width, render.height)?;
            self.pipeline.prepare(view)?;
            if let Some(rp) = self.pipeline.last_placement() {
                let (a, b) = (rp.square, pl.square);
                let k = b.side / a.side.max(1e-3);
                let turn = b.angle - a.angle;
                let (s, c) = (libm::sinf(turn), libm::cosf(turn));
                let (sa, ca) = (libm::sinf(a.angle), libm::cosf(a.angle));
                let (sb, cb) = (libm::sinf(b.angle), libm::cosf(b.angle));
                let (w, h) = (render.width, render.height);
                let inside = |x: usize, y: usize| render.prim[y * w + x] != NO_PRIMITIVE;
                for y in 0..h {
                    for x in 0..w {
                        if !inside(x, y) {
                            continue;
                        }
                        let edge = x == 0
                            || y == 0
                            || x + 1 == w
                            || y + 1 == h
                            || !inside(x - 1, y)
                            || !inside(x + 1, y)
                            || !inside(x, y - 1)
                            || !inside(x, y + 1);
                        if edge {
                            let (dx, dy) = (x as f32 - a.cx, y as f32 - a.cy);
                            let (px, py) = if pl.axial.is_same() {
                                (b.cx + k * (c * dx - s * dy), b.cy + k * (s * dx + c * dy))
                            } else {
                                // Into the render's square, scaled, its rows spaced as the
                                // input's were read, then out of the input's square.
                                let (u, v) = (ca * dx + sa * dy, ca * dy - sa * dx);
                                let (u, v) = (k * u, pl.axial.apply(k * v));
                                (b.cx + cb * u - sb * v, b.cy + sb * u + cb * v)
                            };
                            let (px, py) = (px.round() as i64, py.round() as i64);
                            draw::put(&mut out, px, py, CONTOUR);
                            draw::put(&mut out, px + 1, py, CONTOUR);
                        }
                    }
                }
            }
            draw_square(&mut out, &pl.square, pl.axial, 1.0, SQUARE);
        }
        // Labels on dark bands, so they read on any background.
        let width = out.width();
        let band = |img: &mut RgbImage, y0: u32, rows: u32| {
            for y in y0..(y0 + rows).min(img.height()) {
                for x in 0..width {
                    let p = img.get_pixel_mut(x, y);
                    p.0 = p.0.map(|v| v / 4);
                }
            }
        };
        band(&mut out, 0, 2 * draw::LINE_HEIGHT + 2);
        let what = "GREEN: ESTIMATE RE-RENDERED ";
        draw::text(&mut out, 2, 2, what, CONTOUR, 1);
        let x = 2 + i64::from(draw::text_width(what, 1));
        draw::text(&mut out, x, 2, "CYAN: HAND SQUARE", SQUARE, 1);
        draw::text(
            &mut out,
            2,
            2 + i64::from(draw::LINE_HEIGHT),
            &format!(
                "FRAME {} {} CONF {:.2} MATCH {:.2}",
                caption.frame,
                caption.state.to_uppercase(),
                estimate.search.confidence,
                estimate.match_quality
            ),
            WHITE,
            1,
        );
        let bottom = out.height().saturating_sub(draw::LINE_HEIGHT + 2);
        band(&mut out, bottom, draw::LINE_HEIGHT + 2);
        let a = &estimate.angles;
        let mut flex = format!(
            "FLEXION THUMB {:.0}",
            a[Joint::ThumbMcp.index()] + a[Joint::ThumbIp.index()]
        );
        for (f, name) in ["I", "M", "R", "L"].iter().enumerate() {
            let [mcp, pip, dip] = finger_joints(f);
            flex += &format!(
                " {name} {:.0}",
                a[mcp.index()] + a[pip.index()] + a[dip.index()]
            );
        }
        draw::text(&mut out, 2, i64::from(bottom) + 2, &(flex + "°"), WHITE, 1);
        Ok(out)
    }
}

/// The frame as an RGB image at its own size (black if its buffer does not fit its size).
fn frame_rgb(frame: &Frame) -> RgbImage {
    let (w, h) = (frame.width as u32, frame.height as u32);
    match (frame.format, frame.view()) {
        (PixelFormat::Rgb, _) => {
            RgbImage::from_raw(w, h, frame.data.clone()).unwrap_or_else(|| RgbImage::new(w, h))
        }
        (PixelFormat::Grey, _) => draw::grey_image(&frame.data, frame.width, frame.height, 1),
        (PixelFormat::Yuv(_), Ok(view)) => RgbImage::from_fn(w, h, |x, y| {
            Rgb(view.get_rgb(x as usize, y as usize).unwrap_or_default())
        }),
        (PixelFormat::Yuv(_), Err(_)) => RgbImage::new(w, h),
    }
}

/// The turned square's outline, its frame coordinates scaled by `k`.
fn draw_square(
    img: &mut RgbImage,
    sq: &hlac::TurnedSquare,
    axial: hlac::Axial,
    k: f32,
    colour: Rgb<u8>,
) {
    let (s, c) = (libm::sinf(sq.angle), libm::cosf(sq.angle));
    let half = sq.side / 2.0;
    // The region read: rows spaced along the axis as the axial scale says.
    let (top, bottom) = (axial.apply(-half), axial.apply(half));
    let corner = |u: f32, v: f32| {
        (
            ((sq.cx + c * u - s * v) * k).round() as i64,
            ((sq.cy + s * u + c * v) * k).round() as i64,
        )
    };
    let corners = [
        corner(-half, top),
        corner(half, top),
        corner(half, bottom),
        corner(-half, bottom),
    ];
    for i in 0..4 {
        draw::line(img, corners[i], corners[(i + 1) % 4], colour);
    }
}

fn finger_joints(f: usize) -> [Joint; 3] {
    [
        [Joint::IndexMcp, Joint::IndexPip, Joint::IndexDip],
        [Joint::MiddleMcp, Joint::MiddlePip, Joint::MiddleDip],
        [Joint::RingMcp, Joint::RingPip, Joint::RingDip],
        [Joint::LittleMcp, Joint::LittlePip, Joint::LittleDip],
    ][f]
}

/// The frame scaled (nearest) to fit a panel, and the scale.
fn fit_frame(frame: &Frame) -> (RgbImage, f32) {
    let (w, h) = (frame.width.max(1), frame.height.max(1));
    let k = PANEL as f32 / w.max(h) as f32;
    let view = frame.view().ok();
    let img = RgbImage::from_fn(PANEL, PANEL, |x, y| {
        let (fx, fy) = ((x as f32 / k) as usize, (y as f32 / k) as usize);
        Rgb(view.and_then(|v| v.get_rgb(fx, fy)).unwrap_or_default())
    });
    (img, k)
}

fn fit_grey(data: &[u8], w: usize, h: usize) -> (RgbImage, f32) {
    fit_frame(&Frame {
        width: w,
        height: h,
        format: PixelFormat::Grey,
        data: data.to_vec(),
    })
}

/// The palm disc, wrist and axis, cut line and working square, at scale `k`.
fn draw_placement(img: &mut RgbImage, pl: &Placement, k: f32) {
    let p = pl.palm;
    let at = |(x, y): (f32, f32)| ((x * k).round() as i64, (y * k).round() as i64);
    draw::circle(img, (p.centre.0 * k, p.centre.1 * k), p.radius * k, GREEN);
    let (ux, uy) = p.axis;
    if let Some(w) = p.wrist {
        draw::line(img, at(w), at(p.centre), YELLOW);
        // The cut: perpendicular to the axis, behind the centre.
        let d = pl.cut * p.radius;
        let (bx, by) = (p.centre.0 - ux * d, p.centre.1 - uy * d);
        let (px, py) = (-uy * 2.0 * p.radius, ux * 2.0 * p.radius);
        draw::line(img, at((bx - px, by - py)), at((bx + px, by + py)), RED);
    }
    draw_square(img, &pl.square, pl.axial, k, CYAN);
    // The axis ahead of the palm, toward the fingers.
    let tip = (
        p.centre.0 + ux * p.radius * 2.0,
        p.centre.1 + uy * p.radius * 2.0,
    );
    draw::line(img, at(p.centre), at(tip), YELLOW);
}

/// The working image ×2 with its contour in red.
fn with_contour(p: &FeaturePipeline) -> RgbImage {
    let w = p.working_image();
    let s = w.width();
    let data: Vec<u8> = (0..s).flat_map(|y| w.row(y).to_vec()).collect();
    let mut img = draw::grey_image(&data, s, s, PANEL / s.max(1) as u32);
    if let Some(c) = p.contour_image() {
        let k = PANEL / s.max(1) as u32;
        for y in 0..s {
            for (x, &v) in c.row(y).iter().enumerate() {
                if v != 0 {
                    for dy in 0..k {
                        for dx in 0..k {
                            img.put_pixel(x as u32 * k + dx, y as u32 * k + dy, RED);
                        }
                    }
                }
            }
        }
    }
    img
}
