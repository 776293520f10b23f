//! RTDE (port 30004) as a codec for both sides, no network code: framing, the packages of
//! protocol version 2, UR's data types, and UR's type for every variable name urdraw knows.
//!
//! Framing: `uint16 size` (including the 3-byte header), `uint8 type`, payload; everything is
//! big-endian. A decoder never panics: truncated, oversized or malformed input is an
//! [`RtdeError`].

use std::fmt;

/// The largest package a peer may send (a `uint16` size), bytes.
pub const MAX_PACKAGE: usize = u16::MAX as usize;
/// The longest list of variable names a setup may carry, bytes (UR's limit).
pub const MAX_NAMES: usize = 2048;

/// Package types.
pub mod kind {
    /// `V`: request protocol version.
    pub const REQUEST_PROTOCOL_VERSION: u8 = b'V';
    /// `v`: get URControl version.
    pub const GET_URCONTROL_VERSION: u8 = b'v';
    /// `M`: text message.
    pub const TEXT_MESSAGE: u8 = b'M';
    /// `U`: data package.
    pub const DATA_PACKAGE: u8 = b'U';
    /// `O`: set up outputs.
    pub const SETUP_OUTPUTS: u8 = b'O';
    /// `I`: set up inputs.
    pub const SETUP_INPUTS: u8 = b'I';
    /// `S`: start.
    pub const START: u8 = b'S';
    /// `P`: pause.
    pub const PAUSE: u8 = b'P';
}

/// Why bytes are not an RTDE package.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RtdeError {
    /// Fewer bytes than the header or the declared size.
    #[error("truncated package: need {need} bytes, have {have}")]
    Truncated {
        /// Bytes needed.
        need: usize,
        /// Bytes present.
        have: usize,
    },
    /// A size field below the 3-byte header.
    #[error("package size {size} is smaller than its 3-byte header")]
    BadSize {
        /// The declared size.
        size: usize,
    },
    /// A payload that does not fit its package type.
    #[error("malformed {kind:?} package: {message}")]
    Malformed {
        /// The package type as a character.
        kind: char,
        /// What is wrong.
        message: String,
    },
    /// An unknown package type.
    #[error("unknown package type {0:#04x}")]
    UnknownType(u8),
}

/// UR's RTDE data types.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DataType {
    /// 1 byte, 0 false.
    Bool,
    /// 1 byte.
    Uint8,
    /// 4 bytes.
    Uint32,
    /// 8 bytes.
    Uint64,
    /// 4 bytes, two's complement.
    Int32,
    /// 8 bytes IEEE 754.
    Double,
    /// 3 doubles.
    Vector3d,
    /// 6 doubles.
    Vector6d,
    /// 6 int32.
    Vector6Int32,
    /// 6 uint32.
    Vector6Uint32,
}

impl DataType {
    /// The type string of a setup reply.
    pub fn name(self) -> &'static str {
        match self {
            DataType::Bool => "BOOL",
            DataType::Uint8 => "UINT8",
            DataType::Uint32 => "UINT32",
            DataType::Uint64 => "UINT64",
            DataType::Int32 => "INT32",
            DataType::Double => "DOUBLE",
            DataType::Vector3d => "VECTOR3D",
            DataType::Vector6d => "VECTOR6D",
            DataType::Vector6Int32 => "VECTOR6INT32",
            DataType::Vector6Uint32 => "VECTOR6UINT32",
        }
    }
    /// Parses a type string.
    pub fn parse(name: &str) -> Option<DataType> {
        [
            DataType::Bool,
            DataType::Uint8,
            DataType::Uint32,
            DataType::Uint64,
            DataType::Int32,
            DataType::Double,
            DataType::Vector3d,
            DataType::Vector6d,
            DataType::Vector6Int32,
            DataType::Vector6Uint32,
        ]
        .into_iter()
        .find(|t| t.name() == name)
    }
    /// Encoded size, bytes.
    pub fn size(self) -> usize {
        match self {
            DataType::Bool | DataType::Uint8 => 1,
            DataType::Uint32 | DataType::Int32 => 4,
            DataType::Uint64 | DataType::Double => 8,
            DataType::Vector3d | DataType::Vector6Int32 | DataType::Vector6Uint32 => 24,
            DataType::Vector6d => 48,
        }
    }
}

