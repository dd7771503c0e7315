//! Behaviour of the index: class sizes, neighbour lists, search agreement, insertion,
//! determinism and errors.

use std::sync::OnceLock;

use som_index::synthetic::{Synthetic, SyntheticSpec};
use som_index::{Index, IndexConfig, IndexError, SearchScratch};

const FD: usize = 256;
const PD: usize = 22;
const N: usize = 3000;
const SIGMA: f32 = 8.0;

fn synth() -> Synthetic {
    Synthetic::new(SyntheticSpec {
        feature_dim: FD,
        payload_dim: PD,
        seed: 5,
        ..Default::default()
    })
}

fn data() -> &'static (Vec<f32>, Vec<f32>) {
    static D: OnceLock<(Vec<f32>, Vec<f32>)> = OnceLock::new();
    D.get_or_init(|| synth().generate(N))
}

fn index() -> &'static Index {
    static I: OnceLock<Index> = OnceLock::new();
    I.get_or_init(|| {
        let (f, p) = data();
        Index::build(f, FD, p, PD, &IndexConfig::default()).unwrap()
    })
}

fn brute_neighbours(index: &Index, c: u32) -> Vec<u32> {
    let k = index.config().neighbour_count();
    let mut v: Vec<(f64, u32)> = (0..index.bottom_class_count() as u32)
        .filter(|&j| j != c)
        .map(|j| {
            let d: f64 = index
                .class_payload(c)
                .iter()
                .zip(index.class_payload(j))
                .map(|(a, b)| ((a - b) as f64).powi(2))
                .sum();
            (d, j)
        })
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    v.into_iter().take(k).map(|x| x.1).collect()
}

#[test]
fn every_bottom_class_is_in_range_and_entries_are_stable() {
    let index = index();
    let (f, p) = data();
    let (lo, hi) = index.config().class_size_range();
    assert_eq!(index.len(), N);
    // The synthetic features are integer counts: held as bytes.
    assert!(index.uses_byte_storage());
    assert!(
        index.class_sizes().iter().all(|&s| (lo..=hi).contains(&s)),
        "{:?}",
        index.class_size_histogram()
    );
    // The paper's layering: about 5 and 10 classes per upper class.
    let layers = index.layer_sizes();
    assert_eq!(layers.len(), 3);
    assert!(layers[0] < layers[1] && layers[1] < layers[2]);
    for (l, ideal) in [(0usize, 5usize), (1, 10)] {
        let (lo, hi) = som::size_range(ideal);
        assert!(
            index
                .upper_class_sizes(l)
                .iter()
                .all(|&s| (lo..=hi).contains(&s)),
            "layer {l}"
        );
    }
    // Entry i is item i, and lives in the class that lists it.
    let mut seen = vec![false; N];
    for c in 0..index.bottom_class_count() as u32 {
        for &e in index.members(c) {
            assert_eq!(index.class_of(e), c);
            assert!(!seen[e as usize]);
            seen[e as usize] = true;
        }
    }
    assert!(seen.iter().all(|&s| s));
    for e in [0usize, 17, N - 1] {
        assert_eq!(index.feature(e as u32), &f[e * FD..(e + 1) * FD]);
        assert_eq!(index.payload(e as u32), &p[e * PD..(e + 1) * PD]);
    }
}

#[test]
fn neighbour_lists_match_brute_force() {
    let index = index();
    for c in 0..index.bottom_class_count() as u32 {
        assert_eq!(
            index.neighbours(c),
            &brute_neighbours(index, c)[..],
            "class {c}"
        );
    }
}

