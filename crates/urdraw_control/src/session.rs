//! The top of the crate: [`run`], the one place that chooses tracked or regulated motion,
//! and [`Session`], one drawing run by one or more methods in turn, each from the same start
//! configuration: the preflight for every way the methods move, then per method the approach
//! to the start, the run, and the ink from the recorded states.

use urdraw_kin::{JointVector, fk};
use urdraw_robot::contact::Contact;
use urdraw_robot::sim::{SimConfig, SimError, SimRobot};
use urdraw_robot::{DEFAULT_INK_DISTANCE_M, InkTrace, RobotBackend};

use crate::approach::{self, ApproachError};
use crate::controller::StepContext;
use crate::joint_move::MotionLimits;
use crate::options::{DriveOptions, PathOptions};
use crate::plan::{Interpolation, Plan};
use crate::preflight::{self, PreflightError, PreflightReport};
use crate::run::{BackendError, Event, EventSink, RunError, RunReport, Runner};
use crate::trajectory::{self, Trajectory};
use crate::{regulation, tracking};

/// Runs `plan` on `backend` with `options.method`, from wherever the robot stands: tracked
/// ([`Interpolation::Tracked`]: the plan time-parametrised from the robot's joints, then
/// followed tick by tick) or regulated (straight or point-to-point legs).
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
    drive(backend, ctx, plan, options, None, sink)
}

/// [`run`], following `trajectory` when the preflight already parametrised it.
fn drive<B: RobotBackend>(
    backend: &mut B,
    ctx: &StepContext<'_>,
    plan: &Plan,
    options: &DriveOptions,
    trajectory: Option<&Trajectory>,
    sink: &mut dyn EventSink,
) -> RunReport {
    let Interpolation::Tracked { .. } = options.interpolation else {
        return regulation::run(backend, ctx, plan, options, sink);
    };
    if let Some(t) = trajectory {
        return tracking::run(backend, ctx, plan, t, options, sink);
    }
    let planned = backend
        .read_joints()
        .map_err(|e| RunError::ReadJoints(BackendError::new(e)))
        .and_then(|q0| {
            trajectory::plan_trajectory(
                ctx,
                plan,
                &q0,
                &options.limits,
                &options.path_options(),
                options.det_margin,
            )
            .map_err(RunError::Trajectory)
        });
    match planned {
        Ok(t) => tracking::run(backend, ctx, plan, &t, options, sink),
        Err(error) => {
            let mut runner = Runner::new(backend, ctx, plan, options, sink);
            runner.fail(error);
            runner.report
        }
    }
}

/// What the preflight found, and the trajectories it parametrised (tracked motion), which
/// the runs then follow.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The first method's preflight report.
    pub report: PreflightReport,
    /// One trajectory per distinct set of limits and path options among the tracked methods.
    trajectories: Vec<(TrajectoryKey, Trajectory)>,
}

impl Prepared {
    /// The trajectory the tracked `options` follow.
    pub fn trajectory(&self, options: &DriveOptions) -> Option<&Trajectory> {
        let key = TrajectoryKey::of(options);
        self.trajectories
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, t)| t)
    }
}

/// What a trajectory depends on besides the plan and the start.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TrajectoryKey {
    limits: MotionLimits,
    path: PathOptions,
    det_margin: f64,
}

impl TrajectoryKey {
    fn of(options: &DriveOptions) -> Self {
        Self {
            limits: options.limits,
            path: options.path_options(),
            det_margin: options.det_margin,
        }
    }
}

/// What one method did.
#[derive(Clone, Debug, PartialEq)]
pub struct MethodRun {
    /// The driver's report.
    pub report: RunReport,
    /// The ink, from the recorded states: polylines on the board (x, y), m.
    pub ink: Vec<Vec<[f64; 2]>>,
    /// Each ink line's pen ([`crate::PenSpan::pen`]): the pen in the holder when the line
    /// began, by the run's pen events (all 0 for a plan without pens).
    pub ink_pens: Vec<usize>,
}

/// A plan and the methods that draw it, each from `q_start`.
#[derive(Clone, Debug)]
pub struct Session<'a> {
    /// The robot model, TCP and safety cell every method uses.
    pub ctx: StepContext<'a>,
    /// What to draw.
    pub plan: &'a Plan,
    /// Where every method starts, rad.
    pub q_start: JointVector,
    /// The methods, in run order.
    pub methods: &'a [DriveOptions],
}

