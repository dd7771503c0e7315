//! Files: round trips, atomic saves, and damaged files that must give errors, never panics.

use std::sync::OnceLock;

use proptest::prelude::*;
use som_index::synthetic::{Synthetic, SyntheticSpec};
use som_index::{FORMAT_VERSION, Index, IndexConfig, IndexError};

fn small() -> &'static (Index, Vec<u8>) {
    static I: OnceLock<(Index, Vec<u8>)> = OnceLock::new();
    I.get_or_init(|| {
        let synth = Synthetic::new(SyntheticSpec {
            feature_dim: 8,
            payload_dim: 3,
            integer_features: false,
            ..Default::default()
        });
        let (f, p) = synth.generate(300);
        let index = Index::build(&f, 8, &p, 3, &IndexConfig::default()).unwrap();
        assert!(!index.uses_byte_storage());
        let bytes = index.to_bytes();
        (index, bytes)
    })
}

#[test]
fn round_trip_through_a_file() {
    let (index, bytes) = small();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.somidx");
    index.save(&path).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), *bytes);
    assert_eq!(&Index::load(&path).unwrap(), index);
    assert_eq!(&Index::load_expecting(&path, 8, 3).unwrap(), index);
    // Overwriting is atomic and leaves no temporary file behind.
    index.save(&path).unwrap();
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn wrong_dimension_version_magic_and_missing_file() {
    let (_, bytes) = small();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.somidx");
    std::fs::write(&path, bytes).unwrap();
    let e = Index::load_expecting(&path, 1600, 22).unwrap_err();
    assert!(
        matches!(
            e,
            IndexError::WrongDimensions {
                found_feature: 8,
                found_payload: 3,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("db.somidx"));

    let mut v = bytes.clone();
    v[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    assert!(
        matches!(Index::from_bytes(&v), Err(IndexError::Version { found, .. }) if found == FORMAT_VERSION + 1)
    );

    let mut v = bytes.clone();
    v[0] = b'X';
    let e = Index::from_bytes(&v).unwrap_err();
    assert!(e.to_string().contains("magic"), "{e}");

    let e = Index::from_bytes(&bytes[..bytes.len() - 1]).unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");
    let e = Index::from_bytes(&bytes[..20]).unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");

    let mut v = bytes.clone();
    let last = v.len() - 1;
    v[last] ^= 1;
    let e = Index::from_bytes(&v).unwrap_err();
    assert!(e.to_string().contains("checksum"), "{e}");

    let e = Index::load(&dir.path().join("absent")).unwrap_err();
    assert!(matches!(e, IndexError::Io { .. }));
}

#[test]
fn consistent_checksum_but_inconsistent_content_is_rejected() {
    // Re-encode a body whose checksum is right but whose structure is broken: the loader
    // must check the structure, not trust the checksum.
    let (_, bytes) = small();
    let mut body = bytes[som_index::storage::HEADER_LEN..].to_vec();
    // Flip bytes one at a time near the end (neighbour lists, layers) and fix the checksums.
    let mut rejected = 0;
    for at in (body.len() - 200..body.len()).step_by(7) {
        let saved = body[at];
        body[at] = body[at].wrapping_add(1);
        let mut file = bytes[..som_index::storage::HEADER_LEN].to_vec();
        file[28..36].copy_from_slice(&(body.len() as u64).to_le_bytes());
        file[36..40].copy_from_slice(&crc32fast::hash(&body).to_le_bytes());
        let h = crc32fast::hash(&file[0..40]);
        file[40..44].copy_from_slice(&h.to_le_bytes());
        file.extend_from_slice(&body);
        match Index::from_bytes(&file) {
            Err(IndexError::Format { .. }) => rejected += 1,
            Err(e) => panic!("unexpected error kind {e}"),
            // A change that keeps every invariant (e.g. a representative value) is allowed.
            Ok(_) => {}
        }
        body[at] = saved;
    }
    assert!(rejected > 0);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn damaged_files_never_panic(cut in 0usize..100_000, flips in proptest::collection::vec((0usize..100_000, 1u8..=255), 0..4)) {
        let (index, bytes) = small();
        let mut v = bytes.clone();
        for (at, x) in flips {
            let at = at % v.len();
            v[at] ^= x;
        }
        let cut = cut % (v.len() + 1);
        let damaged = if cut * 4 < v.len() { &v[..] } else { &v[..cut] };
        match Index::from_bytes(damaged) {
            Ok(back) => prop_assert_eq!(&back, index),
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }
}
