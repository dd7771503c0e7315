#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod atomic;
pub mod build;
pub mod cpu;
pub mod seed;

pub use atomic::{write_atomic, write_atomic_with};
pub use cpu::CpuFeatures;
pub use seed::{splitmix64, splitmix64_finalise};
