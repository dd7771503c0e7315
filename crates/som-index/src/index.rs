//! The layered index: building, accessors, the three searches and incremental insertion.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};
use som::distance::{
    squared_euclidean, squared_euclidean_bounded, squared_euclidean_bytes_rows,
    squared_euclidean_u8_bounded,
};

use crate::config::IndexConfig;
use crate::error::IndexError;

/// Stable id of an entry: the position of the item in the data given to [`Index::build`], then
/// consecutive ids for inserted entries. Never changes, whatever reorganisation happens.
pub type EntryId = u32;
/// Id of a bottom class. Stable across insertions (a split keeps the old id for one half and
/// appends a new id for the other).
pub type ClassId = u32;

/// Exhaustive searches over at least this many entries use two threads.
const PARALLEL_EXHAUSTIVE: usize = 8192;

/// Byte rows whose distances a class scan computes in one call (a stack buffer of them).
const ROWS_AT_ONCE: usize = 64;

/// Marks a storage row that holds no entry.
pub(crate) const DEAD: u32 = u32::MAX;

/// One search result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// The entry found.
    pub entry: EntryId,
    /// Squared Euclidean distance from the query to the entry's features (eq. 4).
    pub distance: f32,
    /// The entry's bottom class (pass it as `from` to the next neighbourhood search).
    pub class: ClassId,
}

/// Where a bottom class's members live: rows `start .. start + len` of the storage, with room
/// for `cap` rows. Members of a class are always adjacent, so a tracked query reads a few
/// contiguous blocks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct Block {
    pub start: u32,
    pub len: u32,
    pub cap: u32,
}

/// An upper layer: classes of classes of the layer below.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Layer {
    pub features: Vec<f32>,
    pub payloads: Vec<f32>,
    pub children: Vec<Vec<u32>>,
}

impl Layer {
    fn len(&self) -> usize {
        self.children.len()
    }
}

/// Everything that is stored; [`Index`] adds derived lookups.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct IndexData {
    pub config: IndexConfig,
    pub feature_dim: u32,
    pub payload_dim: u32,
    /// Storage rows, class after class, as `f32`; empty when `features_u8` holds them.
    pub features: Vec<f32>,
    /// The storage rows as bytes when every feature is an integer in 0..=255 (lossless;
    /// searches read a quarter of the bytes and the index takes a quarter of the memory),
    /// else empty. Exactly one of the two tables is in use (format version 1 files held both;
    /// loading drops their float rows).
    pub features_u8: Vec<u8>,
    pub payloads: Vec<f32>,
    pub row_entry: Vec<u32>,
    /// Per entry.
    pub entry_row: Vec<u32>,
    pub entry_class: Vec<u32>,
    /// Per bottom class.
    pub blocks: Vec<Block>,
    pub class_features: Vec<f32>,
    pub class_payloads: Vec<f32>,
    pub neighbours: Vec<Vec<u32>>,
    /// Upper layers, top first.
    pub upper: Vec<Layer>,
}

impl IndexData {
    /// Whether the rows are held as bytes.
    pub(crate) fn bytes_mode(&self) -> bool {
        !self.features_u8.is_empty()
    }

    /// Holds the rows as bytes when every value is an integer in 0..=255: the float rows
    /// would cost four times the memory for the same values.
    pub(crate) fn compact_rows(&mut self) {
        if !self.features.is_empty() && self.features.iter().all(|&v| byte_exact(v)) {
            self.features_u8 = self.features.iter().map(|&v| v as u8).collect();
            self.features = Vec::new();
        }
    }

    /// Rows `start .. start + n` as `f32` (borrowed from float rows, converted from bytes).
    fn rows_f32(&self, start: usize, n: usize) -> Cow<'_, [f32]> {
        let fd = self.feature_dim as usize;
        let range = start * fd..(start + n) * fd;
        if self.bytes_mode() {
            Cow::Owned(self.features_u8[range].iter().map(|&v| v as f32).collect())
        } else {
            Cow::Borrowed(&self.features[range])
        }
    }

    /// Writes consecutive rows from `at` into the table in use (values must be byte-exact
    /// when the rows are bytes).
    fn write_rows(&mut self, at: usize, f: &[f32]) {
        let fd = self.feature_dim as usize;
        if self.bytes_mode() {
            for (o, &v) in self.features_u8[at * fd..at * fd + f.len()]
                .iter_mut()
                .zip(f)
            {
                *o = v as u8;
            }
        } else {
            self.features[at * fd..at * fd + f.len()].copy_from_slice(f);
        }
    }

    /// Gives up the byte rows for float rows (an entry a byte cannot hold was inserted).
    fn switch_to_float_rows(&mut self) {
        if self.bytes_mode() {
            self.features = self.features_u8.iter().map(|&v| v as f32).collect();
            self.features_u8 = Vec::new();
        }
    }
}

/// A layered, self-organised index of entries (a feature vector paired with a payload vector).
///
/// Bottom classes hold about `class_size` entries each, between
/// [`IndexConfig::class_size_range`] always; each knows its neighbour classes (nearest in
/// payload space); upper layers cluster the classes below them. See the crate page.
#[derive(Clone, Debug, PartialEq)]
pub struct Index {
    pub(crate) d: IndexData,
    /// `parents[l][x]`: the class of layer `upper[l]` holding class `x` of the layer below.
    pub(crate) parents: Vec<Vec<u32>>,
}

/// What the last search read: how many class representatives it compared the query with, and
/// how many bottom classes and entries it scanned. Tracking searches read a bounded amount
/// whatever the query (see [`Index::search_tracked`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SearchWork {
    /// Representatives (of every layer) compared with the query.
    pub representatives: usize,
    /// Bottom classes scanned (each scanned class counted once).
    pub classes: usize,
    /// Entries compared with the query.
    pub entries: usize,
}

/// Reusable buffers for searches: create one per thread and pass it to every search; after the
/// first few queries no search allocates.
#[derive(Clone, Debug, Default)]
pub struct SearchScratch {
    hits: Vec<Hit>,
    hits2: Vec<Hit>,
    qbytes: Vec<u8>,
    a: Vec<(f32, u32)>,
    b: Vec<(f32, u32)>,
    probe: Vec<u32>,
    top: Vec<f32>,
    stamp: Vec<u32>,
    tick: u32,
    work: SearchWork,
}

impl SearchScratch {
    /// Empty buffers; they grow to what the searches need.
    pub fn new() -> Self {
        Self::default()
    }

    /// What the last search read.
    pub fn work(&self) -> SearchWork {
        self.work
    }

    fn begin(&mut self, k: usize, classes: usize) {
        self.hits.clear();
        self.hits.reserve(k + 1);
        if self.stamp.len() < classes {
            self.stamp.resize(classes, 0);
        }
        self.tick = self.tick.wrapping_add(1);
        if self.tick == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.tick = 1;
        }
    }

    /// Marks class `c` visited; false if it already was during this query.
    #[inline]
    fn visit(&mut self, c: usize) -> bool {
        if self.stamp[c] == self.tick {
            false
        } else {
            self.stamp[c] = self.tick;
            true
        }
    }
}

