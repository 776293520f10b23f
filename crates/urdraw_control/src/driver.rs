//! The one driver loop: it owns timing (move durations from the speed limits), the safety
//! gate before every send, the iteration cap, stroke-straightness measurement and logging.
//! The controllers ([`crate::controller`]) only propose the next joints.

use urdraw_kin::jacobian::det_body_jacobian;
use urdraw_kin::se3::pose_errors;
use urdraw_kin::{Base, JointVector, Pose, Tcp, fk};
use urdraw_robot::{RobotBackend, RobotState};

use crate::controller::{
    self, ControlError, ControllerOptions, Method, PoseError, Step, StepContext,
};
use crate::plan::{Interpolation, LegKind, Plan, distance_to_segment_m};
use crate::safety::Violation;

/// What happened, as it happens, in time order.
#[derive(Clone, Debug, PartialEq)]
pub enum Event<'a> {
    /// A move sent to the robot.
    Command {
        /// Robot clock when sent, s.
        t_secs: f64,
        /// The joint target, rad.
        q: &'a JointVector,
        /// The move's duration, s.
        duration_secs: f64,
    },
    /// A recorded robot state.
    State(&'a RobotState),
    /// A waypoint reached.
    Waypoint {
        /// Robot clock, s.
        t_secs: f64,
        /// Its report.
        report: &'a WaypointReport,
    },
    /// A controller iteration's pose error (before its move).
    Iteration {
        /// Robot clock, s.
        t_secs: f64,
        /// The waypoint whose leg this is.
        waypoint: &'a str,
        /// The error.
        err: &'a PoseError,
    },
    /// A notice that is not an error (singularity damping engaged, …).
    Message {
        /// Robot clock, s.
        t_secs: f64,
        /// The text.
        text: &'a str,
    },
    /// The run failed.
    Error {
        /// Robot clock, s.
        t_secs: f64,
        /// The one-line reason.
        message: &'a str,
    },
}

