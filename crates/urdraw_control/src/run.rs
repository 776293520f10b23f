//! What every run shares, tracked or regulated: its events and the sink they go to, its
//! report and errors, and the engine that sends commands, drains states and measures them
//! (`Runner`).

use urdraw_kin::jacobian::det_body_jacobian;
use urdraw_kin::{JointVector, fk};
use urdraw_robot::{RobotBackend, RobotState};

use crate::controller::{ControlError, Method, PoseError, StepContext};
use crate::options::DriveOptions;
use crate::plan::{LegKind, PenSpan, Plan, distance_to_segment_m, planned_lengths_m};
use crate::preflight::PreflightError;
use crate::safety::{Violation, join_violations};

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
    /// A pen starts drawing (a drawing of several pens, [`Plan::pens`]): at its first
    /// waypoint, before the hold of a pen change.
    Pen {
        /// Robot clock, s.
        t_secs: f64,
        /// Which pen, from where, and whether it is a change.
        span: &'a PenSpan,
    },
    /// A notice that is not an error (singularity damping engaged, a pen change, …).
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

    /// Whether the robot holds on at a pen change (`span`, a [`PenSpan::change`]), asked
    /// when the arm has come to rest there and again every [`HOLD_CHUNK_SECS`] of robot time
    /// held (`held_secs` so far): `true` while the pen is being changed. The default goes
    /// on at once, as a simulated pen needs no hand.
    fn holding(&mut self, span: &PenSpan, held_secs: f64) -> bool {
        let _ = (span, held_secs);
        false
    }
}

/// A pen change holds the arm in chunks of this much robot time, s, asking the sink between
/// them whether to go on (and whether the run is cancelled).
pub const HOLD_CHUNK_SECS: f64 = 0.1;

/// A sink that drops everything.
pub struct NullSink;

impl EventSink for NullSink {
    fn event(&mut self, _event: &Event<'_>) {}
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
    /// Force mode: no contact within the search depth at a stroke's start; the arm stopped
    /// there.
    #[error(
        "no contact within {depth_mm:.1} mm of the planned height at waypoint {waypoint} (--contact force); robot stopped"
    )]
    NoContact {
        /// The stroke's first waypoint.
        waypoint: String,
        /// How far it searched, mm.
        depth_mm: f64,
    },
    /// Force mode on a robot that reports no contact force.
    #[error(
        "--contact force needs a robot that reports the pen's contact force (the built-in simulator does); nothing was sent"
    )]
    NoForceSensing,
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
    /// The pen's contact over the pen-down states, when the robot reported a contact force.
    pub contact: Option<ContactMeasures>,
}

/// The pen's contact over the states recorded on strokes (pen down), from the contact force
/// the robot reported with each.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactMeasures {
    /// Inked length over the planned pen-down length, at most 1: the planned strokes'
    /// length between consecutive pen-down states (each placed on its stroke by projection)
    /// that both pressed with at least [`urdraw_robot::contact::INK_FORCE_N`].
    pub ink_coverage: f64,
    /// The smallest contact force over the pen-down states, N.
    pub min_contact_force_n: f64,
    /// The largest, N.
    pub max_contact_force_n: f64,
    /// The planned strokes' length, measured the same way, where the pen did not ink, m.
    pub contact_lost_m: f64,
}

impl RunError {
    /// `method`'s step failed on the way to `waypoint`.
    pub(crate) fn control(options: &DriveOptions, waypoint: &str, error: ControlError) -> Self {
        RunError::Control {
            method: options.method,
            waypoint: waypoint.to_string(),
            error,
        }
    }

    /// The iteration cap reached on the way to `waypoint`, `err` left.
    pub(crate) fn iteration_cap(options: &DriveOptions, waypoint: &str, err: &PoseError) -> Self {
        RunError::IterationCap {
            method: options.method,
            cap: options.max_iterations,
            waypoint: waypoint.to_string(),
            v_m: err.v_m,
            w_rad: err.w_rad,
        }
    }
}

/// Sums the contact measures state by state. Each pen-down state is placed on the planned
/// stroke by projection onto its leg (m along the plan's pen-down legs from the start), so
/// that the covered length is measured along the plan: a corner the tracked path blends
/// within its tolerance is no shorter for it.
#[derive(Clone, Debug, Default)]
pub(crate) struct ContactMeter {
    /// The pen-down length of the plan before each waypoint's leg ends, m (index: waypoint).
    planned_at_m: Vec<f64>,
    /// The last pen-down state: where along the plan, whether it inked.
    last: Option<(f64, bool)>,
    covered_m: f64,
    lost_m: f64,
    min_n: f64,
    max_n: f64,
    states: usize,
}

