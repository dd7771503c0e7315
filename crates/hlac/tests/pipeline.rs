//! Preprocessing: eq. (1), the contour operator's invariances, localisation.

use hlac::{
    ContourConfig, ContourExtractor, FeaturePipeline, GrayView, PipelineConfig, ReduceScratch,
    SquareRegion, ThumbnailConfig, reduce_into,
};

/// A synthetic "hand" in unit coordinates (palm disc, four fingers, a thumb, a forearm
/// going down): true where the shape covers point (u, v); v grows downwards.
fn shape(u: f32, v: f32) -> bool {
    shape_with_arm(u, v, f32::INFINITY)
}

/// The same with the forearm ending at `v = arm_end` (a floating object when it is short).
fn shape_with_arm(u: f32, v: f32, arm_end: f32) -> bool {
    let palm = u * u + (v - 0.1) * (v - 0.1) < 0.16;
    let arm = u.abs() < 0.22 && v > 0.1 && v < arm_end;
    let finger = (0..4).any(|k| {
        let cx = -0.27 + 0.18 * k as f32;
        (u - cx).abs() < 0.06 && v > -0.85 + 0.08 * (k as f32 - 1.5).abs() && v < 0.0
    });
    let thumb = (u - 0.48).abs() < 0.07 && v > -0.3 && v < 0.15;
    palm || arm || finger || thumb
}

/// Renders `shape` at centre (cx, cy) and scale s (pixels per unit), 4×4 supersampled,
/// object `fg` on background `bg`.
fn render(w: usize, h: usize, cx: f32, cy: f32, s: f32, fg: u8, bg: u8) -> Vec<u8> {
    render_shape(w, h, cx, cy, s, fg, bg, shape)
}

#[allow(clippy::too_many_arguments)]
fn render_shape(
    w: usize,
    h: usize,
    cx: f32,
    cy: f32,
    s: f32,
    fg: u8,
    bg: u8,
    shape: impl Fn(f32, f32) -> bool,
) -> Vec<u8> {
    let mut img = vec![bg; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut hits = 0;
            for sy in 0..4 {
                for sx in 0..4 {
                    let px = x as f32 + (sx as f32 + 0.5) / 4.0;
                    let py = y as f32 + (sy as f32 + 0.5) / 4.0;
                    hits += u32::from(shape((px - cx) / s, (py - cy) / s));
                }
            }
            let t = hits as f32 / 16.0;
            img[y * w + x] = (bg as f32 + t * (fg as f32 - bg as f32)).round() as u8;
        }
    }
    img
}

fn features(img: &[u8], w: usize, h: usize, cfg: PipelineConfig) -> Vec<f32> {
    let mut p = FeaturePipeline::new(cfg).unwrap();
    let mut out = vec![0f32; p.feature_len()];
    p.features(GrayView::new(img, w, h).unwrap(), &mut out)
        .unwrap();
    out
}

/// Relative L1 distance of two feature vectors.
fn dist(a: &[f32], b: &[f32]) -> f32 {
    let d: f32 = a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum();
    let n: f32 = a.iter().chain(b).map(|x| x.abs()).sum();
    2.0 * d / n.max(1e-9)
}

#[test]
fn eq1_block_means_and_vertical_centring() {
    let (w, h) = (320, 240);
    let f: Vec<u8> = (0..w * h)
        .map(|i| ((i % w) * 3 + (i / w) * 7) as u8)
        .collect();
    let view = GrayView::new(&f, w, h).unwrap();
    let mut out = vec![0u8; 64 * 64];
    reduce_into(
        view,
        SquareRegion::paper(w, h),
        64,
        &mut out,
        &mut ReduceScratch::new(),
    )
    .unwrap();
    assert_eq!(
        SquareRegion::paper(w, h),
        SquareRegion {
            x: 0,
            y: -40,
            side: 320
        }
    );
    for i in 0..64usize {
        for j in 0..64usize {
            // Rows 8..56 are the frame's 5×5 blocks; above and below, the edge rows repeat.
            let sum: u32 = (0..5)
                .flat_map(|k| (0..5).map(move |l| (k, l)))
                .map(|(k, l)| {
                    let y = (i as i64 * 5 - 40 + k).clamp(0, 239) as usize;
                    u32::from(f[y * w + j * 5 + l as usize])
                })
                .sum();
            let want = (sum as f32 / 25.0).round_ties_even() as u8;
            assert_eq!(out[i * 64 + j], want, "row {i} col {j}");
        }
    }
}

