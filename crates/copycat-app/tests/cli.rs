//! The `copycat` binary end to end, on the small fixture database.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn fixture_db() -> PathBuf {
    root().join("fixtures/db/small.ccdb")
}

fn copycat(args: &[&str]) -> Output {
    copycat_with(args, |c| c)
}

/// [`copycat`] with `COPYCAT_SIMD` set to `limit`.
fn copycat_limited(limit: &str, args: &[&str]) -> Output {
    copycat_with(args, |c| c.env("COPYCAT_SIMD", limit))
}

/// The binary run with `args` from the workspace root, its command set up by `setup`.
fn copycat_with(args: &[&str], setup: impl FnOnce(&mut Command) -> &mut Command) -> Output {
    setup(
        Command::new(env!("CARGO_BIN_EXE_copycat"))
            .args(args)
            .current_dir(root()),
    )
    .output()
    .expect("the binary runs")
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn demo_tracks_drives_the_simulated_hand_and_disables_it_at_the_end() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("demo.log");
    let db = fixture_db();
    let out = copycat(&[
        "demo",
        "--db",
        db.to_str().unwrap(),
        "--frames",
        "40",
        "--every",
        "10",
        "--log",
        log.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "demo failed: {stdout}\n{stderr}");
    assert!(
        stdout.contains("40 frames: finger-joint mean absolute error"),
        "{stdout}"
    );
    assert!(stdout.contains("motors disabled"), "{stdout}");

    // The log is a valid candump -L session: enter motor mode first, exit motor mode last,
    // for each of the 22 MIT motors.
    let entries = motor_bus::read_log(&log).unwrap();
    assert!(
        entries.len() > 40 * 22,
        "only {} frames logged",
        entries.len()
    );
    let exit = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD];
    let enter = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC];
    for id in 1..=22u32 {
        let mine: Vec<_> = entries.iter().filter(|e| e.frame.id() == id).collect();
        assert_eq!(
            mine.first().map(|e| e.frame.data()),
            Some(&enter[..]),
            "motor {id} not enabled first"
        );
        assert_eq!(
            mine.last().map(|e| e.frame.data()),
            Some(&exit[..]),
            "motor {id} not disabled last"
        );
    }
}

#[test]
fn ctrl_c_during_the_demo_disables_the_motors() {
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("interrupted.log");
    let db = fixture_db();
    let mut child = Command::new(env!("CARGO_BIN_EXE_copycat"))
        .args([
            "demo",
            "--db",
            db.to_str().unwrap(),
            "--frames",
            "1000000",
            "--every",
            "1",
            "--log",
            log.to_str().unwrap(),
        ])
        .current_dir(root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until frames are flowing (a few per-frame lines), then interrupt.
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut seen = 0;
    for line in lines.by_ref() {
        if line.unwrap().trim_start().starts_with(char::is_numeric) {
            seen += 1;
            if seen == 5 {
                break;
            }
        }
    }
    assert_eq!(seen, 5, "the demo did not start");
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let rest: Vec<String> = lines.map(|l| l.unwrap()).collect();
    let exit = child.wait().unwrap();
    assert!(exit.success(), "{exit:?}: {rest:?}");
    assert!(
        rest.iter().any(|l| l == "interrupted: motors disabled"),
        "{rest:?}"
    );
    // Every motor's last frame in the log is exit motor mode.
    let entries = motor_bus::read_log(&log).unwrap();
    let exit_frame = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD];
    for id in 1..=22u32 {
        let last = entries.iter().rev().find(|e| e.frame.id() == id);
        assert_eq!(
            last.map(|e| e.frame.data()),
            Some(&exit_frame[..]),
            "motor {id}"
        );
    }
}

