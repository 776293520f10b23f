use std::io::{BufRead, BufReader, Read, Write};
use std::net::{IpAddr, Ipv4Addr, TcpStream};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng, rngs::SmallRng};
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, JointVector};
use urdraw_sim_server::controller::ControllerState;
use urdraw_sim_server::server::{Ports, ServerConfig, SimServer};
use urdraw_ur::rtde::{self, DataType, Package, Value};

/// The network tests run one at a time: timing assertions must not compete for two cores.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

pub(crate) fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

pub(crate) const Q0: [f64; 6] = [0.1, -1.2, 1.3, -1.6, -1.57, 0.2];

/// ur_rtde 1.6.5's default receive recipe for a 5.11 controller (58 names), with its
/// trailing comma.
const UR_RTDE_NAMES: &str = "timestamp,target_q,target_qd,target_qdd,target_current,target_moment,actual_q,actual_qd,actual_current,joint_control_output,actual_TCP_pose,actual_TCP_speed,actual_TCP_force,target_TCP_pose,target_TCP_speed,actual_digital_input_bits,joint_temperatures,actual_execution_time,robot_mode,joint_mode,safety_mode,actual_tool_accelerometer,speed_scaling,target_speed_fraction,actual_momentum,actual_main_voltage,actual_robot_voltage,actual_robot_current,actual_joint_voltage,actual_digital_output_bits,runtime_state,standard_analog_input0,standard_analog_input1,standard_analog_output0,standard_analog_output1,robot_status_bits,safety_status_bits,ft_raw_wrench,payload,payload_cog,payload_inertia,output_int_register_2,output_int_register_12,output_int_register_13,output_int_register_14,output_int_register_15,output_int_register_16,output_int_register_17,output_int_register_18,output_int_register_19,output_double_register_12,output_double_register_13,output_double_register_14,output_double_register_15,output_double_register_16,output_double_register_17,output_double_register_18,output_double_register_19,";

fn server(cb3: bool) -> SimServer {
    server_at(cb3, Q0)
}

/// A server on loopback, on ports the operating system finds free.
fn server_at(cb3: bool, q: [f64; 6]) -> SimServer {
    let state = ControllerState::new(
        DhModel::ur5(),
        tool0_from_pen(),
        JointVector::from(q),
        [5, 11, 1, 108_318],
    );
    let config = ServerConfig {
        host: IpAddr::V4(Ipv4Addr::LOCALHOST),
        cb3,
        ports: Ports::any(),
        world: None,
    };
    SimServer::start(state, config).expect("bind on loopback")
}

/// An e-Series controller at `q` whose safety box is as large as the arm's reach (the
/// program moves where it likes).
fn large_cell_state(q: [f64; 6]) -> ControllerState {
    let mut state = ControllerState::new(
        DhModel::ur5(),
        tool0_from_pen(),
        JointVector::from(q),
        [5, 11, 1, 108_318],
    );
    state.safety_box_in_table_m = Some(([-2.0; 3], [2.0; 3]));
    state
}

/// [`server_at`] the [`large_cell_state`].
pub(crate) fn server_in_a_large_cell(q: [f64; 6]) -> SimServer {
    let state = large_cell_state(q);
    let config = ServerConfig {
        host: IpAddr::V4(Ipv4Addr::LOCALHOST),
        cb3: false,
        ports: Ports::any(),
        world: None,
    };
    SimServer::start(state, config).expect("bind on loopback")
}

fn addr(s: &SimServer, name: &str) -> std::net::SocketAddr {
    s.addresses.iter().find(|(n, _)| *n == name).unwrap().1
}

/// A minimal RTDE client on the codec, with the official client's strict checks.
struct Client {
    stream: TcpStream,
    buffer: Vec<u8>,
}

impl Client {
    fn connect(s: &SimServer) -> Client {
        let stream = TcpStream::connect(addr(s, "rtde")).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(1)))
            .unwrap();
        Client {
            stream,
            buffer: Vec::new(),
        }
    }
    fn send(&mut self, p: &Package) {
        self.stream.write_all(&p.encode()).unwrap();
    }
    fn raw(&mut self) -> Vec<u8> {
        loop {
            if let Some(size) = rtde::frame_size(&self.buffer).unwrap()
                && self.buffer.len() >= size
            {
                return self.buffer.drain(..size).collect();
            }
            let mut chunk = [0u8; 4096];
            let n = self.stream.read(&mut chunk).expect("a reply within 1 s");
            assert!(n > 0, "the server closed the connection");
            self.buffer.extend_from_slice(&chunk[..n]);
        }
    }
    fn recv(&mut self) -> Package {
        rtde::decode(&self.raw(), false).unwrap()
    }
    fn handshake(&mut self) {
        self.send(&Package::RequestProtocolVersion(2));
        let r = self.raw();
        assert_eq!(r.len(), 4, "V reply is exactly 1 byte of payload");
        assert_eq!(
            rtde::decode(&r, false).unwrap(),
            Package::ProtocolVersionReply(true)
        );
        self.send(&Package::GetUrControlVersion);
        let r = self.raw();
        assert_eq!(r.len(), 3 + 16, "v reply is exactly 16 bytes");
        assert_eq!(
            rtde::decode(&r, false).unwrap(),
            Package::UrControlVersion([5, 11, 1, 108_318])
        );
    }
    fn outputs(&mut self, frequency: f64, names: &str) -> Vec<String> {
        let names: Vec<String> = names.split(',').map(str::to_string).collect();
        self.send(&Package::SetupOutputs { frequency, names });
        match self.recv() {
            Package::OutputsReply { recipe, types } => {
                assert_eq!(recipe, 1);
                types
            }
            other => panic!("{other:?}"),
        }
    }
    fn start(&mut self) {
        self.send(&Package::Start);
        let r = self.raw();
        assert_eq!(r.len(), 4, "S reply is exactly 1 byte");
        assert_eq!(rtde::decode(&r, false).unwrap(), Package::StartReply(true));
    }
    fn data(&mut self, types: &[DataType]) -> Vec<Value> {
        loop {
            if let Package::Data { recipe, payload } = self.recv() {
                assert_eq!(recipe, 1);
                return rtde::decode_fields(types, &payload).unwrap();
            }
        }
    }
}

fn types_of(strings: &[String]) -> Vec<DataType> {
    strings
        .iter()
        .map(|t| DataType::parse(t).unwrap())
        .collect()
}

