//! The virtual controller's state, and the dashboard's line protocol over it (port 29999).
//! A pendant's jog of that state is [`jog`].

pub mod contact;
pub mod jog;

use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_kin::se3::rotation_log;
use urdraw_kin::{DhModel, JointVector, Pose, Tcp, Tool0, fk};

use urdraw_ur::rtde::{Value, register_index};

/// How many published ticks the control loop keeps (0.5 s at 500 Hz): for RTDE connections
/// that woke late, and the joint history `get_actual_joint_positions_history` and
/// `tool_contact` reach back into.
pub const HISTORY: usize = 250;

/// UR robot modes (RTDE `robot_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RobotMode {
    /// 3.
    PowerOff,
    /// 5.
    Idle,
    /// 7.
    Running,
}

impl RobotMode {
    /// The RTDE code.
    pub fn code(self) -> i32 {
        match self {
            RobotMode::PowerOff => 3,
            RobotMode::Idle => 5,
            RobotMode::Running => 7,
        }
    }
    /// The dashboard's spelling.
    pub fn name(self) -> &'static str {
        match self {
            RobotMode::PowerOff => "POWER_OFF",
            RobotMode::Idle => "IDLE",
            RobotMode::Running => "RUNNING",
        }
    }
}

/// A pose as UR writes it, `[x, y, z, rx, ry, rz]` (m, rotation vector).
pub(crate) fn ur_pose<In, Of>(pose: &urdraw_kin::Pose<In, Of>) -> [f64; 6] {
    let p = pose.translation();
    let r = rotation_log(pose.rotation());
    [p.x, p.y, p.z, r.x, r.y, r.z]
}

/// The pose UR's form `[x, y, z, rx, ry, rz]` (m, rotation vector) writes.
pub(crate) fn pose_of<In, Of>(p: &[f64; 6]) -> Pose<In, Of> {
    Pose::from_parts(
        nalgebra::Vector3::new(p[0], p[1], p[2]),
        nalgebra::Rotation3::from_scaled_axis(nalgebra::Vector3::new(p[3], p[4], p[5])),
    )
}

/// The protective-stop text of joint index `i` turning at `speed` (rad/s), over its limit.
pub(crate) fn too_fast(i: usize, speed: f64, limits: &urdraw_kin::JointLimits) -> String {
    format!(
        "joint {} would turn at {speed:.3} rad/s, over its limit {:.3} rad/s",
        i + 1,
        limits.speed_max_rad_per_s[i]
    )
}

/// UR safety modes (RTDE `safety_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafetyMode {
    /// 1.
    Normal,
    /// 3.
    ProtectiveStop,
    /// 7: the emergency-stop button was pressed (on the sim-server, `estop` on its console).
    RobotEmergencyStop,
}

impl SafetyMode {
    /// The RTDE code.
    pub fn code(self) -> i32 {
        match self {
            SafetyMode::Normal => 1,
            SafetyMode::ProtectiveStop => 3,
            SafetyMode::RobotEmergencyStop => 7,
        }
    }
    /// The dashboard's spelling.
    pub fn name(self) -> &'static str {
        match self {
            SafetyMode::Normal => "NORMAL",
            SafetyMode::ProtectiveStop => "PROTECTIVE_STOP",
            SafetyMode::RobotEmergencyStop => "ROBOT_EMERGENCY_STOP",
        }
    }
}

/// The program state (RTDE `runtime_state`: 1 stopped, 2 playing, 4 paused).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgramState {
    /// Stopped.
    Stopped,
    /// Playing.
    Playing,
    /// Paused.
    Paused,
}

impl ProgramState {
    pub(crate) fn runtime_state(self) -> u32 {
        match self {
            ProgramState::Stopped => 1,
            ProgramState::Playing => 2,
            ProgramState::Paused => 4,
        }
    }
    fn name(self) -> &'static str {
        match self {
            ProgramState::Stopped => "STOPPED",
            ProgramState::Playing => "PLAYING",
            ProgramState::Paused => "PAUSED",
        }
    }
}

