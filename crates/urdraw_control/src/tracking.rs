//! Tracking a time-parametrised reference (SPEC §10): one command per control tick, each
//! method its own way of turning the reference into joints.
//!
//! - **IK**: the exact IK of the reference pose at the tick, the solution nearest the last
//!   (one branch: the parametrisation checked that none changes with the pen down).
//! - **RR**: `θ̇ = J_b⁺ (V_d − K ξ)` — the reference's twist over the tick fed forward
//!   (mapped through `J_b` at the tick's midpoint), plus the error `ξ = log(g_d⁻¹ g)` of the
//!   last tick (SPEC §4's error term, `K·dt` = the RR gain), with damped least squares near
//!   singularities as in regulation.
//! - **JT**: the transpose law, with no matrix inverse: from the joints extrapolated by the
//!   last tick's motion (the reference fed forward), steps `θ ← θ + α Jᵀ e` with Buss's
//!   adaptive step `α = ⟨e, JJᵀe⟩ / |JJᵀe|²` until the pen is within 1 nm and 10 nrad of the
//!   tick's reference (or the iteration cap).
//!
//! Every tick's move passes the safety gate before it is sent. A waypoint is reported when
//! the reference passes it (a blended corner: the middle of its arc), with the pen's error
//! against it then; every tenth tick's tracking error is an [`Event::Iteration`].

use urdraw_kin::jacobian::fk_with_body_jacobian;
use urdraw_kin::se3::{Twist, error_twist, pose_errors, rotation_log};
use urdraw_kin::{Base, JointVector, Pose, Tcp, fk, ik};
use urdraw_robot::RobotBackend;

use crate::controller::{ControlError, Method, PoseError, StepContext, rr_solve};
use crate::options::{DriveOptions, ForceControl};
use crate::plan::{Plan, distance_to_segment_m};
use crate::run::{
    BackendError, Event, EventSink, Leg, RunError, RunReport, Runner, WaypointReport,
};
use crate::trajectory::{MoveKind, Reference, Sampler, Trajectory};

/// JT stops iterating within this of the tick's reference: linear, m. (What is left is
/// tick-to-tick noise: 1e-9 m over a 2 ms tick² is 2.5e-4 m/s² of acceleration.)
pub const JT_TOLERANCE_M: f64 = 1e-9;
/// … and angular, rad.
pub const JT_TOLERANCE_RAD: f64 = 1e-8;
/// One tracking-error event every this many ticks.
pub const ITERATION_EVENT_EVERY: usize = 10;

/// What a tick's step proposes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Proposal {
    /// The joints to command for the tick, rad.
    pub q: JointVector,
    /// The damping λ used (RR near singularities), 0 otherwise.
    pub damping: f64,
    /// Inner iterations (JT).
    pub inner: usize,
}

/// The tracking error of joints `q` against the reference pose.
fn error_of(ctx: &StepContext<'_>, q: &JointVector, r: &Reference) -> PoseError {
    let pose = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q);
    let xi = error_twist(&pose, &r.pose).0;
    let (d_so3, d_r3_m) = pose_errors(&pose, &r.pose);
    PoseError {
        d_so3,
        d_r3_m,
        v_m: xi.v.norm(),
        w_rad: xi.w.norm(),
    }
}

/// The method's step toward `target` from `q` (the last two joints for JT, the last
/// reference for RR).
#[allow(clippy::too_many_arguments)]
fn propose(
    ctx: &StepContext<'_>,
    options: &DriveOptions,
    q: &JointVector,
    q_before: &JointVector,
    q_before2: &JointVector,
    last_ref: &Reference,
    target: &Reference,
    waypoint: &str,
) -> Result<Proposal, RunError> {
    let control = |error| RunError::control(options, waypoint, error);
    Ok(match options.method {
        Method::Ik => ik_tick(ctx, q, target).map_err(control)?,
        Method::Rr => rr_tick(ctx, options, q, last_ref, target).map_err(control)?,
        Method::Jt => match jt_tick(ctx, options, q, q_before, q_before2, target) {
            Ok((p, _)) => p,
            Err((_, err)) => return Err(RunError::iteration_cap(options, waypoint, &err)),
        },
    })
}

