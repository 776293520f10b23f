//! The command line as clap sees it: every subcommand's arguments, declared once. Nothing
//! here is validated beyond clap's own parsing; `config` turns these into checked values.

use std::net::IpAddr;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// urdraw: make a Universal Robots arm draw.
#[derive(Parser, Debug)]
#[command(name = "urdraw", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
// Parsed once at start-up and moved into its command: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
pub enum Command {
    /// Forward kinematics: the TCP pose of six joint angles.
    Fk(FkArgs),
    /// Inverse kinematics: every joint solution of a TCP pose.
    Ik(IkArgs),
    /// The body (default) or spatial Jacobian of six joint angles.
    Jacobian(JacobianArgs),
    /// Draw the letter T, splines, pictures, SVG files or text, on the built-in simulator or a
    /// UR controller (`--robot ur://HOST`).
    Draw(DrawArgs),
    /// Plan a drawing without a robot: strokes, statistics, SVG and JSON.
    Paths(PathsArgs),
    /// Rebuild the HTML report of a saved run (summary.json + run.jsonl).
    Report(ReportArgs),
    /// A virtual UR controller over the simulator (dashboard, primary, secondary, realtime, RTDE).
    SimServer(SimServerArgs),
    /// Record named points: free-drive, move the arm, press Enter (or type joints in the simulator).
    Teach(TeachArgs),
    /// Touch off a board with the pen: fit its plane (and height map), write a board file.
    Calibrate(CalibrateArgs),
}

/// `urdraw calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// What to calibrate.
    #[command(subcommand)]
    pub what: CalibrateWhat,
}

/// What `urdraw calibrate` calibrates.
#[derive(Subcommand, Debug)]
pub enum CalibrateWhat {
    /// Probe a grid of points on the board along its normal until contact, fit a plane by
    /// least squares (and from 9 points a height map), print it; --json and --out write it.
    Board(CalibrateBoardArgs),
}

/// `urdraw calibrate board`.
#[derive(Args, Debug)]
pub struct CalibrateBoardArgs {
    #[command(flatten)]
    pub robot: RobotArgs,
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// The nominal board's taught points in base, m: `ORIGIN;X_POINT[;Y_POINT]` (`X,Y,Z` each;
    /// default: the T's start and end pen positions), where the pen is while it draws.
    #[arg(
        long,
        value_name = "P;P[;P]",
        allow_hyphen_values = true,
        conflicts_with = "board_joints"
    )]
    pub board: Option<String>,
    /// The nominal board's points as taught joints: Q1,...,Q6;Q1,...,Q6[;...].
    #[arg(long, value_name = "Q;Q[;Q]", allow_hyphen_values = true)]
    pub board_joints: Option<String>,
    /// Probe points, a grid over --size-mm from the board origin (3–400).
    #[arg(long, default_value_t = 9, value_name = "N")]
    pub points: usize,
    /// The probed rectangle on the board, mm (from its origin along x and y).
    #[arg(long, default_value = "100,100", value_name = "W,H")]
    pub size_mm: String,
    /// The probe's speed along the board normal, mm/s (0.5–50).
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "MM_PER_S",
        allow_negative_numbers = true
    )]
    pub probe_speed_mm_s: f64,
    /// How far each probe goes before it gives up, mm; it starts half this above the surface
    /// the nominal board implies (1–200).
    #[arg(
        long,
        default_value_t = 20.0,
        value_name = "MM",
        allow_negative_numbers = true
    )]
    pub probe_depth_mm: f64,
    /// Write the calibration as JSON here (`-`: standard output).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Write the board file here (`--board FILE.toml` of every draw and paths command).
    #[arg(long, value_name = "FILE.toml")]
    pub out: Option<PathBuf>,
    /// The robot: `sim` (the built-in simulator, its surface set by --surface) or `ur://HOST`
    /// (a UR controller, URSim or `urdraw sim-server`: its own contact detection,
    /// `tool_contact`, touches the surface; --surface and the pen options are the
    /// controller's world, not urdraw's, there).
    #[arg(long = "robot", default_value = "sim", value_parser = parse_robot_target)]
    pub robot_target: RobotTarget,
    /// ur://: power the robot on and release its brakes through the dashboard (never done
    /// without it).
    #[arg(long)]
    pub power_on: bool,
}

