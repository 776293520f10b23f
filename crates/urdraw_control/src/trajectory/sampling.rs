//! A move's path on its grid and the joints there, checked as the preflight checks.

use urdraw_kin::ik::{self, Branch};
use urdraw_kin::jacobian::det_body_jacobian;
use urdraw_kin::{Base, JointVector, Pose, Tcp, det_body_jacobian_batch, ik_batch};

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
    options: &PathOptions,
    det_margin: f64,
    trajectory: &mut Trajectory,
    emit: &mut dyn FnMut(Sampled) -> bool,
) -> Result<(), TrajectoryError> {
    let mut q = *q_start;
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
        let fail_at =
            |s: f64, reason: PreflightReason| failure_at(plan, &marks, &mv.waypoint_of, s, reason);
        // The grid: every piece subdivided (arcs in at least 4, 11.25° at most, lines in at
        // least 2), and every move in at least 8 intervals (a move from rest to rest needs
        // two at the least: one to speed up, one to brake).
        let line_min = (8.0 / path.pieces.len() as f64).ceil().max(2.0);
        let parts_of: Vec<usize> = path
            .pieces
            .iter()
            .map(|piece| {
                let min_parts = match piece.shape {
                    Shape::Arc { radius, .. } => ((piece.length / radius)
                        / (std::f64::consts::PI / 16.0))
                        .ceil()
                        .max(4.0),
                    Shape::Line { .. } => line_min,
                };
                (piece.length / grid).ceil().max(min_parts) as usize
            })
            .collect();
        let points_at_most = 1 + parts_of.iter().sum::<usize>();
        let mut s_grid = Vec::with_capacity(points_at_most);
        s_grid.push(0.0);
        // Each grid point's place on the pieces: the piece and the offset in it, and at a
        // boundary between pieces the piece that ends there, whose curvature (and with it
        // q'') holds on the other side. Tagged as built, not looked up from `s`, so that
        // rounding cannot hide a boundary.
        let mut tags: Vec<GridTag> = Vec::with_capacity(points_at_most);
        tags.push(GridTag {
            piece: 0,
            sigma: 0.0,
            ends: None,
        });
        for (i, (piece, &parts)) in path.pieces.iter().zip(&parts_of).enumerate() {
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
        // IK along the grid, on one branch, and the checks that need it in order: reach,
        // the joint limits and the branch. Whatever only reads the joints found (the
        // determinants, the safety of the moves between grid points) is left to `check`,
        // on the workers; a failure here is named after a near-singular point at or before
        // it first, as one by one.
        let n = s_grid.len();
        let mut qs: Vec<JointVector> = Vec::with_capacity(n);
        let points: Vec<PathPoint> = tags
            .iter()
            .map(|tag| path.pieces[tag.piece].at(tag.sigma))
            .collect();
        let fail_after = |solved: &[JointVector], s: f64, reason: PreflightReason| {
            let abs_dets = solved.iter().map(|q| det_body_jacobian(ctx.model, q).abs());
            match first_near_singular(abs_dets, det_margin) {
                Some((j, singular)) => fail_at(s_grid[j], singular),
                None => fail_at(s, reason),
            }
        };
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
                return Err(fail_after(&qs, s, ControlError::Unreachable.into()));
            }
            let Some((q_next, b)) = solutions.nearest(&q_prev, &ctx.safety.config().limits) else {
                return Err(fail_after(&qs, s, ControlError::OutsideJointLimits.into()));
            };
            qs.push(q_next);
            let change = PreflightReason::BranchChange {
                from: branch,
                to: b,
            };
            if mv.kind == MoveKind::Stroke && b != branch && k > 0 {
                return Err(fail_after(&qs, s, change));
            }
            // A joint that turns more than 0.1 rad per mm of path is the arm flipping through
            // a singularity between grid points: it cannot be followed smoothly.
            if k > 0 {
                let ds = (s - s_grid[k - 1]).max(1e-9);
                let jump = (q_next - q_prev).amax();
                if jump > 0.1 * (ds / 1e-3).max(1.0) {
                    return Err(fail_after(&qs, s, change));
                }
            }
            branch = b;
            q_prev = q_next;
        }
        trajectory.grid_points += n;
        let q_start = q;
        q = q_prev;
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
            q_start,
            q_end: q,
        });
        if !go_on {
            break;
        }
    }
    Ok(())
}

