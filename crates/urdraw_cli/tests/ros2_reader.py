"""A Cyclone DDS (PyPI `cyclonedds`) reader of urdraw's ROS 2 topics: runs a urdraw command
and reads `joint_states` and `tf` under a namespace while it runs, then prints one JSON line:
the type names the writers announced, every joint state's positions and velocities, every
tf's base_link->tool0 translation and tool0->pen_tip translation, the tf_static transforms
and the plan and ink markers' point counts.

usage: python ros2_reader.py NAMESPACE -- URDRAW ARGS...   (read while the command runs)
       python ros2_reader.py NAMESPACE --seconds S           (read for S seconds)
(the domain is ROS_DOMAIN_ID's, as for urdraw)
"""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "urdraw_ros2" / "tests"))
from ros2_layouts import Float64, JointState, Marker, TFMessage  # noqa: E402

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


def main():
    namespace = sys.argv[1].strip("/")
    command = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else None
    seconds = float(sys.argv[sys.argv.index("--seconds") + 1]) if "--seconds" in sys.argv else None
    prefix = f"rt/{namespace}/" if namespace else "rt/"
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    dp = DomainParticipant(domain)
    volatile = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000))
    latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal,
                  Policy.History.KeepLast(10))
    readers = {
        "joint_states": DataReader(dp, Topic(dp, prefix + "joint_states", JointState), qos=volatile),
        "tf": DataReader(dp, Topic(dp, prefix + "tf", TFMessage), qos=volatile),
        "tf_static": DataReader(dp, Topic(dp, prefix + "tf_static", TFMessage), qos=latched),
        "plan": DataReader(dp, Topic(dp, prefix + "urdraw/plan", Marker), qos=latched),
        "ink": DataReader(dp, Topic(dp, prefix + "urdraw/ink", Marker), qos=volatile),
        "speed_scaling": DataReader(
            dp, Topic(dp, prefix + "speed_scaling_state_broadcaster/speed_scaling", Float64), qos=volatile),
    }
    got = {k: [] for k in readers}
    # Discovery first: the readers exist before urdraw's writers do.
    time.sleep(0.5)
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) if command else None

    def take():
        # Only data: a writer that leaves sends invalid samples (its instance's end).
        for k, r in readers.items():
            got[k].extend(m for m in r.take(N=10000) if isinstance(m, (JointState, TFMessage, Marker, Float64)))

    until = time.time() + (seconds or 0)
    while (child.poll() is None) if child else time.time() < until:
        take()
        time.sleep(0.005)
    end = time.time() + 1.0
    while time.time() < end:
        take()
        time.sleep(0.02)
    stderr = child.stderr.read().decode(errors="replace") if child else ""

    def t(x):
        return [x.translation.x, x.translation.y, x.translation.z]

    out = {
        "exit": child.returncode if child else 0,
        "stderr": stderr[-2000:],
        "typenames": {k: r.topic.typename for k, r in readers.items()},
        "joint_states": [
            {"name": list(m.name), "position": list(m.position), "velocity": list(m.velocity),
             "frame": m.header.frame_id, "stamp": m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec}
            for m in got["joint_states"]
        ],
        "tf": [
            {tr.child_frame_id: {"parent": tr.header.frame_id, "t": t(tr.transform),
                                 "stamp": tr.header.stamp.sec + 1e-9 * tr.header.stamp.nanosec,
                                 "q": [tr.transform.rotation.x, tr.transform.rotation.y,
                                       tr.transform.rotation.z, tr.transform.rotation.w]}
             for tr in m.transforms}
            for m in got["tf"]
        ],
        "tf_static": [
            {tr.child_frame_id: {"parent": tr.header.frame_id, "t": t(tr.transform)} for tr in m.transforms}
            for m in got["tf_static"]
        ],
        "plan_points": [len(m.points) for m in got["plan"]],
        "ink_points": [len(m.points) for m in got["ink"]],
        "speed_scaling": [m.data for m in got["speed_scaling"]],
    }
    print(json.dumps(out))


main()
