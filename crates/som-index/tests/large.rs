//! The sampled build: the SOM of a sample, the other entries assigned, then re-organised.

use std::sync::OnceLock;

use som_index::synthetic::{Synthetic, SyntheticSpec};
use som_index::{FeatureRows, Index, IndexConfig, IndexError, SampledBuildReport, SearchScratch};

const FD: usize = 256;
const PD: usize = 22;
const N: usize = 3000;
const SAMPLE: usize = 600;
/// The sample the build uses: at most N / 20.
const USED: usize = N / som_index::CELL_RATIO;
const SIGMA: f32 = 8.0;

fn synth(integer: bool) -> Synthetic {
    Synthetic::new(SyntheticSpec {
        feature_dim: FD,
        payload_dim: PD,
        seed: 5,
        integer_features: integer,
        ..Default::default()
    })
}

fn data() -> &'static (FeatureRows, Vec<f32>) {
    static D: OnceLock<(FeatureRows, Vec<f32>)> = OnceLock::new();
    D.get_or_init(|| synth(true).generate_rows(N).unwrap())
}

fn sampled() -> &'static (Index, SampledBuildReport) {
    static I: OnceLock<(Index, SampledBuildReport)> = OnceLock::new();
    I.get_or_init(|| {
        let (f, p) = data();
        Index::build_sampled(f.clone(), p.clone(), PD, &IndexConfig::default(), SAMPLE).unwrap()
    })
}

fn brute_neighbours(index: &Index, c: u32) -> Vec<u32> {
    let k = index.config().neighbour_count();
    let mut v: Vec<(f32, u32)> = (0..index.bottom_class_count() as u32)
        .filter(|&j| j != c)
        .map(|j| {
            (
                som::distance::squared_euclidean_portable(
                    index.class_payload(c),
                    index.class_payload(j),
                ),
                j,
            )
        })
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    v.into_iter().take(k).map(|x| x.1).collect()
}

#[test]
fn up_to_the_sample_size_it_is_the_full_build() {
    let (f, p) = data();
    let n = 500;
    let full = Index::build(
        &f.to_f32()[..n * FD],
        FD,
        &p[..n * PD],
        PD,
        &IndexConfig::default(),
    )
    .unwrap();
    let mut rows = FeatureRows::new(FD).unwrap();
    rows.push_rows(&f.to_f32()[..n * FD]).unwrap();
    let (s, report) =
        Index::build_sampled(rows, p[..n * PD].to_vec(), PD, &IndexConfig::default(), n).unwrap();
    assert_eq!(s.to_bytes(), full.to_bytes());
    assert_eq!((report.entries, report.sample), (n, n));
    assert_eq!(report.cells, full.bottom_class_count());
}

#[test]
fn the_reorganised_index_has_the_trained_shape() {
    let (index, report) = sampled();
    let (f, p) = data();
    assert_eq!(index.len(), N);
    assert_eq!((report.entries, report.sample), (N, USED));
    assert!(index.uses_byte_storage());
    let (lo, hi) = index.config().class_size_range();
    assert!(
        index.class_sizes().iter().all(|&s| (lo..=hi).contains(&s)),
        "{:?}",
        index.class_size_histogram()
    );
    // About N / 10 bottom classes: many more than the sample's cells.
    let c = index.bottom_class_count();
    assert!(
        c > 3 * report.cells,
        "{c} classes from {} cells",
        report.cells
    );
    assert!((N / 15..=N / 6).contains(&c), "{c} classes");
    // Upper layers keep their fan-outs and grow with the data.
    let layers = index.layer_sizes();
    assert_eq!(layers.len(), 3);
    assert!(layers[0] < layers[1] && layers[1] < layers[2], "{layers:?}");
    for (l, ideal) in [(0usize, 5usize), (1, 10)] {
        let sizes = index.upper_class_sizes(l);
        let mean = sizes.iter().sum::<usize>() as f64 / sizes.len() as f64;
        assert!(
            (ideal as f64 * 0.6..=ideal as f64 * 1.5).contains(&mean),
            "layer {l}: mean fan-out {mean}"
        );
        assert!(
            sizes.iter().all(|&s| s <= som::size_range(ideal).1),
            "layer {l}"
        );
    }
    // Every entry once, in the class that lists it, with its own features and payload.
    let mut seen = vec![false; N];
    for cl in 0..c as u32 {
        for &e in index.members(cl) {
            assert_eq!(index.class_of(e), cl);
            assert!(!seen[e as usize]);
            seen[e as usize] = true;
        }
    }
    assert!(seen.iter().all(|&s| s));
    let all = f.to_f32();
    for e in [0usize, 1, 599, 600, 1777, N - 1] {
        assert_eq!(index.feature(e as u32), &all[e * FD..(e + 1) * FD]);
        assert_eq!(index.payload(e as u32), &p[e * PD..(e + 1) * PD]);
    }
    // Exact neighbour lists.
    for cl in (0..c as u32).step_by(7) {
        assert_eq!(
            index.neighbours(cl),
            &brute_neighbours(index, cl)[..],
            "class {cl}"
        );
    }
    // Representatives lie near their members: each member's nearest representative among
    // all classes is its own for most entries (as after a full SOM build).
    let fd = FD;
    let mut own = 0;
    for e in (0..N).step_by(5) {
        let x = &all[e * fd..(e + 1) * fd];
        let best = (0..c as u32)
            .min_by(|&a, &b| {
                let da = som::distance::squared_euclidean_portable(x, index.class_feature(a));
                let db = som::distance::squared_euclidean_portable(x, index.class_feature(b));
                da.total_cmp(&db).then(a.cmp(&b))
            })
            .unwrap();
        own += usize::from(best == index.class_of(e as u32));
    }
    assert!(own * 100 >= (N / 5) * 80, "{own} of {} entries", N / 5);
    // A valid index: a byte round trip runs every structural check.
    assert_eq!(&Index::from_bytes(&index.to_bytes()).unwrap(), index);
}

