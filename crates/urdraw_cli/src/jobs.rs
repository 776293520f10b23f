//! What to draw, from the arguments: the T between two taught poses, or a drawing source
//! (spline, picture, SVG, text) placed on a board — as a plan and a start configuration.
//! The geometry is the libraries' (`task_t`, `plan`, `select`, `urdraw_path`); this module
//! reads files and arguments into their inputs.

use std::path::Path;

use anyhow::{Result, anyhow, bail};
use urdraw_control::controller;
use urdraw_control::controller::ControlError;
use urdraw_control::drawing::{self, DrawingError};
use urdraw_control::plan::{HeightMap, Placement, Plan, SampledCurve};
use urdraw_control::task_t;
use urdraw_kin::{Base, JointVector, Pose, Tcp, Vec3, fk};
use urdraw_path::drawing::{Drawing, FitError, Pipeline};
use urdraw_path::spline;
use urdraw_record::{DrawingStats, SplineRecord};

use crate::args::{BoardArgs, DrawTArgs, Source, SplineSource};
use crate::config::{
    RobotConfig, counted, parse_exact, parse_numbers, parse_points, parse_pose, ranged,
};
use crate::error::TaskFailure;

/// A plan and where the robot starts it.
pub struct Job {
    /// `t`, `spline`, `image`, `svg`, `text`.
    pub task: &'static str,
    /// The plan.
    pub plan: Plan,
    /// Where the robot starts, rad.
    pub q_start: JointVector,
    /// The planned strokes on the board (x, y), m, for drawings; `None` for the T.
    pub strokes_on_board: Option<Vec<Vec<[f64; 2]>>>,
    /// Drawing statistics (drawings).
    pub drawing: Option<DrawingStats>,
    /// The spline's control points and samples.
    pub spline: Option<SplineRecord>,
    /// Warnings about the input, printed once the preflight passes (a run that cannot start
    /// gets its one-line error alone).
    pub warnings: Vec<String>,
    /// An SVG's pens and what each draws (empty for other sources).
    pub pens: Vec<urdraw_record::PenRecord>,
    /// Each planned stroke's pen, an index into `pens` (empty without pens).
    pub stroke_pens: Vec<usize>,
}

/// The joints for a taught pose `name`: the safe IK solution nearest `near` (or the nearest
/// of all when none is safe, so that the preflight names the violation).
fn taught_joints(
    robot: &RobotConfig,
    pose: &Pose<Base, Tcp>,
    near: &JointVector,
    name: &str,
    det_threshold: f64,
) -> Result<JointVector> {
    controller::taught_joints(&robot.ctx(), pose, near, det_threshold)
        .map_err(|e| no_joints(name, pose, &e))
}

/// Why taught pose `name` has no joints, as the user reads it.
fn no_joints(name: &str, pose: &Pose<Base, Tcp>, e: &ControlError) -> anyhow::Error {
    no_joints_at(name, &pose.translation(), e)
}

/// [`no_joints`] for the pen sought at `p` (m in base).
fn no_joints_at(name: &str, p: &Vec3, e: &ControlError) -> anyhow::Error {
    let message = match e {
        ControlError::Unreachable => format!(
            "waypoint {name}: unreachable taught pose at ({:.4}, {:.4}, {:.4}) m in base",
            p.x, p.y, p.z
        ),
        _ => format!("waypoint {name}: no IK solution within the joint limits"),
    };
    TaskFailure(message).into()
}

