//! The surface the virtual arm's pen meets, when the server models one (`sim-server
//! --surface …`), and what a UR makes of it: each control tick, after the arm's motion, the
//! contact wrench at the TCP (RTDE `actual_TCP_force`, `get_tcp_force`), the contact
//! `tool_contact` reports, and a protective stop when the pen presses over the contact force
//! limit; and force mode, which complies along its selected axes ([`comply`]).
//!
//! The surface and the pen are `urdraw_robot::contact`'s model, the one the built-in
//! simulator uses: the pen tip is the TCP the server started with (a client's `set_tcp` moves
//! the point the wrench is reported about, not the pen).
//!
//! # Force mode
//!
//! UR documents force mode as an admittance: along the compliant axes of the force frame the
//! arm moves to apply the target wrench to its environment, at no more than the axis's speed
//! limit; `force_mode_set_damping` (0–1) is how much speed it loses per control tick without a
//! force ("0 maintains the speed"), `force_mode_set_gain_scaling` (0–2) scales its gain. UR
//! publishes no numbers; this one is a mass–damper per axis,
//!
//! `v ← (1 − damping)·v + gain_scaling·(wrench + measured)·period / mass`
//!
//! with [`FORCE_MODE_MASS_KG`] (and [`FORCE_MODE_INERTIA_KG_M2`] about an axis), where
//! `measured` is the wrench the surface applies to the tool (zeroed by `zero_ftsensor`), in
//! the force frame, the tick before. With ur_rtde's settings (damping 0.025, gain scaling
//! 0.5) it closes in on a 2 N target at 16 mm/s and settles on the default pen spring
//! (0.5 N/mm) with a damping ratio of 0.9; on a rigid pen (100 N/mm) it rings, as a real arm
//! on a hard surface does with little damping. Along the rigid axes the program's own motion
//! goes on (its part along the compliant axes is left out). The force frame's types follow
//! UR: 1, its y axis from the TCP toward the task frame's origin; 2, the task frame; 3, its x
//! axis the TCP's velocity projected into the task frame's x–y plane. The `limits` of the
//! rigid axes (the deviation they allow) are not checked.

use urdraw_control::safety::Safety;
use urdraw_kin::{JointVector, Pose, Tcp, Tool0, Vec3, fk};
use urdraw_robot::contact::Contact;

use super::{ControllerState, ForceMode, SafetyMode};

/// The contact force `tool_contact` detects, N.
pub const TOOL_CONTACT_N: f64 = 0.5;

/// Force mode's virtual mass along an axis, kg.
pub const FORCE_MODE_MASS_KG: f64 = 5.0;

/// Force mode's virtual inertia about an axis, kg·m².
pub const FORCE_MODE_INERTIA_KG_M2: f64 = 0.05;

/// How many ticks back `tool_contact` reports at most: the joint history the controller keeps
/// (`get_actual_joint_positions_history`), less one.
pub const TOOL_CONTACT_MAX_STEPS: u64 = super::HISTORY as u64 - 1;

/// A surface in the server's world, and the pen that meets it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct World {
    /// The surface, the pen's spring and the protective stop's force.
    pub contact: Contact,
    /// The pen tip in tool0 (the TCP the server started with).
    pub tool0_from_pen: Pose<Tool0, Tcp>,
}

/// What the contact was at the end of a tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactReading {
    /// The contact force along the surface normal, N (0 when not touching).
    pub force_n: f64,
    /// The wrench the surface applies to the tool about the TCP, in base: N, N·m.
    pub wrench_in_base: [f64; 6],
    /// The first tick of the contact under way, if the pen touches.
    pub since_tick: Option<u64>,
}

impl ContactReading {
    /// `tool_contact(direction)`: the steps back to just before the contact under way
    /// started, if it is at least [`TOOL_CONTACT_N`] and opposes `direction` (its first three
    /// elements, in base; all zero: any direction); 0 otherwise.
    pub fn tool_contact_steps(&self, direction: &[f64; 6], now_tick: u64) -> u64 {
        let Some(since) = self.since_tick else {
            return 0;
        };
        if self.force_n < TOOL_CONTACT_N {
            return 0;
        }
        let d = Vec3::new(direction[0], direction[1], direction[2]);
        let f = Vec3::new(
            self.wrench_in_base[0],
            self.wrench_in_base[1],
            self.wrench_in_base[2],
        );
        if d.norm() > 0.0 && f.dot(&d) >= 0.0 {
            return 0;
        }
        (now_tick.saturating_sub(since) + 1).min(TOOL_CONTACT_MAX_STEPS)
    }
}