#[test]
fn rtde_streams_the_state_inputs_work_before_start_and_garbage_closes_one_connection() {
    let _serial = serial();
    let s = server(false);
    // ur_rtde's 58-variable recipe: every name known, with UR's type, streamed at 500 Hz.
    let mut c = Client::connect(&s);
    c.handshake();
    let types = c.outputs(500.0, UR_RTDE_NAMES);
    assert_eq!(types.len(), 58);
    assert!(
        types.iter().all(|t| DataType::parse(t).is_some()),
        "{types:?}"
    );
    let dt = types_of(&types);
    c.start();
    let first = c.data(&dt);
    assert_eq!(first[6], Value::Vector6d(Q0), "actual_q");
    let Value::Double(t0) = first[0] else {
        panic!()
    };
    assert!(t0 > 40.0, "timestamp as of a booted controller");
    assert_eq!(first[18], Value::Int32(3), "robot_mode POWER_OFF");
    assert_eq!(first[20], Value::Int32(1), "safety_mode NORMAL");
    // Rate: 250 packages in about half a second, one per control tick, none skipped.
    let start = Instant::now();
    let mut stamps = Vec::new();
    for _ in 0..250 {
        let Value::Double(t) = c.data(&dt)[0] else {
            panic!("timestamp")
        };
        stamps.push(t);
    }
    let elapsed = start.elapsed().as_secs_f64();
    assert!(
        (0.4..0.65).contains(&elapsed),
        "250 packages at 500 Hz took {elapsed} s"
    );
    for w in stamps.windows(2) {
        assert!(
            (w[1] - w[0] - 0.002).abs() < 1e-9,
            "consecutive packages stamped {} and {}",
            w[0],
            w[1]
        );
    }

    // Unknown names: NOT_FOUND and no stream.
    let mut bad = Client::connect(&s);
    bad.handshake();
    let types = bad.outputs(125.0, "timestamp,no_such_variable");
    assert_eq!(types, ["DOUBLE", "NOT_FOUND"]);

    // Inputs before S (ur_rtde's IO interface never starts), then read back as outputs.
    let mut io = Client::connect(&s);
    io.send(&Package::RequestProtocolVersion(2));
    assert_eq!(io.recv(), Package::ProtocolVersionReply(true));
    io.send(&Package::SetupInputs(vec![
        "input_int_register_18".into(),
        "input_double_register_18".into(),
    ]));
    let Package::InputsReply { recipe, types } = io.recv() else {
        panic!()
    };
    assert_eq!(
        (recipe, types.clone()),
        (1, vec!["INT32".to_string(), "DOUBLE".to_string()])
    );
    let mut payload = Vec::new();
    Value::Int32(7).encode(&mut payload);
    Value::Double(2.5).encode(&mut payload);
    io.send(&Package::Data { recipe: 1, payload });
    // A second client cannot take the same inputs.
    let mut other = Client::connect(&s);
    other.send(&Package::SetupInputs(vec!["input_int_register_18".into()]));
    let Package::InputsReply { recipe, types } = other.recv() else {
        panic!()
    };
    assert_eq!((recipe, types), (0, vec!["IN_USE".to_string()]));
    let deadline = Instant::now() + Duration::from_secs(1);
    while s.state().input_int[18] != 7 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(
        (s.state().input_int[18], s.state().input_double[18]),
        (7, 2.5)
    );
    let mut reader = Client::connect(&s);
    reader.handshake();
    let types = reader.outputs(125.0, "input_int_register_18,input_double_register_18");
    reader.start();
    assert_eq!(
        reader.data(&types_of(&types)),
        [Value::Int32(7), Value::Double(2.5)]
    );

    // Garbage and half packages on every port while `c` streams: no gap over 10 ms.
    let targets: Vec<std::net::SocketAddr> =
        ["rtde", "dashboard", "primary", "secondary", "realtime"]
            .iter()
            .map(|n| addr(&s, n))
            .collect();
    let vandal = std::thread::spawn(move || {
        let mut rng = SmallRng::seed_from_u64(7);
        for k in 0..25 {
            if let Ok(mut g) = TcpStream::connect(targets[k % targets.len()]) {
                let junk: Vec<u8> = match k % 3 {
                    0 => (0..rng.random_range(1..2000))
                        .map(|_| rng.random())
                        .collect(),
                    1 => vec![0x00, 0x10, b'O', 0x40], // a half package, then close
                    _ => vec![0xff, 0xff, b'U'],       // oversized
                };
                let _ = g.write_all(&junk);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    });
    // The stream's own clock: consecutive packages stamped one period apart (none dropped);
    // arrival times include this test thread's scheduling on two busy cores, so they get a
    // loose sanity bound.
    let mut last_stamp: Option<f64> = None;
    let mut worst_stamp: f64 = 0.0;
    let mut last = Instant::now();
    let mut worst = Duration::ZERO;
    let until = Instant::now() + Duration::from_millis(600);
    while Instant::now() < until {
        let values = c.data(&dt);
        let Value::Double(stamp) = values[0] else {
            panic!("timestamp")
        };
        if let Some(prev) = last_stamp {
            worst_stamp = worst_stamp.max(stamp - prev);
        }
        last_stamp = Some(stamp);
        let now = Instant::now();
        worst = worst.max(now - last);
        last = now;
    }
    vandal.join().unwrap();
    assert!(
        worst_stamp < 0.0021,
        "the good client's stream has a {:.1} ms gap",
        worst_stamp * 1e3
    );
    assert!(
        worst < Duration::from_millis(50),
        "the good client waited {worst:?} for a package"
    );

    // Pause and start again: the reply comes whole after the last data package, nothing
    // follows it, and the stream resumes one period apart.
    c.send(&Package::Pause);
    loop {
        match c.recv() {
            Package::Data { .. } => {}
            Package::PauseReply(true) => break,
            other => panic!("{other:?}"),
        }
    }
    c.stream
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    assert!(
        c.buffer.is_empty() && c.stream.read(&mut [0u8; 1]).is_err(),
        "data after the pause reply"
    );
    c.stream
        .set_read_timeout(Some(Duration::from_secs(1)))
        .unwrap();
    c.start();
    let stamps: Vec<f64> = (0..50)
        .map(|_| match c.data(&dt)[0] {
            Value::Double(t) => t,
            _ => panic!("timestamp"),
        })
        .collect();
    assert!(
        stamps
            .windows(2)
            .all(|w| (w[1] - w[0] - 0.002).abs() < 1e-9),
        "{stamps:?}"
    );

    // A client that stops reading for a while loses packages, never the framing: once it
    // reads again, every package decodes and time only moves forward.
    let mut slow = Client::connect(&s);
    slow.handshake();
    let slow_types = types_of(&slow.outputs(500.0, UR_RTDE_NAMES));
    slow.start();
    std::thread::sleep(Duration::from_millis(1500));
    let mut previous = 0.0;
    for _ in 0..1000 {
        let Value::Double(t) = slow.data(&slow_types)[0] else {
            panic!("timestamp")
        };
        assert!(t > previous, "{t} after {previous}");
        previous = t;
    }
    s.shutdown();
}

#[test]
fn dashboard_commands_change_the_state() {
    let _serial = serial();
    let s = server(false);
    let stream = TcpStream::connect(addr(&s, "dashboard")).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let mut writer = stream.try_clone().unwrap();
    let mut reader = BufReader::new(stream);
    let mut line = String::new();
    reader.read_line(&mut line).unwrap();
    assert_eq!(line, "Connected: Universal Robots Dashboard Server\n");
    let mut ask = |cmd: &str| -> String {
        writer.write_all(format!("{cmd}\n").as_bytes()).unwrap();
        let mut reply = String::new();
        reader.read_line(&mut reply).unwrap();
        reply.trim_end().to_string()
    };
    assert_eq!(ask("robotmode"), "Robotmode: POWER_OFF");
    assert_eq!(ask("play"), "Failed to execute: play");
    assert_eq!(ask("power on"), "Powering on");
    assert_eq!(ask("robotmode"), "Robotmode: IDLE");
    assert_eq!(ask("brake release"), "Brake releasing");
    assert_eq!(ask("robotmode"), "Robotmode: RUNNING");
    assert_eq!(ask("play"), "Starting program");
    assert_eq!(ask("programState"), "PLAYING urdraw.urp");
    assert_eq!(ask("running"), "Program running: true");
    assert_eq!(ask("pause"), "Pausing program");
    assert_eq!(ask("programState"), "PAUSED urdraw.urp");
    assert_eq!(ask("stop"), "Stopped");
    assert_eq!(ask("running"), "Program running: false");
    assert_eq!(ask("safetymode"), "Safetymode: NORMAL");
    assert!(ask("PolyscopeVersion").starts_with("URSoftware 5.11.1.108318"));
    assert_eq!(ask("version"), "5.11.1.108318");
    assert_eq!(ask("get robot model"), "UR5");
    assert_eq!(ask("is in remote control"), "true");
    assert!(ask("get serial number").chars().all(|c| c.is_ascii_digit()));
    assert_eq!(
        ask("load /programs/t.urp"),
        "Loading program: /programs/t.urp"
    );
    assert_eq!(ask("get loaded program"), "Loaded program: /programs/t.urp");
    s.with_state(|st| st.safety_mode = urdraw_sim_server::controller::SafetyMode::ProtectiveStop);
    assert_eq!(ask("safetymode"), "Safetymode: PROTECTIVE_STOP");
    assert_eq!(ask("unlock protective stop"), "Protective stop releasing");
    assert_eq!(ask("safetymode"), "Safetymode: NORMAL");
    // The emergency stop cuts the arm's power; the dashboard can neither clear it nor power
    // the arm on until it is released, and then the arm is still off.
    assert_eq!(ask("robotmode"), "Robotmode: RUNNING");
    s.emergency_stop();
    assert_eq!(ask("safetymode"), "Safetymode: ROBOT_EMERGENCY_STOP");
    assert_eq!(ask("robotmode"), "Robotmode: POWER_OFF");
    assert_eq!(ask("running"), "Program running: false");
    assert!(ask("unlock protective stop").starts_with("Cannot unlock"));
    assert!(ask("restart safety").starts_with("Cannot restart safety"));
    assert!(ask("power on").starts_with("Failed to execute: power on"));
    assert!(ask("brake release").starts_with("Failed to execute: brake release"));
    assert_eq!(ask("robotmode"), "Robotmode: POWER_OFF");
    assert_eq!(ask("safetymode"), "Safetymode: ROBOT_EMERGENCY_STOP");
    s.release_emergency_stop();
    assert_eq!(ask("safetymode"), "Safetymode: NORMAL");
    assert_eq!(ask("robotmode"), "Robotmode: POWER_OFF");
    assert_eq!(ask("power on"), "Powering on");
    assert_eq!(ask("brake release"), "Brake releasing");
    assert_eq!(ask("robotmode"), "Robotmode: RUNNING");
    assert_eq!(ask("close safety popup"), "closing safety popup");
    assert_eq!(ask("power off"), "Powering off");
    assert_eq!(ask("robotmode"), "Robotmode: POWER_OFF");
    assert_eq!(ask("frobnicate"), "could not understand: 'frobnicate'");
    assert_eq!(ask("quit"), "Disconnected");
    s.shutdown();
}

/// A primary/secondary client: collects decoded packages.
struct PrimaryClient {
    stream: TcpStream,
    buffer: Vec<u8>,
}

impl PrimaryClient {
    fn connect(s: &SimServer, port: &str) -> PrimaryClient {
        let stream = TcpStream::connect(addr(s, port)).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        PrimaryClient {
            stream,
            buffer: Vec::new(),
        }
    }
    fn next(&mut self) -> urdraw_ur::primary::Primary {
        loop {
            if let Some(p) = urdraw_ur::primary::take_package(&mut self.buffer).unwrap() {
                return urdraw_ur::primary::decode(&p).expect("a well-formed package");
            }
            let mut chunk = [0u8; 4096];
            let n = self.stream.read(&mut chunk).expect("a package within 2 s");
            assert!(n > 0, "closed");
            self.buffer.extend_from_slice(&chunk[..n]);
        }
    }
    fn send(&mut self, script: &str) {
        self.stream.write_all(script.as_bytes()).unwrap();
    }
    /// Waits for a message matching `want` (skipping robot state), bounded.
    fn wait_for(
        &mut self,
        want: impl Fn(&urdraw_ur::primary::Primary) -> bool,
    ) -> urdraw_ur::primary::Primary {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            assert!(Instant::now() < deadline, "no such message within 5 s");
            let p = self.next();
            if want(&p) {
                return p;
            }
        }
    }
}

pub(crate) fn power_up(s: &SimServer) {
    s.with_state(|st| {
        st.dashboard("power on");
        st.dashboard("brake release");
    });
}

#[test]
fn primary_streams_version_state_and_kinematics_and_runs_programs() {
    let _serial = serial();
    use urdraw_ur::primary::Primary;
    // Start inside the default safety cell.
    let q0 = [2.7498, -1.0955, 1.668, 0.9983, 1.5708, -1.9626];
    let state = ControllerState::new(
        DhModel::ur5(),
        tool0_from_pen(),
        JointVector::from(q0),
        [5, 11, 1, 108_318],
    );
    let config = ServerConfig {
        host: IpAddr::V4(Ipv4Addr::LOCALHOST),
        cb3: false,
        ports: Ports::any(),
        world: None,
    };
    let s = SimServer::start(state, config).unwrap();
    let mut c = PrimaryClient::connect(&s, "secondary");
    assert_eq!(
        c.next(),
        Primary::Version([5, 11, 1, 108_318]),
        "VERSION comes first"
    );
    let Primary::RobotState {
        robot_mode,
        q_actual,
        dh,
    } = c.wait_for(|p| matches!(p, Primary::RobotState { .. }))
    else {
        panic!()
    };
    assert_eq!(robot_mode, Some(3));
    assert_eq!(q_actual, Some(q0));
    let dh = dh.expect("kinematics info");
    assert_eq!(
        dh.a_m,
        *DhModel::ur5().a_m(),
        "KinematicsInfo carries the model's D-H a"
    );
    assert_eq!(dh.d_m, *DhModel::ur5().d_m());
    // The realtime package: 1,116 bytes with q_actual.
    let mut rt = TcpStream::connect(addr(&s, "realtime")).unwrap();
    rt.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let mut pkg = vec![0u8; urdraw_ur::primary::REALTIME_SIZE];
    rt.read_exact(&mut pkg).unwrap();
    assert_eq!(urdraw_ur::primary::decode_realtime_q(&pkg), Some(q0));

    // A program with an unknown function is rejected with line and column, and nothing runs.
    c.send("def bad():\n  movej([0,0,0,0,0,0])\n  launch_rocket()\nend\n");
    let e = c.wait_for(|p| matches!(p, Primary::RuntimeException(..)));
    assert_eq!(
        e,
        Primary::RuntimeException(3, 3, "unknown function `launch_rocket`".into())
    );
    assert_eq!(s.state().q, JointVector::from(q0));
    // A powered-off robot does not move: a runtime error.
    c.send("movej([2.75,-1.1,1.67,1.0,1.5708,-1.96], v=0.5)\n");
    let Primary::RuntimeException(_, _, text) =
        c.wait_for(|p| matches!(p, Primary::RuntimeException(..)))
    else {
        panic!()
    };
    assert!(text.contains("not running"), "{text}");

    // Powered: a program with variables, a loop and registers moves the robot, between KEY
    // messages, and reports through textmsg.
    power_up(&s);
    s.with_state(|st| st.input_double[5] = 0.02);
    c.send(concat!(
        "def walk():\n",
        "  q = get_actual_joint_positions()\n",
        "  step = read_input_float_register(5)\n",
        "  i = 0\n",
        "  while i < 3:\n",
        "    q = [q[0] + step, q[1], q[2], q[3], q[4], q[5]]\n",
        "    servoj(q, t=0.1)\n",
        "    i = i + 1\n",
        "  end\n",
        "  sleep(0.3)\n",
        "  if i == 3:\n",
        "    write_output_integer_register(24, i)\n",
        "  else:\n",
        "    textmsg(\"wrong\")\n",
        "  end\n",
        "  textmsg(\"walked \", i)\n",
        "end\n"
    ));
    c.wait_for(|p| *p == Primary::Key("PROGRAM_XXX_STARTED".into(), "walk".into()));
    assert_eq!(
        c.wait_for(|p| matches!(p, Primary::Text(..))),
        Primary::Text("walked 3".into())
    );
    c.wait_for(|p| *p == Primary::Key("PROGRAM_XXX_STOPPED".into(), "walk".into()));
    let q = s.state().q;
    assert!((q[0] - (q0[0] + 0.06)).abs() < 1e-12, "{q:?}");
    assert_eq!(s.state().output_int[24], 3);

    // A new def program replaces the running one.
    c.send("def slow():\n  sleep(30)\nend\n");
    c.wait_for(|p| *p == Primary::Key("PROGRAM_XXX_STARTED".into(), "slow".into()));
    c.send("def fast():\n  textmsg(\"fast\")\nend\n");
    c.wait_for(|p| *p == Primary::Key("PROGRAM_XXX_STOPPED".into(), "slow".into()));
    assert_eq!(
        c.wait_for(|p| matches!(p, Primary::Text(..))),
        Primary::Text("fast".into())
    );

    // A move that takes the arm out of the safety box is a protective stop, and the dashboard
    // sees it until it is unlocked.
    c.send("movej([2.7498,-0.2,1.668,0.9983,1.5708,-1.9626], v=0.5)\n");
    let Primary::Text(t) =
        c.wait_for(|p| matches!(p, Primary::Text(t) if t.starts_with("protective stop")))
    else {
        panic!()
    };
    assert!(t.contains("safety box"), "{t}");
    assert_eq!(
        s.with_state(|st| st.dashboard("safetymode").0),
        "Safetymode: PROTECTIVE_STOP"
    );
    let stopped_at = s.state().q;
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(s.state().q, stopped_at, "the robot stays where it stopped");
    assert_eq!(
        s.with_state(|st| st.dashboard("unlock protective stop").0),
        "Protective stop releasing"
    );
    assert_eq!(
        s.with_state(|st| st.dashboard("safetymode").0),
        "Safetymode: NORMAL"
    );
    // Too fast for the joint's speed limit: a protective stop too.
    c.send("movej([2.7498,-1.0955,1.668,0.9983,1.5708,-1.0], t=0.05)\n");
    let Primary::Text(t) =
        c.wait_for(|p| matches!(p, Primary::Text(t) if t.starts_with("protective stop")))
    else {
        panic!()
    };
    assert!(t.contains("rad/s"), "{t}");
    s.shutdown();
}

#[test]
fn a_servoj_stream_moves_the_arm_every_control_tick_through_the_filter() {
    let _serial = serial();
    use urdraw_ur::primary::Primary;
    // Start inside the default safety cell.
    let q0 = [2.7498, -1.0955, 1.668, 0.9983, 1.5708, -1.9626];
    let s = server_at(false, q0);
    power_up(&s);
    let mut c = Client::connect(&s);
    c.handshake();
    let dt = types_of(&c.outputs(500.0, "timestamp,actual_q,actual_qd"));
    c.start();
    // (time, joint 1 from its start, its speed) of the next package.
    let mut state = || {
        let v = c.data(&dt);
        let (Value::Double(t), Value::Vector6d(q), Value::Vector6d(qd)) = (&v[0], &v[1], &v[2])
        else {
            panic!("{v:?}")
        };
        (*t, q[0] - q0[0], qd[0])
    };
    // One state at rest before the program is sent: on a loaded machine the stream's first
    // package can otherwise come after the arm has started.
    let at_rest = state();
    assert_eq!(
        (at_rest.1, at_rest.2),
        (0.0, 0.0),
        "the arm moved before the program"
    );
    let mut states = vec![at_rest];
    // 300 targets 0.1 mrad apart, one per 2 ms tick (0.05 rad/s), then the program waits.
    let steps = 300;
    let mut program = PrimaryClient::connect(&s, "secondary");
    program.send(&format!(
        concat!(
            "def stream():\n",
            "  q = get_actual_joint_positions()\n",
            "  i = 0\n",
            "  while i < {steps}:\n",
            "    i = i + 1\n",
            "    servoj([q[0] + 0.0001 * i, q[1], q[2], q[3], q[4], q[5]], t=0.002)\n",
            "  end\n",
            "  sleep(0.5)\n",
            "end\n"
        ),
        steps = steps
    ));
    // Every tick's state, until the arm has arrived at the last target and stopped.
    let end = 0.0001 * steps as f64;
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let (t, dq, qd) = state();
        states.push((t, dq, qd));
        if (dq - end).abs() < 1e-9 && qd == 0.0 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the arm did not arrive in 5 s: {:?}",
            states.last()
        );
    }
    let first = states
        .iter()
        .position(|(_, dq, _)| *dq > 0.0)
        .expect("the arm moved");
    let moving = &states[first - 1..];
    // One state per control tick, the arm moving in every one until it arrives.
    for w in moving.windows(2) {
        assert!((w[1].0 - w[0].0 - 0.002).abs() < 1e-9, "{w:?}");
    }
    let arrived = moving
        .iter()
        .position(|(_, dq, _)| (dq - end).abs() < 1e-9)
        .unwrap();
    assert!(moving[1..arrived].iter().all(|(_, _, qd)| *qd > 0.0));
    // The lookahead (0.1 s) ramps the speed up: from rest to 0.05 rad/s in about 0.1 s,
    // never faster than a little over 0.05/0.1 = 0.5 rad/s², where a jump to the stream's
    // speed in one tick would be 25.
    let worst_accel = moving
        .windows(2)
        .map(|w| (w[1].2 - w[0].2).abs() / 0.002)
        .fold(0.0, f64::max);
    assert!(worst_accel < 0.6, "{worst_accel} rad/s²");
    // In the middle of the stream the arm moves at the stream's speed, about half the
    // lookahead behind it (0.05 s · 0.05 rad/s = 2.5 mrad).
    let (t0, _, _) = moving[0];
    for (t, dq, qd) in &moving[75..250] {
        assert!((qd - 0.05).abs() < 1e-6, "actual_qd {qd} at {t}");
        let stream = 0.05 * (t - t0);
        let lag = stream - dq;
        assert!((lag - 0.0025).abs() < 2e-4, "lag {lag} at {t}");
    }
    // servoj's filter parameters are range-checked, as on a UR.
    program.send("servoj(get_actual_joint_positions(), t=0.002, lookahead_time=0.5)\n");
    let Primary::RuntimeException(_, _, text) =
        program.wait_for(|p| matches!(p, Primary::RuntimeException(..)))
    else {
        panic!()
    };
    assert!(text.contains("lookahead_time 0.5"), "{text}");
    // A jump in the targets (5 mrad in one tick, 2.5 rad/s) smoothed over the shortest
    // lookahead (0.03 s) is an acceleration beyond the hardware's (83 rad/s² > 40): a
    // protective stop.
    program.send(&format!(
        "def jump():\n  servoj([{}, {}, {}, {}, {}, {}], t=0.002, lookahead_time=0.03)\nend\n",
        q0[0] + end + 0.005,
        q0[1],
        q0[2],
        q0[3],
        q0[4],
        q0[5]
    ));
    let Primary::Text(t) =
        program.wait_for(|p| matches!(p, Primary::Text(t) if t.starts_with("protective stop")))
    else {
        panic!()
    };
    assert!(
        t.contains("joint 1 would accelerate at")
            && t.contains("over its hardware limit 40.0 rad/s²"),
        "{t}"
    );
    s.shutdown();
}

