//! A plan's legs as moves, and each move as a path of straight and circular pieces.

use nalgebra::UnitQuaternion;
use urdraw_kin::{Base, Pose, Tcp, Vec3};

use super::MoveKind;
use crate::plan::{LegKind, Plan};

/// The path parameter of a leg that only turns the pen, m per radian.
pub const ROTATION_LEVER_M: f64 = 0.1;

/// The shape of one piece of a path, in `base`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Shape {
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
pub(super) struct Piece {
    pub(super) shape: Shape,
    /// Start of the piece on the move's parameter, m.
    pub(super) s0: f64,
    /// Parameter length, m.
    pub(super) length: f64,
    pub(super) rot_from: UnitQuaternion<f64>,
    pub(super) rot_to: UnitQuaternion<f64>,
    /// `dω/ds` on the piece (constant), rad/m: worked out once, not at every point.
    angular: Vec3,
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
    pub(super) fn new(
        shape: Shape,
        s0: f64,
        length: f64,
        rot_from: UnitQuaternion<f64>,
        rot_to: UnitQuaternion<f64>,
    ) -> Self {
        let turn = rot_from.rotation_to(&rot_to).scaled_axis();
        let angular = if length > 0.0 {
            turn / length
        } else {
            Vec3::zeros()
        };
        Self {
            shape,
            s0,
            length,
            rot_from,
            rot_to,
            angular,
        }
    }

    // Always inlined: a point returned from a call was copied again where it was kept (a
    // copy of 176 bytes just written, which the CPU cannot forward from its stores).
    #[inline(always)]
    pub(super) fn at(&self, sigma: f64) -> PathPoint {
        let frac = if self.length > 0.0 {
            (sigma / self.length).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let rotation = self.rot_from.slerp(&self.rot_to, frac);
        let angular = self.angular;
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
    pub(super) pieces: Vec<Piece>,
    pub(super) length: f64,
}

impl Path {
    /// The parameter length, m.
    #[inline]
    pub fn length(&self) -> f64 {
        self.length
    }

    /// The piece containing `s` (the last one at the end).
    #[inline]
    pub(super) fn piece_index(&self, s: f64, hint: usize) -> usize {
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
    #[inline]
    pub fn at(&self, s: f64) -> PathPoint {
        self.at_hinted(s, 0).0
    }

    #[inline]
    pub(super) fn at_hinted(&self, s: f64, hint: usize) -> (PathPoint, usize) {
        let s = s.clamp(0.0, self.length);
        let i = self.piece_index(s, hint);
        let p = &self.pieces[i];
        (p.at(s - p.s0), i)
    }

    /// A path from `vertices` (positions in `base` and orientations), corners blended within
    /// `tolerance_m`; each returned `f64` is the parameter at which the path passes the
    /// vertex (the middle of its blend).
    pub(super) fn blended(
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
    pub(super) fn blended_distinct(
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
            pieces.push(Piece::new(shape, *s, length, r0, r1));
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
            let shape = Shape::Line {
                from: p,
                dir: Vec3::zeros(),
                c: 0.0,
            };
            pieces.push(Piece::new(shape, 0.0, 0.0, q, q));
        }
        (Path { pieces, length }, marks, reversals)
    }
}

/// The vertices of one move: positions, orientations, and the plan waypoint each vertex is
/// (if any).
pub(super) struct MoveVertices {
    pub(super) kind: MoveKind,
    pub(super) vertices: Vec<(Vec3, UnitQuaternion<f64>)>,
    pub(super) waypoint_of: Vec<Option<usize>>,
}

/// The plan's legs grouped into moves (see the module docs), from the pen at `here`.
pub(super) fn group(plan: &Plan, here: &Pose<Base, Tcp>) -> Vec<MoveVertices> {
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
        // A pen change ends the move that reaches it: the arm holds there at rest.
        let continues =
            moves.last().is_some_and(|m| m.kind == kind) && plan.pen_change_at(index - 1).is_none();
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
