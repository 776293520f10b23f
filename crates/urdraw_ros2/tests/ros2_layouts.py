"""The ROS 2 messages urdraw publishes, written from their .msg definitions (ROS 2 Humble and
later) as Cyclone DDS IDL types (PyPI `cyclonedds`), serialized by Cyclone DDS's own CDR
encoder: the independent reference for urdraw_ros2's layouts.

The types are imported by the CLI's ROS 2 reader (crates/urdraw_cli/tests/ros2_reader.py).

usage: python ros2_layouts.py < messages.json
  stdin: [{"type": "sensor_msgs::msg::dds_::JointState_", "value": {...}}, ...]
  stdout: [{"type": ..., "typename": <the IDL type's name>, "hex": <CDR bytes, no header>}]
"""

import json
import sys
import typing
from dataclasses import dataclass, fields

import cyclonedds.idl.annotations as annotate
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int8, int32, sequence, uint8, uint16, uint32


def ros(package, name, interface="msg"):
    return dict(typename=f"{package}::{interface}::dds_::{name}_")


@dataclass
@annotate.final
class Time(IdlStruct, **ros("builtin_interfaces", "Time")):
    sec: int32
    nanosec: uint32


@dataclass
@annotate.final
class Duration(IdlStruct, **ros("builtin_interfaces", "Duration")):
    sec: int32
    nanosec: uint32


@dataclass
@annotate.final
class Header(IdlStruct, **ros("std_msgs", "Header")):
    stamp: Time
    frame_id: str


@dataclass
@annotate.final
class Float64(IdlStruct, **ros("std_msgs", "Float64")):
    data: float64


@dataclass
@annotate.final
class ColorRGBA(IdlStruct, **ros("std_msgs", "ColorRGBA")):
    r: float32
    g: float32
    b: float32
    a: float32


@dataclass
@annotate.final
class JointState(IdlStruct, **ros("sensor_msgs", "JointState")):
    header: Header
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


@dataclass
@annotate.final
class CompressedImage(IdlStruct, **ros("sensor_msgs", "CompressedImage")):
    header: Header
    format: str
    data: sequence[uint8]


@dataclass
@annotate.final
class Vector3(IdlStruct, **ros("geometry_msgs", "Vector3")):
    x: float64
    y: float64
    z: float64


@dataclass
@annotate.final
class Point(IdlStruct, **ros("geometry_msgs", "Point")):
    x: float64
    y: float64
    z: float64


@dataclass
@annotate.final
class Quaternion(IdlStruct, **ros("geometry_msgs", "Quaternion")):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
@annotate.final
class Pose(IdlStruct, **ros("geometry_msgs", "Pose")):
    position: Point
    orientation: Quaternion


@dataclass
@annotate.final
class Transform(IdlStruct, **ros("geometry_msgs", "Transform")):
    translation: Vector3
    rotation: Quaternion


@dataclass
@annotate.final
class TransformStamped(IdlStruct, **ros("geometry_msgs", "TransformStamped")):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
@annotate.final
class TFMessage(IdlStruct, **ros("tf2_msgs", "TFMessage")):
    transforms: sequence[TransformStamped]


@dataclass
@annotate.final
class UVCoordinate(IdlStruct, **ros("visualization_msgs", "UVCoordinate")):
    u: float32
    v: float32


@dataclass
@annotate.final
class MeshFile(IdlStruct, **ros("visualization_msgs", "MeshFile")):
    filename: str
    data: sequence[uint8]


@dataclass
@annotate.final
class Marker(IdlStruct, **ros("visualization_msgs", "Marker")):
    header: Header
    ns: str
    id: int32
    type: int32
    action: int32
    pose: Pose
    scale: Vector3
    color: ColorRGBA
    lifetime: Duration
    frame_locked: bool
    points: sequence[Point]
    colors: sequence[ColorRGBA]
    texture_resource: str
    texture: CompressedImage
    uv_coordinates: sequence[UVCoordinate]
    text: str
    mesh_resource: str
    mesh_file: MeshFile
    mesh_use_embedded_materials: bool


