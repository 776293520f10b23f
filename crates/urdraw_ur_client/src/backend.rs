//! The `ur://HOST` backend: a real UR controller (or URSim, or `urdraw sim-server`) behind
//! [`urdraw_robot::RobotBackend`].
//!
//! - **State** from RTDE (30004) at the controller's rate: `timestamp, actual_q, actual_qd,
//!   robot_mode, safety_mode, runtime_state, speed_scaling, output_int_register_24..29`,
//!   `output_double_register_24..29`, read by a thread that keeps the newest package and every
//!   state for the run log.
//! - **Motion** through a small program uploaded on the secondary interface (30002), which
//!   takes its targets from RTDE input registers in four rotating slots — slot `n % 4`
//!   holds target `n`: `input_int_register_24 + 3·slot` its sequence number, `25 + 3·slot` its
//!   kind (0 `servoj` continuing a stream, 2 `servoj` starting one, 1 `movej`), `26 + 3·slot`
//!   its duration in µs, `input_double_register_24 + 6·slot` … `+ 5` the joints — and reports
//!   in `output_int_register_25` the target it took, in `_24` the one it finished, in `_27`
//!   the run id the client gave this upload (so that it never mistakes the program it replaces
//!   for the new one), and in
//!   `_26` the ticks it idled inside streams (a late client:
//!   [`RobotBackend::late_commands`]). Servo steps are pipelined four deep (the next three
//!   targets are written while the current one runs: 6 ms of slack at 500 Hz for a client or
//!   a network that stalls, the most the 24 double registers UR reserves for external clients
//!   hold), so `servoj` runs back to back at the control rate;
//!   `movej` drains the pipeline and waits; [`RobotBackend::settle`] waits for the queue and
//!   the arm at rest at the end of every move. Registers rather than streamed script lines, because a new script line
//!   replaces the running program (stopping the arm between steps) and costs a parse per
//!   step; registers 24–47 are the ones UR reserves for external RTDE clients.
//! - **Checks** before every move: a fresh state (at most 100 ms old), robot mode RUNNING,
//!   safety mode NORMAL. A stalled stream, a dropped connection, a protective stop or an
//!   emergency stop during a move ends it with an error naming what happened; the driver then
//!   stops the robot (`stopj`) and reports the waypoint.
//! - **Touch-off** ([`RobotBackend::probe_contact`]) by the controller's own contact
//!   detection, in a program of its own ([`probe_program`]: `speedl` until `tool_contact`,
//!   what ur_rtde's `moveUntilContact` does); it reports in `output_int_register_28`/`_29`
//!   and `output_double_register_24..29`, then the motion program is uploaded again.
//! - **Free-drive** by `freedrive_mode()` (5.10 and later) or `teach_mode()` in a program of
//!   its own; leaving it re-uploads the motion program.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use urdraw_kin::{DhModel, JointVector, KinError};
use urdraw_robot::{ContactProbe, Mode, RobotBackend, RobotState};

use crate::client::{ClientError, RtdeClient, io_text};
use urdraw_ur::primary::{self, DhTable, Primary};
use urdraw_ur::rtde::Value;
use urdraw_ur::script::{SERVOJ_GAIN_RANGE, SERVOJ_LOOKAHEAD_RANGE_SECS};

/// The most recorded states the backend holds for [`RobotBackend::drain_states`] (5 minutes at
/// 500 Hz): memory stays bounded when nobody drains them.
pub const MAX_UNDRAINED_STATES: usize = 150_000;

/// Target slots: servo steps are queued up to this deep (24 double registers, 6 joints each).
const SLOTS: usize = 4;
/// The longest move a slot's duration register (int32 µs) holds, s.
pub const MAX_MOVE_SECS: f64 = 2_000.0;

/// Locks, recovering from a poisoned lock (a reader thread that panicked must not take the
/// backend down with it).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// How `servoj` follows the streamed targets on the controller: UR's two filter parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoSettings {
    /// `lookahead_time`, s, 0.03–0.2: how far ahead the controller smooths the stream; less
    /// follows tighter and lags less, more is smoother.
    pub lookahead_time_secs: f64,
    /// `gain`, 100–2000: the proportional gain towards each target; more follows tighter.
    pub gain: f64,
}

impl Default for ServoSettings {
    /// UR's (and ur_rtde's) defaults: 0.1 s and 300.
    fn default() -> Self {
        Self {
            lookahead_time_secs: 0.1,
            gain: 300.0,
        }
    }
}

impl ServoSettings {
    /// Checks UR's ranges ([`SERVOJ_LOOKAHEAD_RANGE_SECS`], [`SERVOJ_GAIN_RANGE`]).
    pub fn validate(&self) -> Result<(), UrError> {
        if !SERVOJ_LOOKAHEAD_RANGE_SECS.contains(&self.lookahead_time_secs) {
            return Err(UrError::ServoLookahead {
                secs: self.lookahead_time_secs,
            });
        }
        if !SERVOJ_GAIN_RANGE.contains(&self.gain) {
            return Err(UrError::ServoGain { gain: self.gain });
        }
        Ok(())
    }
}

