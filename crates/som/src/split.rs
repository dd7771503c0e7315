//! Splitting a class in two: 2-means of its members, with the cut optionally clamped so both
//! halves hold a size in range.

use crate::distance::squared_euclidean;

/// Splits `members` (row indices into `rows`, each row `dim` values) in two.
///
/// 2-means (Lloyd, started from the two mutually farthest members) finds the split direction;
/// the members are then ordered along it and cut where 2-means cut, the cut moved as little as
/// needed so that both halves hold between `lo` and `hi` members where that is possible (when
/// `members.len() > 2 × hi` it cannot be; the cut is then in the middle). A real split, unlike
/// the duplicate the paper's "self-multiplication" literally describes, which would never
/// separate. Deterministic: ties are broken by member order. Needs at least 2 members;
/// with fewer, everything goes to the first half.
pub fn split_two(
    rows: &[f32],
    dim: usize,
    members: &[u32],
    lo: usize,
    hi: usize,
) -> (Vec<u32>, Vec<u32>) {
    let n = members.len();
    if n < 2 {
        return (members.to_vec(), Vec::new());
    }
    let row = |m: u32| &rows[m as usize * dim..(m as usize + 1) * dim];
    let mut mean = vec![0.0f32; dim];
    let mean_into = |list: &mut dyn Iterator<Item = u32>, out: &mut [f32]| -> usize {
        out.iter_mut().for_each(|v| *v = 0.0);
        let mut count = 0usize;
        for m in list {
            for (o, &x) in out.iter_mut().zip(row(m)) {
                *o += x;
            }
            count += 1;
        }
        if count > 0 {
            let inv = 1.0 / count as f32;
            out.iter_mut().for_each(|v| *v *= inv);
        }
        count
    };
    mean_into(&mut members.iter().copied(), &mut mean);
    let farthest = |from: &[f32]| -> u32 {
        let mut best = (-1.0f32, members[0]);
        for &m in members {
            let d = squared_euclidean(from, row(m));
            if d > best.0 {
                best = (d, m);
            }
        }
        best.1
    };
    let a = farthest(&mean);
    let b = farthest(row(a));
    let mut ca = row(a).to_vec();
    let mut cb = row(b).to_vec();
    let mut side = vec![false; n]; // true: nearer cb
    for _ in 0..16 {
        let mut changed = false;
        for (s, &m) in side.iter_mut().zip(members) {
            let to_b = squared_euclidean(row(m), &cb) < squared_euclidean(row(m), &ca);
            if to_b != *s {
                *s = to_b;
                changed = true;
            }
        }
        let na = mean_into(
            &mut members
                .iter()
                .zip(&side)
                .filter(|(_, s)| !**s)
                .map(|(m, _)| *m),
            &mut ca,
        );
        let nb = mean_into(
            &mut members
                .iter()
                .zip(&side)
                .filter(|(_, s)| **s)
                .map(|(m, _)| *m),
            &mut cb,
        );
        if !changed || na == 0 || nb == 0 {
            break;
        }
    }
    let cut_2means = side.iter().filter(|s| !**s).count();
    // Order along the direction a -> b; the 2-means partition is a cut of this order.
    let dir: Vec<f32> = cb.iter().zip(&ca).map(|(b, a)| b - a).collect();
    let mut order: Vec<(f32, usize)> = members
        .iter()
        .enumerate()
        .map(|(i, &m)| (row(m).iter().zip(&dir).map(|(x, d)| x * d).sum::<f32>(), i))
        .collect();
    order.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let lo_cut = lo.max(n.saturating_sub(hi)).max(1);
    let hi_cut = hi.min(n.saturating_sub(lo)).min(n - 1);
    let cut = if lo_cut <= hi_cut {
        cut_2means.clamp(lo_cut, hi_cut)
    } else {
        n / 2
    };
    let mut first: Vec<u32> = order[..cut].iter().map(|&(_, i)| members[i]).collect();
    let mut second: Vec<u32> = order[cut..].iter().map(|&(_, i)| members[i]).collect();
    first.sort_unstable();
    second.sort_unstable();
    (first, second)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separates_two_obvious_groups() {
        // Members 0..5 near 0, members 5..12 near 10, interleaved order in the list.
        let mut rows = Vec::new();
        for i in 0..12 {
            let base = if i < 5 { 0.0 } else { 10.0 };
            rows.extend_from_slice(&[base + i as f32 * 0.01, base]);
        }
        let members: Vec<u32> = vec![7, 0, 8, 1, 9, 2, 10, 3, 11, 4, 5, 6];
        let (a, b) = split_two(&rows, 2, &members, 1, 11);
        let (small, large) = if a.contains(&0) { (a, b) } else { (b, a) };
        assert_eq!(small, vec![0, 1, 2, 3, 4]);
        assert_eq!(large, vec![5, 6, 7, 8, 9, 10, 11]);
    }

    #[test]
    fn clamps_the_cut_into_range() {
        // 1 outlier + 15 close points: 2-means cuts 1 | 15; with lo = 6 the cut moves to 6.
        let mut rows = vec![100.0f32, 100.0];
        for i in 0..15 {
            rows.extend_from_slice(&[i as f32 * 0.1, 0.0]);
        }
        let members: Vec<u32> = (0..16).collect();
        let (a, b) = split_two(&rows, 2, &members, 6, 15);
        assert!(a.len() >= 6 && b.len() >= 6, "{a:?} {b:?}");
        assert_eq!(a.len() + b.len(), 16);
        // The outlier stays with the points nearest it along the split direction.
        let (with_outlier, rest) = if a.contains(&0) { (&a, &b) } else { (&b, &a) };
        // The outlier (100, 100) lies beyond the far end (1.4, 0) of the line of points.
        assert_eq!(with_outlier, &vec![0, 11, 12, 13, 14, 15]);
        assert_eq!(rest, &(1..=10).collect::<Vec<u32>>());
    }

    #[test]
    fn identical_members_still_split() {
        let rows = vec![1.0f32; 20 * 3];
        let members: Vec<u32> = (0..20).collect();
        let (a, b) = split_two(&rows, 3, &members, 6, 15);
        assert_eq!(a.len() + b.len(), 20);
        assert!(a.len() >= 6 && b.len() >= 6 && a.len() <= 15 && b.len() <= 15);
    }
}
