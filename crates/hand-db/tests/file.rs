//! The database file: round trip, determinism, and clear errors on damaged files.

use hand_db::{BuildConfig, Database, DbError, FORMAT_VERSION, MAGIC};

fn small_config(entries: usize, seed: u64) -> BuildConfig {
    let mut c = BuildConfig::new(hand_model::default_postures().unwrap());
    c.entries = entries;
    c.seed = seed;
    c.sampling.individuals = 4;
    c.chunk = 37; // several chunks, an odd size
    c
}

fn build_bytes(entries: usize, seed: u64, threads: usize) -> Vec<u8> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let (db, _) = pool
        .install(|| hand_db::build(&small_config(entries, seed)))
        .unwrap();
    db.to_bytes()
}

#[test]
fn same_seed_gives_identical_bytes_whatever_the_thread_count() {
    let a = build_bytes(150, 7, 1);
    let b = build_bytes(150, 7, 3);
    assert_eq!(a, b);
    let c = build_bytes(150, 8, 2);
    assert_ne!(a, c, "another seed gives another database");
}

#[test]
fn sampled_index_build_is_identical_whatever_the_thread_count() {
    // 300 entries, the SOM trained on 15 of them (at most 1 in 20), the rest assigned and
    // re-organised.
    let build = |threads: usize, sample: usize| {
        let mut c = small_config(300, 7);
        c.sample = sample;
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| hand_db::build(&c))
            .unwrap()
    };
    let (db1, report) = build(1, 100);
    assert_eq!(report.stages.index_stages.sample, 15);
    assert!(report.stages.index_stages.cells >= 1);
    let bytes = db1.to_bytes();
    assert_eq!(bytes, build(2, 100).0.to_bytes());
    assert_eq!(bytes, build(3, 100).0.to_bytes());
    // The database is complete and valid: every entry's angles, classes in range.
    let back = Database::from_bytes(&bytes).unwrap();
    assert_eq!(back.len(), 300);
    let (lo, hi) = back.index().config().class_size_range();
    assert!(
        back.index()
            .class_sizes()
            .iter()
            .all(|&s| (lo..=hi).contains(&s))
    );
    assert!(back.index().uses_byte_storage());
    // Another sample size trains on that many entries and gives a valid index (which may or
    // may not equal this one: both re-organise every class); a sample of at least the
    // entries is the full build.
    let (db10, r10) = build(1, 10);
    assert_eq!(r10.stages.index_stages.sample, 10);
    assert_eq!(Database::from_bytes(&db10.to_bytes()).unwrap().len(), 300);
    let mut c = small_config(300, 7);
    c.sample = 300;
    assert_eq!(
        hand_db::build(&c).unwrap().0.to_bytes(),
        build_bytes(300, 7, 1),
        "a sample of every entry is the full SOM build"
    );
    let mut c = small_config(10, 1);
    c.sample = 0;
    assert!(matches!(hand_db::build(&c), Err(DbError::Config(_))));
}

#[test]
fn save_load_round_trip_and_contents() {
    let (db, report) = hand_db::build(&small_config(120, 3)).unwrap();
    assert_eq!(report.entries, 120);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.ccdb");
    db.save(&path).unwrap();
    let back = Database::load(&path).unwrap();
    assert_eq!(back.to_bytes(), db.to_bytes());
    assert_eq!(back.header(), db.header());
    assert_eq!(back.len(), 120);
    assert_eq!(back.header().seed, 3);
    assert_eq!(back.individuals().len(), 120);
    assert!(back.individuals().iter().all(|&i| i < 4));
    // Entry poses are the sampler's, within the individual's limits.
    for e in 0..120u32 {
        let (pose, ind, shape) = hand_db::entry_pose(
            3,
            e as u64,
            &back.header().sampling,
            &hand_model::default_postures().unwrap(),
            |k| hand_db::individual_shape(3, k),
        )
        .unwrap();
        assert_eq!(ind, back.individuals()[e as usize]);
        assert_eq!(back.angles(e), pose.angles());
        shape.limits().check(&pose).unwrap();
    }
    // The stored pipeline gives the stored feature length.
    let est = back.estimator(tracker::TrackerConfig::default()).unwrap();
    assert_eq!(est.models().query_len(), back.header().feature_dim);
    // No temporary file is left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1);
}

