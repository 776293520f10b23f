//! The virtual controller's control loop, which owns its clock.
//!
//! A UR controller runs one real-time loop at the control rate (500 Hz e-Series, 125 Hz
//! CB3). Every cycle the URScript program runs until it next consumes time (`servoj`, a step
//! of `movej`, `sync()`, `sleep`), the arm moves, and RTDE publishes the cycle's state. This
//! module does the same with one thread:
//!
//! 1. controller time advances one period (`ControllerState::ticks`);
//! 2. the running `def` program gets its slice of the tick, and the loop waits until it has
//!    used it (at most [`PROGRAM_BUDGET`], which only a program that never consumes time
//!    reaches);
//! 3. a snapshot of the state is published, and every RTDE stream gets the packages of the
//!    ticks its frequency selects — every one of them, in order. The loop writes output-only
//!    streams itself, right after the tick (its `Sink`); a connection that also takes inputs
//!    writes its own from the published snapshots.
//!
//! Controller time is the tick count, as on a controller, not the host's clock. The host is
//! not real-time: this 2-core VM wakes a sleeping thread more than 1 ms late about once in
//! 200 wake-ups, 3 ms late at p99.9 (a 2 ms periodic sleep, with or without `SCHED_FIFO`). A
//! loop on the host's clock would skip a program step whenever the program's thread woke
//! late. This one waits for the program, so a program sees every tick, and a `servoj` stream
//! whose targets arrive in time runs one step per tick. While a program runs, a late tick is
//! not caught up: the clock resumes from the present (also after a program's slice that ended
//! more than a quarter period late), so each tick keeps its period of the host's time for the
//! program's clients to answer in (URCL's driver extrapolates a target
//! it has not received by the next tick, and ticks run back to back after a stall made it
//! extrapolate a dozen times, then step back: a protective stop at 66.7 rad/s² under load).
//! Without a program, delayed ticks run back to back (RTDE's rate keeps the host's time); a
//! delay over [`RESYNC`] (the process was stopped, say) is not caught up. Both are counted
//! in [`ClockStats`].

use std::collections::VecDeque;
use std::io::{ErrorKind, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use crate::controller::contact::{self, World};
use crate::controller::{ControllerState, HISTORY, Output, ProgramState, RobotMode, SafetyMode};
use crate::util::{lock, retry, send};
use urdraw_ur::rtde::Package;

/// How long the loop waits for the program to finish its slice of a tick before it goes on
/// without it (the program's next step then lands in a later tick).
///
/// A slice is computation only (the interpreter never blocks on I/O) and takes
/// microseconds, so a slice that takes longer was descheduled by the host, and the loop
/// waits for it: controller time stands still meanwhile, as it does for the late ticks. A
/// tick run without the program would hold its arm still for that tick, and the hardware
/// model would read the arm's next step as a jump of speed — on a loaded CI machine, a
/// 20 ms budget once turned such a stall into a protective stop at 54.8 rad/s². Only a
/// program that computes in a loop without ever consuming time outlasts the budget: the
/// controller then runs one tick a second until it is stopped (the interpreter asks
/// between statements).
pub const PROGRAM_BUDGET: Duration = Duration::from_secs(1);
/// A delay the loop does not catch up.
pub const RESYNC: Duration = Duration::from_millis(50);

/// What the loop counted since the server started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClockStats {
    /// Ticks started more than one period after they were due (then caught up).
    pub late_ticks: u64,
    /// Delays over [`RESYNC`], after which the clock resumed from the present.
    pub resyncs: u64,
    /// Ticks the program did not finish within [`PROGRAM_BUDGET`].
    pub program_overruns: u64,
}

/// Where the running `def` program is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Place {
    /// Executing its slice.
    Running,
    /// Done with everything up to this tick; waiting for the next one.
    Parked(u64),
}

#[derive(Default)]
struct Ticks {
    /// The tick whose slice is under way (or done).
    started: u64,
    /// The newest published tick.
    published: u64,
    /// The `def` program that moves with the loop, if one is running.
    program: Option<Place>,
    /// The newest published snapshots, oldest first.
    history: VecDeque<(u64, Arc<ControllerState>)>,
    stats: ClockStats,
}

