//! Forward kinematics, limits, postures and the posture file format.

use hand_model::*;
use proptest::prelude::*;

fn posture(name: &str) -> HandPose {
    let all = default_postures().expect("compiled-in postures parse");
    find_posture(&all, name)
        .unwrap_or_else(|| panic!("posture {name}"))
        .pose
}

#[test]
fn segment_lengths_are_preserved_in_any_pose() {
    let shape = HandShape::sample(3, 9);
    for p in default_postures().unwrap() {
        let sk = forward_kinematics(&p.pose, &shape);
        for d in Digit::ALL {
            let ds = shape.digit(d);
            let lens: Vec<f32> = if d == Digit::Thumb {
                vec![ds.metacarpal, ds.proximal, ds.distal]
            } else {
                vec![ds.proximal, ds.middle, ds.distal]
            };
            for (k, len) in lens.iter().enumerate() {
                let got = sk.point(d, k).distance(sk.point(d, k + 1));
                assert!(
                    (got - len).abs() < 1e-3,
                    "{} {} segment {k}: {got} vs {len}",
                    p.name,
                    d.name()
                );
            }
        }
    }
}

#[test]
fn open_hand_fingertips_lie_along_the_fingers() {
    let shape = HandShape::default();
    let sk = forward_kinematics(&HandPose::ZERO, &shape);
    // Middle finger: straight up from its MCP (0.446 HL) by proximal + middle + distal, so the
    // tip is at one hand length from the wrist (the fractions sum to 1.001).
    let tip = sk.fingertip(Digit::Middle);
    assert!(tip.x.abs() < 1e-3 && tip.z.abs() < 1e-3, "{tip:?}");
    assert!((tip.y - 1.001 * 189.0).abs() < 0.1, "{tip:?}");
    for d in Digit::FINGERS {
        let base = sk.point(d, 0);
        let t = sk.fingertip(d);
        assert!(t.y > base.y + 70.0, "{}: {t:?}", d.name());
        assert!(
            (t.z - base.z).abs() < 1e-3,
            "flat hand stays in the palm plane"
        );
    }
    // Radial to ulnar order of the fingertips: index, middle, ring, little (+X is radial).
    let xs: Vec<f32> = Digit::FINGERS.iter().map(|d| sk.fingertip(*d).x).collect();
    assert!(xs.windows(2).all(|w| w[0] > w[1]), "{xs:?}");
    // The thumb is radial of the index finger and below its tip.
    let th = sk.fingertip(Digit::Thumb);
    assert!(th.x > xs[0] && th.y < sk.fingertip(Digit::Index).y);
}

#[test]
fn fist_fingertips_curl_back_in_front_of_the_palm() {
    let shape = HandShape::default();
    let sk = forward_kinematics(&posture("rock"), &shape);
    for d in Digit::FINGERS {
        let mcp = sk.point(d, 0);
        let t = sk.fingertip(d);
        // Curled: below the knuckles, palmar of the palm surface, and close to the palm.
        assert!(t.y < mcp.y - 10.0, "{}: {t:?}", d.name());
        assert!(t.z > 0.5 * shape.palm_thickness, "{}: {t:?}", d.name());
        assert!(t.z < 60.0, "{}: {t:?}", d.name());
        // Flexion is planar (no abduction): the tip keeps roughly its MCP's side offset.
        assert!((t.x - mcp.x).abs() < 15.0, "{}: {t:?}", d.name());
    }
}

