//! Robot-hand descriptions, motor models, URDF import, and the human joint names.

mod common;

use std::path::Path;

use common::{fixture, hand};
use motor_bus::config::{LostPolicy, MotorConfig, MotorModels, RobotHand};
use motor_bus::urdf::Urdf;
use motor_bus::{ConfigError, HUMAN_JOINT_NAMES, human_joint_index};

#[test]
fn joint_names_match_the_hand_model_doc() {
    // The project's hand-model document (shared docs beside the checkout) when present, else
    // the doc's §1 list quoted verbatim.
    const QUOTED: &str =
        "thumb_rotation, thumb_mcp, thumb_ip, thumb_abduction, index_mcp, index_pip, index_dip,
middle_mcp, middle_pip, middle_dip, middle_index_abduction, ring_mcp, ring_pip, ring_dip,
ring_middle_abduction, little_mcp, little_pip, little_dip, little_ring_abduction, palm_arch,
wrist_pitch, wrist_yaw";
    let doc_paths = [
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/hand-model.md"),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/docs/hand-model.md"),
    ];
    let mut lists = vec![QUOTED.to_string()];
    for p in &doc_paths {
        if let Ok(text) = std::fs::read_to_string(p) {
            if let Some(i) = text.find("Snake-case names") {
                let rest = &text[i..];
                let a = rest.find('`').unwrap() + 1;
                let b = a + rest[a..].find('`').unwrap();
                lists.push(rest[a..b].to_string());
                // The numbered table of §1 is a second, independent statement of the order.
                let mut table = vec![String::new(); 22];
                for line in text
                    .lines()
                    .filter(|l| l.starts_with("| ") && l.matches('|').count() == 5)
                {
                    let cells: Vec<&str> = line.split('|').map(str::trim).collect();
                    for (num, name) in [(cells[1], cells[2]), (cells[3], cells[4])] {
                        if let Ok(k) = num.parse::<usize>() {
                            let base = name.split(" (").next().unwrap().to_lowercase();
                            table[k] = base.replace(['–', ' '], "_");
                        }
                    }
                }
                if table.iter().all(|t| !t.is_empty()) {
                    lists.push(table.join(","));
                }
            }
        }
    }
    for list in &lists {
        let names: Vec<String> = list.split(',').map(|s| s.trim().to_string()).collect();
        assert_eq!(
            names,
            HUMAN_JOINT_NAMES.to_vec(),
            "order differs from the doc"
        );
    }
    assert_eq!(human_joint_index("wrist_yaw"), Some(21));
    assert_eq!(human_joint_index("pinky_mcp"), None);
}

#[test]
fn fixture_hands_load() {
    let h22 = hand("mit-22.toml");
    assert_eq!(h22.joints.len(), 22);
    assert_eq!(h22.control.rate_hz, 150.0);
    assert_eq!(h22.bus.mit_reply_id, 0x07F);
    assert!(
        matches!(&h22.joints[20].motor, MotorConfig::Mit { model, motor_id: 21, .. } if model == "AK80-64")
    );
    for (j, name) in h22.joints.iter().zip(HUMAN_JOINT_NAMES) {
        assert_eq!(j.mapping.terms[0].source, human_joint_index(name).unwrap());
    }
    let h11 = hand("mit-11-coupled.toml");
    assert_eq!(h11.joints.len(), 11);
    assert_eq!(h11.tracking.policy, LostPolicy::Relax);
    assert_eq!(h11.simulation.reply_len, 6);
    let h6 = hand("canopen-6.toml");
    assert!(
        h6.joints
            .iter()
            .all(|j| matches!(j.motor, MotorConfig::Canopen { .. }))
    );
    assert_eq!(h6.tracking.policy, LostPolicy::Home);
}

