//! `urdraw sim-server` against third-party clients that no one on this project wrote:
//! ur-rtde 1.6.5 (RTDEReceiveInterface, RTDEIOInterface, DashboardClient) and urx 0.11.0
//! (getj on 30002, the realtime monitor on 30003, send_program), from PyPI, in the venv the
//! test command creates.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use urdraw_ur::rtde;
use urdraw_ur_client::client::RtdeClient;

use crate::draw::read_jsonl;
use crate::support::urdraw;

/// The T's default start joints (inside the default safety cell).
pub const T_START: &str = "2.7498,-1.0955,1.668,0.9983,1.5708,-1.9626";

pub fn python() -> PathBuf {
    let venv = std::env::var("URDRAW_UR_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python")
        });
    assert!(
        venv.exists(),
        "{} is missing: ./scripts/test creates the venv with ur-rtde==1.6.5",
        venv.display()
    );
    venv
}

/// A running `urdraw sim-server`, killed when dropped.
pub struct Server {
    /// The process.
    pub child: Child,
    /// The loopback address it listens on.
    pub host: String,
    /// Its log (stderr), read as it comes by a thread (so the pipe never fills): the last
    /// [`LOG_KEPT`] bytes.
    log: std::sync::Arc<std::sync::Mutex<String>>,
    log_reader: Option<std::thread::JoinHandle<()>>,
}

/// How much of a server's log a test keeps: the end, where a failure's story is.
const LOG_KEPT: usize = 64 * 1024;

impl Server {
    /// What the server has logged so far; all of it once it has exited (the reader is joined).
    pub fn log(&mut self) -> String {
        if matches!(self.child.try_wait(), Ok(Some(_)))
            && let Some(reader) = self.log_reader.take()
        {
            let _ = reader.join();
        }
        self.log_now()
    }

    /// What the server has logged so far.
    fn log_now(&self) -> String {
        self.log.lock().map(|l| l.clone()).unwrap_or_default()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Reads `stderr` line by line into `log`, keeping its last [`LOG_KEPT`] bytes.
fn read_log(
    stderr: std::process::ChildStderr,
    log: std::sync::Arc<std::sync::Mutex<String>>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            let Ok(mut log) = log.lock() else { break };
            log.push_str(&line);
            log.push('\n');
            if log.len() > 2 * LOG_KEPT {
                let cut = log.len() - LOG_KEPT;
                let cut = (cut..log.len())
                    .find(|&i| log.is_char_boundary(i))
                    .unwrap_or(0);
                log.drain(..cut);
            }
        }
    })
}

/// A loopback address for a sim-server (the UR ports on 127.0.0.1 may be taken by another
/// program): 127.A.B.C from the process id, a counter and the clock.
fn loopback_host() -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let pid = std::process::id();
    format!(
        "127.{}.{}.{}",
        20 + pid % 200,
        (n + nanos / 1000) % 250,
        1 + (nanos % 250)
    )
}

/// Starts `urdraw sim-server` on `host`; `Err` when it cannot listen there (it exits).
fn start_on(
    host: &str,
    joints: &str,
    extra: &[&str],
    ignoring_sigint: bool,
) -> Result<Server, String> {
    let mut command = if ignoring_sigint {
        // As a shell starts a background job: SIGINT ignored, inherited through exec.
        let mut c = Command::new("sh");
        c.args([
            "-c",
            "trap '' INT; exec \"$0\" \"$@\"",
            env!("CARGO_BIN_EXE_urdraw"),
        ]);
        c
    } else {
        Command::new(env!("CARGO_BIN_EXE_urdraw"))
    };
    let mut child = command
        .args(["sim-server", "--host", host, "--initial-joints", joints])
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // It says where it listens once every port is bound; it exits when one is taken.
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead;
        let mut listening = 0;
        for line in std::io::BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if line.contains("listening on") {
                listening += 1;
                if listening == 5 {
                    let _ = tx.send(());
                }
            }
        }
    });
    let log = std::sync::Arc::default();
    let log_reader = child
        .stderr
        .take()
        .map(|stderr| read_log(stderr, std::sync::Arc::clone(&log)));
    let mut server = Server {
        child,
        host: host.to_string(),
        log,
        log_reader,
    };
    match rx.recv_timeout(Duration::from_secs(10)) {
        Ok(()) => Ok(server),
        Err(_) => {
            let _ = server.child.kill();
            let _ = server.child.wait();
            Err(format!(
                "sim-server on {host} did not start: {}",
                server.log()
            ))
        }
    }
}

/// Starts `urdraw sim-server` at `joints` on a loopback address whose UR ports are free.
pub fn start_at(joints: &str, extra: &[&str]) -> Server {
    start_at_ignoring_sigint(joints, extra, false)
}

/// [`start_at`], the server started with SIGINT ignored when `ignoring_sigint`.
fn start_at_ignoring_sigint(joints: &str, extra: &[&str], ignoring_sigint: bool) -> Server {
    let mut last = String::new();
    for _ in 0..20 {
        match start_on(&loopback_host(), joints, extra, ignoring_sigint) {
            Ok(server) => return server,
            Err(e) => last = e,
        }
    }
    panic!("no free loopback address for a sim-server in 20 tries: {last}")
}

/// [`start_at`] the default test joints.
fn start(extra: &[&str]) -> Server {
    start_at("0.1,-1.2,1.3,-1.6,-1.57,0.2", extra)
}

/// `urdraw draw t` on the controller at `host`, powering it on, with `method`, into `out`.
pub fn draw_t_over(host: &str, method: &str, out: &std::path::Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_urdraw"));
    command.args([
        "draw",
        "t",
        "--robot",
        &format!("ur://{host}"),
        "--power-on",
    ]);
    command.args(["--method", method, "--out", out.to_str().unwrap()]);
    command.args(STREAM_TIMEOUT);
    command
}

/// The tests run several debug-built servers and clients at once on a shared machine: a
/// pause of the state stream longer than the default 100 ms is the machine's, not a fault.
pub const STREAM_TIMEOUT: [&str; 2] = ["--stream-timeout-ms", "2000"];

fn run_clients(server: &Server) -> Value {
    run_python(
        server,
        "ur_clients.py",
        &[&server.host],
        Duration::from_secs(60),
    )
}

