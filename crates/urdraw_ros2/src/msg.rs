//! The ROS 2 messages urdraw publishes, field for field as their `.msg` definitions (ROS 2
//! Humble and later) declare them, so that serde in CDR (what DDS carries: XCDR1, little
//! endian, each primitive aligned to its size from the start of the data) writes exactly
//! the bytes an `rclcpp` or `rclpy` node writes. Each type knows its ROS name
//! ([`RosMessage`]); its DDS type name is `package::msg::dds_::Name_`.

use serde::{Deserialize, Serialize};

/// A ROS 2 message type: its package and name (`sensor_msgs`, `JointState`), and whether
/// it is a message or a part of an action (`msg`, `action`).
pub trait RosMessage {
    /// The package, `sensor_msgs`.
    const PACKAGE: &'static str;
    /// The message, `JointState`.
    const NAME: &'static str;
    /// `msg`; `srv` for a service's request and response; `action` for an action's goal,
    /// result and feedback and its services' requests and responses.
    const INTERFACE: &'static str = "msg";

    /// The DDS type name ROS 2 gives it: `sensor_msgs::msg::dds_::JointState_`,
    /// `control_msgs::action::dds_::FollowJointTrajectory_Goal_`.
    fn dds_type_name() -> String {
        format!(
            "{}::{}::dds_::{}_",
            Self::PACKAGE,
            Self::INTERFACE,
            Self::NAME
        )
    }
}

macro_rules! ros_message {
    ($type:ty, $package:literal, $name:literal) => {
        impl RosMessage for $type {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
        }
    };
    ($type:ty, $package:literal, $interface:ident $name:literal) => {
        impl RosMessage for $type {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
            const INTERFACE: &'static str = stringify!($interface);
        }
    };
}

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second, 0–999,999,999.
    pub nanosec: u32,
}
ros_message!(Time, "builtin_interfaces", "Time");

impl Time {
    /// `secs` (finite, within i32's seconds; clamped otherwise) as seconds and nanoseconds.
    pub fn from_secs(secs: f64) -> Time {
        let secs = if secs.is_finite() { secs } else { 0.0 };
        let whole = secs.floor().clamp(f64::from(i32::MIN), f64::from(i32::MAX));
        let nanosec = ((secs - whole) * 1e9).round().clamp(0.0, 999_999_999.0);
        Time {
            sec: whole as i32,
            nanosec: nanosec as u32,
        }
    }
}

/// `builtin_interfaces/msg/Duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}
ros_message!(Duration, "builtin_interfaces", "Duration");

impl Duration {
    /// The duration, s (a negative one has a negative `sec` and `nanosec` above it).
    pub fn as_secs(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }

    /// `secs` as seconds and nanoseconds (as [`Time::from_secs`]).
    pub fn from_secs(secs: f64) -> Duration {
        let t = Time::from_secs(secs);
        Duration {
            sec: t.sec,
            nanosec: t.nanosec,
        }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When.
    pub stamp: Time,
    /// The frame the data is in.
    pub frame_id: String,
}
ros_message!(Header, "std_msgs", "Header");

/// `std_msgs/msg/Float64`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64 {
    /// The value.
    pub data: f64,
}
ros_message!(Float64, "std_msgs", "Float64");

/// `std_msgs/msg/ColorRGBA`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRgba {
    /// Red, 0–1.
    pub r: f32,
    /// Green, 0–1.
    pub g: f32,
    /// Blue, 0–1.
    pub b: f32,
    /// Opacity, 0–1.
    pub a: f32,
}
ros_message!(ColorRgba, "std_msgs", "ColorRGBA");

/// `sensor_msgs/msg/JointState`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// The joints' names.
    pub name: Vec<String>,
    /// Their positions, rad.
    pub position: Vec<f64>,
    /// Their velocities, rad/s.
    pub velocity: Vec<f64>,
    /// Their efforts, N·m (empty: not known).
    pub effort: Vec<f64>,
}
ros_message!(JointState, "sensor_msgs", "JointState");

/// `sensor_msgs/msg/CompressedImage` (in a [`Marker`]'s texture).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Stamp and frame.
    pub header: Header,
    /// `jpeg`, `png`.
    pub format: String,
    /// The image.
    pub data: Vec<u8>,
}
ros_message!(CompressedImage, "sensor_msgs", "CompressedImage");

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}
ros_message!(Vector3, "geometry_msgs", "Vector3");

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}
ros_message!(Point, "geometry_msgs", "Point");

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}
ros_message!(Quaternion, "geometry_msgs", "Quaternion");

