//! Command-line interface: every option has a documented default, so each command runs on
//! built-in defaults.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};

/// Where the default database lives (built on first use by `copycat demo`).
pub const DEFAULT_DB: &str = "target/copycat-db.bin";
/// The default robot hand: 22 MIT-mode joints, one per human angle.
pub const DEFAULT_ROBOT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../fixtures/robot-hands/mit-22.toml"
);

/// A robot hand that copies a human hand seen by one camera.
#[derive(Parser, Debug)]
#[command(name = "copycat", version, about, arg_required_else_help = true)]
pub struct Cli {
    /// Log debug messages to stderr (or set RUST_LOG).
    #[arg(long, short, global = true)]
    pub verbose: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Synthetic camera → tracker → simulated robot hand over a simulated CAN bus.
    Demo(DemoArgs),
    /// Accuracy and speed on held-out sequences: tracker, exhaustive search and oracle.
    Eval(EvalArgs),
    /// Estimate the 22 angles of hand photographs (PNG, JPEG, PGM), one CSV row (or JSON
    /// line) per image.
    Estimate(EstimateArgs),
    /// Score photographs of sign-language digits (folders 0..9) by their four-finger pattern.
    SignDigits(SignDigitsArgs),
    /// The live loop: a camera, video, Y4M pipe or image directory drives a robot hand on a
    /// CAN bus, a simulated one, or a candump log.
    Run(RunArgs),
    /// List the V4L2 cameras and the formats, sizes and frame rates they offer.
    Cameras,
    /// Build or inspect a database file.
    #[command(subcommand)]
    Db(DbCommand),
}

/// Database location shared by the commands that need one.
#[derive(Args, Debug, Clone)]
pub struct DbArg {
    /// The database file; `copycat demo` builds the default one there if it is missing.
    #[arg(long, default_value = DEFAULT_DB)]
    pub db: PathBuf,
}

/// Options of `copycat demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    #[command(flatten)]
    pub db: DbArg,
    /// Frames of the held-out synthetic sequence.
    #[arg(long, default_value_t = 600)]
    pub frames: usize,
    /// Seed of the held-out sequence (individuals, poses, appearance).
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Robot-hand description (TOML).
    #[arg(long, default_value = DEFAULT_ROBOT)]
    pub robot: PathBuf,
    /// Write the CAN traffic as a candump -L log here.
    #[arg(long, default_value = "target/copycat-demo.log")]
    pub log: PathBuf,
    /// Create the directories of `--log` and of a database to be built if they are missing.
    #[arg(long)]
    pub create_dirs: bool,
    /// Entries of the database built when `--db` is missing.
    #[arg(long, default_value_t = 15_000)]
    pub entries: usize,
    /// Print a line every this many frames.
    #[arg(long, default_value_t = 50)]
    pub every: usize,
}

/// Options of `copycat eval` (the same evaluation as `cargo xtask eval`).
#[derive(Args, Debug)]
pub struct EvalArgs {
    #[command(flatten)]
    pub db: DbArg,
    /// Held-out frames evaluated for accuracy.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Seed of the held-out sequences.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Write the JSON report here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the Fig. 9 style plot (PNG) here.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Skip exhaustive search (for very large databases).
    #[arg(long)]
    pub no_exhaustive: bool,
    /// The tracker's coarse-to-fine probe every this many frames (0: only on a detected
    /// loss); the default is the tracker's.
    #[arg(long, value_name = "N")]
    pub probe_every: Option<usize>,
    /// Most probe classes outside the neighbourhood read per frame (0: no bound); the
    /// default is the tracker's.
    #[arg(long, value_name = "N")]
    pub probe_budget: Option<usize>,
    /// Also probe a frame whose neighbourhood match is worse than this multiple of the
    /// typical one (0: never); the default is the tracker's.
    #[arg(long, value_name = "RATIO")]
    pub probe_suspect: Option<f32>,
    /// How far (RMS, degrees) a candidate's angles may lie from the direct estimate before
    /// the blend drops it (the tracker's `guide_rms`; 0: off); the default is the
    /// tracker's.
    #[arg(long, value_name = "DEGREES")]
    pub guide: Option<f32>,
}