/// The frame a pose is expressed in (SPEC §1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FrameArg {
    /// The controller's base frame (the pendant's).
    Base,
    /// ROS's base_link: base turned by π about z.
    #[value(name = "base_link")]
    BaseLink,
    /// The table frame: base_link turned by π/4 about z.
    Table,
}

impl FrameArg {
    /// The name as the CLI spells it.
    pub fn name(self) -> &'static str {
        match self {
            FrameArg::Base => "base",
            FrameArg::BaseLink => "base_link",
            FrameArg::Table => "table",
        }
    }
}

/// Options shared by the kinematics commands.
#[derive(Args, Debug, Clone)]
pub struct KinOptions {
    /// Angles (joints, rpy, TCP rotation) in degrees instead of radians.
    #[arg(long)]
    pub deg: bool,
    /// Frame of the poses printed or read.
    #[arg(long, value_enum, default_value = "base")]
    pub frame: FrameArg,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Read one JSON query per line on stdin and answer one JSON line each.
    #[arg(long)]
    pub batch: bool,
    /// Built-in robot model (ur3, ur3e, ur5, ur5e, ur7e, ur8long, ur10, ur10e, ur12e, ur15, ur16e, ur18, ur20, ur30).
    #[arg(long, default_value = "ur5", conflicts_with = "model_file")]
    pub model: String,
    /// A robot model file (TOML with a D-H table and optional TCP and limits).
    #[arg(
        long,
        value_name = "FILE",
        help = "A robot model file (TOML with [dh] a, d, alpha; optional [tcp], [limits])"
    )]
    pub model_file: Option<PathBuf>,
    /// Tool centre point: tool0, pen, or a position in tool0 with an optional rotation vector.
    #[arg(
        long,
        value_name = "TCP",
        help = "Tool centre point: tool0, pen, or X,Y,Z[,RX,RY,RZ] in tool0 (m; rotation vector)"
    )]
    pub tcp: Option<String>,
}

/// `urdraw fk`.
#[derive(Args, Debug)]
pub struct FkArgs {
    #[command(flatten)]
    pub opts: KinOptions,
    /// Six joint angles, base first.
    #[arg(value_name = "Q", allow_negative_numbers = true)]
    pub q: Vec<String>,
}

/// `urdraw ik`.
#[derive(Args, Debug)]
pub struct IkArgs {
    #[command(flatten)]
    pub opts: KinOptions,
    /// The TCP pose as 16 numbers, a row-major homogeneous matrix.
    #[arg(long, value_name = "M11,...,M44", allow_hyphen_values = true, conflicts_with_all = ["xyz", "rpy"])]
    pub pose: Option<String>,
    /// The TCP position, m.
    #[arg(
        long,
        value_name = "X,Y,Z",
        allow_hyphen_values = true,
        requires = "rpy"
    )]
    pub xyz: Option<String>,
    /// The TCP orientation as roll, pitch, yaw: R = Rz(yaw)·Ry(pitch)·Rx(roll).
    #[arg(
        long,
        value_name = "R,P,Y",
        allow_hyphen_values = true,
        requires = "xyz"
    )]
    pub rpy: Option<String>,
    /// Current joints: the solution nearest to them (within joint limits) is printed first.
    #[arg(long, value_name = "Q1,...,Q6", allow_hyphen_values = true)]
    pub near: Option<String>,
}

/// `urdraw jacobian`.
#[derive(Args, Debug)]
pub struct JacobianArgs {
    #[command(flatten)]
    pub opts: KinOptions,
    /// The spatial Jacobian (twists in --frame) instead of the body Jacobian (twists in the TCP frame).
    #[arg(long)]
    pub spatial: bool,
    /// Six joint angles, base first.
    #[arg(value_name = "Q", allow_negative_numbers = true)]
    pub q: Vec<String>,
}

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
    /// urdraw's defaults: 0.1 mm / 0.1°, tracked motion, damped least squares.
    Urdraw,
    /// The original MATLAB project: 5 mm / 3°, gains 0.5 / 0.4, point-to-point, abort at singularities.
    Matlab,
}

impl PresetArg {
    /// The name in summary.json.
    pub fn name(self) -> &'static str {
        match self {
            PresetArg::Urdraw => "urdraw",
            PresetArg::Matlab => "matlab",
        }
    }
}

/// `--motion`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MotionArg {
    /// One time-parametrised reference for the whole drawing, corners blended, under the
    /// joint and pen speed and acceleration limits, tracked every control tick.
    Tracked,
    /// Regulation to straight-line targets (5 mm apart for IK, 1 mm for RR and JT), each a
    /// stop: urdraw's motion before tracking.
    Straight,
    /// Regulation straight to each waypoint (IK: a joint-space move), as the original
    /// project did.
    PointToPoint,
}

