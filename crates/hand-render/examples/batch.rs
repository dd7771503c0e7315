//! Times rendering a batch of frames with rayon: the paper's database is 15,000 images.
//!
//! `cargo run --release -p hand-render --example batch -- [COUNT] [THREADS]`
//! (defaults 15000 and 2). Poses cycle through the key postures with interpolation, each
//! image has its own sampled individual, as the database builder would render them.

use std::time::Instant;

use hand_model::{HandShape, default_postures};
use hand_render::{Appearance, Frame, RenderConfig, Renderer};
use rayon::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let count: usize = args
        .next()
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(15_000);
    let threads: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(2);
    let postures = default_postures()?;
    let renderer = Renderer::new(RenderConfig::default());
    let look = Appearance::database();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let start = Instant::now();
    // Each worker reuses one frame; a checksum keeps the work from being optimised away.
    let checksum: u64 = pool.install(|| {
        (0..count)
            .into_par_iter()
            .map_init(
                || Frame::new(0, 0),
                |frame, i| {
                    let a = &postures[i % postures.len()].pose;
                    let b = &postures[(i / postures.len() + 1) % postures.len()].pose;
                    let pose = a.lerp(b, (i % 7) as f32 / 7.0);
                    let shape = HandShape::sample(1, i as u64);
                    let pose = shape.limits().clamp(&pose);
                    renderer.render_into(&pose, &shape, &look, frame);
                    frame.grey.iter().map(|&g| g as u64).sum::<u64>()
                },
            )
            .sum()
    });
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{count} frames of 320x240 on {threads} threads: {secs:.2} s wall ({:.3} ms/frame/thread), checksum {checksum}",
        secs * 1000.0 * threads as f64 / count as f64
    );
    // On a shared machine wall time includes waiting for a core; CPU time does not.
    if let Some(cpu) = cpu_seconds() {
        println!(
            "process CPU time {cpu:.2} s ({:.3} ms of CPU per frame)",
            cpu * 1000.0 / count as f64
        );
    }
    Ok(())
}

/// User + system CPU seconds of this process (Linux `/proc/self/stat`, 100 ticks/s).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}