#[test]
fn searches_agree_with_exhaustive() {
    let index = index();
    let synth = synth();
    let (f, _) = data();
    let mut s = SearchScratch::new();
    let mut q = vec![0.0f32; FD];
    let (mut coarse, mut neigh, mut own) = (0, 0, 0);
    let nq = 400;
    for j in 0..nq {
        let i = (j * 7919) % N;
        synth.query(&f[i * FD..(i + 1) * FD], j as u64, SIGMA, &mut q);
        let truth = index.search_exhaustive(&q, 1, &mut s).unwrap()[0];
        own += usize::from(truth.entry as usize == i);
        coarse += usize::from(index.search_coarse(&q, 1, &mut s).unwrap()[0].entry == truth.entry);
        let from = index.class_of(i as u32);
        neigh += usize::from(
            index.search_neighbourhood(&q, from, 1, &mut s).unwrap()[0].entry == truth.entry,
        );
    }
    // The noise is large enough that the nearest entry is often not the query's own item.
    assert!(own < nq, "queries too easy: {own}/{nq}");
    assert!(
        coarse * 100 >= nq * 95,
        "coarse-to-fine agreement {coarse}/{nq}"
    );
    assert!(
        neigh * 100 >= nq * 99,
        "neighbourhood agreement {neigh}/{nq}"
    );
}

#[test]
fn k_best_are_sorted_and_exhaustive_matches_brute_force() {
    let index = index();
    let (f, _) = data();
    let q: Vec<f32> = f[5 * FD..6 * FD].iter().map(|x| x + 0.3).collect();
    let mut s = SearchScratch::new();
    let hits = index.search_exhaustive(&q, 10, &mut s).unwrap().to_vec();
    let mut brute: Vec<(f32, u32)> = (0..N as u32)
        .map(|e| {
            (
                // Against the input rows, not the index's stored copy.
                som::distance::squared_euclidean_portable(&q, &f[e as usize * FD..][..FD]),
                e,
            )
        })
        .collect();
    brute.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    assert_eq!(hits.len(), 10);
    for (h, b) in hits.iter().zip(&brute) {
        assert_eq!(h.entry, b.1);
        assert!((h.distance - b.0).abs() <= 1e-3 * b.0.max(1.0));
        assert_eq!(h.class, index.class_of(h.entry));
    }
    for w in hits.windows(2) {
        assert!(w[0].distance <= w[1].distance);
    }
    // An integer query (as a camera frame's counts) takes the exact integer path: same answers.
    let qi: Vec<f32> = f[5 * FD..6 * FD]
        .iter()
        .enumerate()
        .map(|(i, x)| x + (i % 3) as f32)
        .collect();
    let hi = index.search_exhaustive(&qi, 10, &mut s).unwrap().to_vec();
    let mut bi: Vec<(f32, u32)> = (0..N as u32)
        .map(|e| {
            (
                som::distance::squared_euclidean_portable(&qi, &f[e as usize * FD..][..FD]),
                e,
            )
        })
        .collect();
    bi.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for (h, b) in hi.iter().zip(&bi) {
        assert_eq!((h.entry, h.distance), (b.1, b.0));
    }
    let c = index.search_coarse(&q, 5, &mut s).unwrap().to_vec();
    assert_eq!(c.len(), 5);
    assert_eq!(c[0].entry, hits[0].entry);
    // k larger than the candidates: all candidates come back.
    let from = index.class_of(5);
    let many = index
        .search_neighbourhood(&q, from, 100_000, &mut s)
        .unwrap();
    let expect: usize = std::iter::once(from)
        .chain(index.neighbours(from).iter().copied())
        .map(|c| index.members(c).len())
        .sum();
    assert_eq!(many.len(), expect);
}

#[test]
fn bad_queries_are_errors() {
    let index = index();
    let mut s = SearchScratch::new();
    let q = vec![0.0f32; FD];
    assert!(
        matches!(index.search_exhaustive(&q[1..], 1, &mut s), Err(IndexError::Dimension { expected: FD, got, .. }) if got == FD - 1)
    );
    assert!(matches!(
        index.search_coarse(&q, 0, &mut s),
        Err(IndexError::ZeroK)
    ));
    let mut nan = q.clone();
    nan[3] = f32::NAN;
    assert!(matches!(
        index.search_coarse(&nan, 1, &mut s),
        Err(IndexError::NonFinite { component: 3, .. })
    ));
    let c = index.bottom_class_count() as u32;
    assert!(matches!(
        index.search_neighbourhood(&q, c, 1, &mut s),
        Err(IndexError::UnknownClass { .. })
    ));
    assert!(matches!(
        index.try_feature(N as u32),
        Err(IndexError::UnknownEntry { .. })
    ));
    let (f, p) = data();
    assert!(matches!(
        Index::build(&f[..10], FD, p, PD, &IndexConfig::default()),
        Err(IndexError::Som(_))
    ));
    let mut bad = f[..FD * 20].to_vec();
    bad[FD + 2] = f32::INFINITY;
    let e = Index::build(&bad, FD, &p[..PD * 20], PD, &IndexConfig::default()).unwrap_err();
    assert!(e.to_string().contains("item 1, component 2"), "{e}");
}

