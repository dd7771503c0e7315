//! Tracking behaviour on a toy index: agreement with exhaustive search, re-acquisition after a
//! jump, errors.

mod common;

use common::{DIM, embed, path, toy_index};
use som_index::SearchScratch;
use tracker::{Blender, SearchMode, Tracker, TrackerConfig, TrackerError};

/// A hit on `entry` at `distance` (the blender reads no class).
fn hit(entry: u32, distance: f32) -> som_index::Hit {
    som_index::Hit {
        entry,
        distance,
        class: 0,
    }
}

#[test]
fn follows_a_smooth_path_like_exhaustive_search_and_reacquires_after_a_jump() {
    let index = toy_index();
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut scratch = SearchScratch::new();
    let frames = 200;
    let jump = 120;
    let mut agree = 0;
    let mut f = [0f32; DIM];
    for (t, &(u, v)) in path(frames, jump).iter().enumerate() {
        embed(u, v, &mut f);
        let est = tracker.step(&index, &f, None).unwrap();
        if t == 0 {
            assert_eq!(est.mode, SearchMode::Initial);
        }
        let best = index.search_exhaustive(&f, 1, &mut scratch).unwrap()[0];
        agree += (best.entry == est.entry) as usize;
        let p = index.payload(est.entry);
        if t == jump + 1 || t == jump + 2 {
            // Found again within a frame or two.
            assert!(
                (p[0] - 100.0 * u).abs() < 6.0 && (p[1] - 100.0 * v).abs() < 6.0,
                "frame {t}: {p:?} vs ({u}, {v})"
            );
        }
        assert!((0.0..=1.0).contains(&est.confidence));
        assert!(est.distance >= 0.0);
    }
    assert!(
        agree as f32 >= 0.95 * frames as f32,
        "agreement {agree}/{frames}"
    );
    assert!(tracker.reacquisitions() >= 1);
    assert_eq!(tracker.frames(), frames as u64);
}

#[test]
fn neighbourhood_only_tracker_detects_loss_and_reacquires() {
    let index = toy_index();
    let config = TrackerConfig {
        probe_every: 0,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config).unwrap();
    let mut f = [0f32; DIM];
    let jump = 60;
    let mut reacquired_at = None;
    let mut early = 0;
    for (t, &(u, v)) in path(100, jump).iter().enumerate() {
        embed(u, v, &mut f);
        let est = tracker.step(&index, &f, None).unwrap();
        if t < jump && t > 0 {
            // Smooth motion: the neighbourhood nearly always suffices.
            early += (est.mode != SearchMode::Neighbourhood) as usize;
        }
        if t >= jump && est.reacquired && reacquired_at.is_none() {
            reacquired_at = Some(t);
            assert!(est.loss_detected);
        }
    }
    assert!(early <= jump / 10, "{early} probes won before the jump");
    let at = reacquired_at.expect("the jump is detected");
    assert!(at <= jump + 1, "re-acquired at {at}");
}

#[test]
fn suspect_probes_run_on_some_frames_and_still_reacquire() {
    let index = toy_index();
    let jump = 60;
    let walk = path(100, jump);
    // Frames that compared coarse representatives (a probe ran), and the re-acquisition.
    let run = |config: TrackerConfig| {
        let mut tracker = Tracker::new(config).unwrap();
        let mut f = [0f32; DIM];
        let (mut probed, mut reacquired_at) = (0, None);
        for (t, &(u, v)) in walk.iter().enumerate() {
            embed(u, v, &mut f);
            let est = tracker.step(&index, &f, None).unwrap();
            probed += usize::from(t > 0 && tracker.last_work().representatives > 0);
            if t >= jump && est.reacquired && reacquired_at.is_none() {
                reacquired_at = Some(t);
            }
        }
        (probed, reacquired_at)
    };
    let every = run(TrackerConfig::default());
    let suspect = run(TrackerConfig {
        probe_every: 0,
        probe_suspect: 1.0,
        ..TrackerConfig::default()
    });
    let never = run(TrackerConfig {
        probe_every: 0,
        ..TrackerConfig::default()
    });
    assert_eq!(every.0, walk.len() - 1, "the default probes every frame");
    assert!(
        never.0 < suspect.0 && suspect.0 < every.0,
        "probed frames: loss only {}, suspect {}, every {}",
        never.0,
        suspect.0,
        every.0
    );
    let at = suspect.1.expect("the jump is re-acquired");
    assert!(at <= jump + 1, "re-acquired at {at}");
}

