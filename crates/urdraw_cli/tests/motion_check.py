"""Independent measures of a urdraw run directory, for the CLI tests (issue 12).

usage: motion_check.py RUN_DIR METHOD [--circle | --limits-only]

Reads summary.json and METHOD/run.jsonl and prints one JSON object:
- the largest joint speed and acceleration over all recorded states, and the largest pen
  speed and acceleration while the pen is down (0 for a drawing of taps) and over all states,
  by finite differences of the 500 Hz states through this file's own numpy forward
  kinematics (from the D-H numbers in summary.json);
- per pen-down stroke: its duration (from the waypoint events), the pen's largest distance
  from the planned polyline, the spread of the pen speed over the middle 60% of the stroke's
  length (std / mean), and the time-optimal rest-to-rest duration of the exact stroke under
  the same limits, by TOPP-RA (PyPI `toppra`) on the joint path of the exact straight line
  (or, with --circle, of the exact circle fitted to the stroke's points), solved by Newton's
  method on this file's kinematics from the recorded joints at the stroke's start.

The pen's speed and acceleration limits are the norms |p'| <= v and |p''| <= a in the board
plane, given to TOPP-RA as 16 projections u_k . p (k = 0..15) with those bounds: a polygon
slightly outside the circle (by 1/cos(pi/16) = 1.9%), so the bound is, if anything, a little
faster than the exact one.
"""

import json
import math
import sys

import numpy as np
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint

ta.setup_logging("WARNING")


def load(run_dir, method):
    with open(f"{run_dir}/summary.json") as f:
        summary = json.load(f)
    events = []
    with open(f"{run_dir}/{method}/run.jsonl") as f:
        for line in f:
            events.append(json.loads(line))
    return summary, events


class Arm:
    def __init__(self, setup):
        m = setup["model"]
        self.a = np.array(m["a_m"])
        self.d = np.array(m["d_m"])
        self.alpha = np.array(m["alpha_rad"])
        self.offset = np.array(m["theta_offset_rad"])
        self.tcp = np.array(setup["tool0_from_tcp"])

    def pose(self, q):
        t = np.eye(4)
        for i in range(6):
            th = q[i] + self.offset[i]
            c, s = math.cos(th), math.sin(th)
            ca, sa = math.cos(self.alpha[i]), math.sin(self.alpha[i])
            t = t @ np.array(
                [
                    [c, -s * ca, s * sa, self.a[i] * c],
                    [s, c * ca, -c * sa, self.a[i] * s],
                    [0, sa, ca, self.d[i]],
                    [0, 0, 0, 1],
                ]
            )
        return t @ self.tcp

    def pen(self, q):
        return self.pose(q)[:3, 3]

    def solve(self, q0, position, rotation):
        """Newton's method from q0 to the pose (position, rotation), numeric Jacobian."""
        q = np.array(q0, dtype=float)
        for _ in range(50):
            t = self.pose(q)
            err = np.concatenate([position - t[:3, 3], rot_error(rotation @ t[:3, :3].T)])
            if np.linalg.norm(err) < 1e-13:
                break
            jac = np.zeros((6, 6))
            h = 1e-7
            for j in range(6):
                dq = q.copy()
                dq[j] += h
                tj = self.pose(dq)
                jac[:, j] = (
                    np.concatenate(
                        [tj[:3, 3] - t[:3, 3], rot_error(tj[:3, :3] @ t[:3, :3].T)]
                    )
                    / h
                )
            q = q + np.linalg.solve(jac, err)
        return q


def rot_error(r):
    """The rotation vector of r (small angles: the skew part)."""
    return 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])


def states_of(events):
    t = np.array([e["t"] for e in events if e["event"] == "state"])
    q = np.array([e["q"] for e in events if e["event"] == "state"])
    return t, q


def strokes_of(summary, events):
    """Each pen-down stroke: its planned points and the times of its first and last
    waypoints."""
    plan = summary["plan"]
    times = {}
    for e in events:
        if e["event"] == "waypoint":
            times.setdefault(e["name"], e["t"])
    strokes = []
    current = []
    for w in plan + [{"on_board": False, "name": None}]:
        if w["on_board"]:
            current.append(w)
            continue
        if len(current) >= 2:
            strokes.append(current)
        current = []
    out = []
    for s in strokes:
        if s[0]["name"] in times and s[-1]["name"] in times:
            out.append(
                {
                    "names": (s[0]["name"], s[-1]["name"]),
                    "points": np.array([w["xyz_m"] for w in s]),
                    "t0": times[s[0]["name"]],
                    "t1": times[s[-1]["name"]],
                }
            )
    return out


def dist_to_polyline(p, pts):
    best = math.inf
    for a, b in zip(pts[:-1], pts[1:]):
        ab = b - a
        n = ab @ ab
        u = 0.0 if n == 0 else min(max((p - a) @ ab / n, 0.0), 1.0)
        best = min(best, float(np.linalg.norm(a + ab * u - p)))
    return best


def fit_circle(points, e1, e2):
    """Least-squares circle of points in the plane (e1, e2): centre (3-D) and radius."""
    o = points.mean(axis=0)
    xy = np.array([[(p - o) @ e1, (p - o) @ e2] for p in points])
    a = np.column_stack([2 * xy[:, 0], 2 * xy[:, 1], np.ones(len(xy))])
    b = (xy**2).sum(axis=1)
    cx, cy, c = np.linalg.lstsq(a, b, rcond=None)[0]
    r = math.sqrt(c + cx * cx + cy * cy)
    return o + cx * e1 + cy * e2, r