#[test]
fn damaged_files_give_clear_errors() {
    let (db, _) = hand_db::build(&small_config(40, 1)).unwrap();
    let good = db.to_bytes();
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };

    // Truncated.
    let p = write("truncated.ccdb", &good[..good.len() / 2]);
    let err = Database::load(&p).unwrap_err();
    assert!(matches!(err, DbError::Corrupt { .. }), "{err}");
    assert!(err.to_string().contains("truncated.ccdb"), "{err}");

    // One flipped byte in the middle.
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x40;
    let err = Database::load(&write("flipped.ccdb", &flipped)).unwrap_err();
    assert!(err.to_string().contains("checksum"), "{err}");

    // Wrong magic.
    let mut other = good.clone();
    other[0] = b'X';
    let err = Database::load(&write("magic.ccdb", &other)).unwrap_err();
    assert!(matches!(err, DbError::NotADatabase { .. }), "{err}");

    // Another version (checksum fixed up so only the version is wrong).
    let mut v2 = good[..good.len() - 32].to_vec();
    v2[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    let sum = blake3::hash(&v2);
    v2.extend_from_slice(sum.as_bytes());
    let err = Database::load(&write("v2.ccdb", &v2)).unwrap_err();
    assert!(
        matches!(err, DbError::Version { found, .. } if found == FORMAT_VERSION + 1),
        "{err}"
    );

    // Empty and tiny files, a missing file.
    assert!(Database::load(&write("empty.ccdb", b"")).is_err());
    assert!(Database::load(&write("tiny.ccdb", &MAGIC)).is_err());
    let err = Database::load(&dir.path().join("missing.ccdb")).unwrap_err();
    assert!(matches!(err, DbError::Io { .. }) && err.to_string().contains("missing.ccdb"));
}

#[test]
fn invalid_build_options_are_errors() {
    let mut c = small_config(0, 1);
    assert!(matches!(hand_db::build(&c), Err(DbError::Config(_))));
    c.entries = 10;
    c.sampling.max_blend = 4;
    assert!(matches!(hand_db::build(&c), Err(DbError::Config(_))));
    c.sampling.max_blend = 2;
    c.sampling.individuals = 0;
    assert!(matches!(hand_db::build(&c), Err(DbError::Config(_))));
    // Sizes that used to overflow, truncate or abort: each a clear error.
    let config_err = |c: &BuildConfig, says: &str| match hand_db::build(c) {
        Err(DbError::Config(m)) => assert!(m.contains(says), "{m}"),
        other => panic!("{says}: {:?}", other.map(|_| ())),
    };
    c.sampling.individuals = (1 << 32) + 1;
    config_err(&c, "individuals");
    c.sampling.individuals = 4;
    c.sampling.jitter_deg = 3e38;
    config_err(&c, "jitter_deg");
    c.sampling.jitter_deg = f32::NAN;
    config_err(&c, "jitter_deg");
    c.sampling.jitter_deg = 0.0;
    c.chunk = usize::MAX / 16;
    config_err(&c, "chunk");
    c.chunk = 37;
    c.entries = u32::MAX as usize;
    c.reduce = 0;
    let e = hand_db::build(&c).map(|_| ()).unwrap_err();
    assert!(e.to_string().contains("cannot allocate"), "{e}");
}

