//! `cargo xtask fixtures`: regenerates `fixtures/render-hashes.txt`, the blake3 hashes of
//! rendered frames that `hand-render`'s determinism test compares against, the small test
//! database, and `fixtures/video/held-out.y4m`, a short held-out synthetic sequence as a
//! grey Y4M video (what the live loop's tests replay).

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
        write_video_fixture()?;
    }
    Ok(())
}

/// The held-out sequence of `copycat_eval::video_fixture_config`, rendered against the
/// fixture database's key postures (as the evaluation renders it), as a grey Y4M.
fn write_video_fixture() -> anyhow::Result<()> {
    let root = workspace_root();
    let db = hand_db::Database::load(&root.join("fixtures/db/small.ccdb"))?;
    let (frames, _) = copycat_eval::held_out_frames(&db, &copycat_eval::video_fixture_config())?;
    let mut y4m = camera::Y4mWriter::new(Vec::new(), Some((copycat_eval::VIDEO_FIXTURE_FPS, 1)));
    for f in &frames {
        y4m.write_frame(f)?;
    }
    let path = root.join(copycat_eval::VIDEO_FIXTURE);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    write_atomic(&path, &y4m.into_inner()?)?;
    println!("wrote {} frames to {}", frames.len(), path.display());
    Ok(())
}