/// An RTDE output stream: the packages of the ticks its recipe selects, written without
/// blocking to a connection's socket. A client that does not read loses packages; a package
/// written in part is finished before the next one.
pub(crate) struct Sink {
    id: u64,
    stream: TcpStream,
    output: Output,
    /// The newest tick offered.
    pub(crate) last_tick: u64,
    pending: Vec<u8>,
    /// How the stream ended: the client closed it (`Ok`), or writing failed.
    pub(crate) ended: Option<Result<(), String>>,
}

impl Sink {
    /// A stream of `output` on (a clone of) a connection's non-blocking socket, from the tick
    /// after `last_tick`.
    pub(crate) fn new(id: u64, stream: TcpStream, output: &Output, last_tick: u64) -> Sink {
        Sink {
            id,
            stream,
            output: output.clone(),
            last_tick,
            pending: Vec::new(),
            ended: None,
        }
    }

    /// Writes the package of `tick` if the recipe selects it (once per tick, in order).
    pub(crate) fn offer(&mut self, tick: u64, state: &ControllerState) {
        if tick <= self.last_tick || self.ended.is_some() {
            return;
        }
        self.last_tick = tick;
        if !self.output.selects(tick) {
            return;
        }
        if !self.pending.is_empty() {
            let mut pending = std::mem::take(&mut self.pending);
            let n = self.write_some(&pending);
            pending.drain(..n);
            self.pending = pending;
            if !self.pending.is_empty() || self.ended.is_some() {
                return; // still full: this package is lost
            }
        }
        let mut payload = Vec::with_capacity(1200);
        for v in &state.values(&self.output.vars) {
            v.encode(&mut payload);
        }
        let bytes = Package::Data { recipe: 1, payload }.encode();
        // Nothing written: the package is lost whole, and the framing stays intact; part of
        // it: the rest goes first next time.
        let n = self.write_some(&bytes);
        if n > 0 {
            self.pending = bytes[n..].to_vec();
        }
    }

    /// Writes what the socket takes of `bytes` without blocking; how many bytes went out.
    fn write_some(&mut self, bytes: &[u8]) -> usize {
        match self.stream.write(bytes) {
            Ok(n) => n,
            Err(e) if retry(&e) => 0,
            Err(e) if matches!(e.kind(), ErrorKind::BrokenPipe | ErrorKind::ConnectionReset) => {
                self.ended = Some(Ok(()));
                0
            }
            Err(e) => {
                self.ended = Some(Err(format!("write failed: {e}")));
                0
            }
        }
    }

    /// Finishes a package written in part (before a reply goes out on the same socket).
    pub(crate) fn flush(&mut self) -> std::io::Result<()> {
        let pending = std::mem::take(&mut self.pending);
        send(&mut self.stream, &pending)
    }
}

/// The loop's shared side: program hand-offs, published snapshots, output streams.
#[derive(Default)]
pub(crate) struct Clock {
    ticks: Mutex<Ticks>,
    /// Output-only RTDE streams, written by the loop right after each tick.
    sinks: Mutex<Vec<Sink>>,
    /// A tick began (for the program), or the program parked or left (for the loop).
    handoff: Condvar,
    /// A tick was published (for the RTDE connections).
    published: Condvar,
}

/// A `def` program's place in the loop; dropping it takes the program out.
pub(crate) struct ProgramSlot<'a> {
    clock: &'a Clock,
}

impl Drop for ProgramSlot<'_> {
    fn drop(&mut self) {
        lock(&self.clock.ticks).program = None;
        self.clock.handoff.notify_all();
    }
}

