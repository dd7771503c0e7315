//! Real photographs: does the estimate say which fingers are extended?
//!
//! `cargo run --release -p copycat-eval --example sign_digits -- [DB] [DIR] [THRESHOLD] [DIRECT]`
//!
//! DIR holds photos of American Sign Language digits, the digit given by the photo's folder
//! (`DIR/3/IMG_1121.JPG`, the layout of the full sample beside the project,
//! `../shared/data/sign-digits-sample`) or by its name (`digit3-IMG_1121.JPG`, the layout of
//! `fixtures/sign-digits`, the default). Each photo is estimated on its own, like `copycat
//! estimate` (a fresh tracker: coarse-to-fine, its blend of the best candidates). A finger
//! (index to little) counts as extended when its MCP + PIP flexion is below THRESHOLD degrees
//! (default 80); the digit's handshape says which should be. Printed: per finger the share of
//! photos where the estimate agrees, the share with all four right, and what always answering
//! a finger's more common state would score (the floor to beat). The thumb is left out: in
//! these handshapes it differs by where its tip touches, not by whether it is extended.
//! DIRECT sets the tracker's `direct_weight` (the database regressor's share of the answer;
//! default the tracker's).

use std::path::{Path, PathBuf};

use camera::{FrameSource, GreyFrame, ImageFiles};
use hand_db::Database;
use hand_model::Joint;
use hlac::GrayView;
use tracker::TrackerConfig;

/// Extended fingers (index, middle, ring, little) of each digit's handshape.
const EXTENDED: [[bool; 4]; 10] = [
    [false, false, false, false], // 0: all curve to meet the thumb
    [true, false, false, false],  // 1
    [true, true, false, false],   // 2: V
    [true, true, false, false],   // 3: thumb, index, middle
    [true, true, true, true],     // 4: thumb folded on the palm
    [true, true, true, true],     // 5: open hand
    [true, true, true, false],    // 6: thumb meets the little finger
    [true, true, false, true],    // 7: thumb meets the ring finger
    [true, false, true, true],    // 8: thumb meets the middle finger
    [false, true, true, true],    // 9: thumb meets the index finger
];

const FINGERS: [&str; 4] = ["index", "middle", "ring", "little"];

/// The digit a photo shows, from its folder (`3/`) or its name (`digit3-...`).
fn digit_of(path: &Path) -> Option<usize> {
    let folder = path.parent()?.file_name()?.to_str()?;
    if folder.len() == 1 {
        return folder.parse().ok();
    }
    let name = path.file_name()?.to_str()?;
    name.strip_prefix("digit")?.get(..1)?.parse().ok()
}

/// Photo files under `dir`, one level of sub-folders deep, sorted.
fn photos(dir: &Path) -> Result<Vec<PathBuf>, Box<dyn std::error::Error>> {
    let mut out = Vec::new();
    let mut dirs = vec![dir.to_path_buf()];
    for entry in std::fs::read_dir(dir)? {
        let p = entry?.path();
        if p.is_dir() {
            dirs.push(p);
        }
    }
    for d in dirs {
        if let Ok(files) = ImageFiles::open(&d) {
            out.extend(files.paths().iter().cloned());
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut args = std::env::args().skip(1);
    let db_path = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target/copycat-db.bin"));
    let dir = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("fixtures/sign-digits"));
    let threshold: f32 = args.next().map_or(Ok(80.0), |t| t.parse())?;
    let mut config = TrackerConfig::default();
    if let Some(w) = args.next() {
        config.direct_weight = w.parse()?;
    }
    let db = Database::load(&db_path).map_err(|e| format!("{}: {e}", db_path.display()))?;
    let paths: Vec<(PathBuf, usize)> = photos(&dir)?
        .into_iter()
        .filter_map(|p| digit_of(&p).map(|d| (p, d)))
        .collect();
    if paths.is_empty() {
        return Err(format!("no digit photos under {}", dir.display()).into());
    }
    // Each finger's MCP and PIP joints (the abductions sit between the fingers).
    let joints = [
        (Joint::IndexMcp, Joint::IndexPip),
        (Joint::MiddleMcp, Joint::MiddlePip),
        (Joint::RingMcp, Joint::RingPip),
        (Joint::LittleMcp, Joint::LittlePip),
    ];
    let mut estimator = db.estimator(config)?;
    let mut files = ImageFiles::from_list(paths.iter().map(|(p, _)| p.clone()).collect())?;
    let mut frame = GreyFrame::default();
    let (mut right, mut all_right) = ([0usize; 4], 0usize);
    let mut extended_truth = [0usize; 4];
    for (path, digit) in &paths {
        if !files.next_into(&mut frame)? {
            return Err(format!("{} could not be read", path.display()).into());
        }
        // Every photo is a first frame: no history carries over from the previous one.
        estimator.reset();
        let angles = estimator
            .estimate(GrayView::new(&frame.data, frame.width, frame.height)?)?
            .angles;
        let mut all = true;
        for (f, &(mcp, pip)) in joints.iter().enumerate() {
            let extended = angles[mcp.index()] + angles[pip.index()] < threshold;
            let truth = EXTENDED[*digit][f];
            extended_truth[f] += usize::from(truth);
            right[f] += usize::from(extended == truth);
            all &= extended == truth;
        }
        all_right += usize::from(all);
    }
    let n = paths.len();
    let pct = |k: usize| 100.0 * k as f64 / n as f64;
    println!(
        "{n} photos under {}, database {} ({} entries), extended = MCP + PIP < {threshold}°",
        dir.display(),
        db_path.display(),
        db.len()
    );
    let mut mean = 0.0;
    let mut floor = 0.0;
    for f in 0..4 {
        let common = extended_truth[f].max(n - extended_truth[f]);
        mean += pct(right[f]) / 4.0;
        floor += pct(common) / 4.0;
        println!(
            "  {:<7} agrees on {:5.1} %   (always the more common state: {:5.1} %)",
            FINGERS[f],
            pct(right[f]),
            pct(common)
        );
    }
    println!(
        "  mean    {mean:5.1} % (floor {floor:.1} %); all four right on {:.1} % of photos",
        pct(all_right)
    );
    Ok(())
}
