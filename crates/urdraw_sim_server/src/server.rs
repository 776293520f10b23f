//! The virtual controller's network side: the dashboard (29999) and RTDE (30004) over
//! [`ControllerState`], one thread per connection, `std::net` only.
//!
//! A malformed, truncated or oversized package closes that one connection with a log line on
//! stderr; every other client keeps being served. Streaming follows the control loop
//! ([`crate::clock`]): each streaming connection sends the state of every tick its frequency
//! selects, in order. It never blocks the controller: a client that does not read loses
//! packages, as on a real controller.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::clock::{Clock, ClockStats, Sink};
use crate::controller::{ControllerState, Output, OutputVar, resolve};
use crate::shared::Shared;
pub use crate::shared::{Ports, ServerConfig};
use crate::util::{lock, peer, retry, send};
use urdraw_ur::rtde::{self, DataType, Direction, Package};

/// The largest package a client may send, bytes (2,048 bytes of names plus headers).
pub const MAX_CLIENT_PACKAGE: usize = 4096;
/// The longest dashboard line, bytes.
pub const MAX_DASHBOARD_LINE: usize = 1024;

/// A connection handler.
pub(crate) type Serve = fn(TcpStream, Arc<Shared>);

/// A running virtual controller.
pub struct SimServer {
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
    /// Where each interface listens: `("dashboard", addr)`, `("rtde", addr)`.
    pub addresses: Vec<(&'static str, SocketAddr)>,
}

impl SimServer {
    /// Binds the ports and starts serving `state`.
    pub fn start(mut state: ControllerState, config: ServerConfig) -> std::io::Result<SimServer> {
        state.period_secs = config.period_secs();
        let shared = Arc::new(Shared {
            state: Mutex::new(state),
            messages: Mutex::new(Vec::new()),
            program: Mutex::new(None),
            stop: AtomicBool::new(false),
            config: config.clone(),
            clock: Clock::default(),
            input_owners: Mutex::new(HashMap::new()),
            next_connection: AtomicU64::new(1),
            following: Mutex::new(None),
            handover: Mutex::new(()),
        });
        let p = config.ports;
        let kinds: [(&'static str, Serve, u16); 5] = [
            ("dashboard", serve_dashboard, p.dashboard),
            ("primary", crate::program::serve_primary, p.primary),
            ("secondary", crate::program::serve_primary, p.secondary),
            ("realtime", crate::program::serve_realtime, p.realtime),
            ("rtde", serve_rtde, p.rtde),
        ];
        // Every port is bound before any thread starts, so that a port in use fails the
        // start cleanly (nothing left running) and the caller can try another address.
        let mut listeners = Vec::new();
        let mut addresses = Vec::new();
        for (name, serve, port) in kinds {
            let listener = TcpListener::bind((config.host, port))?;
            listener.set_nonblocking(true)?;
            addresses.push((name, listener.local_addr()?));
            listeners.push((listener, serve));
        }
        let mut threads = Vec::new();
        {
            let shared = Arc::clone(&shared);
            let period = shared.config.period_secs();
            threads.push(std::thread::spawn(move || {
                let world = shared.config.world;
                crate::clock::run(
                    &shared.clock,
                    &shared.state,
                    &shared.stop,
                    period,
                    world.as_ref(),
                    &|reason| crate::program::announce_protective_stop(&shared, reason),
                )
            }));
        }
        for (listener, serve) in listeners {
            let shared = Arc::clone(&shared);
            threads.push(std::thread::spawn(move || {
                accept_loop(listener, shared, serve)
            }));
        }
        Ok(SimServer {
            shared,
            threads,
            addresses,
        })
    }

    /// A copy of the controller's state now.
    pub fn state(&self) -> ControllerState {
        lock(&self.shared.state).clone()
    }

    /// What the control loop counted: late ticks it caught up, resyncs, program overruns.
    pub fn clock_stats(&self) -> ClockStats {
        self.shared.clock.stats()
    }

    /// Presses the emergency-stop button: the program stops and the safety mode is
    /// ROBOT_EMERGENCY_STOP, with a text message on the primary interfaces.
    pub fn emergency_stop(&self) {
        crate::program::emergency_stop(&self.shared);
    }

    /// Releases the emergency stop; the robot is then powered off, as after a real one.
    pub fn release_emergency_stop(&self) {
        crate::program::release_emergency_stop(&self.shared);
    }

    /// The pendant's jog of `axis` in `direction` (±1): starts it, or — called again within
    /// [`crate::motion::JOG_DEADMAN_SECS`], a heartbeat — keeps it going; it ramps to rest
    /// once the heartbeats stop. Only while the arm is running, in normal safety, and no
    /// program moves it (or in free-drive).
    pub fn jog(&self, axis: crate::motion::JogAxis, direction: f64) {
        let mut s = lock(&self.shared.state);
        let until_tick = s.ticks + (crate::motion::JOG_DEADMAN_SECS / s.period_secs).ceil() as u64;
        s.jog = Some(crate::motion::Jog {
            axis,
            direction,
            until_tick,
        });
    }

    /// The pendant's jog button released: the arm ramps to rest now.
    pub fn stop_jog(&self) {
        let mut s = lock(&self.shared.state);
        if let Some(j) = &mut s.jog {
            j.until_tick = 0;
        }
    }

    /// A dashboard command, as on port 29999 (`power on`, `brake release`, `unlock
    /// protective stop`, …): its reply.
    pub fn dashboard(&self, command: &str) -> String {
        lock(&self.shared.state).dashboard(command).0
    }

    /// Changes the state (tests inject faults this way).
    pub fn with_state<R>(&self, f: impl FnOnce(&mut ControllerState) -> R) -> R {
        f(&mut lock(&self.shared.state))
    }

    /// The states the control loop published after `tick` (each tick's state once the
    /// program's step is in it, as RTDE streams them), oldest first: at most the last
    /// [`crate::controller::HISTORY`] ticks. `wait` bounds how long it waits for a newer one.
    pub fn states_after(&self, tick: u64, wait: Duration) -> Vec<(u64, Arc<ControllerState>)> {
        self.shared.clock.wait_published_after(tick, wait);
        self.shared.clock.snapshots_after(tick)
    }

    /// Hands `trajectory` (its joints in the controller's order) to the controller to
    /// follow, as the program [`crate::trajectory::PROGRAM`], and returns the handle that
    /// shows it followed. Refused, nothing moving, when the robot is not running in normal
    /// safety, another program runs, the arm moves (a jog, free drive), or the trajectory
    /// is malformed or would break a limit from where the arm stands
    /// ([`crate::trajectory::Spline::check`]). A trajectory still being followed is
    /// cancelled first and its stop waited for (a new goal preempts the old).
    pub fn follow_trajectory(
        &self,
        trajectory: &crate::trajectory::JointTrajectory,
    ) -> Result<Arc<crate::trajectory::Following>, crate::trajectory::TrajectoryError> {
        use crate::controller::{ProgramState, RobotMode, SafetyMode};
        use crate::trajectory::{Following, Progress, Sample, Spline, TrajectoryError};
        fn not_ready<T>(why: String) -> Result<T, TrajectoryError> {
            Err(TrajectoryError::NotReady(why))
        }
        let waited = |done: &dyn Fn() -> bool, limit: Duration| {
            let until = std::time::Instant::now() + limit;
            while !done() && std::time::Instant::now() < until {
                std::thread::sleep(Duration::from_millis(1));
            }
            done()
        };
        let _one_at_a_time = lock(&self.shared.handover);
        // Its form first, from where the arm is now: a malformed trajectory does not stop
        // the one before it.
        {
            let q_now = lock(&self.shared.state).q;
            match Spline::new(&q_now, trajectory) {
                Err(TrajectoryError::StartsElsewhere { .. } | TrajectoryError::StartsMoving)
                | Ok(_) => {}
                Err(e) => return Err(e),
            }
        }
        if let Some(old) = lock(&self.shared.following).clone() {
            if old.outcome().is_none() {
                old.cancel();
                if !waited(&|| old.outcome().is_some(), Duration::from_secs(2)) {
                    return not_ready("the trajectory before it did not stop within 2 s".into());
                }
            }
            // Its program ends right after it (a client may send the next goal as soon as
            // it has the last one's result).
            let stopped = || lock(&self.shared.state).program != ProgramState::Playing;
            waited(&stopped, Duration::from_millis(500));
        }
        let ready = |s: &ControllerState| -> Result<(), TrajectoryError> {
            if s.robot_mode != RobotMode::Running {
                return not_ready(format!(
                    "the robot is not running (robot mode {})",
                    s.robot_mode.name()
                ));
            }
            if s.safety_mode != SafetyMode::Normal {
                return not_ready(format!("the robot is in {}", s.safety_mode.name()));
            }
            if s.program == ProgramState::Playing {
                return not_ready("the controller is running a program".into());
            }
            if s.free_drive || s.jog.is_some() || s.qd.amax() > 0.0 {
                return not_ready("the arm is moving (a jog, or free drive)".into());
            }
            Ok(())
        };
        // Checked on a copy, the control loop going on meanwhile.
        let state = lock(&self.shared.state).clone();
        ready(&state)?;
        let spline = Spline::new(&state.q, trajectory)?;
        let rate = state.speed_slider.clamp(0.01, 1.0);
        spline.check(&state, &state.safety(), rate)?;
        {
            let s = lock(&self.shared.state);
            ready(&s)?;
            if s.q != state.q {
                return not_ready("the arm moved while its trajectory was checked".into());
            }
        }
        let start = Progress {
            desired: Sample {
                q: state.q,
                ..Sample::default()
            },
            actual_q: state.q,
            tick: state.ticks,
            ..Progress::default()
        };
        let following = Arc::new(Following::new(spline, rate, start));
        *lock(&self.shared.following) = Some(Arc::clone(&following));
        let name = crate::trajectory::PROGRAM;
        let program = format!("def {name}():\n  {}()\nend\n", crate::trajectory::BUILTIN);
        crate::program::submit(&self.shared, &program, None);
        // A program stopped before its first statement (a stop, a protective stop, another
        // program, all within the tick) never follows it: it ends here, and for good (the
        // program cannot start it after this).
        if !waited(&|| following.started(), Duration::from_secs(1)) && following.start() {
            following.finish(crate::trajectory::FollowOutcome::Aborted(
                "the program ended before it followed the trajectory".into(),
            ));
        }
        Ok(following)
    }

    /// Stops the arm and the server without waiting for its threads: the running program
    /// ends (the arm holds where it is, a jog ends), the control loop and the listeners stop,
    /// and every connection closes within its next poll (5–100 ms). What a signal does
    /// (`urdraw sim-server`), where the threads are left to the process's exit.
    pub fn stop(&self) {
        self.stop_jog();
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some((stop, thread)) = lock(&self.shared.program).take() {
            stop.store(true, Ordering::Relaxed);
            let _ = thread.join();
        }
    }

    /// Stops every thread and closes the ports.
    pub fn shutdown(self) {
        self.stop();
        for t in self.threads {
            let _ = t.join();
        }
    }
}

fn accept_loop(listener: TcpListener, shared: Arc<Shared>, serve: Serve) {
    while !shared.stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                let shared = Arc::clone(&shared);
                std::thread::spawn(move || serve(stream, shared));
            }
            Err(e) if retry(&e) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => {
                log::error!("accept failed: {e}");
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
}

fn serve_dashboard(stream: TcpStream, shared: Arc<Shared>) {
    let who = peer(&stream);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(100)));
    let Ok(mut writer) = stream.try_clone() else {
        return;
    };
    if writer
        .write_all(b"Connected: Universal Robots Dashboard Server\n")
        .is_err()
    {
        return;
    }
    let mut reader = BufReader::new(stream);
    let mut line = Vec::new();
    while !shared.stop.load(Ordering::Relaxed) {
        match reader
            .by_ref()
            .take((MAX_DASHBOARD_LINE + 1) as u64)
            .read_until(b'\n', &mut line)
        {
            Ok(0) if line.is_empty() => return,
            Ok(_) => {}
            Err(e) if retry(&e) => continue,
            Err(_) => return,
        }
        if line.last() != Some(&b'\n') {
            if line.len() > MAX_DASHBOARD_LINE {
                log::warn!("dashboard {who}: closing: a line of over {MAX_DASHBOARD_LINE} bytes");
                return;
            }
            continue; // the rest of the line is on its way
        }
        let text = String::from_utf8_lossy(&line).to_string();
        line.clear();
        let (reply, close) = lock(&shared.state).dashboard(&text);
        if writer.write_all(format!("{reply}\n").as_bytes()).is_err() || close {
            return;
        }
    }
}

