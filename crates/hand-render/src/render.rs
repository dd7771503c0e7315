//! The ray caster: analytic capsules and ellipsoids, each traced only inside its projected
//! bounding box, into a z-buffer and a primitive-id buffer, with Lambert shading.

use std::cell::RefCell;

use hand_model::geom::Frame3;
use hand_model::{
    HandPose, HandShape, Mat3, PRIMITIVE_COUNT, PrimitiveShape, Segment, Skeleton, Vec3,
    forward_kinematics,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::appearance::Appearance;
use crate::compose::{Noise, box_blur3, gaussian_blur, luma, quantise};
use crate::pinhole::Pinhole;

/// Default image width, pixels.
pub const WIDTH: usize = 320;
/// Default image height, pixels.
pub const HEIGHT: usize = 240;
/// Primitive id of background pixels in [`Frame::prim`].
pub const NO_PRIMITIVE: u16 = u16::MAX;

/// Camera geometry shared by every frame a renderer draws.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RenderConfig {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f32,
    /// Camera distance from the target point, mm.
    pub distance_mm: f32,
    /// The point the camera looks at (hand frame, mm): above the wrist so the fingers fit
    /// and the forearm leaves the bottom of the frame.
    pub target: [f32; 3],
    /// Rays per pixel along each axis (1–4): the frame is traced at `supersample` times its
    /// size and box-reduced, so edges are anti-aliased as in a camera image. 1 = one ray
    /// through each pixel centre.
    #[serde(default = "one")]
    pub supersample: usize,
}

fn one() -> usize {
    1
}

/// Largest [`RenderConfig::supersample`] honoured (larger values are clamped to it).
pub const MAX_SUPERSAMPLE: usize = 4;

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            width: WIDTH,
            height: HEIGHT,
            fov_y_deg: 15.0,
            distance_mm: 1000.0,
            target: [0.0, 88.0, 0.0],
            supersample: 1,
        }
    }
}

impl RenderConfig {
    /// The framing of a small photograph of one hand: 100×100 pixels, the same 15° field
    /// 1 m away, aimed at the palm (0, 100, 0) mm, traced at 2×2 rays per pixel. At scale 1
    /// the hand (wrist crease to middle fingertip, 189 mm) is 72 px tall;
    /// [`Appearance::photo_like`] draws scales that make it 61–97 px.
    pub fn photo() -> RenderConfig {
        RenderConfig {
            width: 100,
            height: 100,
            fov_y_deg: 15.0,
            distance_mm: 1000.0,
            target: [0.0, 100.0, 0.0],
            supersample: 2,
        }
    }
}

/// One rendered image with its buffers, all row-major with stride `width`.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// 8-bit grey image: the BT.601 luma of `rgb`, `(77·R + 150·G + 29·B + 128) >> 8`
    /// (exactly the common level where R = G = B).
    pub grey: Vec<u8>,
    /// 8-bit colour image, interleaved R, G, B (3 bytes a pixel, stride `3·width`).
    pub rgb: Vec<u8>,
    /// Depth along the viewing axis, mm; `f32::INFINITY` on the background.
    pub depth: Vec<f32>,
    /// Id of the primitive seen at each pixel (index into
    /// [`hand_model::Skeleton::primitives`]), [`NO_PRIMITIVE`] on the background.
    pub prim: Vec<u16>,
}

impl Frame {
    /// A blank frame (background everywhere, grey 0).
    pub fn new(width: usize, height: usize) -> Frame {
        let n = width * height;
        Frame {
            width,
            height,
            grey: vec![0; n],
            rgb: vec![0; 3 * n],
            depth: vec![f32::INFINITY; n],
            prim: vec![NO_PRIMITIVE; n],
        }
    }

    /// Number of pixels showing the hand (or forearm).
    pub fn hand_pixels(&self) -> usize {
        self.prim.iter().filter(|&&p| p != NO_PRIMITIVE).count()
    }

    /// blake3 hash of the grey and colour images, depth and primitive buffers
    /// (little-endian bytes), as hex.
    pub fn content_hash(&self) -> String {
        let mut h = blake3::Hasher::new();
        h.update(&(self.width as u64).to_le_bytes());
        h.update(&(self.height as u64).to_le_bytes());
        h.update(&self.grey);
        h.update(&self.rgb);
        for d in &self.depth {
            h.update(&d.to_le_bytes());
        }
        for p in &self.prim {
            h.update(&p.to_le_bytes());
        }
        h.finalize().to_hex().to_string()
    }

    fn reset(&mut self, width: usize, height: usize) {
        let n = width * height;
        self.width = width;
        self.height = height;
        self.grey.clear();
        self.grey.resize(n, 0);
        self.rgb.clear();
        self.rgb.resize(3 * n, 0);
        self.depth.clear();
        self.depth.resize(n, f32::INFINITY);
        self.prim.clear();
        self.prim.resize(n, NO_PRIMITIVE);
    }
}

/// One item of a batch: what to draw and how it looks.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderJob {
    /// The pose.
    pub pose: HandPose,
    /// The individual.
    pub shape: HandShape,
    /// The look.
    pub look: Appearance,
}

/// The deterministic CPU renderer. Cheap to share across threads (`&Renderer` is `Sync`).
#[derive(Clone, Debug)]
pub struct Renderer {
    config: RenderConfig,
}

/// A primitive prepared for ray casting, coordinates relative to `mid`.
#[derive(Clone, Copy)]
enum Prepared {
    Capsule {
        mid: Vec3,
        pa: Vec3,
        pb: Vec3,
        ba: Vec3,
        baba: f32,
        r2: f32,
        inv_r: f32,
    },
    /// Spheres `ra` at `pa` and `rb` at `pb` joined by their tangent cone; `u` the unit axis,
    /// `s = (ra − rb)/|pb − pa|` the sine of the cone's half angle, `c2 = 1 − s²`, `band` the
    /// axial extent of the conical band (`|pb − pa|·c2`).
    RoundCone {
        mid: Vec3,
        pa: Vec3,
        pb: Vec3,
        u: Vec3,
        s: f32,
        c2: f32,
        band: f32,
        ra: f32,
        ra2: f32,
        rb2: f32,
        inv_ra: f32,
        inv_rb: f32,
    },
    Ellipsoid {
        mid: Vec3,
        /// Rows: axes scaled by 1/radius (world → unit-sphere coordinates).
        rows: [Vec3; 3],
    },
}

