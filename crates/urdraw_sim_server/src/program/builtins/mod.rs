//! The URScript builtins a program's host answers, one file per group, and the [`Host`]
//! through which the interpreter calls them.
//!
//! A group answers a call with `Some(result)` when the name is one of its builtins, and
//! `None` when it is not: the next group is asked. They are asked in this order:
//!
//! 1. `motion` — moves, servo and speed streams, stops, `sleep`, `sync`, free drive, the TCP;
//!    first, so that a `servoj` or `sync` every tick takes no detour (the state and settings
//!    groups take the state lock before they know the name);
//! 2. `io` — text messages, the tool voltage, digital and analog outputs, RTDE registers;
//! 3. `state` — the arm's state and kinematics;
//! 4. `socket` — sockets to the client that sent the program;
//! 5. `settings` — force mode, F/T sensor, payload, gravity, RTDE watchdogs.
//!
//! A name none of them answers is not available. `args` reads the arguments for all of
//! them.

mod args;
mod io;
mod motion;
mod settings;
pub(super) mod socket;
mod state;

use std::collections::HashMap;

use urdraw_ur::script::{Host, Value};

use crate::program::runner::Runner;

/// The host the interpreter sees: its stops and ticks are the runner's own (the inherent
/// `Runner::should_stop` and `Runner::wait_tick`), its calls go to the groups in order.
impl Host for Runner {
    fn should_stop(&self) -> bool {
        Runner::should_stop(self)
    }

    fn wait_tick(&self) -> bool {
        Runner::wait_tick(self)
    }

    fn call(
        &mut self,
        name: &str,
        args: &[Value],
        kw: &HashMap<String, Value>,
    ) -> Result<Value, String> {
        // Motion comes first (a `servoj` or `sync` every tick takes no detour); the I/O,
        // state, socket and settings builtins after it.
        self.call_motion(name, args, kw)
            .or_else(|| self.call_io(name, args, kw))
            // Refused before the settings group sets anything.
            .or_else(|| {
                (self.secondary && name == "force_mode")
                    .then(|| Err("a secondary program cannot enter force mode".into()))
            })
            .or_else(|| self.call_state(name, args, kw))
            .or_else(|| self.call_socket(name, args, kw))
            .or_else(|| self.call_settings(name, args, kw))
            .unwrap_or_else(|| Err(format!("`{name}` is not available")))
    }
}