#[test]
fn urdf_import_sets_limits_and_mimic_joints() {
    let h = hand("mit-11-coupled.toml");
    // The TOML says MCP ≥ −30°; the URDF says −20° (−0.349066 rad).
    let mcp = &h.joints[h.joint_index("index_mcp").unwrap()];
    assert!(
        (mcp.limits.min_deg + 20.0).abs() < 1e-3,
        "{}",
        mcp.limits.min_deg
    );
    assert!((mcp.limits.velocity_deg_s - 600.0).abs() < 1e-2);
    assert_eq!(h.mimics.len(), 4);
    let dip = h.mimics.iter().find(|m| m.name == "index_dip").unwrap();
    assert_eq!(h.joints[dip.follows].name, "index_pip");
    assert!((dip.multiplier - 0.666_667).abs() < 1e-6);
    let pose = motor_bus::retarget::robot_pose(&h, &[60.0; 11]);
    let v = pose.iter().find(|(n, _)| n == "ring_dip").unwrap().1;
    assert!((v - 40.0).abs() < 1e-3);
}

#[test]
fn urdf_errors_name_file_and_line() {
    let bad = "<robot name=\"r\">\n  <joint name=\"a\" type=\"revolute\">\n    <limit lower=\"zero\" upper=\"1\"/>\n  </joint>\n</robot>\n";
    let e = Urdf::parse(bad, Path::new("r.urdf")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("r.urdf:3:"), "{msg}");
    assert_eq!(e.field(), Some("lower"));
    let e = Urdf::parse(
        "<robot><joint name=\"a\" type=\"revolute\"/>\n</robot>",
        Path::new("r.urdf"),
    )
    .unwrap_err();
    assert_eq!(e.field(), Some("limit"));
    let e = Urdf::parse("<robot><joint", Path::new("r.urdf")).unwrap_err();
    assert_eq!(e.field(), Some("xml"));
    let e = Urdf::parse("<world/>", Path::new("r.urdf")).unwrap_err();
    assert_eq!(e.field(), Some("robot"));
}

fn models() -> MotorModels {
    MotorModels::load(fixture("motor-models.toml")).unwrap()
}

const GOOD: &str = r#"name = "t"
[bus]
mit_reply_id = 0x7F
[[joint]]
name = "index_mcp"
motor_id = 1
model = "AK80-9"
position_limits_deg = [-30.0, 90.0]
velocity_limit_deg_s = 600.0
acceleration_limit_deg_s2 = 8000.0
kp = 20.0
kd = 0.5
source = "index_mcp"
"#;

fn parse_err(text: &str) -> ConfigError {
    RobotHand::parse(text, Path::new("hand.toml"), &models()).unwrap_err()
}

#[test]
fn motor_models_file_has_the_documented_ranges() {
    let m = models();
    let ak = m.get("AK80-9").unwrap();
    assert_eq!(
        (
            ak.position.max,
            ak.velocity.max,
            ak.kp.max,
            ak.kd.max,
            ak.torque.max
        ),
        (12.5, 50.0, 500.0, 5.0, 18.0)
    );
    assert_eq!(m.get("AK10-9").unwrap().torque.max, 65.0);
    assert_eq!(
        (
            m.get("AK80-6").unwrap().velocity.max,
            m.get("AK80-6").unwrap().torque.max
        ),
        (76.0, 12.0)
    );
    assert_eq!(
        (
            m.get("AK80-64").unwrap().velocity.max,
            m.get("AK80-64").unwrap().torque.max
        ),
        (8.0, 144.0)
    );
    let e = MotorModels::parse("[X]\nposition = [1.0, -1.0]\nvelocity=[0.0,1.0]\nkp=[0.0,1.0]\nkd=[0.0,1.0]\ntorque=[0.0,1.0]\n", Path::new("m.toml")).unwrap_err();
    assert_eq!((e.line(), e.field()), (Some(2), Some("position")));
}

