//! Is there a hand in the frame, and how well does it match? Two kinds of evidence, both
//! available for every frame and neither fitted to photographs:
//!
//! 1. **The segment stage** (the default pipeline, `PipelineConfig::segmented`): the object
//!    mask and the palm found in it. No palm, an object too small to be a hand at this
//!    resolution, an object that fills most of the frame (a uniform or noisy frame, a
//!    background the mask cannot tell from skin), or a hand whose working square lies mostly
//!    outside the frame (cut off by the border) is no hand. Without a segment stage, a
//!    frame whose features are all zero (nothing against the background) is no hand.
//! 2. **The match distance, against the database's own distances** ([`DistanceScale`]),
//!    measured on the index's entries (the training data) when the estimator is made:
//!    `near`, the median distance from an entry to its nearest other entry (a match as good
//!    as the database's own spacing), and `far`, the median distance between two entries
//!    drawn at random (no better than an unrelated hand). The match quality falls from 1 at
//!    `near` to 0 at `far`; a frame matched at `far` or beyond is no recognisable hand.

use hlac::FeaturePipeline;
use som_index::{EntryId, Index, SearchScratch};

use crate::Summary;

/// Entries sampled (evenly over the index) to measure its distances.
pub const SCALE_SAMPLE: usize = 256;

/// The segment stage's limits for a frame to hold a hand. Fractions, so they hold at any
/// frame size; they are geometric (what a hand at the working resolution can be), not fitted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PresenceConfig {
    /// Shortest frame side, pixels: a smaller frame cannot show a hand the 64×64 working
    /// image could recognise (a quarter of its side).
    pub min_side: usize,
    /// Smallest object (mask area) as a fraction of the frame: below, a speck, not a hand
    /// the 64×64 working image can show.
    pub min_area: f32,
    /// Largest object as a fraction of the frame: above, the mask has taken the background
    /// (a uniform, blank or noise frame), not a hand in front of it.
    pub max_area: f32,
    /// Smallest palm radius as a fraction of the frame's shorter side.
    pub min_palm: f32,
    /// Smallest part of the working square (the hand's placement) inside the frame: below,
    /// the hand is cut off by the border past recognition.
    pub min_inside: f32,
}

impl Default for PresenceConfig {
    fn default() -> Self {
        Self {
            min_side: 16,
            min_area: 0.005,
            max_area: 0.7,
            min_palm: 0.02,
            min_inside: 0.5,
        }
    }
}

/// Why a frame holds no hand (or `Seen`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Presence {
    /// The segment stage (or, without one, the features) saw a hand-sized object.
    Seen,
    /// Nothing against the background: no object, or no palm in it.
    Empty,
    /// The object (or the whole frame) is too small to be a hand.
    TooSmall,
    /// The object fills most of the frame: the background was taken for the hand.
    TooLarge,
    /// The hand's working square lies mostly outside the frame.
    CutOff,
}

impl Presence {
    /// What the segment stage of `hlac` saw in its last frame of `width`×`height` pixels;
    /// `features` are that frame's features (used when there is no segment stage).
    pub fn of(
        hlac: &FeaturePipeline,
        width: usize,
        height: usize,
        features: &[f32],
        config: &PresenceConfig,
    ) -> Presence {
        let frame_area = (width * height) as f32;
        if width.min(height) < config.min_side {
            return Presence::TooSmall;
        }
        if hlac.config().segment.is_none() {
            return if features.iter().any(|&v| v != 0.0) {
                Presence::Seen
            } else {
                Presence::Empty
            };
        }
        let (Some(p), Some(stats)) = (hlac.last_placement(), hlac.last_mask_stats()) else {
            return Presence::Empty;
        };
        if frame_area <= 0.0 {
            return Presence::Empty;
        }
        let block = stats.block.max(1) as f32;
        let area = stats.area as f32 * block * block / frame_area;
        if area > config.max_area {
            return Presence::TooLarge;
        }
        let shorter = width.min(height) as f32;
        if area < config.min_area || p.palm.radius < config.min_palm * shorter {
            return Presence::TooSmall;
        }
        if square_inside(p.square.cx, p.square.cy, p.square.side, width, height) < config.min_inside
        {
            return Presence::CutOff;
        }
        Presence::Seen
    }

