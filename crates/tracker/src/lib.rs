#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

use serde::{Deserialize, Serialize};
use som_index::{ClassId, EntryId, Hit, Index, IndexError, SearchScratch, SearchWork};

/// How the tracker searches. All counts are fixed, so every frame costs the same.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackerConfig {
    /// Candidates kept from each search (the best first; the rest feed the ambiguity measure).
    pub candidates: usize,
    /// Run a coarse-to-fine probe every this many frames (1 = every frame, which keeps the
    /// per-frame work constant and re-acquires within one frame; 0 = only on detected loss).
    pub probe_every: usize,
    /// Tracking is declared lost when the neighbourhood's best distance exceeds this multiple of
    /// the running typical distance; a coarse-to-fine search then re-acquires.
    pub loss_ratio: f32,
    /// Weight of the newest frame in the running typical distance (exponential average).
    pub typical_weight: f32,
    /// Frames after a reset during which the typical distance is only learnt, not used to
    /// declare a loss.
    pub warmup_frames: u64,
    /// Two payloads are "clearly different" when their RMS difference per component exceeds
    /// this (degrees for hand angles); used by the ambiguity measure.
    pub different_payload_rms: f32,
    /// A probe's winner replaces the neighbourhood's only when its distance is below this
    /// fraction of the neighbourhood's best (hysteresis against flicker).
    pub switch_ratio: f32,
    /// The output payload is the distance-weighted mean (weights 1/distance) of the best this
    /// many candidates; 1 gives the nearest entry's payload unchanged. Default 8 (the best of
    /// 4, 8 and 16 when measured; docs/accuracy.md).
    pub blend: usize,
    /// Most probe classes outside the neighbourhood read per frame (see
    /// [`Index::search_tracked_within`]); 0 (the default) = no bound. A bound caps the frames
    /// whose probe lands far from the tracked classes (re-acquisitions), which read the most
    /// entries, mostly from cold memory, at a small cost in accuracy (measured in
    /// docs/accuracy.md).
    #[serde(default = "default_probe_budget")]
    pub probe_budget: usize,
    /// Between periodic probes, also probe a frame whose neighbourhood best distance exceeds
    /// this multiple of the running typical distance (a loss suspected, well before
    /// [`Self::loss_ratio`] declares one); 0 (the default) never does. With
    /// `probe_every = 0` the probe then runs only on suspect frames, which saves its cost on
    /// the frames the neighbourhood already matches well (measured in docs/accuracy.md).
    #[serde(default)]
    pub probe_suspect: f32,
    /// Weight of the newest frame's blended payload in the output (exponential smoothing
    /// over frames); 1 answers each frame on its own. The first frame and re-acquisitions
    /// restart it, so a jump is followed at once. The errors it removes are excursions to
    /// other entries lasting a frame or two, which smoothing halves, at a lag of about one
    /// frame on smooth motion (docs/accuracy.md).
    #[serde(default = "default_smoothing")]
    pub smoothing: f32,
    /// Weight of a direct estimate of the payload, when the caller passes one to
    /// [`Tracker::step`] (the database's learnt regressor), in each frame's answer before
    /// the smoothing: `(1 − w) · neighbours' blend + w · direct`. The two make errors of
    /// different kinds (the neighbours jump between look-alike entries, the regressor
    /// interpolates), so their mean beats either (docs/accuracy.md). 0 ignores it.
    #[serde(default = "default_direct_weight")]
    pub direct_weight: f32,
    /// With a direct estimate, the candidates the blend takes are chosen, and weighted, by
    /// their feature distance and by how far their payload lies from the direct estimate:
    /// a candidate's weight `1/distance` is multiplied by `exp(−m / (2 · guide_rms²))`,
    /// where `m` is the mean squared difference of its payload from the direct estimate
    /// (per component), and the `blend` heaviest of all candidates are blended. Look-alike
    /// entries whose features match but whose angles disagree with the direct estimate
    /// (one finger flexed instead of extended) then drop out. 0 turns it off (the `blend`
    /// nearest, weighted by distance alone). Default 10 (the payload's units, degrees:
    /// docs/accuracy.md).
    #[serde(default = "default_guide_rms")]
    pub guide_rms: f32,
}

