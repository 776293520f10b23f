//! `urdraw calibrate board`: touch off the board with the pen ([`urdraw_control::calibrate`]),
//! print the fitted plane, write it as JSON (`--json`) and as a board file (`--out`).

use anyhow::{Result, bail};
use urdraw_control::calibrate::{self, ProbeOptions};
use urdraw_control::controller::Method;
use urdraw_control::{DriveOptions, drawing};
use urdraw_record::board_file::CalibrationRecord;
use urdraw_robot::sim::{SimConfig, SimRobot};
use urdraw_ur_client::backend::{DhComparison, UrBackend, compare_dh};

use crate::args::{CalibrateArgs, CalibrateBoardArgs, CalibrateWhat, RobotTarget};
use crate::config::{RobotConfig, World, parse_exact, ranged};
use crate::error::TaskFailure;
use crate::jobs;

/// `urdraw calibrate …`.
pub fn calibrate(args: CalibrateArgs) -> Result<()> {
    match args.what {
        CalibrateWhat::Board(board) => calibrate_board(&board),
    }
}

fn calibrate_board(args: &CalibrateBoardArgs) -> Result<()> {
    let robot = RobotConfig::new(&args.robot)?;
    let world = World::new(&args.surface, &robot)?;
    let size = parse_exact::<2>(&args.size_mm, "--size-mm")?;
    let probe = ProbeOptions {
        points: args.points,
        size_m: [
            ranged(size[0], "--size-mm width", 1.0, 2000.0, "mm")? * 1e-3,
            ranged(size[1], "--size-mm height", 1.0, 2000.0, "mm")? * 1e-3,
        ],
        speed_m_per_s: ranged(
            args.probe_speed_mm_s,
            "--probe-speed-mm-s",
            0.5,
            50.0,
            "mm/s",
        )? * 1e-3,
        depth_m: ranged(args.probe_depth_mm, "--probe-depth-mm", 1.0, 200.0, "mm")? * 1e-3,
        press_m: world.contact.press_m,
        pen: world.contact.pen,
    };
    if !(3..=calibrate::MAX_PROBE_POINTS).contains(&probe.points) {
        bail!(
            "--points must be within 3–{}, got {}",
            calibrate::MAX_PROBE_POINTS,
            probe.points
        );
    }
    let points = jobs::board_points(args.board.as_deref(), args.board_joints.as_deref(), &robot)?;
    // The nominal board, the pen starting above its origin as a drawing's does.
    let placement = drawing::placement(&points, None, drawing::PEN_UP_M)?;
    let mut options = DriveOptions::new(Method::Ik);
    robot.apply_limits(&mut options);
    let ctx = robot.ctx();
    let q_start = drawing::start_above_origin(&ctx, &placement, options.controller.det_threshold)?;
    let found = match &args.robot_target {
        RobotTarget::Sim => {
            let config = SimConfig {
                speed_limit_rad_per_s: options.limits.joint_speed_rad_per_s,
                tick_secs: options.tick_secs,
                contact: Some(world.contact(&placement.board)),
                ..SimConfig::default()
            };
            let mut sim = SimRobot::new(
                robot.robot.model.clone(),
                robot.robot.tool0_from_tcp,
                q_start,
                config,
            )?;
            calibrate::calibrate(&mut sim, &ctx, &options, &placement.board, &probe)
        }
        // The controller's own contact detection; the surface is the controller's world
        // (--surface and the pen options do not apply to it).
        RobotTarget::Ur(host) => {
            let mut backend = UrBackend::connect(*host, args.power_on)
                .map_err(|e| TaskFailure(format!("ur://{host}: {e}")))?;
            // The touches are the model's FK of the controller's joints: the two must agree.
            if let DhComparison::Differs { max_m, max_rad, .. } =
                compare_dh(&backend.info, &robot.robot.model)?
            {
                return Err(TaskFailure(format!(
                    "ur://{host}: the controller's D-H table differs from the {} model by {:.2} mm and {:.2e} rad: pass --model-file with yours; nothing moved",
                    robot.robot.model.name(),
                    max_m * 1e3,
                    max_rad
                ))
                .into());
            }
            calibrate::calibrate(&mut backend, &ctx, &options, &placement.board, &probe)
        }
    }
    .map_err(|e| TaskFailure(e.to_string()))?;
    let record = CalibrationRecord::new(&found);
    if let Some(path) = &args.out {
        crate::files::write(path, record.to_toml())?;
    }
    let json_to_stdout = args.json.as_deref().is_some_and(crate::files::is_std);
    if let Some(path) = &args.json {
        crate::files::write(path, format!("{}\n", record.to_json()))?;
    }
    if !json_to_stdout {
        print(&record, &probe)?;
    }
    Ok(())
}

fn print(r: &CalibrationRecord, probe: &ProbeOptions) -> Result<()> {
    let v = |a: &[f64; 3]| format!("[{:.6}, {:.6}, {:.6}]", a[0], a[1], a[2]);
    outln!(
        "board touched at {} points over {:.0} × {:.0} mm: normal {}, origin {} m",
        r.points.len(),
        probe.size_m[0] * 1e3,
        probe.size_m[1] * 1e3,
        v(&r.normal),
        v(&r.origin_m)
    )?;
    outln!(
        "against the surface the nominal board implies: tilt {:.3}°, offset {:.3} mm; flatness {:.3} mm{}",
        r.tilt_deg,
        r.offset_mm,
        r.flatness_mm,
        if r.height_map.is_some() {
            "; height map fitted"
        } else {
            ""
        }
    )?;
    for (i, p) in r.points.iter().enumerate() {
        outln!(
            "  point {} ({:.1}, {:.1}) mm: touched at {} m",
            i + 1,
            p.board_xy_mm[0],
            p.board_xy_mm[1],
            v(&p.xyz_m)
        )?;
    }
    Ok(())
}