struct RtdeConnection {
    id: u64,
    who: String,
    output: Option<Output>,
    /// Input recipes: names and their types, in order (recipe `k` is `inputs[k - 1]`).
    inputs: Vec<(Vec<String>, Vec<DataType>)>,
    started: bool,
    /// The newest control tick this connection has dealt with.
    sent_tick: u64,
}

impl RtdeConnection {
    fn handle(
        &mut self,
        package: Package,
        shared: &Shared,
        stream: &mut TcpStream,
    ) -> Result<(), String> {
        let reply = match package {
            Package::RequestProtocolVersion(v) => Some(Package::ProtocolVersionReply(v == 2)),
            Package::GetUrControlVersion => {
                Some(Package::UrControlVersion(lock(&shared.state).version))
            }
            Package::SetupOutputs { frequency, names } => {
                // Each name resolved once: its UR type if this controller has the variable.
                let resolved: Vec<Option<OutputVar>> = names.iter().map(|n| resolve(n)).collect();
                let types: Vec<String> = names
                    .iter()
                    .zip(&resolved)
                    .map(
                        |(n, var)| match (rtde::variable_type(n, Direction::Output), var) {
                            (Some(t), Some(_)) => t.name().to_string(),
                            _ => "NOT_FOUND".to_string(),
                        },
                    )
                    .collect();
                let max = if shared.config.cb3 { 125.0 } else { 500.0 };
                let f = if frequency.is_finite() && frequency > 0.0 {
                    frequency.min(max)
                } else {
                    max
                };
                // CB3 decimates its 125 Hz loop by whole ticks; e-Series publishes at the
                // requested rate on its 500 Hz grid.
                let per_tick = if shared.config.cb3 {
                    1.0 / (125.0 / f).floor().max(1.0)
                } else {
                    f / 500.0
                };
                let vars: Option<Vec<OutputVar>> = resolved.into_iter().collect();
                let valid = !names.is_empty() && types.iter().all(|t| t != "NOT_FOUND");
                self.output = vars.filter(|_| valid).map(|vars| Output { vars, per_tick });
                Some(Package::OutputsReply { recipe: 1, types })
            }
            Package::SetupInputs(names) => {
                let mut owners = lock(&shared.input_owners);
                let kinds: Vec<Option<DataType>> = names
                    .iter()
                    .map(|n| rtde::variable_type(n, Direction::Input))
                    .collect();
                let types: Vec<String> = names
                    .iter()
                    .zip(&kinds)
                    .map(|(n, kind)| match kind {
                        None => "NOT_FOUND".to_string(),
                        Some(_) if owners.get(n).is_some_and(|o| *o != self.id) => {
                            "IN_USE".to_string()
                        }
                        Some(t) => t.name().to_string(),
                    })
                    .collect();
                let valid =
                    !names.is_empty() && types.iter().all(|t| t != "NOT_FOUND" && t != "IN_USE");
                let recipe = if valid {
                    for n in &names {
                        owners.insert(n.clone(), self.id);
                    }
                    // Valid: every name has a type.
                    self.inputs
                        .push((names, kinds.into_iter().flatten().collect()));
                    u8::try_from(self.inputs.len()).unwrap_or(0)
                } else {
                    0
                };
                Some(Package::InputsReply { recipe, types })
            }
            Package::Start => {
                if !self.started {
                    self.sent_tick = shared.clock.published();
                }
                self.started = true;
                Some(Package::StartReply(true))
            }
            Package::Pause => {
                self.started = false;
                Some(Package::PauseReply(true))
            }
            Package::Data { recipe, payload } => {
                let (names, types) = usize::from(recipe)
                    .checked_sub(1)
                    .and_then(|i| self.inputs.get(i))
                    .ok_or_else(|| format!("data package for unknown input recipe {recipe}"))?;
                let values = rtde::decode_fields(types, &payload).map_err(|e| e.to_string())?;
                let mut state = lock(&shared.state);
                for (name, value) in names.iter().zip(&values) {
                    state.set_input(name, value);
                }
                None
            }
            Package::Text {
                message,
                source,
                level,
            } => {
                log::info!(
                    "rtde {}: message from {source} (level {level}): {message}",
                    self.who
                );
                None
            }
            other => {
                return Err(format!(
                    "a controller-side package from a client: {other:?}"
                ));
            }
        };
        if let Some(reply) = reply {
            send(stream, &reply.encode()).map_err(|e| format!("cannot reply: {e}"))?;
        }
        Ok(())
    }
}