#[test]
fn malformed_hands_name_file_line_and_field() {
    RobotHand::parse(GOOD, Path::new("hand.toml"), &models()).unwrap();
    // (replace, with, expected line, expected field)
    let cases: &[(&str, &str, usize, &str)] = &[
        (
            "source = \"index_mcp\"",
            "source = \"index_knuckle\"",
            13,
            "source",
        ),
        ("model = \"AK80-9\"", "model = \"AK99\"", 7, "model"),
        ("kp = 20.0", "kp = 900.0", 11, "kp"),
        ("kd = 0.5", "kd = \"soft\"", 12, "kd"),
        (
            "position_limits_deg = [-30.0, 90.0]",
            "position_limits_deg = [90.0, -30.0]",
            8,
            "position_limits_deg",
        ),
        (
            "position_limits_deg = [-30.0, 90.0]",
            "position_limits_deg = [-30.0, 900.0]",
            8,
            "position_limits_deg",
        ),
        (
            "velocity_limit_deg_s = 600.0",
            "velocity_limit_deg_s = 6000.0",
            9,
            "velocity_limit_deg_s",
        ),
        (
            "velocity_limit_deg_s = 600.0",
            "velocity_limit_deg_s = -1.0",
            9,
            "velocity_limit_deg_s",
        ),
        ("kd = 0.5", "kd = 0.5\nkq = 1.0", 13, "kq"),
        ("motor_id = 1", "motor_id = 300", 6, "motor_id"),
        (
            "mit_reply_id = 0x7F",
            "mit_reply_id = 0x1",
            3,
            "mit_reply_id",
        ),
        (
            "source = \"index_mcp\"",
            "source = \"index_mcp\"\nsign = 2",
            14,
            "sign",
        ),
        (
            "name = \"t\"",
            "name = \"t\"\n[tracking]\npolicy = \"panic\"",
            3,
            "policy",
        ),
        // A rate whose period overflows a Duration, and one too fast for any bus.
        (
            "name = \"t\"",
            "name = \"t\"\n[control]\nrate_hz = 1e-20",
            3,
            "rate_hz",
        ),
        (
            "name = \"t\"",
            "name = \"t\"\n[control]\nrate_hz = 1e6",
            3,
            "rate_hz",
        ),
    ];
    for (from, to, line, field) in cases {
        assert!(GOOD.contains(from), "{from}");
        let e = parse_err(&GOOD.replace(from, to));
        let msg = e.to_string();
        eprintln!("{msg}");
        assert!(msg.starts_with("hand.toml:"), "{msg}");
        assert_eq!(
            (e.line(), e.field()),
            (Some(*line), Some(*field)),
            "{to}: {msg}"
        );
    }
    // A NaN zero offset would pass every range check and reach the motor.
    for zero in ["nan", "inf", "-inf"] {
        let e = parse_err(&GOOD.replace("kd = 0.5", &format!("kd = 0.5\nzero_deg = {zero}")));
        assert_eq!(e.field(), Some("zero_deg"), "{e}");
        assert!(e.to_string().contains("finite"), "{e}");
    }
    // Missing field: reported on the joint table, naming the field.
    let e = parse_err(&GOOD.replace("kp = 20.0\n", ""));
    assert_eq!(e.field(), Some("kp"));
    assert!(e.to_string().contains("missing"), "{e}");
    // Duplicate motor id across joints.
    let two = format!(
        "{GOOD}\n{}",
        &GOOD[GOOD.find("[[joint]]").unwrap()..]
            .replace("index_mcp\"\nmotor", "index_pip\"\nmotor")
    );
    let e = parse_err(&two);
    assert_eq!((e.field(), e.line()), (Some("motor_id"), Some(17)), "{e}");
    // Syntax error.
    let e = parse_err("name = \"t\"\n[[joint]\n");
    assert_eq!(e.line(), Some(2), "{e}");
    // A file that does not exist names the file.
    let e = RobotHand::load("/nonexistent/hand.toml").unwrap_err();
    assert!(e.to_string().contains("/nonexistent/hand.toml"), "{e}");
}

#[test]
fn canopen_and_mit_ids_must_not_collide() {
    let cano = r#"
[[joint]]
name = "wrist"
protocol = "canopen"
node_id = 1
counts_per_rad = 1000.0
position_limits_deg = [-10.0, 10.0]
velocity_limit_deg_s = 100.0
acceleration_limit_deg_s2 = 1000.0
source = "wrist_pitch"
"#;
    // RPDO1 of node 1 is 0x201; an MIT motor there collides.
    let text = format!("{}{cano}", GOOD.replace("motor_id = 1", "motor_id = 0x81"));
    let e = parse_err(&text);
    assert_eq!(e.field(), Some("node_id"), "{e}");
    // MIT reply on 0x000 with a CANopen node on the bus collides with NMT.
    let text = format!(
        "{}{cano}",
        GOOD.replace("mit_reply_id = 0x7F", "mit_reply_id = 0")
    );
    assert!(parse_err(&text).to_string().contains("NMT"));
    RobotHand::parse(&format!("{GOOD}{cano}"), Path::new("hand.toml"), &models()).unwrap();
}

