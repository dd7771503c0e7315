//! Finds thumb angles (rotation, abduction, MCP, IP) that bring the thumb tip to a fingertip
//! for a posture of `fixtures/postures.toml`, within the joint limits: how the thumb angles of
//! the ASL digits 6–9, "O" and the OK ring were tuned.
//!
//! `cargo run -p hand-model --example thumb_solve -- <posture> <index|middle|ring|little>[_pip|_side]`
//! or `… <posture> index+middle` (the thumb tip between two fingertips).

use hand_model::{
    Digit, HandPose, HandShape, Joint, JointLimits, default_postures, find_posture,
    forward_kinematics,
};

const THUMB: [Joint; 4] = [
    Joint::ThumbRotation,
    Joint::ThumbAbduction,
    Joint::ThumbMcp,
    Joint::ThumbIp,
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().ok_or("usage: thumb_solve <posture> <finger>")?;
    // `<finger>` aims at its tip; `<finger>_pip` at a point in front of its middle phalanx,
    // where the thumb lies in a fist.
    let target = args.next().unwrap_or_default();
    // `<finger>` aims at its tip, `<finger>_pip` at a point 20 mm in front of its middle
    // phalanx (where the thumb lies in a fist), `<finger>_side` at the radial side of its
    // middle phalanx (the key pinch), `<a>+<b>` at the midpoint of two fingertips (tripod).
    let parse = |name: &str| match name {
        "index" => Ok(Digit::Index),
        "middle" => Ok(Digit::Middle),
        "ring" => Ok(Digit::Ring),
        "little" => Ok(Digit::Little),
        _ => Err("finger must be index, middle, ring or little (with _pip, _side or +other)"),
    };
    #[derive(Clone, Copy)]
    enum Aim {
        Tip,
        Pip,
        Side,
        Between(Digit),
    }
    let (finger, how) = if let Some((a, b)) = target.split_once('+') {
        (parse(a)?, Aim::Between(parse(b)?))
    } else if let Some(f) = target.strip_suffix("_pip") {
        (parse(f)?, Aim::Pip)
    } else if let Some(f) = target.strip_suffix("_side") {
        (parse(f)?, Aim::Side)
    } else {
        (parse(&target)?, Aim::Tip)
    };
    let over_phalanx = matches!(how, Aim::Pip | Aim::Side);
    let aim = move |sk: &hand_model::Skeleton| {
        let mid = sk.point(finger, 1).lerp(sk.point(finger, 2), 0.5);
        match how {
            Aim::Tip => sk.fingertip(finger),
            Aim::Pip => mid + hand_model::Vec3::Z * 20.0,
            // The pad of the thumb on the radial side of the phalanx: a finger radius out.
            Aim::Side => mid + hand_model::Vec3::X * 11.0,
            Aim::Between(other) => sk.fingertip(finger).lerp(sk.fingertip(other), 0.5),
        }
    };
    let postures = default_postures()?;
    let start = find_posture(&postures, &name)
        .ok_or("no such posture")?
        .pose;
    let shape = HandShape::default();
    let limits = JointLimits::default();
    // Thumb-tip distance to the target tip, pad to pad: the capsule caps touch at ~ r1 + r2.
    // A light pull toward the file's thumb angles keeps the solution near the intended shape.
    let cost = |p: &HandPose| {
        let sk = forward_kinematics(p, &shape);
        let prior: f32 = Joint::ALL
            .iter()
            .map(|j| (p.get(*j) - start.get(*j)).abs())
            .sum();
        sk.fingertip(Digit::Thumb).distance(aim(&sk)) + 0.05 * prior
    };
    let mut best = start;
    let mut best_c = cost(&best);
    // Coarse grid, then coordinate descent with shrinking steps: 4 angles, cheap FK.
    for r in (0..=15).map(|i| -60.0 + 9.0 * i as f32) {
        for a in (0..=12).map(|i| 5.0 * i as f32) {
            for m in (0..=13).map(|i| -10.0 + 5.0 * i as f32) {
                for ip in (0..=9).map(|i| -15.0 + 10.0 * i as f32) {
                    let mut p = start;
                    for (j, v) in THUMB.iter().zip([r, a, m, ip]) {
                        p.set(*j, v)?;
                    }
                    let p = limits.clamp(&p);
                    let c = cost(&p);
                    if c < best_c {
                        best_c = c;
                        best = p;
                    }
                }
            }
        }
    }
    // The target finger and the palm arch may move too (their prior pull keeps them near
    // the file's values): a flexed ring or little finger meets the thumb halfway.
    let f = finger.index() - 1;
    let finger_joints = [
        [Joint::IndexMcp, Joint::IndexPip, Joint::IndexDip],
        [Joint::MiddleMcp, Joint::MiddlePip, Joint::MiddleDip],
        [Joint::RingMcp, Joint::RingPip, Joint::RingDip],
        [Joint::LittleMcp, Joint::LittlePip, Joint::LittleDip],
    ][f];
    let mut movable: Vec<Joint> = THUMB.to_vec();
    if !over_phalanx {
        movable.extend(finger_joints);
        movable.push(Joint::PalmArch);
    }
    let mut step = 4.0;
    while step > 0.05 {
        let mut improved = false;
        for &j in &movable {
            for s in [-step, step] {
                let p = limits.clamp(&best.with(j, best.get(j) + s)?);
                let c = cost(&p);
                if c < best_c {
                    best_c = c;
                    best = p;
                    improved = true;
                }
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    let sk = forward_kinematics(&best, &shape);
    let d = sk.fingertip(Digit::Thumb).distance(aim(&sk));
    println!("{name} → {}: tip distance {d:.2} mm", finger.name());
    for j in Joint::ALL {
        if best.get(j) != start.get(j) {
            println!("{} = {:.0}", j.name(), best.get(j));
        }
    }
    Ok(())
}
