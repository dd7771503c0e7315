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
    let mut mismatched = Vec::new();
    for (c, (_, hash)) in cases.iter().zip(&expected) {
        let r = Renderer::new(c.config.clone());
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

// ---- Colour, camera effects, sleeve, photo-like looks ----------------------------------

use hand_render::compose::luma;
use hand_render::{BackgroundKind, Sleeve, skin_tone};

/// A photo-like look with every random effect but the ones a test names switched off.
fn quiet(mut look: Appearance) -> Appearance {
    look.noise_sigma = 0.0;
    look.blur_sigma = 0.0;
    look.vignette = 0.0;
    look.shadow = 0.0;
    look
}

fn photo() -> Renderer {
    Renderer::new(RenderConfig::photo())
}

#[test]
fn grey_is_the_luma_of_rgb_and_neutral_looks_are_grey() {
    let r = renderer();
    let p = pose("ok");
    for (k, look) in [
        Appearance::database(),
        Appearance::sample(3, 1),
        Appearance::photo_like(3, 1),
        Appearance::photo_like(3, 2),
    ]
    .into_iter()
    .enumerate()
    {
        for rr in [&r, &photo()] {
            let f = rr.render(&p, &HandShape::default(), &look);
            assert_eq!(f.rgb.len(), 3 * f.grey.len());
            for i in 0..f.grey.len() {
                let (cr, cg, cb) = (f.rgb[3 * i], f.rgb[3 * i + 1], f.rgb[3 * i + 2]);
                assert_eq!(f.grey[i], luma(cr, cg, cb), "look {k} pixel {i}");
                if k < 2 {
                    assert!(cr == cg && cg == cb, "look {k}: neutral looks are grey");
                }
            }
        }
    }
    // A coloured look is coloured: the skin is redder than it is blue.
    let mut look = quiet(Appearance::photo_like(3, 1));
    look.set_skin_rgb(skin_tone(0.4));
    let f = r.render(&p, &HandShape::default(), &look);
    let i = (0..f.prim.len()).find(|&i| f.prim[i] == 1).unwrap();
    assert!(
        f.rgb[3 * i] > f.rgb[3 * i + 2] + 20,
        "{:?}",
        &f.rgb[3 * i..3 * i + 3]
    );
}

#[test]
fn the_shadow_darkens_only_the_background_and_falls_away_from_the_light() {
    let r = renderer();
    let mut look = quiet(Appearance::photo_like(5, 0));
    look.sleeve = None;
    look.set_background_rgb([220.0, 215.0, 205.0]);
    look.light_dir = [0.5, 0.3, 1.0]; // from the right and above
    let plain = r.render(&pose("paper"), &HandShape::default(), &look);
    look.shadow = 0.5;
    look.shadow_distance_mm = 200.0;
    look.shadow_blur_mm = 5.0;
    let shaded = r.render(&pose("paper"), &HandShape::default(), &look);
    assert_eq!(plain.prim, shaded.prim);
    let (mut darker, mut sx, mut sy) = (0usize, 0.0f64, 0.0f64);
    for i in 0..plain.grey.len() {
        if plain.prim[i] != NO_PRIMITIVE {
            assert_eq!(plain.rgb[3 * i..3 * i + 3], shaded.rgb[3 * i..3 * i + 3]);
        } else {
            for c in 0..3 {
                assert!(shaded.rgb[3 * i + c] <= plain.rgb[3 * i + c]);
            }
            let drop = plain.grey[i] as f64 - shaded.grey[i] as f64;
            if drop > 0.0 {
                darker += 1;
                sx += drop * (i % WIDTH) as f64;
                sy += drop * (i / WIDTH) as f64;
            }
            // No more than the darkening factor.
            assert!(shaded.grey[i] as f32 >= plain.grey[i] as f32 * 0.5 - 1.0);
        }
    }
    assert!(darker > 2000, "{darker} shadowed pixels");
    // The shadow's weight lies left of and below the hand's centre: away from the light.
    let (mut hx, mut hy, mut hn) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..plain.prim.len() {
        if plain.prim[i] != NO_PRIMITIVE {
            hx += (i % WIDTH) as f64;
            hy += (i / WIDTH) as f64;
            hn += 1.0;
        }
    }
    let total: f64 = (0..plain.grey.len())
        .filter(|&i| plain.prim[i] == NO_PRIMITIVE)
        .map(|i| plain.grey[i] as f64 - shaded.grey[i] as f64)
        .sum();
    assert!(sx / total < hx / hn - 5.0, "{} vs {}", sx / total, hx / hn);
    assert!(sy / total > hy / hn - 2.0, "{} vs {}", sy / total, hy / hn);
}

#[test]
fn blur_keeps_the_mean_and_softens_edges() {
    for rr in [renderer(), photo()] {
        let mut look = quiet(Appearance::photo_like(8, 3));
        look.vignette = 0.2;
        let sharp = rr.render(&pose("paper"), &HandShape::default(), &look);
        look.blur_sigma = 1.5;
        let soft = rr.render(&pose("paper"), &HandShape::default(), &look);
        let mean = |v: &[u8]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
        assert!(
            (mean(&sharp.rgb) - mean(&soft.rgb)).abs() < 0.3,
            "{} vs {}",
            mean(&sharp.rgb),
            mean(&soft.rgb)
        );
        let tv = |v: &[u8], w: usize| {
            v.windows(2)
                .enumerate()
                .filter(|(i, _)| (i + 1) % w != 0)
                .map(|(_, p)| (p[0] as i32 - p[1] as i32).unsigned_abs() as u64)
                .max()
                .unwrap()
        };
        assert!(
            tv(&soft.grey, soft.width) < tv(&sharp.grey, sharp.width),
            "blur lowers the steepest step"
        );
        assert_eq!(sharp.prim, soft.prim, "blur is image-only");
    }
}

#[test]
fn vignetting_darkens_the_corners() {
    let mut look = quiet(Appearance::database());
    look.vignette = 0.3;
    let f = renderer().render(&pose("rock"), &HandShape::default(), &look);
    let bg = Appearance::database().background;
    assert!((f.grey[0] as f32 - 0.7 * bg).abs() <= 1.5, "{}", f.grey[0]);
    let mid = (HEIGHT / 2) * WIDTH + 2;
    assert!(f.grey[mid] as f32 > f.grey[0] as f32);
}

#[test]
fn the_sleeve_covers_the_forearm_from_its_start() {
    let r = renderer();
    let cam = r.pinhole(&Appearance::database());
    let mut look = quiet(Appearance::database());
    let cloth = [200.0, 30.0, 40.0];
    for start in [0.0f32, 20.0] {
        look.sleeve = Some(Sleeve {
            start_mm: start,
            rgb: cloth,
        });
        let f = r.render(&pose("paper"), &HandShape::default(), &look);
        // Down the forearm's middle column: skin above the sleeve's start, cloth below it.
        let x = cam
            .project(hand_model::Vec3::new(-2.0, -10.0, 15.0))
            .unwrap()[0] as usize;
        let (mut cloth_px, mut skin_px) = (0, 0);
        for y in 0..HEIGHT {
            let i = y * WIDTH + x;
            if f.prim[i] != 0 {
                continue;
            }
            let px = &f.rgb[3 * i..3 * i + 3];
            // The surface point from the depth buffer (rays have unit forward component).
            let (ax, ay) = cam.ray_basis();
            let d = cam.forward
                + ax * (x as f32 + 0.5 - cam.centre[0])
                + ay * (cam.centre[1] - (y as f32 + 0.5));
            let world_y = (cam.eye + d * f.depth[i]).y;
            if px[0] as i32 > px[1] as i32 + 60 {
                cloth_px += 1;
                assert!(
                    world_y < -start + 0.5,
                    "cloth at y = {world_y} mm, start {start}"
                );
            } else {
                skin_px += 1;
                assert_eq!(px[0], px[1], "skin stays neutral in this look");
                assert!(
                    world_y > -start - 0.5,
                    "skin at y = {world_y} mm, start {start}"
                );
            }
        }
        assert!(cloth_px > 10, "{start}: {cloth_px} sleeve pixels");
        if start > 0.0 {
            assert!(skin_px > 10, "{start}: {skin_px} forearm skin pixels");
        }
    }
}

#[test]
fn photo_like_looks_stay_within_their_documented_ranges() {
    let lum = |c: [f32; 3]| (77.0 * c[0] + 150.0 * c[1] + 29.0 * c[2]) / 256.0;
    let (light, dark) = (lum(skin_tone(0.0)), lum(skin_tone(1.0)));
    assert!(
        light > 150.0 && dark < 90.0 && dark > 50.0,
        "{light} {dark}"
    );
    let n = 600;
    let (mut sleeves, mut at_wrist, mut kinds) = (0, 0, [0usize; 3]);
    for i in 0..n {
        let l = Appearance::photo_like(17, i);
        assert_eq!(l, Appearance::photo_like(17, i));
        assert!(l.skin >= dark * 0.95 && l.skin <= light * 1.05, "{l:?}");
        assert!((lum(l.skin_tint) - 1.0).abs() < 1e-4);
        assert!((lum(l.background_tint) - 1.0).abs() < 1e-4);
        let sk = l.skin_rgb();
        assert!(
            sk[0] >= sk[1] && sk[1] >= sk[2] * 0.95,
            "skin is warm: {sk:?}"
        );
        let kind = [
            BackgroundKind::Bright,
            BackgroundKind::Mid,
            BackgroundKind::Dark,
        ]
        .iter()
        .position(|k| {
            let (lo, hi) = k.luma_range();
            l.background >= lo - 0.01 && l.background <= hi + 0.01
        })
        .expect("background in one of the kinds' ranges");
        kinds[kind] += 1;
        assert!((0.05..=0.3).contains(&l.shadow));
        assert!((30.0..=200.0).contains(&l.shadow_distance_mm));
        assert!((6.0..=20.0).contains(&l.shadow_blur_mm));
        assert!((0.0..=0.35).contains(&l.vignette));
        assert!((0.25..=0.7).contains(&l.blur_sigma));
        assert!((0.3..=2.0).contains(&l.noise_sigma));
        assert!((0.2..=0.8).contains(&l.noise_chroma));
        assert!((0.85..=1.35).contains(&l.scale));
        assert!(l.rotation_deg.abs() <= 15.0 && !l.mirror);
        assert!(l.turn_deg.abs() <= 30.0 && l.tilt_deg.abs() <= 12.0);
        assert!((0.2..=0.6).contains(&l.wrap));
        if let Some(s) = l.sleeve {
            sleeves += 1;
            assert!((0.0..=130.0).contains(&s.start_mm));
            at_wrist += (s.start_mm < 15.0) as usize;
            assert!(s.rgb.iter().all(|c| (0.0..=235.0).contains(c)));
        }
    }
    let frac = |k: usize| k as f32 / n as f32;
    assert!((frac(sleeves) - 0.65).abs() < 0.07, "{sleeves}");
    assert!((at_wrist as f32 / sleeves as f32 - 0.25).abs() < 0.08);
    assert!((frac(kinds[0]) - 0.55).abs() < 0.07, "{kinds:?}");
    assert!((frac(kinds[2]) - 0.2).abs() < 0.06, "{kinds:?}");
    assert_ne!(Appearance::photo_like(1, 0), Appearance::photo_like(2, 0));
}

#[test]
fn wide_turned_photo_looks_turn_their_share_up_to_side_on_and_change_nothing_else() {
    use hand_render::{NEAR_TURN_DEG, WIDE_TURN_DEG, photo_turn_deg};
    // No wide share: the original ±30° draw, bit for bit.
    for k in 0..=1000 {
        let u = k as f32 / 1000.0 * 0.999_999;
        assert_eq!(photo_turn_deg(u, 0.0), -30.0 + 60.0 * u);
    }
    for i in 0..50 {
        assert_eq!(
            Appearance::photo_like_turned(9, i, 0.0),
            Appearance::photo_like(9, i)
        );
    }
    let n = 2000;
    let (mut wide, mut left) = (0, 0);
    for i in 0..n {
        let (a, b) = (
            Appearance::photo_like(9, i),
            Appearance::photo_like_turned(9, i, 0.4),
        );
        // Only the turn differs.
        assert_eq!(
            Appearance {
                turn_deg: a.turn_deg,
                ..b
            },
            a
        );
        assert!(b.turn_deg.abs() <= WIDE_TURN_DEG, "{}", b.turn_deg);
        if b.turn_deg.abs() > NEAR_TURN_DEG {
            wide += 1;
            left += (b.turn_deg < 0.0) as usize;
        }
    }
    assert!(
        (wide as f32 / n as f32 - 0.4).abs() < 0.04,
        "{wide} of {n} wide"
    );
    assert!(
        (left as f32 / wide as f32 - 0.5).abs() < 0.06,
        "{left} of {wide} left"
    );
    // The draw is monotonic within each part and covers both ends; shares clamp.
    assert_eq!(photo_turn_deg(0.0, 0.4), -NEAR_TURN_DEG);
    assert_eq!(photo_turn_deg(0.6, 0.4), -NEAR_TURN_DEG);
    assert!((photo_turn_deg(0.799_99, 0.4) + WIDE_TURN_DEG).abs() < 0.01);
    assert!((photo_turn_deg(0.999_99, 0.4) - WIDE_TURN_DEG).abs() < 0.01);
    assert_eq!(photo_turn_deg(0.3, -1.0), photo_turn_deg(0.3, 0.0));
    let all_wide = photo_turn_deg(0.3, 2.0);
    assert!(all_wide.abs() >= NEAR_TURN_DEG && all_wide.abs() <= WIDE_TURN_DEG);
}

#[test]
fn photo_framing_gives_hands_as_tall_as_in_small_photographs() {
    let r = photo();
    let sk = forward_kinematics(&pose("paper"), &HandShape::default());
    let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
    for i in 0..200 {
        let look = Appearance::photo_like(4, i);
        let cam = r.pinhole(&look);
        let a = cam.project(sk.wrist()).unwrap();
        let b = cam
            .project(sk.fingertip(hand_model::Digit::Middle))
            .unwrap();
        let tall = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        lo = lo.min(tall);
        hi = hi.max(tall);
    }
    assert!(lo >= 60.0 && hi <= 100.0 && hi - lo > 25.0, "{lo}–{hi} px");
    // Anti-aliased: the supersampled frame has levels between hand and background at its
    // edges; its hand pixels are those covered by at least half their rays.
    let look = quiet(Appearance::database());
    let f = r.render(&pose("paper"), &HandShape::default(), &look);
    assert_eq!((f.width, f.height), (100, 100));
    let bg = look.background as u8;
    let between = f.grey.iter().filter(|&&g| g > bg + 10 && g < 100).count();
    assert!(between > 50, "{between} edge pixels");
    let single = Renderer::new(RenderConfig {
        supersample: 1,
        ..RenderConfig::photo()
    })
    .render(&pose("paper"), &HandShape::default(), &look);
    let (a, b) = (f.hand_pixels() as f32, single.hand_pixels() as f32);
    assert!((a / b - 1.0).abs() < 0.05, "{a} vs {b}");
    for i in 0..f.prim.len() {
        assert_eq!(f.prim[i] == NO_PRIMITIVE, f.depth[i].is_infinite());
    }
}

#[test]
fn mirrored_photo_like_frames_are_exact_flips() {
    let r = photo();
    let mut look = Appearance::photo_like(6, 2);
    look.noise_sigma = 0.0;
    look.shadow = 0.4;
    look.light_dir = [0.0, 0.4, 1.0];
    // Mirroring comes before the in-plane rotation and shift: without them the mirrored
    // frame is the flipped one.
    look.rotation_deg = 0.0;
    look.shift[0] = 0.0;
    let p = pose("asl_3");
    let a = r.render(&p, &HandShape::default(), &look);
    let b = r.render(&p, &HandShape::default(), &look.clone().mirrored());
    let (w, h) = (a.width, a.height);
    let mut off = 0;
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let (u, v) = (
                    a.rgb[3 * (y * w + x) + c],
                    b.rgb[3 * (y * w + w - 1 - x) + c],
                );
                off += ((u as i32 - v as i32).abs() > 1) as usize;
            }
            assert_eq!(a.prim[y * w + x], b.prim[y * w + w - 1 - x]);
        }
    }
    assert_eq!(off, 0, "{off} channels differ by more than rounding");
}

