//! `urdraw draw t`: the letter T on the simulated robot with IK, RR and/or JT.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand, ValueEnum};
use nalgebra::{Rotation3, Vector3};
use serde_json::{Value, json};
use urdraw_control::controller::{Method, SingularityPolicy, StepContext};
use urdraw_control::driver::{self, DriveOptions, Event, EventSink, RunReport, RunStatus};
use urdraw_control::plan::Plan;
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::task_t;
use urdraw_kin::{Base, JointVector, Pose, Tcp, fk, ik};
use urdraw_robot::sim::{SimConfig, SimRobot};

use crate::args::{Robot, parse_exact, parse_numbers, parse_tcp};

/// `urdraw draw`.
#[derive(Args, Debug)]
pub struct DrawArgs {
    /// What to draw.
    #[command(subcommand)]
    pub task: DrawTask,
}

/// The drawing tasks.
#[derive(Subcommand, Debug)]
pub enum DrawTask {
    /// The letter T between two taught poses (SPEC §6).
    T(DrawTArgs),
}

/// `--method`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Analytic inverse kinematics.
    Ik,
    /// Resolved-rate control.
    Rr,
    /// Jacobian-transpose control.
    Jt,
    /// The three, one after another, each from the start configuration.
    All,
}

/// `--preset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    /// urdraw's defaults: 0.1 mm / 0.1°, straight strokes, damped least squares.
    Urdraw,
    /// The original MATLAB project: 5 mm / 3°, gains 0.5 / 0.4, point-to-point, abort at singularities.
    Matlab,
}

/// `--singularity`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SingularityArg {
    /// Damped least squares near singularities.
    Damped,
    /// Abort with a message.
    Abort,
}

/// `urdraw draw t`.
#[derive(Args, Debug)]
pub struct DrawTArgs {
    /// Control method.
    #[arg(long, value_enum, default_value = "all")]
    pub method: MethodArg,
    /// Taught start joints Q1,...,Q6 (default: the built-in UR5 teaching).
    #[arg(
        long,
        value_name = "Q1,...,Q6",
        allow_hyphen_values = true,
        conflicts_with = "start_pose"
    )]
    pub start_joints: Option<String>,
    /// Taught end joints Q1,...,Q6.
    #[arg(
        long,
        value_name = "Q1,...,Q6",
        allow_hyphen_values = true,
        conflicts_with = "end_pose"
    )]
    pub end_joints: Option<String>,
    /// Taught start pose: pen tip X,Y,Z in base (m), optional R,P,Y (default pen down).
    #[arg(long, value_name = "X,Y,Z[,R,P,Y]", allow_hyphen_values = true)]
    pub start_pose: Option<String>,
    /// Taught end pose, as --start-pose.
    #[arg(long, value_name = "X,Y,Z[,R,P,Y]", allow_hyphen_values = true)]
    pub end_pose: Option<String>,
    /// Tolerances and motion style.
    #[arg(long, value_enum, default_value = "urdraw")]
    pub preset: PresetArg,
    /// Write summary.json and, per method, run.jsonl and drawing.svg here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Pace the simulator in wall time.
    #[arg(long)]
    pub realtime: bool,
    /// Built-in robot model.
    #[arg(long, default_value = "ur5", conflicts_with = "model_file")]
    pub model: String,
    /// A robot model file (TOML).
    #[arg(long, value_name = "FILE")]
    pub model_file: Option<PathBuf>,
    /// Tool centre point: pen (default), tool0, or X,Y,Z[,RX,RY,RZ] in tool0.
    #[arg(long, default_value = "pen")]
    pub tcp: String,
    /// Angles of --start-joints, --end-joints and R,P,Y in degrees.
    #[arg(long)]
    pub deg: bool,
    /// Joint speed limit, rad/s (at most the model's hardware limit, π on a UR5).
    #[arg(long, default_value_t = 1.0, value_name = "RAD_PER_S")]
    pub speed_limit: f64,
    /// Pen speed limit, m/s.
    #[arg(long, default_value_t = 0.25, value_name = "M_PER_S")]
    pub tcp_speed_limit: f64,
    /// Stop tolerance on position, mm (preset default: 0.1, matlab 5).
    #[arg(long, value_name = "MM")]
    pub eps_v_mm: Option<f64>,
    /// Stop tolerance on orientation, degrees (preset default: 0.1, matlab 3).
    #[arg(long, value_name = "DEG")]
    pub eps_w_deg: Option<f64>,
    /// RR gain K.
    #[arg(long, default_value_t = 0.5)]
    pub gain_rr: f64,
    /// JT gain K.
    #[arg(long, default_value_t = 0.4)]
    pub gain_jt: f64,
    /// Near singularities (preset default: damped; matlab: abort).
    #[arg(long, value_enum)]
    pub singularity: Option<SingularityArg>,
    /// |det J_b| below this is singular.
    #[arg(long, default_value_t = 1e-6)]
    pub det_threshold: f64,
    /// Controller steps allowed per waypoint.
    #[arg(long, default_value_t = 100_000)]
    pub max_iterations: usize,
    /// Pause after each waypoint, s.
    #[arg(long, default_value_t = 0.0, value_name = "SECS")]
    pub settle: f64,
    /// Pen lift between strokes, mm.
    #[arg(long, default_value_t = 20.0, value_name = "MM")]
    pub lift_mm: f64,
    /// Largest spacing of straight-line targets, mm (default 5 for IK, 1 for RR and JT).
    #[arg(long, value_name = "MM")]
    pub spacing_mm: Option<f64>,
}