/// The T of SPEC §6 between the taught start and end (joints, poses, a `teach` file, or the
/// built-in UR5 teaching).
pub fn t(args: &DrawTArgs, robot: &RobotConfig, det_threshold: f64) -> Result<Job> {
    let model = &robot.robot.model;
    let tcp = &robot.robot.tool0_from_tcp;
    let pen_at = |q: &JointVector| fk::base_from_tcp(model, tcp, q);
    let default_start = task_t::default_start_joints();
    let (start_joints, end_joints) = match &args.taught {
        Some(path) => (
            Some(
                robot
                    .robot
                    .within_limits(crate::taught::read_taught(path, "start")?, "--taught start")?,
            ),
            Some(
                robot
                    .robot
                    .within_limits(crate::taught::read_taught(path, "end")?, "--taught end")?,
            ),
        ),
        None => (
            args.start_joints
                .as_deref()
                .map(|t| robot.joints(t, "--start-joints"))
                .transpose()?,
            args.end_joints
                .as_deref()
                .map(|t| robot.joints(t, "--end-joints"))
                .transpose()?,
        ),
    };
    let (q_start, g_start) = match (start_joints, &args.start_pose) {
        (Some(q), _) => (q, pen_at(&q)),
        (None, Some(text)) => {
            let pose = parse_pose(text, "--start-pose", robot.to_rad)?;
            (
                taught_joints(robot, &pose, &default_start, "start", det_threshold)?,
                pose,
            )
        }
        (None, None) => (default_start, pen_at(&default_start)),
    };
    let g_end = match (end_joints, &args.end_pose) {
        (Some(q), _) => pen_at(&q),
        (None, Some(text)) => {
            let pose = parse_pose(text, "--end-pose", robot.to_rad)?;
            taught_joints(robot, &pose, &q_start, "end", det_threshold)?;
            pose
        }
        (None, None) => pen_at(&task_t::default_end_joints()),
    };
    let lift_m = ranged(args.lift_mm, "--lift-mm", 0.1, 500.0, "mm")? * 1e-3;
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
    Ok(Job {
        task: "t",
        plan,
        q_start,
        strokes_on_board: None,
        drawing: None,
        spline: None,
        warnings,
        pens: Vec::new(),
        stroke_pens: Vec::new(),
    })
}

/// A board file of `urdraw calibrate board` (`--board FILE.toml`): its touched surface,
/// the pen pressed `press_m` into it.
fn board_file(path: &str, press_m: f64) -> Result<(urdraw_robot::Board, Option<HeightMap>)> {
    let path = std::path::Path::new(path);
    let text = crate::files::read_to_string(path)?;
    let record = urdraw_record::board_file::CalibrationRecord::from_toml(&text, path)?;
    Ok(record.board(press_m))
}

fn placement(args: &BoardArgs, robot: &RobotConfig, press_m: f64) -> Result<Placement> {
    let model = &robot.robot.model;
    let tcp = &robot.robot.tool0_from_tcp;
    let pen_up_m = ranged(args.pen_up_mm, "--pen-up-mm", 0.1, 500.0, "mm")? * 1e-3;
    if let Some(path) = args.board.as_deref().filter(|b| is_board_file(b)) {
        if args.pen_joints.is_some() {
            bail!(
                "--pen-joints cannot be combined with a board file: the pen is held along its normal"
            );
        }
        let (board, height_map) = board_file(path, press_m)?;
        return Ok(Placement {
            pen_rotation: urdraw_control::plan::pen_down_rotation(&board),
            board,
            pen_up_m,
            height_map,
        });
    }
    let points = board_points(args.board.as_deref(), args.board_joints.as_deref(), robot)?;
    let pen_rotation = match &args.pen_joints {
        Some(text) => {
            let q = robot.joints(text, "--pen-joints")?;
            Some(*fk::base_from_tcp(model, tcp, &q).rotation())
        }
        None => None,
    };
    Ok(drawing::placement(&points, pen_rotation, pen_up_m)?)
}

