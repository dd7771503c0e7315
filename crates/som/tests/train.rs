//! Behaviour of training: size guarantee, neighbour lists, determinism, errors.

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use som::{Initialisation, SomConfig, SomError, train};

/// Items along a few random segments in payload space, mapped smoothly to features.
fn clustered(n: usize, fd: usize, pd: usize, seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let keys: Vec<Vec<f32>> = (0..6)
        .map(|_| (0..pd).map(|_| rng.random::<f32>() * 90.0).collect())
        .collect();
    let w: Vec<f32> = (0..fd * pd)
        .map(|_| rng.random::<f32>() * 0.1 - 0.05)
        .collect();
    let mut f = Vec::with_capacity(n * fd);
    let mut p = Vec::with_capacity(n * pd);
    for i in 0..n {
        let a = &keys[i % 6];
        let b = &keys[(i + 1) % 6];
        let t: f32 = rng.random();
        let pay: Vec<f32> = a
            .iter()
            .zip(b)
            .map(|(a, b)| a + t * (b - a) + rng.random::<f32>())
            .collect();
        for r in 0..fd {
            let s: f32 = pay
                .iter()
                .zip(&w[r * pd..(r + 1) * pd])
                .map(|(x, w)| x * w)
                .sum();
            f.push(10.0 * (1.0 + s.sin()));
        }
        p.extend_from_slice(&pay);
    }
    (f, p)
}

fn brute_neighbours(som: &som::Som, k: usize) -> Vec<Vec<u32>> {
    let c = som.class_count();
    (0..c)
        .map(|i| {
            let mut d: Vec<(f64, u32)> = (0..c)
                .filter(|&j| j != i)
                .map(|j| {
                    let s: f64 = som
                        .class_payload(i)
                        .iter()
                        .zip(som.class_payload(j))
                        .map(|(a, b)| ((*a - *b) as f64).powi(2))
                        .sum();
                    (s, j as u32)
                })
                .collect();
            d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            d.into_iter().take(k).map(|x| x.1).collect()
        })
        .collect()
}

#[test]
fn every_class_is_in_range_and_every_item_in_exactly_one_class() {
    let (f, p) = clustered(1000, 32, 5, 1);
    let config = SomConfig::builder().seed(3).check().unwrap();
    let som = train(&f, 32, &p, 5, &config).unwrap();
    let (lo, hi) = config.size_range();
    let sizes = som.class_sizes();
    assert!(
        sizes.iter().all(|&s| (lo..=hi).contains(&s)),
        "sizes {sizes:?}"
    );
    let mut seen = vec![0u8; 1000];
    for c in 0..som.class_count() {
        for &m in som.members(c) {
            seen[m as usize] += 1;
            assert_eq!(som.assignment()[m as usize] as usize, c);
        }
    }
    assert!(seen.iter().all(|&s| s == 1));
    assert!(som.class_count() >= 1000 / hi && som.class_count() <= 1000 / lo);
}

#[test]
fn neighbour_lists_match_brute_force() {
    let (f, p) = clustered(600, 16, 4, 2);
    let config = SomConfig::builder().neighbour_count(8).check().unwrap();
    let som = train(&f, 16, &p, 4, &config).unwrap();
    let want = brute_neighbours(&som, 8);
    for (c, w) in want.iter().enumerate() {
        // Float ties aside, the lists agree exactly.
        assert_eq!(som.neighbours(c), &w[..], "class {c}");
    }
}

#[test]
fn representatives_sit_among_their_members() {
    // A class's representative is nearer its own members (on average) than a random class's.
    let (f, p) = clustered(800, 16, 4, 5);
    let som = train(&f, 16, &p, 4, &SomConfig::default()).unwrap();
    let d = |i: u32, c: usize| -> f32 {
        f[i as usize * 16..(i as usize + 1) * 16]
            .iter()
            .zip(som.class_feature(c))
            .map(|(a, b)| (a - b) * (a - b))
            .sum()
    };
    let c = som.class_count();
    let (mut own, mut other) = (0.0f64, 0.0f64);
    for k in 0..c {
        for &m in som.members(k) {
            own += d(m, k) as f64;
            other += d(m, (k + c / 2) % c) as f64;
        }
    }
    assert!(own * 4.0 < other, "own {own} other {other}");
}

