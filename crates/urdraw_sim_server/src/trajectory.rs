//! Joint trajectories handed to the controller whole, as ROS 2's
//! `FollowJointTrajectory` action hands them to UR's driver: the points, their
//! interpolation, the check of a whole trajectory against the controller's limits before
//! anything moves, and the handle through which the one who asked sees it followed
//! ([`Following`]). No ROS type appears here: the CLI's ROS 2 node turns the action's
//! messages into a [`JointTrajectory`] (its joints in the controller's order).
//!
//! # Interpolation
//!
//! As `ros2_controllers`' joint trajectory controller (which UR's scaled controller
//! extends) samples a trajectory: between two points
//! - positions only: linear;
//! - positions and velocities: cubic (Hermite: each end's position and velocity);
//! - positions, velocities and accelerations: quintic.
//!
//! The first segment runs from where the arm stands, at rest, to the first point; the
//! points' time is trajectory time, which runs at the speed slider's fraction of controller
//! time (UR's scaled controller: 50% takes twice as long). The slider is read when the
//! trajectory starts, as `movej` reads it.
//!
//! # The check
//!
//! Before anything moves, the trajectory is sampled at every control tick it will be
//! followed in — the very positions the controller will command — and each step is checked
//! as a program's step is ([`crate::controller::ControllerState`]'s joint limits, the
//! hardware's speeds and accelerations, the safety cell), and the tick after the last one,
//! the arm at rest: a trajectory that ends moving would be a step to rest at once. A
//! trajectory that passes is followed without a protective stop unless the world changes
//! (an emergency stop, the dashboard); one that does not is refused whole
//! ([`TrajectoryError`]), nothing having moved.
//!
//! # Stopping
//!
//! A cancel ramps every joint's speed to zero together at 95% of the smallest joint's
//! hardware acceleration (`stopj`'s ramp), along the direction the arm was moving: a UR5 at
//! its top joint speed (3.15 rad/s) stands still within 83 ms.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use urdraw_control::safety::Safety;
use urdraw_kin::JointVector;

use crate::controller::ControllerState;
use crate::util::lock;

/// The program that follows a trajectory handed over, as PROGRAM_XXX_STARTED names it:
/// while it runs, RTDE's `runtime_state` is PLAYING, as on a UR whose driver's program runs.
pub const PROGRAM: &str = "ros2_follow_joint_trajectory";
/// The builtin that program calls (it follows only a trajectory handed over, once).
pub const BUILTIN: &str = "urdraw_follow_joint_trajectory";

/// The most points a trajectory may have.
pub const MAX_POINTS: usize = 10_000;
/// The longest a trajectory may take, s of controller time (its last point's time over the
/// speed slider's fraction): the check samples each of its ticks.
pub const MAX_DURATION_SECS: f64 = 600.0;
/// How far the first point may be from the arm when it is at time 0, rad.
pub const START_TOLERANCE_RAD: f64 = 1e-6;
/// A cancel decelerates at this fraction of the smallest joint's hardware acceleration.
pub const STOP_ACCEL_FRACTION: f64 = 0.95;

/// One point of a trajectory, its joints in the controller's order.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryPoint {
    /// When, s from the trajectory's start (trajectory time).
    pub time_from_start_secs: f64,
    /// Positions, rad.
    pub positions: JointVector,
    /// Velocities, rad/s (none: the segments to it are linear).
    pub velocities: Option<JointVector>,
    /// Accelerations, rad/s² (with velocities: the segments to it are quintic).
    pub accelerations: Option<JointVector>,
}

/// A joint trajectory: the points, in time order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointTrajectory {
    /// The points.
    pub points: Vec<TrajectoryPoint>,
}

/// Why a trajectory is refused.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// No points.
    Empty,
    /// More than [`MAX_POINTS`].
    TooManyPoints(usize),
    /// A point with a time, position, velocity or acceleration that is not a finite number.
    NotFinite {
        /// Its index.
        point: usize,
    },
    /// A point no later than the one before it (or the first before 0).
    NotIncreasing {
        /// Its index.
        point: usize,
        /// Its time, s.
        secs: f64,
    },
    /// Points that differ in which fields they give.
    MixedFields {
        /// The first point that differs from the first.
        point: usize,
    },
    /// Accelerations without velocities.
    AccelerationsWithoutVelocities,
    /// Longer than [`MAX_DURATION_SECS`] at the speed slider's fraction.
    TooLong {
        /// Its controller time, s.
        secs: f64,
    },
    /// The first point at time 0 is not where the arm is.
    StartsElsewhere {
        /// How far, rad (the largest joint's).
        off_rad: f64,
    },
    /// The first point at time 0 moves, and the arm stands still.
    StartsMoving,
    /// The controller cannot follow one now.
    NotReady(String),
    /// Following it would break a limit: what, and when.
    Limit {
        /// Trajectory time, s.
        at_secs: f64,
        /// What would be broken (as a protective stop says it).
        reason: String,
    },
}