impl Clock {
    /// Enters a `def` program: from the next tick on, the loop waits for it every tick.
    pub(crate) fn enter_program(&self) -> ProgramSlot<'_> {
        lock(&self.ticks).program = Some(Place::Running);
        ProgramSlot { clock: self }
    }

    /// For the program: ends its slice and waits for the next tick. False when `stop` says
    /// so (asked when no tick came for 5 ms; the interpreter asks between statements).
    pub(crate) fn next_tick(&self, stop: &dyn Fn() -> bool) -> bool {
        let mut t = lock(&self.ticks);
        // What the program did since it last woke belongs to the tick under way.
        let done = t.started;
        t.program = Some(Place::Parked(done));
        self.handoff.notify_all();
        while t.started <= done {
            let (guard, waited) = self
                .handoff
                .wait_timeout(t, Duration::from_millis(5))
                .unwrap_or_else(|p| p.into_inner());
            t = guard;
            if waited.timed_out() && t.started <= done {
                // No tick for 5 ms: the loop has stopped, or the program must.
                drop(t);
                if stop() {
                    return false;
                }
                t = lock(&self.ticks);
            }
        }
        t.program = Some(Place::Running);
        true
    }

    /// The newest published tick.
    pub(crate) fn published(&self) -> u64 {
        lock(&self.ticks).published
    }

    /// The published snapshots after `tick`, oldest first (at most the last 0.5 s).
    pub(crate) fn snapshots_after(&self, tick: u64) -> Vec<(u64, Arc<ControllerState>)> {
        let t = lock(&self.ticks);
        let newer = t
            .history
            .iter()
            .rev()
            .take_while(|(n, _)| *n > tick)
            .count();
        t.history
            .iter()
            .skip(t.history.len() - newer)
            .map(|(n, s)| (*n, Arc::clone(s)))
            .collect()
    }

    /// Waits until a tick after `tick` is published, at most `timeout`.
    pub(crate) fn wait_published_after(&self, tick: u64, timeout: Duration) {
        let t = lock(&self.ticks);
        if t.published > tick {
            return;
        }
        let _ = self.published.wait_timeout(t, timeout);
    }

    /// Hands an output stream to the loop, after catching it up with the published ticks.
    pub(crate) fn register(&self, mut sink: Sink) {
        let mut sinks = lock(&self.sinks);
        for (tick, state) in self.snapshots_after(sink.last_tick) {
            sink.offer(tick, &state);
        }
        sinks.push(sink);
    }

    /// Takes stream `id` back from the loop.
    pub(crate) fn unregister(&self, id: u64) -> Option<Sink> {
        let mut sinks = lock(&self.sinks);
        let at = sinks.iter().position(|s| s.id == id)?;
        Some(sinks.swap_remove(at))
    }

    /// How stream `id` ended, if it has.
    pub(crate) fn sink_ended(&self, id: u64) -> Option<Result<(), String>> {
        lock(&self.sinks)
            .iter()
            .find(|s| s.id == id)
            .and_then(|s| s.ended.clone())
    }

    /// What the loop counted so far.
    pub(crate) fn stats(&self) -> ClockStats {
        lock(&self.ticks).stats
    }

    fn begin(&self, tick: u64) {
        lock(&self.ticks).started = tick;
        self.handoff.notify_all();
    }

    /// Waits until the program (if any) has used its slice of `tick`; whether there is one.
    fn wait_for_program(&self, tick: u64) -> bool {
        let deadline = Instant::now() + PROGRAM_BUDGET;
        let mut t = lock(&self.ticks);
        loop {
            match t.program {
                None => return false,
                Some(Place::Parked(done)) if done >= tick => return true,
                _ => {}
            }
            let now = Instant::now();
            if now >= deadline {
                t.stats.program_overruns += 1;
                return true;
            }
            t = self
                .handoff
                .wait_timeout(t, deadline - now)
                .map_or_else(|p| p.into_inner().0, |(g, _)| g);
        }
    }

    fn publish(&self, tick: u64, snapshot: ControllerState) {
        let snapshot = Arc::new(snapshot);
        let mut t = lock(&self.ticks);
        t.published = tick;
        t.history.push_back((tick, Arc::clone(&snapshot)));
        if t.history.len() > HISTORY {
            t.history.pop_front();
        }
        drop(t);
        for sink in lock(&self.sinks).iter_mut() {
            sink.offer(tick, &snapshot);
        }
        self.published.notify_all();
    }
}