/// One value of a data package.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// BOOL.
    Bool(bool),
    /// UINT8.
    Uint8(u8),
    /// UINT32.
    Uint32(u32),
    /// UINT64.
    Uint64(u64),
    /// INT32.
    Int32(i32),
    /// DOUBLE.
    Double(f64),
    /// VECTOR3D.
    Vector3d([f64; 3]),
    /// VECTOR6D.
    Vector6d([f64; 6]),
    /// VECTOR6INT32.
    Vector6Int32([i32; 6]),
    /// VECTOR6UINT32.
    Vector6Uint32([u32; 6]),
}

impl Value {
    /// The value's type.
    pub fn data_type(&self) -> DataType {
        match self {
            Value::Bool(_) => DataType::Bool,
            Value::Uint8(_) => DataType::Uint8,
            Value::Uint32(_) => DataType::Uint32,
            Value::Uint64(_) => DataType::Uint64,
            Value::Int32(_) => DataType::Int32,
            Value::Double(_) => DataType::Double,
            Value::Vector3d(_) => DataType::Vector3d,
            Value::Vector6d(_) => DataType::Vector6d,
            Value::Vector6Int32(_) => DataType::Vector6Int32,
            Value::Vector6Uint32(_) => DataType::Vector6Uint32,
        }
    }

    /// Appends the big-endian encoding.
    pub fn encode(&self, out: &mut Vec<u8>) {
        match self {
            Value::Bool(b) => out.push(u8::from(*b)),
            Value::Uint8(v) => out.push(*v),
            Value::Uint32(v) => out.extend(v.to_be_bytes()),
            Value::Uint64(v) => out.extend(v.to_be_bytes()),
            Value::Int32(v) => out.extend(v.to_be_bytes()),
            Value::Double(v) => out.extend(v.to_be_bytes()),
            Value::Vector3d(v) => v.iter().for_each(|x| out.extend(x.to_be_bytes())),
            Value::Vector6d(v) => v.iter().for_each(|x| out.extend(x.to_be_bytes())),
            Value::Vector6Int32(v) => v.iter().for_each(|x| out.extend(x.to_be_bytes())),
            Value::Vector6Uint32(v) => v.iter().for_each(|x| out.extend(x.to_be_bytes())),
        }
    }

    /// Decodes one value of `data_type` from the front of `bytes`.
    pub fn decode(data_type: DataType, bytes: &[u8]) -> Option<Value> {
        let b = bytes.get(..data_type.size())?;
        let u32_at = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        let f64_at = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&b[i..i + 8]);
            f64::from_be_bytes(a)
        };
        Some(match data_type {
            DataType::Bool => Value::Bool(b[0] != 0),
            DataType::Uint8 => Value::Uint8(b[0]),
            DataType::Uint32 => Value::Uint32(u32_at(0)),
            DataType::Uint64 => {
                let mut a = [0u8; 8];
                a.copy_from_slice(b);
                Value::Uint64(u64::from_be_bytes(a))
            }
            DataType::Int32 => Value::Int32(u32_at(0) as i32),
            DataType::Double => Value::Double(f64_at(0)),
            DataType::Vector3d => Value::Vector3d(std::array::from_fn(|k| f64_at(8 * k))),
            DataType::Vector6d => Value::Vector6d(std::array::from_fn(|k| f64_at(8 * k))),
            DataType::Vector6Int32 => {
                Value::Vector6Int32(std::array::from_fn(|k| u32_at(4 * k) as i32))
            }
            DataType::Vector6Uint32 => Value::Vector6Uint32(std::array::from_fn(|k| u32_at(4 * k))),
        })
    }
}

