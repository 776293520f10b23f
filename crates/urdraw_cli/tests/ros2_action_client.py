"""A Cyclone DDS (PyPI `cyclonedds`) client of a `FollowJointTrajectory` action, written
from the ROS 2 definitions alone (the messages are ros2_layouts.py's): its services as
`rmw_cyclonedds_cpp` carries them (a request header of the client's id and a sequence number
before each request and reply) and its feedback and status topics. It drives `urdraw sim-server --ros2` and prints one JSON line.

usage: python ros2_action_client.py NAMESPACE DASHBOARD_PORT
(the domain is ROS_DOMAIN_ID's, as for urdraw)

What it does, in order, each goal's joint states recorded while it runs:
1. powers the arm on over the dashboard and reads where it stands (`joint_states`);
2. `five`: five points through which the arm goes and back, cubic (positions and
   velocities), asking the dashboard whether a program runs while it does;
3. `wrong_joint`: a goal whose third joint is `elbow`;
4. `cancel`: a long goal, cancelled after 1 s;
5. `stopped`: a long goal, the program stopped from the dashboard after 0.5 s;
6. cancels of a goal that ended and of one never sent.
"""

import json
import os
import random
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "urdraw_ros2" / "tests"))
from ros2_layouts import (  # noqa: E402
    UUID, Duration, FollowJointTrajectory_FeedbackMessage as FeedbackMessage, FollowJointTrajectory_Goal,
    FollowJointTrajectory_Result, GoalInfo, GoalStatusArray, Header, JointState, JointTrajectory,
    JointTrajectoryPoint, MultiDOFJointTrajectory, Time,
)

import cyclonedds.idl.annotations as annotate  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import int8, int64, sequence, uint64  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

ACTION = "control_msgs::action::dds_::FollowJointTrajectory_"
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint"]


@dataclass
@annotate.final
class RequestHeader(IdlStruct, typename="urdraw_test::RequestHeader"):
    guid: uint64
    seq: int64


@dataclass
@annotate.final
class SendGoalRequest(IdlStruct, typename=ACTION + "SendGoal_Request_"):
    header: RequestHeader
    goal_id: UUID
    goal: FollowJointTrajectory_Goal


@dataclass
@annotate.final
class SendGoalResponse(IdlStruct, typename=ACTION + "SendGoal_Response_"):
    header: RequestHeader
    accepted: bool
    stamp: Time


@dataclass
@annotate.final
class GetResultRequest(IdlStruct, typename=ACTION + "GetResult_Request_"):
    header: RequestHeader
    goal_id: UUID


@dataclass
@annotate.final
class GetResultResponse(IdlStruct, typename=ACTION + "GetResult_Response_"):
    header: RequestHeader
    status: int8
    result: FollowJointTrajectory_Result