#[test]
fn bad_queries_and_configs_are_errors() {
    let index = toy_index();
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let err = tracker.step(&index, &[0.0; 3], None).unwrap_err();
    assert!(matches!(err, TrackerError::Index(_)), "{err}");
    let mut nan = [0f32; DIM];
    nan[4] = f32::NAN;
    assert!(tracker.step(&index, &nan, None).is_err());
    for bad in [
        TrackerConfig {
            candidates: 0,
            ..TrackerConfig::default()
        },
        TrackerConfig {
            loss_ratio: 0.5,
            ..TrackerConfig::default()
        },
        TrackerConfig {
            typical_weight: 0.0,
            ..TrackerConfig::default()
        },
        TrackerConfig {
            switch_ratio: f32::NAN,
            ..TrackerConfig::default()
        },
        TrackerConfig {
            probe_suspect: -1.0,
            ..TrackerConfig::default()
        },
        TrackerConfig {
            probe_suspect: f32::INFINITY,
            ..TrackerConfig::default()
        },
    ] {
        assert!(matches!(Tracker::new(bad), Err(TrackerError::Config(_))));
    }
}

#[test]
fn reset_starts_coarse_to_fine_again() {
    let index = toy_index();
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut f = [0f32; DIM];
    embed(0.5, 0.5, &mut f);
    tracker.step(&index, &f, None).unwrap();
    assert_eq!(
        tracker.step(&index, &f, None).unwrap().mode,
        SearchMode::Neighbourhood
    );
    tracker.reset();
    assert_eq!(
        tracker.step(&index, &f, None).unwrap().mode,
        SearchMode::Initial
    );
}

#[test]
fn blended_payload_is_a_weighted_mean_of_the_best_candidates() {
    let index = toy_index();
    let mut f = [0f32; DIM];
    embed(0.41, 0.63, &mut f);
    let mut one = Tracker::new(TrackerConfig {
        blend: 1,
        ..TrackerConfig::default()
    })
    .unwrap();
    assert!(one.payload().is_empty());
    let est = one.step(&index, &f, None).unwrap();
    assert_eq!(one.payload(), index.payload(est.entry));

    let mut blended = Tracker::new(TrackerConfig {
        blend: 4,
        ..TrackerConfig::default()
    })
    .unwrap();
    let est = blended.step(&index, &f, None).unwrap();
    let mut scratch = SearchScratch::new();
    let best4 = index.search_coarse(&f, 4, &mut scratch).unwrap().to_vec();
    assert_eq!(best4[0].entry, est.entry);
    for c in 0..2 {
        let lo = best4
            .iter()
            .map(|h| index.payload(h.entry)[c])
            .fold(f32::INFINITY, f32::min);
        let hi = best4
            .iter()
            .map(|h| index.payload(h.entry)[c])
            .fold(f32::NEG_INFINITY, f32::max);
        let v = blended.payload()[c];
        assert!(lo - 1e-3 <= v && v <= hi + 1e-3, "{v} outside [{lo}, {hi}]");
    }
    // Close to the truth (100·u, 100·v) within the grid spacing.
    assert!((blended.payload()[0] - 41.0).abs() < 3.0 && (blended.payload()[1] - 63.0).abs() < 3.0);
    assert!(
        Tracker::new(TrackerConfig {
            blend: 0,
            ..TrackerConfig::default()
        })
        .is_err()
    );
    assert!(
        Tracker::new(TrackerConfig {
            blend: 99,
            ..TrackerConfig::default()
        })
        .is_err()
    );
}

