//! The hand mask holds on other backgrounds and skin tones (the sample photos' hands
//! composited), and matches renders' true masks.

use std::path::PathBuf;

use camera::{Frame, read_image};
use copycat_eval::mask_check::{Backdrop, Skin, composite_iou, iou, render_iou};
use hand_model::HandShape;
use hand_render::{Appearance, RenderConfig, Renderer};
use hlac::MaskConfig;

fn photos() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/sign-digits-sample");
    let all = copycat_eval::sign_digits::photos(&dir).unwrap();
    assert_eq!(all.len(), 240, "the fixture sample");
    // Two of every 24: one from the dataset's first sessions, one from the spread half.
    all.into_iter()
        .enumerate()
        .filter(|(i, _)| i % 12 == 5)
        .map(|(_, (p, _))| p)
        .collect()
}

#[test]
fn the_mask_holds_on_other_backgrounds_and_skin_tones() {
    let mut frame = Frame::default();
    let paths = photos();
    assert_eq!(paths.len(), 20);
    for (bname, backdrop) in Backdrop::ALL {
        for (sname, skin) in Skin::ALL {
            let mut v = Vec::new();
            for p in &paths {
                read_image(p, &mut frame).unwrap();
                v.push(composite_iou(&frame, backdrop, skin, MaskConfig::default()).unwrap());
            }
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let worst = v.iter().copied().fold(1.0, f64::min);
            assert!(
                mean >= 0.95 && worst >= 0.75,
                "{bname}, {sname}: mean IoU {mean:.3}, worst {worst:.3}"
            );
        }
    }
}

#[test]
fn the_mask_matches_renders_true_masks() {
    let renderer = Renderer::new(RenderConfig::default());
    let postures = hand_model::default_postures().unwrap();
    let mut v = Vec::new();
    for (i, p) in postures.iter().enumerate().step_by(3) {
        let shape = HandShape::sample(5, i as u64);
        for look in [Appearance::database(), Appearance::sample(11, i as u64)] {
            let f = renderer.render(&shape.limits().clamp(&p.pose), &shape, &look);
            v.push(render_iou(&f, MaskConfig::default()).unwrap());
        }
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let worst = v.iter().copied().fold(1.0, f64::min);
    assert!(
        mean >= 0.93 && worst >= 0.8,
        "mean IoU {mean:.3}, worst {worst:.3}"
    );
}

#[test]
fn iou_of_known_masks() {
    assert_eq!(iou(&[1, 1, 0, 0], &[1, 0, 1, 0]), 1.0 / 3.0);
    assert_eq!(iou(&[0, 0], &[0, 0]), 1.0);
    assert_eq!(iou(&[1, 1], &[0, 0]), 0.0);
}
