//! Arguments turned into checked values, once (as ripgrep's `HiArgs`): the robot and its
//! limits ([`RobotConfig`]), how a run is controlled and what it writes ([`RunConfig`]), and
//! the small parsers every command shares. Every message names the flag and the value.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use anyhow::{Context, Result, anyhow, bail};
use nalgebra::{Rotation3, Vector3};
use urdraw_control::controller::{Method, SingularityPolicy, StepContext};
use urdraw_control::plan::Interpolation;
use urdraw_control::plan::board_through;
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::{DriveOptions, ForceControl, MotionLimits};
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{Base, DhModel, JointVector, Pose, Tcp, Tool0, UrModel};
use urdraw_robot::Board;
use urdraw_robot::contact::{Contact, ContactSettings, PenSpring, SurfaceSpec};
use urdraw_ur::script::{SERVOJ_GAIN_RANGE, SERVOJ_LOOKAHEAD_RANGE_SECS};
use urdraw_ur_client::backend::ServoSettings;

use crate::args::{
    ContactArg, MethodArg, MotionArg, PresetArg, RobotArgs, RobotTarget, RunArgs, SingularityArg,
    SurfaceArgs,
};

/// The factor to radians of angles given in degrees (`--deg`) or radians.
pub fn to_rad(deg: bool) -> f64 {
    if deg {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    }
}

/// Parses a comma- (or space-) separated list of finite numbers.
pub fn parse_numbers(text: &str, what: &str) -> Result<Vec<f64>> {
    text.split([',', ' '])
        .filter(|s| !s.trim().is_empty())
        .map(|s| {
            let s = s.trim();
            let v: f64 = s
                .parse()
                .map_err(|_| anyhow!("{what}: `{s}` is not a number"))?;
            if !v.is_finite() {
                bail!("{what}: `{s}` is not a finite number");
            }
            Ok(v)
        })
        .collect()
}

/// Points `X,Y,Z;X,Y,Z;…` (m), each exactly three finite numbers.
pub fn parse_points(text: &str, what: &str) -> Result<Vec<Vector3<f64>>> {
    text.split(';')
        .map(|p| Ok(Vector3::from(parse_exact::<3>(p, what)?)))
        .collect()
}

/// Exactly `N` finite numbers from a list.
pub fn parse_exact<const N: usize>(text: &str, what: &str) -> Result<[f64; N]> {
    let v = parse_numbers(text, what)?;
    <[f64; N]>::try_from(v.as_slice())
        .map_err(|_| anyhow!("{what} needs {N} numbers, got {} in `{text}`", v.len()))
}

/// Six joint angles from positional arguments (each may itself be a comma list), in radians.
pub fn parse_joints(values: &[String], what: &str, to_rad: f64) -> Result<JointVector> {
    let joined = values.join(",");
    let q = parse_exact::<6>(&joined, what)?;
    Ok(JointVector::from(q) * to_rad)
}

pub use urdraw_kin::math::short;

/// A number within `lo..=hi` (in `unit`), or an error naming the option, the range and the
/// value. The ranges keep every size that follows from an option bounded (a spacing of
/// 1e-12 mm would plan 1e15 targets); they are listed in the README.
pub fn ranged(value: f64, what: &str, lo: f64, hi: f64, unit: &str) -> Result<f64> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        bail!(
            "{what} must be within {}–{}{unit}, got {}",
            short(lo),
            short(hi),
            short(value)
        )
    }
}

/// A count (estimated as f64, before anything is allocated) at most `limit`, or an error naming
/// what is counted, the limit and the flag that raises it.
pub fn counted(value: f64, what: &str, limit: usize, raise: &str) -> Result<usize> {
    if value.is_finite() && value <= limit as f64 {
        // Within the limit, so within usize.
        Ok(value.max(0.0) as usize)
    } else {
        bail!(
            "{what}: {} is over the limit of {limit} (raise it with {raise})",
            short(value)
        )
    }
}

