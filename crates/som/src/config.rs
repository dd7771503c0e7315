//! Hyper-parameters: an unchecked builder that [`SomConfigBuilder::check`]s into a validated
//! [`SomConfig`] (the linfa pattern), so a bad value is an error before any training starts.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// How the class representatives start.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Initialisation {
    /// Representatives start at distinct data items chosen by the seeded RNG. Converges in a
    /// few epochs; the default.
    #[default]
    DataSamples,
    /// The paper's start: uniform random numbers in [0, 1] (in the scaled training space).
    /// Many classes then win no data and die in the first self-extinction.
    Uniform,
}

/// Unchecked hyper-parameters; every setter takes and returns `self`. Call
/// [`check`](Self::check) to obtain a [`SomConfig`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SomConfigBuilder {
    /// Ideal number of items per class (the paper: 10).
    pub ideal_class_size: usize,
    /// Learning rate of the winner class in eq. (3).
    pub winner_rate: f32,
    /// Learning rate of the winner's neighbour classes in eq. (3).
    pub neighbour_rate: f32,
    /// Number of neighbour classes (nearest in payload space; the paper: 8).
    pub neighbour_count: usize,
    /// Maximum epochs (passes over the data) per self-organisation round.
    pub max_epochs: usize,
    /// Convergence: a round stops once no representative moved, during an epoch, more than
    /// this fraction of the mean distance between an item and its winner.
    pub tolerance: f32,
    /// Maximum rounds of self-organisation followed by self-multiplication and self-extinction.
    pub max_rounds: usize,
    /// Seed of every random choice.
    pub seed: u64,
    /// How the representatives start.
    pub initialisation: Initialisation,
}

impl Default for SomConfigBuilder {
    fn default() -> Self {
        Self {
            ideal_class_size: 10,
            winner_rate: 0.01,
            neighbour_rate: 0.0001,
            neighbour_count: 8,
            max_epochs: 6,
            tolerance: 0.01,
            max_rounds: 3,
            seed: 0,
            initialisation: Initialisation::DataSamples,
        }
    }
}

impl SomConfigBuilder {
    /// The defaults (see [`SomConfig::default`]).
    pub fn new() -> Self {
        Self::default()
    }
    /// Sets the ideal class size.
    pub fn ideal_class_size(mut self, n: usize) -> Self {
        self.ideal_class_size = n;
        self
    }
    /// Sets the winner learning rate.
    pub fn winner_rate(mut self, r: f32) -> Self {
        self.winner_rate = r;
        self
    }
    /// Sets the neighbour learning rate.
    pub fn neighbour_rate(mut self, r: f32) -> Self {
        self.neighbour_rate = r;
        self
    }
    /// Sets the neighbour class count k.
    pub fn neighbour_count(mut self, k: usize) -> Self {
        self.neighbour_count = k;
        self
    }
    /// Sets the maximum epochs per round.
    pub fn max_epochs(mut self, n: usize) -> Self {
        self.max_epochs = n;
        self
    }
    /// Sets the convergence tolerance.
    pub fn tolerance(mut self, t: f32) -> Self {
        self.tolerance = t;
        self
    }
    /// Sets the maximum number of self-multiplication/self-extinction rounds.
    pub fn max_rounds(mut self, n: usize) -> Self {
        self.max_rounds = n;
        self
    }
    /// Sets the seed.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// Sets the initialisation.
    pub fn initialisation(mut self, init: Initialisation) -> Self {
        self.initialisation = init;
        self
    }

    /// Validates every value.
    pub fn check(self) -> Result<SomConfig, ConfigError> {
        if self.ideal_class_size < 1 {
            return Err(ConfigError::ClassSize(self.ideal_class_size));
        }
        if !(self.winner_rate.is_finite() && self.winner_rate > 0.0 && self.winner_rate <= 1.0) {
            return Err(ConfigError::WinnerRate(self.winner_rate));
        }
        if !(self.neighbour_rate.is_finite()
            && self.neighbour_rate >= 0.0
            && self.neighbour_rate <= self.winner_rate)
        {
            return Err(ConfigError::NeighbourRate {
                rate: self.neighbour_rate,
                winner: self.winner_rate,
            });
        }
        if self.neighbour_count < 1 {
            return Err(ConfigError::NeighbourCount(self.neighbour_count));
        }
        if self.max_epochs < 1 {
            return Err(ConfigError::Epochs(self.max_epochs));
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(ConfigError::Tolerance(self.tolerance));
        }
        Ok(SomConfig { p: self })
    }
}

