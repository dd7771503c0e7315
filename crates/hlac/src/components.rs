//! Removal of small connected components from a binary mask, by runs: each row's runs of
//! object pixels are joined (union-find) with the 8-connected runs of the row above, so the
//! cost is in runs, not pixels.

/// A run of object pixels `[start, end)` in `row`.
#[derive(Clone, Copy, Debug)]
struct Run {
    row: u32,
    start: u32,
    end: u32,
}

/// Reusable buffers.
#[derive(Default, Debug, Clone)]
pub(crate) struct Components {
    runs: Vec<Run>,
    parent: Vec<u32>,
    area: Vec<u32>,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

impl Components {
    /// Clears the 8-connected components of `mask` (row `y` at `mask[y * stride + offset..]`,
    /// `width` pixels, non-zero = object) whose area is below `min_fraction` of the largest
    /// one's. Returns the area kept.
    pub(crate) fn keep_large(
        &mut self,
        mask: &mut [u8],
        width: usize,
        height: usize,
        stride: usize,
        offset: usize,
        min_fraction: f32,
    ) -> usize {
        self.runs.clear();
        self.parent.clear();
        let mut prev = 0..0;
        for y in 0..height {
            let row = &mask[y * stride + offset..][..width];
            let first = self.runs.len();
            let mut x = 0;
            while x < width {
                // Eight background pixels at a time.
                if x + 8 <= width && row[x..x + 8] == [0u8; 8] {
                    x += 8;
                    continue;
                }
                if row[x] == 0 {
                    x += 1;
                    continue;
                }
                let start = x;
                while x + 8 <= width && row[x..x + 8] == [1u8; 8] {
                    x += 8;
                }
                while x < width && row[x] != 0 {
                    x += 1;
                }
                let id = self.runs.len() as u32;
                self.runs.push(Run {
                    row: y as u32,
                    start: start as u32,
                    end: x as u32,
                });
                self.parent.push(id);
                // Join the runs above that touch this one, diagonals included.
                for j in prev.clone() {
                    let r = self.runs[j];
                    if r.end + 1 > start as u32 && r.start < x as u32 + 1 {
                        let (a, b) = (find(&mut self.parent, j as u32), find(&mut self.parent, id));
                        if a != b {
                            let (lo, hi) = (a.min(b), a.max(b));
                            self.parent[hi as usize] = lo;
                        }
                    }
                }
            }
            prev = first..self.runs.len();
        }
        self.area.clear();
        self.area.resize(self.runs.len(), 0);
        for i in 0..self.runs.len() {
            let root = find(&mut self.parent, i as u32) as usize;
            self.area[root] += self.runs[i].end - self.runs[i].start;
        }
        let largest = self.area.iter().copied().max().unwrap_or(0);
        let min_area = (largest as f32 * min_fraction).ceil() as u32;
        let mut kept = 0;
        for i in 0..self.runs.len() {
            let root = find(&mut self.parent, i as u32) as usize;
            let r = self.runs[i];
            if self.area[root] < min_area {
                let row = &mut mask[r.row as usize * stride + offset..][..width];
                row[r.start as usize..r.end as usize].fill(0);
            } else {
                kept += (r.end - r.start) as usize;
            }
        }
        kept
    }
}

impl Components {
    /// Labels the 8-connected components of `mask` (packed, `width` × `height`, non-zero =
    /// object, or with `invert` zero = object): runs, their roots and each root's area.
    fn label(&mut self, mask: &[u8], width: usize, height: usize, invert: bool) {
        self.runs.clear();
        self.parent.clear();
        // Masks are 0/1: a run of the wanted value `want` is skipped eight bytes at a time
        // where the row is uniform.
        let want = u8::from(!invert);
        let (all_on, all_off) = ([want; 8], [1 - want; 8]);
        let on = |v: u8| (v != 0) != invert;
        let mut prev = 0..0;
        for y in 0..height {
            let row = &mask[y * width..][..width];
            let first = self.runs.len();
            let mut x = 0;
            while x < width {
                if x + 8 <= width && row[x..x + 8] == all_off {
                    x += 8;
                    continue;
                }
                if !on(row[x]) {
                    x += 1;
                    continue;
                }
                let start = x;
                while x + 8 <= width && row[x..x + 8] == all_on {
                    x += 8;
                }
                while x < width && on(row[x]) {
                    x += 1;
                }
                let id = self.runs.len() as u32;
                self.runs.push(Run {
                    row: y as u32,
                    start: start as u32,
                    end: x as u32,
                });
                self.parent.push(id);
                for j in prev.clone() {
                    let r = self.runs[j];
                    if r.end + 1 > start as u32 && r.start < x as u32 + 1 {
                        let (a, b) = (find(&mut self.parent, j as u32), find(&mut self.parent, id));
                        if a != b {
                            let (lo, hi) = (a.min(b), a.max(b));
                            self.parent[hi as usize] = lo;
                        }
                    }
                }
            }
            prev = first..self.runs.len();
        }
        self.area.clear();
        self.area.resize(self.runs.len(), 0);
        for i in 0..self.runs.len() {
            let root = find(&mut self.parent, i as u32) as usize;
            self.parent[i] = root as u32;
            self.area[root] += self.runs[i].end - self.runs[i].start;
        }
    }

