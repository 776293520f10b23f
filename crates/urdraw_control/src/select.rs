//! IK, then the nearest safe solution (SPEC §3, steps 1–3): every solution of the pen pose,
//! each joint's 2π representation nearest the current joints within the limits, singular
//! (`|det J_b|` below the threshold) and unsafe solutions dropped, the nearest of the rest in
//! joint space. The IK controller, taught poses and the approach to a start configuration all
//! choose joints this way.

use urdraw_kin::ik::{self, Branch};
use urdraw_kin::jacobian::det_body_jacobian;
use urdraw_kin::{Base, JointVector, Pose, Tcp};

use crate::controller::{ControlError, StepContext};
use crate::safety::Violation;

/// The solution for `goal` (the pen pose in `base`) nearest `near` (rad) that is inside the
/// joint limits, not singular (`|det J_b| ≥ det_threshold`) and breaks no safety limit, with
/// its branch. The error says why there is none: the pose is out of reach, no solution lies
/// within the joint limits, every one is singular, or every regular one is unsafe (naming the
/// nearest one's first violation).
pub fn nearest_safe(
    ctx: &StepContext<'_>,
    goal: &Pose<Base, Tcp>,
    near: &JointVector,
    det_threshold: f64,
) -> Result<(JointVector, Branch), ControlError> {
    let solutions = ik::ik_tcp(ctx.model, ctx.tool0_from_tcp, goal, near);
    if solutions.is_empty() {
        return Err(ControlError::Unreachable);
    }
    let limits = &ctx.safety.config().limits;
    let mut max_abs_det = 0.0_f64;
    let mut any_regular = false;
    let mut nearest_unsafe: Option<(f64, Violation)> = None;
    let mut any_in_limits = false;
    let selected = ik::select_nearest(&solutions, near, limits, |candidate| {
        any_in_limits = true;
        let abs_det = det_body_jacobian(ctx.model, candidate).abs();
        max_abs_det = max_abs_det.max(abs_det);
        if abs_det < det_threshold {
            return false;
        }
        any_regular = true;
        let violations = ctx
            .safety
            .check_configuration(ctx.model, ctx.tool0_from_tcp, candidate);
        match violations.into_iter().next() {
            None => true,
            Some(v) => {
                let d = (candidate - near).norm();
                if nearest_unsafe.as_ref().is_none_or(|(best, _)| d < *best) {
                    nearest_unsafe = Some((d, v));
                }
                false
            }
        }
    });
    match selected {
        Some(found) => Ok(found),
        None if !any_in_limits => Err(ControlError::OutsideJointLimits),
        None if !any_regular => Err(ControlError::AllSingular {
            count: solutions.len(),
            max_abs_det,
            threshold: det_threshold,
        }),
        None => Err(match nearest_unsafe {
            Some((_, first)) => ControlError::AllUnsafe {
                count: solutions.len(),
                first,
            },
            None => ControlError::Unreachable,
        }),
    }
}

/// The joints for a taught pose: [`nearest_safe`], or, when every solution within the joint
/// limits is singular or unsafe, the nearest of those anyway, so that the preflight can name
/// what is wrong with it. Errors only when the pose is out of reach or no solution lies
/// within the joint limits.
pub fn taught_joints(
    ctx: &StepContext<'_>,
    goal: &Pose<Base, Tcp>,
    near: &JointVector,
    det_threshold: f64,
) -> Result<JointVector, ControlError> {
    match nearest_safe(ctx, goal, near, det_threshold) {
        Ok((q, _)) => Ok(q),
        Err(ControlError::AllSingular { .. } | ControlError::AllUnsafe { .. }) => {
            let solutions = ik::ik_tcp(ctx.model, ctx.tool0_from_tcp, goal, near);
            ik::select_nearest(&solutions, near, &ctx.safety.config().limits, |_| true)
                .map(|(q, _)| q)
                .ok_or(ControlError::OutsideJointLimits)
        }
        Err(e) => Err(e),
    }
}