/// Everything a client can see or set.
#[derive(Clone, Debug)]
pub struct ControllerState {
    /// The arm.
    pub model: DhModel,
    /// tool0 → TCP.
    pub tool0_from_tcp: Pose<Tool0, Tcp>,
    /// Joint positions, rad.
    pub q: JointVector,
    /// Joint speeds, rad/s.
    pub qd: JointVector,
    /// Control ticks since the controller "booted". The controller clock reads 50 s at
    /// boot (clients expect a booted controller above 40 s) and advances one period per
    /// tick of the control loop ([`crate::clock`]).
    pub ticks: u64,
    /// The control period, s (0.002 e-Series, 0.008 CB3).
    pub period_secs: f64,
    /// Robot mode.
    pub robot_mode: RobotMode,
    /// Safety mode.
    pub safety_mode: SafetyMode,
    /// Program state.
    pub program: ProgramState,
    /// The loaded program's name.
    pub loaded_program: String,
    /// `input_int_register_0..47`.
    pub input_int: [i32; 48],
    /// `input_double_register_0..47`.
    pub input_double: [f64; 48],
    /// `input_bit_register_64..127` and the 0..63 words, as 128 bits.
    pub input_bits: u128,
    /// `speed_slider_fraction`.
    pub speed_slider: f64,
    /// Standard digital outputs (bits 0..7), configurable (8..15), tool (16..17).
    pub digital_outputs: u64,
    /// Standard analog outputs.
    pub analog_outputs: [f64; 2],
    /// `output_int_register_0..47` (a program would write them).
    pub output_int: [i32; 48],
    /// `output_double_register_0..47`.
    pub output_double: [f64; 48],
    /// The output bit registers a program writes (`write_output_boolean_register`): 0–63
    /// (the `output_bit_registers…` words) and 64–127 (`output_bit_register_N`).
    pub output_bits: u128,
    /// major, minor, bugfix, build.
    pub version: [u32; 4],
    /// Free-drive / teach mode is on.
    pub free_drive: bool,
    /// The controller's own safety box in `table` (min, max), m; `None` is SPEC §5's default
    /// cell. A controller may be configured stricter than urdraw's cell.
    pub safety_box_in_table_m: Option<([f64; 3], [f64; 3])>,
    /// The dashboard's user role (`PROGRAMMER`, `OPERATOR`, …).
    pub user_role: String,
    /// The operational mode the dashboard set (`MANUAL`, `AUTOMATIC`), if any.
    pub operational_mode: Option<String>,
    /// A jog from the pendant, while its dead-man is held ([`crate::motion::Jog`]).
    pub jog: Option<crate::motion::Jog>,
    /// The jog's joint speeds at the last tick, rad/s (it ramps up and down).
    pub jog_qd: JointVector,
    /// What programs set that is not motion: payload, gravity, force mode, F/T sensor,
    /// RTDE watchdogs.
    pub settings: ProgramSettings,
    /// `external_force_torque` as last written over RTDE (N, Nm; in base).
    pub external_wrench: [f64; 6],
    /// The tool connector's supply, V (`set_tool_voltage`: 0, 12 or 24).
    pub tool_voltage_v: i32,
    /// The pen's contact with the surface at the end of the last tick (all zero when the
    /// server models no surface): [`contact`].
    pub contact: contact::ContactReading,
    /// The control tick in which a program last stepped the arm.
    pub stepped_at_tick: Option<u64>,
    /// The joint speeds of the tick before this one, rad/s.
    pub previous_qd: JointVector,
}

/// A program's `force_mode(task_frame, selection_vector, wrench, type, limits)`.
#[derive(Clone, Debug, PartialEq)]
pub struct ForceMode {
    /// The force frame in base (UR's pose form).
    pub task_frame: [f64; 6],
    /// 1 for a compliant axis, 0 for a rigid one.
    pub selection: [f64; 6],
    /// The wrench the arm applies along the compliant axes, N and Nm.
    pub wrench: [f64; 6],
    /// UR's force frame type, 1–3.
    pub frame_type: i32,
    /// Speed limits of the compliant axes (m/s, rad/s) and deviations of the rigid ones (m, rad).
    pub limits: [f64; 6],
}

/// What an RTDE watchdog does when its input is not written often enough.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WatchdogAction {
    /// Nothing.
    Ignore,
    /// Pause the program.
    Pause,
    /// Stop the program.
    Stop,
}

/// `rtde_set_watchdog(variable_name, min_frequency, action)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Watchdog {
    /// The RTDE input it watches.
    pub variable: String,
    /// How often a client must write it, Hz.
    pub min_frequency_hz: f64,
    /// What happens when it does not.
    pub action: WatchdogAction,
    /// The tick it was last written (or the watchdog set).
    pub last_write_tick: u64,
}

/// An F/T sensor other than the built-in one (`enable_external_ft_sensor`,
/// `ft_rtde_input_enable`).
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalFtSensor {
    /// Its readings come from RTDE's `external_force_torque`.
    pub via_rtde: bool,
    /// Its mass, kg.
    pub mass_kg: f64,
    /// Its measuring point in tool0, m.
    pub measuring_offset_m: [f64; 3],
    /// Its centre of gravity in tool0, m.
    pub cog_m: [f64; 3],
}

/// The settings URScript programs change without moving the arm. Without a modelled surface
/// the arm meets no forces: the F/T sensor reads zero, `tool_contact` finds none, and force
/// mode pushes along its compliant axes into nothing (at most at its speed limits); with one
/// (`sim-server --surface`), [`contact`] says what they read.
#[derive(Clone, Debug, PartialEq)]
pub struct ProgramSettings {
    /// Payload mass, kg.
    pub payload_mass_kg: f64,
    /// Payload centre of gravity in tool0, m.
    pub payload_cog_m: [f64; 3],
    /// Payload inertia about its centre of gravity: Ixx, Iyy, Izz, Ixy, Ixz, Iyz, kg·m².
    pub payload_inertia_kg_m2: [f64; 6],
    /// Gravity in base, m/s² (pointing up, as UR writes it: `[0, 0, 9.82]` on a table).
    pub gravity_in_base_m_per_s2: [f64; 3],
    /// Force mode, while on.
    pub force_mode: Option<ForceMode>,
    /// `force_mode_set_damping`, 0–1.
    pub force_damping: f64,
    /// `force_mode_set_gain_scaling`, 0–2.
    pub force_gain_scaling: f64,
    /// Times `zero_ftsensor` was called.
    pub ft_zeroed: u32,
    /// What `zero_ftsensor` subtracts from the sensor's readings: the wrench when it was
    /// called (N, N·m in base).
    pub ft_offset: [f64; 6],
    /// Force mode's speeds along and about the force frame's axes, m/s and rad/s.
    pub force_speed: [f64; 6],
    /// An external F/T sensor, when enabled.
    pub external_ft: Option<ExternalFtSensor>,
    /// RTDE watchdogs of the running program.
    pub watchdogs: Vec<Watchdog>,
}

