//! `urdraw fk | ik | jacobian`, one-shot or `--batch` (one JSON query per stdin line).
//!
//! Each query is answered as a typed value ([`FkAnswer`], [`IkAnswer`], [`JacobianAnswer`]),
//! printed as JSON (`--json`, `--batch`) or as text from the same value.

use std::io::Write;

use anyhow::{Context, Result, anyhow, bail};
use nalgebra::{IsometryMatrix3, Matrix4, Rotation3, SMatrix, Translation3, Vector3};
use serde::Serialize;
use serde_json::Value;
use urdraw_kin::frame::{base_link_from_base, table_from_base};
use urdraw_kin::jacobian::{self, fk_with_body_jacobian};
use urdraw_kin::se3::{adjoint, rotation_log};
use urdraw_kin::{Base, JointVector, Pose, Tcp, fk, ik};

use crate::args::{FkArgs, FrameArg, IkArgs, JacobianArgs, KinOptions};
use crate::config::{Robot, parse_exact, parse_joints, to_rad};

/// A parsed kinematics query.
enum Query {
    Fk {
        q: JointVector,
    },
    Ik {
        base_from_tcp: Pose<Base, Tcp>,
        near: Option<JointVector>,
    },
    Jacobian {
        q: JointVector,
        spatial: bool,
    },
}

/// The pose of `base` in the requested frame.
fn frame_from_base(frame: FrameArg) -> IsometryMatrix3<f64> {
    match frame {
        FrameArg::Base => IsometryMatrix3::identity(),
        FrameArg::BaseLink => *base_link_from_base().isometry(),
        FrameArg::Table => *table_from_base().isometry(),
    }
}

fn pose_in_frame_to_base(frame: FrameArg, frame_from_tcp: IsometryMatrix3<f64>) -> Pose<Base, Tcp> {
    Pose::from_isometry(frame_from_base(frame).inverse() * frame_from_tcp)
}

/// A matrix by rows.
fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> [[f64; C]; R] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

/// `fk`'s answer (keys in alphabetical order, as printed).
#[derive(Serialize)]
struct FkAnswer<'a> {
    angle_unit: &'static str,
    frame: &'static str,
    model: &'a str,
    /// `frame_from_tcp` by rows.
    pose: [[f64; 4]; 4],
    q: [f64; 6],
    rotation_vector: [f64; 3],
    rpy: [f64; 3],
    tcp: &'a str,
    xyz_m: [f64; 3],
}

/// One IK solution.
#[derive(Serialize)]
struct IkSolutionAnswer {
    branch: String,
    det_jb: f64,
    q: [f64; 6],
}

/// `ik`'s answer.
#[derive(Serialize)]
struct IkAnswer<'a> {
    angle_unit: &'static str,
    frame: &'static str,
    model: &'a str,
    reachable: bool,
    /// The index of the solution nearest `--near`, when one was given and one lies within
    /// the limits (it is listed first).
    selected: Option<usize>,
    solutions: Vec<IkSolutionAnswer>,
    tcp: &'a str,
}

/// `jacobian`'s answer.
#[derive(Serialize)]
struct JacobianAnswer<'a> {
    angle_unit: &'static str,
    det: f64,
    frame: &'static str,
    jacobian: [[f64; 6]; 6],
    kind: &'static str,
    manipulability: f64,
    model: &'a str,
    q: [f64; 6],
    rows: [&'static str; 6],
    sigma_min: f64,
    tcp: &'a str,
}

