//! The per-frame sequence, written once: frame → hlac's features → the learnt projection →
//! the angle regressor → the tracker's step → the 22 angles, with what each stage cost.

use std::sync::Arc;
use std::time::{Duration, Instant};

use hand_model::JOINT_COUNT;
use hlac::{FeaturePipeline, FrameView, PipelineConfig};
use som_index::Index;
use tracker::{Estimate, SearchMode, Tracker, TrackerConfig};

use crate::presence::{DistanceScale, Presence, PresenceConfig};
use crate::{EstimatorError, Net, NetScratch, Projection, Regressor, RegressorScratch};

/// The axial scales a first frame tries by default ([`Estimator::set_axial_scales`]): the
/// hand as measured, squashed along its axis to 0.9–0.7 of its length (a turn about the
/// forearm of up to about 45°, or a narrow hand, lengthens it by up to 1/cos 45° ≈ 1.4),
/// and lengthened by 1.1–1.2 (a hand tilted back shortens it).
pub const DEFAULT_AXIAL_SCALES: [f32; 6] = [1.0, 0.9, 0.8, 0.7, 1.1, 1.2];

/// Most axial scales [`Estimator::set_axial_scales`] takes.
pub const MAX_AXIAL_SCALES: usize = 16;

/// Where hlac writes a frame's features: the raw buffer a projection reads, or the query
/// itself when there is none.
fn features_out<'a>(
    raw: &'a mut Vec<f32>,
    query: &'a mut Vec<f32>,
    models: &Models,
) -> &'a mut Vec<f32> {
    if models.projection.is_some() {
        raw
    } else {
        query
    }
}

/// What the per-frame path needs from a database: its index (features of every entry, their
/// 22 angles, the classes), the pipeline configuration its images went through, and the
/// models fitted when it was built. Cheap to clone (shared parts).
#[derive(Clone, Debug)]
pub struct Models {
    /// The layered index searched for every frame; its payloads are the 22 angles.
    pub index: Arc<Index>,
    /// hlac's frame-to-features configuration, exactly as the database's images used it.
    pub pipeline: PipelineConfig,
    /// The learnt map from the pipeline's features to the index's coordinates, if any.
    pub projection: Option<Arc<Projection>>,
    /// The learnt direct estimate of the angles from the index's coordinates, if any.
    pub regressor: Option<Arc<Regressor>>,
    /// The learnt direct estimate of the angles from the working image, if any; it takes
    /// the regressor's place when a frame's working image is at hand.
    pub net: Option<Arc<Net>>,
}

impl Models {
    /// Checks that the parts fit together: the pipeline is valid, the projection (if any)
    /// takes its features, the index holds the resulting coordinates and 22 angles, and the
    /// regressor (if any) maps those coordinates to those angles.
    pub fn check(&self) -> Result<(), EstimatorError> {
        let bad = |m: String| Err(EstimatorError::Config(m));
        self.pipeline.validate()?;
        let computed = self.pipeline.feature_len();
        let query = match &self.projection {
            Some(p) if p.dim_in() != computed => {
                return bad(format!(
                    "the projection takes {} features, the pipeline makes {computed}",
                    p.dim_in()
                ));
            }
            Some(p) => p.dim_out(),
            None => computed,
        };
        if self.index.feature_dim() != query {
            return bad(format!(
                "the index holds {} features per entry, the pipeline and projection make {query}",
                self.index.feature_dim()
            ));
        }
        if self.index.payload_dim() != JOINT_COUNT {
            return bad(format!(
                "the index holds {} values per entry, not the {JOINT_COUNT} joint angles",
                self.index.payload_dim()
            ));
        }
        if let Some(n) = &self.net
            && (n.shape().input != self.pipeline.size || n.outputs() != JOINT_COUNT)
        {
            return bad(format!(
                "the network reads {}×{} images and gives {} values; the pipeline's working \
                 image is {}×{} and a hand has {JOINT_COUNT} angles",
                n.shape().input,
                n.shape().input,
                n.outputs(),
                self.pipeline.size,
                self.pipeline.size
            ));
        }
        if let Some(n) = &self.net
            && n.shape().shading
            && self.pipeline.segment.is_none()
        {
            return bad(
                "the network reads the hand's shading, which only a pipeline with the segment \
                 stage gives"
                    .into(),
            );
        }
        if let Some(r) = &self.regressor
            && (r.dim_in() != query || r.dim_out() != JOINT_COUNT)
        {
            return bad(format!(
                "the regressor maps {} → {} values; the index holds {query} features and \
                 {JOINT_COUNT} angles",
                r.dim_in(),
                r.dim_out()
            ));
        }
        Ok(())
    }

