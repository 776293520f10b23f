//! How the virtual arm moves between the commands a program gives it: `servoj`'s filter and
//! the speed ramps of `speedj` and `stopj` (`movej` and `movel` are
//! [`urdraw_control::Trapezoid`]s), each tick's step checked against the hardware's
//! acceleration limit.
//!
//! # servoj
//!
//! UR documents `servoj(q, t, lookahead_time, gain)` as "servo to position (linear in
//! joint-space)": `lookahead_time` (0.03–0.2 s) "smoothens the trajectory with this lookahead
//! time", `gain` (100–2000) is the "proportional gain for following target position". It
//! publishes no model; this one follows both words, and is what a client sees over `ur://`:
//!
//! - the reference moves linearly from the last target to the new one over `t` (whole
//!   ticks, stretched by the speed slider), one point per tick, and holds at the last target
//!   in the ticks no `servoj` runs in (the stream may pause a tick: the arm goes on);
//! - *lookahead*: the reference is smoothed by its moving average over the last
//!   `lookahead_time` — a velocity step becomes a ramp over `lookahead_time`, and the arm
//!   lags the stream by about half of it (a delay, not a distortion, on a straight line);
//! - *gain*: the arm follows the smoothed reference with its velocity fed forward, closing
//!   what is left at `gain` per second: `α = 1 − exp(−gain·period)` of the error per tick
//!   (0.45 at 300 and 500 Hz).
//!
//! A step in the targets — what a client that does not plan its motion sends — becomes an
//! acceleration of `step/(lookahead·period)` (for 0.01 rad in one tick and 0.1 s:
//! 50 rad/s²), which the hardware's limit turns into a protective stop. The arm comes to
//! rest on the last target `lookahead_time` after the stream stops.
//!
//! # Jog
//!
//! A pendant's jog ([`Jog`], [`JogAxis`]) ramps its joint speeds at [`JOG_ACCEL_RAD_PER_S2`]
//! with the ramp of `speedj`. What it asks for at the arm's configuration
//! ([`Jog::joint_speeds`]) and its tick on the controller state live in the controller's
//! `jog` module, beside the state they change: this module needs no controller state.

use std::collections::VecDeque;

use urdraw_kin::JointVector;

/// `servoj`'s filter between calls.
#[derive(Clone, Debug)]
pub(crate) struct ServoFilter {
    /// The last target, rad.
    target: JointVector,
    /// The reference at each of the last `lookahead` ticks, rad.
    window: VecDeque<JointVector>,
    /// The smoothed reference at the last tick, rad.
    smoothed: JointVector,
    alpha: f64,
    /// The parameters it was tuned for.
    tuned: (f64, f64),
}

impl ServoFilter {
    /// A filter with the arm at rest at `q` (rad).
    pub(crate) fn new(q: JointVector, lookahead_secs: f64, gain: f64, period_secs: f64) -> Self {
        let mut filter = Self {
            target: q,
            window: VecDeque::new(),
            smoothed: q,
            alpha: 1.0,
            tuned: (f64::NAN, f64::NAN),
        };
        filter.tune(lookahead_secs, gain, period_secs);
        filter
    }

    /// Takes `lookahead_secs` and `gain` (each call of `servoj` may change them).
    pub(crate) fn tune(&mut self, lookahead_secs: f64, gain: f64, period_secs: f64) {
        if self.tuned == (lookahead_secs, gain) {
            return;
        }
        self.tuned = (lookahead_secs, gain);
        let ticks = ((lookahead_secs / period_secs).round() as usize).max(1);
        self.alpha = 1.0 - (-gain * period_secs).exp();
        while self.window.len() > ticks {
            self.window.pop_front();
        }
        while self.window.len() < ticks {
            let oldest = self.window.front().copied().unwrap_or(self.smoothed);
            self.window.push_front(oldest);
        }
    }

    /// The last target, rad.
    pub(crate) fn target(&self) -> &JointVector {
        &self.target
    }

    /// A new target: returns the reference's step per tick over `ticks` ticks to it.
    pub(crate) fn retarget(&mut self, target: JointVector, ticks: u64) -> JointVector {
        let step = (target - self.target) / ticks.max(1) as f64;
        self.target = target;
        step
    }

    /// Where the arm goes in the next tick from `q` with the reference at `reference` (rad).
    pub(crate) fn next(&mut self, q: &JointVector, reference: &JointVector) -> JointVector {
        self.window.pop_front();
        self.window.push_back(*reference);
        let smoothed = self.window.iter().sum::<JointVector>() / self.window.len() as f64;
        let feed = smoothed - self.smoothed;
        self.smoothed = smoothed;
        let predicted = q + feed;
        predicted + (smoothed - predicted) * self.alpha
    }