/// `urdraw draw ...`; returns whether every run succeeded.
pub fn draw(args: DrawArgs) -> Result<bool> {
    match args.task {
        DrawTask::T(t) => draw_t(t),
    }
}

fn positive(value: f64, what: &str) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        bail!("{what} must be a positive number, got {value}")
    }
}

fn parse_pose(text: &str, what: &str, to_rad: f64) -> Result<Pose<Base, Tcp>> {
    let v = parse_numbers(text, what)?;
    let (xyz, rpy) = match v.as_slice() {
        [x, y, z] => ([*x, *y, *z], [std::f64::consts::PI, 0.0, 0.0]),
        [x, y, z, r, p, yaw] => ([*x, *y, *z], [r * to_rad, p * to_rad, yaw * to_rad]),
        _ => bail!(
            "{what} needs X,Y,Z or X,Y,Z,R,P,Y (6 numbers), got {} numbers",
            v.len()
        ),
    };
    Ok(Pose::from_parts(
        Vector3::from(xyz),
        Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    ))
}

fn joints_arg(text: &str, what: &str, to_rad: f64, robot: &Robot) -> Result<JointVector> {
    let q = JointVector::from(parse_exact::<6>(text, what)?) * to_rad;
    if let Some((i, v)) = robot.model.limits().first_violation(&q) {
        bail!(
            "{what}: joint {} = {v:.4} rad is outside its limits [{:.4}, {:.4}] rad",
            i + 1,
            robot.model.limits().position_min_rad[i],
            robot.model.limits().position_max_rad[i]
        );
    }
    Ok(q)
}

/// The joints for a taught pose: the safe IK solution nearest `near` within the joint limits
/// (or the nearest of all, when none is safe, so that the preflight names the violation).
fn joints_for_pose(
    robot: &Robot,
    safety: &Safety,
    pose: &Pose<Base, Tcp>,
    near: &JointVector,
    name: &str,
) -> Result<JointVector> {
    let solutions = ik::ik_tcp(&robot.model, &robot.tool0_from_tcp, pose, near);
    if solutions.is_empty() {
        bail!(
            "waypoint {name}: unreachable taught pose at ({:.4}, {:.4}, {:.4}) m in base",
            pose.translation().x,
            pose.translation().y,
            pose.translation().z
        );
    }
    let limits = robot.model.limits();
    ik::select_nearest(&solutions, near, limits, |q| {
        safety.is_safe(&robot.model, &robot.tool0_from_tcp, q)
    })
    .or_else(|| ik::select_nearest(&solutions, near, limits, |_| true))
    .map(|(q, _)| q)
    .ok_or_else(|| anyhow!("waypoint {name}: no IK solution within the joint limits"))
}

struct Setup {
    robot: Robot,
    q_start: JointVector,
    plan: Plan,
    safety: Safety,
    options: Vec<DriveOptions>,
}

