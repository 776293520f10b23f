//! Safety limits (SPEC §5): the workspace box in `table` coordinates, a sphere around each
//! joint frame origin, the pen tip, joint position and speed limits.
//!
//! Checks accumulate every [`Violation`] they find (reporter pattern) rather than stopping at
//! the first, and each violation names the body, the face of the box and the distance, or the
//! joint and the limit. A move is checked along its whole path, not only at its ends: the
//! joint-space segment is sampled at every control tick and at least every
//! [`SafetyConfig::path_step_m`] of Cartesian travel, whichever is finer.

use std::fmt;

use urdraw_kin::fk::BodyPoints;
use urdraw_kin::frame::table_from_base;
use urdraw_kin::{
    Base, DhModel, JointLimits, JointVector, Point, Pose, Table, Tcp, Tool0, Vec3, fk,
};

/// The safety cell. `Default` is SPEC §5's default cell.
#[derive(Clone, Debug, PartialEq)]
pub struct SafetyConfig {
    /// Lower corner of the workspace box in `table`, m (default `[-0.6, -0.2, 0.0]`).
    pub box_min_in_table_m: Vec3,
    /// Upper corner of the workspace box in `table`, m (default `[0.14, 0.8, 1.0]`).
    pub box_max_in_table_m: Vec3,
    /// Radius of the sphere around each D-H frame origin 1..=6 that must stay inside the box,
    /// m (default `[0.06, 0.06, 0.06, 0.04, 0.04, 0.04]`).
    pub joint_radii_m: [f64; 6],
    /// Joint position limits and the hardware speed limits.
    pub limits: JointLimits,
    /// The working joint speed limit every move must respect, rad/s (default 1.0).
    pub speed_limit_rad_per_s: [f64; 6],
    /// Longest Cartesian travel of any body between two path samples, m (default 2 mm).
    pub path_step_m: f64,
    /// The control tick: a path is sampled at least this often in time, s (default 0.002).
    pub tick_secs: f64,
}

impl SafetyConfig {
    /// SPEC §5's default cell for `model` (its joint limits, 1 rad/s working speed).
    pub fn default_for(model: &DhModel) -> Self {
        Self {
            box_min_in_table_m: Vec3::new(-0.6, -0.2, 0.0),
            box_max_in_table_m: Vec3::new(0.14, 0.8, 1.0),
            joint_radii_m: [0.06, 0.06, 0.06, 0.04, 0.04, 0.04],
            limits: *model.limits(),
            speed_limit_rad_per_s: [1.0; 6],
            path_step_m: 0.002,
            tick_secs: 0.002,
        }
    }
}

/// What broke a limit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Body {
    /// The sphere around D-H frame origin `n` (1..=6).
    Joint(usize),
    /// The pen tip (the TCP origin).
    PenTip,
}

impl fmt::Display for Body {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Body::Joint(n) => write!(f, "joint {n} frame"),
            Body::PenTip => f.write_str("pen tip"),
        }
    }
}

/// A face of the workspace box, in `table` axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Face {
    /// `x = x_min`.
    XMin,
    /// `x = x_max`.
    XMax,
    /// `y = y_min`.
    YMin,
    /// `y = y_max`.
    YMax,
    /// `z = z_min` (the table top in the default cell).
    ZMin,
    /// `z = z_max`.
    ZMax,
}

impl Face {
    const ALL: [Face; 6] = [
        Face::XMin,
        Face::XMax,
        Face::YMin,
        Face::YMax,
        Face::ZMin,
        Face::ZMax,
    ];
    fn axis(self) -> usize {
        match self {
            Face::XMin | Face::XMax => 0,
            Face::YMin | Face::YMax => 1,
            Face::ZMin | Face::ZMax => 2,
        }
    }
    fn is_min(self) -> bool {
        matches!(self, Face::XMin | Face::YMin | Face::ZMin)
    }
    /// `x_min`, `z_max`, …
    pub fn name(self) -> &'static str {
        match self {
            Face::XMin => "x_min",
            Face::XMax => "x_max",
            Face::YMin => "y_min",
            Face::YMax => "y_max",
            Face::ZMin => "z_min",
            Face::ZMax => "z_max",
        }
    }
}

