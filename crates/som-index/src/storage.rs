//! The file format and serde support.
//!
//! A file is a 44-byte header followed by the body, the index's data encoded with postcard:
//!
//! | bytes | content |
//! |---|---|
//! | 0..8 | magic `SOMINDEX` |
//! | 8..12 | format version (u32 LE), currently [`FORMAT_VERSION`] |
//! | 12..16 | feature dimension (u32 LE) |
//! | 16..20 | payload dimension (u32 LE) |
//! | 20..28 | entry count (u64 LE) |
//! | 28..36 | body length in bytes (u64 LE) |
//! | 36..40 | CRC-32 of the body |
//! | 40..44 | CRC-32 of bytes 0..40 |
//!
//! Loading checks, in order: length of the header, magic, version, header checksum, body
//! length, body checksum, decoding, that the body's dimensions and entry count match the
//! header's, and every structural invariant of the index. Any failure is an error that says
//! which check failed; nothing is trusted before it is checked.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::IndexError;
use crate::index::{Index, IndexData};

/// First eight bytes of every index file.
pub const MAGIC: [u8; 8] = *b"SOMINDEX";
/// The format version this build writes. It also reads version 1, whose files held float
/// rows beside the byte rows (version 2 keeps only the bytes when they hold every value).
pub const FORMAT_VERSION: u32 = 2;
/// The oldest format version this build reads.
pub const OLDEST_READABLE_VERSION: u32 = 1;
/// Header length in bytes.
pub const HEADER_LEN: usize = 44;

/// What a file's header says, readable without decoding the body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Format version.
    pub version: u32,
    /// Feature dimension.
    pub feature_dim: usize,
    /// Payload dimension.
    pub payload_dim: usize,
    /// Entry count.
    pub entries: u64,
    /// Body length in bytes.
    pub body_len: u64,
    /// CRC-32 of the body.
    pub body_crc: u32,
}