fn setup(args: &DrawTArgs) -> Result<Setup> {
    let to_rad = if args.deg {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    };
    let opts = crate::args::KinOptions {
        deg: args.deg,
        frame: crate::args::FrameArg::Base,
        json: false,
        batch: false,
        model: args.model.clone(),
        model_file: args.model_file.clone(),
        tcp: None,
    };
    let mut robot = opts.robot()?;
    let (tcp, name) = parse_tcp(&args.tcp, to_rad)?;
    robot.tool0_from_tcp = tcp;
    robot.tcp_name = name;
    let speed = positive(args.speed_limit, "--speed-limit")?;
    let hardware = robot.model.limits().speed_max_rad_per_s;
    if let Some(i) = (0..6).find(|&i| speed > hardware[i] + 1e-12) {
        bail!(
            "--speed-limit {speed} rad/s is over joint {}'s hardware limit {:.4} rad/s on the {}",
            i + 1,
            hardware[i],
            robot.model.name()
        );
    }
    let mut safety_config = SafetyConfig::default_for(&robot.model);
    safety_config.speed_limit_rad_per_s = [speed; 6];
    let safety = Safety::new(safety_config);
    let default_start = task_t::default_start_joints();
    let (q_start, g_start) = match (&args.start_joints, &args.start_pose) {
        (Some(text), _) => {
            let q = joints_arg(text, "--start-joints", to_rad, &robot)?;
            (
                q,
                fk::base_from_tcp(&robot.model, &robot.tool0_from_tcp, &q),
            )
        }
        (None, Some(text)) => {
            let pose = parse_pose(text, "--start-pose", to_rad)?;
            (
                joints_for_pose(&robot, &safety, &pose, &default_start, "start")?,
                pose,
            )
        }
        (None, None) => (
            default_start,
            fk::base_from_tcp(&robot.model, &robot.tool0_from_tcp, &default_start),
        ),
    };
    let g_end = match (&args.end_joints, &args.end_pose) {
        (Some(text), _) => {
            let q = joints_arg(text, "--end-joints", to_rad, &robot)?;
            fk::base_from_tcp(&robot.model, &robot.tool0_from_tcp, &q)
        }
        (None, Some(text)) => {
            let pose = parse_pose(text, "--end-pose", to_rad)?;
            joints_for_pose(&robot, &safety, &pose, &q_start, "end")?;
            pose
        }
        (None, None) => {
            let q = task_t::default_end_joints();
            fk::base_from_tcp(&robot.model, &robot.tool0_from_tcp, &q)
        }
    };
    let lift_m = positive(args.lift_mm, "--lift-mm")? * 1e-3;
    let plan = task_t::plan_t(&g_start, &g_end, lift_m)?;
    let methods: Vec<Method> = match args.method {
        MethodArg::Ik => vec![Method::Ik],
        MethodArg::Rr => vec![Method::Rr],
        MethodArg::Jt => vec![Method::Jt],
        MethodArg::All => vec![Method::Ik, Method::Rr, Method::Jt],
    };
    let mut options = Vec::new();
    for method in methods {
        let mut o = match args.preset {
            PresetArg::Urdraw => DriveOptions::new(method),
            PresetArg::Matlab => DriveOptions::matlab(method),
        };
        o.speed_limit_rad_per_s = [speed; 6];
        o.tcp_speed_limit_m_per_s = positive(args.tcp_speed_limit, "--tcp-speed-limit")?;
        if let Some(mm) = args.eps_v_mm {
            o.controller.eps_v_m = positive(mm, "--eps-v-mm")? * 1e-3;
        }
        if let Some(deg) = args.eps_w_deg {
            o.controller.eps_w_rad = positive(deg, "--eps-w-deg")?.to_radians();
        }
        o.controller.gain_rr = positive(args.gain_rr, "--gain-rr")?;
        o.controller.gain_jt = positive(args.gain_jt, "--gain-jt")?;
        o.controller.det_threshold = positive(args.det_threshold, "--det-threshold")?;
        if let Some(s) = args.singularity {
            o.controller.singularity = match s {
                SingularityArg::Damped => SingularityPolicy::Damped,
                SingularityArg::Abort => SingularityPolicy::Abort,
            };
        }
        if args.max_iterations == 0 {
            bail!("--max-iterations must be at least 1");
        }
        o.max_iterations = args.max_iterations;
        if !(args.settle.is_finite() && args.settle >= 0.0) {
            bail!(
                "--settle must be a non-negative number of seconds, got {}",
                args.settle
            );
        }
        o.settle_secs = args.settle;
        if let Some(mm) = args.spacing_mm {
            o.interpolation.spacing_m = positive(mm, "--spacing-mm")? * 1e-3;
        }
        options.push(o);
    }
    Ok(Setup {
        robot,
        q_start,
        plan,
        safety,
        options,
    })
}

