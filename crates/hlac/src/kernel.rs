//! Choice of compute kernel: a portable one everywhere, AVX2 or AVX-512 where the CPU has it.

use std::sync::OnceLock;

/// Which implementation of the fast kernels runs.
///
/// [`Kernel::detect`] probes the CPU once (through the workspace's one probe,
/// `copycat_base::CpuFeatures`) and picks the fastest; a [`crate::Hlac`] uses it unless told
/// otherwise. Every kernel gives the same binary counts. For grey images
/// [`Kernel::Portable`] and [`Kernel::Avx2`] both sum the products of pixel values exactly
/// in integers, so they give the same bits, and [`Kernel::Avx512`] the same values up to
/// float rounding (it fuses `f32` multiply-adds); all are tested against the
/// [reference](crate::reference).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// Plain Rust, written so the compiler vectorises it: bit-parallel rows for binary
    /// images, exact integer column sums for grey ones. Runs on every CPU.
    Portable,
    /// `std::arch` AVX2 (compiled with Rust ≥ 1.89, as the AVX-512 kernel): four 64-pixel
    /// rows per register, byte popcounts by a nibble table (`vpshufb`) and a byte transpose
    /// for binary images; for grey ones sixteen pixels (two cell rows) per register in
    /// 16-bit lanes, run in strips of sixteen columns, products of three pixels summed in
    /// pairs by `vpmaddwd` into exact 32-bit sums, so grey values are bit-identical to
    /// [`Kernel::Portable`]. Used for the common geometry (binary: 64-pixel rows,
    /// 8-pixel-wide cells, cell height a multiple of 4 up to 28; grey: 8-pixel-wide cells
    /// up to 16 rows high); other geometries fall back to [`Kernel::Portable`].
    Avx2,
    /// `std::arch` AVX-512 (F, BW, BITALG, VBMI; compiled with Rust ≥ 1.89, where these
    /// intrinsics are stable): eight 64-pixel rows per register,
    /// byte popcounts and a byte transpose for binary images; sixteen pixels per register
    /// with fused multiply-adds for grey ones. Used for the common geometry (8-pixel-wide
    /// cells; binary additionally 64-pixel-wide, 8-row cells); other geometries fall back
    /// to [`Kernel::Portable`].
    Avx512,
}

impl Kernel {
    /// Every kernel, supported here or not, from the plainest to the widest.
    pub const ALL: [Kernel; 3] = [Kernel::Portable, Kernel::Avx2, Kernel::Avx512];

    /// The kernel for this CPU (probed once per process): AVX2 where it is supported, else
    /// AVX-512, else portable. AVX2 comes first even where AVX-512 is there too: on the one
    /// CPU where both have run (a Zen 5; figures in `docs/speed.md`, "Stop 38") its binary
    /// kernel was faster and its grey one as fast, and its grey features are the portable
    /// kernel's bits, so every x86-64 CPU with AVX2 gives the same features.
    pub fn detect() -> Kernel {
        static DETECTED: OnceLock<Kernel> = OnceLock::new();
        *DETECTED.get_or_init(|| {
            [Kernel::Avx2, Kernel::Avx512]
                .into_iter()
                .find(|k| k.is_supported())
                .unwrap_or(Kernel::Portable)
        })
    }

    /// Whether this CPU (and this build: the SIMD kernels need Rust ≥ 1.89 on x86-64) can
    /// run the kernel.
    pub fn is_supported(self) -> bool {
        match self {
            Kernel::Portable => true,
            Kernel::Avx2 => avx2_kernel_supported(),
            Kernel::Avx512 => avx512_supported(),
        }
    }

    /// Short lowercase name (`portable`, `avx2`, `avx512`).
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2 => "avx2",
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

/// The AVX2 kernels are written with intrinsics called as safe functions inside
/// `#[target_feature]` functions, which needs a newer compiler than the crate's
/// rust-version; `hlac_avx512` (Rust ≥ 1.89) marks such a compiler.
#[cfg(all(target_arch = "x86_64", hlac_avx512))]
fn avx2_kernel_supported() -> bool {
    avx2_supported()
}

#[cfg(not(all(target_arch = "x86_64", hlac_avx512)))]
fn avx2_kernel_supported() -> bool {
    false
}

/// AVX2 (the workspace's one probe): the preprocessing loops are compiled for it as well as for the
/// baseline, and the faster copy runs where the CPU has it.
#[cfg(target_arch = "x86_64")]
pub(crate) fn avx2_supported() -> bool {
    copycat_base::CpuFeatures::get().avx2
}