/// Whether a variable is read (controller → client) or written (client → controller).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// An output the controller streams.
    Output,
    /// An input a client writes.
    Input,
}

/// `N` of a register variable `PREFIXN` (`input_int_register_24` → 24), `None` otherwise.
pub fn register_index(name: &str, prefix: &str) -> Option<usize> {
    name.strip_prefix(prefix)?.parse().ok()
}

/// UR's type for an RTDE variable name (RTDE guide tables), `None` for a name UR does not
/// have in that direction. Inputs can also be read back as outputs.
pub fn variable_type(name: &str, direction: Direction) -> Option<DataType> {
    use DataType::*;
    let input = match name {
        "speed_slider_mask" | "input_bit_registers0_to_31" | "input_bit_registers32_to_63" => {
            Some(Uint32)
        }
        "speed_slider_fraction" | "standard_analog_output_0" | "standard_analog_output_1" => {
            Some(Double)
        }
        "standard_digital_output_mask"
        | "standard_digital_output"
        | "configurable_digital_output_mask"
        | "configurable_digital_output"
        | "tool_digital_output_mask"
        | "tool_digital_output"
        | "standard_analog_output_mask"
        | "standard_analog_output_type" => Some(Uint8),
        "external_force_torque" => Some(Vector6d),
        _ => {
            if register_index(name, "input_int_register_").is_some_and(|i| i < 48) {
                Some(Int32)
            } else if register_index(name, "input_double_register_").is_some_and(|i| i < 48) {
                Some(Double)
            } else if register_index(name, "input_bit_register_")
                .is_some_and(|i| (64..128).contains(&i))
            {
                Some(Bool)
            } else {
                None
            }
        }
    };
    if direction == Direction::Input {
        return input;
    }
    let output = match name {
        "timestamp"
        | "actual_execution_time"
        | "speed_scaling"
        | "target_speed_fraction"
        | "actual_momentum"
        | "actual_main_voltage"
        | "actual_robot_voltage"
        | "actual_robot_current"
        | "standard_analog_input0"
        | "standard_analog_input1"
        | "standard_analog_output0"
        | "standard_analog_output1"
        | "payload"
        | "io_current"
        | "tool_analog_input0"
        | "tool_analog_input1"
        | "target_execution_time"
        | "tool_output_current"
        | "tool_temperature"
        | "actual_robot_energy_consumed"
        | "actual_robot_braking_energy_dissipated"
        | "euromap67_24V_voltage"
        | "euromap67_24V_current"
        | "tcp_force_scalar"
        | "joint_position_deviation_ratio"
        | "collision_detection_ratio" => Some(Double),
        "tool_output_voltage" | "encoder0_raw" | "encoder1_raw" | "time_scale_source" => {
            Some(Int32)
        }
        "analog_io_types"
        | "tool_mode"
        | "tool_analog_input_types"
        | "euromap67_input_bits"
        | "euromap67_output_bits"
        | "script_control_line" => Some(Uint32),
        "tool_output_mode"
        | "tool_digital_output0_mode"
        | "tool_digital_output1_mode"
        | "tool_digital_output_mask"
        | "tool_digital_output" => Some(Uint8),
        "actual_configurable_digital_input_bits"
        | "actual_configurable_digital_output_bits"
        | "control_step" => Some(Uint64),
        "target_gravity" => Some(Vector3d),
        "actual_current_window"
        | "actual_TCP_acceleration"
        | "target_TCP_acceleration"
        | "tcp_offset"
        | "wrench_calc_from_currents"
        | "target_base_acceleration"
        | "target_base_wrench" => Some(Vector6d),
        "target_q"
        | "target_qd"
        | "target_qdd"
        | "target_current"
        | "target_moment"
        | "actual_q"
        | "actual_qd"
        | "actual_current"
        | "actual_current_as_torque"
        | "joint_control_output"
        | "actual_TCP_pose"
        | "actual_TCP_speed"
        | "actual_TCP_force"
        | "target_TCP_pose"
        | "target_TCP_speed"
        | "joint_temperatures"
        | "actual_joint_voltage"
        | "ft_raw_wrench"
        | "payload_inertia" => Some(Vector6d),
        "actual_digital_input_bits" | "actual_digital_output_bits" => Some(Uint64),
        "robot_mode" | "safety_mode" | "safety_status" => Some(Int32),
        "joint_mode" => Some(Vector6Int32),
        "actual_tool_accelerometer" | "payload_cog" | "elbow_position" | "elbow_velocity" => {
            Some(Vector3d)
        }
        "runtime_state"
        | "robot_status_bits"
        | "safety_status_bits"
        | "output_bit_registers0_to_31"
        | "output_bit_registers32_to_63" => Some(Uint32),
        _ => {
            if register_index(name, "output_int_register_").is_some_and(|i| i < 48) {
                Some(Int32)
            } else if register_index(name, "output_double_register_").is_some_and(|i| i < 48) {
                Some(Double)
            } else if register_index(name, "output_bit_register_")
                .is_some_and(|i| (64..128).contains(&i))
            {
                Some(Bool)
            } else {
                None
            }
        }
    };
    output.or(input)
}

