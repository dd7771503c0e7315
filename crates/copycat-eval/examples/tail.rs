//! Where the per-frame latency tail comes from: the evaluation's latency pass, frame by frame,
//! with the features stage split into its parts (localise, reduce, contour, HLAC; localised
//! pipelines; the segmented one is split into mask, palm + fine mask + contour, and HLAC +
//! thumbnail), the estimator's four stages (features, projection, direct estimate, tracker
//! step), and the search stage into the neighbourhood search and the coarse-to-fine probe.
//!
//! `cargo run --release -p copycat-eval --example tail -- [DB] [PASSES] [CACHE]`
//!
//! With CACHE (a file of the held-out frames' features, written on the first run), later runs
//! time only the search stage, as thread CPU time per frame (immune to preemption; usable
//! under `valgrind --tool=callgrind`).
//!
//! `TAIL_PROBE_BUDGET=N` sets the tracker's [`TrackerConfig::probe_budget`] (default: the
//! tracker's default; 0 = unbounded).
//!
//! Each held-out frame is timed `PASSES` times (default 5, like the evaluation's 10,000 frames
//! over 2,000 held-out ones). A frame that is slow in every pass is slow because of its
//! content (the code's tail); a frame slow once is the machine's.

use std::path::PathBuf;
use std::time::Instant;

use copycat_eval::SyntheticConfig;
use estimator::{Estimator, Summary, percentile};
use hand_db::Database;
use hlac::{
    ContourExtractor, GrayView, Hlac, Localiser, ReduceScratch, SquareRegion, Thumbnail,
    TurnedScratch, reduce_into, reduce_turned_into,
};
use som_index::SearchScratch;
use tracker::{SearchMode, TrackerConfig};

fn stats(name: &str, v: &[f64]) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let q = |p: f64| percentile(&s, p).unwrap_or(0.0);
    let sum = Summary::of_sorted(&s);
    println!(
        "{name:<22} p50 {:>8.2}  p90 {:>8.2}  p99 {:>8.2}  p99.9 {:>8.2}  max {:>9.2}  mean {:>8.2}",
        sum.p50,
        q(0.9),
        sum.p99,
        q(0.999),
        sum.max,
        sum.mean
    );
}