/// Receives the events of a run (the CLI writes them as JSON lines).
pub trait EventSink {
    /// One event.
    fn event(&mut self, event: &Event<'_>);

    /// Whether the run must stop (a user pressed STOP in a live view): asked before every
    /// command, so the run stops within a tick — the driver then stops the robot and the
    /// run fails with [`RunError::Stopped`]. A convenience, not a safety function.
    fn cancelled(&self) -> bool {
        false
    }
}

/// A sink that drops everything.
pub struct NullSink;

impl EventSink for NullSink {
    fn event(&mut self, _event: &Event<'_>) {}
}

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
    /// Working joint speed limit, rad/s (default 1.0).
    pub speed_limit_rad_per_s: [f64; 6],
    /// Pen speed limit, m/s (default 0.25, URScript `movel`'s).
    pub tcp_speed_limit_m_per_s: f64,
    /// Working joint acceleration limit, rad/s² (default 1.4, URScript `movej`'s).
    pub accel_limit_rad_per_s2: [f64; 6],
    /// Pen acceleration limit, m/s² (default 1.2, URScript `movel`'s).
    pub tcp_accel_limit_m_per_s2: f64,
    /// Pause after each waypoint, s (default 0).
    pub settle_secs: f64,
    /// Preflight: every target must keep `|det J_b|` at least this (default 1e-4, a hundred
    /// times the singular threshold).
    pub det_margin: f64,
}

impl DriveOptions {
    /// urdraw's defaults for `method`: the plan time-parametrised under the working limits
    /// (corners blended within 0.1 mm) and tracked at every tick
    /// ([`Interpolation::Tracked`]).
    pub fn new(method: Method) -> Self {
        Self {
            interpolation: Interpolation::Tracked {
                corner_tolerance_m: crate::trajectory::PathOptions::default().corner_tolerance_m,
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
            speed_limit_rad_per_s: [1.0; 6],
            tcp_speed_limit_m_per_s: 0.25,
            accel_limit_rad_per_s2: [1.4; 6],
            tcp_accel_limit_m_per_s2: 1.2,
            settle_secs: 0.0,
            det_margin: 1e-4,
        }
    }

    /// The working limits as the trajectory layer takes them.
    pub fn motion_limits(&self) -> crate::trajectory::MotionLimits {
        crate::trajectory::MotionLimits {
            joint_speed_rad_per_s: self.speed_limit_rad_per_s,
            joint_accel_rad_per_s2: self.accel_limit_rad_per_s2,
            tcp_speed_m_per_s: self.tcp_speed_limit_m_per_s,
            tcp_accel_m_per_s2: self.tcp_accel_limit_m_per_s2,
        }
    }

    /// How the trajectory layer builds paths for these options.
    pub fn path_options(&self) -> crate::trajectory::PathOptions {
        let mut o = crate::trajectory::PathOptions {
            tick_secs: self.tick_secs,
            ..crate::trajectory::PathOptions::default()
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

/// How one waypoint went.
#[derive(Clone, Debug, PartialEq)]
pub struct WaypointReport {
    /// Its name.
    pub name: String,
    /// `d_SO3` at arrival.
    pub d_so3: f64,
    /// `d_R3` at arrival, m.
    pub d_r3_m: f64,
    /// Controller steps (moves) on the leg to it.
    pub iterations: usize,
    /// Robot time spent on the leg, s.
    pub time_secs: f64,
    /// Whether it was reached within tolerance.
    pub reached: bool,
}

/// A robot backend's error, whole (its message and source chain) but with its type erased,
/// so that a [`RunReport`] does not depend on the backend. Two are equal when their messages
/// are.
#[derive(Clone, Debug)]
pub struct BackendError(std::sync::Arc<dyn std::error::Error + Send + Sync>);

impl BackendError {
    /// Wraps a backend's error.
    pub fn new(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self(std::sync::Arc::new(error))
    }

    /// The backend's error, to downcast to its type.
    pub fn get(&self) -> &(dyn std::error::Error + Send + Sync + 'static) {
        self.0.as_ref()
    }
}

impl std::fmt::Display for BackendError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for BackendError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

impl PartialEq for BackendError {
    fn eq(&self, other: &Self) -> bool {
        self.0.to_string() == other.0.to_string()
    }
}

/// `a; b; c`: the violations of one check, each naming body, face and distance.
pub fn join_violations(violations: &[Violation]) -> String {
    let text: Vec<String> = violations.iter().map(Violation::to_string).collect();
    text.join("; ")
}

/// Why a run stopped early. Every variant names the waypoint whose leg it was on.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The control method could not propose a step (IK found no usable solution, RR met a
    /// singularity with `--singularity abort`, …).
    #[error("{} at waypoint {waypoint}: {error}", method.name())]
    Control {
        /// The method.
        method: Method,
        /// The waypoint.
        waypoint: String,
        /// Why.
        error: ControlError,
    },
    /// The method took [`DriveOptions::max_iterations`] steps on one leg without converging.
    #[error(
        "{}: iteration cap {cap} reached on the way to waypoint {waypoint} (error {v_m:.3e} m, {w_rad:.3e} rad); robot stopped",
        method.name()
    )]
    IterationCap {
        /// The method.
        method: Method,
        /// The cap.
        cap: usize,
        /// The waypoint.
        waypoint: String,
        /// The linear error when it stopped, m.
        v_m: f64,
        /// The angular error when it stopped, rad.
        w_rad: f64,
    },
    /// The safety gate refused a step; nothing was sent.
    #[error(
        "safety: the move toward waypoint {waypoint} was not sent: at {:.0}% of it, {}",
        at_fraction * 100.0,
        join_violations(violations)
    )]
    Unsafe {
        /// The waypoint.
        waypoint: String,
        /// Where along the move (0..=1) the first bad sample is.
        at_fraction: f64,
        /// What it breaks.
        violations: Vec<Violation>,
    },
    /// The robot refused or failed a move.
    #[error("robot refused the move toward waypoint {waypoint}: {error}")]
    MoveRefused {
        /// The waypoint.
        waypoint: String,
        /// The backend's error.
        error: BackendError,
    },
    /// The joints could not be read.
    #[error("cannot read the joints: {0}")]
    ReadJoints(BackendError),
    /// The robot failed while finishing a leg's queued moves.
    #[error("robot failed at waypoint {waypoint}: {error}")]
    Settle {
        /// The waypoint.
        waypoint: String,
        /// The backend's error.
        error: BackendError,
    },
    /// The robot refused the settle pause after a waypoint.
    #[error("robot refused the settle pause: {0}")]
    Hold(BackendError),
    /// The plan could not be time-parametrised from where the robot stands (tracked motion;
    /// the preflight checks the same before anything moves).
    #[error("{0}")]
    Trajectory(PreflightError),
    /// The sink asked the run to stop ([`EventSink::cancelled`]); the robot was stopped.
    #[error("stopped by user on the way to waypoint {waypoint}")]
    Stopped {
        /// The waypoint.
        waypoint: String,
    },
}

/// A run that stopped early: why, and whether stopping the robot failed too.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{error}{}", stop_error.as_ref().map(|e| format!("; stopping the robot also failed: {e}")).unwrap_or_default())]
pub struct RunFailure {
    /// Why it stopped.
    pub error: RunError,
    /// The error of the stop that followed, if it failed.
    pub stop_error: Option<BackendError>,
}

