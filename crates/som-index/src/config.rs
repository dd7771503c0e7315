//! Index hyper-parameters: an unchecked [`IndexConfigBuilder`] that [`check`](IndexConfigBuilder::check)s
//! into a validated [`IndexConfig`].

use serde::{Deserialize, Serialize};
use som::{SomConfig, SomConfigBuilder};

use crate::error::IndexError;

/// Unchecked index hyper-parameters. Setters take and return `self`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IndexConfigBuilder {
    /// Ideal entries per bottom class (the paper: 10).
    pub class_size: usize,
    /// Ideal fan-out of each upper layer, top first (the paper's "5, 10 and 10" read as: top
    /// classes hold ≈ 5 classes, the middle ≈ 10, bottom classes ≈ 10 entries): `[5, 10]`.
    /// Empty: a single layer of bottom classes.
    pub layer_fanouts: Vec<usize>,
    /// Neighbour classes per class (nearest in payload space; the paper: 8).
    pub neighbour_count: usize,
    /// Eq. (3) learning rate of the winner.
    pub winner_rate: f32,
    /// Eq. (3) learning rate of the winner's neighbours.
    pub neighbour_rate: f32,
    /// Maximum epochs per self-organisation round.
    pub max_epochs: usize,
    /// Convergence tolerance (largest representative movement per epoch, scaled space).
    pub tolerance: f32,
    /// Maximum self-multiplication/self-extinction rounds.
    pub max_rounds: usize,
    /// Seed of all random choices.
    pub seed: u64,
    /// Coarse-to-fine search: classes kept per upper layer while descending.
    pub beam: usize,
    /// Coarse-to-fine search: bottom classes whose members and neighbour classes' members are
    /// scanned.
    pub bottom_beam: usize,
}

impl Default for IndexConfigBuilder {
    fn default() -> Self {
        let s = SomConfigBuilder::default();
        Self {
            class_size: 10,
            layer_fanouts: vec![5, 10],
            neighbour_count: 8,
            winner_rate: s.winner_rate,
            neighbour_rate: s.neighbour_rate,
            max_epochs: s.max_epochs,
            tolerance: s.tolerance,
            max_rounds: s.max_rounds,
            seed: 0,
            beam: 4,
            bottom_beam: 2,
        }
    }
}

macro_rules! setter {
    ($name:ident, $t:ty, $doc:literal) => {
        #[doc = $doc]
        pub fn $name(mut self, v: $t) -> Self {
            self.$name = v;
            self
        }
    };
}

impl IndexConfigBuilder {
    setter!(
        class_size,
        usize,
        "Sets the ideal entries per bottom class."
    );
    setter!(
        layer_fanouts,
        Vec<usize>,
        "Sets the ideal fan-out of each upper layer, top first."
    );
    setter!(neighbour_count, usize, "Sets the neighbour class count k.");
    setter!(winner_rate, f32, "Sets the winner learning rate.");
    setter!(neighbour_rate, f32, "Sets the neighbour learning rate.");
    setter!(max_epochs, usize, "Sets the maximum epochs per round.");
    setter!(tolerance, f32, "Sets the convergence tolerance.");
    setter!(
        max_rounds,
        usize,
        "Sets the maximum self-multiplication/self-extinction rounds."
    );
    setter!(seed, u64, "Sets the seed.");
    setter!(
        beam,
        usize,
        "Sets the classes kept per upper layer in coarse-to-fine search."
    );
    setter!(
        bottom_beam,
        usize,
        "Sets the bottom classes scanned (with their neighbours) in coarse-to-fine search."
    );

    fn som_config(&self, ideal: usize, layer: usize) -> Result<SomConfig, IndexError> {
        SomConfig::builder()
            .ideal_class_size(ideal)
            .winner_rate(self.winner_rate)
            .neighbour_rate(self.neighbour_rate)
            .neighbour_count(self.neighbour_count)
            .max_epochs(self.max_epochs)
            .tolerance(self.tolerance)
            .max_rounds(self.max_rounds)
            .seed(self.seed.wrapping_add(layer as u64))
            .check()
            .map_err(|e| IndexError::Config(format!("layer {layer}: {e}")))
    }