#[test]
fn same_seed_same_result_with_one_and_two_threads() {
    let (f, p) = clustered(700, 24, 3, 9);
    let config = SomConfig::builder().seed(11).check().unwrap();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| train(&f, 24, &p, 3, &config).unwrap())
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(a, b);
    let other_seed = train(
        &f,
        24,
        &p,
        3,
        &config.to_builder().seed(12).check().unwrap(),
    )
    .unwrap();
    assert_ne!(a.class_features(), other_seed.class_features());
}

#[test]
fn papers_uniform_initialisation_also_ends_in_range() {
    let (f, p) = clustered(500, 16, 3, 4);
    let config = SomConfig::builder()
        .initialisation(Initialisation::Uniform)
        .check()
        .unwrap();
    let som = train(&f, 16, &p, 3, &config).unwrap();
    let (lo, hi) = config.size_range();
    assert!(som.class_sizes().iter().all(|&s| (lo..=hi).contains(&s)));
}

#[test]
fn tiny_inputs() {
    // Fewer items than the minimum class size: a single class holds them all.
    let som = train(
        &[1.0, 2.0, 3.0],
        1,
        &[0.0, 1.0, 2.0],
        1,
        &SomConfig::default(),
    )
    .unwrap();
    assert_eq!(som.class_count(), 1);
    assert_eq!(som.members(0), &[0, 1, 2]);
    assert!(som.neighbours(0).is_empty());
    // All-identical data still trains.
    let som = train(&[5.0; 40], 2, &[1.0; 20], 1, &SomConfig::default()).unwrap();
    assert_eq!(som.class_sizes().iter().sum::<usize>(), 20);
}

#[test]
fn bad_input_is_an_error() {
    let c = SomConfig::default();
    assert_eq!(train(&[], 2, &[], 1, &c), Err(SomError::Empty));
    assert!(matches!(
        train(&[1.0; 3], 2, &[1.0], 1, &c),
        Err(SomError::Length {
            what: "feature",
            ..
        })
    ));
    assert!(matches!(
        train(&[1.0; 4], 2, &[1.0], 1, &c),
        Err(SomError::Length {
            what: "payload",
            ..
        })
    ));
    assert!(matches!(
        train(&[1.0; 4], 0, &[1.0], 1, &c),
        Err(SomError::ZeroDimension { .. })
    ));
    let e = train(&[1.0, f32::NAN, 1.0, 1.0], 2, &[1.0, 2.0], 1, &c).unwrap_err();
    assert!(
        matches!(e, SomError::NonFinite { what: "feature", item: 0, component: 1, value } if value.is_nan()),
        "{e:?}"
    );
    assert!(e.to_string().contains("item 0, component 1"));
    let e = train(&[1.0, 1.0], 1, &[1.0, f32::INFINITY], 1, &c).unwrap_err();
    assert!(
        matches!(
            e,
            SomError::NonFinite {
                what: "payload",
                item: 1,
                component: 0,
                ..
            }
        ),
        "{e:?}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn sizes_in_range_for_any_size_and_ideal(n in 1usize..400, ideal in 1usize..25, seed in 0u64..1000) {
        let (f, p) = clustered(n, 4, 2, seed);
        let config = SomConfig::builder().ideal_class_size(ideal).max_epochs(5).seed(seed).check().unwrap();
        let som = train(&f, 4, &p, 2, &config).unwrap();
        let (lo, hi) = config.size_range();
        let sizes = som.class_sizes();
        prop_assert_eq!(sizes.iter().sum::<usize>(), n);
        if n >= lo {
            prop_assert!(sizes.iter().all(|&s| (lo..=hi).contains(&s)), "sizes {:?}", sizes);
        } else {
            prop_assert_eq!(sizes.len(), 1);
        }
    }
}