/// The board points of `--board` or `--board-joints` (the pen tip at each), or the default
/// board's: 2 or 3 points in `base`, m.
pub fn board_points(
    board: Option<&str>,
    board_joints: Option<&str>,
    robot: &RobotConfig,
) -> Result<Vec<Vec3>> {
    let model = &robot.robot.model;
    let tcp = &robot.robot.tool0_from_tcp;
    let pen_at = |q: &JointVector| fk::base_from_tcp(model, tcp, q).translation();
    let points: Vec<Vec3> = match (board, board_joints) {
        (Some(text), _) => parse_points(text, "--board")?,
        (None, Some(text)) => text
            .split(';')
            .map(|q| Ok(pen_at(&robot.joints(q, "--board-joints")?)))
            .collect::<Result<_>>()?,
        (None, None) => drawing::default_board_points(model, tcp).to_vec(),
    };
    if !(2..=3).contains(&points.len()) {
        bail!("--board needs 2 or 3 points, got {}", points.len());
    }
    Ok(points)
}

/// The picture's `--style` and its settings, checked.
fn picture_style(
    s: &crate::args::ImageSource,
    edges: urdraw_path::picture::PictureOptions,
) -> Result<urdraw_path::picture::Style> {
    use crate::args::PictureStyle;
    use urdraw_path::picture::Style;
    let blur_px = ranged(
        s.blur_px,
        "--blur-px",
        0.0,
        urdraw_path::tone::MAX_BLUR_PX,
        "px",
    )?;
    Ok(match s.style {
        PictureStyle::Edges => Style::Edges(edges),
        PictureStyle::Hatch => Style::Hatch {
            levels: s.levels,
            pitch_m: ranged(s.pitch_mm, "--pitch-mm", 0.01, 100.0, "mm")? * 1e-3,
            blur_px,
        },
        PictureStyle::Stipple => Style::Stipple(urdraw_path::tone::StippleOptions {
            dots: s.dots,
            blur_px,
            ..Default::default()
        }),
    })
}

/// Whether `--board`'s value names a board file (`….toml`) rather than points.
pub fn is_board_file(text: &str) -> bool {
    text.to_ascii_lowercase().ends_with(".toml")
}

fn pipeline(args: &BoardArgs, flip_y: bool) -> Result<Pipeline> {
    let size = parse_exact::<2>(&args.size_mm, "--size-mm")?;
    // A UR's reach is under 1.5 m: a board larger than 2 m cannot be drawn.
    let size_m = [
        ranged(size[0], "--size-mm width", 1.0, 2000.0, "mm")? * 1e-3,
        ranged(size[1], "--size-mm height", 1.0, 2000.0, "mm")? * 1e-3,
    ];
    if args.every == 0 {
        bail!("--every must be at least 1");
    }
    Ok(Pipeline {
        size_m,
        margin_m: ranged(args.margin_mm, "--margin-mm", 0.0, 1000.0, "mm")? * 1e-3,
        flip_y,
        simplify_m: ranged(args.simplify_mm, "--simplify-mm", 0.0, 100.0, "mm")? * 1e-3,
        merge_gap_m: ranged(args.merge_mm, "--merge-mm", 0.0, 100.0, "mm")? * 1e-3,
        every: args.every,
        ..Pipeline::default()
    })
}

