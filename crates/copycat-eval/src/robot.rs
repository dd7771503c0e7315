//! An estimate in the robot's terms, as every loop that drives motors takes it (the app's
//! `run` and `demo`, the soak test).

use estimator::FrameEstimate;
use motor_bus::HandEstimate;

/// The frame's estimate as the robot takes it: the angles with the match quality as the
/// confidence for its lost-hand gate (the tracker's ambiguity `confidence` is low for a fist,
/// whose entries look alike, and is not a reason to stop the robot); a frame without a hand
/// (or one matched no better than an unrelated hand) is a lost hand.
pub fn to_robot(e: &FrameEstimate) -> HandEstimate {
    if !e.state.has_hand() {
        return HandEstimate::lost();
    }
    HandEstimate {
        angles_deg: e.angles,
        confidence: e.match_quality,
        tracking: motor_bus::TrackingState::Tracking,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_without_a_hand_is_a_lost_hand_for_the_robot() {
        let db = hand_db::Database::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/db/small.ccdb"),
        )
        .unwrap();
        let mut est = db.estimator(tracker::TrackerConfig::default()).unwrap();
        let blank = vec![0u8; 320 * 240];
        let e = est
            .estimate(hlac::GrayView::new(&blank, 320, 240).unwrap())
            .unwrap();
        assert_eq!(e.state, estimator::TrackingState::NoHand);
        let hand = to_robot(&e);
        assert_eq!(hand.tracking, motor_bus::TrackingState::Lost);
        assert_eq!(hand.confidence, 0.0);
    }
}