/// Validated hyper-parameters. [`SomConfig::default`] is the paper's reading in
/// `docs/som-index.md`: ideal class size 10, winner rate 0.01, neighbour rate 0.0001, k = 8.
#[derive(Clone, Debug, PartialEq, Serialize, Default)]
pub struct SomConfig {
    p: SomConfigBuilder,
}

impl<'de> Deserialize<'de> for SomConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let p = SomConfigBuilder::deserialize(d)?;
        p.check().map_err(serde::de::Error::custom)
    }
}

impl SomConfig {
    /// An unchecked builder holding the defaults.
    pub fn builder() -> SomConfigBuilder {
        SomConfigBuilder::default()
    }
    /// Back to an unchecked builder, to change a value.
    pub fn to_builder(&self) -> SomConfigBuilder {
        self.p.clone()
    }
    /// Ideal items per class.
    pub fn ideal_class_size(&self) -> usize {
        self.p.ideal_class_size
    }
    /// Winner learning rate.
    pub fn winner_rate(&self) -> f32 {
        self.p.winner_rate
    }
    /// Neighbour learning rate.
    pub fn neighbour_rate(&self) -> f32 {
        self.p.neighbour_rate
    }
    /// Neighbour class count k.
    pub fn neighbour_count(&self) -> usize {
        self.p.neighbour_count
    }
    /// Maximum epochs per round.
    pub fn max_epochs(&self) -> usize {
        self.p.max_epochs
    }
    /// Convergence tolerance.
    pub fn tolerance(&self) -> f32 {
        self.p.tolerance
    }
    /// Maximum self-multiplication/self-extinction rounds.
    pub fn max_rounds(&self) -> usize {
        self.p.max_rounds
    }
    /// Seed.
    pub fn seed(&self) -> u64 {
        self.p.seed
    }
    /// Initialisation.
    pub fn initialisation(&self) -> Initialisation {
        self.p.initialisation
    }
    /// The size range every class holds after training: `(min, max)` with
    /// `min = floor(ideal / 2) + 1` (more than half the ideal) and `max = floor(1.5 × ideal)`.
    pub fn size_range(&self) -> (usize, usize) {
        size_range(self.p.ideal_class_size)
    }
}

/// `(min, max)` class sizes for an ideal size: more than 0.5× and at most 1.5× the ideal
/// (the paper removes classes holding no more than half the ideal and splits those above 1.5×).
pub fn size_range(ideal: usize) -> (usize, usize) {
    (ideal / 2 + 1, (3 * ideal) / 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_the_papers_reading() {
        let c = SomConfig::builder().check().unwrap();
        assert_eq!(c, SomConfig::default());
        assert_eq!(c.ideal_class_size(), 10);
        assert_eq!(c.winner_rate(), 0.01);
        assert_eq!(c.neighbour_rate(), 0.0001);
        assert_eq!(c.neighbour_count(), 8);
        assert_eq!(c.size_range(), (6, 15));
    }

    #[test]
    fn bad_values_are_errors() {
        let b = SomConfig::builder;
        assert_eq!(
            b().ideal_class_size(0).check(),
            Err(ConfigError::ClassSize(0))
        );
        assert_eq!(
            b().winner_rate(0.0).check(),
            Err(ConfigError::WinnerRate(0.0))
        );
        assert_eq!(
            b().winner_rate(1.5).check(),
            Err(ConfigError::WinnerRate(1.5))
        );
        assert!(matches!(
            b().winner_rate(f32::NAN).check(),
            Err(ConfigError::WinnerRate(_))
        ));
        // The paper's literal values (winner 0.0001, neighbours 0.01) contradict its own text.
        assert!(matches!(
            b().winner_rate(0.0001).neighbour_rate(0.01).check(),
            Err(ConfigError::NeighbourRate { .. })
        ));
        assert!(matches!(
            b().neighbour_rate(-1.0).check(),
            Err(ConfigError::NeighbourRate { .. })
        ));
        assert_eq!(
            b().neighbour_count(0).check(),
            Err(ConfigError::NeighbourCount(0))
        );
        assert_eq!(b().max_epochs(0).check(), Err(ConfigError::Epochs(0)));
        assert!(matches!(
            b().tolerance(f32::INFINITY).check(),
            Err(ConfigError::Tolerance(_))
        ));
    }

    #[test]
    fn size_ranges_are_non_empty_and_halves_of_an_overfull_class_fit() {
        for ideal in 1..200 {
            let (lo, hi) = size_range(ideal);
            assert!(lo <= ideal && ideal <= hi, "ideal {ideal}");
            // Splitting a class of hi + 1 items in two halves keeps both halves >= lo.
            assert!(hi.div_ceil(2) >= lo, "ideal {ideal}");
        }
    }
}
