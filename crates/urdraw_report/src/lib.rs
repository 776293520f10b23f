//! Self-contained HTML reports of urdraw runs, and the SVG drawing panels in them.
//!
//! # Overview
//!
//! A report is built from what a run saves — `summary.json` (which carries the model, TCP,
//! board, safety cell and plan in its `setup` and `plan` fields) and one `run.jsonl` per method
//! — read through the run record's types, so that `urdraw_record::load` + [`render`] rebuild
//! it for any old run (`urdraw report RUN_DIR`). The
//! page needs no network: styles, data and the little script that animates the arm are
//! inline, plots are plain SVG ([`plot`]). Output is deterministic: fixed float formatting,
//! no timestamps, methods in run order.
//!
//! Contents, per method: the drawing (planned strokes, pen-up travel dashed, the ink the pen
//! left — recomputed from the recorded states), zoomable; the arm as a stick figure through
//! the joint frame origins to the pen, in top, front and side views of `base`, with the board,
//! the safety box and the goal waypoints as small frames, play/pause and a time scrubber;
//! plots of joint angles and speeds with their limits, the pose error per iteration (log
//! scale, RR and JT) for the first waypoints, `|det J_b|` and the distance to the nearest safety-box face
//! over time; tables of per-waypoint errors, totals and messages.
//!
//! # Example
//!
//! [`render_dir`] reads a run directory itself, streaming each `run.jsonl` twice (a census of
//! its states, then every series thinned as it is computed), so a report's memory does not
//! grow with the run: 18 MB for a 54-minute RR drawing of 1.6 million states. [`render`]
//! takes a run already in memory.
//!
//! ```no_run
//! let run = urdraw_record::load(std::path::Path::new("out/t"))?;
//! let html = urdraw_report::render(&run)?;
//! assert_eq!(html, urdraw_report::render_dir(std::path::Path::new("out/t"))?);
//! assert!(html.starts_with("<!DOCTYPE html>"));
//! std::fs::write("out/t/report.html", html)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Optional cargo features
//!
//! None.
//!
//! ## Limitations
//!
//! - Long runs are thinned: at most 600 animation frames and 800 points per plotted series;
//!   the waypoint table lists the first 60 waypoints of each method.

pub mod plot;
pub mod svg;

use std::fmt::Write;

use urdraw_control::safety::Safety;
use urdraw_kin::frame::table_from_base;
use urdraw_kin::jacobian::det_body_jacobian;
use urdraw_kin::{Base, DhModel, JointVector, Point, Pose, Tcp, Tool0, Vec3, fk};
use urdraw_record::{PlanWaypoint, RecordError, Run, RunEvent, RunRecord, Summary};

use crate::plot::{COLORS, HLine, Plot, Series, Thinner, escape, line_plot};

/// Why a report cannot be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// The run record cannot be read or holds an unusable value.
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// The robot and cell a run used, from summary.json's `setup`.
struct Setup {
    model: DhModel,
    tool0_from_tcp: Pose<Tool0, Tcp>,
    board: urdraw_robot::Board,
    safety: Safety,
    pen_rotation: Option<nalgebra::Rotation3<f64>>,
    /// The working limits the run was under (absent in older runs).
    limits: Option<urdraw_record::LimitsRecord>,
}

/// The summary's setup, `None` for a run older than the setup (no drawing panel, no arm).
fn setup(summary: &Summary) -> Result<Option<Setup>, ReportError> {
    let Some(s) = &summary.setup else {
        return Ok(None);
    };
    let model = s.dh_model()?;
    Ok(Some(Setup {
        tool0_from_tcp: s.tool0_from_tcp()?,
        board: s.board()?,
        safety: Safety::new(s.safety(&model)),
        pen_rotation: s.pen_rotation(),
        limits: s.limits.clone(),
        model,
    }))
}

/// One recorded state.
#[derive(Clone, Copy)]
struct State {
    t: f64,
    q: JointVector,
    /// The contact force, N, when recorded.
    f_n: Option<f64>,
    /// Whether the plan has the pen down on the leg the state is on.
    pen_down: bool,
    /// The pen in the holder (the last `pen` event's; 0 before one).
    pen: usize,
}

/// One method's recorded events, read as often as the report needs (twice): in memory, or
/// its `run.jsonl` streamed from disk, so that the report of a long run holds its thinned
/// series, not its states.
enum Source<'a> {
    Events(&'a [RunEvent]),
    File(std::path::PathBuf),
}

impl Source<'_> {
    /// Every event in order; how many there were.
    fn each(&self, f: &mut dyn FnMut(&RunEvent)) -> Result<usize, ReportError> {
        match self {
            Source::Events(events) => {
                events.iter().for_each(&mut *f);
                Ok(events.len())
            }
            Source::File(path) => Ok(urdraw_record::for_each_event(path, |e| f(&e))?),
        }
    }

    /// Every state in order, each with whether `plan` has the pen down on its leg (the
    /// waypoint events say which leg each state is on: the one to the waypoint after the last
    /// one reached).
    fn each_state(
        &self,
        plan: &[PlanWaypoint],
        f: &mut dyn FnMut(&State),
    ) -> Result<(), ReportError> {
        let index: std::collections::HashMap<&str, usize> = plan
            .iter()
            .enumerate()
            .map(|(i, w)| (w.name.as_str(), i))
            .collect();
        let on_board = |i: usize| plan.get(i).is_some_and(|w| w.on_board);
        let mut heading_to = 1usize;
        let mut pen = 0;
        self.each(&mut |e| match e {
            RunEvent::Waypoint { name, .. } => {
                if let Some(&i) = index.get(name.as_str()) {
                    heading_to = i + 1;
                }
            }
            RunEvent::Pen { pen: p, .. } => pen = *p,
            RunEvent::State { t_secs, q, f_n } => f(&State {
                t: *t_secs,
                q: JointVector::from(*q),
                f_n: *f_n,
                pen_down: on_board(heading_to - 1) && on_board(heading_to),
                pen,
            }),
            _ => {}
        })
        .map(|_| ())
    }
}