    /// The arm at `q` is at rest on the last target: nothing left to do.
    pub(crate) fn settled(&self, q: &JointVector) -> bool {
        (q - self.target).amax() < 1e-12 && self.window.iter().all(|r| *r == self.target)
    }
}

/// `speedj`/`stopj`: the speed one tick later, moving towards `goal` at no more than `accel`
/// (rad/s²) on any joint, all joints reaching it together.
pub(crate) fn ramp_speed(
    current: &JointVector,
    goal: &JointVector,
    accel: f64,
    period_secs: f64,
) -> JointVector {
    let change = goal - current;
    let largest = change.amax();
    let most = accel.max(0.0) * period_secs;
    if largest <= most {
        *goal
    } else {
        current + change * (most / largest)
    }
}

/// How fast a jog's speed changes, rad/s² on the leading joint: from the jog's top speed to
/// rest in well under 250 ms.
pub const JOG_ACCEL_RAD_PER_S2: f64 = 4.0;
/// A joint jog's speed at 100% on the speed slider, rad/s.
pub const JOG_JOINT_SPEED_RAD_PER_S: f64 = 0.3;
/// A Cartesian jog's pen speed at 100%, m/s (and rad/s about an axis).
pub const JOG_TCP_SPEED_M_PER_S: f64 = 0.05;
/// How long a jog goes on after the pendant's last heartbeat: its dead-man.
pub const JOG_DEADMAN_SECS: f64 = 0.2;

/// A pendant's jog: one joint, or the TCP along or about one of `base`'s axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jog {
    /// What moves.
    pub axis: JogAxis,
    /// +1 or −1.
    pub direction: f64,
    /// The controller tick after which it stops (the last heartbeat's plus the dead-man).
    pub until_tick: u64,
}

/// What a jog moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JogAxis {
    /// Joint `0..6`.
    Joint(usize),
    /// The TCP along `base`'s x, y or z (`0..3`).
    Linear(usize),
    /// The TCP about `base`'s x, y or z (`0..3`), about the TCP point.
    Angular(usize),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_servo_filter_follows_a_ramp_and_settles_on_a_still_target() {
        let period = 0.002;
        let mut f = ServoFilter::new(JointVector::zeros(), 0.1, 300.0, period);
        let mut q = JointVector::zeros();
        let mut reference = JointVector::zeros();
        let mut last_speed = 0.0;
        let mut worst_accel: f64 = 0.0;
        // 1 s at 1.4 rad/s² on joint 1, then still.
        for k in 1..=1000 {
            let t = k as f64 * period;
            reference[0] = if t <= 1.0 { 0.7 * t * t } else { 0.7 };
            let q_next = f.next(&q, &reference);
            let speed = (q_next[0] - q[0]) / period;
            worst_accel = worst_accel.max(((speed - last_speed) / period).abs());
            last_speed = speed;
            q = q_next;
            if (0.5..1.0).contains(&t) {
                // The moving average of 0.7·t² over the last 50 ticks (j·dt back, j < 50)
                // is 0.7·(t² − 2t·mean(j·dt) + mean((j·dt)²)) behind: about half the
                // lookahead at the reference's speed.
                let lag = reference[0] - q[0];
                let (m1, m2) = (24.5 * period, 808.5 * period * period);
                let expected = 0.7 * (2.0 * t * m1 - m2);
                assert!(
                    (lag - expected).abs() < 0.01 * expected,
                    "t {t}: lag {lag} vs {expected}"
                );
            }
        }
        let _ = f.retarget(reference, 1);
        assert!(f.settled(&q) || (q[0] - 0.7).abs() < 1e-12, "{}", q[0]);
        // Smoothed, the reference's own 1.4 rad/s² and its stop at 1 s (a velocity step of
        // 2.8 rad/s over 0.1 s: 28 rad/s²).
        assert!(worst_accel < 30.0, "{worst_accel}");
    }

    #[test]
    fn a_target_step_is_an_acceleration_the_hardware_refuses() {
        let period = 0.002;
        let mut f = ServoFilter::new(JointVector::zeros(), 0.1, 300.0, period);
        let mut target = JointVector::zeros();
        target[2] = 0.01;
        let _ = f.retarget(target, 1);
        let q = f.next(&JointVector::zeros(), &target);
        // One tick's speed from rest, over one tick: step/(lookahead·period).
        let accel = q[2] / (period * period);
        assert!((accel - 0.01 / (0.1 * period)).abs() < 1e-6, "{accel}");
        assert!(accel > 40.0);
    }
}
