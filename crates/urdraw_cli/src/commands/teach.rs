//! `urdraw teach`: record named points the way the pendant workflow does — free-drive, move the
//! arm by hand, press Enter, read the joints — into a TOML file that `draw ... --taught` reads.

use std::io::{BufRead, Write};

use anyhow::{Context, Result, anyhow, bail};
use urdraw_robot::{Mode, RobotBackend};

use crate::args::{RobotTarget, TeachArgs};
use crate::config::RobotConfig;
use crate::error::TaskFailure;
use crate::taught::write_taught;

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
                        out!(
                            "joints of `{name}` (6 numbers, {}): ",
                            if args.robot_args.deg { "deg" } else { "rad" }
                        )?;
                        std::io::stdout().flush().map_err(crate::error::Stdout)?;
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
                .map_err(|e| TaskFailure(format!("ur://{host}: {e}")))?;
            backend
                .set_mode(Mode::FreeDrive)
                .map_err(|e| anyhow!("free-drive: {e}"))?;
            for name in &args.points {
                outln!("Move the arm to `{name}` (free-drive is on), then press Enter.")?;
                std::io::stdout().flush().map_err(crate::error::Stdout)?;
                lines
                    .next()
                    .ok_or_else(|| anyhow!("stdin closed before `{name}` was recorded"))??;
                let q = backend
                    .read_joints()
                    .map_err(|e| anyhow!("reading the joints: {e}"))?;
                outln!(
                    "`{name}`: {}",
                    q.iter()
                        .map(|v| format!("{v:.4}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                )?;
                recorded.push((name.clone(), q));
            }
            backend
                .set_mode(Mode::Program)
                .map_err(|e| anyhow!("leaving free-drive: {e}"))?;
        }
    }
    write_taught(&args.out, &recorded)?;
    outln!("wrote {} points to {}", recorded.len(), args.out.display())?;
    Ok(())
}
