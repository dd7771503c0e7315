//! Deterministic CPU renderer of the parametric hand: 320x240 grey images with depth and primitive-id buffers.
#![deny(missing_docs)]
