//! `copycat run` without hardware: the fixture video through a pipe, a file, ffmpeg and a
//! configuration file, on the simulated bus; damaged and closed streams; Ctrl-C.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn fixture_db() -> PathBuf {
    root().join("fixtures/db/small.ccdb")
}

fn fixture_video() -> PathBuf {
    root().join(copycat_eval::VIDEO_FIXTURE)
}

fn copycat() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_copycat"));
    c.current_dir(root());
    c
}

/// Runs copycat with `stdin` piped in.
fn copycat_with_input(args: &[&str], stdin: &[u8]) -> Output {
    let mut child = copycat()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    // The child may stop reading early (an error): a broken pipe here is expected then.
    let _ = input.write_all(stdin);
    drop(input);
    child.wait_with_output().unwrap()
}

fn text(out: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Every motor of the 22-joint MIT hand was enabled first and disabled last in `log`.
fn assert_enabled_then_disabled(log: &Path) {
    let entries = motor_bus::read_log(log).unwrap();
    let enter = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC];
    let exit = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD];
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

/// The record's rows: (frame, state, the 22 angles).
fn read_record(path: &Path) -> Vec<(u64, String, Vec<f32>)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..7],
        [
            "frame",
            "time_s",
            "source_time_s",
            "state",
            "distance",
            "confidence",
            "match_quality"
        ]
    );
    assert_eq!(&header[7..], &hand_model::JOINT_NAMES[..]);
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            assert_eq!(c.len(), 7 + 22, "{l}");
            (
                c[0].parse().unwrap(),
                c[3].to_string(),
                c[7..].iter().map(|v| v.parse().unwrap()).collect(),
            )
        })
        .collect()
}

/// The evaluation's tracker output for the fixture's sequence (the same frames rendered by
/// the evaluation, through `copycat_eval::evaluate`).
fn evaluation_tracker_output() -> Vec<[f32; 22]> {
    let db = hand_db::Database::load(&fixture_db()).unwrap();
    let opts = copycat_eval::EvalOptions {
        db: fixture_db(),
        synthetic: copycat_eval::video_fixture_config(),
        exhaustive: false,
        latency_frames: 1,
        warmup_frames: 0,
        ..Default::default()
    };
    let (_, series) = copycat_eval::evaluate(&db, &opts).unwrap();
    series.tracker
}

#[test]
fn the_fixture_video_piped_through_run_reproduces_the_evaluation_bit_for_bit() {
    // The fixture holds exactly the evaluation's frames.
    let db = hand_db::Database::load(&fixture_db()).unwrap();
    let (frames, _) =
        copycat_eval::held_out_frames(&db, &copycat_eval::video_fixture_config()).unwrap();
    let bytes = std::fs::read(fixture_video()).unwrap();
    let mut reader = camera::Y4mReader::new(&bytes[..], "fixture").unwrap();
    let mut f = camera::Frame::default();
    for want in &frames {
        assert!(camera::FrameSource::next_into(&mut reader, &mut f).unwrap());
        assert_eq!(&f, want, "the fixture is stale: run `cargo xtask fixtures`");
    }

    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("angles.csv");
    let jsonl = dir.path().join("angles.jsonl");
    let log = dir.path().join("sim.log");
    let db = fixture_db();
    let out = copycat_with_input(
        &[
            "run",
            "--db",
            db.to_str().unwrap(),
            "--camera",
            "-",
            "--bus",
            "sim",
            "--log",
            log.to_str().unwrap(),
            "--record",
            record.to_str().unwrap(),
        ],
        &bytes,
    );
    let said = text(&out);
    assert!(out.status.success(), "{said}");
    assert!(
        said.contains("20 frames") && said.contains("motors disabled"),
        "{said}"
    );
    // The live status line: fps, latency, confidence, tracking state.
    assert!(
        said.contains("fps | latency") && said.contains("confidence") && said.contains("acquired"),
        "{said}"
    );
    let rows = read_record(&record);
    let want = evaluation_tracker_output();
    assert_eq!(rows.len(), want.len());
    for ((frame, _, got), want) in rows.iter().zip(&want) {
        for (j, (g, w)) in got.iter().zip(want).enumerate() {
            assert_eq!(
                g.to_bits(),
                w.to_bits(),
                "frame {frame}, joint {j}: {g} vs the evaluation's {w}"
            );
        }
    }
    assert_eq!(rows[0].1, "acquired");
    assert_enabled_then_disabled(&log);

    // The same as JSON Lines, chosen by the extension, from the file instead of the pipe.
    let video = fixture_video();
    let out = copycat()
        .args([
            "run",
            "--db",
            db.to_str().unwrap(),
            "--camera",
            video.to_str().unwrap(),
            "--bus",
            "sim",
            "--quiet",
            "--record",
            jsonl.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&jsonl)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), want.len());
    for (k, (line, want)) in lines.iter().zip(&want).enumerate() {
        assert_eq!(line["frame"], k as u64);
        let t = line["source_time_s"].as_f64().unwrap();
        assert!((t - k as f64 / 30.0).abs() < 1e-5, "{line}");
        for (name, w) in hand_model::JOINT_NAMES.iter().zip(want) {
            let g = line["angles"][name].as_f64().unwrap() as f32;
            assert_eq!(g.to_bits(), w.to_bits(), "frame {k} {name}");
        }
    }
}