impl Default for ProgramSettings {
    fn default() -> Self {
        Self {
            payload_mass_kg: 0.0,
            payload_cog_m: [0.0; 3],
            payload_inertia_kg_m2: [0.0; 6],
            gravity_in_base_m_per_s2: [0.0, 0.0, 9.82],
            force_mode: None,
            force_damping: 0.005,
            force_gain_scaling: 1.0,
            ft_zeroed: 0,
            ft_offset: [0.0; 6],
            force_speed: [0.0; 6],
            external_ft: None,
            watchdogs: Vec::new(),
        }
    }
}

impl ControllerState {
    /// A powered-off controller with the arm at `q`.
    pub fn new(
        model: DhModel,
        tool0_from_tcp: Pose<Tool0, Tcp>,
        q: JointVector,
        version: [u32; 4],
    ) -> Self {
        Self {
            model,
            tool0_from_tcp,
            q,
            qd: JointVector::zeros(),
            ticks: 0,
            period_secs: 0.002,
            robot_mode: RobotMode::PowerOff,
            safety_mode: SafetyMode::Normal,
            program: ProgramState::Stopped,
            loaded_program: "/programs/urdraw.urp".into(),
            input_int: [0; 48],
            input_double: [0.0; 48],
            input_bits: 0,
            speed_slider: 1.0,
            digital_outputs: 0,
            analog_outputs: [0.0; 2],
            output_int: [0; 48],
            output_double: [0.0; 48],
            output_bits: 0,
            version,
            free_drive: false,
            safety_box_in_table_m: None,
            user_role: "PROGRAMMER".into(),
            operational_mode: None,
            jog: None,
            jog_qd: JointVector::zeros(),
            settings: ProgramSettings::default(),
            external_wrench: [0.0; 6],
            tool_voltage_v: 0,
            contact: contact::ContactReading::default(),
            stepped_at_tick: None,
            previous_qd: JointVector::zeros(),
        }
    }

    /// Fires the RTDE watchdogs whose input was not written within its period: `pause`
    /// pauses the running program, `stop` stops it (and removes the watchdogs). Called once
    /// a tick.
    pub fn check_watchdogs(&mut self) {
        if self.program != ProgramState::Playing {
            return;
        }
        let now = self.ticks;
        let period = self.period_secs;
        let mut fired = None;
        for w in &mut self.settings.watchdogs {
            let silent_secs = now.saturating_sub(w.last_write_tick) as f64 * period;
            if w.action != WatchdogAction::Ignore && silent_secs > 1.0 / w.min_frequency_hz {
                w.last_write_tick = now;
                fired = Some(w.action);
            }
        }
        match fired {
            Some(WatchdogAction::Pause) => self.program = ProgramState::Paused,
            Some(WatchdogAction::Stop) => {
                self.program = ProgramState::Stopped;
                self.settings.watchdogs.clear();
            }
            _ => {}
        }
    }

    /// The safety cell's checker: SPEC §5's cell for the model, or the controller's own box
    /// when one is configured.
    pub fn safety(&self) -> Safety {
        let mut config = SafetyConfig::default_for(&self.model);
        if let Some((lo, hi)) = self.safety_box_in_table_m {
            config.box_min_in_table_m = lo.into();
            config.box_max_in_table_m = hi.into();
        }
        Safety::new(config)
    }

    /// What a step of the arm from `self.q` to `q` (rad) in one control tick of `period_secs`
    /// would break, as a protective stop's text: the joint limits, the hardware's speeds, its
    /// acceleration from `speed_before` (rad/s; not checked without one), `safety`'s cell.
    pub(crate) fn step_violation(
        &self,
        q: &JointVector,
        period_secs: f64,
        speed_before: Option<&JointVector>,
        safety: &Safety,
    ) -> Option<String> {
        let limits = self.model.limits();
        let qd = (q - self.q) / period_secs;
        if let Some((i, v)) = limits.first_violation(q) {
            return Some(format!(
                "joint {} would reach {v:.4} rad, outside its limits",
                i + 1
            ));
        }
        if let Some(i) = (0..6).find(|&i| qd[i].abs() > limits.speed_max_rad_per_s[i] * 1.001) {
            return Some(too_fast(i, qd[i].abs(), limits));
        }
        if let Some(before) = speed_before
            && let Some(i) = (0..6).find(|&i| {
                (qd[i] - before[i]).abs() / period_secs > limits.accel_max_rad_per_s2[i] * 1.001
            })
        {
            return Some(format!(
                "joint {} would accelerate at {:.1} rad/s², over its hardware limit {:.1} rad/s²",
                i + 1,
                (qd[i] - before[i]).abs() / period_secs,
                limits.accel_max_rad_per_s2[i]
            ));
        }
        safety
            .check_configuration(&self.model, &self.tool0_from_tcp, q)
            .first()
            .map(ToString::to_string)
    }

    /// The controller clock, s: 50 s at boot, advancing one period per control tick.
    pub fn timestamp_secs(&self) -> f64 {
        50.0 + self.ticks as f64 * self.period_secs
    }

    /// The TCP pose in base as UR writes it: x, y, z and a rotation vector.
    pub(crate) fn tcp_pose(&self) -> [f64; 6] {
        ur_pose(&fk::base_from_tcp(
            &self.model,
            &self.tool0_from_tcp,
            &self.q,
        ))
    }

    /// The TCP's twist in base for joint speeds `qd`: v (m/s) of the TCP point and w (rad/s),
    /// both in base, as UR's `actual_TCP_speed` and `get_actual_tcp_speed` give it; with the
    /// matrix that maps `qd` to it (the body Jacobian turned into base).
    pub fn tcp_twist(&self, qd: &JointVector) -> ([f64; 6], urdraw_kin::math::Mat6) {
        let (base_from_tcp, body) =
            urdraw_kin::jacobian::fk_with_body_jacobian(&self.model, &self.tool0_from_tcp, &self.q);
        let r = *base_from_tcp.rotation_matrix();
        let mut rotate = urdraw_kin::math::Mat6::zeros();
        rotate.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        rotate.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
        let in_base = rotate * body.0;
        let twist = in_base * qd;
        (std::array::from_fn(|i| twist[i]), in_base)
    }