/// Writes run.jsonl lines.
struct JsonlSink {
    out: Option<BufWriter<fs::File>>,
    error: Option<std::io::Error>,
}

impl JsonlSink {
    fn write(&mut self, value: Value) {
        if let Some(out) = &mut self.out
            && let Err(e) = writeln!(out, "{value}")
        {
            self.error.get_or_insert(e);
        }
    }
}

fn q_json(q: &JointVector) -> Value {
    json!(q.as_slice())
}

impl EventSink for JsonlSink {
    fn event(&mut self, event: &Event<'_>) {
        let value = match event {
            Event::Command {
                t_secs,
                q,
                duration_secs,
            } => {
                json!({"t": t_secs, "event": "command", "q": q_json(q), "duration_s": duration_secs})
            }
            Event::State(s) => json!({"t": s.t_secs, "event": "state", "q": q_json(&s.q)}),
            Event::Waypoint { t_secs, report } => json!({
                "t": t_secs, "event": "waypoint", "name": report.name, "d_so3": report.d_so3,
                "d_r3_m": report.d_r3_m, "iterations": report.iterations,
            }),
            Event::Iteration {
                t_secs,
                waypoint,
                err,
            } => json!({
                "t": t_secs, "event": "iteration", "waypoint": waypoint, "v_m": err.v_m,
                "w_rad": err.w_rad,
            }),
            Event::Message { t_secs, text } => {
                json!({"t": t_secs, "event": "message", "text": text})
            }
            Event::Error { t_secs, message } => {
                json!({"t": t_secs, "event": "error", "message": message})
            }
        };
        self.write(value);
    }
}

fn open_sink(out: Option<&Path>, method: Method) -> Result<JsonlSink> {
    let out = match out {
        Some(dir) => {
            let dir = dir.join(method.name());
            fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
            let path = dir.join("run.jsonl");
            Some(BufWriter::new(fs::File::create(&path).with_context(
                || format!("cannot write {}", path.display()),
            )?))
        }
        None => None,
    };
    Ok(JsonlSink { out, error: None })
}

fn close_sink(sink: JsonlSink) -> Result<()> {
    if let Some(e) = sink.error {
        return Err(e).context("cannot write run.jsonl");
    }
    if let Some(mut out) = sink.out {
        out.flush().context("cannot write run.jsonl")?;
    }
    Ok(())
}

fn run_json(report: &RunReport, ink: &[Vec<[f64; 2]>]) -> Value {
    let (status, error) = match &report.status {
        RunStatus::Ok => ("ok", Value::Null),
        RunStatus::Failed(m) => ("failed", json!(m)),
    };
    json!({
        "method": report.method.name(),
        "status": status,
        "error": error,
        "waypoints": report.waypoints.iter().map(|w| json!({
            "name": w.name, "d_so3": w.d_so3, "d_r3_m": w.d_r3_m,
            "iterations": w.iterations, "time_s": w.time_secs, "reached": w.reached,
        })).collect::<Vec<_>>(),
        "max_stroke_deviation_m": report.max_stroke_deviation_m,
        "duration_s": report.duration_secs,
        "iterations": report.iterations,
        "safety_violations": report.safety_violations,
        "messages": report.messages,
        "min_abs_det_jb": report.min_abs_det_jb,
        "pen_down_length_m": report.pen_down_length_m,
        "pen_up_length_m": report.pen_up_length_m,
        "ink_strokes": ink.len(),
    })
}