impl Renderer {
    /// A renderer with this camera geometry.
    pub fn new(config: RenderConfig) -> Renderer {
        Renderer { config }
    }

    /// The camera geometry.
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// The pinhole camera model used for a frame with this look (in output pixels).
    pub fn pinhole(&self, look: &Appearance) -> Pinhole {
        self.pinhole_scaled(look, 1)
    }

    /// The camera of the `k`-times finer grid the frame is traced on.
    fn pinhole_scaled(&self, look: &Appearance, k: usize) -> Pinhole {
        let c = &self.config;
        let kf = k as f32;
        Pinhole::new(
            Vec3::new(c.target[0], c.target[1], c.target[2]),
            c.distance_mm,
            c.fov_y_deg,
            c.width * k,
            c.height * k,
            [look.shift[0] * kf, look.shift[1] * kf],
            look.scale,
            look.rotation_deg,
            look.mirror,
        )
    }

    /// Renders one frame.
    pub fn render(&self, pose: &HandPose, shape: &HandShape, look: &Appearance) -> Frame {
        let mut f = Frame::new(self.config.width, self.config.height);
        self.render_into(pose, shape, look, &mut f);
        f
    }

    /// Renders into an existing frame, reusing its buffers (no allocation when the size
    /// matches).
    pub fn render_into(
        &self,
        pose: &HandPose,
        shape: &HandShape,
        look: &Appearance,
        out: &mut Frame,
    ) {
        let sk = forward_kinematics(pose, shape);
        self.render_skeleton_into(&sk, look, out);
    }

    /// Renders an already posed skeleton.
    pub fn render_skeleton_into(&self, sk: &Skeleton, look: &Appearance, out: &mut Frame) {
        let turned;
        let sk = if look.turn_deg != 0.0 || look.tilt_deg != 0.0 {
            // Turn about the forearm's axis (Y through the wrist), then tilt about X.
            let rot = Mat3::rot_x(look.tilt_deg).mul(&Mat3::rot_y(-look.turn_deg));
            turned = sk.transformed(&Frame3 {
                rot,
                origin: Vec3::ZERO,
            });
            &turned
        } else {
            sk
        };
        let (w, h) = (self.config.width, self.config.height);
        out.reset(w, h);
        let k = self.config.supersample.clamp(1, MAX_SUPERSAMPLE);
        SCRATCH.with(|cell| {
            let mut guard = cell.borrow_mut();
            let s = &mut *guard;
            let cam = self.pinhole_scaled(look, k);
            let (tw, th) = (w * k, h * k);
            // Only samples the trace hits are read back, and it writes each of those: stale
            // values from an earlier frame are never seen, so the buffer is not cleared.
            if s.col.len() < 3 * tw * th {
                s.col.resize(3 * tw * th, 0.0);
            }
            if k == 1 {
                trace(
                    sk,
                    look,
                    &cam,
                    tw,
                    th,
                    &mut out.depth,
                    &mut out.prim,
                    &mut s.col,
                );
                if look.is_plain() {
                    finish_plain(out, look, &s.col);
                    return;
                }
            } else {
                s.depth.clear();
                s.depth.resize(tw * th, f32::INFINITY);
                s.prim.clear();
                s.prim.resize(tw * th, NO_PRIMITIVE);
                trace(
                    sk,
                    look,
                    &cam,
                    tw,
                    th,
                    &mut s.depth,
                    &mut s.prim,
                    &mut s.col,
                );
            }
            self.finish_effects(out, look, k, s);
        });
    }

    /// Box-reduces the traced samples (when supersampled), then the background with the
    /// hand's shadow, vignetting, blur, noise and quantisation.
    fn finish_effects(&self, out: &mut Frame, look: &Appearance, k: usize, s: &mut Scratch) {
        let (w, h) = (out.width, out.height);
        let n = w * h;
        s.lin.clear();
        s.lin.resize(3 * n, 0.0);
        s.alpha.clear();
        s.alpha.resize(n, 0.0);
        let inv = 1.0 / (k * k) as f32;
        if k == 1 {
            for i in 0..n {
                if out.prim[i] != NO_PRIMITIVE {
                    s.alpha[i] = 1.0;
                    s.lin[3 * i..3 * i + 3].copy_from_slice(&s.col[3 * i..3 * i + 3]);
                }
            }
        } else {
            let tw = w * k;
            for y in 0..h {
                for x in 0..w {
                    let i = y * w + x;
                    let (mut hits, mut sum) = (0usize, [0.0f32; 3]);
                    let (mut best_z, mut best_p) = (f32::INFINITY, NO_PRIMITIVE);
                    for sy in 0..k {
                        for sx in 0..k {
                            let j = (y * k + sy) * tw + x * k + sx;
                            if s.prim[j] == NO_PRIMITIVE {
                                continue;
                            }
                            hits += 1;
                            for (c, v) in sum.iter_mut().enumerate() {
                                *v += s.col[3 * j + c];
                            }
                            if s.depth[j] < best_z {
                                best_z = s.depth[j];
                                best_p = s.prim[j];
                            }
                        }
                    }
                    // The hand covers a pixel when it covers at least half its samples: then
                    // depth and id are those of the nearest sample.
                    if 2 * hits >= k * k {
                        out.depth[i] = best_z;
                        out.prim[i] = best_p;
                    }
                    s.alpha[i] = hits as f32 * inv;
                    for (c, v) in sum.iter().enumerate() {
                        s.lin[3 * i + c] = v * inv;
                    }
                }
            }
        }

        // The background, darkened by the hand's soft shadow where it shows.
        s.shadow.clear();
        s.shadow.resize(n, 0.0);
        if look.shadow > 0.0 {
            self.shadow_map(look, w, h, &s.alpha, &mut s.shadow, &mut s.tmp, &mut s.low);
        }
        let bg = look.background_rgb();
        let dark = look.shadow.clamp(0.0, 1.0);
        for i in 0..n {
            let f = (1.0 - s.alpha[i]) * (1.0 - dark * s.shadow[i]);
            for (c, b) in bg.iter().enumerate() {
                s.lin[3 * i + c] += b * f;
            }
        }

        if look.vignette > 0.0 {
            // Brightness 1 − v·(r/r_corner)² about the image centre.
            let (cx, cy) = (0.5 * w as f32, 0.5 * h as f32);
            let inv_r2 = 1.0 / (cx * cx + cy * cy).max(1e-6);
            let v = look.vignette.min(1.0);
            for y in 0..h {
                let dy = y as f32 + 0.5 - cy;
                for x in 0..w {
                    let dx = x as f32 + 0.5 - cx;
                    let g = 1.0 - v * (dx * dx + dy * dy) * inv_r2;
                    let i = 3 * (y * w + x);
                    for c in 0..3 {
                        s.lin[i + c] *= g;
                    }
                }
            }
        }
        if look.blur_sigma > 0.0 {
            gaussian_blur(&mut s.lin, &mut s.tmp, w, h, 3, look.blur_sigma);
        }
        write_out(out, look, &s.lin);
    }