/// The control loop, every `period` s of `state`'s controller time: runs until `stop`. With a
/// `world`, each tick ends with the pen's contact on its surface (and force mode complies in
/// the ticks the program does not move the arm); a protective stop the tick makes is set in
/// the state, and its reason handed to `stopped` once the state is unlocked.
pub(crate) fn run(
    clock: &Clock,
    state: &Mutex<ControllerState>,
    stop: &AtomicBool,
    period: f64,
    world: Option<&World>,
    stopped: &dyn Fn(&str),
) {
    let (mut tick, safety) = {
        let s = lock(state);
        (s.ticks, s.safety())
    };
    // Tick `base + k` is due at `origin + k·period`.
    let (mut origin, mut base) = (Instant::now(), tick);
    let mut program_ran = false;
    while !stop.load(Ordering::Relaxed) {
        tick += 1;
        let due = origin + Duration::from_secs_f64(period * (tick - base) as f64);
        let now = Instant::now();
        match due.checked_duration_since(now) {
            Some(wait) => std::thread::sleep(wait),
            None => {
                let behind = now - due;
                let mut t = lock(&clock.ticks);
                if behind > RESYNC {
                    t.stats.resyncs += 1;
                    (origin, base) = (now, tick);
                } else if behind.as_secs_f64() > period {
                    t.stats.late_ticks += 1;
                    if program_ran {
                        // Not caught up while a program runs: its clients answer each tick
                        // in the host's time, and ticks run back to back would leave them
                        // no time to (URCL's driver then extrapolates its targets).
                        (origin, base) = (now, tick);
                    }
                }
            }
        }
        {
            // The arm is still unless the program moves it in this tick's slice.
            let mut s = lock(state);
            s.ticks = tick;
            s.previous_qd = s.qd;
            s.qd = urdraw_kin::JointVector::zeros();
            s.check_watchdogs();
        }
        clock.begin(tick);
        let program_runs = clock.wait_for_program(tick);
        program_ran = program_runs;
        if program_runs {
            // A program's slice that ended more than a quarter period after its tick was due
            // (the host woke the loop or the program late, by less than a period): the next
            // tick is due a period after it, not caught up, so the program's ticks stay at
            // least three quarters of a period apart in the host's time.
            let finished = Instant::now();
            if finished.saturating_duration_since(due).as_secs_f64() > period / 4.0 {
                (origin, base) = (finished, tick);
            }
        }
        let (snapshot, stop_reason) = {
            let mut s = lock(state);
            let mut reason = None;
            // Force mode complies whether or not the program moves the arm this tick.
            if program_runs
                && s.program == ProgramState::Playing
                && s.settings.force_mode.is_some()
                && s.stepped_at_tick != Some(tick)
                && s.safety_mode == SafetyMode::Normal
                && s.robot_mode == RobotMode::Running
            {
                reason = contact::comply_idle(&mut s, &safety, period);
            }
            // A pendant's jog moves the arm when no program does (or by hand in free-drive).
            if !program_runs || s.free_drive {
                crate::controller::jog::jog_tick(&mut s, period);
            }
            if let Some(world) = world {
                reason = reason.or(contact::contact_tick(&mut s, world));
            }
            if reason.is_some() {
                s.safety_mode = SafetyMode::ProtectiveStop;
                s.program = ProgramState::Stopped;
                s.settings.force_mode = None;
                s.settings.force_speed = [0.0; 6];
                s.qd = urdraw_kin::JointVector::zeros();
            }
            (s.clone(), reason)
        };
        if let Some(reason) = stop_reason {
            stopped(&reason);
        }
        clock.publish(tick, snapshot);
    }
}

#[cfg(test)]
mod tests {
    use std::io::Read;
    use std::net::{TcpListener, TcpStream};

    use urdraw_kin::model::tool0_from_pen;
    use urdraw_kin::{DhModel, JointVector};

    use super::Sink;
    use crate::controller::Output;
    use crate::controller::{ControllerState, resolve};
    use urdraw_ur::rtde::{self, DataType, Package, Value};

