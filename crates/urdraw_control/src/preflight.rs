//! The preflight: a whole plan checked before anything moves — the start configuration, IK
//! along every leg, the singularity margin, no branch change pen down, every move through
//! the safety gate — and the budget every plan's size is checked against first.

use urdraw_kin::jacobian::det_body_jacobian;
use urdraw_kin::{JointVector, fk};

use crate::controller::{self, ControlError, ControllerOptions, Method, Step, StepContext};
use crate::options::{DriveOptions, move_duration_secs};
use crate::plan::{Interpolation, LegKind, Plan};
use crate::safety::{Violation, join_violations};

/// What the preflight's IK walk found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreflightReport {
    /// The joints at the end of the plan, rad.
    pub q_end: JointVector,
    /// The drawing time IK motion would take under the speed limits, s (an estimate for RR
    /// and JT, which take more, smaller steps).
    pub duration_secs: f64,
    /// The smallest `|det J_b|` over the targets.
    pub min_abs_det_jb: f64,
    /// How many targets were checked.
    pub targets: usize,
}

/// Why the preflight refused a plan.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PreflightReason {
    /// The start configuration breaks a safety limit.
    #[error("the start configuration is unsafe: {0}")]
    UnsafeStart(Violation),
    /// The start configuration is singular.
    #[error(
        "the start configuration is singular: |det J_b| = {abs_det:.3e} is below {threshold:.1e}"
    )]
    SingularStart {
        /// `|det J_b|` there.
        abs_det: f64,
        /// The singular threshold.
        threshold: f64,
    },
    /// IK has no usable solution for a target.
    #[error(transparent)]
    Control(#[from] ControlError),
    /// A target is within the singularity margin.
    #[error(
        "too close to a singularity: |det J_b| = {abs_det:.3e} is below the margin {margin:.1e}"
    )]
    NearSingular {
        /// `|det J_b|` there.
        abs_det: f64,
        /// The margin ([`DriveOptions::det_margin`]).
        margin: f64,
    },
    /// The arm would flip (elbow, wrist or shoulder) while the pen is down.
    #[error("the arm would change branch while the pen is down ({from} -> {to})")]
    BranchChange {
        /// The branch before.
        from: urdraw_kin::ik::Branch,
        /// The branch after.
        to: urdraw_kin::ik::Branch,
    },
    /// A move between targets breaks a safety limit along its path.
    #[error("unsafe path: {}", join_violations(.0))]
    UnsafePath(Vec<Violation>),
    /// The plan would need more points than the budget allows (checked before sampling).
    #[error(
        "the plan needs about {} {what}, over the limit of {limit}: draw less, or larger spacings",
        urdraw_kin::math::short(*count)
    )]
    TooLarge {
        /// What is counted.
        what: &'static str,
        /// The estimate.
        count: f64,
        /// The limit.
        limit: usize,
    },
}

/// Refuses a plan whose walk from `q_start` at `spacing_m` (pen down, in the air) would make
/// more than `limit` points of `what` ([`Plan::point_estimate`], nothing allocated), naming its
/// first waypoint.
pub(crate) fn check_budget(
    ctx: &StepContext<'_>,
    plan: &Plan,
    q_start: &JointVector,
    spacing_m: [f64; 2],
    what: &'static str,
    limit: usize,
) -> Result<(), PreflightError> {
    let from = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q_start);
    let count = plan.point_estimate(&from, spacing_m[0], spacing_m[1]);
    if count <= limit as f64 {
        return Ok(());
    }
    Err(PreflightError {
        waypoint: plan
            .waypoints
            .first()
            .map_or_else(|| "start".to_string(), |w| w.name.clone()),
        reason: PreflightReason::TooLarge { what, count, limit },
    })
}

/// The most targets a preflight walks (a straight leg's targets at its spacing): 10 million.
pub const MAX_PREFLIGHT_TARGETS: usize = 10_000_000;

/// A plan that cannot be drawn, found before anything moved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("preflight: waypoint {waypoint}: {reason}")]
pub struct PreflightError {
    /// The waypoint whose leg fails (the first waypoint's name for the start configuration).
    pub waypoint: String,
    /// Why.
    pub reason: PreflightReason,
}

/// The start configuration is safe and not singular, or the error naming the plan's first
/// waypoint.
pub(crate) fn check_start(
    ctx: &StepContext<'_>,
    plan: &Plan,
    options: &DriveOptions,
    q_start: &JointVector,
) -> Result<(), PreflightError> {
    let first = plan
        .waypoints
        .first()
        .map(|w| w.name.as_str())
        .unwrap_or("start");
    let fail = |reason: PreflightReason| PreflightError {
        waypoint: first.to_string(),
        reason,
    };
    if let Some(v) = ctx
        .safety
        .check_configuration(ctx.model, ctx.tool0_from_tcp, q_start)
        .into_iter()
        .next()
    {
        return Err(fail(PreflightReason::UnsafeStart(v)));
    }
    let abs_det = det_body_jacobian(ctx.model, q_start).abs();
    if abs_det < options.controller.det_threshold {
        return Err(fail(PreflightReason::SingularStart {
            abs_det,
            threshold: options.controller.det_threshold,
        }));
    }
    Ok(())
}

