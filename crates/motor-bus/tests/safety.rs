//! Safety behaviour (issue 6): clamping, rate limiting, the tracking-loss policy and its
//! reaction time, disable frames on shutdown / drop / panic, and no NaN on the bus.

mod common;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::{enable, fist, hand, pose, run};
use motor_bus::config::{LostPolicy, MitRanges, MotorConfig, RobotHand};
use motor_bus::protocol::canopen::{self, controlword};
use motor_bus::protocol::mit;
use motor_bus::transport::sim::SimNode;
use motor_bus::{
    BusError, CanBus, CanFrame, ControlError, Controller, HandEstimate, RetargetMode, SimBus,
    TrackingState,
};

fn mit_of(h: &RobotHand, joint: &str) -> (u16, MitRanges, usize) {
    let i = h.joint_index(joint).unwrap();
    match &h.joints[i].motor {
        MotorConfig::Mit {
            motor_id, ranges, ..
        } => (*motor_id, *ranges, i),
        MotorConfig::Canopen { .. } => panic!("not MIT"),
    }
}

/// Decoded MIT commands sent to `id` after cycle time `from`: (time, command).
fn commands(
    bus: &SimBus,
    id: u16,
    r: &MitRanges,
    from: Duration,
) -> Vec<(Duration, motor_bus::MotorCommand)> {
    bus.sent
        .iter()
        .filter(|(t, f)| {
            *t >= from
                && f.is_standard_data(id as u32)
                && f.len() == 8
                && mit::special(f.data()).is_none()
        })
        .map(|(t, f)| {
            let mut d = [0u8; 8];
            d.copy_from_slice(f.data());
            (*t, mit::decode_command(r, &d))
        })
        .collect()
}

#[test]
fn a_target_outside_the_limits_is_clamped() {
    let h = hand("mit-22.toml");
    let (id, r, i) = mit_of(&h, "index_mcp");
    let j = h.joints[i].clone();
    let mut ctl = Controller::new(h, SimBus::for_hand(&hand("mit-22.toml"), 0.0));
    let k = enable(&mut ctl);
    let over = HandEstimate::tracked(pose(&[("index_mcp", 200.0), ("index_pip", -50.0)]));
    let k = run(&mut ctl, k, 150, Some(&over));
    assert_eq!(
        ctl.targets()[i].position_deg,
        90.0,
        "clamped to the upper limit"
    );
    let pip = ctl.hand().joint_index("index_pip").unwrap();
    assert_eq!(
        ctl.targets()[pip].position_deg,
        0.0,
        "clamped to the lower limit"
    );
    let lsb = mit::lsb(r.position, 16);
    for (_, c) in commands(ctl.bus(), id, &r, Duration::ZERO) {
        assert!(
            c.position <= j.motor_rad(90.0) + lsb,
            "a frame beyond the limit: {}",
            c.position
        );
    }
    let _ = run(&mut ctl, k, 1, Some(&over));
}

#[test]
fn a_jump_is_rate_limited() {
    let h = hand("mit-22.toml");
    let (id, r, i) = mit_of(&h, "index_mcp");
    let lim = h.joints[i].limits;
    let period = h.period().as_secs_f32();
    let mut ctl = Controller::new(h, SimBus::for_hand(&hand("mit-22.toml"), 0.0));
    let k = enable(&mut ctl);
    let k = run(&mut ctl, k, 30, Some(&HandEstimate::tracked([0.0; 22])));
    let jump_at = ctl.hand().period() * k;
    let _ = run(
        &mut ctl,
        k,
        150,
        Some(&HandEstimate::tracked(pose(&[("index_mcp", 80.0)]))),
    );
    let cmds = commands(ctl.bus(), id, &r, jump_at);
    let lsb_deg = mit::lsb(r.position, 16).to_degrees();
    let v_lsb = mit::lsb(r.velocity, 12).to_degrees();
    let mut prev_v = cmds[0].1.velocity.to_degrees();
    let mut max_step = 0.0f32;
    for w in cmds.windows(2) {
        let dp = (w[1].1.position - w[0].1.position).to_degrees();
        max_step = max_step.max(dp.abs());
        assert!(
            dp.abs() <= lim.velocity_deg_s * period + 2.0 * lsb_deg,
            "step {dp}° > {}°",
            lim.velocity_deg_s * period
        );
        let v = w[1].1.velocity.to_degrees();
        assert!(
            (v - prev_v).abs() <= lim.acceleration_deg_s2 * period + 2.0 * v_lsb,
            "Δv {}",
            v - prev_v
        );
        prev_v = v;
    }
    // It did move at the speed limit (the test would pass vacuously otherwise) …
    assert!(
        max_step > 0.9 * lim.velocity_deg_s * period,
        "max step {max_step}"
    );
    // … and got there without overshoot.
    let last = cmds.last().unwrap().1.position.to_degrees();
    assert!((last - 80.0).abs() < 0.05, "{last}");
    let peak = cmds
        .iter()
        .map(|(_, c)| c.position.to_degrees())
        .fold(f32::MIN, f32::max);
    // No overshoot beyond encoding and f32 rounding (a few hundredths of a degree).
    assert!(peak <= 80.0 + 0.05, "overshoot to {peak}");
}