impl std::fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrajectoryError::Empty => write!(f, "the trajectory has no points"),
            TrajectoryError::TooManyPoints(n) => {
                write!(f, "the trajectory has {n} points, over {MAX_POINTS}")
            }
            TrajectoryError::NotFinite { point } => {
                write!(f, "point {point} has a value that is not a finite number")
            }
            TrajectoryError::NotIncreasing { point, secs } => write!(
                f,
                "point {point}'s time_from_start {secs} s is not after the point before it"
            ),
            TrajectoryError::MixedFields { point } => write!(
                f,
                "point {point} gives other fields (velocities, accelerations) than point 0"
            ),
            TrajectoryError::AccelerationsWithoutVelocities => {
                write!(f, "the points give accelerations without velocities")
            }
            TrajectoryError::TooLong { secs } => write!(
                f,
                "the trajectory takes {secs:.1} s at the speed slider, over {MAX_DURATION_SECS} s"
            ),
            TrajectoryError::StartsElsewhere { off_rad } => write!(
                f,
                "the first point is at 0 s but {off_rad:.6} rad from where the arm is"
            ),
            TrajectoryError::StartsMoving => write!(
                f,
                "the first point is at 0 s with a velocity or acceleration, and the arm stands still"
            ),
            TrajectoryError::NotReady(why) => write!(f, "{why}"),
            TrajectoryError::Limit { at_secs, reason } => {
                write!(f, "at {at_secs:.3} s of the trajectory: {reason}")
            }
        }
    }
}

impl std::error::Error for TrajectoryError {}

/// The trajectory at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Positions, rad.
    pub q: JointVector,
    /// Velocities, rad/s (of trajectory time).
    pub qd: JointVector,
    /// Accelerations, rad/s².
    pub qdd: JointVector,
}

/// How the segments between points are interpolated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Order {
    Linear,
    Cubic,
    Quintic,
}

/// A trajectory from where the arm stands, ready to sample.
#[derive(Clone, Debug)]
pub struct Spline {
    /// The start (time 0, at rest) and every point, as knots: time, position, velocity,
    /// acceleration.
    knots: Vec<(f64, JointVector, JointVector, JointVector)>,
    order: Order,
    /// The trajectory's first point was at 0 s, the start: knot k is its point k (otherwise
    /// point k − 1).
    first_at_start: bool,
}

impl Spline {
    /// The trajectory from `q_start` (at rest), checked for its form: points, times,
    /// fields and numbers (not yet the limits: [`Spline::check`]).
    pub fn new(
        q_start: &JointVector,
        trajectory: &JointTrajectory,
    ) -> Result<Spline, TrajectoryError> {
        let points = &trajectory.points;
        let first = points.first().ok_or(TrajectoryError::Empty)?;
        if points.len() > MAX_POINTS {
            return Err(TrajectoryError::TooManyPoints(points.len()));
        }
        let fields = |p: &TrajectoryPoint| (p.velocities.is_some(), p.accelerations.is_some());
        let order = match fields(first) {
            (false, false) => Order::Linear,
            (true, false) => Order::Cubic,
            (true, true) => Order::Quintic,
            (false, true) => return Err(TrajectoryError::AccelerationsWithoutVelocities),
        };
        let zero = JointVector::zeros();
        let mut knots = Vec::with_capacity(points.len() + 1);
        knots.push((0.0, *q_start, zero, zero));
        let mut first_at_start = false;
        for (i, p) in points.iter().enumerate() {
            if fields(p) != fields(first) {
                return Err(TrajectoryError::MixedFields { point: i });
            }
            let finite = |v: &JointVector| v.iter().all(|x| x.is_finite());
            if !p.time_from_start_secs.is_finite()
                || !finite(&p.positions)
                || !p.velocities.as_ref().is_none_or(finite)
                || !p.accelerations.as_ref().is_none_or(finite)
            {
                return Err(TrajectoryError::NotFinite { point: i });
            }
            let t = p.time_from_start_secs;
            let before = knots.last().map_or(0.0, |k| k.0);
            if i == 0 && t == 0.0 {
                // At the start: it must be where the arm is, at rest, and is the start.
                let off_rad = (p.positions - q_start).amax();
                if off_rad > START_TOLERANCE_RAD {
                    return Err(TrajectoryError::StartsElsewhere { off_rad });
                }
                let still = |v: &Option<JointVector>| v.is_none_or(|v| v.amax() == 0.0);
                if !still(&p.velocities) || !still(&p.accelerations) {
                    return Err(TrajectoryError::StartsMoving);
                }
                first_at_start = true;
                continue;
            }
            if t <= before {
                return Err(TrajectoryError::NotIncreasing { point: i, secs: t });
            }
            knots.push((
                t,
                p.positions,
                p.velocities.unwrap_or(zero),
                p.accelerations.unwrap_or(zero),
            ));
        }
        Ok(Spline {
            knots,
            order,
            first_at_start,
        })
    }

