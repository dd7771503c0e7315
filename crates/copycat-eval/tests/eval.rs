//! The evaluation on the fixture database: report fields, the oracle floor, determinism of the
//! accuracy figures, JSON and plot files.

use std::path::PathBuf;

use copycat_eval::{EvalOptions, evaluate, format_report, run};
use hand_db::Database;

fn fixture_db() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/db/small.ccdb")
}

fn small_options() -> EvalOptions {
    let mut o = EvalOptions {
        db: fixture_db(),
        latency_frames: 200,
        warmup_frames: 20,
        ..EvalOptions::default()
    };
    o.synthetic.frames = 60;
    o.synthetic.sequence_len = 30;
    o
}

#[test]
fn report_has_the_documented_fields_and_the_oracle_is_the_floor() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = small_options();
    opts.json = Some(dir.path().join("eval.json"));
    opts.plot = Some(dir.path().join("plot.png"));
    let report = run(&opts).unwrap();
    assert_eq!(report.frames, 60);
    let db = Database::load(&fixture_db()).unwrap();
    assert_eq!(report.db_entries, db.len());

    let ex = report.exhaustive.as_ref().unwrap();
    // The oracle minimises each frame's finger-joint squared error over the database.
    assert!(report.oracle.finger.rms <= ex.finger.rms + 1e-9);
    assert!(report.oracle.finger.rms <= report.tracker.finger.rms + 1e-9);
    for s in [&report.tracker, ex, &report.oracle] {
        let f = &s.finger;
        // Pooled figures agree with one another and with the per-joint ones: RMS² = mean² +
        // std² (population std), and the pooled MAE over the 20 finger joints is the mean of
        // their MAEs (every joint has one error per frame).
        assert!(
            (f.rms * f.rms - (f.mean * f.mean + f.std * f.std)).abs()
                < 1e-6 * (1.0 + f.rms * f.rms),
            "{f:?}"
        );
        assert_eq!(s.per_joint.len(), 22);
        assert_eq!(s.per_joint[2].name, "thumb_ip");
        let joint_mae = s.per_joint[..20].iter().map(|j| j.mae).sum::<f64>() / 20.0;
        assert!((f.mae - joint_mae).abs() < 1e-6, "{} vs {joint_mae}", f.mae);
        assert!(f.p95 > f.mae && f.p95 < 10.0 * f.rms, "{f:?}");
    }
    let a = report.agreement_with_exhaustive.unwrap();
    assert!(
        a > 0.5,
        "the tracker finds exhaustive search's entry on most frames: {a}"
    );
    assert!(report.latency_us.p50 > 0.0 && report.latency_us.p99 >= report.latency_us.p50);
    assert!(report.latency_us.max >= report.latency_us.p99 && report.fps > 0.0);
    // 200 timed frames over 60 held-out frames: each timed 3 or 4 times, the fastest pass
    // of a frame never slower than the slowest frame of the single passes.
    let fastest = report.latency_fastest_pass_us.as_ref().unwrap();
    assert!(fastest.p50 > 0.0 && fastest.p99 >= fastest.p50);
    assert!(fastest.p50 <= report.latency_us.p99);

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(opts.json.as_ref().unwrap()).unwrap())
            .unwrap();
    for key in [
        "frames",
        "db_entries",
        "agreement_with_exhaustive",
        "reacquisitions",
        "fps",
        "cpu",
    ] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
    // The timings name the machine they came from, in the report and its text.
    assert_eq!(report.cpu, copycat_base::describe_machine());
    assert!(format_report(&report).contains(&format!("timed on: {}", report.cpu)));
    for est in ["tracker", "exhaustive", "exhaustive_blended", "oracle"] {
        for key in ["mean", "std", "mae", "rms", "p95"] {
            assert!(json[est]["finger"][key].is_number(), "{est}.finger.{key}");
        }
        assert!(json[est]["wrist"]["mae"].is_number());
        let pj = json[est]["per_joint"].as_array().unwrap();
        assert_eq!(pj.len(), 22);
        assert!(pj[0]["name"].is_string() && pj[0]["mae"].is_number() && pj[0]["std"].is_number());
    }
    for key in ["p50", "p99", "max"] {
        assert!(json["latency_us"][key].is_number());
        assert!(json["latency_fastest_pass_us"][key].is_number());
    }
    let img = image::open(opts.plot.as_ref().unwrap()).unwrap();
    assert_eq!(img.width(), 1000);
    assert!(img.height() >= 3 * 100);
}

