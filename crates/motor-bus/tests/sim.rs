//! The simulated hand: reaching poses, the firmware's quiet-bus behaviour, bus faults,
//! candump logs of a session, the DBC, and the threaded loop.

mod common;

use std::time::Duration;

use common::{enable, fist, fixture, hand, pose, run};
use motor_bus::candump::{CandumpWriter, LoggingBus, Timestamp, read_log};
use motor_bus::transport::fault::{FaultPlan, FaultyBus};
use motor_bus::transport::sim::SimNode;
use motor_bus::{Controller, HandEstimate, LoopPhase, RobotHand, SimBus};

/// Stated tolerance: every joint within 1.0° of its (clamped) mapped target after 1.5 s of a
/// constant pose (docs/motor-bus.md).
const TOL_DEG: f32 = 1.0;

fn check_reaches(h: &RobotHand, angles: [f32; 22]) {
    let mut ctl = Controller::new(h.clone(), SimBus::for_hand(h, 3.0));
    let k = enable(&mut ctl);
    let est = HandEstimate::tracked(angles);
    let _ = run(&mut ctl, k, 225, Some(&est));
    let want = motor_bus::Retargeter::new(h).map(&angles);
    for (i, j) in h.joints.iter().enumerate() {
        let got = j.joint_deg(ctl.bus().nodes()[i].position());
        assert!(
            (got - want[i]).abs() < TOL_DEG,
            "{} `{}`: at {got:.2}°, commanded {:.2}°",
            h.name,
            j.name,
            want[i]
        );
        let reported = ctl.health()[i].position_deg.unwrap();
        assert!(
            (reported - got).abs() < 0.1,
            "feedback {reported} vs true {got}"
        );
    }
}

#[test]
fn the_simulated_hands_reach_commanded_poses() {
    let open = pose(&[
        ("thumb_abduction", 50.0),
        ("thumb_rotation", 10.0),
        ("middle_index_abduction", 15.0),
        ("ring_middle_abduction", 12.0),
        ("little_ring_abduction", 25.0),
    ]);
    let wrist = pose(&[
        ("wrist_pitch", -40.0),
        ("wrist_yaw", 20.0),
        ("index_mcp", 45.0),
        ("index_pip", 60.0),
        ("index_dip", 40.0),
    ]);
    for file in ["mit-22.toml", "mit-11-coupled.toml", "canopen-6.toml"] {
        let h = hand(file);
        for p in [fist(), open, wrist] {
            check_reaches(&h, p);
        }
    }
}

#[test]
fn coupled_pip_follows_the_least_squares_mapping() {
    let h = hand("mit-11-coupled.toml");
    let want = motor_bus::Retargeter::new(&h).map(&fist());
    let pip = h.joint_index("index_pip").unwrap();
    // θ = 0.6923·100 + 0.4615·65 = 69.23 + 29.9975 = 99.2275° (clamped to 105), so the DIP shows 66.2°.
    assert!((want[pip] - 99.2275).abs() < 1e-3, "{}", want[pip]);
}

#[test]
fn a_quiet_bus_makes_the_mit_drives_go_limp() {
    let h = hand("mit-22.toml");
    let mut ctl = Controller::new(h.clone(), SimBus::for_hand(&h, 0.0));
    let k = enable(&mut ctl);
    let k = run(&mut ctl, k, 60, Some(&HandEstimate::tracked(fist())));
    // The host stops streaming (program hung): after quiet_timeout_ms the drives zero.
    let t = h.period() * k + Duration::from_millis(h.simulation.quiet_timeout_ms as u64 + 5);
    ctl.bus_mut().advance(t);
    for n in ctl.bus().nodes() {
        let SimNode::Mit(m) = n else { unreachable!() };
        assert_eq!((m.timeouts, m.command.kp, m.command.kd), (1, 0.0, 0.0));
    }
}