/// The first of the grid points' `|det J_b|` under `det_margin`: its index and the reason.
fn first_near_singular(
    abs_dets: impl IntoIterator<Item = f64>,
    det_margin: f64,
) -> Option<(usize, PreflightReason)> {
    abs_dets.into_iter().enumerate().find_map(|(k, abs_det)| {
        (abs_det < det_margin).then_some((
            k,
            PreflightReason::NearSingular {
                abs_det,
                margin: det_margin,
            },
        ))
    })
}

/// The preflight's error for a failure at parameter `s` of a move, named after the waypoint
/// of its leg there.
pub(super) fn failure_at(
    plan: &Plan,
    marks: &[f64],
    waypoint_of: &[Option<usize>],
    s: f64,
    reason: PreflightReason,
) -> PreflightError {
    PreflightError {
        waypoint: plan.waypoints[leg_of(marks, waypoint_of, s)].name.clone(),
        reason,
    }
}

/// The preflight's checks of a sampled move that only read its joints (run on the workers,
/// [`sample_moves`] having found the joints and checked them in order): `|det J_b|` at
/// every grid point at least `det_margin`, then every move between grid points (from the
/// move's start) passing the safety gate at the joint speed limit. Returns the smallest
/// `|det J_b|`.
pub(super) fn check(
    ctx: &StepContext<'_>,
    plan: &Plan,
    sampled: &Sampled,
    limits: &MotionLimits,
    options: &PathOptions,
    det_margin: f64,
) -> Result<f64, TrajectoryError> {
    let (qs, s_grid) = (&sampled.qs, &sampled.s_grid);
    let mut abs_dets = det_body_jacobian_batch(ctx.model, qs);
    for det in &mut abs_dets {
        *det = det.abs();
    }
    if let Some((k, singular)) = first_near_singular(abs_dets.iter().copied(), det_margin) {
        return Err(sampled.fail(plan, s_grid[k], singular));
    }
    let min_abs_det = abs_dets.iter().copied().fold(f64::INFINITY, f64::min);
    // The moves between grid points, at no more than the joint speed limit. No body moves
    // further than `travel` (the joints' turns times `lever`, the arm's reach and the pen's)
    // between two grid points, so every point of the move is within `travel/2` of an end:
    // with both ends at least that far inside the box (and within the joint limits, which
    // IK kept) the move is safe. Nearer the box, the move is checked along its path.
    //
    // The same argument bounds each end's margin from below by the last one measured, less
    // the travel since: the box margin (an FK of every joint) is measured only where that
    // bound falls short, and the decision is then the one the measured margins give.
    let lever = ctx.model.reach_m() + ctx.tool0_from_tcp.translation().norm();
    let margin = |q: &JointVector| ctx.safety.box_margin_m(ctx.model, ctx.tool0_from_tcp, q);
    let mut from = sampled.q_start;
    // A lower bound on `from`'s margin, and whether it is the measured margin itself.
    let (mut bound_from, mut measured_from) = (margin(&from), true);
    for (k, q_next) in qs.iter().enumerate() {
        let dq = q_next - from;
        let travel = dq.iter().map(|d| d.abs()).sum::<f64>() * lever;
        // (Rounding is covered by a part in 10¹² and a picometre.)
        let mut bound_next = bound_from - travel * (1.0 + 1e-12) - 1e-12;
        let mut measured_next = false;
        if bound_from.min(bound_next) < travel / 2.0 {
            if !measured_from {
                bound_from = margin(&from);
            }
            bound_next = margin(q_next);
            measured_next = true;
            if bound_from.min(bound_next) < travel / 2.0 {
                let duration = (0..6)
                    .map(|j| dq[j].abs() / limits.joint_speed_rad_per_s[j])
                    .fold(options.tick_secs, f64::max);
                ctx.safety
                    .check_move(ctx.model, ctx.tool0_from_tcp, &from, q_next, duration)
                    .map_err(|(_, v)| {
                        sampled.fail(plan, s_grid[k], PreflightReason::UnsafePath(v))
                    })?;
            }
        }
        from = *q_next;
        (bound_from, measured_from) = (bound_next, measured_next);
    }
    Ok(min_abs_det)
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
    /// The joints the move starts from (the last move's end), rad.
    pub(super) q_start: JointVector,
    pub(super) q_end: JointVector,
}

impl Sampled {
    /// The preflight's error for a failure at parameter `s`, named after its leg's waypoint.
    pub(super) fn fail(&self, plan: &Plan, s: f64, reason: PreflightReason) -> PreflightError {
        failure_at(plan, &self.marks, &self.waypoint_of, s, reason)
    }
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