/// Whether a run finished.
#[derive(Clone, Debug, PartialEq)]
pub enum RunStatus {
    /// Every waypoint reached.
    Ok,
    /// Stopped early.
    Failed(RunFailure),
}

/// Everything measured in one run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunReport {
    /// The method.
    pub method: Method,
    /// Finished or why not.
    pub status: RunStatus,
    /// One per waypoint reached (or attempted, with `reached = false`).
    pub waypoints: Vec<WaypointReport>,
    /// Largest distance of the pen tip from its stroke's straight segment over every
    /// recorded state on a stroke, m.
    pub max_stroke_deviation_m: f64,
    /// Robot time from the first command to the end, s.
    pub duration_secs: f64,
    /// Safety violations that stopped a move (none were sent).
    pub safety_violations: Vec<Violation>,
    /// Notices (damping engaged, …).
    pub messages: Vec<String>,
    /// The smallest `|det J_b|` over every recorded state.
    pub min_abs_det_jb: f64,
    /// Controller steps in total.
    pub iterations: usize,
    /// Pen-down (stroke) path length of the planned drawing, m.
    pub pen_down_length_m: f64,
    /// Pen-up (travel) path length of the planned drawing, m.
    pub pen_up_length_m: f64,
    /// The planned drawing time of tracked motion, s (`None` when regulating).
    pub planned_duration_secs: Option<f64>,
    /// The time-optimal bound of the same paths under the same limits, s (tracked motion).
    pub time_optimal_duration_secs: Option<f64>,
    /// Motion measured from the recorded states (finite differences).
    pub motion: MotionMeasures,
    /// JT's inner iterations in total (tracked motion; 0 otherwise).
    pub inner_iterations: usize,
    /// Commands that reached a streaming robot after it had run out of them
    /// ([`RobotBackend::late_commands`]): each a tick the arm was not fed.
    pub late_commands: usize,
}

/// The largest speeds and accelerations in the recorded states, by finite differences of
/// consecutive states (their own time stamps).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotionMeasures {
    /// Joint speed, rad/s.
    pub max_joint_speed_rad_per_s: f64,
    /// Joint acceleration, rad/s².
    pub max_joint_accel_rad_per_s2: f64,
    /// Pen speed, m/s.
    pub max_tcp_speed_m_per_s: f64,
    /// Pen acceleration, m/s².
    pub max_tcp_accel_m_per_s2: f64,
}

/// Finite differences over the stream of recorded states.
#[derive(Clone, Debug, Default)]
pub(crate) struct MotionMeter {
    /// The last state and the one before: time, joints, pen position.
    last: Option<(f64, JointVector, urdraw_kin::Vec3)>,
    before: Option<(f64, JointVector, urdraw_kin::Vec3)>,
    pub(crate) measures: MotionMeasures,
}

impl MotionMeter {
    pub(crate) fn add(&mut self, t: f64, q: JointVector, pen: urdraw_kin::Vec3) {
        if let Some((t1, q1, p1)) = self.last {
            let dt = t - t1;
            if dt <= 0.0 {
                return;
            }
            let m = &mut self.measures;
            m.max_joint_speed_rad_per_s = m.max_joint_speed_rad_per_s.max(((q - q1) / dt).amax());
            m.max_tcp_speed_m_per_s = m.max_tcp_speed_m_per_s.max((pen - p1).norm() / dt);
            if let Some((t0, q0, p0)) = self.before {
                let (h1, h2) = (t1 - t0, dt);
                let scale = 2.0 / (h1 + h2);
                let qa = ((q - q1) / h2 - (q1 - q0) / h1) * scale;
                let pa = ((pen - p1) / h2 - (p1 - p0) / h1) * scale;
                m.max_joint_accel_rad_per_s2 = m.max_joint_accel_rad_per_s2.max(qa.amax());
                m.max_tcp_accel_m_per_s2 = m.max_tcp_accel_m_per_s2.max(pa.norm());
            }
        }
        self.before = self.last;
        self.last = Some((t, q, pen));
    }
}

/// A leg of the plan: its kind and the straight segment it follows.
pub(crate) struct Leg {
    pub(crate) kind: LegKind,
    pub(crate) from: urdraw_kin::Vec3,
    pub(crate) to: urdraw_kin::Vec3,
    /// Tracked motion: the waypoint indices `first..=last` of the whole pen-down stroke the
    /// leg is on. The arm passes its corners in motion, and a network robot's states lag the
    /// commands that reported them: a state is measured against the stroke's polyline, not
    /// the one segment clamped at its ends.
    pub(crate) stroke: Option<(usize, usize)>,
}

