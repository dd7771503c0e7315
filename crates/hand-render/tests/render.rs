//! Rendering: determinism (hash fixtures, thread counts), geometry of the frame, appearance
//! options, and robustness against bad input.

use hand_model::{
    HandPose, HandShape, PRIMITIVE_COUNT, default_postures, find_posture, forward_kinematics,
};
use hand_render::hash_fixtures::{hash_cases, parse_hash_file};
use hand_render::{
    Appearance, Frame, HEIGHT, NO_PRIMITIVE, RenderConfig, RenderJob, Renderer, WIDTH,
};
use proptest::prelude::*;

fn pose(name: &str) -> HandPose {
    let all = default_postures().unwrap();
    find_posture(&all, name).unwrap().pose
}

fn renderer() -> Renderer {
    Renderer::new(RenderConfig::default())
}

#[test]
fn frames_match_the_committed_hashes() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/render-hashes.txt"
    );
    let text = std::fs::read_to_string(path)
        .expect("fixtures/render-hashes.txt (run `cargo xtask fixtures`)");
    let expected = parse_hash_file(&text).unwrap();
    let cases = hash_cases().unwrap();
    assert_eq!(
        expected.iter().map(|e| e.0.as_str()).collect::<Vec<_>>(),
        cases.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(),
        "the case list changed: run `cargo xtask fixtures`"
    );
    let r = renderer();
    let mut mismatched = Vec::new();
    for (c, (_, hash)) in cases.iter().zip(&expected) {
        let f = r.render(&c.job.pose, &c.job.shape, &c.job.look);
        if &f.content_hash() != hash {
            mismatched.push(c.name.clone());
        }
    }
    assert!(
        mismatched.is_empty(),
        "rendered bytes changed for {mismatched:?}; if intended, run `cargo xtask fixtures`"
    );
    assert!(parse_hash_file("a b c\n").is_err());
}

#[test]
fn one_and_two_threads_give_identical_bytes() {
    let postures = default_postures().unwrap();
    let jobs: Vec<RenderJob> = (0..12u64)
        .map(|i| RenderJob {
            pose: postures[i as usize % postures.len()].pose,
            shape: HandShape::sample(5, i),
            look: if i % 2 == 0 {
                Appearance::database()
            } else {
                Appearance::sample(5, i)
            },
        })
        .collect();
    let r = renderer();
    let run = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| r.render_batch(&jobs))
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one.len(), jobs.len());
    assert!(one == two, "thread count changed the output");
    // ... and equal to rendering one by one.
    for (j, f) in jobs.iter().zip(&one) {
        assert!(*f == r.render(&j.pose, &j.shape, &j.look));
    }
}

#[test]
fn hand_is_brighter_than_the_background_and_the_forearm_leaves_the_bottom() {
    let r = renderer();
    for p in default_postures().unwrap() {
        let f = r.render(&p.pose, &HandShape::default(), &Appearance::database());
        assert_eq!((f.width, f.height), (WIDTH, HEIGHT));
        let bg = Appearance::database().background as u8;
        let mut min_hand = 255u8;
        for i in 0..f.grey.len() {
            if f.prim[i] == NO_PRIMITIVE {
                assert_eq!(f.grey[i], bg);
                assert!(f.depth[i].is_infinite());
            } else {
                min_hand = min_hand.min(f.grey[i]);
                assert!((900.0..1100.0).contains(&f.depth[i]), "{}", f.depth[i]);
                assert!((f.prim[i] as usize) < PRIMITIVE_COUNT);
            }
        }
        assert!(
            min_hand as f32 >= bg as f32 + 60.0,
            "{}: darkest hand pixel {min_hand}",
            p.name
        );
        // The bottom row shows the forearm (primitive 0), the top row nothing.
        let bottom = &f.prim[(HEIGHT - 1) * WIDTH..];
        assert!(
            bottom.contains(&0),
            "{}: forearm must leave the frame",
            p.name
        );
        assert!(
            f.prim[..WIDTH].iter().all(|&p| p == NO_PRIMITIVE),
            "{}: clipped at the top",
            p.name
        );
        // Every fingertip projects inside the image.
        let sk = forward_kinematics(&p.pose, &HandShape::default());
        let cam = r.pinhole(&Appearance::database());
        for pt in sk.points {
            let [x, y] = cam.project(pt).unwrap();
            assert!(
                x > 0.0 && x < WIDTH as f32 && y > 0.0 && y < HEIGHT as f32,
                "{}",
                p.name
            );
        }
    }
}