/// `--singularity`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SingularityArg {
    /// Damped least squares near singularities.
    Damped,
    /// Abort with a message.
    Abort,
}

/// The arm and its limits (shared by `draw`, `paths`, `teach` and `sim-server`).
#[derive(Args, Debug, Clone)]
pub struct RobotArgs {
    /// Built-in robot model.
    #[arg(long, default_value = "ur5", conflicts_with = "model_file")]
    pub model: String,
    /// A robot model file (TOML).
    #[arg(long, value_name = "FILE")]
    pub model_file: Option<PathBuf>,
    /// Tool centre point: pen (default), tool0, or a position in tool0 with an optional rotation.
    #[arg(
        long,
        default_value = "pen",
        help = "Tool centre point: pen (default), tool0, or X,Y,Z[,RX,RY,RZ] in tool0"
    )]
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
    /// Joint acceleration limit, rad/s² (URScript movej's default; at most the model's
    /// hardware limit, 40 on a UR5).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 1.4,
        value_name = "RAD_PER_S2"
    )]
    pub accel_limit: f64,
    /// Pen acceleration limit, m/s² (URScript movel's default).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 1.2,
        value_name = "M_PER_S2"
    )]
    pub tcp_accel_limit: f64,
}

/// The surface the built-in robot's pen really meets, and the pen (shared by `draw`,
/// `calibrate board`, `teach` and `sim-server`).
#[derive(Args, Debug, Clone)]
pub struct SurfaceArgs {
    /// The true surface, relative to the one the default board implies (or
    /// --surface-board's): comma-separated key=value of offset_mm (along the normal, + toward
    /// the pen), tilt_deg and tilt_axis_deg (about an axis in the board plane through its
    /// origin, at that angle from x toward y), bow_mm and bow_radius_mm (the surface rises
    /// bow·(1 − d²/R²) at distance d from the origin; R default 100). Default: the surface the
    /// drawing's board implies, where the plan believes it is.
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    pub surface: Option<String>,
    /// The board --surface is relative to: `ORIGIN;X_POINT[;Y_POINT]` in base, m (`X,Y,Z`
    /// each; default: the default board, through the T's start and end pen positions).
    #[arg(long, value_name = "P;P[;P]", allow_hyphen_values = true)]
    pub surface_board: Option<String>,
    /// How far the pen is pressed into the surface while it draws, mm: board points and
    /// taught poses are where the tip is then, so the surface they imply is this much above
    /// them (0–20).
    #[arg(
        long,
        default_value_t = 1.0,
        value_name = "MM",
        allow_negative_numbers = true
    )]
    pub press_mm: f64,
    /// The pen's holder: TRAVEL_MM,N_PER_MM (a spring; rigid beyond its travel) or `rigid`.
    #[arg(long, default_value = "5,0.5", value_name = "TRAVEL_MM,N_PER_MM|rigid")]
    pub pen_spring: String,
    /// Over this contact force the controller makes a protective stop, N (0.5–500).
    #[arg(
        long,
        default_value_t = 20.0,
        value_name = "N",
        allow_negative_numbers = true
    )]
    pub max_contact_force_n: f64,
}

/// How the pen holds contact while it draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ContactArg {
    /// The planned press into the surface, the spring absorbing what is left.
    Position,
    /// Pen-down strokes in force mode along the board normal at --pen-force-n, each starting
    /// when contact is confirmed (tracked motion, on the built-in simulator).
    Force,
}