#[test]
fn entry_looks_are_deterministic_varied_and_old_headers_mean_plain() {
    use hand_db::{Sampling, entry_look};
    use hand_render::Appearance;
    // Camera-like looks only (no photographs) first.
    let varied = Sampling {
        photo_look: 0.0,
        ..Sampling::default()
    };
    assert_eq!(varied.varied_look, 1.0);
    let looks: Vec<Appearance> = (0..50).map(|i| entry_look(1, i, &varied).look).collect();
    // Deterministic per (seed, index), different between entries and between seeds.
    assert_eq!(looks[7], entry_look(1, 7, &varied).look);
    assert_ne!(looks[7], looks[8]);
    assert_ne!(looks[7], entry_look(2, 7, &varied).look);
    for l in &looks {
        assert!((170.0..=235.0).contains(&l.skin), "{l:?}");
        // Without varied_geometry the image-plane transform stays the plain one.
        assert_eq!((l.shift, l.scale, l.rotation_deg), ([0.0, 0.0], 1.0, 0.0));
    }
    assert!((0..50).all(|i| !entry_look(1, i, &varied).photo));
    let geometric = Sampling {
        varied_geometry: true,
        ..varied.clone()
    };
    assert!((0..50).any(|i| entry_look(1, i, &geometric).look.rotation_deg != 0.0));
    // A fraction: about half the entries keep the plain look.
    let half = Sampling {
        varied_look: 0.5,
        ..varied.clone()
    };
    let plain = (0..400)
        .filter(|&i| entry_look(1, i, &half).look == Appearance::database())
        .count();
    assert!((150..250).contains(&plain), "{plain} of 400 plain");
    let none = Sampling {
        varied_look: 0.0,
        ..varied.clone()
    };
    assert!((0..50).all(|i| entry_look(1, i, &none).look == Appearance::database()));
    // The default: about half the entries are small colour photographs.
    let default = Sampling::default();
    let photos: Vec<u64> = (0..400)
        .filter(|&i| entry_look(1, i, &default).photo)
        .collect();
    assert!(
        (150..250).contains(&photos.len()),
        "{} of 400 photos",
        photos.len()
    );
    assert!(
        photos
            .iter()
            .all(|&i| !entry_look(1, i, &default).look.is_neutral())
    );
    // A header written before the fields existed describes a plain-look database.
    let mut json = serde_json::to_value(&varied).unwrap();
    let obj = json.as_object_mut().unwrap();
    obj.remove("varied_look");
    obj.remove("varied_geometry");
    obj.remove("photo_look");
    obj.remove("wide_turns");
    let old: Sampling = serde_json::from_value(json).unwrap();
    assert_eq!(
        (
            old.varied_look,
            old.varied_geometry,
            old.photo_look,
            old.wide_turns
        ),
        (0.0, false, 0.0, 0.0)
    );
    // Wide turns: only the photo-like entries' turn changes, beyond ±30° for a share.
    let wide = Sampling {
        wide_turns: 0.5,
        ..default.clone()
    };
    let mut widened = 0;
    for &i in &photos {
        let (a, b) = (
            entry_look(1, i, &default).look,
            entry_look(1, i, &wide).look,
        );
        assert!(a.turn_deg.abs() <= 30.0, "{}", a.turn_deg);
        assert!(b.turn_deg.abs() <= 80.0, "{}", b.turn_deg);
        assert_eq!(
            Appearance {
                turn_deg: a.turn_deg,
                ..b
            },
            a
        );
        widened += (b.turn_deg.abs() > 30.0) as usize;
    }
    let share = widened as f32 / photos.len() as f32;
    assert!(
        (0.35..0.65).contains(&share),
        "{widened} of {} widened",
        photos.len()
    );
    let mut c = small_config(10, 1);
    c.sampling.wide_turns = 1.5;
    assert!(matches!(hand_db::build(&c), Err(DbError::Config(_))));
    // Out-of-range fractions are refused by the build.
    let mut c = small_config(10, 1);
    c.sampling.varied_look = 1.5;
    assert!(matches!(hand_db::build(&c), Err(DbError::Config(_))));
    let mut c = small_config(10, 1);
    c.sampling.photo_look = -0.1;
    assert!(matches!(hand_db::build(&c), Err(DbError::Config(_))));
}