#[test]
fn a_truncated_stream_ends_with_an_error_naming_the_frame_and_the_motors_disabled() {
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("angles.csv");
    let log = dir.path().join("bus.log");
    let bytes = std::fs::read(fixture_video()).unwrap();
    let header = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
    let frame = 6 + 320 * 240;
    // Five whole frames and half of the sixth.
    let cut = &bytes[..header + 5 * frame + frame / 2];
    let db = fixture_db();
    let bus = format!("log:{}", log.display());
    let out = copycat_with_input(
        &[
            "run",
            "--db",
            db.to_str().unwrap(),
            "--camera",
            "-",
            "--bus",
            &bus,
            "--record",
            record.to_str().unwrap(),
        ],
        cut,
    );
    let said = text(&out);
    assert!(!out.status.success(), "{said}");
    assert!(!said.contains("panicked"), "{said}");
    assert!(
        said.contains("stdin: frame 5: truncated") && said.contains("motors disabled"),
        "{said}"
    );
    // The five good frames are recorded; the motors were disabled at the end.
    assert_eq!(read_record(&record).len(), 5);
    assert_enabled_then_disabled(&log);
}

#[test]
fn a_pipe_closed_between_frames_ends_the_run_cleanly_with_the_motors_disabled() {
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("angles.csv");
    let log = dir.path().join("bus.log");
    let bytes = std::fs::read(fixture_video()).unwrap();
    let header = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
    let frame = 6 + 320 * 240;
    let db = fixture_db();
    let bus = format!("log:{}", log.display());
    let mut child = copycat()
        .args([
            "run",
            "--db",
            db.to_str().unwrap(),
            "--camera",
            "-",
            "--bus",
            &bus,
            "--record",
            record.to_str().unwrap(),
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    // Three frames, a pause (the reader waits on the pipe), then the writer goes away.
    input.write_all(&bytes[..header + 3 * frame]).unwrap();
    input.flush().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    drop(input);
    let out = child.wait_with_output().unwrap();
    let said = text(&out);
    assert!(out.status.success(), "{said}");
    assert!(
        said.contains("3 frames") && said.contains("motors disabled"),
        "{said}"
    );
    assert_eq!(read_record(&record).len(), 3);
    assert_enabled_then_disabled(&log);
}

#[test]
fn ctrl_c_during_a_real_time_run_disables_the_motors() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("bus.log");
    let bytes = std::fs::read(fixture_video()).unwrap();
    let header = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
    let frame = 6 + 320 * 240;
    let db = fixture_db();
    let bus = format!("log:{}", log.display());
    let mut child = copycat()
        .args([
            "run",
            "--db",
            db.to_str().unwrap(),
            "--camera",
            "-",
            "--bus",
            &bus,
            "--realtime",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    input.write_all(&bytes[..header + 2 * frame]).unwrap();
    input.flush().unwrap();
    // The first status line says frames flow; then Ctrl-C while the stream stays open.
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut seen = Vec::new();
    while seen.len() < 50 {
        let mut line = String::new();
        if err.read_line(&mut line).unwrap() == 0 {
            break;
        }
        let status = line.starts_with("frame");
        seen.push(line);
        if status {
            break;
        }
    }
    assert!(
        seen.last().is_some_and(|l| l.starts_with("frame")),
        "no status line: {seen:?}"
    );
    std::thread::sleep(std::time::Duration::from_millis(200));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    // The frame reader may be waiting on the pipe: the end of it lets the loop see the flag.
    std::thread::sleep(std::time::Duration::from_millis(200));
    drop(input);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    let exit = child.wait().unwrap();
    assert!(!rest.contains("panicked"), "{rest}");
    assert!(rest.contains("motors disabled"), "{exit:?}: {rest}");
    assert_enabled_then_disabled(&log);
}

#[test]
fn a_video_file_goes_through_ffmpeg_to_one_row_and_one_picture_per_frame() {
    let have = Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        eprintln!("note: ffmpeg is not installed; the video-file test is skipped");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("clip.mp4");
    let status = Command::new("ffmpeg")
        .args(["-nostdin", "-loglevel", "error", "-i"])
        .arg(fixture_video())
        .args(["-c:v", "mpeg4", "-q:v", "2", "-pix_fmt", "yuv420p"])
        .arg(&clip)
        .status()
        .unwrap();
    assert!(status.success());
    let record = dir.path().join("angles.csv");
    let overlay = dir.path().join("out");
    let db = fixture_db();
    let out = copycat()
        .args([
            "run",
            "--db",
            db.to_str().unwrap(),
            "--camera",
            clip.to_str().unwrap(),
            "--bus",
            "sim",
            "--record",
            record.to_str().unwrap(),
            "--overlay",
            overlay.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let rows = read_record(&record);
    assert_eq!(rows.len(), 20);
    let mut pngs: Vec<_> = std::fs::read_dir(&overlay)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    pngs.sort();
    assert_eq!(pngs.len(), 20);
    assert_eq!(pngs[0], "frame-000000.png");
    // Annotated: the input at its size, the estimate's contour in green, labelled.
    let img = image::open(overlay.join(&pngs[19])).unwrap().into_rgb8();
    assert_eq!(img.dimensions(), (320, 240));
    let green = img
        .pixels()
        .filter(|p| **p == image::Rgb([40, 240, 60]))
        .count();
    assert!(green > 200, "{green} contour pixels");
    // The angles are near the exact replay's (a lossy codec between them).
    let want = evaluation_tracker_output();
    let mean: f32 = rows
        .iter()
        .zip(&want)
        .flat_map(|((_, _, g), w)| g.iter().zip(w).map(|(a, b)| (a - b).abs()))
        .sum::<f32>()
        / (20.0 * 22.0);
    assert!(mean < 15.0, "mean difference {mean}°");

    // The overlay as one Y4M file instead.
    let y4m = dir.path().join("annotated.y4m");
    let out = copycat()
        .args([
            "run",
            "--db",
            db.to_str().unwrap(),
            "--camera",
            clip.to_str().unwrap(),
            "--bus",
            "sim",
            "--quiet",
            "--frames",
            "4",
            "--overlay",
            y4m.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let bytes = std::fs::read(&y4m).unwrap();
    let mut r = camera::Y4mReader::new(&bytes[..], "annotated").unwrap();
    assert_eq!(r.header().chroma, camera::Chroma::C444);
    assert_eq!(r.header().fps(), Some(30.0));
    let mut n = 0;
    while r.next_planes().unwrap() {
        n += 1;
    }
    assert_eq!(n, 4);
}

#[test]
fn the_config_file_sets_the_run_and_the_command_line_overrides_it() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("copycat.toml");
    std::fs::write(
        &config,
        format!(
            "[camera]\nsource = \"{}\"\n[bus]\nspec = \"log:bus.log\"\n[database]\nfile = \"{}\"\n\
             [filter]\nsmoothing = 1.0\nmin_cutoff_hz = 2.0\n[run]\nframes = 3\nrecord = \"a.csv\"\nquiet = true\n",
            fixture_video().display(),
            fixture_db().display()
        ),
    )
    .unwrap();
    let out = copycat()
        .args(["run", "--config", config.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    // Relative paths are the config file's directory's.
    assert_eq!(read_record(&dir.path().join("a.csv")).len(), 3);
    assert_enabled_then_disabled(&dir.path().join("bus.log"));
    let out = copycat()
        .args(["run", "--config", config.to_str().unwrap(), "--frames", "5"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(read_record(&dir.path().join("a.csv")).len(), 5);

    // A misspelt key: the file and the key are named.
    std::fs::write(&config, "[camera]\nsorce = \"-\"\n").unwrap();
    let out = copycat()
        .args(["run", "--config", config.to_str().unwrap()])
        .output()
        .unwrap();
    let said = text(&out);
    assert!(!out.status.success());
    assert!(
        said.contains("copycat.toml") && said.contains("sorce"),
        "{said}"
    );
    // A bad value: the same.
    std::fs::write(&config, "[run]\nframes = -3\n").unwrap();
    let out = copycat()
        .args(["run", "--config", config.to_str().unwrap()])
        .output()
        .unwrap();
    let said = text(&out);
    assert!(!out.status.success());
    assert!(
        said.contains("copycat.toml") && said.contains("frames"),
        "{said}"
    );
}

#[test]
fn bad_bus_and_source_names_are_clear_errors() {
    let db = fixture_db();
    let video = fixture_video();
    for (args, want) in [
        (
            vec!["--bus", "carrier-pigeon:1"],
            "socketcan:IFACE, sim or log:FILE",
        ),
        (
            vec!["--camera", "/nonexistent/clip.mp4"],
            "/nonexistent/clip.mp4",
        ),
        (vec!["--camera-kind", "raw"], "size"),
        (
            vec!["--record-format", "xml", "--record", "x.xml"],
            "csv or jsonl",
        ),
        (vec!["--axial-scales", "1,0.1"], "axial_scales"),
    ] {
        let mut all = vec!["run", "--db", db.to_str().unwrap()];
        if !args.contains(&"--bus") {
            all.extend(["--bus", "sim"]);
        }
        if !args.contains(&"--camera") {
            all.extend(["--camera", video.to_str().unwrap()]);
        }
        all.extend(args);
        let out = copycat().args(&all).output().unwrap();
        let said = text(&out);
        assert!(!out.status.success(), "{all:?}");
        assert!(!said.contains("panicked"), "{said}");
        assert!(said.contains(want), "{all:?}: {said}");
    }
}

#[test]
fn cameras_lists_or_says_plainly_there_are_none() {
    let out = copycat().arg("cameras").output().unwrap();
    let said = text(&out);
    assert!(!said.contains("panicked"), "{said}");
    // This machine has no V4L2: a build without the feature says so; one with it finds
    // no capture device (or lists what there is).
    assert!(
        said.contains("V4L2") || said.contains("/dev/video"),
        "{said}"
    );
}