/// Parses `tool0`, `pen` or `X,Y,Z[,RX,RY,RZ]` (metres; rotation vector in the angle unit).
pub fn parse_tcp(spec: &str, to_rad: f64) -> Result<(Pose<Tool0, Tcp>, String)> {
    match spec {
        "tool0" => Ok((Pose::identity(), "tool0".into())),
        "pen" => Ok((tool0_from_pen(), "pen".into())),
        _ => {
            let v = parse_numbers(spec, "--tcp").map_err(|e| {
                anyhow!("{e}; --tcp takes tool0, pen, or X,Y,Z[,RX,RY,RZ] (m, rotation vector)")
            })?;
            let (xyz, rv) = match v.as_slice() {
                [x, y, z] => ([*x, *y, *z], [0.0; 3]),
                [x, y, z, rx, ry, rz] => ([*x, *y, *z], [*rx, *ry, *rz]),
                _ => bail!(
                    "--tcp needs tool0, pen, or 3 or 6 numbers X,Y,Z[,RX,RY,RZ], got {} numbers in `{spec}`",
                    v.len()
                ),
            };
            let rotation = Rotation3::from_scaled_axis(Vector3::from(rv) * to_rad);
            Ok((
                Pose::from_parts(Vector3::from(xyz), rotation),
                "custom".into(),
            ))
        }
    }
}

/// A pen pose `X,Y,Z` (pen straight down) or `X,Y,Z,R,P,Y` in `base` (m; angles in the unit).
pub fn parse_pose(text: &str, what: &str, to_rad: f64) -> Result<Pose<Base, Tcp>> {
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

/// `--motion`'s value as the flag spells it.
fn motion_name(motion: MotionArg) -> String {
    clap::ValueEnum::to_possible_value(&motion)
        .map_or_else(String::new, |v| v.get_name().to_owned())
}

/// A robot model and TCP.
#[derive(Clone, Debug)]
pub struct Robot {
    /// The kinematic model.
    pub model: DhModel,
    /// tool0 → TCP.
    pub tool0_from_tcp: Pose<Tool0, Tcp>,
    /// How the TCP was named (`pen`, `tool0`, `custom`, `model-file`).
    pub tcp_name: String,
}

impl Robot {
    /// The model `--model NAME` or `--model-file FILE`, and the TCP `--tcp` (or the model
    /// file's `[tcp]`, or tool0).
    pub fn resolve(
        model: &str,
        model_file: Option<&Path>,
        tcp: Option<&str>,
        to_rad: f64,
    ) -> Result<Robot> {
        let (model, file_tcp) = match model_file {
            Some(path) => {
                let text = crate::files::read_to_string(path)
                    .with_context(|| format!("cannot read model file {}", path.display()))?;
                DhModel::from_toml_str(&text, &path.display().to_string())?
            }
            None => (DhModel::ur(UrModel::from_str(model)?), None),
        };
        let (tool0_from_tcp, tcp_name) = match (tcp, file_tcp) {
            (Some(spec), _) => parse_tcp(spec, to_rad)?,
            (None, Some(tcp)) => (tcp, "model-file".to_string()),
            (None, None) => (Pose::identity(), "tool0".to_string()),
        };
        Ok(Robot {
            model,
            tool0_from_tcp,
            tcp_name,
        })
    }

    /// Six joints from a comma list, in radians, within the model's limits.
    pub fn joints(&self, text: &str, what: &str, to_rad: f64) -> Result<JointVector> {
        self.within_limits(
            JointVector::from(parse_exact::<6>(text, what)?) * to_rad,
            what,
        )
    }

    /// `q` (rad) if every joint is within the model's limits.
    pub fn within_limits(&self, q: JointVector, what: &str) -> Result<JointVector> {
        let limits = self.model.limits();
        if let Some((i, v)) = limits.first_violation(&q) {
            bail!(
                "{what}: joint {} = {v:.4} rad is outside its limits [{:.4}, {:.4}] rad",
                i + 1,
                limits.position_min_rad[i],
                limits.position_max_rad[i]
            );
        }
        Ok(q)
    }
}

/// The arm, its TCP, the safety cell with the working speed limits, checked.
#[derive(Clone, Debug)]
pub struct RobotConfig {
    /// Model and TCP.
    pub robot: Robot,
    /// The safety cell (SPEC §5) at the working joint speed limit.
    pub safety: Safety,
    /// The working limits (`--speed-limit`, `--accel-limit`, `--tcp-speed-limit`,
    /// `--tcp-accel-limit`), the same for every joint.
    pub limits: MotionLimits,
    /// Joint angles and R,P,Y in the arguments: the factor to radians.
    pub to_rad: f64,
}

impl RobotConfig {
    /// `--model`/`--model-file`, `--tcp`, `--deg`, `--speed-limit` (at most the model's
    /// hardware limit), `--tcp-speed-limit`, `--accel-limit` (at most the hardware's),
    /// `--tcp-accel-limit`.
    pub fn new(args: &RobotArgs) -> Result<Self> {
        let to_rad = to_rad(args.deg);
        let robot = Robot::resolve(
            &args.model,
            args.model_file.as_deref(),
            Some(&args.tcp),
            to_rad,
        )?;
        // Lower bounds keep a drawing's duration (and its tick count) bounded; the upper
        // ones are the hardware's (joints) or a UR's safety system's most (the pen).
        let speed = ranged(args.speed_limit, "--speed-limit", 1e-3, 10.0, "rad/s")?;
        let tcp_speed = ranged(args.tcp_speed_limit, "--tcp-speed-limit", 1e-3, 5.0, "m/s")?;
        let hardware = robot.model.limits().speed_max_rad_per_s;
        if let Some(i) = (0..6).find(|&i| speed > hardware[i] + 1e-12) {
            bail!(
                "--speed-limit {} rad/s is over joint {}'s hardware limit {:.4} rad/s on the {}",
                short(speed),
                i + 1,
                hardware[i],
                robot.model.name()
            );
        }
        let accel = ranged(args.accel_limit, "--accel-limit", 1e-3, 100.0, "rad/s²")?;
        let tcp_accel = ranged(
            args.tcp_accel_limit,
            "--tcp-accel-limit",
            1e-3,
            50.0,
            "m/s²",
        )?;
        let hardware = robot.model.limits().accel_max_rad_per_s2;
        if let Some(i) = (0..6).find(|&i| accel > hardware[i] + 1e-12) {
            bail!(
                "--accel-limit {} rad/s² is over joint {}'s hardware limit {:.4} rad/s² on the {}",
                short(accel),
                i + 1,
                hardware[i],
                robot.model.name()
            );
        }
        let mut safety_config = SafetyConfig::default_for(&robot.model);
        safety_config.speed_limit_rad_per_s = [speed; 6];
        Ok(Self {
            robot,
            safety: Safety::new(safety_config),
            limits: MotionLimits {
                joint_speed_rad_per_s: [speed; 6],
                joint_accel_rad_per_s2: [accel; 6],
                tcp_speed_m_per_s: tcp_speed,
                tcp_accel_m_per_s2: tcp_accel,
            },
            to_rad,
        })
    }

    /// The step context of the model and TCP.
    pub fn ctx(&self) -> StepContext<'_> {
        StepContext {
            model: &self.robot.model,
            tool0_from_tcp: &self.robot.tool0_from_tcp,
            safety: &self.safety,
        }
    }

    /// Six joints from a comma list in the argument unit, within the model's limits.
    pub fn joints(&self, text: &str, what: &str) -> Result<JointVector> {
        self.robot.joints(text, what, self.to_rad)
    }

    /// IK's drive options at the working limits (what `paths` estimates with).
    pub fn ik_options(&self) -> DriveOptions {
        let mut options = DriveOptions::new(Method::Ik);
        self.apply_limits(&mut options);
        options
    }

    /// Sets the working limits in `options`.
    pub fn apply_limits(&self, options: &mut DriveOptions) {
        options.limits = self.limits;
    }
}