impl Leg {
    /// No leg (before the first waypoint, during a settle pause).
    pub(crate) fn idle() -> Self {
        Leg {
            kind: LegKind::Travel,
            from: urdraw_kin::Vec3::zeros(),
            to: urdraw_kin::Vec3::zeros(),
            stroke: None,
        }
    }

    /// The leg ending at waypoint `index` of `plan`.
    pub(crate) fn of(plan: &Plan, index: usize) -> Self {
        let at = |i: usize| plan.waypoints.get(i).map(|w| w.base_from_tcp.translation());
        match (index.checked_sub(1).and_then(at), at(index)) {
            (Some(from), Some(to)) => {
                let kind = plan.leg_kind(index);
                let on_board = |i: usize| plan.waypoints.get(i).is_some_and(|w| w.on_board);
                let stroke = (kind == LegKind::Stroke).then(|| {
                    let mut first = index - 1;
                    while first > 0 && on_board(first - 1) {
                        first -= 1;
                    }
                    let mut last = index;
                    while on_board(last + 1) {
                        last += 1;
                    }
                    (first, last)
                });
                Leg {
                    kind,
                    from,
                    to,
                    stroke,
                }
            }
            _ => Leg::idle(),
        }
    }
}

/// The state of one run: the backend, where events go, what is measured.
pub(crate) struct Runner<'a, 'c, B: RobotBackend> {
    pub(crate) backend: &'a mut B,
    pub(crate) ctx: &'a StepContext<'c>,
    pub(crate) options: &'a DriveOptions,
    pub(crate) sink: &'a mut dyn EventSink,
    pub(crate) report: RunReport,
    pub(crate) damping_reported: bool,
    /// The backend's late commands before this run.
    pub(crate) late_before: usize,
    /// The plan's waypoint positions in `base`, m.
    pub(crate) positions: Vec<urdraw_kin::Vec3>,
    pub(crate) meter: MotionMeter,
}

impl<'a, 'c, B: RobotBackend> Runner<'a, 'c, B> {
    pub(crate) fn new(
        backend: &'a mut B,
        ctx: &'a StepContext<'c>,
        plan: &Plan,
        options: &'a DriveOptions,
        sink: &'a mut dyn EventSink,
    ) -> Self {
        let (pen_down_length_m, pen_up_length_m) = planned_lengths_m(plan, &options.interpolation);
        let backend_late = backend.late_commands();
        Runner {
            backend,
            ctx,
            options,
            sink,
            report: RunReport {
                method: options.method,
                status: RunStatus::Ok,
                waypoints: Vec::new(),
                max_stroke_deviation_m: 0.0,
                duration_secs: 0.0,
                safety_violations: Vec::new(),
                messages: Vec::new(),
                min_abs_det_jb: f64::INFINITY,
                iterations: 0,
                pen_down_length_m,
                pen_up_length_m,
                planned_duration_secs: None,
                time_optimal_duration_secs: None,
                motion: MotionMeasures::default(),
                inner_iterations: 0,
                late_commands: 0,
            },
            damping_reported: false,
            late_before: backend_late,
            positions: plan
                .waypoints
                .iter()
                .map(|w| w.base_from_tcp.translation())
                .collect(),
            meter: MotionMeter::default(),
        }
    }

    pub(crate) fn drain(&mut self, leg: &Leg) {
        for state in self.backend.drain_states() {
            self.sink.event(&Event::State(&state));
            let abs_det = det_body_jacobian(self.ctx.model, &state.q).abs();
            self.report.min_abs_det_jb = self.report.min_abs_det_jb.min(abs_det);
            let pen =
                fk::base_from_tcp(self.ctx.model, self.ctx.tool0_from_tcp, &state.q).translation();
            self.meter.add(state.t_secs, state.q, pen);
            if leg.kind == LegKind::Stroke {
                let mut d = distance_to_segment_m(&pen, &leg.from, &leg.to);
                if let Some((first, last)) = leg.stroke {
                    for w in self.positions[first..=last].windows(2) {
                        d = d.min(distance_to_segment_m(&pen, &w[0], &w[1]));
                    }
                }
                self.report.max_stroke_deviation_m = self.report.max_stroke_deviation_m.max(d);
            }
        }
    }

    /// Sends the rest-to-rest joint-space move from `q` to `q_next` as one command per tick
    /// ([`crate::trajectory::joint_move`]).
    pub(crate) fn send_joint_move(
        &mut self,
        q: &JointVector,
        q_next: &JointVector,
        waypoint: &str,
        leg: &Leg,
    ) -> Result<(), RunError> {
        let tick = self.options.tick_secs;
        let limits = self.options.motion_limits();
        for target in crate::trajectory::joint_move(self.ctx, q, q_next, &limits, tick) {
            self.command(&target, tick, waypoint)?;
            self.drain(leg);
        }
        Ok(())
    }

