//! URScript, sandboxed: parser and interpreter. No file, socket or process access exists
//! in it; everything a program does to the world goes through its [`Host`].
//!
//! The grammar is the controller's (`parser`): statements in one token stream (line breaks
//! carry no meaning), `def`/`sec` programs and statements sent without one, nested `def`
//! with parameters and `return`, `thread` with `run`/`join`/`kill`, `local`/`global`,
//! `while`, `if/elif/else`, `break`, `continue`, `halt`, `enter_critical`/`exit_critical`;
//! numbers, booleans, strings, lists, `p[...]` poses, indexing and element assignment
//! (`a[i] = …`), `+ - * / %` (element-wise on lists and poses), comparisons, `and or xor
//! not`; calls with keyword arguments to the builtins ([`is_builtin`]) and to the program's
//! own functions. Every name is resolved before the program starts: anything unknown is an
//! error with its line and column, and nothing runs. Threads run as UR schedules them, one
//! at a time on the controller's tick (`interp`).

use std::collections::HashMap;
use std::fmt;

mod interp;
mod lexer;
mod parser;
mod pure;

pub use interp::{
    Gate, MAX_CALL_DEPTH, MAX_PROGRAM_VALUE_BYTES, MAX_THREADS, MAX_VALUE_BYTES, run,
};
pub use parser::{Program, parse};
pub use pure::PURE_BUILTINS;

/// UR's range for `servoj`'s `lookahead_time`, s (the URScript manual: 0.03–0.2).
pub const SERVOJ_LOOKAHEAD_RANGE_SECS: std::ops::RangeInclusive<f64> = 0.03..=0.2;
/// UR's range for `servoj`'s `gain` (the URScript manual: 100–2000).
pub const SERVOJ_GAIN_RANGE: std::ops::RangeInclusive<f64> = 100.0..=2000.0;

/// Whether a program may call builtin `name`: one of [`BUILTINS`] or [`PURE_BUILTINS`].
pub fn is_builtin(name: &str) -> bool {
    BUILTINS.contains(&name) || PURE_BUILTINS.contains(&name)
}

/// The builtins a program's [`Host`] answers (the pure ones, [`PURE_BUILTINS`], are computed
/// here).
pub const BUILTINS: &[&str] = &[
    // Motion.
    "movej",
    "movel",
    "movep",
    "movec",
    "optimovej",
    "optimovel",
    "servoj",
    "servoc",
    "speedj",
    "speedl",
    "stopj",
    "stopl",
    "sleep",
    "sync",
    "protective_stop",
    // Not UR's: the virtual controller's program that follows a trajectory handed to it
    // whole (its ROS 2 action's goal; urdraw_sim_server's `trajectory`); an error when no
    // trajectory was handed over.
    "urdraw_follow_joint_trajectory",
    // Known, and a runtime error when called: a kinematic arm has no torque control.
    "direct_torque",
    // Modes, force and the F/T sensor.
    "teach_mode",
    "end_teach_mode",
    "freedrive_mode",
    "end_freedrive_mode",
    "get_freedrive_status",
    "force_mode",
    "end_force_mode",
    "force_mode_set_damping",
    "force_mode_set_gain_scaling",
    "zero_ftsensor",
    "enable_external_ft_sensor",
    "ft_rtde_input_enable",
    "tool_contact",
    "get_tcp_force",
    // Tool, payload, gravity.
    "set_tcp",
    "get_tcp_offset",
    "set_payload",
    "set_payload_mass",
    "set_payload_cog",
    "set_target_payload",
    "get_target_payload",
    "get_target_payload_cog",
    "get_target_payload_inertia",
    "set_gravity",
    "set_tool_voltage",
    // The arm's state.
    "get_actual_joint_positions",
    "get_actual_joint_positions_history",
    "get_actual_joint_speeds",
    "get_actual_tcp_pose",
    "get_actual_tcp_speed",
    "get_actual_tool_flange_pose",
    "get_target_joint_positions",
    "get_joint_positions",
    "get_target_joint_speeds",
    "get_target_tcp_pose",
    "get_target_tcp_speed",
    "get_target_waypoint",
    "get_joint_torques",
    "is_steady",
    "is_within_safety_limits",
    "get_steptime",
    // Kinematics.
    "get_forward_kin",
    "get_inverse_kin",
    "get_inverse_kin_has_solution",
    "pose_trans",
    "pose_inv",
    "pose_add",
    "pose_sub",
    // I/O: the digital and analog outputs (RTDE and primary publish them); inputs read 0.
    "set_standard_digital_out",
    "set_configurable_digital_out",
    "set_tool_digital_out",
    "set_digital_out",
    "get_standard_digital_out",
    "get_configurable_digital_out",
    "get_tool_digital_out",
    "get_digital_out",
    "get_standard_digital_in",
    "get_configurable_digital_in",
    "get_tool_digital_in",
    "get_digital_in",
    "set_standard_analog_out",
    "set_analog_out",
    "get_standard_analog_in",
    "get_analog_in",
    "get_tool_analog_in",
    // Registers and the RTDE watchdog.
    "read_input_float_register",
    "read_input_integer_register",
    "read_input_boolean_register",
    "write_output_float_register",
    "write_output_integer_register",
    "write_output_boolean_register",
    "rtde_set_watchdog",
    // Sockets, to the client that sent the program only.
    "socket_open",
    "socket_close",
    "socket_send_int",
    "socket_send_string",
    "socket_send_line",
    "socket_read_binary_integer",
    // Messages.
    "textmsg",
    "popup",
];

