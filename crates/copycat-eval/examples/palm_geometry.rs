//! Where the hand lies around its palm, in palm radii: the numbers behind hlac's
//! `PalmConfig` (the working square's side and offset, the wrist cut).
//!
//! `cargo run --release -p copycat-eval --example palm_geometry [INDIVIDUALS]`
//!
//! Renders every key posture for the reference hand and `INDIVIDUALS` sampled ones (default
//! 16), finds the palm and the wrist as the segment stage does, and prints, over the hand's
//! mask after the cut, how far it reaches ahead of the palm centre (fingertips), behind it
//! and to either side, in palm radii (largest over postures, and the 95th percentile).

use hand_model::{HandShape, default_postures};
use hand_render::{Appearance, RenderConfig, Renderer};
use hlac::{FeaturePipeline, PipelineConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let individuals: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(16);
    let postures = default_postures()?;
    let renderer = Renderer::new(RenderConfig::default());
    let mut pipeline = FeaturePipeline::new(PipelineConfig::segmented())?;
    let (mut ahead, mut behind, mut side, mut radius) = (vec![], vec![], vec![], vec![]);
    let mut worst: (f32, String) = (0.0, String::new());
    for k in 0..=individuals {
        let shape = if k == 0 {
            HandShape::default()
        } else {
            HandShape::sample(2024, k)
        };
        for p in &postures {
            let pose = shape.limits().clamp(&p.pose);
            let f = renderer.render(&pose, &shape, &Appearance::database());
            pipeline.prepare(hlac::GrayView::new(&f.grey, f.width, f.height)?)?;
            let (Some(pl), Some(mask)) = (pipeline.last_placement(), pipeline.last_mask()) else {
                continue;
            };
            let b = pl.block as f32;
            let (cx, cy) = (pl.palm.centre.0 / b, pl.palm.centre.1 / b);
            let r = pl.palm.radius / b;
            let (ux, uy) = pl.palm.axis;
            let (mut a, mut bh, mut s) = (f32::MIN, f32::MIN, 0f32);
            for y in 0..mask.height() {
                for (x, &m) in mask.row(y).iter().enumerate() {
                    if m == 0 {
                        continue;
                    }
                    let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                    let along = dx * ux + dy * uy;
                    let across = dx * -uy + dy * ux;
                    a = a.max(along / r);
                    bh = bh.max(-along / r);
                    s = s.max(across.abs() / r);
                }
            }
            if a > worst.0 {
                worst = (a, format!("{} (individual {k})", p.name));
            }
            ahead.push(a);
            behind.push(bh);
            side.push(s);
            radius.push(pl.palm.radius);
        }
    }
    let q = |v: &mut Vec<f32>, p: f64| {
        v.sort_by(f32::total_cmp);
        v[((v.len() as f64 - 1.0) * p).round() as usize]
    };
    println!(
        "{} renders; palm radius p50 {:.1} px (frame)",
        ahead.len(),
        q(&mut radius, 0.5)
    );
    for (name, v) in [
        ("ahead (fingertips)", &mut ahead),
        ("behind (after the cut)", &mut behind),
        ("to the side (|across|)", &mut side),
    ] {
        println!(
            "{name:<24} p50 {:.2}  p95 {:.2}  max {:.2}  (palm radii)",
            q(v, 0.5),
            q(v, 0.95),
            q(v, 1.0)
        );
    }
    println!("farthest ahead: {:.2} r, {}", worst.0, worst.1);
    Ok(())
}
