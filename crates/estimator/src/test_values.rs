//! Inputs for the kernels' bit-for-bit tests, shared by the modules that have such tests.

/// `n` values from `seed`, mostly zeros: each is +0 with chance `zeros` in 8, then −0 and a
/// subnormal with chance 1 in 8 each, else of either sign and any size from about 1e-3 to
/// 1e3. All finite. `zeros` is at most 6.
pub(crate) fn sparse_values(seed: u64, n: usize, zeros: u64) -> Vec<f32> {
    (0..n)
        .map(|i| {
            let r = copycat_base::splitmix64(seed ^ ((i as u64) << 8));
            match r % 8 {
                z if z < zeros => 0.0,
                z if z == zeros => -0.0,
                z if z == zeros + 1 => f32::from_bits((r >> 40) as u32 & 0x007f_ffff),
                _ => ((r >> 40) as f32 / 8e6 - 1.0) * 10f32.powi((r >> 8) as i32 % 7 - 3),
            }
        })
        .collect()
}