#[test]
fn reduction_works_for_any_size() {
    let mut scratch = ReduceScratch::new();
    let mut out = vec![0u8; 64 * 64];
    for (w, h) in [(1, 1), (100, 100), (64, 64), (5, 3000), (3000, 5), (63, 65)] {
        let f = vec![77u8; w * h];
        let view = GrayView::new(&f, w, h).unwrap();
        reduce_into(view, SquareRegion::paper(w, h), 64, &mut out, &mut scratch).unwrap();
        assert!(out.iter().all(|&v| v == 77), "{w}x{h}");
    }
    // 64×64 in, 64×64 out: the identity.
    let f: Vec<u8> = (0..4096).map(|i| (i * 13 % 256) as u8).collect();
    reduce_into(
        GrayView::new(&f, 64, 64).unwrap(),
        SquareRegion::paper(64, 64),
        64,
        &mut out,
        &mut scratch,
    )
    .unwrap();
    assert_eq!(out, f);
}

#[test]
fn frames_too_large_for_the_sums_are_errors_not_wrapped_features() {
    // A block's 32-bit sum holds 4,104² pixels of 255: one block of a 4,104-pixel row is
    // still reduced exactly, one of 4,105 pixels is refused.
    let mut scratch = ReduceScratch::new();
    let mut one = [0u8; 1];
    for (w, ok) in [(4104, true), (4105, false)] {
        let f = vec![255u8; w];
        let view = GrayView::new(&f, w, 1).unwrap();
        let r = reduce_into(view, SquareRegion::paper(w, 1), 1, &mut one, &mut scratch);
        match r {
            Ok(()) if ok => assert_eq!(one[0], 255),
            Err(hlac::HlacError::FrameTooLarge { max_side, .. }) if !ok => {
                assert_eq!(max_side, 4104)
            }
            other => panic!("{w}: {other:?}"),
        }
    }
    // The pipeline refuses a frame with a side over MAX_FRAME_SIDE, whatever its config.
    let w = hlac::MAX_FRAME_SIDE + 1;
    let f = vec![200u8; w];
    for cfg in [PipelineConfig::default(), PipelineConfig::localised()] {
        let mut p = FeaturePipeline::new(cfg).unwrap();
        let mut out = vec![0f32; p.feature_len()];
        let e = p
            .features(GrayView::new(&f, w, 1).unwrap(), &mut out)
            .unwrap_err();
        assert!(e.to_string().contains("too large"), "{e}");
    }
}

#[test]
fn contour_is_independent_of_lighting_and_polarity() {
    let (w, h) = (320, 240);
    let base = features(
        &render(w, h, 160.0, 120.0, 110.0, 200, 40),
        w,
        h,
        PipelineConfig::default(),
    );
    assert!(base.iter().sum::<f32>() > 100.0);
    for (fg, bg) in [(120, 30), (250, 150), (40, 200), (90, 230)] {
        let f = features(
            &render(w, h, 160.0, 120.0, 110.0, fg, bg),
            w,
            h,
            PipelineConfig::default(),
        );
        eprintln!("lighting fg {fg} bg {bg}: {:.4}", dist(&base, &f));
        assert!(
            dist(&base, &f) < 0.03,
            "fg {fg} bg {bg}: {}",
            dist(&base, &f)
        );
    }
}

#[test]
fn contour_lines_are_one_pixel_wide_with_edge_value_one() {
    let img = render(64, 64, 32.0, 30.0, 25.0, 200, 30);
    let mut c = ContourExtractor::new(ContourConfig::default()).unwrap();
    let mut out = vec![0u8; 64 * 64];
    let seg = c
        .extract(GrayView::new(&img, 64, 64).unwrap(), &mut out)
        .unwrap();
    assert!(seg.found && seg.object_is_bright);
    assert!(out.iter().all(|&v| v <= 1));
    assert!(out.iter().filter(|&&v| v == 1).count() > 50);
    // Thin: no 2×2 block of contour pixels (a one-pixel line never fills one).
    let mut blocks = 0;
    for y in 0..63 {
        for x in 0..63 {
            let s = out[y * 64 + x]
                + out[y * 64 + x + 1]
                + out[(y + 1) * 64 + x]
                + out[(y + 1) * 64 + x + 1];
            blocks += usize::from(s == 4);
        }
    }
    assert!(blocks <= 2, "{blocks} filled 2x2 blocks");
    // The arm leaves the image at the bottom: no line along the image edge.
    assert_eq!(out[63 * 64 + 32], 0);
}

