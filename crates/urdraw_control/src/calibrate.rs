//! Touch-off calibration of a board (`urdraw calibrate board`): above each point of a grid
//! over the nominal board, the pen moves along the board normal at the probe speed until it
//! meets the surface, the touch is recorded, the pen retracts; a plane is fitted to the
//! touches by least squares and, from nine points on, a smooth height map over it (a
//! quadratic, which a bowed board is exactly).
//!
//! A touch is the surface point under the pen: the tip where the contact force first reaches
//! [`TOUCH_FORCE_N`], moved back along the probe by the spring's compression at that force
//! (the pen's declared [`PenSpring`]), so neither the probe speed nor the spring's stiffness
//! biases the fit. A backend whose controller detects contact itself
//! ([`RobotBackend::probe_contact`]: UR's `tool_contact`, over `ur://`) probes on its own, and
//! the touch is the tip where the contact began.

use urdraw_kin::{Base, Board as BoardFrame, JointVector, Point, Pose, Tcp, Vec3, fk};
use urdraw_robot::contact::PenSpring;
use urdraw_robot::{Board, ContactProbe, RobotBackend};

use crate::approach::{self, ApproachError};
use crate::controller::{ControlError, StepContext};
use crate::options::DriveOptions;
use crate::plan::{HeightMap, pen_down_rotation};
use crate::run::BackendError;

/// The contact force that counts as a touch, N.
pub const TOUCH_FORCE_N: f64 = 0.1;

/// How fast the pen retracts after a probe, m/s (at most the pen speed limit).
pub const RETRACT_M_PER_S: f64 = 0.05;

/// The most iterations the plane fit's eigen-decomposition may take.
const EIGEN_MAX_ITERATIONS: usize = 1_000;

/// The most probe points a calibration takes.
pub const MAX_PROBE_POINTS: usize = 400;

/// How a board is probed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbeOptions {
    /// Probe points (at least 3): a grid over `size_m` from the board origin.
    pub points: usize,
    /// The grid's extent along the board's x and y, m.
    pub size_m: [f64; 2],
    /// The speed along the normal while probing, m/s.
    pub speed_m_per_s: f64,
    /// How far a probe goes before it gives up, m; it starts half this above the surface the
    /// nominal board implies.
    pub depth_m: f64,
    /// How far the nominal board's points are pressed into the surface they imply, m.
    pub press_m: f64,
    /// The pen, to take its compression out of each touch.
    pub pen: PenSpring,
}

/// One touch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Touch {
    /// The grid point on the nominal board, m.
    pub board_xy_m: [f64; 2],
    /// The surface point touched, in `base`, m.
    pub xyz_m: Vec3,
}

/// What a calibration found.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The fitted plane: origin where the nominal board's normal through the implied
    /// surface's origin meets it, x along the nominal x projected into it, z its normal
    /// (toward the pen).
    pub base_from_surface: Pose<Base, BoardFrame>,
    /// Its normal's angle from the nominal board's, degrees.
    pub tilt_deg: f64,
    /// How far it lies from the nominal board's implied surface at that origin, along the
    /// nominal normal, mm (positive toward the pen).
    pub offset_mm: f64,
    /// The largest distance of a touch from the plane, mm.
    pub flatness_mm: f64,
    /// The height map over the plane (nine points or more).
    pub height_map: Option<HeightMap>,
    /// Every touch, in probe order.
    pub touches: Vec<Touch>,
}

impl Calibration {
    /// The fitted plane as a board.
    pub fn surface_board(&self) -> Board {
        Board {
            base_from_board: self.base_from_surface,
        }
    }

    /// The plane's normal in `base`.
    pub fn normal(&self) -> Vec3 {
        self.surface_board().normal()
    }
}