    /// Where it starts, rad (the arm, at rest).
    pub fn start(&self) -> JointVector {
        self.knots[0].1
    }

    /// The trajectory's duration, s of trajectory time.
    pub fn duration_secs(&self) -> f64 {
        self.knots.last().map_or(0.0, |k| k.0)
    }

    /// The trajectory at `t` s (clamped to its span), and the index of the point it is
    /// heading for (0-based, of the trajectory's points; exactly at a point, that point).
    pub fn sample(&self, t: f64) -> (Sample, usize) {
        let last = self.knots.len() - 1;
        let t = t.clamp(0.0, self.duration_secs());
        // The segment ending at the first knot at or after t.
        let end = self
            .knots
            .partition_point(|k| k.0 < t)
            .clamp(1, last.max(1));
        if last == 0 {
            let k = &self.knots[0];
            return (
                Sample {
                    q: k.1,
                    ..Sample::default()
                },
                0,
            );
        }
        let (t0, p0, v0, a0) = self.knots[end - 1];
        let (t1, p1, v1, a1) = self.knots[end];
        let (span, s) = (t1 - t0, t - t0);
        let mut out = Sample::default();
        for j in 0..6 {
            let (q, qd, qdd) = match self.order {
                Order::Linear => {
                    let v = (p1[j] - p0[j]) / span;
                    (p0[j] + v * s, v, 0.0)
                }
                Order::Cubic => {
                    let d = p1[j] - p0[j];
                    let c2 = (3.0 * d - (2.0 * v0[j] + v1[j]) * span) / (span * span);
                    let c3 = (-2.0 * d + (v0[j] + v1[j]) * span) / (span * span * span);
                    (
                        p0[j] + s * (v0[j] + s * (c2 + s * c3)),
                        v0[j] + s * (2.0 * c2 + 3.0 * c3 * s),
                        2.0 * c2 + 6.0 * c3 * s,
                    )
                }
                Order::Quintic => {
                    // What is left of the position, velocity and acceleration once the
                    // start's own terms are taken out, and the three higher coefficients
                    // that make them up at the segment's end.
                    let c2 = 0.5 * a0[j];
                    let left_q = p1[j] - p0[j] - v0[j] * span - c2 * span * span;
                    let left_v = v1[j] - v0[j] - a0[j] * span;
                    let left_a = a1[j] - a0[j];
                    let (t2, t3) = (span * span, span * span * span);
                    let c3 = (10.0 * left_q - 4.0 * left_v * span + 0.5 * left_a * t2) / t3;
                    let c4 = (-15.0 * left_q + 7.0 * left_v * span - left_a * t2) / (t3 * span);
                    let c5 = (6.0 * left_q - 3.0 * left_v * span + 0.5 * left_a * t2) / (t3 * t2);
                    (
                        p0[j] + s * (v0[j] + s * (c2 + s * (c3 + s * (c4 + s * c5)))),
                        v0[j] + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5))),
                        2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5)),
                    )
                }
            };
            out.q[j] = q;
            out.qd[j] = qd;
            out.qdd[j] = qdd;
        }
        if s >= span {
            // At a point: exactly there (the polynomials' rounding is an ulp or two).
            out.q = p1;
        }
        (out, end - usize::from(!self.first_at_start))
    }

    /// The trajectory times of the control ticks that follow it at `rate` (the speed
    /// slider's fraction) with `period_secs` ticks: `k·period·rate` for k = 1, 2, …, the
    /// last one its end exactly.
    pub fn tick_times(&self, period_secs: f64, rate: f64) -> impl Iterator<Item = f64> {
        let (end, step) = (self.duration_secs(), period_secs * rate);
        let ticks = (end / step - 1e-9).ceil().max(1.0) as u64;
        (1..=ticks).map(move |k| {
            if k == ticks {
                end
            } else {
                (k as f64 * step).min(end)
            }
        })
    }

    /// Checks that following it from `state` (the arm at rest where it starts) at `rate`
    /// breaks none of the controller's limits at any tick, nor in coming to rest after the
    /// last: each step as a program's step is checked (the joint limits, the hardware's
    /// speeds and acceleration, the safety cell).
    pub fn check(
        &self,
        state: &ControllerState,
        safety: &Safety,
        rate: f64,
    ) -> Result<(), TrajectoryError> {
        let controller_secs = self.duration_secs() / rate;
        if controller_secs > MAX_DURATION_SECS {
            return Err(TrajectoryError::TooLong {
                secs: controller_secs,
            });
        }
        let period = state.period_secs;
        let mut probe = state.clone();
        let mut before = JointVector::zeros();
        let mut step = |probe: &mut ControllerState, q: JointVector, at_secs: f64| {
            if let Some(reason) = probe.step_violation(&q, period, Some(&before), safety) {
                return Err(TrajectoryError::Limit { at_secs, reason });
            }
            before = (q - probe.q) / period;
            probe.q = q;
            Ok(())
        };
        for t in self.tick_times(period, rate) {
            step(&mut probe, self.sample(t).0.q, t)?;
        }
        let end = probe.q;
        step(&mut probe, end, self.duration_secs())
    }
}