#[test]
fn internal_edges_follow_discontinuities_inside_the_object() {
    // A bright disc with a darker bar across it (a finger over the palm).
    let (w, h) = (64, 64);
    let mut img = vec![30u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as f32 - 32.0, y as f32 - 32.0);
            if dx * dx + dy * dy < 400.0 {
                img[y * w + x] = if (dy - 2.0).abs() < 3.0 { 130 } else { 220 };
            }
        }
    }
    let view = GrayView::new(&img, w, h).unwrap();
    let mut on = ContourExtractor::new(ContourConfig::default()).unwrap();
    let mut off = ContourExtractor::new(ContourConfig {
        internal_edges: false,
        ..ContourConfig::default()
    })
    .unwrap();
    let (mut a, mut b) = (vec![0u8; w * h], vec![0u8; w * h]);
    on.extract(view, &mut a).unwrap();
    off.extract(view, &mut b).unwrap();
    let count = |v: &[u8], y: usize| (20..44).filter(|&x| v[y * w + x] == 1).count();
    // The bar's edges (rows ≈ 31 and ≈ 37) are drawn only with internal edges on.
    let inner_on: usize = (28..40).map(|y| count(&a, y)).sum();
    let inner_off: usize = (28..40).map(|y| count(&b, y)).sum();
    assert_eq!(inner_off, 0);
    eprintln!("internal edge pixels: {inner_on}");
    assert!(inner_on >= 30, "{inner_on}");
    // Silhouette pixels are the same in both.
    assert!(b.iter().zip(&a).all(|(&s, &t)| s <= t));
}

#[test]
fn localisation_makes_features_shift_and_scale_invariant() {
    let (w, h) = (320, 240);
    let paper = PipelineConfig::default();
    let loc = PipelineConfig::localised();
    // A floating object (short arm, touching no border) and one leaving the bottom.
    for (name, arm_end) in [("floating", 0.6f32), ("cut", f32::INFINITY)] {
        let shape = move |u, v| shape_with_arm(u, v, arm_end);
        let base_img = render_shape(w, h, 160.0, 110.0, 60.0, 200, 40, shape);
        let (base_p, base_l) = (
            features(&base_img, w, h, paper),
            features(&base_img, w, h, loc),
        );
        for (cx, cy, s) in [
            (110.0, 90.0, 60.0),
            (213.3, 127.6, 60.0),
            (147.5, 101.2, 60.0),
            (160.0, 110.0, 45.0),
            (140.0, 100.0, 75.0),
        ] {
            let img = render_shape(w, h, cx, cy, s, 200, 40, shape);
            let (dp, dl) = (
                dist(&base_p, &features(&img, w, h, paper)),
                dist(&base_l, &features(&img, w, h, loc)),
            );
            eprintln!(
                "{name} shift/scale ({cx}, {cy}, {s}): fixed placement {dp:.3}, localised {dl:.3}"
            );
            assert!(
                dl < 0.3,
                "{name} ({cx}, {cy}, {s}): localised distance {dl}"
            );
            assert!(
                dl < 0.5 * dp,
                "{name} ({cx}, {cy}, {s}): localised {dl} vs fixed {dp}"
            );
        }
    }
}

#[test]
fn localisation_ignores_how_much_of_a_cut_object_is_visible() {
    // The arm leaves the bottom of the frame; moving the object down shows less of the arm.
    // The crop is anchored at the top and sized by the width, so features barely change.
    let (w, h) = (320, 240);
    let loc = PipelineConfig::localised();
    let mut p = FeaturePipeline::new(loc).unwrap();
    let mut base = vec![0f32; 1600];
    let img = render(w, h, 160.0, 100.0, 70.0, 200, 40);
    p.features(GrayView::new(&img, w, h).unwrap(), &mut base)
        .unwrap();
    let located = p.last_located().unwrap();
    assert_eq!(located.touches, [false, false, false, true], "{located:?}");
    for dy in [10.0, 25.0] {
        let img = render(w, h, 160.0, 100.0 + dy, 70.0, 200, 40);
        let f = features(&img, w, h, loc);
        eprintln!("cut object, dy {dy}: localised {:.3}", dist(&base, &f));
        assert!(dist(&base, &f) < 0.15, "dy {dy}: {}", dist(&base, &f));
    }
}

