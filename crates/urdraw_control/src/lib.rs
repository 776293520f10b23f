//! Safety limits, the three control methods, motion under the working limits, the run, and
//! the drawing tasks.
//!
//! # Layers
//!
//! Each module imports only the ones above it in this list (a test checks):
//!
//! - [`safety`]: the workspace box in `table`, joint spheres, pen tip, joint position and
//!   speed limits; checks accumulate [`safety::Violation`]s naming body, face and distance;
//!   moves are checked along their path.
//! - [`controller`]: IK, resolved-rate (RR) and Jacobian-transpose (JT) as pure step
//!   functions, and IK's "nearest safe solution" ([`controller::nearest_safe`]), which taught
//!   poses and the approach to a start use too.
//! - [`plan`]: waypoints on and above a board, the straight-line targets between them (lift
//!   first, lower last), plans for strokes on a board and for a curve sampled in 3-D.
//! - [`joint_move`](mod@joint_move): the working limits ([`MotionLimits`], the one type every layer, the CLI
//!   and the live view take), the rest-to-rest [`Trapezoid`] and the tick-by-tick joint move.
//! - [`options`]: what a run is asked to do ([`DriveOptions`], [`PathOptions`]).
//! - [`preflight`](mod@preflight): a whole plan checked before anything moves; its typed errors
//!   ([`PreflightError`], [`PreflightReason`]) and the size budget.
//! - [`trajectory`]: the plan as one path per move (pen down: a stroke; pen up: lift, travel
//!   and lower as one move), corners blended, time-parametrised rest to rest under the
//!   joint and pen speed and acceleration limits (a TOPP-RA-style parametrisation).
//! - [`run`](mod@run): what every run shares — [`Event`]s and the [`EventSink`], the
//!   [`RunReport`], [`RunError`], and the engine that sends commands and measures states.
//! - `regulation` (private) and [`tracking`]: the two ways a run moves — to straight-line
//!   or point-to-point targets, each reached by the method's steps; or following the
//!   trajectory at every control tick (IK exact on one branch; RR the reference's
//!   displacement fed forward plus the error term; JT transpose steps within a micrometre).
//! - [`approach`]: lift, travel above, lower — to a start configuration off the board.
//! - [`resume`]: the plan that finishes an interrupted run.
//! - [`session`]: [`run()`], the one place that chooses tracked or regulated, and
//!   [`Session`]: one plan run by several methods in turn from the same start — the preflight
//!   for each way they move, the approach, the run, the ink.
//! - [`task_t`]: the letter T.
//! - [`drawing`]: a drawing's strokes (`urdraw_path`) placed on its board, ordered from where
//!   the pen starts, and planned — what `draw image|svg|text`, `paths` and the Python
//!   package share.
//!
//! The types a user touches are re-exported here.
//!
//! # Example
//!
//! ```
//! use urdraw_control::{DriveOptions, NullSink, RunStatus, controller::{Method, StepContext}};
//! use urdraw_control::{preflight, safety, task_t};
//! use urdraw_kin::{DhModel, fk, model::tool0_from_pen};
//! use urdraw_robot::sim::{SimConfig, SimRobot};
//!
//! let model = DhModel::ur5();
//! let pen = tool0_from_pen();
//! let q0 = task_t::default_start_joints();
//! let start = fk::base_from_tcp(&model, &pen, &q0);
//! let end = fk::base_from_tcp(&model, &pen, &task_t::default_end_joints());
//! let plan = task_t::plan_t(&start, &end, 0.02)?;
//! let safety = safety::Safety::new(safety::SafetyConfig::default_for(&model));
//! let ctx = StepContext { model: &model, tool0_from_tcp: &pen, safety: &safety };
//! let options = DriveOptions::new(Method::Rr);
//! preflight::preflight(&ctx, &plan, &options, &q0)?;
//! let config = SimConfig { board: Some(plan.board), ..SimConfig::default() };
//! let mut robot = SimRobot::new(model.clone(), pen, q0, config)?;
//! let report = urdraw_control::run(&mut robot, &ctx, &plan, &options, &mut NullSink);
//! assert_eq!(report.status, RunStatus::Ok);
//! // Tracked under 1.0 rad/s, 1.4 rad/s², 0.25 m/s and 1.2 m/s², measured from the states.
//! assert!(report.max_stroke_deviation_m < 1e-4);
//! assert!(report.motion.max_joint_accel_rad_per_s2 <= 1.4);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Optional cargo features
//!
//! None.
//!
//! ## Limitations
//!
//! - No jerk limit: accelerations step at the parametrisation's grid points (every ~1 mm
//!   pen down), as TOPP-RA's do.
//! - The pen's orientation is slerped along each piece of a path; where its rate changes
//!   between pieces the joint speeds would jump, so a tracked path's orientation is held
//!   constant pen down (it always is in drawings).

pub mod approach;
pub mod calibrate;
pub mod controller;
pub mod drawing;
pub mod joint_move;
pub mod options;
pub mod plan;
pub mod preflight;
mod regulation;
pub mod resume;
pub mod run;
pub mod safety;
pub mod session;
pub mod task_t;
pub mod tracking;
pub mod trajectory;

pub use controller::{ControllerOptions, Method, StepContext};
pub use joint_move::{MotionLimits, Trapezoid, joint_move};
pub use options::{DriveOptions, ForceControl, PathOptions};
pub use plan::{Interpolation, PenSpan, Plan, Waypoint};
pub use preflight::{PreflightError, PreflightReason, PreflightReport, preflight};
pub use run::{
    BackendError, ContactMeasures, Event, EventSink, MotionMeasures, NullSink, RunError,
    RunFailure, RunReport, RunStatus, WaypointReport,
};
pub use safety::{Safety, SafetyConfig, Violation};
pub use session::{MethodRun, Prepared, Session, run};
pub use trajectory::{Trajectory, TrajectoryError};
