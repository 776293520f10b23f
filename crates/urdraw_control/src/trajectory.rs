//! Motion a real arm can follow (SPEC §10): a plan becomes *moves*, each a geometric path of
//! the pen time-parametrised rest to rest under the working limits, which the controllers
//! track at the control rate.
//!
//! # Moves and paths
//!
//! A plan's legs are grouped into moves: every run of pen-down legs is one **stroke**, every
//! run of pen-up legs (lift, travel above the board, lower — the corners of
//! [`Plan::leg_targets`]) one **travel**. Each move starts and ends at rest; a stroke's
//! internal vertices do not stop it. A vertex whose interior angle is θ is replaced by the
//! circular arc tangent to both legs that passes within the corner tolerance δ of it
//! (GRBL's "junction deviation": radius `r = δ·sin(θ/2)/(1 − sin(θ/2))`, passed at
//! `v = √(a·r)`), shrunk when the legs are too short for it (each leg lends at most half its
//! length to a blend, all of it at a move's end). A reversal (θ = 0) gets no arc: the pen
//! comes to rest there. Pen down δ is `corner_tolerance_m` (0.1 mm by default); in the air,
//! `travel_tolerance_m` (1 mm), at most a quarter of the corner's height above the board.
//! A robot that does not stand at the plan's first waypoint (a calibrated model's pen is a
//! little off the nominal one's) first travels there, rest to rest. Orientation is
//! interpolated (slerp) along each leg by distance; a leg that only turns the pen is a path of
//! its own whose parameter is `ROTATION_LEVER_M` per radian, and the pen stops at both ends of
//! any leg that turns it (the slerp's rate changes there).
//!
//! # Time parametrisation
//!
//! Along a move's path parameter `s` (arc length, m), the motion is `s(t)`, with `x = ṡ²`
//! and `u = s̈`. On a grid along the path (about 1 mm on strokes, 5 mm in the air, every
//! arc subdivided), IK gives the joints on one branch, and the body Jacobian gives
//! `q'(s) = J_b⁻¹·V_b` and `q''(s) = J_b⁻¹·(dV_b/ds − J̇_b·q')` (on both sides of a boundary
//! between pieces, where the curvature jumps). The limits become, at every grid point,
//!
//! - pen speed `|p'|·ṡ ≤ v_tcp`, joint speeds `|q'_j|·ṡ ≤ v_j`;
//! - joint accelerations `|q'_j u + q''_j x| ≤ a_j`;
//! - pen acceleration `|p' u + p'' x| ≤ a_tcp` (`p''` is the curvature on an arc: the
//!   centripetal term counts).
//!
//! The fastest profile under them is found as TOPP-RA does: the maximum velocity curve (the
//! largest `x` at which some `u` is feasible, in closed form), then a backward pass from rest
//! at the end (the most `x` from which the move can still brake in time) and a forward pass
//! from rest at the start (the most acceleration allowed), every step feasible at both its
//! ends. Between grid points `u` is constant. That profile, at the full limits, is the move's
//! time-optimal bound on this grid; the plan is it slowed down in time to `margin` (0.95) of
//! every limit, so that what happens between grid points and between ticks stays inside the
//! limits, and a stroke cruises over its middle `steady_fraction` when that is cheap.
//!
//! The parametrisation is also the preflight of tracked motion: every grid point is reached
//! by IK, is safe, keeps `|det J_b|` over the margin, and no stroke changes IK branch.

use nalgebra::UnitQuaternion;
use urdraw_kin::ik::{self, Branch};
use urdraw_kin::jacobian::det_body_jacobian;
use urdraw_kin::{Base, JointVector, Pose, Tcp, Vec3};

use crate::controller::{ControlError, StepContext};
use crate::driver::{PreflightError, PreflightReason};
use crate::plan::{LegKind, Plan};

/// The path parameter of a leg that only turns the pen, m per radian.
pub const ROTATION_LEVER_M: f64 = 0.1;

/// The working limits the motion respects at every tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionLimits {
    /// Joint speeds, rad/s.
    pub joint_speed_rad_per_s: [f64; 6],
    /// Joint accelerations, rad/s².
    pub joint_accel_rad_per_s2: [f64; 6],
    /// Pen speed, m/s.
    pub tcp_speed_m_per_s: f64,
    /// Pen acceleration, m/s².
    pub tcp_accel_m_per_s2: f64,
}

impl Default for MotionLimits {
    /// URScript's defaults: `movej` 1.0 rad/s (1.05 in the manual) and 1.4 rad/s², `movel`
    /// 0.25 m/s and 1.2 m/s².
    fn default() -> Self {
        Self {
            joint_speed_rad_per_s: [1.0; 6],
            joint_accel_rad_per_s2: [1.4; 6],
            tcp_speed_m_per_s: 0.25,
            tcp_accel_m_per_s2: 1.2,
        }
    }
}

/// How a plan becomes paths and profiles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathOptions {
    /// Largest distance of a pen-down blended corner from its vertex, m (default 1e-4).
    pub corner_tolerance_m: f64,
    /// Largest distance of a pen-up blended corner from its vertex, m (default 1 mm; never
    /// more than a quarter of the corner's height above the board, so that the blended
    /// travel stays well above it).
    pub travel_tolerance_m: f64,
    /// Grid spacing of the parametrisation on strokes, m (default 1 mm).
    pub stroke_grid_m: f64,
    /// Grid spacing of the parametrisation in the air, m (default 5 mm).
    pub travel_grid_m: f64,
    /// The fraction of every limit the profile uses (default 0.95).
    pub margin: f64,
    /// The most grid points a trajectory may have (default 10 million, about 240 MB of
    /// profile): estimated from the plan's chords before anything is sampled.
    pub max_grid_points: usize,
    /// The control period the profile is sampled at, s (default 0.002).
    pub tick_secs: f64,
    /// The middle fraction of a stroke's length drawn at one steady speed (default 0.6): the
    /// pen speeds up in the first `(1 − f)/2` of the stroke, cruises, and slows in the last,
    /// as a plotter's even ink wants — when that costs at most `steady_cost`.
    pub steady_fraction: f64,
    /// The longest a steady stroke may take, as a multiple of its time-optimal duration
    /// (default 1.14); a stroke whose corners make it slower keeps the fastest profile.
    pub steady_cost: f64,
}

impl Default for PathOptions {
    fn default() -> Self {
        Self {
            corner_tolerance_m: 1e-4,
            travel_tolerance_m: 1e-3,
            stroke_grid_m: 0.001,
            travel_grid_m: 0.005,
            margin: 0.95,
            max_grid_points: 10_000_000,
            tick_secs: 0.002,
            steady_fraction: 0.6,
            steady_cost: 1.14,
        }
    }
}

/// The shape of one piece of a path, in `base`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Shape {
    /// `p(σ) = from + dir·σ·c` (`c` = translation per unit parameter: 1, or 0 for a turn in
    /// place).
    Line { from: Vec3, dir: Vec3, c: f64 },
    /// `p(σ) = centre + r(cos(σ/r)·e1 + sin(σ/r)·e2)`.
    Arc {
        centre: Vec3,
        radius: f64,
        e1: Vec3,
        e2: Vec3,
    },
}

/// One piece: its shape, parameter length and the orientation at its ends.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Piece {
    shape: Shape,
    /// Start of the piece on the move's parameter, m.
    s0: f64,
    /// Parameter length, m.
    length: f64,
    rot_from: UnitQuaternion<f64>,
    rot_to: UnitQuaternion<f64>,
}

/// Where the pen is at one parameter value, and how the path bends there.
#[derive(Clone, Copy, Debug)]
pub struct PathPoint {
    /// The pen pose in `base`.
    pub pose: Pose<Base, Tcp>,
    /// `dp/ds`, per unit parameter.
    pub tangent: Vec3,
    /// The curvature `|d²p/ds²|`, 1/m (0 on lines).
    pub curvature: f64,
    /// `d²p/ds²`, 1/m (towards the centre on an arc, 0 on lines).
    pub bend: Vec3,
    /// `dω/ds`: the pen's angular velocity per unit parameter, rad/m, in `base`.
    pub angular: Vec3,
}

