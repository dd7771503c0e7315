//! Small fixed-size vector and rotation types (plain `f32`, `libm` trigonometry).
//!
//! Kept here rather than pulling in a linear-algebra crate: the hand needs only 3-vectors and
//! 3×3 rotations, and owning the arithmetic keeps every result bit-reproducible.

use serde::{Deserialize, Serialize};

/// A 3-vector in millimetres (positions) or a unitless direction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vec3 {
    /// X: radial (toward the thumb) in the hand frame.
    pub x: f32,
    /// Y: toward the middle-finger MCP in the hand frame.
    pub y: f32,
    /// Z: palmar (toward the camera) in the hand frame.
    pub z: f32,
}

impl Vec3 {
    /// The zero vector.
    pub const ZERO: Vec3 = Vec3::new(0.0, 0.0, 0.0);
    /// Unit X.
    pub const X: Vec3 = Vec3::new(1.0, 0.0, 0.0);
    /// Unit Y.
    pub const Y: Vec3 = Vec3::new(0.0, 1.0, 0.0);
    /// Unit Z.
    pub const Z: Vec3 = Vec3::new(0.0, 0.0, 1.0);

    /// A vector from its components.
    pub const fn new(x: f32, y: f32, z: f32) -> Vec3 {
        Vec3 { x, y, z }
    }
    /// Dot product.
    #[inline]
    pub fn dot(self, o: Vec3) -> f32 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product.
    #[inline]
    pub fn cross(self, o: Vec3) -> Vec3 {
        Vec3::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    /// Euclidean length.
    #[inline]
    pub fn length(self) -> f32 {
        // IEEE square root is correctly rounded: identical on every platform, unlike trig.
        self.dot(self).sqrt()
    }
    /// Distance to another point.
    #[inline]
    pub fn distance(self, o: Vec3) -> f32 {
        (self - o).length()
    }
    /// This vector scaled to unit length (the zero vector stays zero).
    #[inline]
    pub fn normalized(self) -> Vec3 {
        let l = self.length();
        if l > 0.0 { self * (1.0 / l) } else { self }
    }
    /// Component-wise minimum.
    #[inline]
    pub fn min(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x.min(o.x), self.y.min(o.y), self.z.min(o.z))
    }
    /// Component-wise maximum.
    #[inline]
    pub fn max(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x.max(o.x), self.y.max(o.y), self.z.max(o.z))
    }
    /// Linear interpolation `self + (o - self) * t`.
    #[inline]
    pub fn lerp(self, o: Vec3, t: f32) -> Vec3 {
        self + (o - self) * t
    }
    /// True when every component is finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
}