/// How a followed trajectory ended.
#[derive(Clone, Debug, PartialEq)]
pub enum FollowOutcome {
    /// To its end.
    Succeeded,
    /// Cancelled: the arm was brought to rest.
    Canceled,
    /// Stopped before its end: a protective stop, another program, the dashboard's stop.
    Aborted(String),
}

/// Where a followed trajectory is.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Progress {
    /// Trajectory time, s.
    pub time_from_start_secs: f64,
    /// The trajectory there.
    pub desired: Sample,
    /// The arm's positions, rad.
    pub actual_q: JointVector,
    /// The arm's speeds, rad/s.
    pub actual_qd: JointVector,
    /// The point it is heading for.
    pub point: usize,
    /// The control tick.
    pub tick: u64,
}

/// A trajectory handed to the controller, and how following it goes: shared by the one
/// who asked ([`crate::server::SimServer::follow_trajectory`]) and the controller's program
/// that follows it.
#[derive(Debug)]
pub struct Following {
    pub(crate) spline: Spline,
    /// The speed slider's fraction when it was handed over.
    pub(crate) rate: f64,
    cancel: AtomicBool,
    started: AtomicBool,
    state: Mutex<(Progress, Option<FollowOutcome>)>,
}

impl Following {
    pub(crate) fn new(spline: Spline, rate: f64, start: Progress) -> Following {
        Following {
            spline,
            rate,
            cancel: AtomicBool::new(false),
            started: AtomicBool::new(false),
            state: Mutex::new((start, None)),
        }
    }