#[test]
fn hand_occupies_a_plausible_share_of_the_frame() {
    let r = renderer();
    let open = r.render(
        &pose("paper"),
        &HandShape::default(),
        &Appearance::database(),
    );
    let fist = r.render(
        &pose("rock"),
        &HandShape::default(),
        &Appearance::database(),
    );
    let (a, b) = (open.hand_pixels(), fist.hand_pixels());
    assert!(a > WIDTH * HEIGHT / 6 && a < WIDTH * HEIGHT / 2, "{a}");
    assert!(
        b < a * 3 / 4,
        "a fist covers less than an open hand: {b} vs {a}"
    );
}

#[test]
fn camera_like_looks_stay_separable_from_the_background() {
    let r = renderer();
    let postures = default_postures().unwrap();
    for i in 0..24u64 {
        let mut look = Appearance::sample(11, i);
        assert!(look.darkest_skin() >= look.background + 25.0, "{look:?}");
        look.noise_sigma = 0.0;
        let p = &postures[i as usize % postures.len()];
        let f = r.render(&p.pose, &HandShape::sample(11, i), &look);
        let min_hand = (0..f.grey.len())
            .filter(|&k| f.prim[k] != NO_PRIMITIVE)
            .map(|k| f.grey[k])
            .min()
            .unwrap();
        assert!(
            min_hand as f32 >= look.background + 20.0,
            "{i}: {min_hand} vs {}",
            look.background
        );
    }
    assert_eq!(Appearance::sample(4, 2), Appearance::sample(4, 2));
    assert_ne!(Appearance::sample(4, 2), Appearance::sample(4, 3));
}

#[test]
fn sensor_noise_is_seeded_and_has_the_requested_spread() {
    let r = renderer();
    let mut look = Appearance::database();
    look.noise_sigma = 3.0;
    look.noise_seed = 9;
    let a = r.render(&pose("paper"), &HandShape::default(), &look);
    assert_eq!(a, r.render(&pose("paper"), &HandShape::default(), &look));
    look.noise_seed = 10;
    let b = r.render(&pose("paper"), &HandShape::default(), &look);
    assert_ne!(a.grey, b.grey);
    assert_eq!(a.prim, b.prim);
    // Background pixels: mean ≈ 30, standard deviation ≈ 3.
    let bg: Vec<f32> = (0..a.grey.len())
        .filter(|&i| a.prim[i] == NO_PRIMITIVE)
        .map(|i| a.grey[i] as f32)
        .collect();
    let mean = bg.iter().sum::<f32>() / bg.len() as f32;
    let sd = (bg.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / bg.len() as f32).sqrt();
    assert!((mean - 30.0).abs() < 0.2, "{mean}");
    assert!((sd - 3.0).abs() < 0.3, "{sd}");
}