    /// Validates every value.
    pub fn check(self) -> Result<IndexConfig, IndexError> {
        if self.class_size < 2 {
            return Err(IndexError::Config(format!(
                "class size must be at least 2, got {}",
                self.class_size
            )));
        }
        if let Some(i) = self.layer_fanouts.iter().position(|&f| f < 2) {
            return Err(IndexError::Config(format!(
                "layer fan-out {i} (from the top) must be at least 2, got {}",
                self.layer_fanouts[i]
            )));
        }
        if self.layer_fanouts.len() > 8 {
            return Err(IndexError::Config(format!(
                "at most 8 upper layers, got {}",
                self.layer_fanouts.len()
            )));
        }
        if self.beam < 1 || self.bottom_beam < 1 {
            return Err(IndexError::Config(format!(
                "beam and bottom beam must be at least 1, got {} and {}",
                self.beam, self.bottom_beam
            )));
        }
        let bottom = self.som_config(self.class_size, 0)?;
        let mut upper = Vec::with_capacity(self.layer_fanouts.len());
        // Upper layers are trained bottom-up: the lowest upper layer is layer 1.
        for (i, &f) in self.layer_fanouts.iter().rev().enumerate() {
            upper.push(self.som_config(f, i + 1)?);
        }
        upper.reverse();
        Ok(IndexConfig {
            p: self,
            bottom,
            upper,
        })
    }
}

/// Validated index hyper-parameters; [`IndexConfig::default`] is the paper's: fan-out 5/10 for
/// the two upper layers, 10 entries per bottom class, k = 8 neighbour classes.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(into = "IndexConfigBuilder")]
pub struct IndexConfig {
    p: IndexConfigBuilder,
    bottom: SomConfig,
    upper: Vec<SomConfig>,
}

impl From<IndexConfig> for IndexConfigBuilder {
    fn from(c: IndexConfig) -> Self {
        c.p
    }
}

impl<'de> Deserialize<'de> for IndexConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        IndexConfigBuilder::deserialize(d)?
            .check()
            .map_err(serde::de::Error::custom)
    }
}

impl Default for IndexConfig {
    fn default() -> Self {
        match IndexConfigBuilder::default().check() {
            Ok(c) => c,
            // The defaults are valid (tested); this arm is unreachable.
            Err(e) => panic!("default index configuration invalid: {e}"),
        }
    }
}

impl IndexConfig {
    /// An unchecked builder with the defaults.
    pub fn builder() -> IndexConfigBuilder {
        IndexConfigBuilder::default()
    }
    /// Back to a builder, to change values.
    pub fn to_builder(&self) -> IndexConfigBuilder {
        self.p.clone()
    }
    /// The hyper-parameters as set.
    pub fn params(&self) -> &IndexConfigBuilder {
        &self.p
    }
    /// Ideal entries per bottom class.
    pub fn class_size(&self) -> usize {
        self.p.class_size
    }
    /// The range every bottom class holds after a build or an insert: `(min, max)`.
    pub fn class_size_range(&self) -> (usize, usize) {
        som::size_range(self.p.class_size)
    }
    /// The SOM configuration of the bottom classes.
    pub fn bottom_som(&self) -> &SomConfig {
        &self.bottom
    }
    /// The SOM configurations of the upper layers, top first.
    pub fn upper_som(&self) -> &[SomConfig] {
        &self.upper
    }
    /// Neighbour classes per class.
    pub fn neighbour_count(&self) -> usize {
        self.p.neighbour_count
    }
    /// Coarse-to-fine beam per upper layer.
    pub fn beam(&self) -> usize {
        self.p.beam
    }
    /// Coarse-to-fine bottom beam.
    pub fn bottom_beam(&self) -> usize {
        self.p.bottom_beam
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_the_paper() {
        let c = IndexConfig::default();
        assert_eq!(c.class_size(), 10);
        assert_eq!(c.params().layer_fanouts, vec![5, 10]);
        assert_eq!(c.neighbour_count(), 8);
        assert_eq!(c.upper_som()[0].ideal_class_size(), 5);
        assert_eq!(c.upper_som()[1].ideal_class_size(), 10);
        assert_eq!(c.class_size_range(), (6, 15));
    }

    #[test]
    fn bad_values_are_errors() {
        let b = IndexConfig::builder;
        for bad in [
            b().class_size(1),
            b().layer_fanouts(vec![5, 1]),
            b().neighbour_count(0),
            b().winner_rate(2.0),
            b().neighbour_rate(0.5),
            b().max_epochs(0),
            b().beam(0),
            b().bottom_beam(0),
            b().tolerance(f32::NAN),
        ] {
            let e = bad.clone().check();
            assert!(
                matches!(e, Err(IndexError::Config(_))),
                "{bad:?} gave {e:?}"
            );
        }
    }
}
