//! Drawing sources (spline, picture, SVG, text), the board they are placed on, and
//! `urdraw paths`: planning without a robot.

use std::fs;
use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand};
use serde_json::{Value, json};
use urdraw_control::controller::{Method, StepContext};
use urdraw_control::driver::{self, DriveOptions};
use urdraw_control::plan::{self, Board, Placement, Plan, Waypoint};
use urdraw_control::safety::Safety;
use urdraw_control::task_t;
use urdraw_kin::{Base, JointVector, Point, Pose, Tcp, Vec3, fk};
use urdraw_path::drawing::{Drawing, Pipeline};
use urdraw_path::spline;

use super::draw::{RobotArgs, joints_arg, joints_for_pose, positive, robot_setup, to_rad};
use crate::args::{Robot, parse_exact, parse_numbers};
use urdraw_report::svg as svg_out;

/// Where a drawing goes on the board, and how its strokes are cleaned up.
#[derive(Args, Debug, Clone)]
pub struct BoardArgs {
    /// Taught board points in base, m: ORIGIN;X_POINT[;Y_POINT] (`X,Y,Z` each). Two points: a board
    /// in the horizontal plane, x toward X_POINT. Three: a tilted board, Y_POINT on its +y side.
    /// Default: the T's start and end pen positions.
    #[arg(
        long,
        value_name = "P;P[;P]",
        allow_hyphen_values = true,
        conflicts_with = "board_joints"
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
    /// Pen lift between strokes, mm (default 20; 50 for pictures, as the original).
    #[arg(long, allow_negative_numbers = true, value_name = "MM")]
    pub pen_up_mm: Option<f64>,
    /// Ramer–Douglas–Peucker tolerance on the board, mm (0 turns it off).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 0.2,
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
    #[command(flatten)]
    pub board: BoardArgs,
}

/// `draw svg` / `paths svg`.
#[derive(Args, Debug, Clone)]
pub struct SvgSource {
    /// The SVG file.
    pub file: PathBuf,
    /// Curve flattening tolerance on the board, mm.
    #[arg(long, default_value_t = 0.1, value_name = "MM")]
    pub tolerance_mm: f64,
    #[command(flatten)]
    pub board: BoardArgs,
}

/// `draw text` / `paths text`.
#[derive(Args, Debug, Clone)]
pub struct TextSource {
    /// The text (`\n` for a new line).
    pub text: String,
    /// A Hershey font file (.jhf).
    #[arg(long, value_name = "FILE.jhf", default_value = urdraw_path::text::DEFAULT_FONT)]
    pub font: PathBuf,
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
    /// Pen lift before and after the curve, mm.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 20.0,
        value_name = "MM"
    )]
    pub pen_up_mm: f64,
    /// Where the robot starts (default: above the first sample).
    #[arg(long, value_name = "Q1,...,Q6", allow_hyphen_values = true)]
    pub start_joints: Option<String>,
}

/// A drawing source.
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

/// A source turned into a plan.
pub struct Built {
    /// The plan.
    pub plan: Plan,
    /// Where the robot starts.
    pub q_start: JointVector,
    /// The strokes in board coordinates, m.
    pub strokes_on_board: Vec<Vec<[f64; 2]>>,
    /// Warnings about the input (printed once the preflight passes).
    pub warnings: Vec<String>,
    /// `{"drawing": {...stats}}` for summary.json.
    pub stats_json: Value,
}

fn parse_points(text: &str, what: &str) -> Result<Vec<Vec3>> {
    text.split(';')
        .map(|p| Ok(Vec3::from(parse_exact::<3>(p, what)?)))
        .collect()
}

fn placement(
    args: &BoardArgs,
    robot: &Robot,
    to_rad: f64,
    default_pen_up_mm: f64,
) -> Result<Placement> {
    let pen_at =
        |q: &JointVector| fk::base_from_tcp(&robot.model, &robot.tool0_from_tcp, q).translation();
    let points: Vec<Vec3> = match (&args.board, &args.board_joints) {
        (Some(text), _) => parse_points(text, "--board")?,
        (None, Some(text)) => text
            .split(';')
            .map(|q| Ok(pen_at(&joints_arg(q, "--board-joints", to_rad, robot)?)))
            .collect::<Result<_>>()?,
        (None, None) => vec![
            pen_at(&task_t::default_start_joints()),
            pen_at(&task_t::default_end_joints()),
        ],
    };
    let board = match points.as_slice() {
        [o, x] => plan::board_from_points(o, x, None)?,
        [o, x, y] => plan::board_from_points(o, x, Some(y))?,
        _ => bail!("--board needs 2 or 3 points, got {}", points.len()),
    };
    let pen_rotation = match &args.pen_joints {
        Some(text) => {
            let q = joints_arg(text, "--pen-joints", to_rad, robot)?;
            *fk::base_from_tcp(&robot.model, &robot.tool0_from_tcp, &q).rotation()
        }
        None => plan::pen_down_rotation(&board),
    };
    let pen_up_m = positive(args.pen_up_mm.unwrap_or(default_pen_up_mm), "--pen-up-mm")? * 1e-3;
    Ok(Placement {
        board,
        pen_rotation,
        pen_up_m,
    })
}

