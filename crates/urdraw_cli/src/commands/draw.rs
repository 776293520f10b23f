//! `urdraw draw t | spline | image | svg | text`: plan, preflight, then drive the simulated
//! robot with IK, RR and/or JT, writing summary.json, run.jsonl and drawing.svg.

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

use super::kin::rows;
use super::sources::{self, ImageSource, SplineSource, SvgSource, TextSource};
use crate::args::{Robot, parse_exact, parse_numbers};
use urdraw_report::svg as svg_out;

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
    /// A cubic spline through or along taught points.
    Spline {
        #[command(flatten)]
        source: SplineSource,
        #[command(flatten)]
        run: RunArgs,
    },
    /// A picture's edges (PNG or JPEG).
    Image {
        #[command(flatten)]
        source: ImageSource,
        #[command(flatten)]
        run: RunArgs,
    },
    /// An SVG file's paths and shapes.
    Svg {
        #[command(flatten)]
        source: SvgSource,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Text in a single-stroke Hershey font.
    Text {
        #[command(flatten)]
        source: TextSource,
        #[command(flatten)]
        run: RunArgs,
    },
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

/// The arm and its limits (shared by `draw` and `paths`).
#[derive(Args, Debug, Clone)]
pub struct RobotArgs {
    /// Built-in robot model.
    #[arg(long, default_value = "ur5", conflicts_with = "model_file")]
    pub model: String,
    /// A robot model file (TOML).
    #[arg(long, value_name = "FILE")]
    pub model_file: Option<PathBuf>,
    /// Tool centre point: pen (default), tool0, or X,Y,Z[,RX,RY,RZ] in tool0.
    #[arg(long, default_value = "pen")]
    pub tcp: String,
    /// Angles of joint arguments and R,P,Y in degrees.
    #[arg(long)]
    pub deg: bool,
    /// Joint speed limit, rad/s (at most the model's hardware limit, π on a UR5).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 1.0,
        value_name = "RAD_PER_S"
    )]
    pub speed_limit: f64,
    /// Pen speed limit, m/s.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 0.25,
        value_name = "M_PER_S"
    )]
    pub tcp_speed_limit: f64,
}

/// How the run is controlled and what it writes.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Control method.
    #[arg(long, value_enum, default_value = "all")]
    pub method: MethodArg,
    /// Tolerances and motion style.
    #[arg(long, value_enum, default_value = "urdraw")]
    pub preset: PresetArg,
    /// Write summary.json and, per method, run.jsonl and drawing.svg here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Write a self-contained HTML report here (default DIR/report.html with --out DIR).
    #[arg(long, value_name = "FILE.html")]
    pub report: Option<PathBuf>,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Check the whole drawing (IK, safety, singularity margin, branch continuity), move nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Pace the simulator in wall time.
    #[arg(long)]
    pub realtime: bool,
    /// The robot: `sim` (the built-in simulator) or `ur://HOST` (a UR controller, URSim or
    /// `urdraw sim-server`).
    #[arg(long = "robot", default_value = "sim", value_parser = parse_robot_target)]
    pub robot_target: RobotTarget,
    /// Power the robot on and release its brakes through the dashboard (never done without it).
    #[arg(long)]
    pub power_on: bool,
    /// ur://: servoj's lookahead time, s (0.03–0.2, UR's default 0.1): less follows the
    /// streamed targets tighter, more smooths them.
    #[arg(long, default_value_t = 0.1, value_name = "SECS")]
    pub servo_lookahead: f64,
    /// ur://: servoj's gain (100–2000, UR's default 300): more follows tighter.
    #[arg(long, default_value_t = 300.0)]
    pub servo_gain: f64,
    /// Use the controller's calibrated D-H numbers when they differ from the model's.
    #[arg(long)]
    pub use_controller_dh: bool,
    /// Continue an interrupted run saved in RUN_DIR (same command otherwise) from its last
    /// completed stroke, lifting the pen first. One method at a time.
    #[arg(long, value_name = "RUN_DIR")]
    pub resume: Option<PathBuf>,
    /// Stop tolerance on position, mm (preset default: 0.1, matlab 5).
    #[arg(long, allow_negative_numbers = true, value_name = "MM")]
    pub eps_v_mm: Option<f64>,
    /// Stop tolerance on orientation, degrees (preset default: 0.1, matlab 3).
    #[arg(long, allow_negative_numbers = true, value_name = "DEG")]
    pub eps_w_deg: Option<f64>,
    /// RR gain K.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.5)]
    pub gain_rr: f64,
    /// JT gain K.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.4)]
    pub gain_jt: f64,
    /// Near singularities (preset default: damped; matlab: abort).
    #[arg(long, value_enum)]
    pub singularity: Option<SingularityArg>,
    /// |det J_b| below this is singular.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1e-6)]
    pub det_threshold: f64,
    /// Preflight: every target must keep |det J_b| at least this.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1e-4)]
    pub det_margin: f64,
    /// Controller steps allowed per waypoint.
    #[arg(long, default_value_t = 100_000)]
    pub max_iterations: usize,
    /// Pause after each waypoint, s.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 0.0,
        value_name = "SECS"
    )]
    pub settle: f64,
    /// Largest spacing of the straight-line targets the controllers follow, mm (default 5 for IK, 1 for RR and JT).
    #[arg(long, allow_negative_numbers = true, value_name = "MM")]
    pub target_spacing_mm: Option<f64>,
}