/// One tick's command: the safety gate, the move, its states (drained on `leg`), then the
/// joints shifted (`q` the measured ones, `q_before`, `q_before2` the two before).
fn send_tick<B: RobotBackend>(
    runner: &mut Runner<'_, '_, B>,
    next: &JointVector,
    waypoint: &str,
    leg: &Leg,
    q: &mut JointVector,
    q_before: &mut JointVector,
    q_before2: &mut JointVector,
) -> Result<(), RunError> {
    let tick = runner.options.tick_secs;
    runner.check_move(q, next, tick, waypoint)?;
    runner.command(next, tick, waypoint)?;
    runner.report.iterations += 1;
    runner.drain(leg);
    *q_before2 = *q_before;
    *q_before = *q;
    *q = runner
        .backend
        .read_joints()
        .map_err(|e| RunError::ReadJoints(BackendError::new(e)))?;
    Ok(())
}

/// Force mode's normal offset: an admittance toward the target force while drawing, back to
/// the planned height in the air, its speed and acceleration bounded.
struct Admittance {
    control: ForceControl,
    /// The board normal in `base` (toward the pen).
    normal: urdraw_kin::Vec3,
    /// How far the reference is moved along the normal, m (negative: into the board).
    offset_m: f64,
    /// Its rate, m/s.
    speed_m_per_s: f64,
}

/// Force mode's touch ends when the force is within this of the target, N, and the pen
/// moves slower than [`TOUCH_SETTLED_M_PER_S`].
const TOUCH_FORCE_TOLERANCE_N: f64 = 0.05;
/// … m/s.
const TOUCH_SETTLED_M_PER_S: f64 = 2e-4;

impl Admittance {
    fn new(control: ForceControl, normal: urdraw_kin::Vec3) -> Self {
        Self {
            control,
            normal,
            offset_m: 0.0,
            speed_m_per_s: 0.0,
        }
    }

    /// One tick toward `desired` speed under `accel`.
    fn advance(&mut self, desired: f64, accel: f64, tick: f64) {
        let dv = (desired - self.speed_m_per_s).clamp(-accel * tick, accel * tick);
        self.speed_m_per_s += dv;
        self.offset_m += self.speed_m_per_s * tick;
    }

    /// The admittance's speed at `force_n`: away from the board when pressing too hard.
    fn toward_force(&self, force_n: f64) -> f64 {
        let c = &self.control;
        (c.gain_m_per_s_per_n * (force_n - c.target_n))
            .clamp(-c.max_speed_m_per_s, c.max_speed_m_per_s)
    }

    /// A tick of a move: on a stroke toward the force, in the air back to the plan.
    fn step_drawing(
        &mut self,
        on_stroke: bool,
        force_n: Option<f64>,
        tick: f64,
    ) -> Result<(), RunError> {
        if on_stroke {
            let desired = self.toward_force(force_n.ok_or(RunError::NoForceSensing)?);
            self.advance(desired, self.control.max_accel_m_per_s2, tick);
        } else {
            // Back to the plan at the slow acceleration, braking in time to stop there.
            let a = self.control.return_accel_m_per_s2;
            let stopping = (2.0 * a * self.offset_m.abs()).sqrt();
            let v = self.control.max_speed_m_per_s.min(stopping);
            self.advance(-self.offset_m.signum() * v, a, tick);
        }
        Ok(())
    }

    /// `r` moved along the normal by the offset.
    fn shifted(&self, r: &Reference) -> Reference {
        Reference {
            pose: Pose::from_parts(
                r.pose.translation() + self.normal * self.offset_m,
                *r.pose.rotation(),
            ),
            velocity: r.velocity + self.normal * self.speed_m_per_s,
            angular_velocity: r.angular_velocity,
        }
    }