/// Runs good estimates, then bad ones (`bad`), and returns (time of the last good estimate,
/// time the policy engaged, controller).
fn lose_hand(file: &str, bad: Option<HandEstimate>) -> (Duration, Duration, Controller<SimBus>) {
    let h = hand(file);
    let bus = SimBus::for_hand(&h, 0.0);
    let mut ctl = Controller::new(h, bus);
    let p = ctl.hand().period();
    let k = enable(&mut ctl);
    let good = HandEstimate::tracked(fist());
    let k = run(&mut ctl, k, 150, Some(&good));
    let last_good = p * (k - 1);
    for kk in k..k + 300 {
        let r = ctl.step(p * kk, bad.as_ref()).unwrap();
        if matches!(r.mode, RetargetMode::Lost(_)) {
            return (last_good, p * kk, ctl);
        }
    }
    panic!("policy never engaged");
}

#[test]
fn a_lost_hand_triggers_the_policy_within_the_stated_time() {
    let lost = HandEstimate::lost();
    let low_conf = HandEstimate {
        confidence: 0.1,
        ..HandEstimate::tracked(fist())
    };
    let nan = HandEstimate {
        angles_deg: [f32::NAN; 22],
        ..HandEstimate::tracked(fist())
    };
    for (file, bad) in [
        ("mit-22.toml", Some(lost)),
        ("mit-22.toml", Some(low_conf)),
        ("mit-22.toml", Some(nan)),
        ("mit-22.toml", None),
        ("mit-11-coupled.toml", Some(lost)),
        ("canopen-6.toml", Some(lost)),
    ] {
        let (last_good, engaged, ctl) = lose_hand(file, bad);
        let t = ctl.hand().tracking;
        let stated = Duration::from_millis(t.lost_after_ms as u64) + ctl.hand().period();
        let took = engaged - last_good;
        assert!(
            took <= stated,
            "{file}: policy after {took:?}, stated {stated:?}"
        );
        assert!(
            took >= Duration::from_millis(t.lost_after_ms as u64),
            "{file}: too early ({took:?})"
        );
    }
}

#[test]
fn hold_keeps_the_pose_then_relaxes() {
    let (_, engaged, mut ctl) = lose_hand("mit-22.toml", Some(HandEstimate::lost()));
    assert_eq!(ctl.hand().tracking.policy, LostPolicy::Hold);
    let p = ctl.hand().period();
    let k0 = (engaged.as_secs_f64() / p.as_secs_f64()).round() as u32 + 1;
    let held: Vec<f32> = ctl.targets().iter().map(|t| t.position_deg).collect();
    let full_kp: Vec<f32> = ctl.hand().joints.iter().map(|j| j.kp).collect();
    let k = run(&mut ctl, k0, 150, Some(&HandEstimate::lost()));
    for (t, h) in ctl.targets().iter().zip(&held) {
        assert!(
            (t.position_deg - h).abs() < 0.5,
            "held {h} → {}",
            t.position_deg
        );
    }
    assert_eq!(ctl.targets()[0].kp, full_kp[0], "hold keeps full gains");
    // relax_after_ms = 2000, ramp 200 ms: fully relaxed (kp × 0) by then.
    let _ = run(&mut ctl, k, 2300 * 150 / 1000, Some(&HandEstimate::lost()));
    assert!(
        ctl.targets().iter().all(|t| t.kp == 0.0),
        "relaxed after relax_after_ms"
    );
}