#[test]
fn ur_rtde_receive_io_and_dashboard_work_against_the_sim_server() {
    let _machine = crate::alone();
    let server = start(&[]);
    let host = server.host.as_str();
    let v = run_clients(&server);
    let q: Vec<f64> = v["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(
        q,
        [0.1, -1.2, 1.3, -1.6, -1.57, 0.2],
        "getActualQ is the simulator's joints"
    );
    assert!(v["timestamp"].as_f64().unwrap() > 40.0);
    assert_eq!(v["robot_mode"], 3);
    assert_eq!(v["safety_mode"], 1);
    // 500 Hz for a 5.11 controller: the clock advances in real time, ~500 distinct packages/s.
    assert!((v["dt"].as_f64().unwrap() - 1.0).abs() < 0.1, "{}", v["dt"]);
    let rate = v["distinct_per_s"].as_u64().unwrap();
    assert!((400..=520).contains(&rate), "{rate} packages/s");
    // Register writes arrived: read them back over RTDE with our own client.
    assert_eq!(
        (v["set_int"].as_bool(), v["set_double"].as_bool()),
        (Some(true), Some(true))
    );
    let mut c = RtdeClient::connect(
        format!("{host}:30004").parse().unwrap(),
        Duration::from_secs(2),
    )
    .unwrap();
    c.setup_outputs(
        125.0,
        &[
            "input_int_register_18",
            "input_double_register_18",
            "target_speed_fraction",
        ],
    )
    .unwrap();
    c.start().unwrap();
    assert_eq!(
        c.receive().unwrap(),
        [
            rtde::Value::Int32(7),
            rtde::Value::Double(2.5),
            rtde::Value::Double(0.5)
        ]
    );
    // Dashboard calls succeed and change the state.
    assert_eq!(v["polyscope"], "5.11.1.108318");
    assert_eq!(v["mode_after_power_on"], "Robotmode: IDLE");
    assert_eq!(v["mode_after_brake_release"], "Robotmode: RUNNING");
    assert_eq!(v["state_after_play"], "PLAYING urdraw.urp");
    assert_eq!(v["running"], true);
    assert_eq!(v["state_after_stop"], "STOPPED urdraw.urp");
    assert_eq!(v["remote"], true);
}

/// Runs a Python client script of `server` with `args`, killed after `limit`; its stdout as
/// JSON. A failure says what the server logged too.
fn run_python(server: &Server, script: &str, args: &[&str], limit: Duration) -> Value {
    try_run_python(script, args, limit)
        .unwrap_or_else(|e| panic!("{e}\nthe sim-server's log:\n{}", server.log_now()))
}