/// The motion program the backend uploads, with `servo`'s parameters in its `servoj`.
pub fn servo_program(servo: &ServoSettings, run: i32) -> String {
    format!(
        "def urdraw_servo():
  write_output_integer_register(24, 0)
  write_output_integer_register(25, 0)
  write_output_integer_register(26, 0)
  write_output_integer_register(27, {run})
  done = 0
  idle = 0
  late = 0
  while True:
    next = done + 1
    slot = next % 4
    if read_input_integer_register(24 + 3 * slot) == next:
      b = 24 + 6 * slot
      q = [read_input_float_register(b), read_input_float_register(b + 1), read_input_float_register(b + 2), read_input_float_register(b + 3), read_input_float_register(b + 4), read_input_float_register(b + 5)]
      t = read_input_integer_register(26 + 3 * slot) / 1000000.0
      kind = read_input_integer_register(25 + 3 * slot)
      write_output_integer_register(25, next)
      if kind == 0:
        late = late + idle
        write_output_integer_register(26, late)
      end
      idle = 0
      if kind == 1:
        movej(q, t=t)
      else:
        servoj(q, t=t, lookahead_time={:?}, gain={:?})
      end
      done = next
      write_output_integer_register(24, done)
    else:
      sync()
      idle = idle + 1
    end
  end
end
",
        servo.lookahead_time_secs, servo.gain
    )
}

/// The touch-off program of [`RobotBackend::probe_contact`], run `id`: `speedl` along the
/// direction until `tool_contact` reports a contact in it (or the TCP has gone the depth),
/// the joints where the contact began (`get_actual_joint_positions_history`) into
/// `output_double_register_24..29` and `output_int_register_29` = 1, `stopl`, `movel` back
/// to the start, then `output_int_register_28` = `id`: what ur_rtde's `moveUntilContact`
/// does, with the depth bounded and the way back.
pub fn probe_program(probe: &ContactProbe, id: i32) -> String {
    let d = probe.direction_in_base;
    let v = probe.speed_m_per_s;
    format!(
        "def urdraw_probe():
  write_output_integer_register(29, 0)
  start = get_actual_tcp_pose()
  dir = [{dx:.9}, {dy:.9}, {dz:.9}, 0, 0, 0]
  xd = [{vx:.9}, {vy:.9}, {vz:.9}, 0, 0, 0]
  while tool_contact(direction=dir) == 0 and pose_dist(get_actual_tcp_pose(), start) < {depth:.9}:
    speedl(xd, {a:.6}, t=get_steptime())
  end
  back = tool_contact(direction=dir)
  if back > 0:
    q = get_actual_joint_positions_history(back)
    write_output_float_register(24, q[0])
    write_output_float_register(25, q[1])
    write_output_float_register(26, q[2])
    write_output_float_register(27, q[3])
    write_output_float_register(28, q[4])
    write_output_float_register(29, q[5])
    write_output_integer_register(29, 1)
  end
  stopl({a:.6})
  movel(start, a={a:.6}, v={retract:.6})
  write_output_integer_register(28, {id})
end
",
        dx = d.x,
        dy = d.y,
        dz = d.z,
        vx = d.x * v,
        vy = d.y * v,
        vz = d.z * v,
        depth = probe.depth_m,
        a = probe.accel_m_per_s2,
        retract = probe.retract_m_per_s,
    )
}

/// A number for each upload of the motion program, new for every client and upload: the
/// program reports it in `output_int_register_27` once it runs and has reset its counts, so a
/// client never takes the previous program (still playing while the new one is on its way)
/// for its own.
fn next_run_id(previous: i32) -> i32 {
    if previous != 0 {
        return previous.wrapping_add(1).max(1);
    }
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.subsec_nanos());
    ((nanos ^ std::process::id().rotate_left(16)) & 0x3fff_ffff).max(1) as i32
}

/// The free-drive program for a controller of `version`: `freedrive_mode()` from 5.10 on (as
/// ur_rtde does), `teach_mode()` before (CB3 and early e-Series).
pub fn free_drive_program(version: [u32; 4]) -> &'static str {
    if (version[0], version[1]) >= (5, 10) {
        "def urdraw_teach():\n  freedrive_mode()\n  while True:\n    sync()\n  end\nend\n"
    } else {
        "def urdraw_teach():\n  teach_mode()\n  while True:\n    sync()\n  end\nend\n"
    }
}

/// A safety stop the controller reports.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SafetyStop {
    /// Safety mode 3, PROTECTIVE_STOP.
    Protective,
    /// Safety mode 6 or 7, a system or robot emergency stop.
    Emergency,
    /// Any other safety mode but NORMAL, by its code (RTDE) or name (dashboard).
    Other(String),
}

impl std::fmt::Display for SafetyStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SafetyStop::Protective => f.write_str("a protective stop"),
            SafetyStop::Emergency => f.write_str("an emergency stop"),
            SafetyStop::Other(mode) => write!(f, "safety mode {mode}"),
        }
    }
}

