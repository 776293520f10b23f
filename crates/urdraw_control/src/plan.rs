//! A drawing plan: named waypoints of the pen (TCP) in `base`, each on the board (pen down)
//! or above it, and the straight-line targets the controllers follow between them.
//!
//! A leg between two waypoints that are both on the board is a **stroke**: it leaves ink and
//! must be straight. Any other leg is **travel**. Travel that leaves the board lifts first
//! (straight up to the destination's height), then moves; travel that lands on the board
//! moves at its height first, then lowers (SPEC §6). Every leg is followed as a straight line
//! sampled at most `spacing_m` apart, so that no control method bows a stroke.

use nalgebra::UnitQuaternion;
use urdraw_kin::{Base, Pose, Tcp, Vec3};
pub use urdraw_robot::Board;

/// A named pose of the pen.
#[derive(Clone, Debug)]
pub struct Waypoint {
    /// The name reported in tables and logs (`start`, `middle_up`, …).
    pub name: String,
    /// The pen pose in `base`.
    pub base_from_tcp: Pose<Base, Tcp>,
    /// Whether the pen touches the board here.
    pub on_board: bool,
}

/// What to draw: waypoints in order, and the board they lie on.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The waypoints; the first is where the drawing starts.
    pub waypoints: Vec<Waypoint>,
    /// The board.
    pub board: Board,
}

/// A leg's kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LegKind {
    /// Pen down from board to board: ink, must be straight.
    Stroke,
    /// Anything else.
    Travel,
}

/// How legs are turned into targets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interpolation {
    /// Follow straight lines through intermediate targets (`false`: one target per
    /// waypoint, point-to-point as the original project did).
    pub straight: bool,
    /// Largest distance between consecutive targets, m.
    pub spacing_m: f64,
}

/// One target of a leg.
#[derive(Clone, Copy, Debug)]
pub struct Target {
    /// The pen pose to reach.
    pub base_from_tcp: Pose<Base, Tcp>,
    /// Whether this target ends the leg (it is the waypoint itself).
    pub is_waypoint: bool,
}

impl Plan {
    /// The kind of the leg that ends at waypoint `index` (the first waypoint's is travel).
    pub fn leg_kind(&self, index: usize) -> LegKind {
        if index > 0 && self.waypoints[index - 1].on_board && self.waypoints[index].on_board {
            LegKind::Stroke
        } else {
            LegKind::Travel
        }
    }

    /// The targets of the leg ending at waypoint `index`, from `from` (the pen pose where the
    /// leg starts), ending with the waypoint.
    pub fn leg_targets(
        &self,
        index: usize,
        from: &Pose<Base, Tcp>,
        interpolation: &Interpolation,
    ) -> Vec<Target> {
        let to = &self.waypoints[index];
        if !interpolation.straight || index == 0 {
            return vec![Target {
                base_from_tcp: to.base_from_tcp,
                is_waypoint: true,
            }];
        }
        // Corners: lift first, lower last, measured along the board normal.
        let normal = self.board.normal();
        let p0 = from.translation();
        let p1 = to.base_from_tcp.translation();
        let h0 = (p0 - self.board.base_from_board.translation()).dot(&normal);
        let h1 = (p1 - self.board.base_from_board.translation()).dot(&normal);
        let lateral = (p1 - p0) - normal * (h1 - h0);
        let mut corners: Vec<Vec3> = vec![p0];
        if lateral.norm() > 1e-9 && (h1 - h0).abs() > 1e-9 {
            if h1 > h0 {
                corners.push(p0 + normal * (h1 - h0)); // lift first
            } else {
                corners.push(p0 + lateral); // travel at height, then lower
            }
        }
        corners.push(p1);
        let q0 = UnitQuaternion::from_rotation_matrix(from.rotation());
        let q1 = UnitQuaternion::from_rotation_matrix(to.base_from_tcp.rotation());
        let total: f64 = corners.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let angle = q0.angle_to(&q1);
        let mut targets = Vec::new();
        let mut travelled = 0.0;
        for w in corners.windows(2) {
            let length = (w[1] - w[0]).norm();
            // Orientation turns in proportion to the distance travelled (at most 1° per
            // spacing when the leg has no length).
            let steps = ((length / interpolation.spacing_m).ceil() as usize)
                .max((angle / 1f64.to_radians()).ceil() as usize)
                .max(1);
            for k in 1..=steps {
                let s = k as f64 / steps as f64;
                let p = w[0] + (w[1] - w[0]) * s;
                let along = if total > 0.0 {
                    (travelled + length * s) / total
                } else {
                    s
                };
                let rotation = q0.slerp(&q1, along).to_rotation_matrix();
                targets.push(Target {
                    base_from_tcp: Pose::from_parts(p, rotation),
                    is_waypoint: false,
                });
            }
            travelled += length;
        }
        if let Some(last) = targets.last_mut() {
            *last = Target {
                base_from_tcp: to.base_from_tcp,
                is_waypoint: true,
            };
        }
        targets
    }
}