/// `render_shape` with the shape turned by `deg` degrees (the shape's up turned like
/// [`hlac::TurnedSquare`]'s: x right, y down).
#[allow(clippy::too_many_arguments)]
fn render_turned(
    w: usize,
    h: usize,
    cx: f32,
    cy: f32,
    s: f32,
    deg: f32,
    fg: u8,
    bg: u8,
) -> Vec<u8> {
    let (sn, cs) = deg.to_radians().sin_cos();
    // Frame offset (dx, dy) = R (u, v) s, so (u, v) = Rᵀ (dx, dy) / s.
    render_shape(w, h, 0.0, 0.0, 1.0, fg, bg, move |x, y| {
        let (dx, dy) = (x - cx, y - cy);
        shape((cs * dx + sn * dy) / s, (-sn * dx + cs * dy) / s)
    })
}

#[test]
fn derotation_measures_the_arm_and_makes_features_rotation_invariant() {
    let (w, h) = (320, 240);
    let on = PipelineConfig::localised();
    let mut off = on;
    if let Some(l) = off.localise.as_mut() {
        l.derotate = false;
    }
    let base = render_turned(w, h, 160.0, 105.0, 65.0, 0.0, 210, 30);
    let (base_on, base_off) = (features(&base, w, h, on), features(&base, w, h, off));
    let mut p = FeaturePipeline::new(on).unwrap();
    let mut f = vec![0f32; p.feature_len()];
    let (mut sum_on, mut sum_off) = (0.0, 0.0);
    for deg in [-14.0f32, -7.0, 5.0, 12.0] {
        let img = render_turned(w, h, 160.0, 105.0, 65.0, deg, 210, 30);
        p.features(GrayView::new(&img, w, h).unwrap(), &mut f)
            .unwrap();
        let turned = p.last_located().and_then(|l| l.turned).unwrap();
        assert!(
            (turned.angle.to_degrees() - deg).abs() < 1.0,
            "turned by {deg}°, measured {}°",
            turned.angle.to_degrees()
        );
        let d_on = dist(&base_on, &f);
        let d_off = dist(&base_off, &features(&img, w, h, off));
        eprintln!("turned {deg}°: derotated {d_on:.3}, not derotated {d_off:.3}");
        // Each side of the box is found to a pixel, and the cut axis is sized from the
        // width (× along_cap), so a pixel of width changes the scale by ≈ 2 %.
        assert!(d_on < 0.4, "{deg}°: derotated distance {d_on}");
        assert!(d_on < d_off, "{deg}°: derotated {d_on} vs {d_off}");
        (sum_on, sum_off) = (sum_on + d_on, sum_off + d_off);
    }
    assert!(
        sum_on < 0.5 * sum_off,
        "derotated {sum_on} vs not derotated {sum_off} over all angles"
    );
}

#[test]
fn no_rotation_is_measured_without_exactly_one_cut_border() {
    // A floating object (touching no border): the turned reduction is used at 0°.
    let (w, h) = (320, 240);
    let img = render_shape(w, h, 160.0, 115.0, 60.0, 200, 40, |u, v| {
        shape_with_arm(u, v, 0.6)
    });
    let mut p = FeaturePipeline::new(PipelineConfig::localised()).unwrap();
    let mut f = vec![0f32; p.feature_len()];
    p.features(GrayView::new(&img, w, h).unwrap(), &mut f)
        .unwrap();
    let located = p.last_located().unwrap();
    assert_eq!(located.touches, [false; 4]);
    assert_eq!(located.turned.unwrap().angle, 0.0);
}

