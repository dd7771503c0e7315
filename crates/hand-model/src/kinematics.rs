//! Forward kinematics: joint angles + hand shape → 3-D joint positions and the geometric
//! primitives (round cones, capsules and ellipsoids) a renderer draws.
//!
//! World frame (millimetres): origin at the wrist centre, +Y toward the middle-finger MCP,
//! +X radial (toward the thumb), +Z palmar. The forearm stays fixed along −Y; the wrist
//! rotates everything distal to it.

use serde::{Deserialize, Serialize};

use crate::geom::{Frame3, Mat3, Vec3};
use crate::joint::Joint;
use crate::pose::HandPose;
use crate::shape::{Digit, HandShape};

/// Number of skeleton points: the wrist, then four per digit (base, two joints, tip).
pub const POINT_COUNT: usize = 21;
/// Number of primitives in every skeleton (the layout is fixed, see [`Skeleton::primitives`]).
pub const PRIMITIVE_COUNT: usize = 28;

/// Thumb metacarpal at rest: angle radial from +Y in the palm plane, degrees.
pub const THUMB_REST_RADIAL: f32 = 15.0;
/// Thumb metacarpal at rest: palmar elevation, degrees.
pub const THUMB_REST_PALMAR: f32 = 15.0;
/// Thumb at rest: pronation about its own axis, degrees.
pub const THUMB_REST_PRONATION: f32 = 60.0;
/// Axial rotation of the thumb about its own axis per degree of opposition: without it the
/// swing toward the palm would turn the thumb's flexion plane dorsal, and the pad could not
/// meet the fingertips.
pub const THUMB_AXIAL_COUPLING: f32 = 0.7;
/// Fixed rest splay of the index, middle, ring and little fingers, degrees radial.
const FINGER_REST_SPLAY: [f32; 4] = [1.0, 0.0, -1.5, -4.0];
/// Share of the palm arch taken by the ring and little metacarpals.
const ARCH_SHARE: [f32; 4] = [0.0, 0.0, 0.5, 1.0];
/// Axial position of the MCP heads (fraction of HL), AnyBody convention.
const MCP_AXIAL: [f32; 4] = [0.447, 0.446, 0.409, 0.368];
/// Radio-ulnar position of the MCP heads (fraction of HB).
const MCP_RADIAL: [f32; 4] = [0.251, 0.0, -0.206, -0.402];
/// Radii of the finger metacarpals (fraction of HB) at their visible base and at the MCP
/// head: the outer heads reach HB/2 beyond the index and little joint centres.
const MC_BASE_RADIUS: [f32; 4] = [0.14, 0.13, 0.125, 0.13];
const MC_HEAD_RADIUS: [f32; 4] = [0.17, 0.155, 0.15, 0.168];
/// Radii of the finger phalanges (fractions of the breadth at the PIP joint) at their
/// proximal and distal ends: proximal, middle, distal. Each phalanx tapers, and each joint
/// (PIP, DIP) starts the next phalanx a little wider than the last one ended: the knuckle.
/// PIP breadth 1.0, distal breadth 0.85 (reference §4); the tip is 0.72.
pub const FINGER_RADII: [[f32; 2]; 3] = [[0.51, 0.46], [0.5, 0.4], [0.425, 0.36]];
/// Finger webs: how far along the proximal phalanx the web margin (the finger-base crease
/// on the palm side) lies, and the web's radius (fraction of the PIP breadth).
const WEB_HEIGHT: f32 = 0.3;
const WEB_RADIUS: f32 = 0.33;
/// The same for the thumb (fractions of its breadth at the IP joint): metacarpal (under the
/// thenar), proximal, distal.
pub const THUMB_RADII: [[f32; 2]; 3] = [[0.6, 0.52], [0.5, 0.45], [0.47, 0.39]];

/// Which rigid part of the hand a primitive belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Segment {
    /// The forearm and wrist (fixed).
    Forearm,
    /// The palm: palm body, thenar and hypothenar eminences, the finger metacarpals.
    Palm,
    /// A bone of a digit.
    Bone {
        /// Which digit.
        digit: Digit,
        /// Which bone of it.
        bone: Bone,
    },
}