fn us(a: Instant, b: Instant) -> f64 {
    (b - a).as_secs_f64() * 1e6
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let db_path = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("target/copycat-db.bin"));
    let passes: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(5);
    let cache = args.next().map(PathBuf::from);
    let db = Database::load(&db_path)?;
    let index = db.index();
    if let Some(bytes) = cache.as_ref().and_then(|c| std::fs::read(c).ok()) {
        let feats: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        return search_cpu(&db, &feats, passes);
    }
    println!(
        "{} entries, {} bottom classes, byte storage {}",
        index.len(),
        index.bottom_class_count(),
        index.uses_byte_storage()
    );
    let (frames, _) = copycat_eval::held_out_frames(&db, &SyntheticConfig::default())?;
    let n = frames.len();
    let mut estimator = db.estimator(tracker_config())?;
    let cfg = *estimator.hlac().config();
    let dim = estimator.models().query_len();
    let mut features = vec![0f32; dim];

    // Pass 1: the evaluation's loop, per frame.
    let warm = 500;
    let mut tot = vec![Vec::new(); n];
    let (mut all_t, mut all_f, mut all_s) = (Vec::new(), Vec::new(), Vec::new());
    let mut modes = [0usize; 4];
    let mut frame_work = vec![(0usize, 0usize, SearchMode::Initial); n];
    // Per held-out frame, the fastest pass of each of the estimator's four stages.
    let mut stage_min = vec![[f64::INFINITY; 4]; n];
    for i in 0..warm + passes * n {
        let f = &frames[i % n];
        let r = estimator.estimate(f.view()?)?;
        let est = r.search;
        let (f_us, s_us) = (r.times.features_us(), r.times.search_us());
        if i >= warm {
            all_t.push(f_us + s_us);
            all_f.push(f_us);
            all_s.push(s_us);
            tot[i % n].push((f_us, s_us));
            let t = r.times;
            let us = |d: std::time::Duration| d.as_secs_f64() * 1e6;
            for (m, v) in stage_min[i % n].iter_mut().zip([
                us(t.features),
                us(t.projection),
                us(t.regressor),
                us(t.search),
            ]) {
                *m = m.min(v);
            }
            let w = estimator.tracker().last_work();
            frame_work[i % n] = (w.entries, w.representatives, est.mode);
            modes[match est.mode {
                SearchMode::Initial => 0,
                SearchMode::Neighbourhood => 1,
                SearchMode::Refined => 2,
                SearchMode::Reacquired => 3,
            }] += 1;
        }
    }
    println!("== evaluation loop, {} timed frames (µs)", all_t.len());
    stats("total", &all_t);
    stats("features", &all_f);
    stats("search", &all_s);
    println!("modes initial/neighbourhood/refined/reacquired: {modes:?}");
    // Per held-out frame: its fastest pass (the content's cost, the machine's noise removed).
    let best_f: Vec<f64> = tot
        .iter()
        .map(|v| v.iter().map(|x| x.0).fold(f64::INFINITY, f64::min))
        .collect();
    let best_s: Vec<f64> = tot
        .iter()
        .map(|v| v.iter().map(|x| x.1).fold(f64::INFINITY, f64::min))
        .collect();
    let best_t: Vec<f64> = tot
        .iter()
        .map(|v| v.iter().map(|x| x.0 + x.1).fold(f64::INFINITY, f64::min))
        .collect();
    println!("== per held-out frame, fastest of {passes} passes (the content's cost)");
    stats("total (min)", &best_t);
    stats("features (min)", &best_f);
    stats("search (min)", &best_s);
    for (k, name) in [
        "  hlac features",
        "  projection",
        "  direct estimate",
        "  tracker step",
    ]
    .iter()
    .enumerate()
    {
        let v: Vec<f64> = stage_min.iter().map(|m| m[k]).collect();
        stats(&format!("{name} (min)"), &v);
    }
    let mut by_s: Vec<usize> = (0..n).collect();
    by_s.sort_by(|&a, &b| best_s[b].total_cmp(&best_s[a]));
    println!("slowest frames by search (frame, µs, entries, representatives, mode):");
    for &i in &by_s[..12] {
        let (e, r, m) = frame_work[i];
        println!("  {i:>5} {:>7.1} {e:>4} {r:>4} {m:?}", best_s[i]);
    }
    // Search time against entries read: is the search tail the work, or something else?
    for (lo, hi) in [
        (0, 120),
        (120, 160),
        (160, 200),
        (200, 250),
        (250, 300),
        (300, 1000),
    ] {
        let v: Vec<f64> = (0..n)
            .filter(|&i| (lo..hi).contains(&frame_work[i].0))
            .map(|i| best_s[i])
            .collect();
        if !v.is_empty() {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            println!(
                "  entries {lo:>3}..{hi:<4}: {:>5} frames, search (min) mean {m:.1} µs",
                v.len()
            );
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| best_f[b].total_cmp(&best_f[a]));
    println!(
        "slowest frames by features: {:?}",
        order[..10]
            .iter()
            .map(|&i| (i, best_f[i].round()))
            .collect::<Vec<_>>()
    );

    // Pass 2: the features stage split into its parts (must reproduce the pipeline). The
    // split re-implements the localised pipeline only; the segment stage has its own timings
    // in hlac's criterion benches.
    if let Some(seg) = cfg.segment {
        return segment_split(&frames, cfg, seg, passes);
    }
    let mut localiser = cfg.localise.map(Localiser::new).transpose()?;
    let mut contour = cfg.contour.map(ContourExtractor::new).transpose()?;
    let mut hlac = Hlac::new(cfg.hlac)?;
    let mut thumbnail = cfg.thumbnail.map(Thumbnail::new).transpose()?;
    let mut reduce = ReduceScratch::new();
    let mut turned = TurnedScratch::new();
    let s = cfg.size;
    let (mut working, mut cimg) = (vec![0u8; s * s], vec![0u8; s * s]);
    let mut check = vec![0f32; dim];
    let mut raw = vec![0f32; estimator.hlac().feature_len()];
    let hlac_len = cfg.hlac.feature_len();
    let projection = estimator.models().projection.clone();
    let mut parts: [Vec<f64>; 6] = Default::default();
    let mut per_frame_parts = vec![[f64::INFINITY; 6]; n];
    for p in 0..passes {
        for (k, frame) in frames.iter().enumerate() {
            let view = GrayView::new(&frame.data, frame.width, frame.height)?;
            let t0 = Instant::now();
            let located = localiser.as_mut().and_then(|l| l.locate(view));
            let t1 = Instant::now();
            match located.and_then(|l| l.turned) {
                Some(sq) => reduce_turned_into(view, sq, s, &mut working, &mut turned)?,
                None => {
                    let region = located
                        .map(|l| l.region)
                        .unwrap_or_else(|| SquareRegion::paper(frame.width, frame.height));
                    reduce_into(view, region, s, &mut working, &mut reduce)?
                }
            }
            let t2 = Instant::now();
            if let Some(c) = contour.as_mut() {
                c.extract(GrayView::new(&working, s, s)?, &mut cimg)?;
            }
            let t3 = Instant::now();
            let (raw_hlac, raw_thumb) = raw.split_at_mut(hlac_len);
            hlac.binary(GrayView::new(&cimg, s, s)?, raw_hlac)?;
            let t4 = Instant::now();
            if let (Some(t), Some(c)) = (thumbnail.as_mut(), contour.as_ref()) {
                t.compute(GrayView::new(&working, s, s)?, c, raw_thumb)?;
            }
            let t4b = Instant::now();
            match &projection {
                Some(pr) => pr.apply(&raw, &mut features)?,
                None => features.copy_from_slice(&raw),
            }
            let t5 = Instant::now();
            let t = [
                us(t0, t1),
                us(t1, t2),
                us(t2, t3),
                us(t3, t4),
                us(t4, t4b),
                us(t4b, t5),
            ];
            for j in 0..6 {
                parts[j].push(t[j]);
                per_frame_parts[k][j] = per_frame_parts[k][j].min(t[j]);
            }
            if p == 0 {
                check.copy_from_slice(estimator.query_features(view)?);
                assert_eq!(check, features, "stage split differs from the pipeline");
            }
        }
    }
    println!("== features stage split, {} frames (µs)", parts[0].len());
    for (j, name) in [
        "localise",
        "reduce",
        "contour",
        "hlac binary",
        "thumbnail",
        "projection",
    ]
    .iter()
    .enumerate()
    {
        stats(name, &parts[j]);
        let col: Vec<f64> = per_frame_parts.iter().map(|x| x[j]).collect();
        stats(&format!("{name} (min/frame)"), &col);
    }

    // Pass 3: the search stage split: neighbourhood vs coarse probe, on the tracker's path.
    let mut all_feats = Vec::with_capacity(n * dim);
    for frame in &frames {
        let view = frame.view()?;
        all_feats.extend_from_slice(estimator.query_features(view)?);
    }
    if let Some(c) = &cache {
        let bytes: Vec<u8> = all_feats.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(c, bytes)?;
    }
    estimator.reset();
    let mut prev = Vec::with_capacity(n);
    for q in all_feats.chunks_exact(dim) {
        prev.push(estimator.estimate_query(q)?.search.class);
    }
    let (mut sl, mut sp) = (SearchScratch::new(), SearchScratch::new());
    let (mut tn, mut tc, mut th, mut tnh) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut st = SearchScratch::new();
    let (mut tt, mut wr, mut wc, mut we) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut wpe, mut wpr, mut wne) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..passes {
        for (k, q) in all_feats.chunks_exact(dim).enumerate() {
            let from = prev[(k + n - 1) % n];
            let t0 = Instant::now();
            std::hint::black_box(index.search_neighbourhood(q, from, 16, &mut sl)?);
            let t1 = Instant::now();
            std::hint::black_box(index.search_coarse(q, 16, &mut sp)?);
            let t2 = Instant::now();
            // The same searches again: everything they read is now in cache.
            std::hint::black_box(index.search_neighbourhood(q, from, 16, &mut sl)?);
            let t3 = Instant::now();
            std::hint::black_box(index.search_coarse(q, 16, &mut sp)?);
            let t4 = Instant::now();
            tn.push(us(t0, t1));
            tc.push(us(t1, t2));
            tnh.push(us(t2, t3));
            th.push(us(t3, t4));
            let t5 = Instant::now();
            std::hint::black_box(index.search_tracked(q, from, 16, &mut st)?);
            let t6 = Instant::now();
            tt.push(us(t5, t6));
            let w = st.work();
            wr.push(w.representatives as f64);
            wc.push(w.classes as f64);
            we.push(w.entries as f64);
            index.search_coarse(q, 16, &mut sp)?;
            wpe.push(sp.work().entries as f64);
            wpr.push(sp.work().representatives as f64);
            index.search_neighbourhood(q, from, 16, &mut sl)?;
            wne.push(sl.work().entries as f64);
        }
    }
    stats("tracked (hot)", &tt);
    stats("tracked reps", &wr);
    stats("tracked classes", &wc);
    stats("tracked entries", &we);
    stats("coarse reps", &wpr);
    stats("coarse entries", &wpe);
    stats("neighbourhood entries", &wne);
    println!("== search stage split (µs)");
    stats("neighbourhood", &tn);
    stats("coarse probe", &tc);
    stats("neighbourhood (hot)", &tnh);
    stats("coarse probe (hot)", &th);
    Ok(())
}