#[test]
fn turned_reduction_at_zero_matches_block_means_and_turns_by_quarter_turns() {
    use hlac::{TurnedScratch, TurnedSquare, reduce_turned_into};
    // A smooth image: bilinear resampling of block means stays within a few grey levels
    // of eq. (1) at 0°, and a quarter turn of the square equals the image turned.
    let (w, h) = (128, 128);
    let img: Vec<u8> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            (100.0 + 60.0 * (x / 17.0).sin() + 40.0 * (y / 23.0).cos()) as u8
        })
        .collect();
    let view = GrayView::new(&img, w, h).unwrap();
    let size = 32;
    let mut plain = vec![0u8; size * size];
    reduce_into(
        view,
        SquareRegion {
            x: 16,
            y: 16,
            side: 96,
        },
        size,
        &mut plain,
        &mut ReduceScratch::new(),
    )
    .unwrap();
    let mut scratch = TurnedScratch::new();
    let mut turned = vec![0u8; size * size];
    let square = |angle: f32| TurnedSquare {
        cx: 64.0,
        cy: 64.0,
        side: 96.0,
        angle,
    };
    reduce_turned_into(view, square(0.0), size, &mut turned, &mut scratch).unwrap();
    let worst = plain
        .iter()
        .zip(&turned)
        .map(|(a, b)| (i32::from(*a) - i32::from(*b)).abs())
        .max()
        .unwrap();
    assert!(worst <= 6, "0° turned vs block means: worst {worst}");
    // Quarter turn: output (i, j) reads square point (u, v) → frame (cx − v, cy + u).
    let mut quarter = vec![0u8; size * size];
    reduce_turned_into(
        view,
        square(std::f32::consts::FRAC_PI_2),
        size,
        &mut quarter,
        &mut scratch,
    )
    .unwrap();
    let mut worst = 0;
    for i in 0..size {
        for j in 0..size {
            // u ↔ j, v ↔ i; frame column from −v, row from u.
            let expect = turned[j * size + (size - 1 - i)];
            worst = worst.max((i32::from(quarter[i * size + j]) - i32::from(expect)).abs());
        }
    }
    assert!(worst <= 3, "quarter turn: worst {worst}");
    // Bad squares are refused, not turned into garbage.
    for bad in [
        TurnedSquare {
            side: f32::NAN,
            ..square(0.0)
        },
        TurnedSquare {
            side: 0.0,
            ..square(0.0)
        },
        TurnedSquare {
            cx: f32::INFINITY,
            ..square(0.0)
        },
    ] {
        assert!(reduce_turned_into(view, bad, size, &mut turned, &mut scratch).is_err());
    }
}

fn with_thumbnail(side: usize) -> PipelineConfig {
    PipelineConfig {
        thumbnail: Some(ThumbnailConfig { side, scale: 1.0 }),
        ..PipelineConfig::localised()
    }
}

#[test]
fn thumbnail_follows_the_hlac_features() {
    let (w, h) = (320, 240);
    let img = render(w, h, 150.0, 130.0, 90.0, 190, 30);
    let plain = features(&img, w, h, PipelineConfig::localised());
    let cfg = with_thumbnail(16);
    assert_eq!(cfg.feature_len(), 1600 + 512);
    let f = features(&img, w, h, cfg);
    assert_eq!(f.len(), 2112);
    // The HLAC part is untouched.
    assert_eq!(&f[..1600], &plain[..]);
    // Coverage: the mean over blocks is the fraction of the working image that is object.
    let mut p = FeaturePipeline::new(cfg).unwrap();
    p.prepare(GrayView::new(&img, w, h).unwrap()).unwrap();
    let contour = p.config().contour.unwrap();
    let mut ex = ContourExtractor::new(contour).unwrap();
    let mut c = vec![0u8; 64 * 64];
    ex.extract(p.working_image(), &mut c).unwrap();
    let mut mask = vec![0u8; 64 * 64];
    ex.mask_into(&mut mask).unwrap();
    let area = mask.iter().map(|&m| m as f32).sum::<f32>() / 4096.0;
    let cover = &f[1600..1856];
    let mean_cover = cover.iter().sum::<f32>() / 256.0;
    assert!((mean_cover - area).abs() < 1e-4, "{mean_cover} vs {area}");
    assert!(
        area > 0.2 && area < 0.8,
        "the hand fills part of the image: {area}"
    );
    assert!(cover.iter().all(|&v| (0.0..=1.0).contains(&v)));
    // Shading: the object is flat, so a fully covered block reads its grey value over the
    // object's mean (the bright class's mean, which the anti-aliased edge pulls a little
    // below 190); blocks touching that edge read a little less.
    let want = 190.0 / ex.segmentation().bright_mean;
    let shade = &f[1856..];
    let full: Vec<f32> = cover
        .iter()
        .zip(shade)
        .filter(|&(&cv, _)| cv == 1.0)
        .map(|(_, &sv)| sv)
        .collect();
    assert!(full.len() > 40, "{} fully covered blocks", full.len());
    assert!(full.iter().all(|&sv| (sv - want).abs() < 0.15), "{full:?}");
    let flat = full.iter().filter(|&&sv| (sv - want).abs() < 1e-4).count();
    assert!(
        flat * 10 >= full.len() * 6,
        "{flat} of {} blocks read {want}",
        full.len()
    );
}

#[test]
fn thumbnail_ignores_light_and_skin() {
    let (w, h) = (320, 240);
    let base = features(
        &render(w, h, 160.0, 120.0, 100.0, 200, 40),
        w,
        h,
        with_thumbnail(16),
    );
    for (fg, bg) in [(120, 20), (250, 60), (160, 10)] {
        let f = features(
            &render(w, h, 160.0, 120.0, 100.0, fg, bg),
            w,
            h,
            with_thumbnail(16),
        );
        let d = dist(&base[1600..], &f[1600..]);
        assert!(d < 0.03, "fg {fg} bg {bg}: thumbnail moved by {d}");
    }
}