/// An answer to any query (one per query, on the stack: the size difference is harmless).
#[allow(clippy::large_enum_variant)]
enum Answer<'a> {
    Fk(FkAnswer<'a>),
    Ik(IkAnswer<'a>),
    Jacobian(JacobianAnswer<'a>),
}

impl Answer<'_> {
    fn to_json(&self) -> String {
        let text = match self {
            Answer::Fk(a) => serde_json::to_string(a),
            Answer::Ik(a) => serde_json::to_string(a),
            Answer::Jacobian(a) => serde_json::to_string(a),
        };
        // Plain structs of numbers and strings always serialize.
        text.unwrap_or_default()
    }
}

fn evaluate<'a>(query: &Query, robot: &'a Robot, opts: &KinOptions) -> Answer<'a> {
    let from_rad = 1.0 / to_rad(opts.deg);
    let angle_unit = if opts.deg { "deg" } else { "rad" };
    let model = &robot.model;
    let joints = |q: &JointVector| -> [f64; 6] { std::array::from_fn(|i| q[i] * from_rad) };
    match query {
        Query::Fk { q } => {
            let base_from_tcp = fk::base_from_tcp(model, &robot.tool0_from_tcp, q);
            let pose = frame_from_base(opts.frame) * base_from_tcp.isometry();
            let rpy = pose.rotation.euler_angles();
            let rv = rotation_log(&pose.rotation) * from_rad;
            Answer::Fk(FkAnswer {
                angle_unit,
                frame: opts.frame.name(),
                model: model.name(),
                pose: rows(&pose.to_homogeneous()),
                q: joints(q),
                rotation_vector: rv.into(),
                rpy: [rpy.0 * from_rad, rpy.1 * from_rad, rpy.2 * from_rad],
                tcp: &robot.tcp_name,
                xyz_m: pose.translation.vector.into(),
            })
        }
        Query::Ik {
            base_from_tcp,
            near,
        } => {
            let hint = near.unwrap_or_else(JointVector::zeros);
            let solutions = ik::ik_tcp(model, &robot.tool0_from_tcp, base_from_tcp, &hint);
            let mut list: Vec<(JointVector, String)> = solutions
                .iter()
                .map(|s| (s.q, s.branch.to_string()))
                .collect();
            let mut selected = None;
            if let Some(current) = near
                && let Some((q, branch)) = solutions.nearest(current, model.limits())
            {
                let name = branch.to_string();
                list.retain(|(_, b)| *b != name);
                list.insert(0, (q, name));
                selected = Some(0);
            }
            Answer::Ik(IkAnswer {
                angle_unit,
                frame: opts.frame.name(),
                model: model.name(),
                reachable: !list.is_empty(),
                selected,
                solutions: list
                    .iter()
                    .map(|(q, branch)| IkSolutionAnswer {
                        branch: branch.clone(),
                        det_jb: jacobian::det_body_jacobian(model, q),
                        q: joints(q),
                    })
                    .collect(),
                tcp: &robot.tcp_name,
            })
        }
        Query::Jacobian { q, spatial } => {
            let (base_from_tcp, jb) = fk_with_body_jacobian(model, &robot.tool0_from_tcp, q);
            let (kind, j) = if *spatial {
                // J_s in base, re-expressed in the requested frame: Ad(frame_from_base)·J_s.
                let js = jb.to_spatial(&base_from_tcp).0;
                ("spatial", adjoint(&frame_from_base(opts.frame)) * js)
            } else {
                ("body", jb.0)
            };
            Answer::Jacobian(JacobianAnswer {
                angle_unit,
                det: jb.det(),
                frame: if *spatial { opts.frame.name() } else { "tcp" },
                jacobian: rows(&j),
                kind,
                manipulability: jb.manipulability(),
                model: model.name(),
                q: joints(q),
                rows: ["vx", "vy", "vz", "wx", "wy", "wz"],
                sigma_min: jb.sigma_min(),
                tcp: &robot.tcp_name,
            })
        }
    }
}

