//! The feature projection on one frame's features, at the pipeline's sizes: 2,112 features
//! (1,600 contour HLAC counts and the 512-value thumbnail), about a quarter of them non-zero,
//! to 128 coordinates.

#![allow(missing_docs)] // criterion_group! generates undocumented functions

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use estimator::Projection;

/// Deterministic values in [0, 1) (splitmix64), so the bench needs no RNG crate.
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn project(c: &mut Criterion) {
    let (dim_in, dim_out) = (2112, 128);
    let mut u = uniform(7);
    let weights: Vec<f32> = (0..dim_in * dim_out)
        .map(|_| (u() * 2.0 - 1.0) as f32)
        .collect();
    let bias: Vec<f32> = (0..dim_out).map(|_| (u() * 127.0) as f32).collect();
    let p = Projection::from_parts(dim_in, dim_out, weights, bias).expect("projection");
    // Counts where the hand's outline runs, zero elsewhere.
    let x: Vec<f32> = (0..dim_in)
        .map(|_| {
            if u() < 0.75 {
                0.0
            } else {
                (u() * 30.0).floor() as f32
            }
        })
        .collect();
    let mut out = vec![0f32; dim_out];
    c.bench_function("projection 2112 -> 128", |b| {
        b.iter(|| p.apply(black_box(&x), &mut out).expect("apply"))
    });
}

criterion_group!(benches, project);
criterion_main!(benches);