/// A tick's contact: the reading at the arm's configuration now (kept in `s.contact`), and a
/// protective stop if the pen presses harder than the limit (and harder than the tick before:
/// an arm stopped in contact may back away). The stop's reason, if it made one.
pub fn contact_tick(s: &mut ControllerState, world: &World) -> Option<String> {
    let base_from_tool0 = fk::base_from_tool0(&s.model, &s.q);
    let tip = (base_from_tool0 * world.tool0_from_pen).translation();
    let tcp = (base_from_tool0 * s.tool0_from_tcp).translation();
    let force_n = world.contact.force_n(&urdraw_kin::Point::new(tip));
    let f = world.contact.surface.normal() * force_n;
    let torque = (tip - tcp).cross(&f);
    let before = s.contact;
    s.contact = ContactReading {
        force_n,
        wrench_in_base: [f.x, f.y, f.z, torque.x, torque.y, torque.z],
        since_tick: (force_n > 0.0).then(|| before.since_tick.unwrap_or(s.ticks)),
    };
    let limit = world.contact.max_force_n;
    if force_n > limit && force_n > before.force_n && s.safety_mode == SafetyMode::Normal {
        return Some(format!(
            "the pen's contact force reached {force_n:.1} N, over the limit {limit:.1} N"
        ));
    }
    None
}

/// The wrench the F/T sensor reads: the contact's, less what `zero_ftsensor` took off; an
/// external sensor fed over RTDE (`ft_rtde_input_enable`) reads what it was sent.
pub fn sensed_wrench(s: &ControllerState) -> [f64; 6] {
    if s.settings.external_ft.as_ref().is_some_and(|f| f.via_rtde) {
        return s.external_wrench;
    }
    std::array::from_fn(|i| s.contact.wrench_in_base[i] - s.settings.ft_offset[i])
}

/// The force frame's rotation in base for `mode` with the TCP at `tcp` moving at `tcp_v`
/// (m/s): type 1, its y axis from the TCP toward the task frame's origin (its z the task
/// frame's, made perpendicular); 2, the task frame; 3, its x axis the TCP's velocity projected
/// into the task frame's x–y plane (the task frame while the TCP is still).
fn force_frame(mode: &ForceMode, tcp: &Vec3, tcp_v: &Vec3) -> nalgebra::Matrix3<f64> {
    let task: Pose<urdraw_kin::Base, Tcp> = super::pose_of(&mode.task_frame);
    let r = *task.rotation_matrix();
    let (x, y, z) = (
        r.column(0).into_owned(),
        r.column(1).into_owned(),
        r.column(2).into_owned(),
    );
    let frame = |x: Vec3, y: Vec3, z: Vec3| nalgebra::Matrix3::from_columns(&[x, y, z]);
    match mode.frame_type {
        1 => {
            let to_origin = task.translation() - tcp;
            if to_origin.norm() < 1e-9 {
                return r;
            }
            let y1 = to_origin.normalize();
            let z1 = z - y1 * z.dot(&y1);
            if z1.norm() < 1e-9 {
                return r;
            }
            let z1 = z1.normalize();
            frame(y1.cross(&z1), y1, z1)
        }
        3 => {
            let in_plane = x * tcp_v.dot(&x) + y * tcp_v.dot(&y);
            if in_plane.norm() < 1e-6 {
                return r;
            }
            let x3 = in_plane.normalize();
            frame(x3, z.cross(&x3), z)
        }
        _ => frame(x, y, z),
    }
}