#[test]
fn colour_noise_keeps_the_grey_noise_and_colours_the_channels() {
    let r = renderer();
    let mut look = quiet(Appearance::database());
    look.noise_sigma = 3.0;
    look.noise_chroma = 1.0;
    look.noise_seed = 4;
    let f = r.render(&pose("rock"), &HandShape::default(), &look);
    let bg: Vec<usize> = (0..f.grey.len())
        .filter(|&i| f.prim[i] == NO_PRIMITIVE)
        .collect();
    let sd = |v: &dyn Fn(usize) -> f32| {
        let m = bg.iter().map(|&i| v(i)).sum::<f32>() / bg.len() as f32;
        (bg.iter().map(|&i| (v(i) - m).powi(2)).sum::<f32>() / bg.len() as f32).sqrt()
    };
    let g = sd(&|i| f.grey[i] as f32);
    assert!((g - 3.0).abs() < 0.35, "grey sd {g}");
    let red_minus_green = sd(&|i| f.rgb[3 * i] as f32 - f.rgb[3 * i + 1] as f32);
    assert!(red_minus_green > 2.0, "{red_minus_green}");
}

#[test]
fn turned_and_tilted_views_move_the_hand_as_documented() {
    let r = renderer();
    let mut look = Appearance::database();
    let flat = r.render(&pose("paper"), &HandShape::default(), &look);
    let mean_depth = |f: &Frame, ids: std::ops::RangeInclusive<u16>| {
        let v: Vec<f32> = (0..f.prim.len())
            .filter(|&i| ids.contains(&f.prim[i]))
            .map(|i| f.depth[i])
            .collect();
        assert!(!v.is_empty(), "{ids:?} not in view");
        v.iter().sum::<f32>() / v.len() as f32
    };
    // Turned by +40°: the thumb (9–11) comes nearer the camera than the little finger
    // (21–23), much more than in the square-on view, and the hand shows narrower.
    look.turn_deg = 40.0;
    let turned = r.render(&pose("paper"), &HandShape::default(), &look);
    assert!(turned.hand_pixels() < flat.hand_pixels() * 9 / 10);
    let spread = |f: &Frame| mean_depth(f, 21..=23) - mean_depth(f, 9..=11);
    assert!(
        spread(&turned) > spread(&flat) + 30.0,
        "{} {}",
        spread(&turned),
        spread(&flat)
    );
    look.turn_deg = -40.0;
    let back = r.render(&pose("paper"), &HandShape::default(), &look);
    assert!(spread(&back) < spread(&flat) - 30.0);
    // Tilted by +20°: the middle finger (15–17) leans toward the camera.
    look.turn_deg = 0.0;
    look.tilt_deg = 20.0;
    let tilted = r.render(&pose("paper"), &HandShape::default(), &look);
    assert!(mean_depth(&tilted, 15..=17) < mean_depth(&flat, 15..=17) - 15.0);
}