#[test]
fn thumbnail_config_errors() {
    let no_contour = PipelineConfig {
        contour: None,
        ..with_thumbnail(16)
    };
    let e = FeaturePipeline::new(no_contour).unwrap_err().to_string();
    assert!(e.contains("thumbnail"), "{e}");
    let e = FeaturePipeline::new(with_thumbnail(7))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ThumbnailConfig.side"), "{e}");
    let mut p = FeaturePipeline::new(with_thumbnail(16)).unwrap();
    let img = vec![0u8; 64 * 64];
    let mut out = vec![0u8; 1600];
    let e = p
        .features_u8(GrayView::new(&img, 64, 64).unwrap(), &mut out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("thumbnail"), "{e}");
}

/// The shape as a colour scene: a skin-coloured hand with a shaded edge on a blue-grey
/// backdrop with a gradient, so the colour mask has something to find and every channel
/// varies.
fn colour_scene(w: usize, h: usize) -> Vec<u8> {
    let cover = render(w, h, 0.5 * w as f32, 0.5 * h as f32, 0.3 * h as f32, 255, 0);
    let mut rgb = Vec::with_capacity(3 * w * h);
    for y in 0..h {
        for x in 0..w {
            let t = f32::from(cover[y * w + x]) / 255.0;
            let bg = [90.0 + 40.0 * x as f32 / w as f32, 100.0, 120.0];
            let skin = [205.0 - 30.0 * y as f32 / h as f32, 150.0, 120.0];
            rgb.extend((0..3).map(|c| (bg[c] + t * (skin[c] - bg[c])).round() as u8));
        }
    }
    rgb
}

/// Planar YUV of an RGB image: 4:4:4 samples averaged over each chroma sample's pixels.
fn planes_of(rgb: &[u8], w: usize, h: usize, s: hlac::Subsampling) -> Vec<u8> {
    let yuv: Vec<[u8; 3]> = rgb
        .chunks_exact(3)
        .map(|p| hlac::rgb_to_yuv(p[0], p[1], p[2]))
        .collect();
    let (cw, ch) = s.plane_size(w, h);
    let (kx, ky) = (w.div_ceil(cw), h.div_ceil(ch));
    let mut planes: Vec<u8> = yuv.iter().map(|p| p[0]).collect();
    for c in [1, 2] {
        for cy in 0..ch {
            for cx in 0..cw {
                let (mut sum, mut n) = (0u32, 0u32);
                for y in cy * ky..((cy + 1) * ky).min(h) {
                    for x in cx * kx..((cx + 1) * kx).min(w) {
                        sum += u32::from(yuv[y * w + x][c]);
                        n += 1;
                    }
                }
                planes.push((sum / n) as u8);
            }
        }
    }
    planes
}

/// A YUV frame is read as its RGB conversion: exactly where the pipeline converts whole
/// frames (the grey stages) or single pixels; where the mask averages several taps, it
/// converts their mean once, which moves a channel by a level or two, so its mask may
/// differ from the RGB frame's in a few edge pixels.
#[test]
fn a_yuv_frame_gives_the_features_of_its_rgb_conversion() {
    use hlac::{FrameView, RgbView, Subsampling, YuvFormat, YuvView};
    for (w, h) in [(320, 240), (161, 121), (64, 48)] {
        let scene = colour_scene(w, h);
        for s in [Subsampling::S420, Subsampling::S422, Subsampling::S444] {
            for full_range in [false, true] {
                let format = YuvFormat {
                    subsampling: s,
                    full_range,
                };
                let planes = planes_of(&scene, w, h, s);
                let yuv = YuvView::new(&planes, w, h, format).unwrap();
                let mut rgb = Vec::new();
                yuv.to_rgb(&mut rgb);
                let rgb = RgbView::new(&rgb, w, h).unwrap();
                for cfg in [
                    PipelineConfig::segmented(),
                    PipelineConfig::localised(),
                    PipelineConfig::default(),
                ] {
                    let exact = cfg.segment.is_none();
                    let mut p = FeaturePipeline::new(cfg).unwrap();
                    let mut from_yuv = vec![0f32; p.feature_len()];
                    let mut from_rgb = vec![0f32; p.feature_len()];
                    p.features(FrameView::Rgb(rgb), &mut from_rgb).unwrap();
                    let mask_rgb = p.working_image().data_packed().to_vec();
                    p.features(FrameView::Yuv(yuv), &mut from_yuv).unwrap();
                    let mask_yuv = p.working_image().data_packed().to_vec();
                    let what = format!("{w}x{h} {format:?} exact {exact}");
                    assert!(from_yuv.iter().any(|&v| v != 0.0), "{what}: found");
                    if exact {
                        let same = from_yuv
                            .iter()
                            .zip(&from_rgb)
                            .all(|(a, b)| a.to_bits() == b.to_bits());
                        assert!(same, "{what}");
                    } else {
                        let differ = mask_yuv.iter().zip(&mask_rgb).filter(|(a, b)| a != b);
                        let object = mask_rgb.iter().filter(|&&v| v != 0).count();
                        let differ = differ.count();
                        assert!(object > 200, "{what}: {object}");
                        assert!(differ * 100 <= object, "{what}: {differ} of {object}");
                        let d = dist(&from_yuv, &from_rgb);
                        // A contour pixel or two moves a few HLAC counts.
                        assert!(d < 0.06, "{what}: distance {d}");
                    }
                }
            }
        }
    }
}

