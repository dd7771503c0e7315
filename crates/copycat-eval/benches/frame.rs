//! The per-frame path, frame → 22 angles (`estimator::Estimator`: features, projection, the
//! database's angle regressor, the tracker's step), a first frame's (every axial scale
//! tried), and its parts, on held-out frames against the fixture database (or $COPYCAT_DB).
#![allow(missing_docs)] // criterion_group! generates undocumented functions

use std::path::PathBuf;

use copycat_eval::SyntheticConfig;
use criterion::{Criterion, criterion_group, criterion_main};
use hand_db::Database;
use hlac::GrayView;
use som_index::SearchScratch;
use tracker::TrackerConfig;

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
    let mut estimator = db.estimator(TrackerConfig::default()).expect("estimator");
    let view = |i: usize| {
        let f = &frames[i % frames.len()];
        GrayView::new(&f.data, f.width, f.height).expect("view")
    };
    let mut i = 0usize;
    c.bench_function("frame_to_angles", |b| {
        b.iter(|| {
            i += 1;
            let r = estimator.estimate(view(i)).expect("estimate");
            std::hint::black_box(r.angles);
        })
    });
    // A first frame (after a reset, or after a frame without a hand): read at every axial
    // scale and searched coarse-to-fine; then the same with the one scale.
    let mut one = db.estimator(TrackerConfig::default()).expect("estimator");
    one.set_axial_scales(&[1.0]).expect("one scale");
    for (name, est) in [
        ("first_frame", &mut estimator),
        ("first_frame_one_scale", &mut one),
    ] {
        c.bench_function(name, |b| {
            b.iter(|| {
                i += 1;
                est.reset();
                let r = est.estimate(view(i)).expect("estimate");
                std::hint::black_box(r.angles);
            })
        });
    }
    c.bench_function("features_only", |b| {
        b.iter(|| {
            i += 1;
            std::hint::black_box(estimator.query_features(view(i)).expect("features")[0]);
        })
    });
    let query = estimator.query().to_vec();
    let regressor = db.regressor().expect("the database has a regressor");
    let mut direct = vec![0f32; regressor.dim_out()];
    let mut regressor_scratch = estimator::RegressorScratch::default();
    c.bench_function("regressor", |b| {
        b.iter(|| {
            regressor
                .predict_into(&query, &mut direct, &mut regressor_scratch)
                .expect("regressor");
            std::hint::black_box(direct[0]);
        })
    });
    let index = db.index();
    let mut scratch = SearchScratch::new();
    c.bench_function("exhaustive_search", |b| {
        b.iter(|| {
            let hits = index
                .search_exhaustive(&query, 1, &mut scratch)
                .expect("search");
            std::hint::black_box(hits[0]);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
