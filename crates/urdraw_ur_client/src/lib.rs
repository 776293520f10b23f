//! urdraw's client for Universal Robots controllers (a real one, URSim, or
//! `urdraw sim-server`), on the codecs of `urdraw_ur`.
//!
//! # Overview
//!
//! - [`client`]: a small blocking RTDE client with the strict checks of UR's official client.
//! - [`backend`]: [`backend::UrBackend`], the `ur://HOST` implementation of
//!   `urdraw_robot::RobotBackend`: RTDE state, motion through registers and a small uploaded
//!   program, dashboard power-on, free-drive, and the controller's D-H table
//!   ([`backend::ControllerInfo`]) compared with the model's ([`backend::compare_dh`]).
//!
//! # Example
//!
//! ```no_run
//! use urdraw_robot::RobotBackend;
//! use urdraw_ur_client::backend::UrBackend;
//!
//! // A controller at 192.168.1.10 that is already powered on (RUNNING).
//! let mut robot = UrBackend::connect("192.168.1.10".parse()?, false)?;
//! let q = robot.read_joints()?;
//! println!("the arm is at {q:?} rad");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Optional cargo features
//!
//! None.
//!
//! ## Limitations
//!
//! - CB3 controllers older than 3.9 have no RTDE registers 24–47, which the motion program
//!   uses.

pub mod backend;
pub mod client;
