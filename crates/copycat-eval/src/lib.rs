#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod draw;
pub mod mask_check;
pub mod metrics;
pub mod overlay;
pub mod plot;
pub mod robot;
pub mod sign_digits;
pub mod synthetic;

use std::path::{Path, PathBuf};

use camera::{Frame, FrameSource};
use estimator::Summary;
use hand_db::Database;
use hand_model::{HandPose, JOINT_COUNT, KeyPosture};
use serde::{Deserialize, Serialize};
use som_index::{EntryId, SearchScratch};
use tracker::{Blender, TrackerConfig, payload_far};

pub use metrics::{ErrorAccumulator, EstimatorStats, FINGER_JOINTS, JointStats, Mae, Pooled};
pub use robot::to_robot;
pub use synthetic::{SyntheticConfig, SyntheticSource, Truth};

/// The joints of the paper's Fig. 9: thumb IP, middle–ring abduction, middle PIP.
pub const PLOT_JOINTS: [usize; 3] = [2, 14, 8];

/// What to evaluate. `Default` is the evaluation the documented figures quote.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalOptions {
    /// The database file.
    pub db: PathBuf,
    /// The held-out sequences (frames, seed and perturbation ranges).
    pub synthetic: SyntheticConfig,
    /// The tracker's settings.
    pub tracker: TrackerConfig,
    /// Run exhaustive search on every frame (slow on very large databases).
    pub exhaustive: bool,
    /// Frames timed in the latency pass (cycling through the held-out frames), ≥ 10,000.
    pub latency_frames: usize,
    /// Untimed warm-up frames before the latency pass.
    pub warmup_frames: usize,
    /// Write the JSON report here.
    pub json: Option<PathBuf>,
    /// Write the Fig. 9 style plot here.
    pub plot: Option<PathBuf>,
    /// Frames shown in the plot (from the start).
    pub plot_frames: usize,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            db: PathBuf::from("target/copycat-db.bin"),
            synthetic: SyntheticConfig::default(),
            tracker: TrackerConfig::default(),
            exhaustive: true,
            latency_frames: 10_000,
            warmup_frames: 500,
            json: None,
            plot: None,
            plot_frames: 500,
        }
    }
}

