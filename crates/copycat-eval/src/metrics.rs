//! Error statistics exactly as docs/evaluation.md defines them.

use hand_model::{JOINT_COUNT, JOINT_NAMES};
use serde::{Deserialize, Serialize};

/// Finger and palm joints: 0–19 in CyberGlove order.
pub const FINGER_JOINTS: usize = 20;

/// Pooled statistics of signed errors (degrees).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pooled {
    /// Mean error (bias).
    pub mean: f64,
    /// Standard deviation (population) of the error: the paper's figure.
    pub std: f64,
    /// Mean absolute error.
    pub mae: f64,
    /// Root mean square error.
    pub rms: f64,
    /// 95th percentile of the absolute error.
    pub p95: f64,
}

/// Mean absolute error only.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Mae {
    /// Mean absolute error (degrees).
    pub mae: f64,
}

/// One joint's figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointStats {
    /// Joint name (snake_case, hand-model.md §1).
    pub name: String,
    /// Mean absolute error.
    pub mae: f64,
    /// Standard deviation of the error.
    pub std: f64,
}

/// The figures of one estimator.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EstimatorStats {
    /// Pooled over frames and the 20 finger and palm joints.
    pub finger: Pooled,
    /// The two wrist angles.
    pub wrist: Mae,
    /// Per joint, all 22.
    pub per_joint: Vec<JointStats>,
}

/// Accumulates errors of one estimator over frames.
#[derive(Clone, Debug, Default)]
pub struct ErrorAccumulator {
    finger: Vec<f32>,
    wrist_abs_sum: f64,
    wrist_count: u64,
    joint_sum: [f64; JOINT_COUNT],
    joint_sq: [f64; JOINT_COUNT],
    joint_abs: [f64; JOINT_COUNT],
    frames: u64,
}

impl ErrorAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one frame: estimated and true angles (22 each).
    pub fn push(&mut self, estimated: &[f32], truth: &[f32]) {
        for j in 0..JOINT_COUNT {
            let e = (estimated[j] - truth[j]) as f64;
            self.joint_sum[j] += e;
            self.joint_sq[j] += e * e;
            self.joint_abs[j] += e.abs();
            if j < FINGER_JOINTS {
                self.finger.push(e as f32);
            } else {
                self.wrist_abs_sum += e.abs();
                self.wrist_count += 1;
            }
        }
        self.frames += 1;
    }

    /// Frames added.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The statistics so far.
    pub fn stats(&self) -> EstimatorStats {
        let finger = pooled(&self.finger);
        let n = self.frames.max(1) as f64;
        let per_joint = (0..JOINT_COUNT)
            .map(|j| {
                let mean = self.joint_sum[j] / n;
                let var = (self.joint_sq[j] / n - mean * mean).max(0.0);
                JointStats {
                    name: JOINT_NAMES[j].to_string(),
                    mae: self.joint_abs[j] / n,
                    std: var.sqrt(),
                }
            })
            .collect();
        EstimatorStats {
            finger,
            wrist: Mae {
                mae: self.wrist_abs_sum / self.wrist_count.max(1) as f64,
            },
            per_joint,
        }
    }
}

/// Pooled statistics of signed errors.
pub fn pooled(errors: &[f32]) -> Pooled {
    if errors.is_empty() {
        return Pooled::default();
    }
    let n = errors.len() as f64;
    let mean = errors.iter().map(|&e| e as f64).sum::<f64>() / n;
    let var = errors
        .iter()
        .map(|&e| (e as f64 - mean).powi(2))
        .sum::<f64>()
        / n;
    let mae = errors.iter().map(|&e| (e as f64).abs()).sum::<f64>() / n;
    let rms = (errors.iter().map(|&e| (e as f64).powi(2)).sum::<f64>() / n).sqrt();
    let mut abs: Vec<f64> = errors.iter().map(|e| f64::from(e.abs())).collect();
    abs.sort_by(f64::total_cmp);
    Pooled {
        mean,
        std: var.sqrt(),
        mae,
        rms,
        // The one percentile rule of every report (nearest rank).
        p95: estimator::percentile(&abs, 0.95).unwrap_or(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pooled_matches_hand_computed_values() {
        // errors 1, -1, 3, -3: mean 0, std sqrt(5), mae 2, rms sqrt(5), p95 = 3.
        let p = pooled(&[1.0, -1.0, 3.0, -3.0]);
        assert!((p.mean).abs() < 1e-12);
        assert!((p.std - 5f64.sqrt()).abs() < 1e-9);
        assert!((p.mae - 2.0).abs() < 1e-12);
        assert!((p.rms - 5f64.sqrt()).abs() < 1e-9);
        assert_eq!(p.p95, 3.0);
        // A bias: 2, 4 -> mean 3, std 1, rms sqrt(10).
        let b = pooled(&[2.0, 4.0]);
        assert!((b.mean - 3.0).abs() < 1e-12 && (b.std - 1.0).abs() < 1e-12);
        assert!((b.rms - 10f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn the_p95_of_the_errors_is_the_nearest_rank_one() {
        let e: Vec<f32> = (1..=100)
            .map(|x| if x % 2 == 0 { x as f32 } else { -(x as f32) })
            .collect();
        assert_eq!(pooled(&e).p95, 95.0);
        assert_eq!(pooled(&[7.0]).p95, 7.0);
    }

    #[test]
    fn accumulator_separates_fingers_wrist_and_joints() {
        let mut acc = ErrorAccumulator::new();
        let truth = [10.0f32; JOINT_COUNT];
        let mut est = truth;
        est[2] = 14.0; // thumb_ip +4
        est[20] = 4.0; // wrist pitch -6
        acc.push(&est, &truth);
        est[2] = 6.0; // -4
        est[20] = 10.0; // 0
        acc.push(&est, &truth);
        let s = acc.stats();
        assert_eq!(acc.frames(), 2);
        assert_eq!(s.per_joint[2].name, "thumb_ip");
        assert!((s.per_joint[2].mae - 4.0).abs() < 1e-9);
        assert!((s.per_joint[2].std - 4.0).abs() < 1e-9);
        assert!((s.wrist.mae - 1.5).abs() < 1e-9); // (6 + 0 + 0 + 0) / 4
        assert!((s.finger.mae - 8.0 / 40.0).abs() < 1e-9);
        assert!((s.finger.mean).abs() < 1e-9);
    }
}