#[test]
fn exhaustive_blended_is_the_trackers_estimator_on_exact_search() {
    let db = Database::load(&fixture_db()).unwrap();
    let mut opts = small_options();
    opts.latency_frames = 10;
    // Blend 1 without smoothing or regressor: the estimator is the nearest entry, so
    // exhaustive search with it is plain exhaustive search, figure for figure.
    opts.tracker.blend = 1;
    opts.tracker.smoothing = 1.0;
    opts.tracker.direct_weight = 0.0;
    let (plain, _) = evaluate(&db, &opts).unwrap();
    assert_eq!(plain.exhaustive_blended, plain.exhaustive);
    // The regressor's estimate mixed in changes the answer, on both.
    opts.tracker.direct_weight = 0.5;
    let (mixed, _) = evaluate(&db, &opts).unwrap();
    assert_ne!(mixed.exhaustive_blended, mixed.exhaustive);
    assert_ne!(mixed.tracker, plain.tracker);
    assert_eq!(mixed.exhaustive, plain.exhaustive, "1-NN does not use it");
    // The default blend and smoothing answer differently. On the 200-entry fixture (half
    // of it small colour photographs, unlike these frames) the blend reaches few close
    // entries, so it is only held to the single nearest entry's error within a half; on the
    // default database it is the more accurate (docs/accuracy.md).
    opts.tracker = Default::default();
    let (r, _) = evaluate(&db, &opts).unwrap();
    let (blended, exhaustive) = (
        r.exhaustive_blended.as_ref().unwrap(),
        r.exhaustive.as_ref().unwrap(),
    );
    assert_ne!(blended, exhaustive);
    assert!(
        blended.finger.rms < 1.5 * exhaustive.finger.rms,
        "blend {} vs 1-NN {}",
        blended.finger.rms,
        exhaustive.finger.rms
    );
    let d = r.tracker_vs_exhaustive_blended_rms.unwrap();
    assert!(d.is_finite() && d >= 0.0);
}

#[test]
fn accuracy_figures_are_reproducible() {
    let db = Database::load(&fixture_db()).unwrap();
    let mut opts = small_options();
    opts.synthetic.frames = 30;
    opts.latency_frames = 10;
    let (a, _) = evaluate(&db, &opts).unwrap();
    let (b, _) = evaluate(&db, &opts).unwrap();
    assert_eq!(a.tracker, b.tracker);
    assert_eq!(a.exhaustive, b.exhaustive);
    assert_eq!(a.oracle, b.oracle);
    assert_eq!(a.agreement_with_exhaustive, b.agreement_with_exhaustive);
    assert_eq!(a.exhaustive_blended, b.exhaustive_blended);
    // 10 timed frames for 60 held-out ones: no frame timed twice, no fastest-pass figure.
    assert!(a.latency_fastest_pass_us.is_none());
}

#[test]
fn missing_database_and_bad_options_are_errors() {
    let mut opts = small_options();
    opts.db = PathBuf::from("/nonexistent/db.ccdb");
    let err = run(&opts).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/db.ccdb"), "{err}");
    let db = Database::load(&fixture_db()).unwrap();
    let mut opts = small_options();
    opts.synthetic.frames = 0;
    assert!(evaluate(&db, &opts).is_err());
    // More frames than memory holds: refused up front, not a capacity-overflow panic.
    opts.synthetic.frames = usize::MAX;
    let err = evaluate(&db, &opts).map(|_| ()).unwrap_err();
    assert!(err.to_string().contains("frames must lie in"), "{err}");
}
