//! The per-frame vision path, shared by `demo` and `run`: grey frame → hlac's one feature
//! function (with the database's own pipeline configuration) → tracker → 22 angles.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use camera::GreyFrame;
use hand_db::Database;
use hand_db::FramePipeline;
use hlac::GrayView;
use motor_bus::{HandEstimate, TrackingState};
use tracker::{Estimate, Tracker, TrackerConfig};

/// One frame's answer and what it cost.
pub struct FrameResult {
    /// The tracker's answer (its winning entry, distance, confidence, mode).
    pub estimate: Estimate,
    /// The 22 angles: the tracker's output (its best candidates blended, smoothed over
    /// frames), the figure the evaluation measures, not the winning entry's own angles.
    pub angles: [f32; 22],
    /// What goes to the robot.
    pub hand: HandEstimate,
    /// Frame → features.
    pub features_time: Duration,
    /// Features → angles.
    pub search_time: Duration,
}

/// Owns the buffers of the per-frame path: nothing allocates per frame.
pub struct Vision {
    pipeline: FramePipeline,
    tracker: Tracker,
    features: Vec<f32>,
}

impl Vision {
    /// The path for frames matched against `db`.
    pub fn new(db: &Database) -> Result<Self> {
        let pipeline = db
            .feature_pipeline()
            .context("the database's feature pipeline")?;
        let features = vec![0.0; pipeline.feature_len()];
        let tracker = Tracker::new(TrackerConfig::default())?;
        Ok(Self {
            pipeline,
            tracker,
            features,
        })
    }

    /// Forgets the history: the next frame is searched coarse-to-fine, as a first frame.
    pub fn reset(&mut self) {
        self.tracker.reset();
    }

    /// Re-acquisitions so far.
    pub fn reacquisitions(&self) -> u64 {
        self.tracker.reacquisitions()
    }

    /// Estimates the hand in one frame.
    pub fn step(&mut self, db: &Database, frame: &GreyFrame) -> Result<FrameResult> {
        let t0 = Instant::now();
        let view = GrayView::new(&frame.data, frame.width, frame.height)?;
        self.pipeline.features(view, &mut self.features)?;
        let t1 = Instant::now();
        let direct = self.pipeline.direct_estimate(&self.features)?;
        let estimate = self.tracker.step_with(db.index(), &self.features, direct)?;
        let mut angles = [0.0f32; 22];
        angles.copy_from_slice(&self.tracker.payload()[..22]);
        let t2 = Instant::now();
        // No object in view (all features zero): the robot applies its lost-hand policy.
        let empty = self.features.iter().all(|&f| f == 0.0);
        let hand = if empty {
            HandEstimate::lost()
        } else {
            HandEstimate {
                angles_deg: angles,
                confidence: match_quality(&self.tracker, &estimate),
                tracking: TrackingState::Tracking,
            }
        };
        Ok(FrameResult {
            estimate,
            angles,
            hand,
            features_time: t1 - t0,
            search_time: t2 - t1,
        })
    }
}

/// How well the frame matched, for the robot's lost-hand gate: 1 while the match distance is
/// at or below the running typical distance, falling as 1/distance beyond it (0.5 at twice the
/// typical distance, the tracker's default loss ratio). The tracker's own `confidence` is an
/// ambiguity margin (low for a fist, whose entries look alike) and is not a reason to stop the
/// robot.
fn match_quality(tracker: &Tracker, estimate: &Estimate) -> f32 {
    match tracker.typical_distance() {
        Some(typical) if estimate.distance > typical && estimate.distance > 0.0 => {
            (typical / estimate.distance).clamp(0.0, 1.0)
        }
        _ => 1.0,
    }
}
