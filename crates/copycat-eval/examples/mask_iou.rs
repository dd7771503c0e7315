//! The hand mask against other backgrounds and skin tones, and against renders' true masks.
//!
//! `cargo run --release -p copycat-eval --example mask_iou [PHOTO_DIR]`
//!
//! PHOTO_DIR (default `fixtures/sign-digits-sample`) holds the photos (folders 0..9). Every
//! photo's hand, cut out by its own mask, is composited onto each backdrop in each skin tone
//! of `copycat_eval::mask_check`, masked again, and compared with its own mask; then renders
//! of every key posture (reference hand and 8 individuals, the database look and camera-like
//! looks) are compared with their true masks. Printed: mean and worst IoU per case.

use std::path::PathBuf;

use camera::{Frame, read_image};
use copycat_eval::mask_check::{Backdrop, Skin, composite_iou, render_iou};
use hand_model::HandShape;
use hand_render::{Appearance, RenderConfig, Renderer};
use hlac::MaskConfig;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("fixtures/sign-digits-sample"));
    let photos = copycat_eval::sign_digits::photos(&dir)?;
    let config = MaskConfig::default();
    let mut frame = Frame::default();
    println!("{} photos under {}", photos.len(), dir.display());
    println!(
        "{:<24} {:<16} {:>9} {:>9}",
        "backdrop", "skin", "mean IoU", "worst"
    );
    for (bname, backdrop) in Backdrop::ALL {
        for (sname, skin) in Skin::ALL {
            let mut v = Vec::new();
            for (path, _) in &photos {
                read_image(path, &mut frame)?;
                v.push(composite_iou(&frame, backdrop, skin, config)?);
            }
            let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
            let worst = v.iter().copied().fold(1.0, f64::min);
            println!("{bname:<24} {sname:<16} {mean:>9.3} {worst:>9.3}");
        }
    }
    let renderer = Renderer::new(RenderConfig::default());
    let postures = hand_model::default_postures()?;
    for (lname, camera_like) in [("database look", false), ("camera-like looks", true)] {
        let mut v = Vec::new();
        for k in 0..9u64 {
            let shape = if k == 0 {
                HandShape::default()
            } else {
                HandShape::sample(99, k)
            };
            for (i, p) in postures.iter().enumerate() {
                let look = if camera_like {
                    Appearance::sample(7, k * 100 + i as u64)
                } else {
                    Appearance::database()
                };
                let f = renderer.render(&shape.limits().clamp(&p.pose), &shape, &look);
                v.push(render_iou(&f, config)?);
            }
        }
        let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
        let worst = v.iter().copied().fold(1.0, f64::min);
        println!(
            "{:<41} {mean:>9.3} {worst:>9.3}  ({} renders)",
            format!("renders, {lname}"),
            v.len()
        );
    }
    Ok(())
}
