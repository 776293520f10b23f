//! The builtins that need no robot: math, distances and strings, with the URScript manual's
//! semantics (a domain error is a runtime error, as on the controller).

use super::Value;

/// The builtins `call` answers; the interpreter asks it before the host.
pub const PURE_BUILTINS: &[&str] = &[
    "norm",
    "pose_dist",
    "point_dist",
    "sqrt",
    "sin",
    "cos",
    "tan",
    "asin",
    "acos",
    "atan",
    "atan2",
    "pow",
    "log",
    "floor",
    "ceil",
    "d2r",
    "r2d",
    "length",
    "get_list_length",
    "to_str",
    "to_num",
    "str_cat",
    "str_len",
    "str_empty",
];

fn arg<'a>(args: &'a [Value], i: usize, name: &str) -> Result<&'a Value, String> {
    args.get(i)
        .ok_or_else(|| format!("argument `{name}` is missing"))
}

fn num(args: &[Value], i: usize, name: &str) -> Result<f64, String> {
    let v = arg(args, i, name)?;
    v.number()
        .ok_or_else(|| format!("`{name}` must be a number, got {v}"))
}

fn numbers(v: &Value) -> Option<Vec<f64>> {
    match v {
        Value::Number(n) => Some(vec![*n]),
        Value::List(l) => l.iter().map(Value::number).collect(),
        Value::Pose(p) => Some(p.to_vec()),
        _ => None,
    }
}

fn position(v: &Value, name: &str) -> Result<[f64; 3], String> {
    match numbers(v) {
        Some(n) if n.len() >= 3 => Ok([n[0], n[1], n[2]]),
        _ => Err(format!("`{name}` must be a pose or a point, got {v}")),
    }
}

fn checked(name: &str, x: f64, ok: bool) -> Result<Value, String> {
    if ok {
        Ok(Value::Number(x))
    } else {
        Err(format!("{name} is undefined here"))
    }
}

/// Calls pure builtin `name`; `None` when it is not one of them.
pub(super) fn call(name: &str, args: &[Value]) -> Option<Result<Value, String>> {
    let one = |f: fn(f64) -> f64| num(args, 0, "f").map(|x| Value::Number(f(x)));
    Some(match name {
        // The euclidean norm: of a number, its absolute value; of a list or a pose, of all
        // its elements.
        "norm" => arg(args, 0, "a").and_then(|v| {
            numbers(v)
                .map(|n| Value::Number(n.iter().map(|x| x * x).sum::<f64>().sqrt()))
                .ok_or_else(|| format!("norm of {v} is undefined"))
        }),
        // The distance between two poses' positions, m.
        "pose_dist" | "point_dist" => (|| {
            let a = position(arg(args, 0, "p_from")?, "p_from")?;
            let b = position(arg(args, 1, "p_to")?, "p_to")?;
            let d: f64 = (0..3).map(|i| (a[i] - b[i]).powi(2)).sum();
            Ok(Value::Number(d.sqrt()))
        })(),
        "sqrt" => {
            num(args, 0, "f").and_then(|x| checked("sqrt of a negative number", x.sqrt(), x >= 0.0))
        }
        "sin" => one(f64::sin),
        "cos" => one(f64::cos),
        "tan" => one(f64::tan),
        "atan" => one(f64::atan),
        "asin" => num(args, 0, "f")
            .and_then(|x| checked("asin outside [-1, 1]", x.asin(), x.abs() <= 1.0)),
        "acos" => num(args, 0, "f")
            .and_then(|x| checked("acos outside [-1, 1]", x.acos(), x.abs() <= 1.0)),
        "atan2" => (|| Ok(Value::Number(num(args, 0, "x")?.atan2(num(args, 1, "y")?))))(),
        "pow" => (|| {
            let (b, e) = (num(args, 0, "base")?, num(args, 1, "exponent")?);
            let x = b.powf(e);
            checked("pow", x, x.is_finite())
        })(),
        // log(b, f): the logarithm of f to base b.
        "log" => (|| {
            let (b, f) = (num(args, 0, "b")?, num(args, 1, "f")?);
            let x = f.log(b);
            checked("log", x, x.is_finite())
        })(),
        "floor" => one(f64::floor),
        "ceil" => one(f64::ceil),
        "d2r" => one(f64::to_radians),
        "r2d" => one(f64::to_degrees),
        "length" | "get_list_length" => arg(args, 0, "v").and_then(|v| match v {
            Value::List(l) => Ok(Value::Number(l.len() as f64)),
            Value::Pose(_) => Ok(Value::Number(6.0)),
            Value::Str(s) if name == "length" => Ok(Value::Number(s.chars().count() as f64)),
            other => Err(format!("{other} has no length")),
        }),
        "to_str" => arg(args, 0, "val").map(|v| Value::Str(v.to_string())),
        "to_num" => arg(args, 0, "str").and_then(|v| match v {
            Value::Str(s) => s
                .trim()
                .parse::<f64>()
                .map(Value::Number)
                .map_err(|_| format!("`{s}` is not a number")),
            other => Err(format!("to_num takes a string, got {other}")),
        }),
        "str_cat" => (|| {
            Ok(Value::Str(format!(
                "{}{}",
                arg(args, 0, "op1")?,
                arg(args, 1, "op2")?
            )))
        })(),
        "str_len" | "str_empty" => arg(args, 0, "str").and_then(|v| match v {
            Value::Str(s) if name == "str_len" => Ok(Value::Number(s.chars().count() as f64)),
            Value::Str(s) => Ok(Value::Bool(s.is_empty())),
            other => Err(format!("{name} takes a string, got {other}")),
        }),
        _ => return None,
    })
}
