//! Shared test helpers.
#![allow(dead_code)]

use std::path::PathBuf;
use std::time::Duration;

use motor_bus::{CanBus, Controller, HandEstimate, LoopPhase, RobotHand, human_joint_index};

pub fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

pub fn hand(name: &str) -> RobotHand {
    RobotHand::load(fixture(&format!("robot-hands/{name}"))).unwrap_or_else(|e| panic!("{e}"))
}

/// A pose from (name, degrees) pairs; other joints 0.
pub fn pose(pairs: &[(&str, f32)]) -> [f32; 22] {
    let mut a = [0.0; 22];
    for (n, d) in pairs {
        a[human_joint_index(n).unwrap_or_else(|| panic!("{n}"))] = *d;
    }
    a
}

/// A fist (hand-model.md §6 "rock": Tf thumb, C fingers, arch 20).
pub fn fist() -> [f32; 22] {
    let mut pairs = vec![
        ("thumb_rotation", 50.0),
        ("thumb_abduction", 15.0),
        ("thumb_mcp", 40.0),
        ("thumb_ip", 35.0),
        ("palm_arch", 20.0),
    ];
    for f in ["index", "middle", "ring", "little"] {
        pairs.push((Box::leak(format!("{f}_mcp").into_boxed_str()), 85.0));
        pairs.push((Box::leak(format!("{f}_pip").into_boxed_str()), 100.0));
        pairs.push((Box::leak(format!("{f}_dip").into_boxed_str()), 65.0));
    }
    pose(&pairs)
}

/// Steps `n` cycles from cycle `k0`, same estimate each cycle; returns the next cycle index.
pub fn run<B: CanBus>(ctl: &mut Controller<B>, k0: u32, n: u32, est: Option<&HandEstimate>) -> u32 {
    let p = ctl.hand().period();
    for k in k0..k0 + n {
        ctl.step(p * k, est)
            .unwrap_or_else(|e| panic!("step {k}: {e}"));
    }
    k0 + n
}

/// Steps until running; returns the next cycle index.
pub fn enable<B: CanBus>(ctl: &mut Controller<B>) -> u32 {
    let p = ctl.hand().period();
    for k in 0..1000 {
        ctl.step(p * k, None)
            .unwrap_or_else(|e| panic!("enable step {k}: {e}"));
        if ctl.phase() == LoopPhase::Running {
            return k + 1;
        }
    }
    panic!("not enabled after 1000 cycles");
}

pub fn at(ctl_period: Duration, k: u32) -> Duration {
    ctl_period * k
}
