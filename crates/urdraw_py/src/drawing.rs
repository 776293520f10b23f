//! The drawing side for Python: `paths` (a picture, an SVG, text or a spline → strokes in
//! board millimetres, as `urdraw paths KIND --json` gives them) and the simulated runs
//! `draw_t` and `draw` (the run's record and its states, as `urdraw draw` writes them).
//!
//! Everything that decides a stroke is the library's (`urdraw_path`, and
//! `urdraw_control::drawing` for the placement, the start and the ordering): this module
//! reads Python arguments into its inputs, with the CLI's defaults, ranges and budgets, and
//! names the argument in every error.

use numpy::{PyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use urdraw_control::DriveOptions;
use urdraw_control::controller::{Method, StepContext};
use urdraw_control::drawing::{self, DrawingError, PlacedDrawing};
use urdraw_control::plan::{self, Placement, Plan};
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::session::Session;
use urdraw_control::task_t;
use urdraw_kin::{DhModel, JointVector, Pose, Tcp, Tool0, Vec3, fk};
use urdraw_path::drawing::{Drawing, Pipeline};
use urdraw_path::{picture, spline, svg, text, tone};
use urdraw_record::{RunEvent, RunLog, RunRecord};
use urdraw_robot::contact::ContactSettings;

use urdraw_kin::math::short;

use crate::{array, floats, six, value_error};

/// `value` (in `unit`) within `[lo, hi]`, or a ValueError naming `what`.
fn ranged(value: f64, what: &str, lo: f64, hi: f64, unit: &str) -> PyResult<f64> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(value_error(format!(
            "{what}: {} {unit} is outside {lo}–{hi} {unit}",
            short(value)
        )))
    }
}

/// A count at most `limit`, or a ValueError naming what is counted and the argument that
/// raises the limit.
fn counted(count: f64, what: &str, limit: usize, raise: &str) -> PyResult<usize> {
    if count.is_finite() && count <= limit as f64 {
        Ok(count.max(0.0) as usize)
    } else {
        Err(value_error(format!(
            "{what}: {} is over the limit of {limit} (raise it with {raise}=)",
            short(count)
        )))
    }
}

/// The simulated UR5 with the pen, as `urdraw draw` runs by default.
struct Arm {
    model: DhModel,
    pen: Pose<Tool0, Tcp>,
    safety: Safety,
}

impl Arm {
    fn ur5_with_pen() -> Self {
        let model = DhModel::ur5();
        Self {
            safety: Safety::new(SafetyConfig::default_for(&model)),
            pen: urdraw_kin::model::tool0_from_pen(),
            model,
        }
    }

    fn ctx(&self) -> StepContext<'_> {
        StepContext {
            model: &self.model,
            tool0_from_tcp: &self.pen,
            safety: &self.safety,
        }
    }

    /// Six joints (rad) within the model's limits, or a ValueError naming `what`.
    fn joints(&self, py: Python<'_>, x: &Bound<'_, PyAny>, what: &str) -> PyResult<JointVector> {
        let q = JointVector::from(six(py, x, what)?);
        if let Some((i, v)) = self.model.limits().first_violation(&q) {
            return Err(value_error(format!(
                "{what}: joint {} = {v} rad is outside its limits",
                i + 1
            )));
        }
        Ok(q)
    }

    /// The board through `board` (2 or 3 points in `base`, m; default: the T's start and
    /// end pen positions), the pen `pen_up_mm` above it between strokes.
    fn placement(
        &self,
        py: Python<'_>,
        board: Option<&Bound<'_, PyAny>>,
        pen_up_mm: f64,
    ) -> PyResult<Placement> {
        let pen_up_m = ranged(pen_up_mm, "pen_up_mm", 0.1, 500.0, "mm")? * 1e-3;
        let points: Vec<Vec3> = match board {
            Some(b) => {
                let a = floats(py, b, "board")?;
                let data = a.as_slice()?;
                match a.shape() {
                    [n, 3] if (2..=3).contains(n) => {
                        data.chunks(3).map(Vec3::from_column_slice).collect()
                    }
                    shape => {
                        return Err(value_error(format!(
                            "board: expected 2 or 3 points in base, shape (2, 3) or (3, 3), got {shape:?}"
                        )));
                    }
                }
            }
            None => drawing::default_board_points(&self.model, &self.pen).to_vec(),
        };
        drawing::placement(&points, None, pen_up_m).map_err(|e| value_error(format!("board: {e}")))
    }

    /// The run of `plan` from `q_start` by `method` on the simulator, as `urdraw draw` runs
    /// it: the record as summary.json's `runs[0]` (JSON text) and the states, `t, q1..q6`.
    fn simulate(
        &self,
        plan: &Plan,
        q_start: JointVector,
        method: Method,
    ) -> Result<(String, Vec<f64>), String> {
        let methods = [DriveOptions::new(method)];
        let session = Session {
            ctx: self.ctx(),
            plan,
            q_start,
            methods: &methods,
        };
        let prepared = session.preflight().map_err(|e| e.to_string())?;
        let options = &methods[0];
        let mut sim = session
            .simulator(
                options,
                false,
                Some(ContactSettings::default().contact(&plan.board, &plan.board)),
            )
            .map_err(|e| e.to_string())?;
        let mut log = RunLog::in_memory();
        let run = session
            .run(&prepared, &mut sim, options, &mut log)
            .map_err(|e| e.to_string())?;
        let events = log.finish().map_err(|e| e.to_string())?;
        let mut states = Vec::new();
        for e in &events {
            if let RunEvent::State { t_secs, q, .. } = e {
                states.push(*t_secs);
                states.extend_from_slice(q);
            }
        }
        let record = serde_json::to_string(&RunRecord::new(&run.report, run.ink.len()))
            .map_err(|e| e.to_string())?;
        Ok((record, states))
    }
}