/// Why a calibration failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// Too few or too many points, or a grid that cannot be probed.
    #[error("{0}")]
    Options(String),
    /// No safe IK solution above a probe point.
    #[error(
        "probe point {point} ({x_mm:.1}, {y_mm:.1}) mm: no safe configuration above it: {error}"
    )]
    Unreachable {
        /// 1-based.
        point: usize,
        /// Board x, mm.
        x_mm: f64,
        /// Board y, mm.
        y_mm: f64,
        /// Why.
        error: ControlError,
    },
    /// Moving between the probe points failed.
    #[error("probe point {point}: {error}")]
    Approach {
        /// 1-based.
        point: usize,
        /// Why.
        error: ApproachError,
    },
    /// The robot refused or failed a probe move.
    #[error("probe point {point}: the robot refused the probe move: {error}")]
    Robot {
        /// 1-based.
        point: usize,
        /// The backend's error.
        error: BackendError,
    },
    /// The robot reports no contact force, so nothing can be touched.
    #[error(
        "the robot reports no contact force: calibration needs one (the built-in simulator models it)"
    )]
    NoForce,
    /// No contact within the probe's depth; the pen went back above the point.
    #[error(
        "probe point {point} ({x_mm:.1}, {y_mm:.1}) mm: no contact within {depth_mm:.1} mm along the board normal (from {start_mm:.1} mm above the surface the board implies); the pen is back above it"
    )]
    NoContact {
        /// 1-based.
        point: usize,
        /// Board x, mm.
        x_mm: f64,
        /// Board y, mm.
        y_mm: f64,
        /// The probe depth, mm.
        depth_mm: f64,
        /// Where the probe started above the implied surface, mm.
        start_mm: f64,
    },
    /// The touches do not span a plane (all on a line).
    #[error("the touches do not span a plane")]
    Degenerate,
}

/// The probe grid over `size_m` from the board origin: `points` of a row-major grid
/// `ceil(√points)` wide, evenly spread (three points: the origin, the x end, the y end).
pub fn probe_grid(points: usize, size_m: [f64; 2]) -> Vec<[f64; 2]> {
    let cols = (points as f64).sqrt().ceil().max(2.0) as usize;
    let rows = points.div_ceil(cols).max(2);
    let mut out = Vec::with_capacity(points);
    for r in 0..rows {
        for c in 0..cols {
            if out.len() < points {
                out.push([
                    size_m[0] * c as f64 / (cols - 1) as f64,
                    size_m[1] * r as f64 / (rows - 1) as f64,
                ]);
            }
        }
    }
    out
}