/// Where a drawing lies: the board, the pen's orientation while drawing, the lift.
#[derive(Clone, Copy, Debug)]
pub struct Placement {
    /// The board (strokes are in its x-y plane, metres).
    pub board: Board,
    /// The pen's orientation in `base` for every waypoint.
    pub pen_rotation: nalgebra::Rotation3<f64>,
    /// How high the pen travels above the board between strokes, m.
    pub pen_up_m: f64,
}

/// Why a board cannot be placed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlacementError {
    /// The taught points do not span a direction or a plane.
    #[error("the taught board points are degenerate: {0}")]
    Degenerate(String),
    /// The third point makes a board seen from below.
    #[error(
        "the taught board would face down: seen from above, the Y point lies to the right of the X direction; teach it on the left (the board's +y side)"
    )]
    FacesDown,
}

/// A board from taught points in `base` (m): `origin`, a point along its x axis, and
/// optionally a third point on its +y side (a tilted board). With two points the normal
/// is base z (the x direction is projected onto the horizontal). With three, the normal is
/// `x × y` as taught, so the drawing's +y points toward the third point; a board whose normal
/// would point down (seen from above, the third point lies to the right of the x direction)
/// is refused rather than turned over, since the pen comes from above.
pub fn board_from_points(
    origin: &Vec3,
    x_point: &Vec3,
    y_point: Option<&Vec3>,
) -> Result<Board, PlacementError> {
    let degenerate = |m: &str| PlacementError::Degenerate(m.to_string());
    let (x, z) = match y_point {
        None => {
            let mut d = x_point - origin;
            d.z = 0.0;
            let x = nalgebra::Unit::try_new(d, 1e-6)
                .ok_or_else(|| degenerate("the x point is (almost) straight above the origin"))?;
            (x.into_inner(), Vec3::z())
        }
        Some(p2) => {
            let x = nalgebra::Unit::try_new(x_point - origin, 1e-6)
                .ok_or_else(|| degenerate("the x point coincides with the origin"))?
                .into_inner();
            let n = nalgebra::Unit::try_new(x.cross(&(p2 - origin)), 1e-6)
                .ok_or_else(|| degenerate("the three points are (almost) on one line"))?
                .into_inner();
            if n.z < -1e-6 {
                return Err(PlacementError::FacesDown);
            }
            (x, n)
        }
    };
    let y = z.cross(&x);
    let rotation =
        nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
    Ok(Board {
        base_from_board: Pose::from_parts(*origin, rotation),
    })
}

/// The pen pointing straight into `board`: its z axis along the board's −z, its x along the
/// board's x.
pub fn pen_down_rotation(board: &Board) -> nalgebra::Rotation3<f64> {
    *board.base_from_board.rotation()
        * nalgebra::Rotation3::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI)
}

impl Placement {
    /// The pen pose at board point `(x, y)` (m), `height_m` above the board.
    pub fn pose_at(&self, xy: [f64; 2], height_m: f64) -> Pose<Base, Tcp> {
        let p = self.board.base_from_board
            * urdraw_kin::Point::<urdraw_kin::Board>::xyz(xy[0], xy[1], height_m);
        Pose::from_parts(p.coords, self.pen_rotation)
    }
}

/// A plan for strokes on a board: `start` (where the robot stands), then for each stroke the
/// point above its first point (`stroke K above`), its points (`stroke K point J`, pen down),
/// and finally the point above the last one (`end above`). Strokes with fewer than one point
/// are skipped. Stroke and point numbers are 1-based, as the user counts.
pub fn from_strokes(
    placement: &Placement,
    strokes: &[Vec<[f64; 2]>],
    start: &Pose<Base, Tcp>,
) -> Plan {
    let mut waypoints = vec![Waypoint {
        name: "start".to_string(),
        base_from_tcp: *start,
        on_board: false,
    }];
    let mut last: Option<[f64; 2]> = None;
    for (k, stroke) in strokes.iter().enumerate().filter(|(_, s)| !s.is_empty()) {
        waypoints.push(Waypoint {
            name: format!("stroke {} above", k + 1),
            base_from_tcp: placement.pose_at(stroke[0], placement.pen_up_m),
            on_board: false,
        });
        for (j, p) in stroke.iter().enumerate() {
            waypoints.push(Waypoint {
                name: format!("stroke {} point {}", k + 1, j + 1),
                base_from_tcp: placement.pose_at(*p, 0.0),
                on_board: true,
            });
        }
        last = stroke.last().copied();
    }
    if let Some(p) = last {
        waypoints.push(Waypoint {
            name: "end above".to_string(),
            base_from_tcp: placement.pose_at(p, placement.pen_up_m),
            on_board: false,
        });
    }
    Plan {
        waypoints,
        board: placement.board,
    }
}

/// The distance from `p` to the segment `[a, b]`, m.
pub fn distance_to_segment_m(p: &Vec3, a: &Vec3, b: &Vec3) -> f64 {
    let ab = b - a;
    let len_sq = ab.norm_squared();
    let s = if len_sq > 0.0 {
        ((p - a).dot(&ab) / len_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * s)).norm()
}