/// Why the UR backend failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UrError {
    /// A connection failed.
    #[error("{interface} at {addr}: {}", io_text(source))]
    Connect {
        /// Which interface.
        interface: &'static str,
        /// Where.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// RTDE failed.
    #[error(transparent)]
    Rtde(#[from] ClientError),
    /// A dashboard command could not be sent or answered.
    #[error("dashboard: {}", io_text(source))]
    Dashboard {
        /// Why.
        source: std::io::Error,
    },
    /// At connect, the controller is in a safety stop (the user's to clear on the pendant).
    #[error("the robot is in {}", match stop {
        SafetyStop::Protective => "a protective stop: find its cause, then unlock it on the pendant".to_string(),
        SafetyStop::Emergency => "an emergency stop: release the button, then power the robot on".to_string(),
        SafetyStop::Other(mode) => format!("safety mode {mode}: clear it on the pendant"),
    })]
    StoppedAtConnect {
        /// Which stop.
        stop: SafetyStop,
    },
    /// At connect, the robot is not running and powering it on was not asked for.
    #[error(
        "the robot is not running ({mode}): power it on and release the brakes on the pendant, or pass --power-on"
    )]
    NotPoweredOn {
        /// The dashboard's `robotmode` reply.
        mode: String,
    },
    /// Power-on and brake release did not bring the robot to RUNNING in time.
    #[error("the robot did not reach RUNNING within {secs} s")]
    PowerOnTimeout {
        /// The wait, s.
        secs: u64,
    },
    /// The secondary interface failed.
    #[error("secondary: {}", io_text(source))]
    Secondary {
        /// Why.
        source: std::io::Error,
    },
    /// The controller never said its version.
    #[error("the controller sent no VERSION message")]
    NoVersion,
    /// A program could not be sent.
    #[error("cannot send the program: {}", io_text(source))]
    Upload {
        /// Why.
        source: std::io::Error,
    },
    /// The uploaded motion program did not start.
    #[error("the motion program did not start within {secs} s")]
    ProgramDidNotStart {
        /// The wait, s.
        secs: u64,
    },
    /// The RTDE state connection closed or sent something unexpected.
    #[error("the RTDE connection was lost: {reason}")]
    ConnectionLost {
        /// Why.
        reason: String,
    },
    /// The state stream stopped.
    #[error("the controller's state stream stopped: no RTDE package for {ms} ms")]
    Stalled {
        /// How long it has been silent.
        ms: u128,
    },
    /// The controller reports a safety stop during a run.
    #[error("the controller reports {stop}{}", controller_message.as_ref().map(|m| format!(" (its last message: {m})")).unwrap_or_default())]
    SafetyStopped {
        /// Which stop.
        stop: SafetyStop,
        /// The controller's newest text or runtime-exception message, which says why.
        controller_message: Option<String>,
    },
    /// The robot left RUNNING during a run.
    #[error("the robot is not running (robot mode {robot_mode})")]
    NotRunning {
        /// The RTDE robot mode.
        robot_mode: i32,
    },
    /// A move did not finish in time.
    #[error("the controller did not finish a {duration_secs:.3} s move within {limit_secs:.1} s")]
    MoveTimeout {
        /// The move's duration, s.
        duration_secs: f64,
        /// How long the backend waited, s.
        limit_secs: f64,
    },
    /// A move's duration outside what a target slot holds.
    #[error("a move must take 0–{MAX_MOVE_SECS} s, got {duration_secs} s")]
    MoveTooLong {
        /// The duration, s.
        duration_secs: f64,
    },
    /// `servoj`'s lookahead time outside UR's range.
    #[error("the servo lookahead time must be within 0.03–0.2 s, got {secs}")]
    ServoLookahead {
        /// The value, s.
        secs: f64,
    },
    /// `servoj`'s gain outside UR's range.
    #[error("the servo gain must be within 100–2000, got {gain}")]
    ServoGain {
        /// The value.
        gain: f64,
    },
}

/// One RTDE state package, as the backend uses it.
#[derive(Clone, Copy, Debug)]
struct Sample {
    received: Instant,
    t: f64,
    q: JointVector,
    robot_mode: i32,
    safety_mode: i32,
    runtime_state: u32,
    /// The last target the program finished.
    ack: i32,
    /// The last target the program took from the registers (they are free again).
    picked: i32,
    /// The control ticks the program idled between two steps of one servo stream.
    idle_in_streams: i32,
    /// The run id of the program that reports these counts (`output_int_register_27`).
    run: i32,
    /// The run id of the last probe program that finished (`output_int_register_28`).
    probe_done: i32,
    /// Whether it touched (`output_int_register_29`).
    probe_touched: i32,
    /// The joints just before its contact began (`output_double_register_24..29`).
    probe_q: JointVector,
}

/// The newest state, and the states recorded since the last drain.
#[derive(Default)]
struct Latest {
    values: Option<Sample>,
    recorded: Vec<RobotState>,
    closed: Option<String>,
    /// The controller's newest text or runtime-exception message on the secondary interface
    /// (a simulated controller says there why it protective-stopped).
    controller_message: Option<String>,
}

/// What the controller reported on connect.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerInfo {
    /// major, minor, bugfix, build.
    pub version: [u32; 4],
    /// The controller's (calibrated) D-H table, from KinematicsInfo on the secondary
    /// interface.
    pub dh: Option<DhTable>,
}

/// The most a controller's D-H table may differ from the model's before [`compare_dh`]
/// refuses it: 0.1 mm in `a` and `d`, 1e-4 rad in `alpha` and the joint offsets.
pub const DH_TOLERANCE_M: f64 = 1e-4;
/// See [`DH_TOLERANCE_M`].
pub const DH_TOLERANCE_RAD: f64 = 1e-4;