fn format_err(origin: &str, reason: impl Into<String>) -> IndexError {
    IndexError::Format {
        origin: origin.to_string(),
        reason: reason.into(),
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut x = [0u8; 8];
    x.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(x)
}

/// Parses and checks a header (`bytes` may be the whole file or just its start).
pub fn read_header(bytes: &[u8], origin: &str) -> Result<Header, IndexError> {
    if bytes.len() < HEADER_LEN {
        return Err(format_err(
            origin,
            format!(
                "truncated: {} bytes, shorter than the {HEADER_LEN}-byte header",
                bytes.len()
            ),
        ));
    }
    if bytes[0..8] != MAGIC {
        return Err(format_err(origin, "bad magic number: not a som-index file"));
    }
    let version = u32_at(bytes, 8);
    if !(OLDEST_READABLE_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(IndexError::Version {
            origin: origin.to_string(),
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    if crc32fast::hash(&bytes[0..40]) != u32_at(bytes, 40) {
        return Err(format_err(
            origin,
            "header checksum mismatch: the header is corrupted",
        ));
    }
    Ok(Header {
        version,
        feature_dim: u32_at(bytes, 12) as usize,
        payload_dim: u32_at(bytes, 16) as usize,
        entries: u64_at(bytes, 20),
        body_len: u64_at(bytes, 28),
        body_crc: u32_at(bytes, 36),
    })
}

impl Index {
    /// The index as bytes (header + postcard body), as [`save`](Self::save) writes them.
    pub fn to_bytes(&self) -> Vec<u8> {
        let body = postcard::to_allocvec(&self.d)
            .expect("postcard encodes plain vectors and numbers into memory without failure");
        let mut out = Vec::with_capacity(HEADER_LEN + body.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(self.feature_dim() as u32).to_le_bytes());
        out.extend_from_slice(&(self.payload_dim() as u32).to_le_bytes());
        out.extend_from_slice(&(self.len() as u64).to_le_bytes());
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
        let hcrc = crc32fast::hash(&out[0..40]);
        out.extend_from_slice(&hcrc.to_le_bytes());
        out.extend_from_slice(&body);
        out
    }

    /// Reads an index from bytes written by [`to_bytes`](Self::to_bytes).
    pub fn from_bytes(bytes: &[u8]) -> Result<Index, IndexError> {
        Self::from_bytes_at(bytes, "<bytes>")
    }

    fn from_bytes_at(bytes: &[u8], origin: &str) -> Result<Index, IndexError> {
        let h = read_header(bytes, origin)?;
        let body = &bytes[HEADER_LEN..];
        if body.len() as u64 != h.body_len {
            return Err(format_err(
                origin,
                format!(
                    "{}: header announces {} body bytes, {} present",
                    if (body.len() as u64) < h.body_len {
                        "truncated"
                    } else {
                        "trailing data"
                    },
                    h.body_len,
                    body.len()
                ),
            ));
        }
        if crc32fast::hash(body) != h.body_crc {
            return Err(format_err(
                origin,
                "body checksum mismatch: the data are corrupted",
            ));
        }
        let (data, rest): (IndexData, &[u8]) = postcard::take_from_bytes(body)
            .map_err(|e| format_err(origin, format!("cannot decode the body: {e}")))?;
        if !rest.is_empty() {
            return Err(format_err(
                origin,
                format!("{} undecoded bytes after the body", rest.len()),
            ));
        }
        if data.feature_dim as usize != h.feature_dim
            || data.payload_dim as usize != h.payload_dim
            || data.entry_row.len() as u64 != h.entries
        {
            return Err(format_err(
                origin,
                "header and body disagree on dimensions or entry count",
            ));
        }
        Index::from_data(data).map_err(|r| format_err(origin, format!("inconsistent index: {r}")))
    }

    /// Writes the index atomically: to a temporary file in the same directory, flushed to disk,
    /// then renamed over `path` (and the directory synced), so `path` always holds either the
    /// old or the new index, never a partial one.
    pub fn save(&self, path: &Path) -> Result<(), IndexError> {
        let io = |source| IndexError::Io {
            path: path.to_path_buf(),
            source,
        };
        copycat_base::write_atomic(path, &self.to_bytes()).map_err(io)
    }

    /// Loads an index saved by [`save`](Self::save).
    pub fn load(path: &Path) -> Result<Index, IndexError> {
        let bytes = copycat_base::read_bounded(path, copycat_base::files::MAX_DATABASE_FILE)
            .map_err(|source| IndexError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        Self::from_bytes_at(&bytes, &path.display().to_string())
    }

    /// Loads an index and checks its dimensions before decoding the body: a file of another
    /// feature or payload dimension is a [`IndexError::WrongDimensions`].
    pub fn load_expecting(
        path: &Path,
        feature_dim: usize,
        payload_dim: usize,
    ) -> Result<Index, IndexError> {
        let bytes = copycat_base::read_bounded(path, copycat_base::files::MAX_DATABASE_FILE)
            .map_err(|source| IndexError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        let origin = path.display().to_string();
        let h = read_header(&bytes, &origin)?;
        if h.feature_dim != feature_dim || h.payload_dim != payload_dim {
            return Err(IndexError::WrongDimensions {
                origin,
                expected_feature: feature_dim,
                expected_payload: payload_dim,
                found_feature: h.feature_dim,
                found_payload: h.payload_dim,
            });
        }
        Self::from_bytes_at(&bytes, &origin)
    }
}

impl Serialize for Index {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.d.serialize(s)
    }
}

/// Deserialising validates like [`Index::from_bytes`] (minus the header and checksum, which
/// belong to the file format), so an embedded index is never inconsistent.
impl<'de> Deserialize<'de> for Index {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let data = IndexData::deserialize(d)?;
        Index::from_data(data).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{Synthetic, SyntheticSpec};
    use crate::{IndexConfig, SearchScratch};

    /// A version 1 file (float rows beside the byte rows) loads into the byte-only index.
    #[test]
    fn version_1_files_with_both_tables_load() {
        let synth = Synthetic::new(SyntheticSpec {
            feature_dim: 16,
            payload_dim: 3,
            ..Default::default()
        });
        let (f, p) = synth.generate(200);
        let index = Index::build(&f, 16, &p, 3, &IndexConfig::default()).unwrap();
        assert!(index.uses_byte_storage() && index.d.features.is_empty());
        let mut old = index.d.clone();
        old.features = old.features_u8.iter().map(|&v| v as f32).collect();
        let body = postcard::to_allocvec(&old).unwrap();
        let mut v1 = Vec::new();
        v1.extend_from_slice(&MAGIC);
        v1.extend_from_slice(&1u32.to_le_bytes());
        v1.extend_from_slice(&16u32.to_le_bytes());
        v1.extend_from_slice(&3u32.to_le_bytes());
        v1.extend_from_slice(&200u64.to_le_bytes());
        v1.extend_from_slice(&(body.len() as u64).to_le_bytes());
        v1.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
        let h = crc32fast::hash(&v1[0..40]);
        v1.extend_from_slice(&h.to_le_bytes());
        v1.extend_from_slice(&body);
        let back = Index::from_bytes(&v1).unwrap();
        assert_eq!(back, index);
        // Float and byte tables that disagree are rejected.
        old.features[5] += 0.5;
        let mut bad = v1[..HEADER_LEN].to_vec();
        let body = postcard::to_allocvec(&old).unwrap();
        bad[28..36].copy_from_slice(&(body.len() as u64).to_le_bytes());
        bad[36..40].copy_from_slice(&crc32fast::hash(&body).to_le_bytes());
        let h = crc32fast::hash(&bad[0..40]);
        bad[40..44].copy_from_slice(&h.to_le_bytes());
        bad.extend_from_slice(&body);
        let e = Index::from_bytes(&bad).unwrap_err();
        assert!(
            e.to_string().contains("byte and float features differ"),
            "{e}"
        );
    }

    /// Inserting a value a byte cannot hold turns the rows into floats; nothing is lost.
    #[test]
    fn a_non_integer_insert_switches_to_float_rows() {
        let synth = Synthetic::new(SyntheticSpec {
            feature_dim: 16,
            payload_dim: 3,
            ..Default::default()
        });
        let (f, p) = synth.generate(300);
        let mut index = Index::build(
            &f[..200 * 16],
            16,
            &p[..200 * 3],
            3,
            &IndexConfig::default(),
        )
        .unwrap();
        assert!(index.uses_byte_storage());
        for i in 200..250 {
            index
                .insert(&f[i * 16..(i + 1) * 16], &p[i * 3..(i + 1) * 3])
                .unwrap();
        }
        assert!(index.uses_byte_storage());
        let odd: Vec<f32> = f[250 * 16..251 * 16].iter().map(|v| v + 0.25).collect();
        let e = index.insert(&odd, &p[250 * 3..251 * 3]).unwrap();
        assert!(!index.uses_byte_storage());
        for i in 251..300 {
            index
                .insert(&f[i * 16..(i + 1) * 16], &p[i * 3..(i + 1) * 3])
                .unwrap();
        }
        assert_eq!(index.feature(e), &odd[..]);
        for i in [0usize, 199, 200, 249, 251, 299] {
            assert_eq!(index.feature(i as u32), &f[i * 16..(i + 1) * 16]);
        }
        let mut s = SearchScratch::new();
        assert_eq!(
            index.search_exhaustive(&odd, 1, &mut s).unwrap()[0].entry,
            e
        );
        assert_eq!(Index::from_bytes(&index.to_bytes()).unwrap(), index);
    }
}