/// How the run is controlled and what it writes.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    #[command(flatten)]
    pub robot: RobotArgs,
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// How the pen holds contact while it draws.
    #[arg(long, value_enum, default_value = "position")]
    pub contact: ContactArg,
    /// `--contact force`: the force to press with, N (0.1–50, and under 90% of the spring's
    /// full force).
    #[arg(
        long,
        default_value_t = 1.0,
        value_name = "N",
        allow_negative_numbers = true
    )]
    pub pen_force_n: f64,
    /// Control method.
    #[arg(long, value_enum, default_value = "all")]
    pub method: MethodArg,
    /// Tolerances and motion style.
    #[arg(long, value_enum, default_value = "urdraw")]
    pub preset: PresetArg,
    /// How the pen moves (preset default: tracked; matlab: point-to-point).
    #[arg(long, value_enum)]
    pub motion: Option<MotionArg>,
    /// Tracked motion: how far a blended pen-down corner may pass from its vertex, mm
    /// (default 0.1).
    #[arg(long, allow_negative_numbers = true, value_name = "MM")]
    pub corner_tolerance_mm: Option<f64>,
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
    /// Publish the run on a ROS 2 graph (over DDS, no ROS installation; the domain is
    /// `ROS_DOMAIN_ID`'s): `joint_states`, `tf`, `tf_static`, `urdraw/plan`, `urdraw/ink`.
    #[arg(long)]
    pub ros2: bool,
    /// `--ros2`: the node's namespace (several arms on one graph: `arm1`, `arm2`).
    #[arg(long, value_name = "NS", requires = "ros2", default_value = "")]
    pub ros2_namespace: String,
    /// `--ros2`: before anything moves, wait at most this long for the ROS 2 readers there are
    /// to discover urdraw, s (0–60; 2 s at most when there is none): what is published
    /// before a reader has discovered the writer never reaches it, and DDS discovery takes a
    /// few seconds.
    #[arg(long, value_name = "S", requires = "ros2", default_value_t = 10.0)]
    pub ros2_wait_s: f64,
    /// `--ros2`: leave `base_link`→`tool0` to a `robot_state_publisher` with UR's URDF
    /// (which makes it, and every link, from `joint_states`): urdraw's `tf` then has
    /// `tool0`→`pen_tip` only, and `tool0` keeps one parent.
    #[arg(long, requires = "ros2")]
    pub ros2_no_tool0_tf: bool,
    /// A drawing of several pens: hold this long at each pen change, s (0–3600), instead of
    /// waiting for Enter on a terminal. On the simulator the run goes on at once unless this
    /// is given (then it holds this long in robot time).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub pen_change_wait_s: Option<f64>,
    /// Watch the run in a browser: a live 3-D view with charts and a STOP button at
    /// http://HOST:PORT/ (127.0.0.1 unless a host is given; port 0 picks a free one). STOP is
    /// a convenience, not a safety function: the pendant's emergency stop is.
    #[arg(long, value_name = "[HOST:]PORT", value_parser = parse_listen)]
    pub live: Option<std::net::SocketAddr>,
    /// The robot: `sim` (the built-in simulator) or `ur://HOST` (a UR controller, URSim or
    /// `urdraw sim-server`).
    #[arg(long = "robot", default_value = "sim", value_parser = parse_robot_target)]
    pub robot_target: RobotTarget,
    /// Power the robot on and release its brakes through the dashboard (never done without it).
    #[arg(long)]
    pub power_on: bool,
    /// ur://: servoj's lookahead time, s (0.03–0.2; UR's default is 0.1): less follows the
    /// streamed targets tighter, more smooths them. urdraw's stream is already planned
    /// under the acceleration limits, so it asks for the least smoothing.
    #[arg(long, default_value_t = 0.03, value_name = "SECS")]
    pub servo_lookahead: f64,
    /// ur://: servoj's gain (100–2000, UR's default 300): more follows tighter.
    #[arg(long, default_value_t = 300.0)]
    pub servo_gain: f64,
    /// ur://: how long the controller's state stream may pause before the run stops, ms
    /// (10–10000).
    #[arg(long, default_value_t = 100.0, value_name = "MS")]
    pub stream_timeout_ms: f64,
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
    /// `--motion straight`: largest spacing of the straight-line targets the controllers regulate to, mm (default 5 for IK, 1 for RR and JT).
    #[arg(long, allow_negative_numbers = true, value_name = "MM")]
    pub target_spacing_mm: Option<f64>,
    /// The longest drawing a run starts: a plan whose estimated drawing time is longer is refused before anything moves, s.
    #[arg(long, default_value_t = 28_800.0, value_name = "SECS")]
    pub max_duration_s: f64,
}

/// Which robot a run drives.
#[derive(Clone, Debug, PartialEq)]
pub enum RobotTarget {
    /// The built-in simulator.
    Sim,
    /// A UR controller at this address.
    Ur(IpAddr),
}

impl RobotTarget {
    /// `sim` or `ur://HOST`, as summary.json says it.
    pub fn name(&self) -> String {
        match self {
            RobotTarget::Sim => "sim".into(),
            RobotTarget::Ur(host) => format!("ur://{host}"),
        }
    }
}

