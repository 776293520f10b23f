//! The place-and-draw task: the letter T between two taught poses (SPEC §6), formulas exactly
//! as written there.

use urdraw_kin::{Base, JointVector, Pose, Tcp, Vec3};
use urdraw_robot::Board;

use crate::plan::{Plan, Waypoint};

/// The default taught start joints, rad, as the issue gives them (1.5708 is the taught
/// value, not π/2) (UR5, pen TCP, pen straight down, 0.05 m above base).
#[allow(clippy::approx_constant)]
pub const DEFAULT_START_JOINTS: [f64; 6] = [2.7498, -1.0955, 1.6680, 0.9983, 1.5708, -1.9626];
/// The default taught end joints: 10 cm from the start along the bar.
#[allow(clippy::approx_constant)]
pub const DEFAULT_END_JOINTS: [f64; 6] = [2.9779, -1.0733, 1.6324, 1.0117, 1.5708, -1.7345];

/// The waypoint names, in drawing order.
pub const WAYPOINT_NAMES: [&str; 6] = [
    "start",
    "end",
    "middle_up",
    "middle",
    "vertical_end",
    "vertical_end_up",
];

/// The default taught start joints as a vector.
pub fn default_start_joints() -> JointVector {
    JointVector::from(DEFAULT_START_JOINTS)
}

/// The default taught end joints as a vector.
pub fn default_end_joints() -> JointVector {
    JointVector::from(DEFAULT_END_JOINTS)
}

/// Why a T cannot be planned.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TaskError {
    /// Start and end coincide.
    #[error("the taught start and end poses are {distance_m:.2e} m apart: no bar to draw")]
    NoBar {
        /// Their distance, m.
        distance_m: f64,
    },
    /// The base axis at drawing height lies on the bar's line: the stem has no direction.
    #[error(
        "the base z axis lies on the bar's line (distance {distance_m:.2e} m): the stem has no direction"
    )]
    NoStemDirection {
        /// The distance from the base axis to the bar's line, m.
        distance_m: f64,
    },
}

/// The named points of SPEC §6, in `base`, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TPoints {
    /// `p_start`.
    pub start: Vec3,
    /// `p_end`.
    pub end: Vec3,
    /// `p_middle = (p_start + p_end)/2`.
    pub middle: Vec3,
    /// `p_middle_up = p_middle + [0, 0, lift]`.
    pub middle_up: Vec3,
    /// `p_vertical_end = p_middle + v_rej`.
    pub vertical_end: Vec3,
    /// `p_vertical_end_up = p_vertical_end + [0, 0, lift]`.
    pub vertical_end_up: Vec3,
}

/// SPEC §6 steps 1–8 with a lift of `lift_m` (0.02 in the SPEC).
pub fn t_points(p_start: &Vec3, p_end: &Vec3, lift_m: f64) -> Result<TPoints, TaskError> {
    let up = Vec3::new(0.0, 0.0, lift_m);
    let bar = p_end - p_start;
    let bar_len_sq = bar.norm_squared();
    let bar_len = bar_len_sq.sqrt();
    if bar_len < 1e-6 {
        return Err(TaskError::NoBar {
            distance_m: bar_len,
        });
    }
    let p_middle = (p_start + p_end) / 2.0;
    let p_origin_up = Vec3::new(0.0, 0.0, p_start.z);
    let v_proj = bar * (bar.dot(&(p_origin_up - p_start)) / bar_len_sq);
    let p_proj = p_start + v_proj;
    let towards_axis = p_origin_up - p_proj;
    let towards_len = towards_axis.norm();
    if towards_len < 1e-6 {
        return Err(TaskError::NoStemDirection {
            distance_m: towards_len,
        });
    }
    let v_rej = towards_axis / towards_len * bar_len;
    let p_vertical_end = p_middle + v_rej;
    Ok(TPoints {
        start: *p_start,
        end: *p_end,
        middle: p_middle,
        middle_up: p_middle + up,
        vertical_end: p_vertical_end,
        vertical_end_up: p_vertical_end + up,
    })
}

/// The T as a plan: every waypoint with the start's orientation (SPEC §6 step 9), the board
/// the horizontal plane at the start's height, its x axis along the bar and its y axis away
/// from the stem, so that a drawing of the board shows the T as it is read: bar on top, stem
/// down (base axes, which the board had before, showed it turned a quarter).
pub fn plan_t(
    base_from_start: &Pose<Base, Tcp>,
    base_from_end: &Pose<Base, Tcp>,
    lift_m: f64,
) -> Result<Plan, TaskError> {
    let p = t_points(
        &base_from_start.translation(),
        &base_from_end.translation(),
        lift_m,
    )?;
    let rotation = *base_from_start.rotation();
    let at = |name: &str, point: Vec3, on_board: bool| Waypoint {
        name: name.to_string(),
        base_from_tcp: Pose::from_parts(point, rotation),
        on_board,
    };
    Ok(Plan {
        // In WAYPOINT_NAMES' order. The end keeps its taught position but takes the start's
        // orientation.
        waypoints: WAYPOINT_NAMES
            .iter()
            .zip([
                (p.start, true),
                (p.end, true),
                (p.middle_up, false),
                (p.middle, true),
                (p.vertical_end, true),
                (p.vertical_end_up, false),
            ])
            .map(|(name, (point, on_board))| at(name, point, on_board))
            .collect(),
        board: t_board(&p),
        pens: Vec::new(),
    })
}

/// The T's board (see [`plan_t`]); base axes for a bar with no horizontal length.
fn t_board(p: &TPoints) -> Board {
    let mut along = p.end - p.start;
    along.z = 0.0;
    let Some(x) = nalgebra::Unit::try_new(along, 1e-9) else {
        return Board::horizontal(p.start.z);
    };
    let (mut x, mut y) = (x.into_inner(), Vec3::z().cross(&x));
    if y.dot(&(p.vertical_end - p.middle)) > 0.0 {
        (x, y) = (-x, -y);
    }
    Board {
        base_from_board: Pose::from_parts(
            Vec3::new(0.0, 0.0, p.start.z),
            nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
                x,
                y,
                Vec3::z(),
            ])),
        ),
    }
}
