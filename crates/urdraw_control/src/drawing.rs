//! A drawing placed on its board and planned: the strokes of a source (pixels, SVG user
//! units, font units, board metres) fitted into the drawing's rectangle, cleaned up and
//! ordered from where the pen starts, then the plan that draws them. This is what
//! `urdraw draw image|svg|text` runs and `urdraw paths` prints, and what the Python
//! package's `paths` and `draw` call, so that the three agree stroke for stroke.
//!
//! The steps, in order:
//! 1. the start configuration: the one given, or the safe IK solution for the pen above the
//!    board origin nearest the T's start joints ([`start_above_origin`]);
//! 2. where the pen starts on the board (the start configuration's pen, projected on the
//!    board): the ordering starts there;
//! 3. the pipeline ([`Pipeline::run`]) with that origin: fit, simplify, merge, order, decimate;
//! 4. the plan ([`plan::from_strokes`]) from the start configuration's pen pose.

use urdraw_kin::{Base, JointVector, Pose, Tcp, Vec3, fk};
use urdraw_path::drawing::{Drawing, FitError, Pipeline, Stats};

use crate::controller::{self, ControlError, StepContext};
use crate::plan::{self, PenSpan, Placement, PlacementError, Plan, Waypoint};
use crate::task_t;

/// The pen's hop between the strokes of a picture, an SVG or a text when none is given, m:
/// a pen plotter's few millimetres (the original project lifted a picture's pen 50 mm, which
/// made a picture of dots three quarters lifting and lowering). Measured from the surface
/// the drawing is planned on (a calibrated board's touched surface where there is one).
pub const DRAWING_PEN_UP_M: f64 = 0.003;
/// The pen's lift before and after a spline, and between the T's strokes, when none is
/// given, m.
pub const PEN_UP_M: f64 = 0.02;
/// The most points a drawing may have once cleaned up (its waypoints), by default; as
/// traced or read, before the clean-up, ten times as many.
pub const MAX_POINTS: usize = 200_000;
/// The most strokes a drawing may have as traced or read, by default (ordering them costs
/// the square of their number).
pub const MAX_STROKES: usize = 20_000;

/// A drawing on its board, planned.
#[derive(Clone, Debug)]
pub struct PlacedDrawing {
    /// The plan from the start configuration.
    pub plan: Plan,
    /// Where the robot starts, rad.
    pub q_start: JointVector,
    /// The strokes as drawn, board `(x, y)`, m.
    pub strokes_on_board_m: Vec<Vec<[f64; 2]>>,
    /// Their statistics, m; the pen-up travel starts where the pen starts.
    pub stats: Stats,
    /// Each stroke's pen (an index into the source's pens; all 0 for a drawing of one pen),
    /// the strokes pen by pen in the pens' order.
    pub pen_of: Vec<usize>,
    /// Each pen drawn, in order, with its strokes' statistics (m; its pen-up travel from
    /// where its ordering started: the start, the end of the pen before it, or below the pen
    /// change).
    pub pen_stats: Vec<(usize, Stats)>,
}

/// Why a drawing cannot be placed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DrawingError {
    /// No start configuration for the pen above the board origin.
    #[error(
        "no start above the board origin, ({:.4}, {:.4}, {:.4}) m in base: {error}",
        above_origin_m.x,
        above_origin_m.y,
        above_origin_m.z
    )]
    Start {
        /// Where the pen was sought, m in `base`.
        above_origin_m: Vec3,
        /// Why IK found none.
        error: ControlError,
    },
    /// The strokes do not fit the rectangle (or there are none).
    #[error(transparent)]
    Fit(#[from] FitError),
}

/// The board points a drawing goes on when none are taught: the pen positions at the T's
/// start and end joints (a horizontal board, x from the first toward the second).
pub fn default_board_points(
    model: &urdraw_kin::DhModel,
    tool0_from_tcp: &Pose<urdraw_kin::Tool0, Tcp>,
) -> [Vec3; 2] {
    [task_t::default_start_joints(), task_t::default_end_joints()]
        .map(|q| fk::base_from_tcp(model, tool0_from_tcp, &q).translation())
}