    /// The value of output variable `name` (UR's type), `None` for a name it does not have.
    pub fn output(&self, name: &str) -> Option<Value> {
        resolve(name).map(|v| self.values(&[v])[0])
    }

    /// The values of resolved output variables, in order (the TCP pose and twist are computed
    /// once).
    pub fn values(&self, vars: &[OutputVar]) -> Vec<Value> {
        let v6 = |v: &JointVector| Value::Vector6d(std::array::from_fn(|i| v[i]));
        let powered = self.robot_mode != RobotMode::PowerOff;
        let mut tcp: Option<[f64; 6]> = None;
        let mut twist: Option<[f64; 6]> = None;
        vars.iter()
            .map(|var| match *var {
                OutputVar::Timestamp => Value::Double(self.timestamp_secs()),
                OutputVar::Q => v6(&self.q),
                OutputVar::Qd => v6(&self.qd),
                OutputVar::Zeros6 => Value::Vector6d([0.0; 6]),
                OutputVar::TcpPose => Value::Vector6d(*tcp.get_or_insert_with(|| self.tcp_pose())),
                OutputVar::JointTemperatures => Value::Vector6d([25.0; 6]),
                OutputVar::JointVoltage => Value::Vector6d([if powered { 48.0 } else { 0.0 }; 6]),
                OutputVar::DigitalInputs => Value::Uint64(0),
                OutputVar::DigitalOutputs => Value::Uint64(self.digital_outputs),
                OutputVar::Constant(v) => Value::Double(v),
                OutputVar::RobotVoltage => Value::Double(if powered { 48.0 } else { 0.0 }),
                OutputVar::RobotMode => Value::Int32(self.robot_mode.code()),
                OutputVar::JointMode => Value::Vector6Int32([if powered { 253 } else { 239 }; 6]),
                OutputVar::SafetyMode => Value::Int32(self.safety_mode.code()),
                OutputVar::Accelerometer => Value::Vector3d([0.0, 0.0, -9.81]),
                OutputVar::Zeros3 => Value::Vector3d([0.0; 3]),
                OutputVar::Elbow => {
                    let o = fk::joint_origins(&self.model, &self.q)[2].coords;
                    Value::Vector3d([o.x, o.y, o.z])
                }
                OutputVar::SpeedFraction => Value::Double(self.speed_slider),
                OutputVar::AnalogOutput(i) => Value::Double(self.analog_outputs[i]),
                OutputVar::RuntimeState => Value::Uint32(self.program.runtime_state()),
                OutputVar::RobotStatusBits => Value::Uint32(
                    u32::from(powered) | (u32::from(self.program == ProgramState::Playing) << 1),
                ),
                OutputVar::SafetyStatusBits => Value::Uint32(match self.safety_mode {
                    SafetyMode::Normal => 1,
                    SafetyMode::ProtectiveStop => 1 << 2,
                    // Robot emergency stop, and "emergency stopped".
                    SafetyMode::RobotEmergencyStop => 1 << 6 | 1 << 7,
                }),
                OutputVar::OutputBitsLow => Value::Uint32(self.output_bits as u32),
                OutputVar::OutputBitsHigh => Value::Uint32((self.output_bits >> 32) as u32),
                OutputVar::OutputBit(i) => Value::Bool(self.output_bits >> i & 1 == 1),
                OutputVar::InputBitsLow => Value::Uint32(self.input_bits as u32),
                OutputVar::InputBitsHigh => Value::Uint32((self.input_bits >> 32) as u32),
                OutputVar::OutputInt(i) => Value::Int32(self.output_int[i]),
                OutputVar::OutputDouble(i) => Value::Double(self.output_double[i]),
                OutputVar::InputInt(i) => Value::Int32(self.input_int[i]),
                OutputVar::InputDouble(i) => Value::Double(self.input_double[i]),
                OutputVar::InputBit(i) => Value::Bool(self.input_bits >> i & 1 == 1),
                OutputVar::ConstInt32(v) => Value::Int32(v),
                OutputVar::ConstUint32(v) => Value::Uint32(v),
                OutputVar::ConstUint8(v) => Value::Uint8(v),
                OutputVar::ConstUint64(v) => Value::Uint64(v),
                OutputVar::TcpOffset => Value::Vector6d(ur_pose(&self.tool0_from_tcp)),
                OutputVar::Gravity => Value::Vector3d(self.settings.gravity_in_base_m_per_s2),
                OutputVar::Payload => Value::Double(self.settings.payload_mass_kg),
                OutputVar::ToolVoltage => Value::Int32(self.tool_voltage_v),
                // Computed once for `actual_TCP_speed` and `target_TCP_speed` (ur_rtde asks both).
                OutputVar::TcpSpeed => Value::Vector6d(*twist.get_or_insert_with(|| {
                    if self.qd.amax() == 0.0 {
                        [0.0; 6]
                    } else {
                        self.tcp_twist(&self.qd).0
                    }
                })),
                OutputVar::PayloadCog => Value::Vector3d(self.settings.payload_cog_m),
                OutputVar::PayloadInertia => Value::Vector6d(self.settings.payload_inertia_kg_m2),
                OutputVar::TcpForce => Value::Vector6d(contact::sensed_wrench(self)),
                OutputVar::RawWrench => Value::Vector6d(self.contact.wrench_in_base),
                OutputVar::TcpForceScalar => {
                    let w = contact::sensed_wrench(self);
                    Value::Double((w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt())
                }
                OutputVar::ControlStep => Value::Uint64(self.ticks),
            })
            .collect()
    }

    /// Applies a written input; returns false for a name that is not an input.
    pub fn set_input(&mut self, name: &str, value: &Value) -> bool {
        let now = self.ticks;
        for w in self
            .settings
            .watchdogs
            .iter_mut()
            .filter(|w| w.variable == name)
        {
            w.last_write_tick = now;
        }
        // The register a name writes, if it is one: int and double 0–47, bits 64–127.
        let int = register_index(name, "input_int_register_").filter(|&i| i < 48);
        let double = register_index(name, "input_double_register_").filter(|&i| i < 48);
        let bit = register_index(name, "input_bit_register_").filter(|i| (64..128).contains(i));
        match (value, int, double, bit) {
            (Value::Int32(v), Some(i), _, _) => self.input_int[i] = *v,
            (Value::Double(v), _, Some(i), _) => self.input_double[i] = *v,
            (Value::Bool(true), _, _, Some(i)) => self.input_bits |= 1 << i,
            (Value::Bool(false), _, _, Some(i)) => self.input_bits &= !(1 << i),
            _ => return self.set_named_input(name, value),
        }
        true
    }

    /// [`ControllerState::set_input`] for the inputs that are not registers.
    fn set_named_input(&mut self, name: &str, value: &Value) -> bool {
        match (name, value) {
            // A value that is no number leaves the slider where it is.
            ("speed_slider_fraction", Value::Double(v)) if v.is_finite() => {
                self.speed_slider = v.clamp(0.0, 1.0)
            }
            ("speed_slider_fraction", Value::Double(_)) => {}
            ("standard_digital_output", Value::Uint8(v)) => {
                self.digital_outputs = (self.digital_outputs & !0xff) | u64::from(*v)
            }
            ("configurable_digital_output", Value::Uint8(v)) => {
                self.digital_outputs = (self.digital_outputs & !0xff00) | (u64::from(*v) << 8)
            }
            ("tool_digital_output", Value::Uint8(v)) => {
                self.digital_outputs =
                    (self.digital_outputs & !0x3_0000) | (u64::from(*v & 3) << 16)
            }
            ("standard_analog_output_0", Value::Double(v)) => self.analog_outputs[0] = *v,
            ("standard_analog_output_1", Value::Double(v)) => self.analog_outputs[1] = *v,
            ("input_bit_registers0_to_31", Value::Uint32(v)) => {
                self.input_bits = (self.input_bits & !0xffff_ffff) | u128::from(*v)
            }
            ("input_bit_registers32_to_63", Value::Uint32(v)) => {
                self.input_bits =
                    (self.input_bits & !(0xffff_ffffu128 << 32)) | (u128::from(*v) << 32)
            }
            // Masks, output types and external force/torque are accepted and need no state here.
            ("speed_slider_mask", _)
            | ("standard_digital_output_mask", _)
            | ("configurable_digital_output_mask", _)
            | ("tool_digital_output_mask", _)
            | ("standard_analog_output_mask", _)
            | ("standard_analog_output_type", _) => {}
            ("external_force_torque", Value::Vector6d(w)) => self.external_wrench = *w,
            _ => return false,
        }
        true
    }

    /// The dashboard commands that take an argument (`load`, `popup`, `setUserRole`, …),
    /// matched on `lower` with the argument taken from `command` as sent.
    fn dashboard_with_argument(&mut self, command: &str, lower: &str) -> String {
        let argument = |prefix: &str| {
            lower
                .starts_with(prefix)
                .then(|| command[prefix.len()..].trim().to_string())
        };
        if let Some(file) = argument("load installation ") {
            // An installation is not a program: the loaded program stays.
            format!("Loading installation: {file}")
        } else if let Some(program) = argument("load ") {
            self.loaded_program = program.clone();
            format!("Loading program: {program}")
        } else if argument("popup ").is_some() {
            "showing popup".to_string()
        } else if argument("addtolog ").is_some() {
            "Added log message".to_string()
        } else if let Some(role) = argument("setuserrole ") {
            let upper = role.to_ascii_uppercase();
            if ["PROGRAMMER", "OPERATOR", "NONE", "LOCKED", "RESTRICTED"].contains(&upper.as_str())
            {
                self.user_role = upper;
                format!("Setting user role: {role}")
            } else {
                format!("Failed setting user role: {role}")
            }
        } else if let Some(mode) = argument("set operational mode ") {
            let upper = mode.to_ascii_uppercase();
            if upper == "MANUAL" || upper == "AUTOMATIC" {
                self.operational_mode = Some(upper.clone());
                format!("Operational mode {upper} is set")
            } else {
                format!("Failed to execute: set operational mode {mode}")
            }
        } else if argument("generate flight report ").is_some() {
            format!(
                "Flight Report generated with id: {}",
                1000 + self.ticks % 9000
            )
        } else if let Some(dir) = argument("generate support file ") {
            format!("Completed successfully: {dir}/ur_support_file.zip")
        } else {
            format!("could not understand: '{command}'")
        }
    }

    fn version_string(&self) -> String {
        let v = self.version;
        format!("{}.{}.{}.{}", v[0], v[1], v[2], v[3])
    }

    /// The dashboard's reply to one command line, and whether the connection closes after it.
    pub fn dashboard(&mut self, line: &str) -> (String, bool) {
        let command = line.trim();
        let lower = command.to_ascii_lowercase();
        let reply = match lower.as_str() {
            "power on" | "brake release" if self.safety_mode == SafetyMode::RobotEmergencyStop => {
                format!("Failed to execute: {lower}: the robot is in emergency stop")
            }
            "power on" => {
                if self.robot_mode == RobotMode::PowerOff {
                    self.robot_mode = RobotMode::Idle;
                }
                "Powering on".to_string()
            }
            "power off" => {
                self.robot_mode = RobotMode::PowerOff;
                self.program = ProgramState::Stopped;
                "Powering off".to_string()
            }
            "brake release" => {
                if self.robot_mode != RobotMode::PowerOff {
                    self.robot_mode = RobotMode::Running;
                }
                "Brake releasing".to_string()
            }
            "play" => {
                if self.robot_mode == RobotMode::Running && self.safety_mode == SafetyMode::Normal {
                    self.program = ProgramState::Playing;
                    "Starting program".to_string()
                } else {
                    "Failed to execute: play".to_string()
                }
            }
            "stop" => {
                self.program = ProgramState::Stopped;
                "Stopped".to_string()
            }
            "pause" => {
                if self.program == ProgramState::Playing {
                    self.program = ProgramState::Paused;
                }
                "Pausing program".to_string()
            }
            "robotmode" => format!("Robotmode: {}", self.robot_mode.name()),
            "safetymode" => format!("Safetymode: {}", self.safety_mode.name()),
            "safetystatus" => format!("Safetystatus: {}", self.safety_mode.name()),
            "programstate" => format!(
                "{} {}",
                self.program.name(),
                self.loaded_program.rsplit('/').next().unwrap_or("")
            ),
            "running" => format!("Program running: {}", self.program == ProgramState::Playing),
            "polyscopeversion" => format!("URSoftware {} (Dec 12 2026)", self.version_string()),
            "version" => self.version_string(),
            "get loaded program" => format!("Loaded program: {}", self.loaded_program),
            "is in remote control" => "true".to_string(),
            "get serial number" => "20235500001".to_string(),
            "get robot model" => self.model.name().trim_end_matches('e').to_ascii_uppercase(),
            "unlock protective stop" => {
                if self.safety_mode == SafetyMode::RobotEmergencyStop {
                    "Cannot unlock protective stop: the robot is in emergency stop".to_string()
                } else {
                    self.safety_mode = SafetyMode::Normal;
                    "Protective stop releasing".to_string()
                }
            }
            "close safety popup" => "closing safety popup".to_string(),
            "restart safety" if self.safety_mode == SafetyMode::RobotEmergencyStop => {
                "Cannot restart safety: release the emergency stop first".to_string()
            }
            "restart safety" => {
                self.safety_mode = SafetyMode::Normal;
                self.robot_mode = RobotMode::PowerOff;
                "Restarting safety".to_string()
            }
            "quit" => return ("Disconnected".to_string(), true),
            "shutdown" => return ("Shutting down".to_string(), true),
            "savelog" => "Log saved to disk".to_string(),
            "close popup" => "closing popup".to_string(),
            "isprogramsaved" => format!("true {}", self.loaded_program),
            "getuserrole" => self.user_role.clone(),
            "get operational mode" => self.operational_mode.clone().unwrap_or("NONE".into()),
            "clear operational mode" => {
                self.operational_mode = None;
                "No longer controlling the operational mode. Current operational mode: 'NONE'."
                    .to_string()
            }
            _ => self.dashboard_with_argument(command, &lower),
        };
        (reply, false)
    }
}

/// An output variable resolved once from its name, so that streaming does no string matching.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OutputVar {
    /// `timestamp`.
    Timestamp,
    /// `actual_q`, `target_q`.
    Q,
    /// `actual_qd`, `target_qd`.
    Qd,
    /// Six zeros (currents, torques, speeds, wrenches of a kinematic arm).
    Zeros6,
    /// `actual_TCP_pose`, `target_TCP_pose`: x, y, z and rotation vector.
    TcpPose,
    /// `joint_temperatures`.
    JointTemperatures,
    /// `actual_joint_voltage`.
    JointVoltage,
    /// `actual_digital_input_bits`.
    DigitalInputs,
    /// `actual_digital_output_bits`.
    DigitalOutputs,
    /// A constant double.
    Constant(f64),
    /// `actual_robot_voltage`.
    RobotVoltage,
    /// `robot_mode`.
    RobotMode,
    /// `joint_mode`.
    JointMode,
    /// `safety_mode`, `safety_status`.
    SafetyMode,
    /// `actual_tool_accelerometer`.
    Accelerometer,
    /// Three zeros.
    Zeros3,
    /// `elbow_position`.
    Elbow,
    /// `target_speed_fraction`, `speed_slider_fraction`.
    SpeedFraction,
    /// `standard_analog_output0/1`.
    AnalogOutput(usize),
    /// `runtime_state`.
    RuntimeState,
    /// `robot_status_bits`.
    RobotStatusBits,
    /// `safety_status_bits`.
    SafetyStatusBits,
    /// `output_bit_registers0_to_31`.
    OutputBitsLow,
    /// `output_bit_registers32_to_63`.
    OutputBitsHigh,
    /// `output_bit_register_N` (64–127).
    OutputBit(usize),
    /// `input_bit_registers0_to_31`.
    InputBitsLow,
    /// `input_bit_registers32_to_63`.
    InputBitsHigh,
    /// `output_int_register_N`.
    OutputInt(usize),
    /// `output_double_register_N`.
    OutputDouble(usize),
    /// `input_int_register_N` (read back).
    InputInt(usize),
    /// `input_double_register_N` (read back).
    InputDouble(usize),
    /// `input_bit_register_N` (read back).
    InputBit(usize),
    /// A constant INT32.
    ConstInt32(i32),
    /// A constant UINT32.
    ConstUint32(u32),
    /// A constant UINT8.
    ConstUint8(u8),
    /// A constant UINT64.
    ConstUint64(u64),
    /// `tcp_offset`: the TCP in tool0, x, y, z and rotation vector.
    TcpOffset,
    /// `target_gravity`: the gravity vector the controller uses, m/s² in base.
    Gravity,
    /// `control_step`: the control ticks since boot.
    ControlStep,
    /// `payload`, kg.
    Payload,
    /// `tool_output_voltage`, V.
    ToolVoltage,
    /// `actual_TCP_speed`, `target_TCP_speed`: the TCP's twist in base.
    TcpSpeed,
    /// `payload_cog`, m in tool0.
    PayloadCog,
    /// `payload_inertia`, kg·m².
    PayloadInertia,
    /// `actual_TCP_force`: the contact wrench about the TCP in base, less the F/T zero.
    TcpForce,
    /// `ft_raw_wrench`: the contact wrench before the zero.
    RawWrench,
    /// `tcp_force_scalar`: the norm of `actual_TCP_force`'s force, N.
    TcpForceScalar,
}