/// [`run_python`], its failure as a message.
fn try_run_python(script: &str, args: &[&str], limit: Duration) -> Result<Value, String> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join(script);
    let mut child = Command::new(python())
        .arg(path)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let end = Instant::now() + limit;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > end {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    if !out.status.success() {
        return Err(format!(
            "{script} failed ({:?}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    serde_json::from_slice(&out.stdout).map_err(|e| {
        let stdout = String::from_utf8_lossy(&out.stdout);
        format!("{script} printed no JSON ({e}): {stdout}")
    })
}

#[test]
fn ur_rtdes_control_interface_drives_the_sim_server() {
    let _machine = crate::alone();
    let server = start_at(T_START, &[]);
    let v = run_python(
        &server,
        "ur_rtde_control.py",
        &[server.host.as_str()],
        Duration::from_secs(120),
    );
    let f = |k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("{k} is not a number: {v}"))
    };
    let yes = |k: &str| assert_eq!(v[k], true, "{k}: {v}");
    // Its control program (1,175 lines, threads, nested functions) is accepted and runs:
    // the constructor returns once it signals ready.
    assert!(f("construct_secs") < 5.0, "{v}");
    yes("running_after_construct");
    // The moves arrive, read back with RTDEReceiveInterface.
    yes("movej_ok");
    assert!(f("movej_joint_error") <= 1e-4, "{v}");
    yes("movel_ok");
    assert!(f("movel_tcp_error_m") <= 1e-4, "moveL 5 cm: {v}");
    assert!(f("ik_joint_error") <= 1e-9, "getInverseKinematics: {v}");
    // 1,251 servoJ commands at 500 Hz: the arm follows the stream through servoj's filter
    // (lagging it mid-stream, as a UR does) and settles on its last target.
    assert_eq!(v["servoj_commands"], 1251);
    assert!(f("servoj_joint_error") <= 1e-4, "{v}");
    assert!(
        f("servoj_lag_max") > 1e-4 && f("servoj_lag_max") < 0.05,
        "{v}"
    );
    // speedJ turns the wrist at the commanded 0.2 rad/s; speedStop brings it to rest. The
    // script slept 1 s; how much of the controller's time that was, RTDE's timestamps say (a
    // loaded host slows the simulated clock, as it should: it never runs ticks back to back
    // to catch up). At 0.2 rad/s for that time, less the 1 rad/s² ramp up (0.02 rad) and
    // plus the 2 rad/s² stop (0.01 rad), within 0.03 rad for the commands' latency.
    assert!((f("speedj_speed") - 0.2).abs() < 1e-6, "{v}");
    let speedj_secs = f("speedj_secs");
    assert!((0.3..1.5).contains(&speedj_secs), "{v}");
    assert!(
        (f("speedj_moved") - (0.2 * speedj_secs - 0.01)).abs() < 0.03,
        "{speedj_secs} s at 0.2 rad/s: {v}"
    );
    assert!(f("speed_after_speed_stop") < 1e-9, "{v}");
    // speedL moves the TCP along its line at the commanded speed (RTDE's TCP speed is the
    // twist in base), through the Jacobian: 2 cm/s for the 0.5 s the script slept (in the
    // controller's time, as above), less the ramps, within 1.5 mm. (The speed read back is
    // the twist at the joints after the step: 0.05% off at 2 ms steps.)
    assert!((f("speedl_tcp_speed_z") - 0.02).abs() < 1e-5, "{v}");
    let speedl_secs = f("speedl_secs");
    assert!((0.15..0.75).contains(&speedl_secs), "{v}");
    assert!(
        (f("speedl_rise_m") - 0.02 * speedl_secs).abs() < 0.0015,
        "{speedl_secs} s at 2 cm/s: {v}"
    );
    assert!(f("speedl_drift_m") < 1e-4, "a straight line: {v}");
    // stopJ ends an asynchronous moveJ short of its target, at rest.
    assert!(f("speed_after_stopj") < 1e-9, "{v}");
    assert!((0.05..0.9).contains(&f("stopj_fraction_of_move")), "{v}");
    yes("program_running");
    assert_eq!(
        v["joint_torques"],
        serde_json::json!([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        "{v}"
    );
    // Force mode is entered and left (a zero wrench, and no surface: it holds still).
    yes("force_mode_ok");
    yes("force_mode_stop_ok");
    assert!(f("force_mode_drift") <= 1e-12, "{v}");
    // setTcp and setPayload change what RTDE publishes.
    yes("set_tcp_ok");
    yes("set_payload_ok");
    assert_eq!(f("payload"), 1.5);
    assert_eq!(v["payload_cog"], serde_json::json!([0.0, 0.0, 0.05]));
    assert_eq!(
        v["tcp_offset"],
        serde_json::json!([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    );
    // disconnect(), then a second RTDEControlInterface: its program replaces the first.
    yes("second_construct_running");
    yes("second_movej_ok");
    assert!(f("second_movej_joint_error") <= 1e-4, "{v}");
}

/// ur_rtde's contact calls against `sim-server --surface`: the surface 3 mm below the one the
/// default board implies and tilted 1° (2 mm under the pen at the T's start), judged by the
/// client's own numpy model of the SPEC.
#[test]
fn ur_rtdes_contact_calls_meet_the_sim_servers_surface() {
    let _machine = crate::alone();
    let spec = "offset_mm=-3,tilt_deg=1,tilt_axis_deg=30";
    let server = start_at(T_START, &["--surface", spec]);
    let board = crate::surface_contact::default_board();
    let v = run_python(
        &server,
        "ur_rtde_contact.py",
        &[server.host.as_str(), &board, spec],
        Duration::from_secs(120),
    );
    let f = |k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("{k} is not a number: {v}"))
    };
    let start = f("start_height_mm");
    assert!(
        (1.5..2.5).contains(&start),
        "the pen starts 2 mm above: {v}"
    );
    assert!(f("force_before_n") == 0.0, "{v}");
    assert_eq!(v["tool_contact_before"], 0, "{v}");
    assert_eq!(v["move_until_contact_ok"], true, "{v}");
    // moveUntilContact goes back to the joints just before the contact began.
    let contact = f("contact_height_mm");
    assert!(
        (0.0..0.5).contains(&contact),
        "moveUntilContact stops {contact} mm above the surface: {v}"
    );
    assert!(f("force_at_contact_n") < 0.1, "{v}");
    assert_eq!(v["movel_in_ok"], true, "{v}");
    assert!(v["tool_contact_pressed"].as_i64().unwrap_or(0) > 0, "{v}");
    assert_eq!(v["tool_contact_from_above"], 0, "{v}");
    // 2 mm into a 0.5 N/mm spring from where the contact began.
    let pressed = f("force_pressed_n");
    assert!(
        (pressed - 0.5 * (2.0 - contact)).abs() < 0.05,
        "getActualTCPForce {pressed} N: {v}"
    );
    assert!(
        (f("force_pressed_along_normal_n") - pressed).abs() < 1e-6,
        "{v}"
    );
    // forceMode 2 N into the board: its last second within 2 ± 0.2 N.
    let forces: Vec<f64> = v["force_mode_forces_n"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_f64)
        .collect();
    assert!(forces.len() > 100, "{v}");
    assert!(
        forces.iter().all(|f| (f - 2.0).abs() <= 0.2),
        "forceMode holds {:?}",
        (
            forces.iter().cloned().fold(f64::INFINITY, f64::min),
            forces.iter().cloned().fold(0.0, f64::max)
        )
    );
    assert!(
        (f("force_mode_height_mm") + 4.0).abs() < 0.2,
        "4 mm into the spring: {v}"
    );
    assert_eq!(v["force_mode_stop_ok"], true, "{v}");
    assert_eq!(v["safety_mode"], 1, "{v}");
}

#[test]
fn a_cb3_sim_server_streams_at_125_hz_to_ur_rtde() {
    let _machine = crate::alone();
    let server = start(&["--cb3", "--controller-version", "3.15.7"]);
    let v = run_clients(&server);
    // ur_rtde asks a 3.x controller for 125 Hz and its 57-variable recipe.
    let rate = v["distinct_per_s"].as_u64().unwrap();
    assert!((100..=130).contains(&rate), "{rate} packages/s");
    assert_eq!(v["polyscope"], "3.15.7.108318");
}

#[test]
fn urx_reads_joints_and_realtime_data_and_its_program_moves_the_robot() {
    let _machine = crate::alone();
    // Inside the default safety cell: the T's start joints, and a target near them.
    let start = "2.7498,-1.0955,1.668,0.9983,1.5708,-1.9626";
    let target = [2.8, -1.1, 1.65, 1.0, 1.5708, -1.9];
    let server = start_at(start, &[]);
    let host = server.host.as_str();
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/ur_urx.py");
    let target_arg: Vec<String> = target.iter().map(|v| v.to_string()).collect();
    let out = Command::new(python())
        .arg(script)
        .arg(host)
        .arg(target_arg.join(","))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "urx failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let nums = |k: &str| -> Vec<f64> {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let q0: Vec<f64> = start.split(',').map(|x| x.parse().unwrap()).collect();
    assert_eq!(nums("getj"), q0, "getj() on 30002");
    assert_eq!(nums("rt_q"), q0, "the realtime monitor on 30003");
    for (a, b) in nums("after_program").iter().zip(target) {
        assert!(
            (a - b).abs() < 1e-9,
            "send_program's movej did not arrive: {:?}",
            nums("after_program")
        );
    }
    for (a, b) in nums("rt_after").iter().zip(target) {
        assert!((a - b).abs() < 1e-9);
    }
}

#[test]
fn draw_t_over_the_network_with_each_method() {
    let _machine = crate::alone();
    let server = start_at(T_START, &[]);
    let host = server.host.as_str();
    let robot = format!("ur://{host}");
    // Without --power-on urdraw never powers a robot on.
    let out = urdraw(&["draw", "t", "--robot", &robot, "--method", "ik"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--power-on"));
    let dir = crate::support::TempDir::new("net");
    let _ = std::fs::remove_dir_all(&dir);
    // Every method tracked at urdraw's defaults (RR with servoj tuned as UR's defaults,
    // JT with the original project's tolerances and point-to-point regulation).
    for (method, extra) in [
        ("ik", vec![]),
        (
            "rr",
            vec!["--servo-lookahead", "0.1", "--servo-gain", "300"],
        ),
        ("jt", vec![]),
        ("jt", vec!["--preset", "matlab"]),
    ] {
        let matlab = extra.contains(&"matlab");
        let label = if matlab {
            format!("{method}-matlab")
        } else {
            method.to_string()
        };
        let out_dir = dir.join(&label);
        // A run whose stream ran dry (this shared machine starved the client for longer than
        // the four queued steps last) paused the arm for a tick: its accelerations measure
        // the machine, not the motion. Run again, up to eight times (a run takes 4–6 s; a
        // clean-clone run of the whole suite once needed more than five for JT).
        let mut attempt = 0;
        let summary: Value = loop {
            attempt += 1;
            let out = draw_t_over(host, method, &out_dir)
                .args(&extra)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{method}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let summary: Value = serde_json::from_str(
                &std::fs::read_to_string(out_dir.join("summary.json")).unwrap(),
            )
            .unwrap();
            let late = &summary["runs"][0]["late_commands"];
            if late.is_null() {
                break summary;
            }
            assert!(
                attempt < 8,
                "{method}: the command stream ran dry in 8 runs in a row ({late} late commands in the last): too loaded a machine to measure the limits"
            );
        };
        assert_eq!(summary["robot"], robot);
        let run = &summary["runs"][0];
        assert_eq!(run["status"], "ok", "{method}");
        for (w, planned) in run["waypoints"]
            .as_array()
            .unwrap()
            .iter()
            .zip(summary["plan"].as_array().unwrap())
        {
            // Tracked, strokes end at rest on their waypoints and the pen-up move blends
            // past `middle_up` within 1 mm; matlab stops within 5 mm.
            // (The arm settles within 0.1 µrad of its last target over the network.)
            let bound = match (method, planned["on_board"] == true) {
                _ if matlab => 5e-3,
                (_, false) => 1.001e-3,
                ("ik", true) => 1e-6,
                _ => 1e-4,
            };
            assert!(
                w["d_r3_m"].as_f64().unwrap() <= bound,
                "{method} {}: {}",
                w["name"],
                w["d_r3_m"]
            );
        }
        // The ink, from the controller's recorded states, is the T's two strokes.
        if !matlab {
            assert_eq!(run["ink_strokes"], 2, "{method}");
            assert!(
                run["max_stroke_deviation_m"].as_f64().unwrap() < 0.0005,
                "{method}"
            );
        }
        // The working limits hold in the controller's recorded states too (servoj's filter
        // smooths, it does not add acceleration).
        for (key, limit) in [
            ("max_joint_speed_rad_per_s", 1.0),
            ("max_joint_accel_rad_per_s2", 1.4),
            ("max_tcp_speed_m_per_s", 0.25),
            ("max_tcp_accel_m_per_s2", 1.2),
        ] {
            let v = run[key].as_f64().unwrap();
            assert!(v <= limit, "{method}: {key} {v} over {limit}");
        }
        let events = read_jsonl(&out_dir.join(method).join("run.jsonl"));
        assert!(events.iter().any(|e| e["event"] == "state"));
        assert!(events.iter().all(|e| e["event"] != "error"));
        // The ink from the controller's states matches the in-process simulator's within 1 mm
        // (the same options; over the network servoj's filter lags the stream). The
        // controller reports no contact force, so its ink is where the tip is within 0.5 mm
        // above the board or pressed into it; the simulator's pen inks from 0.2 N, which a
        // 0.4 N/mm spring pressed 1 mm reaches at the same 0.5 mm.
        {
            let sim_dir = dir.join(format!("{label}-sim"));
            let mut args = vec![
                "draw",
                "t",
                "--method",
                method,
                "--pen-spring",
                "5,0.4",
                "--out",
                sim_dir.to_str().unwrap(),
            ];
            if matlab {
                args.extend(["--preset", "matlab"]);
            }
            let out = urdraw(&args);
            assert!(out.status.success());
            let read = |d: &std::path::Path| {
                crate::drawings::polylines(
                    &std::fs::read_to_string(d.join(method).join("drawing.svg")).unwrap(),
                    "ink",
                )
            };
            let (net, sim) = (read(&out_dir), read(&sim_dir));
            assert!(
                net.iter().map(Vec::len).sum::<usize>() > 10 && !sim.is_empty(),
                "{method}: no ink to compare"
            );
            for p in net.iter().flatten() {
                assert!(
                    crate::drawings::dist_to(p, &sim) <= 1.0,
                    "{method}: network ink {p:?} is off the simulator's"
                );
            }
            for p in sim.iter().flatten() {
                assert!(
                    crate::drawings::dist_to(p, &net) <= 1.0,
                    "{method}: simulator ink {p:?} is missing over the network"
                );
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn killing_the_controller_mid_stroke_stops_the_run_and_names_the_waypoint() {
    let _machine = crate::alone();
    let mut server = start_at(T_START, &[]);
    let host = server.host.clone();
    let host = host.as_str();
    let dir = crate::support::TempDir::new("kill");
    let _ = std::fs::remove_dir_all(&dir);
    let mut child = draw_t_over(host, "rr", &dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // RR draws the bar for about 2 s: kill the controller during it.
    std::thread::sleep(Duration::from_millis(1500));
    let _ = server.child.kill();
    let killed = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            killed.elapsed() < Duration::from_secs(5),
            "urdraw did not stop"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let exit_after = killed.elapsed();
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(!status.success());
    assert!(
        exit_after < Duration::from_secs(1),
        "exited {exit_after:?} after the controller died"
    );
    assert!(
        stderr.contains("waypoint end") || stderr.contains("waypoint middle"),
        "{stderr}"
    );
    let events = read_jsonl(&dir.join("rr").join("run.jsonl"));
    assert_eq!(
        events.last().unwrap()["event"],
        "error",
        "run.jsonl ends with the error"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The host stops the controller's process for 30 ms, again and again, while it draws (a
/// loaded CI machine deschedules it so): controller time is its tick count, so the arm's
/// motion is the same as without the stalls, and the drawing finishes without a
/// protective stop. (The control loop once ran a tick without a program that was late by
/// over 20 ms; the arm stood still for that tick, and its next step read as 55 rad/s².)
#[test]
fn a_controller_the_host_stalls_mid_stroke_draws_on() {
    let _machine = crate::alone();
    let server = start_at(T_START, &[]);
    let dir = crate::support::TempDir::new("stall");
    let _ = std::fs::remove_dir_all(&dir);
    let mut child = draw_t_over(&server.host, "ik", &dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let signal = |name: &str| {
        let status = Command::new("sh")
            .arg("-c")
            .arg(format!("kill -{name} {}", server.child.id()))
            .status()
            .unwrap();
        assert!(status.success(), "kill -{name}");
    };
    let started = Instant::now();
    let mut stalls = 0;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "urdraw did not finish"
        );
        std::thread::sleep(Duration::from_millis(7 + stalls % 11));
        signal("STOP");
        std::thread::sleep(Duration::from_millis(30));
        signal("CONT");
        stalls += 1;
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(status.success(), "after {stalls} stalls: {stderr}");
    assert!(stalls > 50, "only {stalls} stalls");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn teach_records_points_in_the_simulator_and_through_free_drive() {
    let _machine = crate::alone();
    use std::io::Write;
    let dir = crate::support::TempDir::new("teach");
    std::fs::create_dir_all(&dir).unwrap();
    // Simulator: joints typed in.
    let file = dir.join("taught.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args([
            "teach",
            "--points",
            "start,end",
            "--out",
            file.to_str().unwrap(),
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"2.7498,-1.0955,1.6680,0.9983,1.5708,-1.9626\n2.9779,-1.0733,1.6324,1.0117,1.5708,-1.7345\n")
        .unwrap();
    assert!(child.wait().unwrap().success());
    let out = urdraw(&[
        "draw",
        "t",
        "--taught",
        file.to_str().unwrap(),
        "--method",
        "ik",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(s["start_joints"][0], 2.7498);
    // A controller: free-drive, Enter twice through a pseudo-terminal, the server's joints.
    let joints = "2.7,-1.1,1.6,1.0,1.5708,-1.9";
    let server = start_at(joints, &[]);
    let host = server.host.as_str();
    let file = dir.join("robot.toml");
    let command = format!(
        "{} teach --robot ur://{host} --power-on --points start,end --out {}",
        env!("CARGO_BIN_EXE_urdraw"),
        file.display()
    );
    let mut child = Command::new("script")
        .args(["-qec", &command, "/dev/null"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("script(1) from util-linux");
    let mut stdin = child.stdin.take().unwrap();
    for _ in 0..2 {
        std::thread::sleep(Duration::from_millis(700));
        stdin.write_all(b"\n").unwrap();
    }
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("free-drive is on"), "{text}");
    let taught = std::fs::read_to_string(&file).unwrap();
    let expected: Vec<String> = joints
        .split(',')
        .map(|v| v.parse::<f64>().unwrap().to_string())
        .collect();
    assert!(
        taught.contains(&format!("start = [{}]", expected.join(", "))),
        "{taught}"
    );
    assert!(
        taught.contains(&format!("end = [{}]", expected.join(", "))),
        "{taught}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Ink polylines of a run's drawing.svg longer than 1 mm (a pen standing still leaves a dot).
fn ink_strokes(dir: &std::path::Path, method: &str) -> Vec<Vec<[f64; 2]>> {
    let svg = std::fs::read_to_string(dir.join(method).join("drawing.svg")).unwrap();
    crate::drawings::polylines(&svg, "ink")
        .into_iter()
        .filter(|l| {
            let len: f64 = l
                .windows(2)
                .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
                .sum();
            len > 1.0
        })
        .collect()
}

#[test]
fn resume_finishes_an_interrupted_drawing_without_redrawing_a_stroke() {
    let _machine = crate::alone();
    let mut server = start_at(T_START, &[]);
    let first_host = server.host.clone();
    let base = crate::support::TempDir::new("resume");
    let _ = std::fs::remove_dir_all(&base);
    let (first, second) = (base.join("first"), base.join("second"));
    let mut child = draw_t_over(&first_host, "rr", &first)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait for the bar to be finished (the `end` waypoint in run.jsonl), then pull the plug.
    let log = first.join("rr").join("run.jsonl");
    let deadline = Instant::now() + Duration::from_secs(20);
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("\"name\":\"end\"")
    {
        assert!(
            Instant::now() < deadline,
            "the bar was not finished in time"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let _ = server.child.kill();
    let _ = server.child.wait();
    assert!(!child.wait().unwrap().success());
    // The robot stays where it stopped: restart the controller there.
    let events = read_jsonl(&log);
    let last = events.iter().rev().find(|e| e["event"] == "state").unwrap();
    let q: Vec<String> = last["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap().to_string())
        .collect();
    let server = start_at(&q.join(","), &[]);
    let host = server.host.as_str();
    // Resuming every method at once is refused, naming the one that did not finish; nothing
    // moves.
    let out = draw_t_over(host, "all", &second)
        .args(["--resume", first.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("pass --method rr"), "{stderr}");
    assert!(!second.join("rr").exists(), "nothing ran");
    // Refused before connecting: the controller is still off, and no program was sent.
    let mut c = RtdeClient::connect(
        format!("{host}:30004").parse().unwrap(),
        Duration::from_secs(2),
    )
    .unwrap();
    c.setup_outputs(125.0, &["robot_mode", "runtime_state"])
        .unwrap();
    c.start().unwrap();
    assert_eq!(
        c.receive().unwrap(),
        [rtde::Value::Int32(3), rtde::Value::Uint32(1)],
        "POWER_OFF, no program"
    );
    drop(c);
    let out = draw_t_over(host, "rr", &second)
        .args(["--resume", first.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(second.join("summary.json")).unwrap())
            .unwrap();
    let names: Vec<&str> = summary["runs"][0]["waypoints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "resume",
            "resume lift",
            "middle_up",
            "middle",
            "vertical_end",
            "vertical_end_up"
        ]
    );
    // The first run drew the bar, the resumed one the stem only: no stroke twice.
    let (a, b) = (ink_strokes(&first, "rr"), ink_strokes(&second, "rr"));
    assert_eq!(a.len(), 1, "the first run's bar");
    assert_eq!(b.len(), 1, "the resumed run's stem");
    // The stem starts on the bar: its ink touches the bar only there (within 2 mm of its
    // first point), however long the pen rests or speeds up at that point.
    let start = b[0][0];
    let near_bar_elsewhere = b[0]
        .iter()
        .filter(|p| crate::drawings::dist_to(p, &a) <= 1.0)
        .filter(|p| ((p[0] - start[0]).powi(2) + (p[1] - start[1]).powi(2)).sqrt() > 2.0)
        .count();
    assert_eq!(near_bar_elsewhere, 0, "the resumed ink redraws the bar");
    // Resuming the finished run has nothing left to draw, and says so without moving.
    let third = base.join("third");
    let out = draw_t_over(host, "rr", &third)
        .args(["--resume", second.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("nothing to resume"), "{stderr}");
    assert!(!third.join("rr").exists(), "nothing ran");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn speed_scaling_is_followed_and_pictures_draw_over_the_network() {
    let _machine = crate::alone();
    let server = start_at(T_START, &[]);
    let host = server.host.as_str();
    let robot = format!("ur://{host}");
    let run = |args: &[&str]| -> Value {
        let mut all = vec!["draw"];
        all.extend(args);
        all.extend(["--robot", &robot, "--power-on", "--json"]);
        all.extend(STREAM_TIMEOUT);
        let out = urdraw(&all);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let full = run(&["t", "--method", "ik"]);
    // The speed slider at 50%: the same drawing, every point, twice the controller time.
    let mut c = RtdeClient::connect(
        format!("{host}:30004").parse().unwrap(),
        Duration::from_secs(2),
    )
    .unwrap();
    let (recipe, _) = c
        .setup_inputs(&["speed_slider_mask", "speed_slider_fraction"])
        .unwrap();
    c.send_inputs(recipe, &[rtde::Value::Uint32(1), rtde::Value::Double(0.5)])
        .unwrap();
    std::thread::sleep(Duration::from_millis(50));
    let half = run(&["t", "--method", "ik"]);
    let (a, b) = (&full["runs"][0], &half["runs"][0]);
    assert_eq!(b["status"], "ok");
    assert_eq!(
        a["waypoints"].as_array().unwrap().len(),
        b["waypoints"].as_array().unwrap().len()
    );
    assert_eq!(
        a["iterations"], b["iterations"],
        "no skipped or doubled points"
    );
    let ratio = b["duration_s"].as_f64().unwrap() / a["duration_s"].as_f64().unwrap();
    assert!(
        (1.7..2.3).contains(&ratio),
        "50% speed took {ratio:.2}× as long"
    );
    assert_eq!(b["ink_strokes"], 2);
    c.send_inputs(recipe, &[rtde::Value::Uint32(1), rtde::Value::Double(1.0)])
        .unwrap();
    // A picture over the network.
    let dir = crate::support::TempDir::new("net-pic");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("square.png");
    image::GrayImage::from_fn(120, 120, |x, y| {
        image::Luma([if (30..90).contains(&x) && (30..90).contains(&y) {
            20
        } else {
            230
        }])
    })
    .save(&png)
    .unwrap();
    let pic = run(&["image", png.to_str().unwrap(), "--method", "ik"]);
    assert_eq!(pic["runs"][0]["status"], "ok");
    assert_eq!(pic["runs"][0]["ink_strokes"], 1, "one closed outline");
    // servoj's smoothing (0.03 s) cuts the square's corners a little: within 1 mm of the
    // outline (0.1 mm on the in-process simulator).
    let deviation = pic["runs"][0]["max_stroke_deviation_m"].as_f64().unwrap();
    assert!(deviation < 0.001, "{deviation}");
    // Two pens over the network: the controller holds the arm still at the change for the
    // 0.3 s asked (chunks of moves to where it stands), then draws the second.
    let svg = dir.join("two.svg");
    std::fs::write(
        &svg,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="60" height="20">
  <path d="M 5 10 L 25 10" fill="none" stroke="#1f77b4"/>
  <path d="M 35 10 L 55 10" fill="none" stroke="#d62728"/>
</svg>"##,
    )
    .unwrap();
    let out = dir.join("two");
    let two = run(&[
        "svg",
        svg.to_str().unwrap(),
        "--method",
        "ik",
        "--pen-change-wait-s",
        "0.3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(two["runs"][0]["status"], "ok");
    assert_eq!(two["runs"][0]["ink_strokes"], 2);
    let events: Vec<Value> = std::fs::read_to_string(out.join("ik/run.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let change_t = events
        .iter()
        .find(|e| e["event"] == "message" && e["text"] == "pen 2 of 2 (#d62728): change the pen")
        .and_then(|e| e["t"].as_f64())
        .expect("the pen change's message");
    let states: Vec<(f64, Vec<f64>)> = events
        .iter()
        .filter(|e| e["event"] == "state" && e["t"].as_f64().unwrap() >= change_t)
        .map(|e| (e["t"].as_f64().unwrap(), crate::support::floats(&e["q"])))
        .collect();
    let q0 = &states[0].1;
    let moved_at = states
        .iter()
        .find(|(_, q)| q.iter().zip(q0).any(|(a, b)| (a - b).abs() > 1e-6))
        .map(|(t, _)| *t)
        .unwrap();
    assert!(
        moved_at - change_t >= 0.3 - 0.01,
        "the arm moved {:.3} s into the pen change",
        moved_at - change_t
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_protective_stop_on_the_controller_stops_the_drawing_and_names_the_waypoint() {
    let _machine = crate::alone();
    // The controller's own safety box is stricter than urdraw's cell: the wrist crosses its
    // x_min face part-way along the bar (at about table x = -0.44 m), so the controller
    // protective-stops mid-stroke while urdraw's own checks still pass.
    let server = start_at(T_START, &["--safety-box=-0.42,-0.2,0,0.14,0.8,1.0"]);
    let host = server.host.as_str();
    let dir = crate::support::TempDir::new("pstop");
    let _ = std::fs::remove_dir_all(&dir);
    let out = draw_t_over(host, "ik", &dir).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("waypoint end"), "{stderr}");
    assert!(stderr.contains("protective stop"), "{stderr}");
    // The controller's reason, from its secondary-interface message.
    assert!(stderr.contains("face x_min"), "{stderr}");
    let events = read_jsonl(&dir.join("ik").join("run.jsonl"));
    let last = events.last().unwrap();
    assert_eq!(last["event"], "error", "run.jsonl ends with the error");
    assert!(
        last["message"]
            .as_str()
            .unwrap()
            .contains("protective stop"),
        "{last}"
    );
    // The arm moved part of the way along the bar before the stop, and no waypoint after
    // `start` was recorded as reached.
    let moved = events.iter().filter(|e| e["event"] == "state").count();
    assert!(moved > 10, "only {moved} states before the stop");
    let reached: Vec<&str> = events
        .iter()
        .filter(|e| e["event"] == "waypoint")
        .filter_map(|e| e["name"].as_str())
        .collect();
    assert_eq!(reached, ["start"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_emergency_stop_mid_stroke_stops_the_drawing_and_names_the_waypoint() {
    let _machine = crate::alone();
    let mut server = start_at(T_START, &[]);
    let host = server.host.clone();
    let host = host.as_str();
    let dir = crate::support::TempDir::new("estop");
    let _ = std::fs::remove_dir_all(&dir);
    let child = draw_t_over(host, "rr", &dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // RR draws the bar for about 2 s: press the button (the sim-server's console) during it.
    std::thread::sleep(Duration::from_millis(1500));
    let console = server.child.stdin.as_mut().unwrap();
    std::io::Write::write_all(console, b"estop\n").unwrap();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("an emergency stop"), "{stderr}");
    assert!(
        stderr.contains("waypoint end") || stderr.contains("waypoint middle"),
        "{stderr}"
    );
    // The controller's message, from the secondary interface.
    assert!(stderr.contains("button was pressed"), "{stderr}");
    let events = read_jsonl(&dir.join("rr").join("run.jsonl"));
    let last = events.last().unwrap();
    assert_eq!(last["event"], "error", "run.jsonl ends with the error");
    assert!(
        last["message"].as_str().unwrap().contains("emergency stop"),
        "{last}"
    );
    // While the button is pressed, a new run is refused at once, naming it, even with
    // --power-on; released, the arm is off until someone powers it on.
    let again = dir.join("again");
    let started = Instant::now();
    let out = draw_t_over(host, "ik", &again).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("emergency stop"), "{stderr}");
    assert!(started.elapsed() < Duration::from_secs(3), "{stderr}");
    assert!(!again.join("ik").join("run.jsonl").exists(), "nothing ran");
    let console = server.child.stdin.as_mut().unwrap();
    std::io::Write::write_all(console, b"release\n").unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    let stderr = loop {
        let out = Command::new(env!("CARGO_BIN_EXE_urdraw"))
            .args([
                "draw",
                "t",
                "--robot",
                &format!("ur://{host}"),
                "--method",
                "ik",
            ])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!out.status.success(), "{stderr}");
        if !stderr.contains("emergency stop") || Instant::now() > deadline {
            break stderr;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(stderr.contains("pass --power-on"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sim_server_rejects_an_inverted_safety_box() {
    let _machine = crate::alone();
    let out = Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args([
            "sim-server",
            "--host",
            "127.0.0.1",
            "--safety-box=0.1,-0.2,0,-0.1,0.8,1.0",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("--safety-box"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
}

/// Universal Robots' C++ client library's examples, unmodified (`scripts/build-urcl` builds
/// them under target/urcl), against the sim-server in a network namespace with only
/// loopback: the RTDE client with URCL's full recipes (every variable known, each of UR's
/// type), the dashboard example through load/play/pause/stop/saveLog, the primary pipeline,
/// and send_script — its primary commands from POWER_OFF, its programs run to their end
/// (movej, get_target_tcp_pose, pose_trans, movel), and its bad script's runtime exception.
#[test]
fn urcl_examples_run_against_the_sim_server() {
    let _machine = crate::alone();
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let urcl = repo.join("target/urcl");
    assert!(
        urcl.join("build/examples/send_script").exists(),
        "{} has no URCL build: scripts/build-urcl builds it (cmake, g++) from $URCL_TARBALL, \
         shared/thirdparty/ beside the repository, or UR's repository where a network is there \
         (it says which it found, or how to get one)",
        urcl.display()
    );
    let dir = crate::support::TempDir::new("urcl");
    let out = Command::new("unshare")
        .arg("-n")
        .arg("bash")
        .arg(repo.join("crates/urdraw_cli/tests/urcl_examples.sh"))
        .arg(env!("CARGO_BIN_EXE_urdraw"))
        .arg(urcl.join("src"))
        .arg(urcl.join("build"))
        .arg(python())
        .arg(repo.join("crates/urdraw_cli/tests/browser/rtde_recorder.py"))
        .current_dir(&dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "`unshare -n` failed (it needs root or CAP_SYS_ADMIN): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    for example in [
        "rtde_client_example",
        "dashboard_example",
        "primary_pipeline_example",
        "send_script",
        "driver_example",
    ] {
        assert!(
            text.contains(&format!("EXAMPLE {example} exit=0")),
            "{example} failed:\n{text}"
        );
    }
    for said in [
        "Exiting RTDE read/write example.",
        "Power off command success: 1",
        "Script with name example_fun executed successfully",
        "Caught expected runtime exception from sendScriptBlocking",
        "variable `current_pos` is not defined",
    ] {
        assert!(text.contains(said), "no `{said}` in:\n{text}");
    }
    assert!(!text.contains("NOT_FOUND"), "{text}");
    // URCL's UrDriver: its external_control.urscript (threads, sockets back to the driver's
    // reverse, trajectory and script-command servers) runs, and the arm follows full_driver's
    // servoj stream: the wrist from its start up past 2 rad and back to 0, at 0.0005 rad a
    // 2 ms cycle (0.25 rad/s).
    assert!(
        text.contains("Robot connected to reverse interface"),
        "no reverse connection:\n{text}"
    );
    let states: Vec<Value> = std::fs::read_to_string(dir.join("driver_states.jsonl"))
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .filter(|v: &Value| v.get("q").is_some())
        .collect();
    let wrist: Vec<f64> = states.iter().map(|v| v["q"][5].as_f64().unwrap()).collect();
    let speed = states
        .iter()
        .map(|v| v["qd"][5].as_f64().unwrap().abs())
        .fold(0.0, f64::max);
    let (first, last) = (wrist[0], wrist[wrist.len() - 1]);
    let top = wrist.iter().copied().fold(f64::MIN, f64::max);
    assert!(
        (first - -1.9626).abs() < 1e-3,
        "starts at the T's wrist: {first}"
    );
    assert!((2.0..2.1).contains(&top), "turns up past 2 rad: {top}");
    assert!((-0.1..=0.0).contains(&last), "and back to 0: {last}");
    assert!(
        (speed - 0.25).abs() < 0.03,
        "at full_driver's 0.25 rad/s: peak {speed}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The kinematics builtins against their documented results, computed again here with
/// urdraw_kin: a program sent on 30001 writes `get_forward_kin`, `get_inverse_kin` (with
/// `qnear`), `pose_trans` and `pose_inv` into output registers, read back over RTDE.
#[test]
fn urscript_kinematics_builtins_give_their_documented_results() {
    use std::io::Write;
    use urdraw_kin::{DhModel, JointVector, Pose, fk, model::tool0_from_pen};
    let _machine = crate::alone();
    let server = start(&[]);
    let host = server.host.as_str();
    let q = [0.3, -1.3, 1.4, -1.7, -1.5, 0.4];
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let program = format!(
        "def kin():\n  q = [{q}]\n  x = get_forward_kin(q)\n  qi = get_inverse_kin(x, qnear=q)\n  y = pose_trans(x, p[0.01, 0.02, 0.03, 0, 0, 0.5])\n  z = pose_inv(x)\n  i = 0\n  while i < 6:\n    write_output_float_register(i, x[i])\n    write_output_float_register(6 + i, qi[i])\n    write_output_float_register(12 + i, y[i])\n    write_output_float_register(18 + i, z[i])\n    i = i + 1\n  end\n  write_output_integer_register(0, 1)\nend\n",
        q = list(&q)
    );
    let mut c = RtdeClient::connect(
        format!("{host}:30004").parse().unwrap(),
        Duration::from_secs(2),
    )
    .unwrap();
    let names: Vec<String> = (0..24)
        .map(|i| format!("output_double_register_{i}"))
        .chain(["output_int_register_0".to_string()])
        .collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    c.setup_outputs(125.0, &names).unwrap();
    c.start().unwrap();
    let mut script = std::net::TcpStream::connect(format!("{host}:30001")).unwrap();
    script.write_all(program.as_bytes()).unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    let values = loop {
        let v = c.receive().unwrap();
        if v[24] == rtde::Value::Int32(1) {
            break v;
        }
        assert!(Instant::now() < deadline, "the program did not finish");
    };
    let got = |k: usize| -> [f64; 6] {
        std::array::from_fn(|i| match values[6 * k + i] {
            rtde::Value::Double(d) => d,
            ref other => panic!("{other:?}"),
        })
    };
    // The sim-server's arm: the UR5 with the pen (its default TCP).
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let x = fk::base_from_tcp(&model, &pen, &JointVector::from(q));
    let ur = |p: &Pose<urdraw_kin::Base, urdraw_kin::Tcp>| -> [f64; 6] {
        let t = p.translation();
        let r = urdraw_kin::se3::rotation_log(p.rotation());
        [t.x, t.y, t.z, r.x, r.y, r.z]
    };
    let close = |a: [f64; 6], b: [f64; 6], what: &str| {
        for i in 0..6 {
            assert!((a[i] - b[i]).abs() < 1e-9, "{what}: {a:?} vs {b:?}");
        }
    };
    close(got(0), ur(&x), "get_forward_kin");
    close(got(1), q, "get_inverse_kin with qnear = q gives q");
    let step: Pose<urdraw_kin::Tcp, urdraw_kin::Tcp> = Pose::from_parts(
        nalgebra::Vector3::new(0.01, 0.02, 0.03),
        nalgebra::Rotation3::from_scaled_axis(nalgebra::Vector3::new(0.0, 0.0, 0.5)),
    );
    close(got(2), ur(&(x * step)), "pose_trans(x, step) = x·step");
    let inv = x.inverse();
    let t = inv.translation();
    let r = urdraw_kin::se3::rotation_log(inv.rotation());
    close(got(3), [t.x, t.y, t.z, r.x, r.y, r.z], "pose_inv");
}

#[test]
fn sim_server_exits_within_a_second_on_sigint_and_sigterm_while_serving() {
    let _machine = crate::alone();
    // Started as a shell's background job starts it (SIGINT ignored) and as a foreground one;
    // a program running and an RTDE client that stopped reading its 500 Hz stream.
    for (signal, ignoring_sigint) in [("INT", true), ("TERM", true), ("INT", false)] {
        let mut server = start_at_ignoring_sigint(T_START, &[], ignoring_sigint);
        let host = server.host.clone();
        // A streaming RTDE client and a running program.
        let mut c = RtdeClient::connect(
            format!("{host}:30004").parse().unwrap(),
            Duration::from_secs(2),
        )
        .unwrap();
        c.setup_outputs(500.0, &["timestamp", "actual_q"]).unwrap();
        c.start().unwrap();
        c.receive().unwrap();
        let mut primary = std::net::TcpStream::connect(format!("{host}:30001")).unwrap();
        std::io::Write::write_all(
            &mut primary,
            b"def forever():\n  while True:\n    sync()\n  end\nend\n",
        )
        .unwrap();
        std::thread::sleep(Duration::from_millis(200));
        let sent = Instant::now();
        let status = Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(server.child.id().to_string())
            .status()
            .unwrap();
        assert!(status.success());
        let mut exited = None;
        while sent.elapsed() < Duration::from_secs(3) {
            if let Some(s) = server.child.try_wait().unwrap() {
                exited = Some(s);
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let took = sent.elapsed();
        assert!(exited.is_some(), "SIG{signal}: still running after 3 s");
        assert!(
            took < Duration::from_secs(1),
            "SIG{signal}: exited after {took:?}"
        );
        let status = exited.unwrap();
        let stderr = server.log();
        assert!(status.success(), "SIG{signal}: {status}: {stderr}");
        assert!(
            stderr.contains(&format!("SIG{signal}: stopping the arm"))
                && stderr.contains("stopped"),
            "SIG{signal}: {stderr}"
        );
    }
}