/// Whether hit `a` (distance, entry) ranks before `b`: the nearer, then the lower entry.
/// Written with `|` and `&`, which evaluate both sides, so that it compiles to flag
/// arithmetic: as short-circuit `||` and `&&` it was a branch that mispredicted on about a
/// third of the offers (callgrind's branch model).
#[inline]
fn better(a: (f32, u32), b: (f32, u32)) -> bool {
    (a.0 < b.0) | ((a.0 == b.0) & (a.1 < b.1))
}

#[inline]
fn offer(hits: &mut Vec<Hit>, k: usize, h: Hit) {
    if hits.len() == k {
        let last = hits[k - 1];
        if !better((h.distance, h.entry), (last.distance, last.entry)) {
            return;
        }
        hits.pop();
    }
    let pos = hits.partition_point(|x| better((x.distance, x.entry), (h.distance, h.entry)));
    hits.insert(pos, h);
}

fn keep_best(v: &mut Vec<(f32, u32)>, keep: usize) {
    let cmp = |x: &(f32, u32), y: &(f32, u32)| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1));
    if v.len() > keep {
        v.select_nth_unstable_by(keep - 1, cmp);
        v.truncate(keep);
    }
    v.sort_unstable_by(cmp);
}

/// Offers representative `id` to a layer's candidates `out`, unless its distance provably
/// exceeds the `keep`-th best seen so far (`top`: the best distances, ascending, at most
/// `keep`). Distances abandoned early are dropped; finished ones are exact.
#[inline]
fn push_pruned(
    q: &[f32],
    rep: &[f32],
    id: u32,
    keep: usize,
    out: &mut Vec<(f32, u32)>,
    top: &mut Vec<f32>,
) {
    let bound = if top.len() >= keep {
        top[keep - 1]
    } else {
        f32::INFINITY
    };
    let d = squared_euclidean_bounded(q, rep, bound);
    if d <= bound {
        out.push((d, id));
        let pos = top.partition_point(|&x| x <= d);
        if pos < keep {
            if top.len() >= keep {
                top.pop();
            }
            top.insert(pos, d);
        }
    }
}

/// Bytes of an item (a representative, a class's rows) requested ahead of its scan.
#[cfg(target_arch = "x86_64")]
const PREFETCH_BYTES: usize = 1024;

/// Asks the CPU to start loading the first [`PREFETCH_BYTES`] of `data` into cache, so the
/// next scan does not begin with a full memory latency: the searches hop between
/// representatives and classes scattered over megabytes, each read once per frame (no
/// effect on results).
#[inline(always)]
fn prefetch<T>(data: &[T]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = data.as_ptr().cast::<i8>();
        let n = size_of_val(data).min(PREFETCH_BYTES);
        for off in (0..n).step_by(64) {
            // SAFETY: a prefetch only hints the cache; `off` stays inside `data`.
            #[allow(unused_unsafe)]
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(p.add(off))
            };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = data;
}

/// Whether `v` is stored exactly by a byte.
#[inline]
fn byte_exact(v: f32) -> bool {
    // A cast round trip, not `fract()`: on baseline x86-64 `fract` is a libm call, and this
    // runs on every component of every query.
    (0.0..=255.0).contains(&v) && (v as u8) as f32 == v
}

fn check_vector(what: &'static str, v: &[f32], dim: usize) -> Result<(), IndexError> {
    if v.len() != dim {
        return Err(IndexError::Dimension {
            what,
            expected: dim,
            got: v.len(),
        });
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(IndexError::NonFinite {
            what,
            component: i,
            value: v[i],
        });
    }
    Ok(())
}

fn mean_rows(rows: &[f32], dim: usize, which: impl Iterator<Item = usize>, out: &mut [f32]) {
    out.iter_mut().for_each(|v| *v = 0.0);
    let mut n = 0usize;
    for r in which {
        for (o, &x) in out.iter_mut().zip(&rows[r * dim..(r + 1) * dim]) {
            *o += x;
        }
        n += 1;
    }
    let inv = 1.0 / n.max(1) as f32;
    out.iter_mut().for_each(|v| *v *= inv);
}

impl Index {
    /// Builds the index: self-organises the bottom classes from the data (`features`:
    /// `n × feature_dim` row-major; `payloads`: `n × payload_dim`), then each upper layer from
    /// the classes below it, and stores the entries class by class. Entry `i` is item `i`.
    pub fn build(
        features: &[f32],
        feature_dim: usize,
        payloads: &[f32],
        payload_dim: usize,
        config: &IndexConfig,
    ) -> Result<Index, IndexError> {
        let (fd, pd) = (feature_dim, payload_dim);
        let bottom = som::train(features, fd, payloads, pd, config.bottom_som())?;
        let mut upper = Vec::with_capacity(config.upper_som().len());
        let (mut lf, mut lp) = (
            bottom.class_features().to_vec(),
            bottom.class_payloads().to_vec(),
        );
        for cfg in config.upper_som().iter().rev() {
            let s = som::train(&lf, fd, &lp, pd, cfg)?;
            lf = s.class_features().to_vec();
            lp = s.class_payloads().to_vec();
            upper.push(Layer {
                features: lf.clone(),
                payloads: lp.clone(),
                children: (0..s.class_count())
                    .map(|c| s.members(c).to_vec())
                    .collect(),
            });
        }
        upper.reverse();

        let n = features.len() / fd;
        let c = bottom.class_count();
        let mut d = IndexData {
            config: config.clone(),
            feature_dim: fd as u32,
            payload_dim: pd as u32,
            features: Vec::with_capacity(n * fd),
            features_u8: Vec::new(),
            payloads: Vec::with_capacity(n * pd),
            row_entry: Vec::with_capacity(n),
            entry_row: vec![0; n],
            entry_class: vec![0; n],
            blocks: Vec::with_capacity(c),
            class_features: bottom.class_features().to_vec(),
            class_payloads: bottom.class_payloads().to_vec(),
            neighbours: (0..c).map(|k| bottom.neighbours(k).to_vec()).collect(),
            upper,
        };
        for k in 0..c {
            let m = bottom.members(k);
            d.blocks.push(Block {
                start: d.row_entry.len() as u32,
                len: m.len() as u32,
                cap: m.len() as u32,
            });
            for &i in m {
                let i = i as usize;
                d.entry_row[i] = d.row_entry.len() as u32;
                d.entry_class[i] = k as u32;
                d.row_entry.push(i as u32);
                d.features
                    .extend_from_slice(&features[i * fd..(i + 1) * fd]);
                d.payloads
                    .extend_from_slice(&payloads[i * pd..(i + 1) * pd]);
            }
        }
        d.compact_rows();
        Index::from_data(d).map_err(|reason| IndexError::Format {
            origin: "<build>".into(),
            reason,
        })
    }

