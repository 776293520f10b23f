//! A virtual Universal Robots controller over urdraw's kinematic model, speaking UR's own
//! protocols (the codecs of `urdraw_ur`), so that any UR client can connect to it as to a
//! robot: `urdraw draw --robot ur://…`, ur_rtde, urx.
//!
//! # Overview
//!
//! - [`controller`]: the controller state a client sees (joints, modes, registers, I/O) and
//!   the dashboard's line protocol (port 29999) over it, with its state changes;
//!   [`controller::jog`]: a pendant's jog on that state, the joint speeds it asks for and its
//!   tick.
//! - [`motion`]: how the arm moves between commands: `servoj`'s filter, the speed ramps of
//!   `speedj` and `stopj`, a jog's types and numbers. It needs no controller state.
//! - [`clock`]: the control loop, which owns controller time: each tick the running program
//!   takes its step (or a jog moves the arm), then the tick's state is published to RTDE.
//! - [`server`]: [`server::SimServer`], the dashboard, primary/secondary, realtime and RTDE on
//!   `std::net` threads: several clients at once, inputs accepted before `S`, streaming at
//!   the requested rate without ever blocking, bad packages closing only their own
//!   connection.
//! - [`program`]: URScript programs received on 30001–30003, executed in step with the
//!   control loop under the joint limits, the hardware's speed and acceleration and SPEC
//!   §5's safety cell (a violation is a protective stop), and the emergency stop. Its files:
//!   `program/serve.rs`, the connections that stream state and receive scripts;
//!   `program/runner.rs`, what runs a script — the primary interface's commands, a program
//!   replacing the running one, the host of each of its threads stepping the arm tick by
//!   tick, the protective and emergency stops; `program/builtins/`, the URScript builtins,
//!   one file per group (`motion`, `io`, `state`, `socket`, `settings`, asked in that order
//!   by `builtins/mod.rs`; a group answers `None` for a name that is not its own) and the
//!   arguments they share (`args`).
//! - [`trajectory`]: joint trajectories handed to the controller whole (ROS 2's
//!   `FollowJointTrajectory` goals, as the CLI's `--ros2` turns them): their interpolation, the
//!   check of every tick against the limits before anything moves, and [`trajectory::Following`],
//!   the handle that shows one followed; [`server::SimServer::follow_trajectory`] hands one
//!   over, and the program [`trajectory::PROGRAM`] follows it.
//!
//! No module imports one that imports it back: `motion` imports nothing of the crate,
//! `controller` only `motion`, `trajectory` only `controller` (and the helpers); within
//! `program`, the builtins import the runner, the connections the runner, and the runner
//! neither.
//!
//! It logs through the `log` facade (targets under `urdraw_sim_server::`, its module paths):
//! connections closed for bad packages, rejected scripts, protective and emergency stops. The `urdraw sim-server`
//! command prints these on stderr.
//!
//! # Example
//!
//! ```
//! use urdraw_kin::{DhModel, JointVector, model::tool0_from_pen};
//! use urdraw_sim_server::controller::ControllerState;
//! use urdraw_sim_server::server::{Ports, ServerConfig, SimServer};
//!
//! let q0 = JointVector::from([0.1, -1.2, 1.3, -1.6, -1.57, 0.2]);
//! let state = ControllerState::new(DhModel::ur5(), tool0_from_pen(), q0, [5, 11, 1, 0]);
//! // Ports of the operating system's choosing, on loopback.
//! let config = ServerConfig { ports: Ports::any(), ..ServerConfig::default() };
//! let server = SimServer::start(state, config)?;
//! assert_eq!(server.addresses.len(), 5);
//! server.shutdown();
//! # Ok::<(), std::io::Error>(())
//! ```
//!
//! ## Optional cargo features
//!
//! None.
//!
//! ## Limitations
//!
//! - Motion is kinematic with a hardware acceleration limit (the model's `[limits]
//!   accel_max`, 40 rad/s² by default): `movej`, `movel`, `speedj` and `stopj` ramp at their
//!   `a`, `servoj` follows its stream through a filter of its `lookahead_time` and `gain`
//!   (the model and its numbers: the `motion` module's documentation); a step beyond the
//!   hardware's acceleration is a protective stop. There is no dynamics, no payload, no
//!   "joint position deviates" check.
//! - The URScript subset covers what urdraw, urx and simple programs use (see
//!   `urdraw_ur::script`).

pub mod clock;
pub mod controller;
pub mod motion;
pub mod program;
pub mod server;
mod shared;
pub mod trajectory;
mod util;