impl Session<'_> {
    /// Checks the plan before anything moves, once for every distinct way the methods move:
    /// tracked motion by parametrising its trajectory ([`trajectory::plan_trajectory`],
    /// kept for the runs), regulation by [`preflight::preflight`]'s IK walk
    /// ([`preflight::preflight_walk`]: IK point to point in joint space, the rest along straight
    /// lines). Returns the first method's report, or the first failure.
    pub fn preflight(&self) -> Result<Prepared, PreflightError> {
        let mut first = None;
        let mut walked = Vec::new();
        let mut trajectories: Vec<(TrajectoryKey, Trajectory)> = Vec::new();
        for options in self.methods {
            if let Interpolation::Tracked { .. } = options.interpolation {
                let key = TrajectoryKey::of(options);
                if let Some((_, t)) = trajectories.iter().find(|(k, _)| *k == key) {
                    first.get_or_insert(report_of(t, &self.q_start));
                    continue;
                }
                preflight::check_start(&self.ctx, self.plan, options, &self.q_start)?;
                let t = trajectory::plan_trajectory(
                    &self.ctx,
                    self.plan,
                    &self.q_start,
                    &options.limits,
                    &options.path_options(),
                    options.det_margin,
                )?;
                first.get_or_insert(report_of(&t, &self.q_start));
                trajectories.push((key, t));
                continue;
            }
            let walk = preflight::preflight_walk(options);
            // One walk per kind of motion, with the first method of that kind's options.
            let kind = std::mem::discriminant(&walk);
            if walked.contains(&kind) {
                continue;
            }
            walked.push(kind);
            let report = preflight::preflight(&self.ctx, self.plan, options, &self.q_start)?;
            first.get_or_insert(report);
        }
        Ok(Prepared {
            report: first.unwrap_or(PreflightReport {
                q_end: self.q_start,
                duration_secs: 0.0,
                min_abs_det_jb: urdraw_kin::jacobian::det_body_jacobian(
                    self.ctx.model,
                    &self.q_start,
                )
                .abs(),
                targets: 0,
            }),
            trajectories,
        })
    }

    /// A fresh simulator at the session's start for one method's run: its joint speed limit
    /// and tick are `options`', in real time (`realtime`) or as fast as it computes, the pen
    /// meeting `contact` (a surface and the pen's spring; `None`: no contact is modelled, ink
    /// within 0.5 mm above the plan's board or pressed into it). What `urdraw draw` and the Python package run on.
    pub fn simulator(
        &self,
        options: &DriveOptions,
        realtime: bool,
        contact: Option<Contact>,
    ) -> Result<SimRobot, SimError> {
        let config = SimConfig {
            speed_limit_rad_per_s: options.limits.joint_speed_rad_per_s,
            tick_secs: options.tick_secs,
            realtime,
            contact,
            ..SimConfig::default()
        };
        SimRobot::new(
            self.ctx.model.clone(),
            *self.ctx.tool0_from_tcp,
            self.q_start,
            config,
        )
    }

    /// Runs the plan with `options` on `backend`: first brings the robot to the start
    /// configuration ([`approach::to_start`]: lift, travel above, lower) unless it is there,
    /// then [`run`]s it, every event going to `sink`. The ink is taken from the recorded
    /// states, as the pen leaves it ([`InkTrace`]: where the contact force is at least
    /// [`urdraw_robot::contact::INK_FORCE_N`] when the backend reports one, within
    /// [`DEFAULT_INK_DISTANCE_M`] above the board or pressed into it otherwise).
    pub fn run<B: RobotBackend>(
        &self,
        prepared: &Prepared,
        backend: &mut B,
        options: &DriveOptions,
        sink: &mut dyn EventSink,
    ) -> Result<MethodRun, ApproachError> {
        let approached = approach::to_start(
            backend,
            &self.ctx,
            options,
            &self.plan.board,
            &self.q_start,
            &|| sink.cancelled(),
        );
        if let Err(e @ ApproachError::Stopped) = &approached {
            let t_secs = backend.time_secs();
            sink.event(&Event::Error {
                t_secs,
                message: &e.to_string(),
            });
        }
        approached?;
        let mut ink = InkSink {
            ctx: &self.ctx,
            trace: InkTrace::new(self.plan.board, DEFAULT_INK_DISTANCE_M),
            inner: sink,
        };
        let trajectory = prepared.trajectory(options);
        let report = drive(backend, &self.ctx, self.plan, options, trajectory, &mut ink);
        let (ink, ink_pens) = ink.trace.into_lines_and_pens();
        Ok(MethodRun {
            report,
            ink,
            ink_pens,
        })
    }
}

/// A tracked trajectory's preflight report.
fn report_of(t: &Trajectory, q_start: &JointVector) -> PreflightReport {
    PreflightReport {
        q_end: t.moves.last().map_or(*q_start, |m| m.q_end),
        duration_secs: t.duration_secs(),
        min_abs_det_jb: t.min_abs_det_jb,
        targets: t.grid_points,
    }
}

/// Passes every event on, tracing the ink of every state (and its pen, by the pen events).
struct InkSink<'a, 'c> {
    ctx: &'a StepContext<'c>,
    trace: InkTrace,
    inner: &'a mut dyn EventSink,
}

impl EventSink for InkSink<'_, '_> {
    fn event(&mut self, event: &Event<'_>) {
        match event {
            Event::State(state) => {
                self.trace.add_state(
                    &fk::base_from_tcp(self.ctx.model, self.ctx.tool0_from_tcp, &state.q).origin(),
                    state.contact_force_n,
                );
            }
            Event::Pen { span, .. } => self.trace.set_pen(span.pen),
            _ => {}
        }
        self.inner.event(event);
    }

    fn cancelled(&self) -> bool {
        self.inner.cancelled()
    }

    fn holding(&mut self, span: &crate::PenSpan, held_secs: f64) -> bool {
        self.inner.holding(span, held_secs)
    }
}
