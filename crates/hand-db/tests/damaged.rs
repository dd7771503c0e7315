//! Files that pass their checksum yet hold bad values: refused at load, with one message
//! that names the file.

use std::path::{Path, PathBuf};

use hand_db::Database;

fn fixture() -> Vec<u8> {
    std::fs::read(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/db/small.ccdb"))
        .unwrap()
}

fn u64_at(b: &[u8], at: usize) -> usize {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap()) as usize
}

/// Where each section of a file image starts (after its length): header, index,
/// projection, regressor.
fn sections(b: &[u8]) -> [(usize, usize); 4] {
    let h = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    let header = (16, h);
    let mut at = 16 + h;
    let mut next = || {
        let len = u64_at(b, at);
        let s = (at + 8, len);
        at += 8 + len;
        s
    };
    let index = next();
    let projection = next();
    let regressor = next();
    [header, index, projection, regressor]
}

/// The file with a new header and a checksum that fits.
fn with_header(b: &[u8], header: &[u8]) -> Vec<u8> {
    let (start, len) = sections(b)[0];
    let mut out = b[..12].to_vec();
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(header);
    out.extend_from_slice(&b[start + len..b.len() - 32]);
    reseal(out)
}

fn reseal(mut body: Vec<u8>) -> Vec<u8> {
    let n = body.len();
    if body.len() >= 32 && blake3::hash(&body[..n - 32]).as_bytes() == &body[n - 32..] {
        body.truncate(n - 32);
    }
    let sum = *blake3::hash(&body).as_bytes();
    body.extend_from_slice(&sum);
    body
}

fn load_error(bytes: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("damaged.ccdb");
    std::fs::write(&path, bytes).unwrap();
    let err = Database::load(&path).expect_err("a damaged database is refused");
    let text = err.to_string();
    let name = path.display().to_string();
    assert_eq!(
        text.matches(&name).count(),
        1,
        "one message naming the file once: {text}"
    );
    text
}

fn set_f32(b: &mut [u8], at: usize, v: f32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

#[test]
fn the_unchanged_fixture_loads() {
    Database::from_bytes(&reseal(fixture())).unwrap();
}

#[test]
fn a_bad_pipeline_setting_is_one_message_naming_the_file() {
    let b = fixture();
    let (start, len) = sections(&b)[0];
    let header: serde_json::Value = serde_json::from_slice(&b[start..start + len]).unwrap();
    for (key, value) in [
        ("size", serde_json::json!(0)),
        ("size", serde_json::json!(1_000_000_000u64)),
        ("cols", serde_json::json!(0)),
        ("rows", serde_json::json!(1_000_000)),
        ("distance", serde_json::json!(0)),
    ] {
        let mut h = header.clone();
        h["pipeline"][key] = value.clone();
        let text = load_error(&with_header(&b, &serde_json::to_vec(&h).unwrap()));
        assert!(!text.is_empty(), "{key} = {value}");
    }
}

#[test]
fn a_huge_regressor_weight_is_refused_at_load() {
    let b = fixture();
    let (start, len) = sections(&b)[3];
    assert!(len > 20, "the fixture has a regressor");
    let word = |i: usize| {
        u32::from_le_bytes(b[start + 4 * i..start + 4 * i + 4].try_into().unwrap()) as usize
    };
    let (dim_in, hidden, blocks) = (word(0), word(2), word(4));
    // The first float after the orders and the units' windows: a unit weight. And the last
    // word: an output's constant term.
    let first_weight = start + 4 * (5 + blocks * dim_in + hidden);
    for at in [first_weight, start + len - 4] {
        for v in [1e38f32, -3e20] {
            let mut d = b.clone();
            set_f32(&mut d, at, v);
            let text = load_error(&reseal(d));
            assert!(text.contains("regressor"), "{text}");
        }
    }
}

#[test]
fn a_huge_projection_weight_is_refused_at_load() {
    let b = fixture();
    let (start, len) = sections(&b)[2];
    assert!(len > 8, "the fixture has a projection");
    let mut d = b.clone();
    set_f32(&mut d, start + 8, 1e38);
    let text = load_error(&reseal(d));
    assert!(text.contains("projection"), "{text}");
}

#[test]
fn special_files_and_directories_are_refused_before_reading() {
    for p in ["/dev/zero", "/dev/null"] {
        if Path::new(p).exists() {
            let e = Database::load(Path::new(p)).expect_err(p).to_string();
            assert!(e.contains(p), "{e}");
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let e = Database::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains(&dir.path().display().to_string()), "{e}");
}