impl Piece {
    fn at(&self, sigma: f64) -> PathPoint {
        let frac = if self.length > 0.0 {
            (sigma / self.length).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let rotation = self.rot_from.slerp(&self.rot_to, frac);
        let turn = self.rot_from.rotation_to(&self.rot_to).scaled_axis();
        let angular = if self.length > 0.0 {
            turn / self.length
        } else {
            Vec3::zeros()
        };
        let (position, tangent, curvature, bend) = match self.shape {
            Shape::Line { from, dir, c } => (from + dir * (sigma * c), dir * c, 0.0, Vec3::zeros()),
            Shape::Arc {
                centre,
                radius,
                e1,
                e2,
            } => {
                let (sin, cos) = (sigma / radius).sin_cos();
                let radial = e1 * cos + e2 * sin;
                (
                    centre + radial * radius,
                    e2 * cos - e1 * sin,
                    1.0 / radius,
                    -radial / radius,
                )
            }
        };
        PathPoint {
            pose: Pose::from_parts(position, rotation.to_rotation_matrix()),
            tangent,
            curvature,
            bend,
            angular,
        }
    }
}

/// A geometric path of the pen: lines and blend arcs, with the orientation along them.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    pieces: Vec<Piece>,
    length: f64,
}

impl Path {
    /// The parameter length, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// The piece containing `s` (the last one at the end).
    fn piece_index(&self, s: f64, hint: usize) -> usize {
        let n = self.pieces.len();
        let mut i = hint.min(n.saturating_sub(1));
        while i + 1 < n && s >= self.pieces[i].s0 + self.pieces[i].length {
            i += 1;
        }
        while i > 0 && s < self.pieces[i].s0 {
            i -= 1;
        }
        i
    }

    /// The pen at parameter `s` (clamped to the path).
    pub fn at(&self, s: f64) -> PathPoint {
        self.at_hinted(s, 0).0
    }

    fn at_hinted(&self, s: f64, hint: usize) -> (PathPoint, usize) {
        let s = s.clamp(0.0, self.length);
        let i = self.piece_index(s, hint);
        let p = &self.pieces[i];
        (p.at(s - p.s0), i)
    }

    /// A path from `vertices` (positions in `base` and orientations), corners blended within
    /// `tolerance_m`; each returned `f64` is the parameter at which the path passes the
    /// vertex (the middle of its blend).
    fn blended(
        vertices: &[(Vec3, UnitQuaternion<f64>)],
        tolerance_m: &[f64],
    ) -> (Path, Vec<f64>, Vec<usize>) {
        // Repeated vertices (a polyline's doubled points) would hide the corner they sit
        // on from the blending: the path is built through the distinct ones, and each
        // repeat is passed where its first copy is.
        let mut distinct: Vec<(Vec3, UnitQuaternion<f64>)> = Vec::with_capacity(vertices.len());
        let mut tolerances = Vec::with_capacity(vertices.len());
        let mut copy_of = Vec::with_capacity(vertices.len());
        for (i, v) in vertices.iter().enumerate() {
            let repeat = distinct
                .last()
                .is_some_and(|(p, q)| (v.0 - p).norm() < 1e-9 && q.angle_to(&v.1) < 1e-12);
            if !repeat {
                distinct.push(*v);
                tolerances.push(tolerance_m.get(i).copied().unwrap_or(0.0));
            }
            copy_of.push(distinct.len() - 1);
        }
        let (path, marks, reversals) = Self::blended_distinct(&distinct, &tolerances);
        let marks = copy_of.iter().map(|&j| marks[j]).collect();
        let reversals = reversals
            .iter()
            .filter_map(|&j| copy_of.iter().position(|&c| c == j))
            .collect();
        (path, marks, reversals)
    }

    /// [`Path::blended`] through vertices of which no two consecutive ones are the same.
    fn blended_distinct(
        vertices: &[(Vec3, UnitQuaternion<f64>)],
        tolerance_m: &[f64],
    ) -> (Path, Vec<f64>, Vec<usize>) {
        let n = vertices.len();
        // Per vertex: the tangent distance of its blend (0: none).
        let mut cut = vec![0.0_f64; n];
        // Vertices where the path turns back on itself, or the pen turns: no blend, the pen
        // stops there.
        let mut reversals = Vec::new();
        let seg = |i: usize| vertices[i + 1].0 - vertices[i].0;
        for i in 1..n.saturating_sub(1) {
            let (a, b) = (seg(i - 1), seg(i));
            let (l1, l2) = (a.norm(), b.norm());
            // Next to a turn in place, or a segment that turns the pen: the pen stops there.
            // (The orientation is slerped along each piece at its own rate: where the rate
            // changes, the joint speeds would jump.)
            let turns = |j: usize| vertices[j].1.angle_to(&vertices[j + 1].1) > 1e-12;
            if l1 < 1e-9 || l2 < 1e-9 || turns(i - 1) || turns(i) {
                reversals.push(i);
                continue;
            }
            let (u1, u2) = (a / l1, b / l2);
            let turn = u1.dot(&u2).clamp(-1.0, 1.0).acos();
            if turn >= std::f64::consts::PI - 1e-6 {
                reversals.push(i);
                continue;
            }
            if turn < 1e-9 {
                continue; // straight on
            }
            let half_interior = (std::f64::consts::PI - turn) / 2.0;
            let sin = half_interior.sin();
            let radius = tolerance_m[i] * sin / (1.0 - sin);
            let mut d = radius * (turn / 2.0).tan();
            let room_in = if i == 1 { l1 } else { l1 / 2.0 };
            let room_out = if i + 2 == n { l2 } else { l2 / 2.0 };
            d = d.min(room_in).min(room_out);
            cut[i] = d;
        }
        let mut pieces = Vec::new();
        let mut marks = vec![0.0; n];
        let mut s = 0.0;
        let push = |pieces: &mut Vec<Piece>, s: &mut f64, shape, length: f64, r0, r1| {
            pieces.push(Piece {
                shape,
                s0: *s,
                length,
                rot_from: r0,
                rot_to: r1,
            });
            *s += length;
        };
        for i in 0..n.saturating_sub(1) {
            let (p0, q0) = vertices[i];
            let (p1, q1) = vertices[i + 1];
            let d = p1 - p0;
            let l = d.norm();
            let angle = q0.angle_to(&q1);
            let at = |frac: f64| q0.slerp(&q1, frac);
            if l < 1e-9 {
                if angle > 1e-12 {
                    push(
                        &mut pieces,
                        &mut s,
                        Shape::Line {
                            from: p0,
                            dir: Vec3::zeros(),
                            c: 0.0,
                        },
                        angle * ROTATION_LEVER_M,
                        q0,
                        q1,
                    );
                }
                marks[i + 1] = s;
                continue;
            }
            let u = d / l;
            let (a, b) = (cut[i], cut[i + 1]);
            // The straight part, from the end of vertex i's blend to the start of i+1's.
            let length = (l - a - b).max(0.0);
            if length > 1e-9 {
                push(
                    &mut pieces,
                    &mut s,
                    Shape::Line {
                        from: p0 + u * a,
                        dir: u,
                        c: 1.0,
                    },
                    length,
                    at(a / l),
                    at((l - b) / l),
                );
            }
            // Vertex i+1's blend, when it has one.
            if b > 0.0 && i + 2 < n {
                let next = vertices[i + 2];
                let out = next.0 - p1;
                let u2 = out / out.norm();
                let turn = u.dot(&u2).clamp(-1.0, 1.0).acos();
                let radius = b / (turn / 2.0).tan();
                let start = p1 - u * b;
                let inward = u2 - u * u.dot(&u2);
                let inward = inward / inward.norm();
                let centre = start + inward * radius;
                let arc = radius * turn;
                let q_end = q1.slerp(&next.1, b / out.norm());
                marks[i + 1] = s + arc / 2.0;
                push(
                    &mut pieces,
                    &mut s,
                    Shape::Arc {
                        centre,
                        radius,
                        e1: (start - centre) / radius,
                        e2: u,
                    },
                    arc,
                    at((l - b) / l),
                    q_end,
                );
            } else {
                marks[i + 1] = s;
            }
        }
        let length = s;
        if pieces.is_empty() {
            // A move that goes nowhere: one empty piece at the first vertex.
            let (p, q) = vertices
                .first()
                .copied()
                .unwrap_or((Vec3::zeros(), UnitQuaternion::identity()));
            pieces.push(Piece {
                shape: Shape::Line {
                    from: p,
                    dir: Vec3::zeros(),
                    c: 0.0,
                },
                s0: 0.0,
                length: 0.0,
                rot_from: q,
                rot_to: q,
            });
        }
        (Path { pieces, length }, marks, reversals)
    }
}