#[test]
fn relax_ramps_the_sent_gains_to_zero() {
    let (_, engaged, mut ctl) = lose_hand("mit-11-coupled.toml", Some(HandEstimate::lost()));
    let p = ctl.hand().period();
    let k0 = (engaged.as_secs_f64() / p.as_secs_f64()).round() as u32 + 1;
    let ramp = ctl.hand().tracking.relax_ramp_ms;
    let _ = run(
        &mut ctl,
        k0,
        ramp * 150 / 1000 + 2,
        Some(&HandEstimate::lost()),
    );
    let h = ctl.hand().clone();
    let (id, r, _) = mit_of(&h, "index_pip");
    let cmds = commands(ctl.bus(), id, &r, engaged);
    let last = cmds.last().unwrap().1;
    assert!(last.kp <= mit::lsb(r.kp, 12), "kp on the wire {}", last.kp);
    assert!(
        (last.kd - 0.4 * 0.5).abs() <= mit::lsb(r.kd, 12),
        "kd keeps damping: {}",
        last.kd
    );
    // Reacquiring ramps back up without a jump from the limp pose.
    let before: Vec<f32> = ctl.targets().iter().map(|t| t.position_deg).collect();
    let k = k0 + ramp * 150 / 1000 + 2;
    ctl.step(p * k, Some(&HandEstimate::tracked(fist())))
        .unwrap();
    for (b, t) in before.iter().zip(ctl.targets()) {
        assert!((t.position_deg - b).abs() <= 600.0 / 150.0 + 1e-3);
    }
}

#[test]
fn home_moves_to_the_home_pose() {
    let (_, engaged, mut ctl) = lose_hand("canopen-6.toml", Some(HandEstimate::lost()));
    let p = ctl.hand().period();
    let k0 = (engaged.as_secs_f64() / p.as_secs_f64()).round() as u32 + 1;
    let _ = run(&mut ctl, k0, 150, Some(&HandEstimate::lost()));
    for (t, j) in ctl.targets().iter().zip(&ctl.hand().joints) {
        assert!(
            (t.position_deg - j.home_deg).abs() < 0.01,
            "{}: {} vs home {}",
            j.name,
            t.position_deg,
            j.home_deg
        );
    }
}

#[test]
fn enabling_starts_from_the_measured_position() {
    let h = hand("mit-22.toml");
    let bus = SimBus::for_hand(&h, 12.0); // every joint 12° off home
    let (id, r, i) = mit_of(&h, "index_pip");
    let start = h.joints[i].limits.clamp(h.joints[i].home_deg + 12.0);
    let mut ctl = Controller::new(h, bus);
    let k = enable(&mut ctl);
    let _ = run(&mut ctl, k, 1, Some(&HandEstimate::tracked([0.0; 22])));
    let first = commands(ctl.bus(), id, &r, Duration::ZERO)[0]
        .1
        .position
        .to_degrees();
    assert!(
        (first - start).abs() < 600.0 / 150.0 + 0.01,
        "first command {first}°, motor at {start}°"
    );
}

/// A bus that records what was sent into shared memory, so a test can look after the
/// controller is gone.
struct Recorder(SimBus, Arc<Mutex<Vec<CanFrame>>>);
impl CanBus for Recorder {
    fn send(&mut self, now: Duration, f: &CanFrame) -> Result<(), BusError> {
        self.1.lock().unwrap().push(*f);
        self.0.send(now, f)
    }
    fn try_recv(&mut self, now: Duration) -> Result<Option<CanFrame>, BusError> {
        self.0.try_recv(now)
    }
}

fn exits(sent: &[CanFrame]) -> std::collections::BTreeSet<u32> {
    sent.iter()
        .filter(|f| mit::special(f.data()) == Some(mit::Special::ExitMotorMode))
        .map(|f| f.id())
        .collect()
}

#[test]
fn shutdown_sends_the_disable_frames() {
    let h = hand("mit-22.toml");
    let mut ctl = Controller::new(h.clone(), SimBus::for_hand(&h, 0.0));
    let k = enable(&mut ctl);
    let k = run(&mut ctl, k, 20, Some(&HandEstimate::tracked(fist())));
    let n_before = ctl.bus().sent.len();
    ctl.shutdown(ctl.hand().period() * k).unwrap();
    let after: Vec<CanFrame> = ctl.bus().sent[n_before..].iter().map(|(_, f)| *f).collect();
    assert_eq!(
        exits(&after),
        (1..=22).collect(),
        "exit motor mode to every motor"
    );
    assert!(
        ctl.bus()
            .nodes()
            .iter()
            .all(|n| matches!(n, SimNode::Mit(m) if !m.motor_mode))
    );
    assert!(matches!(
        ctl.step(ctl.hand().period() * (k + 1), None),
        Err(ControlError::Disabled)
    ));

    let h = hand("canopen-6.toml");
    let mut ctl = Controller::new(h.clone(), SimBus::for_hand(&h, 0.0));
    let k = enable(&mut ctl);
    let k = run(&mut ctl, k, 20, Some(&HandEstimate::tracked(fist())));
    let n_before = ctl.bus().sent.len();
    ctl.shutdown(ctl.hand().period() * k).unwrap();
    let after: Vec<CanFrame> = ctl.bus().sent[n_before..].iter().map(|(_, f)| *f).collect();
    for node in 10u8..16 {
        assert!(after.iter().any(|f| f.id() == 0x200 + node as u32
            && canopen::parse_rpdo1(f).unwrap().0 == controlword::SHUTDOWN));
        assert!(after.contains(&canopen::sdo_download(node, 0x6040, 0, 6, 2)));
        assert!(after.contains(&canopen::nmt(canopen::NmtCommand::PreOperational, node)));
    }
    assert!(ctl.bus().nodes().iter().all(
        |n| matches!(n, SimNode::Cia402(d) if d.state == canopen::Cia402State::ReadyToSwitchOn)
    ));
}