fn numbers_text(values: &[f64]) -> String {
    values
        .iter()
        .map(|x| format!("{x:>12.6}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn print_text(answer: &Answer<'_>, opts: &KinOptions) -> Result<()> {
    let unit = if opts.deg { "deg" } else { "rad" };
    let mut out = std::io::stdout().lock();
    match answer {
        Answer::Fk(a) => {
            writeln!(out, "model {}  tcp {}  frame {}", a.model, a.tcp, a.frame)?;
            writeln!(out, "pose ({}_from_tcp):", opts.frame.name())?;
            for row in &a.pose {
                writeln!(out, "  {}", numbers_text(row))?;
            }
            writeln!(out, "xyz (m):             {}", numbers_text(&a.xyz_m))?;
            writeln!(out, "rpy ({unit}):           {}", numbers_text(&a.rpy))?;
            writeln!(
                out,
                "rotation vector ({unit}): {}",
                numbers_text(&a.rotation_vector)
            )?;
        }
        Answer::Ik(a) => {
            if a.solutions.is_empty() {
                writeln!(out, "unreachable: no IK solution for this pose")?;
            }
            for (i, s) in a.solutions.iter().enumerate() {
                let mark = if a.selected == Some(i) {
                    " (nearest)"
                } else {
                    ""
                };
                writeln!(
                    out,
                    "{}  {}  det_jb {:>10.3e}  {}{mark}",
                    i + 1,
                    numbers_text(&s.q),
                    s.det_jb,
                    s.branch
                )?;
            }
        }
        Answer::Jacobian(a) => {
            writeln!(
                out,
                "{} Jacobian (rows vx vy vz wx wy wz; twists in {})",
                a.kind, a.frame
            )?;
            for row in &a.jacobian {
                writeln!(out, "  {}", numbers_text(row))?;
            }
            writeln!(
                out,
                "det {:.6e}  manipulability {:.6e}  sigma_min {:.6e}",
                a.det, a.manipulability, a.sigma_min
            )?;
        }
    }
    Ok(())
}

/// The model and TCP of the kinematics options.
/// Joints outside the model's limits are still answered (the maths holds), with a warning:
/// no arm can be there.
fn warn_outside_limits(opts: &KinOptions, q: &JointVector, what: &str) -> Result<()> {
    if let Err(e) = robot(opts)?.within_limits(*q, what) {
        errln!("urdraw: warning: {e} (answered all the same)");
    }
    Ok(())
}

fn robot(opts: &KinOptions) -> Result<Robot> {
    Robot::resolve(
        &opts.model,
        opts.model_file.as_deref(),
        opts.tcp.as_deref(),
        to_rad(opts.deg),
    )
}

fn run_one(query: Query, opts: &KinOptions) -> Result<()> {
    let robot = robot(opts)?;
    let answer = evaluate(&query, &robot, opts);
    if opts.json {
        outln!("{}", answer.to_json())?;
    } else {
        // Its writes are stdout's: a closed pipe exits 141 as every other output does.
        print_text(&answer, opts).map_err(|e| match e.downcast::<std::io::Error>() {
            Ok(io) => crate::error::Stdout(io).into(),
            Err(other) => other,
        })?;
    }
    Ok(())
}

fn pose_from_16(values: &[f64; 16]) -> Result<IsometryMatrix3<f64>> {
    let m = Matrix4::from_row_slice(values);
    Ok(*Pose::<Base, Tcp>::try_from_matrix(&m, 1e-6)
        .map_err(|e| anyhow!("--pose: {e}"))?
        .isometry())
}

fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3], to_rad: f64) -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(
        Translation3::from(Vector3::from(xyz)),
        Rotation3::from_euler_angles(rpy[0] * to_rad, rpy[1] * to_rad, rpy[2] * to_rad),
    )
}

/// `urdraw fk`.
pub fn fk(args: FkArgs) -> Result<()> {
    if args.opts.batch {
        return batch(&args.opts, "fk");
    }
    let q = parse_joints(&args.q, "fk: joint angles", to_rad(args.opts.deg))?;
    warn_outside_limits(&args.opts, &q, "fk")?;
    run_one(Query::Fk { q }, &args.opts)
}

/// `urdraw ik`.
pub fn ik(args: IkArgs) -> Result<()> {
    if args.opts.batch {
        return batch(&args.opts, "ik");
    }
    let to_rad = to_rad(args.opts.deg);
    let frame_from_tcp = match (&args.pose, &args.xyz, &args.rpy) {
        (Some(p), _, _) => pose_from_16(&parse_exact::<16>(p, "--pose")?)?,
        (None, Some(xyz), Some(rpy)) => pose_from_xyz_rpy(
            parse_exact::<3>(xyz, "--xyz")?,
            parse_exact::<3>(rpy, "--rpy")?,
            to_rad,
        ),
        _ => bail!("ik needs --pose M11,...,M44 or --xyz X,Y,Z --rpy R,P,Y"),
    };
    let near = match &args.near {
        Some(text) => Some(parse_joints(std::slice::from_ref(text), "--near", to_rad)?),
        None => None,
    };
    run_one(
        Query::Ik {
            base_from_tcp: pose_in_frame_to_base(args.opts.frame, frame_from_tcp),
            near,
        },
        &args.opts,
    )
}

/// `urdraw jacobian`.
pub fn jacobian(args: JacobianArgs) -> Result<()> {
    if args.opts.batch {
        return batch(&args.opts, "jacobian");
    }
    let q = parse_joints(&args.q, "jacobian: joint angles", to_rad(args.opts.deg))?;
    warn_outside_limits(&args.opts, &q, "jacobian")?;
    run_one(
        Query::Jacobian {
            q,
            spatial: args.spatial,
        },
        &args.opts,
    )
}

fn numbers<const N: usize>(v: &Value, key: &str) -> Result<[f64; N]> {
    let arr = v
        .get(key)
        .and_then(Value::as_array)
        .ok_or_else(|| anyhow!("`{key}` must be an array of {N} numbers"))?;
    let flat: Vec<f64> = arr
        .iter()
        .flat_map(|x| match x {
            Value::Array(inner) => inner.iter().map(Value::as_f64).collect::<Vec<_>>(),
            other => vec![other.as_f64()],
        })
        .map(|x| x.ok_or_else(|| anyhow!("`{key}` holds a value that is not a number")))
        .collect::<Result<_>>()?;
    let out = <[f64; N]>::try_from(flat.as_slice())
        .map_err(|_| anyhow!("`{key}` needs {N} numbers, got {}", flat.len()))?;
    if let Some(x) = out.iter().find(|x| !x.is_finite()) {
        bail!("`{key}` holds a non-finite value {x}");
    }
    Ok(out)
}