    /// Holds the stroke's first point (`start`) and moves along the normal until the force
    /// is the target and the pen at rest; returns the last reference sent.
    #[allow(clippy::too_many_arguments)]
    fn touch<B: RobotBackend>(
        &mut self,
        runner: &mut Runner<'_, '_, B>,
        q: &mut JointVector,
        q_before: &mut JointVector,
        q_before2: &mut JointVector,
        start: &Reference,
        waypoint: &str,
    ) -> Result<Reference, RunError> {
        let tick = runner.options.tick_secs;
        let mut last = self.shifted(start);
        // Bounded: at the slowest a search of max_depth at a tenth of the speed.
        let max_ticks = (10.0 * self.control.max_depth_m / (self.control.max_speed_m_per_s * tick))
            .ceil()
            .min(1e6) as usize;
        for _ in 0..max_ticks {
            let force = runner.last_force_n.ok_or(RunError::NoForceSensing)?;
            if (force - self.control.target_n).abs() <= TOUCH_FORCE_TOLERANCE_N
                && self.speed_m_per_s.abs() <= TOUCH_SETTLED_M_PER_S
            {
                return Ok(last);
            }
            if self.offset_m < -self.control.max_depth_m {
                return Err(RunError::NoContact {
                    waypoint: waypoint.to_string(),
                    depth_mm: self.control.max_depth_m * 1e3,
                });
            }
            self.advance(
                self.toward_force(force),
                self.control.touch_accel_m_per_s2,
                tick,
            );
            let target = self.shifted(start);
            let proposal = propose(
                runner.ctx,
                runner.options,
                q,
                q_before,
                q_before2,
                &last,
                &target,
                waypoint,
            )?;
            // Not yet the stroke: the touch is the end of the lowering.
            send_tick(
                runner,
                &proposal.q,
                waypoint,
                &Leg::idle(),
                q,
                q_before,
                q_before2,
            )?;
            last = target;
        }
        Err(RunError::NoContact {
            waypoint: waypoint.to_string(),
            depth_mm: self.control.max_depth_m * 1e3,
        })
    }
}

/// IK of the reference, nearest `q`.
pub fn ik_tick(
    ctx: &StepContext<'_>,
    q: &JointVector,
    r: &Reference,
) -> Result<Proposal, ControlError> {
    let solutions = ik::ik_tcp(ctx.model, ctx.tool0_from_tcp, &r.pose, q);
    if solutions.is_empty() {
        return Err(ControlError::Unreachable);
    }
    let (q_next, _) = solutions
        .nearest(q, &ctx.safety.config().limits)
        .ok_or(ControlError::OutsideJointLimits)?;
    Ok(Proposal {
        q: q_next,
        damping: 0.0,
        inner: 0,
    })
}

/// RR: `q + J_b⁺ (V_d·dt − K·ξ)`, with `V_d·dt` the reference's motion over the tick (from
/// the last tick's reference to this one's: its exact average twist, so that a change of
/// acceleration within the tick is no error) in the pen's frame, and `ξ` the error against
/// the last tick's reference. The motion is mapped through `J_b` at the tick's midpoint (a
/// second-order step): `J_b⁺V_d` at the start alone misses the `q''·ṡ²` part of the joints'
/// motion.
pub fn rr_tick(
    ctx: &StepContext<'_>,
    options: &DriveOptions,
    q: &JointVector,
    last: &Reference,
    target: &Reference,
) -> Result<Proposal, ControlError> {
    let c = &options.controller;
    let (pose, jb) = fk_with_body_jacobian(ctx.model, ctx.tool0_from_tcp, q);
    let xi = error_twist(&pose, &last.pose).0;
    let correction = xi.to_vector() * c.gain_rr;
    // The reference's displacement over the tick, in `base`.
    let moved = target.pose.translation() - last.pose.translation();
    let turned = rotation_log(&(target.pose.rotation() * last.pose.rotation().inverse()));
    let rhs_at = |pose: &Pose<Base, Tcp>| {
        let rt = pose.rotation_matrix().transpose();
        Twist::new(rt * moved, rt * turned).to_vector() - correction
    };
    let (half, damping) = rr_solve(c, &jb, &jb.lu(), &rhs_at(&pose))?;
    let q_mid = q + half * 0.5;
    let (pose_mid, jb_mid) = fk_with_body_jacobian(ctx.model, ctx.tool0_from_tcp, &q_mid);
    let (dq, damping_mid) = rr_solve(c, &jb_mid, &jb_mid.lu(), &rhs_at(&pose_mid))?;
    Ok(Proposal {
        q: q + dq,
        damping: damping.max(damping_mid),
        inner: 0,
    })
}

