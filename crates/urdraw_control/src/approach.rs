//! Bringing the robot to a start configuration without dragging the pen over the board: lift
//! [`LIFT_M`] along the board's normal, travel above the start, lower onto it — three joint
//! moves, each through [`crate::controller::nearest_safe`] and the safety gate. A robot that stands
//! at the start already does not move.

use urdraw_kin::{JointVector, fk};
use urdraw_robot::{Board, RobotBackend};

use crate::controller::{ControlError, StepContext};
use crate::options::{DriveOptions, move_duration_secs};
use crate::plan::lifted;
use crate::run::BackendError;
use crate::safety::{Violation, join_violations};

/// How far the pen is lifted off the board before it travels to a start (and on `--resume`),
/// m.
pub const LIFT_M: f64 = 0.02;

/// Why the robot cannot be brought to the start configuration.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ApproachError {
    /// No safe IK solution [`LIFT_M`] above the pen (where it stands, or at the start).
    #[error("no safe configuration 20 mm above the pen")]
    NoSafeConfigurationAbove(#[source] ControlError),
    /// A move of the approach breaks a safety limit along its path; nothing was sent.
    #[error("the move to the start configuration is unsafe: {}", join_violations(.0))]
    Unsafe(Vec<Violation>),
    /// The robot refused or failed a move.
    #[error("moving to the start configuration: {0}")]
    Robot(BackendError),
    /// The joints could not be read.
    #[error("{0}")]
    ReadJoints(BackendError),
    /// Asked to stop ([`crate::run::EventSink::cancelled`]); the robot was stopped.
    #[error("stopped by user on the way to the start configuration")]
    Stopped,
}

/// The joint moves `(target, duration s)` from `q_now` to `q_start` (rad): lift, travel above,
/// lower, each checked by the safety gate at its duration under the speed limits. None when
/// the robot is already there (within 1e-6 rad). [`to_start`] sends each as a rest-to-rest
/// move under the acceleration limits too.
pub fn moves(
    ctx: &StepContext<'_>,
    options: &DriveOptions,
    board: &Board,
    q_now: &JointVector,
    q_start: &JointVector,
) -> Result<Vec<(JointVector, f64)>, ApproachError> {
    if (q_now - q_start).amax() < 1e-6 {
        return Ok(Vec::new());
    }
    let above = |q: &JointVector| -> Result<JointVector, ApproachError> {
        let pen = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q);
        let up = lifted(board, &pen, LIFT_M);
        // Safety only, not regularity: lifting along the board's normal keeps θ1 and θ5, so
        // an arm parked at the wrist singularity (θ5 = 0) has only singular solutions above.
        crate::controller::nearest_safe(ctx, &up, q, 0.0)
            .map(|(q, _)| q)
            .map_err(ApproachError::NoSafeConfigurationAbove)
    };
    let path = [above(q_now)?, above(q_start)?, *q_start];
    let mut from = *q_now;
    let mut out = Vec::with_capacity(path.len());
    for to in path {
        let duration = move_duration_secs(ctx, options, &from, &to);
        ctx.safety
            .check_move(ctx.model, ctx.tool0_from_tcp, &from, &to, duration)
            .map_err(|(_, v)| ApproachError::Unsafe(v))?;
        out.push((to, duration));
        from = to;
    }
    Ok(out)
}

/// Brings `backend` to `q_start` by [`moves`]. The states recorded on the way are dropped:
/// the run that follows starts its log at the start configuration. `cancelled` is asked
/// before every command: when it says so, the robot is stopped and the approach ends with
/// [`ApproachError::Stopped`].
pub fn to_start<B: RobotBackend>(
    backend: &mut B,
    ctx: &StepContext<'_>,
    options: &DriveOptions,
    board: &Board,
    q_start: &JointVector,
    cancelled: &dyn Fn() -> bool,
) -> Result<(), ApproachError> {
    let q_now = backend
        .read_joints()
        .map_err(|e| ApproachError::ReadJoints(BackendError::new(e)))?;
    let path = moves(ctx, options, board, &q_now, q_start)?;
    if path.is_empty() {
        return Ok(());
    }
    let limits = options.limits;
    let mut from = q_now;
    for (to, _) in &path {
        for q in crate::joint_move::joint_move(ctx, &from, to, &limits, options.tick_secs) {
            if cancelled() {
                backend
                    .stop()
                    .map_err(|e| ApproachError::Robot(BackendError::new(e)))?;
                return Err(ApproachError::Stopped);
            }
            backend
                .move_joints(&q, options.tick_secs)
                .map_err(|e| ApproachError::Robot(BackendError::new(e)))?;
        }
        from = *to;
    }
    // At rest at the start (a network robot's servo filter arrives after the stream
    // ends), and its states in, before they are dropped.
    backend
        .settle()
        .map_err(|e| ApproachError::Robot(BackendError::new(e)))?;
    std::thread::sleep(std::time::Duration::from_millis(20));
    let _ = backend.drain_states();
    Ok(())
}