/// Parses `sim` or `ur://HOST`.
/// `PORT` (on 127.0.0.1) or `HOST:PORT` (an address, or a name resolved once, IPv4 first).
pub fn parse_listen(text: &str) -> Result<std::net::SocketAddr, String> {
    use std::net::ToSocketAddrs as _;
    if let Ok(port) = text.parse::<u16>() {
        return Ok(std::net::SocketAddr::from(([127, 0, 0, 1], port)));
    }
    let mut found: Vec<std::net::SocketAddr> = text
        .to_socket_addrs()
        .map_err(|e| format!("`{text}` is not PORT or HOST:PORT ({e})"))?
        .collect();
    found.sort_by_key(|a| !a.is_ipv4());
    found
        .first()
        .copied()
        .ok_or_else(|| format!("`{text}` resolves to no address"))
}

pub fn parse_robot_target(text: &str) -> Result<RobotTarget, String> {
    if text == "sim" {
        return Ok(RobotTarget::Sim);
    }
    let host = text
        .strip_prefix("ur://")
        .ok_or_else(|| format!("`{text}` is not `sim` or `ur://HOST`"))?
        .trim_end_matches('/');
    if host.is_empty() {
        return Err(format!(
            "`{text}` names no host (ur://192.168.1.10, ur://ursim.local)"
        ));
    }
    let bare = host.trim_start_matches('[').trim_end_matches(']');
    let ip: IpAddr = match bare {
        "localhost" => IpAddr::V4(std::net::Ipv4Addr::LOCALHOST),
        _ => match bare.parse() {
            Ok(ip) => ip,
            // A host name, resolved once here (an IPv4 address first, as UR's clients use).
            Err(_) => {
                use std::net::ToSocketAddrs as _;
                let addresses: Vec<IpAddr> = (bare, 30004)
                    .to_socket_addrs()
                    .map_err(|e| format!("cannot resolve the host `{bare}`: {e}"))?
                    .map(|a| a.ip())
                    .collect();
                addresses
                    .iter()
                    .find(|ip| ip.is_ipv4())
                    .or_else(|| addresses.first())
                    .copied()
                    .ok_or_else(|| format!("the host `{bare}` has no address"))?
            }
        },
    };
    Ok(RobotTarget::Ur(ip))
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
    /// Taught start pose: pen tip position in base, optionally with roll, pitch, yaw.
    #[arg(
        long,
        value_name = "X,Y,Z[,R,P,Y]",
        allow_hyphen_values = true,
        help = "Taught start pose: pen tip X,Y,Z in base (m), optional R,P,Y (default pen down)"
    )]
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

/// Where a drawing goes on the board, and how its strokes are cleaned up.
#[derive(Args, Debug, Clone)]
pub struct BoardArgs {
    /// Taught board points in base, m: an origin, a point on the x axis, optionally a point on the +y side.
    #[arg(
        long,
        value_name = "P;P[;P]",
        allow_hyphen_values = true,
        conflicts_with = "board_joints",
        help = "Taught board points in base, m: ORIGIN;X_POINT[;Y_POINT] (`X,Y,Z` each). Two points: a board in the horizontal plane, x toward X_POINT. Three: a tilted board, Y_POINT on its +y side. Default: the T's start and end pen positions"
    )]
    pub board: Option<String>,
    /// The board points as taught joints: Q1,...,Q6;Q1,...,Q6[;...] (the pen tip at each).
    #[arg(long, value_name = "Q;Q[;Q]", allow_hyphen_values = true)]
    pub board_joints: Option<String>,
    /// The drawing's rectangle on the board, mm (from the board origin along x and y).
    #[arg(long, default_value = "100,100", value_name = "W,H")]
    pub size_mm: String,
    /// Margin inside the rectangle, mm.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 5.0,
        value_name = "MM"
    )]
    pub margin_mm: f64,
    /// The pen's hop between strokes, mm above the surface: lift, travel and lowering are one
    /// blended move.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = urdraw_control::drawing::DRAWING_PEN_UP_M * 1e3,
        value_name = "MM"
    )]
    pub pen_up_mm: f64,
    /// Ramer–Douglas–Peucker tolerance on the board, mm (0 turns it off). Tracked motion
    /// passes vertices without stopping, so it only needs to drop the redundant ones.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 0.1,
        value_name = "MM"
    )]
    pub simplify_mm: f64,
    /// Join strokes whose ends are closer than this on the board, mm (0 turns it off).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 0.5,
        value_name = "MM"
    )]
    pub merge_mm: f64,
    /// Keep every N-th point of each stroke (the original used 5).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub every: usize,
    /// The most points (waypoints) a drawing may have after its strokes are cleaned up.
    #[arg(long, default_value_t = urdraw_control::drawing::MAX_POINTS, value_name = "N")]
    pub max_points: usize,
    /// The most strokes a drawing may have as traced or read (ordering them costs the square of their number).
    #[arg(long, default_value_t = urdraw_control::drawing::MAX_STROKES, value_name = "N")]
    pub max_strokes: usize,
    /// Pen orientation from these taught joints (default: pen straight into the board).
    #[arg(long, value_name = "Q1,...,Q6", allow_hyphen_values = true)]
    pub pen_joints: Option<String>,
    /// Where the robot starts (default: above the board origin, nearest the T's start joints).
    #[arg(long, value_name = "Q1,...,Q6", allow_hyphen_values = true)]
    pub start_joints: Option<String>,
}

