//! SIGINT and SIGTERM, handled by urdraw itself while it drives a robot or serves.
//!
//! A long-running command (`draw` while it moves, `sim-server`, `report --serve`, `teach` on a
//! controller) installs its own handlers ([`handle`]), so that Ctrl-C, `kill -INT` and
//! `kill -TERM` stop the arm, close the clients and flush the files before it exits — also
//! when it was started as a shell's background job, which inherits SIGINT as *ignored*
//! (POSIX): a handler of its own replaces that disposition. The handler only sets a flag
//! (async-signal-safe); the command polls [`received`] where it can act on it, at least
//! every 50 ms.

use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

/// The signal received, 0 for none.
static RECEIVED: OnceLock<Arc<AtomicUsize>> = OnceLock::new();

/// Installs urdraw's handlers for SIGINT and SIGTERM (once; later calls do nothing). From
/// then on neither signal ends the process by itself: the command must poll [`received`].
pub fn handle() -> std::io::Result<()> {
    if RECEIVED.get().is_some() {
        return Ok(());
    }
    let flag = Arc::new(AtomicUsize::new(0));
    for signal in [SIGINT, SIGTERM] {
        // The number is stored as received: SIGINT 2, SIGTERM 15.
        signal_hook::flag::register_usize(signal, Arc::clone(&flag), signal as usize)?;
    }
    let _ = RECEIVED.set(flag);
    Ok(())
}

/// The signal received since [`handle`], if any: `"SIGINT"` or `"SIGTERM"`.
pub fn received() -> Option<&'static str> {
    match RECEIVED.get()?.load(Ordering::SeqCst) {
        0 => None,
        n if n == SIGTERM as usize => Some("SIGTERM"),
        _ => Some("SIGINT"),
    }
}

/// The exit status a shell gives a process ended by `signal` (128 + its number).
pub fn exit_status(signal: &str) -> u8 {
    if signal == "SIGTERM" { 143 } else { 130 }
}