/// The tracker's configuration, with `TAIL_PROBE_BUDGET` applied.
fn tracker_config() -> TrackerConfig {
    let mut c = TrackerConfig::default();
    if let Some(b) = std::env::var("TAIL_PROBE_BUDGET")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        c.probe_budget = b;
    }
    c
}

/// Thread CPU time in nanoseconds (time actually spent on a CPU, preemption excluded).
fn cpu_ns() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0.0)
}

/// Mean CPU time per frame of the estimator's search half (regressor and tracker) and of
/// each search over the cached features.
fn search_cpu(
    db: &Database,
    feats: &[f32],
    passes: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let index = db.index();
    let dim = index.feature_dim();
    let n = feats.len() / dim;
    let mut estimator: Estimator = db.estimator(tracker_config())?;
    let mut prev = Vec::with_capacity(n);
    let mut reacq = 0;
    for q in feats.chunks_exact(dim) {
        let e = estimator.estimate_query(q)?.search;
        prev.push(e.class);
        reacq += usize::from(e.reacquired);
    }
    let frames = (passes * n) as f64;
    let c0 = cpu_ns();
    for _ in 0..passes {
        for q in feats.chunks_exact(dim) {
            std::hint::black_box(estimator.estimate_query(q)?);
        }
    }
    let c1 = cpu_ns();
    let mut s = SearchScratch::new();
    for _ in 0..passes {
        for (k, q) in feats.chunks_exact(dim).enumerate() {
            let from = prev[(k + n - 1) % n];
            std::hint::black_box(index.search_neighbourhood(q, from, 16, &mut s)?);
        }
    }
    let c2 = cpu_ns();
    for _ in 0..passes {
        for q in feats.chunks_exact(dim) {
            std::hint::black_box(index.search_coarse(q, 16, &mut s)?);
        }
    }
    let c3 = cpu_ns();
    for _ in 0..passes {
        for (k, q) in feats.chunks_exact(dim).enumerate() {
            let from = prev[(k + n - 1) % n];
            std::hint::black_box(index.search_tracked(q, from, 16, &mut s)?);
        }
    }
    let c4 = cpu_ns();
    println!(
        "{n} frames × {passes}: CPU µs/frame: estimator (regressor + tracker) {:.2}, neighbourhood {:.2}, coarse {:.2}, tracked {:.2} (first pass re-acquisitions {reacq})",
        (c1 - c0) / frames / 1e3,
        (c2 - c1) / frames / 1e3,
        (c3 - c2) / frames / 1e3,
        (c4 - c3) / frames / 1e3
    );
    Ok(())
}