/// Renders entry `e` of a database built by `small_config(_, seed)` and returns its query
/// features through the database's own frame pipeline.
fn query_of_entry(db: &Database, seed: u64, e: u64) -> Vec<f32> {
    let h = db.header();
    let postures = hand_model::default_postures().unwrap();
    let (pose, ind, _) = hand_db::entry_pose(seed, e, &h.sampling, &postures, |k| {
        hand_db::individual_shape(seed, k)
    })
    .unwrap();
    let renderer = hand_db::EntryRenderer::default();
    let mut frame = hand_render::Frame::new(0, 0);
    let view = renderer
        .render(
            &pose,
            &hand_db::individual_shape(seed, ind),
            &hand_db::entry_look(seed, e, &h.sampling),
            &mut frame,
        )
        .unwrap();
    let mut est = db.estimator(tracker::TrackerConfig::default()).unwrap();
    est.query_features(view).unwrap().to_vec()
}

#[test]
fn reduced_features_are_what_the_index_holds_and_survive_the_file() {
    let (db, _) = hand_db::build(&small_config(120, 5)).unwrap();
    let h = db.header();
    let spec = h.projection.expect("reduced by default");
    assert_eq!(
        (spec.from, spec.to, spec.fit_rows, spec.regressed),
        (1600 + 512, 128, 120, 22)
    );
    assert_eq!(
        h.pipeline.thumbnail.map(|t| (t.side, t.scale)),
        Some((16, 12.0)),
        "the default pipeline appends the silhouette thumbnail"
    );
    assert_eq!(h.feature_dim, 128);
    assert_eq!(db.index().feature_dim(), 128);
    // A re-rendered entry's frame gives exactly the stored row: the database and the camera
    // path share one frame-to-query function.
    for e in [0u64, 57, 119] {
        let q = query_of_entry(&db, 5, e);
        assert_eq!(&q[..], &db.index().feature(e as u32)[..], "entry {e}");
        assert!(
            q.iter()
                .all(|v| v.fract() == 0.0 && (0.0..=estimator::MAX_COORDINATE).contains(v))
        );
    }
    // The projection is stored and read back bit for bit.
    let back = Database::from_bytes(&db.to_bytes()).unwrap();
    assert_eq!(back.projection(), db.projection());
    assert_eq!(back.to_bytes(), db.to_bytes());
    assert_eq!(
        back.estimator(tracker::TrackerConfig::default())
            .unwrap()
            .models()
            .projection
            .as_ref()
            .map(|p| p.dim_out()),
        Some(128)
    );
}

#[test]
fn unreduced_builds_index_the_hlac_features_and_bad_reductions_are_refused() {
    let mut c = small_config(60, 2);
    c.reduce = 0;
    let (db, _) = hand_db::build(&c).unwrap();
    assert!(db.projection().is_none() && db.header().projection.is_none());
    // 1,600 HLAC counts and the 512 thumbnail values.
    assert_eq!(db.header().feature_dim, 2112);
    let q = query_of_entry(&db, 2, 9);
    assert_eq!(&q[..], &db.index().feature(9)[..]);
    c.reduce = 2113;
    let err = hand_db::build(&c).unwrap_err().to_string();
    assert!(err.contains("cannot reduce 2112 features to 2113"), "{err}");
    // Without the thumbnail, the paper's 1,600 values.
    c.pipeline.thumbnail = None;
    c.reduce = 0;
    let (db, _) = hand_db::build(&c).unwrap();
    assert_eq!(db.header().feature_dim, 1600);
    assert!(db.header().pipeline.thumbnail.is_none());
    let q = query_of_entry(&db, 2, 9);
    assert_eq!(&q[..], &db.index().feature(9)[..]);
}