    /// One command: logged, then sent.
    pub(crate) fn command(
        &mut self,
        q: &JointVector,
        duration_secs: f64,
        waypoint: &str,
    ) -> Result<(), RunError> {
        if self.sink.cancelled() {
            return Err(RunError::Stopped {
                waypoint: waypoint.to_string(),
            });
        }
        self.sink.event(&Event::Command {
            t_secs: self.backend.time_secs(),
            q,
            duration_secs,
        });
        self.backend
            .move_joints(q, duration_secs)
            .map_err(|e| RunError::MoveRefused {
                waypoint: waypoint.to_string(),
                error: BackendError::new(e),
            })
    }

    /// The report, with the run's duration and what the meter measured.
    pub(crate) fn finish(mut self, t_start: f64, q: &JointVector) -> RunReport {
        self.report.duration_secs = self.backend.time_secs() - t_start;
        let late = self.backend.late_commands() - self.late_before;
        if late > 0 {
            self.report.late_commands = late;
            self.report.messages.push(format!(
                "{late} commands reached the robot after it had run out of them: the arm was not fed for those ticks (a slow or loaded computer)"
            ));
        }
        if self.report.min_abs_det_jb == f64::INFINITY {
            self.report.min_abs_det_jb = det_body_jacobian(self.ctx.model, q).abs();
        }
        self.report.motion = self.meter.measures;
        self.report
    }

    pub(crate) fn fail(&mut self, error: RunError) {
        let t_secs = self.backend.time_secs();
        self.sink.event(&Event::Error {
            t_secs,
            message: &error.to_string(),
        });
        // Stop where it is; a stop that fails is reported with the original reason.
        let stop_error = self.backend.stop().err().map(BackendError::new);
        self.report.status = RunStatus::Failed(RunFailure { error, stop_error });
    }

    fn duration_secs(&self, q: &JointVector, q_next: &JointVector) -> f64 {
        move_duration_secs(self.ctx, self.options, q, q_next)
    }

    /// Drives to one target (the pen pose in `base`), counting the steps.
    fn reach(
        &mut self,
        q: &mut JointVector,
        target: &Pose<Base, Tcp>,
        waypoint: &str,
        leg: &Leg,
        iterations: &mut usize,
    ) -> Result<(), RunError> {
        let options = self.options;
        loop {
            let step = controller::step(options.method, &options.controller, self.ctx, q, target)
                .map_err(|error: ControlError| RunError::Control {
                method: options.method,
                waypoint: waypoint.to_string(),
                error,
            })?;
            let (q_next, err, damping) = match step {
                Step::Converged { .. } => return Ok(()),
                Step::Move {
                    q_next,
                    err,
                    damping,
                    ..
                } => (q_next, err, damping),
            };
            let t_secs = self.backend.time_secs();
            self.sink.event(&Event::Iteration {
                t_secs,
                waypoint,
                err: &err,
            });
            if damping > 0.0 && !self.damping_reported {
                self.damping_reported = true;
                let text = format!(
                    "near a singularity on the way to {waypoint}: damped least squares engaged (lambda {damping:.3e})"
                );
                self.sink.event(&Event::Message {
                    t_secs,
                    text: &text,
                });
                self.report.messages.push(text);
            }
            // The cap counts the steps sent: the one over it is not sent, nor counted.
            if *iterations >= options.max_iterations {
                return Err(RunError::IterationCap {
                    method: options.method,
                    cap: options.max_iterations,
                    waypoint: waypoint.to_string(),
                    v_m: err.v_m,
                    w_rad: err.w_rad,
                });
            }
            *iterations += 1;
            self.report.iterations += 1;
            let duration = self.duration_secs(q, &q_next);
            // The step's path is the joint-space line, checked whole before any of it is sent.
            if let Err((at, violations)) = self.ctx.safety.check_move(
                self.ctx.model,
                self.ctx.tool0_from_tcp,
                q,
                &q_next,
                duration,
            ) {
                self.report
                    .safety_violations
                    .extend(violations.iter().cloned());
                return Err(RunError::Unsafe {
                    waypoint: waypoint.to_string(),
                    at_fraction: at,
                    violations,
                });
            }
            let _ = t_secs;
            self.send_joint_move(q, &q_next, waypoint, leg)?;
            *q = self
                .backend
                .read_joints()
                .map_err(|e| RunError::ReadJoints(BackendError::new(e)))?;
            if options.method == Method::Ik {
                return Ok(()); // IK lands on the target exactly
            }
        }
    }
}