@dataclass
@annotate.final
class CancelGoalRequest(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Request_"):
    header: RequestHeader
    goal_info: GoalInfo


@dataclass
@annotate.final
class CancelGoalResponse(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Response_"):
    header: RequestHeader
    return_code: int8
    goals_canceling: sequence[GoalInfo]


def dashboard(port, *commands):
    answers = []
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        f = s.makefile("rw", newline="\n")
        f.readline()  # the greeting
        for c in commands:
            f.write(c + "\n")
            f.flush()
            answers.append(f.readline().strip())
    return answers


class Client:
    def __init__(self, dp, namespace):
        base = (f"/{namespace}" if namespace else "") + "/scaled_joint_trajectory_controller/follow_joint_trajectory"
        reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100))
        latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal,
                      Policy.History.KeepLast(1))
        # What ROS 2 writes: XCDR1 (Cyclone would write XCDR2 otherwise).
        xcdr1 = Policy.DataRepresentation(use_cdrv0_representation=True)
        self.services = {}
        for name, req, rep in [("send_goal", SendGoalRequest, SendGoalResponse),
                               ("get_result", GetResultRequest, GetResultResponse),
                               ("cancel_goal", CancelGoalRequest, CancelGoalResponse)]:
            w = DataWriter(dp, Topic(dp, f"rq{base}/_action/{name}Request", req), qos=Qos(*reliable, xcdr1))
            r = DataReader(dp, Topic(dp, f"rr{base}/_action/{name}Reply", rep), qos=reliable)
            self.services[name] = (w, r)
        self.feedback = DataReader(dp, Topic(dp, f"rt{base}/_action/feedback", FeedbackMessage), qos=reliable)
        self.status = DataReader(dp, Topic(dp, f"rt{base}/_action/status", GoalStatusArray), qos=latched)
        prefix = f"rt/{namespace}/" if namespace else "rt/"
        self.joints = DataReader(dp, Topic(dp, prefix + "joint_states", JointState),
                                 qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)),
                                         Policy.History.KeepLast(5000)))
        self.guid = random.getrandbits(63)
        self.seq = 0
        self.states = []  # (time received, positions, velocities)
        self.feedbacks = []  # (time received, goal id, feedback)
        self.statuses = []

    def discovered(self, limit):
        """Until every service's request has a reader and its reply a writer, and the
        topics have writers."""
        end = time.time() + limit
        while time.time() < end:
            ok = all(w.get_matched_subscriptions() and r.get_matched_publications()
                     for w, r in self.services.values())
            ok = ok and self.feedback.get_matched_publications() and self.joints.get_matched_publications()
            if ok:
                return True
            self.pump()
            time.sleep(0.05)
        return False

    def pump(self):
        now = time.time()
        for m in self.joints.take(N=10000):
            if isinstance(m, JointState):
                self.states.append((now, list(m.position), list(m.velocity)))
        for m in self.feedback.take(N=1000):
            if isinstance(m, FeedbackMessage):
                self.feedbacks.append((now, bytes(m.goal_id.uuid), m.feedback))
        for m in self.status.take(N=100):
            if isinstance(m, GoalStatusArray):
                self.statuses.append([(bytes(s.goal_info.goal_id.uuid), s.status) for s in m.status_list])

    def call(self, name, make, limit=10.0, on_wait=None):
        """Sends a request and waits for its reply (pumping the topics meanwhile)."""
        self.seq += 1
        header = RequestHeader(guid=self.guid, seq=self.seq)
        w, r = self.services[name]
        w.write(make(header))
        end = time.time() + limit
        while time.time() < end:
            for m in r.take(N=100):
                if getattr(m, "header", None) == header:
                    return m
            self.pump()
            if on_wait:
                on_wait()
            time.sleep(0.001)
        raise SystemExit(f"no reply to {name} within {limit} s")

    def latest(self):
        self.pump()
        return self.states[-1][1]


def trajectory(names, points):
    return FollowJointTrajectory_Goal(
        trajectory=JointTrajectory(
            header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
            joint_names=names,
            points=[JointTrajectoryPoint(positions=p, velocities=v, accelerations=[], effort=[],
                                         time_from_start=Duration(sec=int(t), nanosec=int(round((t % 1) * 1e9))))
                    for t, p, v in points]),
        multi_dof_trajectory=MultiDOFJointTrajectory(
            header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""), joint_names=[], points=[]),
        path_tolerance=[], component_path_tolerance=[], goal_tolerance=[], component_goal_tolerance=[],
        goal_time_tolerance=Duration(sec=0, nanosec=0))


