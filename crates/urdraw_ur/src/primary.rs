//! The primary/secondary interfaces (30001/30002) and the realtime interface (30003) as
//! codecs: the packages a controller sends, encoded, and decoded back (what a client needs:
//! version, robot mode, joints, kinematics). Big-endian throughout. Decoders never panic.

/// Top-level package types.
pub mod kind {
    /// ROBOT_STATE.
    pub const ROBOT_STATE: u8 = 16;
    /// ROBOT_MESSAGE.
    pub const ROBOT_MESSAGE: u8 = 20;
}

/// ROBOT_STATE sub-package types.
pub mod sub {
    /// RobotModeData.
    pub const ROBOT_MODE_DATA: u8 = 0;
    /// JointData.
    pub const JOINT_DATA: u8 = 1;
    /// CartesianInfo.
    pub const CARTESIAN_INFO: u8 = 4;
    /// KinematicsInfo.
    pub const KINEMATICS_INFO: u8 = 5;
    /// ToolData.
    pub const TOOL_DATA: u8 = 2;
    /// MasterboardData.
    pub const MASTERBOARD_DATA: u8 = 3;
    /// ConfigurationData.
    pub const CONFIGURATION_DATA: u8 = 6;
}

/// ROBOT_MESSAGE types.
pub mod message {
    /// Text.
    pub const TEXT: u8 = 0;
    /// The version message, sent first.
    pub const VERSION: u8 = 3;
    /// KEY (PROGRAM_XXX_STARTED / _STOPPED).
    pub const KEY: u8 = 7;
    /// Runtime exception (line, column, text).
    pub const RUNTIME_EXCEPTION: u8 = 10;
}

/// What the robot-state package reports.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotStateData {
    /// Controller time, ms.
    pub timestamp_ms: u64,
    /// Powered on.
    pub power_on: bool,
    /// Protective stop active.
    pub protective_stopped: bool,
    /// Emergency stop active.
    pub emergency_stopped: bool,
    /// A program is running.
    pub program_running: bool,
    /// A program is paused.
    pub program_paused: bool,
    /// RTDE-style robot mode code.
    pub robot_mode: i8,
    /// Speed scaling.
    pub speed_scaling: f64,
    /// Actual joints, rad.
    pub q_actual: [f64; 6],
    /// Target joints, rad.
    pub q_target: [f64; 6],
    /// Joint speeds, rad/s.
    pub qd_actual: [f64; 6],
    /// TCP pose: x, y, z, rotation vector.
    pub tcp_pose: [f64; 6],
    /// TCP offset: x, y, z, rotation vector.
    pub tcp_offset: [f64; 6],
    /// The controller's (calibrated) D-H table.
    pub dh: DhTable,
    /// Joint position limits (min, max), rad, and motion limits (speed rad/s, acceleration
    /// rad/s²), for ConfigurationData.
    pub joint_limits: [(f64, f64, f64, f64); 6],
    /// UR's robot type (UR3 1, UR5 2, UR10 3, …) for ConfigurationData.
    pub robot_type: i32,
    /// Safety mode code (1 normal, 3 protective stop, 7 robot emergency stop), for
    /// MasterboardData.
    pub safety_mode: u8,
    /// Standard digital outputs (bits 0–7) and configurable ones (8–15).
    pub digital_outputs: u32,
    /// Standard analog outputs.
    pub analog_outputs: [f64; 2],
    /// The tool connector's output voltage, V (0, 12 or 24).
    pub tool_output_voltage_v: u8,
}

/// A D-H table as the KinematicsInfo sub-package carries it (on the wire: the six joint
/// offsets, then `a`, `d` and `alpha`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhTable {
    /// Link lengths `a`, m.
    pub a_m: [f64; 6],
    /// Link offsets `d`, m.
    pub d_m: [f64; 6],
    /// Link twists `alpha`, rad.
    pub alpha_rad: [f64; 6],
    /// Joint offsets `theta`, rad.
    pub theta_offset_rad: [f64; 6],
}

