//! splitmix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number generators", 2014):
//! the one place its constants live. Every deterministic stream in the workspace (database
//! entries, held-out sequences, index layers, model fits) derives its seed through it, so one
//! seed gives the same bits on every machine and thread count.

/// The golden-ratio increment of splitmix64's state.
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The splitmix64 output function (Stafford's "mix 13"): a bijection of `u64` whose output
/// bits each depend on every input bit.
#[inline]
pub fn splitmix64_finalise(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One splitmix64 step: the output for state `x` (the next state is `x + GOLDEN_GAMMA`).
/// Iterating `s = splitmix64(s)` gives a well-mixed sequence from any start.
#[inline]
pub fn splitmix64(x: u64) -> u64 {
    splitmix64_finalise(x.wrapping_add(GOLDEN_GAMMA))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_reference_sequence() {
        // The first outputs of the reference generator (state 0, state += gamma, output =
        // mix(state)), as printed by the C code of Vigna's splitmix64.c.
        let mut state = 0u64;
        let mut next = || {
            let out = splitmix64(state);
            state = state.wrapping_add(GOLDEN_GAMMA);
            out
        };
        assert_eq!(next(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(next(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(next(), 0x06C4_5D18_8009_454F);
    }

    proptest::proptest! {
        #[test]
        fn the_finaliser_is_a_bijection_on_pairs(a in proptest::prelude::any::<u64>(), b in proptest::prelude::any::<u64>()) {
            proptest::prop_assert_eq!(a == b, splitmix64_finalise(a) == splitmix64_finalise(b));
        }
    }
}