/// `draw image` / `paths image`.
#[derive(Args, Debug, Clone)]
pub struct ImageSource {
    /// The picture (PNG or JPEG).
    pub file: PathBuf,
    /// Binary threshold 0-255 (default: Otsu's).
    #[arg(long, value_name = "0-255")]
    pub threshold: Option<u8>,
    /// Canny hysteresis thresholds on the gradient magnitude, 0 < LOW <= HIGH.
    #[arg(long, default_value = "50,100", value_name = "LOW,HIGH")]
    pub canny: String,
    /// Half-width of the moving average over each traced edge, pixels (0: the pixel
    /// staircase as traced).
    #[arg(long, default_value_t = 3, value_name = "PX")]
    pub smooth_px: usize,
    /// The most pixels (width × height, read from the file's header before decoding) a picture may have.
    #[arg(long, default_value_t = urdraw_path::picture::MAX_PIXELS, value_name = "N")]
    pub max_pixels: u64,
    /// What of the picture is drawn: its edges (traced outlines of the thresholded
    /// picture), its tone as hatching, or its tone as stippling.
    #[arg(long, value_enum, default_value_t = PictureStyle::Edges)]
    pub style: PictureStyle,
    /// Hatch: bands of darkness, one line angle each (45°, −45°, 0°, 90°, …), 1 to 8.
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub levels: usize,
    /// Hatch: line spacing on the board, mm.
    #[arg(long, default_value_t = 0.8, value_name = "MM")]
    pub pitch_mm: f64,
    /// Hatch and stipple: Gaussian blur of the darkness first, σ in pixels (0: none).
    #[arg(long, default_value_t = 0.0, value_name = "PX")]
    pub blur_px: f64,
    /// Stipple: the number of dots, each a tap of the pen.
    #[arg(long, default_value_t = 3000, value_name = "N")]
    pub dots: usize,
    #[command(flatten)]
    pub board: BoardArgs,
}

/// What `draw image` draws of a picture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PictureStyle {
    /// The outlines of its dark shapes (threshold, Canny, traced).
    Edges,
    /// Its tone as parallel lines, cross-hatched where darker.
    Hatch,
    /// Its tone as dots whose density follows the darkness.
    Stipple,
}

/// `draw svg` / `paths svg`.
#[derive(Args, Debug, Clone)]
pub struct SvgSource {
    /// The SVG file.
    pub file: PathBuf,
    /// Curve flattening tolerance on the board, mm.
    #[arg(long, default_value_t = 0.1, value_name = "MM")]
    pub tolerance_mm: f64,
    /// The most path segments (lines and curves) an SVG may have.
    #[arg(long, default_value_t = urdraw_path::svg::MAX_SEGMENTS, value_name = "N")]
    pub max_segments: usize,
    /// Draw only this pen: an Inkscape layer's label, or (in a file without layers) a stroke
    /// colour `#rrggbb`; placed where it is among the others, so that the pens, drawn one by
    /// one, line up.
    #[arg(long, value_name = "COLOUR|LAYER")]
    pub pen: Option<String>,
    /// Where the arm holds the pen for a pen change between two pens' strokes: these joints'
    /// pen pose (default: 100 mm above the board origin).
    #[arg(long, value_name = "Q1,...,Q6", allow_hyphen_values = true)]
    pub pen_change_joints: Option<String>,
    #[command(flatten)]
    pub board: BoardArgs,
}