impl DhTable {
    /// The four rows in wire order: theta, a, d, alpha.
    fn wire_rows(&self) -> [&[f64; 6]; 4] {
        [
            &self.theta_offset_rad,
            &self.a_m,
            &self.d_m,
            &self.alpha_rad,
        ]
    }
}

fn push_f64s(out: &mut Vec<u8>, values: &[f64]) {
    for v in values {
        out.extend(v.to_be_bytes());
    }
}

/// A package or sub-package: its 4-byte big-endian length (header included), its kind, its
/// body. Packages and sub-packages frame the same way.
fn package(kind: u8, body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len() + 5);
    out.extend(((body.len() + 5) as u32).to_be_bytes());
    out.push(kind);
    out.extend(body);
    out
}

/// The ROBOT_STATE package: RobotModeData (47 B), JointData (251 B), CartesianInfo (101 B),
/// KinematicsInfo (225 B).
pub fn encode_robot_state(s: &RobotStateData) -> Vec<u8> {
    let mut body = Vec::new();
    let mut mode = Vec::new();
    mode.extend(s.timestamp_ms.to_be_bytes());
    for b in [
        true,
        true,
        s.power_on,
        s.emergency_stopped,
        s.protective_stopped,
        s.program_running,
        s.program_paused,
    ] {
        mode.push(u8::from(b));
    }
    mode.push(s.robot_mode as u8);
    mode.push(0); // control mode: position
    push_f64s(&mut mode, &[1.0, s.speed_scaling, 1.0]);
    mode.push(0);
    body.extend(package(sub::ROBOT_MODE_DATA, &mode));
    let mut joints = Vec::new();
    for i in 0..6 {
        push_f64s(&mut joints, &[s.q_actual[i], s.q_target[i], s.qd_actual[i]]);
        for f in [0.0f32, 48.0, 25.0, 30.0] {
            joints.extend(f.to_be_bytes());
        }
        joints.push(253); // running
    }
    body.extend(package(sub::JOINT_DATA, &joints));
    let mut cart = Vec::new();
    push_f64s(&mut cart, &s.tcp_pose);
    push_f64s(&mut cart, &s.tcp_offset);
    body.extend(package(sub::CARTESIAN_INFO, &cart));
    let mut kin = Vec::new();
    for _ in 0..6 {
        kin.extend(0u32.to_be_bytes());
    }
    for row in s.dh.wire_rows() {
        push_f64s(&mut kin, row);
    }
    kin.extend(1u32.to_be_bytes()); // calibrated
    body.extend(package(sub::KINEMATICS_INFO, &kin));
    body.extend(package(sub::TOOL_DATA, &tool(s)));
    body.extend(package(sub::MASTERBOARD_DATA, &masterboard(s)));
    body.extend(package(sub::CONFIGURATION_DATA, &configuration(s)));
    package(kind::ROBOT_STATE, &body)
}

/// ToolData: the tool connector's analog inputs, supply and temperature.
fn tool(s: &RobotStateData) -> Vec<u8> {
    let mut t = vec![0u8, 0]; // analog input ranges 2 and 3
    push_f64s(&mut t, &[0.0, 0.0]); // analog inputs 2 and 3
    let supply = if s.power_on { 48.0f32 } else { 0.0 };
    t.extend(supply.to_be_bytes());
    t.push(s.tool_output_voltage_v);
    for f in [0.0f32, 25.0] {
        t.extend(f.to_be_bytes()); // current, temperature
    }
    t.push(253); // tool mode: running
    t
}