/// Resolves an output variable name, `None` for a name the controller does not have.
pub fn resolve(name: &str) -> Option<OutputVar> {
    use OutputVar::*;
    let reg = |prefix: &str| register_index(name, prefix);
    Some(match name {
        "timestamp" => Timestamp,
        "actual_q" | "target_q" => Q,
        "actual_qd" | "target_qd" => Qd,
        "target_qdd"
        | "target_current"
        | "target_moment"
        | "actual_current"
        | "actual_current_window"
        | "actual_current_as_torque"
        | "joint_control_output"
        | "actual_TCP_acceleration"
        | "target_TCP_acceleration"
        | "wrench_calc_from_currents"
        | "target_base_acceleration"
        | "target_base_wrench" => Zeros6,
        "actual_TCP_force" => TcpForce,
        "ft_raw_wrench" => RawWrench,
        "tcp_force_scalar" => TcpForceScalar,
        "payload_inertia" => PayloadInertia,
        "payload" => Payload,
        "tcp_offset" => TcpOffset,
        "actual_TCP_speed" | "target_TCP_speed" => TcpSpeed,
        "target_gravity" => Gravity,
        "control_step" => ControlStep,
        "actual_configurable_digital_input_bits" | "actual_configurable_digital_output_bits" => {
            ConstUint64(0)
        }
        "analog_io_types"
        | "tool_mode"
        | "tool_analog_input_types"
        | "euromap67_input_bits"
        | "euromap67_output_bits"
        | "script_control_line" => ConstUint32(0),
        "tool_output_voltage" => ToolVoltage,
        "encoder0_raw" | "encoder1_raw" | "time_scale_source" => ConstInt32(0),
        "tool_output_mode"
        | "tool_digital_output0_mode"
        | "tool_digital_output1_mode"
        | "tool_digital_output_mask"
        | "tool_digital_output" => ConstUint8(0),
        "target_execution_time" => Constant(0.1),
        "tool_temperature" => Constant(25.0),
        "tool_output_current"
        | "actual_robot_energy_consumed"
        | "actual_robot_braking_energy_dissipated"
        | "euromap67_24V_voltage"
        | "euromap67_24V_current"
        | "joint_position_deviation_ratio"
        | "collision_detection_ratio" => Constant(0.0),
        "actual_TCP_pose" | "target_TCP_pose" => TcpPose,
        "joint_temperatures" => JointTemperatures,
        "actual_joint_voltage" => JointVoltage,
        "actual_digital_input_bits" => DigitalInputs,
        "actual_digital_output_bits" => DigitalOutputs,
        "actual_execution_time" => Constant(0.1),
        "robot_mode" => RobotMode,
        "joint_mode" => JointMode,
        "safety_mode" | "safety_status" => SafetyMode,
        "actual_tool_accelerometer" => Accelerometer,
        "payload_cog" => PayloadCog,
        "elbow_velocity" => Zeros3,
        "elbow_position" => Elbow,
        "speed_scaling" | "target_speed_fraction" | "speed_slider_fraction" => SpeedFraction,
        "actual_momentum"
        | "actual_robot_current"
        | "standard_analog_input0"
        | "standard_analog_input1"
        | "io_current"
        | "tool_analog_input0"
        | "tool_analog_input1" => Constant(0.0),
        "actual_main_voltage" => Constant(48.0),
        "actual_robot_voltage" => RobotVoltage,
        "standard_analog_output0" => AnalogOutput(0),
        "standard_analog_output1" => AnalogOutput(1),
        "runtime_state" => RuntimeState,
        "robot_status_bits" => RobotStatusBits,
        "safety_status_bits" => SafetyStatusBits,
        "output_bit_registers0_to_31" => OutputBitsLow,
        "output_bit_registers32_to_63" => OutputBitsHigh,
        "input_bit_registers0_to_31" => InputBitsLow,
        "input_bit_registers32_to_63" => InputBitsHigh,
        _ => {
            if let Some(i) = reg("output_int_register_").filter(|i| *i < 48) {
                OutputInt(i)
            } else if let Some(i) = reg("output_double_register_").filter(|i| *i < 48) {
                OutputDouble(i)
            } else if let Some(i) = reg("input_int_register_").filter(|i| *i < 48) {
                InputInt(i)
            } else if let Some(i) = reg("input_double_register_").filter(|i| *i < 48) {
                InputDouble(i)
            } else if let Some(i) = reg("input_bit_register_").filter(|i| (64..128).contains(i)) {
                InputBit(i)
            } else if let Some(i) = reg("output_bit_register_").filter(|i| (64..128).contains(i)) {
                OutputBit(i)
            } else {
                return None;
            }
        }
    })
}

