//! Command-line arguments (clap derive) and their parsing into validated values.

use std::path::PathBuf;
use std::str::FromStr;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use nalgebra::{Rotation3, Vector3};
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, JointVector, Pose, Tcp, Tool0, UrModel};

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
pub enum Command {
    /// Forward kinematics: the TCP pose of six joint angles.
    Fk(FkArgs),
    /// Inverse kinematics: every joint solution of a TCP pose.
    Ik(IkArgs),
    /// The body (default) or spatial Jacobian of six joint angles.
    Jacobian(JacobianArgs),
    /// Draw the letter T, splines, pictures, SVG files or text, on the built-in simulator or a
    /// UR controller (`--robot ur://HOST`).
    Draw(crate::commands::draw::DrawArgs),
    /// Plan a drawing without a robot: strokes, statistics, SVG and JSON.
    Paths(crate::commands::sources::PathsArgs),
    /// Rebuild the HTML report of a saved run (summary.json + run.jsonl).
    Report(crate::commands::report::ReportArgs),
    /// A virtual UR controller over the simulator (dashboard, primary, secondary, realtime, RTDE).
    SimServer(crate::commands::sim_server::SimServerArgs),
    /// Record named points: free-drive, move the arm, press Enter (or type joints in the simulator).
    Teach(crate::commands::teach::TeachArgs),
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
    /// A robot model file (TOML with [dh] a, d, alpha; optional [tcp], [limits]).
    #[arg(long, value_name = "FILE")]
    pub model_file: Option<PathBuf>,
    /// Tool centre point: tool0, pen, or X,Y,Z[,RX,RY,RZ] in tool0 (m; rotation vector).
    #[arg(long, value_name = "TCP")]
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

/// A robot model and TCP, resolved from the options.
pub struct Robot {
    /// The kinematic model.
    pub model: DhModel,
    /// tool0 → TCP.
    pub tool0_from_tcp: Pose<Tool0, Tcp>,
    /// How the TCP was named (`pen`, `tool0`, `custom`, `model-file`).
    pub tcp_name: String,
}

impl KinOptions {
    /// The angle unit's factor to radians.
    pub fn to_rad(&self) -> f64 {
        to_rad(self.deg)
    }

    /// Resolves `--model`/`--model-file` and `--tcp`.
    pub fn robot(&self) -> Result<Robot> {
        let (model, file_tcp) = match &self.model_file {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read model file {}", path.display()))?;
                DhModel::from_toml_str(&text, &path.display().to_string())?
            }
            None => (DhModel::ur(UrModel::from_str(&self.model)?), None),
        };
        let (tool0_from_tcp, tcp_name) = match (self.tcp.as_deref(), file_tcp) {
            (Some(spec), _) => parse_tcp(spec, self.to_rad())?,
            (None, Some(tcp)) => (tcp, "model-file".to_string()),
            (None, None) => (Pose::identity(), "tool0".to_string()),
        };
        Ok(Robot {
            model,
            tool0_from_tcp,
            tcp_name,
        })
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