impl Default for Quaternion {
    /// The identity, as the message's own default.
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Where, m.
    pub position: Point,
    /// How turned.
    pub orientation: Quaternion,
}
ros_message!(Pose, "geometry_msgs", "Pose");

/// `geometry_msgs/msg/Transform`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// The child frame's origin in the parent, m.
    pub translation: Vector3,
    /// Its orientation.
    pub rotation: Quaternion,
}
ros_message!(Transform, "geometry_msgs", "Transform");

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and the parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// The child in the parent.
    pub transform: Transform,
}
ros_message!(TransformStamped, "geometry_msgs", "TransformStamped");

/// `tf2_msgs/msg/TFMessage`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}
ros_message!(TfMessage, "tf2_msgs", "TFMessage");

/// `visualization_msgs/msg/UVCoordinate`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UvCoordinate {
    /// u.
    pub u: f32,
    /// v.
    pub v: f32,
}
ros_message!(UvCoordinate, "visualization_msgs", "UVCoordinate");

/// `visualization_msgs/msg/MeshFile`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshFile {
    /// The file's name.
    pub filename: String,
    /// Its bytes.
    pub data: Vec<u8>,
}
ros_message!(MeshFile, "visualization_msgs", "MeshFile");

/// `visualization_msgs/msg/Marker`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Stamp and frame.
    pub header: Header,
    /// Its namespace.
    pub ns: String,
    /// Its id within the namespace.
    pub id: i32,
    /// What it is ([`Marker::LINE_LIST`], …).
    #[serde(rename = "type")]
    pub kind: i32,
    /// [`Marker::ADD`] (0), or 2 to delete, 3 to delete all.
    pub action: i32,
    /// Its pose in the frame.
    pub pose: Pose,
    /// Its size (a line's width: `x`), m.
    pub scale: Vector3,
    /// Its colour.
    pub color: ColorRgba,
    /// How long it lasts (0: for ever).
    pub lifetime: Duration,
    /// Whether it moves with its frame.
    pub frame_locked: bool,
    /// A line list's points, two a segment.
    pub points: Vec<Point>,
    /// Per-point colours (empty: `color`).
    pub colors: Vec<ColorRgba>,
    /// A texture's resource.
    pub texture_resource: String,
    /// A texture.
    pub texture: CompressedImage,
    /// A texture's coordinates.
    pub uv_coordinates: Vec<UvCoordinate>,
    /// Text.
    pub text: String,
    /// A mesh's resource.
    pub mesh_resource: String,
    /// A mesh.
    pub mesh_file: MeshFile,
    /// Whether a mesh uses its own materials.
    pub mesh_use_embedded_materials: bool,
}
ros_message!(Marker, "visualization_msgs", "Marker");

impl Marker {
    /// `type`: a list of line segments, two points each.
    pub const LINE_LIST: i32 = 5;
    /// `action`: add or modify.
    pub const ADD: i32 = 0;
}

/// `geometry_msgs/msg/Twist`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}
ros_message!(Twist, "geometry_msgs", "Twist");

/// `trajectory_msgs/msg/JointTrajectoryPoint`: one point of a joint trajectory, each field
/// empty or one value per joint of its trajectory's `joint_names`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    /// Positions, rad.
    pub positions: Vec<f64>,
    /// Velocities, rad/s.
    pub velocities: Vec<f64>,
    /// Accelerations, rad/s².
    pub accelerations: Vec<f64>,
    /// Efforts, N·m.
    pub effort: Vec<f64>,
    /// When, from the trajectory's start.
    pub time_from_start: Duration,
}
ros_message!(
    JointTrajectoryPoint,
    "trajectory_msgs",
    "JointTrajectoryPoint"
);

/// `trajectory_msgs/msg/JointTrajectory`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// Stamp (zero: start now) and frame.
    pub header: Header,
    /// The joints, in the order of each point's values.
    pub joint_names: Vec<String>,
    /// The points.
    pub points: Vec<JointTrajectoryPoint>,
}
ros_message!(JointTrajectory, "trajectory_msgs", "JointTrajectory");

/// `trajectory_msgs/msg/MultiDOFJointTrajectoryPoint`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDofJointTrajectoryPoint {
    /// Each joint's transform.
    pub transforms: Vec<Transform>,
    /// Each joint's velocity.
    pub velocities: Vec<Twist>,
    /// Each joint's acceleration.
    pub accelerations: Vec<Twist>,
    /// When, from the trajectory's start.
    pub time_from_start: Duration,
}
ros_message!(
    MultiDofJointTrajectoryPoint,
    "trajectory_msgs",
    "MultiDOFJointTrajectoryPoint"
);

