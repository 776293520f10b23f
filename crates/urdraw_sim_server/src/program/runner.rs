//! What runs a received script: the primary interface's own commands, or a program — a `def`
//! program replacing the running one, a `sec` program beside it — whose threads each get a
//! [`Runner`], the host that spends their control ticks and steps the arm, each step checked
//! against the joint limits, the hardware's speed and acceleration and the safety cell (a
//! violation is a protective stop); the emergency stop; and the primary interface's message
//! log the runner and the builtins write to.

use std::collections::HashMap;
use std::net::{IpAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use urdraw_control::safety::Safety;
use urdraw_kin::JointVector;
use urdraw_ur::primary;
use urdraw_ur::script;

use crate::controller::{ProgramState, RobotMode, SafetyMode};
use crate::motion::ServoFilter;
use crate::shared::Shared;
use crate::util::lock;

/// The controller clock, ms: the timestamp of the primary interface's packages.
pub(super) fn now_ms(shared: &Shared) -> u64 {
    (lock(&shared.state).timestamp_secs() * 1e3) as u64
}

/// Appends a package to the primary interface's message log, which every primary and
/// secondary connection streams from where it joined.
pub(super) fn broadcast(shared: &Shared, bytes: Vec<u8>) {
    let mut m = lock(&shared.messages);
    m.push(bytes);
    // Keep the log bounded: late clients get the newest messages.
    if m.len() > 4096 {
        m.drain(..2048);
    }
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

/// Says on the primary interfaces and in the log why the controller made a protective stop
/// (the state already says it made one).
pub(crate) fn announce_protective_stop(shared: &Shared, reason: &str) {
    let t = now_ms(shared);
    broadcast(
        shared,
        primary::encode_text(t, &format!("protective stop: {reason}")),
    );
    log::warn!("protective stop: {reason}");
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
    let safety = lock(&shared.state).safety();
    let program = Arc::new(program);
    let arm = Arc::new(Mutex::new(ArmMotion::default()));
    let sockets = Arc::new(Mutex::new(HashMap::new()));
    let runner_shared = Arc::clone(&shared);
    let secondary = program.secondary;
    let new_host: Arc<script::NewHost> = Arc::new(move |gate| {
        Box::new(Runner {
            safety: safety.clone(),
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
        s.settings.force_speed = [0.0; 6];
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
pub(super) struct ArmMotion {
    /// The tick of the arm's last step and its speed then, rad/s: the acceleration of the
    /// next step is measured from it (from rest when the arm stood still in between).
    pub(super) last_step: Option<(u64, JointVector)>,
    /// `servoj`'s filter while a stream runs (or the arm still settles on its last target).
    /// The thread streaming it is the first.
    pub(super) servo: Option<(u64, ServoFilter)>,
    /// `speedl`'s tool speed at the last step: v (m/s) and w (rad/s) in base.
    pub(super) tool_speed: [f64; 6],
    /// The target of the newest `movej`/`movel` (its TCP in base, UR's pose form):
    /// `get_target_waypoint`.
    pub(super) waypoint: Option<[f64; 6]>,
}

/// The host of one thread of a program.
pub(super) struct Runner {
    pub(super) shared: Arc<Shared>,
    pub(super) stop: Arc<AtomicBool>,
    pub(super) safety: Safety,
    pub(super) secondary: bool,
    /// The thread's place in the program's schedule.
    pub(super) gate: script::Gate,
    pub(super) arm: Arc<Mutex<ArmMotion>>,
    /// The program's sockets by name (URScript's `socket_name`), shared by its threads.
    pub(super) sockets: Arc<Mutex<HashMap<String, ScriptSocket>>>,
    /// The address of the client that sent the program: the only one its sockets may reach.
    pub(super) client: Option<IpAddr>,
}

/// A socket a program opened to its client (`socket_open`).
pub(super) struct ScriptSocket {
    pub(super) stream: TcpStream,
    /// Bytes received and not yet read by the program.
    pub(super) received: Vec<u8>,
}

impl Runner {
    pub(super) fn period(&self) -> f64 {
        self.shared.config.period_secs()
    }

    pub(super) fn protective_stop(&self, reason: String) -> String {
        {
            let mut s = lock(&self.shared.state);
            s.safety_mode = SafetyMode::ProtectiveStop;
            s.program = ProgramState::Stopped;
            s.qd = JointVector::zeros();
        }
        announce_protective_stop(&self.shared, &reason);
        format!("protective stop: {reason}")
    }

    /// Uses up one control tick: a `def` program ends its slice of the control loop's tick
    /// and waits for the next one; a `sec` program (which cannot move) sleeps one period.
    /// False when the program must end.
    /// The other threads of the program get their slices of the tick meanwhile.
    pub(super) fn tick(&self) -> bool {
        self.gate.tick(&|| self.wait_tick()) && !self.should_stop()
    }

    pub(super) fn arm(&self) -> std::sync::MutexGuard<'_, ArmMotion> {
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
    pub(super) fn next_tick(&mut self) -> bool {
        self.tick() && self.hold_while_paused()
    }

    /// A tick the program spends without commanding motion (`sync`, `sleep`, a pause in a
    /// servo stream): the arm goes on settling on `servoj`'s last target.
    pub(super) fn idle_tick(&mut self) -> Result<bool, String> {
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
    pub(super) fn rest(&mut self) {
        let mut arm = self.arm();
        arm.servo = None;
        arm.last_step = None;
        arm.tool_speed = [0.0; 6];
    }

    /// The arm's speed in the tick before this one, rad/s (zero if it stood still).
    pub(super) fn speed_before(&self, tick: u64) -> JointVector {
        match self.arm().last_step {
            Some((t, qd)) if t + 1 == tick => qd,
            _ => JointVector::zeros(),
        }
    }

    /// This tick's step of the arm to `q` (rad), checked against the joint limits, the
    /// hardware's speed and acceleration and the safety cell: a violation is a protective
    /// stop, and the arm stays where it was.
    pub(super) fn step(&mut self, q: JointVector) -> Result<(), String> {
        let period = self.period();
        let mut s = lock(&self.shared.state);
        if self.arm().last_step.is_some_and(|(t, _)| t == s.ticks) {
            return Err("two threads moved the robot in one control tick".into());
        }
        // Force mode: the program's motion along the compliant axes becomes the admittance's.
        let q = match crate::controller::contact::comply(&mut s, &q, period) {
            Ok(q) => q,
            Err(reason) => {
                drop(s);
                self.rest();
                return Err(self.protective_stop(reason));
            }
        };
        let qd = (q - s.q) / period;
        let before = self.speed_before(s.ticks);
        let problem = s.step_violation(&q, period, Some(&before), &self.safety);
        if let Some(v) = problem {
            drop(s);
            self.rest();
            return Err(self.protective_stop(v));
        }
        s.q = q;
        s.qd = qd;
        s.stepped_at_tick = Some(s.ticks);
        self.arm().last_step = Some((s.ticks, qd));
        Ok(())
    }

    /// Whether the program must stop now: replaced, the server shutting down, or (a `def`
    /// program) stopped or out of normal safety.
    pub(super) fn should_stop(&self) -> bool {
        if self.stop.load(Ordering::Relaxed) || self.shared.stop.load(Ordering::Relaxed) {
            return true;
        }
        let s = lock(&self.shared.state);
        !self.secondary
            && (s.program == ProgramState::Stopped || s.safety_mode != SafetyMode::Normal)
    }

    /// A `def` program's ticks are the control loop's; a `sec` program (which cannot move)
    /// sleeps one period.
    pub(super) fn wait_tick(&self) -> bool {
        if self.secondary {
            std::thread::sleep(Duration::from_secs_f64(self.period()));
            return !self.should_stop();
        }
        self.shared.clock.next_tick(&|| self.should_stop())
    }
}