def run_goal(client, goal, port=None, cancel_after=None, running_until=0.0, stop_after=None):
    """Sends `goal`, asks for its result, and waits for it: what happened. With `port`, the
    dashboard is asked every 0.5 s until `running_until` s whether a program runs, and told
    to `stop` after `stop_after` s."""
    goal_id = UUID(uuid=list(random.randbytes(16)))
    first_state = len(client.states)
    first_feedback = len(client.feedbacks)
    sent = time.time()
    response = client.call("send_goal", lambda h: SendGoalRequest(header=h, goal_id=goal_id, goal=goal))
    out = {"accepted": response.accepted, "running": [], "cancel": None}
    checks = {"next": time.time() + 0.5, "cancel": cancel_after and sent + cancel_after,
              "stop": stop_after and sent + stop_after}

    def during():
        now = time.time()
        if port and now >= checks["next"] and now < sent + running_until:
            checks["next"] = now + 0.5
            out["running"].append(dashboard(port, "running")[0])
        if checks["stop"] and now >= checks["stop"]:
            checks["stop"] = None
            out["dashboard_stop"] = dashboard(port, "stop")[0]
        if checks["cancel"] and now >= checks["cancel"]:
            checks["cancel"] = None
            out["cancel_sent"] = time.time()
            reply = client.call("cancel_goal", lambda h: CancelGoalRequest(
                header=h, goal_info=GoalInfo(goal_id=goal_id, stamp=Time(sec=0, nanosec=0))))
            out["cancel"] = {"return_code": reply.return_code,
                             "canceling": [bytes(g.goal_id.uuid).hex() for g in reply.goals_canceling]}

    result = client.call("get_result", lambda h: GetResultRequest(header=h, goal_id=goal_id), limit=30.0,
                         on_wait=during)
    ended = time.time()
    end = time.time() + 0.3
    while time.time() < end:
        client.pump()
        time.sleep(0.01)
    feedbacks = [f for f in client.feedbacks[first_feedback:] if f[1] == bytes(goal_id.uuid)]
    fb_times = [f[0] for f in feedbacks]
    out.update({
        "goal_id": bytes(goal_id.uuid).hex(),
        "status": result.status,
        "error_code": result.result.error_code,
        "error_string": result.result.error_string,
        "states": [[t - sent, q, v] for t, q, v in client.states[first_state:]],
        "feedback_count": len(feedbacks),
        "feedback_span_s": (fb_times[-1] - fb_times[0]) if len(fb_times) > 1 else 0.0,
        "feedback_last": {"desired": list(feedbacks[-1][2].desired.positions),
                          "actual": list(feedbacks[-1][2].actual.positions),
                          "names": list(feedbacks[-1][2].joint_names)} if feedbacks else None,
        "took_s": ended - sent,
    })
    if "cancel_sent" in out:
        out["cancel_sent"] -= sent
    return out


def main():
    namespace = sys.argv[1].strip("/")
    port = int(sys.argv[2])
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    dp = DomainParticipant(domain)
    client = Client(dp, namespace)
    if not client.discovered(20.0):
        raise SystemExit("the action's services and topics were not discovered within 20 s")
    time.sleep(0.5)
    print(dashboard(port, "power on", "brake release"), file=sys.stderr)
    time.sleep(0.3)
    q0 = client.latest()
    # Five points, each 0.6 s after the one before (between control ticks), each joint
    # its own way (seeded): the path is no line.
    rng = random.Random(7)
    offsets = [[rng.uniform(-0.15, 0.15) for _ in range(6)] for _ in range(5)]
    speeds = [[rng.uniform(-0.1, 0.1) for _ in range(6)] for _ in range(4)] + [[0.0] * 6]
    points = [(0.6 * (i + 1) + 0.0007, [q + d for q, d in zip(q0, offsets[i])], speeds[i]) for i in range(5)]
    out = {"q0": q0, "points": [p for _, p, _ in points], "times": [t for t, _, _ in points]}
    out["five"] = run_goal(client, trajectory(JOINTS, points), port=port, running_until=points[-1][0] - 0.2)
    wrong = list(JOINTS)
    wrong[2] = "elbow"
    before = client.latest()
    out["wrong_joint"] = run_goal(client, trajectory(wrong, points))
    out["wrong_joint"]["moved_rad"] = max(abs(a - b) for a, b in zip(before, client.latest()))
    far = [(2.0, [q + 2.0 * (j == 5) for j, q in enumerate(client.latest())], [0.0] * 6)]
    out["cancel"] = run_goal(client, trajectory(JOINTS, far), cancel_after=1.0)
    back = [(2.0, [q - 2.0 * (j == 5) for j, q in enumerate(client.latest())], [0.0] * 6)]
    out["stopped"] = run_goal(client, trajectory(JOINTS, back), port=port, stop_after=0.5)
    # Cancelling a goal that has ended, and one that never was.
    def cancel(goal_id):
        reply = client.call("cancel_goal", lambda h: CancelGoalRequest(
            header=h, goal_info=GoalInfo(goal_id=UUID(uuid=list(goal_id)), stamp=Time(sec=0, nanosec=0))))
        return reply.return_code
    out["cancel_ended"] = cancel(bytes.fromhex(out["five"]["goal_id"]))
    out["cancel_unknown"] = cancel(random.randbytes(16))
    out["statuses"] = client.statuses[-1] if client.statuses else []
    out["statuses"] = [[g.hex(), s] for g, s in out["statuses"]]
    print(json.dumps(out))


main()
