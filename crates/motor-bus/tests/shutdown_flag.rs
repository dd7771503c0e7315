//! The shutdown flag, set from another thread while the controller runs (as an application's
//! Ctrl-C handler would), disables the motors at the next step. The library installs no
//! signal handler: the application decides what sets the flag.

mod common;

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use common::{enable, fist, hand, run};
use motor_bus::protocol::mit;
use motor_bus::{ControlError, Controller, HandEstimate, LoopPhase, SimBus};

#[test]
fn a_flag_set_from_another_thread_disables_the_motors() {
    let h = hand("mit-22.toml");
    let mut ctl = Controller::new(h.clone(), SimBus::for_hand(&h, 0.0));
    let flag = Arc::new(AtomicBool::new(false));
    ctl.watch_shutdown(flag.clone());
    let est = HandEstimate::tracked(fist());
    let k = enable(&mut ctl);
    let mut k = run(&mut ctl, k, 5, Some(&est));

    // The setter waits until the loop is running, then sets the flag (no signal involved).
    let (go, wait) = mpsc::channel::<()>();
    let setter = {
        let flag = flag.clone();
        std::thread::spawn(move || {
            wait.recv().unwrap();
            std::thread::sleep(Duration::from_millis(20));
            flag.store(true, Ordering::SeqCst);
        })
    };
    go.send(()).unwrap();

    // Keep stepping until a step sees the flag.
    let deadline = Instant::now() + Duration::from_secs(10);
    let (result, n) = loop {
        let n = ctl.bus().sent.len();
        let r = ctl.step(h.period() * k, Some(&est));
        k += 1;
        if r.is_err() {
            break (r, n);
        }
        assert!(
            Instant::now() < deadline,
            "the flag set by the other thread was not seen in 10 s"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    setter.join().unwrap();
    assert!(flag.load(Ordering::SeqCst));
    assert!(
        matches!(result, Err(ControlError::Interrupted)),
        "{result:?}"
    );
    let exits: Vec<u32> = ctl.bus().sent[n..]
        .iter()
        .filter(|(_, f)| mit::special(f.data()) == Some(mit::Special::ExitMotorMode))
        .map(|(_, f)| f.id())
        .collect();
    assert_eq!(exits.len(), 22, "{exits:?}");
    assert_eq!(
        exits.iter().copied().collect::<BTreeSet<_>>(),
        (1..=22).collect::<BTreeSet<_>>()
    );
    assert_eq!(ctl.phase(), LoopPhase::Disabled);
}
