//! Output that cannot be written: a full disk, a closed pipe, a path that cannot be created.
//! Each is the normal error path (or, for a closed pipe, a quiet end), checked before the
//! work starts, and never a panic.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn fixture_db() -> String {
    root().join("fixtures/db/small.ccdb").display().to_string()
}

fn copycat() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_copycat"));
    c.current_dir(root());
    c
}

fn run(args: &[&str]) -> Output {
    copycat().args(args).output().expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_full_disk_on_stdout_is_an_error_not_a_panic() {
    if !Path::new("/dev/full").exists() {
        return;
    }
    let full = std::fs::File::options()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = copycat()
        .args(["db", "info", &fixture_db()])
        .stdout(full)
        .output()
        .unwrap();
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(e.contains("writing to standard output"), "{e}");
}

#[test]
fn a_closed_pipe_ends_quietly() {
    let mut child = copycat()
        .args(["db", "info", &fixture_db()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read one byte, then close the pipe, as `| head -c1` does.
    let mut stdout = child.stdout.take().unwrap();
    let mut one = [0u8; 1];
    stdout.read_exact(&mut one).unwrap();
    drop(stdout);
    let out = child.wait_with_output().unwrap();
    let e = stderr(&out);
    assert!(out.status.success(), "{:?}: {e}", out.status);
    assert!(!e.contains("panicked"), "{e}");
    assert!(e.is_empty(), "quiet: {e}");
}

#[test]
fn db_build_into_a_missing_directory_fails_at_once_and_creates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("nonexistent/dir/db.bin");
    let t = Instant::now();
    let out = run(&[
        "db",
        "build",
        "--entries",
        "100000",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    // Before the build: a 100,000-entry build takes minutes.
    assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
    let e = stderr(&out);
    assert!(e.contains("does not exist") && e.contains("db.bin"), "{e}");
    assert!(!dir.path().join("nonexistent").exists());
    for bad in ["/proc/x", "/"] {
        let out = run(&["db", "build", "--entries", "100000", "--out", bad]);
        assert!(!out.status.success());
        assert!(!stderr(&out).contains("panicked"));
    }
}

#[test]
fn eval_checks_its_report_paths_before_the_evaluation() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("x.json").display().to_string();
    let png = dir.path().join("x.png").display().to_string();
    let db = fixture_db();
    for (json, plot, bad) in [
        ("/proc/x", &png[..], "/proc/x"),
        (&json[..], "missing/dir/x.png", "missing/dir/x.png"),
    ] {
        let t = Instant::now();
        let out = run(&[
            "eval", "--db", &db, "--frames", "2000", "--json", json, "--plot", plot,
        ]);
        assert!(!out.status.success());
        let e = stderr(&out);
        assert!(e.contains(bad), "{e}");
        assert!(!e.contains("panicked"), "{e}");
        assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
    }
    // Nothing was written: no JSON without its plot.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn sign_digits_checks_its_output_paths_before_the_photos() {
    let dir = tempfile::tempdir().unwrap();
    let photos = root().join("fixtures/sign-digits-sample");
    for flag in ["--csv", "--sheet"] {
        let target = dir.path().join("missing/out.file");
        let out = run(&[
            "sign-digits",
            "--db",
            &fixture_db(),
            photos.to_str().unwrap(),
            flag,
            target.to_str().unwrap(),
        ]);
        assert!(!out.status.success(), "{flag}");
        let e = stderr(&out);
        assert!(
            e.contains("does not exist") && e.contains("out.file"),
            "{e}"
        );
        // Failed before any photo: no score was printed, nothing was created.
        assert!(!String::from_utf8_lossy(&out.stdout).contains("four-finger"));
        assert!(!dir.path().join("missing").exists());
    }
}
