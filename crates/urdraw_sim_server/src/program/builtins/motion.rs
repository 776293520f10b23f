//! The motion builtins: `movej`, `optimovej`, `movel` (and `movep`, `servoc`, `optimovel`),
//! `movec`, `servoj`, `speedj`, `speedl`, `stopj`/`stopl`, `sleep`, `sync`,
//! `protective_stop`, free drive and `set_tcp` (`direct_torque` is refused). They are asked
//! first, so that a `servoj` or `sync` every tick takes no detour.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use urdraw_control::Trapezoid;
use urdraw_kin::{Base, JointVector, Pose, Tcp, fk, ik};
use urdraw_ur::script::{SERVOJ_GAIN_RANGE, SERVOJ_LOOKAHEAD_RANGE_SECS, Value};

use crate::controller::too_fast;
use crate::controller::{ProgramState, RobotMode, SafetyMode, ur_pose};
use crate::motion::{ServoFilter, ramp_speed};
use crate::program::builtins::args::{number, pose_of, six};
use crate::program::runner::Runner;
use crate::trajectory::{FollowOutcome, Following, Progress, STOP_ACCEL_FRACTION};
use crate::util::lock;

/// A joint target given as joints, or as a pose reached by IK nearest the arm's joints.
fn joint_target(runner: &Runner, v: &Value, name: &str) -> Result<JointVector, String> {
    let six = v
        .six()
        .ok_or_else(|| format!("`{name}` needs six numbers, got {v}"))?;
    match v {
        Value::Pose(_) => {
            let s = lock(&runner.shared.state);
            let goal: Pose<Base, Tcp> = pose_of(&six);
            let solutions = ik::ik_tcp(&s.model, &s.tool0_from_tcp, &goal, &s.q);
            ik::select_nearest(&solutions, &s.q, s.model.limits(), |_| true)
                .map(|(q, _)| q)
                .ok_or_else(|| format!("no joint solution within the limits reaches {v}"))
        }
        _ => Ok(JointVector::from(six)),
    }
}

/// A tool target given as a pose, or as joints whose forward kinematics it is.
fn pose_target(runner: &Runner, v: &Value, name: &str) -> Result<Pose<Base, Tcp>, String> {
    let six = v
        .six()
        .ok_or_else(|| format!("`{name}` needs six numbers, got {v}"))?;
    match v {
        Value::Pose(_) => Ok(pose_of(&six)),
        _ => {
            let s = lock(&runner.shared.state);
            Ok(fk::base_from_tcp(
                &s.model,
                &s.tool0_from_tcp,
                &JointVector::from(six),
            ))
        }
    }
}

/// `optimovej`/`optimovel`'s fractions, in (0, 1].
fn fractions(a: f64, v: f64) -> Result<(), String> {
    if a > 0.0 && a <= 1.0 && v > 0.0 && v <= 1.0 {
        Ok(())
    } else {
        Err(format!("a and v are fractions in (0, 1], got a={a}, v={v}"))
    }
}