/// JT: Buss's adaptive transpose steps `Δq = α·J_bᵀe`, `α = ⟨e, J_bJ_bᵀe⟩/‖J_bJ_bᵀe‖²`
/// (no matrix inverse), from the last three states `q`, `q_before`, `q_before2` extrapolated
/// at constant acceleration to the reference, until within [`JT_TOLERANCE_M`] and
/// [`JT_TOLERANCE_RAD`]; at `options.max_iterations` steps, the count and the error left.
///
/// The steps run on the linearisation at the measured joints (`e ← e − α·A·e` with
/// `A = J_bJ_bᵀ`, `Δq = J_bᵀ·Σα·e`), which is first-order exact: a tick's start lies within
/// about a micro-radian of the answer, where the next term is below 1e-12. Only the pass's
/// end is measured again by FK (a pass ends at 0.9 of the tolerances, or at a thousandth
/// of its measured error), so a tick costs one or two FK + `J_b` instead of one a
/// step. A pass that measures worse than the one before makes every later pass one step
/// (Buss's steps each measured, as before 2026-12-24).
pub fn jt_tick(
    ctx: &StepContext<'_>,
    options: &DriveOptions,
    q: &JointVector,
    q_before: &JointVector,
    q_before2: &JointVector,
    r: &Reference,
) -> Result<(Proposal, PoseError), (usize, PoseError)> {
    // The start: the last three states extrapolated at constant acceleration.
    let mut qi = q * 3.0 - q_before * 3.0 + q_before2;
    let mut inner = 0;
    let mut steps_per_pass = usize::MAX;
    let mut measured_before = f64::INFINITY;
    loop {
        let (pose, jb) = fk_with_body_jacobian(ctx.model, ctx.tool0_from_tcp, &qi);
        let xi = error_twist(&pose, &r.pose).0;
        let err = PoseError {
            d_so3: 0.0,
            d_r3_m: 0.0,
            v_m: xi.v.norm(),
            w_rad: xi.w.norm(),
        };
        if err.v_m < JT_TOLERANCE_M && err.w_rad < JT_TOLERANCE_RAD {
            return Ok((
                Proposal {
                    q: qi,
                    damping: 0.0,
                    inner,
                },
                err,
            ));
        }
        if inner >= options.max_iterations {
            return Err((inner, err));
        }
        let measured = err.v_m / JT_TOLERANCE_M + err.w_rad / JT_TOLERANCE_RAD;
        if measured >= measured_before {
            steps_per_pass = 1;
        }
        measured_before = measured;
        let a = jb.0 * jb.0.transpose();
        let mut e = -xi.to_vector();
        let mut sum = urdraw_kin::Vector6::zeros();
        let pass_end = inner
            .saturating_add(steps_per_pass)
            .min(options.max_iterations);
        loop {
            let ae = a * e;
            let norm = ae.norm_squared();
            if norm <= 0.0 {
                break;
            }
            let alpha = e.dot(&ae) / norm;
            sum += e * alpha;
            e -= ae * alpha;
            inner += 1;
            let (v_m, w_rad) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            let linear = v_m / JT_TOLERANCE_M + w_rad / JT_TOLERANCE_RAD;
            let settled = v_m < 0.9 * JT_TOLERANCE_M && w_rad < 0.9 * JT_TOLERANCE_RAD;
            if settled || linear < 1e-3 * measured || inner >= pass_end {
                break;
            }
        }
        if sum == urdraw_kin::Vector6::zeros() {
            return Err((inner, err));
        }
        qi += jb.0.transpose() * sum;
    }
}

