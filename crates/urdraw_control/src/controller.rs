//! The three control methods as pure step functions (SPEC §3, §4).
//!
//! A step looks at the current joints and the goal pose of the TCP and either says the goal
//! is reached ([`Step::Converged`]) or proposes the next joints ([`Step::Move`]). Everything
//! else — move durations, the safety gate, the iteration cap, logging — belongs to the one
//! run ([`crate::run`](mod@crate::run), regulation, [`crate::tracking`]).

use urdraw_kin::ik::{self, Branch};
use urdraw_kin::jacobian::{det_body_jacobian, fk_with_body_jacobian};
use urdraw_kin::se3::{error_twist, pose_errors};
use urdraw_kin::{Base, BodyJacobian, DhModel, JointVector, Lu6, Pose, Tcp, Tool0};

use crate::safety::{Safety, Violation};

/// Which control method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Analytic inverse kinematics, one joint move per target.
    Ik,
    /// Resolved-rate control: `dθ = J_b⁺ K ξ`.
    Rr,
    /// Jacobian-transpose control: `dθ = J_bᵀ K ξ`.
    Jt,
}

impl Method {
    /// `ik`, `rr`, `jt`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Ik => "ik",
            Method::Rr => "rr",
            Method::Jt => "jt",
        }
    }
}

/// What to do near a singularity (RR).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SingularityPolicy {
    /// Damped least squares: `J⁺ → Jᵀ(J Jᵀ + λ²I)⁻¹` with λ growing as `|det J_b|` falls
    /// below the threshold (the default).
    Damped,
    /// Abort with an error, as the original project did.
    Abort,
}

/// The pose error of SPEC §4 at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PoseError {
    /// `d_SO3 = ‖R − R_d‖_F` (dimensionless).
    pub d_so3: f64,
    /// `d_R3 = ‖r − r_d‖`, m.
    pub d_r3_m: f64,
    /// Linear part of the error twist `‖v‖`, m.
    pub v_m: f64,
    /// Angular part of the error twist `‖w‖`, rad.
    pub w_rad: f64,
}

/// The result of one controller step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    /// The goal is reached within tolerance; no move.
    Converged {
        /// The error at the current joints.
        err: PoseError,
    },
    /// Move to `q_next`.
    Move {
        /// The next joints, rad.
        q_next: JointVector,
        /// The error at the current joints (before the move).
        err: PoseError,
        /// `|det J_b|` at the current joints.
        abs_det_jb: f64,
        /// The damping factor λ used, 0 when undamped (RR only).
        damping: f64,
    },
}

/// Why a step could not propose a move.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ControlError {
    /// IK found no solution at all: the pose is out of reach.
    #[error("unreachable: no inverse-kinematics solution")]
    Unreachable,
    /// Every IK solution is singular.
    #[error(
        "all {count} IK solutions are singular (largest |det J_b| = {max_abs_det:.3e}, threshold {threshold:.1e})"
    )]
    AllSingular {
        /// How many solutions there were.
        count: usize,
        /// The largest `|det J_b|` among them.
        max_abs_det: f64,
        /// The threshold.
        threshold: f64,
    },
    /// Every non-singular IK solution breaks a safety limit.
    #[error("all {count} IK solutions break a safety limit; nearest: {first}")]
    AllUnsafe {
        /// How many were rejected.
        count: usize,
        /// The nearest solution's first violation.
        first: Violation,
    },
    /// No IK solution has a representation within the joint limits.
    #[error("no IK solution lies within the joint limits")]
    OutsideJointLimits,
    /// `|det J_b|` below the threshold with [`SingularityPolicy::Abort`].
    #[error(
        "singular configuration: |det J_b| = {abs_det:.3e} is below the threshold {threshold:.1e}"
    )]
    Singular {
        /// `|det J_b|`.
        abs_det: f64,
        /// The threshold.
        threshold: f64,
    },
    /// The Jacobian could not be inverted.
    #[error("the Jacobian is not invertible at this configuration")]
    NotInvertible,
}