/// How `copycat estimate` writes its rows.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EstimateFormat {
    /// CSV (RFC 4180 quoting), a header row first.
    #[default]
    Csv,
    /// JSON Lines: one object per image, one per line.
    Json,
}

/// Options of `copycat estimate`.
#[derive(Args, Debug)]
pub struct EstimateArgs {
    #[command(flatten)]
    pub db: DbArg,
    /// Mirror the images first (a left hand against a right-hand database).
    #[arg(long)]
    pub mirror: bool,
    /// Output: `csv` (a header, then one row per image) or `json` (JSON Lines: one object
    /// per image and line). A bad image gets a row with its `error` filled in.
    #[arg(long, value_enum, default_value_t = EstimateFormat::Csv)]
    pub format: EstimateFormat,
    /// Write one diagnostic PNG strip per image into this directory (it must exist): the
    /// input, the hand mask, the working image and contour, the matched entry re-rendered.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// The axial scales a photo is read at (comma-separated; the nearest match's is kept:
    /// `Estimator::set_axial_scales`); `1` reads it as measured. Default: the estimator's.
    #[arg(long, value_delimiter = ',', value_name = "SCALES")]
    pub axial_scales: Option<Vec<f32>>,
    /// Image files, or directories searched recursively (in path order); `-` reads one
    /// image from standard input.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
}

/// Options of `copycat sign-digits`.
#[derive(Args, Debug)]
pub struct SignDigitsArgs {
    #[command(flatten)]
    pub db: DbArg,
    /// Write the estimates as CSV here (the columns of `copycat estimate`).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write one diagnostic PNG strip per photo into this directory (it must exist).
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// Write a contact sheet (PNG) of 20 strips: two photos of each digit, one from each
    /// half of its folder (its 4th and its 16th photo in name order).
    #[arg(long)]
    pub sheet: Option<PathBuf>,
    /// Instead of photos, score this many synthetic photos of each digit (renders of the
    /// digits' key postures on unseen individuals in photo-like looks: a stand-in that may
    /// be tuned on, unlike the real photos).
    #[arg(long, conflicts_with = "dir")]
    pub synthetic: Option<usize>,
    /// The seed of the synthetic photos.
    #[arg(long, default_value_t = 1)]
    pub synthetic_seed: u64,
    /// The direct estimate's weight in the answer (the tracker's `direct_weight`; default
    /// the tracker's).
    #[arg(long)]
    pub direct_weight: Option<f32>,
    /// How far (RMS, degrees) a candidate's angles may lie from the direct estimate before
    /// the blend drops it (the tracker's `guide_rms`; 0: off; default the tracker's).
    #[arg(long, value_name = "DEGREES")]
    pub guide: Option<f32>,
    /// The axial scales a photo is read at (comma-separated; the nearest match's is kept:
    /// `Estimator::set_axial_scales`); `1` reads it as measured. Default: the estimator's.
    #[arg(long, value_delimiter = ',', value_name = "SCALES")]
    pub axial_scales: Option<Vec<f32>>,
    /// The photos: folders 0..9 (the digit) of images, or images named `digitN-...`.
    #[arg(required_unless_present = "synthetic")]
    pub dir: Option<PathBuf>,
}