#[test]
fn insert_keeps_sizes_in_range_and_finds_new_entries() {
    let synth = synth();
    let (f, p) = data();
    let n0 = 1000;
    let config = IndexConfig::default();
    let mut index = Index::build(&f[..n0 * FD], FD, &p[..n0 * PD], PD, &config).unwrap();
    let classes0 = index.bottom_class_count();
    let (lo, hi) = config.class_size_range();
    let mut fb = vec![0.0f32; FD];
    let mut pb = vec![0.0f32; PD];
    for i in n0..N {
        synth.item(i as u64, &mut fb, &mut pb);
        let e = index.insert(&fb, &pb).unwrap();
        assert_eq!(e as usize, i);
    }
    assert_eq!(index.len(), N);
    assert!(index.bottom_class_count() > 2 * classes0);
    assert!(
        index.class_sizes().iter().all(|&s| (lo..=hi).contains(&s)),
        "{:?}",
        index.class_size_histogram()
    );
    for l in 0..2 {
        let (lo, hi) = index.config().upper_som()[l].size_range();
        assert!(
            index
                .upper_class_sizes(l)
                .iter()
                .all(|&s| s <= hi && (s >= lo || l == 0)),
            "layer {l}"
        );
    }
    let mut s = SearchScratch::new();
    for i in [n0, 1500, N - 1] {
        assert_eq!(index.feature(i as u32), &f[i * FD..(i + 1) * FD]);
        assert_eq!(index.payload(i as u32), &p[i * PD..(i + 1) * PD]);
        let h = index
            .search_exhaustive(&f[i * FD..(i + 1) * FD], 1, &mut s)
            .unwrap()[0];
        assert_eq!((h.entry as usize, h.distance), (i, 0.0));
        let h = index
            .search_neighbourhood(
                &f[i * FD..(i + 1) * FD],
                index.class_of(i as u32),
                1,
                &mut s,
            )
            .unwrap()[0];
        assert_eq!(h.entry as usize, i);
    }
    // Local neighbour updates stay close to the exact lists; a rebuild makes them exact.
    let k = index.config().neighbour_count();
    let c = index.bottom_class_count() as u32;
    let mut common = 0;
    for cl in 0..c {
        let want = brute_neighbours(&index, cl);
        common += index
            .neighbours(cl)
            .iter()
            .filter(|x| want.contains(x))
            .count();
    }
    assert!(
        common * 10 >= c as usize * k * 8,
        "local neighbour lists share only {common} of {}",
        c as usize * k
    );
    index.rebuild_neighbours();
    for cl in 0..c {
        assert_eq!(index.neighbours(cl), &brute_neighbours(&index, cl)[..]);
    }
    // Still a valid index after all that: a byte round trip validates every invariant.
    assert_eq!(Index::from_bytes(&index.to_bytes()).unwrap(), index);
    assert!(matches!(
        index.insert(&fb[1..], &pb),
        Err(IndexError::Dimension {
            what: "feature",
            ..
        })
    ));
    pb[0] = f32::NAN;
    assert!(matches!(
        index.insert(&fb, &pb),
        Err(IndexError::NonFinite {
            what: "payload",
            ..
        })
    ));
}

#[test]
fn same_seed_identical_bytes_with_one_and_two_threads() {
    let (f, p) = data();
    let n = 800;
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                Index::build(&f[..n * FD], FD, &p[..n * PD], PD, &IndexConfig::default())
                    .unwrap()
                    .to_bytes()
            })
    };
    let one = run(1);
    assert_eq!(one, run(2));
    let other = IndexConfig::builder().seed(99).check().unwrap();
    assert_ne!(
        one,
        Index::build(&f[..n * FD], FD, &p[..n * PD], PD, &other)
            .unwrap()
            .to_bytes()
    );
}