/// A drawing source placed on its board and planned.
/// The job of a picture, SVG, text or spline source; a board file's pen-down paths press
/// `press_m` into its surface.
pub fn source(
    source: &Source,
    robot: &RobotConfig,
    det_threshold: f64,
    press_m: f64,
) -> Result<Job> {
    // An SVG's pens and each stroke's; one pen otherwise.
    let mut pens: (Vec<urdraw_path::svg::Pen>, Vec<usize>) = (Vec::new(), Vec::new());
    let (strokes_src, board_args, mut pipe, cap_height) = match source {
        Source::Spline(s) => return spline_job(s, robot, det_threshold),
        Source::Image(s) => {
            let gray = urdraw_path::picture::load_gray(&s.file, s.max_pixels)?;
            let canny = parse_exact::<2>(&s.canny, "--canny")?;
            let options = urdraw_path::picture::PictureOptions {
                threshold: s.threshold,
                canny_low: canny[0] as f32,
                smooth_px: s.smooth_px,
                canny_high: canny[1] as f32,
            };
            let style = picture_style(s, options)?;
            let (strokes, pipe) = urdraw_path::picture::styled_strokes(
                &gray,
                &style,
                &pipeline(&s.board, true)?,
                s.board.max_strokes,
                s.board.max_points.saturating_mul(10),
            )?;
            (strokes, &s.board, pipe, None)
        }
        Source::Svg(s) => {
            let tolerance_m = ranged(s.tolerance_mm, "--tolerance-mm", 1e-3, 100.0, "mm")? * 1e-3;
            let mut pipe = pipeline(&s.board, true)?;
            let limits = urdraw_path::svg::SvgLimits {
                max_segments: s.max_segments,
                max_points: s.board.max_points.saturating_mul(10),
                ..urdraw_path::svg::SvgLimits::default()
            };
            let mut loaded =
                urdraw_path::svg::load_fitted_pens(&s.file, &pipe, tolerance_m, &limits)?;
            // Only the pen asked for, placed where it is among the others.
            if let Some(name) = &s.pen {
                let (one, frame) = loaded
                    .only(name)
                    .map_err(|e| anyhow!("--pen `{name}`: {}: {e}", s.file.display()))?;
                pipe.frame = frame;
                loaded = one;
            }
            pens = (loaded.pens, loaded.pen_of);
            (loaded.strokes, &s.board, pipe, None)
        }
        Source::Text(s) => {
            let text = s.text.replace("\\n", "\n");
            counted(
                text.chars().count() as f64,
                "the text's characters",
                s.max_glyphs,
                "--max-glyphs",
            )?;
            let font = match &s.font {
                Some(path) => urdraw_path::text::Font::load(path)?,
                None => urdraw_path::text::Font::builtin(),
            };
            let strokes = font.layout(&text)?;
            let height_m = s
                .height_mm
                .map(|mm| ranged(mm, "--height-mm", 0.1, 2000.0, "mm").map(|v| v * 1e-3))
                .transpose()?;
            let cap = match height_m {
                Some(h) => Some((font.cap_height()?, h)),
                None => None,
            };
            (strokes, &s.board, pipeline(&s.board, true)?, cap)
        }
    };
    if strokes_src.is_empty() {
        bail!("the {} gives nothing to draw", source.task_name());
    }
    counted(
        strokes_src.len() as f64,
        &format!("the {}'s strokes", source.task_name()),
        board_args.max_strokes,
        "--max-strokes",
    )?;
    counted(
        strokes_src.iter().map(Vec::len).sum::<usize>() as f64,
        &format!("the {}'s points", source.task_name()),
        board_args.max_points.saturating_mul(10),
        "--max-points",
    )?;
    let placement = placement(board_args, robot, press_m)?;
    let q_start = board_args
        .start_joints
        .as_deref()
        .map(|t| robot.joints(t, "--start-joints"))
        .transpose()?;
    if let Some((cap, height_m)) = cap_height {
        pipe = pipe.with_cap_height(cap, height_m);
    }
    let pen_of = if pens.1.len() == strokes_src.len() {
        std::mem::take(&mut pens.1)
    } else {
        vec![0; strokes_src.len()]
    };
    let change_joints = match source {
        Source::Svg(s) => s.pen_change_joints.as_deref(),
        _ => None,
    };
    let change_at = change_joints
        .map(|t| robot.joints(t, "--pen-change-joints"))
        .transpose()?
        .map(|q| fk::base_from_tcp(&robot.robot.model, &robot.robot.tool0_from_tcp, &q));
    // Travel there lifts first and lowers last, from and to the hop's height: a change below
    // it would drag the pen across the board on the way.
    if let (Some(pose), Some(text)) = (&change_at, change_joints) {
        let height_m = placement.board.to_board(&pose.origin()).coords.z;
        if height_m < placement.pen_up_m {
            bail!(
                "--pen-change-joints {text}: the pen there is {:.1} mm above the board, under its hop between strokes (--pen-up-mm {:.1}): it would drag across the board on the way",
                height_m * 1e3,
                placement.pen_up_m * 1e3
            );
        }
    }
    let colours: Vec<String> = pens.0.iter().map(|p| p.colour.clone()).collect();
    let labels: Vec<String> = pens.0.iter().map(urdraw_path::svg::Pen::label).collect();
    let placed = drawing::place_pens(
        &robot.ctx(),
        &placement,
        q_start,
        &pipe,
        &Drawing::new(strokes_src),
        &drawing::Pens {
            of: &pen_of,
            colours: &colours,
            labels: &labels,
            change_at,
        },
        det_threshold,
    )
    .map_err(|e| match (e, source) {
        (
            DrawingError::Start {
                above_origin_m,
                error,
            },
            _,
        ) => no_joints_at("start", &above_origin_m, &error),
        (
            DrawingError::Fit(FitError::TooLarge { drawing_m, room_m }),
            Source::Text(t),
        ) => anyhow!(
            "--height-mm {}: the text is {:.1} x {:.1} mm, over the {:.1} x {:.1} mm inside the board's margins (--size-mm, --margin-mm)",
            t.height_mm.unwrap_or_default(),
            drawing_m[0] * 1e3,
            drawing_m[1] * 1e3,
            room_m[0] * 1e3,
            room_m[1] * 1e3
        ),
        _ => anyhow!(
            "the drawing does not fit: --size-mm {} leaves no room inside --margin-mm {}",
            board_args.size_mm,
            board_args.margin_mm
        ),
    })?;
    counted(
        placed
            .strokes_on_board_m
            .iter()
            .map(Vec::len)
            .sum::<usize>() as f64,
        &format!("the {}'s points after clean-up", source.task_name()),
        board_args.max_points,
        "--max-points",
    )?;
    let pens = pen_records(&pens.0, &placed);
    let placed_pen_of = placed.pen_of.clone();
    Ok(Job {
        task: source.task_name(),
        drawing: Some(drawing_stats(&placed.stats)),
        plan: placed.plan,
        q_start: placed.q_start,
        strokes_on_board: Some(placed.strokes_on_board_m),
        spline: None,
        warnings: Vec::new(),
        stroke_pens: if pens.is_empty() {
            Vec::new()
        } else {
            placed_pen_of
        },
        pens,
    })
}

