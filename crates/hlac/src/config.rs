//! Configuration of the HLAC stage.

use crate::HlacError;
use crate::masks::PATTERN_COUNT;

/// How features are computed on a prepared image: the grid of cells, the pattern
/// displacement and the normalisation.
///
/// The image size is not part of the configuration: any image whose width is a multiple of
/// `cols` and height a multiple of `rows` is accepted, so the feature length
/// (`cols * rows * 25`) does not depend on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HlacConfig {
    /// Cells across (the paper: 8).
    pub cols: usize,
    /// Cells down (the paper: 8).
    pub rows: usize,
    /// Displacement of the neighbours from the reference pixel, in pixels (the paper: 1,
    /// the 3×3 neighbourhood). Distance `d` uses offsets `(d·dy, d·dx)`.
    pub distance: usize,
    /// The paper's normalisation: M1 is `f(r)³`, M2–M5 `f(r)²·f(r+a)`, so every pattern is a
    /// product of three values. Off: plain HLAC (`f(r)`, `f(r)·f(r+a)`). Binary images give
    /// the same counts either way, since `1² = 1`.
    pub normalise: bool,
}

impl Default for HlacConfig {
    /// The paper: 8×8 cells, distance 1, normalised.
    fn default() -> Self {
        Self {
            cols: 8,
            rows: 8,
            distance: 1,
            normalise: true,
        }
    }
}

/// Largest accepted displacement: larger ones only look outside any sensible cell.
pub const MAX_DISTANCE: usize = 64;
/// Largest accepted number of cells along one side.
pub const MAX_CELLS: usize = 4096;

impl HlacConfig {
    /// Number of features this configuration produces: `cols * rows * 25`.
    pub fn feature_len(&self) -> usize {
        self.cols * self.rows * PATTERN_COUNT
    }

    /// Checks the ranges: `1 ≤ cols, rows ≤ 4096`, `1 ≤ distance ≤ 64`.
    pub fn validate(&self) -> Result<(), HlacError> {
        for (field, value) in [
            ("HlacConfig.cols", self.cols),
            ("HlacConfig.rows", self.rows),
        ] {
            if value == 0 || value > MAX_CELLS {
                return Err(HlacError::InvalidConfig {
                    field,
                    value: value.to_string(),
                    reason: "must be between 1 and 4096",
                });
            }
        }
        if self.distance == 0 || self.distance > MAX_DISTANCE {
            return Err(HlacError::InvalidConfig {
                field: "HlacConfig.distance",
                value: self.distance.to_string(),
                reason: "must be between 1 and 64",
            });
        }
        Ok(())
    }

    /// Checks that a `width`×`height` image divides into the grid, and returns the cell size
    /// `(cell_width, cell_height)`.
    pub fn cell_size(&self, width: usize, height: usize) -> Result<(usize, usize), HlacError> {
        self.validate()?;
        if width == 0 || height == 0 || width % self.cols != 0 || height % self.rows != 0 {
            return Err(HlacError::GridMismatch {
                width,
                height,
                cols: self.cols,
                rows: self.rows,
            });
        }
        Ok((width / self.cols, height / self.rows))
    }
}