/// `--ros2`'s settings (read only when the feature `ros2` is built).
#[derive(Clone, Debug)]
#[cfg_attr(not(feature = "ros2"), allow(dead_code))]
pub struct Ros2Settings {
    /// `--ros2-namespace`.
    pub namespace: String,
    /// `--ros2-wait-s`.
    pub wait: std::time::Duration,
    /// Whether urdraw publishes `base_link`→`tool0` (not `--ros2-no-tool0-tf`).
    pub tool0_tf: bool,
}

/// How a run is controlled and what it writes, checked.
#[derive(Clone, Debug)]
pub struct RunConfig {
    /// The drive options of every method, in run order.
    pub methods: Vec<DriveOptions>,
    /// `urdraw` or `matlab`.
    pub preset: PresetArg,
    /// The simulator or a controller.
    pub target: RobotTarget,
    /// servoj's filter on a controller.
    pub servo: ServoSettings,
    /// How long a controller's state stream may pause.
    pub stream_timeout: std::time::Duration,
    /// `--out DIR`.
    pub out: Option<PathBuf>,
    /// Where the report goes: `--report FILE`, or `DIR/report.html` with `--out DIR`.
    pub report: Option<PathBuf>,
    /// `--json`.
    pub json: bool,
    /// Progress bars wanted (not `--quiet`, not `--json`).
    pub progress: bool,
    /// `--dry-run`.
    pub dry_run: bool,
    /// `--report` was given with `--dry-run` (nothing to report: say so).
    pub report_asked: Option<PathBuf>,
    /// `--realtime`.
    pub realtime: bool,
    /// How a pen change ends (a drawing of several pens).
    pub pen_change: PenChangeWait,
    /// `--ros2 [--ros2-namespace NS] [--ros2-wait-s S] [--ros2-no-tool0-tf]`.
    pub ros2: Option<Ros2Settings>,
    /// `--live`: where the live view listens.
    pub live: Option<std::net::SocketAddr>,
    /// `--power-on`.
    pub power_on: bool,
    /// `--use-controller-dh`.
    pub use_controller_dh: bool,
    /// `--resume RUN_DIR`.
    pub resume: Option<PathBuf>,
    /// `--max-duration-s`: the longest drawing a run starts, s.
    pub max_duration_secs: f64,
    /// The built-in robot's world: `--surface`, `--press-mm`, `--pen-spring`,
    /// `--max-contact-force-n`.
    pub world: World,
}