/// The legs whose per-iteration errors are plotted: the first eight with more than one
/// iteration.
const PLOTTED_LEGS: usize = 8;

/// The most iterations of one leg that are kept for its plot (more than any leg makes at the
/// default `--max-iterations`; the plot thins them to 800 points).
const MAX_LEG_ITERATIONS: usize = 100_000;

/// The first pass over a method's events: how many states (and rising pairs and triples of
/// them: the speeds' and accelerations' counts), and the per-iteration errors of the first
/// legs.
#[derive(Default)]
struct Census {
    states: usize,
    rising: usize,
    rising3: usize,
    legs: Vec<(String, Vec<(f64, f64)>)>,
}

fn census(source: &Source<'_>) -> Result<Census, ReportError> {
    let mut c = Census::default();
    let mut times: [Option<f64>; 2] = [None, None];
    let mut legs_full = false;
    let count = source.each(&mut |e| match e {
        RunEvent::State { t_secs, .. } => {
            c.states += 1;
            if let Some(b) = times[1]
                && *t_secs > b
            {
                c.rising += 1;
                if times[0].is_some_and(|a| b > a) {
                    c.rising3 += 1;
                }
            }
            times = [times[1], Some(*t_secs)];
        }
        RunEvent::Iteration { waypoint, v_m, .. } if !legs_full => match c.legs.last_mut() {
            Some((n, pts)) if n == waypoint => {
                if pts.len() < MAX_LEG_ITERATIONS {
                    pts.push((pts.len() as f64, *v_m));
                }
            }
            _ => {
                // A leg of one iteration is never plotted: it goes when the next leg starts.
                if c.legs.last().is_some_and(|(_, pts)| pts.len() < 2) {
                    c.legs.pop();
                }
                if c.legs.len() >= PLOTTED_LEGS {
                    legs_full = true;
                } else {
                    c.legs.push((waypoint.clone(), vec![(0.0, *v_m)]));
                }
            }
        },
        _ => {}
    })?;
    if count == 0
        && let Source::File(path) = source
    {
        return Err(urdraw_record::empty_log(path).into());
    }
    Ok(c)
}

/// What the report shows of one method, from the second pass over its states: the ink, the
/// arm's animation frames and the plots.
struct Digest {
    ink: Inks,
    missing: svg::Lines,
    arm: String,
    plots: String,
}

/// Indices of at most `n` items spread evenly over `len`, first and last included.
fn spread(len: usize, n: usize) -> Vec<usize> {
    if len <= n {
        return (0..len).collect();
    }
    (0..n).map(|k| k * (len - 1) / (n - 1)).collect()
}

fn board_mm(board: &urdraw_robot::Board, p: &Vec3) -> [f64; 2] {
    let b = board.to_board(&Point::<Base>::new(*p)).coords;
    [b.x * 1e3, b.y * 1e3]
}

/// The ink per pen, in the pens' order, each with its colour: board mm.
type Inks = Vec<(String, svg::Lines)>;

/// A trace of the ink (board points of states that press, by their recorded force, or
/// within 0.5 mm above the board or into it, split where the pen is lifted), each line with
/// the pen that drew it (the states' `pen`).
struct PenInk {
    trace: urdraw_robot::InkTrace,
}

impl PenInk {
    fn new(setup: &Setup) -> Self {
        Self {
            trace: urdraw_robot::InkTrace::new(setup.board, urdraw_robot::DEFAULT_INK_DISTANCE_M),
        }
    }

    fn add(&mut self, pen_tip: &Point<Base>, s: &State) {
        self.trace.set_pen(s.pen);
        self.trace.add_state(pen_tip, s.f_n);
    }

    /// The ink the pen left, in board mm, each pen's in its colour (`pens`: the summary's).
    fn finish(self, pens: &[urdraw_record::PenRecord]) -> Inks {
        // The ink is sampled at 500 Hz: keep what a 0.02 mm tolerance needs, so that a
        // 2,000-stroke picture's panels stay small.
        let (lines, line_pens) = self.trace.into_lines_and_pens();
        let lines: svg::Lines = lines
            .into_iter()
            .map(|line| {
                let mm: Vec<[f64; 2]> = line.into_iter().map(|[x, y]| [x * 1e3, y * 1e3]).collect();
                urdraw_path::drawing::rdp(&mm, 0.02)
            })
            .collect();
        svg::ink_by_pen(&lines, &line_pens, |pen| {
            pens.get(pen).map(|p| p.colour.clone())
        })
    }
}

fn plan_points(plan: &[PlanWaypoint]) -> Vec<(Vec3, bool)> {
    plan.iter()
        .map(|w| (Vec3::from(w.xyz_m), w.on_board))
        .collect()
}