    /// Values per query: the index's coordinates.
    pub fn query_len(&self) -> usize {
        self.index.feature_dim()
    }
}

/// Where the tracker stands after a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum TrackingState {
    /// The first frame after a start or reset: found by a coarse-to-fine search of the whole
    /// database.
    Acquired,
    /// Followed from the previous frame (the neighbour classes of its answer, refined by the
    /// probe).
    Tracking,
    /// A coarse-to-fine search replaced a lost or clearly worse track.
    Reacquired,
    /// No hand in view: the segment stage found no hand-sized object (or, without one, the
    /// features are all zero); see [`FrameEstimate::presence`]. Confidence and match quality
    /// are 0, the angles are not a hand's, the robot applies its lost-hand policy, and the
    /// next frame with a hand is searched as a first frame.
    NoHand,
    /// Something is in view, but its best match is no closer than two unrelated database
    /// entries are to each other ([`DistanceScale::far`]): not a recognisable hand. Treated
    /// as [`TrackingState::NoHand`].
    NoMatch,
}

impl TrackingState {
    /// True when the frame's estimate is a hand's (not [`NoHand`](Self::NoHand) or
    /// [`NoMatch`](Self::NoMatch)).
    pub fn has_hand(self) -> bool {
        !matches!(self, TrackingState::NoHand | TrackingState::NoMatch)
    }
}

/// What each stage of one frame cost (wall time).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StageTimes {
    /// hlac's frame → features (localise, reduce, contour, HLAC, thumbnail).
    pub features: Duration,
    /// The learnt projection to the index's coordinates.
    pub projection: Duration,
    /// The angle regressor.
    pub regressor: Duration,
    /// The tracker's search and blend, and copying out the angles.
    pub search: Duration,
}

impl StageTimes {
    /// Frame → angles.
    pub fn total(&self) -> Duration {
        self.features + self.projection + self.regressor + self.search
    }

    /// Frame → query coordinates (features and projection), µs.
    pub fn features_us(&self) -> f64 {
        (self.features + self.projection).as_secs_f64() * 1e6
    }

    /// Query → angles (regressor and search), µs.
    pub fn search_us(&self) -> f64 {
        (self.regressor + self.search).as_secs_f64() * 1e6
    }

    /// Frame → angles, µs.
    pub fn total_us(&self) -> f64 {
        self.total().as_secs_f64() * 1e6
    }
}

/// The estimate for one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameEstimate {
    /// The 22 joint angles (degrees, CyberGlove order, `hand_model::JOINT_NAMES`): the
    /// tracker's blend of its best candidates and the regressor's estimate, smoothed over
    /// frames (the figure the evaluation measures), within the hand model's joint limits
    /// (`hand_model::JointLimits::default`).
    pub angles: [f32; JOINT_COUNT],
    /// The search's answer: the winning entry and class, the match distance, the ambiguity
    /// `confidence` (1 − distance / distance of the best clearly different candidate), how
    /// it was found.
    pub search: Estimate,
    /// How well the frame matched: the smaller of two readings of the match distance. Against
    /// the database's own distances ([`DistanceScale::quality`]: 1 at the entries' typical
    /// nearest-neighbour distance, 0 at the distance between unrelated entries), and against
    /// the frames before it (1 while at or below the running typical distance, falling as
    /// typical / distance beyond it: 0.5 at twice the typical distance, the tracker's default
    /// loss ratio). Unlike the ambiguity `confidence` (low for a fist, whose entries look
    /// alike), a low value means the frame is unlike the database. 0 without a hand.
    pub match_quality: f32,
    /// Where the tracker stands.
    pub state: TrackingState,
    /// What the segment stage saw (why a frame holds no hand).
    pub presence: Presence,
    /// What each stage cost.
    pub times: StageTimes,
}