impl Runner {
    /// The motion builtins; `None` for a name that is none of them.
    pub(super) fn call_motion(
        &mut self,
        name: &str,
        args: &[Value],
        kw: &HashMap<String, Value>,
    ) -> Option<Result<Value, String>> {
        let mut run = || -> Result<Option<Value>, String> {
            match name {
                crate::trajectory::BUILTIN => self.follow_trajectory()?,
                "movej" => {
                    let q = joint_target(self, args.first().ok_or("`q` is missing")?, "q")?;
                    let a = number(args, kw, 1, "a", 1.4)?;
                    let v = number(args, kw, 2, "v", 1.05)?;
                    let t = number(args, kw, 3, "t", 0.0)?;
                    self.arm().waypoint = {
                        let s = lock(&self.shared.state);
                        Some(ur_pose(&fk::base_from_tcp(&s.model, &s.tool0_from_tcp, &q)))
                    };
                    self.move_joints(q, v, a, t)?;
                }
                // optimovej(q, a, v, r): a and v are fractions (0, 1] of the hardware's joint
                // acceleration and speed (the slowest joint's).
                "optimovej" => {
                    let q = joint_target(self, args.first().ok_or("`q` is missing")?, "q")?;
                    let (a, v) = (
                        number(args, kw, 1, "a", 0.3)?,
                        number(args, kw, 2, "v", 0.3)?,
                    );
                    fractions(a, v)?;
                    let limits = *lock(&self.shared.state).model.limits();
                    let slowest = |l: &[f64; 6]| l.iter().copied().fold(f64::INFINITY, f64::min);
                    self.arm().waypoint = {
                        let s = lock(&self.shared.state);
                        Some(ur_pose(&fk::base_from_tcp(&s.model, &s.tool0_from_tcp, &q)))
                    };
                    self.move_joints(
                        q,
                        v * slowest(&limits.speed_max_rad_per_s),
                        a * slowest(&limits.accel_max_rad_per_s2),
                        0.0,
                    )?;
                }
                // movep and servoc move as movel does (without blending into a next move);
                // optimovel's a and v are fractions of 10 m/s² and 1 m/s (a UR5's tool maximum).
                "movel" | "movep" | "servoc" | "optimovel" => {
                    let goal = pose_target(self, args.first().ok_or("`pose` is missing")?, "pose")?;
                    let optimal = name == "optimovel";
                    let mut a = number(args, kw, 1, "a", if optimal { 0.3 } else { 1.2 })?;
                    let mut v = number(args, kw, 2, "v", if optimal { 0.3 } else { 0.25 })?;
                    if optimal {
                        fractions(a, v)?;
                        (a, v) = (a * 10.0, v * 1.0);
                    }
                    let t = if name == "movel" {
                        number(args, kw, 3, "t", 0.0)?
                    } else {
                        0.0
                    };
                    self.arm().waypoint = Some(ur_pose(&goal));
                    self.move_line(goal, v, a, t)?;
                }
                "movec" => {
                    let via = args.first().ok_or("`pose_via` is missing")?;
                    let via = pose_target(self, via, "pose_via")?;
                    let to =
                        pose_target(self, args.get(1).ok_or("`pose_to` is missing")?, "pose_to")?;
                    let a = number(args, kw, 2, "a", 1.2)?;
                    let v = number(args, kw, 3, "v", 0.25)?;
                    let mode = number(args, kw, 5, "mode", 0.0)?;
                    if mode != 0.0 && mode != 1.0 {
                        return Err(format!(
                            "mode is 0 (unconstrained) or 1 (fixed), got {mode}"
                        ));
                    }
                    self.arm().waypoint = Some(ur_pose(&to));
                    self.move_circle(via, to, v, a, mode == 1.0)?;
                }
                "direct_torque" => {
                    return Err(
                        "the virtual controller's arm is kinematic: it has no torque control"
                            .into(),
                    );
                }
                "servoj" => {
                    let q = six(args, 0, "q")?;
                    let t = number(args, kw, 3, "t", 0.002)?;
                    let lookahead = number(args, kw, 4, "lookahead_time", 0.1)?;
                    let gain = number(args, kw, 5, "gain", 300.0)?;
                    if !SERVOJ_LOOKAHEAD_RANGE_SECS.contains(&lookahead) {
                        return Err(format!("lookahead_time {lookahead} is outside 0.03–0.2"));
                    }
                    if !SERVOJ_GAIN_RANGE.contains(&gain) {
                        return Err(format!("gain {gain} is outside 100–2000"));
                    }
                    self.servo(JointVector::from(q), t, lookahead, gain)?;
                }
                "speedj" => {
                    let qd = six(args, 0, "qd")?;
                    let a = number(args, kw, 1, "a", 1.4)?;
                    let t = number(args, kw, 2, "t", 0.0)?;
                    self.speed(JointVector::from(qd), a, t)?;
                }
                "speedl" => {
                    let xd = six(args, 0, "xd")?;
                    let a = number(args, kw, 1, "a", 1.2)?;
                    let t = number(args, kw, 2, "t", 0.0)?;
                    let a_rot = number(args, kw, 3, "aRot", a)?;
                    self.speed_tool(xd, a, a_rot, t)?;
                }
                "stopj" | "stopl" => {
                    let a = number(args, kw, 0, "a", 2.0)?;
                    self.stop_moving(a)?;
                }
                "sleep" => self.sleep(number(args, kw, 0, "t", 0.0)?)?,
                "sync" => {
                    self.idle_tick()?;
                }
                "protective_stop" => {
                    return Err(self.protective_stop("the program called protective_stop()".into()));
                }
                "teach_mode" | "freedrive_mode" => {
                    let mut s = lock(&self.shared.state);
                    s.free_drive = true;
                }
                "end_teach_mode" | "end_freedrive_mode" => {
                    lock(&self.shared.state).free_drive = false
                }
                "set_tcp" => {
                    let pose = pose_of(&six(args, 0, "pose")?);
                    lock(&self.shared.state).tool0_from_tcp = pose;
                }
                _ => return Ok(None),
            }
            Ok(Some(Value::None))
        };
        run().transpose()
    }

