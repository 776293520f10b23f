//! Universal Robots' wire protocols as codecs: bytes in, values out, and back. Nothing here
//! opens a socket or knows a kinematic model; the `ur://HOST` client (`urdraw_ur_client`) and
//! the virtual controller (`urdraw_sim_server`) are built on it.
//!
//! # Overview
//!
//! - [`rtde`]: RTDE v2 (port 30004) for both sides — framing, packages, UR's data types, and
//!   UR's type for every variable name (`NOT_FOUND` otherwise).
//! - [`primary`]: the primary/secondary packages (VERSION, ROBOT_STATE with robot mode,
//!   joint, cartesian and kinematics data, KEY, text, runtime exceptions) and the 1,116-byte
//!   realtime package, encoded and decoded.
//! - [`script`]: a sandboxed URScript subset, parsed before it runs, interpreted against a
//!   [`script::Host`] that owns every effect; and UR's documented ranges for `servoj`'s
//!   filter ([`script::SERVOJ_LOOKAHEAD_RANGE_SECS`], [`script::SERVOJ_GAIN_RANGE`]).
//!
//! Decoders return errors, never panic, on any input (the tests feed them seeded random and
//! mutated bytes).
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
//! - RTDE protocol version 1 is refused (every current client speaks 2).
//! - The variable table covers ur_rtde's recipes, registers and I/O, not every name URCL
//!   knows; the others are `NOT_FOUND`.

pub mod primary;
pub mod rtde;
pub mod script;
