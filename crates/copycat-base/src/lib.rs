#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod atomic;
pub mod build;
pub mod cpu;
pub mod files;
pub mod seed;

pub use atomic::{remove_temporaries, write_atomic, write_atomic_with};
pub use cpu::{CpuFeatures, CpuModel, SimdLimit, SimdLimitError, describe_machine};
pub use files::{check_output_path, open_bounded, read_bounded, read_to_string_bounded};
pub use seed::{splitmix64, splitmix64_finalise};
