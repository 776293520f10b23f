//! RTDE streaming at 500 Hz to four clients (issue 6): inter-package jitter and the server's
//! CPU use. `rtde_jitter PATH/TO/urdraw [SECONDS]` starts `urdraw sim-server` on 127.0.0.9,
//! connects four clients with ur_rtde's 58-variable recipe, and prints the distribution of
//! |interval − 2 ms| over all packages, and the server's CPU time over wall time.
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use urdraw_ur_client::client::RtdeClient;

const NAMES: &str = "timestamp,target_q,target_qd,target_qdd,target_current,target_moment,actual_q,actual_qd,actual_current,joint_control_output,actual_TCP_pose,actual_TCP_speed,actual_TCP_force,target_TCP_pose,target_TCP_speed,actual_digital_input_bits,joint_temperatures,actual_execution_time,robot_mode,joint_mode,safety_mode,actual_tool_accelerometer,speed_scaling,target_speed_fraction,actual_momentum,actual_main_voltage,actual_robot_voltage,actual_robot_current,actual_joint_voltage,actual_digital_output_bits,runtime_state,standard_analog_input0,standard_analog_input1,standard_analog_output0,standard_analog_output1,robot_status_bits,safety_status_bits,ft_raw_wrench,payload,payload_cog,payload_inertia";

fn cpu_ticks(pid: u32) -> Result<f64, Box<dyn std::error::Error>> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"))?;
    let fields: Vec<&str> = stat
        .rsplit(')')
        .next()
        .ok_or("stat")?
        .split_whitespace()
        .collect();
    Ok(fields[11].parse::<f64>()? + fields[12].parse::<f64>()?)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let exe = args
        .get(1)
        .ok_or("usage: rtde_jitter PATH/TO/urdraw [SECONDS]")?;
    let seconds: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(10.0);
    let host = "127.0.0.9";
    let mut server = Command::new(exe)
        .args(["sim-server", "--host", host])
        .stdout(Stdio::null())
        .spawn()?;
    let addr = format!("{host}:30004").parse()?;
    let deadline = Instant::now() + Duration::from_secs(10);
    while std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(100)).is_err() {
        if Instant::now() > deadline {
            return Err("sim-server did not start".into());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let names: Vec<&str> = NAMES.split(',').collect();
    let threads: Vec<_> = (0..4)
        .map(|_| {
            let names = names.clone();
            std::thread::spawn(move || -> Result<Vec<f64>, String> {
                let mut c =
                    RtdeClient::connect(addr, Duration::from_secs(2)).map_err(|e| e.to_string())?;
                c.setup_outputs(500.0, &names).map_err(|e| e.to_string())?;
                c.start().map_err(|e| e.to_string())?;
                let mut last = None;
                let mut jitter = Vec::new();
                let end = Instant::now() + Duration::from_secs_f64(seconds);
                while Instant::now() < end {
                    c.receive().map_err(|e| e.to_string())?;
                    let now = Instant::now();
                    if let Some(prev) = last {
                        let dt: Duration = now - prev;
                        jitter.push((dt.as_secs_f64() - 0.002).abs() * 1e3);
                    }
                    last = Some(now);
                }
                Ok(jitter)
            })
        })
        .collect();
    let ticks_per_s = 100.0; // USER_HZ on Linux
    std::thread::sleep(Duration::from_secs(1));
    let (c0, t0) = (cpu_ticks(server.id())?, Instant::now());
    let mut all = Vec::new();
    for t in threads {
        all.extend(t.join().map_err(|_| "client panicked")??);
    }
    let (c1, t1) = (cpu_ticks(server.id())?, Instant::now());
    let _ = server.kill();
    all.sort_by(f64::total_cmp);
    let pick = |p: f64| all[((all.len() as f64 - 1.0) * p) as usize];
    println!(
        "{} packages to 4 clients over {seconds} s: jitter |dt - 2 ms| p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        all.len(),
        pick(0.5),
        pick(0.99),
        all.last().copied().unwrap_or(0.0)
    );
    println!(
        "server CPU: {:.1}% of one core",
        100.0 * (c1 - c0) / ticks_per_s / (t1 - t0).as_secs_f64()
    );
    Ok(())
}