#[test]
fn wrapped_light_softens_only_the_dark_side() {
    let r = renderer();
    let mut look = Appearance::database();
    look.light_dir = [0.8, 0.0, 0.6];
    let plain = r.render(&pose("paper"), &HandShape::default(), &look);
    look.wrap = 0.5;
    let wrapped = r.render(&pose("paper"), &HandShape::default(), &look);
    assert_eq!(plain.prim, wrapped.prim);
    let mut lighter = 0;
    for i in 0..plain.grey.len() {
        if plain.prim[i] == NO_PRIMITIVE {
            assert_eq!(plain.grey[i], wrapped.grey[i]);
            continue;
        }
        // (x + w)/(1 + w) ≥ x for x ≤ 1: never darker, equal where the light falls square on.
        assert!(wrapped.grey[i] as i32 >= plain.grey[i] as i32 - 1);
        if plain.grey[i] as f32 <= look.darkest_skin() + 0.5 {
            // Beyond the terminator: wrapped light still reaches part of it.
            lighter += (wrapped.grey[i] > plain.grey[i]) as usize;
        }
    }
    assert!(lighter > 100, "{lighter}");
    // The brightest pixel (the light square on) is the same.
    let max = |f: &Frame| *f.grey.iter().max().unwrap() as i32;
    assert!((max(&plain) - max(&wrapped)).abs() <= 1);
}