    /// Keeps only the largest 8-connected object component of the packed `mask` (the first
    /// in raster order among equals); returns its area.
    pub(crate) fn keep_largest(&mut self, mask: &mut [u8], width: usize, height: usize) -> usize {
        self.label(mask, width, height, false);
        let mut best = (0u32, usize::MAX);
        for (i, &a) in self.area.iter().enumerate() {
            if a > best.0 {
                best = (a, i);
            }
        }
        for i in 0..self.runs.len() {
            if self.parent[i] as usize != best.1 {
                let r = self.runs[i];
                mask[r.row as usize * width..][r.start as usize..r.end as usize].fill(0);
            }
        }
        best.0 as usize
    }

    /// Fills the holes of the packed `mask` (background components that touch no image
    /// border) of area at most `max_area`; returns the pixels filled.
    pub(crate) fn fill_holes(
        &mut self,
        mask: &mut [u8],
        width: usize,
        height: usize,
        max_area: f32,
    ) -> usize {
        self.label(mask, width, height, true);
        // Roots that reach the border are the outside, not holes.
        let mut outside = vec![false; self.runs.len()];
        for (i, r) in self.runs.iter().enumerate() {
            if r.row == 0 || r.row as usize + 1 == height || r.start == 0 || r.end as usize == width
            {
                outside[self.parent[i] as usize] = true;
            }
        }
        let mut filled = 0;
        for i in 0..self.runs.len() {
            let root = self.parent[i] as usize;
            if !outside[root] && self.area[root] as f32 <= max_area {
                let r = self.runs[i];
                mask[r.row as usize * width..][r.start as usize..r.end as usize].fill(1);
                filled += (r.end - r.start) as usize;
            }
        }
        filled
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_blobs_go_large_ones_stay() {
        let (w, h) = (12, 6);
        let mut m = vec![0u8; w * h];
        // A 4×4 block (16), a diagonal neighbour pixel joining it, a far 1-pixel speck.
        for y in 1..5 {
            for x in 1..5 {
                m[y * w + x] = 1;
            }
        }
        m[5 * w + 5] = 1;
        m[w + 10] = 1;
        let mut c = Components::default();
        let kept = c.keep_large(&mut m, w, h, w, 0, 0.2);
        assert_eq!(kept, 17);
        assert_eq!(m[w + 10], 0);
        assert_eq!(m[5 * w + 5], 1);
    }

    #[test]
    fn the_largest_component_stays_and_small_holes_fill() {
        let (w, h) = (10, 8);
        let mut m = vec![0u8; w * h];
        // A 6×6 ring with a 1-pixel hole and a 2×2 hole, and a far 2-pixel blob.
        for y in 1..7 {
            for x in 1..7 {
                m[y * w + x] = 1;
            }
        }
        m[2 * w + 2] = 0;
        for y in 4..6 {
            for x in 4..6 {
                m[y * w + x] = 0;
            }
        }
        m[w + 9] = 1;
        m[2 * w + 9] = 1;
        let mut c = Components::default();
        assert_eq!(c.keep_largest(&mut m, w, h), 31);
        assert_eq!(m[w + 9], 0);
        assert_eq!(c.fill_holes(&mut m, w, h, 1.0), 1);
        assert_eq!(m[2 * w + 2], 1);
        assert_eq!(m[4 * w + 4], 0, "a hole larger than max_area stays");
        assert_eq!(c.fill_holes(&mut m, w, h, 4.0), 4);
        assert_eq!(m.iter().filter(|&&v| v == 1).count(), 36);
    }
}
