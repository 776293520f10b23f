//! The primary (30001), secondary (30002) and realtime (30003) connections: the state they
//! stream, and the scripts they receive, handed to the runner whole.

use std::io::{Read, Write};
use std::net::{IpAddr, TcpStream};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use urdraw_kin::JointVector;
use urdraw_ur::primary::{self, DhTable, RobotStateData};

use crate::controller::{ProgramState, RobotMode, SafetyMode, ur_pose};
use crate::program::runner::{now_ms, submit};
use crate::shared::Shared;
use crate::util::{lock, peer, retry, send};

/// The longest script a client may send, bytes.
pub const MAX_SCRIPT: usize = 1 << 20;

fn robot_state(shared: &Shared) -> Vec<u8> {
    let s = lock(&shared.state);
    let m = &s.model;
    let six = |v: &JointVector| std::array::from_fn(|i| v[i]);
    primary::encode_robot_state(&RobotStateData {
        timestamp_ms: (s.timestamp_secs() * 1e3) as u64,
        power_on: s.robot_mode != RobotMode::PowerOff,
        protective_stopped: s.safety_mode == SafetyMode::ProtectiveStop,
        emergency_stopped: s.safety_mode == SafetyMode::RobotEmergencyStop,
        program_running: s.program == ProgramState::Playing,
        program_paused: s.program == ProgramState::Paused,
        robot_mode: s.robot_mode.code() as i8,
        speed_scaling: 1.0,
        q_actual: six(&s.q),
        q_target: six(&s.q),
        qd_actual: six(&s.qd),
        tcp_pose: s.tcp_pose(),
        tcp_offset: ur_pose(&s.tool0_from_tcp),
        dh: DhTable {
            a_m: *m.a_m(),
            d_m: *m.d_m(),
            alpha_rad: *m.alpha_rad(),
            theta_offset_rad: *m.theta_offset_rad(),
        },
        joint_limits: {
            let l = m.limits();
            std::array::from_fn(|i| {
                (
                    l.position_min_rad[i],
                    l.position_max_rad[i],
                    l.speed_max_rad_per_s[i],
                    l.accel_max_rad_per_s2[i],
                )
            })
        },
        // URCL's robot types: UR3 1, UR5 2, UR10 3, UR16 4, UR20 7, UR30 8; other models 2.
        robot_type: match m.name().trim_end_matches('e') {
            "ur3" => 1,
            "ur10" => 3,
            "ur16" => 4,
            "ur20" => 7,
            "ur30" => 8,
            _ => 2,
        },
        safety_mode: s.safety_mode.code() as u8,
        digital_outputs: (s.digital_outputs & 0xffff) as u32,
        analog_outputs: s.analog_outputs,
        tool_output_voltage_v: s.tool_voltage_v as u8,
    })
}

/// Splits received text into programs: a `def`/`sec` block up to its `end` in column 1, or a
/// single line. Returns what is complete; the rest stays in `pending`.
fn take_scripts(pending: &mut String) -> Vec<String> {
    let mut out = Vec::new();
    while let Some(first_end) = pending.find('\n') {
        let first = &pending[..first_end];
        if first.trim().is_empty() {
            pending.drain(..=first_end);
            continue;
        }
        if first.starts_with("def ") || first.starts_with("sec ") {
            // Find a line that is exactly `end` (column 1).
            let mut at = first_end + 1;
            let mut found = None;
            while let Some(rel) = pending[at..].find('\n') {
                let line = &pending[at..at + rel];
                if line.trim_end() == "end" {
                    found = Some(at + rel + 1);
                    break;
                }
                at += rel + 1;
            }
            match found {
                Some(end) => out.push(pending.drain(..end).collect()),
                None => break,
            }
        } else {
            out.push(pending.drain(..=first_end).collect());
        }
    }
    out
}

/// A primary (30001) or secondary (30002) client: VERSION first, ROBOT_STATE at 10 Hz,
/// broadcast messages, scripts in.
pub(crate) fn serve_primary(mut stream: TcpStream, shared: Arc<Shared>) {
    let who = peer(&stream);
    let _ = stream.set_nodelay(true);
    if stream.set_nonblocking(true).is_err() {
        return;
    }
    let mut sent = lock(&shared.messages).len();
    if send(
        &mut stream,
        &primary::encode_version(now_ms(&shared), lock(&shared.state).version),
    )
    .is_err()
    {
        return;
    }
    let mut pending = String::new();
    let mut next_state = Instant::now();
    while !shared.stop.load(Ordering::Relaxed) {
        if !read_scripts(&mut stream, &mut pending, &shared, &who) {
            return;
        }
        let new: Vec<Vec<u8>> = {
            let m = lock(&shared.messages);
            let from = sent.min(m.len());
            sent = m.len();
            m[from..].to_vec()
        };
        for msg in new {
            if send(&mut stream, &msg).is_err() {
                return;
            }
        }
        if Instant::now() >= next_state {
            next_state += Duration::from_millis(100);
            if send(&mut stream, &robot_state(&shared)).is_err() {
                return;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The realtime client (30003): the 1,116-byte package every control period (dropped when
/// the client does not read), scripts in.
pub(crate) fn serve_realtime(mut stream: TcpStream, shared: Arc<Shared>) {
    let who = peer(&stream);
    let _ = stream.set_nodelay(true);
    if stream.set_nonblocking(true).is_err() {
        return;
    }
    let period = Duration::from_secs_f64(shared.config.period_secs());
    let mut pending = String::new();
    let mut next = Instant::now();
    while !shared.stop.load(Ordering::Relaxed) {
        if !read_scripts(&mut stream, &mut pending, &shared, &who) {
            return;
        }
        let bytes = {
            let s = lock(&shared.state);
            let program = f64::from(s.program.runtime_state());
            primary::encode_realtime(
                s.timestamp_secs(),
                &std::array::from_fn(|i| s.q[i]),
                &std::array::from_fn(|i| s.qd[i]),
                &s.tcp_pose(),
                f64::from(s.robot_mode.code()),
                f64::from(s.safety_mode.code()),
                program,
            )
        };
        match stream.write(&bytes) {
            Ok(n) if n < bytes.len() => {
                if send(&mut stream, &bytes[n..]).is_err() {
                    return;
                }
            }
            Ok(_) => {}
            Err(e) if retry(&e) => {}
            Err(_) => return,
        }
        next += period;
        let now = Instant::now();
        if next < now {
            next = now + period;
        }
        std::thread::sleep(next - now);
    }
}

fn client_ip(stream: &TcpStream) -> Option<IpAddr> {
    stream.peer_addr().ok().map(|a| a.ip())
}

/// Reads what arrived; submits complete scripts. False when the connection is over.
fn read_scripts(
    stream: &mut TcpStream,
    pending: &mut String,
    shared: &Arc<Shared>,
    who: &str,
) -> bool {
    let mut chunk = [0u8; 8192];
    match stream.read(&mut chunk) {
        Ok(0) => {
            // The client closed: run what it sent last, even without a final newline.
            if !pending.trim().is_empty() {
                pending.push('\n');
                for s in take_scripts(pending) {
                    submit(shared, &s, client_ip(stream));
                }
            }
            false
        }
        Ok(n) => {
            pending.push_str(&String::from_utf8_lossy(&chunk[..n]));
            if pending.len() > MAX_SCRIPT {
                log::warn!(
                    "script client {who}: closing: over {MAX_SCRIPT} bytes without a complete program"
                );
                return false;
            }
            for s in take_scripts(pending) {
                submit(shared, &s, client_ip(stream));
            }
            true
        }
        Err(e) if retry(&e) => true,
        Err(_) => false,
    }
}
