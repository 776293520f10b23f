//! `urdraw teach`: record named points the way the pendant workflow does — free-drive, move the
//! arm by hand, press Enter, read the joints — into a TOML file that `draw ... --taught` reads.

use std::io::{BufRead, Write};
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use urdraw_kin::JointVector;
use urdraw_robot::{Mode, RobotBackend};

use crate::args::{RobotTarget, TeachArgs};
use crate::config::RobotConfig;

fn write_taught(path: &Path, points: &[(String, JointVector)]) -> Result<()> {
    let mut text = String::from("# joints in rad, recorded by `urdraw teach`\n[points]\n");
    for (name, q) in points {
        let values: Vec<String> = q.iter().map(|v| format!("{v}")).collect();
        text.push_str(&format!("{name} = [{}]\n", values.join(", ")));
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// Reads `[points] NAME = [6 numbers]` from a file written by `urdraw teach`.
pub fn read_taught(path: &Path, name: &str) -> Result<JointVector> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let table: toml::Table = text
        .parse()
        .with_context(|| format!("{}: not TOML", path.display()))?;
    let values = table
        .get("points")
        .and_then(|p| p.get(name))
        .and_then(|v| v.as_array())
        .ok_or_else(|| anyhow!("{}: no point `{name}` under [points]", path.display()))?;
    let q: Vec<f64> = values
        .iter()
        .map(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        .collect::<Option<_>>()
        .ok_or_else(|| {
            anyhow!(
                "{}: point `{name}` holds a value that is not a number",
                path.display()
            )
        })?;
    let q: [f64; 6] = q.as_slice().try_into().map_err(|_| {
        anyhow!(
            "{}: point `{name}` needs 6 joints, has {}",
            path.display(),
            q.len()
        )
    })?;
    Ok(JointVector::from(q))
}

/// `urdraw teach ...`.
pub fn teach(args: TeachArgs) -> Result<()> {
    if args.points.is_empty() {
        bail!("--points needs at least one name");
    }
    let robot = RobotConfig::new(&args.robot_args)?;
    let stdin = std::io::stdin();
    let mut lines = stdin.lock().lines();
    let mut recorded = Vec::new();
    match args.robot {
        RobotTarget::Sim => {
            let from_file: Option<Vec<String>> = match &args.joints_file {
                Some(p) => Some(
                    std::fs::read_to_string(p)
                        .with_context(|| format!("cannot read {}", p.display()))?
                        .lines()
                        .filter(|l| !l.trim().is_empty())
                        .map(str::to_string)
                        .collect(),
                ),
                None => None,
            };
            for (k, name) in args.points.iter().enumerate() {
                let line = match &from_file {
                    Some(all) => all
                        .get(k)
                        .cloned()
                        .ok_or_else(|| anyhow!("--joints-file has no line for point `{name}`"))?,
                    None => {
                        print!(
                            "joints of `{name}` (6 numbers, {}): ",
                            if args.robot_args.deg { "deg" } else { "rad" }
                        );
                        std::io::stdout().flush()?;
                        lines
                            .next()
                            .ok_or_else(|| anyhow!("no joints given for `{name}`"))??
                    }
                };
                let q = robot.joints(&line, name)?;
                recorded.push((name.clone(), q));
            }
        }
        RobotTarget::Ur(host) => {
            let mut backend = urdraw_ur_client::backend::UrBackend::connect(host, args.power_on)
                .map_err(|e| super::TaskFailure(format!("ur://{host}: {e}")))?;
            backend
                .set_mode(Mode::FreeDrive)
                .map_err(|e| anyhow!("free-drive: {e}"))?;
            for name in &args.points {
                println!("Move the arm to `{name}` (free-drive is on), then press Enter.");
                std::io::stdout().flush()?;
                lines
                    .next()
                    .ok_or_else(|| anyhow!("stdin closed before `{name}` was recorded"))??;
                let q = backend
                    .read_joints()
                    .map_err(|e| anyhow!("reading the joints: {e}"))?;
                println!(
                    "`{name}`: {}",
                    q.iter()
                        .map(|v| format!("{v:.4}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                recorded.push((name.clone(), q));
            }
            backend
                .set_mode(Mode::Program)
                .map_err(|e| anyhow!("leaving free-drive: {e}"))?;
        }
    }
    write_taught(&args.out, &recorded)?;
    println!("wrote {} points to {}", recorded.len(), args.out.display());
    Ok(())
}
