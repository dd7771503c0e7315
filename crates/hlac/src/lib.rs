//! Higher-order local autocorrelation (HLAC) features: preprocessing, contour extraction and 25-pattern features over a grid of cells.
#![deny(missing_docs)]
