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
    /// A drawing of several pens: which pen draws from which waypoint on, in plan order
    /// (empty: one pen, the only one there is).
    pub pens: Vec<PenSpan>,
}

/// One pen's turn in a plan of several: from waypoint `from_waypoint` on, until the next
/// span, the pen `pen` draws. A span that is a `change` is a pen change: the arm comes to
/// rest at `from_waypoint` and holds there while the pen is changed (the run asks its sink,
/// [`crate::EventSink::holding`], how long), then goes on.
#[derive(Clone, Debug, PartialEq)]
pub struct PenSpan {
    /// The waypoint the pen starts at (index into the plan's waypoints).
    pub from_waypoint: usize,
    /// The pen: its index among the drawing's pens (0-based, in the source's order).
    pub pen: usize,
    /// Its colour, `#rrggbb`: the ink's colour where a run is shown.
    pub colour: String,
    /// How the operator is told which pen it is: `pen 2 of 3 (#d62728)`.
    pub label: String,
    /// Whether the arm stops for the pen to be changed (not for the pen a drawing starts
    /// with).
    pub change: bool,
}

impl PenSpan {
    /// What a pen change says: `pen 2 of 3 (#d62728): change the pen`.
    pub fn change_text(&self) -> String {
        format!("{}: change the pen", self.label)
    }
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
pub enum Interpolation {
    /// Follow each leg as straight lines (lift first, lower last) through targets at most
    /// `spacing_m` apart: what urdraw does, so that no method bows a stroke.
    Straight {
        /// Largest distance between consecutive targets, m.
        spacing_m: f64,
    },
    /// One target per waypoint, point to point, as the original project did: IK then moves
    /// in joint space, RR and JT regulate straight to the waypoint.
    PointToPoint,
    /// A path through the legs' corners, blended within `corner_tolerance_m` pen down,
    /// time-parametrised under the working limits and tracked at every control tick
    /// ([`crate::trajectory`], [`crate::tracking`]): urdraw's default.
    Tracked {
        /// How far a blended pen-down corner may pass from its vertex, m.
        corner_tolerance_m: f64,
    },
}

impl Interpolation {
    /// The motion's name as `--motion` and summary.json's `setup.limits.motion` spell it:
    /// `tracked`, `straight` or `point-to-point`.
    pub fn name(&self) -> &'static str {
        match self {
            Interpolation::Tracked { .. } => "tracked",
            Interpolation::Straight { .. } => "straight",
            Interpolation::PointToPoint => "point-to-point",
        }
    }
}

impl Plan {
    /// The pen change at waypoint `index`, if the arm stops there for one.
    pub fn pen_change_at(&self, index: usize) -> Option<&PenSpan> {
        self.pens
            .iter()
            .find(|p| p.from_waypoint == index && p.change)
    }

    /// The span of the pen that draws at waypoint `index` (the last that starts at or before
    /// it), if the plan has pens.
    pub fn pen_at(&self, index: usize) -> Option<&PenSpan> {
        self.pens.iter().rev().find(|p| p.from_waypoint <= index)
    }

    /// The kind of the leg that ends at waypoint `index`: a stroke when it and the waypoint
    /// before it are both on the board, travel otherwise (the first waypoint's leg, and any
    /// index past the end, are travel).
    pub fn leg_kind(&self, index: usize) -> LegKind {
        let on_board = |i: usize| self.waypoints.get(i).is_some_and(|w| w.on_board);
        if index > 0 && on_board(index - 1) && on_board(index) {
            LegKind::Stroke
        } else {
            LegKind::Travel
        }
    }

    /// About how many points a walk of the whole plan from `from` makes, spaced `down_m` on
    /// strokes and `up_m` elsewhere (by chord lengths, one more per leg; a leg's detour or a
    /// grid's minimum per piece adds a few), without allocating: what a preflight or a
    /// parametrisation checks against its budget before it samples.
    pub fn point_estimate(&self, from: &Pose<Base, Tcp>, down_m: f64, up_m: f64) -> f64 {
        let mut previous = from.translation();
        let mut total = 0.0;
        for (index, w) in self.waypoints.iter().enumerate() {
            let here = w.base_from_tcp.translation();
            let spacing = match self.leg_kind(index) {
                LegKind::Stroke => down_m,
                LegKind::Travel => up_m,
            };
            total += ((here - previous).norm() / spacing).ceil() + 1.0;
            previous = here;
        }
        total
    }