    /// The hand's coverage shifted to where its shadow falls on a plane
    /// `shadow_distance_mm` behind it (along the light) and blurred by the penumbra.
    #[allow(clippy::too_many_arguments)]
    fn shadow_map(
        &self,
        look: &Appearance,
        w: usize,
        h: usize,
        alpha: &[f32],
        out: &mut [f32],
        tmp: &mut Vec<f32>,
        low: &mut Vec<f32>,
    ) {
        let l = Vec3::new(look.light_dir[0], look.light_dir[1], look.light_dir[2]).normalized();
        if l.z.is_nan() || l.z <= 0.05 {
            return; // light from the side or behind: no shadow on the plane behind
        }
        let cam = self.pinhole(look);
        let c = &self.config;
        let dist = look.shadow_distance_mm.max(0.0);
        let target = Vec3::new(c.target[0], c.target[1], c.target[2]);
        // A point at the target depth casts its shadow at p − l·(D / l_z) on the plane.
        let plane = target - Vec3::Z * dist;
        let shadowed = target - l * (dist / l.z);
        let (Some(p1), Some(t0)) = (cam.project(shadowed), cam.project(target)) else {
            return;
        };
        let (ox, oy) = (p1[0] - t0[0], p1[1] - t0[1]);
        if !(ox.is_finite() && oy.is_finite()) || ox.abs() > w as f32 || oy.abs() > h as f32 {
            return;
        }
        // Pixels per mm on the plane.
        let px_mm = cam.pixel_scale() / cam.depth(plane).max(1.0);
        let sigma = look.shadow_blur_mm.max(0.0) * px_mm;
        // A soft shadow has no detail finer than its penumbra: it is worked out on a grid
        // f = 1, 2 or 4 times coarser (where that divides the frame), then interpolated.
        let mut f = 1usize;
        while f < 4 && sigma >= 2.0 * (2 * f) as f32 && w % (2 * f) == 0 && h % (2 * f) == 0 {
            f *= 2;
        }
        let (lw, lh) = (w / f, h / f);
        low.clear();
        low.resize(2 * lw * lh, 0.0);
        let (coarse, shifted) = low.split_at_mut(lw * lh);
        let inv = 1.0 / (f * f) as f32;
        for y in 0..lh {
            for x in 0..lw {
                let mut acc = 0.0;
                for sy in 0..f {
                    let row = &alpha[(y * f + sy) * w + x * f..(y * f + sy) * w + x * f + f];
                    acc += row.iter().sum::<f32>();
                }
                coarse[y * lw + x] = acc * inv;
            }
        }
        // Bilinear sampling of the coverage at (x − ox, y − oy); outside the frame: none.
        let at = |x: isize, y: isize| -> f32 {
            if x < 0 || y < 0 || x >= lw as isize || y >= lh as isize {
                0.0
            } else {
                coarse[y as usize * lw + x as usize]
            }
        };
        let (ox, oy) = (ox / f as f32, oy / f as f32);
        let (fx, fy) = (ox.floor(), oy.floor());
        let (ax, ay) = (ox - fx, oy - fy);
        let (ix, iy) = (fx as isize, fy as isize);
        for y in 0..lh {
            for x in 0..lw {
                let (sx, sy) = (x as isize - ix, y as isize - iy);
                let v = (1.0 - ay) * ((1.0 - ax) * at(sx, sy) + ax * at(sx - 1, sy))
                    + ay * ((1.0 - ax) * at(sx, sy - 1) + ax * at(sx - 1, sy - 1));
                shifted[y * lw + x] = v;
            }
        }
        box_blur3(shifted, tmp, lw, lh, sigma / f as f32);
        if f == 1 {
            out[..w * h].copy_from_slice(shifted);
            return;
        }
        // Back to the frame's grid: bilinear between coarse cell centres, edges clamped.
        let ff = f as f32;
        let coord = |x: usize, n: usize| {
            let u = ((x as f32 + 0.5) / ff - 0.5).clamp(0.0, (n - 1) as f32);
            let i = (u as usize).min(n.saturating_sub(2));
            (i, (i + 1).min(n - 1), u - i as f32)
        };
        let cols: Vec<(usize, usize, f32)> = (0..w).map(|x| coord(x, lw)).collect();
        for y in 0..h {
            let (y0, y1, ty) = coord(y, lh);
            for (x, &(x0, x1, tx)) in cols.iter().enumerate() {
                let top = shifted[y0 * lw + x0] * (1.0 - tx) + shifted[y0 * lw + x1] * tx;
                let bot = shifted[y1 * lw + x0] * (1.0 - tx) + shifted[y1 * lw + x1] * tx;
                out[y * w + x] = top * (1.0 - ty) + bot * ty;
            }
        }
    }

    /// Renders a batch in parallel with rayon. Each frame depends only on its own job, so the
    /// output is bit-identical for any number of threads.
    pub fn render_batch(&self, jobs: &[RenderJob]) -> Vec<Frame> {
        jobs.par_iter()
            .map(|j| self.render(&j.pose, &j.shape, &j.look))
            .collect()
    }
}

fn prep_mid(p: &Prepared) -> Vec3 {
    match p {
        Prepared::Capsule { mid, .. }
        | Prepared::RoundCone { mid, .. }
        | Prepared::Ellipsoid { mid, .. } => *mid,
    }
}