/// Options of `copycat run`. Every option may also come from the `--config` file; the
/// command line wins.
#[derive(Args, Debug, Default)]
pub struct RunArgs {
    /// A TOML configuration file (sections camera, bus, robot, database, filter, run; see
    /// the README); options given here override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The database file [default: target/copycat-db.bin].
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// The axial scales the first frame of a hand is read at (comma-separated; the nearest
    /// match's is kept while it is tracked); `1` reads every frame as measured. Default: the
    /// estimator's.
    #[arg(long, value_delimiter = ',', value_name = "SCALES")]
    pub axial_scales: Option<Vec<f32>>,
    /// The frames: a V4L2 device (/dev/video0), a video file (through ffmpeg), a Y4M file,
    /// raw frames (.raw, .yuv; with --size and --pixel-format), an image file or a directory
    /// of images (searched recursively, in path order), or `-` for a Y4M stream on standard
    /// input [default: /dev/video0].
    #[arg(long)]
    pub camera: Option<String>,
    /// How to read --camera instead of guessing from its name: auto, v4l, images, y4m, raw,
    /// video.
    #[arg(long)]
    pub camera_kind: Option<String>,
    /// Frame size WIDTHxHEIGHT: asked of a camera; required for raw frames.
    #[arg(long)]
    pub size: Option<String>,
    /// Frames a second: asked of a camera; the replay rate of images and raw frames with
    /// --realtime (Y4M and video files carry their own).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Pixel format: a camera's (yuyv, mjpeg, grey) or raw frames' (grey, rgb24, yuyv,
    /// i420).
    #[arg(long)]
    pub pixel_format: Option<String>,
    /// Mirror every frame (a left hand against a right-hand database).
    #[arg(long)]
    pub mirror: bool,
    /// The bus: `socketcan:IFACE` (a real CAN interface, feature `socketcan`), `sim` (simulated
    /// motors), or `log:FILE` (simulated motors, every frame written to FILE as a candump -L
    /// log) [default: socketcan on the robot file's interface].
    #[arg(long)]
    pub bus: Option<String>,
    /// Robot-hand description (TOML) [default: fixtures/robot-hands/mit-22.toml].
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Also log the CAN traffic (candump -L) here, whatever the bus.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Stop after this many frames (default: the end of the stream, or Ctrl-C).
    #[arg(long)]
    pub frames: Option<u64>,
    /// Pace the frames at the source's frame rate (the Y4M or video header, or --fps), and
    /// run the robot's control loop on the wall clock. Cameras and real CAN buses are always
    /// real time; files on the simulated bus otherwise go as fast as they can, the robot on
    /// a simulated clock.
    #[arg(long)]
    pub realtime: bool,
    /// Save every frame's angles, with timestamps: CSV (.csv) or JSON Lines (.jsonl, .json).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// The record's format, whatever its extension: csv or jsonl.
    #[arg(long)]
    pub record_format: Option<String>,
    /// Save annotated frames (the estimate re-rendered over the input): a Y4M file
    /// (.y4m), or else a directory of PNGs (created if missing; its parent must exist).
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// No live status line on stderr.
    #[arg(long)]
    pub quiet: bool,
}

/// `copycat db ...`.
#[derive(Subcommand, Debug)]
pub enum DbCommand {
    /// Build a database (the same builder as `cargo xtask train`).
    Build {
        /// Entries.
        #[arg(long, default_value_t = 15_000)]
        entries: usize,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output file (its directory must exist unless `--create-dirs`).
        #[arg(long, default_value = DEFAULT_DB)]
        out: PathBuf,
        /// Create the output file's directory if it is missing.
        #[arg(long)]
        create_dirs: bool,
        /// Key postures (TOML); default: the built-in fixtures/postures.toml.
        #[arg(long)]
        postures: Option<PathBuf>,
    },
    /// Print a database's header and class statistics.
    Info {
        /// The database file.
        #[arg(default_value = DEFAULT_DB)]
        path: PathBuf,
    },
}

/// `copycat eval`: the evaluation library's defaults, with the given overrides.
pub fn eval(args: &EvalArgs) -> Result<()> {
    let mut opts = copycat_eval::EvalOptions {
        db: args.db.db.clone(),
        ..Default::default()
    };
    if let Some(f) = args.frames {
        opts.synthetic.frames = f;
    }
    if let Some(s) = args.seed {
        opts.synthetic.seed = s;
    }
    opts.json = args.json.clone();
    opts.plot = args.plot.clone();
    opts.exhaustive = !args.no_exhaustive;
    if let Some(n) = args.probe_every {
        opts.tracker.probe_every = n;
    }
    if let Some(n) = args.probe_budget {
        opts.tracker.probe_budget = n;
    }
    if let Some(r) = args.probe_suspect {
        opts.tracker.probe_suspect = r;
    }
    if let Some(g) = args.guide {
        opts.tracker.guide_rms = g;
    }
    if !opts.db.exists() {
        anyhow::bail!(
            "no database at {}: build one with `copycat db build --out {}` or `cargo xtask train`",
            opts.db.display(),
            opts.db.display()
        );
    }
    let report = copycat_eval::run(&opts).context("evaluation failed")?;
    crate::outln!("{}", copycat_eval::format_report(&report))?;
    Ok(())
}