#[test]
fn free_drive_uses_freedrive_mode_from_5_10_and_teach_mode_before() {
    use urdraw_ur_client::backend::free_drive_program;
    for (version, builtin) in [
        ([5, 11, 1, 0], "freedrive_mode()"),
        ([5, 10, 0, 0], "freedrive_mode()"),
        ([6, 0, 0, 0], "freedrive_mode()"),
        ([5, 9, 4, 0], "teach_mode()"),
        ([3, 15, 7, 0], "teach_mode()"),
    ] {
        let program = free_drive_program(version);
        assert!(program.contains(builtin), "{version:?}: {program}");
        // The virtual controller accepts it (it is parsed before it runs).
        assert!(urdraw_ur::script::parse(program).is_ok(), "{program}");
    }
    // The motion program carries servoj's parameters.
    use urdraw_ur_client::backend::{ServoSettings, servo_program};
    let program = servo_program(
        &ServoSettings {
            lookahead_time_secs: 0.05,
            gain: 1000.0,
        },
        7,
    );
    assert!(
        program.contains("servoj(q, t=t, lookahead_time=0.05, gain=1000.0)")
            && program.contains("write_output_integer_register(27, 7)"),
        "{program}"
    );
    assert!(urdraw_ur::script::parse(&program).is_ok(), "{program}");
    assert!(
        ServoSettings {
            lookahead_time_secs: 0.5,
            gain: 300.0
        }
        .validate()
        .is_err()
    );
}