@dataclass
@annotate.final
class Twist(IdlStruct, **ros("geometry_msgs", "Twist")):
    linear: Vector3
    angular: Vector3


@dataclass
@annotate.final
class JointTrajectoryPoint(IdlStruct, **ros("trajectory_msgs", "JointTrajectoryPoint")):
    positions: sequence[float64]
    velocities: sequence[float64]
    accelerations: sequence[float64]
    effort: sequence[float64]
    time_from_start: Duration


@dataclass
@annotate.final
class JointTrajectory(IdlStruct, **ros("trajectory_msgs", "JointTrajectory")):
    header: Header
    joint_names: sequence[str]
    points: sequence[JointTrajectoryPoint]


@dataclass
@annotate.final
class MultiDOFJointTrajectoryPoint(IdlStruct, **ros("trajectory_msgs", "MultiDOFJointTrajectoryPoint")):
    transforms: sequence[Transform]
    velocities: sequence[Twist]
    accelerations: sequence[Twist]
    time_from_start: Duration


@dataclass
@annotate.final
class MultiDOFJointTrajectory(IdlStruct, **ros("trajectory_msgs", "MultiDOFJointTrajectory")):
    header: Header
    joint_names: sequence[str]
    points: sequence[MultiDOFJointTrajectoryPoint]


@dataclass
@annotate.final
class JointTolerance(IdlStruct, **ros("control_msgs", "JointTolerance")):
    name: str
    position: float64
    velocity: float64
    acceleration: float64


@dataclass
@annotate.final
class JointComponentTolerance(IdlStruct, **ros("control_msgs", "JointComponentTolerance")):
    joint_name: str
    component: uint16
    position: float64
    velocity: float64
    acceleration: float64


@dataclass
@annotate.final
class FollowJointTrajectory_Goal(IdlStruct, **ros("control_msgs", "FollowJointTrajectory_Goal", "action")):
    trajectory: JointTrajectory
    multi_dof_trajectory: MultiDOFJointTrajectory
    path_tolerance: sequence[JointTolerance]
    component_path_tolerance: sequence[JointComponentTolerance]
    goal_tolerance: sequence[JointTolerance]
    component_goal_tolerance: sequence[JointComponentTolerance]
    goal_time_tolerance: Duration


@dataclass
@annotate.final
class FollowJointTrajectory_Result(IdlStruct, **ros("control_msgs", "FollowJointTrajectory_Result", "action")):
    error_code: int32
    error_string: str


@dataclass
@annotate.final
class FollowJointTrajectory_Feedback(IdlStruct, **ros("control_msgs", "FollowJointTrajectory_Feedback", "action")):
    header: Header
    joint_names: sequence[str]
    desired: JointTrajectoryPoint
    actual: JointTrajectoryPoint
    error: JointTrajectoryPoint
    multi_dof_joint_names: sequence[str]
    multi_dof_desired: MultiDOFJointTrajectoryPoint
    multi_dof_actual: MultiDOFJointTrajectoryPoint
    multi_dof_error: MultiDOFJointTrajectoryPoint


@dataclass
@annotate.final
class UUID(IdlStruct, **ros("unique_identifier_msgs", "UUID")):
    uuid: array[uint8, 16]


@dataclass
@annotate.final
class GoalInfo(IdlStruct, **ros("action_msgs", "GoalInfo")):
    goal_id: UUID
    stamp: Time


@dataclass
@annotate.final
class GoalStatus(IdlStruct, **ros("action_msgs", "GoalStatus")):
    goal_info: GoalInfo
    status: int8


@dataclass
@annotate.final
class GoalStatusArray(IdlStruct, **ros("action_msgs", "GoalStatusArray")):
    status_list: sequence[GoalStatus]