/// The shading image covers exactly the working mask, centres on 128, follows the light
/// across the hand, and leaves the features as they were.
#[test]
fn the_shading_image_lies_on_the_mask_and_changes_nothing_else() {
    use hlac::{FrameView, RgbView};
    let (w, h) = (160, 120);
    let scene = colour_scene(w, h);
    let rgb = RgbView::new(&scene, w, h).unwrap();
    let mut p = FeaturePipeline::new(PipelineConfig::segmented()).unwrap();
    let mut plain = vec![0f32; p.feature_len()];
    p.features(FrameView::Rgb(rgb), &mut plain).unwrap();
    assert!(p.shading_image().is_none(), "off by default");
    p.set_shading(true);
    let mut shaded = vec![0f32; p.feature_len()];
    p.features(FrameView::Rgb(rgb), &mut shaded).unwrap();
    assert_eq!(plain, shaded);
    let mask = p.working_image().data_packed().to_vec();
    let shade = p.shading_image().unwrap().data_packed().to_vec();
    let on: Vec<f64> = mask
        .iter()
        .zip(&shade)
        .map(|(&m, &s)| {
            assert_eq!(m != 0, s != 0);
            f64::from(s)
        })
        .filter(|&s| s != 0.0)
        .collect();
    assert!(on.len() > 200, "{}", on.len());
    let mean = on.iter().sum::<f64>() / on.len() as f64;
    assert!((mean - 128.0).abs() < 2.0, "{mean}");
    // The light varies over the hand (the skin darkens down the frame) and the shading
    // shows it; the same scene a fifth darker gives the same shading, within a level or
    // two, where both masks agree.
    let spread = on.iter().map(|s| (s - mean).abs()).sum::<f64>() / on.len() as f64;
    assert!(spread > 10.0, "{spread}");
    let dim: Vec<u8> = scene
        .iter()
        .map(|&v| (f32::from(v) * 0.8).round() as u8)
        .collect();
    p.prepare(FrameView::Rgb(RgbView::new(&dim, w, h).unwrap()))
        .unwrap();
    let dim_shade = p.shading_image().unwrap().data_packed().to_vec();
    let both: Vec<(u8, u8)> = shade
        .iter()
        .zip(&dim_shade)
        .filter(|(a, b)| **a != 0 && **b != 0)
        .map(|(&a, &b)| (a, b))
        .collect();
    assert!(
        both.len() * 10 >= on.len() * 9,
        "{} of {}",
        both.len(),
        on.len()
    );
    let close = both.iter().filter(|(a, b)| a.abs_diff(*b) <= 3).count();
    assert!(close * 100 >= both.len() * 95, "{close} of {}", both.len());
    // Turning it off again, or a pipeline without the segment stage, gives none.
    p.set_shading(false);
    assert!(p.shading_image().is_none());
    let mut q = FeaturePipeline::new(PipelineConfig::localised()).unwrap();
    q.set_shading(true);
    q.prepare(FrameView::Rgb(rgb)).unwrap();
    assert!(q.shading_image().is_none());
}

/// Rows of the working image's mask: (top row, widest row's width, that row).
fn mask_extent(p: &FeaturePipeline) -> (usize, usize, usize) {
    let w = p.working_image();
    let s = w.width();
    let top = (0..s).find(|&y| w.row(y).iter().any(|&v| v != 0)).unwrap();
    let (wide, row) = (0..s)
        .map(|y| (w.row(y).iter().filter(|&&v| v != 0).count(), y))
        .max()
        .unwrap();
    (top, wide, row)
}

