//! Criterion benches of the HLAC stage and the whole pipeline (one thread).

use criterion::{BenchmarkId, Criterion, black_box, criterion_group, criterion_main};
use hlac::{FeaturePipeline, GrayView, Hlac, HlacConfig, Kernel, PipelineConfig, reference};

/// Deterministic pseudo-random bytes (xorshift), so the bench needs no RNG crate.
fn noise(n: usize, seed: u64) -> Vec<u8> {
    let mut s = seed | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        })
        .collect()
}

/// A 320×240 frame: a bright blob with "fingers" on a darker, slightly noisy background,
/// an arm leaving the bottom.
fn frame() -> Vec<u8> {
    let (w, h) = (320usize, 240usize);
    let n = noise(w * h, 7);
    let mut f = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (x as f32, y as f32);
            let palm = ((fx - 160.0) / 55.0).powi(2) + ((fy - 140.0) / 50.0).powi(2) < 1.0;
            let arm = (fx - 160.0).abs() < 35.0 && fy > 150.0;
            let finger = (0..4).any(|k| {
                let cx = 125.0 + 23.0 * k as f32;
                (fx - cx).abs() < 8.0 && fy > 50.0 + 6.0 * (k as f32 - 1.5).abs() && fy < 130.0
            });
            let base = if palm || arm || finger {
                190.0 - 0.2 * fy
            } else {
                40.0
            };
            f[y * w + x] = (base + (n[y * w + x] as f32 - 128.0) * 0.05) as u8;
        }
    }
    f
}

fn bench_hlac(c: &mut Criterion) {
    let grey = noise(64 * 64, 3);
    let binary: Vec<u8> = grey.iter().map(|&v| u8::from(v > 160)).collect();
    let cfg = HlacConfig::default();
    let mut out = vec![0f32; cfg.feature_len()];
    let mut counts = vec![0u32; cfg.feature_len()];
    let mut g = c.benchmark_group("hlac_64x64");
    let mut kernels = vec![Kernel::Portable];
    if Kernel::Avx512.is_supported() {
        kernels.push(Kernel::Avx512);
    }
    for &k in &kernels {
        let mut h = Hlac::new(cfg).unwrap();
        h.set_kernel(k).unwrap();
        let bv = GrayView::new(&binary, 64, 64).unwrap();
        let gv = GrayView::new(&grey, 64, 64).unwrap();
        g.bench_with_input(BenchmarkId::new("binary", k.name()), &bv, |b, v| {
            b.iter(|| h.binary(black_box(*v), &mut out).unwrap())
        });
        g.bench_with_input(BenchmarkId::new("grey", k.name()), &gv, |b, v| {
            b.iter(|| h.grey(black_box(*v), &mut out).unwrap())
        });
    }
    let bv = GrayView::new(&binary, 64, 64).unwrap();
    let gv = GrayView::new(&grey, 64, 64).unwrap();
    g.bench_function("binary/reference", |b| {
        b.iter(|| reference::binary_reference(black_box(bv), &cfg, &mut counts).unwrap())
    });
    g.bench_function("grey/reference", |b| {
        b.iter(|| reference::grey_reference(black_box(gv), &cfg, &mut out).unwrap())
    });
    g.finish();
}

fn bench_pipeline(c: &mut Criterion) {
    let f = frame();
    let view = GrayView::new(&f, 320, 240).unwrap();
    let mut g = c.benchmark_group("pipeline_320x240");
    for (name, cfg) in [
        ("paper", PipelineConfig::default()),
        ("localised", PipelineConfig::localised()),
        (
            "grey_no_contour",
            PipelineConfig {
                contour: None,
                ..PipelineConfig::default()
            },
        ),
    ] {
        let mut p = FeaturePipeline::new(cfg).unwrap();
        let mut out = vec![0f32; p.feature_len()];
        g.bench_function(name, |b| {
            b.iter(|| p.features(black_box(view), &mut out).unwrap())
        });
    }
    let mut p = FeaturePipeline::new(PipelineConfig::localised()).unwrap();
    g.bench_function("localised_prepare_only", |b| {
        b.iter(|| p.prepare(black_box(view)).unwrap())
    });
    g.finish();
}

// The macros generate undocumented functions.
#[allow(missing_docs)]
mod group {
    use super::*;
    criterion_group!(benches, bench_hlac, bench_pipeline);
}
criterion_main!(group::benches);
