//! Agreement of the fast searches with exhaustive search on a real hand database, for
//! held-out-like queries: entries of a build with another seed (poses the database does not
//! hold, unseen individuals), rendered and featured exactly as database entries.
//!
//! `cargo run --release -p hand-db --example agreement -- DB [QUERIES] [SEED]`
//! (defaults: 300 queries, seed 1001).

use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;

use hand_render::Frame;
use som_index::SearchScratch;

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let path = PathBuf::from(args.next().ok_or("usage: agreement DB [QUERIES] [SEED]")?);
    let queries: usize = args.next().map_or(Ok(300), |s| s.parse())?;
    let seed: u64 = args.next().map_or(Ok(1001), |s| s.parse())?;
    let t = Instant::now();
    let db = hand_db::Database::load(&path)?;
    println!(
        "{}: {} entries, {} bottom classes, layers {:?}, loaded in {:.1} s; {} rayon threads",
        path.display(),
        db.len(),
        db.index().bottom_class_count(),
        db.index().layer_sizes(),
        t.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    let h = db.header();
    let postures: Vec<hand_model::KeyPosture> = hand_model::default_postures()?;
    let same = postures.len() == h.postures.len()
        && postures
            .iter()
            .zip(&h.postures)
            .all(|(p, (name, angles))| &p.name == name && p.pose.angles() == &angles[..]);
    if !same {
        return Err(
            "the database was built from other key postures than fixtures/postures.toml".into(),
        );
    }
    let mut estimator = db.estimator(tracker::TrackerConfig::default())?;
    let renderer = hand_db::EntryRenderer::default();
    let mut frame = Frame::new(0, 0);
    let mut q = vec![0.0f32; h.feature_dim];
    let mut s = SearchScratch::new();
    let index = db.index();
    let (mut coarse_agree, mut neigh_agree) = (0usize, 0usize);
    let (mut err_ex, mut err_co) = (0.0f64, 0.0f64);
    let (mut t_ex, mut t_co) = (0.0f64, 0.0f64);
    for j in 0..queries {
        let (pose, _, shape) = hand_db::entry_pose(seed, j as u64, &h.sampling, &postures, |k| {
            hand_db::individual_shape(seed, k)
        })?;
        // The look a database entry of that seed and index would have.
        let look = hand_db::entry_look(seed, j as u64, &h.sampling);
        let view = renderer.render(&pose, &shape, &look, &mut frame)?;
        q.copy_from_slice(estimator.query_features(view)?);
        let t = Instant::now();
        let ex = index.search_exhaustive(&q, 1, &mut s)?[0];
        t_ex += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let co = index.search_coarse(&q, 1, &mut s)?[0];
        t_co += t.elapsed().as_secs_f64();
        coarse_agree += usize::from(co.entry == ex.entry);
        // Tracking: the neighbourhood of the exhaustive answer's class finds it by
        // construction, so start from the coarse answer's class, as a tracker would after a
        // first frame.
        let nb = index.search_neighbourhood(&q, co.class, 1, &mut s)?[0];
        neigh_agree += usize::from(nb.entry == ex.entry);
        let mae = |e: u32| -> f64 {
            let a = db.angles(e);
            let truth = pose.angles();
            // Finger joints: everything but the two wrist angles (the last two).
            let n = a.len() - 2;
            a[..n]
                .iter()
                .zip(&truth[..n])
                .map(|(x, y)| (x - y).abs() as f64)
                .sum::<f64>()
                / n as f64
        };
        err_ex += mae(ex.entry);
        err_co += mae(co.entry);
    }
    let n = queries as f64;
    println!(
        "{queries} held-out-like queries (seed {seed}): coarse-to-fine = exhaustive on {:.1} %, neighbourhood of the coarse answer's class = exhaustive on {:.1} %",
        100.0 * coarse_agree as f64 / n,
        100.0 * neigh_agree as f64 / n
    );
    println!(
        "finger-joint mean absolute error: exhaustive {:.2}°, coarse-to-fine {:.2}°; mean time exhaustive {:.2} ms, coarse {:.1} µs",
        err_ex / n,
        err_co / n,
        1e3 * t_ex / n,
        1e6 * t_co / n
    );
    Ok(())
}
