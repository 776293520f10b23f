//! The pendant's jog on the controller state: the joint speeds a [`Jog`] asks for at the
//! arm's configuration, and its tick in the control loop ([`jog_tick`]). The jog's types and
//! numbers, and the ramp it follows, are [`crate::motion`]'s.

use urdraw_kin::JointVector;

use super::{ControllerState, RobotMode, SafetyMode};
use crate::motion::{
    JOG_ACCEL_RAD_PER_S2, JOG_JOINT_SPEED_RAD_PER_S, JOG_TCP_SPEED_M_PER_S, Jog, JogAxis,
    ramp_speed,
};

impl Jog {
    /// The joint speeds it asks for at `q` (rad/s), before the ramp: a joint at its speed,
    /// or the TCP's twist through the inverse spatial Jacobian (damped near singularities),
    /// scaled so that no joint goes over its hardware speed.
    pub fn joint_speeds(&self, s: &ControllerState) -> JointVector {
        let scale = s.speed_slider.clamp(0.0, 1.0) * self.direction.signum();
        let qd = match self.axis {
            JogAxis::Joint(i) => {
                let mut qd = JointVector::zeros();
                if i < 6 {
                    qd[i] = JOG_JOINT_SPEED_RAD_PER_S * scale;
                }
                qd
            }
            JogAxis::Linear(k) | JogAxis::Angular(k) => {
                let p =
                    urdraw_kin::fk::base_from_tcp(&s.model, &s.tool0_from_tcp, &s.q).translation();
                let mut v = urdraw_kin::Vec3::zeros();
                let mut w = urdraw_kin::Vec3::zeros();
                match self.axis {
                    JogAxis::Linear(_) if k < 3 => v[k] = JOG_TCP_SPEED_M_PER_S * scale,
                    JogAxis::Angular(_) if k < 3 => w[k] = JOG_TCP_SPEED_M_PER_S * 4.0 * scale,
                    _ => {}
                }
                // The spatial twist of a body whose point p moves at v while turning at w.
                let twist = nalgebra::Vector6::new(
                    v.x - (w.cross(&p)).x,
                    v.y - (w.cross(&p)).y,
                    v.z - (w.cross(&p)).z,
                    w.x,
                    w.y,
                    w.z,
                );
                let j = urdraw_kin::jacobian::spatial_jacobian(&s.model, &s.q).0;
                let damping = 1e-4;
                let jt = j.transpose();
                let a = j * jt + nalgebra::Matrix6::identity() * damping;
                match a.lu().solve(&twist) {
                    Some(x) => jt * x,
                    None => JointVector::zeros(),
                }
            }
        };
        let limits = s.model.limits();
        let over = (0..6)
            .map(|i| qd[i].abs() / limits.speed_max_rad_per_s[i])
            .fold(1.0, f64::max);
        qd / over
    }
}

/// One tick of a jog on `s` (when no program moves the arm, or in free-drive): the speed
/// ramps toward the jog's while its dead-man holds, then to rest; a step that would leave
/// the joint limits stops it. True while the arm moves.
pub fn jog_tick(s: &mut ControllerState, period_secs: f64) -> bool {
    if s.jog.is_none() && s.jog_qd.amax() == 0.0 {
        return false;
    }
    let able = s.robot_mode == RobotMode::Running && s.safety_mode == SafetyMode::Normal;
    let goal = match s.jog {
        Some(j) if able && s.ticks <= j.until_tick => j.joint_speeds(s),
        _ => JointVector::zeros(),
    };
    if !able {
        s.jog = None;
        s.jog_qd = JointVector::zeros();
        return false;
    }
    let qd = ramp_speed(&s.jog_qd, &goal, JOG_ACCEL_RAD_PER_S2, period_secs);
    if qd.amax() == 0.0 {
        s.jog_qd = qd;
        if s.jog.is_some_and(|j| s.ticks > j.until_tick) {
            s.jog = None;
        }
        return false;
    }
    let q = s.q + qd * period_secs;
    if s.model.limits().first_violation(&q).is_some() {
        s.jog = None;
        s.jog_qd = JointVector::zeros();
        return false;
    }
    s.q = q;
    s.qd = qd;
    s.jog_qd = qd;
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Cartesian jog moves the pen along base's axis only, at the jog's speed once ramped
    /// up; a joint jog turns one joint; either ramps to rest after the dead-man, within
    /// 250 ms; nothing moves while the arm is not running.
    #[test]
    #[allow(clippy::approx_constant)] // 1.5708 rad is the T's taught joint, not π/2
    fn a_jog_moves_along_its_axis_and_stops_after_its_dead_man() {
        use urdraw_kin::{DhModel, fk, model::tool0_from_pen};

        let period = 0.002;
        let start = JointVector::from([2.7498, -1.0955, 1.668, 0.9983, 1.5708, -1.9626]);
        let mut s = ControllerState::new(DhModel::ur5(), tool0_from_pen(), start, [5, 11, 1, 0]);
        let pen = |s: &ControllerState| {
            fk::base_from_tcp(&s.model, &s.tool0_from_tcp, &s.q).translation()
        };
        s.jog = Some(Jog {
            axis: JogAxis::Linear(0),
            direction: 1.0,
            until_tick: u64::MAX,
        });
        assert!(!jog_tick(&mut s, period), "powered off: no motion");
        s.robot_mode = RobotMode::Running;
        s.jog = Some(Jog {
            axis: JogAxis::Linear(0),
            direction: 1.0,
            until_tick: 500,
        });
        let p0 = pen(&s);
        for tick in 0..500 {
            s.ticks = tick;
            jog_tick(&mut s, period);
        }
        let moved = pen(&s) - p0;
        // 1 s at 50 mm/s, less the ramp (its length differs by joint speed scale).
        assert!((0.04..0.0505).contains(&moved.x), "{moved:?}");
        assert!(moved.y.abs() < 2e-4 && moved.z.abs() < 2e-4, "{moved:?}");
        // The dead-man: no heartbeat after tick 500, at rest within 250 ms.
        let mut still_at = None;
        for tick in 500..1000 {
            s.ticks = tick;
            if !jog_tick(&mut s, period) && still_at.is_none() {
                still_at = Some(tick);
            }
        }
        // Never at rest in the 1 s watched: 1000 ms, which the assertion refuses.
        let stopped_ms = (still_at.unwrap_or(1000) - 500) as f64 * period * 1e3;
        assert!(stopped_ms < 250.0, "{stopped_ms} ms");
        assert_eq!(s.jog, None);
        // A joint jog: joint 3 only.
        let q0 = s.q;
        s.jog = Some(Jog {
            axis: JogAxis::Joint(2),
            direction: -1.0,
            until_tick: 1250,
        });
        for tick in 1000..1250 {
            s.ticks = tick;
            jog_tick(&mut s, period);
        }
        let dq = s.q - q0;
        assert!(dq[2] < -0.05, "{dq:?}");
        assert!((0..6).filter(|&i| i != 2).all(|i| dq[i] == 0.0), "{dq:?}");
    }
}