/// The drawing panel of one method (its `run.jsonl` events): planned strokes, pen-up travel
/// dashed, ink.
pub fn drawing_panel(
    summary: &Summary,
    method_events: &[RunEvent],
    id: &str,
) -> Result<String, ReportError> {
    Ok(match setup(summary)? {
        Some(setup) => {
            let mut ink = PenInk::new(&setup);
            let mut missing = MissingInk::default();
            Source::Events(method_events).each_state(&summary.plan, &mut |s| {
                let pen = fk::base_from_tcp(&setup.model, &setup.tool0_from_tcp, &s.q);
                ink.add(&pen.origin(), s);
                missing.add(s, || board_mm(&setup.board, &pen.translation()));
            })?;
            panel(
                &setup,
                &plan_points(&summary.plan),
                &ink.finish(&summary.pens),
                &missing.finish(),
                id,
            )
        }
        None => NO_SETUP.into(),
    })
}

const NO_SETUP: &str = "<p>This run's summary.json has no setup: no drawing panel.</p>";

/// [`drawing_panel`] from a parsed setup, plan and ink.
fn panel(
    setup: &Setup,
    plan: &[(Vec3, bool)],
    inks: &Inks,
    missing: &svg::Lines,
    id: &str,
) -> String {
    let points: Vec<([f64; 2], bool)> = plan
        .iter()
        .map(|(p, on)| (board_mm(&setup.board, p), *on))
        .collect();
    let (strokes, travel) = svg::planned_layers(&points);
    let mut layers = vec![svg::Layer::planned(&strokes), svg::Layer::travel(&travel)];
    let title = if missing.is_empty() {
        "planned strokes, pen-up travel (dashed) and ink, board mm"
    } else {
        layers.push(svg::Layer::missing(missing));
        "planned strokes, pen-up travel (dashed), ink, and in red where the pen was down without ink, board mm"
    };
    layers.extend(
        inks.iter()
            .map(|(colour, ink)| svg::Layer::ink_of(ink, colour)),
    );
    svg::document_with(title, &layers, &format!(" id=\"{id}\" class=\"drawing\""))
}

/// The most board points the missing-ink layer keeps (before thinning).
const MAX_MISSING_POINTS: usize = 1_000_000;

/// Where the plan had the pen down but the recorded contact force was under the ink force:
/// polylines in board mm, state by state (states without a force are passed over). Empty
/// for a run without forces.
#[derive(Default)]
struct MissingInk {
    lines: svg::Lines,
    current: Vec<[f64; 2]>,
    kept: usize,
}

impl MissingInk {
    /// State `s`, its pen at `board_mm()` on the board.
    fn add(&mut self, s: &State, board_mm: impl FnOnce() -> [f64; 2]) {
        let Some(f) = s.f_n else { return };
        if s.pen_down && f < urdraw_robot::contact::INK_FORCE_N && self.kept < MAX_MISSING_POINTS {
            self.current.push(board_mm());
            self.kept += 1;
        } else {
            self.close();
        }
    }

    fn close(&mut self) {
        if self.current.len() >= 2 {
            self.lines
                .push(urdraw_path::drawing::rdp(&self.current, 0.02));
        }
        self.current.clear();
    }

    fn finish(mut self) -> svg::Lines {
        self.close();
        self.lines
    }
}

/// The arm's frames (joint origins and pen, mm, base) for the animation, and the static
/// scene: safety-box edges, board strokes, goal frames.
fn arm_data(setup: &Setup, picked: &[State]) -> String {
    let mut js = String::from("{\"t\":[");
    let t: Vec<String> = picked.iter().map(|s| format!("{:.3}", s.t)).collect();
    js.push_str(&t.join(","));
    js.push_str("],\"frames\":[");
    let frames: Vec<String> = picked
        .iter()
        .map(|s| {
            let chain = fk::chain(&setup.model, &s.q);
            let pen = (chain.base_from_tool0() * setup.tool0_from_tcp).translation();
            let pts: Vec<String> = chain
                .origin_m
                .iter()
                .chain([&pen])
                .map(|p| format!("[{:.1},{:.1},{:.1}]", p.x * 1e3, p.y * 1e3, p.z * 1e3))
                .collect();
            format!("[{}]", pts.join(","))
        })
        .collect();
    js.push_str(&frames.join(","));
    js.push_str("]}");
    js
}

