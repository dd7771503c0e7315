//! A toy database: a 2-D manifold (u, v) in [0, 1]² embedded smoothly in 24 features, with the
//! payload (100·u, 100·v).

use som_index::{Index, IndexConfig};

pub const DIM: usize = 24;
pub const SIDE: usize = 40;

pub fn embed(u: f32, v: f32, out: &mut [f32]) {
    for (k, o) in out.iter_mut().enumerate() {
        let a = 1.0 + k as f32 * 0.37;
        let b = 0.5 + (k % 5) as f32 * 0.61;
        *o = (a * u * 3.0 + b * v * 2.0 + k as f32).sin() + 0.3 * (b * u * 4.0 - a * v).cos();
    }
}

pub fn toy_index() -> Index {
    let mut features = Vec::new();
    let mut payloads = Vec::new();
    let mut f = [0f32; DIM];
    for i in 0..SIDE {
        for j in 0..SIDE {
            let (u, v) = (i as f32 / (SIDE - 1) as f32, j as f32 / (SIDE - 1) as f32);
            embed(u, v, &mut f);
            features.extend_from_slice(&f);
            payloads.extend_from_slice(&[100.0 * u, 100.0 * v]);
        }
    }
    Index::build(&features, DIM, &payloads, 2, &IndexConfig::default()).expect("toy index")
}

/// A smooth path with one jump at frame `jump`.
pub fn path(frames: usize, jump: usize) -> Vec<(f32, f32)> {
    (0..frames)
        .map(|t| {
            let s = t as f32 / frames as f32;
            if t < jump {
                (0.2 + 0.3 * s, 0.3 + 0.2 * (6.0 * s).sin().abs())
            } else {
                (0.85 - 0.2 * s, 0.9 - 0.1 * s)
            }
        })
        .collect()
}
