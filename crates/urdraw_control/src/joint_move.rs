//! Joint-space moves: the working limits, the rest-to-rest trapezoid, and the point-to-point
//! move regulation and the approach send tick by tick. The lowest layer of motion: it knows
//! the robot model and nothing of plans.

use urdraw_kin::JointVector;

use crate::controller::StepContext;

/// The working limits the motion respects at every tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionLimits {
    /// Joint speeds, rad/s.
    pub joint_speed_rad_per_s: [f64; 6],
    /// Joint accelerations, rad/s².
    pub joint_accel_rad_per_s2: [f64; 6],
    /// Pen speed, m/s.
    pub tcp_speed_m_per_s: f64,
    /// Pen acceleration, m/s².
    pub tcp_accel_m_per_s2: f64,
}

impl Default for MotionLimits {
    /// URScript's defaults: `movej` 1.0 rad/s (1.05 in the manual) and 1.4 rad/s², `movel`
    /// 0.25 m/s and 1.2 m/s².
    fn default() -> Self {
        Self {
            joint_speed_rad_per_s: [1.0; 6],
            joint_accel_rad_per_s2: [1.4; 6],
            tcp_speed_m_per_s: 0.25,
            tcp_accel_m_per_s2: 1.2,
        }
    }
}

/// A rest-to-rest trapezoidal (or triangular) speed profile over `distance` under the speed
/// `v` and acceleration `a`, or over `duration_secs` when that is given (> 0: the top speed
/// then follows from it, as URScript's `t` overrides `v`; the acceleration grows if `a`
/// cannot fit the move in it). Point-to-point joint moves ([`joint_move`]) and the virtual
/// controller's `movej`/`movel` follow it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trapezoid {
    distance: f64,
    accel: f64,
    t_ramp: f64,
    /// How long the move takes, s.
    pub duration_secs: f64,
}

impl Trapezoid {
    /// The profile over `distance` (any unit) under the speed `v` and acceleration `a` (the
    /// same unit per s and s²), or taking `duration_secs` when that is positive.
    pub fn new(distance: f64, v: f64, a: f64, duration_secs: f64) -> Self {
        let distance = distance.abs();
        let (v, a) = (v.max(1e-9), a.max(1e-9));
        if distance == 0.0 {
            return Self {
                distance,
                accel: a,
                t_ramp: 0.0,
                duration_secs: duration_secs.max(0.0),
            };
        }
        if duration_secs > 0.0 {
            // Fixed duration T: ramps of t_r at a, cruise v = a·t_r with
            // v·(T − t_r) = distance; without a real root, the triangle at 4·d/T².
            let disc = duration_secs * duration_secs - 4.0 * distance / a;
            if disc >= 0.0 {
                let t_ramp = (duration_secs - disc.sqrt()) / 2.0;
                return Self {
                    distance,
                    accel: a,
                    t_ramp,
                    duration_secs,
                };
            }
            return Self {
                distance,
                accel: 4.0 * distance / (duration_secs * duration_secs),
                t_ramp: duration_secs / 2.0,
                duration_secs,
            };
        }
        let t_ramp = (v / a).min((distance / a).sqrt());
        let v_top = a * t_ramp;
        let duration_secs = 2.0 * t_ramp + (distance - v_top * t_ramp) / v_top;
        Self {
            distance,
            accel: a,
            t_ramp,
            duration_secs,
        }
    }

    /// The fraction of the distance covered at every control tick of `tick_secs`, time
    /// running `time_scale` as fast (a controller's speed slider): whole ticks, the last one
    /// ending the move.
    pub fn tick_fractions(&self, tick_secs: f64, time_scale: f64) -> impl Iterator<Item = f64> {
        let ticks = (self.duration_secs / time_scale / tick_secs - 1e-9)
            .ceil()
            .max(1.0) as u64;
        (1..=ticks).map(move |k| {
            if k == ticks {
                1.0
            } else {
                self.fraction_at((k as f64 * tick_secs * time_scale).min(self.duration_secs))
            }
        })
    }

    /// The fraction of the distance covered at `t` (0 to 1).
    pub fn fraction_at(&self, t: f64) -> f64 {
        if self.distance == 0.0 || self.duration_secs <= 0.0 {
            return 1.0;
        }
        let t = t.clamp(0.0, self.duration_secs);
        let v_top = self.accel * self.t_ramp;
        let covered = if t < self.t_ramp {
            0.5 * self.accel * t * t
        } else if t > self.duration_secs - self.t_ramp {
            let r = self.duration_secs - t;
            self.distance - 0.5 * self.accel * r * r
        } else {
            0.5 * self.accel * self.t_ramp * self.t_ramp + v_top * (t - self.t_ramp)
        };
        (covered / self.distance).clamp(0.0, 1.0)
    }
}

/// A rest-to-rest joint-space move from `q0` to `q1` (rad) along the straight line between
/// them, a [`Trapezoid`] under the joint speed and acceleration limits and, on the chord of
/// the pen between the two poses, the pen's; sampled at every `tick_secs`, the duration
/// stretched to a whole number of ticks (at least one). The original project's
/// point-to-point moves keep their joint-space path this way.
pub fn joint_move(
    ctx: &StepContext<'_>,
    q0: &JointVector,
    q1: &JointVector,
    limits: &MotionLimits,
    tick_secs: f64,
) -> Vec<JointVector> {
    let pen = |q: &JointVector| {
        urdraw_kin::fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q).translation()
    };
    let pen_chord_m = (pen(q1) - pen(q0)).norm();
    let dq = q1 - q0;
    // The line's parameter λ ∈ [0, 1]: its speed and acceleration bounds.
    let mut v_max = f64::INFINITY;
    let mut a_max = f64::INFINITY;
    for j in 0..6 {
        if dq[j].abs() > 0.0 {
            v_max = v_max.min(limits.joint_speed_rad_per_s[j] / dq[j].abs());
            a_max = a_max.min(limits.joint_accel_rad_per_s2[j] / dq[j].abs());
        }
    }
    if pen_chord_m > 0.0 {
        v_max = v_max.min(limits.tcp_speed_m_per_s / pen_chord_m);
        a_max = a_max.min(limits.tcp_accel_m_per_s2 / pen_chord_m);
    }
    if !(v_max.is_finite() && a_max.is_finite()) {
        return vec![*q1];
    }
    let profile = Trapezoid::new(1.0, v_max, a_max, 0.0);
    let ticks = ((profile.duration_secs / tick_secs) * (1.0 - 1e-12))
        .ceil()
        .max(1.0) as usize;
    // Stretched to whole ticks: speeds scale by f, accelerations by f².
    let f = profile.duration_secs / (ticks as f64 * tick_secs);
    (1..=ticks)
        .map(|k| {
            if k == ticks {
                *q1
            } else {
                q0 + dq * profile.fraction_at(k as f64 * tick_secs * f)
            }
        })
        .collect()
}