fn scene_data(setup: &Setup, plan: &[(Vec3, bool)]) -> String {
    // The safety box's 12 edges, table corners mapped to base.
    let corners = box_corners_mm(setup);
    let corner = |i: usize| corners[i];
    let mut edges = Vec::new();
    for i in 0..8usize {
        for bit in [1usize, 2, 4] {
            if i & bit == 0 {
                let (a, b) = (corner(i), corner(i | bit));
                edges.push(format!(
                    "[[{:.1},{:.1},{:.1}],[{:.1},{:.1},{:.1}]]",
                    a.x, a.y, a.z, b.x, b.y, b.z
                ));
            }
        }
    }
    // Planned strokes in base, mm (thinned), and goal frames at up to 60 waypoints.
    let segments: Vec<&[(Vec3, bool)]> = plan.windows(2).filter(|w| w[0].1 && w[1].1).collect();
    // The views are context, not the drawing: at most 1,500 stroke segments in them.
    let strokes: Vec<String> = spread(segments.len(), 1500)
        .iter()
        .map(|&i| segments[i])
        .map(|w| {
            let (a, b) = (w[0].0 * 1e3, w[1].0 * 1e3);
            format!(
                "[[{:.1},{:.1},{:.1}],[{:.1},{:.1},{:.1}]]",
                a.x, a.y, a.z, b.x, b.y, b.z
            )
        })
        .collect();
    let axes: [Vec3; 3] = match &setup.pen_rotation {
        Some(r) => std::array::from_fn(|j| r.matrix().column(j).into_owned()),
        None => [Vec3::x(), Vec3::y(), Vec3::z()],
    };
    let goals: Vec<String> = spread(plan.len(), 60)
        .iter()
        .map(|&i| {
            let o = plan[i].0 * 1e3;
            let ends: Vec<String> = axes
                .iter()
                .map(|a| {
                    let e = o + a * 15.0;
                    format!("[{:.1},{:.1},{:.1}]", e.x, e.y, e.z)
                })
                .collect();
            format!("[[{:.1},{:.1},{:.1}],{}]", o.x, o.y, o.z, ends.join(","))
        })
        .collect();
    format!(
        "{{\"box\":[{}],\"strokes\":[{}],\"goals\":[{}]}}",
        edges.join(","),
        strokes.join(","),
        goals.join(",")
    )
}