/// Runs `trajectory` (parametrised from `plan` at the robot's joints) on `backend` with
/// `options.method`, one command per tick. Like [`crate::run()`], it never panics and
/// always returns a report; a failure stops the robot.
pub(crate) fn run<B: RobotBackend>(
    backend: &mut B,
    ctx: &StepContext<'_>,
    plan: &Plan,
    trajectory: &Trajectory,
    options: &DriveOptions,
    sink: &mut dyn EventSink,
) -> RunReport {
    let mut runner = Runner::new(backend, ctx, plan, options, sink);
    runner.report.planned_duration_secs = Some(trajectory.duration_secs());
    runner.report.time_optimal_duration_secs = Some(trajectory.time_optimal_secs());
    let t_start = runner.backend.time_secs();
    let mut q = match runner.backend.read_joints() {
        Ok(q) => q,
        Err(e) => {
            runner.fail(RunError::ReadJoints(BackendError::new(e)));
            return runner.report;
        }
    };
    runner.drain(&Leg::idle());
    let outcome = track(&mut runner, plan, trajectory, &mut q);
    if let Err(error) = outcome {
        // The waypoint it was on its way to, not reached.
        let next = runner.report.waypoints.len();
        if let Some(w) = plan.waypoints.get(next) {
            let pose = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, &q);
            let (d_so3, d_r3_m) = pose_errors(&pose, &w.base_from_tcp);
            runner.report.waypoints.push(WaypointReport {
                name: w.name.clone(),
                d_so3,
                d_r3_m,
                iterations: 0,
                time_secs: 0.0,
                reached: false,
            });
        }
        runner.fail(error);
    }
    runner.finish(t_start, &q)
}

/// Reports waypoint `index` reached at joints `q`. A waypoint passed in motion (`passed`:
/// the state before the tick that passed it) is measured at its closest approach: `d_R3` to
/// the chord between the two states, `d_SO3` the smaller of theirs.
fn waypoint_report<B: RobotBackend>(
    runner: &mut Runner<'_, '_, B>,
    plan: &Plan,
    index: usize,
    q: &JointVector,
    passed: Option<&JointVector>,
    ticks: usize,
    since_secs: f64,
) {
    let Some(w) = plan.waypoints.get(index) else {
        return;
    };
    let ctx = runner.ctx;
    let pose = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q);
    let (mut d_so3, mut d_r3_m) = pose_errors(&pose, &w.base_from_tcp);
    if let Some(q_before) = passed {
        let before = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q_before);
        d_so3 = d_so3.min(pose_errors(&before, &w.base_from_tcp).0);
        d_r3_m = distance_to_segment_m(
            &w.base_from_tcp.translation(),
            &before.translation(),
            &pose.translation(),
        );
    }
    let report = WaypointReport {
        name: w.name.clone(),
        d_so3,
        d_r3_m,
        iterations: ticks,
        time_secs: runner.backend.time_secs() - since_secs,
        reached: true,
    };
    runner.sink.event(&Event::Waypoint {
        t_secs: runner.backend.time_secs(),
        report: &report,
    });
    runner.report.waypoints.push(report);
}