/// A decoded package (either direction).
#[derive(Clone, Debug, PartialEq)]
pub enum Package {
    /// `V` request: the protocol version asked for.
    RequestProtocolVersion(u16),
    /// `V` reply.
    ProtocolVersionReply(bool),
    /// `v` request (empty).
    GetUrControlVersion,
    /// `v` reply: major, minor, bugfix, build.
    UrControlVersion([u32; 4]),
    /// `O` request (v2): frequency and names.
    SetupOutputs {
        /// Hz.
        frequency: f64,
        /// Variable names (empty names, as from a trailing comma, dropped).
        names: Vec<String>,
    },
    /// `O` reply (v2): recipe id and types.
    OutputsReply {
        /// Recipe id.
        recipe: u8,
        /// Type strings (`NOT_FOUND` for unknown names).
        types: Vec<String>,
    },
    /// `I` request: names.
    SetupInputs(Vec<String>),
    /// `I` reply: recipe id (0 when invalid) and types.
    InputsReply {
        /// Recipe id.
        recipe: u8,
        /// Type strings (`NOT_FOUND`, `IN_USE`).
        types: Vec<String>,
    },
    /// `S` request.
    Start,
    /// `S` reply.
    StartReply(bool),
    /// `P` request.
    Pause,
    /// `P` reply.
    PauseReply(bool),
    /// `U`: recipe id and the raw field bytes (decode with the recipe's types).
    Data {
        /// Recipe id.
        recipe: u8,
        /// The fields' bytes.
        payload: Vec<u8>,
    },
    /// `M` (v2): message, source, level.
    Text {
        /// The message.
        message: String,
        /// Its source.
        source: String,
        /// 0 exception, 1 error, 2 warning, 3 info.
        level: u8,
    },
}

fn names_payload(names: &[String]) -> Vec<u8> {
    names.join(",").into_bytes()
}

fn split_names(bytes: &[u8], kind: char) -> Result<Vec<String>, RtdeError> {
    if bytes.len() > MAX_NAMES {
        return Err(RtdeError::Malformed {
            kind,
            message: format!(
                "names are {} bytes, over the {MAX_NAMES}-byte limit",
                bytes.len()
            ),
        });
    }
    let text = std::str::from_utf8(bytes).map_err(|_| RtdeError::Malformed {
        kind,
        message: "names are not UTF-8".into(),
    })?;
    Ok(text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect())
}

