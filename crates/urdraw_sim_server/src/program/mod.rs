//! URScript programs on the virtual controller: the primary/secondary (30001/30002) and
//! realtime (30003) connections that receive them and stream state, and the runner that
//! executes them in real time against the controller state — joint speed limits and the
//! safety checks of SPEC §5 on every control tick, a violation being a protective stop.
//!
//! # Layout
//!
//! Each of these modules imports only the ones after it:
//!
//! - `serve`: the primary, secondary and realtime connections: the packages they stream
//!   (version, robot state at 10 Hz, broadcast messages; the realtime package every control
//!   period) and the scripts they receive, split into programs (at most [`MAX_SCRIPT`] bytes
//!   pending).
//! - `builtins`: the URScript builtins, one file per group, and the interpreter's `Host`
//!   that dispatches a call to them. A group answers `None` for a name that is not its own,
//!   and the next is asked, in this order: motion (moves, servo and speed streams, stops,
//!   `sleep`, `sync`), I/O (messages, tool voltage, digital and analog outputs, registers),
//!   the arm's state and kinematics, sockets (at most [`MAX_SOCKETS`] open, each to the
//!   client that sent the program, opened within [`SOCKET_CONNECT_TIMEOUT`]), settings
//!   (payload, gravity, force mode, F/T sensor, RTDE watchdogs).
//! - `runner`: what runs a received script: the primary interface's commands, a `def`
//!   program replacing the running one (a `sec` program beside it), the host of each of its
//!   threads — its control ticks, the arm's step each tick checked against the joint limits,
//!   the hardware's speed and acceleration and the safety cell — and the protective and
//!   emergency stops; the primary interface's message log.

mod builtins;
mod runner;
mod serve;

pub use builtins::socket::{MAX_SOCKETS, SOCKET_CONNECT_TIMEOUT};
pub(crate) use runner::{announce_protective_stop, emergency_stop, release_emergency_stop, submit};
pub use serve::MAX_SCRIPT;
pub(crate) use serve::{serve_primary, serve_realtime};