/// The ink (and the planned strokes, for comparison) as SVG, board millimetres, y up.
fn drawing_svg(plan: &Plan, ink: &[Vec<[f64; 2]>]) -> String {
    let board = &plan.board;
    let planned: Vec<(bool, [f64; 2], [f64; 2])> = (1..plan.waypoints.len())
        .map(|i| {
            let a = board
                .to_board(&plan.waypoints[i - 1].base_from_tcp.origin())
                .coords;
            let b = board
                .to_board(&plan.waypoints[i].base_from_tcp.origin())
                .coords;
            (
                plan.leg_kind(i) == urdraw_control::plan::LegKind::Stroke,
                [a.x * 1e3, a.y * 1e3],
                [b.x * 1e3, b.y * 1e3],
            )
        })
        .collect();
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    for (_, a, b) in &planned {
        xs.extend([a[0], b[0]]);
        ys.extend([a[1], b[1]]);
    }
    for line in ink {
        for p in line {
            xs.push(p[0] * 1e3);
            ys.push(p[1] * 1e3);
        }
    }
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let margin = 10.0;
    let (x0, x1, y0, y1) = if xs.is_empty() {
        (0.0, 1.0, 0.0, 1.0)
    } else {
        (
            min(&xs) - margin,
            max(&xs) + margin,
            min(&ys) - margin,
            max(&ys) + margin,
        )
    };
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"{:.3} {:.3} {:.3} {:.3}\" width=\"{:.0}mm\" height=\"{:.0}mm\">\n",
        x0,
        -y1,
        x1 - x0,
        y1 - y0,
        x1 - x0,
        y1 - y0
    );
    svg.push_str("<title>urdraw: ink on the board (board mm, y up)</title>\n");
    svg.push_str("<g fill=\"none\" stroke-linecap=\"round\" transform=\"scale(1,-1)\">\n");
    for (stroke, a, b) in &planned {
        let style = if *stroke {
            "stroke=\"#9ab\" stroke-width=\"1.2\""
        } else {
            "stroke=\"#bbb\" stroke-width=\"0.4\" stroke-dasharray=\"2 2\""
        };
        svg.push_str(&format!(
            "<line class=\"planned\" x1=\"{:.3}\" y1=\"{:.3}\" x2=\"{:.3}\" y2=\"{:.3}\" {style}/>\n",
            a[0], a[1], b[0], b[1]
        ));
    }
    for line in ink {
        let points: Vec<String> = line
            .iter()
            .map(|p| format!("{:.3},{:.3}", p[0] * 1e3, p[1] * 1e3))
            .collect();
        svg.push_str(&format!(
            "<polyline class=\"ink\" points=\"{}\" stroke=\"#123\" stroke-width=\"0.5\"/>\n",
            points.join(" ")
        ));
    }
    svg.push_str("</g>\n</svg>\n");
    svg
}

fn print_tables(reports: &[(RunReport, usize)], plan: &Plan) {
    let mut header = format!("{:<16}", "waypoint");
    for (r, _) in reports {
        let m = r.method.name().to_uppercase();
        header.push_str(&format!(
            " {:>11} {:>11}",
            format!("{m} d_SO3"),
            format!("{m} d_R3 m")
        ));
    }
    println!("{header}");
    for (i, w) in plan.waypoints.iter().enumerate() {
        let mut row = format!("{:<16}", w.name);
        for (r, _) in reports {
            match r.waypoints.get(i) {
                Some(wr) if wr.reached => {
                    row.push_str(&format!(" {:>11.2e} {:>11.2e}", wr.d_so3, wr.d_r3_m))
                }
                Some(_) => row.push_str(&format!(" {:>11} {:>11}", "failed", "")),
                None => row.push_str(&format!(" {:>11} {:>11}", "-", "-")),
            }
        }
        println!("{row}");
    }
    println!();
    let mut header = format!("{:<16}", "waypoint");
    for (r, _) in reports {
        let m = r.method.name().to_uppercase();
        header.push_str(&format!(
            " {:>11} {:>11}",
            format!("{m} iter"),
            format!("{m} time s")
        ));
    }
    println!("{header}");
    for (i, w) in plan.waypoints.iter().enumerate() {
        let mut row = format!("{:<16}", w.name);
        for (r, _) in reports {
            match r.waypoints.get(i) {
                Some(wr) => row.push_str(&format!(" {:>11} {:>11.3}", wr.iterations, wr.time_secs)),
                None => row.push_str(&format!(" {:>11} {:>11}", "-", "-")),
            }
        }
        println!("{row}");
    }
    println!();
    for (r, ink) in reports {
        let status = match &r.status {
            RunStatus::Ok => "ok".to_string(),
            RunStatus::Failed(m) => format!("FAILED: {m}"),
        };
        println!(
            "{}: {status}; max stroke deviation {:.4} mm; drawing time {:.3} s; {} iterations; min |det J_b| {:.3e}; {} ink strokes; {} safety violations",
            r.method.name().to_uppercase(),
            r.max_stroke_deviation_m * 1e3,
            r.duration_secs,
            r.iterations,
            r.min_abs_det_jb,
            ink,
            r.safety_violations.len()
        );
        for m in &r.messages {
            println!("  note: {m}");
        }
    }
}

