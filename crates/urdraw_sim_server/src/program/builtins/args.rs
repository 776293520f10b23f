//! The builtins' arguments, read by position or keyword, and their results, shared by the
//! groups.

use std::collections::HashMap;

use urdraw_kin::JointVector;
use urdraw_ur::script::Value;

pub(super) fn number(
    args: &[Value],
    kwargs: &HashMap<String, Value>,
    index: usize,
    name: &str,
    default: f64,
) -> Result<f64, String> {
    match kwargs.get(name).or_else(|| args.get(index)) {
        Some(v) => v
            .number()
            .ok_or_else(|| format!("`{name}` must be a number, got {v}")),
        None => Ok(default),
    }
}

pub(super) fn six(args: &[Value], index: usize, name: &str) -> Result<[f64; 6], String> {
    let v = args
        .get(index)
        .ok_or_else(|| format!("`{name}` is missing"))?;
    v.six()
        .ok_or_else(|| format!("`{name}` needs six numbers, got {v}"))
}

/// Six numbers given by keyword `name` or at position `index`, if given.
pub(super) fn optional_six(
    args: &[Value],
    kwargs: &HashMap<String, Value>,
    index: usize,
    name: &str,
) -> Result<Option<[f64; 6]>, String> {
    kwargs
        .get(name)
        .or_else(|| args.get(index))
        .map(|v| {
            v.six()
                .ok_or_else(|| format!("`{name}` needs six numbers, got {v}"))
        })
        .transpose()
}

/// Three numbers given by keyword `name` or at position `index`, or `default`.
pub(super) fn three(
    args: &[Value],
    kw: &HashMap<String, Value>,
    index: usize,
    name: &str,
    default: [f64; 3],
) -> Result<[f64; 3], String> {
    match kw.get(name).or_else(|| args.get(index)) {
        None => Ok(default),
        Some(Value::List(l)) if l.len() == 3 => {
            let v: Option<Vec<f64>> = l.iter().map(Value::number).collect();
            v.and_then(|v| v.try_into().ok())
                .ok_or_else(|| format!("`{name}` needs three numbers"))
        }
        Some(v) => Err(format!("`{name}` needs three numbers, got {v}")),
    }
}

/// Joints as URScript's list of six numbers.
pub(super) fn joint_list(q: &JointVector) -> Value {
    Value::List(q.iter().map(|v| Value::Number(*v)).collect())
}

pub(super) fn list_of<const N: usize>(v: [f64; N]) -> Value {
    Value::List(v.iter().map(|x| Value::Number(*x)).collect())
}

pub(super) use crate::controller::pose_of;

/// The bit of `digital_outputs` that digital output `n` of setter `name` is: standard 0–7
/// (bits 0–7), configurable 0–7 (8–15), tool 0–1 (16–17); `set_digital_out` numbers the
/// standard outputs 0–7 and the tool's 8–9, as on a CB3.
pub(super) fn output_bit(name: &str, n: f64) -> Result<u32, String> {
    let (count, base) = match name {
        "set_standard_digital_out" => (8.0, 0),
        "set_configurable_digital_out" => (8.0, 8),
        "set_tool_digital_out" => (2.0, 16),
        _ => (10.0, 0),
    };
    if !(n >= 0.0 && n < count && n.fract() == 0.0) {
        return Err(format!(
            "digital output {n} does not exist (0–{})",
            count - 1.0
        ));
    }
    let n = n as u32;
    Ok(if name == "set_digital_out" && n >= 8 {
        16 + n - 8
    } else {
        base + n
    })
}