@dataclass
@annotate.final
class CancelGoal_Request(IdlStruct, **ros("action_msgs", "CancelGoal_Request", "srv")):
    goal_info: GoalInfo


@dataclass
@annotate.final
class CancelGoal_Response(IdlStruct, **ros("action_msgs", "CancelGoal_Response", "srv")):
    return_code: int8
    goals_canceling: sequence[GoalInfo]


@dataclass
@annotate.final
class FollowJointTrajectory_SendGoal_Request(
        IdlStruct, **ros("control_msgs", "FollowJointTrajectory_SendGoal_Request", "action")):
    goal_id: UUID
    goal: FollowJointTrajectory_Goal


@dataclass
@annotate.final
class FollowJointTrajectory_SendGoal_Response(
        IdlStruct, **ros("control_msgs", "FollowJointTrajectory_SendGoal_Response", "action")):
    accepted: bool
    stamp: Time


@dataclass
@annotate.final
class FollowJointTrajectory_GetResult_Request(
        IdlStruct, **ros("control_msgs", "FollowJointTrajectory_GetResult_Request", "action")):
    goal_id: UUID


@dataclass
@annotate.final
class FollowJointTrajectory_GetResult_Response(
        IdlStruct, **ros("control_msgs", "FollowJointTrajectory_GetResult_Response", "action")):
    status: int8
    result: FollowJointTrajectory_Result


@dataclass
@annotate.final
class FollowJointTrajectory_FeedbackMessage(
        IdlStruct, **ros("control_msgs", "FollowJointTrajectory_FeedbackMessage", "action")):
    goal_id: UUID
    feedback: FollowJointTrajectory_Feedback


TYPES = {
    cls.__idl_typename__: cls
    for cls in [Time, Duration, Header, Float64, ColorRGBA, JointState, CompressedImage, Vector3,
                Point, Quaternion, Pose, Transform, TransformStamped, TFMessage, UVCoordinate,
                MeshFile, Marker, Twist, JointTrajectoryPoint, JointTrajectory,
                MultiDOFJointTrajectoryPoint, MultiDOFJointTrajectory, JointTolerance,
                JointComponentTolerance, FollowJointTrajectory_Goal, FollowJointTrajectory_Result,
                FollowJointTrajectory_Feedback, UUID, GoalInfo, GoalStatus, GoalStatusArray,
                CancelGoal_Request, CancelGoal_Response, FollowJointTrajectory_SendGoal_Request,
                FollowJointTrajectory_SendGoal_Response, FollowJointTrajectory_GetResult_Request,
                FollowJointTrajectory_GetResult_Response, FollowJointTrajectory_FeedbackMessage]
}


def build(kind, value):
    """`value` (JSON) as an instance of the IDL type `kind`."""
    if isinstance(kind, type) and issubclass(kind, IdlStruct):
        hints = typing.get_type_hints(kind, include_extras=True)
        missing = [f.name for f in fields(kind) if f.name not in value]
        extra = [k for k in value if k not in hints]
        if missing or extra:
            raise SystemExit(f"{kind.__name__}: missing {missing}, unknown {extra}")
        return kind(**{f.name: build(hints[f.name], value[f.name]) for f in fields(kind)})
    meta = typing.get_args(kind)
    if meta and hasattr(meta[1], "subtype"):  # sequence[T]
        return [build(meta[1].subtype, v) for v in value]
    return value


def main():
    out = []
    for item in json.load(sys.stdin):
        cls = TYPES.get(item["type"])
        if cls is None:
            raise SystemExit(f"no IDL type {item['type']}")
        data = build(cls, item["value"]).serialize()
        # The first 4 bytes are the encapsulation (CDR, little endian): the payload follows.
        if data[:2] != b"\x00\x01":
            raise SystemExit(f"{item['type']}: encapsulation {data[:4].hex()}, not CDR_LE")
        out.append({"type": item["type"], "typename": cls.__idl_typename__, "hex": data[4:].hex()})
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