    /// Asks the controller to bring the arm to rest and end it.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Whether a cancel was asked.
    pub fn cancel_requested(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// The latest progress.
    pub fn progress(&self) -> Progress {
        lock(&self.state).0
    }

    /// How it ended (none while it goes on).
    pub fn outcome(&self) -> Option<FollowOutcome> {
        lock(&self.state).1.clone()
    }

    /// The trajectory's duration, s of trajectory time.
    pub fn duration_secs(&self) -> f64 {
        self.spline.duration_secs()
    }

    /// For the program: true once, for the one that follows it (or for the one that ends
    /// it unfollowed).
    pub(crate) fn start(&self) -> bool {
        !self.started.swap(true, Ordering::AcqRel)
    }

    /// Whether it was taken up.
    pub(crate) fn started(&self) -> bool {
        self.started.load(Ordering::Acquire)
    }

    pub(crate) fn report(&self, progress: Progress) {
        lock(&self.state).0 = progress;
    }

    /// Ends it (the first outcome stays).
    pub(crate) fn finish(&self, outcome: FollowOutcome) {
        let mut s = lock(&self.state);
        if s.1.is_none() {
            s.1 = Some(outcome);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(t: f64, q: f64, v: Option<f64>) -> TrajectoryPoint {
        TrajectoryPoint {
            time_from_start_secs: t,
            positions: JointVector::repeat(q),
            velocities: v.map(JointVector::repeat),
            accelerations: None,
        }
    }

    #[test]
    fn a_cubic_passes_through_each_point_with_its_velocity_and_is_smooth_between()
    -> Result<(), TrajectoryError> {
        let traj = JointTrajectory {
            points: vec![point(1.0, 0.2, Some(0.1)), point(2.5, -0.1, Some(0.0))],
        };
        let s = Spline::new(&JointVector::zeros(), &traj)?;
        for (t, q, v) in [(0.0, 0.0, 0.0), (1.0, 0.2, 0.1), (2.5, -0.1, 0.0)] {
            let (x, _) = s.sample(t);
            assert!(
                (x.q[3] - q).abs() < 1e-12 && (x.qd[3] - v).abs() < 1e-12,
                "{t}: {x:?}"
            );
        }
        // The velocity is the derivative of the position, the acceleration of the velocity.
        let h = 1e-6;
        // (Not at the point at 1 s: a cubic's acceleration steps there.)
        for k in (1..250).filter(|k| *k != 100) {
            let t = k as f64 * 0.01;
            let (a, b, c) = (s.sample(t - h).0, s.sample(t).0, s.sample(t + h).0);
            assert!(
                ((c.q[0] - a.q[0]) / (2.0 * h) - b.qd[0]).abs() < 1e-6,
                "{t}"
            );
            assert!(
                ((c.qd[0] - a.qd[0]) / (2.0 * h) - b.qdd[0]).abs() < 1e-5,
                "{t}"
            );
        }
        assert_eq!(s.sample(1.2).1, 1);
        let ticks: Vec<f64> = s.tick_times(0.002, 1.0).collect();
        assert_eq!(ticks.len(), 1250);
        assert_eq!(ticks.last(), Some(&2.5));
        Ok(())
    }

    #[test]
    fn a_quintic_meets_each_point_s_acceleration() -> Result<(), TrajectoryError> {
        let mut p = point(1.0, 0.3, Some(0.2));
        p.accelerations = Some(JointVector::repeat(-0.4));
        let mut end = point(2.0, 0.5, Some(0.0));
        end.accelerations = Some(JointVector::zeros());
        let s = Spline::new(
            &JointVector::zeros(),
            &JointTrajectory {
                points: vec![p, end],
            },
        )?;
        let (x, _) = s.sample(1.0);
        assert!(
            (x.q[0] - 0.3).abs() < 1e-12 && (x.qd[0] - 0.2).abs() < 1e-12,
            "{x:?}"
        );
        assert!((x.qdd[0] + 0.4).abs() < 1e-12, "{}", x.qdd[0]);
        assert!(s.sample(0.0).0.qdd[0].abs() < 1e-12);
        Ok(())
    }

    #[test]
    fn malformed_trajectories_are_refused_saying_why() -> Result<(), TrajectoryError> {
        let q0 = JointVector::zeros();
        let refused = |points| Spline::new(&q0, &JointTrajectory { points }).unwrap_err();
        assert_eq!(refused(vec![]), TrajectoryError::Empty);
        assert_eq!(
            refused(vec![point(1.0, 0.1, None), point(1.0, 0.2, None)]),
            TrajectoryError::NotIncreasing {
                point: 1,
                secs: 1.0
            }
        );
        assert_eq!(
            refused(vec![point(1.0, 0.1, None), point(2.0, 0.2, Some(0.0))]),
            TrajectoryError::MixedFields { point: 1 }
        );
        assert_eq!(
            refused(vec![point(0.0, 0.1, None)]),
            TrajectoryError::StartsElsewhere { off_rad: 0.1 }
        );
        assert_eq!(
            refused(vec![point(0.0, 0.0, Some(0.2)), point(1.0, 0.1, Some(0.0))]),
            TrajectoryError::StartsMoving
        );
        // A first point at 0 s is the start: the point heading for is then point 1.
        let s = Spline::new(
            &q0,
            &JointTrajectory {
                points: vec![point(0.0, 0.0, None), point(1.0, 0.1, None)],
            },
        )?;
        assert_eq!(s.sample(0.5).1, 1);
        assert_eq!(
            refused(vec![point(f64::NAN, 0.1, None)]),
            TrajectoryError::NotFinite { point: 0 }
        );
        assert!(
            refused(vec![point(-1.0, 0.1, None)])
                .to_string()
                .contains("not after")
        );
        Ok(())
    }
}