def toppra_duration(arm, q_start, rotation, curve, length, limits, e1, e2):
    """TOPP-RA's rest-to-rest time along curve(s) (s in [0, length], m) under the limits."""
    n = 400
    ss = np.linspace(0.0, length, n)
    q = np.array(q_start, dtype=float)
    rows = []
    directions = [math.cos(k * math.pi / 8) * e1 + math.sin(k * math.pi / 8) * e2 for k in range(16)]
    for s in ss:
        p = curve(s)
        q = arm.solve(q, p, rotation)
        rows.append(np.concatenate([q, [u @ p for u in directions]]))
    ws = np.array(rows)
    path = ta.SplineInterpolator(ss, ws)
    v = np.array(list(limits["joint_speed_rad_per_s"]) + [limits["tcp_speed_m_per_s"]] * 16)
    a = np.array(list(limits["joint_accel_rad_per_s2"]) + [limits["tcp_accel_m_per_s2"]] * 16)
    instance = algo.TOPPRA(
        [constraint.JointVelocityConstraint(v), constraint.JointAccelerationConstraint(a)],
        path,
        gridpoints=np.linspace(0.0, length, 1001),
        parametrizer="ParametrizeConstAccel",
    )
    trajectory = instance.compute_trajectory(0, 0)
    return float(trajectory.duration)


def main():
    run_dir, method = sys.argv[1], sys.argv[2]
    circle = "--circle" in sys.argv
    summary, events = load(run_dir, method)
    setup = summary["setup"]
    limits = setup["limits"]
    arm = Arm(setup)
    board = np.array(setup["base_from_board"])
    e1, e2 = board[:3, 0], board[:3, 1]
    rotation = np.array(setup["pen_rotation"])
    t, q = states_of(events)
    pens = np.array([arm.pen(x) for x in q])
    dt = np.diff(t)
    qd = np.diff(q, axis=0) / dt[:, None]
    qdd = np.diff(qd, axis=0) / ((dt[1:] + dt[:-1]) / 2)[:, None]
    pv = np.diff(pens, axis=0) / dt[:, None]
    pa = np.diff(pv, axis=0) / ((dt[1:] + dt[:-1]) / 2)[:, None]
    strokes = strokes_of(summary, events)
    down = np.zeros(len(t), dtype=bool)
    for s in strokes:
        down |= (t >= s["t0"] - 1e-9) & (t <= s["t1"] + 1e-9)
    down_v = down[1:] & down[:-1]
    down_a = down[2:] & down[1:-1] & down[:-2]
    result = {
        "states": int(len(t)),
        "max_joint_speed_rad_per_s": float(np.abs(qd).max()),
        "max_joint_accel_rad_per_s2": float(np.abs(qdd).max()),
        # 0 where the pen is never down along a stroke (a drawing of taps).
        "max_pen_speed_down_m_per_s": float(np.linalg.norm(pv[down_v], axis=1).max(initial=0.0)),
        "max_pen_accel_down_m_per_s2": float(np.linalg.norm(pa[down_a], axis=1).max(initial=0.0)),
        "max_pen_speed_m_per_s": float(np.linalg.norm(pv, axis=1).max()),
        "max_pen_accel_m_per_s2": float(np.linalg.norm(pa, axis=1).max()),
        "strokes": [],
    }
    # --limits-only: the speeds and accelerations alone (strokes of any shape).
    for s in [] if "--limits-only" in sys.argv else strokes:
        inside = (t >= s["t0"] - 1e-9) & (t <= s["t1"] + 1e-9)
        ts, ps, qs = t[inside], pens[inside], q[inside]
        deviation = max(dist_to_polyline(p, s["points"]) for p in ps)
        steps = np.linalg.norm(np.diff(ps, axis=0), axis=1)
        along = np.concatenate([[0.0], np.cumsum(steps)])
        speed = steps / np.diff(ts)
        total = along[-1]
        middle = (along[1:] >= 0.2 * total) & (along[1:] <= 0.8 * total)
        spread = float(speed[middle].std() / speed[middle].mean()) if middle.any() else None
        if circle:
            centre, radius = fit_circle(s["points"], e1, e2)
            u0 = s["points"][0] - centre
            u0 = u0 - (u0 @ np.cross(e1, e2)) * np.cross(e1, e2)
            u0 = u0 / np.linalg.norm(u0)
            # The direction the stroke goes round.
            w = np.cross(e1, e2)
            turn = np.sign((np.cross(u0, s["points"][1] - centre)) @ w) or 1.0
            u1 = turn * np.cross(w, u0)
            length = 2 * math.pi * radius

            def curve(x, c=centre, r=radius, a=u0, b=u1):
                return c + r * (math.cos(x / r) * a + math.sin(x / r) * b)

            circle_deviation = max(
                abs(float(np.linalg.norm((p - centre) - ((p - centre) @ w) * w)) - radius)
                for p in ps
            )
        else:
            a, b = s["points"][0], s["points"][-1]
            length = float(np.linalg.norm(b - a))

            def curve(x, a=a, b=b, l=length):
                return a + (b - a) * (x / l)

            circle_deviation = None
        bound = toppra_duration(arm, qs[0], rotation, curve, length, limits, e1, e2)
        result["strokes"].append(
            {
                "from": s["names"][0],
                "to": s["names"][1],
                "duration_s": float(s["t1"] - s["t0"]),
                "toppra_s": bound,
                "deviation_m": deviation,
                "circle_deviation_m": circle_deviation,
                "middle_speed_spread": spread,
                "length_m": float(total),
            }
        )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
