//! `--ros2`: a run on a ROS 2 graph (`urdraw_ros2`'s node, over RustDDS). Every recorded
//! state becomes a `joint_states` message (UR's joint names; the velocity by the difference
//! to the state before) and a `tf` message (`base_link`→`tool0` by FK, `tool0`→`pen_tip`,
//! the TCP); `tf_static` has `base_link`→`board`, `urdraw/plan` the planned strokes once
//! (a line list in `board`), `urdraw/ink` the ink as it comes (a line list of the new
//! segments about ten times a second, each pen's in its colour). Stamps are the wall clock's,
//! as ROS 2 tools expect.

use urdraw_control::plan::{Board, Plan};
use urdraw_kin::{Base, DhModel, JointVector, Pose, Tcp, Tool0, fk, frame};
use urdraw_robot::RobotState;
use urdraw_ros2::action::{ActionEvent, GoalEnd, GoalKey, TrajectoryAction};
use urdraw_ros2::msg::{
    ColorRgba, Header, JointState, Marker, Point, Quaternion, TfMessage, Time, Transform,
    TransformStamped, Vector3,
};
use urdraw_ros2::msg::{
    FollowJointTrajectoryFeedback, FollowJointTrajectoryGoal, FollowJointTrajectoryResult,
    JointTrajectoryPoint,
};
use urdraw_ros2::node::{Role, Ros2Node};
use urdraw_sim_server::trajectory::{
    FollowOutcome, Following, JointTrajectory, Progress, TrajectoryPoint,
};

/// UR's joint names, as its ROS 2 driver publishes them.
pub const JOINT_NAMES: [&str; 6] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
];

/// Ink is sent every this many states (10 Hz at 500 Hz).
const INK_EVERY: usize = 50;
/// The most ink segments one message carries (more are dropped; at [`INK_EVERY`] states a
/// message, never reached).
const MAX_INK_SEGMENTS: usize = 5_000;

/// The run's messages, made from its states.
pub struct Ros2Out {
    node: Ros2Node,
    /// Whether `tf` has `base_link`→`tool0`.
    tool0_tf: bool,
    model: DhModel,
    tool0_from_tcp: Pose<Tool0, Tcp>,
    board: Board,
    /// The state before: its time and joints.
    last: Option<(f64, JointVector)>,
    /// The pen's last inking point on the board, if it was down.
    pen_down_at: Option<Point>,
    /// Ink segments not sent yet (board m), two points each.
    ink: Vec<Point>,
    ink_id: i32,
    states: usize,
    colour: ColorRgba,
}

fn now() -> Time {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    Time::from_secs(t)
}

fn header(frame: &str) -> Header {
    Header {
        stamp: now(),
        frame_id: frame.to_string(),
    }
}