/// `draw text` / `paths text`.
#[derive(Args, Debug, Clone)]
pub struct TextSource {
    /// The text (`\n` for a new line).
    pub text: String,
    /// A Hershey font file (.jhf; default: the built-in futural, Hershey's Futura Light).
    #[arg(long, value_name = "FILE.jhf")]
    pub font: Option<PathBuf>,
    /// The most characters a text may have.
    #[arg(long, default_value_t = urdraw_path::text::MAX_GLYPHS, value_name = "N")]
    pub max_glyphs: usize,
    /// Capital-letter height, mm, the text centred on the board (default: as large as the
    /// board allows).
    #[arg(long, allow_negative_numbers = true, value_name = "MM")]
    pub height_mm: Option<f64>,
    #[command(flatten)]
    pub board: BoardArgs,
}

/// `draw spline` / `paths spline`.
#[derive(Args, Debug, Clone)]
pub struct SplineSource {
    /// Control points in base, m: a file with one `X,Y,Z` per line.
    #[arg(long, value_name = "FILE", conflicts_with = "joints")]
    pub points: Option<PathBuf>,
    /// Control points as taught joints: a file with one `Q1,...,Q6` per line (the pen tip at each).
    #[arg(long, value_name = "FILE")]
    pub joints: Option<PathBuf>,
    /// Interpolate: pass through every control point (default: a clamped uniform cubic B-spline).
    #[arg(long)]
    pub through: bool,
    /// Samples along the curve, equally spaced by arc length.
    #[arg(long, default_value_t = 100, conflicts_with = "spacing")]
    pub samples: usize,
    /// Sample spacing along the curve, mm (instead of --samples).
    #[arg(long, value_name = "MM")]
    pub spacing: Option<f64>,
    /// The most samples --samples or --spacing may ask for.
    #[arg(long, default_value_t = urdraw_path::spline::MAX_SAMPLES, value_name = "N")]
    pub max_samples: usize,
    /// Pen lift before and after the curve, mm.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = urdraw_control::drawing::PEN_UP_M * 1e3,
        value_name = "MM"
    )]
    pub pen_up_mm: f64,
    /// Where the robot starts (default: above the first sample).
    #[arg(long, value_name = "Q1,...,Q6", allow_hyphen_values = true)]
    pub start_joints: Option<String>,
}

/// A drawing source.
#[derive(Debug, Clone)]
pub enum Source {
    /// A spline.
    Spline(SplineSource),
    /// A picture.
    Image(ImageSource),
    /// An SVG file.
    Svg(SvgSource),
    /// Text.
    Text(TextSource),
}

impl Source {
    /// The task name in summary.json.
    pub fn task_name(&self) -> &'static str {
        match self {
            Source::Spline(_) => "spline",
            Source::Image(_) => "image",
            Source::Svg(_) => "svg",
            Source::Text(_) => "text",
        }
    }
}

/// `urdraw paths`.
#[derive(Args, Debug)]
pub struct PathsArgs {
    /// What to plan.
    #[command(subcommand)]
    pub source: PathsSource,
}

/// Where `paths` writes.
#[derive(Args, Debug, Clone)]
pub struct PathsOut {
    /// Write the planned strokes (pen-up moves dashed), board mm.
    #[arg(long, value_name = "OUT.svg")]
    pub svg: Option<PathBuf>,
    /// Write the strokes (board m) and statistics as JSON.
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub robot: RobotArgs,
}

/// The sources `paths` plans.
#[derive(Subcommand, Debug)]
pub enum PathsSource {
    /// A picture's edges.
    Image {
        #[command(flatten)]
        source: ImageSource,
        #[command(flatten)]
        out: PathsOut,
    },
    /// An SVG file.
    Svg {
        #[command(flatten)]
        source: SvgSource,
        #[command(flatten)]
        out: PathsOut,
    },
    /// Text.
    Text {
        #[command(flatten)]
        source: TextSource,
        #[command(flatten)]
        out: PathsOut,
    },
    /// A spline.
    Spline {
        #[command(flatten)]
        source: SplineSource,
        #[command(flatten)]
        out: PathsOut,
    },
}

