//! `cargo xtask train`: builds the hand database file.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use hand_db::{BuildConfig, BuildReport, Sampling};

use crate::workspace_root;

/// `--survey-side` of `train` and `learn`: sets the mask stage's survey side, if the
/// pipeline has that stage, and checks it now rather than after hours of work.
pub fn set_survey_side(
    pipeline: &mut hlac::PipelineConfig,
    side: Option<usize>,
) -> anyhow::Result<()> {
    if let (Some(side), Some(seg)) = (side, pipeline.segment.as_mut()) {
        seg.mask.survey_side = side;
        seg.mask
            .validate()
            .with_context(|| format!("--survey-side {side}"))?;
    }
    Ok(())
}

/// Options of `cargo xtask train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Number of database entries.
    #[arg(long, default_value_t = 15_000)]
    pub entries: usize,
    /// Build seed (the same seed gives a byte-identical file).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output file.
    #[arg(long, default_value = "target/copycat-db.bin")]
    pub out: PathBuf,
    /// Key-posture file (default: the workspace's fixtures/postures.toml).
    #[arg(long)]
    pub postures: Option<PathBuf>,
    /// Number of individuals (hand shapes).
    #[arg(long, default_value_t = Sampling::default().individuals)]
    pub individuals: usize,
    /// Largest number of key postures blended into one entry (2 = the paper, 3 = triangles).
    #[arg(long, default_value_t = Sampling::default().max_blend)]
    pub max_blend: usize,
    /// Per-joint jitter in degrees added to each entry.
    #[arg(long, default_value_t = Sampling::default().jitter_deg)]
    pub jitter: f32,
    /// Fraction of entries rendered with a camera-like look (0 = the paper's plain CG).
    #[arg(long, default_value_t = Sampling::default().varied_look)]
    pub varied_look: f32,
    /// Varied-look entries also get the look's shift, scale and in-plane rotation.
    #[arg(long)]
    pub varied_geometry: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Most entries the index's SOM self-organises together; beyond, the SOM of a sample (at
    /// most this, at most 1 entry in 20) is built, the other entries are assigned to its
    /// classes and the index is re-organised.
    #[arg(long, default_value_t = hand_db::DEFAULT_INDEX_SAMPLE)]
    pub sample: usize,
    /// Entries per parallel chunk.
    #[arg(long, default_value_t = 4096)]
    pub chunk: usize,
    /// Contours with internal edges (fingers over the palm, from the shading) beside the
    /// silhouette, through hlac's public config (the database's default is the silhouette
    /// only: hand_db::default_pipeline).
    #[arg(long)]
    pub internal_edges: bool,
    /// The HLAC counts alone, without the silhouette thumbnail (coverage and shading on
    /// 16×16 blocks) that the database appends by default.
    #[arg(long)]
    pub no_thumbnail: bool,
    /// No angle regressor in the file (the tracker then answers from its nearest
    /// neighbours alone).
    #[arg(long)]
    pub no_regressor: bool,
    /// The angle regressor's random units.
    #[arg(long, default_value_t = estimator::RegressorConfig::default().hidden)]
    pub regressor_hidden: usize,
    /// Inputs each of the regressor's units sums.
    #[arg(long, default_value_t = estimator::RegressorConfig::default().fan_in)]
    pub regressor_fan_in: usize,
    /// The regressor's ridge strength, relative to its units' mean variance.
    #[arg(long, default_value_t = estimator::RegressorConfig::default().ridge)]
    pub regressor_ridge: f64,
    /// Entries the regressor is fitted on (the first ones).
    #[arg(long, default_value_t = estimator::RegressorConfig::default().fit_rows)]
    pub regressor_rows: usize,
    /// No position correction (the paper's fixed placement).
    #[arg(long)]
    pub no_localise: bool,
    /// Place frames by the localiser (the bounding box of the object against the
    /// background) instead of the object mask and the palm.
    #[arg(long)]
    pub localised: bool,
    /// The mask stage's survey side (hlac::MaskConfig::survey_side).
    #[arg(long)]
    pub survey_side: Option<usize>,
    /// The network to embed (default: the built-in one, fixtures/net/hand.net, made by
    /// `cargo xtask learn`).
    #[arg(long)]
    pub net: Option<PathBuf>,
    /// Build without the network.
    #[arg(long, conflicts_with = "net")]
    pub no_net: bool,
    /// Fraction of entries rendered as small colour photographs (hand_db::Sampling::photo_look).
    #[arg(long, default_value_t = Sampling::default().photo_look)]
    pub photo_look: f32,
    /// Position correction without undoing the in-plane rotation.
    #[arg(long)]
    pub no_derotate: bool,
    /// Coordinates the features are reduced to before indexing (principal components,
    /// one byte each); 0 indexes the features as they are (2,112 values: the 1,600 HLAC
    /// counts and the thumbnail's 512; the paper's 1,600 with `--no-thumbnail`).
    #[arg(long, default_value_t = hand_db::DEFAULT_REDUCE)]
    pub reduce: usize,
    /// Reduce by principal components only (no regressed joint angles among the
    /// coordinates).
    #[arg(long)]
    pub unsupervised: bool,
    /// Classes kept per upper layer by the coarse-to-fine search (stored in the index;
    /// default hand_db::DEFAULT_BEAM).
    #[arg(long)]
    pub beam: Option<usize>,
    /// Bottom classes the coarse-to-fine search scans with their neighbours (default
    /// hand_db::DEFAULT_BOTTOM_BEAM).
    #[arg(long)]
    pub bottom_beam: Option<usize>,
    /// Fan-outs of the index's upper layers, top first, comma-separated (the paper: 5,10);
    /// default: hand_db::layer_fanouts_for the number of entries.
    #[arg(long, value_delimiter = ',')]
    pub layers: Option<Vec<usize>>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The build configuration the options describe.