/// A lower bound of the depth of every point of the primitive (NaN for nonsense input).
fn near_depth(shape: &PrimitiveShape, cam: &Pinhole) -> f32 {
    match *shape {
        PrimitiveShape::Capsule { a, b, radius } => cam.depth(a).min(cam.depth(b)) - radius * 1.002,
        PrimitiveShape::RoundCone { a, b, ra, rb } => {
            (cam.depth(a) - ra).min(cam.depth(b) - rb) - 1e-3 * (ra + rb)
        }
        PrimitiveShape::Ellipsoid {
            centre,
            axes,
            radii,
        } => {
            // Half extent along the view axis: sqrt(Σ_j (axis_j·forward · r_j)²).
            let f = cam.forward;
            let e = [
                axes.cols[0].dot(f) * radii.x,
                axes.cols[1].dot(f) * radii.y,
                axes.cols[2].dot(f) * radii.z,
            ];
            cam.depth(centre) - (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt() - 1e-3
        }
    }
}

/// True for a positive number; false for zero, negatives and NaN.
#[inline]
fn positive(v: f32) -> bool {
    v > 0.0
}

/// Per-thread scratch buffers, reused from frame to frame.
#[derive(Default)]
struct Scratch {
    /// Traced hand colour per sample (RGB, interleaved).
    col: Vec<f32>,
    /// Depth and primitive id per sample (supersampled frames only).
    depth: Vec<f32>,
    prim: Vec<u16>,
    /// Output-resolution colour before quantisation, hand coverage, shadow, blur scratch.
    lin: Vec<f32>,
    alpha: Vec<f32>,
    shadow: Vec<f32>,
    tmp: Vec<f32>,
    low: Vec<f32>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Traces every primitive into the depth, id and colour buffers of a `w`×`h` grid.
#[allow(clippy::too_many_arguments)]
fn trace(
    sk: &Skeleton,
    look: &Appearance,
    cam: &Pinhole,
    w: usize,
    h: usize,
    depth: &mut [f32],
    prim: &mut [u16],
    col: &mut [f32],
) {
    let (ax, ay) = cam.ray_basis();
    let light = Vec3::new(look.light_dir[0], look.light_dir[1], look.light_dir[2]).normalized();
    let skin = look.skin_rgb().map(|c| c * look.light_intensity);
    let sleeve = look
        .sleeve
        .map(|s| (s.start_mm, s.rgb.map(|c| c * look.light_intensity)));
    let ambient = look.ambient;
    // Wrapped Lambert: max(0, (n·l + wrap) / (1 + wrap)); wrap 0 is plain Lambert.
    let wrap = if look.wrap > 0.0 {
        look.wrap.min(1.0)
    } else {
        0.0
    };
    let diffuse = (1.0 - look.ambient) / (1.0 + wrap);
    // The forearm's axis (from the wrist toward the elbow), for the sleeve.
    let wrist = sk.points[0];
    let fore_axis = match sk.primitives[0].shape {
        PrimitiveShape::Capsule { a, b, .. } | PrimitiveShape::RoundCone { a, b, .. } => {
            (b - a).normalized()
        }
        PrimitiveShape::Ellipsoid { .. } => -Vec3::Y,
    };

    // Nearest primitives first: a pixel already holding a surface nearer than everything a
    // primitive could show is skipped without a ray test (exact: a hit's depth is at least
    // the primitive's nearest depth). The order is fixed by the depths and ids, so the
    // output stays deterministic.
    let mut order: [(f32, usize); PRIMITIVE_COUNT] = [(0.0, 0); PRIMITIVE_COUNT];
    for (k, p) in sk.primitives.iter().enumerate().take(PRIMITIVE_COUNT) {
        let near = near_depth(&p.shape, cam);
        order[k] = (if near.is_nan() { f32::INFINITY } else { near }, k);
    }
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for &(near, id) in &order {
        let p = &sk.primitives[id];
        let Some((prep, bbox, stadium)) = prepare(&p.shape, cam, w, h) else {
            continue;
        };
        // A sleeve covers only forearm primitives.
        let sleeved = match sleeve {
            Some(sl) if p.segment == Segment::Forearm => Some(sl),
            _ => None,
        };
        let rel_eye = cam.eye - prep_mid(&prep);
        let [x0, y0, x1, y1] = bbox;
        for y in y0..y1 {
            let yc = y as f32 + 0.5;
            let (xa, xb) = match &stadium {
                Some(st) => match st.row_span(yc) {
                    Some((lo, hi)) => (
                        (lo.floor().max(0.0) as usize).max(x0),
                        (hi.ceil().max(0.0) as usize).min(x1),
                    ),
                    None => continue,
                },
                None => (x0, x1),
            };
            let py = cam.centre[1] - yc;
            let row = cam.forward + ay * py;
            for x in xa..xb {
                let i = y * w + x;
                if depth[i] <= near {
                    continue;
                }
                let px = x as f32 + 0.5 - cam.centre[0];
                // Unnormalised ray with unit forward component: the ray parameter is the
                // depth itself, and no square root is spent on normalising.
                let d = row + ax * px;
                let dd = d.dot(d);
                // Re-centre the ray origin near the primitive: f32 keeps its precision.
                let t0 = -rel_eye.dot(d) / dd;
                let o = rel_eye + d * t0;
                let Some((t, n)) = intersect(&prep, o, d, dd) else {
                    continue;
                };
                let z = t0 + t;
                if z > 0.0 && z < depth[i] {
                    depth[i] = z;
                    prim[i] = id as u16;
                    let shade = ambient + diffuse * (n.dot(light) + wrap).max(0.0);
                    let albedo = match sleeved {
                        Some((start, cloth))
                            if (cam.eye + d * z - wrist).dot(fore_axis) >= start =>
                        {
                            cloth
                        }
                        _ => skin,
                    };
                    col[3 * i] = albedo[0] * shade;
                    col[3 * i + 1] = albedo[1] * shade;
                    col[3 * i + 2] = albedo[2] * shade;
                }
            }
        }
    }
}

/// A frame without image-space effects, traced at one ray per pixel: the traced colour on
/// the hand, the flat background elsewhere, then noise.
fn finish_plain(out: &mut Frame, look: &Appearance, col: &[f32]) {
    let n = out.width * out.height;
    let bg = look.background_rgb();
    let mut noise = PixelNoise::new(look);
    let pixels = out.prim[..n]
        .iter()
        .zip(col.chunks_exact(3))
        .zip(out.rgb[..3 * n].chunks_exact_mut(3))
        .zip(out.grey[..n].iter_mut());
    if look.is_neutral() && noise.as_ref().is_none_or(|nz| nz.chroma == 0.0) {
        // Grey looks (the database's, `Appearance::sample`): the three channels are one.
        let bg = bg[0];
        for (((&p, c), px), g) in pixels {
            let mut v = if p == NO_PRIMITIVE { bg } else { c[0] };
            if let Some(nz) = &mut noise {
                v += nz.sigma * nz.noise.deviate();
            }
            let q = quantise(v);
            px.fill(q);
            *g = q;
        }
        return;
    }
    match &mut noise {
        None => {
            let bgq = bg.map(quantise);
            let bg_grey = luma(bgq[0], bgq[1], bgq[2]);
            for (((&p, c), px), g) in pixels {
                if p == NO_PRIMITIVE {
                    px.copy_from_slice(&bgq);
                    *g = bg_grey;
                } else {
                    emit(px, g, [c[0], c[1], c[2]]);
                }
            }
        }
        Some(nz) => {
            for (((&p, c), px), g) in pixels {
                let v = if p == NO_PRIMITIVE {
                    bg
                } else {
                    [c[0], c[1], c[2]]
                };
                emit(px, g, nz.add(v));
            }
        }
    }
}

/// Quantises one colour into its RGB bytes and its luma.
#[inline]
fn emit(px: &mut [u8], g: &mut u8, v: [f32; 3]) {
    let (r, gg, b) = (quantise(v[0]), quantise(v[1]), quantise(v[2]));
    px[0] = r;
    px[1] = gg;
    px[2] = b;
    *g = luma(r, gg, b);
}

/// Sensor noise of a look: one grey deviate per pixel shared by the channels, plus (with
/// `noise_chroma`) three more whose luma is removed, so the grey noise stays `noise_sigma`.
struct PixelNoise {
    noise: Noise,
    sigma: f32,
    chroma: f32,
}

impl PixelNoise {
    /// `None` for a look without noise.
    fn new(look: &Appearance) -> Option<PixelNoise> {
        if look.noise_sigma.is_nan() || look.noise_sigma <= 0.0 {
            return None;
        }
        let sigma = look.noise_sigma;
        let chroma = if look.noise_chroma > 0.0 {
            look.noise_chroma * sigma
        } else {
            0.0
        };
        Some(PixelNoise {
            noise: Noise::new(look.noise_seed),
            sigma,
            chroma,
        })
    }

    #[inline(always)]
    fn add(&mut self, mut v: [f32; 3]) -> [f32; 3] {
        let g = self.sigma * self.noise.deviate();
        if self.chroma > 0.0 {
            let raw = self.noise.uniform3();
            let l = crate::compose::luma_f32(raw);
            for (x, r) in v.iter_mut().zip(raw) {
                *x += g + self.chroma * (r - l);
            }
        } else {
            for x in v.iter_mut() {
                *x += g;
            }
        }
        v
    }
}

/// Quantises the colour of every pixel (with sensor noise) into `rgb`, and its luma into
/// `grey`.
fn write_out(out: &mut Frame, look: &Appearance, lin: &[f32]) {
    let n = out.width * out.height;
    let mut noise = PixelNoise::new(look);
    let pixels = lin[..3 * n]
        .chunks_exact(3)
        .zip(out.rgb[..3 * n].chunks_exact_mut(3))
        .zip(out.grey[..n].iter_mut());
    for ((c, px), g) in pixels {
        let v = [c[0], c[1], c[2]];
        let v = match &mut noise {
            Some(nz) => nz.add(v),
            None => v,
        };
        emit(px, g, v);
    }
}

/// The image of a capsule lies inside this stadium: all points within `r` pixels of the
/// segment `a`–`b`. Tracing only its row spans, not the whole bounding box, halves the work
/// for fingers lying diagonally in the image.
struct Stadium {
    a: [f32; 2],
    b: [f32; 2],
    r: f32,
}

impl Stadium {
    /// The x interval of row centre `y` inside the stadium (a convex set, so one interval:
    /// the union of the two end discs and the band along the segment).
    fn row_span(&self, y: f32) -> Option<(f32, f32)> {
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for c in [self.a, self.b] {
            let dy = y - c[1];
            let q = self.r * self.r - dy * dy;
            if q >= 0.0 {
                let dx = q.sqrt();
                lo = lo.min(c[0] - dx);
                hi = hi.max(c[0] + dx);
            }
        }
        let (ex, ey) = (self.b[0] - self.a[0], self.b[1] - self.a[1]);
        let len = (ex * ex + ey * ey).sqrt();
        if len > 1e-6 {
            let (ux, uy) = (ex / len, ey / len);
            let dy = y - self.a[1];
            // Along the segment: 0 ≤ ux·dx + uy·dy ≤ len; across it: |ux·dy − uy·dx| ≤ r,
            // with dx = x − a.x. Each is an interval in dx (or all / nothing).
            let along = slab(ux, uy * dy, 0.0, len);
            let across = slab(-uy, ux * dy, -self.r, self.r);
            if let (Some(p), Some(q)) = (along, across) {
                let (l, h) = (p.0.max(q.0), p.1.min(q.1));
                if l <= h {
                    lo = lo.min(self.a[0] + l);
                    hi = hi.max(self.a[0] + h);
                }
            }
        }
        (lo <= hi).then_some((lo, hi))
    }
}

/// Values of `t` with `lo ≤ k·t + c ≤ hi`, as an interval (unbounded when `k` is 0 and the
/// constant satisfies it).
fn slab(k: f32, c: f32, lo: f32, hi: f32) -> Option<(f32, f32)> {
    if k.abs() < 1e-9 {
        return (c >= lo && c <= hi).then_some((f32::NEG_INFINITY, f32::INFINITY));
    }
    let (t0, t1) = ((lo - c) / k, (hi - c) / k);
    Some((t0.min(t1), t0.max(t1)))
}

/// Prepared primitive, its clamped pixel bounding box `[x0, y0, x1, y1)` and, for capsules,
/// the stadium bounding its image; `None` when degenerate or entirely outside the image.
fn prepare(
    shape: &PrimitiveShape,
    cam: &Pinhole,
    w: usize,
    h: usize,
) -> Option<(Prepared, [usize; 4], Option<Stadium>)> {
    let fpx = cam.pixel_scale();
    let (prep, lo, hi, stadium) = match *shape {
        PrimitiveShape::Capsule { a, b, radius } => {
            if !positive(radius) {
                return None;
            }
            let za = cam.depth(a);
            let zb = cam.depth(b);
            let zmin = za.min(zb) - radius;
            let pa = cam.project(a)?;
            let pb = cam.project(b)?;
            if !positive(zmin) {
                return None;
            }
            // A sphere of radius r at depth z projects within f·r/(z−r) of its centre's
            // image (≈ 3 % more off-axis in a 15° field: hence the 1.05).
            let rp = 1.05 * fpx * radius / zmin + 1.0;
            let lo = [pa[0].min(pb[0]) - rp, pa[1].min(pb[1]) - rp];
            let hi = [pa[0].max(pb[0]) + rp, pa[1].max(pb[1]) + rp];
            let mid = a.lerp(b, 0.5);
            let ba = b - a;
            (
                Prepared::Capsule {
                    mid,
                    pa: a - mid,
                    pb: b - mid,
                    ba,
                    baba: ba.dot(ba),
                    r2: radius * radius,
                    inv_r: 1.0 / radius,
                },
                lo,
                hi,
                Some(Stadium {
                    a: pa,
                    b: pb,
                    r: rp,
                }),
            )
        }
        PrimitiveShape::RoundCone { a, b, ra, rb } => {
            if !(positive(ra) && positive(rb)) {
                return None;
            }
            let ba = b - a;
            let l = ba.length();
            let rmax = ra.max(rb);
            // (Written so that a NaN length also takes this branch.)
            let proper = l > (ra - rb).abs() + 1e-4 * rmax;
            if !proper {
                // One sphere holds the other (or the axis is NaN): the bigger sphere, traced
                // as a capsule of zero length.
                let c = if ra >= rb { a } else { b };
                return prepare(
                    &PrimitiveShape::Capsule {
                        a: c,
                        b: c,
                        radius: rmax,
                    },
                    cam,
                    w,
                    h,
                );
            }
            let za = cam.depth(a);
            let zb = cam.depth(b);
            let zmin = za.min(zb) - rmax;
            let pa = cam.project(a)?;
            let pb = cam.project(b)?;
            if !positive(zmin) {
                return None;
            }
            // The round cone is the convex hull of its two spheres, so its image lies inside
            // the convex hull of theirs: the stadium of the larger radius bounds it.
            let rp = 1.05 * fpx * rmax / zmin + 1.0;
            let lo = [pa[0].min(pb[0]) - rp, pa[1].min(pb[1]) - rp];
            let hi = [pa[0].max(pb[0]) + rp, pa[1].max(pb[1]) + rp];
            let mid = a.lerp(b, 0.5);
            let sn = (ra - rb) / l;
            let c2 = 1.0 - sn * sn;
            (
                Prepared::RoundCone {
                    mid,
                    pa: a - mid,
                    pb: b - mid,
                    u: ba * (1.0 / l),
                    s: sn,
                    c2,
                    band: l * c2,
                    ra,
                    ra2: ra * ra,
                    rb2: rb * rb,
                    inv_ra: 1.0 / ra,
                    inv_rb: 1.0 / rb,
                },
                lo,
                hi,
                Some(Stadium {
                    a: pa,
                    b: pb,
                    r: rp,
                }),
            )
        }
        PrimitiveShape::Ellipsoid {
            centre,
            axes,
            radii,
        } => {
            if !(positive(radii.x) && positive(radii.y) && positive(radii.z)) {
                return None;
            }
            // World axis-aligned box of the ellipsoid: half extent along axis i is
            // sqrt(Σ_j (axis_j[i]·r_j)²). Its 8 projected corners bound the image.
            let cols = [
                axes.cols[0] * radii.x,
                axes.cols[1] * radii.y,
                axes.cols[2] * radii.z,
            ];
            let ext = |f: fn(Vec3) -> f32| {
                let (a, b, c) = (f(cols[0]), f(cols[1]), f(cols[2]));
                (a * a + b * b + c * c).sqrt()
            };
            let e = Vec3::new(ext(|v| v.x), ext(|v| v.y), ext(|v| v.z));
            let mut lo = [f32::INFINITY; 2];
            let mut hi = [f32::NEG_INFINITY; 2];
            for k in 0..8 {
                let sx = if k & 1 == 0 { -e.x } else { e.x };
                let sy = if k & 2 == 0 { -e.y } else { e.y };
                let sz = if k & 4 == 0 { -e.z } else { e.z };
                let p = cam.project(centre + Vec3::new(sx, sy, sz))?;
                lo = [lo[0].min(p[0]), lo[1].min(p[1])];
                hi = [hi[0].max(p[0]), hi[1].max(p[1])];
            }
            (
                Prepared::Ellipsoid {
                    mid: centre,
                    rows: [
                        axes.cols[0] * (1.0 / radii.x),
                        axes.cols[1] * (1.0 / radii.y),
                        axes.cols[2] * (1.0 / radii.z),
                    ],
                },
                [lo[0] - 1.0, lo[1] - 1.0],
                [hi[0] + 1.0, hi[1] + 1.0],
                None,
            )
        }
    };
    // `as usize` saturates (NaN → 0): a bad box is empty, never out of bounds.
    let x0 = lo[0].floor().max(0.0) as usize;
    let y0 = lo[1].floor().max(0.0) as usize;
    let x1 = (hi[0].ceil().max(0.0) as usize).min(w);
    let y1 = (hi[1].ceil().max(0.0) as usize).min(h);
    if x0 >= x1 || y0 >= y1 {
        return None;
    }
    Some((prep, [x0, y0, x1, y1], stadium))
}

/// Nearest hit of the ray `o + t·d` with `dd = d·d` (coordinates relative to the primitive's
/// `mid`): `(t, unit normal)`.
#[inline]
fn intersect(p: &Prepared, o: Vec3, d: Vec3, dd: f32) -> Option<(f32, Vec3)> {
    match *p {
        Prepared::Capsule {
            pa,
            pb,
            ba,
            baba,
            r2,
            inv_r,
            ..
        } => {
            // Inigo Quilez's capsule intersection, generalised to a non-unit direction.
            let oa = o - pa;
            let bard = ba.dot(d);
            let baoa = ba.dot(oa);
            let rdoa = d.dot(oa);
            let oaoa = oa.dot(oa);
            let a = baba * dd - bard * bard;
            let b = baba * rdoa - baoa * bard;
            let c = baba * oaoa - baoa * baoa - r2 * baba;
            let hh = b * b - a * c;
            if hh < 0.0 {
                // Misses the infinite cylinder, hence the capsule.
                return None;
            }
            let mut which_cap = 0u8; // 0: both, 1: a, 2: b
            if a > 1e-6 * baba * dd {
                let t = (-b - hh.sqrt()) / a;
                let y = baoa + t * bard;
                if y > 0.0 && y < baba {
                    let n = (oa + d * t - ba * (y / baba)) * inv_r;
                    return Some((t, n));
                }
                which_cap = if y <= 0.0 { 1 } else { 2 };
            }
            let sphere = |oc: Vec3| {
                let b = d.dot(oc);
                let c = oc.dot(oc) - r2;
                let h = b * b - dd * c;
                if h > 0.0 {
                    let t = (-b - h.sqrt()) / dd;
                    Some((t, (oc + d * t) * inv_r))
                } else {
                    None
                }
            };
            match which_cap {
                1 => sphere(oa),
                2 => sphere(o - pb),
                _ => match (sphere(oa), sphere(o - pb)) {
                    (Some(x), Some(y)) => Some(if y.0 < x.0 { y } else { x }),
                    (x, None) => x,
                    (None, y) => y,
                },
            }
        }
        Prepared::RoundCone {
            pa,
            pb,
            u,
            s,
            c2,
            band,
            ra,
            ra2,
            rb2,
            inv_ra,
            inv_rb,
            ..
        } => {
            // Inigo Quilez's round-cone intersection with a unit axis and a non-unit ray. The
            // conical band is the quadric c2·|q|² − (u·q)² + 2·s·ra·(u·q) − ra² = 0 (q = point
            // − pa) between the tangent circles, where y = u·q − ra·s lies in (0, band).
            let oa = o - pa;
            let m1 = u.dot(oa);
            let m2 = u.dot(d);
            let m3 = d.dot(oa);
            let m5 = oa.dot(oa);
            let k2 = c2 * dd - m2 * m2;
            let k1 = c2 * m3 - m1 * m2 + m2 * s * ra;
            let k0 = c2 * m5 - m1 * m1 + 2.0 * m1 * s * ra - ra2;
            let hh = k1 * k1 - k0 * k2;
            if hh < 0.0 && k2 >= 0.0 {
                // Stays outside the infinite cone, which holds both spheres.
                return None;
            }
            // (hh < 0 with k2 < 0: the ray runs inside the cone, nearly along its axis, and
            // can only meet the caps.)
            let sq = hh.max(0.0).sqrt();
            let mut best: Option<(f32, Vec3)> = None;
            let body = |t: f32| {
                let y = m1 - ra * s + t * m2;
                (y > 0.0 && y < band).then(|| (t, ((oa + d * t) * c2 - u * y).normalized()))
            };
            if hh < 0.0 {
                // Inside the cone all along: only the caps.
            } else if k2 > 1e-6 * dd {
                // The ray crosses one nappe: the nearer root is where it enters the cone, so
                // on the band it is the entry into the (convex) round cone.
                if let Some(hit) = body((-k1 - sq) / k2) {
                    return Some(hit);
                }
            } else if k2.abs() > 1e-12 * dd {
                // Nearly along the axis: either root may be on the band.
                for t in [(-k1 - sq) / k2, (-k1 + sq) / k2] {
                    if let Some(hit) = body(t) {
                        if best.is_none_or(|b| hit.0 < b.0) {
                            best = Some(hit);
                        }
                    }
                }
            }
            // Otherwise the entry (if any) is on a cap: the nearer sphere entry.
            let mut sphere = |oc: Vec3, r2: f32, inv_r: f32| {
                let b = d.dot(oc);
                let c = oc.dot(oc) - r2;
                let h = b * b - dd * c;
                if h > 0.0 {
                    let t = (-b - h.sqrt()) / dd;
                    if best.is_none_or(|x| t < x.0) {
                        best = Some((t, (oc + d * t) * inv_r));
                    }
                }
            };
            sphere(oa, ra2, inv_ra);
            sphere(o - pb, rb2, inv_rb);
            best
        }
        Prepared::Ellipsoid { rows, .. } => {
            let lo = Vec3::new(rows[0].dot(o), rows[1].dot(o), rows[2].dot(o));
            let ld = Vec3::new(rows[0].dot(d), rows[1].dot(d), rows[2].dot(d));
            let a = ld.dot(ld);
            let b = lo.dot(ld);
            let c = lo.dot(lo) - 1.0;
            let hh = b * b - a * c;
            if hh < 0.0 || !positive(a) {
                return None;
            }
            let t = (-b - hh.sqrt()) / a;
            let q = lo + ld * t;
            // Gradient of |M x|² is Mᵀ M x: rows scaled by the local point.
            let n = (rows[0] * q.x + rows[1] * q.y + rows[2] * q.z).normalized();
            Some((t, n))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hand_model::Primitive;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Sphere tracing of the exact signed distance: `Some(t)` at the first surface point along
    /// `o + t·d` (unit `d`), `None` on a clear miss, `Err(())` when the ray grazes the surface
    /// too closely to tell.
    fn march(shape: &PrimitiveShape, o: Vec3, d: Vec3, t_max: f32) -> Result<Option<f32>, ()> {
        let mut t = 0.0;
        let mut closest = f32::INFINITY;
        for _ in 0..20_000 {
            let dist = shape.signed_distance(o + d * t);
            if dist < 1e-4 {
                return Ok(Some(t));
            }
            closest = closest.min(dist);
            t += dist;
            if t > t_max {
                return if closest > 0.02 { Ok(None) } else { Err(()) };
            }
        }
        Err(())
    }

    fn random_cone(rng: &mut ChaCha8Rng) -> PrimitiveShape {
        let mut v = |s: f32| {
            Vec3::new(
                s * (rng.random::<f32>() - 0.5),
                s * (rng.random::<f32>() - 0.5),
                s * (rng.random::<f32>() - 0.5),
            )
        };
        let a = v(40.0);
        let b = a + v(60.0);
        let ra = 2.0 + 12.0 * rng.random::<f32>();
        let rb = 2.0 + 12.0 * rng.random::<f32>();
        PrimitiveShape::RoundCone { a, b, ra, rb }
    }

    #[test]
    fn round_cone_intersection_matches_a_brute_force_ray_march() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let cam = Pinhole::new(Vec3::ZERO, 200.0, 40.0, 64, 64, [0.0; 2], 1.0, 0.0, false);
        let (mut hits, mut misses, mut grazing) = (0, 0, 0);
        for _ in 0..400 {
            let shape = random_cone(&mut rng);
            let Some((prep, _, _)) = prepare(&shape, &cam, 64, 64) else {
                continue;
            };
            let mid = prep_mid(&prep);
            for _ in 0..40 {
                // Rays from random points around the cone toward random points near it, most
                // of them nearly along its axis or grazing it, some through it.
                let o = Vec3::new(
                    150.0 * (rng.random::<f32>() - 0.5),
                    150.0 * (rng.random::<f32>() - 0.5),
                    150.0 * (rng.random::<f32>() - 0.5),
                );
                let (a, b) = match shape {
                    PrimitiveShape::RoundCone { a, b, .. } => (a, b),
                    _ => unreachable!(),
                };
                let aim = a.lerp(b, 1.4 * rng.random::<f32>() - 0.2)
                    + Vec3::new(
                        30.0 * (rng.random::<f32>() - 0.5),
                        30.0 * (rng.random::<f32>() - 0.5),
                        30.0 * (rng.random::<f32>() - 0.5),
                    );
                // Every fourth ray runs nearly along the axis (inside the cone's half angle),
                // from either end.
                let (o, aim) = if rng.random::<f32>() < 0.25 {
                    let (from, to) = if rng.random::<bool>() { (a, b) } else { (b, a) };
                    let u = (to - from).normalized();
                    let jitter = Vec3::new(
                        6.0 * (rng.random::<f32>() - 0.5),
                        6.0 * (rng.random::<f32>() - 0.5),
                        6.0 * (rng.random::<f32>() - 0.5),
                    );
                    (from - u * 60.0 + jitter, to + jitter * 0.5)
                } else {
                    (o, aim)
                };
                if shape.signed_distance(o) <= 0.0 {
                    continue;
                }
                let du = (aim - o).normalized();
                // The renderer's rays are unnormalised: scale the direction by 1.7.
                let d = du * 1.7;
                let got = intersect(&prep, o - mid, d, d.dot(d)).filter(|h| h.0 > 0.0);
                match march(&shape, o, du, 400.0) {
                    Err(()) => grazing += 1,
                    Ok(None) => {
                        misses += 1;
                        assert!(
                            got.is_none(),
                            "{shape:?} {o:?} {du:?}: hit {got:?}, march missed"
                        );
                    }
                    Ok(Some(t)) => {
                        hits += 1;
                        let (tg, n) = got.unwrap_or_else(|| {
                            panic!("{shape:?} {o:?} {du:?}: march hit at {t}, intersect missed")
                        });
                        let tg = tg * 1.7;
                        // The march stops 1e-4 mm short of the surface, which a grazing ray
                        // reaches only much further on; the hit itself must be on the skin.
                        let grazing_slack = 2e-4 / n.dot(du).abs().max(1e-3);
                        assert!(
                            tg > t - 0.005 && tg < t + 0.005 + grazing_slack,
                            "{shape:?}: t {tg} vs {t}"
                        );
                        assert!(shape.signed_distance(o + du * tg).abs() < 5e-3);
                        // The normal is the gradient of the distance at the hit.
                        let p = o + du * tg;
                        let e = 1e-2;
                        let g = Vec3::new(
                            shape.signed_distance(p + Vec3::X * e)
                                - shape.signed_distance(p - Vec3::X * e),
                            shape.signed_distance(p + Vec3::Y * e)
                                - shape.signed_distance(p - Vec3::Y * e),
                            shape.signed_distance(p + Vec3::Z * e)
                                - shape.signed_distance(p - Vec3::Z * e),
                        )
                        .normalized();
                        assert!(g.dot(n) > 0.99, "{shape:?}: normal {n:?} vs {g:?}");
                        assert!((n.length() - 1.0).abs() < 1e-3);
                    }
                }
            }
        }
        assert!(
            hits > 2000 && misses > 2000,
            "{hits} hits, {misses} misses, {grazing} grazing"
        );
    }

    #[test]
    fn round_cone_bounds_hold_its_whole_image_and_depth_is_the_ray_parameter() {
        // A skeleton whose only visible primitive is one round cone, rendered through the
        // bounded tracer, against every pixel of the frame tested without any bound.
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let renderer = Renderer::new(RenderConfig::default());
        let look = Appearance::database();
        let cam = renderer.pinhole(&look);
        let (ax, ay) = cam.ray_basis();
        let base = forward_kinematics(&HandPose::ZERO, &HandShape::default());
        for k in 0..24 {
            let mut shape = random_cone(&mut rng);
            if let PrimitiveShape::RoundCone { a, b, .. } = &mut shape {
                // Near the camera's target, some pointing at the camera.
                let off = Vec3::new(0.0, 88.0, 0.0);
                *a = *a + off;
                *b = if k % 4 == 0 {
                    *a + Vec3::Z * 30.0 + Vec3::X * (k as f32 * 0.1)
                } else {
                    *b + off
                };
            }
            let mut sk = base.clone();
            for p in sk.primitives.iter_mut() {
                *p = Primitive {
                    shape: PrimitiveShape::Capsule {
                        a: Vec3::ZERO,
                        b: Vec3::ZERO,
                        radius: 0.0,
                    },
                    segment: Segment::Forearm,
                };
            }
            sk.primitives[3].shape = shape;
            let mut f = Frame::new(0, 0);
            renderer.render_skeleton_into(&sk, &look, &mut f);
            let (prep, _, _) = prepare(&shape, &cam, f.width, f.height).unwrap();
            let rel_eye = cam.eye - prep_mid(&prep);
            let mut n = 0;
            for y in 0..f.height {
                for x in 0..f.width {
                    let px = x as f32 + 0.5 - cam.centre[0];
                    let py = cam.centre[1] - (y as f32 + 0.5);
                    let d = cam.forward + ax * px + ay * py;
                    let t0 = -rel_eye.dot(d) / d.dot(d);
                    let hit = intersect(&prep, rel_eye + d * t0, d, d.dot(d));
                    let i = y * f.width + x;
                    assert_eq!(hit.is_some(), f.prim[i] == 3, "{k}: pixel {x},{y}");
                    if let Some((t, _)) = hit {
                        let t = t0 + t;
                        n += 1;
                        // Depth along the view axis is the ray parameter (unit forward part).
                        assert!((t - f.depth[i]).abs() < 0.05, "{t} vs {}", f.depth[i]);
                    }
                }
            }
            assert!(n > 50, "{k}: {n} pixels");
        }
    }
}