    /// The targets (pen poses in `base`) of the leg ending at waypoint `index`, from `from`
    /// (the pen pose where the leg starts), ending with the waypoint itself. The first
    /// waypoint's leg and point-to-point legs are that one target; an index past the end has
    /// none.
    pub fn leg_targets(
        &self,
        index: usize,
        from: &Pose<Base, Tcp>,
        interpolation: &Interpolation,
    ) -> Vec<Pose<Base, Tcp>> {
        let Some(to) = self.waypoints.get(index) else {
            return Vec::new();
        };
        let spacing_m = match interpolation {
            _ if index == 0 => return vec![to.base_from_tcp],
            Interpolation::Straight { spacing_m } => *spacing_m,
            // A tracked path's vertices: the leg's corners alone.
            Interpolation::Tracked { .. } => f64::INFINITY,
            Interpolation::PointToPoint => return vec![to.base_from_tcp],
        };
        let p0 = from.translation();
        // A stroke is straight from point to point, also where a height map makes its ends'
        // heights differ; travel lifts first and lowers last.
        let corners = if self.leg_kind(index) == LegKind::Stroke {
            vec![p0, to.base_from_tcp.translation()]
        } else {
            self.corners(&p0, &to.base_from_tcp.translation())
        };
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
            let steps = ((length / spacing_m).ceil() as usize)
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
                targets.push(Pose::from_parts(p, rotation));
            }
            travelled += length;
        }
        if let Some(last) = targets.last_mut() {
            *last = to.base_from_tcp;
        }
        targets
    }

    /// The corners of a leg from `p0` to `p1` (m, `base`), ends included: a leg that rises
    /// lifts first (straight up to the destination's height, along the board's normal), then
    /// moves; a leg that descends moves at its height first, then lowers.
    pub fn corners(&self, p0: &Vec3, p1: &Vec3) -> Vec<Vec3> {
        let normal = self.board.normal();
        let h0 = (p0 - self.board.base_from_board.translation()).dot(&normal);
        let h1 = (p1 - self.board.base_from_board.translation()).dot(&normal);
        let lateral = (p1 - p0) - normal * (h1 - h0);
        let mut corners: Vec<Vec3> = vec![*p0];
        if lateral.norm() > 1e-9 && (h1 - h0).abs() > 1e-9 {
            if h1 > h0 {
                corners.push(p0 + normal * (h1 - h0)); // lift first
            } else {
                corners.push(p0 + lateral); // travel at height, then lower
            }
        }
        corners.push(*p1);
        corners
    }

    /// The corners of the leg ending at waypoint `index` (see [`Plan::corners`]; just the
    /// waypoint for the first, none past the end).
    pub fn travel_corners(&self, index: usize) -> Vec<Vec3> {
        match (
            index.checked_sub(1).and_then(|i| self.waypoints.get(i)),
            self.waypoints.get(index),
        ) {
            (Some(a), Some(b)) => self.corners(
                &a.base_from_tcp.translation(),
                &b.base_from_tcp.translation(),
            ),
            (None, Some(b)) => vec![b.base_from_tcp.translation()],
            _ => Vec::new(),
        }
    }

    /// `pose` moved `height_m` along the board's normal (away from the board), orientation
    /// kept.
    pub fn lifted(&self, pose: &Pose<Base, Tcp>, height_m: f64) -> Pose<Base, Tcp> {
        lifted(&self.board, pose, height_m)
    }
}

/// Where `pose`'s origin lies on `board`, `(x, y)` in m (projected along its normal).
pub fn on_board(board: &Board, pose: &Pose<Base, Tcp>) -> [f64; 2] {
    let p = board.to_board(&pose.origin()).coords;
    [p.x, p.y]
}