#[test]
fn flexion_turns_toward_the_palm() {
    let p = HandPose::ZERO.with(Joint::IndexMcp, 90.0).unwrap();
    let sk = forward_kinematics(&p, &HandShape::default());
    let mcp = sk.point(Digit::Index, 0);
    let pip = sk.point(Digit::Index, 1);
    assert!((pip.z - mcp.z - HandShape::default().digit(Digit::Index).proximal).abs() < 1e-2);
    // Wrist flexion moves the fingertips palmar too; radial yaw moves them toward +X.
    let flexed = forward_kinematics(
        &HandPose::ZERO.with(Joint::WristPitch, 30.0).unwrap(),
        &HandShape::default(),
    );
    assert!(flexed.fingertip(Digit::Middle).z > 50.0);
    let yawed = forward_kinematics(
        &HandPose::ZERO.with(Joint::WristYaw, 15.0).unwrap(),
        &HandShape::default(),
    );
    assert!(yawed.fingertip(Digit::Middle).x > 30.0);
    // Spreading moves the index radially, the little finger ulnarly.
    let open = forward_kinematics(&HandPose::ZERO, &HandShape::default());
    let spread = forward_kinematics(&posture("paper"), &HandShape::default());
    assert!(spread.fingertip(Digit::Index).x > open.fingertip(Digit::Index).x + 20.0);
    assert!(spread.fingertip(Digit::Little).x < open.fingertip(Digit::Little).x - 20.0);
}

#[test]
fn thumb_meets_the_fingertip_in_the_contact_postures() {
    let shape = HandShape::default();
    for (name, finger) in [
        ("asl_6", Digit::Little),
        ("asl_7", Digit::Ring),
        ("asl_8", Digit::Middle),
        ("asl_9", Digit::Index),
        ("ok", Digit::Index),
        ("o", Digit::Index),
        ("asl_0", Digit::Middle),
        ("asl_6_bent", Digit::Little),
        ("asl_7_bent", Digit::Ring),
        ("asl_8_bent", Digit::Middle),
        ("asl_9_bent", Digit::Index),
        ("ok_relaxed", Digit::Index),
        ("pinch_tip", Digit::Index),
    ] {
        let sk = forward_kinematics(&posture(name), &shape);
        let d = sk.fingertip(Digit::Thumb).distance(sk.fingertip(finger));
        assert!(
            d < 5.0,
            "{name}: thumb tip {d:.1} mm from the {} tip",
            finger.name()
        );
        // ... and not the other fingertips (6–9 each touch exactly one finger).
        if name.starts_with("asl_") && name != "asl_0" {
            for other in Digit::FINGERS.iter().filter(|f| **f != finger) {
                let e = sk.fingertip(Digit::Thumb).distance(sk.fingertip(*other));
                assert!(
                    e > 20.0,
                    "{name}: thumb also at the {} tip ({e:.1} mm)",
                    other.name()
                );
            }
        }
    }
    // The tripod grip: the thumb tip between the index and middle tips, which meet it.
    let sk = forward_kinematics(&posture("grasp_tripod"), &shape);
    let (i, m) = (sk.fingertip(Digit::Index), sk.fingertip(Digit::Middle));
    assert!(sk.fingertip(Digit::Thumb).distance(i.lerp(m, 0.5)) < 5.0);
    assert!(i.distance(m) < 25.0);
    // The key pinch: the thumb tip on the radial side of the index's middle phalanx.
    let sk = forward_kinematics(&posture("grasp_key"), &shape);
    let side = sk
        .point(Digit::Index, 1)
        .lerp(sk.point(Digit::Index, 2), 0.5)
        + Vec3::X * 11.0;
    assert!(sk.fingertip(Digit::Thumb).distance(side) < 5.0);
    // In the power grasp every finger wraps round (flexed) and the thumb closes over them.
    let sk = forward_kinematics(&posture("grasp_cylinder"), &shape);
    for d in Digit::FINGERS {
        assert!(sk.fingertip(d).z > 40.0, "{}", d.name());
    }
    // In "o" and "0" every fingertip curves round toward the thumb.
    for name in ["o", "asl_0"] {
        let sk = forward_kinematics(&posture(name), &shape);
        for d in Digit::FINGERS {
            let e = sk.fingertip(Digit::Thumb).distance(sk.fingertip(d));
            assert!(
                e < 60.0,
                "{name}: {} tip {e:.1} mm from the thumb",
                d.name()
            );
        }
    }
}