fn draw_t(args: DrawTArgs) -> Result<bool> {
    let setup = setup(&args)?;
    let Setup {
        robot,
        q_start,
        plan,
        safety,
        options,
    } = setup;
    let ctx = StepContext {
        model: &robot.model,
        tool0_from_tcp: &robot.tool0_from_tcp,
        safety: &safety,
    };
    let out = args.out.as_deref();
    if let Some(dir) = out {
        fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    // Preflight, once for the plan: if it fails nothing moves and every run.jsonl says why.
    if let Some(first) = options.first()
        && let Err(e) = driver::preflight(&ctx, &plan, first, &q_start)
    {
        for o in &options {
            let mut sink = open_sink(out, o.method)?;
            sink.event(&Event::Error {
                t_secs: 0.0,
                message: &e.to_string(),
            });
            close_sink(sink)?;
        }
        if let Some(dir) = out {
            let summary = json!({
                "task": "t", "robot": "sim", "model": robot.model.name(), "status": "failed",
                "error": e.to_string(), "runs": [],
            });
            fs::write(dir.join("summary.json"), format!("{summary:#}\n"))?;
        }
        bail!("{e}");
    }
    let mut reports = Vec::new();
    let mut runs_json = Vec::new();
    for o in &options {
        let config = SimConfig {
            speed_limit_rad_per_s: o.speed_limit_rad_per_s,
            tick_secs: o.tick_secs,
            realtime: args.realtime,
            board: Some(plan.board),
            ..SimConfig::default()
        };
        let mut sim = SimRobot::new(robot.model.clone(), robot.tool0_from_tcp, q_start, config)?;
        let mut sink = open_sink(out, o.method)?;
        let report = driver::run(&mut sim, &ctx, &plan, o, &mut sink);
        close_sink(sink)?;
        let ink = sim.ink().to_vec();
        if let Some(dir) = out {
            let path = dir.join(o.method.name()).join("drawing.svg");
            fs::write(&path, drawing_svg(&plan, &ink))
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        runs_json.push(run_json(&report, &ink));
        reports.push((report, ink.len()));
    }
    let summary = json!({
        "task": "t",
        "robot": "sim",
        "model": robot.model.name(),
        "tcp": robot.tcp_name,
        "preset": match args.preset { PresetArg::Urdraw => "urdraw", PresetArg::Matlab => "matlab" },
        "start_joints": q_json(&q_start),
        "waypoints": plan.waypoints.iter().map(|w| json!({
            "name": w.name,
            "xyz_m": w.base_from_tcp.translation().as_slice(),
            "on_board": w.on_board,
        })).collect::<Vec<_>>(),
        "runs": runs_json,
    });
    if let Some(dir) = out {
        fs::write(dir.join("summary.json"), format!("{summary:#}\n"))
            .with_context(|| format!("cannot write {}", dir.join("summary.json").display()))?;
    }
    if args.json {
        println!("{summary:#}");
    } else {
        print_tables(&reports, &plan);
    }
    let ok = reports.iter().all(|(r, _)| r.status == RunStatus::Ok);
    if !ok {
        for (r, _) in &reports {
            if let RunStatus::Failed(m) = &r.status {
                eprintln!("urdraw: error: {}: {m}", r.method.name());
            }
        }
    }
    Ok(ok)
}
