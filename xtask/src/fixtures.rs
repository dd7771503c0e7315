//! `cargo xtask fixtures`: regenerates `fixtures/render-hashes.txt`, the blake3 hashes of
//! rendered frames that `hand-render`'s determinism test compares against.

use std::path::PathBuf;

use hand_render::hash_fixtures;

use crate::{workspace_root, write_atomic};

/// Arguments of `fixtures`.
#[derive(clap::Args)]
pub struct Args {
    /// Where to write the hashes (default: fixtures/render-hashes.txt in the workspace).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let path = args
        .out
        .clone()
        .unwrap_or_else(|| workspace_root().join("fixtures/render-hashes.txt"));
    let text = hash_fixtures::render_hash_file()?;
    write_atomic(&path, text.as_bytes())?;
    println!(
        "wrote {} hashes to {}",
        text.lines().filter(|l| !l.starts_with('#')).count(),
        path.display()
    );
    if args.out.is_none() {
        // The small database the tests and benches use.
        crate::train::write_fixture_db()?;
    }
    Ok(())
}
