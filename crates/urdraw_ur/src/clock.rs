//! The virtual controller's control loop, which owns its clock.
//!
//! A UR controller runs one real-time loop at the control rate (500 Hz e-Series, 125 Hz
//! CB3). Every cycle the URScript program runs until it next consumes time (`servoj`, a step
//! of `movej`, `sync()`, `sleep`), the arm moves, and RTDE publishes the cycle's state. This
//! module does the same with one thread:
//!
//! 1. controller time advances one period (`ControllerState::ticks`);
//! 2. the running `def` program gets its slice of the tick, and the loop waits until it has
//!    used it (at most [`PROGRAM_BUDGET`]);
//! 3. a snapshot of the state is published, and every RTDE connection sends the snapshots of
//!    the ticks its frequency selects — every one of them, in order.
//!
//! Controller time is the tick count, as on a controller, not the host's clock. The host is
//! not real-time: this 2-core VM wakes a sleeping thread more than 1 ms late about once in
//! 200 wake-ups, 3 ms late at p99.9 (a 2 ms periodic sleep, with or without `SCHED_FIFO`). A
//! loop on the host's clock would skip a program step whenever the program's thread woke
//! late. This one waits for the program, then runs the delayed ticks back to back, so a
//! program sees every tick, and a `servoj` stream whose targets arrive in time runs one step
//! per tick. A delay over [`RESYNC`] (the process was stopped, say) is not caught up: the
//! clock resumes from the present. Both are counted in [`ClockStats`].

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use crate::controller::ControllerState;
use crate::server::{Shared, lock};

/// How long the loop waits for the program to finish its slice of a tick before it goes on
/// without it (the program's next step then lands in a later tick).
pub const PROGRAM_BUDGET: Duration = Duration::from_millis(20);
/// A delay the loop does not catch up.
pub const RESYNC: Duration = Duration::from_millis(50);
/// How many published ticks are kept for RTDE connections that woke late (0.5 s at 500 Hz).
const HISTORY: usize = 250;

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

/// The loop's shared side: program hand-offs and published snapshots.
#[derive(Default)]
pub(crate) struct Clock {
    ticks: Mutex<Ticks>,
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

    /// What the loop counted so far.
    pub(crate) fn stats(&self) -> ClockStats {
        lock(&self.ticks).stats
    }

    fn begin(&self, tick: u64) {
        lock(&self.ticks).started = tick;
        self.handoff.notify_all();
    }

    /// Waits until the program (if any) has used its slice of `tick`.
    fn wait_for_program(&self, tick: u64) {
        let deadline = Instant::now() + PROGRAM_BUDGET;
        let mut t = lock(&self.ticks);
        loop {
            match t.program {
                None => return,
                Some(Place::Parked(done)) if done >= tick => return,
                _ => {}
            }
            let now = Instant::now();
            if now >= deadline {
                t.stats.program_overruns += 1;
                return;
            }
            t = self
                .handoff
                .wait_timeout(t, deadline - now)
                .map_or_else(|p| p.into_inner().0, |(g, _)| g);
        }
    }

    fn publish(&self, tick: u64, snapshot: ControllerState) {
        let mut t = lock(&self.ticks);
        t.published = tick;
        t.history.push_back((tick, Arc::new(snapshot)));
        if t.history.len() > HISTORY {
            t.history.pop_front();
        }
        drop(t);
        self.published.notify_all();
    }
}

/// The control loop: runs until the server stops.
pub(crate) fn run(shared: Arc<Shared>) {
    let period = shared.config.period_secs();
    let clock = &shared.clock;
    let mut tick = lock(&shared.state).ticks;
    // Tick `base + k` is due at `origin + k·period`.
    let (mut origin, mut base) = (Instant::now(), tick);
    while !shared.stop.load(Ordering::Relaxed) {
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
                }
            }
        }
        lock(&shared.state).ticks = tick;
        clock.begin(tick);
        clock.wait_for_program(tick);
        let snapshot = lock(&shared.state).clone();
        clock.publish(tick, snapshot);
    }
}