/// MasterboardData (e-Series layout, no Euromap67 interface).
fn masterboard(s: &RobotStateData) -> Vec<u8> {
    let mut m = Vec::new();
    m.extend(0u32.to_be_bytes()); // digital inputs
    m.extend(s.digital_outputs.to_be_bytes());
    m.extend([0u8, 0]); // analog input ranges
    push_f64s(&mut m, &[0.0, 0.0]); // analog inputs
    m.extend([0u8, 0]); // analog output domains: current
    push_f64s(&mut m, &s.analog_outputs);
    let (voltage, current) = if s.power_on {
        (48.0f32, 0.5f32)
    } else {
        (0.0, 0.0)
    };
    for f in [35.0f32, voltage, current, 0.0] {
        m.extend(f.to_be_bytes()); // board temperature, 48 V, robot current, I/O current
    }
    m.push(s.safety_mode);
    m.push(0); // not in reduced mode
    m.push(0); // no Euromap67 interface
    m.extend(0u32.to_be_bytes()); // reserved
    m.push(0); // operational mode selector input
    m.push(0); // three-position enabling device input
    m.push(0); // reserved
    m
}

/// ConfigurationData: joint limits, the movej/movel defaults, the D-H table, the robot type.
fn configuration(s: &RobotStateData) -> Vec<u8> {
    let mut c = Vec::new();
    for (min, max, _, _) in s.joint_limits {
        push_f64s(&mut c, &[min, max]);
    }
    for (_, _, speed, acceleration) in s.joint_limits {
        push_f64s(&mut c, &[speed, acceleration]);
    }
    // movej's v and a, movel's v and a; the equivalent radius.
    push_f64s(&mut c, &[1.05, 1.4, 0.25, 1.2, 0.0]);
    push_f64s(&mut c, &s.dh.a_m);
    push_f64s(&mut c, &s.dh.d_m);
    push_f64s(&mut c, &s.dh.alpha_rad);
    push_f64s(&mut c, &s.dh.theta_offset_rad);
    for v in [3i32, 5, s.robot_type, 0] {
        c.extend(v.to_be_bytes()); // masterboard version, controller box (e-Series), type, subtype
    }
    c.extend([0u8; 4]); // reserved
    c
}

fn robot_message(timestamp_ms: u64, message_type: u8, payload: &[u8]) -> Vec<u8> {
    let mut body = Vec::new();
    body.extend(timestamp_ms.to_be_bytes());
    body.push(0xfe_u8); // source: controller (-2)
    body.push(message_type);
    body.extend(payload);
    package(kind::ROBOT_MESSAGE, &body)
}

/// The VERSION message a controller sends first.
pub fn encode_version(timestamp_ms: u64, version: [u32; 4]) -> Vec<u8> {
    let mut p = Vec::new();
    let name = b"URControl";
    p.push(name.len() as u8);
    p.extend(name);
    p.push(version[0] as u8);
    p.push(version[1] as u8);
    p.extend((version[2] as i32).to_be_bytes());
    p.extend((version[3] as i32).to_be_bytes());
    p.extend(b"12-12-2026, 00:00:00");
    robot_message(timestamp_ms, message::VERSION, &p)
}

/// A KEY message (`PROGRAM_XXX_STARTED` / `PROGRAM_XXX_STOPPED` with the program's name).
pub fn encode_key(timestamp_ms: u64, title: &str, text: &str) -> Vec<u8> {
    let mut p = Vec::new();
    p.extend(0i32.to_be_bytes());
    p.extend(0i32.to_be_bytes());
    let t = &title.as_bytes()[..title.len().min(255)];
    p.push(t.len() as u8);
    p.extend(t);
    p.extend(text.as_bytes());
    robot_message(timestamp_ms, message::KEY, &p)
}

/// A runtime exception at `line`, `column`.
pub fn encode_runtime_exception(timestamp_ms: u64, line: i32, column: i32, text: &str) -> Vec<u8> {
    let mut p = Vec::new();
    p.extend(line.to_be_bytes());
    p.extend(column.to_be_bytes());
    p.extend(text.as_bytes());
    robot_message(timestamp_ms, message::RUNTIME_EXCEPTION, &p)
}