/// The duration of a move from `q` to `q_next`: every joint under its speed limit and the
/// pen under its speed limit, rounded up to whole control ticks (at least one), s.
pub fn move_duration_secs(
    ctx: &StepContext<'_>,
    options: &DriveOptions,
    q: &JointVector,
    q_next: &JointVector,
) -> f64 {
    let joints = (0..6)
        .map(|i| (q_next[i] - q[i]).abs() / options.speed_limit_rad_per_s[i])
        .fold(0.0, f64::max);
    let p0 = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q).translation();
    let p1 = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q_next).translation();
    let pen = (p1 - p0).norm() / options.tcp_speed_limit_m_per_s;
    let ticks = (joints.max(pen) / options.tick_secs * (1.0 + 1e-12))
        .ceil()
        .max(1.0);
    ticks * options.tick_secs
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

/// Runs `plan` on `backend` with `options.method`, from wherever the robot stands.
///
/// Never panics and never returns early without a report: a failure stops the robot and is
/// recorded in [`RunReport::status`] and as an [`Event::Error`].
pub fn run<B: RobotBackend>(
    backend: &mut B,
    ctx: &StepContext<'_>,
    plan: &Plan,
    options: &DriveOptions,
    sink: &mut dyn EventSink,
) -> RunReport {
    if let Interpolation::Tracked { .. } = options.interpolation {
        let q0 = match backend.read_joints() {
            Ok(q) => q,
            Err(e) => {
                let mut runner = Runner::new(backend, ctx, plan, options, sink);
                runner.fail(RunError::ReadJoints(BackendError::new(e)));
                return runner.report;
            }
        };
        return match crate::trajectory::plan_trajectory(
            ctx,
            plan,
            &q0,
            &options.motion_limits(),
            &options.path_options(),
            options.det_margin,
        ) {
            Ok(trajectory) => crate::tracking::run(backend, ctx, plan, &trajectory, options, sink),
            Err(e) => {
                let mut runner = Runner::new(backend, ctx, plan, options, sink);
                runner.fail(RunError::Trajectory(e));
                runner.report
            }
        };
    }
    let mut runner = Runner::new(backend, ctx, plan, options, sink);
    let t_start = runner.backend.time_secs();
    let mut q = match runner.backend.read_joints() {
        Ok(q) => q,
        Err(e) => {
            runner.fail(RunError::ReadJoints(BackendError::new(e)));
            return runner.report;
        }
    };
    let idle = Leg::idle();
    runner.drain(&idle);
    for (index, waypoint) in plan.waypoints.iter().enumerate() {
        let from: Pose<Base, Tcp> = if index == 0 {
            fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, &q)
        } else {
            plan.waypoints[index - 1].base_from_tcp
        };
        let leg = Leg {
            kind: plan.leg_kind(index),
            from: from.translation(),
            to: waypoint.base_from_tcp.translation(),
            // Regulation stops at every waypoint: its own segment is the measure.
            stroke: None,
        };
        debug_assert!(index == 0 || Leg::of(plan, index).to == leg.to);
        let t_leg = runner.backend.time_secs();
        let mut iterations = 0;
        let mut outcome = Ok(());
        for target in plan.leg_targets(index, &from, &options.interpolation) {
            outcome = runner.reach(&mut q, &target, &waypoint.name, &leg, &mut iterations);
            if outcome.is_err() {
                break;
            }
        }
        // Every state of this leg is in before the next leg starts (a pipelining backend
        // finishes its queued steps here), so that stroke straightness is measured on the
        // right segment.
        if outcome.is_ok() {
            if let Err(e) = runner.backend.settle() {
                outcome = Err(RunError::Settle {
                    waypoint: waypoint.name.clone(),
                    error: BackendError::new(e),
                });
            } else {
                runner.drain(&leg);
                if let Ok(measured) = runner.backend.read_joints() {
                    q = measured;
                }
            }
        }
        let reached_pose = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, &q);
        let (d_so3, d_r3_m) = pose_errors(&reached_pose, &waypoint.base_from_tcp);
        let report = WaypointReport {
            name: waypoint.name.clone(),
            d_so3,
            d_r3_m,
            iterations,
            time_secs: runner.backend.time_secs() - t_leg,
            reached: outcome.is_ok(),
        };
        if outcome.is_ok() {
            runner.sink.event(&Event::Waypoint {
                t_secs: runner.backend.time_secs(),
                report: &report,
            });
        }
        runner.report.waypoints.push(report);
        if let Err(error) = outcome {
            runner.fail(error);
            break;
        }
        if options.settle_secs > 0.0 {
            if let Err(e) = runner.backend.hold(options.settle_secs) {
                runner.fail(RunError::Hold(BackendError::new(e)));
                break;
            }
            runner.drain(&idle);
        }
    }
    runner.finish(t_start, &q)
}