/// Which robot a run drives.
#[derive(Clone, Debug, PartialEq)]
pub enum RobotTarget {
    /// The built-in simulator.
    Sim,
    /// A UR controller at this address.
    Ur(std::net::IpAddr),
}

/// Parses `sim` or `ur://HOST`.
pub fn parse_robot_target(text: &str) -> Result<RobotTarget, String> {
    if text == "sim" {
        return Ok(RobotTarget::Sim);
    }
    let host = text
        .strip_prefix("ur://")
        .ok_or_else(|| format!("`{text}` is not `sim` or `ur://HOST`"))?
        .trim_end_matches('/');
    let ip: std::net::IpAddr = match host {
        "localhost" => std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST),
        _ => host
            .parse()
            .map_err(|_| format!("`{host}` is not an IP address (ur://192.168.1.10)"))?,
    };
    Ok(RobotTarget::Ur(ip))
}

/// Ink from recorded states: pen-tip points within 0.5 mm of the board, in board metres.
pub struct InkTracker {
    model: urdraw_kin::DhModel,
    tcp: Pose<urdraw_kin::Tool0, Tcp>,
    trace: urdraw_robot::InkTrace,
}

impl InkTracker {
    fn new(job: &Job<'_>, model: &urdraw_kin::DhModel) -> Self {
        Self {
            model: model.clone(),
            tcp: job.robot.tool0_from_tcp,
            trace: urdraw_robot::InkTrace::new(
                job.plan.board,
                urdraw_robot::DEFAULT_INK_DISTANCE_M,
            ),
        }
    }
    fn add(&mut self, q: &JointVector) {
        self.trace
            .add(&fk::base_from_tcp(&self.model, &self.tcp, q).origin());
    }
}

/// Connects to the controller and compares its D-H table with the model's. Returns the
/// backend and, with `--use-controller-dh` and a difference, the controller's model to use.
fn connect_ur(
    host: std::net::IpAddr,
    run: &RunArgs,
    job: &Job<'_>,
) -> Result<(
    urdraw_ur_client::backend::UrBackend,
    Option<urdraw_kin::DhModel>,
)> {
    let backend = urdraw_ur_client::backend::UrBackend::connect_with(
        host,
        run.power_on,
        servo_settings(run)?,
    )
    .map_err(|e| super::TaskFailure(format!("ur://{host}: {e}")))?;
    let m = &job.robot.model;
    let (worst_m, worst_rad, controller) =
        match urdraw_ur_client::backend::compare_dh(&backend.info, m)? {
            urdraw_ur_client::backend::DhComparison::Same => return Ok((backend, None)),
            urdraw_ur_client::backend::DhComparison::Differs {
                max_m,
                max_rad,
                controller,
            } => (max_m, max_rad, *controller),
        };
    if !run.use_controller_dh {
        return Err(super::TaskFailure(format!(
            "ur://{host}: the controller's D-H table differs from the {} model by {:.2} mm and {:.2e} rad: pass --use-controller-dh to use the controller's, or --model-file with yours",
            m.name(),
            worst_m * 1e3,
            worst_rad
        ))
        .into());
    }
    eprintln!(
        "urdraw: using the controller's D-H table ({:.2} mm, {:.2e} rad from the {} model)",
        worst_m * 1e3,
        worst_rad,
        m.name()
    );
    Ok((backend, Some(controller)))
}

/// How far a network robot lifts the pen off the board before it travels: on `--resume`,
/// and on the way to each method's start, m.
const LIFT_M: f64 = 0.02;

