//! What the app adds between the estimator and the robot: the process-wide Ctrl-C handler
//! (the application's decision, not a library's).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use anyhow::Result;

/// Set once a loop watches the Ctrl-C flag (it then stops on its own, motors disabled).
static WATCHED: AtomicBool = AtomicBool::new(false);

/// Exit status after an interrupt (128 + SIGINT), as shells report it.
const INTERRUPTED_EXIT: i32 = 130;

/// Installs (once per process) the Ctrl-C / SIGTERM handler: it sets the flag
/// [`ctrl_c_flag`] returns when a loop watches it; otherwise (building a database, an
/// evaluation) it removes the temporary files being written and exits at once.
pub fn install_interrupt_handler() -> Result<()> {
    flag().map(drop)
}

fn flag() -> Result<Arc<AtomicBool>> {
    static FLAG: OnceLock<Result<Arc<AtomicBool>, String>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        ctrlc::set_handler(move || {
            if WATCHED.load(Ordering::SeqCst) {
                f.store(true, Ordering::SeqCst);
            } else {
                copycat_base::remove_temporaries();
                std::process::exit(INTERRUPTED_EXIT);
            }
        })
        .map(|()| flag)
        .map_err(|e| format!("cannot install the Ctrl-C handler: {e}"))
    })
    .clone()
    .map_err(anyhow::Error::msg)
}

/// The flag the Ctrl-C / SIGTERM handler sets, for `Controller::watch_shutdown`: the
/// controller's next step then disables the motors. From this call on, Ctrl-C no longer
/// ends the process at once.
pub fn ctrl_c_flag() -> Result<Arc<AtomicBool>> {
    let flag = flag()?;
    WATCHED.store(true, Ordering::SeqCst);
    Ok(flag)
}