/// Where a file image's sections start: (index length field, projection length field,
/// regressor length field, network length field, individuals), the body (without checksum).
fn layout(v4: &[u8]) -> (usize, usize, usize, usize, usize, &[u8]) {
    let body = &v4[..v4.len() - 32];
    let u64_at = |at: usize| u64::from_le_bytes(body[at..at + 8].try_into().unwrap()) as usize;
    let header_len = u32::from_le_bytes(body[12..16].try_into().unwrap()) as usize;
    let index_at = 16 + header_len;
    let proj_at = index_at + 8 + u64_at(index_at);
    let reg_at = proj_at + 8 + u64_at(proj_at);
    let net_at = reg_at + 8 + u64_at(reg_at);
    let ind_at = net_at + 8 + u64_at(net_at);
    (index_at, proj_at, reg_at, net_at, ind_at, body)
}

/// Rewrites a file image without a network as an older `version`: its header's version,
/// and without the sections that version lacks (version 1: projection, regressor and
/// network, all empty; version 2: the regressor and the network; version 3: the network),
/// with a fresh checksum.
fn as_version(v4: &[u8], version: u32) -> Vec<u8> {
    let (index_at, proj_at, reg_at, net_at, ind_at, body) = layout(v4);
    assert_eq!(
        net_at + 8,
        ind_at,
        "a file with a network has no older form"
    );
    let header = String::from_utf8(body[16..index_at].to_vec()).unwrap();
    assert!(!header.contains("\"net\""), "{header}");
    let mut header = header.replace(
        &format!("\"format_version\":{FORMAT_VERSION}"),
        &format!("\"format_version\":{version}"),
    );
    let mut out = Vec::new();
    out.extend_from_slice(&body[..8]);
    out.extend_from_slice(&version.to_le_bytes());
    if version == 1 {
        assert_eq!(proj_at + 8, reg_at, "no projection");
        header = header
            .replace(",\"projection\":null", "")
            .replace(",\"thumbnail\":null", "");
    }
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    let kept_end = match version {
        1 => proj_at,
        2 => reg_at,
        _ => net_at,
    };
    out.extend_from_slice(&body[index_at..kept_end]);
    out.extend_from_slice(&body[ind_at..]);
    let sum = blake3::hash(&out);
    out.extend_from_slice(sum.as_bytes());
    out
}

#[test]
fn the_regressor_is_stored_and_older_files_load_without_it() {
    let (db, report) = hand_db::build(&small_config(80, 4)).unwrap();
    let r = db.regressor().expect("the default build fits a regressor");
    assert_eq!((r.dim_in(), r.dim_out()), (128, 22));
    assert!(report.stages.regressor_fit > std::time::Duration::ZERO);
    let bytes = db.to_bytes();
    let back = Database::from_bytes(&bytes).unwrap();
    assert_eq!(back.regressor(), db.regressor());
    assert_eq!(back.to_bytes(), bytes);
    // The frame path gives the regressor's answer on the query features.
    let mut est = back.estimator(tracker::TrackerConfig::default()).unwrap();
    let q = query_of_entry(&back, 4, 7);
    est.estimate_query(&q).unwrap();
    let direct = est.direct().unwrap().to_vec();
    let mut want = vec![0f32; 22];
    r.predict(&q, &mut want).unwrap();
    assert_eq!(direct, want);
    assert!(direct.iter().all(|v| v.is_finite()));
    // A version-3 file (no network section) loads as it was.
    let v3 = Database::from_bytes(&as_version(&bytes, 3)).unwrap();
    assert_eq!(v3.header().format_version, 3);
    assert_eq!(v3.regressor(), db.regressor());
    assert!(v3.net().is_none());
    // A version-2 file (no regressor section) loads, without a regressor.
    let v2 = as_version(&bytes, 2);
    let old = Database::from_bytes(&v2).unwrap();
    assert_eq!(old.header().format_version, 2);
    assert!(old.regressor().is_none());
    assert!(
        old.estimator(tracker::TrackerConfig::default())
            .unwrap()
            .direct()
            .is_none()
    );
    assert_eq!(old.index().to_bytes(), db.index().to_bytes());
    // A damaged regressor section is named.
    let (_, _, reg_at, _, _, body) = layout(&bytes);
    let mut bad = body.to_vec();
    bad[reg_at + 8..reg_at + 12].copy_from_slice(&127u32.to_le_bytes()); // dim_in 128 → 127
    let sum = blake3::hash(&bad);
    bad.extend_from_slice(sum.as_bytes());
    let err = Database::from_bytes(&bad).unwrap_err().to_string();
    assert!(
        err.contains("corrupt") && err.contains("regressor"),
        "{err}"
    );
    // Built without one, the file has none.
    let mut c = small_config(40, 4);
    c.regressor = None;
    let (none, _) = hand_db::build(&c).unwrap();
    assert!(none.regressor().is_none());
}

