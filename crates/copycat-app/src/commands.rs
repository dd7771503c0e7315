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
    /// Estimate the 22 angles of hand photographs (PNG, JPEG, PGM), one CSV row per image.
    Estimate(EstimateArgs),
    /// Score photographs of sign-language digits (folders 0..9) by their four-finger pattern.
    SignDigits(SignDigitsArgs),
    /// Live: a V4L2 camera drives a robot hand on a SocketCAN bus.
    Run(RunArgs),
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
}

/// Options of `copycat estimate`.
#[derive(Args, Debug)]
pub struct EstimateArgs {
    #[command(flatten)]
    pub db: DbArg,
    /// Mirror the images first (a left hand against a right-hand database).
    #[arg(long)]
    pub mirror: bool,
    /// Write one diagnostic PNG strip per image into this directory (it must exist): the
    /// input, the hand mask, the working image and contour, the matched entry re-rendered.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// Image files or directories of images.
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
    /// The photos: folders 0..9 (the digit) of images, or images named `digitN-...`.
    #[arg(required_unless_present = "synthetic")]
    pub dir: Option<PathBuf>,
}

/// Options of `copycat run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub db: DbArg,
    /// V4L2 camera device.
    #[arg(long, default_value = "/dev/video0")]
    pub camera: PathBuf,
    /// Robot-hand description (TOML); its `[bus] interface` names the CAN interface.
    #[arg(long, default_value = DEFAULT_ROBOT)]
    pub robot: PathBuf,
    /// Override the CAN interface of the robot file.
    #[arg(long)]
    pub bus: Option<String>,
    /// Also log the CAN traffic (candump -L) here.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Stop after this many frames (default: until Ctrl-C).
    #[arg(long)]
    pub frames: Option<u64>,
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
