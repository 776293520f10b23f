//! `summary.json`: what was asked (task, robot, model, TCP, preset, start), what was planned
//! (`plan`, the `setup` a report needs to rebuild the run), the preflight, and one
//! [`RunRecord`] per method.
//!
//! Field order is the file's key order (alphabetical, as the files have always been written),
//! so that a summary written through these types is byte-identical to one written before
//! them. Rust names carry their units (`_secs`); the JSON keys keep theirs (`_s`).

use nalgebra::{Matrix3, Matrix4, Rotation3};
use serde::{Deserialize, Serialize};
use urdraw_control::plan::{Interpolation, Plan};
use urdraw_control::safety::SafetyConfig;
use urdraw_control::{DriveOptions, PreflightError, PreflightReport, RunReport, RunStatus};
use urdraw_kin::{DhModel, JointLimits, JointVector, Pose, Tcp, Tool0, Vec3};
use urdraw_robot::Board;

use crate::RecordError;

/// The whole of `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// Drawing statistics (drawings only: spline, image, svg, text).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drawing: Option<DrawingStats>,
    /// What was planned, for `--resume` to check it continues the same drawing (absent in
    /// runs before it existed, which cannot be resumed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<crate::Fingerprint>,
    /// The model's name as given (`ur5`, a model file's `name`).
    pub model: String,
    /// The drawing's pens (an SVG's Inkscape layers, or its stroke colours), in drawing order;
    /// absent for other drawings.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pens: Vec<PenRecord>,
    /// Every waypoint of the plan, in order.
    #[serde(default)]
    pub plan: Vec<PlanWaypoint>,
    /// What the preflight found.
    pub preflight: Preflight,
    /// `urdraw` or `matlab`.
    pub preset: String,
    /// `sim` or `ur://HOST`.
    pub robot: String,
    /// One per method run, in run order (none after a failed preflight or with `--dry-run`).
    pub runs: Vec<RunRecord>,
    /// The model, TCP, board and safety cell the run used: what a report needs to recompute
    /// the ink and the arm's frames from the recorded joints. Absent in runs older than the
    /// report.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub setup: Option<Setup>,
    /// The spline's control points and samples (`draw spline` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spline: Option<SplineRecord>,
    /// Where every method started, rad.
    pub start_joints: [f64; 6],
    /// `t`, `spline`, `image`, `svg` or `text`.
    pub task: String,
    /// How the TCP was named: `pen`, `tool0`, `custom`, `model-file`.
    pub tcp: String,
    /// The T's six waypoints (the same as `plan`; `draw t` only, for the original tables).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waypoints: Option<Vec<PlanWaypoint>>,
}

/// One waypoint of the plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanWaypoint {
    /// Its name (`start`, `stroke 3 point 2`, …).
    pub name: String,
    /// Whether the pen touches the board there.
    pub on_board: bool,
    /// The pen position in `base`, m.
    pub xyz_m: [f64; 3],
}

impl PlanWaypoint {
    /// Every waypoint of `plan`.
    pub fn all(plan: &Plan) -> Vec<PlanWaypoint> {
        plan.waypoints
            .iter()
            .map(|w| PlanWaypoint {
                name: w.name.clone(),
                on_board: w.on_board,
                xyz_m: w.base_from_tcp.translation().into(),
            })
            .collect()
    }
}

/// What the preflight found: `ok` with its estimate, or the error and its waypoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preflight {
    /// Why it failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The drawing time IK would take under the speed limits, s.
    #[serde(
        rename = "estimated_duration_s",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub estimated_duration_secs: Option<f64>,
    /// The smallest `|det J_b|` over the targets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_abs_det_jb: Option<f64>,
    /// Whether it passed.
    pub ok: bool,
    /// How many targets it checked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub targets: Option<usize>,
    /// The waypoint whose leg failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waypoint: Option<String>,
}