/// How a controller's D-H table compares with a model.
#[derive(Clone, Debug, PartialEq)]
pub enum DhComparison {
    /// Within [`DH_TOLERANCE_M`] and [`DH_TOLERANCE_RAD`] (or the controller sent no table).
    Same,
    /// Different: the largest differences, and the controller's table as a model (the
    /// model's name with `-controller`, its joint limits).
    Differs {
        /// The largest difference in `a` or `d`, m.
        max_m: f64,
        /// The largest difference in `alpha` or the joint offsets, rad.
        max_rad: f64,
        /// The controller's table as a model.
        controller: Box<DhModel>,
    },
}

/// Compares the controller's D-H table in `info` with `model`.
pub fn compare_dh(info: &ControllerInfo, model: &DhModel) -> Result<DhComparison, KinError> {
    let Some(dh) = &info.dh else {
        return Ok(DhComparison::Same);
    };
    let max_diff = |a: &[f64; 6], b: &[f64; 6]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let max_m = max_diff(&dh.a_m, model.a_m()).max(max_diff(&dh.d_m, model.d_m()));
    let max_rad = max_diff(&dh.theta_offset_rad, model.theta_offset_rad())
        .max(max_diff(&dh.alpha_rad, model.alpha_rad()));
    if max_m <= DH_TOLERANCE_M && max_rad <= DH_TOLERANCE_RAD {
        return Ok(DhComparison::Same);
    }
    let controller = DhModel::new(
        format!("{}-controller", model.name()),
        dh.a_m,
        dh.d_m,
        dh.alpha_rad,
        dh.theta_offset_rad,
        *model.limits(),
    )?;
    Ok(DhComparison::Differs {
        max_m,
        max_rad,
        controller: Box::new(controller),
    })
}

/// Where a controller's interfaces listen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UrAddresses {
    /// The dashboard (UR: 29999).
    pub dashboard: SocketAddr,
    /// The secondary interface (UR: 30002).
    pub secondary: SocketAddr,
    /// RTDE (UR: 30004).
    pub rtde: SocketAddr,
}

impl UrAddresses {
    /// UR's ports on `host`.
    pub fn standard(host: std::net::IpAddr) -> Self {
        Self {
            dashboard: SocketAddr::new(host, 29999),
            secondary: SocketAddr::new(host, 30002),
            rtde: SocketAddr::new(host, 30004),
        }
    }
}

/// A connected UR controller.
pub struct UrBackend {
    latest: Arc<Mutex<Latest>>,
    stop_reader: Arc<AtomicBool>,
    reader: Option<JoinHandle<()>>,
    messages: Option<JoinHandle<()>>,
    inputs: RtdeClient,
    /// The input recipes of the target slots (sequence numbers rotate through them).
    recipes: [u8; SLOTS],
    secondary: TcpStream,
    seq: i32,
    /// The target of a servo step the controller has not finished yet.
    commanded: Option<JointVector>,
    /// The last target sent, rad (what a settle waits for the arm to reach).
    last_target: Option<JointVector>,
    /// Idle ticks inside servo streams counted by motion programs that have since been
    /// replaced (a running program counts its own in `output_int_register_26`).
    late: usize,
    t0: f64,
    /// What the controller said about itself.
    pub info: ControllerInfo,
    /// The motion program's servo settings.
    servo: ServoSettings,
    /// The run id of the motion program uploaded last ([`next_run_id`]).
    run_id: i32,
    /// How long the state stream may pause before a move stops with
    /// [`UrError::Stalled`].
    stream_timeout: Duration,
}

fn connect(addr: SocketAddr, interface: &'static str) -> Result<TcpStream, UrError> {
    let s = TcpStream::connect_timeout(&addr, Duration::from_secs(2)).map_err(|source| {
        UrError::Connect {
            interface,
            addr,
            source,
        }
    })?;
    s.set_read_timeout(Some(Duration::from_secs(2)))
        .map_err(|source| UrError::Connect {
            interface,
            addr,
            source,
        })?;
    Ok(s)
}

/// Sends one dashboard command, returns the reply line.
fn dashboard(stream: &mut BufReader<TcpStream>, command: &str) -> Result<String, UrError> {
    stream
        .get_mut()
        .write_all(format!("{command}\n").as_bytes())
        .map_err(|source| UrError::Dashboard { source })?;
    let mut line = String::new();
    stream
        .read_line(&mut line)
        .map_err(|source| UrError::Dashboard { source })?;
    Ok(line.trim().to_string())
}

/// How close the arm must be to its last target for a settle to end, rad on every joint
/// (0.1 µm at a metre's reach).
pub const SETTLED_RAD: f64 = 1e-7;

/// The most a joint may move between two states of an arm at rest, rad.
pub const STILL_RAD: f64 = 1e-6;

/// How long the state stream may pause, by default, before a move stops: 100 ms, 50 of the
/// controller's 500 Hz packages.
pub const DEFAULT_STREAM_TIMEOUT: Duration = Duration::from_millis(100);

impl UrBackend {
    /// Sets how long the state stream may pause before a move stops (default
    /// [`DEFAULT_STREAM_TIMEOUT`]); a longer one suits a loaded machine running a virtual
    /// controller.
    pub fn set_stream_timeout(&mut self, timeout: Duration) {
        self.stream_timeout = timeout;
    }