/// A CiA 402 drive's whole range must fit its 32-bit target (and profile velocity) at load
/// time, as an MIT drive's must fit its packing ranges: `counts_per_rad = 1e30` would send
/// the saturated target 2147483647.
#[test]
fn a_canopen_joint_whose_range_overflows_the_drive_is_refused_at_load() {
    let text = std::fs::read_to_string(fixture("robot-hands/canopen-6.toml")).unwrap();
    let m = models();
    RobotHand::parse(&text, Path::new("canopen.toml"), &m).unwrap();
    let huge = text.replacen("counts_per_rad = 10430.378", "counts_per_rad = 1e30", 1);
    let e = RobotHand::parse(&huge, Path::new("canopen.toml"), &m).unwrap_err();
    assert_eq!(e.field(), Some("position_limits_deg"), "{e}");
    assert!(e.to_string().contains("32-bit"), "{e}");
    // Within the position range but a velocity limit past the 32-bit profile velocity.
    let fast = text.replacen("counts_per_rad = 10430.378", "counts_per_rad = 1e9", 1);
    let e = RobotHand::parse(&fast, Path::new("canopen.toml"), &m).unwrap_err();
    assert!(e.to_string().contains("32-bit"), "{e}");
    // The largest that fits still loads, and its commands stay within the drive's range.
    let hand = RobotHand::parse(
        &text.replacen("counts_per_rad = 10430.378", "counts_per_rad = 1e6", 1),
        Path::new("canopen.toml"),
        &m,
    )
    .unwrap();
    for j in &hand.joints {
        if let MotorConfig::Canopen { counts_per_rad, .. } = j.motor {
            for deg in [j.limits.min_deg, j.limits.max_deg] {
                let c = f64::from(j.motor_rad(deg)) * counts_per_rad;
                assert!(c.abs() < f64::from(i32::MAX), "{deg}° → {c}");
            }
        }
    }
}

#[test]
fn special_files_are_refused_where_a_file_is_expected() {
    for p in ["/dev/zero", "/dev/null"] {
        if !Path::new(p).exists() {
            continue;
        }
        let e = RobotHand::load(p).unwrap_err().to_string();
        assert!(e.contains("special file") && e.contains(p), "{e}");
        let e = MotorModels::load(p).unwrap_err().to_string();
        assert!(e.contains("special file"), "{e}");
        let e = Urdf::load(p).unwrap_err().to_string();
        assert!(e.contains("special file"), "{e}");
        let e = motor_bus::read_log(p).unwrap_err().to_string();
        assert!(e.contains("special file"), "{e}");
    }
    // A robot file whose motor models or URDF point at a device.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(fixture("robot-hands/mit-11-coupled.toml")).unwrap();
    let models = fixture("motor-models.toml").display().to_string();
    let text = text.replace("\"../motor-models.toml\"", &format!("{models:?}"));
    for (from, to) in [
        ("\"mit-11-coupled.urdf\"", "\"/dev/zero\""),
        (&format!("{models:?}")[..], "\"/dev/zero\""),
    ] {
        let to_dev = text.replace(from, to);
        assert_ne!(to_dev, text);
        let p = dir.path().join("hand.toml");
        std::fs::write(&p, to_dev).unwrap();
        let e = RobotHand::load(&p).unwrap_err().to_string();
        assert!(e.contains("special file"), "{e}");
    }
}

#[test]
fn a_candump_log_without_line_breaks_is_refused_at_the_line_limit() {
    let long = vec![b'1'; motor_bus::candump::MAX_LINE * 4];
    let e = motor_bus::candump::read_log_from(&long[..], Path::new("x.log")).unwrap_err();
    assert!(e.to_string().contains("more than"), "{e}");
}
