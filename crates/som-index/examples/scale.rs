//! Builds an index of synthetic clustered data and prints the build time, the class-size
//! histogram, agreement of the fast searches with the exhaustive one, and search latencies.
//!
//! `cargo run --release -p som-index --example scale -- --entries 15000`
//!
//! By default every entry goes through `Index::build_sampled`: the layered SOM of `--sample`
//! entries (default 20,000), the rest assigned and re-organised. With `--insert`, up to
//! `--build-entries` items (default 15,000) are organised by `Index::build` and the rest are
//! added one by one with `Index::insert` (the earlier way, for comparison).

use std::time::Instant;

use anyhow::Result;
use clap::Parser;
use som_index::synthetic::{Synthetic, SyntheticSpec};
use som_index::{Index, IndexConfig, SearchScratch};

#[derive(Parser, Debug)]
struct Args {
    /// Total entries.
    #[arg(long, default_value_t = 15_000)]
    entries: usize,
    /// Entries the sampled build self-organises.
    #[arg(long, default_value_t = som_index::DEFAULT_SAMPLE)]
    sample: usize,
    /// Build `--build-entries` with the SOM and insert the rest one by one instead.
    #[arg(long)]
    insert: bool,
    /// With `--insert`: entries organised by the SOM build; the rest are inserted.
    #[arg(long, default_value_t = 15_000)]
    build_entries: usize,
    /// Feature dimension.
    #[arg(long, default_value_t = 1600)]
    feature_dim: usize,
    /// Payload dimension.
    #[arg(long, default_value_t = 22)]
    payload_dim: usize,
    /// Queries for agreement and latency.
    #[arg(long, default_value_t = 500)]
    queries: usize,
    /// Exhaustive searches timed and used as the reference (they are slow at 1 M).
    #[arg(long, default_value_t = 500)]
    exhaustive_queries: usize,
    /// Standard deviation of the query noise per feature.
    #[arg(long, default_value_t = 8.0)]
    sigma: f32,
    /// Maximum SOM epochs per round (default: the configuration's).
    #[arg(long)]
    epochs: Option<usize>,
    /// Coarse-to-fine beam per upper layer (default: the configuration's).
    #[arg(long)]
    beam: Option<usize>,
    /// Coarse-to-fine bottom beam (default: the configuration's).
    #[arg(long)]
    bottom_beam: Option<usize>,
    /// Recompute the neighbour lists exactly after the insertions.
    #[arg(long)]
    rebuild_neighbours: bool,
    /// Round queries to integers in 0..=255, as a camera frame's HLAC counts are.
    #[arg(long)]
    integer_queries: bool,
    /// Seed of the data.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// CPU seconds used by this process so far (user + system, all threads), from /proc on Linux:
/// on a shared machine this says what a build costs when wall time is inflated by others.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let after = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on Linux.
    Some(ticks / 100.0)
}

/// CPU nanoseconds this thread has run (Linux schedstat): per-query CPU cost over a batch,
/// immune to time the thread spent descheduled on a busy machine.
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Nearest rank, the rule of every report (`estimator::percentile`; som-index sits below
/// the estimator crate, so the rule is restated here rather than imported).
fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        return f64::NAN;
    }
    let rank = (p.clamp(0.0, 1.0) * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1]
}

fn report(name: &str, times: &mut [f64]) {
    let mean = times.iter().sum::<f64>() / times.len().max(1) as f64;
    let med = percentile(times, 0.5);
    let p99 = percentile(times, 0.99);
    let max = percentile(times, 1.0);
    println!(
        "  {name:<14} mean {mean:>10.2} µs  median {med:>10.2} µs  p99 {p99:>10.2} µs  max {max:>10.2} µs"
    );
}