/// An index whose features are small integer counts, held as bytes.
fn byte_index() -> &'static (Index, Vec<f32>) {
    static I: OnceLock<(Index, Vec<f32>)> = OnceLock::new();
    I.get_or_init(|| {
        let (f, p) = data();
        let counts: Vec<f32> = f
            .iter()
            .map(|&x| (x.abs() * 8.0).round().min(64.0))
            .collect();
        let index = Index::build(&counts, FD, p, PD, &IndexConfig::default()).unwrap();
        assert!(index.uses_byte_storage());
        (index, counts)
    })
}

#[test]
fn tracked_search_is_the_neighbourhood_search_and_the_probe_in_one_pass() {
    let synth = synth();
    let (f, _) = data();
    let (bytes, counts) = byte_index();
    let (mut s1, mut s2, mut s3, mut s4) = (
        SearchScratch::new(),
        SearchScratch::new(),
        SearchScratch::new(),
        SearchScratch::new(),
    );
    let mut q = vec![0.0f32; FD];
    let mut overlapped = 0;
    for (name, index, base) in [("float", index(), f), ("bytes", bytes, counts)] {
        let classes = index.bottom_class_count() as u32;
        for j in 0..150usize {
            let i = (j * 7919) % N;
            synth.query(&base[i * FD..(i + 1) * FD], j as u64, SIGMA, &mut q);
            if j % 2 == 0 {
                // Integer queries take the byte kernel on the byte index.
                q.iter_mut().for_each(|v| *v = v.abs().round().min(255.0));
            }
            // The query's own class (probe and neighbourhood overlap) or an unrelated one.
            let from = if j % 3 == 0 {
                (j as u32 * 977) % classes
            } else {
                index.class_of(i as u32)
            };
            for k in [1usize, 5, 16] {
                let local = index
                    .search_neighbourhood(&q, from, k, &mut s1)
                    .unwrap()
                    .to_vec();
                let probe = index.search_coarse(&q, k, &mut s2).unwrap().to_vec();
                let (tl, tp) = index.search_tracked(&q, from, k, &mut s3).unwrap();
                assert_eq!(tl, &local[..], "{name} query {j} k {k}: neighbourhood part");
                assert_eq!(tp, &probe[..], "{name} query {j} k {k}: probe part");
                let (w1, w2, w3) = (s1.work(), s2.work(), s3.work());
                assert_eq!(w3.representatives, w2.representatives);
                assert!(w3.entries <= w1.entries + w2.entries);
                assert!(w3.entries >= w1.entries.max(w2.entries));
                overlapped += usize::from(w3.entries < w1.entries + w2.entries);
                // A probe budget bounds the classes read outside the neighbourhood; the
                // neighbourhood part is unchanged, and the probe part is the coarse result
                // whenever the budget covers what the unbounded search read.
                let outside = w3.classes - s1.work().classes;
                for budget in [0usize, 1, 3, outside, outside + 1] {
                    let (bl, bp) = index
                        .search_tracked_within(&q, from, k, budget, &mut s4)
                        .unwrap();
                    let (bl, bp) = (bl.to_vec(), bp.to_vec());
                    assert_eq!(bl, local, "{name} query {j} budget {budget}");
                    let w4 = s4.work();
                    assert_eq!(w4.classes, s1.work().classes + budget.min(outside));
                    if budget >= outside {
                        assert_eq!(bp, &probe[..], "{name} query {j} budget {budget}");
                    } else {
                        // Fewer classes read: the best found can only be worse or equal.
                        let (b, p) = (bp.first().map(|h| h.distance), probe[0].distance);
                        assert!(b.is_none_or(|d| d >= p));
                    }
                }
            }
        }
    }
    // Most queries from their own class share classes with the probe: read once.
    assert!(
        overlapped > 300,
        "only {overlapped} tracked searches shared classes"
    );
    let index = index();
    let bad = index.bottom_class_count() as u32;
    assert!(matches!(
        index.search_tracked(&q, bad, 1, &mut s3),
        Err(IndexError::UnknownClass { .. })
    ));
    assert!(matches!(
        index.search_tracked(&q, 0, 0, &mut s3),
        Err(IndexError::ZeroK)
    ));
    assert!(index.search_tracked(&q[1..], 0, 1, &mut s3).is_err());
}
