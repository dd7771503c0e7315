//! `cargo xtask`: project automation (matklad's xtask convention). One module per command.

mod eval;
mod fixtures;
mod fuzz;
mod gallery;
mod learn;
mod soak;
mod train;

use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};

/// Project automation for copycat.
#[derive(Parser)]
#[command(name = "cargo xtask", about, arg_required_else_help = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render every key posture (and a few individuals) to PNGs plus a contact sheet.
    Gallery(gallery::Args),
    /// Regenerate every fixture: fixtures/render-hashes.txt (blake3 of rendered key postures)
    /// and the small test database fixtures/db/small.ccdb.
    Fixtures(fixtures::Args),
    /// Build the hand database (key postures -> render -> features -> index -> one file).
    Train(train::TrainArgs),
    /// Evaluate accuracy and latency on held-out sequences (tracker, exhaustive, oracle).
    Eval(eval::EvalArgs),
    /// The live loop for a long time: the synthetic camera, paced, through the estimator and
    /// the controller onto the simulated bus; memory, latency, deadlines and bus errors.
    Soak(soak::Args),
    /// Mutation fuzzing of every reader of outside data (database, TOML, URDF, candump,
    /// images); crash inputs are kept in fixtures/fuzz/.
    Fuzz(fuzz::Args),
    /// Train the network from working images to angles on the hand model's renders
    /// (fixtures/net/hand.net, embedded by database builds).
    Learn(learn::Args),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Gallery(a) => gallery::run(&a),
        Command::Fixtures(a) => fixtures::run(&a),
        Command::Train(a) => train::run(&a),
        Command::Eval(a) => eval::run(&a),
        Command::Soak(a) => soak::run(&a),
        Command::Fuzz(a) => fuzz::run(&a),
        Command::Learn(a) => learn::run(&a),
    }
}

/// The workspace root (xtask lives one level below it).
pub fn workspace_root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent().unwrap_or(here).to_path_buf()
}

/// Writes a file atomically (copycat-base's helper); its directory must exist.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use anyhow::Context;
    copycat_base::write_atomic(path, bytes).with_context(|| format!("writing {}", path.display()))
}
