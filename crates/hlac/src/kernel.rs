//! Choice of compute kernel: a portable one everywhere, AVX-512 where the CPU has it.

use std::sync::OnceLock;

/// Which implementation of the fast kernels runs.
///
/// [`Kernel::detect`] probes the CPU once (behind a `OnceLock`) and picks the best; a
/// [`crate::Hlac`] uses it unless told otherwise. Every kernel gives the same binary counts
/// and, for grey images, the same values up to float rounding (tested against the
/// [reference](crate::reference)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// Plain Rust, written so the compiler vectorises it: bit-parallel rows for binary
    /// images, multi-accumulator column sums for grey ones. Runs on every CPU.
    Portable,
    /// `std::arch` AVX-512 (F, BW, BITALG, VBMI; compiled with Rust ≥ 1.89, where these
    /// intrinsics are stable): eight 64-pixel rows per register,
    /// byte popcounts and a byte transpose for binary images; sixteen pixels per register
    /// with fused multiply-adds for grey ones. Used for the common geometry (8-pixel-wide
    /// cells; binary additionally 64-pixel-wide, 8-row cells); other geometries fall back
    /// to [`Kernel::Portable`].
    Avx512,
}

impl Kernel {
    /// The best kernel this CPU supports (probed once per process).
    pub fn detect() -> Kernel {
        static DETECTED: OnceLock<Kernel> = OnceLock::new();
        *DETECTED.get_or_init(|| {
            if Kernel::Avx512.is_supported() {
                Kernel::Avx512
            } else {
                Kernel::Portable
            }
        })
    }

    /// Whether this CPU can run the kernel.
    pub fn is_supported(self) -> bool {
        match self {
            Kernel::Portable => true,
            Kernel::Avx512 => avx512_supported(),
        }
    }

    /// Short lowercase name (`portable`, `avx512`).
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx512 => "avx512",
        }
    }
}

#[cfg(all(target_arch = "x86_64", hlac_avx512))]
fn avx512_supported() -> bool {
    let f = copycat_base::CpuFeatures::get();
    f.avx512f && f.avx512bw && f.avx512bitalg && f.avx512vbmi
}

#[cfg(not(all(target_arch = "x86_64", hlac_avx512)))]
fn avx512_supported() -> bool {
    false
}

/// AVX2 (the workspace's one probe): the preprocessing loops are compiled for it as well as for the
/// baseline, and the faster copy runs where the CPU has it.
#[cfg(target_arch = "x86_64")]
pub(crate) fn avx2_supported() -> bool {
    copycat_base::CpuFeatures::get().avx2
}
