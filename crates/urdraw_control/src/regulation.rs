//! Regulation: the plan's legs as targets (straight lines or the waypoints themselves), each
//! reached by the method's steps, every step a rest-to-rest joint move checked by the safety
//! gate before it is sent — the original project's motion and urdraw's before tracking.

use urdraw_kin::se3::pose_errors;
use urdraw_kin::{Base, JointVector, Pose, Tcp, fk};
use urdraw_robot::RobotBackend;

use crate::controller::{self, Method, Step, StepContext};
use crate::options::{DriveOptions, move_duration_secs};
use crate::plan::Plan;
use crate::run::{
    BackendError, Event, EventSink, Leg, RunError, RunReport, Runner, WaypointReport,
};

impl<B: RobotBackend> Runner<'_, '_, B> {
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
                .map_err(|error| RunError::control(options, waypoint, error))?;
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
                return Err(RunError::iteration_cap(options, waypoint, &err));
            }
            *iterations += 1;
            self.report.iterations += 1;
            let duration = self.duration_secs(q, &q_next);
            self.check_move(q, &q_next, duration, waypoint)?;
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

/// Regulates `plan` on `backend` with `options.method` (straight or point-to-point legs),
/// from wherever the robot stands. Never panics and never returns early without a report.
pub(crate) fn run<B: RobotBackend>(
    backend: &mut B,
    ctx: &StepContext<'_>,
    plan: &Plan,
    options: &DriveOptions,
    sink: &mut dyn EventSink,
) -> RunReport {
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
            index,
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
        if let Err(error) = outcome.and_then(|()| runner.pen_at_waypoint(plan, index)) {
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