#[test]
fn per_frame_work_is_bounded_and_shared_classes_are_read_once() {
    let index = toy_index();
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let (mut sn, mut sc) = (SearchScratch::new(), SearchScratch::new());
    let config = index.config();
    let (nc, bb) = (config.neighbour_count(), config.bottom_beam());
    let max_class = index.class_sizes().into_iter().max().unwrap();
    let max_classes = (1 + nc) * (1 + bb);
    let mut f = [0f32; DIM];
    let mut shared = 0;
    let mut previous = None;
    for &(u, v) in path(150, 90).iter() {
        embed(u, v, &mut f);
        let est = tracker.step(&index, &f, None).unwrap();
        let w = tracker.last_work();
        assert!(w.classes >= 1 && w.classes <= max_classes, "{w:?}");
        assert!(w.entries <= w.classes * max_class, "{w:?}");
        assert!(w.representatives > 0, "every frame probes: {w:?}");
        if let Some(prev) = previous {
            // The two searches run apart read at least as much as the tracked pass.
            index.search_neighbourhood(&f, prev, 16, &mut sn).unwrap();
            index.search_coarse(&f, 16, &mut sc).unwrap();
            let apart = sn.work().entries + sc.work().entries;
            assert!(w.entries <= apart);
            shared += usize::from(w.entries < apart);
        }
        previous = Some(est.class);
    }
    assert!(shared > 100, "classes shared on only {shared} frames");
}

#[test]
fn a_probe_budget_bounds_the_classes_read_and_still_tracks() {
    let index = toy_index();
    let nc = index.config().neighbour_count();
    let budget = 3;
    let mut bounded = Tracker::new(TrackerConfig {
        probe_budget: budget,
        ..TrackerConfig::default()
    })
    .unwrap();
    let mut free = Tracker::new(TrackerConfig::default()).unwrap();
    let mut f = [0f32; DIM];
    let (mut capped, mut same) = (0, 0);
    let frames = path(150, 90);
    for &(u, v) in frames.iter() {
        embed(u, v, &mut f);
        let b = bounded.step(&index, &f, None).unwrap();
        let e = free.step(&index, &f, None).unwrap();
        let (wb, wf) = (bounded.last_work(), free.last_work());
        if bounded.frames() > 1 {
            assert!(wb.classes <= 1 + nc + budget, "{wb:?}");
        }
        capped += usize::from(wb.classes < wf.classes);
        same += usize::from(b.entry == e.entry);
    }
    // The bound bites on some frames, and the track stays that of the unbounded probe.
    assert!(capped > 0, "the budget never applied");
    assert!(
        same * 10 >= frames.len() * 9,
        "only {same} of {} frames agree",
        frames.len()
    );
}

#[test]
fn smoothing_halves_each_step_and_restarts_on_a_jump() {
    let index = toy_index();
    let mut f = [0f32; DIM];
    let plain = TrackerConfig {
        blend: 1,
        smoothing: 1.0,
        ..TrackerConfig::default()
    };
    let smooth = TrackerConfig {
        smoothing: 0.5,
        ..plain.clone()
    };
    let (mut a, mut b) = (Tracker::new(plain).unwrap(), Tracker::new(smooth).unwrap());
    let mut prev: Vec<f32> = Vec::new();
    // A slow move (neighbourhood steps), then a jump across the grid (a re-acquisition).
    let mut steps: Vec<(f32, f32)> = (0..12).map(|t| (0.30 + 0.01 * t as f32, 0.40)).collect();
    steps.push((0.85, 0.10));
    for (t, &(u, v)) in steps.iter().enumerate() {
        embed(u, v, &mut f);
        let ea = a.step(&index, &f, None).unwrap();
        let eb = b.step(&index, &f, None).unwrap();
        assert_eq!(ea.entry, eb.entry, "smoothing does not change the search");
        let raw = a.payload().to_vec();
        let out = b.payload().to_vec();
        if t == 0 || ea.mode == SearchMode::Reacquired {
            assert_eq!(out, raw, "frame {t} ({:?}) restarts", ea.mode);
        } else {
            for c in 0..raw.len() {
                let want = prev[c] + 0.5 * (raw[c] - prev[c]);
                assert!(
                    (out[c] - want).abs() < 1e-4,
                    "frame {t}: {} vs {want}",
                    out[c]
                );
            }
        }
        prev = out;
    }
    assert_eq!(a.reacquisitions(), 1, "the jump is a re-acquisition");
    assert_eq!(b.payload(), a.payload(), "followed at once after the jump");
    b.reset();
    assert!(b.payload().is_empty());
    for bad in [0.0, -0.5, 1.5, f32::NAN] {
        let c = TrackerConfig {
            smoothing: bad,
            ..TrackerConfig::default()
        };
        assert!(Tracker::new(c).is_err(), "smoothing {bad}");
    }
}