/// Bones of a digit. The thumb has `Metacarpal`, `Proximal`, `Distal`; the fingers
/// `Proximal`, `Middle`, `Distal` (their metacarpals are part of [`Segment::Palm`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Bone {
    /// The thumb's metacarpal (moves at the CMC joint).
    Metacarpal,
    /// Proximal phalanx.
    Proximal,
    /// Middle phalanx (fingers only).
    Middle,
    /// Distal phalanx, ending at the tip.
    Distal,
}

impl Segment {
    /// The segment this one hangs from in the kinematic chain (none for the forearm).
    pub fn parent(self) -> Option<Segment> {
        match self {
            Segment::Forearm => None,
            Segment::Palm => Some(Segment::Forearm),
            Segment::Bone { digit, bone } => Some(match (digit, bone) {
                (_, Bone::Metacarpal) => Segment::Palm,
                (Digit::Thumb, Bone::Proximal) => Segment::Bone {
                    digit,
                    bone: Bone::Metacarpal,
                },
                (_, Bone::Proximal) => Segment::Palm,
                (Digit::Thumb, _) => Segment::Bone {
                    digit,
                    bone: Bone::Proximal,
                },
                (_, Bone::Middle) => Segment::Bone {
                    digit,
                    bone: Bone::Proximal,
                },
                (_, Bone::Distal) => Segment::Bone {
                    digit,
                    bone: Bone::Middle,
                },
            }),
        }
    }

    /// True when the two are the same segment or one is the other's parent: a renderer
    /// draws no internal contour between such primitives (the skin is continuous there).
    pub fn joined(self, other: Segment) -> bool {
        self == other || self.parent() == Some(other) || other.parent() == Some(self)
    }
}

/// The segment of every primitive id, in the fixed primitive order.
pub const PRIMITIVE_SEGMENTS: [Segment; PRIMITIVE_COUNT] = {
    const fn b(digit: Digit, bone: Bone) -> Segment {
        Segment::Bone { digit, bone }
    }
    [
        Segment::Forearm,
        Segment::Palm,
        Segment::Palm,
        Segment::Palm,
        Segment::Palm,
        Segment::Palm,
        Segment::Palm,
        Segment::Palm,
        Segment::Palm,
        b(Digit::Thumb, Bone::Metacarpal),
        b(Digit::Thumb, Bone::Proximal),
        b(Digit::Thumb, Bone::Distal),
        b(Digit::Index, Bone::Proximal),
        b(Digit::Index, Bone::Middle),
        b(Digit::Index, Bone::Distal),
        b(Digit::Middle, Bone::Proximal),
        b(Digit::Middle, Bone::Middle),
        b(Digit::Middle, Bone::Distal),
        b(Digit::Ring, Bone::Proximal),
        b(Digit::Ring, Bone::Middle),
        b(Digit::Ring, Bone::Distal),
        b(Digit::Little, Bone::Proximal),
        b(Digit::Little, Bone::Middle),
        b(Digit::Little, Bone::Distal),
        // The thumb web (first web space), bridging the index metacarpal and the thumb.
        Segment::Palm,
        // The webs between index and middle, middle and ring, ring and little finger.
        Segment::Palm,
        Segment::Palm,
        Segment::Palm,
    ]
};

/// True when primitives `a` and `b` (ids into [`Skeleton::primitives`]) belong to the same
/// segment or to parent and child; unknown ids are never joined.
pub fn primitives_joined(a: usize, b: usize) -> bool {
    match (PRIMITIVE_SEGMENTS.get(a), PRIMITIVE_SEGMENTS.get(b)) {
        (Some(x), Some(y)) => x.joined(*y),
        _ => false,
    }
}

/// The geometry of one primitive, in world millimetres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum PrimitiveShape {
    /// All points within `radius` of the segment `a`–`b`.
    Capsule {
        /// One end of the axis.
        a: Vec3,
        /// The other end of the axis.
        b: Vec3,
        /// Radius, mm.
        radius: f32,
    },
    /// A round cone: the convex hull of the sphere of radius `ra` about `a` and the sphere
    /// of radius `rb` about `b` (two spheres joined by their tangent cone). A capsule is the
    /// case `ra == rb`; a tapering phalanx has `ra > rb`.
    RoundCone {
        /// Centre of the first sphere.
        a: Vec3,
        /// Centre of the second sphere.
        b: Vec3,
        /// Radius at `a`, mm.
        ra: f32,
        /// Radius at `b`, mm.
        rb: f32,
    },
    /// An ellipsoid with semi-axes `radii` along the columns of `axes`.
    Ellipsoid {
        /// Centre.
        centre: Vec3,
        /// Orthonormal axes (columns).
        axes: Mat3,
        /// Semi-axis lengths along each column, mm.
        radii: Vec3,
    },
}