/// The board through taught `points` in `base` (m: origin, x point, optional +y point), the
/// pen at `pen_rotation` (default: straight into the board), `pen_up_m` above it between
/// strokes.
pub fn placement(
    points: &[Vec3],
    pen_rotation: Option<nalgebra::Rotation3<f64>>,
    pen_up_m: f64,
) -> Result<Placement, PlacementError> {
    let board = plan::board_through(points)?;
    Ok(Placement {
        pen_rotation: pen_rotation.unwrap_or_else(|| plan::pen_down_rotation(&board)),
        board,
        pen_up_m,
        height_map: None,
    })
}

/// The start configuration when none is given: the safe IK solution for the pen
/// `pen_up_m` above the board origin nearest the T's start joints
/// ([`controller::taught_joints`]).
pub fn start_above_origin(
    ctx: &StepContext<'_>,
    placement: &Placement,
    det_threshold: f64,
) -> Result<JointVector, DrawingError> {
    let above_origin = placement.pose_at([0.0, 0.0], placement.pen_up_m);
    controller::taught_joints(
        ctx,
        &above_origin,
        &task_t::default_start_joints(),
        det_threshold,
    )
    .map_err(|error| DrawingError::Start {
        above_origin_m: above_origin.translation(),
        error,
    })
}

/// `source` placed on `placement`'s board by `pipeline` (its `origin_m` is replaced by where
/// the pen starts) and planned from `q_start` (default: [`start_above_origin`]).
pub fn place(
    ctx: &StepContext<'_>,
    placement: &Placement,
    q_start: Option<JointVector>,
    pipeline: &Pipeline,
    source: &Drawing,
    det_threshold: f64,
) -> Result<PlacedDrawing, DrawingError> {
    let pen_of = vec![0; source.strokes.len()];
    let pens = Pens {
        of: &pen_of,
        ..Pens::default()
    };
    place_pens(
        ctx,
        placement,
        q_start,
        pipeline,
        source,
        &pens,
        det_threshold,
    )
}

/// How high above the board origin the arm holds the pen for a pen change when no place is
/// given (`--pen-change-joints`), m: out of the way of the drawing, within a hand's reach.
pub const PEN_CHANGE_HEIGHT_M: f64 = 0.1;

/// The pens of a drawing (an SVG's colours or layers).
#[derive(Clone, Copy, Debug, Default)]
pub struct Pens<'a> {
    /// Each source stroke's pen: an index into `colours`.
    pub of: &'a [usize],
    /// Each pen's colour, `#rrggbb`. Empty for a source with no pens of its own (a picture,
    /// a text): its plan has no [`PenSpan`]s.
    pub colours: &'a [String],
    /// What the operator is told of each pen (`#d62728, layer Outline`); its colour where
    /// this has none.
    pub labels: &'a [String],
    /// Where the pen is held for a pen change, in `base` (default: [`PEN_CHANGE_HEIGHT_M`]
    /// above the board origin, the pen as it draws).
    pub change_at: Option<Pose<Base, Tcp>>,
}

/// The pen pose of a pen change when none is given: [`PEN_CHANGE_HEIGHT_M`] above the board
/// origin.
pub fn default_pen_change(placement: &Placement) -> Pose<Base, Tcp> {
    placement.pose_at([0.0, 0.0], PEN_CHANGE_HEIGHT_M)
}

