//! `urdraw sim-server`: a virtual UR controller on the built-in simulator.

use std::time::Duration;

use anyhow::{Context, Result, bail};
use urdraw_kin::JointVector;
use urdraw_sim_server::clock::ClockStats;
use urdraw_sim_server::controller::ControllerState;
use urdraw_sim_server::server::{Ports, ServerConfig, SimServer};

use crate::args::SimServerArgs;
use crate::config::{RobotConfig, parse_exact};

fn parse_version(text: &str) -> Result<[u32; 4]> {
    let parts: Vec<u32> = text
        .split('.')
        .map(|p| p.parse::<u32>())
        .collect::<Result<_, _>>()
        .with_context(|| {
            format!("--controller-version `{text}` is not major.minor.bugfix[.build]")
        })?;
    match parts.as_slice() {
        [a, b, c] => Ok([*a, *b, *c, 108_318]),
        [a, b, c, d] => Ok([*a, *b, *c, *d]),
        _ => bail!("--controller-version `{text}` is not major.minor.bugfix[.build]"),
    }
}

/// Prints the virtual controller's log (connections closed for bad packages, rejected
/// scripts, protective and emergency stops) on stderr, one line each; of the libraries
/// under it (RustDDS for `--ros2`), only errors, named by their crate (RustDDS logs each
/// discovery event at `info` and a peer's goodbye as a warning), and none once the server
/// stops ([`LIBRARIES_QUIET`]).
struct StderrLog;

/// Set when the server stops: RustDDS logs as errors the events that reach its endpoints
/// as they are removed, which say nothing to the user.
static LIBRARIES_QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

impl log::Log for StderrLog {
    fn enabled(&self, metadata: &log::Metadata<'_>) -> bool {
        if metadata.target().starts_with("urdraw") {
            metadata.level() <= log::Level::Info
        } else {
            metadata.level() <= log::Level::Error
                && !LIBRARIES_QUIET.load(std::sync::atomic::Ordering::Relaxed)
        }
    }
    fn log(&self, record: &log::Record<'_>) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let target = record.target();
        if target.starts_with("urdraw") {
            errln!("sim-server: {}", record.args());
        } else {
            let library = target.split("::").next().unwrap_or(target);
            errln!("sim-server: {library}: {}", record.args());
        }
    }
    fn flush(&self) {}
}

static STDERR_LOG: StderrLog = StderrLog;

/// Stops the arm and the server on SIGINT or SIGTERM, within 1 s: the program ends, the
/// control loop, the listeners and every connection stop (a client that stopped reading its
/// RTDE stream included: the loop never blocks on a socket), and the process exits 0.
fn stop_on_signal(server: &std::sync::Arc<SimServer>, signal: &str) -> Result<()> {
    errln!("sim-server: {signal}: stopping the arm and closing every connection");
    let (done, stopped) = std::sync::mpsc::channel();
    let stopping = std::sync::Arc::clone(server);
    std::thread::spawn(move || {
        stopping.stop();
        let _ = done.send(());
    });
    if stopped.recv_timeout(Duration::from_millis(800)).is_err() {
        errln!("sim-server: the program did not end within 0.8 s; exiting all the same");
    }
    // Connections notice the stop within their next poll (at most 100 ms).
    std::thread::sleep(Duration::from_millis(120));
    errln!("sim-server: stopped");
    Ok(())
}