/// What each of `pens` draws of `placed` (its strokes are pen by pen): strokes, pen-down
/// length, and pen-up travel on the board from where the pen before it ended (or the start,
/// or below the pen change before it).
fn pen_records(
    pens: &[urdraw_path::svg::Pen],
    placed: &drawing::PlacedDrawing,
) -> Vec<urdraw_record::PenRecord> {
    pens.iter()
        .enumerate()
        .map(|(k, pen)| {
            let stats = placed
                .pen_stats
                .iter()
                .find(|(p, _)| *p == k)
                .map(|(_, s)| *s)
                .unwrap_or_default();
            urdraw_record::PenRecord {
                colour: pen.colour.clone(),
                layer: pen.layer.clone(),
                strokes: stats.strokes,
                pen_down_length_m: stats.pen_down_length,
                pen_up_length_m: stats.pen_up_length,
            }
        })
        .collect()
}

fn drawing_stats(s: &urdraw_path::drawing::Stats) -> DrawingStats {
    DrawingStats {
        pen_down_length_m: s.pen_down_length,
        pen_up_length_m: s.pen_up_length,
        points: s.points,
        strokes: s.strokes,
    }
}

/// The non-blank, non-comment lines of a file, with their 1-based numbers.
fn read_lines(path: &Path) -> Result<Vec<(usize, String)>> {
    let text = crate::files::read_to_string(path)?;
    Ok(text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim().to_string()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
        .collect())
}