/// The plan that finishes an interrupted run: from where the robot stands, lift, then every
/// waypoint after the last completed stroke (a stroke is completed when the waypoint after its
/// last point was reached, or its last point was). Returns it with the joints it starts from.
fn resume_plan(
    dir: &Path,
    job: &Job<'_>,
    options: &[DriveOptions],
    ctx: &StepContext<'_>,
    ur: Option<&mut urdraw_ur_client::backend::UrBackend>,
) -> Result<(Plan, JointVector)> {
    use urdraw_robot::RobotBackend;
    let [o] = options else {
        // Name the run that was interrupted: a robot that fails is not driven on by the next
        // method, so it is the one whose log does not reach the last waypoint.
        let last = job.plan.waypoints.last().map(|w| w.name.as_str());
        let interrupted = options.iter().find(|o| {
            fs::read_to_string(dir.join(o.method.name()).join("run.jsonl")).is_ok_and(|text| {
                !text
                    .lines()
                    .filter_map(|l| serde_json::from_str::<Value>(l).ok())
                    .any(|e| e["event"] == "waypoint" && e["name"].as_str() == last)
            })
        });
        match interrupted {
            Some(o) => bail!(
                "--resume continues one method at a time: in {} the {} run did not finish, so pass --method {}",
                dir.display(),
                o.method.name(),
                o.method.name()
            ),
            None => bail!("--resume continues one method at a time: pass --method ik, rr or jt"),
        }
    };
    let path = dir.join(o.method.name()).join("run.jsonl");
    let text = fs::read_to_string(&path)
        .with_context(|| format!("--resume: cannot read {}", path.display()))?;
    let events: Vec<Value> = text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let reached: Vec<&str> = events
        .iter()
        .filter(|e| e["event"] == "waypoint")
        .filter_map(|e| e["name"].as_str())
        .collect();
    let names: Vec<&str> = job.plan.waypoints.iter().map(|w| w.name.as_str()).collect();
    // The last reached waypoint, by plan order.
    let last = reached
        .iter()
        .filter_map(|r| names.iter().position(|n| n == r))
        .max();
    let waypoints = &job.plan.waypoints;
    // The end of the last completed stroke at or before it.
    let resume_from = match last {
        None => 0,
        Some(i) => (0..=i)
            .rev()
            .find(|&k| waypoints[k].on_board && waypoints.get(k + 1).is_none_or(|n| !n.on_board))
            .map_or(0, |k| k + 1),
    };
    // Nothing left to draw: every stroke was completed (what remains is pen-up travel).
    if waypoints[resume_from.min(waypoints.len())..]
        .iter()
        .all(|w| !w.on_board)
    {
        bail!(
            "--resume: {} finished every stroke already; nothing to resume",
            path.display()
        );
    }
    let q_now = match ur {
        Some(backend) => backend
            .read_joints()
            .map_err(|e| anyhow!("--resume: {e}"))?,
        None => events
            .iter()
            .rev()
            .find(|e| e["event"] == "state")
            .and_then(|e| {
                let v: Vec<f64> = e["q"]
                    .as_array()?
                    .iter()
                    .filter_map(Value::as_f64)
                    .collect();
                (v.len() == 6).then(|| JointVector::from_column_slice(&v))
            })
            .ok_or_else(|| anyhow!("--resume: {} has no recorded state", path.display()))?,
    };
    let here = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, &q_now);
    let lifted = Pose::from_parts(
        here.translation() + job.plan.board.normal() * LIFT_M,
        *here.rotation(),
    );
    let mut resumed = vec![
        urdraw_control::plan::Waypoint {
            name: "resume".into(),
            base_from_tcp: here,
            on_board: false,
        },
        urdraw_control::plan::Waypoint {
            name: "resume lift".into(),
            base_from_tcp: lifted,
            on_board: false,
        },
    ];
    resumed.extend(waypoints[resume_from..].iter().cloned());
    eprintln!(
        "urdraw: resuming after {} from waypoint {}",
        last.map_or("nothing", |i| names[i]),
        names[resume_from]
    );
    Ok((
        Plan {
            waypoints: resumed,
            board: job.plan.board,
        },
        q_now,
    ))
}

/// Brings a network robot to the start configuration without touching the board: lift 20 mm
/// along the board normal, travel above the start, lower onto it — each a checked joint move.
fn move_to_start(
    backend: &mut urdraw_ur_client::backend::UrBackend,
    ctx: &StepContext<'_>,
    options: &DriveOptions,
    q_start: &JointVector,
    board: &urdraw_robot::Board,
) -> Result<()> {
    use urdraw_robot::RobotBackend;
    let q = backend
        .read_joints()
        .map_err(|e| super::TaskFailure(e.to_string()))?;
    if (q - q_start).amax() < 1e-6 {
        return Ok(());
    }
    let lift = board.normal() * LIFT_M;
    let above = |q: &JointVector| -> Result<JointVector> {
        let pose = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q);
        let up = Pose::from_parts(pose.translation() + lift, *pose.rotation());
        let solutions = ik::ik_tcp(ctx.model, ctx.tool0_from_tcp, &up, q);
        ik::select_nearest(&solutions, q, ctx.model.limits(), |c| {
            ctx.safety.is_safe(ctx.model, ctx.tool0_from_tcp, c)
        })
        .map(|(q, _)| q)
        .ok_or_else(|| {
            super::TaskFailure("no safe configuration 20 mm above the pen".into()).into()
        })
    };
    let path = [above(&q)?, above(q_start)?, *q_start];
    let mut from = q;
    for to in path {
        let duration = driver::move_duration_secs(ctx, options, &from, &to);
        ctx.safety
            .check_move(ctx.model, ctx.tool0_from_tcp, &from, &to, duration)
            .map_err(|(_, v)| {
                let text: Vec<String> = v.iter().map(|v| v.to_string()).collect();
                super::TaskFailure(format!(
                    "the move to the start configuration is unsafe: {}",
                    text.join("; ")
                ))
            })?;
        backend
            .move_joints(&to, duration)
            .map_err(|e| super::TaskFailure(format!("moving to the start configuration: {e}")))?;
        from = to;
    }
    // Let the last states of the approach arrive before they are dropped from the run's log.
    std::thread::sleep(std::time::Duration::from_millis(20));
    let _ = backend.drain_states();
    Ok(())
}

/// `urdraw draw t`.
#[derive(Args, Debug)]
pub struct DrawTArgs {
    #[command(flatten)]
    pub run: RunArgs,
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
    /// Pen lift between strokes, mm.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 20.0,
        value_name = "MM"
    )]
    pub lift_mm: f64,
    /// Taught points from `urdraw teach` (its `start` and `end`).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["start_joints", "end_joints", "start_pose", "end_pose"])]
    pub taught: Option<PathBuf>,
}