/// A script error with its place (1-based line and column).
#[derive(Clone, Debug, PartialEq)]
pub struct ScriptError {
    /// Line.
    pub line: usize,
    /// Column.
    pub column: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ScriptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "line {}, column {}: {}",
            self.line, self.column, self.message
        )
    }
}

impl std::error::Error for ScriptError {}

/// A URScript value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A number (URScript's int and float).
    Number(f64),
    /// A boolean.
    Bool(bool),
    /// A string.
    Str(String),
    /// A list.
    List(Vec<Value>),
    /// A pose `p[x, y, z, rx, ry, rz]`.
    Pose([f64; 6]),
    /// No value.
    None,
}

impl Value {
    /// As a number.
    pub fn number(&self) -> Option<f64> {
        match self {
            Value::Number(n) => Some(*n),
            Value::Bool(b) => Some(f64::from(u8::from(*b))),
            _ => None,
        }
    }
    /// As six numbers (a list of six or a pose).
    pub fn six(&self) -> Option<[f64; 6]> {
        match self {
            Value::Pose(p) => Some(*p),
            Value::List(l) if l.len() == 6 => {
                let v: Option<Vec<f64>> = l.iter().map(Value::number).collect();
                v.and_then(|v| v.try_into().ok())
            }
            _ => None,
        }
    }
    /// The memory the value holds, bytes: its own slot, a string's text, a list's items. What
    /// [`MAX_VALUE_BYTES`] and [`MAX_PROGRAM_VALUE_BYTES`] bound.
    pub fn size_bytes(&self) -> usize {
        std::mem::size_of::<Value>()
            + match self {
                Value::Str(s) => s.len(),
                Value::List(l) => l.iter().map(Value::size_bytes).sum(),
                _ => 0,
            }
    }
    /// As URScript tests it (`if v:`): False, 0 and None are false, everything else true.
    pub fn truthy(&self) -> bool {
        match self {
            Value::Bool(b) => *b,
            Value::Number(n) => *n != 0.0,
            Value::None => false,
            _ => true,
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Number(n) => write!(f, "{n}"),
            Value::Bool(b) => write!(f, "{}", if *b { "True" } else { "False" }),
            Value::Str(s) => f.write_str(s),
            Value::List(l) => {
                let items: Vec<String> = l.iter().map(|v| v.to_string()).collect();
                write!(f, "[{}]", items.join(", "))
            }
            Value::Pose(p) => {
                let items: Vec<String> = p.iter().map(|v| v.to_string()).collect();
                write!(f, "p[{}]", items.join(", "))
            }
            Value::None => f.write_str("None"),
        }
    }
}

/// What a program's thread can do to the robot. Every call may fail (a protective stop, a
/// stop request), which ends the program with that error.
pub trait Host: Send {
    /// Calls builtin `name` with evaluated positional and keyword arguments. A builtin that
    /// consumes time does so through the thread's [`Gate`].
    fn call(
        &mut self,
        name: &str,
        args: &[Value],
        kwargs: &HashMap<String, Value>,
    ) -> Result<Value, String>;
    /// Waits for the controller's next tick, outside the scheduling of threads (what
    /// [`Gate::tick`] is given). False when the program must stop.
    fn wait_tick(&self) -> bool;
    /// Whether the program must stop now (replaced, stopped, protective stop).
    fn should_stop(&self) -> bool;
}

/// Makes the [`Host`] of one thread of a program, given the thread's place in the schedule.
pub type NewHost = dyn Fn(Gate) -> Box<dyn Host> + Send + Sync;