#[test]
fn bus_faults_are_counted_and_the_loop_carries_on() {
    let h = hand("mit-22.toml");
    let p = h.period();
    let plan = FaultPlan {
        enobufs_every: Some(7),
        enobufs_burst: Some((2000, 2100)),
        error_frames: vec![(p * 40, 0x004), (p * 50, 0x080)],
        bus_off: Some((p * 100, p * 130)),
        recv_error_every: Some(97),
    };
    let bus = FaultyBus::new(SimBus::for_hand(&h, 0.0), plan);
    let mut ctl = Controller::new(h.clone(), bus);
    let k = enable(&mut ctl);
    let _ = run(&mut ctl, k, 400, Some(&HandEstimate::tracked(fist())));
    let s = ctl.stats();
    let c = ctl.bus().counts;
    assert_eq!(ctl.phase(), LoopPhase::Running);
    assert!(
        s.no_buffer_space >= 100 && s.no_buffer_space == c.enobufs,
        "{s:?} {c:?}"
    );
    assert!(s.bus_off_sends > 0 && s.bus_off_sends == c.bus_off);
    assert_eq!(
        (s.error_frames, s.bus_off_events),
        (4, 1),
        "2 injected + bus-off + restarted"
    );
    assert!(s.io_errors > 0 && s.io_errors == c.recv_errors);
    // Despite all that, the hand got there.
    let want = motor_bus::Retargeter::new(&h).map(&fist());
    for (i, j) in h.joints.iter().enumerate() {
        let got = j.joint_deg(ctl.bus().inner().nodes()[i].position());
        assert!(
            (got - want[i]).abs() < TOL_DEG,
            "{}: {got} vs {}",
            j.name,
            want[i]
        );
    }
    ctl.shutdown(p * 500).unwrap();
}

#[test]
fn enable_retries_through_a_full_queue() {
    let h = hand("canopen-6.toml");
    let bus = FaultyBus::new(
        SimBus::for_hand(&h, 0.0),
        FaultPlan {
            enobufs_burst: Some((0, 40)),
            ..Default::default()
        },
    );
    let mut ctl = Controller::new(h, bus);
    let _ = enable(&mut ctl);
    assert!(ctl.bus().counts.enobufs >= 40);
}

#[test]
fn a_session_log_round_trips_through_candump() {
    let h = hand("canopen-6.toml");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("session.log");
    let base = Timestamp {
        secs: 1_700_000_000,
        micros: 0,
    };
    let bus = LoggingBus::new(
        SimBus::for_hand(&h, 0.0),
        CandumpWriter::create(&path, "can1", base).unwrap(),
    );
    let mut ctl = Controller::new(h.clone(), bus);
    let k = enable(&mut ctl);
    let k = run(&mut ctl, k, 50, Some(&HandEstimate::tracked(fist())));
    ctl.shutdown(h.period() * k).unwrap();
    let stats = ctl.stats();
    let bus = ctl.into_bus().finish().unwrap();
    let log = read_log(&path).unwrap();
    assert_eq!(log.len() as u64, stats.sent + stats.received);
    // The frames the host sent appear in order, with their times.
    let tx: Vec<_> = log
        .iter()
        .filter(|e| bus.sent.iter().any(|(_, f)| *f == e.frame))
        .collect();
    let expect: Vec<_> = bus
        .sent
        .iter()
        .map(|(t, f)| (Timestamp::offset(base, *t), *f))
        .collect();
    let got: Vec<_> = log
        .iter()
        .map(|e| (e.timestamp, e.frame))
        .filter(|x| expect.contains(x))
        .collect();
    assert_eq!(got, expect);
    assert!(tx.iter().all(|e| e.interface == "can1"));
}