    fn ready_to_move(&self) -> Result<(), String> {
        if self.secondary {
            return Err("a secondary program cannot move the robot".into());
        }
        let s = lock(&self.shared.state);
        if s.robot_mode != RobotMode::Running {
            return Err(format!(
                "the robot is not running (robot mode {})",
                s.robot_mode.name()
            ));
        }
        if s.safety_mode != SafetyMode::Normal {
            return Err(format!("the robot is in {}", s.safety_mode.name()));
        }
        Ok(())
    }

    /// The speed slider's factor on time (a move at 50% takes twice as long).
    fn scaling(&self) -> f64 {
        lock(&self.shared.state).speed_slider.clamp(0.01, 1.0)
    }

    /// A refusal before any motion when the commanded move itself is too fast or leaves
    /// the joint limits (a protective stop, as the controller's planner raises it).
    fn check_command(
        &mut self,
        from: &JointVector,
        target: &JointVector,
        duration_secs: f64,
    ) -> Result<(), String> {
        let (q0, limits) = (*from, *lock(&self.shared.state).model.limits());
        if let Some((i, v)) = limits.first_violation(target) {
            self.rest();
            return Err(self.protective_stop(format!(
                "joint {} target {v:.4} rad is outside its limits",
                i + 1
            )));
        }
        let duration = duration_secs.max(self.period());
        for i in 0..6 {
            let speed = (target[i] - q0[i]).abs() / duration;
            if speed > limits.speed_max_rad_per_s[i] * 1.001 {
                self.rest();
                return Err(self.protective_stop(too_fast(i, speed, &limits)));
            }
        }
        Ok(())
    }

    /// [`crate::trajectory::BUILTIN`]: follows the trajectory handed to the controller
    /// (`SimServer::follow_trajectory`; only once, and only that one), one sample a tick,
    /// each step checked as every step is, and says how it ended on its handle.
    fn follow_trajectory(&mut self) -> Result<(), String> {
        let following = lock(&self.shared.following).clone();
        let Some(following) = following.filter(|f| f.start()) else {
            return Err("no trajectory was handed to the controller to follow".into());
        };
        let outcome = self.follow(&following);
        following.finish(match &outcome {
            Ok(o) => o.clone(),
            Err(e) => FollowOutcome::Aborted(e.clone()),
        });
        outcome.map(|_| ())
    }

    /// Its ticks are taken through a pause (`Runner::tick`, not `next_tick`, which would
    /// hold the arm at once): a pause, like a cancel, brings the arm to rest along its way
    /// and ends the trajectory.
    fn follow(&mut self, f: &Following) -> Result<FollowOutcome, String> {
        self.ready_to_move()?;
        {
            let s = lock(&self.shared.state);
            if s.q != f.spline.start() || s.qd.amax() > 0.0 {
                return Ok(FollowOutcome::Aborted(
                    "the arm moved between the trajectory's check and its start".into(),
                ));
            }
        }
        self.arm().servo = None;
        let period = self.period();
        for t in f.spline.tick_times(period, f.rate) {
            if f.cancel_requested() {
                return Ok(match self.stop_following(f)? {
                    true => FollowOutcome::Canceled,
                    false => self.stopped_why(),
                });
            }
            // (Asked before the tick, as the cancel is: the ramp's first step is the next
            // tick's, right after the last step.)
            if lock(&self.shared.state).program == ProgramState::Paused {
                return Ok(match self.stop_following(f)? {
                    true => FollowOutcome::Aborted(
                        "the program was paused: the arm was brought to rest".into(),
                    ),
                    false => self.stopped_why(),
                });
            }
            if !self.tick() {
                return Ok(self.stopped_why());
            }
            let (mut desired, point) = f.spline.sample(t);
            // In controller time.
            desired.qd *= f.rate;
            desired.qdd *= f.rate * f.rate;
            self.step(desired.q)?;
            let s = lock(&self.shared.state);
            f.report(Progress {
                time_from_start_secs: t,
                desired,
                actual_q: s.q,
                actual_qd: s.qd,
                point,
                tick: s.ticks,
            });
        }
        Ok(FollowOutcome::Succeeded)
    }

