//! SIGINT and SIGTERM for long runs (`rrfit study`): the first sets a flag that the run checks
//! between units of fits (it then writes what it has and exits with [`EXIT_CODE`]); a second
//! ends the process at once with the same code (every file is written atomically, so none is
//! left half written).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The exit code of a run stopped by a signal (128 + SIGINT, the shells' convention).
pub const EXIT_CODE: u8 = 130;

/// Installs the handlers; the flag they set.
#[cfg(unix)]
pub fn install() -> anyhow::Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    use signal_hook::flag;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // Registered first, so that it sees the flag before this signal sets it.
        flag::register_conditional_shutdown(sig, i32::from(EXIT_CODE), stop.clone())?;
        flag::register(sig, stop.clone())?;
    }
    Ok(stop)
}

#[cfg(not(unix))]
pub fn install() -> anyhow::Result<Arc<AtomicBool>> {
    Ok(Arc::new(AtomicBool::new(false)))
}