/// `trajectory_msgs/msg/MultiDOFJointTrajectory` (planar and floating joints: a UR has none).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDofJointTrajectory {
    /// Stamp and frame.
    pub header: Header,
    /// The joints.
    pub joint_names: Vec<String>,
    /// The points.
    pub points: Vec<MultiDofJointTrajectoryPoint>,
}
ros_message!(
    MultiDofJointTrajectory,
    "trajectory_msgs",
    "MultiDOFJointTrajectory"
);

/// `control_msgs/msg/JointTolerance` (0: the server's default, −1: none).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTolerance {
    /// The joint.
    pub name: String,
    /// Position, rad.
    pub position: f64,
    /// Velocity, rad/s.
    pub velocity: f64,
    /// Acceleration, rad/s².
    pub acceleration: f64,
}
ros_message!(JointTolerance, "control_msgs", "JointTolerance");

/// `control_msgs/msg/JointComponentTolerance` (a component of a multi-DOF joint).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointComponentTolerance {
    /// The joint.
    pub joint_name: String,
    /// `X_AXIS` 1, `Y_AXIS` 2, `Z_AXIS` 3, `TRANSLATION` 4, `ROTATION` 5.
    pub component: u16,
    /// Position.
    pub position: f64,
    /// Velocity.
    pub velocity: f64,
    /// Acceleration.
    pub acceleration: f64,
}
ros_message!(
    JointComponentTolerance,
    "control_msgs",
    "JointComponentTolerance"
);

/// `control_msgs/action/FollowJointTrajectory`'s goal (Humble's, with its multi-DOF and
/// component fields).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryGoal {
    /// The trajectory of the arm's joints.
    pub trajectory: JointTrajectory,
    /// Planar and floating joints' (must be empty for a UR).
    pub multi_dof_trajectory: MultiDofJointTrajectory,
    /// Tolerances along the way.
    pub path_tolerance: Vec<JointTolerance>,
    /// Multi-DOF tolerances along the way.
    pub component_path_tolerance: Vec<JointComponentTolerance>,
    /// Tolerances at the end.
    pub goal_tolerance: Vec<JointTolerance>,
    /// Multi-DOF tolerances at the end.
    pub component_goal_tolerance: Vec<JointComponentTolerance>,
    /// How long after the trajectory's end the goal tolerance may still be met.
    pub goal_time_tolerance: Duration,
}
ros_message!(
    FollowJointTrajectoryGoal,
    "control_msgs",
    action "FollowJointTrajectory_Goal"
);

/// `control_msgs/action/FollowJointTrajectory`'s result.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryResult {
    /// [`FollowJointTrajectoryResult::SUCCESSFUL`], or one of the errors.
    pub error_code: i32,
    /// Why, for a person.
    pub error_string: String,
}
ros_message!(
    FollowJointTrajectoryResult,
    "control_msgs",
    action "FollowJointTrajectory_Result"
);

impl FollowJointTrajectoryResult {
    /// The trajectory was followed.
    pub const SUCCESSFUL: i32 = 0;
    /// The goal cannot be followed (as given, or by this controller now).
    pub const INVALID_GOAL: i32 = -1;
    /// The joints are not the controller's.
    pub const INVALID_JOINTS: i32 = -2;
    /// The header's stamp is in the past.
    pub const OLD_HEADER_TIMESTAMP: i32 = -3;
    /// The arm left the path's tolerance (or stopped on the way).
    pub const PATH_TOLERANCE_VIOLATED: i32 = -4;
    /// The arm did not end within the goal's tolerance.
    pub const GOAL_TOLERANCE_VIOLATED: i32 = -5;
}

/// `control_msgs/action/FollowJointTrajectory`'s feedback.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryFeedback {
    /// Stamp.
    pub header: Header,
    /// The joints, in the points' order.
    pub joint_names: Vec<String>,
    /// Where the trajectory is now.
    pub desired: JointTrajectoryPoint,
    /// Where the arm is.
    pub actual: JointTrajectoryPoint,
    /// `desired − actual`.
    pub error: JointTrajectoryPoint,
    /// Multi-DOF joints (none).
    pub multi_dof_joint_names: Vec<String>,
    /// Multi-DOF desired.
    pub multi_dof_desired: MultiDofJointTrajectoryPoint,
    /// Multi-DOF actual.
    pub multi_dof_actual: MultiDofJointTrajectoryPoint,
    /// Multi-DOF error.
    pub multi_dof_error: MultiDofJointTrajectoryPoint,
}
ros_message!(
    FollowJointTrajectoryFeedback,
    "control_msgs",
    action "FollowJointTrajectory_Feedback"
);

