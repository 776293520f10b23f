//! `urdraw fk | ik | jacobian`, one-shot or `--batch` (one JSON query per stdin line).

use std::io::{BufRead, Write};

use anyhow::{Context, Result, anyhow, bail};
use nalgebra::{Matrix4, Rotation3, Vector3};
use serde_json::{Value, json};
use urdraw_kin::frame::{base_link_from_base, table_from_base};
use urdraw_kin::jacobian::{self, fk_with_body_jacobian};
use urdraw_kin::se3::{adjoint, rotation_log};
use urdraw_kin::{Base, JointVector, Pose, Tcp, fk, ik};

use crate::args::{
    FkArgs, FrameArg, IkArgs, JacobianArgs, KinOptions, Robot, parse_exact, parse_joints,
};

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
fn frame_from_base(frame: FrameArg) -> nalgebra::IsometryMatrix3<f64> {
    match frame {
        FrameArg::Base => nalgebra::IsometryMatrix3::identity(),
        FrameArg::BaseLink => *base_link_from_base().isometry(),
        FrameArg::Table => *table_from_base().isometry(),
    }
}

fn pose_in_frame_to_base(
    frame: FrameArg,
    frame_from_tcp: nalgebra::IsometryMatrix3<f64>,
) -> Pose<Base, Tcp> {
    Pose::from_isometry(frame_from_base(frame).inverse() * frame_from_tcp)
}

/// A matrix as JSON rows.
pub(crate) fn rows<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Value {
    Value::Array(
        (0..R)
            .map(|r| Value::Array((0..C).map(|c| json!(m[(r, c)])).collect()))
            .collect(),
    )
}

fn joints_json(q: &JointVector, from_rad: f64) -> Value {
    json!(q.iter().map(|v| v * from_rad).collect::<Vec<_>>())
}