/// `pose` moved `height_m` along `board`'s normal, orientation kept.
pub fn lifted(board: &Board, pose: &Pose<Base, Tcp>, height_m: f64) -> Pose<Base, Tcp> {
    Pose::from_parts(
        pose.translation() + board.normal() * height_m,
        *pose.rotation(),
    )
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
    /// A calibrated surface's height over the board plane (`urdraw calibrate board`): every
    /// waypoint follows it, pen down and up, and pen-down segments are split to at most
    /// [`HEIGHT_MAP_SPACING_M`] so that they follow it between the points too.
    pub height_map: Option<HeightMap>,
}

/// The height of a surface over a plane: `c0 + c1 x + c2 y + c3 x² + c4 x y + c5 y²` at plane
/// coordinates (x, y), m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeightMap {
    /// The coefficients, m and 1/m.
    pub coefficients: [f64; 6],
}

impl HeightMap {
    /// The height at plane coordinates (x, y), m.
    pub fn height_m(&self, x: f64, y: f64) -> f64 {
        let c = &self.coefficients;
        c[0] + c[1] * x + c[2] * y + c[3] * x * x + c[4] * x * y + c[5] * y * y
    }
}

/// The longest pen-down segment on a board with a height map, m: a 1.5 mm bow over 100 mm
/// sags 4 µm from a 5 mm chord.
pub const HEIGHT_MAP_SPACING_M: f64 = 0.005;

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