/// Errors of the evaluation.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The database could not be loaded.
    #[error("database: {0}")]
    Db(#[from] hand_db::DbError),
    /// A frame source failed.
    #[error("frames: {0}")]
    Camera(#[from] camera::CameraError),
    /// Features could not be computed.
    #[error("features: {0}")]
    Features(#[from] hlac::HlacError),
    /// The search failed.
    #[error("search: {0}")]
    Index(#[from] som_index::IndexError),
    /// The tracker failed.
    #[error("tracker: {0}")]
    Tracker(#[from] tracker::TrackerError),
    /// The per-frame path failed.
    #[error("{0}")]
    Estimator(#[from] estimator::EstimatorError),
    /// The options are invalid.
    #[error("invalid evaluation options: {0}")]
    Options(String),
    /// Writing a report failed.
    #[error("{path}: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// Latency figures, microseconds: the one summary every report uses (nearest-rank
/// percentiles, [`estimator::percentile`]).
pub type Latency = Summary;

/// Per-stage median times (microseconds) of the per-frame path.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageLatency {
    /// Frame to features (localise, downscale, contour, HLAC: hlac's single function).
    pub features: Latency,
    /// Tracker search and copying out the 22 angles.
    pub search: Latency,
}

/// The evaluation's results (the JSON report).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Frames evaluated for accuracy.
    pub frames: usize,
    /// Entries in the database.
    pub db_entries: usize,
    /// The database file.
    pub db_path: String,
    /// The tracker (what the product does).
    pub tracker: EstimatorStats,
    /// Exhaustive nearest neighbour in feature space (absent when switched off).
    pub exhaustive: Option<EstimatorStats>,
    /// The database entry nearest to the truth in finger-joint angle space.
    pub oracle: EstimatorStats,
    /// Exhaustive search with the tracker's estimator ([`tracker::Blender`]: the same blend
    /// of the best candidates, the same smoothing, restarted when the winner jumps to a
    /// clearly different answer): what the tracker would answer if its search were exact, so
    /// its difference from `tracker` is the cost of searching only the neighbourhood and the
    /// probe. Absent when exhaustive search is off.
    #[serde(default)]
    pub exhaustive_blended: Option<EstimatorStats>,
    /// RMS (finger joints) of the difference between the tracker's answers and
    /// `exhaustive_blended`'s.
    #[serde(default)]
    pub tracker_vs_exhaustive_blended_rms: Option<f64>,
    /// Fraction of frames where the tracker returned the exhaustive search's entry.
    pub agreement_with_exhaustive: Option<f64>,
    /// RMS (finger joints) of the difference between tracker and exhaustive answers.
    pub tracker_vs_exhaustive_rms: Option<f64>,
    /// Frames on which the tracker re-acquired.
    pub reacquisitions: u64,
    /// Frames on which the tracker detected a loss.
    pub losses_detected: u64,
    /// Fast jumps in the held-out sequences.
    pub jumps: usize,
    /// Fraction of jumps after which the tracker agreed with exhaustive search within 2 frames.
    pub jump_recovery_within_2: Option<f64>,
    /// Mean tracker confidence.
    pub mean_confidence: f64,
    /// Per-frame latency from a grey frame in memory to the 22 angles, one thread.
    pub latency_us: Latency,
    /// Frames timed.
    pub latency_frames: usize,
    /// Per held-out frame, the fastest of its timed passes (the latency pass cycles through
    /// the held-out frames, `latency_frames / frames` times each): the code's own cost with
    /// the machine's preemptions removed. `None` when no frame was timed twice.
    #[serde(default)]
    pub latency_fastest_pass_us: Option<Latency>,
    /// Per-stage latency.
    pub stages_us: StageLatency,
    /// Frames per second at the mean latency.
    pub fps: f64,
    /// The CPU the latencies were measured on, and the SIMD extensions it has
    /// ([`copycat_base::describe_machine`]); empty in reports written before it was kept.
    #[serde(default)]
    pub cpu: String,
    /// The held-out sequence settings.
    pub synthetic: SyntheticConfig,
    /// The tracker settings.
    pub tracker_config: TrackerConfig,
}

/// Per-frame series kept for the plot.
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// True angles per frame.
    pub truth: Vec<[f32; JOINT_COUNT]>,
    /// Tracker answers per frame.
    pub tracker: Vec<[f32; JOINT_COUNT]>,
    /// Exhaustive answers per frame (empty when off).
    pub exhaustive: Vec<[f32; JOINT_COUNT]>,
}

fn postures_of(db: &Database) -> Result<Vec<KeyPosture>, EvalError> {
    db.header()
        .postures
        .iter()
        .map(|(name, angles)| {
            let pose = HandPose::from_slice(angles)
                .map_err(|e| EvalError::Options(format!("database posture {name}: {e}")))?;
            Ok(KeyPosture {
                name: name.clone(),
                pose,
            })
        })
        .collect()
}

fn copy_angles(src: &[f32]) -> [f32; JOINT_COUNT] {
    let mut a = [0f32; JOINT_COUNT];
    a.copy_from_slice(&src[..JOINT_COUNT]);
    a
}

/// Sum of squared differences over the finger joints.
fn finger_sq_diff(a: &[f32; JOINT_COUNT], b: &[f32; JOINT_COUNT]) -> f64 {
    a[..FINGER_JOINTS]
        .iter()
        .zip(&b[..FINGER_JOINTS])
        .map(|(x, y)| ((x - y) as f64).powi(2))
        .sum()
}

/// The entry nearest to `truth` over the finger joints.
fn oracle(db: &Database, truth: &[f32]) -> EntryId {
    let index = db.index();
    let mut best = (f32::INFINITY, 0);
    for e in 0..index.len() as EntryId {
        let p = index.payload(e);
        let d: f32 = p[..FINGER_JOINTS]
            .iter()
            .zip(&truth[..FINGER_JOINTS])
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        if d < best.0 {
            best = (d, e);
        }
    }
    best.1
}

/// Where `cargo xtask fixtures` writes the held-out sequence of
/// [`video_fixture_config`] as a grey (`Cmono`) Y4M video, from the workspace root: the
/// input the live loop's tests replay.
pub const VIDEO_FIXTURE: &str = "fixtures/video/held-out.y4m";

/// The frame rate stated in [`VIDEO_FIXTURE`]'s header.
pub const VIDEO_FIXTURE_FPS: u32 = 30;

/// The held-out sequence behind [`VIDEO_FIXTURE`]: short (20 frames, 1.5 MB), with the
/// evaluation's perturbations, rendered from the fixture database's key postures.
pub fn video_fixture_config() -> SyntheticConfig {
    SyntheticConfig {
        seed: 16,
        frames: 20,
        ..SyntheticConfig::default()
    }
}

/// Most held-out frames an evaluation takes: it keeps them all in memory (≈ 77 KB each at
/// 320×240), so this is ≈ 8 GB.
pub const MAX_FRAMES: usize = 100_000;

/// Renders the held-out frames with their truth.
pub fn held_out_frames(
    db: &Database,
    config: &SyntheticConfig,
) -> Result<(Vec<Frame>, Vec<Truth>), EvalError> {
    let mut source = SyntheticSource::new(config.clone(), postures_of(db)?)?;
    let mut frames = Vec::with_capacity(config.frames.min(MAX_FRAMES));
    let mut truths = Vec::with_capacity(config.frames.min(MAX_FRAMES));
    let mut frame = Frame::default();
    while source.next_into(&mut frame)? {
        frames.push(frame.clone());
        if let Some(t) = source.truth() {
            truths.push(t.clone());
        }
    }
    Ok((frames, truths))
}

/// Runs the evaluation: accuracy of tracker, exhaustive search and oracle on the held-out
/// frames, then single-thread latency. Writes the JSON and the plot when asked (their paths
/// are checked first: an existing directory, a file that can be created there).
pub fn run(opts: &EvalOptions) -> Result<EvalReport, EvalError> {
    // Before the long work: a report that cannot be written is known now, not at the end.
    for path in opts.json.iter().chain(&opts.plot) {
        copycat_base::check_output_path(path, false).map_err(|e| EvalError::Write {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    }
    let db = Database::load(&opts.db)?;
    let (report, series) = evaluate(&db, opts)?;
    if let Some(path) = &opts.json {
        write_json(&report, path)?;
    }
    if let Some(path) = &opts.plot {
        write_plot(&series, opts.plot_frames, path)?;
    }
    Ok(report)
}

/// The evaluation on an already loaded database; returns the report and the per-frame series.
pub fn evaluate(db: &Database, opts: &EvalOptions) -> Result<(EvalReport, Series), EvalError> {
    if !(1..=MAX_FRAMES).contains(&opts.synthetic.frames) {
        return Err(EvalError::Options(format!(
            "frames must lie in 1..={MAX_FRAMES} (every held-out frame is kept in memory), not {}",
            opts.synthetic.frames
        )));
    }
    let (frames, truths) = held_out_frames(db, &opts.synthetic)?;
    let index = db.index();
    let mut estimator = db.estimator(opts.tracker.clone())?;
    let mut scratch = SearchScratch::new();

    let mut acc_t = ErrorAccumulator::new();
    let mut acc_e = ErrorAccumulator::new();
    let mut acc_b = ErrorAccumulator::new();
    let mut blender = Blender::new(opts.tracker.blend, opts.tracker.smoothing)?
        .with_direct_weight(opts.tracker.direct_weight)?
        .with_guide(opts.tracker.guide_rms)?;
    let mut previous_winner: Option<EntryId> = None;
    let mut diff_b_sq = 0f64;
    let mut acc_o = ErrorAccumulator::new();
    let mut series = Series::default();
    let mut agree = 0usize;
    let mut diff_sq = 0f64;
    let mut losses = 0u64;
    let mut reacq = 0u64;
    let mut conf_sum = 0f64;
    let mut agree_flags = Vec::with_capacity(frames.len());
    for (frame, truth) in frames.iter().zip(&truths) {
        let r = estimator.estimate(frame.view()?)?;
        let est = r.search;
        let t_ang = r.angles;
        acc_t.push(&t_ang, &truth.angles);
        reacq += est.reacquired as u64;
        losses += est.loss_detected as u64;
        conf_sum += est.confidence as f64;
        if opts.exhaustive {
            // The same query and direct estimate the tracker had, searched exactly.
            let hits =
                index.search_exhaustive(estimator.query(), opts.tracker.blend, &mut scratch)?;
            let e = hits
                .first()
                .map(|h| h.entry)
                .ok_or(tracker::TrackerError::Empty)?;
            let e_ang = copy_angles(index.payload(e));
            acc_e.push(&e_ang, &truth.angles);
            // The tracker restarts its smoothing on a re-acquisition (its winner jumping to
            // a clearly different answer); the exact search's winner jumping does the same.
            let restart = previous_winner.is_none_or(|p| {
                payload_far(
                    index.payload(p),
                    index.payload(e),
                    opts.tracker.different_payload_rms,
                )
            });
            previous_winner = Some(e);
            blender.update(index, hits, restart, estimator.direct());
            let b_ang = copy_angles(blender.output());
            acc_b.push(&b_ang, &truth.angles);
            diff_b_sq += finger_sq_diff(&t_ang, &b_ang);
            let same = e == est.entry;
            agree += same as usize;
            agree_flags.push(same);
            diff_sq += finger_sq_diff(&t_ang, &e_ang);
            series.exhaustive.push(e_ang);
        }
        let o = oracle(db, &truth.angles);
        acc_o.push(index.payload(o), &truth.angles);
        series.truth.push(truth.angles);
        series.tracker.push(t_ang);
    }
    let n = frames.len();
    let jumps: Vec<usize> = truths
        .iter()
        .enumerate()
        .filter(|(_, t)| t.jump)
        .map(|(i, _)| i)
        .collect();
    let jump_recovery = (opts.exhaustive && !jumps.is_empty()).then(|| {
        let ok = jumps
            .iter()
            .filter(|&&j| (j..(j + 3).min(n)).any(|k| agree_flags[k]))
            .count();
        ok as f64 / jumps.len() as f64
    });

    // Latency: one thread, frames in memory, a fresh estimator, warm-up first.
    let mut estimator = db.estimator(opts.tracker.clone())?;
    let total = opts.warmup_frames + opts.latency_frames;
    let mut lat = Vec::with_capacity(opts.latency_frames);
    let mut lat_f = Vec::with_capacity(opts.latency_frames);
    let mut lat_s = Vec::with_capacity(opts.latency_frames);
    let mut fastest = vec![f64::INFINITY; n];
    for i in 0..total {
        let frame = &frames[i % n];
        let r = estimator.estimate(frame.view()?)?;
        std::hint::black_box(&r.angles);
        if i >= opts.warmup_frames {
            let t = r.times.total_us();
            fastest[i % n] = fastest[i % n].min(t);
            lat.push(t);
            lat_f.push(r.times.features_us());
            lat_s.push(r.times.search_us());
        }
    }
    let latency_fastest_pass_us = (opts.latency_frames >= 2 * n)
        .then(|| Summary::of(fastest.into_iter().filter(|t| t.is_finite())));
    let latency_us = Summary::of(lat);
    let fps = if latency_us.mean > 0.0 {
        1e6 / latency_us.mean
    } else {
        0.0
    };
    let report = EvalReport {
        frames: n,
        db_entries: db.len(),
        db_path: opts.db.display().to_string(),
        tracker: acc_t.stats(),
        exhaustive: opts.exhaustive.then(|| acc_e.stats()),
        oracle: acc_o.stats(),
        exhaustive_blended: opts.exhaustive.then(|| acc_b.stats()),
        tracker_vs_exhaustive_blended_rms: opts
            .exhaustive
            .then(|| (diff_b_sq / (n * FINGER_JOINTS) as f64).sqrt()),
        agreement_with_exhaustive: opts.exhaustive.then(|| agree as f64 / n as f64),
        tracker_vs_exhaustive_rms: opts
            .exhaustive
            .then(|| (diff_sq / (n * FINGER_JOINTS) as f64).sqrt()),
        reacquisitions: reacq,
        losses_detected: losses,
        jumps: jumps.len(),
        jump_recovery_within_2: jump_recovery,
        mean_confidence: conf_sum / n as f64,
        latency_us,
        latency_frames: opts.latency_frames,
        latency_fastest_pass_us,
        stages_us: StageLatency {
            features: Summary::of(lat_f),
            search: Summary::of(lat_s),
        },
        fps,
        cpu: copycat_base::describe_machine(),
        synthetic: opts.synthetic.clone(),
        tracker_config: opts.tracker.clone(),
    };
    Ok((report, series))
}

/// Writes the report as pretty JSON, atomically.
pub fn write_json(report: &EvalReport, path: &Path) -> Result<(), EvalError> {
    let fail = |message: String| EvalError::Write {
        path: path.to_path_buf(),
        message,
    };
    let text = serde_json::to_string_pretty(report).map_err(|e| fail(e.to_string()))?;
    copycat_base::write_atomic(path, (text + "\n").as_bytes()).map_err(|e| fail(e.to_string()))
}

/// One plot panel's joint and its truth, tracker and exhaustive series.
type PanelData = (usize, Vec<f32>, Vec<f32>, Vec<f32>);

/// Writes the Fig. 9 style plot (thumb IP, middle–ring abduction, middle PIP).
pub fn write_plot(series: &Series, frames: usize, path: &Path) -> Result<(), EvalError> {
    let n = frames.min(series.truth.len());
    let col = |v: &[[f32; JOINT_COUNT]], j: usize| -> Vec<f32> {
        v.iter().take(n).map(|a| a[j]).collect()
    };
    let data: Vec<PanelData> = PLOT_JOINTS
        .iter()
        .map(|&j| {
            (
                j,
                col(&series.truth, j),
                col(&series.tracker, j),
                col(&series.exhaustive, j),
            )
        })
        .collect();
    let panels: Vec<plot::Panel<'_>> = data
        .iter()
        .map(|(j, t, k, e)| plot::Panel {
            name: hand_model::JOINT_NAMES[*j],
            joint: *j,
            truth: t,
            tracker: k,
            exhaustive: e,
        })
        .collect();
    plot::write_png(&panels, 1000, path).map_err(|e| EvalError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// A human-readable summary of the report.
pub fn format_report(r: &EvalReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} held-out frames, database of {} entries ({})",
        r.frames, r.db_entries, r.db_path
    );
    let _ = writeln!(
        s,
        "{:<11} {:>7} {:>7} {:>7} {:>7} {:>7} {:>9}",
        "estimator", "mean", "std", "mae", "rms", "p95", "wrist mae"
    );
    let mut row = |name: &str, e: &EstimatorStats| {
        let f = &e.finger;
        let _ = writeln!(
            s,
            "{:<11} {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>9.2}",
            name, f.mean, f.std, f.mae, f.rms, f.p95, e.wrist.mae
        );
    };
    row("tracker", &r.tracker);
    if let Some(e) = &r.exhaustive {
        row("exhaustive", e);
    }
    if let Some(e) = &r.exhaustive_blended {
        row("exh. blend", e);
    }
    row("oracle", &r.oracle);
    if let (Some(a), Some(d)) = (r.agreement_with_exhaustive, r.tracker_vs_exhaustive_rms) {
        let _ = writeln!(
            s,
            "tracker = exhaustive on {:.1} % of frames; tracker vs exhaustive RMS {:.2}°",
            100.0 * a,
            d
        );
    }
    if let Some(d) = r.tracker_vs_exhaustive_blended_rms {
        let _ = writeln!(
            s,
            "tracker vs exhaustive search with the tracker's blend and smoothing: RMS {d:.2}°"
        );
    }
    let _ = writeln!(
        s,
        "re-acquisitions {}, losses detected {}, jumps {}{}",
        r.reacquisitions,
        r.losses_detected,
        r.jumps,
        r.jump_recovery_within_2
            .map(|x| format!(" (recovered within 2 frames: {:.0} %)", 100.0 * x))
            .unwrap_or_default()
    );
    let l = &r.latency_us;
    let _ = writeln!(
        s,
        "latency over {} frames: p50 {:.1} µs, p99 {:.1} µs (p99/p50 {:.2}), max {:.1} µs, {:.0} fps",
        r.latency_frames,
        l.p50,
        l.p99,
        l.tail_ratio(),
        l.max,
        r.fps
    );
    if let Some(b) = &r.latency_fastest_pass_us {
        let _ = writeln!(
            s,
            "fastest pass per held-out frame ({} passes each): p50 {:.1} µs, p99 {:.1} µs (p99/p50 {:.2}), max {:.1} µs",
            r.latency_frames / r.frames.max(1),
            b.p50,
            b.p99,
            b.tail_ratio(),
            b.max
        );
    }
    let _ = writeln!(
        s,
        "stages p50: features {:.1} µs, search {:.1} µs",
        r.stages_us.features.p50, r.stages_us.search.p50
    );
    if !r.cpu.is_empty() {
        let _ = writeln!(s, "timed on: {}", r.cpu);
    }
    s
}