fn parse_query(line: &str, default_cmd: &str, to_rad: f64, frame: FrameArg) -> Result<Query> {
    let v: Value = serde_json::from_str(line).context("not a JSON object")?;
    let cmd = v.get("cmd").and_then(Value::as_str).unwrap_or(default_cmd);
    // A misspelt key would silently change the answer (a body Jacobian for "spatail"):
    // every key must be one the command reads.
    let known: &[&str] = match cmd {
        "fk" => &["cmd", "q"],
        "jacobian" => &["cmd", "q", "spatial"],
        "ik" => &["cmd", "pose", "xyz", "rpy", "near"],
        _ => &["cmd"],
    };
    if let Some(map) = v.as_object()
        && let Some(key) = map.keys().find(|k| !known.contains(&k.as_str()))
    {
        bail!(
            "unknown key `{key}` for {cmd} (it reads {}; angle units come from --deg)",
            known[1..].join(", ")
        );
    }
    let joints = |key: &str| -> Result<JointVector> {
        Ok(JointVector::from(numbers::<6>(&v, key)?) * to_rad)
    };
    Ok(match cmd {
        "fk" => Query::Fk { q: joints("q")? },
        "jacobian" => Query::Jacobian {
            q: joints("q")?,
            spatial: v.get("spatial").and_then(Value::as_bool).unwrap_or(false),
        },
        "ik" => {
            let frame_from_tcp = if v.get("pose").is_some() {
                pose_from_16(&numbers::<16>(&v, "pose")?)?
            } else {
                pose_from_xyz_rpy(numbers::<3>(&v, "xyz")?, numbers::<3>(&v, "rpy")?, to_rad)
            };
            let near = if v.get("near").is_some() {
                Some(joints("near")?)
            } else {
                None
            };
            Query::Ik {
                base_from_tcp: pose_in_frame_to_base(frame, frame_from_tcp),
                near,
            }
        }
        other => bail!("unknown cmd `{other}` (fk, ik, jacobian)"),
    })
}

/// `--batch`: one JSON query per stdin line, one JSON answer per stdout line, written and
/// flushed as each line is read (so urdraw works as a co-process). A bad line — malformed,
/// or not UTF-8 — is answered with `{"error": "..."}` and the others still run; the exit
/// status is 2 if any line failed, 141 when the reader goes away.
fn batch(opts: &KinOptions, default_cmd: &str) -> Result<()> {
    let robot = robot(opts)?;
    let mut stdin = std::io::stdin().lock();
    let mut stdout = std::io::stdout().lock();
    let mut failures = 0usize;
    let mut first_failure = String::new();
    let mut bytes = Vec::new();
    for number in 1.. {
        let line = crate::lines::read_line(&mut stdin, &mut bytes).context("cannot read stdin")?;
        let answer = match (line, std::str::from_utf8(&bytes)) {
            (crate::lines::Line::End, _) => break,
            (crate::lines::Line::TooLong, _) => Err(anyhow::anyhow!(
                "longer than {} bytes: not a query",
                crate::lines::MAX_LINE_BYTES
            )),
            (_, Ok(line)) => Ok(line),
            (_, Err(e)) => Err(anyhow::anyhow!(
                "not UTF-8 (invalid byte at column {})",
                e.valid_up_to() + 1
            )),
        };
        let answer = match answer {
            // Answer line N on line N: a blank query gets a blank answer.
            Ok(line) if line.trim().is_empty() => Ok(String::new()),
            Ok(line) => parse_query(
                line.trim_end_matches(['\n', '\r']),
                default_cmd,
                to_rad(opts.deg),
                opts.frame,
            )
            .map(|q| evaluate(&q, &robot, opts).to_json()),
            Err(e) => Err(e),
        };
        let text = answer.unwrap_or_else(|e| {
            failures += 1;
            let message = format!("line {number}: {e:#}");
            if first_failure.is_empty() {
                first_failure.clone_from(&message);
            }
            serde_json::json!({ "error": message }).to_string()
        });
        writeln!(stdout, "{text}")
            .and_then(|()| stdout.flush())
            .map_err(crate::error::Stdout)?;
    }
    if failures > 0 {
        bail!("--batch: {failures} queries failed, the first at {first_failure}");
    }
    Ok(())
}