/// [`place`] for a drawing of several pens (`pens.of`: each source stroke's pen): the whole
/// drawing is fitted as one (its frame, unless `pipeline` has one, is all the strokes'
/// bounds, so that each pen's strokes land where they are among the others, also when only
/// some pens are given), then each pen's strokes are cleaned up and ordered on their own,
/// pen by pen in the pens' order. The first pen's ordering starts where the pen starts.
/// With colours and more than one pen, the plan stops at a `pen K change` waypoint (at
/// `pens.change_at`) before each next pen's strokes, whose ordering starts below it; the
/// plan's [`Plan::pens`] say which pen draws where.
pub fn place_pens(
    ctx: &StepContext<'_>,
    placement: &Placement,
    q_start: Option<JointVector>,
    pipeline: &Pipeline,
    source: &Drawing,
    pens: &Pens<'_>,
    det_threshold: f64,
) -> Result<PlacedDrawing, DrawingError> {
    let q_start = match q_start {
        Some(q) => q,
        None => start_above_origin(ctx, placement, det_threshold)?,
    };
    let start_pose = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, &q_start);
    let origin_m = plan::on_board(&placement.board, &start_pose);
    let change_pose = pens
        .change_at
        .unwrap_or_else(|| default_pen_change(placement));
    let change_m = plan::on_board(&placement.board, &change_pose);
    let frame = pipeline.frame.or(source.bounds());
    // The pens with something to draw, in order.
    let mut drawn: Vec<usize> = pens
        .of
        .iter()
        .zip(&source.strokes)
        .filter(|(_, s)| !s.is_empty())
        .map(|(p, _)| *p)
        .collect();
    drawn.sort_unstable();
    drawn.dedup();
    let changes = !pens.colours.is_empty() && drawn.len() > 1;
    let mut strokes: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut placed_pen_of: Vec<usize> = Vec::new();
    let mut first_strokes: Vec<usize> = Vec::new();
    let mut pen_stats: Vec<(usize, Stats)> = Vec::new();
    let mut stats = Stats::default();
    let mut at = origin_m;
    for (k, &pen) in drawn.iter().enumerate() {
        if changes && k > 0 {
            // Over to the pen change, then on from below it.
            stats.pen_up_length += dist(&at, &change_m);
            at = change_m;
        }
        let own = Drawing::new(
            source
                .strokes
                .iter()
                .zip(pens.of)
                .filter(|(_, p)| **p == pen)
                .map(|(s, _)| s.clone())
                .collect(),
        );
        let drawing = Pipeline {
            origin_m: at,
            frame,
            ..*pipeline
        }
        .run(&own)?;
        let own_stats = drawing.stats(Some(at));
        stats.strokes += own_stats.strokes;
        stats.points += own_stats.points;
        stats.pen_down_length += own_stats.pen_down_length;
        stats.pen_up_length += own_stats.pen_up_length;
        pen_stats.push((pen, own_stats));
        if let Some(last) = drawing.strokes.last().and_then(|s| s.last()) {
            at = *last;
        }
        first_strokes.push(strokes.len());
        placed_pen_of.extend(std::iter::repeat_n(pen, drawing.strokes.len()));
        strokes.extend(drawing.strokes);
    }
    if strokes.is_empty() {
        return Err(FitError::Empty.into());
    }
    let stops = if changes {
        first_strokes
            .iter()
            .enumerate()
            .skip(1)
            .map(|(k, &first)| {
                let stop = Waypoint {
                    name: format!("pen {} change", k + 1),
                    base_from_tcp: change_pose,
                    on_board: false,
                };
                (first, stop)
            })
            .collect()
    } else {
        Vec::new()
    };
    let (mut plan, stops_at) = plan::from_strokes_via(placement, &strokes, &start_pose, stops);
    if !pens.colours.is_empty() {
        // The first pen from the start; each next one from its change (every pen has
        // strokes, so every stop is placed).
        let starts = std::iter::once(0).chain(stops_at);
        plan.pens = drawn
            .iter()
            .zip(starts)
            .enumerate()
            .map(|(k, (&pen, from_waypoint))| {
                let colour = pens.colours.get(pen).cloned().unwrap_or_default();
                let label = pens.labels.get(pen).unwrap_or(&colour);
                PenSpan {
                    from_waypoint,
                    pen,
                    label: format!("pen {} of {} ({label})", k + 1, drawn.len()),
                    colour,
                    change: k > 0,
                }
            })
            .collect();
    }
    Ok(PlacedDrawing {
        plan,
        q_start,
        stats,
        strokes_on_board_m: strokes,
        pen_of: placed_pen_of,
        pen_stats,
    })
}

fn dist(a: &[f64; 2], b: &[f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}