#[test]
fn blender_weights_by_inverse_distance_smooths_and_restarts() {
    let index = toy_index();
    let (p, q) = (index.payload(3).to_vec(), index.payload(700).to_vec());
    assert_ne!(p, q);
    let mut b = Blender::new(2, 0.25).unwrap();
    assert!(b.output().is_empty());
    b.update(&index, &[], false, None);
    assert!(b.output().is_empty(), "no hits leave the output as it was");
    // Distances 1 and 3: weights 1 and 1/3, so the blend is (3·p + q) / 4.
    b.update(
        &index,
        &[hit(3, 1.0), hit(700, 3.0), hit(5, 0.5)],
        true,
        None,
    );
    let first: Vec<f32> = p.iter().zip(&q).map(|(a, c)| (3.0 * a + c) / 4.0).collect();
    for (o, w) in b.output().iter().zip(&first) {
        assert!((o - w).abs() < 1e-4, "{o} vs {w}");
    }
    // The next frame moves a quarter of the way to its own blend (q alone, distance 0).
    b.update(&index, &[hit(700, 0.0)], false, None);
    for ((o, f), t) in b.output().iter().zip(&first).zip(&q) {
        let want = f + 0.25 * (t - f);
        assert!((o - want).abs() < 1e-4, "{o} vs {want}");
    }
    b.update(&index, &[hit(3, 2.0)], true, None);
    assert_eq!(b.output(), &p[..], "a restart answers the frame alone");
    b.reset();
    assert!(b.output().is_empty());
    assert!(Blender::new(0, 0.5).is_err());
    for bad in [0.0, 1.5, f32::NAN] {
        assert!(Blender::new(4, bad).is_err(), "smoothing {bad}");
    }
}

#[test]
fn a_direct_estimate_is_mixed_in_with_its_weight_and_checked() {
    let index = toy_index();
    let mut f = [0f32; DIM];
    // Without the guide the direct estimate only mixes into the output (the guide's own
    // test is below).
    let plain = TrackerConfig {
        smoothing: 1.0,
        guide_rms: 0.0,
        ..TrackerConfig::default()
    };
    let dim = index.payload_dim();
    let direct: Vec<f32> = (0..dim).map(|i| 100.0 + i as f32).collect();
    for w in [0.0f32, 0.3, 1.0] {
        let cfg = TrackerConfig {
            direct_weight: w,
            ..plain.clone()
        };
        let (mut with, mut without) = (
            Tracker::new(cfg.clone()).unwrap(),
            Tracker::new(cfg).unwrap(),
        );
        for &(u, v) in path(20, 10).iter() {
            embed(u, v, &mut f);
            let a = with.step(&index, &f, Some(&direct)).unwrap();
            let b = without.step(&index, &f, None).unwrap();
            // The search does not depend on the estimate; only the output does.
            assert_eq!((a.entry, a.mode), (b.entry, b.mode));
            for ((o, n), d) in with.payload().iter().zip(without.payload()).zip(&direct) {
                let want = (1.0 - w) * n + w * d;
                assert!((o - want).abs() < 1e-3, "weight {w}: {o} vs {want}");
            }
        }
    }
    let mut t = Tracker::new(TrackerConfig::default()).unwrap();
    embed(0.5, 0.5, &mut f);
    let e = t.step(&index, &f, Some(&direct[..dim - 1])).unwrap_err();
    assert!(e.to_string().contains("direct estimate"), "{e}");
    for bad in [-0.1, 1.5, f32::NAN] {
        let cfg = TrackerConfig {
            direct_weight: bad,
            ..TrackerConfig::default()
        };
        assert!(Tracker::new(cfg).is_err(), "direct_weight {bad}");
    }
}

