//! Search latency on synthetic clustered data, 1,600 features and 22-value payloads.
//!
//! `cargo bench -p som-index --bench search -- --warm-up-time 1 --measurement-time 3`
//!
//! 15,000 entries are organised by `Index::build`; the 150,000-entry index adds the rest by
//! `Index::insert`. Set `SOM_INDEX_BENCH_1M=1` to add a 1,000,000-entry index (6.4 GB of
//! features, a few minutes to insert).
#![allow(missing_docs)] // criterion_group! generates an undocumented public function.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use som_index::synthetic::{Synthetic, SyntheticSpec};
use som_index::{Index, IndexConfig, SearchScratch};

const FD: usize = 1600;
const PD: usize = 22;
const BUILT: usize = 15_000;
const QUERIES: usize = 256;
const SIGMA: f32 = 8.0;

fn synth() -> Synthetic {
    Synthetic::new(SyntheticSpec {
        feature_dim: FD,
        payload_dim: PD,
        ..Default::default()
    })
}

fn grow(index: &mut Index, synth: &Synthetic, to: usize) {
    index.reserve(to - index.len());
    let mut f = vec![0.0f32; FD];
    let mut p = vec![0.0f32; PD];
    let mut scratch = SearchScratch::new();
    for i in index.len()..to {
        synth.item(i as u64, &mut f, &mut p);
        index.insert_with(&f, &p, &mut scratch).expect("insert");
    }
}

/// Queries: items spread over the whole index plus noise, with each item's class.
fn queries(index: &Index, synth: &Synthetic) -> (Vec<f32>, Vec<u32>) {
    let mut q = vec![0.0f32; QUERIES * FD];
    let mut from = Vec::with_capacity(QUERIES);
    for (j, out) in q.chunks_exact_mut(FD).enumerate() {
        let i = (j as u64 * 2_654_435_761) % index.len() as u64;
        synth.query(&index.feature(i as u32), j as u64, SIGMA, out);
        from.push(index.class_of(i as u32));
    }
    (q, from)
}

fn bench(c: &mut Criterion) {
    let synth = synth();
    let (f, p) = synth.generate(BUILT);
    let mut index = Index::build(&f, FD, &p, PD, &IndexConfig::default()).expect("build");
    drop((f, p));
    let mut s = SearchScratch::new();
    let (q, from) = queries(&index, &synth);
    let mut g = c.benchmark_group("search_15k");
    let mut j = 0usize;
    g.bench_function("exhaustive", |b| {
        b.iter(|| {
            j = (j + 1) % QUERIES;
            black_box(
                index
                    .search_exhaustive(&q[j * FD..(j + 1) * FD], 1, &mut s)
                    .unwrap()[0],
            )
        })
    });
    g.bench_function("coarse", |b| {
        b.iter(|| {
            j = (j + 1) % QUERIES;
            black_box(
                index
                    .search_coarse(&q[j * FD..(j + 1) * FD], 1, &mut s)
                    .unwrap()[0],
            )
        })
    });
    g.bench_function("neighbourhood", |b| {
        b.iter(|| {
            j = (j + 1) % QUERIES;
            black_box(
                index
                    .search_neighbourhood(&q[j * FD..(j + 1) * FD], from[j], 1, &mut s)
                    .unwrap()[0],
            )
        })
    });
    // Integer queries, as a camera frame's HLAC counts are: the exact integer kernel.
    let qi: Vec<f32> = q.iter().map(|v| v.round().clamp(0.0, 255.0)).collect();
    g.bench_function("exhaustive_int", |b| {
        b.iter(|| {
            j = (j + 1) % QUERIES;
            black_box(
                index
                    .search_exhaustive(&qi[j * FD..(j + 1) * FD], 1, &mut s)
                    .unwrap()[0],
            )
        })
    });
    g.bench_function("coarse_int", |b| {
        b.iter(|| {
            j = (j + 1) % QUERIES;
            black_box(
                index
                    .search_coarse(&qi[j * FD..(j + 1) * FD], 1, &mut s)
                    .unwrap()[0],
            )
        })
    });
    g.bench_function("neighbourhood_int", |b| {
        b.iter(|| {
            j = (j + 1) % QUERIES;
            black_box(
                index
                    .search_neighbourhood(&qi[j * FD..(j + 1) * FD], from[j], 1, &mut s)
                    .unwrap()[0],
            )
        })
    });
    g.bench_function("neighbourhood_tracked_int", |b| {
        b.iter(|| {
            black_box(
                index
                    .search_neighbourhood(&qi[..FD], from[0], 1, &mut s)
                    .unwrap()[0],
            )
        })
    });
    // Tracking: successive frames query the same neighbourhood (as a tracked hand does).
    g.bench_function("neighbourhood_tracked", |b| {
        b.iter(|| {
            black_box(
                index
                    .search_neighbourhood(&q[..FD], from[0], 1, &mut s)
                    .unwrap()[0],
            )
        })
    });
    g.finish();

    let mut sizes = vec![150_000usize];
    if std::env::var_os("SOM_INDEX_BENCH_1M").is_some() {
        sizes.push(1_000_000);
    }
    for n in sizes {
        grow(&mut index, &synth, n);
        let (q, from) = queries(&index, &synth);
        let mut g = c.benchmark_group(format!("search_{}k", n / 1000));
        g.bench_function("neighbourhood", |b| {
            b.iter(|| {
                j = (j + 1) % QUERIES;
                black_box(
                    index
                        .search_neighbourhood(&q[j * FD..(j + 1) * FD], from[j], 1, &mut s)
                        .unwrap()[0],
                )
            })
        });
        let qi: Vec<f32> = q.iter().map(|v| v.round().clamp(0.0, 255.0)).collect();
        g.bench_function("neighbourhood_int", |b| {
            b.iter(|| {
                j = (j + 1) % QUERIES;
                black_box(
                    index
                        .search_neighbourhood(&qi[j * FD..(j + 1) * FD], from[j], 1, &mut s)
                        .unwrap()[0],
                )
            })
        });
        g.bench_function("coarse", |b| {
            b.iter(|| {
                j = (j + 1) % QUERIES;
                black_box(
                    index
                        .search_coarse(&q[j * FD..(j + 1) * FD], 1, &mut s)
                        .unwrap()[0],
                )
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