/// [`TrackerConfig::guide_rms`]'s default.
fn default_guide_rms() -> f32 {
    10.0
}

/// [`TrackerConfig::direct_weight`]'s default.
fn default_direct_weight() -> f32 {
    0.5
}

/// [`TrackerConfig::smoothing`]'s default.
fn default_smoothing() -> f32 {
    0.5
}

/// [`TrackerConfig::probe_budget`]'s default.
fn default_probe_budget() -> usize {
    PROBE_BUDGET
}

/// Default probe budget: none (the unbounded probe is the more accurate).
const PROBE_BUDGET: usize = 0;

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            candidates: 16,
            probe_every: 1,
            loss_ratio: 2.0,
            typical_weight: 0.05,
            warmup_frames: 5,
            different_payload_rms: 10.0,
            switch_ratio: 1.0,
            blend: 8,
            probe_budget: PROBE_BUDGET,
            probe_suspect: 0.0,
            smoothing: default_smoothing(),
            direct_weight: default_direct_weight(),
            guide_rms: default_guide_rms(),
        }
    }
}

/// Errors of the tracker.
#[derive(Debug, thiserror::Error)]
pub enum TrackerError {
    /// The configuration is invalid.
    #[error("invalid tracker configuration: {0}")]
    Config(String),
    /// The index refused a query (wrong dimension, NaN, ...).
    #[error("search failed: {0}")]
    Index(#[from] IndexError),
    /// The index returned no candidate (an empty database).
    #[error("the database returned no candidate")]
    Empty,
}

/// How the answer of a frame was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SearchMode {
    /// First frame (or after `reset`): coarse-to-fine over the whole database.
    Initial,
    /// The neighbour classes of the previous winner.
    Neighbourhood,
    /// A coarse-to-fine probe found a better match outside the neighbourhood, with a payload
    /// close to the neighbourhood's answer (the track continues, refined).
    Refined,
    /// A coarse-to-fine probe found a better match with a clearly different payload, or after a
    /// detected loss: a re-acquisition.
    Reacquired,
}

/// The answer for one frame. The payload is `index.payload(estimate.entry)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The winning database entry.
    pub entry: EntryId,
    /// Its bottom class (the next frame searches its neighbourhood).
    pub class: ClassId,
    /// Squared feature distance of the winner.
    pub distance: f32,
    /// Distance of the best candidate whose payload is clearly different, if any was seen.
    pub rival_distance: Option<f32>,
    /// 1 − distance / rival_distance in [0, 1]: 0 = ambiguous (a clearly different answer fits
    /// as well), 1 = unambiguous (no clearly different candidate seen).
    pub confidence: f32,
    /// True when the frame's answer came from a coarse-to-fine re-acquisition.
    pub reacquired: bool,
    /// True when the neighbourhood's best distance was far worse than the running typical one.
    pub loss_detected: bool,
    /// How the answer was found.
    pub mode: SearchMode,
}

/// Follows a target through an [`Index`] frame by frame. Owns every buffer it needs: no
/// allocation per frame after the first.
#[derive(Debug)]
pub struct Tracker {
    config: TrackerConfig,
    local: SearchScratch,
    probe: SearchScratch,
    kept: Vec<Hit>,
    blender: Blender,
    previous: Option<ClassId>,
    typical: Option<f32>,
    frames: u64,
    reacquisitions: u64,
    work: SearchWork,
}