impl Preflight {
    /// A preflight that passed.
    pub fn passed(report: &PreflightReport) -> Self {
        Self {
            error: None,
            estimated_duration_secs: Some(report.duration_secs),
            min_abs_det_jb: Some(report.min_abs_det_jb),
            ok: true,
            targets: Some(report.targets),
            waypoint: None,
        }
    }

    /// A preflight that failed.
    pub fn failed(error: &PreflightError) -> Self {
        Self {
            error: Some(error.to_string()),
            estimated_duration_secs: None,
            min_abs_det_jb: None,
            ok: false,
            targets: None,
            waypoint: Some(error.waypoint.clone()),
        }
    }
}

/// `ok` or `failed`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatusName {
    /// Every waypoint reached.
    Ok,
    /// Stopped early (`error` says why).
    Failed,
}

/// One method's run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    /// The pen tip's pen-down path where it left no ink, m (absent when no contact force was
    /// recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_lost_m: Option<f64>,
    /// Robot time from the first command to the end, s.
    #[serde(rename = "duration_s")]
    pub duration_secs: f64,
    /// Why it stopped early (`null` when it finished).
    pub error: Option<String>,
    /// Inked length over the planned pen-down length, at most 1 (absent when no contact
    /// force was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ink_coverage: Option<f64>,
    /// Ink polylines the pen left.
    pub ink_strokes: usize,
    /// JT's inner iterations in total, when tracking (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inner_iterations: Option<usize>,
    /// Controller steps in total.
    pub iterations: usize,
    /// Commands that reached a streaming robot after it had run out of them (absent when
    /// none did).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub late_commands: Option<usize>,
    /// The largest contact force over the pen-down states, N.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_contact_force_n: Option<f64>,
    /// The largest `d_R3` over the reached waypoints, m.
    pub max_d_r3_m: f64,
    /// The largest `d_SO3` over the reached waypoints.
    pub max_d_so3: f64,
    /// The largest joint acceleration in the recorded states, rad/s² (finite differences;
    /// absent in runs before it was measured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_joint_accel_rad_per_s2: Option<f64>,
    /// The largest joint speed in the recorded states, rad/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_joint_speed_rad_per_s: Option<f64>,
    /// The pen's largest distance from its straight stroke, m.
    pub max_stroke_deviation_m: f64,
    /// The largest pen acceleration in the recorded states, m/s².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_tcp_accel_m_per_s2: Option<f64>,
    /// The largest pen speed in the recorded states, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_tcp_speed_m_per_s: Option<f64>,
    /// Notices (damping engaged, …).
    pub messages: Vec<String>,
    /// `ik`, `rr` or `jt` (also the name of its folder).
    pub method: String,
    /// The smallest `|det J_b|` over the recorded states.
    pub min_abs_det_jb: f64,
    /// The smallest contact force over the pen-down states, N.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_contact_force_n: Option<f64>,
    /// Pen-down length of the planned drawing, m.
    pub pen_down_length_m: f64,
    /// Pen-up length of the planned drawing, m.
    pub pen_up_length_m: f64,
    /// The trajectory's planned duration, s (tracked motion; absent when regulating).
    #[serde(
        default,
        rename = "planned_duration_s",
        skip_serializing_if = "Option::is_none"
    )]
    pub planned_duration_secs: Option<f64>,
    /// Safety violations that stopped a move, one line each.
    pub safety_violations: Vec<String>,
    /// Finished or not.
    pub status: RunStatusName,
    /// The planner's time-optimal bound of the same paths under the same limits, s
    /// (tracked motion).
    #[serde(
        default,
        rename = "time_optimal_duration_s",
        skip_serializing_if = "Option::is_none"
    )]
    pub time_optimal_duration_secs: Option<f64>,
    /// One per waypoint reached or attempted.
    pub waypoints: Vec<WaypointRecord>,
}