fn evaluate(query: &Query, robot: &Robot, opts: &KinOptions) -> Result<Value> {
    let from_rad = 1.0 / opts.to_rad();
    let unit = if opts.deg { "deg" } else { "rad" };
    let model = &robot.model;
    Ok(match query {
        Query::Fk { q } => {
            let base_from_tcp = fk::base_from_tcp(model, &robot.tool0_from_tcp, q);
            let pose = frame_from_base(opts.frame) * base_from_tcp.isometry();
            let rpy = pose.rotation.euler_angles();
            json!({
                "model": model.name(),
                "frame": opts.frame.name(),
                "tcp": robot.tcp_name,
                "angle_unit": unit,
                "q": joints_json(q, from_rad),
                "pose": rows(&pose.to_homogeneous()),
                "xyz_m": [pose.translation.x, pose.translation.y, pose.translation.z],
                "rpy": [rpy.0 * from_rad, rpy.1 * from_rad, rpy.2 * from_rad],
                "rotation_vector": (rotation_log(&pose.rotation) * from_rad).as_slice(),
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
            let mut selected = Value::Null;
            if let Some(current) = near {
                match ik::select_nearest(&solutions, current, model.limits(), |_| true) {
                    Some((q, branch)) => {
                        let name = branch.to_string();
                        list.retain(|(_, b)| *b != name);
                        list.insert(0, (q, name));
                        selected = json!(0);
                    }
                    None => selected = Value::Null,
                }
            }
            let solutions: Vec<Value> = list
                .iter()
                .map(|(q, branch)| {
                    json!({
                        "q": joints_json(q, from_rad),
                        "branch": branch,
                        "det_jb": jacobian::det_body_jacobian(model, q),
                    })
                })
                .collect();
            json!({
                "model": model.name(),
                "frame": opts.frame.name(),
                "tcp": robot.tcp_name,
                "angle_unit": unit,
                "reachable": !solutions.is_empty(),
                "selected": selected,
                "solutions": solutions,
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
            json!({
                "kind": kind,
                "model": model.name(),
                "tcp": robot.tcp_name,
                "frame": if *spatial { opts.frame.name() } else { "tcp" },
                "q": joints_json(q, from_rad),
                "angle_unit": unit,
                "rows": ["vx", "vy", "vz", "wx", "wy", "wz"],
                "jacobian": rows(&j),
                "det": jb.det(),
                "manipulability": jb.manipulability(),
                "sigma_min": jb.sigma_min(),
            })
        }
    })
}

fn print_text(query: &Query, answer: &Value, opts: &KinOptions) -> Result<()> {
    let unit = if opts.deg { "deg" } else { "rad" };
    let mut out = std::io::stdout().lock();
    let nums = |v: &Value| -> String {
        v.as_array()
            .map(|a| {
                a.iter()
                    .map(|x| format!("{:>12.6}", x.as_f64().unwrap_or(f64::NAN)))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .unwrap_or_default()
    };
    match query {
        Query::Fk { .. } => {
            writeln!(
                out,
                "model {}  tcp {}  frame {}",
                answer["model"].as_str().unwrap_or(""),
                answer["tcp"].as_str().unwrap_or(""),
                answer["frame"].as_str().unwrap_or("")
            )?;
            writeln!(out, "pose ({}_from_tcp):", opts.frame.name())?;
            for row in answer["pose"].as_array().into_iter().flatten() {
                writeln!(out, "  {}", nums(row))?;
            }
            writeln!(out, "xyz (m):             {}", nums(&answer["xyz_m"]))?;
            writeln!(out, "rpy ({unit}):           {}", nums(&answer["rpy"]))?;
            writeln!(
                out,
                "rotation vector ({unit}): {}",
                nums(&answer["rotation_vector"])
            )?;
        }
        Query::Ik { .. } => {
            let solutions = answer["solutions"].as_array().cloned().unwrap_or_default();
            if solutions.is_empty() {
                writeln!(out, "unreachable: no IK solution for this pose")?;
            }
            for (i, s) in solutions.iter().enumerate() {
                let mark = if answer["selected"] == json!(i) {
                    " (nearest)"
                } else {
                    ""
                };
                writeln!(
                    out,
                    "{}  {}  det_jb {:>10.3e}  {}{mark}",
                    i + 1,
                    nums(&s["q"]),
                    s["det_jb"].as_f64().unwrap_or(f64::NAN),
                    s["branch"].as_str().unwrap_or("")
                )?;
            }
        }
        Query::Jacobian { .. } => {
            writeln!(
                out,
                "{} Jacobian (rows vx vy vz wx wy wz; twists in {})",
                answer["kind"].as_str().unwrap_or(""),
                answer["frame"].as_str().unwrap_or("")
            )?;
            for row in answer["jacobian"].as_array().into_iter().flatten() {
                writeln!(out, "  {}", nums(row))?;
            }
            writeln!(
                out,
                "det {:.6e}  manipulability {:.6e}  sigma_min {:.6e}",
                answer["det"].as_f64().unwrap_or(f64::NAN),
                answer["manipulability"].as_f64().unwrap_or(f64::NAN),
                answer["sigma_min"].as_f64().unwrap_or(f64::NAN)
            )?;
        }
    }
    Ok(())
}

fn run_one(query: Query, opts: &KinOptions) -> Result<()> {
    let robot = opts.robot()?;
    let answer = evaluate(&query, &robot, opts)?;
    if opts.json {
        println!("{answer}");
    } else {
        print_text(&query, &answer, opts)?;
    }
    Ok(())
}

fn pose_from_16(values: &[f64; 16]) -> Result<nalgebra::IsometryMatrix3<f64>> {
    let m = Matrix4::from_row_slice(values);
    Ok(*Pose::<Base, Tcp>::try_from_matrix(&m, 1e-6)
        .map_err(|e| anyhow!("--pose: {e}"))?
        .isometry())
}

fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3], to_rad: f64) -> nalgebra::IsometryMatrix3<f64> {
    nalgebra::IsometryMatrix3::from_parts(
        nalgebra::Translation3::from(Vector3::from(xyz)),
        Rotation3::from_euler_angles(rpy[0] * to_rad, rpy[1] * to_rad, rpy[2] * to_rad),
    )
}

/// `urdraw fk`.
pub fn fk(args: FkArgs) -> Result<()> {
    if args.opts.batch {
        return batch(&args.opts, "fk");
    }
    let q = parse_joints(&args.q, "fk: joint angles", args.opts.to_rad())?;
    run_one(Query::Fk { q }, &args.opts)
}

/// `urdraw ik`.
pub fn ik(args: IkArgs) -> Result<()> {
    if args.opts.batch {
        return batch(&args.opts, "ik");
    }
    let to_rad = args.opts.to_rad();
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
    let q = parse_joints(&args.q, "jacobian: joint angles", args.opts.to_rad())?;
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

/// `--batch`: one JSON query per stdin line, one JSON answer per stdout line. A bad line is
/// answered with `{"error": "..."}` and the others still run; the exit status is 2 if any
/// line failed.
fn batch(opts: &KinOptions, default_cmd: &str) -> Result<()> {
    let robot = opts.robot()?;
    let stdin = std::io::stdin().lock();
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let mut failures = 0usize;
    let mut first_failure = String::new();
    for (index, line) in stdin.lines().enumerate() {
        let line = line.context("cannot read stdin")?;
        // Answer line N on line N: a blank query gets a blank answer.
        let text = if line.trim().is_empty() {
            String::new()
        } else {
            let answer = parse_query(&line, default_cmd, opts.to_rad(), opts.frame)
                .and_then(|q| evaluate(&q, &robot, opts));
            match answer {
                Ok(v) => v.to_string(),
                Err(e) => {
                    failures += 1;
                    if first_failure.is_empty() {
                        first_failure = format!("line {}: {e:#}", index + 1);
                    }
                    json!({ "error": format!("line {}: {e:#}", index + 1) }).to_string()
                }
            }
        };
        match writeln!(out, "{text}") {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(()), // reader gone
            other => other?,
        }
    }
    match out.flush() {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(()),
        other => other?,
    }
    if failures > 0 {
        bail!("--batch: {failures} queries failed, the first at {first_failure}");
    }
    Ok(())
}