/// The segmented pipeline's features split by timing its public steps on each frame: the
/// mask alone (a separate `Masker`), the preprocessing (mask, palm, fine mask, contour), and
/// the whole features call; the differences give palm + fine mask + contour and HLAC +
/// thumbnail. Fastest of `passes` per frame.
fn segment_split(
    frames: &[camera::Frame],
    cfg: hlac::PipelineConfig,
    seg: hlac::SegmentConfig,
    passes: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut masker = hlac::Masker::new(seg.mask)?;
    let mut pipeline = hlac::FeaturePipeline::new(cfg)?;
    let mut out = vec![0f32; pipeline.feature_len()];
    let mut best = vec![[f64::INFINITY; 3]; frames.len()];
    for _ in 0..passes {
        for (k, frame) in frames.iter().enumerate() {
            let view = frame.view()?;
            let t0 = Instant::now();
            masker.segment(view)?;
            let t1 = Instant::now();
            pipeline.prepare(view)?;
            let t2 = Instant::now();
            pipeline.features(view, &mut out)?;
            let t3 = Instant::now();
            for (m, v) in best[k].iter_mut().zip([us(t0, t1), us(t1, t2), us(t2, t3)]) {
                *m = m.min(v);
            }
        }
    }
    println!("== the segmented features split, fastest of {passes} passes per frame (µs)");
    let col = |k: usize| best.iter().map(|b| b[k]).collect::<Vec<f64>>();
    let (mask, prepare, whole) = (col(0), col(1), col(2));
    stats("mask (survey)", &mask);
    let rest: Vec<f64> = prepare.iter().zip(&mask).map(|(p, m)| p - m).collect();
    stats("palm+fine+contour", &rest);
    let tail: Vec<f64> = whole.iter().zip(&prepare).map(|(w, p)| w - p).collect();
    stats("hlac+thumbnail", &tail);
    stats("features (whole)", &whole);
    Ok(())
}