impl RunRecord {
    /// The record of `report`, whose pen left `ink_strokes` polylines.
    pub fn new(report: &RunReport, ink_strokes: usize) -> Self {
        let (status, error) = match &report.status {
            RunStatus::Ok => (RunStatusName::Ok, None),
            RunStatus::Failed(failure) => (RunStatusName::Failed, Some(failure.to_string())),
        };
        let max = |f: fn(&urdraw_control::WaypointReport) -> f64| {
            report
                .waypoints
                .iter()
                .filter(|w| w.reached)
                .map(f)
                .fold(0.0, f64::max)
        };
        let contact = report.contact;
        Self {
            contact_lost_m: contact.map(|c| c.contact_lost_m),
            duration_secs: report.duration_secs,
            error,
            ink_coverage: contact.map(|c| c.ink_coverage),
            ink_strokes,
            inner_iterations: report
                .planned_duration_secs
                .map(|_| report.inner_iterations),
            iterations: report.iterations,
            late_commands: (report.late_commands > 0).then_some(report.late_commands),
            max_contact_force_n: contact.map(|c| c.max_contact_force_n),
            max_d_r3_m: max(|w| w.d_r3_m),
            max_d_so3: max(|w| w.d_so3),
            max_joint_accel_rad_per_s2: Some(report.motion.max_joint_accel_rad_per_s2),
            max_joint_speed_rad_per_s: Some(report.motion.max_joint_speed_rad_per_s),
            max_stroke_deviation_m: report.max_stroke_deviation_m,
            max_tcp_accel_m_per_s2: Some(report.motion.max_tcp_accel_m_per_s2),
            max_tcp_speed_m_per_s: Some(report.motion.max_tcp_speed_m_per_s),
            messages: report.messages.clone(),
            method: report.method.name().to_string(),
            min_abs_det_jb: report.min_abs_det_jb,
            min_contact_force_n: contact.map(|c| c.min_contact_force_n),
            pen_down_length_m: report.pen_down_length_m,
            pen_up_length_m: report.pen_up_length_m,
            planned_duration_secs: report.planned_duration_secs,
            safety_violations: report
                .safety_violations
                .iter()
                .map(ToString::to_string)
                .collect(),
            status,
            time_optimal_duration_secs: report.time_optimal_duration_secs,
            waypoints: report
                .waypoints
                .iter()
                .map(|w| WaypointRecord {
                    d_r3_m: w.d_r3_m,
                    d_so3: w.d_so3,
                    iterations: w.iterations,
                    name: w.name.clone(),
                    reached: w.reached,
                    time_secs: w.time_secs,
                })
                .collect(),
        }
    }
}

/// How one waypoint went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointRecord {
    /// `d_R3` at arrival, m.
    pub d_r3_m: f64,
    /// `d_SO3` at arrival.
    pub d_so3: f64,
    /// Controller steps on the leg to it.
    pub iterations: usize,
    /// Its name.
    pub name: String,
    /// Whether it was reached within tolerance.
    pub reached: bool,
    /// Robot time on the leg, s.
    #[serde(rename = "time_s")]
    pub time_secs: f64,
}

/// One pen of a drawing and what it draws.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PenRecord {
    /// `#rrggbb`.
    pub colour: String,
    /// The Inkscape layer's label, when the pens are layers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layer: Option<String>,
    /// Its strokes in the drawing (0 for a pen `--pen` left out).
    pub strokes: usize,
    /// Its pen-down length on the board, m.
    pub pen_down_length_m: f64,
    /// Its pen-up travel on the board, from where the pen before it ended (or the start), m.
    pub pen_up_length_m: f64,
}

/// Drawing statistics (vpype's `stat`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrawingStats {
    /// Pen-down length on the board, m.
    pub pen_down_length_m: f64,
    /// Pen-up travel on the board between strokes (from the start point), m.
    pub pen_up_length_m: f64,
    /// Points over all strokes.
    pub points: usize,
    /// Strokes.
    pub strokes: usize,
}

