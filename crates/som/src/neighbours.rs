//! Neighbour classes: the k nearest classes by Euclidean distance in payload space.

use rayon::prelude::*;

use crate::distance::squared_euclidean;

/// For each point (row of `points`, `dim` values), the indices of its `k` nearest other points,
/// nearest first, ties broken by index (fewer than `k` when there are fewer other points).
/// Exact brute force, parallel over points; the result does not depend on the thread count.
pub fn neighbour_lists(points: &[f32], dim: usize, k: usize) -> Vec<Vec<u32>> {
    if dim == 0 {
        return Vec::new();
    }
    let n = points.len() / dim;
    (0..n)
        .into_par_iter()
        .map_init(Vec::new, |scratch: &mut Vec<(f32, u32)>, i| {
            nearest_of(
                points,
                dim,
                &points[i * dim..(i + 1) * dim],
                Some(i),
                k,
                scratch,
            )
        })
        .collect()
}

/// The `k` nearest rows of `points` to `query`, skipping row `skip`, nearest first, ties by
/// index. `scratch` is reused between calls.
pub fn nearest_of(
    points: &[f32],
    dim: usize,
    query: &[f32],
    skip: Option<usize>,
    k: usize,
    scratch: &mut Vec<(f32, u32)>,
) -> Vec<u32> {
    scratch.clear();
    for (j, row) in points.chunks_exact(dim).enumerate() {
        if Some(j) != skip {
            scratch.push((squared_euclidean(query, row), j as u32));
        }
    }
    let cmp = |a: &(f32, u32), b: &(f32, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    let k = k.min(scratch.len());
    if k == 0 {
        return Vec::new();
    }
    if k < scratch.len() {
        scratch.select_nth_unstable_by(k - 1, cmp);
        scratch.truncate(k);
    }
    scratch.sort_unstable_by(cmp);
    scratch.iter().map(|&(_, j)| j).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_a_line() {
        let pts = [0.0f32, 1.0, 3.0, 6.0, 10.0];
        let n = neighbour_lists(&pts, 1, 2);
        assert_eq!(n[0], vec![1, 2]);
        assert_eq!(n[2], vec![1, 0]);
        assert_eq!(n[4], vec![3, 2]);
        let all = neighbour_lists(&pts, 1, 10);
        assert_eq!(all[0], vec![1, 2, 3, 4]);
    }

    #[test]
    fn ties_by_index() {
        let pts = [0.0f32, -1.0, 1.0];
        assert_eq!(neighbour_lists(&pts, 1, 1)[0], vec![1]);
    }
}