/// The board through 2 or 3 taught points ([`board_from_points`]: origin, x point, and the
/// y point of a tilted board).
pub fn board_through(points: &[Vec3]) -> Result<Board, PlacementError> {
    match points {
        [o, x] => board_from_points(o, x, None),
        [o, x, y] => board_from_points(o, x, Some(y)),
        _ => Err(PlacementError::Degenerate(format!(
            "2 or 3 points are needed, got {}",
            points.len()
        ))),
    }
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
    /// The pen pose at board point `(x, y)` (m), `height_m` above the board (above the
    /// height map's surface, when there is one).
    pub fn pose_at(&self, xy: [f64; 2], height_m: f64) -> Pose<Base, Tcp> {
        let surface = self.height_map.map_or(0.0, |m| m.height_m(xy[0], xy[1]));
        let p = self.board.base_from_board
            * urdraw_kin::Point::<urdraw_kin::Board>::xyz(xy[0], xy[1], height_m + surface);
        Pose::from_parts(p.coords, self.pen_rotation)
    }

    /// `stroke`'s points, with points added between those more than
    /// [`HEIGHT_MAP_SPACING_M`] apart when there is a height map.
    fn followed(&self, stroke: &[[f64; 2]]) -> Vec<[f64; 2]> {
        if self.height_map.is_none() {
            return stroke.to_vec();
        }
        let mut out = Vec::with_capacity(stroke.len());
        for (i, p) in stroke.iter().enumerate() {
            if let Some(prev) = i.checked_sub(1).map(|j| stroke[j]) {
                let length = (p[0] - prev[0]).hypot(p[1] - prev[1]);
                // Bounded: strokes lie on a board under 2 m, so at most 400 pieces.
                let pieces = (length / HEIGHT_MAP_SPACING_M).ceil().clamp(1.0, 400.0) as usize;
                for k in 1..pieces {
                    let u = k as f64 / pieces as f64;
                    out.push([
                        prev[0] + (p[0] - prev[0]) * u,
                        prev[1] + (p[1] - prev[1]) * u,
                    ]);
                }
            }
            out.push(*p);
        }
        out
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
    from_strokes_via(placement, strokes, start, Vec::new()).0
}

/// [`from_strokes`] with stops on the way: before stroke `k` (0-based) of each `(k,
/// waypoint)` of `stops` (in stroke order), the pen travels to `waypoint` (in the air)
/// first; stops after the last stroke are left out. Returns the plan and the index in it of
/// each stop placed, in order.
pub fn from_strokes_via(
    placement: &Placement,
    strokes: &[Vec<[f64; 2]>],
    start: &Pose<Base, Tcp>,
    stops: Vec<(usize, Waypoint)>,
) -> (Plan, Vec<usize>) {
    let mut waypoints = vec![Waypoint {
        name: "start".to_string(),
        base_from_tcp: *start,
        on_board: false,
    }];
    let mut stops = stops.into_iter().peekable();
    let mut at = Vec::new();
    let mut last: Option<[f64; 2]> = None;
    for (k, stroke) in strokes.iter().enumerate().filter(|(_, s)| !s.is_empty()) {
        while let Some((_, stop)) = stops.next_if(|(before, _)| *before <= k) {
            at.push(waypoints.len());
            waypoints.push(stop);
        }
        waypoints.push(Waypoint {
            name: format!("stroke {} above", k + 1),
            base_from_tcp: placement.pose_at(stroke[0], placement.pen_up_m),
            on_board: false,
        });
        for (j, p) in placement.followed(stroke).iter().enumerate() {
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
    let plan = Plan {
        waypoints,
        board: placement.board,
        pens: Vec::new(),
    };
    (plan, at)
}

/// A curve sampled in 3-D (`base`, m), drawn as one pen-down stroke with the pen held at
/// `rotation` (SPEC §7's spline): the board is the horizontal plane through the first sample,
/// and the pen comes down from `lift_m` above the first sample and leaves to `lift_m` above
/// the last.
#[derive(Clone, Copy, Debug)]
pub struct SampledCurve<'a> {
    /// The samples, in drawing order, m in `base`.
    pub samples: &'a [Vec3],
    /// The pen's orientation in `base` at every sample.
    pub rotation: nalgebra::Rotation3<f64>,
    /// The lift before the first sample and after the last, m.
    pub lift_m: f64,
}

impl SampledCurve<'_> {
    /// The horizontal board through the first sample (`z = 0` for no samples).
    pub fn board(&self) -> Board {
        Board::horizontal(self.samples.first().map_or(0.0, |p| p.z))
    }

    fn pose(&self, p: &Vec3) -> Pose<Base, Tcp> {
        Pose::from_parts(*p, self.rotation)
    }

    /// The pen `lift_m` above the first sample, where the drawing starts (`None` for no
    /// samples).
    pub fn above_first(&self) -> Option<Pose<Base, Tcp>> {
        let first = self.samples.first()?;
        Some(lifted(&self.board(), &self.pose(first), self.lift_m))
    }

    /// The plan from `start` (where the robot stands): `start`, `spline above`, `sample 1` …
    /// `sample N` pen down, `end above`.
    pub fn plan(&self, start: &Pose<Base, Tcp>) -> Plan {
        let board = self.board();
        let mut waypoints = vec![Waypoint {
            name: "start".into(),
            base_from_tcp: *start,
            on_board: false,
        }];
        if let (Some(above), Some(last)) = (self.above_first(), self.samples.last()) {
            waypoints.push(Waypoint {
                name: "spline above".into(),
                base_from_tcp: above,
                on_board: false,
            });
            for (k, p) in self.samples.iter().enumerate() {
                waypoints.push(Waypoint {
                    name: format!("sample {}", k + 1),
                    base_from_tcp: self.pose(p),
                    on_board: true,
                });
            }
            waypoints.push(Waypoint {
                name: "end above".into(),
                base_from_tcp: lifted(&board, &self.pose(last), self.lift_m),
                on_board: false,
            });
        }
        Plan {
            waypoints,
            board,
            pens: Vec::new(),
        }
    }

    /// The samples in board coordinates (x, y), m: the stroke as the board sees it.
    pub fn on_board(&self) -> Vec<[f64; 2]> {
        let board = self.board();
        self.samples
            .iter()
            .map(|p| {
                let b = board.to_board(&urdraw_kin::Point::<Base>::new(*p)).coords;
                [b.x, b.y]
            })
            .collect()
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

/// The planned pen-down and pen-up path lengths, m (straight legs, lifts included).
pub fn planned_lengths_m(plan: &Plan, interpolation: &Interpolation) -> (f64, f64) {
    let mut down = 0.0;
    let mut up = 0.0;
    for i in 1..plan.waypoints.len() {
        let from = plan.waypoints[i - 1].base_from_tcp;
        let mut previous = from.translation();
        let mut length = 0.0;
        for t in plan.leg_targets(i, &from, interpolation) {
            length += (t.translation() - previous).norm();
            previous = t.translation();
        }
        match plan.leg_kind(i) {
            LegKind::Stroke => down += length,
            LegKind::Travel => up += length,
        }
    }
    (down, up)
}