/// A text message (`textmsg`).
pub fn encode_text(timestamp_ms: u64, text: &str) -> Vec<u8> {
    robot_message(timestamp_ms, message::TEXT, text.as_bytes())
}

/// A decoded primary package (what a client uses of it).
#[derive(Clone, Debug, PartialEq)]
pub enum Primary {
    /// VERSION: major, minor, bugfix, build.
    Version([u32; 4]),
    /// ROBOT_STATE, with the sub-packages found.
    RobotState {
        /// Robot mode code, when RobotModeData was present.
        robot_mode: Option<i8>,
        /// Actual joints, when JointData was present.
        q_actual: Option<[f64; 6]>,
        /// The D-H table, when KinematicsInfo was present.
        dh: Option<Box<DhTable>>,
    },
    /// KEY: title and text.
    Key(String, String),
    /// RUNTIME_EXCEPTION: line, column, text.
    RuntimeException(i32, i32, String),
    /// TEXT.
    Text(String),
    /// Any other package type (skipped).
    Other(u8),
}

fn be_f64(b: &[u8], at: usize) -> Option<f64> {
    Some(f64::from_be_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

fn be_i32(b: &[u8], at: usize) -> Option<i32> {
    Some(i32::from_be_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// The length of the primary package at the front of `bytes`, once its header has arrived.
pub fn frame_size(bytes: &[u8]) -> Option<Result<usize, String>> {
    let n = be_i32(bytes, 0)?;
    Some(if !(5..=1 << 20).contains(&n) {
        Err(format!("primary package length {n} is out of range"))
    } else {
        Ok(n as usize)
    })
}

/// Removes the first complete package from a receive buffer: `Ok(None)` until one has fully
/// arrived, an error when its length is out of range (nothing after it can be trusted).
pub fn take_package(buffer: &mut Vec<u8>) -> Result<Option<Vec<u8>>, String> {
    match frame_size(buffer) {
        Some(Ok(size)) if buffer.len() >= size => Ok(Some(buffer.drain(..size).collect())),
        Some(Err(e)) => Err(e),
        _ => Ok(None),
    }
}

/// Decodes one complete primary package; `None` for malformed bytes.
pub fn decode(bytes: &[u8]) -> Option<Primary> {
    let size = frame_size(bytes)?.ok()?;
    let body = bytes.get(5..size)?;
    match *bytes.get(4)? {
        kind::ROBOT_STATE => {
            let (mut robot_mode, mut q_actual, mut dh) = (None, None, None);
            let mut at = 0;
            while at + 5 <= body.len() {
                let len = u32::from_be_bytes(body.get(at..at + 4)?.try_into().ok()?) as usize;
                let kind = body[at + 4];
                let data = body.get(at + 5..at + len.max(5))?;
                match kind {
                    sub::ROBOT_MODE_DATA => robot_mode = data.get(15).map(|b| *b as i8),
                    sub::JOINT_DATA if data.len() >= 246 => {
                        q_actual = Some(std::array::from_fn(|i| {
                            be_f64(data, 41 * i).unwrap_or(f64::NAN)
                        }))
                    }
                    sub::KINEMATICS_INFO if data.len() >= 24 + 192 => {
                        let row = |r: usize| -> [f64; 6] {
                            std::array::from_fn(|c| {
                                be_f64(data, 24 + 48 * r + 8 * c).unwrap_or(f64::NAN)
                            })
                        };
                        dh = Some(Box::new(DhTable {
                            theta_offset_rad: row(0),
                            a_m: row(1),
                            d_m: row(2),
                            alpha_rad: row(3),
                        }))
                    }
                    _ => {}
                }
                at += len.max(5);
            }
            Some(Primary::RobotState {
                robot_mode,
                q_actual,
                dh,
            })
        }
        kind::ROBOT_MESSAGE => {
            let message_type = *body.get(9)?;
            let p = body.get(10..)?;
            Some(match message_type {
                message::VERSION => {
                    let n = usize::from(*p.first()?);
                    let at = 1 + n;
                    Primary::Version([
                        u32::from(*p.get(at)?),
                        u32::from(*p.get(at + 1)?),
                        be_i32(p, at + 2)? as u32,
                        be_i32(p, at + 6)? as u32,
                    ])
                }
                message::KEY => {
                    let n = usize::from(*p.get(8)?);
                    let title = String::from_utf8_lossy(p.get(9..9 + n)?).into_owned();
                    let text = String::from_utf8_lossy(p.get(9 + n..)?).into_owned();
                    Primary::Key(title, text)
                }
                message::RUNTIME_EXCEPTION => Primary::RuntimeException(
                    be_i32(p, 0)?,
                    be_i32(p, 4)?,
                    String::from_utf8_lossy(p.get(8..)?).into_owned(),
                ),
                message::TEXT => Primary::Text(String::from_utf8_lossy(p).into_owned()),
                other => Primary::Other(other),
            })
        }
        other => Some(Primary::Other(other)),
    }
}

/// Realtime package size (RealTime 5.9): 4 + 139 doubles.
pub const REALTIME_SIZE: usize = 1116;

/// The 1,116-byte realtime package.
pub fn encode_realtime(
    time_secs: f64,
    q: &[f64; 6],
    qd: &[f64; 6],
    tcp_pose: &[f64; 6],
    robot_mode: f64,
    safety_mode: f64,
    program_state: f64,
) -> Vec<u8> {
    let mut v: Vec<f64> = Vec::with_capacity(139);
    v.push(time_secs);
    v.extend(q); // q_target
    v.extend(qd); // qd_target
    v.extend([0.0; 6]); // qdd_target
    v.extend([0.0; 6]); // I_target
    v.extend([0.0; 6]); // M_target
    v.extend(q); // q_actual
    v.extend(qd); // qd_actual
    v.extend([0.0; 6]); // I_actual
    v.extend([0.0; 6]); // I_control
    v.extend(tcp_pose); // tool_vector_actual
    v.extend([0.0; 6]); // TCP_speed_actual
    v.extend([0.0; 6]); // TCP_force
    v.extend(tcp_pose); // tool_vector_target
    v.extend([0.0; 6]); // TCP_speed_target
    v.push(0.0); // digital_input_bits
    v.extend([25.0; 6]); // motor temperatures
    v.push(time_secs); // controller_timer
    v.push(0.0); // test_value
    v.push(robot_mode);
    v.extend([253.0; 6]); // joint modes
    v.push(safety_mode);
    v.extend([0.0; 6]);
    v.extend([0.0, 0.0, -9.81]); // tool accelerometer
    v.extend([0.0; 6]);
    v.push(1.0); // speed scaling
    v.push(0.0); // linear momentum norm
    v.extend([0.0; 2]);
    v.extend([48.0, 48.0, 0.0]); // V_main, V_robot, I_robot
    v.extend([48.0; 6]); // V_actual
    v.push(0.0); // digital outputs
    v.push(program_state);
    v.extend([0.0; 3]); // elbow position
    v.extend([0.0; 3]); // elbow velocity
    v.push(1.0); // safety status
    let mut out = Vec::with_capacity(REALTIME_SIZE);
    out.extend((REALTIME_SIZE as i32).to_be_bytes());
    push_f64s(&mut out, &v);
    out
}

/// `q_actual` of a realtime package.
pub fn decode_realtime_q(bytes: &[u8]) -> Option<[f64; 6]> {
    if be_i32(bytes, 0)? as usize != REALTIME_SIZE || bytes.len() < REALTIME_SIZE {
        return None;
    }
    // q_actual follows time and five 6-vectors: double index 31.
    Some(std::array::from_fn(|i| {
        be_f64(bytes, 4 + 8 * (31 + i)).unwrap_or(f64::NAN)
    }))
}