/// One broken limit, with its numbers.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Violation {
    /// A body (with its radius) crosses a face of the workspace box.
    OutsideBox {
        /// Which body.
        body: Body,
        /// Which face.
        face: Face,
        /// The face's coordinate in `table`, m.
        face_m: f64,
        /// How far past the face the body (sphere surface) reaches, m (> 0).
        distance_m: f64,
    },
    /// A joint outside its position limits.
    JointPosition {
        /// Joint number, 1..=6.
        joint: usize,
        /// The position, rad.
        position_rad: f64,
        /// The limit it breaks, rad.
        limit_rad: f64,
    },
    /// A joint faster than its working speed limit.
    JointSpeed {
        /// Joint number, 1..=6.
        joint: usize,
        /// The speed, rad/s.
        speed_rad_per_s: f64,
        /// The limit, rad/s.
        limit_rad_per_s: f64,
    },
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Violation::OutsideBox {
                body,
                face,
                face_m,
                distance_m,
            } => write!(
                f,
                "{body} leaves the safety box through face {} (table {} = {face_m:.3} m) by {:.2} mm",
                face.name(),
                &face.name()[..1],
                distance_m * 1e3
            ),
            Violation::JointPosition {
                joint,
                position_rad,
                limit_rad,
            } => write!(
                f,
                "joint {joint} at {position_rad:.4} rad is past its limit {limit_rad:.4} rad"
            ),
            Violation::JointSpeed {
                joint,
                speed_rad_per_s,
                limit_rad_per_s,
            } => write!(
                f,
                "joint {joint} would turn at {speed_rad_per_s:.3} rad/s, over its limit {limit_rad_per_s:.3} rad/s"
            ),
        }
    }
}

/// The checks, with the fixed frame transform precomputed.
#[derive(Clone, Debug)]
pub struct Safety {
    config: SafetyConfig,
    table_from_base: Pose<Table, Base>,
}

