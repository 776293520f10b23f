//! A move's path on its grid and the joints there, checked as the preflight checks.

use urdraw_kin::ik::{self, Branch};
use urdraw_kin::jacobian::det_body_jacobian;
use urdraw_kin::{Base, JointVector, Pose, Tcp, ik_batch};

use super::path::{Path, PathPoint, Shape, group};
use super::{MoveKind, Trajectory, TrajectoryError};
use crate::controller::{ControlError, StepContext};
use crate::joint_move::MotionLimits;
use crate::options::PathOptions;
use crate::plan::Plan;
use crate::preflight::{PreflightError, PreflightReason};

/// Grid points solved per IK batch (a few SIMD blocks; the scratch stays small).
const IK_BLOCK: usize = 64;

/// Samples every move of `plan` on its grid from `q_start`, with the preflight's checks,
/// handing each to `emit` in order (which says whether to go on).
#[allow(clippy::too_many_arguments)]
pub(super) fn sample_moves(
    ctx: &StepContext<'_>,
    plan: &Plan,
    here: &Pose<Base, Tcp>,
    q_start: &JointVector,
    limits: &MotionLimits,
    options: &PathOptions,
    det_margin: f64,
    trajectory: &mut Trajectory,
    emit: &mut dyn FnMut(Sampled) -> bool,
) -> Result<(), TrajectoryError> {
    let mut q = *q_start;
    // The box margin at `q`: each move's start is the last one's end, whose margin its batch
    // computed.
    let mut margin_q = ctx.safety.box_margin_m(ctx.model, ctx.tool0_from_tcp, &q);
    // How far a body can move per radian of joint travel: the arm's reach and the pen's.
    let lever = ctx.model.reach_m() + ctx.tool0_from_tcp.translation().norm();
    let name = |i: usize| plan.waypoints[i].name.clone();
    let fail = |waypoint: usize, reason: PreflightReason| PreflightError {
        waypoint: name(waypoint),
        reason,
    };
    for mv in group(plan, here) {
        let grid = match mv.kind {
            MoveKind::Stroke => options.stroke_grid_m,
            MoveKind::Travel => options.travel_grid_m,
        };
        let tolerance: Vec<f64> = mv
            .vertices
            .iter()
            .map(|(p, _)| match mv.kind {
                MoveKind::Stroke => options.corner_tolerance_m,
                MoveKind::Travel => {
                    let height =
                        (p - plan.board.base_from_board.translation()).dot(&plan.board.normal());
                    options.travel_tolerance_m.min(height.max(0.0) / 4.0)
                }
            })
            .collect();
        let (path, marks, reversals) = Path::blended(&mv.vertices, &tolerance);
        // The waypoint of the leg at `s`, named only in a failure.
        let fail_at =
            |s: f64, reason: PreflightReason| fail(leg_of(&marks, &mv.waypoint_of, s), reason);
        // The grid: every piece subdivided (arcs in at least 4, 11.25° at most, lines in at
        // least 2), and every move in at least 8 intervals (a move from rest to rest needs
        // two at the least: one to speed up, one to brake).
        let mut s_grid = vec![0.0];
        // Each grid point's place on the pieces: the piece and the offset in it, and at a
        // boundary between pieces the piece that ends there, whose curvature (and with it
        // q'') holds on the other side. Tagged as built, not looked up from `s`, so that
        // rounding cannot hide a boundary.
        let mut tags: Vec<GridTag> = vec![GridTag {
            piece: 0,
            sigma: 0.0,
            ends: None,
        }];
        let line_min = (8.0 / path.pieces.len() as f64).ceil().max(2.0);
        for (i, piece) in path.pieces.iter().enumerate() {
            let min_parts = match piece.shape {
                Shape::Arc { radius, .. } => ((piece.length / radius)
                    / (std::f64::consts::PI / 16.0))
                    .ceil()
                    .max(4.0),
                Shape::Line { .. } => line_min,
            };
            let parts = (piece.length / grid).ceil().max(min_parts) as usize;
            for k in 1..=parts {
                let s = piece.s0 + piece.length * k as f64 / parts as f64;
                let tag = if k == parts && i + 1 < path.pieces.len() {
                    GridTag {
                        piece: i + 1,
                        sigma: 0.0,
                        ends: Some(i),
                    }
                } else {
                    GridTag {
                        piece: i,
                        sigma: piece.length * k as f64 / parts as f64,
                        ends: None,
                    }
                };
                // A piece too short to matter adds no grid point of its own (finite
                // differences need distinct ones): the point before it moves onto the
                // next piece.
                match (s_grid.last(), tags.last_mut()) {
                    (Some(last), Some(prev)) if s - last <= 1e-9 => {
                        if tag.ends.is_some() {
                            prev.piece = tag.piece;
                            prev.sigma = 0.0;
                        }
                    }
                    _ => {
                        s_grid.push(s);
                        tags.push(tag);
                    }
                }
            }
        }
        if path.length <= 0.0 {
            s_grid.truncate(1);
            tags.truncate(1);
        }
        // IK along the grid, on one branch; the checks of the preflight: first reach,
        // regularity and branch for the whole move, then the safety of every move between
        // grid points (so that a flip of the arm is named as such).
        let n = s_grid.len();
        let mut qs: Vec<JointVector> = Vec::with_capacity(n);
        let points: Vec<PathPoint> = tags
            .iter()
            .map(|tag| path.pieces[tag.piece].at(tag.sigma))
            .collect();
        let mut branch: Branch = ik::branch_of(ctx.model, &q);
        let mut q_prev = q;
        // Every grid point's solutions in SIMD batches (`urdraw_kin::ik_batch`), the joints
        // before the batch as the hint. A pose's solutions depend on the hint only where the
        // pose is singular (the hint then fills in what the pose does not determine): there,
        // and only there, they are solved again with the previous grid point's joints, as
        // one by one.
        let mut solved: Vec<ik::IkSolutions> = Vec::with_capacity(IK_BLOCK);
        let mut poses: Vec<Pose<Base, Tcp>> = Vec::with_capacity(IK_BLOCK);
        for (k, &s) in s_grid.iter().enumerate() {
            let p = points[k];
            if k % IK_BLOCK == 0 {
                poses.clear();
                poses.extend(points[k..n.min(k + IK_BLOCK)].iter().map(|p| p.pose));
                solved = ik_batch(ctx.model, ctx.tool0_from_tcp, &poses, &[q_prev]);
            }
            let resolved;
            let mut solutions = &solved[k % IK_BLOCK];
            if solutions.used_hint() {
                resolved = ik::ik_tcp(ctx.model, ctx.tool0_from_tcp, &p.pose, &q_prev);
                solutions = &resolved;
            }
            if solutions.is_empty() {
                return Err(fail_at(s, ControlError::Unreachable.into()));
            }
            let Some((q_next, b)) =
                ik::select_nearest(solutions, &q_prev, &ctx.safety.config().limits, |_| true)
            else {
                return Err(fail_at(s, ControlError::OutsideJointLimits.into()));
            };
            let abs_det = det_body_jacobian(ctx.model, &q_next).abs();
            if abs_det < det_margin {
                return Err(fail_at(
                    s,
                    PreflightReason::NearSingular {
                        abs_det,
                        margin: det_margin,
                    },
                ));
            }
            if mv.kind == MoveKind::Stroke && b != branch && k > 0 {
                return Err(fail_at(
                    s,
                    PreflightReason::BranchChange {
                        from: branch,
                        to: b,
                    },
                ));
            }
            // A joint that turns more than 0.1 rad per mm of path is the arm flipping through
            // a singularity between grid points: it cannot be followed smoothly.
            if k > 0 {
                let ds = (s - s_grid[k - 1]).max(1e-9);
                let jump = (q_next - q_prev).amax();
                if jump > 0.1 * (ds / 1e-3).max(1.0) {
                    return Err(fail_at(
                        s,
                        PreflightReason::BranchChange {
                            from: branch,
                            to: b,
                        },
                    ));
                }
            }
            branch = b;
            trajectory.min_abs_det_jb = trajectory.min_abs_det_jb.min(abs_det);
            q_prev = q_next;
            qs.push(q_next);
        }
        // The moves between grid points, at no more than the joint speed limit. No body
        // moves further than `travel` (the joints' turns times the arm's reach) between two
        // grid points, so every point of the move is within `travel/2` of an end: with both
        // ends at least that far inside the box (and within the joint limits, which IK
        // kept) the move is safe. Nearer the box, the move is checked along its path.
        let margins = ctx.safety.box_margins_m(ctx.model, ctx.tool0_from_tcp, &qs);
        let mut from = q;
        let mut margin_from = margin_q;
        for ((k, q_next), &margin_next) in qs.iter().enumerate().zip(&margins) {
            let dq = q_next - from;
            let travel = dq.iter().map(|d| d.abs()).sum::<f64>() * lever;
            if margin_from.min(margin_next) < travel / 2.0 {
                let duration = (0..6)
                    .map(|j| dq[j].abs() / limits.joint_speed_rad_per_s[j])
                    .fold(options.tick_secs, f64::max);
                ctx.safety
                    .check_move(ctx.model, ctx.tool0_from_tcp, &from, q_next, duration)
                    .map_err(|(_, v)| fail_at(s_grid[k], PreflightReason::UnsafePath(v)))?;
            }
            from = *q_next;
            margin_from = margin_next;
        }
        q = from;
        margin_q = margin_from;
        trajectory.grid_points += n;
        let go_on = emit(Sampled {
            kind: mv.kind,
            waypoint_of: mv.waypoint_of,
            path,
            marks,
            reversals,
            s_grid,
            tags,
            points,
            qs,
            q_end: q,
        });
        if !go_on {
            break;
        }
    }
    Ok(())
}