/// A streaming connection's socket does not block; any other blocks in `read` for up to 5 ms
/// (to notice a shutdown) and in `write` for up to 2 s (a client that never reads its replies
/// cannot hold the thread forever).
fn socket_mode(
    stream: &TcpStream,
    connection: &RtdeConnection,
    streaming: &mut Option<bool>,
) -> Result<(), String> {
    let stream_now = connection.started && connection.output.is_some();
    if *streaming == Some(stream_now) {
        return Ok(());
    }
    stream
        .set_nonblocking(stream_now)
        .and_then(|()| stream.set_read_timeout((!stream_now).then(|| Duration::from_millis(5))))
        .and_then(|()| stream.set_write_timeout((!stream_now).then(|| Duration::from_secs(2))))
        .map_err(|e| format!("cannot configure the socket: {e}"))?;
    *streaming = Some(stream_now);
    Ok(())
}

fn serve_rtde(mut stream: TcpStream, shared: Arc<Shared>) {
    let who = peer(&stream);
    let id = shared.next_connection.fetch_add(1, Ordering::Relaxed);
    let _ = stream.set_nodelay(true);
    // While a connection streams, its socket is non-blocking. An output-only stream is
    // handed to the control loop, which writes each tick's package right after the tick
    // (one wake-up per tick for the whole server); this thread then only polls for control
    // packages every 5 ms, and takes the stream back before it replies on the socket. A
    // stream that also takes inputs is written here: the thread waits for each published
    // tick, at most 500 µs, to take inputs promptly. Either way every tick the frequency
    // selects is sent, in order, even after a late wake-up. A connection that does not
    // stream blocks in `read` (up to 5 ms, to notice a shutdown), so its packages are handled
    // as they arrive; socket read timeouts are rounded to the kernel's tick, so they could
    // not pace 500 Hz.
    let mut streaming = None;
    let mut connection = RtdeConnection {
        id,
        who: who.clone(),
        output: None,
        inputs: Vec::new(),
        started: false,
        sent_tick: 0,
    };
    // The stream, when this thread writes it; `lent` when the control loop does.
    let mut sink: Option<Sink> = None;
    let mut lent = false;
    let mut buffer: Vec<u8> = Vec::new();
    let mut chunk = [0u8; 4096];
    let outcome: Result<(), String> = 'serve: loop {
        if shared.stop.load(Ordering::Relaxed) {
            break Ok(());
        }
        if let Err(e) = socket_mode(&stream, &connection, &mut streaming) {
            break Err(e);
        }
        match stream.read(&mut chunk) {
            Ok(0) => break Ok(()),
            Ok(n) => buffer.extend_from_slice(&chunk[..n]),
            Err(e) if retry(&e) => {}
            Err(e) if e.kind() == ErrorKind::ConnectionReset => break Ok(()),
            Err(e) => break Err(format!("read failed: {e}")),
        }
        let mut failed = None;
        loop {
            let size = match rtde::frame_size(&buffer) {
                Ok(Some(size)) => size,
                Ok(None) => break,
                Err(e) => {
                    failed = Some(e.to_string());
                    break;
                }
            };
            if size > MAX_CLIENT_PACKAGE {
                failed = Some(format!(
                    "package of {size} bytes, over the {MAX_CLIENT_PACKAGE}-byte limit"
                ));
                break;
            }
            if buffer.len() < size {
                break;
            }
            let package = rtde::decode(&buffer[..size], true);
            buffer.drain(..size);
            if !matches!(package, Ok(Package::Data { .. })) {
                // It may be answered, and may change the stream: take the stream back and
                // finish its last package first; it restarts from the tick it reached.
                if lent {
                    sink = shared.clock.unregister(id);
                    lent = false;
                }
                if let Some(mut s) = sink.take() {
                    connection.sent_tick = s.last_tick;
                    if let Err(e) = s.flush() {
                        failed = Some(format!("write failed: {e}"));
                        break;
                    }
                }
            }
            if let Err(e) = package
                .map_err(|e| e.to_string())
                .and_then(|p| connection.handle(p, &shared, &mut stream))
            {
                failed = Some(e);
                break;
            }
        }
        if let Some(e) = failed {
            break Err(e);
        }
        // The packages may have started the stream: its socket must not block before a Sink
        // (the control loop's writer) holds it.
        if let Err(e) = socket_mode(&stream, &connection, &mut streaming) {
            break Err(e);
        }
        let Some(output) = connection.output.as_ref().filter(|_| connection.started) else {
            continue;
        };
        if lent {
            if let Some(end) = shared.clock.sink_ended(id) {
                break 'serve end;
            }
            std::thread::sleep(Duration::from_millis(5));
            continue;
        }
        let s = match sink.as_mut() {
            Some(s) => s,
            None => match stream.try_clone() {
                Ok(clone) => sink.insert(Sink::new(id, clone, output, connection.sent_tick)),
                Err(e) => break Err(format!("cannot stream: {e}")),
            },
        };
        if connection.inputs.is_empty() {
            if let Some(s) = sink.take() {
                shared.clock.register(s);
                lent = true;
            }
            continue;
        }
        for (tick, state) in shared.clock.snapshots_after(s.last_tick) {
            s.offer(tick, &state);
        }
        if let Some(end) = s.ended.take() {
            break 'serve end;
        }
        shared
            .clock
            .wait_published_after(s.last_tick, Duration::from_micros(500));
    };
    if lent {
        shared.clock.unregister(id);
    }
    lock(&shared.input_owners).retain(|_, owner| *owner != id);
    if let Err(e) = outcome {
        log::warn!("rtde {who}: closing the connection: {e}");
    }
}