impl PrimitiveShape {
    /// Signed distance (mm) from `p` to the surface: negative inside. Exact for capsules and
    /// round cones; for ellipsoids a first-order estimate (exact on the surface and in its
    /// sign), enough for tests and for placing points on the skin.
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        match *self {
            PrimitiveShape::Capsule { a, b, radius } => PrimitiveShape::RoundCone {
                a,
                b,
                ra: radius,
                rb: radius,
            }
            .signed_distance(p),
            PrimitiveShape::RoundCone { a, b, ra, rb } => round_cone_distance(p, a, b, ra, rb),
            PrimitiveShape::Ellipsoid {
                centre,
                axes,
                radii,
            } => {
                let q = axes.tmul_vec(p - centre);
                let k0 = Vec3::new(q.x / radii.x, q.y / radii.y, q.z / radii.z).length();
                let k1 = Vec3::new(
                    q.x / (radii.x * radii.x),
                    q.y / (radii.y * radii.y),
                    q.z / (radii.z * radii.z),
                )
                .length();
                if k1 > 0.0 {
                    k0 * (k0 - 1.0) / k1
                } else {
                    -radii.x.min(radii.y).min(radii.z)
                }
            }
        }
    }
}

/// Exact signed distance to a round cone (spheres `ra` at `a`, `rb` at `b`): the distance
/// to the nearer of the two spheres where the nearest surface point is on a cap, else to the
/// tangent cone. Degenerate cones (one sphere inside the other) are the bigger sphere.
fn round_cone_distance(p: Vec3, a: Vec3, b: Vec3, ra: f32, rb: f32) -> f32 {
    let ba = b - a;
    let l = ba.length();
    let rr = ra - rb;
    if l <= rr.abs() {
        return if ra >= rb {
            p.distance(a) - ra
        } else {
            p.distance(b) - rb
        };
    }
    let u = ba * (1.0 / l);
    let pa = p - a;
    // Coordinates in the plane through the axis and p: along the axis (y) and radial (x).
    let y = pa.dot(u);
    let x = (pa - u * y).length();
    // The cone's generator makes the angle asin(rr / l) with the axis: the tangent points on
    // sphere a lie at axial offset ra·rr/l, on sphere b at l + rb·rr/l.
    let s = rr / l;
    let c = (1.0 - s * s).sqrt();
    // Project onto the generator's normal (c, s) in (x, y): distance to the cone's surface.
    // Position along the generator (direction (−s, c) in (x, y)): 0 at sphere a's tangent
    // point, l·c at sphere b's; beyond either end the nearest surface point is on that sphere.
    let along = -x * s + y * c;
    let len_gen = l * c;
    if along < 0.0 {
        p.distance(a) - ra
    } else if along > len_gen {
        p.distance(b) - rb
    } else {
        x * c + y * s - ra
    }
}

/// One drawable primitive and the segment it belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Primitive {
    /// Its geometry.
    pub shape: PrimitiveShape,
    /// The rigid part it moves with.
    pub segment: Segment,
}

/// The posed hand: skeleton points and primitives in world millimetres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Skeleton {
    /// The wrist centre (index 0), then for each digit in [`Digit::ALL`] order four points:
    /// base (thumb CMC / finger MCP), the next two joints, the tip (the MediaPipe layout).
    pub points: [Vec3; POINT_COUNT],
    /// Primitives in a fixed order whose segments are [`PRIMITIVE_SEGMENTS`]: forearm; palm
    /// body, heel of the palm, thenar, hypothenar, index…little metacarpals; thumb metacarpal,
    /// proximal, distal; then proximal, middle, distal of index, middle, ring, little; the
    /// thumb web; the three finger webs (index–middle, middle–ring, ring–little).
    pub primitives: [Primitive; PRIMITIVE_COUNT],
}

impl Skeleton {
    /// The wrist centre.
    pub fn wrist(&self) -> Vec3 {
        self.points[0]
    }
    /// Point `k` (0 = base, 1, 2 = joints, 3 = tip) of a digit.
    pub fn point(&self, digit: Digit, k: usize) -> Vec3 {
        self.points[1 + 4 * digit.index() + k.min(3)]
    }
    /// The tip of a digit.
    pub fn fingertip(&self, digit: Digit) -> Vec3 {
        self.point(digit, 3)
    }