/// Frames in, hand estimates out. Owns its buffers (nothing allocates per frame after the
/// first) and the tracker's history: feed it the frames of one camera in order, and
/// [`reset`](Self::reset) it between unrelated images.
#[derive(Debug)]
pub struct Estimator {
    models: Models,
    hlac: FeaturePipeline,
    tracker: Tracker,
    /// hlac's features when a projection follows (empty otherwise: hlac writes the query).
    raw: Vec<f32>,
    query: Vec<f32>,
    direct: Vec<f32>,
    scratch: RegressorScratch,
    net_scratch: NetScratch,
    /// The regressor's estimate when the network's is in `direct`.
    second: Vec<f32>,
    presence: PresenceConfig,
    /// The axial scales a first frame tries ([`Self::set_axial_scales`]).
    axial: Vec<f32>,
    /// The coarse search that scores them.
    axial_probe: som_index::SearchScratch,
    /// The index's own distances, measured once (`None` for a degenerate index).
    scale: Option<DistanceScale>,
    limits: hand_model::JointLimits,
}

impl Estimator {
    /// An estimator for frames matched against `models`, tracking with `config`.
    pub fn new(models: Models, config: TrackerConfig) -> Result<Self, EstimatorError> {
        models.check()?;
        let mut hlac = FeaturePipeline::new(models.pipeline)?;
        // A network of the shading reads the hand's shading as well as its mask.
        hlac.set_shading(models.net.as_ref().is_some_and(|n| n.shape().shading));
        let raw = if models.projection.is_some() {
            vec![0.0; hlac.feature_len()]
        } else {
            Vec::new()
        };
        let query = vec![0.0; models.query_len()];
        let direct = if models.regressor.is_some() || models.net.is_some() {
            vec![0.0; JOINT_COUNT]
        } else {
            Vec::new()
        };
        Ok(Self {
            tracker: Tracker::new(config)?,
            hlac,
            raw,
            query,
            direct,
            scratch: RegressorScratch::default(),
            net_scratch: NetScratch::default(),
            second: Vec::new(),
            presence: PresenceConfig::default(),
            axial: DEFAULT_AXIAL_SCALES.to_vec(),
            axial_probe: som_index::SearchScratch::default(),
            scale: DistanceScale::measure(&models.index),
            limits: hand_model::JointLimits::default(),
            models,
        })
    }

    /// Forgets the history: the next frame is searched coarse-to-fine, as a first frame.
    pub fn reset(&mut self) {
        self.tracker.reset();
    }

    /// Sets the axial scales ([`hlac::FeaturePipeline::set_axial_scale`]) a first frame
    /// tries: the working image's scale comes from the palm's width, which a hand turned
    /// about its forearm, a narrow hand or fingers pressed together make small against the
    /// hand's length, and a tilted one large. A first frame (after [`Self::reset`], or after
    /// a frame without a hand) is read at each scale and searched coarse-to-fine; the scale
    /// whose best match lies nearest is kept for it and for the frames tracked after it.
    /// One scale (or none: `[1]`) reads every frame as measured. With the segment stage
    /// only (other pipelines read one scale). Refused unless every scale is allowed by
    /// [`hlac::FeaturePipeline::set_axial_scale`] and there are at most [`MAX_AXIAL_SCALES`]
    /// (each costs a square's features and a coarse search on a first frame).
    pub fn set_axial_scales(&mut self, scales: &[f32]) -> Result<(), EstimatorError> {
        if scales.len() > MAX_AXIAL_SCALES {
            return Err(EstimatorError::Config(format!(
                "at most {MAX_AXIAL_SCALES} axial scales, not {}",
                scales.len()
            )));
        }
        for &s in scales {
            FeaturePipeline::check_axial_scale(s)?;
        }
        self.axial = if scales.is_empty() {
            vec![1.0]
        } else {
            scales.to_vec()
        };
        if !self.axial.contains(&self.hlac.axial_scale()) {
            self.hlac.set_axial_scale(self.axial[0])?;
        }
        Ok(())
    }