pub fn config(args: &TrainArgs) -> anyhow::Result<BuildConfig> {
    let postures_path = args
        .postures
        .clone()
        .unwrap_or_else(|| workspace_root().join("fixtures/postures.toml"));
    let postures = hand_model::load_postures(&postures_path)
        .with_context(|| format!("loading key postures from {}", postures_path.display()))?;
    let mut cfg = BuildConfig::new(postures);
    cfg.entries = args.entries;
    cfg.seed = args.seed;
    cfg.sampling.individuals = args.individuals;
    cfg.sampling.max_blend = args.max_blend;
    cfg.sampling.jitter_deg = args.jitter;
    cfg.sampling.varied_look = args.varied_look;
    cfg.sampling.varied_geometry = args.varied_geometry;
    cfg.chunk = args.chunk;
    cfg.sample = args.sample;
    cfg.reduce = args.reduce;
    cfg.supervised = !args.unsupervised;
    let mut index = cfg.index.to_builder();
    if let Some(b) = args.beam {
        index = index.beam(b);
    }
    if let Some(b) = args.bottom_beam {
        index = index.bottom_beam(b);
    }
    if let Some(l) = &args.layers {
        index = index.layer_fanouts(l.clone());
        cfg.scale_layers = false;
    }
    cfg.index = index.check()?;
    if args.internal_edges {
        if let Some(c) = cfg.pipeline.contour.as_mut() {
            c.internal_edges = true;
        }
    }
    cfg.regressor = (!args.no_regressor).then_some(estimator::RegressorConfig {
        hidden: args.regressor_hidden,
        fan_in: args.regressor_fan_in,
        ridge: args.regressor_ridge,
        fit_rows: args.regressor_rows,
    });
    if args.no_thumbnail {
        cfg.pipeline.thumbnail = None;
    }
    if args.no_derotate {
        if let Some(l) = cfg.pipeline.localise.as_mut() {
            l.derotate = false;
        }
    }
    if args.no_localise {
        cfg.pipeline.localise = None;
        cfg.pipeline.segment = None;
    }
    if args.localised {
        cfg.pipeline.segment = None;
        cfg.pipeline.localise = Some(hlac::LocaliseConfig::default());
    }
    set_survey_side(&mut cfg.pipeline, args.survey_side)?;
    cfg.sampling.photo_look = args.photo_look;
    if !args.no_net {
        let net = match &args.net {
            Some(path) => hand_db::NetFile::load(path)
                .with_context(|| format!("loading the network {}", path.display()))?,
            None => hand_db::default_net()?,
        };
        if !net.fits(&cfg.pipeline) {
            anyhow::bail!(
                "the network{} was trained on another pipeline than this build's: train one \
                 for it (`cargo xtask learn --out FILE`, with this build's --survey-side if \
                 any, then --net FILE) or build with --no-net",
                args.net
                    .as_ref()
                    .map(|p| format!(" {}", p.display()))
                    .unwrap_or_default()
            );
        }
        cfg.net = Some(net);
    }
    cfg.progress = !args.quiet;
    Ok(cfg)
}