/// The longest `--pen-change-wait-s`, s: an hour.
pub const MAX_PEN_CHANGE_WAIT_S: f64 = 3600.0;

/// How the arm's hold at a pen change ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PenChangeWait {
    /// At once: the simulator's pen needs no hand (without `--pen-change-wait-s`).
    AtOnce,
    /// `--pen-change-wait-s S`: after S s of robot time.
    Seconds(f64),
    /// When Enter is pressed on the terminal (a controller, without `--pen-change-wait-s`).
    Enter,
}

/// `--contact force --pen-force-n N`, checked: tracked motion on the simulator, a force the
/// spring holds, an admittance gain the pen's stiffness keeps stable.
fn force_control(args: &RunArgs, world: &World, motion: MotionArg) -> Result<ForceControl> {
    if motion != MotionArg::Tracked {
        bail!(
            "--contact force tracks the strokes' x/y as planned: it needs --motion tracked, this run's motion is {}",
            motion_name(motion)
        );
    }
    if let RobotTarget::Ur(host) = &args.robot_target {
        bail!(
            "--contact force needs the pen's contact force, which ur://{host} does not report yet: use --contact position"
        );
    }
    let target_n = ranged(args.pen_force_n, "--pen-force-n", 0.1, 50.0, "N")?;
    let max = world.contact.max_force_n;
    if target_n >= 0.5 * max {
        bail!(
            "--pen-force-n {} N must be under half of --max-contact-force-n ({} N)",
            short(target_n),
            short(max)
        );
    }
    let stiffness_n_per_m = match world.contact.pen {
        PenSpring::Spring { travel_m, n_per_m } => {
            let full = travel_m * n_per_m;
            if target_n >= 0.9 * full {
                bail!(
                    "--pen-force-n {} N must be under 90% of the spring's full force ({} N at {} mm): beyond it the pen is rigid",
                    short(target_n),
                    short(full),
                    short(travel_m * 1e3)
                );
            }
            n_per_m
        }
        PenSpring::Rigid => urdraw_robot::contact::RIGID_N_PER_M,
    };
    let mut control = ForceControl::new(target_n);
    // A stable admittance: the force changes by at most 5% of its error per 2 ms tick.
    control.gain_m_per_s_per_n = control
        .gain_m_per_s_per_n
        .min(0.05 / (stiffness_n_per_m * 0.002));
    Ok(control)
}

/// The surface the built-in robot's pen meets, and the pen: checked `SurfaceArgs`.
#[derive(Clone, Copy, Debug)]
pub struct World {
    /// The SPEC, press, pen and stop force.
    pub contact: ContactSettings,
    /// The board a SPEC is relative to (`--surface-board`, or the default board).
    pub reference: Board,
}

