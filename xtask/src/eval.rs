//! `cargo xtask eval`: the accuracy and speed evaluation (a thin wrapper over copycat-eval).

use std::path::PathBuf;

use copycat_eval::EvalOptions;

/// Options of `cargo xtask eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// The database file (`cargo xtask train` writes target/copycat-db.bin).
    #[arg(long, default_value = "target/copycat-db.bin")]
    pub db: PathBuf,
    /// Held-out frames evaluated for accuracy.
    #[arg(long, default_value_t = EvalOptions::default().synthetic.frames)]
    pub frames: usize,
    /// Seed of the held-out sequences.
    #[arg(long, default_value_t = EvalOptions::default().synthetic.seed)]
    pub seed: u64,
    /// Write the JSON report here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the angle-over-time plot (PNG) here.
    #[arg(long, default_value = "target/eval-plot.png")]
    pub plot: PathBuf,
    /// Frames timed in the latency pass.
    #[arg(long, default_value_t = EvalOptions::default().latency_frames)]
    pub latency_frames: usize,
    /// Frames per held-out sequence (one unseen individual each).
    #[arg(long, default_value_t = EvalOptions::default().synthetic.sequence_len)]
    pub sequence_len: usize,
    /// Per-joint offset range of the held-out targets, degrees.
    #[arg(long, default_value_t = EvalOptions::default().synthetic.joint_offset_deg)]
    pub joint_offset: f32,
    /// Largest shift of the hand, pixels.
    #[arg(long, default_value_t = EvalOptions::default().synthetic.max_shift_px)]
    pub max_shift: f32,
    /// Largest relative scale change.
    #[arg(long, default_value_t = EvalOptions::default().synthetic.max_scale_change)]
    pub max_scale: f32,
    /// Largest in-plane rotation, degrees.
    #[arg(long, default_value_t = EvalOptions::default().synthetic.max_rotation_deg)]
    pub max_rotation: f32,
    /// Tracker output: distance-weighted mean of the best this many candidates (1 = nearest).
    #[arg(long, default_value_t = EvalOptions::default().tracker.blend)]
    pub blend: usize,
    /// Weight of the database's angle regressor in the tracker's answer (0 = the nearest
    /// neighbours alone).
    #[arg(long, default_value_t = EvalOptions::default().tracker.direct_weight)]
    pub direct_weight: f32,
    /// Weight of the newest frame in the tracker's smoothing (1 = none).
    #[arg(long, default_value_t = EvalOptions::default().tracker.smoothing)]
    pub smoothing: f32,
    /// Render held-out frames with the database's plain look (no camera-like perturbation).
    #[arg(long)]
    pub plain: bool,
    /// Skip exhaustive search (for very large databases).
    #[arg(long)]
    pub no_exhaustive: bool,
}

/// `cargo xtask eval`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let mut opts = EvalOptions {
        db: args.db.clone(),
        json: args.json.clone(),
        plot: Some(args.plot.clone()),
        latency_frames: args.latency_frames,
        exhaustive: !args.no_exhaustive,
        ..EvalOptions::default()
    };
    opts.synthetic.frames = args.frames;
    opts.synthetic.seed = args.seed;
    opts.synthetic.sequence_len = args.sequence_len;
    opts.synthetic.joint_offset_deg = args.joint_offset;
    opts.synthetic.perturb_appearance = !args.plain;
    opts.synthetic.max_shift_px = args.max_shift;
    opts.synthetic.max_scale_change = args.max_scale;
    opts.synthetic.max_rotation_deg = args.max_rotation;
    opts.tracker.blend = args.blend;
    opts.tracker.direct_weight = args.direct_weight;
    opts.tracker.smoothing = args.smoothing;
    let report = copycat_eval::run(&opts)?;
    print!("{}", copycat_eval::format_report(&report));
    println!("plot: {}", args.plot.display());
    if let Some(j) = &args.json {
        println!("json: {}", j.display());
    }
    Ok(())
}
