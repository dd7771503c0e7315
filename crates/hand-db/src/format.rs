//! The database file: one self-checking binary file.
//!
//! ```text
//! offset  size  field
//! 0       8     magic  b"CCHANDDB"
//! 8       4     format version, u32 little-endian (FORMAT_VERSION)
//! 12      4     header length H, u32 LE
//! 16      H     header, UTF-8 JSON (DbHeader: dims, entries, seed, pipeline config, sampling)
//! ..      8     index length L, u64 LE
//! ..      L     the som-index (its own to_bytes format, itself versioned and checksummed)
//! ..      8     projection length P, u64 LE (version 2 on; 0 = features indexed as computed)
//! ..      P     the feature projection (`Projection::to_bytes`)
//! ..      8     regressor length R, u64 LE (version 3 on; 0 = none)
//! ..      R     the angle regressor (`Regressor::to_bytes`)
//! ..      8     network length N, u64 LE (version 4 on; 0 = none)
//! ..      N     the network (`Net::to_bytes`)
//! ..      4·N   individual id of every entry, u32 LE
//! end−32  32    BLAKE3 of every byte before it
//! ```

use std::io::Write;
use std::path::Path;

use crate::DbError;

/// The file's first eight bytes.
pub const MAGIC: [u8; 8] = *b"CCHANDDB";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 4;

/// The oldest version this build reads (version 1 has no projection section, version 2 no
/// regressor section, version 3 no network section).
pub const OLDEST_READABLE_VERSION: u32 = 1;
const CHECKSUM_LEN: usize = 32;

/// The three sections of a file, still encoded.
pub(crate) struct Sections<'a> {
    pub header: &'a [u8],
    pub index: &'a [u8],
    /// Empty when the file has no projection.
    pub projection: &'a [u8],
    /// Empty when the file has no regressor.
    pub regressor: &'a [u8],
    /// Empty when the file has no network.
    pub net: &'a [u8],
    pub individuals: &'a [u8],
}

/// Streams the sections into `w` with magic, version and a trailing checksum (no second copy
/// of the index in memory, which matters for a million entries).
pub(crate) fn encode_to<W: Write>(
    w: &mut W,
    header: &[u8],
    index: &[u8],
    projection: &[u8],
    regressor: &[u8],
    net: &[u8],
    individuals: &[u32],
) -> std::io::Result<()> {
    let mut hasher = blake3::Hasher::new();
    let mut put = |w: &mut W, b: &[u8]| -> std::io::Result<()> {
        hasher.update(b);
        w.write_all(b)
    };
    put(w, &MAGIC)?;
    put(w, &FORMAT_VERSION.to_le_bytes())?;
    put(w, &(header.len() as u32).to_le_bytes())?;
    put(w, header)?;
    put(w, &(index.len() as u64).to_le_bytes())?;
    put(w, index)?;
    put(w, &(projection.len() as u64).to_le_bytes())?;
    put(w, projection)?;
    put(w, &(regressor.len() as u64).to_le_bytes())?;
    put(w, regressor)?;
    put(w, &(net.len() as u64).to_le_bytes())?;
    put(w, net)?;
    let mut buf = Vec::with_capacity(4096);
    for chunk in individuals.chunks(1024) {
        buf.clear();
        for id in chunk {
            buf.extend_from_slice(&id.to_le_bytes());
        }
        put(w, &buf)?;
    }
    let sum = hasher.finalize();
    w.write_all(sum.as_bytes())
}

/// Checks magic, version and checksum and splits the file image into its sections.
pub(crate) fn decode<'a>(bytes: &'a [u8], origin: &str) -> Result<Sections<'a>, DbError> {
    let corrupt = |what: String| DbError::Corrupt {
        origin: origin.to_string(),
        what,
    };
    if bytes.len() < 8 || bytes[..8] != MAGIC {
        return Err(DbError::NotADatabase {
            origin: origin.to_string(),
        });
    }
    if bytes.len() < 16 + 8 + CHECKSUM_LEN {
        return Err(corrupt(format!(
            "truncated: {} bytes is shorter than the smallest database",
            bytes.len()
        )));
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if !(OLDEST_READABLE_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(DbError::Version {
            origin: origin.to_string(),
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let body_len = bytes.len() - CHECKSUM_LEN;
    let (body, sum) = bytes.split_at(body_len);
    if blake3::hash(body).as_bytes() != sum {
        return Err(corrupt(
            "checksum mismatch (the file is truncated or damaged)".to_string(),
        ));
    }
    let header_len = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]) as usize;
    let header_end = 16usize
        .checked_add(header_len)
        .filter(|&e| e + 8 <= body_len)
        .ok_or_else(|| corrupt(format!("header length {header_len} runs past the end")))?;
    let header = &body[16..header_end];
    // A section: its u64 LE length at `at`, then its bytes; returns it and where it ends.
    let section = |at: usize, what: &str| -> Result<(&'a [u8], usize), DbError> {
        let len8: [u8; 8] = body
            .get(at..at + 8)
            .and_then(|b| b.try_into().ok())
            .ok_or_else(|| corrupt(format!("the {what} length runs past the end")))?;
        let len = u64::from_le_bytes(len8);
        let start = at + 8;
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| start.checked_add(l))
            .filter(|&e| e <= body_len)
            .ok_or_else(|| corrupt(format!("{what} length {len} runs past the end")))?;
        Ok((&body[start..end], end))
    };
    let (index, index_end) = section(header_end, "index")?;
    let (projection, projection_end) = if version >= 2 {
        section(index_end, "projection")?
    } else {
        (&body[index_end..index_end], index_end)
    };
    let (regressor, regressor_end) = if version >= 3 {
        section(projection_end, "regressor")?
    } else {
        (&body[projection_end..projection_end], projection_end)
    };
    let (net, individuals_start) = if version >= 4 {
        section(regressor_end, "network")?
    } else {
        (&body[regressor_end..regressor_end], regressor_end)
    };
    let individuals = &body[individuals_start..];
    if individuals.len() % 4 != 0 {
        return Err(corrupt(format!(
            "individual ids section has {} bytes, not a multiple of 4",
            individuals.len()
        )));
    }
    Ok(Sections {
        header,
        index,
        projection,
        regressor,
        net,
        individuals,
    })
}

/// Writes to `path` atomically (copycat-base's one helper: a temporary file beside it,
/// synced, then renamed over the target).
pub(crate) fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut copycat_base::atomic::AtomicFile) -> std::io::Result<()>,
) -> Result<(), DbError> {
    copycat_base::write_atomic_with(path, fill).map_err(|source| DbError::Io {
        path: path.to_path_buf(),
        source,
    })
}