fn method(name: &str) -> PyResult<Method> {
    match name {
        "ik" => Ok(Method::Ik),
        "rr" => Ok(Method::Rr),
        "jt" => Ok(Method::Jt),
        other => Err(value_error(format!(
            "method: `{other}` is not ik, rr or jt"
        ))),
    }
}

/// A simulated run's answer: the record (a dict) and the states `(N, 7)`.
type Run<'py> = (Bound<'py, PyAny>, Bound<'py, PyArrayDyn<f64>>);

fn run_answer<'py>(py: Python<'py>, record: String, states: Vec<f64>) -> PyResult<Run<'py>> {
    let record = py.import("json")?.call_method1("loads", (record,))?;
    let n = states.len() / 7;
    Ok((record, array(py, states, &[n, 7])?))
}

/// `draw_t(method="ik", start_joints=None, end_joints=None, lift_mm=20.0)`: the letter T drawn
/// on the built-in simulated UR5 with the pen TCP, as `urdraw draw t --method METHOD` draws it
/// (tracked motion at the default limits). Returns `(record, states)`: `record` the run's
/// record as summary.json's `runs[0]` holds it (a dict), `states` an `(N, 7)` array of the
/// recorded states, `t` (s) then `q1..q6` (rad). A plan the preflight refuses raises
/// `ValueError` with its reason.
#[pyfunction]
#[pyo3(signature = (method = "ik", start_joints = None, end_joints = None, lift_mm = 20.0))]
pub(crate) fn draw_t<'py>(
    py: Python<'py>,
    method: &str,
    start_joints: Option<&Bound<'py, PyAny>>,
    end_joints: Option<&Bound<'py, PyAny>>,
    lift_mm: f64,
) -> PyResult<Run<'py>> {
    let method = self::method(method)?;
    let lift_m = ranged(lift_mm, "lift_mm", 0.1, 500.0, "mm")? * 1e-3;
    let arm = Arm::ur5_with_pen();
    let q_start = match start_joints {
        Some(q) => arm.joints(py, q, "start_joints")?,
        None => task_t::default_start_joints(),
    };
    let q_end = match end_joints {
        Some(q) => arm.joints(py, q, "end_joints")?,
        None => task_t::default_end_joints(),
    };
    let (record, states) = py
        .allow_threads(|| {
            let start = fk::base_from_tcp(&arm.model, &arm.pen, &q_start);
            let end = fk::base_from_tcp(&arm.model, &arm.pen, &q_end);
            let plan = task_t::plan_t(&start, &end, lift_m).map_err(|e| e.to_string())?;
            arm.simulate(&plan, q_start, method)
        })
        .map_err(value_error)?;
    run_answer(py, record, states)
}

