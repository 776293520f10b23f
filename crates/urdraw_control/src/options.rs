//! The options of a run: the method, its controller, how legs become motion, the working
//! limits ([`MotionLimits`], the one type every layer takes) and the path options of tracked
//! motion.

use urdraw_kin::{JointVector, fk};

use crate::controller::{ControllerOptions, Method, StepContext};
use crate::joint_move::MotionLimits;
use crate::plan::Interpolation;

/// Options of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct DriveOptions {
    /// The control method.
    pub method: Method,
    /// Tolerances, gains, singularity handling.
    pub controller: ControllerOptions,
    /// How legs become targets.
    pub interpolation: Interpolation,
    /// Controller steps allowed per waypoint before the run stops (default 100,000).
    pub max_iterations: usize,
    /// The control tick; every move lasts a whole number of ticks, s (default 0.002).
    pub tick_secs: f64,
    /// The working limits (default [`MotionLimits::default`], URScript's `movej`/`movel`
    /// defaults: 1.0 rad/s, 1.4 rad/s², 0.25 m/s, 1.2 m/s²).
    pub limits: MotionLimits,
    /// Pause after each waypoint, s (default 0).
    pub settle_secs: f64,
    /// Preflight: every target must keep `|det J_b|` at least this (default 1e-4, a hundred
    /// times the singular threshold).
    pub det_margin: f64,
    /// Pen-down strokes in force mode along the board normal (`--contact force`; tracked
    /// motion on a robot that reports the contact force), `None`: position (default).
    pub force: Option<ForceControl>,
}

/// Force mode along the board normal: the stroke's x/y tracked as planned, the pen's height
/// an admittance toward the target force. Each stroke starts when contact is confirmed: the
/// arm holds the stroke's first point and moves along the normal until the force is there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceControl {
    /// The force to press with, N (`--pen-force-n`, default 1).
    pub target_n: f64,
    /// The admittance: normal speed per newton of force error, m/s/N (default 0.04).
    pub gain_m_per_s_per_n: f64,
    /// The largest normal speed of the admittance while drawing, m/s (default 0.01).
    pub max_speed_m_per_s: f64,
    /// The largest normal acceleration while drawing, m/s² (default 0.03: the tracked
    /// trajectory keeps 5% of the limits, and this stays within it).
    pub max_accel_m_per_s2: f64,
    /// The largest normal acceleration while confirming contact (the arm otherwise at rest),
    /// m/s² (default 0.5).
    pub touch_accel_m_per_s2: f64,
    /// The largest normal acceleration returning to the planned height in the air, m/s²
    /// (default 0.005: the lifts run at 95% of the limits; what is left at the next stroke
    /// its touch takes up).
    pub return_accel_m_per_s2: f64,
    /// How far from the planned height the pen may go looking for contact, m (default 0.01).
    pub max_depth_m: f64,
}

impl ForceControl {
    /// Pressing with `target_n`, the other settings their defaults.
    pub fn new(target_n: f64) -> Self {
        Self {
            target_n,
            gain_m_per_s_per_n: 0.04,
            max_speed_m_per_s: 0.01,
            max_accel_m_per_s2: 0.03,
            touch_accel_m_per_s2: 0.5,
            return_accel_m_per_s2: 0.005,
            max_depth_m: 0.01,
        }
    }
}

impl DriveOptions {
    /// urdraw's defaults for `method`: the plan time-parametrised under the working limits
    /// (corners blended within 0.1 mm) and tracked at every tick
    /// ([`Interpolation::Tracked`]).
    pub fn new(method: Method) -> Self {
        Self {
            interpolation: Interpolation::Tracked {
                corner_tolerance_m: PathOptions::default().corner_tolerance_m,
            },
            ..Self::straight(method)
        }
    }

    /// Regulation to straight-line targets every 5 mm (IK) or 1 mm (RR, JT, which converge
    /// to every target), each step a rest-to-rest move: urdraw's motion before tracking.
    pub fn straight(method: Method) -> Self {
        Self {
            method,
            controller: ControllerOptions::default(),
            interpolation: Interpolation::Straight {
                spacing_m: match method {
                    Method::Ik => 0.005,
                    Method::Rr | Method::Jt => 0.001,
                },
            },
            max_iterations: 100_000,
            tick_secs: 0.002,
            limits: MotionLimits::default(),
            settle_secs: 0.0,
            det_margin: 1e-4,
            force: None,
        }
    }

    /// How the trajectory layer builds paths for these options.
    pub fn path_options(&self) -> PathOptions {
        let mut o = PathOptions {
            tick_secs: self.tick_secs,
            ..PathOptions::default()
        };
        if let Interpolation::Tracked { corner_tolerance_m } = self.interpolation {
            o.corner_tolerance_m = corner_tolerance_m;
        }
        o
    }

    /// The original project's behaviour: 5 mm / 3° tolerances, gains 0.5 / 0.4, abort at
    /// singularities, point-to-point moves between the waypoints (each step a rest-to-rest
    /// move under the working limits, which keeps its joint-space path).
    pub fn matlab(method: Method) -> Self {
        Self {
            controller: ControllerOptions::matlab(),
            interpolation: Interpolation::PointToPoint,
            ..Self::straight(method)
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

/// The duration of a move from `q` to `q_next`: every joint under its speed limit and the
/// pen under its speed limit, rounded up to whole control ticks (at least one), s.
pub(crate) fn move_duration_secs(
    ctx: &StepContext<'_>,
    options: &DriveOptions,
    q: &JointVector,
    q_next: &JointVector,
) -> f64 {
    let joints = (0..6)
        .map(|i| (q_next[i] - q[i]).abs() / options.limits.joint_speed_rad_per_s[i])
        .fold(0.0, f64::max);
    let p0 = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q).translation();
    let p1 = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q_next).translation();
    let pen = (p1 - p0).norm() / options.limits.tcp_speed_m_per_s;
    let ticks = (joints.max(pen) / options.tick_secs * (1.0 + 1e-12))
        .ceil()
        .max(1.0);
    ticks * options.tick_secs
}
