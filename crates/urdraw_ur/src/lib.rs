//! Universal Robots' wire protocols, and a virtual controller that speaks them over urdraw's
//! kinematic model.
//!
//! # Overview
//!
//! - [`rtde`]: RTDE v2 (port 30004) as a codec for both sides — framing, packages, UR's data
//!   types, and UR's type for every variable name (`NOT_FOUND` otherwise). No network code.
//! - [`controller`]: the controller state a client sees (joints, modes, registers, I/O) and the
//!   dashboard's line protocol (port 29999) over it, with its state changes.
//! - [`backend`]: the `ur://HOST` robot backend (RTDE state, motion through registers and a
//!   small uploaded program, dashboard power-on, D-H read from the controller).
//! - [`client`]: a small blocking RTDE client with the official client's strict checks.
//! - [`clock`]: the virtual controller's control loop, which owns controller time: each tick
//!   the running program takes its step, then the tick's state is published to RTDE.
//! - [`primary`]: the primary/secondary packages (VERSION, ROBOT_STATE with robot mode,
//!   joint, cartesian and kinematics data, KEY, runtime exceptions) and the 1,116-byte
//!   realtime package, encoded and decoded.
//! - [`script`]: a sandboxed URScript subset, parsed before it runs.
//! - [`server`]: `SimServer`, the dashboard and RTDE on `std::net` threads: several clients at
//!   once, inputs accepted before `S`, streaming at the requested rate without ever blocking,
//!   bad packages closing only their own connection.
//!
//! # Example
//!
//! ```
//! use urdraw_ur::rtde::{self, Package};
//!
//! let bytes = Package::RequestProtocolVersion(2).encode();
//! assert_eq!(bytes, [0x00, 0x05, b'V', 0x00, 0x02]);
//! assert_eq!(rtde::decode(&bytes, true)?, Package::RequestProtocolVersion(2));
//! # Ok::<(), rtde::RtdeError>(())
//! ```
//!
//! ## Optional cargo features
//!
//! None.
//!
//! ## Limitations
//!
//! - Motion is kinematic: `movej` moves linearly in joint space at the requested speed (no
//!   acceleration ramps), `servoj` reaches its target in `t`, `movel` follows the line by IK.
//! - RTDE protocol version 1 is refused (every current client speaks 2).

pub mod backend;
pub mod client;
pub mod clock;
pub mod controller;
pub mod primary;
pub mod program;
pub mod rtde;
pub mod script;
pub mod server;
