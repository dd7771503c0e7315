//! The per-frame path, frame → 22 angles: features (hlac's single function), the database's angle regressor and the tracker step,
//! on held-out frames against the fixture database (or $COPYCAT_DB).
#![allow(missing_docs)] // criterion_group! generates undocumented functions

use std::path::PathBuf;

use camera::SyntheticConfig;
use criterion::{Criterion, criterion_group, criterion_main};
use hand_db::Database;
use hlac::GrayView;
use som_index::SearchScratch;
use tracker::{Tracker, TrackerConfig};

fn db_path() -> PathBuf {
    std::env::var_os("COPYCAT_DB")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/db/small.ccdb")
        })
}

fn bench(c: &mut Criterion) {
    let db = Database::load(&db_path()).expect("database (run cargo xtask fixtures)");
    let config = SyntheticConfig {
        frames: 200,
        ..SyntheticConfig::default()
    };
    let (frames, _) = copycat_eval::held_out_frames(&db, &config).expect("frames");
    let mut pipeline = db.feature_pipeline().expect("pipeline");
    let mut features = vec![0f32; pipeline.feature_len()];
    let mut tracker = Tracker::new(TrackerConfig::default()).expect("tracker");
    let index = db.index();
    let mut out = [0f32; 22];
    let mut i = 0usize;
    c.bench_function("frame_to_angles", |b| {
        b.iter(|| {
            let f = &frames[i % frames.len()];
            i += 1;
            let view = GrayView::new(&f.data, f.width, f.height).expect("view");
            pipeline.features(view, &mut features).expect("features");
            let direct = pipeline.direct_estimate(&features).expect("regressor");
            let est = tracker.step_with(index, &features, direct).expect("step");
            std::hint::black_box(est.entry);
            out.copy_from_slice(tracker.payload());
            std::hint::black_box(&out);
        })
    });
    c.bench_function("features_only", |b| {
        b.iter(|| {
            let f = &frames[i % frames.len()];
            i += 1;
            let view = GrayView::new(&f.data, f.width, f.height).expect("view");
            pipeline.features(view, &mut features).expect("features");
            std::hint::black_box(&features);
        })
    });
    c.bench_function("regressor", |b| {
        b.iter(|| {
            let direct = pipeline.direct_estimate(&features).expect("regressor");
            std::hint::black_box(direct.map(|d| d[0]));
        })
    });
    let mut scratch = SearchScratch::new();
    c.bench_function("exhaustive_search", |b| {
        b.iter(|| {
            let hits = index
                .search_exhaustive(&features, 1, &mut scratch)
                .expect("search");
            std::hint::black_box(hits[0]);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