#[test]
fn every_documented_posture_is_present_and_within_limits() {
    let all = default_postures().unwrap();
    let names = [
        "rock",
        "paper",
        "scissors",
        "pointing",
        "thumbs_up",
        "ok",
        "pinch",
        "relaxed",
        "jsl_2",
        "jsl_3",
        "jsl_4",
        "jsl_10",
        "jsl_30",
        "asl_0",
        "asl_1",
        "asl_2",
        "asl_3",
        "asl_4",
        "asl_5",
        "asl_6",
        "asl_7",
        "asl_8",
        "asl_9",
        "o",
        "asl_1_bent",
        "asl_2_narrow",
        "asl_2_bent",
        "asl_3_bent",
        "asl_4_together",
        "asl_4_bent",
        "asl_5_together",
        "asl_5_relaxed",
        "asl_6_bent",
        "asl_7_bent",
        "asl_8_bent",
        "asl_9_bent",
        "thumb_count_1",
        "thumb_count_2",
        "thumb_count_3",
        "thumb_count_4",
        "shaka",
        "horns",
        "ok_relaxed",
        "pinch_tip",
        "grasp_cylinder",
        "grasp_sphere",
        "grasp_key",
        "grasp_tripod",
    ];
    for n in names {
        let p = find_posture(&all, n).unwrap_or_else(|| panic!("missing {n}"));
        JointLimits::default().check(&p.pose).unwrap();
        // ... and within the narrowest individual's range of motion, after clamping, the
        // posture keeps its shape (the database clamps to each individual's limits).
        let stiff = HandShape {
            flex_scale: 0.85,
            hyperextension: 0.0,
            ..HandShape::default()
        };
        let clamped = stiff.limits().clamp(&p.pose);
        for j in Joint::ALL {
            assert!(
                (clamped.get(j) - p.pose.get(j)).abs() <= 0.16 * p.pose.get(j).abs() + 1e-3,
                "{n}: {j:?} {} → {}",
                p.pose.get(j),
                clamped.get(j)
            );
        }
    }
    assert_eq!(all.len(), names.len());
    let mut unique: Vec<&str> = all.iter().map(|p| p.name.as_str()).collect();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), all.len());
}

/// Which fingers (index … little) stand up: little flexion at MCP and PIP.
fn raised(p: &HandPose) -> [bool; 4] {
    let f = [
        [Joint::IndexMcp, Joint::IndexPip],
        [Joint::MiddleMcp, Joint::MiddlePip],
        [Joint::RingMcp, Joint::RingPip],
        [Joint::LittleMcp, Joint::LittlePip],
    ];
    f.map(|[m, pip]| p.get(m) + p.get(pip) < 40.0)
}

#[test]
fn digit_variants_raise_the_same_fingers_as_their_digit() {
    let all = default_postures().unwrap();
    let mut variants = 0;
    for v in &all {
        let Some(base) = v.name.strip_prefix("asl_").and_then(|r| r.split_once('_')) else {
            continue;
        };
        let digit = find_posture(&all, &format!("asl_{}", base.0)).unwrap();
        assert_eq!(raised(&v.pose), raised(&digit.pose), "{}", v.name);
        assert_ne!(v.pose, digit.pose, "{}", v.name);
        variants += 1;
    }
    assert!(variants >= 12, "{variants}");
    // The ASL digits themselves, by their definitions.
    let expect = [
        ("asl_1", [true, false, false, false]),
        ("asl_2", [true, true, false, false]),
        ("asl_3", [true, true, false, false]),
        ("asl_4", [true, true, true, true]),
        ("asl_5", [true, true, true, true]),
        ("asl_6", [true, true, true, false]),
        ("asl_7", [true, true, false, true]),
        ("asl_8", [true, false, true, true]),
        ("asl_9", [false, true, true, true]),
        ("asl_0", [false, false, false, false]),
        ("thumb_count_1", [false, false, false, false]),
        ("thumb_count_2", [true, false, false, false]),
        ("thumb_count_3", [true, true, false, false]),
        ("thumb_count_4", [true, true, true, false]),
        ("shaka", [false, false, false, true]),
        ("horns", [true, false, false, true]),
    ];
    for (name, up) in expect {
        assert_eq!(raised(&posture(name)), up, "{name}");
    }
    // The thumb is out (abducted, not across the palm) in 3, 5 and thumb-first counting;
    // folded into the palm in 4.
    let sk = |n: &str| forward_kinematics(&posture(n), &HandShape::default());
    for n in ["asl_3", "asl_5", "thumb_count_1", "thumb_count_2", "shaka"] {
        let s = sk(n);
        let tip = s.fingertip(Digit::Thumb);
        assert!(tip.x > s.point(Digit::Index, 0).x + 25.0, "{n}: {tip:?}");
    }
    let s = sk("asl_4");
    assert!(
        s.fingertip(Digit::Thumb).x < s.point(Digit::Index, 0).x,
        "asl_4"
    );
}