#[test]
fn the_dbc_fixture_is_the_generated_description() {
    let hands = [
        hand("mit-22.toml"),
        hand("mit-11-coupled.toml"),
        hand("canopen-6.toml"),
    ];
    let refs: Vec<&RobotHand> = hands.iter().collect();
    let text = motor_bus::dbc::generate(&refs).unwrap();
    let path = fixture("copycat.dbc");
    if std::env::var_os("MOTOR_BUS_BLESS").is_some() {
        std::fs::write(&path, &text).unwrap();
    }
    let on_disk = std::fs::read_to_string(&path).unwrap();
    assert!(
        on_disk == text,
        "fixtures/copycat.dbc is stale: regenerate with MOTOR_BUS_BLESS=1 cargo test -p motor-bus --test sim"
    );
    for id in [
        "BO_ 1 MIT_CMD_01: 8",
        "BO_ 33 MIT_CMD_21: 8",
        "BO_ 127 MIT_REPLY: 8",
        "BO_ 0 NMT: 2",
        "BO_ 128 SYNC: 0",
        "BO_ 522 RPDO1_0A: 6",
        "BO_ 394 TPDO1_0A: 6",
        "BO_ 1418 SDO_TX_0A: 8",
        "BO_ 1546 SDO_RX_0A: 8",
        "BO_ 1802 HEARTBEAT_0A: 1",
    ] {
        assert!(text.contains(id), "{id}");
    }
    // Two hands with the same MIT id on one bus cannot share a DBC.
    let mut clash = hand("mit-11-coupled.toml");
    if let motor_bus::MotorConfig::Mit { motor_id, .. } = &mut clash.joints[0].motor {
        *motor_id = 1;
    }
    assert!(motor_bus::dbc::generate(&[&hands[0], &clash]).is_err());
}

/// Decodes a logged session with cantools when python3 and cantools are installed (the lead's
/// CI installs them; see docs/motor-bus.md). Prints why it was skipped otherwise.
#[test]
fn a_logged_session_decodes_with_cantools() {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import cantools"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        eprintln!("SKIPPED: python3 with cantools not available (pip install cantools)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for (file, iface) in [
        ("mit-22.toml", "can0"),
        ("canopen-6.toml", "can1"),
        ("mit-11-coupled.toml", "can0"),
    ] {
        let h = hand(file);
        let path = dir.path().join(format!("{file}.log"));
        let bus = LoggingBus::new(
            SimBus::for_hand(&h, 0.0),
            CandumpWriter::create(&path, iface, Timestamp::now()).unwrap(),
        );
        let mut ctl = Controller::new(h.clone(), bus);
        let k = enable(&mut ctl);
        let k = run(&mut ctl, k, 20, Some(&HandEstimate::tracked(fist())));
        ctl.shutdown(h.period() * k).unwrap();
        ctl.into_bus().finish().unwrap();
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/decode_log.py");
        let out = std::process::Command::new("python3")
            .arg(script)
            .arg(fixture("copycat.dbc"))
            .arg(&path)
            .arg("--quiet")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{file}: {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains("undecoded: 0"), "{stdout}");
    }
}

#[test]
fn the_threaded_loop_runs_and_disables_on_stop() {
    let h = hand("mit-22.toml");
    let handle = Controller::new(h.clone(), SimBus::for_hand(&h, 0.0)).spawn();
    let t0 = std::time::Instant::now();
    while t0.elapsed() < Duration::from_millis(400) {
        handle.submit(HandEstimate::tracked(fist()));
        std::thread::sleep(Duration::from_millis(7));
    }
    let st = handle.status().unwrap();
    assert_eq!(st.report.unwrap().phase, LoopPhase::Running);
    let ctl = handle.stop().unwrap();
    assert_eq!(ctl.phase(), LoopPhase::Disabled);
    let exits = ctl
        .bus()
        .sent
        .iter()
        .filter(|(_, f)| {
            motor_bus::protocol::mit::special(f.data())
                == Some(motor_bus::protocol::mit::Special::ExitMotorMode)
        })
        .count();
    assert_eq!(exits, 22);
    // The simulated drives took the exit frames: none is left in motor mode.
    let bus = ctl.into_bus();
    assert_eq!(bus.nodes().len(), 22);
    for n in bus.nodes() {
        assert!(matches!(n, SimNode::Mit(m) if !m.motor_mode), "{n:?}");
    }
}