impl World {
    /// `--surface`, `--surface-board`, `--press-mm`, `--pen-spring`, `--max-contact-force-n`.
    pub fn new(args: &SurfaceArgs, robot: &RobotConfig) -> Result<Self> {
        let spec = args
            .surface
            .as_deref()
            .map(|text| {
                text.parse::<SurfaceSpec>()
                    .map_err(|e| anyhow!("--surface `{text}`: {e}"))
            })
            .transpose()?;
        let points: Vec<Vector3<f64>> = match &args.surface_board {
            Some(text) => parse_points(text, "--surface-board")?,
            None => urdraw_control::drawing::default_board_points(
                &robot.robot.model,
                &robot.robot.tool0_from_tcp,
            )
            .to_vec(),
        };
        if !(2..=3).contains(&points.len()) {
            bail!(
                "--surface-board needs 2 or 3 points ORIGIN;X_POINT[;Y_POINT], got {}",
                points.len()
            );
        }
        let reference = board_through(&points).map_err(|e| anyhow!("--surface-board: {e}"))?;
        let pen = args
            .pen_spring
            .parse::<PenSpring>()
            .map_err(|e| anyhow!("--pen-spring `{}`: {e}", args.pen_spring))?;
        Ok(Self {
            contact: ContactSettings {
                spec,
                press_m: ranged(args.press_mm, "--press-mm", 0.0, 20.0, "mm")? * 1e-3,
                pen,
                max_force_n: ranged(
                    args.max_contact_force_n,
                    "--max-contact-force-n",
                    0.5,
                    500.0,
                    "N",
                )?,
            },
            reference,
        })
    }

    /// The contact of a drawing on `board`.
    pub fn contact(&self, board: &Board) -> Contact {
        self.contact.contact(board, &self.reference)
    }
}