impl Package {
    /// The package type byte.
    pub fn kind(&self) -> u8 {
        use kind::*;
        match self {
            Package::RequestProtocolVersion(_) | Package::ProtocolVersionReply(_) => {
                REQUEST_PROTOCOL_VERSION
            }
            Package::GetUrControlVersion | Package::UrControlVersion(_) => GET_URCONTROL_VERSION,
            Package::SetupOutputs { .. } | Package::OutputsReply { .. } => SETUP_OUTPUTS,
            Package::SetupInputs(_) | Package::InputsReply { .. } => SETUP_INPUTS,
            Package::Start | Package::StartReply(_) => START,
            Package::Pause | Package::PauseReply(_) => PAUSE,
            Package::Data { .. } => DATA_PACKAGE,
            Package::Text { .. } => TEXT_MESSAGE,
        }
    }

    /// The whole package, header included.
    pub fn encode(&self) -> Vec<u8> {
        let mut payload = Vec::new();
        match self {
            Package::RequestProtocolVersion(v) => payload.extend(v.to_be_bytes()),
            Package::ProtocolVersionReply(ok)
            | Package::StartReply(ok)
            | Package::PauseReply(ok) => payload.push(u8::from(*ok)),
            Package::GetUrControlVersion | Package::Start | Package::Pause => {}
            Package::UrControlVersion(v) => v.iter().for_each(|x| payload.extend(x.to_be_bytes())),
            Package::SetupOutputs { frequency, names } => {
                payload.extend(frequency.to_be_bytes());
                payload.extend(names_payload(names));
            }
            Package::OutputsReply { recipe, types } | Package::InputsReply { recipe, types } => {
                payload.push(*recipe);
                payload.extend(types.join(",").into_bytes());
            }
            Package::SetupInputs(names) => payload.extend(names_payload(names)),
            Package::Data { recipe, payload: p } => {
                payload.push(*recipe);
                payload.extend(p);
            }
            Package::Text {
                message,
                source,
                level,
            } => {
                let m = &message.as_bytes()[..message.len().min(255)];
                let s = &source.as_bytes()[..source.len().min(255)];
                payload.push(m.len() as u8);
                payload.extend(m);
                payload.push(s.len() as u8);
                payload.extend(s);
                payload.push(*level);
            }
        }
        let size = (payload.len() + 3).min(MAX_PACKAGE) as u16;
        let mut out = Vec::with_capacity(size as usize);
        out.extend(size.to_be_bytes());
        out.push(self.kind());
        out.extend(payload);
        out.truncate(size as usize);
        out
    }
}

/// The size of the package at the front of `bytes`, or `None` until its header has arrived.
pub fn frame_size(bytes: &[u8]) -> Result<Option<usize>, RtdeError> {
    if bytes.len() < 2 {
        return Ok(None);
    }
    let size = usize::from(u16::from_be_bytes([bytes[0], bytes[1]]));
    if size < 3 {
        return Err(RtdeError::BadSize { size });
    }
    Ok(Some(size))
}