/// Probes the surface under `nominal` (the board through the taught points, where the pen is
/// while it draws) with `backend`, which must report contact forces, and fits it.
pub fn calibrate<B: RobotBackend>(
    backend: &mut B,
    ctx: &StepContext<'_>,
    options: &DriveOptions,
    nominal: &Board,
    probe: &ProbeOptions,
) -> Result<Calibration, CalibrationError> {
    if !(3..=MAX_PROBE_POINTS).contains(&probe.points) {
        return Err(CalibrationError::Options(format!(
            "--points must be within 3–{MAX_PROBE_POINTS}, got {}",
            probe.points
        )));
    }
    let n0 = nominal.normal();
    let rotation = pen_down_rotation(nominal);
    let start_above_m = probe.depth_m / 2.0;
    let tick = options.tick_secs;
    let mut touches = Vec::with_capacity(probe.points);
    for (k, xy) in probe_grid(probe.points, probe.size_m)
        .into_iter()
        .enumerate()
    {
        let point = k + 1;
        let on_surface =
            nominal.base_from_board * Point::<BoardFrame>::xyz(xy[0], xy[1], probe.press_m);
        let above: Pose<Base, Tcp> =
            Pose::from_parts(on_surface.coords + n0 * start_above_m, rotation);
        let q_now = backend.read_joints().map_err(|e| CalibrationError::Robot {
            point,
            error: BackendError::new(e),
        })?;
        let (q_above, _) =
            crate::controller::nearest_safe(ctx, &above, &q_now, 0.0).map_err(|error| {
                CalibrationError::Unreachable {
                    point,
                    x_mm: xy[0] * 1e3,
                    y_mm: xy[1] * 1e3,
                    error,
                }
            })?;
        approach::to_start(backend, ctx, options, nominal, &q_above, &|| false)
            .map_err(|error| CalibrationError::Approach { point, error })?;
        let robot = |e: B::Error| CalibrationError::Robot {
            point,
            error: BackendError::new(e),
        };
        let unreachable = |error| CalibrationError::Unreachable {
            point,
            x_mm: xy[0] * 1e3,
            y_mm: xy[1] * 1e3,
            error,
        };
        let no_contact = || CalibrationError::NoContact {
            point,
            x_mm: xy[0] * 1e3,
            y_mm: xy[1] * 1e3,
            depth_mm: probe.depth_m * 1e3,
            start_mm: start_above_m * 1e3,
        };
        // A controller that detects contact itself (UR's `tool_contact`) probes on its own:
        // the touch is where the contact began, before the pen pressed.
        let by_controller = ContactProbe {
            direction_in_base: -n0,
            speed_m_per_s: probe.speed_m_per_s.min(options.limits.tcp_speed_m_per_s),
            accel_m_per_s2: options.limits.tcp_accel_m_per_s2,
            depth_m: probe.depth_m,
            retract_m_per_s: RETRACT_M_PER_S.min(options.limits.tcp_speed_m_per_s),
        };
        if let Some(found) = backend.probe_contact(&by_controller) {
            let q = found.map_err(robot)?.ok_or_else(no_contact)?;
            let _ = backend.drain_states();
            touches.push(Touch {
                board_xy_m: xy,
                xyz_m: fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, &q).translation(),
            });
            continue;
        }
        // Down along the normal until a touch (then braking at the pen's acceleration
        // limit) or the probe's depth.
        let mut line = ProbeLine::new(&above, -n0, probe.speed_m_per_s, options, q_above);
        let mut touched: Option<Vec3> = None;
        loop {
            let brake = touched.is_some() || line.braking_needed(probe.depth_m, tick);
            if brake && line.at_rest() {
                break;
            }
            let q = line
                .step(ctx, tick, brake, probe.depth_m)
                .map_err(unreachable)?;
            backend.move_joints(&q, tick).map_err(robot)?;
            for s in backend.drain_states() {
                let f = s.contact_force_n.ok_or(CalibrationError::NoForce)?;
                if touched.is_none() && f >= TOUCH_FORCE_N {
                    let tip = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, &s.q).translation();
                    touched = Some(tip + n0 * probe.pen.compression_m(f));
                }
            }
        }
        // Back up to where the probe began.
        let back_m = line.travelled_m();
        let mut back = ProbeLine::new(&line.pose(), n0, RETRACT_M_PER_S, options, line.q);
        loop {
            let brake = back.braking_needed(back_m, tick);
            if brake && back.at_rest() {
                break;
            }
            let q = back.step(ctx, tick, brake, back_m).map_err(unreachable)?;
            backend.move_joints(&q, tick).map_err(robot)?;
        }
        backend.settle().map_err(robot)?;
        let _ = backend.drain_states();
        touches.push(Touch {
            board_xy_m: xy,
            xyz_m: touched.ok_or_else(no_contact)?,
        });
    }
    fit(nominal, probe.press_m, touches)
}

/// A straight probe along `direction` from `start`: speed ramped at the pen's acceleration
/// limit, IK per tick from the last joints.
struct ProbeLine {
    start: Pose<Base, Tcp>,
    direction: Vec3,
    speed_max: f64,
    accel: f64,
    s: f64,
    v: f64,
    q: JointVector,
}

impl ProbeLine {
    fn new(
        start: &Pose<Base, Tcp>,
        direction: Vec3,
        speed_m_per_s: f64,
        options: &DriveOptions,
        q: JointVector,
    ) -> Self {
        Self {
            start: *start,
            direction,
            speed_max: speed_m_per_s.min(options.limits.tcp_speed_m_per_s),
            accel: options.limits.tcp_accel_m_per_s2,
            s: 0.0,
            v: 0.0,
            q,
        }
    }

    fn travelled_m(&self) -> f64 {
        self.s
    }

    fn at_rest(&self) -> bool {
        self.v == 0.0
    }

    fn pose(&self) -> Pose<Base, Tcp> {
        Pose::from_parts(
            self.start.translation() + self.direction * self.s,
            *self.start.rotation(),
        )
    }

    /// Whether it must brake now to stop by `length_m` (one more tick at this speed
    /// included).
    fn braking_needed(&self, length_m: f64, tick: f64) -> bool {
        let stop = self.v * self.v / (2.0 * self.accel);
        self.s + stop + self.v * tick >= length_m
    }