#[test]
fn posture_file_errors_name_the_file_and_line() {
    let cases = [
        (
            "[[posture]]\nname = \"a\"\nindex_mcp = 10\nthumb_mpc = 5\n",
            4,
            "unknown joint `thumb_mpc`",
        ),
        (
            "[[posture]]\nname = \"a\"\nindex_mcp = nan\n",
            3,
            "not a finite number",
        ),
        (
            "[[posture]]\nname = \"a\"\n\nindex_pip = 150\n",
            4,
            "outside its range",
        ),
        (
            "[[posture]]\nname = \"a\"\nindex_pip = \"ten\"\n",
            3,
            "expected an angle",
        ),
        (
            "[[posture]]\nname = \"a\"\n[[posture]]\nname = \"a\"\n",
            4,
            "defined twice",
        ),
        (
            "[[posture]]\nname = \"a\"\nindex_pip = [1,\n",
            4,
            "expected",
        ),
        ("[[posture]]\nindex_pip = 3\n", 1, "no `name`"),
        ("# nothing\n", 1, "no `[[posture]]`"),
        (
            "[[posture]]\nname = \"a\"\n[other]\nx = 1\n",
            3,
            "unknown field `other`",
        ),
    ];
    for (text, line, msg) in cases {
        let e = parse_postures(text, "my/postures.toml").unwrap_err();
        let s = e.to_string();
        assert_eq!(e.line(), Some(line), "{s}");
        assert!(s.starts_with(&format!("my/postures.toml:{line}: ")), "{s}");
        assert!(s.contains(msg), "{s}");
    }
    let missing = load_postures(std::path::Path::new("/nonexistent/postures.toml")).unwrap_err();
    assert!(
        missing.to_string().contains("/nonexistent/postures.toml"),
        "{missing}"
    );
}

