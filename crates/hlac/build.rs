//! Enables the AVX-512 kernels (`cfg(hlac_avx512)`) only on compilers where the AVX-512
//! intrinsics are stable (Rust 1.89); older compilers, down to the crate's rust-version,
//! build the portable kernels alone. The AVX2 kernels come with the same cfg: they call
//! intrinsics as safe functions inside `#[target_feature]` functions, which such a
//! compiler allows.

fn main() {
    copycat_base::build::emit_avx512_cfg("hlac_avx512");
}