/// An RTDE output recipe: the variables, and how many packages go out per control tick.
#[derive(Clone, Debug)]
pub(crate) struct Output {
    pub(crate) vars: Vec<OutputVar>,
    /// Published packages per control tick (1 at the full rate, 0.5 every other tick).
    pub(crate) per_tick: f64,
}

impl Output {
    /// Whether the package of control tick `tick` goes out.
    pub(crate) fn selects(&self, tick: u64) -> bool {
        let count = |n: u64| (n as f64 * self.per_tick + 1e-9).floor();
        count(tick) > count(tick.saturating_sub(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use urdraw_ur::rtde::{DataType, Direction};

    /// Every output variable URCL (c5d1e26, `rtde/data_package.cpp`) knows, with UR's type —
    /// the registers aside: the controller has it, announces that type, and sends a value
    /// of that type.
    #[test]
    fn every_output_variable_of_urs_table_has_its_type() {
        use DataType::*;
        let state = ControllerState::new(
            DhModel::ur5(),
            urdraw_kin::model::tool0_from_pen(),
            JointVector::zeros(),
            [5, 11, 1, 0],
        );
        let table = [
            ("timestamp", Double),
            ("target_q", Vector6d),
            ("target_qd", Vector6d),
            ("target_qdd", Vector6d),
            ("target_current", Vector6d),
            ("target_moment", Vector6d),
            ("actual_q", Vector6d),
            ("actual_qd", Vector6d),
            ("actual_current", Vector6d),
            ("actual_current_window", Vector6d),
            ("actual_current_as_torque", Vector6d),
            ("joint_control_output", Vector6d),
            ("actual_TCP_pose", Vector6d),
            ("actual_TCP_speed", Vector6d),
            ("actual_TCP_force", Vector6d),
            ("target_TCP_pose", Vector6d),
            ("target_TCP_speed", Vector6d),
            ("tcp_offset", Vector6d),
            ("actual_TCP_acceleration", Vector6d),
            ("target_TCP_acceleration", Vector6d),
            ("actual_digital_input_bits", Uint64),
            ("actual_configurable_digital_input_bits", Uint64),
            ("joint_temperatures", Vector6d),
            ("actual_execution_time", Double),
            ("target_execution_time", Double),
            ("robot_mode", Int32),
            ("joint_mode", Vector6Int32),
            ("safety_mode", Int32),
            ("safety_status", Int32),
            ("actual_tool_accelerometer", Vector3d),
            ("speed_scaling", Double),
            ("target_speed_fraction", Double),
            ("actual_momentum", Double),
            ("actual_main_voltage", Double),
            ("actual_robot_voltage", Double),
            ("actual_robot_current", Double),
            ("actual_joint_voltage", Vector6d),
            ("actual_digital_output_bits", Uint64),
            ("actual_configurable_digital_output_bits", Uint64),
            ("runtime_state", Uint32),
            ("elbow_position", Vector3d),
            ("elbow_velocity", Vector3d),
            ("robot_status_bits", Uint32),
            ("safety_status_bits", Uint32),
            ("analog_io_types", Uint32),
            ("standard_analog_input0", Double),
            ("standard_analog_input1", Double),
            ("standard_analog_output0", Double),
            ("standard_analog_output1", Double),
            ("io_current", Double),
            ("output_bit_registers0_to_31", Uint32),
            ("output_bit_registers32_to_63", Uint32),
            ("actual_robot_energy_consumed", Double),
            ("actual_robot_braking_energy_dissipated", Double),
            ("encoder0_raw", Int32),
            ("encoder1_raw", Int32),
            ("euromap67_input_bits", Uint32),
            ("euromap67_output_bits", Uint32),
            ("euromap67_24V_voltage", Double),
            ("euromap67_24V_current", Double),
            ("tool_mode", Uint32),
            ("tool_analog_input_types", Uint32),
            ("tool_analog_input0", Double),
            ("tool_analog_input1", Double),
            ("tool_output_voltage", Int32),
            ("tool_output_current", Double),
            ("tool_temperature", Double),
            ("tool_output_mode", Uint8),
            ("tool_digital_output0_mode", Uint8),
            ("tool_digital_output1_mode", Uint8),
            ("tcp_force_scalar", Double),
            ("joint_position_deviation_ratio", Double),
            ("collision_detection_ratio", Double),
            ("ft_raw_wrench", Vector6d),
            ("wrench_calc_from_currents", Vector6d),
            ("payload", Double),
            ("payload_cog", Vector3d),
            ("payload_inertia", Vector6d),
            ("script_control_line", Uint32),
            ("time_scale_source", Int32),
            ("target_gravity", Vector3d),
            ("target_base_acceleration", Vector6d),
            ("control_step", Uint64),
            ("target_base_wrench", Vector6d),
            ("tool_digital_output_mask", Uint8),
            ("tool_digital_output", Uint8),
        ];
        let mut wrong = Vec::new();
        for (name, t) in table {
            let announced = urdraw_ur::rtde::variable_type(name, Direction::Output);
            let sent = resolve(name).map(|v| state.values(&[v])[0].data_type());
            if announced != Some(t) || sent != Some(t) {
                wrong.push(format!(
                    "{name}: UR {t:?}, announced {announced:?}, sent {sent:?}"
                ));
            }
        }
        assert!(wrong.is_empty(), "{wrong:#?}");
    }
}