/// What every step needs besides the joints and the goal.
#[derive(Clone, Debug)]
pub struct StepContext<'a> {
    /// The arm.
    pub model: &'a DhModel,
    /// tool0 → TCP (the pen).
    pub tool0_from_tcp: &'a Pose<Tool0, Tcp>,
    /// The safety checks (IK discards unsafe solutions).
    pub safety: &'a Safety,
}

/// Stop tolerances and gains (SPEC §4). `Default` is urdraw's: 0.1 mm, 0.1°, gains 0.5/0.4.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerOptions {
    /// Stop when the linear error `‖v‖` is below this, m (default 1e-4).
    pub eps_v_m: f64,
    /// … and the angular error `‖w‖` below this, rad (default 0.1° = 1.745e-3).
    pub eps_w_rad: f64,
    /// RR gain K (default 0.5).
    pub gain_rr: f64,
    /// JT gain K (default 0.4).
    pub gain_jt: f64,
    /// `|det J_b|` below this is singular (default 1e-6, the original's).
    pub det_threshold: f64,
    /// RR near singularities.
    pub singularity: SingularityPolicy,
    /// RR damping starts when `|det J_b|` falls below this (default 1e-3).
    pub damping_start_det: f64,
    /// The largest damping factor λ, reached at `det J_b = 0` (default 0.05).
    pub damping_max: f64,
}

impl Default for ControllerOptions {
    fn default() -> Self {
        Self {
            eps_v_m: 1e-4,
            eps_w_rad: 0.1_f64.to_radians(),
            gain_rr: 0.5,
            gain_jt: 0.4,
            det_threshold: 1e-6,
            singularity: SingularityPolicy::Damped,
            damping_start_det: 1e-3,
            damping_max: 0.05,
        }
    }
}

impl ControllerOptions {
    /// The original project's values: 5 mm, 3°, gains 0.5 and 0.4, abort at singularities.
    pub fn matlab() -> Self {
        Self {
            eps_v_m: 5e-3,
            eps_w_rad: 3.0_f64.to_radians(),
            singularity: SingularityPolicy::Abort,
            ..Self::default()
        }
    }
}

/// The error of `base_from_tcp` against `goal`, and the error twist.
fn measure(
    base_from_tcp: &Pose<Base, Tcp>,
    goal: &Pose<Base, Tcp>,
) -> (PoseError, urdraw_kin::se3::Twist) {
    let xi = error_twist(base_from_tcp, goal).0;
    let (d_so3, d_r3_m) = pose_errors(base_from_tcp, goal);
    (
        PoseError {
            d_so3,
            d_r3_m,
            v_m: xi.v.norm(),
            w_rad: xi.w.norm(),
        },
        xi,
    )
}

impl ControllerOptions {
    fn converged(&self, err: &PoseError) -> bool {
        err.v_m < self.eps_v_m && err.w_rad < self.eps_w_rad
    }
}

/// One step of `method` from `q` toward `goal` (the TCP pose in `base`).
pub fn step(
    method: Method,
    options: &ControllerOptions,
    ctx: &StepContext<'_>,
    q: &JointVector,
    goal: &Pose<Base, Tcp>,
) -> Result<Step, ControlError> {
    match method {
        Method::Ik => ik_step(options, ctx, q, goal).map(|(s, _)| s),
        Method::Rr => rr_step(options, ctx, q, goal),
        Method::Jt => jt_step(options, ctx, q, goal),
    }
}

/// IK (SPEC §3): all solutions → drop singular and unsafe → nearest (2π-aware) within limits.
/// Returns the branch chosen with a move.
pub fn ik_step(
    options: &ControllerOptions,
    ctx: &StepContext<'_>,
    q: &JointVector,
    goal: &Pose<Base, Tcp>,
) -> Result<(Step, Option<Branch>), ControlError> {
    let current = urdraw_kin::fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q);
    let (err, _) = measure(&current, goal);
    // IK lands exactly; "converged" here means there is nothing left to move.
    if err.v_m < 1e-12 && err.w_rad < 1e-12 {
        return Ok((Step::Converged { err }, None));
    }
    let (q_next, branch) = nearest_safe(ctx, goal, q, options.det_threshold)?;
    Ok((
        Step::Move {
            q_next,
            err,
            abs_det_jb: det_body_jacobian(ctx.model, q).abs(),
            damping: 0.0,
        },
        Some(branch),
    ))
}