/// Runs until SIGINT or SIGTERM.
pub fn sim_server(args: SimServerArgs) -> Result<()> {
    if log::set_logger(&STDERR_LOG).is_ok() {
        log::set_max_level(log::LevelFilter::Info);
    }
    crate::signals::handle().context("cannot handle SIGINT and SIGTERM")?;
    let config = RobotConfig::new(&args.robot)?;
    let q: JointVector = match &args.initial_joints {
        Some(text) => config.joints(text, "--initial-joints")?,
        None => urdraw_control::task_t::default_start_joints(),
    };
    // The surface stays where the SPEC puts it relative to the reference board.
    let world = match &args.surface.surface {
        Some(_) => {
            let w = crate::config::World::new(&args.surface, &config)?;
            Some(urdraw_sim_server::controller::contact::World {
                contact: w.contact(&w.reference),
                tool0_from_pen: config.robot.tool0_from_tcp,
            })
        }
        None => None,
    };
    let robot = config.robot;
    let version = parse_version(&args.controller_version)?;
    let mut state = ControllerState::new(robot.model.clone(), robot.tool0_from_tcp, q, version);
    if let Some(text) = &args.safety_box {
        let v = parse_exact::<6>(text, "--safety-box")?;
        if !(v[0] < v[3] && v[1] < v[4] && v[2] < v[5]) {
            bail!("--safety-box: each minimum must be below its maximum, got {text}");
        }
        state.safety_box_in_table_m = Some(([v[0], v[1], v[2]], [v[3], v[4], v[5]]));
    }
    let config = ServerConfig {
        host: args.host,
        cb3: args.cb3,
        ports: Ports::default(),
        world,
    };
    let server = SimServer::start(state, config)
        .with_context(|| format!("cannot listen on {}", args.host))?;
    for (name, addr) in &server.addresses {
        outln!("sim-server: {name} listening on {addr}")?;
    }
    outln!(
        "sim-server: {} at {} Hz, controller version {}",
        robot.model.name(),
        if args.cb3 { 125 } else { 500 },
        args.controller_version
    )?;
    if let (Some(text), Some(world)) = (&args.surface.surface, &world) {
        let surface = world.contact.surface;
        let (n, o) = (surface.normal(), surface.base_from_plane.translation());
        outln!(
            "sim-server: the pen meets a surface (--surface {text}): normal [{:.4}, {:.4}, {:.4}] through [{:.4}, {:.4}, {:.4}] m; protective stop over {} N",
            n.x,
            n.y,
            n.z,
            o.x,
            o.y,
            o.z,
            world.contact.max_force_n
        )?;
    }
    outln!(
        "sim-server: type `estop` and Enter to press the emergency stop, `release` to release it"
    )?;
    // The console stands in for the pendant's emergency-stop button.
    let server = std::sync::Arc::new(server);
    let _pendant = match args.pendant {
        Some(addr) => Some(start_pendant(addr, &server)?),
        None => None,
    };
    // --ros2: its states on a ROS 2 graph; a node that cannot start is a warning.
    let ros2_stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let mut ros2_thread: Option<std::thread::JoinHandle<()>> = None;
    if args.ros2 {
        #[cfg(feature = "ros2")]
        match crate::ros2::serve_controller(
            std::sync::Arc::clone(&server),
            &args.ros2_namespace,
            !args.ros2_no_tool0_tf,
            std::sync::Arc::clone(&ros2_stop),
        ) {
            Ok(thread) => {
                ros2_thread = Some(thread);
                outln!(
                    "sim-server: on the ROS 2 graph as /{}urdraw",
                    match args.ros2_namespace.trim_matches('/') {
                        "" => String::new(),
                        ns => format!("{ns}/"),
                    }
                )?
            }
            Err(e) => errln!("sim-server: warning: --ros2: {e}; serving without ROS 2"),
        }
        #[cfg(not(feature = "ros2"))]
        errln!(
            "sim-server: warning: --ros2: this urdraw was built without ROS 2 (its feature `ros2`)"
        );
    }
    {
        let server = std::sync::Arc::clone(&server);
        std::thread::spawn(move || {
            let mut stdin = std::io::stdin().lock();
            let mut bytes = Vec::new();
            // Until stdin ends: a line that is not UTF-8 is refused and the console goes on
            // (the e-stop must not die of one bad byte).
            loop {
                match crate::lines::read_line(&mut stdin, &mut bytes) {
                    Ok(crate::lines::Line::End) => break,
                    Ok(crate::lines::Line::Whole) => {}
                    Ok(crate::lines::Line::TooLong) => {
                        errln!("sim-server: console: a line over 1 MiB, ignored (estop, release)");
                        continue;
                    }
                    Err(e) => {
                        errln!("sim-server: console: cannot read stdin ({e}); the console stops");
                        break;
                    }
                }
                let Ok(line) = std::str::from_utf8(&bytes) else {
                    errln!(
                        "sim-server: console: a line that is not UTF-8, ignored (estop, release)"
                    );
                    continue;
                };
                match line.trim() {
                    "estop" => server.emergency_stop(),
                    "release" => server.release_emergency_stop(),
                    "" => {}
                    other => {
                        errln!("sim-server: console: `{other}` is not a command (estop, release)")
                    }
                }
            }
        });
    }
    let mut reported = ClockStats::default();
    let mut next_report = std::time::Instant::now() + Duration::from_secs(1);
    loop {
        std::thread::sleep(Duration::from_millis(20));
        if let Some(signal) = crate::signals::received() {
            // The publisher first (it ends within its 1 ms poll), so that its node leaves
            // the graph as it goes.
            LIBRARIES_QUIET.store(true, std::sync::atomic::Ordering::Relaxed);
            ros2_stop.store(true, std::sync::atomic::Ordering::Relaxed);
            if let Some(thread) = ros2_thread.take() {
                let _ = thread.join();
            }
            return stop_on_signal(&server, signal);
        }
        if std::time::Instant::now() < next_report {
            continue;
        }
        next_report += Duration::from_secs(1);
        let stats = server.clock_stats();
        if args.clock_stats && stats != reported {
            errln!(
                "sim-server: control loop so far: {} late ticks caught up, {} delays over 50 ms, {} program overruns",
                stats.late_ticks,
                stats.resyncs,
                stats.program_overruns
            );
            reported = stats;
        }
    }
}