    /// The whole hand and forearm moved rigidly by `f` (points and primitives alike): a
    /// view from elsewhere, e.g. the forearm turned about its long axis.
    pub fn transformed(&self, f: &Frame3) -> Skeleton {
        let mut out = self.clone();
        for p in out.points.iter_mut() {
            *p = f.point(*p);
        }
        for prim in out.primitives.iter_mut() {
            prim.shape = match prim.shape {
                PrimitiveShape::Capsule { a, b, radius } => PrimitiveShape::Capsule {
                    a: f.point(a),
                    b: f.point(b),
                    radius,
                },
                PrimitiveShape::RoundCone { a, b, ra, rb } => PrimitiveShape::RoundCone {
                    a: f.point(a),
                    b: f.point(b),
                    ra,
                    rb,
                },
                PrimitiveShape::Ellipsoid {
                    centre,
                    axes,
                    radii,
                } => PrimitiveShape::Ellipsoid {
                    centre: f.point(centre),
                    axes: f.rot.mul(&axes),
                    radii,
                },
            };
        }
        out
    }
}

/// Poses the hand: the kinematic chain of `docs/hand-model.md` §2.
///
/// Angles are used as given (clamp them first with [`crate::JointLimits::clamp`] if they may
/// be out of range); every finite input gives finite output.
pub fn forward_kinematics(pose: &HandPose, shape: &HandShape) -> Skeleton {
    let a = |j: Joint| pose.get(j);
    let hl = shape.hand_length;
    let hb = shape.hand_breadth;

    // Wrist: Rx(pitch)·Rz(yaw); yaw is radial-positive, and Rz turns +Y toward −X, hence −yaw.
    let wrist = Frame3 {
        rot: Mat3::rot_x(a(Joint::WristPitch)).mul(&Mat3::rot_z(-a(Joint::WristYaw))),
        origin: Vec3::ZERO,
    };

    let mut points = [Vec3::ZERO; POINT_COUNT];
    let placeholder = Primitive {
        shape: PrimitiveShape::Capsule {
            a: Vec3::ZERO,
            b: Vec3::ZERO,
            radius: 0.0,
        },
        segment: Segment::Forearm,
    };
    let mut prims = [placeholder; PRIMITIVE_COUNT];
    let mut set = |i: usize, shape: PrimitiveShape| {
        prims[i] = Primitive {
            shape,
            segment: PRIMITIVE_SEGMENTS[i],
        };
    };
    let ellipsoid = |f: &Frame3, centre: Vec3, axes: Mat3, radii: Vec3| PrimitiveShape::Ellipsoid {
        centre: f.point(centre),
        axes: f.rot.mul(&axes),
        radii,
    };

    points[0] = Vec3::ZERO;
    let t = shape.palm_thickness;
    // Forearm: fixed, leaving the bottom of any frame that shows the hand. A round cone from
    // the wrist (breadth 0.64·HB) widening toward the elbow (0.8·HB at 260 mm), its palmar
    // surface level with the wrist's (z ≈ 0.4·T) so the palm shows no step there.
    let (fore_a, fore_b) = (0.32 * hb, 0.40 * hb);
    let fore_x = -0.03 * hb;
    set(
        0,
        PrimitiveShape::RoundCone {
            a: Vec3::new(fore_x, -0.03 * hl, 0.4 * t - fore_a),
            b: Vec3::new(fore_x, -260.0, 0.4 * t - fore_b),
            ra: fore_a,
            rb: fore_b,
        },
    );

    // Palm arch: ring and little metacarpals rotate about a Y-parallel axis between the
    // middle and ring rays, cupping the ulnar side palmward (+Z).
    let arch_axis_x = -0.1 * hb;
    let arched = |share: f32| {
        let pivot = Vec3::new(arch_axis_x, 0.0, 0.0);
        let r = Mat3::rot_y(share * a(Joint::PalmArch));
        wrist.then(&Frame3 {
            rot: r,
            origin: pivot - r.mul_vec(pivot),
        })
    };

    // Palm body: a broad, flat ellipsoid giving the palm its smooth palmar surface; the
    // outline comes from the metacarpals, thenar and hypothenar around it.
    set(
        1,
        ellipsoid(
            &wrist,
            Vec3::new(-0.07 * hb, 0.27 * hl, 0.05 * t),
            Mat3::IDENTITY,
            Vec3::new(0.46 * hb, 0.235 * hl, 0.45 * t),
        ),
    );
    // The heel of the palm: wider than the wrist, filling the palm's proximal end.
    set(
        2,
        ellipsoid(
            &wrist,
            Vec3::new(-0.04 * hb, 0.12 * hl, 0.0),
            Mat3::IDENTITY,
            Vec3::new(0.39 * hb, 0.13 * hl, 0.45 * t),
        ),
    );
    // Hypothenar eminence: the ulnar edge of the palm, bulging a little beyond the line from
    // the wrist to the little finger's knuckle; it follows the palm arch.
    set(
        4,
        ellipsoid(
            &arched(0.6),
            Vec3::new(-0.31 * hb, 0.22 * hl, 0.05 * t),
            Mat3::rot_z(6.0),
            Vec3::new(0.17 * hb, 0.2 * hl, 0.42 * t),
        ),
    );

    // Fingers.
    let spreads = [
        a(Joint::MiddleIndexAbduction),
        0.0,
        -a(Joint::RingMiddleAbduction),
        -(a(Joint::RingMiddleAbduction) + a(Joint::LittleRingAbduction)),
    ];
    let flex = [
        [Joint::IndexMcp, Joint::IndexPip, Joint::IndexDip],
        [Joint::MiddleMcp, Joint::MiddlePip, Joint::MiddleDip],
        [Joint::RingMcp, Joint::RingPip, Joint::RingDip],
        [Joint::LittleMcp, Joint::LittlePip, Joint::LittleDip],
    ];
    let y_mid = MCP_AXIAL[1] * hl;
    let mut index_mc = (Vec3::ZERO, Vec3::ZERO);
    // Where each finger's web margin crosses its proximal phalanx, and the web's radius.
    let mut webs = [(Vec3::ZERO, 0.0f32); 4];
    for (f, digit) in Digit::FINGERS.iter().enumerate() {
        let ds = shape.digit(*digit);
        let base = arched(ARCH_SHARE[f]);
        let mcp_local = Vec3::new(
            MCP_RADIAL[f] * hb,
            y_mid + shape.mcp_arc * (MCP_AXIAL[f] * hl - y_mid),
            shape.arch_offsets[f],
        );
        let b = ds.breadth;
        // Metacarpal: from the carpus (rays converge toward the wrist) to the MCP head, which
        // is the knuckle of a fist and, with the outer two, the palm's edge at the MCP row
        // (hand breadth: the head radii reach HB/2 beyond the outer joint centres).
        let carpal = Vec3::new(0.55 * mcp_local.x - 0.03 * hb, 0.17 * hl, 0.0);
        let start = carpal.lerp(mcp_local, 0.3);
        if f == 0 {
            index_mc = (base.point(carpal), base.point(mcp_local));
        }
        set(
            5 + f,
            PrimitiveShape::RoundCone {
                a: base.point(start),
                b: base.point(mcp_local),
                ra: MC_BASE_RADIUS[f] * hb,
                rb: MC_HEAD_RADIUS[f] * hb,
            },
        );

        let mut fr = base.then(&Frame3 {
            rot: Mat3::rot_z(-(FINGER_REST_SPLAY[f] + spreads[f])).mul(&Mat3::rot_x(a(flex[f][0]))),
            origin: mcp_local,
        });
        let p0 = 1 + 4 * digit.index();
        points[p0] = fr.origin;
        let lens = [ds.proximal, ds.middle, ds.distal];
        webs[f] = (
            fr.point(Vec3::new(0.0, WEB_HEIGHT * ds.proximal, -0.1 * b)),
            WEB_RADIUS * b,
        );
        for k in 0..3 {
            let start = fr.origin;
            let end_frame = fr.advanced(lens[k]);
            points[p0 + k + 1] = end_frame.origin;
            let [ra, rb] = FINGER_RADII[k].map(|x| x * b);
            // The distal cone stops its tip radius short so its cap ends at the fingertip.
            let end = if k == 2 {
                fr.point(Vec3::new(0.0, (lens[k] - rb).max(0.0), 0.0))
            } else {
                end_frame.origin
            };
            set(
                12 + 3 * f + k,
                PrimitiveShape::RoundCone {
                    a: start,
                    b: end,
                    ra,
                    rb,
                },
            );
            if k < 2 {
                fr = end_frame.rotated(&Mat3::rot_x(a(flex[f][k + 1])));
            }
        }
    }

    // Thumb: CMC → metacarpal → MCP → proximal → IP → distal.
    let ts = shape.digit(Digit::Thumb);
    let cmc = Vec3::new(
        0.196 * hb + shape.thumb_base_offset[0],
        0.073 * hl,
        0.25 * t + shape.thumb_base_offset[1],
    );
    // Opposition swings the thumb palmar about a Y-parallel axis (Ry(−rot) turns +X toward +Z);
    // abduction adds to the rest radial angle about the palm normal.
    let rot = Mat3::rot_y(-a(Joint::ThumbRotation))
        .mul(&Mat3::rot_z(
            -(THUMB_REST_RADIAL + a(Joint::ThumbAbduction)),
        ))
        .mul(&Mat3::rot_x(THUMB_REST_PALMAR))
        .mul(&Mat3::rot_y(
            -THUMB_REST_PRONATION + THUMB_AXIAL_COUPLING * a(Joint::ThumbRotation),
        ));
    let mut fr = wrist.then(&Frame3 { rot, origin: cmc });
    let tb = ts.breadth;
    let lens = [ts.metacarpal, ts.proximal, ts.distal];
    let tflex = [Joint::ThumbMcp, Joint::ThumbIp];
    points[1] = fr.origin;
    let mut thumb_mcp = fr.origin;
    for k in 0..3 {
        let start = fr.origin;
        let end_frame = fr.advanced(lens[k]);
        points[2 + k] = end_frame.origin;
        let [ra, rb] = THUMB_RADII[k].map(|x| x * tb);
        let end = if k == 2 {
            fr.point(Vec3::new(0.0, (lens[k] - rb).max(0.0), 0.0))
        } else {
            end_frame.origin
        };
        if k == 0 {
            thumb_mcp = end_frame.origin;
        }
        set(
            9 + k,
            PrimitiveShape::RoundCone {
                a: start,
                b: end,
                ra,
                rb,
            },
        );
        if k < 2 {
            fr = end_frame.rotated(&Mat3::rot_x(a(tflex[k])));
        }
    }

    // Thenar eminence: the thumb's muscle mass on the palm, lying along the thumb's
    // metacarpal on its palmar-ulnar side and following it as the thumb moves. Its long axis
    // is the metacarpal's direction, its short axes in and across the palm.
    let th = shape.thenar_scale;
    let mc_dir = (thumb_mcp - points[1]).normalized();
    let palm_normal = wrist.dir(Vec3::Z);
    let across = palm_normal.cross(mc_dir).normalized(); // toward the palm's centre (ulnar)
    let depth_axis = mc_dir.cross(across);
    let centre = points[1].lerp(thumb_mcp, 0.3) + across * (0.14 * hb) + palm_normal * (0.05 * t);
    set(
        3,
        PrimitiveShape::Ellipsoid {
            centre,
            axes: Mat3 {
                cols: [across, mc_dir, depth_axis],
            },
            radii: Vec3::new(0.16 * hb * th, 0.52 * ts.metacarpal * th, 0.4 * t * th),
        },
    );
    // The thumb web: skin between the index metacarpal and the thumb's proximal phalanx,
    // so the thumb does not stand off the palm as a separate tube.
    let web_thumb = thumb_mcp.lerp(points[3], 0.2);
    set(
        24,
        PrimitiveShape::RoundCone {
            a: index_mc.0.lerp(index_mc.1, 0.6),
            b: web_thumb,
            ra: 0.12 * hb,
            rb: 0.42 * tb,
        },
    );
    // Finger webs: skin joining neighbouring proximal phalanges up to the finger-base crease,
    // so spread fingers leave the palm at a rounded notch, not a V down to the knuckles.
    for f in 0..3 {
        set(
            25 + f,
            PrimitiveShape::RoundCone {
                a: webs[f].0,
                b: webs[f + 1].0,
                ra: webs[f].1,
                rb: webs[f + 1].1,
            },
        );
    }

    Skeleton {
        points,
        primitives: prims,
    }
}