    /// Brings the arm to rest: every joint's speed ramps to zero together
    /// ([`crate::trajectory::STOP_ACCEL_FRACTION`] of the hardware's acceleration), each
    /// tick's step checked as every step is: whether it came to rest so (false: the program
    /// was stopped meanwhile, the arm held where it was; `Err`: a step broke a limit, a
    /// protective stop).
    fn stop_following(&mut self, f: &Following) -> Result<bool, String> {
        let limits = *lock(&self.shared.state).model.limits();
        let accel = STOP_ACCEL_FRACTION
            * limits
                .accel_max_rad_per_s2
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
        let period = self.period();
        let mut qd = self
            .arm()
            .last_step
            .map_or(JointVector::zeros(), |(_, v)| v);
        while qd.amax() > 0.0 {
            qd = ramp_speed(&qd, &JointVector::zeros(), accel, period);
            if !self.tick() {
                return Ok(false);
            }
            let q = lock(&self.shared.state).q + qd * period;
            self.step(q)?;
            let mut p = f.progress();
            let s = lock(&self.shared.state);
            (p.actual_q, p.actual_qd, p.tick) = (s.q, s.qd, s.ticks);
            f.report(p);
        }
        Ok(true)
    }

    /// Why a program was told to end.
    fn stopped_why(&self) -> FollowOutcome {
        let s = lock(&self.shared.state);
        FollowOutcome::Aborted(if s.safety_mode != SafetyMode::Normal {
            format!("the robot is in {}", s.safety_mode.name())
        } else {
            "the program was stopped".into()
        })
    }

    /// `movej`: rest to rest along the joint-space line to `target`, a trapezoid of the
    /// leading joint under `v` and `a` (or in `t`), time stretched by the speed slider.
    fn move_joints(&mut self, target: JointVector, v: f64, a: f64, t: f64) -> Result<(), String> {
        self.ready_to_move()?;
        let q0 = lock(&self.shared.state).q;
        let dq = target - q0;
        let profile = Trapezoid::new(dq.amax(), v, a, t);
        self.check_command(&q0, &target, profile.duration_secs)?;
        self.arm().servo = None;
        for fraction in profile.tick_fractions(self.period(), self.scaling()) {
            if !self.next_tick() {
                return Ok(());
            }
            self.step(q0 + dq * fraction)?;
        }
        Ok(())
    }

    /// `movel`: rest to rest along the tool's straight line to `goal`, a trapezoid under
    /// `v` (m/s) and `a` (m/s²) or in `t`, by IK every tick.
    fn move_line(
        &mut self,
        goal: Pose<urdraw_kin::Base, urdraw_kin::Tcp>,
        v: f64,
        a: f64,
        t: f64,
    ) -> Result<(), String> {
        self.ready_to_move()?;
        let start = self.tcp_pose_now();
        let distance = (goal.translation() - start.translation()).norm();
        let (p0, p1) = (start.translation(), goal.translation());
        self.move_tool(
            &start,
            &goal,
            distance,
            &|f| p0 + (p1 - p0) * f,
            true,
            v,
            a,
            t,
        )
    }

    /// `movec`: rest to rest along the circle through the arm's TCP, `via` and `to`, a
    /// trapezoid of the arc length under `v` and `a`; the orientation turns from the start's
    /// to `to`'s (`mode` 0) or stays the start's (`mode` 1).
    fn move_circle(
        &mut self,
        via: Pose<Base, Tcp>,
        to: Pose<Base, Tcp>,
        v: f64,
        a: f64,
        fixed_orientation: bool,
    ) -> Result<(), String> {
        self.ready_to_move()?;
        let start = self.tcp_pose_now();
        let (p0, p1, p2) = (start.translation(), via.translation(), to.translation());
        // The circle's centre: in the plane of the three points, equidistant from them.
        let (u, w) = (p1 - p0, p2 - p0);
        let normal = u.cross(&w);
        if normal.norm() < 1e-9 {
            return Err("the start, via and to points are on one line: no circle".into());
        }
        let centre = p0
            + (w.cross(&normal) * u.norm_squared() + normal.cross(&u) * w.norm_squared())
                / (2.0 * normal.norm_squared());
        let radius = (p0 - centre).norm();
        let (e1, axis) = ((p0 - centre) / radius, normal.normalize());
        let e2 = axis.cross(&e1);
        let angle_of = |p: Vector3<f64>| {
            let d = p - centre;
            let a = d.dot(&e2).atan2(d.dot(&e1));
            if a < 0.0 {
                a + std::f64::consts::TAU
            } else {
                a
            }
        };
        // The arc from the start through `via` to `to` turns about `axis` (via lies on it).
        let sweep = angle_of(p2);
        let distance = radius * sweep;
        let point = move |f: f64| {
            let angle = sweep * f;
            centre + (e1 * angle.cos() + e2 * angle.sin()) * radius
        };
        let goal = if fixed_orientation {
            Pose::from_parts(p2, *start.rotation())
        } else {
            to
        };
        self.move_tool(
            &start,
            &goal,
            distance,
            &point,
            !fixed_orientation,
            v,
            a,
            0.0,
        )
    }

