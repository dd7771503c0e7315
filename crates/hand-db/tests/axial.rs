//! A first frame is read at several axial scales and the nearest match's is kept while the
//! tracker follows; a frame without a hand, or a reset, chooses again.

use hand_db::{BuildConfig, Database};
use som_index::SearchScratch;

fn small_db() -> Database {
    let mut c = BuildConfig::new(hand_model::default_postures().unwrap());
    c.entries = 300;
    c.seed = 5;
    c.sampling.individuals = 4;
    hand_db::build(&c).unwrap().0
}

/// A colour frame.
struct Rgb {
    w: usize,
    h: usize,
    data: Vec<u8>,
}

/// Renders of entries of another seed (hands the database has not seen), each also
/// lengthened down the frame by a third, as a hand turned about its forearm (upright in
/// these renders) arrives against its palm's width.
fn frames(db: &Database, n: u64) -> Vec<Rgb> {
    let h = db.header();
    let postures = hand_model::default_postures().unwrap();
    let renderer = hand_db::EntryRenderer::default();
    let mut out = Vec::new();
    for e in 0..n {
        let (pose, ind, _) = hand_db::entry_pose(11, e, &h.sampling, &postures, |k| {
            hand_db::individual_shape(11, k)
        })
        .unwrap();
        let mut f = hand_render::Frame::new(0, 0);
        renderer
            .render(
                &pose,
                &hand_db::individual_shape(11, ind),
                &hand_db::entry_look(11, e, &h.sampling),
                &mut f,
            )
            .unwrap();
        // Nearest row of the lengthened frame, about the middle.
        let (w, fh) = (f.width, f.height);
        let long: Vec<u8> = (0..fh)
            .flat_map(|y| {
                let sy = ((y as f32 - fh as f32 / 2.0) / 1.33 + fh as f32 / 2.0) as usize;
                f.rgb[sy.min(fh - 1) * 3 * w..][..3 * w].to_vec()
            })
            .collect();
        out.push(Rgb {
            w,
            h: fh,
            data: f.rgb,
        });
        out.push(Rgb {
            w,
            h: fh,
            data: long,
        });
    }
    out
}

fn view(f: &Rgb) -> hlac::FrameView<'_> {
    hlac::FrameView::Rgb(hlac::RgbView::new(&f.data, f.w, f.h).unwrap())
}

/// The scale of `scales` whose coarse-to-fine match of `frame` is nearest (the earlier on
/// a tie), each read by an estimator of that scale alone.
fn nearest_scale(db: &Database, scales: &[f32], frame: &Rgb) -> f32 {
    let mut best = (f32::INFINITY, scales[0]);
    let mut scratch = SearchScratch::default();
    for &s in scales {
        let mut est = db.estimator(tracker::TrackerConfig::default()).unwrap();
        est.set_axial_scales(&[s]).unwrap();
        let q = est.query_features(view(frame)).unwrap().to_vec();
        let d = db.index().search_coarse(&q, 1, &mut scratch).unwrap()[0].distance;
        if d < best.0 {
            best = (d, s);
        }
    }
    best.1
}

#[test]
fn a_first_frame_keeps_the_scale_of_its_nearest_match_until_the_hand_is_lost() {
    let db = small_db();
    let scales = [1.0, 0.8, 0.65, 1.2];
    let frames = frames(&db, 6);
    let best: Vec<f32> = frames
        .iter()
        .map(|f| nearest_scale(&db, &scales, f))
        .collect();
    // Renders like the database's read best as measured; some lengthened ones squashed.
    for (i, b) in best.iter().enumerate().step_by(2) {
        assert_eq!(*b, 1.0, "plain render {i}: {best:?}");
    }
    assert!(best.iter().skip(1).step_by(2).any(|&b| b < 1.0), "{best:?}");
    // The hands differ in which scale fits them: not every one is read as measured.
    let (a, b) = (0..frames.len())
        .flat_map(|i| (0..frames.len()).map(move |j| (i, j)))
        .find(|&(i, j)| best[i] != best[j])
        .expect("frames whose nearest scales differ");
    let mut est = db.estimator(tracker::TrackerConfig::default()).unwrap();
    assert_eq!(est.axial_scales(), estimator::DEFAULT_AXIAL_SCALES);
    est.set_axial_scales(&scales).unwrap();
    for (i, f) in frames.iter().enumerate() {
        est.reset();
        est.estimate(view(f)).unwrap();
        assert_eq!(est.axial_scale(), best[i], "frame {i}");
    }
    // Tracked frames keep the first frame's scale.
    est.reset();
    est.estimate(view(&frames[a])).unwrap();
    let r = est.estimate(view(&frames[b])).unwrap();
    assert!(r.state.has_hand(), "{:?}", r.state);
    assert_eq!(est.axial_scale(), best[a]);
    // A frame without a hand forgets it: the next hand chooses again.
    let blank = hlac::GrayView::new(&[0u8; 64 * 48], 64, 48).unwrap();
    let r = est.estimate(blank).unwrap();
    assert!(!r.state.has_hand());
    est.estimate(view(&frames[b])).unwrap();
    assert_eq!(est.axial_scale(), best[b]);
    // One scale reads every frame at it; none means as measured; bad scales are refused.
    est.set_axial_scales(&[0.8]).unwrap();
    est.reset();
    est.estimate(view(&frames[a])).unwrap();
    assert_eq!(est.axial_scale(), 0.8);
    est.set_axial_scales(&[]).unwrap();
    assert_eq!(est.axial_scales(), [1.0]);
    assert_eq!(est.axial_scale(), 1.0);
    for bad in [0.1f32, 9.0, f32::NAN] {
        assert!(est.set_axial_scales(&[1.0, bad]).is_err(), "{bad}");
    }
    let many = vec![1.0f32; estimator::MAX_AXIAL_SCALES + 1];
    let err = est.set_axial_scales(&many).unwrap_err().to_string();
    assert!(err.contains("at most"), "{err}");
    est.set_axial_scales(&many[1..]).unwrap();
    est.set_axial_scales(&[]).unwrap();
    assert_eq!(est.axial_scales(), [1.0], "a refused list changes nothing");
}
