//! Generates a DBC file describing every frame the given hands put on the bus, so cantools,
//! SavvyCAN or Wireshark decode a logged session. `fixtures/copycat.dbc` is this output for the
//! fixture hands; a test keeps the two identical.
//!
//! - `MIT_CMD_xx` (id = motor id): p, v, Kp, Kd, t_ff with the motor model's scaling (big-endian,
//!   DBC byte order `@0`). The special frames share the id: they are the raw values
//!   t_ff = 0xFFC/0xFFD/0xFFE with every other field all ones, labelled through `VAL_` on t_ff.
//! - `MIT_REPLY` (id = the hands' reply id): multiplexed on byte 0 (motor id), p/v/t per motor
//!   with its model's scaling, temperature and error code.
//! - CANopen: `NMT`, `SYNC`, and per node `EMCY`, `TPDO1`, `RPDO1`, `SDO_TX`, `SDO_RX`,
//!   `HEARTBEAT` (little-endian, `@1`).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::config::{MitRanges, MotorConfig, RobotHand, Span};

/// The hands cannot share one DBC.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("CAN id {id:#05X} is used by both {first} and {second}")]
pub struct DbcError {
    /// The id.
    pub id: u32,
    /// First user.
    pub first: String,
    /// Second user.
    pub second: String,
}

struct Msg {
    name: String,
    dlc: u8,
    sender: &'static str,
    text: String,
    owner: String,
}

fn factor(span: Span, bits: u32) -> f64 {
    (span.max as f64 - span.min as f64) / ((1u64 << bits) - 1) as f64
}

#[allow(clippy::too_many_arguments)] // one DBC signal line: every field is needed
fn sig(
    out: &mut String,
    name: &str,
    mux: &str,
    start: u32,
    len: u32,
    big_endian: bool,
    signed: bool,
    f: f64,
    off: f64,
    min: f64,
    max: f64,
    unit: &str,
    rx: &str,
) {
    let mux = if mux.is_empty() {
        String::new()
    } else {
        format!(" {mux}")
    };
    let _ = writeln!(
        out,
        " SG_ {name}{mux} : {start}|{len}@{}{} ({f},{off}) [{min}|{max}] \"{unit}\" {rx}",
        if big_endian { 0 } else { 1 },
        if signed { '-' } else { '+' }
    );
}

fn mit_cmd(r: &MitRanges) -> String {
    let mut s = String::new();
    let sp = |x: Span| (x.min as f64, x.max as f64);
    let (a, b) = sp(r.position);
    sig(
        &mut s,
        "p_des",
        "",
        7,
        16,
        true,
        false,
        factor(r.position, 16),
        a,
        a,
        b,
        "rad",
        "MitMotors",
    );
    let (a, b) = sp(r.velocity);
    sig(
        &mut s,
        "v_des",
        "",
        23,
        12,
        true,
        false,
        factor(r.velocity, 12),
        a,
        a,
        b,
        "rad/s",
        "MitMotors",
    );
    let (a, b) = sp(r.kp);
    sig(
        &mut s,
        "kp",
        "",
        27,
        12,
        true,
        false,
        factor(r.kp, 12),
        a,
        a,
        b,
        "Nm/rad",
        "MitMotors",
    );
    let (a, b) = sp(r.kd);
    sig(
        &mut s,
        "kd",
        "",
        47,
        12,
        true,
        false,
        factor(r.kd, 12),
        a,
        a,
        b,
        "Nms/rad",
        "MitMotors",
    );
    let (a, b) = sp(r.torque);
    sig(
        &mut s,
        "t_ff",
        "",
        51,
        12,
        true,
        false,
        factor(r.torque, 12),
        a,
        a,
        b,
        "Nm",
        "MitMotors",
    );
    s
}

