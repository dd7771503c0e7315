//! The one percentile rule of every report (demo, eval, examples): nearest rank, so a
//! percentile is always one of the measured values, and the same samples give the same
//! figures in every command.

use serde::{Deserialize, Serialize};

/// The `q`-quantile (`q` in [0, 1]) of `sorted` (ascending) by the nearest-rank rule: the
/// value at rank ⌈q·n⌉ (the smallest for q = 0). `None` for no samples.
pub fn percentile(sorted: &[f64], q: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let rank = (q.clamp(0.0, 1.0) * n as f64).ceil() as usize;
    Some(sorted[rank.clamp(1, n) - 1])
}

/// Median, 99th percentile, worst and mean of a set of samples (latencies in µs, say).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest sample.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Summary {
    /// The summary of `samples` (NaNs sort last); all zero for no samples.
    pub fn of(samples: impl IntoIterator<Item = f64>) -> Summary {
        let mut s: Vec<f64> = samples.into_iter().collect();
        s.sort_by(f64::total_cmp);
        Self::of_sorted(&s)
    }

    /// The summary of samples already sorted ascending.
    pub fn of_sorted(sorted: &[f64]) -> Summary {
        let Some(&max) = sorted.last() else {
            return Summary::default();
        };
        Summary {
            p50: percentile(sorted, 0.5).unwrap_or(0.0),
            p99: percentile(sorted, 0.99).unwrap_or(0.0),
            max,
            mean: sorted.iter().sum::<f64>() / sorted.len() as f64,
        }
    }

    /// p99 / p50, the spread of the tail (0 when the median is 0).
    pub fn tail_ratio(&self) -> f64 {
        if self.p50 > 0.0 {
            self.p99 / self.p50
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn nearest_rank_on_known_sets() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.5), Some(50.0));
        assert_eq!(percentile(&v, 0.99), Some(99.0));
        assert_eq!(percentile(&v, 1.0), Some(100.0));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&[], 0.5), None);
        // Four samples: the median is the 2nd (rank ⌈2⌉), p99 the 4th.
        let s = Summary::of([4.0, 1.0, 3.0, 2.0]);
        assert_eq!(
            s,
            Summary {
                p50: 2.0,
                p99: 4.0,
                max: 4.0,
                mean: 2.5
            }
        );
        assert_eq!(Summary::of([]), Summary::default());
        assert_eq!(s.tail_ratio(), 2.0);
    }

    proptest! {
        #[test]
        fn a_percentile_is_a_sample_that_splits_the_set(
            mut v in proptest::collection::vec(0.0f64..1e6, 1..200),
            q in 0.0f64..=1.0,
        ) {
            v.sort_by(f64::total_cmp);
            let p = percentile(&v, q).unwrap();
            prop_assert!(v.contains(&p));
            // At least ⌈q·n⌉ samples are ≤ p, and fewer than that are < p.
            let n = v.len();
            let rank = ((q * n as f64).ceil() as usize).max(1);
            prop_assert!(v.iter().filter(|&&x| x <= p).count() >= rank);
            prop_assert!(v.iter().filter(|&&x| x < p).count() < rank);
            let s = Summary::of(v.iter().copied());
            prop_assert!(s.p50 <= s.p99 && s.p99 <= s.max);
        }
    }
}