/// `urdraw report`.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// A run directory written by `urdraw draw ... --out DIR`.
    pub run_dir: PathBuf,
    /// Where to write the report (default RUN_DIR/report.html).
    #[arg(long, value_name = "FILE.html", conflicts_with = "serve")]
    pub out: Option<PathBuf>,
    /// Instead of writing the report, serve the run in the live view's 3-D page, with a
    /// time scrubber, at http://HOST:PORT/ (127.0.0.1 unless a host is given; port 0 picks
    /// a free one) until interrupted.
    #[arg(long, value_name = "[HOST:]PORT", value_parser = parse_listen)]
    pub serve: Option<std::net::SocketAddr>,
}

/// `urdraw sim-server`.
#[derive(Args, Debug)]
pub struct SimServerArgs {
    /// Address to listen on (loopback unless you ask otherwise).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Joints the arm starts at (default: the T's start joints).
    #[arg(long, value_name = "Q1,...,Q6", allow_hyphen_values = true)]
    pub initial_joints: Option<String>,
    /// The controller version it reports, major.minor.bugfix with an optional build number.
    #[arg(
        long,
        default_value = "5.11.1",
        help = "The controller version it reports (major.minor.bugfix[.build])"
    )]
    pub controller_version: String,
    /// A CB3 controller: 125 Hz control rate (default e-Series, 500 Hz).
    #[arg(long)]
    pub cb3: bool,
    /// The controller's safety box in table coordinates, m (default SPEC §5's cell).
    #[arg(
        long,
        value_name = "MINX,MINY,MINZ,MAXX,MAXY,MAXZ",
        allow_hyphen_values = true
    )]
    pub safety_box: Option<String>,
    /// Print on stderr, at most once a second, what the control loop had to absorb: ticks
    /// the host started late (caught up), delays over 50 ms (not caught up), and ticks the
    /// program overran.
    #[arg(long)]
    pub clock_stats: bool,
    /// A virtual pendant in the browser at http://HOST:PORT/ (127.0.0.1 unless a host is
    /// given; port 0 picks a free one): the arm in 3-D, jog (held down, a 200 ms dead-man),
    /// free-drive, speed slider, power and brakes, protective-stop reset, emergency stop.
    #[arg(long, value_name = "[HOST:]PORT", value_parser = parse_listen)]
    pub pendant: Option<std::net::SocketAddr>,
    /// Publish the controller on a ROS 2 graph (over DDS, no ROS installation; the domain is
    /// `ROS_DOMAIN_ID`'s): `joint_states`, `tf` and
    /// `speed_scaling_state_broadcaster/speed_scaling` at every control tick, and serve
    /// `scaled_joint_trajectory_controller/follow_joint_trajectory` (what MoveIt drives).
    #[arg(long)]
    pub ros2: bool,
    /// `--ros2`: the node's namespace (several controllers on one graph: `arm1`, `arm2`).
    #[arg(long, value_name = "NS", requires = "ros2", default_value = "")]
    pub ros2_namespace: String,
    /// `--ros2`: leave `base_link`→`tool0` to a `robot_state_publisher` with UR's URDF
    /// (which makes it, and every link, from `joint_states`): urdraw's `tf` then has
    /// `tool0`→`pen_tip` only, and `tool0` keeps one parent.
    #[arg(long, requires = "ros2")]
    pub ros2_no_tool0_tf: bool,
    #[command(flatten)]
    pub robot: RobotArgs,
    /// The surface the pen meets (`--surface`, and the pen's options). Without `--surface`
    /// the server models none: the arm meets no force (`--surface offset_mm=0` is the
    /// surface the default board implies).
    #[command(flatten)]
    pub surface: SurfaceArgs,
}

/// `urdraw teach`.
#[derive(Args, Debug)]
pub struct TeachArgs {
    /// The robot: `sim` (joints typed in, or from --joints-file) or `ur://HOST`.
    #[arg(long, default_value = "sim", value_parser = parse_robot_target)]
    pub robot: RobotTarget,
    /// The points to record, in order.
    #[arg(long, default_value = "start,end", value_delimiter = ',')]
    pub points: Vec<String>,
    /// Where to write them (TOML).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Power the robot on and release the brakes first (ur:// only).
    #[arg(long)]
    pub power_on: bool,
    /// Simulator: read the joints from this file, one point per line, instead of stdin.
    #[arg(long, value_name = "FILE")]
    pub joints_file: Option<PathBuf>,
    #[command(flatten)]
    pub robot_args: RobotArgs,
    /// Simulator: the true surface; each taught pose is then told how the pen meets it.
    #[command(flatten)]
    pub surface: SurfaceArgs,
}