/// Force mode's step: where the arm goes from `s.q` when the program's own step takes it to
/// `q_program` (the arm's position when it does not step), its part along the compliant axes
/// replaced by the admittance's motion. Keeps the admittance's speeds in `s.settings`. The
/// same `q_program` without force mode.
pub fn comply(
    s: &mut ControllerState,
    q_program: &JointVector,
    period_secs: f64,
) -> Result<JointVector, String> {
    let Some(mode) = s.settings.force_mode.clone() else {
        return Ok(*q_program);
    };
    let (tcp_twist, jacobian) = s.tcp_twist(&s.previous_qd.clone());
    let tcp = fk::base_from_tcp(&s.model, &s.tool0_from_tcp, &s.q).translation();
    let r = force_frame(
        &mode,
        &tcp,
        &Vec3::new(tcp_twist[0], tcp_twist[1], tcp_twist[2]),
    );
    let rt = r.transpose();
    let step = jacobian * (q_program - s.q);
    let (v, w) = (
        Vec3::new(step[0], step[1], step[2]),
        Vec3::new(step[3], step[4], step[5]),
    );
    let (mut v_f, mut w_f) = (rt * v, rt * w);
    let sensed = sensed_wrench(s);
    let measured_f = rt * Vec3::new(sensed[0], sensed[1], sensed[2]);
    let measured_t = rt * Vec3::new(sensed[3], sensed[4], sensed[5]);
    let damping = s.settings.force_damping.clamp(0.0, 1.0);
    let gain = s.settings.force_gain_scaling.clamp(0.0, 2.0);
    for i in 0..6 {
        if mode.selection[i] == 0.0 {
            s.settings.force_speed[i] = 0.0;
            continue;
        }
        let (measured, mass) = if i < 3 {
            (measured_f[i], FORCE_MODE_MASS_KG)
        } else {
            (measured_t[i - 3], FORCE_MODE_INERTIA_KG_M2)
        };
        let error = mode.wrench[i] + measured;
        let limit = mode.limits[i].abs();
        let speed = (1.0 - damping) * s.settings.force_speed[i] + gain * error * period_secs / mass;
        // `force_mode` takes finite numbers only; max/min cannot panic all the same.
        let speed = speed.max(-limit).min(limit);
        s.settings.force_speed[i] = speed;
        if i < 3 {
            v_f[i] = speed * period_secs;
        } else {
            w_f[i - 3] = speed * period_secs;
        }
    }
    let (v, w) = (r * v_f, r * w_f);
    let twist = nalgebra::Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
    let Some(dq) = jacobian.lu().solve(&twist) else {
        return Err("force mode: the arm is at a singularity".into());
    };
    Ok(s.q + dq)
}