impl Safety {
    /// A checker for `config`.
    pub fn new(config: SafetyConfig) -> Self {
        Self {
            config,
            table_from_base: table_from_base(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    fn check_point(
        &self,
        body: Body,
        p_in_base: &Point<Base>,
        radius_m: f64,
        out: &mut Vec<Violation>,
    ) {
        let p = (self.table_from_base * *p_in_base).coords;
        let (lo, hi) = (
            &self.config.box_min_in_table_m,
            &self.config.box_max_in_table_m,
        );
        for face in Face::ALL {
            let axis = face.axis();
            let (face_m, distance_m) = if face.is_min() {
                (lo[axis], lo[axis] - (p[axis] - radius_m))
            } else {
                (hi[axis], (p[axis] + radius_m) - hi[axis])
            };
            if distance_m > 0.0 {
                out.push(Violation::OutsideBox {
                    body,
                    face,
                    face_m,
                    distance_m,
                });
            }
        }
    }

    /// Every violation of configuration `q` (rad): joint limits, joint spheres, pen tip.
    pub fn check_configuration(
        &self,
        model: &DhModel,
        tool0_from_tcp: &Pose<Tool0, Tcp>,
        q: &JointVector,
    ) -> Vec<Violation> {
        let mut out = Vec::new();
        self.check_configuration_into(model, tool0_from_tcp, q, &mut out);
        out
    }

    fn check_configuration_into(
        &self,
        model: &DhModel,
        tool0_from_tcp: &Pose<Tool0, Tcp>,
        q: &JointVector,
        out: &mut Vec<Violation>,
    ) {
        let limits = &self.config.limits;
        for i in 0..6 {
            if q[i] < limits.position_min_rad[i] {
                out.push(Violation::JointPosition {
                    joint: i + 1,
                    position_rad: q[i],
                    limit_rad: limits.position_min_rad[i],
                });
            } else if q[i] > limits.position_max_rad[i] || q[i].is_nan() {
                out.push(Violation::JointPosition {
                    joint: i + 1,
                    position_rad: q[i],
                    limit_rad: limits.position_max_rad[i],
                });
            }
        }
        // The points box_margin_m measures.
        let points = fk::body_points(model, tool0_from_tcp, q);
        for (i, origin) in points.joint_origins.iter().enumerate() {
            self.check_point(
                Body::Joint(i + 1),
                origin,
                self.config.joint_radii_m[i],
                out,
            );
        }
        self.check_point(Body::PenTip, &points.tcp, 0.0, out);
    }

    /// Whether `q` breaks no limit.
    pub fn is_safe(
        &self,
        model: &DhModel,
        tool0_from_tcp: &Pose<Tool0, Tcp>,
        q: &JointVector,
    ) -> bool {
        self.check_configuration(model, tool0_from_tcp, q)
            .is_empty()
    }

    /// The smallest distance from any body (sphere surface) to the box, m; negative when
    /// outside.
    pub fn box_margin_m(
        &self,
        model: &DhModel,
        tool0_from_tcp: &Pose<Tool0, Tcp>,
        q: &JointVector,
    ) -> f64 {
        self.margin_of(&fk::body_points(model, tool0_from_tcp, q))
    }

    /// [`Safety::box_margin_m`] of every configuration of `q`, their points computed in SIMD
    /// batches (`urdraw_kin::body_points_batch`, bit for bit the single call's).
    pub fn box_margins_m(
        &self,
        model: &DhModel,
        tool0_from_tcp: &Pose<Tool0, Tcp>,
        q: &[JointVector],
    ) -> Vec<f64> {
        urdraw_kin::body_points_batch(model, tool0_from_tcp, q)
            .iter()
            .map(|points| self.margin_of(points))
            .collect()
    }

    /// The smallest distance from the joints' spheres and the pen tip to the box, m.
    fn margin_of(&self, points: &BodyPoints) -> f64 {
        let (lo, hi) = (
            &self.config.box_min_in_table_m,
            &self.config.box_max_in_table_m,
        );
        let r = &self.config.joint_radii_m;
        let radii = [r[0], r[1], r[2], r[3], r[4], r[5], 0.0];
        let o = &points.joint_origins;
        let bodies = [o[0], o[1], o[2], o[3], o[4], o[5], points.tcp];
        // Plain comparisons, not `f64::min` (its NaN rules cost a select each; the points
        // are finite): the box margins run at every grid point of a plan.
        let mut margin = f64::INFINITY;
        for (p, r) in bodies.iter().zip(radii) {
            let p = (self.table_from_base * *p).coords;
            for a in 0..3 {
                let below = p[a] - r - lo[a];
                let above = hi[a] - p[a] - r;
                let nearer = if below < above { below } else { above };
                margin = if nearer < margin { nearer } else { margin };
            }
        }
        margin
    }

    /// Checks the move from `q0` to `q1` over `duration_secs`: the joint speeds, then the
    /// path sampled at every tick and every `path_step_m` of travel (bounded by the model's
    /// reach). Returns the violations at the first bad sample, with the fraction of the
    /// move (0..=1) where it is.
    pub fn check_move(
        &self,
        model: &DhModel,
        tool0_from_tcp: &Pose<Tool0, Tcp>,
        q0: &JointVector,
        q1: &JointVector,
        duration_secs: f64,
    ) -> Result<(), (f64, Vec<Violation>)> {
        let dq = q1 - q0;
        let mut speed = Vec::new();
        for i in 0..6 {
            let limit = self.config.speed_limit_rad_per_s[i];
            if dq[i] != 0.0 {
                let v = dq[i].abs() / duration_secs;
                if v.is_nan() || v > limit * (1.0 + 1e-9) {
                    speed.push(Violation::JointSpeed {
                        joint: i + 1,
                        speed_rad_per_s: v,
                        limit_rad_per_s: limit,
                    });
                }
            }
        }
        if !speed.is_empty() {
            return Err((0.0, speed));
        }
        let lever_m = model.reach_m() + tool0_from_tcp.translation().norm();
        let travel_bound_m = dq.iter().map(|d| d.abs()).sum::<f64>() * lever_m;
        let by_distance = (travel_bound_m / self.config.path_step_m).ceil();
        let by_time = (duration_secs / self.config.tick_secs).ceil();
        let samples = by_distance.max(by_time).clamp(1.0, 1e7) as usize;
        let mut out = Vec::new();
        for k in 1..=samples {
            let s = k as f64 / samples as f64;
            self.check_configuration_into(model, tool0_from_tcp, &(q0 + dq * s), &mut out);
            if !out.is_empty() {
                return Err((s, out));
            }
        }
        Ok(())
    }
}

/// `a; b; c`: the violations of one check, each naming body, face and distance.
pub(crate) fn join_violations(violations: &[Violation]) -> String {
    let text: Vec<String> = violations.iter().map(Violation::to_string).collect();
    text.join("; ")
}