#[test]
fn estimate_prints_one_row_of_22_named_angles_per_real_photo() {
    let db = fixture_db();
    let photos = root().join("fixtures/sign-digits-sample/3");
    let out = copycat(&[
        "estimate",
        "--db",
        db.to_str().unwrap(),
        photos.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "estimate failed: {stderr}");
    let mut lines = stdout.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 3 + 22 + 2);
    assert_eq!(&header[3..25], &hand_model::JOINT_NAMES[..]);
    assert_eq!(&header[25..], ["state", "error"]);
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 24, "{stdout}");
    // Each row is the tracker's answer for the photo alone (a fresh tracker, its blend of the
    // best candidates mixed with the database's regressor), recomputed here in-process, not
    // the winning entry's own angles.
    use camera::FrameSource;
    let database = hand_db::Database::load(&db).unwrap();
    let mut files = camera::ImageFiles::open(&photos).unwrap();
    let mut estimator = database
        .estimator(tracker::TrackerConfig::default())
        .unwrap();
    assert!(
        estimator.models().regressor.is_some(),
        "the fixture database has a regressor"
    );
    let mut frame = camera::Frame::default();
    let mut blended_differs = 0;
    for row in rows {
        let cols: Vec<&str> = row.split(',').collect();
        assert_eq!(cols.len(), 27, "{row}");
        assert!(cols[26].is_empty(), "no error: {row}");
        let values: Vec<f32> = cols[1..25]
            .iter()
            .map(|c| {
                c.parse()
                    .unwrap_or_else(|_| panic!("not a number: {c} in {row}"))
            })
            .collect();
        assert!(values.iter().all(|v| v.is_finite()), "{row}");
        assert!(files.next_into(&mut frame).unwrap());
        let view = frame.view().unwrap();
        estimator.reset();
        let est = estimator.estimate(view).unwrap();
        for (got, want) in values[2..].iter().zip(&est.angles) {
            assert!((got - want).abs() <= 0.051, "{row}: {got} vs {want}");
        }
        blended_differs += usize::from(
            database
                .angles(est.search.entry)
                .iter()
                .zip(&est.angles)
                .any(|(a, b)| (a - b).abs() > 0.1),
        );
    }
    assert!(
        blended_differs > 0,
        "the rows are blends, not single entries"
    );
}

/// Every kernel gives the portable code's bits, so real photos' angles are the same to the
/// last digit whichever kernels `COPYCAT_SIMD` allows; a value it does not know is refused.
#[test]
fn the_simd_limit_changes_no_estimate_and_a_bad_one_is_refused() {
    let db = fixture_db();
    let photos = root().join("fixtures/sign-digits-sample/7");
    let args = [
        "estimate",
        "--db",
        db.to_str().unwrap(),
        photos.to_str().unwrap(),
    ];
    let all = copycat(&args);
    assert!(all.status.success(), "{}", text(&all).1);
    assert_eq!(text(&all).0.lines().count(), 25);
    for limit in ["portable", "avx2", "avx512"] {
        let limited = copycat_limited(limit, &args);
        assert!(limited.status.success(), "{limit}: {}", text(&limited).1);
        assert_eq!(text(&limited).0, text(&all).0, "COPYCAT_SIMD={limit}");
    }
    let bad = copycat_limited("avx3", &args);
    assert!(!bad.status.success());
    let (stdout, stderr) = text(&bad);
    assert!(stdout.is_empty(), "{stdout}");
    assert!(stderr.contains("COPYCAT_SIMD=\"avx3\""), "{stderr}");
    assert!(stderr.contains("portable, avx2 or avx512"), "{stderr}");
}

#[test]
fn a_missing_database_is_a_clear_error() {
    let out = copycat(&[
        "estimate",
        "--db",
        "/nonexistent/copycat.db",
        "fixtures/sign-digits-sample/3",
    ]);
    let (_, stderr) = text(&out);
    assert!(!out.status.success());
    assert!(stderr.contains("/nonexistent/copycat.db"), "{stderr}");
}

#[test]
fn a_corrupt_database_is_a_clear_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.ccdb");
    let mut bytes = std::fs::read(fixture_db()).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(&bad, bytes).unwrap();
    let out = copycat(&["db", "info", bad.to_str().unwrap()]);
    let (_, stderr) = text(&out);
    assert!(!out.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains("bad.ccdb") || stderr.to_lowercase().contains("truncat"),
        "{stderr}"
    );
}

