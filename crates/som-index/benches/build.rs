//! Build time of a 15,000 × 1,600 index (synthetic clustered data, 22-value payloads) with
//! the default configuration, using every rayon thread.
//!
//! `cargo bench -p som-index --bench build -- --warm-up-time 1 --measurement-time 3`
#![allow(missing_docs)] // criterion_group! generates an undocumented public function.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use som_index::synthetic::{Synthetic, SyntheticSpec};
use som_index::{Index, IndexConfig};

fn bench(c: &mut Criterion) {
    let synth = Synthetic::new(SyntheticSpec::default());
    let (f, p) = synth.generate(15_000);
    let config = IndexConfig::default();
    let mut g = c.benchmark_group("build");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    g.bench_function("15000x1600", |b| {
        b.iter(|| {
            black_box(
                Index::build(&f, 1600, &p, 22, &config)
                    .unwrap()
                    .bottom_class_count(),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