    /// True for [`Presence::Seen`].
    pub fn seen(self) -> bool {
        self == Presence::Seen
    }
}

/// The part of an axis-aligned square of `side` centred at (`cx`, `cy`) inside the frame
/// (the turned square's inscribed circle is the same whatever the angle, so the aligned
/// square is close enough for "mostly outside").
fn square_inside(cx: f32, cy: f32, side: f32, width: usize, height: usize) -> f32 {
    if side.is_nan() || side <= 0.0 {
        return 0.0;
    }
    let h = side / 2.0;
    let span = |c: f32, n: usize| ((c + h).min(n as f32) - (c - h).max(0.0)).max(0.0);
    span(cx, width) * span(cy, height) / (side * side)
}

/// The database's own match distances (squared, as the index's searches give them): the
/// scale a frame's match distance is read against.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DistanceScale {
    /// Median distance from an entry to its nearest other entry (found by the coarse search
    /// a first frame gets).
    pub near: f32,
    /// Median distance between two entries drawn apart (an unrelated hand).
    pub far: f32,
}

impl DistanceScale {
    /// Measures the scale on `index`'s entries: [`SCALE_SAMPLE`] entries spread evenly
    /// (deterministic), their nearest other entries, and the pairs among them. `None` when
    /// the index is too small (fewer than 3 entries) or its distances are degenerate.
    pub fn measure(index: &Index) -> Option<DistanceScale> {
        let n = index.len();
        if n < 3 {
            return None;
        }
        let s = SCALE_SAMPLE.min(n);
        let sample: Vec<EntryId> = (0..s).map(|i| (i * n / s) as EntryId).collect();
        let features: Vec<Vec<f32>> = sample.iter().map(|&e| index.feature(e).into()).collect();
        let mut scratch = SearchScratch::new();
        let mut nearest = Vec::with_capacity(s);
        for (e, f) in sample.iter().zip(&features) {
            // Two hits: the entry itself (distance 0) and its nearest other.
            let Ok(hits) = index.search_coarse(f, 2, &mut scratch) else {
                continue;
            };
            if let Some(h) = hits.iter().find(|h| h.entry != *e) {
                nearest.push(f64::from(h.distance));
            }
        }
        let mut pairs = Vec::with_capacity(s * (s - 1) / 2);
        for i in 0..s {
            for j in i + 1..s {
                let d: f32 = features[i]
                    .iter()
                    .zip(&features[j])
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                pairs.push(f64::from(d));
            }
        }
        let near = Summary::of(nearest).p50 as f32;
        let far = Summary::of(pairs).p50 as f32;
        (near.is_finite() && far.is_finite() && far > near && near >= 0.0)
            .then_some(DistanceScale { near, far })
    }

    /// How well a match at `distance` fits: 1 at or below `near`, falling linearly to 0 at
    /// `far` (and beyond, and for a distance that is not a number).
    pub fn quality(&self, distance: f32) -> f32 {
        if !distance.is_finite() {
            return 0.0;
        }
        (1.0 - (distance - self.near) / (self.far - self.near)).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quality_falls_from_near_to_far() {
        let s = DistanceScale {
            near: 10.0,
            far: 110.0,
        };
        assert_eq!(s.quality(0.0), 1.0);
        assert_eq!(s.quality(10.0), 1.0);
        assert!((s.quality(60.0) - 0.5).abs() < 1e-6);
        assert_eq!(s.quality(110.0), 0.0);
        assert_eq!(s.quality(1e30), 0.0);
        assert_eq!(s.quality(f32::NAN), 0.0);
        assert_eq!(s.quality(f32::INFINITY), 0.0);
    }

    #[test]
    fn the_part_of_a_square_inside_the_frame() {
        assert_eq!(square_inside(50.0, 50.0, 20.0, 100, 100), 1.0);
        assert!((square_inside(0.0, 50.0, 20.0, 100, 100) - 0.5).abs() < 1e-6);
        assert!((square_inside(0.0, 0.0, 20.0, 100, 100) - 0.25).abs() < 1e-6);
        assert_eq!(square_inside(-50.0, 50.0, 20.0, 100, 100), 0.0);
        assert_eq!(square_inside(50.0, 50.0, f32::NAN, 100, 100), 0.0);
    }
}