fn start_joints(
    text: Option<&String>,
    robot: &Robot,
    safety: &Safety,
    to_rad: f64,
    above: &Pose<Base, Tcp>,
) -> Result<JointVector> {
    match text {
        Some(t) => joints_arg(t, "--start-joints", to_rad, robot),
        None => joints_for_pose(
            robot,
            safety,
            above,
            &task_t::default_start_joints(),
            "start",
        ),
    }
}

fn pipeline(args: &BoardArgs, flip_y: bool) -> Result<Pipeline> {
    let size = parse_exact::<2>(&args.size_mm, "--size-mm")?;
    let size_m = [
        positive(size[0], "--size-mm width")? * 1e-3,
        positive(size[1], "--size-mm height")? * 1e-3,
    ];
    let nonneg = |v: f64, what: &str| -> Result<f64> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            bail!("{what} must be a non-negative number, got {v}")
        }
    };
    if args.every == 0 {
        bail!("--every must be at least 1");
    }
    Ok(Pipeline {
        size_m,
        margin_m: nonneg(args.margin_mm, "--margin-mm")? * 1e-3,
        flip_y,
        simplify_m: nonneg(args.simplify_mm, "--simplify-mm")? * 1e-3,
        merge_gap_m: nonneg(args.merge_mm, "--merge-mm")? * 1e-3,
        every: args.every,
        ..Pipeline::default()
    })
}

