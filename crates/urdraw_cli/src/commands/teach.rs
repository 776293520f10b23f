//! `urdraw teach`: record named points the way the pendant workflow does — free-drive, move the
//! arm by hand, press Enter, read the joints — into a TOML file that `draw ... --taught` reads.

use std::io::{BufRead, Write};

use anyhow::{Context, Result, anyhow, bail};
use urdraw_robot::{Mode, RobotBackend};

use crate::args::{RobotTarget, TeachArgs};
use crate::config::{RobotConfig, World};
use crate::error::TaskFailure;
use crate::taught::write_taught;

/// `urdraw teach ...`.
pub fn teach(args: TeachArgs) -> Result<()> {
    if args.points.is_empty() {
        bail!("--points needs at least one name");
    }
    let robot = RobotConfig::new(&args.robot_args)?;
    // With --surface, the simulator says how each taught pose meets the true surface.
    let world = match (&args.surface.surface, &args.robot) {
        (Some(_), RobotTarget::Sim) => Some(World::new(&args.surface, &robot)?),
        (Some(_), RobotTarget::Ur(host)) => bail!(
            "--surface models the built-in simulator's world; ur://{host} has its own (sim-server --surface)"
        ),
        (None, _) => None,
    };
    let mut recorded = Vec::new();
    match args.robot {
        RobotTarget::Sim => {
            let stdin = std::io::stdin();
            let mut lines = stdin.lock().lines();
            let from_file: Option<Vec<String>> = match &args.joints_file {
                Some(p) => Some(
                    crate::files::read_to_string(p)?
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
                if let Some(world) = &world {
                    outln!("`{name}`: {}", contact_at(world, &robot, &q))?;
                }
                recorded.push((name.clone(), q));
            }
        }
        RobotTarget::Ur(host) => {
            let mut backend = urdraw_ur_client::backend::UrBackend::connect(host, args.power_on)
                .map_err(|e| TaskFailure(format!("ur://{host}: {e}")))?;
            backend
                .set_mode(Mode::FreeDrive)
                .map_err(|e| anyhow!("free-drive: {e}"))?;
            // The arm is in free-drive until the points are taken: SIGINT or SIGTERM
            // leaves free-drive before urdraw exits. Enter is read on a thread of its own, so
            // that a signal is seen within 50 ms while waiting for it.
            crate::signals::handle().context("cannot handle SIGINT and SIGTERM")?;
            let enter = enter_presses();
            for name in &args.points {
                outln!("Move the arm to `{name}` (free-drive is on), then press Enter.")?;
                std::io::stdout().flush().map_err(crate::error::Stdout)?;
                let pressed = loop {
                    if let Some(signal) = crate::signals::received() {
                        let left = backend.set_mode(Mode::Program);
                        errln!(
                            "urdraw: {signal}: {}; nothing written",
                            match left {
                                Ok(()) => "free-drive left".to_string(),
                                Err(e) => format!("leaving free-drive failed: {e}"),
                            }
                        );
                        return Err(crate::error::Interrupted(signal).into());
                    }
                    match enter.recv_timeout(std::time::Duration::from_millis(50)) {
                        Ok(line) => break Some(line),
                        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break None,
                    }
                };
                if pressed.is_none() {
                    // Free-drive is left before the error is told.
                    let _ = backend.set_mode(Mode::Program);
                    bail!("stdin closed before `{name}` was recorded");
                }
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

/// How the pen at `q` meets `world`'s surface: its height above it, or the force it presses
/// with.
fn contact_at(world: &World, robot: &RobotConfig, q: &urdraw_kin::JointVector) -> String {
    let contact = world.contact(&world.reference);
    let tip = urdraw_kin::fk::base_from_tcp(&robot.robot.model, &robot.robot.tool0_from_tcp, q)
        .translation();
    let tip = urdraw_kin::Point::new(tip);
    let into_mm = contact.surface.penetration_m(&tip) * 1e3;
    if into_mm <= 0.0 {
        format!(
            "the pen is {:.2} mm above the surface (no contact)",
            -into_mm
        )
    } else {
        format!(
            "the pen is {into_mm:.2} mm into the surface, pressing {:.2} N{}",
            contact.force_n(&tip),
            if contact.force_n(&tip) > contact.max_force_n {
                " (over the protective stop's limit)"
            } else {
                ""
            }
        )
    }
}

/// The lines of standard input as they come, read on a thread of their own (it ends with
/// stdin, or when a line cannot be read).
fn enter_presses() -> std::sync::mpsc::Receiver<String> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}