// IK, then the nearest safe solution (SPEC §3, steps 1–3): every solution of the pen pose,
// each joint's 2π representation nearest the current joints within the limits, singular
// (`|det J_b|` below the threshold) and unsafe solutions dropped, the nearest of the rest in
// joint space. The IK controller, taught poses and the approach to a start configuration all
// choose joints this way.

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
            solutions
                .nearest(near, &ctx.safety.config().limits)
                .map(|(q, _)| q)
                .ok_or(ControlError::OutsideJointLimits)
        }
        Err(e) => Err(e),
    }
}

/// RR (SPEC §4): `ξ = log(g_d⁻¹ g)^∨`, `dθ = J_b⁺ K ξ`, `θ ← θ − dθ`; damped least squares
/// (or abort) near singularities.
pub fn rr_step(
    options: &ControllerOptions,
    ctx: &StepContext<'_>,
    q: &JointVector,
    goal: &Pose<Base, Tcp>,
) -> Result<Step, ControlError> {
    let (current, jb) = fk_with_body_jacobian(ctx.model, ctx.tool0_from_tcp, q);
    let (err, xi) = measure(&current, goal);
    if options.converged(&err) {
        return Ok(Step::Converged { err });
    }
    let lu = jb.lu();
    let abs_det = lu.det().abs();
    let rhs = xi.to_vector() * options.gain_rr;
    let (dq, damping) = rr_solve(options, &jb, &lu, &rhs)?;
    Ok(Step::Move {
        q_next: q - dq,
        err,
        abs_det_jb: abs_det,
        damping,
    })
}

/// RR's solve of `J_b·dq = rhs` under its singularity policy: `J_b⁻¹ rhs`, or below
/// `damping_start_det` damped least squares `J_bᵀ(J_bJ_bᵀ + λ²I)⁻¹ rhs` with
/// `λ = λ_max (1 − |det|/det_start)` (zero where the band starts, λ_max at det = 0), or the
/// abort below `det_threshold`. Returns `dq` and the λ used (0 undamped); `lu` is `J_b`'s
/// factorisation (`jb.lu()`), whose determinant decides.
pub(crate) fn rr_solve(
    options: &ControllerOptions,
    jb: &BodyJacobian,
    lu: &Lu6,
    rhs: &nalgebra::Vector6<f64>,
) -> Result<(JointVector, f64), ControlError> {
    let abs_det = lu.det().abs();
    let damped = options.singularity == SingularityPolicy::Damped;
    if !damped && abs_det < options.det_threshold {
        return Err(ControlError::Singular {
            abs_det,
            threshold: options.det_threshold,
        });
    }
    if !damped || abs_det >= options.damping_start_det {
        return Ok((lu.solve(rhs).ok_or(ControlError::NotInvertible)?, 0.0));
    }
    let lambda = options.damping_max * (1.0 - abs_det / options.damping_start_det);
    let jjt = jb.0 * jb.0.transpose() + nalgebra::Matrix6::identity() * (lambda * lambda);
    let y = jjt
        .cholesky()
        .ok_or(ControlError::NotInvertible)?
        .solve(rhs);
    Ok((jb.0.transpose() * y, lambda))
}

/// JT (SPEC §4): `dθ = J_bᵀ K ξ`, `θ ← θ − dθ`.
pub fn jt_step(
    options: &ControllerOptions,
    ctx: &StepContext<'_>,
    q: &JointVector,
    goal: &Pose<Base, Tcp>,
) -> Result<Step, ControlError> {
    let (current, jb) = fk_with_body_jacobian(ctx.model, ctx.tool0_from_tcp, q);
    let (err, xi) = measure(&current, goal);
    if options.converged(&err) {
        return Ok(Step::Converged { err });
    }
    let dq = jb.0.transpose() * xi.to_vector() * options.gain_jt;
    Ok(Step::Move {
        q_next: q - dq,
        err,
        abs_det_jb: jb.det().abs(),
        damping: 0.0,
    })
}