/// Agreement of coarse-to-fine and neighbourhood search with exhaustive search, in percent.
fn agreement(index: &Index) -> (usize, usize) {
    let synth = synth(true);
    let all = data().0.to_f32();
    let mut s = SearchScratch::new();
    let mut q = vec![0.0f32; FD];
    let (mut coarse, mut neigh) = (0, 0);
    let nq = 400;
    for j in 0..nq {
        let i = (j * 7919) % N;
        synth.query(&all[i * FD..(i + 1) * FD], j as u64, SIGMA, &mut q);
        let truth = index.search_exhaustive(&q, 1, &mut s).unwrap()[0];
        coarse += usize::from(index.search_coarse(&q, 1, &mut s).unwrap()[0].entry == truth.entry);
        let from = index.class_of(i as u32);
        neigh += usize::from(
            index.search_neighbourhood(&q, from, 1, &mut s).unwrap()[0].entry == truth.entry,
        );
    }
    (coarse * 100 / nq, neigh * 100 / nq)
}

#[test]
fn searches_agree_with_exhaustive_like_after_a_full_build() {
    let (coarse, neigh) = agreement(&sampled().0);
    // The full SOM build of the same data (tests/index.rs) is held to 95 % and 99 %.
    assert!(coarse >= 97, "coarse-to-fine agreement {coarse} %");
    assert!(neigh >= 99, "neighbourhood agreement {neigh} %");
}

#[test]
fn same_seed_identical_bytes_with_one_and_three_threads() {
    let (f, p) = data();
    let n = 1200;
    let rows = || {
        let mut r = FeatureRows::new(FD).unwrap();
        r.push_rows(&f.to_f32()[..n * FD]).unwrap();
        r
    };
    let run = |threads, config: &IndexConfig| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                Index::build_sampled(rows(), p[..n * PD].to_vec(), PD, config, 300)
                    .unwrap()
                    .0
                    .to_bytes()
            })
    };
    let config = IndexConfig::default();
    let one = run(1, &config);
    assert_eq!(one, run(3, &config));
    let other = IndexConfig::builder().seed(99).check().unwrap();
    assert_ne!(one, run(2, &other));
}

#[test]
fn float_features_stay_floats() {
    let (f, p) = synth(false).generate_rows(900).unwrap();
    assert!(!f.is_bytes());
    let all = f.to_f32();
    let (index, _) = Index::build_sampled(f, p, PD, &IndexConfig::default(), 200).unwrap();
    assert!(!index.uses_byte_storage());
    let (lo, hi) = index.config().class_size_range();
    assert!(index.class_sizes().iter().all(|&s| (lo..=hi).contains(&s)));
    assert_eq!(index.feature(123), &all[123 * FD..124 * FD]);
    assert!(index.feature_bytes(123).is_none());
}

#[test]
fn bad_input_is_an_error() {
    let (f, p) = data();
    let config = IndexConfig::default();
    assert!(matches!(
        Index::build_sampled(f.clone(), p.clone(), PD, &config, 0),
        Err(IndexError::Config(_))
    ));
    assert!(matches!(
        Index::build_sampled(f.clone(), p[..PD * 10].to_vec(), PD, &config, 100),
        Err(IndexError::Som(som::SomError::Length { .. }))
    ));
    let mut bad = p.clone();
    bad[PD * 2000 + 3] = f32::NAN;
    let e = Index::build_sampled(f.clone(), bad, PD, &config, 100).unwrap_err();
    assert!(e.to_string().contains("item 2000, component 3"), "{e}");
    assert!(matches!(
        Index::build_sampled(FeatureRows::new(FD).unwrap(), Vec::new(), PD, &config, 100),
        Err(IndexError::Som(som::SomError::Empty))
    ));
}