/// The earlier way: the SOM of the first `--build-entries` items, then one insert per item.
fn build_and_insert(a: &Args, synth: &Synthetic, config: &IndexConfig) -> Result<Index> {
    let (fd, pd) = (a.feature_dim, a.payload_dim);
    let nb = a.build_entries.min(a.entries);
    println!(
        "som-index scale: {} entries ({} built, {} inserted), {fd} features, {pd} payload, {} rayon threads",
        a.entries,
        nb,
        a.entries - nb,
        rayon::current_num_threads()
    );
    let t = Instant::now();
    let (f, p) = synth.generate(nb);
    println!("generate {nb}: {:.2} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let cpu0 = cpu_seconds();
    let mut index = Index::build(&f, fd, &p, pd, config)?;
    let cpu = match (cpu0, cpu_seconds()) {
        (Some(a), Some(b)) => format!(", {:.2} s of CPU", b - a),
        _ => String::new(),
    };
    println!("build {nb}: {:.2} s wall{cpu}", t.elapsed().as_secs_f64());
    drop((f, p));
    if a.entries > nb {
        index.reserve(a.entries - nb);
        let t = Instant::now();
        let mut fb = vec![0.0f32; fd];
        let mut pb = vec![0.0f32; pd];
        let mut scratch = SearchScratch::new();
        for i in nb..a.entries {
            synth.item(i as u64, &mut fb, &mut pb);
            index.insert_with(&fb, &pb, &mut scratch)?;
            if (i + 1) % 100_000 == 0 {
                println!(
                    "  inserted up to {} ({:.1} s)",
                    i + 1,
                    t.elapsed().as_secs_f64()
                );
            }
        }
        let dt = t.elapsed().as_secs_f64();
        println!(
            "insert {}: {:.2} s ({:.1} µs per entry)",
            a.entries - nb,
            dt,
            dt * 1e6 / (a.entries - nb) as f64
        );
    }
    Ok(index)
}

/// Peak resident memory (VmHWM) of this process, where /proc is available.
fn peak_rss() -> String {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        })
        .map_or_else(|| "n/a".into(), |k| format!("{:.2} GiB", k / 1048576.0))
}

