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
use crate::plan::{Interpolation, LegKind, Plan, Target, distance_to_segment_m};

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
    /// Pen speed limit, m/s (default 0.25, UR's reduced-mode TCP speed).
    pub tcp_speed_limit_m_per_s: f64,
    /// Pause after each waypoint, s (default 0).
    pub settle_secs: f64,
    /// Preflight: every target must keep `|det J_b|` at least this (default 1e-4, a hundred
    /// times the singular threshold).
    pub det_margin: f64,
}

impl DriveOptions {
    /// urdraw's defaults for `method`: straight legs with targets every 5 mm (IK) or 1 mm
    /// (RR, JT, which converge to every target).
    pub fn new(method: Method) -> Self {
        Self {
            method,
            controller: ControllerOptions::default(),
            interpolation: Interpolation {
                straight: true,
                spacing_m: match method {
                    Method::Ik => 0.005,
                    Method::Rr | Method::Jt => 0.001,
                },
            },
            max_iterations: 100_000,
            tick_secs: 0.002,
            speed_limit_rad_per_s: [1.0; 6],
            tcp_speed_limit_m_per_s: 0.25,
            settle_secs: 0.0,
            det_margin: 1e-4,
        }
    }

    /// The original project's behaviour: 5 mm / 3° tolerances, gains 0.5 / 0.4, abort at
    /// singularities, point-to-point moves between the waypoints.
    pub fn matlab(method: Method) -> Self {
        Self {
            controller: ControllerOptions::matlab(),
            interpolation: Interpolation {
                straight: false,
                spacing_m: f64::INFINITY,
            },
            ..Self::new(method)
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

/// Whether a run finished.
#[derive(Clone, Debug, PartialEq)]
pub enum RunStatus {
    /// Every waypoint reached.
    Ok,
    /// Stopped early; the one-line reason.
    Failed(String),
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
    pub safety_violations: Vec<String>,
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
}

struct Leg {
    kind: LegKind,
    from: urdraw_kin::Vec3,
    to: urdraw_kin::Vec3,
}

struct Runner<'a, 'c, B: RobotBackend> {
    backend: &'a mut B,
    ctx: &'a StepContext<'c>,
    options: &'a DriveOptions,
    sink: &'a mut dyn EventSink,
    report: RunReport,
    damping_reported: bool,
}

impl<B: RobotBackend> Runner<'_, '_, B> {
    fn drain(&mut self, leg: &Leg) {
        for state in self.backend.drain_states() {
            self.sink.event(&Event::State(&state));
            let abs_det = det_body_jacobian(self.ctx.model, &state.q).abs();
            self.report.min_abs_det_jb = self.report.min_abs_det_jb.min(abs_det);
            if leg.kind == LegKind::Stroke {
                let pen = fk::base_from_tcp(self.ctx.model, self.ctx.tool0_from_tcp, &state.q)
                    .translation();
                let d = distance_to_segment_m(&pen, &leg.from, &leg.to);
                self.report.max_stroke_deviation_m = self.report.max_stroke_deviation_m.max(d);
            }
        }
    }

    fn fail(&mut self, message: String) {
        let t_secs = self.backend.time_secs();
        self.sink.event(&Event::Error {
            t_secs,
            message: &message,
        });
        // Stop where it is; a stop that fails is reported with the original reason.
        let message = match self.backend.stop() {
            Ok(()) => message,
            Err(e) => format!("{message}; stopping the robot also failed: {e}"),
        };
        self.report.status = RunStatus::Failed(message);
    }

    fn duration_secs(&self, q: &JointVector, q_next: &JointVector) -> f64 {
        move_duration_secs(self.ctx, self.options, q, q_next)
    }

    /// Drives to one target; returns the steps taken, or the failure message.
    fn reach(
        &mut self,
        q: &mut JointVector,
        target: &Target,
        waypoint: &str,
        leg: &Leg,
        iterations: &mut usize,
    ) -> Result<(), String> {
        let options = self.options;
        loop {
            let step = controller::step(
                options.method,
                &options.controller,
                self.ctx,
                q,
                &target.base_from_tcp,
            )
            .map_err(|e: ControlError| {
                format!("{} at waypoint {waypoint}: {e}", options.method.name())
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
                return Err(format!(
                    "{}: iteration cap {} reached on the way to waypoint {waypoint} (error {:.3e} m, {:.3e} rad); robot stopped",
                    options.method.name(),
                    options.max_iterations,
                    err.v_m,
                    err.w_rad
                ));
            }
            *iterations += 1;
            self.report.iterations += 1;
            let duration = self.duration_secs(q, &q_next);
            if let Err((at, violations)) = self.ctx.safety.check_move(
                self.ctx.model,
                self.ctx.tool0_from_tcp,
                q,
                &q_next,
                duration,
            ) {
                let text: Vec<String> = violations.iter().map(|v| v.to_string()).collect();
                self.report.safety_violations.extend(text.iter().cloned());
                return Err(format!(
                    "safety: the move toward waypoint {waypoint} was not sent: at {:.0}% of it, {}",
                    at * 100.0,
                    text.join("; ")
                ));
            }
            self.sink.event(&Event::Command {
                t_secs,
                q: &q_next,
                duration_secs: duration,
            });
            self.backend
                .move_joints(&q_next, duration)
                .map_err(|e| format!("robot refused the move toward waypoint {waypoint}: {e}"))?;
            self.drain(leg);
            *q = self
                .backend
                .read_joints()
                .map_err(|e| format!("cannot read the joints: {e}"))?;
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
            length += (t.base_from_tcp.translation() - previous).norm();
            previous = t.base_from_tcp.translation();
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
    let (pen_down_length_m, pen_up_length_m) = planned_lengths_m(plan, &options.interpolation);
    let mut runner = Runner {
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
        },
        damping_reported: false,
    };
    let t_start = runner.backend.time_secs();
    let mut q = match runner.backend.read_joints() {
        Ok(q) => q,
        Err(e) => {
            runner.fail(format!("cannot read the joints: {e}"));
            return runner.report;
        }
    };
    let idle = Leg {
        kind: LegKind::Travel,
        from: urdraw_kin::Vec3::zeros(),
        to: urdraw_kin::Vec3::zeros(),
    };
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
        };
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
                outcome = Err(format!("robot failed at waypoint {}: {e}", waypoint.name));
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
        if let Err(message) = outcome {
            runner.fail(message);
            break;
        }
        if options.settle_secs > 0.0 {
            if let Err(e) = runner.backend.hold(options.settle_secs) {
                runner.fail(format!("robot refused the settle pause: {e}"));
                break;
            }
            runner.drain(&idle);
        }
    }
    runner.report.duration_secs = runner.backend.time_secs() - t_start;
    if runner.report.min_abs_det_jb == f64::INFINITY {
        runner.report.min_abs_det_jb = det_body_jacobian(ctx.model, &q).abs();
    }
    runner.report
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

/// A plan that cannot be drawn, found before anything moved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("preflight: waypoint {waypoint}: {reason}")]
pub struct PreflightError {
    /// The waypoint whose leg fails (`start` for the start configuration).
    pub waypoint: String,
    /// Why.
    pub reason: String,
}

/// Checks the whole plan before anything moves: the start configuration is safe and not
/// singular, and IK (nearest safe, non-singular solution, 2π-aware) reaches every target of
/// every leg from `q_start` with every move between them passing the safety gate, every
/// target keeps `|det J_b| ≥ det_margin`, and no stroke changes IK branch (no elbow or wrist
/// flip while the pen is down). Returns what the IK walk measured.
pub fn preflight(
    ctx: &StepContext<'_>,
    plan: &Plan,
    options: &DriveOptions,
    q_start: &JointVector,
) -> Result<PreflightReport, PreflightError> {
    let fail = |waypoint: &str, reason: String| PreflightError {
        waypoint: waypoint.to_string(),
        reason,
    };
    let first = plan
        .waypoints
        .first()
        .map(|w| w.name.as_str())
        .unwrap_or("start");
    if let Some(v) = ctx
        .safety
        .check_configuration(ctx.model, ctx.tool0_from_tcp, q_start)
        .first()
    {
        return Err(fail(
            first,
            format!("the start configuration is unsafe: {v}"),
        ));
    }
    let abs_det = det_body_jacobian(ctx.model, q_start).abs();
    if abs_det < options.controller.det_threshold {
        return Err(fail(
            first,
            format!(
                "the start configuration is singular: |det J_b| = {abs_det:.3e} is below {:.1e}",
                options.controller.det_threshold
            ),
        ));
    }
    let mut q = *q_start;
    let ik_options = ControllerOptions {
        singularity: crate::controller::SingularityPolicy::Abort,
        ..options.controller
    };
    let straight = Interpolation {
        straight: true,
        spacing_m: options.interpolation.spacing_m.min(0.005),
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
        for target in plan.leg_targets(index, &from, &straight) {
            let step = controller::ik_step(&ik_options, ctx, &q, &target.base_from_tcp)
                .map_err(|e| fail(&waypoint.name, e.to_string()))?;
            if let (Step::Move { q_next, .. }, _) = step {
                let abs_det = det_body_jacobian(ctx.model, &q_next).abs();
                if abs_det < options.det_margin {
                    return Err(fail(
                        &waypoint.name,
                        format!(
                            "too close to a singularity: |det J_b| = {abs_det:.3e} is below the margin {:.1e}",
                            options.det_margin
                        ),
                    ));
                }
                let branch = urdraw_kin::ik::branch_of(ctx.model, &q_next);
                if stroke && branch != current_branch {
                    return Err(fail(
                        &waypoint.name,
                        format!(
                            "the arm would change branch while the pen is down ({current_branch} -> {branch})"
                        ),
                    ));
                }
                current_branch = branch;
                let duration = move_duration_secs(ctx, options, &q, &q_next);
                report.duration_secs += duration;
                report.min_abs_det_jb = report.min_abs_det_jb.min(abs_det);
                report.targets += 1;
                ctx.safety
                    .check_move(ctx.model, ctx.tool0_from_tcp, &q, &q_next, duration)
                    .map_err(|(_, v)| {
                        let text: Vec<String> = v.iter().map(|v| v.to_string()).collect();
                        fail(&waypoint.name, format!("unsafe path: {}", text.join("; ")))
                    })?;
                q = q_next;
            }
        }
    }
    report.q_end = q;
    Ok(report)
}