impl ContactMeter {
    /// For `plan`.
    pub(crate) fn new(plan: &Plan) -> Self {
        let mut planned_at_m = Vec::with_capacity(plan.waypoints.len());
        let mut total = 0.0;
        for i in 0..plan.waypoints.len() {
            if i > 0 && plan.leg_kind(i) == LegKind::Stroke {
                total += (plan.waypoints[i].base_from_tcp.translation()
                    - plan.waypoints[i - 1].base_from_tcp.translation())
                .norm();
            }
            planned_at_m.push(total);
        }
        Self {
            planned_at_m,
            ..Self::default()
        }
    }

    /// A state with its tip at `pen` and contact force `force_n`, on `leg`.
    pub(crate) fn add(&mut self, pen: urdraw_kin::Vec3, force_n: f64, leg: &Leg) {
        let start = leg
            .index
            .checked_sub(1)
            .and_then(|i| self.planned_at_m.get(i));
        let (LegKind::Stroke, Some(&start)) = (leg.kind, start) else {
            self.last = None;
            return;
        };
        let segment = leg.to - leg.from;
        let length = segment.norm();
        let along = if length > 0.0 {
            ((pen - leg.from).dot(&segment) / length).clamp(0.0, length)
        } else {
            0.0
        };
        let here = start + along;
        let inks = force_n >= urdraw_robot::contact::INK_FORCE_N;
        if let Some((before, inked)) = self.last {
            let d = (here - before).abs();
            if inked && inks {
                self.covered_m += d;
            } else {
                self.lost_m += d;
            }
        }
        if self.states == 0 {
            (self.min_n, self.max_n) = (force_n, force_n);
        }
        self.min_n = self.min_n.min(force_n);
        self.max_n = self.max_n.max(force_n);
        self.states += 1;
        self.last = Some((here, inks));
    }

    /// The measures, against the planned pen-down length; `None` without a pen-down state.
    pub(crate) fn measures(&self, pen_down_length_m: f64) -> Option<ContactMeasures> {
        (self.states > 0).then(|| ContactMeasures {
            ink_coverage: if pen_down_length_m > 0.0 {
                (self.covered_m / pen_down_length_m).min(1.0)
            } else {
                1.0
            },
            min_contact_force_n: self.min_n,
            max_contact_force_n: self.max_n,
            contact_lost_m: self.lost_m,
        })
    }
}

/// Below this ink coverage a run says so, with its numbers.
pub const MIN_INK_COVERAGE: f64 = 0.99;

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
#[derive(Clone, Copy)]
pub(crate) struct Leg {
    pub(crate) kind: LegKind,
    pub(crate) from: urdraw_kin::Vec3,
    pub(crate) to: urdraw_kin::Vec3,
    /// Tracked motion: the waypoint indices `first..=last` of the whole pen-down stroke the
    /// leg is on. The arm passes its corners in motion, and a network robot's states lag the
    /// commands that reported them: a state is measured against the stroke's polyline, not
    /// the one segment clamped at its ends.
    pub(crate) stroke: Option<(usize, usize)>,
    /// The waypoint it ends at (0: no leg).
    pub(crate) index: usize,
}