    fn tcp_pose_now(&self) -> Pose<Base, Tcp> {
        let s = lock(&self.shared.state);
        fk::base_from_tcp(&s.model, &s.tool0_from_tcp, &s.q)
    }

    /// The tool from `start` to `goal` along `point(f)` (f from 0 to 1, `distance` m long), a
    /// rest-to-rest trapezoid under `v` and `a` or in `t`, the orientation slerped from the
    /// start's to the goal's (or kept), by IK every tick.
    #[allow(clippy::too_many_arguments)]
    fn move_tool(
        &mut self,
        start: &Pose<Base, Tcp>,
        goal: &Pose<Base, Tcp>,
        distance: f64,
        point: &dyn Fn(f64) -> Vector3<f64>,
        turn: bool,
        v: f64,
        a: f64,
        t: f64,
    ) -> Result<(), String> {
        let (model, tcp, q0) = {
            let s = lock(&self.shared.state);
            (s.model.clone(), s.tool0_from_tcp, s.q)
        };
        let profile = Trapezoid::new(distance, v, a, t);
        self.arm().servo = None;
        let (r0, r1) = (
            nalgebra::UnitQuaternion::from_rotation_matrix(start.rotation()),
            nalgebra::UnitQuaternion::from_rotation_matrix(goal.rotation()),
        );
        let mut q = q0;
        for f in profile.tick_fractions(self.period(), self.scaling()) {
            let rotation = if turn { r0.slerp(&r1, f) } else { r0 };
            let target = Pose::from_parts(point(f), rotation.to_rotation_matrix());
            let solutions = ik::ik_tcp(&model, &tcp, &target, &q);
            let Some((next, _)) = ik::select_nearest(&solutions, &q, model.limits(), |_| true)
            else {
                self.rest();
                return Err(
                    self.protective_stop("the tool path leaves the reachable workspace".into())
                );
            };
            if !self.next_tick() {
                return Ok(());
            }
            self.step(next)?;
            q = next;
        }
        Ok(())
    }

    /// `servoj`: the reference runs to `target` over `t` (stretched by the speed slider),
    /// the arm following it through the filter of [`crate::motion`].
    fn servo(
        &mut self,
        target: JointVector,
        t: f64,
        lookahead: f64,
        gain: f64,
    ) -> Result<(), String> {
        self.ready_to_move()?;
        let period = self.period();
        let scaling = self.scaling();
        let q_now = lock(&self.shared.state).q;
        // The command's own speed: from the stream's last target (the arm lags it).
        let me = self.gate.id();
        // A stream of another thread (killed, say) is not this one's.
        let from = {
            let mut arm = self.arm();
            if arm.servo.as_ref().is_some_and(|(owner, _)| *owner != me) {
                arm.servo = None;
            }
            arm.servo.as_ref().map_or(q_now, |(_, f)| *f.target())
        };
        self.check_command(&from, &target, t)?;
        let ticks = (t.max(period) / scaling / period).round().max(1.0) as u64;
        let step = {
            let mut arm = self.arm();
            let (_, filter) = arm
                .servo
                .get_or_insert_with(|| (me, ServoFilter::new(q_now, lookahead, gain, period)));
            filter.tune(lookahead, gain, period);
            filter.retarget(target, ticks)
        };
        for k in 1..=ticks {
            if !self.next_tick() {
                return Ok(());
            }
            let reference = if k == ticks {
                target
            } else {
                from + step * k as f64
            };
            let q = lock(&self.shared.state).q;
            let next = match self.arm().servo.as_mut() {
                Some((_, filter)) => filter.next(&q, &reference),
                None => return Ok(()),
            };
            self.step(next)?;
        }
        Ok(())
    }

