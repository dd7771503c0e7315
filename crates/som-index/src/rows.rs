//! A compact table of feature rows: bytes while every value is an integer in 0..=255 (as HLAC
//! counts of a binary contour image are), `f32` otherwise.

use crate::error::IndexError;

/// Feature rows filled one row or one chunk at a time, held as compactly as their values
/// allow: one byte per value while every value is an integer in 0..=255, four otherwise (the
/// table switches to `f32` the first time a row needs it). The input of
/// [`Index::build_sampled`](crate::Index::build_sampled), which keeps the representation: a
/// million 1,600-value rows of counts take 1.6 GB instead of 6.4 GB.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureRows {
    dim: usize,
    len: usize,
    /// In use while `floats` is empty and every row so far was byte-exact.
    bytes: Vec<u8>,
    floats: Vec<f32>,
    is_floats: bool,
}

/// Whether `v` is stored exactly by a byte.
#[inline]
pub(crate) fn byte_exact(v: f32) -> bool {
    (0.0..=255.0).contains(&v) && (v as u8) as f32 == v
}

impl FeatureRows {
    /// An empty table of rows of `dim` values (`dim` ≥ 1).
    pub fn new(dim: usize) -> Result<Self, IndexError> {
        Self::with_capacity(dim, 0)
    }

    /// An empty table with room for `rows` byte rows.
    pub fn with_capacity(dim: usize, rows: usize) -> Result<Self, IndexError> {
        if dim == 0 {
            return Err(IndexError::Config(
                "feature rows need a dimension of at least 1".into(),
            ));
        }
        let mut bytes = Vec::new();
        // A failed reservation is an error to report, not an abort.
        let want = rows.saturating_mul(dim);
        bytes.try_reserve_exact(want).map_err(|_| {
            IndexError::Config(format!(
                "cannot allocate {want} bytes for {rows} feature rows of {dim} values"
            ))
        })?;
        Ok(Self {
            dim,
            len: 0,
            bytes,
            floats: Vec::new(),
            is_floats: false,
        })
    }

    /// The rows of `features` (`n × dim`, row-major).
    pub fn from_f32(features: &[f32], dim: usize) -> Result<Self, IndexError> {
        let mut rows = Self::with_capacity(dim, features.len() / dim.max(1))?;
        rows.push_rows(features)?;
        Ok(rows)
    }

    /// Appends one row. Errors: a wrong length, a non-finite value (the table is unchanged).
    pub fn push(&mut self, row: &[f32]) -> Result<(), IndexError> {
        if row.len() != self.dim {
            return Err(IndexError::Dimension {
                what: "feature",
                expected: self.dim,
                got: row.len(),
            });
        }
        self.push_rows(row)
    }