/// `unique_identifier_msgs/msg/UUID`: an action goal's id.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Uuid {
    /// Its 16 bytes.
    pub uuid: [u8; 16],
}
ros_message!(Uuid, "unique_identifier_msgs", "UUID");

/// `action_msgs/msg/GoalInfo`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalInfo {
    /// The goal.
    pub goal_id: Uuid,
    /// When it was accepted.
    pub stamp: Time,
}
ros_message!(GoalInfo, "action_msgs", "GoalInfo");

/// `action_msgs/msg/GoalStatus`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalStatus {
    /// The goal.
    pub goal_info: GoalInfo,
    /// [`GoalStatus::ACCEPTED`], … .
    pub status: i8,
}
ros_message!(GoalStatus, "action_msgs", "GoalStatus");

impl GoalStatus {
    /// Not known.
    pub const UNKNOWN: i8 = 0;
    /// Accepted, not executing yet.
    pub const ACCEPTED: i8 = 1;
    /// Executing.
    pub const EXECUTING: i8 = 2;
    /// A cancel was asked and is under way.
    pub const CANCELING: i8 = 3;
    /// Ended: reached.
    pub const SUCCEEDED: i8 = 4;
    /// Ended: cancelled.
    pub const CANCELED: i8 = 5;
    /// Ended: the server stopped it.
    pub const ABORTED: i8 = 6;
}

/// `action_msgs/msg/GoalStatusArray`: an action's `status` topic.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalStatusArray {
    /// Each goal's status.
    pub status_list: Vec<GoalStatus>,
}
ros_message!(GoalStatusArray, "action_msgs", "GoalStatusArray");

/// `action_msgs/srv/CancelGoal`'s request.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CancelGoalRequest {
    /// Which goals (a zero id: all; a stamp: those accepted at or before it).
    pub goal_info: GoalInfo,
}
ros_message!(CancelGoalRequest, "action_msgs", srv "CancelGoal_Request");

/// `action_msgs/srv/CancelGoal`'s response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CancelGoalResponse {
    /// [`CancelGoalResponse::ERROR_NONE`], … .
    pub return_code: i8,
    /// The goals now canceling.
    pub goals_canceling: Vec<GoalInfo>,
}
ros_message!(CancelGoalResponse, "action_msgs", srv "CancelGoal_Response");

impl CancelGoalResponse {
    /// The goals named are canceling.
    pub const ERROR_NONE: i8 = 0;
    /// None of them could be.
    pub const ERROR_REJECTED: i8 = 1;
    /// No such goal.
    pub const ERROR_UNKNOWN_GOAL_ID: i8 = 2;
    /// The goal has ended.
    pub const ERROR_GOAL_TERMINATED: i8 = 3;
}

/// `control_msgs/action/FollowJointTrajectory`'s `send_goal` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectorySendGoalRequest {
    /// The goal's id, the client's choice.
    pub goal_id: Uuid,
    /// The goal.
    pub goal: FollowJointTrajectoryGoal,
}
ros_message!(
    FollowJointTrajectorySendGoalRequest,
    "control_msgs",
    action "FollowJointTrajectory_SendGoal_Request"
);

/// `control_msgs/action/FollowJointTrajectory`'s `send_goal` response.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectorySendGoalResponse {
    /// Whether the goal was accepted.
    pub accepted: bool,
    /// When.
    pub stamp: Time,
}
ros_message!(
    FollowJointTrajectorySendGoalResponse,
    "control_msgs",
    action "FollowJointTrajectory_SendGoal_Response"
);

/// `control_msgs/action/FollowJointTrajectory`'s `get_result` request.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryGetResultRequest {
    /// The goal.
    pub goal_id: Uuid,
}
ros_message!(
    FollowJointTrajectoryGetResultRequest,
    "control_msgs",
    action "FollowJointTrajectory_GetResult_Request"
);

/// `control_msgs/action/FollowJointTrajectory`'s `get_result` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryGetResultResponse {
    /// The goal's status ([`GoalStatus::SUCCEEDED`], …; `UNKNOWN` for a goal not known).
    pub status: i8,
    /// Its result.
    pub result: FollowJointTrajectoryResult,
}
ros_message!(
    FollowJointTrajectoryGetResultResponse,
    "control_msgs",
    action "FollowJointTrajectory_GetResult_Response"
);

/// `control_msgs/action/FollowJointTrajectory`'s `feedback` topic.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryFeedbackMessage {
    /// The goal.
    pub goal_id: Uuid,
    /// How it goes.
    pub feedback: FollowJointTrajectoryFeedback,
}
ros_message!(
    FollowJointTrajectoryFeedbackMessage,
    "control_msgs",
    action "FollowJointTrajectory_FeedbackMessage"
);
