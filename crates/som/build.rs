//! Enables the AVX-512 distance kernel (`cfg(som_avx512)`) only on compilers where the
//! AVX-512 intrinsics are stable (Rust 1.89); older compilers, down to the crate's
//! rust-version, build the AVX2 and portable kernels alone.

fn main() {
    copycat_base::build::emit_avx512_cfg("som_avx512");
}