#[test]
fn version_1_files_still_load_and_damaged_projections_are_named() {
    // Version 1 had neither the projection nor the thumbnail.
    let mut c = small_config(40, 3);
    c.reduce = 0;
    c.pipeline.thumbnail = None;
    c.regressor = None;
    let (db, _) = hand_db::build(&c).unwrap();
    let v1 = as_version(&db.to_bytes(), 1);
    assert!(!String::from_utf8_lossy(&v1).contains("thumbnail"));
    let old = Database::from_bytes(&v1).unwrap();
    assert_eq!(old.header().format_version, 1);
    assert!(old.projection().is_none());
    assert!(old.header().pipeline.thumbnail.is_none());
    assert_eq!(old.header().feature_dim, 1600);
    assert_eq!(old.index().to_bytes(), db.index().to_bytes());

    // A projection section whose lengths disagree with its dimensions.
    let (reduced, _) = hand_db::build(&small_config(40, 3)).unwrap();
    let good = reduced.to_bytes();
    let body = &good[..good.len() - 32];
    let header_len = u32::from_le_bytes(body[12..16].try_into().unwrap()) as usize;
    let index_at = 16 + header_len;
    let index_len = u64::from_le_bytes(body[index_at..index_at + 8].try_into().unwrap()) as usize;
    let proj = index_at + 8 + index_len + 8;
    let mut bad = body.to_vec();
    bad[proj + 4..proj + 8].copy_from_slice(&127u32.to_le_bytes()); // dim_out 128 → 127
    let sum = blake3::hash(&bad);
    bad.extend_from_slice(sum.as_bytes());
    let err = Database::from_bytes(&bad).unwrap_err().to_string();
    assert!(
        err.contains("corrupt") && err.contains("projection"),
        "{err}"
    );
}

/// `v3` with `from` replaced by `to` in its header and a fresh checksum.
fn with_header(v3: &[u8], from: &str, to: &str) -> Vec<u8> {
    let (index_at, _, _, _, _, body) = layout(v3);
    let header = String::from_utf8(body[16..index_at].to_vec()).unwrap();
    assert!(header.contains(from), "{from} in {header}");
    let header = header.replace(from, to);
    let mut out = body[..12].to_vec();
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&body[index_at..]);
    let sum = blake3::hash(&out);
    out.extend_from_slice(sum.as_bytes());
    out
}