fn transform<A, B>(pose: &Pose<A, B>) -> Transform {
    let t = pose.translation();
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(pose.rotation());
    Transform {
        translation: Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        rotation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// `#rrggbb` as an opaque colour (the ink's dark blue otherwise).
fn colour(hex: &str) -> ColorRgba {
    let channel = |i: usize| {
        hex.get(i..i + 2)
            .and_then(|h| u8::from_str_radix(h, 16).ok())
            .map(|v| f32::from(v) / 255.0)
    };
    match (
        hex.strip_prefix('#').map(str::len),
        channel(1),
        channel(3),
        channel(5),
    ) {
        (Some(6), Some(r), Some(g), Some(b)) => ColorRgba { r, g, b, a: 1.0 },
        _ => ColorRgba {
            r: 0.1,
            g: 0.18,
            b: 0.54,
            a: 1.0,
        },
    }
}

/// A state's `joint_states` and `tf` messages, with one stamp (so that a reader can pair
/// them): UR's joint names, `base_link`→`tool0` (from `base_from_tool0`, the FK of `q`;
/// unless `tool0_tf` is false: a `robot_state_publisher` makes it) and `tool0`→`pen_tip`.
fn state_messages(
    base_from_tool0: &Pose<Base, Tool0>,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    q: &JointVector,
    velocity: Vec<f64>,
    tool0_tf: bool,
) -> (JointState, TfMessage) {
    let stamp = now();
    let stamped = |frame: &str| Header {
        stamp,
        frame_id: frame.to_string(),
    };
    let joints = JointState {
        header: stamped("base_link"),
        name: JOINT_NAMES.iter().map(|n| n.to_string()).collect(),
        position: q.iter().copied().collect(),
        velocity,
        effort: Vec::new(),
    };
    let base_link_from_tool0 = frame::base_link_from_base() * *base_from_tool0;
    let tool0 = TransformStamped {
        header: stamped("base_link"),
        child_frame_id: "tool0".into(),
        transform: transform(&base_link_from_tool0),
    };
    let pen_tip = TransformStamped {
        header: stamped("tool0"),
        child_frame_id: "pen_tip".into(),
        transform: transform(tool0_from_tcp),
    };
    let transforms = if tool0_tf {
        vec![tool0, pen_tip]
    } else {
        vec![pen_tip]
    };
    (joints, TfMessage { transforms })
}

/// `sim-server --ros2`: the virtual controller's `joint_states`, `tf` and speed scaling (a
/// percentage, as UR's `speed_scaling_state_broadcaster` publishes it) at each control tick
/// as the control loop publishes it (`SimServer::states_after`: each tick's state once its
/// program step is in it; a thread more than 0.5 s behind loses the oldest), and its
/// `FollowJointTrajectory` action ([`Goals`]), until `stop`.
pub fn serve_controller(
    server: std::sync::Arc<urdraw_sim_server::server::SimServer>,
    namespace: &str,
    tool0_tf: bool,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> Result<std::thread::JoinHandle<()>, urdraw_ros2::node::Ros2Error> {
    let domain = urdraw_ros2::node::domain_from_env()?;
    let mut node = Ros2Node::start(domain, namespace, Role::Controller)?;
    let mut goals = Goals {
        action: node.trajectory_action()?,
        active: None,
    };
    Ok(std::thread::spawn(move || {
        let mut last_tick = server.with_state(|s| s.ticks).saturating_sub(1);
        let (model, tool0_from_tcp) = server.with_state(|s| (s.model.clone(), s.tool0_from_tcp));
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            // Every published tick (the last 0.5 s of them at most, if this thread fell
            // behind), waiting at most 1 ms for one so that the goals are served meanwhile.
            for (tick, s) in server.states_after(last_tick, std::time::Duration::from_millis(1)) {
                last_tick = tick;
                let base_from_tool0 = fk::base_from_tool0(&model, &s.q);
                let (joints, tf) = state_messages(
                    &base_from_tool0,
                    &tool0_from_tcp,
                    &s.q,
                    s.qd.iter().copied().collect(),
                    tool0_tf,
                );
                node.joint_state(joints);
                node.tf(tf);
                node.speed_scaling(s.speed_slider * 100.0);
            }
            goals.serve(&server);
        }
        goals.end_active("the controller stopped");
        let failed = (node.failed, goals.action.failed);
        if failed != (0, 0) {
            errln!(
                "sim-server: warning: --ros2: {} messages could not be written, {} action requests or replies failed",
                failed.0,
                failed.1
            );
        }
        // The action's endpoints before the node's participant (see `Ros2Node`).
        drop(goals);
        drop(node);
    }))
}

/// Feedback is published at most this often while a goal runs (100 Hz).
const FEEDBACK_PERIOD: std::time::Duration = std::time::Duration::from_millis(10);

/// The goal the controller follows.
struct ActiveGoal {
    id: GoalKey,
    following: std::sync::Arc<Following>,
    /// A client asked to cancel it (otherwise a cancel was a newer goal's).
    canceled_by_client: bool,
    last_feedback: Option<std::time::Instant>,
}

/// The virtual controller's `FollowJointTrajectory` goals: each new goal checked
/// ([`goal_trajectory`]) and handed to the controller
/// (`SimServer::follow_trajectory`, which checks it against the limits from where the arm
/// stands and preempts the goal before it), its feedback at [`FEEDBACK_PERIOD`] and its end
/// as `control_msgs` codes it:
/// - a goal the controller cannot follow (its joints, its form, its limits, the robot not
///   running or running a program): `ABORTED`, `INVALID_GOAL`, nothing moved, and the
///   reason in `error_string`;
/// - followed to its end: `SUCCEEDED`, `SUCCESSFUL`;
/// - cancelled by a client, or preempted by a newer goal: `CANCELED` once the arm is at rest;
/// - stopped on the way (a protective stop, an emergency stop, the dashboard, another
///   program): `ABORTED`, `PATH_TOLERANCE_VIOLATED`, with the controller's reason.
struct Goals {
    action: TrajectoryAction,
    active: Option<ActiveGoal>,
}

impl Goals {
    fn serve(&mut self, server: &urdraw_sim_server::server::SimServer) {
        for event in self.action.poll() {
            match event {
                ActionEvent::Goal { id, goal } => {
                    let followed = goal_trajectory(&goal)
                        .and_then(|t| server.follow_trajectory(&t).map_err(|e| e.to_string()));
                    match followed {
                        Ok(following) => {
                            // The goal before it was cancelled for it.
                            self.end_active("preempted by a newer goal");
                            self.action.executing(&id);
                            self.active = Some(ActiveGoal {
                                id,
                                following,
                                canceled_by_client: false,
                                last_feedback: None,
                            });
                        }
                        Err(reason) => {
                            // A goal before it may have been stopped for it all the same.
                            if self
                                .active
                                .as_ref()
                                .is_some_and(|a| a.following.outcome().is_some())
                            {
                                self.end_active("preempted by a newer goal");
                            }
                            // ACCEPTED → EXECUTING → ABORTED, as ROS 2's goal states go.
                            self.action.executing(&id);
                            self.action.finish(
                                &id,
                                GoalEnd::Aborted,
                                FollowJointTrajectoryResult {
                                    error_code: FollowJointTrajectoryResult::INVALID_GOAL,
                                    error_string: reason,
                                },
                            );
                        }
                    }
                }
                ActionEvent::Cancel { id } => match &mut self.active {
                    Some(a) if a.id == id => {
                        a.following.cancel();
                        a.canceled_by_client = true;
                    }
                    // Accepted and not followed: it has ended already.
                    _ => {}
                },
            }
        }
        let Some(a) = &mut self.active else {
            return;
        };
        if a.following.outcome().is_some() {
            self.end_active("");
            return;
        }
        if a.last_feedback
            .is_some_and(|t| t.elapsed() < FEEDBACK_PERIOD)
        {
            return;
        }
        a.last_feedback = Some(std::time::Instant::now());
        let feedback = feedback(&a.following.progress());
        let id = a.id;
        self.action.feedback(&id, feedback);
    }

    /// Ends the active goal as its trajectory ended (`why` if it has not: the controller
    /// stopped, or a newer goal preempted it and it was cancelled).
    fn end_active(&mut self, why: &str) {
        let Some(a) = self.active.take() else {
            return;
        };
        let code = |error_code: i32, error_string: String| FollowJointTrajectoryResult {
            error_code,
            error_string,
        };
        let (end, result) = match a.following.outcome() {
            Some(FollowOutcome::Succeeded) => (
                GoalEnd::Succeeded,
                code(FollowJointTrajectoryResult::SUCCESSFUL, String::new()),
            ),
            Some(FollowOutcome::Canceled) => (
                GoalEnd::Canceled,
                code(
                    FollowJointTrajectoryResult::SUCCESSFUL,
                    if a.canceled_by_client || why.is_empty() {
                        "canceled: the arm was brought to rest".into()
                    } else {
                        format!("canceled: {why}")
                    },
                ),
            ),
            Some(FollowOutcome::Aborted(reason)) => (
                GoalEnd::Aborted,
                code(FollowJointTrajectoryResult::PATH_TOLERANCE_VIOLATED, reason),
            ),
            None => {
                a.following.cancel();
                (
                    GoalEnd::Aborted,
                    code(
                        FollowJointTrajectoryResult::PATH_TOLERANCE_VIOLATED,
                        why.to_string(),
                    ),
                )
            }
        };
        self.action.finish(&a.id, end, result);
    }
}

/// A goal's trajectory in the controller's joint order: its joints must be UR's six names,
/// each once, in any order; each point has a position for each, and velocities and
/// accelerations for each or none (efforts are not used: the arm is position-controlled);
/// no multi-DOF joints. The header's stamp is not used: a goal starts when it comes, and
/// its tolerances are met by a kinematic arm that follows its commands exactly (what stops
/// it on the way is a protective stop: `PATH_TOLERANCE_VIOLATED`).
fn goal_trajectory(goal: &FollowJointTrajectoryGoal) -> Result<JointTrajectory, String> {
    let multi = &goal.multi_dof_trajectory;
    if !multi.joint_names.is_empty() || !multi.points.is_empty() {
        return Err("the goal has a multi-DOF trajectory, and a UR has no multi-DOF joints".into());
    }
    let names = &goal.trajectory.joint_names;
    // Where each of the controller's joints is among the goal's.
    let mut index = [usize::MAX; 6];
    for (k, name) in names.iter().enumerate() {
        let Some(j) = JOINT_NAMES.iter().position(|n| n == name) else {
            return Err(format!(
                "joint `{name}` is not one of the controller's ({})",
                JOINT_NAMES.join(", ")
            ));
        };
        if index[j] != usize::MAX {
            return Err(format!("joint `{name}` is given twice"));
        }
        index[j] = k;
    }
    if let Some(j) = index.iter().position(|i| *i == usize::MAX) {
        return Err(format!("the goal has no joint `{}`", JOINT_NAMES[j]));
    }
    let points = &goal.trajectory.points;
    if points.len() > urdraw_sim_server::trajectory::MAX_POINTS {
        return Err(format!(
            "the trajectory has {} points, over {}",
            points.len(),
            urdraw_sim_server::trajectory::MAX_POINTS
        ));
    }
    let mut out = JointTrajectory::default();
    for (i, p) in points.iter().enumerate() {
        let field = |values: &[f64], what: &str| match values.len() {
            0 => Ok(None),
            n if n == names.len() => Ok(Some(JointVector::from_fn(|j, _| values[index[j]]))),
            n => Err(format!(
                "point {i} has {n} {what} for {} joints",
                names.len()
            )),
        };
        out.points.push(TrajectoryPoint {
            time_from_start_secs: p.time_from_start.as_secs(),
            positions: field(&p.positions, "positions")?
                .ok_or_else(|| format!("point {i} has no positions"))?,
            velocities: field(&p.velocities, "velocities")?,
            accelerations: field(&p.accelerations, "accelerations")?,
        });
    }
    Ok(out)
}

/// A goal's feedback: where the trajectory is, where the arm is, and the difference, in
/// UR's joint order.
fn feedback(p: &Progress) -> FollowJointTrajectoryFeedback {
    let values = |v: &JointVector| v.iter().copied().collect::<Vec<f64>>();
    let at = urdraw_ros2::msg::Duration::from_secs(p.time_from_start_secs);
    let point =
        |q: &JointVector, qd: &JointVector, qdd: Option<&JointVector>| JointTrajectoryPoint {
            positions: values(q),
            velocities: values(qd),
            accelerations: qdd.map(values).unwrap_or_default(),
            effort: Vec::new(),
            time_from_start: at,
        };
    FollowJointTrajectoryFeedback {
        header: header("base_link"),
        joint_names: JOINT_NAMES.iter().map(|n| n.to_string()).collect(),
        desired: point(&p.desired.q, &p.desired.qd, Some(&p.desired.qdd)),
        actual: point(&p.actual_q, &p.actual_qd, None),
        error: point(
            &(p.desired.q - p.actual_q),
            &(p.desired.qd - p.actual_qd),
            None,
        ),
        ..FollowJointTrajectoryFeedback::default()
    }
}

fn line_list(ns: &str, id: i32, points: Vec<Point>, width_m: f64, color: ColorRgba) -> Marker {
    Marker {
        header: header("board"),
        ns: ns.to_string(),
        id,
        kind: Marker::LINE_LIST,
        action: Marker::ADD,
        scale: Vector3 {
            x: width_m,
            y: 0.0,
            z: 0.0,
        },
        color,
        points,
        ..Marker::default()
    }
}

impl Ros2Out {
    /// The node in the settings' namespace on `ROS_DOMAIN_ID`'s domain; `tf_static`, the
    /// plan and the robot as it stands (`q_now`) sent, and the readers there are waited for
    /// ([`Ros2Node::wait_for_readers`], at most the settings' wait, until SIGINT or
    /// SIGTERM): a warning when some were matched but did not acknowledge in time.
    pub fn start(
        settings: &crate::config::Ros2Settings,
        model: &DhModel,
        tool0_from_tcp: &Pose<Tool0, Tcp>,
        plan: &Plan,
        q_now: &JointVector,
    ) -> Result<Ros2Out, urdraw_ros2::node::Ros2Error> {
        let domain = urdraw_ros2::node::domain_from_env()?;
        let mut node = Ros2Node::start(domain, &settings.namespace, Role::Drawing)?;
        let base_link_from_board = frame::base_link_from_base() * plan.board.base_from_board;
        node.tf_static(TfMessage {
            transforms: vec![TransformStamped {
                header: header("base_link"),
                child_frame_id: "board".into(),
                transform: transform(&base_link_from_board),
            }],
        });
        let on_board = |i: usize| {
            let p = plan
                .board
                .to_board(&plan.waypoints[i].base_from_tcp.origin())
                .coords;
            Point {
                x: p.x,
                y: p.y,
                z: p.z,
            }
        };
        let mut planned = Vec::new();
        for i in 1..plan.waypoints.len() {
            if plan.waypoints[i - 1].on_board && plan.waypoints[i].on_board {
                planned.push(on_board(i - 1));
                planned.push(on_board(i));
            }
        }
        let faint = ColorRgba {
            r: 0.6,
            g: 0.67,
            b: 0.73,
            a: 0.6,
        };
        node.plan(line_list("urdraw/plan", 0, planned, 0.0004, faint));
        let base_from_tool0 = fk::base_from_tool0(model, q_now);
        let (joints, tf) = state_messages(
            &base_from_tool0,
            tool0_from_tcp,
            q_now,
            vec![0.0; 6],
            settings.tool0_tf,
        );
        node.joint_state(joints);
        node.tf(tf);
        let (matched, acknowledged) =
            node.wait_for_readers(settings.wait, &|| crate::signals::received().is_some());
        if matched.iter().any(|m| *m > 0) && !acknowledged {
            errln!(
                "urdraw: warning: --ros2: the ROS 2 readers did not acknowledge within --ros2-wait-s {} s: the first states may not reach them",
                settings.wait.as_secs_f64()
            );
        }
        Ok(Ros2Out {
            node,
            tool0_tf: settings.tool0_tf,
            model: model.clone(),
            tool0_from_tcp: *tool0_from_tcp,
            board: plan.board,
            last: None,
            pen_down_at: None,
            ink: Vec::new(),
            ink_id: 0,
            states: 0,
            colour: colour(""),
        })
    }

    /// A new method's run: its ink starts afresh (after the last one's is sent).
    pub fn new_run(&mut self) {
        self.send_ink();
        self.last = None;
        self.pen_down_at = None;
    }

    /// The pen of `hex` is in the holder from now on.
    pub fn pen(&mut self, hex: &str) {
        self.send_ink();
        self.colour = colour(hex);
    }

    /// One recorded state.
    pub fn state(&mut self, s: &RobotState) {
        let velocity: Vec<f64> = match &self.last {
            Some((t, q)) if s.t_secs > *t => ((s.q - q) / (s.t_secs - t)).iter().copied().collect(),
            _ => vec![0.0; 6],
        };
        self.last = Some((s.t_secs, s.q));
        // One FK for the tf and the ink.
        let base_from_tool0 = fk::base_from_tool0(&self.model, &s.q);
        let (joints, tf) = state_messages(
            &base_from_tool0,
            &self.tool0_from_tcp,
            &s.q,
            velocity,
            self.tool0_tf,
        );
        self.node.joint_state(joints);
        self.node.tf(tf);
        // The ink, as the run's trace sees it.
        let pen = base_from_tool0 * self.tool0_from_tcp;
        let b = self.board.to_board(&pen.origin()).coords;
        let down = urdraw_robot::inks(b.z, s.contact_force_n, urdraw_robot::DEFAULT_INK_DISTANCE_M);
        let here = Point {
            x: b.x,
            y: b.y,
            z: 0.0,
        };
        if down {
            if let Some(from) = self.pen_down_at
                && self.ink.len() < 2 * MAX_INK_SEGMENTS
            {
                self.ink.push(from);
                self.ink.push(here);
            }
            self.pen_down_at = Some(here);
        } else {
            self.pen_down_at = None;
        }
        self.states += 1;
        if self.states.is_multiple_of(INK_EVERY) {
            self.send_ink();
        }
    }

    fn send_ink(&mut self) {
        if self.ink.is_empty() {
            return;
        }
        let points = std::mem::take(&mut self.ink);
        self.ink_id += 1;
        let marker = line_list("urdraw/ink", self.ink_id, points, 0.0005, self.colour);
        self.node.ink(marker);
    }

    /// Messages that could not be written so far.
    pub fn failed(&self) -> usize {
        self.node.failed
    }
}