/// The strokes of a source before they are placed, in its own units, and how they are
/// placed: whether y points down (pictures, SVG, text) and the text's fixed scale.
struct Source {
    strokes: Vec<Vec<[f64; 2]>>,
    pipeline: Pipeline,
    /// Each stroke's pen (an SVG's layers or colours; all 0 otherwise).
    pen_of: Vec<usize>,
    /// Each pen's colour and label (an SVG's; empty otherwise).
    colours: Vec<String>,
    labels: Vec<String>,
}

impl Source {
    /// A source of one pen (a picture, a text): no colours of its own.
    fn one_pen(strokes: Vec<Vec<[f64; 2]>>, pipeline: Pipeline) -> Source {
        Source {
            pen_of: vec![0; strokes.len()],
            strokes,
            pipeline,
            colours: Vec::new(),
            labels: Vec::new(),
        }
    }
}

/// Options that only one kind takes: an error when given for another.
fn only<T>(value: Option<T>, name: &str, kind: &str, for_kind: &str) -> PyResult<Option<T>> {
    if value.is_some() && kind != for_kind {
        return Err(value_error(format!(
            "{name}: an option of kind {for_kind}, not {kind}"
        )));
    }
    Ok(value)
}

/// `paths(kind, source, ...)`: the strokes `urdraw paths KIND SOURCE --json` gives, as a
/// list of `(K, 2)` arrays in board millimetres, in drawing order. See the stubs
/// (`urdraw/__init__.pyi`) for the options; they are the CLI's flags, with its defaults,
/// ranges and budgets.
#[pyfunction]
#[pyo3(signature = (
    kind, source, *, size_mm = None, margin_mm = 5.0, simplify_mm = 0.1, merge_mm = 0.5,
    every = 1, board = None, pen_up_mm = drawing::DRAWING_PEN_UP_M * 1e3, start_joints = None,
    max_points = drawing::MAX_POINTS, max_strokes = drawing::MAX_STROKES,
    threshold = None, canny = None, smooth_px = None, max_pixels = None,
    style = None, levels = None, pitch_mm = None, blur_px = None, dots = None,
    tolerance_mm = None, max_segments = None, pen = None,
    font = None, height_mm = None, max_glyphs = None,
    through = None, samples = None, spacing_mm = None, max_samples = None
))]
#[allow(clippy::too_many_arguments)] // Python keyword arguments, the CLI's flags
pub(crate) fn paths<'py>(
    py: Python<'py>,
    kind: &str,
    source: &Bound<'py, PyAny>,
    size_mm: Option<&Bound<'py, PyAny>>,
    margin_mm: f64,
    simplify_mm: f64,
    merge_mm: f64,
    every: usize,
    board: Option<&Bound<'py, PyAny>>,
    pen_up_mm: f64,
    start_joints: Option<&Bound<'py, PyAny>>,
    max_points: usize,
    max_strokes: usize,
    threshold: Option<u8>,
    canny: Option<(f64, f64)>,
    smooth_px: Option<usize>,
    max_pixels: Option<u64>,
    style: Option<String>,
    levels: Option<usize>,
    pitch_mm: Option<f64>,
    blur_px: Option<f64>,
    dots: Option<usize>,
    tolerance_mm: Option<f64>,
    max_segments: Option<usize>,
    pen: Option<String>,
    font: Option<std::path::PathBuf>,
    height_mm: Option<f64>,
    max_glyphs: Option<usize>,
    through: Option<bool>,
    samples: Option<usize>,
    spacing_mm: Option<f64>,
    max_samples: Option<usize>,
) -> PyResult<Vec<Bound<'py, PyArrayDyn<f64>>>> {
    if !["image", "svg", "text", "spline"].contains(&kind) {
        return Err(value_error(format!(
            "kind: `{kind}` is not image, svg, text or spline"
        )));
    }
    let threshold = only(threshold, "threshold", kind, "image")?;
    let canny = only(canny, "canny", kind, "image")?.unwrap_or((50.0, 100.0));
    let smooth_px = only(smooth_px, "smooth_px", kind, "image")?.unwrap_or(3);
    let max_pixels = only(max_pixels, "max_pixels", kind, "image")?.unwrap_or(picture::MAX_PIXELS);
    let style = only(style, "style", kind, "image")?;
    let levels = only(levels, "levels", kind, "image")?.unwrap_or(3);
    let pitch_mm = only(pitch_mm, "pitch_mm", kind, "image")?.unwrap_or(0.8);
    let blur_px = only(blur_px, "blur_px", kind, "image")?.unwrap_or(0.0);
    let dots = only(dots, "dots", kind, "image")?.unwrap_or(3000);
    let tolerance_mm = only(tolerance_mm, "tolerance_mm", kind, "svg")?.unwrap_or(0.1);
    let max_segments =
        only(max_segments, "max_segments", kind, "svg")?.unwrap_or(svg::MAX_SEGMENTS);
    let pen = only(pen, "pen", kind, "svg")?;
    let font = only(font, "font", kind, "text")?;
    let height_mm = only(height_mm, "height_mm", kind, "text")?;
    let max_glyphs = only(max_glyphs, "max_glyphs", kind, "text")?.unwrap_or(text::MAX_GLYPHS);
    let through = only(through, "through", kind, "spline")?.unwrap_or(false);
    let samples = only(samples, "samples", kind, "spline")?;
    let spacing_mm = only(spacing_mm, "spacing_mm", kind, "spline")?;
    let max_samples =
        only(max_samples, "max_samples", kind, "spline")?.unwrap_or(spline::MAX_SAMPLES);
    let arm = Arm::ur5_with_pen();
    if kind == "spline" {
        return spline_paths(py, source, through, samples, spacing_mm, max_samples);
    }
    let size = match size_mm {
        Some(s) => {
            let a = floats(py, s, "size_mm")?;
            match a.as_slice()? {
                [w, h] if a.shape() == [2] => [*w, *h],
                _ => return Err(value_error("size_mm: expected (width, height) in mm")),
            }
        }
        None => [100.0, 100.0],
    };
    let mut pipeline = Pipeline {
        size_m: [
            ranged(size[0], "size_mm width", 1.0, 2000.0, "mm")? * 1e-3,
            ranged(size[1], "size_mm height", 1.0, 2000.0, "mm")? * 1e-3,
        ],
        margin_m: ranged(margin_mm, "margin_mm", 0.0, 1000.0, "mm")? * 1e-3,
        flip_y: true,
        simplify_m: ranged(simplify_mm, "simplify_mm", 0.0, 100.0, "mm")? * 1e-3,
        merge_gap_m: ranged(merge_mm, "merge_mm", 0.0, 100.0, "mm")? * 1e-3,
        every,
        ..Pipeline::default()
    };
    if every == 0 {
        return Err(value_error("every: must be at least 1"));
    }
    let source = match kind {
        "image" => {
            let file: std::path::PathBuf = source.extract()?;
            let options = picture::PictureOptions {
                threshold,
                canny_low: canny.0 as f32,
                canny_high: canny.1 as f32,
                smooth_px,
            };
            let blur_px = ranged(blur_px, "blur_px", 0.0, tone::MAX_BLUR_PX, "px")?;
            let style = match style.as_deref().unwrap_or("edges") {
                "edges" => picture::Style::Edges(options),
                "hatch" => picture::Style::Hatch {
                    levels,
                    pitch_m: ranged(pitch_mm, "pitch_mm", 0.01, 100.0, "mm")? * 1e-3,
                    blur_px,
                },
                "stipple" => picture::Style::Stipple(tone::StippleOptions {
                    dots,
                    blur_px,
                    ..Default::default()
                }),
                other => {
                    return Err(value_error(format!(
                        "style: `{other}` is not edges, hatch or stipple"
                    )));
                }
            };
            let (strokes, pipeline) = py
                .allow_threads(|| {
                    let gray = picture::load_gray(&file, max_pixels)?;
                    picture::styled_strokes(
                        &gray,
                        &style,
                        &pipeline,
                        max_strokes,
                        max_points.saturating_mul(10),
                    )
                })
                .map_err(|e| value_error(format!("source: {e}")))?;
            Source::one_pen(strokes, pipeline)
        }
        "svg" => {
            let file: std::path::PathBuf = source.extract()?;
            let tolerance_m = ranged(tolerance_mm, "tolerance_mm", 1e-3, 100.0, "mm")? * 1e-3;
            let limits = svg::SvgLimits {
                max_segments,
                max_points: max_points.saturating_mul(10),
                ..svg::SvgLimits::default()
            };
            let loaded = py
                .allow_threads(|| svg::load_fitted_pens(&file, &pipeline, tolerance_m, &limits))
                .map_err(|e| value_error(format!("source: {e}")))?;
            // One pen only, placed where it is among the others (the CLI's `--pen`).
            let loaded = match pen {
                Some(name) => {
                    let (one, frame) = loaded
                        .only(&name)
                        .map_err(|e| value_error(format!("pen: `{name}`: {e}")))?;
                    pipeline.frame = frame;
                    one
                }
                None => loaded,
            };
            Source {
                strokes: loaded.strokes,
                pipeline,
                pen_of: loaded.pen_of,
                colours: loaded.pens.iter().map(|p| p.colour.clone()).collect(),
                labels: loaded.pens.iter().map(svg::Pen::label).collect(),
            }
        }
        _ => {
            let text: String = source.extract()?;
            counted(
                text.chars().count() as f64,
                "the text's characters",
                max_glyphs,
                "max_glyphs",
            )?;
            let font = match &font {
                Some(path) => {
                    text::Font::load(path).map_err(|e| value_error(format!("font: {e}")))?
                }
                None => text::Font::builtin(),
            };
            let strokes = font
                .layout(&text)
                .map_err(|e| value_error(format!("source: {e}")))?;
            if let Some(mm) = height_mm {
                let height_m = ranged(mm, "height_mm", 0.1, 2000.0, "mm")? * 1e-3;
                let cap = font
                    .cap_height()
                    .map_err(|e| value_error(format!("font: {e}")))?;
                pipeline = pipeline.with_cap_height(cap, height_m);
            }
            Source::one_pen(strokes, pipeline)
        }
    };
    if source.strokes.is_empty() {
        return Err(value_error(format!(
            "source: the {kind} gives nothing to draw"
        )));
    }
    counted(
        source.strokes.len() as f64,
        &format!("the {kind}'s strokes"),
        max_strokes,
        "max_strokes",
    )?;
    counted(
        source.strokes.iter().map(Vec::len).sum::<usize>() as f64,
        &format!("the {kind}'s points"),
        max_points.saturating_mul(10),
        "max_points",
    )?;
    let placement = arm.placement(py, board, pen_up_mm)?;
    let q_start = start_joints
        .map(|q| arm.joints(py, q, "start_joints"))
        .transpose()?;
    let det_threshold = DriveOptions::new(Method::Ik).controller.det_threshold;
    let placed: PlacedDrawing = py
        .allow_threads(|| {
            drawing::place_pens(
                &arm.ctx(),
                &placement,
                q_start,
                &source.pipeline,
                &Drawing::new(source.strokes),
                &drawing::Pens {
                    of: &source.pen_of,
                    colours: &source.colours,
                    labels: &source.labels,
                    change_at: None,
                },
                det_threshold,
            )
        })
        .map_err(|e| match e {
            DrawingError::Start { .. } => value_error(format!("board: {e}")),
            e => value_error(format!(
                "the {kind} does not fit (size_mm, margin_mm, height_mm): {e}"
            )),
        })?;
    counted(
        placed
            .strokes_on_board_m
            .iter()
            .map(Vec::len)
            .sum::<usize>() as f64,
        &format!("the {kind}'s points after clean-up"),
        max_points,
        "max_points",
    )?;
    strokes_in_mm(py, &placed.strokes_on_board_m)
}

