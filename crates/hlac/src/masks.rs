//! The 25 HLAC masks up to second order in a 3×3 neighbourhood.

/// Number of HLAC patterns per cell: 1 of order 0, 4 of order 1, 20 of order 2.
pub const PATTERN_COUNT: usize = 25;

/// The masks M1..M25 as offsets `(dy, dx)` from the reference pixel r (`dy = -1` is the row
/// above, `dx = +1` the column to the right), before scaling by the displacement distance.
///
/// This is the golden set's order (`fixtures/hlac-golden/README.md`): M1 has no offset,
/// M2–M5 one, M6–M25 two. Together with the reference pixel they are the 25 translation
/// classes of the 3×3 neighbourhood patterns of up to three pixels.
pub const MASKS: [&[(i8, i8)]; PATTERN_COUNT] = [
    &[],
    &[(0, 1)],
    &[(-1, 1)],
    &[(-1, 0)],
    &[(-1, -1)],
    &[(0, -1), (0, 1)],
    &[(-1, 1), (1, -1)],
    &[(-1, 0), (1, 0)],
    &[(-1, -1), (1, 1)],
    &[(-1, 1), (0, -1)],
    &[(-1, 0), (1, -1)],
    &[(-1, -1), (1, 0)],
    &[(0, -1), (1, 1)],
    &[(0, 1), (1, -1)],
    &[(-1, 1), (1, 0)],
    &[(-1, 0), (1, 1)],
    &[(-1, -1), (0, 1)],
    &[(-1, 0), (0, -1)],
    &[(-1, -1), (1, -1)],
    &[(0, -1), (1, 0)],
    &[(1, -1), (1, 1)],
    &[(0, 1), (1, 0)],
    &[(-1, 1), (1, 1)],
    &[(-1, 0), (0, 1)],
    &[(-1, -1), (-1, 1)],
];

/// The order of pattern `p` (0, 1 or 2): the number of neighbours besides the reference pixel.
pub const fn order(p: usize) -> usize {
    MASKS[p].len()
}