/// What the preflight's IK walk found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreflightReport {
    /// The joints at the end of the plan, rad.
    pub q_end: JointVector,
    /// The drawing time IK motion would take under the speed limits, s (an estimate for RR
    /// and JT, which take more, smaller steps).
    pub duration_secs: f64,
    /// The smallest `|det J_b|` over the targets.
    pub min_abs_det_jb: f64,
    /// How many targets were checked.
    pub targets: usize,
}

/// Why the preflight refused a plan.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PreflightReason {
    /// The start configuration breaks a safety limit.
    #[error("the start configuration is unsafe: {0}")]
    UnsafeStart(Violation),
    /// The start configuration is singular.
    #[error(
        "the start configuration is singular: |det J_b| = {abs_det:.3e} is below {threshold:.1e}"
    )]
    SingularStart {
        /// `|det J_b|` there.
        abs_det: f64,
        /// The singular threshold.
        threshold: f64,
    },
    /// IK has no usable solution for a target.
    #[error(transparent)]
    Control(#[from] ControlError),
    /// A target is within the singularity margin.
    #[error(
        "too close to a singularity: |det J_b| = {abs_det:.3e} is below the margin {margin:.1e}"
    )]
    NearSingular {
        /// `|det J_b|` there.
        abs_det: f64,
        /// The margin ([`DriveOptions::det_margin`]).
        margin: f64,
    },
    /// The arm would flip (elbow, wrist or shoulder) while the pen is down.
    #[error("the arm would change branch while the pen is down ({from} -> {to})")]
    BranchChange {
        /// The branch before.
        from: urdraw_kin::ik::Branch,
        /// The branch after.
        to: urdraw_kin::ik::Branch,
    },
    /// A move between targets breaks a safety limit along its path.
    #[error("unsafe path: {}", join_violations(.0))]
    UnsafePath(Vec<Violation>),
    /// The plan would need more points than the budget allows (checked before sampling).
    #[error(
        "the plan needs about {} {what}, over the limit of {limit}: draw less, or larger spacings",
        urdraw_kin::math::short(*count)
    )]
    TooLarge {
        /// What is counted.
        what: &'static str,
        /// The estimate.
        count: f64,
        /// The limit.
        limit: usize,
    },
}

/// Refuses a plan whose walk from `q_start` at `spacing_m` (pen down, in the air) would make
/// more than `limit` points of `what` ([`Plan::point_estimate`], nothing allocated), naming its
/// first waypoint.
pub fn check_budget(
    ctx: &StepContext<'_>,
    plan: &Plan,
    q_start: &JointVector,
    spacing_m: [f64; 2],
    what: &'static str,
    limit: usize,
) -> Result<(), PreflightError> {
    let from = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q_start);
    let count = plan.point_estimate(&from, spacing_m[0], spacing_m[1]);
    if count <= limit as f64 {
        return Ok(());
    }
    Err(PreflightError {
        waypoint: plan
            .waypoints
            .first()
            .map_or_else(|| "start".to_string(), |w| w.name.clone()),
        reason: PreflightReason::TooLarge { what, count, limit },
    })
}

/// The most targets a preflight walks (a straight leg's targets at its spacing): 10 million.
pub const MAX_PREFLIGHT_TARGETS: usize = 10_000_000;

/// A plan that cannot be drawn, found before anything moved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("preflight: waypoint {waypoint}: {reason}")]
pub struct PreflightError {
    /// The waypoint whose leg fails (the first waypoint's name for the start configuration).
    pub waypoint: String,
    /// Why.
    pub reason: PreflightReason,
}

/// The start configuration is safe and not singular, or the error naming the plan's first
/// waypoint.
pub fn check_start(
    ctx: &StepContext<'_>,
    plan: &Plan,
    options: &DriveOptions,
    q_start: &JointVector,
) -> Result<(), PreflightError> {
    let first = plan
        .waypoints
        .first()
        .map(|w| w.name.as_str())
        .unwrap_or("start");
    let fail = |reason: PreflightReason| PreflightError {
        waypoint: first.to_string(),
        reason,
    };
    if let Some(v) = ctx
        .safety
        .check_configuration(ctx.model, ctx.tool0_from_tcp, q_start)
        .into_iter()
        .next()
    {
        return Err(fail(PreflightReason::UnsafeStart(v)));
    }
    let abs_det = det_body_jacobian(ctx.model, q_start).abs();
    if abs_det < options.controller.det_threshold {
        return Err(fail(PreflightReason::SingularStart {
            abs_det,
            threshold: options.controller.det_threshold,
        }));
    }
    Ok(())
}