/// The strokes as a list of `(K, 2)` arrays, board mm.
fn strokes_in_mm<'py>(
    py: Python<'py>,
    strokes_m: &[Vec<[f64; 2]>],
) -> PyResult<Vec<Bound<'py, PyArrayDyn<f64>>>> {
    strokes_m
        .iter()
        .map(|s| {
            let mm: Vec<f64> = s.iter().flat_map(|p| [p[0] * 1e3, p[1] * 1e3]).collect();
            array(py, mm, &[s.len(), 2])
        })
        .collect()
}

/// `paths("spline", control_points, ...)`: the samples of the spline through or along the
/// `(N, 3)` control points (m, in `base`), on the horizontal board through the first sample.
fn spline_paths<'py>(
    py: Python<'py>,
    source: &Bound<'py, PyAny>,
    through: bool,
    samples: Option<usize>,
    spacing_mm: Option<f64>,
    max_samples: usize,
) -> PyResult<Vec<Bound<'py, PyArrayDyn<f64>>>> {
    let a = floats(py, source, "source")?;
    let control: Vec<[f64; 3]> = match a.shape() {
        [_, 3] => a
            .as_slice()?
            .chunks(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
        shape => {
            return Err(value_error(format!(
                "source: expected (N, 3) control points in base, m, got shape {shape:?}"
            )));
        }
    };
    let curve =
        spline::curve(&control, through).map_err(|e| value_error(format!("source: {e}")))?;
    let count = match (samples, spacing_mm) {
        (Some(_), Some(_)) => {
            return Err(value_error("samples, spacing_mm: give one of them"));
        }
        (_, Some(mm)) => {
            let spacing_m = ranged(mm, "spacing_mm", 0.01, 1000.0, "mm")? * 1e-3;
            counted(
                spline::samples_for_spacing(curve.as_ref(), spacing_m),
                "spacing_mm's samples",
                max_samples,
                "max_samples",
            )?
        }
        (samples, None) => {
            let n = samples.unwrap_or(100);
            if n < 2 {
                return Err(value_error(format!("samples: must be at least 2, got {n}")));
            }
            counted(n as f64, "samples", max_samples, "max_samples")?
        }
    };
    let samples_m: Vec<Vec3> = py.allow_threads(|| {
        spline::sample_by_arc_length(curve.as_ref(), count)
            .iter()
            .map(|p| Vec3::from(*p))
            .collect()
    });
    // The board coordinates of the samples (the pen's orientation and lift play no part).
    let on_board = plan::SampledCurve {
        samples: &samples_m,
        rotation: nalgebra::Rotation3::identity(),
        lift_m: drawing::PEN_UP_M,
    }
    .on_board();
    strokes_in_mm(py, &[on_board])
}