/// The virtual controller as the pendant's page drives it, and the newest jog press released.
struct ServerPendant(std::sync::Arc<SimServer>, std::sync::atomic::AtomicU64);

impl urdraw_live::pendant::Pendant for ServerPendant {
    fn joints(&self) -> (f64, JointVector) {
        self.0.with_state(|s| (s.timestamp_secs(), s.q))
    }

    fn status(&self) -> serde_json::Value {
        self.0.with_state(|s| {
            serde_json::json!({
                "robot_mode": s.robot_mode.name(),
                "safety_mode": s.safety_mode.name(),
                "program": format!("{:?}", s.program),
                "speed_slider": s.speed_slider,
                "free_drive": s.free_drive,
                "jogging": s.jog_qd.amax() > 0.0,
            })
        })
    }

    fn act(&self, action: &urdraw_live::pendant::Action) -> Result<String, String> {
        use urdraw_live::pendant::Action;
        use urdraw_sim_server::motion::JogAxis;
        let server = &self.0;
        Ok(match action {
            Action::Jog {
                axis,
                direction,
                press,
            } => {
                use std::sync::atomic::Ordering;
                if press.is_some_and(|p| p <= self.1.load(Ordering::SeqCst)) {
                    return Ok("released already".into()); // a heartbeat that came late
                }
                let axis = match axis.as_str() {
                    "x" => JogAxis::Linear(0),
                    "y" => JogAxis::Linear(1),
                    "z" => JogAxis::Linear(2),
                    "rx" => JogAxis::Angular(0),
                    "ry" => JogAxis::Angular(1),
                    "rz" => JogAxis::Angular(2),
                    j => match j.strip_prefix('j').and_then(|n| n.parse::<usize>().ok()) {
                        Some(n @ 1..=6) => JogAxis::Joint(n - 1),
                        _ => return Err(format!("`{j}` is not j1…j6, x, y, z, rx, ry or rz")),
                    },
                };
                server.jog(axis, *direction);
                "jogging".into()
            }
            Action::Release { press } => {
                if let Some(p) = press {
                    self.1.fetch_max(*p, std::sync::atomic::Ordering::SeqCst);
                }
                server.stop_jog();
                "released".into()
            }
            Action::EmergencyStop => {
                server.emergency_stop();
                "emergency stop".into()
            }
            Action::ReleaseEmergencyStop => {
                server.release_emergency_stop();
                "emergency stop released: power on and release the brakes".into()
            }
            Action::PowerOn => server.dashboard("power on"),
            Action::PowerOff => server.dashboard("power off"),
            Action::BrakeRelease => server.dashboard("brake release"),
            Action::UnlockProtectiveStop => server.dashboard("unlock protective stop"),
            Action::SpeedSlider(f) => {
                server.with_state(|s| s.speed_slider = *f);
                format!("speed {:.0}%", f * 100.0)
            }
            Action::FreeDrive(on) => {
                server.with_state(|s| s.free_drive = *on);
                if *on {
                    "free-drive on"
                } else {
                    "free-drive off"
                }
                .into()
            }
        })
    }
}

/// `--pendant`: the page's server and the loop that feeds it, for as long as the server runs.
fn start_pendant(
    addr: std::net::SocketAddr,
    server: &std::sync::Arc<SimServer>,
) -> Result<urdraw_live::http::LiveServer> {
    let (model, tcp, safety_box) =
        server.with_state(|s| (s.model.clone(), s.tool0_from_tcp, s.safety_box_in_table_m));
    let mut safety = urdraw_control::safety::SafetyConfig::default_for(&model);
    if let Some((lo, hi)) = safety_box {
        safety.box_min_in_table_m = lo.into();
        safety.box_max_in_table_m = hi.into();
    }
    let board = urdraw_robot::Board::horizontal(0.0);
    let scene = urdraw_live::Scene {
        mode: "pendant".into(),
        q_start: server.with_state(|s| std::array::from_fn(|i| s.q[i])),
        ..urdraw_live::Scene::new("sim-server", &model, &safety, &board, [])
    };
    let hub = urdraw_live::Hub::new(&scene);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    urdraw_live::pendant::watch(
        &hub,
        std::sync::Arc::new(ServerPendant(
            std::sync::Arc::clone(server),
            std::sync::atomic::AtomicU64::new(0),
        )),
        &model,
        &tcp,
        &board,
        stop,
    );
    let live = urdraw_live::http::serve(addr, hub)
        .map_err(|e| anyhow::anyhow!("--pendant {addr}: cannot listen there: {e}"))?;
    outln!("sim-server: pendant on http://{}/", live.addr)?;
    Ok(live)
}