/// A spline's taught control points and its samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplineRecord {
    /// The control points in `base`, m.
    pub control_points: Vec<[f64; 3]>,
    /// `bspline` or `interpolating`.
    pub kind: String,
    /// The samples in `base`, m.
    pub samples_m: Vec<[f64; 3]>,
}

/// The robot and cell a run used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Setup {
    /// The board frame in `base`, a homogeneous matrix by rows.
    pub base_from_board: [[f64; 4]; 4],
    /// The working limits and the motion style (absent in runs before they existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits: Option<LimitsRecord>,
    /// The D-H model the run used (with `--use-controller-dh`, the controller's).
    pub model: ModelRecord,
    /// The pen's orientation in `base` at the last waypoint, by rows (`null` for an empty
    /// plan).
    pub pen_rotation: Option<[[f64; 3]; 3]>,
    /// The safety cell.
    pub safety: SafetyRecord,
    /// The TCP in `tool0`, a homogeneous matrix by rows.
    pub tool0_from_tcp: [[f64; 4]; 4],
}

/// The working limits every method ran under, and how the motion was made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsRecord {
    /// How far a blended pen-down corner may pass from its vertex, m (tracked motion).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corner_tolerance_m: Option<f64>,
    /// Joint acceleration, rad/s².
    pub joint_accel_rad_per_s2: [f64; 6],
    /// Joint speed, rad/s.
    pub joint_speed_rad_per_s: [f64; 6],
    /// `tracked`, `straight` or `point-to-point`.
    pub motion: String,
    /// Pen acceleration, m/s².
    pub tcp_accel_m_per_s2: f64,
    /// Pen speed, m/s.
    pub tcp_speed_m_per_s: f64,
}

impl LimitsRecord {
    /// The limits and motion of `options`.
    pub fn new(options: &DriveOptions) -> Self {
        let corner_tolerance_m = match options.interpolation {
            Interpolation::Tracked { corner_tolerance_m } => Some(corner_tolerance_m),
            Interpolation::Straight { .. } | Interpolation::PointToPoint => None,
        };
        Self {
            corner_tolerance_m,
            joint_accel_rad_per_s2: options.limits.joint_accel_rad_per_s2,
            joint_speed_rad_per_s: options.limits.joint_speed_rad_per_s,
            motion: options.interpolation.name().to_string(),
            tcp_accel_m_per_s2: options.limits.tcp_accel_m_per_s2,
            tcp_speed_m_per_s: options.limits.tcp_speed_m_per_s,
        }
    }
}

/// A D-H model with its limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelRecord {
    /// Link lengths, m.
    pub a_m: [f64; 6],
    /// Hardware joint acceleration limits, rad/s² (absent in runs before they existed: the
    /// default then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_max_rad_per_s2: Option<[f64; 6]>,
    /// Link twists, rad.
    pub alpha_rad: [f64; 6],
    /// Link offsets, m.
    pub d_m: [f64; 6],
    /// Its name.
    pub name: String,
    /// Upper joint limits, rad.
    pub position_max_rad: [f64; 6],
    /// Lower joint limits, rad.
    pub position_min_rad: [f64; 6],
    /// Hardware joint speed limits, rad/s.
    pub speed_max_rad_per_s: [f64; 6],
    /// Joint offsets, rad.
    pub theta_offset_rad: [f64; 6],
}

/// The safety cell (SPEC §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyRecord {
    /// Upper corner of the workspace box in `table`, m.
    pub box_max_in_table_m: [f64; 3],
    /// Lower corner of the workspace box in `table`, m.
    pub box_min_in_table_m: [f64; 3],
    /// Joint sphere radii, m.
    pub joint_radii_m: [f64; 6],
    /// The working joint speed limit, rad/s.
    pub speed_limit_rad_per_s: [f64; 6],
}

fn rows4(m: &Matrix4<f64>) -> [[f64; 4]; 4] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