/// Where a grid point lies on a path's pieces.
#[derive(Clone, Copy, Debug)]
pub(super) struct GridTag {
    /// The piece the point is evaluated on (the later one at a boundary).
    pub(super) piece: usize,
    /// The offset into that piece, m.
    pub(super) sigma: f64,
    /// At a boundary: the piece that ends at the point.
    pub(super) ends: Option<usize>,
}

/// A move's path sampled on its grid, with the joints there: what its profile needs.
pub(super) struct Sampled {
    pub(super) kind: MoveKind,
    pub(super) waypoint_of: Vec<Option<usize>>,
    pub(super) path: Path,
    pub(super) marks: Vec<f64>,
    pub(super) reversals: Vec<usize>,
    pub(super) s_grid: Vec<f64>,
    pub(super) tags: Vec<GridTag>,
    pub(super) points: Vec<PathPoint>,
    pub(super) qs: Vec<JointVector>,
    pub(super) q_end: JointVector,
}

/// The waypoint whose leg contains parameter `s` of a move (the first mark at or after it).
pub(super) fn leg_of(marks: &[f64], waypoint_of: &[Option<usize>], s: f64) -> usize {
    let k = marks
        .iter()
        .position(|m| *m >= s - 1e-12)
        .unwrap_or(marks.len().saturating_sub(1));
    // The vertex k is a waypoint or a corner of the leg to the next waypoint.
    (k..waypoint_of.len())
        .find_map(|j| waypoint_of[j])
        .or_else(|| waypoint_of.iter().rev().find_map(|w| *w))
        .unwrap_or(0)
}