/// A stroke or a travel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MoveKind {
    /// Pen down.
    Stroke,
    /// Pen up.
    Travel,
}

/// Where a waypoint of the plan lies on a move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaypointMark {
    /// The waypoint's index in the plan.
    pub index: usize,
    /// Its parameter on the move's path, m.
    pub s: f64,
    /// When the move passes it, s from the move's start.
    pub t_secs: f64,
}

/// A move's time parametrisation: `ṡ` at grid points, constant `s̈` between them.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    s: Vec<f64>,
    /// `ṡ` at the grid points, m/s.
    v: Vec<f64>,
    /// The time at each grid point, s.
    t: Vec<f64>,
}

impl Profile {
    /// The move's duration, s.
    pub fn duration_secs(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// `(s, ṡ, s̈)` at time `t` (clamped), starting the search at interval `hint`; returns the
    /// interval found.
    fn at(&self, t: f64, hint: usize) -> ((f64, f64, f64), usize) {
        let n = self.t.len();
        if n < 2 {
            return ((self.s.first().copied().unwrap_or(0.0), 0.0, 0.0), 0);
        }
        let t = t.clamp(0.0, self.duration_secs());
        let mut i = hint.min(n - 2);
        while i + 2 < n && t > self.t[i + 1] {
            i += 1;
        }
        while i > 0 && t < self.t[i] {
            i -= 1;
        }
        let ds = self.s[i + 1] - self.s[i];
        let tau = (t - self.t[i]).max(0.0);
        let span = self.t[i + 1] - self.t[i];
        if ds > 0.0 && self.v[i] == 0.0 && self.v[i + 1] == 0.0 && span > 0.0 {
            // An interval between two stops (integrate gives it the time of a rest-to-rest
            // move): speed up over its first half, brake over its second.
            let a = 4.0 * ds / (span * span);
            let half = span / 2.0;
            return if tau <= half {
                ((self.s[i] + 0.5 * a * tau * tau, a * tau, a), i)
            } else {
                let r = (span - tau).max(0.0);
                ((self.s[i + 1] - 0.5 * a * r * r, a * r, -a), i)
            };
        }
        let accel = if ds > 0.0 {
            (self.v[i + 1].powi(2) - self.v[i].powi(2)) / (2.0 * ds)
        } else {
            0.0
        };
        let v = (self.v[i] + accel * tau).max(0.0);
        let s = (self.s[i] + self.v[i] * tau + 0.5 * accel * tau * tau).min(self.s[i + 1]);
        ((s, v, accel), i)
    }
}

/// One move, parametrised.
#[derive(Clone, Debug, PartialEq)]
pub struct Move {
    /// Stroke or travel.
    pub kind: MoveKind,
    /// The path.
    pub path: Path,
    /// The time parametrisation.
    pub profile: Profile,
    /// The plan's waypoints on this move, in order (its first is where it starts, unless it
    /// is the move after another, whose last waypoint it shares).
    pub waypoints: Vec<WaypointMark>,
    /// The duration under the full limits on the same grid (the time-optimal bound), s.
    pub time_optimal_secs: f64,
    /// The joints at the end, rad.
    pub q_end: JointVector,
}

/// The reference at one instant.
#[derive(Clone, Copy, Debug)]
pub struct Reference {
    /// The pen pose in `base`.
    pub pose: Pose<Base, Tcp>,
    /// The pen's linear velocity in `base`, m/s.
    pub velocity: Vec3,
    /// The pen's angular velocity in `base`, rad/s.
    pub angular_velocity: Vec3,
}

/// Samples a move's reference in time order (keeps its place on the path and the profile).
#[derive(Clone, Debug)]
pub struct Sampler<'a> {
    mv: &'a Move,
    piece: usize,
    interval: usize,
}

impl<'a> Sampler<'a> {
    /// A sampler from the start of `mv`.
    pub fn new(mv: &'a Move) -> Self {
        Self {
            mv,
            piece: 0,
            interval: 0,
        }
    }

    /// The reference at `t` s from the move's start.
    pub fn at(&mut self, t: f64) -> Reference {
        let ((s, v, _), interval) = self.mv.profile.at(t, self.interval);
        self.interval = interval;
        let (p, piece) = self.mv.path.at_hinted(s, self.piece);
        self.piece = piece;
        Reference {
            pose: p.pose,
            velocity: p.tangent * v,
            angular_velocity: p.angular * v,
        }
    }
}

/// Every move of a plan, parametrised, and what the preflight learned on the way.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The moves, in order.
    pub moves: Vec<Move>,
    /// How many grid points were checked.
    pub grid_points: usize,
    /// The smallest `|det J_b|` over them.
    pub min_abs_det_jb: f64,
}

impl Trajectory {
    /// The planned drawing time, s.
    pub fn duration_secs(&self) -> f64 {
        self.moves.iter().map(|m| m.profile.duration_secs()).sum()
    }

    /// The time-optimal bound of the same paths under the full limits, s.
    pub fn time_optimal_secs(&self) -> f64 {
        self.moves.iter().map(|m| m.time_optimal_secs).sum()
    }
}

/// The vertices of one move: positions, orientations, and the plan waypoint each vertex is
/// (if any).
struct MoveVertices {
    kind: MoveKind,
    vertices: Vec<(Vec3, UnitQuaternion<f64>)>,
    waypoint_of: Vec<Option<usize>>,
}

/// The plan's legs grouped into moves (see the module docs), from the pen at `here`.
fn group(plan: &Plan, here: &Pose<Base, Tcp>) -> Vec<MoveVertices> {
    let quat =
        |i: usize| UnitQuaternion::from_rotation_matrix(plan.waypoints[i].base_from_tcp.rotation());
    let pos = |i: usize| plan.waypoints[i].base_from_tcp.translation();
    let mut moves: Vec<MoveVertices> = Vec::new();
    let Some(first) = plan.waypoints.first() else {
        return moves;
    };
    // Where the robot stands, when it is not the first waypoint: a travel there first.
    let start = UnitQuaternion::from_rotation_matrix(here.rotation());
    let off_m = (here.translation() - first.base_from_tcp.translation()).norm();
    if off_m > 1e-9 || start.angle_to(&quat(0)) > 1e-9 {
        moves.push(MoveVertices {
            kind: MoveKind::Travel,
            vertices: vec![(here.translation(), start), (pos(0), quat(0))],
            waypoint_of: vec![None, Some(0)],
        });
    }
    for index in 1..plan.waypoints.len() {
        let kind = match plan.leg_kind(index) {
            LegKind::Stroke => MoveKind::Stroke,
            LegKind::Travel => MoveKind::Travel,
        };
        let continues = moves.last().is_some_and(|m| m.kind == kind);
        if !continues {
            moves.push(MoveVertices {
                kind,
                vertices: vec![(pos(index - 1), quat(index - 1))],
                waypoint_of: vec![Some(index - 1)],
            });
        }
        let Some(m) = moves.last_mut() else {
            continue;
        };
        if kind == MoveKind::Travel {
            // The leg's corners: lift first, lower last (as Plan::leg_targets).
            let corners = plan.travel_corners(index);
            let (q0, q1) = (quat(index - 1), quat(index));
            let total: f64 = corners.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            let mut travelled = 0.0;
            for k in 1..corners.len().saturating_sub(1) {
                travelled += (corners[k] - corners[k - 1]).norm();
                let frac = if total > 0.0 { travelled / total } else { 1.0 };
                m.vertices.push((corners[k], q0.slerp(&q1, frac)));
                m.waypoint_of.push(None);
            }
        }
        m.vertices.push((pos(index), quat(index)));
        m.waypoint_of.push(Some(index));
    }
    moves
}