/// How the preflight walks the legs for `options`: the moves that method will send. IK with
/// point-to-point legs sends one joint-space move per waypoint, so those moves are checked
/// (a joint-space move bows, and the bow can leave the box); straight legs are walked through
/// their targets (at most 5 mm apart); RR and JT with point-to-point legs regulate along
/// (nearly) the straight line to each waypoint, so that line is walked.
pub fn preflight_walk(options: &DriveOptions) -> Interpolation {
    const WALK_SPACING_M: f64 = 0.005;
    match (options.method, options.interpolation) {
        (Method::Ik, Interpolation::PointToPoint) => Interpolation::PointToPoint,
        (_, Interpolation::Straight { spacing_m }) => Interpolation::Straight {
            spacing_m: spacing_m.min(WALK_SPACING_M),
        },
        // Tracked motion is checked by its parametrisation (`trajectory::plan_trajectory`);
        // walked here, it follows the straight legs.
        (_, Interpolation::PointToPoint | Interpolation::Tracked { .. }) => {
            Interpolation::Straight {
                spacing_m: WALK_SPACING_M,
            }
        }
    }
}

/// Checks the whole plan before anything moves: the start configuration is safe and not
/// singular, and IK (nearest safe, non-singular solution, 2π-aware) reaches every target of
/// every leg from `q_start` with every move between them passing the safety gate, every
/// target keeps `|det J_b| ≥ det_margin`, and no stroke changes IK branch (no elbow or wrist
/// flip while the pen is down). The legs are walked as [`preflight_walk`] says `options`'
/// method moves. Returns what the IK walk measured.
pub fn preflight(
    ctx: &StepContext<'_>,
    plan: &Plan,
    options: &DriveOptions,
    q_start: &JointVector,
) -> Result<PreflightReport, PreflightError> {
    let fail = |waypoint: &str, reason: PreflightReason| PreflightError {
        waypoint: waypoint.to_string(),
        reason,
    };
    check_start(ctx, plan, options, q_start)?;
    let walk = preflight_walk(options);
    if let Interpolation::Straight { spacing_m } = walk {
        check_budget(
            ctx,
            plan,
            q_start,
            [spacing_m; 2],
            "targets",
            MAX_PREFLIGHT_TARGETS,
        )?;
    }
    let abs_det = det_body_jacobian(ctx.model, q_start).abs();
    let mut q = *q_start;
    let ik_options = ControllerOptions {
        singularity: crate::controller::SingularityPolicy::Abort,
        ..options.controller
    };
    let mut current_branch = urdraw_kin::ik::branch_of(ctx.model, &q);
    let mut report = PreflightReport {
        q_end: q,
        duration_secs: 0.0,
        min_abs_det_jb: abs_det,
        targets: 0,
    };
    for (index, waypoint) in plan.waypoints.iter().enumerate() {
        let from = if index == 0 {
            fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, &q)
        } else {
            plan.waypoints[index - 1].base_from_tcp
        };
        let stroke = plan.leg_kind(index) == LegKind::Stroke;
        for target in plan.leg_targets(index, &from, &walk) {
            let step = controller::ik_step(&ik_options, ctx, &q, &target)
                .map_err(|e| fail(&waypoint.name, e.into()))?;
            if let (Step::Move { q_next, .. }, _) = step {
                let abs_det = det_body_jacobian(ctx.model, &q_next).abs();
                if abs_det < options.det_margin {
                    return Err(fail(
                        &waypoint.name,
                        PreflightReason::NearSingular {
                            abs_det,
                            margin: options.det_margin,
                        },
                    ));
                }
                let branch = urdraw_kin::ik::branch_of(ctx.model, &q_next);
                if stroke && branch != current_branch {
                    return Err(fail(
                        &waypoint.name,
                        PreflightReason::BranchChange {
                            from: current_branch,
                            to: branch,
                        },
                    ));
                }
                current_branch = branch;
                let duration = move_duration_secs(ctx, options, &q, &q_next);
                report.duration_secs += duration;
                report.min_abs_det_jb = report.min_abs_det_jb.min(abs_det);
                report.targets += 1;
                ctx.safety
                    .check_move(ctx.model, ctx.tool0_from_tcp, &q, &q_next, duration)
                    .map_err(|(_, v)| fail(&waypoint.name, PreflightReason::UnsafePath(v)))?;
                q = q_next;
            }
        }
    }
    report.q_end = q;
    Ok(report)
}
