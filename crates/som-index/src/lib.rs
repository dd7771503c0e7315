//! A layered, self-organised nearest-neighbour index with coarse-to-fine and neighbourhood (tracking) search.
#![deny(missing_docs)]