    /// The axial scales a first frame tries.
    pub fn axial_scales(&self) -> &[f32] {
        &self.axial
    }

    /// The axial scale the last frame was read at.
    pub fn axial_scale(&self) -> f32 {
        self.hlac.axial_scale()
    }

    /// On a first frame, reads `frame` at every axial scale and keeps the one whose
    /// coarse-to-fine match is nearest (ties: the earlier); hlac's features (or the raw
    /// features a projection reads) are then that scale's. The mask and the palm are found
    /// once; each further scale only reads the working square again. A frame without a
    /// hand keeps the first scale.
    fn choose_axial(&mut self, frame: FrameView<'_>) -> Result<(), EstimatorError> {
        let mut best: Option<(f32, f32)> = None;
        for i in 0..self.axial.len() {
            let scale = self.axial[i];
            self.hlac.set_axial_scale(scale)?;
            let out = features_out(&mut self.raw, &mut self.query, &self.models);
            if i == 0 {
                self.hlac.features(frame, out)?;
            } else {
                self.hlac.features_again(frame, out)?;
            }
            if out.iter().all(|&v| v == 0.0) {
                // No hand at this scale: nothing to compare.
                continue;
            }
            if let Some(p) = &self.models.projection {
                p.project_into(&self.raw, &mut self.query);
            }
            let hits = self
                .models
                .index
                .search_coarse(&self.query, 1, &mut self.axial_probe)
                .map_err(tracker::TrackerError::from)?;
            if let Some(h) = hits.first()
                && best.is_none_or(|(d, _)| h.distance < d)
            {
                best = Some((h.distance, scale));
            }
        }
        // The loop ends on the last scale: read the chosen one again unless it is that.
        let chosen = best.map_or(self.axial[0], |(_, s)| s);
        if self.axial.last() != Some(&chosen) {
            self.hlac.set_axial_scale(chosen)?;
            let out = features_out(&mut self.raw, &mut self.query, &self.models);
            self.hlac.features_again(frame, out)?;
        }
        Ok(())
    }