impl RunConfig {
    /// Every run option, with the robot's working limits.
    pub fn new(args: &RunArgs, robot: &RobotConfig) -> Result<Self> {
        let methods: &[Method] = match args.method {
            MethodArg::Ik => &[Method::Ik],
            MethodArg::Rr => &[Method::Rr],
            MethodArg::Jt => &[Method::Jt],
            MethodArg::All => &[Method::Ik, Method::Rr, Method::Jt],
        };
        if !(1..=100_000_000).contains(&args.max_iterations) {
            bail!(
                "--max-iterations must be within 1–100000000, got {}",
                args.max_iterations
            );
        }
        if !SERVOJ_LOOKAHEAD_RANGE_SECS.contains(&args.servo_lookahead) {
            bail!(
                "--servo-lookahead must be within 0.03–0.2 s, got {}",
                args.servo_lookahead
            );
        }
        if !SERVOJ_GAIN_RANGE.contains(&args.servo_gain) {
            bail!(
                "--servo-gain must be within 100–2000, got {}",
                args.servo_gain
            );
        }
        if !(10.0..=10_000.0).contains(&args.stream_timeout_ms) {
            bail!(
                "--stream-timeout-ms must be within 10–10000 ms, got {}",
                args.stream_timeout_ms
            );
        }
        ranged(args.settle, "--settle", 0.0, 60.0, "s")?;
        ranged(args.max_duration_s, "--max-duration-s", 1.0, 1e6, "s")?;
        let eps_v_m = args
            .eps_v_mm
            .map(|mm| ranged(mm, "--eps-v-mm", 1e-6, 100.0, "mm").map(|v| v * 1e-3))
            .transpose()?;
        let eps_w_rad = args
            .eps_w_deg
            .map(|deg| ranged(deg, "--eps-w-deg", 1e-6, 90.0, "°").map(f64::to_radians))
            .transpose()?;
        let gain_rr = ranged(args.gain_rr, "--gain-rr", 1e-3, 1e4, "1/s")?;
        let gain_jt = ranged(args.gain_jt, "--gain-jt", 1e-3, 1e4, "")?;
        let det_threshold = ranged(args.det_threshold, "--det-threshold", 1e-12, 1.0, "m³")?;
        let det_margin = ranged(args.det_margin, "--det-margin", 1e-12, 1.0, "m³")?;
        let spacing_m = args
            .target_spacing_mm
            .map(|mm| ranged(mm, "--target-spacing-mm", 0.01, 1000.0, "mm").map(|v| v * 1e-3))
            .transpose()?;
        let corner_tolerance_m = args
            .corner_tolerance_mm
            .map(|mm| ranged(mm, "--corner-tolerance-mm", 1e-3, 100.0, "mm").map(|v| v * 1e-3))
            .transpose()?;
        let motion = args.motion.unwrap_or(match args.preset {
            PresetArg::Urdraw => MotionArg::Tracked,
            PresetArg::Matlab => MotionArg::PointToPoint,
        });
        if corner_tolerance_m.is_some() && motion != MotionArg::Tracked {
            bail!(
                "--corner-tolerance-mm blends the corners of --motion tracked; this run's motion is {}",
                motion_name(motion)
            );
        }
        if spacing_m.is_some() && motion != MotionArg::Straight {
            bail!(
                "--target-spacing-mm spaces the targets of --motion straight; this run's motion is {} (add --motion straight)",
                motion_name(motion)
            );
        }
        let world = World::new(&args.surface, robot)?;
        let force = match args.contact {
            ContactArg::Position => None,
            ContactArg::Force => Some(force_control(args, &world, motion)?),
        };
        let methods = methods
            .iter()
            .map(|&method| {
                let mut o = match args.preset {
                    PresetArg::Urdraw => DriveOptions::new(method),
                    PresetArg::Matlab => DriveOptions::matlab(method),
                };
                // The flags where given, each motion's defaults otherwise.
                o.interpolation = match (motion, corner_tolerance_m, spacing_m) {
                    (MotionArg::Tracked, Some(corner_tolerance_m), _) => {
                        Interpolation::Tracked { corner_tolerance_m }
                    }
                    (MotionArg::Tracked, None, _) => DriveOptions::new(method).interpolation,
                    (MotionArg::Straight, _, Some(spacing_m)) => {
                        Interpolation::Straight { spacing_m }
                    }
                    (MotionArg::Straight, _, None) => DriveOptions::straight(method).interpolation,
                    (MotionArg::PointToPoint, _, _) => Interpolation::PointToPoint,
                };
                robot.apply_limits(&mut o);
                if let Some(v) = eps_v_m {
                    o.controller.eps_v_m = v;
                }
                if let Some(w) = eps_w_rad {
                    o.controller.eps_w_rad = w;
                }
                o.controller.gain_rr = gain_rr;
                o.controller.gain_jt = gain_jt;
                o.controller.det_threshold = det_threshold;
                o.det_margin = det_margin;
                if let Some(s) = args.singularity {
                    o.controller.singularity = match s {
                        SingularityArg::Damped => SingularityPolicy::Damped,
                        SingularityArg::Abort => SingularityPolicy::Abort,
                    };
                }
                o.max_iterations = args.max_iterations;
                o.settle_secs = args.settle;
                o.force = force;
                o
            })
            .collect();
        Ok(Self {
            methods,
            preset: args.preset,
            target: args.robot_target.clone(),
            servo: ServoSettings {
                lookahead_time_secs: args.servo_lookahead,
                gain: args.servo_gain,
            },
            stream_timeout: std::time::Duration::from_secs_f64(args.stream_timeout_ms * 1e-3),
            out: args.out.clone(),
            report: if args.dry_run {
                None
            } else {
                args.report
                    .clone()
                    .or_else(|| args.out.as_ref().map(|d| d.join("report.html")))
            },
            json: args.json,
            progress: !(args.quiet || args.json),
            dry_run: args.dry_run,
            report_asked: args.report.clone().filter(|_| args.dry_run),
            realtime: args.realtime,
            pen_change: match (args.pen_change_wait_s, &args.robot_target) {
                (Some(s), _) => PenChangeWait::Seconds(ranged(
                    s,
                    "--pen-change-wait-s",
                    0.0,
                    MAX_PEN_CHANGE_WAIT_S,
                    "s",
                )?),
                (None, RobotTarget::Sim) => PenChangeWait::AtOnce,
                (None, RobotTarget::Ur(_)) => PenChangeWait::Enter,
            },
            ros2: match args.ros2 {
                true => Some(Ros2Settings {
                    namespace: args.ros2_namespace.clone(),
                    wait: std::time::Duration::from_secs_f64(ranged(
                        args.ros2_wait_s,
                        "--ros2-wait-s",
                        0.0,
                        60.0,
                        "s",
                    )?),
                    tool0_tf: !args.ros2_no_tool0_tf,
                }),
                false => None,
            },
            live: args.live,
            power_on: args.power_on,
            use_controller_dh: args.use_controller_dh,
            resume: args.resume.clone(),
            max_duration_secs: args.max_duration_s,
            world,
        })
    }
}