/// An axial scale squashes (or lengthens) the hand along its axis about the palm centre's
/// row and keeps its width; 1 is the plain square, bit for bit; bad scales are refused.
#[test]
fn the_axial_scale_squashes_the_hand_along_its_axis_about_the_palm() {
    use hlac::{Axial, FrameView, RgbView};
    let (w, h) = (160, 120);
    let scene = colour_scene(w, h);
    let rgb = RgbView::new(&scene, w, h).unwrap();
    let cfg = PipelineConfig::segmented();
    let mut p = FeaturePipeline::new(cfg).unwrap();
    assert_eq!(p.axial_scale(), 1.0);
    let mut plain = vec![0f32; p.feature_len()];
    p.features(FrameView::Rgb(rgb), &mut plain).unwrap();
    assert_eq!(p.last_placement().unwrap().axial, Axial::SAME);
    let (top, wide, _) = mask_extent(&p);
    let palm = cfg.segment.unwrap().palm;
    let centre_row = cfg.size as f32 * palm.centre_in_square()[1];
    let reach = centre_row - top as f32;
    assert!(reach > 10.0, "{reach}");
    for scale in [0.7f32, 0.85, 1.15] {
        p.set_axial_scale(scale).unwrap();
        let mut out = vec![0f32; p.feature_len()];
        p.features(FrameView::Rgb(rgb), &mut out).unwrap();
        let pl = p.last_placement().unwrap();
        assert_eq!(pl.axial.pitch, 1.0 / scale);
        let (t, wd, _) = mask_extent(&p);
        let r = centre_row - t as f32;
        assert!(
            (r - scale * reach).abs() <= 1.5,
            "{scale}: reach {r} against {reach}"
        );
        assert!(wd.abs_diff(wide) <= 2, "{scale}: width {wd} against {wide}");
        assert_ne!(out, plain, "{scale}");
    }
    // Read again at another scale, the same frame gives what a whole read gives, bit for
    // bit; a frame of another size is read whole.
    for (first, again) in [(0.7f32, 1.15f32), (1.0, 0.85), (1.15, 1.0)] {
        p.set_axial_scale(first).unwrap();
        let mut a = vec![0f32; p.feature_len()];
        p.features(FrameView::Rgb(rgb), &mut a).unwrap();
        p.set_axial_scale(again).unwrap();
        p.features_again(FrameView::Rgb(rgb), &mut a).unwrap();
        let mut whole = vec![0f32; p.feature_len()];
        let mut q = FeaturePipeline::new(cfg).unwrap();
        q.set_axial_scale(again).unwrap();
        q.features(FrameView::Rgb(rgb), &mut whole).unwrap();
        assert!(
            a.iter()
                .zip(&whole)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
        assert_eq!(p.last_placement(), q.last_placement());
        assert_eq!(
            p.working_image().data_packed(),
            q.working_image().data_packed()
        );
    }
    let small = colour_scene(80, 60);
    let small = RgbView::new(&small, 80, 60).unwrap();
    let (mut a, mut b) = (vec![0f32; p.feature_len()], vec![0f32; p.feature_len()]);
    p.features_again(FrameView::Rgb(small), &mut a).unwrap();
    p.features(FrameView::Rgb(small), &mut b).unwrap();
    assert_eq!(a, b);
    assert!(
        p.features_again(FrameView::Rgb(small), &mut a[1..])
            .is_err()
    );
    // Back to 1: the same bits as never set.
    p.set_axial_scale(1.0).unwrap();
    let mut again = vec![0f32; p.feature_len()];
    p.features(FrameView::Rgb(rgb), &mut again).unwrap();
    assert!(
        again
            .iter()
            .zip(&plain)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
    for bad in [0.2f32, 4.5, 0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert!(p.set_axial_scale(bad).is_err(), "{bad}");
    }
    assert_eq!(p.axial_scale(), 1.0, "a refused scale changes nothing");
    // Axial::SAME moves nothing, bit for bit; another pitch keeps its anchor.
    for v in [-31.7f32, -0.1, 0.0, 1e-7, 12.25] {
        assert_eq!(Axial::SAME.apply(v).to_bits(), v.to_bits());
    }
    let a = Axial {
        pitch: 1.25,
        anchor: 6.0,
    };
    assert_eq!(a.apply(6.0), 6.0);
    assert_eq!(a.apply(10.0), 11.0);
}
