//! The pinhole camera, with the image-plane similarity (shift, scale, in-plane rotation,
//! mirror) of an [`Appearance`](crate::Appearance) folded into its intrinsics, so a
//! transformed image is ray-cast directly rather than resampled.

use hand_model::{Vec3, geom::sin_cos_deg};

/// A pinhole camera looking along −Z at the hand (palm side).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinhole {
    /// Centre of projection, world mm.
    pub eye: Vec3,
    /// Unit viewing direction.
    pub forward: Vec3,
    /// Unit image-right direction before the in-plane transform.
    pub right: Vec3,
    /// Unit image-up direction before the in-plane transform.
    pub up: Vec3,
    /// Principal point, pixels (x right, y down), after shift.
    pub centre: [f32; 2],
    /// 2×2 map from normalised camera coordinates (x/z, y/z, y up) to pixel offsets
    /// (x right, y up): focal length × scale × rotation × mirror. Row-major.
    pub k: [f32; 4],
    /// Its inverse.
    pub k_inv: [f32; 4],
}

impl Pinhole {
    /// A camera at `distance` mm in front of `target` (+Z side), vertical field of view
    /// `fov_y_deg` over `height` pixels, then the image-plane similarity.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        target: Vec3,
        distance: f32,
        fov_y_deg: f32,
        width: usize,
        height: usize,
        shift: [f32; 2],
        scale: f32,
        rotation_deg: f32,
        mirror: bool,
    ) -> Pinhole {
        let (s_half, c_half) = sin_cos_deg(0.5 * fov_y_deg);
        let f = 0.5 * height as f32 * c_half / s_half;
        let (s, c) = sin_cos_deg(rotation_deg);
        let m = if mirror { -1.0 } else { 1.0 };
        let fs = f * scale;
        // K = fs · Rot(θ) · diag(m, 1)
        let k = [fs * c * m, -fs * s, fs * s * m, fs * c];
        let det = k[0] * k[3] - k[1] * k[2];
        let inv_det = if det != 0.0 { 1.0 / det } else { 0.0 };
        let k_inv = [
            k[3] * inv_det,
            -k[1] * inv_det,
            -k[2] * inv_det,
            k[0] * inv_det,
        ];
        Pinhole {
            eye: target + Vec3::Z * distance,
            forward: -Vec3::Z,
            right: Vec3::X,
            up: Vec3::Y,
            centre: [
                0.5 * width as f32 + shift[0],
                0.5 * height as f32 + shift[1],
            ],
            k,
            k_inv,
        }
    }

    /// Depth of a point along the viewing direction, mm.
    #[inline]
    pub fn depth(&self, p: Vec3) -> f32 {
        (p - self.eye).dot(self.forward)
    }

    /// Pixel coordinates (x right, y down; pixel centres at +0.5) of a world point in front
    /// of the camera, or `None` if it is behind or at the eye.
    pub fn project(&self, p: Vec3) -> Option<[f32; 2]> {
        let q = p - self.eye;
        let z = q.dot(self.forward);
        if z <= 0.0 || !z.is_finite() {
            return None;
        }
        let xn = q.dot(self.right) / z;
        let yn = q.dot(self.up) / z;
        let u = self.k[0] * xn + self.k[1] * yn;
        let v = self.k[2] * xn + self.k[3] * yn;
        Some([self.centre[0] + u, self.centre[1] - v])
    }

    /// The (unnormalised, forward component 1) ray direction through pixel position
    /// `(x, y)` (continuous, x right, y down): `forward + ax·px + ay·py` with the returned
    /// vectors and `px = x − cx`, `py = cy − y`.
    pub fn ray_basis(&self) -> (Vec3, Vec3) {
        let ki = self.k_inv;
        let ax = self.right * ki[0] + self.up * ki[2];
        let ay = self.right * ki[1] + self.up * ki[3];
        (ax, ay)
    }

    /// The focal length in pixels times scale (the length of a 1 mm object at 1 mm depth).
    pub fn pixel_scale(&self) -> f32 {
        libm::sqrtf((self.k[0] * self.k[3] - self.k[1] * self.k[2]).abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_and_rays_agree() {
        let cam = Pinhole::new(
            Vec3::new(0.0, 85.0, 0.0),
            1000.0,
            15.0,
            320,
            240,
            [4.0, -3.0],
            1.1,
            12.0,
            true,
        );
        let (ax, ay) = cam.ray_basis();
        let p = Vec3::new(30.0, 120.0, 20.0);
        let [x, y] = cam.project(p).unwrap();
        let d = cam.forward + ax * (x - cam.centre[0]) + ay * (cam.centre[1] - y);
        // The ray through the projected pixel passes through the point.
        let q = p - cam.eye;
        let along = d.normalized() * q.dot(d.normalized());
        assert!(along.distance(q) < 1e-2, "{:?} {:?}", along, q);
        // 15° vertical field of view: the frame is 2·tan(7.5°)·1000 ≈ 263 mm tall.
        let plain = Pinhole::new(
            Vec3::ZERO,
            1000.0,
            15.0,
            320,
            240,
            [0.0; 2],
            1.0,
            0.0,
            false,
        );
        let top = plain.project(Vec3::new(0.0, 131.65, 0.0)).unwrap();
        assert!(top[1].abs() < 0.1, "{top:?}");
        // +X (the thumb side of a right hand) appears on the right of the image.
        assert!(plain.project(Vec3::X * 10.0).unwrap()[0] > 160.0);
        assert!(plain.project(Vec3::Z * 2000.0).is_none());
    }
}
