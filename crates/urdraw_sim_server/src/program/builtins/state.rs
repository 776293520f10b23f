//! The state and kinematics builtins: the arm's joints, speeds and poses, the outputs and
//! inputs read back, history, `is_steady`, `is_within_safety_limits`, pose arithmetic, forward
//! and inverse kinematics. They change nothing.

use std::collections::HashMap;

use nalgebra::{Rotation3, Vector3};
use urdraw_kin::{Base, JointVector, Pose, Tcp, fk, ik};
use urdraw_ur::script::Value;

use crate::controller::ur_pose;
use crate::program::builtins::args::{
    joint_list, list_of, number, optional_six, output_bit, pose_of, six,
};
use crate::program::runner::Runner;
use crate::util::lock;

impl Runner {
    /// The arm's state and kinematics builtins; `None` for a name that is none of them.
    pub(super) fn call_state(
        &mut self,
        name: &str,
        args: &[Value],
        kw: &HashMap<String, Value>,
    ) -> Option<Result<Value, String>> {
        let s = lock(&self.shared.state);
        let in_tcp = |p: &[f64; 6]| -> Pose<Tcp, Tcp> { pose_of(p) };
        (|| -> Result<Option<Value>, String> {
            let value: Result<Value, String> = match name {
                // The arm follows its target within a tick: the target is where it is.
                "get_actual_joint_positions"
                | "get_target_joint_positions"
                | "get_joint_positions" => Ok(joint_list(&s.q)),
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
                        return Ok(Some(joint_list(&s.q)));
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
                                crate::controller::HISTORY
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
                                None => return Ok(Some(Value::Bool(false))),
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
                        return Ok(Some(Value::Bool(best.is_some())));
                    }
                    best.map(|(q, _)| joint_list(&q))
                        .ok_or_else(|| "no solution within the joint limits".to_string())
                }
                _ => return Ok(None),
            };
            value.map(Some)
        })()
        .transpose()
    }
}