/// How the preflight walks the legs for `options`: the moves that method will send. IK with
/// point-to-point legs sends one joint-space move per waypoint, so those moves are checked
/// (a joint-space move bows, and the bow can leave the box); straight legs are walked through
/// their targets (at most 5 mm apart); RR and JT with point-to-point legs regulate along
/// (nearly) the straight line to each waypoint, so that line is walked.
pub fn preflight_walk(options: &DriveOptions) -> Interpolation {
    const WALK_SPACING_M: f64 = 0.005;
    match (options.method, options.interpolation) {
        (Method::Ik, Interpolation::PointToPoint) => Interpolation::PointToPoint,
        (_, Interpolation::Straight { spacing_m }) => Interpolation::Straight {
            spacing_m: spacing_m.min(WALK_SPACING_M),
        },
        // Tracked motion is checked by its parametrisation (`trajectory::plan_trajectory`);
        // walked here, it follows the straight legs.
        (_, Interpolation::PointToPoint | Interpolation::Tracked { .. }) => {
            Interpolation::Straight {
                spacing_m: WALK_SPACING_M,
            }
        }
    }
}

/// Checks the whole plan before anything moves: the start configuration is safe and not
/// singular, and IK (nearest safe, non-singular solution, 2π-aware) reaches every target of
/// every leg from `q_start` with every move between them passing the safety gate, every
/// target keeps `|det J_b| ≥ det_margin`, and no stroke changes IK branch (no elbow or wrist
/// flip while the pen is down). The legs are walked as [`preflight_walk`] says `options`'
/// method moves. Returns what the IK walk measured.
pub fn preflight(
    ctx: &StepContext<'_>,
    plan: &Plan,
    options: &DriveOptions,
    q_start: &JointVector,
) -> Result<PreflightReport, PreflightError> {
    let fail = |waypoint: &str, reason: PreflightReason| PreflightError {
        waypoint: waypoint.to_string(),
        reason,
    };
    check_start(ctx, plan, options, q_start)?;
    let walk = preflight_walk(options);
    if let Interpolation::Straight { spacing_m } = walk {
        check_budget(
            ctx,
            plan,
            q_start,
            [spacing_m; 2],
            "targets",
            MAX_PREFLIGHT_TARGETS,
        )?;
    }
    let abs_det = det_body_jacobian(ctx.model, q_start).abs();
    let mut q = *q_start;
    let ik_options = ControllerOptions {
        singularity: crate::controller::SingularityPolicy::Abort,
        ..options.controller
    };
    let mut current_branch = urdraw_kin::ik::branch_of(ctx.model, &q);
    let mut report = PreflightReport {
        q_end: q,
        duration_secs: 0.0,
        min_abs_det_jb: abs_det,
        targets: 0,
    };
    for (index, waypoint) in plan.waypoints.iter().enumerate() {
        let from = if index == 0 {
            fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, &q)
        } else {
            plan.waypoints[index - 1].base_from_tcp
        };
        let stroke = plan.leg_kind(index) == LegKind::Stroke;
        for target in plan.leg_targets(index, &from, &walk) {
            let step = controller::ik_step(&ik_options, ctx, &q, &target)
                .map_err(|e| fail(&waypoint.name, e.into()))?;
            if let (Step::Move { q_next, .. }, _) = step {
                let abs_det = det_body_jacobian(ctx.model, &q_next).abs();
                if abs_det < options.det_margin {
                    return Err(fail(
                        &waypoint.name,
                        PreflightReason::NearSingular {
                            abs_det,
                            margin: options.det_margin,
                        },
                    ));
                }
                let branch = urdraw_kin::ik::branch_of(ctx.model, &q_next);
                if stroke && branch != current_branch {
                    return Err(fail(
                        &waypoint.name,
                        PreflightReason::BranchChange {
                            from: current_branch,
                            to: branch,
                        },
                    ));
                }
                current_branch = branch;
                let duration = move_duration_secs(ctx, options, &q, &q_next);
                report.duration_secs += duration;
                report.min_abs_det_jb = report.min_abs_det_jb.min(abs_det);
                report.targets += 1;
                ctx.safety
                    .check_move(ctx.model, ctx.tool0_from_tcp, &q, &q_next, duration)
                    .map_err(|(_, v)| fail(&waypoint.name, PreflightReason::UnsafePath(v)))?;
                q = q_next;
            }
        }
    }
    report.q_end = q;
    Ok(report)
}