/// Where a grid point lies on a path's pieces.
#[derive(Clone, Copy, Debug)]
struct GridTag {
    /// The piece the point is evaluated on (the later one at a boundary).
    piece: usize,
    /// The offset into that piece, m.
    sigma: f64,
    /// At a boundary: the piece that ends at the point.
    ends: Option<usize>,
}

/// What the limits ask at one grid point: the pen's `|p'|` and curvature, and `q'`, `q''`
/// — on both sides at a boundary between pieces, where `q''` jumps with the curvature.
#[derive(Clone, Copy, Debug)]
struct Constraint {
    /// `|p'|`.
    c: f64,
    /// Curvature, 1/m.
    kappa: f64,
    dq: JointVector,
    /// `q''` before and after the grid point (equal inside a piece).
    ddq: [JointVector; 2],
    /// The largest `x` the acceleration limits alone allow, at margin 1. Every acceleration
    /// constraint is homogeneous of degree one in `(s̈, ṡ²)`, so at margin `m` it is
    /// `m·accel_x`: one search serves every margin.
    accel_x: f64,
}

impl Constraint {
    /// The distinct `q''` (one inside a piece, two at a boundary).
    fn ddqs(&self) -> &[JointVector] {
        if self.ddq[0] == self.ddq[1] {
            &self.ddq[..1]
        } else {
            &self.ddq
        }
    }