    /// A client that reads in bursts and stops reading for long stretches: the sink drops
    /// packages and finishes partial writes, and the client still decodes every package,
    /// with time moving forward only.
    #[test]
    fn a_sink_drops_whole_packages_and_keeps_the_framing() -> Result<(), Box<dyn std::error::Error>>
    {
        let listener = TcpListener::bind("127.0.0.1:0")?;
        let mut client = TcpStream::connect(listener.local_addr()?)?;
        let (server, _) = listener.accept()?;
        server.set_nonblocking(true)?;
        client.set_nonblocking(true)?;
        let names = [
            "timestamp",
            "actual_q",
            "actual_qd",
            "target_q",
            "actual_TCP_pose",
        ];
        let output = Output {
            vars: names
                .iter()
                .map(|n| resolve(n).ok_or("unknown variable"))
                .collect::<Result<_, _>>()?,
            per_tick: 1.0,
        };
        let types = [
            DataType::Double,
            DataType::Vector6d,
            DataType::Vector6d,
            DataType::Vector6d,
            DataType::Vector6d,
        ];
        let mut sink = Sink::new(1, server, &output, 0);
        let mut state = ControllerState::new(
            DhModel::ur5(),
            tool0_from_pen(),
            JointVector::zeros(),
            [5, 11, 1, 0],
        );
        let mut received = Vec::new();
        let mut chunk = vec![0u8; 1 << 16];
        let mut tick = 0;
        for round in 0..40 {
            for _ in 0..5000 {
                tick += 1;
                state.ticks = tick;
                sink.offer(tick, &state);
            }
            // Read a little in odd rounds, nothing in even ones.
            let mut budget: usize = if round % 2 == 1 { 300_000 } else { 0 };
            while budget > 0 {
                match client.read(&mut chunk) {
                    Ok(n) if n > 0 => {
                        received.extend_from_slice(&chunk[..n]);
                        budget = budget.saturating_sub(n);
                    }
                    _ => break,
                }
            }
        }
        assert!(sink.ended.is_none(), "{:?}", sink.ended);
        sink.flush()?;
        drop(sink);
        client.set_nonblocking(false)?;
        client.read_to_end(&mut received)?;
        let (mut at, mut previous, mut packages) = (0, 0.0, 0);
        while at < received.len() {
            let size = rtde::frame_size(&received[at..])?.ok_or("a truncated package")?;
            let Package::Data { payload, .. } = rtde::decode(&received[at..at + size], false)?
            else {
                panic!("not a data package at byte {at}")
            };
            let Value::Double(t) = rtde::decode_fields(&types, &payload)?[0] else {
                panic!("timestamp")
            };
            assert!(t > previous, "{t} after {previous}");
            previous = t;
            at += size;
            packages += 1;
        }
        assert!(
            packages > 1000 && packages < tick,
            "{packages} of {tick} packages arrived: the test should make the sink drop some"
        );
        Ok(())
    }

    /// A program whose thread the host stalls for 30 ms in every fifth slice (as a loaded
    /// machine does): the loop waits for it, so it sees every tick, one after another —
    /// no tick runs without it, in which its arm would stand still.
    #[test]
    fn the_loop_waits_for_a_program_the_host_stalls() {
        use std::sync::atomic::{AtomicBool, Ordering};
        use std::sync::{Arc, Mutex};
        use std::time::Duration;

        let clock = Arc::new(super::Clock::default());
        let state = Arc::new(Mutex::new(ControllerState::new(
            DhModel::ur5(),
            tool0_from_pen(),
            JointVector::zeros(),
            [5, 11, 1, 0],
        )));
        let stop = Arc::new(AtomicBool::new(false));
        let seen = std::thread::scope(|scope| {
            scope.spawn(|| super::run(&clock, &state, &stop, 0.002, None, &|_| {}));
            let seen = {
                let _slot = clock.enter_program();
                let mut seen = Vec::new();
                for k in 0..25 {
                    assert!(clock.next_tick(&|| false), "the loop stopped");
                    seen.push((super::lock(&state).ticks, std::time::Instant::now()));
                    if k % 5 == 4 {
                        std::thread::sleep(Duration::from_millis(30));
                    }
                }
                seen
            };
            stop.store(true, Ordering::Relaxed);
            seen
        });
        let gaps: Vec<u64> = seen.windows(2).map(|w| w[1].0 - w[0].0).collect();
        assert!(gaps.iter().all(|&g| g == 1), "ticks seen: {seen:?}");
        assert_eq!(clock.stats().program_overruns, 0);
        // After a stall the program's ticks are not run back to back to catch up: each keeps
        // (about) its period of the host's time, so a client that answers every tick can
        // (URCL's driver extrapolated every caught-up tick it could not answer, and the
        // target then stepped back by what it had extrapolated: a protective stop).
        let least = seen
            .windows(2)
            .map(|w| w[1].1 - w[0].1)
            .min()
            .unwrap_or_default();
        assert!(
            least >= Duration::from_micros(1_500),
            "ticks {least:?} apart"
        );
    }
}