#[test]
fn parts_that_disagree_with_a_hand_database_are_refused() {
    let (db, _) = hand_db::build(&small_config(60, 5)).unwrap();
    let bytes = db.to_bytes();
    // The untouched image loads: the edits below are what is refused.
    Database::from_bytes(&with_header(&bytes, "\"seed\":5", "\"seed\":5")).unwrap();
    for (from, to, says) in [
        // Entries of individuals 0..=3 in a header that draws 2.
        ("\"individuals\":4", "\"individuals\":2", "individual"),
        // More regressed angles than coordinates.
        ("\"regressed\":22", "\"regressed\":200", "regressed"),
    ] {
        let e = Database::from_bytes(&with_header(&bytes, from, to)).unwrap_err();
        assert!(matches!(e, DbError::Corrupt { .. }), "{e}");
        assert!(e.to_string().contains(says), "{e}");
    }
    // An index whose entries hold 3 values, with a header that agrees: not a hand database.
    let n = db.len();
    let h = db.header().clone();
    let features: Vec<f32> = (0..n as u32)
        .flat_map(|e| db.index().feature(e).to_vec())
        .collect();
    let payloads: Vec<f32> = (0..n * 3).map(|i| (i % 90) as f32).collect();
    let three = som_index::Index::build(
        &features,
        h.feature_dim,
        &payloads,
        3,
        &hand_db::default_index(),
    )
    .unwrap();
    let mut h3 = h;
    h3.payload_dim = 3;
    let e = Database::new(
        h3,
        three,
        db.individuals().to_vec(),
        db.projection().cloned(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("3 angles"), "{e}");
}

/// Entry 3 of a seed-5 build with `sampling` and `postures`, rendered into `frame`.
fn entry_3_of_seed_5<'f>(
    sampling: &hand_db::Sampling,
    postures: &[hand_model::KeyPosture],
    frame: &'f mut hand_render::Frame,
) -> hlac::FrameView<'f> {
    let (pose, ind, _) = hand_db::entry_pose(5, 3, sampling, postures, |k| {
        hand_db::individual_shape(5, k)
    })
    .unwrap();
    hand_db::EntryRenderer::default()
        .render(
            &pose,
            &hand_db::individual_shape(5, ind),
            &hand_db::entry_look(5, 3, sampling),
            frame,
        )
        .unwrap()
}

#[test]
fn the_network_is_stored_checked_against_the_pipeline_and_mixed_with_the_regressor() {
    let c = small_config(60, 5);
    let mut config = estimator::NetConfig {
        epochs: 1,
        ..estimator::NetConfig::default()
    };
    config.shape.channels = [8, 8, 8];
    config.shape.hidden = 8;
    let file = hand_db::train_net(&c.pipeline, &c.sampling, &c.postures, 16, 9, &config).unwrap();
    assert!(file.fits(&c.pipeline));
    // The network file round-trips and damage is named.
    let bytes = file.to_bytes();
    assert_eq!(hand_db::NetFile::from_bytes(&bytes, "n.net").unwrap(), file);
    let mut bad = bytes.clone();
    bad[20] ^= 1;
    let err = hand_db::NetFile::from_bytes(&bad, "n.net")
        .unwrap_err()
        .to_string();
    assert!(err.contains("n.net"), "{err}");
    // A network trained on another pipeline's working images is refused by the build.
    let mut other = c.clone();
    other.pipeline.segment = None;
    other.net = Some(file.clone());
    assert!(!file.fits(&other.pipeline));
    assert!(hand_db::build(&other).is_err());
    // Embedded, it survives the file and the header records its training.
    let mut with = c.clone();
    with.net = Some(file.clone());
    let (db, _) = hand_db::build(&with).unwrap();
    assert_eq!(db.net(), Some(&file.net));
    assert_eq!(db.header().net.as_ref(), Some(&file.training));
    let image = db.to_bytes();
    let back = Database::from_bytes(&image).unwrap();
    assert_eq!(back.net(), Some(&file.net));
    assert_eq!(back.to_bytes(), image);
    // Apart from the network, the build is the one without it.
    let (without, _) = hand_db::build(&c).unwrap();
    assert_eq!(without.index().to_bytes(), db.index().to_bytes());
    // On a frame, the direct estimate is the mean of the network's and the regressor's.
    let h = back.header();
    let mut frame = hand_render::Frame::new(0, 0);
    let view = entry_3_of_seed_5(&h.sampling, &c.postures, &mut frame);
    let mut est = back.estimator(tracker::TrackerConfig::default()).unwrap();
    est.estimate(view).unwrap();
    let direct = est.direct().unwrap().to_vec();
    let query = est.query().to_vec();
    let mut p = hlac::FeaturePipeline::new(back.models().pipeline).unwrap();
    p.prepare(view).unwrap();
    let mut from_net = vec![0f32; 22];
    file.net
        .predict(
            &p.working_image().data_packed(),
            &mut from_net,
            &mut Default::default(),
        )
        .unwrap();
    let mut from_regressor = vec![0f32; 22];
    back.regressor()
        .unwrap()
        .predict(&query, &mut from_regressor)
        .unwrap();
    for ((d, n), r) in direct.iter().zip(&from_net).zip(&from_regressor) {
        assert_eq!(*d, 0.5 * (n + r));
    }
    // A damaged network section is named.
    let (_, _, _, net_at, _, body) = layout(&image);
    let mut bad = body.to_vec();
    bad[net_at + 8] ^= 0xFF;
    let sum = blake3::hash(&bad);
    bad.extend_from_slice(sum.as_bytes());
    let err = Database::from_bytes(&bad).unwrap_err().to_string();
    assert!(err.contains("network"), "{err}");
}