impl Tracker {
    /// A tracker with the given configuration.
    pub fn new(config: TrackerConfig) -> Result<Self, TrackerError> {
        if config.blend == 0 || config.blend > config.candidates {
            return Err(TrackerError::Config(
                "blend must lie in 1..=candidates".into(),
            ));
        }
        if config.candidates == 0 {
            return Err(TrackerError::Config("candidates must be at least 1".into()));
        }
        if !(config.loss_ratio.is_finite() && config.loss_ratio > 1.0) {
            return Err(TrackerError::Config(
                "loss_ratio must be finite and > 1".into(),
            ));
        }
        if !(config.typical_weight > 0.0 && config.typical_weight <= 1.0) {
            return Err(TrackerError::Config(
                "typical_weight must lie in (0, 1]".into(),
            ));
        }
        if !(config.different_payload_rms.is_finite() && config.different_payload_rms >= 0.0) {
            return Err(TrackerError::Config(
                "different_payload_rms must be finite and >= 0".into(),
            ));
        }
        if !(config.switch_ratio.is_finite()
            && config.switch_ratio > 0.0
            && config.switch_ratio <= 1.0)
        {
            return Err(TrackerError::Config(
                "switch_ratio must lie in (0, 1]".into(),
            ));
        }
        if !(config.probe_suspect.is_finite() && config.probe_suspect >= 0.0) {
            return Err(TrackerError::Config(
                "probe_suspect must be finite and >= 0".into(),
            ));
        }
        let blender = Blender::new(config.blend, config.smoothing)?
            .with_direct_weight(config.direct_weight)?
            .with_guide(config.guide_rms)?;
        let kept = Vec::with_capacity(2 * config.candidates);
        Ok(Self {
            config,
            local: SearchScratch::new(),
            probe: SearchScratch::new(),
            kept,
            blender,
            previous: None,
            typical: None,
            frames: 0,
            reacquisitions: 0,
            work: SearchWork::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// Forgets the history: the next frame is searched coarse-to-fine.
    pub fn reset(&mut self) {
        self.previous = None;
        self.blender.reset();
        self.typical = None;
        self.frames = 0;
    }

    /// Frames stepped since the last reset.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The payload answered for the last frame: the blend of the best candidates (the
    /// winner's payload when `blend` is 1), smoothed over frames by
    /// [`TrackerConfig::smoothing`]; empty before the first frame.
    pub fn payload(&self) -> &[f32] {
        self.blender.output()
    }

    /// Re-acquisitions since the tracker was made.
    pub fn reacquisitions(&self) -> u64 {
        self.reacquisitions
    }

    /// What the last step's searches read (representatives, classes, entries): bounded by
    /// the configuration and the index's class sizes, whatever the frame.
    pub fn last_work(&self) -> SearchWork {
        self.work
    }

    /// The running typical match distance, once there is one.
    pub fn typical_distance(&self) -> Option<f32> {
        self.typical
    }

    /// Finds the entry for one frame's features (`index.feature_dim()` values). `direct`, if
    /// given, is a direct estimate of this frame's payload (`index.payload_dim()` values, e.g.
    /// the database's learnt regressor on the same features), mixed into the output with
    /// [`TrackerConfig::direct_weight`]; the search, the winner and the re-acquisitions do
    /// not depend on it.
    pub fn step(
        &mut self,
        index: &Index,
        features: &[f32],
        direct: Option<&[f32]>,
    ) -> Result<Estimate, TrackerError> {
        if let Some(d) = direct
            && d.len() != index.payload_dim()
        {
            return Err(TrackerError::Config(format!(
                "the direct estimate has {} values, the payload {}",
                d.len(),
                index.payload_dim()
            )));
        }
        let k = self.config.candidates;
        self.kept.clear();
        // Which scratch buffers the searches of this frame used (for `last_work`).
        let (mut used_local, mut used_probe) = (false, false);
        let (mode, loss_detected) = match self.previous {
            None => {
                let hits = index.search_coarse(features, k, &mut self.probe)?;
                self.kept.extend_from_slice(hits);
                used_probe = true;
                (SearchMode::Initial, false)
            }
            Some(prev) => {
                let periodic = self.config.probe_every > 0
                    && self.frames % self.config.probe_every as u64 == 0;
                // A periodic probe runs in the same pass as the neighbourhood search (classes
                // both cover are read once); otherwise the probe only runs on a loss.
                let mut probe_hits: Option<&[Hit]> = None;
                used_local = true;
                if periodic {
                    let budget = match self.config.probe_budget {
                        0 => usize::MAX,
                        b => b,
                    };
                    let (local, probe) =
                        index.search_tracked_within(features, prev, k, budget, &mut self.local)?;
                    self.kept.extend_from_slice(local);
                    probe_hits = Some(probe);
                } else {
                    let local = index.search_neighbourhood(features, prev, k, &mut self.local)?;
                    self.kept.extend_from_slice(local);
                }
                let local_best = self
                    .kept
                    .first()
                    .map(|h| h.distance)
                    .unwrap_or(f32::INFINITY);
                let warm = self.frames >= self.config.warmup_frames;
                let beyond = |ratio: f32| {
                    self.typical
                        .is_some_and(|t| local_best > ratio * t.max(f32::MIN_POSITIVE))
                };
                let lost = warm && beyond(self.config.loss_ratio);
                // While warming up the typical distance is not yet a scale: probe every frame.
                let suspect =
                    self.config.probe_suspect > 0.0 && (!warm || beyond(self.config.probe_suspect));
                let mut mode = SearchMode::Neighbourhood;
                if lost || periodic || suspect {
                    let probe = match probe_hits {
                        Some(p) => p,
                        None => {
                            used_probe = true;
                            index.search_coarse(features, k, &mut self.probe)?
                        }
                    };
                    let probe_best = probe.first().map(|h| h.distance).unwrap_or(f32::INFINITY);
                    let wins = if lost {
                        probe_best < local_best
                    } else {
                        probe_best < self.config.switch_ratio * local_best
                    };
                    let local_winner = self.kept.first().map(|h| h.entry);
                    if let (true, Some(p), Some(l)) = (wins, probe.first(), local_winner) {
                        if p.entry != l {
                            let far = payload_far(
                                index.payload(p.entry),
                                index.payload(l),
                                self.config.different_payload_rms,
                            );
                            mode = if lost || far {
                                SearchMode::Reacquired
                            } else {
                                SearchMode::Refined
                            };
                        }
                    }
                    merge(&mut self.kept, probe, 2 * k);
                    if !wins {
                        // Keep the neighbourhood's winner first (hysteresis).
                        promote_best_local(&mut self.kept, local_best);
                    }
                }
                (mode, lost)
            }
        };
        self.work = SearchWork::default();
        for (used, scratch) in [(used_local, &self.local), (used_probe, &self.probe)] {
            if used {
                let w = scratch.work();
                self.work.representatives += w.representatives;
                self.work.classes += w.classes;
                self.work.entries += w.entries;
            }
        }
        let best = *self.kept.first().ok_or(TrackerError::Empty)?;
        let rival = self.rival(index, &best);
        let confidence = match rival {
            Some(r) if r > 0.0 => (1.0 - best.distance / r).clamp(0.0, 1.0),
            Some(_) => 0.0,
            None => 1.0,
        };
        let reacquired = mode == SearchMode::Reacquired;
        self.blender.update(
            index,
            &self.kept,
            mode == SearchMode::Initial || reacquired,
            direct,
        );
        if reacquired {
            self.reacquisitions += 1;
        }
        let w = self.config.typical_weight;
        // Loss frames do not feed the typical distance, so one bad frame does not raise it.
        if !loss_detected || reacquired {
            self.typical = Some(match self.typical {
                None => best.distance,
                // Faster learning while warming up, so the first frames set the scale.
                Some(t) if self.frames < self.config.warmup_frames => {
                    let n = self.frames as f32 + 1.0;
                    t + (best.distance - t) / n
                }
                Some(t) => (1.0 - w) * t + w * best.distance,
            });
        }
        self.previous = Some(best.class);
        self.frames += 1;
        Ok(Estimate {
            entry: best.entry,
            class: best.class,
            distance: best.distance,
            rival_distance: rival,
            confidence,
            reacquired,
            loss_detected,
            mode,
        })
    }

    /// The best kept candidate whose payload differs clearly from the winner's.
    fn rival(&self, index: &Index, best: &Hit) -> Option<f32> {
        let a = index.payload(best.entry);
        let limit = self.config.different_payload_rms;
        self.kept
            .iter()
            .skip(1)
            .find_map(|h| payload_far(a, index.payload(h.entry), limit).then_some(h.distance))
    }
}

/// The tracker's estimator on its own: the distance-weighted mean payload (weights
/// 1/distance) of the best `blend` hits of a frame, smoothed over frames. The tracker feeds it
/// its candidates; fed the hits of an exhaustive search instead, it gives the answer the
/// tracker would give if its search were exact (the evaluation's measure of what the
/// restricted search costs). No allocation after the first frame.
#[derive(Clone, Debug)]
pub struct Blender {
    blend: usize,
    smoothing: f32,
    direct_weight: f32,
    guide_rms: f32,
    blended: Vec<f32>,
    output: Vec<f32>,
    /// (weight, hit) of the guided blend's candidates.
    weighted: Vec<(f32, usize)>,
}

impl Blender {
    /// Blends the best `blend` (≥ 1) hits; `smoothing` in (0, 1] is the newest frame's weight
    /// ([`TrackerConfig::blend`], [`TrackerConfig::smoothing`]).
    pub fn new(blend: usize, smoothing: f32) -> Result<Self, TrackerError> {
        if blend == 0 {
            return Err(TrackerError::Config("blend must be at least 1".into()));
        }
        if !(smoothing > 0.0 && smoothing <= 1.0) {
            return Err(TrackerError::Config("smoothing must lie in (0, 1]".into()));
        }
        Ok(Self {
            blend,
            smoothing,
            direct_weight: 0.0,
            guide_rms: 0.0,
            blended: Vec::new(),
            output: Vec::new(),
            weighted: Vec::new(),
        })
    }

    /// Sets the weight in [0, 1] of the direct estimates passed to [`Self::update`]
    /// ([`TrackerConfig::direct_weight`]; 0 until set).
    pub fn with_direct_weight(mut self, weight: f32) -> Result<Self, TrackerError> {
        if !(0.0..=1.0).contains(&weight) {
            return Err(TrackerError::Config(
                "direct_weight must lie in [0, 1]".into(),
            ));
        }
        self.direct_weight = weight;
        Ok(self)
    }

    /// Sets [`TrackerConfig::guide_rms`] (finite, ≥ 0; 0, the default here, turns the
    /// guidance off).
    pub fn with_guide(mut self, rms: f32) -> Result<Self, TrackerError> {
        if !(rms.is_finite() && rms >= 0.0) {
            return Err(TrackerError::Config(
                "guide_rms must be finite and >= 0".into(),
            ));
        }
        self.guide_rms = rms;
        Ok(self)
    }

    /// Takes one frame's hits (sorted, best first; distances ≥ 0). `restart` drops the
    /// history (a first frame, a re-acquisition), so a jump is followed at once. `direct`, a
    /// direct estimate of the frame's payload, is mixed into the blend with the direct weight
    /// before the smoothing (ignored unless it has `index.payload_dim()` values). No hits
    /// leave the output unchanged.
    pub fn update(&mut self, index: &Index, hits: &[Hit], restart: bool, direct: Option<&[f32]>) {
        let Some(first) = hits.first() else {
            return;
        };
        let dim = index.payload_dim();
        // Sized once (the first frame): no allocation afterwards.
        self.blended.resize(dim, 0.0);
        let direct = direct.filter(|d| d.len() == dim);
        let n = self.blend.min(hits.len());
        let floor = 1e-6 * (1.0 + first.distance);
        if let Some(d) = direct.filter(|_| self.guide_rms > 0.0) {
            // Guided: every hit weighted by its distance and its agreement with `d`.
            let scale = -0.5 / (self.guide_rms * self.guide_rms * dim.max(1) as f32);
            self.weighted.clear();
            for (i, h) in hits.iter().enumerate() {
                let m = squared_difference(index.payload(h.entry), d);
                // In logarithms, so far-off candidates compare instead of all underflowing.
                self.weighted
                    .push((scale * m - h.distance.max(floor).ln(), i));
            }
            // Heaviest first; ties (and NaN, which cannot arise from finite inputs) by rank.
            self.weighted
                .sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            let top = self.weighted[0].0;
            let chosen = self.weighted[..n]
                .iter()
                .map(|&(lw, i)| ((lw - top).exp(), &hits[i]));
            weighted_mean(&mut self.blended, index, chosen);
        } else if n <= 1 {
            self.blended.copy_from_slice(index.payload(first.entry));
        } else {
            let nearest = hits[..n].iter().map(|h| (1.0 / h.distance.max(floor), h));
            weighted_mean(&mut self.blended, index, nearest);
        }
        if let Some(d) = direct
            && self.direct_weight > 0.0
        {
            let w = self.direct_weight;
            for (o, &v) in self.blended.iter_mut().zip(d) {
                *o += w * (v - *o);
            }
        }
        let a = self.smoothing;
        if restart || a >= 1.0 || self.output.len() != dim {
            self.output.resize(dim, 0.0);
            self.output.copy_from_slice(&self.blended);
        } else {
            for (o, b) in self.output.iter_mut().zip(&self.blended) {
                *o += a * (b - *o);
            }
        }
    }

    /// The last output; empty before the first frame and after [`Self::reset`].
    pub fn output(&self) -> &[f32] {
        &self.output
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.output.clear();
    }
}

/// Writes into `out` the mean of the hits' payloads under their weights (all > 0).
fn weighted_mean<'h>(out: &mut [f32], index: &Index, hits: impl Iterator<Item = (f32, &'h Hit)>) {
    out.iter_mut().for_each(|v| *v = 0.0);
    let mut total = 0.0f32;
    for (w, h) in hits {
        total += w;
        for (o, p) in out.iter_mut().zip(index.payload(h.entry)) {
            *o += w * p;
        }
    }
    out.iter_mut().for_each(|v| *v /= total);
}

/// True when two payloads differ by more than `rms` per component (root mean square): the
/// tracker's test of "clearly different" answers ([`TrackerConfig::different_payload_rms`]).
pub fn payload_far(a: &[f32], b: &[f32], rms: f32) -> bool {
    squared_difference(a, b) > rms * rms * a.len().max(1) as f32
}

/// The sum of the squared differences of two payloads.
fn squared_difference(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Merges `extra` (sorted) into `kept` (sorted), dropping duplicate entries, keeping at most
/// `cap` hits, without allocating (capacity reserved at construction).
fn merge(kept: &mut Vec<Hit>, extra: &[Hit], cap: usize) {
    for h in extra {
        if kept.iter().any(|k| k.entry == h.entry) {
            continue;
        }
        let pos = kept
            .iter()
            .position(|k| h.distance < k.distance)
            .unwrap_or(kept.len());
        if pos >= cap {
            continue;
        }
        if kept.len() == cap {
            kept.pop();
        }
        kept.insert(pos, *h);
    }
}

/// Moves the neighbourhood's best hit (distance `local_best`) back to the front.
fn promote_best_local(kept: &mut [Hit], local_best: f32) {
    if let Some(pos) = kept.iter().position(|h| h.distance == local_best) {
        kept[..=pos].rotate_right(1);
    }
}
