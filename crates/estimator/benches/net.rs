//! The network's forward pass on one working image, at the default layer sizes (the cost it
//! adds to every frame of a database that embeds it).

#![allow(missing_docs)] // criterion_group! generates undocumented functions

use criterion::{Criterion, criterion_group, criterion_main};
use estimator::{Net, NetConfig, NetScratch};

fn disc(side: usize, r: f32, cx: f32) -> Vec<u8> {
    (0..side * side)
        .map(|i| {
            let (x, y) = (
                (i % side) as f32 - cx,
                (i / side) as f32 - side as f32 / 2.0,
            );
            u8::from(x * x + y * y < r * r)
        })
        .collect()
}

fn forward(c: &mut Criterion) {
    let config = NetConfig {
        epochs: 1,
        ..NetConfig::default()
    };
    let side = config.shape.input;
    // A briefly trained network: its weights are ordinary values, not zeros.
    let masks: Vec<u8> = (0..16)
        .flat_map(|i| disc(side, 10.0 + i as f32, 30.0))
        .collect();
    let targets: Vec<f32> = (0..16 * config.shape.outputs)
        .map(|i| (i % 90) as f32)
        .collect();
    let net = Net::fit(&masks, &targets, &config).expect("fit");
    let image = disc(side, 18.0, 28.0);
    let mut out = vec![0f32; net.outputs()];
    let mut scratch = NetScratch::default();
    c.bench_function(
        &format!("net forward, {} parameters", net.shape().parameters()),
        |b| {
            b.iter(|| {
                net.predict(&image, &mut out, &mut scratch)
                    .expect("predict")
            })
        },
    );
}

criterion_group!(benches, forward);
criterion_main!(benches);