    /// `speedj`: the joint speeds move to `qd` (rad/s) at `a` (rad/s²), then hold for the
    /// rest of `t` (one tick when none is given).
    fn speed(&mut self, qd: JointVector, a: f64, t: f64) -> Result<(), String> {
        let period = self.period();
        self.hold_speed(t, &mut |runner, tick| {
            Ok(ramp_speed(&runner.speed_before(tick), &qd, a, period))
        })
    }

    /// The loop of `speedj` and `speedl`: for `t` (one tick when none is given), each tick
    /// the arm moves one period at the joint speed `next_qd(self, tick)` gives (rad/s).
    fn hold_speed(
        &mut self,
        t: f64,
        next_qd: &mut dyn FnMut(&mut Runner, u64) -> Result<JointVector, String>,
    ) -> Result<(), String> {
        self.ready_to_move()?;
        self.arm().servo = None;
        let period = self.period();
        let ticks = (t / period).round().max(1.0) as u64;
        for _ in 0..ticks {
            if !self.next_tick() {
                return Ok(());
            }
            let (q, tick) = {
                let s = lock(&self.shared.state);
                (s.q, s.ticks)
            };
            let qd = next_qd(self, tick)?;
            self.step(q + qd * period)?;
        }
        Ok(())
    }

    /// `stopj`/`stopl`: the arm slows to rest at `a` (rad/s²).
    fn stop_moving(&mut self, a: f64) -> Result<(), String> {
        self.arm().servo = None;
        if self.secondary {
            return Ok(());
        }
        let period = self.period();
        // At most the ticks a stop from the hardware's top speed takes at `a`.
        for _ in 0..(4.0 / (a.max(0.1) * period)).ceil() as u64 {
            if !self.next_tick() {
                return Ok(());
            }
            let (q, tick) = {
                let s = lock(&self.shared.state);
                (s.q, s.ticks)
            };
            let before = self.speed_before(tick);
            if before.amax() == 0.0 {
                break;
            }
            let v = ramp_speed(&before, &JointVector::zeros(), a, period);
            self.step(q + v * period)?;
        }
        self.rest();
        Ok(())
    }

    /// Sleeps `secs`: whole control ticks (at least one, not counting paused ones) in a `def`
    /// program, the host's clock in a `sec` program.
    fn sleep(&mut self, secs: f64) -> Result<(), String> {
        if !self.secondary {
            // A pause stops the count, as it stops motion.
            let ticks = (secs.max(0.0) / self.period() - 1e-9).ceil().max(1.0) as u64;
            for _ in 0..ticks {
                if !self.idle_tick()? {
                    break;
                }
            }
            return Ok(());
        }
        let end = Instant::now() + Duration::from_secs_f64(secs.max(0.0));
        while Instant::now() < end && !self.should_stop() {
            std::thread::sleep(
                Duration::from_millis(2).min(end.saturating_duration_since(Instant::now())),
            );
        }
        Ok(())
    }

    /// `speedl`: the tool's speed in base moves to `xd` (m/s, rad/s) at `a` (m/s²) and `a_rot`
    /// (rad/s²), then holds for the rest of `t` (one tick when none is given); the joints
    /// follow by the inverse of the TCP's Jacobian in base.
    fn speed_tool(&mut self, xd: [f64; 6], a: f64, a_rot: f64, t: f64) -> Result<(), String> {
        let period = self.period();
        self.hold_speed(t, &mut |runner, tick| {
            let jacobian = lock(&runner.shared.state)
                .tcp_twist(&JointVector::zeros())
                .1;
            let before = if runner.speed_before(tick).amax() == 0.0 {
                [0.0; 6]
            } else {
                runner.arm().tool_speed
            };
            let mut now = [0.0; 6];
            for (part, limit) in [(0..3, a), (3..6, a_rot)] {
                let delta: Vec<f64> = part.clone().map(|i| xd[i] - before[i]).collect();
                let norm = delta.iter().map(|d| d * d).sum::<f64>().sqrt();
                let k = if norm > limit * period {
                    limit * period / norm
                } else {
                    1.0
                };
                for (j, i) in part.enumerate() {
                    now[i] = before[i] + delta[j] * k;
                }
            }
            let Some(qd) = jacobian.lu().solve(&nalgebra::Vector6::from(now)) else {
                runner.rest();
                return Err(runner.protective_stop("speedl: the arm is at a singularity".into()));
            };
            // A failing step rests the arm, which zeroes this again.
            runner.arm().tool_speed = now;
            Ok(qd)
        })
    }
}