#[test]
fn a_protective_stop_mid_drawing_ends_the_run_naming_the_waypoint() {
    let _serial = serial();
    use urdraw_control::controller::{Method, StepContext};
    use urdraw_control::safety::{Safety, SafetyConfig};
    use urdraw_control::task_t;
    use urdraw_control::{DriveOptions, NullSink, RunStatus};
    use urdraw_kin::fk;
    let q0 = task_t::default_start_joints();
    let state = ControllerState::new(DhModel::ur5(), tool0_from_pen(), q0, [5, 11, 1, 108_318]);
    let config = ServerConfig {
        host: IpAddr::V4(Ipv4Addr::LOCALHOST),
        cb3: false,
        ports: Ports::any(),
        world: None,
    };
    let s = SimServer::start(state, config).unwrap();
    let addresses = urdraw_ur_client::backend::UrAddresses {
        dashboard: addr(&s, "dashboard"),
        secondary: addr(&s, "secondary"),
        rtde: addr(&s, "rtde"),
    };
    let mut backend = urdraw_ur_client::backend::UrBackend::connect_to(
        addresses,
        true,
        urdraw_ur_client::backend::ServoSettings::default(),
    )
    .unwrap();
    assert_eq!(backend.info.version, [5, 11, 1, 108_318]);
    let dh = backend.info.dh.unwrap();
    assert_eq!(
        dh.a_m,
        *DhModel::ur5().a_m(),
        "the backend read the controller's D-H"
    );
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let plan = task_t::plan_t(
        &fk::base_from_tcp(&model, &pen, &q0),
        &fk::base_from_tcp(&model, &pen, &task_t::default_end_joints()),
        0.02,
    )
    .unwrap();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext {
        model: &model,
        tool0_from_tcp: &pen,
        safety: &safety,
    };
    let injector = {
        let deadline = Instant::now() + Duration::from_millis(800);
        std::thread::spawn(move || {
            std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
        })
    };
    // Run the drawing on another thread; inject the stop from this one.
    let handle = std::thread::scope(|scope| {
        let run = scope.spawn(|| {
            urdraw_control::run(
                &mut backend,
                &ctx,
                &plan,
                &DriveOptions::new(Method::Rr),
                &mut NullSink,
            )
        });
        injector.join().unwrap();
        s.with_state(|st| {
            st.safety_mode = urdraw_sim_server::controller::SafetyMode::ProtectiveStop
        });
        run.join().unwrap()
    });
    let RunStatus::Failed(failure) = &handle.status else {
        panic!("the run should stop")
    };
    let message = failure.to_string();
    assert!(message.contains("protective stop"), "{message}");
    assert!(message.contains("waypoint end"), "{message}");
    s.shutdown();
}

