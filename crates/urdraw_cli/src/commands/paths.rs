//! `urdraw paths`: a drawing planned without a robot — vpype-style statistics, the estimated
//! drawing time from the trajectory a run would follow (the same planner), `--svg` and
//! `--json`.

use anyhow::{Context, Result};
use serde::Serialize;
use urdraw_control::controller::ControllerOptions;
use urdraw_control::session::Session;
use urdraw_record::{DrawingStats, Preflight, SplineRecord};

use crate::args::{PathsArgs, PathsSource, Source};
use crate::config::RobotConfig;
use crate::jobs;
use crate::output;

/// `paths --json`: the board, the statistics, the preflight and the strokes.
#[derive(Serialize)]
struct PathsDocument<'a> {
    board: BoardDocument,
    model: &'a str,
    /// An SVG's pens, in drawing order (summary.json's `pens`).
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    pens: &'a [urdraw_record::PenRecord],
    preflight: Preflight,
    #[serde(skip_serializing_if = "Option::is_none")]
    spline: Option<&'a SplineRecord>,
    /// Each stroke's pen, an index into `pens` (with pens only).
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    stroke_pens: &'a [usize],
    stats: PathsStats,
    strokes_m: &'a [Vec<[f64; 2]>],
    task: &'a str,
}

/// The board frame's origin and axes in `base`.
#[derive(Serialize)]
struct BoardDocument {
    normal: [f64; 3],
    origin_m: [f64; 3],
    x_axis: [f64; 3],
    y_axis: [f64; 3],
}

/// The drawing's statistics with the estimated drawing time.
#[derive(Serialize)]
struct PathsStats {
    #[serde(
        rename = "estimated_duration_s",
        skip_serializing_if = "Option::is_none"
    )]
    estimated_duration_secs: Option<f64>,
    #[serde(flatten)]
    drawing: DrawingStats,
}

/// `urdraw paths ...`: plans, prints vpype-style statistics, writes SVG/JSON. The drawing time
/// is the duration of the trajectory a tracked run follows, under the working limits.
pub fn paths(args: PathsArgs) -> Result<()> {
    let (source, out) = match args.source {
        PathsSource::Image { source, out } => (Source::Image(source), out),
        PathsSource::Svg { source, out } => (Source::Svg(source), out),
        PathsSource::Text { source, out } => (Source::Text(source), out),
        PathsSource::Spline { source, out } => (Source::Spline(source), out),
    };
    let robot = RobotConfig::new(&out.robot)?;
    let job = jobs::source(
        &source,
        &robot,
        ControllerOptions::default().det_threshold,
        urdraw_robot::contact::DEFAULT_PRESS_M,
    )?;
    for w in &job.warnings {
        errln!("urdraw: warning: {w}");
    }
    let options = [robot.ik_options()];
    let session = Session {
        ctx: robot.ctx(),
        plan: &job.plan,
        q_start: job.q_start,
        methods: &options,
    };
    let prepared = session.preflight();
    let time_optimal_secs = prepared
        .as_ref()
        .ok()
        .and_then(|p| p.trajectory(&options[0]))
        .map(|t| t.time_optimal_secs());
    let preflight = prepared.map(|p| p.report);
    let (pen_down, pen_up) =
        urdraw_control::plan::planned_lengths_m(&job.plan, &options[0].interpolation);
    let strokes = job.strokes_on_board.as_deref().unwrap_or_default();
    let stats = job.drawing.unwrap_or(DrawingStats {
        pen_down_length_m: 0.0,
        pen_up_length_m: 0.0,
        points: 0,
        strokes: 0,
    });
    // With `--json -` or `--svg -` standard output is the document: the figures go to stderr.
    let mut lines = vec![format!("strokes:            {}", stats.strokes)];
    lines.push(format!("points:             {}", stats.points));
    lines.push(format!(
        "pen-down length:    {:.4} m",
        stats.pen_down_length_m
    ));
    lines.push(format!(
        "pen-up length:      {:.4} m (on the board, from the start point and between strokes)",
        stats.pen_up_length_m
    ));
    lines.push(format!(
        "pen travel:         {pen_down:.4} m down, {pen_up:.4} m up (with lifts and lowering)"
    ));
    lines.extend(output::pen_lines(&job.pens));
    let preflight_record = match &preflight {
        Ok(r) => {
            lines.push(format!(
                "est. drawing time:  {:.1} s (joints at most {} rad/s and {} rad/s², pen {} m/s and {} m/s²{})",
                r.duration_secs,
                robot.limits.joint_speed_rad_per_s[0],
                robot.limits.joint_accel_rad_per_s2[0],
                robot.limits.tcp_speed_m_per_s,
                robot.limits.tcp_accel_m_per_s2,
                time_optimal_secs.map_or(String::new(), |t| format!("; time-optimal {t:.1} s"))
            ));
            Preflight {
                targets: None,
                ..Preflight::passed(r)
            }
        }
        Err(e) => {
            errln!("urdraw: warning: {e}");
            Preflight::failed(e)
        }
    };
    let document_on_stdout = [&out.json, &out.svg]
        .into_iter()
        .flatten()
        .any(|p| crate::files::is_std(p));
    for line in &lines {
        if document_on_stdout {
            errln!("{line}");
        } else {
            outln!("{line}")?;
        }
    }
    if let Some(path) = &out.svg {
        crate::files::write(path, output::paths_svg(strokes))?;
    }
    if let Some(path) = &out.json {
        let board = &job.plan.board.base_from_board;
        let r = board.rotation_matrix();
        let column = |j: usize| -> [f64; 3] { r.column(j).into_owned().into() };
        let doc = PathsDocument {
            board: BoardDocument {
                normal: column(2),
                origin_m: board.translation().into(),
                x_axis: column(0),
                y_axis: column(1),
            },
            model: robot.robot.model.name(),
            pens: &job.pens,
            preflight: preflight_record,
            spline: job.spline.as_ref(),
            stroke_pens: if job.pens.is_empty() {
                &[]
            } else {
                &job.stroke_pens
            },
            stats: PathsStats {
                estimated_duration_secs: preflight.as_ref().ok().map(|r| r.duration_secs),
                drawing: stats,
            },
            strokes_m: strokes,
            task: source.task_name(),
        };
        let text = serde_json::to_string_pretty(&doc).context("paths --json")?;
        crate::files::write(path, format!("{text}\n"))?;
    }
    Ok(())
}
