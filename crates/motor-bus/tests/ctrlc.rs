//! A real SIGINT (Ctrl-C) disables the motors at the next step. Its own test binary: the
//! handler is process-wide.

mod common;

use std::time::Duration;

use common::{enable, fist, hand, run};
use motor_bus::protocol::mit;
use motor_bus::{ControlError, Controller, HandEstimate, SimBus, install_ctrlc};

#[test]
fn ctrl_c_disables_the_motors() {
    let h = hand("mit-22.toml");
    let mut ctl = Controller::new(h.clone(), SimBus::for_hand(&h, 0.0));
    let flag = install_ctrlc().unwrap();
    // A second call returns the same flag rather than failing.
    let again = install_ctrlc().unwrap();
    ctl.watch_shutdown(flag.clone());
    let k = enable(&mut ctl);
    let k = run(&mut ctl, k, 5, Some(&HandEstimate::tracked(fist())));
    let status = std::process::Command::new("kill")
        .args(["-INT", &std::process::id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let t0 = std::time::Instant::now();
    while !flag.load(std::sync::atomic::Ordering::SeqCst) && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(again.load(std::sync::atomic::Ordering::SeqCst));
    let n = ctl.bus().sent.len();
    assert!(matches!(
        ctl.step(h.period() * k, None),
        Err(ControlError::Interrupted)
    ));
    let exits = ctl.bus().sent[n..]
        .iter()
        .filter(|(_, f)| mit::special(f.data()) == Some(mit::Special::ExitMotorMode))
        .count();
    assert_eq!(exits, 22);
}
