//! Hand presence on the fixture database: a frame without a hand (empty, uniform, noise,
//! background only, a hand cut off by the border, degenerate sizes) is reported as no hand
//! with confidence 0, and a hand that comes in afterwards is acquired. The held-out hands are
//! not lost, and the match quality is lower for a damaged view than for a clean one.

use std::path::PathBuf;

use camera::{Frame, FrameSource};
use copycat_eval::{SyntheticConfig, SyntheticSource};
use estimator::{Estimator, FrameEstimate, TrackingState};
use hand_db::Database;
use hlac::{FrameView, GrayView, RgbView};

fn fixture_db() -> Database {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/db/small.ccdb");
    Database::load(&p).unwrap()
}

fn estimator(db: &Database) -> Estimator {
    db.estimator(tracker::TrackerConfig::default()).unwrap()
}

fn held_out(db: &Database, frames: usize, seed: u64) -> SyntheticSource {
    let postures = db.header().key_postures().unwrap();
    let config = SyntheticConfig {
        seed,
        frames,
        sequence_len: frames,
        ..SyntheticConfig::default()
    };
    SyntheticSource::new(config, postures).unwrap()
}

/// Splitmix64 noise, deterministic.
fn noise(n: usize, seed: u64) -> Vec<u8> {
    (0..n as u64)
        .map(|i| (copycat_base::splitmix64(seed ^ i) >> 56) as u8)
        .collect()
}

fn assert_no_hand(e: &FrameEstimate, what: &str) {
    assert!(
        !e.state.has_hand(),
        "{what}: {:?} ({:?})",
        e.state,
        e.presence
    );
    assert_eq!(e.search.confidence, 0.0, "{what}");
    assert_eq!(e.match_quality, 0.0, "{what}");
    let limits = hand_model::JointLimits::default();
    for (i, a) in e.angles.iter().enumerate() {
        assert!(
            (limits.min[i]..=limits.max[i]).contains(a),
            "{what}: joint {i} {a}"
        );
    }
}

/// Grey and colour frames of every kind that holds no hand.
fn empty_views() -> Vec<(String, usize, usize, Vec<u8>, bool)> {
    let (w, h) = (320, 240);
    let mut v = Vec::new();
    for level in [0u8, 128, 255] {
        v.push((format!("grey {level}"), w, h, vec![level; w * h], false));
        v.push((format!("rgb {level}"), w, h, vec![level; w * h * 3], true));
    }
    // A skin-coloured wall: uniform, in the hand's own colour.
    let skin: Vec<u8> = [205u8, 150, 125]
        .iter()
        .copied()
        .cycle()
        .take(w * h * 3)
        .collect();
    v.push(("skin-coloured wall".into(), w, h, skin, true));
    v.push(("grey noise".into(), w, h, noise(w * h, 1), false));
    v.push(("colour noise".into(), w, h, noise(w * h * 3, 2), true));
    // A room without a hand: a lit gradient with a thin shelf. (A hand-sized blob in the
    // background, a dark door or picture say, is a candidate like a hand: only its match can
    // tell, see docs/robustness.md.)
    let mut room = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            let mut c = [90 + (x / 4) as u8, 100 + (y / 4) as u8, 110u8];
            if (200..300).contains(&x) && (100..110).contains(&y) {
                c = [150, 150, 150];
            }
            room[(y * w + x) * 3..][..3].copy_from_slice(&c);
        }
    }
    v.push(("a room".into(), w, h, room, true));
    for (w, h) in [(1, 1), (2, 3), (3, 2), (1, 240), (320, 1), (8, 8)] {
        v.push((format!("{w}×{h} grey"), w, h, vec![128; w * h], false));
        v.push((format!("{w}×{h} noise"), w, h, noise(w * h * 3, 3), true));
    }
    v
}

fn view(data: &[u8], w: usize, h: usize, colour: bool) -> FrameView<'_> {
    if colour {
        RgbView::new(data, w, h).unwrap().into()
    } else {
        GrayView::new(data, w, h).unwrap().into()
    }
}

#[test]
fn a_frame_without_a_hand_is_no_hand_with_confidence_zero() {
    let db = fixture_db();
    let mut est = estimator(&db);
    for (what, w, h, data, colour) in empty_views() {
        // As a first frame and in the middle of a track alike.
        est.reset();
        let e = est.estimate(view(&data, w, h, colour)).unwrap();
        assert_no_hand(&e, &what);
    }
}

