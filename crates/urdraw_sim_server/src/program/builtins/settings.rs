//! The settings builtins, which set what a program's run keeps and move nothing: force mode
//! and its damping and gain scaling, the F/T sensor (zeroed, external, over RTDE), payload,
//! gravity, RTDE watchdogs; and `tool_contact` and `get_tcp_force`, which read them.

use std::collections::HashMap;

use urdraw_ur::script::Value;

use crate::controller::{Watchdog, WatchdogAction};
use crate::program::builtins::args::{list_of, number, optional_six, six, three};
use crate::program::runner::Runner;
use crate::util::lock;

impl Runner {
    /// The settings, force and state builtins (no motion); `None` for a name that is none
    /// of them.
    pub(super) fn call_settings(
        &mut self,
        name: &str,
        args: &[Value],
        kw: &HashMap<String, Value>,
    ) -> Option<Result<Value, String>> {
        let run = || -> Result<Option<Value>, String> {
            let mut s = lock(&self.shared.state);
            let settings = &mut s.settings;
            match name {
                "force_mode" => {
                    // A program calls it again to change the target: the admittance's speeds
                    // go on.
                    let task_frame = six(args, 0, "task_frame")?;
                    let selection = six(args, 1, "selection_vector")?;
                    let wrench = six(args, 2, "wrench")?;
                    let frame_type = number(args, kw, 3, "type", 2.0)?;
                    let limits = six(args, 4, "limits")?;
                    if let Some(v) = task_frame
                        .iter()
                        .chain(&wrench)
                        .chain(&limits)
                        .find(|v| !v.is_finite())
                    {
                        return Err(format!("force_mode takes finite numbers, got {v}"));
                    }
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
                "end_force_mode" => {
                    settings.force_mode = None;
                    settings.force_speed = [0.0; 6];
                }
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
                "zero_ftsensor" => {
                    let wrench = s.contact.wrench_in_base;
                    let settings = &mut s.settings;
                    settings.ft_zeroed += 1;
                    settings.ft_offset = wrench;
                }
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
                // The steps back to just before the contact under way began (0: none).
                "tool_contact" => {
                    let direction = match kw.get("direction").or_else(|| args.first()) {
                        None => [0.0; 6],
                        Some(v) => v
                            .six()
                            .ok_or_else(|| format!("direction needs six numbers, got {v}"))?,
                    };
                    let steps = s.contact.tool_contact_steps(&direction, s.ticks);
                    return Ok(Some(Value::Number(steps as f64)));
                }
                // The built-in sensor reads the contact (zeroed); an external one over RTDE
                // what it was sent.
                "get_tcp_force" => {
                    return Ok(Some(Value::Pose(
                        crate::controller::contact::sensed_wrench(&s),
                    )));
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
                "get_target_payload" => return Ok(Some(Value::Number(settings.payload_mass_kg))),
                "get_target_payload_cog" => return Ok(Some(list_of(settings.payload_cog_m))),
                "get_target_payload_inertia" => {
                    return Ok(Some(list_of(settings.payload_inertia_kg_m2)));
                }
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
                _ => return Ok(None),
            }
            Ok(Some(Value::None))
        };
        run().transpose()
    }
}