fn rows3(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

fn matrix4(rows: &[[f64; 4]; 4]) -> Matrix4<f64> {
    Matrix4::from_fn(|r, c| rows[r][c])
}

impl Setup {
    /// The setup of a run of `plan` with `model`, `tool0_from_tcp` and the safety cell
    /// `safety`.
    pub fn new(
        model: &DhModel,
        tool0_from_tcp: &Pose<Tool0, Tcp>,
        plan: &Plan,
        safety: &SafetyConfig,
    ) -> Self {
        let l = model.limits();
        Self {
            base_from_board: rows4(&plan.board.base_from_board.to_matrix()),
            limits: None,
            model: ModelRecord {
                a_m: *model.a_m(),
                accel_max_rad_per_s2: Some(l.accel_max_rad_per_s2),
                alpha_rad: *model.alpha_rad(),
                d_m: *model.d_m(),
                name: model.name().to_string(),
                position_max_rad: l.position_max_rad,
                position_min_rad: l.position_min_rad,
                speed_max_rad_per_s: l.speed_max_rad_per_s,
                theta_offset_rad: *model.theta_offset_rad(),
            },
            pen_rotation: plan
                .waypoints
                .last()
                .map(|w| rows3(w.base_from_tcp.rotation_matrix())),
            safety: SafetyRecord {
                box_max_in_table_m: safety.box_max_in_table_m.into(),
                box_min_in_table_m: safety.box_min_in_table_m.into(),
                joint_radii_m: safety.joint_radii_m,
                speed_limit_rad_per_s: safety.speed_limit_rad_per_s,
            },
            tool0_from_tcp: rows4(&tool0_from_tcp.to_matrix()),
        }
    }

    /// The model.
    pub fn dh_model(&self) -> Result<DhModel, RecordError> {
        let m = &self.model;
        DhModel::new(
            m.name.clone(),
            m.a_m,
            m.d_m,
            m.alpha_rad,
            m.theta_offset_rad,
            JointLimits {
                position_min_rad: m.position_min_rad,
                position_max_rad: m.position_max_rad,
                speed_max_rad_per_s: m.speed_max_rad_per_s,
                accel_max_rad_per_s2: m
                    .accel_max_rad_per_s2
                    .unwrap_or([urdraw_kin::model::UR_ACCEL_MAX_RAD_PER_S2; 6]),
            },
        )
        .map_err(|e| RecordError::invalid("setup.model", e))
    }

    /// The TCP in `tool0`.
    pub fn tool0_from_tcp(&self) -> Result<Pose<Tool0, Tcp>, RecordError> {
        Pose::try_from_matrix(&matrix4(&self.tool0_from_tcp), 1e-6)
            .map_err(|e| RecordError::invalid("setup.tool0_from_tcp", e))
    }

    /// The board.
    pub fn board(&self) -> Result<Board, RecordError> {
        Pose::try_from_matrix(&matrix4(&self.base_from_board), 1e-6)
            .map(|base_from_board| Board { base_from_board })
            .map_err(|e| RecordError::invalid("setup.base_from_board", e))
    }

    /// The pen's orientation in `base`.
    pub fn pen_rotation(&self) -> Option<Rotation3<f64>> {
        self.pen_rotation
            .map(|r| Rotation3::from_matrix_unchecked(Matrix3::from_fn(|i, j| r[i][j])))
    }

    /// The safety cell for `model` (its joint limits, the recorded box, radii and speed).
    pub fn safety(&self, model: &DhModel) -> SafetyConfig {
        let s = &self.safety;
        SafetyConfig {
            box_min_in_table_m: Vec3::from(s.box_min_in_table_m),
            box_max_in_table_m: Vec3::from(s.box_max_in_table_m),
            joint_radii_m: s.joint_radii_m,
            speed_limit_rad_per_s: s.speed_limit_rad_per_s,
            ..SafetyConfig::default_for(model)
        }
    }
}

/// Six joints as an array, rad.
pub fn joints(q: &JointVector) -> [f64; 6] {
    std::array::from_fn(|i| q[i])
}
