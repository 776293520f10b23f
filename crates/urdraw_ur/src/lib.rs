//! Universal Robots' wire protocols, and a virtual controller that speaks them over urdraw's
//! kinematic model.
//!
//! # Overview
//!
//! - [`rtde`]: RTDE v2 (port 30004) as a codec for both sides — framing, packages, UR's data
//!   types, and UR's type for every variable name (`NOT_FOUND` otherwise). No network code.
//! - [`controller`]: the controller state a client sees (joints, modes, registers, I/O) and the
//!   dashboard's line protocol (port 29999) over it, with its state changes.
//! - [`client`]: a small blocking RTDE client with the official client's strict checks.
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
//! - Not yet: the primary/secondary (30001/30002) and realtime (30003) interfaces, the URScript
//!   interpreter, motion, and protective stops from safety checks (issue 6 continues).
//! - RTDE protocol version 1 is refused (every current client speaks 2).

pub mod client;
pub mod controller;
pub mod rtde;
pub mod server;