fn main() -> Result<()> {
    let a = Args::parse();
    let (fd, pd) = (a.feature_dim, a.payload_dim);
    let synth = Synthetic::new(SyntheticSpec {
        feature_dim: fd,
        payload_dim: pd,
        seed: a.seed,
        ..Default::default()
    });
    let mut cb = IndexConfig::builder();
    if let Some(e) = a.epochs {
        cb = cb.max_epochs(e);
    }
    if let Some(b) = a.beam {
        cb = cb.beam(b);
    }
    if let Some(b) = a.bottom_beam {
        cb = cb.bottom_beam(b);
    }
    let config = cb.check()?;
    let mut index = if a.insert {
        build_and_insert(&a, &synth, &config)?
    } else {
        println!(
            "som-index scale: {} entries (sampled build, sample {}), {fd} features, {pd} payload, {} rayon threads",
            a.entries,
            a.sample.min(a.entries),
            rayon::current_num_threads()
        );
        let t = Instant::now();
        let (rows, p) = synth.generate_rows(a.entries)?;
        println!(
            "generate {}: {:.2} s ({})",
            a.entries,
            t.elapsed().as_secs_f64(),
            if rows.is_bytes() { "bytes" } else { "floats" }
        );
        let t = Instant::now();
        let cpu0 = cpu_seconds();
        let (index, r) = Index::build_sampled(rows, p, pd, &config, a.sample)?;
        let cpu = match (cpu0, cpu_seconds()) {
            (Some(a), Some(b)) => format!(", {:.2} s of CPU", b - a),
            _ => String::new(),
        };
        println!(
            "build {}: {:.2} s wall{cpu}; peak memory so far {}",
            a.entries,
            t.elapsed().as_secs_f64(),
            peak_rss()
        );
        println!(
            "  sample SOM {:.2} s ({} cells), assign {:.2} s, bottom classes {:.2} s, upper layers {:.2} s, neighbours {:.2} s, assemble {:.2} s",
            r.sample_build.as_secs_f64(),
            r.cells,
            r.assign.as_secs_f64(),
            r.bottom.as_secs_f64(),
            r.upper.as_secs_f64(),
            r.neighbours.as_secs_f64(),
            r.assemble.as_secs_f64()
        );
        index
    };
    if a.rebuild_neighbours {
        let t = Instant::now();
        index.rebuild_neighbours();
        println!(
            "rebuild neighbour lists: {:.2} s",
            t.elapsed().as_secs_f64()
        );
    }
    println!("layers (top first): {:?}", index.layer_sizes());
    for l in 0..index.layer_sizes().len() - 1 {
        let s = index.upper_class_sizes(l);
        println!(
            "  upper layer {l}: members per class min {} max {}",
            s.iter().min().unwrap_or(&0),
            s.iter().max().unwrap_or(&0)
        );
    }
    let (lo, hi) = config.class_size_range();
    println!("bottom class sizes (allowed {lo}..={hi}):");
    for (size, count) in index.class_size_histogram() {
        println!(
            "  {size:>3} entries: {count:>7} classes {}",
            "#".repeat((count * 60 / index.bottom_class_count()).max(1))
        );
    }
    let out_of_range = index
        .class_sizes()
        .iter()
        .filter(|&&s| s < lo || s > hi)
        .count();
    println!("classes out of range: {out_of_range}");

    // Queries: items chosen at random across the whole index, plus noise.
    let nq = a.queries;
    let mut queries = Vec::with_capacity(nq * fd);
    let mut origin = Vec::with_capacity(nq);
    let mut fb = vec![0.0f32; fd];
    let mut pb = vec![0.0f32; pd];
    for j in 0..nq {
        let i = (j as u64).wrapping_mul(2_654_435_761) % a.entries as u64;
        synth.item(i, &mut fb, &mut pb);
        let mut q = vec![0.0f32; fd];
        synth.query(&fb, j as u64, a.sigma, &mut q);
        if a.integer_queries {
            q.iter_mut().for_each(|v| *v = v.round().clamp(0.0, 255.0));
        }
        queries.extend_from_slice(&q);
        origin.push(i as u32);
    }
    let mut s = SearchScratch::new();
    let ne = a.exhaustive_queries.min(nq);
    let mut t_ex = Vec::new();
    let mut truth = Vec::new();
    for q in queries.chunks_exact(fd).take(ne) {
        let t = Instant::now();
        let h = index.search_exhaustive(q, 1, &mut s)?[0];
        t_ex.push(t.elapsed().as_secs_f64() * 1e6);
        truth.push(h.entry);
    }
    let same_as_origin = truth.iter().zip(&origin).filter(|(a, b)| a == b).count();
    let (mut t_co, mut t_nb) = (Vec::new(), Vec::new());
    let (mut agree_co, mut agree_nb) = (0usize, 0usize);
    // Two passes: the first warms caches and scratch buffers, the second is timed.
    for pass in 0..2 {
        for (j, q) in queries.chunks_exact(fd).enumerate() {
            let t = Instant::now();
            let h = index.search_coarse(q, 1, &mut s)?[0];
            let dt = t.elapsed().as_secs_f64() * 1e6;
            if pass == 1 {
                t_co.push(dt);
                if j < ne && h.entry == truth[j] {
                    agree_co += 1;
                }
            }
            let from = index.class_of(origin[j]);
            let t = Instant::now();
            let h = index.search_neighbourhood(q, from, 1, &mut s)?[0];
            let dt = t.elapsed().as_secs_f64() * 1e6;
            if pass == 1 {
                t_nb.push(dt);
                if j < ne && h.entry == truth[j] {
                    agree_nb += 1;
                }
            }
        }
    }
    println!(
        "queries: {nq} items + N(0, {}²) noise per feature; reference: {ne} exhaustive",
        a.sigma
    );
    println!(
        "  exhaustive answer is the noisy query's own item: {:.1} %",
        100.0 * same_as_origin as f64 / ne as f64
    );
    println!(
        "  coarse-to-fine agrees with exhaustive: {:.1} %",
        100.0 * agree_co as f64 / ne as f64
    );
    println!(
        "  neighbourhood (from the item's class) agrees with exhaustive: {:.1} %",
        100.0 * agree_nb as f64 / ne as f64
    );
    // CPU time per query over whole batches (the wall-clock figures below include time
    // descheduled when the machine is busy).
    let mut cpu_line = String::new();
    for (name, which) in [("coarse", 0), ("neighbourhood", 1), ("tracked", 2)] {
        let (Some(t0), reps) = (thread_cpu_ns(), 5usize) else {
            break;
        };
        for _ in 0..reps {
            for (j, q) in queries.chunks_exact(fd).enumerate() {
                let h = match which {
                    0 => index.search_coarse(q, 1, &mut s)?[0],
                    1 => index.search_neighbourhood(q, index.class_of(origin[j]), 1, &mut s)?[0],
                    _ => index.search_neighbourhood(
                        &queries[..fd],
                        index.class_of(origin[0]),
                        1,
                        &mut s,
                    )?[0],
                };
                std::hint::black_box(h);
            }
        }
        if let Some(t1) = thread_cpu_ns() {
            let per = (t1 - t0) as f64 / 1e3 / (reps * nq) as f64;
            cpu_line.push_str(&format!("  {name} {per:.2} µs"));
        }
    }
    println!(
        "CPU time per query:{cpu_line}  (tracked: the same query and class again and again, as in tracking)"
    );
    println!("latency (wall clock, this machine):");
    report("exhaustive", &mut t_ex);
    report("coarse", &mut t_co);
    report("neighbourhood", &mut t_nb);
    println!("peak memory (VmHWM): {}", peak_rss());
    Ok(())
}