/// A tick of force mode in which the program did not move the arm: the admittance's step,
/// checked as a program's step is (`ControllerState::step_violation`; its speed is the
/// admittance's own, bounded, so the acceleration is not checked). The
/// protective stop's reason, if the step would break one (the arm then stays).
pub fn comply_idle(s: &mut ControllerState, safety: &Safety, period_secs: f64) -> Option<String> {
    let q_now = s.q;
    let q = match comply(s, &q_now, period_secs) {
        Ok(q) => q,
        Err(e) => return Some(e),
    };
    if let Some(v) = s.step_violation(&q, period_secs, None, safety) {
        return Some(format!("force mode: {v}"));
    }
    let qd = (q - s.q) / period_secs;
    s.q = q;
    s.qd = qd;
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use urdraw_kin::{DhModel, model::tool0_from_pen};
    use urdraw_robot::Board;
    use urdraw_robot::contact::{PenSpring, Surface};

    /// The T's start, pen down on the default board.
    #[allow(clippy::approx_constant)] // 1.5708 rad is the T's taught joint, not π/2
    fn state_on_board() -> (ControllerState, World) {
        let q = JointVector::from([2.7498, -1.0955, 1.668, 0.9983, 1.5708, -1.9626]);
        let mut s = ControllerState::new(DhModel::ur5(), tool0_from_pen(), q, [5, 11, 1, 0]);
        s.robot_mode = super::super::RobotMode::Running;
        let tip = fk::base_from_tcp(&s.model, &s.tool0_from_tcp, &s.q).translation();
        // A horizontal surface 3 mm under the tip.
        let board = Board::horizontal(tip.z - 0.004);
        let surface = Surface::implied(&board, 0.001);
        let world = World {
            contact: Contact::new(surface, PenSpring::default(), 20.0),
            tool0_from_pen: tool0_from_pen(),
        };
        (s, world)
    }

    /// Force mode pushing 2 N down from 3 mm above the surface: the pen meets it, the force
    /// settles at 2 N (on the 0.5 N/mm spring), and the arm moved along z only.
    #[test]
    fn force_mode_presses_to_its_target_force_along_z_only() {
        let (mut s, world) = state_on_board();
        let safety = s.safety();
        let period = 0.002;
        s.settings.force_damping = 0.025;
        s.settings.force_gain_scaling = 0.5;
        s.settings.force_mode = Some(ForceMode {
            task_frame: [0.0; 6],
            selection: [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            wrench: [0.0, 0.0, -2.0, 0.0, 0.0, 0.0],
            frame_type: 2,
            limits: [0.1, 0.1, 0.1, 1.0, 1.0, 1.0],
        });
        let p0 = fk::base_from_tcp(&s.model, &s.tool0_from_tcp, &s.q).translation();
        let mut forces = Vec::new();
        for tick in 1..=2000 {
            s.ticks = tick;
            assert_eq!(comply_idle(&mut s, &safety, period), None);
            assert_eq!(contact_tick(&mut s, &world), None);
            forces.push(s.contact.force_n);
        }
        let last_second = &forces[1500..];
        assert!(
            last_second.iter().all(|f| (f - 2.0).abs() < 0.05),
            "{:?}",
            &last_second[..5]
        );
        let p1 = fk::base_from_tcp(&s.model, &s.tool0_from_tcp, &s.q).translation();
        let moved = p1 - p0;
        assert!(moved.x.abs() < 1e-6 && moved.y.abs() < 1e-6, "{moved:?}");
        // 3 mm to the surface, then 4 mm into the spring.
        assert!((moved.z + 0.007).abs() < 1e-4, "{moved:?}");
        // The wrench reads the surface pushing the tool up.
        assert!((s.contact.wrench_in_base[2] - 2.0).abs() < 0.05);
        assert!(
            s.contact
                .tool_contact_steps(&[0.0, 0.0, -1.0, 0.0, 0.0, 0.0], s.ticks)
                > 0
        );
        assert_eq!(
            s.contact
                .tool_contact_steps(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], s.ticks),
            0
        );
    }

    /// Force frame type 1: y from the TCP toward the task frame's origin, z the task frame's
    /// made perpendicular; type 3 while still: the task frame.
    #[test]
    fn force_frame_type_1_points_y_from_the_tcp_to_the_origin() {
        let mode = |frame_type| ForceMode {
            task_frame: [1.0, 2.0, 0.0, 0.0, 0.0, 0.0],
            selection: [0.0; 6],
            wrench: [0.0; 6],
            frame_type,
            limits: [0.0; 6],
        };
        let tcp = Vec3::new(1.0, 0.0, 0.5);
        let r = force_frame(&mode(1), &tcp, &Vec3::zeros());
        let y = r.column(1).into_owned();
        let z = r.column(2).into_owned();
        assert!(
            (y - Vec3::new(0.0, 2.0, -0.5).normalize()).norm() < 1e-12,
            "{y}"
        );
        assert!(y.dot(&z).abs() < 1e-12 && z.z > 0.9, "{z}");
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        let still = force_frame(&mode(3), &tcp, &Vec3::zeros());
        assert!((still - nalgebra::Matrix3::identity()).norm() < 1e-12);
        let moving = force_frame(&mode(3), &tcp, &Vec3::new(0.0, 0.1, 0.3));
        assert!((moving.column(0).into_owned() - Vec3::y()).norm() < 1e-12);
    }

    /// Over the force limit the tick says so; backing away from an over-force does not.
    #[test]
    fn pressing_over_the_limit_is_a_protective_stop_and_backing_off_is_not() {
        let (mut s, mut world) = state_on_board();
        world.contact.pen = PenSpring::Rigid;
        let n = world.contact.surface.normal();
        let mut z = 0.0;
        let mut stop = None;
        let start = s.q;
        for tick in 1..1000 {
            s.ticks = tick;
            z -= 1e-5;
            let goal = fk::base_from_tcp(&s.model, &s.tool0_from_tcp, &start);
            let goal = Pose::from_parts(goal.translation() + n * z, *goal.rotation());
            let sols = urdraw_kin::ik::ik_tcp(&s.model, &s.tool0_from_tcp, &goal, &s.q);
            let (q, _) = urdraw_kin::ik::select_nearest(&sols, &s.q, s.model.limits(), |_| true)
                .expect("reachable");
            s.q = q;
            if let Some(reason) = contact_tick(&mut s, &world) {
                stop = Some((reason, s.contact.force_n));
                break;
            }
        }
        let (reason, force) = stop.expect("a stop");
        assert!(force > 20.0 && force < 21.0, "{force}");
        assert!(reason.contains("over the limit 20.0 N"), "{reason}");
        // One tick back up: the force falls, no stop.
        s.q = start;
        assert_eq!(contact_tick(&mut s, &world), None);
    }
}