#[test]
fn dropping_the_guard_or_panicking_disables() {
    let h = hand("mit-22.toml");
    let sent = Arc::new(Mutex::new(Vec::new()));
    {
        let mut g =
            Controller::new(h.clone(), Recorder(SimBus::for_hand(&h, 0.0), sent.clone())).guard();
        for k in 0..30 {
            g.step(h.period() * k, Some(&HandEstimate::tracked(fist())))
                .unwrap();
        }
    }
    assert_eq!(exits(&sent.lock().unwrap()), (1..=22).collect());

    let sent = Arc::new(Mutex::new(Vec::new()));
    let s2 = sent.clone();
    let h2 = h.clone();
    let r = std::panic::catch_unwind(move || {
        let mut g = Controller::new(h2.clone(), Recorder(SimBus::for_hand(&h2, 0.0), s2)).guard();
        for k in 0..30 {
            g.step(h2.period() * k, Some(&HandEstimate::tracked(fist())))
                .unwrap();
        }
        panic!("vision thread exploded");
    });
    assert!(r.is_err());
    assert_eq!(
        exits(&sent.lock().unwrap()),
        (1..=22).collect(),
        "disabled while unwinding"
    );
}

#[test]
fn the_shutdown_flag_disables_at_the_next_step() {
    let h = hand("mit-22.toml");
    let mut ctl = Controller::new(h.clone(), SimBus::for_hand(&h, 0.0));
    let flag = Arc::new(AtomicBool::new(false));
    ctl.watch_shutdown(flag.clone());
    let k = enable(&mut ctl);
    let k = run(&mut ctl, k, 5, Some(&HandEstimate::tracked(fist())));
    flag.store(true, Ordering::SeqCst);
    let n = ctl.bus().sent.len();
    assert!(matches!(
        ctl.step(h.period() * k, None),
        Err(ControlError::Interrupted)
    ));
    let after: Vec<CanFrame> = ctl.bus().sent[n..].iter().map(|(_, f)| *f).collect();
    assert_eq!(exits(&after), (1..=22).collect());
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 24, .. Default::default() })]
    #[test]
    fn nan_never_reaches_a_motor(seq in proptest::collection::vec(
        (proptest::collection::vec(proptest::prop_oneof![
            4 => -300.0f32..300.0,
            1 => proptest::strategy::Just(f32::NAN),
            1 => proptest::strategy::Just(f32::INFINITY),
            1 => proptest::strategy::Just(f32::NEG_INFINITY)], 22),
         proptest::prop_oneof![3 => 0.0f32..1.0, 1 => proptest::strategy::Just(f32::NAN)],
         proptest::bool::ANY), 5..40)) {
        let h = hand("mit-22.toml");
        let mut ctl = Controller::new(h.clone(), SimBus::for_hand(&h, 0.0));
        let k0 = enable(&mut ctl);
        for (i, (angles, conf, tracked)) in seq.iter().enumerate() {
            let mut a = [0.0f32; 22];
            a.copy_from_slice(angles);
            let e = HandEstimate { angles_deg: a, confidence: *conf, tracking: if *tracked { TrackingState::Tracking } else { TrackingState::Lost } };
            ctl.step(h.period() * (k0 + i as u32), Some(&e)).unwrap();
        }
        for j in &h.joints {
            let MotorConfig::Mit { motor_id, ranges, .. } = &j.motor else { continue };
            let lsb = mit::lsb(ranges.position, 16);
            let (lo, hi) = (j.motor_rad(j.limits.min_deg), j.motor_rad(j.limits.max_deg));
            for (_, c) in commands(ctl.bus(), *motor_id, ranges, Duration::ZERO) {
                proptest::prop_assert!(c.position >= lo.min(hi) - lsb && c.position <= hi.max(lo) + lsb, "{}: {}", j.name, c.position);
                proptest::prop_assert!(c.kp <= j.kp + mit::lsb(ranges.kp, 12));
            }
        }
        for t in ctl.targets() {
            proptest::prop_assert!(t.position_deg.is_finite() && t.velocity_deg_s.is_finite() && t.kp.is_finite());
        }
    }
}
