//! `copycat estimate IMAGE...`: each image searched on its own (coarse-to-fine, as a first
//! frame), one CSV row per image with the 22 angles under their CyberGlove names (the
//! tracker's blend of its best candidates; no smoothing, as no image follows another).

use std::io::Write;

use anyhow::{Context, Result};
use camera::{FrameSource, GreyFrame, ImageFiles};
use hand_db::Database;
use hlac::GrayView;
use tracker::TrackerConfig;

use crate::commands::EstimateArgs;

/// Runs the command.
pub fn run(args: &EstimateArgs) -> Result<()> {
    let db = Database::load(&args.db.db).with_context(|| {
        format!(
            "loading {} (build one with `copycat db build` or run `copycat demo`)",
            args.db.db.display()
        )
    })?;
    let mut paths = Vec::new();
    for p in &args.images {
        paths.extend(ImageFiles::open(p)?.paths().iter().cloned());
    }
    let mut files = ImageFiles::from_list(paths.clone())?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    write!(out, "image,distance,confidence")?;
    for name in hand_model::JOINT_NAMES {
        write!(out, ",{name}")?;
    }
    writeln!(out)?;
    let mut frame = GreyFrame::default();
    let mut estimator = db.estimator(TrackerConfig::default())?;
    for path in &paths {
        if !files.next_into(&mut frame)? {
            break;
        }
        if args.mirror {
            for row in frame.data.chunks_mut(frame.width.max(1)) {
                row.reverse();
            }
        }
        // Every image is a first frame: no history carries over from the previous one.
        estimator.reset();
        let r = GrayView::new(&frame.data, frame.width, frame.height)
            .map_err(estimator::EstimatorError::from)
            .and_then(|view| estimator.estimate(view))
            .with_context(|| format!("estimating {}", path.display()))?;
        write!(
            out,
            "{},{:.1},{:.3}",
            path.display(),
            r.search.distance,
            r.search.confidence
        )?;
        for a in r.angles {
            write!(out, ",{a:.1}")?;
        }
        writeln!(out)?;
    }
    Ok(())
}
