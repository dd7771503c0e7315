//! What the app adds between the estimator and the robot: the estimate in the robot's terms,
//! and the process-wide Ctrl-C handler (the application's decision, not a library's).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use anyhow::Result;
use estimator::{FrameEstimate, TrackingState};
use motor_bus::HandEstimate;

/// The frame's estimate as the robot takes it: the angles with the match quality as the
/// confidence for its lost-hand gate (the tracker's ambiguity `confidence` is low for a fist,
/// whose entries look alike, and is not a reason to stop the robot); a frame without a hand
/// is a lost hand.
pub fn to_robot(e: &FrameEstimate) -> HandEstimate {
    match e.state {
        TrackingState::NoHand => HandEstimate::lost(),
        _ => HandEstimate {
            angles_deg: e.angles,
            confidence: e.match_quality,
            tracking: motor_bus::TrackingState::Tracking,
        },
    }
}

/// Installs (once per process) a Ctrl-C / SIGTERM handler that sets the returned flag, for
/// `Controller::watch_shutdown`: the controller's next step then disables the motors.
pub fn ctrl_c_flag() -> Result<Arc<AtomicBool>> {
    static FLAG: OnceLock<Result<Arc<AtomicBool>, String>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        ctrlc::set_handler(move || f.store(true, Ordering::SeqCst))
            .map(|()| flag)
            .map_err(|e| format!("cannot install the Ctrl-C handler: {e}"))
    })
    .clone()
    .map_err(anyhow::Error::msg)
}