/// `urdraw draw ...`; returns whether every run succeeded.
pub fn draw(args: DrawArgs) -> Result<bool> {
    match args.task {
        DrawTask::T(t) => draw_t(t),
        DrawTask::Spline { source, run } => draw_source(sources::Source::Spline(source), run),
        DrawTask::Image { source, run } => draw_source(sources::Source::Image(source), run),
        DrawTask::Svg { source, run } => draw_source(sources::Source::Svg(source), run),
        DrawTask::Text { source, run } => draw_source(sources::Source::Text(source), run),
    }
}

/// A positive finite number, or an error naming the option.
pub fn positive(value: f64, what: &str) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        bail!("{what} must be a positive number, got {value}")
    }
}

pub use crate::args::to_rad;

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

/// Six joints from a comma list, in radians, within the model's limits.
pub fn joints_arg(text: &str, what: &str, to_rad: f64, robot: &Robot) -> Result<JointVector> {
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
pub fn joints_for_pose(
    robot: &Robot,
    safety: &Safety,
    pose: &Pose<Base, Tcp>,
    near: &JointVector,
    name: &str,
) -> Result<JointVector> {
    let solutions = ik::ik_tcp(&robot.model, &robot.tool0_from_tcp, pose, near);
    if solutions.is_empty() {
        return Err(super::TaskFailure(format!(
            "waypoint {name}: unreachable taught pose at ({:.4}, {:.4}, {:.4}) m in base",
            pose.translation().x,
            pose.translation().y,
            pose.translation().z
        ))
        .into());
    }
    let limits = robot.model.limits();
    ik::select_nearest(&solutions, near, limits, |q| {
        safety.is_safe(&robot.model, &robot.tool0_from_tcp, q)
    })
    .or_else(|| ik::select_nearest(&solutions, near, limits, |_| true))
    .map(|(q, _)| q)
    .ok_or_else(|| {
        super::TaskFailure(format!(
            "waypoint {name}: no IK solution within the joint limits"
        ))
        .into()
    })
}

/// The robot, its TCP, and the safety cell with the working speed limit.
pub fn robot_setup(args: &RobotArgs) -> Result<(Robot, Safety)> {
    let opts = crate::args::KinOptions {
        deg: args.deg,
        frame: crate::args::FrameArg::Base,
        json: false,
        batch: false,
        model: args.model.clone(),
        model_file: args.model_file.clone(),
        tcp: Some(args.tcp.clone()),
    };
    let robot = opts.robot()?;
    let speed = positive(args.speed_limit, "--speed-limit")?;
    positive(args.tcp_speed_limit, "--tcp-speed-limit")?;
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
    Ok((robot, Safety::new(safety_config)))
}

/// servoj's parameters for a ur:// robot, within UR's ranges.
fn servo_settings(run: &RunArgs) -> Result<urdraw_ur_client::backend::ServoSettings> {
    use urdraw_ur::script::{SERVOJ_GAIN_RANGE, SERVOJ_LOOKAHEAD_RANGE_SECS};
    if !SERVOJ_LOOKAHEAD_RANGE_SECS.contains(&run.servo_lookahead) {
        bail!(
            "--servo-lookahead must be within 0.03–0.2 s, got {}",
            run.servo_lookahead
        );
    }
    if !SERVOJ_GAIN_RANGE.contains(&run.servo_gain) {
        bail!(
            "--servo-gain must be within 100–2000, got {}",
            run.servo_gain
        );
    }
    Ok(urdraw_ur_client::backend::ServoSettings {
        lookahead_time_secs: run.servo_lookahead,
        gain: run.servo_gain,
    })
}

/// The drive options of each method asked for.
pub fn drive_options(run: &RunArgs) -> Result<Vec<DriveOptions>> {
    let methods: Vec<Method> = match run.method {
        MethodArg::Ik => vec![Method::Ik],
        MethodArg::Rr => vec![Method::Rr],
        MethodArg::Jt => vec![Method::Jt],
        MethodArg::All => vec![Method::Ik, Method::Rr, Method::Jt],
    };
    if run.max_iterations == 0 {
        bail!("--max-iterations must be at least 1");
    }
    servo_settings(run)?;
    if !(run.settle.is_finite() && run.settle >= 0.0) {
        bail!(
            "--settle must be a non-negative number of seconds, got {}",
            run.settle
        );
    }
    let mut options = Vec::new();
    for method in methods {
        let mut o = match run.preset {
            PresetArg::Urdraw => DriveOptions::new(method),
            PresetArg::Matlab => DriveOptions::matlab(method),
        };
        o.speed_limit_rad_per_s = [run.robot.speed_limit; 6];
        o.tcp_speed_limit_m_per_s = run.robot.tcp_speed_limit;
        if let Some(mm) = run.eps_v_mm {
            o.controller.eps_v_m = positive(mm, "--eps-v-mm")? * 1e-3;
        }
        if let Some(deg) = run.eps_w_deg {
            o.controller.eps_w_rad = positive(deg, "--eps-w-deg")?.to_radians();
        }
        o.controller.gain_rr = positive(run.gain_rr, "--gain-rr")?;
        o.controller.gain_jt = positive(run.gain_jt, "--gain-jt")?;
        o.controller.det_threshold = positive(run.det_threshold, "--det-threshold")?;
        o.det_margin = positive(run.det_margin, "--det-margin")?;
        if let Some(s) = run.singularity {
            o.controller.singularity = match s {
                SingularityArg::Damped => SingularityPolicy::Damped,
                SingularityArg::Abort => SingularityPolicy::Abort,
            };
        }
        o.max_iterations = run.max_iterations;
        o.settle_secs = run.settle;
        if let Some(mm) = run.target_spacing_mm {
            let spacing = positive(mm, "--target-spacing-mm")? * 1e-3;
            if let urdraw_control::plan::Interpolation::Straight { spacing_m } =
                &mut o.interpolation
            {
                *spacing_m = spacing;
            }
        }
        options.push(o);
    }
    Ok(options)
}

fn draw_t(args: DrawTArgs) -> Result<bool> {
    let (robot, safety) = robot_setup(&args.run.robot)?;
    let to_rad = to_rad(args.run.robot.deg);
    let default_start = task_t::default_start_joints();
    let mut args = args;
    if let Some(path) = &args.taught {
        let fmt = |q: JointVector| {
            q.iter()
                .map(|v| (v / to_rad).to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        args.start_joints = Some(fmt(super::teach::read_taught(path, "start")?));
        args.end_joints = Some(fmt(super::teach::read_taught(path, "end")?));
    }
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
        (None, None) => fk::base_from_tcp(
            &robot.model,
            &robot.tool0_from_tcp,
            &task_t::default_end_joints(),
        ),
    };
    let lift_m = positive(args.lift_mm, "--lift-mm")? * 1e-3;
    let plan = task_t::plan_t(&g_start, &g_end, lift_m)?;
    // The board is the horizontal plane through the start (SPEC §6): an end taught above or
    // below it tilts the bar off the board.
    let off_mm = (g_end.translation().z - g_start.translation().z).abs() * 1e3;
    let mut warnings = Vec::new();
    if off_mm > 1.0 {
        warnings.push(format!(
            "the end pose is {off_mm:.1} mm {} the start's, whose horizontal plane is the board: the bar will leave the board by that much",
            if g_end.translation().z > g_start.translation().z {
                "above"
            } else {
                "below"
            }
        ));
    }
    let options = drive_options(&args.run)?;
    execute(
        &Job {
            task: "t",
            robot: &robot,
            safety: &safety,
            plan: &plan,
            q_start,
            planned: None,
            extra: json!({}),
            warnings,
        },
        &args.run,
        &options,
    )
}

fn draw_source(source: sources::Source, run: RunArgs) -> Result<bool> {
    let (robot, safety) = robot_setup(&run.robot)?;
    let built = sources::build(&source, &robot, &safety, to_rad(run.robot.deg))?;
    let options = drive_options(&run)?;
    execute(
        &Job {
            task: source.task_name(),
            robot: &robot,
            safety: &safety,
            plan: &built.plan,
            q_start: built.q_start,
            planned: Some(&built.strokes_on_board),
            extra: built.stats_json.clone(),
            warnings: built.warnings.clone(),
        },
        &run,
        &options,
    )
}

/// Everything a run needs.
pub struct Job<'a> {
    /// `t`, `spline`, `image`, `svg`, `text`.
    pub task: &'static str,
    /// The arm.
    pub robot: &'a Robot,
    /// The safety cell.
    pub safety: &'a Safety,
    /// The plan.
    pub plan: &'a Plan,
    /// Where the robot starts.
    pub q_start: JointVector,
    /// The planned strokes in board coordinates (m), for drawings; `None` for the T.
    pub planned: Option<&'a [Vec<[f64; 2]>]>,
    /// More summary fields (drawing statistics).
    pub extra: Value,
    /// Warnings about the input, printed once the preflight passes (a run that cannot start
    /// gets its one-line error alone).
    pub warnings: Vec<String>,
}

/// The model, TCP, board and safety cell of a run, as summary.json's `setup`.
fn setup_json(job: &Job<'_>) -> Value {
    let m = &job.robot.model;
    let l = m.limits();
    let c = job.safety.config();
    json!({
        "model": {
            "name": m.name(),
            "a_m": m.a_m(), "d_m": m.d_m(), "alpha_rad": m.alpha_rad(), "theta_offset_rad": m.theta_offset_rad(),
            "position_min_rad": l.position_min_rad, "position_max_rad": l.position_max_rad,
            "speed_max_rad_per_s": l.speed_max_rad_per_s,
        },
        "tool0_from_tcp": rows(&job.robot.tool0_from_tcp.to_matrix()),
        "pen_rotation": job.plan.waypoints.last().map(|w| rows(w.base_from_tcp.rotation_matrix())),
        "base_from_board": rows(&job.plan.board.base_from_board.to_matrix()),
        "safety": {
            "box_min_in_table_m": c.box_min_in_table_m.as_slice(),
            "box_max_in_table_m": c.box_max_in_table_m.as_slice(),
            "joint_radii_m": c.joint_radii_m,
            "speed_limit_rad_per_s": c.speed_limit_rad_per_s,
        },
    })
}

/// Writes run.jsonl lines, keeps them for the report when one is wanted, and moves the
/// progress bar.
struct JsonlSink {
    out: Option<BufWriter<fs::File>>,
    error: Option<std::io::Error>,
    kept: Option<Vec<Value>>,
    progress: Option<indicatif::ProgressBar>,
    /// Ink from the recorded states (a network robot has no simulator to ask).
    ink: Option<InkTracker>,
}

impl JsonlSink {
    fn write(&mut self, value: Value) {
        if let Some(out) = &mut self.out
            && let Err(e) = writeln!(out, "{value}")
        {
            self.error.get_or_insert(e);
        }
        if let Some(kept) = &mut self.kept {
            kept.push(value);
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
        if let (Some(ink), Event::State(state)) = (&mut self.ink, event) {
            ink.add(&state.q);
        }
        if let (Some(bar), Event::Waypoint { report, .. }) = (&self.progress, event) {
            bar.inc(1);
            bar.set_message(report.name.clone());
        }
        self.write(value);
    }
}

fn open_sink(out: Option<&Path>, method: Method, keep: bool) -> Result<JsonlSink> {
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
    Ok(JsonlSink {
        out,
        error: None,
        kept: keep.then(Vec::new),
        progress: None,
        ink: None,
    })
}

/// Flushes the sink; returns the events it kept.
fn close_sink(sink: JsonlSink) -> Result<Vec<Value>> {
    if let Some(bar) = &sink.progress {
        bar.finish_and_clear();
    }
    if let Some(e) = sink.error {
        return Err(e).context("cannot write run.jsonl");
    }
    if let Some(mut out) = sink.out {
        out.flush().context("cannot write run.jsonl")?;
    }
    Ok(sink.kept.unwrap_or_default())
}

/// A progress bar on stderr, only on a terminal and without --quiet.
fn progress_bar(run: &RunArgs, method: Method, waypoints: usize) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if run.quiet || run.json || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(waypoints as u64);
    let style = indicatif::ProgressStyle::with_template(
        "{prefix:>3} [{bar:40}] {pos}/{len} waypoints, {elapsed} elapsed, {eta} left: {msg}",
    )
    .map(|s| s.progress_chars("=> "))
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_prefix(method.name().to_uppercase());
    Some(bar)
}

fn run_json(report: &RunReport, ink: &[Vec<[f64; 2]>]) -> Value {
    let (status, error) = match &report.status {
        RunStatus::Ok => ("ok", Value::Null),
        RunStatus::Failed(m) => ("failed", json!(m.to_string())),
    };
    let max = |f: fn(&driver::WaypointReport) -> f64| {
        report
            .waypoints
            .iter()
            .filter(|w| w.reached)
            .map(f)
            .fold(0.0, f64::max)
    };
    json!({
        "method": report.method.name(),
        "status": status,
        "error": error,
        "waypoints": report.waypoints.iter().map(|w| json!({
            "name": w.name, "d_so3": w.d_so3, "d_r3_m": w.d_r3_m,
            "iterations": w.iterations, "time_s": w.time_secs, "reached": w.reached,
        })).collect::<Vec<_>>(),
        "max_d_so3": max(|w| w.d_so3),
        "max_d_r3_m": max(|w| w.d_r3_m),
        "max_stroke_deviation_m": report.max_stroke_deviation_m,
        "duration_s": report.duration_secs,
        "iterations": report.iterations,
        "safety_violations": report.safety_violations.iter().map(|v| v.to_string()).collect::<Vec<_>>(),
        "messages": report.messages,
        "min_abs_det_jb": report.min_abs_det_jb,
        "pen_down_length_m": report.pen_down_length_m,
        "pen_up_length_m": report.pen_up_length_m,
        "ink_strokes": ink.len(),
    })
}

/// The planned legs as board polylines (mm): strokes solid, travel dashed.
fn drawing_svg(plan: &Plan, ink: &[Vec<[f64; 2]>]) -> String {
    let points: Vec<([f64; 2], bool)> = plan
        .waypoints
        .iter()
        .map(|w| {
            let b = plan.board.to_board(&w.base_from_tcp.origin()).coords;
            ([b.x * 1e3, b.y * 1e3], w.on_board)
        })
        .collect();
    let (strokes, travel) = svg_out::planned_layers(&points);
    let ink_mm: Vec<Vec<[f64; 2]>> = ink
        .iter()
        .map(|s| s.iter().map(|p| [p[0] * 1e3, p[1] * 1e3]).collect())
        .collect();
    svg_out::document(
        "urdraw: ink on the board (board mm, y up)",
        &[
            svg_out::Layer::planned(&strokes),
            svg_out::Layer::travel(&travel),
            svg_out::Layer::ink(&ink_mm),
        ],
    )
}

fn print_t_tables(reports: &[(RunReport, usize)], plan: &Plan) {
    print_waypoint_table(reports, plan, ["d_SO3", "d_R3 m"], |wr| match wr {
        Some(wr) if wr.reached => format!(" {:>11.2e} {:>11.2e}", wr.d_so3, wr.d_r3_m),
        Some(_) => format!(" {:>11} {:>11}", "failed", ""),
        None => format!(" {:>11} {:>11}", "-", "-"),
    });
    print_waypoint_table(reports, plan, ["iter", "time s"], |wr| match wr {
        Some(wr) => format!(" {:>11} {:>11.3}", wr.iterations, wr.time_secs),
        None => format!(" {:>11} {:>11}", "-", "-"),
    });
}

/// One row per waypoint, two columns per method (`columns`, each prefixed with the method).
fn print_waypoint_table(
    reports: &[(RunReport, usize)],
    plan: &Plan,
    columns: [&str; 2],
    cells: impl Fn(Option<&driver::WaypointReport>) -> String,
) {
    let mut header = format!("{:<16}", "waypoint");
    for (r, _) in reports {
        let m = r.method.name().to_uppercase();
        header.push_str(&format!(
            " {:>11} {:>11}",
            format!("{m} {}", columns[0]),
            format!("{m} {}", columns[1])
        ));
    }
    println!("{header}");
    for (i, w) in plan.waypoints.iter().enumerate() {
        let mut row = format!("{:<16}", w.name);
        for (r, _) in reports {
            row.push_str(&cells(r.waypoints.get(i)));
        }
        println!("{row}");
    }
    println!();
}

fn print_drawing_table(reports: &[(RunReport, usize)], plan: &Plan) {
    println!(
        "{:<6} {:>10} {:>11} {:>11} {:>11} {:>10} {:>10}",
        "method", "reached", "max d_SO3", "max d_R3 m", "dev mm", "iter", "time s"
    );
    for (r, _) in reports {
        let reached = r.waypoints.iter().filter(|w| w.reached).count();
        let max_so3 = r.waypoints.iter().map(|w| w.d_so3).fold(0.0, f64::max);
        let max_r3 = r.waypoints.iter().map(|w| w.d_r3_m).fold(0.0, f64::max);
        println!(
            "{:<6} {:>10} {:>11.2e} {:>11.2e} {:>11.4} {:>10} {:>10.3}",
            r.method.name().to_uppercase(),
            format!("{reached}/{}", plan.waypoints.len()),
            max_so3,
            max_r3,
            r.max_stroke_deviation_m * 1e3,
            r.iterations,
            r.duration_secs
        );
    }
    println!();
}

/// "1 ink stroke", "2 ink strokes".
fn counted(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

fn print_totals(reports: &[(RunReport, usize)]) {
    for (r, ink) in reports {
        let status = match &r.status {
            RunStatus::Ok => "ok".to_string(),
            RunStatus::Failed(m) => format!("FAILED: {m}"),
        };
        println!(
            "{}: {status}; max stroke deviation {:.4} mm; drawing time {:.3} s; {}; min |det J_b| {:.3e}; {}; {}",
            r.method.name().to_uppercase(),
            r.max_stroke_deviation_m * 1e3,
            r.duration_secs,
            counted(r.iterations, "iteration"),
            r.min_abs_det_jb,
            counted(*ink, "ink stroke"),
            counted(r.safety_violations.len(), "safety violation")
        );
        for m in &r.messages {
            println!("  note: {m}");
        }
    }
}

/// Preflight, then every method on a fresh simulator; writes the outputs; `Ok(false)` when a
/// run failed.
pub fn execute(job: &Job<'_>, run: &RunArgs, options: &[DriveOptions]) -> Result<bool> {
    let (mut ur, controller_model) = match &run.robot_target {
        RobotTarget::Sim => (None, None),
        RobotTarget::Ur(host) => {
            let (backend, model) = connect_ur(*host, run, job)?;
            (Some(backend), model)
        }
    };
    let model = controller_model.as_ref().unwrap_or(&job.robot.model);
    let ctx = StepContext {
        model,
        tool0_from_tcp: &job.robot.tool0_from_tcp,
        safety: job.safety,
    };
    let resumed = match &run.resume {
        None => None,
        Some(dir) => Some(resume_plan(dir, job, options, &ctx, ur.as_mut())?),
    };
    let (plan, q_start) = match &resumed {
        Some((p, q)) => (p, *q),
        None => (job.plan, job.q_start),
    };
    let out = run.out.as_deref();
    if let Some(dir) = out {
        fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let base_summary = |runs: Value, preflight: Value| {
        let mut s = json!({
            "task": job.task,
            "robot": match &run.robot_target { RobotTarget::Sim => "sim".to_string(), RobotTarget::Ur(h) => format!("ur://{h}") },
            "model": job.robot.model.name(),
            "tcp": job.robot.tcp_name,
            "preset": match run.preset { PresetArg::Urdraw => "urdraw", PresetArg::Matlab => "matlab" },
            "start_joints": q_json(&q_start),
            "preflight": preflight,
            "runs": runs,
        });
        if let (Some(map), Some(extra)) = (s.as_object_mut(), job.extra.as_object()) {
            for (k, v) in extra {
                map.insert(k.clone(), v.clone());
            }
        }
        let plan_json = json!(
            plan.waypoints
                .iter()
                .map(|w| json!({
                    "name": w.name,
                    "xyz_m": w.base_from_tcp.translation().as_slice(),
                    "on_board": w.on_board,
                }))
                .collect::<Vec<_>>()
        );
        if let Some(map) = s.as_object_mut() {
            if job.task == "t" {
                map.insert("waypoints".into(), plan_json.clone());
            }
            // Everything `urdraw report` needs to rebuild the run without the command line.
            map.insert("plan".into(), plan_json);
            map.insert("setup".into(), setup_json(job));
        }
        s
    };
    // Preflight, once for the plan: if it fails nothing moves and every run.jsonl says why.
    let first = options.first().ok_or_else(|| anyhow!("no method to run"))?;
    let preflight = match driver::preflight(&ctx, plan, first, &q_start) {
        Ok(report) => report,
        Err(e) => {
            for o in options {
                let mut sink = open_sink(out, o.method, false)?;
                sink.event(&Event::Error {
                    t_secs: 0.0,
                    message: &e.to_string(),
                });
                close_sink(sink)?;
            }
            if let Some(dir) = out {
                let summary = base_summary(
                    json!([]),
                    json!({"ok": false, "error": e.to_string(), "waypoint": e.waypoint}),
                );
                fs::write(dir.join("summary.json"), format!("{summary:#}\n"))?;
            }
            return Err(super::TaskFailure(e.to_string()).into());
        }
    };
    for w in &job.warnings {
        eprintln!("urdraw: warning: {w}");
    }
    let preflight_json = json!({
        "ok": true,
        "targets": preflight.targets,
        "estimated_duration_s": preflight.duration_secs,
        "min_abs_det_jb": preflight.min_abs_det_jb,
    });
    if run.dry_run {
        if let Some(path) = &run.report {
            eprintln!(
                "urdraw: note: --dry-run moves nothing, so there is no run to report: {} not written",
                path.display()
            );
        }
        let summary = base_summary(json!([]), preflight_json);
        if let Some(dir) = out {
            fs::write(dir.join("summary.json"), format!("{summary:#}\n"))?;
        }
        if run.json {
            println!("{summary:#}");
        } else {
            println!(
                "preflight ok: {} waypoints, {} targets checked (IK, safety along every move, |det J_b| >= {:.1e}, no branch change with the pen down); min |det J_b| {:.3e}; estimated drawing time {:.1} s",
                plan.waypoints.len(),
                preflight.targets,
                first.det_margin,
                preflight.min_abs_det_jb,
                preflight.duration_secs
            );
        }
        return Ok(true);
    }
    let report_path = run
        .report
        .clone()
        .or_else(|| out.map(|d| d.join("report.html")));
    let mut kept_events = Vec::new();
    let mut reports = Vec::new();
    let mut runs_json = Vec::new();
    for o in options {
        let mut sink = open_sink(out, o.method, report_path.is_some())?;
        sink.progress = progress_bar(run, o.method, plan.waypoints.len());
        let (report, ink) = match &mut ur {
            None => {
                let config = SimConfig {
                    speed_limit_rad_per_s: o.speed_limit_rad_per_s,
                    tick_secs: o.tick_secs,
                    realtime: run.realtime,
                    board: Some(plan.board),
                    ..SimConfig::default()
                };
                let mut sim = SimRobot::new(
                    job.robot.model.clone(),
                    job.robot.tool0_from_tcp,
                    q_start,
                    config,
                )?;
                let report = driver::run(&mut sim, &ctx, plan, o, &mut sink);
                (report, sim.ink().to_vec())
            }
            Some(backend) => {
                // Each method from the start configuration: a checked joint move there first.
                move_to_start(backend, &ctx, o, &q_start, &plan.board)?;
                sink.ink = Some(InkTracker::new(job, model));
                let report = driver::run(backend, &ctx, plan, o, &mut sink);
                let ink = sink
                    .ink
                    .take()
                    .map(|t| t.trace.into_lines())
                    .unwrap_or_default();
                (report, ink)
            }
        };
        kept_events.push((o.method.name().to_string(), close_sink(sink)?));
        if let Some(dir) = out {
            let path = dir.join(o.method.name()).join("drawing.svg");
            fs::write(&path, drawing_svg(plan, &ink))
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        runs_json.push(run_json(&report, &ink));
        let failed = report.status != RunStatus::Ok;
        reports.push((report, ink.len()));
        if failed && ur.is_some() {
            break; // a real robot that failed is not driven on by the next method
        }
    }
    let summary = base_summary(json!(runs_json), preflight_json);
    if let Some(dir) = out {
        fs::write(dir.join("summary.json"), format!("{summary:#}\n"))
            .with_context(|| format!("cannot write {}", dir.join("summary.json").display()))?;
    }
    if let Some(path) = &report_path {
        let html = urdraw_report::render(&urdraw_report::RunFiles {
            summary: summary.clone(),
            events: kept_events,
        })?;
        fs::write(path, html).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if run.json {
        println!("{summary:#}");
    } else {
        if job.planned.is_some() {
            print_drawing_table(&reports, plan);
        } else {
            print_t_tables(&reports, plan);
        }
        print_totals(&reports);
    }
    let ok = reports.iter().all(|(r, _)| r.status == RunStatus::Ok);
    for (r, _) in &reports {
        if let RunStatus::Failed(m) = &r.status {
            let m = m.to_string();
            let method = r.method.name();
            if m.starts_with(method) {
                eprintln!("urdraw: error: {m}");
            } else {
                eprintln!("urdraw: error: {method}: {m}");
            }
        }
    }
    Ok(ok)
}