fn track<B: RobotBackend>(
    runner: &mut Runner<'_, '_, B>,
    plan: &Plan,
    trajectory: &Trajectory,
    q: &mut JointVector,
) -> Result<(), RunError> {
    let options = runner.options;
    let ctx = runner.ctx;
    let tick = options.tick_secs;
    let mut q_before = *q;
    let mut q_before2 = *q;
    let mut reported: Option<usize> = None;
    let mut ticks_on_leg = 0usize;
    let mut leg_start = runner.backend.time_secs();
    let mut tick_count = 0usize;
    // The waypoint after the last one reported (the one the arm is on its way to).
    let next_index = |r: Option<usize>| r.map_or(0, |r| r + 1);
    let label = |r: Option<usize>| {
        plan.waypoints
            .get(next_index(r))
            .map_or("end", |w| w.name.as_str())
    };
    // The first waypoint, where the drawing starts: there already, unless the first move
    // travels to it (the robot stands a little off it).
    let starts_there = trajectory
        .moves
        .first()
        .and_then(|m| m.waypoints.first())
        .is_none_or(|w| w.index == 0 && w.s == 0.0);
    if !plan.waypoints.is_empty() && starts_there {
        waypoint_report(runner, plan, 0, q, None, 0, leg_start);
        reported = Some(0);
        runner.pen_at_waypoint(plan, 0)?;
    }
    let mut admittance = options
        .force
        .map(|control| Admittance::new(control, plan.board.normal()));
    for mv in &trajectory.moves {
        let mut sampler = Sampler::new(mv);
        let duration = mv.profile.duration_secs();
        let ticks = if duration > 0.0 {
            ((duration / tick) * (1.0 - 1e-12)).ceil() as usize
        } else {
            0
        };
        let already = reported;
        let mut marks = mv
            .waypoints
            .iter()
            .filter(move |m| already.is_none_or(|r| m.index > r))
            .peekable();
        // Where the last tick left the reference (force mode: moved by its offset).
        let mut last_ref = match &admittance {
            Some(a) => a.shifted(&sampler.at(0.0)),
            None => sampler.at(0.0),
        };
        let mut leg = Leg::of(plan, next_index(reported));
        // Force mode: a stroke starts where contact is confirmed.
        if let (Some(a), MoveKind::Stroke) = (&mut admittance, mv.kind) {
            last_ref = a.touch(
                runner,
                q,
                &mut q_before,
                &mut q_before2,
                &sampler.at(0.0),
                label(reported),
            )?;
        }
        for k in 1..=ticks {
            let t = (k as f64 * tick).min(duration);
            let waypoint = label(reported);
            let target = sampler.at(t);
            let target = match &mut admittance {
                Some(a) => {
                    let on_stroke = mv.kind == MoveKind::Stroke;
                    a.step_drawing(on_stroke, runner.last_force_n, tick)?;
                    a.shifted(&target)
                }
                None => target,
            };
            let proposal = propose(
                ctx, options, q, &q_before, &q_before2, &last_ref, &target, waypoint,
            )?;
            runner.report.inner_iterations += proposal.inner;
            if proposal.damping > 0.0 && !runner.damping_reported {
                runner.damping_reported = true;
                let text = format!(
                    "near a singularity on the way to {waypoint}: damped least squares engaged (lambda {:.3e})",
                    proposal.damping
                );
                runner.sink.event(&Event::Message {
                    t_secs: runner.backend.time_secs(),
                    text: &text,
                });
                runner.report.messages.push(text);
            }
            if tick_count.is_multiple_of(ITERATION_EVENT_EVERY) {
                let err = error_of(ctx, q, &last_ref);
                runner.sink.event(&Event::Iteration {
                    t_secs: runner.backend.time_secs(),
                    waypoint,
                    err: &err,
                });
            }
            tick_count += 1;
            ticks_on_leg += 1;
            send_tick(
                runner,
                &proposal.q,
                waypoint,
                &leg,
                q,
                &mut q_before,
                &mut q_before2,
            )?;
            last_ref = target;
            // Waypoints passed in this tick (the move's last one waits for the end).
            while let Some(&mark) = marks.peek() {
                if k == ticks || mark.t_secs > t + 1e-9 {
                    break;
                }
                waypoint_report(
                    runner,
                    plan,
                    mark.index,
                    q,
                    Some(&q_before),
                    ticks_on_leg,
                    leg_start,
                );
                reported = Some(mark.index);
                ticks_on_leg = 0;
                leg_start = runner.backend.time_secs();
                leg = Leg::of(plan, next_index(reported));
                marks.next();
                // A pen change ends its move (`trajectory`): one passed in motion only
                // starts a pen, with no hold.
                debug_assert!(plan.pen_change_at(mark.index).is_none());
                runner.pen_at_waypoint(plan, mark.index)?;
            }
        }
        // At rest at the move's end: every state in, then its remaining waypoints.
        runner.backend.settle().map_err(|e| RunError::Settle {
            waypoint: label(reported).to_string(),
            error: BackendError::new(e),
        })?;
        runner.drain(&leg);
        if let Ok(measured) = runner.backend.read_joints() {
            *q = measured;
        }
        q_before = *q;
        q_before2 = *q;
        for mark in marks {
            waypoint_report(runner, plan, mark.index, q, None, ticks_on_leg, leg_start);
            reported = Some(mark.index);
            ticks_on_leg = 0;
            runner.pen_at_waypoint(plan, mark.index)?;
            leg_start = runner.backend.time_secs();
        }
        if options.settle_secs > 0.0 {
            runner
                .backend
                .hold(options.settle_secs)
                .map_err(|e| RunError::Hold(BackendError::new(e)))?;
            runner.drain(&Leg::idle());
        }
    }
    Ok(())
}