/// The second pass over one method's states: the ink, the arm's frames and every plot, each
/// series thinned as it is computed ([`Thinner`], with the census's counts), so that nothing
/// grows with the run's length but the ink.
fn digest(
    setup: &Setup,
    plan: &[PlanWaypoint],
    pens: &[urdraw_record::PenRecord],
    source: &Source<'_>,
    census: &Census,
    method: &str,
) -> Result<Digest, ReportError> {
    let thinners = |len: usize| -> [Thinner; 6] { std::array::from_fn(|_| Thinner::new(len)) };
    let (mut angles, mut speeds, mut accels) = (
        thinners(census.states),
        thinners(census.rising),
        thinners(census.rising3),
    );
    let (mut pen_speed, mut pen_accel) =
        (Thinner::new(census.rising), Thinner::new(census.rising3));
    let mut det = Thinner::new(census.states);
    let mut force = Thinner::new(census.states);
    let arm_picks = spread(census.states, 600);
    let margin_picks = spread(census.states, 800);
    let (mut arm, mut margin) = (Vec::with_capacity(arm_picks.len()), Vec::new());
    let mut ink = PenInk::new(setup);
    let mut missing = MissingInk::default();
    let mut index = 0;
    // The last two states, with their pen positions.
    let mut last: [Option<(State, Vec3)>; 2] = [None, None];
    source.each_state(plan, &mut |s| {
        let pen = fk::base_from_tcp(&setup.model, &setup.tool0_from_tcp, &s.q);
        let here = pen.translation();
        ink.add(&pen.origin(), s);
        missing.add(s, || board_mm(&setup.board, &here));
        if let Some(f) = s.f_n {
            force.push((s.t, f));
        }
        for (j, thinner) in angles.iter_mut().enumerate() {
            thinner.push((s.t, s.q[j]));
        }
        // Speeds and accelerations by finite differences of the recorded states (their own
        // time stamps), against the working limits.
        if let Some((b, pb)) = last[1]
            && s.t > b.t
        {
            let h2 = s.t - b.t;
            for (j, thinner) in speeds.iter_mut().enumerate() {
                thinner.push((s.t, (s.q[j] - b.q[j]) / h2));
            }
            let v2 = (here - pb) / h2;
            pen_speed.push((s.t, v2.norm()));
            if let Some((a, pa)) = last[0]
                && b.t > a.t
            {
                let h1 = b.t - a.t;
                for (j, thinner) in accels.iter_mut().enumerate() {
                    let second =
                        ((s.q[j] - b.q[j]) / h2 - (b.q[j] - a.q[j]) / h1) / ((h1 + h2) / 2.0);
                    thinner.push((b.t, second));
                }
                let v1 = (pb - pa) / h1;
                pen_accel.push((b.t, (v2 - v1).norm() / ((s.t - a.t) / 2.0)));
            }
        }
        det.push((s.t, det_body_jacobian(&setup.model, &s.q).abs()));
        if arm_picks.get(arm.len()) == Some(&index) {
            arm.push(*s);
        }
        if margin_picks.get(margin.len()) == Some(&index) {
            margin.push((
                s.t,
                setup
                    .safety
                    .box_margin_m(&setup.model, &setup.tool0_from_tcp, &s.q),
            ));
        }
        index += 1;
        last = [last[1], Some((*s, here))];
    })?;
    let mut out = String::new();
    let names = ["q1", "q2", "q3", "q4", "q5", "q6"];
    let six = |thinners: [Thinner; 6]| -> Vec<Series> {
        thinners
            .into_iter()
            .enumerate()
            .map(|(j, t)| Series {
                name: names[j].into(),
                color: COLORS[j],
                points: t.finish(),
            })
            .collect()
    };
    let limits = setup.model.limits();
    out.push_str(&line_plot(
        &Plot {
            title: "Joint angles",
            x_label: "time (s)",
            y_label: "rad",
            log_y: false,
        },
        &six(angles),
        &[
            HLine {
                y: limits.position_max_rad[0],
                label: format!("+{:.2} limit", limits.position_max_rad[0]),
            },
            HLine {
                y: limits.position_min_rad[0],
                label: format!("{:.2} limit", limits.position_min_rad[0]),
            },
        ],
    ));
    let v = setup
        .safety
        .config()
        .speed_limit_rad_per_s
        .iter()
        .copied()
        .fold(0.0, f64::max);
    out.push_str(&line_plot(
        &Plot {
            title: "Joint speeds",
            x_label: "time (s)",
            y_label: "rad/s",
            log_y: false,
        },
        &six(speeds),
        &[
            HLine {
                y: v,
                label: format!("+{v:.2} limit"),
            },
            HLine {
                y: -v,
                label: format!("-{v:.2} limit"),
            },
        ],
    ));
    let limit_lines = |limit: Option<f64>, unit: &str, both: bool| -> Vec<HLine> {
        limit.map_or(Vec::new(), |v| {
            let mut lines = vec![HLine {
                y: v,
                label: format!("+{v:.2} {unit} limit"),
            }];
            if both {
                lines.push(HLine {
                    y: -v,
                    label: format!("-{v:.2} {unit} limit"),
                });
            }
            lines
        })
    };
    let accel_limit = setup
        .limits
        .as_ref()
        .map(|l| l.joint_accel_rad_per_s2.iter().copied().fold(0.0, f64::max));
    out.push_str(&line_plot(
        &Plot {
            title: "Joint accelerations",
            x_label: "time (s)",
            y_label: "rad/s²",
            log_y: false,
        },
        &six(accels),
        &limit_lines(accel_limit, "rad/s²", true),
    ));
    out.push_str(&line_plot(
        &Plot {
            title: "Pen speed",
            x_label: "time (s)",
            y_label: "m/s",
            log_y: false,
        },
        &[Series {
            name: "|v|".into(),
            color: COLORS[0],
            points: pen_speed.finish(),
        }],
        &limit_lines(
            setup.limits.as_ref().map(|l| l.tcp_speed_m_per_s),
            "m/s",
            false,
        ),
    ));
    out.push_str(&line_plot(
        &Plot {
            title: "Pen acceleration",
            x_label: "time (s)",
            y_label: "m/s²",
            log_y: false,
        },
        &[Series {
            name: "|a|".into(),
            color: COLORS[1],
            points: pen_accel.finish(),
        }],
        &limit_lines(
            setup.limits.as_ref().map(|l| l.tcp_accel_m_per_s2),
            "m/s²",
            false,
        ),
    ));
    // Pose error per iteration, one line per waypoint (the first eight with iterations).
    let error_series: Vec<Series> = census
        .legs
        .iter()
        .filter(|(_, p)| p.len() > 1)
        .take(PLOTTED_LEGS)
        .enumerate()
        .map(|(k, (name, pts))| Series {
            name: name.clone(),
            color: COLORS[k % 8],
            points: pts.clone(),
        })
        .collect();
    // IK lands on every target in one move: the per-iteration error is the RR/JT story.
    if !error_series.is_empty() && method != "ik" {
        out.push_str(&line_plot(
            &Plot {
                title: "Position error per iteration (to each target of the leg)",
                x_label: "iteration",
                y_label: "|v| (m)",
                log_y: true,
            },
            &error_series,
            &[],
        ));
    }
    out.push_str(&line_plot(
        &Plot {
            title: "Manipulability |det J_b|",
            x_label: "time (s)",
            y_label: "|det J_b|",
            log_y: true,
        },
        &[Series {
            name: "|det J_b|".into(),
            color: COLORS[0],
            points: det.finish(),
        }],
        &[HLine {
            y: 1e-6,
            label: "singular".into(),
        }],
    ));
    let force = force.finish();
    if !force.is_empty() {
        out.push_str(&line_plot(
            &Plot {
                title: "Pen contact force (ink where it is at least 0.2 N)",
                x_label: "time (s)",
                y_label: "N",
                log_y: false,
            },
            &[Series {
                name: "contact force".into(),
                color: COLORS[3],
                points: force,
            }],
            &[HLine {
                y: urdraw_robot::contact::INK_FORCE_N,
                label: "ink".into(),
            }],
        ));
    }
    out.push_str(&line_plot(
        &Plot {
            title: "Distance to the nearest safety-box face",
            x_label: "time (s)",
            y_label: "m",
            log_y: false,
        },
        &[Series {
            name: "margin".into(),
            color: COLORS[2],
            points: margin,
        }],
        &[HLine {
            y: 0.0,
            label: "box".into(),
        }],
    ));
    Ok(Digest {
        ink: ink.finish(pens),
        missing: missing.finish(),
        arm: arm_data(setup, &arm),
        plots: out,
    })
}