    /// Estimates the hand in one frame (any size; grey or colour).
    pub fn estimate<'f>(
        &mut self,
        frame: impl Into<FrameView<'f>>,
    ) -> Result<FrameEstimate, EstimatorError> {
        let frame = frame.into();
        let t0 = Instant::now();
        if self.tracker.frames() == 0
            && self.axial.len() > 1
            && self.models.pipeline.segment.is_some()
        {
            self.choose_axial(frame)?;
        } else {
            let out = features_out(&mut self.raw, &mut self.query, &self.models);
            self.hlac.features(frame, out)?;
        }
        let out = features_out(&mut self.raw, &mut self.query, &self.models);
        let t1 = Instant::now();
        let seen = Presence::of(
            &self.hlac,
            frame.width(),
            frame.height(),
            out,
            &self.presence,
        );
        if let Some(p) = &self.models.projection {
            // Lengths were checked when the estimator was made; hlac never yields NaN.
            p.project_into(&self.raw, &mut self.query);
        }
        let t2 = Instant::now();
        self.search(seen, true, t1 - t0, t2 - t1)
    }

    /// Estimates the hand from a frame's query coordinates (what [`Self::query`] holds after
    /// [`Self::estimate`]; `Models::query_len` values), skipping the features: for replaying
    /// cached features and for timing the search alone.
    pub fn estimate_query(&mut self, query: &[f32]) -> Result<FrameEstimate, EstimatorError> {
        if query.len() != self.query.len() {
            return Err(EstimatorError::Config(format!(
                "a query has {} values, not {}",
                query.len(),
                self.query.len()
            )));
        }
        self.query.copy_from_slice(query);
        let seen = if query.iter().any(|&v| v != 0.0) {
            Presence::Seen
        } else {
            Presence::Empty
        };
        self.search(seen, false, Duration::ZERO, Duration::ZERO)
    }

    /// The direct estimate, tracker step, angles: the second half of every frame. With
    /// `working` the frame's working image is at hand (not for a replayed query), so the
    /// network, if any, gives the direct estimate; otherwise the regressor, if any.
    fn search(
        &mut self,
        seen: Presence,
        working: bool,
        features: Duration,
        projection: Duration,
    ) -> Result<FrameEstimate, EstimatorError> {
        let t2 = Instant::now();
        let direct = match (&self.models.net, &self.models.regressor) {
            (Some(net), regressor) if working => {
                let w = if net.shape().shading {
                    // `Models::check`: the pipeline has the segment stage, so it is there.
                    self.hlac
                        .shading_image()
                        .unwrap_or_else(|| self.hlac.working_image())
                } else {
                    self.hlac.working_image()
                };
                let image = &w.data_packed();
                net.predict(image, &mut self.direct, &mut self.net_scratch)?;
                if let Some(r) = regressor {
                    // Both: their mean (two estimates from different inputs err apart).
                    self.second.resize(JOINT_COUNT, 0.0);
                    r.predict_into(&self.query, &mut self.second, &mut self.scratch)?;
                    for (d, &s) in self.direct.iter_mut().zip(&self.second) {
                        *d = 0.5 * (*d + s);
                    }
                }
                Some(&self.direct[..])
            }
            (_, Some(r)) => {
                r.predict_into(&self.query, &mut self.direct, &mut self.scratch)?;
                Some(&self.direct[..])
            }
            _ => None,
        };
        let t3 = Instant::now();
        let mut search = self.tracker.step(&self.models.index, &self.query, direct)?;
        let mut angles = [0f32; JOINT_COUNT];
        angles.copy_from_slice(&self.tracker.payload()[..JOINT_COUNT]);
        self.limit(&mut angles);
        let t4 = Instant::now();
        let mut match_quality = match self.tracker.typical_distance() {
            Some(typical) if search.distance > typical && search.distance > 0.0 => {
                (typical / search.distance).clamp(0.0, 1.0)
            }
            _ => 1.0,
        };
        let absolute = self.scale.map(|s| s.quality(search.distance));
        match_quality = match_quality.min(absolute.unwrap_or(1.0));
        let state = if !seen.seen() {
            TrackingState::NoHand
        } else if absolute == Some(0.0) {
            TrackingState::NoMatch
        } else {
            match search.mode {
                SearchMode::Initial => TrackingState::Acquired,
                SearchMode::Reacquired => TrackingState::Reacquired,
                SearchMode::Neighbourhood | SearchMode::Refined => TrackingState::Tracking,
            }
        };
        if !state.has_hand() {
            // Nothing to follow: the next hand is searched as a first frame, and what this
            // frame matched is worth nothing.
            self.tracker.reset();
            search.confidence = 0.0;
            match_quality = 0.0;
        }
        Ok(FrameEstimate {
            angles,
            search,
            match_quality,
            state,
            presence: seen,
            times: StageTimes {
                features,
                projection,
                regressor: t3 - t2,
                search: t4 - t3,
            },
        })
    }

    /// Clamps angles into the hand model's limits (the regressor's direct estimate, mixed in,
    /// is not bounded by the entries' payloads); a value that is not a number becomes the
    /// nearest limit to 0.
    fn limit(&self, angles: &mut [f32; JOINT_COUNT]) {
        for ((a, lo), hi) in angles
            .iter_mut()
            .zip(&self.limits.min)
            .zip(&self.limits.max)
        {
            if a.is_nan() {
                *a = 0.0;
            }
            *a = a.max(*lo).min(*hi);
        }
    }

    /// The index's own distances, against which a match is read ([`FrameEstimate::match_quality`]).
    pub fn distance_scale(&self) -> Option<DistanceScale> {
        self.scale
    }

    /// The last frame's query coordinates (the values the index holds for its entries).
    pub fn query(&self) -> &[f32] {
        &self.query
    }

    /// Computes a frame's query coordinates without searching (the tracker is untouched).
    pub fn query_features<'f>(
        &mut self,
        frame: impl Into<FrameView<'f>>,
    ) -> Result<&[f32], EstimatorError> {
        let frame = frame.into();
        match &self.models.projection {
            None => self.hlac.features(frame, &mut self.query)?,
            Some(p) => {
                self.hlac.features(frame, &mut self.raw)?;
                p.project_into(&self.raw, &mut self.query);
            }
        }
        Ok(&self.query)
    }

    /// The direct estimate of the last frame's angles (the network's or the regressor's),
    /// when the models have either.
    pub fn direct(&self) -> Option<&[f32]> {
        (self.models.regressor.is_some() || self.models.net.is_some()).then_some(&self.direct[..])
    }

    /// The models.
    pub fn models(&self) -> &Models {
        &self.models
    }

    /// The index searched.
    pub fn index(&self) -> &Index {
        &self.models.index
    }

    /// hlac's pipeline: its configuration and the last frame's working and contour images
    /// and located object.
    pub fn hlac(&self) -> &FeaturePipeline {
        &self.hlac
    }

    /// The tracker (its running typical distance, re-acquisitions, last search's work).
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{NetConfig, NetShape};
    use som_index::IndexConfig;

    /// A small index of rectangles (the crate README's), on `pipeline`.
    fn index_on(pipeline: PipelineConfig) -> Index {
        let mut hlac = FeaturePipeline::new(pipeline).unwrap();
        let (mut features, mut angles) = (Vec::new(), Vec::new());
        for width in (20..220).step_by(8) {
            let mut frame = vec![10u8; 320 * 240];
            for y in 60..180 {
                for x in 160 - width / 2..160 + width / 2 {
                    frame[y * 320 + x] = 220;
                }
            }
            let mut f = vec![0f32; hlac.feature_len()];
            hlac.features(hlac::GrayView::new(&frame, 320, 240).unwrap(), &mut f)
                .unwrap();
            features.extend(f);
            angles.extend([width as f32 / 4.0; JOINT_COUNT]);
        }
        let dim = hlac.feature_len();
        Index::build(
            &features,
            dim,
            &angles,
            JOINT_COUNT,
            &IndexConfig::default(),
        )
        .unwrap()
    }

    /// A network (of the shading or not) fitted for one epoch on two blank images.
    fn net(shading: bool) -> Arc<Net> {
        let config = NetConfig {
            shape: NetShape {
                shading,
                ..NetShape::default()
            },
            epochs: 1,
            ..NetConfig::default()
        };
        let images = vec![0u8; 2 * 64 * 64];
        Arc::new(Net::fit(&images, &[10.0; 2 * JOINT_COUNT], &config).unwrap())
    }

    #[test]
    fn a_network_of_the_shading_needs_the_segment_stage() {
        let pipeline = PipelineConfig::default();
        assert!(pipeline.segment.is_none());
        let models = |net| Models {
            index: Arc::new(index_on(pipeline)),
            pipeline,
            projection: None,
            regressor: None,
            net: Some(net),
        };
        // A mask network reads this pipeline's working image; a shading network cannot.
        assert!(Estimator::new(models(net(false)), TrackerConfig::default()).is_ok());
        let err = Estimator::new(models(net(true)), TrackerConfig::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("shading"), "{err}");
    }
}