/// Decodes one complete package sent by a client (`from_client`) or by a controller.
pub fn decode(bytes: &[u8], from_client: bool) -> Result<Package, RtdeError> {
    let size = frame_size(bytes)?.ok_or(RtdeError::Truncated {
        need: 3,
        have: bytes.len(),
    })?;
    if bytes.len() < size {
        return Err(RtdeError::Truncated {
            need: size,
            have: bytes.len(),
        });
    }
    let kind = bytes.get(2).copied().ok_or(RtdeError::Truncated {
        need: 3,
        have: bytes.len(),
    })?;
    let p = &bytes[3..size];
    let malformed = |message: &str| RtdeError::Malformed {
        kind: char::from(kind),
        message: message.to_string(),
    };
    let exact = |n: usize| {
        if p.len() == n {
            Ok(())
        } else {
            Err(malformed(&format!(
                "payload of {} bytes, expected {n}",
                p.len()
            )))
        }
    };
    use kind::*;
    Ok(match (kind, from_client) {
        (REQUEST_PROTOCOL_VERSION, true) => {
            exact(2)?;
            Package::RequestProtocolVersion(u16::from_be_bytes([p[0], p[1]]))
        }
        (REQUEST_PROTOCOL_VERSION, false) => {
            exact(1)?;
            Package::ProtocolVersionReply(p[0] == 1)
        }
        (GET_URCONTROL_VERSION, true) => {
            exact(0)?;
            Package::GetUrControlVersion
        }
        (GET_URCONTROL_VERSION, false) => {
            exact(16)?;
            Package::UrControlVersion(std::array::from_fn(|k| {
                u32::from_be_bytes([p[4 * k], p[4 * k + 1], p[4 * k + 2], p[4 * k + 3]])
            }))
        }
        (SETUP_OUTPUTS, true) => {
            if p.len() < 8 {
                return Err(malformed("no frequency"));
            }
            let mut f = [0u8; 8];
            f.copy_from_slice(&p[..8]);
            Package::SetupOutputs {
                frequency: f64::from_be_bytes(f),
                names: split_names(&p[8..], 'O')?,
            }
        }
        (SETUP_OUTPUTS, false) | (SETUP_INPUTS, false) => {
            let (&recipe, rest) = p.split_first().ok_or_else(|| malformed("no recipe id"))?;
            let types = split_names(rest, char::from(kind))?;
            if kind == SETUP_OUTPUTS {
                Package::OutputsReply { recipe, types }
            } else {
                Package::InputsReply { recipe, types }
            }
        }
        (SETUP_INPUTS, true) => Package::SetupInputs(split_names(p, 'I')?),
        (START, true) => {
            exact(0)?;
            Package::Start
        }
        (START, false) => {
            exact(1)?;
            Package::StartReply(p[0] == 1)
        }
        (PAUSE, true) => {
            exact(0)?;
            Package::Pause
        }
        (PAUSE, false) => {
            exact(1)?;
            Package::PauseReply(p[0] == 1)
        }
        (DATA_PACKAGE, _) => {
            let (&recipe, rest) = p.split_first().ok_or_else(|| malformed("no recipe id"))?;
            Package::Data {
                recipe,
                payload: rest.to_vec(),
            }
        }
        (TEXT_MESSAGE, _) => {
            let mut at = 0;
            let mut take = |what: &str| -> Result<String, RtdeError> {
                let n = usize::from(
                    *p.get(at)
                        .ok_or_else(|| malformed(&format!("no {what} length")))?,
                );
                let s = p
                    .get(at + 1..at + 1 + n)
                    .ok_or_else(|| malformed(&format!("{what} truncated")))?;
                at += 1 + n;
                Ok(String::from_utf8_lossy(s).into_owned())
            };
            let message = take("message")?;
            let source = take("source")?;
            let level = *p.get(at).ok_or_else(|| malformed("no level"))?;
            Package::Text {
                message,
                source,
                level,
            }
        }
        (other, _) => return Err(RtdeError::UnknownType(other)),
    })
}

/// Decodes the fields of a data package by the recipe's types.
pub fn decode_fields(types: &[DataType], payload: &[u8]) -> Result<Vec<Value>, RtdeError> {
    let need: usize = types.iter().map(|t| t.size()).sum();
    if payload.len() != need {
        return Err(RtdeError::Malformed {
            kind: 'U',
            message: format!("{} bytes of fields, the recipe needs {need}", payload.len()),
        });
    }
    let mut at = 0;
    let mut out = Vec::with_capacity(types.len());
    for t in types {
        out.push(
            Value::decode(*t, &payload[at..]).ok_or(RtdeError::Truncated {
                need,
                have: payload.len(),
            })?,
        );
        at += t.size();
    }
    Ok(out)
}

impl fmt::Display for DataType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