#[test]
fn an_rtde_watchdog_stops_the_program_when_its_input_goes_quiet() {
    let _serial = serial();
    use urdraw_sim_server::controller::ProgramState;
    let s = server(false);
    power_up(&s);
    // A client writes input_int_register_0 at about 50 Hz.
    let mut io = Client::connect(&s);
    io.send(&Package::RequestProtocolVersion(2));
    assert_eq!(io.recv(), Package::ProtocolVersionReply(true));
    io.send(&Package::SetupInputs(vec!["input_int_register_0".into()]));
    assert!(matches!(io.recv(), Package::InputsReply { recipe: 1, .. }));
    let write = |io: &mut Client, v: i32| {
        let mut payload = Vec::new();
        Value::Int32(v).encode(&mut payload);
        io.send(&Package::Data { recipe: 1, payload });
    };
    write(&mut io, 1);
    let mut c = PrimaryClient::connect(&s, "primary");
    c.send(
        "def guarded():\n  rtde_set_watchdog(\"input_int_register_0\", 10, \"stop\")\n  while True:\n    sync()\n  end\nend\n",
    );
    let playing = Instant::now() + Duration::from_secs(2);
    while s.state().program != ProgramState::Playing && Instant::now() < playing {
        std::thread::sleep(Duration::from_millis(1));
    }
    // Written in time (every 20 ms, the watchdog wants 100 ms): the program goes on.
    for k in 0..25 {
        write(&mut io, k);
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(s.state().program, ProgramState::Playing, "write {k}");
    }
    // Quiet: within 100 ms of controller time (and some host slack), the program stops.
    let quiet = Instant::now();
    while s.state().program == ProgramState::Playing && quiet.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(s.state().program, ProgramState::Stopped);
    let stopped_after = quiet.elapsed();
    assert!(
        stopped_after >= Duration::from_millis(60) && stopped_after < Duration::from_millis(600),
        "stopped {stopped_after:?} after the last write"
    );
    // `pause`: a program whose input goes quiet is paused (and goes on when played again).
    c.send(
        "def paused():\n  rtde_set_watchdog(\"input_int_register_0\", 10, \"pause\")\n  while True:\n    sync()\n  end\nend\n",
    );
    let deadline = Instant::now() + Duration::from_secs(2);
    while s.state().program != ProgramState::Paused && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(s.state().program, ProgramState::Paused);
    s.with_state(|st| st.dashboard("stop"));
    // UR's own RTDE examples write the action in capitals: taken as the controller does.
    c.send(
        "def paused_in_capitals():\n  rtde_set_watchdog(\"input_int_register_0\", 1, \"PAUSE\")\n  while True:\n    sync()\n  end\nend\n",
    );
    let deadline = Instant::now() + Duration::from_secs(2);
    while s.state().program != ProgramState::Playing && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    let quiet = Instant::now();
    while s.state().program == ProgramState::Playing && quiet.elapsed() < Duration::from_secs(4) {
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(s.state().program, ProgramState::Paused, "PAUSE");
    assert!(
        quiet.elapsed() >= Duration::from_millis(700),
        "paused after {:?}",
        quiet.elapsed()
    );
    s.with_state(|st| st.dashboard("stop"));
    // A watchdog with an action it does not know, or on a name that is no input, is refused.
    c.send("rtde_set_watchdog(\"actual_q\", 10, \"stop\")\n");
    let e = c.wait_for(|p| matches!(p, urdraw_ur::primary::Primary::RuntimeException(..)));
    assert!(format!("{e:?}").contains("not an RTDE input"), "{e:?}");
}

/// Waits (bounded) until the program is no longer playing.
fn wait_program_end(s: &SimServer, limit: Duration) {
    use urdraw_sim_server::controller::ProgramState;
    let deadline = Instant::now() + limit;
    // It starts first.
    while s.state().program != ProgramState::Playing && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    while s.state().program == ProgramState::Playing && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_ne!(s.state().program, ProgramState::Playing, "still running");
}

#[test]
fn a_programs_sockets_reach_only_the_client_that_sent_it() {
    let _serial = serial();
    let s = server(false);
    power_up(&s);
    let driver = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let other = std::net::TcpListener::bind("127.0.0.2:0").unwrap();
    other.set_nonblocking(true).unwrap();
    let (p1, p2) = (
        driver.local_addr().unwrap().port(),
        other.local_addr().unwrap().port(),
    );
    let mut c = PrimaryClient::connect(&s, "primary");
    c.send(&format!(
        "def sockets():
  ok_other = socket_open(\"127.0.0.2\", {p2}, \"other\")
  ok = socket_open(\"127.0.0.1\", {p1}, \"driver\")
  socket_send_int(42, \"driver\")
  got = socket_read_binary_integer(2, \"driver\", 1.0)
  late = socket_read_binary_integer(1, \"driver\", 0.05)
  write_output_integer_register(0, ok_other)
  write_output_integer_register(1, ok)
  write_output_integer_register(2, got[0])
  write_output_integer_register(3, got[1] * 10 + got[2])
  write_output_integer_register(4, late[0])
  socket_close(\"driver\")
  write_output_integer_register(5, socket_send_int(1, \"driver\"))
end
"
    ));
    let (mut conn, _) = driver.accept().unwrap();
    conn.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let mut word = [0u8; 4];
    conn.read_exact(&mut word).unwrap();
    assert_eq!(
        i32::from_be_bytes(word),
        42,
        "socket_send_int: big-endian int32"
    );
    // Two integers, the second one a moment later (the read waits for both, tick by tick).
    conn.write_all(&7i32.to_be_bytes()).unwrap();
    std::thread::sleep(Duration::from_millis(30));
    conn.write_all(&(-3i32).to_be_bytes()).unwrap();
    wait_program_end(&s, Duration::from_secs(5));
    let out = s.state().output_int;
    assert_eq!(
        out[0], 0,
        "socket_open to another address than the client's is refused"
    );
    assert!(
        matches!(other.accept(), Err(e) if e.kind() == std::io::ErrorKind::WouldBlock),
        "nothing connected to 127.0.0.2"
    );
    assert_eq!(out[1], 1, "socket_open to the client succeeds");
    assert_eq!((out[2], out[3]), (2, 67), "[count, 7, -3]");
    assert_eq!(out[4], 0, "a read that times out returns [0, …]");
    assert_eq!(out[5], 0, "a closed socket sends nothing");
}

#[test]
fn movec_follows_the_circle_through_its_via_point() {
    let _serial = serial();
    use urdraw_kin::fk;
    let q0 = [2.7498, -1.0955, 1.668, 0.9983, 1.5708, -1.9626];
    let s = server_in_a_large_cell(q0);
    power_up(&s);
    let tcp_of = |q: &JointVector| fk::base_from_tcp(&DhModel::ur5(), &tool0_from_pen(), q);
    let start = tcp_of(&JointVector::from(q0));
    let mut c = PrimaryClient::connect(&s, "primary");
    // Through start + (2, 2, 0) cm to start + (4, 0, 0) cm, orientation fixed (mode 1): a
    // half circle of radius 2 cm about start + (2, 0, 0) cm.
    c.send(
        "def arc():
  start = get_actual_tcp_pose()
  movec(pose_add(start, p[0.02, 0.02, 0, 0, 0, 0]), pose_add(start, p[0.04, 0, 0, 0, 0, 0]), a=0.5, v=0.05, r=0, mode=1)
end
",
    );
    let centre = start.translation() + nalgebra::Vector3::new(0.02, 0.0, 0.0);
    let mut worst: f64 = 0.0;
    let mut samples = 0;
    let deadline = Instant::now() + Duration::from_secs(10);
    use urdraw_sim_server::controller::ProgramState;
    while s.state().program != ProgramState::Playing && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    while s.state().program == ProgramState::Playing && Instant::now() < deadline {
        let p = tcp_of(&s.state().q).translation();
        worst = worst.max(((p - centre).norm() - 0.02).abs());
        worst = worst.max((p.z - start.translation().z).abs());
        samples += 1;
        std::thread::sleep(Duration::from_millis(2));
    }
    let end = tcp_of(&s.state().q);
    let want = start.translation() + nalgebra::Vector3::new(0.04, 0.0, 0.0);
    assert!(
        samples > 100,
        "the arc takes over 0.2 s at 5 cm/s: {samples} samples"
    );
    assert!(worst < 1e-6, "off the circle by {worst} m");
    assert!((end.translation() - want).norm() < 1e-9, "ends at pose_to");
    let turned = (end.rotation().transpose() * start.rotation()).angle();
    assert!(
        turned < 1e-9,
        "mode 1 keeps the orientation: turned {turned} rad"
    );
}

#[test]
fn state_settings_and_kinematics_builtins_give_their_documented_results() {
    let _serial = serial();
    use urdraw_kin::{Pose, fk};
    use urdraw_sim_server::controller::SafetyMode;
    let q0 = [2.7498, -1.0955, 1.668, 0.9983, 1.5708, -1.9626];
    let s = server_at(false, q0);
    power_up(&s);
    s.with_state(|st| st.external_wrench = [1.0, -2.0, 3.0, 0.1, 0.2, 0.3]);
    let mut c = PrimaryClient::connect(&s, "primary");
    c.send(
        "def builtins():
  a = p[0.1, 0.2, 0.3, 0, 0, 0.5]
  b = p[0.01, 0.02, 0.03, 0.2, 0, 0]
  added = pose_add(a, b)
  back = pose_sub(added, b)
  flange = get_actual_tool_flange_pose()
  offset = get_tcp_offset()
  i = 0
  while i < 6:
    write_output_float_register(i, added[i])
    write_output_float_register(6 + i, back[i])
    write_output_float_register(12 + i, flange[i])
    write_output_float_register(18 + i, offset[i])
    i = i + 1
  end
  write_output_integer_register(0, get_inverse_kin_has_solution(get_actual_tcp_pose()))
  write_output_integer_register(1, get_inverse_kin_has_solution(p[3, 0, 0, 0, 0, 0]))
  write_output_integer_register(2, is_within_safety_limits(get_actual_joint_positions()))
  write_output_integer_register(3, is_within_safety_limits([7, -1.0955, 1.668, 0.9983, 1.5708, -1.9626]))
  sync()
  write_output_integer_register(4, is_steady())
  q = get_actual_joint_positions()
  q[0] = q[0] + 0.05
  movej(q, a=1.4, v=1.05)
  write_output_integer_register(5, is_steady())
  sync()
  sync()
  write_output_integer_register(6, is_steady())
  write_output_float_register(24, get_actual_joint_positions_history(100)[0])
  write_output_float_register(25, get_actual_joint_positions_history(0)[0] - q[0])
  w = get_target_waypoint()
  i = 0
  while i < 6:
    write_output_float_register(26 + i, w[i])
    i = i + 1
  end
  set_tool_voltage(24)
  set_target_payload(1.25, [0, 0, 0.04], [0.001, 0.002, 0.003, 0, 0, 0])
  set_gravity([0, 9.82, 0])
  ft_rtde_input_enable(True)
  f = get_tcp_force()
  i = 0
  while i < 6:
    write_output_float_register(32 + i, f[i])
    i = i + 1
  end
  write_output_integer_register(7, tool_contact(direction=p[0, 0, -1, 0, 0, 0]))
  write_output_float_register(38, norm(get_joint_torques()))
  write_output_integer_register(8, 1)
end
",
    );
    wait_program_end(&s, Duration::from_secs(5));
    let st = s.state();
    assert_eq!(st.output_int[8], 1, "the program ran to its end");
    let six = |from: usize| -> [f64; 6] { std::array::from_fn(|i| st.output_double[from + i]) };
    let close = |a: [f64; 6], b: [f64; 6], what: &str| {
        for i in 0..6 {
            assert!((a[i] - b[i]).abs() < 1e-9, "{what}: {a:?} vs {b:?}");
        }
    };
    let ur = |t: nalgebra::Vector3<f64>, r: &nalgebra::Rotation3<f64>| -> [f64; 6] {
        let w = r.scaled_axis();
        [t.x, t.y, t.z, w.x, w.y, w.z]
    };
    // pose_add: positions added, rotations composed; pose_sub undoes it.
    let (ra, rb) = (
        nalgebra::Rotation3::from_scaled_axis(nalgebra::Vector3::new(0.0, 0.0, 0.5)),
        nalgebra::Rotation3::from_scaled_axis(nalgebra::Vector3::new(0.2, 0.0, 0.0)),
    );
    close(
        six(0),
        ur(nalgebra::Vector3::new(0.11, 0.22, 0.33), &(ra * rb)),
        "pose_add",
    );
    close(
        six(6),
        [0.1, 0.2, 0.3, 0.0, 0.0, 0.5],
        "pose_sub(pose_add(a, b), b) = a",
    );
    let flange = fk::base_from_tool0(&DhModel::ur5(), &JointVector::from(q0));
    close(
        six(12),
        ur(flange.translation(), flange.rotation()),
        "get_actual_tool_flange_pose",
    );
    let pen: Pose<urdraw_kin::Tool0, urdraw_kin::Tcp> = tool0_from_pen();
    close(
        six(18),
        ur(pen.translation(), pen.rotation()),
        "get_tcp_offset",
    );
    assert_eq!(
        &st.output_int[0..4],
        [1, 0, 1, 0],
        "IK has a solution / 3 m away has none; in the limits and cell / joint 1 at 7 rad is not"
    );
    assert_eq!(
        &st.output_int[4..7],
        [1, 0, 1],
        "steady at rest, not right after a move, steady two ticks later"
    );
    // 100 ticks ago the 0.38 s movej of 0.05 rad was under way.
    let (from, to) = (q0[0], q0[0] + 0.05);
    assert!(
        st.output_double[24] > from + 1e-3 && st.output_double[24] < to - 1e-3,
        "{}",
        st.output_double[24]
    );
    assert!(st.output_double[25].abs() < 1e-12, "history(0) is now");
    let mut q1 = q0;
    q1[0] = to;
    let target = fk::base_from_tcp(&DhModel::ur5(), &pen, &JointVector::from(q1));
    close(
        six(26),
        ur(target.translation(), target.rotation()),
        "get_target_waypoint: the movej's target",
    );
    assert_eq!(st.tool_voltage_v, 24);
    assert_eq!(st.settings.payload_mass_kg, 1.25);
    assert_eq!(st.settings.payload_cog_m, [0.0, 0.0, 0.04]);
    assert_eq!(
        st.settings.payload_inertia_kg_m2,
        [0.001, 0.002, 0.003, 0.0, 0.0, 0.0]
    );
    assert_eq!(st.settings.gravity_in_base_m_per_s2, [0.0, 9.82, 0.0]);
    close(
        six(32),
        [1.0, -2.0, 3.0, 0.1, 0.2, 0.3],
        "get_tcp_force from an RTDE-fed sensor",
    );
    assert_eq!(st.output_int[7], 0, "no contact");
    assert_eq!(st.output_double[38], 0.0, "no external joint torques");
    // What RTDE publishes follows.
    assert_eq!(st.output("payload"), Some(Value::Double(1.25)));
    assert_eq!(st.output("tool_output_voltage"), Some(Value::Int32(24)));
    assert_eq!(
        st.output("target_gravity"),
        Some(Value::Vector3d([0.0, 9.82, 0.0]))
    );

    // Bad arguments and unavailable functions are runtime errors with their place.
    for (program, says) in [
        (
            "force_mode(p[0, 0, 0, 0, 0, 0], [2, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], 2, [1, 1, 1, 1, 1, 1])\n",
            "selection_vector",
        ),
        ("direct_torque([0, 0, 0, 0, 0, 0])\n", "no torque control"),
        ("set_tool_voltage(5)\n", "0, 12 or 24"),
        (
            "optimovej(get_actual_joint_positions(), a=2, v=0.5)\n",
            "fractions",
        ),
    ] {
        c.send(program);
        let e = c.wait_for(|p| matches!(p, urdraw_ur::primary::Primary::RuntimeException(..)));
        assert!(format!("{e:?}").contains(says), "{program}: {e:?}");
    }
    // protective_stop() stops the arm in a protective stop.
    c.send("protective_stop()\n");
    let deadline = Instant::now() + Duration::from_secs(2);
    while s.state().safety_mode != SafetyMode::ProtectiveStop && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(s.state().safety_mode, SafetyMode::ProtectiveStop);
}

#[test]
fn motion_register_and_sensor_builtins_reach_their_documented_state() {
    let _serial = serial();
    let q0 = [2.7498, -1.0955, 1.668, 0.9983, 1.5708, -1.9626];
    let s = server_in_a_large_cell(q0);
    power_up(&s);
    let mut c = PrimaryClient::connect(&s, "primary");
    c.send(
        "def more():
  start_q = get_actual_joint_positions()
  start = get_actual_tcp_pose()
  up = pose_add(start, p[0, 0, 0.03, 0, 0, 0])
  movep(up, a=1.2, v=0.1, r=0)
  write_output_float_register(0, pose_dist(get_actual_tcp_pose(), up))
  servoc(start, a=1.2, v=0.1, r=0)
  write_output_float_register(1, pose_dist(get_actual_tcp_pose(), start))
  optimovel(up, a=0.2, v=0.1)
  write_output_float_register(2, pose_dist(get_actual_tcp_pose(), up))
  optimovej(start_q, a=0.2, v=0.2)
  write_output_float_register(3, norm(get_actual_joint_positions() - start_q))
  speedj([0.2, 0, 0, 0, 0, 0], a=1.0, t=0.3)
  write_output_float_register(4, get_actual_joint_speeds()[0])
  stopl(2.0)
  write_output_float_register(5, norm(get_actual_joint_speeds()))
  write_output_boolean_register(70, True)
  write_output_boolean_register(3, True)
  write_output_boolean_register(3, False)
  set_payload_mass(2.0)
  set_payload_cog([0.01, 0, 0.02])
  write_output_float_register(6, get_target_payload())
  write_output_float_register(7, get_target_payload_cog()[2])
  zero_ftsensor()
  enable_external_ft_sensor(True, 0.3, [0, 0, 0.01], [0, 0, 0.02])
  write_output_float_register(8, norm(get_tcp_force()))
  force_mode_set_damping(0.5)
  force_mode_set_gain_scaling(1.5)
  end_force_mode()
  set_standard_digital_out(2, True)
  set_configurable_digital_out(1, True)
  set_tool_digital_out(1, True)
  set_digital_out(8, True)
  set_digital_out(8, False)
  set_standard_analog_out(0, 0.25)
  write_output_integer_register(1, get_standard_digital_out(2))
  write_output_integer_register(2, get_configurable_digital_out(1))
  write_output_integer_register(3, get_standard_digital_in(0))
  write_output_float_register(9, get_standard_analog_in(1))
  textmsg(\"done \", 1)
  write_output_integer_register(0, 1)
end
",
    );
    let text = c.wait_for(|p| matches!(p, urdraw_ur::primary::Primary::Text(_)));
    assert_eq!(
        text,
        urdraw_ur::primary::Primary::Text("done 1".into()),
        "textmsg"
    );
    wait_program_end(&s, Duration::from_secs(10));
    let st = s.state();
    assert_eq!(st.output_int[0], 1, "the program ran to its end");
    let d = &st.output_double;
    assert!(d[0] < 1e-9, "movep reaches its pose: {} m", d[0]);
    assert!(d[1] < 1e-9, "servoc reaches its pose: {} m", d[1]);
    assert!(d[2] < 1e-9, "optimovel reaches its pose: {} m", d[2]);
    assert!(d[3] < 1e-9, "optimovej reaches its joints: {} rad", d[3]);
    assert!(
        (d[4] - 0.2).abs() < 1e-9,
        "speedj turns at 0.2 rad/s: {}",
        d[4]
    );
    assert_eq!(d[5], 0.0, "stopl brings the arm to rest");
    assert_eq!(st.output_bits, 1 << 70, "bit 70 set, bit 3 set and cleared");
    assert_eq!(st.output("output_bit_register_70"), Some(Value::Bool(true)));
    assert_eq!(
        st.output("output_bit_registers0_to_31"),
        Some(Value::Uint32(0))
    );
    assert_eq!((d[6], d[7]), (2.0, 0.02), "payload mass and CoG read back");
    assert_eq!(st.settings.payload_cog_m, [0.01, 0.0, 0.02]);
    assert_eq!(st.settings.ft_zeroed, 1);
    let ft = st
        .settings
        .external_ft
        .as_ref()
        .expect("the external sensor is on");
    assert_eq!(
        (ft.via_rtde, ft.mass_kg, ft.cog_m),
        (false, 0.3, [0.0, 0.0, 0.02])
    );
    assert_eq!(d[8], 0.0, "a sensor with nothing to touch reads zero");
    assert_eq!(
        (st.settings.force_damping, st.settings.force_gain_scaling),
        (0.5, 1.5)
    );
    assert_eq!(st.settings.force_mode, None);
    // Outputs: standard 2 (bit 2), configurable 1 (bit 9), tool 1 (bit 17); set_digital_out's
    // 8 is tool 0 (bit 16), set and cleared. Inputs read 0: nothing is wired.
    assert_eq!(st.digital_outputs, 1 << 2 | 1 << 9 | 1 << 17);
    assert_eq!(
        st.output("actual_digital_output_bits"),
        Some(Value::Uint64(1 << 2 | 1 << 9 | 1 << 17))
    );
    assert_eq!(st.analog_outputs[0], 0.25);
    assert_eq!(&st.output_int[1..4], [1, 1, 0]);
    assert_eq!(d[9], 0.0);
    c.send("set_standard_digital_out(8, True)\n");
    let e = c.wait_for(|p| matches!(p, urdraw_ur::primary::Primary::RuntimeException(..)));
    assert!(
        format!("{e:?}").contains("digital output 8 does not exist"),
        "{e:?}"
    );
    c.send("force_mode_set_damping(1.5)\n");
    let e = c.wait_for(|p| matches!(p, urdraw_ur::primary::Primary::RuntimeException(..)));
    assert!(format!("{e:?}").contains("damping is 0–1"), "{e:?}");
    // A NaN speed limit (0/0 is NaN in URScript) is refused, not taken into the control loop.
    c.send("force_mode(p[0, 0, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, -2, 0, 0, 0], 2, [0, 0, 0/0, 1, 1, 1])\n");
    let e = c.wait_for(|p| matches!(p, urdraw_ur::primary::Primary::RuntimeException(..)));
    assert!(
        format!("{e:?}").contains("force_mode takes finite numbers, got NaN"),
        "{e:?}"
    );
}

/// The test process's resident memory, bytes (Linux).
fn resident_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let kb: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS in /proc/self/status");
    kb * 1024
}

#[test]
fn a_program_that_grows_a_string_without_end_is_stopped_naming_its_line() {
    let _serial = serial();
    use urdraw_sim_server::controller::ProgramState;
    let s = server(false);
    power_up(&s);
    let before = resident_bytes();
    let mut c = PrimaryClient::connect(&s, "primary");
    c.send("def grow():\n  x = \"ab\"\n  while True:\n    x = str_cat(x, x)\n  end\nend\n");
    let e = c.wait_for(|p| matches!(p, urdraw_ur::primary::Primary::RuntimeException(..)));
    let text = format!("{e:?}");
    assert!(text.contains("over the limit"), "{text}");
    // The line of the assignment that would have grown it past the bound.
    let urdraw_ur::primary::Primary::RuntimeException(line, _, _) = &e else {
        unreachable!()
    };
    assert_eq!(*line, 4, "{text}");
    let grown = resident_bytes().saturating_sub(before);
    assert!(grown < 100 << 20, "the server grew by {} MB", grown >> 20);
    wait_program_end(&s, Duration::from_secs(2));
    assert_eq!(s.state().program, ProgramState::Stopped);
    // The controller is unharmed: the next program runs.
    c.send("def next():\n  textmsg(\"still here\")\nend\n");
    let _ = c.wait_for(|p| format!("{p:?}").contains("still here"));
    // A list that nests itself is bounded the same way.
    c.send("def nest():\n  x = [1, 2]\n  while True:\n    x = [x, x]\n  end\nend\n");
    let e = c.wait_for(|p| matches!(p, urdraw_ur::primary::Primary::RuntimeException(..)));
    assert!(format!("{e:?}").contains("over the limit"), "{e:?}");
    assert!(resident_bytes().saturating_sub(before) < 100 << 20);
    s.shutdown();
}

/// A server on loopback whose pen (the default spring, 20 N limit) meets a horizontal surface
/// `gap_m` under the pen tip at `q`; with that surface's height, m.
fn server_over_a_surface(q: [f64; 6], gap_m: f64) -> (SimServer, f64) {
    use urdraw_robot::contact::{Contact, PenSpring, Surface};
    let state = large_cell_state(q);
    let tip = urdraw_kin::fk::base_from_tcp(&state.model, &state.tool0_from_tcp, &state.q);
    let surface_z = tip.translation().z - gap_m;
    let surface = Surface {
        base_from_plane: urdraw_kin::Pose::from_parts(
            urdraw_kin::Vec3::new(0.0, 0.0, surface_z),
            nalgebra::Rotation3::identity(),
        ),
        bow_m: 0.0,
        bow_radius_m: 0.1,
    };
    let config = ServerConfig {
        host: IpAddr::V4(Ipv4Addr::LOCALHOST),
        cb3: false,
        ports: Ports::any(),
        world: Some(urdraw_sim_server::controller::contact::World {
            contact: Contact::new(surface, PenSpring::default(), 20.0),
            tool0_from_pen: tool0_from_pen(),
        }),
    };
    let server = SimServer::start(state, config).expect("bind on loopback");
    (server, surface_z)
}

/// ur_rtde's `moveUntilContact` in URScript (`speedl` until `tool_contact`, back to the
/// joints just before the contact), then force mode pressing 2 N: the pen stops at the
/// surface, the sensor reads the contact and force mode holds its force; pressing 10 mm in is
/// a protective stop naming the force.
#[test]
fn the_pen_meets_the_surface_tool_contact_finds_it_and_force_mode_holds_its_force() {
    let _serial = serial();
    let q0 = [2.7498, -1.0955, 1.668, 0.9983, 1.5708, -1.9626];
    let (s, surface_z) = server_over_a_surface(q0, 0.004);
    power_up(&s);
    let mut c = PrimaryClient::connect(&s, "primary");
    c.send(
        "def touch():
  write_output_integer_register(2, tool_contact(direction=[0, 0, -1, 0, 0, 0]))
  while tool_contact(direction=[0, 0, -1, 0, 0, 0]) == 0:
    speedl([0, 0, -0.01, 0, 0, 0], 0.5, t=get_steptime())
  end
  back = tool_contact(direction=[0, 0, -1, 0, 0, 0])
  write_output_integer_register(0, back)
  q = get_actual_joint_positions_history(back)
  stopl(3)
  movel(q)
  write_output_float_register(0, get_actual_tcp_pose()[2])
  write_output_float_register(1, norm(get_tcp_force()))
  force_mode_set_damping(0.025)
  force_mode_set_gain_scaling(0.5)
  force_mode(p[0, 0, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, -2, 0, 0, 0], 2, [0.1, 0.1, 0.05, 1, 1, 1])
  sleep(2.0)
  f = get_tcp_force()
  write_output_float_register(2, f[2])
  write_output_float_register(3, norm([f[0], f[1]]))
  write_output_integer_register(1, tool_contact(direction=[0, 0, -1, 0, 0, 0]))
  write_output_integer_register(3, tool_contact(direction=[0, 0, 1, 0, 0, 0]))
  end_force_mode()
  write_output_integer_register(4, 1)
  sleep(1.0)
end
",
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    while s.state().output_int[4] != 1 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    let st = s.state();
    assert_eq!(st.output_int[4], 1, "the program ran to its end");
    assert_eq!(st.output_int[2], 0, "no contact before the pen moved");
    assert!(
        st.output_int[0] > 1,
        "tool_contact's steps back: {}",
        st.output_int[0]
    );
    let d = &st.output_double;
    let above_mm = (d[0] - surface_z) * 1e3;
    assert!(
        (0.0..0.5).contains(&above_mm),
        "back where the contact began: {above_mm} mm above the surface"
    );
    assert!(d[1] < 0.1, "no force just before the contact: {} N", d[1]);
    assert!((d[2] - 2.0).abs() < 0.2, "force mode holds 2 N: {} N", d[2]);
    assert!(d[3] < 1e-9, "the contact pushes along z only: {} N", d[3]);
    assert!(st.output_int[1] > 0, "tool_contact in force mode");
    assert_eq!(st.output_int[3], 0, "no contact from below");
    // RTDE's actual_TCP_force reads the contact force.
    let Some(Value::Vector6d(f)) = st.output("actual_TCP_force") else {
        panic!("actual_TCP_force")
    };
    assert!((f[2] - 2.0).abs() < 0.2, "actual_TCP_force {f:?}");
    wait_program_end(&s, Duration::from_secs(10));
    // 10 mm into the surface: 5 mm of spring, then rigid.
    c.send(
        "def press():
  p = get_actual_tcp_pose()
  movel(pose_add(p, p[0, 0, -0.01, 0, 0, 0]), a=0.5, v=0.01)
end
",
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    while s.state().safety_mode != urdraw_sim_server::controller::SafetyMode::ProtectiveStop
        && Instant::now() < deadline
    {
        std::thread::sleep(Duration::from_millis(5));
    }
    let st = s.state();
    assert_eq!(
        st.safety_mode,
        urdraw_sim_server::controller::SafetyMode::ProtectiveStop
    );
    let force = st.contact.force_n;
    eprintln!("pressing 10 mm in: stopped at {force:.2} N");
    // At 10 mm/s on 100 N/mm, the force rises 2 N a tick: the stop comes within one.
    assert!(force > 20.0 && force < 22.5, "stopped at {force} N");
    let text = c.wait_for(
        |p| matches!(p, urdraw_ur::primary::Primary::Text(t) if t.contains("protective stop")),
    );
    assert!(
        format!("{text:?}").contains("over the limit 20.0 N"),
        "{text:?}"
    );
}