impl std::ops::Add for Vec3 {
    type Output = Vec3;
    #[inline]
    fn add(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl std::ops::Sub for Vec3 {
    type Output = Vec3;
    #[inline]
    fn sub(self, o: Vec3) -> Vec3 {
        Vec3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl std::ops::Mul<f32> for Vec3 {
    type Output = Vec3;
    #[inline]
    fn mul(self, s: f32) -> Vec3 {
        Vec3::new(self.x * s, self.y * s, self.z * s)
    }
}
impl std::ops::Neg for Vec3 {
    type Output = Vec3;
    #[inline]
    fn neg(self) -> Vec3 {
        Vec3::new(-self.x, -self.y, -self.z)
    }
}

/// A 3×3 matrix stored as three columns; used for rotations.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mat3 {
    /// The columns: images of the unit X, Y and Z axes.
    pub cols: [Vec3; 3],
}

impl Mat3 {
    /// The identity.
    pub const IDENTITY: Mat3 = Mat3 {
        cols: [Vec3::X, Vec3::Y, Vec3::Z],
    };

    /// Rotation about X by `deg` degrees (turns +Y toward +Z: flexion).
    pub fn rot_x(deg: f32) -> Mat3 {
        let (s, c) = sin_cos_deg(deg);
        Mat3 {
            cols: [Vec3::X, Vec3::new(0.0, c, s), Vec3::new(0.0, -s, c)],
        }
    }
    /// Rotation about Y by `deg` degrees (turns +Z toward +X).
    pub fn rot_y(deg: f32) -> Mat3 {
        let (s, c) = sin_cos_deg(deg);
        Mat3 {
            cols: [Vec3::new(c, 0.0, -s), Vec3::Y, Vec3::new(s, 0.0, c)],
        }
    }
    /// Rotation about Z by `deg` degrees (turns +X toward +Y).
    pub fn rot_z(deg: f32) -> Mat3 {
        let (s, c) = sin_cos_deg(deg);
        Mat3 {
            cols: [Vec3::new(c, s, 0.0), Vec3::new(-s, c, 0.0), Vec3::Z],
        }
    }
    /// Matrix × vector.
    #[inline]
    pub fn mul_vec(&self, v: Vec3) -> Vec3 {
        self.cols[0] * v.x + self.cols[1] * v.y + self.cols[2] * v.z
    }
    /// Transpose × vector (the inverse for a rotation).
    #[inline]
    pub fn tmul_vec(&self, v: Vec3) -> Vec3 {
        Vec3::new(
            self.cols[0].dot(v),
            self.cols[1].dot(v),
            self.cols[2].dot(v),
        )
    }
    /// Matrix product `self · o`.
    pub fn mul(&self, o: &Mat3) -> Mat3 {
        Mat3 {
            cols: [
                self.mul_vec(o.cols[0]),
                self.mul_vec(o.cols[1]),
                self.mul_vec(o.cols[2]),
            ],
        }
    }
}

/// Sine and cosine of an angle in degrees, through `libm` so every platform agrees.
#[inline]
pub fn sin_cos_deg(deg: f32) -> (f32, f32) {
    let r = deg * (std::f32::consts::PI / 180.0);
    (libm::sinf(r), libm::cosf(r))
}

/// A rigid transform: rotation then translation (`p ↦ rot·p + origin`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame3 {
    /// Orientation: the columns are the local axes in the parent frame.
    pub rot: Mat3,
    /// Position of the local origin in the parent frame.
    pub origin: Vec3,
}

impl Frame3 {
    /// The identity transform.
    pub const IDENTITY: Frame3 = Frame3 {
        rot: Mat3::IDENTITY,
        origin: Vec3::ZERO,
    };
    /// Maps a local point to the parent frame.
    #[inline]
    pub fn point(&self, p: Vec3) -> Vec3 {
        self.rot.mul_vec(p) + self.origin
    }
    /// Maps a local direction to the parent frame.
    #[inline]
    pub fn dir(&self, d: Vec3) -> Vec3 {
        self.rot.mul_vec(d)
    }
    /// Composition: `self ∘ child` (child expressed in self's local frame).
    pub fn then(&self, child: &Frame3) -> Frame3 {
        Frame3 {
            rot: self.rot.mul(&child.rot),
            origin: self.point(child.origin),
        }
    }
    /// This frame rotated locally by `r` (about its own origin).
    pub fn rotated(&self, r: &Mat3) -> Frame3 {
        Frame3 {
            rot: self.rot.mul(r),
            origin: self.origin,
        }
    }
    /// This frame moved along its own +Y axis by `len`.
    pub fn advanced(&self, len: f32) -> Frame3 {
        Frame3 {
            rot: self.rot,
            origin: self.origin + self.rot.cols[1] * len,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotations_turn_the_documented_axes() {
        let y = Mat3::rot_x(90.0).mul_vec(Vec3::Y);
        assert!((y.z - 1.0).abs() < 1e-6 && y.y.abs() < 1e-6);
        let z = Mat3::rot_y(90.0).mul_vec(Vec3::Z);
        assert!((z.x - 1.0).abs() < 1e-6);
        let x = Mat3::rot_z(90.0).mul_vec(Vec3::X);
        assert!((x.y - 1.0).abs() < 1e-6);
        let m = Mat3::rot_x(30.0).mul(&Mat3::rot_z(40.0));
        let v = Vec3::new(0.3, -2.0, 5.0);
        let back = m.tmul_vec(m.mul_vec(v));
        assert!(back.distance(v) < 1e-5);
    }
}
