//! URScript programs on the virtual controller: the primary/secondary (30001/30002) and
//! realtime (30003) connections that receive them and stream state, and the runner that
//! executes them in real time against the controller state — joint speed limits and the
//! safety checks of SPEC §5 on every control tick, a violation being a protective stop.

use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::{IpAddr, SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::{Rotation3, Vector3};
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_kin::{Base, JointVector, Pose, Tcp, fk, ik};

use crate::controller::{ProgramState, RobotMode, SafetyMode, Watchdog, WatchdogAction, ur_pose};
use crate::motion::{ServoFilter, ramp_speed};
use crate::shared::Shared;
use crate::util::{lock, peer, retry, send};
use urdraw_control::trajectory::Trapezoid;
use urdraw_ur::primary::{self, DhTable, RobotStateData};
use urdraw_ur::script::{self, Host, SERVOJ_GAIN_RANGE, SERVOJ_LOOKAHEAD_RANGE_SECS, Value};

/// The longest script a client may send, bytes.
pub const MAX_SCRIPT: usize = 1 << 20;

fn now_ms(shared: &Shared) -> u64 {
    (lock(&shared.state).timestamp_secs() * 1e3) as u64
}

fn broadcast(shared: &Shared, bytes: Vec<u8>) {
    let mut m = lock(&shared.messages);
    m.push(bytes);
    // Keep the log bounded: late clients get the newest messages.
    if m.len() > 4096 {
        m.drain(..2048);
    }
}

fn robot_state(shared: &Shared) -> Vec<u8> {
    let s = lock(&shared.state);
    let m = &s.model;
    let six = |v: &JointVector| std::array::from_fn(|i| v[i]);
    primary::encode_robot_state(&RobotStateData {
        timestamp_ms: (s.timestamp_secs() * 1e3) as u64,
        power_on: s.robot_mode != RobotMode::PowerOff,
        protective_stopped: s.safety_mode == SafetyMode::ProtectiveStop,
        emergency_stopped: s.safety_mode == SafetyMode::RobotEmergencyStop,
        program_running: s.program == ProgramState::Playing,
        program_paused: s.program == ProgramState::Paused,
        robot_mode: s.robot_mode.code() as i8,
        speed_scaling: 1.0,
        q_actual: six(&s.q),
        q_target: six(&s.q),
        qd_actual: six(&s.qd),
        tcp_pose: s.tcp_pose(),
        tcp_offset: ur_pose(&s.tool0_from_tcp),
        dh: DhTable {
            a_m: *m.a_m(),
            d_m: *m.d_m(),
            alpha_rad: *m.alpha_rad(),
            theta_offset_rad: *m.theta_offset_rad(),
        },
        joint_limits: {
            let l = m.limits();
            std::array::from_fn(|i| {
                (
                    l.position_min_rad[i],
                    l.position_max_rad[i],
                    l.speed_max_rad_per_s[i],
                    l.accel_max_rad_per_s2[i],
                )
            })
        },
        // URCL's robot types: UR3 1, UR5 2, UR10 3, UR16 4, UR20 7, UR30 8; other models 2.
        robot_type: match m.name().trim_end_matches('e') {
            "ur3" => 1,
            "ur10" => 3,
            "ur16" => 4,
            "ur20" => 7,
            "ur30" => 8,
            _ => 2,
        },
        safety_mode: s.safety_mode.code() as u8,
        digital_outputs: (s.digital_outputs & 0xffff) as u32,
        analog_outputs: s.analog_outputs,
        tool_output_voltage_v: s.tool_voltage_v as u8,
    })
}

/// Splits received text into programs: a `def`/`sec` block up to its `end` in column 1, or a
/// single line. Returns what is complete; the rest stays in `pending`.
fn take_scripts(pending: &mut String) -> Vec<String> {
    let mut out = Vec::new();
    while let Some(first_end) = pending.find('\n') {
        let first = &pending[..first_end];
        if first.trim().is_empty() {
            pending.drain(..=first_end);
            continue;
        }
        if first.starts_with("def ") || first.starts_with("sec ") {
            // Find a line that is exactly `end` (column 1).
            let mut at = first_end + 1;
            let mut found = None;
            while let Some(rel) = pending[at..].find('\n') {
                let line = &pending[at..at + rel];
                if line.trim_end() == "end" {
                    found = Some(at + rel + 1);
                    break;
                }
                at += rel + 1;
            }
            match found {
                Some(end) => out.push(pending.drain(..end).collect()),
                None => break,
            }
        } else {
            out.push(pending.drain(..=first_end).collect());
        }
    }
    out
}

/// The emergency-stop button: the program stops, the arm stays where it is and loses power
/// (UR's e-stop is a stop category 1), and the safety mode is ROBOT_EMERGENCY_STOP until
/// [`release_emergency_stop`]; the dashboard cannot power it on meanwhile.
pub(crate) fn emergency_stop(shared: &Shared) {
    {
        let mut s = lock(&shared.state);
        s.safety_mode = SafetyMode::RobotEmergencyStop;
        s.robot_mode = RobotMode::PowerOff;
        s.program = ProgramState::Stopped;
        s.qd = JointVector::zeros();
    }
    let t = now_ms(shared);
    broadcast(
        shared,
        primary::encode_text(t, "emergency stop: the emergency stop button was pressed"),
    );
    log::warn!("emergency stop");
}

/// Releases the emergency-stop button. As on a UR, the e-stop cut the arm's power: it must
/// be powered on and its brakes released again.
pub(crate) fn release_emergency_stop(shared: &Shared) {
    {
        let mut s = lock(&shared.state);
        if s.safety_mode != SafetyMode::RobotEmergencyStop {
            return;
        }
        s.safety_mode = SafetyMode::Normal;
    }
    let t = now_ms(shared);
    broadcast(
        shared,
        primary::encode_text(t, "emergency stop released: power on to continue"),
    );
    log::info!("emergency stop released; the robot is powered off");
}

/// Runs or rejects a received script (or a primary interface command).
pub(crate) fn submit(shared: &Arc<Shared>, text: &str, client: Option<IpAddr>) {
    // The primary interface's own commands (UR's "primary commands", which URCL's
    // PrimaryClient sends), not URScript.
    let command = text.trim();
    let interface: Option<&[&str]> = match command {
        "power on" => Some(&["power on"]),
        "power off" => Some(&["power off"]),
        // From POWER_OFF too: power on, then release the brakes, as a controller does.
        "set robotmode run" => Some(&["power on", "brake release"]),
        "set unlock protective stop" => Some(&["unlock protective stop"]),
        "stop program" => Some(&["stop"]),
        _ => None,
    };
    if let Some(commands) = interface {
        // `stop` sets the program state STOPPED, which the running program's interpreter
        // asks between statements.
        let mut s = lock(&shared.state);
        for c in commands {
            s.dashboard(c);
        }
        return;
    }
    let program = match script::parse(text) {
        Ok(p) => p,
        Err(e) => {
            log::warn!("script rejected: {e}");
            let t = now_ms(shared);
            broadcast(
                shared,
                primary::encode_runtime_exception(t, e.line as i32, e.column as i32, &e.message),
            );
            return;
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    let runner_shared = Arc::clone(shared);
    let runner_stop = Arc::clone(&stop);
    if program.secondary {
        std::thread::spawn(move || run_program(runner_shared, program, runner_stop, client));
        return;
    }
    // A new `def` program replaces the running one. The slot stays locked from the old
    // program's stop to the new one's start, so that two programs submitted at once (on two
    // script ports) run one after the other, never together. Program threads never take this
    // lock, so joining under it cannot deadlock.
    let mut slot = lock(&shared.program);
    if let Some((old, thread)) = slot.take() {
        old.store(true, Ordering::Relaxed);
        let _ = thread.join();
    }
    let thread =
        std::thread::spawn(move || run_program(runner_shared, program, runner_stop, client));
    *slot = Some((stop, thread));
}

fn run_program(
    shared: Arc<Shared>,
    program: script::Program,
    stop: Arc<AtomicBool>,
    client: Option<IpAddr>,
) {
    let ended_by_replacement = Arc::clone(&stop);
    let t = now_ms(&shared);
    broadcast(
        &shared,
        primary::encode_key(t, "PROGRAM_XXX_STARTED", &program.name),
    );
    if !program.secondary {
        lock(&shared.state).program = ProgramState::Playing;
    }
    let (model, safety_box) = {
        let s = lock(&shared.state);
        (s.model.clone(), s.safety_box_in_table_m)
    };
    let mut config = SafetyConfig::default_for(&model);
    if let Some((lo, hi)) = safety_box {
        config.box_min_in_table_m = lo.into();
        config.box_max_in_table_m = hi.into();
    }
    let program = Arc::new(program);
    let arm = Arc::new(Mutex::new(ArmMotion::default()));
    let sockets = Arc::new(Mutex::new(HashMap::new()));
    let runner_shared = Arc::clone(&shared);
    let secondary = program.secondary;
    let new_host: Arc<script::NewHost> = Arc::new(move |gate| {
        Box::new(Runner {
            safety: Safety::new(config.clone()),
            shared: Arc::clone(&runner_shared),
            stop: Arc::clone(&stop),
            secondary,
            gate,
            arm: Arc::clone(&arm),
            sockets: Arc::clone(&sockets),
            client,
        })
    });
    // A `def` program moves with the control loop: its threads run in the loop's ticks.
    let slot = (!program.secondary).then(|| shared.clock.enter_program());
    let outcome = script::run(Arc::clone(&program), new_host);
    drop(slot);
    if let Err(e) = outcome {
        let t = now_ms(&shared);
        log::warn!("program {} stopped: {e}", program.name);
        broadcast(
            &shared,
            primary::encode_runtime_exception(t, e.line as i32, e.column as i32, &e.message),
        );
    }
    if !program.secondary {
        let mut s = lock(&shared.state);
        // What a program set for its own run ends with it.
        s.settings.force_mode = None;
        s.settings.watchdogs.clear();
        if !ended_by_replacement.load(Ordering::Relaxed) {
            s.program = ProgramState::Stopped;
            s.qd = JointVector::zeros();
        }
    }
    let t = now_ms(&shared);
    broadcast(
        &shared,
        primary::encode_key(t, "PROGRAM_XXX_STOPPED", &program.name),
    );
}

/// The arm's motion from one control tick to the next, shared by the threads of a program
/// (only one of them runs at a time, and one moves the arm in a tick).
#[derive(Default)]
struct ArmMotion {
    /// The tick of the arm's last step and its speed then, rad/s: the acceleration of the
    /// next step is measured from it (from rest when the arm stood still in between).
    last_step: Option<(u64, JointVector)>,
    /// `servoj`'s filter while a stream runs (or the arm still settles on its last target).
    /// The thread streaming it is the first.
    servo: Option<(u64, ServoFilter)>,
    /// `speedl`'s tool speed at the last step: v (m/s) and w (rad/s) in base.
    tool_speed: [f64; 6],
    /// The target of the newest `movej`/`movel` (its TCP in base, UR's pose form):
    /// `get_target_waypoint`.
    waypoint: Option<[f64; 6]>,
}

/// The host of one thread of a program.
struct Runner {
    shared: Arc<Shared>,
    stop: Arc<AtomicBool>,
    safety: Safety,
    secondary: bool,
    /// The thread's place in the program's schedule.
    gate: script::Gate,
    arm: Arc<Mutex<ArmMotion>>,
    /// The program's sockets by name (URScript's `socket_name`), shared by its threads.
    sockets: Arc<Mutex<HashMap<String, ScriptSocket>>>,
    /// The address of the client that sent the program: the only one its sockets may reach.
    client: Option<IpAddr>,
}

/// What a group of builtins (`Runner::call_state`, `call_socket`, `call_settings`) answers
/// for a name that is not one of its own, so that the next group is asked.
const UNHANDLED: &str = "\0not this group's builtin";

/// A socket a program opened to its client (`socket_open`).
struct ScriptSocket {
    stream: TcpStream,
    /// Bytes received and not yet read by the program.
    received: Vec<u8>,
}

/// Sockets a program may have open at once.
pub const MAX_SOCKETS: usize = 8;
/// How long `socket_open` waits for the client to accept.
pub const SOCKET_CONNECT_TIMEOUT: Duration = Duration::from_millis(500);

fn number(
    args: &[Value],
    kwargs: &HashMap<String, Value>,
    index: usize,
    name: &str,
    default: f64,
) -> Result<f64, String> {
    match kwargs.get(name).or_else(|| args.get(index)) {
        Some(v) => v
            .number()
            .ok_or_else(|| format!("`{name}` must be a number, got {v}")),
        None => Ok(default),
    }
}

fn six(args: &[Value], index: usize, name: &str) -> Result<[f64; 6], String> {
    let v = args
        .get(index)
        .ok_or_else(|| format!("`{name}` is missing"))?;
    v.six()
        .ok_or_else(|| format!("`{name}` needs six numbers, got {v}"))
}

/// Six numbers given by keyword `name` or at position `index`, if given.
fn optional_six(
    args: &[Value],
    kwargs: &HashMap<String, Value>,
    index: usize,
    name: &str,
) -> Result<Option<[f64; 6]>, String> {
    kwargs
        .get(name)
        .or_else(|| args.get(index))
        .map(|v| {
            v.six()
                .ok_or_else(|| format!("`{name}` needs six numbers, got {v}"))
        })
        .transpose()
}

/// Joints as URScript's list of six numbers.
fn joint_list(q: &JointVector) -> Value {
    Value::List(q.iter().map(|v| Value::Number(*v)).collect())
}

fn pose_of<In, Of>(p: &[f64; 6]) -> Pose<In, Of> {
    Pose::from_parts(
        Vector3::new(p[0], p[1], p[2]),
        Rotation3::from_scaled_axis(Vector3::new(p[3], p[4], p[5])),
    )
}

/// The protective-stop text of joint index `i` turning at `speed` (rad/s), over its limit.
fn too_fast(i: usize, speed: f64, limits: &urdraw_kin::JointLimits) -> String {
    format!(
        "joint {} would turn at {speed:.3} rad/s, over its limit {:.3} rad/s",
        i + 1,
        limits.speed_max_rad_per_s[i]
    )
}

impl Runner {
    fn period(&self) -> f64 {
        self.shared.config.period_secs()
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

    fn protective_stop(&self, reason: String) -> String {
        {
            let mut s = lock(&self.shared.state);
            s.safety_mode = SafetyMode::ProtectiveStop;
            s.program = ProgramState::Stopped;
            s.qd = JointVector::zeros();
        }
        let t = now_ms(&self.shared);
        broadcast(
            &self.shared,
            primary::encode_text(t, &format!("protective stop: {reason}")),
        );
        log::warn!("protective stop: {reason}");
        format!("protective stop: {reason}")
    }

    /// Uses up one control tick: a `def` program ends its slice of the control loop's tick
    /// and waits for the next one; a `sec` program (which cannot move) sleeps one period.
    /// False when the program must end.
    /// The other threads of the program get their slices of the tick meanwhile.
    fn tick(&self) -> bool {
        self.gate.tick(&|| self.wait_tick()) && !self.should_stop()
    }

    fn arm(&self) -> std::sync::MutexGuard<'_, ArmMotion> {
        lock(&self.arm)
    }

    /// Waits out a pause, tick by tick; false when the program must end. The arm holds
    /// still meanwhile: a servo stream starts again from rest.
    /// Called right after a [`Runner::tick`] that said the program goes on.
    fn hold_while_paused(&mut self) -> bool {
        let mut paused = false;
        loop {
            if lock(&self.shared.state).program != ProgramState::Paused {
                if paused {
                    self.rest();
                }
                return true;
            }
            paused = true;
            if !self.tick() {
                return false;
            }
        }
    }

    /// The next control tick, the program going on: false when it must end.
    fn next_tick(&mut self) -> bool {
        self.tick() && self.hold_while_paused()
    }

    /// A tick the program spends without commanding motion (`sync`, `sleep`, a pause in a
    /// servo stream): the arm goes on settling on `servoj`'s last target.
    fn idle_tick(&mut self) -> Result<bool, String> {
        if !self.next_tick() {
            return Ok(false);
        }
        let q = lock(&self.shared.state).q;
        let next = {
            let mut arm = self.arm();
            // Only the thread whose stream it is settles it.
            let Some((owner, servo)) = arm.servo.as_mut().map(|s| (s.0, &mut s.1)) else {
                return Ok(true);
            };
            if owner != self.gate.id() {
                return Ok(true);
            }
            if servo.settled(&q) {
                arm.servo = None;
                return Ok(true);
            }
            let target = *servo.target();
            servo.next(&q, &target)
        };
        self.step(next)?;
        Ok(true)
    }

    /// The arm at rest where it is: no servo stream, no speed.
    fn rest(&mut self) {
        let mut arm = self.arm();
        arm.servo = None;
        arm.last_step = None;
        arm.tool_speed = [0.0; 6];
    }

    /// The arm's speed in the tick before this one, rad/s (zero if it stood still).
    fn speed_before(&self, tick: u64) -> JointVector {
        match self.arm().last_step {
            Some((t, qd)) if t + 1 == tick => qd,
            _ => JointVector::zeros(),
        }
    }

    /// This tick's step of the arm to `q` (rad), checked against the joint limits, the
    /// hardware's speed and acceleration and the safety cell: a violation is a protective
    /// stop, and the arm stays where it was.
    fn step(&mut self, q: JointVector) -> Result<(), String> {
        let period = self.period();
        let mut s = lock(&self.shared.state);
        if self.arm().last_step.is_some_and(|(t, _)| t == s.ticks) {
            return Err("two threads moved the robot in one control tick".into());
        }
        let limits = *s.model.limits();
        let qd = (q - s.q) / period;
        let before = self.speed_before(s.ticks);
        let problem = if let Some((i, v)) = limits.first_violation(&q) {
            Some(format!(
                "joint {} would reach {v:.4} rad, outside its limits",
                i + 1
            ))
        } else if let Some(i) =
            (0..6).find(|&i| qd[i].abs() > limits.speed_max_rad_per_s[i] * 1.001)
        {
            Some(too_fast(i, qd[i].abs(), &limits))
        } else if let Some(i) = (0..6)
            .find(|&i| (qd[i] - before[i]).abs() / period > limits.accel_max_rad_per_s2[i] * 1.001)
        {
            Some(format!(
                "joint {} would accelerate at {:.1} rad/s², over its hardware limit {:.1} rad/s²",
                i + 1,
                (qd[i] - before[i]).abs() / period,
                limits.accel_max_rad_per_s2[i]
            ))
        } else {
            self.safety
                .check_configuration(&s.model, &s.tool0_from_tcp, &q)
                .first()
                .map(ToString::to_string)
        };
        if let Some(v) = problem {
            drop(s);
            self.rest();
            return Err(self.protective_stop(v));
        }
        s.q = q;
        s.qd = qd;
        self.arm().last_step = Some((s.ticks, qd));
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
}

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

/// The bit of `digital_outputs` that digital output `n` of setter `name` is: standard 0–7
/// (bits 0–7), configurable 0–7 (8–15), tool 0–1 (16–17); `set_digital_out` numbers the
/// standard outputs 0–7 and the tool's 8–9, as on a CB3.
fn output_bit(name: &str, n: f64) -> Result<u32, String> {
    let (count, base) = match name {
        "set_standard_digital_out" => (8.0, 0),
        "set_configurable_digital_out" => (8.0, 8),
        "set_tool_digital_out" => (2.0, 16),
        _ => (10.0, 0),
    };
    if !(n >= 0.0 && n < count && n.fract() == 0.0) {
        return Err(format!(
            "digital output {n} does not exist (0–{})",
            count - 1.0
        ));
    }
    let n = n as u32;
    Ok(if name == "set_digital_out" && n >= 8 {
        16 + n - 8
    } else {
        base + n
    })
}

/// `optimovej`/`optimovel`'s fractions, in (0, 1].
fn fractions(a: f64, v: f64) -> Result<(), String> {
    if a > 0.0 && a <= 1.0 && v > 0.0 && v <= 1.0 {
        Ok(())
    } else {
        Err(format!("a and v are fractions in (0, 1], got a={a}, v={v}"))
    }
}

/// Three numbers given by keyword `name` or at position `index`, or `default`.
fn three(
    args: &[Value],
    kw: &HashMap<String, Value>,
    index: usize,
    name: &str,
    default: [f64; 3],
) -> Result<[f64; 3], String> {
    match kw.get(name).or_else(|| args.get(index)) {
        None => Ok(default),
        Some(Value::List(l)) if l.len() == 3 => {
            let v: Option<Vec<f64>> = l.iter().map(Value::number).collect();
            v.and_then(|v| v.try_into().ok())
                .ok_or_else(|| format!("`{name}` needs three numbers"))
        }
        Some(v) => Err(format!("`{name}` needs three numbers, got {v}")),
    }
}

fn list_of<const N: usize>(v: [f64; N]) -> Value {
    Value::List(v.iter().map(|x| Value::Number(*x)).collect())
}

impl Runner {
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

    /// `socket_open`, `socket_close`, `socket_send_int`, `socket_send_string`,
    /// `socket_send_line`, `socket_read_binary_integer`: sandboxed, a program reaches only the
    /// address of the client that sent it; reads consume ticks while they wait. `None` for a
    /// name that is none of them.
    fn call_socket(
        &mut self,
        name: &str,
        args: &[Value],
        kw: &HashMap<String, Value>,
    ) -> Option<Result<Value, String>> {
        let text = |k: &str, i: usize, default: &str| -> Result<String, String> {
            match kw.get(k).or_else(|| args.get(i)) {
                None => Ok(default.to_string()),
                Some(Value::Str(s)) => Ok(s.clone()),
                Some(v) => Err(format!("`{k}` is a string, got {v}")),
            }
        };
        Some((|| match name {
            "socket_open" => {
                let address = text("address", 0, "")?;
                let port = number(args, kw, 1, "port", -1.0)?;
                let socket_name = text("socket_name", 2, "socket_0")?;
                if !(1.0..=65535.0).contains(&port) || port.fract() != 0.0 {
                    return Err(format!("port {port} is not a TCP port"));
                }
                let ip: IpAddr = match address.parse() {
                    Ok(ip) => ip,
                    Err(_) => {
                        log::warn!("socket_open: `{address}` is not an IP address; refused");
                        return Ok(Value::Bool(false));
                    }
                };
                if self.client != Some(ip) {
                    log::warn!(
                        "socket_open: {address} is not the address of the client that sent the program; refused"
                    );
                    return Ok(Value::Bool(false));
                }
                let mut sockets = lock(&self.sockets);
                if !sockets.contains_key(&socket_name) && sockets.len() >= MAX_SOCKETS {
                    return Err(format!("at most {MAX_SOCKETS} sockets are open at once"));
                }
                let addr = SocketAddr::new(ip, port as u16);
                let opened = TcpStream::connect_timeout(&addr, SOCKET_CONNECT_TIMEOUT)
                    .and_then(|stream| {
                        stream.set_nodelay(true)?;
                        stream.set_nonblocking(true)?;
                        Ok(stream)
                    });
                Ok(Value::Bool(match opened {
                    Ok(stream) => {
                        sockets.insert(
                            socket_name,
                            ScriptSocket {
                                stream,
                                received: Vec::new(),
                            },
                        );
                        true
                    }
                    Err(_) => false,
                }))
            }
            "socket_close" => {
                let socket_name = text("socket_name", 0, "socket_0")?;
                if let Some(s) = lock(&self.sockets).remove(&socket_name) {
                    let _ = s.stream.shutdown(std::net::Shutdown::Both);
                }
                Ok(Value::None)
            }
            "socket_send_int" | "socket_send_string" | "socket_send_line" => {
                let value = args.first().ok_or("`value` is missing")?;
                let socket_name = text("socket_name", 1, "socket_0")?;
                let bytes = match (name, value) {
                    ("socket_send_int", v) => {
                        let n = v.number().ok_or_else(|| format!("`value` is a number, got {v}"))?;
                        (n as i32).to_be_bytes().to_vec()
                    }
                    ("socket_send_line", v) => format!("{v}\n").into_bytes(),
                    (_, v) => v.to_string().into_bytes(),
                };
                let mut sockets = lock(&self.sockets);
                let Some(s) = sockets.get_mut(&socket_name) else {
                    return Ok(Value::Bool(false));
                };
                Ok(Value::Bool(send(&mut s.stream, &bytes).is_ok()))
            }
            // A list: the count read, then the integers (big-endian int32); `[0, …]` when
            // `timeout` (s) passed first; 0 waits without end.
            "socket_read_binary_integer" => {
                let count = number(args, kw, 0, "number", 1.0)?;
                if !(1.0..=30.0).contains(&count) || count.fract() != 0.0 {
                    return Err(format!("number is 1–30, got {count}"));
                }
                let count = count as usize;
                let socket_name = text("socket_name", 1, "socket_0")?;
                let timeout_secs = number(args, kw, 2, "timeout", 2.0)?;
                let ticks = (timeout_secs > 0.0).then(|| (timeout_secs / self.period()).ceil() as u64);
                let failed = || Value::List(vec![Value::Number(0.0); count + 1]);
                let mut waited = 0u64;
                loop {
                    {
                        let mut sockets = lock(&self.sockets);
                        let Some(s) = sockets.get_mut(&socket_name) else {
                            return Ok(failed());
                        };
                        let mut chunk = [0u8; 4096];
                        // At most 64 KiB waits here; beyond it the client is held back by TCP.
                        while s.received.len() < 1 << 16 {
                            match s.stream.read(&mut chunk) {
                                Ok(0) => {
                                    sockets.remove(&socket_name);
                                    return Ok(failed());
                                }
                                Ok(n) => s.received.extend_from_slice(&chunk[..n]),
                                Err(e) if retry(&e) => break,
                                Err(_) => {
                                    sockets.remove(&socket_name);
                                    return Ok(failed());
                                }
                            }
                        }
                        if s.received.len() >= 4 * count {
                            let mut out = vec![Value::Number(count as f64)];
                            out.extend(s.received.drain(..4 * count).collect::<Vec<u8>>().chunks(4).map(|b| {
                                Value::Number(f64::from(i32::from_be_bytes([b[0], b[1], b[2], b[3]])))
                            }));
                            return Ok(Value::List(out));
                        }
                    }
                    if ticks.is_some_and(|t| waited >= t) {
                        return Ok(failed());
                    }
                    waited += 1;
                    if !self.idle_tick()? {
                        return Ok(failed());
                    }
                }
            }
            _ => Err(UNHANDLED.into()),
        })())
        .filter(|r| !matches!(r, Err(e) if e == UNHANDLED))
    }

    /// The settings, force and state builtins (no motion); `None` for a name that is none
    /// of them.
    fn call_settings(
        &mut self,
        name: &str,
        args: &[Value],
        kw: &HashMap<String, Value>,
    ) -> Option<Result<Value, String>> {
        let run = || -> Result<Value, String> {
            let mut s = lock(&self.shared.state);
            let settings = &mut s.settings;
            match name {
                "force_mode" => {
                    let task_frame = six(args, 0, "task_frame")?;
                    let selection = six(args, 1, "selection_vector")?;
                    let wrench = six(args, 2, "wrench")?;
                    let frame_type = number(args, kw, 3, "type", 2.0)?;
                    let limits = six(args, 4, "limits")?;
                    if selection.iter().any(|v| *v != 0.0 && *v != 1.0) {
                        return Err(format!("selection_vector holds 0 or 1, got {selection:?}"));
                    }
                    if ![1.0, 2.0, 3.0].contains(&frame_type) {
                        return Err(format!("type is 1, 2 or 3, got {frame_type}"));
                    }
                    settings.force_mode = Some(crate::controller::ForceMode {
                        task_frame,
                        selection,
                        wrench,
                        frame_type: frame_type as i32,
                        limits,
                    });
                }
                "end_force_mode" => settings.force_mode = None,
                "force_mode_set_damping" => {
                    let d = number(args, kw, 0, "damping", 0.005)?;
                    if !(0.0..=1.0).contains(&d) {
                        return Err(format!("damping is 0–1, got {d}"));
                    }
                    settings.force_damping = d;
                }
                "force_mode_set_gain_scaling" => {
                    let g = number(args, kw, 0, "scaling", 1.0)?;
                    if !(0.0..=2.0).contains(&g) {
                        return Err(format!("scaling is 0–2, got {g}"));
                    }
                    settings.force_gain_scaling = g;
                }
                "zero_ftsensor" => settings.ft_zeroed += 1,
                "enable_external_ft_sensor" | "ft_rtde_input_enable" => {
                    let enable = kw
                        .get("enable")
                        .or_else(|| args.first())
                        .is_some_and(|v| v.number().is_some_and(|n| n != 0.0));
                    let mass_kg = number(args, kw, 1, "sensor_mass", 0.0)?;
                    let measuring_offset_m =
                        three(args, kw, 2, "sensor_measuring_offset", [0.0; 3])?;
                    let cog_m = three(args, kw, 3, "sensor_cog", [0.0; 3])?;
                    settings.external_ft = enable.then_some(crate::controller::ExternalFtSensor {
                        via_rtde: name == "ft_rtde_input_enable",
                        mass_kg,
                        measuring_offset_m,
                        cog_m,
                    });
                }
                // A kinematic arm touches nothing: no contact, ever.
                "tool_contact" => return Ok(Value::Number(0.0)),
                // The built-in sensor reads zero; an external one over RTDE what it was sent.
                "get_tcp_force" => {
                    let via_rtde = settings.external_ft.as_ref().is_some_and(|f| f.via_rtde);
                    let wrench = if via_rtde {
                        s.external_wrench
                    } else {
                        [0.0; 6]
                    };
                    return Ok(list_of(wrench));
                }
                "set_payload" | "set_target_payload" | "set_payload_mass" => {
                    let m = number(args, kw, 0, "m", 0.0)?;
                    if !(m.is_finite() && m >= 0.0) {
                        return Err(format!("the mass is a number ≥ 0 kg, got {m}"));
                    }
                    settings.payload_mass_kg = m;
                    if name != "set_payload_mass" {
                        settings.payload_cog_m = three(args, kw, 1, "cog", settings.payload_cog_m)?;
                    }
                    if name == "set_target_payload" {
                        settings.payload_inertia_kg_m2 =
                            optional_six(args, kw, 2, "inertia")?.unwrap_or([0.0; 6]);
                    }
                }
                "set_payload_cog" => {
                    settings.payload_cog_m = three(args, kw, 0, "CoG", settings.payload_cog_m)?;
                }
                "get_target_payload" => return Ok(Value::Number(settings.payload_mass_kg)),
                "get_target_payload_cog" => return Ok(list_of(settings.payload_cog_m)),
                "get_target_payload_inertia" => return Ok(list_of(settings.payload_inertia_kg_m2)),
                "set_gravity" => {
                    settings.gravity_in_base_m_per_s2 = three(args, kw, 0, "d", [0.0, 0.0, 9.82])?;
                }
                "rtde_set_watchdog" => {
                    let variable = match kw.get("variable_name").or_else(|| args.first()) {
                        Some(Value::Str(v)) => v.clone(),
                        other => {
                            return Err(format!(
                                "variable_name is a string, got {}",
                                other.map_or("nothing".into(), |v| v.to_string())
                            ));
                        }
                    };
                    if urdraw_ur::rtde::variable_type(&variable, urdraw_ur::rtde::Direction::Input)
                        .is_none()
                    {
                        return Err(format!("`{variable}` is not an RTDE input"));
                    }
                    let hz = number(args, kw, 1, "min_frequency", 0.0)?;
                    // UR's string options are taken in any case ("PAUSE", as UR's own
                    // RTDE examples write it).
                    let action = match kw.get("action").or_else(|| args.get(2)) {
                        None => WatchdogAction::Pause,
                        Some(Value::Str(a)) if a.eq_ignore_ascii_case("ignore") => {
                            WatchdogAction::Ignore
                        }
                        Some(Value::Str(a)) if a.eq_ignore_ascii_case("pause") => {
                            WatchdogAction::Pause
                        }
                        Some(Value::Str(a)) if a.eq_ignore_ascii_case("stop") => {
                            WatchdogAction::Stop
                        }
                        Some(other) => {
                            return Err(format!(
                                "action is \"ignore\", \"pause\" or \"stop\", got {other}"
                            ));
                        }
                    };
                    let now = s.ticks;
                    let dogs = &mut s.settings.watchdogs;
                    dogs.retain(|w| w.variable != variable);
                    // A frequency of 0 removes the watchdog.
                    if hz > 0.0 {
                        dogs.push(Watchdog {
                            variable,
                            min_frequency_hz: hz,
                            action,
                            last_write_tick: now,
                        });
                    } else if hz < 0.0 {
                        return Err(format!("min_frequency is ≥ 0 Hz, got {hz}"));
                    }
                }
                _ => return Err(UNHANDLED.into()),
            }
            Ok(Value::None)
        };
        Some(run()).filter(|r| !matches!(r, Err(e) if e == UNHANDLED))
    }

    /// The arm's state and kinematics builtins; `None` for a name that is none of them.
    fn call_state(
        &mut self,
        name: &str,
        args: &[Value],
        kw: &HashMap<String, Value>,
    ) -> Option<Result<Value, String>> {
        let s = lock(&self.shared.state);
        let in_tcp = |p: &[f64; 6]| -> Pose<Tcp, Tcp> { pose_of(p) };
        Some((|| match name {
            // The arm follows its target within a tick: the target is where it is.
            "get_actual_joint_positions" | "get_target_joint_positions" | "get_joint_positions" => {
                Ok(joint_list(&s.q))
            }
            "get_actual_joint_speeds" | "get_target_joint_speeds" => Ok(joint_list(&s.qd)),
            "get_actual_tcp_pose" | "get_target_tcp_pose" => Ok(Value::Pose(s.tcp_pose())),
            "get_actual_tcp_speed" | "get_target_tcp_speed" => {
                Ok(Value::Pose(s.tcp_twist(&s.qd).0))
            }
            "get_actual_tool_flange_pose" => {
                Ok(Value::Pose(ur_pose(&fk::base_from_tool0(&s.model, &s.q))))
            }
            "get_tcp_offset" => Ok(Value::Pose(ur_pose(&s.tool0_from_tcp))),
            "get_standard_digital_out"
            | "get_configurable_digital_out"
            | "get_tool_digital_out"
            | "get_digital_out" => {
                let setter = name.replacen("get_", "set_", 1);
                let bit = output_bit(&setter, number(args, kw, 0, "n", -1.0)?)?;
                Ok(Value::Bool(s.digital_outputs >> bit & 1 == 1))
            }
            // Nothing is wired to the virtual controller's inputs.
            "get_standard_digital_in"
            | "get_configurable_digital_in"
            | "get_tool_digital_in"
            | "get_digital_in" => {
                let setter = name.replacen("get_", "set_", 1).replace("_in", "_out");
                output_bit(&setter, number(args, kw, 0, "n", -1.0)?)?;
                Ok(Value::Bool(false))
            }
            "get_standard_analog_in" | "get_analog_in" | "get_tool_analog_in" => {
                let n = number(args, kw, 0, "n", -1.0)?;
                if n != 0.0 && n != 1.0 {
                    return Err(format!("analog input {n} does not exist (0 or 1)"));
                }
                Ok(Value::Number(0.0))
            }
            "get_target_waypoint" => Ok(Value::Pose(
                self.arm().waypoint.unwrap_or_else(|| s.tcp_pose()),
            )),
            // The external torques: a kinematic arm meets no forces.
            "get_joint_torques" => Ok(list_of([0.0; 6])),
            "get_freedrive_status" => Ok(Value::Number(f64::from(u8::from(s.free_drive)))),
            "is_steady" => Ok(Value::Bool(
                s.qd.amax() < 1e-9 && self.arm().last_step.is_none_or(|(t, _)| t + 1 < s.ticks),
            )),
            "get_steptime" => Ok(Value::Number(self.period())),
            "get_actual_joint_positions_history" => {
                let steps = number(args, kw, 0, "steps", 0.0)?;
                if !(steps >= 0.0 && steps.fract() == 0.0) {
                    return Err(format!("steps is a whole number ≥ 0, got {steps}"));
                }
                let steps = steps as u64;
                if steps == 0 {
                    return Ok(joint_list(&s.q));
                }
                let wanted = s.ticks.saturating_sub(steps);
                self.shared
                    .clock
                    .snapshots_after(wanted.saturating_sub(1))
                    .first()
                    .filter(|(tick, _)| *tick == wanted)
                    .map(|(_, state)| joint_list(&state.q))
                    .ok_or_else(|| {
                        format!(
                            "the controller keeps {} steps of history, asked {steps}",
                            crate::clock::HISTORY
                        )
                    })
            }
            "is_within_safety_limits" => {
                let v = args.first().ok_or("`pose` is missing")?;
                let six = v
                    .six()
                    .ok_or_else(|| format!("needs six numbers, got {v}"))?;
                let q = match v {
                    Value::Pose(_) => {
                        let goal: Pose<Base, Tcp> = pose_of(&six);
                        let solutions = ik::ik_tcp(&s.model, &s.tool0_from_tcp, &goal, &s.q);
                        match ik::select_nearest(&solutions, &s.q, s.model.limits(), |_| true) {
                            Some((q, _)) => q,
                            None => return Ok(Value::Bool(false)),
                        }
                    }
                    _ => JointVector::from(six),
                };
                let safe = s.model.limits().first_violation(&q).is_none()
                    && self
                        .safety
                        .check_configuration(&s.model, &s.tool0_from_tcp, &q)
                        .is_empty();
                Ok(Value::Bool(safe))
            }
            // p_from ∘ p_from_to: p_from_to expressed in p_from's frame.
            "pose_trans" => {
                let a: Pose<Base, Tcp> = pose_of(&six(args, 0, "p_from")?);
                Ok(Value::Pose(ur_pose(
                    &(a * in_tcp(&six(args, 1, "p_from_to")?)),
                )))
            }
            "pose_inv" => {
                let a: Pose<Base, Tcp> = pose_of(&six(args, 0, "p_from")?);
                Ok(Value::Pose(ur_pose(&a.inverse())))
            }
            // UR's pose_add: positions added, rotations composed (R1·R2); pose_sub: positions
            // subtracted, R_to·R_from⁻¹.
            "pose_add" | "pose_sub" => {
                let (a, b) = (six(args, 0, "p_1")?, six(args, 1, "p_2")?);
                let (ra, rb) = (
                    Rotation3::from_scaled_axis(Vector3::new(a[3], a[4], a[5])),
                    Rotation3::from_scaled_axis(Vector3::new(b[3], b[4], b[5])),
                );
                let (sign, r) = if name == "pose_add" {
                    (1.0, ra * rb)
                } else {
                    (-1.0, ra * rb.inverse())
                };
                let w = r.scaled_axis();
                Ok(Value::Pose([
                    a[0] + sign * b[0],
                    a[1] + sign * b[1],
                    a[2] + sign * b[2],
                    w.x,
                    w.y,
                    w.z,
                ]))
            }
            // get_forward_kin(q=actual, tcp=active): the TCP pose of q.
            "get_forward_kin" => {
                let q = optional_six(args, kw, 0, "q")?.map_or(s.q, JointVector::from);
                let tcp =
                    optional_six(args, kw, 1, "tcp")?.map_or(s.tool0_from_tcp, |p| pose_of(&p));
                Ok(Value::Pose(ur_pose(&fk::base_from_tcp(&s.model, &tcp, &q))))
            }
            // get_inverse_kin(x, qnear=actual, maxPositionError, maxOrientationError, tcp): the
            // solution within the joint limits nearest qnear; an error when there is none.
            // get_inverse_kin_has_solution: whether there is one.
            "get_inverse_kin" | "get_inverse_kin_has_solution" => {
                let x: Pose<Base, Tcp> = pose_of(&six(args, 0, "x")?);
                let near = optional_six(args, kw, 1, "qnear")?.map_or(s.q, JointVector::from);
                let tcp =
                    optional_six(args, kw, 4, "tcp")?.map_or(s.tool0_from_tcp, |p| pose_of(&p));
                let solutions = ik::ik_tcp(&s.model, &tcp, &x, &near);
                let best = ik::select_nearest(&solutions, &near, s.model.limits(), |_| true);
                if name == "get_inverse_kin_has_solution" {
                    return Ok(Value::Bool(best.is_some()));
                }
                best.map(|(q, _)| joint_list(&q))
                    .ok_or_else(|| "no solution within the joint limits".to_string())
            }
            _ => Err(UNHANDLED.into()),
        })())
        .filter(|r| !matches!(r, Err(e) if e == UNHANDLED))
    }
}

impl Host for Runner {
    fn should_stop(&self) -> bool {
        if self.stop.load(Ordering::Relaxed) || self.shared.stop.load(Ordering::Relaxed) {
            return true;
        }
        let s = lock(&self.shared.state);
        !self.secondary
            && (s.program == ProgramState::Stopped || s.safety_mode != SafetyMode::Normal)
    }

    /// A `def` program's ticks are the control loop's; a `sec` program (which cannot move)
    /// sleeps one period.
    fn wait_tick(&self) -> bool {
        if self.secondary {
            std::thread::sleep(Duration::from_secs_f64(self.period()));
            return !self.should_stop();
        }
        self.shared.clock.next_tick(&|| self.should_stop())
    }

    fn call(
        &mut self,
        name: &str,
        args: &[Value],
        kw: &HashMap<String, Value>,
    ) -> Result<Value, String> {
        match name {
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
                let to = pose_target(self, args.get(1).ok_or("`pose_to` is missing")?, "pose_to")?;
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
                    "the virtual controller's arm is kinematic: it has no torque control".into(),
                );
            }
            "set_tool_voltage" => {
                let v = number(args, kw, 0, "voltage", 0.0)?;
                if ![0.0, 12.0, 24.0].contains(&v) {
                    return Err(format!("the tool voltage is 0, 12 or 24 V, got {v}"));
                }
                lock(&self.shared.state).tool_voltage_v = v as i32;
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
            "textmsg" | "popup" => {
                let text: Vec<String> = args.iter().map(|a| a.to_string()).collect();
                let t = now_ms(&self.shared);
                broadcast(&self.shared, primary::encode_text(t, &text.join("")));
            }
            "teach_mode" | "freedrive_mode" => {
                let mut s = lock(&self.shared.state);
                s.free_drive = true;
            }
            "end_teach_mode" | "end_freedrive_mode" => lock(&self.shared.state).free_drive = false,
            "set_tcp" => {
                let pose = pose_of(&six(args, 0, "pose")?);
                lock(&self.shared.state).tool0_from_tcp = pose;
            }
            "set_standard_digital_out"
            | "set_configurable_digital_out"
            | "set_tool_digital_out"
            | "set_digital_out" => {
                let bit = output_bit(name, number(args, kw, 0, "n", -1.0)?)?;
                let on = args
                    .get(1)
                    .or_else(|| kw.get("b"))
                    .ok_or("`b` is missing")?
                    .truthy();
                let mut s = lock(&self.shared.state);
                if on {
                    s.digital_outputs |= 1 << bit;
                } else {
                    s.digital_outputs &= !(1 << bit);
                }
            }
            "set_standard_analog_out" | "set_analog_out" => {
                let n = number(args, kw, 0, "n", -1.0)?;
                let f = number(args, kw, 1, "f", 0.0)?;
                if n != 0.0 && n != 1.0 {
                    return Err(format!("analog output {n} does not exist (0 or 1)"));
                }
                if !(0.0..=1.0).contains(&f) {
                    return Err(format!(
                        "the output is a fraction 0–1 of its range, got {f}"
                    ));
                }
                lock(&self.shared.state).analog_outputs[n as usize] = f;
            }
            "read_input_float_register"
            | "read_input_integer_register"
            | "read_input_boolean_register" => {
                let i = number(args, kw, 0, "address", 0.0)? as usize;
                let s = lock(&self.shared.state);
                return match name {
                    "read_input_float_register" => s.input_double.get(i).map(|v| Value::Number(*v)),
                    "read_input_integer_register" => {
                        s.input_int.get(i).map(|v| Value::Number(f64::from(*v)))
                    }
                    _ => (i < 128).then(|| Value::Bool(s.input_bits >> i & 1 == 1)),
                }
                .ok_or_else(|| format!("register {i} does not exist"));
            }
            "write_output_float_register"
            | "write_output_integer_register"
            | "write_output_boolean_register" => {
                let i = number(args, kw, 0, "address", 0.0)? as usize;
                let v = number(args, kw, 1, "value", 0.0)?;
                let mut s = lock(&self.shared.state);
                match name {
                    "write_output_float_register" if i < 48 => s.output_double[i] = v,
                    "write_output_integer_register" if i < 48 => s.output_int[i] = v as i32,
                    "write_output_boolean_register" if i < 128 => {
                        if v != 0.0 {
                            s.output_bits |= 1 << i;
                        } else {
                            s.output_bits &= !(1 << i);
                        }
                    }
                    _ => return Err(format!("register {i} does not exist")),
                }
            }
            // Motion comes first (a `servoj` or `sync` every tick takes no detour); the state,
            // socket and settings builtins after it.
            other => {
                if self.secondary && other == "force_mode" {
                    return Err("a secondary program cannot enter force mode".into());
                }
                return self
                    .call_state(other, args, kw)
                    .or_else(|| self.call_socket(other, args, kw))
                    .or_else(|| self.call_settings(other, args, kw))
                    .unwrap_or_else(|| Err(format!("`{other}` is not available")));
            }
        }
        Ok(Value::None)
    }
}

/// A primary (30001) or secondary (30002) client: VERSION first, ROBOT_STATE at 10 Hz,
/// broadcast messages, scripts in.
pub(crate) fn serve_primary(mut stream: TcpStream, shared: Arc<Shared>) {
    let who = peer(&stream);
    let _ = stream.set_nodelay(true);
    if stream.set_nonblocking(true).is_err() {
        return;
    }
    let mut sent = lock(&shared.messages).len();
    if send(
        &mut stream,
        &primary::encode_version(now_ms(&shared), lock(&shared.state).version),
    )
    .is_err()
    {
        return;
    }
    let mut pending = String::new();
    let mut next_state = Instant::now();
    while !shared.stop.load(Ordering::Relaxed) {
        if !read_scripts(&mut stream, &mut pending, &shared, &who) {
            return;
        }
        let new: Vec<Vec<u8>> = {
            let m = lock(&shared.messages);
            let from = sent.min(m.len());
            sent = m.len();
            m[from..].to_vec()
        };
        for msg in new {
            if send(&mut stream, &msg).is_err() {
                return;
            }
        }
        if Instant::now() >= next_state {
            next_state += Duration::from_millis(100);
            if send(&mut stream, &robot_state(&shared)).is_err() {
                return;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The realtime client (30003): the 1,116-byte package every control period (dropped when
/// the client does not read), scripts in.
pub(crate) fn serve_realtime(mut stream: TcpStream, shared: Arc<Shared>) {
    let who = peer(&stream);
    let _ = stream.set_nodelay(true);
    if stream.set_nonblocking(true).is_err() {
        return;
    }
    let period = Duration::from_secs_f64(shared.config.period_secs());
    let mut pending = String::new();
    let mut next = Instant::now();
    while !shared.stop.load(Ordering::Relaxed) {
        if !read_scripts(&mut stream, &mut pending, &shared, &who) {
            return;
        }
        let bytes = {
            let s = lock(&shared.state);
            let program = f64::from(s.program.runtime_state());
            primary::encode_realtime(
                s.timestamp_secs(),
                &std::array::from_fn(|i| s.q[i]),
                &std::array::from_fn(|i| s.qd[i]),
                &s.tcp_pose(),
                f64::from(s.robot_mode.code()),
                f64::from(s.safety_mode.code()),
                program,
            )
        };
        match stream.write(&bytes) {
            Ok(n) if n < bytes.len() => {
                if send(&mut stream, &bytes[n..]).is_err() {
                    return;
                }
            }
            Ok(_) => {}
            Err(e) if retry(&e) => {}
            Err(_) => return,
        }
        next += period;
        let now = Instant::now();
        if next < now {
            next = now + period;
        }
        std::thread::sleep(next - now);
    }
}

fn client_ip(stream: &TcpStream) -> Option<IpAddr> {
    stream.peer_addr().ok().map(|a| a.ip())
}

/// Reads what arrived; submits complete scripts. False when the connection is over.
fn read_scripts(
    stream: &mut TcpStream,
    pending: &mut String,
    shared: &Arc<Shared>,
    who: &str,
) -> bool {
    let mut chunk = [0u8; 8192];
    match stream.read(&mut chunk) {
        Ok(0) => {
            // The client closed: run what it sent last, even without a final newline.
            if !pending.trim().is_empty() {
                pending.push('\n');
                for s in take_scripts(pending) {
                    submit(shared, &s, client_ip(stream));
                }
            }
            false
        }
        Ok(n) => {
            pending.push_str(&String::from_utf8_lossy(&chunk[..n]));
            if pending.len() > MAX_SCRIPT {
                log::warn!(
                    "script client {who}: closing: over {MAX_SCRIPT} bytes without a complete program"
                );
                return false;
            }
            for s in take_scripts(pending) {
                submit(shared, &s, client_ip(stream));
            }
            true
        }
        Err(e) if retry(&e) => true,
        Err(_) => false,
    }
}