#[test]
fn user_postures_load_from_a_file_without_recompiling() {
    let dir = std::env::temp_dir().join(format!("hand-model-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("mine.toml");
    let text = format!(
        "{}\n[[posture]]\nname = \"hook\"\nindex_pip = 90.5\nwrist_pitch = -20\n",
        DEFAULT_POSTURES_TOML
    );
    std::fs::write(&path, text).unwrap();
    let all = load_postures(&path).unwrap();
    let hook = find_posture(&all, "hook").unwrap();
    assert_eq!(hook.pose.get(Joint::IndexPip), 90.5);
    assert_eq!(hook.pose.get(Joint::WristPitch), -20.0);
    assert_eq!(hook.pose.get(Joint::ThumbIp), 0.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn primitive_layout_and_joins() {
    let sk = forward_kinematics(&HandPose::ZERO, &HandShape::default());
    for (i, p) in sk.primitives.iter().enumerate() {
        assert_eq!(p.segment, PRIMITIVE_SEGMENTS[i]);
    }
    // Each slot holds its bone's geometry: the digits' three last bones are round cones from
    // skeleton point k to point k + 1, the last one stopping its tip radius short of the tip.
    let d =
        |a: Vec3, b: Vec3| ((a.x - b.x).powi(2) + (a.y - b.y).powi(2) + (a.z - b.z).powi(2)).sqrt();
    for (digit, first) in [
        (Digit::Thumb, 9),
        (Digit::Index, 12),
        (Digit::Middle, 15),
        (Digit::Ring, 18),
        (Digit::Little, 21),
    ] {
        for k in 0..3 {
            let PrimitiveShape::RoundCone { a, b, ra, rb } = sk.primitives[first + k].shape else {
                panic!("{digit:?} bone {k} is not a round cone");
            };
            // Tapered: wider at the base than toward the tip.
            assert!(ra > rb, "{digit:?} {k}: {ra} {rb}");
            assert!(d(a, sk.point(digit, k)) < 1e-3, "{digit:?} {k}");
            let next = sk.point(digit, k + 1);
            if k < 2 {
                assert!(d(b, next) < 1e-3, "{digit:?} {k}");
                // The next bone starts wider than this one ends: the knuckle (PIP and DIP of
                // a finger, IP of the thumb, whose metacarpal head is the wider one).
                let PrimitiveShape::RoundCone { ra: next_ra, .. } =
                    sk.primitives[first + k + 1].shape
                else {
                    panic!()
                };
                if digit != Digit::Thumb || k == 1 {
                    assert!(next_ra > rb, "{digit:?} joint {k}: {next_ra} vs {rb}");
                }
            } else {
                assert!((d(b, next) - rb).abs() < 1e-3, "{digit:?} tip");
                assert!(
                    (d(a, b) + d(b, next) - d(a, next)).abs() < 1e-3,
                    "{digit:?} on the axis"
                );
            }
        }
    }
    // Palm pieces join each other, a proximal phalanx joins the palm, a distal does not.
    assert!(primitives_joined(1, 5));
    assert!(primitives_joined(1, 12));
    assert!(primitives_joined(12, 13));
    assert!(!primitives_joined(1, 14));
    assert!(!primitives_joined(12, 15));
    assert!(primitives_joined(0, 1));
    assert!(!primitives_joined(0, 12));
    assert!(!primitives_joined(0, 999));
}

proptest! {
    #[test]
    fn any_finite_pose_gives_finite_geometry(angles in prop::array::uniform22(-720.0f32..720.0)) {
        let pose = HandPose::from_degrees(angles).unwrap();
        let sk = forward_kinematics(&pose, &HandShape::sample(1, 2));
        prop_assert!(sk.points.iter().all(|p| p.is_finite()));
        let clamped = JointLimits::default().clamp(&pose);
        prop_assert!(JointLimits::default().check(&clamped).is_ok());
    }

    #[test]
    fn lerp_stays_between_the_ends(a in prop::array::uniform22(-90.0f32..110.0),
                                   b in prop::array::uniform22(-90.0f32..110.0),
                                   t in 0.0f32..=1.0) {
        let (pa, pb) = (HandPose::from_degrees(a).unwrap(), HandPose::from_degrees(b).unwrap());
        let m = pa.lerp(&pb, t);
        for i in 0..JOINT_COUNT {
            let (lo, hi) = (a[i].min(b[i]), a[i].max(b[i]));
            prop_assert!(m.angles()[i] >= lo - 1e-3 && m.angles()[i] <= hi + 1e-3);
        }
    }
}

#[test]
fn a_transformed_skeleton_moves_points_and_primitives_together() {
    let sk = forward_kinematics(&posture("ok"), &HandShape::default());
    let f = geom::Frame3 {
        rot: Mat3::rot_y(30.0).mul(&Mat3::rot_x(-10.0)),
        origin: Vec3::new(5.0, -3.0, 2.0),
    };
    let moved = sk.transformed(&f);
    for (a, b) in sk.points.iter().zip(&moved.points) {
        assert!(f.point(*a).distance(*b) < 1e-4);
    }
    // Every skeleton point that lies on a primitive's surface stays there: distances are
    // rigid-motion invariant.
    for (p, q) in sk.primitives.iter().zip(&moved.primitives) {
        for pt in [
            sk.points[3],
            sk.fingertip(Digit::Index),
            Vec3::new(10.0, 60.0, 10.0),
        ] {
            let (d0, d1) = (
                p.shape.signed_distance(pt),
                q.shape.signed_distance(f.point(pt)),
            );
            assert!((d0 - d1).abs() < 1e-3, "{d0} vs {d1}");
        }
        assert_eq!(p.segment, q.segment);
    }
}