    /// Connects to the controller at `host` on UR's ports. With `power_on`, powers on and
    /// releases the brakes through the dashboard; without it the robot must already be
    /// RUNNING (urdraw never powers a robot on by itself).
    pub fn connect(host: std::net::IpAddr, power_on: bool) -> Result<UrBackend, UrError> {
        Self::connect_with(host, power_on, ServoSettings::default())
    }

    /// [`UrBackend::connect`], streaming servo steps with `servo`'s parameters.
    pub fn connect_with(
        host: std::net::IpAddr,
        power_on: bool,
        servo: ServoSettings,
    ) -> Result<UrBackend, UrError> {
        Self::connect_to(UrAddresses::standard(host), power_on, servo)
    }

    /// [`UrBackend::connect_with`] for a controller whose interfaces listen at `addresses`
    /// (a virtual controller on ports of its own).
    pub fn connect_to(
        addresses: UrAddresses,
        power_on: bool,
        servo: ServoSettings,
    ) -> Result<UrBackend, UrError> {
        servo.validate()?;
        // Dashboard: the robot must be running.
        let mut dash = BufReader::new(connect(addresses.dashboard, "dashboard")?);
        let mut welcome = String::new();
        dash.read_line(&mut welcome)
            .map_err(|source| UrError::Dashboard { source })?;
        // A stopped robot is the user's to recover (urdraw never unlocks or re-enables one).
        let safety = dashboard(&mut dash, "safetymode")?;
        if let Some(mode) = safety.strip_prefix("Safetymode: ")
            && mode != "NORMAL"
        {
            let stop = match mode {
                "PROTECTIVE_STOP" => SafetyStop::Protective,
                "ROBOT_EMERGENCY_STOP" | "SYSTEM_EMERGENCY_STOP" => SafetyStop::Emergency,
                other => SafetyStop::Other(other.to_string()),
            };
            return Err(UrError::StoppedAtConnect { stop });
        }
        let mode = dashboard(&mut dash, "robotmode")?;
        if !mode.ends_with("RUNNING") {
            if !power_on {
                return Err(UrError::NotPoweredOn { mode });
            }
            dashboard(&mut dash, "power on")?;
            dashboard(&mut dash, "brake release")?;
            const POWER_ON_SECS: u64 = 10;
            let deadline = Instant::now() + Duration::from_secs(POWER_ON_SECS);
            while !dashboard(&mut dash, "robotmode")?.ends_with("RUNNING") {
                if Instant::now() > deadline {
                    return Err(UrError::PowerOnTimeout {
                        secs: POWER_ON_SECS,
                    });
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        }
        // Secondary: version and kinematics.
        let mut secondary = connect(addresses.secondary, "secondary")?;
        let (info, unread) = read_info(&mut secondary)?;
        // RTDE: the state stream, and a second connection for the inputs.
        let mut outputs = RtdeClient::connect(addresses.rtde, Duration::from_secs(2))?;
        let hz = if info.version[0] <= 3 { 125.0 } else { 500.0 };
        outputs.setup_outputs(
            hz,
            &[
                "timestamp",
                "actual_q",
                "actual_qd",
                "robot_mode",
                "safety_mode",
                "runtime_state",
                "speed_scaling",
                "output_int_register_24",
                "output_int_register_25",
                "output_int_register_26",
                "output_int_register_27",
                "output_int_register_28",
                "output_int_register_29",
                "output_double_register_24",
                "output_double_register_25",
                "output_double_register_26",
                "output_double_register_27",
                "output_double_register_28",
                "output_double_register_29",
            ],
        )?;
        outputs.start()?;
        let mut inputs = RtdeClient::connect(addresses.rtde, Duration::from_secs(2))?;
        let mut recipes = [0u8; SLOTS];
        for (slot, recipe) in recipes.iter_mut().enumerate() {
            let names: Vec<String> = (0..3)
                .map(|k| format!("input_int_register_{}", 24 + 3 * slot + k))
                .chain((0..6).map(|k| format!("input_double_register_{}", 24 + 6 * slot + k)))
                .collect();
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            *recipe = inputs.setup_inputs(&names)?.0;
        }
        let latest = Arc::new(Mutex::new(Latest::default()));
        let stop_reader = Arc::new(AtomicBool::new(false));
        let reader = {
            let latest = Arc::clone(&latest);
            let stop = Arc::clone(&stop_reader);
            std::thread::spawn(move || read_states(outputs, latest, stop))
        };
        let messages = {
            let latest = Arc::clone(&latest);
            let stop = Arc::clone(&stop_reader);
            let stream = secondary
                .try_clone()
                .map_err(|source| UrError::Secondary { source })?;
            std::thread::spawn(move || read_messages(stream, unread, latest, stop))
        };
        let mut backend = UrBackend {
            latest,
            stop_reader,
            reader: Some(reader),
            messages: Some(messages),
            inputs,
            recipes,
            secondary,
            seq: 0,
            commanded: None,
            last_target: None,
            late: 0,
            t0: 0.0,
            info,
            servo,
            run_id: 0,
            stream_timeout: DEFAULT_STREAM_TIMEOUT,
        };
        let first = backend.wait_state(Duration::from_secs(2))?;
        backend.t0 = first.t;
        backend.start_program()?;
        Ok(backend)
    }

    /// Clears every target slot, then (re)starts the motion program; sequence numbers restart.
    fn start_program(&mut self) -> Result<(), UrError> {
        // The running program's count of idle ticks, before the new one starts from 0.
        self.late += lock(&self.latest)
            .values
            .map_or(0, |s| usize::try_from(s.idle_in_streams).unwrap_or(0));
        for slot in 0..SLOTS {
            self.write_slot(slot, -1, 0, &JointVector::zeros(), 0.0)?;
        }
        self.seq = 0;
        self.commanded = None;
        std::thread::sleep(Duration::from_millis(20));
        self.run_id = next_run_id(self.run_id);
        let program = servo_program(&self.servo, self.run_id);
        self.upload(&program)?;
        self.wait_playing()?;
        // This program runs (not the one it replaces) and has reset its acknowledgements.
        let run = self.run_id;
        self.wait_for(
            |s| s.run == run && s.ack == 0 && s.picked == 0,
            Duration::from_secs(2),
            0.0,
        )
    }

    /// Writes target `seq` into `slot`: its kind (0: a servo step continuing a stream,
    /// 1: a `movej`, 2: the first servo step of a stream, after which the program's idle
    /// ticks are not the stream's), duration (µs) and joints.
    fn write_slot(
        &mut self,
        slot: usize,
        seq: i32,
        kind: i32,
        q: &JointVector,
        duration_secs: f64,
    ) -> Result<(), UrError> {
        // `move_joints` keeps durations within MAX_MOVE_SECS: at most 2e9 µs, which an i32
        // holds (and the float-to-int cast saturates).
        let micros = (duration_secs * 1e6).round() as i32;
        let mut values = vec![Value::Int32(seq), Value::Int32(kind), Value::Int32(micros)];
        values.extend(q.iter().map(|v| Value::Double(*v)));
        Ok(self.inputs.send_inputs(self.recipes[slot], &values)?)
    }

    fn upload(&mut self, program: &str) -> Result<(), UrError> {
        self.secondary
            .write_all(program.as_bytes())
            .map_err(|source| UrError::Upload { source })
    }

    fn wait_playing(&self) -> Result<(), UrError> {
        const START_SECS: u64 = 5;
        let deadline = Instant::now() + Duration::from_secs(START_SECS);
        loop {
            let sample = self.fresh()?;
            if sample.runtime_state == 2 {
                return Ok(());
            }
            // A controller that stops or powers off meanwhile says why.
            self.check_ready(&sample)?;
            if Instant::now() > deadline {
                return Err(UrError::ProgramDidNotStart { secs: START_SECS });
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn wait_state(&self, timeout: Duration) -> Result<Sample, UrError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(v) = lock(&self.latest).values {
                return Ok(v);
            }
            if Instant::now() > deadline {
                return Err(UrError::Stalled {
                    ms: timeout.as_millis(),
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The newest state, checked: fresh, connected.
    fn fresh(&self) -> Result<Sample, UrError> {
        let l = lock(&self.latest);
        if let Some(why) = &l.closed {
            return Err(UrError::ConnectionLost {
                reason: why.clone(),
            });
        }
        let v = l.values.ok_or(UrError::Stalled { ms: 0 })?;
        let age = v.received.elapsed();
        if age > self.stream_timeout {
            return Err(UrError::Stalled {
                ms: age.as_millis(),
            });
        }
        Ok(v)
    }

    /// Waits (checking freshness and the robot's state) until `done` holds for the newest
    /// sample, at most `limit`.
    fn wait_for(
        &self,
        done: impl Fn(&Sample) -> bool,
        limit: Duration,
        duration_secs: f64,
    ) -> Result<(), UrError> {
        let start = Instant::now();
        loop {
            let sample = self.fresh()?;
            if done(&sample) {
                return Ok(());
            }
            self.check_ready(&sample)?;
            if start.elapsed() > limit {
                return Err(UrError::MoveTimeout {
                    duration_secs,
                    limit_secs: limit.as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    fn ready(&self) -> Result<(), UrError> {
        self.check_ready(&self.fresh()?)
    }

    /// Robot mode RUNNING and safety mode NORMAL in `sample`, or the error naming the state.
    fn check_ready(&self, sample: &Sample) -> Result<(), UrError> {
        let Sample {
            robot_mode,
            safety_mode,
            ..
        } = *sample;
        if safety_mode != 1 {
            let stop = match safety_mode {
                3 => SafetyStop::Protective,
                6 | 7 => SafetyStop::Emergency,
                other => SafetyStop::Other(other.to_string()),
            };
            // The controller says why on the secondary interface, maybe just after the state
            // changed: give the message 100 ms to arrive.
            let deadline = Instant::now() + Duration::from_millis(100);
            let controller_message = loop {
                let m = lock(&self.latest).controller_message.clone();
                if m.is_some() || Instant::now() > deadline {
                    break m;
                }
                std::thread::sleep(Duration::from_millis(2));
            };
            return Err(UrError::SafetyStopped {
                stop,
                controller_message,
            });
        }
        if robot_mode != 7 {
            return Err(UrError::NotRunning { robot_mode });
        }
        Ok(())
    }
}

impl UrBackend {
    fn run_probe(&mut self, probe: &ContactProbe) -> Result<Option<JointVector>, UrError> {
        self.settle()?;
        let speed = probe.speed_m_per_s.max(1e-4);
        // Down the depth and back, the ramps and the programs' start; four times over, for a
        // speed slider turned down on the pendant.
        let limit_secs =
            4.0 * (probe.depth_m / speed + probe.depth_m / probe.retract_m_per_s.max(1e-4)) + 5.0;
        self.run_id = next_run_id(self.run_id);
        let id = self.run_id;
        self.commanded = None;
        self.last_target = None;
        self.upload(&probe_program(probe, id))?;
        self.wait_for(
            |s| s.probe_done == id,
            Duration::from_secs_f64(limit_secs),
            limit_secs,
        )?;
        let sample = self.fresh()?;
        let touched = (sample.probe_touched == 1).then_some(sample.probe_q);
        self.start_program()?;
        Ok(touched)
    }
}

/// The VERSION and kinematics messages, and the bytes read past them (the start of the next
/// package, for [`read_messages`]).
fn read_info(secondary: &mut TcpStream) -> Result<(ControllerInfo, Vec<u8>), UrError> {
    let mut buffer = Vec::new();
    let mut version = None;
    let mut dh = None;
    let deadline = Instant::now() + Duration::from_secs(3);
    while version.is_none() || dh.is_none() {
        if Instant::now() > deadline {
            break;
        }
        let mut chunk = [0u8; 4096];
        let n = match secondary.read(&mut chunk) {
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            read => read.map_err(|source| UrError::Secondary { source })?,
        };
        if n == 0 {
            return Err(UrError::Secondary {
                source: std::io::Error::new(
                    std::io::ErrorKind::UnexpectedEof,
                    "the controller closed the connection",
                ),
            });
        }
        buffer.extend_from_slice(&chunk[..n]);
        while let Ok(Some(p)) = primary::take_package(&mut buffer) {
            match primary::decode(&p) {
                Some(Primary::Version(v)) => version = Some(v),
                Some(Primary::RobotState { dh: Some(d), .. }) => dh = Some(*d),
                _ => {}
            }
        }
    }
    let info = ControllerInfo {
        version: version.ok_or(UrError::NoVersion)?,
        dh,
    };
    Ok((info, buffer))
}

/// Reads the secondary interface until `stop` or the connection closes, so its socket never
/// fills, keeping the newest text or runtime-exception message.
fn read_messages(
    mut secondary: TcpStream,
    mut buffer: Vec<u8>,
    latest: Arc<Mutex<Latest>>,
    stop: Arc<AtomicBool>,
) {
    let _ = secondary.set_read_timeout(Some(Duration::from_millis(100)));
    let mut chunk = [0u8; 8192];
    while !stop.load(Ordering::Relaxed) {
        let n = match secondary.read(&mut chunk) {
            Ok(0) => return,
            Ok(n) => n,
            Err(e) if crate::client::retry(&e) => continue,
            Err(_) => return,
        };
        buffer.extend_from_slice(&chunk[..n]);
        loop {
            match primary::take_package(&mut buffer) {
                Ok(Some(p)) => {
                    if let Some(Primary::Text(m) | Primary::RuntimeException(_, _, m)) =
                        primary::decode(&p)
                    {
                        lock(&latest).controller_message = Some(m);
                    }
                }
                Ok(None) => break,
                Err(_) => return,
            }
        }
    }
}

fn read_states(mut client: RtdeClient, latest: Arc<Mutex<Latest>>, stop: Arc<AtomicBool>) {
    while !stop.load(Ordering::Relaxed) {
        match client.receive() {
            Ok(values) => {
                let (
                    Some(Value::Double(t)),
                    Some(Value::Vector6d(q)),
                    Some(Value::Int32(rm)),
                    Some(Value::Int32(sm)),
                    Some(Value::Uint32(rs)),
                    Some(Value::Int32(ack)),
                    Some(Value::Int32(picked)),
                    Some(Value::Int32(idle_in_streams)),
                    Some(Value::Int32(run)),
                    Some(Value::Int32(probe_done)),
                    Some(Value::Int32(probe_touched)),
                ) = (
                    values.first(),
                    values.get(1),
                    values.get(3),
                    values.get(4),
                    values.get(5),
                    values.get(7),
                    values.get(8),
                    values.get(9),
                    values.get(10),
                    values.get(11),
                    values.get(12),
                )
                else {
                    lock(&latest).closed = Some("unexpected data package".into());
                    return;
                };
                let probe_q = JointVector::from_fn(|i, _| match values.get(13 + i) {
                    Some(Value::Double(v)) => *v,
                    _ => f64::NAN,
                });
                let q = JointVector::from(*q);
                let mut l = lock(&latest);
                l.values = Some(Sample {
                    received: Instant::now(),
                    t: *t,
                    q,
                    robot_mode: *rm,
                    safety_mode: *sm,
                    runtime_state: *rs,
                    ack: *ack,
                    picked: *picked,
                    idle_in_streams: *idle_in_streams,
                    run: *run,
                    probe_done: *probe_done,
                    probe_touched: *probe_touched,
                    probe_q,
                });
                // A run drains the states every tick; nobody drains them while `teach` waits
                // at free-drive, so past 5 minutes of them the oldest half goes.
                if l.recorded.len() >= MAX_UNDRAINED_STATES {
                    l.recorded.drain(..MAX_UNDRAINED_STATES / 2);
                }
                l.recorded.push(RobotState {
                    t_secs: *t,
                    q,
                    contact_force_n: None,
                });
            }
            Err(e) => {
                lock(&latest).closed = Some(e.to_string());
                return;
            }
        }
    }
}

impl RobotBackend for UrBackend {
    type Error = UrError;

    /// The measured joints, or, while servo steps stream (until the next settle or stop),
    /// the last target: the control loop computes its next step from where the arm is being
    /// sent, as with the simulator, and servoj's lag behind the stream (about half its
    /// lookahead time) does not feed back into it; the measured states are still recorded
    /// and checked.
    fn read_joints(&mut self) -> Result<JointVector, UrError> {
        let sample = self.fresh()?;
        Ok(self.commanded.unwrap_or(sample.q))
    }

    /// Servo steps (≤ 50 ms) are pipelined four deep: target `n` goes to slot `n % 4` as
    /// soon as the controller has taken target `n − 4` from it, so that `servoj` runs back to back
    /// at the control rate. Longer moves (`movej`) drain the pipeline and wait until done.
    fn move_joints(&mut self, q: &JointVector, duration_secs: f64) -> Result<(), UrError> {
        // Checked before anything (the wait's limit below is built from it).
        if !(0.0..=MAX_MOVE_SECS).contains(&duration_secs) {
            return Err(UrError::MoveTooLong { duration_secs });
        }
        self.ready()?;
        let servo = duration_secs <= 0.05;
        let previous = self.seq;
        let limit = Duration::from_secs_f64(duration_secs * 3.0 + 1.0);
        if servo {
            self.wait_for(
                |s| s.picked >= previous - (SLOTS as i32 - 1),
                limit,
                duration_secs,
            )?;
        } else {
            self.wait_for(|s| s.ack == previous, limit, duration_secs)?;
        }
        let kind = match (servo, self.commanded.is_some()) {
            (false, _) => 1,
            (true, true) => 0,
            (true, false) => 2,
        };
        self.seq += 1;
        let seq = self.seq;
        self.write_slot((seq % SLOTS as i32) as usize, seq, kind, q, duration_secs)?;
        self.last_target = Some(*q);
        if servo {
            self.commanded = Some(*q);
            return Ok(());
        }
        self.commanded = None;
        self.wait_for(|s| s.ack == seq, limit, duration_secs)
    }

    /// Waits until the program has finished the last target and the arm has come to rest:
    /// on the target, or still for 5 states in a row (servoj's filter lets the arm arrive
    /// after the stream ends, about its lookahead time later; a real arm may stop a
    /// little off), at most 2 s.
    fn settle(&mut self) -> Result<(), UrError> {
        let seq = self.seq;
        let target = self.last_target;
        // The last distinct state's time and joints, and how many in a row were still.
        let still = std::cell::Cell::new((f64::NAN, JointVector::zeros(), 0usize));
        self.wait_for(
            |s| {
                if s.ack != seq {
                    return false;
                }
                if target.is_none_or(|q| (s.q - q).amax() < SETTLED_RAD) {
                    return true;
                }
                let (t, q, n) = still.get();
                if s.t != t {
                    let n = if (s.q - q).amax() < STILL_RAD {
                        n + 1
                    } else {
                        0
                    };
                    still.set((s.t, s.q, n));
                }
                still.get().2 >= 5
            },
            Duration::from_secs(2),
            0.0,
        )?;
        self.commanded = None;
        Ok(())
    }

    /// The controller's own contact detection: [`probe_program`], then the motion program
    /// again.
    fn probe_contact(
        &mut self,
        probe: &ContactProbe,
    ) -> Option<Result<Option<JointVector>, UrError>> {
        let found = self.run_probe(probe);
        if found.is_err() {
            // The probe program may still be moving: stop the arm where it is.
            let _ = self.stop();
        }
        Some(found)
    }

    fn set_mode(&mut self, mode: Mode) -> Result<(), UrError> {
        match mode {
            Mode::FreeDrive => self.upload(free_drive_program(self.info.version)),
            Mode::Program => self.start_program(),
        }
    }

    fn stop(&mut self) -> Result<(), UrError> {
        // A new program replaces the motion program: the arm stops where it is.
        self.commanded = None;
        self.last_target = None;
        self.upload("stopj(2.0)\n")
    }

    fn time_secs(&self) -> f64 {
        lock(&self.latest).values.map_or(0.0, |v| v.t - self.t0)
    }

    /// The control ticks the controller idled inside servo streams (it had finished every
    /// step sent and the next one was still to come), as its program counted them.
    fn late_commands(&self) -> usize {
        let now = lock(&self.latest)
            .values
            .map_or(0, |s| usize::try_from(s.idle_in_streams).unwrap_or(0));
        self.late + now
    }

    fn drain_states(&mut self) -> Vec<RobotState> {
        let t0 = self.t0;
        std::mem::take(&mut lock(&self.latest).recorded)
            .into_iter()
            .map(|s| RobotState {
                t_secs: s.t_secs - t0,
                ..s
            })
            .collect()
    }
}

impl Drop for UrBackend {
    fn drop(&mut self) {
        self.stop_reader.store(true, Ordering::Relaxed);
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        if let Some(r) = self.messages.take() {
            let _ = r.join();
        }
    }
}
