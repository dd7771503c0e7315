//! Drives the simulated hand from a synthetic sequence of angles and writes a candump log.
//!
//! ```sh
//! cargo run -p motor-bus --example simulate -- --log /tmp/copycat-session.log
//! cargo run -p motor-bus --example simulate -- --hand fixtures/robot-hands/canopen-6.toml --log /tmp/co.log
//! python3 crates/motor-bus/scripts/decode_log.py fixtures/copycat.dbc /tmp/copycat-session.log
//! ```
//!
//! The sequence visits open → fist → pointing → OK → open (hand-model.md §6), loses the hand
//! for `--lost-ms` in the middle (to show the policy), and prints, per half second, the phase,
//! the retargeting mode and the largest error between the simulated joints and their targets.
//! Time is simulated (the run takes a fraction of its length), so the log is reproducible.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use motor_bus::candump::{CandumpWriter, LoggingBus, Timestamp};
use motor_bus::{Controller, HandEstimate, RobotHand, SimBus, human_joint_index};

#[derive(Parser)]
struct Args {
    /// Robot-hand description.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/robot-hands/mit-22.toml"))]
    hand: PathBuf,
    /// candump -L log to write.
    #[arg(long, default_value = "copycat-session.log")]
    log: PathBuf,
    /// Length of the session, seconds.
    #[arg(long, default_value_t = 6.0)]
    seconds: f32,
    /// Duration of the simulated tracking loss, ms (starting at 40 % of the session).
    #[arg(long, default_value_t = 600)]
    lost_ms: u64,
    /// Log timestamps start here (Unix seconds); default: now.
    #[arg(long)]
    epoch: Option<u64>,
}

fn set(a: &mut [f32; 22], pairs: &[(&str, f32)]) {
    for (n, d) in pairs {
        if let Some(i) = human_joint_index(n) {
            a[i] = *d;
        }
    }
}

fn key_poses() -> Vec<(&'static str, [f32; 22])> {
    let mut open = [0.0; 22];
    set(
        &mut open,
        &[
            ("thumb_rotation", 10.0),
            ("thumb_abduction", 50.0),
            ("middle_index_abduction", 15.0),
            ("ring_middle_abduction", 12.0),
            ("little_ring_abduction", 25.0),
        ],
    );
    let mut fist = [0.0; 22];
    set(
        &mut fist,
        &[
            ("thumb_rotation", 50.0),
            ("thumb_abduction", 15.0),
            ("thumb_mcp", 40.0),
            ("thumb_ip", 35.0),
            ("palm_arch", 20.0),
        ],
    );
    for f in ["index", "middle", "ring", "little"] {
        set(
            &mut fist,
            &[
                (&format!("{f}_mcp"), 85.0),
                (&format!("{f}_pip"), 100.0),
                (&format!("{f}_dip"), 65.0),
            ],
        );
    }
    let mut point = fist;
    set(
        &mut point,
        &[
            ("index_mcp", 0.0),
            ("index_pip", 0.0),
            ("index_dip", 0.0),
            ("palm_arch", 15.0),
        ],
    );
    let mut ok = [0.0; 22];
    set(
        &mut ok,
        &[
            ("thumb_rotation", 60.0),
            ("thumb_abduction", 30.0),
            ("thumb_mcp", 20.0),
            ("thumb_ip", 20.0),
            ("index_mcp", 45.0),
            ("index_pip", 60.0),
            ("index_dip", 40.0),
            ("middle_mcp", 5.0),
            ("middle_pip", 5.0),
            ("middle_dip", 3.0),
            ("middle_index_abduction", 15.0),
            ("ring_middle_abduction", 8.0),
            ("little_ring_abduction", 12.0),
            ("palm_arch", 5.0),
        ],
    );
    vec![
        ("open", open),
        ("fist", fist),
        ("pointing", point),
        ("OK", ok),
        ("open", open),
    ]
}

/// Smooth (cosine) interpolation through the key poses over `len` seconds.
fn sequence(t: f32, len: f32, keys: &[(&str, [f32; 22])]) -> [f32; 22] {
    let segs = (keys.len() - 1) as f32;
    let x = (t / len).clamp(0.0, 1.0) * segs;
    let i = (x.floor() as usize).min(keys.len() - 2);
    let u = 0.5 - 0.5 * (std::f32::consts::PI * (x - i as f32).clamp(0.0, 1.0)).cos();
    let mut a = [0.0; 22];
    for (k, v) in a.iter_mut().enumerate() {
        *v = keys[i].1[k] + u * (keys[i + 1].1[k] - keys[i].1[k]);
    }
    a
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    let args = Args::parse();
    let hand = RobotHand::load(&args.hand)?;
    let epoch = Timestamp {
        secs: args.epoch.unwrap_or_else(|| Timestamp::now().secs),
        micros: 0,
    };
    let mut sim = SimBus::for_hand(&hand, 4.0);
    sim.record = false;
    let log = CandumpWriter::create(&args.log, &hand.bus.interface, epoch)
        .with_context(|| format!("creating {}", args.log.display()))?;
    let mut ctl = Controller::new(hand.clone(), LoggingBus::new(sim, log)).guard();
    let keys = key_poses();
    let period = hand.period();
    let cycles = (args.seconds / period.as_secs_f32()).ceil() as u32;
    let lost_from = Duration::from_secs_f32(0.4 * args.seconds);
    let lost_to = lost_from + Duration::from_millis(args.lost_ms);
    println!(
        "{}: {} joints at {} Hz for {} s; hand lost from {:.2} s to {:.2} s",
        hand.name,
        hand.joints.len(),
        hand.control.rate_hz,
        args.seconds,
        lost_from.as_secs_f32(),
        lost_to.as_secs_f32()
    );
    let mut worst = 0.0f32;
    for k in 0..cycles {
        let now = period * k;
        let t = now.as_secs_f32();
        let est = if now >= lost_from && now < lost_to {
            HandEstimate::lost()
        } else {
            HandEstimate::tracked(sequence(t, args.seconds, &keys))
        };
        let r = ctl.step(now, Some(&est))?;
        let sim = ctl.bus().inner();
        for (i, (j, tgt)) in hand.joints.iter().zip(ctl.targets()).enumerate() {
            worst = worst.max((j.joint_deg(sim.nodes()[i].position()) - tgt.position_deg).abs());
        }
        if k % (hand.control.rate_hz as u32 / 2) == 0 {
            println!(
                "t = {t:5.2} s  {:?}  {:?}  max |joint − target| over the last 0.5 s = {worst:.2}°",
                r.phase, r.mode
            );
            worst = 0.0;
        }
    }
    let end = period * cycles;
    ctl.shutdown(end)?;
    let stats = ctl.stats();
    let ctl = ctl.into_inner();
    ctl.into_bus().finish()?;
    println!(
        "sent {} frames, received {}, bus errors {}; log: {}",
        stats.sent,
        stats.received,
        stats.no_buffer_space + stats.io_errors + stats.error_frames,
        args.log.display()
    );
    Ok(())
}