/// Generates the DBC text for these hands.
pub fn generate(hands: &[&RobotHand]) -> Result<String, DbcError> {
    let mut msgs: BTreeMap<u32, Msg> = BTreeMap::new();
    let mut comments: Vec<String> = Vec::new();
    let mut values: Vec<String> = Vec::new();
    // reply id → motor id → (model, ranges, owner)
    let mut replies: BTreeMap<u16, BTreeMap<u16, (String, MitRanges, String)>> = BTreeMap::new();
    let add = |msgs: &mut BTreeMap<u32, Msg>, id: u32, m: Msg| -> Result<(), DbcError> {
        if let Some(prev) = msgs.get(&id) {
            let broadcast = m.name == "NMT" || m.name == "SYNC";
            if broadcast && prev.name == m.name && prev.text == m.text {
                return Ok(()); // the same broadcast message from two hands
            }
            return Err(DbcError {
                id,
                first: prev.owner.clone(),
                second: m.owner,
            });
        }
        msgs.insert(id, m);
        Ok(())
    };
    for hand in hands {
        let mut any_canopen = false;
        for j in &hand.joints {
            let owner = format!("`{}` joint `{}`", hand.name, j.name);
            match &j.motor {
                MotorConfig::Mit {
                    motor_id,
                    model,
                    ranges,
                } => {
                    let id = *motor_id as u32;
                    add(
                        &mut msgs,
                        id,
                        Msg {
                            name: format!("MIT_CMD_{id:02X}"),
                            dlc: 8,
                            sender: "Host",
                            text: mit_cmd(ranges),
                            owner: owner.clone(),
                        },
                    )?;
                    comments.push(format!("CM_ BO_ {id} \"MIT command to motor {id} ({model}, joint {}). FF FF FF FF FF FF FF FC/FD/FE = enter/exit motor mode, set zero.\";", j.name));
                    values.push(format!("VAL_ {id} t_ff 4092 \"ENTER_MOTOR_MODE_if_all_other_fields_max\" 4093 \"EXIT_MOTOR_MODE_if_all_other_fields_max\" 4094 \"SET_ZERO_if_all_other_fields_max\" ;"));
                    replies
                        .entry(hand.bus.mit_reply_id)
                        .or_default()
                        .insert(*motor_id, (model.clone(), *ranges, owner));
                }
                MotorConfig::Canopen {
                    node_id,
                    counts_per_rad,
                } => {
                    any_canopen = true;
                    let n = *node_id as u32;
                    let f = 1.0 / counts_per_rad;
                    let mut s = String::new();
                    sig(
                        &mut s,
                        "error_code",
                        "",
                        0,
                        16,
                        false,
                        false,
                        1.0,
                        0.0,
                        0.0,
                        65535.0,
                        "",
                        "Host",
                    );
                    sig(
                        &mut s,
                        "error_register",
                        "",
                        16,
                        8,
                        false,
                        false,
                        1.0,
                        0.0,
                        0.0,
                        255.0,
                        "",
                        "Host",
                    );
                    sig(
                        &mut s,
                        "vendor",
                        "",
                        24,
                        40,
                        false,
                        false,
                        1.0,
                        0.0,
                        0.0,
                        1_099_511_627_775.0,
                        "",
                        "Host",
                    );
                    add(
                        &mut msgs,
                        0x080 + n,
                        Msg {
                            name: format!("EMCY_{n:02X}"),
                            dlc: 8,
                            sender: "Drives",
                            text: s,
                            owner: owner.clone(),
                        },
                    )?;
                    let mut s = String::new();
                    sig(
                        &mut s,
                        "statusword",
                        "",
                        0,
                        16,
                        false,
                        false,
                        1.0,
                        0.0,
                        0.0,
                        65535.0,
                        "",
                        "Host",
                    );
                    sig(
                        &mut s,
                        "position_actual",
                        "",
                        16,
                        32,
                        false,
                        true,
                        f,
                        0.0,
                        i32::MIN as f64 * f,
                        i32::MAX as f64 * f,
                        "rad",
                        "Host",
                    );
                    add(
                        &mut msgs,
                        0x180 + n,
                        Msg {
                            name: format!("TPDO1_{n:02X}"),
                            dlc: 6,
                            sender: "Drives",
                            text: s,
                            owner: owner.clone(),
                        },
                    )?;
                    let mut s = String::new();
                    sig(
                        &mut s,
                        "controlword",
                        "",
                        0,
                        16,
                        false,
                        false,
                        1.0,
                        0.0,
                        0.0,
                        65535.0,
                        "",
                        "Drives",
                    );
                    sig(
                        &mut s,
                        "target_position",
                        "",
                        16,
                        32,
                        false,
                        true,
                        f,
                        0.0,
                        i32::MIN as f64 * f,
                        i32::MAX as f64 * f,
                        "rad",
                        "Drives",
                    );
                    add(
                        &mut msgs,
                        0x200 + n,
                        Msg {
                            name: format!("RPDO1_{n:02X}"),
                            dlc: 6,
                            sender: "Host",
                            text: s,
                            owner: owner.clone(),
                        },
                    )?;
                    for (base, name, sender, rx) in [
                        (0x580, "SDO_TX", "Drives", "Host"),
                        (0x600, "SDO_RX", "Host", "Drives"),
                    ] {
                        let mut s = String::new();
                        sig(
                            &mut s, "command", "", 0, 8, false, false, 1.0, 0.0, 0.0, 255.0, "", rx,
                        );
                        sig(
                            &mut s, "index", "", 8, 16, false, false, 1.0, 0.0, 0.0, 65535.0, "",
                            rx,
                        );
                        sig(
                            &mut s, "subindex", "", 24, 8, false, false, 1.0, 0.0, 0.0, 255.0, "",
                            rx,
                        );
                        sig(
                            &mut s,
                            "data",
                            "",
                            32,
                            32,
                            false,
                            false,
                            1.0,
                            0.0,
                            0.0,
                            4_294_967_295.0,
                            "",
                            rx,
                        );
                        add(
                            &mut msgs,
                            base + n,
                            Msg {
                                name: format!("{name}_{n:02X}"),
                                dlc: 8,
                                sender,
                                text: s,
                                owner: owner.clone(),
                            },
                        )?;
                    }
                    let mut s = String::new();
                    sig(
                        &mut s,
                        "nmt_state",
                        "",
                        0,
                        8,
                        false,
                        false,
                        1.0,
                        0.0,
                        0.0,
                        255.0,
                        "",
                        "Host",
                    );
                    add(
                        &mut msgs,
                        0x700 + n,
                        Msg {
                            name: format!("HEARTBEAT_{n:02X}"),
                            dlc: 1,
                            sender: "Drives",
                            text: s,
                            owner: owner.clone(),
                        },
                    )?;
                    comments.push(format!("CM_ BO_ {} \"RPDO1 of CiA 402 node {n} (joint {}): controlword 0x6040 + target position 0x607A, {counts_per_rad} counts/rad.\";", 0x200 + n, j.name));
                    comments.push(format!("CM_ BO_ {} \"TPDO1 of CiA 402 node {n}: statusword 0x6041 + position actual 0x6064.\";", 0x180 + n));
                    values.push(format!("VAL_ {} command 47 \"download_1_byte\" 43 \"download_2_bytes\" 39 \"download_3_bytes\" 35 \"download_4_bytes\" 64 \"upload_request\" 128 \"abort\" ;", 0x600 + n));
                    values.push(format!("VAL_ {} command 96 \"download_ack\" 79 \"upload_1_byte\" 75 \"upload_2_bytes\" 71 \"upload_3_bytes\" 67 \"upload_4_bytes\" 128 \"abort\" ;", 0x580 + n));
                    values.push(format!("VAL_ {} nmt_state 0 \"boot_up\" 4 \"stopped\" 5 \"operational\" 127 \"pre_operational\" ;", 0x700 + n));
                    values.push(format!("VAL_ {} controlword 6 \"shutdown\" 7 \"switch_on\" 15 \"enable_operation\" 0 \"disable_voltage\" 2 \"quick_stop\" 128 \"fault_reset\" ;", 0x200 + n));
                }
            }
        }
        if any_canopen {
            let mut s = String::new();
            sig(
                &mut s, "command", "", 0, 8, false, false, 1.0, 0.0, 0.0, 255.0, "", "Drives",
            );
            sig(
                &mut s, "node_id", "", 8, 8, false, false, 1.0, 0.0, 0.0, 127.0, "", "Drives",
            );
            add(
                &mut msgs,
                0,
                Msg {
                    name: "NMT".into(),
                    dlc: 2,
                    sender: "Host",
                    text: s,
                    owner: format!("`{}` (CANopen NMT)", hand.name),
                },
            )?;
            values.push("VAL_ 0 command 1 \"start\" 2 \"stop\" 128 \"pre_operational\" 129 \"reset_node\" 130 \"reset_communication\" ;".into());
            add(
                &mut msgs,
                0x080,
                Msg {
                    name: "SYNC".into(),
                    dlc: 0,
                    sender: "Host",
                    text: String::new(),
                    owner: format!("`{}` (CANopen SYNC)", hand.name),
                },
            )?;
        }
    }
    for (rid, motors) in &replies {
        let mut s = String::new();
        sig(
            &mut s, "motor_id", "M", 7, 8, true, false, 1.0, 0.0, 0.0, 255.0, "", "Host",
        );
        for (mid, (_, r, _)) in motors {
            let m = format!("m{mid}");
            let (a, b) = (r.position.min as f64, r.position.max as f64);
            sig(
                &mut s,
                &format!("p_{mid:02X}"),
                &m,
                15,
                16,
                true,
                false,
                factor(r.position, 16),
                a,
                a,
                b,
                "rad",
                "Host",
            );
            let (a, b) = (r.velocity.min as f64, r.velocity.max as f64);
            sig(
                &mut s,
                &format!("v_{mid:02X}"),
                &m,
                31,
                12,
                true,
                false,
                factor(r.velocity, 12),
                a,
                a,
                b,
                "rad/s",
                "Host",
            );
            let (a, b) = (r.torque.min as f64, r.torque.max as f64);
            sig(
                &mut s,
                &format!("t_{mid:02X}"),
                &m,
                35,
                12,
                true,
                false,
                factor(r.torque, 12),
                a,
                a,
                b,
                "Nm",
                "Host",
            );
            sig(
                &mut s,
                &format!("temperature_{mid:02X}"),
                &m,
                55,
                8,
                true,
                false,
                1.0,
                0.0,
                0.0,
                255.0,
                "degC",
                "Host",
            );
            sig(
                &mut s,
                &format!("error_{mid:02X}"),
                &m,
                63,
                8,
                true,
                false,
                1.0,
                0.0,
                0.0,
                255.0,
                "",
                "Host",
            );
            values.push(format!(
                "VAL_ {rid} error_{mid:02X} 0 \"none\" 1 \"over_temperature\" ;"
            ));
        }
        let owner = motors
            .values()
            .next()
            .map_or_else(String::new, |(_, _, o)| o.clone());
        add(
            &mut msgs,
            *rid as u32,
            Msg {
                name: "MIT_REPLY".into(),
                dlc: 8,
                sender: "MitMotors",
                text: s,
                owner,
            },
        )?;
        comments.push(format!("CM_ BO_ {rid} \"MIT replies (the drives' CAN master id), multiplexed on byte 0 = motor id. Some firmware sends 6 bytes (no temperature/error).\";"));
    }

    let mut out = String::new();
    out.push_str("VERSION \"copycat motor-bus\"\n\n\nNS_ :\n\tCM_\n\tVAL_\n\nBS_:\n\nBU_: Host MitMotors Drives\n\n");
    for (id, m) in &msgs {
        let _ = writeln!(out, "BO_ {id} {}: {} {}", m.name, m.dlc, m.sender);
        out.push_str(&m.text);
        out.push('\n');
    }
    out.push_str("CM_ \"Generated by motor-bus (crates/motor-bus/src/dbc.rs) from fixtures/robot-hands; regenerate with MOTOR_BUS_BLESS=1 cargo test -p motor-bus --test dbc.\";\n");
    for c in &comments {
        out.push_str(c);
        out.push('\n');
    }
    let mut seen = std::collections::BTreeSet::new();
    for v in values.iter().filter(|v| seen.insert(v.as_str())) {
        out.push_str(v);
        out.push('\n');
    }
    Ok(out)
}