/// `draw(strokes, method="ik", *, board=None, pen_up_mm=3.0, start_joints=None)`: strokes in
/// board millimetres (a list of `(K, 2)` arrays, as `paths` gives them) drawn where they are
/// on the board, in the order given, on the built-in simulated UR5 with the pen, as `urdraw
/// draw` draws a picture's strokes. Returns `(record, states)` as `draw_t` does.
#[pyfunction]
#[pyo3(signature = (
    strokes, method = "ik", *, board = None, pen_up_mm = drawing::DRAWING_PEN_UP_M * 1e3,
    start_joints = None,
    max_points = drawing::MAX_POINTS
))]
pub(crate) fn draw<'py>(
    py: Python<'py>,
    strokes: &Bound<'py, PyAny>,
    method: &str,
    board: Option<&Bound<'py, PyAny>>,
    pen_up_mm: f64,
    start_joints: Option<&Bound<'py, PyAny>>,
    max_points: usize,
) -> PyResult<Run<'py>> {
    let method = self::method(method)?;
    let arm = Arm::ur5_with_pen();
    let mut strokes_m: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut points = 0usize;
    for (k, stroke) in strokes.try_iter()?.enumerate() {
        let what = format!("strokes[{k}]");
        let a = floats(py, &stroke?, &what)?;
        let [n, 2] = a.shape() else {
            return Err(value_error(format!(
                "{what}: expected shape (K, 2), board mm, got {:?}",
                a.shape()
            )));
        };
        points = points.saturating_add(*n);
        counted(
            points as f64,
            "the strokes' points",
            max_points,
            "max_points",
        )?;
        let data = a.as_slice()?;
        if let Some(v) = data.iter().find(|v| v.abs() > 2000.0) {
            return Err(value_error(format!(
                "{what}: {} mm is off any board a UR reaches (at most 2000 mm from its origin)",
                short(*v)
            )));
        }
        if *n > 0 {
            strokes_m.push(data.chunks(2).map(|p| [p[0] * 1e-3, p[1] * 1e-3]).collect());
        }
    }
    if strokes_m.is_empty() {
        return Err(value_error("strokes: nothing to draw"));
    }
    let placement = arm.placement(py, board, pen_up_mm)?;
    let q_start = start_joints
        .map(|q| arm.joints(py, q, "start_joints"))
        .transpose()?;
    let det_threshold = DriveOptions::new(method).controller.det_threshold;
    let (record, states) = py
        .allow_threads(|| {
            let q_start = match q_start {
                Some(q) => q,
                None => drawing::start_above_origin(&arm.ctx(), &placement, det_threshold)
                    .map_err(|e| format!("board: {e}"))?,
            };
            let start_pose = fk::base_from_tcp(&arm.model, &arm.pen, &q_start);
            let plan = plan::from_strokes(&placement, &strokes_m, &start_pose);
            arm.simulate(&plan, q_start, method)
        })
        .map_err(value_error)?;
    run_answer(py, record, states)
}