#[test]
fn the_guide_prefers_candidates_that_agree_with_the_direct_estimate() {
    let index = toy_index();
    // Entry 3 matches the features best, entry 700 agrees with the direct estimate.
    let (p, q) = (index.payload(3).to_vec(), index.payload(700).to_vec());
    let hits = [hit(3, 1.0), hit(700, 2.0)];
    let out = |guide: f32, blend: usize, direct: &[f32]| {
        let mut b = Blender::new(blend, 1.0).unwrap().with_guide(guide).unwrap();
        b.update(&index, &hits, true, Some(direct));
        b.output().to_vec()
    };
    // Unguided, one candidate: the nearest. Guided: the one whose payload is the estimate.
    assert_eq!(out(0.0, 1, &q), p);
    assert_eq!(out(5.0, 1, &q), q);
    // An estimate halfway between them leaves the feature distance to decide.
    let mid: Vec<f32> = p.iter().zip(&q).map(|(a, b)| 0.5 * (a + b)).collect();
    assert_eq!(out(5.0, 1, &mid), p);
    // Two candidates: weights 1/distance times exp(−m / (2 σ²)), m the mean squared
    // difference from the estimate (0 for entry 700).
    let sigma = 40.0f32;
    let m: f32 = p
        .iter()
        .zip(&q)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f32>()
        / p.len() as f32;
    let (wp, wq) = ((-m / (2.0 * sigma * sigma)).exp(), 0.5);
    for ((o, a), b) in out(sigma, 2, &q).iter().zip(&p).zip(&q) {
        let want = (wp * a + wq * b) / (wp + wq);
        assert!((o - want).abs() < 1e-3, "{o} vs {want}");
    }
    // A very wide guide weighs by distance alone, as the unguided blend does.
    for (o, w) in out(1e6, 2, &q).iter().zip(&out(0.0, 2, &q)) {
        assert!((o - w).abs() < 1e-3, "{o} vs {w}");
    }
    // Far from every candidate (all weights underflow as plain exponentials), the guide
    // still picks the nearest in payload.
    let far: Vec<f32> = q.iter().map(|v| v + 1e4).collect();
    assert_eq!(out(1.0, 1, &far), q);
    // A wrongly sized estimate is ignored by the blender.
    assert_eq!(out(5.0, 1, &q[..1]), p);
    for bad in [-1.0, f32::NAN, f32::INFINITY] {
        assert!(
            Blender::new(2, 1.0).unwrap().with_guide(bad).is_err(),
            "guide {bad}"
        );
        let cfg = TrackerConfig {
            guide_rms: bad,
            ..TrackerConfig::default()
        };
        assert!(Tracker::new(cfg).is_err(), "guide_rms {bad}");
    }
}

proptest::proptest! {
    /// Guided or not, the blend is a weighted mean of its candidates' payloads (the direct
    /// estimate only chooses and weighs them while its own weight is 0).
    #[test]
    fn a_guided_blend_stays_within_its_candidates(
        entries in proptest::collection::vec((0u32..1600, 0.0f32..50.0), 1..20),
        guide in 0.0f32..100.0,
        blend in 1usize..10,
        direct in proptest::collection::vec(-50.0f32..150.0, 2),
    ) {
        let index = toy_index();
        let mut hits: Vec<som_index::Hit> = entries
            .iter()
            .map(|&(entry, distance)| hit(entry, distance))
            .collect();
        hits.sort_by(|a, b| a.distance.total_cmp(&b.distance));
        let mut b = Blender::new(blend, 1.0).unwrap().with_guide(guide).unwrap();
        b.update(&index, &hits, true, Some(&direct));
        for (k, o) in b.output().iter().enumerate() {
            let lo = hits.iter().map(|h| index.payload(h.entry)[k]).fold(f32::INFINITY, f32::min);
            let hi = hits.iter().map(|h| index.payload(h.entry)[k]).fold(f32::NEG_INFINITY, f32::max);
            proptest::prop_assert!(o.is_finite() && *o >= lo - 1e-3 && *o <= hi + 1e-3, "{o} not in [{lo}, {hi}]");
        }
    }
}