    /// Appends whole rows (`rows.len()` a multiple of the dimension). Errors: a length that is
    /// not a multiple of the dimension, a non-finite value (the table is unchanged).
    pub fn push_rows(&mut self, rows: &[f32]) -> Result<(), IndexError> {
        if rows.len() % self.dim != 0 {
            return Err(IndexError::Dimension {
                what: "feature rows",
                expected: rows.len().div_ceil(self.dim) * self.dim,
                got: rows.len(),
            });
        }
        if let Some(i) = rows.iter().position(|v| !v.is_finite()) {
            return Err(IndexError::NonFinite {
                what: "feature",
                component: i % self.dim,
                value: rows[i],
            });
        }
        if !self.is_floats && !rows.iter().all(|&v| byte_exact(v)) {
            // A value a byte cannot hold: every row goes to floats from now on.
            self.floats = self.bytes.iter().map(|&v| v as f32).collect();
            self.bytes = Vec::new();
            self.is_floats = true;
        }
        if self.is_floats {
            self.floats.extend_from_slice(rows);
        } else {
            self.bytes.extend(rows.iter().map(|&v| v as u8));
        }
        self.len += rows.len() / self.dim;
        Ok(())
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Values per row.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Whether the rows are held as bytes.
    pub fn is_bytes(&self) -> bool {
        !self.is_floats
    }

    /// Writes row `i` into `out` (`dim` values). Panics if `i >= len()` or `out` is not `dim`
    /// long.
    pub fn row_into(&self, i: usize, out: &mut [f32]) {
        let r = i * self.dim..(i + 1) * self.dim;
        if self.is_floats {
            out.copy_from_slice(&self.floats[r]);
        } else {
            for (o, &b) in out.iter_mut().zip(&self.bytes[r]) {
                *o = b as f32;
            }
        }
    }

    /// Every row as `f32`, row after row.
    pub fn to_f32(&self) -> Vec<f32> {
        if self.is_floats {
            self.floats.clone()
        } else {
            self.bytes.iter().map(|&v| v as f32).collect()
        }
    }

    /// Reorders the rows so that row `r` becomes the old row `order[r]` (`order` a permutation
    /// of `0..len()`), in place: no second table. Returns the table as (bytes, floats), one of
    /// them empty.
    pub(crate) fn into_permuted(mut self, order: &[u32]) -> (Vec<u8>, Vec<f32>) {
        let dim = self.dim;
        if self.is_floats {
            permute_rows(&mut self.floats, dim, order);
        } else {
            permute_rows(&mut self.bytes, dim, order);
        }
        (self.bytes, self.floats)
    }
}

/// In-place row permutation by following cycles: each row is copied once, with one row of
/// scratch.
fn permute_rows<T: Copy + Default>(data: &mut [T], dim: usize, order: &[u32]) {
    let n = order.len();
    debug_assert_eq!(data.len(), n * dim);
    let mut done = vec![false; n];
    let mut tmp = vec![T::default(); dim];
    for start in 0..n {
        if done[start] || order[start] as usize == start {
            done[start] = true;
            continue;
        }
        tmp.copy_from_slice(&data[start * dim..(start + 1) * dim]);
        let mut cur = start;
        loop {
            done[cur] = true;
            let src = order[cur] as usize;
            if src == start {
                data[cur * dim..(cur + 1) * dim].copy_from_slice(&tmp);
                break;
            }
            data.copy_within(src * dim..(src + 1) * dim, cur * dim);
            cur = src;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_until_a_value_needs_a_float() {
        let mut r = FeatureRows::new(3).unwrap();
        r.push(&[0.0, 7.0, 255.0]).unwrap();
        assert!(r.is_bytes());
        r.push_rows(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
        assert!(r.is_bytes());
        assert_eq!(r.len(), 3);
        r.push(&[0.5, 1.0, 2.0]).unwrap();
        assert!(!r.is_bytes());
        assert_eq!(
            r.to_f32(),
            vec![0.0, 7.0, 255.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0.5, 1.0, 2.0]
        );
        let mut out = [0.0f32; 3];
        r.row_into(1, &mut out);
        assert_eq!(out, [1.0, 2.0, 3.0]);
        // 256 and negative values are not bytes either.
        let mut r = FeatureRows::new(1).unwrap();
        r.push(&[256.0]).unwrap();
        assert!(!r.is_bytes());
        let mut r = FeatureRows::new(1).unwrap();
        r.push(&[-1.0]).unwrap();
        assert!(!r.is_bytes());
    }

    #[test]
    fn bad_rows_are_errors_and_change_nothing() {
        assert!(matches!(FeatureRows::new(0), Err(IndexError::Config(_))));
        let mut r = FeatureRows::new(2).unwrap();
        r.push(&[1.0, 2.0]).unwrap();
        assert!(matches!(
            r.push(&[1.0]),
            Err(IndexError::Dimension {
                expected: 2,
                got: 1,
                ..
            })
        ));
        assert!(matches!(
            r.push_rows(&[1.0, 2.0, 3.0]),
            Err(IndexError::Dimension { got: 3, .. })
        ));
        assert!(matches!(
            r.push(&[1.0, f32::NAN]),
            Err(IndexError::NonFinite { component: 1, .. })
        ));
        assert_eq!(r.len(), 1);
        assert_eq!(r.to_f32(), vec![1.0, 2.0]);
    }

    #[test]
    fn permutation_in_place() {
        for floats in [false, true] {
            let n = 9;
            let mut r = FeatureRows::new(2).unwrap();
            for i in 0..n {
                let extra = if floats { 0.5 } else { 0.0 };
                r.push(&[i as f32 + extra, 10.0 + i as f32]).unwrap();
            }
            let order: Vec<u32> = vec![3, 0, 1, 2, 4, 8, 7, 5, 6];
            let before = r.to_f32();
            let (b, f) = r.into_permuted(&order);
            let after: Vec<f32> = if floats {
                assert!(b.is_empty());
                f
            } else {
                assert!(f.is_empty());
                b.iter().map(|&v| v as f32).collect()
            };
            for (row, &src) in order.iter().enumerate() {
                let s = src as usize;
                assert_eq!(after[row * 2..row * 2 + 2], before[s * 2..s * 2 + 2]);
            }
        }
    }
}