    /// Checks every invariant of stored data, so that a damaged or hand-made file can never make
    /// a search panic or return garbage, and derives the parent lookups.
    pub(crate) fn from_data(mut d: IndexData) -> Result<Index, String> {
        let fd = d.feature_dim as usize;
        let pd = d.payload_dim as usize;
        if fd == 0 || pd == 0 {
            return Err("zero dimension".into());
        }
        let rows = d.row_entry.len();
        // Format version 1 kept float rows beside the byte rows; both are checked, then the
        // floats dropped.
        let both = d.bytes_mode() && !d.features.is_empty();
        let table = if d.bytes_mode() {
            d.features_u8.len()
        } else {
            d.features.len()
        };
        if table != rows as u64 as usize * fd || table / fd != rows {
            return Err(format!("{table} feature values for {rows} rows of {fd}"));
        }
        if d.payloads.len() / pd != rows || d.payloads.len() % pd != 0 {
            return Err(format!(
                "{} payload values for {rows} rows of {pd}",
                d.payloads.len()
            ));
        }
        if both && d.features_u8.len() != d.features.len() {
            return Err("byte and float feature tables differ in length".into());
        }
        let e = d.entry_row.len();
        if e == 0 {
            return Err("no entries".into());
        }
        if e != d.entry_class.len() || e >= DEAD as usize {
            return Err("entry tables disagree".into());
        }
        let c = d.blocks.len();
        if c == 0
            || d.class_features.len() != c * fd
            || d.class_payloads.len() != c * pd
            || d.neighbours.len() != c
        {
            return Err("bottom class tables disagree".into());
        }
        for (i, &r) in d.entry_row.iter().enumerate() {
            if r as usize >= rows || d.row_entry[r as usize] as usize != i {
                return Err(format!("entry {i} points at a wrong row"));
            }
            let k = d.entry_class[i] as usize;
            let b = d
                .blocks
                .get(k)
                .ok_or_else(|| format!("entry {i} in unknown class {k}"))?;
            if r < b.start || r - b.start >= b.len {
                return Err(format!("entry {i} lies outside its class {k}"));
            }
        }
        let mut total = 0usize;
        for (k, b) in d.blocks.iter().enumerate() {
            if b.len > b.cap || b.start as u64 + b.cap as u64 > rows as u64 || b.len == 0 {
                return Err(format!("class {k} has a bad block {b:?}"));
            }
            if both {
                let range = b.start as usize * fd..(b.start + b.len) as usize * fd;
                let (f, u) = (&d.features[range.clone()], &d.features_u8[range]);
                if f.iter().zip(u).any(|(&f, &u)| f != u as f32) {
                    return Err(format!("class {k}: byte and float features differ"));
                }
            }
            for r in b.start..b.start + b.len {
                let en = d.row_entry[r as usize];
                if en == DEAD || en as usize >= e || d.entry_class[en as usize] as usize != k {
                    return Err(format!("class {k} holds a row of another class"));
                }
            }
            total += b.len as usize;
        }
        if total != e {
            return Err(format!("classes hold {total} entries, the index has {e}"));
        }
        if both {
            d.features = Vec::new();
        }
        let kmax = d.config.neighbour_count();
        let mut seen = vec![u32::MAX; c];
        for (k, list) in d.neighbours.iter().enumerate() {
            if list.len() > kmax {
                return Err(format!(
                    "class {k} has {} neighbours, more than {kmax}",
                    list.len()
                ));
            }
            for &nb in list {
                if nb as usize >= c || nb as usize == k || seen[nb as usize] == k as u32 {
                    return Err(format!("class {k} has a bad neighbour {nb}"));
                }
                seen[nb as usize] = k as u32;
            }
        }
        for (name, v) in [
            ("features", &d.features),
            ("payloads", &d.payloads),
            ("class features", &d.class_features),
            ("class payloads", &d.class_payloads),
        ] {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(format!("non-finite value in {name}"));
            }
        }
        let layers = d.upper.len();
        if layers != d.config.upper_som().len() {
            return Err(format!(
                "{layers} upper layers, the configuration has {}",
                d.config.upper_som().len()
            ));
        }
        let mut parents = Vec::with_capacity(layers);
        for (l, layer) in d.upper.iter().enumerate() {
            let n = layer.len();
            if n == 0 || layer.features.len() != n * fd || layer.payloads.len() != n * pd {
                return Err(format!("upper layer {l} tables disagree"));
            }
            if layer
                .features
                .iter()
                .chain(&layer.payloads)
                .any(|x| !x.is_finite())
            {
                return Err(format!("non-finite value in upper layer {l}"));
            }
            let below = if l + 1 < layers {
                d.upper[l + 1].len()
            } else {
                c
            };
            let mut parent = vec![u32::MAX; below];
            for (p, ch) in layer.children.iter().enumerate() {
                if ch.is_empty() {
                    return Err(format!("upper layer {l} class {p} is empty"));
                }
                for &x in ch {
                    if x as usize >= below || parent[x as usize] != u32::MAX {
                        return Err(format!("upper layer {l} class {p} has a bad child {x}"));
                    }
                    parent[x as usize] = p as u32;
                }
            }
            if parent.contains(&u32::MAX) {
                return Err(format!("upper layer {l} misses a class of the layer below"));
            }
            parents.push(parent);
        }
        Ok(Index { d, parents })
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.d.entry_row.len()
    }
    /// Always false: an index holds at least one entry.
    pub fn is_empty(&self) -> bool {
        self.d.entry_row.is_empty()
    }
    /// Feature dimension.
    pub fn feature_dim(&self) -> usize {
        self.d.feature_dim as usize
    }
    /// Payload dimension.
    pub fn payload_dim(&self) -> usize {
        self.d.payload_dim as usize
    }
    /// The configuration the index was built with.
    pub fn config(&self) -> &IndexConfig {
        &self.d.config
    }
    fn row_of(&self, e: EntryId) -> usize {
        self.d.entry_row[e as usize] as usize
    }
    /// Features of entry `e` (borrowed from float rows, converted from byte rows). Panics if
    /// `e` is not an entry id (`e >= len()`); see [`try_feature`](Self::try_feature).
    pub fn feature(&self, e: EntryId) -> Cow<'_, [f32]> {
        self.d.rows_f32(self.row_of(e), 1)
    }
    /// Features of entry `e` as stored bytes, when the index holds its rows as bytes
    /// ([`uses_byte_storage`](Self::uses_byte_storage)). Panics if `e >= len()`.
    pub fn feature_bytes(&self, e: EntryId) -> Option<&[u8]> {
        let (r, fd) = (self.row_of(e), self.feature_dim());
        self.d
            .bytes_mode()
            .then(|| &self.d.features_u8[r * fd..(r + 1) * fd])
    }
    /// Payload of entry `e`. Panics if `e >= len()`; see [`try_payload`](Self::try_payload).
    pub fn payload(&self, e: EntryId) -> &[f32] {
        let (r, pd) = (self.row_of(e), self.payload_dim());
        &self.d.payloads[r * pd..(r + 1) * pd]
    }
    /// Bottom class of entry `e`. Panics if `e >= len()`.
    pub fn class_of(&self, e: EntryId) -> ClassId {
        self.d.entry_class[e as usize]
    }
    fn entry_check(&self, e: EntryId) -> Result<(), IndexError> {
        if (e as usize) < self.len() {
            Ok(())
        } else {
            Err(IndexError::UnknownEntry {
                entry: e,
                count: self.len(),
            })
        }
    }
    /// Features of entry `e`, or an error for an unknown id.
    pub fn try_feature(&self, e: EntryId) -> Result<Cow<'_, [f32]>, IndexError> {
        self.entry_check(e).map(|_| self.feature(e))
    }
    /// Payload of entry `e`, or an error for an unknown id.
    pub fn try_payload(&self, e: EntryId) -> Result<&[f32], IndexError> {
        self.entry_check(e).map(|_| self.payload(e))
    }
    /// Number of bottom classes.
    pub fn bottom_class_count(&self) -> usize {
        self.d.blocks.len()
    }
    /// Whether features are held as bytes (every feature an integer in 0..=255, as
    /// binary-contour HLAC counts are): the rows take a quarter of the memory and searches
    /// read a quarter of the bytes, with the same results as float rows.
    pub fn uses_byte_storage(&self) -> bool {
        !self.d.features_u8.is_empty()
    }
    /// Neighbour classes of bottom class `c`, nearest first (payload space). Panics if
    /// `c >= bottom_class_count()`.
    pub fn neighbours(&self, c: ClassId) -> &[ClassId] {
        &self.d.neighbours[c as usize]
    }
    /// Entries of bottom class `c`, in storage order. Panics if `c >= bottom_class_count()`.
    pub fn members(&self, c: ClassId) -> &[EntryId] {
        let b = self.d.blocks[c as usize];
        &self.d.row_entry[b.start as usize..(b.start + b.len) as usize]
    }
    /// Representative features of bottom class `c`. Panics if out of range.
    pub fn class_feature(&self, c: ClassId) -> &[f32] {
        let fd = self.feature_dim();
        &self.d.class_features[c as usize * fd..(c as usize + 1) * fd]
    }
    /// Representative payload of bottom class `c`. Panics if out of range.
    pub fn class_payload(&self, c: ClassId) -> &[f32] {
        let pd = self.payload_dim();
        &self.d.class_payloads[c as usize * pd..(c as usize + 1) * pd]
    }
    /// Size of every bottom class.
    pub fn class_sizes(&self) -> Vec<usize> {
        self.d.blocks.iter().map(|b| b.len as usize).collect()
    }
    /// Number of classes per layer, top first, the bottom layer last.
    pub fn layer_sizes(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.d.upper.iter().map(Layer::len).collect();
        v.push(self.bottom_class_count());
        v
    }
    /// Number of members of every class of upper layer `l` (0 = top).
    pub fn upper_class_sizes(&self, l: usize) -> Vec<usize> {
        self.d
            .upper
            .get(l)
            .map(|x| x.children.iter().map(Vec::len).collect())
            .unwrap_or_default()
    }
    /// `(size, how many bottom classes have it)`, ascending by size.
    pub fn class_size_histogram(&self) -> Vec<(usize, usize)> {
        let mut h = std::collections::BTreeMap::new();
        for b in &self.d.blocks {
            *h.entry(b.len as usize).or_insert(0usize) += 1;
        }
        h.into_iter().collect()
    }

    /// With byte storage and a query of integers in 0..=255 (a camera frame's counts), the
    /// query as bytes, so rows are compared exactly in integers; else `qbytes` is left empty.
    fn prepare_query(&self, q: &[f32], qbytes: &mut Vec<u8>) {
        qbytes.clear();
        if self.d.features_u8.is_empty() {
            return;
        }
        // One branch-free pass (it vectorises; this runs on every query): the saturating cast
        // round-trips exactly for the integers 0..=255 only (NaN casts to 0 ≠ NaN).
        qbytes.resize(q.len(), 0);
        let mut exact = true;
        for (o, &v) in qbytes.iter_mut().zip(q) {
            let b = v as u8;
            exact &= b as f32 == v;
            *o = b;
        }
        if !exact {
            qbytes.clear();
        }
    }

    /// [`Self::query_check`] plus: `from` is a bottom class of this index.
    fn check_from(&self, q: &[f32], from: ClassId, k: usize) -> Result<(), IndexError> {
        self.query_check(q, k)?;
        let count = self.bottom_class_count();
        if from as usize >= count {
            return Err(IndexError::UnknownClass { class: from, count });
        }
        Ok(())
    }

    fn query_check(&self, q: &[f32], k: usize) -> Result<(), IndexError> {
        if k == 0 {
            return Err(IndexError::ZeroK);
        }
        // Fast path for a good query (a counting pass vectorises); the error names the first
        // bad component.
        if q.len() == self.feature_dim() && q.iter().filter(|v| !v.is_finite()).count() == 0 {
            return Ok(());
        }
        check_vector("query", q, self.feature_dim())
    }

    #[inline]
    fn scan_class(&self, c: usize, q: &[f32], qb: &[u8], k: usize, hits: &mut Vec<Hit>) {
        self.scan_class_into(c, q, qb, k, hits, None);
    }

    /// Scans class `c` into `hits` and, when given, also into `also` (two k-best lists fed by
    /// one pass over the rows: a row's distance is computed once, against the looser of the
    /// two bounds, and offered to both). An abandoned distance exceeds both bounds, a finished
    /// one is exact, so each list is what a scan of its own would give.
    #[inline(always)]
    fn scan_class_into(
        &self,
        c: usize,
        q: &[f32],
        qb: &[u8],
        k: usize,
        hits: &mut Vec<Hit>,
        mut also: Option<&mut Vec<Hit>>,
    ) {
        let kth = |h: &Vec<Hit>| {
            if h.len() == k {
                h[k - 1].distance
            } else {
                f32::INFINITY
            }
        };
        // The largest distance either list would still take.
        let bound_of = |hits: &Vec<Hit>, also: Option<&Vec<Hit>>| match also {
            Some(h2) => kth(hits).max(kth(h2)),
            None => kth(hits),
        };
        let fd = self.feature_dim();
        let b = self.d.blocks[c];
        let range = b.start as usize * fd..(b.start + b.len) as usize * fd;
        let ids = &self.d.row_entry[b.start as usize..(b.start + b.len) as usize];
        let pd = self.payload_dim();
        // `r`: the row's place in the class. A row that enters a list is likely to be read
        // for its payload (the tracker's blend), which lies elsewhere: its load starts now.
        let offer_both = |hits: &mut Vec<Hit>, also: &mut Option<&mut Vec<Hit>>, dist, e, r| {
            let at = (b.start as usize + r) * pd;
            prefetch(&self.d.payloads[at..at + pd]);
            let h = Hit {
                entry: e,
                distance: dist,
                class: c as u32,
            };
            offer(hits, k, h);
            if let Some(h2) = also.as_deref_mut() {
                offer(h2, k, h);
            }
        };
        if !self.d.features_u8.is_empty() {
            let rows = &self.d.features_u8[range];
            if !qb.is_empty() {
                // A byte query: the rows' exact distances a block at a time, then offered in
                // order. A row's distance is the same integer with or without the bound
                // (which only abandons rows it rejects), so the lists are the same.
                let mut dist = [0f32; ROWS_AT_ONCE];
                let blocks = rows.chunks(ROWS_AT_ONCE * fd).zip(ids.chunks(ROWS_AT_ONCE));
                for (n, (block, ids)) in blocks.enumerate() {
                    let dist = &mut dist[..ids.len()];
                    squared_euclidean_bytes_rows(qb, block, dist);
                    for (j, (&d, &e)) in dist.iter().zip(ids).enumerate() {
                        let bound = bound_of(hits, also.as_deref());
                        if d <= bound {
                            offer_both(hits, &mut also, d, e, n * ROWS_AT_ONCE + j);
                        }
                    }
                }
                return;
            }
            for (j, (row, &e)) in rows.chunks_exact(fd).zip(ids).enumerate() {
                let bound = bound_of(hits, also.as_deref());
                let dist = squared_euclidean_u8_bounded(q, row, bound);
                if dist <= bound {
                    offer_both(hits, &mut also, dist, e, j);
                }
            }
            return;
        }
        for (j, (row, &e)) in self.d.features[range].chunks_exact(fd).zip(ids).enumerate() {
            let bound = bound_of(hits, also.as_deref());
            let dist = squared_euclidean_bounded(q, row, bound);
            if dist <= bound {
                offer_both(hits, &mut also, dist, e, j);
            }
        }
    }

    /// Starts loading the rows of class `c` (see [`prefetch`]).
    #[inline(always)]
    fn prefetch_class(&self, c: usize) {
        let fd = self.feature_dim();
        let b = self.d.blocks[c];
        let rows = b.start as usize * fd..(b.start + b.len) as usize * fd;
        if self.d.features_u8.is_empty() {
            prefetch(&self.d.features[rows]);
        } else {
            prefetch(&self.d.features_u8[rows]);
        }
    }

    /// Counts class `c` as scanned.
    #[inline]
    fn count(&self, work: &mut SearchWork, c: usize) {
        work.classes += 1;
        work.entries += self.d.blocks[c].len as usize;
    }

    /// The `k` nearest entries to `q` by eq. (4), best first (ties by entry id), over every
    /// entry: the reference the other searches are measured against. From 8,192 entries on it
    /// scans two halves on two rayon threads (same result).
    pub fn search_exhaustive<'s>(
        &self,
        q: &[f32],
        k: usize,
        scratch: &'s mut SearchScratch,
    ) -> Result<&'s [Hit], IndexError> {
        self.query_check(q, k)?;
        self.prepare_query(q, &mut scratch.qbytes);
        scratch.begin(k, 0);
        let c = self.bottom_class_count();
        scratch.work = SearchWork {
            representatives: 0,
            classes: c,
            entries: self.len(),
        };
        if self.len() >= PARALLEL_EXHAUSTIVE && rayon::current_num_threads() > 1 {
            // Two halves on two threads, then a merge: the k best under the total order
            // (distance, entry) are unique, so the result is the sequential one.
            let mid = c / 2;
            let (h1, h2, qb) = (&mut scratch.hits, &mut scratch.hits2, &scratch.qbytes);
            h2.clear();
            h2.reserve(k + 1);
            rayon::join(
                || (0..mid).for_each(|cl| self.scan_class(cl, q, qb, k, h1)),
                || (mid..c).for_each(|cl| self.scan_class(cl, q, qb, k, h2)),
            );
            for h in h2.drain(..) {
                offer(h1, k, h);
            }
        } else {
            for cl in 0..c {
                self.scan_class(cl, q, &scratch.qbytes, k, &mut scratch.hits);
            }
        }
        Ok(&scratch.hits)
    }

    /// Coarse-to-fine search for a first frame: descends from the top layer keeping the
    /// `beam` closest classes per layer, picks the `bottom_beam` closest bottom classes and
    /// scans their members and their neighbour classes' members. Best first.
    pub fn search_coarse<'s>(
        &self,
        q: &[f32],
        k: usize,
        scratch: &'s mut SearchScratch,
    ) -> Result<&'s [Hit], IndexError> {
        self.query_check(q, k)?;
        self.prepare_query(q, &mut scratch.qbytes);
        scratch.work = SearchWork::default();
        self.coarse_classes(q, scratch);
        let c = self.bottom_class_count();
        scratch.begin(k, c);
        self.probe_classes(scratch);
        let probe = std::mem::take(&mut scratch.probe);
        for &cl in &probe {
            self.scan_class(cl as usize, q, &scratch.qbytes, k, &mut scratch.hits);
            self.count(&mut scratch.work, cl as usize);
        }
        scratch.probe = probe;
        Ok(&scratch.hits)
    }

    /// The bottom classes a coarse-to-fine probe scans, in scan order, into `scratch.probe`:
    /// the picks of [`coarse_classes`](Self::coarse_classes) (left in `scratch.a`), then their
    /// neighbour classes, each once (marked visited). Needs `begin` first.
    fn probe_classes(&self, scratch: &mut SearchScratch) {
        let picks = std::mem::take(&mut scratch.a);
        scratch.probe.clear();
        scratch
            .probe
            .reserve(picks.len() * (1 + self.d.config.neighbour_count()));
        for &(_, cl) in &picks {
            if scratch.visit(cl as usize) {
                scratch.probe.push(cl);
            }
        }
        for &(_, cl) in &picks {
            for &nb in &self.d.neighbours[cl as usize] {
                if scratch.visit(nb as usize) {
                    scratch.probe.push(nb);
                }
            }
        }
        scratch.a = picks;
    }

    /// The tracker's per-frame search in one pass: the neighbourhood search of `from`
    /// (exactly [`search_neighbourhood`](Self::search_neighbourhood)'s result, returned
    /// first) and a coarse-to-fine probe (exactly [`search_coarse`](Self::search_coarse)'s
    /// result, second). A class both would scan is read once and its rows offered to both
    /// lists, so a probe landing near the tracked class (the usual case while tracking) costs
    /// only its descent through the representatives and the classes the neighbourhood does not
    /// cover. The work is bounded: the descent compares a fixed number of representatives
    /// per layer, and at most `(1 + neighbour_count) × (1 + bottom_beam)` classes are
    /// scanned, each of at most `class_size_range().1` entries.
    pub fn search_tracked<'s>(
        &self,
        q: &[f32],
        from: ClassId,
        k: usize,
        scratch: &'s mut SearchScratch,
    ) -> Result<(&'s [Hit], &'s [Hit]), IndexError> {
        self.search_tracked_within(q, from, k, usize::MAX, scratch)
    }

    /// [`search_tracked`](Self::search_tracked) reading at most `probe_budget` of the probe's
    /// classes that the neighbourhood does not cover, in the probe's order (its picks best
    /// first, then their neighbour classes). The neighbourhood result is unchanged; the
    /// probe result is the coarse search's over the classes read (exactly it while the
    /// budget is not reached, the usual case when tracking). A probe far from the tracked
    /// classes (a re-acquisition) then costs no more than one close to them: its best picks
    /// are read on this frame, and the rest of their neighbourhood is read by the next
    /// frame's neighbourhood search around the new winner. At most
    /// `1 + neighbour_count + probe_budget` classes are scanned.
    pub fn search_tracked_within<'s>(
        &self,
        q: &[f32],
        from: ClassId,
        k: usize,
        probe_budget: usize,
        scratch: &'s mut SearchScratch,
    ) -> Result<(&'s [Hit], &'s [Hit]), IndexError> {
        self.check_from(q, from, k)?;
        self.prepare_query(q, &mut scratch.qbytes);
        scratch.work = SearchWork::default();
        self.coarse_classes(q, scratch);
        scratch.begin(k, self.bottom_class_count());
        scratch.hits2.clear();
        scratch.hits2.reserve(k + 1);
        self.probe_classes(scratch);
        let local = &self.d.neighbours[from as usize];
        let is_local = |cl: u32| cl == from || local.contains(&cl);
        let (hits, probe_hits, qb) = (&mut scratch.hits, &mut scratch.hits2, &scratch.qbytes);
        let mut scan_local = |cl: u32, next: Option<&u32>, work: &mut SearchWork| {
            if let Some(&n) = next {
                self.prefetch_class(n as usize);
            }
            // A neighbourhood class the probe also covers feeds both lists.
            let also = (scratch.stamp[cl as usize] == scratch.tick).then_some(&mut *probe_hits);
            self.scan_class_into(cl as usize, q, qb, k, hits, also);
            self.count(work, cl as usize);
        };
        self.prefetch_class(from as usize);
        scan_local(from, local.first(), &mut scratch.work);
        for (i, &nb) in local.iter().enumerate() {
            scan_local(nb, local.get(i + 1), &mut scratch.work);
        }
        let mut left = probe_budget;
        let mut outside = scratch.probe.iter().copied().filter(|&cl| !is_local(cl));
        let mut next = outside.next();
        if let Some(n) = next {
            self.prefetch_class(n as usize);
        }
        while let Some(cl) = next {
            if left == 0 {
                break;
            }
            next = outside.next();
            if let (Some(n), true) = (next, left > 1) {
                self.prefetch_class(n as usize);
            }
            self.scan_class(cl as usize, q, qb, k, probe_hits);
            self.count(&mut scratch.work, cl as usize);
            left -= 1;
        }
        Ok((&scratch.hits, &scratch.hits2))
    }

    /// Leaves the chosen bottom classes, best first, in `scratch.a`.
    ///
    /// Each layer keeps the `keep` closest representatives. A representative's distance is
    /// computed with early abandon against the `keep`-th best distance of the layer so far:
    /// an abandoned sum already exceeds it (partial sums only grow), so that representative
    /// could not be kept, and a finished sum is the exact distance. The choice is therefore
    /// the one full distances give, for a fraction of the reads.
    fn coarse_classes(&self, q: &[f32], scratch: &mut SearchScratch) {
        let fd = self.feature_dim();
        let (beam, bottom_beam) = (self.d.config.beam(), self.d.config.bottom_beam());
        let SearchScratch {
            a, b, top, work, ..
        } = scratch;
        // Room for the worst case up front (no layer has more classes than the bottom one),
        // so a query never allocates after the first, whatever classes it visits.
        let most = self.bottom_class_count();
        a.clear();
        a.reserve(most);
        b.reserve(most);
        top.reserve(beam.max(bottom_beam));
        if self.d.upper.is_empty() {
            top.clear();
            for (cl, rep) in self.d.class_features.chunks_exact(fd).enumerate() {
                push_pruned(q, rep, cl as u32, bottom_beam, a, top);
            }
            work.representatives += self.d.class_features.len() / fd;
            keep_best(a, bottom_beam);
            return;
        }
        top.clear();
        for (t, rep) in self.d.upper[0].features.chunks_exact(fd).enumerate() {
            push_pruned(q, rep, t as u32, beam, a, top);
        }
        work.representatives += self.d.upper[0].features.len() / fd;
        let last = self.d.upper.len() - 1;
        keep_best(a, beam);
        for l in 0..=last {
            let (reps, keep) = if l < last {
                (&self.d.upper[l + 1].features, beam)
            } else {
                (&self.d.class_features, bottom_beam)
            };
            b.clear();
            top.clear();
            let children = &self.d.upper[l].children;
            let mut cands = a
                .iter()
                .flat_map(|&(_, p)| &children[p as usize])
                .peekable();
            while let Some(&ch) = cands.next() {
                if let Some(&&n) = cands.peek() {
                    prefetch(&reps[n as usize * fd..(n as usize + 1) * fd]);
                }
                let ch = ch as usize;
                push_pruned(q, &reps[ch * fd..(ch + 1) * fd], ch as u32, keep, b, top);
                work.representatives += 1;
            }
            keep_best(b, keep);
            std::mem::swap(a, b);
        }
    }

    /// Neighbourhood search for tracking: scans the members of class `from` (the previous
    /// frame's answer class) and of its neighbour classes. Best first.
    pub fn search_neighbourhood<'s>(
        &self,
        q: &[f32],
        from: ClassId,
        k: usize,
        scratch: &'s mut SearchScratch,
    ) -> Result<&'s [Hit], IndexError> {
        self.check_from(q, from, k)?;
        self.prepare_query(q, &mut scratch.qbytes);
        scratch.begin(k, 0);
        scratch.work = SearchWork::default();
        self.scan_class(from as usize, q, &scratch.qbytes, k, &mut scratch.hits);
        self.count(&mut scratch.work, from as usize);
        for &nb in &self.d.neighbours[from as usize] {
            self.scan_class(nb as usize, q, &scratch.qbytes, k, &mut scratch.hits);
            self.count(&mut scratch.work, nb as usize);
        }
        Ok(&scratch.hits)
    }

    /// Reserves room for `additional` more entries (avoids reallocation peaks when inserting
    /// many).
    pub fn reserve(&mut self, additional: usize) {
        let (fd, pd) = (self.feature_dim(), self.payload_dim());
        // Inserted entries land in relocated or split blocks: about 1.5 rows per entry.
        let rows = additional + additional / 2;
        if self.d.bytes_mode() {
            self.d.features_u8.reserve(rows * fd);
        } else {
            self.d.features.reserve(rows * fd);
        }
        self.d.payloads.reserve(rows * pd);
        self.d.row_entry.reserve(rows);
        self.d.entry_row.reserve(additional);
        self.d.entry_class.reserve(additional);
    }

    /// Inserts a new entry without rebuilding: it joins the class of its nearest entry
    /// (coarse-to-fine search); a class growing past 1.5× the ideal size splits in two
    /// (2-means, both halves in range), the split propagating up the layers when a parent
    /// grows past its own range; neighbour lists are updated locally (the split class, its
    /// neighbours and theirs). Returns the new entry's id.
    pub fn insert(&mut self, feature: &[f32], payload: &[f32]) -> Result<EntryId, IndexError> {
        self.insert_with(feature, payload, &mut SearchScratch::new())
    }

    /// [`insert`](Self::insert) reusing `scratch` for its search, for inserting many entries
    /// without an allocation per entry.
    pub fn insert_with(
        &mut self,
        feature: &[f32],
        payload: &[f32],
        scratch: &mut SearchScratch,
    ) -> Result<EntryId, IndexError> {
        check_vector("feature", feature, self.feature_dim())?;
        check_vector("payload", payload, self.payload_dim())?;
        let e = self.len();
        if e + 1 >= DEAD as usize
            || self.d.row_entry.len() + 2 * self.d.config.class_size() + 4 >= DEAD as usize
        {
            return Err(IndexError::Full(e));
        }
        let c = self.search_coarse(feature, 1, scratch)?[0].class as usize;
        let (_, hi) = self.d.config.class_size_range();
        let mut b = self.d.blocks[c];
        if b.len == b.cap {
            self.relocate(c, hi as u32 + 1);
            b = self.d.blocks[c];
        }
        let r = (b.start + b.len) as usize;
        let pd = self.payload_dim();
        if self.d.bytes_mode() && !feature.iter().all(|&v| byte_exact(v)) {
            // Bytes can no longer hold every entry exactly: go on with floats.
            self.d.switch_to_float_rows();
        }
        self.d.write_rows(r, feature);
        self.d.payloads[r * pd..(r + 1) * pd].copy_from_slice(payload);
        self.d.row_entry[r] = e as u32;
        self.d.entry_row.push(r as u32);
        self.d.entry_class.push(c as u32);
        self.d.blocks[c].len += 1;
        if self.d.blocks[c].len as usize > hi {
            self.split_bottom(c);
        }
        Ok(e as EntryId)
    }

    /// Appends `cap` empty rows and returns the first.
    fn grow_rows(&mut self, cap: u32) -> u32 {
        let (fd, pd) = (self.feature_dim(), self.payload_dim());
        let start = self.d.row_entry.len() as u32;
        let len = (start as usize + cap as usize) * fd;
        if self.d.bytes_mode() {
            self.d.features_u8.resize(len, 0);
        } else {
            self.d.features.resize(len, 0.0);
        }
        self.d
            .payloads
            .resize(self.d.payloads.len() + cap as usize * pd, 0.0);
        self.d
            .row_entry
            .resize(self.d.row_entry.len() + cap as usize, DEAD);
        start
    }

    /// Moves class `c`'s block to the end of the storage with room for `cap` rows.
    fn relocate(&mut self, c: usize, cap: u32) {
        let (fd, pd) = (self.feature_dim(), self.payload_dim());
        let old = self.d.blocks[c];
        let start = self.grow_rows(cap.max(old.len + 1));
        let (s, n, t) = (old.start as usize, old.len as usize, start as usize);
        if self.d.bytes_mode() {
            self.d.features_u8.copy_within(s * fd..(s + n) * fd, t * fd);
        } else {
            self.d.features.copy_within(s * fd..(s + n) * fd, t * fd);
        }
        self.d.payloads.copy_within(s * pd..(s + n) * pd, t * pd);
        for i in 0..n {
            let en = self.d.row_entry[s + i];
            self.d.row_entry[t + i] = en;
            self.d.row_entry[s + i] = DEAD;
            self.d.entry_row[en as usize] = (t + i) as u32;
        }
        self.d.blocks[c] = Block {
            start,
            len: old.len,
            cap: cap.max(old.len + 1),
        };
    }

    fn split_bottom(&mut self, c: usize) {
        let (fd, pd) = (self.feature_dim(), self.payload_dim());
        let (lo, hi) = self.d.config.class_size_range();
        let b = self.d.blocks[c];
        let (s, n) = (b.start as usize, b.len as usize);
        let local: Vec<u32> = (0..n as u32).collect();
        let block = self.d.rows_f32(s, n).into_owned();
        let (first, second) = som::split_two(&block, fd, &local, lo, hi);
        // Copy both halves out, then write them back: the first into this block, the second
        // into a new block at the end.
        let take = |idx: &[u32], d: &IndexData| -> (Vec<f32>, Vec<f32>, Vec<u32>) {
            let mut f = Vec::with_capacity(idx.len() * fd);
            let mut p = Vec::with_capacity(idx.len() * pd);
            let mut ids = Vec::with_capacity(idx.len());
            for &i in idx {
                let r = s + i as usize;
                f.extend_from_slice(&block[i as usize * fd..(i as usize + 1) * fd]);
                p.extend_from_slice(&d.payloads[r * pd..(r + 1) * pd]);
                ids.push(d.row_entry[r]);
            }
            (f, p, ids)
        };
        let (fa, pa, ia) = take(&first, &self.d);
        let (fb, pb, ib) = take(&second, &self.d);
        let nc = self.d.blocks.len();
        let cap = (hi as u32 + 1).max(ib.len() as u32);
        let t = self.grow_rows(cap) as usize;
        let write =
            |d: &mut IndexData, at: usize, f: &[f32], p: &[f32], ids: &[u32], class: usize| {
                d.write_rows(at, f);
                d.payloads[at * pd..at * pd + p.len()].copy_from_slice(p);
                for (i, &en) in ids.iter().enumerate() {
                    d.row_entry[at + i] = en;
                    d.entry_row[en as usize] = (at + i) as u32;
                    d.entry_class[en as usize] = class as u32;
                }
            };
        write(&mut self.d, s, &fa, &pa, &ia, c);
        for r in s + ia.len()..s + n {
            self.d.row_entry[r] = DEAD;
        }
        write(&mut self.d, t, &fb, &pb, &ib, nc);
        self.d.blocks[c].len = ia.len() as u32;
        self.d.blocks.push(Block {
            start: t as u32,
            len: ib.len() as u32,
            cap,
        });
        // Representatives: the halves' means.
        let mut mf = vec![0.0f32; fd];
        let mut mp = vec![0.0f32; pd];
        mean_rows(&fa, fd, 0..ia.len(), &mut mf);
        mean_rows(&pa, pd, 0..ia.len(), &mut mp);
        self.d.class_features[c * fd..(c + 1) * fd].copy_from_slice(&mf);
        self.d.class_payloads[c * pd..(c + 1) * pd].copy_from_slice(&mp);
        mean_rows(&fb, fd, 0..ib.len(), &mut mf);
        mean_rows(&pb, pd, 0..ib.len(), &mut mp);
        self.d.class_features.extend_from_slice(&mf);
        self.d.class_payloads.extend_from_slice(&mp);
        self.d.neighbours.push(Vec::new());
        self.update_neighbours_after_split(c, nc);
        if !self.d.upper.is_empty() {
            let last = self.d.upper.len() - 1;
            self.attach_child(last, c, nc);
        }
    }

    /// Class `new` was split off class `old` of the layer below `upper[l]`: give it `old`'s
    /// parent, splitting that parent when it grows past its range.
    fn attach_child(&mut self, l: usize, old: usize, new: usize) {
        let (fd, pd) = (self.feature_dim(), self.payload_dim());
        let p = self.parents[l][old] as usize;
        self.d.upper[l].children[p].push(new as u32);
        self.parents[l].push(p as u32);
        let (lo, hi) = self.d.config.upper_som()[l].size_range();
        if self.d.upper[l].children[p].len() <= hi {
            return;
        }
        let children = std::mem::take(&mut self.d.upper[l].children[p]);
        let last = self.d.upper.len() - 1;
        let (first, second) = {
            let (reps, _) = self.layer_below_reps(l, last);
            som::split_two(reps, fd, &children, lo, hi)
        };
        let np = self.d.upper[l].len();
        let mut mf = vec![0.0f32; fd];
        let mut mp = vec![0.0f32; pd];
        for (slot, half) in [(p, &first), (np, &second)] {
            {
                let (reps_f, reps_p) = self.layer_below_reps(l, last);
                mean_rows(reps_f, fd, half.iter().map(|&x| x as usize), &mut mf);
                mean_rows(reps_p, pd, half.iter().map(|&x| x as usize), &mut mp);
            }
            let layer = &mut self.d.upper[l];
            if slot == p {
                layer.features[p * fd..(p + 1) * fd].copy_from_slice(&mf);
                layer.payloads[p * pd..(p + 1) * pd].copy_from_slice(&mp);
                layer.children[p] = half.clone();
            } else {
                layer.features.extend_from_slice(&mf);
                layer.payloads.extend_from_slice(&mp);
                layer.children.push(half.clone());
            }
            for &x in half.iter() {
                self.parents[l][x as usize] = slot as u32;
            }
        }
        if l > 0 {
            self.attach_child(l - 1, p, np);
        }
    }

    /// Features and payloads of the classes of the layer below `upper[l]`.
    fn layer_below_reps(&self, l: usize, last: usize) -> (&[f32], &[f32]) {
        if l == last {
            (&self.d.class_features, &self.d.class_payloads)
        } else {
            (&self.d.upper[l + 1].features, &self.d.upper[l + 1].payloads)
        }
    }

    fn payload_dist(&self, a: usize, b: usize) -> f32 {
        let pd = self.payload_dim();
        squared_euclidean(
            &self.d.class_payloads[a * pd..(a + 1) * pd],
            &self.d.class_payloads[b * pd..(b + 1) * pd],
        )
    }

    /// k nearest of `cands` to class `x` (excluding `x`), nearest first, ties by id.
    fn nearest_among(&self, x: usize, cands: &[u32], k: usize) -> Vec<u32> {
        let mut v: Vec<(f32, u32)> = cands
            .iter()
            .filter(|&&j| j as usize != x)
            .map(|&j| (self.payload_dist(x, j as usize), j))
            .collect();
        v.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        v.dedup_by_key(|p| p.1);
        v.truncate(k);
        v.into_iter().map(|p| p.1).collect()
    }

    /// Local neighbour update after `old` split into `old` and `new`: the two classes choose
    /// among `old`'s neighbours and their neighbours; each of those re-chooses among its own
    /// list plus the two. Small indexes are recomputed exactly.
    fn update_neighbours_after_split(&mut self, old: usize, new: usize) {
        let k = self.d.config.neighbour_count();
        let c = self.bottom_class_count();
        if c <= 4 * (k + 1) {
            self.rebuild_neighbours();
            return;
        }
        let mut cand: Vec<u32> = vec![old as u32, new as u32];
        for &n1 in &self.d.neighbours[old] {
            cand.push(n1);
            cand.extend_from_slice(&self.d.neighbours[n1 as usize]);
        }
        cand.sort_unstable();
        cand.dedup();
        let lo_list = self.nearest_among(old, &cand, k);
        let new_list = self.nearest_among(new, &cand, k);
        for &j in &cand {
            let j = j as usize;
            if j == old || j == new {
                continue;
            }
            let mut own = self.d.neighbours[j].clone();
            own.push(old as u32);
            own.push(new as u32);
            own.sort_unstable();
            own.dedup();
            self.d.neighbours[j] = self.nearest_among(j, &own, k);
        }
        self.d.neighbours[old] = lo_list;
        self.d.neighbours[new] = new_list;
    }

    /// Recomputes every neighbour list exactly (brute force in payload space, parallel). Call
    /// after many insertions to replace the local updates by exact lists.
    pub fn rebuild_neighbours(&mut self) {
        let k = self.d.config.neighbour_count();
        self.d.neighbours = som::neighbour_lists(&self.d.class_payloads, self.payload_dim(), k);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{Synthetic, SyntheticSpec};

    mod ranking {
        use super::super::better;
        use proptest::prelude::*;

        fn distance() -> impl Strategy<Value = f32> {
            prop_oneof![
                proptest::num::f32::ANY,
                0.0f32..4.0,
                Just(-0.0f32),
                Just(0.0f32),
                Just(f32::NAN)
            ]
        }

        proptest! {
            /// The ranking is the short-circuit one for any pair: NaN, zeros of either sign
            /// and ties among them.
            #[test]
            fn better_is_the_short_circuit_ranking(
                a in (distance(), 0u32..4),
                b in (distance(), 0u32..4),
            ) {
                let want = a.0 < b.0 || (a.0 == b.0 && a.1 < b.1);
                prop_assert_eq!(better(a, b), want);
            }
        }
    }

    /// The beam descent with every representative's full distance (the pruned descent's
    /// reference).
    fn descent_full(index: &Index, q: &[f32]) -> Vec<(f32, u32)> {
        let fd = index.feature_dim();
        let d = &index.d;
        let (beam, bottom_beam) = (d.config.beam(), d.config.bottom_beam());
        let mut a: Vec<(f32, u32)> = d.upper[0]
            .features
            .chunks_exact(fd)
            .enumerate()
            .map(|(t, rep)| (squared_euclidean(q, rep), t as u32))
            .collect();
        keep_best(&mut a, beam);
        let last = d.upper.len() - 1;
        for l in 0..=last {
            let (reps, keep) = if l < last {
                (&d.upper[l + 1].features, beam)
            } else {
                (&d.class_features, bottom_beam)
            };
            let mut b = Vec::new();
            for &(_, p) in &a {
                for &ch in &d.upper[l].children[p as usize] {
                    let ch = ch as usize;
                    b.push((
                        squared_euclidean(q, &reps[ch * fd..(ch + 1) * fd]),
                        ch as u32,
                    ));
                }
            }
            keep_best(&mut b, keep);
            a = b;
        }
        a
    }

    #[test]
    fn pruned_descent_picks_what_full_distances_pick() {
        let (fd, pd) = (64, 4);
        let synth = Synthetic::new(SyntheticSpec {
            feature_dim: fd,
            payload_dim: pd,
            seed: 11,
            ..Default::default()
        });
        let (f, p) = synth.generate(2500);
        for (beam, bottom_beam) in [(4, 2), (1, 1), (6, 3)] {
            let config = IndexConfig::builder()
                .beam(beam)
                .bottom_beam(bottom_beam)
                .check()
                .unwrap();
            let index = Index::build(&f, fd, &p, pd, &config).unwrap();
            let mut s = SearchScratch::new();
            let mut q = vec![0.0f32; fd];
            for j in 0..300u64 {
                let i = (j as usize * 7919) % 2500;
                synth.query(
                    &f[i * fd..(i + 1) * fd],
                    j,
                    4.0 + (j % 5) as f32 * 4.0,
                    &mut q,
                );
                index.coarse_classes(&q, &mut s);
                assert_eq!(s.a, descent_full(&index, &q), "query {j}");
                // Every representative is still counted, read in full or abandoned.
                let reps: usize = s.work.representatives;
                assert!(reps >= index.d.upper[0].len());
                s.work = SearchWork::default();
            }
        }
    }
}