#[test]
fn mirror_flips_the_image_exactly_and_shift_moves_it() {
    let r = renderer();
    let p = pose("ok");
    let plain = r.render(&p, &HandShape::default(), &Appearance::database());
    let m = r.render(
        &p,
        &HandShape::default(),
        &Appearance::database().mirrored(),
    );
    for y in 0..HEIGHT {
        for x in 0..WIDTH {
            assert_eq!(m.grey[y * WIDTH + x], plain.grey[y * WIDTH + WIDTH - 1 - x]);
        }
    }
    let mut look = Appearance::database();
    look.shift = [10.0, 0.0];
    let s = r.render(&p, &HandShape::default(), &look);
    let cx = |f: &Frame| {
        let (mut n, mut sx) = (0.0f64, 0.0f64);
        for (i, &pr) in f.prim.iter().enumerate() {
            if pr != NO_PRIMITIVE {
                n += 1.0;
                sx += (i % WIDTH) as f64;
            }
        }
        sx / n
    };
    assert!(
        (cx(&s) - cx(&plain) - 10.0).abs() < 0.3,
        "{} {}",
        cx(&s),
        cx(&plain)
    );
    // Scale 1.1 makes the hand ≈ 1.21× the area (less what leaves the frame at the bottom).
    look.shift = [0.0, 0.0];
    look.scale = 1.1;
    let big = r.render(&p, &HandShape::default(), &look).hand_pixels() as f32;
    let ratio = big / plain.hand_pixels() as f32;
    assert!(ratio > 1.1 && ratio < 1.25, "{ratio}");
}

#[test]
fn render_into_reuses_and_resizes_buffers() {
    let r = renderer();
    let mut f = Frame::new(3, 2);
    r.render_into(
        &pose("rock"),
        &HandShape::default(),
        &Appearance::database(),
        &mut f,
    );
    assert_eq!(
        f,
        r.render(
            &pose("rock"),
            &HandShape::default(),
            &Appearance::database()
        )
    );
    let small = Renderer::new(RenderConfig {
        width: 64,
        height: 48,
        ..RenderConfig::default()
    });
    let g = small.render(
        &pose("rock"),
        &HandShape::default(),
        &Appearance::database(),
    );
    assert_eq!(g.grey.len(), 64 * 48);
    assert!(g.hand_pixels() > 100);
    let empty = Renderer::new(RenderConfig {
        width: 0,
        height: 0,
        ..RenderConfig::default()
    });
    assert!(
        empty
            .render(
                &HandPose::ZERO,
                &HandShape::default(),
                &Appearance::database()
            )
            .grey
            .is_empty()
    );
}

#[test]
fn nonsense_appearance_and_shape_do_not_panic() {
    let r = renderer();
    let mut look = Appearance::database();
    look.skin = f32::NAN;
    look.shift = [f32::NAN, f32::INFINITY];
    look.scale = 0.0;
    look.light_dir = [0.0; 3];
    let f = r.render(&HandPose::ZERO, &HandShape::default(), &look);
    assert_eq!(f.grey.len(), WIDTH * HEIGHT);
    let mut shape = HandShape {
        hand_length: f32::NAN,
        ..HandShape::default()
    };
    shape.digits[1].breadth = -5.0;
    let f = r.render(&HandPose::ZERO, &shape, &Appearance::database());
    assert_eq!(f.prim.len(), WIDTH * HEIGHT);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn any_finite_pose_renders_a_hand_in_front_of_the_camera(
        angles in prop::array::uniform22(-400.0f32..400.0),
        seed in 0u64..1000,
    ) {
        // Never a panic, whatever the angles; and the hand is in view, at the camera's
        // distance (1,000 mm, give or take the hand and forearm), not behind it or far off.
        let pose = HandPose::from_degrees(angles).unwrap();
        let r = renderer();
        let f = r.render(&pose, &HandShape::sample(seed, 0), &Appearance::sample(seed, 1));
        prop_assert!(f.hand_pixels() > 500, "{} hand pixels", f.hand_pixels());
        for i in 0..f.prim.len() {
            let p = f.prim[i];
            prop_assert!(p == NO_PRIMITIVE || (p as usize) < PRIMITIVE_COUNT);
            prop_assert_eq!(p == NO_PRIMITIVE, f.depth[i].is_infinite());
            if p != NO_PRIMITIVE {
                prop_assert!((600.0..1400.0).contains(&f.depth[i]), "depth {}", f.depth[i]);
            }
        }
    }
}
