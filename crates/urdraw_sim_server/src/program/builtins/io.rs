//! The I/O builtins: `textmsg` and `popup` (text messages on the primary interfaces),
//! `set_tool_voltage`, the digital and analog output setters, and the RTDE registers a
//! program reads and writes.

use std::collections::HashMap;

use urdraw_ur::primary;
use urdraw_ur::script::Value;

use crate::program::builtins::args::{number, output_bit};
use crate::program::runner::{Runner, broadcast, now_ms};
use crate::util::lock;

impl Runner {
    /// The I/O builtins; `None` for a name that is none of them.
    pub(super) fn call_io(
        &mut self,
        name: &str,
        args: &[Value],
        kw: &HashMap<String, Value>,
    ) -> Option<Result<Value, String>> {
        let run = || -> Result<Option<Value>, String> {
            match name {
                "set_tool_voltage" => {
                    let v = number(args, kw, 0, "voltage", 0.0)?;
                    if ![0.0, 12.0, 24.0].contains(&v) {
                        return Err(format!("the tool voltage is 0, 12 or 24 V, got {v}"));
                    }
                    lock(&self.shared.state).tool_voltage_v = v as i32;
                }
                "textmsg" | "popup" => {
                    let text: Vec<String> = args.iter().map(|a| a.to_string()).collect();
                    let t = now_ms(&self.shared);
                    broadcast(&self.shared, primary::encode_text(t, &text.join("")));
                }
                "set_standard_digital_out"
                | "set_configurable_digital_out"
                | "set_tool_digital_out"
                | "set_digital_out" => {
                    let bit = output_bit(name, number(args, kw, 0, "n", -1.0)?)?;
                    let on = args
                        .get(1)
                        .or_else(|| kw.get("b"))
                        .ok_or("`b` is missing")?
                        .truthy();
                    let mut s = lock(&self.shared.state);
                    if on {
                        s.digital_outputs |= 1 << bit;
                    } else {
                        s.digital_outputs &= !(1 << bit);
                    }
                }
                "set_standard_analog_out" | "set_analog_out" => {
                    let n = number(args, kw, 0, "n", -1.0)?;
                    let f = number(args, kw, 1, "f", 0.0)?;
                    if n != 0.0 && n != 1.0 {
                        return Err(format!("analog output {n} does not exist (0 or 1)"));
                    }
                    if !(0.0..=1.0).contains(&f) {
                        return Err(format!(
                            "the output is a fraction 0–1 of its range, got {f}"
                        ));
                    }
                    lock(&self.shared.state).analog_outputs[n as usize] = f;
                }
                "read_input_float_register"
                | "read_input_integer_register"
                | "read_input_boolean_register" => {
                    let i = number(args, kw, 0, "address", 0.0)? as usize;
                    let s = lock(&self.shared.state);
                    return match name {
                        "read_input_float_register" => {
                            s.input_double.get(i).map(|v| Value::Number(*v))
                        }
                        "read_input_integer_register" => {
                            s.input_int.get(i).map(|v| Value::Number(f64::from(*v)))
                        }
                        _ => (i < 128).then(|| Value::Bool(s.input_bits >> i & 1 == 1)),
                    }
                    .ok_or_else(|| format!("register {i} does not exist"))
                    .map(Some);
                }
                "write_output_float_register"
                | "write_output_integer_register"
                | "write_output_boolean_register" => {
                    let i = number(args, kw, 0, "address", 0.0)? as usize;
                    let v = number(args, kw, 1, "value", 0.0)?;
                    let mut s = lock(&self.shared.state);
                    match name {
                        "write_output_float_register" if i < 48 => s.output_double[i] = v,
                        "write_output_integer_register" if i < 48 => s.output_int[i] = v as i32,
                        "write_output_boolean_register" if i < 128 => {
                            if v != 0.0 {
                                s.output_bits |= 1 << i;
                            } else {
                                s.output_bits &= !(1 << i);
                            }
                        }
                        _ => return Err(format!("register {i} does not exist")),
                    }
                }
                _ => return Ok(None),
            }
            Ok(Some(Value::None))
        };
        run().transpose()
    }
}