impl Leg {
    /// No leg (before the first waypoint, during a settle pause).
    pub(crate) fn idle() -> Self {
        Leg {
            kind: LegKind::Travel,
            from: urdraw_kin::Vec3::zeros(),
            to: urdraw_kin::Vec3::zeros(),
            stroke: None,
            index: 0,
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
                    index,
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
    pub(crate) contact: ContactMeter,
    /// The leg of the last states drained: the one a failure's last states belong to.
    pub(crate) last_leg: Leg,
    /// The contact force of the last state drained, N, when the robot reports one.
    pub(crate) last_force_n: Option<f64>,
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
                contact: None,
            },
            damping_reported: false,
            late_before: backend_late,
            positions: plan
                .waypoints
                .iter()
                .map(|w| w.base_from_tcp.translation())
                .collect(),
            meter: MotionMeter::default(),
            contact: ContactMeter::new(plan),
            last_leg: Leg::idle(),
            last_force_n: None,
        }
    }

    pub(crate) fn drain(&mut self, leg: &Leg) {
        self.last_leg = *leg;
        for state in self.backend.drain_states() {
            self.sink.event(&Event::State(&state));
            let abs_det = det_body_jacobian(self.ctx.model, &state.q).abs();
            self.report.min_abs_det_jb = self.report.min_abs_det_jb.min(abs_det);
            let pen =
                fk::base_from_tcp(self.ctx.model, self.ctx.tool0_from_tcp, &state.q).translation();
            self.meter.add(state.t_secs, state.q, pen);
            if let Some(f) = state.contact_force_n {
                self.contact.add(pen, f, leg);
            }
            self.last_force_n = state.contact_force_n;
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

    /// The safety gate: the joint-space line from `q` to `q_next` over `duration_secs`,
    /// checked whole before any of it is sent; its violations go into the report.
    pub(crate) fn check_move(
        &mut self,
        q: &JointVector,
        q_next: &JointVector,
        duration_secs: f64,
        waypoint: &str,
    ) -> Result<(), RunError> {
        let ctx = self.ctx;
        ctx.safety
            .check_move(ctx.model, ctx.tool0_from_tcp, q, q_next, duration_secs)
            .map_err(|(at, violations)| {
                self.report
                    .safety_violations
                    .extend(violations.iter().cloned());
                RunError::Unsafe {
                    waypoint: waypoint.to_string(),
                    at_fraction: at,
                    violations,
                }
            })
    }

    /// Sends the rest-to-rest joint-space move from `q` to `q_next` as one command per tick
    /// ([`crate::joint_move::joint_move`]).
    pub(crate) fn send_joint_move(
        &mut self,
        q: &JointVector,
        q_next: &JointVector,
        waypoint: &str,
        leg: &Leg,
    ) -> Result<(), RunError> {
        let tick = self.options.tick_secs;
        let limits = self.options.limits;
        for target in crate::joint_move::joint_move(self.ctx, q, q_next, &limits, tick) {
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

    /// Waypoint `index` of `plan` reached: the pen that starts there, if one does, as an
    /// event; for a pen change (the arm at rest there), a message and the hold, chunk by
    /// chunk, for as long as the sink asks ([`EventSink::holding`]).
    pub(crate) fn pen_at_waypoint(&mut self, plan: &Plan, index: usize) -> Result<(), RunError> {
        let Some(span) = plan.pens.iter().find(|p| p.from_waypoint == index) else {
            return Ok(());
        };
        let t_start = self.backend.time_secs();
        self.sink.event(&Event::Pen {
            t_secs: t_start,
            span,
        });
        if !span.change {
            return Ok(());
        }
        let text = span.change_text();
        self.sink.event(&Event::Message {
            t_secs: t_start,
            text: &text,
        });
        let waypoint = plan.waypoints.get(index).map_or("", |w| w.name.as_str());
        // Held where it came to rest: each chunk to the same joints, so that no servo error
        // accumulates over a long hold.
        let q_hold = self
            .backend
            .read_joints()
            .map_err(|e| RunError::ReadJoints(BackendError::new(e)))?;
        loop {
            let held_secs = self.backend.time_secs() - t_start;
            if !self.sink.holding(span, held_secs) {
                break;
            }
            // Cancelled (STOP, a signal) before each chunk, as every command is.
            self.command(&q_hold, HOLD_CHUNK_SECS, waypoint)?;
            self.drain(&Leg::idle());
        }
        let held_secs = self.backend.time_secs() - t_start;
        self.sink.event(&Event::Message {
            t_secs: self.backend.time_secs(),
            text: &format!("{}: going on after {held_secs:.1} s", span.label),
        });
        Ok(())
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
        self.report.contact = self.contact.measures(self.report.pen_down_length_m);
        if let Some(c) = self.report.contact
            && c.ink_coverage < MIN_INK_COVERAGE
        {
            self.report.messages.push(format!(
                "the ink covers {:.1}% of the planned pen-down length ({:.1} of {:.1} mm): contact was lost over {:.1} mm (contact force {:.2}–{:.2} N on the strokes)",
                c.ink_coverage * 100.0,
                c.ink_coverage * self.report.pen_down_length_m * 1e3,
                self.report.pen_down_length_m * 1e3,
                c.contact_lost_m * 1e3,
                c.min_contact_force_n,
                c.max_contact_force_n
            ));
        }
        self.report
    }

    pub(crate) fn fail(&mut self, error: RunError) {
        // The states up to the failure (a protective stop's last tick among them) first.
        let leg = self.last_leg;
        self.drain(&leg);
        let t_secs = self.backend.time_secs();
        self.sink.event(&Event::Error {
            t_secs,
            message: &error.to_string(),
        });
        // Stop where it is; a stop that fails is reported with the original reason.
        let stop_error = self.backend.stop().err().map(BackendError::new);
        self.report.status = RunStatus::Failed(RunFailure { error, stop_error });
    }
}