fn tables(run: &RunRecord) -> String {
    let mut out = String::from(
        "<table><tr><th>waypoint</th><th>d_SO3</th><th>d_R3 (m)</th><th>iterations</th><th>time (s)</th><th>reached</th></tr>\n",
    );
    for w in run.waypoints.iter().take(60) {
        let _ = writeln!(
            out,
            "<tr><td>{}</td><td>{:.2e}</td><td>{:.2e}</td><td>{}</td><td>{:.3}</td><td>{}</td></tr>",
            escape(&w.name),
            w.d_so3,
            w.d_r3_m,
            w.iterations,
            w.time_secs,
            if w.reached { "yes" } else { "no" }
        );
    }
    if run.waypoints.len() > 60 {
        let _ = writeln!(
            out,
            "<tr><td colspan=\"6\">… and {} more waypoints (summary.json has them all)</td></tr>",
            run.waypoints.len() - 60
        );
    }
    out.push_str("</table>\n");
    let _ = writeln!(
        out,
        "<table><tr><th>status</th><th>duration (s)</th><th>max stroke deviation (mm)</th><th>pen-down length (mm)</th><th>pen-up length (mm)</th><th>iterations</th><th>min |det J_b|</th></tr>\n<tr><td>{}</td><td>{:.3}</td><td>{:.4}</td><td>{:.1}</td><td>{:.1}</td><td>{}</td><td>{:.3e}</td></tr></table>",
        status_name(run),
        run.duration_secs,
        run.max_stroke_deviation_m * 1e3,
        run.pen_down_length_m * 1e3,
        run.pen_up_length_m * 1e3,
        run.iterations,
        run.min_abs_det_jb
    );
    // The motion measured from the states (runs recorded before it was measured lack it).
    if let (Some(v), Some(a), Some(pv), Some(pa)) = (
        run.max_joint_speed_rad_per_s,
        run.max_joint_accel_rad_per_s2,
        run.max_tcp_speed_m_per_s,
        run.max_tcp_accel_m_per_s2,
    ) {
        let optional = |x: Option<f64>| x.map_or("–".to_string(), |x| format!("{x:.3}"));
        let _ = writeln!(
            out,
            "<table><tr><th>planned (s)</th><th>time-optimal (s)</th><th>max joint speed (rad/s)</th><th>max joint accel (rad/s²)</th><th>max pen speed (m/s)</th><th>max pen accel (m/s²)</th></tr>\n<tr><td>{}</td><td>{}</td><td>{v:.3}</td><td>{a:.3}</td><td>{pv:.3}</td><td>{pa:.3}</td></tr></table>",
            optional(run.planned_duration_secs),
            optional(run.time_optimal_duration_secs),
        );
    }
    let messages: Vec<String> = run
        .error
        .iter()
        .cloned()
        .chain(run.safety_violations.iter().map(|v| format!("safety: {v}")))
        .chain(run.messages.iter().cloned())
        .collect();
    if messages.is_empty() {
        out.push_str("<p class=\"quiet\">No singularity or safety messages.</p>\n");
    } else {
        out.push_str("<ul class=\"messages\">\n");
        for m in messages {
            let _ = writeln!(out, "<li>{}</li>", escape(&m));
        }
        out.push_str("</ul>\n");
    }
    out
}

fn status_name(run: &RunRecord) -> &'static str {
    match run.status {
        urdraw_record::RunStatusName::Ok => "ok",
        urdraw_record::RunStatusName::Failed => "failed",
    }
}