fn spline_job(s: &SplineSource, robot: &RobotConfig, det_threshold: f64) -> Result<Job> {
    let model = &robot.robot.model;
    let tcp = &robot.robot.tool0_from_tcp;
    let default_down = *fk::base_from_tcp(model, tcp, &task_t::default_start_joints()).rotation();
    let (control, rotation): (Vec<[f64; 3]>, nalgebra::Rotation3<f64>) =
        match (&s.points, &s.joints) {
            (Some(path), _) => {
                let mut pts = Vec::new();
                for (line, text) in read_lines(path)? {
                    let p = parse_numbers(&text, &format!("{}, line {line}", path.display()))?;
                    let p: [f64; 3] = p.as_slice().try_into().map_err(|_| {
                        anyhow!(
                            "{}, line {line}: needs X,Y,Z (3 numbers), got {}",
                            path.display(),
                            p.len()
                        )
                    })?;
                    pts.push(p);
                }
                (pts, default_down)
            }
            (None, Some(path)) => {
                let mut pts = Vec::new();
                let mut last = default_down;
                for (line, text) in read_lines(path)? {
                    let q = robot.joints(&text, &format!("{}, line {line}", path.display()))?;
                    let pose = fk::base_from_tcp(model, tcp, &q);
                    pts.push(pose.translation().into());
                    last = *pose.rotation();
                }
                // SPEC §7: the orientation of the last taught point.
                (pts, last)
            }
            (None, None) => bail!("spline needs --points FILE or --joints FILE"),
        };
    // SPEC §7's spline is a 3-D curve through the taught points; on a flat board that means
    // they should lie in one horizontal plane. Say so when they do not.
    let mut warnings = Vec::new();
    if let Some(first) = control.first() {
        let off_mm = control
            .iter()
            .map(|p| (p[2] - first[2]).abs())
            .fold(0.0, f64::max)
            * 1e3;
        if off_mm > 1.0 {
            warnings.push(format!(
                "the taught points are up to {off_mm:.1} mm above or below the first one; the spline follows them in 3-D, so on a flat board the pen would lift off or press in"
            ));
        }
    }
    let curve = spline::curve(&control, s.through)?;
    let count = match s.spacing {
        Some(mm) => {
            let spacing_m = ranged(mm, "--spacing", 0.01, 1000.0, "mm")? * 1e-3;
            counted(
                spline::samples_for_spacing(curve.as_ref(), spacing_m),
                "--spacing's samples",
                s.max_samples,
                "--max-samples",
            )?
        }
        None => {
            if s.samples < 2 {
                bail!("--samples must be at least 2, got {}", s.samples);
            }
            counted(
                s.samples as f64,
                "--samples",
                s.max_samples,
                "--max-samples",
            )?
        }
    };
    let samples_m = spline::sample_by_arc_length(curve.as_ref(), count);
    let samples: Vec<Vec3> = samples_m.iter().map(|p| Vec3::from(*p)).collect();
    let curve = SampledCurve {
        samples: &samples,
        rotation,
        lift_m: ranged(s.pen_up_mm, "--pen-up-mm", 0.1, 500.0, "mm")? * 1e-3,
    };
    let above_first = curve
        .above_first()
        .ok_or_else(|| anyhow!("the spline gives nothing to draw"))?;
    let q_start = match s.start_joints.as_deref() {
        Some(t) => robot.joints(t, "--start-joints")?,
        None => taught_joints(
            robot,
            &above_first,
            &task_t::default_start_joints(),
            "start",
            det_threshold,
        )?,
    };
    let start_pose = fk::base_from_tcp(model, tcp, &q_start);
    let on_board = curve.on_board();
    let stats = Drawing::new(vec![on_board.clone()]).stats(None);
    Ok(Job {
        task: "spline",
        plan: curve.plan(&start_pose),
        q_start,
        strokes_on_board: Some(vec![on_board]),
        drawing: Some(drawing_stats(&stats)),
        spline: Some(SplineRecord {
            control_points: control,
            kind: if s.through {
                "interpolating"
            } else {
                "bspline"
            }
            .into(),
            samples_m,
        }),
        warnings,
        pens: Vec::new(),
        stroke_pens: Vec::new(),
    })
}