/// Turns a source into a plan on the board.
pub fn build(source: &Source, robot: &Robot, safety: &Safety, to_rad: f64) -> Result<Built> {
    // The text font's capital height (font units), for --height-mm.
    let mut cap_height = None;
    let (strokes_src, board_args, flip_y, default_pen_up_mm): (
        Vec<Vec<[f64; 2]>>,
        &BoardArgs,
        bool,
        f64,
    ) = match source {
        Source::Spline(s) => return build_spline(s, robot, safety, to_rad),
        Source::Image(s) => {
            let gray = urdraw_path::picture::load_gray(&s.file)?;
            let canny = parse_exact::<2>(&s.canny, "--canny")?;
            let options = urdraw_path::picture::PictureOptions {
                threshold: s.threshold,
                canny_low: canny[0] as f32,
                canny_high: canny[1] as f32,
            };
            (
                urdraw_path::picture::strokes(&gray, &options)?,
                &s.board,
                true,
                50.0,
            )
        }
        Source::Svg(s) => {
            let tol_mm = positive(s.tolerance_mm, "--tolerance-mm")?;
            // Flatten in user units at a tolerance that maps to tol_mm once fitted: find the
            // fit scale from a coarse pass, then flatten again.
            let pipe = pipeline(&s.board, true)?;
            let strokes = urdraw_path::svg::load_fitted(&s.file, &pipe, tol_mm * 1e-3)?;
            (strokes, &s.board, true, 20.0)
        }
        Source::Text(s) => {
            let font = urdraw_path::text::Font::load(&s.font)?;
            cap_height = Some(font.cap_height()?);
            (
                font.layout(&s.text.replace("\\n", "\n"))?,
                &s.board,
                true,
                20.0,
            )
        }
    };
    if strokes_src.is_empty() {
        bail!("the {} gives nothing to draw", source.task_name());
    }
    let placement = placement(board_args, robot, to_rad, default_pen_up_mm)?;
    let above_origin = placement.pose_at([0.0, 0.0], placement.pen_up_m);
    let q_start = start_joints(
        board_args.start_joints.as_ref(),
        robot,
        safety,
        to_rad,
        &above_origin,
    )?;
    let start_pose = fk::base_from_tcp(&robot.model, &robot.tool0_from_tcp, &q_start);
    let start_on_board = placement.board.to_board(&start_pose.origin()).coords;
    let mut pipe = pipeline(board_args, flip_y)?;
    pipe.origin_m = [start_on_board.x, start_on_board.y];
    let source_drawing = Drawing::new(strokes_src);
    if let (Source::Text(s), Some(cap)) = (source, cap_height)
        && let Some(mm) = s.height_mm
    {
        pipe = pipe.with_cap_height(cap, positive(mm, "--height-mm")? * 1e-3);
    }
    let height_mm = match source {
        Source::Text(s) => s.height_mm,
        _ => None,
    };
    let drawing = pipe.run(&source_drawing).map_err(|e| match (e, height_mm) {
        (urdraw_path::drawing::FitError::TooLarge { drawing_m, room_m }, Some(mm)) => anyhow!(
            "--height-mm {mm}: the text is {:.1} x {:.1} mm, over the {:.1} x {:.1} mm inside the board's margins (--size-mm, --margin-mm)",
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
    let plan = plan::from_strokes(&placement, &drawing.strokes, &start_pose);
    let stats = drawing.stats(Some(pipe.origin_m));
    Ok(Built {
        plan,
        q_start,
        stats_json: json!({"drawing": stats_json(&stats)}),
        strokes_on_board: drawing.strokes,
        warnings: Vec::new(),
    })
}

fn stats_json(s: &urdraw_path::drawing::Stats) -> Value {
    json!({
        "strokes": s.strokes,
        "points": s.points,
        "pen_down_length_m": s.pen_down_length,
        "pen_up_length_m": s.pen_up_length,
    })
}

fn read_lines(path: &PathBuf) -> Result<Vec<(usize, String)>> {
    let text =
        fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim().to_string()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
        .collect())
}

fn build_spline(s: &SplineSource, robot: &Robot, safety: &Safety, to_rad: f64) -> Result<Built> {
    let default_down = *fk::base_from_tcp(
        &robot.model,
        &robot.tool0_from_tcp,
        &task_t::default_start_joints(),
    )
    .rotation();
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
                    let q = joints_arg(
                        &text,
                        &format!("{}, line {line}", path.display()),
                        to_rad,
                        robot,
                    )?;
                    let pose = fk::base_from_tcp(&robot.model, &robot.tool0_from_tcp, &q);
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
    let curve: Box<dyn spline::Curve> = if s.through {
        Box::new(spline::interpolating(&control)?)
    } else {
        Box::new(spline::bspline_clamped(&control)?)
    };
    let count = match s.spacing {
        Some(mm) => {
            let length = spline::arc_length(curve.as_ref(), 0.0, 1.0);
            ((length / (positive(mm, "--spacing")? * 1e-3)).round() as usize + 1).max(2)
        }
        None => {
            if s.samples < 2 {
                bail!("--samples must be at least 2, got {}", s.samples);
            }
            s.samples
        }
    };
    let samples = spline::sample_by_arc_length(curve.as_ref(), count);
    let lift = positive(s.pen_up_mm, "--pen-up-mm")? * 1e-3;
    let first = Vec3::from(samples[0]);
    let board = Board::horizontal(first.z);
    let normal = Vec3::z();
    let pose = |p: Vec3| Pose::<Base, Tcp>::from_parts(p, rotation);
    let above_first = pose(first + normal * lift);
    let q_start = start_joints(s.start_joints.as_ref(), robot, safety, to_rad, &above_first)?;
    let start_pose = fk::base_from_tcp(&robot.model, &robot.tool0_from_tcp, &q_start);
    let mut waypoints = vec![
        Waypoint {
            name: "start".into(),
            base_from_tcp: start_pose,
            on_board: false,
        },
        Waypoint {
            name: "spline above".into(),
            base_from_tcp: above_first,
            on_board: false,
        },
    ];
    for (k, p) in samples.iter().enumerate() {
        waypoints.push(Waypoint {
            name: format!("sample {}", k + 1),
            base_from_tcp: pose(Vec3::from(*p)),
            on_board: true,
        });
    }
    let last = Vec3::from(samples[samples.len() - 1]);
    waypoints.push(Waypoint {
        name: "end above".into(),
        base_from_tcp: pose(last + normal * lift),
        on_board: false,
    });
    let on_board: Vec<[f64; 2]> = samples
        .iter()
        .map(|p| {
            let b = board.to_board(&Point::<Base>::xyz(p[0], p[1], p[2])).coords;
            [b.x, b.y]
        })
        .collect();
    let stats = Drawing::new(vec![on_board.clone()]).stats(None);
    Ok(Built {
        plan: Plan { waypoints, board },
        q_start,
        strokes_on_board: vec![on_board],
        warnings,
        stats_json: json!({
            "drawing": stats_json(&stats),
            "spline": {
                "kind": if s.through { "interpolating" } else { "bspline" },
                "control_points": control,
                "samples_m": samples,
            },
        }),
    })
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

/// `urdraw paths ...`: plans, prints vpype-style statistics, writes SVG/JSON. The drawing time
/// is estimated by the preflight's IK walk under the joint and pen speed limits.
pub fn paths(args: PathsArgs) -> Result<()> {
    let (source, out) = match args.source {
        PathsSource::Image { source, out } => (Source::Image(source), out),
        PathsSource::Svg { source, out } => (Source::Svg(source), out),
        PathsSource::Text { source, out } => (Source::Text(source), out),
        PathsSource::Spline { source, out } => (Source::Spline(source), out),
    };
    let (robot, safety) = robot_setup(&out.robot)?;
    let built = build(&source, &robot, &safety, to_rad(out.robot.deg))?;
    for w in &built.warnings {
        eprintln!("urdraw: warning: {w}");
    }
    let ctx = StepContext {
        model: &robot.model,
        tool0_from_tcp: &robot.tool0_from_tcp,
        safety: &safety,
    };
    let mut options = DriveOptions::new(Method::Ik);
    options.speed_limit_rad_per_s = [out.robot.speed_limit; 6];
    options.tcp_speed_limit_m_per_s = out.robot.tcp_speed_limit;
    let preflight = driver::preflight(&ctx, &built.plan, &options, &built.q_start);
    let (pen_down, pen_up) = driver::planned_lengths_m(&built.plan, &options.interpolation);
    let drawing = &built.stats_json["drawing"];
    println!("strokes:            {}", drawing["strokes"]);
    println!("points:             {}", drawing["points"]);
    println!(
        "pen-down length:    {:.4} m",
        drawing["pen_down_length_m"].as_f64().unwrap_or(0.0)
    );
    println!(
        "pen-up length:      {:.4} m (on the board, from the start point and between strokes)",
        drawing["pen_up_length_m"].as_f64().unwrap_or(0.0)
    );
    println!(
        "pen travel:         {:.4} m down, {:.4} m up (with lifts and lowering)",
        pen_down, pen_up
    );
    let preflight_json = match &preflight {
        Ok(r) => {
            println!(
                "est. drawing time:  {:.1} s (IK moves at {} rad/s, pen at most {} m/s)",
                r.duration_secs, out.robot.speed_limit, out.robot.tcp_speed_limit
            );
            json!({"ok": true, "estimated_duration_s": r.duration_secs, "min_abs_det_jb": r.min_abs_det_jb})
        }
        Err(e) => {
            eprintln!("urdraw: warning: {e}");
            json!({"ok": false, "error": e.to_string(), "waypoint": e.waypoint})
        }
    };
    if let Some(path) = &out.svg {
        let mm = |s: &Vec<[f64; 2]>| -> Vec<[f64; 2]> {
            s.iter().map(|p| [p[0] * 1e3, p[1] * 1e3]).collect()
        };
        let strokes: Vec<Vec<[f64; 2]>> = built.strokes_on_board.iter().map(mm).collect();
        let mut travel = Vec::new();
        for w in strokes.windows(2) {
            if let (Some(a), Some(b)) = (w[0].last(), w[1].first()) {
                travel.push(vec![*a, *b]);
            }
        }
        let doc = svg_out::document(
            "urdraw paths: planned strokes (board mm, y up), pen-up moves dashed",
            &[
                svg_out::Layer::planned(&strokes),
                svg_out::Layer::travel(&travel),
            ],
        );
        fs::write(path, doc).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = &out.json {
        let board = &built.plan.board.base_from_board;
        let r = board.rotation_matrix();
        let mut stats = drawing.clone();
        if let (Some(map), Ok(report)) = (stats.as_object_mut(), &preflight) {
            map.insert("estimated_duration_s".into(), json!(report.duration_secs));
        }
        let mut doc = json!({
            "task": source.task_name(),
            "model": robot.model.name(),
            "board": {
                "origin_m": board.translation().as_slice(),
                "x_axis": r.column(0).iter().copied().collect::<Vec<_>>(),
                "y_axis": r.column(1).iter().copied().collect::<Vec<_>>(),
                "normal": r.column(2).iter().copied().collect::<Vec<_>>(),
            },
            "stats": stats,
            "preflight": preflight_json,
            "strokes_m": built.strokes_on_board,
        });
        if let (Some(map), Some(extra)) = (doc.as_object_mut(), built.stats_json.get("spline")) {
            map.insert("spline".into(), extra.clone());
        }
        fs::write(path, format!("{doc:#}\n"))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
