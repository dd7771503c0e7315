//! Stage timings of the segment path (temporary profiling helper).
use hlac::{FeaturePipeline, FrameView, GrayView, MaskConfig, Masker, PalmConfig, PalmFinder};
use std::time::Instant;
fn best<F: FnMut()>(mut f: F) -> f64 {
    let mut b = f64::INFINITY;
    for _ in 0..30 {
        let t = Instant::now();
        for _ in 0..20 {
            f();
        }
        b = b.min(t.elapsed().as_secs_f64() / 20.0 * 1e6);
    }
    b
}
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let db = hand_db::Database::load(std::path::Path::new("/tmp/before/db.bin"))?;
    let cfg = copycat_eval::SyntheticConfig {
        frames: 20,
        ..Default::default()
    };
    let (frames, _) = copycat_eval::held_out_frames(&db, &cfg)?;
    let f = &frames[7];
    let v = FrameView::Grey(GrayView::new(&f.data, f.width, f.height)?);
    let mut m = Masker::new(MaskConfig::default())?;
    let mut p = PalmFinder::new(PalmConfig::default())?;
    println!(
        "segment {:.1} µs",
        best(|| {
            m.segment(v).unwrap();
        })
    );
    let (w, h) = m.survey_size();
    let mask: Vec<u8> = (0..h).flat_map(|y| m.mask().row(y).to_vec()).collect();
    println!(
        "palm find {:.1} µs",
        best(|| {
            std::hint::black_box(p.find(&mask, w, h));
        })
    );
    let palm = p.find(&mask, w, h).unwrap();
    let sq = palm.square(p.config());
    let b = m.stats().block as f32;
    let sq = hlac::reduce::TurnedSquare {
        cx: sq.cx * b,
        cy: sq.cy * b,
        side: sq.side * b,
        angle: sq.angle,
    };
    let mut out = vec![0u8; 64 * 64];
    println!(
        "sample {:.1} µs",
        best(|| {
            m.sample_square(v, sq, 64, Some(56.0), &mut out).unwrap();
        })
    );
    for (name, seg) in [("localised", false), ("segmented", true)] {
        let mut pc = hand_db::default_pipeline();
        if seg {
            pc.localise = None;
            pc.segment = Some(hlac::SegmentConfig::default());
        }
        let mut pl = FeaturePipeline::new(pc)?;
        let mut o = vec![0f32; pl.feature_len()];
        let mut k = 0;
        println!(
            "{name} features {:.1} µs",
            best(|| {
                k += 1;
                let fr = &frames[k % frames.len()];
                pl.features(fr.view().unwrap(), &mut o).unwrap();
            })
        );
    }
    Ok(())
}