/// Builds and writes the database; returns the build report.
pub fn build_to(
    cfg: &BuildConfig,
    out: &Path,
    threads: Option<usize>,
) -> anyhow::Result<BuildReport> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        pool = pool.num_threads(t);
    }
    let pool = pool.build().context("starting the worker threads")?;
    let (db, report) = pool.install(|| hand_db::build(cfg))?;
    db.save(out)?;
    Ok(report)
}

/// Prints a build report.
pub fn print_report(report: &BuildReport, out: &Path, write_secs: f64) {
    let s = &report.stages;
    let size = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    println!(
        "built {} entries with {} threads in {:.1} s (+ {:.1} s writing) -> {} ({:.1} MB)",
        report.entries,
        report.threads,
        report.wall.as_secs_f64(),
        write_secs,
        out.display(),
        size as f64 / 1e6
    );
    println!(
        "  render+features: {:.1} s wall (CPU: poses {:.1} s, render {:.1} s, features {:.1} s; projection fit {:.1} s)",
        s.parallel_wall.as_secs_f64(),
        s.poses.as_secs_f64(),
        s.render.as_secs_f64(),
        s.features.as_secs_f64(),
        s.projection_fit.as_secs_f64()
    );
    let x = &s.index_stages;
    println!(
        "  index: {:.1} s (SOM of {} entries {:.1} s, {} cells; assign {:.1} s; bottom classes {:.1} s; upper layers {:.1} s; neighbours {:.1} s; storage {:.1} s)",
        s.index.as_secs_f64(),
        x.sample,
        x.sample_build.as_secs_f64(),
        x.cells,
        x.assign.as_secs_f64(),
        x.bottom.as_secs_f64(),
        x.upper.as_secs_f64(),
        x.neighbours.as_secs_f64(),
        x.assemble.as_secs_f64()
    );
    if !s.regressor_fit.is_zero() {
        println!(
            "  angle regressor fit: {:.1} s",
            s.regressor_fit.as_secs_f64()
        );
    }
    match hand_db::peak_rss_kib() {
        Some(k) => println!("  peak memory (VmHWM): {:.1} MiB", k as f64 / 1024.0),
        None => println!("  peak memory: not available (no /proc/self/status)"),
    }
}

/// `cargo xtask train`.
pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
    // Before the build: a path that cannot be written fails now, not after it.
    copycat_base::check_output_path(&args.out, false)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    let cfg = config(args)?;
    let t = Instant::now();
    let report = build_to(&cfg, &args.out, args.threads)?;
    let write = t.elapsed().as_secs_f64() - report.wall.as_secs_f64();
    print_report(&report, &args.out, write.max(0.0));
    Ok(())
}

/// The small database the tests use: `fixtures/db/small.ccdb` (kept under ~2 MB).
pub const FIXTURE_DB: &str = "fixtures/db/small.ccdb";
/// Entries of the fixture database.
pub const FIXTURE_ENTRIES: usize = 200;

/// Regenerates the fixture database deterministically (fixed seed, all defaults otherwise).
pub fn write_fixture_db() -> anyhow::Result<()> {
    let root = workspace_root();
    let postures = hand_model::load_postures(&root.join("fixtures/postures.toml"))?;
    let mut cfg = BuildConfig::new(postures);
    cfg.entries = FIXTURE_ENTRIES;
    cfg.seed = 1;
    cfg.sampling.individuals = 4;
    let out = root.join(FIXTURE_DB);
    let report = build_to(&cfg, &out, None)?;
    let size = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
    println!(
        "wrote the fixture database ({} entries, {:.2} MB) to {} in {:.1} s",
        report.entries,
        size as f64 / 1e6,
        out.display(),
        report.wall.as_secs_f64()
    );
    Ok(())
}