#[test]
fn run_without_hardware_says_what_is_missing() {
    let db = fixture_db();
    let out = copycat(&[
        "run",
        "--db",
        db.to_str().unwrap(),
        "--camera",
        "/dev/video-copycat-test",
    ]);
    let (_, stderr) = text(&out);
    assert!(!out.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    // Built with `v4l` the device cannot be opened; built without, the feature is named.
    assert!(stderr.contains("/dev/video-copycat-test"), "{stderr}");
}

#[test]
fn db_info_reports_the_fixture_database() {
    let db = fixture_db();
    let out = copycat(&["db", "info", db.to_str().unwrap()]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stdout.contains(
            "features/entry   128 (the pipeline's 2112 = 1600 HLAC + 512 thumbnail, reduced to 106 principal components + 22 regressed angles fitted on 200 entries)"
        ),
        "{stdout}"
    );
    assert!(stdout.contains("angles/entry     22"), "{stdout}");
    // The fixture's 200 entries give the regressor 200 units (no more than its fit rows).
    assert!(
        stdout.contains("angle regressor  200 units on the 128 features"),
        "{stdout}"
    );
    // The paper's three layers, the last being the bottom classes.
    let field = |name: &str| {
        stdout
            .lines()
            .find_map(|l| l.trim().strip_prefix(name))
            .unwrap_or_else(|| panic!("no {name} line: {stdout}"))
            .trim()
            .to_string()
    };
    let layers = field("classes/layer");
    let counts: Vec<&str> = layers
        .trim_end_matches("(top first)")
        .split(" / ")
        .collect();
    assert_eq!(counts.len(), 3, "{layers}");
    assert_eq!(counts[2].trim(), field("bottom classes"), "{stdout}");
}

#[test]
fn sign_digits_prints_the_score_its_csv_gives_by_the_samples_rule() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("estimates.csv");
    let sheet = dir.path().join("sheet.png");
    let db = fixture_db();
    let out = copycat(&[
        "sign-digits",
        "--db",
        db.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--sheet",
        sheet.to_str().unwrap(),
        "fixtures/sign-digits-sample",
    ]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    // The rule of the sample's README, applied here to the CSV on its own.
    let expected = [
        "0000", "1000", "1100", "1100", "1111", "1111", "1110", "1101", "1011", "0111",
    ];
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (mut right, mut total) = (0, 0);
    let mut per_digit = [0usize; 10];
    for line in lines {
        let cols: Vec<&str> = line.split(',').collect();
        let path = Path::new(cols[0]);
        let digit: usize = path
            .parent()
            .and_then(|p| p.file_name())
            .and_then(|f| f.to_str())
            .and_then(|f| f.parse().ok())
            .unwrap();
        let v = |n: &str| cols[col(n)].parse::<f32>().unwrap();
        let pattern: String = ["index", "middle", "ring", "little"]
            .iter()
            .map(|f| {
                let ext = v(&format!("{f}_mcp")) < 60.0
                    && v(&format!("{f}_pip")) + v(&format!("{f}_dip")) < 60.0;
                if ext { '1' } else { '0' }
            })
            .collect();
        total += 1;
        if pattern == expected[digit] {
            right += 1;
            per_digit[digit] += 1;
        }
    }
    assert_eq!(total, 240);
    assert!(
        stdout.contains(&format!("four-finger pattern right: {right}/240")),
        "{stdout}"
    );
    for (d, n) in per_digit.iter().enumerate() {
        assert!(
            stdout.lines().any(|l| l.split_whitespace().take(2).eq([
                d.to_string(),
                format!("{n}/24")
            ]
            .iter()
            .map(String::as_str))),
            "digit {d}: {n}/24 not in {stdout}"
        );
    }
    // The contact sheet holds 20 strips.
    let img = image::open(&sheet).unwrap();
    assert_eq!(img.height() % 20, 0);
    assert!(img.height() >= 20 * 128);
}

/// Splits one RFC 4180 CSV document into records of fields.
fn parse_csv(text: &str) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    let mut row = Vec::new();
    let mut field = String::new();
    let mut chars = text.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') if field.is_empty() => quoted = true,
            (false, ',') => row.push(std::mem::take(&mut field)),
            (false, '\n') => {
                row.push(std::mem::take(&mut field));
                rows.push(std::mem::take(&mut row));
            }
            (false, c) => field.push(c),
        }
    }
    assert!(!quoted, "an unterminated quoted field");
    rows
}