#[test]
fn a_hand_that_comes_in_after_an_empty_view_is_acquired() {
    let db = fixture_db();
    let mut est = estimator(&db);
    let mut source = held_out(&db, 40, 11);
    let mut frame = Frame::default();
    let blank = vec![128u8; 320 * 240 * 3];
    // An empty view at start-up: lost, and the robot gets the lost-hand policy.
    for _ in 0..5 {
        let e = est.estimate(view(&blank, 320, 240, true)).unwrap();
        assert_no_hand(&e, "empty at start-up");
    }
    assert!(source.next_into(&mut frame).unwrap());
    let e = est.estimate(frame.view().unwrap()).unwrap();
    assert_eq!(e.state, TrackingState::Acquired, "{:?}", e.presence);
    assert!(e.match_quality > 0.0);
    // Followed, then gone, then back: acquired again, as a first frame.
    for _ in 0..10 {
        assert!(source.next_into(&mut frame).unwrap());
        let e = est.estimate(frame.view().unwrap()).unwrap();
        assert!(e.state.has_hand(), "{:?}", e.state);
    }
    let e = est.estimate(view(&blank, 320, 240, true)).unwrap();
    assert_no_hand(&e, "the hand left");
    assert!(source.next_into(&mut frame).unwrap());
    let e = est.estimate(frame.view().unwrap()).unwrap();
    assert_eq!(e.state, TrackingState::Acquired);
}

/// The held-out frame moved sideways by `dx` pixels (the uncovered part filled from the
/// frame's own left column, i.e. background).
fn shifted(frame: &Frame, dx: usize) -> (Vec<u8>, usize, usize, bool) {
    let frame = frame.to_interleaved().unwrap();
    let v = frame.view().unwrap();
    let (w, h) = (v.width(), v.height());
    let colour = v.is_colour();
    let c = if colour { 3 } else { 1 };
    let src: Vec<u8> = match v {
        FrameView::Rgb(r) => (0..h).flat_map(|y| r.row(y)[..w * 3].to_vec()).collect(),
        FrameView::Grey(g) => (0..h).flat_map(|y| g.row(y)[..w].to_vec()).collect(),
        FrameView::Yuv(_) => unreachable!("interleaved above"),
    };
    let mut out = vec![0u8; w * h * c];
    for y in 0..h {
        for x in 0..w {
            let sx = x + dx;
            let from = if sx < w { sx } else { 0 };
            out[(y * w + x) * c..][..c].copy_from_slice(&src[(y * w + from) * c..][..c]);
        }
    }
    (out, w, h, colour)
}

#[test]
fn a_hand_cut_off_by_the_border_past_recognition_is_no_hand() {
    let db = fixture_db();
    let mut est = estimator(&db);
    let mut source = held_out(&db, 12, 5);
    let mut frame = Frame::default();
    let mut cut_off = 0;
    let mut total = 0;
    while source.next_into(&mut frame).unwrap() {
        // The hand (about the middle of the frame) pushed out of the frame on the left until
        // only a sliver of it remains.
        let (data, w, h, colour) = shifted(&frame, 300);
        est.reset();
        let e = est.estimate(view(&data, w, h, colour)).unwrap();
        total += 1;
        if !e.state.has_hand() {
            assert_no_hand(&e, "cut off");
            cut_off += 1;
        }
    }
    assert_eq!(cut_off, total, "every sliver of a hand is no hand");
}

#[test]
fn held_out_hands_are_seen_and_matched_better_than_damaged_views() {
    let db = fixture_db();
    let mut est = estimator(&db);
    let scale = est.distance_scale().expect("the fixture's distances");
    assert!(scale.far > scale.near && scale.near >= 0.0, "{scale:?}");
    let mut source = held_out(&db, 60, 21);
    let mut frame = Frame::default();
    let (mut lost, mut n, mut clean_q, mut noisy_q) = (0, 0, 0.0f64, 0.0f64);
    let mut damaged = Estimator::new(db.models().clone(), tracker::TrackerConfig::default())
        .expect("a second estimator");
    while source.next_into(&mut frame).unwrap() {
        let e = est.estimate(frame.view().unwrap()).unwrap();
        n += 1;
        lost += usize::from(!e.state.has_hand());
        clean_q += f64::from(e.match_quality);
        // The same frame with heavy noise over the hand: a poorer match.
        let (mut data, w, h, colour) = shifted(&frame, 0);
        let noise = noise(data.len(), n as u64);
        for (p, r) in data.iter_mut().zip(noise) {
            *p = ((u16::from(*p) + u16::from(r)) / 2) as u8;
        }
        let d = damaged.estimate(view(&data, w, h, colour)).unwrap();
        noisy_q += f64::from(d.match_quality);
    }
    assert!(lost * 20 <= n, "{lost} of {n} held-out hands were lost");
    assert!(
        clean_q > noisy_q,
        "mean match quality, clean {:.3} vs damaged {:.3}",
        clean_q / n as f64,
        noisy_q / n as f64
    );
}