    /// One tick: accelerate toward the speed (or brake to rest), never past `limit_m`.
    fn step(
        &mut self,
        ctx: &StepContext<'_>,
        tick: f64,
        brake: bool,
        limit_m: f64,
    ) -> Result<JointVector, ControlError> {
        let dv = self.accel * tick;
        self.v = if brake {
            (self.v - dv).max(0.0)
        } else {
            (self.v + dv).min(self.speed_max)
        };
        self.s = (self.s + self.v * tick).min(limit_m);
        let (q, _) = crate::controller::nearest_safe(ctx, &self.pose(), &self.q, 0.0)?;
        self.q = q;
        Ok(q)
    }
}

/// The plane (and, from nine touches, the height map) through `touches`, against the surface
/// `nominal` implies `press_m` above its points.
pub fn fit(
    nominal: &Board,
    press_m: f64,
    touches: Vec<Touch>,
) -> Result<Calibration, CalibrationError> {
    let n = touches.len();
    if n < 3 {
        return Err(CalibrationError::Degenerate);
    }
    let centroid = touches.iter().map(|t| t.xyz_m).sum::<Vec3>() / n as f64;
    // The plane's normal: the scatter matrix's eigenvector of the smallest eigenvalue.
    let scatter = touches
        .iter()
        .map(|t| (t.xyz_m - centroid) * (t.xyz_m - centroid).transpose())
        .sum::<nalgebra::Matrix3<f64>>();
    let eigen = nalgebra::SymmetricEigen::try_new(scatter, f64::EPSILON, EIGEN_MAX_ITERATIONS)
        .ok_or(CalibrationError::Degenerate)?;
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
    // Two directions of spread: the touches are not all on a line.
    if eigen.eigenvalues[order[1]] < 1e-12 {
        return Err(CalibrationError::Degenerate);
    }
    let smallest = eigen.eigenvectors.column(order[0]).into_owned();
    let n0 = nominal.normal();
    let mut normal = smallest.normalize();

    if normal.dot(&n0) < 0.0 {
        normal = -normal;
    }
    // Along the nominal normal from the implied surface's origin to the plane.
    let implied_origin = nominal.base_from_board.translation() + n0 * press_m;
    let t = normal.dot(&(centroid - implied_origin)) / normal.dot(&n0);
    let origin = implied_origin + n0 * t;
    let x0 = nominal
        .base_from_board
        .rotation_matrix()
        .column(0)
        .into_owned();
    let x = (x0 - normal * normal.dot(&x0)).normalize();
    let y = normal.cross(&x);
    let rotation = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
        x, y, normal,
    ]));
    let base_from_surface = Pose::from_parts(origin, rotation);
    let local: Vec<Vec3> = touches
        .iter()
        .map(|t| rotation.inverse() * (t.xyz_m - origin))
        .collect();
    let flatness_m = local.iter().map(|p| p.z.abs()).fold(0.0, f64::max);
    let height_map = (n >= 9).then(|| quadratic_fit(&local)).flatten();
    Ok(Calibration {
        base_from_surface,
        tilt_deg: normal.dot(&n0).clamp(-1.0, 1.0).acos().to_degrees(),
        offset_mm: t * 1e3,
        flatness_mm: flatness_m * 1e3,
        height_map,
        touches,
    })
}

/// Least squares `z = c0 + c1 x + c2 y + c3 x² + c4 x y + c5 y²` through `points`: the normal
/// equations in coordinates scaled to the touches' extent, by Cholesky.
fn quadratic_fit(points: &[Vec3]) -> Option<HeightMap> {
    let scale = points
        .iter()
        .map(|p| p.x.abs().max(p.y.abs()))
        .fold(0.0, f64::max);
    if scale <= 0.0 {
        return None;
    }
    let row = |p: &Vec3| {
        let (x, y) = (p.x / scale, p.y / scale);
        nalgebra::SVector::<f64, 6>::from([1.0, x, y, x * x, x * y, y * y])
    };
    let mut ata = nalgebra::SMatrix::<f64, 6, 6>::zeros();
    let mut atb = nalgebra::SVector::<f64, 6>::zeros();
    for p in points {
        let r = row(p);
        ata += r * r.transpose();
        atb += r * p.z;
    }
    let c = ata.cholesky()?.solve(&atb);
    // Back to metres: x/scale, (x/scale)², …
    let (s1, s2) = (scale, scale * scale);
    Some(HeightMap {
        coefficients: [c[0], c[1] / s1, c[2] / s1, c[3] / s2, c[4] / s2, c[5] / s2],
    })
}