#[test]
fn estimate_quotes_odd_names_goes_past_bad_images_and_fails_at_the_end() {
    let dir = tempfile::tempdir().unwrap();
    let photos = root().join("fixtures/sign-digits-sample/3");
    let mut good: Vec<PathBuf> = std::fs::read_dir(&photos)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    good.sort();
    // A name with a comma, a quote and a newline; a cut JPEG; a file that is no image; all
    // in a subdirectory (directories are searched recursively).
    let sub = dir.path().join("a/b");
    std::fs::create_dir_all(&sub).unwrap();
    let odd = sub.join("hand, \"left\"\nnew.jpg");
    std::fs::copy(&good[0], &odd).unwrap();
    let bytes = std::fs::read(&good[1]).unwrap();
    let cut = dir.path().join("a/cut.jpg");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let junk = dir.path().join("a/junk.png");
    std::fs::write(&junk, b"no png here").unwrap();
    let db = fixture_db();
    let out = copycat(&[
        "estimate",
        "--db",
        db.to_str().unwrap(),
        dir.path().to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&out);
    assert!(!out.status.success(), "{stdout}");
    assert!(stderr.contains("2 of 3 images"), "{stderr}");
    assert!(
        stderr.contains("cut.jpg") && stderr.contains("truncated"),
        "{stderr}"
    );
    assert!(stderr.contains("junk.png"), "{stderr}");
    let rows = parse_csv(&stdout);
    assert_eq!(rows.len(), 1 + 3, "{stdout}");
    let header = &rows[0];
    assert_eq!(header.len(), 3 + 22 + 2);
    assert_eq!(&header[header.len() - 2..], ["state", "error"]);
    for r in &rows {
        assert_eq!(r.len(), header.len(), "{r:?}");
    }
    // In path order: a/b/<odd>, a/cut.jpg, a/junk.png.
    assert_eq!(rows[1][0], odd.display().to_string());
    assert!(rows[1][3].parse::<f32>().is_ok() && rows[1][26].is_empty());
    for (row, name) in [(&rows[2], "cut.jpg"), (&rows[3], "junk.png")] {
        assert!(row[0].ends_with(name));
        // No numbers for a bad image: nothing could be mistaken for an answer.
        assert!(row[1..26].iter().all(String::is_empty), "{row:?}");
        assert!(!row[26].is_empty(), "{row:?}");
    }
}

#[test]
fn estimate_writes_json_lines_and_reads_one_image_from_stdin() {
    let photo = root().join("fixtures/sign-digits-sample/5");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&photo)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let db = fixture_db();
    let out = copycat(&[
        "estimate",
        "--db",
        db.to_str().unwrap(),
        "--format",
        "json",
        files[0].to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    let lines: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 1);
    let v = &lines[0];
    assert!(v["error"].is_null());
    assert_eq!(v["angles"].as_object().unwrap().len(), 22);

    let mut child = Command::new(env!("CARGO_BIN_EXE_copycat"))
        .args([
            "estimate",
            "--db",
            db.to_str().unwrap(),
            "--format",
            "json",
            "-",
        ])
        .current_dir(root())
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(&std::fs::read(&files[0]).unwrap())
        .unwrap();
    let piped = child.wait_with_output().unwrap();
    assert!(piped.status.success());
    let w: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&piped.stdout).trim()).unwrap();
    assert_eq!(w["image"], "-");
    assert_eq!(w["angles"], v["angles"], "the same image, the same answer");

    // A cut image on stdin: an error line, a failure, never angles.
    let bytes = std::fs::read(&files[0]).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_copycat"))
        .args([
            "estimate",
            "--db",
            db.to_str().unwrap(),
            "--format",
            "json",
            "-",
        ])
        .current_dir(root())
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(&bytes[..bytes.len() / 2])
        .unwrap();
    let cut = child.wait_with_output().unwrap();
    assert!(!cut.status.success());
    let e: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&cut.stdout).trim()).unwrap();
    assert!(e["angles"].is_null());
    assert!(e["error"].as_str().unwrap().contains("truncated"), "{e}");
}