/// A network of the shading trains on the hand's shading, is stored as one, and reads the
/// frame's shading (not its mask) when the estimator runs it.
#[test]
fn a_network_of_the_shading_reads_the_shading_image() {
    let c = small_config(60, 5);
    let mut config = estimator::NetConfig {
        epochs: 1,
        ..estimator::NetConfig::default()
    };
    config.shape.channels = [8, 8, 8];
    config.shape.hidden = 8;
    config.shape.shading = true;
    // Its training images are shading: values between 0 and 255, not a 0/255 mask.
    let (images, _) =
        hand_db::net_samples(&c.pipeline, &c.sampling, &c.postures, 4, 9, true).unwrap();
    assert!(images.iter().any(|&v| v != 0 && v != 255));
    let (masks, _) =
        hand_db::net_samples(&c.pipeline, &c.sampling, &c.postures, 4, 9, false).unwrap();
    assert!(masks.iter().all(|&v| v == 0 || v == 255));
    for (i, m) in images.iter().zip(&masks) {
        assert_eq!(*i != 0, *m != 0);
    }
    let mut no_segment = c.pipeline;
    no_segment.segment = None;
    assert!(hand_db::net_samples(&no_segment, &c.sampling, &c.postures, 4, 9, true).is_err());
    let file = hand_db::train_net(&c.pipeline, &c.sampling, &c.postures, 16, 9, &config).unwrap();
    assert!(file.net.shape().shading);
    let mut with = c.clone();
    with.net = Some(file.clone());
    let (db, _) = hand_db::build(&with).unwrap();
    let back = Database::from_bytes(&db.to_bytes()).unwrap();
    assert_eq!(back.net(), Some(&file.net));
    let mut frame = hand_render::Frame::new(0, 0);
    let view = entry_3_of_seed_5(&c.sampling, &c.postures, &mut frame);
    let mut est = back.estimator(tracker::TrackerConfig::default()).unwrap();
    est.estimate(view).unwrap();
    let direct = est.direct().unwrap().to_vec();
    let mut p = hlac::FeaturePipeline::new(back.models().pipeline).unwrap();
    p.set_shading(true);
    p.prepare(view).unwrap();
    let mut from_net = vec![0f32; 22];
    let mut from_regressor = vec![0f32; 22];
    file.net
        .predict(
            &p.shading_image().unwrap().data_packed(),
            &mut from_net,
            &mut Default::default(),
        )
        .unwrap();
    back.regressor()
        .unwrap()
        .predict(est.query(), &mut from_regressor)
        .unwrap();
    for ((d, n), r) in direct.iter().zip(&from_net).zip(&from_regressor) {
        assert_eq!(*d, 0.5 * (n + r));
    }
}