    /// The `u = s̈` interval feasible at this grid point with `x = ṡ²`, or `None`.
    fn interval(&self, x: f64, lim: &Scaled) -> Option<(f64, f64)> {
        let mut lo = f64::NEG_INFINITY;
        let mut hi = f64::INFINITY;
        for ddq in self.ddqs() {
            for j in 0..6 {
                let (a, b) = (self.dq[j], ddq[j] * x);
                let amax = lim.joint_accel[j];
                if a.abs() < 1e-12 {
                    if b.abs() > amax {
                        return None;
                    }
                    continue;
                }
                let (l, h) = ((-amax - b) / a, (amax - b) / a);
                let (l, h) = if l <= h { (l, h) } else { (h, l) };
                lo = lo.max(l);
                hi = hi.min(h);
            }
        }
        if self.c > 0.0 {
            let centripetal = self.kappa * self.c * self.c * x;
            let room = lim.tcp_accel * lim.tcp_accel - centripetal * centripetal;
            if room < 0.0 {
                return None;
            }
            let tangential = room.sqrt() / self.c;
            lo = lo.max(-tangential);
            hi = hi.min(tangential);
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// The largest fraction of a speed limit of `lim` the pen or a joint reaches at `ṡ`.
    fn speed_fraction(&self, s_dot: f64, lim: &Scaled) -> f64 {
        let mut f = self.c * s_dot / lim.tcp_speed;
        for j in 0..6 {
            f = f.max(self.dq[j].abs() * s_dot / lim.joint_speed[j]);
        }
        f
    }

    /// The largest `x` the speed limits allow.
    fn speed_bound(&self, lim: &Scaled) -> f64 {
        let mut x = f64::INFINITY;
        if self.c > 0.0 {
            x = x.min((lim.tcp_speed / self.c).powi(2));
        }
        for j in 0..6 {
            if self.dq[j].abs() > 1e-12 {
                x = x.min((lim.joint_speed[j] / self.dq[j]).powi(2));
            }
        }
        x
    }

    /// The maximum velocity curve: the largest `x` the speed limits allow and with a
    /// feasible `u`.
    fn max_x(&self, lim: &Scaled) -> f64 {
        self.speed_bound(lim).min(lim.margin * self.accel_x)
    }

    /// The largest `x` with a feasible `u` under `lim`'s accelerations (at most 10⁶), in
    /// closed form. Each joint row `|a·u + b·x| ≤ A` bounds `u` between two lines in `x`,
    /// `l(x) ≤ u ≤ h(x)`; the pen's acceleration bounds `|u| ≤ w(x) = √(a² − (κc²x)²)/c`.
    /// Every such condition holds on an interval `[0, sᵢ]` (the feasible set is convex and
    /// holds `x = 0`), so the answer is the least `sᵢ`: of every pair `lᵢ ≤ hⱼ` (linear),
    /// every `lᵢ ≤ w` and `−w ≤ hⱼ` (quadratic), and `w` being defined.
    fn accel_bound(&self, lim: &Scaled) -> f64 {
        let mut best: f64 = 1e6;
        // The lines l and h: (value at 0, slope).
        let mut lows: [(f64, f64); 12] = [(0.0, 0.0); 12];
        let mut highs: [(f64, f64); 12] = [(0.0, 0.0); 12];
        let mut n = 0;
        for ddq in self.ddqs() {
            for j in 0..6 {
                let (a, b, amax) = (self.dq[j], ddq[j], lim.joint_accel[j]);
                if a.abs() < 1e-12 {
                    if b.abs() > 1e-12 {
                        best = best.min(amax / b.abs());
                    }
                    continue;
                }
                // u = (±A − b·x)/a.
                let (p1, p2, r) = (-amax / a, amax / a, -b / a);
                let (pl, ph) = if a > 0.0 { (p1, p2) } else { (p2, p1) };
                lows[n] = (pl, r);
                highs[n] = (ph, r);
                n += 1;
            }
        }
        let (lows, highs) = (&lows[..n], &highs[..n]);
        for &(pl, rl) in lows {
            for &(ph, rh) in highs {
                // (pl − ph) + (rl − rh)·x ≤ 0, with pl ≤ ph.
                if rl - rh > 0.0 {
                    best = best.min((ph - pl) / (rl - rh));
                }
            }
        }
        if self.c > 0.0 {
            let (c, amax) = (self.c, lim.tcp_accel);
            let k2 = (self.kappa * c) * (self.kappa * c);
            if self.kappa > 0.0 {
                best = best.min(amax / (self.kappa * c * c));
            }
            // m(x) = p + r·x ≤ w(x) for m = l and m = −h: m − w is convex and ≤ 0 at 0, so
            // where m ≤ 0 at the end of w's domain it holds all along; otherwise it ends
            // where m = w > 0, the quadratic's larger root.
            let x_w = if self.kappa > 0.0 {
                amax / (self.kappa * c * c)
            } else {
                f64::INFINITY
            };
            let mut under_w = |p: f64, r: f64| {
                if !x_w.is_finite() {
                    // No curvature: w = a/c, a linear condition (the quadratic would cancel
                    // catastrophically for a joint that hardly moves, |p| ~ 10⁹).
                    if r > 0.0 {
                        best = best.min(((amax / c - p) / r).max(0.0));
                    }
                    return;
                }
                let at_end = p + r * x_w;
                if at_end <= 0.0 {
                    return;
                }
                // (r² + κ²c²)x² + 2pr·x + p² − a²/c² ≤ 0: its larger root.
                let (qa, qb, qc) = (r * r + k2, 2.0 * p * r, p * p - amax * amax / (c * c));
                if qa <= 0.0 {
                    return;
                }
                let disc = qb * qb - 4.0 * qa * qc;
                let root = if disc > 0.0 {
                    (-qb + disc.sqrt()) / (2.0 * qa)
                } else {
                    0.0
                };
                best = best.min(root.max(0.0));
            };
            for &(p, r) in lows {
                under_w(p, r);
            }
            for &(p, r) in highs {
                under_w(-p, -r);
            }
        }
        best.max(0.0)
    }
}

/// The limits times a margin.
#[derive(Clone, Copy, Debug)]
struct Scaled {
    joint_speed: [f64; 6],
    joint_accel: [f64; 6],
    tcp_speed: f64,
    tcp_accel: f64,
    /// The fraction of the limits.
    margin: f64,
}

impl Scaled {
    fn new(l: &MotionLimits, margin: f64) -> Self {
        Self {
            margin,
            joint_speed: l.joint_speed_rad_per_s.map(|v| v * margin),
            joint_accel: l.joint_accel_rad_per_s2.map(|v| v * margin),
            tcp_speed: l.tcp_speed_m_per_s * margin,
            tcp_accel: l.tcp_accel_m_per_s2 * margin,
        }
    }
}

/// One interval of the grid, from point `k` to `k + 1`, `ds` long: the values `y = ṡ²` at
/// `k + 1` that a step from `x = ṡ²` at `k` can reach with the constant `u = (y − x)/(2·ds)`
/// feasible at *both* ends (TOPP-RA's first-order interpolation scheme). Every joint row
/// `|p·y + q·x| ≤ A` (an end's `q'·u + q''·ṡ²`, in `x` and `y`) is kept as `(1/p, q)`, so that
/// each of the many evaluations a search makes is a few multiplications.
#[derive(Clone, Debug)]
struct Step {
    /// `(1/p, q, joint)`; `1/p = 0` marks a row with `p = 0` (a bound on `x` alone).
    rows: Vec<(f64, f64, usize)>,
    /// `k = 1/(2·ds)`.
    k: f64,
    /// The pen at the two ends: `(|p'|, κ)`.
    a: (f64, f64),
    b: (f64, f64),
}

impl Step {
    fn new(a: &Constraint, b: &Constraint, ds: f64) -> Self {
        let k = 1.0 / (2.0 * ds);
        let mut rows = Vec::with_capacity(24);
        let mut row = |p: f64, q: f64, j: usize| {
            let inv = if p.abs() < 1e-12 { 0.0 } else { 1.0 / p };
            rows.push((inv, q, j));
        };
        for j in 0..6 {
            // q'_k·u + q''_k·x, with u = (y − x)·k.
            for ddq in a.ddqs() {
                row(a.dq[j] * k, ddq[j] - a.dq[j] * k, j);
            }
            // q'_{k+1}·u + q''_{k+1}·y.
            for ddq in b.ddqs() {
                row(b.dq[j] * k + ddq[j], -b.dq[j] * k, j);
            }
        }
        Self {
            rows,
            k,
            a: (a.c, a.kappa),
            b: (b.c, b.kappa),
        }
    }

    /// The feasible `y` from `x`, or `None`.
    fn interval(&self, x: f64, lim: &Scaled) -> Option<(f64, f64)> {
        self.bounds(x, lim).filter(|(lo, hi)| lo <= hi)
    }

    /// [`Step::interval`]'s bounds before they are checked to overlap (`lo > hi` where the
    /// step is infeasible: by how much is the search's measure); `None` where a single
    /// constraint allows no `y` at all.
    fn bounds(&self, x: f64, lim: &Scaled) -> Option<(f64, f64)> {
        let mut lo = 0.0_f64;
        let mut hi = f64::INFINITY;
        for &(inv, q, j) in &self.rows {
            let amax = lim.joint_accel[j];
            let t = q * x;
            if inv == 0.0 {
                if t.abs() > amax {
                    return None;
                }
                continue;
            }
            let (l, h) = ((-amax - t) * inv, (amax - t) * inv);
            let (l, h) = if inv > 0.0 { (l, h) } else { (h, l) };
            lo = lo.max(l);
            hi = hi.min(h);
        }
        let amax = lim.tcp_accel;
        let k = self.k;
        let (c, kappa) = self.a;
        if c > 0.0 {
            let centripetal = kappa * c * c * x;
            let room = amax * amax - centripetal * centripetal;
            if room < 0.0 {
                return None;
            }
            let w = room.sqrt() / c;
            lo = lo.max(x - w / k);
            hi = hi.min(x + w / k);
        }
        let (c, kappa) = self.b;
        if c > 0.0 {
            // c²(y − x)²k² + (κc²)²y² ≤ a²: a quadratic in y.
            let (c2, kc2) = (c * c, kappa * c * c);
            let qa = c2 * k * k + kc2 * kc2;
            let qb = -2.0 * x * c2 * k * k;
            let qc = x * x * c2 * k * k - amax * amax;
            let disc = qb * qb - 4.0 * qa * qc;
            if disc < 0.0 {
                return None;
            }
            let root = disc.sqrt();
            lo = lo.max((-qb - root) / (2.0 * qa));
            hi = hi.min((-qb + root) / (2.0 * qa));
        }
        Some((lo, hi))
    }
}

/// The largest `x` in `[good, bad]` with `g(x) ≤ 0`, to a part in 10³ (of ṡ²: 5·10⁻⁴ of the speed; the answer is always a feasible value), for a convex `g`
/// with `g(good) ≤ 0 < g(bad)` (`+∞` where undefined): the Illinois variant of regula falsi,
/// halving the bracket instead where `g` is infinite.
fn convex_root(g: impl Fn(f64) -> f64, good: (f64, f64), bad: (f64, f64)) -> f64 {
    let ((mut a, mut fa), (mut b, mut fb)) = (good, bad);
    let mut kept_bad = 0;
    for _ in 0..200 {
        if b - a <= 1e-3 * b {
            break;
        }
        let mut c = if fb.is_finite() && fa.is_finite() && fb > fa {
            (a * fb - b * fa) / (fb - fa)
        } else {
            0.5 * (a + b)
        };
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let fc = g(c);
        if fc <= 0.0 {
            (a, fa) = (c, fc);
            kept_bad += 1;
            // The bad end stayed twice in a row: halve its value (Illinois).
            if kept_bad >= 2 && fb.is_finite() {
                fb *= 0.5;
            }
        } else {
            (b, fb) = (c, fc);
            kept_bad = 0;
        }
    }
    a
}

/// The strongest deceleration `|s̈|` the pen's acceleration allows at a grid point, m/s² of
/// path parameter (unbounded where the pen does not move).
fn brake_bound(c: &Constraint, lim: &Scaled) -> f64 {
    if c.c > 0.0 {
        lim.tcp_accel / c.c
    } else {
        f64::INFINITY
    }
}

/// The fastest `ṡ` profile on a grid, rest to rest, and the times at the grid points:
/// the maximum velocity curve, then a backward pass (from rest at the end, the most `ṡ²` from
/// which each step can still reach what follows) and a forward pass (from rest at the start,
/// the most `ṡ²` each step can reach), every step feasible at both of its ends.
fn integrate(
    s: &[f64],
    cons: &[Constraint],
    steps: &[Step],
    stops: &[bool],
    lim: &Scaled,
) -> (Vec<f64>, Vec<f64>) {
    let n = s.len();
    let mvc: Vec<f64> = cons
        .iter()
        .zip(stops)
        .map(|(c, stop)| if *stop { 0.0 } else { c.max_x(lim) })
        .collect();
    let mut back = vec![0.0; n];
    for k in (0..n - 1).rev() {
        let ds = s[k + 1] - s[k];
        let limit = back[k + 1];
        // g(x) = lo(x) − min(hi(x), back[k+1]) over the next point's reachable `y`: feasible
        // where g ≤ 0. lo is convex in x and hi concave (the constraints are slabs and
        // ellipses in (x, y)), so g is convex and has one root above a feasible x.
        let step = &steps[k];
        let g = |x: f64| match step.bounds(x, lim) {
            Some((lo, hi)) => lo - hi.min(limit),
            None => f64::INFINITY,
        };
        let mut x = if k == 0 { 0.0 } else { mvc[k] };
        let gx = g(x);
        if gx > 0.0 {
            // The braking bound: no more than `back[k+1]` plus what the strongest
            // deceleration the pen allows takes off over `ds` (a bracket much tighter than
            // the maximum velocity curve where the pen brakes).
            let (mut good, mut bad) = ((0.0, g(0.0)), (x, gx));
            let probe = |at: f64, good: &mut (f64, f64), bad: &mut (f64, f64)| {
                if at > good.0 && at < bad.0 {
                    let value = g(at);
                    if value > 0.0 {
                        *bad = (at, value);
                    } else {
                        *good = (at, value);
                    }
                }
            };
            probe(
                limit + 2.0 * ds * brake_bound(&cons[k], lim),
                &mut good,
                &mut bad,
            );
            // The point the hardest braking at k + 1 comes from: within a part in a
            // thousand of the root where the constraints change little over one step.
            if let Some((lo, _)) = cons[k + 1].interval(limit, lim) {
                let guess = limit - 2.0 * ds * lo.min(0.0);
                probe(guess, &mut good, &mut bad);
                let side = if guess <= good.0 {
                    1.0 + 1e-3
                } else {
                    1.0 - 1e-3
                };
                probe(guess * side, &mut good, &mut bad);
            }
            x = convex_root(g, good, bad);
        }
        back[k] = x;
    }
    let mut fwd = vec![0.0; n];
    for k in 0..n - 1 {
        let ds = s[k + 1] - s[k];
        fwd[k + 1] = match steps[k].interval(fwd[k], lim) {
            Some((lo, hi)) if lo <= back[k + 1] => hi.min(back[k + 1]).max(0.0),
            // Not expected (the backward pass made every x up to `back` feasible): brake as
            // hard as the start of the step allows.
            _ => {
                let brake = cons[k].interval(fwd[k], lim).map_or(0.0, |(lo, _)| lo);
                (fwd[k] + 2.0 * ds * brake).clamp(0.0, back[k + 1])
            }
        };
    }
    let v: Vec<f64> = fwd.iter().map(|x| x.max(0.0).sqrt()).collect();
    let mut t = vec![0.0; n];
    for k in 0..n - 1 {
        let ds = s[k + 1] - s[k];
        let sum = v[k] + v[k + 1];
        // An interval between two stops (every other interval can speed up from rest) takes
        // the time of a rest-to-rest move at a tenth of the pen's acceleration, never no
        // time; `Profile::at` samples it so.
        t[k + 1] = t[k]
            + if sum > 0.0 {
                2.0 * ds / sum
            } else {
                2.0 * (ds / (0.1 * lim.tcp_accel)).sqrt()
            };
    }
    (v, t)
}

/// Why a plan cannot be made a trajectory, with the waypoint of the leg where it fails.
pub type TrajectoryError = PreflightError;

/// Parametrises every move of `plan` from `q_start` (rad), checking each grid point as the
/// preflight does: IK on one branch (no branch change with the pen down), `|det J_b|` at
/// least `det_margin`, and every move between grid points passing the safety gate at the
/// joint speed limit.
pub fn plan_trajectory(
    ctx: &StepContext<'_>,
    plan: &Plan,
    q_start: &JointVector,
    limits: &MotionLimits,
    options: &PathOptions,
    det_margin: f64,
) -> Result<Trajectory, TrajectoryError> {
    let mut trajectory = Trajectory {
        moves: Vec::new(),
        grid_points: 0,
        min_abs_det_jb: det_body_jacobian(ctx.model, q_start).abs(),
    };
    crate::driver::check_budget(
        ctx,
        plan,
        q_start,
        [options.stroke_grid_m, options.travel_grid_m],
        "grid points",
        options.max_grid_points,
    )?;
    let planned = Scaled::new(limits, options.margin);
    let full = Scaled::new(limits, 1.0);
    let here = urdraw_kin::fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q_start);
    // The moves are sampled here, in order (each starts where the last one's joints
    // ended), and profiled on every core as they come: a bounded queue keeps at most a few
    // sampled moves waiting.
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    // Moves go in bundles of about `BUNDLE_POINTS` grid points (a dot of a picture is a few
    // dozen): fewer hand-overs between threads.
    const BUNDLE_POINTS: usize = 4096;
    type Bundle = (usize, Vec<Sampled>);
    let (work_tx, work_rx) = std::sync::mpsc::sync_channel::<Bundle>(2 * workers);
    let work_rx = std::sync::Mutex::new(work_rx);
    let (done_tx, done_rx) =
        std::sync::mpsc::channel::<(usize, Vec<Result<Move, TrajectoryError>>)>();
    let mut sampled_moves = 0usize;
    let mut bundle: Vec<Sampled> = Vec::new();
    let mut bundle_points = 0usize;
    let sampling = std::thread::scope(|scope| {
        for _ in 0..workers {
            let done_tx = done_tx.clone();
            let work_rx = &work_rx;
            let (planned, full) = (&planned, &full);
            scope.spawn(move || {
                loop {
                    let job = work_rx
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .recv();
                    let Ok((first, moves)) = job else {
                        break;
                    };
                    let profiled = moves
                        .into_iter()
                        .map(|m| profile_move(ctx, plan, m, planned, full, options))
                        .collect();
                    if done_tx.send((first, profiled)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(done_tx);
        // Hands a bundle on, numbered by its first move; false when the workers are gone.
        let mut send = |moves: Vec<Sampled>| {
            let first = sampled_moves;
            sampled_moves += moves.len();
            work_tx.send((first, moves)).is_ok()
        };
        let result = sample_moves(
            ctx,
            plan,
            &here,
            q_start,
            limits,
            options,
            det_margin,
            &mut trajectory,
            &mut |sampled| {
                bundle_points += sampled.s_grid.len();
                bundle.push(sampled);
                if bundle_points < BUNDLE_POINTS {
                    return true;
                }
                bundle_points = 0;
                send(std::mem::take(&mut bundle))
            },
        );
        if !bundle.is_empty() {
            send(bundle);
        }
        drop(work_tx);
        result
    });
    let mut profiled: Vec<Option<Result<Move, TrajectoryError>>> =
        (0..sampled_moves).map(|_| None).collect();
    for (first, results) in done_rx {
        for (i, result) in results.into_iter().enumerate() {
            if let Some(slot) = profiled.get_mut(first + i) {
                *slot = Some(result);
            }
        }
    }
    // The first failure in plan order: a profile's before a later move's sampling.
    for result in profiled {
        match result {
            Some(Ok(mv)) => trajectory.moves.push(mv),
            Some(Err(e)) => return Err(e),
            None => break,
        }
    }
    sampling?;
    Ok(trajectory)
}

/// Samples every move of `plan` on its grid from `q_start`, with the preflight's checks,
/// handing each to `emit` in order (which says whether to go on).
#[allow(clippy::too_many_arguments)]
fn sample_moves(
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
        let mut points: Vec<PathPoint> = Vec::with_capacity(n);
        let mut branch: Branch = ik::branch_of(ctx.model, &q);
        let mut q_prev = q;
        for (k, &s) in s_grid.iter().enumerate() {
            let tag = &tags[k];
            let p = path.pieces[tag.piece].at(tag.sigma);
            let solutions = ik::ik_tcp(ctx.model, ctx.tool0_from_tcp, &p.pose, &q_prev);
            if solutions.is_empty() {
                return Err(fail_at(s, ControlError::Unreachable.into()));
            }
            let Some((q_next, b)) =
                ik::select_nearest(&solutions, &q_prev, &ctx.safety.config().limits, |_| true)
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
            points.push(p);
        }
        // The moves between grid points, at no more than the joint speed limit. No body
        // moves further than `travel` (the joints' turns times the arm's reach) between two
        // grid points, so every point of the move is within `travel/2` of an end: with both
        // ends at least that far inside the box (and within the joint limits, which IK
        // kept) the move is safe. Nearer the box, the move is checked along its path.
        let lever = ctx.model.reach_m() + ctx.tool0_from_tcp.translation().norm();
        let margin = |q: &JointVector| ctx.safety.box_margin_m(ctx.model, ctx.tool0_from_tcp, q);
        let mut from = q;
        let mut margin_from = margin(&q);
        for (k, q_next) in qs.iter().enumerate() {
            let dq = q_next - from;
            let margin_next = margin(q_next);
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

/// A move's path sampled on its grid, with the joints there: what its profile needs.
struct Sampled {
    kind: MoveKind,
    waypoint_of: Vec<Option<usize>>,
    path: Path,
    marks: Vec<f64>,
    reversals: Vec<usize>,
    s_grid: Vec<f64>,
    tags: Vec<GridTag>,
    points: Vec<PathPoint>,
    qs: Vec<JointVector>,
    q_end: JointVector,
}

/// The waypoint whose leg contains parameter `s` of a move (the first mark at or after it).
fn leg_of(marks: &[f64], waypoint_of: &[Option<usize>], s: f64) -> usize {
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

/// One move's constraints along its grid and its time parametrisation: the planned profile
/// (at the margin, steady on a stroke when that costs little), the time-optimal bound, the
/// times its waypoints are passed.
fn profile_move(
    ctx: &StepContext<'_>,
    plan: &Plan,
    sampled: Sampled,
    planned: &Scaled,
    full: &Scaled,
    options: &PathOptions,
) -> Result<Move, TrajectoryError> {
    let Sampled {
        kind,
        waypoint_of,
        path,
        marks,
        reversals,
        s_grid,
        tags,
        points,
        qs,
        q_end,
    } = sampled;
    let n = s_grid.len();
    let fail = |s: f64, reason: PreflightReason| PreflightError {
        waypoint: plan.waypoints[leg_of(&marks, &waypoint_of, s)].name.clone(),
        reason,
    };
    // The path's own p' and curvature (the larger of the two pieces' at a boundary), and
    // q'(s) = J_b⁻¹·V_b and q''(s) = J_b⁻¹·(dV_b/ds − J̇_b·q'), V_b the pen's body twist per
    // unit of path — exact at every grid point, and on both sides of a boundary between
    // pieces, where the path's second derivative (and with it q'') jumps.
    let mut cons: Vec<Constraint> = Vec::with_capacity(n);
    for k in 0..n {
        let here = &points[k];
        let before = tags[k]
            .ends
            .map(|i| path.pieces[i].at(path.pieces[i].length));
        let derivatives = joint_derivatives(ctx, &qs[k], here, before.as_ref())
            .ok_or_else(|| fail(s_grid[k], ControlError::NotInvertible.into()))?;
        let mut constraint = Constraint {
            c: here.tangent.norm(),
            kappa: before.map_or(here.curvature, |b| here.curvature.max(b.curvature)),
            dq: derivatives.0,
            ddq: derivatives.1,
            accel_x: 0.0,
        };
        constraint.accel_x = constraint.accel_bound(full);
        cons.push(constraint);
    }
    let steps: Vec<Step> = (0..n.saturating_sub(1))
        .map(|k| Step::new(&cons[k], &cons[k + 1], s_grid[k + 1] - s_grid[k]))
        .collect();
    // The pen comes to rest where the path turns back on itself.
    let stops: Vec<bool> = {
        let mut stop = vec![false; n];
        for &vertex in &reversals {
            let s = marks[vertex];
            if let Some(k) = s_grid.iter().position(|g| (g - s).abs() < 1e-9) {
                stop[k] = true;
            }
        }
        stop
    };
    // The time-optimal profile under the full limits; the planned one is it slowed down in
    // time by λ (speeds over λ, accelerations over λ²): λ = 1/√m brings every acceleration
    // within the margin m, and λ = r/m every speed, r being the largest fraction of a speed
    // limit the optimal profile reaches. Where no speed limit binds this is exactly the
    // optimum at margin m (every acceleration constraint is homogeneous in (s̈, ṡ²)); where
    // one does, a little slower than it.
    let (mut v, mut t) = if n >= 2 {
        integrate(&s_grid, &cons, &steps, &stops, full)
    } else {
        (vec![0.0; n], vec![0.0; n])
    };
    let time_optimal_secs = t.last().copied().unwrap_or(0.0);
    let speed_fraction = (0..n)
        .map(|k| cons[k].speed_fraction(v[k], full))
        .fold(0.0, f64::max);
    let slow_down = (1.0 / planned.margin.sqrt()).max(speed_fraction / planned.margin);
    // The accelerations alone would allow the optimal profile at √m of its speed: what a
    // steady stroke may cruise at (its own pass then holds the speed limits).
    let accel_scaled: Vec<f64> = v.iter().map(|v| v * planned.margin.sqrt()).collect();
    v.iter_mut().for_each(|v| *v /= slow_down);
    t.iter_mut().for_each(|t| *t *= slow_down);
    // A steady stroke: the pen speed capped at the slowest the fastest profile goes in
    // the middle of the stroke, so that it speeds up before and slows after it only.
    if kind == MoveKind::Stroke && options.steady_fraction > 0.0 && n >= 2 {
        let f = options.steady_fraction.min(1.0);
        let (lo, hi) = (path.length * (1.0 - f) / 2.0, path.length * (1.0 + f) / 2.0);
        let cruise = (0..n)
            .filter(|&k| (lo..=hi).contains(&s_grid[k]))
            .map(|k| accel_scaled[k] * cons[k].c)
            .fold(f64::INFINITY, f64::min);
        // The cruise alone, over the middle, would take longer than the cost allows:
        // no need to try.
        let too_slow = f * path.length / cruise > options.steady_cost * time_optimal_secs;
        if cruise.is_finite() && cruise > 0.0 && !too_slow {
            let steady = Scaled {
                tcp_speed: planned.tcp_speed.min(cruise),
                ..*planned
            };
            let (v2, t2) = integrate(&s_grid, &cons, &steps, &stops, &steady);
            if t2[n - 1] <= options.steady_cost * time_optimal_secs {
                (v, t) = (v2, t2);
            }
        }
    }
    // Stretched in time to a whole number of ticks (speeds scale by 1/f, accelerations
    // by 1/f², f ≥ 1): every tick of the move is a whole control period, the last one
    // ends at rest at its end.
    let duration = t.last().copied().unwrap_or(0.0);
    if duration > 0.0 {
        let ticks = ((duration / options.tick_secs) * (1.0 - 1e-12))
            .ceil()
            .max(1.0);
        let f = ticks * options.tick_secs / duration;
        t.iter_mut().for_each(|t| *t *= f);
        v.iter_mut().for_each(|v| *v /= f);
        if let Some(last) = t.last_mut() {
            *last = ticks * options.tick_secs;
        }
    }
    let profile = Profile { s: s_grid, v, t };
    let mut waypoints = Vec::new();
    let mut interval = 0;
    for (vertex, w) in waypoint_of.iter().enumerate() {
        if let Some(index) = w {
            let s = marks[vertex];
            // The time the profile passes s.
            let t_secs = time_at(&profile, s, &mut interval);
            waypoints.push(WaypointMark {
                index: *index,
                s,
                t_secs,
            });
        }
    }
    Ok(Move {
        kind,
        path,
        profile,
        waypoints,
        time_optimal_secs,
        q_end,
    })
}

/// `q'` and `q''` (on the side of `before` and of `here`) at joints `q`, the pen at `here` on
/// the path (and, at a boundary between pieces, `before`: the same point as the end of the
/// previous piece; inside a piece the two `q''` are one).
fn joint_derivatives(
    ctx: &StepContext<'_>,
    q: &JointVector,
    here: &PathPoint,
    before: Option<&PathPoint>,
) -> Option<(JointVector, [JointVector; 2])> {
    use urdraw_kin::jacobian::fk_with_body_jacobian;
    let (pose, jb) = fk_with_body_jacobian(ctx.model, ctx.tool0_from_tcp, q);
    let rt = pose.rotation_matrix().transpose();
    let lu = jb.0.lu();
    let twist = |p: &PathPoint| {
        let (v, w) = (rt * p.tangent, rt * p.angular);
        nalgebra::Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
    };
    let dq = lu.solve(&twist(here))?;
    // J̇_b·q' by a finite difference along q'.
    let eps = 1e-6 / dq.amax().max(1.0);
    let (_, jb_ahead) = fk_with_body_jacobian(ctx.model, ctx.tool0_from_tcp, &(q + dq * eps));
    let jdot_dq = (jb_ahead.0 - jb.0) * dq / eps;
    let ddq = |p: &PathPoint| -> Option<JointVector> {
        // d/ds (Rᵀp') = Rᵀ(p'' − ω'×p'); d/ds (Rᵀω') = 0 (ω' is constant on a piece).
        let a = rt * (p.bend - p.angular.cross(&p.tangent));
        let rhs = nalgebra::Vector6::new(a.x, a.y, a.z, 0.0, 0.0, 0.0) - jdot_dq;
        lu.solve(&rhs)
    };
    let after = ddq(here)?;
    let before = match before {
        Some(p) => ddq(p)?,
        None => after,
    };
    Some((dq, [before, after]))
}

/// The time at which `profile` reaches parameter `s`.
fn time_at(profile: &Profile, s: f64, interval: &mut usize) -> f64 {
    let n = profile.s.len();
    if n < 2 {
        return 0.0;
    }
    while *interval + 2 < n && profile.s[*interval + 1] < s {
        *interval += 1;
    }
    let i = *interval;
    let (s0, s1) = (profile.s[i], profile.s[i + 1]);
    let ds = s1 - s0;
    if ds <= 0.0 || s <= s0 {
        return profile.t[i];
    }
    if s >= s1 {
        return profile.t[i + 1];
    }
    let (v0, v1) = (profile.v[i], profile.v[i + 1]);
    let a = (v1 * v1 - v0 * v0) / (2.0 * ds);
    let d = s - s0;
    let tau = if a.abs() < 1e-12 {
        if v0 > 0.0 { d / v0 } else { 0.0 }
    } else {
        ((v0 * v0 + 2.0 * a * d).max(0.0).sqrt() - v0) / a
    };
    profile.t[i] + tau
}

/// A rest-to-rest trapezoidal (or triangular) speed profile over `distance` under the speed
/// `v` and acceleration `a`, or over `duration_secs` when that is given (> 0: the top speed
/// then follows from it, as URScript's `t` overrides `v`; the acceleration grows if `a`
/// cannot fit the move in it). Point-to-point joint moves ([`joint_move`]) and the virtual
/// controller's `movej`/`movel` follow it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trapezoid {
    distance: f64,
    accel: f64,
    t_ramp: f64,
    /// How long the move takes, s.
    pub duration_secs: f64,
}

impl Trapezoid {
    /// The profile over `distance` (any unit) under the speed `v` and acceleration `a` (the
    /// same unit per s and s²), or taking `duration_secs` when that is positive.
    pub fn new(distance: f64, v: f64, a: f64, duration_secs: f64) -> Self {
        let distance = distance.abs();
        let (v, a) = (v.max(1e-9), a.max(1e-9));
        if distance == 0.0 {
            return Self {
                distance,
                accel: a,
                t_ramp: 0.0,
                duration_secs: duration_secs.max(0.0),
            };
        }
        if duration_secs > 0.0 {
            // Fixed duration T: ramps of t_r at a, cruise v = a·t_r with
            // v·(T − t_r) = distance; without a real root, the triangle at 4·d/T².
            let disc = duration_secs * duration_secs - 4.0 * distance / a;
            if disc >= 0.0 {
                let t_ramp = (duration_secs - disc.sqrt()) / 2.0;
                return Self {
                    distance,
                    accel: a,
                    t_ramp,
                    duration_secs,
                };
            }
            return Self {
                distance,
                accel: 4.0 * distance / (duration_secs * duration_secs),
                t_ramp: duration_secs / 2.0,
                duration_secs,
            };
        }
        let t_ramp = (v / a).min((distance / a).sqrt());
        let v_top = a * t_ramp;
        let duration_secs = 2.0 * t_ramp + (distance - v_top * t_ramp) / v_top;
        Self {
            distance,
            accel: a,
            t_ramp,
            duration_secs,
        }
    }

    /// The fraction of the distance covered at every control tick of `tick_secs`, time
    /// running `time_scale` as fast (a controller's speed slider): whole ticks, the last one
    /// ending the move.
    pub fn tick_fractions(&self, tick_secs: f64, time_scale: f64) -> impl Iterator<Item = f64> {
        let ticks = (self.duration_secs / time_scale / tick_secs - 1e-9)
            .ceil()
            .max(1.0) as u64;
        (1..=ticks).map(move |k| {
            if k == ticks {
                1.0
            } else {
                self.fraction_at((k as f64 * tick_secs * time_scale).min(self.duration_secs))
            }
        })
    }

    /// The fraction of the distance covered at `t` (0 to 1).
    pub fn fraction_at(&self, t: f64) -> f64 {
        if self.distance == 0.0 || self.duration_secs <= 0.0 {
            return 1.0;
        }
        let t = t.clamp(0.0, self.duration_secs);
        let v_top = self.accel * self.t_ramp;
        let covered = if t < self.t_ramp {
            0.5 * self.accel * t * t
        } else if t > self.duration_secs - self.t_ramp {
            let r = self.duration_secs - t;
            self.distance - 0.5 * self.accel * r * r
        } else {
            0.5 * self.accel * self.t_ramp * self.t_ramp + v_top * (t - self.t_ramp)
        };
        (covered / self.distance).clamp(0.0, 1.0)
    }
}

/// A rest-to-rest joint-space move from `q0` to `q1` (rad) along the straight line between
/// them, a [`Trapezoid`] under the joint speed and acceleration limits and, on the chord of
/// the pen between the two poses, the pen's; sampled at every `tick_secs`, the duration
/// stretched to a whole number of ticks (at least one). The original project's
/// point-to-point moves keep their joint-space path this way.
pub fn joint_move(
    ctx: &StepContext<'_>,
    q0: &JointVector,
    q1: &JointVector,
    limits: &MotionLimits,
    tick_secs: f64,
) -> Vec<JointVector> {
    let pen = |q: &JointVector| {
        urdraw_kin::fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q).translation()
    };
    let pen_chord_m = (pen(q1) - pen(q0)).norm();
    let dq = q1 - q0;
    // The line's parameter λ ∈ [0, 1]: its speed and acceleration bounds.
    let mut v_max = f64::INFINITY;
    let mut a_max = f64::INFINITY;
    for j in 0..6 {
        if dq[j].abs() > 0.0 {
            v_max = v_max.min(limits.joint_speed_rad_per_s[j] / dq[j].abs());
            a_max = a_max.min(limits.joint_accel_rad_per_s2[j] / dq[j].abs());
        }
    }
    if pen_chord_m > 0.0 {
        v_max = v_max.min(limits.tcp_speed_m_per_s / pen_chord_m);
        a_max = a_max.min(limits.tcp_accel_m_per_s2 / pen_chord_m);
    }
    if !(v_max.is_finite() && a_max.is_finite()) {
        return vec![*q1];
    }
    let profile = Trapezoid::new(1.0, v_max, a_max, 0.0);
    let ticks = ((profile.duration_secs / tick_secs) * (1.0 - 1e-12))
        .ceil()
        .max(1.0) as usize;
    // Stretched to whole ticks: speeds scale by f, accelerations by f².
    let f = profile.duration_secs / (ticks as f64 * tick_secs);
    (1..=ticks)
        .map(|k| {
            if k == ticks {
                *q1
            } else {
                q0 + dq * profile.fraction_at(k as f64 * tick_secs * f)
            }
        })
        .collect()
}
