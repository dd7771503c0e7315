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

use camera::{Frame, PixelFormat};
use estimator::{Estimator, FrameEstimate};
use hand_db::Database;
use hand_model::{HandPose, Joint};
use hand_render::{Appearance, RenderConfig, Renderer};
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
            &format!("DIST {:.0}", estimate.search.distance),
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
    let img = RgbImage::from_fn(PANEL, PANEL, |x, y| {
        let (fx, fy) = ((x as f32 / k) as usize, (y as f32 / k) as usize);
        if fx >= w || fy >= h {
            return Rgb([0, 0, 0]);
        }
        match frame.format {
            PixelFormat::Grey => {
                let v = frame.data[fy * w + fx];
                Rgb([v, v, v])
            }
            PixelFormat::Rgb => {
                let i = 3 * (fy * w + fx);
                Rgb([frame.data[i], frame.data[i + 1], frame.data[i + 2]])
            }
        }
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
    let sq = pl.square;
    let (s, c) = (libm::sinf(sq.angle), libm::cosf(sq.angle));
    let half = sq.side / 2.0;
    let corner = |u: f32, v: f32| at((sq.cx + c * u - s * v, sq.cy + s * u + c * v));
    let corners = [
        corner(-half, -half),
        corner(half, -half),
        corner(half, half),
        corner(-half, half),
    ];
    for i in 0..4 {
        draw::line(img, corners[i], corners[(i + 1) % 4], CYAN);
    }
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