const STYLE: &str = r#"
body { font-family: sans-serif; margin: 1.5em; color: #222; max-width: 1400px; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }
.row { display: flex; flex-wrap: wrap; gap: 1em; align-items: flex-start; }
.drawing { width: 420px; height: 420px; border: 1px solid #ccc; background: #fff; cursor: zoom-in; }
.view { width: 300px; height: 300px; border: 1px solid #ccc; background: #fcfcfc; }
.plot { width: 600px; height: 260px; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
td, th { border: 1px solid #ddd; padding: 2px 8px; text-align: right; }
th { background: #f3f3f3; } td:first-child { text-align: left; }
.quiet { color: #777; } .messages li { color: #a40; }
.controls { margin: 0.5em 0; } .controls input[type=range] { width: 600px; }
"#;

const SCRIPT: &str = r#"
(function () {
  const data = JSON.parse(document.getElementById('urdraw-data').textContent);
  const views = [['top', 0, 1], ['front', 0, 2], ['side', 1, 2]];
  const ns = 'http://www.w3.org/2000/svg';
  function line(svg, a, b, i, j, color, width) {
    const l = document.createElementNS(ns, 'line');
    l.setAttribute('x1', a[i]); l.setAttribute('y1', -a[j]);
    l.setAttribute('x2', b[i]); l.setAttribute('y2', -b[j]);
    l.setAttribute('stroke', color); l.setAttribute('stroke-width', width);
    svg.appendChild(l);
  }
  data.methods.forEach(function (m) {
    const panel = document.getElementById('arm-' + m.name);
    if (!panel || m.arm.frames.length === 0) { return; }
    const polys = [];
    views.forEach(function (v) {
      const svg = panel.querySelector('.view-' + v[0]);
      data.scene.box.forEach(function (e) { line(svg, e[0], e[1], v[1], v[2], '#e99', 2); });
      data.scene.strokes.forEach(function (e) { line(svg, e[0], e[1], v[1], v[2], '#9ab', 3); });
      data.scene.goals.forEach(function (g) {
        ['#d00', '#0a0', '#00d'].forEach(function (c, k) { line(svg, g[0], g[k + 1], v[1], v[2], c, 2); });
      });
      const p = document.createElementNS(ns, 'polyline');
      p.setAttribute('fill', 'none'); p.setAttribute('stroke', '#223');
      p.setAttribute('stroke-width', 8); p.setAttribute('stroke-linejoin', 'round');
      p.setAttribute('class', 'arm');
      svg.appendChild(p);
      polys.push([p, v[1], v[2]]);
    });
    const scrub = panel.querySelector('input[type=range]');
    const label = panel.querySelector('.time');
    const button = panel.querySelector('button');
    scrub.max = m.arm.frames.length - 1;
    function show(k) {
      const f = m.arm.frames[k];
      polys.forEach(function (p) {
        p[0].setAttribute('points', f.map(function (q) { return q[p[1]] + ',' + (-q[p[2]]); }).join(' '));
      });
      scrub.value = k;
      label.textContent = 't = ' + m.arm.t[k].toFixed(3) + ' s';
      panel.dataset.frame = k;
    }
    let playing = false, k = 0;
    function tick() {
      if (!playing) { return; }
      k = (k + 1) % m.arm.frames.length;
      show(k);
      setTimeout(tick, 30);
    }
    button.addEventListener('click', function () {
      playing = !playing; button.textContent = playing ? 'pause' : 'play';
      if (playing) { tick(); }
    });
    scrub.addEventListener('input', function () { k = Number(scrub.value); show(k); });
    show(0);
    if (location.hash === '#play') { button.click(); }
  });
  // Zoom the drawings with the wheel, pan by dragging, double-click to reset.
  document.querySelectorAll('svg.drawing').forEach(function (svg) {
    const start = svg.getAttribute('viewBox').split(' ').map(Number);
    let vb = start.slice(), drag = null;
    function set() { svg.setAttribute('viewBox', vb.join(' ')); }
    svg.addEventListener('wheel', function (e) {
      e.preventDefault();
      const r = svg.getBoundingClientRect();
      const fx = (e.clientX - r.left) / r.width, fy = (e.clientY - r.top) / r.height;
      const s = e.deltaY < 0 ? 0.8 : 1.25;
      const w = vb[2] * s, h = vb[3] * s;
      vb = [vb[0] + (vb[2] - w) * fx, vb[1] + (vb[3] - h) * fy, w, h]; set();
    });
    svg.addEventListener('mousedown', function (e) { drag = [e.clientX, e.clientY, vb[0], vb[1]]; });
    window.addEventListener('mouseup', function () { drag = null; });
    svg.addEventListener('mousemove', function (e) {
      if (!drag) { return; }
      const r = svg.getBoundingClientRect();
      vb[0] = drag[2] - (e.clientX - drag[0]) * vb[2] / r.width;
      vb[1] = drag[3] - (e.clientY - drag[1]) * vb[3] / r.height; set();
    });
    svg.addEventListener('dblclick', function () { vb = start.slice(); set(); });
  });
  document.body.dataset.ready = 'yes';
})();
"#;

/// The safety box's 8 corners in base, mm: corner `i` takes the maximum along table x, y, z
/// where bit 0, 1, 2 of `i` is set.
fn box_corners_mm(setup: &Setup) -> [Vec3; 8] {
    let c = setup.safety.config();
    let (lo, hi) = (c.box_min_in_table_m, c.box_max_in_table_m);
    let base_from_table = table_from_base().inverse();
    std::array::from_fn(|i| {
        let p = Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        );
        (base_from_table * Point::new(p)).coords * 1e3
    })
}

/// The viewBoxes (x, y, width, height) of the top, front and side views: the safety box,
/// padded (mm, y up via negated coordinates in the script).
fn view_boxes(setup: &Setup) -> [[f64; 4]; 3] {
    let mut lo = Vec3::from_element(f64::INFINITY);
    let mut hi = Vec3::from_element(f64::NEG_INFINITY);
    for b in box_corners_mm(setup) {
        lo = lo.inf(&b);
        hi = hi.sup(&b);
    }
    let pad = 100.0;
    [(0, 1), (0, 2), (1, 2)].map(|(i, j)| {
        [
            lo[i] - pad,
            -hi[j] - pad,
            hi[i] - lo[i] + 2.0 * pad,
            hi[j] - lo[j] + 2.0 * pad,
        ]
        .map(f64::round)
    })
}

/// A view's `<svg>`: empty but for a 100 mm scale bar in its lower left corner (the script
/// draws the arm into it).
fn view_svg(name: &str, view_box: &[f64; 4]) -> String {
    let [x, y, w, h] = *view_box;
    let (x0, y0) = (x + 30.0, y + h - 30.0);
    format!(
        "<svg class=\"view view-{name}\" xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"{x:.0} {y:.0} {w:.0} {h:.0}\"><g class=\"scale\" stroke=\"#333\" stroke-width=\"3\"><line x1=\"{x0:.0}\" y1=\"{y0:.0}\" x2=\"{:.0}\" y2=\"{y0:.0}\"/><line x1=\"{x0:.0}\" y1=\"{:.0}\" x2=\"{x0:.0}\" y2=\"{:.0}\"/><line x1=\"{:.0}\" y1=\"{:.0}\" x2=\"{:.0}\" y2=\"{:.0}\"/></g><text x=\"{:.0}\" y=\"{:.0}\" font-size=\"24\" text-anchor=\"middle\" fill=\"#333\">100 mm</text></svg>",
        x0 + 100.0,
        y0 - 8.0,
        y0 + 8.0,
        x0 + 100.0,
        y0 - 8.0,
        x0 + 100.0,
        y0 + 8.0,
        x0 + 50.0,
        y0 - 14.0
    )
}

/// The whole report as one HTML page, from a run in memory.
pub fn render(run: &Run) -> Result<String, ReportError> {
    let methods: Vec<(String, Source<'_>)> = run
        .methods
        .iter()
        .map(|m| (m.method.clone(), Source::Events(&m.events)))
        .collect();
    render_methods(&run.summary, &methods)
}

/// The whole report as one HTML page, from a run directory, streaming every `run.jsonl`
/// twice (a census, then the thinned series), so that its memory does not grow with the
/// run's length (what `urdraw report` and `urdraw draw --out` use).
pub fn render_dir(dir: &std::path::Path) -> Result<String, ReportError> {
    let summary = urdraw_record::read_summary(dir)?;
    let methods = summary
        .runs
        .iter()
        .map(|run| {
            Ok((
                run.method.clone(),
                Source::File(urdraw_record::run_events_path(dir, run)?),
            ))
        })
        .collect::<Result<Vec<_>, ReportError>>()?;
    render_methods(&summary, &methods)
}

fn render_methods(
    summary: &Summary,
    methods: &[(String, Source<'_>)],
) -> Result<String, ReportError> {
    let setup = setup(summary)?;
    let mut html =
        String::from("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    let title = format!(
        "urdraw report: {} on {} ({})",
        summary.task, summary.model, summary.robot
    );
    let _ = writeln!(
        html,
        "<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>",
        escape(&title)
    );
    let _ = writeln!(html, "<h1>{}</h1>", escape(&title));
    let _ = writeln!(
        html,
        "<p>preset {}, TCP {}, preflight {}.</p>",
        escape(&summary.preset),
        escape(&summary.tcp),
        if summary.preflight.ok {
            "passed".to_string()
        } else {
            format!(
                "failed: {}",
                escape(summary.preflight.error.as_deref().unwrap_or("-"))
            )
        }
    );
    let mut methods_js = Vec::new();
    // Each method's events read twice (a census, then the digest), the plan, the three views'
    // frames.
    let mut digests = Vec::new();
    for (method, source) in methods {
        let census = census(source)?;
        digests.push(match &setup {
            Some(setup) => Some(digest(
                setup,
                &summary.plan,
                &summary.pens,
                source,
                &census,
                method,
            )?),
            None => None,
        });
    }
    let plan = plan_points(&summary.plan);
    let boxes = setup.as_ref().map(view_boxes);
    // The drawing panels side by side.
    html.push_str("<h2>The drawing</h2>\n<div class=\"row\">\n");
    for ((method, _), digest) in methods.iter().zip(&digests) {
        let _ = writeln!(
            html,
            "<figure><figcaption>{}</figcaption>",
            escape(&method.to_uppercase())
        );
        html.push_str(&match (&setup, digest) {
            (Some(setup), Some(d)) => panel(
                setup,
                &plan,
                &d.ink,
                &d.missing,
                &format!("drawing-{method}"),
            ),
            _ => NO_SETUP.into(),
        });
        html.push_str("</figure>\n");
    }
    let any_missing = digests.iter().flatten().any(|d| !d.missing.is_empty());
    html.push_str(if any_missing {
        "</div>\n<p class=\"quiet\">Wheel to zoom, drag to pan, double-click to reset. Light blue: planned strokes; dashed: pen-up travel; dark: ink; red: where the pen was down without ink.</p>\n"
    } else {
        "</div>\n<p class=\"quiet\">Wheel to zoom, drag to pan, double-click to reset. Light blue: planned strokes; dashed: pen-up travel; dark: ink.</p>\n"
    });
    for ((method, _), digest) in methods.iter().zip(&digests) {
        let run_record = summary.runs.iter().find(|r| r.method == *method);
        let _ = writeln!(
            html,
            "<h2>{} — {}</h2>",
            escape(&method.to_uppercase()),
            run_record.map_or("", status_name)
        );
        if let (Some(boxes), Some(digest)) = (&boxes, digest) {
            let _ = writeln!(
                html,
                "<div id=\"arm-{method}\" class=\"arm-panel\">\n<div class=\"row\">"
            );
            for (k, name) in ["top", "front", "side"].iter().enumerate() {
                let _ = writeln!(
                    html,
                    "<figure><figcaption>{name} ({})</figcaption>{}</figure>",
                    ["x–y", "x–z", "y–z"][k],
                    view_svg(name, &boxes[k])
                );
            }
            html.push_str("</div>\n<div class=\"controls\"><button type=\"button\">play</button> <input type=\"range\" min=\"0\" max=\"0\" value=\"0\"> <span class=\"time\"></span></div>\n</div>\n");
            html.push_str("<p class=\"quiet\">The arm through the D-H frame origins to the pen, in base (mm). Red box: the safety box; blue: the strokes; small frames: goal waypoints (x red, y green, z blue).</p>\n");
            methods_js.push(format!("{{\"name\":\"{method}\",\"arm\":{}}}", digest.arm));
            html.push_str("<div class=\"row\">\n");
            html.push_str(&digest.plots);
            html.push_str("</div>\n");
        }
        if let Some(r) = run_record {
            html.push_str(&tables(r));
        }
    }
    let scene = setup
        .as_ref()
        .map(|s| scene_data(s, &plan))
        .unwrap_or_else(|| "{\"box\":[],\"strokes\":[],\"goals\":[]}".into());
    let _ = writeln!(
        html,
        "<script type=\"application/json\" id=\"urdraw-data\">{{\"scene\":{scene},\"methods\":[{}]}}</script>",
        methods_js.join(",")
    );
    let _ = writeln!(html, "<script>{SCRIPT}</script>\n</body>\n</html>");
    Ok(html)
}
